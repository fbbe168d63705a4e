"""``fabkit printers``: the printer presets (build volumes and where they come from)."""

from __future__ import annotations

import argparse

from fabkit.cli import add_common
from fabkit.cli.common import emit


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "printers",
        help="list the printer presets for 'fabkit build --printer NAME'",
        description="List the printer presets: each one's build volume (width x depth x "
        "height, mm) as its maker publishes it. 'fabkit build --printer NAME' (or --bed WxDxH) "
        "chooses the piles, grid and panel edge so that the printed stack fits.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit printers\n  fabkit build fish-852 --printer bambu-x1\n",
    )
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.printers import MARGIN_MM, PRINTERS, printers_table

    data = {"margin_mm": MARGIN_MM, "printers": {
        p.name: {"label": p.label, "bed_mm": [p.width, p.depth, p.height], "source": p.source}
        for p in PRINTERS.values()}}
    emit(args, printers_table(), data)
    return 0
