"""bench/fab_bench.py: the issue 9.3 matrix table read back and merged, the memory stop."""
# ruff: noqa: E501  (the table rows are the document's own, one line each)

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers import BENCH_DIR, load_bench

SCRIPT = BENCH_DIR / "fab_bench.py"
pytestmark = pytest.mark.skipif(not SCRIPT.is_file(), reason="bench/ is in the checkout only")

TABLE = """# Fabrication benchmark

## The issue 9.3 matrix: every model and k builds clean or refuses

old header text

| input | k | panels | result | advice | fit mm | worst cut edge mm | islands | folded overlaps | closures (stepped) | stack s | build s | stacked s | hinge clearance s | folded s | shape s | printable s | wall s | CPU s | peak MiB | load | refusal or verdict |
|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|
| l-14 | 1 | 14 | refused | works | - | - | - | - | - | nan | nan | - | - | - | - | - | 6.7 | 1.3 | 118 | 10.9 | fabkit: error: l-14: no exact stacking in 1 pile; try --piles 2 or more, or --subdivide 2 (2 x 2 panels make every facet even) |
| l-14 --subdivide 2 | 1 | 56 | built | - | 0.00 | 0.00 | 0 | 0 | 57 / 57 (0) | 1.3 | 5.7 | 2.79 | 3.69 | 1.20 | 0.04 | 2.37 | 27.0 | 5.3 | 138 | 12.7 | ok |
| l-14 | 2 | 14 | built | - | 0.00 | 0.00 | 0 | 0 | 15 / 15 (0) | 1.5 | 1.3 | 0.31 | 1.21 | 0.19 | 0.02 | 0.59 | 12.4 | 2.7 | 118 | 10.9 | ok |
| table-154 | 3 | 154 | refused | not run | - | - | - | - | - | nan | nan | - | - | - | - | - | 71.1 | 14.0 | 118 | 10.1 | fabkit: error: table-154: no exact stacking in 3 piles found; try another --piles, --subdivide 2 (odd facets), or --inexact (thin panels only) |

Totals: 1 advised: built, 1 built, 1 refused (advice not run), 1 refused (advice works).

Notes kept after the totals.

<!-- other:begin -->
## Someone else's section

kept too
"""


@pytest.fixture(scope="module")
def bench():
    return load_bench("fab_bench")


def _rows(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.startswith("| ") and "---" not in ln][1:]


def test_the_table_reads_back_as_it_was(bench, tmp_path):
    doc, empty = tmp_path / "fab.md", tmp_path / "none.jsonl"
    doc.write_text(TABLE)
    bench.write_matrix(doc, empty, keep_rows=True)
    text = doc.read_text()
    want = [ln.replace(" | ok |", " | 9262a82 | ok |").replace(" | fabkit:", " | 9262a82 | fabkit:")
            for ln in _rows(TABLE)]
    assert _rows(text) == want
    assert "Notes kept after the totals." in text and "kept too" in text
    assert "<!-- other:begin -->" in text and "old header text" not in text
    # without keep_rows the table holds only the results (none here): the old rows go
    doc.write_text(TABLE)
    (tmp_path / "one.jsonl").write_text(json.dumps(bench.doc_rows(doc, "abc")[2]) + "\n")
    bench.write_matrix(doc, tmp_path / "one.jsonl", keep_rows=False)
    assert [r.split(" | ")[:2] for r in _rows(doc.read_text())] == [["| l-14", "2"]]


def test_a_rerun_replaces_its_row_and_judges_the_advice(bench, tmp_path):
    doc, res = tmp_path / "fab.md", tmp_path / "rows.jsonl"
    doc.write_text(TABLE)
    built = {"label": "table-154 --subdivide 2", "k": 3, "exit": 0, "wall": 90.3, "cpu": 29.3,
             "peak_mib": 478, "line": "ok", "timings": {"stack": 13.2, "build": 23.0},
             "load": 6.9, "commit": "6195512", "panels": 616, "advice_of": "table-154",
             "checks": {n: {"status": "ok", "seconds": 1.0, "measured": {}}
                        for n in bench.MATRIX_CHECKS}}
    res.write_text(json.dumps(built) + "\n")
    bench.write_matrix(doc, res, keep_rows=True)
    rows = _rows(doc.read_text())
    assert len(rows) == 5 and rows[-1].startswith("| table-154 --subdivide 2 | 3 | 616 | built")
    assert "| 6195512 | ok |" in rows[-1]
    assert rows[-2].startswith("| table-154 | 3 | 154 | refused | works |")
    # the advised run failing a check: the refusal's advice FAILS, the row is a BUG
    built["checks"]["shape"]["status"] = "failed"
    res.write_text(res.read_text() + json.dumps(built) + "\n")
    bench.write_matrix(doc, res, keep_rows=True)
    rows = _rows(doc.read_text())
    assert len(rows) == 5 and "| BUG (exit 0) |" in rows[-1]
    assert rows[-2].startswith("| table-154 | 3 | 154 | refused | FAILS |")


def test_a_build_past_the_memory_limit_is_stopped(bench):
    grow = "import time; b = bytearray(200 * 2**20); b[::4096] = b'x' * len(b[::4096]); time.sleep(30)"
    proc = subprocess.Popen([sys.executable, "-c", grow], start_new_session=True)
    stopped: list[float] = []
    bench._watch_memory(proc, 100.0, stopped)
    assert proc.wait(timeout=10) < 0 and stopped and stopped[0] > 100
    calm = subprocess.Popen([sys.executable, "-c", "pass"], start_new_session=True)
    stopped = []
    bench._watch_memory(calm, 100.0, stopped)
    assert calm.wait(timeout=10) == 0 and not stopped
