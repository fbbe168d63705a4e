"""fabkit: tree stacking of voxel surfaces into compact piles of hinged thick panels.

The flat public API, one stage per name (input -> surface -> graph -> stacking -> checks):
:func:`load_surface`, :func:`dual_graph`, :func:`solve`, :func:`hamiltonian_stacking`,
:func:`compute_metrics`, :func:`verify_stacking`, :func:`read_stacking`, :func:`write_stacking`.
"""

__version__ = "0.1.0"

from fabkit.exchange.stacking_json import read_stacking, write_stacking  # noqa: E402
from fabkit.graph import dual_graph  # noqa: E402
from fabkit.stacking.hamiltonian import hamiltonian_stacking  # noqa: E402
from fabkit.stacking.metrics import compute_metrics  # noqa: E402
from fabkit.stacking.solver import solve  # noqa: E402
from fabkit.stacking.verify import verify_stacking  # noqa: E402
from fabkit.surface.quad import QuadSurface  # noqa: E402
from fabkit.surface.readers import load_surface  # noqa: E402

__all__ = ["QuadSurface", "__version__", "compute_metrics", "dual_graph", "hamiltonian_stacking",
           "load_surface", "read_stacking", "solve", "verify_stacking", "write_stacking"]
