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

    def get(self, key) -> Solid:
        if key not in self._cache:
            self._cache[key] = to_solid(self.pb.describe(key))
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
    ids blanked, the styled-item sets of presentation representations sorted), refined by
    the keys of the entities that refer to it until no two entities that differ in their
    place in the graph share a key (colour refinement). Roots are ordered by key and
    entities renumbered depth-first from them; occurrence ids are then 1, 2, ... in that
    order. Equal files up to numbering give equal bytes. Cost: O(entities x rounds)."""
    head, rest = text.split("\nDATA;\n", 1)
    data, tail = rest.split("\nENDSEC;\nEND-ISO-10303-21;", 1)
    body: dict[int, str] = {}
    for chunk in re.split(r"\n(?=#\d+ = )", data.strip()):
        num, _, ent = chunk.partition(" = ")
        body[int(num[1:])] = re.sub(r"\n\s*", "", ent).rstrip(";")
    kids = {i: _refs(b) for i, b in body.items()}
    is_set: set[int] = set()
    key: dict[int, str] = {}
    for start in body:  # iterative post-order: every referent keyed before its referrer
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
            b = _NAUO.sub(r"\1\2", body[i])
            m = _STYLE_SET.match(b)
            if m:
                items = sorted(_refs(m.group(2)), key=key.__getitem__)
                kids[i] = [*items, int(m.group(3))]
                body[i] = m.group(1) + ",".join(f"#{c}" for c in items) + f"),#{m.group(3)})"
                b = body[i]
                is_set.add(i)
            key[i] = hashlib.sha1(_sub_refs(b, lambda c: "@" + key[c]).encode()).hexdigest()[:20]
    ids = list(body)
    index = {i: n for n, i in enumerate(ids)}
    down = [[index[c] for c in kids[i]] for i in ids]
    up: list[list[tuple[int, int]]] = [[] for _ in ids]
    for n, i in enumerate(ids):
        for pos, c in enumerate(down[n]):
            up[c].append((n, -1 if i in is_set else pos))
    colour = _refine(_dense([key[i] for i in ids]), down, up)
    col = {i: colour[index[i]] for i in ids}
    for i in is_set:
        items = sorted(kids[i][:-1], key=col.__getitem__)
        kids[i] = [*items, kids[i][-1]]
        m = _STYLE_SET.match(body[i])
        body[i] = m.group(1) + ",".join(f"#{c}" for c in items) + f"),#{m.group(3)})"
    referred = {c for cs in kids.values() for c in cs}
    new: dict[int, int] = {}
    for root in sorted((i for i in ids if i not in referred), key=col.__getitem__):
        stack = [root]
        while stack:  # depth-first pre-order
            i = stack.pop()
            if i not in new:
                new[i] = len(new) + 1
                stack.extend(reversed(kids[i]))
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
    order: byte-identical on repeat runs); returns the number of solids."""
    comp = step_assembly(asm, transforms, parts, label)
    buf = io.BytesIO()
    export_step(comp, buf, timestamp="2020-01-01T00:00:00")
    Path(path).write_text(canonical_step(buf.getvalue().decode()))
    return len(asm.bodies)


__all__ = ["StepParts", "step_assembly", "write_step"]
