"""Build-speed benchmark (issue 9.6): whole `fabkit build` runs as a user starts them, timed
with start-up -> a block of docs/fabrication-benchmarks.md (between
``<!-- step-bench start -->`` and ``end``).

Each case is one `fabkit build MODEL --piles K [--inexact] [--no-step] --out TMP` in a fresh
process under ``/usr/bin/time -v`` (wall seconds with start-up, user + system CPU seconds of
the process and its workers, peak resident memory), plus the build's own split from run.json
(stack, build, plan, checks, export) and the size of stacked.step. The machine's load
average is recorded before and after each run: it is shared, so wall seconds taken under load
are upper bounds, and CPU seconds (which do not grow with load much) say what an idle
2-core machine would take at best. Targets: the README build (mountain-34, 2 piles, every
check, STEP, 3MF, STL, report, unfolding plan) under 15 s wall; ~2000 panels (table-1964,
6 piles; it has no exact stacking, so --inexact) build + all checks + STL and 3MF under 60 s,
with STEP under 120 s, peak memory under 4 GiB.

A case is MODEL:K[:FLAG...], FLAG one of inexact, no-step, no-motion, no-report, subM
(``--subdivide M``); the subdivided cases are the ~3300-panel full builds of issue 11.7
(120 s target), e.g. fish-852:6:sub2 (3408 panels).

Usage: python bench/step_bench.py [--cases mountain-34:2,table-1964:6:inexact:no-step,...]
       [--label after] [--rows /tmp/speed-rows.json] [--out docs]
(``--cases ""`` only writes the table of the accumulated rows.)
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
from pathlib import Path

DEFAULT = "mountain-34:2,table-1964:6:inexact:no-step,table-1964:6:inexact"
START, END = "<!-- step-bench start -->", "<!-- step-bench end -->"
GIB = 1024 ** 3


def command(model: str, k: int, flags: list[str], out: str) -> list[str]:
    """The `fabkit build` command line of a case."""
    argv = ["fabkit", "build", model, "--piles", str(k)]
    if "inexact" in flags:
        argv.append("--inexact")
    for flag in flags:
        if flag.startswith("sub"):  # sub2: --subdivide 2
            argv += ["--subdivide", flag[3:]]
    for flag in ("no-step", "no-motion", "no-report"):
        if flag in flags:
            argv.append("--" + flag)
    return [*argv, "--out", out]


def target(model: str, flags: list[str]) -> float | None:
    """The issue's wall-seconds target of a case (None: none)."""
    if model == "mountain-34":
        return 15.0
    if model == "table-1964":
        return 60.0 if "no-step" in flags else 120.0
    if any(f.startswith("sub") for f in flags):  # ~3300 panels (issue 11.7): full build
        return 120.0
    return None


def measure(model: str, k: int, flags: list[str]) -> dict:
    """Run one case under /usr/bin/time -v; returns the row's figures."""
    with tempfile.TemporaryDirectory() as d:
        out = str(Path(d) / "out")
        argv = command(model, k, flags, out)
        load0 = os.getloadavg()[0]
        p = subprocess.run(["/usr/bin/time", "-v", sys.executable, "-m", "fabkit", *argv[1:]],
                           capture_output=True, text=True)
        load1 = os.getloadavg()[0]
        err = p.stderr

        def field(name: str) -> str:
            return re.search(rf"{re.escape(name)}: (.*)", err).group(1).strip()

        wall = 0.0
        for part in field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":"):
            wall = wall * 60 + float(part)
        run = json.loads((Path(out) / "run.json").read_text()) \
            if (Path(out) / "run.json").exists() else {}
        step = Path(out) / "stacked.step"
        return {"model": model, "piles": k, "flags": flags, "command": " ".join(argv[:-2]),
                "exit": p.returncode, "wall": round(wall, 2),
                "cpu": round(float(field("User time (seconds)"))
                             + float(field("System time (seconds)")), 2),
                "rss_mib": round(int(field("Maximum resident set size (kbytes)")) / 1024),
                "timings": run.get("timings", {}),
                "step_mb": round(step.stat().st_size / 1e6, 1) if step.exists() else None,
                "load": [round(load0, 1), round(load1, 1)], "target": target(model, flags)}


def table(rows: list[dict]) -> str:
    head = ("| code | command | exit | wall s (with start-up) | CPU s (user + sys) | target s "
            "| peak MiB | stack / build / plan / checks / export s (run.json) | stacked.step MB "
            "| load avg before, after |\n"
            "|---|---|---:|---:|---:|---:|---:|---|---:|---:|")
    lines = [head]
    for r in rows:
        t = r["timings"]
        split = " / ".join(f"{t[k]:.1f}" if k in t else "-"
                           for k in ("stack", "build", "plan", "checks", "export"))
        tgt = "-" if r["target"] is None else f"{r['target']:.0f}"
        mb = "-" if r["step_mb"] is None else f"{r['step_mb']:.1f}"
        rss = "-" if r.get("rss_mib") is None else str(r["rss_mib"])
        lines.append(f"| {r['label']} | `{r['command']}` | {r['exit']} | {r['wall']:.1f} | "
                     f"{r['cpu']:.1f} | {tgt} | {rss} | {split} | {mb} | "
                     f"{r['load'][0]:.1f}, {r['load'][1]:.1f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default=DEFAULT)
    ap.add_argument("--label", default="after")
    ap.add_argument("--rows", default=None, help="JSON file the rows accumulate in")
    ap.add_argument("--out", default=None, help="docs folder to write the block into")
    ap.add_argument("--note", default="", help="text put under the table (by hand)")
    a = ap.parse_args()
    rows = json.loads(Path(a.rows).read_text()) if a.rows and Path(a.rows).exists() else []
    for case in filter(None, a.cases.split(",")):
        model, k, *flags = case.split(":")
        r = measure(model, int(k), flags)
        r["label"] = a.label
        rows.append(r)
        print(json.dumps(r), flush=True)
        if a.rows:
            Path(a.rows).write_text(json.dumps(rows, indent=1))
    if a.out:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=Path(__file__).parent).stdout.strip()
        block = (f"{START}\n## Build speed (issue 9.6)\n\n`python bench/step_bench.py --out docs`"
                 f" ({platform.machine()}, {os.cpu_count()} cores, table written at {commit}): "
                 "each row one `fabkit build` in a fresh process under `/usr/bin/time -v`, "
                 "wall seconds with start-up, CPU seconds of the process and its workers, "
                 "peak memory; the split is the build's own (run.json). The machine is shared "
                 "by several developers: the load average before and after each run says how "
                 "much of the 2 cores the run had, so wall seconds under load are upper bounds "
                 "and CPU seconds the steadier figure.\n\n" + table(rows)
                 + (f"\n\n{a.note}" if a.note else "") + f"\n{END}")
        doc = Path(a.out) / "fabrication-benchmarks.md"
        text = doc.read_text()
        if START in text:
            text = text[:text.index(START)] + block + text[text.index(END) + len(END):]
        else:
            text = text.rstrip("\n") + "\n\n" + block + "\n"
        doc.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
