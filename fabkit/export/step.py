"""STEP export: the same parts as B-rep solids (build123d / OpenCascade).

Every distinct part (panel kind, pin) is evaluated once from its one description
(fabkit.fabrication.csg, via fabkit.fabrication.brep.to_solid), so the STEP solids are the
solids the checks measured and the STL/3MF carry; this module only serialises. Every body is a
located instance of it, named like the mesh bodies in its assembly occurrence (NAUO); bodies of
one kind share one PRODUCT (whose name is that of one of them). The assembly is
model -> pile-N -> bodies, each pile coloured. Cost: one OCC boolean per distinct part plus
O(bodies) for the writer.
"""

from __future__ import annotations

import hashlib
import io
import re
from pathlib import Path

import numpy as np
from build123d import Color, Compound, Solid, export_step

from fabkit.fabrication.assembly import Assembly
from fabkit.fabrication.brep import location, to_solid
from fabkit.fabrication.parts import PartBuilder
from fabkit.piles import pile_number, pile_rgb


class StepParts:
    """Exact solids of one template's parts, evaluated from the builder's descriptions
    (:meth:`PartBuilder.describe`, the same ones the meshes come from) and cached per key."""

    def __init__(self, pb: PartBuilder) -> None:
        self.pb = pb
        self._cache: dict = {}
        self._shapes: dict = {}  # OCC shapes of sub-descriptions (the slab of every panel)

    def get(self, key) -> Solid:
        if key not in self._cache:
            self._cache[key] = to_solid(self.pb.describe(key), self._shapes)
        return self._cache[key]


def step_assembly(asm: Assembly, transforms: np.ndarray, parts: StepParts,
                  label: str) -> Compound:
    """model -> pile-N (N from 1) -> named bodies (located copies of the cached parts), every
    body in its pile's colour (fabkit.piles, the same as in 3MF, pictures and report)."""
    by_pile: dict[int, list] = {}
    for b, m in zip(asm.bodies, transforms, strict=True):
        pile = int(asm.piles[b.panel])
        # located copies share their part's B-rep: the STEP file holds each distinct part once
        # (one PRODUCT per part kind) and names every body in its assembly occurrence
        # (NEXT_ASSEMBLY_USAGE_OCCURRENCE). Unique copies would cost ~25x file size and memory.
        shape = parts.get(b.part).moved(location(m))
        shape.label = b.name
        shape.color = Color(*pile_rgb(pile))
        by_pile.setdefault(pile, []).append(shape)
    piles = []
    for pile in sorted(by_pile):
        c = Compound(children=by_pile[pile], label=f"pile-{pile_number(pile)}",
                     color=Color(*pile_rgb(pile)))
        piles.append(c)
    return Compound(children=piles, label=label)


# a reference #N outside quoted strings (a string such as 'Context #1' is text)
_REF = re.compile(r"'(?:[^']|'')*'|#(\d+)")
_NAUO = re.compile(r"^(NEXT_ASSEMBLY_USAGE_OCCURRENCE\(')[^']*(')")
# a presentation representation's styled items are a set: ('name', (items), context)
_STYLE_SET = re.compile(r"^(MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION\('[^']*',\()"
                        r"([^)]*)\),#(\d+)\)$")


def _refs(b: str) -> list[int]:
    return [int(m.group(1)) for m in _REF.finditer(b) if m.group(1)]


def _sub_refs(b: str, f) -> str:
    """``b`` with every reference #N replaced by f(N) (quoted strings untouched)."""
    return _REF.sub(lambda m: f(int(m.group(1))) if m.group(1) else m.group(0), b)


def _dense(sigs: list) -> list[int]:
    """Each signature's rank among the distinct signatures (a deterministic relabelling)."""
    rank = {x: r for r, x in enumerate(sorted(set(sigs)))}
    return [rank[x] for x in sigs]


def _refine(colour: list[int], down: list[list[int]], up: list[list[tuple[int, int]]]
            ) -> list[int]:
    """Colour refinement by referents and referrers until the partition is stable.

    Only entities that share their colour with another one are re-signed in a round: a class
    of one cannot split, and most entities are told apart by their content key already (re-
    signing all of them made this 80 % of a STEP export). New colours are the ranks of the
    sorted signatures, placed after every colour in use, so the result depends on the graph
    alone, never on the input numbering. Cost: O(ambiguous entities x rounds)."""
    colour = list(colour)
    while True:
        size: dict[int, int] = {}
        for c in colour:
            size[c] = size.get(c, 0) + 1
        amb = [n for n, c in enumerate(colour) if size[c] > 1]
        if not amb:
            return colour
        sig = {n: (colour[n], tuple(colour[c] for c in down[n]),
                   tuple(sorted((colour[p], pos) for p, pos in up[n]))) for n in amb}
        rank = {x: r for r, x in enumerate(sorted(set(sig.values())))}
        if len(rank) == len({colour[n] for n in amb}):
            return colour  # no class split: stable
        base = max(colour) + 1
        for n in amb:
            colour[n] = base + rank[sig[n]]
        colour = _dense(colour)


def canonical_step(text: str) -> str:
    """The same STEP file with its entities numbered in one canonical order.

    OpenCascade's writer numbers the style section (and the shape representations written
    with it) in hash-map order, which changes from run to run, and numbers assembly
    occurrences from a process-wide counter. Here every entity gets a content key: a hash of
    its text with each reference replaced by the key of the entity referred to (occurrence
    ids blanked, the styled-item sets of presentation representations sorted by key). The
    entities are then numbered depth-first from the roots (entities nothing refers to) in key
    order, references followed in their order in the text: a numbering that depends on the
    graph alone, never on the input numbering, as long as no two roots and no two members of
    one set share a key. Where some do, the keys are refined first by the keys of the
    entities that refer to them until no two entities that differ in their place in the
    graph share one (colour refinement, :func:`_refine`). Occurrence ids are then 1, 2, ...
    in the new order. Equal files up to numbering give equal bytes. Cost: O(entities) (one
    hash each), plus O(entities x rounds) when the refinement is needed."""
    head, body, tail = _split_step(text)
    kids, key, is_set = _content_keys(body)
    referred = {c for cs in kids.values() for c in cs}
    roots = [i for i in body if i not in referred]
    order = key
    if _has_ties(roots, [kids[i][:-1] for i in is_set], key):
        order = _refined_keys(kids, key, is_set)
        for i in is_set:
            _sort_set(body, kids, i, order)
    new = _depth_first_numbers(sorted(roots, key=order.__getitem__), kids)
    return _render(head, body, new, tail)


def _split_step(text: str) -> tuple[str, dict[int, str], str]:
    """(header, {entity number: its text without the trailing ';'}, the text after DATA)."""
    head, rest = text.split("\nDATA;\n", 1)
    data, tail = rest.split("\nENDSEC;\nEND-ISO-10303-21;", 1)
    body: dict[int, str] = {}
    for chunk in re.split(r"\n(?=#\d+ = )", data.strip()):
        num, _, ent = chunk.partition(" = ")
        body[int(num[1:])] = re.sub(r"\n\s*", "", ent).rstrip(";")
    return head, body, tail


def _sort_set(body: dict[int, str], kids: dict[int, list[int]], i: int, order: dict) -> None:
    """Put the styled items of set entity ``i`` in ``order`` (in its text and its kids)."""
    m = _STYLE_SET.match(body[i])
    items = sorted(kids[i][:-1], key=order.__getitem__)
    kids[i] = [*items, kids[i][-1]]
    body[i] = m.group(1) + ",".join(f"#{c}" for c in items) + f"),#{m.group(3)})"


def _content_keys(body: dict[int, str]) -> tuple[dict[int, list[int]], dict[int, str], set[int]]:
    """(references of each entity, its content key, the set entities); sorts every set's
    members by key in ``body``. Iterative post-order: every referent keyed before its
    referrer. Cost: one hash per entity."""
    kids = {i: _refs(b) for i, b in body.items()}
    is_set: set[int] = set()
    key: dict[int, str] = {}
    for start in body:
        stack = [start]
        while stack:
            i = stack[-1]
            if i in key:
                stack.pop()
                continue
            todo = [c for c in kids[i] if c not in key]
            if todo:
                stack.extend(todo)
                continue
            stack.pop()
            if _STYLE_SET.match(body[i]):
                _sort_set(body, kids, i, key)
                is_set.add(i)
            b = _NAUO.sub(r"\1\2", body[i])
            key[i] = hashlib.sha1(_sub_refs(b, lambda c: "@" + key[c]).encode()).hexdigest()[:20]
    return kids, key, is_set


def _has_ties(roots: list[int], sets: list[list[int]], key: dict[int, str]) -> bool:
    """Whether two roots, or two members of one set, share a key (their order would then
    depend on the input numbering)."""
    return any(len({key[i] for i in group}) < len(group) for group in (roots, *sets))


def _refined_keys(kids: dict[int, list[int]], key: dict[int, str],
                  is_set: set[int]) -> dict[int, int]:
    """The content keys refined by the graph around each entity, as {entity: colour}.

    Two sweeps first: top-down, an entity's context key hashes its content key with the
    context keys (and reference positions) of its referrers; bottom-up, that with the new
    keys of its referents (a set's as a set). Colour refinement (:func:`_refine`) from those
    then has little left to split. ``key`` is in post-order (referents first). Cost: two
    hashes per entity plus the refinement of the entities still tied."""
    ids = list(key)
    index = {i: n for n, i in enumerate(ids)}
    down = [[index[c] for c in kids[i]] for i in ids]
    up: list[list[tuple[int, int]]] = [[] for _ in ids]
    for n, i in enumerate(ids):
        for pos, c in enumerate(down[n]):
            up[c].append((n, -1 if i in is_set else pos))
    ctx = [""] * len(ids)
    for n in range(len(ids) - 1, -1, -1):  # referrers before referents
        ctx[n] = _hash(key[ids[n]], sorted(f"{ctx[p]}{pos}" for p, pos in up[n]))
    both = [""] * len(ids)
    for n, i in enumerate(ids):  # referents before referrers
        below = [both[c] for c in down[n]]
        both[n] = _hash(ctx[n], sorted(below) if i in is_set else below)
    colour = _refine(_dense(both), down, up)
    return {i: colour[index[i]] for i in ids}


def _hash(head: str, parts: list[str]) -> str:
    return hashlib.sha1((head + "|" + ",".join(parts)).encode()).hexdigest()[:20]


def _depth_first_numbers(roots: list[int], kids: dict[int, list[int]]) -> dict[int, int]:
    """New numbers 1, 2, ... in depth-first pre-order from ``roots`` in their order."""
    new: dict[int, int] = {}
    for root in roots:
        stack = [root]
        while stack:
            i = stack.pop()
            if i not in new:
                new[i] = len(new) + 1
                stack.extend(reversed(kids[i]))
    return new


def _render(head: str, body: dict[int, str], new: dict[int, int], tail: str) -> str:
    """The file with every entity under its new number, in that order, and the occurrence
    ids 1, 2, ... in the same order."""
    out, occurrence = [], 0
    for i in sorted(body, key=new.__getitem__):
        b = _sub_refs(body[i], lambda c: f"#{new[c]}")
        if _NAUO.match(b):
            occurrence += 1
            b = _NAUO.sub(rf"\g<1>{occurrence}\2", b)
        out.append(f"#{new[i]} = {b};")
    return head + "\nDATA;\n" + "\n".join(out) + "\nENDSEC;\nEND-ISO-10303-21;" + tail


def write_step(path: Path, asm: Assembly, transforms: np.ndarray, parts: StepParts,
               label: str) -> int:
    """Write the assembly as STEP (AP214 via build123d, fixed timestamp, entities in canonical
    order: byte-identical on repeat runs); returns the number of solids. Edges carry their 3D
    lines only, no parametric curves on the faces (every face is planar; a reader computes
    them): 2.3x fewer entities to write and number. Cost: O(faces of the distinct parts)."""
    comp = step_assembly(asm, transforms, parts, label)
    buf = io.BytesIO()
    export_step(comp, buf, write_pcurves=False, timestamp="2020-01-01T00:00:00")
    Path(path).write_text(canonical_step(buf.getvalue().decode()))
    return len(asm.bodies)


def write_steps(files: dict[Path, np.ndarray], asm: Assembly, parts: StepParts, label: str,
                workers: int = 1, on_result=None) -> list[int]:
    """:func:`write_step` of each file (path -> transforms of the bodies), up to ``workers``
    files at once in forked worker processes (fabkit.parallel; they inherit the evaluated
    parts); returns the solids of each. The bytes do not depend on ``workers`` (each file is
    numbered canonically on its own); ``on_result`` is called as each file is done. Cost: one
    write per file, in parallel."""
    from fabkit.parallel import ordered_map

    return ordered_map(_write_one, list(files), workers=workers,
                       shared=(files, asm, parts, label), on_result=on_result, fork=True)


def _write_one(shared, path: Path) -> int:
    files, asm, parts, label = shared
    return write_step(path, asm, files[path], parts, label)


__all__ = ["StepParts", "canonical_step", "step_assembly", "write_step", "write_steps"]
