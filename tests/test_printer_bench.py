"""bench/printer_bench.py (issue 11.7): its inputs, one real case, and the table it writes."""

from __future__ import annotations

import pytest
from helpers import BENCH_DIR, load_bench

from fabkit.surface.voxels import surface_from_voxels

SCRIPT = BENCH_DIR / "printer_bench.py"
pytestmark = pytest.mark.skipif(not SCRIPT.is_file(), reason="bench/ is in the checkout only")


@pytest.fixture(scope="module")
def bench():
    return load_bench("printer_bench")


def test_the_issue_sizes(bench):
    assert surface_from_voxels(bench.voxel_chair()).n_faces == 86
    assert surface_from_voxels(bench.voxel_ball(bench.BALL_RADIUS)).n_faces == 822


def test_one_case_is_measured_and_rendered(bench, tmp_path):
    rec = bench.run_case("l-14@prusa-mini", "l-14", ["--printer", "prusa-mini"], tmp_path,
                         motion=False, step=False)
    assert rec["exit"] == 0 and rec["fits"] is True and rec["panels"] == 14
    assert rec["status"]["stacked"] == "ok" and rec["edge"] > 0
    bad = bench.run_case("tiny", "mountain-34", ["--bed", "40x40x40"], tmp_path,
                         motion=False, step=False)
    assert bad["exit"] == 2 and "needs a bed of at least" in bad["error"]
    text = bench.render([rec, bad], ["--groups", "presets"], False, False)
    rows = [ln for ln in text.splitlines() if ln.startswith("| l-14@") or ln.startswith("| tiny")]
    assert len(rows) == 2 and "| yes |" in rows[0] and "needs a bed" in rows[1]
    assert "| 1 (15 beside) |" in rows[0]  # one plate: the clips beside the stack
