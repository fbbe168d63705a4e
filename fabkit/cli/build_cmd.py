"""``fabkit build INPUT``: stack, build the solids, check them, export them, print a summary.

Exit status 0 when every check holds, 1 when a check fails (the run folder is still written,
with checks.json naming the worst pairs), 2 for bad input or options (nothing written).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import TerminalProgress, emit
from fabkit.cli.stack_cmd import (
    add_stack_options,
    check_input_outside_out,
    check_stack_options,
)
from fabkit.errors import InputError
from fabkit.pipeline import DEFAULT_MODEL, DEFAULT_TEMPLATE


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "build",
        help="stack a model and build it as checked printable solids (STL, 3MF, STEP)",
        description="Stack INPUT into --piles piles, build thick panels with hooks and one "
        "uniform hinge per edge in the stacked state, check the solids with manifold3d "
        "(valid bodies, stacked-state overlaps and gaps, hinge clearances, the folded 3D "
        "state, the straight unfolding) and write stacked.stl/.3mf/.step, folded.stl/.3mf/"
        ".step, bom.csv, checks.json and stacking.json into --out. With no arguments at all, "
        f"`fabkit` builds {DEFAULT_MODEL} in 2 piles with the {DEFAULT_TEMPLATE} template "
        "into out/.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit build mountain-34 --piles 2 --template fdm-pla --out out/m34\n"
        "  fabkit build shape.obj --piles 4 --set hinge.radial_clearance=0.35 --out out/shape\n"
        "  fabkit build l-14 --piles 1 --template sls-nylon --no-step\n",
    )
    add_stack_options(p)
    p.add_argument("--template", "-t", default=DEFAULT_TEMPLATE,
                   help=f"fabrication template (default {DEFAULT_TEMPLATE}; see 'fabkit "
                   "templates')")
    p.add_argument("--out", "-o", default="out", help="run folder (default out/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a template field, e.g. --set hinge.pin_diameter=2.6 "
                   "(repeatable)")
    p.add_argument("--no-report", action="store_true", help="skip pictures and report.html")
    p.add_argument("--no-step", action="store_true", help="skip the STEP exports (faster)")
    p.add_argument("--no-motion", action="store_true",
                   help="skip the unfolding plan (no unfold.json)")
    p.add_argument("--bed", metavar="WxDxH",
                   help="build volume in mm, e.g. 256x256x256: the build chooses the piles, "
                   "grid and panel edge so that the stack fits with a 5 mm margin")
    p.add_argument("--printer", metavar="NAME",
                   help="a printer preset's build volume instead of --bed (see 'fabkit "
                   "printers')")
    p.add_argument("--panel", type=float, metavar="MM",
                   help="panel edge in mm (sets panel.edge); with --bed/--printer the build "
                   "then chooses only the piles")
    add_common(p)
    # --piles unset means: 2, or with --bed / --printer as many as the fit needs
    p.set_defaults(func=run, piles=None)


def run(args) -> int:
    from fabkit.export.folder import check_output_dir
    from fabkit.fabrication.template import load_template
    from fabkit.pipeline import build_model, build_summary_lines, load
    from fabkit.printers import edge_overrides, panel_advice, resolve_bed

    auto_piles = args.piles is None
    if auto_piles:
        args.piles = 2
    check_stack_options(args)
    check_output_dir(Path(args.out))  # refuse a bad --out before the work, not after
    check_input_outside_out(args)
    bed = resolve_bed(args.bed, args.printer)
    if args.panel is not None:  # the edge, and the small-panel scaling where it must
        args.overrides = edge_overrides(args.template, args.overrides, args.panel)
    try:
        load_template(args.template, args.overrides)  # refuse a bad template before any work
    except InputError as exc:
        raise InputError(panel_advice(args.template, args.overrides, exc)) from None
    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    surface = load(args.input, pitch=args.pitch, resolution=args.resolution,
                   subdivide=args.subdivide)
    b = build_model(surface, None if auto_piles else args.piles, args.template,
                    args.overrides, bed=bed, panel=args.panel, grid=args.grid,
                    seed=args.seed, time_limit=args.time_limit, progress=progress,
                    workers=args.workers, exact=not args.inexact, max_height=args.max_height,
                    plannable=args.plannable)
    report = b.check(motion=not args.no_motion, progress=progress)
    files = b.export(args.out, step=not args.no_step, report=not args.no_report,
                     progress=progress)
    lines = build_summary_lines(b) + [r.line() for r in report.results]
    lines.append(f"wrote {Path(args.out)}/: " + ", ".join(files))
    lines.append("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in b.timings.items()))
    lines += report.lines()[len(report.results):]  # what to try, and the verdict
    emit(args, "\n".join(lines), {"ok": report.ok, "status": report.status,
                                  "checks": report.to_dict(), "files": files,
                                  "run": b.record(step=not args.no_step,
                                                  report=not args.no_report),
                                  "out": str(Path(args.out))})
    return 0 if report.ok else 1
