"""Input files and built-in model names -> :class:`QuadSurface` (every result is validated).

``load_surface(source)`` takes a built-in model name (see :mod:`fabkit.surface.models`) or a
file, chosen by its extension:

- voxel lists -- ``.txt`` / ``.xyz``: one ``x y z`` of integers per line (commas allowed as
  separators, ``#`` comments and blank lines ignored); ``.npy``: a 3D boolean numpy array,
  True = filled, array index (i, j, k) = voxel (x, y, z). Read with
  :func:`~fabkit.surface.voxels.surface_from_voxels`: the exposed faces of the unit cubes.
- quad meshes -- ``.obj`` whose faces all have four corners: every face must be an
  axis-aligned square and all of one size; coordinates are divided by that size and moved to
  start at 0, and must then land on the integer grid. Open surfaces (a flat panel, a terrain
  without bottom) are allowed. Vertices at the same position are merged. OBJ indices follow
  the OBJ spec: 1-based, negative = relative to the vertices defined so far.
- triangle meshes -- ``.stl``, ``.ply``, ``.off``, ``.glb`` (read with trimesh) and ``.obj``
  with any face that is not a quad (polygons are fanned into triangles): voxelized at
  ``pitch`` (file units, usually mm, per panel edge) or ``resolution`` (panels along the
  longest side, default 12; pitch = longest side / resolution) on a grid that starts at the
  mesh's lowest corner, and the surface of the filled voxels kept. A closed (watertight) mesh
  fills exactly the voxels whose centres lie inside it (:func:`voxels_inside`: a box of
  30 x 20 x 10 mm at pitch 10 gives 3 x 2 x 1 voxels); a mesh with holes is voxelized by
  trimesh (``voxelized(pitch).fill()``: every voxel the surface passes through, enclosed
  cavities filled).

Repairs (each is recorded in ``QuadSurface.notes``):

- Orientation of a quad mesh: faces are flipped to agree with their neighbours across shared
  edges (propagated from face 0); then a closed surface gets its fronts outward (positive
  signed volume) and an open surface gets the sum of its face normals pointing along + of its
  largest axis (ties z, y, x; a flat panel or terrain faces up), falling back to fronts away
  from the centroid, then to the winding most faces have in the file
  (:mod:`fabkit.surface.orient`).
- Voxels touching only along an edge or at a corner are separated there
  (:mod:`fabkit.surface.voxels`); they do not join pieces.
- Duplicate vertices of a quad mesh (same position) are merged.

Refusals (:class:`InputError`, one line naming the file and what to do): a missing file, a
folder, an unreadable file, an empty file, binary garbage, a truncated STL, an OFF or ASCII PLY
whose body holds more or fewer lines than its header announces, an unknown extension or model
name (closest names suggested), voxel text with anything but three integers on a line (the line
is named), an ``.npy`` that is not a 3D boolean array, an edge on more than two faces, faces
that are not axis-aligned squares or not all one size, vertices off the panel grid, a non-
orientable surface, several disconnected pieces (their number and sizes), coordinates beyond
``MAX_COORD`` panels, and more than ``MAX_PANELS`` panels.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fabkit.errors import InputError
from fabkit.parse import check_path
from fabkit.surface.limits import (  # re-exported: the limits of what load_surface reads
    DEFAULT_RESOLUTION,
    MAX_BOX_CELLS,
    MAX_COORD,
    MAX_FACE_VERTICES,
    MAX_FILE_BYTES,
    MAX_OBJ_FACES,
    MAX_PANELS,
    MAX_RESOLUTION,
    MAX_VOXELS,
)
from fabkit.surface.models import MODELS, model, unknown_model
from fabkit.surface.npy import voxels_from_npy
from fabkit.surface.obj import parse_obj, quad_surface
from fabkit.surface.orient import edge_map, face_pieces, refuse_pieces
from fabkit.surface.quad import QuadSurface, validate
from fabkit.surface.triangles import load_triangles, triangle_surface
from fabkit.surface.voxel_list import voxels_from_text
from fabkit.surface.voxels import limited_voxel_surface

VOXEL_TEXT = (".txt", ".xyz")
TRIANGLE_FORMATS = (".stl", ".ply", ".off", ".glb")
SUFFIXES = (*VOXEL_TEXT, ".npy", ".obj", *TRIANGLE_FORMATS)



def load_surface(
    source: str | Path,
    pitch: float | None = None,
    resolution: int | None = None,
    name: str | None = None,
) -> QuadSurface:
    """Return the validated surface of a built-in model name or an input file.

    ``source``: a model name (a ``str`` naming a built-in model, in any case, wins over a
    file of that name) or a path; its extension picks the reader (module docstring).
    ``pitch`` / ``resolution`` apply to triangle meshes only (at most one of them; for other
    inputs they are ignored with a note). ``name`` overrides the surface name
    (default: the model name or the file's stem). Cost: O(file size) reading plus O(F)
    checks; voxelizing a triangle mesh costs O(triangles + voxels).
    Raises :class:`InputError` with one line naming the file and what to do.
    """
    _check_options(pitch, resolution)
    if isinstance(source, str) and source.lower() in MODELS:
        surface = model(source.lower())
        if name:
            surface = QuadSurface(name, surface.vertices, surface.faces, surface.notes)
        return _finish(surface, source)
    label = str(source)
    path = check_path(source, "")
    try:
        exists = path.exists()
    except OSError as exc:
        raise InputError(f"{label}: cannot be reached ({exc.strerror}); check the path "
                         "and its folders' permissions") from None
    if not exists:
        if isinstance(source, str) and _looks_like_name(source):
            raise InputError(unknown_model(source)) from None
        raise InputError(f"{label}: no such file; check the path")
    if path.is_dir():
        raise InputError(f"{label}: is a folder, not a file; give a model file inside it")
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"{label}: unknown format {suffix or '(no extension)'!r}; give one of "
                         f"{' '.join(SUFFIXES)} or a built-in model name ('fabkit models')")
    data = _read_bytes(path, label)
    nm = name or path.stem or "model"
    if not data.strip():
        raise InputError(f"{label}: the file is empty; give a file with a model in it")
    if suffix in VOXEL_TEXT:
        surface = limited_voxel_surface(voxels_from_text(data, label), nm, label)
    elif suffix == ".npy":
        surface = limited_voxel_surface(voxels_from_npy(data, label), nm, label)
    elif suffix == ".obj":
        verts, faces, lines = parse_obj(data, label)
        if all(len(f) == 4 for f in faces):
            surface = quad_surface(verts, faces, lines, nm, label)
        else:
            tris = [(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)]
            surface = triangle_surface(np.array(verts, dtype=float),
                                        np.array(tris, dtype=np.int64), nm, label, pitch,
                                        resolution)
    else:
        verts, tris = load_triangles(data, suffix, label)
        surface = triangle_surface(verts, tris, nm, label, pitch, resolution)
    if (pitch is not None or resolution is not None) and not any(
            n.startswith("triangle mesh voxelized") for n in surface.notes):
        note = ("--pitch/--resolution ignored: the file is read as panels or voxels, "
                "not voxelized")
        surface = QuadSurface(surface.name, surface.vertices, surface.faces,
                              surface.notes + (note,))
    return _finish(surface, label)


# ----------------------------------------------------------------------------- helpers


def _check_options(pitch: float | None, resolution: int | None) -> None:
    if pitch is not None and resolution is not None:
        raise InputError("--pitch and --resolution: give at most one of them")
    if pitch is not None and not (isinstance(pitch, int | float) and math.isfinite(pitch)
                                  and pitch > 0):
        raise InputError(f"--pitch {pitch}: must be a positive number (file units per panel)")
    if resolution is not None and not (isinstance(resolution, int) and
                                       1 <= resolution <= MAX_RESOLUTION):
        raise InputError(f"--resolution {resolution}: must be a whole number from 1 to "
                         f"{MAX_RESOLUTION} (panels along the longest side)")


def _looks_like_name(source: str) -> bool:
    return "/" not in source and "\\" not in source and Path(source).suffix.lower() not in SUFFIXES


def _read_bytes(path: Path, label: str) -> bytes:
    try:
        if not path.is_file():
            raise InputError(f"{label}: not a regular file; give a model file")
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise InputError(f"{label}: {size} bytes is more than the limit of "
                             f"{MAX_FILE_BYTES} bytes; simplify the model")
        with path.open("rb") as fh:
            return fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise InputError(f"{label}: cannot be read ({exc.strerror or exc}); check the file's "
                         "permissions") from None


def _finish(surface: QuadSurface, label: str) -> QuadSurface:
    if surface.n_faces > MAX_PANELS:
        raise InputError(f"{label}: {surface.n_faces} panels is more than the limit of "
                         f"{MAX_PANELS}; give a coarser model")
    if surface.n_faces and np.abs(surface.vertices).max() > MAX_COORD + 1:
        raise InputError(f"{label}: coordinates beyond the limit of +-{MAX_COORD} panels; "
                         "move the model nearer the origin")
    if surface.n_faces:
        advice = "keep one piece in the file"
        if any("voxelized" in n for n in surface.notes):
            advice = "keep one piece, or try a smaller --pitch / larger --resolution"
        elif any("separated" in n for n in surface.notes):
            advice = ("keep one piece (voxels touching only along an edge or corner do not "
                      "join)")
        refuse_pieces(face_pieces(surface.n_faces, edge_map(surface.faces)), label, advice)
    try:
        validate(surface)
    except InputError as exc:
        msg = str(exc)
        prefix = f"{surface.name}: "
        raise InputError(f"{label}: {msg[len(prefix):] if msg.startswith(prefix) else msg}") \
            from None
    return surface


__all__ = ["DEFAULT_RESOLUTION", "MAX_BOX_CELLS", "MAX_COORD", "MAX_FACE_VERTICES",
           "MAX_FILE_BYTES", "MAX_OBJ_FACES", "MAX_PANELS", "MAX_RESOLUTION", "MAX_VOXELS",
           "SUFFIXES", "TRIANGLE_FORMATS", "VOXEL_TEXT", "load_surface"]
