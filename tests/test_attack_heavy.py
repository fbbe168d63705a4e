"""The heavy attack cases of bench/attack_bench.py (inputs built to exhaust memory or time):
each refused with one line, exit 2, and a peak memory under 500 MB (the child's ru_maxrss).

Slow (a million-panel file, a 100 MB array, ...: about a minute in all); CI runs it. Seconds
are not asserted (they depend on the machine's load): bench/attack_bench.py writes them into
docs/robustness.md.
"""

from __future__ import annotations

import pytest
from helpers import BENCH_DIR, load_bench

SCRIPT = BENCH_DIR / "attack_bench.py"
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not SCRIPT.is_file(), reason="bench/ is in the checkout only")]


BENCH = load_bench("attack_bench") if SCRIPT.is_file() else None


@pytest.mark.parametrize("case", BENCH.HEAVY if BENCH else [],
                         ids=[c.id for c in BENCH.HEAVY] if BENCH else [])
def test_heavy_case_is_refused_within_the_memory_goal(case, tmp_path):
    r = BENCH.measure(case, tmp_path)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.code == 2, (r.code, r.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("fabkit: error: "), r.stderr[-2000:]
    assert case.names in lines[0], lines[0]
    assert r.peak_mb < BENCH.GOAL_MB, f"{r.peak_mb:.0f} MB"
    assert not (tmp_path / "o").exists()
