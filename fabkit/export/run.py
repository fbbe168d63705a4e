"""Every export of one assembly into a run folder (the CLI passes a temporary folder)."""

from __future__ import annotations

import json
from pathlib import Path

from fabkit.export.bom import write_bom
from fabkit.export.meshes import MeshCache, is_closed, write_3mf, write_stl
from fabkit.export.orient import folded_placement
from fabkit.export.step import StepParts, pile_colour_hex, write_step
from fabkit.fabrication.assembly import Assembly
from fabkit.progress import SILENT, Progress


def write_template(path: Path, asm: Assembly) -> None:
    """The resolved template fields (after --set), so `fabkit check DIR` rebuilds the same."""
    Path(path).write_text(json.dumps(asm.template.fields, indent=1, sort_keys=True) + "\n")


def export_all(asm: Assembly, out: Path, progress: Progress = SILENT, step: bool = True,
               folded: bool = True) -> dict:
    """stacked.stl/.3mf/.step, folded.stl/.3mf/.step, bom.csv, template.json; returns
    {file: count} (triangles, objects, solids, rows). Raises RuntimeError if a part mesh is
    not closed (a bug). The folded files stand in the input's own orientation, on the bed
    (export.orient.folded_placement)."""
    out = Path(out)
    keys = [b.part for b in asm.bodies]
    names = [b.name for b in asm.bodies]
    colours = [pile_colour_hex(int(asm.piles[b.panel])) for b in asm.bodies]
    cache = MeshCache(lambda k: asm.builder.pin() if k == "pin" else asm.builder.panel(k))
    stacked = asm.transforms()
    written: dict = {}
    with progress.step("mesh exports", total=4 if folded else 2) as advance:
        written["stacked.stl"] = write_stl(out / "stacked.stl", keys, stacked, cache)
        advance(1)
        bad = [k for k, (_, t) in cache.meshes.items() if not is_closed(t)]
        if bad:
            raise RuntimeError(f"part mesh not closed: {bad[0]}")
        written["stacked.3mf"] = write_3mf(out / "stacked.3mf", names, keys, stacked, cache,
                                           colours)
        advance(1)
        if folded:
            fold = folded_placement(asm, cache)  # the input's orientation, on the bed
            written["folded.stl"] = write_stl(out / "folded.stl", keys, fold, cache)
            advance(1)
            written["folded.3mf"] = write_3mf(out / "folded.3mf", names, keys, fold, cache,
                                              colours)
            advance(1)
    written["bom.csv"] = write_bom(out / "bom.csv", asm)
    write_template(out / "template.json", asm)
    if step:
        parts = StepParts(asm.builder)
        label = asm.stacking.surface.name
        with progress.step("STEP parts", total=len(set(map(repr, keys)))) as advance:
            for k in sorted(set(map(repr, keys))):
                key = next(x for x in keys if repr(x) == k)
                parts.get(key)
                advance(1)
        with progress.step("STEP export", total=2 if folded else 1) as advance:
            written["stacked.step"] = write_step(out / "stacked.step", asm, stacked, parts, label)
            advance(1)
            if folded:
                written["folded.step"] = write_step(out / "folded.step", asm, fold, parts,
                                                    label)
                advance(1)
    return written
