"""Finer panels on the same shape: every panel split into m x m panels.

A model's panels tile it into facets (maximal flat regions). A facet of odd size has no
dominoes, and a thick stacking that closes exactly across 90-degree corners needs them
(fabkit.stacking.exactness, fabkit.stacking.dominoes): one vertical run of a pile visits each
facet an even number of times between two corner steps. Splitting every panel into 2 x 2
makes every facet hold 4 x its panels, an even number, without changing the shape: the same
surface, tiled by panels of half the edge (paper Sec. 2.1 only asks for identical squares).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from fabkit.errors import InputError
from fabkit.surface.quad import QuadSurface

MAX_SUBDIVIDE = 4
"""Largest m accepted (m^2 panels per panel)."""


def check_subdivide(m: int) -> None:
    """Raise InputError (one line) unless ``m`` is a whole number in 1..MAX_SUBDIVIDE."""
    if not (isinstance(m, int) and not isinstance(m, bool) and 1 <= m <= MAX_SUBDIVIDE):
        raise InputError(f"--subdivide {m}: must be a whole number from 1 to {MAX_SUBDIVIDE}")


def subdivide(surface: QuadSurface, m: int) -> QuadSurface:
    """``surface`` with every panel split into ``m`` x ``m`` unit panels (coordinates scaled
    by ``m``), faces kept counter-clockwise from the front. Panel i becomes panels
    m^2 i .. m^2 i + m^2 - 1, row by row from its first corner, so the numbering follows the
    input's. ``m`` = 1 returns ``surface`` itself. Raises InputError for m outside
    1..MAX_SUBDIVIDE. Cost: O(F m^2).
    """
    check_subdivide(m)
    if m == 1:
        return surface
    c = surface.corners() * m  # (F, 4, 3)
    u = (c[:, 1] - c[:, 0]) // m  # unit step along the first side
    v = (c[:, 3] - c[:, 0]) // m  # unit step along the last side
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")  # j along u, i along v
    base = (c[:, None, None, 0] + j[None, :, :, None] * u[:, None, None]
            + i[None, :, :, None] * v[:, None, None])  # (F, m, m, 3) first corner of each
    quads = np.stack([base, base + u[:, None, None], base + u[:, None, None] + v[:, None, None],
                      base + v[:, None, None]], axis=3)  # (F, m, m, 4, 3)
    pts = quads.reshape(-1, 3)
    verts, inverse = np.unique(pts, axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 4)
    note = f"every panel split into {m} x {m} (--subdivide {m}): {len(faces)} panels"
    return replace(surface, vertices=verts.astype(np.int64), faces=faces.astype(np.int64),
                   notes=(*surface.notes, note))


__all__ = ["MAX_SUBDIVIDE", "check_subdivide", "subdivide"]
