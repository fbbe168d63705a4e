"""Input -> surface: every reader returns a :class:`QuadSurface`."""

from fabkit.surface.quad import QuadSurface, validate
from fabkit.surface.voxels import surface_from_voxels

__all__ = ["QuadSurface", "surface_from_voxels", "validate"]
