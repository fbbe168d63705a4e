"""The attack suite (issue 14.2): bad inputs generated for every reader, option and file read
back, each refused with one line and exit 2, nothing written.

The cases are generated from tables, not written one by one: every integer, number and shaped
option of every command against a list of bad values; every model format against token
mutations (NaN, inf, 1e999, 5000 digits, words, hex) of a valid file, truncations, NUL bytes,
other encodings; the --tree file and the stacking file against wrong types, huge numbers and
damaged files; every file a build folder reads back (stacking.json, run.json, checks.json,
template.json) field by field and as a whole, through ``fabkit check`` and ``fabkit report``.
Each case runs ``fabkit.cli.main`` in a folder of its own and must give: exit 2, exactly one
line on stderr starting ``fabkit: error:`` that names the file or option, no traceback, the
``--out`` folder not created, no temporary folder left, a read-back folder unchanged.

The cases and their messages are the "Generated attack cases" section of docs/robustness.md
(:func:`test_attack_docs`; ``FABKIT_UPDATE_DOCS=1`` rewrites it). The heavy cases (memory and
time) are in ``tests/test_attack_heavy.py`` and ``bench/attack_bench.py``.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from fabkit.cli import main

DOC = Path(__file__).resolve().parents[1] / "docs" / "robustness.md"
BEGIN, END = "<!-- attack-cases:begin -->", "<!-- attack-cases:end -->"


@dataclass(frozen=True)
class Attack:
    """One generated case: ``argv`` (``{out}`` = a new --out folder, ``{dir}`` = a crafted
    copy of a build folder), the input files under in/, an edit of the crafted folder, and
    the text the message must contain."""

    id: str
    group: str
    argv: tuple[str, ...]
    names: str
    files: dict = field(default_factory=dict)
    folder_edit: tuple | None = None  # (file name, edit kind, payload) of the crafted folder


# ----------------------------------------------------------------------------- options

STACK = ("stack", "l-14", "--no-report", "--out", "{out}")
BUILD = ("build", "l-14", "--no-step", "--no-motion", "--no-report", "--out", "{out}")
COUPON = ("coupon", "--out", "{out}")
HUGE = "9" * 5000
INT_BAD = ("-1", "1.5", "x", "", HUGE, "nan", "1e3", "0x10", "\u0663", "--")
FLOAT_BAD = ("0", "-1", "nan", "inf", "-inf", "1e999", "x", "", HUGE)

OPTIONS: list[tuple[tuple[str, ...], str, tuple[str, ...]]] = [
    (STACK, "--piles", INT_BAD + ("0", "15", "auto")),
    (STACK, "--max-height", INT_BAD + ("0",)),
    (STACK, "--seed", INT_BAD),
    (STACK, "--workers", INT_BAD + ("0",)),
    (STACK, "--time-limit", FLOAT_BAD),
    (STACK, "--grid", ("0x1", "1x0", "-1x2", "axb", "2x", "x2", "1.5x2", "2x2x2", HUGE + "x1",
                       "100000x100000")),
    (("stack", "in/t.stl", "--no-report", "--out", "{out}"), "--pitch", FLOAT_BAD),
    (("stack", "in/t.stl", "--no-report", "--out", "{out}"), "--resolution",
     INT_BAD + ("0", "201")),
    (BUILD, "--piles", INT_BAD + ("0",)),
    (BUILD, "--seed", INT_BAD),
    (BUILD, "--time-limit", FLOAT_BAD),
    (BUILD, "--panel", FLOAT_BAD + ("100001",)),
    (BUILD, "--bed", ("0x1x1", "axbxc", "1x1", "nanx1x1", "infx256x256", "-1x256x256",
                      "1e999x1x1", "256x256x" + HUGE)),
    (BUILD, "--printer", ("nosuch", "../x", "x" * 300)),
    (BUILD, "--template", ("nosuch", "", "../../etc/passwd", "fdm-pla.toml", "t" * 300,
                           "../templates/fdm-pla", "fdm-pla\x00")),
    (BUILD, "--set", ("panel.edge=nan", "panel.edge=inf", "panel.edge=0", "panel.edge=-1",
                      "panel.edge=1e999", "panel.edge=x", "panel.edge=" + HUGE,
                      "hinge.knuckles=2", "hinge.knuckles=1.5", "hinge.knuckles=x",
                      "hinge.segments=11", "hinge.segments=1025", "process.min_gap=0",
                      "process.layer_height=-1", "process.min_wall=nan", "nosuch.x=1", "=1",
                      "panel.edge", "hinge.pin_diameter=[1]", "panel.edge=true")),
    (COUPON, "--count", INT_BAD + ("0",)),
    (COUPON, "--step", FLOAT_BAD),
    (COUPON, "--set", ("hinge.radial_clearance=0", "hinge.knuckles=4", "x=1")),
    (COUPON, "--template", ("nosuch", "", "t" * 300)),
    (("verify", "in/s.json"), "--tau", FLOAT_BAD),
]
"""(command, option, bad values): each value is refused naming the option (``--set`` and
``--panel``: naming the template field). An empty --grid, --bed or --printer means the
default, like the option left out."""

TETRA_STL = ("solid t\n" + "".join(
    "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {x} {y} {z}\n" for x, y, z in tri)
    + "endloop\nendfacet\n" for tri in (
        ((0, 0, 0), (0, 1, 0), (1, 0, 0)), ((0, 0, 0), (1, 0, 0), (0, 0, 1)),
        ((0, 0, 0), (0, 0, 1), (0, 1, 0)), ((1, 0, 0), (0, 1, 0), (0, 0, 1))))
    + "endsolid t\n")


def _option_name(opt: str) -> str:
    return opt.lstrip("-")


def _option_attacks() -> list[Attack]:
    out = []
    for cmd, opt, values in OPTIONS:
        for i, v in enumerate(values):
            label = re.sub(r"[^A-Za-z0-9.]+", "_", v[:16]) or "empty"
            files = {"t.stl": TETRA_STL} if "in/t.stl" in cmd else {}
            if cmd[0] == "verify":
                files = {"s.json": "{}"}
            names = opt
            if opt == "--set":
                names = v.partition("=")[0] if "." in v.partition("=")[0] else "--set"
            elif opt == "--panel":
                names = "panel"  # --panel, or the panel.edge it sets
            out.append(Attack(f"{cmd[0]}-{_option_name(opt)}-{i}-{label}", "options",
                              (*cmd, opt, v), names, files))
    return out


# ----------------------------------------------------------------------------- readers


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


def _binary_stl() -> bytes:
    tris = np.array([[[0, 0, 0], [0, 1, 0], [1, 0, 0]], [[0, 0, 0], [1, 0, 0], [0, 0, 1]],
                     [[0, 0, 0], [0, 0, 1], [0, 1, 0]], [[1, 0, 0], [0, 1, 0], [0, 0, 1]]],
                    dtype="<f4")
    rec = b"".join(bytes(12) + t.tobytes() + bytes(2) for t in tris)
    return bytes(80) + len(tris).to_bytes(4, "little") + rec


def _glb() -> bytes:
    import trimesh

    return trimesh.creation.box().export(file_type="glb")


VALID_TEXT = {
    "txt": "0 0 0\n0 0 1\n1 0 0\n",
    "xyz": "0,0,0\n0,1,0\n",
    "obj": "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6 3\n",
    "tri.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
    "stl": TETRA_STL,
    "off": "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
    "ply": ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
            "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
            "end_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"),
}
"""Valid files of each text format (the token mutations make them bad)."""

BAD_TOKENS = ("nan", "inf", "-inf", "1e999", HUGE, "x", "0x1", "1e400", "")
"""What replaces one number of a valid file (every one of them is bad where a number is)."""


def _numbers(text: str) -> list[tuple[int, int]]:
    """The (start, end) spans of the numbers of a text model file past its header (OFF/PLY
    counts are left alone: a smaller count can leave a valid file)."""
    start = text.index("end_header\n") + 11 if "end_header" in text else 0
    if text.startswith("OFF\n"):
        start = text.index("\n", 4) + 1
    return [(m.start(), m.end()) for m in re.finditer(r"(?<![A-Za-z_.])-?\d+(\.\d+)?", text)
            if m.start() >= start]


def _reader_attacks() -> list[Attack]:
    out = []
    for fmt, text in VALID_TEXT.items():
        ext = fmt.split(".")[-1]
        nums = _numbers(text)
        if ext == "stl":  # the vertices, not the facet normals (which readers ignore)
            nums = [n for n in nums if text[:n[0]].rsplit("\n", 1)[-1].startswith("vertex")]
        picks = sorted({0, len(nums) // 2, len(nums) - 1})
        for k in picks:
            lo, hi = nums[k]
            for j, tok in enumerate(BAD_TOKENS):
                if tok == "" and (ext in ("off", "ply") or (ext == "obj"
                                                             and k == len(nums) - 1)):
                    continue  # trimesh's OFF/PLY read a token stream; an OBJ face of 3
                bad = text[:lo] + tok + text[hi:]
                name = f"m.{ext}"
                out.append(Attack(f"read-{fmt}-num{k}-{j}", "readers",
                                  ("stack", f"in/{name}", "--out", "{out}", "--no-report"),
                                  f"in/{name}", {name: bad}))
        for what, data in (
                ("nul", b"\x00" + text.encode()),
                ("utf16", text.encode("utf-16")),
                ("latin1", text.encode() + b"\xe9\n"),
                ("bom-garbage", b"\xef\xbb\xbfgarbage\n"),
                ("only-bom", b"\xef\xbb\xbf"),
                ("blank", b"\n \n\t\n")):
            if ext in ("off", "ply", "stl") and what in ("latin1", "nul", "utf16"):
                continue  # trimesh decodes these and reads the same mesh: not bad input
            name = f"e.{ext}"
            out.append(Attack(f"read-{fmt}-{what}", "readers",
                              ("stack", f"in/{name}", "--out", "{out}", "--no-report"),
                              f"in/{name}", {name: data}))
    binaries = {"stl": _binary_stl(), "npy": _npy(np.ones((2, 2, 2), bool)), "glb": _glb()}
    for ext, data in binaries.items():
        for frac in (0.0, 0.05, 0.3, 0.6, 0.95):
            cut = data[:max(1, int(len(data) * frac))] if frac else data[:1]
            name = f"c.{ext}"
            out.append(Attack(f"read-{ext}-cut{int(frac * 100)}", "readers",
                              ("stack", f"in/{name}", "--out", "{out}", "--no-report"),
                              f"in/{name}", {name: cut}))
    stl = bytearray(_binary_stl())
    for count in (0, 1, 3, 5, 2**32 - 1):
        bad = bytes(stl[:80]) + count.to_bytes(4, "little") + bytes(stl[84:])
        out.append(Attack(f"read-stl-count-{count}", "readers",
                          ("stack", "in/n.stl", "--out", "{out}", "--no-report"), "in/n.stl",
                          {"n.stl": bad}))
    for what, arr in (("int8", np.ones((2, 2, 2), np.int8)),
                      ("float16", np.ones((2, 2, 2), np.float16)),
                      ("str", np.array([["a"]])),
                      ("0d", np.array(True)),
                      ("5d", np.ones((1, 1, 1, 1, 1), bool)),
                      ("zero-size", np.zeros((0, 3, 3), bool)),
                      ("complex", np.ones((2, 2, 2), complex))):
        out.append(Attack(f"read-npy-{what}", "readers",
                          ("stack", "in/a.npy", "--out", "{out}", "--no-report"), "in/a.npy",
                          {"a.npy": _npy(arr)}))
    for ext in ("TXT", "Obj", "STL", "NPY"):  # the extension's case does not matter
        out.append(Attack(f"read-garbage-{ext}", "readers",
                          ("stack", f"in/g.{ext}", "--out", "{out}", "--no-report"),
                          f"in/g.{ext}", {f"g.{ext}": bytes(range(256))}))
    return out


# ----------------------------------------------------------------------------- JSON files


def _l14_tree() -> dict:
    import networkx as nx

    from fabkit.graph import dual_graph
    from fabkit.surface.models import model

    g = dual_graph(model("l-14"))
    t = nx.bfs_tree(g, 0)
    return {"root": 0, "hinges": [{"parent": int(u), "child": int(v)}
                                  for u, v in sorted(t.edges())]}


BAD_JSON = ('"x"', "[]", "{}", "1.5", "-1", "99", HUGE, "true", "1e999", "NaN", "-Infinity")
"""Values that are wrong for a panel id, a count or a number field of a fabkit file."""

WHOLE_FILE = {"binary": bytes(range(256)) * 4, "empty": b"", "list": b"[1, 2]",
              "deep": b"[" * 100_000, "nan": b'{"root": NaN}', "bom-garbage": b"\xef\xbb\xbf{",
              "latin1": '{"name": "\xe9"}'.encode("latin-1"), "string": b'"fabkit"',
              "huge-int": b'{"root": ' + HUGE.encode() + b"}", "truncated": b'{"root": 0, "hin'}
"""Whole files that no reader of fabkit JSON accepts."""


def _json_attacks() -> list[Attack]:
    out = []
    tree = _l14_tree()
    text = json.dumps(tree)
    tree_cmd = ("stack", "l-14", "--tree", "in/t.json", "--out", "{out}", "--no-report")
    for where in ("root", "parent", "child"):
        for j, v in enumerate(BAD_JSON):
            d = json.loads(text)
            if where == "root":
                bad = json.dumps(d).replace('"root": 0', f'"root": {v}', 1)
            else:
                bad = json.dumps(d).replace(f'"{where}": ', f'"{where}": {v}, "_": ', 1)
            out.append(Attack(f"tree-{where}-{j}", "tree file", tree_cmd, "in/t.json",
                              {"t.json": bad}))
    for j, v in enumerate(("{}", '"x"', "[[0, 1]]", "[1]", "null")):
        out.append(Attack(f"tree-hinges-{j}", "tree file", tree_cmd, "in/t.json",
                          {"t.json": '{"root": 0, "hinges": ' + v + "}"}))
    edges = [[h["parent"], h["child"]] for h in tree["hinges"]]
    for j, e in enumerate((edges[:-1], edges + [edges[0]], edges[:-1] + [[0, 13]],
                           [[0, 0]] + edges[1:], edges[:-1] + [[0, 1.0]])):
        out.append(Attack(f"tree-edges-{j}", "tree file", tree_cmd, "in/t.json",
                          {"t.json": json.dumps({"root": 0, "edges": e})}))
    for what, data in WHOLE_FILE.items():
        out.append(Attack(f"tree-file-{what}", "tree file", tree_cmd, "in/t.json",
                          {"t.json": data}))
        out.append(Attack(f"verify-file-{what}", "stacking file", ("verify", "in/s.json"),
                          "in/s.json", {"s.json": data}))
    return out


# ----------------------------------------------------------------------------- build folders

FIELDS = {  # file -> (field path, bad values)
    "stacking.json": [
        (("root",), BAD_JSON),
        (("hinges", 0, "parent"), BAD_JSON),
        (("hinges", 0, "child"), BAD_JSON),
        (("hinges", 0, "fold"), ('"zigzag"', "1", "null", "[]", '""')),
        (("hinges",), ("{}", '"x"', "[]", "null")),
        (("stacked", 0), ("[[0, 0, 0]]", '"x"', "[]", "1e999",
                          "[[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]]",
                          "[[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]",
                          "[[1e14, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]]")),
        (("stacked",), ("[]", "{}", "null")),
        (("model", "faces", 0), ("[0, 0, 0, 0]", "[0, 1, 2]", '"x"', "[99999, 0, 1, 2]")),
        (("model", "vertices", 0), ("[1e300, 0, 0]", "[0.5, 0, 0]", '"x"',
                                    "[100000000000000, 0, 0]")),
        (("model", "name"), ("[1]", "5", "null")),
        (("model",), ("[]", '"x"', "null")),
        (("format",), ('"fabkit.stacking/2"', "null", "1")),
        (("metrics",), ("[1]", '"x"')),
    ],
    "run.json": [((k,), vals) for k, vals in (
        ("seconds", ('"x"', "[]", "true", "null", "NaN", "1e999")),
        ("options", ("[1]", '"x"', "5")),
        ("metrics", ('"x"', "[]")),
        ("argv", ("[1]", '"x"')),
        ("files", ("[null]", "{}")),
        ("motion", ("[1]", '"x"')),
        ("notes", ("[1]", "5")),
        ("template", ("[]", "1")),
    )],
    "checks.json": [
        (("format",), ('"x"', "null", "1")),
        (("status",), ('"great"', "1")),
        (("checks",), ("{}", '"x"', "null")),
        (("checks", 0), ("1", '"x"', "[]")),
        (("checks", 0, "status"), ('"great"', "null", "true")),
        (("checks", 0, "name"), ("null", "1", '""')),
        (("checks", 0, "measured"), ("[1]", '"x"')),
        (("checks", 0, "worst"), ("[1]", '"x"', "{}")),
        (("checks", 0, "seconds"), ('"x"', "-1", "NaN", "1e999")),
        (("ok",), ('"yes"', "1")),
    ],
    "template.json": [
        (("panel", "edge"), ("0", "-1", '"x"', "1e999", "1e308", "null", "[]", "NaN")),
        (("panel", "thickness"), ("0", "-1", "1e308")),
        (("hinge", "knuckles"), ("0", "2", "4", "1.5", '"5"', "1000001")),
        (("hinge", "segments"), ("0", "11", "1025", "100000000")),
        (("hinge", "radial_clearance"), ("0", "-0.5", "NaN")),
        (("process", "min_gap"), ("0", "-1", '"x"', "null")),
        (("process", "min_clearance"), ("0", "-1", "Infinity")),
        (("panel",), ("[]", '"x"', "null")),
        (("hinge",), ("null",)),
    ],
}
"""Fields of the files a build folder reads back, each with values fabkit never writes."""

READERS_OF = {"stacking.json": ("check", "report"), "run.json": ("check", "report"),
              "checks.json": ("report",), "template.json": ("check", "report")}
"""The commands that read each file back (``check`` rewrites checks.json, never reads it)."""


def _folder_attacks() -> list[Attack]:
    out = []
    for name, fields in FIELDS.items():
        stem = name.split(".")[0]
        for path, values in fields:
            where = ".".join(str(p) for p in path)
            for j, v in enumerate(values):
                for cmd in READERS_OF[name]:
                    out.append(Attack(f"{cmd}-{stem}-{where}-{j}", f"{cmd} DIR",
                                      (cmd, "{dir}"), name, {}, (name, "field", (path, v))))
        for what, data in WHOLE_FILE.items():
            for cmd in READERS_OF[name]:
                out.append(Attack(f"{cmd}-{stem}-file-{what}", f"{cmd} DIR", (cmd, "{dir}"),
                                  name, {}, (name, "file", data)))
    for cmd in ("check", "report"):
        out.append(Attack(f"{cmd}-stacking-missing", f"{cmd} DIR", (cmd, "{dir}"),
                          "stacking.json", {}, ("stacking.json", "remove", None)))
        out.append(Attack(f"{cmd}-stacking-folder", f"{cmd} DIR", (cmd, "{dir}"),
                          "stacking.json", {}, ("stacking.json", "folder", None)))
    out.append(Attack("check-template-missing", "check DIR", ("check", "{dir}"),
                      "template.json", {}, ("template.json", "remove", None)))
    return out


ATTACKS: list[Attack] = (_option_attacks() + _reader_attacks() + _json_attacks()
                         + _folder_attacks())
assert len({a.id for a in ATTACKS}) == len(ATTACKS), "attack ids must be unique"


# ----------------------------------------------------------------------------- running


def _set_field(text: str, path: tuple, value: str) -> str:
    """``text`` (JSON) with the field at ``path`` replaced by the raw JSON ``value`` (which
    may be NaN, 1e999 or a 5000-digit integer: written as text, never parsed here)."""
    marker = "\u0000FIELD\u0000"
    data = json.loads(text)
    obj = data
    for p in path[:-1]:
        obj = obj[p]
    obj[path[-1]] = marker
    return json.dumps(data).replace(json.dumps(marker), value)


def _craft(build_dir: Path, target: Path, edit: tuple) -> None:
    target.mkdir()
    for p in build_dir.iterdir():  # the files read back; the STL/3MF are not needed
        if p.suffix == ".json" or p.name.startswith("."):
            shutil.copy(p, target / p.name)
    name, kind, payload = edit
    f = target / name
    if kind == "field":
        f.write_text(_set_field(f.read_text(), *payload))
    elif kind == "file":
        f.write_bytes(payload)
    elif kind == "remove":
        f.unlink()
    elif kind == "folder":
        f.unlink()
        f.mkdir()


@dataclass
class Result:
    code: int
    lines: list[str]
    out_created: bool
    leftovers: list[str]
    folder_changed: bool
    message: str


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def run_attack(a: Attack, folder: Path, build_dir: Path | None, capsys) -> Result:
    (folder / "in").mkdir(parents=True)
    for name, content in a.files.items():
        data = content if isinstance(content, bytes) else content.encode("utf-8",
                                                                         "surrogatepass")
        (folder / "in" / name).write_bytes(data)
    crafted = folder / "crafted"
    if a.folder_edit is not None:
        _craft(build_dir, crafted, a.folder_edit)
    before = _snapshot(crafted) if crafted.exists() else {}
    argv = [x.replace("{out}", "new-run").replace("{dir}", "crafted") for x in a.argv]
    old = Path.cwd()
    os.chdir(folder)
    try:
        try:
            code = main(argv + ["--quiet"] if a.argv[0] in ("check", "report") else argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    _, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    leftovers = sorted(p.name for p in folder.rglob(".*")
                       if ".tmp-" in p.name or ".old-" in p.name)
    changed = crafted.exists() and _snapshot(crafted) != before
    msg = lines[-1] if lines else f"(no message, exit {code})"
    for p in sorted({str(folder), str(folder.resolve())}, key=len, reverse=True):
        msg = msg.replace(p, "<tmp>")
    msg = msg.replace(HUGE[:40], "999...")  # 5000 digits echoed back are kept short here
    return Result(code, lines, (folder / "new-run").exists(), leftovers, changed, msg)


@pytest.fixture(scope="module")
def build_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("attack-build") / "b"
    assert main(["build", "l-14", "--no-step", "--no-motion", "--no-report", "--out", str(out),
                 "--quiet"]) == 0
    return out


_RESULTS: dict[str, Result] = {}


def _outcome(a: Attack, tmp_path_factory, build_dir, capsys) -> Result:
    if a.id not in _RESULTS:
        _RESULTS[a.id] = run_attack(a, tmp_path_factory.mktemp("atk"), build_dir, capsys)
    return _RESULTS[a.id]


def _ok(a: Attack, r: Result) -> bool:
    return (r.code == 2 and len(r.lines) == 1 and r.lines[0].startswith("fabkit: error: ")
            and a.names in r.lines[0] and not r.out_created and not r.leftovers
            and not r.folder_changed and "Traceback" not in "\n".join(r.lines))


@pytest.mark.parametrize("attack", ATTACKS, ids=[a.id for a in ATTACKS])
def test_attack_is_refused_in_one_line(attack, tmp_path_factory, build_dir, capsys):
    r = _outcome(attack, tmp_path_factory, build_dir, capsys)
    assert r.code == 2, f"exit {r.code}: {r.lines}"
    assert len(r.lines) == 1 and r.lines[0].startswith("fabkit: error: "), r.lines
    assert attack.names in r.lines[0], f"{attack.names!r} not named in {r.lines[0]}"
    assert not r.out_created, "a refused run created its --out folder"
    assert not r.leftovers, r.leftovers
    assert not r.folder_changed, "a refused check/report changed the folder it read"


def test_attack_suite_is_larger_than_the_issue():
    """Issue 14's attack had about 210 cases beyond the first table; this suite is larger,
    and every group of readers and options is in it."""
    assert len(ATTACKS) > 400, len(ATTACKS)
    groups = {a.group for a in ATTACKS}
    assert {"options", "readers", "tree file", "stacking file", "check DIR",
            "report DIR"} <= groups


# ----------------------------------------------------------------------------- the doc


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render_section(results: dict[str, Result]) -> str:
    from collections import Counter

    count = Counter(a.group for a in ATTACKS)
    head = [
        BEGIN,
        "## Generated attack cases",
        "",
        f"Produced by `tests/test_attack.py` ({len(ATTACKS)} cases generated from tables: "
        "every option of every command against a list of bad values, every model format "
        "against number mutations, truncations, NUL bytes and other encodings, the --tree "
        "and stacking files against wrong types and damaged files, every file a build folder "
        "reads back, field by field and as a whole, through `fabkit check` and `fabkit "
        "report`; regenerate with `FABKIT_UPDATE_DOCS=1 pytest tests/test_attack.py`). The "
        "rule is the one above: exit 2, one line naming the file or option, nothing written, "
        "a folder read back unchanged. `999...` stands for a 5000-digit integer.",
        "",
        "| group | cases |",
        "|---|---|",
        *[f"| {g} | {n} |" for g, n in sorted(count.items())],
        "",
        "| case | command | exit | ok | message |",
        "|---|---|---|---|---|",
    ]
    rows = []
    for a in ATTACKS:
        r = results.get(a.id)
        if r is None:
            rows.append(f"| {a.id} | | | skipped | |")
            continue
        argv = " ".join(["fabkit"] + [("DIR" if x in ("{out}", "{dir}") else
                                       ("''" if x == "" else
                                        (x[:12] + "..." if len(x) > 40 else x)))
                                      for x in a.argv])
        rows.append(f"| {a.id} | `{_cell(argv)}` | {r.code} | {'yes' if _ok(a, r) else 'NO'} "
                    f"| {_cell(r.message[:220])} |")
    return "\n".join(head + rows + [END]) + "\n"


def test_attack_docs(tmp_path_factory, build_dir, capsys):
    results = {a.id: _outcome(a, tmp_path_factory, build_dir, capsys) for a in ATTACKS}
    section = render_section(results)
    text = DOC.read_text()
    if BEGIN in text:
        current = BEGIN + text.split(BEGIN, 1)[1].split(END, 1)[0] + END + "\n"
    else:
        current = ""
    if os.environ.get("FABKIT_UPDATE_DOCS") == "1" and current != section:
        text = text.replace(current, section) if current else text.rstrip("\n") + "\n\n" + \
            section
        DOC.write_text(text)
        current = section
    assert current == section, ("docs/robustness.md's attack section is not what these cases "
                                "produce; rerun with FABKIT_UPDATE_DOCS=1 and commit it")
