"""Input -> surface: every reader returns a :class:`QuadSurface`."""

from fabkit.surface.models import MODELS, list_models, model
from fabkit.surface.quad import QuadSurface, validate
from fabkit.surface.readers import MAX_PANELS, load_surface
from fabkit.surface.voxels import surface_from_voxels

__all__ = ["MAX_PANELS", "MODELS", "QuadSurface", "list_models", "load_surface", "model",
           "surface_from_voxels", "validate"]
