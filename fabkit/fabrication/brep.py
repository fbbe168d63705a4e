"""Evaluator 2 of the part descriptions (fabkit.fabrication.csg): exact B-rep solids.

:func:`to_solid` turns the same description that :func:`csg.to_manifold` meshes into a
build123d / OpenCascade solid with the same planar faces (prisms stay polygons, so the STEP
solid is the checked solid). build123d is imported only here (slow to import).
"""

from __future__ import annotations

import numpy as np
from build123d import Face, Location, Plane, Solid, Wire
from OCP.gp import gp_Trsf

from fabkit.fabrication.csg import Box, Difference, Moved, Node, Prism, Union


def location(m) -> Location:
    """build123d Location of a rigid 4x4 (or 3x4) transform."""
    t = gp_Trsf()
    a = np.asarray(m, float)[:3, :4]
    t.SetValues(*a.ravel().tolist())
    return Location(t)


def _single(shape):
    solids = shape.solids()
    return solids[0] if len(solids) == 1 else shape


def to_solid(node: Node):
    """The build123d solid of ``node``. Cost: one OCC boolean per Union/Difference."""
    if isinstance(node, Box):
        lo, hi = np.asarray(node.lo), np.asarray(node.hi)
        return Solid.make_box(*(hi - lo).tolist(), Plane(origin=tuple(lo.tolist())))
    if isinstance(node, Prism):
        wire = Wire.make_polygon([(u, v, node.z0) for u, v in node.outline])
        return Solid.extrude(Face(wire), (0.0, 0.0, node.z1 - node.z0))
    if isinstance(node, Moved):
        m = np.reshape(node.matrix, (3, 4)).copy()
        shape = to_solid(node.node)
        if np.linalg.det(m[:, :3]) < 0:
            # OCC locations must be proper rotations: mirror in the local z = 0 plane first
            # (which re-orients the faces), then place by the proper m diag(1, 1, -1)
            shape = shape.mirror(Plane.XY)
            m[:, 2] = -m[:, 2]
        return shape.moved(location(m))
    if isinstance(node, Union):
        first, *rest = [to_solid(p) for p in node.parts]
        return _single(first.fuse(*rest)) if rest else first
    if isinstance(node, Difference):
        return _single(to_solid(node.base).cut(*[to_solid(c) for c in node.cuts]))
    raise TypeError(f"not a CSG node: {type(node).__name__}")


__all__ = ["location", "to_solid"]
