"""The run folder: every file of a stack or build run, written by one list of writers.

``BUILD_WRITERS`` (``fabkit build``, spec ``build-folder.md``) and ``STACK_WRITERS``
(``fabkit stack``) are the lists :func:`export_folder` runs in order into a temporary folder
that replaces the run folder only when all of them succeeded. A writer is a function
``(job, folder, options) -> {file name: count}`` (count: triangles, objects, solids or rows;
None when there is nothing to count); ``job`` is a :class:`fabkit.pipeline.Build` (build
writers) or a :class:`fabkit.pipeline.StackResult`. A new file of the build folder is one
writer inserted before ``write_run_json`` (docs/DEVELOPING.md, "Extending a build").
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fabkit.export.folder import MARKER, atomic_output_dir, write_json
from fabkit.fabrication.assembly import Assembly
from fabkit.piles import pile_hex
from fabkit.progress import SILENT, Progress


@dataclass(frozen=True)
class ExportOptions:
    """``step``: write the STEP files; ``report``: pictures and report.html; ``out``: the
    folder the run is being written to (writers write into the temporary folder they are
    given, never here); ``folded``: also the folded state's files."""

    step: bool = True
    report: bool = True
    progress: Progress = SILENT
    out: Path | None = None
    folded: bool = True  # False: only the stacked-state files (tests that slice the stack)
    workers: int | None = None  # processes for the STEP files (None: every core, at most 2)


Writer = Callable[[Any, Path, ExportOptions], dict]


def body_colours(asm: Assembly) -> list[str]:
    """"#RRGGBB" of every body: its pile's colour (a hinge body: its parent panel's pile)."""
    return [pile_hex(int(asm.piles[b.panel])) for b in asm.bodies]


def _cache(asm: Assembly):
    from fabkit.export.meshes import assembly_meshes

    return assembly_meshes(asm)


def write_meshes(build, out: Path, opts: ExportOptions) -> dict:
    """Every mesh file pair (STL and 3MF) of the build (:func:`mesh_jobs`): stacked, folded,
    closures and plate-N; {file: triangles or parts}. The files are independent: from
    :data:`PARALLEL_BODIES` bodies on they are written by up to ``opts.workers`` forked
    processes (the meshes and the stack's triangle text made once, before the fork, and
    shared), the 3MF files first (the longer ones); the bytes do not depend on the worker
    count. Raises RuntimeError if a part mesh is not closed (a bug)."""
    from fabkit.export.meshes import all_closed, prepare_3mf
    from fabkit.parallel import default_workers, ordered_map

    asm = build.assembly
    cache = _cache(asm)
    jobs = mesh_jobs(build, opts)
    for job in jobs:  # every part once (every file places the same meshes)
        for k in job.keys:
            cache.get(k)
    bad = all_closed(cache.meshes)
    if bad is not None:
        raise RuntimeError(f"part mesh not closed: {bad}")
    prepare_3mf(jobs[0].keys, jobs[0].transforms, cache, jobs[0].colours)  # the stack's
    workers = default_workers() if opts.workers is None else opts.workers
    files = [(n, f) for f in ("3mf", "stl") for n in range(len(jobs))]  # longest first
    written: dict = {}
    with opts.progress.step("mesh exports", total=len(files)) as advance:
        for got in ordered_map(_write_file, files, workers=workers if
                               len(asm.bodies) >= PARALLEL_BODIES else 1,
                               shared=(out, cache, jobs), fork=True,
                               on_result=lambda _r: advance(1)):
            written.update(got)
    return {k: written[k] for k in sorted(written)}


PARALLEL_BODIES = 256
"""Bodies from which write_meshes writes its file pairs in several processes."""


@dataclass(frozen=True)
class MeshJob:
    """One file pair: ``stem``.stl and ``stem``.3mf of the bodies ``names`` (part ``keys``,
    placed by ``transforms``, "#RRGGBB" ``colours``), the 3MF's one object ``object_name``."""

    stem: str
    names: list
    keys: list
    transforms: np.ndarray
    colours: list
    object_name: str = "stack"


def mesh_jobs(build, opts: ExportOptions) -> list[MeshJob]:
    """The build's mesh file pairs, the stack's first:

    - stacked, folded (``opts.folded``): every body of the stack; the folded files stand
      where unfold.json's last frame has them, upright (export.orient.folded_placement);
    - plate-N, for every plate of a build for a bed that prints on more than one plate
      (printers.lay_out_plates): each one print job, the plate's bodies (the stack's, the
      clips') as one object whose parts carry their names, in that plate's own bed
      coordinates (its corner at x = y = 0, the bed at z = 0), so that a slicer takes each
      file as it is. One plate: stacked.3mf with closures.3mf is that plate, and no plate
      file is written;
    - closures, when the template has closures: the cut-edge closure clips as printed,
      standing beside the stack on the same bed (in stacked.3mf's coordinates: print them
      with it). They are loose parts, pressed in once unfolded, so they are not bodies of
      stacked.3mf / unfold.json (unfold-format.md).
    Cost: O(bodies)."""
    from fabkit.export.orient import folded_placement

    asm = build.assembly
    keys = [b.part for b in asm.bodies]
    names = [b.name for b in asm.bodies]
    colours = body_colours(asm)
    jobs = [MeshJob("stacked", names, keys, asm.transforms(), colours)]
    if opts.folded:  # the unfolding's end, upright
        jobs.append(MeshJob("folded", names, keys, folded_placement(asm), colours))
    plates = getattr(build, "plates", None) or []
    if len(plates) >= 2:
        bodies, tr = asm.printed()
        index = {b.name: i for i, b in enumerate(bodies)}
        pile = [int(asm.piles[b.panel]) for b in bodies]  # a clip: its panel a's pile
        for p in plates:
            ix = [index[name] for name in p.bodies]
            move = np.eye(4)
            move[0, 3], move[1, 3] = -p.origin[0], -p.origin[1]
            jobs.append(MeshJob(f"plate-{p.number}", [bodies[i].name for i in ix],
                                [bodies[i].part for i in ix], move @ tr[ix],
                                [pile_hex(pile[i]) for i in ix], f"plate-{p.number}"))
    if asm.closures:
        clips = asm.closure_bodies()
        jobs.append(MeshJob("closures", [b.name for b in clips], [b.part for b in clips],
                            np.stack([c.bed for c in asm.closures]),
                            [pile_hex(int(asm.piles[c.a])) for c in asm.closures],
                            "closures"))
    return jobs


def _write_file(shared, item: tuple[int, str]) -> dict:
    """The file of ``item`` (mesh job number, "3mf" or "stl") of ``shared`` (out, cache,
    jobs): {file: parts or triangles}. Each file places its bodies itself (a few matrix
    products), so that the STL and 3MF of one job can be written by two processes."""
    from fabkit.export.meshes import place, write_3mf, write_stl

    out, cache, jobs = shared
    n, kind = item
    j = jobs[n]
    pl = place(j.keys, j.transforms, cache)
    path = out / f"{j.stem}.{kind}"
    if kind == "stl":
        return {path.name: write_stl(path, j.keys, j.transforms, cache, placed=pl)}
    return {path.name: write_3mf(path, j.names, j.keys, j.transforms, cache, j.colours,
                                 object_name=j.object_name, placed=pl)}


def write_bom_csv(build, out: Path, _opts: ExportOptions) -> dict:
    """bom.csv, one row per body; {file: rows}."""
    from fabkit.export.bom import write_bom

    return {"bom.csv": write_bom(out / "bom.csv", build.assembly)}


def write_template_json(build, out: Path, _opts: ExportOptions) -> dict:
    """template.json: the template as used (overrides applied), so `fabkit check` rebuilds
    the same bodies."""
    write_json(out / "template.json", build.template.fields)
    return {"template.json": None}


def write_step_files(build, out: Path, opts: ExportOptions) -> dict:
    """stacked.step and folded.step (when ``opts.step``), sharing the parts' B-reps and text
    (export.step.write_steps); {file: solids}."""
    if not opts.step:
        return {}
    from fabkit.export.orient import folded_placement
    from fabkit.export.step import StepParts, products, write_steps
    from fabkit.parallel import default_workers

    asm = build.assembly
    parts = StepParts.of(asm)
    label = asm.stacking.surface.name
    files = {out / "stacked.step": asm.transforms()}
    if opts.folded:
        files[out / "folded.step"] = folded_placement(asm)
    workers = default_workers() if opts.workers is None else opts.workers
    kinds = len({repr(p.key) for p in products(asm)[0]})
    with opts.progress.step("STEP export", total=kinds) as advance:
        solids = write_steps(files, asm, parts, label, workers=workers, on_part=advance)
    return {p.name: n for p, n in zip(files, solids, strict=True)}


def write_unfold_json(build, out: Path, _opts: ExportOptions) -> dict:
    """unfold.json: the build's unfolding plan (``fabkit.unfold/1``), when it has one
    (run.json's "motion" says why not otherwise); {file: frames}."""
    if getattr(build, "plan", None) is None:
        return {}
    from fabkit.exchange.unfold_json import write_unfold

    write_unfold(build.plan, out / "unfold.json")
    return {"unfold.json": build.plan.n_frames}


def write_checks_json(build, out: Path, _opts: ExportOptions) -> dict:
    """checks.json: the build's check report (``status`` per check)."""
    write_json(out / "checks.json", build.checks.to_dict())
    return {"checks.json": len(build.checks.results)}


class _Placed:
    """A part's mesh placed as one body, with what report.render_solids reads of a trimesh
    (vertices, faces, face_normals, bounding_box): the part's unit normals are computed once
    and turned per body, so 2000 bodies cost no trimesh objects (issue 9.6)."""

    _BOX = np.array([[0, 2, 1], [1, 2, 3], [4, 5, 6], [5, 7, 6], [0, 1, 4], [1, 5, 4],
                     [2, 6, 3], [3, 6, 7], [0, 4, 2], [2, 4, 6], [1, 3, 5], [3, 7, 5]])

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, face_normals: np.ndarray):
        self.vertices, self.faces, self.face_normals = vertices, faces, face_normals

    _CORNER = (np.arange(8)[:, None] >> np.arange(3)[None, :] & 1).astype(bool)  # k >> a & 1

    @property
    def bounding_box(self) -> _Placed:
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        corners = np.where(self._CORNER, hi, lo)
        tri = corners[self._BOX]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        out = np.sign(np.einsum("ij,ij->i", n, tri.mean(axis=1) - (lo + hi) / 2))
        n = n * out[:, None] / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        return _Placed(corners, self._BOX, n)


def _unit_normals(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    a, b = v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]
    n = np.empty_like(a)  # numpy.cross component by component (the same floats, 3x faster)
    n[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    n[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    n[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    ln = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, ln, out=np.zeros_like(n), where=ln > 0)


def write_solid_pictures(build, out: Path, opts: ExportOptions) -> dict:
    """solids-stacked.png and solids-folded.png (when ``opts.report``), coloured by pile; from
    PARALLEL_BODIES bodies the two pictures are drawn in two forked processes (the same bytes)."""
    if not opts.report:
        return {}
    from fabkit.parallel import default_workers, ordered_map
    from fabkit.piles import pile_rgb

    asm = build.assembly
    colours = [pile_rgb(int(asm.piles[b.panel])) for b in asm.bodies]
    workers = default_workers() if opts.workers is None else opts.workers
    with opts.progress.step("pictures"):
        got = ordered_map(_solid_picture, [0.0, 1.0],
                          workers=workers if len(asm.bodies) >= PARALLEL_BODIES else 1,
                          shared=(asm, out, colours), fork=True)
    return {Path(p).name: None for paths in got for p in paths}


def _solid_picture(shared, t: float) -> list:
    """solids-stacked.png (``t`` 0) or solids-folded.png (``t`` 1): the bodies placed at
    fraction t of the unfolding, in the painter's order of their panels' slab centres (the
    panel frame's slab is [0, s] x [0, s] x [0, t], kinematics.stacked_frame)."""
    from fabkit.report import render_solids

    asm, out, colours = shared
    cache = _cache(asm)
    normals: dict = {}
    placed = []
    for b, m in zip(asm.bodies, asm.transforms(t), strict=True):
        v, tri = cache.get(b.part)
        k = repr(b.part)
        if k not in normals:
            normals[k] = _unit_normals(v, tri)
        r = m[:3, :3]
        placed.append(_Placed(v @ r.T + m[:3, 3], tri, normals[k] @ r.T))
    dims = asm.template.dimensions()
    mid = np.array([dims.edge / 2, dims.edge / 2, dims.thickness / 2, 1.0])
    own = np.array([b.panel for b in asm.bodies])
    centres = (asm.panel_frames(t)[own] @ mid)[:, :3]
    stacked, folded = (placed, []) if t == 0.0 else ([], placed)
    return render_solids(stacked, folded, out, colors=colours, centres=(centres, centres))


def write_stacking_json(job, out: Path, _opts: ExportOptions) -> dict:
    """stacking.json (``fabkit.stacking/1``)."""
    from fabkit.exchange.stacking_json import write_stacking

    write_stacking(job.stacking, out / "stacking.json")
    return {"stacking.json": job.stacking.n}


def write_stack_pictures(job, out: Path, opts: ExportOptions) -> dict:
    """model.png, stacked.png, tree.png (when ``opts.report``)."""
    if not opts.report:
        return {}
    from fabkit.report import render_pictures

    return {Path(p).name: None for p in render_pictures(job.stacking, out)}


def write_run_json(job, out: Path, opts: ExportOptions) -> dict:
    """run.json: the job's record (command line, options, figures, timings) and the list of
    every file of the folder (including report.html, written after it)."""
    files = sorted({p for p in os.listdir(out) if p != MARKER} | {"run.json"}
                   | ({"report.html"} if opts.report else set()))
    rec = job.record(**({"step": opts.step} if hasattr(job, "assembly") else {}),
                     report=opts.report)
    rec["files"] = files
    exports = getattr(job, "exports", None)
    if exports:
        rec["exports"] = exports
    write_json(out / "run.json", rec)
    return {"run.json": None}


def write_report_html(job, out: Path, opts: ExportOptions) -> dict:
    """report.html (when ``opts.report``); reads the folder's other files."""
    if not opts.report:
        return {}
    from fabkit.report import write_report

    write_report(out, stacking=job.stacking, pictures=False, own_plan=True)
    return {"report.html": None}


BUILD_WRITERS: list[Writer] = [write_meshes, write_bom_csv,
                               write_template_json, write_step_files, write_unfold_json,
                               write_checks_json, write_solid_pictures, write_stacking_json,
                               write_stack_pictures, write_run_json, write_report_html]
"""The files of a build folder, in the order written (run.json and report.html last: they
list and show the others)."""

STACK_WRITERS: list[Writer] = [write_stacking_json, write_stack_pictures, write_run_json,
                               write_report_html]
"""The files of a ``fabkit stack`` folder."""


def export_folder(job, out: Path, writers: list[Writer], opts: ExportOptions) -> list[str]:
    """Run ``writers`` into a temporary folder that replaces ``out`` as a whole on success
    (``fabkit.export.folder.atomic_output_dir``); returns the sorted names of every file
    written. ``job.exports`` receives {file: count}; a Build's ``timings`` get ``export`` and
    ``total``. Raises InputError for a bad ``out`` (nothing written)."""
    from dataclasses import replace

    opts = replace(opts, out=Path(out))
    t0 = time.perf_counter()
    exports: dict = {}
    with atomic_output_dir(Path(out)) as tmp:
        for writer in writers:
            if writer is write_run_json:
                timings = getattr(job, "timings", None)
                if timings is not None:
                    timings["export"] = time.perf_counter() - t0
                    timings["total"] = sum(v for k, v in timings.items() if k != "total")
                job.exports = {k: v for k, v in sorted(exports.items()) if v is not None}
            exports.update(writer(job, tmp, opts))
        files = sorted(p for p in os.listdir(tmp) if p != MARKER)
    return files


def export_all(asm: Assembly, out: Path, progress: Progress = SILENT, step: bool = True,
               folded: bool = True) -> dict:
    """The assembly's own files (STL, 3MF, BOM, template.json, STEP; ``folded``: also the
    folded state's) into the existing folder ``out``, without checks, pictures or run
    record; returns {file: count}."""
    from types import SimpleNamespace

    job = SimpleNamespace(assembly=asm, template=asm.template)
    opts = ExportOptions(step=step, report=False, progress=progress, out=Path(out),
                         folded=folded)
    written: dict = {}
    for writer in (write_meshes, write_bom_csv, write_template_json,
                   write_step_files):
        written.update(writer(job, Path(out), opts))
    return written


__all__ = ["BUILD_WRITERS", "STACK_WRITERS", "ExportOptions", "Writer", "body_colours",
           "export_all", "export_folder"]


def write_coupon(coupon, out: Path) -> dict:
    """The coupon folder (replaced as a whole): coupon.stl, coupon.3mf (the bodies side by side
    as they print) and coupon.json (clearances and measured pin gaps); {file: triangles or
    None}. Cost: one mesh per body."""
    import numpy as np

    from fabkit.export.folder import atomic_output_dir, write_json
    from fabkit.export.meshes import MeshCache, write_3mf, write_stl

    parts = {b.name: b.solid for b in coupon.bodies}
    names = [b.name for b in coupon.bodies]
    cache = MeshCache(lambda k: parts[k])
    eye = np.repeat(np.eye(4)[None], len(names), axis=0)
    with atomic_output_dir(Path(out)) as tmp:
        tris = write_stl(tmp / "coupon.stl", names, eye, cache, header="fabkit coupon")
        write_3mf(tmp / "coupon.3mf", names, names, eye, cache, object_name="coupon")
        write_json(tmp / "coupon.json", {"template": coupon.template.name,
                                         "clearances_mm": coupon.clearances,
                                         "measured_pin_gap_mm": coupon.measured})
    return {"coupon.stl": tris, "coupon.3mf": None, "coupon.json": None}

