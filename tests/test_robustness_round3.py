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

from fabkit.cli import main
from fabkit.export import folder as common
from fabkit.parse import MAX_NAME_BYTES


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
