"""Component-speed benchmark: the library calls that must stay quick on ~2000 panels, timed
here instead of in unit tests (the tests check what these calls return; wall time on a shared
machine is not a test).

Rows (best of ``--repeat`` runs, seconds; budget = the figure the call was designed for):

- ``model(name)`` for every built-in model (budget 0.2 s each);
- ``Tree.from_edges`` + ``position_error(trials=16)`` and ``chain_components`` + ``depth`` on
  a 2-voxel-thick 30 x 30 slab (2040 panels), for a DFS chain and a BFS bush (0.1 s / 10 ms);
- ``render_model`` / ``render_stacked`` / ``render_tree`` of a ~1600-panel one-pile stacking
  (3 s each);
- ``render_solids`` of 30 icospheres of 2562 vertices (drawn as boxes; 3 s).

The machine's load average is written beside the table: on a loaded machine the seconds are
upper bounds. Usage: ``python bench/component_bench.py [--repeat 3] [--out docs]`` ->
``docs/component-benchmarks.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import networkx as nx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fabkit.graph import dual_graph  # noqa: E402
from fabkit.stacking.hamiltonian import hamiltonian_stacking  # noqa: E402
from fabkit.stacking.metrics import chain_components, position_error  # noqa: E402
from fabkit.surface import surface_from_voxels  # noqa: E402
from fabkit.surface.models import MODELS, model  # noqa: E402
from fabkit.tree import Tree  # noqa: E402


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    """The fastest of ``repeat`` wall-clock runs of ``fn`` (seconds)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def slab():
    """The 30 x 30 x 2 voxel slab of the metric rows (2040 panels)."""
    return surface_from_voxels(np.array([[x, y, z] for x in range(30) for y in range(30)
                                         for z in range(2)]))


def block_stacking():
    """The ~1600-panel one-pile stacking of the picture rows."""
    vox = [(x, y, z) for x in range(22) for y in range(22) for z in range(7)]
    vox += [(x, y, 7) for x in range(5, 16) for y in range(5, 16)]
    return hamiltonian_stacking(surface_from_voxels(np.array(vox), "block"), time_limit=30)


def rows(repeat: int) -> list[tuple[str, float, float]]:
    """(what, seconds, budget) for every row of the module docstring."""
    import trimesh

    from fabkit.report import render_solids
    from fabkit.report.pictures import render_model, render_stacked, render_tree

    out = [(f"model({name!r})", best_of(repeat, lambda n=name: model(n)), 0.2)
           for name in sorted(MODELS)]
    s = slab()
    g = dual_graph(s)
    for label, tree in (("DFS chain", nx.dfs_tree(g, 0)), ("BFS bush", nx.bfs_tree(g, 0))):
        edges = list(tree.edges())
        t = Tree.from_edges(s.n_faces, edges, 0)
        out.append((f"position_error, {s.n_faces} panels, {label}", best_of(
            repeat, lambda e=edges: position_error(s, Tree.from_edges(s.n_faces, e, 0),
                                                   trials=16)), 0.1))
        out.append((f"chain_components + depth, {label}", best_of(
            repeat, lambda t=t: (chain_components(t), t.depth)), 0.01))
    st = block_stacking()
    with tempfile.TemporaryDirectory() as tmp:
        for fn in (render_model, render_stacked, render_tree):
            out.append((f"{fn.__name__}, {st.n} panels", best_of(
                repeat, lambda f=fn: f(st, Path(tmp) / f"{f.__name__}.png")), 3.0))
        spheres = [trimesh.creation.icosphere(subdivisions=4).apply_translation((2 * i, 0, 0))
                   for i in range(30)]
        out.append(("render_solids, 30 spheres", best_of(
            repeat, lambda: render_solids(spheres, [], Path(tmp) / "s")), 3.0))
    return out


def table(results: list[tuple[str, float, float]], load: tuple[float, float]) -> str:
    """The Markdown page of ``results`` (load average before / after)."""
    lines = ["# Component speed", "",
             "`python bench/component_bench.py` (best of the runs; budget = the design figure; "
             "the unit tests check what the calls return, not their time).", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
             f"{platform.python_version()}; load average {load[0]:.1f} before, {load[1]:.1f} "
             "after (seconds under load are upper bounds).", "",
             "| call | seconds | budget | within |", "|---|---:|---:|---|"]
    lines += [f"| {what} | {sec:.3f} | {budget:g} | {'yes' if sec <= budget else 'NO'} |"
              for what, sec, budget in results]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "docs")
    args = ap.parse_args(argv)
    before = os.getloadavg()[0]
    results = rows(max(1, args.repeat))
    text = table(results, (before, os.getloadavg()[0]))
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "component-benchmarks.md").write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
