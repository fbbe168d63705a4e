"""``fabkit bench``: run the tree-stacking benchmark (paper Sec. 5) -> docs/benchmarks.md.

The benchmark itself is ``bench/run_bench.py`` in the source checkout (it is a script, not
package code: it prints progress and writes files). This command finds that file next to the
installed ``fabkit`` package (an editable install of the checkout) and runs it with the same
options; an installed wheel has no ``bench/`` folder, so there the command says that the
benchmark ships with the source checkout only.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import fabkit
from fabkit.cli import add_common
from fabkit.cli.common import emit
from fabkit.errors import InputError


def _find_script() -> Path:
    """bench/run_bench.py beside the package (editable install) or in the current folder
    (a source checkout with a plain install, as CI runs it)."""
    for base in (Path(fabkit.__file__).resolve().parent.parent, Path.cwd()):
        if (base / "bench" / "run_bench.py").is_file():
            return base / "bench" / "run_bench.py"
    return Path(fabkit.__file__).resolve().parent.parent / "bench" / "run_bench.py"


SCRIPT = _find_script()
"""Where the benchmark lives in a source checkout."""

EPILOG = """\
examples:
  fabkit bench --quick --out /tmp/bench   # smoke test: small models, k = 1..3 (seconds)
  fabkit bench                            # full run into the checkout's docs/ (minutes)
  fabkit bench --save-results r.json      # keep the raw records; re-render with --from-results

Same as: python bench/run_bench.py [options]. Writes benchmarks.md and bench-*.png.
"""


def load_bench():
    """Import bench/run_bench.py of the checkout as module ``run_bench``; InputError if absent."""
    if not SCRIPT.is_file():
        raise InputError(f"{SCRIPT}: not found; the benchmark ships with the source checkout "
                         "only (git clone, pip install -e .)")
    if "run_bench" in sys.modules:
        return sys.modules["run_bench"]
    spec = importlib.util.spec_from_file_location("run_bench", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["run_bench"] = module  # worker processes unpickle functions by module name
    spec.loader.exec_module(module)
    return module


DESCRIPTION = ("Solve every built-in model at k = 1 (Hamiltonian) and 2..6 piles and random "
               "polycubes of about 250-2000 faces at k = 2..6; verify each stacking and write "
               "benchmarks.md (tables like the paper's Figs. 12-15 and 17, the refusals and the "
               "targets) and bench-*.png.")


def register(subparsers) -> None:
    """The bench parser takes its options from bench/run_bench.py only when ``fabkit bench``
    runs (``main`` passes the rest of the command line to :func:`run`): every other command
    starts without reading the script, and ``fabkit bench --help`` lists exactly the options
    the script has (none invented when there is no checkout)."""
    p = subparsers.add_parser("bench", add_help=False,
                              help="run the tree-stacking benchmark (source checkout only)",
                              description=DESCRIPTION)
    p.set_defaults(func=run, takes_rest=True)


def bench_parser() -> argparse.ArgumentParser:
    """The full ``fabkit bench`` parser: the script's options and the global ones."""
    from fabkit.cli import Parser

    p = Parser(prog="fabkit bench", description=DESCRIPTION, epilog=EPILOG,
                formatter_class=argparse.RawDescriptionHelpFormatter)
    load_bench().build_parser(p)
    add_common(p)
    return p


def run(args: argparse.Namespace, rest: list[str] | None = None) -> int:
    bench = load_bench()
    args = bench_parser().parse_args(list(rest or []), namespace=args)
    log = None if args.quiet else (lambda s: print(s, file=sys.stderr, flush=True))
    summary = bench.run(args, log=log)
    human = [f"wrote {summary['markdown']} ({summary['runs']} runs in {summary['seconds']} s: "
             f"{summary['ok']} ok, {summary['refused']} refused, {summary['crash']} crashes, "
             f"{summary['invalid']} invalid, {summary['bad input']} bad input)"]
    human += [f"  {v:8s} {t}: {m}" for t, m, v in summary["targets"]]
    emit(args, "\n".join(human), summary)
    return 0
