"""verify_dict: valid stackings built by hand pass; every tampered rule is caught."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.exchange.stacking_json import (
    FORMAT,
    dumps_stacking,
    stacking_from_dict,
    stacking_to_dict,
)
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, pose_from_square, stack_tree, stacked_corners
from fabkit.stacking.hamiltonian import hamiltonian_path
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.model import FOLDS, Hinge, Stacking
from fabkit.stacking.verify import Violation, verify_dict, verify_stacking
from fabkit.surface import QuadSurface, surface_from_voxels, validate
from fabkit.tree import Tree

# ---------------------------------------------------------------- valid stackings, no solver


def l_surface() -> QuadSurface:
    """Three voxels in an L: 14 faces."""
    return surface_from_voxels(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]]), "L3")


def grid_surface(w: int, h: int) -> QuadSurface:
    """Open flat w x h grid in the xy plane, front up (+z); face id = y * w + x."""
    verts = [(x, y, 0) for y in range(h + 1) for x in range(w + 1)]
    idx = {v[:2]: i for i, v in enumerate(verts)}
    faces = [[idx[(x, y)], idx[(x + 1, y)], idx[(x + 1, y + 1)], idx[(x, y + 1)]]
             for y in range(h) for x in range(w)]
    return QuadSurface(f"grid{w}x{h}", np.array(verts), np.array(faces))


ROOT_POSE = Pose(0, 0, 0, 0, 1)


def make_stacking(surface, root, hinges, root_pose=ROOT_POSE) -> Stacking:
    tree = Tree.from_hinges(surface.n_faces, root, hinges)
    poses = stack_tree(dual_graph(surface), tree, root_pose)
    return Stacking(surface, root, tuple(Hinge(*h) for h in hinges), stacked_corners(poses))


def chain_stacking(surface=None) -> Stacking:
    """One pile: a Hamiltonian path, each next panel one level up (valley from front-up)."""
    surface = surface or l_surface()
    path = hamiltonian_path(dual_graph(surface))
    hinges = [(path[i], path[i + 1], "valley" if i % 2 == 0 else "mountain")
              for i in range(len(path) - 1)]
    return make_stacking(surface, path[0], hinges)


STAR_EDGES = [(4, 1), (4, 3), (4, 5), (4, 7), (1, 0), (1, 2), (7, 6), (7, 8)]


def net_stacking() -> Stacking:
    """The 3 x 3 grid laid flat (all side folds) as a tree from the centre panel 4."""
    return make_stacking(grid_surface(3, 3), 4, [(p, c, "side") for p, c in STAR_EDGES],
                         Pose(1, 1, 0, 0, 1))


def two_pile_stacking() -> Stacking:
    """2 x 2 grid: panel 0 with 2 valley-stacked on it, side fold to 1 with 3 stacked on it."""
    return make_stacking(grid_surface(2, 2), 0,
                         [(0, 1, "side"), (0, 2, "valley"), (1, 3, "valley")])


def rules(vs: list[Violation]) -> set[str]:
    return {v.rule for v in vs}


@pytest.fixture(params=["chain", "net", "two"])
def valid(request) -> Stacking:
    return {"chain": chain_stacking, "net": net_stacking, "two": two_pile_stacking}[
        request.param]()


# ---------------------------------------------------------------- valid files pass


def test_valid_stackings_pass(valid):
    assert verify_stacking(valid) == []
    assert verify_dict(json.loads(dumps_stacking(valid))) == []


def test_valid_with_metrics_passes():
    st = chain_stacking()
    st = Stacking(st.surface, st.root, st.hinges, st.stacked, compute_metrics(st))
    assert verify_dict(json.loads(dumps_stacking(st))) == []


def test_chain_is_one_pile_of_levels():
    st = chain_stacking()
    assert len({tuple(c) for c in st.cells().tolist()}) == 1
    assert sorted(st.levels().tolist()) == list(range(14))


# ---------------------------------------------------------------- one tamper per rule


def tampered(st: Stacking | None = None) -> dict:
    return copy.deepcopy(stacking_to_dict(st or chain_stacking()))


def hinge_index(d, child):
    return next(i for i, h in enumerate(d["hinges"]) if h["child"] == child)


def test_bad_format_tag():
    d = tampered()
    d["format"] = "fabkit.stacking/2"
    assert "format" in rules(verify_dict(d))
    del d["format"]
    assert "format" in rules(verify_dict(d))
    assert rules(verify_dict([1, 2])) == {"format"}


def test_missing_field():
    d = tampered()
    del d["stacked"]
    vs = verify_dict(d)
    assert "fields" in rules(vs) and any("'stacked'" in v.message for v in vs)


def test_rule1_moved_vertex():
    d = tampered()
    d["stacked"][5][2][0] += 1
    vs = verify_dict(d)
    assert "rule 1" in rules(vs)
    assert any(v.rule == "rule 1" and "panel 5" in v.message for v in vs)


def test_rule1_not_horizontal_and_not_cyclic():
    d = tampered()
    d["stacked"][3][1][2] += 1
    assert "rule 1" in rules(verify_dict(d))
    d = tampered()
    sq = d["stacked"][3]
    sq[1], sq[2] = sq[2], sq[1]  # same corners, not in cyclic order
    assert "rule 1" in rules(verify_dict(d))


def test_rule1_non_integer():
    d = tampered()
    d["stacked"][2][0][0] = 0.5
    assert "stacked" in rules(verify_dict(d))


def test_rule2_two_panels_on_one_place():
    st = chain_stacking()
    d = tampered(st)
    a, b = st.hinges[-1].child, st.hinges[0].parent
    d["stacked"][a] = copy.deepcopy(d["stacked"][b])
    vs = verify_dict(d)
    assert any(v.rule == "rule 2" and str(a) in v.message and str(b) in v.message for v in vs)


def test_rule3_dropped_hinge():
    d = tampered()
    child = d["hinges"].pop(4)["child"]
    vs = verify_dict(d)
    assert {"hinges", "rule 3"} <= rules(vs)
    assert any(v.rule == "rule 3" and str(child) in v.message for v in vs)


def test_rule3_duplicated_hinge():
    d = tampered()
    d["hinges"].append(dict(d["hinges"][3]))
    vs = verify_dict(d)
    assert "hinges" in rules(vs)
    assert any("exactly once" in v.message for v in vs)


def test_rule3_cycle():
    st = chain_stacking()
    d = tampered(st)
    # path p0 -> p1 -> p2 -> p3: make p3 the parent of p2 (p2 -> p3 stays): a 2-cycle.
    h1, h2 = st.hinges[1], st.hinges[2]
    d["hinges"][1]["parent"] = h2.child
    assert h1.child == h2.parent
    vs = verify_dict(d)
    assert "rule 3" in rules(vs)
    assert "hinges" not in rules(vs)  # counts and children are all still right


def test_hinges_wrong_fold_name():
    d = tampered()
    d["hinges"][2]["fold"] = "Valley"
    vs = verify_dict(d)
    assert any(v.rule == "hinges" and "'Valley'" in v.message for v in vs)


def test_hinges_not_adjacent():
    st = net_stacking()
    d = tampered(st)
    d["hinges"][hinge_index(d, 0)]["parent"] = 8  # panels 8 and 0 share no edge
    vs = verify_dict(d)
    assert any(v.rule == "hinges" and "share no mesh edge" in v.message for v in vs)


def test_root_out_of_range():
    d = tampered()
    d["root"] = 14
    assert "root" in rules(verify_dict(d))
    d["root"] = True
    assert "root" in rules(verify_dict(d))


def test_rule5_valley_mountain_swapped():
    d = tampered()
    for h in d["hinges"][:1]:
        h["fold"] = "mountain" if h["fold"] == "valley" else "valley"
    vs = verify_dict(d)
    assert rules(vs) == {"rule 5"}
    assert "hinge 0" in vs[0].message


def test_rule5_valley_on_back_side():
    """A valley from a face-down parent must put the child one level *below* it."""
    d = tampered()
    h = d["hinges"][1]  # parent faces down (second panel of the pile)
    assert h["fold"] == "mountain"
    h["fold"] = "valley"
    assert rules(verify_dict(d)) == {"rule 5"}


def test_rule5_side_fold_across_non_neighbouring_cells():
    st = net_stacking()
    d = tampered(st)
    # panel 3 hangs off the centre 4 by a side fold; move it two cells away (still a square).
    for p in d["stacked"][3]:
        p[0] -= 1
    vs = verify_dict(d)
    assert any(v.rule == "rule 5" and "(parent 4, child 3)" in v.message for v in vs)


def test_rule5_side_fold_with_flipped_facing():
    st = net_stacking()
    d = tampered(st)
    sq = d["stacked"][3]  # mirror the leaf in its own cell: same corners, opposite facing
    d["stacked"][3] = [sq[1], sq[0], sq[3], sq[2]]
    assert "rule 5" in rules(verify_dict(d))


def test_rule4_shared_edge_misaligned():
    st = chain_stacking()
    d = tampered(st)
    leaf = st.hinges[-1].child
    sq = d["stacked"][leaf]
    d["stacked"][leaf] = sq[1:] + sq[:1]  # quarter turn in place: same cell, level, facing
    vs = verify_dict(d)
    assert rules(vs) == {"rule 4"}
    assert f"child {leaf}" in vs[0].message


def test_model_non_unit_face():
    d = tampered()
    d["model"]["vertices"][0][0] -= 1
    vs = verify_dict(d)
    assert any(v.rule == "model" and "unit square" in v.message for v in vs)


def test_model_non_integer_vertex():
    d = tampered()
    d["model"]["vertices"][0][0] += 0.5
    assert "model" in rules(verify_dict(d))


def test_model_edge_direction():
    d = tampered(net_stacking())
    d["model"]["faces"][0] = d["model"]["faces"][0][::-1]  # flip one face of the open grid
    vs = verify_dict(d)
    assert any(v.rule == "model" and "same direction" in v.message for v in vs)


def test_model_edge_on_three_faces():
    d = tampered(net_stacking())
    d["model"]["faces"].append(list(d["model"]["faces"][0]))
    d["stacked"].append([[5, 5, 0], [6, 5, 0], [6, 6, 0], [5, 6, 0]])
    d["hinges"].append({"parent": 1, "child": 9, "fold": "side"})
    vs = verify_dict(d)
    assert any(v.rule == "model" and "one or two faces" in v.message for v in vs)


def test_metrics_checked_and_seconds_rejected():
    st = chain_stacking()
    d = stacking_to_dict(Stacking(st.surface, st.root, st.hinges, st.stacked,
                                  compute_metrics(st)))
    d["metrics"]["piles"] = 2
    vs = verify_dict(d)
    assert rules(vs) == {"metrics"} and "piles" in vs[0].message
    d["metrics"]["piles"] = 1
    d["metrics"]["seconds"] = 1.5
    assert rules(verify_dict(d)) == {"metrics"}


def test_many_violations_are_capped():
    d = tampered()
    for sq in d["stacked"]:
        sq[0][0] += 7
    vs = [v for v in verify_dict(d) if v.rule == "rule 1"]
    assert len(vs) == 11 and "4 more" in vs[-1].message


def test_garbage_does_not_crash():
    for d in ({}, {"format": FORMAT}, {"format": FORMAT, "model": 3, "root": "a",
                                        "hinges": {}, "stacked": None},
              {"format": FORMAT, "model": {"name": 1, "vertices": [[0, 0]], "faces": [[0]]},
               "root": 0, "hinges": [None], "stacked": [[1]]}):
        assert verify_dict(d), d


# ---------------------------------------------------------------- property: random tampering


def oracle_valid(d) -> bool:
    """Independent check by forward kinematics: re-stack the tree from the root's square and
    compare with the file (rules 1, 3, 4, 5 at once), plus the surface and rule 2."""
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        return False
    try:
        st = stacking_from_dict(d, "tampered")
        validate(st.surface)
    except InputError:
        return False
    n = st.n
    if sorted(h.child for h in st.hinges) != [i for i in range(n) if i != st.root]:
        return False
    if any(h.fold not in FOLDS for h in st.hinges):
        return False
    pose = pose_from_square(st.stacked[st.root])
    if pose is None:
        return False
    try:
        poses = stack_tree(dual_graph(st.surface), st.tree, pose)
    except ValueError:
        return False
    if not np.array_equal(stacked_corners(poses), st.stacked):
        return False
    return len({(p.x, p.y, p.z) for p in poses}) == n


def leaf_paths(d, prefix=()):
    if isinstance(d, dict):
        for k in d:
            if prefix == () and k == "metrics":
                continue
            yield from leaf_paths(d[k], prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from leaf_paths(v, prefix + (i,))
    yield prefix


BASES = {"chain": stacking_to_dict(chain_stacking()), "net": stacking_to_dict(net_stacking()),
         "two": stacking_to_dict(two_pile_stacking())}
PATHS = {k: [p for p in leaf_paths(v) if p] for k, v in BASES.items()}


def _get(d, path):
    for k in path:
        d = d[k]
    return d


values = hs.one_of(
    hs.integers(-3, 20), hs.sampled_from(["valley", "mountain", "side", "x", FORMAT]),
    hs.floats(allow_nan=True, allow_infinity=True), hs.booleans(), hs.none(),
    hs.lists(hs.integers(-1, 3), max_size=4), hs.dictionaries(hs.text(max_size=2),
                                                              hs.integers(), max_size=2))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=hs.data())
def test_random_single_tamper(data):
    base = data.draw(hs.sampled_from(sorted(BASES)))
    d = copy.deepcopy(BASES[base])
    if data.draw(hs.booleans()):
        # Move one whole stacked square: a symmetry of its corner order and/or a unit shift.
        i = data.draw(hs.integers(0, len(d["stacked"]) - 1))
        sq = d["stacked"][i]
        k = data.draw(hs.integers(0, 3))
        sq = sq[k:] + sq[:k]
        if data.draw(hs.booleans()):
            sq = sq[::-1]
        dx, dy, dz = (data.draw(hs.integers(-1, 1)) for _ in range(3))
        d["stacked"][i] = [[x + dx, y + dy, z + dz] for x, y, z in sq]
        vs = verify_dict(d)
        assert (vs == []) == oracle_valid(d) == (d == BASES[base]), (i, k, dx, dy, dz, vs[:3])
        return
    path = data.draw(hs.sampled_from(PATHS[base]))
    holder, key = _get(d, path[:-1]), path[-1]
    old = holder[key]
    kind = data.draw(hs.sampled_from(["replace", "nudge", "delete", "duplicate"]))
    if kind == "nudge" and isinstance(old, int) and not isinstance(old, bool):
        holder[key] = old + data.draw(hs.sampled_from([-2, -1, 1, 2]))
    elif kind == "delete":
        del holder[key]
    elif kind == "duplicate" and isinstance(holder, list):
        holder.insert(key, copy.deepcopy(old))
    else:
        holder[key] = data.draw(values)
    vs = verify_dict(d)
    valid = oracle_valid(d)
    assert (vs == []) == valid, (path, kind, vs[:3])
    if valid and path[0] != "hinges":
        # The only tampers that can keep a file valid here are the free ones: the model's name,
        # a whole-number float for an int, a vertex that no face uses. All others are caught.
        # (A hinge re-hung on another neighbour whose fold also fits is a valid other tree --
        # on the flat 'net' a side fold's parent can move -- so there the oracle alone judges.)
        assert normalised(d) == normalised(BASES[base]), (path, kind)


def test_a_net_hinge_moved_to_another_flat_neighbour_is_another_valid_tree():
    """Found by test_random_single_tamper: in the flat net, panel 8 hung on 5 instead of 7 is
    still one tree of side folds keeping every rule, and both verify and the oracle say so."""
    d = copy.deepcopy(BASES["net"])
    h = next(h for h in d["hinges"] if h["child"] == 8)
    h["parent"] = 5
    assert verify_dict(d) == [] and oracle_valid(d)


def normalised(d: dict) -> dict:
    d = copy.deepcopy(d)
    used = sorted({i for f in d["model"]["faces"] for i in f})
    d["model"]["vertices"] = {i: d["model"]["vertices"][i] for i in used}
    d["model"]["name"] = ""
    return d


# ---------------------------------------------------------------- fabkit verify


def test_cli_verify_ok_and_failed(tmp_path, capsys):
    st = two_pile_stacking()
    good = tmp_path / "good.json"
    good.write_text(dumps_stacking(st))
    assert main(["verify", str(good)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "piles" in out and "position_error" in out
    d = tampered(st)
    d["hinges"][0]["fold"] = "valley"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    assert main(["verify", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out and "rule 5" in out
    assert main(["verify", str(bad), "--json"]) == 1
    res = json.loads(capsys.readouterr().out)
    assert res["ok"] is False and res["broken"] == ["rule 5"]


def test_cli_verify_unreadable(tmp_path, capsys):
    assert main(["verify", str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err
    assert "missing.json" in err and err.count("\n") == 1
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    assert main(["verify", str(junk)]) == 2
