"""Same answer on any machine (issue 12.5): the solver counts work, never seconds; the time
limit only cuts a run short, and then the result says so (run.json and the terminal)."""

from __future__ import annotations

import json
import time

import pytest

from fabkit.cli import main
from fabkit.exchange.stacking_json import dumps_stacking
from fabkit.stacking.budget import TimeLimit
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.tree_bb import stack_given_tree
from fabkit.surface.models import model
from fabkit.tree import Tree


class SlowClock:
    """A clock that runs ``step`` seconds per reading: a machine many times slower (or more
    loaded) as far as any time-based decision can tell."""

    def __init__(self, step: float) -> None:
        self.now = 0.0
        self.step = step
        self.reads = 0

    def __call__(self) -> float:
        self.now += self.step
        self.reads += 1
        return self.now


@pytest.mark.parametrize("name,k", [("mountain-34", 2), ("table-154", 4), ("donut-32", 3)])
def test_same_stacking_bytes_on_a_slow_clock(monkeypatch, name, k):
    """A clock advancing 50 ms per reading (hundreds of simulated seconds over the run) under a
    limit far beyond it: byte-identical stacking, and the limit is not reported as hit."""
    s = model(name)
    fast = dumps_stacking(solve_tree_stacking(s, k, seed=3))
    clock = SlowClock(0.05)
    monkeypatch.setattr(time, "perf_counter", clock)
    limit = TimeLimit(1e9)
    slow = dumps_stacking(solve_tree_stacking(s, k, seed=3, time_limit=limit))
    assert clock.reads > 0  # the clock was looked at, and did not change the answer
    assert slow == fast
    assert not limit.hit


def test_a_hit_time_limit_is_reported(monkeypatch):
    """The same run on a clock that passes the limit: cut short, and ``hit`` says so."""
    s = model("table-154")
    monkeypatch.setattr(time, "perf_counter", SlowClock(0.5))
    limit = TimeLimit(3.0)
    st = solve_tree_stacking(s, 4, seed=3, time_limit=limit)  # the accordion comes first
    assert limit.hit
    assert st.n == s.n_faces


def test_given_tree_search_counts_nodes_not_seconds(monkeypatch):
    """Branch and bound of a given tree: the same stacking on a slow clock (node budget)."""
    s = model("mountain-34")
    tree = Tree.from_edges(s.n_faces, _path_edges(solve_tree_stacking(s, 1, seed=0)))
    fast = dumps_stacking(stack_given_tree(s, tree, node_limit=20000))
    monkeypatch.setattr(time, "perf_counter", SlowClock(0.05))
    stats: dict = {}
    slow = dumps_stacking(stack_given_tree(s, tree, node_limit=20000, time_limit=1e9,
                                           stats=stats))
    assert slow == fast and not stats["time_limit_hit"]


def _path_edges(st):
    return [(h.parent, h.child) for h in st.hinges]


def test_cli_reports_the_cut_in_run_json_and_on_the_terminal(tmp_path, monkeypatch, capsys):
    """`fabkit stack` with a limit the (slow) clock passes: run.json has time_limit_hit true
    and the terminal says the run was cut short; without the cut, false and silent."""
    out = tmp_path / "cut"
    monkeypatch.setattr(time, "perf_counter", SlowClock(0.5))
    assert main(["stack", "table-154", "--piles", "4", "--inexact", "--time-limit", "2",
                 "--out", str(out),
                 "--no-report"]) == 0
    text = capsys.readouterr().out
    assert json.loads((out / "run.json").read_text())["time_limit_hit"] is True
    assert "time limit of 2 s hit" in text
    monkeypatch.undo()
    out2 = tmp_path / "full"
    assert main(["stack", "table-154", "--piles", "4", "--inexact", "--out", str(out2),
                 "--no-report"]) == 0
    text = capsys.readouterr().out
    assert json.loads((out2 / "run.json").read_text())["time_limit_hit"] is False
    assert "time limit" not in text


def test_default_run_has_no_wall_clock_limit(tmp_path, monkeypatch, capsys):
    """Without --time-limit a run is cut by nothing but its work budgets: on a clock that
    passes 0.5 s per reading (a machine so slow or loaded that the old default limit of 60 s
    cuts the same run short, the last case) `fabkit stack` writes the same stacking.json
    bytes as on the real clock, reports no cut, and its record has no limit to rerun with."""
    # one worker: every reading of the clock is this process's
    args = ["stack", "table-154", "--piles", "4", "--inexact", "--workers", "1", "--no-report",
            "--out"]
    assert main([*args, str(tmp_path / "real")]) == 0
    capsys.readouterr()
    monkeypatch.setattr(time, "perf_counter", SlowClock(0.5))
    assert main([*args, str(tmp_path / "slow")]) == 0
    text = capsys.readouterr().out
    real, slow = ((tmp_path / d / "stacking.json").read_bytes() for d in ("real", "slow"))
    assert slow == real
    run = json.loads((tmp_path / "slow" / "run.json").read_text())
    assert run["time_limit_hit"] is False and run["options"]["time_limit"] is None
    assert "--time-limit" not in run["argv"]
    assert "time limit" not in text
    # the same slow clock under a fixed 60 s limit: cut, and the run says so
    assert main([*args, str(tmp_path / "cut"), "--time-limit", "60"]) == 0
    text = capsys.readouterr().out
    assert json.loads((tmp_path / "cut" / "run.json").read_text())["time_limit_hit"] is True
    assert "time limit of 60 s hit" in text
