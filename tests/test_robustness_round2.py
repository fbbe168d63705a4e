"""Issue 14, round two: the defects an attack found past docs/robustness.md.

Each test fails on the main before the fix: a folder recognised as a run folder only by
fabkit's marker, a --tree file inside --out, stale temporary folders of a killed run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fabkit.cli import main
from fabkit.export import folder as common


def _run(argv: list[str], cwd: Path, capsys) -> tuple[int, str]:
    old = Path.cwd()
    os.chdir(cwd)
    try:
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    _, err = capsys.readouterr()
    return code, err


def _one_line_refusal(code: int, err: str, names: str) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("fabkit: error: "), err
    assert names in lines[0], lines[0]


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


# ----------------------------------------------------------------------------- run folders


def test_a_foreign_run_json_does_not_make_a_run_folder(tmp_path, capsys):
    p = tmp_path / "p"
    p.mkdir()
    (p / "run.json").write_text('{"tool":"other"}\n')
    (p / "thesis.tex").write_text("x\n")
    code, err = _run(["stack", "l-14", "--out", "p", "--no-report"], tmp_path, capsys)
    _one_line_refusal(code, err, common.MARKER)
    assert (p / "thesis.tex").read_text() == "x\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["p"]


def test_a_forged_marker_of_another_format_is_not_fabkits(tmp_path, capsys):
    p = tmp_path / "p"
    p.mkdir()
    (p / common.MARKER).write_text('{"format": "other/1", "tool": "fabkit"}\n')
    (p / "thesis.tex").write_text("x\n")
    code, err = _run(["stack", "l-14", "--out", "p", "--no-report"], tmp_path, capsys)
    _one_line_refusal(code, err, "--out p")
    assert (p / "thesis.tex").exists()


def test_every_run_writes_the_marker_and_may_replace_its_own_folder(tmp_path, capsys):
    assert _run(["stack", "l-14", "--out", "r", "--no-report"], tmp_path, capsys)[0] == 0
    marker = json.loads((tmp_path / "r" / common.MARKER).read_text())
    assert marker == {"format": common.RUN_FORMAT, "tool": "fabkit"}
    assert common.MARKER not in json.loads((tmp_path / "r" / "run.json").read_text())["files"]
    assert _run(["stack", "l-14", "--out", "r", "--no-report"], tmp_path, capsys)[0] == 0
    assert _run(["coupon", "--out", "c", "--count", "2"], tmp_path, capsys)[0] == 0
    assert common.is_run_folder(tmp_path / "c")


def test_a_tree_file_inside_out_is_refused(tmp_path, capsys):
    assert _run(["stack", "l-14", "--out", "r", "--no-report"], tmp_path, capsys)[0] == 0
    st = json.loads((tmp_path / "r" / "stacking.json").read_text())
    tree = tmp_path / "r" / "tree.json"
    tree.write_text(json.dumps({"root": st["root"], "hinges": st["hinges"]}))
    before = sorted(x.name for x in (tmp_path / "r").iterdir())
    code, err = _run(["stack", "l-14", "--tree", "r/tree.json", "--out", "r", "--no-report"],
                     tmp_path, capsys)
    _one_line_refusal(code, err, "r/tree.json")
    assert sorted(x.name for x in (tmp_path / "r").iterdir()) == before


def test_stale_temporaries_of_a_killed_run_are_removed_by_the_next(tmp_path, capsys):
    dead = _dead_pid()
    stale = tmp_path / ".r.tmp-abc123"
    stale.mkdir()
    common._write_marker(stale, pid=dead)
    (stale / "stacking.json").write_text("half")
    old = tmp_path / f".r.old-{dead}"
    old.mkdir()
    common._write_marker(old)
    live = tmp_path / ".r.tmp-live"  # another run still writing: not ours to remove
    live.mkdir()
    common._write_marker(live, pid=os.getpid())
    foreign = tmp_path / ".r.tmp-mine"  # the user's, no marker
    foreign.mkdir()
    (foreign / "notes").write_text("keep")
    assert _run(["stack", "l-14", "--out", "r", "--no-report"], tmp_path, capsys)[0] == 0
    names = sorted(x.name for x in tmp_path.iterdir())
    assert names == sorted(["r", live.name, foreign.name]), names
    assert (foreign / "notes").read_text() == "keep"


@pytest.mark.parametrize("sig", ["SIGKILL", "SIGHUP-ignored"])
def test_killed_while_writing_leaves_what_the_next_run_removes(tmp_path, capsys, sig):
    """A process killed by SIGKILL (or a SIGHUP it ignores, then SIGKILL) in the middle of
    writing its run folder cannot clean up; the next run into the same --out does."""
    ignore = "signal.signal(signal.SIGHUP, signal.SIG_IGN); " if "HUP" in sig else ""
    code = ("import os, signal\n"
            "from pathlib import Path\n"
            "from fabkit.export.folder import atomic_output_dir\n"
            "with atomic_output_dir(Path('r')) as tmp:\n"
            "    (tmp / 'stacking.json').write_text('half')\n"
            f"    {ignore}os.kill(os.getpid(), signal.SIGKILL)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True)
    assert r.returncode == -9, r.stderr
    assert [x.name for x in tmp_path.iterdir() if ".r.tmp-" in x.name], "nothing left behind"
    assert _run(["stack", "l-14", "--out", "r", "--no-report"], tmp_path, capsys)[0] == 0
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r"]
