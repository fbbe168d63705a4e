"""``fabkit check DIR``: rebuild a run folder's solids and run every manifold3d check again.

Reads DIR/stacking.json and DIR/template.json (written by ``fabkit build``), prints what each
check measured, rewrites DIR/checks.json. Exit status 0 all checks hold, 1 a check failed
(the worst pairs are named), 2 the folder cannot be read.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import TerminalProgress, emit
from fabkit.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check",
        help="re-run the solid checks of a build folder",
        description="Rebuild the bodies of a run folder from its stacking.json and template.json "
        "and check them with manifold3d: every body a valid closed manifold; stacked state "
        "without intersections and with the template's gap between bodies not joined by a "
        "hinge; pin-to-knuckle radial and axial clearance of every hinge; the folded 3D state "
        "without overlaps; the straight unfolding (a reported finding, not a failure).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit check out/\n  fabkit check out/m34 --no-motion --json\n",
    )
    p.add_argument("dir", metavar="DIR", help="a folder written by 'fabkit build'")
    p.add_argument("--motion-steps", type=int, default=12,
                   help="samples of the straight unfolding (default 12)")
    p.add_argument("--no-motion", action="store_true", help="skip the motion check")
    add_common(p)
    p.set_defaults(func=run)


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def run(args) -> int:
    d = Path(args.dir)
    for name in ("stacking.json", "template.json"):
        if not (d / name).is_file():
            raise InputError(f"{d / name}: not found; give a folder written by 'fabkit build'")
    if args.motion_steps < 2:
        raise InputError(f"--motion-steps {args.motion_steps}: must be at least 2")
    from fabkit.checks.run import CheckOptions, run_report
    from fabkit.exchange.stacking_json import read_stacking
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import template_from_fields
    st = read_stacking(d / "stacking.json")
    try:
        fields = json.loads((d / "template.json").read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{d / 'template.json'}: cannot be read ({exc}); rebuild the "
                         "folder") from None
    tpl = template_from_fields(fields, validate=False, where=str(d / "template.json"))
    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    try:
        asm = build_assembly(st, tpl, progress)
    except ValueError as exc:
        raise InputError(f"{d / 'stacking.json'}: {exc}; run 'fabkit verify' on it") from None
    report = run_report(asm, CheckOptions(progress=progress, motion_steps=args.motion_steps,
                                          motion=not args.no_motion))
    data = report.to_dict()
    _write_atomic(d / "checks.json", json.dumps(data, indent=1, sort_keys=True) + "\n")
    lines = [f"{d}: {st.n} panels, {len(st.hinges)} hinges, template {tpl.name}"]
    lines += report.lines()
    emit(args, "\n".join(lines), data)
    return 0 if report.ok else 1
