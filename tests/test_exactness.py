"""Exactness of the thick folded shape: the parity theorem, H_exact, the exact constructions."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from fabkit.cli import main
from fabkit.errors import SolverFailed
from fabkit.graph import dual_graph
from fabkit.kinematics import poses_of
from fabkit.stacking.exactness import exact_hinges, exactness, hanging_side_folds
from fabkit.stacking.hinges import bfs_tree, usable_hinges
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.model import Hinge
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model


@pytest.mark.parametrize("name,k", [("l-14", 2), ("mountain-34", 3), ("donut-32", 2)])
def test_parity_theorem_on_solver_stackings(name, k):
    """f = sigma (-1)^z for one sigma, and a 180-degree hinge is a valley iff its lower panel
    faces up -- so all-valley across corners is one gap parity."""
    s = model(name)
    st = solve_tree_stacking(s, k, seed=0)
    poses = poses_of(st.stacked)
    assert len({p.f * (-1) ** p.z for p in poses}) == 1
    for h in st.hinges:
        a, b = poses[h.parent], poses[h.child]
        if h.fold != "side":
            lower = a if a.z < b.z else b
            assert (h.fold == "valley") == (lower.f == 1)


def test_exactness_reports_mixed_and_exact_trees():
    s = model("mountain-34")
    g = dual_graph(s)
    mixed = solve_tree_stacking(s, 2, graph=g, seed=0)
    ex = exactness(mixed, g)
    assert not ex.exact and ex.valley > 0 and ex.mountain > 0
    assert len(ex.wrong) == min(ex.valley, ex.mountain)
    exact = solve_tree_stacking(s, 2, graph=g, seed=0, exact=True)
    ex2 = exactness(exact, g)
    assert ex2.exact and ex2.wrong == ()
    assert ex2.axis_face == ("back" if ex2.mountain else "front")
    # negative: relabel one 90-degree 180-degree hinge's fold -> the tree mixes (verify also
    # fails it: a relabelled fold breaks rule 5)
    i, h = next((i, h) for i, h in enumerate(exact.hinges)
                if h.fold != "side" and g.edges[h.parent, h.child]["dihedral"] != 0)
    other = "mountain" if h.fold == "valley" else "valley"
    hs = list(exact.hinges)
    hs[i] = Hinge(h.parent, h.child, other)
    tampered = replace(exact, hinges=tuple(hs))
    assert not exactness(tampered, g).exact
    assert verify_stacking(tampered)


def test_exact_hinges_drop_wrong_parity_corners():
    s = model("mountain-34")
    g = dual_graph(s)
    st = solve_tree_stacking(s, 2, graph=g, seed=0)
    poses = poses_of(st.stacked)
    usable = usable_hinges(g, poses)
    for r in (0, 1):
        kept = exact_hinges(g, poses, usable, r)
        assert set(kept) <= set(usable)
        for u, w in set(usable) - set(kept):
            # a 180-degree fold across a gap of the other parity, or a side fold on a level
            # of the other parity (its knuckles would hang under the panels)
            assert g.edges[u, w]["dihedral"] != 0 and min(poses[u].z, poses[w].z) % 2 != r
    # this stacking mixes, so neither H_exact(r) is one tree
    assert all(bfs_tree(s.n_faces, exact_hinges(g, poses, usable, r), 0) is None
               for r in (0, 1))


SMALL = [("l-14", 2), ("mountain-34", 3), ("donut-32", 4)]
SWEEP = [(m, k) for m in ("l-14", "donut-32", "mountain-34") for k in range(2, 7)
         if (m, k) not in SMALL]


@pytest.mark.parametrize("name,k", SMALL + [pytest.param(m, k, marks=pytest.mark.slow)
                                            for m, k in SWEEP])
def test_exact_solver_small_models(name, k):
    s = model(name)
    st = solve_tree_stacking(s, k, seed=0, exact=True)
    assert exactness(st).exact
    assert verify_stacking(st) == []
    m = compute_metrics(st)
    assert m["piles"] == k
    assert m["max_height"] <= math.ceil(s.n_faces / k) + 1
    # the side-fold rule: no 90-degree side fold hangs under its panels
    poses = poses_of(st.stacked)
    assert hanging_side_folds(dual_graph(s), poses, [(h.parent, h.child) for h in st.hinges]) == []
    # piles stand on level 0 without holes
    levels: dict = {}
    for p in poses_of(st.stacked):
        levels.setdefault((p.x, p.y), set()).add(p.z)
    assert all(zs == set(range(len(zs))) for zs in levels.values())


def test_exact_one_pile_refused_with_reason():
    with pytest.raises(SolverFailed,
                       match=r"mountain-34: no exact stacking in 1 pile: .*10 facets.*--piles 2"):
        solve_tree_stacking(model("mountain-34"), 1, exact=True)
    st = solve_tree_stacking(model("panel-81"), 1, exact=True)  # flat: every hinge is exact
    assert exactness(st).exact and verify_stacking(st) == []


def test_verify_prints_exactness(tmp_path, capsys):
    assert main(["stack", "mountain-34", "--piles", "2", "--out", str(tmp_path / "m"),
                 "--no-report"]) == 0
    f = tmp_path / "m" / "stacking.json"
    capsys.readouterr()
    assert main(["verify", str(f)]) == 0
    assert "exact: " in capsys.readouterr().out


def test_exact_refusal_names_a_pile_count_that_works():
    """One line, what to try, and a k that really stacks (found within a counted budget);
    without the hint the generic advice stays."""
    s = model("table-154")
    with pytest.raises(SolverFailed) as info:
        solve_tree_stacking(s, 3, rounds=1, exact=True)
    text = str(info.value)
    assert "\n" not in text
    k = int(text.split("try --piles ")[1].split(" ")[0])
    assert "(an exact stacking was found there)" in text
    st = solve_tree_stacking(s, k, rounds=1, exact=True, hint=False)
    assert exactness(st).exact and compute_metrics(st)["piles"] == k
    with pytest.raises(SolverFailed, match=r"try another --piles \(more piles"):
        solve_tree_stacking(s, 3, rounds=1, exact=True, hint=False)


def test_hanging_side_folds_found_on_the_face_that_is_down():
    """The side-fold rule's check: an exact stacking's 90-degree side folds all have their
    axis face up; read with the other axis face, every one of them hangs (negative test)."""
    s = model("mountain-34")
    g = dual_graph(s)
    st = solve_tree_stacking(s, 2, graph=g, seed=0, exact=True)
    poses = poses_of(st.stacked)
    edges = [(h.parent, h.child) for h in st.hinges]
    face = exactness(st, g).axis_face
    side90 = [e for e in edges if poses[e[0]].z == poses[e[1]].z and g.edges[e]["dihedral"]]
    assert side90 and hanging_side_folds(g, poses, edges) == []
    assert exactness(st, g).hanging == () and "0 of them hanging" in exactness(st, g).line()
    other = "back" if face == "front" else "front"
    assert hanging_side_folds(g, poses, edges, other) == side90
    # and H_exact of the other parity drops them (the tree choice never sees them)
    r = next(z % 2 for (u, w) in side90 for z in [poses[u].z])
    usable = usable_hinges(g, poses)
    dropped = set(usable) - set(exact_hinges(g, poses, usable, 1 - r))
    assert {(min(e), max(e)) for e in side90} <= dropped


@pytest.mark.slow
@pytest.mark.parametrize("k", [4])
def test_exact_table_154_few_piles(k):
    """table-154 at k = 4 (refused before the ladder's pocket prunes), exact, valid, within
    ceil(n/k) + 1. (k = 3 stacked with the prunes but not since the side-fold rule.)"""
    s = model("table-154")
    st = solve_tree_stacking(s, k, seed=0, exact=True)
    assert exactness(st).exact and verify_stacking(st) == []
    assert compute_metrics(st)["max_height"] <= math.ceil(s.n_faces / k) + 1
