#!/usr/bin/env python
"""Benchmark of tree stacking (paper Sec. 5, Figs. 12-15 and 17) -> docs/benchmarks.md + plots.

Run it from a source checkout, in either of two ways (same options, same output)::

    /work/venv/bin/python bench/run_bench.py [--quick] [--out docs] [--jobs N]
    fabkit bench [--quick] [--out docs] [--jobs N]

What it runs:

- every built-in model (``fabkit.surface.models.list_models()``) at k = 1 (the Hamiltonian
  baseline) and k = 2..6 piles; each run records the wall time of the solve, the spec's
  figures of merit (``compute_metrics``) and whether ``verify_stacking`` finds no violation.
  ``SolverFailed`` (and ``InputError`` for an impossible k) is a *refusal*; any other
  exception is a *crash*; a stacking with violations is *invalid*. None of them stops the
  benchmark.
- random polycubes: voxels grown from (0, 0, 0) by Eden growth (a random face neighbour of a
  random voxel of the polycube, ``numpy.random.default_rng(seed)``, seeds 0..4) until the
  surface has about 250, 500, 1000 and 2000 faces, at k = 2..6.

It writes ``<out>/benchmarks.md`` (tables in the layout of the paper's figures, the per-run
table, the refusals, the targets of the tree-stacking issue with the measured figure next to
each) and ``<out>/bench-{vr,cr,chain,position-error,seconds}.png``. ``--quick`` (models of at
most 81 faces, k = 1..3, one small polycube) is the smoke test used by tests/test_bench.py.

Deterministic: fixed seeds everywhere (solver seed 0, polycube seeds 0..4, position-error
seed 0), so the same solver gives the same figures; only the seconds, the memory and the
header vary. Runtime of the full run: see the header of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
DEFAULT_OUT = REPO / "docs"

PILES = (1, 2, 3, 4, 5, 6)
"""k of the model runs; k = 1 is the Hamiltonian baseline (one pile)."""
TREE_PILES = (2, 3, 4, 5, 6)
POLY_SIZES = (250, 500, 1000, 2000)
"""Approximate face counts of the random polycubes."""
POLY_SEEDS = (0, 1, 2, 3, 4)
SOLVER_SEED = 0
TIME_LIMIT: float | None = None
"""No wall-clock limit per run by default (the solver's budgets count work, so the tables do
not depend on the machine's load, issue 12.5); ``--time-limit S`` cuts runs short."""
KEPT_BLOCK = re.compile(r"<!-- ([\w-]+):begin -->.*?<!-- \1:end -->", re.S)
"""A block of docs/benchmarks.md written by hand or by another script (the chain experiments
of issue 12.2, bench/plannable_bench.py, bench/exact_bench.py, bench/subdivide_bench.py),
between its ``<!-- name:begin -->`` and ``<!-- name:end -->`` markers: every one is kept, in
its order, when the file is rewritten."""
"""Seconds given to each solve (the solver's own budget)."""

QUICK_MAX_FACES = 81
QUICK_PILES = (1, 2, 3)
QUICK_POLY_SIZES = (100,)
QUICK_POLY_SEEDS = (0,)

# Targets of the tree-stacking issue.
CHAIN_TARGET = ("fish-852", 5, 0.0235)
"""fish-852 at k = 5: avg_chain_norm <= 0.0235 (half of the paper's ~0.047, Sec. 5.1.1)."""
CHAIN_POLY = (850, 5)
"""Issue 12.2: Eden polycubes of about 850 faces (seeds POLY_SEEDS) at k = 5 against the same
avg_chain_norm target, and position_error at most half of their one-pile baseline (k = 1,
also run)."""
TIME_TARGETS = (("table-1964", 6, 10.0), ("fish-852", 5, 10.0))
"""(model, k, seconds): the solve must finish under that many seconds."""

FIGURES = (
    # (metric key, title, paper figure, plot file, log scale)
    ("vr", "Volume ratio VR (Eq. 7, tau = 0.05)", "Fig. 12", "bench-vr.png", False),
    ("cr", "Compact ratio CR (Eq. 8, tau = 0.05)", "Fig. 13", "bench-cr.png", False),
    ("avg_chain_norm", "Average chain length, normalised by n", "Fig. 14", "bench-chain.png",
     True),
    ("position_error", "Position error (panel units, N(0, 0.01 rad) hinge noise)", "Fig. 15",
     "bench-position-error.png", True),
    ("cpu", "CPU time of the solve (s, one process; the load does not change it)", "Fig. 17",
     "bench-seconds.png", True),
)

STATUSES = ("ok", "refused", "crash", "invalid", "bad input")
"""Run outcomes: verified tree, SolverFailed, exception, verify violations, input not valid."""

RUN_FIELDS = ("panels", "max_height", "ideal_height", "vr", "cr", "hdn", "avg_chain_norm",
              "tree_depth", "position_error")


# --------------------------------------------------------------------------------------------
# Inputs


def random_polycube_voxels(target_faces: int, seed: int) -> np.ndarray:
    """Voxels (N, 3) of a random polycube grown from (0, 0, 0) (Eden growth).

    Each step picks a random voxel already in the polycube and a random face direction
    (``default_rng(seed)``) and adds that neighbour if it is empty, until the exposed faces
    (6 per voxel minus 2 per shared face) reach ``target_faces``: compact random blobs. (A
    random *walk* instead grows one-voxel-thin branching tubes, whose surfaces often have no
    Hamiltonian path at all -- LKH finds none on several at 500 faces -- so neither the
    baseline nor the per-pile paths exist there; the closing notes of the tree-stacking issue
    give those measurements.) Enclosed cavities, filled later by ``surface_from_voxels``, may
    make the final surface a little smaller. Cost: O(steps).
    """
    rng = np.random.default_rng(seed)
    steps = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)])
    grown = [(0, 0, 0)]
    filled = {grown[0]}
    faces = 6
    while faces < target_faces:
        base = grown[int(rng.integers(len(grown)))]
        d = steps[int(rng.integers(6))]
        cur = (base[0] + int(d[0]), base[1] + int(d[1]), base[2] + int(d[2]))
        if cur in filled:
            continue
        shared = sum((cur[0] + int(s[0]), cur[1] + int(s[1]), cur[2] + int(s[2])) in filled
                     for s in steps)
        filled.add(cur)
        grown.append(cur)
        faces += 6 - 2 * shared
    return np.array(sorted(filled), dtype=np.int64)


def random_polycube(target_faces: int, seed: int):
    """The QuadSurface of :func:`random_polycube_voxels`, named ``poly<target>-s<seed>``."""
    from fabkit.surface import surface_from_voxels

    name = f"poly{target_faces}-s{seed}"
    return surface_from_voxels(random_polycube_voxels(target_faces, seed), name)


# --------------------------------------------------------------------------------------------
# One run


def run_one(surface, k: int, time_limit: float | None = TIME_LIMIT, seed: int = SOLVER_SEED,
            solve: Callable | None = None) -> dict:
    """Solve ``surface`` with ``k`` piles, measure and verify; never raises (except Ctrl-C).

    Returns a record: ``status`` is ``ok``, ``refused`` (SolverFailed / InputError),
    ``crash`` (any other exception in solve, metrics or verify) or ``invalid`` (violations);
    ``reason`` says why when not ok; ``seconds`` is the wall time of the solve alone; the
    figures of merit of :data:`RUN_FIELDS` are present when a stacking was produced.
    """
    from fabkit.errors import InputError, SolverFailed
    from fabkit.stacking.metrics import compute_metrics
    from fabkit.stacking.solver import solve_tree_stacking
    from fabkit.stacking.verify import verify_stacking

    solve = solve or solve_tree_stacking
    rec: dict = {"name": surface.name, "panels": int(surface.n_faces), "k": k,
                 "status": "ok", "reason": ""}
    t0 = time.perf_counter()
    c0 = time.process_time()  # the solve runs in this process (one worker): its CPU seconds
    try:
        st = solve(surface, k, seed=seed, time_limit=time_limit)
    except (SolverFailed, InputError) as exc:
        rec.update(status="refused", reason=_one_line(exc),
                   seconds=time.perf_counter() - t0)
        return rec
    except Exception as exc:  # noqa: BLE001 - a crash is recorded, not fatal
        rec.update(status="crash", reason=f"{type(exc).__name__}: {_one_line(exc)}",
                   seconds=time.perf_counter() - t0, traceback=traceback.format_exc())
        return rec
    rec["seconds"] = time.perf_counter() - t0
    rec["cpu"] = time.process_time() - c0
    try:
        m = compute_metrics(st)
        rec.update({f: m[f] for f in RUN_FIELDS})
        violations = verify_stacking(st)
    except Exception as exc:  # noqa: BLE001
        rec.update(status="crash", reason=f"metrics/verify: {type(exc).__name__}: "
                   f"{_one_line(exc)}", traceback=traceback.format_exc())
        return rec
    if violations:
        rec.update(status="invalid", reason=f"{len(violations)} violation(s), first: "
                   f"{_one_line(violations[0])}")
    return rec


def _one_line(x) -> str:
    s = " ".join(str(x).split())
    return s if len(s) <= 300 else s[:297] + "..."


# --------------------------------------------------------------------------------------------
# The plan and its execution


def plan(quick: bool) -> list[tuple]:
    """Every run as a task ``("model", name, k)``, ``("poly", size, seed, k)`` or (issue 12.2
    target only) ``("chain", size, seed, k)``, in order."""
    from fabkit.surface.models import list_models

    models = [(n, f) for n, f, _ in list_models()]
    if quick:
        models = [(n, f) for n, f in models if f <= QUICK_MAX_FACES]
    piles = QUICK_PILES if quick else PILES
    tree_piles = tuple(k for k in piles if k >= 2)
    tasks: list[tuple] = [("model", n, k) for n, _ in models for k in piles]
    sizes, seeds = (QUICK_POLY_SIZES, QUICK_POLY_SEEDS) if quick else (POLY_SIZES, POLY_SEEDS)
    tasks += [("poly", size, s, k) for size in sizes for s in seeds for k in tree_piles]
    if not quick:
        tasks += [("chain", CHAIN_POLY[0], s, k) for s in seeds for k in (1, CHAIN_POLY[1])]
    return tasks


_SURFACES: dict = {}


def _surface(task: tuple):
    key = task[:-1]
    if key not in _SURFACES:
        if len(_SURFACES) > 4:
            _SURFACES.clear()
        if task[0] == "model":
            from fabkit.surface.readers import load_surface

            _SURFACES[key] = load_surface(task[1])
        else:
            _SURFACES[key] = random_polycube(task[1], task[2])
    return _SURFACES[key]


def execute(task: tuple, time_limit: float | None = TIME_LIMIT) -> dict:
    """Run one task of :func:`plan`; an error building the input is recorded as a crash, an
    input surface that breaks the spec's model rules (``validate``) as ``bad input`` (not
    solved: ``verify`` would reject any stacking of it)."""
    group = task[0]
    extra = {"group": group}
    if group in ("poly", "chain"):
        extra.update(size=task[1], seed=task[2])
    try:
        surface = _surface(task)
    except Exception as exc:  # noqa: BLE001
        name = task[1] if group == "model" else f"poly{task[1]}-s{task[2]}"
        return {**extra, "name": name, "panels": 0, "k": task[-1], "status": "crash",
                "reason": f"input: {type(exc).__name__}: {_one_line(exc)}", "seconds": 0.0}
    from fabkit.errors import InputError
    from fabkit.surface import validate

    try:
        validate(surface)  # the spec's model rules; a broken input is not the solver's doing
    except InputError as exc:
        return {**extra, "name": surface.name, "panels": int(surface.n_faces), "k": task[-1],
                "status": "bad input", "reason": _one_line(exc), "seconds": 0.0}
    return {**extra, **run_one(surface, task[-1], time_limit)}


def run_all(tasks: Sequence[tuple], jobs: int = 1, time_limit: float | None = TIME_LIMIT,
            log: Callable[[str], None] | None = None) -> list[dict]:
    """Execute ``tasks`` (in this process, or in ``jobs`` worker processes); results in order."""
    log = log or (lambda s: None)
    results: list[dict | None] = [None] * len(tasks)

    def note(i: int, r: dict) -> None:
        results[i] = r
        done = sum(x is not None for x in results)
        what = r["status"] if r["status"] == "ok" else f"{r['status']}: {r['reason'][:90]}"
        log(f"[{done:3d}/{len(tasks)}] {r['name']} ({r['panels']} faces) k={r['k']}: "
            f"{r.get('seconds', 0.0):.2f} s {what}")

    if jobs <= 1:
        for i, t in enumerate(tasks):
            note(i, execute(t, time_limit))
        return results  # type: ignore[return-value]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("fork" if sys.platform == "linux" else None)
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        futures = {pool.submit(execute, t, time_limit): i for i, t in enumerate(tasks)}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                r = fut.result()
            except (BrokenProcessPool, Exception) as exc:  # noqa: BLE001 - worker died
                t = tasks[i]
                name = t[1] if t[0] == "model" else f"poly{t[1]}-s{t[2]}"
                r = {"group": t[0], "name": name, "panels": 0, "k": t[-1], "status": "crash",
                     "reason": f"worker: {type(exc).__name__}: {_one_line(exc)}",
                     "seconds": 0.0}
                if t[0] in ("poly", "chain"):
                    r.update(size=t[1], seed=t[2])
            note(i, r)
    return results  # type: ignore[return-value]


# --------------------------------------------------------------------------------------------
# Machine and environment


def machine_info() -> dict:
    """nproc, CPU model (/proc/cpuinfo), Python, numpy, the git commit of the checkout."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:
        nproc = os.cpu_count() or 1
    commit = "unknown"
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain",
                                "--untracked-files=no", "--", "fabkit"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        commit = (commit or "unknown") + (" (fabkit/ modified)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return {"nproc": nproc, "cpu": cpu, "python": platform.python_version(),
            "numpy": np.__version__, "platform": platform.platform(), "commit": commit}


def peak_memory_mib() -> tuple[float, float]:
    """Peak resident memory (ru_maxrss, MiB) of this process and of its largest child."""
    scale = 1024.0 if sys.platform != "darwin" else 1024.0 * 1024.0  # KiB on Linux
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / scale
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / scale
    return me, kids


# --------------------------------------------------------------------------------------------
# Report


def _fmt(v, key: str = "") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if key in ("seconds", "cpu"):
            return f"{v:.2f}" if v >= 0.01 else f"{v:.3f}"
        return f"{v:.4g}"
    return str(v)


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], align: str = "") -> list[str]:
    align = align or "l" + "r" * (len(header) - 1)
    sep = ["---:" if a == "r" else "---" for a in align]
    out = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return out


def _cell(r: dict | None, key: str) -> str:
    if r is None:
        return "-"
    if key == "seconds" and r["status"] == "ok":
        return _fmt(r["seconds"], key)
    if r["status"] != "ok":
        return r["status"]
    return _fmt(r.get(key), key)


def _col_name(k: int) -> str:
    return "Hamiltonian" if k == 1 else f"{k} piles"


def evaluate_targets(models: list[dict], polys: list[dict],
                     chains: Sequence[dict] = ()) -> list[tuple[str, str, str]]:
    """The issue's targets (a)-(e) as (target, measured, verdict) rows, and issue 12.2's
    chain target (f) on fish-852 and the ~850-face polycubes ``chains``."""
    rows: list[tuple[str, str, str]] = []
    tree_runs = [r for r in models if r["k"] >= 2] + polys
    by = {s: [r for r in tree_runs if r["status"] == s] for s in STATUSES}
    n_models = len({r["name"] for r in models})
    n_polys = len({r["name"] for r in polys})
    ok = not by["crash"] and not by["invalid"] and not by["bad input"]
    rows.append((
        "(a) every model and random polycube up to 2000 faces at k = 2..6: one verified tree "
        "or a refusal",
        f"{len(tree_runs)} runs ({n_models} models, {n_polys} polycubes): "
        f"{len(by['ok'])} verified trees, {len(by['refused'])} refusals, "
        f"{len(by['crash'])} crashes, {len(by['invalid'])} invalid stackings, "
        f"{len(by['bad input'])} on input surfaces that break the model rules",
        "met" if ok else "NOT met" + (" (only bad input surfaces)" if not by["crash"]
                                      and not by["invalid"] else ""),
    ))
    over = [r for r in models + polys if r["status"] == "ok"
            and r["max_height"] > math.ceil(r["panels"] / r["k"]) + 1]
    worst = max((r["max_height"] - math.ceil(r["panels"] / r["k"])
                 for r in models + polys if r["status"] == "ok"), default=None)
    rows.append((
        "(b) max pile height <= ceil(n/k) + 1",
        (f"worst excess over ceil(n/k): {worst}; " if worst is not None else "")
        + (f"{len(over)} over: " + ", ".join(f"{r['name']} k={r['k']} "
                                             f"({r['max_height']} vs {r['ideal_height']})"
                                             for r in over[:12])
           if over else "no run over"),
        "met" if not over else "NOT met",
    ))
    name, k, target = CHAIN_TARGET
    r = _find(models, name, k)
    if r is None:
        rows.append((f"(c) {name} at k={k}: avg_chain_norm <= {target}", "not run", "-"))
    elif r["status"] != "ok":
        rows.append((f"(c) {name} at k={k}: avg_chain_norm <= {target}",
                     f"{r['status']}: {r['reason']}", "NOT met"))
    else:
        v = r["avg_chain_norm"]
        rows.append((f"(c) {name} at k={k}: avg_chain_norm <= {target} (paper ~0.047)",
                     f"{v:.4g} ({v * r['panels']:.1f} panels per chain)",
                     "met" if v <= target else "NOT met"))
    worse, missing = [], []
    for r in models:
        if r["k"] < 2:
            continue
        h = _find(models, r["name"], 1)
        if r["status"] != "ok":
            missing.append(f"{r['name']} k={r['k']} ({r['status']})")
        elif h is None or h["status"] != "ok":
            missing.append(f"{r['name']} k={r['k']} (no Hamiltonian baseline)")
        elif not r["position_error"] < h["position_error"]:
            worse.append(f"{r['name']} k={r['k']} ({r['position_error']:.4g} vs "
                         f"{h['position_error']:.4g})")
    rows.append((
        "(d) position_error below the Hamiltonian baseline on every model (k = 2..6)",
        ("not below: " + ", ".join(worse) if worse else "below on every tree produced")
        + ("; no tree to compare: " + ", ".join(missing) if missing else ""),
        "met" if not worse and not missing else
        ("met where a tree exists" if not worse else "NOT met"),
    ))
    rows.extend(_chain_rows(models, chains))
    for name, k, limit in TIME_TARGETS:
        r = _find(models, name, k)
        label = f"(e) {name} at k={k} under {limit:g} s"
        if r is None:
            rows.append((label, "not run", "-"))
        elif r["status"] != "ok":
            rows.append((label, f"{r['status']} after {r['seconds']:.2f} s", "NOT met"))
        elif "cpu" in r:
            # one process: on an idle machine the solve's wall time is about its CPU time
            rows.append((label, f"{r['seconds']:.2f} s wall under the load of the run, "
                         f"{r['cpu']:.2f} s CPU (one process)",
                         "met (CPU)" if r["cpu"] < limit else "NOT met"))
        else:
            rows.append((label, f"{r['seconds']:.2f} s",
                         "met" if r["seconds"] < limit else "NOT met"))
    return rows


def _chain_rows(models: list[dict], chains: Sequence[dict]) -> list[tuple[str, str, str]]:
    """(f) issue 12.2: avg_chain_norm <= the target and position_error <= half the one-pile
    baseline's, on fish-852 and on each ~850-face polycube at k = CHAIN_POLY[1]."""
    _, k, target = CHAIN_TARGET
    cases = [(CHAIN_TARGET[0], _find(models, CHAIN_TARGET[0], k),
              _find(models, CHAIN_TARGET[0], 1))]
    for name in dict.fromkeys(r["name"] for r in chains):
        cases.append((name, _find(list(chains), name, k), _find(list(chains), name, 1)))
    if len(cases) == 1 and not chains:
        return []
    parts, met = [], True
    for name, r, base in cases:
        if r is None or base is None or r["status"] != "ok" or base["status"] != "ok":
            parts.append(f"{name}: no stacking or no baseline")
            met = False
            continue
        ok = r["avg_chain_norm"] <= target and r["position_error"] <= base["position_error"] / 2
        met &= ok
        parts.append(f"{name} ({r['panels']}): {r['avg_chain_norm']:.4g}, position_error "
                     f"{r['position_error']:.3g} vs {base['position_error']:.3g} / 2"
                     f"{'' if ok else ' (not met)'}")
    return [(f"(f) issue 12.2, k={k}: avg_chain_norm <= {target} and position_error <= half "
             "the one-pile baseline, on fish-852 and Eden polycubes of about "
             f"{CHAIN_POLY[0]} faces", "; ".join(parts), "met" if met else "NOT met")]


def _find(runs: list[dict], name: str, k: int) -> dict | None:
    return next((r for r in runs if r["name"] == name and r["k"] == k), None)


def render_markdown(results: list[dict], info: dict, quick: bool, wall: float,
                    memory: tuple[float, float], time_limit: float | None, jobs: int,
                    plots: Sequence[str]) -> str:
    """The whole of docs/benchmarks.md as a string."""
    models = [r for r in results if r["group"] == "model"]
    polys = [r for r in results if r["group"] == "poly"]
    chains = [r for r in results if r["group"] == "chain"]
    names = list(dict.fromkeys(r["name"] for r in models))
    piles = sorted({r["k"] for r in models})
    L: list[str] = []
    cmd = "fabkit bench" + (" --quick" if quick else "") + (f" --jobs {jobs}" if jobs > 1 else "")
    L += ["# Benchmarks: tree stacking against the Hamiltonian baseline", "",
          f"Written by `bench/run_bench.py` (`{cmd}`; also "
          "`/work/venv/bin/python bench/run_bench.py`). Paper: Sec. 5, Figs. 12-15 and 17. "
          "Figures of merit as named in `shared/spec/stacking-format.md`; tau = 0.05, "
          "position error over 16 trials, seed 0. Deterministic: solver seed "
          f"{SOLVER_SEED}, polycube seeds {', '.join(map(str, POLY_SEEDS))}; only the seconds "
          "and this header change between runs of the same solver.", ""]
    if quick:
        L += ["**Quick mode** (smoke test): models of at most "
              f"{QUICK_MAX_FACES} faces, k = {QUICK_PILES[0]}..{QUICK_PILES[-1]}, "
              "one small polycube. Not the full benchmark.", ""]
    L += _table(["", ""], [
        ["date (UTC)", time.strftime("%Y-%m-%d %H:%M", time.gmtime())],
        ["commit", f"`{info['commit']}`"],
        ["machine", f"{info['nproc']} CPU(s), {info['cpu']}"],
        ["platform", info["platform"]],
        ["Python / numpy", f"{info['python']} / {info['numpy']}"],
        ["worker processes", str(jobs)],
        ["solver time limit per run", "none (work budgets only)" if time_limit is None
         else f"{time_limit:g} s"],
        ["runs", str(len(results))],
        ["wall time of the benchmark", f"{wall:.1f} s ({wall / 60:.1f} min)"],
        ["load average (1 min) at start / end",
         " / ".join(f"{x:.1f}" for x in info.get("load", ())) or "-"],
        ["peak memory (ru_maxrss)", f"{memory[0]:.0f} MiB (this process)"
         + (f", {memory[1]:.0f} MiB (largest worker)" if jobs > 1 else "")],
    ], align="ll")
    L += ["", "## Targets of the tree-stacking issue", ""]
    L += _table(["target", "measured", "verdict"],
                [list(t) for t in evaluate_targets(models, polys, chains)], align="lll")
    L += ["", "## Figures of merit per model (rows = models, columns = piles)", "",
          "A cell says `refused` where the solver raised SolverFailed (see *Refusals*), "
          "`crash`, `invalid` or `bad input` where a run failed (see *Failures*).", ""]
    for key, title, fig, png, _log in FIGURES:
        L += [f"### {title} ({fig})", ""]
        rows = [[n] + [_cell(_find(models, n, k), key) for k in piles] for n in names]
        L += _table(["model"] + [_col_name(k) for k in piles], rows)
        if png in plots:
            L += ["", f"![{title}]({png})"]
        L += [""]
    L += ["### Max pile height / ideal ceil(n/k)", ""]
    rows = []
    for n in names:
        row = [n]
        for k in piles:
            r = _find(models, n, k)
            row.append("-" if r is None else r["status"] if r["status"] != "ok"
                       else f"{r['max_height']} / {r['ideal_height']}")
        rows.append(row)
    L += _table(["model"] + [_col_name(k) for k in piles], rows)
    L += ["", "### High-degree nodes (HDN, panels with 3 or 4 hinges)", ""]
    rows = [[n] + [_cell(_find(models, n, k), "hdn") for k in piles] for n in names]
    L += _table(["model"] + [_col_name(k) for k in piles], rows)

    L += ["", "## Random polycubes", "",
          "Voxels grown from (0, 0, 0) by Eden growth (a random face neighbour of a random "
          "voxel of the polycube, `numpy.random.default_rng(seed)`), stopped at about the "
          "target number of faces; "
          f"{len(set(r.get('seed') for r in polys))} seeds per size. A cell: connected / "
          "refused (median seconds of the solves); failed runs (crash, invalid, bad input; "
          "see *Failures*) are counted after a `+`.", ""]
    sizes = sorted({r["size"] for r in polys})
    tree_piles = sorted({r["k"] for r in polys})
    rows = []
    for size in sizes:
        runs = [r for r in polys if r["size"] == size]
        faces = sorted({r["panels"] for r in runs})
        row = [str(size), f"{faces[0]}..{faces[-1]}" if faces else "-"]
        for k in tree_piles:
            rk = [r for r in runs if r["k"] == k]
            ok = sum(r["status"] == "ok" for r in rk)
            ref = sum(r["status"] == "refused" for r in rk)
            bad = len(rk) - ok - ref
            solved = [r["seconds"] for r in rk if r["status"] in ("ok", "refused", "invalid")]
            med = f" ({statistics.median(solved):.2f} s)" if solved else ""
            row.append(f"{ok} / {ref}" + (f" +{bad}" if bad else "") + med)
        rows.append(row)
    L += _table(["faces (target)", "faces (actual)"] + [f"{k} piles" for k in tree_piles], rows)

    L += ["", "## Refusals", ""]
    refused = [r for r in results if r["status"] == "refused"]
    if refused:
        L += [f"{len(refused)} run(s) refused (SolverFailed):", ""]
        L += [f"- {r['name']} ({r['panels']} faces) k={r['k']} after {r['seconds']:.2f} s: "
              f"{r['reason']}" for r in refused]
    else:
        L += ["None."]
    L += ["", "## Failures (crashes, invalid stackings, bad input surfaces)", ""]
    failed = [r for r in results if r["status"] in ("crash", "invalid", "bad input")]
    if failed:
        L += [f"- **{r['status']}** {r['name']} ({r['panels']} faces) k={r['k']}: {r['reason']}"
              for r in failed]
    else:
        L += ["None: every stacking produced passed `verify_stacking`."]

    header = ["model", "panels", "k", "seconds", "max height / ideal", "vr", "cr", "hdn",
              "avg_chain_norm", "tree_depth", "position_error", "verify"]

    def full_rows(runs: list[dict]) -> list[list[str]]:
        out = []
        for r in runs:
            if r["status"] == "ok" or "vr" in r:
                out.append([r["name"], str(r["panels"]), str(r["k"]), _fmt(r["seconds"],
                            "seconds"), f"{r['max_height']} / {r['ideal_height']}",
                            _fmt(r["vr"]), _fmt(r["cr"]), str(r["hdn"]),
                            _fmt(r["avg_chain_norm"]), str(r["tree_depth"]),
                            _fmt(r["position_error"]),
                            "OK" if r["status"] == "ok" else r["status"]])
            else:
                out.append([r["name"], str(r["panels"]), str(r["k"]),
                            _fmt(r.get("seconds", 0.0), "seconds")]
                           + ["-"] * 7 + [f"{r['status']}: {r['reason']}"])
        return out

    L += ["", "## All model runs", ""]
    L += _table(header, full_rows(models), align="lrrrrrrrrrrl")
    L += ["", "## All polycube runs", "", "<details><summary>"
          f"{len(polys)} runs</summary>", ""]
    L += _table(header, full_rows(polys), align="lrrrrrrrrrrl")
    L += ["", "</details>", ""]
    return "\n".join(L)


def write_plots(results: list[dict], out: Path) -> list[str]:
    """Grouped bar charts like the paper's (models on x, one bar per k); returns file names.

    Refused or failed runs get no bar but an ``x`` on the axis. Log scale for the chain
    length, position error and seconds (as in Figs. 14, 15 and 17).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = [r for r in results if r["group"] == "model"]
    names = list(dict.fromkeys(r["name"] for r in models))
    piles = sorted({r["k"] for r in models})
    if not names:
        return []
    written = []
    colours = plt.get_cmap("viridis")(np.linspace(0.05, 0.9, len(piles)))
    width = 0.8 / len(piles)
    x = np.arange(len(names))
    for key, title, fig, png, log in FIGURES:
        f, ax = plt.subplots(figsize=(max(6.0, 1.25 * len(names)), 4.0), dpi=110)
        for j, k in enumerate(piles):
            vals, miss = [], []
            for i, n in enumerate(names):
                r = _find(models, n, k)
                v = None
                if r is not None and r["status"] == "ok":
                    v = r["seconds"] if key == "seconds" else r.get(key)
                if v is None or (log and v <= 0):
                    vals.append(np.nan)
                    miss.append(i)
                else:
                    vals.append(float(v))
            pos = x - 0.4 + width * (j + 0.5)
            ax.bar(pos, vals, width, color=colours[j],
                   label="Hamiltonian stacking" if k == 1 else f"Tree stacking in {k} piles")
            for i in miss:
                ax.annotate("x", (pos[i], 0), xycoords=("data", "axes fraction"),
                            ha="center", va="bottom", fontsize=7, color="crimson")
        if log:
            ax.set_yscale("log")
        ax.set_xticks(x, [n.title() for n in names], rotation=20, fontsize=8)
        ax.set_title(f"{title} ({fig}; x = refused or failed)", fontsize=9)
        ax.grid(axis="y", alpha=0.3, which="both" if log else "major")
        ax.legend(fontsize=7, ncol=2)
        f.tight_layout()
        f.savefig(out / png, metadata={"Software": None})
        plt.close(f)
        written.append(png)
    return written


# --------------------------------------------------------------------------------------------
# Entry point


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """The benchmark's options (shared by this script and ``fabkit bench``)."""
    p = parser or argparse.ArgumentParser(
        prog="run_bench.py", description="Tree stacking benchmark -> benchmarks.md + plots.")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke test: models of at most {QUICK_MAX_FACES} faces, k = 1..3, "
                   "one small polycube (seconds, not minutes)")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT,
                   help="folder for benchmarks.md and bench-*.png (default: the checkout's "
                   "docs/)")
    p.add_argument("--jobs", type=int, default=1,
                   help="worker processes (default 1; more runs in parallel but makes the "
                   "seconds less comparable)")
    p.add_argument("--time-limit", type=float, default=TIME_LIMIT,
                   help="cut each solve short after S seconds (default: no limit, the "
                   "solver's work budgets only, so the tables do not depend on the load)")
    p.add_argument("--no-plots", action="store_true", help="write the markdown only")
    p.add_argument("--save-results", type=Path, default=None, metavar="FILE",
                   help="also write the raw per-run records as JSON to FILE")
    p.add_argument("--from-results", type=Path, default=None, metavar="FILE",
                   help="do not solve: re-render the report from a --save-results FILE")
    return p


def run(args: argparse.Namespace, log: Callable[[str], None] | None = None) -> dict:
    """Run the benchmark for parsed ``args``; writes the files and returns a summary dict."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.from_results:
        saved = json.loads(Path(args.from_results).read_text())
        results, wall = saved["results"], saved["wall"]
        memory = tuple(saved.get("memory_mib", peak_memory_mib()))
        info = saved.get("machine", machine_info())
    else:
        tasks = plan(args.quick)
        load0 = os.getloadavg()[0]
        results = run_all(tasks, jobs=max(1, args.jobs), time_limit=args.time_limit, log=log)
        wall = time.perf_counter() - t0
        memory, info = peak_memory_mib(), machine_info()
        info["load"] = [load0, os.getloadavg()[0]]
        if args.save_results:
            Path(args.save_results).write_text(json.dumps(
                {"wall": wall, "memory_mib": memory, "machine": info, "results": results},
                indent=1,
                sort_keys=True) + "\n")
    plots: list[str] = []
    if not args.no_plots:
        try:
            plots = write_plots(results, out)
        except Exception as exc:  # noqa: BLE001 - the tables matter more than the pictures
            if log:
                log(f"plots failed: {type(exc).__name__}: {exc}")
    md = render_markdown(results, info, args.quick, wall, memory,
                         args.time_limit, max(1, args.jobs), plots)
    old = out / "benchmarks.md"
    text = old.read_text() if old.exists() else ""
    for block in KEPT_BLOCK.finditer(text):
        md = md.rstrip("\n") + "\n\n" + block.group(0) + "\n"
    tmp = out / ".benchmarks.md.tmp"
    tmp.write_text(md)
    os.replace(tmp, out / "benchmarks.md")
    counts = {s: sum(r["status"] == s for r in results) for s in STATUSES}
    return {"markdown": str(out / "benchmarks.md"), "plots": [str(out / p) for p in plots],
            "runs": len(results), "seconds": round(wall, 1), **counts,
            "targets": [list(t) for t in evaluate_targets(
                [r for r in results if r["group"] == "model"],
                [r for r in results if r["group"] == "poly"],
                [r for r in results if r["group"] == "chain"])]}


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    summary = run(args, log=lambda s: print(s, file=sys.stderr, flush=True))
    print(f"wrote {summary['markdown']} ({summary['runs']} runs in {summary['seconds']} s: "
          f"{summary['ok']} ok, {summary['refused']} refused, {summary['crash']} crashes, "
          f"{summary['invalid']} invalid, {summary['bad input']} bad input)")
    for t, m, v in summary["targets"]:
        print(f"  {v:8s} {t}: {m}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    sys.exit(main())
