"""All checks of an assembly in one call, and their JSON form (checks.json)."""

from __future__ import annotations

from fabkit.checks.printable import check_printable
from fabkit.checks.shape import check_shape
from fabkit.checks.solids import (
    CheckResult,
    check_folded,
    check_hinges,
    check_motion,
    check_solids,
    check_stacked,
)
from fabkit.fabrication.assembly import Assembly
from fabkit.progress import SILENT, Progress

MOTION_NOTE = ("motion: the straight unfolding turns every hinge together; whole subtrees then "
               "sweep through their piles, so a collision here is reported as a finding and does "
               "not fail the check (fold by hand one pile at a time).")

ENFORCED = {"shape": False, "printable": False}
"""Checks whose failure is reported as a finding until the design that passes them is on main
(issue 9): ``shape`` until the solver's exact stackings and fab's axis placement land (9.1),
``printable`` until fab's FDM-printable hinge lands (9.5). Set True then; every other check
fails a build as it always did."""
STAGED_NOTE = ("{name}: measured in full, but until the design that passes it is on main "
               "(issue 9) a failure is reported as a finding and does not fail the build.")


def _staged(result: CheckResult) -> CheckResult:
    if not ENFORCED.get(result.name, True):
        result.fails = False
    return result


def run_checks(asm: Assembly, progress: Progress = SILENT, motion_steps: int = 12,
               motion: bool = True, folded: bool = True) -> list[CheckResult]:
    """solids, stacked, hinge clearance, folded, shape, printable, motion (in that order)."""
    out = [check_solids(asm), check_stacked(asm, progress), check_hinges(asm, progress)]
    if folded:
        out.append(check_folded(asm, progress))
    out.append(_staged(check_shape(asm)))
    out.append(_staged(check_printable(asm, progress)))
    if motion:
        out.append(check_motion(asm, steps=motion_steps, progress=progress))
    return out


def failed(results: list[CheckResult]) -> list[CheckResult]:
    return [r for r in results if not r.ok and r.fails]


def checks_dict(results: list[CheckResult], asm: Assembly) -> dict:
    return {"format": "fabkit.checks/1", "model": asm.stacking.surface.name,
            "template": asm.template.name, "design": asm.template.summary(),
            "ok": not failed(results), "checks": [r.to_dict() for r in results],
            "notes": [MOTION_NOTE] + [STAGED_NOTE.format(name=k) for k, v in ENFORCED.items()
                                      if not v]}


__all__ = ["CheckResult", "checks_dict", "failed", "run_checks"]
