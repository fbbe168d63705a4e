"""Printer benchmark (issue 11.7): does ``fabkit build`` fit the user's printer?

Four groups of cases, each the whole ``fabkit build`` command as a user runs it (a
subprocess: start-up, stacking, parts, checks, exports), its run folder read back:

- ``presets``: ``fabkit build MODEL --printer NAME`` for every preset (fabkit.printers) and
  every built-in model (``--models`` picks some);
- ``chair``: an 86-panel voxel chair (3 x 3 seat two voxels up on four legs, a back three
  high) with ``--bed 180x180x180``;
- ``ball``: an 822-panel voxel ball (x^2 + y^2 + z^2 <= 6.5^2, the issue's held-out size)
  with ``--bed 256x256x256``, target under 120 s and every check passed; also with
  ``--inexact``, for what the bed gives without exactness, and with ``--subdivide 2`` (its
  facets are odd: 3288 panels, the exact domino snake);
- ``small``: small panels (issue 11.3), ``--panel MM`` with each template on the small models
  (sls-nylon 15 mm, fdm-pla 20 and 12 mm).

Per case: exit code (and the one-line refusal), the piles, grid and panel edge the build
chose, the stack's size and whether it fits, every check's status, wall seconds and the load
average before/after (the machine may be shared; budgets count work, so results do not depend
on it). Writes ``docs/printer-benchmarks.md``.

    PYTHONPATH=. python bench/printer_bench.py [--groups presets,chair,ball,small]
        [--models l-14,...] [--printers prusa-mini,...] [--subdivide tower-462,...]
        [--motion] [--step] [--extra '--workers 1'] [--results rows.jsonl]
        [--out docs/printer-benchmarks.md]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fabkit.printers import PRINTERS
from fabkit.surface.models import MODELS

BALL_RADIUS = 6.5  # 822 panels
BALL_BED = "256x256x256"
BALL_TARGET_S = 120.0
CHAIR_BED = "180x180x180"
SMALL = (("sls-nylon", 15, "l-14", 4), ("sls-nylon", 15, "donut-32", 2),
         ("sls-nylon", 15, "mountain-34", 2), ("sls-nylon", 15, "panel-81", 4),
         ("sls-nylon", 15, "table-154", 5), ("sls-nylon", 15, "table-154", 6),
         ("fdm-pla", 20, "l-14", 4), ("fdm-pla", 20, "donut-32", 2),
         ("fdm-pla", 20, "mountain-34", 2), ("fdm-pla", 20, "panel-81", 4),
         ("fdm-pla", 20, "table-154", 5),
         ("fdm-pla", 12, "mountain-34", 2), ("fdm-pla", 12, "panel-81", 4))
"""(template, panel mm, model, piles) of the ``small`` group."""


def voxel_ball(r: float) -> np.ndarray:
    """Voxels (N, 3) with x^2 + y^2 + z^2 <= r^2 (integer centres)."""
    m = int(math.floor(r)) + 1
    g = np.indices((2 * m + 1,) * 3).reshape(3, -1).T - m
    return g[(g ** 2).sum(axis=1) <= r * r]


def voxel_chair(w: int = 3, d: int = 3, legs: int = 2, back: int = 3) -> np.ndarray:
    """A chair of voxels: a w x d seat ``legs`` voxels up on four corner legs and a back
    ``back`` voxels high along its far edge (3, 3, 2, 3: 86 faces)."""
    v = {(x, y, legs) for x in range(w) for y in range(d)}
    v |= {(x, y, z) for x, y in ((0, 0), (w - 1, 0), (0, d - 1), (w - 1, d - 1))
          for z in range(legs)}
    v |= {(x, d - 1, z) for x in range(w) for z in range(legs + 1, legs + 1 + back)}
    return np.array(sorted(v))


def _load() -> float:
    return os.getloadavg()[0]


def run_case(name: str, source: str, target: list[str], work: Path, motion: bool, step: bool,
             goal: float | None = None) -> dict:
    """One ``fabkit build source target...``; returns the record."""
    out = work / name
    cmd = [sys.executable, "-m", "fabkit", "build", source, *target, "--out", str(out),
           "--no-report", "--quiet"]
    if not motion:
        cmd.append("--no-motion")
    if not step:
        cmd.append("--no-step")
    load0 = _load()
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)  # the build and workers
    rec = {"case": name, "input": source if "/" not in source else Path(source).stem,
           "target": " ".join(target), "wall": wall, "cpu": cpu, "exit": r.returncode,
           "goal": goal,
           "load": (load0, _load()),
           "error": (r.stderr.strip().splitlines() or [""])[-1][:400]}
    if not (out / "run.json").is_file():
        return rec
    run = json.loads((out / "run.json").read_text())
    checks = json.loads((out / "checks.json").read_text())["checks"]
    sc, fit = run.get("scale", {}), run.get("fit") or {}
    rec.update(panels=run["metrics"]["panels"], piles=run["metrics"]["piles"],
               grid=fit.get("grid"), edge=sc.get("panel_edge_mm"),
               thickness=sc.get("panel_thickness_mm"), stack=sc.get("stack_size_mm"),
               fits=sc.get("fits"), plates=sc.get("plates"), clips=sc.get("clips"),
               beside=sc.get("clips_fit_beside"), stack_plates=sc.get("stack_plates"),
               block=sc.get("plate_piles"), joints=sc.get("plate_joints"),
               status={c["name"]: c["status"] for c in checks})
    return rec


def _fits(v) -> str:
    return "-" if v is None else "yes" if v else "NO"


def _plates(r: dict) -> str:
    """Plates, and the clips: how many, beside the stack or not (no bed: "-")."""
    if r.get("fits") is None:
        return "-"
    clips = r.get("clips") or 0
    where = {True: "beside", False: "not all beside"}.get(r.get("beside"), "")
    split = ""
    if (r.get("stack_plates") or 1) > 1:  # plates of whole piles (printers.choose_split)
        w, d = r.get("block") or ("?", "?")
        split = (f"{r['stack_plates']} of piles (at most {w}x{d}), {r.get('joints')} joints; ")
    return f"{r.get('plates')}" + (f" ({split}{clips} {where})" if clips else "")


def _checks(status: dict) -> str:
    bad = [k for k, v in status.items() if v == "failed"]
    finding = [k for k, v in status.items() if v == "finding"]
    text = "FAILED " + ", ".join(bad) if bad else "ok"
    return text + (f" (finding: {', '.join(finding)})" if finding else "")


def render(recs: list[dict], argv: list[str], motion: bool, step: bool) -> str:
    lines = [
        "# Printer benchmark (issue 11.7)",
        "",
        "Generated by `PYTHONPATH=. python bench/printer_bench.py"
        + (" " + " ".join(argv) if argv else "") + "`. Each row is one whole `fabkit build` "
        "command as a user runs it (" + ("with" if motion else "without") + " the motion "
        "check and unfolding plan, " + ("with" if step else "without") + " STEP, no "
        "report); the run folder is read back.",
        "",
        f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}. Load average (1 min) before-after each run: on a shared "
        "machine the same command takes longer but gives the same bytes.",
        "",
        "| case | input | panels | options | exit | piles (grid) | panel mm | stack mm | "
        "fits | plates (clips) | checks | wall s / CPU s | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in recs:
        load = f"{r['load'][0]:.1f}-{r['load'][1]:.1f}"
        goal = r.get("goal")
        met = "" if goal is None else "met" if r["wall"] < goal and r["exit"] == 0 else "NOT met"
        wall = (f"{r['wall']:.1f}" + ("" if goal is None else f" (target < {goal:g}: {met})")
                + (f" / {r['cpu']:.0f}" if r.get("cpu") is not None else ""))
        if "status" not in r:
            lines.append(f"| {r['case']} | {r['input']} | - | `{r['target']}` | {r['exit']}: "
                         f"{r['error'].replace('|', '/')} | | | | | | | {wall} | {load} |")
            continue
        stack = " x ".join(f"{v:.0f}" for v in r["stack"]) if r.get("stack") else "-"
        lines.append(
            f"| {r['case']} | {r['input']} | {r['panels']} | `{r['target']}` | {r['exit']} | "
            f"{r['piles']} ({r.get('grid') or '-'}) | {r['edge']:g} x {r['thickness']:g} | "
            f"{stack} | {_fits(r['fits'])} | {_plates(r)} | {_checks(r['status'])} | {wall} | "
            f"{load} |")
    bad = [r for r in recs if r["exit"] != 0 or "failed" in r.get("status", {}).values()]
    lines += ["", f"Not met: {len(bad)} of {len(recs)} cases" + (":" if bad else ".")]
    for r in bad:
        why = (", ".join(k for k, v in r["status"].items() if v == "failed") + " failed"
               if "status" in r else r["error"].replace("|", "/"))
        lines.append(f"- `fabkit build {r['input']} {r['target']}`: exit {r['exit']}, {why}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--groups", default="presets,chair,ball,small")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--printers", default=",".join(PRINTERS))
    ap.add_argument("--motion", action="store_true", help="also the motion check and plan")
    ap.add_argument("--step", action="store_true", help="also the STEP exports")
    ap.add_argument("--subdivide", default="",
                    help="models (comma-separated) whose preset rows add --subdivide 2 (odd "
                         "facets: the exact refusal names it)")
    ap.add_argument("--results", default=None,
                    help="JSON-lines file of earlier rows: read, appended to, rendered with "
                         "the new ones (a long matrix in parts)")
    ap.add_argument("--extra", default="",
                    help="more `fabkit build` options for every case, e.g. '--workers 1' "
                         "(a shared machine)")
    ap.add_argument("--out", default="docs/printer-benchmarks.md")
    args = ap.parse_args(argv)
    split = set(filter(None, args.subdivide.split(",")))
    groups = set(args.groups.split(","))
    recs = []
    if args.results and Path(args.results).is_file():
        recs = [json.loads(line) for line in Path(args.results).read_text().splitlines()
                if line.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        cases: list[tuple] = []
        if "chair" in groups:
            path = work / "chair-86.txt"
            np.savetxt(path, voxel_chair(), fmt="%d")
            cases.append(("chair", str(path), ["--bed", CHAIR_BED], None))
        if "ball" in groups:
            path = work / "ball-822.txt"
            np.savetxt(path, voxel_ball(BALL_RADIUS), fmt="%d")
            cases.append(("ball", str(path), ["--bed", BALL_BED], BALL_TARGET_S))
            # its facets are odd: exact only after --subdivide 2 (3288 panels)
            cases.append(("ball-x2", str(path), ["--bed", BALL_BED, "--subdivide", "2"],
                          BALL_TARGET_S))
            # what the same bed gives when exactness is not asked for (thin-panel trees: the
            # shape check then measures how far the thick panels miss the shape)
            cases.append(("ball-inexact", str(path), ["--bed", BALL_BED, "--inexact"], None))
        if "small" in groups:
            for tpl, edge, model, k in SMALL:
                cases.append((f"{model}@{tpl}-{edge:g}", model,
                              ["--piles", str(k), "--panel", f"{edge:g}", "--template", tpl],
                              None))
        if "presets" in groups:
            for model in args.models.split(","):
                for name in args.printers.split(","):
                    extra = ["--subdivide", "2"] if model in split else []
                    cases.append((f"{model}{'x2' if extra else ''}@{name}", model,
                                  ["--printer", name, *extra], None))
        for name, source, target, goal in cases:
            rec = run_case(name, source, [*target, *args.extra.split()], work, args.motion,
                           args.step, goal)
            print(json.dumps({k: v for k, v in rec.items() if k != "error"}), flush=True)
            recs.append(rec)
            if args.results:
                with open(args.results, "a") as f:
                    f.write(json.dumps(rec) + "\n")
            # the table so far after every case: a long run cut short keeps its rows
            Path(args.out).write_text(render(recs, argv, args.motion, args.step))
    Path(args.out).write_text(render(recs, argv, args.motion, args.step))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
