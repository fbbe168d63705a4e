"""The stacking <G, T_s, Q_s> as one small object (paper Sec. 2.2; spec ``fabkit.stacking/1``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from fabkit.surface.quad import QuadSurface
from fabkit.tree import Tree

FOLDS = ("valley", "mountain", "side")


@dataclass(frozen=True)
class Hinge:
    """One edge of the stackable unfolding T_s with its stacked-state fold q."""

    parent: int
    child: int
    fold: str  # "valley" (q = -pi), "mountain" (q = +pi) or "side" (q = 0)


@dataclass(frozen=True, eq=False)
class Stacking:
    """A stacking: the surface, the hinge tree from ``root`` and the stacked state.

    ``stacked`` is (F, 4, 3) int: the stacked positions of each face's vertices, in face order
    (z is the level). ``metrics`` holds the figures of merit that do not vary between runs.
    """

    surface: QuadSurface
    root: int
    hinges: tuple[Hinge, ...]
    stacked: np.ndarray
    metrics: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "stacked", np.asarray(self.stacked, dtype=np.int64))

    @property
    def n(self) -> int:
        return self.surface.n_faces

    @cached_property
    def tree(self) -> Tree:
        """T_s as a :class:`~fabkit.tree.Tree` with its folds (ValueError if the hinges are
        not one tree from the root). Cost: O(n), once."""
        return Tree.from_hinges(self.n, self.root, self.hinges)

    def cells(self) -> np.ndarray:
        """(F, 2) stacked cell (min x, min y) of each panel."""
        return self.stacked[:, :, :2].min(axis=1)

    def levels(self) -> np.ndarray:
        """(F,) stacked level of each panel."""
        return self.stacked[:, 0, 2]
