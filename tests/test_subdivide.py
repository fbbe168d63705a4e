"""Finer panels on the same shape (fabkit.surface.subdivide) and --subdivide."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

import fabkit
from fabkit.errors import InputError
from fabkit.graph import dual_graph, facet_labels
from fabkit.stacking.exactness import exactness
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model
from fabkit.surface.quad import validate
from fabkit.surface.subdivide import subdivide


@pytest.mark.parametrize("name", ["l-14", "donut-32", "panel-81", "table-154"])
def test_same_shape_four_times_the_panels_every_facet_even(name):
    s = model(name)
    s2 = subdivide(s, 2)
    validate(s2)
    assert s2.n_faces == 4 * s.n_faces
    assert np.array_equal(s2.extents(), 2 * s.extents())
    # every new panel lies inside its old panel, with the old panel's normal
    old = np.repeat(s.centers() * 2, 4, axis=0)
    assert np.all(np.abs(s2.centers() - old).max(axis=1) <= 0.5 + 1e-9)
    assert np.array_equal(s2.normals(), np.repeat(s.normals(), 4, axis=0))
    sizes = Counter(facet_labels(dual_graph(s2))).values()
    assert all(v % 2 == 0 for v in sizes)
    assert len(sizes) == len(Counter(facet_labels(dual_graph(s))))


def test_three_keeps_odd_facets_odd_and_one_is_the_identity():
    s = model("l-14")
    assert subdivide(s, 1) is s
    s3 = subdivide(s, 3)
    validate(s3)
    assert s3.n_faces == 9 * s.n_faces
    assert any(v % 2 for v in Counter(facet_labels(dual_graph(s3))).values())


@pytest.mark.parametrize("m", [0, 5, -1, True])
def test_bad_m_is_refused(m):
    with pytest.raises(InputError, match="--subdivide"):
        subdivide(model("l-14"), m)


def test_load_records_the_split_and_a_rerun_repeats_it():
    s = fabkit.load("l-14", subdivide=2)
    assert s.n_faces == 56 and s.origin["subdivide"] == 2
    res = fabkit.stack(s, piles=2, seed=0)
    assert "--subdivide" in res.argv() and res.record()["options"]["subdivide"] == 2


def test_an_odd_facet_model_stacks_exactly_once_subdivided():
    # l-14 has 6 odd facets: no exact stacking in 1 pile (proof: 2 path ends), and the
    # refusal names --subdivide; split 2 x 2 it stacks exactly, verified, in 1 and 2 piles
    with pytest.raises(fabkit.errors.SolverFailed, match="--subdivide 2"):
        fabkit.stack(fabkit.load("l-14"), piles=1)
    s = fabkit.load("l-14", subdivide=2)
    for k in (1, 2):
        st = fabkit.stack(s, piles=k, seed=0).stacking
        assert verify_stacking(st) == []
        assert exactness(st).exact


def test_the_refusal_of_an_odd_facet_model_names_subdivide():
    # tower-462 (30 odd facets) in 2 piles with one round: no exact stacking; the line names
    # --subdivide 2, and an even model's refusal does not
    from fabkit.errors import SolverFailed
    from fabkit.stacking.solver import solve_tree_stacking

    with pytest.raises(SolverFailed, match=r"--subdivide 2 \(the model has 30 facets"):
        solve_tree_stacking(model("tower-462"), 2, rounds=1, exact=True, hint=False)


def test_vertices_the_voxel_surface_split_stay_split():
    # two voxels sharing only an edge: the voxel surface duplicates that edge's vertices (its
    # split rule), so each edge lies on two faces; merged by position, the split panels'
    # edges there would lie on four (validate refuses that) and verify would fail
    from fabkit.surface import surface_from_voxels

    s = surface_from_voxels(np.array([(0, 0, 0), (1, 1, 0)]), "two")
    validate(s)
    s2 = subdivide(s, 2)
    validate(s2)
    assert s2.n_faces == 48 and len(s2.vertices) == 52
    assert np.array_equal(np.repeat(s.normals(), 4, axis=0), s2.normals())


def test_one_pile_of_a_model_without_odd_facets_is_the_domino_cycle_cut():
    # table-154 split 2 x 2 (616 panels): the one-pile walk found no path within its moves;
    # the domino accordion's alternating cycle cut after a corner edge is one exact pile
    from fabkit.stacking.solver import solve_tree_stacking

    s = subdivide(model("table-154"), 2)
    st = solve_tree_stacking(s, 1, seed=0, exact=True)
    assert verify_stacking(st) == [] and exactness(st).exact
    from fabkit.stacking.metrics import compute_metrics

    m = compute_metrics(st)
    assert m["piles"] == 1 and m["max_height"] == s.n_faces
