"""Doubled piles: an exact stacking of a model split 2 x 2, folded from a stacking of the model.

A model split by ``fabkit.surface.subdivide(surface, 2)`` is the original model with every
panel P a *block* of 2 x 2 panels. Fold every block in half across its middle, the same way
in the stacked frame for the whole pile: the block becomes two levels of a 1 x 2 (or 2 x 1)
footprint, each level one *half* of the block (two panels side by side joined by a flat side
fold, a rung). A thin stacking of the original model in k/2 piles (heights h0) so becomes a
stacking of the split model in k piles, pile pairs side by side, heights 2 h0:

- level z of the original is levels 2z (its bottom half) and 2z + 1 (its top half); the fold
  inside a block crosses the gap (2z, 2z + 1) over a flat edge, every hinge between blocks
  crosses a gap (2z + 1, 2z + 2) of odd lower level, so the stacking is exact with gap
  parity r = 1 whatever the original's corners (fabkit.stacking.exactness);
- the rungs inside the halves turn 0 degrees in the unfolding, and every level of a pile pair
  is joined across: the tree is a ladder, not the domino accordion's chain
  (fabkit.stacking.dominoes), so the motion planner's swing load (fabkit.motion.plannability)
  falls from 120-180 to 42-112 on poly100-s0 x2 (docs/benchmarks.md, plannable block).

Which half of a block lies on top is forced along a pile: with the pile's footprint half F
(the half that keeps its pose; the other is mirrored across the fold line onto it) and one
parity psi for the whole stacking, the top half of the block on original level z is F when
z + psi is even, the other half when it is odd (the facings then alternate by level, as every
valid stacking's do, Sec. 2.3). So a hinge of the original stacking survives the doubling
only where the halves it joins meet (:func:`block_rule`):

- a hinge to the next level across a side parallel to the fold line lies on one half: it
  must be the lower block's top half (a condition on z + psi and the side);
- a hinge across a side perpendicular to the fold line has a panel in each half: always;
- a side fold between piles across a boundary parallel to the fold line joins the halves on
  it: their footprints must face each other (F = the half on that boundary) and, across a
  corner, the halves must be the top ones (the side-fold rule at r = 1); a side fold across
  a perpendicular boundary needs equal footprints.

The original stacking is grown by the thin ladder (fabkit.stacking.ladder on the dual graph
with every edge flat, as the solver's thin variant) with :func:`block_rule` as its hinge
test, so every run that joins is a connected doubled stacking; the solver then chooses the
final tree from H_exact(r) of the doubled poses, with room for every hinge, as for any exact
construction. Heights: 2 h0 <= ceil(n / k) + 1 needs h0 <= (ceil(n / k) + 1) // 2, i.e. the
original piles full to ceil(n0 / k0) or nearly (n = 4 n0, k = 2 k0).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import networkx as nx
import numpy as np

from fabkit.graph import dual_graph
from fabkit.kinematics import CORNERS, Pose
from fabkit.stacking.clearance import clear_exact_tree, conflicts
from fabkit.stacking.exactness import exact_hinges, hanging_side_folds
from fabkit.stacking.hinges import usable_hinges
from fabkit.stacking.ladder import ladder_poses, thin_graph
from fabkit.surface.quad import QuadSurface

Layout = tuple[int, tuple[int, ...], int]
"""(axis, footprint half per original pile, psi) of a doubling: ``axis`` 0 folds every block
across a line parallel to y (halves by x: 0 = the lower x, 1 = the higher), 1 across a line
parallel to x (halves by y)."""

DOUBLED_MAX_PILES = 6
"""Most piles the doubling is tried for (even k only: k / 2 original piles in a row)."""

DOUBLED_PANELS = 200
"""Largest original model (panels before the split) the doubling is tried for: its thin
ladder of the original must join every panel under the block rule within the ladder's node
budget, like a Hamiltonian path with a forbidden exit at every third step. Measured, 3 seeds
of DOUBLED_RUNS runs: poly100-s0 (102 panels) and table-154 join at k = 2, 4, 6; poly250-s0
(252) and the torus at resolution 12 (384) never (0 of 6 runs at k = 2, 4 even with 50 000
nodes a run), at 4-7 s of CPU a round, so above this size it is not tried."""

DOUBLED_RUNS = 6
"""Thin ladder runs of the original model per solver round (each within the ladder's own
node budget; a run costs 0.1-0.6 s on the 102-panel poly100-s0)."""

DOUBLED_JOINS = 2
"""Joined runs after which a round stops."""


def coarse_model(surface: QuadSurface) -> QuadSurface | None:
    """The model ``surface`` was split from by ``fabkit.surface.subdivide(model, 2)``, or None
    when it is not such a split: panels 4i .. 4i + 3 must be the 2 x 2 block of one square
    (row by row from its first corner, the numbering subdivide gives), with the outer corners
    on even coordinates. The original's panel i is block i, its vertices the blocks' corner
    vertices (so vertices the voxel surface duplicated stay apart). Cost: O(n)."""
    n = surface.n_faces
    if n == 0 or n % 4:
        return None
    q = surface.faces.reshape(-1, 4, 4)  # block, sub-panel 2 p + s, corner
    # the 3 x 3 grid of a block, read twice where sub-panels share a vertex
    g00, g01, g11, g10 = q[:, 0, 0], q[:, 0, 1], q[:, 0, 2], q[:, 0, 3]
    same = ((q[:, 1, 0] == g01) & (q[:, 1, 3] == g11) & (q[:, 2, 0] == g10)
            & (q[:, 2, 1] == g11) & (q[:, 3, 0] == g11) & (q[:, 3, 3] == q[:, 2, 2])
            & (q[:, 3, 1] == q[:, 1, 2]))
    if not same.all():
        return None
    corner = np.stack([g00, q[:, 1, 1], q[:, 3, 2], q[:, 2, 3]], axis=1)  # (n/4, 4)
    v = surface.vertices
    pos = v[corner]
    if (pos % 2).any():
        return None
    # the grid's middle points: midpoints of the sides and the centre of the square
    halves = [(g01, 0, 1), (q[:, 1, 2], 1, 2), (q[:, 2, 2], 2, 3), (g10, 3, 0)]
    if not all((v[m] * 2 == pos[:, a] + pos[:, b]).all() for m, a, b in halves) or not (
            v[g11] * 4 == pos.sum(axis=1)).all():
        return None
    used, faces = np.unique(corner, return_inverse=True)
    return replace(surface, vertices=v[used] // 2, faces=faces.reshape(-1, 4))


def layouts(k0: int) -> list[tuple[tuple[int, int], Layout]]:
    """((W, D) original grid, layout) of every doubling of ``k0`` original piles the solver
    tries: one pile (either axis and footprint), two piles side by side with their footprints
    facing (a 2 x 2 grid of piles), and k0 piles in a row folded across the row (one
    footprint for all: a 2 k0 x 1 row); each with psi = 0 and 1. Cost: O(1)."""
    out: list[tuple[tuple[int, int], Layout]] = []
    for psi in (0, 1):
        if k0 == 1:
            out += [((1, 1), (axis, (f,), psi)) for axis in (0, 1) for f in (0, 1)]
            continue
        if k0 == 2:
            out.append(((2, 1), (0, (1, 0), psi)))
        out += [((k0, 1), (1, (f,) * k0, psi)) for f in (0, 1)]
    return out


def block_rule(graph0: nx.Graph, cells: Sequence[tuple[int, int]],
               layout: Layout) -> Callable[[int, Pose, int, Pose, int], bool]:
    """The hinge test (module doc) of an original stacking to be doubled with ``layout`` on
    the piles ``cells``, in the form of ``ladder_poses(allowed=...)``: (parent, its pose,
    child, its pose, the parent side's grid direction j) -> whether the hinge survives.
    ``graph0``: the original's dual graph (for the corners). Cost: O(1) per call."""
    axis, feet, psi = layout
    foot = dict(zip(cells, feet, strict=True))
    # grid directions (kinematics.DIRECTIONS) of the sides parallel to the fold line: the
    # one towards half 1, the one towards half 0
    towards = (1, 3) if axis == 0 else (2, 0)

    def top(c: tuple[int, int], z: int) -> int:
        return foot[c] if (z + psi) % 2 == 0 else 1 - foot[c]

    def allowed(u: int, pu: Pose, w: int, pw: Pose, j: int) -> bool:
        c = (pu.x, pu.y)
        if pu.z != pw.z:  # to the next level: on the lower block's top half
            return j not in towards or top(c, min(pu.z, pw.z)) == (1 if j == towards[0] else 0)
        c2 = (pw.x, pw.y)
        if j not in towards:
            return foot[c] == foot[c2]
        half = 1 if j == towards[0] else 0
        if foot[c] != half or foot[c2] != 1 - half:
            return False
        # across a corner only between top halves (the side-fold rule at r = 1)
        return graph0.edges[u, w]["dihedral"] == 0 or top(c, pu.z) == foot[c]

    return allowed


def doubled_poses(poses0: Sequence[Pose], layout: Layout) -> list[Pose]:
    """The split model's poses (panel 4 i + 2 p + s is sub-square (p, s) of original panel i)
    when every block of the original stacked state ``poses0`` is folded in half by
    ``layout`` (module doc; piles by their cells in (y, x) order get the footprints). Cells
    are shifted so the lowest is (0, 0). Cost: O(n)."""
    axis, feet, psi = layout
    cells = sorted({(p.x, p.y) for p in poses0}, key=lambda c: (c[1], c[0]))
    foot = dict(zip(cells, feet, strict=True))
    out: list[tuple[int, int, int, int, int]] = []
    for p in poses0:
        c = [np.array(CORNERS[(p.o + p.f * i) % 4]) for i in range(4)]
        f0 = foot[(p.x, p.y)]
        top = f0 if (p.z + psi) % 2 == 0 else 1 - f0
        for row in (0, 1):
            for col in (0, 1):
                # the sub-square's cell in the panel's 2 x 2: floor of twice its centre
                sx, sy = (4 * c[0] + (2 * col + 1) * (c[1] - c[0])
                          + (2 * row + 1) * (c[3] - c[0])) // 2
                half = int(sx if axis == 0 else sy)
                o, f = p.o, p.f
                if half != f0:  # mirrored across the fold line onto the footprint
                    if axis == 0:
                        sx, o = 1 - sx, (1 - p.o) % 4
                    else:
                        sy, o = 1 - sy, (3 - p.o) % 4
                    f = -p.f
                out.append((2 * p.x + int(sx), 2 * p.y + int(sy),
                            2 * p.z + (1 if half == top else 0), o, f))
    x0 = min(t[0] for t in out)
    y0 = min(t[1] for t in out)
    return [Pose(x - x0, y - y0, z, o, f) for x, y, z, o, f in out]


def doubled_stackings(graph: nx.Graph, coarse: QuadSurface, k: int, seed: int = 0,
                      runs: int = DOUBLED_RUNS) -> list[list[Pose]]:
    """Stacked states (poses of the split model whose dual graph is ``graph``) of k piles
    doubled from thin ladder runs of its original ``coarse`` (:func:`coarse_model`) in k / 2
    piles with the :func:`block_rule` of a layout: ``runs`` runs, layouts taken in turn from
    a ``seed``-chosen one, start panels and turns from ``seed``, at most DOUBLED_JOINS joined.
    [] for odd k, k above DOUBLED_MAX_PILES or an original above DOUBLED_PANELS panels.
    Every state is exact at r = 1, within ceil(n / k) + 1 levels and has a tree with room for
    every hinge (:func:`has_exact_tree`); the caller chooses its tree. Deterministic (work
    budgets only). Cost: ``runs`` ladder runs of the original (its default node budget
    each) and O(n) per joined run."""
    n = graph.number_of_nodes()
    if k % 2 or not 2 <= k <= DOUBLED_MAX_PILES or coarse.n_faces > DOUBLED_PANELS:
        return []
    k0 = k // 2
    g0 = dual_graph(coarse)
    n0 = g0.number_of_nodes()
    h0 = (-(-n // k) + 1) // 2
    if h0 * k0 < n0:
        return []
    thin = thin_graph(g0)
    options = layouts(k0)
    rng = np.random.default_rng(seed)
    first = int(rng.integers(len(options)))
    out: list[list[Pose]] = []
    for a in range(runs):
        (w, d), layout = options[(first + a) % len(options)]
        cells = [(x, y) for y in range(d) for x in range(w)][:k0]
        run = ladder_poses(thin, cells, h0, 0, seed=seed + a, start=int(rng.integers(n0)),
                           orientation=a % 4, allowed=block_rule(g0, cells, layout))
        if run is None:
            continue
        poses = doubled_poses(run[0], layout)
        if not has_exact_tree(graph, poses):
            continue
        out.append(poses)
        if len(out) >= DOUBLED_JOINS:
            break
    return out


def has_exact_tree(graph: nx.Graph, poses: Sequence[Pose]) -> bool:
    """Does the doubled state ``poses`` have an exact tree at r = 1 with room for every hinge
    (stacked and folded slots) and no hanging side fold: the clear tree of H_exact(1)
    (fabkit.stacking.clearance.clear_exact_tree, the solver's own)? Cost: O(n + |E|)."""
    n = graph.number_of_nodes()
    hinges = exact_hinges(graph, poses, usable_hinges(graph, poses), 1)
    if len(hinges) < n - 1:
        return False
    tree = clear_exact_tree(graph, poses, hinges, 1)
    return tree is not None and not conflicts(graph, poses, tree.edges()) \
        and not hanging_side_folds(graph, poses, tree.edges())


__all__ = ["DOUBLED_JOINS", "DOUBLED_MAX_PILES", "DOUBLED_PANELS", "DOUBLED_RUNS", "Layout",
           "block_rule", "coarse_model", "doubled_poses", "doubled_stackings", "has_exact_tree",
           "layouts"]
