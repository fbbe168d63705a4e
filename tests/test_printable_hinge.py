"""The FDM hinge prints without floating caps or knuckles where its geometry allows (issue 9.5):
capless pin in a blind bore, knuckles cut flat at their tab, cradles under the inner knuckles
of hinges that turn at most 180 degrees; what remains is measured."""

from __future__ import annotations

import collections

import numpy as np
import pytest
from helpers import strip_stacking

import fabkit.fabrication.assembly as assembly_mod
from fabkit.checks.printable import find_islands
from fabkit.checks.solids import check_folded, check_hinges, check_stacked
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.surface.voxels import surface_from_voxels

MOUNTAIN = [(x, y, 0) for x in range(3) for y in range(3)] + [(1, 1, 1)]


def _sweep(ax) -> int:
    return round(abs(np.degrees(ax.folded_angle - ax.stacked_angle)))


@pytest.fixture(scope="module")
def mountain():
    return hamiltonian_stacking(surface_from_voxels(np.array(MOUNTAIN), "mountain-34"))


def test_only_the_inner_knuckles_of_hinges_turning_270_degrees_float(mountain):
    """mountain-34 in one pile: 165 floating regions before this design (99 knuckles, 66 pin
    caps); now one per hinge that turns 270 degrees into the 3D state (its inner hook sweeps
    the half-plane under the axis, so nothing can stand there), and nothing else."""
    asm = build_assembly(mountain, load_template("fdm-pla"))
    islands, _ = find_islands(asm)
    sweeps = collections.Counter(_sweep(ax) for ax in asm.axes)
    assert sweeps[270] > 0 and sweeps[180] > 0 and sweeps[90] > 0
    assert len(islands) == sweeps[270]
    assert {s.feature for s in islands} == {"knuckle"}
    assert not any(b.kind == "pin" for b in (asm.bodies[s.body] for s in islands))
    # every island is an inner knuckle of a hinge that turns 270 degrees
    turning = {q for ax in asm.axes if _sweep(ax) == 270 for q in (ax.parent, ax.child)}
    assert {s.body for s in islands} <= turning
    assert check_stacked(asm).ok and check_hinges(asm).ok and check_folded(asm).ok


def test_without_cradles_every_inner_knuckle_floats(mountain):
    asm = build_assembly(mountain, load_template("fdm-pla", ["hinge.cradles=false"]))
    islands, _ = find_islands(asm)
    assert len(islands) == len(asm.axes)  # one inner knuckle per hinge (3 knuckles)


def _pair_overlap(asm, steps: int = 24) -> float:
    """Largest overlap volume of the two bodies of a two-panel assembly while its hinge turns
    from the stacked state to the 3D state."""
    worst = 0.0
    for t in np.linspace(0.0, 1.0, steps + 1):
        a, b = asm.world(float(t))[:2]
        worst = max(worst, (a ^ b).volume())
    return worst


def test_a_cradle_stays_clear_of_a_hinge_turning_180_degrees():
    asm = build_assembly(strip_stacking(2, "valley"), load_template("fdm-pla"))
    assert _sweep(asm.axes[0]) == 180
    assert sum(s.cradle for k in asm.panel_kinds for s in k if s) == 1
    assert _pair_overlap(asm) < 1e-6


def test_a_cradle_under_a_hinge_turning_270_degrees_would_be_hit(monkeypatch):
    """Why hinges that turn 270 degrees get no cradle: forced, the inner hook runs into it."""
    from test_exact_axes import FOLDS, box_stacking

    st = box_stacking(FOLDS["all-valley"])
    tpl = load_template("fdm-pla")
    first = build_assembly(st, tpl)
    assert _sweep(first.axes[0]) == 270
    monkeypatch.setattr(assembly_mod, "_cradle_hinges",
                        lambda axes, poses, tpl: set(range(len(axes))))
    forced = build_assembly(st, tpl)
    parent, child = forced.axes[0].parent, forced.axes[0].child
    worst = 0.0
    for t in np.linspace(0.0, 1.0, 25):
        w = forced.world(float(t))
        worst = max(worst, (w[parent] ^ w[child]).volume())
    assert worst > 1.0


def test_the_coupon_prints_without_islands():
    """The clearance coupon carries the same hinge: nothing of it starts in mid-air."""
    from fabkit.checks.printable import find_islands as islands_of
    from fabkit.fabrication.assembly import Body
    from fabkit.fabrication.coupon import build_coupon, clearances

    tpl = load_template("fdm-pla")
    bodies = build_coupon(tpl, clearances(tpl, count=3))
    asm = build_assembly(strip_stacking(1), tpl)
    for b in bodies:
        asm.builder._meshes[b.name] = b.solid  # the coupon's bodies as hand-made parts
    asm.bodies = [Body(b.name, "panel", i, 0, np.eye(4), b.name) for i, b in enumerate(bodies)]
    found, _ = islands_of(asm)
    assert found == []
    pins = [b for b in bodies if b.name.startswith("pin-")]
    strip = next(b for b in bodies if b.name == "strip")
    for pin, c in zip(pins, clearances(tpl, count=3), strict=True):
        assert pin.solid.min_gap(strip.solid, 2.0) == pytest.approx(c, abs=0.01)
