"""``fabkit stack INPUT``: tree stacking into k piles, the stacking file and its report."""

from __future__ import annotations

import argparse
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import TerminalProgress, atomic_output_dir, check_output_dir, emit
from fabkit.cli.stackrun import stack_surface, summary_lines, write_stack_outputs
from fabkit.errors import InputError

DEFAULT_MODEL = "mountain-34"


def add_stack_options(p: argparse.ArgumentParser, default_piles: int = 2) -> None:
    """The input and solver options that ``stack`` and ``build`` share."""
    p.add_argument("input", nargs="?", default=DEFAULT_MODEL, metavar="INPUT",
                   help=f"a built-in model name (see 'fabkit models') or a file: voxel .txt/.xyz/"
                   f".npy, quad .obj, triangle .stl/.obj/.ply/.off/.glb (default {DEFAULT_MODEL})")
    p.add_argument("--piles", "-k", type=int, default=default_piles,
                   help=f"number of piles k (1 = Hamiltonian stacking; default {default_piles})")
    p.add_argument("--grid", metavar="WxD", help="pile grid, e.g. 2x2 or 3x1 "
                   "(default: the most compact footprint for k)")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same files)")
    p.add_argument("--time-limit", type=float, default=60.0, metavar="S",
                   help="cut the solver short after S seconds (default 60); the result then "
                   "says so, since budgets otherwise count work and give the same answer on "
                   "any machine")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes for the solver's independent rounds (default: every core; "
                   "the result is the same for any N)")
    p.add_argument("--pitch", type=float, metavar="MM",
                   help="panel edge for voxelizing a triangle mesh")
    p.add_argument("--resolution", type=int, metavar="N",
                   help="panels along the longest side of a triangle mesh (default 12)")


def workers_of(args) -> int:
    """--workers, or every core this process may use."""
    from fabkit.parallel import default_workers

    return args.workers if args.workers is not None else default_workers()


def check_input_outside_out(args) -> None:
    """Refuse an input file inside --out: a successful run replaces that folder as a whole."""
    src = Path(str(args.input))
    out = Path(args.out).resolve()
    if src.exists() and (src.resolve() == out or out in src.resolve().parents):
        raise InputError(f"{args.input}: the input lies inside --out {args.out}, which the run "
                         "replaces as a whole; move the input or choose another --out")


def check_stack_options(args) -> None:
    """Refuse impossible options before any work (exit 2)."""
    if args.piles < 1:
        raise InputError(f"--piles {args.piles}: must be at least 1")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: must be at least 1")
    if not args.time_limit > 0:
        raise InputError(f"--time-limit {args.time_limit}: must be a positive number of seconds")
    if args.pitch is not None and not args.pitch > 0:
        raise InputError(f"--pitch {args.pitch}: must be a positive length in mm")
    if args.resolution is not None and args.resolution < 1:
        raise InputError(f"--resolution {args.resolution}: must be at least 1")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: must be a whole number >= 0")
    if args.grid:
        from fabkit.stacking.placement import parse_grid

        w, d = parse_grid(args.grid, args.piles)
        if max(w, d) > args.piles:  # k piles use at most k rows and k columns
            raise InputError(f"--grid {args.grid}: a side longer than the {args.piles} piles "
                             "leaves rows no pile can use; give sides of at most --piles")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "stack",
        help="stack a model into k piles and write stacking.json",
        description="Compute a stackable tree T_s and stacked state Q_s of a model in k piles "
        "(tree stacking; k = 1 is Hamiltonian stacking), write DIR/stacking.json "
        "(fabkit.stacking/1), run.json, pictures and report.html.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
        "  fabkit stack mountain-34 --piles 2 --out out/m34\n"
        "  fabkit stack fish-852 --piles 5 --seed 1 --out out/fish\n"
        "  fabkit stack part.stl --resolution 16 --piles 4 --grid 2x2 --out out/part\n"
        "  fabkit stack table-154 --piles 4 --check     # is one tree guaranteed?\n",
    )
    add_stack_options(p)
    p.add_argument("--out", "-o", default="out/stack", metavar="DIR",
                   help="output folder (replaced only when the run succeeds; default out/stack)")
    p.add_argument("--check", action="store_true",
                   help="only answer whether a one-component k-pile stacking is guaranteed "
                   "(Sec. 4.5), without the path optimisation; writes nothing")
    p.add_argument("--tree", metavar="FILE",
                   help="stack a given unfolding: JSON with 'root' and 'hinges' "
                   "[{parent, child}] or 'edges' [[u, v]] (branch and bound, Sec. 3.1)")
    p.add_argument("--no-report", action="store_true", help="skip pictures and report.html")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.surface.readers import load_surface

    check_stack_options(args)
    if not args.check:
        check_output_dir(Path(args.out))  # refuse a bad --out before the work, not after
        check_input_outside_out(args)
    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    surface = load_surface(args.input, pitch=args.pitch, resolution=args.resolution)
    if args.piles > surface.n_faces:
        raise InputError(f"--piles {args.piles}: more piles than the model's "
                         f"{surface.n_faces} panels; use at most {surface.n_faces}")
    if args.check:
        from fabkit.stacking.guarantee import check_guarantee
        from fabkit.stacking.placement import parse_grid

        grid = parse_grid(args.grid, args.piles) if args.grid else None
        rep = check_guarantee(surface, args.piles, grid=grid, seed=args.seed)
        human = (f"{surface.name}, k = {args.piles}: one connected tree is "
                 f"{'GUARANTEED' if rep.guaranteed else 'NOT guaranteed'} ({rep.reason})")
        emit(args, human, {"model": surface.name, "piles": args.piles, **rep.__dict__})
        return 0 if rep.guaranteed else 1
    st, info = stack_surface(surface, args.piles, args.grid, args.seed, args.time_limit,
                             progress, tree_file=args.tree, workers=workers_of(args))
    info["command"] = "stack"
    with atomic_output_dir(Path(args.out)) as tmp:
        files = write_stack_outputs(tmp, st, info, pictures=not args.no_report)
    lines = summary_lines(st, info) + [f"wrote {args.out}/: " + ", ".join(files)]
    emit(args, "\n".join(lines), {"out": str(args.out), "files": files, **info})
    return 0
