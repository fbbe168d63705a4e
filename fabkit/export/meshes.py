"""Mesh exports of an assembly: binary STL (all bodies) and 3MF (one object, a named part per body).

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
ZIP_LEVEL = 1


def part_mesh(m: Manifold) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) float64, triangles (T, 3) int64) of a manifold (its double-precision
    mesh: the STEP B-rep is read off these coordinates)."""
    mesh = m.to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    t = np.asarray(mesh.tri_verts, dtype=np.int64)
    return v, t


def is_closed(tris: np.ndarray) -> bool:
    """True when every directed edge has its reverse exactly once (closed, oriented, manifold).
    Cost: O(T log T) in numpy."""
    tris = np.asarray(tris, dtype=np.int64)
    if not len(tris):
        return True
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    n = int(e.max()) + 1
    fwd = np.sort(e[:, 0] * n + e[:, 1])
    if (fwd[1:] == fwd[:-1]).any():
        return False  # a directed edge twice
    back = e[:, 1] * n + e[:, 0]
    pos = np.minimum(np.searchsorted(fwd, back), len(fwd) - 1)
    return bool((fwd[pos] == back).all())


class MeshCache:
    """Triangle meshes of distinct parts, keyed like the assembly's part keys. ``known(key)``:
    a part's mesh as evaluated, or None (PartBuilder.mesh_arrays: numbered panels evaluated
    in worker processes, whose rebuilt manifolds list their triangles in another order)."""

    def __init__(self, part, known=None) -> None:
        self.part = part
        self.known = known
        self.meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def get(self, key) -> tuple[np.ndarray, np.ndarray]:
        k = repr(key)
        if k not in self.meshes:
            got = self.known(key) if self.known is not None else None
            self.meshes[k] = got if got is not None else part_mesh(self.part(key))
        return self.meshes[k]


def assembly_meshes(asm) -> MeshCache:
    """The assembly's part meshes as numpy arrays, converted from manifold3d once per part for
    every writer (kept on the assembly: STL, 3MF, STEP and pictures read the same arrays)."""
    got = getattr(asm, "_export_meshes", None)
    if got is None:
        got = MeshCache(asm.builder.part, asm.builder.mesh_arrays)
        asm._export_meshes = got
    return got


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


def _vertices_xml(v: np.ndarray) -> str:
    # one %-format over every number at once: the same text as a per-vertex f-string, 4x faster
    return ('<vertex x="%.6g" y="%.6g" z="%.6g"/>' * len(v)) % tuple(v.ravel().tolist())


def _triangles_xml(t: np.ndarray, colour: np.ndarray | None = None) -> str:
    if colour is None:
        return ('<triangle v1="%d" v2="%d" v3="%d"/>' * len(t)) % tuple(t.ravel().tolist())
    rows = np.column_stack([t, colour]).ravel().tolist()
    return ('<triangle v1="%d" v2="%d" v3="%d" pid="1" p1="%d"/>' * len(t)) % tuple(rows)


def _xml_attr(s: str) -> str:
    return (s.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


SLIC3R_CONFIG = "Metadata/Slic3r_PE_model.config"
"""PrusaSlicer's per-object metadata inside a 3MF: the named volumes (parts) of each object
as ranges of its triangles. PrusaSlicer, SuperSlicer and PrusaSlicer-derived slicers read it."""


def write_3mf(path: Path, names: Sequence[str], keys: Sequence, transforms: np.ndarray,
              cache: MeshCache, colours: Sequence[str] | None = None, unit: str = "millimeter",
              object_name: str = "stack") -> int:
    """3MF holding every body as a named part of ONE object; returns the number of parts.

    Why one object: a slicer must get the assembly as printed. PrusaSlicer 2.5 turns every
    3MF object, and every component of a component object, into an object of its own and
    drops each onto the bed (measured: a 67-body stack of 111 mm sliced 12.65 mm tall). So
    the file has one mesh object ``object_name`` whose mesh is every body placed by its
    transform (world coordinates, as printed), the bodies' triangles consecutive in body
    order, and PrusaSlicer's ``Metadata/Slic3r_PE_model.config`` naming each triangle range
    as a part (``panel-NNNN``, ``hinge-AAAA-BBBB``), so the slicer shows one object with
    named parts in place. Any 3MF reader gets the whole stack in world coordinates; a
    reader of the config (:func:`read_3mf_bodies`) gets every body by its name.
    ``colours``: optional "#RRGGBB" per body, written as a core-spec basematerials group
    (one entry per distinct colour, sorted) and a property on every triangle.
    Cost: O(triangles written); output bytes deterministic.
    """
    mat_xml, pid_of = "", {}
    if colours is not None:
        uniq = sorted(set(colours))
        pid_of = {c: i for i, c in enumerate(uniq)}
        mat_xml = '<basematerials id="1">' + "".join(
            f'<base name="{c}" displaycolor="{c}"/>' for c in uniq) + "</basematerials>"
    verts, tris, volumes = [], [], []
    nv = nt = 0
    for i, (name, key, m) in enumerate(zip(names, keys, transforms, strict=True)):
        v, t = cache.get(key)
        colour = None if colours is None else np.full(len(t), pid_of[colours[i]])
        verts.append(_vertices_xml(_placed(v, m)))
        tris.append(_triangles_xml(t + nv, colour))
        volumes.append((name, nt, nt + len(t) - 1))
        nv += len(v)
        nt += len(t)
    obj_id = 2
    mat = ' pid="1" pindex="0"' if colours is not None else ""
    obj = (f'<object id="{obj_id}" type="model" name="{_xml_attr(object_name)}"{mat}><mesh>'
           f'<vertices>{"".join(verts)}</vertices><triangles>{"".join(tris)}</triangles>'
           "</mesh></object>")
    model = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             f'<model unit="{unit}" xml:lang="en-US" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
             f"<resources>{mat_xml}{obj}</resources>"
             f'<build><item objectid="{obj_id}"/></build></model>')
    config = ('<?xml version="1.0" encoding="UTF-8"?>\n<config>\n'
              f' <object id="{obj_id}" instances_count="1">\n'
              f'  <metadata type="object" key="name" value="{_xml_attr(object_name)}"/>\n'
              + "".join(f'  <volume firstid="{a}" lastid="{b}">\n'
                        f'   <metadata type="volume" key="name" value="{_xml_attr(n)}"/>\n'
                        '   <metadata type="volume" key="volume_type" value="ModelPart"/>\n'
                        "  </volume>\n" for n, a, b in volumes)
              + " </object>\n</config>\n")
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
                           ("3D/3dmodel.model", model), (SLIC3R_CONFIG, config)):
            info = zipfile.ZipInfo(name, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            # level 1: the mesh text deflates 4x faster than at the default 6, ~20 % larger
            z.writestr(info, data, compresslevel=ZIP_LEVEL)
    return len(volumes)


def read_3mf_bodies(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{part name: (vertices, triangles)} of a 3MF written by :func:`write_3mf`, in world
    coordinates (the build item's object mesh split by the PrusaSlicer config's triangle
    ranges); each body's vertices are only those its triangles use. Cost: O(file size)."""
    import xml.etree.ElementTree as ET

    ns = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("3D/3dmodel.model"))
        config = ET.fromstring(z.read(SLIC3R_CONFIG))
    item = root.find(f"{ns}build/{ns}item").get("objectid")
    obj = next(o for o in root.iter(f"{ns}object") if o.get("id") == item)
    v = np.array([[float(e.get(k)) for k in "xyz"] for e in obj.iter(f"{ns}vertex")])
    t = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")]
                  for e in obj.iter(f"{ns}triangle")], dtype=np.int64)
    cobj = next(o for o in config.iter("object") if o.get("id") == item)
    out = {}
    for vol in cobj.iter("volume"):
        name = next(m.get("value") for m in vol.iter("metadata") if m.get("key") == "name")
        tt = t[int(vol.get("firstid")):int(vol.get("lastid")) + 1]
        used, inv = np.unique(tt, return_inverse=True)
        out[name] = (v[used], inv.reshape(-1, 3))
    return out
