"""The printable check: floating regions of the stacked state are found (issue 9.5, 13.5)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.checks.printable import check_printable, find_islands
from fabkit.fabrication import csg
from fabkit.fabrication.assembly import Body, build_assembly
from fabkit.fabrication.template import load_template


def box(lo, hi):
    """A manifold box [lo, hi] (parts are described with fabkit.fabrication.csg)."""
    return csg.to_manifold(csg.box(lo, hi))


def _shift(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def bodies_at(template: str, placed: list[tuple[object, np.ndarray]], parts: dict | None = None,
              overrides: list[str] | None = None):
    """An assembly of the given (part key, placement) bodies, all carried by one panel.
    ``parts`` adds hand-made parts under their keys. Plain slabs: no labels (tests/test_labels
    checks the numbers' printability)."""
    tpl = load_template(template, ["panel.lightened=false", "label.enabled=false",
                                   *(overrides or [])])
    asm = build_assembly(strip_stacking(1), tpl)
    kind = asm.bodies[0].part
    for key, m in (parts or {}).items():
        asm.builder._meshes[key] = m  # a hand-made part, cached like a panel kind
    asm.bodies = [Body(f"panel-{i:04d}", "panel", i, 0, local, kind if key is None else key)
                  for i, (key, local) in enumerate(placed)]
    return asm


def test_a_clean_stack_of_plain_slabs_passes():
    tpl = load_template("fdm-pla")
    asm = bodies_at("fdm-pla", [(None, _shift(z=k * tpl.pitch)) for k in range(4)])
    r = check_printable(asm)
    assert r.ok, r.line()
    assert r.measured["islands"] == 0 and r.measured["layer_height_mm"] == 0.2


def test_a_slab_floating_above_the_bed_is_found():
    asm = bodies_at("fdm-pla", [(None, _shift()), (None, _shift(x=80.0, z=10.0))])
    r = check_printable(asm)
    assert not r.ok and r.fails
    assert r.measured["islands"] == 1 and r.measured["island_bodies"] == 1
    assert r.measured["islands_by_feature"] == {"panel": 1}
    assert r.measured["island_area_max_mm2"] == pytest.approx(50 * 50, rel=1e-6)
    assert r.measured["air_max_mm"] == pytest.approx(10.0, abs=0.2)
    assert "panel-0001" in r.worst[0]


def test_three_empty_layers_do_not_support_two_do():
    tpl = load_template("fdm-pla")
    t = tpl.thickness
    ok = bodies_at("fdm-pla", [(None, _shift()), (None, _shift(z=t + 0.3))])
    assert check_printable(ok).ok
    gap = bodies_at("fdm-pla", [(None, _shift()), (None, _shift(z=t + 0.75))])
    r = check_printable(gap)
    assert not r.ok and r.measured["islands"] == 1
    assert 0.5 <= r.measured["air_max_mm"] <= 0.8


@pytest.mark.parametrize("gap,ok", [(0.1, True), (1.0, False)])
def test_a_region_within_45_degrees_of_its_own_layer_below_rests_on_it(gap, ok):
    """A body of two boxes: one on the bed, one starting 2 mm up beside it, ``gap`` away."""
    part = box((0, 0, 0), (10, 10, 5)) + box((10 + gap, 0, 2), (14, 10, 5))
    asm = bodies_at("fdm-pla", [(("step",), _shift())], parts={("step",): part})
    islands, _ = find_islands(asm)
    assert (not islands) is ok
    if not ok:
        assert islands[0].air_mm == pytest.approx(2.0, abs=0.2)


def test_powder_bed_reports_islands_as_a_finding():
    asm = bodies_at("sls-nylon", [(None, _shift()), (None, _shift(x=80.0, z=10.0))])
    r = check_printable(asm)
    assert not r.ok and not r.fails
    assert r.measured["islands"] == 1 and r.measured["layer_height_mm"] == 0.1


def test_a_bad_layer_height_is_refused():
    from fabkit.errors import InputError

    asm = bodies_at("fdm-pla", [(None, _shift())])
    asm.template.fields["process"]["layer_height"] = 0
    with pytest.raises(InputError, match="layer_height"):
        check_printable(asm)


def test_islands_are_listed_with_body_area_and_air():
    asm = bodies_at("fdm-pla", [(None, _shift()), (None, _shift(x=80.0, z=10.0))])
    (island,) = check_printable(asm).measured["island_list"]["most_air_first"]
    assert island["body"] == "panel-0001" and island["feature"] == "panel"
    assert island["air_mm"] == pytest.approx(10.0, abs=0.2) and island["area_mm2"] > 2000


def _islands(asm, bracketing: bool):
    """find_islands with numbered panels sliced from their kinds (bracketing) or each on its
    own (PartBuilder.brackets_pay forced off)."""
    if not bracketing:
        asm.builder.brackets_pay = lambda keys: False
    try:
        islands, work = find_islands(asm)
    finally:
        asm.builder.__dict__.pop("brackets_pay", None)
    return [(s.body, s.layer, round(s.area_mm2, 6), s.air_mm, s.feature) for s in islands], work


def test_numbered_panels_sliced_from_their_kind_find_the_same_islands():
    """Eight numbered panels in one pile (few kinds): only the layers the numbers reach are
    sliced on each panel. Tampered so that the even panels' numbers (and pads) sit by the rim,
    over the pocket of the panel below, the glyph counters that face down float: found alike
    with and without the kinds' slices."""
    from fabkit.fabrication.parts import Label, PartBuilder

    class RimNumbers(PartBuilder):
        def label_nodes(self, label):
            if int(label.text) % 2:
                return super().label_nodes(label)
            pad, glyphs = super().label_nodes(Label("8", 1))
            down = np.eye(4)
            down[1, 3] = -15.0
            return csg.moved(pad, down), csg.moved(glyphs, down)

    tpl = load_template("fdm-pla", ["label.height=6"])
    st = strip_stacking(8, "valley")
    for builder in (None, RimNumbers(tpl)):
        asm = build_assembly(st, tpl, builder=builder)
        shared, work = _islands(asm, bracketing=True)
        own, work_own = _islands(asm, bracketing=False)
        assert shared == own
        assert work["sliced"] < work_own["sliced"]
        assert {k: v for k, v in work.items() if k != "sliced"} == \
            {k: v for k, v in work_own.items() if k != "sliced"}
        if builder is not None:
            assert {asm.bodies[b].name for b, *_ in shared} & {"panel-0002", "panel-0004",
                                                               "panel-0006"}
        else:
            assert not [s for s in shared if s[4] == "panel"]
