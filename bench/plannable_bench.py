#!/usr/bin/env python
"""Plannability as a solver constraint (issue 12.3): what it changes, what it costs.

For each case (model, k, exact or ``--inexact``) the solver runs twice, seed 0, one worker:
without the constraint (``plannable=False``, the default) and with it (``--plannable``:
fabkit.stacking.plannable, the candidates ranked by the score first, the final tree avoiding
turning side folds). Per run: whether the stacking is exact (fabkit.stacking.exactness), the
plannability score (pile pieces entered by a turning side fold; "plannable" = 0), the
avg_chain_norm, position_error and max pile height, and the CPU seconds of the solve; whether
the two stackings are byte-identical. With ``--plan NAME:K[:inexact] ...`` those cases are
also built (fdm-pla) and their returned stacking alone is planned by the build's planner
(:func:`fabkit.unfolding.plan_for_build`, default work budget, no fallback to the next-best
stackings): hinges opened of all; the stacking with the constraint is planned only when it
differs.

Writes the block between the ``plannable`` markers of docs/benchmarks.md (bench/run_bench.py
keeps it). Usage::

    python bench/plannable_bench.py [--out docs] [--quick] [--plan CASE ...]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

SMALL = ("l-14", "donut-32", "mountain-34", "panel-81", "table-154")
POLYS = ("poly100-s0", "poly250-s0", "poly500-s0")
KS = (2, 3, 4, 5, 6)
QUICK = (("l-14", 2, False), ("donut-32", 2, True))
START, END = "<!-- plannable:begin -->", "<!-- plannable:end -->"


def _surface(name: str):
    if name.startswith("poly"):
        from run_bench import random_polycube

        size, seed = name[4:].split("-s")
        return random_polycube(int(size), int(seed))
    from fabkit.surface.models import model

    return model(name)


def solve(surface, g, k: int, inexact: bool, plannable: bool) -> dict:
    """One solve and its figures (a refusal is a row too)."""
    from fabkit import pipeline
    from fabkit.errors import FabkitError
    from fabkit.kinematics import poses_of
    from fabkit.motion.plannability import plannability
    from fabkit.stacking.exactness import exactness
    from fabkit.stacking.filedata import stacking_to_dict
    from fabkit.stacking.plannable import turning_side_folds

    c0 = time.process_time()
    try:
        r = pipeline.stack(surface, k, exact=not inexact, plannable=plannable, workers=1)
    except FabkitError as exc:
        return {"status": "refused", "cpu": time.process_time() - c0, "why": str(exc)[:60]}
    st, m = r.stacking, r.metrics
    cpu = time.process_time() - c0
    f = plannability(st, g)
    return {"status": "ok", "cpu": cpu, "result": r, "load": f.load, "stuck": len(f.stuck),
            "likely": f.likely,
            "exact": exactness(st, g).exact,
            "score": turning_side_folds(g, poses_of(st.stacked), st.tree),
            "chain": m["avg_chain_norm"], "pe": m["position_error"],
            "h": f"{m['max_height']}/{-(-surface.n_faces // k) + 1}",
            "bytes": json.dumps(stacking_to_dict(st), sort_keys=True)}


def plan(result) -> str:
    """Hinges opened of all by the build's planner on ``result``'s stacking alone."""
    from fabkit import pipeline
    from fabkit.unfolding import plan_for_build

    b = pipeline.build(result)
    p, res, _ = plan_for_build(b.assembly)
    total = len(b.assembly.axes)
    if p is not None:
        return f"plan {total}/{total}"
    blocked = res.measured.get("blocked")
    return f"{total - blocked}/{total}" if isinstance(blocked, int) else "blocked"


def cases(quick: bool) -> list[tuple[str, int, bool]]:
    if quick:
        return list(QUICK)
    out = [(m, k, inexact) for m in SMALL for inexact in (False, True) for k in KS]
    return out + [(p, k, True) for p in POLYS for k in KS]


def row_text(name, n, k, inexact, a, b, planned) -> str:
    def part(r):
        if r["status"] != "ok":
            return f"refused | - | - | - | - | - | {r['cpu']:.1f}"
        return (f"{'yes' if r['exact'] else 'no'} | {r['load']:.1f}/{r['stuck']}"
                f"{' likely' if r['likely'] else ''} | {r['score']} | {r['chain']:.4f} | "
                f"{r['pe']:.4f} | {r['h']} | {r['cpu']:.1f}")
    same = ("same" if a["status"] == b["status"] == "ok" and a["bytes"] == b["bytes"]
            else "-" if a["status"] != "ok" and b["status"] != "ok" else "changed")
    pa, pb = planned if planned else ("", "")
    return (f"| {name} | {n} | {k} | {'inexact' if inexact else 'exact'} | {part(a)} | "
            f"{part(b)} | {same} | {pa} | {pb} |")


def summary(rows) -> list[str]:
    lines = []
    for kind, sel in (("exact", False), ("inexact", True)):
        rs = [(a, b) for _, _, _, inexact, a, b, _ in rows if inexact == sel]
        if not rs:
            continue
        for label, i in (("without", 0), ("with", 1)):
            got = [r[i] for r in rs if r[i]["status"] == "ok"]
            ex = sum(1 for r in got if r["exact"])
            pl = sum(1 for r in got if r["likely"])
            nostuck = sum(1 for r in got if r["stuck"] == 0)
            zero = sum(1 for r in got if r["score"] == 0)
            mean = sum(r["load"] for r in got) / max(1, len(got))
            lines.append(f"- {kind} runs, {label} the constraint: {len(got)} of {len(rs)} "
                         f"stacked; exact {ex}/{len(rs)}; plannable by the forecast (likely) "
                         f"{pl}/{len(rs)}, no stuck hinge {nostuck}/{len(rs)}, mean swing load "
                         f"{mean:.1f}; no turning side fold {zero}/{len(rs)}")
        changed = sum(1 for a, b in rs if a["status"] == b["status"] == "ok"
                      and a["bytes"] != b["bytes"])
        lines.append(f"- {kind}: {changed} of {len(rs)} stackings changed by the constraint")
    return lines


def block(rows, commit: str, load0: str, load1: str, wall: float) -> str:
    head = [START, "## Plannability inside the search (issue 12.3)", "",
            f"Written by `bench/plannable_bench.py` on `{commit}` ({platform.machine()}, "
            f"{os.cpu_count()} cores, load average {load0} at the start, {load1} at the end, "
            f"{wall:.0f} s). Each case solved twice, seed 0, one worker: without the "
            "constraint (the default) and with `--plannable` (`pipeline.stack(plannable=True)`: "
            "the candidates ranked first by the motion planner's forecast, "
            "fabkit.motion.plannability (stuck hinges, swing load), the final tree of the "
            "usable hinges the better by it of the chain tree and the one avoiding turning side "
            "folds, fabkit.stacking.plannable). `exact`: the stacking keeps the thick-panel "
            "rule (fabkit.stacking.exactness; exact runs refuse otherwise); `forecast`: swing "
            "load / stuck hinges, `likely` when no hinge is stuck and the load is at most 11.24 "
            "(the highest load a plan was found at); `tsf`: tree hinges that are turning "
            "(90-degree) side folds; `h`: max pile height / ceil(n/k)+1; `s`: CPU seconds of "
            "the solve. `plan`: the build's planner (fdm-pla, default work budget) on that "
            "stacking alone, hinges opened of all (blank: not run; `same`: the stacking did not "
            "change).", "",
            "| model | n | k | mode | exact | forecast | tsf | avg_chain_norm | pe | h | s | "
            "+plannable: exact | forecast | tsf | avg_chain_norm | pe | h | s | stacking | "
            "plan | +plannable: plan |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
            "---|"]
    body = [row_text(*r) for r in rows]
    return "\n".join(head + body + [""] + summary(rows) + ["", END]) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE.parent / "docs"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--plan", nargs="*", default=[], help="NAME:K or NAME:K:inexact")
    ap.add_argument("--cases", nargs="*", help="NAME:K[:inexact] (default: all)")
    args = ap.parse_args()
    from fabkit.graph import dual_graph

    want_plan = {(c.split(":")[0], int(c.split(":")[1]), c.endswith(":inexact"))
                 for c in args.plan}
    todo = ([(c.split(":")[0], int(c.split(":")[1]), c.endswith(":inexact"))
             for c in args.cases] if args.cases else cases(args.quick))
    load0 = f"{os.getloadavg()[0]:.1f}"
    t0 = time.perf_counter()
    rows = []
    graphs: dict = {}
    for name, k, inexact in todo:
        if name not in graphs:
            s = _surface(name)
            graphs[name] = (s, dual_graph(s))
        s, g = graphs[name]
        a = solve(s, g, k, inexact, False)
        b = solve(s, g, k, inexact, True)
        planned = None
        if (name, k, inexact) in want_plan and a["status"] == "ok":
            pa = plan(a["result"])
            pb = ("same" if b["status"] == "ok" and b["bytes"] == a["bytes"]
                  else plan(b["result"]) if b["status"] == "ok" else "-")
            planned = (pa, pb)
        rows.append((name, s.n_faces, k, inexact, a, b, planned))
        print(row_text(*rows[-1]), flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=HERE).stdout.strip() or "?"
    text = block(rows, commit, load0, f"{os.getloadavg()[0]:.1f}", time.perf_counter() - t0)
    doc = Path(args.out) / "benchmarks.md"
    old = doc.read_text() if doc.is_file() else ""
    if START in old and END in old:
        old = old[:old.index(START)] + text + old[old.index(END) + len(END) + 1:]
    else:
        old = old.rstrip("\n") + "\n\n" + text
    doc.write_text(old)


if __name__ == "__main__":
    main()
