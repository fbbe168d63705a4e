"""Motion-planning benchmark: an unfolding plan per model -> docs/fabrication-benchmarks.md.

For each case: the stacking and assembly ``fabkit build`` takes (fdm-pla), then the build's
planning step (:func:`fabkit.unfolding.plan_with_alternatives`: default work budget, the
next-best stackings when the first is blocked), and, when a plan is found, the replay check of
``checks/replay.py`` on it in memory; wall and CPU seconds of each (the machine is shared).
The table goes into its own section of docs/fabrication-benchmarks.md (between the
``motion-bench`` markers; the rest of the file is the fabrication benchmark's).

Usage: python bench/motion_bench.py [--out docs] [--cases NAME:K[:inexact][:xM][:plannable] ...]
       [--poly]
       [--no-replay] [--quick]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

TARGETS = (("mountain-34", 2), ("donut-32", 2), ("donut-32", 4), ("panel-81", 4),
           ("table-154", 4), ("table-154", 4, True), ("table-154", 5), ("tower-462", 3, True),
           *(("poly100-s0", k, False, 2) for k in range(2, 7)))
"""Issue 10.6's models: (name, k[, inexact[, subdivide]]). Models with odd facets stack
exactly after ``--subdivide 2`` (poly100 x2: 408 panels, under the planner's 500); tower-462
x2 (1848 panels) is above it, so its row is the ``--inexact`` stacking of session 6."""
POLY = tuple((size, k) for size in (100, 200, 300, 500) for k in (2, 3, 4, 5, 6))
"""Eden polycubes (bench/run_bench.random_polycube, seed 0): target faces and k, inexact."""
QUICK = (("donut-32", 2),)
START, END = "<!-- motion-bench start -->", "<!-- motion-bench end -->"


def _surface(name: str, subdivide: int = 1):
    if name.startswith("poly"):
        from run_bench import random_polycube

        size, seed = name[4:].split("-s")
        surface = random_polycube(int(size), int(seed))
    else:
        from fabkit.surface.models import model

        surface = model(name)
    if subdivide > 1:
        from fabkit.surface.subdivide import subdivide as split

        surface = split(surface, subdivide)
    return surface


def case(name: str, k: int, replay: bool, inexact: bool = False, subdivide: int = 1,
         plannable: bool = False) -> dict:
    """One model as ``fabkit build`` makes it (``--subdivide`` when > 1; pipeline.stack,
    exact unless ``inexact``, ``--plannable`` when ``plannable``; pipeline.build: the best
    stacking that folds cleanly; the planner's panel limit as in a build), then the build's
    planning step (fabkit.unfolding.plan_with_alternatives: the stacking's plan, or the
    next-best stackings' when it is blocked) and the replay check on the plan in memory; wall
    and CPU seconds of each."""
    from fabkit import pipeline
    from fabkit.checks.replay import folder_from_assembly
    from fabkit.checks.replay import replay as replay_plan
    from fabkit.unfolding import plan_with_alternatives

    row: dict = {"case": f"{name}" + (f" x{subdivide}" if subdivide > 1 else "") + f" k={k}"
                 + (" inexact" if inexact else "") + (" plannable" if plannable else "")}
    try:
        res = pipeline.stack(_surface(name, subdivide), k, exact=not inexact,
                             plannable=plannable)
        b = pipeline.build(res)
    except Exception as exc:  # noqa: BLE001 - a refused stacking is a row of the table
        row["status"] = f"no stacking ({type(exc).__name__}: {str(exc)[:80]})"
        return row
    asm = b.assembly
    row.update(panels=asm.stacking.n, hinges=len(asm.axes), bodies=len(asm.bodies))
    t0, c0 = time.perf_counter(), time.process_time()
    plan, res_u, record, rank, asm = plan_with_alternatives(asm, b._alternatives())
    row.update(seconds=time.perf_counter() - t0, cpu=time.process_time() - c0)
    fc = record.get("forecast") or {}
    row.update(load=fc.get("load"), stuck=fc.get("stuck"),
               spent=record.get("spent_all", record.get("spent")))
    if plan is None and not record.get("blocked"):  # skipped (above the panel limit)
        row.update(status="skipped", first=record.get("note", ""))
        return row
    if plan is None:
        total = res_u.measured.get("hinges")
        blocked = res_u.measured.get("blocked")
        row["opened"] = (f"{total - blocked}/{total}" if isinstance(total, int)
                         and isinstance(blocked, int) else "")
        row.update(status=f"blocked: {blocked} of {total} hinges",
                   work=res_u.measured.get("work"),
                   first=(record.get("blocked") or [record.get("note", "")])[0],
                   tried=len(record.get("alternatives_tried") or []))
        return row
    row["opened"] = f"{len(asm.axes)}/{len(asm.axes)}"
    row.update(status="plan" + (f" (stacking {rank})" if rank else ""), frames=plan.n_frames,
               steps=len(plan.steps), work=plan.stats["work"])
    if replay:
        t1, c1 = time.perf_counter(), time.process_time()
        r = replay_plan(folder_from_assembly(asm, plan))
        row.update(replay="ok" if r.ok else "FAILED", replay_seconds=time.perf_counter() - t1,
                   replay_cpu=time.process_time() - c1,
                   max_step=r.measured.get("max_step_mm"),
                   overlap=r.measured.get("max_overlap_mm3"))
        if not r.ok:
            row["first"] = r.worst[0] if r.worst else ""
    return row


def table(rows: list[dict], commit: str, load: str) -> str:
    lines = [START, "## Motion planning (unfold.json)", "",
             f"`python bench/motion_bench.py` on {commit}, {platform.machine()}, "
             f"{os.cpu_count()} cores, load average at the start {load} (the machine is shared: "
             "wall seconds are under that load; CPU seconds are this process's). Plan: the "
             "build's planning step (`fabkit.unfolding.plan_with_alternatives`: default work "
             "budget, the solver's next-best stackings when the first is blocked); replay: "
             "`checks/replay.py` on the plan in memory (2 mm steps, exact collisions per frame, "
             "the end against the folded state).", "",
             "Forecast: `fabkit.motion.plannability` of the stacking planned (the first one "
             "when none plans): its swing load L (plans were found up to L = 11.24) and "
             "stuck hinges. Work: the planning step's units, all stackings tried (at most "
             "`unfolding.PLAN_WORK`).", "",
             "| case | stacking | panels | bodies | forecast L (stuck) | result | hinges opened "
             "| steps | frames | plan s (CPU) | work | replay | replay s (CPU) | max step mm "
             "| note |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        def f(k, fmt="{}", r=r):
            v = r.get(k)
            return "" if v is None else fmt.format(v)
        kind = "inexact" if " inexact" in r["case"] else "exact"
        fc = "" if r.get("load") is None else f"{r['load']:.2f} ({r.get('stuck')})"
        lines.append(f"| {r['case']} | {kind} | {f('panels')} | {f('bodies')} | {fc} | "
                     f"{r.get('status')} | {f('opened')} | "
                     f"{f('steps')} | {f('frames')} | {f('seconds', '{:.1f}')} "
                     f"({f('cpu', '{:.1f}')}) | {f('spent')} | {f('replay')} | "
                     f"{f('replay_seconds', '{:.1f}')} ({f('replay_cpu', '{:.1f}')}) | "
                     f"{f('max_step')} | {r.get('first', '')} |")
    lines += ["", END]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE.parent / "docs"))
    ap.add_argument("--cases", nargs="*",
                    help="NAME:K[:inexact][:xM][:plannable] entries (default: the targets)")
    ap.add_argument("--poly", action="store_true", help="also the Eden polycubes 100-500, k 2-6")
    ap.add_argument("--no-replay", action="store_true")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.cases:  # NAME:K[:inexact][:xM][:plannable]
        cases = []
        for c in args.cases:
            parts = c.split(":")
            sub = [int(x[1:]) for x in parts[2:] if x.startswith("x")]
            cases.append((parts[0], int(parts[1]), "inexact" in parts[2:],
                          sub[0] if sub else 1, "plannable" in parts[2:]))
    else:
        cases = list(QUICK if args.quick else TARGETS)
        if args.poly:
            cases += [(f"poly{size}-s0", k, True) for size, k in POLY]
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    rows = []
    for name, k, *more in cases:
        r = case(name, k, not args.no_replay, bool(more and more[0]),
                 more[1] if len(more) > 1 else 1, bool(len(more) > 2 and more[2]))
        print(r, flush=True)
        rows.append(r)
    import subprocess

    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=HERE).stdout.strip() or "?"
    doc = Path(args.out) / "fabrication-benchmarks.md"
    text = doc.read_text() if doc.is_file() else "# Fabrication benchmarks\n"
    block = table(rows, commit, load)
    if START in text and END in text:
        text = text[:text.index(START)] + block + text[text.index(END) + len(END) + 1:]
    else:
        text = text.rstrip("\n") + "\n\n" + block
    doc.write_text(text)


if __name__ == "__main__":
    main()
