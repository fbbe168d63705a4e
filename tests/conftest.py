"""Shared test fixtures: small input files written into ``tmp_path``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pytest

from fabkit.surface.voxels import surface_from_voxels


def obj_text(vertices: Sequence[Sequence[float]], faces: Sequence[Sequence[int]],
             relative: bool = False) -> str:
    """OBJ text for ``vertices`` and 0-based ``faces``.

    ``relative=True`` writes every face's own corners right before it and refers to them with
    negative (relative) indices, as some exporters do.
    """
    out = ["# written by the fabkit tests"]
    if relative:
        for f in faces:
            out += [f"v {' '.join(repr(float(c)) for c in vertices[i])}" for i in f]
            out.append("f " + " ".join(str(-len(f) + k) for k in range(len(f))))
    else:
        out += [f"v {' '.join(repr(float(c)) for c in v)}" for v in vertices]
        out += ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    return "\n".join(out) + "\n"


def voxel_quads(voxels: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of the outward surface of integer ``voxels``."""
    s = surface_from_voxels(np.array(voxels), "t")
    return s.vertices.copy(), s.faces.copy()


def flat_quads(cells: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of unit squares at ``cells`` in the plane z = 0, fronts up."""
    verts: list[tuple[int, int, int]] = []
    faces: list[list[int]] = []
    index: dict[tuple[int, int], int] = {}
    for x, y in cells:
        quad = []
        for p in ((x, y), (x + 1, y), (x + 1, y + 1), (x, y + 1)):
            if p not in index:
                index[p] = len(verts)
                verts.append((p[0], p[1], 0))
            quad.append(index[p])
        faces.append(quad)
    return np.array(verts), np.array(faces)


def terrain_quads(heights: Sequence[Sequence[int]]) -> tuple[np.ndarray, np.ndarray]:
    """An open terrain: the columns' surface without the bottom faces (front up)."""
    vox = [(x, y, z) for x, row in enumerate(heights) for y, h in enumerate(row)
           for z in range(h)]
    v, f = voxel_quads(vox)
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 3]] - v[f[:, 0]])
    keep = n[:, 2] >= 0
    return v, f[keep]


@pytest.fixture
def write(tmp_path: Path) -> Callable[[str, str | bytes], Path]:
    """``write(name, content)`` writes text or bytes to ``tmp_path / name`` and returns it."""

    def _write(name: str, content: str | bytes) -> Path:
        path = tmp_path / name
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path

    return _write


@pytest.fixture
def write_obj(write) -> Callable[..., Path]:
    """``write_obj(name, vertices, faces, relative=False, scale=1, shift=(0,0,0))``."""

    def _write_obj(name, vertices, faces, relative=False, scale=1.0, shift=(0.0, 0.0, 0.0)):
        v = np.asarray(vertices, dtype=float) * scale + np.asarray(shift, dtype=float)
        return write(name, obj_text(v.tolist(), np.asarray(faces).tolist(), relative))

    return _write_obj


# ---------------------------------------------------------------- run folders of the real pipeline


def _run(args: list[str]) -> None:
    from fabkit.cli import main

    code = main([*args, "--quiet"])
    assert code == 0, f"fabkit {' '.join(args)} exited {code}"


@pytest.fixture(scope="session")
def stack_runs(tmp_path_factory) -> dict[int, Path]:
    """Run folders of the real ``fabkit stack mountain-34 --piles K`` for K = 1 and 2
    (stacking.json, run.json, pictures, report.html). Read-only: copy before changing."""
    base = tmp_path_factory.mktemp("stack-runs")
    out = {}
    for k in (1, 2):
        out[k] = base / f"mountain-34-k{k}"
        # one pile of mountain-34 has no exact stacking (odd facets): the baseline is inexact
        _run(["stack", "mountain-34", "--piles", str(k), "--out", str(out[k]),
              *(["--inexact"] if k == 1 else [])])
    return out


@pytest.fixture(scope="session")
def mountain_stackings(stack_runs):
    """(one-pile, two-pile) stackings of mountain-34 as ``fabkit stack`` wrote them."""
    from fabkit.exchange.stacking_json import read_stacking

    return tuple(read_stacking(stack_runs[k] / "stacking.json") for k in (1, 2))


@pytest.fixture(scope="session")
def build_run(tmp_path_factory) -> Path:
    """Folder of the real ``fabkit build l-14 --piles 2 --no-step --no-motion`` (solids,
    checks.json, template, exports, pictures, report.html; l-14 in 2 piles has no unfolding
    plan yet, so the planner is off). Read-only: copy before changing."""
    out = tmp_path_factory.mktemp("build-run") / "l-14-k2"
    _run(["build", "l-14", "--piles", "2", "--no-step", "--no-motion", "--out", str(out)])
    return out
