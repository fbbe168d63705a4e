"""Room for thick hinges as a solver constraint (fabkit.stacking.clearance): exact stackings
the solver returns stack and fold clean; a tree with two hinges in one slot fails the stacked
check (the negative)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fabkit.checks.solids import check_folded, check_stacked
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, folds_from_poses, poses_of
from fabkit.stacking.clearance import conflicts, exact_face, hinge_slot
from fabkit.stacking.exactness import exact_hinges, exactness
from fabkit.stacking.model import Hinge
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_stacking
from fabkit.surface.models import model
from fabkit.tree import Tree


def _edges(st):
    return [(h.parent, h.child) for h in st.hinges]


# each of these returned an exact stacking whose stacked check failed before the constraint
# (two side folds from one cell across one boundary meeting in one gap)
@pytest.mark.parametrize("name,k", [("l-14", 4), ("donut-32", 4), ("mountain-34", 5),
                                    pytest.param("mountain-34", 6, marks=pytest.mark.slow)])
def test_exact_stackings_stack_and_fold_clean(name, k):
    s = model(name)
    g = dual_graph(s)
    st = solve_tree_stacking(s, k, graph=g, seed=0, exact=True)
    assert exactness(st, g).exact and verify_stacking(st) == []
    assert conflicts(g, poses_of(st.stacked), _edges(st)) == []
    asm = build_assembly(st, load_template("fdm-pla", []))
    assert check_stacked(asm).status == "ok"
    assert check_folded(asm).status == "ok"


def _with_conflict(st, g):
    """The solver's stacking with one tree hinge swapped for another exact usable hinge so
    that two hinges share a slot (the tree stays exact and valid), or None."""
    from fabkit.stacking.hinges import usable_hinges

    poses = poses_of(st.stacked)
    n = st.n
    r = next(r for r in (0, 1)
             if all(min(poses[p].z, poses[c].z) % 2 == r for p, c in _edges(st)
                    if poses[p].z != poses[c].z and g.edges[p, c]["dihedral"] != 0))
    tree_set = {(min(e), max(e)) for e in _edges(st)}
    # side folds keep the tree exact whatever their level; H_exact(r) leaves out the hanging
    # ones (the side-fold rule), which are the ones that can share a slot with another hinge
    usable = usable_hinges(g, poses)
    swaps = sorted(set(exact_hinges(g, poses, usable, r))
                   | {(u, w) for u, w in usable if poses[u].z == poses[w].z})
    for u, w in swaps:
        if (u, w) in tree_set:
            continue
        for drop in sorted(tree_set):
            edges = sorted(tree_set - {drop} | {(u, w)})
            try:
                tree = Tree.from_edges(n, edges, st.root)
            except ValueError:  # the swap broke the tree
                continue
            directed = tree.edges()
            if conflicts(g, poses, directed):
                folds = folds_from_poses(poses, directed)
                hinges = tuple(Hinge(p, c, f) for (p, c), f in zip(directed, folds, strict=True))
                return replace(st, hinges=hinges)
    return None


def test_two_hinges_in_one_slot_fail_the_stacked_check():
    s = model("mountain-34")
    g = dual_graph(s)
    st = solve_tree_stacking(s, 5, graph=g, seed=0, exact=True)
    bad = _with_conflict(st, g)
    assert bad is not None
    assert verify_stacking(bad) == [] and exactness(bad, g).exact  # valid and exact ...
    assert exactness(bad, g).hanging  # ... with a side fold that breaks the side-fold rule
    pairs = conflicts(g, poses_of(bad.stacked), _edges(bad))
    assert pairs
    result = check_stacked(build_assembly(bad, load_template("fdm-pla", [])))
    assert result.status == "failed"  # ... but the two hinges collide in the print
    (p1, c1), (p2, c2) = pairs[0]
    named = " ".join(str(w) for w in result.worst)
    assert any(f"-{a:04d}" in named for a in (p1, c1, p2, c2))


def test_hinge_slot_rule():
    up = Pose(0, 0, 2, 0, 1)
    # a 180-degree fold takes the gap it crosses, on the parent's side
    assert hinge_slot(up, Pose(0, 0, 3, 1, -1), 0, 90.0, "front")[3] == 2
    assert hinge_slot(up, Pose(0, 0, 1, 1, -1), 0, 0.0, "front")[3] == 1
    # a flat side fold: the gap above (its axis on the face that is up)
    right = Pose(1, 0, 2, 0, 1)
    assert hinge_slot(up, right, 1, 0.0, "back") == (0, 0, up.side_direction(1), 2)
    # a 90-degree side fold: on the axis face -- above when that face is up, else below
    assert hinge_slot(up, right, 1, 90.0, "front")[3] == 2
    assert hinge_slot(up, right, 1, 90.0, "back")[3] == 1
    # the slot belongs to the parent's cell: the same hinge from the other side is elsewhere
    assert hinge_slot(right, up, 3, 0.0, "front")[:2] == (1, 0)
    # faces: sigma = f (-1)^z; parity-r gaps are valleys iff sigma (-1)^r = +1
    assert exact_face([Pose(0, 0, 0, 0, 1)], 0) == "front"
    assert exact_face([Pose(0, 0, 0, 0, 1)], 1) == "back"
    assert exact_face([Pose(0, 0, 1, 0, 1)], 0) == "back"


def test_two_hinges_on_one_shared_edge_line_fail_the_folded_check():
    """Two voxels meeting only along an edge: the hinges of both sheets turn about one line
    in the 3D state. The solver's tree keeps them on different halves (the folded slots of
    clearance.folded_slot_function); the clear tree of the same poses grown without them puts
    two on one half, conflicts() names them, and their knuckles overlap in the folded check."""
    from helpers import edge_contact_stacking

    from fabkit.stacking.clearance import clear_tree, folded_slot_function, slot_function
    from fabkit.stacking.hinges import usable_hinges
    from fabkit.tree import tree_centre

    st = edge_contact_stacking()
    g = dual_graph(st.surface)
    poses = poses_of(st.stacked)
    assert conflicts(g, poses, _edges(st)) == []
    assert check_folded(build_assembly(st, load_template("fdm-pla"))).status == "ok"
    folded = folded_slot_function(g, poses)
    usable = usable_hinges(g, poses)
    bad = None
    for r in (0, 1):
        hinges = exact_hinges(g, poses, usable, r)
        slot = slot_function(g, poses, exact_face(poses, r))
        start = tree_centre(st.n, hinges) if len(hinges) == st.n - 1 else 0
        tree = clear_tree(st.n, hinges, start, slot)
        if tree is not None and conflicts(g, poses, tree.edges()):
            bad = tree
            break
    assert bad is not None
    pairs = conflicts(g, poses, bad.edges())
    assert all(folded(*a) is not None and folded(*a) == folded(*b) for a, b in pairs)
    directed = bad.edges()
    hinges = tuple(Hinge(p, c, f) for (p, c), f in
                   zip(directed, folds_from_poses(poses, directed), strict=True))
    worse = replace(st, hinges=hinges, root=bad.root)
    assert verify_stacking(worse) == [] and exactness(worse, g).exact
    result = check_folded(build_assembly(worse, load_template("fdm-pla")))
    assert result.status == "failed"
    named = " ".join(result.worst)
    assert all(f"panel-{q:04d}" in named for a, _ in pairs for q in a)


def test_folded_slots_only_on_shared_edge_lines():
    """Only model edges another edge shares get a folded slot; a model without edge contacts
    has none (its trees are unchanged)."""
    from fabkit.stacking.clearance import folded_slot_function

    s = model("mountain-34")
    g = dual_graph(s)
    assert not any("ends" in d for *_, d in g.edges(data=True))
    poses = [Pose(0, 0, 0, 0, 1)] * s.n_faces
    assert all(folded_slot_function(g, poses)(u, v) is None for u, v in g.edges)


def test_solver_and_doubled_piles_grow_one_clear_exact_tree():
    """The solver's exact tree and doubling.has_exact_tree both come from
    clearance.clear_exact_tree, folded slots included. The edge-contact ring's state, lifted
    one level (every z + 1, so its exact gap parity becomes the doubled piles' r = 1): the
    clear tree of H_exact(1) grown with the stacked slots alone puts two hinges in one folded
    slot, so a check without the folded rule refuses the state; with it, both the solver and
    has_exact_tree find the same clear tree."""
    from helpers import edge_contact_stacking

    from fabkit.stacking.clearance import clear_exact_tree, clear_tree, slot_function
    from fabkit.stacking.doubling import has_exact_tree
    from fabkit.stacking.hinges import usable_hinges
    from fabkit.stacking.solver import _tree_of
    from fabkit.tree import tree_centre

    st = edge_contact_stacking()
    g = dual_graph(st.surface)
    up = [replace(p, z=p.z + 1) for p in poses_of(st.stacked)]
    hinges = exact_hinges(g, up, usable_hinges(g, up), 1)
    assert len(hinges) >= st.n - 1
    # the case: the stacked slots alone give a tree with a folded conflict
    plain = clear_tree(st.n, hinges, tree_centre(st.n, hinges) if len(hinges) == st.n - 1
                       else 0, slot_function(g, up, exact_face(up, 1)))
    assert plain is not None and conflicts(g, up, plain.edges())
    tree = clear_exact_tree(g, up, hinges, 1)
    assert tree is not None and conflicts(g, up, tree.edges()) == []
    assert has_exact_tree(g, up)
    found = _tree_of(g, up, exact=True)
    assert found is not None and found[1].edges() == tree.edges()
