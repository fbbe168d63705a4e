"""Geometric matching (fabkit.stacking.matching): the connectivity test before tree growth."""

from __future__ import annotations

from fabkit.graph import dual_graph
from fabkit.stacking.hamiltonian import hamiltonian_path
from fabkit.stacking.matching import Layout, grow_tree
from fabkit.surface.models import model


def test_may_connect_is_false_without_matches_and_then_no_tree_grows():
    """Two piles whose paths meet no mesh edge at any common level: may_connect is False and
    indeed no root and orientation grows a spanning tree; other level shifts of the same
    piles do meet, and may connect."""
    s = model("table-154")
    g = dual_graph(s)
    path = hamiltonian_path(g, seed=0)
    half = len(path) // 2
    cells = [(0, 0), (1, 0)]
    a, b = path[:half], path[half:]
    # positive control: some level shift of the second pile meets the first often enough
    assert any(Layout(g, [a, b[t:] + b[:t]], cells).may_connect() for t in range(len(b)))
    # a pile pair with no topological match at all: b's levels rotated until none meets a
    for shift in range(len(b)):
        b2 = b[shift:] + b[:shift]
        if not any(g.has_edge(a[x], b2[x]) for x in range(min(len(a), len(b2)))):
            break
    else:
        raise AssertionError("every shift matches")
    lay2 = Layout(g, [a, b2], cells)
    assert not lay2.may_connect()
    for root in (a[0], a[len(a) // 2], b2[0]):
        for o in range(4):
            poses, _ = grow_tree(g, [a, b2], cells, root, o, layout=lay2)
            assert any(p is None for p in poses)
