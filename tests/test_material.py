"""Material (issue 11.5): BOM sizes, volumes and masses per part from the template's density,
the totals, filament length and the print-time estimate, and the [material] fields' rules."""

from __future__ import annotations

import csv
import json
import math

import pytest
from helpers import strip_stacking

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.export.bom import write_bom
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template, template_from_fields
from fabkit.material import material_figures, part_figures


@pytest.fixture(scope="module")
def strip():
    return build_assembly(strip_stacking(3, "valley"), load_template("fdm-pla"))


def test_bom_rows_carry_size_volume_and_mass(strip, tmp_path):
    write_bom(tmp_path / "bom.csv", strip)
    rows = list(csv.DictReader(open(tmp_path / "bom.csv")))
    assert [r["part"] for r in rows] == [b.name for b in strip.bodies]
    for r, b in zip(rows, strip.bodies, strict=True):
        vol = strip.part(b).volume()
        assert float(r["volume_mm3"]) == pytest.approx(vol, abs=0.06)
        assert float(r["mass_g"]) == pytest.approx(vol * 1.24 / 1000, abs=0.006)
        dims = [float(r[k]) for k in ("length_mm", "width_mm", "height_mm")]
        assert dims == sorted(dims, reverse=True) and dims[2] > 0
    panel = rows[0]
    assert float(panel["length_mm"]) >= 50 and float(panel["height_mm"]) >= 6.25
    assert {int(r["pile"]) for r in rows} == {1}  # piles counted from 1


def test_totals_follow_the_density(strip):
    fig = material_figures(strip, 20.0)
    vol = sum(p.volume_mm3 for p in part_figures(strip))
    assert fig["volume_cm3"] == pytest.approx(vol / 1000, abs=0.05)
    assert fig["mass_g"] == pytest.approx(vol * 1.24 / 1000, abs=0.05)
    assert fig["filament_m"] == pytest.approx(vol / (math.pi * 1.75 ** 2 / 4) / 1000, abs=0.05)
    assert fig["print_hours"] == pytest.approx(vol / 5.1 / 3600, abs=0.05)
    assert "mm^3/s" in fig["print_time_estimate"]
    heavy = build_assembly(strip.stacking, load_template("fdm-pla", ["material.density=2.48"]))
    # against the exact mass: both figures are rounded to 0.1 g
    assert material_figures(heavy, 20.0)["mass_g"] == pytest.approx(vol * 2.48 / 1000, abs=0.05)


def test_powder_bed_time_goes_by_height():
    asm = build_assembly(strip_stacking(3, "valley"), load_template("sls-nylon"))
    fig = material_figures(asm, 24.0)
    assert fig["filament_m"] is None and fig["print_hours"] == pytest.approx(24.0 / 12.0)
    assert "height" in fig["print_time_estimate"]


def test_material_fields_are_validated():
    for bad in ("material.density=0", "material.density=-1", "material.density=nan",
                "material.print_rate=-2", "density=100"):
        with pytest.raises(InputError, match="material"):
            load_template("fdm-pla", [bad])
    old = load_template("fdm-pla").fields
    no_material = {k: v for k, v in old.items() if k != "material"}
    assert template_from_fields(no_material).density == 1.24  # older run folders still load


def test_build_prints_and_records_the_material(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["build", "l-14", "--piles", "2", "--out", str(out), "--no-step",
                 "--no-report", "--no-motion"]) == 0
    text = capsys.readouterr().out
    assert "material: " in text and " g, " in text and " m of 1.75 mm filament" in text
    assert "h to print (body volume / 5.1 mm^3/s" in text
    mat = json.loads((out / "run.json").read_text())["material"]
    rows = list(csv.DictReader(open(out / "bom.csv")))
    assert mat["mass_g"] == pytest.approx(sum(float(r["mass_g"]) for r in rows), abs=0.5)
