"""The checks of an assembly (manifold3d), each returning a :class:`CheckResult`.

- :func:`check_solids`: every body a valid closed manifold with positive volume.
- :func:`check_stacked`: stacked state, no two bodies intersect (boolean volume <= VOLUME_TOL);
  bodies not joined by a hinge keep the template's gap (min_gap), joined ones min(g, c_a).
- :func:`check_hinges`: per hinge, the radial (pin shaft to knuckles) and axial (caps and
  neighbouring knuckles) clearances, min/median/max against the template (and never below
  the process's min_clearance, which catches a hand-edited zero clearance).
- :func:`check_folded`: the 3D state (unfold_frames t = 1): no overlaps; also the mismatch of
  panel centres against the ideal lattice (hinged and cut edges), measured and reported.

The unfolding motion is checked by the replay of its plan (checks/replay.py, "unfold").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from manifold3d import Error, Manifold

from fabkit.checks.collide import (
    GAP_TOL,
    VOLUME_TOL,
    PairMeter,
    candidate_pairs,
    measure_pairs,
    world_aabbs,
)
from fabkit.fabrication.assembly import Assembly, closure_offset
from fabkit.progress import SILENT, Progress

WORST = 5


@dataclass
class CheckResult:
    """Outcome of one check: what was measured, whether it holds, the worst offenders."""

    name: str
    ok: bool
    measured: dict
    worst: list = field(default_factory=list)
    fails: bool = True  # False: a reported finding that does not fail `fabkit check`
    seconds: float = 0.0

    @property
    def status(self) -> str:
        """``ok``, ``finding`` (reported, does not fail the build) or ``failed``: the one
        status vocabulary of the command output, checks.json and the report."""
        return "ok" if self.ok else ("failed" if self.fails else "finding")

    def line(self) -> str:
        parts = [f"{k}={_fmt(v)}" for k, v in self.measured.items() if not isinstance(v, dict)]
        s = f"{self.name:<15} {self.status:<7} " + ", ".join(parts) + f"  ({self.seconds:.2f} s)"
        if self.worst and not self.ok:
            s += "\n" + "\n".join(f"    {w}" for w in self.worst[:WORST])
        return s

    def to_dict(self) -> dict:
        return {"name": self.name, "status": self.status,
                "measured": _plain(self.measured), "worst": list(self.worst),
                "seconds": round(self.seconds, 3)}


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return round(float(x), 6)
    if isinstance(x, np.integer):
        return int(x)
    return x


def local_boxes(asm: Assembly, bodies: list | None = None) -> np.ndarray:
    """(B, 6) bounding box (min xyz, max xyz) of every body (default the assembly's; or
    ``bodies``, e.g. with the closure clips) in its part's frame, one bounding_box() per
    distinct part (PartBuilder.bounds: a numbered panel's is its kind's). Cost: O(B)."""
    bodies = asm.bodies if bodies is None else bodies
    cache: dict = {}
    out = np.empty((len(bodies), 6))
    for i, b in enumerate(bodies):
        k = repr(b.part)
        if k not in cache:
            cache[k] = asm.builder.bounds(b.part)
        out[i] = cache[k]
    return out


def _keys(bodies: list) -> list:
    return [b.part for b in bodies]


def _bracket(asm: Assembly, bodies: list):
    """PartBuilder.bracket when measuring numbered panels on their bounds pays for
    ``bodies`` (collide.PairMeter, PartBuilder.brackets_pay), else None."""
    pb = asm.builder
    return pb.bracket if pb.brackets_pay({repr(b.part): b.part for b in bodies}.values()) \
        else None


def _coarse(asm: Assembly, bodies: list):
    """PartBuilder.coarse_bracket where :func:`_bracket` measures on bounds, else None."""
    return asm.builder.coarse_bracket if _bracket(asm, bodies) is not None else None


def _part_of(asm: Assembly):
    def part(key):
        return asm.builder.pin() if key == "pin" else asm.builder.panel(key)
    return part


# --- 1. valid solids -------------------------------------------------------------------------
def check_solids(asm: Assembly) -> CheckResult:
    """Every distinct part (panel kinds, the pin) a valid closed oriented manifold with positive
    volume, and every placement a rigid motion (so every placed body is one too). Cost: O(B)."""
    t0 = time.perf_counter()
    seen: dict = {}
    bad = []
    bodies, tr = asm.printed()
    for b in bodies:
        k = repr(b.part)
        if k in seen:
            continue
        m = asm.part(b)
        st, vol = m.status(), m.volume()
        seen[k] = (b.name, vol, m.num_tri())
        if st != Error.NoError or m.is_empty() or not vol > 0:
            bad.append(f"{b.name}: status {st.name}, volume {vol:.4g} mm^3")
    dets = np.linalg.det(tr[:, :3, :3])
    ortho = np.abs(np.einsum("bji,bjk->bik", tr[:, :3, :3], tr[:, :3, :3]) - np.eye(3)).max()
    if np.abs(dets - 1).max() > 1e-9 or ortho > 1e-9:
        bad.append("a placement is not a rigid motion")
    vols = [v for _, v, _ in seen.values()]
    return CheckResult("solids", not bad, {
        "bodies": len(bodies), "closures": len(asm.closures), "distinct_parts": len(seen),
        "min_volume_mm3": float(min(vols)), "triangles": int(sum(
            seen[repr(b.part)][2] for b in bodies))}, bad,
        seconds=time.perf_counter() - t0)


# --- 2. stacked state ------------------------------------------------------------------------
def pair_check(asm: Assembly, bodies: list, transforms: np.ndarray, need_gap: float,
               progress: Progress, step: str):
    """Broad + narrow phase over ``bodies`` at ``transforms``: returns pairs, gaps, overlaps."""
    boxes = world_aabbs(local_boxes(asm, bodies), transforms)
    pairs = candidate_pairs(boxes, need_gap)
    meter = PairMeter(_part_of(asm), search=max(need_gap * 2, 0.5), touch=GAP_TOL,
                      bracket=_bracket(asm, bodies), coarse=_coarse(asm, bodies))
    with progress.step(step, total=len(pairs)) as advance:
        gaps, vols = measure_pairs(meter, _keys(bodies), transforms, pairs, advance)
    return pairs, gaps, vols, meter


def check_stacked(asm: Assembly, progress: Progress = SILENT) -> CheckResult:
    """Stacked state as printed (the stack and the closure clips beside it): no
    intersections; non-joined bodies >= g apart, joined ones >= min(g, c_a).
    Cost: broad phase O(B log B), one min_gap per distinct pair configuration."""
    t0 = time.perf_counter()
    tpl = asm.template
    bodies, tr = asm.printed()
    pairs, gaps, vols, meter = pair_check(asm, bodies, tr, tpl.gap, progress, "stacked pairs")
    joined = np.array([(int(i), int(j)) in asm.joined for i, j in pairs.tolist()], bool) \
        if len(pairs) else np.zeros(0, bool)
    floor = float(tpl.get("process.min_clearance"))
    need_joined = max(min(tpl.gap, tpl.axial_clearance, tpl.radial_clearance), floor)
    worst = []
    over = vols > VOLUME_TOL
    short = (~joined & (gaps < tpl.gap - GAP_TOL)) | (joined & (gaps < need_joined - GAP_TOL))
    bad = np.flatnonzero(over | short)
    order = bad[np.lexsort((gaps[bad], -vols[bad]))]
    for n in order[:20].tolist():
        i, j = pairs[n]
        what = (f"overlap {vols[n]:.4g} mm^3" if over[n] else
                f"gap {gaps[n]:.4g} mm < {need_joined if joined[n] else tpl.gap} mm")
        worst.append(f"{bodies[i].name} x {bodies[j].name}: {what}")
    free = gaps[~joined]
    measured = {
        "bodies": len(bodies), "closures": len(asm.closures), "pairs": int(len(pairs)),
        "distinct_configurations": meter.evaluated, "bracketed": meter.bracketed,
        "coarse": meter.coarse,
        "unbracketed": meter.unbracketed,
        "booleans": meter.booleans, "overlapping": int(over.sum()),
        "max_overlap_mm3": float(vols.max()) if len(vols) else 0.0,
        "volume_tol_mm3": VOLUME_TOL,
        "min_gap_unjoined_mm": float(free.min()) if len(free) else None,
        "required_gap_mm": tpl.gap,
        "min_gap_joined_mm": float(gaps[joined].min()) if joined.any() else None,
        "too_close": int(short.sum()),
    }
    return CheckResult("stacked", len(bad) == 0, measured, worst,
                       seconds=time.perf_counter() - t0)


# --- 3. hinge clearances ---------------------------------------------------------------------
def _hinge_box(asm: Assembly) -> Manifold:
    """Box around the canonical hinge's knuckle zone (pin frame), to isolate the knuckles."""
    tp = asm.template
    r = tp.knuckle_radius + 0.01
    return Manifold.cube((tp.hinge_length + 0.02, 2 * r, 2 * r)).translate((-0.01, -r, -r))


def check_hinges(asm: Assembly, progress: Progress = SILENT) -> CheckResult:
    """For every hinge, in its frame (the pin's is fused into the inner panel): radial
    clearance = min_gap(pin shaft, outer panel); axial clearance = min(min_gap(pin end faces,
    outer panel), min_gap(outer knuckles, inner knuckles less the pin) inside the hinge zone).
    Reported min/median/max over hinges against c_r and c_a. Cost: O(H) min_gaps, with the
    congruence cache (identical configurations measured once: each panel pruned to the box
    of what is measured, PartBuilder.near)."""
    t0 = time.perf_counter()
    tp = asm.template
    shaft, caps = asm.builder.pin_parts()
    zone = _hinge_box(asm)
    # the inner knuckles without the pin: the zone less the bore's cylinder
    core = Manifold.cylinder(tp.hinge_length + 0.04, tp.pin_radius + tp.radial_clearance / 2, -1.0,
                             tp.segments).rotate((0, 90, 0)).translate(
                                 (-0.02, 0, 0))
    tr = asm.transforms()
    frames = asm.hinge_transforms(tr)
    cache: dict = {}
    radial, axial, worst = [], [], []
    search = 2 * max(tp.radial_clearance, tp.axial_clearance) + 1.0
    floor = float(tp.get("process.min_clearance"))
    need_r, need_a = max(tp.radial_clearance, floor), max(tp.axial_clearance, floor)
    # everything measured here lies in the hinge zone or within the search distance of it:
    # each panel is measured pruned to that box (PartBuilder.near), so hinges whose panels
    # differ only farther away (their other sides, their numbers) are measured once
    r_z = tp.knuckle_radius + 0.01 + search + 0.5
    box = np.array([[x, y, z, 1.0] for x in (-0.01 - search - 0.5,
                                             tp.hinge_length + 0.01 + search + 0.5)
                    for y in (-r_z, r_z) for z in (-r_z, r_z)]).T

    def near(body, rel):
        pts = (np.linalg.inv(rel) @ box)[:3]
        lo = np.floor(pts.min(axis=1) * 1e6) / 1e6
        hi = np.ceil(pts.max(axis=1) * 1e6) / 1e6
        return asm.builder.near(body.part, lo, hi)
    printed = asm.printed_hinges()  # not the plate joints: they print as clips
    with progress.step("hinge clearance", total=len(printed)) as advance:
        for h in printed:
            ax, thinge = asm.axes[h], frames[h]
            sides = [(ax.parent, ax.parent_side), (ax.child, ax.child_side)]
            roles = [asm.panel_kinds[q][sd].role for q, sd in sides]
            outer, inner = (ax.parent, ax.child) if roles[0] == "outer" else (ax.child, ax.parent)
            po, pi = asm.bodies[outer], asm.bodies[inner]
            rel_o = np.linalg.solve(thinge, tr[outer])
            rel_i = np.linalg.solve(thinge, tr[inner])
            ko, so = near(po, rel_o)
            ki, si = near(pi, rel_i)
            key = (ko, ki,
                   tuple(np.round(rel_o[:3], 6).ravel()), tuple(np.round(rel_i[:3], 6).ravel()))
            got = cache.get(key)
            if got is None:
                mo = so.transform(np.ascontiguousarray(rel_o[:3, :4]))
                mi = si.transform(np.ascontiguousarray(rel_i[:3, :4]))
                r = shaft.min_gap(mo, search)
                a_caps = caps.min_gap(mo, search)
                a_kn = (mo ^ zone).min_gap((mi ^ zone) - core, search)
                got = (float(r), float(min(a_caps, a_kn)))
                cache[key] = got
            radial.append(got[0])
            axial.append(got[1])
            if got[0] < need_r - GAP_TOL or got[1] < need_a - GAP_TOL:
                worst.append(f"{asm.hinge_name(h)}: radial {got[0]:.4g} mm (needs "
                             f"{need_r:g}), axial {got[1]:.4g} mm (needs {need_a:g})")
            advance(1)
    radial_a, axial_a = np.array(radial), np.array(axial)

    def stats(a):
        return [float(a.min()), float(np.median(a)), float(a.max())] if len(a) else []

    worst.sort()
    return CheckResult("hinge clearance", not worst, {
        "hinges": len(printed), "distinct_configurations": len(cache),
        "radial_min_median_max_mm": stats(radial_a), "radial_template_mm": tp.radial_clearance,
        "axial_min_median_max_mm": stats(axial_a), "axial_template_mm": tp.axial_clearance,
        "process_min_clearance_mm": floor,
    }, worst, seconds=time.perf_counter() - t0)


# --- 4. folded 3D state ----------------------------------------------------------------------
def lattice_mismatch(asm: Assembly, frames: np.ndarray) -> dict:
    """How far folded panel centres sit from the ideal lattice (the model scaled by P = s + 2e,
    fixed to the root's placement), in mm: per panel, and per model edge the mismatch of the two
    panels' relative position (hinged edges, and cut edges -- neighbours in the model that are
    not hinged). Single-axis offset hinges put 90-degree corners p/2 off, front or back. O(F)."""
    from fabkit.graph import dual_graph

    st, tp = asm.stacking, asm.template
    s, t, cell = tp.edge, tp.thickness, tp.edge + 2 * tp.offset
    surf = st.surface
    v = surf.vertices.astype(float)
    f = surf.faces[st.root]
    u1, u3 = v[f[1]] - v[f[0]], v[f[3]] - v[f[0]]
    nrm = np.cross(u1, u3)
    centres = surf.centers()
    rel = (centres - centres[st.root]) * cell
    local = np.stack([rel @ u1, rel @ u3, rel @ nrm], axis=1) + [s / 2, s / 2, t / 2]
    ideal = (frames[st.root][:3, :3] @ local.T).T + frames[st.root][:3, 3]
    actual = frames[:, :3, :3] @ np.array([s / 2, s / 2, t / 2]) + frames[:, :3, 3]
    dev = np.linalg.norm(actual - ideal, axis=1)
    g = dual_graph(surf)
    hinged = {(min(a.parent, a.child), max(a.parent, a.child)) for a in asm.axes}
    groups: dict[str, list[float]] = {}
    for a, b, d in g.edges(data=True):
        m = float(np.linalg.norm((actual[a] - actual[b]) - (ideal[a] - ideal[b])))
        joined = "hinged" if (min(a, b), max(a, b)) in hinged else "cut"
        kind = f"{joined}_{int(d['dihedral']):+d}"
        groups.setdefault(kind, []).append(m)
    out = {"panel_max_mm": float(dev.max()), "panel_mean_mm": float(dev.mean())}
    for k, vals in sorted(groups.items()):
        out[k] = {"edges": len(vals), "max_mm": float(max(vals)), "mean_mm": float(np.mean(vals))}
    out["pitch_mm"] = tp.pitch
    return out


def overlap_check(asm: Assembly, bodies: list, tr: np.ndarray, progress: Progress, step: str):
    """Broad + narrow phase over ``bodies`` at placements ``tr``, for overlaps only."""
    boxes = world_aabbs(local_boxes(asm, bodies), tr)
    pairs = candidate_pairs(boxes, 0.0)
    meter = PairMeter(_part_of(asm), search=0.05, touch=GAP_TOL, bracket=_bracket(asm, bodies),
                      coarse=_coarse(asm, bodies))
    with progress.step(step, total=len(pairs)) as advance:
        gaps, vols = measure_pairs(meter, _keys(bodies), tr, pairs, advance)
    return pairs, gaps, vols, meter


def closure_engagement(asm: Assembly, frames: np.ndarray) -> list[float]:
    """Per closure, how far (mm) panel b's socket sits from the peg of the clip engaged on
    panel a, at the panel ``frames`` (fabrication.assembly.closure_offset). Cost:
    O(closures)."""
    return [closure_offset(asm.builder, frames, c.a, c.b, c.a_side, c.b_side, c.dihedral,
                           c.face) for c in asm.closures]


def measured_on_bounds(result: CheckResult, labels: bool) -> bool:
    """Whether the pair check ``result`` (stacked or folded) measured no numbered panel
    itself: every pair with one was settled on its PartBuilder.bracket bounds (none
    ``unbracketed``), or the build has no numbers (``labels`` off). Its figures then hold
    for the numbered panels however they are evaluated (PartBuilder.evaluate rebuilds them
    from their meshes after the build's first folded check), so that check is not run twice.
    Cost: O(1)."""
    m = result.measured
    return m.get("unbracketed", 1) == 0 and (m.get("bracketed", 0) > 0 or not labels)


def check_folded(asm: Assembly, progress: Progress = SILENT) -> CheckResult:
    """The 3D state (every hinge at its dihedral, kinematics.unfold_frames t = 1) with every
    closure clip engaged on its panel a: no two bodies overlap (boolean volume >
    VOLUME_TOL), hinged or not, clips included, and every clip's second peg at panel b's
    socket within the closure clearance (:func:`closure_engagement`).
    Cost: like check_stacked."""
    t0 = time.perf_counter()
    tp = asm.template
    frames = asm.panel_frames(1.0)
    bodies, tr = asm.closed(frames)
    pairs, gaps, vols, meter = overlap_check(asm, bodies, tr, progress, "folded pairs")
    over = np.flatnonzero(vols > VOLUME_TOL)
    order = over[np.argsort(-vols[over], kind="stable")]
    worst = [f"{bodies[pairs[n][0]].name} x {bodies[pairs[n][1]].name}: overlap "
             f"{vols[n]:.4g} mm^3" for n in order[:20].tolist()]
    engaged = closure_engagement(asm, frames)
    tol = tp.closure_clearance
    for c, off in zip(asm.closures, engaged, strict=True):
        if off > tol + 1e-9:
            worst.append(f"{c.name}: not engaged, panel {c.b}'s socket is {off:.3g} mm from "
                         f"the clip's peg (at most {tol:g}, the closure clearance)")
    measured = {"pairs": int(len(pairs)), "distinct_configurations": meter.evaluated,
                "bracketed": meter.bracketed, "coarse": meter.coarse,
                "unbracketed": meter.unbracketed,
                "overlapping": int(len(over)),
                "max_overlap_mm3": float(vols.max()) if len(vols) else 0.0,
                "touching": int((gaps <= GAP_TOL).sum()) - int(len(over)),
                "closures": len(asm.closures), "open_cut_edges": asm.open_cut_edges,
                "stepped_closures": sum(c.part.stepped for c in asm.closures),
                "closure_offset_max_mm": max(engaged, default=0.0),
                "lattice_mismatch": lattice_mismatch(asm, frames)}
    return CheckResult("folded", not worst, measured, worst, seconds=time.perf_counter() - t0)
