"""``fabkit build INPUT``: stack, build the solids, check them, export them, print a summary.

Exit status 0 when every check holds, 1 when a check fails (the run folder is still written,
with checks.json naming the worst pairs), 2 for bad input or options (nothing written).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import TerminalProgress, atomic_output_dir, emit, write_json
from fabkit.errors import InputError

DEFAULT_MODEL = "mountain-34"
DEFAULT_TEMPLATE = "fdm-pla"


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
    p.add_argument("input", metavar="INPUT", nargs="?", default=DEFAULT_MODEL,
                   help=f"built-in model name or input file (default {DEFAULT_MODEL})")
    p.add_argument("--piles", "-k", type=int, default=2, help="number of piles k (default 2)")
    p.add_argument("--template", "-t", default=DEFAULT_TEMPLATE,
                   help=f"fabrication template (default {DEFAULT_TEMPLATE}; see 'fabkit "
                   "templates')")
    p.add_argument("--out", "-o", default="out", help="run folder (default out/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a template field, e.g. --set hinge.pin_diameter=2.6 "
                   "(repeatable)")
    p.add_argument("--seed", type=int, default=0, help="solver seed (default 0)")
    p.add_argument("--time-limit", type=float, default=30.0,
                   help="solver time budget in seconds (default 30)")
    p.add_argument("--pitch", type=float, default=None,
                   help="voxel pitch for triangle-mesh input (model units per panel)")
    p.add_argument("--resolution", type=int, default=None,
                   help="voxels along the longest side for triangle-mesh input")
    p.add_argument("--motion-steps", type=int, default=12,
                   help="samples of the straight unfolding for the motion check (default 12)")
    p.add_argument("--no-step", action="store_true", help="skip the STEP exports (faster)")
    p.add_argument("--no-motion", action="store_true", help="skip the motion check")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.checks.run import checks_dict, failed, run_checks
    from fabkit.exchange.stacking_json import write_stacking
    from fabkit.export.run import export_all
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.source import make_stacking
    from fabkit.fabrication.template import load_template
    from fabkit.surface.readers import load_surface

    if args.piles < 1:
        raise InputError(f"--piles {args.piles}: must be at least 1")
    if args.motion_steps < 2:
        raise InputError(f"--motion-steps {args.motion_steps}: must be at least 2")
    tpl = load_template(args.template, args.overrides)  # refuse before any work
    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    surface = load_surface(args.input, pitch=args.pitch, resolution=args.resolution)
    with progress.step("stack"):
        st = make_stacking(surface, piles=args.piles, seed=args.seed,
                           time_limit=args.time_limit, progress=progress)
    timings["stack"] = time.perf_counter() - t0
    t = time.perf_counter()
    with progress.step("build"):
        asm = build_assembly(st, tpl, progress)
    timings["build"] = time.perf_counter() - t
    t = time.perf_counter()
    results = run_checks(asm, progress, motion_steps=args.motion_steps,
                         motion=not args.no_motion)
    timings["checks"] = time.perf_counter() - t
    with atomic_output_dir(Path(args.out)) as tmp:
        t = time.perf_counter()
        write_stacking(st, tmp / "stacking.json")
        written = export_all(asm, tmp, progress, step=not args.no_step)
        timings["export"] = time.perf_counter() - t
        data = checks_dict(results, asm)
        write_json(tmp / "checks.json", data)
        timings["total"] = time.perf_counter() - t0
        run_info = {"input": str(args.input), "piles": args.piles, "seed": args.seed,
                    "template": args.template, "overrides": list(args.overrides),
                    "seconds": {k: round(v, 3) for k, v in timings.items()},
                    "files": written, "notes": list(surface.notes)}
        write_json(tmp / "run.json", run_info)
    bad = failed(results)
    lines = [f"{surface.name}: {st.n} panels, {len(st.hinges)} hinges, "
             f"{len(set(asm.piles.tolist()))} piles; template {tpl.name} "
             f"(panel {tpl.edge:g} x {tpl.edge:g} x {tpl.thickness:g} mm, gap {tpl.gap:g}, "
             f"pile gap {tpl.pile_gap:.3g}, pin {2 * tpl.pin_radius:g}, knuckle "
             f"{2 * tpl.knuckle_radius:.3g} mm); {asm.builder.kinds_built} panel kinds"]
    lines += [r.line() for r in results]
    lines.append(f"wrote {Path(args.out)}/: " + ", ".join(sorted(written)) +
                 ", checks.json, stacking.json, run.json")
    lines.append("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()))
    lines.append("OK" if not bad else "FAILED: " + ", ".join(r.name for r in bad))
    emit(args, "\n".join(lines), {"ok": not bad, "checks": data, "run": run_info,
                                  "out": str(Path(args.out))})
    return 1 if bad else 0

