"""The heavy attack cases (issue 14): inputs built to exhaust memory or time, each run as its
own ``python -m fabkit`` process and measured -- peak memory (the child's ``ru_maxrss`` from
``os.wait4``) and wall time -- into the "Heavy cases" block of docs/robustness.md.

Goal: every one refused (exit 2, one line) in under 5 s and 500 MB. Memory is checked by
``tests/test_attack_heavy.py`` (slow, CI runs it); seconds depend on the machine's load, so
they are measured here and written down, never asserted by a test.

    PYTHONPATH=. python bench/attack_bench.py            # measure and rewrite the block
    PYTHONPATH=. python bench/attack_bench.py --print    # measure, print the table only
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "robustness.md"
BEGIN, END = "<!-- attack-heavy:begin -->", "<!-- attack-heavy:end -->"
GOAL_MB, GOAL_S = 500, 5.0


@dataclass(frozen=True)
class Heavy:
    """A heavy case: ``make(folder)`` writes its inputs; ``argv`` runs in that folder."""

    id: str
    what: str
    argv: tuple[str, ...]
    make: Callable[[Path], None]
    names: str


def _stacking_text(n: int) -> str:
    """The stacking file of a flat strip of n panels folded into one pile (a real layout, the
    way fabkit writes it: one entry per line), without metrics."""
    verts = [[x, y, 0] for x in range(n + 1) for y in (0, 1)]
    faces = [[2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1] for i in range(n)]
    hinges = [{"child": i + 1, "fold": "valley" if i % 2 == 0 else "mountain", "parent": i}
              for i in range(n - 1)]
    stacked = [[[0, 0, i], [1, 0, i], [1, 1, i], [0, 1, i]] for i in range(n)]

    def rows(items):
        return "[\n  " + ",\n  ".join(json.dumps(x) for x in items) + "\n ]"

    return ('{\n "format": "fabkit.stacking/1",\n "model": {"name": "strip", "vertices": '
            + rows(verts) + ', "faces": ' + rows(faces) + '},\n "root": 0,\n "hinges": '
            + rows(hinges) + ',\n "stacked": ' + rows(stacked) + "\n}\n")


def _write(name: str, data: bytes | str) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data if isinstance(data, bytes) else data.encode())
    return make


def _sparse(name: str, size: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        with (folder / name).open("wb") as fh:
            fh.truncate(size)
    return make


def _verify_1m(folder: Path) -> None:
    (folder / "s.json").write_text(_stacking_text(1_000_000))


def _report_60000(folder: Path) -> None:
    d = folder / "run"
    d.mkdir()
    (d / ".fabkit-run").write_text('{"format": "fabkit.run/1", "tool": "fabkit"}\n')
    (d / "stacking.json").write_text(_stacking_text(60_000))


def _polygon(n: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        (folder / "p.obj").write_text(
            "".join(f"v {math.cos(2 * math.pi * i / n):.9f} {math.sin(2 * math.pi * i / n):.9f}"
                    " 0\n" for i in range(n)) + "f " + " ".join(map(str, range(1, n + 1))) + "\n")
    return make


def _npy_all_true(side: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        np.save(folder / "t.npy", np.ones((side, side, side), bool))
    return make


def _voxel_lines(n: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        side = math.ceil(n ** (1 / 3))
        g = np.indices((side, side, side)).reshape(3, -1).T[:n]
        buf = io.StringIO()
        np.savetxt(buf, g, fmt="%d")
        (folder / "v.txt").write_text(buf.getvalue())
    return make


def _box_shell(n: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        g = np.indices((n, n, n)).reshape(3, -1).T
        shell = g[((g == 0) | (g == n - 1)).any(axis=1)]
        (folder / "box.txt").write_text("\n".join(f"{x} {y} {z}" for x, y, z in shell) + "\n")
    return make


def _obj_faces(n: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        side = math.ceil(math.sqrt(n))
        v = [f"v {x} {y} 0" for y in range(side + 1) for x in range(side + 1)]
        f = [f"f {y * (side + 1) + x + 1} {y * (side + 1) + x + 2} "
             f"{(y + 1) * (side + 1) + x + 2} {(y + 1) * (side + 1) + x + 1}"
             for y in range(side) for x in range(side)][:n]
        (folder / "q.obj").write_text("\n".join(v + f) + "\n")
    return make


def _tree_edges(n: int) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        (folder / "t.json").write_text(json.dumps({"root": 0, "edges": [[i, i + 1]
                                                                         for i in range(n)]}))
    return make


STACK = ("stack", "--out", "o", "--no-report", "--quiet")

HEAVY: list[Heavy] = [
    Heavy("verify-1m-panels", "verify of a 1-million-panel stacking file (took 7 GB)",
          ("verify", "s.json"), _verify_1m, "s.json"),
    Heavy("report-60000-panels", "report of a folder whose stacking has 60000 panels "
          "(took 3.7 GB)", ("report", "run"), _report_60000, "run/stacking.json"),
    Heavy("json-17mib-sparse", "verify of a 17 MiB file (sparse: never read)",
          ("verify", "s.json"), _sparse("s.json", 17 * 2**20), "bytes is more than the limit"),
    Heavy("json-deep", "verify of 1 MB of '[' (nesting)", ("verify", "s.json"),
          _write("s.json", b"[" * 2**20), "s.json"),
    Heavy("tree-1m-edges", "--tree file of a million edges", ("stack", "l-14", "--tree",
                                                              "t.json", *STACK[1:]),
          _tree_edges(1_000_000), "t.json"),
    Heavy("segments-1e8", "--set hinge.segments=100000000 (reached 13 GB)",
          ("build", "l-14", "--set", "hinge.segments=100000000", "--no-step", "--out", "o",
           "--quiet"), lambda f: None, "hinge.segments"),
    Heavy("obj-polygon-50000", "OBJ face of 50000 vertices (took 3.2 GB)",
          ("stack", "p.obj", *STACK[1:]), _polygon(50_000), "p.obj"),
    Heavy("obj-polygon-200000", "OBJ face of 200000 vertices (took 12 GB)",
          ("stack", "p.obj", *STACK[1:]), _polygon(200_000), "p.obj"),
    Heavy("obj-1m-quads", "OBJ of 1000001 quads (limit 20000 panels)",
          ("stack", "q.obj", *STACK[1:]), _obj_faces(1_000_001), "q.obj"),
    Heavy("npy-all-true-100mb", "all-true boolean .npy of 100 MB (expanded to 4.8 GB)",
          ("stack", "t.npy", *STACK[1:]), _npy_all_true(465), "t.npy"),
    Heavy("npy-all-true-27mb", "all-true boolean .npy of 300^3 (within the box limit)",
          ("stack", "t.npy", *STACK[1:]), _npy_all_true(300), "t.npy"),
    Heavy("voxels-1m-lines", "voxel text of 1000001 lines (limit 1000000 voxels)",
          ("stack", "v.txt", *STACK[1:]), _voxel_lines(1_000_001), "v.txt"),
    Heavy("voxels-box-60", "shell of a 60^3 box as voxel text (41784 panels)",
          ("stack", "box.txt", *STACK[1:]), _box_shell(60), "box.txt"),
    Heavy("voxel-int-1m-digits", "voxel text holding a 1000000-digit integer",
          ("stack", "d.txt", *STACK[1:]), _write("d.txt", "0 0 " + "9" * 10**6 + "\n"),
          "d.txt"),
    Heavy("model-257mib-sparse", "a 257 MiB STL (sparse: never read)",
          ("stack", "big.stl", *STACK[1:]), _sparse("big.stl", 257 * 2**20), "big.stl"),
    Heavy("stl-count-4e9", "binary STL announcing 4294967295 triangles",
          ("stack", "c.stl", *STACK[1:]), _write("c.stl", bytes(80) + b"\xff" * 4 + bytes(50)),
          "c.stl"),
    Heavy("grid-huge", "--grid 100000x100000 (ran for minutes)",
          ("stack", "mountain-34", "--grid", "100000x100000", *STACK[1:]), lambda f: None,
          "--grid"),
]


@dataclass
class Measured:
    code: int
    stderr: str
    seconds: float
    peak_mb: float


_WRAPPER = """
import json, os, subprocess, sys, time
t0 = time.perf_counter()
with open(sys.argv[1], "wb") as err:
    p = subprocess.Popen(sys.argv[2:], stdout=subprocess.DEVNULL, stderr=err)
    _, status, usage = os.wait4(p.pid, 0)
print(json.dumps({"code": os.waitstatus_to_exitcode(status), "seconds": time.perf_counter() - t0,
                  "kib": usage.ru_maxrss}))
"""
"""A small launcher between this process and the case: a child's ``ru_maxrss`` counts the
pages it shares with its parent between fork and exec, so the parent must be small."""


def measure(case: Heavy, folder: Path) -> Measured:
    """Run ``case`` in ``folder`` as a child process of a small launcher; its exit status,
    stderr, wall time and peak resident memory (``ru_maxrss``, Linux: KiB). The inputs are
    written by a process of their own (``--make``), so that this one stays small too."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--make", case.id,
                    str(folder)], check=True, env=env)
    err = folder / ".stderr"
    r = subprocess.run([sys.executable, "-c", _WRAPPER, str(err), sys.executable, "-m",
                        "fabkit", *case.argv], cwd=folder, env=env, capture_output=True,
                       text=True, check=True)
    d = json.loads(r.stdout)
    return Measured(d["code"], err.read_text(errors="replace"), d["seconds"], d["kib"] / 1024)


def render(results: dict[str, Measured]) -> str:
    rows = [
        BEGIN,
        "## Heavy cases: peak memory and time",
        "",
        "Produced by `bench/attack_bench.py` (each case its own `python -m fabkit` process; "
        "peak memory = the child's `ru_maxrss`, time = wall clock including Python's start, "
        "about 1 s of imports; on a shared 2-core machine under load, so seconds are an upper "
        "bound). Goal: every case refused (exit 2, one line) in under "
        f"{GOAL_S:g} s and {GOAL_MB} MB; `tests/test_attack_heavy.py` (slow) checks the exit, "
        "the line and the memory.",
        "",
        "| case | input | exit | peak MB | seconds | goal met | message |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in HEAVY:
        r = results[c.id]
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        met = (r.code == 2 and len(lines) == 1 and r.peak_mb < GOAL_MB
               and r.seconds < GOAL_S)
        msg = (lines[-1] if lines else "").replace("|", "\\|")[:200]
        rows.append(f"| {c.id} | {c.what} | {r.code} | {r.peak_mb:.0f} | {r.seconds:.1f} | "
                    f"{'yes' if met else 'NO'} | {msg} |")
    return "\n".join(rows + [END]) + "\n"


def main(argv: list[str]) -> int:
    if argv[:1] == ["--make"]:
        next(c for c in HEAVY if c.id == argv[1]).make(Path(argv[2]))
        return 0
    results = {}
    for c in HEAVY:
        with tempfile.TemporaryDirectory() as tmp:
            results[c.id] = measure(c, Path(tmp))
        r = results[c.id]
        print(f"{c.id:24} exit {r.code}  {r.peak_mb:7.0f} MB  {r.seconds:6.1f} s", flush=True)
    block = render(results)
    if "--print" in argv:
        print(block)
        return 0
    text = DOC.read_text()
    if BEGIN in text:
        old = BEGIN + text.split(BEGIN, 1)[1].split(END, 1)[0] + END + "\n"
        text = text.replace(old, block)
    else:
        text = text.rstrip("\n") + "\n\n" + block
    DOC.write_text(text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
