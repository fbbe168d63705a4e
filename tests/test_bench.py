"""The benchmark (bench/run_bench.py, ``fabkit bench``): quick run, run records, targets.

Fast (not ``slow``): the quick mode solves models of at most 81 faces at k = 1..3 and one
100-face polycube, a few seconds in all.
"""

from __future__ import annotations

import numpy as np
import pytest

from fabkit.cli import main
from fabkit.cli.bench_cmd import SCRIPT, load_bench
from fabkit.errors import SolverFailed
from fabkit.stacking.model import Stacking
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.surface.quad import QuadSurface
from fabkit.surface.readers import load_surface

# the quick benchmark runs every case once: about 20 s on 2 cores
pytestmark = [pytest.mark.skipif(not SCRIPT.is_file(), reason="bench/ is in the checkout only"),
              pytest.mark.slow]

PNGS = ("bench-vr.png", "bench-cr.png", "bench-chain.png", "bench-position-error.png",
        "bench-seconds.png")


@pytest.fixture(scope="module")
def bench():
    return load_bench()


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    assert main(["bench", "--quick", "--out", str(out), "--quiet",
                 "--save-results", str(out / "results.json")]) == 0
    return out


def test_quick_writes_the_tables(quick_out):
    md = (quick_out / "benchmarks.md").read_text()
    for fig in ("Fig. 12", "Fig. 13", "Fig. 14", "Fig. 15", "Fig. 17"):
        assert fig in md
    for section in ("## Targets of the tree-stacking issue", "## Refusals", "## Random polycubes",
                    "## All model runs", "## Failures"):
        assert section in md
    assert md.count("| model | Hamiltonian | 2 piles | 3 piles |") >= 5
    for name in ("l-14", "donut-32", "mountain-34", "panel-81"):
        assert f"| {name} |" in md
    assert "table-1964" not in md.split("## All model runs")[1]  # quick: small models only
    for t in ("(a)", "(b)", "(c)", "(d)", "(e)"):
        assert t in md
    assert "peak memory" in md and "CPU" in md and "Python" in md
    assert "None: every stacking produced passed `verify_stacking`." in md
    for png in PNGS:
        data = (quick_out / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_rerender_from_saved_results(bench, quick_out, tmp_path):
    a, b = quick_out, tmp_path / "b"
    args = bench.build_parser().parse_args(["--quick", "--out", str(b), "--from-results",
                                            str(a / "results.json")])
    bench.run(args)
    assert all((b / png).is_file() for png in PNGS)

    def body(p):
        return [ln for ln in (p / "benchmarks.md").read_text().splitlines()
                if "date (UTC)" not in ln and "peak memory" not in ln]

    assert body(a) == body(b)


def test_rewrite_keeps_every_marked_block(bench, quick_out, tmp_path):
    """Blocks other scripts write into benchmarks.md (exact_bench, subdivide_bench, the chain
    notes) survive a rewrite, each once and in its order; text outside markers does not."""
    out = tmp_path / "keep"
    out.mkdir()
    blocks = ["<!-- exact:begin -->\nE\n<!-- exact:end -->",
              "<!-- subdivide:begin -->\nS | x\n<!-- subdivide:end -->"]
    old = "zz-old-zz\n\n" + blocks[0] + "\nzz-between-zz\n" + blocks[1]
    (out / "benchmarks.md").write_text(old)
    bench.run(bench.build_parser().parse_args(["--quick", "--out", str(out), "--from-results",
                                               str(quick_out / "results.json")]))
    md = (out / "benchmarks.md").read_text()
    assert md.index(blocks[0]) < md.index(blocks[1])
    assert all(md.count(b) == 1 for b in blocks)
    assert "zz-old-zz" not in md and "zz-between-zz" not in md


def test_polycube_is_deterministic_and_near_its_size(bench):
    v1 = bench.random_polycube_voxels(250, 3)
    assert np.array_equal(v1, bench.random_polycube_voxels(250, 3))
    assert not np.array_equal(v1, bench.random_polycube_voxels(250, 4))
    s = bench.random_polycube(250, 3)
    assert 200 <= s.n_faces <= 256 and s.name == "poly250-s3"


def test_run_one_records_ok_refusal_crash_and_invalid(bench):
    s = load_surface("mountain-34")
    ok = bench.run_one(s, 2)
    assert ok["status"] == "ok" and ok["max_height"] == 17 and ok["seconds"] >= 0

    def refuse(surface, k, **kw):
        raise SolverFailed("cannot join")

    def crash(surface, k, **kw):
        raise ZeroDivisionError("boom")

    def tamper(surface, k, **kw):  # a wrong product: two panels on one place
        st = solve_tree_stacking(surface, k, **kw)
        stacked = st.stacked.copy()
        stacked[1] = stacked[0]
        return Stacking(st.surface, st.root, st.hinges, stacked)

    r = bench.run_one(s, 2, solve=refuse)
    assert r["status"] == "refused" and "cannot join" in r["reason"]
    r = bench.run_one(s, 2, solve=crash)
    assert r["status"] == "crash" and "ZeroDivisionError" in r["reason"]
    r = bench.run_one(s, 2, solve=tamper)
    assert r["status"] == "invalid" and "violation" in r["reason"]


def _rec(name, k, panels=100, **kw):
    r = {"group": "model", "name": name, "k": k, "panels": panels, "status": "ok",
         "reason": "", "seconds": 1.0, "max_height": -(-panels // k),
         "ideal_height": -(-panels // k), "avg_chain_norm": 0.5 if k > 1 else 1.0,
         "position_error": 0.1 if k > 1 else 0.2}
    r.update(kw)
    return r


def test_targets_fail_on_wrong_products(bench):
    good = [_rec("m", 1), _rec("m", 2), _rec("fish-852", 1, 852),
            _rec("fish-852", 5, 852, avg_chain_norm=0.02, seconds=3.0),
            _rec("table-1964", 1, 1964), _rec("table-1964", 6, 1964, seconds=4.0)]
    verdicts = [v for _, _, v in bench.evaluate_targets(good, [])]
    assert verdicts == ["met"] * 6
    bad = [_rec("m", 1), _rec("m", 2, position_error=0.3, max_height=60),
           _rec("m", 3, status="crash", reason="boom"),
           _rec("fish-852", 5, 852, avg_chain_norm=0.05, seconds=30.0),
           _rec("table-1964", 6, 1964, status="refused", reason="no tree", seconds=20.0)]
    rows = bench.evaluate_targets(bad, [])
    assert [v for _, _, v in rows] == ["NOT met"] * 6
    assert "m k=2" in rows[1][1] and "m k=2 (0.3 vs 0.2)" in rows[3][1]


def test_bad_input_surface_is_recorded_not_solved(bench, monkeypatch):
    # four faces on the edge (0,0,0)-(1,0,0): breaks the model rule, verify would reject it
    v = np.array([(0, 0, 0), (1, 0, 0), (1, 0, 1), (0, 0, 1), (1, 0, -1), (0, 0, -1),
                  (1, 1, 0), (0, 1, 0), (1, -1, 0), (0, -1, 0)])
    f = np.array([(0, 1, 2, 3), (1, 0, 5, 4), (0, 1, 6, 7), (1, 0, 9, 8)])
    broken = QuadSurface("fan", v, f)
    monkeypatch.setattr(bench, "_surface", lambda task: broken)
    calls = []
    monkeypatch.setattr(bench, "run_one", lambda *a, **kw: calls.append(a))
    (r,) = bench.run_all([("poly", 100, 0, 2)])
    assert r["status"] == "bad input" and "4 faces" in r["reason"] and not calls
    rows = bench.evaluate_targets([], [r])
    assert rows[0][2].startswith("NOT met") and "1 on input surfaces" in rows[0][1]


def test_a_crash_is_recorded_not_fatal(bench, monkeypatch):
    def broken(task):
        raise RuntimeError("cannot build")

    monkeypatch.setattr(bench, "_surface", broken)
    res = bench.run_all([("model", "l-14", 2), ("poly", 100, 0, 2)])
    assert [r["status"] for r in res] == ["crash", "crash"]
    assert "cannot build" in res[0]["reason"] and res[1]["name"] == "poly100-s0"
