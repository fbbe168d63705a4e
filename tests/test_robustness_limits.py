"""Limits: the solver's time budget is honoured; inputs over the size limits are refused up
front, with the reason and the limit, before any solver work."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.surface import readers

SLACK = 1.5
"""Seconds a run may overrun its --time-limit (the attempt under way is finished)."""


def _box_shell(n: int) -> np.ndarray:
    g = np.indices((n, n, n)).reshape(3, -1).T
    return g[((g == 0) | (g == n - 1)).any(axis=1)]


def test_tiny_time_limit_on_a_big_model_is_honoured(tmp_path):
    """table-1964 in 4 piles with --time-limit 0.5: a valid result or a clear failure, and
    the solver (run.json 'seconds') and the whole command stop soon after the budget."""
    limit = 0.5
    out = tmp_path / "run"
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "fabkit", "stack", "table-1964", "--piles", "4",
                        "--inexact",
                        "--time-limit", str(limit), "--out", str(out), "--no-report",
                        "--quiet"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    wall = time.monotonic() - t0
    assert "Traceback" not in r.stderr, r.stderr
    if r.returncode == 0:
        assert main(["verify", str(out / "stacking.json"), "--quiet"]) == 0
        seconds = json.loads((out / "run.json").read_text())["seconds"]
        assert seconds <= limit + SLACK, f"solver ran {seconds:.2f} s on --time-limit {limit}"
    else:
        assert r.returncode == 1, r.stderr
        assert r.stderr.count("\n") == 1 and r.stderr.startswith("fabkit: error:"), r.stderr
        assert not out.exists()
    # start-up and reading (~1.5 s) + the budget + slack + the baseline (same budget)
    assert wall <= 1.5 + 2 * (limit + SLACK) + 1.0, f"the command took {wall:.1f} s"


def test_too_many_panels_refused_up_front_with_the_limit(tmp_path, capsys):
    """A 60^3 box shell (20888 voxels, 41784 exposed faces): refused in well under a second
    of work, naming the count and MAX_PANELS; nothing written."""
    path = tmp_path / "box.txt"
    path.write_text("\n".join(" ".join(map(str, v)) for v in _box_shell(60)) + "\n")
    t0 = time.perf_counter()
    code = main(["stack", str(path), "--piles", "4", "--inexact", "--out", str(tmp_path / "o")])
    dt = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert f"limit of {readers.MAX_PANELS}" in err and "41784" in err and "box.txt" in err
    assert dt < 3.0, f"refusal took {dt:.1f} s"
    assert not (tmp_path / "o").exists()


def test_limit_is_exact_at_max_panels(tmp_path):
    """A flat voxel slab with exactly MAX_PANELS faces is read; one more row is refused."""
    def slab(w: int, d: int) -> str:  # w x d x 1 slab: 2 w d + 2 (w + d) faces
        return "\n".join(f"{x} {y} 0" for x in range(w) for y in range(d)) + "\n"

    w, d = 99, 100  # 2*9900 + 2*199 = 20198 > 20000; find sizes at and over the limit
    while 2 * w * d + 2 * (w + d) > readers.MAX_PANELS:
        w -= 1
    at = tmp_path / "at.txt"
    at.write_text(slab(w, d))
    faces = 2 * w * d + 2 * (w + d)
    assert readers.load_surface(at).n_faces == faces <= readers.MAX_PANELS
    over = tmp_path / "over.txt"
    over.write_text(slab(w + 1, d))
    try:
        readers.load_surface(over)
    except InputError as exc:
        assert str(readers.MAX_PANELS) in str(exc)
    else:
        assert 2 * (w + 1) * d + 2 * (w + 1 + d) <= readers.MAX_PANELS
