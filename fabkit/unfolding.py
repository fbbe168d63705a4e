"""The unfolding plan as a step of a build: plan, check the plan, say what happened.

:func:`plan_for_build` is what ``fabkit build`` runs after the solid checks: it plans the
unfolding of the assembly (:func:`fabkit.motion.plan_unfolding`), replays the plan against the
bodies (:func:`fabkit.checks.replay.replay`, the same check ``fabkit check`` runs on the files)
and returns the plan to write as ``unfold.json``, the ``unfold`` check result and the record
for ``run.json``. No plan found: the result fails and names the hinges that block and where
(the build exits 1). Models above :data:`PLAN_MAX_PANELS` panels skip the planner (a finding
with the reason, in checks.json, run.json and the report).
"""

from __future__ import annotations

import time

from fabkit.checks.solids import CheckResult
from fabkit.fabrication.assembly import Assembly
from fabkit.motion.plan import Plan
from fabkit.motion.plannability import LOAD_PLANNED, plannability
from fabkit.motion.planner import (
    DEFAULT_BUDGET,
    ROOT_FIRST_BUDGET,
    MotionBlocked,
    plan_unfolding,
)
from fabkit.progress import SILENT, Progress

PLAN_MAX_PANELS = 500
"""Larger models skip the planner until it scales (issue 10.6)."""
ALTERNATIVES_TRIED = 3
"""Next-best stackings planned when the first is blocked (issue 10.4)."""
ALTERNATIVE_BUDGET = 60_000
"""Work budget of the planner for each of those (the first stacking has the full one)."""
PLAN_WORK = 200_000
"""Work units of the whole planning step: the first stacking's search and the next-best
stackings' share it, so a blocked build spends at most this much (30-57 s of CPU at the
3.5-7 thousand units per CPU second measured; issue 10's 60 s)."""
UNLIKELY_BUDGET = 60_000
"""Work budget of a stacking whose plannability forecast is far from any planned one (swing
load at least UNLIKELY_LOAD), all of it top first (the piles peeled from the top; root first
turns the big lower subtrees first on such tall interleaved piles and parks them in the way:
session 9, with half root first and half top first, table-154 k=4 exact opened 73 of 153
and tower-462 k=3 inexact 154 of 461, top first alone 94 and 169); the planner has planned
no such stacking (motion.plannability), so it is given enough to name the blocking hinges."""
UNLIKELY_LOAD = 20.5
"""Swing load from which a stacking is planned with UNLIKELY_BUDGET (the planned stackings
measured 9.3-11.2, the stalled tall ones 22.0-118: session 10, table-154 k=4's exact
stackings of seeds 0-2 at L 22.0-27.3 all stop short top first, opening 79-133 of 153
hinges in 60 000 units (root first opened fewer on seed 0's, L 24.6: session 9, 73 against
94); it was 2 x LOAD_PLANNED = 22.5, and table-154 k=5 exact (L 19.97, 133 of 153 with
the default search) stays under it). It is also where ``--plannable`` starts looking at more
seeds' stackings (fabkit.pipeline.most_plannable)."""
UNLIKELY_WORK = UNLIKELY_BUDGET
"""PLAN_WORK when the first stacking is such a one: its own search only, no next-best
stacking (they come from the same solver run, with loads as far from planned; session 6:
none of them planned, and tower-462 k=3 spent 71.9 s CPU on two of them, over 60 s)."""
MIN_ALTERNATIVE = 20_000
"""An alternative is not started with less work than this left of PLAN_WORK."""


def plan_for_build(asm: Assembly, progress: Progress = SILENT,
                   budget: int = DEFAULT_BUDGET) -> tuple[Plan | None, CheckResult, dict]:
    """(plan or None, the "unfold" check result, the "motion" record of run.json).

    Cost: the planner's work budget (about a minute at most on an idle core) plus one replay
    of the plan (one boolean per changed near pair per frame)."""
    from fabkit.checks.replay import folder_from_assembly, replay

    t0 = time.perf_counter()
    n = asm.stacking.n
    if not asm.stacking.hinges:  # one panel: nothing to open (the planner needs a hinge)
        note = "no unfolding plan: the model is one panel, with no hinge to open"
        res = CheckResult("unfold", False, {"planned": False, "panels": n}, [note],
                          fails=False, seconds=time.perf_counter() - t0)
        return None, res, {"planned": False, "note": note}
    if n > PLAN_MAX_PANELS:
        note = (f"no unfolding plan: {n} panels is above the planner's limit of "
                f"{PLAN_MAX_PANELS} (issue 10.6); unfold.json is not written, unfold by hand "
                "one pile at a time")
        res = CheckResult("unfold", False, {"planned": False, "panels": n,
                                            "limit_panels": PLAN_MAX_PANELS}, [note],
                          fails=False, seconds=time.perf_counter() - t0)
        return None, res, {"planned": False, "note": note}
    forecast = plannability(asm.stacking).as_dict()
    unlikely = forecast["load"] >= UNLIKELY_LOAD
    if unlikely:
        budget = min(budget, UNLIKELY_BUDGET)
    try:
        plan = plan_unfolding(asm, budget=budget, progress=progress,
                              root_first=0 if unlikely else ROOT_FIRST_BUDGET)
    except MotionBlocked as exc:
        lines = [b.line() for b in exc.blockers]
        note = (f"no unfolding plan: {exc.total - exc.done} of {exc.total} hinges could not "
                f"be opened within the work budget ({budget})")
        why = (f"forecast (motion.plannability): swing load {forecast['load']:.1f}, plans "
               f"were found up to {LOAD_PLANNED:g}; {forecast['interleaved']} interleaved "
               "pile pieces" + (f"; searched with the reduced budget for loads from "
                               f"{UNLIKELY_LOAD:.1f}" if unlikely else ""))
        res = CheckResult("unfold", False, {
            "planned": False, "hinges": exc.total, "opened": exc.done,
            "blocked": exc.total - exc.done, "work": exc.partial.stats.get("work"),
            "spent": exc.partial.stats.get("spent"), "budget": budget,
            "forecast_load": forecast["load"]}, [note] + lines + [why],
            seconds=time.perf_counter() - t0)
        return None, res, {"planned": False, "note": note, "blocked": lines,
                           "spent": exc.partial.stats.get("spent"), "forecast": forecast,
                           "orders": [t["order"] for t in exc.partial.stats.get("tried", [])],
                           "seconds": {"plan": round(time.perf_counter() - t0, 3)}}
    t1 = time.perf_counter()
    with progress.step("unfold replay"):
        res = replay(folder_from_assembly(asm, plan))
    res.measured.update(planner_work=plan.stats.get("work"), order=plan.stats.get("order"),
                        forecast_load=forecast["load"])
    res.seconds = time.perf_counter() - t0
    record = {"planned": True, "steps": len(plan.steps), "frames": plan.n_frames,
              "order": plan.stats.get("order"), "work": plan.stats.get("work"),
              "spent": plan.stats.get("spent"), "budget": budget, "forecast": forecast,
              "seconds": {"plan": round(t1 - t0, 3),
                                            "replay": round(time.perf_counter() - t1, 3)}}
    return plan, res, record


def replay_for_check(d, progress: Progress = SILENT) -> CheckResult:
    """``fabkit check DIR``: the replay of DIR/unfold.json against stacked.3mf and folded.3mf
    (checks/replay.py, the files alone); a folder without unfold.json fails, unless its
    run.json says why the build wrote none (then a finding with that reason)."""
    from pathlib import Path

    from fabkit.checks.replay import replay_folder
    from fabkit.exchange.run_json import read_run

    d = Path(d)
    if (d / "unfold.json").is_file():
        with progress.step("unfold replay"):
            return replay_folder(d)
    motion = read_run(d / "run.json").get("motion") or {}  # validated: one line, exit 2
    note = motion.get("note") if isinstance(motion, dict) else None
    if note:
        return CheckResult("unfold", False, {"planned": False}, [str(note)], fails=False)
    return CheckResult("unfold", False, {"planned": False},
                       [f"{d / 'unfold.json'}: not found; rebuild the folder with 'fabkit "
                        "build'"])


def plan_with_alternatives(asm: Assembly, alternatives, progress: Progress = SILENT,
                           budget: int = DEFAULT_BUDGET, total: int = PLAN_WORK):
    """:func:`plan_for_build` of ``asm``; when it is blocked, of the solver's next-best
    stackings in rank order (at most :data:`ALTERNATIVES_TRIED`, each with
    :data:`ALTERNATIVE_BUDGET` work units and all together no more than ``total`` with the
    first's, :data:`UNLIKELY_WORK` when the first's forecast is unlikely; none is started
    with less than :data:`MIN_ALTERNATIVE` left), the first that plans winning. A stacking
    whose forecast swing load is at least :data:`UNLIKELY_LOAD` is searched with
    :data:`UNLIKELY_BUDGET` at most.

    ``alternatives``: (rank, make) pairs, ``make()`` the rank's assembly or None when it
    does not fold cleanly (not counted as tried). Returns (plan or None, "unfold" result,
    run.json "motion" record, the rank planned (None: the first), its assembly). When none
    plans, the result is the first stacking's, naming its blocking hinges, and the record
    lists what each alternative reached. Cost: at most ``total`` work units (PLAN_WORK)."""
    plan, res, record = plan_for_build(asm, progress, min(budget, total))
    if plan is not None or not record.get("blocked"):
        return plan, res, record, None, asm
    if record["forecast"]["load"] >= UNLIKELY_LOAD:
        total = min(total, UNLIKELY_WORK)
    spent = int(record.get("spent") or budget)
    tried = []
    for rank, make in alternatives:
        left = min(ALTERNATIVE_BUDGET, total - spent)
        if len(tried) >= ALTERNATIVES_TRIED or left < MIN_ALTERNATIVE:
            break
        alt = make()
        if alt is None:
            continue
        p2, r2, rec2 = plan_for_build(alt, progress, left)
        spent += int(rec2.get("spent") or left)
        tried.append({"stacking_rank": rank, "planned": p2 is not None,
                      "blocked": len(rec2.get("blocked") or [])})
        if p2 is not None:
            rec2["first_blocked"] = record["blocked"]
            rec2["spent_all"] = spent
            rec2["alternatives_tried"] = tried
            r2.measured["stacking_rank"] = rank
            return p2, r2, rec2, rank, alt
    record["alternatives_tried"] = tried
    record["spent_all"] = spent
    if tried:
        res.worst.append(f"the next {len(tried)} stackings of the solver do not plan either "
                         f"(ranks {', '.join(str(t['stacking_rank']) for t in tried)})")
    return plan, res, record, None, asm
