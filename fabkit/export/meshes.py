"""Mesh exports of an assembly: binary STL (all bodies) and 3MF (one object, a named part per body).

Each distinct part's triangle mesh is taken from manifold3d once and placed per body with its
rigid transform, so the cost is O(triangles written). Output bytes are deterministic (fixed
STL header; 3MF zip entries with a fixed timestamp, bodies in assembly order).
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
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
    Cost: two sorts of 3T keys in numpy."""
    tris = np.asarray(tris, dtype=np.int64)
    if not len(tris):
        return True
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    n = int(e.max()) + 1
    fwd = np.sort(e[:, 0] * n + e[:, 1])
    if (fwd[1:] == fwd[:-1]).any():
        return False  # a directed edge twice
    # the reversed edges, sorted, are the same set: each edge's reverse there exactly once
    return bool(np.array_equal(np.sort(e[:, 1] * n + e[:, 0]), fwd))


def all_closed(meshes: dict[str, tuple[np.ndarray, np.ndarray]]) -> str | None:
    """None when every mesh {name: (vertices, triangles)} :func:`is_closed`, else the name
    of the first that is not. Cost: one :func:`is_closed` of all the triangles at once (the
    meshes' vertex indices offset apart, so no edge joins two meshes)."""
    tris, nv = [], 0
    for v, t in meshes.values():
        tris.append(np.asarray(t, dtype=np.int64) + nv)
        nv += len(v)
    if not tris or is_closed(np.concatenate(tris)):
        return None
    return next(k for k, (_, t) in meshes.items() if not is_closed(t))


class MeshCache:
    """Triangle meshes of distinct parts, keyed like the assembly's part keys. ``known(key)``:
    a part's mesh as evaluated, or None (PartBuilder.mesh_arrays: numbered panels evaluated
    in worker processes, whose rebuilt manifolds list their triangles in another order).
    Also keeps the 3MF triangle text of a body list (:meth:`triangles_xml`): the stacked,
    folded and plate files of one stack list the same triangles."""

    def __init__(self, part, known=None) -> None:
        self.part = part
        self.known = known
        self.meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._names: dict[int, tuple[object, str]] = {}  # id(key) -> (key, repr(key))
        self._texts: dict[tuple, Deflated] = {}

    def name(self, key) -> str:
        """repr(key), the mesh's name, taken once per key object (a panel key's repr is long:
        ~0.1 ms)."""
        got = self._names.get(id(key))
        if got is None or got[0] is not key:
            got = self._names[id(key)] = (key, repr(key))
        return got[1]

    def get(self, key) -> tuple[np.ndarray, np.ndarray]:
        k = self.name(key)
        got = self.meshes.get(k)
        if got is None:
            got = self.known(key) if self.known is not None else None
            got = self.meshes[k] = got if got is not None else part_mesh(self.part(key))
        return got

    def triangles_xml(self, keys: Sequence, pids: Sequence[int] | None,
                      placed: Placed) -> Deflated:
        """The 3MF triangle text of the bodies ``keys`` as ``placed`` (``pids``: each body's
        base material index, or None), made and compressed once per list of keys and pids:
        it does not depend on the placement. Cost: O(triangles) the first time."""
        k = (tuple(self.name(q) for q in keys), None if pids is None else tuple(pids))
        got = self._texts.get(k)
        if got is None:
            colour = (None if pids is None else
                      np.repeat(np.asarray(pids, dtype=np.int64), placed.counts[:, 1]))
            got = self._texts[k] = Deflated(_triangles_xml(placed.triangles, colour))
        return got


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


@dataclass(frozen=True)
class Placed:
    """Every body's mesh placed in world coordinates, concatenated in body order (what the
    STL and the 3MF of one set of bodies both write): ``vertices`` (V, 3) float64,
    ``triangles`` (T, 3) int64 into them, ``counts`` (B, 2) each body's (vertices, triangles)."""

    vertices: np.ndarray
    triangles: np.ndarray
    counts: np.ndarray


def place(keys: Sequence, transforms: np.ndarray, cache: MeshCache) -> Placed:
    """The bodies keys[i] placed by transforms[i] (:class:`Placed`). Cost: one small matrix
    product per body, O(vertices + triangles) copies."""
    verts, tris, counts = [], [], []
    nv = 0
    for key, m in zip(keys, transforms, strict=True):
        v, t = cache.get(key)
        verts.append(_placed(v, m))
        tris.append(t + nv)
        counts.append((len(v), len(t)))
        nv += len(v)
    if not verts:
        return Placed(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros((0, 2), np.int64))
    return Placed(np.concatenate(verts), np.concatenate(tris),
                  np.array(counts, dtype=np.int64).reshape(-1, 2))


_CHUNK = 1 << 18
"""Rows (triangles, vertices) formatted or written at once: bounds the temporary arrays."""

_STL_RECORD = np.dtype([("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")])


def write_stl(path: Path, keys: Sequence, transforms: np.ndarray, cache: MeshCache,
              header: str = "fabkit", placed: Placed | None = None) -> int:
    """Binary STL of every body (keys[i] placed by transforms[i], or the bodies ``placed``
    already); returns the triangle count. Each facet's normal is its unit cross product
    (zero for a degenerate one). Cost: O(triangles) in numpy, in chunks of :data:`_CHUNK`."""
    pl = place(keys, transforms, cache) if placed is None else placed
    v, t = pl.vertices, pl.triangles
    with open(path, "wb") as fh:
        fh.write(header.encode()[:80].ljust(80, b" "))
        fh.write(np.uint32(len(t)).tobytes())
        for i in range(0, len(t), _CHUNK):
            tri = v[t[i:i + _CHUNK]]  # (C, 3, 3)
            n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            ln = np.linalg.norm(n, axis=1, keepdims=True)
            n = np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)
            rec = np.zeros(len(tri), _STL_RECORD)
            rec["n"], rec["v"] = n, tri
            fh.write(rec.tobytes())
    return len(t)


# --- 3MF text, formatted in numpy: rows of fixed literals and decimal numbers --------------
COORD_DECIMALS = 4
"""Decimals of a 3MF vertex coordinate (mm): 0.1 um (finer than "%.6g" beyond 10 mm),
trailing zeros and a lone point dropped ("12.5", "-3", "0.0625")."""

_GROUP = np.array([[ord(c) for c in f"{i:04d}"] for i in range(10_000)], dtype=np.uint8)
"""The four ASCII digits of every number below 10 000 (numbers are written four digits at a
time; four decimals are one look-up)."""
_FRACTION = np.flip(np.logical_or.accumulate(np.flip(_GROUP != ord("0"), axis=1), axis=1),
                    axis=1)
"""Which of the four decimal digits of 0.dddd to write: up to its last non-zero digit."""


def _int_columns(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(digits (N, W) uint8 ASCII, keep (N, W) bool) of the non-negative integers ``a``
    right-aligned in W columns (W: the most digits), keep marking each number's own digits
    (0 is "0"). Cost: O(N W) in numpy (one table look-up per four digits)."""
    a = np.asarray(a, dtype=np.int64)
    width = max(1, len(str(int(a.max(initial=0)))))
    groups, rest = [], a
    for _ in range(-(-width // 4)):
        rest, low = np.divmod(rest, 10_000)
        groups.append(_GROUP[low])
    digits = np.concatenate(groups[::-1], axis=1)[:, -width:]
    scale = 10 ** np.arange(width - 1, -1, -1, dtype=np.int64)
    keep = a[:, None] >= scale  # no leading zeros ...
    keep[:, -1] = True  # ... and at least the units digit
    return digits, keep


def _fixed_columns(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(characters, keep) of the numbers ``x`` with :data:`COORD_DECIMALS` decimals, rounded
    half to even, without trailing zeros or a lone point, "-" only before a non-zero number."""
    q = np.rint(np.asarray(x, dtype=np.float64) * 1e4).astype(np.int64)
    ip, fp = np.divmod(np.abs(q), 10_000)
    ic, ik = _int_columns(ip)
    n = len(q)
    chars = np.concatenate([np.full((n, 1), ord("-"), np.uint8), ic,
                            np.full((n, 1), ord("."), np.uint8), _GROUP[fp]], axis=1)
    keep = np.concatenate([(q < 0)[:, None], ik, (fp != 0)[:, None], _FRACTION[fp]], axis=1)
    return chars, keep


def _rows_text(parts: list, n: int) -> bytes:
    """The bytes of ``n`` rows, each the concatenation of ``parts``: a bytes literal, or a
    (characters (n, W), keep (n, W)) column block of which the kept characters are written."""
    chars, keep = [], []
    for p in parts:
        if isinstance(p, bytes):
            lit = np.frombuffer(p, dtype=np.uint8)
            chars.append(np.broadcast_to(lit, (n, len(lit))))
            keep.append(np.ones((n, len(lit)), dtype=bool))
        else:
            chars.append(p[0])
            keep.append(p[1])
    return np.concatenate(chars, axis=1)[np.concatenate(keep, axis=1)].tobytes()


def _coords_fit(v: np.ndarray) -> bool:
    return not len(v) or float(np.abs(v).max()) < 1e12  # q = v * 1e4 within int64


def _vertices_xml(v: np.ndarray) -> bytes:
    """``<vertex x=".." y=".." z=".."/>`` for every row of ``v`` (:data:`COORD_DECIMALS`).
    Cost: O(V) in numpy."""
    if not _coords_fit(v):
        raise RuntimeError("3MF coordinates beyond 1e12 mm (a bug: no model is that large)")
    out = []
    for i in range(0, len(v), _CHUNK):
        c = v[i:i + _CHUNK]
        cols = [_fixed_columns(c[:, a]) for a in range(3)]
        out.append(_rows_text([b'<vertex x="', cols[0], b'" y="', cols[1], b'" z="', cols[2],
                               b'"/>'], len(c)))
    return b"".join(out)


def _triangles_xml(t: np.ndarray, colour: np.ndarray | None = None) -> bytes:
    """``<triangle v1=".." v2=".." v3=".."/>`` for every row of ``t`` (with ``colour``: the
    base material index p1 of each, pid 1). Cost: O(T) in numpy."""
    out = []
    for i in range(0, len(t), _CHUNK):
        c = t[i:i + _CHUNK]
        parts = [b'<triangle v1="', _int_columns(c[:, 0]), b'" v2="', _int_columns(c[:, 1]),
                 b'" v3="', _int_columns(c[:, 2])]
        if colour is None:
            parts.append(b'"/>')
        else:
            parts += [b'" pid="1" p1="', _int_columns(colour[i:i + _CHUNK]), b'"/>']
        out.append(_rows_text(parts, len(c)))
    return b"".join(out)


def _xml_attr(s: str) -> str:
    return (s.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            .replace(">", "&gt;"))


SLIC3R_CONFIG = "Metadata/Slic3r_PE_model.config"
"""PrusaSlicer's per-object metadata inside a 3MF: the named volumes (parts) of each object
as ranges of its triangles. PrusaSlicer, SuperSlicer and PrusaSlicer-derived slicers read it."""


class Deflated:
    """A piece of a zip entry's data and its raw deflate stream (:data:`ZIP_LEVEL`), ended by
    a sync flush so that other pieces' streams may follow it: one compression for every file
    that holds the same text (the stacked, folded and plate files list the same triangles).
    Cost: one compression, kept with the text."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        c = zlib.compressobj(ZIP_LEVEL, zlib.DEFLATED, -15)
        self.stream = c.compress(data) + c.flush(zlib.Z_SYNC_FLUSH)


_END_BLOCK = zlib.compressobj(ZIP_LEVEL, zlib.DEFLATED, -15).flush(zlib.Z_FINISH)
"""The empty final deflate block that ends an entry made of :class:`Deflated` pieces."""


def _dos_time(t: tuple[int, int, int, int, int, int]) -> tuple[int, int]:
    return (t[3] << 11 | t[4] << 5 | t[5] // 2, (t[0] - 1980) << 9 | t[1] << 5 | t[2])


def write_zip(path: Path, entries: Sequence[tuple[str, Sequence[bytes | Deflated]]]) -> None:
    """A zip file of ``entries`` (name, pieces): each entry's data the pieces in order,
    deflated (a bytes piece compressed here, a :class:`Deflated` one as it was), stamped
    with a fixed time, so that the bytes depend on the data alone. RuntimeError beyond
    4 GiB (no zip64: a build folder's model is a few hundred MB). Cost: the compression of
    the bytes pieces and a CRC of all."""
    import struct

    tm, dt = _dos_time(_ZIP_TIME)
    head, central, at = [], [], 0
    with open(path, "wb") as fh:
        for name, pieces in entries:
            crc, size, streams = 0, 0, []
            for p in pieces:
                d = p if isinstance(p, Deflated) else Deflated(p)
                crc, size = zlib.crc32(d.data, crc), size + len(d.data)
                streams.append(d.stream)
            streams.append(_END_BLOCK)
            packed = sum(len(x) for x in streams)
            if max(size, packed, at) >= 1 << 32:
                raise RuntimeError(f"{path}: {name} beyond 4 GiB (zip64 is not written)")
            raw = name.encode()
            fixed = struct.pack("<HHHHHIII", 20, 0, 8, tm, dt, crc, packed, size)
            head = struct.pack("<I", 0x04034B50) + fixed + struct.pack("<HH", len(raw), 0) + raw
            fh.write(head)
            for x in streams:
                fh.write(x)
            central.append(struct.pack("<IH", 0x02014B50, 20) + fixed
                           + struct.pack("<HHHHHII", len(raw), 0, 0, 0, 0, 0, at) + raw)
            at += len(head) + packed
        cd = b"".join(central)
        fh.write(cd + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(central), len(central),
                                  len(cd), at, 0))


def _materials(colours: Sequence[str] | None) -> tuple[str, list[int] | None]:
    """(the basematerials group, each body's index in it) of "#RRGGBB" ``colours`` (one entry
    per distinct colour, sorted); ("", None) without colours."""
    if colours is None:
        return "", None
    uniq = sorted(set(colours))
    pid_of = {c: i for i, c in enumerate(uniq)}
    return ('<basematerials id="1">' + "".join(f'<base name="{c}" displaycolor="{c}"/>'
                                               for c in uniq) + "</basematerials>",
            [pid_of[c] for c in colours])


def prepare_3mf(keys: Sequence, transforms: np.ndarray, cache: MeshCache,
                colours: Sequence[str] | None = None) -> None:
    """Make the triangle text that :func:`write_3mf` of these bodies writes, in ``cache``
    now (so that writers forked after it share it). Cost: that of one file's triangles."""
    cache.triangles_xml(keys, _materials(colours)[1], place(keys, transforms, cache))


def write_3mf(path: Path, names: Sequence[str], keys: Sequence, transforms: np.ndarray,
              cache: MeshCache, colours: Sequence[str] | None = None, unit: str = "millimeter",
              object_name: str = "stack", placed: Placed | None = None) -> int:
    """3MF holding every body as a named part of ONE object; returns the number of parts.

    Why one object: a slicer must get the assembly as printed. PrusaSlicer 2.5 turns every
    3MF object, and every component of a component object, into an object of its own and
    drops each onto the bed (measured: a 67-body stack of 111 mm sliced 12.65 mm tall). So
    the file has one mesh object ``object_name`` whose mesh is every body placed by its
    transform (world coordinates, as printed; or the bodies ``placed`` already), the bodies'
    triangles consecutive in body order, and PrusaSlicer's ``Metadata/Slic3r_PE_model.config``
    naming each triangle range as a part (``panel-NNNN``, ``hinge-AAAA-BBBB``), so the slicer
    shows one object with named parts in place. Any 3MF reader gets the whole stack in world
    coordinates; a reader of the config (:func:`read_3mf_bodies`) gets every body by its name.
    ``colours``: optional "#RRGGBB" per body, written as a core-spec basematerials group
    (one entry per distinct colour, sorted) and a property on every triangle. Coordinates
    are written with :data:`COORD_DECIMALS` decimals.
    Cost: O(triangles written) in numpy; output bytes deterministic.
    """
    pl = place(keys, transforms, cache) if placed is None else placed
    mat_xml, pids = _materials(colours)
    ends = np.cumsum(pl.counts[:, 1])
    volumes = [(n, int(e - c), int(e) - 1)
               for n, e, c in zip(names, ends, pl.counts[:, 1], strict=True)]
    obj_id = 2
    mat = ' pid="1" pindex="0"' if colours is not None else ""
    model = [
        ('<?xml version="1.0" encoding="UTF-8"?>\n'
         f'<model unit="{unit}" xml:lang="en-US" '
         'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">'
         f"<resources>{mat_xml}"
         f'<object id="{obj_id}" type="model" name="{_xml_attr(object_name)}"{mat}><mesh>'
         "<vertices>").encode() + _vertices_xml(pl.vertices) + b"</vertices><triangles>",
        cache.triangles_xml(keys, pids, pl),
        (f'</triangles></mesh></object></resources><build><item objectid="{obj_id}"/>'
         "</build></model>").encode()]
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
    # level 1 (ZIP_LEVEL): the mesh text deflates 4x faster than at the default 6, ~20 % larger
    write_zip(path, [("[Content_Types].xml", [content_types.encode()]),
                     ("_rels/.rels", [rels.encode()]), ("3D/3dmodel.model", model),
                     (SLIC3R_CONFIG, [config.encode()])])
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
