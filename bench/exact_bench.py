#!/usr/bin/env python
"""What exactness costs: the solver with and without the exactness rule -> docs/benchmarks.md.

    PYTHONPATH=. /work/venv/bin/python bench/exact_bench.py [--models a,b] [--polys 100,500]
        [--piles 1,2,3] [--torus N] [--ball R --ball-piles 12,24] [--out docs]
        [--save-results FILE] [--render ROWS.json ...]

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

- **The domino accordion** (fabkit.stacking.dominoes, session 5): at a gap of the wrong parity a
  pile continues only over a flat edge, so a pile run is a path whose every other edge is a flat
  domino. For a model whose facets are all even (table-1964; no other built-in) the construction
  is one Hamiltonian cycle alternating dominoes and other edges, folded in a snake over the grid
  (equal pair heights, level-0 side folds flat at r = 1): table-1964 k = 2..6 exact and verified
  (rows above; it had none), every other model unchanged (it returns nothing at once when a
  facet is odd). The table-1964 rows were run this session at load ~10 with `--models table-1964
  --polys "" --piles 2,3,4,5,6 --torus 0 --no-inexact --no-checks` (checks "not run": minutes
  per k); `fabkit build table-1964 --piles 4 --out /tmp/x4 --no-step --no-motion` passes every
  check (solids, stacked, hinge clearance, folded, shape, printable: 0 islands), 147 s CPU / 404
  s wall at load 10. Its trees are chains (avg_chain_norm 0.25 at k = 4, depth 980): H_exact(r)
  of a snake holds few hinges beyond the path itself, so the final tree is hardly bushier than
  the witness. How the cycle is found, and what did not work (table-1964, seed by seed, CPU
  seconds): rotation-extension keeping the alternation (the end may rotate only about a panel at
  its own position parity, and inside a bipartite facet every neighbour has the other parity)
  stalls at 729-1960 of 1964 panels (4 starts, 40 000 rotations); with fixed dominoes no
  rotation is possible in a facet at all (stuck at 142); LKH (elkai) on the 0/1 cost matrix with
  the dominoes fixed: cost 998 against 982 (no alternating tour for that matching) in 17 s CPU;
  CP-SAT AddCircuit on the split graph (each panel a flat and a free end): no answer in 168 s
  CPU (proves table-154 infeasible at once: its odd facets). What works: dominoes per facet
  (Hopcroft-Karp), a blossom matching N of the other edges, so M + N is a 2-factor of
  alternating cycles (219 on table-1964), joined by square moves (two N edges or two parallel
  dominoes of a square in two cycles: 219 -> 24), exchanges of M and N on cycles inside one
  facet, and targeted joins: a square (p, q, y, x) between a small cycle and its neighbour
  becomes joinable once pq and xy are N edges, made so by swapping N (and, for a domino, M)
  along a short alternating cycle (depth 8). Left over at 60 passes: 4-10 cycles (the 2 x 2 leg
  ends: their rim pairs were dominoes); keeping new dominoes off the rims beside facets of <= 8
  panels and 150 passes: 1-4 cycles, seed 5 gives one (1.4 s CPU); the solver tries seeds
  seed..seed+7. A 2-factor with 2-5 cycles does not chain into a path either (each cycle is left
  next to where it was entered). Snake layouts: n cuts x both ways round x pair heights x the 8
  symmetries of pile 1, O(k) each (pile m's poses are the one-pile fold moved by a square
  symmetry, a side fold being the 180-degree fold mirrored); the first two that fit the grid and
  keep room for the level-0 hinges are used, the tree then chosen from H_exact(r). Not done: odd
  facets (tower-462 30, fish-852 72, the polycubes, the ball): a panel of an odd facet can only
  sit at a level-0 junction with r = 0 or at a path end inside a snake, far fewer places than
  odd facets; side-hung leaves and restarted pile segments are next.

- **How this table was run** (the shared machine at load 14-19 throughout, several sessions'
  test suites beside it; the table-1964 rows: above): the built-in models up to table-154,
  poly100/250 and the torus with both solvers; tower-462 k=3..6, poly500/850 k=3..6, fish-852
  k=5/6 and the 822-panel voxel ball (bench/scale_bench.py's r = 6.5, issue 11.7) at k =
  12/16/24 with the exact solver only (`--no-inexact`; the inexact figures of those are in the
  tables above). Refusals marked "the time limit of 60 s cut the run short" are the load's: on a
  quiet machine those solves run all their rounds (single ladder runs, below, do not join
  either).

- **One pile** is impossible when the model has more than two facets (maximal planar regions)
  of odd size: every visit of a pile path to a facet enters and leaves it at steps of one
  parity, so it covers an even number of panels unless it holds one of the path's two ends
  (l-14: 6 odd facets, donut-32: 8, mountain-34: 10, table-154: 14, tower-462: 30, fish-852:
  72; panel-81 (flat) and table-1964 (0 odd facets) are not excluded). The solver says so in
  one line.
- **The side-fold rule** (fabkit.stacking.exactness): a side fold across a 90-degree edge has
  its axis on the axis face, which is up on levels of parity r and down on the others, where
  the hinge's knuckles hang under the panels (the printable check's islands; on level 0 they
  reach under the bed). So 90-degree side folds only on levels of parity r: with the gap rule,
  a panel on a level of the other parity may cross a corner only downwards. The ladder's rungs,
  the walk's side steps, the bridges and H_exact(r) all keep it; since it, every exact stacking
  of the table prints without islands. What it cost (seed 0, against the table of e30f907
  without it): table-154 k=3 no longer stacks (0 of 148 ladder runs join), r = 1 almost never
  joins a model with corners (level 0 may then cross flat edges only: 0 of 24 runs on donut-32
  k=4 and table-154 k=4), so 3 of the 4 runs per seed use r = 0; heights and chains: the table.
- **The exact ladder** (piles grown level by level; a panel hangs on its own pile's panel below
  -- across a corner only at gaps of parity r -- or, by a side fold, on a grid-adjacent pile's
  panel of the same level) joins every small model at k = 2..6, table-154 at k = 4..6. Two
  prunes made table-154 k = 3, 4 possible before the side-fold rule (before: 0 of 48 runs
  joined; after: about 1 in 7 at k = 4): a pocket of unclaimed panels that no live pile top
  touches can never be entered (before, a single-panel test that never fired), and a new top
  cannot serve more dead-end neighbours than its one rail and the open rungs of its level. On
  larger models the walkers
  still strand panels: runs reach 90-95 % of tower-462, 25-60 % of fish-852, 65-77 % of
  table-1964, and chronological backtracking (or jumping back to the stuck pile's own last
  choice, tried: no better) within the node budget does not undo a trap made levels earlier.
- **Large models, tried this session and dropped** (best share of panels placed by single
  ladder runs, seeds 0..7, with the side-fold rule): tower-462 k=4 0-92 % as shipped; with a
  breadth-first sweep order from the start as a tie-break after Warnsdorff 96 %, before it
  92 %; keeping the piles' tops close (3D distance) 81-93 %; 4 or 12 levels more height
  97 / 90 % (not the capacity: the strands); a 6x larger node budget with beam 2 94 %; a
  prune that every unclaimed region fits the piles whose tops touch it 84 %; forbidding small
  pockets (3 or 8 panels) except in the end-game (the 822-panel ball at k=12: 20 % against
  36 %). poly250 k=4 reaches 46-58 %, the 822-panel ball at k=12 36 %, tower-462 at k=6 / 12
  96 / 95 %, fish-852 k=5 10-44 % (4 runs), table-1964 k=6 25-80 % (3 runs), poly100 k=6 77 %
  (60 runs; most die on level 0, whose k panels must form a net in the pile grid's
  directions). Why (snapshots at the deepest point): the k walkers cut the unclaimed surface
  into regions each touched by one pile's top (poly250 k=4 at 36-53 %: 3-4 regions of 12-84
  panels), or, near the end, leave each pile its own pocket (tower-462 k=4 at 440 of 462: 9,
  3, 8 and 2 panels, one pile each, 7 levels left per pile). A greedy level-by-level walk with
  chronological backtracking does not plan where the piles go; a construction that does
  (pile regions and their order first, e.g. a Hamiltonian cycle through a flat matching, cut at
  the odd facets' panels, with the side folds placed where those cuts fall) is the next step.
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
  whose stuck piles start floating segments fixed later by side folds (no run joined).
- **Session 6, odd facets: tried, nothing new exact, not landed** (seed runs, CPU seconds at load
  3-8). (1) *Position fill*: the pile heights fixed first (levels 0 .. h_i - 1, summing to n, so
  the piles stand on the bed whatever the tree), then a depth-first search placing one panel at
  a time, hinged up, down or sideways on a placed one (pose by Eq. 1-5, the parity and side-fold
  rules, a free hinge slot), served in the order: a panel whose neighbours are all placed or a
  position whose neighbours are all filled, then the last panel's walk on (Warnsdorff, then the
  position with the fewest empty neighbours), else a new branch; prunes: a region of unplaced
  panels, or of empty positions, that no hinge can enter any more is lost. It stacks the small
  models (donut-32 k=2 in 8 of 10 runs, panel-81 k=2 6/10, mountain-34 k=2 1/10) but nothing the
  ladder refuses; best panels placed per run (2000-20 000 placements each): poly100 k=2..6 79-93
  of 102 (150 runs at k=6: none), table-154 k=2/3 125/145 of 154, tower-462 k=3 416 of 462 (the
  ladder this session: 0 of 30 runs at each of k=3..6), fish-852 k=6 527 of 852, the torus at
  resolution 24 (1688 panels) k=6 791. Varied without gain: serving one-panel facets first, the
  climb rule of the ladder, filling strictly bottom-up, branches from the lowest level, the hinge
  slots ignored (identical runs: room for hinges is not what blocks), starts in the tower's
  merlons. (2)
  *CP-SAT* (ortools 9.15, one worker; cell, level and turn of each panel as integers, one table
  constraint per hinge kind and direction, one parent per panel, depths against cycles): no
  answer on a 42-panel polycube at k=4 in 30 deterministic seconds per parity (120-150 s wall),
  where the fill finds one at once. (3) *What more than one pile still forces*: every level gap
  of parity != r must be crossed by a flat 180-degree hinge (the tree is connected and side folds
  keep the level), so a pile taller than 2 nu + 2 is impossible when nu is the most disjoint flat
  pairs of the model (one voxel cube, nu = 0: k >= 3); no benchmark model is refused by it at k =
  2..6. (4) *Tiny models*: Eden polycubes of 22-36 panels (6-14 odd facets), 16 fill runs each
  (beam 6, 20 000 placements, both parities): solved at k=2 (piles 11-18 high) 0 of 16 models,
  k=3 3 of 16, k=4 3 of 16, k=6 (4-6 high) 15 of 16. But poly100 gave none even at k = 8..34
  (13 down to 3 levels; best 89 of 102, beam 6 and 20 000 placements at k = 20 and 34): the
  search does not scale with n, so the tiny figures say that short piles are easier, not that
  tall ones are impossible. An exact tree of a model with many one-panel facets is a stack of
  short segments (each such panel ends one: on a level of parity r it may only hang up and
  sideways, on the other only as a leaf on the panel below), every segment entered by a side
  fold whose panel is forced by its neighbour's pose, so a search has to plan hundreds of such
  entries at once; a construction that plans them (as the domino accordion plans its
  junctions) is still missing."""


def run(surface, k: int, exact: bool, checks: bool = True) -> dict:
    """One solve with its figures (``checks``: with the solid checks of :func:`clean`, else
    the checks column says "not run"); never raises."""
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
        out["clean"] = clean(st) if checks else "not run"
    return out


def clean(st) -> str:
    """The stacked, folded, shape and printable checks of the solver's own stacking (fdm-pla,
    no fallback to another stacking): "ok", or which of them failed (printable with its
    islands)."""
    from fabkit.checks.printable import check_printable
    from fabkit.checks.shape import check_shape
    from fabkit.checks.solids import check_folded, check_stacked
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template

    asm = build_assembly(st, load_template("fdm-pla", []))
    bad = []
    for c in (check_stacked(asm), check_folded(asm), check_shape(asm), check_printable(asm)):
        if not c.ok:
            islands = c.measured.get("islands") if c.name == "printable" else None
            bad.append(c.name + (f" ({islands} islands)" if islands else ""))
    return "ok" if not bad else " + ".join(bad) + " failed"


def cell(r: dict, checks: bool = False) -> list[str]:
    if r["status"] == "not run":
        return ["not run"] + ["-"] * (6 if checks else 5)
    if r["status"] != "ok":
        return ["no"] + ["-"] * (5 if checks else 4) + [f"{r['seconds']:.1f}"]
    return (["yes" if r["exact"] else "no"] + ([r.get("clean", "-")] if checks else [])
            + [f"{r['max_height']}/{r['limit']}", str(r["chains"]),
               f"{r['avg_chain_norm']:.4f}", f"{r['position_error']:.4f}",
               f"{r['seconds']:.1f}"])


def render(rows: list[dict], load: tuple[float, float], wall: float) -> str:
    out = [BEGIN, "## Exactness: what it costs (issue 9.1)", "",
           "`solve_tree_stacking(exact=True)` (every 90-degree 180-degree tree hinge across a "
           "level gap of one parity, fabkit.stacking.exactness; constructions: the domino "
           "accordion, fabkit.stacking.dominoes, for models whose facets are all even, else "
           "the exact ladder, fabkit.stacking.ladder) against `exact=False` (the solver as "
           "before), seed 0. "
           "`exact`: the returned tree is exact (for `exact=True` a refusal says no exact "
           "stacking was found, and 'no'); `checks`: the stacked, folded, shape and printable "
           "checks (fdm-pla) of that very stacking, no fallback to another one; `h`: max pile "
           "height / ceil(n/k)+1; `pe`: "
           "position_error; `s`: wall seconds of the solve on a shared 2-core machine, `load`: "
           "its 1-minute load average when the row started "
           f"(load average {load[0]:.1f} at the start, {load[1]:.1f} at the end; "
           f"{wall:.0f} s for the table). Written by `bench/exact_bench.py`.", "",
           "| model | n | k | exact: exact | checks | h | chains | avg_chain_norm | pe "
           "| s | inexact: exact | h | chains | avg_chain_norm | pe | s | load |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append("| " + " | ".join([r["name"], str(r["n"]), str(r["k"])]
                                     + cell(r["exact"], checks=True) + cell(r["inexact"])
                                     + [str(r.get("load", ""))]) + " |")
    joined = sum(r["exact"]["status"] == "ok" for r in rows)
    clean_n = sum(r["exact"].get("clean") == "ok" for r in rows)
    out += ["", f"Exact stackings found: {joined} of {len(rows)} runs ({clean_n} of them "
            "pass the stacked, folded, shape and printable checks); the inexact solver's "
            f"result happened to be exact in "
            f"{sum(r['inexact'].get('exact', False) for r in rows)}. Refusals:", ""]
    out += [f"- {r['name']} k={r['k']}: {r['exact']['reason']}" for r in rows
            if r["exact"]["status"] != "ok"]
    out += ["", NOTES, END]
    return "\n".join(out) + "\n"


def write_block(path: Path, block: str, begin: str = BEGIN, end: str = END) -> None:
    """Replace the block of ``path`` between the markers ``begin`` and ``end`` (or append it)."""
    text = path.read_text() if path.exists() else ""
    if begin in text and end in text:
        a, b = text.index(begin), text.index(end) + len(end)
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


def ball_tasks(r: float, piles: str) -> list:
    """(surface, k) of the voxel ball of radius ``r`` (bench/scale_bench.py's) at each k of
    the comma list ``piles``."""
    from scale_bench import voxel_ball

    from fabkit.surface import surface_from_voxels

    ball = surface_from_voxels(voxel_ball(r), f"ball-r{r:g}")
    return [(ball, int(k)) for k in piles.split(",") if k]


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
    p.add_argument("--ball", type=float, default=0.0, metavar="R",
                   help="also a voxel ball of radius R (bench/scale_bench.py's; 6.5: about 800 "
                        "panels, issue 11.7) at --ball-piles; 0: none")
    p.add_argument("--ball-piles", default="12,16,24")
    p.add_argument("--no-checks", action="store_true",
                   help="skip the solid checks of the exact stackings (minutes each on 2000 "
                        "panels; their column says 'not run')")
    p.add_argument("--no-inexact", action="store_true",
                   help="skip the inexact solves (their columns say 'not run')")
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
    if a.ball:
        tasks += ball_tasks(a.ball, a.ball_piles)
    load0, t0 = os.getloadavg()[0], time.perf_counter()
    rows = []
    for surface, k in tasks:
        row = {"name": surface.name, "n": surface.n_faces, "k": k,
               "load": round(os.getloadavg()[0], 1),
               "exact": run(surface, k, True, checks=not a.no_checks),
               "inexact": {"status": "not run"} if a.no_inexact else run(surface, k, False)}
        rows.append(row)
        print(json.dumps(row), flush=True)
        if a.save_results:
            Path(a.save_results).write_text(json.dumps(rows, indent=1))
    write_block(Path(a.out) / "benchmarks.md",
                render(rows, (load0, os.getloadavg()[0]), time.perf_counter() - t0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
