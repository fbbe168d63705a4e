"""Property tests (hypothesis, bounded): solver + verify, tampering, templates + checks.

- Random small polycubes, open terrains (voxel columns without their bottom) and flat panels
  with holes, read through the file readers and stacked in k = 1..4 piles: the stacking file
  verifies, or the documented refusal happens (SolverFailed / InputError with one line).
- Random tampering of a valid stacking file: verify rejects it (library and ``fabkit verify``).
- Random templates within the process's range: the solids checks pass on a small model.

Every strategy is small and ``derandomize=True`` keeps the examples the same from run to run;
the whole file takes well under a minute.
"""

from __future__ import annotations

import copy
import io
import json
import tempfile
from contextlib import redirect_stderr, redirect_stdout
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from conftest import flat_quads, obj_text, terrain_quads
from hypothesis import HealthCheck, assume, event, given, note, settings
from hypothesis import strategies as hs

from fabkit.checks.run import failed, run_checks
from fabkit.errors import InputError, SolverFailed
from fabkit.exchange.stacking_json import dumps_stacking, read_stacking
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.stacking.metrics import compute_metrics
from fabkit.stacking.solver import solve_tree_stacking
from fabkit.stacking.verify import verify_dict, verify_stacking
from fabkit.surface.readers import load_surface

SOLVE = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
TIME_LIMIT = 3.0
WORK_ONLY = 600.0
"""A time limit the small models never reach on any machine: their result is then fixed by
the solver's work budgets alone, not by how loaded the machine is."""

DIRS = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


# ----------------------------------------------------------------------------- inputs


@hs.composite
def polycube_text(draw) -> str:
    """A face-connected set of 1..10 voxels, grown one neighbour at a time, as voxel text."""
    vox = [(0, 0, 0)]
    for _ in range(draw(hs.integers(0, 9))):
        x, y, z = vox[draw(hs.integers(0, len(vox) - 1))]
        dx, dy, dz = DIRS[draw(hs.integers(0, 5))]
        v = (x + dx, y + dy, z + dz)
        if v not in vox:
            vox.append(v)
    return "\n".join(" ".join(map(str, v)) for v in vox) + "\n"


@hs.composite
def terrain_obj(draw) -> str:
    """An open height-field terrain of w x d columns of height 1..4, as a quad OBJ."""
    w, d = draw(hs.integers(1, 4)), draw(hs.integers(1, 3))
    heights = [[draw(hs.integers(1, 4)) for _ in range(d)] for _ in range(w)]
    v, f = terrain_quads(heights)
    return obj_text(v.tolist(), f.tolist())


@hs.composite
def holey_panel_obj(draw) -> str:
    """A flat w x d panel of unit squares with some squares removed, as a quad OBJ."""
    w, d = draw(hs.integers(1, 5)), draw(hs.integers(1, 4))
    cells = [(x, y) for x in range(w) for y in range(d)]
    holes = set(draw(hs.lists(hs.sampled_from(cells), max_size=len(cells) - 1)))
    keep = [c for c in cells if c not in holes]
    verts, faces = flat_quads(keep)
    return obj_text(verts.tolist(), faces.tolist())


def _read(text: str, suffix: str):
    """The surface of ``text`` read as a file (the readers' path), or the InputError."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"shape{suffix}"
        path.write_text(text)
        return load_surface(path)


def _stack_and_verify(text: str, suffix: str, k: int, seed: int) -> str:
    """Read, stack in k piles, write the file, verify it; returns what happened."""
    try:
        surface = _read(text, suffix)
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg and "shape" in msg, msg  # one line naming the file
        return "refused input"
    note(f"{surface.n_faces} panels, k = {k}")
    try:
        st = solve_tree_stacking(surface, k, seed=seed, time_limit=TIME_LIMIT)
    except SolverFailed as exc:
        assert "\n" not in str(exc) and str(exc), exc
        return "solver failed"
    except InputError as exc:  # documented for impossible options
        assert "\n" not in str(exc), exc
        return "refused option"
    assert verify_stacking(st) == [], [str(v) for v in verify_stacking(st)]
    with tempfile.TemporaryDirectory() as tmp:  # the file itself, as written and read back
        path = Path(tmp) / "stacking.json"
        path.write_text(dumps_stacking(st))
        assert verify_dict(json.loads(path.read_text())) == []
        back = read_stacking(path)
    assert back.n == surface.n_faces
    m = compute_metrics(st)
    assert m["panels"] == surface.n_faces
    assert sum(m["pile_heights"]) == surface.n_faces
    assert m["piles"] == k, f"asked for {k} piles, got {m['piles']}"
    return "ok"


@SOLVE
@given(polycube_text(), hs.integers(1, 4), hs.integers(0, 3))
def test_random_polycubes_stack_and_verify(text, k, seed):
    event(_stack_and_verify(text, ".txt", k, seed))


@pytest.mark.slow  # hypothesis examples, each a solve: about 12 s
@SOLVE
@given(terrain_obj(), hs.integers(1, 4), hs.integers(0, 3))
def test_random_terrains_stack_and_verify(text, k, seed):
    event(_stack_and_verify(text, ".obj", k, seed))


@SOLVE
@given(holey_panel_obj(), hs.integers(1, 4), hs.integers(0, 3))
def test_random_panels_with_holes_stack_or_are_refused(text, k, seed):
    event(_stack_and_verify(text, ".obj", k, seed))


# ----------------------------------------------------------------------------- tampering


@lru_cache(maxsize=1)
def _valid_file() -> dict:
    from fabkit.surface.models import model

    st = solve_tree_stacking(model("mountain-34"), 2, seed=0, time_limit=WORK_ONLY)
    d = json.loads(dumps_stacking(st))
    assert verify_dict(d) == []
    return d


def _shift_panel(d, r, panel):
    deltas = [(0, 0, 1), (0, 0, -1), (0, 0, 2), (1, 0, 0), (0, -1, 0), (2, 1, 0)]
    delta = deltas[int(r.integers(len(deltas)))]
    d["stacked"][panel] = [[c + e for c, e in zip(p, delta, strict=True)]
                           for p in d["stacked"][panel]]
    return f"shift panel {panel} by {delta}"


def _rotate_corners(d, r, panel):
    s = int(r.integers(1, 4))
    q = d["stacked"][panel]
    d["stacked"][panel] = q[s:] + q[:s]
    return f"rotate the corners of panel {panel} by {s}"


def _mirror_corners(d, r, panel):
    d["stacked"][panel] = d["stacked"][panel][::-1]
    return f"reverse the corners of panel {panel} (flip its facing)"


def _change_fold(d, r, panel):
    h = d["hinges"][panel % len(d["hinges"])]
    h["fold"] = str(r.choice([f for f in ("valley", "mountain", "side") if f != h["fold"]]))
    return f"hinge {h['parent']}->{h['child']} fold becomes {h['fold']}"


def _move_root(d, r, panel):
    n = len(d["model"]["faces"])
    d["root"] = (d["root"] + 1 + panel % (n - 1)) % n  # any other panel
    return f"root becomes {d['root']}"


def _drop_hinge(d, r, panel):
    h = d["hinges"].pop(panel % len(d["hinges"]))
    return f"drop hinge {h}"


def _repeat_child(d, r, panel):
    hs_ = d["hinges"]
    a, b = hs_[panel % len(hs_)], hs_[(panel + 1) % len(hs_)]
    a["child"] = b["child"]
    return f"two hinges with child {b['child']}"


def _bad_vertex(d, r, panel):
    v = d["model"]["vertices"][panel % len(d["model"]["vertices"])]
    v[int(r.integers(0, 3))] += 0.5
    return "a model vertex off the grid"


def _swap_stacked_with_copy(d, r, panel):
    other = (panel + 1) % len(d["stacked"])
    d["stacked"][panel] = copy.deepcopy(d["stacked"][other])
    return f"panel {panel} stacked on top of panel {other} (same place)"


def _format(d, r, panel):
    d["format"] = "fabkit.stacking/2"
    return "format tag"


TAMPERS = [_shift_panel, _rotate_corners, _mirror_corners, _change_fold, _move_root,
           _drop_hinge, _repeat_child, _bad_vertex, _swap_stacked_with_copy, _format]


@settings(max_examples=150, deadline=None, derandomize=True, database=None)
@given(hs.sampled_from(TAMPERS), hs.integers(0, 33), hs.integers(0, 2**16))
def test_random_tampering_is_rejected(tamper, panel, seed):
    d = copy.deepcopy(_valid_file())
    what = tamper(d, np.random.default_rng(seed), panel)
    note(what)
    assert verify_dict(d), f"verify accepted a tampered file: {what}"


@settings(max_examples=6, deadline=None, derandomize=True, database=None)
@given(hs.sampled_from(TAMPERS), hs.integers(0, 33))
def test_fabkit_verify_exits_1_on_tampered_files(tamper, panel):
    from fabkit.cli import main

    d = copy.deepcopy(_valid_file())
    tamper(d, np.random.default_rng(panel), panel)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "stacking.json"
        path.write_text(json.dumps(d))
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            code = main(["verify", str(path)])
    assert code == 1, out.getvalue() + err.getvalue()
    assert "FAILED" in out.getvalue() and "Traceback" not in err.getvalue()


# ----------------------------------------------------------------------------- templates


RANGES = {  # per template: (min, max) in hundredths of a mm, inside the process's rules
    "fdm-pla": {"panel.edge": (4000, 6000), "panel.thickness": (550, 800),
                "panel.gap": (20, 45), "hinge.radial_clearance": (20, 45),
                "hinge.axial_clearance": (20, 45), "hinge.pin_diameter": (200, 260)},
    "sls-nylon": {"panel.edge": (4000, 6000), "panel.thickness": (480, 700),
                  "panel.gap": (40, 70), "hinge.radial_clearance": (30, 50),
                  "hinge.axial_clearance": (30, 50), "hinge.pin_diameter": (200, 240)},
}


@hs.composite
def template_overrides(draw) -> tuple[str, list[str]]:
    name = draw(hs.sampled_from(sorted(RANGES)))
    keys = draw(hs.lists(hs.sampled_from(sorted(RANGES[name])), unique=True, min_size=1))
    return name, [f"{k}={draw(hs.integers(*RANGES[name][k])) / 100:g}" for k in keys]


@lru_cache(maxsize=4)
def _small_stacking(name: str, k: int):
    from fabkit.surface.models import model

    return solve_tree_stacking(model(name), k, seed=0, time_limit=WORK_ONLY, exact=True)


SMALL = [("l-14", 2), ("mountain-34", 2)]
"""Small models whose exact stackings pass the checks (the shape check included) with the
shipped templates (one pile of l-14 has no exact stacking)."""


# (l-14 k=3 is left out: with part labels on, one label prints two islands -- printer's)
@pytest.mark.parametrize("name,k", [*SMALL, ("l-14", 4), ("donut-32", 2)])
def test_shipped_template_passes_the_checks(name, k):
    """The default template on the solver's stacking of a small model: no check fails."""
    results = run_checks(build_assembly(_small_stacking(name, k), load_template()),
                         motion=False)
    bad = failed(results)
    assert not bad, "; ".join(r.line() for r in bad)


@settings(max_examples=4, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(template_overrides(), hs.sampled_from(SMALL))
def test_random_templates_in_range_pass_the_checks(choice, small):
    name, overrides = choice
    try:
        tpl = load_template(name, overrides)
    except InputError as exc:  # a combination the rules refuse (e.g. the hinge too long)
        assert "\n" not in str(exc)
        assume(False)
    note(f"{name} {overrides} on {small}")
    results = run_checks(build_assembly(_small_stacking(*small), tpl), motion=False)
    bad = failed(results)
    assert not bad, "; ".join(r.line() for r in bad)
