"""Exports: STL bodies watertight, 3MF one object with a named part per body, STEP, BOM."""

from __future__ import annotations

import csv
import json
import re
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import trimesh
from helpers import plan_view_errors, strip_stacking

from fabkit.cli import main
from fabkit.export.meshes import read_3mf_bodies
from fabkit.export.run import export_all
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.surface.voxels import surface_from_voxels

NS = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"


@pytest.fixture(scope="module")
def strip_out(tmp_path_factory):
    tpl = load_template("fdm-pla")
    asm = build_assembly(strip_stacking(3, "valley"), tpl)
    out = tmp_path_factory.mktemp("strip")
    written = export_all(asm, out, step=True)
    return asm, out, written


def test_stl_bodies_are_watertight(strip_out):
    asm, out, written = strip_out
    for name in ("stacked.stl", "folded.stl"):
        m = trimesh.load(out / name)
        bodies = m.split(only_watertight=False)
        assert len(bodies) == len(asm.bodies)
        assert all(b.is_watertight and b.volume > 0 for b in bodies)


def test_3mf_one_object_a_named_part_per_body(strip_out):
    asm, out, _ = strip_out
    with zipfile.ZipFile(out / "stacked.3mf") as z:
        root = ET.fromstring(z.read("3D/3dmodel.model"))
    items = root.find(NS + "build").findall(NS + "item")
    assert len(items) == 1
    assert list(read_3mf_bodies(out / "stacked.3mf")) == [b.name for b in asm.bodies]
    whole = trimesh.load(out / "stacked.3mf", force="mesh")  # a plain 3MF reader: one mesh
    assert whole.volume == pytest.approx(sum(asm.part(b).volume() for b in asm.bodies), rel=1e-4)


def test_step_reads_back_with_the_same_solids(strip_out):
    import build123d as bd

    asm, out, _ = strip_out
    for name in ("stacked.step", "folded.step"):
        c = bd.import_step(str(out / name))
        assert len(c.solids()) == len(asm.bodies)
    text = (out / "stacked.step").read_text()
    occurrences = set(re.findall(r"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('[^']*','([^']*)'", text))
    assert {b.name for b in asm.bodies} | {"pile-1"} <= occurrences  # piles count from 1


def test_bom_lists_every_part(strip_out):
    asm, out, _ = strip_out
    rows = list(csv.DictReader(open(out / "bom.csv")))
    assert [r["part"] for r in rows] == [b.name for b in asm.bodies]
    assert {r["kind"] for r in rows} == {"panel"}  # each pin is one body with a panel
    carrying = [r for r in rows if "(parent, " in r["hinges"]]
    assert carrying and all("hinge-" in r["hinges"] and "deg)" in r["hinges"] for r in carrying)


def test_exports_are_deterministic(tmp_path):
    tpl = load_template("fdm-pla")
    asm = build_assembly(strip_stacking(2, "side"), tpl)
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    export_all(asm, a, step=False)
    export_all(asm, b, step=False)
    for f in ("stacked.stl", "stacked.3mf", "folded.stl", "bom.csv", "template.json"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.mark.slow  # a full build with STEP, checks and report, then check: about 30 s on 2 cores
def test_cli_build_then_check(tmp_path, capsys):
    out = tmp_path / "run"
    # the README build: exact (l-14 has no exact pile) and with an unfolding plan (l-14 in 2
    # piles has none yet)
    rc = main(["build", "mountain-34", "--piles", "2", "--out", str(out), "--no-step",
               "--quiet"])
    assert rc == 0, capsys.readouterr()
    for f in ("stacked.stl", "stacked.3mf", "folded.stl", "bom.csv", "checks.json",
              "stacking.json", "template.json", "unfold.json"):
        assert (out / f).is_file(), f
    data = json.loads((out / "checks.json").read_text())
    assert data["ok"] and len(data["checks"]) == 7
    assert data["checks"][-1]["name"] == "unfold" and data["checks"][-1]["status"] == "ok"
    # the report plays the plan the build wrote (rooted on the upright panel, not on the
    # stacking's root: some hinges run child -> parent), and plays it right
    from fabkit.exchange.stacking_json import read_stacking
    from fabkit.exchange.unfold_json import read_unfold

    st, plan = read_stacking(out / "stacking.json"), read_unfold(out / "unfold.json")
    assert plan.root != f"panel-{st.root:04d}"
    page = (out / "report.html").read_text().split("</style>")[1]
    assert len(re.findall(r'<img class="guide-pic" data-step="\d+"', page)) == len(plan.steps) > 1
    assert "no unfold.json" not in page and 'id="plan-error"' not in page
    err = plan_view_errors(st, plan)
    assert max(err.values()) < 1e-6, err  # every figure of plan_view_errors
    assert main(["check", str(out), "--quiet", "--no-motion"]) == 0
    text = capsys.readouterr().out
    assert "hinge clearance" in text and text.splitlines()[-1].startswith("ok")


def test_cli_check_fails_on_a_broken_template(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["build", "l-14", "--piles", "2", "--out", str(out), "--no-step",
                 "--quiet",
                 "--no-motion"]) == 0
    fields = json.loads((out / "template.json").read_text())
    fields["hinge"]["axial_clearance"] = 0.0
    (out / "template.json").write_text(json.dumps(fields))
    capsys.readouterr()
    # template.json is read back through the template rules: a clearance switched off is
    # refused in one line (issue 14), never built and checked against itself
    assert main(["check", str(out), "--quiet", "--no-motion"]) == 2
    assert "hinge.axial_clearance" in capsys.readouterr().err


def test_cli_refuses_bad_template_before_writing(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["build", "l-14", "--out", str(out), "--set", "hinge.pin_diameter=9"]) == 2
    assert "hinge.pin_diameter" in capsys.readouterr().err
    assert not out.exists()


def test_cli_templates_and_coupon(tmp_path, capsys):
    assert main(["templates"]) == 0
    text = capsys.readouterr().out
    assert "fdm-pla" in text and "sls-nylon" in text and "radial_clearance" in text
    out = tmp_path / "coupon"
    assert main(["coupon", "--template", "fdm-pla", "--out", str(out), "--quiet"]) == 0
    m = trimesh.load(out / "coupon.stl")
    parts = m.split(only_watertight=False)
    assert all(p.is_watertight for p in parts) and len(parts) >= 1 + 7  # strip, 7 flaps
    meas = json.loads((out / "coupon.json").read_text())["measured_pin_gap_mm"]
    assert meas["30"] == pytest.approx(0.3, abs=1e-3) and meas["15"] == pytest.approx(0.15,
                                                                                       abs=1e-3)


def test_mountain_voxels_fixture_exports(tmp_path):
    vox = [(x, y, 0) for x in range(3) for y in range(3)] + [(1, 1, 1)]
    asm = build_assembly(hamiltonian_stacking(surface_from_voxels(np.array(vox), "m34")),
                         load_template("sls-nylon"))
    w = export_all(asm, tmp_path, step=False)
    # one body per panel, and a row per closure clip (a Hamiltonian stacking is not exact:
    # only the cut edges that close get one)
    assert w["stacked.3mf"] == 34 and w["bom.csv"] == 34 + len(asm.closures)
    assert len(asm.closures) > 0 and w["closures.3mf"] == len(asm.closures)


def test_placed_bounds_are_the_placed_meshes_box():
    """export.orient.placed_bounds takes each part's box on its convex hull (a numbered panel:
    its kind's when the digits lie inside it): the same box as the placed meshes' own."""
    from fabkit.export.orient import placed_bounds

    for st in (strip_stacking(8, "valley"),
               hamiltonian_stacking(surface_from_voxels(np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0)]),
                                                     "l-14"))):
        asm = build_assembly(st, load_template("fdm-pla"))
        for tr in (asm.transforms(), asm.transforms(1.0)):
            lo, hi = placed_bounds(asm, tr)
            boxes = np.array([asm.part(b).transform(np.ascontiguousarray(m[:3, :4]))
                              .bounding_box() for b, m in zip(asm.bodies, tr, strict=True)])
            np.testing.assert_array_equal(lo, boxes[:, :3].min(axis=0))
            np.testing.assert_array_equal(hi, boxes[:, 3:].max(axis=0))


def _files_by_workers(tmp_path, monkeypatch, write) -> dict[int, dict[str, bytes]]:
    """The files ``write(job, out, workers)`` writes with 1 and 2 workers (a 3-panel strip),
    by worker count."""
    from fabkit.export import run

    monkeypatch.setattr(run, "PARALLEL_BODIES", 1)
    asm = build_assembly(strip_stacking(3, "side"), load_template("fdm-pla"))
    files = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        out.mkdir()
        write(type("Job", (), {"assembly": asm})(), out, workers)
        files[workers] = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
    return files


def test_mesh_files_do_not_depend_on_the_workers(tmp_path, monkeypatch):
    """write_meshes writes the stacked and folded files in one process each: same bytes."""
    from fabkit.export import run

    files = _files_by_workers(tmp_path, monkeypatch, lambda job, out, w: run.write_meshes(
        job, out, run.ExportOptions(step=False, report=False, workers=w)))
    assert files[1] == files[2] and len(files[1]) == 4


def test_solid_pictures_do_not_depend_on_the_workers(tmp_path, monkeypatch):
    """write_solid_pictures draws the stacked and folded pictures in one process each: the
    same PNG bytes as in one process."""
    from fabkit.export import run

    def write(job, out, workers):
        got = run.write_solid_pictures(job, out, run.ExportOptions(step=False, workers=workers))
        assert sorted(got) == ["solids-folded.png", "solids-stacked.png"]

    files = _files_by_workers(tmp_path, monkeypatch, write)
    assert files[1] == files[2] and len(files[1]) == 2
