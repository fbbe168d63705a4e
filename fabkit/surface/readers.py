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
folder, an unreadable file, an empty file, binary garbage or a truncated STL, an unknown
extension or model name (closest names suggested), voxel text with anything but three
integers on a line (the line is named), an ``.npy`` that is not a 3D boolean array, an edge
on more than two faces, faces that are not axis-aligned squares or not all one size,
vertices off the panel grid, a non-orientable surface, several disconnected pieces (their
number and sizes), coordinates beyond ``MAX_COORD`` panels, and more than ``MAX_PANELS``
panels.
"""

from __future__ import annotations

import io
import logging
import math
import re
import warnings
from pathlib import Path

import numpy as np

from fabkit.errors import InputError
from fabkit.parse import check_path, parse_int
from fabkit.surface.models import MODELS, model, unknown_model
from fabkit.surface.orient import edge_map, face_pieces, orient_consistently
from fabkit.surface.quad import QuadSurface, validate
from fabkit.surface.voxels import surface_from_voxels

MAX_COORD = 100_000
"""Largest |coordinate| of a voxel or grid vertex, in panels."""
MAX_PANELS = 20_000
"""Most panels (faces) a surface may have."""
MAX_FACE_VERTICES = 4
"""Most vertices of one OBJ face (triangles and quads; a 50000-vertex polygon took 3 GB)."""

MAX_VOXELS = 1_000_000
"""Most voxels a voxel list may hold (before its surface is taken)."""
MAX_RESOLUTION = 200
"""Most panels along the longest side of a voxelized triangle mesh."""
MAX_FILE_BYTES = 256 * 2**20
MAX_OBJ_FACES = 250_000
"""Most faces of an OBJ file (counted in the bytes before parsing: a million took a minute
and 700 MB); quad OBJs hold at most MAX_PANELS, triangle OBJs are voxelized."""
DEFAULT_RESOLUTION = 12

VOXEL_TEXT = (".txt", ".xyz")
TRIANGLE_FORMATS = (".stl", ".ply", ".off", ".glb")
SUFFIXES = (*VOXEL_TEXT, ".npy", ".obj", *TRIANGLE_FORMATS)

_TOL = 1e-4  # of a panel: axis alignment, equal sizes, landing on the grid
_INT = re.compile(r"[+-]?[0-9]+")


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
        surface = _surface_of_voxels(_voxels_from_text(data, label), nm, label)
    elif suffix == ".npy":
        surface = _surface_of_voxels(_voxels_from_npy(data, label), nm, label)
    elif suffix == ".obj":
        verts, faces, lines = _parse_obj(data, label)
        if all(len(f) == 4 for f in faces):
            surface = _quad_surface(verts, faces, lines, nm, label)
        else:
            tris = [(f[0], f[i], f[i + 1]) for f in faces for i in range(1, len(f) - 1)]
            surface = _triangle_surface(np.array(verts, dtype=float),
                                        np.array(tris, dtype=np.int64), nm, label, pitch,
                                        resolution)
    else:
        verts, tris = _load_triangles(data, suffix, label)
        surface = _triangle_surface(verts, tris, nm, label, pitch, resolution)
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


def _decode_text(data: bytes, label: str, what: str) -> str:
    if b"\x00" in data:
        raise InputError(f"{label}: looks binary (NUL bytes), not {what}; check the file "
                         "and its extension")
    try:
        # A byte-order mark at the start is no content (editors on Windows write one).
        return data.decode("utf-8").removeprefix("\ufeff")
    except UnicodeDecodeError as exc:
        raise InputError(f"{label}: is not UTF-8 text (byte {exc.start}), not {what}; "
                         "check the file and its extension") from None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text[:120]


# ----------------------------------------------------------------------------- voxels


_NUMBER_LINE = re.compile(rb"^[ \t]*[-+0-9]", re.M)
_FACE_LINE = re.compile(rb"^[ \t]*f[ \t]", re.M)


def _voxels_from_text(data: bytes, label: str) -> np.ndarray:
    lines = len(_NUMBER_LINE.findall(data))  # C speed: refused before any line is parsed
    if lines > MAX_VOXELS:
        raise InputError(f"{label}: {lines} voxel lines, more than the limit of {MAX_VOXELS} "
                         "voxels; give a coarser model")
    text = _decode_text(data, label, "a voxel list")
    rows: list[tuple[int, int, int]] = []
    for ln, raw in enumerate(text.splitlines(), 1):
        tokens = raw.split("#", 1)[0].replace(",", " ").split()
        if not tokens:
            continue
        shown = raw.strip()[:40]
        if len(tokens) != 3:
            raise InputError(f"{label}: line {ln}: expected three integers 'x y z', found "
                             f"{len(tokens)} values ({shown!r}); write one voxel per line")
        for tok in tokens:
            if not _INT.fullmatch(tok):
                raise InputError(f"{label}: line {ln}: {tok[:20]!r} is not an integer; a voxel "
                                 "list holds whole-number 'x y z' per line (for a mesh or "
                                 "point cloud use .stl/.obj)")
        xyz = tuple(parse_int(t, f"{label}: line {ln}", "write voxel coordinates of at most "
                              f"+-{MAX_COORD}") for t in tokens)
        if max(abs(v) for v in xyz) > MAX_COORD:
            raise InputError(f"{label}: line {ln}: coordinate beyond the limit of +-{MAX_COORD} "
                             "panels; move the model nearer the origin")
        rows.append(xyz)  # type: ignore[arg-type]
        if len(rows) > MAX_VOXELS:
            raise InputError(f"{label}: more than {MAX_VOXELS} voxels (line {ln}); "
                             "give a coarser model")
    if not rows:
        raise InputError(f"{label}: no voxels in the file (only comments or blank lines); "
                         "list one 'x y z' per line")
    return np.array(rows, dtype=np.int64)


def _npy_header_shape(data: bytes) -> tuple[int, ...] | None:
    """The shape an .npy header declares (None when the header cannot be parsed: np.load then
    names the problem). Cost: reads the header only, never the array."""
    from numpy.lib import format as npformat

    buf = io.BytesIO(data)
    try:
        version = npformat.read_magic(buf)
        if version == (1, 0):
            shape, _, _ = npformat.read_array_header_1_0(buf)
        else:
            shape, _, _ = npformat.read_array_header_2_0(buf)
    except Exception:  # noqa: BLE001 - np.load reports a bad header
        return None
    return tuple(int(v) for v in shape)


def _voxels_from_npy(data: bytes, label: str) -> np.ndarray:
    shape = _npy_header_shape(data)
    if shape is not None:  # limits from the header, before the array is loaded or expanded
        if len(shape) != 3:
            raise InputError(f"{label}: array of shape {shape} is not 3D; save a 3D boolean "
                             "array (True = filled voxel)")
        if max(shape) > MAX_COORD or math.prod(shape) > MAX_BOX_CELLS:
            raise InputError(f"{label}: array of shape {shape} ({math.prod(shape)} cells) is "
                             f"beyond the limit of {MAX_BOX_CELLS} cells and {MAX_COORD} per "
                             "side; give a smaller array")
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - any failure of the parser is bad input
        raise InputError(f"{label}: not a readable .npy array ({_one_line(exc)}); save it with "
                         "numpy.save") from None
    if not isinstance(arr, np.ndarray):
        raise InputError(f"{label}: holds several arrays (.npz), not one; save one 3D boolean "
                         "array with numpy.save")
    if arr.ndim != 3:
        raise InputError(f"{label}: array of shape {arr.shape} is not 3D; save a 3D boolean "
                         "array (True = filled voxel)")
    if arr.dtype != np.bool_:
        raise InputError(f"{label}: array of dtype {arr.dtype}, not bool; save "
                         "array.astype(bool) (True = filled voxel)")
    if max(arr.shape) > MAX_COORD:
        raise InputError(f"{label}: array of shape {arr.shape} is beyond the limit of "
                         f"{MAX_COORD} voxels per side; give a smaller array")
    filled = int(np.count_nonzero(arr))  # counted before argwhere expands it 24-fold
    if filled > MAX_VOXELS:
        raise InputError(f"{label}: {filled} voxels is more than the limit of {MAX_VOXELS}; "
                         "give a coarser model")
    vox = np.argwhere(arr).astype(np.int64)
    if len(vox) == 0:
        raise InputError(f"{label}: the array has no True (filled) voxels; fill some")
    if len(vox) > MAX_VOXELS:
        raise InputError(f"{label}: {len(vox)} voxels is more than the limit of {MAX_VOXELS}; "
                         "give a coarser model")
    return vox


def _voxel_keys(voxels: np.ndarray) -> tuple[np.ndarray, int]:
    base = 2 * MAX_COORD + 3
    v = np.asarray(voxels, dtype=np.int64) + MAX_COORD + 1
    return (v[:, 0] * base + v[:, 1]) * base + v[:, 2], base


def voxel_pieces(voxels: np.ndarray) -> list[tuple[int, int]]:
    """Face-connected pieces of distinct ``voxels`` (N, 3), |coords| <= MAX_COORD.

    Returns (voxels, exposed faces) per piece, most faces first. Voxels that touch only along
    an edge or at a corner are in different pieces (their surfaces are split there), so this
    is the pieces of the surface before it is built. Cost: O(N log N) in numpy/scipy.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    keys, base = _voxel_keys(voxels)
    order = np.argsort(keys)
    keys = keys[order]
    n = len(keys)
    rows, cols = [], []
    exposed = np.zeros(n, dtype=np.int64)
    for step in (1, base, base * base):
        for sign in (1, -1):
            pos = np.searchsorted(keys, keys + sign * step)
            hit = pos < n
            hit[hit] = keys[pos[hit]] == keys[hit] + sign * step
            exposed += ~hit
            rows.append(np.flatnonzero(hit))
            cols.append(pos[hit])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(n, n))
    k, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels, minlength=k)
    faces = np.bincount(labels, weights=exposed, minlength=k).astype(np.int64)
    return sorted(zip(sizes.tolist(), faces.tolist(), strict=True), key=lambda p: (-p[1], -p[0]))


MAX_BOX_CELLS = 32 * 2**20
"""Largest bounding box (in voxels) of a voxel model (cavity filling costs its volume)."""


def _surface_of_voxels(vox: np.ndarray, nm: str, label: str,
                       notes: tuple[str, ...] = ()) -> QuadSurface:
    if len(vox) == 0:
        raise InputError(f"{label}: no voxels; give a model with filled voxels")
    vox = np.unique(np.asarray(vox, dtype=np.int64), axis=0)
    pieces = voxel_pieces(vox)
    n = sum(f for _, f in pieces)
    if n > MAX_PANELS:
        raise InputError(f"{label}: the surface would have {n} panels, more than the limit of "
                         f"{MAX_PANELS}; give a coarser model")
    if len(pieces) > 1:
        advice = ("keep one piece, or try a smaller --pitch / larger --resolution" if notes else
                  "keep one piece (voxels touching only along an edge or corner do not join)")
        _refuse_pieces([[0] * f for _, f in pieces], label, advice)
    box = vox.max(axis=0) - vox.min(axis=0) + 1
    if int(np.prod(box)) > MAX_BOX_CELLS:
        raise InputError(f"{label}: the voxels span {box[0]} x {box[1]} x {box[2]}, more than "
                         f"the limit of {MAX_BOX_CELLS} cells; give a more compact model")
    s = surface_from_voxels(vox, nm)
    return QuadSurface(s.name, s.vertices, s.faces, s.notes + notes)


# ----------------------------------------------------------------------------- OBJ


def _parse_obj(data: bytes, label: str) -> tuple[list[list[float]], list[list[int]], list[int]]:
    """Return (vertices, faces as 0-based index lists, the line of each face)."""
    count = len(_FACE_LINE.findall(data))  # C speed: refused before any line is parsed
    if count > MAX_OBJ_FACES:
        raise InputError(f"{label}: {count} faces, more than the limit of {MAX_OBJ_FACES} for "
                         f"an OBJ file (and {MAX_PANELS} panels); simplify the mesh")
    text = _decode_text(data, label, "an OBJ text file")
    verts: list[list[float]] = []
    faces: list[list[int]] = []
    lines: list[int] = []
    for ln, raw in enumerate(text.splitlines(), 1):
        parts = raw.split("#", 1)[0].split()
        if not parts:
            continue
        key = parts[0]
        if key == "v":
            try:
                xyz = [float(t) for t in parts[1:4]]
            except ValueError:
                xyz = []
            if len(xyz) != 3 or not all(math.isfinite(c) for c in xyz):
                raise InputError(f"{label}: line {ln}: a vertex needs three finite numbers "
                                 f"'v x y z' ({raw.strip()[:40]!r}); fix the line")
            verts.append(xyz)
        elif key == "f":
            if len(parts) < 4:
                raise InputError(f"{label}: line {ln}: a face needs at least three vertices "
                                 f"({raw.strip()[:40]!r}); fix the line")
            if len(parts) - 1 > MAX_FACE_VERTICES:  # refused before any triangulation
                raise InputError(f"{label}: line {ln}: a face of {len(parts) - 1} vertices; "
                                 f"fabkit reads faces of at most {MAX_FACE_VERTICES} (triangles "
                                 "and quads): triangulate the mesh first")
            idx = []
            for tok in parts[1:]:
                head = tok.split("/", 1)[0]
                if not _INT.fullmatch(head) or parse_int(head, f"{label}: line {ln}",
                                                         "fix the face's index") == 0:
                    raise InputError(f"{label}: line {ln}: {tok[:20]!r} is not a vertex index "
                                     "(OBJ indices are whole numbers from 1, or negative "
                                     "counting back); fix the line")
                i = parse_int(head, f"{label}: line {ln}")
                if i < 0:
                    i += len(verts)
                    if i < 0:
                        raise InputError(f"{label}: line {ln}: relative index {head} reaches "
                                         f"before the first vertex (only {len(verts)} defined "
                                         "so far); fix the face")
                else:
                    i -= 1
                idx.append(i)
            faces.append(idx)
            lines.append(ln)
            if len(faces) > MAX_VOXELS:
                raise InputError(f"{label}: more than {MAX_VOXELS} faces (line {ln}); "
                                 "simplify the mesh")
    if not faces:
        raise InputError(f"{label}: no faces ('f' lines) in the OBJ file; give a mesh with faces")
    n = len(verts)
    for idx, ln in zip(faces, lines, strict=True):
        for i in idx:
            if i >= n:
                raise InputError(f"{label}: line {ln}: face refers to vertex {i + 1}, but the "
                                 f"file has only {n} vertices; fix the face's indices")
    return verts, faces, lines


def _fmt(p) -> str:
    return "(" + ", ".join(f"{float(c):g}" for c in p) + ")"


def _quad_surface(verts: list[list[float]], faces_in: list[list[int]], lines: list[int],
                  nm: str, label: str) -> QuadSurface:
    """A quad OBJ as panels: checks squares, one size, grid, manifold, one piece; orients."""
    if len(faces_in) > MAX_PANELS:
        raise InputError(f"{label}: {len(faces_in)} faces is more than the limit of "
                         f"{MAX_PANELS} panels; give a coarser model")
    V0 = np.array(verts, dtype=float)
    F = np.array(faces_in, dtype=np.int64)

    def where(f: int) -> str:
        return f"the face on line {lines[f]}"

    # Scale-free: work on coordinates divided by a power of two (exact) that brings the
    # largest to [1, 2), so that 1e-300 or 1e300 panels are read like unit panels (edge
    # lengths would underflow or overflow); messages show the file's own numbers.
    biggest = float(np.abs(V0[np.unique(F)]).max())
    scale = math.ldexp(1.0, math.frexp(biggest)[1] - 1) if biggest > 0 else 1.0
    V = V0 / scale
    c = V[F]
    with np.errstate(over="ignore", invalid="ignore"):
        d = np.roll(c, -1, axis=1) - c  # (F, 4, 3) edge vectors
        length = np.linalg.norm(d, axis=2)
    if not np.isfinite(length).all():  # e.g. corners at 1e300: the edge lengths overflow
        raise InputError(f"{label}: the coordinates are too large to handle (edge lengths "
                         "overflow); check the file's units")
    if (length <= 0).any():
        f = int(np.flatnonzero((length <= 0).any(axis=1))[0])
        raise InputError(f"{label}: {where(f)} repeats a corner {_fmt(c[f][0] * scale)}; "
                         "give four distinct corners")
    mag = np.abs(d)
    main = mag.argmax(axis=2)  # (F, 4) axis of each edge
    off = np.sort(mag, axis=2)[:, :, 1]  # second-largest component
    tilted = (off > _TOL * length).any(axis=1)
    if tilted.any():
        f = int(np.flatnonzero(tilted)[0])
        raise InputError(f"{label}: {where(f)} is not axis-aligned (corners "
                         f"{' '.join(_fmt(p * scale) for p in c[f])}); fabkit reads quad OBJs as "
                         "square "
                         "panels on a grid (export a triangle mesh, e.g. STL, to voxelize it)")
    size = length[:, 0]
    square = (main[:, 0] != main[:, 1]) & (main[:, 0] == main[:, 2]) & (main[:, 1] == main[:, 3])
    square &= (np.abs(d[:, 0] + d[:, 2]).max(axis=1) <= _TOL * size)
    square &= (np.abs(d[:, 1] + d[:, 3]).max(axis=1) <= _TOL * size)
    if (~square).any():
        f = int(np.flatnonzero(~square)[0])
        raise InputError(f"{label}: {where(f)} is not a square with its corners in order "
                         f"(corners {' '.join(_fmt(p * scale) for p in c[f])}); give square "
                         "panels, "
                         "corners listed around the face")
    rect = np.abs(length[:, 0] - length[:, 1]) > _TOL * size
    if rect.any():
        f = int(np.flatnonzero(rect)[0])
        raise InputError(f"{label}: {where(f)} is a rectangle of {length[f, 0] * scale:g} x "
                         f"{length[f, 1] * scale:g}, not a square; fabkit needs identical square "
                         "panels "
                         "(split it into squares)")
    values, counts = np.unique(np.round(size, 9), return_counts=True)
    unit = float(values[int(counts.argmax())])
    uneven = (np.abs(length - unit) > _TOL * unit).any(axis=1)
    if uneven.any():
        f = int(np.flatnonzero(uneven)[0])
        raise InputError(f"{label}: {where(f)} is {length[f, 0] * scale:g} x "
                         f"{length[f, 1] * scale:g} but most faces are {unit * scale:g} x "
                         f"{unit * scale:g}; all panels must be squares of "
                         "one size (split the larger faces)")
    used = np.unique(F)
    origin = V[used].min(axis=0)
    q = (V - origin) / unit
    if np.abs(q[used]).max() > MAX_COORD:
        raise InputError(f"{label}: the model spans more than {MAX_COORD} panels of size "
                         f"{unit * scale:g}; the limit is {MAX_COORD} (check the units)")
    grid = np.round(q)
    miss = np.abs(q - grid)[used].max(axis=1)
    if miss.max() > 1e-3:
        k = int(used[int(miss.argmax())])
        raise InputError(f"{label}: vertex {k + 1} at {_fmt(V0[k])} is off the panel grid "
                         f"(panels {unit * scale:g} wide from {_fmt(origin * scale)}); move it "
                         "onto the grid")
    G = grid.astype(np.int64)
    uniq, inverse = np.unique(G[used], axis=0, return_inverse=True)
    remap = np.full(len(V), -1, dtype=np.int64)
    remap[used] = inverse.reshape(-1)
    F2 = remap[F]
    notes: list[str] = []
    merged = len(used) - len(uniq)
    if merged:
        notes.append(f"{merged} duplicate vertices (same position) were merged")
    key = np.sort(F2, axis=1)
    _, first, kinv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    kinv = kinv.reshape(-1)
    dup = np.flatnonzero(first[kinv] != np.arange(len(F2)))
    if len(dup):
        f = int(dup[0])
        raise InputError(f"{label}: {where(f)} is the same square as "
                         f"{where(int(first[kinv[f]]))}; remove one of them")
    edges = edge_map(F2)
    for (u, v), uses in edges.items():
        if len(uses) > 2:
            p = origin + unit * uniq[u]
            r = origin + unit * uniq[v]
            on = ", ".join(str(lines[f]) for f, _ in uses)
            raise InputError(f"{label}: edge {_fmt(p * scale)}-{_fmt(r * scale)} is shared by "
                             f"{len(uses)} "
                             f"faces (lines {on}), not a 2-manifold; every edge may join at "
                             "most two panels (separate the parts that meet there)")
    _refuse_pieces(face_pieces(len(F2), edges), label, "keep one piece in the file")
    F3, orient_notes = orient_consistently(uniq, F2, label, describe=where)
    return QuadSurface(nm, uniq, F3, tuple(notes) + orient_notes)


# ----------------------------------------------------------------------------- triangles


def _check_stl(data: bytes, label: str) -> None:
    n_bin = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
    if n_bin >= 0 and 84 + 50 * n_bin == len(data):
        return  # complete binary STL
    if data.lstrip()[:5].lower() == b"solid" and b"\x00" not in data:
        if b"endsolid" not in data[-4096:].lower():
            raise InputError(f"{label}: ASCII STL without its closing 'endsolid' (truncated); "
                             "export the file again")
        return
    if n_bin >= 0 and 84 + 50 * n_bin < len(data):  # more bytes than the count says
        held = (len(data) - 84) / 50
        holds = (f"holds {held:.0f} triangles" if held == int(held) else
                 f"has {len(data)} bytes, {len(data) - 84 - 50 * n_bin} more than that")
        raise InputError(f"{label}: binary STL whose header announces {n_bin} triangles "
                         f"({84 + 50 * n_bin} bytes) but the file {holds}; the header's "
                         "count is wrong: export the file again")
    if len(data) < 84:
        raise InputError(f"{label}: {len(data)} bytes is too short for an STL (a binary STL "
                         "has an 84-byte header); export the file again")
    if 84 + 50 * n_bin > len(data):
        raise InputError(f"{label}: truncated binary STL: the header announces {n_bin} triangles "
                         f"({84 + 50 * n_bin} bytes) but the file has {len(data)} bytes; "
                         "export the file again")


def _load_triangles(data: bytes, suffix: str, label: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    if suffix == ".stl":
        _check_stl(data, label)
    log = logging.getLogger("trimesh")
    level = log.level
    log.setLevel(logging.CRITICAL)  # its parse tracebacks on stderr: we report one line instead
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")  # NaN casts etc. in odd files: checked below
            # process=False: trimesh's vertex merging overflows on huge coordinates (1e308)
            # and silently changes the mesh; the mesh is merged later, in panel units.
            mesh = trimesh.load(io.BytesIO(data), file_type=suffix[1:], force="mesh",
                                process=False)
            verts = np.asarray(mesh.vertices, dtype=float).reshape(-1, 3)
            tris = np.asarray(getattr(mesh, "faces", np.empty((0, 3))), dtype=np.int64)
    except Exception as exc:  # noqa: BLE001 - any failure of the parser is bad input
        raise InputError(f"{label}: could not be read as {suffix[1:].upper()} "
                         f"({_one_line(exc)}); check the file and its extension") from None
    finally:
        log.setLevel(level)
    return verts, tris.reshape(-1, 3) if tris.size else np.empty((0, 3), dtype=np.int64)


def voxels_inside(triangles: np.ndarray, origin: np.ndarray, pitch: float) -> np.ndarray:
    """Voxels (N, 3) whose centres ``origin + (index + 0.5) * pitch`` lie inside a closed mesh.

    ``triangles`` (T, 3, 3). Inside = odd number of triangle crossings of the vertical ray up
    from the centre; the centres are nudged by a fixed 1e-7 pitch so that rays miss mesh
    edges and vertices. A box of n x m x k pitches gives exactly n x m x k voxels. Cost:
    O(T + sum over triangles of the voxel columns under their bounding boxes + voxels).
    """
    tri = np.asarray(triangles, dtype=float)
    origin = np.asarray(origin, dtype=float)
    ext = tri.reshape(-1, 3).max(axis=0) - origin
    shape = np.maximum(np.ceil(ext / pitch - 1e-9).astype(np.int64), 1)
    nudge = pitch * 1e-7 * np.array([np.sqrt(2.0), np.sqrt(3.0)])
    q = (tri[:, :, :2] - origin[:2] - nudge) / pitch - 0.5  # column index space
    lo = np.clip(np.ceil(q.min(axis=1)), 0, shape[:2]).astype(np.int64)
    hi = np.clip(np.floor(q.max(axis=1)) + 1, 0, shape[:2]).astype(np.int64)
    nx, ny = hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1]
    count = np.maximum(nx, 0) * np.maximum(ny, 0)
    a, b, c = q[:, 0], q[:, 1], q[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    live = np.flatnonzero((count > 0) & (np.abs(det) > 1e-12))
    diff = np.zeros((shape[0], shape[1], shape[2] + 1), dtype=np.int64)
    start = 0
    while start < len(live):  # chunks of triangles, a few million (triangle, column) pairs
        stop = start + 1
        total = int(count[live[start]])
        while stop < len(live) and total + count[live[stop]] <= 4_000_000:
            total += int(count[live[stop]])
            stop += 1
        t = np.repeat(live[start:stop], count[live[start:stop]])
        first = np.repeat(np.cumsum(count[live[start:stop]]) - count[live[start:stop]],
                          count[live[start:stop]])
        k = np.arange(len(t)) - first
        ix = lo[t, 0] + k // ny[t]
        iy = lo[t, 1] + k % ny[t]
        px, py = ix.astype(float), iy.astype(float)
        ta, tb, tc = a[t], b[t], c[t]
        w1 = ((tb[:, 0] - px) * (tc[:, 1] - py) - (tb[:, 1] - py) * (tc[:, 0] - px)) / det[t]
        w2 = ((tc[:, 0] - px) * (ta[:, 1] - py) - (tc[:, 1] - py) * (ta[:, 0] - px)) / det[t]
        w3 = 1.0 - w1 - w2
        hit = (w1 >= 0) & (w2 >= 0) & (w3 >= 0)
        z = (w1 * tri[t, 0, 2] + w2 * tri[t, 1, 2] + w3 * tri[t, 2, 2])[hit]
        below = np.clip(np.ceil((z - origin[2]) / pitch - 0.5), 0, shape[2]).astype(np.int64)
        np.add.at(diff, (ix[hit], iy[hit], 0), 1)
        np.add.at(diff, (ix[hit], iy[hit], below), -1)
        start = stop
    inside = (np.cumsum(diff, axis=2)[:, :, :-1] % 2) == 1
    return np.argwhere(inside).astype(np.int64)


def _triangle_surface(verts: np.ndarray, tris: np.ndarray, nm: str, label: str,
                      pitch: float | None, resolution: int | None) -> QuadSurface:
    """Voxelize a triangle mesh (module docstring) and return the filled voxels' surface."""
    import trimesh

    if len(tris) == 0 or len(verts) == 0:
        raise InputError(f"{label}: the mesh has no triangles; give a mesh with faces")
    if tris.min() < 0 or tris.max() >= len(verts):
        raise InputError(f"{label}: a triangle refers to a vertex that does not exist; "
                         "export the file again")
    if not np.isfinite(verts).all():
        raise InputError(f"{label}: the mesh has vertices that are not finite numbers; "
                         "export the file again")
    used, tris = np.unique(tris, return_inverse=True)
    tris = tris.reshape(-1, 3)
    verts = verts[used]  # only the vertices the triangles use
    with np.errstate(all="ignore"):
        longest = float((verts.max(axis=0) - verts.min(axis=0)).max())
    if not math.isfinite(longest):
        raise InputError(f"{label}: the mesh's coordinates are too large to handle; check "
                         "the file's units")
    if not longest > 0:
        raise InputError(f"{label}: all the mesh's points coincide; give a mesh with a size")
    step = float(pitch) if pitch is not None else longest / (resolution or DEFAULT_RESOLUTION)
    if longest / step > MAX_RESOLUTION:
        raise InputError(f"{label}: pitch {step:g} gives {longest / step:.0f} panels along the "
                         f"longest side, more than the limit of {MAX_RESOLUTION}; give a larger "
                         "--pitch or a smaller --resolution")
    # Work in panel units from the lowest corner: every coordinate is then in [0, MAX_RESOLUTION].
    local = (verts - verts.min(axis=0)) / step
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        mesh = trimesh.Trimesh(vertices=local, faces=tris, process=True)  # merges vertices
        area = float(mesh.area)
        watertight = bool(mesh.is_watertight)
    if not math.isfinite(area) or area > MAX_PANELS:
        raise InputError(f"{label}: at pitch {step:g} the surface would have about "
                         f"{area:.0f} panels, more than the limit of {MAX_PANELS}; "
                         "give a larger --pitch or a smaller --resolution")
    notes = [f"triangle mesh voxelized at pitch {step:g} (file units per panel edge)"]
    if watertight:
        vox = voxels_inside(local[tris], np.zeros(3), 1.0)
    else:
        notes.append("the triangle mesh is not closed: voxels it passes through were kept "
                     "and enclosed cavities filled")
        try:
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                grid = mesh.voxelized(pitch=1.0).fill()
                vox = np.asarray(grid.sparse_indices, dtype=np.int64).reshape(-1, 3)
        except Exception as exc:  # noqa: BLE001 - trimesh failures on odd meshes: bad input
            raise InputError(f"{label}: could not be voxelized ({_one_line(exc)}); repair the "
                             "mesh or try another --pitch") from None
    if len(vox) == 0:
        raise InputError(f"{label}: no voxel centre lies inside the mesh at pitch {step:g}; "
                         "give a smaller --pitch or a larger --resolution")
    return _surface_of_voxels(vox, nm, label, tuple(notes))


# ----------------------------------------------------------------------------- checks


def _refuse_pieces(pieces: list[list[int]], label: str, advice: str) -> None:
    if len(pieces) <= 1:
        return
    sizes = [len(p) for p in pieces]
    shown = ", ".join(str(s) for s in sizes[:8]) + (", ..." if len(sizes) > 8 else "")
    raise InputError(f"{label}: {len(pieces)} disconnected pieces (faces: {shown}); fabkit folds "
                     f"one connected surface: {advice}")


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
        _refuse_pieces(face_pieces(surface.n_faces, edge_map(surface.faces)), label, advice)
    try:
        validate(surface)
    except InputError as exc:
        msg = str(exc)
        prefix = f"{surface.name}: "
        raise InputError(f"{label}: {msg[len(prefix):] if msg.startswith(prefix) else msg}") \
            from None
    return surface
