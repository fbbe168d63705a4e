"""The ``fabkit`` command: one entry point, one module per subcommand, a thin layer over
``fabkit.pipeline`` (no pipeline decision lives here: the commands parse, call, print).

Each subcommand module defines ``register(subparsers)``, which adds its parser and sets
``func`` to a ``run(args) -> int``. Exit status: 0 success, 1 a check failed, 2 bad input.
Subcommand modules import only light modules at load time and refuse bad options before
importing the heavy ones (build123d, manifold3d, trimesh, matplotlib), so that ``--help``,
``--version`` and refusals answer at once (tests/test_cli_start.py measures the imports).
The global options ``--quiet``, ``--json``, ``--debug`` work before or after the subcommand.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from fabkit.errors import FabkitError

# Subcommand modules, in the order --help lists them. A module missing from a partial
# checkout is skipped rather than breaking the whole command.
SUBCOMMANDS = ("stack", "build", "check", "verify", "models", "templates", "printers",
               "coupon", "report", "bench")


class Parser(argparse.ArgumentParser):
    """argparse with the project's rule for bad options: one line, exit status 2."""

    def error(self, message: str) -> None:  # noqa: D401
        self.exit(2, f"fabkit: error: {message} (see 'fabkit {self.prog.split()[-1]} --help')\n"
                  if " " in self.prog else f"fabkit: error: {message} (see 'fabkit --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="fabkit",
        description="Fold a shape into a tree of hinged thick panels that stacks into a few "
        "compact piles, and build it as printable solids.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  fabkit build                      # default model into out/\n"
        "  fabkit stack mountain-34 --piles 2 --out out/m34\n"
        "  fabkit verify out/m34/stacking.json\n",
    )
    from fabkit import __version__

    parser.add_argument("--version", action="version", version=f"fabkit {__version__}")
    add_common(parser, top=True)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"fabkit.cli.{name}_cmd")
        except ModuleNotFoundError as exc:
            if exc.name == f"fabkit.cli.{name}_cmd":
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args, rest = parse(argv)
    return run(args, rest, debug=bool(getattr(args, "debug", False)) or "--debug" in argv)


def parse(argv: list[str]) -> tuple[argparse.Namespace, list[str]]:
    """(options, the arguments a pass-through command takes as they are); no arguments or
    only global options mean ``build`` (the README's default model into out/). Unknown
    options exit 2 here, before any work."""
    parser = build_parser()
    if not argv:
        argv = ["build"]
    args, rest = parser.parse_known_args(argv)
    if not getattr(args, "takes_rest", False):
        args, rest = parser.parse_args(argv), []
    if not getattr(args, "func", None):
        args, rest = parser.parse_args([*argv, "build"]), []
    return args, rest


def run(args: argparse.Namespace, rest: list[str], debug: bool = False) -> int:
    """Call the parsed command; a FabkitError, a failing file system, an interrupt or
    running out of memory becomes one line on stderr and its exit status (tracebacks with
    ``debug``)."""
    try:
        call = args.func(args, rest) if getattr(args, "takes_rest", False) else args.func(args)
        return int(call or 0)
    except FabkitError as exc:
        if debug:
            traceback.print_exc()
        print(f"fabkit: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # the reader of the output went away ('fabkit models | head')
        try:  # keep the interpreter's final flush from raising again
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return 141
    except OSError as exc:  # the file system failed us (disk full, folder removed, ...)
        if debug:
            traceback.print_exc()
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"fabkit: error: {where}{exc.strerror or exc}; check the disk and the path",
              file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("fabkit: interrupted; earlier results were left as they were", file=sys.stderr)
        return 130
    except (MemoryError, RecursionError) as exc:
        if debug:
            traceback.print_exc()
        print(f"fabkit: error: out of resources ({type(exc).__name__}); try a smaller model",
              file=sys.stderr)
        return 2


def add_common(p: argparse.ArgumentParser, top: bool = False) -> None:
    """The global options, on the main parser (``top``) and on every subcommand; a
    subcommand's copy has no default, so the option counts wherever it is given."""
    default = False if top else argparse.SUPPRESS
    p.add_argument("--json", action="store_true", default=default,
                   help="print machine-readable JSON")
    p.add_argument("--debug", action="store_true", default=default,
                   help="show tracebacks of errors")
    p.add_argument("--quiet", action="store_true", default=default, help="no progress output")


if __name__ == "__main__":
    sys.exit(main())
