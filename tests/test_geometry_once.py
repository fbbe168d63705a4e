"""Geometry defined once: every part kind is evaluated once (fabkit.fabrication.csg ->
manifold3d mesh: checks, STL, 3MF) and its STEP solid is that mesh's B-rep
(fabkit.fabrication.brep); read back by OpenCascade, the STEP solids agree with the meshes.
STEP files repeat byte for byte and read back named, coloured and placed."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.export.meshes import part_mesh
from fabkit.export.step import StepParts, step_solids, write_step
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
    """(label, mesh) of every part kind of template ``name`` (PartBuilder.part, the meshes the
    checks and exports use) and of the coupon's bodies."""
    tpl = load_template(name)
    pb = PartBuilder(tpl)
    clips = [ClipKind(d, f) for d in (0, 90, -90) for f in ("front", "back")]
    keys = [*_panel_kinds(tpl), *_labelled(tpl), PIN, *clips]
    out = [(repr(k), pb.part(k)) for k in keys]
    out += [(b.name, b.solid) for b in build_coupon(tpl, clearances(tpl, count=3))]
    return out


def _read_back(parts, tmp_path) -> list[tuple[str, object, object]]:
    """(label, mesh, the STEP solid read back by OpenCascade) of every part, through one
    STEP file of loose parts (export.step.step_solids, the writer of the build's files)."""
    import build123d as bd

    names = [f"part-{i:04d}" for i in range(len(parts))]
    path = tmp_path / "parts.step"
    step_solids(names, [part_mesh(m) for _, m in parts], path)
    solids = {body.label: body for pile in bd.import_step(str(path)).children
              for body in pile.children}
    assert sorted(solids) == names
    return [(label, mesh, solids[n]) for n, (label, mesh) in zip(names, parts, strict=True)]


def _disagreement(mesh, solid) -> tuple[float, float]:
    """(relative volume difference, largest bounding-box coordinate difference in mm);
    an invalid (open, self-crossing) solid disagrees by 1."""
    if not solid.is_valid:
        return 1.0, 1.0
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
def test_mesh_and_step_solid_of_every_part_kind_agree(name, tmp_path):
    parts = _read_back(_parts(name), tmp_path)
    assert len(parts) > 20
    dv, db, where = _worst(parts)
    assert dv <= VOLUME_TOL and db <= BBOX_TOL, (dv, db, where)


def test_agreement_fails_when_the_brep_differs_from_the_mesh(monkeypatch, tmp_path):
    """A B-rep that is not the mesh's (moved vertices, a missing face, faces merged across a
    bend) must be noticed by the comparison."""
    import fabkit.export.step as step_mod
    import fabkit.fabrication.brep as brep_mod

    tpl = load_template("fdm-pla")
    pb = PartBuilder(tpl)
    kinds = _panel_kinds(tpl)[:6] + _labelled(tpl)[:1] + [PIN]
    parts = [(repr(k), pb.part(k)) for k in kinds]
    assert _worst(_read_back(parts, tmp_path))[0] <= VOLUME_TOL
    real = brep_mod.brep_from_mesh

    def moved(v, t):  # every vertex 1 % farther out
        return real(np.asarray(v) * 1.01, t)

    def open_shell(v, t):  # the last face dropped
        b = real(v, t)
        return brep_mod.Brep(b.points, b.edges, b.faces[:-1])

    for fake in (moved, open_shell):
        with monkeypatch.context() as m:
            m.setattr(step_mod, "brep_from_mesh", fake)
            m.setattr(step_mod, "breps_from_meshes", lambda ms, f=fake: [f(v, t) for v, t in ms])
            dv, db, _ = _worst(_read_back(parts, tmp_path))
            assert dv > VOLUME_TOL or db > BBOX_TOL, fake.__name__
    with monkeypatch.context() as m:  # coplanarity so loose that bores' facets merge
        m.setattr(brep_mod, "COPLANAR_COS", 0.5)
        m.setattr(brep_mod, "PLANE_TOL", 10.0)
        dv, db, _ = _worst(_read_back(parts, tmp_path))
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
write_step(Path(sys.argv[1]), asm, asm.transforms(), StepParts.of(asm), "strip")
"""


def _entities(text: str) -> dict[int, str]:
    data = text.split("\nDATA;\n", 1)[1].split("\nENDSEC;", 1)[0]
    return {int(n): e for n, e in re.findall(r"^#(\d+) = (.*);$", data, re.M)}


@pytest.mark.slow
def test_step_is_byte_identical_on_repeat_runs(tmp_path):
    """Twice in this process and once in a fresh process."""
    asm = build_assembly(strip_stacking(4, "side"), load_template("fdm-pla"))
    paths = [tmp_path / f"{i}.step" for i in range(3)]
    for p in paths[:2]:
        write_step(p, asm, asm.transforms(), StepParts.of(asm), "strip")
    subprocess.run([sys.executable, "-c", _STEP_SCRIPT, str(paths[2]), str(Path(__file__).parent)],
                   check=True)
    data = [p.read_bytes() for p in paths]
    assert data[0] == data[1] == data[2]
    text = data[0].decode()
    assert "2020-01-01T00:00:00" in text
    assert re.findall(r"PRODUCT\('(pile-\d+)'", text)[0] != "pile-0"  # piles count from 1
    assert set(re.findall(r"PRODUCT\('(pile-\d+)'", text)) == {f"pile-{i}" for i in range(1, 5)}


def test_step_entities_are_numbered_in_order_and_every_reference_resolves(tmp_path):
    """The writer numbers entities 1..N in file order, every #N it refers to exists, every
    REAL has its decimal point, and occurrence ids are 1, 2, ... (no renumbering pass)."""
    asm = build_assembly(strip_stacking(3, "side"), load_template("fdm-pla"))
    write_step(tmp_path / "a.step", asm, asm.transforms(), StepParts.of(asm), "it's \u00e9")
    text = (tmp_path / "a.step").read_text(encoding="ascii")
    ents = _entities(text)
    assert list(ents) == list(range(1, len(ents) + 1))
    refs = {int(r) for e in ents.values() for r in re.findall(r"#(\d+)", re.sub(r"'[^']*'", "", e))}
    assert refs <= set(ents)
    assert not re.search(r"[(,]-?\d+[eE]", text.split("DATA;")[1])
    occ = re.findall(r"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('(\d+)'", text)
    assert occ == [str(i) for i in range(1, len(occ) + 1)] and len(occ) == len(asm.bodies) + 3
    assert "FILE_NAME('it''s \\X2\\00E9\\X0\\'" in text


def test_step_reads_back_named_coloured_and_placed(tmp_path):
    """Read back by OpenCascade: model -> pile-N -> bodies named like the mesh bodies, each in
    its pile's colour, where the mesh body is (bounding boxes), one solid per body."""
    import build123d as bd

    from fabkit.piles import pile_number, pile_rgb

    asm = build_assembly(strip_stacking(4, "side"), load_template("fdm-pla"))
    tr = asm.transforms()
    write_step(tmp_path / "a.step", asm, tr, StepParts.of(asm), "strip")
    model = bd.import_step(str(tmp_path / "a.step"))
    assert model.label == "strip" and len(model.solids()) == len(asm.bodies)
    index = {b.name: i for i, b in enumerate(asm.bodies)}
    seen = set()
    for pile in model.children:
        for body in pile.children:
            i = index[body.label]
            b = asm.bodies[i]
            seen.add(body.label)
            assert pile.label == f"pile-{pile_number(int(asm.piles[b.panel]))}"
            assert np.allclose(tuple(body.color)[:3], pile_rgb(int(asm.piles[b.panel])), atol=1e-6)
            want = asm.part(b).transform(np.ascontiguousarray(tr[i][:3, :4])).bounding_box()
            bb = body.bounding_box()
            assert np.abs(np.array([*bb.min, *bb.max]) - np.array(want)).max() < BBOX_TOL
    assert seen == set(index)


def test_step_files_do_not_depend_on_the_worker_count(tmp_path):
    """stacked.step and folded.step written by one process or by two forked workers are the
    same bytes, and a file read back has one solid per body."""
    import build123d as bd

    from fabkit.export.orient import folded_placement
    from fabkit.export.step import write_steps

    # one pile: the folded strip differs from the print (a flat strip of side folds unfolds
    # where it lies, so its folded.step is its stacked.step)
    asm = build_assembly(strip_stacking(3, "valley"), load_template("fdm-pla"))
    got = {}
    for workers in (1, 2):
        d = tmp_path / f"w{workers}"
        d.mkdir()
        files = {d / "stacked.step": asm.transforms(), d / "folded.step": folded_placement(asm)}
        parts = StepParts.of(build_assembly(strip_stacking(3, "valley"),
                                            load_template("fdm-pla")))
        assert write_steps(files, asm, parts, "strip", workers=workers) == [len(asm.bodies)] * 2
        got[workers] = [p.read_bytes() for p in files]
    assert got[1] == got[2] and got[1][0] != got[1][1]
    assert len(bd.import_step(str(tmp_path / "w2" / "stacked.step")).solids()) == len(asm.bodies)


def test_breps_of_many_meshes_at_once_are_each_the_brep_alone():
    """brep.breps_from_meshes (the STEP writer's batches) gives every part the arrays
    brep_from_mesh gives it alone: points, edges, face normals, loops and signed edges; and
    a mesh that is not closed is refused in a batch as alone."""
    from fabkit.fabrication.brep import brep_from_mesh, breps_from_meshes

    tpl = load_template("fdm-pla")
    pb = PartBuilder(tpl)
    kinds = _panel_kinds(tpl)[:4] + _labelled(tpl)[:2] + [PIN]
    meshes = [part_mesh(pb.part(k)) for k in kinds]
    for one, many in zip((brep_from_mesh(v, t) for v, t in meshes), breps_from_meshes(meshes),
                         strict=True):
        assert np.array_equal(one.points, many.points)
        assert np.array_equal(one.edges, many.edges)
        for name in ("normals", "face_loops", "loop_edges", "edges"):
            assert np.array_equal(getattr(one.loops, name), getattr(many.loops, name)), name
        assert [len(ls) for _, ls in one.faces] == [len(ls) for _, ls in many.faces]
    v, t = meshes[1]
    with pytest.raises(ValueError, match="not closed"):
        breps_from_meshes([meshes[0], (v, t[:-1])])
