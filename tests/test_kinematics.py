"""Stacked-state kinematics (Eq. 1-6) and the 3D fold-out, as properties on random trees."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

from fabkit import kinematics as K
from fabkit.graph import dual_graph
from fabkit.stacking.hinges import hinge_fits
from fabkit.surface import surface_from_voxels
from fabkit.tree import Tree


def polycube(size: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    cells = {(0, 0, 0)}
    grown = [(0, 0, 0)]
    steps = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    while len(cells) < size:
        v = grown[int(rng.integers(len(grown)))]
        d = steps[int(rng.integers(6))]
        w = (v[0] + d[0], v[1] + d[1], v[2] + d[2])
        if w not in cells:
            cells.add(w)
            grown.append(w)
    return np.array(sorted(cells))


def random_tree(graph, rng) -> tuple[int, list[tuple[int, int]]]:
    """A random spanning tree (randomised DFS) and its root."""
    n = graph.number_of_nodes()
    root = int(rng.integers(n))
    seen, edges, stack = {root}, [], [root]
    while stack:
        u = stack[-1]
        free = [v for v in graph[u] if v not in seen]
        if not free:
            stack.pop()
            continue
        v = free[int(rng.integers(len(free)))]
        seen.add(v)
        edges.append((u, v))
        stack.append(v)
    return root, edges


def rigid(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    r = vt.T @ u.T
    if np.linalg.det(r) < 0:
        vt[-1] *= -1
        r = vt.T @ u.T
    return r, cb - r @ ca


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(size=hs.integers(1, 12), seed=hs.integers(0, 10_000),
       root_o=hs.integers(0, 3), root_f=hs.sampled_from([1, -1]))
def test_poses_from_random_tree_and_folds_are_the_stored_positions(size, seed, root_o, root_f):
    """Eq. 1-5 on a random tree with random folds: every hinge keeps rules 4-5, the poses read
    back from the stacked squares are the ones computed, the folds read back are the ones
    given, and the thin 3D fold-out at the stacked angles lands on the same (x, y)."""
    surface = surface_from_voxels(polycube(size, seed), "pc")
    g = dual_graph(surface)
    rng = np.random.default_rng(seed)
    root, edges = random_tree(g, rng)
    folds = [("valley", "mountain", "side")[int(rng.integers(3))] for _ in edges]
    hinges = [(p, c, f) for (p, c), f in zip(edges, folds, strict=True)]
    tree = Tree.from_hinges(surface.n_faces, root, hinges)
    poses = K.stack_tree(g, tree, K.Pose(0, 0, 0, root_o, root_f))
    stacked = K.stacked_corners(poses)
    for i, sq in enumerate(stacked):
        assert K.pose_from_square(sq) == poses[i]
    for p, c, _ in hinges:
        assert hinge_fits(g, poses, p, c)
    assert K.folds_from_poses(poses, edges) == folds
    # 3D fold-out from the model at the stacked angles: a rigid motion away from the stack
    angles = {c: K.FOLD_ANGLE[f] for p, c, f in hinges}
    t = K.fold_out(surface, g, tree, K.hinge_offsets_to(g, tree, angles)[None])[0]
    v = surface.vertices.astype(float)[surface.faces]
    pts = np.einsum("fij,fkj->fki", t[:, :3, :3], v) + t[:, None, :3, 3]
    r, tr = rigid(pts[root], stacked[root].astype(float))
    moved = pts @ r.T + tr
    assert np.abs(moved[..., :2] - stacked[..., :2]).max() < 1e-9
    assert np.ptp(moved[..., 2]) < 1e-9  # thin panels: every level collapses onto one plane


def test_valley_goes_to_the_front_side_and_mountain_to_the_back():
    surface = surface_from_voxels(np.array([[0, 0, 0]]), "cube")
    g = dual_graph(surface)
    u, w = next(iter(g.edges))
    sides = g.edges[u, w]["sides"]
    for f in (1, -1):
        p = K.Pose(0, 0, 5, 0, f)
        assert K.child_pose(p, sides[u], sides[w], "valley").z == 5 + f
        assert K.child_pose(p, sides[u], sides[w], "mountain").z == 5 - f
        side = K.child_pose(p, sides[u], sides[w], "side")
        assert side.z == 5 and side.f == f and abs(side.x) + abs(side.y) == 1


def test_a_moved_panel_breaks_its_hinge():
    surface = surface_from_voxels(polycube(4, 1), "pc")
    g = dual_graph(surface)
    root, edges = random_tree(g, np.random.default_rng(0))
    tree = Tree.from_hinges(surface.n_faces, root, [(p, c, "valley") for p, c in edges])
    poses = K.stack_tree(g, tree, K.Pose(0, 0, 0, 0, 1))
    p, c = edges[0]
    assert hinge_fits(g, poses, p, c)
    bad = list(poses)
    q = bad[c]
    bad[c] = K.Pose(q.x, q.y, q.z, (q.o + 1) % 4, q.f)
    assert not hinge_fits(g, bad, p, c)


def test_zero_offsets_are_the_model():
    surface = surface_from_voxels(polycube(6, 3), "pc")
    g = dual_graph(surface)
    root, edges = random_tree(g, np.random.default_rng(3))
    tree = Tree.from_edges(surface.n_faces, edges, root)
    t = K.fold_out(surface, g, tree, np.zeros((2, surface.n_faces)))
    assert np.allclose(t, np.eye(4))


@pytest.mark.parametrize("t", [0.0, 1.0])
def test_thick_unfolding_keeps_hinge_axes_fixed_to_both_panels(t):
    """Every hinge axis point stays where the parent and the child both carry it."""
    surface = surface_from_voxels(polycube(5, 2), "pc")
    g = dual_graph(surface)
    root, edges = random_tree(g, np.random.default_rng(2))
    hinges = [(p, c, "side" if i % 3 == 0 else ("valley" if i % 2 else "mountain"))
              for i, (p, c) in enumerate(edges)]
    poses = K.stack_tree(g, Tree.from_hinges(surface.n_faces, root, hinges),
                         K.Pose(0, 0, 0, 0, 1))
    dims = K.Dimensions(50, 6.25, 0.3, 6.7)
    frames = np.stack([K.stacked_frame(p, dims) for p in poses])
    axes = K.hinge_axes(g, poses, hinges, dims)
    moved = K.unfold_frames(frames, axes, root, t)
    inv = np.linalg.inv(frames)
    for h in axes:
        for q in (h.point, h.point + h.direction):
            local_p = inv[h.parent] @ np.append(q, 1.0)
            local_c = inv[h.child] @ np.append(q, 1.0)
            assert np.allclose(moved[h.parent] @ local_p, moved[h.child] @ local_c, atol=1e-9)


def test_stacked_frame_puts_each_vertex_on_its_cell_corner():
    dims = K.Dimensions(40, 5, 0.5, 5.75)
    local = np.array([[0, 0, 0, 1], [40, 0, 0, 1], [40, 40, 0, 1], [0, 40, 0, 1]], float)
    for o in range(4):
        for f in (1, -1):
            pose = K.Pose(2, 1, 3, o, f)
            world = (K.stacked_frame(pose, dims) @ local.T).T[:, :3]
            corners = pose.corners()
            expect_xy = corners[:, :2] * 0 + np.array([2, 1]) * dims.cell + dims.offset + (
                corners[:, :2] - np.array([2, 1])) * dims.edge
            assert np.allclose(world[:, :2], expect_xy)
            # the back face (w = 0) is the bottom when facing up, the top when facing down
            assert np.allclose(world[:, 2], 3 * dims.pitch + (0 if f > 0 else dims.thickness))
