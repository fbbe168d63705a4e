"""STEP export: the parts' one meshes as exact polyhedral B-reps in a named, coloured assembly.

Every distinct part (a panel kind) is the manifold3d solid the checks measured and STL / 3MF
carry; its B-rep is that polyhedron with each planar region one face
(:func:`fabkit.fabrication.brep.brep_from_mesh`), so the STEP solid is the checked solid by
construction. This module writes ISO 10303-21 (AP214, AUTOMOTIVE_DESIGN) text itself, in one
fixed order, so the bytes depend on the input alone (no hash-map order, no process counters,
no renumbering pass). The file is: the shared contexts; every part once as a
MANIFOLD_SOLID_BREP in its own PRODUCT (named after the first body that uses it; one product
per part kind and pile, coloured in the pile's colour, fabkit.piles); then the assembly
model -> pile-N -> bodies, every body a NEXT_ASSEMBLY_USAGE_OCCURRENCE named like the body
(``panel-NNNN``) with its placement. stacked.step and folded.step share everything but the
placements, so the parts' text is made once and written into both.
Cost: O(triangles of the distinct parts) for the B-reps and text, O(bodies) per file.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fabkit.fabrication.assembly import Assembly
from fabkit.fabrication.brep import Brep, Loops, brep_from_mesh, breps_from_meshes
from fabkit.piles import pile_number, pile_rgb

TIMESTAMP = "2020-01-01T00:00:00"  # fixed: files repeat byte for byte
DIGITS = 9  # decimals of a coordinate in mm (1e-9 mm; OpenCascade's tolerance is 1e-7)

# entities every file starts with (numbers fixed): contexts, units, the identity placement
_CTX, _PD_CTX, _REP_CTX, _IDENTITY = 3, 4, 9, 13
_HEAD = [
    "APPLICATION_CONTEXT('core data for automotive mechanical design processes')",
    "APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#1)",
    "PRODUCT_CONTEXT('',#1,'mechanical')",
    "PRODUCT_DEFINITION_CONTEXT('part definition',#1,'design')",
    "( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )",
    "( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )",
    "( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )",
    "UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#5,'distance_accuracy_value',"
    "'confusion accuracy')",
    "( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#8)) "
    "GLOBAL_UNIT_ASSIGNED_CONTEXT((#5,#6,#7)) REPRESENTATION_CONTEXT('Context #1',"
    "'3D Context with UNIT and UNCERTAINTY') )",
    "CARTESIAN_POINT('',(0.,0.,0.))",
    "DIRECTION('',(0.,0.,1.))",
    "DIRECTION('',(1.,0.,0.))",
    "AXIS2_PLACEMENT_3D('',#10,#11,#12)",
]


def step_string(s: str) -> str:
    """``s`` as a STEP string literal: quotes and backslashes doubled, anything outside
    printable ASCII as \\X2\\ hex (ISO 10303-21 7.3.3)."""
    out = []
    for ch in s:
        if ch == "'":
            out.append("''")
        elif ch == "\\":
            out.append("\\\\")
        elif " " <= ch <= "~":
            out.append(ch)
        else:
            out.append("\\X2\\" + "".join(f"{b:02X}" for b in ch.encode("utf-16-be")) + "\\X0\\")
    return "'" + "".join(out) + "'"


def _real(x: float) -> str:
    """A STEP REAL (always a decimal point, upper-case exponent), shortest round trip."""
    s = repr(x + 0.0)  # + 0.0: no "-0.0"
    if "e" in s:
        m, e = s.split("e")
        return (m if "." in m else m + ".") + "E" + e
    return s


_BARE_MANTISSA = re.compile(r"(?<![\d.])(\d)e")


def _triples(a: np.ndarray) -> list[str]:
    """"(x,y,z)" of every row of ``a`` (rounded to DIGITS decimals), each number as
    :func:`_real` writes it (:func:`_rounded_triples`)."""
    return _rounded_triples(np.round(np.asarray(a, dtype=np.float64).reshape(-1, 3), DIGITS))


def _rounded_triples(a: np.ndarray) -> list[str]:
    """"(x,y,z)" of every row of the (N, 3) array ``a``, each number as :func:`_real` writes
    it. The whole array is formatted by one ``repr`` of its list (the same shortest
    round-trip digits per float, in C) and patched to STEP REALs with two string passes:
    10x faster than a ``_real`` call per number."""
    if not len(a):
        return []
    text = repr((a + 0.0).tolist())[2:-2].replace(", ", ",")  # + 0.0: no "-0.0"
    if "e" in text:  # 1e-05 -> 1.E-05, 1.5e-05 -> 1.5E-05 (as _real)
        text = _BARE_MANTISSA.sub(r"\1.e", text).replace("e", "E")
    return ["(" + row + ")" for row in text.split("],[")]


def _unit(a: np.ndarray) -> np.ndarray:
    """The rows of ``a`` made unit length and rounded to DIGITS decimals (directions)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    return np.round(a / np.linalg.norm(a, axis=1, keepdims=True), DIGITS) + 0.0


def _unit_triples(a: np.ndarray) -> list[str]:
    """"(x,y,z)" of every row of ``a`` made unit length (directions)."""
    return _rounded_triples(_unit(a))


def _distinct_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the distinct rows of ``a`` in the order they first occur, the index of every row's
    among them). Equal floats are equal text, so this is the text's dedup done on numbers."""
    if not len(a):
        return a, np.zeros(0, dtype=np.int64)
    order = np.lexsort(a.T[::-1])  # stable: a group's first row is its first occurrence
    srt = a[order]
    new = np.r_[True, (srt[1:] != srt[:-1]).any(axis=1)]
    group = np.cumsum(new) - 1  # group of every sorted row
    firsts = order[new]  # the first occurrence of every group
    rank = np.empty(len(firsts), dtype=np.int64)
    rank[np.argsort(firsts)] = np.arange(len(firsts))
    index = np.empty(len(a), dtype=np.int64)
    index[order] = rank[group]
    return a[np.sort(firsts)], index


@dataclass(frozen=True)
class BrepText:
    """What a B-rep's entities need before they are numbered: the coordinates of its points
    and of its distinct directions as text, the direction of every edge, and per face its
    normal, reference direction (indices into ``directions``) and first corner (``faces``),
    its loops (``loops``: fabkit.fabrication.brep.Loops, signed edges), and ``count``, the
    number of entities :func:`brep_entities` writes."""

    points: list[str]
    directions: list[str]
    edges: np.ndarray  # (E, 3) int: start, end, direction
    faces: np.ndarray  # (F, 3) int: normal, reference direction, corner
    loops: Loops
    count: int


def brep_text(b: Brep) -> BrepText:
    """The B-rep ``b`` made ready to number (:class:`BrepText`); equal directions are written
    once. Cost: O(points + edges + faces) in numpy."""
    pts, edges, lp = b.points, b.edges, b.loops
    normals = lp.normals
    firsts = lp.edges[lp.loop_edges[lp.face_loops[:-1]]]  # each face's first loop's first edge
    corner = np.where(firsts > 0, edges[np.abs(firsts) - 1, 0], edges[np.abs(firsts) - 1, 1])
    along = pts[edges[np.abs(firsts) - 1, 1]] - pts[edges[np.abs(firsts) - 1, 0]]
    along *= np.sign(firsts)[:, None]
    ref = along - np.einsum("ij,ij->i", along, normals)[:, None] * normals
    # every direction (edges, then face normals, then reference directions) once, in the
    # order first met; formatted after the dedup (few distinct: mostly the axes)
    units = [_unit(pts[edges[:, 1]] - pts[edges[:, 0]]), _unit(normals), _unit(ref)]
    rows, index = _distinct_rows(np.concatenate(units))
    ne, nf = len(units[0]), len(units[1])
    faces = np.column_stack([index[ne:ne + nf], index[ne + nf:], corner]).astype(np.int64)
    edge_rows = np.column_stack([edges.reshape(-1, 2), index[:ne]]).astype(np.int64)
    count = (2 * len(pts) + 2 * len(rows) + 4 * len(edges)
             + 3 * nf + 2 * (len(lp.loop_edges) - 1) + 2)
    return BrepText(_triples(pts), _rounded_triples(rows), edge_rows, faces, lp, count)


_BOUND = ("FACE_OUTER_BOUND", "FACE_BOUND")


def _face_pattern(lengths: tuple[int, ...]) -> str:
    """The %-format of one face's lines (a face of loops ``lengths`` edges long): its
    AXIS2_PLACEMENT_3D and PLANE, an EDGE_LOOP and FACE_(OUTER_)BOUND per loop, its
    ADVANCED_FACE; every line ends with a newline."""
    out = ["#%d = AXIS2_PLACEMENT_3D('',#%d,#%d,#%d);\n#%d = PLANE('',#%d);\n"]
    for j, n in enumerate(lengths):
        out.append("#%d = EDGE_LOOP('',(" + ",".join(["#%d"] * n) + "));\n"
                   f"#%d = {_BOUND[j > 0]}('',#%d,.T.);\n")
    out.append("#%d = ADVANCED_FACE('',(" + ",".join(["#%d"] * len(lengths))
               + "),#%d,.T.);\n")
    return "".join(out)


_FACE_PATTERNS: dict[tuple[int, ...], str] = {}


def _faces_text(b: BrepText, n: int, base: int, db: int, eb: int) -> tuple[str, list[int]]:
    """(the lines of ``b``'s faces numbered from ``n``, each ending with a newline, the
    number of every ADVANCED_FACE): one %-format over every face at once, its values placed
    by numpy (the same text as a line at a time, several times faster)."""
    lp = b.loops
    nf = len(b.faces)
    fl, le = lp.face_loops, lp.loop_edges
    nl = np.diff(fl)  # loops per face
    ln = np.diff(le)  # edges per loop
    face_of_loop = np.repeat(np.arange(nf), nl)
    j = np.arange(len(ln)) - fl[face_of_loop]  # the loop's place in its face
    # entity numbers: a face is axis, plane, (loop, bound) per loop, advanced face
    a = n + np.r_[0, np.cumsum(3 + 2 * nl)[:-1]].astype(np.int64)
    m = a[face_of_loop] + 2 + 2 * j  # each loop's EDGE_LOOP
    adv = a + 2 + 2 * nl
    # values: face header 6, per loop len + 3, face trailer loops + 2
    size = 6 + np.add.reduceat(ln + 3, fl[:-1]) * (nl > 0) + nl + 2
    fo = np.r_[0, np.cumsum(size)[:-1]].astype(np.int64)
    vals = np.empty(int(size.sum()), dtype=np.int64)
    for k, col in enumerate((a, base + b.faces[:, 2], db + b.faces[:, 0], db + b.faces[:, 1],
                             a + 1, a)):
        vals[fo + k] = col
    before = np.r_[0, np.cumsum(ln + 3)[:-1]].astype(np.int64)  # loops' values before, all
    lo = fo[face_of_loop] + 6 + before - before[fl[:-1]][face_of_loop]
    vals[lo] = m
    s = lp.edges
    refs = np.where(s > 0, eb + 4 * s - 2, eb - 4 * s - 1)
    vals[np.repeat(lo + 1 - le[:-1], ln) + np.arange(len(s))] = refs
    vals[lo + ln + 1] = m + 1
    vals[lo + ln + 2] = m
    to = fo + size - nl - 2  # the trailer
    vals[to] = adv
    vals[np.repeat(to + 1 - fl[:-1], nl) + np.arange(len(ln))] = m + 1
    vals[to + nl + 1] = a + 1
    lens, bounds = ln.tolist(), fl.tolist()
    pats = []
    for f in range(nf):
        key = tuple(lens[bounds[f]:bounds[f + 1]])
        pat = _FACE_PATTERNS.get(key)
        if pat is None:
            pat = _FACE_PATTERNS[key] = _face_pattern(key)
        pats.append(pat)
    return "".join(pats) % tuple(vals.tolist()), adv.tolist()


def brep_entities(b: BrepText, base: int) -> tuple[str, int]:
    """(the entity lines "#N = ...;" of ``b`` numbered from ``base``, the number of its
    MANIFOLD_SOLID_BREP). One CARTESIAN_POINT per vertex (its VERTEX_POINT's, the lines'
    and the planes' point), one DIRECTION and VECTOR per distinct direction, a LINE per edge,
    a PLANE through its first corner per face. Cost: O(entities)."""
    np_, nd = len(b.points), len(b.directions)
    vb, db = base + np_, base + 2 * np_
    xb = db + nd  # vectors
    eb = xb + nd  # edge e: line, edge curve, oriented edge +, oriented edge -
    # the per-entity rows as one %-format each over whole columns: the same text as an
    # f-string per line, several times faster
    ip, idr = range(base, vb), range(db, xb)
    out = [_rows("#%d = CARTESIAN_POINT('',%s);", ip, b.points),
           _rows("#%d = VERTEX_POINT('',#%d);", range(vb, db), ip),
           _rows("#%d = DIRECTION('',%s);", idr, b.directions),
           _rows("#%d = VECTOR('',#%d,1.);", range(xb, eb), idr)]
    n = eb + 4 * len(b.edges)
    if len(b.edges):
        e = np.asarray(b.edges, dtype=np.int64).reshape(-1, 3)
        m = eb + 4 * np.arange(len(e))
        cols = np.column_stack([m, base + e[:, 0], xb + e[:, 2], m + 1, vb + e[:, 0],
                                vb + e[:, 1], m, m + 2, m + 1, m + 3, m + 1])
        out.append(("#%d = LINE('',#%d,#%d);\n#%d = EDGE_CURVE('',#%d,#%d,#%d,.T.);\n"
                    "#%d = ORIENTED_EDGE('',*,*,#%d,.T.);\n#%d = ORIENTED_EDGE('',*,*,#%d,.F.);\n"
                    * len(e))[:-1] % tuple(cols.ravel().tolist()))
    face_ids: list[int] = []
    if len(b.faces):
        text, face_ids = _faces_text(b, n, base, db, eb)
        out.append(text[:-1])
        n += 3 * len(b.faces) + 2 * (len(b.loops.loop_edges) - 1)
    out += [f"#{n} = CLOSED_SHELL('',({','.join(f'#{i}' for i in face_ids)}));",
            f"#{n + 1} = MANIFOLD_SOLID_BREP('',#{n});"]
    if n + 2 != base + b.count:
        raise AssertionError("STEP entity count mismatch")  # a bug in BrepText.count
    return "\n".join([x for x in out if x]), n + 1


def _rows(pattern: str, *columns) -> str:
    """``pattern`` (one line, a %-format) filled from the columns row by row, the lines
    joined by newlines ("" for no rows)."""
    count = len(columns[0])
    if not count:
        return ""
    values = [x for row in zip(*columns, strict=True) for x in row]
    return ((pattern + "\n") * count)[:-1] % tuple(values)


@dataclass(frozen=True)
class StepPart:
    """One PRODUCT of the file: the B-rep of part ``key`` in pile ``pile`` (its colour),
    named after the first body that uses it."""

    key: object
    pile: int
    name: str


class StepParts:
    """The B-reps of an assembly's distinct parts, made ready to write (:class:`BrepText`),
    from the meshes the checks measured (``mesh(key) -> (vertices, triangles)``, e.g.
    fabkit.export.meshes.MeshCache.get), evaluated once per key."""

    def __init__(self, mesh: Callable) -> None:
        self.mesh = mesh
        self._texts: dict[str, BrepText] = {}

    @classmethod
    def of(cls, asm: Assembly) -> StepParts:
        """The B-reps of ``asm``'s parts, from the meshes its other writers use."""
        from fabkit.export.meshes import assembly_meshes

        return cls(assembly_meshes(asm).get)

    def get(self, key) -> BrepText:
        k = repr(key)
        if k not in self._texts:
            self._texts[k] = brep_text(brep_from_mesh(*self.mesh(key)))
        return self._texts[k]

    def prepare(self, keys: Sequence, workers: int = 1,
                on_part: Callable[[int], None] | None = None) -> None:
        """:meth:`get` of every key not yet made, BATCH parts at a time
        (fabrication.brep.breps_from_meshes: the same B-reps as one by one), up to
        ``workers`` batches at once in forked processes (fabkit.parallel); ``on_part(n)`` as
        each batch of n is done."""
        from fabkit.parallel import ordered_map

        todo = list({repr(k): k for k in keys if repr(k) not in self._texts}.values())
        batches = [todo[i:i + BATCH] for i in range(0, len(todo), BATCH)]
        got = ordered_map(_prepare_batch, batches, workers=workers, shared=self, fork=True,
                          on_result=(lambda r: on_part(len(r))) if on_part else None)
        self._texts.update(zip((repr(k) for k in todo), (t for g in got for t in g),
                               strict=True))


def _prepare_batch(parts: StepParts, keys: list) -> list[BrepText]:
    return [brep_text(b) for b in breps_from_meshes([parts.mesh(k) for k in keys])]


def products(asm: Assembly) -> tuple[list[StepPart], list[int]]:
    """(the file's part products in the order of their first body, the product of every
    body): one per (part key, pile)."""
    index: dict = {}
    parts: list[StepPart] = []
    of_body = []
    for b in asm.bodies:
        pile = int(asm.piles[b.panel])
        k = (repr(b.part), pile)
        if k not in index:
            index[k] = len(parts)
            parts.append(StepPart(b.part, pile, b.name))
        of_body.append(index[k])
    return parts, of_body


class _Lines:
    """Entity lines with consecutive numbers from ``start``."""

    def __init__(self, start: int) -> None:
        self.next = start
        self.lines: list[str] = []

    def add(self, text: str) -> int:
        n = self.next
        self.lines.append(f"#{n} = {text};")
        self.next += 1
        return n


def _product(w: _Lines, name: str, rep: str) -> tuple[int, int]:
    """A PRODUCT with its definition and shape representation ``rep`` (text with the
    representation entity's items); returns (product definition, representation)."""
    q = step_string(name)
    prod = w.add(f"PRODUCT({q},{q},'',(#{_CTX}))")
    w.add(f"PRODUCT_RELATED_PRODUCT_CATEGORY('part',$,(#{prod}))")
    pdf = w.add(f"PRODUCT_DEFINITION_FORMATION('','',#{prod})")
    pd = w.add(f"PRODUCT_DEFINITION('design','',#{pdf},#{_PD_CTX})")
    pds = w.add(f"PRODUCT_DEFINITION_SHAPE('','',#{pd})")
    r = w.add(rep)
    w.add(f"SHAPE_DEFINITION_REPRESENTATION(#{pds},#{r})")
    return pd, r


def _placement(w: _Lines, m: np.ndarray) -> int:
    """AXIS2_PLACEMENT_3D of the rigid 4x4 ``m`` (origin, z axis, x axis)."""
    if np.linalg.det(m[:3, :3]) <= 0:
        raise ValueError("a body placement is not a proper rotation")
    o = _triples(m[None, :3, 3])[0]
    z, x = _unit_triples(np.stack([m[:3, 2], m[:3, 0]]))
    p = w.add(f"CARTESIAN_POINT('',{o})")
    dz = w.add(f"DIRECTION('',{z})")
    dx = w.add(f"DIRECTION('',{x})")
    return w.add(f"AXIS2_PLACEMENT_3D('',#{p},#{dz},#{dx})")


def _occurrence(w: _Lines, n: int, name: str, parent: tuple[int, int],
                child: tuple[int, int], axis: int) -> None:
    """``child`` (pd, rep) placed by ``axis`` in ``parent`` (pd, rep) as occurrence ``n``."""
    q = step_string(name)
    nauo = w.add(f"NEXT_ASSEMBLY_USAGE_OCCURRENCE('{n}',{q},'',#{parent[0]},#{child[0]},$)")
    pds = w.add(f"PRODUCT_DEFINITION_SHAPE('Placement','Placement of an item',#{nauo})")
    idt = w.add(f"ITEM_DEFINED_TRANSFORMATION('','',#{_IDENTITY},#{axis})")
    rr = w.add(f"( REPRESENTATION_RELATIONSHIP('','',#{child[1]},#{parent[1]}) "
               f"REPRESENTATION_RELATIONSHIP_WITH_TRANSFORMATION(#{idt}) "
               "SHAPE_REPRESENTATION_RELATIONSHIP() )")
    w.add(f"CONTEXT_DEPENDENT_SHAPE_REPRESENTATION(#{rr},#{pds})")


@dataclass
class StepText:
    """Where the files' shared entities end: the (product definition, representation) of
    every part product and the next free entity number."""

    part_refs: list[tuple[int, int]]
    next: int


BATCH = 32  # parts per piece of text a worker makes


def write_shared(outs: Sequence, asm: Assembly, parts: StepParts, workers: int = 1
                 ) -> StepText:
    """Write into every stream of ``outs`` the entities its files share: the contexts, the
    B-rep of each part product (:func:`products`; made by :meth:`StepParts.prepare` before),
    its PRODUCT and its colour. The parts' text is made up to ``workers`` batches at once in
    forked processes, numbered before and written in order as it comes (never all of it in
    memory), so the bytes do not depend on ``workers``. Cost: O(entities of the parts)."""
    from fabkit.parallel import ordered_map

    prods, _ = products(asm)
    texts = [parts.get(p.key) for p in prods]
    bases, n = [], len(_HEAD) + 1
    for b in texts:
        bases.append(n)
        n += b.count
    head = "\n".join(f"#{i} = {t};" for i, t in enumerate(_HEAD, start=1)) + "\n"
    for fh in outs:
        fh.write(head)
    solids: list[int] = []
    batches = [list(range(i, min(i + BATCH, len(prods)))) for i in range(0, len(prods), BATCH)]
    group = max(1, 4 * workers)
    for g in range(0, len(batches), group):  # a pool per group: bounded memory in flight
        for text, sol in ordered_map(_text_batch, batches[g:g + group], workers=workers,
                                     shared=(texts, bases), fork=True):
            for fh in outs:
                fh.write(text)
            solids += sol
    w = _Lines(n)
    refs = []
    for p, solid in zip(prods, solids, strict=True):
        refs.append(_product(w, p.name, f"ADVANCED_BREP_SHAPE_REPRESENTATION('',(#{_IDENTITY},"
                                        f"#{solid}),#{_REP_CTX})"))
    styled = []
    style_of: dict[int, int] = {}
    for p, solid in zip(prods, solids, strict=True):
        if p.pile not in style_of:
            r, g, b = (_real(float(x)) for x in pile_rgb(p.pile))
            c = w.add(f"COLOUR_RGB('',{r},{g},{b})")
            fc = w.add(f"FILL_AREA_STYLE_COLOUR('',#{c})")
            fa = w.add(f"FILL_AREA_STYLE('',(#{fc}))")
            sf = w.add(f"SURFACE_STYLE_FILL_AREA(#{fa})")
            ss = w.add(f"SURFACE_SIDE_STYLE('',(#{sf}))")
            su = w.add(f"SURFACE_STYLE_USAGE(.BOTH.,#{ss})")
            style_of[p.pile] = w.add(f"PRESENTATION_STYLE_ASSIGNMENT((#{su}))")
        styled.append(w.add(f"STYLED_ITEM('color',(#{style_of[p.pile]}),#{solid})"))
    if styled:
        w.add("MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION('',("
              + ",".join(f"#{s}" for s in styled) + f"),#{_REP_CTX})")
    tail = "\n".join(w.lines) + "\n"
    for fh in outs:
        fh.write(tail)
    return StepText(refs, w.next)


def _text_batch(shared, batch: list[int]) -> tuple[str, list[int]]:
    texts, bases = shared
    out, solids = [], []
    for i in batch:
        text, solid = brep_entities(texts[i], bases[i])
        out.append(text)
        solids.append(solid)
    return "\n".join(out) + "\n", solids


def assembly_text(asm: Assembly, transforms: np.ndarray, shared: StepText,
                  label: str) -> list[str]:
    """The entities of one file's assembly: the model product ``label``, its piles
    (``pile-N``, N from 1) at the origin and every body an occurrence named like the body,
    placed by ``transforms``. Cost: O(bodies)."""
    _, of_body = products(asm)
    w = _Lines(shared.next)
    by_pile: dict[int, list[int]] = {}
    for i, b in enumerate(asm.bodies):
        by_pile.setdefault(int(asm.piles[b.panel]), []).append(i)
    occ = 0
    pile_axes = {p: _placement(w, np.eye(4)) for p in sorted(by_pile)}
    root = _product(w, label, "SHAPE_REPRESENTATION('',(" + ",".join(
        [f"#{_IDENTITY}", *(f"#{a}" for a in pile_axes.values())]) + f"),#{_REP_CTX})")
    for pile, members in sorted(by_pile.items()):
        axes = [_placement(w, transforms[i]) for i in members]
        name = f"pile-{pile_number(pile)}"
        ref = _product(w, name, "SHAPE_REPRESENTATION('',(" + ",".join(
            [f"#{_IDENTITY}", *(f"#{a}" for a in axes)]) + f"),#{_REP_CTX})")
        occ += 1
        _occurrence(w, occ, name, root, ref, pile_axes[pile])
        for i, axis in zip(members, axes, strict=True):
            occ += 1
            _occurrence(w, occ, asm.bodies[i].name, ref, shared.part_refs[of_body[i]], axis)
    return w.lines


def _header(label: str) -> str:
    return ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('fabkit model'),'2;1');\n"
            f"FILE_NAME({step_string(label)},'{TIMESTAMP}',(''),(''),'fabkit','fabkit','');\n"
            "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n")


_TAIL = "ENDSEC;\nEND-ISO-10303-21;\n"


def write_steps(files: dict[Path, np.ndarray], asm: Assembly, parts: StepParts, label: str,
                workers: int = 1, on_part: Callable[[int], None] | None = None) -> list[int]:
    """Write one STEP file per entry of ``files`` (path -> (B, 4, 4) transforms of the
    bodies), all sharing the parts' text (made once and written into each,
    :func:`write_shared`); returns the solids of each file (one per body). The bytes depend
    on neither ``workers`` nor the run. ``on_part(1)`` as each part's B-rep is made.
    Cost: the parts once, plus O(bodies) per file and the writes."""
    parts.prepare([b.part for b in asm.bodies], workers=workers, on_part=on_part)
    paths = list(files)
    outs = [open(p, "w", encoding="ascii", newline="\n") for p in paths]  # noqa: SIM115
    try:
        for fh in outs:
            fh.write(_header(label))
        shared = write_shared(outs, asm, parts, workers=workers)
        for fh, p in zip(outs, paths, strict=True):
            fh.write("\n".join(assembly_text(asm, files[p], shared, label)))
            fh.write("\n" + _TAIL)
    finally:
        for fh in outs:
            fh.close()
    return [len(asm.bodies)] * len(files)


def write_step(path: Path, asm: Assembly, transforms: np.ndarray, parts: StepParts,
               label: str) -> int:
    """One STEP file of ``asm`` placed by ``transforms``; returns the number of solids."""
    return write_steps({Path(path): transforms}, asm, parts, label)[0]


def step_solids(names: Sequence[str], meshes: Sequence[tuple[np.ndarray, np.ndarray]],
                path: Path) -> None:
    """A STEP file of loose parts (each mesh its own body at the origin, in one pile):
    what tests and tools read back to compare a part's B-rep with its mesh."""
    from types import SimpleNamespace

    from fabkit.fabrication.assembly import Body

    bodies = [Body(n, "panel", i, 0, np.eye(4), n) for i, n in enumerate(names)]
    asm = SimpleNamespace(bodies=bodies, piles=np.zeros(len(names), dtype=int))
    lookup = dict(zip(names, meshes, strict=True))
    write_step(path, asm, np.repeat(np.eye(4)[None], len(names), axis=0),
               StepParts(lambda k: lookup[k]), "parts")


__all__ = ["BrepText", "StepPart", "StepParts", "StepText", "assembly_text", "brep_entities",
           "brep_text", "products", "step_solids", "step_string", "write_shared", "write_step",
           "write_steps"]
