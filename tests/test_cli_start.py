"""Fast start, measured by what is imported (not by wall time): ``fabkit --help``,
``--version`` and refused options never import the heavy libraries; global options work
before or after the subcommand."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from fabkit import __version__
from fabkit.cli import main

HEAVY = ("build123d", "OCP", "trimesh", "matplotlib", "manifold3d", "scipy", "sklearn",
         "networkx", "rich", "PIL")


def _imported(argv: list[str]) -> tuple[int, set[str], str]:
    """Exit status, top-level packages imported and stderr of ``python -X importtime -m fabkit``."""
    p = subprocess.run([sys.executable, "-X", "importtime", "-m", "fabkit", *argv],
                       capture_output=True, text=True, env=dict(os.environ), timeout=120)
    mods = set()
    err_lines = []
    for line in p.stderr.splitlines():
        if line.startswith("import time:"):
            name = line.rsplit("|", 1)[-1].strip()
            mods.add(name.split(".")[0])
        else:
            err_lines.append(line)
    return p.returncode, mods, "\n".join(err_lines)


@pytest.mark.parametrize("argv, code", [
    (["--help"], 0),
    (["--version"], 0),
    (["build", "--help"], 0),
    (["stack", "--help"], 0),
    (["build", "l-14", "--piles", "0"], 2),
    (["--quiet", "build", "l-14", "--piles", "0"], 2),
    (["stack", "l-14", "--grid", "9x9", "--json"], 2),
    (["build", "l-14", "--template", "no-such-template"], 2),
    (["build", "l-14", "--set", "hinge.pin_diameter=99"], 2),
    (["check", "/nonexistent-folder"], 2),
    (["bench", "--no-such-option"], 2),
])
def test_start_imports_no_heavy_library(argv, code):
    rc, mods, err = _imported(argv)
    assert rc == code, err
    assert not (mods & set(HEAVY)), sorted(mods & set(HEAVY))
    if code == 2:
        assert err.count("\n") == 0 and err.startswith("fabkit: error: "), err


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"fabkit {__version__}"


@pytest.mark.parametrize("where", ["before", "after"])
def test_global_options_before_or_after_the_subcommand(where, capsys):
    opts = ["--quiet", "--json"]
    argv = [*opts, "models"] if where == "before" else ["models", *opts]
    assert main(argv) == 0
    out = capsys.readouterr()
    assert out.out.lstrip().startswith(("{", "[")), out.out[:80]


def test_bench_help_lists_only_the_scripts_options(capsys):
    from fabkit.cli.bench_cmd import bench_parser, load_bench

    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    text = capsys.readouterr().out
    script = {a.option_strings[-1] for a in load_bench().build_parser()._actions}
    shown = set(re.findall(r"\[(--[a-z-]+)", text.split("\n\n")[0]))  # the usage lines
    assert "--quick" in shown
    assert shown <= script | {"--help", "--json", "--debug", "--quiet"}, shown - script
    for opt in script - {"--help"}:  # every listed option is accepted
        assert opt in {o for a in bench_parser()._actions for o in a.option_strings}
