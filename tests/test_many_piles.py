"""Many piles (issue 12.1): pile placement past the exhaustive Eq. 10 search, the accordion
walk over large grids, and one verified tree with heights within ceil(n/k) + 1."""

from __future__ import annotations

import numpy as np
import pytest

from fabkit.graph import dual_graph
from fabkit.stacking.accordion import accordion_poses
from fabkit.stacking.hamiltonian import hamiltonian_path
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.partition import balanced_partition
from fabkit.stacking.placement import (
    _score,
    default_grid,
    grids_to_try,
    hyper_weights,
    place_piles,
    ranked_placements,
)
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_stacking
from fabkit.surface import surface_from_voxels
from fabkit.surface.models import model


def ball(r: float):
    """Voxels with x^2 + y^2 + z^2 <= r^2 (r = 6.5: 822 panels)."""
    R = int(r) + 1
    g = np.indices((2 * R + 1,) * 3).reshape(3, -1).T - R
    return surface_from_voxels(g[(g ** 2).sum(axis=1) <= r * r], f"ball-{r:g}")


def _weights(surface, k, seed=0):
    g = dual_graph(surface)
    part = balanced_partition(g, k, seed=seed)
    return hyper_weights(g, part.part_of(surface.n_faces), k)


@pytest.mark.parametrize("k", [7, 8])
def test_heuristic_placement_matches_the_exhaustive_optimum(k):
    """k = 7, 8 on a 4 x 2 grid (40320 placements): the heuristic finds the exhaustive
    optimum of Eq. 10 on the tower's arc partition."""
    w = _weights(model("tower-462"), k, seed=1)
    grid = default_grid(k)
    best = _score(w, place_piles(w, grid, exhaustive_limit=10 ** 6))
    assert _score(w, place_piles(w, grid)) == best


def test_placement_keeps_the_strong_adjacencies_and_connects_64_piles():
    """64 piles of a ball on 8 x 8: a connected placement with most of the weight adjacent,
    where a random placement (the negative control) is disconnected and scores far less."""
    w = _weights(ball(6.5), 64)
    cells = place_piles(w, (8, 8))
    assert len(set(cells)) == 64 and all(0 <= x < 8 and 0 <= y < 8 for x, y in cells)
    connected, total = _score(w, cells)
    assert connected == 1
    rng = np.random.default_rng(0)
    all_cells = [(x, y) for y in range(8) for x in range(8)]
    rand = [all_cells[i] for i in rng.permutation(64)]
    rc, rt = _score(w, rand)
    assert rc == 0 and total > 2 * rt
    ranked = ranked_placements(w, (8, 8), 3)
    assert ranked and all(_score(w, c)[0] == 1 for c in ranked)


def test_grids_to_try_add_spare_cells_for_many_piles():
    assert grids_to_try(4) == [(2, 2), (4, 1)]
    assert grids_to_try(32) == [(8, 4), (9, 4), (8, 5), (32, 1)]


def test_accordion_walks_a_full_24_pile_grid():
    """The 822-panel ball folded into 24 piles on the full 6 x 4 grid: every cell used once,
    heights within [ceil(n/k) - 3, ceil(n/k) + 1]."""
    s = ball(6.5)
    g = dual_graph(s)
    path = hamiltonian_path(g, seed=0)
    poses = accordion_poses(g, path, 24, (6, 4))
    assert poses is not None
    cells = [(p.x, p.y) for p in poses]
    assert len(set(cells)) == 24
    assert all(0 <= x < 6 and 0 <= y < 4 for x, y in cells)
    ideal = -(-s.n_faces // 24)
    heights = [cells.count(c) for c in set(cells)]
    assert max(heights) <= ideal + 1 and min(heights) >= ideal - 3
    levels = {(p.x, p.y, p.z) for p in poses}
    assert len(levels) == s.n_faces  # no two panels in one cell and level


@pytest.mark.slow
@pytest.mark.parametrize("k", [12, 24])
def test_ball_in_many_piles_is_one_verified_tree(k):
    """The issue's failing case: the 822-panel ball at k = 12 and 24, now one verified tree
    with heights within ceil(n/k) + 1."""
    s = ball(6.5)
    st = solve_tree_stacking(s, k, seed=0)
    assert verify_stacking(st) == []
    m = compute_metrics(st)
    assert m["piles"] == k and m["max_height"] <= -(-s.n_faces // k) + 1


def test_choose_piles_fits_the_height_limit_with_the_fewest_piles():
    from fabkit.errors import InputError
    from fabkit.stacking.partition import choose_piles

    for n, levels in [(822, 36), (822, 70), (2526, 80), (852, 20), (34, 3)]:
        k = choose_piles(n, levels)
        assert -(-n // k) + 1 <= levels  # fits
        assert k == 1 or -(-n // (k - 1)) + 1 > levels or k - 1 == 1 and n > levels  # fewest
    assert choose_piles(852, 852) == 1 and choose_piles(model("fish-852"), 72) == 12
    for bad in (1, 13):
        with pytest.raises(InputError, match="--max-height"):
            choose_piles(852, bad)


def test_cli_piles_auto_fits_the_height_and_refuses_what_cannot(tmp_path, capsys):
    """`--piles auto --max-height 40` on table-154 chooses 4 piles (ceil(154/4)+1 = 40) and the
    stack fits; auto without a height, and a k too few for the height, are bad input."""
    import json

    from fabkit.cli import main

    out = tmp_path / "auto"
    # --inexact: no exact stacking of table-154 in 4 piles is found (docs/benchmarks.md)
    assert main(["stack", "table-154", "--piles", "auto", "--max-height", "40", "--inexact",
                 "--out", str(out), "--no-report", "--quiet"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["options"]["piles"] == 4 and run["metrics"]["max_height"] <= 40
    capsys.readouterr()
    for argv, needle in ((["--piles", "auto"], "--max-height N"),
                         (["--piles", "2", "--max-height", "10"], "--max-height 10"),
                         (["--piles", "auto", "--max-height", "1"], "--max-height 1")):
        bad = tmp_path / "bad"
        assert main(["stack", "table-154", *argv, "--out", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err, err
        assert not bad.exists()
