"""``fabkit coupon``: a printable strip of the template's hinge at a range of clearances."""

from __future__ import annotations

import argparse

from fabkit.cli import add_common
from fabkit.cli.common import emit
from fabkit.parse import int_option


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "coupon",
        help="write a clearance test strip of a template's hinge (STL + 3MF)",
        description="Write coupon.stl and coupon.3mf: one strip with the template's hinge at "
        "--count clearances spaced --step mm around the template's radial clearance (radial "
        "and axial clearance both set to the sample's value). Each flap carries its "
        "clearance in hundredths of a mm as raised digits; a notch in the strip marks the "
        "template's own value. Print it in your material and pick the tightest sample that "
        "turns freely, then --set hinge.radial_clearance=... in 'fabkit build'.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit coupon --template fdm-pla --out out/coupon\n"
        "  fabkit coupon --template sls-nylon --count 5 --step 0.1 --out out/coupon-sls\n",
    )
    p.add_argument("--template", "-t", default="fdm-pla", help="template (default fdm-pla)")
    p.add_argument("--out", "-o", default="out/coupon", help="output folder (default out/coupon)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a template field (repeatable)")
    p.add_argument("--count", type=int_option, default=7, help="number of samples (default 7)")
    p.add_argument("--step", type=float, default=0.05, help="clearance step in mm (default 0.05)")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.pipeline import coupon

    c = coupon(args.template, args.overrides, args.count, args.step)
    files = c.export(args.out)
    lines = c.summary_lines() + [f"wrote {args.out}/coupon.stl ({files['coupon.stl']} "
                                 "triangles), coupon.3mf, coupon.json"]
    emit(args, "\n".join(lines), {"template": c.template.name, "clearances": c.clearances,
                                  "measured": c.measured, "out": args.out})
    return 0
