"""The stacking <G, T_s, Q_s> as the plain data of a ``fabkit.stacking/1`` file (spec
``stacking-format.md``): the format tag, what counts as a whole number, and the file's JSON
object of a :class:`~fabkit.stacking.model.Stacking`.

No files and no text here: :mod:`fabkit.exchange.stacking_json` writes and reads the file
(and re-exports these names); :mod:`fabkit.stacking.verify` checks the object against the
spec's rules. Both depend on this module, so the core never imports the exchange layer.
"""

from __future__ import annotations

import math

import numpy as np

from fabkit.stacking.metrics import round_float
from fabkit.stacking.model import Stacking

FORMAT = "fabkit.stacking/1"
"""The format tag of the stacking file."""
TIME_KEYS = ("seconds",)
"""Metric names that vary between runs and therefore never go into the file (spec)."""

MAX_COORD = 2**40
"""Largest magnitude accepted for a whole number in the file (keeps int64 arithmetic safe)."""


def is_whole_number(x) -> bool:
    """Whole number in JSON: an int (not a bool) or a finite float with no fraction, of
    magnitude at most MAX_COORD."""
    if isinstance(x, bool):
        return False
    if isinstance(x, int):
        return abs(x) <= MAX_COORD
    return isinstance(x, float) and math.isfinite(x) and x == int(x) and abs(x) <= MAX_COORD


def _plain(x):
    """JSON-ready copy of ``x``: numpy scalars/arrays to Python, floats rounded, keys sorted."""
    if isinstance(x, dict):
        return {str(k): _plain(x[k]) for k in sorted(x, key=str)}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return round_float(float(x))
    return x


def stacking_to_dict(st: Stacking) -> dict:
    """The file's JSON object for ``st`` as plain Python data (keys in the spec's order).

    ``metrics`` is included only when ``st.metrics`` is not empty, without ``seconds``; its
    floats are rounded to DIGITS significant digits. Cost: O(n).
    """
    d: dict = {
        "format": FORMAT,
        "model": {
            "name": str(st.surface.name),
            "vertices": st.surface.vertices.tolist(),
            "faces": st.surface.faces.tolist(),
        },
        "root": int(st.root),
        "hinges": [{"parent": int(h.parent), "child": int(h.child), "fold": str(h.fold)}
                   for h in st.hinges],
        "stacked": np.asarray(st.stacked, dtype=np.int64).tolist(),
    }
    metrics = {k: v for k, v in st.metrics.items() if k not in TIME_KEYS}
    if metrics:
        d["metrics"] = _plain(metrics)
    return d
