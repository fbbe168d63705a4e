"""STEP export benchmark: the two STEP files of a build, timed alone -> a block of
docs/fabrication-benchmarks.md (between ``<!-- step-bench start -->`` and ``end``).

For each case: stack and build in this process (not timed), then time the STEP writer of
the build folder (``fabkit.export.run.write_step_files``: the parts' B-reps, stacked.step and
folded.step) and report wall seconds, CPU seconds of this process and of its worker
processes, entities, bytes and solids of stacked.step. ``--label`` names the code measured
(run it once on the old code with ``PYTHONPATH`` pointing there for a before/after table;
rows accumulate in ``--rows`` as JSON; ``--cases ""`` only writes the table of the rows).

Usage: python bench/step_bench.py [--cases mountain-34:2,table-154:5,table-1964:6:inexact]
       [--label after] [--rows /tmp/step-rows.json] [--out docs]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT = "mountain-34:2,table-154:5,table-1964:6:inexact"
START, END = "<!-- step-bench start -->", "<!-- step-bench end -->"


def measure(model: str, k: int, exact: bool) -> dict:
    """Stack, build, then time the STEP files of one case. Returns the row's figures."""
    import fabkit
    from fabkit.export.run import ExportOptions, write_step_files

    b = fabkit.build(fabkit.stack(fabkit.load(model), piles=k, seed=0, exact=exact))
    kinds = len({repr(x.part) for x in b.assembly.bodies})
    with tempfile.TemporaryDirectory() as d:
        own, kids = time.process_time(), resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        written = write_step_files(b, Path(d), ExportOptions())
        wall = time.perf_counter() - t0
        kids2 = resource.getrusage(resource.RUSAGE_CHILDREN)
        text = (Path(d) / "stacked.step").read_text()
    return {"model": model, "piles": k, "exact": exact, "bodies": len(b.assembly.bodies),
            "kinds": kinds, "wall": round(wall, 2), "cpu": round(time.process_time() - own, 2),
            "workers_cpu": round(kids2.ru_utime + kids2.ru_stime - kids.ru_utime
                                 - kids.ru_stime, 2),
            "entities": len(re.findall(r"^#\d+ = ", text, re.M)), "bytes": len(text),
            "solids": written["stacked.step"], "load": os.getloadavg()[0]}


def table(rows: list[dict]) -> str:
    head = ("| code | model | piles | bodies | part kinds | STEP export wall s | CPU s (this "
            "process + workers) | stacked.step entities | MB | load avg |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lines = [head]
    for r in rows:
        lines.append(f"| {r['label']} | {r['model']}{'' if r['exact'] else ' (inexact)'} | "
                     f"{r['piles']} | {r['bodies']} | {r['kinds']} | {r['wall']:.1f} | "
                     f"{r['cpu']:.1f} + {r['workers_cpu'] + 0.0:.1f} | {r['entities']} | "
                     f"{r['bytes'] / 1e6:.1f} | {r['load']:.1f} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", default=DEFAULT)
    ap.add_argument("--label", default="after")
    ap.add_argument("--rows", default=None, help="JSON file the rows accumulate in")
    ap.add_argument("--out", default=None, help="docs folder to write the block into")
    a = ap.parse_args()
    rows = json.loads(Path(a.rows).read_text()) if a.rows and Path(a.rows).exists() else []
    for case in filter(None, a.cases.split(",")):
        model, k, *flag = case.split(":")
        r = measure(model, int(k), exact="inexact" not in flag)
        r["label"] = a.label
        rows.append(r)
        print(json.dumps(r), flush=True)
        if a.rows:
            Path(a.rows).write_text(json.dumps(rows, indent=1))
    if a.out:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=Path(__file__).parent).stdout.strip()
        block = (f"{START}\n## STEP export\n\n`python bench/step_bench.py` ({platform.machine()}, "
                 f"{os.cpu_count()} cores, at {commit}): the STEP writer of the build folder "
                 "alone (B-reps of the part kinds, stacked.step and folded.step), after stacking "
                 "and building in the same process. The load average is the machine's (shared "
                 "by several developers) when the row finished: wall seconds under load are "
                 "upper bounds; CPU seconds are steadier.\n\n" + table(rows) + f"\n{END}")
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
