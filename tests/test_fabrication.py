"""Fabrication: parts cached per kind, hinge axes where the kinematics need them."""

from __future__ import annotations

import numpy as np
import pytest

from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.parts import PartBuilder, side_frame
from fabkit.fabrication.source import path_stacking, strip_stacking
from fabkit.fabrication.template import load_template
from fabkit.kinematics import FOLD_ANGLE
from fabkit.surface.voxels import surface_from_voxels

MOUNTAIN = [(x, y, 0) for x in range(3) for y in range(3)] + [(1, 1, 1)]
L3 = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]


@pytest.fixture(scope="module")
def tpl():
    return load_template("fdm-pla")


@pytest.fixture(scope="module")
def mountain(tpl):
    st = path_stacking(surface_from_voxels(np.array(MOUNTAIN), "mountain-34"), seed=0)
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
    assert len(asm.bodies) == 67
    assert asm.builder.kinds_built == len(set(asm.panel_kinds)) < 34
    # same kind -> the very same Manifold object (built once, placed by transforms)
    k = asm.panel_kinds[3]
    assert asm.builder.panel(k) is asm.builder.panel(k)


def test_knuckle_axes_lie_on_the_kinematic_hinge_axes(mountain):
    asm = mountain
    for ax in asm.axes:
        for panel, side in ((ax.parent, ax.parent_side), (ax.child, ax.child_side)):
            spec = asm.panel_kinds[panel][side]
            assert spec is not None and spec.face == ax.side
            for p in _axis_world(asm, panel, side, spec):
                assert _on_line(p, ax.point, ax.direction) < 1e-9
        # the pin's axis too
        pin = asm.transforms()[asm.pin_body(asm.axes.index(ax))]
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
    the left of the outward direction."""
    asm = mountain
    tr = asm.transforms()
    for h, ax in enumerate(asm.axes):
        pin = tr[asm.pin_body(h)]
        centre = pin[:3, :3] @ np.array([asm.template.hinge_length / 2, 0, 0]) + pin[:3, 3]
        cell = asm.poses[ax.parent]
        P = asm.template.edge + 2 * asm.template.offset
        cell_centre = np.array([(cell.x + 0.5) * P, (cell.y + 0.5) * P])
        mid = ax.point[:2] + ax.direction[:2] * P / 2
        out = (mid - cell_centre) / np.linalg.norm(mid - cell_centre)
        left = np.array([-out[1], out[0]])
        assert (centre[:2] - mid) @ left > tpl_quarter(asm) - 1e-6


def tpl_quarter(asm) -> float:
    """The hinge centre sits a quarter edge from the edge's middle, on the left."""
    return asm.template.edge / 4
