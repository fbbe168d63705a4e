"""Geometry defined once: the meshes (checks, STL, 3MF) and the STEP solids of every part kind
come from one description (fabkit.fabrication.csg) and agree; STEP files repeat byte for byte."""

from __future__ import annotations

import random
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.export.step import StepParts, canonical_step, write_step
from fabkit.fabrication import csg
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.coupon import build_coupon, clearances
from fabkit.fabrication.parts import PIN, ClipKind, Label, PartBuilder, SideSpec, Socket
from fabkit.fabrication.template import load_template, template_names

VOLUME_TOL = 1e-6  # relative (measured: 7e-10 at worst, both templates)
BBOX_TOL = 1e-5  # mm (measured: 3e-9 at worst)


def _panel_kinds(tpl) -> list[tuple]:
    """Panel kinds: plain; one hinged side for every (side, role, face, half); all four sides;
    and the kinds of real strips folded valley, mountain and side."""
    kinds = [(None,) * 4]
    for a in range(4):
        for j, (role, face) in enumerate([("outer", "front"), ("inner", "back"),
                                          ("inner", "front"), ("outer", "back")]):
            k = [None] * 4
            k[a] = SideSpec(role, face, (a + j) % 2)
            kinds.append(tuple(k))
    kinds.append(tuple(SideSpec("outer" if a % 2 else "inner", "front" if a < 2 else "back",
                                a % 2) for a in range(4)))
    # cut-edge closures' sockets, beside a hinge and alone
    kinds.append((Socket(), None, Socket(), SideSpec("inner", "front", 1)))
    kinds.append((None, Socket(), None, None))
    for fold in ("valley", "mountain", "side"):
        kinds += build_assembly(strip_stacking(3, fold), tpl).panel_kinds
    return list(dict.fromkeys(kinds))


def _labelled(tpl) -> list[tuple]:
    """Panels with debossed numbers (issue 11.4): every digit, on plain and hinged kinds, in
    layouts sized for 1, 2 and 10 digits."""
    kinds = _panel_kinds(tpl)
    labels = [Label("0123456789", 10), Label("8", 1), Label("42", 2), Label("7", 2)]
    return [(*kinds[(5 * j) % len(kinds)], lab) for j, lab in enumerate(labels)]


def _parts(name: str):
    """(label, mesh, B-rep solid) of every part kind of template ``name``, the way the exports
    make them: PartBuilder.part (meshes) and StepParts.get (STEP), and the coupon's bodies."""
    tpl = load_template(name)
    pb = PartBuilder(tpl)
    step = StepParts(pb)
    clips = [ClipKind(d, f) for d in (0, 90, -90) for f in ("front", "back")]
    keys = [*_panel_kinds(tpl), *_labelled(tpl), PIN, *clips]
    out = [(repr(k), pb.part(k), step.get(k)) for k in keys]
    from fabkit.fabrication.brep import to_solid

    for b in build_coupon(tpl, clearances(tpl, count=3)):
        out.append((b.name, b.solid, to_solid(b.node)))
    return out


def _disagreement(mesh, solid) -> tuple[float, float]:
    """(relative volume difference, largest bounding-box coordinate difference in mm)."""
    bb = solid.bounding_box()
    b_box = np.array([*bb.min, *bb.max])
    m_box = np.array(mesh.bounding_box())
    return abs(solid.volume / mesh.volume() - 1), float(np.abs(b_box - m_box).max())


def _worst(parts) -> tuple[float, float, str]:
    worst_v, worst_b, where = 0.0, 0.0, ""
    for label, mesh, solid in parts:
        dv, db = _disagreement(mesh, solid)
        if dv > worst_v or db > worst_b:
            where = label
        worst_v, worst_b = max(worst_v, dv), max(worst_b, db)
    return worst_v, worst_b, where


@pytest.mark.slow
@pytest.mark.parametrize("name", template_names())
def test_mesh_and_step_solid_of_every_part_kind_agree(name):
    parts = _parts(name)
    assert len(parts) > 20
    dv, db, where = _worst(parts)
    assert dv <= VOLUME_TOL and db <= BBOX_TOL, (dv, db, where)


def test_agreement_fails_when_one_evaluator_changes_alone(monkeypatch):
    """Perturb each evaluator alone: the comparison must notice."""
    import fabkit.export.step as step_mod
    import fabkit.fabrication.parts as parts_mod

    tpl = load_template("fdm-pla")
    kinds = _panel_kinds(tpl)[:6] + _labelled(tpl)[:1] + [PIN]

    def compare():
        pb = PartBuilder(tpl)
        step = StepParts(pb)
        return _worst([(repr(k), pb.part(k), step.get(k)) for k in kinds])

    assert compare()[0] <= VOLUME_TOL
    real_solid, real_mesh = step_mod.to_solid, csg.to_manifold
    with monkeypatch.context() as m:  # STEP side: every hinged panel a plain slab
        m.setattr(step_mod, "to_solid",
                  lambda n, *a: real_solid(n.base.parts[0], *a) if isinstance(n, csg.Difference)
                  and isinstance(n.base, csg.Union) else real_solid(n, *a))
        dv, db, _ = compare()
        assert dv > VOLUME_TOL or db > BBOX_TOL
    with monkeypatch.context() as m:  # mesh side: knuckles 2 % larger
        m.setattr(parts_mod.csg, "to_manifold",
                  lambda n: real_mesh(n).scale((1.0, 1.02, 1.02)) if isinstance(n, csg.Prism)
                  else real_mesh(n))
        dv, db, _ = compare()
        assert dv > VOLUME_TOL or db > BBOX_TOL


_STEP_SCRIPT = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[2])  # the tests folder, for helpers.strip_stacking
from fabkit.export.step import StepParts, write_step
from fabkit.fabrication.assembly import build_assembly
from helpers import strip_stacking
from fabkit.fabrication.template import load_template
asm = build_assembly(strip_stacking(4, "side"), load_template("fdm-pla"))
write_step(Path(sys.argv[1]), asm, asm.transforms(), StepParts(asm.builder), "strip")
"""


@pytest.mark.slow
def test_step_is_byte_identical_on_repeat_runs(tmp_path):
    """Twice in this process (OCC numbers occurrences from a process-wide counter) and once in
    a fresh process (its style section comes out in hash-map order)."""
    asm = build_assembly(strip_stacking(4, "side"), load_template("fdm-pla"))
    paths = [tmp_path / f"{i}.step" for i in range(3)]
    for p in paths[:2]:
        write_step(p, asm, asm.transforms(), StepParts(asm.builder), "strip")
    subprocess.run([sys.executable, "-c", _STEP_SCRIPT, str(paths[2]), str(Path(__file__).parent)],
                   check=True)
    data = [p.read_bytes() for p in paths]
    assert data[0] == data[1] == data[2]
    text = data[0].decode()
    assert "2020-01-01T00:00:00" in text
    assert re.findall(r"PRODUCT\('(pile-\d+)'", text)[0] != "pile-0"  # piles count from 1
    assert set(re.findall(r"PRODUCT\('(pile-\d+)'", text)) == {f"pile-{i}" for i in range(1, 5)}


def test_canonical_step_undoes_any_renumbering(tmp_path):
    """A STEP file whose entities are renumbered at random canonicalises to the same bytes."""
    asm = build_assembly(strip_stacking(2, "side"), load_template("fdm-pla"))
    write_step(tmp_path / "a.step", asm, asm.transforms(), StepParts(asm.builder), "s")
    text = (tmp_path / "a.step").read_text()
    head, rest = text.split("\nDATA;\n", 1)
    data, tail = rest.split("\nENDSEC;", 1)
    lines = data.strip().split("\n")
    ids = [int(ln.split(" = ")[0][1:]) for ln in lines]
    perm = ids[:]
    random.Random(3).shuffle(perm)
    mapping = dict(zip(ids, perm, strict=True))
    moved = [re.sub(r"#(\d+)", lambda m: f"#{mapping[int(m.group(1))]}", ln)
             if "'Context #" not in ln else
             re.sub(r"(?<!Context )#(\d+)", lambda m: f"#{mapping[int(m.group(1))]}", ln)
             for ln in lines]
    random.Random(4).shuffle(moved)
    moved = [re.sub(r"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('\d+'", "NEXT_ASSEMBLY_USAGE_OCCURRENCE('77'",
                    ln) for ln in moved]
    other = head + "\nDATA;\n" + "\n".join(moved) + "\nENDSEC;" + tail
    assert other != text
    assert canonical_step(other) == text


def test_canonical_step_keeps_names_colours_and_placements(tmp_path):
    """Read back, the canonical file has the writer's piles, body names, colours, places."""
    import io

    import build123d as bd

    from fabkit.export.step import step_assembly

    asm = build_assembly(strip_stacking(4, "side"), load_template("fdm-pla"))
    comp = step_assembly(asm, asm.transforms(), StepParts(asm.builder), "strip")
    buf = io.BytesIO()
    bd.export_step(comp, buf, timestamp="2020-01-01T00:00:00")
    raw = buf.getvalue().decode()
    (tmp_path / "raw.step").write_text(raw)
    (tmp_path / "canonical.step").write_text(canonical_step(raw))

    def contents(path):
        out = set()
        for pile in bd.import_step(str(path)).children:
            for body in pile.children:
                bb = body.bounding_box()
                out.add((pile.label, str(pile.color), body.label, str(body.color),
                         *(round(v, 4) for v in (*bb.min, *bb.max))))
        return out

    got = contents(tmp_path / "canonical.step")
    assert len(got) == len(asm.bodies)
    assert got == contents(tmp_path / "raw.step")


def test_step_files_do_not_depend_on_the_worker_count(tmp_path):
    """stacked.step and folded.step written by one process or by two forked workers are the
    same bytes, and a file read back has one solid per body."""
    import build123d as bd

    from fabkit.export.orient import folded_placement
    from fabkit.export.step import write_steps

    asm = build_assembly(strip_stacking(3, "side"), load_template("fdm-pla"))
    parts = StepParts(asm.builder)
    got = {}
    for workers in (1, 2):
        d = tmp_path / f"w{workers}"
        d.mkdir()
        files = {d / "stacked.step": asm.transforms(), d / "folded.step": folded_placement(asm)}
        assert write_steps(files, asm, parts, "strip", workers=workers) == [len(asm.bodies)] * 2
        got[workers] = [p.read_bytes() for p in files]
    assert got[1] == got[2] and got[1][0] != got[1][1]
    assert len(bd.import_step(str(tmp_path / "w2" / "stacked.step")).solids()) == len(asm.bodies)
