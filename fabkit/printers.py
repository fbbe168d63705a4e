"""Printers: build volumes, whether a stack fits one, and the pile count and panel edge that fit.

A stack of k piles on a W x D grid of cells (cell P = s + 2e, kinematics.Dimensions) with L
levels (pitch p = t + g) occupies W P + 2 r_k by D P + 2 r_k by L p - g millimetres: the
knuckles on the outer edges stick out r_k beyond the outer cell lines, the top panel carries
no gap. :func:`choose_fit` picks, for a given bed, the fewest piles whose stack at the
template's panel edge fits with :data:`MARGIN_MM` to spare on every side of the bed, else the
largest panel edge (down to the template's smallest) that fits some pile count, and says why.
Pile counts go up to :data:`MAX_AUTO_PILES` (the solver's range).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from fabkit.errors import FabkitError, InputError
from fabkit.fabrication.template import Template, load_template

if TYPE_CHECKING:
    import numpy as np

MARGIN_MM = 5.0
"""Free border kept between the stack (hinges included) and each edge of the bed."""

ALL_DIHEDRALS = (0, 90, -90)
"""The model dihedrals a closure clip is made for (parts.ClipKind)."""

MAX_AUTO_PILES = 64
"""Largest pile count the automatic choice tries (the solver's range, issue 12.1)."""

SPLIT_ROOM = 2.5
"""Cells per pile of the whole grid a domino snake split into plates walks on
(:func:`choose_split`): a failed walk costs minutes, and room makes it far likelier --
table-1964 in 43-45 piles on 7 x 10 (1.6 cells per pile) found no snake in 3 pile counts
(1119 s wall at load 9), on 14 x 8 (2.6) at the first (docs/printer-benchmarks.md)."""

MAX_PLATES = 12
"""Most plates of whole piles the automatic split makes (more: refused, naming the bed)."""


ONE_PLATE_SHRINK = 0.8
"""How much smaller than the largest panel edge that fits the bed the automatic choice makes
the panels (the printed shape) so that the stack and its clips print as one plate, one print
job instead of two or more: down to this fraction of it (the 822-panel ball on a 256 mm bed:
37.5 mm panels take 2 plates, a smaller edge one)."""


@dataclass(frozen=True)
class Bed:
    """A build volume in mm (x width, y depth, z height) and the printer it belongs to."""

    width: float
    depth: float
    height: float
    printer: str | None = None

    def text(self) -> str:
        size = f"{self.width:g} x {self.depth:g} x {self.height:g} mm"
        return f"{self.printer} ({size})" if self.printer else size


@dataclass(frozen=True)
class Printer:
    """A preset: the build volume its maker publishes."""

    name: str
    label: str
    width: float
    depth: float
    height: float
    source: str

    def bed(self) -> Bed:
        return Bed(self.width, self.depth, self.height, self.name)


PRINTERS: dict[str, Printer] = {p.name: p for p in (
    Printer("prusa-mk4", "Prusa MK4 / MK4S", 250, 210, 220,
            "Prusa Research, Original Prusa MK4 technical specifications (build volume)"),
    Printer("prusa-mini", "Prusa MINI+", 180, 180, 180,
            "Prusa Research, Original Prusa MINI+ specifications (build volume)"),
    Printer("bambu-x1", "Bambu Lab X1 Carbon / X1E", 256, 256, 256,
            "Bambu Lab, X1 Carbon specifications (build volume)"),
    Printer("bambu-p1", "Bambu Lab P1S / P1P", 256, 256, 256,
            "Bambu Lab, P1S specifications (build volume)"),
    Printer("ender-3", "Creality Ender-3 / Ender-3 V2", 220, 220, 250,
            "Creality, Ender-3 product page (build volume)"),
    Printer("voron-350", "Voron 2.4 350", 350, 350, 340,
            "Voron Design, Voron 2.4 documentation (350 mm kit: 350 x 350 x 340)"),
)}


def parse_bed(text: str) -> Bed:
    """``--bed WxDxH`` in mm; InputError if it is not three positive sizes."""
    m = re.fullmatch(r"\s*([0-9.]+)\s*[xX]\s*([0-9.]+)\s*[xX]\s*([0-9.]+)\s*", text or "")
    try:
        sizes = [float(g) for g in m.groups()] if m else None
    except ValueError:
        sizes = None
    if not sizes or not all(0 < v < 100_000 and math.isfinite(v) for v in sizes):
        raise InputError(f"--bed {text!r}: expected width x depth x height in mm, for example "
                         "--bed 256x256x256")
    return Bed(*sizes)


def bed_of_record(scale, where) -> Bed | None:
    """The bed of a run.json's "scale" (``bed_mm``, ``printer``), None when it has none;
    InputError naming ``where`` when the record is not three positive sizes in mm."""
    if not isinstance(scale, dict) or scale.get("bed_mm") is None:
        return None
    v, name = scale.get("bed_mm"), scale.get("printer")
    ok = (isinstance(v, list) and len(v) == 3 and all(
        isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
        and 0 < x < 100_000 for x in v) and (name is None or isinstance(name, str)))
    if not ok:
        raise InputError(f"{where}: scale.bed_mm must be three sizes in mm (0 < v < 100000) "
                         "and scale.printer a name or null; give the run.json fabkit wrote "
                         "(or remove it)")
    return Bed(float(v[0]), float(v[1]), float(v[2]), name)


def block_of_record(scale, where) -> tuple[int, int] | None:
    """The piles per plate (w, d) of a run.json "scale" of a build split into plates of
    whole piles ("plate_piles"), None when it has none; InputError naming ``where`` when it
    is not two whole numbers from 1. Cost: O(1)."""
    if not isinstance(scale, dict) or scale.get("plate_piles") is None:
        return None
    v = scale.get("plate_piles")
    if not (isinstance(v, list) and len(v) == 2 and all(
            isinstance(x, int) and not isinstance(x, bool) and 0 < x <= MAX_AUTO_PILES
            for x in v)):
        raise InputError(f"{where}: scale.plate_piles must be two whole numbers of piles "
                         f"(1 to {MAX_AUTO_PILES}); give the run.json fabkit wrote (or remove "
                         "it)")
    return (v[0], v[1])


def resolve_bed(bed: str | None, printer: str | None) -> Bed | None:
    """The build volume of ``--bed`` or ``--printer`` (None when neither is given)."""
    if bed and printer:
        raise InputError(f"--bed {bed} and --printer {printer}: give one of them")
    if printer:
        key = printer.strip().lower()
        if key not in PRINTERS:
            raise InputError(f"--printer {printer}: no such preset; choose one of "
                             f"{', '.join(PRINTERS)} (see 'fabkit printers') or give --bed WxDxH")
        return PRINTERS[key].bed()
    return parse_bed(bed) if bed else None


# --- sizes -------------------------------------------------------------------------------------
def stack_size(tpl: Template, grid: tuple[int, int], levels: int) -> tuple[float, float, float]:
    """(x, y, z) mm of a stack of ``levels`` levels on a ``grid`` of cells, hinges included.
    Cost: O(1)."""
    cell = tpl.edge + 2 * tpl.offset
    out = 2 * tpl.knuckle_radius
    return (grid[0] * cell + out, grid[1] * cell + out, levels * tpl.pitch - tpl.gap)


def fits(size: tuple[float, float, float], bed: Bed, margin: float = MARGIN_MM) -> bool:
    """True when ``size`` stands on ``bed`` with ``margin`` free on every side (turned by 90
    degrees if that is what fits) and is no taller than the bed."""
    x, y, z = size
    w, d = bed.width - 2 * margin, bed.depth - 2 * margin
    return z <= bed.height + 1e-9 and ((x <= w + 1e-9 and y <= d + 1e-9)
                                       or (y <= w + 1e-9 and x <= d + 1e-9))


def predicted_levels(n: int, piles: int) -> int:
    """Levels of the tallest pile the solver reaches for n panels in k piles: ceil(n/k) + 1
    (docs/benchmarks.md: every measured stacking is within it)."""
    return -(-n // piles) + (1 if piles > 1 else 0)


SNAKE_ROOM = 1.5
"""Cells per pile of the grid a many-pile domino snake gets (:func:`snake_room`): its grid
walk is a forced random walk (fabkit.stacking.dominoes._walk) and needs room -- table-1964
in 37 piles walks on none of its 1 800 starts on 8 x 6 and on about 1 % of them on 8 x 7
(docs/printer-benchmarks.md)."""


def snake_room(surface, exact: bool = True) -> float:
    """Cells per pile the fit gives the grid: :data:`SNAKE_ROOM` when an exact build of
    ``surface`` is the domino snake (no odd facet, fabkit.stacking.dominoes), else 1 (the
    compact grid). Cost: one dual graph."""
    if not exact or surface.n_faces % 2:
        return 1.0
    from fabkit.graph import dual_graph
    from fabkit.stacking.sidestep import odd_facets

    return 1.0 if odd_facets(dual_graph(surface)) else SNAKE_ROOM


SNAKE_SLACK = 5
"""Levels above ceil(n / k) a many-pile domino snake of a compact grid may build
(:func:`choose_snake_fit`): with piles at most ceil(n / k) + 1 high the pair heights of its
grid walk have about one level of play, so each junction's direction is all but forced and the
walk needs 1.5 cells per pile or more; with this much headroom (pair heights 4 levels either
side of the mean, dominoes._walk) it walks on a compact grid -- the 822-panel ball split 2 x 2
(3288 panels) on a 9 x 9 grid, piles of at most 55 levels: 16 of 100 walk starts reach all 67
piles, 0 of 100 at 61 piles (one level of play; docs/printer-benchmarks.md, session 9)."""

SNAKE_TALL_ROOM = 1.2
"""Cells per pile of the grid a snake with :data:`SNAKE_SLACK` headroom gets."""

SNAKE_MAX_PILES = 96
"""Largest pile count :func:`choose_snake_fit` tries: the headroom costs piles (the ball split
2 x 2 on a 256 mm bed: 67 instead of 61), and the snake needs no pile placement search (the
reason for :data:`MAX_AUTO_PILES`), only a grid walk of O(k) steps."""


def grids_for(piles: int, room: float = 1.0) -> list[tuple[int, int]]:
    """Grids W x D that hold k piles with no empty row or column, compact ones first; with
    ``room`` > 1 and more piles than the domino snake's height lists serve
    (dominoes.WALK_PILES, 6), grids of at least ``room`` k cells with no row or column to
    spare (room for its grid walk)."""
    from fabkit.stacking.dominoes import WALK_PILES

    cells = piles if room <= 1 or piles <= WALK_PILES else math.ceil(room * piles)
    out = [(w, d) for d in range(1, cells + 1) for w in range(1, cells + 1)
           if w * d >= cells and (w - 1) * d < cells and w * (d - 1) < cells]
    return sorted(out, key=lambda g: (g[0] + g[1], g[0] * g[1], -g[0]))


def with_edge(tpl_name: str, overrides: list[str], edge: float,
              digits: int | None = None) -> Template:
    """The template at panel edge ``edge``, scaled down where it must be (:func:`edge_overrides`;
    validated; InputError names the field)."""
    return load_template(tpl_name, edge_overrides(tpl_name, overrides, edge, digits))


MIN_KNUCKLE_MM = 0.8
"""Shortest knuckle the scaled hinge may have (two perimeters of a 0.4 mm nozzle)."""


def _given(tpl_name: str, overrides: list[str]) -> set[str]:
    """Template fields ("section.key") that ``overrides`` change: the user's, never scaled."""
    raw = load_template(tpl_name, [], validate=False).fields
    got = load_template(tpl_name, overrides, validate=False).fields
    return {f"{sec}.{k}" for sec, fields in got.items() for k, v in fields.items()
            if raw.get(sec, {}).get(k) != v}


def label_digits(n: int) -> int:
    """Digits of the longest panel number of an n-panel build (panels 0 .. n - 1)."""
    return len(str(max(n - 1, 0)))


def edge_overrides(tpl_name: str, overrides: list[str], edge: float,
                   digits: int | None = None) -> list[str]:
    """``overrides`` with ``panel.edge`` = ``edge`` and, when the template as given is refused at
    that edge, the small-panel scaling (issue 11.3): every field the user did not set that
    grows with the panel scales with it, down to the process minimums -- pin (min_pin_diameter),
    panel thickness (the least that holds pin, clearance and walls in one pitch), frame and rib
    widths and pin-bore caps (min_wall, two nozzle widths) -- then, if the hinge still does not
    fit its half edge, knuckles as short as two walls keep it there (opposite piles' hinges
    on one gap line take opposite halves); else (small panels) hinges take the middle of the
    edge between both corner keep-outs (Template.centred / edge_room), the pile gap goes to
    its least (e just above t + g/2), the knuckles to 3 and the knuckles' length to what fits
    (at least MIN_KNUCKLE_MM). A template that holds at the edge only centred is scaled too.
    ``digits``: the build's longest panel number, whose label must fit the panel too (None:
    not checked). InputError when even that is refused, naming the smallest panel that builds
    (with the labels of ``digits``).
    Deterministic; cost: a few template validations (a refusal: about 12 scalings more)."""
    try:
        return _edge_overrides(tpl_name, overrides, edge, digits)
    except InputError as exc:
        if not (math.isfinite(edge) and edge > 0):
            raise
        least = smallest_edge(tpl_name, overrides, digits)
        if least <= edge:
            raise
        why = str(exc).split("; use ")[0]  # its own advice is for the unscaled hinge
        raise InputError(f"{why}; with its thickness and hinge scaled to the process minimums "
                         f"(pin, walls, clearances kept) the smallest panel template {tpl_name} "
                         f"builds is {least:g} mm: use --panel {least:g} or more") from None


def _edge_overrides(tpl_name: str, overrides: list[str], edge: float,
                    digits: int | None = None) -> list[str]:
    out = _scaled_overrides(tpl_name, overrides, edge)
    if digits:
        tpl = load_template(tpl_name, out)
        if tpl.labels:
            from fabkit.fabrication.parts import PartBuilder

            PartBuilder(tpl).label_layout(digits)  # InputError when the numbers do not fit
    return out


def panel_advice(tpl_name: str, overrides: list[str], exc: InputError) -> str:
    """The refusal ``exc`` of a template whose ``--set panel.edge=S`` leaves no room for its
    hinge, with the advice that works: ``--panel S``, which scales thickness and hinge with the
    panel (tried first: only named when it builds). Other refusals come back as they are."""
    edge = None
    for o in overrides:
        k, _, v = o.partition("=")
        if k.strip() in ("panel.edge", "edge"):
            try:
                edge = float(v)
            except ValueError:
                edge = None
    if edge is None or not (math.isfinite(edge) and edge > 0):
        return str(exc)
    rest = [o for o in overrides if o.partition("=")[0].strip() not in ("panel.edge", "edge")]
    try:
        edge_overrides(tpl_name, rest, edge)
    except InputError:
        return str(exc)
    return (f"{exc}; or give --panel {edge:g} instead of --set panel.edge={edge:g}: it scales "
            "the thickness and hinge with the panel")


def _scaled_overrides(tpl_name: str, overrides: list[str], edge: float) -> list[str]:
    over = [o for o in overrides if o.partition("=")[0].strip() not in ("panel.edge", "edge")]
    over.append(f"panel.edge={edge:g}")
    try:
        if not load_template(tpl_name, over).centred:
            return over
        first = None  # holds only centred: try the half edge with a scaled hinge first
    except InputError as exc:
        first = exc
    base = load_template(tpl_name, over, validate=False)
    tpl0 = load_template(tpl_name, overrides, validate=False)
    if not (math.isfinite(edge) and 0 < edge < tpl0.edge):
        if first is None:
            return over
        raise first  # only a smaller, real panel is scaled
    r = edge / tpl0.edge
    given = _given(tpl_name, overrides)
    proc = base.fields["process"]
    min_wall = max(float(proc["min_wall"]), 2 * float(proc["nozzle"]))
    new: dict[str, float | int] = {}

    def up(v: float) -> float:
        return math.ceil(v * 20 - 1e-6) / 20  # 0.05 mm steps

    def put(key: str, value) -> None:
        if key not in given:
            new[key] = value

    def now() -> Template:
        return load_template(tpl_name, [*over, *(f"{k}={v:g}" for k, v in new.items())],
                             validate=False)

    put("hinge.pin_diameter", up(max(float(proc["min_pin_diameter"]),
                                     float(base.get("hinge.pin_diameter")) * r)))
    put("hinge.cap_length", up(max(min_wall, base.cap_length * r)))
    put("panel.frame_width", up(max(min_wall, float(base.get("panel.frame_width")) * r)))
    if float(base.get("panel.rib_width")) > 0:
        put("panel.rib_width", up(max(min_wall, float(base.get("panel.rib_width")) * r)))
    t = now()
    if float(t.get("hinge.knuckle_diameter")) == 0:
        # r_k = (t + g - room) / 2 must hold r_p + c_r + wall, and the tab r_k - g/2 - 0.4;
        # room between the knuckles of hinges one pitch apart: c_a + 0.1 as the derived
        # diameter leaves, but at least g + 0.1 (the stacked check wants g between unjoined
        # bodies; measured on sls-nylon: the derived r_k left 0.45 of the 0.5 mm at 20.5 mm)
        room = max(t.axial_clearance + 0.1, t.gap + 0.1)
        need = max(t.bore_radius + float(t.get("hinge.wall")), min_wall + t.gap / 2 + 0.4)
        put("panel.thickness", up(max(2 * need + room - t.gap, base.thickness * r)))
        if room > t.axial_clearance + 0.1 + 1e-9:
            tt = now()
            put("hinge.knuckle_diameter",
                math.floor((tt.pitch - room) * 20 + 1e-6) / 20)
    t = now()
    n, ca = t.knuckles, t.axial_clearance
    half = math.floor((t.hinge_room - 2 * (t.cap_length + ca) - (n - 1) * ca) / n * 20
                      + 1e-6) / 20
    if t.hinge_length > t.hinge_room + 1e-9 and half >= 2 * min_wall:
        # shorter knuckles keep the hinge on its half edge (opposite piles' hinges on one
        # gap line then take opposite halves, the solver's slot rule, stacking/clearance.py)
        put("hinge.knuckle_length", min(half, t.knuckle_length))
        t = now()
    if t.hinge_length > t.hinge_room + 1e-9 and "hinge.corner_keepout" not in given:
        # the exact-stacking corner keep-out (Template.exact_corner_keepout: perpendicular
        # axes cross e beyond the corner) frees most of the half edge; knuckles as long as fit
        put("hinge.corner_keepout", up(t.exact_corner_keepout))
        t = now()
        n, ca = t.knuckles, t.axial_clearance
        kl = math.floor((t.hinge_room - 2 * (t.cap_length + ca) - (n - 1) * ca) / n * 20
                        + 1e-6) / 20
        if kl >= MIN_KNUCKLE_MM:
            put("hinge.knuckle_length", min(kl, t.knuckle_length))
            t = now()
    if t.hinge_length > t.hinge_room + 1e-9:  # the centred layout (Template.centred)
        if float(t.get("panel.pile_gap")) == 0:
            put("panel.pile_gap", up(2 * (t.thickness + t.gap / 2) + 0.01))
        if t.knuckles > 3:
            put("hinge.knuckles", 3)
        if "hinge.corner_keepout" in new:  # a narrower pile gap moves the crossing inwards
            put("hinge.corner_keepout", up(now().exact_corner_keepout))
        t = now()
        n, ca = t.knuckles, t.axial_clearance
        kl = (t.edge_room - 2 * (t.cap_length + ca) - (n - 1) * ca) / n
        kl = math.floor(kl * 20 + 1e-6) / 20
        if kl >= MIN_KNUCKLE_MM:
            put("hinge.knuckle_length", min(kl, t.knuckle_length))
    out = [*over, *(f"{k}={v:g}" for k, v in sorted(new.items()))]
    load_template(tpl_name, out)
    return out


def smallest_edge(tpl_name: str, overrides: list[str], digits: int | None = None,
                  half: bool = False) -> float:
    """Smallest panel edge (0.5 mm steps) the template accepts with the other fields as given
    or scaled (:func:`edge_overrides`), its numbers of ``digits`` digits included; ``half``:
    with every hinge on its half edge (not centred: hinges of opposite piles on one gap line
    never meet; the automatic fit stops there). The buildability rules only get easier with
    a larger edge. Cost: about 12 scalings."""
    lo, hi = 0.5, float(load_template(tpl_name, overrides).edge)
    if _valid(tpl_name, overrides, lo, digits, half):
        return lo
    while hi - lo > 0.5:  # invariant: lo refused, hi accepted
        mid = math.floor((lo + hi) / 2 * 2) / 2
        if mid <= lo:
            break
        if _valid(tpl_name, overrides, mid, digits, half):
            hi = mid
        else:
            lo = mid
    return hi


def _valid(tpl_name: str, overrides: list[str], edge: float, digits: int | None,
           half: bool = False) -> bool:
    try:
        tpl = load_template(tpl_name, _edge_overrides(tpl_name, overrides, edge, digits))
        return not (half and tpl.centred)
    except InputError:
        return False


def largest_edge(tpl: Template, grid: tuple[int, int], bed: Bed,
                 margin: float = MARGIN_MM) -> float:
    """Largest panel edge (rounded down to 0.5 mm) whose stack on ``grid`` fits the bed's
    width and depth (either way round); may be <= 0 when nothing fits. Cost: O(1)."""
    out, e2 = 2 * tpl.knuckle_radius, 2 * tpl.offset
    best = -math.inf
    for w, d in ((bed.width, bed.depth), (bed.depth, bed.width)):
        s = min((w - 2 * margin - out) / grid[0], (d - 2 * margin - out) / grid[1]) - e2
        best = max(best, s)
    return math.floor(best * 2) / 2


def _largest_scaled_edge(tpl_name: str, overrides: list[str], top: float, smallest: Template,
                         grid: tuple[int, int], levels: int, bed: Bed) -> float | None:
    """Largest panel edge from ``top`` down to ``smallest``'s (0.5 mm steps) whose stack, the
    template scaled to that edge (:func:`edge_overrides`: thinner panels, smaller hinges),
    fits ``bed`` on ``grid`` at ``levels``; None if even the smallest does not. Scaling only
    shrinks the pile gap and knuckles with the edge, so the smallest panel's sizes bound the
    edge from above and each try's sizes bound the next. Cost: a few scalings."""
    s = math.floor(min(top, largest_edge(smallest, grid, bed)) * 2) / 2
    while s >= smallest.edge - 1e-9:
        t = with_edge(tpl_name, overrides, s)
        if fits(stack_size(t, grid, levels), bed):
            return s
        s = math.floor(min(s - 0.5, largest_edge(t, grid, bed)) * 2) / 2
    return None


@dataclass(frozen=True)
class FitChoice:
    """What :func:`choose_fit` chose: piles, grid, panel edge, the predicted stack, and why;
    ``clips_beside``: whether the closure clips are predicted to lie beside the stack on its
    plate (None: no clips)."""

    piles: int
    grid: tuple[int, int]
    edge: float
    levels: int
    size: tuple[float, float, float]
    reason: str
    clips_beside: bool | None = None
    block: tuple[int, int] | None = None  # a split build: at most w x d piles per plate
    plates: int = 1  # plates of piles (:func:`choose_split`)
    max_levels: int | None = None  # the snake's height cap (:func:`choose_snake_fit`)


def cut_edges(surface) -> tuple[int, tuple[int, ...]]:
    """(count, dihedrals) of the model edges no tree hinge takes, known before any stacking:
    the dual graph's edges less the n - 1 of a spanning tree (each closes with a clip when the
    template has closures), and the model dihedrals among 0 / +-90 that its edges have.
    Cost: one dual graph."""
    from fabkit.graph import dual_graph

    g = dual_graph(surface)
    dihedrals = sorted({int(round(float(d))) for _, _, d in g.edges(data="dihedral")}
                       & set(ALL_DIHEDRALS))
    return max(g.number_of_edges() - (surface.n_faces - 1), 0), tuple(dihedrals)


def choose_fit(n: int, tpl_name: str, overrides: list[str], bed: Bed,
               piles: int | None = None, edge: float | None = None,
               max_piles: int = MAX_AUTO_PILES, exclude: set[int] | None = None,
               extra_levels: int = 0, clips: int = 0,
               dihedrals: tuple[int, ...] = ALL_DIHEDRALS, room: float = 1.0) -> FitChoice:
    """Piles, grid and panel edge for n panels so that the stack fits ``bed``, and with it,
    where they can, its ``clips`` closure clips (:func:`cut_edges`; counted only when the
    template has closures) on the same plate (:func:`clips_beside`, the largest clip of
    ``dihedrals`` for every one: the real clips then fit too).

    ``piles`` / ``edge`` fix those (the user's --piles / --panel); ``exclude``: pile counts
    already tried and found too tall once solved; ``extra_levels``: levels those solved
    stacks had beyond :func:`predicted_levels`, added to every prediction. Order of
    preference: the largest panel edge first -- the template's (or the fixed one), else the
    largest that fits over all pile counts, not below the template's smallest with every
    hinge on its half edge (smallest_edge(half=True); --panel may go lower, centred) -- and
    at that edge one plate for everything before fewer piles; when no pile count gives one
    plate there, the largest panel edge down to :data:`ONE_PLATE_SHRINK` of it (and not
    below the half-edge minimum) at which one does (not with a fixed edge); else the clips
    print on plates of their own (:func:`lay_out_plates`). ``room``: cells per pile of the
    grids above 6 piles (:func:`snake_room`, :func:`grids_for`).
    Raises InputError saying what would fit (the smallest bed for the smallest panel, or how
    many plates) when nothing does.
    Cost: O(max_piles^2) size formulas and about 12 template validations.
    """
    exclude = exclude or set()
    counts = [piles] if piles else [k for k in range(1, min(max_piles, n) + 1)
                                     if k not in exclude]
    base = load_template(tpl_name, overrides)
    fixed = edge is not None
    dg = label_digits(n)
    first = with_edge(tpl_name, overrides, edge, dg) if fixed else base
    feet: dict[float, tuple[float, float, float]] = {}

    def beside(tpl: Template, size: tuple[float, float, float]) -> bool | None:
        if clips <= 0 or not tpl.closures:
            return None
        if tpl.edge not in feet:
            feet[tpl.edge] = clip_footprint(tpl, dihedrals)
        return clips_beside(size, bed, clips, feet[tpl.edge], gap=tpl.gap,
                            kinds=len(dihedrals))

    def note(ok: bool | None) -> str:
        if ok is None:
            return ""
        return (f", its {clips} clips beside it" if ok else
                f"; its {clips} clips do not fit beside the stack: they print on plates of "
                "their own")

    def fewest(k: int, g: tuple[int, int], levels: int, size, ok: bool | None) -> FitChoice:
        why = "the panel edge you gave" if fixed else "the template's panel edge"
        return FitChoice(k, g, first.edge, levels, size,
                         f"{k} pile{'s' * (k != 1)} on a {g[0]}x{g[1]} grid: the fewest that "
                         f"fit {bed.text()} at {why} ({first.edge:g} mm)" + note(ok), ok)

    alone = None
    for k in counts:
        levels = predicted_levels(n, k) + extra_levels
        for g in grids_for(k, room):
            size = stack_size(first, g, levels)
            if not fits(size, bed):
                continue
            ok = beside(first, size)
            if ok is False:
                if alone is None:
                    alone = (k, g, levels, size, ok)
                continue
            return fewest(k, g, levels, size, ok)
    least: list[float] = []

    def half_edge() -> float:  # not below the half-edge layout: a centred one may meet its
        if not least:           # neighbour pile's hinges
            least.append(smallest_edge(tpl_name, overrides, dg, half=True))
        return least[0]

    def one_plate(top: float) -> FitChoice | None:
        # the largest panel below ``top`` (0.5 mm steps, not below ONE_PLATE_SHRINK * top or
        # the half-edge minimum) at which some pile count prints stack and clips on one plate
        if fixed or clips <= 0 or not base.closures:
            return None
        s = math.floor(top * 2 - 1e-6) / 2
        low = max(half_edge(), ONE_PLATE_SHRINK * top)
        while s >= low - 1e-9:
            tpl = with_edge(tpl_name, overrides, s)
            for k in counts:
                levels = predicted_levels(n, k) + extra_levels
                if stack_size(tpl, (1, 1), levels)[2] > bed.height + 1e-9:
                    continue
                for g in grids_for(k, room)[:3]:
                    size = stack_size(tpl, g, levels)
                    if fits(size, bed) and beside(tpl, size):
                        return FitChoice(
                            k, g, s, levels, size,
                            f"{k} pile{'s' * (k != 1)} on a {g[0]}x{g[1]} grid with {s:g} mm "
                            f"panels: the largest panel at which the stack and its {clips} "
                            f"clips print as one plate of {bed.text()} (at {top:g} mm the "
                            "clips would need plates of their own)", True)
            s -= 0.5
        return None

    if alone is not None:
        return one_plate(first.edge) or fewest(*alone)
    s_min = half_edge()
    if not fixed:
        best = None
        smallest = with_edge(tpl_name, overrides, s_min)
        for k in counts:
            levels = predicted_levels(n, k) + extra_levels
            if stack_size(smallest, (1, 1), levels)[2] > bed.height + 1e-9:
                continue  # too tall even with the smallest (thinnest) panels
            for g in grids_for(k, room)[:3]:
                s = _largest_scaled_edge(tpl_name, overrides, base.edge, smallest, g, levels,
                                         bed)
                if s is None or (best is not None and s < best[0]):
                    continue
                tpl = with_edge(tpl_name, overrides, s)
                ok = beside(tpl, stack_size(tpl, g, levels))
                if best is None or (s, ok is not False) > (best[0], best[4] is not False):
                    best = (s, k, g, levels, ok)
        if best is not None:
            s, k, g, levels, ok = best
            got = one_plate(s) if ok is False else None
            if got is not None:
                return got
            tpl = with_edge(tpl_name, overrides, s)
            return FitChoice(k, g, s, levels, stack_size(tpl, g, levels),
                             f"{k} pile{'s' * (k != 1)} on a {g[0]}x{g[1]} grid with "
                             f"{s:g} mm panels: the largest panel that fits {bed.text()} "
                             f"(the template's {base.edge:g} mm does not fit in up to "
                             f"{max(counts)} piles)" + note(ok), ok)
    raise InputError(_cannot_fit(n, tpl_name, overrides, bed, counts,
                                 edge if fixed else s_min, fixed, extra_levels, room))


def choose_snake_fit(n: int, tpl_name: str, overrides: list[str], bed: Bed,
                     piles: int | None = None, edge: float | None = None,
                     max_piles: int = SNAKE_MAX_PILES, exclude: set[int] | None = None,
                     extra_levels: int = 0, clips: int = 0,
                     dihedrals: tuple[int, ...] = ALL_DIHEDRALS) -> FitChoice:
    """One plate for a domino snake of many piles on a compact grid, with height room: what
    :func:`choose_fit` picks when its piles may reach ceil(n / k) + :data:`SNAKE_SLACK`
    levels (the stack is predicted that tall, and the solver's walk is capped there:
    ``max_levels`` of the FitChoice) on grids of :data:`SNAKE_TALL_ROOM` cells per pile, over
    odd pile counts above dominoes.WALK_PILES only (with an even count the last pair's
    heights are forced by the sum n, and its walk rarely ends: 0 of 100 starts at 62, 66 and
    68 piles of the ball below, 4-16 at 64-67). For a model whose exact stacking is the
    domino snake, after :func:`choose_fit` with :func:`snake_room` found no single plate.
    Raises InputError as :func:`choose_fit` does (no such count fits). Cost: that of
    :func:`choose_fit`."""
    from fabkit.stacking.dominoes import WALK_PILES

    skip = set(exclude or set()) | {k for k in range(1, max_piles + 1)
                                    if k <= WALK_PILES or k % 2 == 0}
    if piles is not None and piles in skip:
        raise InputError(f"{bed.text()}: a domino snake of --piles {piles} gets no height "
                         "room (only odd pile counts above 6 do); give an odd --piles above 6")
    fit = choose_fit(n, tpl_name, overrides, bed, piles=piles, edge=edge, max_piles=max_piles,
                     exclude=skip, extra_levels=extra_levels + SNAKE_SLACK - 1, clips=clips,
                     dihedrals=dihedrals, room=SNAKE_TALL_ROOM)
    return replace(fit, max_levels=fit.levels,
                   reason=f"{fit.reason}; its piles may reach {fit.levels} levels "
                   f"({SNAKE_SLACK} above ceil(n / k)): room for the domino snake's walk on a "
                   "compact grid")


def _cannot_fit(n: int, tpl_name: str, overrides: list[str], bed: Bed, counts: list[int],
                edge: float, fixed: bool, extra_levels: int = 0, room: float = 1.0) -> str:
    """The refusal: what would fit instead (the smallest bed, or how many plates)."""
    tpl = with_edge(tpl_name, overrides, edge, label_digits(n))
    options = []
    for k in counts:
        levels = predicted_levels(n, k) + extra_levels
        for g in grids_for(k, room)[:2]:
            x, y, z = stack_size(tpl, g, levels)
            need = (max(x, y) + 2 * MARGIN_MM, min(x, y) + 2 * MARGIN_MM, z)
            options.append((max(need), need, k, g))
    _, need, k, g = min(options)
    x, y, z = need
    what = "at the panel edge you gave" if fixed else "even at the template's smallest panel"
    x, y, z = (math.ceil(v) for v in (x, y, z))  # rounded up: the bed named does fit
    split = plate_split(n, tpl, bed, counts, extra_levels, room)
    if split is None:
        plates = ("no split into plates of whole piles helps: even the shortest pile "
                  f"({split_levels(n, counts, extra_levels)} levels) is taller than the bed")
    else:
        plates = (f"or {split.plates} plates of this bed ({split.piles} piles on a "
                  f"{split.grid[0]}x{split.grid[1]} grid, at most {split.per_plate[0]}x"
                  f"{split.per_plate[1]} whole piles per plate; the build splits into at "
                  f"most {MAX_PLATES} plates, joined by closure clips, so it needs "
                  "hinge.closures on)")
    roomy = "" if room <= 1 or k <= 6 else (
        f", with {room:g} grid cells per pile: the exact stacking of this model, the domino "
        "snake, needs the room above 6 piles")
    return (f"{bed.text()}: the stack of {n} panels does not fit {what} ({edge:g} mm) in up to "
            f"{max(counts)} piles{roomy}; it needs a bed of at least {x} x {y} x {z} mm "
            f"({k} piles on a {g[0]}x{g[1]} grid), {plates}; use a larger printer, a thinner "
            "template (--set panel.thickness=...), or a coarser model (--pitch / --resolution)"
            + ("" if not fixed else ", or drop --panel"))


@dataclass(frozen=True)
class PlateSplit:
    """Plates of whole piles: ``piles`` on ``grid``, cut into ``plates`` blocks of at most
    ``per_plate`` (w, d) piles, each block's stack fitting the bed on its own."""

    plates: int
    piles: int
    grid: tuple[int, int]
    per_plate: tuple[int, int]
    levels: int


def split_levels(n: int, counts: list[int], extra_levels: int = 0) -> int:
    """Levels of the shortest pile any of ``counts`` gives n panels (predicted)."""
    return min(predicted_levels(n, k) for k in counts) + extra_levels


def plate_split(n: int, tpl: Template, bed: Bed, counts: list[int],
                extra_levels: int = 0, room: float = 1.0) -> PlateSplit | None:
    """The fewest plates of whole piles (then the fewest piles) that print n panels on
    ``bed`` at ``tpl``'s panel: for each pile count its predicted levels must stand on the
    bed, each plate holds the largest block of w x d cells whose stack (with its own outer
    knuckles and the margin) fits, and the k-pile grid is cut into such blocks. None when
    no pile count is low enough. Cost: O(len(counts) * grids * bed cells)."""
    best = None
    for k in counts:
        levels = predicted_levels(n, k) + extra_levels
        if stack_size(tpl, (1, 1), levels)[2] > bed.height + 1e-9:
            continue
        blocks = [(w, d) for w in range(1, k + 1) for d in range(1, k + 1)
                  if fits(stack_size(tpl, (w, d), levels), bed)]
        if not blocks:
            continue
        for g in grids_for(k, room)[:3]:
            for w, d in blocks:
                for gw, gd in (g, g[::-1]):
                    count = math.ceil(gw / w) * math.ceil(gd / d)
                    key = (count, k, -w * d)
                    if best is None or key < best[0]:
                        best = (key, PlateSplit(count, k, (gw, gd), (w, d), levels))
    return None if best is None else best[1]


def _largest_blocks(tpl: Template, bed: Bed, levels: int) -> list[tuple[int, int]]:
    """The largest blocks (w, d) of grid cells whose stack of ``levels`` fits ``bed`` (as it
    is, then turned): the most cells along x for the bed's width and along y for its depth,
    and the other way round. Cost: O(1)."""
    cell, out = tpl.edge + 2 * tpl.offset, 2 * tpl.knuckle_radius
    got = []
    for w_mm, d_mm in ((bed.width, bed.depth), (bed.depth, bed.width)):
        w = int((w_mm - 2 * MARGIN_MM - out) // cell + 1)
        d = int((d_mm - 2 * MARGIN_MM - out) // cell + 1)
        while w > 0 and not fits(stack_size(tpl, (w, 1), levels), bed):
            w -= 1
        while d > 0 and w > 0 and not fits(stack_size(tpl, (w, d), levels), bed):
            d -= 1
        if w > 0 and d > 0 and (w, d) not in got:
            got.append((w, d))
    return got


def _split_at(n: int, tpl: Template, bed: Bed, counts: list[int], extra_levels: int,
              room: float, max_plates: int):
    """(plates, piles, grid, block, levels) of the fewest plates of whole piles (then the
    fewest piles, then the most grid cells, the squarest grid) for n panels at ``tpl``'s
    panel, or None. A domino snake (``room`` > 1, more than dominoes.WALK_PILES piles)
    walks on the whole px x py blocks of cells (room for its walk: at least
    :data:`SPLIT_ROOM` cells per pile); other
    stackings get :func:`grids_for`'s compact grids, cut into blocks. Cost: O(counts *
    blocks * max_plates)."""
    from fabkit.stacking.dominoes import WALK_PILES

    best = None
    for k in counts:
        levels = predicted_levels(n, k) + extra_levels
        if stack_size(tpl, (1, 1), levels)[2] > bed.height + 1e-9:
            continue
        for w, d in _largest_blocks(tpl, bed, levels):
            if room > 1 and k > WALK_PILES:
                need = math.ceil(max(room, SPLIT_ROOM) * k)
                for px in range(1, max_plates + 1):
                    for py in range(1, max_plates // px + 1):
                        cells = px * w * py * d
                        if px * py < 2 or cells < need:
                            continue
                        key = (px * py, k, -cells, abs(px * w - py * d), px, py)
                        if best is None or key < best[0]:
                            best = (key, (px * py, k, (px * w, py * d), (w, d), levels))
                continue
            for g in grids_for(k, room)[:3]:
                for gw, gd in (g, g[::-1]):
                    count = math.ceil(gw / w) * math.ceil(gd / d)
                    if count < 2 or count > max_plates:
                        continue
                    key = (count, k, -w * d, gw, gd)
                    if best is None or key < best[0]:
                        best = (key, (count, k, (gw, gd), (w, d), levels))
    return None if best is None else best[1]


def choose_split(n: int, tpl_name: str, overrides: list[str], bed: Bed,
                 piles: int | None = None, edge: float | None = None,
                 max_piles: int = MAX_AUTO_PILES, exclude: set[int] | None = None,
                 extra_levels: int = 0, room: float = 1.0,
                 max_plates: int = MAX_PLATES) -> FitChoice | None:
    """Plates of whole piles for n panels whose stack fits no single plate of ``bed`` (what
    :func:`choose_fit` refuses; issue 11.1's split): the fewest plates (at most
    ``max_plates``), at the largest panel edge (0.5 mm steps, from the template's down to
    its smallest with every hinge on its half edge, or the fixed ``edge``) that still gives
    that many, then the fewest piles (:func:`_split_at`). The FitChoice's ``grid`` is the
    whole stack's, ``block`` the most piles (w, d) of one plate, ``size`` one block's stack;
    the tree hinges between plates print as closure clips (:func:`plate_joints`). None when
    nothing splits (the template has no closures, or no pile count is low enough for the
    bed). Deterministic; cost: about 8 evaluations of _split_at plus their scalings."""
    base = load_template(tpl_name, overrides)
    if not base.closures:
        return None
    exclude = exclude or set()
    counts = [piles] if piles else [k for k in range(2, min(max_piles, n) + 1)
                                     if k not in exclude]
    if not counts:
        return None
    dg = label_digits(n)

    def at(e: float):
        tpl = with_edge(tpl_name, overrides, e, dg)
        return tpl, _split_at(n, tpl, bed, counts, extra_levels, room, max_plates)

    if edge is not None:
        tpl, got = at(edge)
        s = edge
    else:
        s_min = smallest_edge(tpl_name, overrides, dg, half=True)
        tpl, got = at(s_min)
        s = s_min
        if got is not None:  # the largest edge with as few plates (binary search: a
            steps = int((math.floor(base.edge * 2) / 2 - s_min) * 2)  # larger panel never
            lo, hi = 0, max(steps, 0)                                  # takes fewer)
            while lo < hi:
                mid = (lo + hi + 1) // 2
                t2, g2 = at(s_min + mid / 2)
                if g2 is not None and g2[0] <= got[0]:
                    lo, tpl, got, s = mid, t2, g2, s_min + mid / 2
                else:
                    hi = mid - 1
    if got is None:
        return None
    plates, k, grid, block, levels = got
    size = stack_size(tpl, block, levels)
    why = ("at the panel edge you gave" if edge is not None else
           "even at the template's smallest panel")
    return FitChoice(k, grid, s, levels, size,
                     f"{k} piles on a {grid[0]}x{grid[1]} grid with {s:g} mm panels, on "
                     f"{plates} plates of at most {block[0]}x{block[1]} whole piles each: the "
                     f"stack does not fit one plate of {bed.text()} {why}; the hinges "
                     "between two plates print as closure clips (plate joints), pressed in "
                     "after printing", None, block, plates)


def unsolved_line(error: str, tried: list[int], bed: Bed, exact: bool) -> str:
    """The one line of a build for ``bed`` whose solver stacked none of the pile counts
    ``tried`` (the fewest that fit): the solver's own line for the last, what was tried, and
    for an exact build what is left: --inexact builds one whose thick panels miss the shape
    (its shape check fails)."""
    first = error.split("; try ")[0]
    counts = ", ".join(str(k) for k in tried)
    line = (f"{first}; for {bed.text()} the build tried {counts} piles (the fewest that fit "
            "this bed) and no stacking was found")
    if exact:
        line += ("; nothing that fits this bed builds exactly today (docs/benchmarks.md lists "
                 "the models the exact solver stacks); --inexact builds one, but its thick "
                 "panels then miss the shape (the shape check fails, in mm)")
    return line


# --- centred hinges (small panels) ----------------------------------------------------------------
SCALED_FIELDS = ("panel.edge", "hinge.pin_diameter", "hinge.cap_length", "panel.frame_width",
                 "panel.rib_width", "panel.thickness", "hinge.knuckle_diameter",
                 "hinge.knuckle_length", "hinge.corner_keepout", "panel.pile_gap",
                 "hinge.knuckles")
"""The fields :func:`edge_overrides` may scale with the panel."""


def centred_choice(result, tpl: Template, overrides: list[str],
                   restack: Callable[[int], list] | None = None) -> tuple[int, object]:
    """(rank, stacking) to build with a template whose hinges are centred on their edges
    (Template.centred: small panels): the first of the solver's stackings (``result``'s,
    rank order) whose tree has one hinge per cell boundary and gap, itself or regrown on the
    same stacked state (fabkit.stacking.centred.centred_clear). When none has, raises
    InputError saying what works: the nearest pile counts (k + 1, k - 1, k + 2, k - 2, from
    2) whose stackings (``restack(k)``: the solver's, rank order) have one, and the smallest
    panel with every hinge on its half edge, where facing hinges never meet.
    Cost: O(n) per stacking; on a refusal up to 4 solves."""
    from fabkit.graph import dual_graph
    from fabkit.stacking.centred import centred_clear, centred_conflicts

    stackings = [result.stacking, *result.alternatives]
    g = dual_graph(result.stacking.surface)
    for rank, st in enumerate(stackings, start=1):
        got = centred_clear(st, g)
        if got is not None:
            return rank, got
    k = int(result.piles)
    works = []
    for other in (k + 1, k - 1, k + 2, k - 2):
        if other < 2 or other > result.stacking.n or restack is None:
            continue
        try:
            alts = restack(other)
        except FabkitError:  # no stacking in that many piles: not advice (a bug propagates)
            continue
        if any(centred_clear(st, g) is not None for st in alts):
            works.append(other)
            break
    pairs = len(centred_conflicts(result.stacking, g))
    base = [o for o in overrides if o.partition("=")[0].strip() not in SCALED_FIELDS]
    half = smallest_edge(tpl.name, base, label_digits(result.stacking.n), half=True)
    name = result.stacking.surface.name
    advice = (f"use --piles {works[0]} (its stacking has room for them), or " if works else
              "use ")
    which = (f"in each of the solver's {len(stackings)} stackings" if len(stackings) > 1
             else "in the solver's stacking")
    raise InputError(
        f"{name}: with {tpl.edge:g} mm panels template {tpl.name} centres its hinges on their "
        f"edges, and {which} in {k} piles two hinges of facing piles lie on one cell boundary "
        f"at one height ({pairs} such pair{'s' * (pairs != 1)} in the best), where they "
        f"meet; {advice}--panel {half:g} or more (every hinge on its half edge)")


# --- the plates: what prints where on the bed ----------------------------------------------------
BED_SPACING_MM = 3.0
"""Between two clips, and between the clips and the stack, on a plate (the slicer's objects
stay apart; the stacked check wants only the template's gap)."""

PLATE_GAP_MM = 20.0
"""Between two plates' beds where the files lay them side by side (closures.3mf)."""


def clip_footprint(tpl: Template, dihedrals=ALL_DIHEDRALS) -> tuple[float, float, float]:
    """(x, y, z) mm of a box that holds any closure clip of ``tpl`` for the given model
    ``dihedrals`` standing on the bed as closures.3mf prints it (its own frame: the profile
    in x, y, the edge along z; parts.PartBuilder.clip_node): the largest x and the largest y
    over the clip kinds, so that a layout of this box for every clip is never beaten by the
    real clips. Cost: O(kinds), no boolean."""
    from fabkit.fabrication.parts import ClipKind, PartBuilder

    pb = PartBuilder(tpl)
    best = [0.0, 0.0, 0.0]
    kinds = [ClipKind(int(d), face, stepped) for d in dihedrals for face in ("front", "back")
             for stepped in (False, True)]
    for kind in kinds:
        if kind.stepped and not pb.clip_steps(kind):
            continue
        boxes = pb.clip_boxes(kind)
        lo = [min(min(b[0][1], b[1][1]) for b in boxes),
              min(min(-b[0][2], -b[1][2]) for b in boxes),
              min(min(b[0][0], b[1][0]) for b in boxes)]
        hi = [max(max(b[0][1], b[1][1]) for b in boxes),
              max(max(-b[0][2], -b[1][2]) for b in boxes),
              max(max(b[0][0], b[1][0]) for b in boxes)]
        best = [max(v, float(h - lo_)) for v, h, lo_ in zip(best, hi, lo, strict=True)]
    return (best[0], best[1], best[2])


def free_regions(stack_xy: tuple[float, float], room_xy: tuple[float, float],
                 spacing: float) -> list[tuple[float, float, float, float]]:
    """The bed's room beside a stack of ``stack_xy`` (x, y) mm laid in the corner (0, 0) of
    ``room_xy`` (the bed less its margin), as rectangles (x0, y0, x1, y1) in the order the
    clips fill them: the strip beyond the stack's far x (the whole depth), then the strip
    beyond its far y (the stack's width); ``spacing`` from the stack."""
    (x, y), (w, d) = stack_xy, room_xy
    return [(x + spacing, 0.0, w, d), (0.0, y + spacing, x, d)]


def pack_columns(sizes: list[tuple[float, float]],
                 regions: list[tuple[float, float, float, float]],
                 spacing: float) -> list[tuple[float, float]]:
    """Lower-left corners (x, y) of boxes of ``sizes`` (x, y) laid in order into ``regions``
    (x0, y0, x1, y1): in columns along +y, ``spacing`` apart, a new column beyond the widest
    box of the last one when the next box would pass the region's y1, the next region when a
    new column would pass its x1. Returns the corners of the boxes placed, in order: the
    first box that fits nowhere ends the list (the rest are not placed). Deterministic; cost:
    O(boxes + regions)."""
    out: list[tuple[float, float]] = []
    r, eps = 0, 1e-9
    if not regions:
        return out
    x, y, col, used = regions[0][0], regions[0][1], 0.0, False
    for w, d in sizes:
        while r < len(regions):
            x0, y0, x1, y1 = regions[r]
            if x + w <= x1 + eps and y + d <= y1 + eps:
                break
            if used:  # a new column
                x, y, col, used = x + col + spacing, y0, 0.0, False
                continue
            r += 1
            if r < len(regions):
                x, y, col, used = regions[r][0], regions[r][1], 0.0, False
        if r >= len(regions):
            break
        out.append((x, y))
        y, col, used = y + d + spacing, max(col, w), True
    return out


def clip_capacity(stack_xy: tuple[float, float], room_xy: tuple[float, float],
                  foot: tuple[float, float], spacing: float) -> int:
    """How many boxes of ``foot`` (x, y) :func:`pack_columns` lays beside the stack
    (:func:`free_regions`): per region, columns times rows. Cost: O(1)."""
    w, d = foot[0], foot[1]
    n = 0
    for x0, y0, x1, y1 in free_regions(stack_xy, room_xy, spacing):
        if x1 - x0 < w - 1e-9 or y1 - y0 < d - 1e-9:
            continue
        n += int((x1 - x0 + spacing + 1e-9) // (w + spacing)) * int(
            (y1 - y0 + spacing + 1e-9) // (d + spacing))
    return n


def _rooms(bed: Bed, margin: float) -> list[tuple[float, float]]:
    """The bed less its margin as (x, y) in the files' coordinates: as it is, then turned."""
    w, d = bed.width - 2 * margin, bed.depth - 2 * margin
    return [(w, d)] if abs(w - d) < 1e-9 else [(w, d), (d, w)]


def tower_size(height: float, clip_height: float, gap: float) -> int:
    """How many clips of ``clip_height`` (mm, along z as printed) one tower of clips holds
    within ``height``: the clips stand on each other ``gap`` apart (the template's gap g, the
    interface the stacked panels print over; checks.printable's other-material rule), so n
    of them are n h + (n - 1) g tall. At least 1 (a clip taller than ``height`` stands
    alone: the plates check then fails on it). Cost: O(1)."""
    return max(1, int((height + gap + 1e-9) // (clip_height + gap)))


def clips_beside(size: tuple[float, float, float], bed: Bed, clips: int,
                 foot: tuple[float, float, float], margin: float = MARGIN_MM,
                 gap: float = 0.0, kinds: int = 1) -> bool:
    """True when a stack of ``size`` fits ``bed`` and ``clips`` clips of ``foot`` lie beside
    it on the same bed (either way round: :func:`clip_capacity`), in towers as tall as the bed
    allows (:func:`tower_size`, ``gap`` apart; ``kinds``: the clip kinds, each tower of one
    kind, so up to ``kinds - 1`` towers more than the clips need)."""
    if not fits(size, bed, margin):
        return False
    if clips <= 0:
        return True
    per = tower_size(bed.height, foot[2], gap)
    towers = -(-clips // per) + max(kinds, 1) - 1
    return any(size[0] <= w + 1e-9 and size[1] <= d + 1e-9
               and clip_capacity(size[:2], (w, d), foot[:2], BED_SPACING_MM) >= towers
               for w, d in _rooms(bed, margin)) and foot[2] <= bed.height + 1e-9


@dataclass(frozen=True)
class Plate:
    """One print job: ``bodies`` (names, as in the 3MF and the BOM) on a bed of ``size``
    (x, y, z mm, turned when that is how the stack fits) whose corner lies at ``origin``
    (x, y) in the files' coordinates (stacked.3mf and closures.3mf; on a build split into
    plates of piles, the plates' own places beside each other); ``what`` it holds;
    ``piles``: its piles (numbered from 1 as everywhere) and ``stack``: their box (x, y, z
    mm, hinges included), when it holds piles."""

    number: int
    what: str
    bodies: tuple[str, ...]
    origin: tuple[float, float]
    size: tuple[float, float, float]
    piles: tuple[int, ...] = ()
    stack: tuple[float, float, float] | None = None

    def files(self) -> tuple[str, str]:
        """Its own print files (export.run.mesh_jobs), written when a build has more than
        one plate: ``plate-N.3mf``, ``plate-N.stl``."""
        return f"plate-{self.number}.3mf", f"plate-{self.number}.stl"

    def to_dict(self, files: bool = False) -> dict:
        """For run.json's "plate_list"; ``files``: name its own files (several plates)."""
        out = {"plate": self.number, "what": self.what, "bodies": len(self.bodies),
               "bed_origin_mm": [round(v, 3) for v in self.origin],
               "bed_mm": [round(v, 3) for v in self.size]}
        if self.piles:
            out["piles"] = list(self.piles)
        if self.stack is not None:
            out["stack_mm"] = [round(v, 2) for v in self.stack]
        if files:
            out["files"] = list(self.files())
        return out


def body_boxes(asm, bodies: list, transforms) -> np.ndarray:
    """(B, 2, 3) world boxes (lo, hi) of ``bodies`` at ``transforms``: each part's box
    corners placed (exact for the stacked state's quarter turns). Cost: O(bodies)."""
    import numpy as np

    local: dict = {}
    out = np.empty((len(bodies), 2, 3))
    for i, (b, m) in enumerate(zip(bodies, transforms, strict=True)):
        k = repr(b.part)
        if k not in local:  # the builder's box: a numbered panel's without a boolean
            bb = np.asarray(asm.builder.bounds(b.part), dtype=float)
            local[k] = np.array([[x, y, z, 1.0] for x in bb[[0, 3]] for y in bb[[1, 4]]
                                 for z in bb[[2, 5]]])
        pts = (local[k] @ np.asarray(m, dtype=float).T)[:, :3]
        out[i, 0], out[i, 1] = pts.min(axis=0), pts.max(axis=0)
    return out


def clip_towers(asm, height: float) -> list[list[int]]:
    """The closure clips (indices into ``asm.closures``) grouped into towers of at most
    :func:`tower_size` clips within ``height`` mm: one kind per tower (the same part, so each
    clip's first layer lies wholly over the one below it, ``tpl.gap`` under it), widest kind
    first, then by kind, each kind's clips in edge order. Deterministic; cost: O(clips)."""
    import numpy as np

    clips = list(asm.closures)
    by_kind: dict[str, list[int]] = {}
    for i, c in enumerate(clips):
        by_kind.setdefault(repr(c.part), []).append(i)
    boxes = {k: np.asarray(asm.builder.bounds(clips[ix[0]].part), dtype=float)
             for k, ix in by_kind.items()}
    order = sorted(by_kind, key=lambda k: (-round(float(boxes[k][3] - boxes[k][0]), 6),
                                           -round(float(boxes[k][4] - boxes[k][1]), 6), k))
    gap = asm.template.gap
    out: list[list[int]] = []
    for k in order:
        per = tower_size(height, float(boxes[k][5] - boxes[k][2]), gap)
        ix = by_kind[k]
        out += [ix[j:j + per] for j in range(0, len(ix), per)]
    return out


# --- plates of whole piles (a stack larger than the bed) --------------------------------------
def plate_groups(stacking, block: tuple[int, int]) -> np.ndarray:
    """(F,) plate index (from 0) of every panel of ``stacking`` cut into plates of whole
    piles, each plate a block of at most ``block`` (w, d) grid cells: the blocks tile the
    piles' cells from an offset (ox, oy) in [0, w) x [0, d) chosen for the fewest non-empty
    blocks, then the fewest tree hinges between two of them, then the smallest offset;
    plates numbered by their first pile (piles.pile_index order, so plate 1 holds pile 1).
    Deterministic; cost: O(w d (F + H))."""
    import numpy as np

    from fabkit.piles import pile_index

    pile, cells = pile_index(stacking)
    if len(cells) == 0:
        return np.zeros(0, dtype=np.int64)
    rel = cells - cells.min(axis=0)
    w, d = block
    pairs = np.array([(h.parent, h.child) for h in stacking.hinges], dtype=np.int64)
    best = None
    for ox in range(w):
        for oy in range(d):
            keys = (rel + (ox, oy)) // (w, d)
            _, inv = np.unique(keys, axis=0, return_inverse=True)
            inv = inv.reshape(-1)
            at = inv[pile]
            cross = int((at[pairs[:, 0]] != at[pairs[:, 1]]).sum()) if len(pairs) else 0
            key = (int(inv.max()) + 1, cross, ox, oy)
            if best is None or key < best[0]:
                best = (key, at)
    at = best[1]
    first: dict[int, int] = {}
    for p, g in zip(pile.tolist(), at.tolist(), strict=True):
        first[g] = min(first.get(g, p), p)
    order = {g: i for i, g in enumerate(sorted(first, key=first.get))}
    return np.array([order[g] for g in at.tolist()], dtype=np.int64)


def plate_joints(stacking, block: tuple[int, int] | None) -> frozenset:
    """The tree hinges (lo, hi) panel pairs between two plates of :func:`plate_groups`: they
    print as closure clips (fabrication.assembly, ``joints``). Empty without a block or on
    one plate. Cost: that of plate_groups."""
    if block is None:
        return frozenset()
    at = plate_groups(stacking, block)
    return frozenset((min(h.parent, h.child), max(h.parent, h.child))
                     for h in stacking.hinges if at[h.parent] != at[h.child])


def lay_out_plates(asm, bed: Bed, margin: float = MARGIN_MM,
                   block: tuple[int, int] | None = None) -> list[Plate]:
    """Lay everything that prints onto plates of ``bed`` and place the closure clips there
    (sets each ``Closure.bed``). Without ``block`` (or when its blocks hold every pile)
    plate 1 holds the stack in the corner of the bed less its ``margin``; with ``block``
    (w, d) the piles are cut into plates of whole piles (:func:`plate_groups`), plate i
    holding its block's piles, moved (``asm.plate_moves``, a translation per panel) into the
    corner of its own bed, the beds one beyond the other along +x in the files' coordinates
    (:data:`PLATE_GAP_MM` apart; plate 1's stack stays where stacked.3mf has it). Each
    stack's bed is turned when only that way round the stack fits, or more clips lie beside
    it. Towers of clips (:func:`clip_towers`: clips of one kind standing on each other the
    template's gap apart) fill the room beside the stacks, plate by plate, as
    :func:`pack_columns` lays them (:func:`free_regions`, :data:`BED_SPACING_MM` apart,
    widest first). The towers are as tall as the tallest stack (the clips then add no layer
    to the print; never taller than the bed) when that puts every clip beside a stack, else
    as tall as the bed; the towers left over fill plates of their own, beyond the stacks'
    plates along +x. A stack too large for the bed still gets its plate (the plates check
    then fails on it). Returns the plates; deterministic. Cost: O(bodies + clips)."""
    import numpy as np

    sp = BED_SPACING_MM
    tr = asm.transforms()
    boxes = body_boxes(asm, asm.bodies, tr)
    groups = (plate_groups(asm.stacking, block) if block is not None
              else np.zeros(len(asm.bodies), dtype=np.int64))
    own = np.array([b.panel for b in asm.bodies], dtype=np.int64)
    at = groups[own] if len(own) else own
    n_stack = int(at.max()) + 1 if len(at) else 1
    members = [np.flatnonzero(at == g) for g in range(n_stack)]
    los = [boxes[m, 0].min(axis=0) for m in members]
    his = [boxes[m, 1].max(axis=0) for m in members]
    clips = list(asm.closures)
    local = [np.asarray(asm.builder.bounds(c.part), dtype=float) for c in clips]
    box = [(float(b[3] - b[0]), float(b[4] - b[1])) for b in local]
    gap = asm.template.gap
    rooms = _rooms(bed, margin)
    full = (bed.width - 2 * margin, bed.depth - 2 * margin)

    def plan(height: float):
        towers = clip_towers(asm, height)
        sizes = [box[t[0]] for t in towers]
        beds, start = [], 0
        for lo, hi in zip(los, his, strict=True):
            sx, sy = float(hi[0] - lo[0]), float(hi[1] - lo[1])
            best = None
            for w, d in rooms:
                if sx > w + 1e-9 or sy > d + 1e-9:
                    continue
                placed = pack_columns(sizes[start:], free_regions((sx, sy), (w, d), sp), sp)
                if best is None or len(placed) > len(best[2]):
                    best = (w, d, placed)
            if best is None:  # the stack does not fit: it still is a plate, as the bed has it
                best = (*full, [])
            beds.append((best[0], best[1], towers[start:start + len(best[2])], best[2]))
            start += len(best[2])
        return towers, beds, towers[start:]

    tallest = max(float(hi[2]) for hi in his)
    towers, beds, rest = plan(min(tallest, bed.height))
    if clips and rest:
        towers, beds, rest = plan(bed.height)  # taller towers: fewer plates

    def put(tower: list[int], x: float, y: float, z: float) -> None:
        for j, i in enumerate(tower):
            m = np.eye(4)
            m[:3, 3] = (x - local[i][0], y - local[i][1],
                        z + j * (local[i][5] - local[i][2] + gap) - local[i][2])
            clips[i].bed = m

    split = n_stack > 1
    moves = np.repeat(np.eye(4)[None], len(asm.bodies), axis=0) if split else None
    pile_of = np.asarray(asm.piles)
    plates: list[Plate] = []
    x_at = y_at = 0.0
    for g, ((w, d, on, placed), lo, hi) in enumerate(zip(beds, los, his, strict=True)):
        if g == 0:
            origin = (float(lo[0]) - margin, float(lo[1]) - margin)
            x_at, y_at = origin
        else:
            origin = (x_at, y_at)
        shift = np.array([origin[0] + margin - lo[0], origin[1] + margin - lo[1], 0.0])
        if moves is not None:
            moves[members[g], :3, 3] = shift
        for t, (x, y) in zip(on, placed, strict=True):
            put(t, float(lo[0] + shift[0]) + x, float(lo[1] + shift[1]) + y, float(lo[2]))
        size = (w + 2 * margin, d + 2 * margin, bed.height)
        names = tuple(asm.bodies[i].name for i in members[g]) + tuple(
            clips[i].name for i in sorted(i for t in on for i in t))
        what = "stack" + (" and clips" if placed else "")
        piles = tuple(sorted({int(pile_of[asm.bodies[i].panel]) + 1 for i in members[g]}))
        plates.append(Plate(len(plates) + 1, what, names, origin, size,
                            piles if split else (), tuple(float(v) for v in hi - lo)))
        x_at = origin[0] + size[0] + PLATE_GAP_MM
    asm.plate_moves = moves
    z0 = float(los[0][2])
    while rest:
        got = pack_columns([box[t[0]] for t in rest], [(0.0, 0.0, *full)], sp)
        if not got:  # a clip larger than the bed: alone on a plate (the check fails on it)
            got = [(0.0, 0.0)]
        for t, (x, y) in zip(rest, got, strict=False):
            put(t, x_at + margin + x, y_at + margin + y, z0)
        on = sorted(i for t in rest[:len(got)] for i in t)
        plates.append(Plate(len(plates) + 1, "clips", tuple(clips[i].name for i in on),
                            (x_at, y_at), (bed.width, bed.depth, bed.height)))
        rest = rest[len(got):]
        x_at += bed.width + PLATE_GAP_MM
    return plates


# --- what a build reports ------------------------------------------------------------------------
def scale_figures(asm, bed: Bed | None, plates: list[Plate] | None = None,
                  block: tuple[int, int] | None = None) -> dict:
    """Panel edge and thickness, the shape's size (folded, in the input's orientation), the
    stack's size (mm, hinges included), the bed and whether the stack fits it with the
    margin, the closure clips (closures.3mf: their block's size, whether they all lie beside
    the stack on its plate, and the size of the stack and the clips there together) and the
    plates. ``plates``: the build's (:func:`lay_out_plates`, "plate_list" lists them);
    without them, with a bed, the clips as :func:`fabkit.fabrication.assembly.build_assembly`
    laid them out count a second plate when stack and clips do not fit together. ``block``:
    a build split into plates of whole piles (:func:`choose_split`; "plate_piles", and
    "stack_plates", the plates that hold piles): the stack then fits when every plate's
    piles do. For run.json, the report and the summary. Cost: O(bodies)."""
    import numpy as np

    from fabkit.export.orient import input_placement, placed_bounds

    lo, hi = placed_bounds(asm, asm.transforms())
    stack = [round(float(v), 2) for v in hi - lo]
    flo, fhi = placed_bounds(asm, input_placement(asm))
    shape = [round(float(v), 2) for v in fhi - flo]
    tpl = asm.template
    closures = list(getattr(asm, "closures", None) or [])
    on_first = ({n for p in plates if p.what.startswith("stack") for n in p.bodies}
                if plates else {c.name for c in closures})  # beside a stack, on its plate
    clip_size = both = None
    if closures:
        boxes = body_boxes(asm, asm.closure_bodies(), [c.bed for c in closures])
        clo, chi = boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)
        clip_size = [round(float(v), 2) for v in chi - clo]
        near = [i for i, c in enumerate(closures) if c.name in on_first]
        if near:
            blo = np.minimum(lo, boxes[near, 0].min(axis=0))
            bhi = np.maximum(hi, boxes[near, 1].max(axis=0))
            both = [round(float(v), 2) for v in bhi - blo]
    out = {"panel_edge_mm": tpl.edge, "panel_thickness_mm": tpl.thickness,
           "shape_size_mm": shape, "stack_size_mm": stack, "plates": len(plates or [1]),
           "clips": len(closures), "clips_size_mm": clip_size, "stack_and_clips_size_mm": both,
           "bed_mm": None, "printer": None, "fits": None, "clips_fit_beside": None,
           "margin_mm": MARGIN_MM}
    stacks = [p for p in plates or [] if p.piles]
    if block is not None:
        out["plate_piles"] = list(block)
        out["stack_plates"] = max(len(stacks), 1)
        out["plate_joints"] = len(getattr(asm, "joints", ()))
    if bed is not None:
        ok = fits(tuple(stack), bed)
        if stacks:  # plates of whole piles: each its own print job
            ok = all(p.stack is not None and fits(p.stack, bed) for p in stacks)
        if plates:
            beside = (None if not closures else
                      all(c.name in on_first for c in closures))
            count = len(plates)
        else:
            beside = None if both is None else fits(tuple(both), bed)
            count = 1 + (1 if ok and beside is False else 0)
        out.update(bed_mm=[bed.width, bed.depth, bed.height], printer=bed.printer, fits=ok,
                   clips_fit_beside=beside, plates=count)
    if plates:
        out["plate_list"] = [p.to_dict(files=len(plates) > 1) for p in plates]
    return out


def scale_line(fig: dict) -> str:
    """One summary line of :func:`scale_figures`."""
    def mm(v):
        return " x ".join(f"{x:.0f}" for x in v) + " mm"

    line = (f"scale: panel {fig['panel_edge_mm']:g} mm edge, {fig['panel_thickness_mm']:g} mm "
            f"thick; shape {mm(fig['shape_size_mm'])}; stack {mm(fig['stack_size_mm'])}; ")
    if fig["bed_mm"] is None:
        line += "bed not given (--bed WxDxH or --printer NAME to check the fit)"
    else:
        bed = Bed(*fig["bed_mm"], fig["printer"])
        line += (f"bed {bed.text()}: " + ("fits" if fig["fits"] else "DOES NOT FIT")
                 + f" ({fig['margin_mm']:g} mm margin)")
    if fig.get("clips"):
        line += f"; {fig['clips']} clips (closures.3mf, {mm(fig['clips_size_mm'])})"
        if fig.get("clips_fit_beside") is True:
            line += " fit beside the stack"
        elif fig.get("clips_fit_beside") is False and fig.get("plate_list"):
            own = [p for p in fig["plate_list"] if p["what"] == "clips"]
            alone = sum(p["bodies"] for p in own)
            line += (f": {fig['clips'] - alone} beside the stack, {alone} on {len(own)} "
                     f"plate{'s' * (len(own) != 1)} of their own")
        elif fig.get("clips_fit_beside") is False:
            line += (f" do not fit beside it (together {mm(fig['stack_and_clips_size_mm'])}):"
                     " print them as their own plate")
    if fig.get("plate_piles") and fig.get("stack_plates", 1) > 1:
        w, d = fig["plate_piles"]
        line += (f"; the stack on {fig['stack_plates']} plates of whole piles (at most {w}x{d} "
                 f"each: plate-N.3mf), {fig.get('plate_joints', 0)} hinges between plates "
                 "printed as clips (plate joints)")
    return line + f"; {fig['plates']} plate{'s' * (fig['plates'] != 1)}"


def printers_table() -> str:
    """The presets as text (for ``fabkit printers``)."""
    rows = [f"{'name':<12} {'build volume (mm)':<18} printer; source"]
    for p in PRINTERS.values():
        rows.append(f"{p.name:<12} {f'{p.width:g} x {p.depth:g} x {p.height:g}':<18} "
                    f"{p.label}; {p.source}")
    rows.append(f"the build keeps {MARGIN_MM:g} mm free on every side of the bed; "
                "--bed WxDxH gives any other volume")
    return "\n".join(rows)
