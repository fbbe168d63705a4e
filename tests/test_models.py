"""Built-in models (fabkit.surface.models) and the ``fabkit models`` command."""

from __future__ import annotations

import json
import re

import pytest

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.graph import connected_pieces, dual_graph
from fabkit.stacking.hamiltonian import hamiltonian_path
from fabkit.surface.models import MODELS, list_models, model
from fabkit.surface.orient import signed_volume6
from fabkit.surface.quad import validate

EXPECTED = {"l-14": 14, "donut-32": 32, "mountain-34": 34, "panel-81": 81, "table-154": 154,
            "tower-462": 462, "fish-852": 852, "table-1964": 1964}


def test_registry_names_and_counts():
    assert {name: faces for name, faces, _ in list_models()} == EXPECTED
    assert list(MODELS) == list(EXPECTED)  # smallest first
    for name, faces, description in list_models():
        assert re.fullmatch(r"[a-z]+-\d+", name) and int(name.split("-")[1]) == faces
        assert description


@pytest.mark.parametrize("name", list(EXPECTED))
def test_model_is_valid_connected_and_hamiltonian(name):
    s = model(name)
    validate(s)
    assert s.name == name and s.n_faces == EXPECTED[name]
    assert s.vertices.min(axis=0).tolist() == [0, 0, 0]
    g = dual_graph(s)
    assert len(connected_pieces(g)) == 1
    path = hamiltonian_path(g, seed=0)
    assert path is not None and sorted(path) == list(range(s.n_faces))
    assert all(g.has_edge(u, v) for u, v in zip(path, path[1:], strict=False))


@pytest.mark.parametrize("name", list(EXPECTED))
def test_model_is_deterministic(name):
    """The same arrays on every call (its speed is bench/component_bench.py's)."""
    a, b = model(name), model(name)
    assert (a.vertices == b.vertices).all() and (a.faces == b.faces).all()
    assert a.faces is not b.faces  # fresh arrays: callers may not spoil the registry


def test_model_shapes():
    assert model("l-14").extents().tolist() == [2, 2, 1]
    donut = model("donut-32")
    assert len(donut.vertices) - len(donut.edge_faces()) + donut.n_faces == 0  # a hole
    mountain = model("mountain-34")
    assert mountain.extents().tolist() == [3, 3, 2]
    panel = model("panel-81")
    assert (panel.normals() == [0, 0, 1]).all()  # one layer, front up
    assert sum(len(u) == 1 for u in panel.edge_faces().values()) == 36  # open boundary
    assert model("table-154").extents().tolist() == [8, 5, 4]
    assert model("tower-462").extents().tolist() == [5, 5, 20]
    assert model("table-1964").extents().tolist() == [28, 25, 13]
    for name in EXPECTED:
        s = model(name)
        if name != "panel-81":
            assert signed_volume6(s.vertices, s.faces) > 0  # closed, fronts outward
            assert all(len(u) == 2 for u in s.edge_faces().values())


def test_fish_is_symmetric_and_has_a_tail():
    fish = model("fish-852")
    c = fish.centers()
    mid = (fish.vertices.min(axis=0) + fish.vertices.max(axis=0)) / 2
    for axis in (1, 2):  # mirror-symmetric in thickness and height
        mirrored = c.copy()
        mirrored[:, axis] = 2 * mid[axis] - mirrored[:, axis]
        assert sorted(map(tuple, mirrored.round(6))) == sorted(map(tuple, c.round(6)))
    assert fish.extents()[0] > 2 * fish.extents()[2]  # long: body plus tail


def test_unknown_model_name():
    with pytest.raises(InputError, match="closest models: fish-852"):
        model("fish-854")


def test_cli_lists_models(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name, faces in EXPECTED.items():
        assert re.search(rf"^{name}\s+{faces}\s", out, re.M)


def test_cli_json_and_describe(capsys, tmp_path):
    assert main(["models", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [m["faces"] for m in data["models"]] == list(EXPECTED.values())
    assert main(["models", "mountain-34", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["faces"] == 34 and info["extents"] == [3, 3, 2] and info["closed"]
    path = tmp_path / "two.txt"
    path.write_text("0 0 0\n0 0 1\n0 1 1\n1 1 1\n")
    assert main(["models", str(path)]) == 0
    assert "18 panels" in capsys.readouterr().out


def test_cli_bad_source_exits_2(capsys):
    assert main(["models", "tabel-154"]) == 2
    err = capsys.readouterr().err
    assert "table-154" in err and err.count("\n") == 1


def test_cli_help_has_an_example(capsys):
    with pytest.raises(SystemExit):
        main(["models", "--help"])
    assert "examples:" in capsys.readouterr().out
