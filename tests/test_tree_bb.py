"""stack_given_tree: branch and bound for a given tree (paper Sec. 3.1, Eq. 9).

Every result is checked with verify_stacking; the optimum is checked against an exhaustive
search over all 3^(n-1) fold assignments on small trees (a wrong bound or branch order fails
there), and every kind of bad tree file is refused with a one-line InputError.
"""

from __future__ import annotations

import itertools
import json
import random

import networkx as nx
import numpy as np
import pytest

from fabkit.errors import InputError, SolverFailed
from fabkit.exchange.stacking_json import write_stacking
from fabkit.exchange.tree_json import load_tree
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, stack_tree
from fabkit.stacking.hamiltonian import hamiltonian_path, hamiltonian_stacking
from fabkit.stacking.model import Stacking
from fabkit.stacking.tree_bb import (
    degree_lower_bound,
    eq9_bound,
    stack_given_tree,
)
from fabkit.stacking.verify import verify_stacking
from fabkit.surface import QuadSurface
from fabkit.surface.models import model
from fabkit.tree import Tree, tree_centre

# ---------------------------------------------------------------- helpers


def flat_panel(cells, name: str = "flat") -> QuadSurface:
    """An open flat surface of unit squares at ``cells`` (x, y), z = 0, faces CCW from +z;
    face id = index in ``cells``."""
    verts: dict[tuple[int, int, int], int] = {}

    def vid(p):
        return verts.setdefault(p, len(verts))

    faces = [[vid((x, y, 0)), vid((x + 1, y, 0)), vid((x + 1, y + 1, 0)), vid((x, y + 1, 0))]
             for x, y in cells]
    return QuadSurface(name, np.array(sorted(verts, key=verts.get)), np.array(faces))


def grid3() -> QuadSurface:
    """3x3 flat panel; face id = 3 * y + x, the centre is 4."""
    return flat_panel([(x, y) for y in range(3) for x in range(3)], "grid-9")


def piles_levels(st: Stacking) -> tuple[int, int]:
    cells = {tuple(c) for c in st.cells().tolist()}
    lv = st.levels()
    return len(cells), int(lv.max() - lv.min() + 1)


def exhaustive(surface: QuadSurface, root: int, edges) -> tuple[int, int]:
    """Least (piles, levels) over every fold assignment of the tree (3^(n-1) of them)."""
    g = dual_graph(surface)
    n = surface.n_faces
    pc = Tree.from_edges(n, edges, root).edges()
    best = None
    for folds in itertools.product(("valley", "mountain", "side"), repeat=len(pc)):
        tree = Tree.from_hinges(n, root, [(p, c, f) for (p, c), f in zip(pc, folds, strict=True)])
        poses = stack_tree(g, tree, Pose(0, 0, 0, 0, 1))
        if len({(q.x, q.y, q.z) for q in poses}) < n:
            continue
        zs = [q.z for q in poses]
        val = (len({(q.x, q.y) for q in poses}), max(zs) - min(zs) + 1)
        best = val if best is None or val < best else best
    return best


def random_tree(g: nx.Graph, seed: int) -> list[list[int]]:
    rng = random.Random(seed)
    h = nx.Graph()
    for u, v in sorted(g.edges):
        h.add_edge(u, v, w=rng.random())
    return sorted([sorted(e) for e in nx.minimum_spanning_tree(h, weight="w").edges])


def solve(surface, tree_file, **kw):
    """Read ``tree_file`` (a path or the parsed object) and stack it."""
    stats: dict = {}
    st = stack_given_tree(surface, load_tree(surface, tree_file), stats=stats, **kw)
    assert verify_stacking(st) == []
    return st, stats


# ---------------------------------------------------------------- the paper's observations


def test_chain_stacks_in_one_pile():
    m = model("mountain-34")
    path = hamiltonian_path(dual_graph(m), seed=0)
    tree = {"edges": [[a, b] for a, b in zip(path, path[1:], strict=False)]}
    st, stats = solve(m, tree)
    assert piles_levels(st) == (1, 34)
    assert stats["eq9_bound"] == 1 and stats["optimal"] and stats["piles"] == 1
    assert stats["first_leaf_nodes"] == 33  # the first dive is already optimal


def test_one_d3_panel_needs_exactly_two_piles():
    t = flat_panel([(1, 1), (0, 1), (2, 1), (1, 0)], "tee")  # centre 0 has three hinges
    st, stats = solve(t, {"edges": [[0, 1], [0, 2], [0, 3]]})
    assert piles_levels(st)[0] == 2
    assert stats["eq9_bound"] == 2 and stats["lower_bound"] == 2 and stats["optimal"]


def test_one_d4_panel_needs_exactly_three_piles():
    plus = flat_panel([(1, 1), (0, 1), (2, 1), (1, 0), (1, 2)], "plus")  # Fig. 6
    st, stats = solve(plus, {"root": 0, "edges": [[0, 1], [0, 2], [0, 3], [0, 4]]})
    assert piles_levels(st) == (3, 3)
    assert st.root == 0
    assert stats["eq9_bound"] == 3 and stats["lower_bound"] == 3 and stats["optimal"]
    assert exhaustive(plus, 0, [(0, 1), (0, 2), (0, 3), (0, 4)]) == (3, 3)


def test_star_on_3x3_panel_needs_two_piles_or_more():
    s = grid3()
    star = [[4, 1], [4, 3], [4, 5], [4, 7], [1, 0], [1, 2], [7, 6], [7, 8]]
    st, stats = solve(s, {"root": 4, "edges": star})
    piles, levels = piles_levels(st)
    assert piles >= 2 and piles == stats["piles"] and levels == stats["levels"]
    assert (piles, levels) == exhaustive(s, 4, star)
    assert piles <= stats["eq9_bound"] == 1 + 2 * 1 + 2  # one D4 (4), two D3 (1, 7)


@pytest.mark.parametrize("seed", range(6))
def test_optimum_matches_exhaustive_search(seed):
    s = grid3()
    tree = random_tree(dual_graph(s), seed)
    root = tree_centre(9, [tuple(e) for e in tree])
    st, stats = solve(s, {"edges": tree})
    assert stats["optimal"]
    assert piles_levels(st) == exhaustive(s, root, [tuple(e) for e in tree])


def test_bounds():
    chain = Tree.from_edges(4, [(0, 1), (1, 2), (2, 3)])
    star3 = Tree.from_edges(4, [(0, 1), (0, 2), (0, 3)])
    star4 = Tree.from_edges(5, [(0, 1), (0, 2), (0, 3), (0, 4)])
    assert eq9_bound(chain) == 1 and degree_lower_bound(chain) == 1
    assert eq9_bound(star3) == 2
    assert degree_lower_bound(star4) == 3 and eq9_bound(star4) == 3


# ---------------------------------------------------------------- models of ~40 panels


@pytest.mark.parametrize("name", ["mountain-34", "donut-32", "l-14"])
def test_random_trees_of_small_models_solve_to_optimality(name):
    m = model(name)
    g = dual_graph(m)
    for seed in range(3):
        st, stats = solve(m, {"edges": random_tree(g, seed)}, graph=g, time_limit=30.0)
        assert stats["optimal"] and not stats["timed_out"]
        assert stats["lower_bound"] <= stats["piles"] <= stats["eq9_bound"]
        assert stats["eq9_held"]
        assert piles_levels(st) == (stats["piles"], stats["levels"])


def test_deterministic():
    m = model("mountain-34")
    tree = {"edges": random_tree(dual_graph(m), 1)}
    a, _ = solve(m, tree)
    b, _ = solve(m, tree)
    assert a.hinges == b.hinges and a.root == b.root
    assert np.array_equal(a.stacked, b.stacked)


def test_node_limit_returns_best_so_far_unproven():
    m = model("mountain-34")
    tree = {"edges": random_tree(dual_graph(m), 0)}
    full, full_stats = solve(m, tree)
    assert full_stats["nodes"] > 200
    cut, stats = solve(m, tree, node_limit=200)
    assert stats["timed_out"] and not stats["optimal"] and stats["nodes"] <= 200
    assert piles_levels(cut) >= piles_levels(full)


def test_time_limit_zero_still_valid():
    m = model("mountain-34")
    st, stats = solve(m, {"edges": random_tree(dual_graph(m), 2)}, time_limit=0.0)
    assert stats["leaves"] >= 1


def test_no_leaf_within_budget_is_solver_failed():
    m = model("mountain-34")
    stats: dict = {}
    with pytest.raises(SolverFailed, match=r"mountain-34: .* in [0-9.]+ s \(5 search nodes\)"):
        stack_given_tree(m, load_tree(m, {"edges": random_tree(dual_graph(m), 0)}),
                         node_limit=5, stats=stats)
    assert stats["optimal"] is False and stats["nodes"] == 5


# ---------------------------------------------------------------- tree files


def test_reads_a_stacking_file_and_an_edges_file(tmp_path):
    m = model("l-14")
    ham = hamiltonian_stacking(m)
    path = write_stacking(ham, tmp_path / "stacking.json")
    st, stats = solve(m, path)
    assert st.root == ham.root and piles_levels(st)[0] == 1
    edges = sorted([h.parent, h.child] for h in ham.hinges)
    (tmp_path / "tree.json").write_text(json.dumps({"edges": edges}))
    got = load_tree(m, tmp_path / "tree.json")
    assert got.edges() == sorted(Tree.from_edges(m.n_faces, edges, got.root).edges())
    assert got.root == tree_centre(m.n_faces, [tuple(e) for e in edges])  # no root: the centre
    st2, _ = solve(m, str(tmp_path / "tree.json"))
    assert st2.root == got.root


CHAIN9 = [[0, 1], [1, 2], [2, 5], [5, 4], [4, 3], [3, 6], [6, 7], [7, 8]]


@pytest.mark.parametrize("content, message", [
    (None, "cannot read the tree file"),
    ("{not json", "not JSON"),
    ("[1, 2]", "not a JSON object"),
    ('{"root": 0}', "neither 'hinges' nor 'edges'"),
    ('{"edges": {"a": 1}}', "'edges' is dict"),
    ('{"edges": [[0, 1, 2]]}', r"edges\[0\]"),
    ('{"edges": [[0, true]]}', r"edges\[0\]"),
    ('{"hinges": [{"parent": 0}]}', r"hinges\[0\]"),
    (json.dumps({"edges": CHAIN9[:-1]}), "7 edges, a spanning tree of 9 panels has 8"),
    (json.dumps({"edges": CHAIN9 + [[0, 3]]}), "9 edges"),
    (json.dumps({"edges": CHAIN9[:-1] + [[0, 4]]}), "not a mesh edge"),
    (json.dumps({"edges": CHAIN9[:-1] + [[8, 9]]}), "panel 9 is not a panel id"),
    (json.dumps({"edges": CHAIN9[:-1] + [[0, 0]]}), "not a mesh edge"),
    (json.dumps({"edges": CHAIN9[:-1] + [[1, 0]]}), "given twice"),
    (json.dumps({"edges": CHAIN9[:-2] + [[0, 3], [6, 7]]}), "do not form a spanning tree"),
    (json.dumps({"root": 9, "edges": CHAIN9}), "root 9 is not a panel id"),
    (json.dumps({"root": "0", "edges": CHAIN9}), "root 0 is not a panel id"),
])
def test_bad_tree_files_are_refused(tmp_path, content, message):
    s = grid3()
    path = tmp_path / "tree.json"
    if content is not None:
        path.write_text(content)
    with pytest.raises(InputError, match=message) as info:
        load_tree(s, path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and "\n" not in text and "give " in text


def test_good_chain_file_on_the_grid(tmp_path):
    s = grid3()
    path = tmp_path / "tree.json"
    path.write_text(json.dumps({"root": 0, "hinges": [{"parent": a, "child": b}
                                                       for a, b in CHAIN9]}))
    st, stats = solve(s, path)
    assert st.root == 0 and piles_levels(st) == (1, 9) and stats["optimal"]
