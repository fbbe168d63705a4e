"""The stacking file fabkit.stacking/1: stable bytes, round trip, clear errors on bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fabkit.errors import InputError
from fabkit.exchange import (
    FORMAT,
    dumps_stacking,
    load_stacking_dict,
    read_stacking,
    stacking_from_dict,
    stacking_to_dict,
    write_stacking,
)
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, stack_tree, stacked_corners
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface import QuadSurface
from fabkit.tree import Tree


def two_pile() -> Stacking:
    """2 x 2 flat grid: 0 -side-> 1, 2 valley-stacked on 0, 3 valley-stacked on 1."""
    verts = [(x, y, 0) for y in range(3) for x in range(3)]
    faces = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]]
    s = QuadSurface("grid2x2", np.array(verts), np.array(faces))
    hinges = [(0, 1, "side"), (0, 2, "valley"), (1, 3, "valley")]
    poses = stack_tree(dual_graph(s), Tree.from_hinges(4, 0, hinges), Pose(0, 0, 0, 0, 1))
    st = Stacking(s, 0, tuple(Hinge(*h) for h in hinges), stacked_corners(poses))
    return Stacking(s, 0, st.hinges, st.stacked, {**compute_metrics(st), "seconds": 0.123})


def test_dumps_is_json_in_spec_order_without_seconds():
    st = two_pile()
    text = dumps_stacking(st)
    d = json.loads(text)
    assert list(d) == ["format", "model", "root", "hinges", "stacked", "metrics"]
    assert d["format"] == FORMAT and "seconds" not in d["metrics"]
    assert d["hinges"][1] == {"parent": 0, "child": 2, "fold": "valley"}
    assert d["stacked"] == st.stacked.tolist()
    assert text.endswith("}\n")
    # one face / hinge / stacked square per line
    assert '  [0, 1, 4, 3],\n' in text
    assert ' {"child": 1, "fold": "side", "parent": 0},\n' in text


def test_dumps_is_byte_stable():
    a, b = two_pile(), two_pile()
    assert dumps_stacking(a) == dumps_stacking(b)
    # metric floats are rounded: tiny float noise does not change the bytes
    m = dict(a.metrics, vr=a.metrics["vr"] * (1 + 1e-12), seconds=99.0)
    c = Stacking(a.surface, a.root, a.hinges, a.stacked, m)
    assert dumps_stacking(c) == dumps_stacking(a)


def test_no_metrics_no_field():
    st = two_pile()
    st = Stacking(st.surface, st.root, st.hinges, st.stacked, {"seconds": 1.0})
    assert "metrics" not in json.loads(dumps_stacking(st))


def test_round_trip(tmp_path):
    st = two_pile()
    path = write_stacking(st, tmp_path / "stacking.json")
    back = read_stacking(path)
    assert back.root == st.root and back.hinges == st.hinges
    assert np.array_equal(back.stacked, st.stacked)
    assert np.array_equal(back.surface.vertices, st.surface.vertices)
    assert np.array_equal(back.surface.faces, st.surface.faces)
    assert back.surface.name == "grid2x2"
    assert dumps_stacking(back) == path.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["stacking.json"]  # no temporary left


def test_whole_number_floats_are_read_as_ints():
    d = stacking_to_dict(two_pile())
    d["stacked"][0][0][0] = 0.0
    st = stacking_from_dict(d, "f.json")
    assert st.stacked.dtype == np.int64 and st.stacked[0, 0, 0] == 0


@pytest.mark.parametrize("text, words", [
    ("{not json", "not JSON"),
    ("[1, 2]", "not a JSON object"),
    ('{"format": "other/1"}', "format is 'other/1'"),
    ("{}", "format is missing"),
])
def test_load_bad_files(tmp_path, text, words):
    p = tmp_path / "s.json"
    p.write_text(text)
    with pytest.raises(InputError) as e:
        load_stacking_dict(p)
    msg = str(e.value)
    assert str(p) in msg and words in msg and "\n" not in msg


def test_load_missing_file(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        load_stacking_dict(tmp_path / "nope.json")


@pytest.mark.parametrize("edit, field", [
    (lambda d: d.pop("hinges"), "'hinges'"),
    (lambda d: d["model"].pop("faces"), "'model.faces'"),
    (lambda d: d["model"].__setitem__("name", 3), "'model.name'"),
    (lambda d: d.__setitem__("root", "0"), "'root'"),
    (lambda d: d.__setitem__("root", 9), "'root'"),
    (lambda d: d["hinges"][1].__setitem__("child", True), "'hinges[1].child'"),
    (lambda d: d["hinges"][2].pop("fold"), "'hinges[2].fold'"),
    (lambda d: d["stacked"][3][1].__setitem__(0, 0.5), "'stacked[3][1]'"),
    (lambda d: d["stacked"].pop(), "'stacked'"),
    (lambda d: d["model"]["vertices"][2].pop(), "'model.vertices[2]'"),
    (lambda d: d["model"]["faces"][1].__setitem__(0, 99), "'model.faces[1]'"),
    (lambda d: d.__setitem__("metrics", []), "'metrics'"),
])
def test_from_dict_names_the_field(edit, field):
    d = stacking_to_dict(two_pile())
    edit(d)
    with pytest.raises(InputError) as e:
        stacking_from_dict(d, "x.json")
    assert str(e.value).startswith("x.json: field ") and field in str(e.value)
