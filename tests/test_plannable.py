"""Plannability as a solver constraint (fabkit.stacking.plannable, issue 12.3)."""

from __future__ import annotations

from fabkit.exchange.stacking_json import dumps_stacking
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, poses_of
from fabkit.stacking.plannable import turning_hinges, turning_side, turning_side_folds
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model


def _edges_by_dihedral(g):
    corner = next((u, w) for u, w, d in sorted(g.edges(data=True)) if d["dihedral"] != 0)
    flat = next((u, w) for u, w, d in sorted(g.edges(data=True)) if d["dihedral"] == 0)
    return corner, flat


def test_a_side_fold_across_a_corner_turns_and_a_flat_or_pile_hinge_does_not():
    g = dual_graph(model("mountain-34"))
    (a, b), (c, d) = _edges_by_dihedral(g)
    level = [Pose(0, 0, 3, 0, 1)] * g.number_of_nodes()
    assert turning_side(g, level, a, b)  # same level, 90-degree edge: a turning side fold
    assert not turning_side(g, level, c, d)  # same level but flat: never turns
    stepped = list(level)
    stepped[b] = Pose(0, 0, 4, 0, 1)
    assert not turning_side(g, stepped, a, b)  # a pile hinge (next level)
    assert turning_hinges(g, level, [(b, a), (c, d)]) == {(min(a, b), max(a, b))}


def test_the_score_counts_the_turning_side_folds_of_the_tree():
    g = dual_graph(model("mountain-34"))
    tree = solve_tree_stacking(model("mountain-34"), 2, seed=0, exact=False)
    p = poses_of(tree.stacked)
    assert turning_side_folds(g, p, tree.tree) == sum(
        1 for u, w in tree.tree.edges() if p[u].z == p[w].z and g.edges[u, w]["dihedral"])


def test_the_constraint_returns_the_most_plannable_stacking_found():
    """donut-32 k=4 (thin panels): the default's best tree has turning side folds; with the
    constraint the returned stacking has no more than it, and no more than any of the
    next-best ones (the rank starts with the score); it is still one verified tree."""
    s = model("donut-32")
    g = dual_graph(s)
    alts: list = []
    plain = solve_tree_stacking(s, 4, seed=0, exact=False)
    st = solve_tree_stacking(s, 4, seed=0, exact=False, plannable=True, alternatives=alts)
    assert verify_stacking(st) == []

    def score(x):
        return turning_side_folds(g, poses_of(x.stacked), x.tree)

    assert score(st) <= score(plain)
    assert all(score(st) <= score(a) for a in alts)
    assert score(plain) > 0 and dumps_stacking(st) != dumps_stacking(plain)


def test_the_constraint_off_is_the_default_and_workers_do_not_change_it():
    s = model("l-14")
    assert dumps_stacking(solve_tree_stacking(s, 3, seed=0, exact=False)) == dumps_stacking(
        solve_tree_stacking(s, 3, seed=0, exact=False, plannable=False))
    one = dumps_stacking(solve_tree_stacking(s, 3, seed=0, plannable=True, workers=1))
    two = dumps_stacking(solve_tree_stacking(s, 3, seed=0, plannable=True, workers=2))
    assert one == two


def test_the_build_ranks_by_the_motion_forecast():
    """pipeline.stack(plannable=True) passes the motion planner's forecast as the solver's
    score: the stacking it returns has a forecast key no worse than the default's, and
    plan_forecast_key is that forecast's key."""
    from fabkit import pipeline
    from fabkit.motion.plannability import plannability

    s = model("donut-32")
    g = dual_graph(s)
    plain = pipeline.stack(s, 4, exact=False, workers=1)
    planned = pipeline.stack(s, 4, exact=False, workers=1, plannable=True)
    assert verify_stacking(planned.stacking) == []
    assert plannability(planned.stacking, g).key <= plannability(plain.stacking, g).key
    st = planned.stacking
    assert pipeline.plan_forecast_key(s, g, poses_of(st.stacked), st.tree) == \
        plannability(st, g).key
    assert planned.plannable and "--plannable" in planned.stack_argv()
    assert "--plannable" not in plain.stack_argv()


def _thin_stackings(s, k, seeds):
    out = []
    for seed in seeds:
        alts: list = []
        out += [solve_tree_stacking(s, k, seed=seed, exact=False, alternatives=alts), *alts]
    return out


def test_more_seeds_are_solved_only_when_the_forecast_is_unlikely(monkeypatch):
    """most_plannable: a stacking forecast likely to plan (load under UNLIKELY_LOAD) comes
    back unchanged and no other seed is solved; with the threshold at 0 every stacking is
    unlikely, so the seeds after the given one are solved and the lowest forecast key of all
    distinct stackings wins, the next ones by key as its alternatives (a duplicate counted
    once)."""
    from fabkit import pipeline, unfolding
    from fabkit.motion.plannability import plannability

    s = model("donut-32")
    g = dual_graph(s)
    runs = {seed: _thin_stackings(s, 4, [seed]) for seed in range(1 + pipeline.PLANNABLE_SEEDS)}
    pool = [x for seed in sorted(runs) for x in runs[seed]]
    best, rest = runs[0][0], runs[0][1:]
    calls: list[int] = []

    def solve(seed, alts):
        calls.append(seed)
        alts += runs[seed][1:] + [best]  # the given seed's stacking again: counted once
        return runs[seed][0]

    assert plannability(best, g).load < unfolding.UNLIKELY_LOAD
    assert pipeline.most_plannable(best, rest, solve, 0, g) == (best, rest) and not calls
    monkeypatch.setattr(unfolding, "UNLIKELY_LOAD", 0.0)
    got, alts = pipeline.most_plannable(best, rest, solve, 0, g)
    assert calls == list(range(1, 1 + pipeline.PLANNABLE_SEEDS))
    keys = sorted({plannability(x, g).key for x in pool})
    assert plannability(got, g).key == keys[0]
    assert [plannability(a, g).key for a in alts] == sorted(
        plannability(a, g).key for a in alts)
    assert len(alts) == pipeline.STACKINGS_TRIED - 1
    sig = [dumps_stacking(x) for x in [got, *alts]]
    assert len(set(sig)) == len(sig)
    # the lowest key is another seed's here: the given seed's stackings alone would fail
    assert min(plannability(x, g).key for x in runs[0]) > keys[0]
