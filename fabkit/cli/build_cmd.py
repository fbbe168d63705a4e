"""``fabkit build INPUT``: stack, build the solids, check them, export them, print a summary.

Exit status 0 when every check holds, 1 when a check fails (the run folder is still written,
with checks.json naming the worst pairs), 2 for bad input or options (nothing written).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import (
    TerminalProgress,
    atomic_output_dir,
    check_output_dir,
    emit,
    write_json,
)
from fabkit.cli.stack_cmd import (
    DEFAULT_MODEL,
    add_stack_options,
    check_input_outside_out,
    check_stack_options,
    workers_of,
)
from fabkit.cli.stackrun import summary_lines
from fabkit.errors import InputError
from fabkit.stacking.exactness import exactness
from fabkit.stacking.metrics import compute_metrics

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
    add_stack_options(p)
    p.add_argument("--template", "-t", default=DEFAULT_TEMPLATE,
                   help=f"fabrication template (default {DEFAULT_TEMPLATE}; see 'fabkit "
                   "templates')")
    p.add_argument("--out", "-o", default="out", help="run folder (default out/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a template field, e.g. --set hinge.pin_diameter=2.6 "
                   "(repeatable)")
    p.add_argument("--no-report", action="store_true", help="skip pictures and report.html")
    p.add_argument("--motion-steps", type=int, default=12,
                   help="samples of the straight unfolding for the motion check (default 12)")
    p.add_argument("--no-step", action="store_true", help="skip the STEP exports (faster)")
    p.add_argument("--no-motion", action="store_true", help="skip the motion check")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.checks.run import checks_dict, failed, run_checks
    from fabkit.cli.stackrun import stack_surface, write_stack_outputs
    from fabkit.export.run import export_all
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template
    from fabkit.surface.readers import load_surface

    check_stack_options(args)
    check_output_dir(Path(args.out))  # refuse a bad --out before the work, not after
    check_input_outside_out(args)
    if args.motion_steps < 2:
        raise InputError(f"--motion-steps {args.motion_steps}: must be at least 2")
    tpl = load_template(args.template, args.overrides)  # refuse before any work
    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    surface = load_surface(args.input, pitch=args.pitch, resolution=args.resolution)
    if args.piles > surface.n_faces:
        raise InputError(f"--piles {args.piles}: more piles than the model's "
                         f"{surface.n_faces} panels; use at most {surface.n_faces}")
    alternatives: list = []
    st, info = stack_surface(surface, args.piles, args.grid, args.seed, args.time_limit,
                             progress, alternatives=alternatives, workers=workers_of(args))
    info["command"] = "build"
    timings["stack"] = time.perf_counter() - t0
    t = time.perf_counter()
    with progress.step("build"):
        asm = build_assembly(st, tpl, progress)
        st, asm, info["stacking_rank"] = _first_that_folds(st, asm, alternatives, tpl, progress)
        if info["stacking_rank"] > 1:
            info["metrics"] = compute_metrics(st)
            info["exact"] = exactness(st).as_dict()
            st = replace(st, metrics=info["metrics"])
    timings["build"] = time.perf_counter() - t
    t = time.perf_counter()
    results = run_checks(asm, progress, motion_steps=args.motion_steps,
                         motion=not args.no_motion)
    timings["checks"] = time.perf_counter() - t
    with atomic_output_dir(Path(args.out)) as tmp:
        t = time.perf_counter()
        written = export_all(asm, tmp, progress, step=not args.no_step)
        timings["export"] = time.perf_counter() - t
        data = checks_dict(results, asm)
        write_json(tmp / "checks.json", data)
        if not args.no_report:
            t = time.perf_counter()
            with progress.step("pictures"):
                _solid_pictures(asm, tmp)
            timings["pictures"] = time.perf_counter() - t
        timings["total"] = time.perf_counter() - t0
        info = dict(info, template=args.template, overrides=list(args.overrides),
                    timings={k: round(v, 3) for k, v in timings.items()},
                    exports=written)
        files = write_stack_outputs(tmp, st, info, pictures=not args.no_report)
    bad = failed(results)
    lines = [f"{surface.name}: {st.n} panels, {len(st.hinges)} hinges, "
             f"{len(set(asm.piles.tolist()))} piles; template {tpl.name} "
             f"(panel {tpl.edge:g} x {tpl.edge:g} x {tpl.thickness:g} mm, gap {tpl.gap:g}, "
             f"pile gap {tpl.pile_gap:.3g}, pin {2 * tpl.pin_radius:g}, knuckle "
             f"{2 * tpl.knuckle_radius:.3g} mm); {asm.builder.kinds_built} panel kinds"]
    lines += summary_lines(st, info)[1:]
    lines += [r.line() for r in results]
    lines.append(f"wrote {Path(args.out)}/: " + ", ".join(sorted(set(written) | set(files)))
                 + ", checks.json")
    lines.append("time: " + ", ".join(f"{k} {v:.2f} s" for k, v in timings.items()))
    lines.append("OK" if not bad else "FAILED: " + ", ".join(r.name for r in bad))
    emit(args, "\n".join(lines), {"ok": not bad, "checks": data, "run": info,
                                  "out": str(Path(args.out))})
    return 1 if bad else 0


def _first_that_folds(st, asm, alternatives, tpl, progress):
    """The solver's best stacking whose solids also pass the folded 3D-state check.

    Single-axis thick hinges put 90-degree corners about p/2 off the ideal lattice, so two
    panels across a cut edge can meet in the folded state (README, "Templates"); another of
    the solver's top stackings often has no such pair. Returns (stacking, assembly, rank),
    rank 1 = the solver's best; if none folds cleanly, the best is kept (the check then
    reports its pairs). Cost: one assembly and folded check per stacking tried.
    """
    from fabkit.checks.solids import check_folded
    from fabkit.fabrication.assembly import build_assembly

    if check_folded(asm).ok:
        return st, asm, 1
    for rank, alt in enumerate(alternatives, start=2):
        alt_asm = build_assembly(alt, tpl, progress)
        if check_folded(alt_asm).ok:
            return alt, alt_asm, rank
    return st, asm, 1


def _solid_pictures(asm, folder: Path) -> None:
    """solids-stacked.png and solids-folded.png from the built bodies, coloured by pile."""
    import trimesh

    from fabkit.export.meshes import MeshCache
    from fabkit.report import render_solids
    from fabkit.report.pictures import palette

    cache = MeshCache(lambda k: asm.builder.pin() if k == "pin" else asm.builder.panel(k))
    keys = [b.part for b in asm.bodies]

    def meshes(transforms):
        out = []
        for key, m in zip(keys, transforms, strict=True):
            v, tri = cache.get(key)
            out.append(trimesh.Trimesh(v @ m[:3, :3].T + m[:3, 3], tri, process=False))
        return out

    piles = [int(asm.piles[b.panel]) for b in asm.bodies]
    colours = palette(max(piles) + 1)
    render_solids(meshes(asm.transforms()), meshes(asm.transforms(1.0)), folder,
                  colors=[colours[p] for p in piles])
