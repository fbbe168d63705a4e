"""stacked.3mf reaches a real slicer as the stack: PrusaSlicer slices it to the stack's height
and extrudes the bodies' volume; folded files stand in the input's own orientation.

The slicing tests run Debian's ``prusa-slicer`` (installed by ``.ci/install-slicer.sh``) and
skip only when it is absent.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
import trimesh
from helpers import strip_stacking

from fabkit.export.meshes import MeshCache, read_3mf_bodies
from fabkit.export.orient import folded_placement, placed_bounds
from fabkit.export.run import export_all
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.motion.upright import face_frames
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.surface.readers import load_surface

NS = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"
SLICER = shutil.which("prusa-slicer")
needs_slicer = pytest.mark.skipif(SLICER is None, reason="no prusa-slicer on PATH "
                                  "(run .ci/install-slicer.sh as root)")
LAYER = 0.3
# Solid infill so that the extruded volume is the bodies' volume; a bed big enough for the old
# per-body layout to be arranged at all (so that it slices, wrongly, instead of failing).
CONFIG = f"""layer_height = {LAYER}
first_layer_height = {LAYER}
fill_density = 100%
fill_pattern = rectilinear
perimeters = 2
support_material = 0
skirts = 0
nozzle_diameter = 0.4
filament_diameter = 1.75
bed_shape = 0x0,500x0,500x500,0x500
max_print_height = 500
"""


@pytest.fixture(scope="module")
def l14(tmp_path_factory):
    """l-14 in one pile (14 levels, 14 bodies) exported; its assembly and folder."""
    asm = build_assembly(hamiltonian_stacking(load_surface("l-14")), load_template("fdm-pla"))
    out = tmp_path_factory.mktemp("l14")
    export_all(asm, out, step=False)
    return asm, out


@pytest.fixture(scope="module")
def strip(tmp_path_factory):
    """A strip of 4 panels folded into one pile (4 levels, 7 bodies), exported: small enough
    to slice in seconds, tall enough that losing the stack shows."""
    asm = build_assembly(strip_stacking(4, "valley"), load_template("fdm-pla"))
    out = tmp_path_factory.mktemp("strip")
    export_all(asm, out, step=False, folded=False)
    return asm, out


def _volume(asm) -> float:
    return sum(asm.part(b).volume() for b in asm.bodies)


def slice_figures(path, tmp) -> tuple[float, float]:
    """(max layer Z in mm, filament used in mm^3) of PrusaSlicer's G-code for ``path``."""
    ini = tmp / "fast.ini"
    ini.write_text(CONFIG)
    gcode = tmp / (path.stem + ".gcode")
    run = subprocess.run([SLICER, "--loglevel", "1", "--export-gcode", "--load", str(ini),
                          "-o", str(gcode), str(path)], capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    text = gcode.read_text()
    zs = [float(z) for z in re.findall(r"^;Z:([0-9.]+)$", text, re.M)]
    cm3 = float(re.search(r"^; filament used \[cm3\] = ([0-9.]+)$", text, re.M).group(1))
    return max(zs), cm3 * 1000


def test_3mf_is_one_object_with_a_named_part_per_body(l14):
    asm, out = l14
    with zipfile.ZipFile(out / "stacked.3mf") as z:
        root = ET.fromstring(z.read("3D/3dmodel.model"))
    assert len(root.find(NS + "build").findall(NS + "item")) == 1
    assert len(list(root.iter(NS + "object"))) == 1
    bodies = read_3mf_bodies(out / "stacked.3mf")
    assert list(bodies) == [b.name for b in asm.bodies]
    stacked = asm.transforms()
    for b, m in zip(asm.bodies, stacked, strict=True):
        v, t = bodies[b.name]
        got = trimesh.Trimesh(v, t, process=False)
        assert got.volume == pytest.approx(asm.part(b).volume(), rel=1e-4)
        ref = np.asarray(asm.part(b).transform(np.ascontiguousarray(m[:3, :4]))
                         .bounding_box(), dtype=float)
        assert np.allclose(got.bounds.ravel(), ref, atol=1e-3), b.name
    # one colour per pile: every triangle of a body carries its pile's colour
    mats = [e.get("displaycolor") for e in root.iter(NS + "base")]
    assert len(mats) == len(set(asm.piles.tolist()))


def _per_body_3mf(asm, path) -> None:
    """The old layout: one object and one build item per body (what the slicer loses)."""
    cache = MeshCache(lambda k: asm.builder.pin() if k == "pin" else asm.builder.panel(k))
    objs, items = [], []
    for i, (b, m) in enumerate(zip(asm.bodies, asm.transforms(), strict=True)):
        v, t = cache.get(b.part)
        v = v @ m[:3, :3].T + m[:3, 3]
        vx = "".join(f'<vertex x="{x}" y="{y}" z="{z}"/>' for x, y, z in v.tolist())
        tx = "".join(f'<triangle v1="{a}" v2="{c}" v3="{d}"/>' for a, c, d in t.tolist())
        objs.append(f'<object id="{i + 1}" type="model" name="{b.name}"><mesh><vertices>{vx}'
                    f"</vertices><triangles>{tx}</triangles></mesh></object>")
        items.append(f'<item objectid="{i + 1}"/>')
    model = (f'<?xml version="1.0" encoding="UTF-8"?>\n<model unit="millimeter" xmlns="'
             f'{NS[1:-1]}"><resources>{"".join(objs)}</resources><build>{"".join(items)}'
             "</build></model>")
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("[Content_Types].xml", '<?xml version="1.0" encoding="UTF-8"?>\n<Types '
                   'xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
                   '<Default Extension="rels" ContentType="application/vnd.openxmlformats-'
                   'package.relationships+xml"/><Default Extension="model" ContentType='
                   '"application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/></Types>')
        z.writestr("_rels/.rels", '<?xml version="1.0" encoding="UTF-8"?>\n<Relationships '
                   'xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
                   '<Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.'
                   'microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
        z.writestr("3D/3dmodel.model", model)


@needs_slicer
def test_prusaslicer_slices_the_stack_to_its_height_and_volume(strip, tmp_path):
    asm, out = strip
    height = trimesh.load(out / "stacked.stl").bounds[1, 2]
    z, mm3 = slice_figures(out / "stacked.3mf", tmp_path)
    assert abs(z - height) <= LAYER, (z, height)
    assert mm3 == pytest.approx(_volume(asm), rel=0.05)


@needs_slicer
def test_prusaslicer_loses_the_stack_of_the_old_per_body_3mf(strip, tmp_path):
    asm, out = strip
    height = trimesh.load(out / "stacked.stl").bounds[1, 2]
    old = tmp_path / "per-body.3mf"
    _per_body_3mf(asm, old)
    z, _ = slice_figures(old, tmp_path)
    assert z < height / 2, (z, height)  # every body dropped onto the bed by itself


def test_folded_files_keep_the_inputs_orientation(l14):
    """Up stays up: every panel of the folded files is turned like its input face, all by one
    turn about the vertical (none when a panel allows it); the files are where the
    unfolding ends (test_motion replays that), the root panel where the print has it."""
    asm, out = l14
    st = asm.stacking
    want = face_frames(np.asarray(st.surface.vertices, float), np.asarray(st.surface.faces))
    placed = folded_placement(asm)
    panels = placed[:st.n, :3, :3]
    turn = panels[0] @ want[0].T
    assert np.allclose(turn[:, 2], [0, 0, 1], atol=1e-9)  # a turn about the vertical
    assert np.allclose(panels, turn @ want, atol=1e-9)  # the same for every panel
    lo, hi = placed_bounds(asm, placed)
    assert np.allclose(trimesh.load(out / "folded.stl").bounds, [lo, hi], atol=1e-3)
    # negative: the 3D state as the stacking's root leaves it is not upright
    raw = asm.transforms(1.0)[:st.n, :3, :3]
    raw_turn = raw[0] @ want[0].T
    assert not np.allclose(raw, raw_turn @ want, atol=1e-3) or not np.allclose(
        raw_turn[:, 2], [0, 0, 1], atol=1e-3)
