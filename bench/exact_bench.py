#!/usr/bin/env python
"""What exactness costs: the solver with and without the exactness rule -> docs/benchmarks.md.

    PYTHONPATH=. /work/venv/bin/python bench/exact_bench.py [--models a,b] [--polys 100,500]
        [--piles 1,2,3] [--out docs] [--save-results FILE]

For every built-in model at k = 1..6 and Eden polycubes (bench/run_bench.py's generator,
seed 0) at k = 2..6 it runs ``solve_tree_stacking(exact=True)`` and ``exact=False`` (seed 0)
and records, for each: refused or not, exact or not (fabkit.stacking.exactness), valid
(``verify_stacking``), max pile height against ceil(n/k) + 1, chains, avg_chain_norm,
position_error and the wall time of the solve. The table replaces the block between the
``<!-- exact:begin -->`` and ``<!-- exact:end -->`` markers of ``<out>/benchmarks.md``
(bench/run_bench.py keeps that block when it rewrites the file). The header says the machine's
load average, since the machine is shared: the seconds are wall time on that machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

BEGIN, END = "<!-- exact:begin -->", "<!-- exact:end -->"
MODELS = ("l-14", "donut-32", "mountain-34", "panel-81", "table-154", "tower-462", "fish-852",
          "table-1964")
POLYS = (100, 250, 500, 1000, 2000)


NOTES = """What fails and why (measured while writing the exact solver, seed 0):

- **Not in this table** (the shared machine ran at load 9-16; the rows above took 23 min):
  tower-462 k=6, fish-852 k=5/6, table-1964 k=6 and polycubes of 1000 and 2000 panels. Their
  exact solves are refused like the rows above (tower-462 k=6 in a separate seed-0 solve;
  single ladder runs on the others end at 25-60 % of fish-852 and 65-77 % of table-1964).
  Refusals marked "the time limit of 60 s cut the run short" are the load's: on a quiet
  machine those solves run all their rounds (and may then still refuse).

- **One pile** is impossible when the model has more than two facets (maximal planar regions)
  of odd size: every visit of a pile path to a facet enters and leaves it at steps of one
  parity, so it covers an even number of panels unless it holds one of the path's two ends
  (l-14: 6 odd facets, donut-32: 8, mountain-34: 10, table-154: 14, tower-462: 30, fish-852:
  72; panel-81 (flat) and table-1964 (0 odd facets) are not excluded). The solver says so in
  one line.
- **The exact ladder** (piles grown level by level; a panel hangs on its own pile's panel below
  -- across a corner only at gaps of parity r -- or, by a side fold, on a grid-adjacent pile's
  panel of the same level) joins every small model at k = 2..6, table-154 at k = 3..6. Two
  prunes made table-154 k = 3, 4 possible (before: 0 of 48 runs joined; after: about 1 in 7
  at k = 4): a pocket of unclaimed panels that no live pile top touches can never be entered
  (before, a single-panel test that never fired), and a new top cannot serve more dead-end
  neighbours than its one rail and the open rungs of its level. On larger models the walkers
  still strand panels: runs reach 90-95 % of tower-462, 25-60 % of fish-852, 65-77 % of
  table-1964, and chronological backtracking (or jumping back to the stuck pile's own last
  choice, tried: no better) within the node budget does not undo a trap made levels earlier.
- **What the parity rule forces.** At a gap of the wrong parity a pile can only continue by a
  flat edge, so the 180-degree hinges there form a matching of flat edges inside the facets
  ("dominoes"); a panel left out of it (at least one per odd facet: table-154 14, tower-462
  30, fish-852 72; tower-462 and fish-852 have 28 and 64 one-panel facets) has its next panel
  up hung by a side fold from a neighbouring pile or ends its pile. With k piles that is many
  side folds at forced places, which the greedy level-by-level choice does not plan for.
- **Room for thick hinges** is a constraint of the search (fabkit.stacking.clearance): every
  tree hinge takes a slot (parent cell, side, gap); the ladder and the final tree choice never
  put two hinges in one slot. Before it, l-14 k=4, donut-32 k=4, mountain-34 k=5/6 and
  table-154 k=5/6 returned exact stackings whose stacked check failed (two side folds across
  one cell boundary meeting in one gap).
- **The old constructions** (accordion, zipper, cycle cut, lockstep) with a parity-aware tree
  growth and the tree chosen from H_exact(r) joined none of l-14, donut-32, mountain-34,
  table-154 at k = 2..6 in any round
  (their pile paths cross corners at both gap parities, about half of them wrong); they stay
  the inexact solver's.
- Tried and dropped: the exact accordion with side steps as a free walk over the pile grid
  (exact on small models at k >= 3 but its piles have holes and raised bottoms, which do not
  print); a reserved flat partner for the next wrong-parity gap (fewer successes); a ladder
  whose stuck piles start floating segments fixed later by side folds (no run joined)."""


def run(surface, k: int, exact: bool) -> dict:
    """One solve with its figures; never raises."""
    from fabkit.errors import FabkitError
    from fabkit.graph import dual_graph
    from fabkit.stacking.exactness import exactness
    from fabkit.stacking.metrics import compute_metrics
    from fabkit.stacking.solver import solve_tree_stacking
    from fabkit.stacking.verify import verify_stacking

    g = dual_graph(surface)
    t0 = time.perf_counter()
    try:
        # hint=False: the seconds are the solve's, not the refusal's search for another k
        st = solve_tree_stacking(surface, k, graph=g, seed=0, exact=exact, hint=False)
    except FabkitError as exc:
        return {"status": "refused", "reason": " ".join(str(exc).split())[:200],
                "seconds": time.perf_counter() - t0}
    sec = time.perf_counter() - t0
    m = compute_metrics(st)
    out = {"status": "ok", "seconds": sec, "exact": exactness(st, g).exact,
           "valid": not verify_stacking(st), "max_height": m["max_height"],
           "limit": math.ceil(surface.n_faces / k) + 1, "chains": m["chains"],
           "avg_chain_norm": m["avg_chain_norm"], "position_error": m["position_error"]}
    if exact:
        out["clean"] = clean(st)
    return out


def clean(st) -> str:
    """The stacked and folded checks of the solver's own stacking (fdm-pla, no fallback to
    another stacking): "ok", or which of them failed."""
    from fabkit.checks.solids import check_folded, check_stacked
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template

    asm = build_assembly(st, load_template("fdm-pla", []))
    bad = [c.name for c in (check_stacked(asm), check_folded(asm)) if not c.ok]
    return "ok" if not bad else " + ".join(bad) + " failed"


def cell(r: dict, checks: bool = False) -> list[str]:
    if r["status"] != "ok":
        return ["no"] + ["-"] * (5 if checks else 4) + [f"{r['seconds']:.1f}"]
    return (["yes" if r["exact"] else "no"] + ([r.get("clean", "-")] if checks else [])
            + [f"{r['max_height']}/{r['limit']}", str(r["chains"]),
               f"{r['avg_chain_norm']:.4f}", f"{r['position_error']:.4f}",
               f"{r['seconds']:.1f}"])


def render(rows: list[dict], load: tuple[float, float], wall: float) -> str:
    out = [BEGIN, "## Exactness: what it costs (issue 9.1)", "",
           "`solve_tree_stacking(exact=True)` (every 90-degree 180-degree tree hinge across a "
           "level gap of one parity, fabkit.stacking.exactness; construction: the exact ladder, "
           "fabkit.stacking.ladder) against `exact=False` (the solver as before), seed 0. "
           "`exact`: the returned tree is exact (for `exact=True` a refusal says no exact "
           "stacking was found, and 'no'); `stacked/folded`: the stacked and folded checks "
           "(fdm-pla) of that very stacking, no fallback to another one; `h`: max pile "
           "height / ceil(n/k)+1; `pe`: "
           "position_error; `s`: wall seconds of the solve on a shared 2-core machine, `load`: "
           "its 1-minute load average when the row started "
           f"(load average {load[0]:.1f} at the start, {load[1]:.1f} at the end; "
           f"{wall:.0f} s for the table). Written by `bench/exact_bench.py`.", "",
           "| model | n | k | exact: exact | stacked/folded | h | chains | avg_chain_norm | pe "
           "| s | inexact: exact | h | chains | avg_chain_norm | pe | s | load |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append("| " + " | ".join([r["name"], str(r["n"]), str(r["k"])]
                                     + cell(r["exact"], checks=True) + cell(r["inexact"])
                                     + [str(r.get("load", ""))]) + " |")
    joined = sum(r["exact"]["status"] == "ok" for r in rows)
    clean_n = sum(r["exact"].get("clean") == "ok" for r in rows)
    out += ["", f"Exact stackings found: {joined} of {len(rows)} runs ({clean_n} of them "
            "stacked and folded clean); the inexact solver's "
            f"result happened to be exact in "
            f"{sum(r['inexact'].get('exact', False) for r in rows)}. Refusals:", ""]
    out += [f"- {r['name']} k={r['k']}: {r['exact']['reason']}" for r in rows
            if r["exact"]["status"] != "ok"]
    out += ["", NOTES, END]
    return "\n".join(out) + "\n"


def write_block(path: Path, block: str) -> None:
    """Replace the marked block of ``path`` (or append it)."""
    text = path.read_text() if path.exists() else ""
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        text = text[:a] + block.rstrip("\n") + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + block
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def torus(resolution: int):
    """The voxelized torus of issue 9.3: trimesh's torus (radii 10 and 4) as an STL, read by
    fabkit's own reader at ``resolution`` panels along its longest side."""
    import tempfile

    import trimesh

    from fabkit.surface.readers import load_surface

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "torus.stl"
        trimesh.creation.torus(major_radius=10, minor_radius=4).export(path)
        return load_surface(str(path), resolution=resolution)


def main(argv=None) -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from run_bench import random_polycube

    from fabkit.surface.models import model

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--polys", default=",".join(map(str, POLYS)))
    p.add_argument("--piles", default="1,2,3,4,5,6")
    p.add_argument("--torus", type=int, default=12, metavar="N",
                   help="also a voxelized torus STL (trimesh, major/minor radius 10/4) at "
                        "resolution N, k = 2..6; 0: none")
    p.add_argument("--out", default=str(Path(__file__).parent.parent / "docs"))
    p.add_argument("--save-results")
    p.add_argument("--load", nargs=2, type=float, metavar=("START", "END"),
                   help="with --render: the load averages noted when the results were run")
    p.add_argument("--wall", type=float, help="with --render: the wall seconds of the runs")
    p.add_argument("--render", nargs="+", metavar="ROWS.json",
                   help="only write the table from saved results (--save-results files)")
    a = p.parse_args(argv)
    if a.render:
        rows = [r for f in a.render for r in json.loads(Path(f).read_text())]
        write_block(Path(a.out) / "benchmarks.md",
                    render(rows, (a.load[0], a.load[1]) if a.load else (0.0, 0.0),
                           a.wall or 0.0))
        return 0
    ks = [int(x) for x in a.piles.split(",")]
    tasks = [(model(m), k) for m in a.models.split(",") if m for k in ks]
    tasks += [(random_polycube(int(s), 0), k) for s in a.polys.split(",") if s
              for k in ks if k >= 2]
    if a.torus:
        tasks += [(torus(a.torus), k) for k in ks if k >= 2]
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    rows = []
    for surface, k in tasks:
        row = {"name": surface.name, "n": surface.n_faces, "k": k,
               "load": round(os.getloadavg()[0], 1),
               "exact": run(surface, k, True), "inexact": run(surface, k, False)}
        rows.append(row)
        print(json.dumps(row), flush=True)
        if a.save_results:
            Path(a.save_results).write_text(json.dumps(rows, indent=1))
    write_block(Path(a.out) / "benchmarks.md",
                render(rows, (load0, os.getloadavg()[0]), time.perf_counter() - t0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
