"""Small stackings and run folders for the report tests (and checks that they are valid).

Until ``fabkit.exchange.stacking_json`` exists, the spec's JSON is written and parsed here
(test fixture only); the report itself reads run folders through the exchange module.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fabkit.graph import dual_graph
from fabkit.kinematics import Pose, child_pose, stack_tree, stacked_corners
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.model import Hinge, Stacking
from fabkit.surface import surface_from_voxels
from fabkit.surface.quad import QuadSurface


def mountain_voxels() -> np.ndarray:
    """mountain-34: a 3 x 3 x 1 slab and one cube on top of its centre (34 panels)."""
    slab = [(x, y, 0) for x in range(3) for y in range(3)]
    return np.array(slab + [(1, 1, 1)])


def hamiltonian_path(graph) -> list[int]:
    """A Hamiltonian path of the dual graph by a tiny depth-first search (small models)."""
    n = graph.number_of_nodes()
    adj = {u: sorted(graph.neighbors(u)) for u in graph.nodes}

    def dfs(path: list[int], seen: set[int]) -> bool:
        if len(path) == n:
            return True
        # Warnsdorff order: fewest onward moves first
        options = sorted((v for v in adj[path[-1]] if v not in seen),
                         key=lambda v: (sum(w not in seen for w in adj[v]), v))
        for v in options:
            path.append(v)
            seen.add(v)
            if dfs(path, seen):
                return True
            path.pop()
            seen.discard(v)
        return False

    for start in range(n):
        path = [start]
        if dfs(path, {start}):
            return path
    raise AssertionError("no Hamiltonian path")


def stack_path(surface: QuadSurface, path: list[int], side_at: int | None = None) -> Stacking:
    """Stack ``path`` one panel per level upwards; with ``side_at`` = i the hinge into
    path[i] is a side fold and the rest of the path goes downwards in the next cell."""
    graph = dual_graph(surface)
    root_pose = Pose(0, 0, 0, 0, 1)
    poses = {path[0]: root_pose}
    hinges = []
    going_up = True
    for i in range(1, len(path)):
        p, c = path[i - 1], path[i]
        pp = poses[p]
        if side_at is not None and i == side_at:
            fold = "side"
            going_up = False
        elif going_up:
            fold = "valley" if pp.f > 0 else "mountain"
        else:
            fold = "mountain" if pp.f > 0 else "valley"
        sides = graph.edges[p, c]["sides"]
        poses[c] = child_pose(pp, sides[p], sides[c], fold)
        hinges.append((p, c, fold))
    ps = stack_tree(graph, path[0], hinges, root_pose)
    stacked = stacked_corners(ps)
    z0 = stacked[:, :, 2].min()
    stacked[:, :, 2] -= z0
    st = Stacking(surface=surface, root=path[0],
                  hinges=tuple(Hinge(p, c, f) for p, c, f in hinges), stacked=stacked)
    return Stacking(surface=surface, root=st.root, hinges=st.hinges, stacked=st.stacked,
                    metrics=compute_metrics(st))


def mountain_stackings() -> tuple[Stacking, Stacking]:
    """(one-pile Hamiltonian stacking, two-pile stacking with one side fold) of mountain-34."""
    surface = surface_from_voxels(mountain_voxels(), "mountain-34")
    path = hamiltonian_path(dual_graph(surface))
    return stack_path(surface, path), stack_path(surface, path, side_at=len(path) // 2)


def stacking_to_json(st: Stacking) -> dict:
    """The spec's ``fabkit.stacking/1`` object of ``st``."""
    return {
        "format": "fabkit.stacking/1",
        "model": {"name": st.surface.name, "vertices": st.surface.vertices.tolist(),
                  "faces": st.surface.faces.tolist()},
        "root": int(st.root),
        "hinges": [{"parent": h.parent, "child": h.child, "fold": h.fold} for h in st.hinges],
        "stacked": np.asarray(st.stacked).tolist(),
        "metrics": st.metrics,
    }


def stacking_from_json(data: dict) -> Stacking:
    """Parse the spec's JSON (fixture stand-in for fabkit.exchange.stacking_json)."""
    m = data["model"]
    surface = QuadSurface(m["name"], np.array(m["vertices"]), np.array(m["faces"]))
    return Stacking(surface=surface, root=int(data["root"]),
                    hinges=tuple(Hinge(int(h["parent"]), int(h["child"]), h["fold"])
                                 for h in data["hinges"]),
                    stacked=np.array(data["stacked"]), metrics=data.get("metrics", {}))


def write_run(folder: Path, st: Stacking, baseline: Stacking | None = None,
              build: bool = False) -> Path:
    """A run folder like ``fabkit stack`` (or, with ``build``, ``fabkit build``) writes."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "stacking.json").write_text(json.dumps(stacking_to_json(st), indent=1,
                                                     sort_keys=True))
    files = ["stacking.json", "run.json"]
    if build:
        (folder / "checks.json").write_text(json.dumps({"format": "fabkit.checks/1", "checks": [
            {"name": "stacked", "status": "ok", "measured": {"overlapping": 0}, "worst": []},
            {"name": "min_gap", "status": "failed", "measured": {"min_gap_mm": 0.21},
             "worst": ["panel-0003 x panel-0004 gap 0.21 mm"]},
        ]}))
        from fabkit.fabrication.template import load_template

        # a real template: report and check validate template.json by the template rules
        (folder / "template.json").write_text(json.dumps(load_template("fdm-pla").fields) + "\n")
        (folder / "bom.csv").write_text("part,count\npanel,34\n")
        files += ["checks.json", "template.json", "bom.csv"]
    run = {"command": "build" if build else "stack", "input": st.surface.name,
           "options": {"piles": 2, "seed": 0}, "seconds": 0.42, "metrics": st.metrics,
           "baseline": baseline.metrics if baseline is not None else None, "files": files}
    (folder / "run.json").write_text(json.dumps(run, indent=1, sort_keys=True))
    return folder


def test_fixture_stackings_are_valid():
    one, two = mountain_stackings()
    assert one.n == 34 and len(one.hinges) == 33
    assert one.metrics["piles"] == 1 and one.metrics["max_height"] == 34
    assert two.metrics["piles"] == 2 and sorted(two.metrics["pile_heights"]) == [17, 17]
    assert sum(h.fold == "side" for h in two.hinges) == 1
    for st in (one, two):
        cells = {(tuple(sq[:, :2].min(axis=0)), int(sq[0, 2])) for sq in st.stacked}
        assert len(cells) == st.n  # rule 2: no two panels share a cell and a level
    back = stacking_from_json(json.loads(json.dumps(stacking_to_json(two))))
    assert np.array_equal(back.stacked, two.stacked) and back.hinges == two.hinges
