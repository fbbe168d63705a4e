"""Hand-made stackings the tests need beside the solver's, and the in-process command runner of
the refusal tests (imported as ``helpers``).

A flat strip is no built-in model, and its hinges are chosen here on purpose (all side folds,
or one pile): the fabrication, check and export tests use it for products whose every hinge is
of one kind. The stacked state comes from the library's kinematics, never from a copy of it.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np

from fabkit.graph import dual_graph
from fabkit.kinematics import (
    Pose,
    hinge_axes,
    poses_of,
    stack_tree,
    stacked_corners,
    stacked_frame,
    unfold_frames,
)
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree


def strip_stacking(length: int = 2, fold: str = "side", root_facing: int = 1) -> Stacking:
    """An open flat strip of ``length`` panels (front up) in one chain of ``fold`` hinges:
    "side" puts every panel in its own pile (bridges only), else one pile (valley and
    mountain alternating). ``root_facing`` -1 prints the root panel 0 upside down (so the
    unfolding keeps panel 1 fixed instead, fabkit.motion.upright)."""
    verts = [(x, y, 0) for y in (0, 1) for x in range(length + 1)]
    faces = [(x, x + 1, length + 2 + x, length + 1 + x) for x in range(length)]
    surface = QuadSurface(f"strip-{length}", np.array(verts), np.array(faces))
    hinges = [(a, a + 1, fold if fold == "side" else ("valley" if a % 2 == 0 else "mountain"))
              for a in range(length - 1)]
    tree = Tree.from_hinges(length, 0, hinges)
    poses = stack_tree(dual_graph(surface), tree, Pose(0, 0, 0, 0, root_facing))
    return Stacking(surface, 0, tuple(Hinge(p, c, f) for p, c, f in hinges),
                    stacked_corners(poses))


def run_cli(argv: list[str], cwd: Path, capsys) -> tuple[int, str]:
    """``fabkit argv`` run in-process from ``cwd``: its exit status and what it wrote to stderr."""
    from fabkit.cli import main

    old = Path.cwd()
    os.chdir(cwd)
    try:
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    _, err = capsys.readouterr()
    return code, err


def assert_one_line_refusal(code: int, err: str, names: str) -> None:
    """Exit 2 and one ``fabkit: error:`` line that contains ``names``."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("fabkit: error: "), err
    assert names in lines[0], lines[0]


EDGE_CONTACT_VOXELS = ((0, 0, 0), (1, 0, 0), (1, 1, 1), (0, 1, 1), (0, 0, 1))
"""Five voxels in a ring whose ends, (1, 0, 0) and (1, 1, 1), meet only along an edge."""


@lru_cache(maxsize=1)
def edge_contact_stacking() -> Stacking:
    """The exact stacking (seed 0, 3 piles) of :data:`EDGE_CONTACT_VOXELS` split 2 x 2 (88
    panels, every facet even): on each half of the shared edge one voxel's edges is a tree
    hinge and the other's a cut edge (a clip), both turning about one line in the 3D state."""
    from fabkit.stacking.solver import solve_tree_stacking
    from fabkit.surface.subdivide import subdivide
    from fabkit.surface.voxels import surface_from_voxels

    s = subdivide(surface_from_voxels(np.array(EDGE_CONTACT_VOXELS), "edge-contact"), 2)
    return solve_tree_stacking(s, 3, seed=0, exact=True)


def plan_view_errors(stacking: Stacking, plan, samples: int = 12) -> dict[str, float]:
    """How far the report's viewer plays ``plan`` (fabkit.report.viewer.plan_motions) from
    what unfold-format.md says it means: ``first``, the largest distance of a display panel
    centre at frame 0 from the stacked state; ``last``, at the last frame from the 3D state
    of the straight unfolding (kinematics.unfold_frames, t = 1) with the plan's root put back
    where it was printed (as folded.3mf has it, motion.upright); ``turn``, the largest
    difference of a panel's motion's rotation, over ``samples`` frames evenly spread, from the
    spec's kinematics read from the file's own tree (its root fixed, its parents and
    children, its axes in mm); ``root``, how far the plan's root moves."""
    from fabkit.motion.tree import HingeTree
    from fabkit.report.viewer import DISPLAY, plan_motions

    n = plan.n_frames
    num = {f"panel-{i:04d}": i for i in range(stacking.n)}
    r = num[plan.root]
    graph, poses = dual_graph(stacking.surface), poses_of(stacking.stacked)
    frames = np.stack([stacked_frame(p, DISPLAY) for p in poses])
    axes = hinge_axes(graph, poses, [(h.parent, h.child, h.fold) for h in stacking.hinges],
                      DISPLAY)
    shape = unfold_frames(frames, axes, stacking.root, 1.0)
    shape = frames[r] @ np.linalg.inv(shape[r]) @ shape
    c = np.array([DISPLAY.edge / 2, DISPLAY.edge / 2, DISPLAY.thickness / 2, 1.0])

    def centres(motions_and_frames):
        m, f = motions_and_frames
        return (m @ f @ c)[:, :3]

    out = {"first": float(np.abs(centres(plan_motions(stacking, plan, 0))
                                 - (frames @ c)[:, :3]).max()),
           "last": float(np.abs(centres(plan_motions(stacking, plan, n - 1))
                                - (shape @ c)[:, :3]).max())}
    spec = HingeTree.build(stacking.n, r, [num[h.parent] for h in plan.hinges],
                           [num[h.child] for h in plan.hinges],
                           np.array([h.axis[0] for h in plan.hinges]),
                           np.array([np.subtract(h.axis[1], h.axis[0]) for h in plan.hinges]))
    turn = moved = 0.0
    for f in sorted({int(x) for x in np.linspace(0, n - 1, samples).round()}):
        view = plan_motions(stacking, plan, f)[0]
        mine = spec.motions(np.radians(plan.frames[f]))
        turn = max(turn, float(np.abs(view[:, :3, :3] - mine[:, :3, :3]).max()))
        moved = max(moved, float(np.abs(view[r] - np.eye(4)).max()))
    # upright: the view rotation of the page turns the shape the plan ends in to the input's
    # orientation, panel by panel (each panel's axes: its face's vertex 0 -> 1, 0 -> 3, normal)
    from fabkit.report.viewer import plan_view

    up = np.array(plan_view(plan, stacking)["upright"]).reshape(3, 3)
    m, f = plan_motions(stacking, plan, n - 1)
    v = stacking.surface.vertices[stacking.surface.faces].astype(float)
    x, y = v[:, 1] - v[:, 0], v[:, 3] - v[:, 0]
    model = np.stack([x, y, np.cross(x, y)], axis=2)
    out.update(turn=turn, root=moved,
               upright=float(np.abs(up @ (m @ f)[:, :3, :3] - model).max()))
    return out


BENCH_DIR = Path(__file__).resolve().parents[1] / "bench"


def load_bench(name: str):
    """The module of ``bench/NAME.py`` (the bench scripts are not a package), registered in
    sys.modules under NAME while it runs (dataclasses look their module up then)."""
    spec = importlib.util.spec_from_file_location(name, BENCH_DIR / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod
