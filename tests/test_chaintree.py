"""The final tree chosen for short chains from the usable hinges (fabkit.stacking.chaintree)."""

from __future__ import annotations

from fabkit.stacking.chaintree import chain_count, chain_tree
from fabkit.stacking.metrics import tree_metrics
from fabkit.tree import Tree


def _ladder(length: int, rungs: list[int]) -> tuple[int, list[tuple[int, int]]]:
    """Two piles as paths 0..L-1 and L..2L-1 joined by side folds at the levels ``rungs``."""
    edges = [(i, i + 1) for i in range(length - 1)]
    edges += [(length + i, length + i + 1) for i in range(length - 1)]
    edges += [(i, length + i) for i in rungs]
    return 2 * length, edges


def test_chain_count_is_the_number_of_chain_components():
    n, h = _ladder(20, [3, 9, 15])
    for drops in ({(5, 6), (30, 31)}, {(3, 4), (9, 10)}, {(23, 24), (30, 31)},
                  {(9, 29), (34, 35)}):
        t = Tree.from_edges(n, [e for e in h if e not in drops])
        assert chain_count(t) == tree_metrics(t)["chains"]
    assert chain_count(Tree.from_edges(10, [(i, i + 1) for i in range(9)])) == 1


def test_two_side_folds_keep_four_high_degree_panels():
    """Piles joined at levels 5 and 14: the breadth-first tree from level 0 cuts the second
    side fold's cycle at that side fold's panel (3 high-degree panels); the swap cuts the
    cycle inside a chain instead: all 4 panels of both side folds keep 3 hinges."""
    n, h = _ladder(20, [5, 14])
    bfs = Tree.from_edges(n, [e for e in h if e != (33, 34)], root=0)
    assert tree_metrics(bfs)["hdn"] == 3
    t = chain_tree(n, h, bfs)
    assert tree_metrics(t)["hdn"] == 4
    assert chain_count(t) > chain_count(bfs)
    assert set(t.edges()) <= {(min(e), max(e)) for e in h} | {(max(e), min(e)) for e in h}
    assert len(t.edges()) == n - 1


def test_a_tree_without_other_hinges_is_returned_as_it_is():
    n, h = _ladder(10, [4])
    t = Tree.from_edges(n, h, root=0)
    assert chain_tree(n, h, t) is t


def test_never_fewer_components_and_deterministic():
    n, h = _ladder(40, [2, 3, 4, 11, 19, 20, 27, 33])
    from fabkit.stacking.hinges import best_tree

    start = best_tree(n, h, 0)
    t1 = chain_tree(n, h, start)
    t2 = chain_tree(n, list(reversed(h)), start)
    assert chain_count(t1) >= chain_count(start)
    assert t1.parent == t2.parent


def test_a_costly_hinge_is_swapped_out_for_a_free_one():
    """Piles joined at levels 2 (a turning side fold: cost 1) and 7 (free): the tree that
    holds the costly rung takes the free one instead, whatever it does to the chains; no
    swap brings the costly rung back."""
    n, h = _ladder(10, [2, 7])
    t = Tree.from_edges(n, [e for e in h if e != (7, 17)], root=0)
    out = chain_tree(n, h, t, cost={(2, 12)})
    edges = set(out.edges()) | {(b, a) for a, b in out.edges()}
    assert (2, 12) not in edges and (7, 17) in edges
    assert len(out.edges()) == n - 1


def test_without_a_cost_the_costly_hinge_stays():
    """The negative of the test above: with no cost the chain swaps keep both rungs (one more
    chain component), so the turning side fold is still in the tree."""
    n, h = _ladder(10, [2, 7])
    t = Tree.from_edges(n, [e for e in h if e != (7, 17)], root=0)
    out = chain_tree(n, h, t)
    edges = set(out.edges()) | {(b, a) for a, b in out.edges()}
    assert (2, 12) in edges


def test_no_free_hinge_closes_the_cycle_then_the_cost_is_kept():
    """Both rungs costly: the cost cannot drop, and the chain swaps still run (as without a
    cost: the second rung comes in when it gains components only by swapping a costly one
    out, never as an extra costly hinge)."""
    n, h = _ladder(10, [2, 7])
    t = Tree.from_edges(n, [e for e in h if e != (7, 17)], root=0)
    out = chain_tree(n, h, t, cost={(2, 12), (7, 17)})
    edges = {(min(e), max(e)) for e in out.edges()}
    assert len(edges & {(2, 12), (7, 17)}) == 1
