"""The result of motion planning: an unfolding as frames of hinge angles and steps for a person.

A :class:`Plan` is what ``unfold.json`` (``fabkit.unfold/1``) holds, in memory: the root, the
hinges in column order (name, parent, child, axis in stacked coordinates), the frames (degrees,
turned from the stacked state; frame 0 all zeros, the last the shape) and the numbered steps,
each a sentence and the frame range it covers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class PlanHinge:
    """One hinge column: its name, parent and child panel names, axis (two stacked points)."""

    name: str
    parent: str
    child: str
    axis: tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class PlanStep:
    """One instruction: ``text`` for a person, frames ``start``..``end`` (inclusive)."""

    text: str
    start: int
    end: int


@dataclass
class Plan:
    """An unfolding: bodies (name, carrier panel name), hinges, steps and frames (N, H) degrees."""

    root: str
    bodies: list[tuple[str, str]]
    hinges: list[PlanHinge]
    steps: list[PlanStep]
    frames: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(len(self.frames))


@dataclass(frozen=True)
class Blocker:
    """Where a hinge cannot turn further: the hinge, the angle reached and the colliding pair."""

    hinge: str
    angle: float  # degrees turned from the stacked state where the first collision is
    target: float  # degrees it has to reach
    pair: tuple[str, str]
    volume: float  # mm^3 of the intersection there

    def line(self) -> str:
        if not self.pair[0]:
            return (f"{self.hinge} not opened: the work budget ran out at {self.angle:.0f} of "
                    f"{self.target:.0f} degrees")
        return (f"{self.hinge} blocked at {self.angle:.0f} of {self.target:.0f} degrees: "
                f"{self.pair[0]} x {self.pair[1]} overlap {self.volume:.3g} mm^3")
