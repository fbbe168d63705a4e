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
    g = np.arange(m + 1)
    p, q = np.meshgrid(g, g, indexing="ij")  # q along u, p along v
    pts = (c[:, None, None, 0] + q[None, :, :, None] * u[:, None, None]
           + p[None, :, :, None] * v[:, None, None])  # (F, m+1, m+1, 3) grid points
    # which vertex, edge or face of the input each grid point lies on: points are shared
    # only along the input's own topology, so vertices the voxel surface duplicated at one
    # position (its edge/corner split rule) stay apart (by position alone they merged, and
    # an edge then lay on 4 panels)
    fv = surface.faces
    nf = len(fv)
    kind = np.full((nf, m + 1, m + 1), 2)
    id1 = np.broadcast_to(np.arange(nf)[:, None, None], kind.shape).copy()
    id2 = np.full(kind.shape, -1)
    every = slice(None)
    sides = [((0, every), (0, 1)), ((every, m), (1, 2)), ((m, every), (3, 2)),
             ((every, 0), (0, 3))]  # grid row/column of each side: its two corners
    for (a, b), (s0, s1) in sides:
        kind[:, a, b] = 1
        id1[:, a, b] = np.minimum(fv[:, s0], fv[:, s1])[:, None]
        id2[:, a, b] = np.maximum(fv[:, s0], fv[:, s1])[:, None]
    for (a, b), corner in (((0, 0), 0), ((0, m), 1), ((m, m), 2), ((m, 0), 3)):
        kind[:, a, b], id1[:, a, b], id2[:, a, b] = 0, fv[:, corner], -1
    # position first: without duplicated vertices the numbering is by position, as before
    keys = np.concatenate([pts.reshape(-1, 3), kind.reshape(-1, 1), id1.reshape(-1, 1),
                           id2.reshape(-1, 1)], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    idx = inverse.reshape(nf, m + 1, m + 1)
    quads = np.stack([idx[:, :-1, :-1], idx[:, :-1, 1:], idx[:, 1:, 1:], idx[:, 1:, :-1]],
                     axis=3)  # (F, m, m, 4): panel (i, j), corners CCW as the input's
    faces = quads.reshape(-1, 4)
    verts = uniq[:, :3]
    note = f"every panel split into {m} x {m} (--subdivide {m}): {len(faces)} panels"
    return replace(surface, vertices=verts.astype(np.int64), faces=faces.astype(np.int64),
                   notes=(*surface.notes, note))


__all__ = ["MAX_SUBDIVIDE", "check_subdivide", "subdivide"]
