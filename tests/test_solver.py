"""Tree stacking end to end: every small built-in model and k, the guarantee check, the
baseline, refusals, and the command line on inputs made here (issue 2 'Done when')."""

from __future__ import annotations

import json

import pytest
import trimesh
from conftest import flat_quads

from fabkit.cli import main
from fabkit.errors import InputError, SolverFailed
from fabkit.exchange.stacking_json import dumps_stacking
from fabkit.graph import dual_graph
from fabkit.stacking.accordion import accordion_poses
from fabkit.stacking.guarantee import check_guarantee
from fabkit.stacking.hamiltonian import hamiltonian_path, hamiltonian_stacking
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.partition import balanced_partition, slab_partition
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model
from fabkit.surface.quad import QuadSurface


@pytest.mark.parametrize("name", ["l-14", "donut-32", "mountain-34", "panel-81", "table-154"])
@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_every_small_model_stacks_into_one_verified_tree(name, k):
    s = model(name)
    st = solve_tree_stacking(s, k, seed=0, time_limit=30)
    assert verify_stacking(st) == []
    m = compute_metrics(st)
    assert m["piles"] == k
    assert m["max_height"] <= -(-s.n_faces // k) + 1
    if k > 1:  # a tree beats the chain
        base = compute_metrics(hamiltonian_stacking(s))
        assert m["position_error"] < base["position_error"]


@pytest.mark.slow  # three solves of table-1964: about 18 s
def test_same_seed_same_bytes_other_seed_still_valid():
    s = model("table-154")
    a = dumps_stacking(solve_tree_stacking(s, 3, seed=4))
    b = dumps_stacking(solve_tree_stacking(s, 3, seed=4))
    assert a == b
    assert verify_stacking(solve_tree_stacking(s, 3, seed=5)) == []


def test_hamiltonian_path_and_baseline():
    s = model("fish-852")
    g = dual_graph(s)
    path = hamiltonian_path(g, seed=1)
    assert sorted(path) == list(range(s.n_faces))
    assert all(g.has_edge(a, b) for a, b in zip(path, path[1:], strict=False))
    st = hamiltonian_stacking(s, g)
    m = compute_metrics(st)
    assert m["piles"] == 1 and m["avg_chain_norm"] == 1.0 and verify_stacking(st) == []


def plus_panel() -> QuadSurface:
    """Five flat faces in a plus: the dual graph is a star with four leaves (no path)."""
    cells = [(1, 1), (0, 1), (2, 1), (1, 0), (1, 2)]
    return QuadSurface("plus-5", *flat_quads(cells))


def test_no_hamiltonian_path_is_said_clearly():
    with pytest.raises(SolverFailed, match="plus-5: no Hamiltonian path found"):
        hamiltonian_stacking(plus_panel(), time_limit=1)


def test_piles_out_of_range_are_refused():
    s = model("l-14")
    for k in (0, -1, 15):
        with pytest.raises(InputError, match="--piles"):
            solve_tree_stacking(s, k)


def test_partitions_are_balanced_with_hamiltonian_parts():
    s = model("table-1964")
    g = dual_graph(s)
    for part in (balanced_partition(g, 5, seed=0), slab_partition(g, s.centers(), 4)):
        sizes = [len(a) for a in part.arcs]
        assert max(sizes) - min(sizes) <= 1 and sum(sizes) == s.n_faces
        for arc in part.arcs:
            assert all(g.has_edge(a, b) for a, b in zip(arc, arc[1:], strict=False))


def test_accordion_heights_and_grid():
    s = model("tower-462")
    g = dual_graph(s)
    path = hamiltonian_path(g, seed=0)
    poses = accordion_poses(g, path, 4, (2, 2))
    assert poses is not None
    cells = {(p.x, p.y) for p in poses}
    assert len(cells) == 4 and all(0 <= x < 2 and 0 <= y < 2 for x, y in cells)


def test_guarantee_check_answers_both_ways():
    yes = check_guarantee(model("mountain-34"), 2)
    assert yes.guaranteed and yes.bridges == 1
    no = check_guarantee(plus_panel(), 2)  # no part of a star has a Hamiltonian cycle or path
    assert not no.guaranteed and no.reason


def test_cli_check_exit_codes(capsys):
    assert main(["stack", "mountain-34", "--piles", "2", "--check"]) == 0
    assert "GUARANTEED" in capsys.readouterr().out


@pytest.fixture
def inputs(tmp_path):
    """A ring with a hole (voxel text), an open terrain (quad OBJ), a voxelized torus (STL)."""
    ring = tmp_path / "ring.txt"
    ring.write_text("".join(f"{x} {y} 0\n" for x in range(4) for y in range(4)
                            if not (x in (1, 2) and y in (1, 2))))
    heights = [[1, 2, 2, 1], [1, 3, 2, 1], [1, 1, 2, 2]]
    verts, faces, index = [], [], {}

    def vid(p):
        if p not in index:
            index[p] = len(verts) + 1
            verts.append(p)
        return index[p]

    for y, row in enumerate(heights):  # tops and the vertical walls between columns
        for x, h in enumerate(row):
            faces.append([vid((x, y, h)), vid((x + 1, y, h)), vid((x + 1, y + 1, h)),
                          vid((x, y + 1, h))])
            if x + 1 < len(row) and row[x + 1] != h:
                lo, hi = sorted((h, row[x + 1]))
                for z in range(lo, hi):
                    q = [vid((x + 1, y, z)), vid((x + 1, y + 1, z)), vid((x + 1, y + 1, z + 1)),
                         vid((x + 1, y, z + 1))]
                    faces.append(q if row[x + 1] > h else q[::-1])
            if y + 1 < len(heights) and heights[y + 1][x] != h:
                lo, hi = sorted((h, heights[y + 1][x]))
                for z in range(lo, hi):
                    q = [vid((x, y + 1, z)), vid((x, y + 1, z + 1)), vid((x + 1, y + 1, z + 1)),
                         vid((x + 1, y + 1, z))]
                    faces.append(q if heights[y + 1][x] > h else q[::-1])
    terrain = tmp_path / "terrain.obj"
    terrain.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in verts)
                       + "".join("f " + " ".join(map(str, f)) + "\n" for f in faces))
    torus = tmp_path / "torus.stl"
    trimesh.creation.torus(major_radius=10, minor_radius=4).export(torus)
    return {"ring": ring, "terrain": terrain, "torus": torus}


@pytest.mark.parametrize("which", ["ring", "terrain",
                                   pytest.param("torus", marks=pytest.mark.slow)])
def test_cli_stack_then_verify_on_inputs_made_here(inputs, which, tmp_path, capsys):
    out = tmp_path / f"out-{which}"
    assert main(["stack", str(inputs[which]), "--piles", "2", "--inexact", "--out", str(out),
                 "--no-report", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["verify", str(out / "stacking.json"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["broken"] == [] and data["metrics"]["piles"] == 2
    run = json.loads((out / "run.json").read_text())
    assert run["metrics"]["piles"] == 2 and run["baseline"]["piles"] == 1


def test_cli_every_built_in_model_one_pile(tmp_path, capsys):
    for name in ("l-14", "donut-32", "mountain-34", "panel-81", "table-154", "tower-462",
                 "fish-852", "table-1964"):
        out = tmp_path / name
        assert main(["stack", name, "--piles", "1", "--inexact", "--out", str(out), "--no-report",
                     "--quiet"]) == 0, name
        assert main(["verify", str(out / "stacking.json"), "--quiet"]) == 0, name
    capsys.readouterr()


def test_thin_graph_is_the_dual_graph_with_every_edge_flat():
    from fabkit.stacking.ladder import thin_graph as _thin_graph

    g = dual_graph(model("mountain-34"))
    before = sorted(d["dihedral"] for _, _, d in g.edges(data=True))
    thin = _thin_graph(g)
    assert sorted(thin.edges) == sorted(g.edges)
    assert all(d["dihedral"] == 0 for _, _, d in thin.edges(data=True))
    assert sorted(d["dihedral"] for _, _, d in g.edges(data=True)) == before  # a copy
    assert any(before)  # the model has corners, so the copy really differs


def test_the_thin_ladder_joins_a_model_with_corners_in_one_verified_tree():
    """mountain-34 (90-degree corners between most facets): the thin ladder searched on the
    flattened graph gives a stacked state of the real model, and its tree (from the real
    graph's usable hinges) is one verified tree."""
    log: list = []
    st = solve_tree_stacking(model("mountain-34"), 3, seed=0, exact=False, attempts_log=log)
    assert verify_stacking(st) == []
    assert any(a.method == "thin-ladder" and a.connected for a in log)


@pytest.mark.slow
def test_issue_12_2_chain_target_on_fish_852():
    """fish-852 at k = 5 (thin panels): avg_chain_norm at most 0.0235 and position_error at
    most half of the one-pile baseline's (issue 12.2)."""
    s = model("fish-852")
    st = solve_tree_stacking(s, 5, seed=0, exact=False)
    m = compute_metrics(st)
    base = compute_metrics(hamiltonian_stacking(s))
    assert verify_stacking(st) == []
    assert m["avg_chain_norm"] <= 0.0235
    assert m["position_error"] <= base["position_error"] / 2


def test_a_round_stops_its_thin_ladder_runs_after_enough_joined():
    """The thin ladder's budget is per joined run: on mountain-34 k=3 (34 panels: up to
    2 * LADDER_STARTS runs a round) the round stops after THIN_LADDER_JOINS joined runs."""
    from fabkit.stacking.solver import LADDER_STARTS, THIN_LADDER_JOINS, THIN_LADDER_WORK

    assert THIN_LADDER_WORK // 34 >= 2 * LADDER_STARTS > THIN_LADDER_JOINS
    log: list = []
    solve_tree_stacking(model("mountain-34"), 3, seed=0, rounds=1, attempts_log=log)
    thin = [a for a in log if a.method == "thin-ladder"]
    assert len(thin) == THIN_LADDER_JOINS and all(a.connected for a in thin)


def test_rerooting_adds_the_tree_hung_from_a_better_root():
    """A one-pile chain hung from an end: _rerooted adds the same hinges hung from a root of
    lower quality figure (position error), keeps the original entry, and adds nothing for
    a tree already hung from its best root."""
    from fabkit.stacking.solver import _quality, _rerooted
    from fabkit.tree import Tree

    s = model("table-154")
    g = dual_graph(s)
    path = hamiltonian_path(g, seed=0)
    n = s.n_faces
    chain = Tree.from_edges(n, list(zip(path, path[1:], strict=False)), path[0])
    ranked = [(_quality(s, chain), 0, None, chain)]
    out = _rerooted(s, g, ranked)
    assert out[0] == ranked[0] and len(out) == 2
    q, order, _, tree = out[1]
    assert order == 1 and q < ranked[0][0] and tree.root != path[0]
    assert sorted(map(sorted, tree.edges())) == sorted(map(sorted, chain.edges()))
    again = _rerooted(s, g, [(q, 0, None, tree)])
    assert len(again) == 1


def test_the_baseline_reuses_the_solvers_first_path():
    """The solver's first round searches the global Hamiltonian path with the run's seed: it
    hands that path on (``hamiltonian``), and it is the one the baseline would search for, so
    ``fabkit stack``'s baseline is the same with or without a second search. An exact run
    searches no global path and hands on none (its baseline searches)."""
    from fabkit import pipeline

    s = model("table-154")
    g = dual_graph(s)
    known: list = []
    solve_tree_stacking(s, 4, graph=g, seed=3, hamiltonian=known)
    assert len(known) == 1 and known[0] == hamiltonian_path(g, seed=3)
    searched = compute_metrics(hamiltonian_stacking(s, g, seed=3))
    assert compute_metrics(hamiltonian_stacking(s, g, seed=3, path=known[0])) == searched
    assert pipeline.stack(s, 4, seed=3, exact=False, workers=1).baseline == searched
    exact: list = []
    solve_tree_stacking(s, 4, graph=g, seed=3, exact=True, hamiltonian=exact)
    assert exact == []
    # a different path gives another baseline: the reuse is not a no-op
    other = hamiltonian_path(g, seed=4)
    assert other != known[0]
    assert compute_metrics(hamiltonian_stacking(s, g, seed=3, path=other)) != searched


def test_a_round_in_two_halves_keeps_the_variants_order():
    """A thin round runs as two tasks (its slab variants, the rest) and is merged back in the
    order of one whole round: accordion, slab, arc, lockstep, thin ladder; so the ranking's
    ties, and the stacking, do not change with the split."""
    log: list = []
    solve_tree_stacking(model("mountain-34"), 2, seed=0, attempts_log=log)
    order = ["accordion", "slab", "arc", "lockstep", "thin-ladder"]
    seeds = list(dict.fromkeys(a.seed for a in log))
    assert len(seeds) >= 2
    for s in seeds:
        kinds = [order.index(a.method.split("+")[0]) for a in log if a.seed == s]
        assert kinds == sorted(kinds) and {1, 4} <= set(kinds), [a.method for a in log]
