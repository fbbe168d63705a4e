"""Per-panel data of the fold viewer, computed with :mod:`fabkit.kinematics`.

The viewer in ``report.html`` composes the placements itself, frame by frame, exactly as
:func:`fabkit.kinematics.unfold_frames` does; here we give it the stacked frames (thin display
panels, :data:`DISPLAY`), the hinge axes with their stacked and folded angles, the root, the
pile colours and the bounds of the motion for the camera.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fabkit.graph import dual_graph
from fabkit.kinematics import Dimensions, hinge_axes, poses_of, stacked_frame, unfold_frames
from fabkit.piles import palette, pile_index
from fabkit.stacking.model import Stacking

DISPLAY = Dimensions(edge=1.0, thickness=0.06, gap=0.06, offset=0.1)
"""Thin display panels: the viewer shows the motion, not the printed thickness."""


def _r(x: float, digits: int = 6) -> float:
    v = round(float(x), digits)
    return 0.0 if v == 0 else v


def viewer_data(stacking: Stacking, dims: Dimensions = DISPLAY,
                pile_of: Sequence[int] | np.ndarray | None = None) -> dict:
    """JSON-ready viewer data: ``frames`` (F x 16, row-major 4x4 stacked placements),
    ``hinges`` (parent, child, point, direction, stacked, folded angles in radians), ``root``,
    ``colors`` (F x 3 sRGB 0..1 by pile), ``box`` (panel edge, thickness) and ``bounds``
    (centre, radius of everything the straight unfolding sweeps, sampled at five t) and
    ``upright`` (row-major 3x3 rotation that turns the 3D state to the model's orientation;
    the viewer turns the camera's world by a growing part of it, never the panels).
    Cost: O(F) (six passes of unfold_frames; about 0.3 s at 2000 panels).
    """
    graph = dual_graph(stacking.surface)
    poses = poses_of(stacking.stacked)
    frames = np.stack([stacked_frame(p, dims) for p in poses])
    hinges = [(h.parent, h.child, h.fold) for h in stacking.hinges]
    axes = hinge_axes(graph, poses, hinges, dims)
    piles = pile_index(stacking)[0] if pile_of is None else np.asarray(pile_of, dtype=np.int64)
    pal = palette(int(piles.max()) + 1 if len(piles) else 0)
    s, t = dims.edge, dims.thickness
    box = np.array([[x, y, z, 1.0] for x in (0, s) for y in (0, s) for z in (0, t)])
    pts = []
    for tt in (0.0, 0.25, 0.5, 0.75, 1.0):
        fr = unfold_frames(frames, axes, stacking.root, tt)
        pts.append(np.einsum("fij,kj->fki", fr, box)[..., :3].reshape(-1, 3))
    allp = np.concatenate(pts)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    centre = (lo + hi) / 2
    radius = float(np.linalg.norm(allp - centre, axis=1).max()) or 1.0
    # the view turns the 3D state upright: display -> model orientation of the root panel
    v = stacking.surface.vertices[stacking.surface.faces[stacking.root]].astype(float)
    x, y = v[1] - v[0], v[3] - v[0]
    model_rot = np.stack([x, y, np.cross(x, y)], axis=1)
    upright = model_rot @ frames[stacking.root][:3, :3].T
    return {
        "root": int(stacking.root),
        "frames": [[_r(x) for x in m.reshape(-1)] for m in frames],
        "hinges": [{"parent": int(a.parent), "child": int(a.child),
                    "point": [_r(x) for x in a.point], "direction": [_r(x) for x in a.direction],
                    "stacked": _r(a.stacked_angle, 9), "folded": _r(a.folded_angle, 9)}
                   for a in axes],
        "colors": [[_r(x, 4) for x in pal[p]] for p in piles],
        "box": {"edge": s, "thickness": t},
        "bounds": {"center": [_r(x) for x in centre], "radius": _r(radius)},
        "upright": [_r(x) for x in upright.reshape(-1)],
    }


def panel_centres(stacking: Stacking, t: float, dims: Dimensions = DISPLAY) -> np.ndarray:
    """(F, 3) centres of the display panels at fraction ``t`` of the unfolding (for tests)."""
    graph = dual_graph(stacking.surface)
    poses = poses_of(stacking.stacked)
    frames = np.stack([stacked_frame(p, dims) for p in poses])
    axes = hinge_axes(graph, poses, [(h.parent, h.child, h.fold) for h in stacking.hinges], dims)
    fr = unfold_frames(frames, axes, stacking.root, t)
    c = np.array([dims.edge / 2, dims.edge / 2, dims.thickness / 2, 1.0])
    return (fr @ c)[:, :3]


MAX_VIEW_FRAMES = 600
"""Frames of the plan embedded in the page at most (the viewer interpolates between them;
unfold.json beside it holds every frame)."""


def _panel_index(name: str) -> int:
    return int(name.split("-", 1)[1])


def plan_view(plan, stacking: Stacking) -> dict:
    """The unfolding plan as the viewer plays it: ``columns`` (the viewer's hinge index of
    each plan column), ``frames`` (radians, at most MAX_VIEW_FRAMES rows: every step's first
    and last frame kept, others evenly thinned), ``steps`` (text, first and last row in these
    frames). ``plan`` is a :class:`fabkit.motion.plan.Plan`. Cost: O(frames x hinges)."""
    order = {(int(h.parent), int(h.child)): i for i, h in enumerate(stacking.hinges)}
    columns = [order[(_panel_index(h.parent), _panel_index(h.child))] for h in plan.hinges]
    n = plan.n_frames
    keep = {0, n - 1}
    for s in plan.steps:
        keep.update((s.start, s.end))
    rest = max(0, MAX_VIEW_FRAMES - len(keep))
    if n > len(keep):
        keep.update(np.linspace(0, n - 1, min(n, rest + 2)).round().astype(int).tolist())
    rows = sorted(keep)
    where = {f: i for i, f in enumerate(rows)}
    frames = np.radians(np.asarray(plan.frames)[rows])
    # a step is shown from the state before it (the row before its first frame) to its end
    steps = [{"text": s.text, "start": max(0, where[s.start] - 1), "end": where[s.end]}
             for s in plan.steps]
    return {"columns": columns, "frames": [[_r(x, 6) for x in row] for row in frames.tolist()],
            "steps": steps}


def plan_centres(stacking: Stacking, plan, frame: int, dims: Dimensions = DISPLAY) -> np.ndarray:
    """(F, 3) centres of the display panels at frame ``frame`` of ``plan`` (for tests): the
    viewer's kinematics with the plan's angles."""
    from fabkit.motion.tree import HingeTree

    graph = dual_graph(stacking.surface)
    poses = poses_of(stacking.stacked)
    frames = np.stack([stacked_frame(p, dims) for p in poses])
    axes = hinge_axes(graph, poses, [(h.parent, h.child, h.fold) for h in stacking.hinges], dims)
    view = plan_view(plan, stacking)
    angles = np.zeros(len(axes))
    angles[view["columns"]] = np.radians(np.asarray(plan.frames)[frame])
    tree = HingeTree.build(stacking.n, stacking.root, [a.parent for a in axes],
                           [a.child for a in axes], np.stack([a.point for a in axes]),
                           np.stack([a.direction for a in axes]))
    fr = tree.motions(angles) @ frames
    c = np.array([dims.edge / 2, dims.edge / 2, dims.thickness / 2, 1.0])
    return (fr @ c)[:, :3]
