"""Small hand-made stackings for the fabrication tests: a DFS one-pile stacking and a strip.

``fabkit build`` takes its stacking from the solver (fabkit.cli.stackrun); these build
deterministic stackings without it, so the fabrication tests do not depend on the solver.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from fabkit.errors import SolverFailed
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, child_pose, stack_tree, stacked_corners
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface.quad import QuadSurface


def hamiltonian_path_dfs(graph: nx.Graph, seed: int = 0, limit: int = 200_000) -> list[int]:
    """A Hamiltonian path of ``graph`` by DFS with Warnsdorff ordering (small graphs only)."""
    n = graph.number_of_nodes()
    rng = np.random.default_rng(seed)
    adj = {u: sorted(graph.neighbors(u)) for u in graph.nodes}
    steps = 0
    for start in rng.permutation(n).tolist():
        path, seen = [start], {start}
        stack = [iter(sorted(adj[start], key=lambda v: len(adj[v])))]
        while stack:
            if len(path) == n:
                return path
            steps += 1
            if steps > limit:
                break
            nxt = next(stack[-1], None)
            if nxt is None:
                stack.pop()
                seen.discard(path.pop())
                continue
            if nxt in seen:
                continue
            path.append(nxt)
            seen.add(nxt)
            free = [v for v in adj[nxt] if v not in seen]
            stack.append(iter(sorted(free, key=lambda v: sum(w not in seen for w in adj[v]))))
    raise SolverFailed(f"no Hamiltonian path found within {limit} steps; try another seed")


def path_stacking(surface: QuadSurface, seed: int = 0, path: list[int] | None = None) -> Stacking:
    """One pile along a Hamiltonian path: each next panel one level up (valley when the
    parent faces up, else mountain); root = first panel at Pose(0, 0, 0, 0, 1). Cost: O(n)
    after the path search."""
    g = dual_graph(surface)
    path = path or hamiltonian_path_dfs(g, seed)
    poses = {path[0]: Pose(0, 0, 0, 0, 1)}
    hinges = []
    for a, b in zip(path, path[1:], strict=False):
        fold = "valley" if poses[a].f > 0 else "mountain"
        sides = g.edges[a, b]["sides"]
        poses[b] = child_pose(poses[a], sides[a], sides[b], fold)
        hinges.append((a, b, fold))
    all_poses = stack_tree(g, path[0], hinges, poses[path[0]])
    return Stacking(surface, path[0], tuple(Hinge(p, c, f) for p, c, f in hinges),
                    stacked_corners(all_poses))


def strip_stacking(length: int = 2, fold: str = "side") -> Stacking:
    """An open flat strip of ``length`` panels (front up) in one chain of ``fold`` hinges:
    "side" puts every panel in its own pile (bridges only), else one pile. For tests/demos."""
    verts = [(x, y, 0) for y in (0, 1) for x in range(length + 1)]
    faces = [(x, x + 1, length + 2 + x, length + 1 + x) for x in range(length)]
    surface = QuadSurface(f"strip-{length}", np.array(verts), np.array(faces))
    g = dual_graph(surface)
    hinges = []
    pose = Pose(0, 0, 0, 0, 1)
    for a in range(length - 1):
        f = fold if fold == "side" else ("valley" if (a % 2 == 0) else "mountain")
        hinges.append((a, a + 1, f))
    poses = stack_tree(g, 0, hinges, pose)
    return Stacking(surface, 0, tuple(Hinge(p, c, f) for p, c, f in hinges),
                    stacked_corners(poses))
