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
    Warnsdorff's rule while it has free neighbours, else rotate (a Posa rotation: the end is
    adjacent to path[i], so reversing the tail after i makes path[i + 1] the new end;
    rotations whose new end has free neighbours are preferred, and sometimes the whole path is
    reversed instead). Returns the Hamiltonian path, or None after ``max_rotations``
    rotations, when the end cannot rotate, or when ``limit`` expired (looked at every 64
    rotations). Cost: O(n) extensions plus O(n) per rotation, O(1) per whole reversal.

    The path lies in ``buf[lo..hi]`` read forwards, or backwards when ``flip``: a reversal
    of the whole path flips the reading instead of moving n panels, a step extends the end
    that is read last, and ``pos`` holds each path panel's index in ``buf``.
    """
    n = len(adj)
    buf = [0] * (2 * n + 1)
    lo = hi = n
    buf[lo] = start
    pos = {start: lo}
    flip = False
    free_deg = {v: len(adj[v]) for v in adj}
    for u in adj[start]:
        free_deg[u] -= 1
    rotations = 0
    length = 1
    while length < n:
        end = buf[lo] if flip else buf[hi]
        nbrs = adj[end]
        free = [u for u in nbrs if u not in pos]
        if free:
            # Warnsdorff's rule: the free neighbour with the fewest free neighbours (ties at
            # random)
            if len(free) == 1:
                v = free[0]
            else:
                best = min(free_deg[u] for u in free)
                cands = [u for u in free if free_deg[u] == best]
                v = cands[int(rng.integers(len(cands)))] if len(cands) > 1 else cands[0]
            if flip:
                lo -= 1
                buf[lo] = v
                pos[v] = lo
            else:
                hi += 1
                buf[hi] = v
                pos[v] = hi
            length += 1
            for u in adj[v]:
                free_deg[u] -= 1
            continue
        if rotations >= max_rotations:
            return None
        rotations += 1
        if rotations % 64 == 0 and limit.expired():
            return None
        # the index along the path of each neighbour of the end (all on the path here)
        last = length - 2
        if flip:
            options = [i for i in (hi - pos[u] for u in nbrs) if i < last]
        else:
            options = [i for i in (pos[u] - lo for u in nbrs) if i < last]
        if not options:
            if length > 1 and rng.random() < 0.5:
                flip = not flip
                continue
            return None
        # path[i + 1] has a neighbour off the path: free_deg counts exactly those
        if flip:
            good = [i for i in options if free_deg[buf[hi - i - 1]] > 0]
        else:
            good = [i for i in options if free_deg[buf[lo + i + 1]] > 0]
        pick = good if good else options
        i = pick[int(rng.integers(len(pick)))]
        if not good and rng.random() < 0.2:
            flip = not flip
            continue
        # reverse the tail path[i + 1:], which is buf[lo + i + 1 .. hi] (or buf[lo .. hi -
        # i - 1] when flipped); dict.update over zip runs in C
        a, b = (lo, hi - i) if flip else (lo + i + 1, hi + 1)
        tail = buf[a:b]
        tail.reverse()
        buf[a:b] = tail
        pos.update(zip(tail, range(a, b), strict=True))
    path = buf[lo:hi + 1]
    if flip:
        path.reverse()
    return path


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
    path: Sequence[int] | None = None,
) -> Stacking:
    """The baseline: one pile from a Hamiltonian path of G (Sec. 2.5.1), root at the tree centre.

    ``time_limit`` (seconds or a :class:`TimeLimit`) only cuts the search short. Raises
    :class:`SolverFailed` naming the model and the work done when no path is found within
    ``max_attempts`` restarts. ``path``: the path :func:`hamiltonian_path` returns for this
    graph and seed, when the caller already has it (the solver's first round searches for the
    same one, fabkit.stacking.solver ``hamiltonian``): no search then. Cost: one path search
    (none with ``path``) plus O(n).
    """
    g = dual_graph(surface) if graph is None else graph
    limit = as_limit(time_limit)
    if path is not None:
        path = list(path)
    else:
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
