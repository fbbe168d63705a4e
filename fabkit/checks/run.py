"""Every check of an assembly in one call, its report, and its JSON form (checks.json).

``CHECKS`` is the one list of the checks a build runs, in order; each entry takes the assembly
and the :class:`CheckOptions` and returns a :class:`CheckResult` (or None when the options
skip it). A new check is one function appended here (docs/DEVELOPING.md, "Extending a build").
Status vocabulary, the same in the command output, checks.json and the report: ``ok``,
``finding`` (reported, does not fail the build), ``failed``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

from fabkit.checks.printable import check_printable
from fabkit.checks.shape import check_shape
from fabkit.checks.solids import (
    CheckResult,
    check_folded,
    check_hinges,
    check_solids,
    check_stacked,
)
from fabkit.fabrication.assembly import Assembly
from fabkit.progress import SILENT, Progress

MOTION_NOTE = ("motion: the straight unfolding turns every hinge together; whole subtrees then "
               "sweep through their piles, so a collision here is reported as a finding and does "
               "not fail the check (fold by hand one pile at a time).")

HINTS = {"shape": ("shape: the folded panels miss the model (a stacking whose 90-degree "
                   "folds mix valley and mountain is not exact); build without --inexact, or "
                   "try another --piles"),
         "printable": ("printable: parts of the stacked print start in mid-air (listed above); "
                       "print them with support, or use a powder-bed template (--template "
                       "sls-nylon), where this is reported only")}
"""What to try, one line per check, listed before the verdict when that check failed."""


@dataclass(frozen=True)
class CheckOptions:
    """What the checks may vary: progress, which checks to skip (``motion``: the unfolding
    plan's check),
    Add a field here when a new check needs an option (with a default)."""

    progress: Progress = SILENT
    motion: bool = True
    folded: bool = True
    extra: dict = field(default_factory=dict)  # e.g. a plan or a printer, by the check's name
    plates: list | None = None  # printers.Plate of a build for a bed (the plates check)


Check = Callable[[Assembly, "CheckOptions"], "CheckResult | None"]


def _solids(asm: Assembly, _o: CheckOptions) -> CheckResult:
    return check_solids(asm)


def _stacked(asm: Assembly, o: CheckOptions) -> CheckResult:
    return check_stacked(asm, o.progress)


def _hinges(asm: Assembly, o: CheckOptions) -> CheckResult:
    return check_hinges(asm, o.progress)


def _folded(asm: Assembly, o: CheckOptions) -> CheckResult | None:
    """The folded check, or its result given as ``extra["folded"]`` (the build's own, made
    while it chose the stacking: pipeline.build, checks.solids.measured_on_bounds)."""
    if not o.folded:
        return None
    got = o.extra.get("folded")
    return got if got is not None else check_folded(asm, o.progress)


def _shape(asm: Assembly, _o: CheckOptions) -> CheckResult:
    return check_shape(asm)


def _printable(asm: Assembly, o: CheckOptions) -> CheckResult:
    return check_printable(asm, o.progress)


def _unfold(_asm: Assembly, o: CheckOptions) -> CheckResult | None:
    """The unfolding plan's check (fabkit.checks.replay), computed by its caller: the build
    plans and replays in memory (fabkit.unfolding), ``fabkit check`` replays
    unfold.json from the folder's files; given as ``extra["unfold"]``."""
    return o.extra.get("unfold") if o.motion else None


def _plates(asm: Assembly, o: CheckOptions) -> CheckResult | None:
    """Every printed body on its plate's bed (fabkit.checks.plates), for a build for a bed."""
    if not o.plates:
        return None
    from fabkit.checks.plates import check_plates

    return check_plates(asm, o.plates)


CHECKS: list[Check] = [_solids, _stacked, _hinges, _folded, _shape, _printable, _unfold,
                       _plates]
"""The checks of a build, in the order they run and are listed: solids, stacked, hinge
clearance, folded, shape, printable, unfold, plates. Append a function ``(asm, options) ->
CheckResult | None`` (None: skipped by the options)."""


@dataclass
class ChecksReport:
    """The results of every check of one assembly; ``ok`` when none has status ``failed``."""

    results: list[CheckResult]
    model: str
    template: str
    design: dict

    @property
    def failed(self) -> list[CheckResult]:
        return [r for r in self.results if r.status == "failed"]

    @property
    def findings(self) -> list[CheckResult]:
        return [r for r in self.results if r.status == "finding"]

    @property
    def ok(self) -> bool:
        return not self.failed

    @property
    def status(self) -> str:
        """``failed`` if a check failed, else ``finding`` if one reported a finding, else ok."""
        return "failed" if self.failed else ("finding" if self.findings else "ok")

    def by_name(self) -> dict[str, CheckResult]:
        return {r.name: r for r in self.results}

    def lines(self) -> list[str]:
        """One line per check (worst pairs below a failure), what to try for each failed check
        that has a hint (:data:`HINTS`), and the verdict line."""
        out = [r.line() for r in self.results]
        out += ["try: " + HINTS[r.name] for r in self.failed if r.name in HINTS]
        if self.failed:
            out.append("failed: " + ", ".join(r.name for r in self.failed))
        elif self.findings:
            out.append("ok (finding: " + ", ".join(r.name for r in self.findings) + ")")
        else:
            out.append("ok")
        return out

    def to_dict(self) -> dict:
        """checks.json (``fabkit.checks/1``): a ``status`` per check and for the whole."""
        return {"format": "fabkit.checks/1", "model": self.model, "template": self.template,
                "design": self.design, "ok": self.ok, "status": self.status,
                "checks": [r.to_dict() for r in self.results],
                "notes": [MOTION_NOTE]}


PARALLEL_BODIES = 256
"""Bodies from which :func:`run_report` runs the checks in two forked processes."""

APART = (_hinges, _printable)
"""The checks the second process runs: printable and the hinge clearance, about as long as
the others together on a large build (the ball x2 in one process each: stacked 22.6 s CPU,
printable 18.0 s; hinge clearance 23.0 s wall beside stacked's 82.0 s in one build)."""


def start_report(asm: Assembly, options: CheckOptions):
    """Every check of :data:`CHECKS` but the unfolding's, started now in a forked process
    (fabkit.parallel.start): pass ``handle.get()`` as ``done`` to :func:`run_report` once
    the plan's check is there. For assemblies below :data:`PARALLEL_BODIES` bodies (the
    checks in one process); the results are those :func:`run_report` computes itself."""
    from fabkit.parallel import start

    rest = [c for c in CHECKS if c is not _unfold]
    return start(_run_done, (asm, replace(options, progress=SILENT)), rest)


def _run_done(shared, checks: list) -> dict:
    """{check name: result} of ``checks`` on the assembly of ``shared`` (asm, options)."""
    return dict(zip([c.__name__ for c in checks], _run_checks(shared, checks), strict=True))


def run_report(asm: Assembly, options: CheckOptions = CheckOptions(),
               workers: int | None = None, done: dict | None = None) -> ChecksReport:
    """Run every check of :data:`CHECKS`; returns their report. From
    :data:`PARALLEL_BODIES` bodies on and with ``workers`` > 1 (None: every core), the
    checks of :data:`APART` run in one forked process and the others in a second one (each
    check's figures are its own work on the same assembly, so the report is the same
    whatever the worker count; the forked checks' own progress is not shown, one step
    "checks" is). Cost: the checks' (seconds), in wall time the larger of the two shares."""
    from fabkit.parallel import default_workers, ordered_map

    checks = list(CHECKS)
    workers = default_workers() if workers is None else workers
    rest, apart = ([c for c in checks if c not in APART], [c for c in checks if c in APART])
    if done is not None:  # computed by start_report meanwhile
        got = [done[c.__name__] if c.__name__ in done else c(asm, options) for c in checks]
    elif workers < 2 or len(asm.bodies) < PARALLEL_BODIES or not apart or not rest:
        got = [check(asm, options) for check in checks]
    else:
        with options.progress.step("checks", total=2) as advance:
            shares = ordered_map(_run_checks, [rest, apart], workers=2,
                                 shared=(asm, replace(options, progress=SILENT)), fork=True,
                                 on_result=lambda _r: advance(1))
        by = dict(zip(rest + apart, shares[0] + shares[1], strict=True))
        got = [by[c] for c in checks]
    results = [r for r in got if r is not None]
    return ChecksReport(results, asm.stacking.surface.name, asm.template.name,
                        asm.template.summary())


def _run_checks(shared, checks: list) -> list:
    """The results of ``checks`` on the assembly of ``shared`` (asm, options), in order."""
    asm, options = shared
    return [check(asm, options) for check in checks]


def run_checks(asm: Assembly, progress: Progress = SILENT, motion: bool = True,
               folded: bool = True) -> list[CheckResult]:
    """The results of :func:`run_report` as a list (in the order of :data:`CHECKS`)."""
    return run_report(asm, CheckOptions(progress, motion, folded)).results


def failed(results: list[CheckResult]) -> list[CheckResult]:
    """The results with status ``failed`` (findings do not fail)."""
    return [r for r in results if r.status == "failed"]


def checks_dict(results: list[CheckResult], asm: Assembly) -> dict:
    """checks.json of ``results`` (see :meth:`ChecksReport.to_dict`)."""
    return ChecksReport(results, asm.stacking.surface.name, asm.template.name,
                        asm.template.summary()).to_dict()


__all__ = ["CHECKS", "CheckOptions", "CheckResult", "ChecksReport", "checks_dict", "failed",
           "run_checks", "run_report"]
