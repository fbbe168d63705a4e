"""load_surface: every input format, every repair, every refusal (fabkit.surface.readers)."""

from __future__ import annotations

import os
import pathlib

import numpy as np
import pytest
import trimesh
from conftest import obj_text, terrain_quads, voxel_quads

from fabkit.errors import InputError
from fabkit.graph import connected_pieces, dual_graph
from fabkit.surface import readers
from fabkit.surface.orient import orient_consistently, signed_volume6
from fabkit.surface.quad import validate
from fabkit.surface.readers import MAX_PANELS, load_surface

RING = [(x, y, 0) for x in range(3) for y in range(3) if (x, y) != (1, 1)]


def euler(s) -> int:
    return len(s.vertices) - len(s.edge_faces()) + s.n_faces


def refused(path, *words, **kw) -> str:
    """Assert load_surface(path) raises one InputError line naming the file (and ``words``)."""
    with pytest.raises(InputError) as info:
        load_surface(path, **kw)
    msg = str(info.value)
    assert str(path) in msg, msg
    assert "\n" not in msg
    for w in words:
        assert w in msg, msg
    return msg


def normal_sum(s) -> np.ndarray:
    return s.normals().sum(axis=0)


# ----------------------------------------------------------------------------- reading


def test_voxel_text_ring_with_a_hole(write):
    lines = ["# a ring: 3x3 without the middle", ""]
    lines += [f"{x} {y} {z}  # voxel" if i % 2 else f"{x}, {y}, {z}" for i, (x, y, z) in
              enumerate(RING)]
    s = load_surface(write("ring.txt", "\n".join(lines) + "\n\n"))
    assert s.name == "ring" and s.n_faces == 32 and s.notes == ()
    assert euler(s) == 0  # genus 1: the hole survives
    assert all(len(u) == 2 for u in s.edge_faces().values())
    assert signed_volume6(s.vertices, s.faces) == 6 * 8  # outward, 8 voxels
    assert len(connected_pieces(dual_graph(s))) == 1


def test_voxel_xyz_extension_and_duplicates(write):
    s = load_surface(write("l.xyz", "0 0 0\n1 0 0\n0 1 0\n0 1 0\n"))
    assert s.n_faces == 14


def test_voxel_text_edge_touching_voxels_are_separated(write):
    # (0,0,0) and (1,1,0) touch only along an edge; a bridge on top joins them by faces.
    vox = [(0, 0, 0), (1, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1)]
    s = load_surface(write("touch.txt", "\n".join(" ".join(map(str, v)) for v in vox)))
    validate(s)
    assert s.n_faces == 5 * 6 - 2 * 4
    assert any("separated" in n for n in s.notes)
    assert len(connected_pieces(dual_graph(s))) == 1


def test_npy_boolean_array(tmp_path):
    arr = np.zeros((3, 3, 2), dtype=bool)
    arr[:, :, 0] = True
    arr[1, 1, 1] = True
    path = tmp_path / "mountain.npy"
    np.save(path, arr)
    s = load_surface(path)
    assert s.n_faces == 34
    assert s.extents().tolist() == [3, 3, 2]


def test_quad_obj_open_terrain_scaled_and_shifted(write_obj):
    heights = [[1, 1, 1, 1], [1, 2, 2, 1], [1, 2, 3, 1], [1, 1, 1, 1]]
    v, f = terrain_quads(heights)
    path = write_obj("terrain.obj", v, f, scale=10.0, shift=(5.0, -3.0, 2.5))
    s = load_surface(path)
    assert s.n_faces == len(f)
    assert s.vertices.min(axis=0).tolist() == [0, 0, 0]
    assert s.extents().tolist() == [4, 4, 3]
    assert any(len(u) == 1 for u in s.edge_faces().values())  # open: it has a boundary
    assert normal_sum(s)[2] > 0  # front up
    assert s.notes == ()


def test_quad_obj_flat_panel_faces_up_whatever_the_file_says(write_obj):
    n = 3
    v = [(x, y, 0) for y in range(n + 1) for x in range(n + 1)]
    f = [(y * 4 + x, (y + 1) * 4 + x, (y + 1) * 4 + x + 1, y * 4 + x + 1)  # clockwise: down
         for y in range(n) for x in range(n)]
    s = load_surface(write_obj("panel.obj", v, f))
    assert s.n_faces == 9
    assert (s.normals() == [0, 0, 1]).all()
    assert any("reversed" in note for note in s.notes)


def test_mis_oriented_quad_obj_is_repaired(write_obj):
    v, f = voxel_quads(RING)
    bad = f.copy()
    bad[::3] = bad[::3][:, ::-1]  # flip every third face
    bad = bad[:, ::-1]  # and then everything: the majority points inward
    s = load_surface(write_obj("flipped.obj", v, bad))
    validate(s)
    assert s.n_faces == 32
    assert signed_volume6(s.vertices, s.faces) > 0  # outward
    assert any("flipped" in note for note in s.notes)
    assert any("reversed" in note for note in s.notes)


def test_negative_obj_indices_and_vertex_merging(write_obj):
    v, f = voxel_quads([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    s = load_surface(write_obj("relative.obj", v, f, relative=True))
    assert s.n_faces == 14
    assert len(s.vertices) == len(v)
    assert any("merged" in note for note in s.notes)


def test_obj_index_forms_with_slashes(write):
    text = ("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
            "g panel\nusemtl x\nf 1/1/1 2/1/1 3//1 -1/1\n")
    s = load_surface(write("one.obj", text))
    assert s.n_faces == 1 and (s.normals() == [0, 0, 1]).all()


def test_voxelized_torus_stl(tmp_path):
    mesh = trimesh.creation.torus(major_radius=10.0, minor_radius=4.0)
    path = tmp_path / "torus.stl"
    mesh.export(path)
    s = load_surface(path)
    assert euler(s) == 0  # still a torus
    assert s.extents().tolist() == [12, 12, 3]  # 12 along the longest side (28 mm)
    assert any("voxelized" in n for n in s.notes)
    fine = load_surface(path, pitch=2.0)
    assert fine.n_faces > s.n_faces and euler(fine) == 0
    assert load_surface(path).faces.tolist() == s.faces.tolist()  # deterministic


@pytest.mark.parametrize("ext", ["ply", "off", "glb", "obj"])
def test_other_triangle_formats(tmp_path, ext):
    mesh = trimesh.creation.box(extents=(30.0, 20.0, 10.0))
    path = tmp_path / f"box.{ext}"
    mesh.export(path)
    s = load_surface(path, resolution=3)
    assert s.extents().tolist() == [3, 2, 1]
    assert s.n_faces == 22
    assert load_surface(path, pitch=5.0).extents().tolist() == [6, 4, 2]


def test_obj_with_triangles_is_voxelized(write):
    mesh = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    s = load_surface(write("tri.obj", obj_text(mesh.vertices.tolist(), mesh.faces.tolist())),
                     resolution=2)
    assert s.n_faces == 24


def test_built_in_names_and_name_override(tmp_path):
    assert load_surface("mountain-34").n_faces == 34
    assert load_surface("mountain-34", name="m").name == "m"
    assert load_surface("Mountain-34").name == "mountain-34"
    path = tmp_path / "x.txt"
    path.write_text("0 0 0\n")
    assert load_surface(pathlib.Path(path), name="cube").name == "cube"
    assert any("ignored" in n for n in load_surface(path, pitch=3.0).notes)


# ----------------------------------------------------------------------------- refusals


def test_missing_file_folder_and_unknown_extension(tmp_path, write):
    refused(tmp_path / "nothing.stl", "no such file")
    refused(str(tmp_path / "sub" / "model"), "no such file")
    refused(tmp_path, "folder")
    refused(write("model.step", "solid"), "unknown format", ".stl")
    refused(write("model", "0 0 0"), "unknown format")


def test_unknown_model_name_suggests_close_names():
    with pytest.raises(InputError) as info:
        load_surface("tabel-154")
    msg = str(info.value)
    assert "tabel-154" in msg and "table-154" in msg
    with pytest.raises(InputError, match="mountain-34"):
        load_surface("mountain")


def test_unreadable_permissions(write, monkeypatch):
    path = write("secret.txt", "0 0 0\n")
    real_open = pathlib.Path.open

    def deny(self, *a, **k):
        if self == path:
            raise PermissionError(13, "Permission denied")
        return real_open(self, *a, **k)

    monkeypatch.setattr(pathlib.Path, "open", deny)
    refused(path, "Permission denied", "permissions")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root reads anything")
def test_unreadable_permissions_for_real(write):
    path = write("secret.txt", "0 0 0\n")
    path.chmod(0)
    try:
        refused(path, "permissions")
    finally:
        path.chmod(0o644)


@pytest.mark.parametrize("ext", ["txt", "xyz", "npy", "obj", "stl", "ply", "off", "glb"])
def test_empty_files(write, ext):
    refused(write(f"empty.{ext}", b""), "empty")
    refused(write(f"blank.{ext}", b"  \n\n"), "empty")


def test_voxel_text_only_comments(write):
    refused(write("c.txt", "# nothing\n\n# here\n"), "no voxels")


@pytest.mark.parametrize("line,words", [
    ("0 0 0.5", ["line 2", "'0.5'", "integer"]),
    ("0 0 1e3", ["line 2", "integer"]),
    ("zero one two", ["line 2", "'zero'"]),
    ("1 2", ["line 2", "three integers"]),
    ("1 2 3 4", ["line 2", "three integers"]),
    ("0 0 200000", ["line 2", "100000"]),
])
def test_voxel_text_bad_lines(write, line, words):
    refused(write("bad.txt", f"0 0 0\n{line}\n"), *words)


def test_binary_garbage(write):
    garbage = bytes(range(256)) * 4
    refused(write("g.txt", garbage), "binary")
    refused(write("g.obj", garbage), "binary")
    refused(write("u.obj", b"v 0 0 0 \xff\xfe\n"), "UTF-8")
    refused(write("g.npy", garbage), ".npy")
    for ext in ("ply", "off", "glb"):
        refused(write(f"g.{ext}", garbage), "could not be read", ext.upper())
    refused(write("g.stl", garbage), "STL")


def test_truncated_stl(tmp_path, write):
    mesh = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    data = trimesh.exchange.stl.export_stl(mesh)
    refused(write("half.stl", data[: len(data) // 2]), "truncated", "12 triangles")
    refused(write("tiny.stl", data[:40]), "too short")
    text = trimesh.exchange.stl.export_stl_ascii(mesh)
    refused(write("half_ascii.stl", text[: len(text) // 2]), "truncated", "endsolid")


def test_npy_wrong_dimension_dtype_and_content(tmp_path):
    cases = [
        ("flat.npy", np.ones((3, 3), dtype=bool), "not 3D"),
        ("int.npy", np.ones((2, 2, 2), dtype=np.int64), "int64"),
        ("none.npy", np.zeros((2, 2, 2), dtype=bool), "no True"),
        ("obj.npy", np.array([{"a": 1}], dtype=object), ".npy"),
    ]
    for name, arr, word in cases:
        path = tmp_path / name
        np.save(path, arr, allow_pickle=True)
        refused(path, word)
    npz = tmp_path / "two.npy"
    with open(npz, "wb") as fh:
        np.savez(fh, a=np.ones((2, 2, 2), dtype=bool), b=np.ones(3))
    refused(npz, ".npz")


def test_disconnected_pieces(write, write_obj):
    msg = refused(write("two.txt", "0 0 0\n5 5 5\n1 0 0\n"), "2 disconnected pieces",
                  "10, 6", "keep one")
    assert "faces" in msg
    refused(write("diag.txt", "0 0 0\n1 1 0\n"), "2 disconnected pieces", "edge or corner")
    squares = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
               (3, 0, 0), (4, 0, 0), (4, 1, 0), (3, 1, 0)]
    refused(write_obj("two.obj", squares, [(0, 1, 2, 3), (4, 5, 6, 7)]),
            "2 disconnected pieces")


def test_non_manifold_edge(write_obj):
    # Three panels on the edge x=0..1, y=0, z=0: a floor, a wall and a fin.
    v = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (1, 0, 1), (0, 0, 1), (1, -1, 0),
         (0, -1, 0)]
    f = [(0, 1, 2, 3), (1, 0, 5, 4), (0, 1, 6, 7)]
    refused(write_obj("fin.obj", v, f), "shared by 3 faces", "2-manifold", "lines")


def test_two_cubes_meeting_along_an_edge_are_non_manifold(write_obj):
    v1, f1 = voxel_quads([(0, 0, 0)])
    v2, f2 = voxel_quads([(1, 1, 0)])
    v = np.vstack([v1, v2])
    f = np.vstack([f1, f2 + len(v1)])
    refused(write_obj("edge.obj", v, f), "shared by 4 faces")


def test_mixed_sizes_tilted_and_rectangles(write_obj):
    small = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    big = [(1, 0, 0), (3, 0, 0), (3, 2, 0), (1, 2, 0)]
    refused(write_obj("mixed.obj", small + small + big, [(0, 1, 2, 3), (4, 5, 6, 7),
                                                         (8, 9, 10, 11)]),
            "line", "2 x 2", "one size")
    c, s = np.cos(0.3), np.sin(0.3)
    tilted = [(0, 0, 0), (c, s, 0), (c - s, s + c, 0), (-s, c, 0)]
    refused(write_obj("tilted.obj", tilted, [(0, 1, 2, 3)]), "not axis-aligned")
    rect = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0)]
    refused(write_obj("rect.obj", rect, [(0, 1, 2, 3)]), "rectangle", "not a square")
    bowtie = [(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)]
    refused(write_obj("bowtie.obj", bowtie, [(0, 1, 2, 3)]), "not axis-aligned")
    repeat = [(0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 1, 0)]
    refused(write_obj("repeat.obj", repeat, [(0, 1, 2, 3)]), "repeats a corner")


def test_off_grid_and_duplicate_faces(write_obj):
    v = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0),
         (1, 0.5, 0), (2, 0.5, 0), (2, 1.5, 0), (1, 1.5, 0)]
    refused(write_obj("offgrid.obj", v, [(0, 1, 2, 3), (4, 5, 6, 7)]), "off the panel grid")
    sq = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    refused(write_obj("dup.obj", sq, [(0, 1, 2, 3), (0, 3, 2, 1)]), "same square")


def test_obj_bad_lines(write):
    base = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    refused(write("range.obj", base + "f 1 2 3 9\n"), "line 5", "vertex 9", "only 4")
    refused(write("zero.obj", base + "f 0 1 2 3\n"), "line 5", "'0'")
    refused(write("before.obj", base + "f -1 -2 -3 -5\n"), "line 5", "-5")
    refused(write("word.obj", base + "f 1 2 x 4\n"), "line 5")
    refused(write("short.obj", base + "f 1 2\n"), "at least three")
    refused(write("vert.obj", "v 0 zero 0\n" + base + "f 2 3 4 5\n"), "line 1")
    refused(write("nan.obj", "v 0 nan 0\n" + base + "f 2 3 4 5\n"), "finite")
    refused(write("nofaces.obj", base), "no faces")


def test_huge_coordinates_and_too_many_panels(write, write_obj, tmp_path):
    sq = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (300000, 0, 0), (300001, 0, 0),
          (300001, 1, 0), (300000, 1, 0)]
    refused(write_obj("far.obj", sq, [(0, 1, 2, 3), (4, 5, 6, 7)]), "100000")
    slab = "\n".join(f"{x} {y} 0" for x in range(101) for y in range(100))
    refused(write("slab.txt", slab), str(MAX_PANELS), "panels")
    mesh = trimesh.creation.box(extents=(100.0, 100.0, 100.0))
    path = tmp_path / "box.stl"
    mesh.export(path)
    refused(path, str(MAX_PANELS), pitch=0.6)
    refused(path, "200", pitch=0.1)


def test_sparse_voxels_far_apart_are_refused_cheaply(write):
    refused(write("far.txt", "0 0 0\n90000 90000 90000\n"), "2 disconnected pieces")
    stairs, p = [], [0, 0, 0]
    for i in range(3 * 330):  # one face-connected staircase spanning 330^3 cells
        stairs.append(tuple(p))
        p[i % 3] += 1
    refused(write("stairs.txt", "\n".join(" ".join(map(str, v)) for v in stairs)), "span", "cells")


def test_bad_options(tmp_path):
    path = tmp_path / "x.txt"
    path.write_text("0 0 0\n")
    for kw in ({"pitch": -1.0}, {"pitch": float("nan")}, {"resolution": 0},
               {"resolution": 10_000}, {"pitch": 1.0, "resolution": 4}):
        with pytest.raises(InputError):
            load_surface(path, **kw)


def test_non_orientable_strip_is_refused():
    # A combinatorial Moebius strip of 4 quads (orientation does not look at geometry).
    n = 4
    top, bot = list(range(n)), list(range(n, 2 * n))
    faces = [(top[i], top[i + 1], bot[i + 1], bot[i]) for i in range(n - 1)]
    faces.append((top[n - 1], bot[0], top[0], bot[n - 1]))
    verts = np.arange(2 * n * 3).reshape(-1, 3)
    with pytest.raises(InputError, match="strip.obj: the surface is not orientable"):
        orient_consistently(verts, np.array(faces), "strip.obj")


def test_orientation_rule_is_deterministic_and_keeps_good_files(write_obj):
    v, f = voxel_quads(RING)
    s = load_surface(write_obj("good.obj", v, f))
    assert s.notes == ()
    assert (s.corners() == v[f]).all()  # same faces, same order, same windings
    faces, notes = orient_consistently(s.vertices, s.faces[:, ::-1], "x")
    assert signed_volume6(s.vertices, faces) > 0 and notes


def test_refusal_messages_are_single_lines_for_validate(monkeypatch, write):
    # Anything validate() would catch is reported with the file's name, not the stem.
    def broken(surface):
        raise InputError(f"{surface.name}: face 0 is broken; fix it")

    monkeypatch.setattr(readers, "validate", broken)
    msg = refused(write("v.txt", "0 0 0\n"), "face 0 is broken")
    assert msg.startswith(str(write("v.txt", "0 0 0\n")) + ": face 0")


def test_off_and_ascii_ply_must_hold_what_their_header_announces(write):
    """A short or long OFF / ASCII PLY body is refused (trimesh alone reads it as fewer faces)."""
    mesh = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    off = trimesh.exchange.off.export_off(mesh)
    assert load_surface(write("box.off", off), resolution=2).n_faces == 24
    lines = off.splitlines()
    refused(write("cut.off", "\n".join(lines[:-6]) + "\n"), "announces 8 vertices and 12 faces",
            "truncated")
    refused(write("long.off", off + "0 0 0\n"), "more lines than announced")
    ply = trimesh.exchange.ply.export_ply(mesh, encoding="ascii").decode()
    assert load_surface(write("box.ply", ply), resolution=2).n_faces == 24
    refused(write("cut.ply", "\n".join(ply.splitlines()[:-6]) + "\n"), "ASCII PLY", "truncated")
    binary = trimesh.exchange.ply.export_ply(mesh)
    refused(write("cut_bin.ply", binary[:-40]), "could not be read", "PLY")
