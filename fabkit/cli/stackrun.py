"""One stacking run as the commands share it: solve, measure against the baseline, write.

Used by ``fabkit stack`` and ``fabkit build`` so that both write the same ``stacking.json``,
``run.json``, pictures and report for the same input, options and seed.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from fabkit import __version__
from fabkit.errors import FabkitError
from fabkit.exchange.stacking_json import write_stacking
from fabkit.graph import dual_graph
from fabkit.progress import Progress
from fabkit.stacking.budget import TimeLimit
from fabkit.stacking.exactness import exactness
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.model import Stacking
from fabkit.stacking.placement import parse_grid
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.surface.quad import QuadSurface

SUMMARY = ("panels", "piles", "pile_heights", "max_height", "ideal_height", "hdn", "chains",
           "avg_chain_norm", "tree_depth", "position_error", "vr", "cr")


def stack_surface(
    surface: QuadSurface,
    piles: int,
    grid: str | None,
    seed: int,
    time_limit: float,
    progress: Progress,
    tree_file: str | None = None,
    alternatives: list[Stacking] | None = None,
    workers: int = 1,
) -> tuple[Stacking, dict]:
    """Solve and measure; returns the stacking (metrics filled in) and the run record.

    ``alternatives`` receives the solver's next-best stackings (see solve_tree_stacking);
    ``workers`` processes run the solver's rounds (the result does not depend on it)."""
    grid_wd = parse_grid(grid, piles) if grid else None
    g = dual_graph(surface)
    t0 = time.perf_counter()
    # the solver counts work; the time limit only cuts it short, and the record says so
    limit = TimeLimit(time_limit)
    if tree_file:
        from fabkit.stacking.tree_bb import stack_given_tree

        st = stack_given_tree(surface, tree_file, graph=g, time_limit=limit,
                              progress=progress)
    else:
        st = solve_tree_stacking(surface, piles, graph=g, grid=grid_wd, seed=seed,
                                 time_limit=limit, progress=progress,
                                 alternatives=alternatives, workers=workers)
    seconds = time.perf_counter() - t0
    with progress.step("figures of merit"):
        st = replace(st, metrics=compute_metrics(st))
    baseline = None
    cut_baseline = False
    if piles > 1 or tree_file:
        base_limit = TimeLimit(time_limit)
        try:
            with progress.step("baseline"):
                base = hamiltonian_stacking(surface, g, seed=seed, time_limit=base_limit)
                baseline = compute_metrics(base)
        except FabkitError:
            baseline = None
        cut_baseline = base_limit.hit
    run = {
        "fabkit": __version__,
        "input": surface.name,
        "options": {"piles": piles, "grid": grid, "seed": seed, "time_limit": time_limit,
                    "tree": tree_file},
        "seconds": round(seconds, 3),
        "time_limit_hit": limit.hit or cut_baseline,
        "metrics": st.metrics,
        "exact": exactness(st, g).as_dict(),
        "baseline": baseline,
        "notes": list(surface.notes),
    }
    return st, run


def write_stack_outputs(folder: Path, st: Stacking, run: dict, pictures: bool = True) -> list[str]:
    """Write stacking.json, run.json and (optionally) pictures + report.html into ``folder``."""
    from fabkit.cli.common import write_json

    write_stacking(st, folder / "stacking.json")
    files = ["stacking.json", "run.json"]
    if pictures:
        from fabkit.report import render_pictures

        files += [Path(p).name for p in render_pictures(st, folder)]
    run = dict(run, files=sorted(files + (["report.html"] if pictures else [])))
    write_json(folder / "run.json", run)
    if pictures:
        from fabkit.report import write_report

        write_report(folder, stacking=st, pictures=False)
    return run["files"]


def summary_lines(st: Stacking, run: dict) -> list[str]:
    """The short human summary of a stacking run."""
    m = st.metrics
    b = run.get("baseline") or {}
    lines = [
        f"{st.surface.name}: {m['panels']} panels in {m['piles']} piles, heights "
        f"{m['pile_heights']} (ideal {m['ideal_height']}), footprint {m['footprint']}",
        f"hdn {m['hdn']}, chains {m['chains']}, avg_chain_norm {m['avg_chain_norm']:.4f}, "
        f"tree_depth {m['tree_depth']}, position_error {m['position_error']:.4f}",
        f"vr {m['vr']:.4f}, cr {m['cr']:.4f}, seconds {run['seconds']:.2f}",
    ]
    if run.get("time_limit_hit"):
        lines.append(f"time limit of {run['options']['time_limit']:g} s hit: the solver was cut "
                     "short, so this stacking may differ from an uncut run (give a longer "
                     "--time-limit for the full, machine-independent answer)")
    if b:
        lines.append(
            f"Hamiltonian baseline: avg_chain_norm {b['avg_chain_norm']:.4f}, tree_depth "
            f"{b['tree_depth']}, position_error {b['position_error']:.4f}, vr {b['vr']:.4f}, "
            f"cr {b['cr']:.4f}")
    return lines
