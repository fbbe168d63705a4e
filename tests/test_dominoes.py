"""The domino accordion (fabkit.stacking.dominoes): alternating cycles and their snake folds."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from fabkit.graph import dual_graph
from fabkit.stacking.dominoes import (
    alternating_cycles,
    domino_snakes,
    is_alternating_cycle,
    snake_poses,
)
from fabkit.stacking.exactness import exactness
from fabkit.stacking.model import Hinge, Stacking
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_stacking as verify
from fabkit.surface.models import model
from fabkit.surface.voxels import surface_from_voxels


def box(dx: int, dy: int, dz: int):
    """A voxel box: every facet is a dx x dy, dy x dz or dx x dz rectangle (all even here)."""
    vox = np.array([(x, y, z) for x in range(dx) for y in range(dy) for z in range(dz)])
    return surface_from_voxels(vox, f"box-{dx}x{dy}x{dz}")


@pytest.fixture(scope="module")
def box40():
    s = box(2, 2, 4)
    return s, dual_graph(s)


def test_alternating_cycle_of_a_box(box40):
    s, g = box40
    tf = alternating_cycles(g, 0)
    assert tf is not None and tf.count() == 1
    cyc = tf.tour()
    assert is_alternating_cycle(g, cyc)
    assert sorted(cyc) == list(range(s.n_faces))


def test_tampered_cycle_is_refused(box40):
    _, g = box40
    cyc = alternating_cycles(g, 0).tour()
    # one step shifted: the dominoes now sit at odd positions, across corners somewhere
    shifted = cyc[1:] + cyc[:1]
    assert not is_alternating_cycle(g, shifted)
    assert snake_poses(g, shifted, 2, (2, 1)) == []
    swapped = list(cyc)
    swapped[0], swapped[2] = swapped[2], swapped[0]
    assert not is_alternating_cycle(g, swapped)
    assert snake_poses(g, swapped, 3, (3, 1)) == []


def test_odd_facets_have_no_dominoes():
    g = dual_graph(model("l-14"))
    assert alternating_cycles(g, 0) is None
    assert domino_snakes(g, 2, (2, 1)) == []


@pytest.mark.parametrize("k,grid", [(2, (2, 1)), (3, (3, 1)), (4, (2, 2))])
def test_snake_is_exact_and_valid(box40, k, grid):
    s, g = box40
    snakes = domino_snakes(g, k, grid, seed=0)
    assert snakes
    for poses, tree, r in snakes:
        _assert_exact_piles(s, g, poses, tree, k, grid)
        assert r in (0, 1)


def _folds(poses, tree):
    from fabkit.kinematics import folds_from_poses

    return folds_from_poses(poses, tree.edges())


def test_solver_uses_the_domino_snake(box40):
    s, g = box40
    log = []
    st = solve_tree_stacking(s, 4, graph=g, exact=True, attempts_log=log, time_limit=None)
    assert exactness(st, g).exact
    assert verify(st) == []
    assert any(a.method == "domino" and a.connected for a in log)


def test_tampered_stacking_is_not_exact(box40):
    s, g = box40
    st = solve_tree_stacking(s, 2, graph=g, exact=True, time_limit=None)
    corner = [i for i, h in enumerate(st.hinges) if h.fold != "side"
              and g.edges[h.parent, h.child]["dihedral"] != 0]
    assert corner
    i = corner[0]
    h = st.hinges[i]
    flipped = Hinge(h.parent, h.child, "valley" if h.fold == "mountain" else "mountain")
    bad = Stacking(surface=s, root=st.root, hinges=st.hinges[:i] + (flipped,) + st.hinges[i + 1:],
                   stacked=st.stacked, metrics={})
    assert not exactness(bad, g).exact or verify(bad)
    assert verify(bad)  # the fold no longer matches the stacked levels (rule 5)


def test_pile_height_lists_are_capped_and_cut_where_they_cannot_sum():
    """_heights: the same lists as the plain depth-first enumeration, cut to HEIGHT_LISTS;
    in many piles (table-1964 in 43: over 10^8 lists, a build for a 210 mm bed that never
    returned) it answers at once."""
    from fabkit.stacking import dominoes as D

    def plain(n, k, h_max, parity):
        lo = max(1, h_max - 2 * D.SLACK)
        opts = [h for h in range(lo, h_max + 1) if h % 2 == parity]
        out = []

        def rec(prefix, left):
            if len(prefix) == k // 2:
                if (k % 2 == 1 and 1 <= left <= h_max) or (k % 2 == 0 and left == 0):
                    out.append([h for x in prefix for h in (x, x)] + ([left] if k % 2 else []))
                return
            for h in opts:
                if 2 * h <= left:
                    rec(prefix + [h], left - 2 * h)

        rec([], n)
        return out

    for n in (14, 32, 34, 154, 462, 822, 1964):
        for k in range(1, 11):
            for parity in (0, 1):
                h_max = -(-n // k) + 1
                got = D._heights(n, k, h_max, parity)
                assert got == plain(n, k, h_max, parity)[:D.HEIGHT_LISTS]
                assert all(sum(hs) == n and len(hs) == k for hs in got)
    for k in (37, 38, 43, 52, 64):  # uncut, these took hours
        for parity in (0, 1):
            got = D._heights(1964, k, -(-1964 // k) + 1, parity)
            assert len(got) <= D.HEIGHT_LISTS and all(sum(hs) == 1964 for hs in got)


def _snake_stacking(s, poses, tree):
    return Stacking(surface=s, root=tree.root, hinges=tuple(
        Hinge(p, c, f) for (p, c), f in zip(tree.edges(), _folds(poses, tree), strict=True)),
        stacked=np.stack([p.corners() for p in poses]), metrics={})


def _assert_exact_piles(s, g, poses, tree, k, grid, high=None):
    """The snake is a valid, exact stacking whose k piles stand on level 0 without holes, at
    most ``high`` (default ceil(n/k) + 1) high, inside the grid."""
    st = _snake_stacking(s, poses, tree)
    assert verify(st) == []
    ex = exactness(st, g)
    assert ex.exact and not ex.hanging
    cells = Counter((p.x, p.y) for p in poses)
    assert len(cells) == k
    assert max(cells.values()) <= (high or -(-s.n_faces // k) + 1)
    for c, h in cells.items():
        assert sorted(p.z for p in poses if (p.x, p.y) == c) == list(range(h))
    assert max(p.x for p in poses) < grid[0] and max(p.y for p in poses) < grid[1]


@pytest.mark.parametrize("dims,k,grid", [((2, 4, 6), 12, (5, 5)), ((4, 4, 6), 16, (6, 6)),
                                         ((2, 6, 8), 9, (4, 4))])
def test_grid_walk_folds_many_piles_exactly(dims, k, grid):
    """Above WALK_PILES the snake is the grid walk: every pile on its own cell inside the
    grid, standing on level 0 without holes, at most ceil(n/k) + 1 high; valid and exact."""
    s = box(*dims)
    g = dual_graph(s)
    snakes = domino_snakes(g, k, grid, seed=0)
    assert snakes
    for poses, tree, _ in snakes:
        _assert_exact_piles(s, g, poses, tree, k, grid)
    again = domino_snakes(g, k, grid, seed=0)  # deterministic
    assert [(p, list(t.parent), r) for p, t, r in again] == \
        [(p, list(t.parent), r) for p, t, r in snakes]


def test_grid_walk_keeps_to_its_budget_and_the_grid():
    """No walk without budget; a grid with fewer cells than piles gives none; the pair
    heights' sum test matches brute force."""
    from fabkit.stacking import dominoes as D

    s = box(2, 4, 6)
    g = dual_graph(s)
    cyc = alternating_cycles(g, 0).tour()
    assert snake_poses(g, cyc, 12, (3, 3)) == []
    old = D.WALK_NODES
    try:
        D.WALK_NODES = 0
        assert snake_poses(g, cyc, 12, (5, 5)) == []
    finally:
        D.WALK_NODES = old
    assert snake_poses(g, cyc, 12, (5, 5))
    for left in range(0, 60):
        for rest in range(0, 4):
            for lo, hi in ((3, 7), (4, 8), (5, 5)):
                for last in (0, 6):
                    sums = {0}
                    for _ in range(rest):
                        sums = {x + 2 * h for x in sums for h in range(lo, hi + 1, 2)}
                    tails = [0] if last == 0 else range(1, last + 1)
                    want = any(left == x + t for x in sums for t in tails)
                    assert D._sums_reach(left, rest, lo, hi, last) == want, (left, rest, lo, hi)


def test_height_room_lets_the_walk_fill_a_compact_grid():
    """With piles of at most ceil(n/k) + 1 levels the pair heights have one level of play and
    the grid walk of l-14 split 2 x 2 (56 panels) in 7 piles finds no snake on a 3 x 3 grid;
    given max_levels = ceil(n/k) + 5 (a printer's height, printers.SNAKE_SLACK) it does: every
    pile on its own cell, within the cap, valid and exact. A cap no higher than the default
    changes nothing (still none)."""
    from fabkit.surface.subdivide import subdivide

    s = subdivide(model("l-14"), 2)
    g = dual_graph(s)
    k, grid, n = 7, (3, 3), s.n_faces
    assert domino_snakes(g, k, grid, seed=0) == []
    assert domino_snakes(g, k, grid, seed=0, max_levels=-(-n // k) + 1) == []
    cap = -(-n // k) + 5
    snakes = domino_snakes(g, k, grid, seed=0, max_levels=cap)
    assert snakes
    for poses, tree, _ in snakes:
        _assert_exact_piles(s, g, poses, tree, k, grid, high=cap)
    heights = Counter((p.x, p.y) for p in snakes[0][0])
    assert max(heights.values()) > -(-n // k) + 1  # it did use the room
