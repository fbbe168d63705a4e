"""The public API (fabkit.load / stack / build) and the outputs agreeing with each other:
one pile numbering and palette, one status vocabulary, a complete file list, a command line
that reruns the run."""

from __future__ import annotations

import csv
import json
import os
import re
import zipfile
from pathlib import Path

import pytest

import fabkit
from fabkit.checks.run import ChecksReport
from fabkit.checks.solids import CheckResult
from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.export.folder import MARKER
from fabkit.piles import palette, pile_hex
from fabkit.stacking.metrics import compute_metrics

STATUSES = {"ok", "finding", "failed"}


def test_stack_result_carries_real_metrics_and_the_baseline():
    result = fabkit.stack(fabkit.load("l-14"), piles=2, seed=0)
    assert result.metrics == compute_metrics(result.stacking) and result.metrics["piles"] == 2
    assert result.stacking.metrics == result.metrics
    assert result.baseline["piles"] == 1 and result.baseline["avg_chain_norm"] == 1.0
    rec = result.record()
    assert rec["command"].startswith("fabkit stack l-14 --piles 2 --seed 0")
    assert rec["metrics"] == result.metrics and rec["baseline"] == result.baseline
    one = fabkit.stack(fabkit.load("l-14"), piles=1, exact=False)  # l-14 has no exact pile
    assert one.baseline is None and one.metrics["piles"] == 1


def test_api_refuses_bad_options_in_one_line():
    surface = fabkit.load("l-14")
    for kw, what in (({"piles": 0}, "--piles 0"), ({"piles": 15}, "--piles 15"),
                     ({"grid": "1x1"}, "--grid 1x1"), ({"seed": -1}, "--seed -1")):
        with pytest.raises(InputError, match=re.escape(what)):
            fabkit.stack(surface, **{"piles": 2, **kw})


def test_checks_report_status_decides_the_verdict():
    ok = CheckResult("a", True, {})
    finding = CheckResult("b", False, {}, fails=False)
    failed = CheckResult("c", False, {})
    assert [r.status for r in (ok, finding, failed)] == ["ok", "finding", "failed"]
    rep = ChecksReport([ok, finding], "m", "t", {})
    assert rep.ok and rep.status == "finding" and rep.lines()[-1] == "ok (finding: b)"
    rep = ChecksReport([ok, finding, failed], "m", "t", {})
    assert not rep.ok and rep.status == "failed" and rep.lines()[-1] == "failed: c"
    assert [c["status"] for c in rep.to_dict()["checks"]] == ["ok", "finding", "failed"]
    assert all("fails" not in c for c in rep.to_dict()["checks"])


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """fabkit build l-14 in 2 piles through the command, with its printed output."""
    import contextlib
    import io

    out = tmp_path_factory.mktemp("build") / "l14"
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        # --no-motion: l-14 in 2 piles has no unfolding plan yet (the build then exits 1,
        # issue 10.4); this test is about the folder's files and run.json
        code = main(["build", "l-14", "--piles", "2", "--seed", "0", "--no-step", "--quiet",
                     "--no-motion", "--out", str(out)])
    assert code == 0, text.getvalue()
    return out, text.getvalue()


def test_wrote_line_and_run_json_list_every_file(built):
    out, text = built
    files = sorted(f for f in os.listdir(out) if f != MARKER)  # the marker is the folder's own
    run = json.loads((out / "run.json").read_text())
    assert run["files"] == files
    wrote = next(line for line in text.splitlines() if line.startswith("wrote "))
    assert wrote.split(": ", 1)[1].split(", ") == files


def test_one_status_vocabulary_in_command_checks_json_and_report(built):
    out, text = built
    data = json.loads((out / "checks.json").read_text())
    assert data["format"] == "fabkit.checks/1" and data["status"] in STATUSES
    report = (out / "report.html").read_text()
    section = report[report.index('id="checks"'):report.index('id="template"')]
    for c in data["checks"]:
        assert c["status"] in STATUSES and "fails" not in c and "ok" not in c
        assert re.search(rf"^{re.escape(c['name'])}\s+{c['status']}\s", text, re.M), c["name"]
        assert re.search(rf'>{c["status"]}</span></td><th scope="row">{re.escape(c["name"])}<',
                         section), c["name"]
    assert "FAIL" not in section and "pass<" not in section


def test_report_shows_the_real_template_and_a_rerunnable_command(built):
    out, _ = built
    report = (out / "report.html").read_text()
    template = report[report.index('id="template"'):report.index('id="files"')]
    fields = json.loads((out / "template.json").read_text())
    assert "No template" not in template
    assert f"radial_clearance = {json.dumps(fields['hinge']['radial_clearance'])}" in template
    run = json.loads((out / "run.json").read_text())
    assert run["argv"][:3] == ["fabkit", "build", "l-14"]
    assert "--no-step" in run["argv"] and "--template" in run["argv"]
    assert run["command"] in report.replace("&#x27;", "'")


def test_piles_numbered_from_1_with_one_palette(built):
    out, _ = built
    run = json.loads((out / "run.json").read_text())
    k = run["metrics"]["piles"]
    rows = list(csv.DictReader(open(out / "bom.csv")))
    assert {int(r["pile"]) for r in rows} == set(range(1, k + 1))
    with zipfile.ZipFile(out / "stacked.3mf") as z:
        model = z.read("3D/3dmodel.model").decode()
    colours = set(re.findall(r'displaycolor="(#[0-9A-Fa-f]{6})', model))
    assert colours == {pile_hex(i) for i in range(k)}
    assert [pile_hex(i) for i in range(k)] == [
        "#{:02X}{:02X}{:02X}".format(*(round(255 * c) for c in rgb)) for rgb in palette(k)]


def test_recorded_command_reruns_the_run(tmp_path, monkeypatch, capsys):
    """A triangle mesh read at --resolution: run.json's command, run from another folder,
    gives the same stacking.json and the same run.json but for the seconds."""
    import trimesh

    mesh = tmp_path / "in" / "brick.stl"
    mesh.parent.mkdir()
    trimesh.creation.box(extents=(30.0, 10.0, 10.0)).export(mesh)
    monkeypatch.chdir(mesh.parent)
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["stack", "brick.stl", "--resolution", "3", "--piles", "2", "--seed", "2",
                 "--no-report", "--quiet", "--out", str(a)]) == 0
    run = json.loads((a / "run.json").read_text())
    argv = run["argv"]
    assert argv[:3] == ["fabkit", "stack", str(mesh.resolve())]
    assert argv[argv.index("--resolution") + 1] == "3" and "--no-report" in argv
    assert "--out" not in argv
    monkeypatch.chdir(tmp_path)
    assert main([*argv[1:], "--out", str(b)]) == 0
    capsys.readouterr()
    assert (a / "stacking.json").read_bytes() == (b / "stacking.json").read_bytes()
    again = json.loads((b / "run.json").read_text())
    assert {k: v for k, v in again.items() if k != "seconds"} == {
        k: v for k, v in run.items() if k != "seconds"}


def test_export_is_atomic_and_refuses_a_foreign_folder(tmp_path):
    result = fabkit.stack(fabkit.load("l-14"), piles=1, exact=False)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match="not a fabkit result"):
        result.export(foreign)
    assert sorted(p.name for p in foreign.iterdir()) == ["notes.txt"]
    files = result.export(tmp_path / "run", report=False)
    assert files == ["run.json", "stacking.json"]
    assert Path(tmp_path / "run" / "stacking.json").is_file()


def test_piles_auto_is_a_library_decision():
    """piles="auto" takes the fewest piles whose bound ceil(n/k) + 1 fits max_height; the
    record reruns it as the k chosen plus the height; too few piles for the height refused."""
    result = fabkit.stack(fabkit.load("l-14"), piles="auto", max_height=8)
    assert result.piles == 2 and result.metrics["max_height"] <= 8
    argv = result.argv()
    assert argv[argv.index("--piles") + 1] == "2"
    assert argv[argv.index("--max-height") + 1] == "8"
    with pytest.raises(InputError, match="--max-height 5"):
        fabkit.stack(fabkit.load("l-14"), piles=2, max_height=5)
    with pytest.raises(InputError, match="--max-height N"):
        fabkit.stack(fabkit.load("l-14"), piles="auto")
