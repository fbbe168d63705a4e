"""Evaluator 2 of the part descriptions (fabkit.fabrication.csg): exact B-rep solids.

:func:`to_solid` turns the same description that :func:`csg.to_manifold` meshes into a
build123d / OpenCascade solid with the same planar faces (prisms stay polygons, so the STEP
solid is the checked solid). It works on OpenCascade shapes directly: a placement is a
location on the shared shape (no copy), a union or difference one OCC boolean with every
operand at once, and coplanar faces are merged once, on the finished part (not after every
boolean). Sub-descriptions met before (the panel slab of every panel kind) are evaluated once
when a ``cache`` is given. build123d / OCP are imported only here (slow to import).
"""

from __future__ import annotations

import numpy as np
from build123d import Location, Solid
from OCP.Bnd import Bnd_Box
from OCP.BRepAlgoAPI import BRepAlgoAPI_Cut, BRepAlgoAPI_Fuse
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepBuilderAPI import (
    BRepBuilderAPI_MakeFace,
    BRepBuilderAPI_MakePolygon,
    BRepBuilderAPI_Transform,
)
from OCP.BRepPrimAPI import BRepPrimAPI_MakeBox, BRepPrimAPI_MakePrism
from OCP.collections import List_TopoDS_Shape
from OCP.gp import gp_Ax2, gp_Dir, gp_Pnt, gp_Trsf, gp_Vec
from OCP.ShapeUpgrade import ShapeUpgrade_UnifySameDomain
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS_Shape

from fabkit.fabrication.csg import Box, Difference, Moved, Node, Prism, Union


def _trsf(m) -> gp_Trsf:
    t = gp_Trsf()
    a = np.asarray(m, float)[:3, :4]
    t.SetValues(*a.ravel().tolist())
    return t


def location(m) -> Location:
    """build123d Location of a rigid 4x4 (or 3x4) transform."""
    return Location(_trsf(m))


def to_solid(node: Node, cache: dict | None = None) -> Solid:
    """The build123d solid of ``node`` (its coplanar faces merged). ``cache`` (a dict kept by
    the caller) holds the OCC shapes of sub-descriptions across calls. Cost: one OCC boolean
    per Union/Difference not in the cache, one face merge."""
    shape = _shape(node, {} if cache is None else cache)
    unify = ShapeUpgrade_UnifySameDomain(shape, True, True, True)
    unify.AllowInternalEdges(False)
    unify.Build()
    solid = Solid.cast(unify.Shape())
    solids = solid.solids()
    return solids[0] if len(solids) == 1 else solid


def _shape(node: Node, cache: dict) -> TopoDS_Shape:
    got = cache.get(node)
    if got is None:
        got = _evaluate(node, cache)
        cache[node] = got
    return got


def _evaluate(node: Node, cache: dict) -> TopoDS_Shape:
    """The OCC shape of one node from its children's (a box, a prism, a placement, or one
    boolean)."""
    if isinstance(node, Box):
        return BRepPrimAPI_MakeBox(gp_Pnt(*node.lo), gp_Pnt(*node.hi)).Shape()
    if isinstance(node, Prism):
        poly = BRepBuilderAPI_MakePolygon()
        for u, v in node.outline:
            poly.Add(gp_Pnt(u, v, node.z0))
        poly.Close()
        face = BRepBuilderAPI_MakeFace(poly.Wire(), True).Face()
        return BRepPrimAPI_MakePrism(face, gp_Vec(0.0, 0.0, node.z1 - node.z0)).Shape()
    if isinstance(node, Moved):
        return _moved(_shape(node.node, cache), np.reshape(node.matrix, (3, 4)).copy())
    if isinstance(node, Union):
        first, *rest = [_shape(p, cache) for p in node.parts]
        return _boolean(BRepAlgoAPI_Fuse(), first, rest)
    if isinstance(node, Difference):
        if isinstance(node.base, Union):
            split = _by_placement(node, cache)
            if split is not None:
                first, *rest = split
                return _boolean(BRepAlgoAPI_Fuse(), first, rest)
        cuts = [_shape(c, cache) for c in node.cuts]
        return _boolean(BRepAlgoAPI_Cut(), _shape(node.base, cache), cuts)
    raise TypeError(f"not a CSG node: {type(node).__name__}")


def _by_placement(node: Difference, cache: dict) -> list[TopoDS_Shape] | None:
    """(P_1 u ... u P_n) - C as pieces to fuse, grouped by placement: the parts and cuts
    placed by one matrix M (a hinged side's knuckles, tabs and bore) become one piece
    M (parts - cuts), evaluated in the local frame, so equal sides of different panel kinds
    are evaluated once (cache); parts placed otherwise (the slab) stay as they are. Exact
    when no cut meets a part of another group (a difference distributes over a union),
    checked on bounding boxes; None (evaluate as written) otherwise."""
    groups: dict = {}
    for p in node.base.parts:
        groups.setdefault(p.matrix if isinstance(p, Moved) else None, ([], []))[0].append(p)
    for c in node.cuts:
        if not isinstance(c, Moved) or c.matrix not in groups:
            return None
        groups[c.matrix][1].append(c)
    boxes = {m: [_bbox(_shape(c, cache)) for c in cuts] for m, (_, cuts) in groups.items()}
    for m, (parts, _) in groups.items():
        for p in parts:
            box = _bbox(_shape(p, cache))
            if any(not box.IsOut(b) for h, bs in boxes.items() if h != m for b in bs):
                return None
    pieces = []
    for m, (parts, cuts) in groups.items():
        if m is None or not cuts:
            pieces += [_shape(p, cache) for p in parts]
            continue
        local = Difference(Union(tuple(p.node for p in parts)), tuple(c.node for c in cuts))
        pieces.append(_shape(Moved(local, m), cache))
    return pieces


def _bbox(shape: TopoDS_Shape) -> Bnd_Box:
    box = Bnd_Box()
    BRepBndLib.Add_s(shape, box)  # enlarged by the shape's tolerance: errs towards meeting
    return box


def _moved(shape: TopoDS_Shape, m: np.ndarray) -> TopoDS_Shape:
    """``shape`` placed by the rigid 3x4 ``m``: a location on the same shape when ``m`` is a
    proper rotation; a mirror (OCC locations must be proper) is first applied as a copy in
    the local z = 0 plane, then placed by the proper m diag(1, 1, -1)."""
    if np.linalg.det(m[:, :3]) < 0:
        mirror = gp_Trsf()
        mirror.SetMirror(gp_Ax2(gp_Pnt(0, 0, 0), gp_Dir(0, 0, 1)))
        shape = BRepBuilderAPI_Transform(shape, mirror, True).Shape()
        m[:, 2] = -m[:, 2]
    return shape.Moved(TopLoc_Location(_trsf(m)))


def _boolean(op, base: TopoDS_Shape, tools: list[TopoDS_Shape]) -> TopoDS_Shape:
    """``base`` fused with / cut by every one of ``tools`` in one OCC boolean."""
    if not tools:
        return base
    args, tls = List_TopoDS_Shape(), List_TopoDS_Shape()
    args.Append(base)
    for t in tools:
        tls.Append(t)
    op.SetArguments(args)
    op.SetTools(tls)
    op.SetRunParallel(True)
    op.Build()
    if not op.IsDone():
        raise RuntimeError("OpenCascade boolean failed")
    return op.Shape()


__all__ = ["location", "to_solid"]
