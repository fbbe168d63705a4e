"""``fabkit templates [NAME]``: list the fabrication templates with their fields."""

from __future__ import annotations

import argparse

from fabkit.cli import add_common
from fabkit.cli.common import emit


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "templates",
        help="list fabrication templates and their fields",
        description="List the shipped fabrication templates (one per process) with every field, "
        "its value and what it means, and the derived design numbers (pitch, hinge offset e, "
        "knuckle radius, hinge length). Any field can be overridden in 'fabkit build' with "
        "--set section.field=value.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit templates\n  fabkit templates fdm-pla\n"
        "  fabkit templates sls-nylon --json\n",
    )
    p.add_argument("name", nargs="?", default=None, help="show only this template")
    add_common(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from fabkit.fabrication.template import load_template, template_names, template_text

    names = [args.name] if args.name else template_names()
    out, data = [], {}
    for n in names:
        tpl = load_template(n, validate=False)
        text = template_text(n)
        derived = tpl.summary()
        data[n] = {"fields": tpl.fields, "derived": derived}
        out.append(f"== {n} ==")
        out.append(text.rstrip())
        out.append("# derived: " + ", ".join(f"{k} {v:g}" for k, v in derived.items()))
        out.append("")
    emit(args, "\n".join(out).rstrip(), data)
    return 0
