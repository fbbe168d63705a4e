"""Limits: the solver's time budget is honoured; inputs over the size limits are refused up
front, with the reason and the limit, before any solver work."""

from __future__ import annotations

import json
import time

import numpy as np

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.surface import readers

STEP = 0.0015
"""Seconds the test's clock runs per reading: the 0.5 s limit passes at its 334th reading,
in the first of the four rounds, after its accordion (a count of readings, the same on any
machine)."""


class _SlowClock:
    """A clock that runs ``step`` seconds per reading: a machine as slow or as loaded as it
    gets, as far as the time limit can tell (the limit is the only reader of the clock that
    can change what a run does)."""

    def __init__(self, step: float) -> None:
        self.now = 0.0
        self.step = step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def _box_shell(n: int) -> np.ndarray:
    g = np.indices((n, n, n)).reshape(3, -1).T
    return g[((g == 0) | (g == n - 1)).any(axis=1)]


def test_tiny_time_limit_on_a_big_model_is_honoured(tmp_path, monkeypatch, capsys):
    """table-1964 in 4 piles with --time-limit 0.5 on a clock that passes the limit after a
    fixed number of readings (no wall time is measured, so the load cannot fail this): a verified
    stacking that says it was cut short (run.json 'time_limit_hit', the terminal), or a clear
    one-line failure naming the limit; and the solver stopped early: it started fewer rounds
    than its work budget."""
    from fabkit.stacking import solver

    monkeypatch.setattr(time, "perf_counter", _SlowClock(STEP))
    tried: list = []
    real = solver.solve_tree_stacking

    def logged(*args, **kwargs):
        kwargs["attempts_log"] = tried
        return real(*args, **kwargs)

    monkeypatch.setattr(solver, "solve_tree_stacking", logged)
    out = tmp_path / "run"
    code = main(["stack", "table-1964", "--piles", "4", "--inexact", "--time-limit", "0.5",
                 "--workers", "1", "--out", str(out), "--no-report"])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err, cap.err
    if code == 0:
        monkeypatch.undo()
        assert main(["verify", str(out / "stacking.json"), "--quiet"]) == 0
        assert json.loads((out / "run.json").read_text())["time_limit_hit"] is True
        assert "time limit of 0.5 s hit" in cap.out
    else:
        assert code == 1, cap.err
        last = cap.err.splitlines()[-1]
        assert last.startswith("fabkit: error:") and "time limit of 0.5 s" in last, cap.err
        assert not out.exists()
    # the work budget is MIN_ROUNDS rounds (seeds) of every variant: the cut run started fewer
    assert 1 <= len({a.seed for a in tried}) < solver.MIN_ROUNDS, tried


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
