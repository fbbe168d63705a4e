"""Breaking piles into turned segments (paper Eq. 13's E_break, issue 12.2): the dynamic
programme of fabkit.stacking.matching.plan_segments and the segmented cycle cut."""

from __future__ import annotations

from fabkit.graph import dual_graph
from fabkit.stacking.build import stacking_from_poses
from fabkit.stacking.guarantee import cycle_stacking
from fabkit.stacking.hinges import usable_hinges
from fabkit.stacking.matching import BREAK, SIDE_FOLD, plan_segments
from fabkit.stacking.partition import slab_partition
from fabkit.stacking.placement import default_grid, hyper_weights, place_piles
from fabkit.stacking.solver import _tree_of
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model


def test_plan_segments_breaks_only_where_a_turn_gains_bridges():
    # votes (level, turn, bridge): turns 1, 2, 2, 1 -> three segments, every vote satisfied
    votes = [(0, 1, "a"), (5, 2, "b"), (6, 2, "c"), (9, 1, "d")]
    score, segs = plan_segments(votes, 0, 12)
    assert score == 4 * SIDE_FOLD - 2 * BREAK
    # breaks half-way between the last vote of a segment and the first of the next
    assert segs == [(0, 2, 1, "a"), (3, 7, 2, "b"), (8, 12, 1, "d")]
    # one turn for all: no break at all
    score, segs = plan_segments([(0, 3, "a"), (4, 3, "b")], 0, 9)
    assert (score, segs) == (2 * SIDE_FOLD, [(0, 9, 3, "a")])


def test_plan_segments_breaks_at_a_seam_and_refuses_a_part_without_a_bridge():
    # the seam after level 4 is always a break, even for equal turns
    score, segs = plan_segments([(1, 0, "a"), (7, 0, "b")], 0, 9, seam=4)
    assert segs == [(0, 4, 0, "a"), (5, 9, 0, "b")] and score == 2 * SIDE_FOLD - BREAK
    # the part after the seam holds no vote: it cannot hang
    assert plan_segments([(1, 0, "a"), (3, 2, "b")], 0, 9, seam=4) is None
    # votes on one level cannot be split: one of them is lost
    score, segs = plan_segments([(2, 0, "a"), (2, 1, "b")], 0, 5)
    assert score == SIDE_FOLD and len(segs) == 1


def test_segmented_cycle_cut_is_one_valid_tree_with_at_least_the_rigid_side_folds():
    """tower-462 in 3 piles: the segmented cut joins every pile into one verified tree and has
    at least as many usable side folds as the rigid cut; turning one panel of a segment (the
    negative control) loses a hinge."""
    s = model("tower-462")
    g = dual_graph(s)
    k = 3
    part = slab_partition(g, s.centers(), k)
    cells = place_piles(hyper_weights(g, part.part_of(s.n_faces), k), default_grid(k))
    side = {}
    for segments in (False, True):
        r = cycle_stacking(g, [list(a) for a in part.arcs], cells, 0, segments=segments)
        assert r is not None
        poses = r[0]
        h = usable_hinges(g, poses)
        side[segments] = sum(1 for u, w in h if poses[u].z == poses[w].z)
        found = _tree_of(g, poses)
        assert found is not None
        assert verify_stacking(stacking_from_poses(s, *found)) == []
    assert side[True] >= side[False] > 0
    bridges = r[2]
    assert len(bridges) >= k - 1  # one anchor per segment, at least one per pile
    # negative control: turn one panel of the segmented stacking by a quarter
    poses = list(r[0])
    u, w = bridges[0]
    p = poses[w]
    poses[w] = type(p)(p.x, p.y, p.z, (p.o + 1) % 4, p.f)
    assert (min(u, w), max(u, w)) not in set(usable_hinges(g, poses))
