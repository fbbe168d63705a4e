"""Repeatability: the same input, options and seed give the same bytes.

Each run is a separate process with a different ``PYTHONHASHSEED``, so that iteration over
sets or dicts of strings reaching the output would show up as a difference. Compared: every
file of the run folder byte for byte, except the timings (``seconds`` / ``timings`` keys of
the JSON files, ``0.12 s`` and the ``seconds`` row in report.html), which are masked
first.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

TIMING_KEYS = {"seconds", "timings"}


def _run_twice(args: list[str], tmp_path: Path, timeout: float = 240) -> tuple[Path, Path]:
    """Run ``fabkit *args --out DIR`` in two processes at once (hash seeds 1 and 2)."""
    outs = [tmp_path / "a", tmp_path / "b"]
    procs = [subprocess.Popen([sys.executable, "-m", "fabkit", *args, "--out", str(o),
                               "--quiet"], cwd=tmp_path, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONHASHSEED=str(i + 1)))
             for i, o in enumerate(outs)]
    for p in procs:
        _, err = p.communicate(timeout=timeout)
        assert p.returncode in (0, 1), err  # 1: a build whose checks found something
    return outs[0], outs[1]


def _drop_timings(x):
    if isinstance(x, dict):
        return {k: _drop_timings(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, list):
        return [_drop_timings(v) for v in x]
    return x


def _comparable(path: Path) -> bytes:
    data = path.read_bytes()
    if path.suffix == ".json" and path.name != "stacking.json":
        return json.dumps(_drop_timings(json.loads(data)), sort_keys=True).encode()
    if path.suffix == ".html":  # the 'seconds' row of the metrics table, "in 0.12 s"
        data = re.sub(rb'<tr><th scope="row"><code>seconds</code>.*?</tr>', b"", data)
        return re.sub(rb"\d+(\.\d+)? s\b", b"<t> s", data)
    return data  # stacking.json, STL, 3MF, PNG, CSV: exactly


def _assert_same_folders(a: Path, b: Path, required: set[str]) -> None:
    names_a = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    names_b = sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file())
    assert names_a == names_b
    assert required <= set(names_a), f"missing: {required - set(names_a)}"
    differ = [n for n in names_a if _comparable(a / n) != _comparable(b / n)]
    assert not differ, f"these files differ between two identical runs: {differ}"
    assert (a / "stacking.json").read_bytes() == (b / "stacking.json").read_bytes()


@pytest.mark.slow  # two stack processes: about 10 s
def test_stack_is_byte_identical_across_processes(tmp_path):
    a, b = _run_twice(["stack", "table-154", "--piles", "4", "--seed", "3", "--inexact"], tmp_path)
    _assert_same_folders(a, b, {"stacking.json", "run.json", "report.html", "model.png"})
    run = json.loads((a / "run.json").read_text())
    assert run["options"]["seed"] == 3 and run["options"]["piles"] == 4
    assert "seconds" in run  # the one key that may differ
    from fabkit.cli import main

    assert main(["verify", str(a / "stacking.json"), "--quiet"]) == 0


@pytest.mark.slow  # several stacks of table-154 in one process: about 20 s
def test_stack_repeats_in_one_process(tmp_path, capsys):
    """Twice in the same process (caches, module state) and once more with another seed."""
    from fabkit.cli import main

    outs = [tmp_path / n for n in ("x", "y", "z")]
    for out, seed in zip(outs, (5, 5, 6), strict=True):
        assert main(["stack", "table-154", "--piles", "2", "--inexact", "--seed", str(seed),
                     "--out",
                     str(out), "--no-report", "--quiet"]) == 0
    capsys.readouterr()
    x, y, z = ((o / "stacking.json").read_bytes() for o in outs)
    assert x == y
    for o in outs:
        assert main(["verify", str(o / "stacking.json"), "--quiet"]) == 0
    assert json.loads(z)["model"] == json.loads(x)["model"]


@pytest.mark.slow  # two builds with checks, exports and pictures: ~10 s on 2 free cores
def test_build_is_byte_identical_across_processes(tmp_path):
    a, b = _run_twice(["build", "l-14", "--piles", "2", "--seed", "1", "--no-step"], tmp_path)
    _assert_same_folders(a, b, {"stacked.stl", "folded.stl", "stacked.3mf", "bom.csv",
                                "checks.json", "stacking.json", "run.json"})


@pytest.mark.slow  # two full builds with STEP, pictures and report: about a minute on 2 cores
def test_every_output_file_is_byte_identical_step_included(tmp_path):
    """Issue 14.4: two identical ``fabkit build`` runs (STEP, pictures, report; different hash
    seeds, at the same time) give the same bytes in every file but the seconds kept apart in
    run.json / checks.json / report.html; the STEP files are compared raw."""
    a, b = _run_twice(["build", "l-14", "--piles", "2", "--seed", "1"], tmp_path, timeout=900)
    _assert_same_folders(a, b, {"stacked.step", "folded.step", "stacked.stl", "folded.stl",
                                "stacked.3mf", "folded.3mf", "bom.csv", "checks.json",
                                "stacking.json", "run.json", "template.json", "report.html"})
    names = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    raw = [n for n in names if not n.endswith((".json", ".html"))]
    assert [n for n in raw if (a / n).read_bytes() != (b / n).read_bytes()] == []
    for name in ("run.json", "checks.json"):  # only the seconds differ
        da, db = (json.loads((x / name).read_text()) for x in (a, b))
        assert _drop_timings(da) == _drop_timings(db)
