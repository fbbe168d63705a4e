"""Fabrication templates: shipped files, --set overrides, refusals that name the field."""

from __future__ import annotations

import pytest

from fabkit.errors import InputError
from fabkit.fabrication.template import load_template, template_names


def test_shipped_templates_load_and_validate():
    names = template_names()
    assert {"fdm-pla", "sls-nylon"} <= set(names)
    for n in names:
        tpl = load_template(n)
        d = tpl.summary()
        assert d["knuckle_radius"] <= d["pitch"] / 2 - d["axial_clearance"] / 2 + 1e-9
        assert d["knuckle_radius"] < d["offset_e"]
        assert d["offset_e"] >= d["thickness"] + d["gap"] / 2


def test_corner_keepout_is_derived_and_the_hinge_fits_beside_it():
    for n in template_names():
        tpl = load_template(n)
        d = tpl.summary()
        assert d["corner_keepout"] == pytest.approx(
            d["offset_e"] + d["knuckle_radius"] + tpl.mid_gap)
        assert d["hinge_start"] >= d["corner_keepout"] - 1e-9
        assert d["hinge_end"] <= d["edge"] / 2 - tpl.mid_gap / 2 + 1e-9
        assert d["hinge_end"] - d["hinge_start"] == pytest.approx(d["hinge_length"])
    # the keep-out follows e and r_k: a wider pile gap moves the hinge away from the corner
    wide = load_template("fdm-pla", ["panel.pile_gap=14"])
    assert wide.corner_keepout == pytest.approx(load_template("fdm-pla").corner_keepout + 0.3)


def test_keepout_refusal_names_the_field_and_the_room():
    with pytest.raises(InputError) as exc:
        load_template("fdm-pla", ["hinge.knuckles=9"])
    msg = str(exc.value)
    assert "hinge.knuckle_length" in msg and "keep-out" in msg and "hinge.knuckles" in msg


def test_fdm_defaults_match_the_paper_print():
    tpl = load_template("fdm-pla")
    assert (tpl.edge, tpl.thickness, tpl.gap) == (50.0, 6.25, 0.3)
    assert 2 * tpl.pin_radius == 2.4 and tpl.radial_clearance == 0.3
    assert tpl.pile_gap == pytest.approx(2 * (6.25 + 0.45))


def test_set_overrides_dotted_and_bare():
    tpl = load_template("fdm-pla", ["hinge.pin_diameter=2.2", "radial_clearance=0.35",
                                    "panel.lightened=false"])
    assert tpl.pin_radius == 1.1 and tpl.radial_clearance == 0.35 and not tpl.lightened


@pytest.mark.parametrize("override, field", [
    (["hinge.pin_diameter=5"], "hinge.pin_diameter"),          # pin does not fit the thickness
    (["hinge.radial_clearance=0.1"], "hinge.radial_clearance"),  # below what FDM holds
    (["hinge.axial_clearance=0.05"], "hinge.axial_clearance"),
    (["hinge.wall=0.6"], "hinge.wall"),                       # thinner than two perimeters
    (["process.nozzle=0.6"], "hinge.wall"),                   # 0.8 wall < 2 x 0.6 nozzle
    (["panel.gap=0.1"], "panel.gap"),
    (["hinge.knuckles=4"], "hinge.knuckles"),
    (["hinge.knuckle_length=9"], "hinge.knuckle_length"),     # hinge longer than half an edge
    (["hinge.knuckles=9"], "hinge.knuckle_length"),           # nine do not fit between keep-outs
    (["panel.edge=30"], "hinge.knuckle_length"),              # no room between the keep-outs
    (["panel.pile_gap=10"], "panel.pile_gap"),                # e < t + g/2
    (["panel.edge=10", "panel.thickness=0.2"], "hinge.pin_diameter"),  # the paper's fish
    (["panel.edge=-1"], "panel.edge"),
])
def test_unbuildable_templates_are_refused_naming_the_field(override, field):
    with pytest.raises(InputError) as exc:
        load_template("fdm-pla", override)
    msg = str(exc.value)
    assert field in msg and "\n" not in msg


@pytest.mark.parametrize("override", [["nope=1"], ["hinge.nope=1"], ["gap"], ["panel.gap=x"],
                                      ["hinge.knuckles=3.5"]])
def test_bad_set_is_an_input_error(override):
    with pytest.raises(InputError):
        load_template("fdm-pla", override)


def test_unknown_template_lists_the_names():
    with pytest.raises(InputError, match="fdm-pla"):
        load_template("no-such-process")
