"""Centred hinges (issue 11.3, stacking/centred.py): on small panels a hinge takes the middle
of its edge, so two hinges of facing piles on one cell boundary at one height meet. The
conflicts are found from the stacking alone, a tree is regrown around them where it can be,
and a build that finds none says what works."""

from __future__ import annotations

import pytest

import fabkit.pipeline as P
from fabkit.errors import InputError
from fabkit.graph import dual_graph
from fabkit.stacking.centred import boundary_slot, centred_clear, centred_conflicts
from fabkit.stacking.exactness import exactness
from fabkit.stacking.verify import verify_stacking


@pytest.fixture(scope="module")
def panel81():
    return P.stack(P.load("panel-81"), 4, workers=1)


def test_boundary_slot_is_the_same_from_both_sides():
    # cell (2, 3) looking +x (j = 1) and cell (3, 3) looking -x (j = 3): one boundary
    assert boundary_slot((2, 3, 1, 5)) == boundary_slot((3, 3, 3, 5))
    assert boundary_slot((2, 3, 1, 5)) != boundary_slot((2, 3, 1, 6))
    assert boundary_slot((2, 3, 0, 5)) == boundary_slot((2, 2, 2, 5))


def test_conflicts_are_found_and_regrown_away(panel81):
    r = panel81
    g = dual_graph(r.stacking.surface)
    stackings = [r.stacking, *r.alternatives]
    counts = [len(centred_conflicts(st, g)) for st in stackings]
    assert counts[0] >= 1 and 0 in counts
    clean = stackings[counts.index(0)]
    assert centred_clear(clean, g) is clean  # nothing to do
    for st in stackings:
        got = centred_clear(st, g)
        if got is None or got is st:
            continue
        assert not centred_conflicts(got, g)
        assert exactness(got, g).exact and not verify_stacking(got)
        assert (got.stacked == st.stacked).all()  # the same stacked state, another tree


@pytest.mark.slow
def test_a_conflict_is_a_stacked_failure_with_centred_hinges(panel81):
    """The conflict the rule finds is real: built at 15 mm sls-nylon (centred hinges), the
    solver's first panel-81 stacking fails the stacked check, and the build, which takes the
    first conflict-free one, passes it."""
    from fabkit.checks.solids import check_stacked
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template
    from fabkit.printers import edge_overrides

    over = edge_overrides("sls-nylon", [], 15)
    tpl = load_template("sls-nylon", over)
    assert tpl.centred
    r = panel81
    assert centred_conflicts(r.stacking)
    assert not check_stacked(build_assembly(r.stacking, tpl)).ok
    b = P.build(r, "sls-nylon", over)
    assert not centred_conflicts(b.stacking)
    assert check_stacked(b.assembly).ok


def test_no_room_anywhere_is_refused_with_what_works(panel81, monkeypatch):
    """When no stacking has room (here the solver's panel-81 ones made to have none), the
    build refuses (exit 2) naming the nearest pile count whose stackings have room -- asked
    of the solver and checked -- and the half-edge panel, which is not centred."""
    import fabkit.stacking.centred as C
    from fabkit.fabrication.template import load_template
    from fabkit.printers import centred_choice, edge_overrides, smallest_edge

    mine = {id(st) for st in [panel81.stacking, *panel81.alternatives]}
    real = C.centred_clear
    monkeypatch.setattr(C, "centred_clear",
                        lambda st, g=None: None if id(st) in mine else real(st, g))
    over = edge_overrides("sls-nylon", [], 15)
    tpl = load_template("sls-nylon", over)
    asked = []

    def restack(k):
        asked.append(k)
        r = P.stack(P.load("panel-81"), k, workers=1)
        return [r.stacking, *r.alternatives]

    with pytest.raises(InputError) as exc:
        centred_choice(panel81, tpl, over, restack)
    msg = str(exc.value)
    k = asked[-1]
    assert f"use --piles {k} (its stacking has room for them)" in msg
    assert any(real(st) is not None for st in restack(k))  # the advice holds
    half = smallest_edge("sls-nylon", [], 2, half=True)
    assert f"--panel {half:g} or more" in msg
    assert not load_template("sls-nylon", edge_overrides("sls-nylon", [], half)).centred
    with pytest.raises(InputError, match=r"; use --panel \d"):  # nothing else has room
        centred_choice(panel81, tpl, over, lambda k: [panel81.stacking])


@pytest.mark.slow
def test_table154_in_5_piles_at_15_mm_is_refused_with_6_piles():
    """The issue's case: no stacking of table-154 in 5 piles has room for centred hinges at
    15 mm sls-nylon; the refusal names 6 piles, whose stacking has."""
    from fabkit.fabrication.template import load_template
    from fabkit.printers import centred_choice, edge_overrides

    over = edge_overrides("sls-nylon", [], 15)
    tpl = load_template("sls-nylon", over)
    surface = P.load("table-154")
    r = P.stack(surface, 5, workers=1)

    def restack(k):
        got = P.stack(surface, k, workers=1)
        return [got.stacking, *got.alternatives]

    with pytest.raises(InputError, match=r"use --piles 6 \(its stacking has room"):
        centred_choice(r, tpl, over, restack)
    assert any(centred_clear(st) is not None for st in restack(6))
