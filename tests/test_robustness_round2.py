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
from helpers import assert_one_line_refusal as _one_line_refusal
from helpers import run_cli as _run

from fabkit.cli import main
from fabkit.export import folder as common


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


# ----------------------------------------------------------------------------- integers

HUGE = "9" * 5000


@pytest.mark.parametrize("argv,names", [
    (["stack", "l-14", "--grid", HUGE + "x1"], "--grid"),
    (["stack", "l-14", "--piles", HUGE], "--piles"),
    (["stack", "l-14", "--seed", HUGE], "--seed"),
    (["stack", "in.obj", "--resolution", HUGE], "--resolution"),
    (["build", "l-14", "--set", "hinge.knuckles=" + HUGE], "hinge.knuckles"),
    (["coupon", "--count", HUGE], "--count"),
], ids=["grid", "piles", "seed", "resolution", "set", "count"])
def test_options_with_5000_digit_integers_are_one_line(tmp_path, capsys, argv, names):
    code, err = _run([*argv, "--out", "o"], tmp_path, capsys)
    _one_line_refusal(code, err, names)
    assert "15 digits" in err and not (tmp_path / "o").exists()


def test_parse_int_is_bounded_before_converting():
    from fabkit.errors import InputError
    from fabkit.parse import MAX_INT, parse_int

    assert parse_int(" -12 ", "x") == -12 and parse_int(str(MAX_INT), "x") == MAX_INT
    for bad in (str(MAX_INT + 1), "9" * 10**6, "1e3", "", "٣", "0x10", "1_0"):
        with pytest.raises(InputError, match="^x: "):
            parse_int(bad, "x")


# ----------------------------------------------------------------------------- read-back


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("b") / "b"
    assert main(["build", "l-14", "--no-step", "--no-motion", "--no-report", "--out", str(out),
                 "--quiet"]) == 0
    return out


def _tampered(build_dir: Path, tmp_path: Path, name: str, edit) -> Path:
    import shutil

    d = tmp_path / "t"
    shutil.copytree(build_dir, d)
    data = json.loads((d / name).read_text())
    edit(data)
    (d / name).write_text(json.dumps(data))
    return d


def _swap_children(d):
    h = d["hinges"]
    h[0]["child"], h[1]["child"] = h[1]["child"], h[0]["child"]


TAMPER = {
    "edge-0": ("template.json", lambda d: d["panel"].__setitem__("edge", 0), "panel.edge"),
    "knuckles-0": ("template.json", lambda d: d["hinge"].__setitem__("knuckles", 0),
                   "hinge.knuckles"),
    "edge-word": ("template.json", lambda d: d["panel"].__setitem__("edge", "big"),
                  "panel.edge"),
    "no-hinge-section": ("template.json", lambda d: d.pop("hinge"), "hinge"),
    "min-clearance-neg": ("template.json",
                          lambda d: d["process"].__setitem__("min_clearance", -1),
                          "process.min_clearance"),
    "fold-unknown": ("stacking.json", lambda d: d["hinges"][0].__setitem__("fold", "zigzag"),
                     "hinges[0].fold"),
    "hinge-not-adjacent": ("stacking.json", _swap_children, "share no edge"),
    "run-options-list": ("run.json", lambda d: d.__setitem__("options", [1]), "'options'"),
    "run-seconds-word": ("run.json", lambda d: d.__setitem__("seconds", "fast"), "'seconds'"),
}


@pytest.mark.parametrize("cmd", ["check", "report"])
@pytest.mark.parametrize("case", sorted(TAMPER))
def test_read_back_is_validated(build_dir, tmp_path, capsys, cmd, case):
    name, edit, names = TAMPER[case]
    if cmd == "check" and name == "run.json":
        pytest.skip("fabkit check does not read run.json")
    d = _tampered(build_dir, tmp_path, name, edit)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    code, err = _run([cmd, str(d)], tmp_path, capsys)
    _one_line_refusal(code, err, names)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before


@pytest.mark.parametrize("value,names", [
    ("process.min_clearance=-1", "process.min_clearance"),
    ("process.min_clearance=0", "process.min_clearance"),
    ("hinge.radial_clearance=-0.5", "hinge.radial_clearance"),
    ("hinge.axial_clearance=nan", "hinge.axial_clearance"),
    ("process.min_gap=nan", "process.min_gap"),
    ("process.min_wall=inf", "process.min_wall"),
    ("hinge.segments=100000000", "at most 1024"),
    ("hinge.knuckles=100001", "hinge.knuckles"),
])
def test_process_limits_cannot_be_switched_off(tmp_path, capsys, value, names):
    code, err = _run(["build", "l-14", "--set", value, "--no-step", "--out", "o"], tmp_path,
                     capsys)
    if names == "at most 1024":
        names = "hinge.segments"
        assert "1024" in err, err
    _one_line_refusal(code, err, names)
    assert not (tmp_path / "o").exists()


def test_verify_tau_inf_is_refused_never_nan(tmp_path, capsys):
    assert _run(["stack", "l-14", "--out", "r", "--no-report"], tmp_path, capsys)[0] == 0
    for tau in ("inf", "nan", "-inf"):
        code, err = _run(["verify", "r/stacking.json", "--tau", tau, "--json"], tmp_path,
                         capsys)
        _one_line_refusal(code, err, "--tau")


# ----------------------------------------------------------------------------- limits up front


def test_obj_polygon_over_four_vertices_refused_before_triangulating(tmp_path, capsys):
    import math

    n = 50_000
    (tmp_path / "poly.obj").write_text(
        "".join(f"v {math.cos(i)} {math.sin(i)} 0\n" for i in range(n))
        + "f " + " ".join(str(i + 1) for i in range(n)) + "\n")
    code, err = _run(["stack", "poly.obj", "--out", "o", "--no-report"], tmp_path, capsys)
    _one_line_refusal(code, err, "poly.obj: line 50001")
    assert "at most 4" in err


def test_npy_refused_from_its_header_before_loading(tmp_path, capsys):
    import numpy as np

    from fabkit.surface.npy import voxels_from_npy

    np.save(tmp_path / "big.npy", np.zeros((400, 400, 400), bool))
    data = (tmp_path / "big.npy").read_bytes()
    header = data[:128]  # the header alone: the array's bytes are never needed
    with pytest.raises(Exception) as exc:
        voxels_from_npy(header, "big.npy")
    assert "64000000 cells" in str(exc.value), exc.value
    code, err = _run(["stack", "big.npy", "--out", "o", "--no-report"], tmp_path, capsys)
    _one_line_refusal(code, err, "big.npy")
    np.save(tmp_path / "mid.npy", np.ones((110, 110, 110), bool))
    code, err = _run(["stack", "mid.npy", "--out", "o", "--no-report"], tmp_path, capsys)
    _one_line_refusal(code, err, "1331000 voxels")


def test_readme_limits_are_the_enforced_ones():
    from fabkit.fabrication import template
    from fabkit.parse import MAX_INT_DIGITS
    from fabkit.surface import readers

    text = (Path(__file__).parent.parent / "README.md").read_text()
    limits = text.split("## Limits", 1)[1].split("\n## ", 1)[0]
    for value in (readers.MAX_PANELS, readers.MAX_VOXELS, readers.MAX_COORD,
                  readers.MAX_BOX_CELLS, readers.MAX_FILE_BYTES, readers.MAX_FACE_VERTICES,
                  MAX_INT_DIGITS, int(template.MAX_LENGTH_MM), template.MAX_KNUCKLES,
                  template.MAX_SEGMENTS):
        assert str(value) in limits, f"{value} not stated in the README's Limits"
    for key in template.PROCESS_POSITIVE:
        assert key.split(".")[1] in limits
    assert common.MARKER in limits and common.RUN_FORMAT in limits
    from fabkit.exchange.stacking_json import MAX_JSON_BYTES
    from fabkit.parse import MAX_NAME_BYTES, MAX_PATH_BYTES

    for value in (readers.MAX_OBJ_FACES, MAX_JSON_BYTES, MAX_NAME_BYTES, MAX_PATH_BYTES):
        assert str(value) in limits, f"{value} not stated in the README's Limits"
