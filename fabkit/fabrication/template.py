"""Fabrication templates: one TOML file per process in ``templates/`` (``fabkit.templates``).

A template fixes the physical sizes of the stacked state (panel edge s, thickness t, gap g,
hinge offset e, so pitch p = t + g and cell P = s + 2e; kinematics.Dimensions) and of the one
hinge part every edge uses (pin radius r_p, knuckle radius r_k, radial clearance c_r, axial
clearance c_a). :func:`load_template` reads a template, applies ``--set`` overrides and refuses
one that cannot be built, naming the field (:class:`~fabkit.errors.InputError`).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from fabkit.errors import InputError
from fabkit.parse import parse_int

if TYPE_CHECKING:
    from fabkit.kinematics import Dimensions

SECTIONS = ("template", "process", "panel", "hinge")
OPTIONAL_SECTIONS = ("material", "label")
"""Sections a template may lack (older run folders' template.json): defaults apply."""

MATERIAL_DEFAULTS = {"name": "PLA", "density": 1.24, "filament_diameter": 1.75,
                     "print_rate": 5.1, "height_rate": 0.0}
"""[material] of a template without one: PLA on a 1.75 mm filament FDM printer."""

LABEL_DEFAULTS = {"enabled": False, "depth": 0.6, "stroke": 0.0, "height": 0.0}
"""[label] of a template without one (an older run folder's template.json): no labels, the
geometry it was built with."""

MAX_LENGTH_MM = 10_000.0
"""Largest panel or hinge size a template may ask for (10 m; anything past it is a typo)."""

MAX_SEGMENTS = 1024
"""Most polygon segments of a circle (hinge.segments): the memory of every hinge grows with it
(32 is smooth for print; 10^8 took 13 GB before this limit)."""

MAX_KNUCKLES = 99
"""Most knuckles of one hinge (hinge.knuckles); checked before the hinge length is computed."""

PROCESS_POSITIVE = ("process.min_clearance", "process.min_gap", "process.min_pin_diameter",
                    "process.min_wall", "process.layer_height")
"""The process limits that give a template's checks their meaning: each a finite number > 0
(a negative, zero or NaN limit would switch its check off); process.nozzle may be 0."""


@dataclass(frozen=True)
class Template:
    """A validated fabrication template; ``fields`` holds the raw section -> key -> value."""

    name: str
    fields: dict = field(compare=False, repr=False)

    def get(self, key: str):
        sec, _, k = key.partition(".")
        return self.fields[sec][k]

    # --- panel -------------------------------------------------------------------------
    @property
    def edge(self) -> float:
        return float(self.get("panel.edge"))

    @property
    def thickness(self) -> float:
        return float(self.get("panel.thickness"))

    @property
    def gap(self) -> float:
        return float(self.get("panel.gap"))

    @property
    def pitch(self) -> float:
        """p = t + g."""
        return self.thickness + self.gap

    @property
    def offset(self) -> float:
        """e: hinge axis distance beyond each panel edge; pile gap / 2, derived t + 1.5 g."""
        pg = float(self.get("panel.pile_gap"))
        return pg / 2 if pg > 0 else self.thickness + 1.5 * self.gap

    @property
    def pile_gap(self) -> float:
        return 2 * self.offset

    def dimensions(self) -> Dimensions:
        from fabkit.kinematics import Dimensions  # here: templates load without networkx

        return Dimensions(self.edge, self.thickness, self.gap, self.offset)

    # --- hinge -------------------------------------------------------------------------
    @property
    def pin_radius(self) -> float:
        return float(self.get("hinge.pin_diameter")) / 2

    @property
    def radial_clearance(self) -> float:
        return float(self.get("hinge.radial_clearance"))

    @property
    def axial_clearance(self) -> float:
        return float(self.get("hinge.axial_clearance"))

    @property
    def bore_radius(self) -> float:
        """r_p + c_r (the bore polygon is circumscribed about this circle)."""
        return self.pin_radius + self.radial_clearance

    @property
    def knuckle_radius(self) -> float:
        """r_k, given or derived as (p - c_a - 0.1) / 2 (hinges one pitch apart clear)."""
        d = float(self.get("hinge.knuckle_diameter"))
        return d / 2 if d > 0 else (self.pitch - self.axial_clearance - 0.1) / 2

    @property
    def knuckles(self) -> int:
        return int(self.get("hinge.knuckles"))

    @property
    def knuckle_length(self) -> float:
        return float(self.get("hinge.knuckle_length"))

    @property
    def cap_length(self) -> float:
        return float(self.get("hinge.cap_length"))

    @property
    def segments(self) -> int:
        return int(self.get("hinge.segments"))

    @property
    def hinge_length(self) -> float:
        """Axial length of the whole hinge: caps, knuckles and the clearances between them."""
        n, ca = self.knuckles, self.axial_clearance
        return 2 * (self.cap_length + ca) + n * self.knuckle_length + (n - 1) * ca

    @property
    def mid_gap(self) -> float:
        """Gap kept between the two half-edge hinges of one edge line (and, as the clearance
        term of :attr:`corner_keepout`, between a hinge and one crossing it near a corner)."""
        return max(self.gap, self.axial_clearance, float(self.get("process.min_gap")))

    @property
    def corner_keepout(self) -> float:
        """Distance K = e + r_k + mid_gap from each panel corner, along the edge, that no hinge
        body (pin, caps, knuckles, hooks) enters.

        In the folded state the single-axis offset hinges leave the branches that meet at a
        mesh vertex (convex, concave or flat) up to a few p/2 off the ideal lattice, and the
        hinges of two edges meeting at that vertex can then have coplanar, perpendicular axes
        that cross near the panel corner (measured: g/2 beyond it). A pin of radius r_k that
        starts K from the corner clears a perpendicular one whose axis crosses anywhere up to e
        inside the corner by mid_gap. ``hinge.corner_keepout`` > 0 gives K instead (not below
        :attr:`exact_corner_keepout`; the small-panel scaling, fabkit.printers, sets it).
        Cost: O(1).
        """
        given = float(self.fields["hinge"].get("corner_keepout", 0.0))
        return given if given > 0 else self.offset + self.knuckle_radius + self.mid_gap

    @property
    def exact_corner_keepout(self) -> float:
        """The least corner keep-out for EXACT stackings (EXACTNESS.md; the default since
        session 3). There every panel sits on its model face (front g/2 behind it) and every
        hinge axis lies on its panel's front or back side line: on the model edge line (front,
        g/2 in front of the front face) or t + g deeper (back; flat hinges may take either).
        Two perpendicular axes of edges that meet at a mesh vertex then cross at most t + g
        from the vertex, i.e. at least c = e - t - g beyond both panel corners (measured on
        donut-32 and mountain-34: flat back-side hinges beside a 90-degree edge; c may be
        negative, inside the corner). Pins of radius r_k that start K from their corners are
        (K + c) sqrt 2 apart at their closest ends, so K >= (2 r_k + mid_gap) / sqrt 2 - c
        keeps mid_gap between them; at least mid_gap. An inexact stacking (--inexact) may
        cross further inside: the folded check finds it. Cost: O(1)."""
        c = self.offset - self.thickness - self.gap
        return max(self.mid_gap, (2 * self.knuckle_radius + self.mid_gap) / math.sqrt(2) - c)

    @property
    def hinge_room(self) -> float:
        """Axial room for a hinge on its half edge: from the corner keep-out to mid_gap / 2
        before the edge's middle."""
        return self.edge / 2 - self.mid_gap / 2 - self.corner_keepout

    @property
    def edge_room(self) -> float:
        """Axial room for a hinge in the middle of its edge, between both corner keep-outs."""
        return self.edge - 2 * self.corner_keepout

    @property
    def centred(self) -> bool:
        """Small panels (issue 11.3): the half edge cannot hold the hinge, so every hinge takes
        the middle of its edge (between both corner keep-outs) instead of one half. Two hinges
        of one edge line at one height from opposite piles may then meet; the stacked check
        finds it (most exact stackings have none: mountain-34 in 2 piles, donut-32 in 3,
        panel-81 in 4)."""
        return self.hinge_length > self.hinge_room + 1e-9

    def span_start(self, half: int) -> float:
        """Edge coordinate (lambda from vertex a) of the hinge's first cap on a side, for the
        given half (1: towards vertex a + 1). The hinge is centred in the room between the
        corner keep-out and the edge's middle; the two halves are mirror images. Centred
        layout (:attr:`centred`): the middle of the edge, whatever the half."""
        if self.centred:
            return (self.edge - self.hinge_length) / 2
        lo = self.corner_keepout + (self.hinge_room - self.hinge_length) / 2
        return lo if half == 0 else self.edge - lo - self.hinge_length

    @property
    def tab_thickness(self) -> float:
        """Thickness of the hook (tab) that carries a knuckle from the panel to the axis."""
        return min(self.thickness, self.knuckle_radius - self.gap / 2 - 0.4)

    @property
    def closures(self) -> bool:
        """hinge.closures: a clip on every cut edge (model edges that are not tree hinges),
        printed beside the stack and pressed into sockets in the two panels' back faces once
        unfolded (fabrication.assembly, issue 9.4); off when the template has no such field
        (run folders written before closures)."""
        return bool(self.fields.get("hinge", {}).get("closures", False))

    def _hinge(self, key: str, default: float) -> float:
        return float(self.fields.get("hinge", {}).get(key, default))

    @property
    def closure_room(self) -> float:
        """Room for a closure clip along its edge: between the two corner keep-outs, less the
        clearance at both ends (mm)."""
        return self.edge - 2 * self.corner_keepout - 2 * self.closure_clearance

    @property
    def closure_width(self) -> float:
        """A closure clip's length along its edge (mm), centred on it: hinge.closure_width,
        shortened to :attr:`closure_room` on small panels."""
        return min(self._hinge("closure_width", 10.0), self.closure_room)

    @property
    def closure_clearance(self) -> float:
        """hinge.closure_clearance: the gap around a clip's peg in its socket (mm; small: a
        push fit that holds) and between the clip's plate and the panel."""
        return self._hinge("closure_clearance", 0.15)

    @property
    def min_wall(self) -> float:
        """The thinnest wall the process prints (mm): process.min_wall, at least two nozzle
        widths (two perimeters)."""
        proc = self.fields["process"]
        return max(float(proc["min_wall"]), 2 * float(proc.get("nozzle", 0.0)))

    @property
    def powder_bed(self) -> bool:
        """template.process is "powder-bed" (SLS/MJF): the powder holds every layer, so
        overhangs and islands print (a finding of the printable check, not a failure) and a
        clip's half peg needs no chamfer under it (PartBuilder.clip_node)."""
        return str(self.fields.get("template", {}).get("process", "FDM")).strip().lower() \
            == "powder-bed"

    @property
    def closure_peg(self) -> float:
        """Thickness of a clip's pegs and plates: three minimum walls (:attr:`min_wall`)."""
        return 3 * self.min_wall

    @property
    def closure_inset(self) -> float:
        """Distance of a socket's middle from its panel's edge: the middle of a lightened
        panel's frame, but at least one minimum wall, the clearance and half a peg (a
        lightened panel then keeps a solid boss around the socket, PartBuilder.slab)."""
        least = self.closure_peg / 3 + self.closure_clearance + self.closure_peg / 2
        if self.lightened:
            return max(float(self.get("panel.frame_width")) / 2, least)
        return least

    @property
    def closure_depth(self) -> float:
        """Depth of a socket in the panel's back face: half the panel."""
        return self.thickness / 2

    @property
    def lightened(self) -> bool:
        return bool(self.get("panel.lightened"))

    # --- material (issue 11.5; fabkit.material) ------------------------------------------
    def _material(self, key: str):
        return self.fields.get("material", {}).get(key, MATERIAL_DEFAULTS[key])

    @property
    def material_name(self) -> str:
        return str(self._material("name"))

    @property
    def density(self) -> float:
        """g/cm^3 of the printed material."""
        return float(self._material("density"))

    @property
    def filament_diameter(self) -> float:
        """mm; 0 for a process without filament."""
        return float(self._material("filament_diameter"))

    @property
    def print_rate(self) -> float:
        """Effective mm^3/s of a whole FDM print (0: time by height instead)."""
        return float(self._material("print_rate"))

    @property
    def height_rate(self) -> float:
        """mm of build height per hour of a powder-bed machine (0: time by volume)."""
        return float(self._material("height_rate"))

    # --- part labels (issue 11.4; parts.PartBuilder.label_layout) -------------------------
    def _label(self, key: str):
        return self.fields.get("label", {}).get(key, LABEL_DEFAULTS[key])

    @property
    def labels(self) -> bool:
        """label.enabled: every panel debossed with its number on its back face."""
        return bool(self._label("enabled"))

    @property
    def label_depth(self) -> float:
        """Depth of the debossed panel number (mm)."""
        return float(self._label("depth"))

    @property
    def label_stroke(self) -> float:
        """Stroke width of the panel number: label.stroke, or derived (0) as the thinnest wall
        the process prints, at least two nozzle widths."""
        k = float(self._label("stroke"))
        if k > 0:
            return k
        proc = self.fields["process"]
        return max(float(proc["min_wall"]), 2 * float(proc["nozzle"]))

    def summary(self) -> dict:
        """Derived numbers of the design (mm), for run summaries and checks.json; hinge_start /
        hinge_end: the hinge's span along an edge from the nearer panel corner."""
        return {
            "edge": self.edge, "thickness": self.thickness, "gap": self.gap,
            "pitch": round(self.pitch, 6), "offset_e": round(self.offset, 6),
            "pile_gap": round(self.pile_gap, 6), "cell": round(self.edge + 2 * self.offset, 6),
            "pin_radius": self.pin_radius, "bore_radius": round(self.bore_radius, 6),
            "knuckle_radius": round(self.knuckle_radius, 6),
            "radial_clearance": self.radial_clearance, "axial_clearance": self.axial_clearance,
            "hinge_length": round(self.hinge_length, 6), "knuckles": self.knuckles,
            "corner_keepout": round(self.corner_keepout, 6),
            "hinge_start": round(self.span_start(0), 6),
            "hinge_end": round(self.span_start(0) + self.hinge_length, 6),
        }


def _root():
    """The template folder: the source tree's ``templates/`` beside the imported package when
    there is one (a checkout or worktree run with PYTHONPATH: its own templates, not those an
    editable install's finder maps ``fabkit.templates`` to), else package data
    ``fabkit.templates``."""
    src = Path(__file__).resolve().parents[2] / "templates"
    if (src / "fdm-pla.toml").is_file():
        return src
    return resources.files("fabkit.templates")


def template_names() -> list[str]:
    """Names of the shipped templates (file stems in ``fabkit.templates``), sorted."""
    root = _root()
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _raw(name: str) -> tuple[dict, str]:
    root = _root()
    f = root / f"{name}.toml"
    # Only the names of the shipped files: never a path (../x), never an OSError (a name too
    # long for the file system was exit 1).
    if name not in template_names() or not f.is_file():
        raise InputError(f"--template {name}: no such template; choose one of "
                         f"{', '.join(template_names())} (see 'fabkit templates')")
    text = f.read_text()
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:  # a broken shipped file is a bug, say where
        raise InputError(f"template {name}: {exc}; fix the TOML file") from None


def template_text(name: str) -> str:
    """The template's TOML source with its field comments (for ``fabkit templates``)."""
    return _raw(name)[1]


def _parse_value(text: str, key: str = "value"):
    if re.fullmatch(r"[+-]?[0-9_]+", text):  # an integer: bounded before TOML converts it
        return parse_int(text.replace("_", ""), f"--set {key}", "give a value in the "
                         "template's range ('fabkit templates')")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a string


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``key=value`` strings; key ``section.field``, or a field name unique over sections."""
    out = {k: dict(v) for k, v in data.items()}
    for item in overrides:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"--set {item}: expected key=value, e.g. --set hinge.pin_diameter=2.6")
        if "." in key:
            sec, _, k = key.partition(".")
            if sec not in out or k not in out[sec]:
                raise InputError(f"--set {key}: no such template field; see 'fabkit templates'")
        else:
            hits = [s for s in (*SECTIONS, *OPTIONAL_SECTIONS) if key in out.get(s, {})]
            if len(hits) != 1:
                raise InputError(f"--set {key}: " + ("no such template field" if not hits else
                                 f"ambiguous, write {' or '.join(h + '.' + key for h in hits)}")
                                 + "; see 'fabkit templates'")
            sec, k = hits[0], key
        old = out[sec][k]
        new = _parse_value(value.strip(), f"{sec}.{k}")
        if isinstance(old, bool):
            if not isinstance(new, bool):
                raise InputError(f"--set {sec}.{k}={value}: expected true or false")
        elif isinstance(old, (int, float)):
            if isinstance(new, bool) or not isinstance(new, (int, float)):
                raise InputError(f"--set {sec}.{k}={value}: expected a number")
            if isinstance(old, int) and not isinstance(new, int):
                if float(new).is_integer():
                    new = int(new)
                else:
                    raise InputError(f"--set {sec}.{k}={value}: expected a whole number")
        out[sec][k] = new
    return out


def load_template(name: str = "fdm-pla", overrides: list[str] | None = None,
                  validate: bool = True) -> Template:
    """Read template ``name``, apply ``overrides`` (``key=value``) and validate it.

    ``validate=False`` skips the buildability rules (tests use it to build deliberately wrong
    products and see the checks fail). Raises InputError naming the first offending field.
    """
    data, _ = _raw(name)
    for sec in SECTIONS:
        if sec not in data:
            raise InputError(f"template {name}: section [{sec}] missing; fix the TOML file")
    data = apply_overrides(data, list(overrides or []))
    tpl = Template(name=str(data["template"].get("name", name)), fields=data)
    if validate:
        validate_template(tpl)
    return tpl


def _refuse(tpl: Template, key: str, what: str) -> InputError:
    return InputError(f"template {tpl.name}: {key} = {tpl.get(key)}: {what}")


def _refuse_material(tpl: Template, key: str, what: str) -> InputError:
    return InputError(f"template {tpl.name}: material.{key} = {tpl._material(key)}: {what}")


def smallest_edge_for_hinge(tpl: Template) -> float:
    """Smallest panel edge that holds the template's hinge in the middle of the edge (the
    centred layout of small panels): s - 2 K at least the hinge length (K = e + r_k + mid_gap,
    none of which depend on s). Rounded up to 0.1 mm. Cost: O(1)."""
    s = tpl.hinge_length + 2 * tpl.corner_keepout
    return math.ceil(s * 10 - 1e-9) / 10


def _room_advice(tpl: Template) -> str:
    """Advice for a hinge too long for its half edge that the rules accept: only changes
    that are themselves valid (at least 3 knuckles, knuckles at least two walls long)."""
    n, ca, room = tpl.knuckles, tpl.axial_clearance, tpl.edge_room
    out = [f"use panels of at least {smallest_edge_for_hinge(tpl):g} mm (panel.edge)"]
    if n > 3:
        out.append("fewer knuckles (hinge.knuckles=3)")
    kl = (room - 2 * (tpl.cap_length + ca) - (n - 1) * ca) / n
    min_kl = 2 * float(tpl.get("hinge.wall"))
    if kl >= min_kl:
        out.append(f"knuckles of at most {math.floor(kl * 10) / 10:g} mm "
                   "(hinge.knuckle_length)")
    return ", or ".join(out)


def validate_template(tpl: Template) -> None:
    """Refuse a template that cannot be built; the message names the field. Cost: O(1).

    Rules: positive sizes; gap and clearances at least what the process holds; walls at least
    the process minimum and two nozzle widths; the pin at least the process minimum; the
    knuckle (pin + clearance + walls) fits one pitch (r_k <= p/2 - c_a/2) and stays clear of the
    neighbouring pile (r_k <= e - min_gap); e >= t + g/2 (the +-90 degree corners clear); the
    hinge fits its half edge between the corner keep-out e + r_k + mid_gap and the edge's
    middle (:attr:`Template.corner_keepout`); an odd knuckle count >= 3 (the parent holds both
    ends).
    """
    for key in PROCESS_POSITIVE:
        v = tpl.get(key) if key.split(".", 1)[1] in tpl.fields["process"] else 1.0
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0
                or not math.isfinite(v) or v > MAX_LENGTH_MM):
            raise _refuse(tpl, key, "a process limit must be a positive finite number of mm "
                          "(a negative, zero or NaN limit would switch its check off)")
    for key in ("panel.edge", "panel.thickness", "panel.gap", "hinge.pin_diameter",
                "hinge.knuckle_length", "hinge.cap_length", "hinge.radial_clearance",
                "hinge.axial_clearance", "hinge.wall"):
        v = tpl.get(key)
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or not v > 0
                or not math.isfinite(v) or v > MAX_LENGTH_MM):
            raise _refuse(tpl, key, f"must be a positive number of mm up to {MAX_LENGTH_MM:g}")
    for key in ("panel.pile_gap", "hinge.knuckle_diameter", "panel.frame_width",
                "panel.rib_width", "process.nozzle"):
        v = tpl.get(key)
        if not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0 or not math.isfinite(v):
            raise _refuse(tpl, key, "must be a number >= 0 (0 = derived / none)")
    proc = tpl.fields["process"]
    if tpl.gap < proc["min_gap"]:
        raise _refuse(tpl, "panel.gap", f"below the {proc['min_gap']} mm this process keeps open"
                      "; raise it")
    for key in ("hinge.radial_clearance", "hinge.axial_clearance"):
        if tpl.get(key) < proc["min_clearance"]:
            raise _refuse(tpl, key, f"below the {proc['min_clearance']} mm clearance this "
                          "process holds (the hinge would fuse); raise it")
    min_wall = max(float(proc["min_wall"]), 2 * float(proc["nozzle"]))
    if tpl.get("hinge.wall") < min_wall:
        raise _refuse(tpl, "hinge.wall", f"thinner than the {min_wall} mm minimum wall "
                      "(process.min_wall, two nozzle widths); raise it")
    if tpl.get("hinge.pin_diameter") < proc["min_pin_diameter"]:
        raise _refuse(tpl, "hinge.pin_diameter", f"below the {proc['min_pin_diameter']} mm "
                      "this process prints reliably; raise it")
    n = tpl.get("hinge.knuckles")
    if not isinstance(n, int) or isinstance(n, bool) or not 3 <= n <= MAX_KNUCKLES or n % 2 == 0:
        raise _refuse(tpl, "hinge.knuckles", f"must be an odd whole number from 3 to "
                      f"{MAX_KNUCKLES}")
    n = tpl.get("hinge.segments")
    if not isinstance(n, int) or isinstance(n, bool) or not 12 <= n <= MAX_SEGMENTS:
        raise _refuse(tpl, "hinge.segments", f"must be a whole number from 12 to {MAX_SEGMENTS}"
                      " (polygon segments of a circle; memory grows with it)")
    rk, ca = tpl.knuckle_radius, tpl.axial_clearance
    need = tpl.bore_radius + tpl.get("hinge.wall")
    limit = tpl.pitch / 2 - ca / 2
    if need > limit + 1e-9:
        raise _refuse(tpl, "hinge.pin_diameter",
                      f"pin + clearance + walls need a knuckle of radius {need:.3g} mm but the "
                      f"thickness allows {limit:.3g} mm (p/2 - c_a/2, p = t + g = "
                      f"{tpl.pitch:.3g}); use a thinner pin or thicker panels")
    if rk > limit + 1e-9:
        raise _refuse(tpl, "hinge.knuckle_diameter",
                      f"radius {rk:.3g} mm exceeds p/2 - c_a/2 = {limit:.3g} mm")
    if rk < need - 1e-9:
        raise _refuse(tpl, "hinge.knuckle_diameter",
                      f"radius {rk:.3g} mm leaves walls under {tpl.get('hinge.wall')} mm "
                      "around the bore; raise it or use a thinner pin")
    e = tpl.offset
    if e < tpl.thickness + tpl.gap / 2 + 1e-9:
        raise _refuse(tpl, "panel.pile_gap", f"e = {e:.3g} mm is below t + g/2 = "
                      f"{tpl.thickness + tpl.gap / 2:.3g} mm (90-degree corners would collide)")
    if rk > e - proc["min_gap"] + 1e-9:
        raise _refuse(tpl, "panel.pile_gap", f"knuckles of radius {rk:.3g} mm would come "
                      f"within {proc['min_gap']} mm of the neighbouring pile (e = {e:.3g})")
    if tpl.tab_thickness < min_wall:
        raise _refuse(tpl, "panel.thickness", f"the hook that carries a knuckle would be "
                      f"{tpl.tab_thickness:.3g} mm thick, under the {min_wall} mm minimum wall")
    given = tpl.fields["hinge"].get("corner_keepout", 0.0)
    if (not isinstance(given, (int, float)) or isinstance(given, bool) or given < 0
            or not math.isfinite(given)):
        raise _refuse(tpl, "hinge.corner_keepout", "must be a number >= 0 (0 = derived)")
    if 0 < given < tpl.exact_corner_keepout - 1e-9:
        raise _refuse(tpl, "hinge.corner_keepout", f"below {tpl.exact_corner_keepout:.3g} mm, "
                      "the least that keeps perpendicular hinges at a corner apart even in an "
                      "exact stacking; raise it or set 0 (derived)")
    room = tpl.edge_room
    if tpl.hinge_length > room + 1e-9:
        raise _refuse(tpl, "hinge.knuckle_length", f"the hinge ({tpl.knuckles} knuckles, caps "
                      f"and clearances) is {tpl.hinge_length:.3g} mm long but its edge holds "
                      f"{max(room, 0.0):.3g} mm between the two {tpl.corner_keepout:.3g} mm "
                      "corner keep-outs (e + r_k + gap); " + _room_advice(tpl))
    mat = tpl.fields.get("material", {})
    for key in ("density", "filament_diameter", "print_rate", "height_rate"):
        v = mat.get(key, MATERIAL_DEFAULTS[key])
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0
                or not math.isfinite(v) or v > 100_000):
            raise _refuse_material(tpl, key, "must be a number >= 0")
    if not 0 < tpl.density <= 30:
        raise _refuse_material(tpl, "density", "must be above 0 and at most 30 g/cm^3")
    lab = tpl.fields.get("label", {})
    if not isinstance(lab.get("enabled", False), bool):
        raise InputError(f"template {tpl.name}: label.enabled = {lab['enabled']}: expected true "
                         "or false")
    for key in ("depth", "stroke", "height"):
        v = lab.get(key, LABEL_DEFAULTS[key])
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or v < 0
                or not math.isfinite(v) or v > MAX_LENGTH_MM):
            raise InputError(f"template {tpl.name}: label.{key} = {v}: must be a number of mm "
                             ">= 0" + (" (0 = derived)" if key != "depth" else ""))
    if tpl.labels:
        layer = float(proc.get("layer_height", 0.2))
        floor = tpl.thickness - tpl.label_depth
        if tpl.label_depth < 2 * layer - 1e-9 or floor < min_wall - 1e-9:
            raise InputError(f"template {tpl.name}: label.depth = {tpl.label_depth}: the "
                             f"debossed number must be at least two layers ({2 * layer:g} mm) "
                             f"deep and leave {min_wall:g} mm of panel under it (at most "
                             f"{tpl.thickness - min_wall:g} mm); or --set label.enabled=false")
        if tpl.label_stroke < min_wall - 1e-9:
            raise InputError(f"template {tpl.name}: label.stroke = {tpl.label_stroke}: thinner "
                             f"than the {min_wall:g} mm this process prints (two nozzle widths, "
                             "process.min_wall); raise it or set 0 (derived)")
    if not isinstance(tpl.fields["hinge"].get("closures", False), bool):
        raise _refuse(tpl, "hinge.closures", "expected true or false")
    if tpl.closures:
        _validate_closures(tpl)
    if tpl.lightened:
        fw = tpl.get("panel.frame_width")
        if not min_wall <= fw < tpl.edge / 2:
            raise _refuse(tpl, "panel.frame_width", f"must be between {min_wall} mm and half "
                          "the edge")


def _validate_closures(tpl: Template) -> None:
    """Refuse closure sizes that do not work: a clip width or clearance that is no positive
    number, a clearance above a quarter peg (the clip would not hold), an edge whose middle
    holds less than two pegs of clip (small panels shorten the clip to the room there).
    Cost: O(1)."""
    for key, default in (("closure_width", 10.0), ("closure_clearance", 0.15)):
        v = tpl.fields["hinge"].get(key, default)
        if (not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v)
                or v < 0 or (key == "closure_width" and v <= 0) or v > MAX_LENGTH_MM):
            raise _refuse(tpl, f"hinge.{key}", "must be a positive number of mm"
                          if key == "closure_width" else "must be a number of mm >= 0")
    if tpl.closure_clearance > tpl.closure_peg / 4 + 1e-9:
        raise _refuse(tpl, "hinge.closure_clearance", f"at most a quarter of the "
                      f"{tpl.closure_peg:g} mm peg, or the clip does not hold")
    if tpl.closure_room < 2 * tpl.closure_peg - 1e-9:
        raise InputError(f"template {tpl.name}: hinge.closures: a closure clip needs "
                         f"{2 * tpl.closure_peg:g} mm of edge between the corner keep-outs "
                         f"but a {tpl.edge:g} mm panel leaves {max(tpl.closure_room, 0):.3g} "
                         "mm; use larger panels or --set hinge.closures=false")


def template_from_fields(fields: dict, validate: bool = True, where: str = "template") -> Template:
    """A template from already-resolved fields (e.g. a run folder's template.json)."""
    try:
        data = {sec: dict(fields[sec]) for sec in SECTIONS}
        data.update({sec: dict(fields[sec]) for sec in OPTIONAL_SECTIONS if sec in fields})
        _refuse_unknown(fields)
        name = data["template"].get("name", "template")
        if not isinstance(name, str):
            raise InputError(f"template.name must be a string, not {type(name).__name__}")
        tpl = Template(name=name, fields=data)
        if validate:
            validate_template(tpl)
    except KeyError as exc:
        raise InputError(f"{where}: not a fabkit template (missing {exc}); rebuild the run "
                         "folder with 'fabkit build'") from None
    except (TypeError, AttributeError, ValueError) as exc:
        raise InputError(f"{where}: not a fabkit template ({exc}); rebuild the run folder "
                         "with 'fabkit build'") from None
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    return tpl


def _known_fields() -> dict[str, set[str]]:
    """Every section and field of the shipped templates (their union): what a template.json
    written by ``fabkit build`` can hold."""
    known: dict[str, set[str]] = {}
    for name in template_names():
        for sec, vals in _raw(name)[0].items():
            if isinstance(vals, dict):
                known.setdefault(sec, set()).update(vals)
    return known


def _refuse_unknown(fields: dict) -> None:
    """InputError naming the first section or field that no shipped template has: a read-back
    template that fabkit did not write is refused, never half-used."""
    known = _known_fields()
    for sec in sorted(fields, key=str):
        if sec not in known:
            raise InputError(f"unknown template section {str(sec)[:40]!r}; rebuild "
                             "the run folder with 'fabkit build'")
        vals = fields[sec]
        for key in sorted(vals, key=str) if isinstance(vals, dict) else ():
            if key not in known[sec]:
                raise InputError(f"unknown template field {sec}.{str(key)[:40]}; "
                                 "rebuild the run folder with 'fabkit build'")
