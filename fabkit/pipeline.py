"""The fabkit pipeline as a library: load -> stack -> build -> check -> export.

Every decision of a run lives here, so that ``fabkit stack``/``fabkit build`` and a Python
script get the same result for the same input, options and seed::

    surface = fabkit.load("mountain-34")
    result = fabkit.stack(surface, piles=2, seed=0)   # StackResult: stacking, metrics, baseline
    build = fabkit.build(result, template="fdm-pla")  # Build: assembly in the stacked state
    report = build.check()                            # ChecksReport: ok / finding / failed
    files = build.export("out")                       # the build folder, written atomically

- :func:`stack`: tree stacking (paper Sec. 4; k = 1 Hamiltonian stacking), its figures of merit
  (spec ``stacking-format.md``), the one-pile Hamiltonian baseline (k > 1), the solver's
  next-best stackings (:attr:`StackResult.alternatives`) and the run record (``run.json``).
- :func:`build`: the template's solids of the best stacking whose folded 3D state is clean
  (single-axis thick hinges can make two panels meet across a cut edge, README "known limit");
  the first of the alternatives that folds cleanly, else the best one.
- :meth:`Build.check`: every check of ``fabkit.checks.run.CHECKS``; a check fails the build
  only when its status is ``failed`` (``finding`` is reported, not a failure).
- :meth:`Build.export`, :meth:`StackResult.export`: the writers of ``fabkit.export.run``.

Where to add things (docs/DEVELOPING.md, "Extending a build"): a check -> ``checks.run.CHECKS``;
a file of the build folder -> ``export.run.BUILD_WRITERS``; a computed part of a build (the
unfolding plan, printer fit) -> a field of :class:`Build` filled in :func:`build`.

This module imports only light modules at load time: ``fabkit --help`` and refused options
stay fast (the solver, manifold3d, build123d and matplotlib are imported where used).
"""

from __future__ import annotations

import math
import os
import re
import shlex
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from fabkit.errors import FabkitError, InputError
from fabkit.parse import parse_int
from fabkit.progress import SILENT, Progress

if TYPE_CHECKING:
    from fabkit.checks.run import ChecksReport
    from fabkit.checks.solids import CheckResult
    from fabkit.fabrication.assembly import Assembly
    from fabkit.fabrication.template import Template
    from fabkit.motion.plan import Plan
    from fabkit.printers import Bed
    from fabkit.stacking.model import Stacking
    from fabkit.surface.quad import QuadSurface

DEFAULT_MODEL = "mountain-34"
DEFAULT_TEMPLATE = "fdm-pla"
DEFAULT_TIME_LIMIT: float | None = None
"""No wall-clock limit by default: every search stops on its own work budget, so the answer
is the same on any machine (issue 12.5); ``--time-limit S`` cuts a run short and says so."""
STACKINGS_TRIED = 4
"""How many of the solver's best stackings :func:`build` tries for a clean folded state."""


# --- load ------------------------------------------------------------------------------------
def load(source: str | Path, pitch: float | None = None,
         resolution: int | None = None, subdivide: int = 1) -> QuadSurface:
    """The validated surface of a built-in model name or an input file.

    ``pitch`` (mm per panel edge) or ``resolution`` (panels along the longest side) voxelize
    a triangle mesh; ``subdivide`` = m splits every panel into m x m (the same shape; m = 2
    makes every facet even, fabkit.surface.subdivide). The surface remembers how it was read
    (``surface.origin``), so that a run's command line can be rerun. Raises InputError (one
    line) for bad input. Cost: reading plus O(F m^2) (see
    ``fabkit.surface.readers.load_surface``).
    """
    from fabkit.surface.limits import MAX_PANELS
    from fabkit.surface.readers import load_surface
    from fabkit.surface.subdivide import check_subdivide
    from fabkit.surface.subdivide import subdivide as split

    check_subdivide(subdivide)
    surface = load_surface(source, pitch=pitch, resolution=resolution)
    if subdivide > 1:
        if surface.n_faces * subdivide ** 2 > MAX_PANELS:
            raise InputError(f"--subdivide {subdivide}: {surface.n_faces} panels would become "
                             f"{surface.n_faces * subdivide ** 2}, more than {MAX_PANELS}; "
                             "give a smaller M or a coarser model")
        surface = split(surface, subdivide)
    return replace(surface, origin={"source": _input_arg(source), "pitch": pitch,
                                    "resolution": resolution, "subdivide": subdivide})



def _input_arg(source: str | Path) -> str:
    """How a rerun names the input: a built-in model by name, a file by its absolute path."""
    from fabkit.surface.models import MODELS

    if isinstance(source, str) and source.lower() in MODELS:
        return source.lower()
    return os.path.abspath(str(source))


# --- stack -----------------------------------------------------------------------------------
def check_stack_options(piles: int | str, seed: int = 0, grid: str | None = None,
                        time_limit: float | None = DEFAULT_TIME_LIMIT,
                        pitch: float | None = None,
                        resolution: int | None = None, workers: int | None = None,
                        max_height: int | None = None,
                        subdivide: int = 1) -> tuple[int, int] | None:
    """Refuse impossible options before any work (InputError); returns the parsed grid
    (None for no grid, or for ``piles="auto"``, whose grid is checked once k is known)."""
    if max_height is not None and max_height < 1:
        raise InputError(f"--max-height {max_height}: must be at least 1 level")
    from fabkit.surface.subdivide import check_subdivide

    check_subdivide(subdivide)
    if piles == "auto":
        if max_height is None:
            raise InputError("--piles auto: needs the height limit; give --max-height N "
                             "(levels)")
        check_stack_options(1, seed, None, time_limit, pitch, resolution, workers)
        return None
    _check_numbers(piles, seed, time_limit, pitch, resolution, workers)
    if not grid:
        return None
    w, d = parse_grid(grid, piles)
    if max(w, d) > piles:  # k piles use at most k rows and k columns
        raise InputError(f"--grid {grid}: a side longer than the {piles} piles "
                         "leaves rows no pile can use; give sides of at most --piles")
    return w, d


def _check_numbers(piles: int, seed: int, time_limit: float | None, pitch: float | None,
                   resolution: int | None, workers: int | None) -> None:
    """InputError for the first number option out of its range."""
    if piles < 1:
        raise InputError(f"--piles {piles}: must be at least 1")
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}: must be at least 1")
    if time_limit is not None and not (time_limit > 0 and math.isfinite(time_limit)):
        raise InputError(f"--time-limit {time_limit}: must be a positive number of seconds "
                         "(leave it out for no limit)")
    if pitch is not None and not pitch > 0:
        raise InputError(f"--pitch {pitch}: must be a positive length in mm")
    if resolution is not None and resolution < 1:
        raise InputError(f"--resolution {resolution}: must be at least 1")
    if seed < 0:
        raise InputError(f"--seed {seed}: must be a whole number >= 0")


def pile_count(surface: QuadSurface, piles: int | str, max_height: int | None = None) -> int:
    """k for ``surface``: ``"auto"`` -> the fewest piles whose bound ceil(n/k) + 1 fits
    ``max_height`` levels (stacking.partition.choose_piles); a given k is checked against
    ``max_height`` (InputError when its piles may be higher). Cost: O(1) per k tried."""
    n = surface.n_faces
    if piles == "auto":
        from fabkit.stacking.partition import choose_piles

        check_stack_options("auto", max_height=max_height)
        return choose_piles(surface, max_height)
    if max_height is not None:
        high = n if piles == 1 else -(-n // piles) + 1
        if high > max_height:
            raise InputError(f"--max-height {max_height}: {piles} piles of {n} panels "
                             f"may reach {high} levels; use --piles auto or more piles")
    return int(piles)


def parse_grid(text: str, k: int) -> tuple[int, int]:
    """``--grid WxD`` as (W, D), checked to hold k piles; InputError otherwise."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text or "")
    if not m:
        raise InputError(f"--grid {text!r}: expected W x D, for example 2x2 or 3x1")
    w, d = (parse_int(g, f"--grid {text[:40]}", "give sides of at most --piles")
            for g in m.groups())
    if w < 1 or d < 1:
        raise InputError(f"--grid {text}: both sides must be at least 1")
    if w * d < k:
        raise InputError(f"--grid {text}: {w * d} cells cannot hold {k} piles; "
                         f"use a grid of at least {k} cells or fewer --piles")
    return w, d


@dataclass
class StackResult:
    """One stacking run: the stacking T_s, Q_s and what was measured.

    ``metrics``: the spec's figures of merit of ``stacking``; ``baseline``: the same figures
    of the one-pile Hamiltonian stacking (None for k = 1 or when no Hamiltonian path was
    found); ``alternatives``: the solver's next-best distinct stackings in rank order;
    ``seconds``: wall time of the solve (varies between runs, so kept out of stacking.json).
    """

    stacking: Stacking
    metrics: dict
    baseline: dict | None
    alternatives: list[Stacking]
    seconds: float
    piles: int
    seed: int = 0
    grid: str | None = None
    time_limit: float | None = DEFAULT_TIME_LIMIT  # None: no limit (work budgets only)
    tree: str | None = None
    max_height: int | None = None
    time_limit_hit: bool = False  # the time limit cut the solver or baseline short
    exact: dict = field(default_factory=dict)  # stacking.exactness of ``stacking``
    inexact: bool = False  # the solver was allowed trees that are not exact (--inexact)
    plannable: bool = False  # plannability was a constraint of the search (--plannable)
    exports: dict = field(default_factory=dict)  # {file: count} of the last export

    @property
    def surface(self) -> QuadSurface:
        return self.stacking.surface

    def stack_argv(self) -> list[str]:
        """The input and stack options of a command line that reruns this stacking."""
        origin = getattr(self.surface, "origin", None) or {}
        argv = [str(origin.get("source") or self.surface.name), "--piles", str(self.piles),
                "--seed", str(self.seed)]
        if self.time_limit is not None:
            argv += ["--time-limit", f"{self.time_limit:g}"]
        if self.grid:
            argv += ["--grid", self.grid]
        if origin.get("pitch") is not None:
            argv += ["--pitch", f"{origin['pitch']:g}"]
        if origin.get("resolution") is not None:
            argv += ["--resolution", str(origin["resolution"])]
        if (origin.get("subdivide") or 1) > 1:
            argv += ["--subdivide", str(origin["subdivide"])]
        if self.max_height is not None:
            argv += ["--max-height", str(self.max_height)]
        if self.tree:
            argv += ["--tree", os.path.abspath(self.tree)]
        if self.inexact:
            argv.append("--inexact")
        if self.plannable:
            argv.append("--plannable")
        return argv

    def argv(self, out: str | Path | None = None, report: bool = True) -> list[str]:
        """``fabkit stack ...``: the command line that reruns this run (into ``out``)."""
        argv = ["fabkit", "stack", *self.stack_argv()]
        if not report:
            argv.append("--no-report")
        return argv + (["--out", os.path.abspath(str(out))] if out is not None else [])

    def record(self, report: bool = True) -> dict:
        """What goes to ``run.json`` (before the list of files): version, input, options,
        seconds, metrics, baseline, repairs, and the command line that reruns the run (add
        ``--out DIR``: the record does not name its own folder, so that two identical runs
        into two folders write the same run.json but for the seconds)."""
        from fabkit import __version__

        origin = getattr(self.surface, "origin", None) or {}
        argv = self.argv(report=report)
        return {
            "fabkit": __version__,
            "input": str(origin.get("source") or self.surface.name),
            "model": self.surface.name,
            "options": {"piles": self.piles, "grid": self.grid, "seed": self.seed,
                        "time_limit": self.time_limit, "tree": self.tree,
                        "exact": not self.inexact, "plannable": self.plannable,
                        "max_height": self.max_height,
                        "pitch": origin.get("pitch"), "resolution": origin.get("resolution"),
                        "subdivide": origin.get("subdivide") or 1},
            "seconds": round(self.seconds, 3),
            "time_limit_hit": self.time_limit_hit,
            "metrics": self.metrics,
            "exact": self.exact,
            "baseline": self.baseline,
            "notes": list(self.surface.notes),
            "argv": argv,
            "command": shlex.join(argv),
        }

    def summary_lines(self) -> list[str]:
        """The short human summary of the run (figures of merit against the baseline)."""
        return summary_lines(self.surface.name, self.metrics, self.baseline, self.seconds,
                             self.time_limit if self.time_limit_hit else None)

    def export(self, out_dir: str | Path, report: bool = True,
               progress: Progress = SILENT) -> list[str]:
        """Write stacking.json, run.json and (``report``) pictures and report.html into
        ``out_dir``, replacing it as a whole only on success; returns the files written."""
        from fabkit.export.run import STACK_WRITERS, ExportOptions, export_folder

        return export_folder(self, Path(out_dir), STACK_WRITERS,
                             ExportOptions(report=report, progress=progress))


def plan_forecast_key(surface: QuadSurface, graph, poses, tree) -> tuple:
    """The motion planner's plannability forecast of a candidate tree
    (fabkit.motion.plannability: (stuck hinges, swing load), lower is more plannable), in the
    solver's ``plan_score`` form: what ``--plannable`` ranks by (issue 12.3). Composed here
    because the solver (core) cannot import motion. Cost: O(H n), ~0.1 s at 850 panels."""
    from fabkit.motion.plannability import plannability
    from fabkit.stacking.build import stacking_from_poses

    return plannability(stacking_from_poses(surface, poses, tree), graph).key


PLANNABLE_SEEDS = 4
"""Solver runs with the seeds after the given one that ``--plannable`` adds when the given
seed's stacking is forecast unlikely to plan (:func:`most_plannable`)."""


def most_plannable(best: Stacking, alternatives: list[Stacking], solve, seed: int, graph,
                   progress: Progress = SILENT) -> tuple[Stacking, list[Stacking]]:
    """The solver's choice of stacking by plan-ability (``--plannable``, issues 10.4 / 12.3):
    when the forecast of ``best`` (fabkit.motion.plannability) is unlikely to plan (swing
    load at least fabkit.unfolding.UNLIKELY_LOAD), ``solve(s, alts)`` (the solver with seed
    s, its next-best stackings into ``alts``) runs for the PLANNABLE_SEEDS seeds after
    ``seed``, and of every distinct stacking found (``best``, ``alternatives`` and those
    runs' stackings) the one of the lowest forecast key (stuck hinges, swing load; ties: the
    given seed's first, then the solver's rank) is returned, with the next STACKINGS_TRIED -
    1 by that key as its alternatives (what the build falls back to). Otherwise ``best`` and
    ``alternatives`` unchanged.

    Why: among the exact stackings of one model the planner opened more hinges the lower the
    swing load (session 10, table-154 k=4, 60 000 units top first: L 27.3 -> 79 of 153
    hinges, 26.7 -> 85, 24.6 -> 94, 24.4 -> 108, 22.0 -> 133), and the seeds' stackings
    spread the load by 20-30 %; but the lowest found with this flag, L 20.95, opens 99 (its
    search stalls), so below L 22 the forecast does not order them (docs/fabrication-
    benchmarks.md, motion session 10). Deterministic (the seeds are fixed); cost: up to
    PLANNABLE_SEEDS more solver runs (12-22 s of CPU each for table-154 k=4) and one
    forecast per stacking (O(H n))."""
    from fabkit.errors import SolverFailed
    from fabkit.motion.plannability import plannability
    from fabkit.unfolding import UNLIKELY_LOAD

    first = plannability(best, graph)
    if first.load < UNLIKELY_LOAD:
        return best, alternatives
    pool = [best, *alternatives]
    with progress.step("plannable stackings", total=PLANNABLE_SEEDS) as advance:
        for s in range(seed + 1, seed + 1 + PLANNABLE_SEEDS):
            alts: list[Stacking] = []
            try:
                pool += [solve(s, alts), *alts]
            except SolverFailed:  # that seed found no stacking: the others still count
                pass
            advance(1)
    seen: set = set()
    ranked = []
    for i, st in enumerate(pool):
        sig = (st.root, st.stacked.tobytes(),
               tuple((h.parent, h.child, h.fold) for h in st.hinges))
        if sig in seen:
            continue
        seen.add(sig)
        ranked.append((first.key if i == 0 else plannability(st, graph).key, i, st))
    ranked.sort(key=lambda r: (r[0], r[1]))
    return ranked[0][2], [r[2] for r in ranked[1:STACKINGS_TRIED]]


def stack(surface: QuadSurface, piles: int | str = 2, seed: int = 0, grid: str | None = None,
          time_limit: float | None = DEFAULT_TIME_LIMIT, progress: Progress = SILENT,
          tree: str | Path | None = None, workers: int | None = None,
          exact: bool = True, max_height: int | None = None,
          plannable: bool = False) -> StackResult:
    """Tree stacking of ``surface`` into ``piles`` piles (paper Sec. 4), measured.

    ``grid`` "WxD" fixes the pile grid (default: the most compact footprint, then the k x 1
    row); ``tree`` stacks a given unfolding (JSON file, branch and bound of Sec. 3.1) instead;
    ``workers`` processes run the solver's independent rounds (default: every core; the result
    does not depend on it, so the rerunnable command line leaves it out); ``piles="auto"``
    with ``max_height`` takes the fewest piles that fit (:func:`pile_count`), and a given
    ``max_height`` is also the height the domino snake's grid walk may use (the solver's
    ``max_levels``: room for its pair heights, fabkit.printers.SNAKE_SLACK); ``plannable``
    makes the unfolding plan a constraint of the search (solver, issue 12.3), ranked by the
    motion planner's forecast (:func:`plan_forecast_key`), and, when the stacking found is
    forecast unlikely to plan, the choice among more seeds' stackings (:func:`most_plannable`).
    Returns a :class:`StackResult` with the figures of merit, the Hamiltonian baseline (k > 1)
    and the next-best stackings. Raises InputError for impossible options, SolverFailed when
    no variant joins the piles. Cost: the solver's (seconds for thousands of panels) plus a
    Hamiltonian path search for the baseline. Deterministic for a seed (work budgets only) unless
    ``time_limit`` (seconds; default None, no limit) cuts the search short, which the result's
    ``time_limit_hit`` then says.
    """
    from fabkit.graph import dual_graph
    from fabkit.stacking.budget import as_limit
    from fabkit.stacking.exactness import exactness
    from fabkit.stacking.hamiltonian import hamiltonian_stacking
    from fabkit.stacking.metrics import compute_metrics

    check_stack_options(piles, seed, grid, time_limit, workers=workers, max_height=max_height)
    piles = pile_count(surface, piles, max_height)
    grid_wd = check_stack_options(piles, seed, grid, time_limit, workers=workers)
    if workers is None:
        from fabkit.parallel import default_workers

        workers = default_workers()
    if piles > surface.n_faces:
        raise InputError(f"--piles {piles}: more piles than the model's "
                         f"{surface.n_faces} panels; use at most {surface.n_faces}")
    g = dual_graph(surface)
    alternatives: list = []
    t0 = time.perf_counter()
    # the solver counts work; the time limit only cuts it short, and the record says so
    limit = as_limit(time_limit)
    known: list[list[int]] = []  # the baseline's Hamiltonian path, when the solver found it
    if tree:
        from fabkit.exchange.tree_json import load_tree
        from fabkit.stacking.tree_bb import stack_given_tree

        st = stack_given_tree(surface, load_tree(surface, str(tree), g), graph=g, time_limit=limit,
                              progress=progress)
    else:
        from fabkit.stacking.solver import solve_tree_stacking

        st = solve_tree_stacking(surface, piles, graph=g, grid=grid_wd, seed=seed,
                                 time_limit=limit, progress=progress,
                                 alternatives=alternatives, keep=STACKINGS_TRIED,
                                 workers=workers, exact=exact, plannable=plannable,
                                 plan_score=plan_forecast_key, max_levels=max_height,
                                 hamiltonian=known)
        if plannable:
            st, alternatives = most_plannable(
                st, alternatives, lambda s, alts: solve_tree_stacking(
                    surface, piles, graph=g, grid=grid_wd, seed=s, time_limit=limit,
                    alternatives=alts, keep=STACKINGS_TRIED, workers=workers, exact=exact,
                    plannable=True, plan_score=plan_forecast_key, max_levels=max_height),
                seed, g, progress)
    seconds = time.perf_counter() - t0
    with progress.step("figures of merit"):
        metrics = compute_metrics(st)
        st = replace(st, metrics=metrics)
    baseline = None
    hit = limit.hit
    if piles > 1 or tree:
        base_limit = as_limit(time_limit)
        try:
            with progress.step("baseline"):
                baseline = compute_metrics(hamiltonian_stacking(
                    surface, g, seed=seed, time_limit=base_limit,
                    path=known[0] if known else None))
        except FabkitError:  # no Hamiltonian path: the baseline does not exist
            baseline = None
        hit = hit or base_limit.hit
    return StackResult(st, metrics, baseline, alternatives, seconds, piles, seed, grid,
                       time_limit, str(tree) if tree else None, max_height, time_limit_hit=hit,
                       exact=exactness(st, g).as_dict(), inexact=not exact,
                       plannable=plannable)


def summary_lines(name: str, m: dict, baseline: dict | None, seconds: float,
                  limit_hit: float | None = None) -> list[str]:
    """Three to five lines: the stacking's figures of merit, whether the time limit
    ``limit_hit`` (seconds; None: not hit) cut the run short, and the baseline's figures."""
    lines = [
        f"{name}: {m['panels']} panels in {m['piles']} piles, heights "
        f"{m['pile_heights']} (ideal {m['ideal_height']}), footprint {m['footprint']}",
        f"hdn {m['hdn']}, chains {m['chains']}, avg_chain_norm {m['avg_chain_norm']:.4f}, "
        f"tree_depth {m['tree_depth']}, position_error {m['position_error']:.4f}",
        f"vr {m['vr']:.4f}, cr {m['cr']:.4f}, seconds {seconds:.2f}",
    ]
    if limit_hit is not None:
        lines.append(f"time limit of {limit_hit:g} s hit: the solver was cut short, so this "
                     "stacking may differ from an uncut run (leave out --time-limit, or give a "
                     "longer one, for the full, machine-independent answer)")
    if baseline:
        b = baseline
        lines.append(
            f"Hamiltonian baseline: avg_chain_norm {b['avg_chain_norm']:.4f}, tree_depth "
            f"{b['tree_depth']}, position_error {b['position_error']:.4f}, vr {b['vr']:.4f}, "
            f"cr {b['cr']:.4f}")
    return lines


# --- build -----------------------------------------------------------------------------------
@dataclass
class Build:
    """The solids of one stacking with one template, and what was done with them.

    ``stacking`` is the stacking built (``stacking_rank`` 1 = the solver's best; higher when
    the best did not fold cleanly, or had no unfolding plan: :meth:`check`), ``metrics`` its
    figures of merit; ``assembly`` the placed bodies in the stacked state; ``checks`` the
    last :meth:`check` report; ``timings`` seconds per step (stack, build, checks, export,
    pictures, total). Developers add computed parts of a build (the unfolding plan, printer
    fit) as fields here, filled in :func:`build`.
    """

    result: StackResult
    stacking: Stacking
    metrics: dict
    assembly: Assembly
    template: Template
    template_name: str
    overrides: list[str]
    stacking_rank: int
    exact: dict = field(default_factory=dict)  # stacking.exactness of ``stacking``
    timings: dict = field(default_factory=dict)
    checks: ChecksReport | None = None
    motion: bool = True
    exports: dict = field(default_factory=dict)  # {file: count} of the last export
    plan: Plan | None = None  # the unfolding plan (unfold.json), filled by :meth:`check`
    motion_record: dict = field(default_factory=dict)  # run.json "motion": planned or why not
    bed: Bed | None = None  # the printer's build volume (--bed / --printer)
    fit: dict | None = None  # what printers.choose_fit chose for the bed, and why
    scale: dict = field(default_factory=dict)  # printers.scale_figures
    plates: list = field(default_factory=list)  # printers.lay_out_plates, for a bed
    material: dict = field(default_factory=dict)  # material.material_figures
    block: tuple[int, int] | None = None  # piles per plate of a split build (choose_split)
    folded_check: CheckResult | None = None  # build()'s folded check, when check() may reuse it

    @property
    def surface(self) -> QuadSurface:
        return self.stacking.surface

    def check(self, motion: bool = True, progress: Progress = SILENT,
              replay: str | Path | None = None) -> ChecksReport:
        """Run every check of ``fabkit.checks.run.CHECKS`` on the assembly; returns the
        report (also kept as ``self.checks`` for :meth:`export`). ``motion``: plan the
        unfolding (``self.plan``, written as unfold.json; the "unfold" check replays it), or
        with ``replay`` (a build folder) replay its unfold.json from the files instead. Cost:
        the checks' plus the planner's work budget (seconds to about a minute)."""
        from fabkit.checks.run import PARALLEL_BODIES, CheckOptions, run_report, start_report

        extra: dict = {}
        if self.folded_check is not None and replay is None:  # measured on this assembly
            extra["folded"] = self.folded_check
        done = None
        if motion and replay is not None:  # fabkit check: replay the folder's unfold.json
            from fabkit.unfolding import replay_for_check

            extra["unfold"] = replay_for_check(Path(replay), progress)
        elif motion:  # plan the unfolding (fabkit.motion): unfold.json and the "unfold" check
            from fabkit.unfolding import plan_with_alternatives

            # the other checks do not depend on the plan: computed meanwhile in a forked
            # process (the same results; discarded when the build takes another stacking)
            early = (start_report(self.assembly, CheckOptions(
                motion=False, extra=dict(extra), plates=self.plates))
                if len(self.assembly.bodies) < PARALLEL_BODIES else None)
            t = time.perf_counter()
            self.plan, extra["unfold"], self.motion_record, rank, asm = plan_with_alternatives(
                self.assembly, self._alternatives(), progress)
            if rank is not None:  # the first stacking did not plan: a next-best one did
                self._take(rank, asm)
                extra.pop("folded", None)  # of the stacking before
            self.timings["plan"] = time.perf_counter() - t
            t = time.perf_counter()
            if early is not None and rank is None:
                with progress.step("checks"):
                    done = early.get()
            elif early is not None:
                early.cancel()
        else:
            self.plan = None
            self.motion_record = {"planned": False, "note": "--no-motion: no unfolding plan"}
        if done is None:
            t = time.perf_counter()
        self.checks = run_report(self.assembly, CheckOptions(progress=progress, motion=motion,
                                                             extra=extra, plates=self.plates),
                                 done=done)
        self.motion = motion
        self.timings["checks"] = time.perf_counter() - t
        return self.checks

    def _alternatives(self):
        """(rank, make) of the solver's stackings after this one: ``make()`` builds the
        rank's assembly, or None when its folded state is not clean (issue 10.4)."""
        from fabkit.checks.solids import check_folded

        for rank, alt in enumerate(self.result.alternatives, start=2):
            if rank <= self.stacking_rank:
                continue

            def make(alt=alt):
                a = assemble(alt, self.template, self.block)
                return a if check_folded(a).ok else None
            yield rank, make

    def _take(self, rank: int, asm) -> None:
        """Switch this build to the solver's stacking of ``rank`` (its assembly ``asm``):
        its metrics, exactness, scale and material figures (motion planning, issue 10.4;
        pipeline.py is lib's, this is the one place the build changes its stacking after
        :func:`build`)."""
        from fabkit.stacking.exactness import exactness
        from fabkit.stacking.metrics import compute_metrics

        st = asm.stacking
        self.metrics, self.exact = compute_metrics(st), exactness(st).as_dict()
        self.stacking = replace(st, metrics=self.metrics)
        self.assembly = replace(asm, stacking=self.stacking)
        self.stacking_rank = rank
        self.folded_check = None  # the build's folded check was of the stacking before
        self.plates, self.scale, self.material = _print_figures(self.assembly, self.bed,
                                                                self.block)

    def argv(self, out: str | Path | None = None, step: bool = True,
             report: bool = True) -> list[str]:
        """``fabkit build ...``: the command line that reruns this build (into ``out``)."""
        argv = ["fabkit", "build", *self.result.stack_argv(), "--template", self.template_name]
        for kv in self.overrides:
            argv += ["--set", kv]
        if not self.motion:
            argv.append("--no-motion")
        if not step:
            argv.append("--no-step")
        if not report:
            argv.append("--no-report")
        if self.bed is not None:
            argv += (["--printer", self.bed.printer] if self.bed.printer else
                     ["--bed", f"{self.bed.width:g}x{self.bed.depth:g}x{self.bed.height:g}"])
        return argv + (["--out", os.path.abspath(str(out))] if out is not None else [])

    def record(self, step: bool = True, report: bool = True) -> dict:
        """What goes to ``run.json`` (before the list of files); the command line, as in
        :meth:`StackResult.record`, without ``--out``."""
        argv = self.argv(step=step, report=report)
        rec = self.result.record(report)
        rec.update(metrics=self.metrics, exact=self.exact, stacking_rank=self.stacking_rank,
                   template=self.template_name, overrides=list(self.overrides),
                   timings={k: round(v, 3) for k, v in self.timings.items()},
                   argv=argv, command=shlex.join(argv), motion=self.motion_record,
                   scale=self.scale, material=self.material)
        if self.fit is not None:
            rec["fit"] = self.fit
        return rec

    def rewrite_checks(self, folder: str | Path) -> Path:
        """Replace ``folder``/checks.json by the last :meth:`check` report, atomically (the
        rest of the folder is left as it is: ``fabkit check``). Returns the file's path."""
        from fabkit.export.folder import replace_file

        return replace_file(Path(folder) / "checks.json", self.checks.to_dict())

    def export(self, out_dir: str | Path, step: bool = True, report: bool = True,
               progress: Progress = SILENT) -> list[str]:
        """Write the build folder (spec ``build-folder.md``) into ``out_dir``, replacing it
        as a whole only when every file was written; returns the file names written.

        Runs :meth:`check` first when it has not run (checks.json is part of the folder).
        ``step``: write the STEP files (slow: OpenCascade); ``report``: pictures and
        report.html. Cost: the writers' (seconds; STEP about as long as everything else)."""
        from fabkit.export.folder import check_output_dir
        from fabkit.export.run import BUILD_WRITERS, ExportOptions, export_folder

        check_output_dir(Path(out_dir))
        if self.checks is None:
            self.check(progress=progress)
        return export_folder(self, Path(out_dir), BUILD_WRITERS,
                             ExportOptions(step=step, report=report, progress=progress))


def build(result: StackResult, template: str = DEFAULT_TEMPLATE,
          overrides: list[str] | None = None, progress: Progress = SILENT,
          bed: Bed | None = None, block: tuple[int, int] | None = None) -> Build:
    """The template's solids of ``result``'s best stacking that folds cleanly.

    Builds the best stacking (with centred small-panel hinges, the first one with one hinge
    per cell boundary and gap, printers.centred_choice, which raises InputError saying what
    works when none has); when its folded 3D state has overlapping bodies (or, with
    centred small-panel hinges, its stacked state: :func:`_clean`), tries the solver's
    next-best stackings (``result.alternatives``) in rank order and takes the first
    that folds cleanly (``stacking_rank``); when none does, keeps the best (its checks then
    fail and name the pairs). ``overrides``: ``section.field=value`` strings. ``bed``: the
    build volume the scale figures judge the fit against (:func:`build_for_bed` chooses the
    piles and panel edge for it); ``block``: with ``bed``, the most piles (w, d) of one plate
    of a build split into plates of whole piles (printers.choose_split: the tree hinges
    between plates print as closure clips, printers.plate_joints). Raises InputError for an
    unknown template or a template that cannot be built.
    Cost: one boolean per distinct panel kind, plus a folded check per stacking tried.
    """
    from fabkit.fabrication.template import load_template
    from fabkit.stacking.exactness import exactness
    from fabkit.stacking.metrics import compute_metrics

    overrides = list(overrides or [])
    tpl = load_template(template, overrides)
    t = time.perf_counter()
    with progress.step("build"):
        st, rank = result.stacking, 1
        if tpl.centred:  # small panels: one hinge per boundary and gap, or say what works
            from fabkit.printers import centred_choice

            def stackings(k: int) -> list:  # the solver's stackings for k piles, best first
                r = stack(result.surface, k, seed=result.seed, time_limit=result.time_limit,
                          exact=not result.inexact, plannable=result.plannable)
                return [r.stacking, *r.alternatives]

            rank, st = centred_choice(result, tpl, overrides, stackings)
        asm = assemble(st, tpl, block, progress)
        clean, folded = _clean(asm)
        if not clean:
            for r, alt in enumerate(result.alternatives, start=2):
                alt_asm = assemble(alt, tpl, block, progress)
                alt_clean, alt_folded = _clean(alt_asm)
                if alt_clean:
                    st, asm, rank, folded = alt, alt_asm, r, alt_folded
                    break
        # the chosen stacking's numbered panels, on every core (the rejected ones never are)
        from fabkit.parallel import default_workers

        asm.builder.evaluate([b.part for b in asm.bodies], default_workers(), progress)
        metrics, exact = result.metrics, result.exact
        if st is not result.stacking:
            metrics, exact = compute_metrics(st), exactness(st).as_dict()
            st = replace(st, metrics=metrics)
            asm = replace(asm, stacking=st)
    timings = {"stack": result.seconds, "build": time.perf_counter() - t}
    block = block if bed is not None else None
    plates, scale, material = _print_figures(asm, bed, block)
    from fabkit.checks.solids import measured_on_bounds

    reuse = block is None and measured_on_bounds(folded, tpl.labels)  # not with plates
    return Build(result, st, metrics, asm, tpl, template, overrides, rank, exact, timings,
                 bed=bed, scale=scale, plates=plates, material=material, block=block,
                 folded_check=folded if reuse else None)


def assemble(st: Stacking, tpl: Template, block: tuple[int, int] | None = None,
             progress: Progress = SILENT) -> Assembly:
    """The assembly of ``st`` with ``tpl``; with ``block`` (a build on plates of whole
    piles), the tree hinges between two plates printed as closure clips
    (printers.plate_joints). The one place a build makes its assembly. Cost: that of
    fabrication.assembly.build_assembly."""
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.printers import plate_joints

    return build_assembly(st, tpl, progress, joints=plate_joints(st, block))


def _print_figures(asm, bed: Bed | None,
                   block: tuple[int, int] | None = None) -> tuple[list, dict, dict]:
    """(plates, scale, material) of the assembly ``asm`` for ``bed``: the plates with the
    clips placed (printers.lay_out_plates, ``block``: plates of whole piles; [] without a
    bed), the scale figures and the material figures -- the one place :func:`build` and
    Build._take compute them."""
    from fabkit.material import material_figures
    from fabkit.printers import lay_out_plates, scale_figures

    plates = lay_out_plates(asm, bed, block=block) if bed is not None else []
    scale = scale_figures(asm, bed, plates, block)
    return plates, scale, material_figures(asm, scale["stack_size_mm"][2])


def _clean(asm) -> tuple[bool, CheckResult]:
    """(True when ``asm`` folds cleanly and, for a template with centred hinges (small panels,
    Template.centred), is clean stacked too: centred hinges of opposite piles on one gap line
    at one height meet (panel-81 in 4 piles at 15 mm sls-nylon: the solver's first two
    stackings, its third is clean), its folded check). Cost: a folded check, plus a stacked
    check when centred."""
    from fabkit.checks.solids import check_folded, check_stacked

    folded = check_folded(asm)
    if not folded.ok:
        return False, folded
    return not asm.template.centred or check_stacked(asm).ok, folded


MAX_UNSOLVED = 3
"""Pile counts build_for_bed asks the solver for before it gives up (each is a whole solve)."""


def build_for_bed(surface: QuadSurface, bed: Bed, template: str = DEFAULT_TEMPLATE,
                  overrides: list[str] | None = None, piles: int | None = None,
                  panel: float | None = None, grid: str | None = None, seed: int = 0,
                  time_limit: float | None = DEFAULT_TIME_LIMIT, progress: Progress = SILENT,
                  workers: int | None = None, max_tries: int = 8,
                  exact: bool = True, plannable: bool = False) -> Build:
    """Stack and build ``surface`` so that the printed stack fits ``bed``.

    :func:`fabkit.printers.choose_fit` picks the piles (unless ``piles``), grid (unless
    ``grid``) and panel edge (unless ``panel``); the build then measures the solved stack,
    and when it came out taller than predicted, tries again with the levels it had beyond
    the prediction added (at most ``max_tries`` solves); a pile count the solver cannot stack
    (``exact``: exact stackings only) is skipped, and after :data:`MAX_UNSOLVED` such counts
    the build stops (printers.unsolved_line says what was tried and what is left). Raises
    InputError saying what would fit when nothing does. Cost: one solve and build per try
    (usually one).
    """
    from fabkit.printers import (
        choose_fit,
        choose_snake_fit,
        choose_split,
        cut_edges,
        edge_overrides,
        predicted_levels,
        snake_room,
    )

    base = [o for o in (overrides or []) if not o.startswith("panel.edge=")]
    if panel is not None:
        base.append(f"panel.edge={panel:g}")
    n = surface.n_faces
    clips, dihedrals = cut_edges(surface)  # the closure clips that print with the stack
    room = snake_room(surface, exact)  # a many-pile domino snake walks on a roomier grid
    tried: dict[int, int] = {}  # pile count -> levels of its solved stack, too tall
    unsolved: set[int] = set()  # pile counts the solver refused
    while True:
        extra = max([lv - predicted_levels(n, k) for k, lv in tried.items()] + [0])
        try:
            fit = choose_fit(n, template, base, bed, piles=piles, edge=panel,
                             exclude=set(tried) | unsolved, extra_levels=extra,
                             clips=clips, dihedrals=dihedrals, room=room)
        except InputError as exc:
            fit = None
            if room > 1:  # a domino snake: one plate with height room for its walk
                try:
                    fit = choose_snake_fit(n, template, base, bed, piles=piles, edge=panel,
                                           exclude=set(tried) | unsolved, extra_levels=extra,
                                           clips=clips, dihedrals=dihedrals)
                except InputError:
                    fit = None
            # no single plate holds it: plates of whole piles (issue 11.1), joined by clips
            if fit is None:
                fit = choose_split(n, template, base, bed, piles=piles, edge=panel,
                                   exclude=set(tried) | unsolved, extra_levels=extra,
                                   room=room)
            if fit is None and not tried:
                raise
            if fit is None:
                got = ", ".join(f"{k} piles solved to {lv} levels" for k, lv in tried.items())
                raise InputError(f"{exc} (tried: {got}, too tall)") from None
        over = edge_overrides(template, base, fit.edge)  # scaled as choose_fit's template
        try:
            result = stack(surface, fit.piles, seed=seed,
                           grid=grid or f"{fit.grid[0]}x{fit.grid[1]}",
                           time_limit=time_limit, progress=progress, workers=workers,
                           exact=exact, plannable=plannable, max_height=fit.max_levels)
        except FabkitError as exc:
            if piles is not None:
                raise
            unsolved.add(fit.piles)
            if len(unsolved) >= min(max_tries, MAX_UNSOLVED):
                from fabkit.printers import unsolved_line

                raise type(exc)(unsolved_line(str(exc), sorted(unsolved), bed, exact)) from None
            continue
        b = build(result, template, over, progress=progress, bed=bed, block=fit.block)
        b.fit = {"piles": fit.piles, "grid": f"{fit.grid[0]}x{fit.grid[1]}",
                 "panel_edge_mm": fit.edge, "reason": fit.reason}
        if fit.block is not None:
            b.fit["plate_piles"] = f"{fit.block[0]}x{fit.block[1]}"
        if b.scale["fits"]:
            return b
        tried[fit.piles] = int(b.metrics["levels"])
        if piles is not None or len(tried) >= max_tries:
            size = " x ".join(f"{v:.0f}" for v in b.scale["stack_size_mm"])
            raise InputError(f"{bed.text()}: the solved stack is {size} mm and does not fit "
                             "with the 5 mm margin; give more --piles or a smaller --panel")


def build_model(surface: QuadSurface, piles: int | str | None = None,
                template: str = DEFAULT_TEMPLATE, overrides: list[str] | None = None,
                bed: Bed | None = None, panel: float | None = None, grid: str | None = None,
                seed: int = 0, time_limit: float | None = DEFAULT_TIME_LIMIT,
                progress: Progress = SILENT, workers: int | None = None, exact: bool = True,
                max_height: int | None = None, plannable: bool = False) -> Build:
    """Stack and build ``surface``: what ``fabkit build`` runs. With ``bed`` the printer fit
    chooses the piles (``piles`` None or "auto": as many as the fit needs) through
    :func:`build_for_bed`; otherwise ``piles`` (None: 2; "auto": :func:`pile_count` with
    ``max_height``) are stacked and built. ``panel`` (mm) is the panel edge. Returns the
    :class:`Build`. Cost: one solve and build (with a bed, one per try)."""
    if bed is not None:
        return build_for_bed(surface, bed, template, overrides,
                             piles=None if piles in (None, "auto") else int(piles),
                             panel=panel, grid=grid, seed=seed, time_limit=time_limit,
                             progress=progress, workers=workers, exact=exact,
                             plannable=plannable)
    over = list(overrides or [])
    if panel is not None:  # its numbers must fit the panel too (the refusal says what does)
        from fabkit.printers import edge_overrides, label_digits

        over = edge_overrides(template, over, panel, label_digits(surface.n_faces))
    result = stack(surface, 2 if piles is None else piles, seed=seed, grid=grid,
                   time_limit=time_limit, progress=progress, workers=workers, exact=exact,
                   max_height=max_height, plannable=plannable)
    return build(result, template, over, progress=progress)


def load_build(folder: str | Path, progress: Progress = SILENT) -> Build:
    """The build of a folder that ``fabkit build`` wrote, rebuilt from its stacking.json and
    template.json, both validated as on the way in (template.json by the template rules, so a
    hand-edited panel.edge 0 or knuckles 0 is refused, never built). Raises InputError when
    either file is missing, cannot be read or is invalid, or the stacking cannot be built.
    Cost: one boolean per distinct panel kind."""

    d = Path(folder)
    for name in ("stacking.json", "template.json"):  # refused before the heavy imports
        if not (d / name).is_file():
            raise InputError(f"{d / name}: not found; give a folder written by 'fabkit build'")
    from fabkit.exchange.run_json import read_run, read_template_fields
    from fabkit.exchange.stacking_json import read_verified_stacking
    from fabkit.fabrication.template import template_from_fields
    from fabkit.stacking.metrics import compute_metrics

    run = read_run(d / "run.json")  # every file read back is validated before any work
    if (d / "unfold.json").is_file():  # replayed last, after the parts: its size first
        from fabkit.exchange.unfold_json import check_unfold_size
        check_unfold_size(d / "unfold.json")
    st = read_verified_stacking(d / "stacking.json", "rebuild the folder with 'fabkit build'")
    tpl = template_from_fields(read_template_fields(d / "template.json"),
                               where=str(d / "template.json"))
    from fabkit.printers import bed_of_record, block_of_record

    bed = bed_of_record(run.get("scale"), d / "run.json")  # a build for a bed: its plates
    block = block_of_record(run.get("scale"), d / "run.json") if bed is not None else None
    try:
        asm = assemble(st, tpl, block, progress)
    except ValueError as exc:
        raise InputError(f"{d / 'stacking.json'}: {exc}; run 'fabkit verify' on it") from None
    metrics = st.metrics or compute_metrics(st)
    result = StackResult(st, metrics, None, [], 0.0, int(metrics["piles"]))
    plates, scale, material = _print_figures(asm, bed, block)
    return Build(result, st, metrics, asm, tpl, tpl.name, [], 1, bed=bed, scale=scale,
                 plates=plates, material=material, block=block)


def build_summary_lines(b: Build) -> list[str]:
    """The human summary of a build: bodies, template, figures of merit."""
    tpl, asm = b.template, b.assembly
    joints = (f" ({len(asm.joints)} of them plate joints, printed as clips)" if asm.joints
              else "")
    lines = [f"{b.surface.name}: {b.stacking.n} panels, {len(b.stacking.hinges)} hinges"
             f"{joints}, {len(set(asm.piles.tolist()))} piles; template {tpl.name} "
             f"(panel {tpl.edge:g} x {tpl.edge:g} x {tpl.thickness:g} mm, gap {tpl.gap:g}, "
             f"pile gap {tpl.pile_gap:.3g}, pin {2 * tpl.pin_radius:g}, knuckle "
             f"{2 * tpl.knuckle_radius:.3g} mm); {asm.builder.kinds_built} panel kinds"]
    if b.stacking_rank > 1:
        why = ("no unfolding plan was found for the better ones" if
               b.motion_record.get("first_blocked") else "the better ones do not fold cleanly")
        lines.append(f"stacking: the solver's number {b.stacking_rank} ({why})")
    r = b.result
    from fabkit.material import material_line
    from fabkit.printers import scale_line

    lines += summary_lines(b.surface.name, b.metrics, r.baseline, r.seconds,
                           r.time_limit if r.time_limit_hit else None)[1:]
    lines.append(scale_line(b.scale))
    if b.fit is not None:
        lines.append("chosen: " + b.fit["reason"])
    return lines + [material_line(b.material)]


# --- coupon ----------------------------------------------------------------------------------
@dataclass
class Coupon:
    """A clearance test strip of a template's hinge: ``bodies`` (fabrication.coupon), the
    sample ``clearances`` (mm) and the pin gap each sample measures (``measured``, by label
    in 1/100 mm)."""

    template: Template
    clearances: list[float]
    bodies: list
    measured: dict[str, float]

    def export(self, out: str | Path) -> dict:
        """Write coupon.stl, coupon.3mf and coupon.json into ``out`` (replaced as a whole);
        {file: triangles or None}."""
        from fabkit.export.run import write_coupon

        return write_coupon(self, Path(out))

    def summary_lines(self) -> list[str]:
        """What ``fabkit coupon`` prints: the samples and the measured gaps."""
        return [f"coupon of {self.template.name}: {len(self.clearances)} samples, clearances "
                + ", ".join(f"{v:g}" for v in self.clearances) + " mm (labels in 1/100 mm)",
                "measured pin gap: " + ", ".join(f"{k}: {v:g}" for k, v in self.measured.items())]


def coupon(template: str = DEFAULT_TEMPLATE, overrides: list[str] | None = None,
           count: int = 7, step: float = 0.05) -> Coupon:
    """The clearance coupon of ``template``: ``count`` samples ``step`` mm apart around its
    radial clearance, each measured (the pin's least gap to the strip and to its flap).
    Raises InputError for a count outside 1..25 or a step outside (0, 1] mm. Cost: one
    boolean per sample and one distance query per flap."""
    if not 1 <= count <= 25:
        raise InputError(f"--count {count}: must be between 1 and 25")
    if not 0 < step <= 1:
        raise InputError(f"--step {step}: must be in (0, 1] mm")
    from fabkit.fabrication.coupon import build_coupon, clearances
    from fabkit.fabrication.template import load_template

    tpl = load_template(template, overrides or [])
    values = clearances(tpl, count, step)
    bodies = build_coupon(tpl, values)
    parts = {b.name: b.solid for b in bodies}
    measured = {}
    for c in values:
        label = f"{round(c * 100):02d}"
        # the pin is one body with the flap (fab, issue 9.5): the flap's gap to the strip is
        # the pin's radial gap (and the knuckles' axial one, both set to c)
        measured[label] = round(parts[f"flap-c{label}"].min_gap(parts["strip"], 2.0), 4)
    return Coupon(tpl, values, bodies, measured)


__all__ = ["DEFAULT_MODEL", "DEFAULT_TEMPLATE", "Build", "Coupon", "StackResult", "build",
           "build_for_bed", "build_model", "build_summary_lines", "check_stack_options",
           "coupon", "load", "load_build", "parse_grid", "pile_count", "stack",
           "summary_lines"]
