"""The dual graph G of a quad surface (paper Sec. 2.1).

One node per panel, one edge per shared mesh edge. Edge attributes:

- ``edge``: the shared mesh edge as a vertex pair (lo, hi);
- ``sides``: {panel: side} -- the linkage side l of Sec. 2.3 for each end: side ``a`` of a
  panel is its edge from ``faces[a]`` to ``faces[a + 1]`` (l = a * pi / 2);
- ``dihedral``: the 3D-state fold angle of the hinge in degrees, 0 (coplanar), +90 (convex:
  back sides approach, the mountain sense of q) or -90 (concave: the valley sense);
- ``ends`` (only on an edge whose segment another edge shares: two voxels meeting only along
  it, each with its own sheet, surface.voxels): {panel: (start, end)}, the points of its side
  a from ``faces[a]`` to ``faces[a + 1]``, as tuples. In the 3D state hinges and clips of both
  edges turn about one line (fabkit.stacking.clearance.folded_slot_function).
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from fabkit.surface.quad import QuadSurface
from fabkit.unionfind import DisjointSets


def dual_graph(surface: QuadSurface) -> nx.Graph:
    """Return G: nodes 0..F-1 (attribute ``center``), edges per shared mesh edge. Cost: O(F)."""
    g = nx.Graph()
    centers = surface.centers()
    normals = surface.normals()
    for fi in range(surface.n_faces):
        g.add_node(fi, center=centers[fi])
    pts = surface.vertices
    segments: dict[tuple, list[tuple[int, int]]] = {}
    for key, uses in surface.edge_faces().items():
        if len(uses) != 2:
            continue
        (f0, a0), (f1, a1) = uses
        g.add_edge(f0, f1, edge=key, sides={f0: a0, f1: a1},
                   dihedral=_dihedral(normals[f0], centers[f0], normals[f1], centers[f1]))
        seg = tuple(sorted((tuple(pts[key[0]].tolist()), tuple(pts[key[1]].tolist()))))
        segments.setdefault(seg, []).append((f0, f1))
    faces = surface.faces
    for pairs in segments.values():
        if len(pairs) < 2:
            continue
        for f0, f1 in pairs:
            sides = g.edges[f0, f1]["sides"]
            g.edges[f0, f1]["ends"] = {
                f: (tuple(pts[faces[f][a]].tolist()), tuple(pts[faces[f][(a + 1) % 4]].tolist()))
                for f, a in sides.items()}
    return g


def _dihedral(n0: np.ndarray, c0: np.ndarray, n1: np.ndarray, c1: np.ndarray) -> int:
    if (n0 == n1).all():
        return 0
    # Convex when the other face's centre lies behind this face's front (back sides approach).
    return 90 if float(np.dot(n0, c1 - c0)) < 0 else -90


def facet_labels(g: nx.Graph) -> list[int]:
    """The facet of each panel: facets are the maximal planar regions, the components of G's
    flat (dihedral 0) edges; panels of one facet share a label. Cost: O(F) (union-find)."""
    sets = DisjointSets(g.number_of_nodes())
    for u, w, d in g.edges(data=True):
        if d["dihedral"] == 0:
            sets.union(u, w)
    return [sets.find(v) for v in range(g.number_of_nodes())]


def connected_pieces(g: nx.Graph) -> list[list[int]]:
    """Connected components of G as sorted node lists, largest first. Cost: O(F)."""
    comps = [sorted(c) for c in nx.connected_components(g)]
    comps.sort(key=lambda c: (-len(c), c[0]))
    return comps
