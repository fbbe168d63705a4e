"""fabkit: tree stacking of voxel surfaces into compact piles of hinged thick panels.

The public API (``fabkit.pipeline``), one call per stage::

    surface = fabkit.load("mountain-34")               # or a file: .stl, .obj, .txt, .npy ...
    result = fabkit.stack(surface, piles=2, seed=0)    # .stacking, .metrics, .baseline, ...
    build = fabkit.build(result, template="fdm-pla")   # .assembly, .template, ...
    checks = build.check()                             # .ok, per check status ok/finding/failed
    files = build.export("out")                        # the build folder, written atomically

Also: :func:`read_stacking`, :func:`write_stacking` (``fabkit.stacking/1`` files),
:func:`verify_stacking` (the format's rules), :func:`compute_metrics` (figures of merit),
:func:`dual_graph`, :func:`hamiltonian_stacking` (the one-pile baseline), :class:`QuadSurface`.
Names are imported on first use, so ``import fabkit`` (and ``fabkit --help``) stays fast.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_NAMES = {
    "load": "fabkit.pipeline",
    "stack": "fabkit.pipeline",
    "build": "fabkit.pipeline",
    "Build": "fabkit.pipeline",
    "StackResult": "fabkit.pipeline",
    "ChecksReport": "fabkit.checks.run",
    "QuadSurface": "fabkit.surface.quad",
    "Stacking": "fabkit.stacking.model",
    "compute_metrics": "fabkit.stacking.metrics",
    "dual_graph": "fabkit.graph",
    "hamiltonian_stacking": "fabkit.stacking.hamiltonian",
    "read_stacking": "fabkit.exchange.stacking_json",
    "write_stacking": "fabkit.exchange.stacking_json",
    "verify_stacking": "fabkit.stacking.verify",
}

__all__ = ["__version__", *sorted(_NAMES)]


def __getattr__(name: str):
    """Import a public name from its module on first use (PEP 562)."""
    if name in _NAMES:
        value = getattr(importlib.import_module(_NAMES[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'fabkit' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_NAMES))
