"""``fabkit models``: list the built-in models, or read one model or file and describe it."""

from __future__ import annotations

import argparse

from fabkit.cli import add_common
from fabkit.cli.common import emit
from fabkit.parse import int_option
from fabkit.surface.models import list_models
from fabkit.surface.readers import DEFAULT_RESOLUTION, MAX_PANELS, SUFFIXES, load_surface

EPILOG = f"""\
examples:
  fabkit models                        # the built-in models and their face counts
  fabkit models mountain-34            # size and faces of one model
  fabkit models bunny.stl --pitch 5    # how a file is read: 5 mm panels
  fabkit models --json

A SOURCE is a built-in model name or a file: {' '.join(SUFFIXES)}.
Triangle meshes are voxelized (--resolution {DEFAULT_RESOLUTION} panels along the longest side
unless --pitch or --resolution is given); at most {MAX_PANELS} panels.
"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "models",
        help="list the built-in models, or describe how a model or file is read",
        description="Without SOURCE, list the built-in models (name, faces, description). "
        "With SOURCE, read it as fabkit would and describe the surface: panels, size, "
        "pieces and the repairs made while reading.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", nargs="?", help="built-in model name or input file")
    p.add_argument("--pitch", type=float, default=None,
                   help="triangle meshes: panel edge in file units (usually mm)")
    p.add_argument("--resolution", type=int_option, default=None,
                   help=f"triangle meshes: panels along the longest side "
                   f"(default {DEFAULT_RESOLUTION})")
    add_common(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.source is None:
        rows = list_models()
        width = max(len(n) for n, _, _ in rows)
        lines = [f"{'name':<{width}}  {'faces':>5}  description"]
        lines += [f"{n:<{width}}  {f:>5}  {d}" for n, f, d in rows]
        data = {"models": [{"name": n, "faces": f, "description": d} for n, f, d in rows]}
        emit(args, "\n".join(lines), data)
        return 0
    s = load_surface(args.source, pitch=args.pitch, resolution=args.resolution)
    ext = [int(e) for e in s.extents()]
    open_edges = sum(1 for uses in s.edge_faces().values() if len(uses) == 1)
    data = {"name": s.name, "source": args.source, "faces": s.n_faces,
            "vertices": int(len(s.vertices)), "extents": ext, "closed": open_edges == 0,
            "boundary_edges": open_edges, "notes": list(s.notes)}
    human = [f"{s.name}: {s.n_faces} panels, {len(s.vertices)} vertices, "
             f"{ext[0]} x {ext[1]} x {ext[2]} panels, "
             + ("closed" if open_edges == 0 else f"open ({open_edges} boundary edges)")]
    human += [f"  note: {n}" for n in s.notes]
    emit(args, "\n".join(human), data)
    return 0
