"""Joining alternating cycles by exact window re-solves (fabkit.stacking.windows)."""

from __future__ import annotations

import pytest

from fabkit.graph import dual_graph
from fabkit.stacking.dominoes import (
    TwoFactor,
    alternating_cycles,
    domino_snakes,
    is_alternating_cycle,
)
from fabkit.stacking.walk import dual_tables
from fabkit.stacking.windows import cycles_of, join_cycles, resolve_window
from fabkit.surface.models import model
from fabkit.surface.subdivide import subdivide


def block_cycles(surface):
    """The dual graph of ``surface`` split 2 x 2 and one alternating 4-cycle per old panel
    (every block of four is its own cycle: the most cycles there can be)."""
    g = dual_graph(subdivide(surface, 2))
    n = g.number_of_nodes()
    mate, other = [-1] * n, [-1] * n
    for b in range(0, n, 4):  # block a b / d c in the order subdivide writes it
        a, bb, d, c = b, b + 1, b + 2, b + 3
        mate[a], mate[bb], mate[d], mate[c] = bb, a, c, d
        other[bb], other[c], other[d], other[a] = c, bb, a, d
    return g, mate, other


def test_blocks_are_alternating_cycles():
    g, mate, other = block_cycles(model("l-14"))
    _, members = cycles_of(mate, other)
    assert len(members) == 14 and all(len(c) == 4 for c in members)
    assert all(g.edges[v, mate[v]]["dihedral"] == 0 and g.has_edge(v, other[v])
               for v in range(len(mate)))


def test_join_cycles_makes_one_alternating_hamiltonian_cycle():
    g, mate, other = block_cycles(model("l-14"))
    t = dual_tables(g)
    joined = join_cycles(t.adj, t.flat, mate, other, seed=0)
    assert joined is not None
    _, members = cycles_of(*joined)
    assert len(members) == 1 and len(members[0]) == g.number_of_nodes()
    assert is_alternating_cycle(g, TwoFactor(*joined).tour())


def test_join_is_deterministic():
    g, mate, other = block_cycles(model("mountain-34"))
    t = dual_tables(g)
    assert join_cycles(t.adj, t.flat, mate, other, seed=3) == \
        join_cycles(t.adj, t.flat, mate, other, seed=3)


def test_a_window_inside_one_cycle_joins_nothing():
    # a window of one panel touches only its own block's cycle: the one circuit through it
    # and the rest of that block is the block again, and the 13 other cycles stay apart
    g, mate, other = block_cycles(model("l-14"))
    t = dual_tables(g)
    got = resolve_window(t.adj, [set(f) for f in t.flat], mate, other, [0])
    assert got is not None and len(cycles_of(*got)[1]) == 14


def test_disconnected_cycles_are_not_joined():
    # two separate models side by side: no window can join them
    g, mate, other = block_cycles(model("l-14"))
    n = len(mate)
    t = dual_tables(g)
    adj = [list(a) for a in t.adj] + [[u + n for u in a] for a in t.adj]
    flat = [list(f) for f in t.flat] + [[u + n for u in f] for f in t.flat]
    mate2 = list(mate) + [m + n for m in mate]
    other2 = list(other) + [o + n for o in other]
    assert join_cycles(adj, flat, mate2, other2, seed=0, rounds=60) is None


@pytest.mark.parametrize("name", ["l-14", "donut-32", "mountain-34"])
def test_alternating_cycles_of_subdivided_models(name):
    # models with odd facets have no dominoes; split 2 x 2 every facet is even, and the local
    # moves plus the window re-solves reach one alternating Hamiltonian cycle
    assert alternating_cycles(dual_graph(model(name)), 0) is None
    g = dual_graph(subdivide(model(name), 2))
    t = dual_tables(g)
    for seed in range(4):
        tf = alternating_cycles(g, seed)
        joined = join_cycles(t.adj, t.flat, tf.mate, tf.other, seed)
        assert joined is not None
        assert is_alternating_cycle(g, TwoFactor(*joined).tour())


def test_the_snake_of_a_subdivided_model():
    g = dual_graph(subdivide(model("l-14"), 2))
    assert domino_snakes(g, 2, (2, 1), 0)
