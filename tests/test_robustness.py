"""Bad input and bad options through the command line: exit 2, one line, nothing written.

Every case runs ``fabkit.cli.main(argv)`` in a folder of its own (the current folder during
the run) and must give: the expected exit status, exactly one line on stderr that starts with
``fabkit: error:`` and names the file or option, no traceback, and nothing written -- a new
``--out`` folder does not appear, an existing one keeps its earlier result byte for byte, and
no temporary folder is left beside it.

The same cases produce the table in ``docs/robustness.md``: :func:`test_docs_table` rebuilds
it and fails when the file differs (``FABKIT_UPDATE_DOCS=1`` rewrites it). Temporary paths in
messages are replaced by ``<tmp>`` so the table is stable.
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from fabkit.cli import main
from fabkit.surface.readers import MAX_PANELS

DOC = Path(__file__).resolve().parents[1] / "docs" / "robustness.md"
OLD = {"stacking.json": b'{"format": "an earlier result"}\n', "run.json": b'{"seconds": 1}\n',
       ".fabkit-run": b'{"format": "fabkit.run/1", "tool": "fabkit"}\n',
       "pictures/model.png": bytes(range(256))}
"""The earlier result every case finds in its existing --out folder (must survive)."""


# ----------------------------------------------------------------------------- inputs


def _rng_bytes(n: int, seed: int) -> bytes:
    return np.random.default_rng(seed).integers(0, 256, n, dtype=np.uint8).tobytes()


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=True)
    return buf.getvalue()


def _npz() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, a=np.ones((2, 2, 2), bool), b=np.ones((2, 2, 2), bool))
    return buf.getvalue()


def _box_shell_text(n: int) -> str:
    """Voxel text of the shell of an n x n x n box (the surface has 6 n^2 outer faces)."""
    g = np.indices((n, n, n)).reshape(3, -1).T
    shell = g[((g == 0) | (g == n - 1)).any(axis=1)]
    return "\n".join(f"{x} {y} {z}" for x, y, z in shell) + "\n"


def _flat_quads_obj(n: int) -> str:
    """A flat n x n panel of unit quads as OBJ text (n^2 faces)."""
    v = [f"v {x} {y} 0" for y in range(n + 1) for x in range(n + 1)]
    f = [f"f {y * (n + 1) + x + 1} {y * (n + 1) + x + 2} {(y + 1) * (n + 1) + x + 2} "
         f"{(y + 1) * (n + 1) + x + 1}" for y in range(n) for x in range(n)]
    return "\n".join(v + f) + "\n"


SQUARE = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
ASCII_TRI = ("solid t\nfacet normal 0 0 1\nouter loop\nvertex {a} 0 0\nvertex {b} 0 0\n"
             "vertex 0 {b} 0\nendloop\nendfacet\nendsolid t\n")


def _fifo(folder: Path) -> None:
    os.mkfifo(folder / "in" / "pipe.txt")


def _proc_mem(folder: Path) -> None:
    # Unreadable even for root: reading /proc/self/mem at offset 0 fails with EIO.
    (folder / "in" / "mem.stl").symlink_to("/proc/self/mem")


def _dangling(folder: Path) -> None:
    (folder / "in" / "gone.stl").symlink_to(folder / "in" / "deleted.stl")


def _out_is_file(folder: Path) -> None:
    (folder / "afile").write_text("not a folder\n")


def _user_folder(folder: Path) -> None:
    (folder / "mydocs").mkdir()
    (folder / "mydocs" / "thesis.tex").write_text("precious\n")


HUGE = "9" * 5000
"""An integer longer than Python's 4300-digit conversion limit."""


def _foreign_run_json(folder: Path) -> None:
    (folder / "in" / "p").mkdir()
    (folder / "in" / "p" / "run.json").write_text('{"tool": "other"}\n')
    (folder / "in" / "p" / "thesis.tex").write_text("x\n")


def _tree_inside_out(folder: Path) -> None:
    (folder / "in" / "p").mkdir()
    (folder / "in" / "p" / ".fabkit-run").write_bytes(OLD[".fabkit-run"])
    (folder / "in" / "p" / "tree.json").write_text('{"edges": []}\n')


def _npy_big_header(folder: Path) -> None:
    """Only the header of a 400^3 boolean array: the reader must refuse it from the header."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "|b1", "fortran_order": False,
                                               "shape": (400, 400, 400)})
    (folder / "in" / "big.npy").write_bytes(buf.getvalue())


def _cwd_inside(folder: Path) -> None:
    (folder / "sub").mkdir()


# ----------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class Case:
    """One bad input or option: what it is, the argv (``{out}`` = the --out folder), the input
    files to write (name -> bytes/text, or a callable given the case folder), the exit status
    and text the message must have."""

    id: str
    what: str
    argv: tuple[str, ...]
    files: dict = field(default_factory=dict)
    make: Callable[[Path], None] | None = None
    code: int = 2
    names: str = ""  # must appear in the message (the file or the option)
    cwd: str = ""  # run in this subfolder of the case folder
    timeout: float | None = None  # run as a subprocess with this timeout (may hang)
    linux_only: bool = False


def S(*a: str) -> tuple[str, ...]:  # noqa: N802 - a stack command
    return ("stack", *a, "--out", "{out}", "--no-report")


def B(*a: str) -> tuple[str, ...]:  # noqa: N802 - a build command
    return ("build", *a, "--out", "{out}", "--no-step", "--no-motion")


CASES: list[Case] = [
    # --- STL
    Case("stl-truncated", "binary STL cut short (header announces 10 triangles)",
         S("in/cut.stl"), {"cut.stl": bytes(80) + (10).to_bytes(4, "little") + bytes(120)},
         names="in/cut.stl"),
    Case("stl-garbage", "500 bytes of binary garbage named .stl", S("in/junk.stl"),
         {"junk.stl": _rng_bytes(500, 1)}, names="in/junk.stl"),
    Case("stl-tiny", "3-byte STL", S("in/tiny.stl"), {"tiny.stl": b"abc"}, names="in/tiny.stl"),
    Case("stl-ascii-cut", "ASCII STL without its 'endsolid'", S("in/half.stl"),
         {"half.stl": "solid x\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n"},
         names="in/half.stl"),
    Case("stl-huge", "ASCII STL with coordinates -1e308 .. 1e308 (the size overflows)",
         S("in/huge.stl"), {"huge.stl": ASCII_TRI.format(a="-1e308", b="1e308")},
         names="in/huge.stl"),
    Case("stl-nan", "ASCII STL with a NaN coordinate", S("in/nan.stl"),
         {"nan.stl": ASCII_TRI.format(a="nan", b="1")}, names="in/nan.stl"),
    Case("stl-flat-point", "STL whose triangle is one point", S("in/point.stl"),
         {"point.stl": ASCII_TRI.format(a="0", b="0")}, names="in/point.stl"),
    # --- OBJ
    Case("obj-missing-vertex", "OBJ face uses vertex 4 of 3", S("in/few.obj"),
         {"few.obj": "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3 4\n"}, names="in/few.obj"),
    Case("obj-negative-index", "OBJ relative index -9 with 4 vertices", S("in/neg.obj"),
         {"neg.obj": SQUARE + "f -1 -2 -3 -9\n"}, names="in/neg.obj"),
    Case("obj-index-zero", "OBJ index 0 (indices start at 1)", S("in/zero.obj"),
         {"zero.obj": SQUARE + "f 0 1 2 3\n"}, names="in/zero.obj"),
    Case("obj-word-index", "OBJ face index that is a word", S("in/word.obj"),
         {"word.obj": SQUARE + "f 1 2 x 4\n"}, names="in/word.obj"),
    Case("obj-nan-vertex", "OBJ vertex with NaN", S("in/nan.obj"),
         {"nan.obj": "v 0 nan 0\n" + SQUARE + "f 2 3 4 5\n"}, names="in/nan.obj"),
    Case("obj-tiny-rectangle", "quad OBJ of a 1e-300 x 2e-300 rectangle (read scale-free: "
         "named as a rectangle, not as a repeated corner)", S("in/tiny.obj"),
         {"tiny.obj": "v 0 0 0\nv 1e-300 0 0\nv 1e-300 2e-300 0\nv 0 2e-300 0\nf 1 2 3 4\n"},
         names="rectangle of 1e-300 x 2e-300"),
    Case("obj-far-apart", "quad OBJ spanning 300000 panels", S("in/far.obj"),
         {"far.obj": SQUARE + "v 300000 0 0\nv 300001 0 0\nv 300001 1 0\nv 300000 1 0\n"
          "f 1 2 3 4\nf 5 6 7 8\n"}, names="in/far.obj"),
    Case("obj-no-faces", "OBJ with vertices only", S("in/nofaces.obj"),
         {"nofaces.obj": SQUARE}, names="in/nofaces.obj"),
    Case("obj-binary", "binary garbage named .obj", S("in/bin.obj"),
         {"bin.obj": _rng_bytes(300, 2)}, names="in/bin.obj"),
    Case("obj-rectangle", "quad OBJ with a 2 x 1 rectangle", S("in/rect.obj"),
         {"rect.obj": "v 0 0 0\nv 2 0 0\nv 2 1 0\nv 0 1 0\nf 1 2 3 4\n"}, names="in/rect.obj"),
    Case("obj-too-many", f"flat quad OBJ of 150 x 150 = 22500 faces (limit {MAX_PANELS})",
         S("in/big.obj"), {"big.obj": _flat_quads_obj(150)}, names=str(MAX_PANELS)),
    # --- voxel text
    Case("txt-float", "voxel text with a float", S("in/float.txt"),
         {"float.txt": "0 0 0\n1 0.5 0\n"}, names="in/float.txt"),
    Case("txt-words", "voxel text with words", S("in/words.txt"),
         {"words.txt": "0 0 0\nhello world foo\n"}, names="in/words.txt"),
    Case("txt-two-values", "voxel text line with two values", S("in/two.txt"),
         {"two.txt": "0 0 0\n1 0\n"}, names="in/two.txt"),
    Case("txt-huge", "voxel coordinate 10^20", S("in/far.txt"),
         {"far.txt": "0 0 0\n100000000000000000000 0 0\n"}, names="in/far.txt"),
    Case("txt-comments-only", "voxel text with only comments", S("in/c.txt"),
         {"c.txt": "# nothing\n\n# here\n"}, names="in/c.txt"),
    Case("txt-binary", "binary garbage named .txt", S("in/bin.txt"),
         {"bin.txt": _rng_bytes(300, 3)}, names="in/bin.txt"),
    Case("txt-latin1", "voxel text in Latin-1, not UTF-8", S("in/lat.txt"),
         {"lat.txt": b"0 0 0\n\xe9\n"}, names="in/lat.txt"),
    Case("txt-two-pieces", "two voxels far apart", S("in/two.xyz"),
         {"two.xyz": "0 0 0\n5 5 5\n"}, names="in/two.xyz"),
    Case("txt-too-many", f"shell of a 60^3 box as voxel text (limit {MAX_PANELS} panels)",
         S("in/box.txt"), {"box.txt": _box_shell_text(60)}, names=str(MAX_PANELS)),
    # --- .npy
    Case("npy-2d", ".npy of shape (3, 3)", S("in/flat.npy"),
         {"flat.npy": _npy(np.ones((3, 3), bool))}, names="in/flat.npy"),
    Case("npy-4d", ".npy of shape (2, 2, 2, 2)", S("in/four.npy"),
         {"four.npy": _npy(np.ones((2, 2, 2, 2), bool))}, names="in/four.npy"),
    Case("npy-int", ".npy of dtype int32", S("in/int.npy"),
         {"int.npy": _npy(np.ones((3, 3, 3), np.int32))}, names="in/int.npy"),
    Case("npy-float", ".npy of dtype float64", S("in/float.npy"),
         {"float.npy": _npy(np.ones((2, 2, 2)))}, names="in/float.npy"),
    Case("npy-object", ".npy of Python objects (pickled)", S("in/obj.npy"),
         {"obj.npy": _npy(np.array([{"a": 1}], dtype=object))}, names="in/obj.npy"),
    Case("npy-npz", "an .npz archive named .npy", S("in/zip.npy"), {"zip.npy": _npz()},
         names="in/zip.npy"),
    Case("npy-garbage", ".npy magic followed by garbage", S("in/bad.npy"),
         {"bad.npy": b"\x93NUMPY" + _rng_bytes(100, 4)}, names="in/bad.npy"),
    Case("npy-empty-array", ".npy 3D bool array with no True", S("in/none.npy"),
         {"none.npy": _npy(np.zeros((2, 2, 2), bool))}, names="in/none.npy"),
    # --- empty, other formats
    Case("empty-stl", "empty .stl", S("in/e.stl"), {"e.stl": b""}, names="in/e.stl"),
    Case("empty-obj", "empty .obj", S("in/e.obj"), {"e.obj": b""}, names="in/e.obj"),
    Case("empty-txt", "empty .txt", S("in/e.txt"), {"e.txt": b""}, names="in/e.txt"),
    Case("empty-npy", "empty .npy", S("in/e.npy"), {"e.npy": b""}, names="in/e.npy"),
    Case("blank-txt", "voxel text of blanks and newlines", S("in/b.txt"),
         {"b.txt": " \n\t\n\n"}, names="in/b.txt"),
    Case("ply-garbage", "garbage named .ply", S("in/g.ply"), {"g.ply": _rng_bytes(300, 5)},
         names="in/g.ply"),
    Case("off-garbage", "garbage named .off", S("in/g.off"), {"g.off": _rng_bytes(300, 6)},
         names="in/g.off"),
    Case("glb-garbage", "garbage named .glb", S("in/g.glb"), {"g.glb": _rng_bytes(300, 7)},
         names="in/g.glb"),
    # --- not a usable file
    Case("directory", "a folder instead of a file", S("in"), names="in"),
    Case("missing-file", "a missing file", S("in/nope.stl"), names="in/nope.stl"),
    Case("dangling-link", "a symbolic link to a deleted file", S("in/gone.stl"),
         make=_dangling, names="in/gone.stl"),
    Case("fifo", "a named pipe instead of a file", S("in/pipe.txt"), make=_fifo,
         names="in/pipe.txt"),
    Case("unreadable", "a file that cannot be read (link to /proc/self/mem: EIO, even as "
         "root)", S("in/mem.stl"), make=_proc_mem, names="in/mem.stl", linux_only=True),
    Case("unknown-ext", "unknown extension .foo", S("in/x.foo"), {"x.foo": "1 2 3\n"},
         names="in/x.foo"),
    Case("no-ext", "a file without extension", S("in/model"), {"model": "0 0 0\n"},
         names="in/model"),
    Case("unknown-model", "unknown model name (closest names suggested)", S("montain-34"),
         names="mountain-34"),
    Case("unknown-model-2", "unknown model name", S("tabel"), names="table-154"),
    # --- options of stack
    Case("piles-0", "--piles 0", S("l-14", "--piles", "0"), names="--piles 0"),
    Case("piles-negative", "--piles -3", S("l-14", "--piles", "-3"), names="--piles -3"),
    Case("piles-too-many", "--piles 15 on a model of 14 panels", S("l-14", "--piles", "15"),
         names="--piles 15"),
    Case("piles-word", "--piles two", S("l-14", "--piles", "two"), names="--piles"),
    Case("grid-small", "--grid 1x2 for 4 piles", S("mountain-34", "--piles", "4", "--grid",
                                                   "1x2"), names="--grid 1x2"),
    Case("grid-malformed", "--grid 2by2", S("mountain-34", "--piles", "4", "--grid", "2by2"),
         names="--grid"),
    Case("grid-zero", "--grid 0x5", S("mountain-34", "--piles", "4", "--grid", "0x5"),
         names="--grid 0x5"),
    Case("grid-huge", "--grid 100000x100000 for 2 piles (used to run for minutes)",
         S("mountain-34", "--piles", "2", "--grid", "100000x100000"), names="--grid",
         timeout=30),
    Case("time-limit-0", "--time-limit 0", S("mountain-34", "--time-limit", "0"),
         names="--time-limit"),
    Case("time-limit-negative", "--time-limit -1", S("mountain-34", "--time-limit", "-1"),
         names="--time-limit"),
    Case("time-limit-nan", "--time-limit nan", S("mountain-34", "--time-limit", "nan"),
         names="--time-limit"),
    Case("seed-negative", "--seed -1", S("mountain-34", "--seed", "-1"), names="--seed"),
    Case("pitch-0", "--pitch 0", S("mountain-34", "--pitch", "0"), names="--pitch"),
    Case("resolution-0", "--resolution 0", S("mountain-34", "--resolution", "0"),
         names="--resolution"),
    Case("resolution-huge", "--resolution 1000 on an STL", S("in/t.stl", "--resolution",
                                                            "1000"),
         {"t.stl": ASCII_TRI.format(a="0", b="1")}, names="--resolution 1000"),
    Case("pitch-and-resolution", "--pitch and --resolution together",
         S("in/t.stl", "--pitch", "1", "--resolution", "4"),
         {"t.stl": ASCII_TRI.format(a="0", b="1")}, names="--pitch"),
    Case("tree-missing", "--tree of a missing file", S("l-14", "--tree", "in/tree.json"),
         names="in/tree.json"),
    Case("tree-not-json", "--tree of a file that is not JSON",
         S("l-14", "--tree", "in/tree.json"), {"tree.json": "root = 0\n"},
         names="in/tree.json"),
    Case("unknown-option", "an unknown option", S("l-14", "--colour", "red"),
         names="--colour"),
    # --- the output folder
    Case("out-is-file", "--out names an existing file", ("stack", "l-14", "--out", "afile"),
         make=_out_is_file, names="afile"),
    Case("out-under-file", "--out inside an existing file",
         ("stack", "l-14", "--out", "afile/run"), make=_out_is_file, names="afile"),
    Case("out-dot", "--out . (the current folder)", ("stack", "l-14", "--out", "."),
         names="--out ."),
    Case("out-empty", "--out '' (the current folder)", ("stack", "l-14", "--out", ""),
         names="--out"),
    Case("out-parent", "--out .. (a folder holding the current one)",
         ("stack", "l-14", "--out", ".."), make=_cwd_inside, cwd="sub", names="--out .."),
    Case("out-user-folder", "--out a folder of the user's own files (not a fabkit result)",
         ("stack", "l-14", "--out", "mydocs"), make=_user_folder, names="--out mydocs"),
    Case("out-unwritable", "--out where no folder can be made (/proc)",
         ("stack", "l-14", "--out", "/proc/fabkit-test/run"), names="/proc/fabkit-test/run",
         linux_only=True),
    Case("tree-bad-panel", "--tree naming a panel the model does not have",
         S("l-14", "--tree", "in/tree.json"),
         {"tree.json": '{"root": 0, "hinges": [{"parent": 0, "child": 99}]}'},
         names="in/tree.json"),
    # --- other commands reading files
    Case("verify-garbage", "verify of binary garbage", ("verify", "in/s.json"),
         {"s.json": _rng_bytes(300, 8)}, names="in/s.json"),
    Case("verify-empty", "verify of an empty file", ("verify", "in/s.json"), {"s.json": ""},
         names="in/s.json"),
    Case("verify-folder", "verify of a folder", ("verify", "in"), names="in"),
    Case("verify-list", "verify of a JSON list", ("verify", "in/s.json"),
         {"s.json": "[1, 2]"}, names="in/s.json"),
    Case("check-not-a-run", "check of a folder that is not a build", ("check", "in"),
         names="in/stacking.json"),
    Case("report-missing", "report of a missing folder", ("report", "in/none"),
         names="in/none"),
    # --- build: templates and its options
    Case("template-unknown", "unknown template name", B("l-14", "--template", "fdm-abs"),
         names="--template fdm-abs"),
    Case("set-clearance-low", "--set hinge.radial_clearance=0.05 (below the process)",
         B("l-14", "--set", "hinge.radial_clearance=0.05"), names="hinge.radial_clearance"),
    Case("set-edge-negative", "--set panel.edge=-5", B("l-14", "--set", "panel.edge=-5"),
         names="panel.edge"),
    Case("set-edge-inf", "--set panel.edge=inf", B("l-14", "--set", "panel.edge=inf"),
         names="panel.edge"),
    Case("set-pin-nan", "--set hinge.pin_diameter=nan", B("l-14", "--set",
                                                          "hinge.pin_diameter=nan"),
         names="hinge.pin_diameter"),
    Case("set-pin-huge", "--set hinge.pin_diameter=9 (no room in the knuckle)",
         B("l-14", "--set", "hinge.pin_diameter=9"), names="hinge.pin_diameter"),
    Case("set-knuckles-even", "--set hinge.knuckles=4", B("l-14", "--set", "hinge.knuckles=4"),
         names="hinge.knuckles"),
    Case("set-unknown-field", "--set nosuch=1", B("l-14", "--set", "nosuch=1"),
         names="--set nosuch"),
    Case("set-no-value", "--set panel.edge (no '=')", B("l-14", "--set", "panel.edge"),
         names="--set panel.edge"),
    Case("set-word", "--set panel.edge=abc", B("l-14", "--set", "panel.edge=abc"),
         names="panel.edge"),
    Case("build-piles-0", "build --piles 0", B("l-14", "--piles", "0"), names="--piles 0"),
    Case("build-seed-negative", "build --seed -1", B("l-14", "--seed", "-1"), names="--seed"),
    Case("build-time-limit-0", "build --time-limit 0", B("l-14", "--time-limit", "0"),
         names="--time-limit"),
    Case("build-unknown-model", "build of an unknown model name", B("montain-34"),
         names="mountain-34"),
    Case("build-bad-file", "build of a truncated STL", B("in/cut.stl"),
         {"cut.stl": bytes(80) + (10).to_bytes(4, "little") + bytes(120)}, names="in/cut.stl"),
    # --- round two (issue 14): run folders
    Case("out-foreign-run-json", "--out a folder whose run.json is another tool's (no marker)",
         ("stack", "l-14", "--out", "in/p", "--no-report"), make=_foreign_run_json,
         names="--out in/p"),
    Case("tree-inside-out", "--tree file inside --out (an earlier fabkit result)",
         ("stack", "l-14", "--tree", "in/p/tree.json", "--out", "in/p", "--no-report"),
         make=_tree_inside_out, names="in/p/tree.json"),
    # --- round two: integers beyond Python's digit limit or absurdly large
    Case("voxel-int-5000-digits", "voxel text with a 5000-digit coordinate",
         S("in/v.txt"), {"v.txt": "0 0 0\n" + HUGE + " 0 0\n"}, names="in/v.txt: line 2"),
    Case("obj-index-5000-digits", "OBJ face index of 5000 digits", S("in/m.obj"),
         {"m.obj": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 " + HUGE + "\n"},
         names="in/m.obj: line 5"),
    Case("tree-root-5000-digits", "--tree file whose root has 5000 digits",
         S("l-14", "--tree", "in/t.json"), {"t.json": '{"root": ' + HUGE + ', "hinges": []}'},
         names="in/t.json"),
    Case("verify-root-5000-digits", "verify of a stacking whose root has 5000 digits",
         ("verify", "in/s.json"), {"s.json": '{"format": "fabkit.stacking/1", "root": '
                                   + HUGE + "}"}, names="in/s.json"),
    Case("grid-30-digits", "--grid with a 30-digit side", S("l-14", "--grid", "9" * 30 + "x1"),
         names="--grid"),
    Case("piles-30-digits", "--piles of 30 digits", S("l-14", "--piles", "9" * 30),
         names="--piles"),
    Case("seed-30-digits", "--seed of 30 digits", S("l-14", "--seed", "9" * 30),
         names="--seed"),
    Case("set-int-30-digits", "--set hinge.knuckles of 30 digits",
         B("l-14", "--set", "hinge.knuckles=" + "9" * 30), names="hinge.knuckles"),
    # --- round two: process limits cannot be switched off; limits before the work
    Case("set-min-clearance-negative", "--set process.min_clearance=-1",
         B("l-14", "--set", "process.min_clearance=-1"), names="process.min_clearance"),
    Case("set-radial-clearance-negative", "--set hinge.radial_clearance=-0.5",
         B("l-14", "--set", "hinge.radial_clearance=-0.5"), names="hinge.radial_clearance"),
    Case("set-min-gap-nan", "--set process.min_gap=nan", B("l-14", "--set",
                                                         "process.min_gap=nan"),
         names="process.min_gap"),
    Case("set-segments-huge", "--set hinge.segments=100000000 (13 GB before the limit)",
         B("l-14", "--set", "hinge.segments=100000000"), names="hinge.segments"),
    Case("verify-tau-inf", "verify --tau inf --json (printed NaN)",
         ("verify", "in/s.json", "--tau", "inf", "--json"), {"s.json": "{}"}, names="--tau"),
    Case("obj-polygon-5000", "OBJ face of 5000 vertices (refused before triangulating)",
         S("in/p.obj"), {"p.obj": "".join(f"v {i} {i * i % 7} 0\n" for i in range(5000))
                         + "f " + " ".join(str(i + 1) for i in range(5000)) + "\n"},
         names="in/p.obj: line 5001"),
    Case("stl-count-low", "binary STL whose header announces 2 of its 12 triangles",
         S("in/low.stl"), {"low.stl": bytes(80) + (2).to_bytes(4, "little") + bytes(600)},
         names="announces 2 triangles"),
    Case("out-name-256", "--out of a 256-byte name (the file system allows 255)",
         ("stack", "l-14", "--out", "o" * 256, "--no-report"), names="--out ooo"),
    Case("input-name-256", "an input file of a 256-byte name", S("in/" + "m" * 252 + ".obj"),
         names="256 bytes"),
    Case("tree-name-256", "a --tree file of a 256-byte name",
         S("l-14", "--tree", "in/" + "t" * 251 + ".json"), names="--tree in/ttt"),
    Case("out-path-5000", "--out of a 5000-byte path (the limit is 4095)",
         ("stack", "l-14", "--out", "/".join(["d" * 99] * 50) + "d", "--no-report"),
         names="5000 bytes"),
    Case("npy-header-huge", "an .npy header declaring 400^3 cells (refused before loading)",
         S("in/big.npy"), make=_npy_big_header, names="in/big.npy"),
]
assert len({c.id for c in CASES}) == len(CASES)


# ----------------------------------------------------------------------------- running


@dataclass
class Outcome:
    code: int
    stderr: str
    stdout: str
    new_out_exists: bool  # the --out folder that did not exist before
    old_out_intact: bool  # the existing --out folder kept its earlier result
    leftovers: list[str]  # temporary folders left beside --out
    message: str  # the error line, paths replaced by placeholders


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink()}


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob(".*") if ".tmp-" in p.name or ".old-" in p.name)


def _invoke(argv: list[str], cwd: Path, timeout: float | None, capsys) -> tuple[int, str, str]:
    if timeout is not None:
        r = subprocess.run([sys.executable, "-m", "fabkit", *argv], cwd=cwd, text=True,
                           capture_output=True, timeout=timeout)
        return r.returncode, r.stdout, r.stderr
    old = Path.cwd()
    os.chdir(cwd)
    try:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    out, err = capsys.readouterr()
    return code, out, err


def _prepare(case: Case, folder: Path) -> Path:
    (folder / "in").mkdir(parents=True)
    for name, content in case.files.items():
        path = folder / "in" / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    if case.make:
        case.make(folder)
    return folder / case.cwd if case.cwd else folder


def _placeholders(text: str, folder: Path) -> str:
    for p in sorted({str(folder), str(folder.resolve())}, key=len, reverse=True):
        text = text.replace(p, "<tmp>")
    return text


def run_case(case: Case, folder: Path, capsys) -> Outcome:
    """Run ``case`` twice: --out a new folder, then --out a folder with an earlier result
    (when the case gives its own --out, only once)."""
    cwd = _prepare(case, folder)
    own_out = "{out}" not in case.argv
    new, old = folder / "new-run", folder / "old-run"
    for rel, data in OLD.items():
        (old / rel).parent.mkdir(parents=True, exist_ok=True)
        (old / rel).write_bytes(data)
    before = _snapshot(folder)
    code, out, err = _invoke([a.replace("{out}", str(new)) for a in case.argv], cwd,
                             case.timeout, capsys)
    new_exists = new.exists()
    intact = True
    if not own_out:
        code2, _, err2 = _invoke([a.replace("{out}", str(old)) for a in case.argv], cwd,
                                 case.timeout, capsys)
        intact = _snapshot(old) == {k[len("old-run/"):]: v for k, v in before.items()
                                    if k.startswith("old-run/")} and code2 == code
    else:
        after = _snapshot(folder)
        intact = all(after.get(k) == v for k, v in before.items())
    errors = [ln for ln in err.splitlines() if ln.startswith("fabkit: ")]
    msg = errors[0] if errors else (f"(no error message, exit {code}; --out "
                                    f"{'written' if new_exists else 'not written'})")
    msg = re.sub(r"\b\d+\.\d+ s\b", "<t> s", msg)  # timings are not stable
    return Outcome(code, err, out, new_exists, intact, _leftovers(folder),
                   _placeholders(msg, folder))


_RESULTS: dict[str, Outcome] = {}


def outcome(case: Case, tmp_path_factory, capsys) -> Outcome:
    if case.id not in _RESULTS:
        if case.linux_only and not sys.platform.startswith("linux"):
            pytest.skip("needs Linux (/proc)")
        folder = tmp_path_factory.mktemp(case.id)
        _RESULTS[case.id] = run_case(case, folder, capsys)
    return _RESULTS[case.id]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_is_refused_cleanly(case: Case, tmp_path_factory, capsys):
    r = outcome(case, tmp_path_factory, capsys)
    assert "Traceback" not in r.stderr, r.stderr
    assert r.code == case.code, f"exit {r.code}, expected {case.code}; stderr: {r.stderr}"
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{r.stderr}"
    assert lines[0].startswith("fabkit: error: "), lines[0]
    assert case.names in lines[0], f"{case.names!r} not named in: {lines[0]}"
    assert not r.new_out_exists, "a failed run created its --out folder"
    assert r.old_out_intact, "a failed run changed the earlier result in --out"
    assert not r.leftovers, f"temporary folders left behind: {r.leftovers}"
    assert not r.stdout.strip(), f"a refused run printed a result: {r.stdout}"


@pytest.mark.skipif(os.name != "posix", reason="file permissions are POSIX")
def test_unreadable_file_chmod_000(tmp_path, capsys):
    """chmod 000 makes a file unreadable, except for root (who reads it anyway)."""
    if os.geteuid() == 0:
        pytest.skip("running as root: chmod 000 does not stop root from reading; the "
                    "'unreadable' case (a link to /proc/self/mem) covers an unreadable file")
    path = tmp_path / "locked.txt"
    path.write_text("0 0 0\n")
    path.chmod(0)
    try:
        code = main(["stack", str(path), "--out", str(tmp_path / "o"), "--no-report"])
    finally:
        path.chmod(0o644)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot be read" in err, err
    assert not (tmp_path / "o").exists()


def test_broken_pipe_is_quiet(tmp_path):
    """'fabkit models | head -0': the reader goes away; no traceback, no noise."""
    p = subprocess.Popen([sys.executable, "-m", "fabkit", "templates"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # before the command writes anything
    err = p.stderr.read().decode()
    p.wait(timeout=60)
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_one_panel_model_with_report(tmp_path, capsys):
    """The smallest input there is: one square, one pile, with pictures and report."""
    path = tmp_path / "one.obj"
    path.write_text(SQUARE + "f 1 2 3 4\n")
    code = main(["stack", str(path), "--piles", "1", "--inexact", "--out", str(tmp_path / "o"),
                 "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert (tmp_path / "o" / "report.html").is_file()
    assert main(["verify", str(tmp_path / "o" / "stacking.json"), "--quiet"]) == 0


def test_huge_but_finite_triangle_mesh_is_read_scale_free(tmp_path):
    """A triangle mesh is voxelized relative to its size: 1e308 and 1 give the same surface
    (trimesh's own vertex merging used to overflow and read such a file as a different mesh)."""
    from fabkit.surface.readers import load_surface

    big, unit = tmp_path / "big.stl", tmp_path / "unit.stl"
    big.write_text(ASCII_TRI.format(a="0", b="1e308"))
    unit.write_text(ASCII_TRI.format(a="0", b="1"))
    a, b = load_surface(big, name="t"), load_surface(unit, name="t")
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


# ----------------------------------------------------------------------------- the doc


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_table(results: dict[str, Outcome]) -> str:
    head = [
        "# Robustness: what fabkit does with bad input",
        "",
        "Produced by `tests/test_robustness.py` from the cases it runs (do not edit by hand; "
        "regenerate with `FABKIT_UPDATE_DOCS=1 pytest tests/test_robustness.py`).",
        "",
        "Every case runs the command in a fresh folder, twice: with `--out` a new folder and "
        "with `--out` a folder holding an earlier result. The rule for bad input or options: "
        "exit status 2, one line on stderr naming the file or option and what to do, no "
        "traceback, the new folder not created, the earlier result unchanged byte for byte, "
        "no temporary folder left. `<tmp>` stands for the case's temporary folder; `ok` says "
        "whether the case met the rule when the table was made.",
        "",
        "Interrupted and failed runs (SIGTERM, Ctrl-C, a solver failure) are covered by "
        "`tests/test_atomic.py`: the earlier result stays as it was and no temporary folder "
        "remains. Triangle meshes are voxelized relative to their own size (`--resolution`), "
        "so large but finite coordinates in an STL are not an error.",
        "",
        "| case | input or option | command | exit | ok | message |",
        "|---|---|---|---|---|---|",
    ]
    rows = []
    for c in CASES:
        r = results.get(c.id)
        if r is None:
            rows.append(f"| {c.id} | {_cell(c.what)} | | | skipped | |")
            continue
        argv = ["fabkit"] + [("DIR" if a == "{out}" else (repr(a) if a == "" else a))
                             for a in c.argv]
        ok = (r.code == c.code and "Traceback" not in r.stderr and not r.new_out_exists
              and r.old_out_intact and not r.leftovers
              and len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1)
        rows.append(f"| {c.id} | {_cell(c.what)} | `{_cell(' '.join(argv))}` | {r.code} | "
                    f"{'yes' if ok else 'NO'} | {_cell(r.message)} |")
    return "\n".join(head + rows) + "\n"


def test_docs_table(tmp_path_factory, capsys):
    results = {}
    for c in CASES:
        try:
            results[c.id] = outcome(c, tmp_path_factory, capsys)
        except pytest.skip.Exception:
            pass
    text = render_table(results)
    # The sections after this table (the generated attack cases of tests/test_attack.py,
    # the heavy cases of bench/attack_bench.py) start with a marker comment; kept as they are.
    current = DOC.read_text() if DOC.exists() else ""
    own, sep, rest = current.partition("\n<!-- ")
    if os.environ.get("FABKIT_UPDATE_DOCS") == "1":
        DOC.parent.mkdir(exist_ok=True)
        DOC.write_text(text + (sep + rest if sep else ""))
        own = text
    assert own == text, (
        "docs/robustness.md is not the table these cases produce; rerun with "
        "FABKIT_UPDATE_DOCS=1 and commit it")
