"""The limits of what fabkit reads: each checked up front, from sizes that are cheap to know
(file size, header, counts in the bytes), before the work it limits. The README's Limits
section states them (``tests/test_robustness_round2.py`` checks that it does)."""

MAX_COORD = 100_000
"""Largest |coordinate| of a voxel or grid vertex, in panels."""
MAX_PANELS = 20_000
"""Most panels (faces) a surface may have."""
MAX_FACE_VERTICES = 4
"""Most vertices of one OBJ face (triangles and quads; a 50000-vertex polygon took 3 GB)."""

MAX_VOXELS = 1_000_000
"""Most voxels a voxel list may hold (before its surface is taken)."""
MAX_RESOLUTION = 200
"""Most panels along the longest side of a voxelized triangle mesh."""
MAX_FILE_BYTES = 256 * 2**20
MAX_OBJ_FACES = 250_000
"""Most faces of an OBJ file (counted in the bytes before parsing: a million took a minute
and 700 MB); quad OBJs hold at most MAX_PANELS, triangle OBJs are voxelized."""
DEFAULT_RESOLUTION = 12
MAX_BOX_CELLS = 32 * 2**20
"""Largest bounding box (in voxels) of a voxel model (cavity filling costs its volume)."""
