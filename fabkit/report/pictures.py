"""Pictures of a stacking (PNG, matplotlib Agg, offscreen).

- ``model.png``: the 3D model, each panel coloured by its pile, hinges as segments between
  panel centres (over the shared edge), bridges (side folds, paper Sec. 2.2) highlighted;
- ``stacked.png``: the stacked state, panels as thin boxes at their levels, level spacing
  exaggerated so that piles read as piles, coloured by pile, pile heights written on top;
- ``tree.png``: the tree T_s over the model: edges coloured by chain component (Sec. 2.4),
  high-degree nodes (>= 3 hinges) as large dots, the root v_r as a star, every panel large
  enough on screen marked with its number (the N of ``panel-N`` in the BOM, 3MF, STEP and the
  unfolding guide, debossed on the part);
- ``solids-stacked.png`` / ``solids-folded.png`` (:func:`render_solids`): printable bodies.

Each picture costs well under 3 s at 2000 panels (one depth sort, one PolyCollection).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from fabkit.graph import dual_graph
from fabkit.piles import BRIDGE_HEX, palette, pile_index
from fabkit.report.scene import Scene, new_figure, save, shade, view_matrix
from fabkit.stacking.metrics import chain_components
from fabkit.stacking.model import Stacking

VIEWS = ((-58.0, 28.0), (122.0, -24.0))
"""(azimuth, elevation) of the two model views: front-left from above, back-right from below."""
VIEW_NAMES = ("seen from the front left, above", "seen from the back right, below")
BRIDGE = BRIDGE_HEX
HINGE = "#2b2b2b"


def _is_closed(stacking: Stacking) -> bool:
    return all(len(u) == 2 for u in stacking.surface.edge_faces().values())


def _hinge_halves(stacking: Stacking, graph) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every hinge h and both of its panels: (2H,) panel, (2H, 3) panel centre and
    (2H, 3) midpoint of the shared edge; rows 2h (parent) and 2h + 1 (child)."""
    v = stacking.surface.vertices.astype(float)
    centres = stacking.surface.centers()
    panel, a, b = [], [], []
    for h in stacking.hinges:
        lo, hi = graph.edges[h.parent, h.child]["edge"]
        mid = (v[lo] + v[hi]) / 2
        for p in (h.parent, h.child):
            panel.append(p)
            a.append(centres[p])
            b.append(mid)
    return (np.asarray(panel, dtype=np.int64), np.asarray(a).reshape(-1, 3),
            np.asarray(b).reshape(-1, 3))


def _panel_colors(stacking: Stacking, view: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """(n, 4) RGBA of every panel as drawn: ``colors`` shaded for ``view``, back sides of an
    open surface a little darker."""
    normals = stacking.surface.normals().astype(float)
    fc = shade(np.concatenate([colors, np.ones((len(colors), 1))], axis=1), normals, view)
    fc[normals @ view[2] < 0, :3] *= 0.8
    return fc


def _model_scene(stacking: Stacking, view: np.ndarray, colors: np.ndarray,
                 closed: bool) -> tuple[Scene, np.ndarray, np.ndarray]:
    """Scene with the shaded model panels; returns it, each panel's depth and a visibility mask."""
    scene = Scene(view)
    corners = stacking.surface.corners().astype(float)
    normals = stacking.surface.normals().astype(float)
    depth = scene.project(corners)[..., 2].mean(axis=1)
    visible = np.ones(len(corners), dtype=bool)
    if closed:
        visible = normals @ view[2] > -1e-9
    fc = _panel_colors(stacking, view, colors)
    ec = fc.copy()
    ec[:, :3] *= 0.55
    idx = np.flatnonzero(visible)
    scene.add_polygons(corners[idx], fc[idx], ec[idx], width=0.4, depth=depth[idx])
    return scene, depth, visible


def _title(fig, text: str) -> None:
    fig.suptitle(text, fontsize=11, y=0.985)


def _pile_legend(fig, colors: np.ndarray, heights: Sequence[int], extra=()) -> None:
    handles = list(extra)
    shown = min(len(colors), 12)
    for i in range(shown):
        handles.append(Patch(facecolor=colors[i], edgecolor="#333", label=f"pile {i + 1} "
                             f"({heights[i]})"))
    if len(colors) > shown:
        handles.append(Patch(facecolor="white", edgecolor="white",
                             label=f"... {len(colors) - shown} more piles"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 7), fontsize=8,
               frameon=False)


def render_model(stacking: Stacking, path: Path, pile_of: np.ndarray | None = None,
                 graph=None) -> Path:
    """``model.png``: the model coloured by pile, hinges and highlighted bridges. Two views."""
    graph = graph if graph is not None else dual_graph(stacking.surface)
    piles = pile_index(stacking)[0] if pile_of is None else np.asarray(pile_of, dtype=np.int64)
    k = int(piles.max()) + 1 if len(piles) else 0
    pal = palette(k)
    colors = pal[piles]
    closed = _is_closed(stacking)
    panel, a, b = _hinge_halves(stacking, graph)
    side = np.repeat(np.array([h.fold == "side" for h in stacking.hinges], dtype=bool), 2)
    n = stacking.n
    width = 1.4 if n <= 200 else (0.9 if n <= 800 else 0.6)
    fig, axes = new_figure(12, 6.4, ncols=2)
    for ax, (az, el) in zip(axes, VIEWS, strict=True):
        view = view_matrix(az, el)
        scene, depth, visible = _model_scene(stacking, view, colors, closed)
        keep = visible[panel]
        ordinary = keep & ~side
        scene.add_lines(a[ordinary], b[ordinary], HINGE, width, depth[panel[ordinary]], rank=1)
        br = keep & side
        bw = max(width * 2.2, 2.2)
        scene.add_lines(a[br], b[br], "white", bw + 1.4, depth[panel[br]], rank=1)
        scene.add_lines(a[br], b[br], BRIDGE, bw, depth[panel[br]], rank=2)
        scene.draw(ax)
        ax.set_title(VIEW_NAMES[VIEWS.index((az, el))], fontsize=8, color="#555")
    heights = np.bincount(piles, minlength=k).tolist()
    n_bridges = sum(h.fold == "side" for h in stacking.hinges)
    _title(fig, f"{stacking.surface.name}: {n} panels in {k} pile{'s' * (k != 1)}, "
                f"coloured by pile; {n_bridges} bridge{'s' * (n_bridges != 1)} (side folds)")
    extra = [Line2D([], [], color=HINGE, lw=1.4, label="hinge"),
             Line2D([], [], color=BRIDGE, lw=3, label="bridge (side fold)")]
    _pile_legend(fig, pal, heights, extra)
    save(fig, path)
    return path


def level_spacing(footprint: Sequence[int], levels: int) -> float:
    """Exaggerated level spacing of ``stacked.png`` in cell units: piles about twice as tall
    as the footprint is wide, between 0.02 and 0.4 (the real pitch is about 0.1)."""
    return float(np.clip(2.0 * max(max(footprint), 1) / max(levels, 1), 0.02, 0.4))


def render_stacked(stacking: Stacking, path: Path, pile_of: np.ndarray | None = None) -> Path:
    """``stacked.png``: the stacked state as boxes at exaggerated level spacing, by pile."""
    stacked = np.asarray(stacking.stacked)
    cells = stacked[:, :, :2].min(axis=1).astype(float)
    levels = stacked[:, 0, 2].astype(float)
    piles, uniq = pile_index(stacking)
    if pile_of is not None:
        piles = np.asarray(pile_of, dtype=np.int64)
    k = int(piles.max()) + 1 if len(piles) else 0
    pal = palette(k)
    fp = (cells.max(axis=0) - cells.min(axis=0) + 1).astype(int).tolist()
    nlev = int(levels.max() - levels.min() + 1)
    dz = level_spacing(fp, nlev)
    z0 = levels - levels.min()
    # facing from the vertex order seen from above (spec rule 1)
    e1 = stacked[:, 1, :2] - stacked[:, 0, :2]
    e3 = stacked[:, 3, :2] - stacked[:, 0, :2]
    facing = np.sign(e1[:, 0] * e3[:, 1] - e1[:, 1] * e3[:, 0])
    m, th = 0.12, 0.62 * dz  # margin inside the cell, box height
    x0, y0 = cells[:, 0] + m, cells[:, 1] + m
    x1, y1 = cells[:, 0] + 1 - m, cells[:, 1] + 1 - m
    zb, zt = z0 * dz, z0 * dz + th
    az, el = -56.0, 24.0
    view = view_matrix(az, el)
    scene = Scene(view)
    base = np.concatenate([pal[piles], np.ones((len(piles), 1))], axis=1)
    base[facing < 0, :3] *= 0.78  # back side up: darker, so alternating levels read as stripes
    centre = np.stack([(x0 + x1) / 2, (y0 + y1) / 2, (zb + zt) / 2], axis=1)
    depth = scene.project(centre)[:, 2]

    def quad(xa, ya, za, xb, yb, zb_, xc, yc, zc, xd, yd, zd):
        return np.stack([np.stack([xa, ya, za], 1), np.stack([xb, yb, zb_], 1),
                         np.stack([xc, yc, zc], 1), np.stack([xd, yd, zd], 1)], axis=1)

    faces = [(quad(x0, y0, zt, x1, y0, zt, x1, y1, zt, x0, y1, zt), (0, 0, 1))]
    d = view[2]
    if d[0] > 0:
        faces.append((quad(x1, y0, zb, x1, y1, zb, x1, y1, zt, x1, y0, zt), (1, 0, 0)))
    else:
        faces.append((quad(x0, y0, zb, x0, y1, zb, x0, y1, zt, x0, y0, zt), (-1, 0, 0)))
    if d[1] > 0:
        faces.append((quad(x0, y1, zb, x1, y1, zb, x1, y1, zt, x0, y1, zt), (0, 1, 0)))
    else:
        faces.append((quad(x0, y0, zb, x1, y0, zb, x1, y0, zt, x0, y0, zt), (0, -1, 0)))
    lw = 0.35 if len(piles) <= 400 else 0.15
    for rank, (pts, normal) in enumerate(faces):
        nrm = np.tile(np.asarray(normal, dtype=float), (len(pts), 1))
        fc = shade(base, nrm, view)
        ec = fc.copy()
        ec[:, :3] *= 0.6
        scene.add_polygons(pts, fc, ec, width=lw, depth=depth, rank=rank)
    # bridges: a bar across the gap between the two piles, at the level's mid-height
    br = [h for h in stacking.hinges if h.fold == "side"]
    if br:
        p = np.array([h.parent for h in br])
        c = np.array([h.child for h in br])
        ca = centre[p]
        cb = centre[c]
        delta = cb - ca
        a = ca + delta * (0.5 - m)
        b = cb - delta * (0.5 - m)
        mid = (a + b) / 2
        scene.add_lines(a, b, BRIDGE, 2.2, scene.project(mid)[:, 2], rank=5)
    fig, axes = new_figure(8, 8)
    scene.draw(axes[0])
    ax = axes[0]
    heights = np.bincount(piles, minlength=k)
    if pile_of is None and k <= 30:
        for i, cell in enumerate(uniq):
            top = z0[piles == i].max() * dz + th
            pos = scene.project(np.array([cell[0] + 0.5, cell[1] + 0.5, top + 0.15]))
            ax.text(pos[0], pos[1], str(int(heights[i])), ha="center", va="bottom", fontsize=8,
                    color="#222")
    _title(fig, f"{stacking.surface.name} stacked: {k} pile{'s' * (k != 1)}, "
                f"{nlev} levels, footprint {fp[0]} x {fp[1]} (level spacing exaggerated)")
    extra = [Line2D([], [], color=BRIDGE, lw=2.2, label="bridge")] if br else []
    _pile_legend(fig, pal, heights.tolist(), extra)
    save(fig, path)
    return path


def render_tree(stacking: Stacking, path: Path, graph=None) -> Path:
    """``tree.png``: T_s over the model: chains coloured, HDNs as dots, the root as a star."""
    graph = graph if graph is not None else dual_graph(stacking.surface)
    n = stacking.n
    deg = np.asarray(stacking.tree.degrees, dtype=np.int64)
    comps = chain_components(stacking.tree)
    chain = np.full(n, -1, dtype=np.int64)
    for i, comp in enumerate(comps):
        chain[comp] = i
    pal = palette(len(comps))
    tint = np.full((n, 3), 0.93)
    has = chain >= 0
    tint[has] = 0.72 + 0.28 * pal[chain[has]]
    closed = _is_closed(stacking)
    panel, a, b = _hinge_halves(stacking, graph)
    hp = np.repeat(np.array([h.parent for h in stacking.hinges], dtype=np.int64), 2)
    hc = np.repeat(np.array([h.child for h in stacking.hinges], dtype=np.int64), 2)
    same = (chain[hp] == chain[hc]) & (chain[hp] >= 0)
    ecol = np.tile(np.array([0.25, 0.25, 0.25, 1.0]), (len(panel), 1))
    if same.any():
        ecol[same, :3] = pal[chain[hp[same]]] * 0.85
    width = 2.0 if n <= 200 else (1.3 if n <= 800 else 0.8)
    span = float(np.ptp(stacking.surface.vertices, axis=0).max()) or 1.0
    hdn = np.flatnonzero(deg >= 3)
    centres = stacking.surface.centers()
    fig, axes = new_figure(12, 6.4, ncols=2)
    labelled: set[int] = set()
    for ax, (az, el) in zip(axes, VIEWS, strict=True):
        view = view_matrix(az, el)
        scene, depth, visible = _model_scene(stacking, view, tint, closed)
        keep = visible[panel]
        scene.add_lines(a[keep], b[keep], ecol[keep], width, depth[panel[keep]], rank=1)
        hv = hdn[visible[hdn]]
        r = min(0.22, 0.004 * span + 0.1)
        scene.add_markers(centres[hv], r, "#111111", "white",
                          depth[hv], rank=3)
        root = stacking.root
        if visible[root]:
            scene.add_markers(centres[[root]], r * 1.5, "#ffd400", "#111111", depth[[root]],
                              shape="star", rank=4, width=1.0)
        labelled |= _panel_numbers(scene, stacking, depth, visible, tint)
        scene.draw(ax)
        ax.set_title(VIEW_NAMES[VIEWS.index((az, el))], fontsize=8, color="#555")
    sizes = [len(c) for c in comps]
    avg = sum(sizes) / len(sizes) if sizes else 0.0
    _title(fig, f"{stacking.surface.name}: the tree - {len(comps)} chain component"
                f"{'s' * (len(comps) != 1)} (mean {avg:.1f} panels), {len(hdn)} HDN"
                f"{'s' * (len(hdn) != 1)}, root panel {stacking.root}")
    if labelled:
        fig.text(0.5, 0.925, "numbers: panel numbers, as debossed on the parts and named "
                 "panel-NNNN in the BOM and the unfolding guide"
                 + ("" if len(labelled) >= n else " (panels too small on screen unnumbered)"),
                 ha="center", fontsize=8, color="#555")
    handles = [Line2D([], [], marker="*", color="none", markerfacecolor="#ffd400",
                      markeredgecolor="#111", markersize=13, label="root"),
               Line2D([], [], marker="o", color="none", markerfacecolor="#111",
                      markeredgecolor="white", markersize=8, label="HDN (>= 3 hinges)"),
               Line2D([], [], color="#404040", lw=2, label="hinge at an HDN")]
    for i in range(min(len(comps), 6)):
        handles.append(Line2D([], [], color=pal[i] * 0.85, lw=2.5,
                              label=f"chain {i + 1} ({sizes[i]})"))
    if len(comps) > 6:
        handles.append(Patch(facecolor="white", edgecolor="white",
                             label=f"... {len(comps) - 6} more chains"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=8,
               frameon=False)
    save(fig, path)
    return path


TREE_AXES_PX = (590.0, 560.0)
"""Pixel size of one view of ``tree.png`` (12 x 6.4 in at 100 dpi, two views side by side)."""
MIN_NUMBER_PX = 7.0
"""Smallest glyph height, in pixels, at which a panel number is drawn (legible at 100 dpi)."""


def _panel_numbers(scene: Scene, stacking: Stacking, depth: np.ndarray, visible: np.ndarray,
                   colors: np.ndarray) -> set[int]:
    """Put each visible panel's number on it in ``scene`` (hidden with the panel), glyphs a
    fifth of the typical panel's size on screen, near its lowest corner, on every panel whose
    screen image holds its number at :data:`MIN_NUMBER_PX` or more. Returns the panels
    numbered.
    Cost: O(n) plus one glyph outline per number."""
    corners = scene.project(stacking.surface.corners().astype(float))[..., :2]
    idx = np.flatnonzero(visible)
    if len(idx) == 0:
        return set()
    q = corners[idx]
    d1, d2 = q[:, 2] - q[:, 0], q[:, 3] - q[:, 1]
    area = 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
    size = np.sqrt(area)  # screen size of each panel, world units
    lo, hi = corners.reshape(-1, 2).min(axis=0), corners.reshape(-1, 2).max(axis=0)
    ext = np.maximum((hi - lo) * 1.08, 1e-9)
    px = min(TREE_AXES_PX[0] / ext[0], TREE_AXES_PX[1] / ext[1])  # pixels per world unit
    height = 0.2 * float(np.median(size))
    if height * px < MIN_NUMBER_PX:
        return set()
    texts = [str(int(i)) for i in idx]
    width = np.array([0.62 * height * len(t) for t in texts])
    ok = (size * 0.45 >= width) & (size * 0.45 >= height)
    keep = idx[ok]
    if len(keep) == 0:
        return set()
    # in the quarter of the panel towards its lowest corner on screen: hinge segments run from
    # the centre to edge midpoints and the HDN / root markers sit on the centre
    c3 = stacking.surface.corners().astype(float)[keep]
    low = np.argmin(corners[keep][..., 1] - 0.3 * corners[keep][..., 0], axis=1)
    centre = c3.mean(axis=1)
    centres = centre + 0.5 * (c3[np.arange(len(keep)), low] - centre)
    fc = _panel_colors(stacking, scene.view, colors)[keep]
    scene.add_text(centres, [str(int(i)) for i in keep], height, "#111111", fc, depth[keep])
    return {int(i) for i in keep}


def render_pictures(stacking: Stacking, out_dir: Path | str,
                    pile_of: Sequence[int] | np.ndarray | None = None) -> list[Path]:
    """Write ``model.png``, ``stacked.png`` and ``tree.png`` of ``stacking`` into ``out_dir``.

    ``pile_of`` optionally gives each panel's pile index (0..k-1) for the colours; by default
    a pile is a stacked cell, piles ordered by cell (x, then y) like ``pile_heights``.
    Returns the paths written. Cost: O(n log n), under 3 s per picture at 2000 panels.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    graph = dual_graph(stacking.surface)
    po = None if pile_of is None else np.asarray(pile_of, dtype=np.int64)
    return [render_model(stacking, out / "model.png", po, graph),
            render_stacked(stacking, out / "stacked.png", po),
            render_tree(stacking, out / "tree.png", graph)]


# --- solids ----------------------------------------------------------------------------

MAX_TRIANGLES = 60000
"""Above this many front-facing triangles, bodies are drawn as their bounding boxes."""


def _solids_scene(meshes: Sequence, view: np.ndarray, colors: np.ndarray,
                  centres: np.ndarray | None = None) -> tuple[Scene, str]:
    """The bodies' front-facing triangles, painted body by body (far bodies first, by the depth
    of ``centres[i]``, default the body's bounding-box centre) and inside a body far triangles
    first.

    Why bodies first: the panels' faces are extruded 2D outlines whose triangles are long and
    thin (a side wall is two 50 x 6 mm triangles, a face with digits and grooves a fan of
    slivers), so the depth of one triangle's centroid says little about what hides what. Sorted
    one by one, the hidden top face of a panel slivered through the side wall of the panel
    above it (streaks of the next panel's colour across the piles' sides). Panels are compact
    slabs kept apart (the gap between levels, the pile gap), so the depth of their slab centres
    is the painter's order; a bounding box is a worse centre (the knuckles on one edge shift it
    by about as much as one level moves it), hence ``centres``.
    """
    scene = Scene(view)
    d = view[2]
    tris, cols, nrms, depth = [], [], [], []
    total = 0
    for m in meshes:
        nf = m.face_normals
        total += int((nf @ d > 0).sum())
    simplified = total > MAX_TRIANGLES
    for i, m in enumerate(meshes):
        if simplified:
            box = m.bounding_box
            v, f, nf = box.vertices, box.faces, box.face_normals
        else:
            v, f, nf = m.vertices, m.faces, m.face_normals
        front = nf @ d > 0
        if not front.any():
            continue
        v = np.asarray(v, dtype=float)
        t = v[np.asarray(f)[front]]
        order = np.argsort(t.mean(axis=1) @ d, kind="stable")
        tris.append(t[order])
        nrms.append(nf[front][order])
        cols.append(np.tile(colors[i % len(colors)], (len(t), 1)))
        c = (v.min(axis=0) + v.max(axis=0)) / 2 if centres is None else centres[i]
        depth.append(np.full(len(t), float(np.asarray(c, dtype=float) @ d)))
    if not tris:
        return scene, ""
    pts = np.concatenate(tris)
    fc = shade(np.concatenate([np.concatenate(cols), np.ones((len(pts), 1))], axis=1),
               np.concatenate(nrms), view)
    # equal depth keys keep this order in Scene.draw (a stable sort): each body stays whole
    scene.add_polygons(pts, fc, fc, width=0.25, depth=np.concatenate(depth))
    return scene, " (bounding boxes: too many triangles to draw)" if simplified else ""


def render_solids(meshes_stacked: Sequence, meshes_folded: Sequence, out_dir: Path | str,
                  colors: Sequence | np.ndarray | None = None,
                  name: str = "",
                  centres: tuple[np.ndarray, np.ndarray] | None = None) -> list[Path]:
    """Write ``solids-stacked.png`` and ``solids-folded.png``: the printable bodies.

    ``meshes_*`` are lists of ``trimesh.Trimesh`` (one body each, same order in both states;
    an empty list skips that picture). ``colors`` is an optional (len, 3) RGB in 0..1 per body
    (for example by pile), default one palette colour per body. ``centres``: optional (stacked,
    folded) (len, 3) points that order the bodies far to near (the panels' slab centres; default
    the bounding-box centres, see :func:`_solids_scene`). Back faces are culled; above
    :data:`MAX_TRIANGLES` visible triangles the bodies are drawn as bounding boxes so that
    2000 panels take a few seconds. Returns the paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for j, (label, meshes, (az, el)) in enumerate((("stacked", meshes_stacked, (-56.0, 24.0)),
                                                   ("folded", meshes_folded, (-58.0, 28.0)))):
        meshes = list(meshes)
        if not meshes:
            continue
        cols = (np.asarray(colors, dtype=float).reshape(-1, 3) if colors is not None
                else palette(min(len(meshes), 10)))
        view = view_matrix(az, el)
        scene, note = _solids_scene(meshes, view, cols,
                                    None if centres is None else np.asarray(centres[j]))
        fig, axes = new_figure(9, 7.2)
        scene.draw(axes[0])
        state = "stacked state (as printed)" if label == "stacked" else "folded 3D state"
        _title(fig, f"{name + ': ' if name else ''}{len(meshes)} bodies, {state}{note}")
        path = out / f"solids-{label}.png"
        save(fig, path)
        written.append(path)
    return written
