"""``fabkit report DIR``: (re)write the pictures and ``report.html`` of a run folder.

The page opens offline from ``file://`` (three.js is inlined); it shows the figures of merit
against Hamiltonian one-pile stacking, the pile heights, the pictures, the template, each
check's result, links to every file and a fold viewer. Exit status 2 when DIR holds no
stacking file. An ``unfold.json`` that cannot be played (not of this stacking, unreadable) is
named in the page and in one warning line on stderr; the page is still written (exit 0).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import emit
from fabkit.errors import InputError
from fabkit.parse import path_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report",
        help="write the pictures and report.html of a run folder",
        description="Write model.png, stacked.png, tree.png (and solids-*.png when the folder "
        "has stacked.stl/folded.stl) and report.html into DIR, the folder that 'fabkit stack' "
        "or 'fabkit build' wrote. The page works offline: open it in any browser; its slider "
        "folds the structure between the stacked state and the 3D shape.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit stack mountain-34 --piles 2 --out out/m34\n"
        "  fabkit report out/m34            # writes out/m34/report.html\n"
        "  fabkit report out/m34 --no-pictures   # only the page, keep the PNGs\n",
    )
    p.add_argument("dir", metavar="DIR", type=path_option,
                   help="run folder with stacking.json (and run.json)")
    p.add_argument("--no-pictures", action="store_true",
                   help="do not redraw the PNG pictures (faster; the page shows those present)")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.report import load_run, write_report

    folder = Path(args.dir)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such folder; give the --out folder of 'fabkit stack' "
                         "or 'fabkit build'")
    if not (folder / "stacking.json").is_file():
        raise InputError(f"{folder}: no stacking.json here; give the --out folder of "
                         "'fabkit stack' or 'fabkit build'")
    run_folder = load_run(folder)
    page = write_report(run_folder, pictures=not args.no_pictures)
    pictures = sorted(p.name for p in folder.glob("*.png"))
    why = run_folder.plan_error
    if why is not None:
        # the page says so in its guide; say it here too, where the user is looking
        print(f"fabkit: warning: {folder / 'unfold.json'} cannot be played ({why}); the page "
              "shows the straight unfolding instead; run 'fabkit build' again to write a "
              "plan of this stacking", file=sys.stderr)
    emit(args, f"wrote {page}\nopen it in a browser: {page.resolve().as_uri()}",
         {"report": str(page), "pictures": pictures, "plan_error": why})
    return 0
