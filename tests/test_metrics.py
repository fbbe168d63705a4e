"""Figures of merit: hand-computed values on tiny stackings, position_error behaviour."""

from __future__ import annotations

import json
import math

import networkx as nx
import numpy as np
import pytest

from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, fold_out, stack_tree, stacked_corners
from fabkit.stacking.metrics import (
    METRIC_NAMES,
    centre_displacements,
    chain_components,
    compute_metrics,
    position_error,
    root_spread,
    round_float,
)
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface import QuadSurface, surface_from_voxels
from fabkit.tree import Tree


def grid(w: int, h: int) -> QuadSurface:
    verts = [(x, y, 0) for y in range(h + 1) for x in range(w + 1)]
    idx = {v[:2]: i for i, v in enumerate(verts)}
    faces = [[idx[(x, y)], idx[(x + 1, y)], idx[(x + 1, y + 1)], idx[(x, y + 1)]]
             for y in range(h) for x in range(w)]
    return QuadSurface(f"grid{w}x{h}", np.array(verts), np.array(faces))


def stacking(surface, root, hinges, pose=None) -> Stacking:
    tree = Tree.from_hinges(surface.n_faces, root, hinges)
    poses = stack_tree(dual_graph(surface), tree, pose or Pose(0, 0, 0, 0, 1))
    return Stacking(surface, root, tuple(Hinge(*h) for h in hinges), stacked_corners(poses))


def snake(w: int, h: int) -> list[int]:
    """Boustrophedon Hamiltonian path of a w x h grid (face id = y * w + x)."""
    return [y * w + (x if y % 2 == 0 else w - 1 - x) for y in range(h) for x in range(w)]


def one_pile_grid(w: int, h: int) -> Stacking:
    path = snake(w, h)
    return stacking(grid(w, h), path[0], [(path[i], path[i + 1], "valley" if i % 2 == 0
                                           else "mountain") for i in range(len(path) - 1)])


def test_one_pile_chain():
    m = compute_metrics(one_pile_grid(3, 2))
    assert list(m) == list(METRIC_NAMES)
    assert m["panels"] == 6 and m["piles"] == 1 and m["pile_heights"] == [6]
    assert m["max_height"] == m["ideal_height"] == m["levels"] == 6
    assert m["footprint"] == [1, 1]
    assert m["hdn"] == 0 and m["chains"] == 1 and m["avg_chain"] == 6
    assert m["avg_chain_norm"] == 1.0 and m["max_chain"] == 6 and m["tree_depth"] == 5
    # model 3 x 2 x 0 (H_m raised to tau): vr = 1*1*(6*0.05) / (3*2*0.05) = 1 (the paper's
    # remark on flat panels, Sec. 2.4), cr = (1 + 1 + 0.3) / (3 + 2 + 0.05)
    assert m["vr"] == pytest.approx(1.0) and m["cr"] == pytest.approx(2.3 / 5.05)
    assert m["position_error"] > 0
    json.dumps(m)  # plain JSON types


def test_l_model_vr_cr():
    s = surface_from_voxels(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]))
    # a one-pile stacking of 14 panels: W_m, D_m, H_m = 2, 2, 1
    from fabkit.stacking.metrics import compactness
    m = compactness([1, 1], 14, s.extents(), 0.05)
    assert m["vr"] == pytest.approx(0.7 / 4) and m["cr"] == pytest.approx(2.7 / 5)
    m = compactness([1, 1], 14, s.extents(), 0.2)
    assert m["vr"] == pytest.approx(2.8 / 4) and m["cr"] == pytest.approx(4.8 / 5)


def test_flat_net_star():
    edges = [(4, 1), (4, 3), (4, 5), (4, 7), (1, 0), (1, 2), (7, 6), (7, 8)]
    st = stacking(grid(3, 3), 4, [(p, c, "side") for p, c in edges], Pose(1, 1, 0, 0, 1))
    m = compute_metrics(st)
    assert m["piles"] == 9 and m["pile_heights"] == [1] * 9 and m["max_height"] == 1
    assert m["ideal_height"] == 1 and m["levels"] == 1 and m["footprint"] == [3, 3]
    assert m["vr"] == pytest.approx(1.0) and m["cr"] == pytest.approx(1.0)  # the net itself
    assert m["hdn"] == 3  # panel 4 (four hinges), 1 and 7 (three)
    assert m["chains"] == 6 and m["avg_chain"] == 1.0 and m["max_chain"] == 1
    assert m["avg_chain_norm"] == round_float(1 / 9) and m["tree_depth"] == 2


def test_two_piles_sorted_by_cell():
    st = stacking(grid(2, 2), 1, [(1, 0, "side"), (0, 2, "valley"), (1, 3, "valley")],
                  Pose(5, 7, 3, 0, 1))
    m = compute_metrics(st)
    assert m["piles"] == 2 and m["pile_heights"] == [2, 2] and m["footprint"] == [2, 1]
    assert m["levels"] == 2 and m["hdn"] == 0 and m["chains"] == 1
    assert m["avg_chain_norm"] == 1.0 and m["tree_depth"] == 2
    assert m["vr"] == pytest.approx(1.0) and m["cr"] == pytest.approx(3.1 / 4.05)
    # uneven piles: 0 carries 2 and 3 above it
    st = stacking(grid(2, 2), 1, [(1, 0, "side"), (0, 2, "valley"), (2, 3, "mountain")])
    assert compute_metrics(st)["pile_heights"] == [3, 1]


def chains(n: int, edges: list[tuple[int, int]]) -> list[list[int]]:
    return chain_components(Tree.from_edges(n, edges, 0))


def test_chain_components():
    assert chains(1, []) == [[0]]
    assert chains(4, [(0, 1), (1, 2), (2, 3)]) == [[0, 1, 2, 3]]
    assert chains(5, [(0, 1), (0, 2), (0, 3), (0, 4)]) == [[1], [2], [3], [4]]
    spider = [(0, 1), (1, 2), (0, 3), (3, 4), (0, 5), (5, 6)]
    assert chains(7, spider) == [[1, 2], [3, 4], [5, 6]]
    # two high-degree panels next to each other leave no component between them
    assert chains(6, [(0, 1), (0, 2), (0, 3), (3, 4), (3, 5)]) == [[1], [2], [4], [5]]


def test_tree_depth():
    assert Tree.from_edges(1, [], 0).depth == 0
    path = [(0, 1), (1, 2), (2, 3)]
    assert Tree.from_edges(4, path, 0).depth == 3 and Tree.from_edges(4, path, 1).depth == 2
    star = [(0, 1), (0, 2), (0, 3), (0, 4)]
    assert Tree.from_edges(5, star, 0).depth == 1 and Tree.from_edges(5, star, 1).depth == 2


def test_centre_displacements_match_fold_out():
    s = surface_from_voxels(np.array([[x, y, z] for x in range(3) for y in range(2)
                                      for z in range(2)]))
    g = dual_graph(s)
    for tree in (nx.dfs_tree(g, 0), nx.bfs_tree(g, 5)):
        par = Tree.from_edges(s.n_faces, tree.edges(), next(iter(tree)))
        off = np.random.default_rng(3).normal(0, 0.2, (4, s.n_faces))
        t = fold_out(s, g, par, off)
        c = s.centers()
        ref = np.linalg.norm(np.einsum("tfij,fj->tfi", t[..., :3, :3], c) + t[..., :3, 3] - c,
                             axis=2)
        got = centre_displacements(s, par, off)
        assert got.shape == ref.shape and np.allclose(got, ref, atol=1e-10)
        assert np.allclose(centre_displacements(s, par, np.zeros_like(off)), 0, atol=1e-12)


def test_position_error_deterministic_and_chain_worse_than_star():
    s = grid(5, 5)
    g = dual_graph(s)
    path = snake(5, 5)
    chain = Tree.from_edges(25, zip(path, path[1:], strict=False), path[0])
    star = Tree.from_edges(25, nx.bfs_tree(g, 12).edges(), 12)
    a = position_error(s, chain, trials=16, seed=7)
    assert a == position_error(s, chain, trials=16, seed=7)
    assert a != position_error(s, chain, trials=16, seed=8)
    b = position_error(s, star, trials=16, seed=7)
    assert a > 2 * b > 0


def test_root_spread_is_the_first_order_squared_displacement_from_every_root():
    """root_spread (re-rooting over subtree moments) against the direct first-order figure:
    for each root, each hinge turned alone by a tiny angle eps moves the panels beyond it by
    eps * their distance from its axis; the sum of the squared distances over hinges and
    panels. And on a chain the middle panel is the best root, an end the worst."""
    s = surface_from_voxels(np.array([[x, y, z] for x in range(3) for y in range(2)
                                      for z in range(2)]))
    g = dual_graph(s)
    n = s.n_faces
    edges = list(nx.dfs_tree(g, 0).edges())
    got = root_spread(s, Tree.from_edges(n, edges, 0))
    eps = 1e-6
    for r in range(n):
        t = Tree.from_edges(n, edges, r)
        assert root_spread(s, t) == pytest.approx(got, rel=1e-9)  # the same for any root
        total = 0.0
        for c in range(n):
            if c == r:
                continue
            off = np.zeros((1, n))
            off[0, c] = eps
            total += float((centre_displacements(s, t, off)[0] / eps) ** 2 @ np.ones(n))
        assert got[r] == pytest.approx(total, rel=1e-4)
    path = snake(5, 5)
    chain = Tree.from_edges(25, zip(path, path[1:], strict=False), path[0])
    spread = root_spread(grid(5, 5), chain)
    assert int(np.argmin(spread)) == path[12] and spread[path[0]] == spread.max()
    with pytest.raises(ValueError, match="a tree on 4 panels"):
        root_spread(s, Tree.from_edges(4, [(0, 1), (1, 2), (2, 3)], 0))


def test_trees_with_cycles_and_hinges_across_no_edge_are_refused():
    s = grid(2, 2)
    with pytest.raises(ValueError, match="cycle"):
        Tree.from_parents([-1, 2, 3, 1])  # 1 -> 2 -> 3 -> 1 never reaches the root
    with pytest.raises(ValueError, match="share no mesh edge"):
        position_error(s, Tree.from_parents([-1, 0, 0, 0]))  # 3 shares no edge with 0


def test_metrics_at_2000_panels():
    """A long chain and a bushy tree over 2040 panels: the metrics are defined and agree with
    the tree's shape (their speed is bench/component_bench.py's)."""
    s = surface_from_voxels(np.array([[x, y, z] for x in range(30) for y in range(30)
                                      for z in range(2)]))
    g = dual_graph(s)
    n = s.n_faces
    assert n > 2000
    chain = Tree.from_edges(n, list(nx.dfs_tree(g, 0).edges()), 0)
    bush = Tree.from_edges(n, list(nx.bfs_tree(g, 0).edges()), 0)
    errors = []
    for tree in (chain, bush):
        pe = position_error(s, tree, trials=16)
        assert math.isfinite(pe) and pe > 0
        errors.append(pe)
        chains = chain_components(tree)
        on_chains = sorted(i for c in chains for i in c)  # each panel of degree < 3 once
        assert on_chains == [i for i in range(n) if tree.degrees[i] < 3]
    assert chain.depth > bush.depth  # the DFS tree is the deeper one
    assert errors[0] > errors[1]  # ... and its errors accumulate along it
