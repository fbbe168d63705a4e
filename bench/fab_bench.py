"""Fabrication benchmark: `fabkit build` on two cases -> docs/fabrication-benchmarks.md.

Runs each case as a separate process (so peak memory is that run's alone), once without STEP
(build + all checks + STL + 3MF) and once with everything, and reads the step timings from
the run folder's run.json. Usage: python bench/fab_bench.py [--out docs]
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = (("mountain-34", 2, "fdm-pla"), ("table-1964", 6, "fdm-pla"))


def run(model: str, k: int, template: str, step: bool, folder: Path) -> dict:
    argv = [sys.executable, "-m", "fabkit", "build", model, "--piles", str(k), "--template",
            template, "--out", str(folder), "--quiet", "--no-report"] + ([] if step else
                                                                          ["--no-step"])
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    info = json.loads((folder / "run.json").read_text()) if (folder / "run.json").is_file() else {}
    return {"exit": proc.returncode, "wall": wall, "peak_mib": max(peak, before) / 1024,
            "timings": info.get("timings", {}), "ok_line": proc.stdout.strip().splitlines()[-1]
            if proc.stdout.strip() else proc.stderr.strip()[-200:]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs"))
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for model, k, tpl in CASES:
            for step in (False, True):
                r = run(model, k, tpl, step, Path(tmp) / f"{model}-{k}-{step}")
                rows.append((model, k, tpl, step, r))
                print(model, k, "with STEP" if step else "no STEP", f"{r['wall']:.1f} s",
                      r["ok_line"], flush=True)
    lines = ["# Fabrication benchmark", "",
             "Written by `bench/fab_bench.py`: `fabkit build` as a separate process per run "
             "(`--no-report`), once with `--no-step` (build + all checks + STL + 3MF) and once "
             "with the STEP exports too. Seconds from the run folder's `run.json`; peak memory "
             "is the largest resident set of the build processes so far.", "",
             f"Machine: {platform.machine()}, Python {platform.python_version()}, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.", "",
             "| model | piles | template | STEP | stack s | build s | checks s | export s | "
             "total s | wall s (with start-up) | peak MiB | result |",
             "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for model, k, tpl, step, r in rows:
        t = r["timings"]
        lines.append(f"| {model} | {k} | {tpl} | {'yes' if step else 'no'} | "
                     + " | ".join(f"{t.get(x, float('nan')):.2f}"
                                  for x in ("stack", "build", "checks", "export", "total"))
                     + f" | {r['wall']:.1f} | {r['peak_mib']:.0f} | {r['ok_line']} |")
    lines += ["", "Targets (fabrication issue): mountain-34 in 2 piles under 15 s for build, "
              "check and export; ~2000 panels at k = 6: build + all stacked-state checks + STL "
              "and 3MF under 60 s, STEP under 120 s, peak memory under 4 GiB. `checks` above "
              "includes the folded-state and motion checks as well as the stacked-state ones.", ""]
    out = Path(args.out) / "fabrication-benchmarks.md"
    out.write_text("\n".join(lines))
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
