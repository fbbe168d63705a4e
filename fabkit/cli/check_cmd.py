"""``fabkit check DIR``: rebuild a run folder's solids and run every manifold3d check again.

Reads DIR/stacking.json and DIR/template.json (written by ``fabkit build``), prints what each
check measured, rewrites DIR/checks.json. Exit status 0 all checks hold, 1 a check failed
(the worst pairs are named), 2 the folder cannot be read.
"""

from __future__ import annotations

import argparse

from fabkit.cli import add_common
from fabkit.cli.common import TerminalProgress, emit
from fabkit.parse import path_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check",
        help="re-run the solid checks of a build folder",
        description="Rebuild the bodies of a run folder from its stacking.json and template.json "
        "and check them with manifold3d: every body a valid closed manifold; stacked state "
        "without intersections and with the template's gap between bodies not joined by a "
        "hinge; pin-to-knuckle radial and axial clearance of every hinge; the folded 3D state "
        "without overlaps; the replay of the unfolding plan (unfold.json).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit check out/\n  fabkit check out/m34 --no-motion --json\n",
    )
    p.add_argument("dir", metavar="DIR", type=path_option,
                   help="a folder written by 'fabkit build'")
    p.add_argument("--no-motion", action="store_true",
                   help="skip the replay of unfold.json")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.pipeline import load_build

    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    b = load_build(args.dir, progress=progress)
    report = b.check(motion=not args.no_motion, progress=progress, replay=args.dir)
    b.rewrite_checks(args.dir)
    lines = [f"{args.dir}: {b.stacking.n} panels, {len(b.stacking.hinges)} hinges, template "
             f"{b.template.name}"]
    lines += report.lines()
    emit(args, "\n".join(lines), report.to_dict())
    return 0 if report.ok else 1
