"""Read a given unfolding (a tree file, ``fabkit stack --tree FILE``) into a :class:`Tree`.

The file is a JSON object: ``{"root": r, "edges": [[u, v], ...]}`` or a ``fabkit.stacking/1``
file's ``hinges`` (its other fields ignored). The branch and bound of
:mod:`fabkit.stacking.tree_bb` takes the tree this returns; it never reads files itself.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import networkx as nx

from fabkit.errors import InputError
from fabkit.exchange.stacking_json import read_json
from fabkit.graph import dual_graph
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree


def _is_int(x) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def load_tree(
    surface: QuadSurface,
    tree_file: str | os.PathLike | Mapping,
    graph: nx.Graph | None = None,
) -> Tree:
    """Read a tree file: T_s checked against ``surface``'s dual graph, hung from the file's
    ``root`` (the tree centre when the file gives none).

    The file is a JSON object with either ``"hinges": [{"parent": p, "child": c}, ...]`` (as in
    a ``fabkit.stacking/1`` file, whose other fields are ignored) or ``"edges": [[u, v], ...]``,
    and an optional ``"root"``. ``tree_file`` may also be the already parsed object. Raises
    :class:`InputError` (one line naming the file) when it cannot be read, or the edges are not
    mesh edges of the model, not n - 1 of them, or do not form a spanning tree. Cost: O(n).
    """
    g = dual_graph(surface) if graph is None else graph
    n = surface.n_faces
    if isinstance(tree_file, Mapping):
        name, d = "tree", tree_file
    else:
        name = str(tree_file)
        d = read_json(tree_file, "the tree file", "a JSON tree file")

    def bad(what: str) -> InputError:
        return InputError(f"{name}: {what}; give a spanning tree of the model's dual graph as "
                          '{"root": r, "edges": [[u, v], ...]} or {"hinges": [{"parent": p, '
                          '"child": c}, ...]}')

    if not isinstance(d, Mapping):
        raise bad(f"not a JSON object (found {type(d).__name__})")
    edges: list[tuple[int, int]] = []
    if "hinges" in d:
        rows = d["hinges"]
        if not isinstance(rows, list):
            raise bad(f"'hinges' is {type(rows).__name__}, expected a list")
        for i, h in enumerate(rows):
            if not isinstance(h, Mapping) or not _is_int(h.get("parent")) \
                    or not _is_int(h.get("child")):
                raise bad(f"hinges[{i}] is {str(h)[:60]}, expected "
                          '{"parent": panel, "child": panel}')
            edges.append((h["parent"], h["child"]))
    elif "edges" in d:
        rows = d["edges"]
        if not isinstance(rows, list):
            raise bad(f"'edges' is {type(rows).__name__}, expected a list")
        for i, e in enumerate(rows):
            if not isinstance(e, list) or len(e) != 2 or not all(_is_int(v) for v in e):
                raise bad(f"edges[{i}] is {str(e)[:60]}, expected [panel, panel]")
            edges.append((e[0], e[1]))
    else:
        raise bad("neither 'hinges' nor 'edges' is given")
    root = d.get("root")
    if root is not None and (not _is_int(root) or not 0 <= root < n):
        raise bad(f"root {str(root)[:30]} is not a panel id 0..{n - 1}")
    for i, (u, v) in enumerate(edges):
        for w in (u, v):
            if not 0 <= w < n:
                raise bad(f"edge {i} ({u}, {v}): panel {w} is not a panel id 0..{n - 1} of "
                          f"{surface.name}")
        if u == v or not g.has_edge(u, v):
            raise bad(f"edge {i} ({u}, {v}) is not a mesh edge of {surface.name} "
                      "(the panels share no edge)")
    if len(edges) != n - 1:
        raise bad(f"{len(edges)} edges, a spanning tree of {n} panels has {n - 1}")
    seen = set()
    for u, v in edges:
        key = (min(u, v), max(u, v))
        if key in seen:
            raise bad(f"edge ({u}, {v}) is given twice")
        seen.add(key)
    t = nx.Graph()
    t.add_nodes_from(range(n))
    t.add_edges_from(edges)
    if n > 0 and not nx.is_connected(t):
        k = nx.number_connected_components(t)
        raise bad(f"the edges do not form a spanning tree ({k} separate pieces, so a cycle)")
    return Tree.from_edges(n, edges, root)
