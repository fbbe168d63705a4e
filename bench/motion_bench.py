"""Motion-planning benchmark: an unfolding plan per model -> docs/fabrication-benchmarks.md.

For each case: the stacking ``fabkit build`` takes (the solver's best whose folded state is
clean, fdm-pla), the assembly, then :func:`fabkit.motion.plan_unfolding` with its default work
budget (timed: the planner only), and, when a plan is found, the replay check of
``checks/replay.py`` on it in memory (timed separately). The table goes into its own section of
docs/fabrication-benchmarks.md (between the ``motion-bench`` markers; the rest of the file is
the fabrication benchmark's).

Usage: python bench/motion_bench.py [--out docs] [--cases NAME ...] [--no-replay] [--quick]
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
           ("table-154", 4), ("tower-462", 3))
POLY = tuple((size, k) for size in (100, 200, 300, 500) for k in (2, 3, 4, 5, 6))
QUICK = (("l-14", 1), ("donut-32", 2))
START, END = "<!-- motion-bench start -->", "<!-- motion-bench end -->"


def _surface(name: str):
    if name.startswith("poly"):
        from run_bench import random_polycube

        size, seed = name[4:].split("-s")
        return random_polycube(int(size), int(seed))
    from fabkit.surface.models import model

    return model(name)


def case(name: str, k: int, replay: bool) -> dict:
    """One model: stacking as the build picks it, plan, replay; figures for the table."""
    from fabkit.checks.replay import folder_from_assembly
    from fabkit.checks.replay import replay as replay_plan
    from fabkit.checks.solids import check_folded
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template
    from fabkit.motion import MotionBlocked, plan_unfolding
    from fabkit.stacking.solver import solve_tree_stacking

    row: dict = {"case": f"{name} k={k}"}
    surface = _surface(name)
    tpl = load_template("fdm-pla")
    alts: list = []
    try:
        st = solve_tree_stacking(surface, k, seed=0, alternatives=alts)
    except Exception as exc:  # noqa: BLE001 - a refused stacking is a row of the table
        row["status"] = f"no stacking ({type(exc).__name__})"
        return row
    asm = build_assembly(st, tpl)
    if not check_folded(asm).ok:
        for alt in alts:
            a2 = build_assembly(alt, tpl)
            if check_folded(a2).ok:
                asm = a2
                break
    row.update(panels=asm.stacking.n, hinges=len(asm.axes), bodies=len(asm.bodies))
    t0 = time.perf_counter()
    try:
        plan = plan_unfolding(asm)
    except MotionBlocked as exc:
        row.update(status=f"blocked: {exc.total - exc.done} of {exc.total} hinges",
                   seconds=time.perf_counter() - t0, work=exc.partial.stats.get("work"),
                   first=exc.blockers[0].line() if exc.blockers else "")
        return row
    row.update(status="plan", seconds=time.perf_counter() - t0, frames=plan.n_frames,
               steps=len(plan.steps), work=plan.stats["work"], order=plan.stats["order"])
    if replay:
        t1 = time.perf_counter()
        r = replay_plan(folder_from_assembly(asm, plan))
        row.update(replay="ok" if r.ok else "FAILED", replay_seconds=time.perf_counter() - t1,
                   max_step=r.measured.get("max_step_mm"),
                   overlap=r.measured.get("max_overlap_mm3"))
        if not r.ok:
            row["first"] = r.worst[0] if r.worst else ""
    return row


def table(rows: list[dict], commit: str, load: str) -> str:
    lines = [START, "## Motion planning (unfold.json)", "",
             f"`python bench/motion_bench.py` on {commit}, {platform.machine()}, "
             f"{os.cpu_count()} cores, load average at the start {load} (the machine is shared: "
             "times are wall seconds of the planner alone, under that load). Plan: "
             "`fabkit.motion.plan_unfolding` with its default work budget; replay: "
             "`checks/replay.py` on the plan in memory (frames, 2 mm steps, manifold3d "
             "collisions, the end against the folded state).", "",
             "| case | panels | bodies | result | steps | frames | planner s | work | replay "
             "| replay s | max step mm | note |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        def f(k, fmt="{}", r=r):
            v = r.get(k)
            return "" if v is None else fmt.format(v)
        lines.append(f"| {r['case']} | {f('panels')} | {f('bodies')} | {r.get('status')} | "
                     f"{f('steps')} | {f('frames')} | {f('seconds', '{:.1f}')} | {f('work')} | "
                     f"{f('replay')} | {f('replay_seconds', '{:.1f}')} | {f('max_step')} | "
                     f"{r.get('first', '')} |")
    lines += ["", END]
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE.parent / "docs"))
    ap.add_argument("--cases", nargs="*", help="NAME:K entries (default: the targets)")
    ap.add_argument("--poly", action="store_true", help="also the Eden polycubes 100-500, k 2-6")
    ap.add_argument("--no-replay", action="store_true")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.cases:
        cases = [(c.split(":")[0], int(c.split(":")[1])) for c in args.cases]
    else:
        cases = list(QUICK if args.quick else TARGETS)
        if args.poly:
            cases += [(f"poly{size}-s0", k) for size, k in POLY]
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
    rows = []
    for name, k in cases:
        r = case(name, k, not args.no_replay)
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
