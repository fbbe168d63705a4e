"""Exact stackings of models with odd facets after ``--subdivide 2`` (issue 9.3).

Usage:
    PYTHONPATH=. /work/venv/bin/python bench/subdivide_bench.py [--models a,b] [--polys 100,500]
        [--piles 2,3,4,5,6] [--torus N] [--ball R] [--no-checks] [--results rows.jsonl]
        [--out docs]

Every model is split 2 x 2 (fabkit.surface.subdivide: the same shape, every facet even) and
stacked with ``exact=True``, seed 0, as bench/exact_bench.py does (its ``run``: solve,
exactness, verify, and the stacked, folded, shape and printable checks of that very stacking
unless --no-checks). Writes the marked subdivide block of docs/benchmarks.md; with --results
the rows are appended to that file (one JSON object a line) and the block shows all of them,
so a matrix can be run in parts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

BEGIN, END = "<!-- subdivide:begin -->", "<!-- subdivide:end -->"
MODELS = ("l-14", "donut-32", "mountain-34", "panel-81", "table-154", "tower-462")


def render(rows: list[dict], load: tuple[float, float], wall: float) -> str:
    from exact_bench import cell

    out = [BEGIN, "## Odd facets: exact after `--subdivide 2` (issue 9.3)", "",
           "Every panel split 2 x 2 (`fabkit.surface.subdivide`; the same shape, panels of half "
           "the edge, every facet even), then `solve_tree_stacking(exact=True)`, seed 0: the "
           "domino accordion (fabkit.stacking.dominoes) with its leftover cycles joined by "
           "CP-SAT window re-solves (fabkit.stacking.windows). `n0`: panels before the split; "
           "columns as in the exact block (`checks`: stacked, folded, shape and printable, "
           "fdm-pla, of that very stacking). "
           f"Load average {load[0]:.1f} at the start, {load[1]:.1f} at the end; {wall:.0f} s "
           "for the table. Written by `bench/subdivide_bench.py`.", "",
           "| model | n0 | n | k | exact | checks | h | chains | avg_chain_norm | pe | s | load |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append("| " + " | ".join([r["name"], str(r["n0"]), str(r["n"]), str(r["k"])]
                                     + cell(r["exact"], checks=True) + [str(r["load"])]) + " |")
    ok = sum(r["exact"]["status"] == "ok" and r["exact"]["exact"] for r in rows)
    out += ["", f"Exact and verified: {ok} of {len(rows)} runs.", ""]
    out += [f"- {r['name']} k={r['k']}: {r['exact']['reason']}" for r in rows
            if r["exact"]["status"] != "ok"]
    return "\n".join(out + [END]) + "\n"


def main(argv=None) -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from exact_bench import ball_tasks, run, torus, write_block
    from run_bench import random_polycube

    from fabkit.surface.models import model
    from fabkit.surface.subdivide import subdivide

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--polys", default="100,250,500")
    p.add_argument("--piles", default="2,3,4,5,6")
    p.add_argument("--torus", type=int, default=0, metavar="N",
                   help="also bench/exact_bench.py's voxelized torus STL at resolution N")
    p.add_argument("--ball", type=float, default=0.0, metavar="R")
    p.add_argument("--results", help="append the rows to this JSON-lines file and show all")
    p.add_argument("--ball-piles", default="12,24")
    p.add_argument("--no-checks", action="store_true")
    p.add_argument("--out", default=str(Path(__file__).parent.parent / "docs"))
    a = p.parse_args(argv)
    ks = [int(x) for x in a.piles.split(",")]
    base = [model(m) for m in a.models.split(",") if m]
    base += [random_polycube(int(s), 0) for s in a.polys.split(",") if s]
    if a.torus:
        base.append(torus(a.torus))
    tasks = [(s, k) for s in base for k in ks]
    if a.ball:
        tasks += ball_tasks(a.ball, a.ball_piles)
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    rows = []
    for s, k in tasks:
        s2 = subdivide(s, 2)
        row = {"name": s.name, "n0": s.n_faces, "n": s2.n_faces, "k": k,
               "load": round(os.getloadavg()[0], 1),
               "exact": run(s2, k, True, checks=not a.no_checks)}
        rows.append(row)
        print(json.dumps(row), flush=True)
        if a.results:
            with open(a.results, "a") as f:
                f.write(json.dumps(row) + "\n")
    if a.results:
        rows = [json.loads(line) for line in Path(a.results).read_text().splitlines() if line]
    block = render(rows, (load0, os.getloadavg()[0]), time.perf_counter() - t0)
    write_block(Path(a.out) / "benchmarks.md", block, BEGIN, END)
    return 0


if __name__ == "__main__":
    sys.exit(main())
