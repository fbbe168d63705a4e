"""Pair measures (checks/collide.py): numbered panels measured on their bounds (bracketing)
give what the panels themselves give, and a pair the bounds cannot settle is measured itself."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.checks.collide import VOLUME_TOL, PairMeter, candidate_pairs, world_aabbs
from fabkit.checks.solids import check_stacked, local_boxes
from fabkit.fabrication import csg
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.parts import Label
from fabkit.fabrication.template import load_template


@pytest.fixture(scope="module")
def pile():
    """Eight numbered panels in one pile: few kinds, so the bounds pay (brackets_pay)."""
    asm = build_assembly(strip_stacking(8, "valley"), load_template("fdm-pla"))
    assert asm.builder.brackets_pay([b.part for b in asm.bodies])
    return asm


def _measures(asm, tr, search, bracket):
    pb = asm.builder
    pairs = candidate_pairs(world_aabbs(local_boxes(asm), tr), search / 2)
    meter = PairMeter(pb.part, search=search, touch=1e-4,
                      bracket=pb.bracket if bracket else None)
    got = [meter.measure(asm.bodies[i].part, asm.bodies[j].part, tr[i], tr[j])
           for i, j in pairs.tolist()]
    return np.array([(m.gap, m.overlap) for m in got]), meter


@pytest.mark.parametrize("t", [0.0, 1.0])
def test_bracketed_measures_are_the_numbered_panels_own(pile, t):
    tr = pile.transforms(t)
    search = 0.6 if t == 0 else 0.05
    plain, _ = _measures(pile, tr, search, bracket=False)
    bounded, meter = _measures(pile, tr, search, bracket=True)
    assert len(plain) and meter.bracketed == len(plain) and meter.unbracketed == 0
    np.testing.assert_allclose(bounded, plain, rtol=0, atol=1e-9)
    # the bounds are shared by the kind: fewer distinct configurations than numbered pairs
    assert meter.evaluated < 2 * len(plain)


def _probe(pile, where: str):
    """A 0.2 mm cube inside panel 0's label region: in the middle of its "0" (material: the
    label pad) or in the groove of its top bar (air)."""
    pb = pile.builder
    key = pile.bodies[0].part
    assert key[4] == Label("0", 1)
    lay = pb.label_layout(1)
    x = lay.origin[0] + lay.width / 2
    y = lay.origin[1] + (lay.height / 2 if where == "counter" else lay.height - lay.stroke / 2)
    return csg.to_manifold(csg.box((x - 0.1, y - 0.1, 0.2), (x + 0.1, y + 0.1, 0.4))), key


@pytest.mark.parametrize("where", ["counter", "groove"])
def test_a_body_in_the_label_region_is_measured_on_the_panel_itself(pile, where):
    """The bounds disagree there (the kind is solid, the carved bound empty): the pair must be
    measured on the numbered panel. In the glyph's counter the probe overlaps the panel (the
    check must see it), in the groove it does not."""
    probe, key = _probe(pile, where)
    parts = {"probe": probe}
    pb = pile.builder

    def part(k):
        return parts[k] if k == "probe" else pb.part(k)

    eye = np.eye(4)
    meter = PairMeter(part, search=0.6, touch=1e-4, bracket=pb.bracket)
    got = meter.measure(key, "probe", eye, eye)
    assert meter.unbracketed == 1 and meter.bracketed == 0
    own = PairMeter(part, search=0.6, touch=1e-4).measure(key, "probe", eye, eye)
    assert (got.gap, got.overlap) == (own.gap, own.overlap)
    if where == "counter":
        assert got.overlap > VOLUME_TOL and got.gap == 0.0
    else:
        assert got.overlap <= VOLUME_TOL and got.gap > 0.0


def test_a_numbered_panel_moved_into_its_neighbour_still_fails(pile):
    asm = build_assembly(strip_stacking(8, "valley"), load_template("fdm-pla"))
    asm.frames[3, 2, 3] -= asm.template.gap + 0.5  # into panel 2 below it
    r = check_stacked(asm)
    assert not r.ok and r.measured["overlapping"] >= 1
    assert r.measured["bracketed"] > 0  # settled on the bounds: they agree on the overlap
    assert any("panel-0003" in w for w in r.worst)


def test_bounds_of_numbered_panels_are_their_own(pile):
    pb = pile.builder
    for b in pile.bodies:
        np.testing.assert_array_equal(pb.bounds(b.part),
                                      np.array(pb.part(b.part).bounding_box()))


def test_numbered_panels_evaluated_by_workers_are_the_same(monkeypatch):
    """PartBuilder.evaluate: the numbered panels' meshes and solids do not depend on the
    number of worker processes, and the meshes are those of the panels' own evaluation."""
    from fabkit.export.meshes import part_mesh
    from fabkit.fabrication import parts

    monkeypatch.setattr(parts, "PARALLEL_PANELS", 1)
    got = []
    for workers in (1, 2):
        asm = build_assembly(strip_stacking(8, "valley"), load_template("fdm-pla"))
        keys = [b.part for b in asm.bodies]
        asm.builder.evaluate(keys, workers)
        got.append([(asm.builder.mesh_arrays(k), asm.builder.part(k).volume()) for k in keys])
    direct = build_assembly(strip_stacking(8, "valley"), load_template("fdm-pla")).builder
    for ((v1, t1), vol1), ((v2, t2), vol2), k in zip(*got, keys, strict=True):
        np.testing.assert_array_equal(v1, v2)
        np.testing.assert_array_equal(t1, t2)
        assert vol1 == vol2
        dv, dt = part_mesh(direct.part(k))
        np.testing.assert_array_equal(v1, dv)
        np.testing.assert_array_equal(t1, dt)


@pytest.fixture(scope="module")
def socketed():
    """A 17 mm fdm-pla builder (lightened, socket bosses, halves) and numbered panel kinds
    that differ only by their socket's half (side 0) and number."""
    from fabkit.fabrication.parts import PartBuilder, Socket
    from fabkit.printers import with_edge

    pb = PartBuilder(with_edge("fdm-pla", [], 17.0, 3))
    keys = [(Socket(h), None, None, None, Label(text, 3, 0))
            for h, text in ((None, "7"), (0, "888"), (1, "100"))]
    return pb, keys


def test_coarse_bounds_hold_every_socket_half(socketed):
    """PartBuilder.coarse_bracket: inner <= part <= outer as point sets for every half, and
    the kinds that differ only by halves and numbers share the bounds (issue 11.7)."""
    pb, keys = socketed
    bounds = {pb.coarse_bracket(k) for k in keys}
    assert len(bounds) == 1
    outer, inner = (pb.part(b) for b in bounds.pop())
    for k in keys:
        part = pb.part(k)
        assert (part - outer).volume() < 1e-9 and (inner - part).volume() < 1e-9, k
        assert outer.volume() - part.volume() > 1.0 and part.volume() - inner.volume() > 1.0
    assert pb.coarse_bracket(keys[0][:4]) is None  # no number: no bounds
    assert len({pb.bracket(k)[0] for k in keys}) == 3  # the bracket differs by half


def test_a_socket_half_adds_no_configuration_but_an_overlap_near_a_socket_is_found(socketed):
    """Stacked under one numbered panel, the three kinds are measured on the coarse bounds once
    (two configurations for all three pairs; the bracket alone: two per half). A probe
    straddling the socket's wall overlaps the outer bound more than the bored inner one: the
    bounds disagree, the pair falls back to the bracket (the real socket) and its overlap is
    the panel's own."""
    pb, keys = socketed
    above = (None, None, None, None, Label("5", 3, 0))
    up = np.eye(4)
    up[2, 3] = pb.t + pb.g
    eye = np.eye(4)
    own = PairMeter(pb.part, search=0.6, touch=1e-4)
    for coarse, configurations in ((pb.coarse_bracket, 2), (None, 6)):
        meter = PairMeter(pb.part, search=0.6, touch=1e-4, bracket=pb.bracket, coarse=coarse)
        for k in keys:
            got = meter.measure(k, above, eye, up)
            mine = own.measure(k, above, eye, up)
            assert (got.gap, got.overlap) == pytest.approx((mine.gap, mine.overlap), abs=1e-9)
            assert got.gap == pytest.approx(pb.g, abs=1e-6)
        assert meter.evaluated == configurations and meter.unbracketed == 0
        assert meter.coarse == (3 if coarse else 0)
    _, _, ins, peg, _, c = pb.closure_sizes()
    y1 = ins - peg / 2 - c  # the slot's near side (local y of side 0)
    for k in keys:
        lo, hi = pb.socket_box(half=k[0].half)
        x = (lo[0] + hi[0]) / 2  # side 0: lambda is local x
        probe = csg.to_manifold(csg.box((x - 0.5, y1 - 0.3, 0.2), (x + 0.5, y1 + 0.3, 0.4)))

        def part(k, probe=probe):
            return probe if k == "probe" else pb.part(k)

        meter = PairMeter(part, search=0.6, touch=1e-4, bracket=pb.bracket,
                          coarse=pb.coarse_bracket)
        got = meter.measure(k, "probe", eye, eye)
        mine = PairMeter(part, search=0.6, touch=1e-4).measure(k, "probe", eye, eye)
        assert got.overlap == pytest.approx(mine.overlap, abs=1e-9) and got.overlap > VOLUME_TOL
        assert got.overlap < probe.volume() - 0.01  # the real socket took part of it
        assert meter.coarse == 0 and meter.bracketed == 1
