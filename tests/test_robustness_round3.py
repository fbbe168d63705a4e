"""Issue 14, the defects left after round two: a mount point as --out, names at the file
system's limits, a byte-order mark, a mesh at 1e-300.

Each test fails on the main before the fix (a mount point did all the work, then exit 1; a
legal 245-byte --out was refused; a BOM was 'not an integer'; a 1e-300 quad 'repeated a
corner').
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_line_refusal as _one_line_refusal
from helpers import run_cli as _run

from fabkit.cli import main
from fabkit.export import folder as common
from fabkit.parse import MAX_NAME_BYTES

# ----------------------------------------------------------------------------- mount points


def _empty_mount_point() -> Path | None:
    """An empty folder that is a mount point (e.g. /dev/shm), or None."""
    try:
        lines = Path("/proc/mounts").read_text().splitlines()
    except OSError:
        return None
    for ln in lines:
        parts = ln.split()
        p = Path(parts[1]) if len(parts) > 1 else None
        try:
            if p and p.is_dir() and os.path.ismount(p) and not any(p.iterdir()) \
                    and os.access(p.parent, os.W_OK):
                return p
        except OSError:
            continue
    return None


def test_out_on_a_real_mount_point_is_refused_up_front(tmp_path, capsys):
    mp = _empty_mount_point()
    if mp is None:
        pytest.skip("no empty mount point on this machine")
    code, err = _run(["stack", "l-14", "--out", str(mp), "--no-report"], tmp_path, capsys)
    _one_line_refusal(code, err, "mount point")
    assert not any(mp.iterdir())
    assert not [p for p in mp.parent.iterdir() if p.name.startswith(f".{mp.name}.")]


def test_mount_point_is_checked_before_any_work(tmp_path, capsys, monkeypatch):
    import fabkit.pipeline

    target = (tmp_path / "mnt").resolve()
    target.mkdir()
    real = os.path.ismount
    monkeypatch.setattr(os.path, "ismount", lambda p: Path(p) == target or real(p))

    def no_work(*a, **k):
        raise AssertionError("the model was read before --out was checked")

    monkeypatch.setattr(fabkit.pipeline, "load", no_work)
    for cmd in (["stack", "l-14", "--no-report"], ["build", "l-14", "--no-step"]):
        code, err = _run([*cmd, "--out", "mnt"], tmp_path, capsys)
        _one_line_refusal(code, err, "--out mnt: is a mount point")


# ----------------------------------------------------------------------------- names


def test_names_up_to_the_file_system_limit_are_accepted(tmp_path, capsys):
    """255 bytes is a legal name: the run writes it and replaces it, and the hidden
    temporaries beside it (whose names are longer still) are shortened, not refused."""
    name = "n" * MAX_NAME_BYTES
    for _ in range(2):
        code, err = _run(["stack", "l-14", "--out", name, "--no-report", "--quiet"], tmp_path,
                         capsys)
        assert code == 0, err
    assert common.is_run_folder(tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
    stem = common.temp_stem(tmp_path / name)
    assert len(stem.encode()) + 25 <= MAX_NAME_BYTES and stem == common.temp_stem(Path(name))
    src = tmp_path / ("m" * (MAX_NAME_BYTES - 4) + ".txt")
    src.write_text("0 0 0\n")
    code, err = _run(["stack", src.name, "--piles", "1", "--inexact", "--out", "o",
                      "--no-report", "--quiet"], tmp_path, capsys)
    assert code == 0, err


def test_names_over_the_limit_are_one_line_before_any_work(tmp_path, capsys):
    long = "x" * (MAX_NAME_BYTES + 1)
    for argv, names in ((["stack", "l-14", "--out", long], "--out xxx"),
                        (["stack", long + ".stl", "--out", "o"], "limit of 255 bytes"),
                        (["verify", long], "limit of 255 bytes"),
                        (["report", long], "limit of 255 bytes"),
                        (["check", long], "limit of 255 bytes"),
                        (["stack", "l-14", "--out", "o\x00x"], "NUL")):
        code, err = _run([*argv, "--no-report"] if argv[0] == "stack" else argv, tmp_path,
                         capsys)
        _one_line_refusal(code, err, names)
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- text


def test_a_byte_order_mark_is_not_content(tmp_path):
    """Text files that start with a UTF-8 BOM (Windows editors) read as without it."""
    from fabkit.exchange.stacking_json import read_json
    from fabkit.surface.readers import load_surface

    bom = b"\xef\xbb\xbf"
    texts = {".txt": b"0 0 0\n0 0 1\n",
             ".obj": b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"}
    for ext, text in texts.items():
        (tmp_path / f"a{ext}").write_bytes(text)
        (tmp_path / f"b{ext}").write_bytes(bom + text)
        a, b = load_surface(tmp_path / f"a{ext}"), load_surface(tmp_path / f"b{ext}")
        assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    (tmp_path / "t.json").write_bytes(bom + b'{"root": 0, "edges": []}')
    assert read_json(tmp_path / "t.json", "the tree file", "x") == {"root": 0, "edges": []}


# ----------------------------------------------------------------------------- scale


@pytest.mark.parametrize("scale", ["1e-300", "1e300", "5e-324", "1.7e308"])
def test_quad_obj_is_read_scale_free(tmp_path, scale):
    """Two unit squares side by side, scaled by 1e-300 (edge lengths used to underflow to 0:
    'repeats a corner') or 1e300 (overflow), read like the unit ones."""
    from fabkit.surface.readers import load_surface

    def obj(s: float) -> str:
        pts = [(0, 0), (1, 0), (1, 1), (0, 1), (2, 0), (2, 1)]
        return ("".join(f"v {x * s!r} {y * s!r} 0\n" for x, y in pts)
                + "f 1 2 3 4\nf 2 5 6 3\n")

    s = float(scale)
    if s * 2 == float("inf"):
        s = s / 2
    (tmp_path / "unit.obj").write_text(obj(1.0))
    (tmp_path / "scaled.obj").write_text(obj(s))
    a, b = load_surface(tmp_path / "unit.obj"), load_surface(tmp_path / "scaled.obj")
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


# ----------------------------------------------------------------------------- read-back


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("b") / "b"
    assert main(["build", "l-14", "--no-step", "--no-motion", "--no-report", "--out", str(out),
                 "--quiet"]) == 0
    return out


def _edit_json(name: str, edit):
    import json

    def apply(d: Path) -> None:
        data = json.loads((d / name).read_text())
        edit(data)
        (d / name).write_text(json.dumps(data))
    return apply


def _write(name: str, data: bytes):
    return lambda d: (d / name).write_bytes(data)


def _dup_hinge(d):
    d["hinges"][1] = dict(d["hinges"][0])


READ_BACK = {  # case -> (edit, what the line must name)
    "stacked-not-square": (_edit_json("stacking.json", lambda d: d["stacked"].__setitem__(
        0, [[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]])), "not a unit square"),
    "hinge-child-twice": (_edit_json("stacking.json", _dup_hinge), "child of hinges 0 and 1"),
    "stacking-binary": (_write("stacking.json", bytes(range(256)) * 4), "stacking.json"),
    "stacking-1e999": (_edit_json("stacking.json", lambda d: d["metrics"].__setitem__(
        "vr", "__INF__")), "beyond the range of a float"),
    "run-nan": (_write("run.json", b'{"seconds": NaN}'), "NaN is not a JSON number"),
    "run-motion-list": (_edit_json("run.json", lambda d: d.__setitem__("motion", [1])),
                        "'motion'"),
    "checks-binary": (_write("checks.json", bytes(range(256))), "checks.json"),
    "checks-status-word": (_edit_json("checks.json", lambda d: d["checks"][0].__setitem__(
        "status", "great")), "checks[0].status"),
    "checks-not-a-list": (_edit_json("checks.json", lambda d: d.__setitem__("checks", {})),
                          "'checks'"),
    "checks-worst-numbers": (_edit_json("checks.json", lambda d: d["checks"][0].__setitem__(
        "worst", [1])), "checks[0].worst"),
    "template-unknown-field": (_edit_json("template.json", lambda d: d["hinge"].__setitem__(
        "knucles", 3)), "unknown template field hinge.knucles"),
    "template-unknown-section": (_edit_json("template.json", lambda d: d.__setitem__(
        "hinges", {})), "unknown template section 'hinges'"),
    "template-name-number": (_edit_json("template.json", lambda d: d["template"].__setitem__(
        "name", 5)), "template.name must be a string"),
}
"""Crafted build folders: each read back by report (and check, where it reads the file) is
one line, exit 2, the folder unchanged. On main before the fix: ValueError tracebacks (exit 1)
for the stacking cases, exit 1 or a page built from NaN / half a checks.json for the others."""


@pytest.mark.parametrize("cmd", ["check", "report"])
@pytest.mark.parametrize("case", sorted(READ_BACK))
def test_crafted_folders_are_one_line(build_dir, tmp_path, capsys, cmd, case):
    import shutil

    edit, names = READ_BACK[case]
    if cmd == "check" and case.startswith("checks-"):
        pytest.skip("fabkit check rewrites checks.json, never reads it")
    d = tmp_path / "t"
    shutil.copytree(build_dir, d)
    edit(d)
    if case == "stacking-1e999":
        sj = d / "stacking.json"
        sj.write_text(sj.read_text().replace('"__INF__"', "1e999"))
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    code, err = _run([cmd, str(d)], tmp_path, capsys)
    _one_line_refusal(code, err, names)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before


def _compact_stacking(n: int) -> str:
    """A small file that claims n panels (the same square n times)."""
    import json

    return json.dumps({"format": "fabkit.stacking/1",
                       "model": {"name": "x", "vertices": [[0, 0, 0], [1, 0, 0], [1, 1, 0],
                                                           [0, 1, 0]],
                                 "faces": [[0, 1, 2, 3]] * n},
                       "root": 0, "hinges": [], "stacked": []})


def test_stacking_files_are_limited_from_cheap_sizes(build_dir, tmp_path, capsys):
    """verify of a 1-million-panel file took 7 GB and report of a 60000-panel folder 3.7 GB:
    a file over MAX_JSON_BYTES is refused from its size (a sparse file: never read), one
    within it that lists more than MAX_PANELS faces from the count (before any array)."""
    import shutil

    from fabkit.exchange.stacking_json import MAX_JSON_BYTES
    from fabkit.surface.readers import MAX_PANELS

    big = tmp_path / "big.json"
    with big.open("wb") as fh:
        fh.truncate(MAX_JSON_BYTES + 1)
    many = tmp_path / "many.json"
    many.write_text(_compact_stacking(MAX_PANELS + 1))
    for f, names in ((big, f"limit of {MAX_JSON_BYTES} bytes"),
                     (many, f"limit of {MAX_PANELS}")):
        code, err = _run(["verify", str(f)], tmp_path, capsys)
        _one_line_refusal(code, err, names)
        for cmd in ("check", "report"):
            d = tmp_path / f"{cmd}-{f.stem}"
            shutil.copytree(build_dir, d)
            shutil.copy(f, d / "stacking.json")
            code, err = _run([cmd, str(d)], tmp_path, capsys)
            _one_line_refusal(code, err, names)


def test_unfold_plans_are_limited_from_cheap_sizes(build_dir, tmp_path, capsys):
    """An unfold.json over MAX_UNFOLD_BYTES is refused by check from its size (a sparse file:
    never read), one line, exit 2; it was read whole, whatever its size."""
    import shutil

    from fabkit.exchange.unfold_json import MAX_UNFOLD_BYTES

    d = tmp_path / "t"
    shutil.copytree(build_dir, d)
    with (d / "unfold.json").open("wb") as fh:
        fh.truncate(MAX_UNFOLD_BYTES + 1)
    code, err = _run(["check", str(d)], tmp_path, capsys)
    _one_line_refusal(code, err, f"limit of {MAX_UNFOLD_BYTES} bytes for the unfolding plan")


def test_a_one_panel_build_does_not_crash(tmp_path, capsys):
    """The smallest model through the whole build (checks, motion, report): the unfolding
    planner raised ValueError on a model without hinges (a traceback, exit 1)."""
    (tmp_path / "one.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    code, err = _run(["build", "one.obj", "--piles", "1", "--inexact", "--no-step", "--out",
                      "o", "--quiet"], tmp_path, capsys)
    assert code in (0, 1) and "Traceback" not in err and "ValueError" not in err, err
    assert (tmp_path / "o" / "checks.json").is_file()
    code, err = _run(["check", "o", "--quiet"], tmp_path, capsys)
    assert code in (0, 1) and "Traceback" not in err, err
