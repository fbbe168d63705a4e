"""``fabkit verify FILE``: check a stacking file against every rule of ``fabkit.stacking/1``.

Exit status 0 when every rule holds (prints OK and the figures of merit), 1 when a rule is
broken (names each broken rule, the first ten in full), 2 when the file cannot be read.
"""

from __future__ import annotations

import argparse
import math

from fabkit.cli import add_common
from fabkit.cli.common import emit
from fabkit.errors import InputError
from fabkit.parse import path_option

TAU = 0.05
"""Default --tau, the spec's thickness in panel units (tests check it equals metrics.TAU)."""

SHOWN = 10
"""Broken rules printed in full; the rest are counted."""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "verify",
        help="check a stacking file against the stacking rules",
        description="Check a fabkit.stacking/1 file from its data alone (no solver): the model, "
        "the hinge tree and the stacked state against rules 1-5 of the format. Prints OK and "
        "the figures of merit, recomputed from the file; exit status 1 names the broken rules, "
        "2 means the file could not be read.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit verify out/m34/stacking.json\n"
        "  fabkit verify out/m34/stacking.json --json   # machine-readable result\n",
    )
    p.add_argument("file", metavar="FILE", type=path_option,
                   help="the stacking file (stacking.json)")
    p.add_argument("--tau", type=float, default=TAU,
                   help=f"panel thickness in panel units for vr/cr (default {TAU})")
    add_common(p)
    p.set_defaults(func=run)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        if len(v) > 12:
            return "[" + ", ".join(_fmt(x) for x in v[:12]) + f", ... ({len(v)} in all)]"
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def run(args) -> int:
    if not (args.tau > 0 and math.isfinite(args.tau)):  # inf made vr/cr NaN: not JSON
        raise InputError(f"--tau {args.tau}: must be a positive finite thickness; "
                         "try --tau 0.05")
    from fabkit.exchange.stacking_json import load_stacking_dict, stacking_from_dict
    from fabkit.stacking.exactness import exactness
    from fabkit.stacking.metrics import METRIC_NAMES, compute_metrics
    from fabkit.stacking.verify import verify_dict

    d = load_stacking_dict(args.file)
    violations = verify_dict(d)
    if violations:
        rules = sorted({v.rule for v in violations})
        lines = [f"{args.file}: FAILED, {len(violations)} problem(s); broken: {', '.join(rules)}"]
        lines += [f"  {v.message}" for v in violations[:SHOWN]]
        if len(violations) > SHOWN:
            lines.append(f"  ... and {len(violations) - SHOWN} more (see --json)")
        emit(args, "\n".join(lines), {
            "file": str(args.file), "ok": False, "broken": rules,
            "violations": [{"rule": v.rule, "message": v.message} for v in violations]})
        return 1
    st = stacking_from_dict(d, str(args.file))
    m = compute_metrics(st, tau=args.tau)
    width = max(len(k) for k in METRIC_NAMES)
    lines = [f"{args.file}: OK ({st.n} panels, model {st.surface.name!r}; rules 1-5 hold)"]
    lines += [f"  {k:<{width}}  {_fmt(m[k])}" for k in METRIC_NAMES]
    ex = exactness(st)  # information only: the format's rules say nothing about thickness
    lines.append(f"  {ex.line()}")
    emit(args, "\n".join(lines), {"file": str(args.file), "ok": True, "broken": [],
                                  "violations": [], "metrics": m, "exact": ex.as_dict()})
    return 0
