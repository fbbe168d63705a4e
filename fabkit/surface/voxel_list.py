"""Voxel lists ``.txt`` / ``.xyz`` -> voxels: one ``x y z`` of integers per line (commas
allowed as separators, ``#`` comments and blank lines ignored)."""

from __future__ import annotations

import re

import numpy as np

from fabkit.errors import InputError
from fabkit.parse import parse_int
from fabkit.surface.filetext import INTEGER, decode_text
from fabkit.surface.limits import MAX_COORD, MAX_VOXELS

_NUMBER_LINE = re.compile(rb"^[ \t]*[-+0-9]", re.M)


def voxels_from_text(data: bytes, label: str) -> np.ndarray:
    lines = len(_NUMBER_LINE.findall(data))  # C speed: refused before any line is parsed
    if lines > MAX_VOXELS:
        raise InputError(f"{label}: {lines} voxel lines, more than the limit of {MAX_VOXELS} "
                         "voxels; give a coarser model")
    text = decode_text(data, label, "a voxel list")
    rows: list[tuple[int, int, int]] = []
    for ln, raw in enumerate(text.splitlines(), 1):
        tokens = raw.split("#", 1)[0].replace(",", " ").split()
        if not tokens:
            continue
        shown = raw.strip()[:40]
        if len(tokens) != 3:
            raise InputError(f"{label}: line {ln}: expected three integers 'x y z', found "
                             f"{len(tokens)} values ({shown!r}); write one voxel per line")
        for tok in tokens:
            if not INTEGER.fullmatch(tok):
                raise InputError(f"{label}: line {ln}: {tok[:20]!r} is not an integer; a voxel "
                                 "list holds whole-number 'x y z' per line (for a mesh or "
                                 "point cloud use .stl/.obj)")
        xyz = tuple(parse_int(t, f"{label}: line {ln}", "write voxel coordinates of at most "
                              f"+-{MAX_COORD}") for t in tokens)
        if max(abs(v) for v in xyz) > MAX_COORD:
            raise InputError(f"{label}: line {ln}: coordinate beyond the limit of +-{MAX_COORD} "
                             "panels; move the model nearer the origin")
        rows.append(xyz)  # type: ignore[arg-type]
        if len(rows) > MAX_VOXELS:
            raise InputError(f"{label}: more than {MAX_VOXELS} voxels (line {ln}); "
                             "give a coarser model")
    if not rows:
        raise InputError(f"{label}: no voxels in the file (only comments or blank lines); "
                         "list one 'x y z' per line")
    return np.array(rows, dtype=np.int64)

