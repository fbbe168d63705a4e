"""Exactness of the thick folded shape as a level-parity rule (docs: EXACTNESS analysis).

A thick 180-degree hinge has its axis g/2 beyond the panels' front faces when it is a valley
and beyond their back faces when it is a mountain. Across a 90-degree model corner the folded
shape is exact only if every such hinge has its axis on the same face, so:

    exact  <=>  the 180-degree tree hinges whose model dihedral is +-90 are all valley or
                all mountain (flat hinges and side folds may be anything).

Parity theorem. In any valid stacking f = sigma * (-1)^z for one global sigma (a side fold
keeps z and f; a 180-degree fold changes z by 1 and flips f -- paper Sec. 2.3, Eq. 3 and 5),
and a 180-degree hinge across the level gap (z, z + 1) is a valley iff the lower panel faces
up. Hence exact <=> every 90-degree 180-degree tree hinge crosses a gap whose lower level z
has one parity r. With poses fixed, the usable hinges H (fabkit.stacking.hinges) shrink to

    H_exact(r) = H minus the 90-degree hinges across gaps of the other parity,

and any spanning tree of H_exact(r) is an exact stacking. The axis face of a stacking is the
fold of its 90-degree 180-degree hinges (valley: front, mountain: back; none: front).

Side-fold rule (printable without support). A side fold across a 90-degree corner must put its
axis on the axis face too (kinematics.hinge_side), g/2 beyond that face of its two panels. On a
panel whose axis face is down in the stack the axis lies in the gap below the panel, so both
panels' knuckles hang under their level over the gap between the cells (islands for FDM,
checks/printable.py), and on level 0 they reach g/2 + knuckle radius under the bed. A panel's
axis face is up iff F * f > 0, with F = +1 for the front face; F = sigma * (-1)^r and
f = sigma * (-1)^z give F * f = (-1)^(z + r), so

    a 90-degree side fold on level z hangs  <=>  z % 2 != r,

the same parity as the gaps: on levels of parity r a panel may cross corners up and sideways,
on the other levels only down (to the level below, across a gap of parity r). H_exact(r) drops
those side folds as well, so every tree the exact search chooses from it is printable there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx

from fabkit.kinematics import Pose, axis_face, folds_from_poses, poses_of
from fabkit.stacking.model import Stacking


def is_corner(graph: nx.Graph, u: int, w: int) -> bool:
    """True when mesh neighbours u, w meet at a 90-degree (convex or concave) model corner."""
    return graph.edges[u, w]["dihedral"] != 0


def gap_parity(poses: Sequence[Pose], u: int, w: int) -> int | None:
    """Parity of the lower level of the gap a 180-degree hinge u-w crosses; None for a side
    fold (same level)."""
    zu, zw = poses[u].z, poses[w].z
    if zu == zw:
        return None
    return min(zu, zw) % 2


def step_allowed(graph: nx.Graph, u: int, w: int, lower_level: int, r: int) -> bool:
    """May mesh neighbours u, w be a 180-degree hinge across the gap above ``lower_level`` in
    an exact stacking of parity ``r``? Flat edges always; 90-degree edges at parity r only."""
    return lower_level % 2 == r or not is_corner(graph, u, w)


def side_allowed(graph: nx.Graph, u: int, w: int, level: int, r: int) -> bool:
    """May mesh neighbours u, w on ``level`` be a side fold in an exact stacking of parity
    ``r`` whose hinge prints (module doc, side-fold rule)? Flat edges always; 90-degree edges
    only on levels of parity r, where the panels' axis face is up."""
    return level % 2 == r or not is_corner(graph, u, w)


def exact_hinges(graph: nx.Graph, poses: Sequence[Pose], hinges: Sequence[tuple[int, int]],
                 r: int) -> list[tuple[int, int]]:
    """H_exact(r): the usable ``hinges`` minus the 90-degree ones across gaps of parity != r
    and the 90-degree side folds on levels of parity != r (their knuckles would hang under
    the panels). Cost: O(|hinges|).
    """
    out = []
    for u, w in hinges:
        p = gap_parity(poses, u, w)
        if p is None:
            p = poses[u].z % 2
        if p == r or not is_corner(graph, u, w):
            out.append((u, w))
    return out


def hanging_side_folds(graph: nx.Graph, poses: Sequence[Pose],
                       edges: Sequence[tuple[int, int]],
                       face: str | None = None) -> list[tuple[int, int]]:
    """The tree ``edges`` (parent, child) that are 90-degree side folds on panels whose axis
    ``face`` (default: the one the tree's own folds give, kinematics.axis_face) is down in the
    stack: their knuckles hang under the panels (module doc, side-fold rule).
    Cost: O(len(edges))."""
    if face is None:
        folds = folds_from_poses(poses, edges)
        face = axis_face(graph, [(p, c, f) for (p, c), f in zip(edges, folds, strict=True)])
    out = []
    for u, w in edges:
        pu = poses[u]
        if pu.z == poses[w].z and is_corner(graph, u, w) and (face == "front") != (pu.f > 0):
            out.append((u, w))
    return out


@dataclass(frozen=True)
class Exactness:
    """What a stacking's tree does across 90-degree corners.

    ``valley`` / ``mountain``: tree hinges with model dihedral +-90 folded valley / mountain
    in the stacked state; ``side``: 90-degree tree hinges that are side folds. ``exact`` when
    valley or mountain is zero. ``axis_face``: "front" (valley, or none) or "back" (mountain);
    for a mixed tree the majority's face (ties: front). ``wrong``: the (parent, child) hinges
    of the minority, whose axes cannot sit on the axis face. ``hanging``: the 90-degree side
    folds on panels whose axis face is down (their knuckles hang under the panels: the
    side-fold rule; the exact solver returns none).
    """

    exact: bool
    axis_face: str
    valley: int
    mountain: int
    side: int
    wrong: tuple[tuple[int, int], ...]
    hanging: tuple[tuple[int, int], ...] = ()

    def as_dict(self) -> dict:
        """JSON-ready form (for run.json and ``fabkit verify --json``)."""
        return {"exact": self.exact, "axis_face": self.axis_face, "valley_90": self.valley,
                "mountain_90": self.mountain, "side_90": self.side,
                "wrong_hinges": [list(h) for h in self.wrong],
                "hanging_side_90": [list(h) for h in self.hanging]}

    def line(self) -> str:
        """One human line: exact or not, the axis face and the counts."""
        if self.exact:
            return (f"exact: yes (axis face {self.axis_face}; 90-degree hinges: "
                    f"{self.valley} valley, {self.mountain} mountain, {self.side} side, "
                    f"{len(self.hanging)} of them hanging under their panels)")
        return (f"exact: no ({self.valley} valley and {self.mountain} mountain 90-degree "
                f"hinges; {len(self.wrong)} cannot sit on the {self.axis_face} face)")


def exactness(st: Stacking, graph: nx.Graph | None = None) -> Exactness:
    """The exactness of ``st`` from its data alone (model corners and hinge folds). Cost: O(n)."""
    from fabkit.graph import dual_graph

    g = dual_graph(st.surface) if graph is None else graph
    by_fold: dict[str, list[tuple[int, int]]] = {"valley": [], "mountain": [], "side": []}
    for h in st.hinges:
        if g.has_edge(h.parent, h.child) and is_corner(g, h.parent, h.child):
            by_fold[h.fold].append((h.parent, h.child))
    nv, nm = len(by_fold["valley"]), len(by_fold["mountain"])
    face = axis_face(g, [(h.parent, h.child, h.fold) for h in st.hinges
                         if g.has_edge(h.parent, h.child)])
    wrong = by_fold["valley"] if face == "back" else by_fold["mountain"]
    try:
        poses = poses_of(st.stacked)
    except ValueError:  # not stacked squares: verify says so; nothing to say about sides
        poses = None
    hanging = () if poses is None else tuple(
        (p, c) for p, c in by_fold["side"] if (face == "front") != (poses[p].f > 0))
    return Exactness(nv == 0 or nm == 0, face, nv, nm, len(by_fold["side"]), tuple(wrong),
                     hanging)


__all__ = ["Exactness", "exact_hinges", "exactness", "gap_parity", "hanging_side_folds",
           "is_corner", "side_allowed", "step_allowed"]
