"""Rigid tree kinematics of an unfolding (``fabkit.unfold/1``): hinge angles -> panel motions.

The root is fixed; a child panel's motion is its parent's motion composed with the rotation
about its hinge axis, the axis given in stacked world coordinates and carried by the parent:
``M_child = M_parent @ R(axis, angle)``. A body moves with its carrier panel: its pose at a
frame is ``M_carrier @ T_stacked``. This is the contract of ``../shared/spec/unfold-format.md``;
the planner, the writer, the replay check and the report viewer all use it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fabkit.kinematics import axis_rotations
from fabkit.tree import breadth_first


def rotation(point: np.ndarray, direction: np.ndarray, angle: float) -> np.ndarray:
    """4x4 rotation by ``angle`` radians about the line through ``point`` along ``direction``
    (right-hand rule)."""
    return axis_rotations(np.asarray(point, float), np.asarray(direction, float),
                          np.array(float(angle)))


@dataclass(frozen=True)
class HingeTree:
    """The hinges of an unfolding as a rooted tree of panels.

    ``parent[h]``, ``child[h]``: panel indices of hinge h (the column order of the frames);
    ``point[h]``, ``direction[h]``: its axis in stacked coordinates; ``order``: hinge indices
    breadth-first from the root (a parent's hinge before its children's)."""

    n_panels: int
    root: int
    parent: np.ndarray
    child: np.ndarray
    point: np.ndarray
    direction: np.ndarray
    order: tuple[int, ...]

    @staticmethod
    def build(n_panels: int, root: int, parent: Sequence[int], child: Sequence[int],
              point: np.ndarray, direction: np.ndarray) -> HingeTree:
        """The tree, or ValueError naming what is not a tree rooted at ``root``."""
        parent_a = np.asarray(parent, dtype=np.int64)
        child_a = np.asarray(child, dtype=np.int64)
        by_parent: list[list[int]] = [[] for _ in range(n_panels)]
        seen_child = np.full(n_panels, -1, dtype=np.int64)
        for h, (p, c) in enumerate(zip(parent_a.tolist(), child_a.tolist(), strict=True)):
            if c == root:
                raise ValueError(f"hinge {h} has the root as its child")
            if seen_child[c] >= 0:
                raise ValueError(f"panel {c} is the child of two hinges ({seen_child[c]}, {h})")
            seen_child[c] = h
            by_parent[p].append(h)
        # one breadth-first search (fabkit.tree), a parent's hinges in column order
        kids = [[int(child_a[h]) for h in hs] for hs in by_parent]
        reached = breadth_first(kids, root)[0]
        order = [int(seen_child[c]) for c in reached[1:]]
        if len(reached) != n_panels or len(order) != len(parent_a):
            missing = sorted(set(range(n_panels)) - set(reached))
            raise ValueError(f"the hinges do not join every panel to the root (unreached: "
                             f"{missing[:5]})")
        return HingeTree(n_panels, root, parent_a, child_a, np.asarray(point, float),
                         np.asarray(direction, float), tuple(order))

    def motions(self, angles: np.ndarray) -> np.ndarray:
        """(F, 4, 4) motion of every panel from the stacked state for hinge ``angles`` (H,)
        radians. Cost: O(F)."""
        ang = np.asarray(angles, dtype=float)
        rots = axis_rotations(self.point, self.direction, ang)  # (H, 4, 4)
        out = np.empty((self.n_panels, 4, 4))
        out[self.root] = np.eye(4)
        for h in self.order:
            out[self.child[h]] = out[self.parent[h]] @ rots[h]
        return out

    def motions_many(self, angles: np.ndarray) -> np.ndarray:
        """(N, F, 4, 4) panel motions for N rows of hinge angles (N, H) radians, vectorised
        over the rows. Cost: O(N F)."""
        ang = np.asarray(angles, dtype=float)
        rots = axis_rotations(self.point[None], self.direction[None], ang)  # (N, H, 4, 4)
        out = np.empty((len(ang), self.n_panels, 4, 4))
        out[:, self.root] = np.eye(4)
        for h in self.order:
            out[:, self.child[h]] = out[:, self.parent[h]] @ rots[:, h]
        return out

    def pieces(self, cut: np.ndarray) -> np.ndarray:
        """Per panel, the number of its piece when the tree is cut at the hinges ``cut`` (bool
        per hinge): panels of one piece keep their relative placements while those hinges
        turn, panels of two pieces do not. Pieces are numbered in breadth-first order from
        the root's (0). Cost: O(F)."""
        piece = np.zeros(self.n_panels, np.int64)
        k = 0
        for h in self.order:
            if cut[h]:
                k += 1
                piece[self.child[h]] = k
            else:
                piece[self.child[h]] = piece[self.parent[h]]
        return piece

    def subtree_panels(self) -> list[np.ndarray]:
        """Per hinge, the panels that turn with it (its child and the child's descendants)."""
        kids: list[list[int]] = [[] for _ in range(self.n_panels)]
        for h in self.order:
            kids[int(self.parent[h])].append(int(self.child[h]))
        out: list[np.ndarray] = []
        memo: dict[int, np.ndarray] = {}
        for h in reversed(self.order):
            c = int(self.child[h])
            parts = [np.array([c])] + [memo[k] for k in kids[c]]
            memo[c] = np.concatenate(parts)
        for h in range(len(self.parent)):
            out.append(np.sort(memo[int(self.child[h])]))
        return out
