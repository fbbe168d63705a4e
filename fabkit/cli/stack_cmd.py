"""``fabkit stack INPUT``: tree stacking into k piles, the stacking file and its report."""

from __future__ import annotations

import argparse
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import TerminalProgress, emit
from fabkit.errors import InputError
from fabkit.parse import check_path, int_option
from fabkit.pipeline import DEFAULT_MODEL, DEFAULT_TIME_LIMIT


def add_stack_options(p: argparse.ArgumentParser, default_piles: int = 2) -> None:
    """The input and solver options that ``stack`` and ``build`` share."""
    p.add_argument("input", nargs="?", default=DEFAULT_MODEL, metavar="INPUT",
                   help=f"a built-in model name (see 'fabkit models') or a file: voxel .txt/.xyz/"
                   f".npy, quad .obj, triangle .stl/.obj/.ply/.off/.glb (default {DEFAULT_MODEL})")
    p.add_argument("--piles", "-k", type=piles_arg, default=default_piles, metavar="K|auto",
                   help=f"number of piles k (1 = Hamiltonian stacking; default {default_piles}); "
                   "'auto': the fewest piles that fit --max-height")
    p.add_argument("--max-height", type=int_option, metavar="N",
                   help="highest stack in levels: with --piles auto chooses k, else refuses a "
                   "k whose piles may be higher (ceil(n/k) + 1 levels)")
    p.add_argument("--grid", metavar="WxD", help="pile grid, e.g. 2x2 or 3x1 "
                   "(default: the most compact footprint for k)")
    p.add_argument("--seed", type=int_option, default=0, help="random seed (same seed, same files)")
    p.add_argument("--inexact", action="store_true",
                   help="allow trees whose 90-degree folds mix valley and mountain (fine for "
                   "thin panels; thick panels then miss the shape). Default: exact stackings "
                   "only, and a clear refusal when none is found")
    p.add_argument("--plannable", action="store_true",
                   help="make the unfolding plan a constraint of the search: the stacking with "
                   "the fewest pile pieces entered by a turning side fold wins, before "
                   "position error and chain length, and when that stacking is forecast "
                   "unlikely to unfold, the lowest swing load of 4 more seeds' stackings "
                   "(issues 12.3, 10.4; docs/benchmarks.md has what it costs)")
    p.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT, metavar="S",
                   help="cut the solver short after S seconds of wall time (default: no "
                   "limit; every search stops on a budget of counted work, so the answer is "
                   "the same on any machine); a cut run says so on the terminal and in "
                   "run.json, and may differ from an uncut one")
    p.add_argument("--workers", type=int_option, default=None, metavar="N",
                   help="processes for the solver's independent rounds (default: every core; "
                   "the result is the same for any N)")
    p.add_argument("--pitch", type=float, metavar="MM",
                   help="panel edge for voxelizing a triangle mesh")
    p.add_argument("--resolution", type=int_option, metavar="N",
                   help="panels along the longest side of a triangle mesh (default 12)")
    p.add_argument("--subdivide", type=int_option, default=1, metavar="M",
                   help="split every panel into M x M (the same shape, panels of 1/M the "
                   "edge); 2 makes every facet even, so models with odd facets (towers, "
                   "balls, polycubes) get exact stackings")


def check_input_outside_out(args) -> None:
    """Refuse an input file (the model, a --tree file) inside --out: a successful run replaces
    that folder as a whole."""
    out = Path(args.out).resolve()
    for what, given in (("input", args.input), ("--tree file", getattr(args, "tree", None))):
        if not given:
            continue
        src = check_path(str(given), "" if what == "input" else "--tree")
        try:
            inside = src.exists() and (src.resolve() == out or out in src.resolve().parents)
        except OSError:
            continue  # the reader names what is wrong with the path
        if inside:
            raise InputError(f"{given}: the {what} lies inside --out {args.out}, which the run "
                             "replaces as a whole; move it or choose another --out")


def piles_arg(text: str) -> int | str:
    """--piles: a whole number or 'auto'."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int_option(text)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{exc} or 'auto'") from None


def check_stack_options(args) -> None:
    """Refuse impossible options before any work (exit 2): fabkit.pipeline's rules."""
    from fabkit.pipeline import check_stack_options as check

    check(args.piles, args.seed, args.grid, args.time_limit, args.pitch, args.resolution,
          args.workers, args.max_height, args.subdivide)


def resolve_piles(args, surface) -> None:
    """Set ``args.piles`` for the loaded model (fabkit.pipeline.pile_count)."""
    from fabkit.pipeline import pile_count

    args.piles = pile_count(surface, args.piles, args.max_height)
    check_stack_options(args)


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
    from fabkit.export.folder import check_output_dir
    from fabkit.pipeline import load, stack

    check_stack_options(args)
    if not args.check:
        check_output_dir(Path(args.out))  # refuse a bad --out before the work, not after
        check_input_outside_out(args)
    progress = TerminalProgress(enabled=not (args.quiet or args.json))
    surface = load(args.input, pitch=args.pitch, resolution=args.resolution,
                   subdivide=args.subdivide)
    resolve_piles(args, surface)
    if args.check:
        from fabkit.pipeline import parse_grid
        from fabkit.stacking.guarantee import check_guarantee

        if args.piles > surface.n_faces:
            raise InputError(f"--piles {args.piles}: more piles than the model's "
                             f"{surface.n_faces} panels; use at most {surface.n_faces}")
        grid = parse_grid(args.grid, args.piles) if args.grid else None
        rep = check_guarantee(surface, args.piles, grid=grid, seed=args.seed)
        human = (f"{surface.name}, k = {args.piles}: one connected tree is "
                 f"{'GUARANTEED' if rep.guaranteed else 'NOT guaranteed'} ({rep.reason})")
        emit(args, human, {"model": surface.name, "piles": args.piles, **rep.__dict__})
        return 0 if rep.guaranteed else 1
    result = stack(surface, args.piles, seed=args.seed, grid=args.grid,
                   time_limit=args.time_limit, progress=progress, tree=args.tree,
                   workers=args.workers, exact=not args.inexact,
                   max_height=args.max_height, plannable=args.plannable)
    files = result.export(args.out, report=not args.no_report, progress=progress)
    lines = result.summary_lines() + [f"wrote {args.out}/: " + ", ".join(files)]
    emit(args, "\n".join(lines), {"out": str(args.out), "files": files,
                                  **result.record(report=not args.no_report)})
    return 0
