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


def test_an_inexact_build_fails_its_shape_check_and_says_what_to_try(tmp_path, capsys):
    """mountain-34 in 3 piles with --inexact: the solver's trees mix valley and mountain
    across 90-degree corners, so no candidate folds to the model; the build writes what it
    built, fails the shape check (exit 1) and says what to try. The exact default builds."""
    out = tmp_path / "m34"
    code = main(["build", "mountain-34", "--piles", "3", "--inexact", "--out", str(out),
                 "--no-step", "--no-report", "--no-motion"])
    text = capsys.readouterr().out
    assert code == 1, text
    lines = text.splitlines()
    failed = next(s for s in lines if s.startswith("failed: "))
    assert "shape" in failed.split(": ", 1)[1].split(", ")
    assert any(s.startswith("try: shape:") for s in lines)
    checks = json.loads((out / "checks.json").read_text())
    assert next(c for c in checks["checks"] if c["name"] == "shape")["status"] == "failed"
    assert main(["verify", str(out / "stacking.json"), "--quiet"]) == 0
    assert main(["build", "mountain-34", "--piles", "3", "--out", str(tmp_path / "exact"),
                 "--no-step", "--no-report", "--no-motion", "--quiet"]) == 0


