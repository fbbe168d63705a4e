"""A tiny painter's-algorithm renderer on matplotlib's Agg canvas (no pyplot, no display).

Why not mplot3d: it sorts whole collections, not single polygons against the lines drawn on
them, so hinges on the far side show through the near side. Here every polygon is projected
orthographically, sorted by depth once, and drawn by one ``PolyCollection``; decorations that
lie on a panel (hinge segments, markers) are drawn right after that panel, so they are hidden
exactly when the panel is. Cost: O(P log P) for P primitives; about 0.3 s for 10 000 on one core.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure


def view_matrix(azim: float, elev: float) -> np.ndarray:
    """(3, 3) rows: screen right, screen up, towards the viewer, for a camera at azimuth
    ``azim`` and elevation ``elev`` degrees (z up)."""
    a, e = np.deg2rad(azim), np.deg2rad(elev)
    d = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    up = np.cross(d, right)
    return np.stack([right, up, d])


@dataclass
class Scene:
    """Primitives collected in 3D, drawn in 2D with one depth sort.

    Each primitive has a depth key (its group's depth) and a rank inside the group, so that a
    panel's decorations follow the panel.
    """

    view: np.ndarray
    polys: list[np.ndarray] = field(default_factory=list)
    depth: list[float] = field(default_factory=list)
    rank: list[int] = field(default_factory=list)
    face: list[tuple] = field(default_factory=list)
    edge: list[tuple] = field(default_factory=list)
    width: list[float] = field(default_factory=list)

    def project(self, pts: np.ndarray) -> np.ndarray:
        """(..., 3) world points -> (..., 3) screen x, y and depth."""
        return np.asarray(pts, dtype=float) @ self.view.T

    def add_polygons(self, pts: np.ndarray, faces, edges=None, width: float = 0.0,
                     depth: np.ndarray | None = None, rank: int = 0) -> None:
        """Add (N, K, 3) filled polygons with (N, 4) or one RGBA ``faces`` colour each."""
        pts = np.asarray(pts, dtype=float)
        if len(pts) == 0:
            return
        scr = self.project(pts)
        d = scr[..., 2].mean(axis=1) if depth is None else np.asarray(depth, dtype=float)
        fc = _colors(faces, len(pts))
        ec = fc if edges is None else _colors(edges, len(pts))
        closed = np.concatenate([scr[..., :2], scr[:, :1, :2]], axis=1)
        self.polys.extend(closed)
        self.depth.extend(d.tolist())
        self.rank.extend([rank] * len(pts))
        self.face.extend(map(tuple, fc))
        self.edge.extend(map(tuple, ec))
        self.width.extend([width] * len(pts))

    def add_lines(self, a: np.ndarray, b: np.ndarray, color, width: float,
                  depth: np.ndarray, rank: int = 1) -> None:
        """Add segments a[i] -> b[i] (N, 3), sorted with ``depth`` (N,) of the panel they lie on."""
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        if len(a) == 0:
            return
        sa, sb = self.project(a)[:, :2], self.project(b)[:, :2]
        self.polys.extend(np.stack([sa, sb], axis=1))
        self.depth.extend(np.asarray(depth, dtype=float).tolist())
        self.rank.extend([rank] * len(a))
        self.face.extend([(0.0, 0.0, 0.0, 0.0)] * len(a))
        self.edge.extend(map(tuple, _colors(color, len(a))))
        self.width.extend([width] * len(a))

    def add_markers(self, centers: np.ndarray, radius: float, color, edge, depth: np.ndarray,
                    shape: str = "circle", rank: int = 3, width: float = 0.8) -> None:
        """Add screen-space markers (circle or star) of ``radius`` in world units at ``centers``."""
        centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        if len(centers) == 0:
            return
        if shape == "star":
            ang = np.pi / 2 + np.arange(10) * np.pi / 5
            rad = np.where(np.arange(10) % 2 == 0, 1.0, 0.42) * radius
        else:
            ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
            rad = np.full(16, radius)
        ring = np.stack([np.cos(ang) * rad, np.sin(ang) * rad], axis=1)
        scr = self.project(centers)[:, :2]
        pts = scr[:, None, :] + ring[None]
        pts = np.concatenate([pts, pts[:, :1]], axis=1)
        self.polys.extend(pts)
        self.depth.extend(np.asarray(depth, dtype=float).tolist())
        self.rank.extend([rank] * len(centers))
        self.face.extend(map(tuple, _colors(color, len(centers))))
        self.edge.extend(map(tuple, _colors(edge, len(centers))))
        self.width.extend([width] * len(centers))

    def add_text(self, centers: np.ndarray, texts: list[str], height: float, color,
                 background, depth: np.ndarray, rank: int = 5) -> None:
        """Add ``texts[i]`` centred on the screen image of ``centers[i]`` (N, 3), glyphs
        ``height`` world units tall, facing the viewer, sorted with ``depth`` (N,) of the panel
        they lie on so that a hidden panel hides its text as well. Glyph outlines are filled
        with ``color``, their holes (the inside of 0, 4, 6, 8, 9) with ``background`` (N, 3|4
        RGBA, the panel's colour). Cost: one glyph outline per distinct text."""
        from matplotlib.font_manager import FontProperties
        from matplotlib.textpath import TextPath

        centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        if len(centers) == 0:
            return
        scr = self.project(centers)[:, :2]
        bg = _colors(background, len(centers))
        fg = tuple(to_rgba(color))
        prop = FontProperties(family="DejaVu Sans", weight="bold")
        shapes: dict[str, list[tuple[np.ndarray, bool]]] = {}
        for i, t in enumerate(texts):
            if t not in shapes:
                path = TextPath((0, 0), t, size=1.0, prop=prop)
                polys = [q for q in path.to_polygons(closed_only=True) if len(q) >= 3]
                area = [0.5 * float(np.sum(q[:-1, 0] * q[1:, 1] - q[1:, 0] * q[:-1, 1]))
                        for q in polys]
                outer = np.sign(max(area, key=abs)) if area else 1.0
                ext = path.get_extents()
                mid = np.array([(ext.x0 + ext.x1) / 2, (ext.y0 + ext.y1) / 2])
                # the font's cap height is about 0.73 em: glyphs come out ``height`` tall
                shapes[t] = [((q - mid) / 0.73, bool(np.sign(a) != outer))
                             for q, a in zip(polys, area, strict=True)]
            for q, hole in shapes[t]:
                self.polys.append(scr[i] + q * height)
                self.depth.append(float(depth[i]))
                self.rank.append(rank + 1 if hole else rank)
                c = tuple(bg[i]) if hole else fg
                self.face.append(c)
                self.edge.append(c)
                self.width.append(0.0)

    def draw(self, ax) -> None:
        """Draw everything into the 2D axes ``ax`` (equal aspect, no frame)."""
        ax.set_aspect("equal")
        ax.set_axis_off()
        if not self.polys:
            return
        order = np.lexsort((np.asarray(self.rank), np.asarray(self.depth)))
        polys = [self.polys[i] for i in order]
        coll = PolyCollection(polys, closed=False,
                              facecolors=[self.face[i] for i in order],
                              edgecolors=[self.edge[i] for i in order],
                              linewidths=[self.width[i] for i in order],
                              joinstyle="round", capstyle="round")
        ax.add_collection(coll)
        allpts = np.concatenate([p for p in self.polys])
        lo, hi = allpts.min(axis=0), allpts.max(axis=0)
        pad = 0.04 * max(float((hi - lo).max()), 1e-9)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)


def _colors(c, n: int) -> np.ndarray:
    """(n, 4) RGBA from one colour (name or tuple) or an (n, 3|4) array."""
    if isinstance(c, str) or (isinstance(c, tuple) and len(c) in (3, 4) and np.isscalar(c[0])):
        return np.tile(np.asarray(to_rgba(c), dtype=float), (n, 1))
    arr = np.asarray(c, dtype=float)
    if arr.ndim == 1:
        return np.tile(np.asarray(to_rgba(tuple(arr)), dtype=float), (n, 1))
    if arr.shape[1] == 3:
        arr = np.concatenate([arr, np.ones((len(arr), 1))], axis=1)
    return arr


def shade(base: np.ndarray, normals: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Lambert-like shading of (N, 3|4) colours by (N, 3) unit normals under a light from the
    viewer's upper left; faces seen from behind get the light on their back."""
    light = view.T @ np.array([-0.35, 0.55, 0.76])
    light /= np.linalg.norm(light)
    towards = normals @ view[2]
    n = np.where(towards[:, None] < 0, -normals, normals)
    k = 0.58 + 0.42 * np.clip(n @ light, 0.0, 1.0)
    out = np.array(base, dtype=float, copy=True)
    out[:, :3] = np.clip(out[:, :3] * k[:, None], 0, 1)
    return out


def new_figure(width: float, height: float, ncols: int = 1):
    """A Figure on an Agg canvas and its ``ncols`` axes side by side."""
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    fig.subplots_adjust(left=0.01, right=0.99, bottom=0.02, top=0.9, wspace=0.02)
    return fig, axes


def save(fig: Figure, path, dpi: int = 100) -> None:
    """Write ``fig`` as a PNG whose bytes depend only on the picture (no version stamp)."""
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
