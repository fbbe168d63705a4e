"""Built-in models: the paper's test shapes (Sec. 5, Fig. 12-15) as voxel surfaces.

Each model is named ``<kind>-<number of faces>`` and is one connected piece whose dual graph
has a Hamiltonian path. Everything is built from integer voxel lists (the fish from an
implicit function sampled at voxel centres), so every build is deterministic and fast
(well under 0.2 s each).

========== ===== ==========================================================================
name       faces shape
========== ===== ==========================================================================
l-14       14    three voxels in an L
donut-32   32    a 3x3 ring of 8 voxels (a hole through the middle)
mountain-34 34   a 3x3x1 slab with one cube on top of the centre
panel-81   81    an open flat 9x9 panel, one layer of faces, front up (+z)
table-154  154   an 8x5x1 top on four 1x1 legs 3 high
tower-462  462   a 5x5 tower 19 high with 8 merlons on top
fish-852   852   an ellipsoid body (23 x 6 x 11) with a fan tail, from an implicit function
table-1964 1964  a 28x25x2 top on four 2x2 legs 11 high
========== ===== ==========================================================================
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fabkit.errors import InputError
from fabkit.surface.quad import QuadSurface
from fabkit.surface.voxels import surface_from_voxels


def _box(x0: int, x1: int, y0: int, y1: int, z0: int, z1: int) -> np.ndarray:
    """Voxels of the half-open box [x0, x1) x [y0, y1) x [z0, z1) as (N, 3) int."""
    g = np.mgrid[x0:x1, y0:y1, z0:z1].reshape(3, -1).T
    return g.astype(np.int64)


def _voxels(*parts: np.ndarray) -> np.ndarray:
    return np.unique(np.concatenate(parts), axis=0)


def _l14() -> np.ndarray:
    return np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0)], dtype=np.int64)


def _donut32() -> np.ndarray:
    ring = [(x, y, 0) for x in range(3) for y in range(3) if (x, y) != (1, 1)]
    return np.array(ring, dtype=np.int64)


def _mountain34() -> np.ndarray:
    return _voxels(_box(0, 3, 0, 3, 0, 1), np.array([(1, 1, 1)]))


def _table(width: int, depth: int, top: int, leg: int, height: int) -> np.ndarray:
    """A top ``width x depth x top`` on four ``leg x leg`` legs ``height`` high at the corners."""
    parts = [_box(0, width, 0, depth, height, height + top)]
    for x in (0, width - leg):
        for y in (0, depth - leg):
            parts.append(_box(x, x + leg, y, y + leg, 0, height))
    return _voxels(*parts)


def _tower462() -> np.ndarray:
    w, h = 5, 19
    merlons = [(x, y, h) for x in range(w) for y in range(w)
               if (x in (0, w - 1) or y in (0, w - 1)) and (x + y) % 2 == 0]
    return _voxels(_box(0, w, 0, w, 0, h), np.array(merlons, dtype=np.int64))


def _fish852() -> np.ndarray:
    """Fish along x (head at +x), thickness along y, height along z.

    Body: the ellipsoid (x/11.5)^2 + (y/3)^2 + (z/5.5)^2 <= 1; tail: the fan |z| <= 0.9 u,
    |y| <= 1 for u = -x - 9.5 >= 0 and x >= -16.5. A voxel is filled when its centre is inside.
    """
    a, b, h, tail = 11.5, 3.0, 5.5, 5.0
    x, y, z = np.mgrid[-18:13, -4:4, -9:9] + 0.5
    body = (x / a) ** 2 + (y / b) ** 2 + (z / h) ** 2 <= 1.0
    u = -x - a + 2.0
    fin = (u >= 0) & (x >= -a - tail) & (np.abs(z) <= 0.9 * u) & (np.abs(y) <= 1.0)
    idx = np.argwhere(body | fin)
    return (idx - idx.min(axis=0)).astype(np.int64)


def _panel81() -> QuadSurface:
    n = 9
    verts = np.array([(x, y, 0) for y in range(n + 1) for x in range(n + 1)], dtype=np.int64)
    faces = [(y * (n + 1) + x, y * (n + 1) + x + 1, (y + 1) * (n + 1) + x + 1,
              (y + 1) * (n + 1) + x) for y in range(n) for x in range(n)]
    return QuadSurface("panel-81", verts, np.array(faces, dtype=np.int64))


@dataclass(frozen=True)
class ModelInfo:
    """A registry entry: ``build()`` returns the voxels (N, 3) or a finished surface."""

    name: str
    faces: int
    description: str
    build: Callable[[], np.ndarray | QuadSurface]


MODELS: dict[str, ModelInfo] = {m.name: m for m in (
    ModelInfo("l-14", 14, "three voxels in an L", _l14),
    ModelInfo("donut-32", 32, "3x3 ring of 8 voxels (a hole through it)", _donut32),
    ModelInfo("mountain-34", 34, "3x3x1 slab with one cube on top", _mountain34),
    ModelInfo("panel-81", 81, "open flat 9x9 panel, one layer of faces, front up", _panel81),
    ModelInfo("table-154", 154, "8x5 top on four legs 3 high",
              lambda: _table(8, 5, 1, 1, 3)),
    ModelInfo("tower-462", 462, "5x5 tower 19 high with 8 merlons", _tower462),
    ModelInfo("fish-852", 852, "fish: ellipsoid body and fan tail (implicit function)",
              _fish852),
    ModelInfo("table-1964", 1964, "28x25x2 top on four 2x2 legs 11 high",
              lambda: _table(28, 25, 2, 2, 11)),
)}
"""Registry of the built-in models by name, smallest first."""


def model(name: str) -> QuadSurface:
    """Return a fresh :class:`QuadSurface` of the built-in model ``name``. Cost: O(voxels).

    Raises :class:`InputError` (with the closest names) for an unknown name.
    """
    info = MODELS.get(name)
    if info is None:
        raise InputError(unknown_model(name))
    built = info.build()
    if isinstance(built, QuadSurface):
        return built
    return surface_from_voxels(built, name)


def unknown_model(source: str) -> str:
    """The one-line message for a name that is no file and no built-in model: the closest
    model names (by spelling, then of the same kind), else all of them."""
    names = sorted(MODELS)
    close = difflib.get_close_matches(source.lower(), names, n=3, cutoff=0.4)
    kind = source.lower().split("-")[0]
    close += [n for n in names if n.split("-")[0] == kind and n not in close]
    hint = f"closest models: {', '.join(close)}" if close else f"models: {', '.join(names)}"
    return (f"{source}: no such file and no built-in model of that name; {hint} "
            "(list them with 'fabkit models')")


def list_models() -> list[tuple[str, int, str]]:
    """Return (name, faces, description) of every built-in model, smallest first."""
    return [(m.name, m.faces, m.description) for m in MODELS.values()]
