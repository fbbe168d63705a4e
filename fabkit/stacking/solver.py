"""Tree stacking: the pipeline of paper Sec. 4, and the one-pile baseline for k = 1.

partition (4.1) -> pile placement (4.2) -> path optimisation (4.3) -> geometric matching and
bridges (4.4) -> T_s as a breadth-first tree of the usable hinges from its centre (the
reference node v_r; for thin panels the root of least position error near it); beside them
the accordion fold and, for thin panels, the thin ladder (piles grown level by level with
side-fold rungs). A fixed number of rounds with other seeds runs (a work budget, so the
answer is the same on any machine, :mod:`fabkit.stacking.budget`); the user's time limit only
cuts the rounds short and says so. A forest is never returned.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

import networkx as nx
import numpy as np

from fabkit.errors import InputError, SolverFailed
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose
from fabkit.parallel import ordered_map
from fabkit.progress import SILENT, Progress
from fabkit.stacking.accordion import accordion_poses
from fabkit.stacking.budget import NEVER, TimeLimit, as_limit
from fabkit.stacking.build import stacking_from_poses
from fabkit.stacking.chaintree import chain_tree
from fabkit.stacking.clearance import clear_exact_tree, conflicts
from fabkit.stacking.dominoes import domino_snakes
from fabkit.stacking.doubling import coarse_model, doubled_stackings
from fabkit.stacking.exactness import exact_hinges, hanging_side_folds
from fabkit.stacking.guarantee import Parts, cycle_stacking
from fabkit.stacking.hamiltonian import hamiltonian_path, hamiltonian_stacking
from fabkit.stacking.hinges import best_tree, bfs_tree, usable_hinges
from fabkit.stacking.ladder import ladder_poses, ladder_starts, thin_graph
from fabkit.stacking.lockstep import lockstep_paths
from fabkit.stacking.matching import Layout, grow_tree
from fabkit.stacking.metrics import chain_components, position_error, root_spread
from fabkit.stacking.model import Stacking
from fabkit.stacking.partition import balanced_partition, slab_partition
from fabkit.stacking.pathopt import count_matches, zipper_paths
from fabkit.stacking.placement import (
    grids_to_try,
    hyper_weights,
    place_piles,
    ranked_placements,
)
from fabkit.stacking.plannable import turning_hinges, turning_score
from fabkit.stacking.sidestep import exact_one_pile, odd_facets
from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree, tree_centre

PlanScore = Callable[[QuadSurface, nx.Graph, Sequence[Pose], Tree], Any]
"""A plannability key of a tree in its stacked state (lower is more plannable; any values
that compare with each other, e.g. a number or a tuple); the default is
:func:`fabkit.stacking.plannable.turning_score`, ``fabkit.pipeline`` passes the motion
planner's forecast. It must be a module-level function (it is sent to the worker
processes)."""

LADDER_STARTS = 4
"""Exact ladder runs per seed (start panel, root turn and, in the last, gap parity r vary;
each run has the fixed work budget of :func:`fabkit.stacking.ladder.ladder_poses`)."""


@dataclass
class Attempt:
    """What one attempt of the pipeline produced (kept for the run summary)."""

    seed: int
    matches: int
    connected: bool
    depth: int
    method: str = ""


def _quality(surface: QuadSurface, tree: Tree) -> tuple[float, int]:
    """Rank of a tree (lower is better) and its depth.

    The folding accuracy the issue asks for: position_error (8 seeded trials) scaled by
    1 + avg_chain_norm, so that of two equally accurate trees the one with shorter chains wins.
    Cost: O(n) (position_error is vectorised over trials).
    """
    n = surface.n_faces
    chains = chain_components(tree)
    avg = sum(len(c) for c in chains) / len(chains) / n if chains else 0.0
    pe = position_error(surface, tree, trials=8, seed=0)
    return (round(pe * (1.0 + avg), 9), tree.depth)


PATH_ATTEMPTS = (12, 2)
"""Restarts of the global Hamiltonian path search in the first round and in each later one
(each restart costs at most 20 n + 100 rotations; on every built-in model and voxel ball the
first restart finds a path, and thin branching surfaces often have none, so later rounds try
briefly). Fixed per round, so that rounds are independent and can run in parallel."""


MIN_ROUNDS = 4
"""Least rounds (seeds) of every variant for up to 6 piles, whatever the model's size."""


THIN_LADDER_WORK = 6800
"""Most thin ladder runs per round (fabkit.stacking.ladder.thin_graph): THIN_LADDER_WORK / n,
at most 2 * LADDER_STARTS, none above THIN_LADDER_PANELS panels or 6 piles; a round stops
earlier once THIN_LADDER_JOINS runs joined every panel. Each run is the exact ladder's search
within its fixed node budget (0.1-0.45 s on the ~850-panel models, up to 8 runs a round there; a run
that fails costs its whole budget); above 1500 panels that budget rarely joins every panel
(ball-2526 k=6: 0 of 4 runs, table-1964 k=6: 1 of 4), so the big models and the many-pile
grids keep their budget for the other variants."""

THIN_LADDER_JOINS = 3
"""Joined thin ladder runs after which a round stops (a budget per joined run: the position
error of the joined runs spreads by +-10 %, poly850-s4 joins 1 run in 3, fish-852 4 in 5)."""

THIN_LADDER_PANELS = 1500

CYCLE_CUT_WORK = 6000
"""Further placements the cycle cut tries after the best one: CYCLE_CUT_WORK / n, between 1
and 5 (5 up to 1200 panels, 2 at 2500)."""


def _candidates(g: nx.Graph, centers, piles: int, grid: tuple[int, int], seed: int,
                limit: TimeLimit = NEVER, path_attempts: int = PATH_ATTEMPTS[0],
                exact: bool = False, coarse: QuadSurface | None = None,
                max_levels: int | None = None, found_path: list | None = None,
                half: str | None = None):
    """The pipeline's variants; each yields (method, poses|None, paths, cells, witness).
    ``found_path`` (a list) receives the global Hamiltonian path the thin variants search
    for, when found. ``half`` (thin runs): "slab", the slab partition's variants only, or
    "rest", every variant but those (two tasks of about equal work that share nothing, for
    two cores; :func:`_merged` puts them back in the order of ``half=None``).

    With ``exact``, the exact ladder (fabkit.stacking.ladder) comes first: LADDER_STARTS runs
    over start panels, gap parities r and root turns, each within a fixed work budget; its
    ``witness`` is the run's own tree, exact and with room for every hinge (None elsewhere).

    The accordion fold of one Hamiltonian path comes first: it is quick and almost always
    joins the piles, so a short time ``limit`` still leaves a valid result; the variants after
    it are tried unless the limit cut the run short. ``path_attempts`` bounds the search for
    the global Hamiltonian path. The last variant (up to THIN_LADDER_PANELS panels and 6
    piles) is the thin ladder: the exact ladder's level-by-level search on the dual graph with
    every edge flat (fabkit.stacking.ladder.thin_graph), whose rungs put side folds on almost
    every level of every pile pair (the short chains of issue 12.2); its runs stop once
    THIN_LADDER_JOINS joined. Deterministic for a seed unless the limit is hit.
    """
    n = g.number_of_nodes()
    if exact:
        # a model split 2 x 2 (``coarse``: the model it was split from) in an even number of
        # piles: the doubled piles of a thin ladder of the original, pile pairs joined on
        # every level (a low swing load, issue 12.3); the domino accordion only in a round
        # where they gave nothing
        doubled = [] if coarse is None else doubled_stackings(g, coarse, piles, seed)
        for poses in doubled:
            yield "doubled", poses, None, None, None
        if doubled:
            return
        # the domino accordion first: models whose facets are all even (table-1964); the
        # ladder only where it gave nothing (it never joined such a model)
        snakes = domino_snakes(g, piles, grid, seed, max_levels)
        for poses, witness, _ in snakes:
            yield "domino", poses, None, None, witness
        if snakes:
            return
        cells = [(x, y) for y in range(grid[1]) for x in range(grid[0])][:piles]
        rng = np.random.default_rng(seed)
        for a in range(LADDER_STARTS):
            # gap parity r = 1 only in the last run: its level 0 may cross flat edges only
            # (the side-fold rule), which rarely joins a model with corners
            r = 1 if a == LADDER_STARTS - 1 else 0
            starts = ladder_starts(g, piles, r)
            pick = int(rng.integers(n))
            run = None if not starts else ladder_poses(
                g, cells, -(-n // piles) + 1, r, seed=seed + a,
                start=starts[pick % len(starts)], orientation=a % 4)
            if run is None:
                yield "ladder", None, None, None, None  # this run left panels
            else:
                yield "ladder", run[0], None, None, run[1]
        # the variants below never joined a model with corners exactly in the benchmark
        # (docs/benchmarks.md), and a flat model's ladder always did: the ladder alone
        return
    arc = None
    if half != "slab":
        path = hamiltonian_path(g, seed=seed, max_attempts=path_attempts, limit=limit)
        if path is not None and found_path is not None:
            found_path.append(path)
        if path is not None:
            poses = accordion_poses(g, path, piles, grid)
            if poses is not None:
                yield "accordion", poses, None, None, None
        if limit.expired():
            return
        arc = balanced_partition(g, piles, seed=seed, path=path) if path is not None else None
    slab = slab_partition(g, centers, piles, seed=seed) if half != "rest" else None
    for name, part in (("slab", slab), ("arc", arc)):
        if part is None or limit.expired():
            continue
        cells = place_piles(hyper_weights(g, part.part_of(n), piles), grid, seed=seed)
        paths = zipper_paths(g, part.arcs, cells, seed=seed)
        yield f"{name}+zipper", None, paths, cells, None
        # Pile sides that face a neighbour depend on each pile's path: when no rotation of the
        # best placement lets every pile hang on a bridge, the next placements are tried.
        weights = hyper_weights(g, part.part_of(n), piles)
        placements = [cells]
        if grid[0] * grid[1] <= 9:
            # a work budget that shrinks with the model: each placement costs 4 cycle cuts of
            # O(cut * h) (seconds each on 2500 panels)
            more = max(1, min(5, CYCLE_CUT_WORK // n))
            placements += [c for c in ranked_placements(weights, grid, more + 1)
                           if c != cells][:more]
        arcs = [list(a) for a in part.arcs]
        prepared = Parts(g, arcs)
        for cells_p in placements:
            hits = 0
            for o in range(4):
                if limit.expired():
                    return
                # the pile hung rigidly on its best bridge, and broken into segments turned
                # onto more bridges (Eq. 13): neither wins on every model (benchmark)
                for segments in (False, True):
                    r = cycle_stacking(g, arcs, cells_p, o, segments=segments, parts=prepared)
                    if r is not None:
                        hits += 1
                        yield (f"{name}+cycle-cut{'+breaks' if segments else ''}", r[0], r[1],
                               cells_p, None)
            if hits:
                break
    if limit.expired() or half == "slab":
        return
    cells = [(x, y) for y in range(grid[1]) for x in range(grid[0])][:piles]
    paths = lockstep_paths(g, cells, seed=seed)
    if paths is not None:
        yield "lockstep", None, paths, cells, None
    runs = (min(2 * LADDER_STARTS, THIN_LADDER_WORK // n)
            if n <= THIN_LADDER_PANELS and piles <= 6 else 0)
    if runs and not limit.expired():
        # the ladder's rungs are side folds on (almost) every level of every pile pair: the
        # short chains of issue 12.2 (docs/benchmarks.md, "Shorter chains")
        thin = thin_graph(g)
        rng = np.random.default_rng(seed)
        joined = 0
        for a in range(runs):
            if limit.expired() or joined >= THIN_LADDER_JOINS:
                return
            start = int(rng.integers(n))
            run = ladder_poses(thin, cells, -(-n // piles) + 1, 0, seed=seed + a,
                               start=start, orientation=a % 4)
            if run is not None:
                joined += 1
                yield "thin-ladder", run[0], None, None, None


def solve_tree_stacking(
    surface: QuadSurface,
    piles: int,
    graph: nx.Graph | None = None,
    grid: tuple[int, int] | None = None,
    seed: int = 0,
    time_limit: TimeLimit | float | None = None,
    progress: Progress = SILENT,
    attempts_log: list[Attempt] | None = None,
    rounds: int | None = None,
    alternatives: list[Stacking] | None = None,
    keep: int = 4,
    exact: bool = False,
    workers: int = 1,
    hint: bool = True,
    plannable: bool = False,
    plan_score: PlanScore = turning_score,
    max_levels: int | None = None,
    hamiltonian: list[list[int]] | None = None,
) -> Stacking:
    """A k-pile tree stacking T_s, Q_s of ``surface`` (Sec. 4); k = 1 is Hamiltonian stacking.

    Runs ``rounds`` seeds of every pipeline variant (see :func:`_candidates`): partition by
    slabs or by arcs of a Hamiltonian cycle, piles by the lockstep zipper, the cycle cut of
    Sec. 4.5 or the accordion fold of one Hamiltonian path; geometric matching by tree growth;
    each connected stacked state gives T_s as the breadth-first tree of its usable hinges, and
    the best by position error and chain length wins (:func:`_quality`); for thin panels up
    to THIN_LADDER_PANELS panels and 6 piles the best ROOT_POLISH trees are also tried hung
    from other roots (:func:`_rerooted`). ``rounds`` defaults
    to a fixed work budget: 4000 / n seeds, between MIN_ROUNDS (2 above 6 piles) and 12.
    When no variant connects on the compact grid (and the user gave none), the grids of
    :func:`~fabkit.stacking.placement.grids_to_try` are tried in turn. Raises InputError for
    impossible options and SolverFailed, naming what was tried, when nothing connects.
    ``alternatives``, when given, receives the next ``keep - 1`` best stackings in rank order
    (``fabkit build`` falls back to them when the best one fails a solid check).
    ``workers`` processes run the rounds (fabkit.parallel); the stacking is the same for any
    number of workers. ``time_limit`` (seconds, or a
    :class:`~fabkit.stacking.budget.TimeLimit` whose ``hit`` the caller reads afterwards)
    only cuts the run short, between variants: the best tree found by
    then is returned. Every other stop counts work, so the stacking is byte-identical for a
    seed on any machine unless the limit is hit.
    With ``exact`` every stacking returned is exact (fabkit.stacking.exactness): the exact
    ladder (fabkit.stacking.ladder) runs first, every tree is chosen from H_exact(r) of its
    construction's stacked state, for both r, and a construction whose H_exact(r) connects for
    neither r is not used; k = 1 is the exact one-pile walk (fabkit.stacking.sidestep).
    When no exact stacking is found, ``hint`` lets the refusal name a pile count that has one
    (:func:`_exact_hint`, a small fixed work budget).
    With ``plannable`` (issue 12.3) the unfolding plan is a constraint inside the search:
    every candidate's rank starts with ``plan_score`` (by default the pile pieces entered by a
    turning side fold, fabkit.stacking.plannable; fabkit.pipeline passes the motion planner's
    forecast), so the stacking returned is the most plannable one found and the position error
    and chains rank only among equals; the final tree of the usable hinges is the better by
    that score of the chain tree and the chain tree that avoids turning side folds wherever
    another hinge closes the cycle (fabkit.stacking.chaintree ``cost``). Without it, the
    stackings are as before.
    ``max_levels`` (a printer's height in levels) lets the domino snake's grid walk build piles
    up to that tall (fabkit.stacking.dominoes.snake_poses); None: ceil(n / k) + 1.
    ``hamiltonian``, when given, receives the Hamiltonian path of the dual graph that
    ``hamiltonian_path(graph, seed=seed)`` returns, when the first round's search (the same
    seed, the first PATH_ATTEMPTS[0] of its restarts) found it: the one-pile baseline's path,
    which the caller then need not search for again.
    """
    g = dual_graph(surface) if graph is None else graph
    n = surface.n_faces
    if piles < 1 or piles > n:
        raise InputError(f"--piles {piles}: must be between 1 and the number of panels ({n})")
    limit = as_limit(time_limit)
    if piles == 1:
        if exact:
            # a model without odd facets: the domino accordion's cycle cut into one pile
            # (a path whose every other step is flat); else the exact one-pile walk
            for poses, witness, _ in domino_snakes(g, 1, (1, 1), seed)[:1]:
                found = _tree_of(g, poses, True, witness)
                if found is not None:
                    return stacking_from_poses(surface, *found)
            return exact_one_pile(surface, g, seed=seed)
        return hamiltonian_stacking(surface, g, seed=seed, time_limit=limit,
                                    progress=progress)
    if rounds is None:
        # the cycle cut's speed-up pays for two more rounds on big models up to 6 piles
        # (table-1964 k=6 finds its best tree in the third); more piles try several grids
        # in turn, each with every round
        rounds = min(12, max(MIN_ROUNDS if piles <= 6 else 2, 4000 // n))
    tried: list[Attempt] = [] if attempts_log is None else attempts_log
    grids = [grid] if grid else grids_to_try(piles)
    centers = surface.centers()
    best = None
    ranked: list[tuple] = []  # (quality, order, poses, tree) of every connected attempt
    shared = (surface, g, centers, piles, exact, plan_score if plannable else None, max_levels)
    # a thin round is two tasks (its slab variants, the rest): four rounds then balance
    # better over two cores
    halves: tuple[str | None, ...] = (None,) if exact else ("rest", "slab")
    with progress.step("tree stacking", total=rounds * len(grids) * len(halves)) as advance:
        for gr in grids:
            # the rounds are independent (own seed, fixed budgets): run them on every core
            # and merge them in round order, so the result does not depend on ``workers``
            tasks = [(gr, seed + 7919 * r, PATH_ATTEMPTS[0 if r == 0 else 1], limit, half)
                     for r in range(rounds) for half in halves]
            done = ordered_map(_round, tasks, workers, shared, on_result=lambda _: advance(1))
            for r, (entries, hit, path) in enumerate(_merged(done, len(halves))):
                limit.hit = limit.hit or hit
                if r == 0 and path is not None and hamiltonian is not None and not hamiltonian:
                    hamiltonian.append(path)
                for attempt, res in entries:
                    tried.append(attempt)
                    if res is None:
                        continue
                    q, poses, tree = res
                    ranked.append((q, len(ranked), poses, tree))
                    if best is None or q < best[0]:
                        best = (q, poses, tree)
            if best is not None or limit.expired():
                break
    if best is None:
        cut = (f"; the time limit of {limit.seconds:g} s cut the run short, give a longer "
               "--time-limit" if limit.hit else "")
        if exact:
            other = None if limit.hit or not hint else _exact_hint(surface, g, piles, seed)
            try_k = (f"--piles {other} (an exact stacking was found there)" if other
                     else "another --piles (more piles give more side folds)")
            odd = odd_facets(g)
            split = (f", --subdivide 2 (the model has {odd} facets of odd size; 2 x 2 panels "
                     "make them even, and even facets stack exactly)" if odd else "")
            raise SolverFailed(
                f"{surface.name}: no exact stacking in {piles} piles found: {len(tried)} "
                f"runs of the exact ladder on grids {grids} left panels unplaced{cut}; try "
                f"{try_k}, another --seed{split}, or --inexact (thin panels only)")
        raise SolverFailed(
            f"{surface.name}: no variant joined all {piles} piles into one tree "
            f"({len(tried)} attempts on grids {grids}){cut}; "
            "try --grid with another shape, fewer --piles, or another --seed"
        )
    if not exact and n <= THIN_LADDER_PANELS and piles <= 6:
        # the thin tree's root (the panel fixed when it folds out) is a free choice too; on
        # the thin ladder's domain only (above it the polish's serial second would fall on
        # the scale targets' critical path, issue 12.6)
        ranked = _rerooted(surface, g, ranked, plan_score if plannable else None)
        q, _, poses, tree = min(ranked, key=lambda t: (t[0], t[1]))
        best = (q, poses, tree)
    _, poses, tree = best
    if alternatives is not None:
        seen = {best[0]}
        for q, _, p2, t2 in sorted(ranked, key=lambda t: (t[0], t[1])):
            if len(alternatives) >= keep - 1:
                break
            if q not in seen:
                seen.add(q)
                alternatives.append(stacking_from_poses(surface, p2, t2))
    return stacking_from_poses(surface, poses, tree)


ROOT_POLISH = 4
"""Best-ranked thin stackings whose trees are re-rooted by :func:`_rerooted`."""

ROOT_CANDIDATES = 8
"""Roots tried per re-rooted tree: its centre and the panels of least first-order spread."""


def _rerooted(surface: QuadSurface, g: nx.Graph, ranked: list[tuple],
              plan_score: PlanScore | None = None) -> list[tuple]:
    """``ranked`` ((quality, order, poses, tree) of every connected attempt) with, for each of
    its ROOT_POLISH best, the same tree hung from its best root added (when that differs).

    The position error (Sec. 2.3) is measured from the tree's root, the panel that stays
    fixed: a panel far from the root in the tree moves with the noise of every hinge between.
    The centre (least depth) is not always the most accurate root (on the thin ladder trees
    of ~850 panels the error varies 2x with the root, and the centre is up to 12 % above the
    best root). The candidates are the centre and the ROOT_CANDIDATES - 1 panels of least
    first-order spread (:func:`fabkit.stacking.metrics.root_spread`), ranked by the same
    quality as every attempt (:func:`_quality`, plannability first when ``plan_score``); the
    original entries stay, so no stacking ranks worse. Cost: ROOT_POLISH * (ROOT_CANDIDATES
    position errors + O(n)), about 0.3 s at 850 panels."""
    n = surface.n_faces
    top = sorted(ranked, key=lambda t: (t[0], t[1]))[:ROOT_POLISH]
    out = list(ranked)
    for q, _, poses, tree in top:
        spread = root_spread(surface, tree)
        roots = [tree.root] + [int(r) for r in np.argsort(spread, kind="stable")
                               if int(r) != tree.root][:ROOT_CANDIDATES - 1]
        edges = tree.edges()
        best = None
        for r in roots[1:]:
            alt = Tree.from_edges(n, edges, r)
            qa = _quality(surface, alt)
            if plan_score is not None:
                qa = (plan_score(surface, g, poses, alt), *qa)
            if qa < q and (best is None or qa < best[0]):
                best = (qa, alt)
        if best is not None:
            out.append((best[0], len(out), poses, best[1]))
    return out


HINT_PILES = 3
"""Other pile counts an exact refusal tries (k + 1, k + 2, k - 1, in that order, within 2..6),
each with one round of the exact ladder (LADDER_STARTS runs): cheap next to the refused
solve's rounds, and only a count that really stacked is named."""

HINT_MAX_PANELS = 600
"""Models larger than this get no hint: a round of the ladder costs seconds there, and no k
of a built-in model that large stacks exactly today (docs/benchmarks.md)."""


def _exact_hint(surface: QuadSurface, g: nx.Graph, piles: int, seed: int) -> int | None:
    """A pile count near ``piles`` with an exact stacking found in one round, or None (also
    for models over HINT_MAX_PANELS panels). Cost: at most HINT_PILES rounds of the exact
    ladder (work-counted: the same answer on any machine)."""
    if surface.n_faces > HINT_MAX_PANELS:
        return None
    for k in [piles + 1, piles + 2, piles - 1][:HINT_PILES]:
        if not 2 <= k <= min(6, surface.n_faces):
            continue
        try:
            solve_tree_stacking(surface, k, graph=g, seed=seed, time_limit=None, rounds=1,
                                exact=True, hint=False)
        except SolverFailed:
            continue
        return k
    return None


def _merged(done: list, halves: int) -> list:
    """The rounds' results (entries, hit, path) from ``done``, one per round: with two
    halves per round (rest, slab) the rest's accordion entry, then the slab's entries, then
    the rest's others -- the order of one whole round (:func:`_candidates`)."""
    if halves == 1:
        return done
    out = []
    for (rest, hit_r, path), (slab, hit_s, _) in zip(done[::2], done[1::2], strict=True):
        head = 1 if rest and rest[0][0].method == "accordion" else 0
        out.append((rest[:head] + slab + rest[head:], hit_r or hit_s, path))
    return out


def _round(shared, task) -> tuple[list[tuple[Attempt, tuple | None]], bool, list[int] | None]:
    """One round of every variant with one seed (run in a worker process).

    Returns ([(attempt, (quality, poses, tree) or None)] in the variants' order, whether
    the time limit cut it short, the global Hamiltonian path it found or None)."""
    surface, g, centers, piles, exact, plan_score, max_levels = shared
    score = None if plan_score is None else partial(plan_score, surface)
    grid, s, attempts, limit, half = task
    n = surface.n_faces
    out: list[tuple[Attempt, tuple | None]] = []
    if limit.expired():
        return out, True, None
    coarse = coarse_model(surface) if exact else None
    found_path: list[list[int]] = []
    for method, poses, paths, cells, witness in _candidates(
            g, centers, piles, grid, s, limit=limit, path_attempts=attempts, exact=exact,
            coarse=coarse, max_levels=max_levels, found_path=found_path, half=half):
        if poses is None and paths is None:
            found = None  # an exact ladder run that left panels
        elif poses is None:
            found = _match(g, paths, cells, n, exact, score)
        else:
            found = _tree_of(g, poses, exact, witness, score)
        matches = count_matches(g, paths, cells) if paths is not None else 0
        if found is None:
            out.append((Attempt(s, matches, False, -1, method), None))
            continue
        poses, tree = found
        q = _quality(surface, tree)
        depth = q[1]
        if score is not None:  # plannability first (issue 12.3)
            q = (score(g, poses, tree), *q)
        out.append((Attempt(s, matches, True, depth, method), (q, poses, tree)))
        if limit.expired():
            break
    return out, limit.hit, found_path[0] if found_path else None


def _tree_of(g: nx.Graph, poses, exact: bool = False, witness: Tree | None = None,
             score: Callable | None = None):
    """T_s of a complete stacked state: breadth-first tree of its usable hinges, or None.

    With ``exact``, of H_exact(0) and H_exact(1) the one whose tree is shallowest, grown so
    that every hinge has room (fabkit.stacking.clearance.clear_exact_tree); when that search does
    not span, the construction's own clear tree ``witness`` (if it lies in H_exact(r)).
    A tree whose hinges still share a slot, or with a 90-degree side fold hanging under its
    panels, for its actual axis face (a tree with no 90-degree 180-degree fold has the face
    "front" whatever r) is not used. With a plannability ``score`` ((graph, poses, tree) ->
    key), the thin tree is chosen by it (:func:`_thin_tree`), the exact tree takes the swaps
    that avoid turning side folds when they lower it, and of the two r the one with the lower
    score wins."""
    n = g.number_of_nodes()
    usable = usable_hinges(g, poses)
    best = None
    for r, hinges in ([(r, exact_hinges(g, poses, usable, r)) for r in (0, 1)] if exact
                      else [(None, usable)]):
        start = tree_centre(n, hinges) if len(hinges) == n - 1 else 0
        if bfs_tree(n, hinges, start) is None:
            continue
        if r is None:
            tree = _thin_tree(g, poses, hinges, best_tree(n, hinges, start), score)
        else:
            tree = clear_exact_tree(g, poses, hinges, r)
            if tree is None and witness is not None:
                edges = {(min(e), max(e)) for e in hinges}
                if all((min(e), max(e)) in edges for e in witness.edges()):
                    tree = witness
            if tree is not None and score is not None:
                # the plannability swaps inside H_exact(r): kept when they lower the score
                # and every hinge still has its own slot
                alt = chain_tree(n, hinges, tree, cost=turning_hinges(g, poses, hinges))
                if (score(g, poses, alt) < score(g, poses, tree)
                        and not conflicts(g, poses, alt.edges())
                        and not hanging_side_folds(g, poses, alt.edges())):
                    tree = alt
            if (tree is None or conflicts(g, poses, tree.edges())
                    or hanging_side_folds(g, poses, tree.edges())):
                continue
        key = (tree.depth, sum(tree.depths))
        if score is not None:
            key = (score(g, poses, tree), *key)
        if best is None or key < best[0]:
            best = (key, tree)
    if best is None:
        return None
    return poses, best[1]


MATCH_REFS = 18
"""Most reference panels :func:`_match` grows trees from (each in 4 orientations)."""


def _match(g: nx.Graph, paths, cells, n: int, exact: bool = False,
           score: Callable | None = None):
    """Grow trees from a few reference panels and orientations; the shallowest connected one.

    With ``exact``, trees are grown for both gap parities r and chosen from H_exact(r). With a
    plannability ``score``, the final thin tree is chosen by it (:func:`_thin_tree`)."""
    best = None
    # reference panels: the middle level of each pile, and a quarter and three quarters up
    refs = []
    for path in paths:
        for q in (0.5, 0.25, 0.75):
            refs.append(path[min(len(path) - 1, int(q * len(path)))])
    # a fixed work budget: 18 reference panels (every one up to k = 6 piles); with dozens of
    # piles, trying all 3 k of them cost seconds per failing construction
    layout = Layout(g, paths, cells)
    if not layout.may_connect():
        return None  # no root and orientation can grow a spanning tree: skip the 72 tries
    for r in refs[:MATCH_REFS]:
        for o, parity in [(o, p) for o in range(4) for p in ((0, 1) if exact else (None,))]:
            poses, edges = grow_tree(g, paths, cells, r, o, parity, layout=layout)
            if any(p is None for p in poses):
                continue
            hinges = usable_hinges(g, poses)
            if parity is not None:
                hinges = exact_hinges(g, poses, hinges, parity)
            tree = best_tree(n, hinges, r)
            key = (tree.depth, sum(tree.depths))
            if best is None or key < best[0]:
                best = (key, poses, tree, hinges)
        # the first two piles' reference panels usually suffice; the rest only if none connected
        if best is not None and len(refs) > 6 and r == refs[5]:
            break
    if best is None:
        return None
    _, poses, tree, hinges = best
    # the chain-aware swaps keep a thin tree's hinges; an exact tree stays as grown
    if exact:
        return poses, tree
    return poses, _thin_tree(g, poses, hinges, tree, score)


def _thin_tree(g: nx.Graph, poses, hinges, tree: Tree, score=None) -> Tree:
    """The final thin tree from the usable ``hinges``: the chain-aware swaps of ``tree``
    (fabkit.stacking.chaintree); with a plannability ``score`` ((graph, poses, tree) -> key),
    of that tree and the one whose swaps avoid turning side folds first (the chaintree
    ``cost``) the one with the lower (score, depth). Cost: one or two chain_tree runs and
    two scores."""
    n = g.number_of_nodes()
    plain = chain_tree(n, hinges, tree)
    if score is None:
        return plain
    avoid = chain_tree(n, hinges, tree, cost=turning_hinges(g, poses, hinges))
    return min((plain, avoid), key=lambda t: (score(g, poses, t), t.depth, sum(t.depths)))


def solve(
    surface: QuadSurface,
    piles: int = 2,
    grid: tuple[int, int] | None = None,
    seed: int = 0,
    time_limit: TimeLimit | float | None = None,
    progress: Progress = SILENT,
    exact: bool = False,
    workers: int = 1,
    plannable: bool = False,
) -> Stacking:
    """The library entry point: stack ``surface`` into ``piles`` piles (see solve_tree_stacking)."""
    return solve_tree_stacking(surface, piles, grid=grid, seed=seed, time_limit=time_limit,
                               progress=progress, exact=exact, workers=workers,
                               plannable=plannable)


__all__ = ["Attempt", "best_tree", "solve", "solve_tree_stacking"]
