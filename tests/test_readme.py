"""The README's library example runs as written, and its opening commands exist."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_readme_library_example_runs_as_written():
    blocks = _python_blocks()
    assert len(blocks) == 1, "the README holds one library example"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], str(README), "exec"), {"__name__": "readme"})
    lines = out.getvalue().splitlines()
    assert lines[1] == "1.0"  # the Hamiltonian baseline's avg_chain_norm
    assert lines[2].startswith("True ") and "('folded', 'ok')" in lines[2]
    files = eval(lines[3])  # noqa: S307 - our own printed list
    for name in ("stacking.json", "run.json", "checks.json", "template.json", "bom.csv",
                 "stacked.stl", "stacked.3mf", "folded.3mf", "report.html"):
        assert name in files


def test_readme_opening_commands_are_the_documented_ones():
    head = README.read_text().split("\n```\n", 2)[0]
    assert "fabkit build mountain-34 --piles 2 --out out" in head
    assert "pytest -q" in head
