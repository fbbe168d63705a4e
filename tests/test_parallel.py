"""Every core (issue 12.4): rounds run in worker processes, merged in a fixed order, so the
stacking does not depend on the number of workers."""

from __future__ import annotations

import pytest

from fabkit.exchange.stacking_json import dumps_stacking
from fabkit.parallel import default_workers, ordered_map
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.surface.models import model


def _square_plus(shared, x):
    return x * x + shared


def test_ordered_map_keeps_the_items_order_for_any_worker_count():
    seen = []
    for w in (1, 2, 3):
        got = ordered_map(_square_plus, list(range(7)), workers=w, shared=10,
                          on_result=seen.append)
        assert got == [x * x + 10 for x in range(7)]
    assert seen == [x * x + 10 for x in range(7)] * 3
    assert default_workers() >= 1


@pytest.mark.slow  # each case solved with 1 and 2 workers: about 20 s
def test_one_and_two_workers_give_identical_stacking_bytes():
    """table-154 in 4 piles (12 rounds) and mountain-34 in 3: byte-identical stacking.json
    with 1 and 2 workers; another seed (the negative control) gives other bytes."""
    for name, k in (("table-154", 4), ("mountain-34", 3)):
        s = model(name)
        one = dumps_stacking(solve_tree_stacking(s, k, seed=2, workers=1))
        two = dumps_stacking(solve_tree_stacking(s, k, seed=2, workers=2))
        assert one == two
    other = dumps_stacking(solve_tree_stacking(model("table-154"), 4, seed=5, workers=2))
    assert other != dumps_stacking(solve_tree_stacking(model("table-154"), 4, seed=2))


def test_cli_workers_option_same_files_and_refuses_zero(tmp_path, capsys):
    """`fabkit stack --workers 1` and `--workers 2` write the same stacking.json; 0 is bad
    input (exit 2, one line)."""
    from fabkit.cli import main

    outs = []
    for w in (1, 2):
        out = tmp_path / f"w{w}"
        # mountain-34: an exact stacking exists at k = 4, so the exact ladder's rounds run
        assert main(["stack", "mountain-34", "--piles", "4", "--workers", str(w), "--out",
                     str(out), "--no-report", "--quiet"]) == 0
        outs.append((out / "stacking.json").read_bytes())
    assert outs[0] == outs[1]
    capsys.readouterr()
    assert main(["stack", "table-154", "--workers", "0", "--out", str(tmp_path / "z")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--workers 0" in err
    assert not (tmp_path / "z").exists()


def _fails_on_odd(shared, x):
    if x % 2:
        raise ValueError(f"odd {x}")
    return x + shared


def test_started_work_gives_its_result_or_its_error():
    """fabkit.parallel.start: the result of the forked work, its error raised at get(), and
    work cancelled is not waited for."""
    from fabkit.parallel import start

    assert start(_fails_on_odd, 5, 2).get() == 7
    with pytest.raises(ValueError, match="odd 3"):
        start(_fails_on_odd, 5, 3).get()
    start(_fails_on_odd, 5, 4).cancel()


def test_checks_started_before_the_plan_are_the_checks_run_after_it():
    """The build's checks computed in a forked process while it plans (start_report) give
    the report run_report gives on its own (every figure but the seconds); a check left out
    of them (the unfolding's, given later) is in the report."""
    from helpers import strip_stacking

    from fabkit.checks.run import CheckOptions, run_report, start_report
    from fabkit.checks.solids import CheckResult
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template

    asm = build_assembly(strip_stacking(3, "valley"), load_template("fdm-pla"))
    done = start_report(asm, CheckOptions(motion=False)).get()
    assert "_unfold" not in done and "_stacked" in done
    unfold = CheckResult("unfold", True, {"frames": 1}, [])
    opts = CheckOptions(extra={"unfold": unfold})

    def figures(rep):
        return [(r.name, r.ok, r.measured, r.worst) for r in rep.results]

    alone = run_report(asm, opts)
    early = run_report(asm, opts, done=done)
    assert figures(early) == figures(alone) and "unfold" in [r.name for r in early.results]
    wrong = dict(done, _stacked=CheckResult("stacked", False, {}, ["tampered"]))
    assert figures(run_report(asm, opts, done=wrong)) != figures(alone)  # negative
