"""Small panels (issue 11.3): --panel scales the template's thickness and hinge down to the
process minimums, the corner keep-out down to what exact stackings need, hinges take the
middle of their edge when the half edge cannot hold them, and refusals name a panel size that
builds (its numbers included)."""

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
    # the exact-stacking corner keep-out keeps each hinge on its half edge at 20 mm
    assert tpl.corner_keepout == pytest.approx(tpl.exact_corner_keepout, abs=0.05)
    assert not tpl.centred and tpl.hinge_length <= tpl.hinge_room + 1e-9
    assert tpl.knuckle_length >= 0.8
    assert tpl.span_start(0) >= tpl.corner_keepout - 1e-9  # clear of the corner
    PartBuilder(tpl).label_layout(3)  # a 822-panel build's numbers still fit


def test_sls_nylon_at_15_mm_centres_its_hinges_between_exact_keepouts():
    tpl = _scaled("sls-nylon", 15)
    proc = tpl.fields["process"]
    assert tpl.get("hinge.pin_diameter") == proc["min_pin_diameter"]
    assert tpl.knuckle_radius - tpl.bore_radius >= proc["min_wall"] - 1e-9
    # hinges one pitch apart on one gap line keep g (the stacked check's gap) between them
    assert tpl.pitch - 2 * tpl.knuckle_radius >= tpl.gap + 0.1 - 1e-9
    assert tpl.corner_keepout == pytest.approx(tpl.exact_corner_keepout, abs=0.05)
    assert tpl.centred and tpl.hinge_length <= tpl.edge_room + 1e-9
    lo = tpl.span_start(0)
    assert lo == pytest.approx((15 - tpl.hinge_length) / 2) == tpl.span_start(1)
    assert lo >= tpl.corner_keepout - 1e-9
    PartBuilder(tpl).label_layout(3)


def test_exact_keepout_is_the_crossing_bound_and_a_smaller_one_is_refused():
    """K >= (2 r_k + mid_gap) / sqrt 2 - (e - t - g): perpendicular axes cross at most t + g
    from the mesh vertex, e from the panel corner (Template.exact_corner_keepout)."""
    import math

    tpl = _scaled("sls-nylon", 15)
    c = tpl.offset - tpl.thickness - tpl.gap
    bound = max(tpl.mid_gap, (2 * tpl.knuckle_radius + tpl.mid_gap) / math.sqrt(2) - c)
    assert tpl.exact_corner_keepout == pytest.approx(bound)
    over = edge_overrides("sls-nylon", [], 15)
    less = [o for o in over if not o.startswith("hinge.corner_keepout")]
    with pytest.raises(InputError, match="hinge.corner_keepout"):
        load_template("sls-nylon", [*less, f"hinge.corner_keepout={bound - 0.2:.2f}"])
    # the default (0) is the keep-out for any stacking, e + r_k + mid_gap
    plain = load_template("sls-nylon")
    assert plain.corner_keepout == pytest.approx(
        plain.offset + plain.knuckle_radius + plain.mid_gap)


@pytest.mark.parametrize("edge", [30, 33.5, 40, 48])
def test_panels_that_can_keep_hinges_on_half_edges_do(edge):
    """Shorter knuckles (at least two walls) keep the half-edge layout with the keep-out for
    any stacking; where they cannot, the exact-stacking keep-out keeps it (hinges of opposite
    piles on one gap line then never meet: the solver's slot rule); centred only below."""
    tpl = _scaled("fdm-pla", edge)
    assert not tpl.centred and tpl.knuckle_length >= 1.6
    assert tpl.hinge_length <= tpl.hinge_room + 1e-9
    assert tpl.corner_keepout == pytest.approx(tpl.offset + tpl.knuckle_radius + tpl.mid_gap)
    assert not _scaled("fdm-pla", 29.5).centred
    assert _scaled("fdm-pla", 16).centred


def test_template_sized_panels_are_not_scaled():
    assert edge_overrides("fdm-pla", [], 50) == ["panel.edge=50"]
    assert not load_template("fdm-pla").centred  # 50 mm: each hinge on its half edge


def test_fields_the_user_sets_are_kept():
    tpl = _scaled("fdm-pla", 24, ["panel.thickness=5", "hinge.pin_diameter=2.2"])
    assert tpl.thickness == 5 and tpl.get("hinge.pin_diameter") == 2.2
    with pytest.raises(InputError, match="hinge.knuckles=3"):  # the user's 9 are kept
        edge_overrides("fdm-pla", ["hinge.knuckles=9"], 16)


@pytest.mark.parametrize("name, edge, digits", [("fdm-pla", 11, None), ("sls-nylon", 12, None),
                                                 ("fdm-pla", 15, 2), ("fdm-pla", 16, 4)])
def test_refusal_names_a_panel_that_builds(name, edge, digits):
    with pytest.raises(InputError) as exc:
        edge_overrides(name, [], edge, digits)
    text = str(exc.value)
    least = smallest_edge(name, [], digits)
    assert f"--panel {least:g}" in text and least > edge
    tpl = load_template(name, edge_overrides(name, [], least, digits))  # the advice works
    if digits:
        PartBuilder(tpl).label_layout(digits)
    with pytest.raises(InputError):
        edge_overrides(name, [], least - 0.5, digits)  # and is the smallest in 0.5 mm steps


def test_cli_refuses_12_mm_sls_panels_and_writes_nothing(tmp_path):
    from fabkit.cli import main

    out = tmp_path / "o"
    assert main(["build", "mountain-34", "--panel", "12", "-t", "sls-nylon", "--out", str(out),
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


@pytest.mark.slow
@pytest.mark.parametrize("model, piles", [("mountain-34", 2), ("panel-81", 4)])
def test_sls_builds_with_15_mm_panels_and_every_check_holds(tmp_path, model, piles):
    """sls-nylon at 15 mm (issue 11.3's target): every check ok but the powder-bed printable
    finding (panels rest on powder, as at the template's 40 mm)."""
    from fabkit.cli import main

    out = tmp_path / "s15"
    assert main(["build", model, "--piles", str(piles), "--panel", "15", "-t", "sls-nylon",
                 "--no-step", "--no-report", "--no-motion", "--out", str(out), "--quiet"]) == 0
    entries = json.loads((out / "checks.json").read_text())["checks"]
    status = {c["name"]: c["status"] for c in entries}
    for name in ("solids", "stacked", "hinge clearance", "folded", "shape"):
        assert status[name] == "ok", (name, status)
    assert status["printable"] in ("ok", "finding")
    assert json.loads((out / "template.json").read_text())["panel"]["edge"] == 15


@pytest.mark.parametrize("name, edge", [("fdm-pla", 20), ("sls-nylon", 15)])
def test_set_panel_edge_refusal_gives_advice_that_builds(name, edge, tmp_path, capsys):
    """--set panel.edge=S (no scaling) is refused; both pieces of its advice build: the
    unscaled template at the panel it names, and --panel S (scaled)."""
    import re

    from fabkit.cli import main

    out = tmp_path / "o"
    code = main(["build", "mountain-34", "-t", name, "--set", f"panel.edge={edge}", "--out",
                 str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and not out.exists() and len(err.splitlines()) == 1
    assert f"--panel {edge:g} instead of --set panel.edge={edge:g}" in err
    least = float(re.search(r"use panels of at least ([0-9.]+) mm \(panel.edge\)", err).group(1))
    load_template(name, [f"panel.edge={least:g}"])
    load_template(name, edge_overrides(name, [], edge))
