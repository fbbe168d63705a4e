"""``fabkit coupon``: a printable strip of the template's hinge at a range of clearances."""

from __future__ import annotations

import argparse
from pathlib import Path

from fabkit.cli import add_common
from fabkit.cli.common import emit
from fabkit.errors import InputError
from fabkit.export.folder import atomic_output_dir, write_json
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
    import numpy as np

    from fabkit.export.meshes import MeshCache, write_3mf, write_stl
    from fabkit.fabrication.coupon import build_coupon, clearances
    from fabkit.fabrication.template import load_template

    if not 1 <= args.count <= 25:
        raise InputError(f"--count {args.count}: must be between 1 and 25")
    if not 0 < args.step <= 1:
        raise InputError(f"--step {args.step}: must be in (0, 1] mm")
    tpl = load_template(args.template, args.overrides)
    values = clearances(tpl, args.count, args.step)
    bodies = build_coupon(tpl, values)
    parts = {b.name: b.solid for b in bodies}
    names = [b.name for b in bodies]
    measured = {}
    strip = parts["strip"]
    for c in values:
        label = f"{round(c * 100):02d}"
        pin = parts[f"pin-c{label}"]
        measured[label] = round(min(pin.min_gap(strip, 2.0), pin.min_gap(parts[f"flap-c{label}"],
                                                                         2.0)), 4)
    cache = MeshCache(lambda k: parts[k])
    eye = np.repeat(np.eye(4)[None], len(names), axis=0)
    with atomic_output_dir(Path(args.out)) as tmp:
        tris = write_stl(tmp / "coupon.stl", names, eye, cache, header="fabkit coupon")
        write_3mf(tmp / "coupon.3mf", names, names, eye, cache, object_name="coupon")
        write_json(tmp / "coupon.json", {"template": tpl.name, "clearances_mm": values,
                                         "measured_pin_gap_mm": measured})
    lines = [f"coupon of {tpl.name}: {len(values)} samples, clearances "
             + ", ".join(f"{v:g}" for v in values) + " mm (labels in 1/100 mm)",
             "measured pin gap: " + ", ".join(f"{k}: {v:g}" for k, v in measured.items()),
             f"wrote {args.out}/coupon.stl ({tris} triangles), coupon.3mf, coupon.json"]
    emit(args, "\n".join(lines), {"template": tpl.name, "clearances": values,
                                  "measured": measured, "out": args.out})
    return 0
