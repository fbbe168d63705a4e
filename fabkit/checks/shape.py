"""The shape check: does the folded (3D) state put every panel on the scaled model?

"No overlaps" is not "the right shape". This check fits the folded panels to the model and
measures how far they are from it (issue 9.1-9.2; the lead's analysis in EXACTNESS.md):

1. **Fit.** A similarity (rotation R, translation T, one scale lambda) plus one offset delta
   along each face's outward normal maps the model's face centres m_i (unit lattice) onto the
   folded panels' mid-plane centres c_i:  c_i ~ R (lambda m_i + delta n_i) + T.  Least squares,
   alternating a linear solve for (lambda, delta, T) with a Kabsch rotation (panel normals
   included, so flat or thin models fix R too). Reported: the residual |c_i - fit| (max, RMS)
   and the worst angle between a panel's front normal and R n_i.
2. **Edges.** The reference is the exact lattice: the model scaled by P = s + 2e with every
   panel's mid-plane delta (the fitted offset) from the surface -- where thick panels on hinges
   whose axes all lie on one face put them (EXACTNESS.md, 1). For every model edge (a, b) the
   error is how far panel b's edge (both corners and the midpoint of its shared side, on the
   mid-plane) lands from where a hinge of that edge's kind (flat / convex / concave) would put
   it relative to panel a, and the same from b's side; the larger counts. Cut edges (model
   edges that are not tree hinges) fail above the tolerance; hinged edges are reported.

Fails when the residual, the normals or any cut edge exceed SHAPE_TOL_MM / NORMAL_TOL_DEG.
"""

from __future__ import annotations

import time

import numpy as np

from fabkit.checks.solids import CheckResult
from fabkit.fabrication.assembly import Assembly
from fabkit.graph import dual_graph

SHAPE_TOL_MM = 0.5
"""Largest fit residual and cut-edge error (mm) that the shape check accepts (issue 9.1)."""
NORMAL_TOL_DEG = 0.5
"""Largest angle (degrees) between a folded panel's normal and its fitted model normal."""
KINDS = {0: "flat", 90: "convex", -90: "concave"}


def _rotation(h: np.ndarray) -> np.ndarray:
    """The proper rotation R maximising trace(R^T h) (Kabsch with the reflection fixed)."""
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    return u @ np.diag([1.0, 1.0, d]) @ vt


def fit_similarity(m: np.ndarray, n: np.ndarray, c: np.ndarray, nu: np.ndarray,
                   scale: float | None = None, prior: tuple[float, float] = (1.0, 0.0),
                   iterations: int = 50) -> tuple[np.ndarray, float, float, np.ndarray]:
    """Least-squares (R, lambda, delta, T) with c_i ~ R (lambda m_i + delta n_i) + T.

    ``m``, ``n``: (F, 3) model face centres and unit normals; ``c``, ``nu``: (F, 3) observed
    centres and unit normals; ``scale`` fixes lambda (None: fitted). Starting from ``prior``,
    alternates the Kabsch rotation of the centred centres (and the normals, weighted by
    lambda) given (lambda, delta) with the linear solve for (lambda, delta) given R; T
    follows. Where the data cannot tell lambda from delta (a box: face centres lie along their
    normals) or delta from T (a flat model), the solution nearest ``prior`` = (lambda, delta)
    is taken. Cost: O(F) per iteration.
    """
    mc, nc, cc = m - m.mean(0), n - n.mean(0), c - c.mean(0)
    x0 = np.array([prior[0] if scale is None else scale, prior[1]], float)
    lam, delta = float(x0[0]), float(x0[1])
    r = np.eye(3)
    for _ in range(iterations):
        # rotation first, from the current (lambda, delta): a wrong R must not pull lambda to 0
        q = lam * mc + delta * nc
        r_new = _rotation(cc.T @ q + abs(lam) * (nu.T @ n))
        local = (cc @ r_new).ravel()  # R^T c~, row by row
        if scale is None:
            a = np.stack([mc.ravel(), nc.ravel()], axis=1)
            dx, *_ = np.linalg.lstsq(a, local - a @ x0, rcond=None)
            lam_new, delta_new = x0 + dx
        else:
            a = nc.ravel()
            den = float(a @ a)
            lam_new = scale
            delta_new = (float(a @ (local - scale * mc.ravel())) / den if den > 1e-12
                         else x0[1])
        done = (abs(lam_new - lam) < 1e-12 and abs(delta_new - delta) < 1e-12
                and np.abs(r_new - r).max() < 1e-12)
        lam, delta, r = float(lam_new), float(delta_new), r_new
        if done:
            break
    t = c.mean(0) - r @ (lam * m.mean(0) + delta * n.mean(0))
    return r, lam, delta, t


def ideal_frames(asm: Assembly, delta: float) -> np.ndarray:
    """(F, 4, 4) panel placements on the exact lattice: the model scaled by P, every panel's
    mid-plane ``delta`` along its outward normal from the surface, in model coordinates."""
    tp = asm.template
    s, t, cell = tp.edge, tp.thickness, tp.edge + 2 * tp.offset
    corners = asm.stacking.surface.corners().astype(float)
    u1 = corners[:, 1] - corners[:, 0]
    u3 = corners[:, 3] - corners[:, 0]
    nrm = np.cross(u1, u3)
    rot = np.stack([u1, u3, nrm], axis=2)  # columns: local x, y, z
    centre = corners.mean(axis=1) * cell + delta * nrm
    out = np.zeros((len(corners), 4, 4))
    out[:, :3, :3] = rot
    out[:, :3, 3] = centre - rot @ np.array([s / 2, s / 2, t / 2])
    out[:, 3, 3] = 1.0
    return out


def _side_points(sides: np.ndarray, s: float, t: float) -> np.ndarray:
    """(E, 3, 4) homogeneous local points of each given side: its two corners and midpoint."""
    verts = np.array([[0, 0], [s, 0], [s, s], [0, s]], float)
    a, b = verts[sides], verts[(sides + 1) % 4]
    pts = np.stack([a, b, (a + b) / 2], axis=1)
    e = len(sides)
    return np.concatenate([pts, np.full((e, 3, 1), t / 2), np.ones((e, 3, 1))], axis=2)


def edge_errors(actual: np.ndarray, ideal: np.ndarray, pa: np.ndarray, pb: np.ndarray,
                sa: np.ndarray, sb: np.ndarray, s: float, t: float) -> np.ndarray:
    """(E,) mm: per model edge (pa, pb) on sides (sa, sb), the farthest that one panel's edge
    points land from where the other panel's exact placement (``ideal`` relative transform)
    puts them, seen from either panel. ``actual``/``ideal``: (F, 4, 4). Cost: O(E)."""
    inv_a, inv_i = np.linalg.inv(actual), np.linalg.inv(ideal)

    def one_way(p, q, sq):
        pts = _side_points(sq, s, t)  # points of q's shared side, in q's frame
        rel_a = inv_a[p] @ actual[q]
        rel_i = inv_i[p] @ ideal[q]
        d = np.einsum("eij,ekj->eki", rel_a - rel_i, pts)[..., :3]
        return np.linalg.norm(d, axis=2).max(axis=1)

    if len(pa) == 0:
        return np.zeros(0)
    return np.maximum(one_way(pa, pb, sb), one_way(pb, pa, sa))


def check_shape(asm: Assembly, frames: np.ndarray | None = None) -> CheckResult:
    """The shape check on the folded state (or on given panel ``frames``, (F, 4, 4)).

    Returns a CheckResult measuring the similarity fit (scale, offset, residual max / RMS,
    worst normal angle) and the per-edge errors against the exact lattice (cut edges by kind,
    hinged edges), failing above SHAPE_TOL_MM / NORMAL_TOL_DEG. Cost: O(F + E) numpy.
    """
    t0 = time.perf_counter()
    st, tp = asm.stacking, asm.template
    s, t = tp.edge, tp.thickness
    fr = asm.panel_frames(1.0) if frames is None else np.asarray(frames, float)
    surf = st.surface
    m = surf.centers().astype(float)
    n = surf.normals().astype(float)
    c = fr[:, :3, :3] @ np.array([s / 2, s / 2, t / 2]) + fr[:, :3, 3]
    nu = fr[:, :3, 2]
    cell = s + 2 * tp.offset
    # the reference lattice's offset: the fit at scale P; then the free similarity fit
    _, _, delta, _ = fit_similarity(m, n, c, nu, scale=cell)
    r, lam, delta_free, tr = fit_similarity(m, n, c, nu, prior=(cell, delta))
    fitted = (lam * m + delta_free * n) @ r.T + tr
    res = np.linalg.norm(c - fitted, axis=1)
    cosang = np.clip(np.einsum("ij,ij->i", nu, n @ r.T), -1.0, 1.0)
    ang = np.degrees(np.arccos(cosang))

    g = dual_graph(surf)
    edges = sorted((min(a, b), max(a, b), d) for a, b, d in
                   ((a, b, g.edges[a, b]) for a, b in g.edges))
    pa = np.array([e[0] for e in edges], np.int64)
    pb = np.array([e[1] for e in edges], np.int64)
    sa = np.array([e[2]["sides"][e[0]] for e in edges], np.int64)
    sb = np.array([e[2]["sides"][e[1]] for e in edges], np.int64)
    kind = [KINDS[int(e[2]["dihedral"])] for e in edges]
    err = edge_errors(fr, ideal_frames(asm, delta), pa, pb, sa, sb, s, t)
    hinged = {(min(h.parent, h.child), max(h.parent, h.child)) for h in st.hinges} \
        - asm.joints  # a plate joint closes with a clip: measured as a cut edge
    is_cut = np.array([(int(a), int(b)) not in hinged for a, b in zip(pa, pb, strict=True)],
                      bool)
    cut = err[is_cut] if len(err) else np.zeros(0)

    worst = []
    for i in np.argsort(-res, kind="stable")[:5].tolist():
        if res[i] > SHAPE_TOL_MM or ang[i] > NORMAL_TOL_DEG:
            worst.append(f"panel-{i:04d}: {res[i]:.3g} mm from the fitted model, normal "
                         f"{ang[i]:.3g} deg off")
    bad_edges = np.flatnonzero(is_cut & (err > SHAPE_TOL_MM))
    for k in bad_edges[np.argsort(-err[bad_edges], kind="stable")][:15].tolist():
        worst.append(f"panel-{pa[k]:04d} | panel-{pb[k]:04d} ({kind[k]} cut edge): "
                     f"{err[k]:.3g} mm from where a hinge would put it")
    by_kind = {}
    for name in ("flat", "convex", "concave"):
        sel = np.array([kk == name for kk in kind], bool) & is_cut
        if sel.any():
            by_kind[name] = {"edges": int(sel.sum()), "max_mm": float(err[sel].max())}
    measured = {
        "panels": int(st.n), "scale_mm": lam, "cell_mm": cell, "offset_mm": delta_free,
        "reference_offset_mm": delta,
        "residual_max_mm": float(res.max()), "residual_rms_mm": float(np.sqrt((res ** 2).mean())),
        "normal_max_deg": float(ang.max()),
        "cut_edges": int(is_cut.sum()),
        "cut_edge_max_mm": float(cut.max()) if len(cut) else 0.0,
        "cut_edges_over_tol": int((cut > SHAPE_TOL_MM).sum()),
        "cut_by_kind": by_kind,
        "hinged_edge_max_mm": float(err[~is_cut].max()) if (~is_cut).any() else 0.0,
        "tolerance_mm": SHAPE_TOL_MM, "tolerance_deg": NORMAL_TOL_DEG,
    }
    ok = (measured["residual_max_mm"] <= SHAPE_TOL_MM and measured["normal_max_deg"]
          <= NORMAL_TOL_DEG and measured["cut_edges_over_tol"] == 0)
    return CheckResult("shape", ok, measured, worst, seconds=time.perf_counter() - t0)
