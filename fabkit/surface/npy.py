"""``.npy`` -> voxels: a 3D boolean numpy array, True = filled, array index (i, j, k) =
voxel (x, y, z); refused from its header (shape, cells) before the array is loaded."""

from __future__ import annotations

import io
import math

import numpy as np

from fabkit.errors import InputError
from fabkit.surface.filetext import one_line
from fabkit.surface.limits import MAX_BOX_CELLS, MAX_COORD, MAX_VOXELS


def npy_header_shape(data: bytes) -> tuple[int, ...] | None:
    """The shape an .npy header declares (None when the header cannot be parsed: np.load then
    names the problem). Cost: reads the header only, never the array."""
    from numpy.lib import format as npformat

    buf = io.BytesIO(data)
    try:
        version = npformat.read_magic(buf)
        if version == (1, 0):
            shape, _, _ = npformat.read_array_header_1_0(buf)
        else:
            shape, _, _ = npformat.read_array_header_2_0(buf)
    except Exception:  # noqa: BLE001 - np.load reports a bad header
        return None
    return tuple(int(v) for v in shape)


def voxels_from_npy(data: bytes, label: str) -> np.ndarray:
    shape = npy_header_shape(data)
    if shape is not None:  # limits from the header, before the array is loaded or expanded
        if len(shape) != 3:
            raise InputError(f"{label}: array of shape {shape} is not 3D; save a 3D boolean "
                             "array (True = filled voxel)")
        if max(shape) > MAX_COORD or math.prod(shape) > MAX_BOX_CELLS:
            raise InputError(f"{label}: array of shape {shape} ({math.prod(shape)} cells) is "
                             f"beyond the limit of {MAX_BOX_CELLS} cells and {MAX_COORD} per "
                             "side; give a smaller array")
    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception as exc:  # noqa: BLE001 - any failure of the parser is bad input
        raise InputError(f"{label}: not a readable .npy array ({one_line(exc)}); save it with "
                         "numpy.save") from None
    if not isinstance(arr, np.ndarray):
        raise InputError(f"{label}: holds several arrays (.npz), not one; save one 3D boolean "
                         "array with numpy.save")
    if arr.ndim != 3:
        raise InputError(f"{label}: array of shape {arr.shape} is not 3D; save a 3D boolean "
                         "array (True = filled voxel)")
    if arr.dtype != np.bool_:
        raise InputError(f"{label}: array of dtype {arr.dtype}, not bool; save "
                         "array.astype(bool) (True = filled voxel)")
    if max(arr.shape) > MAX_COORD:
        raise InputError(f"{label}: array of shape {arr.shape} is beyond the limit of "
                         f"{MAX_COORD} voxels per side; give a smaller array")
    filled = int(np.count_nonzero(arr))  # counted before argwhere expands it 24-fold
    if filled > MAX_VOXELS:
        raise InputError(f"{label}: {filled} voxels is more than the limit of {MAX_VOXELS}; "
                         "give a coarser model")
    vox = np.argwhere(arr).astype(np.int64)
    if len(vox) == 0:
        raise InputError(f"{label}: the array has no True (filled) voxels; fill some")
    if len(vox) > MAX_VOXELS:
        raise InputError(f"{label}: {len(vox)} voxels is more than the limit of {MAX_VOXELS}; "
                         "give a coarser model")
    return vox

