"""Pile numbers and pile colours, the one definition every output uses.

A pile is an occupied cell of the stacked state (paper Sec. 2.2). Piles are indexed from 0 in
the code, in (x, y) order of their cells (x first, then y), the order of ``pile_heights`` in the
metrics; every output a person reads (BOM, STEP part names, pictures, report, command) shows
``pile_number(index)`` = index + 1, and colours pile ``index`` with ``pile_rgb(index)``.
A hinge body takes the colour of its parent panel's pile; bridges (side folds) in pictures are
drawn in ``BRIDGE_HEX``.
"""

from __future__ import annotations

import colorsys

import numpy as np

TAB10 = ("#4e79a7", "#f28e2b", "#59a14f", "#b07aa1", "#76b7b2", "#edc948", "#9c755f",
         "#ff9da7", "#86bcb6", "#bab0ac")
"""Qualitative colours of the first ten piles (Tableau 10 without red, kept for bridges)."""
BRIDGE_HEX = "#d62728"


def pile_index(stacking) -> tuple[np.ndarray, np.ndarray]:
    """(F,) pile index (from 0) of each panel and (k, 2) the piles' cells in (x, y) order.

    ``stacking``: a Stacking or its (F, 4, 3) stacked state. Cost: O(F log F)."""
    stacked = getattr(stacking, "stacked", stacking)
    cells = np.asarray(stacked)[:, :, :2].min(axis=1).astype(np.int64)
    if len(cells) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2), dtype=np.int64)
    uniq, inv = np.unique(cells, axis=0, return_inverse=True)
    return inv.reshape(-1).astype(np.int64), uniq


def pile_number(index: int) -> int:
    """The number a person reads for pile ``index``: piles are numbered from 1."""
    return int(index) + 1


def pile_rgb(index: int) -> tuple[float, float, float]:
    """RGB in 0..1 of pile ``index``: Tableau 10, then golden-ratio hues. Deterministic."""
    if index < len(TAB10):
        h = TAB10[index].lstrip("#")
        return tuple(int(h[j:j + 2], 16) / 255 for j in (0, 2, 4))  # type: ignore[return-value]
    hue = (0.11 + index * 0.618033988749895) % 1.0
    light = (0.52, 0.66, 0.42)[index % 3]
    return tuple(colorsys.hls_to_rgb(hue, light, 0.62))  # type: ignore[return-value]


def pile_hex(index: int) -> str:
    """"#RRGGBB" of pile ``index`` (the same colour as :func:`pile_rgb`)."""
    return "#{:02X}{:02X}{:02X}".format(*(round(255 * c) for c in pile_rgb(index)))


def palette(k: int) -> np.ndarray:
    """(k, 3) RGB in 0..1 of piles 0..k-1 (rows of :func:`pile_rgb`)."""
    return np.asarray([pile_rgb(i) for i in range(k)], dtype=float).reshape(-1, 3)


__all__ = ["BRIDGE_HEX", "TAB10", "palette", "pile_hex", "pile_index",
           "pile_number", "pile_rgb"]
