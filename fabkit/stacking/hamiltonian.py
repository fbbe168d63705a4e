"""Hamiltonian paths of the dual graph and Hamiltonian (one-pile) stacking (paper Sec. 2.5.1).

The search is rotation-extension (Posa) with Warnsdorff's rule: extend the path's end to the
free neighbour with the fewest free neighbours; when the end is stuck, rotate -- pick a
neighbour of the end inside the path and reverse the tail after it -- preferring rotations that
leave an end with free neighbours; restart from another panel when a budget of rotations is
spent. ``../shared/notes/hamiltonian-search.md`` measured it at well under a second on voxel
surfaces of 2500 panels. It never assumes a path exists: it says so when it finds none.
"""

from __future__ import annotations

from collections.abc import Sequence

import networkx as nx
import numpy as np

from fabkit.errors import SolverFailed
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, pile_poses
from fabkit.progress import SILENT, Progress
from fabkit.stacking.budget import NEVER, TimeLimit, as_limit
from fabkit.stacking.build import stacking_from_poses
from fabkit.stacking.model import Stacking
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree


def _extend_rotate(
    adj: dict[int, list[int]], start: int, rng: np.random.Generator, max_rotations: int,
    limit: TimeLimit = NEVER,
) -> list[int] | None:
    """One attempt of the search from ``start`` (module docstring): extend the end by
    Warnsdorff's rule while it has free neighbours, else rotate. Returns the Hamiltonian path,
    or None after ``max_rotations`` rotations, when the end cannot rotate, or when ``limit``
    expired (looked at every 64 rotations). Cost: O(n) extensions plus O(n) per rotation."""
    walk = _Walk(adj, start)
    rotations = 0
    while len(walk.path) < len(adj):
        free = walk.free_neighbours()
        if free:
            walk.take(walk.warnsdorff(free, rng))
            continue
        if rotations >= max_rotations:
            return None
        rotations += 1
        if rotations % 64 == 0 and limit.expired():
            return None
        if not walk.rotate(rng):
            return None
    return walk.path


class _Walk:
    """The path of one attempt: ``pos`` of each panel on it, ``free_deg`` of every panel (its
    neighbours not on the path)."""

    def __init__(self, adj: dict[int, list[int]], start: int) -> None:
        self.adj = adj
        self.path = [start]
        self.pos = {start: 0}
        self.free_deg = {v: len(adj[v]) for v in adj}
        for u in adj[start]:
            self.free_deg[u] -= 1

    def free_neighbours(self) -> list[int]:
        """Neighbours of the path's end that are not on the path."""
        return [u for u in self.adj[self.path[-1]] if u not in self.pos]

    def take(self, v: int) -> None:
        """Extend the path by v."""
        self.pos[v] = len(self.path)
        self.path.append(v)
        for u in self.adj[v]:
            self.free_deg[u] -= 1

    def warnsdorff(self, free: list[int], rng: np.random.Generator) -> int:
        """Warnsdorff's rule: the free neighbour with the fewest free neighbours (ties at
        random)."""
        best = min(self.free_deg[u] for u in free)
        cands = [u for u in free if self.free_deg[u] == best]
        return cands[int(rng.integers(len(cands)))] if len(cands) > 1 else cands[0]

    def rotate(self, rng: np.random.Generator) -> bool:
        """One Posa rotation of the stuck end: the end is adjacent to path[i], so reversing the
        tail after i makes path[i + 1] the new end; rotations whose new end has free
        neighbours are preferred, and sometimes the whole path is reversed instead. False
        when the end has no neighbour to rotate about (and the path is not reversed)."""
        end = self.path[-1]
        options = [self.pos[u] for u in self.adj[end] if self.pos[u] < len(self.path) - 2]
        if not options:
            if len(self.path) > 1 and rng.random() < 0.5:
                self._reverse()
                return True
            return False
        # path[i + 1] has a neighbour off the path: free_deg counts exactly those
        good = [i for i in options if self.free_deg[self.path[i + 1]] > 0]
        pick = good if good else options
        i = pick[int(rng.integers(len(pick)))]
        if not good and rng.random() < 0.2:
            self._reverse()
            return True
        tail = self.path[i + 1:]
        tail.reverse()
        self.path[i + 1:] = tail
        # dict.update over zip runs in C: the tail of a 2500-panel path costs microseconds
        self.pos.update(zip(tail, range(i + 1, len(self.path)), strict=True))
        return True

    def _reverse(self) -> None:
        self.path.reverse()
        self.pos = dict(zip(self.path, range(len(self.path)), strict=True))


def hamiltonian_path(
    graph: nx.Graph,
    nodes: Sequence[int] | None = None,
    seed: int = 0,
    start: int | None = None,
    max_attempts: int = 200,
    limit: TimeLimit = NEVER,
) -> list[int] | None:
    """A Hamiltonian path of ``graph`` restricted to ``nodes`` (all nodes if None), or None.

    Returns the path as a list of panels, or None when none was found within ``max_attempts``
    restarts of at most 20 n + 100 rotations each -- a work budget, so the answer is the same
    on any machine -- or when ``limit`` (the user's time limit) cut the search short.
    Deterministic for a seed. Cost: about O(n) per attempt on voxel surfaces.
    """
    node_list = sorted(graph.nodes) if nodes is None else sorted(nodes)
    if not node_list:
        return []
    keep = set(node_list)
    adj = {v: sorted(u for u in graph[v] if u in keep) for v in node_list}
    if len(node_list) == 1:
        return node_list[:]
    rng = np.random.default_rng(seed)
    # Low-degree panels must be path ends; start there when there are any.
    by_degree = sorted(node_list, key=lambda v: (len(adj[v]), v))
    attempt = 0
    while True:
        if start is not None and attempt == 0:
            s = start
        elif attempt < len(by_degree) and len(adj[by_degree[0]]) <= 1:
            s = by_degree[attempt % len(by_degree)]
        else:
            s = node_list[int(rng.integers(len(node_list)))]
        path = _extend_rotate(adj, s, rng, max_rotations=20 * len(node_list) + 100,
                              limit=limit)
        if path is not None:
            return path
        attempt += 1
        if attempt >= max_attempts or limit.expired():
            return None


def close_cycle(graph: nx.Graph, path: list[int], rng: np.random.Generator,
                tries: int = 2000) -> list[int] | None:
    """Turn a Hamiltonian path into a Hamiltonian cycle by Posa rotations of its end.

    Returns the cycle as a path whose last panel is adjacent to its first, or None if ``tries``
    rotations did not close it. The neighbours of the path's panels are read once into plain
    lists (in the graph's order, so the choices are those of a walk over ``graph``).
    Cost: O(|E| of the path's panels) + O(tries * (deg + n)), the n of list reversals in C.
    """
    if len(path) < 3:
        return None
    keep = set(path)
    nbrs = {v: [u for u in graph[v] if u in keep] for v in path}
    path = list(path)
    start = path[0]
    at_start = set(nbrs[start])
    pos = {v: k for k, v in enumerate(path)}
    last = len(path) - 2
    for _ in range(tries):
        end = path[-1]
        if end in at_start:
            return path
        options = [i for i in (pos[u] for u in nbrs[end]) if 0 < i < last]
        closing = [i for i in options if path[i + 1] in at_start]
        if closing:
            i = closing[0]
        elif options:
            i = options[int(rng.integers(len(options)))]
        else:
            return None
        tail = path[i + 1:]
        tail.reverse()
        path[i + 1:] = tail
        pos.update(zip(tail, range(i + 1, len(path)), strict=True))
    return path if path[-1] in at_start else None


def hamiltonian_stacking(
    surface: QuadSurface,
    graph: nx.Graph | None = None,
    seed: int = 0,
    time_limit: TimeLimit | float | None = None,
    progress: Progress = SILENT,
    max_attempts: int = 200,
) -> Stacking:
    """The baseline: one pile from a Hamiltonian path of G (Sec. 2.5.1), root at the tree centre.

    ``time_limit`` (seconds or a :class:`TimeLimit`) only cuts the search short. Raises
    :class:`SolverFailed` naming the model and the work done when no path is found within
    ``max_attempts`` restarts. Cost: one path search plus O(n).
    """
    g = dual_graph(surface) if graph is None else graph
    limit = as_limit(time_limit)
    with progress.step("path search", total=None):
        path = hamiltonian_path(g, seed=seed, max_attempts=max_attempts, limit=limit)
    if path is None:
        why = (f"the time limit of {limit.seconds:g} s cut the search short; give a longer "
               "--time-limit or another --seed") if limit.hit else (
               f"{max_attempts} restarts; try another --seed")
        raise SolverFailed(
            f"{surface.name}: no Hamiltonian path found ({surface.n_faces} panels): {why}")
    poses: list[Pose] = [Pose(0, 0, 0, 0, 1)] * surface.n_faces
    for v, pose in zip(path, pile_poses(g, path, Pose(0, 0, 0, 0, 1)), strict=True):
        poses[v] = pose
    tree = Tree.from_edges(surface.n_faces, zip(path, path[1:], strict=False))
    return stacking_from_poses(surface, poses, tree)
