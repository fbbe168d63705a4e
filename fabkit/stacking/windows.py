"""Joining alternating cycles by re-solving small windows exactly (CP-SAT).

The domino accordion (fabkit.stacking.dominoes) needs one Hamiltonian cycle of the dual graph
whose edges alternate: a domino (a flat edge inside a facet, the matching M) and any other
edge (the matching N). Its local moves (square moves, in-facet exchanges) leave a few disjoint
alternating cycles on models with narrow parts (the merlons of a tower, a subdivided cube).
This module joins them: it frees every cycle edge inside a window W (a ball of the dual graph
around a point where two cycles meet), which leaves the rest of the cycles as fragments (paths
outside W), and asks CP-SAT for one alternating circuit through W and the fragments.

The circuit is encoded on two nodes per free panel, v^M and v^N, joined by an arc that the
circuit takes in one direction or the other (AddExactlyOne): the circuit then enters v by an
M-arc and leaves by an N-arc or the other way round, so it alternates. M-arcs join the M
nodes of flat neighbours, N-arcs the N nodes of any neighbours; a fragment is one forced arc
between the free slots at its two ends. One circuit through all nodes (AddCircuit) is one
alternating cycle through every panel of the cycles that touch W.

CP-SAT runs on one worker with a fixed seed and a deterministic time budget (a count of work,
not seconds), so the result is the same on any machine for the same ortools version.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Sequence

import numpy as np

WINDOW_RADIUS = 3
"""Breadth-first radius of a start's first window (panels); a window that joins nothing is
grown by one panel of radius, up to WINDOW_RADIUS_MAX, before the next start."""

WINDOW_RADIUS_MAX = 12
"""Largest window radius (a narrow part of a subdivided polycube can need 10: poly500 x2)."""

WINDOW_PANELS = 400
"""A window is not grown past this many panels (its CP-SAT model grows with it)."""

WINDOW_WORK = 0.5
"""CP-SAT's deterministic time per window (its own work unit, about seconds of one core).
Every join measured took at most 0.07 (poly500 x2, tower-462 x2); a window CP-SAT neither
solves nor proves infeasible within this is left, not grown."""

WINDOW_ROUNDS = 400
"""Windows (CP-SAT solves) tried at most before giving up on joining the cycles."""

WINDOW_STALL = 8
"""Starts in a row whose windows, grown to the largest, join nothing before giving up."""


def cycles_of(mate: Sequence[int], other: Sequence[int]) -> tuple[list[int], list[list[int]]]:
    """(cycle id of each panel, the panels of each cycle in order v_0 mate v_1 other v_2 ...)
    of the two perfect matchings ``mate`` (M) and ``other`` (N). Cost: O(n)."""
    n = len(mate)
    cyc = [-1] * n
    out: list[list[int]] = []
    for s in range(n):
        if cyc[s] >= 0:
            continue
        x, members = s, []
        while True:
            members.append(x)
            y = mate[x]
            members.append(y)
            x = other[y]
            if x == s:
                break
        for u in members:
            cyc[u] = len(out)
        out.append(members)
    return cyc, out


def resolve_window(adj: Sequence[Iterable[int]], flat: Sequence[set[int]],
                   mate: Sequence[int], other: Sequence[int], window: Iterable[int],
                   work: float = WINDOW_WORK, seed: int = 0) -> tuple[list[int], list[int]] | None:
    """New (mate, other) that join every alternating cycle touching ``window`` into one, with
    the same edges outside the window, or None when CP-SAT finds no such circuit within
    ``work`` (or proves there is none). ``adj[v]``: v's dual neighbours; ``flat[v]``: those
    across flat edges. Cost: O(|W| deg) to build the model plus the bounded CP-SAT search.
    """
    return _window(adj, flat, mate, other, window, work, seed)[1]


def _window(adj, flat, mate, other, window, work, seed) -> tuple[bool, tuple | None]:
    """(proved: CP-SAT answered within ``work``, the new matchings or None) of
    :func:`resolve_window`."""
    from ortools.sat.python import cp_model

    free = set(window)
    while True:  # a panel outside W whose both partners are in W has no fragment: free it
        grow = {v for w in free for v in (mate[w], other[w])
                if v not in free and mate[v] in free and other[v] in free}
        if not grow:
            break
        free |= grow
    index: dict[tuple[int, int], int] = {}  # (panel, 0 = M slot / 1 = N slot) -> circuit node

    def node(v: int, t: int) -> int:
        return index.setdefault((v, t), len(index))

    forced = [(node(v, 0), node(v, 1)) for v in sorted(free)]
    walked: set[int] = set()
    for w in sorted(free):
        for t, e in ((0, mate[w]), (1, other[w])):
            if e in free or e in walked:
                continue
            path, x, leave = [e], e, 1 - t  # e's slot t is free; walk on by the other slot
            while True:
                y = mate[x] if leave == 0 else other[x]
                if y in free:
                    break
                path.append(y)
                x, leave = y, 1 - leave
            walked.update(path)
            forced.append((node(path[0], t), node(path[-1], leave)))
    model = cp_model.CpModel()
    arcs: dict[tuple[int, int], object] = {}
    for a, b in forced:
        arcs[(a, b)], arcs[(b, a)] = model.NewBoolVar(""), model.NewBoolVar("")
        model.AddExactlyOne([arcs[(a, b)], arcs[(b, a)]])
    slots = sorted(index.items())
    for (v, t), i in slots:
        for u in sorted(adj[v]):
            j = index.get((u, t))
            if u <= v or j is None or (t == 0 and u not in flat[v]) or (i, j) in arcs:
                continue
            arcs[(i, j)], arcs[(j, i)] = model.NewBoolVar(""), model.NewBoolVar("")
    model.AddCircuit([(i, j, lit) for (i, j), lit in arcs.items()])
    solver = cp_model.CpSolver()
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = seed
    solver.parameters.max_deterministic_time = work
    solver.parameters.catch_sigint_signal = False  # Ctrl-C stops the run, not just this solve
    status = solver.Solve(model)
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return status == cp_model.INFEASIBLE, None
    panel = {i: key for key, i in index.items()}
    pinned = set(forced) | {(b, a) for a, b in forced}
    new_mate, new_other = list(mate), list(other)
    for (i, j), lit in arcs.items():
        if (i, j) in pinned or not solver.Value(lit):
            continue
        (v, t), (u, _) = panel[i], panel[j]
        target = new_mate if t == 0 else new_other
        target[v], target[u] = u, v
    return True, (new_mate, new_other)


def _ball(adj: Sequence[Sequence[int]], start: int, radius: int) -> list[int]:
    """The panels within ``radius`` breadth-first steps of ``start``, sorted."""
    dist = {start: 0}
    todo = deque([start])
    while todo:
        x = todo.popleft()
        if dist[x] < radius:
            for u in adj[x]:
                if u not in dist:
                    dist[u] = dist[x] + 1
                    todo.append(u)
    return sorted(dist)


def join_cycles(adj: Sequence[Sequence[int]], flat: Sequence[Iterable[int]],
                mate: Sequence[int], other: Sequence[int], seed: int = 0,
                rounds: int = WINDOW_ROUNDS) -> tuple[list[int], list[int]] | None:
    """One alternating Hamiltonian cycle (as its two matchings) from the disjoint alternating
    cycles of ``mate`` and ``other``, or None after ``rounds`` windows (CP-SAT solves).

    Each start takes a panel (by ``seed``'s generator) of a cycle that borders another one:
    the smallest cycle, cycles holding the panel of a failed start last (a cycle that cannot
    be joined near there mostly stays stuck while its neighbours join). It frees a ball of
    radius WINDOW_RADIUS around the panel and keeps :func:`resolve_window`'s answer when it
    leaves fewer cycles; a window proved infeasible (mostly in milliseconds: the cycle cannot
    be rerouted that close) grows by one panel of radius, up to WINDOW_RADIUS_MAX and
    WINDOW_PANELS, and a window CP-SAT leaves open within WINDOW_WORK ends the start. Gives
    up after WINDOW_STALL starts in a row without a join. Cost: at most ``rounds`` bounded
    CP-SAT solves of at most WINDOW_PANELS panels, plus O(n) per start; deterministic for
    the seed.
    """
    flat_sets = [set(f) for f in flat]
    mate, other = list(mate), list(other)
    rng = np.random.default_rng(seed)
    stall = 0
    solves = 0
    failed: set[int] = set()  # start panels whose windows joined nothing
    while True:
        cyc, members = cycles_of(mate, other)
        if len(members) == 1:
            return mate, other
        if solves >= rounds:
            break
        tried = {cyc[v] for v in failed}
        small = min(range(len(members)), key=lambda c: (c in tried, len(members[c]), c))
        border = [v for v in members[small] if any(cyc[u] != small for u in adj[v])]
        if not border:  # a cycle with no neighbour in another: the graph is disconnected
            return None
        start = border[int(rng.integers(len(border)))]
        joined = False
        size = 0
        for radius in range(WINDOW_RADIUS, WINDOW_RADIUS_MAX + 1):
            window = _ball(adj, start, radius)
            if len(window) == size or len(window) > WINDOW_PANELS or solves >= rounds:
                break  # the ball stopped growing (the whole component) or is too big
            size = len(window)
            proved, got = _window(adj, flat_sets, mate, other, window, WINDOW_WORK,
                                  seed + solves)
            solves += 1
            if got is not None and len(cycles_of(*got)[1]) < len(members):
                mate, other = got
                joined = True
                break
            if not proved:
                break  # CP-SAT left it open: a larger window would cost more and rarely joins
        if joined:
            stall = 0
        else:
            failed.add(start)
            stall += 1
            if stall >= WINDOW_STALL:
                break
    return None


__all__ = ["cycles_of", "join_cycles", "resolve_window"]
