"""Small panels (issue 11.3): --panel scales the template's thickness and hinge down to the
process minimums, hinges take the middle of their edge when the half edge cannot hold them,
and refusals name a panel size that builds."""

from __future__ import annotations

import json

import pytest

from fabkit.errors import InputError
from fabkit.fabrication.parts import PartBuilder
from fabkit.fabrication.template import load_template
from fabkit.printers import edge_overrides, smallest_edge


def _scaled(name: str, edge: float, overrides=()):
    return load_template(name, edge_overrides(name, list(overrides), edge))


def test_fdm_pla_at_20_mm_is_scaled_to_the_process_minimums():
    tpl = _scaled("fdm-pla", 20)
    proc = tpl.fields["process"]
    assert tpl.edge == 20
    assert tpl.get("hinge.pin_diameter") == proc["min_pin_diameter"]  # 2.0, not below
    assert tpl.radial_clearance == 0.3 and tpl.axial_clearance == 0.3  # clearances kept
    assert tpl.knuckle_radius - tpl.bore_radius >= proc["min_wall"] - 1e-9
    assert tpl.thickness < 6.25 and tpl.get("panel.frame_width") >= 0.8
    assert tpl.centred and tpl.hinge_length <= tpl.edge_room + 1e-9
    assert tpl.knuckle_length >= 0.8
    lo = tpl.span_start(0)
    assert lo == pytest.approx((20 - tpl.hinge_length) / 2) == tpl.span_start(1)
    assert lo >= tpl.corner_keepout - 1e-9  # clear of both corners
    PartBuilder(tpl).label_layout(4)  # an 800-panel build's numbers still fit


@pytest.mark.parametrize("edge", [30, 33.5, 40, 48])
def test_panels_that_can_keep_hinges_on_half_edges_do(edge):
    """Shorter knuckles (at least two walls) keep the half-edge layout, where hinges of
    opposite piles on one gap line never meet (the solver's slot rule); centred only below."""
    tpl = _scaled("fdm-pla", edge)
    assert not tpl.centred and tpl.knuckle_length >= 1.6
    assert tpl.hinge_length <= tpl.hinge_room + 1e-9
    assert _scaled("fdm-pla", 29.5).centred


def test_template_sized_panels_are_not_scaled():
    assert edge_overrides("fdm-pla", [], 50) == ["panel.edge=50"]
    assert not load_template("fdm-pla").centred  # 50 mm: each hinge on its half edge


def test_fields_the_user_sets_are_kept():
    tpl = _scaled("fdm-pla", 24, ["panel.thickness=5", "hinge.pin_diameter=2.2"])
    assert tpl.thickness == 5 and tpl.get("hinge.pin_diameter") == 2.2
    with pytest.raises(InputError, match="hinge.knuckles=3"):  # the user's 9 are kept
        edge_overrides("fdm-pla", ["hinge.knuckles=9"], 20)


@pytest.mark.parametrize("name, edge", [("fdm-pla", 18), ("sls-nylon", 15)])
def test_refusal_names_a_panel_that_builds(name, edge):
    with pytest.raises(InputError) as exc:
        edge_overrides(name, [], edge)
    text = str(exc.value)
    least = smallest_edge(name, [])
    assert f"--panel {least:g}" in text and least > edge
    _scaled(name, least)  # the advice works
    with pytest.raises(InputError):
        edge_overrides(name, [], least - 0.5)  # and is the smallest in 0.5 mm steps


def test_cli_refuses_15_mm_sls_panels_and_writes_nothing(tmp_path):
    from fabkit.cli import main

    out = tmp_path / "o"
    assert main(["build", "mountain-34", "--panel", "15", "-t", "sls-nylon", "--out", str(out),
                 "--quiet"]) == 2
    assert not out.exists()


@pytest.mark.slow
def test_mountain34_builds_with_20_mm_panels_and_every_check_holds(tmp_path):
    """The issue's build: fabkit build mountain-34 --piles 2 --panel 20 (FDM, 0.4 mm nozzle)."""
    from fabkit.cli import main

    out = tmp_path / "p20"
    assert main(["build", "mountain-34", "--piles", "2", "--panel", "20", "--no-step",
                 "--no-report", "--out", str(out), "--quiet"]) == 0
    checks = json.loads((out / "checks.json").read_text())
    entries = checks["checks"] if isinstance(checks, dict) and "checks" in checks else checks
    status = {c["name"]: c["status"] for c in entries}
    assert "failed" not in status.values(), status
    for name in ("solids", "stacked", "hinge clearance", "folded", "shape", "unfold"):
        assert status[name] == "ok", (name, status)
    tpl = json.loads((out / "template.json").read_text())
    assert tpl["panel"]["edge"] == 20 and tpl["hinge"]["pin_diameter"] == 2
    run = json.loads((out / "run.json").read_text())
    assert run["scale"]["panel_edge_mm"] == 20
