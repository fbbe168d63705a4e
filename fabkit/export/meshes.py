"""Mesh exports of an assembly: binary STL (all bodies) and 3MF (one named object per body).

Each distinct part's triangle mesh is taken from manifold3d once and placed per body with its
rigid transform, so the cost is O(triangles written). Output bytes are deterministic (fixed
STL header; 3MF zip entries with a fixed timestamp, bodies in assembly order).
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from manifold3d import Manifold

_ZIP_TIME = (2020, 1, 1, 0, 0, 0)


def part_mesh(m: Manifold) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, triangles (T, 3) int64) of a manifold."""
    mesh = m.to_mesh()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    t = np.asarray(mesh.tri_verts, dtype=np.int64)
    return v, t


def is_closed(tris: np.ndarray) -> bool:
    """True when every directed edge has its reverse exactly once (closed, oriented, manifold)."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    fwd = {tuple(x) for x in e.tolist()}
    if len(fwd) != len(e):
        return False
    return all((b, a) in fwd for a, b in fwd)


class MeshCache:
    """Triangle meshes of distinct parts, keyed like the assembly's part keys."""

    def __init__(self, part) -> None:
        self.part = part
        self.meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def get(self, key) -> tuple[np.ndarray, np.ndarray]:
        k = repr(key)
        if k not in self.meshes:
            self.meshes[k] = part_mesh(self.part(key))
        return self.meshes[k]


def _placed(v: np.ndarray, m: np.ndarray) -> np.ndarray:
    return v @ m[:3, :3].T + m[:3, 3]


def write_stl(path: Path, keys: Sequence, transforms: np.ndarray, cache: MeshCache,
              header: str = "fabkit") -> int:
    """Binary STL of every body (keys[i] placed by transforms[i]); returns the triangle count."""
    dtype = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])
    chunks = []
    total = 0
    for key, m in zip(keys, transforms, strict=True):
        v, t = cache.get(key)
        tri = _placed(v, m)[t]  # (T, 3, 3)
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        ln = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
        rec = np.zeros(len(t), dtype)
        rec["n"], rec["v"] = n, tri
        chunks.append(rec)
        total += len(t)
    with open(path, "wb") as fh:
        fh.write(header.encode()[:80].ljust(80, b" "))
        fh.write(np.uint32(total).tobytes())
        for c in chunks:
            fh.write(c.tobytes())
    return total


def _mesh_xml(v: np.ndarray, t: np.ndarray) -> str:
    verts = "".join(f'<vertex x="{x:.6g}" y="{y:.6g}" z="{z:.6g}"/>' for x, y, z in v.tolist())
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in t.tolist())
    return f"<mesh><vertices>{verts}</vertices><triangles>{tris}</triangles></mesh>"


def _xml_attr(s: str) -> str:
    return (s.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


def write_3mf(path: Path, names: Sequence[str], keys: Sequence, transforms: np.ndarray,
              cache: MeshCache, colours: Sequence[str] | None = None, unit: str = "millimeter",
              instanced: bool = True) -> int:
    """3MF with one named object per body; returns the number of objects.

    ``instanced``: each distinct part's mesh is stored once and every body is an object whose
    single component references it with the body's transform (3MF core spec components), so
    the file stays small for large models; else every body carries its own placed mesh.
    ``colours``: optional "#RRGGBB" per body (a basematerials group, one entry per colour).
    """
    objs, items = [], []
    mat_xml, pid_of = "", {}
    if colours is not None:
        uniq = sorted(set(colours))
        pid_of = {c: i for i, c in enumerate(uniq)}
        mat_xml = '<basematerials id="1">' + "".join(
            f'<base name="{c}" displaycolor="{c}"/>' for c in uniq) + "</basematerials>"
    next_id = 2
    part_id: dict[str, int] = {}
    if instanced:
        for key in keys:
            k = repr(key)
            if k not in part_id:
                v, t = cache.get(key)
                part_id[k] = next_id
                objs.append(f'<object id="{next_id}" type="model" name="part-{len(part_id)}">'
                            f"{_mesh_xml(v, t)}</object>")
                next_id += 1
    for i, (name, key, m) in enumerate(zip(names, keys, transforms, strict=True)):
        mat = f' pid="1" pindex="{pid_of[colours[i]]}"' if colours is not None else ""
        if instanced:
            r = m[:3, :3]
            tr = " ".join(f"{x:.9g}" for x in [*r[:, 0], *r[:, 1], *r[:, 2], *m[:3, 3]])
            body = (f'<components><component objectid="{part_id[repr(key)]}" '
                    f'transform="{tr}"/></components>')
        else:
            v, t = cache.get(key)
            body = _mesh_xml(_placed(v, m), t)
        objs.append(f'<object id="{next_id}" type="model" name="{_xml_attr(name)}"{mat}>'
                    f"{body}</object>")
        items.append(f'<item objectid="{next_id}"/>')
        next_id += 1
    model = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             f'<model unit="{unit}" xml:lang="en-US" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
             f"<resources>{mat_xml}{''.join(objs)}</resources>"
             f"<build>{''.join(items)}</build></model>")
    content_types = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
        '<Default Extension="rels" '
        'ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
        '<Default Extension="model" '
        'ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
            '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
            'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>'
            "</Relationships>")
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name, data in (("[Content_Types].xml", content_types), ("_rels/.rels", rels),
                           ("3D/3dmodel.model", model)):
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(info, data)
    return len(items)
