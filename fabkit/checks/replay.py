"""Replay ``unfold.json`` against the two 3MF files of a build folder (unfold-format.md).

Only the files are used, as the spec says anyone can: ``unfold.json``, ``stacked.3mf``
(every body as printed) and ``folded.3mf`` (the shape). :func:`replay` checks, in order:

1. complete: every body of stacked.3mf listed once with a panel as carrier (a panel carries
   itself), the same bodies in folded.3mf, every hinge's parent and child panels, the hinges
   one tree rooted at ``root``, frame 0 all zeros, every step's frames in range;
2. small steps: between consecutive frames no point of any body moves more than 2 mm (the
   bound from each body's box corners; where it exceeds 2 mm, the body's vertices exactly);
3. no collision: in every frame no two bodies intersect by more than 1 mm^3. Frame 0 tests
   every pair (broad phase); later frames, in runs where the same hinges turn, only pairs
   across the pieces of the tree cut at those hinges (the others keep their relative
   placements), every frame of the run at once for the broad phase. The narrow phase is
   exact (:class:`fabkit.motion.collide.Narrow`): the manifold3d boolean volume, except
   where a cheaper proof settles it -- FCL finds the surfaces apart with neither body inside
   the other (volume 0), or, for two bodies of one hinge, the boolean of one with the
   cylinder about the axis that holds the other at every angle is within the limit;
4. the end is the shape: the last frame puts every body where folded.3mf has it within
   0.05 mm, as the files are (no rigid fit: the build roots the unfolding on a panel that
   keeps the shape upright, fabkit.motion.upright, and writes folded.3mf where it ends).

3MF forms read (build-folder.md): one named object per body (a mesh, or components placed by
their transforms), one object whose components reference named objects, and one mesh object
whose named parts are triangle ranges of PrusaSlicer's ``Metadata/Slic3r_PE_model.config``.
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from manifold3d import Manifold, Mesh

from fabkit.checks.collide import candidate_pairs as sweep_pairs
from fabkit.checks.collide import world_aabbs
from fabkit.checks.solids import CheckResult
from fabkit.errors import InputError
from fabkit.motion.collide import BodySet, Joint, Narrow, candidate_triples
from fabkit.motion.plan import Plan
from fabkit.motion.tree import HingeTree
from fabkit.parallel import default_workers, ordered_map

MAX_STEP_MM = 2.0
MAX_OVERLAP_MM3 = 1.0
END_TOL_MM = 0.05
WORST = 20
_CHUNK = 256
"""Frames replayed at once (memory: frames x bodies x 4 x 4 floats)."""

_NS = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"
_SLIC3R = "Metadata/Slic3r_PE_model.config"


@dataclass
class MeshBody:
    """One body of a 3MF file in world coordinates."""

    vertices: np.ndarray  # (V, 3)
    triangles: np.ndarray  # (T, 3)


def _transform(attr: str | None) -> np.ndarray:
    m = np.eye(4)
    if attr:
        v = [float(x) for x in attr.split()]
        if len(v) != 12:
            raise ValueError(f"transform {attr!r} has {len(v)} numbers, not 12")
        m[:3, :3] = np.array(v[:9]).reshape(3, 3).T
        m[:3, 3] = v[9:]
    return m


def read_3mf_bodies(path: str | Path) -> dict[str, MeshBody]:
    """{body name: mesh in world coordinates} of a 3MF in any of the forms of build-folder.md.

    InputError if the file cannot be read or names a body twice. Cost: O(file size)."""
    p = Path(path)
    try:
        with zipfile.ZipFile(p) as z:
            model = ET.fromstring(z.read("3D/3dmodel.model"))
            config = ET.fromstring(z.read(_SLIC3R)) if _SLIC3R in z.namelist() else None
        return _bodies(model, config)
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError, ValueError, StopIteration,
            TypeError) as exc:
        raise InputError(f"{p}: cannot be read as a 3MF of named bodies ({exc}); rebuild "
                         "the folder") from None


def _bodies(model: ET.Element, config: ET.Element | None) -> dict[str, MeshBody]:
    objects = {o.get("id"): o for o in model.iter(f"{_NS}object")}
    ranges: dict[str, list[tuple[str, int, int]]] = {}
    if config is not None:
        for o in config.iter("object"):
            vols = []
            for vol in o.iter("volume"):
                name = next(m.get("value") for m in vol.iter("metadata")
                            if m.get("key") == "name")
                vols.append((name, int(vol.get("firstid")), int(vol.get("lastid"))))
            ranges[o.get("id")] = vols
    out: dict[str, MeshBody] = {}

    def add(name: str | None, v: np.ndarray, t: np.ndarray) -> None:
        if not name:
            raise ValueError("a body has no name")
        if name in out:
            raise ValueError(f"body {name!r} appears twice")
        out[name] = MeshBody(v, t)

    def mesh_of(obj: ET.Element) -> tuple[np.ndarray, np.ndarray] | None:
        mesh = obj.find(f"{_NS}mesh")
        if mesh is None:
            return None
        v = np.array([[float(e.get(k)) for k in "xyz"] for e in mesh.iter(f"{_NS}vertex")],
                     dtype=float).reshape(-1, 3)
        t = np.array([[int(e.get(k)) for k in ("v1", "v2", "v3")]
                      for e in mesh.iter(f"{_NS}triangle")], dtype=np.int64).reshape(-1, 3)
        return v, t

    def placed(obj: ET.Element, m: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        got = mesh_of(obj)
        if got is not None:
            v, t = got
            return [(v @ m[:3, :3].T + m[:3, 3], t)]
        parts = []
        for c in obj.iter(f"{_NS}component"):
            parts += placed(objects[c.get("objectid")], m @ _transform(c.get("transform")))
        return parts

    def merged(parts):
        vs, ts, n = [], [], 0
        for v, t in parts:
            vs.append(v)
            ts.append(t + n)
            n += len(v)
        return np.concatenate(vs), np.concatenate(ts)

    for item in model.iter(f"{_NS}item"):
        oid = item.get("objectid")
        obj = objects[oid]
        m = _transform(item.get("transform"))
        got = mesh_of(obj)
        if got is not None and oid in ranges:
            v, t = got
            v = v @ m[:3, :3].T + m[:3, 3]
            for name, a, b in ranges[oid]:
                tt = t[a:b + 1]
                used, inv = np.unique(tt, return_inverse=True)
                add(name, v[used], inv.reshape(-1, 3))
            continue
        comps = list(obj.findall(f"{_NS}components/{_NS}component"))
        if got is None and len(comps) > 1:  # one stack object: each component a named body
            for c in comps:
                ref = objects[c.get("objectid")]
                add(ref.get("name"), *merged(placed(ref, m @ _transform(c.get("transform")))))
            continue
        add(obj.get("name"), *merged(placed(obj, m)))
    return out


@dataclass
class Folder:
    """What the replay reads: the plan and both states' bodies."""

    plan: Plan
    stacked: dict[str, MeshBody]
    folded: dict[str, MeshBody]


def read_folder(d: str | Path) -> Folder:
    """unfold.json, stacked.3mf and folded.3mf of a build folder; InputError if one is missing
    or unreadable."""
    from fabkit.exchange.unfold_json import read_unfold

    d = Path(d)
    for name in ("unfold.json", "stacked.3mf", "folded.3mf"):
        if not (d / name).is_file():
            raise InputError(f"{d / name}: not found; give a folder written by 'fabkit build'")
    return Folder(read_unfold(d / "unfold.json"), read_3mf_bodies(d / "stacked.3mf"),
                  read_3mf_bodies(d / "folded.3mf"))


def _complete(f: Folder) -> tuple[list[str], HingeTree | None, dict]:
    plan = f.plan
    bad: list[str] = []
    names = [n for n, _ in plan.bodies]
    seen: set[str] = set()
    for n in names:
        if n in seen:
            bad.append(f"body {n} listed twice")
        seen.add(n)
    for n in sorted(set(f.stacked) - seen):
        bad.append(f"body {n} of stacked.3mf is not in unfold.json")
    for n in sorted(seen - set(f.stacked)):
        bad.append(f"body {n} of unfold.json is not in stacked.3mf")
    for n in sorted(set(f.stacked) ^ set(f.folded)):
        bad.append(f"body {n} is in one of stacked.3mf and folded.3mf only")
    carrier = dict(plan.bodies)
    panels = sorted(n for n, c in plan.bodies if n == c)
    index = {n: i for i, n in enumerate(panels)}
    for n, c in plan.bodies:
        if c not in index:
            bad.append(f"body {n}: its carrier {c} is not a panel (a panel carries itself)")
    if plan.root not in index:
        bad.append(f"root {plan.root} is not a panel")
    hnames = [h.name for h in plan.hinges]
    if len(set(hnames)) != len(hnames):
        bad.append("a hinge name appears twice")
    for h in plan.hinges:
        for role, n in (("parent", h.parent), ("child", h.child)):
            if n not in index:
                bad.append(f"hinge {h.name}: its {role} {n} is not a panel")
    tree = None
    if not bad:
        try:
            tree = HingeTree.build(len(panels), index[plan.root],
                                   [index[h.parent] for h in plan.hinges],
                                   [index[h.child] for h in plan.hinges],
                                   np.array([h.axis[0] for h in plan.hinges]).reshape(-1, 3),
                                   np.array([np.subtract(h.axis[1], h.axis[0])
                                             for h in plan.hinges]).reshape(-1, 3))
        except ValueError as exc:
            bad.append(f"the hinges are not one tree rooted at {plan.root}: {exc}")
    if len(plan.frames) and np.abs(plan.frames[0]).max(initial=0.0) != 0.0:
        bad.append("frame 0 is not all zeros")
    carrier_index = {n: index.get(carrier[n], -1) for n in names}
    return bad, tree, carrier_index


def _manifold(b: MeshBody) -> Manifold:
    return Manifold(Mesh(vert_properties=np.ascontiguousarray(b.vertices, dtype=np.float32),
                         tri_verts=np.ascontiguousarray(b.triangles, dtype=np.uint32)))


def replay(f: Folder) -> CheckResult:
    """Check the plan of ``f`` (see the module docstring); "unfold" in checks.json. Cost:
    O(bodies) per frame for the step bound, O(moving x static) for the broad phase, and per
    near pair and frame one FCL test (~80 us) or one boolean (~0.5 ms; hinge pairs whose
    cylinder bound holds need none after the first)."""
    t0 = time.perf_counter()
    plan = f.plan
    worst, tree, cidx = _complete(f)
    measured: dict = {"frames": plan.n_frames, "steps": len(plan.steps),
                      "hinges": len(plan.hinges), "bodies": len(plan.bodies)}
    if worst:
        measured["complete"] = False
        return CheckResult("unfold", False, measured, worst[:WORST],
                           seconds=time.perf_counter() - t0)
    measured["complete"] = True
    names = [n for n, _ in plan.bodies]
    carrier = np.array([cidx[n] for n in names], dtype=np.int64)
    mesh = [f.stacked[n] for n in names]
    solids = [_manifold(b) for b in mesh]
    box = np.array([np.concatenate([b.vertices.min(axis=0), b.vertices.max(axis=0)])
                    for b in mesh])
    lo, hi = box[:, :3], box[:, 3:]
    corners = np.stack([np.where(np.array([i & 1, i & 2, i & 4], bool), hi, lo)
                        for i in range(8)], axis=1)  # (B, 8, 3)
    bodies = BodySet(list(range(len(names))), lambda k: solids[k], box)
    rad = np.radians(plan.frames)
    joints = {}
    for h in range(len(plan.hinges)):
        pc = (int(tree.parent[h]), int(tree.child[h]))
        joints[pc] = joints[pc[::-1]] = Joint(tree.point[h], tree.direction[h])

    def joint(a: int, b: int) -> Joint | None:
        return joints.get((int(carrier[a]), int(carrier[b])))

    # 2. and 3., in parts of the frames (forked processes when the plan is long)
    ctx = _Replay(tree, carrier, rad, corners, [b.vertices for b in mesh], bodies, joint)
    parts = _parts(plan.n_frames)
    done = ordered_map(_replay_frames, parts, _workers(len(parts)), ctx, fork=True)
    pairs_tested = sum(g.pairs for g in done)
    overlaps = [o for g in done for o in g.overlaps]
    jumps = [j for g in done for j in g.jumps]
    max_step = max([0.0] + [g.max_step for g in done])
    counts = {k: sum(g.counts[k] for g in done) for k in done[0].counts}
    # 4. the end against folded.3mf, as it is (the spec: no rigid fit in between)
    end = (tree.motions_many(rad[-1:])[0][carrier] if len(rad)
           else np.tile(np.eye(4), (len(names), 1, 1)))
    dev = np.zeros(len(names))
    for i, n in enumerate(names):
        m = end[i]
        got = mesh[i].vertices @ m[:3, :3].T + m[:3, 3]
        want = f.folded[n].vertices
        if len(got) == len(want):
            dev[i] = float(np.linalg.norm(got - want, axis=1).max())
        else:
            from scipy.spatial import cKDTree

            dev[i] = max(float(cKDTree(want).query(got)[0].max()),
                         float(cKDTree(got).query(want)[0].max()))
    worst = []
    for step, k, b in sorted(jumps, key=lambda x: (-x[0], x[1]))[:WORST // 2]:
        worst.append(f"frame {k - 1} -> {k}: {names[b]} moves {step:.3g} mm "
                     f"(more than {MAX_STEP_MM:g})")
    for v, k, a, b in sorted(overlaps, key=lambda x: (-x[0], x[1]))[:WORST // 2]:
        worst.append(f"frame {k}: {names[a]} x {names[b]} overlap {v:.4g} mm^3")
    off = np.flatnonzero(dev > END_TOL_MM)
    for i in off[np.argsort(-dev[off], kind="stable")][:WORST // 2].tolist():
        worst.append(f"last frame: {names[i]} is {dev[i]:.3g} mm from folded.3mf")
    measured.update({
        "max_step_mm": round(max_step, 4), "step_limit_mm": MAX_STEP_MM,
        "frames_over_step": len(jumps),
        "colliding_frames": len({k for _, k, _, _ in overlaps}),
        "max_overlap_mm3": round(max((v for v, *_ in overlaps), default=0.0), 4),
        "overlap_limit_mm3": MAX_OVERLAP_MM3,
        "end_max_mm": round(float(dev.max(initial=0.0)), 4), "end_limit_mm": END_TOL_MM,
        "pairs_tested": pairs_tested, **counts,
    })
    ok = not jumps and not overlaps and not len(off)
    return CheckResult("unfold", ok, measured, worst, seconds=time.perf_counter() - t0)


REPLAY_PARTS = 2
"""Parts of a long plan's frames, replayed in forked processes (each with its own narrow
phase and caches; the figures are the parts' sums, the same whatever the number of cores)."""
PART_FRAMES = 1000
"""Plans with fewer frames are replayed as one part (a process start costs more)."""


@dataclass
class _Replay:
    """What every part of the replay reads (inherited by the forked processes)."""

    tree: HingeTree
    carrier: np.ndarray  # body -> panel index
    rad: np.ndarray  # (frames, hinges) radians
    corners: np.ndarray  # (B, 8, 3) the bodies' box corners in the stacked state
    vertices: list  # per body (V, 3), stacked state
    bodies: BodySet
    joint: Callable[[int, int], Joint | None]


@dataclass
class _Part:
    """Steps 2 and 3 of one part of the frames: pairs tested, overlaps (volume, frame, a,
    b), jumps (step, frame, body), the largest step, the narrow phase's counts."""

    pairs: int
    overlaps: list
    jumps: list
    max_step: float
    counts: dict


def _parts(n_f: int) -> list[tuple[int, int]]:
    """The frame ranges [f0, f1) of the replay's parts (frame 0 in the first): one part
    below PART_FRAMES frames, else REPLAY_PARTS of equal length; fixed by the plan alone."""
    k = 1 if n_f < PART_FRAMES else REPLAY_PARTS
    cuts = [round(i * n_f / k) for i in range(k + 1)]
    return list(zip(cuts, cuts[1:], strict=False))


def _workers(parts: int) -> int:
    """Processes for the parts: up to one a part on the cores there are; one inside a
    daemonic worker (which may not start processes)."""
    import multiprocessing

    if parts < 2 or multiprocessing.current_process().daemon:
        return 1
    return min(parts, default_workers())


def _replay_frames(ctx: _Replay, span: tuple[int, int]) -> _Part:
    """Steps 2 and 3 of :func:`replay` for the frames ``span`` = [f0, f1) (with f0 = 0,
    frame 0's every pair; the step into f0 from the frame before it). Cost: as
    :func:`replay`'s, for those frames."""
    f0, f1 = span
    tree, carrier, rad, corners, bodies = (ctx.tree, ctx.carrier, ctx.rad, ctx.corners,
                                           ctx.bodies)
    narrow = Narrow(bodies, joint=ctx.joint)
    pairs_tested = 0
    overlaps: list[tuple[float, int, int, int]] = []
    if f0 == 0:  # 3. collisions: frame 0 all pairs
        eye = np.tile(np.eye(4), (len(carrier), 1, 1))
        for a, b in sweep_pairs(world_aabbs(bodies.box, eye), 0.0).tolist():
            pairs_tested += 1
            v = narrow.overlap(a, b, eye[a], eye[b], MAX_OVERLAP_MM3)
            if v > MAX_OVERLAP_MM3:
                overlaps.append((v, 0, a, b))
        f0 = 1
    max_step = 0.0
    jumps: list[tuple[float, int, int]] = []
    prev = tree.motions(rad[f0 - 1])[carrier] if f0 < f1 else None
    corners_t = np.ascontiguousarray(corners.transpose(0, 2, 1))  # (B, 3, 8): matmul, not einsum
    for c0 in range(f0, f1, _CHUNK):
        c1 = min(f1, c0 + _CHUNK)
        cur = tree.motions_many(rad[c0:c1])[:, carrier]  # (N, B, 4, 4) body motions
        before = np.concatenate([prev[None], cur[:-1]])
        # 2. step size: bound from box corners, exact vertices where the bound is over 2 mm
        d = cur - before
        moves = np.matmul(d[..., :3, :3], corners_t) + d[..., :3, 3, None]  # (N, B, 3, 8)
        disp = np.sqrt((moves * moves).sum(axis=2)).max(axis=2)
        for n, b in zip(*np.nonzero(disp > MAX_STEP_MM), strict=True):
            v = ctx.vertices[b]
            disp[n, b] = float(np.linalg.norm(v @ d[n, b, :3, :3].T + d[n, b, :3, 3],
                                              axis=1).max())
        step = disp.max(axis=1)
        max_step = max(max_step, float(step.max(initial=0.0)))
        for n in np.flatnonzero(step > MAX_STEP_MM).tolist():
            jumps.append((float(step[n]), c0 + n, int(np.argmax(disp[n]))))
        # 3. later frames: runs of frames in which the same hinges turn; the bodies of one
        # piece of the tree cut at those hinges keep their relative placements, so only pairs
        # across pieces are tested, every frame of the run at once
        moved = rad[c0:c1] != rad[c0 - 1:c1 - 1]
        n = 0
        while n < len(moved):
            m = n + 1
            while m < len(moved) and (moved[m] == moved[n]).all():
                m += 1
            piece = tree.pieces(moved[n])[carrier]
            for g in range(int(piece.max()) + 1 if moved[n].any() else 0):
                ia = np.flatnonzero(piece == g)
                ib = np.flatnonzero(piece > g)
                if not len(ia) or not len(ib):
                    continue
                ff, pa, pb = candidate_triples(bodies, cur[n:m, ia], ia, cur[n:m, ib], ib)
                order = np.lexsort((ib[pb], ia[pa], ff))
                for fr, x, y in zip(ff[order].tolist(), ia[pa][order].tolist(),
                                    ib[pb][order].tolist(), strict=True):
                    a, b = min(x, y), max(x, y)
                    pairs_tested += 1
                    v = narrow.overlap(a, b, cur[n + fr, a], cur[n + fr, b], MAX_OVERLAP_MM3)
                    if v > MAX_OVERLAP_MM3:
                        overlaps.append((v, c0 + n + fr, a, b))
            n = m
        prev = cur[-1]
    counts = {"booleans": narrow.booleans, "fcl_tests": narrow.fcl_tests,
              "hinge_pairs_bounded": narrow.certified}
    return _Part(pairs_tested, overlaps, jumps, max_step, counts)


def replay_folder(d: str | Path) -> CheckResult:
    """:func:`replay` of the build folder ``d`` (reads the three files)."""
    return replay(read_folder(d))


def folder_from_assembly(asm, plan: Plan) -> Folder:
    """The replay's input from a built assembly and its plan, without files: the bodies'
    meshes in the stacked state and in the folded state (the same meshes stacked.3mf and
    folded.3mf get). Cost: O(triangles)."""
    from fabkit.export.meshes import MeshCache

    cache = MeshCache(lambda k: asm.builder.pin() if k == "pin" else asm.builder.panel(k))

    def bodies(transforms):
        out = {}
        for b, m in zip(asm.bodies, transforms, strict=True):
            v, t = cache.get(b.part)
            out[b.name] = MeshBody(v @ m[:3, :3].T + m[:3, 3], t)
        return out

    from fabkit.motion.upright import folded_transforms

    root = next(b.panel for b in asm.bodies if b.name == plan.root)
    return Folder(plan, bodies(asm.transforms()), bodies(folded_transforms(asm, root)))
