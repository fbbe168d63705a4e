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


def _display_axes(stacking: Stacking, dims: Dimensions = DISPLAY):
    """(stacked display frames (F, 4, 4), hinge axes of the stacking's tree in its hinge
    order): what viewer_data, panel_centres and plan_centres share. Cost: O(F)."""
    graph = dual_graph(stacking.surface)
    poses = poses_of(stacking.stacked)
    frames = np.stack([stacked_frame(p, dims) for p in poses])
    axes = hinge_axes(graph, poses, [(h.parent, h.child, h.fold) for h in stacking.hinges], dims)
    return frames, axes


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
    frames, axes = _display_axes(stacking, dims)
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
    frames, axes = _display_axes(stacking, dims)
    fr = unfold_frames(frames, axes, stacking.root, t)
    c = np.array([dims.edge / 2, dims.edge / 2, dims.thickness / 2, 1.0])
    return (fr @ c)[:, :3]


MAX_VIEW_FRAMES = 600
"""Frames of the plan embedded in the page at most (the viewer interpolates between them;
unfold.json beside it holds every frame)."""


class PlanMismatch(ValueError):
    """``unfold.json`` does not fit the folder's stacking (a hinge joins no two panels of its
    tree, a hinge is missing or twice, an axis does not run along its hinge): the message is
    one line naming the hinge and what to do."""


def _panel_index(name: str, n: int, where: str) -> int:
    kind, _, num = name.partition("-")
    if kind != "panel" or not num.isdigit() or int(num) >= n:
        raise PlanMismatch(f"{where}: {name!r} is no panel of stacking.json (panel-0000 .. "
                           f"panel-{n - 1:04d}); rebuild the folder with 'fabkit build'")
    return int(num)


def plan_columns(plan, stacking: Stacking, dims: Dimensions = DISPLAY) -> tuple[list[int],
                                                                                np.ndarray]:
    """(the viewer's hinge index of each plan column, the sign that turns the column's angle
    into the viewer's): the viewer keeps the stacking's tree (rooted at ``stacking.root``,
    each hinge turning its child about the axis of :func:`fabkit.kinematics.hinge_axes`),
    the plan its own (rooted at its root, fabkit.motion.upright, so the hinges on the path
    between the two roots run child -> parent, unfold-format.md). A plan hinge (p, c) with
    axis direction d turns c by q relative to p, R(d, q); the viewer's hinge joining them with
    direction e = s d (s = +1 or -1, both in stacked coordinates) gives R(e, s q) for the same
    hinge and R(e, -s q) = R(e, s q)^-1 when it runs (c, p). Every hinge of the stacking is a
    column exactly once; raises :class:`PlanMismatch` naming the first hinge that is not.
    Cost: O(hinges)."""
    _, axes = _display_axes(stacking, dims)
    n = stacking.n
    index = {(a.parent, a.child): i for i, a in enumerate(axes)}
    if len(plan.hinges) != len(axes):
        raise PlanMismatch(f"unfold.json: {len(plan.hinges)} hinges, stacking.json's tree has "
                           f"{len(axes)}; rebuild the folder with 'fabkit build'")
    columns: list[int] = []
    signs = np.ones(len(plan.hinges))
    seen: dict[int, str] = {}
    for k, h in enumerate(plan.hinges):
        where = f"unfold.json: hinges[{k}] {h.name}"
        p, c = (_panel_index(h.parent, n, where), _panel_index(h.child, n, where))
        if (p, c) in index:
            i, turn = index[(p, c)], 1.0
        elif (c, p) in index:
            i, turn = index[(c, p)], -1.0
        else:
            raise PlanMismatch(f"{where}: no hinge of stacking.json joins {h.parent} and "
                               f"{h.child}; the plan is not of this stacking (rebuild the "
                               "folder with 'fabkit build')")
        if i in seen:
            raise PlanMismatch(f"{where}: the hinge of {h.parent} and {h.child} is also "
                               f"{seen[i]}; rebuild the folder with 'fabkit build'")
        seen[i] = h.name
        d = np.subtract(h.axis[1], h.axis[0])
        e = np.asarray(axes[i].direction, float)
        cos = float(d @ e / (np.linalg.norm(d) * np.linalg.norm(e)))
        if abs(cos) < 1 - 1e-6:
            raise PlanMismatch(f"{where}: its axis does not run along the edge {h.parent} "
                               f"and {h.child} share (angle "
                               f"{np.degrees(np.arccos(min(1.0, abs(cos)))):.3g} degrees); "
                               "rebuild the folder with 'fabkit build'")
        columns.append(i)
        signs[k] = turn * np.sign(cos)
    return columns, signs


def plan_view(plan, stacking: Stacking, upright=None) -> dict:
    """The unfolding plan as the viewer plays it: ``columns`` (the viewer's hinge index of
    each plan column), ``frames`` (radians in the viewer's hinge conventions,
    :func:`plan_columns`; at most MAX_VIEW_FRAMES rows: every step's first and last frame
    kept, others evenly thinned), ``steps`` (text, first and last row in these frames).
    ``root`` (the plan's root panel: the viewer keeps it where it was printed, as the plan
    does, by moving the whole rigidly) and ``upright`` (the view rotation of viewer_data
    for the shape the plan ends in; ``upright`` is viewer_data's, computed when None).
    ``plan`` is a :class:`fabkit.motion.plan.Plan`; raises
    :class:`PlanMismatch` when it is not of ``stacking``. Cost: O(frames x hinges)."""
    columns, signs = plan_columns(plan, stacking)
    r = _panel_index(plan.root, stacking.n, "unfold.json: root")
    n = plan.n_frames
    keep = {0, n - 1}
    for s in plan.steps:
        keep.update((s.start, s.end))
    rest = max(0, MAX_VIEW_FRAMES - len(keep))
    if n > len(keep):
        keep.update(np.linspace(0, n - 1, min(n, rest + 2)).round().astype(int).tolist())
    rows = sorted(keep)
    where = {f: i for i, f in enumerate(rows)}
    frames = np.radians(np.asarray(plan.frames)[rows]) * signs
    # a step is shown from the state before it (the row before its first frame) to its end
    steps = [{"text": s.text, "start": max(0, where[s.start] - 1), "end": where[s.end]}
             for s in plan.steps]
    # viewer_data's upright turns the shape with the stacking's root fixed; the plan's ends
    # moved by the rotation that brings its root back: upright @ M_r (M_r: the root's motion)
    if upright is None:
        upright = viewer_data(stacking)["upright"]
    m_r = _tree_motions(stacking, columns, signs, plan.frames[-1])[r][:3, :3]
    upright = np.asarray(upright, float).reshape(3, 3) @ m_r
    return {"columns": columns, "frames": [[_r(x, 6) for x in row] for row in frames.tolist()],
            "steps": steps, "root": r, "upright": [_r(x) for x in upright.reshape(-1)]}


def _tree_motions(stacking: Stacking, columns: list[int], signs: np.ndarray, row,
                  dims: Dimensions = DISPLAY) -> np.ndarray:
    """(F, 4, 4) motions of the stacking's tree, its root fixed, for one plan row (degrees)."""
    from fabkit.motion.tree import HingeTree

    _, axes = _display_axes(stacking, dims)
    angles = np.zeros(len(axes))
    angles[columns] = np.radians(np.asarray(row, float)) * signs
    tree = HingeTree.build(stacking.n, stacking.root, [a.parent for a in axes],
                           [a.child for a in axes], np.stack([a.point for a in axes]),
                           np.stack([a.direction for a in axes]))
    return tree.motions(angles)


def plan_motions(stacking: Stacking, plan, frame: int,
                 dims: Dimensions = DISPLAY) -> tuple[np.ndarray, np.ndarray]:
    """(motions (F, 4, 4) from the stacked state, stacked display placements (F, 4, 4)) of
    the panels at frame ``frame`` of ``plan`` as the viewer plays it: the stacking's tree,
    the plan's angles turned into its conventions by :func:`plan_columns`, the whole moved so
    that the plan's root stays where it was printed (M_i' = M_r^-1 M_i; unfold-format.md).
    Raises :class:`PlanMismatch` when the plan is not of ``stacking``. Cost: O(F)."""
    frames, _ = _display_axes(stacking, dims)
    columns, signs = plan_columns(plan, stacking, dims)
    r = _panel_index(plan.root, stacking.n, "unfold.json: root")
    m = _tree_motions(stacking, columns, signs, plan.frames[frame], dims)
    return np.linalg.inv(m[r]) @ m, frames


def plan_centres(stacking: Stacking, plan, frame: int, dims: Dimensions = DISPLAY) -> np.ndarray:
    """(F, 3) centres of the display panels at frame ``frame`` of ``plan`` (for tests; the
    page's probe gives the same): :func:`plan_motions` applied to the stacked placements."""
    motions, frames = plan_motions(stacking, plan, frame, dims)
    c = np.array([dims.edge / 2, dims.edge / 2, dims.thickness / 2, 1.0])
    return (motions @ frames @ c)[:, :3]
