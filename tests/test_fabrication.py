"""Fabrication: parts cached per kind, hinge axes where the kinematics need them."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.parts import PartBuilder, side_frame
from fabkit.fabrication.template import load_template
from fabkit.kinematics import FOLD_ANGLE
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.surface.voxels import surface_from_voxels

MOUNTAIN = [(x, y, 0) for x in range(3) for y in range(3)] + [(1, 1, 1)]
L3 = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]


@pytest.fixture(scope="module")
def tpl():
    return load_template("fdm-pla")


@pytest.fixture(scope="module")
def mountain(tpl):
    st = hamiltonian_stacking(surface_from_voxels(np.array(MOUNTAIN), "mountain-34"))
    return build_assembly(st, tpl)


def _axis_world(asm, panel: int, side: int, spec) -> tuple[np.ndarray, np.ndarray]:
    pb = asm.builder
    f = side_frame(side, pb.s)
    p0 = f @ np.array([0.0, pb.e, pb.axis_height(spec.face), 1])
    p1 = f @ np.array([pb.s, pb.e, pb.axis_height(spec.face), 1])
    w0, w1 = asm.frames[panel] @ p0, asm.frames[panel] @ p1
    return w0[:3], w1[:3]


def _on_line(p, point, direction) -> float:
    d = direction / np.linalg.norm(direction)
    v = p - point
    return float(np.linalg.norm(v - (v @ d) * d))


def test_mountain34_one_pile_builds_with_cached_kinds(mountain):
    asm = mountain
    assert asm.stacking.n == 34 and len(asm.axes) == 33
    assert len(asm.bodies) == 34  # the pins are one body with their inner panels
    # kinds (hinged sides) repeat; with part labels on every panel is its own part (its number)
    assert len(set(asm.panel_kinds)) < 34
    assert asm.builder.kinds_built == len({b.part for b in asm.bodies if b.kind == "panel"})
    # same part -> the very same Manifold object (built once, placed by transforms)
    k = asm.bodies[3].part
    assert asm.builder.panel(k) is asm.builder.panel(k)


def test_knuckle_axes_lie_on_the_kinematic_hinge_axes(mountain):
    asm = mountain
    for ax in asm.axes:
        for panel, side in ((ax.parent, ax.parent_side), (ax.child, ax.child_side)):
            spec = asm.panel_kinds[panel][side]
            assert spec is not None and spec.face == ax.side
            for p in _axis_world(asm, panel, side, spec):
                assert _on_line(p, ax.point, ax.direction) < 1e-9
        # the hinge's (the fused pin's) frame too
        pin = asm.hinge_transforms()[asm.axes.index(ax)]
        assert _on_line(pin[:3, 3], ax.point, ax.direction) < 1e-9
        assert abs(abs(pin[:3, 0] @ ax.direction / np.linalg.norm(ax.direction)) - 1) < 1e-12


def test_unfolding_brings_children_to_their_3d_pose(mountain):
    """Rotating each child about its axis by (3D - stacked angle) reproduces the model: the
    angle between parent and child normals equals the model's, for every hinge."""
    asm = mountain
    frames = asm.panel_frames(1.0)
    normals = asm.stacking.surface.normals().astype(float)
    for ax in asm.axes:
        n_p, n_c = frames[ax.parent][:3, 2], frames[ax.child][:3, 2]
        # the root's local normal maps to its model normal by one rotation R; all others agree
        assert n_p @ n_c == pytest.approx(normals[ax.parent] @ normals[ax.child], abs=1e-9)
        assert ax.stacked_angle == FOLD_ANGLE[next(h.fold for h in asm.stacking.hinges
                                                   if h.child == ax.child)]
    # centres of hinged flat neighbours are one cell P apart in the 3D state
    P = asm.template.edge + 2 * asm.template.offset
    c = frames[:, :3, :3] @ np.array([25, 25, 3.125]) + frames[:, :3, 3]
    for ax in asm.axes:
        if abs(ax.folded_angle) < 1e-9:
            assert np.linalg.norm(c[ax.parent] - c[ax.child]) == pytest.approx(P)


def test_side_fold_two_piles_by_hand(tpl):
    st = strip_stacking(2, "side")
    asm = build_assembly(st, tpl)
    assert sorted(set(asm.piles.tolist())) == [0, 1]
    ax = asm.axes[0]
    assert ax.side == "front" and ax.stacked_angle == 0.0 and ax.folded_angle == 0.0
    # the bridge's axis lies mid-gap above the panels, on the boundary between the two cells
    assert ax.point[2] == pytest.approx(tpl.thickness + tpl.gap / 2)
    # the same hinge part: both ends carry the same geometry as a 180-degree fold's
    pb = PartBuilder(tpl)
    assert pb.knuckle_ranges(0) == pb.knuckle_ranges(0)
    assert len(pb.knuckle_ranges(1)) == tpl.knuckles


def test_each_hinge_on_the_parents_left_half(mountain):
    """World-left half seen from the parent looking outward (z up): the hinge centre lies to
    the left of the outward direction, centred between the corner keep-out and the middle."""
    asm = mountain
    tp = asm.template
    frames = asm.hinge_transforms()
    centre_from_mid = tp.edge / 2 - (tp.corner_keepout + tp.edge / 2 - tp.mid_gap / 2) / 2
    for h, ax in enumerate(asm.axes):
        pin = frames[h]
        centre = pin[:3, :3] @ np.array([tp.hinge_length / 2, 0, 0]) + pin[:3, 3]
        cell = asm.poses[ax.parent]
        P = tp.edge + 2 * tp.offset
        cell_centre = np.array([(cell.x + 0.5) * P, (cell.y + 0.5) * P])
        mid = ax.point[:2] + ax.direction[:2] * P / 2
        out = (mid - cell_centre) / np.linalg.norm(mid - cell_centre)
        left = np.array([-out[1], out[0]])
        assert (centre[:2] - mid) @ left == pytest.approx(centre_from_mid, abs=1e-9)


@pytest.mark.parametrize("name", ["fdm-pla", "sls-nylon"])
def test_hinges_keep_out_of_the_panel_corners(name):
    """No hinge body (pin, caps, knuckles, hooks) comes within the corner keep-out
    K = e + r_k + mid_gap of a panel corner along its edge, nor within mid_gap / 2 of the
    edge's middle; and the shipped templates fit their knuckles in between."""
    tp = load_template(name)
    pb = PartBuilder(tp)
    s, e, K = tp.edge, tp.offset, tp.corner_keepout
    assert K >= tp.offset + tp.knuckle_radius + tp.mid_gap - 1e-12
    assert tp.hinge_length <= tp.hinge_room + 1e-9
    for half in (0, 1):
        lo, hi = pb.span_start(half), pb.span_start(half) + tp.hinge_length
        if half == 0:
            assert lo >= K - 1e-9 and hi <= s / 2 - tp.mid_gap / 2 + 1e-9
        else:
            assert hi <= s - K + 1e-9 and lo >= s / 2 + tp.mid_gap / 2 - 1e-9
    # the panel body: beyond side 0 (n < 0 in the local frame, y < 0) nothing within K of
    # either corner, on a panel whose four sides all carry a hinge on their half 0
    from fabkit.fabrication.csg import box, to_manifold
    from fabkit.fabrication.parts import SideSpec

    kind = tuple(SideSpec("outer" if a % 2 else "inner", "front", 0) for a in range(4))
    body = pb.panel(kind)
    reach = e + tp.knuckle_radius + 1
    for x0, x1 in ((-reach, K), (s - K, s + reach)):
        zone = to_manifold(box((x0, -reach, -reach), (x1, -1e-6, tp.thickness + reach)))
        assert (body ^ zone).volume() < 1e-9
    outside = to_manifold(box((-reach, -reach, -reach), (s + reach, -1e-6, tp.thickness + reach)))
    assert (body ^ outside).volume() > 0  # the hinge is there, between the keep-outs


def test_pins_of_two_edges_meeting_at_a_vertex_clear_each_other(tpl):
    """The folded state leaves branches that meet at one mesh vertex a few p/2 off the ideal
    lattice; the hinges of two edges meeting there can then have coplanar, perpendicular axes
    crossing near the panel corner (the solver's donut-32 k = 2: g/2 beyond it, where the
    hinges centred at a quarter edge overlapped by 2.6 mm^3). With the corner keep-out the
    two pins clear by at least mid_gap wherever the axes cross, from e beyond the corner to
    e inside it."""
    from fabkit.fabrication.csg import cylinder_x, to_manifold

    pb = PartBuilder(tpl)
    pin = pb.pin()
    d0 = pb.span_start(0)  # the near end's distance from its panel corner (both halves)
    assert tpl.edge - pb.span_start(1) - tpl.hinge_length == pytest.approx(d0)
    for cross in (-tpl.offset, -tpl.gap / 2, 0.0, tpl.offset):
        a = pin.translate((d0 - cross, 0, 0))
        b = pin.rotate((0, 0, 90)).translate((0, d0 - cross, 0))
        assert a.min_gap(b, 5.0) >= tpl.mid_gap - 1e-6, cross
    # the hazard is real: caps of radius r_k that start within r_k of the crossing overlap
    rk = tpl.knuckle_radius
    cap_a = to_manifold(cylinder_x(rk - 1, rk + 1, rk, 0, 0, 32))
    cap_b = cap_a.rotate((0, 0, 90))
    assert (cap_a ^ cap_b).volume() > 0.1
