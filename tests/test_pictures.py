"""The solids pictures' painter's order (fabkit.report.pictures._solids_scene)."""

from __future__ import annotations

import numpy as np
import trimesh

from fabkit.report.pictures import _solids_scene
from fabkit.report.scene import view_matrix

VIEW = view_matrix(-56.0, 24.0)  # the stacked picture's view
COLOURS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


def _slab(z: float) -> trimesh.Trimesh:
    """A 50 x 50 x 6 mm panel at height z whose top face is a fan of long thin slivers from one
    corner (as an extruded 2D outline with holes gives), the rest a plain box."""
    box = trimesh.creation.box(extents=(50, 50, 6)).apply_translation((25, 25, 3 + z))
    keep = box.face_normals[:, 2] < 0.5
    rim = np.array([[50, 0], [50, 10], [50, 20], [50, 30], [50, 40], [50, 50], [40, 50],
                    [30, 50], [20, 50], [10, 50], [0, 50]], dtype=float)
    top_v = np.vstack([[[0, 0, z + 6]], np.column_stack([rim, np.full(len(rim), z + 6)])])
    fan = np.array([[0, i, i + 1] for i in range(1, len(rim))])
    v = np.vstack([box.vertices, top_v])
    f = np.vstack([box.faces[keep], fan + len(box.vertices)])
    return trimesh.Trimesh(v, f, process=False)


def _draw_order(scene) -> np.ndarray:
    return np.lexsort((np.asarray(scene.rank), np.asarray(scene.depth)))


def _bodies_in_order(meshes, centres=None) -> list[int]:
    """Which body each drawn polygon belongs to, in drawing order."""
    scene, _ = _solids_scene(meshes, VIEW, COLOURS, centres)
    counts = [int((m.face_normals @ VIEW[2] > 0).sum()) for m in meshes]
    owner = np.repeat(np.arange(len(meshes)), counts)
    return owner[_draw_order(scene)].tolist()


def test_bodies_are_painted_whole_far_to_near():
    lower, upper = _slab(0.0), _slab(6.3)  # one level apart, 0.3 mm gap
    order = _bodies_in_order([lower, upper])
    # the lower panel (hidden top face included) is painted before all of the upper one
    n0 = order.count(0)
    assert order == [0] * n0 + [1] * (len(order) - n0)
    # ... whichever comes first in the list
    order = _bodies_in_order([upper, lower])
    assert order == [1] * order.count(1) + [0] * order.count(0)
    # sorted triangle by triangle, a sliver of the hidden top face lands after a side wall
    # of the panel above: the streaks this order removes
    scene, _ = _solids_scene([lower, upper], VIEW, COLOURS)
    tri = [m.vertices[m.faces[m.face_normals @ VIEW[2] > 0]] for m in (lower, upper)]
    own = np.repeat([0, 1], [len(t) for t in tri])
    naive = own[np.argsort(np.concatenate(tri).mean(axis=1) @ VIEW[2], kind="stable")]
    assert (np.diff(naive) < 0).any()


def test_centres_order_bodies_whose_boxes_mislead():
    """Knuckles on the lower panel's near edge pull its bounding-box centre towards the
    viewer, past the upper panel's; the slab centres keep the right order."""
    toward = VIEW[2].copy()
    toward[2] = 0.0
    toward /= np.linalg.norm(toward)
    knuckle = trimesh.creation.box(extents=(8, 8, 6)).apply_translation(
        (25 + 36 * toward[0], 25 + 36 * toward[1], 3))
    lower = trimesh.util.concatenate([_slab(0.0), knuckle])
    upper = _slab(6.3)
    by_box = _bodies_in_order([lower, upper])
    assert by_box[-1] == 0  # the box centres put the lower panel last (wrong)
    centres = np.array([[25, 25, 3], [25, 25, 9.3]], dtype=float)
    order = _bodies_in_order([lower, upper], centres)
    assert order == [0] * order.count(0) + [1] * order.count(1)
