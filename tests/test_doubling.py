"""Doubled piles (fabkit.stacking.doubling): a model split 2 x 2 stacked exactly from a thin
stacking of the model itself, pile pairs joined on every level."""

import numpy as np
import pytest

from fabkit.graph import dual_graph
from fabkit.stacking.doubling import (
    block_rule,
    coarse_model,
    doubled_poses,
    doubled_stackings,
    has_exact_tree,
    layouts,
)
from fabkit.stacking.exactness import exactness
from fabkit.stacking.ladder import ladder_poses, thin_graph
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.solver import Attempt, solve_tree_stacking
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model
from fabkit.surface.subdivide import subdivide


def _edges(g):
    return {(min(u, w), max(u, w)): d["dihedral"] for u, w, d in g.edges(data=True)}


def test_coarse_model_is_the_model_a_split_came_from():
    m = model("donut-32")
    c = coarse_model(subdivide(m, 2))
    assert c is not None and c.n_faces == m.n_faces
    assert (c.corners() == m.corners()).all()
    assert _edges(dual_graph(c)) == _edges(dual_graph(m))


def test_coarse_model_refuses_what_is_not_a_two_by_two_split():
    m = model("donut-32")
    assert coarse_model(m) is None  # 32 panels, but not blocks of one square
    assert coarse_model(subdivide(m, 4)) is None  # 4 x 4: four in a row, not a 2 x 2
    s = subdivide(m, 2)
    swapped = s.faces.copy()
    swapped[[1, 5]] = swapped[[5, 1]]  # two blocks' panels exchanged
    assert coarse_model(type(s)(s.name, s.vertices, swapped)) is None


@pytest.mark.parametrize("k", [2, 4, 6])
def test_doubled_stackings_are_exact_within_the_heights_and_joined_on_every_level(k):
    s = subdivide(model("mountain-34"), 2)
    g = dual_graph(s)
    log: list[Attempt] = []
    st = solve_tree_stacking(s, k, graph=g, seed=0, exact=True, attempts_log=log, rounds=2)
    assert {a.method for a in log if a.connected} == {"doubled"}
    assert verify_stacking(st) == []
    assert exactness(st, g).exact
    n = s.n_faces
    assert int(st.stacked[:, :, 2].max()) + 1 <= -(-n // k) + 1
    # a ladder, not a chain: the domino accordion's chains are a quarter of the model or more
    assert compute_metrics(st, trials=4)["avg_chain_norm"] < 0.05


def test_doubled_states_need_the_block_rule_and_their_layout():
    s = subdivide(model("mountain-34"), 2)
    g = dual_graph(s)
    c = coarse_model(s)
    g0 = dual_graph(c)
    (w, d), layout = layouts(2)[0]
    cells = [(x, y) for y in range(d) for x in range(w)][:2]
    h0 = (-(-s.n_faces // 4) + 1) // 2
    ruled = plain = tampered = 0
    for seed in range(6):
        run = ladder_poses(thin_graph(g0), cells, h0, 0, seed=seed, start=seed,
                           allowed=block_rule(g0, cells, layout))
        if run is not None:
            ruled += has_exact_tree(g, doubled_poses(run[0], layout))
            other = (layout[0], layout[1], 1 - layout[2])  # the other parity psi
            tampered += has_exact_tree(g, doubled_poses(run[0], other))
        free = ladder_poses(thin_graph(g0), cells, h0, 0, seed=seed, start=seed)
        if free is not None:
            plain += has_exact_tree(g, doubled_poses(free[0], layout))
    assert ruled >= 3
    assert tampered == 0 and plain == 0


def test_doubling_only_for_even_pile_counts():
    s = subdivide(model("l-14"), 2)
    g = dual_graph(s)
    c = coarse_model(s)
    assert doubled_stackings(g, c, 3) == [] and doubled_stackings(g, c, 8) == []
    assert doubled_stackings(g, c, 2)
    for poses in doubled_stackings(g, c, 4, seed=1):
        assert len({(p.x, p.y) for p in poses}) == 4
        assert np.bincount([p.z for p in poses]).max() <= 4
