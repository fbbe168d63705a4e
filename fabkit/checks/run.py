"""All checks of an assembly in one call, and their JSON form (checks.json)."""

from __future__ import annotations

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


def run_checks(asm: Assembly, progress: Progress = SILENT, motion_steps: int = 12,
               motion: bool = True, folded: bool = True) -> list[CheckResult]:
    """solids, stacked, hinge clearance, folded, motion (in that order)."""
    out = [check_solids(asm), check_stacked(asm, progress), check_hinges(asm, progress)]
    if folded:
        out.append(check_folded(asm, progress))
    if motion:
        out.append(check_motion(asm, steps=motion_steps, progress=progress))
    return out


def failed(results: list[CheckResult]) -> list[CheckResult]:
    return [r for r in results if not r.ok and r.fails]


def checks_dict(results: list[CheckResult], asm: Assembly) -> dict:
    return {"format": "fabkit.checks/1", "model": asm.stacking.surface.name,
            "template": asm.template.name, "design": asm.template.summary(),
            "ok": not failed(results), "checks": [r.to_dict() for r in results],
            "notes": [MOTION_NOTE]}


__all__ = ["CheckResult", "checks_dict", "failed", "run_checks"]
