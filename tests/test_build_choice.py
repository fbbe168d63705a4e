"""fabkit build takes the best of the solver's top stackings whose folded state is clean."""

from __future__ import annotations

import json

from fabkit.cli import main
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.surface.models import model


def test_alternatives_are_ranked_distinct_valid_stackings():
    from fabkit.stacking.verify import verify_stacking

    alts: list = []
    best = solve_tree_stacking(model("mountain-34"), 3, alternatives=alts)
    assert 1 <= len(alts) <= 3
    for st in [best, *alts]:
        assert verify_stacking(st) == []
    assert len({tuple(h.child for h in st.hinges) + (st.root,) for st in [best, *alts]}) > 1


def test_build_falls_back_to_a_stacking_that_folds_cleanly(tmp_path, capsys):
    """mountain-34 in 3 piles: the best-ranked tree has panels meeting across a cut edge in
    the folded state; the build uses the next one, whose checks all pass, and says so."""
    out = tmp_path / "m34"
    code = main(["build", "mountain-34", "--piles", "3", "--inexact", "--out", str(out),
                 "--no-step", "--no-report", "--no-motion", "--quiet"])
    assert code == 0, capsys.readouterr().out
    run = json.loads((out / "run.json").read_text())
    assert run["stacking_rank"] >= 2
    assert run["metrics"]["piles"] == 3
    assert main(["verify", str(out / "stacking.json"), "--quiet"]) == 0
