"""The plannability forecast (fabkit.motion.plannability): the swing load by hand on a strip,
the first-swing directions against the planner's own kinematics, the deadlock fixpoint on a
pair that waits for each other (negative) and on a chain that clears (positive), and the
stored table-154 k=4 exact stacking (blocked in the planner) forecast unlikely."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.exchange.stacking_json import read_stacking
from fabkit.graph import dual_graph
from fabkit.kinematics import poses_of
from fabkit.motion.plannability import (
    LOAD_PLANNED,
    _fixpoint,
    plannability,
    swing_load,
    turn_degrees,
)

DATA = Path(__file__).parent / "data"


def test_turns_follow_the_fold_and_the_dihedral():
    assert turn_degrees("valley", 0) == 180
    assert turn_degrees("mountain", 0) == -180
    assert turn_degrees("valley", 90) == 270
    assert turn_degrees("valley", -90) == 90
    assert turn_degrees("side", 0) == 0
    assert turn_degrees("side", -90) == -90


def test_swing_load_of_a_one_pile_strip_by_hand():
    # 4 panels in one pile, a chain from panel 0: each 180-degree fold turns 2 quarter turns;
    # the smaller sides are 1, 2, 1 panels, so L = (1 + 2 + 1) * 2 / 4 = 2
    st = strip_stacking(4, "valley")
    r = plannability(st)
    assert swing_load(st) == pytest.approx(2.0)
    assert r.load == pytest.approx(2.0)
    assert r.turning == 3 and r.stuck == () and r.interleaved == 0
    assert r.likely and r.score == pytest.approx(1 / (1 + 2.0 / LOAD_PLANNED))


def test_a_strip_of_side_folds_turns_nothing():
    r = plannability(strip_stacking(3, "side"))
    assert r.turning == 0 and r.load == 0.0 and r.score == 1.0 and r.likely


def test_the_first_swing_is_the_planners():
    """Each turning hinge's first motion (up or down) as the forecast reads it from the
    stacking is the sign of the child's vertical motion in the planner's kinematics."""
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template
    from fabkit.motion.planner import rooted_tree

    st = read_stacking(DATA / "mountain-34-k2-mixed.stacking.json")
    asm = build_assembly(st, load_template("fdm-pla"))
    g = dual_graph(st.surface)
    poses = poses_of(st.stacked)
    tree = rooted_tree(asm, st.root)
    frames = asm.panel_frames(0.0)
    s = asm.builder.s
    centre = frames[:, :3, :3] @ np.array([s / 2, s / 2, 0.0]) + frames[:, :3, 3]
    checked = 0
    for h, ax in enumerate(asm.axes):
        p, c = int(tree.parent[h]), int(tree.child[h])
        fold = st.tree.folds[c]
        turn = turn_degrees(fold, g.edges[p, c]["dihedral"])
        assert turn == 90 * round(np.degrees(ax.folded_angle - ax.stacked_angle) / 90)
        if turn == 0:
            continue
        q = np.zeros(len(asm.axes))
        q[h] = np.radians(1.0) * np.sign(turn)
        m = tree.motions(q)
        dz = (m[c, :3, :3] @ centre[c] + m[c, :3, 3])[2] - centre[c][2]
        up = (-np.sign(turn) * poses[p].f if fold == "side"
              else np.sign(poses[c].z - poses[p].z))
        assert np.sign(dz) == up
        checked += 1
    assert checked == 32


def _star(n):
    """tin, tout, by_tin of the star 0 -> 1, 0 -> 2, ... (every panel a child of 0)."""
    tin = np.arange(n)
    tout = np.array([n] + list(range(2, n + 1)))
    return tin, tout, np.arange(n)


def test_two_hinges_that_wait_for_each_other_are_stuck():
    # panel 1's hinge has panel 1 moving into panel 2, panel 2's has 2 moving into 1
    tin, tout, by_tin = _star(3)
    pairs = [(np.array([1]), np.array([2])), (np.array([2]), np.array([1]))]
    stuck, waits = _fixpoint(3, [1, 2], pairs, tin, tout, by_tin)
    assert stuck == [1, 2] and waits == {1: 2, 2: 1}


def test_a_hinge_whose_blocker_moves_first_opens():
    # the same, but panel 2's hinge is free: it opens, which separates 2 from 1
    tin, tout, by_tin = _star(3)
    pairs = [(np.array([1]), np.array([2])), (np.array([], int), np.array([], int))]
    stuck, waits = _fixpoint(3, [1, 2], pairs, tin, tout, by_tin)
    assert stuck == [] and waits == {}


def test_a_blocker_only_its_own_hinge_separates_stays():
    # panel 2 is in the way of panel 1's hinge, and 2 never moves (no hinge of its own)
    tin, tout, by_tin = _star(3)
    stuck, waits = _fixpoint(3, [1], [(np.array([1]), np.array([2]))], tin, tout, by_tin)
    assert stuck == [1] and waits == {1: 2}


def test_the_blocked_table_stacking_is_forecast_unlikely():
    """table-154 k=4 exact (stored; the planner opens 113 of its 153 hinges): a swing load
    above every planned stacking's, 45 interleaved pile pieces; the 34-panel mountain
    stacking stored beside it is in the planned range."""
    table = plannability(read_stacking(DATA / "table-154-k4-exact.stacking.json"))
    assert not table.likely and table.load > 2 * LOAD_PLANNED
    assert table.interleaved == 45 and table.contacts > 1000
    mountain = plannability(read_stacking(DATA / "mountain-34-k2-mixed.stacking.json"))
    assert mountain.likely and mountain.key < table.key and mountain.score > table.score


def test_the_forecast_is_deterministic_and_takes_the_graph():
    st = read_stacking(DATA / "table-154-k4-exact.stacking.json")
    a = plannability(st)
    b = plannability(st, dual_graph(st.surface))
    assert a == b and a.as_dict() == b.as_dict()
