"""Triangle meshes (``.stl``, ``.ply``, ``.off``, ``.glb`` read with trimesh, and OBJ
triangles) -> the surface of the voxels they fill, at a pitch relative to the mesh's size."""

from __future__ import annotations

import io
import logging
import math
import warnings

import numpy as np

from fabkit.errors import InputError
from fabkit.surface.filetext import one_line
from fabkit.surface.limits import DEFAULT_RESOLUTION, MAX_PANELS, MAX_RESOLUTION
from fabkit.surface.quad import QuadSurface
from fabkit.surface.voxels import limited_voxel_surface, voxels_inside


def check_stl(data: bytes, label: str) -> None:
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


def _data_lines(text: str) -> list[str]:
    """The lines of a text mesh that hold data: comments (``#``) and blank lines dropped."""
    lines = (ln.split("#", 1)[0].strip() for ln in text.splitlines())
    return [ln for ln in lines if ln]


def check_off(data: bytes, label: str) -> None:
    """Refuse an OFF file whose body does not hold what its header announces.

    trimesh reads the first ``nv + nf`` lines it finds and ignores a short or long body, so a
    truncated download would silently become an open, wrong mesh. Cost: O(file size).
    """
    text = data.decode("latin-1")
    lines = _data_lines(text)
    if not lines or not lines[0].upper().endswith("OFF") and not lines[0][:1].isdigit():
        return  # not plain OFF: trimesh's own error names it
    head = lines[0].split()
    rest = lines[1:]
    if head[0].upper().endswith("OFF"):
        head = head[1:]
        if not head and rest:
            head, rest = rest[0].split(), rest[1:]
    try:
        nv, nf = int(head[0]), int(head[1])
    except (IndexError, ValueError):
        raise InputError(f"{label}: OFF without its vertex and face counts after 'OFF'; "
                         "export the file again") from None
    if nv < 0 or nf < 0:
        raise InputError(f"{label}: OFF header announces {nv} vertices and {nf} faces; "
                         "counts cannot be negative: export the file again")
    if len(rest) != nv + nf:
        what = "truncated" if len(rest) < nv + nf else "more lines than announced"
        raise InputError(f"{label}: OFF header announces {nv} vertices and {nf} faces "
                         f"({nv + nf} lines) but the file holds {len(rest)} ({what}); "
                         "export the file again")


def check_ply(data: bytes, label: str) -> None:
    """Refuse an ASCII PLY whose body does not hold the element lines its header announces.

    (trimesh already refuses binary PLY of the wrong length, and reads a short ASCII body as
    fewer faces.) Cost: O(file size).
    """
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        return  # trimesh's own error names it
    header = data[:end].decode("latin-1").splitlines()
    if not any(ln.split()[:2] == ["format", "ascii"] for ln in header if ln.strip()):
        return
    counts = []
    for ln in header:
        words = ln.split()
        if len(words) == 3 and words[0] == "element":
            try:
                counts.append((words[1], int(words[2])))
            except ValueError:
                raise InputError(f"{label}: PLY element {words[1]!r} has count {words[2]!r}, "
                                 "not a whole number; export the file again") from None
    body = data[end + len(b"end_header"):].decode("latin-1").split("\n", 1)
    lines = [ln for ln in (body[1] if len(body) > 1 else "").splitlines() if ln.strip()]
    want = sum(n for _, n in counts)
    if len(lines) != want:
        told = " and ".join(f"{n} {name}" for name, n in counts)
        what = "truncated" if len(lines) < want else "more lines than announced"
        raise InputError(f"{label}: ASCII PLY header announces {told} ({want} lines) but the "
                         f"file holds {len(lines)} ({what}); export the file again")


def load_triangles(data: bytes, suffix: str, label: str) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    {".stl": check_stl, ".off": check_off, ".ply": check_ply}.get(
        suffix, lambda *_: None)(data, label)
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
                         f"({one_line(exc)}); check the file and its extension") from None
    finally:
        log.setLevel(level)
    return verts, tris.reshape(-1, 3) if tris.size else np.empty((0, 3), dtype=np.int64)



def triangle_surface(verts: np.ndarray, tris: np.ndarray, nm: str, label: str,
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
            raise InputError(f"{label}: could not be voxelized ({one_line(exc)}); repair the "
                             "mesh or try another --pitch") from None
    if len(vox) == 0:
        raise InputError(f"{label}: no voxel centre lies inside the mesh at pitch {step:g}; "
                         "give a smaller --pitch or a larger --resolution")
    return limited_voxel_surface(vox, nm, label, tuple(notes))

