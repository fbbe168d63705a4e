"""Maximum-cardinality matching (fabkit.blossom) against networkx's blossom matching."""

from __future__ import annotations

import random

import networkx as nx
import pytest

from fabkit.blossom import (
    augment_from,
    greedy_matching,
    is_matching,
    max_cardinality_matching,
)
from fabkit.graph import dual_graph
from fabkit.surface.models import model


def _adj(g: nx.Graph) -> list[list[int]]:
    return [list(g[v]) for v in range(g.number_of_nodes())]


def _size(mate: list[int]) -> int:
    return sum(1 for x in mate if x >= 0) // 2


def _nx_size(g: nx.Graph) -> int:
    return len(nx.max_weight_matching(g, maxcardinality=True))


@pytest.mark.parametrize("block", range(3))
def test_maximum_on_random_graphs(block):
    for trial in range(100 * block, 100 * block + 100):
        rnd = random.Random(trial)
        n = rnd.randint(0, 40)
        g = nx.gnp_random_graph(n, rnd.random() * 0.3, seed=trial)
        adj = _adj(g)
        mate = max_cardinality_matching(adj)
        assert is_matching(adj, mate)
        assert _size(mate) == _nx_size(g), trial


@pytest.mark.parametrize("block", range(2))
def test_edmonds_alone_from_an_empty_matching(block):
    """No greedy start: every edge comes from an augmenting path, so blossoms are exercised."""
    for trial in range(100 * block, 100 * block + 100):
        rnd = random.Random(1000 + trial)
        n = rnd.randint(2, 40)
        g = nx.gnp_random_graph(n, 1.5 / n + rnd.random() * 0.15, seed=trial)
        adj = _adj(g)
        mate = [-1] * n
        for v in range(n):
            if mate[v] < 0:
                augment_from(adj, mate, v)
        assert is_matching(adj, mate)
        assert _size(mate) == _nx_size(g), trial


def test_blossom_needed():
    """Root 0 - 1 = 2, and the odd cycle 2 - 3 = 4 - 2 (= a matched edge) with 3 - 5 free:
    the breadth-first tree reaches 3 only as an odd vertex, so the augmenting path
    0 - 1 = 2 - 4 = 3 - 5 exists only through the blossom {2, 3, 4}."""
    adj = [[1], [0, 2], [1, 3, 4], [2, 4, 5], [3, 2], [3]]
    mate = [-1, 2, 1, 4, 3, -1]
    assert augment_from(adj, mate, 0)
    assert is_matching(adj, mate)
    assert mate == [1, 0, 4, 5, 2, 3]
    # a five-cycle with two stems: greedy plus blossoms still reach networkx's size
    g = nx.Graph([(0, 1), (1, 2), (2, 3), (3, 4), (4, 0), (2, 5), (0, 6), (6, 7)])
    adj = _adj(g)
    assert _size(max_cardinality_matching(adj)) == _nx_size(g) == 4


def test_no_perfect_matching():
    # a star: one centre, three leaves, so two leaves stay free
    adj = [[1, 2, 3], [0], [0], [0]]
    assert max_cardinality_matching(adj, perfect=True) is None
    mate = max_cardinality_matching(adj)
    assert _size(mate) == 1 and is_matching(adj, mate)
    # odd vertex count, isolated vertex, empty graph
    assert max_cardinality_matching([[1], [0], []], perfect=True) is None
    assert max_cardinality_matching([]) == []
    assert max_cardinality_matching([[]]) == [-1]
    # no augmenting path: the matching stays as it was
    mate = [1, 0, -1]
    assert not augment_from([[1, 2], [0], [0]], mate, 2)
    assert mate == [1, 0, -1]


def test_self_loops_and_repeats_are_ignored():
    adj = [[0, 1, 1], [0, 0, 1]]
    mate = max_cardinality_matching(adj)
    assert mate == [1, 0]
    assert greedy_matching([[0]]) == [-1]


def test_is_matching_refuses_wrong_mates():
    adj = [[1], [0, 2], [1]]
    assert is_matching(adj, [1, 0, -1])
    assert not is_matching(adj, [1, 2, -1])   # not symmetric
    assert not is_matching(adj, [2, -1, 0])   # 0-2 is no edge
    assert not is_matching(adj, [0, -1, -1])  # self-pair
    assert not is_matching(adj, [1, 0])       # wrong length


def test_deterministic_and_perfect_on_the_dual_graph():
    """The domino accordion's use: a perfect matching of the dual graph of a closed model."""
    g = dual_graph(model("mountain-34"))
    adj = [sorted(g[v]) for v in range(g.number_of_nodes())]
    a = max_cardinality_matching(adj, perfect=True)
    assert a is not None and is_matching(adj, a) and min(a) >= 0
    assert a == max_cardinality_matching(adj, perfect=True)
