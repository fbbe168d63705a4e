"""Material of a build: every body's size, volume and mass, the totals, filament and a rough
print time (issue 11.5).

Mass = volume x ``material.density`` (g/cm^3) of the template: the solid bodies, an upper
bound (a slicer at 20 % infill used 68 % of it on mountain-34: 239 of 351 cm^3). Filament
length = volume / (pi d^2 / 4) for ``material.filament_diameter`` d (FDM; 0 for powder).
Print time, rough and said so: for FDM, the bodies' volume / ``material.print_rate`` (mm^3 of
body per second, a whole print's rate: perimeters, infill, travel and layer changes
included); for powder bed, the stack's height / ``material.height_rate`` (mm/h: powder-bed
machines take time per layer, not per volume). fdm-pla's 5.1 mm^3/s is PrusaSlicer 2.5's own
estimate at its defaults (0.3 mm layers, 20 % infill) for mountain-34 in 2 piles: 351 cm^3
in 19.0 h; it is close for stacks of lightened panels and off for very thin or very bulky
prints; the slicer's figure is the one to trust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fabkit.fabrication.assembly import Assembly


@dataclass(frozen=True)
class PartFigures:
    """One body's size in its own frame (mm, sorted large to small), volume and mass."""

    size_mm: tuple[float, float, float]
    volume_mm3: float
    mass_g: float


def part_figures(asm: Assembly) -> list[PartFigures]:
    """Figures of every printed body (Assembly.printed: the stack's bodies, then the closure
    clips) in that order. Cost: one volume and box per distinct part."""
    density = asm.template.density
    seen: dict[str, PartFigures] = {}
    out = []
    for b in asm.printed()[0]:
        k = repr(b.part)
        if k not in seen:
            m = asm.part(b)
            box = m.bounding_box()
            size = tuple(sorted((round(box[3 + i] - box[i], 2) for i in range(3)),
                                reverse=True))
            vol = float(m.volume())
            seen[k] = PartFigures(size, round(vol, 1), round(vol * density / 1000, 2))
        out.append(seen[k])
    return out


def material_figures(asm: Assembly, stack_height_mm: float) -> dict:
    """Totals for run.json, the report and the summary: volume (cm^3), mass (g), filament (m,
    for the template's filament diameter), print time estimate (h) and how it is estimated."""
    tpl = asm.template
    parts = part_figures(asm)
    vol = sum(p.volume_mm3 for p in parts)
    d = tpl.filament_diameter
    out = {"material": tpl.material_name, "density_g_cm3": tpl.density,
           "volume_cm3": round(vol / 1000, 1), "mass_g": round(vol * tpl.density / 1000, 1),
           "filament_diameter_mm": d,
           "filament_m": round(vol / (math.pi * d * d / 4) / 1000, 1) if d > 0 else None}
    if tpl.print_rate > 0:
        hours = vol / tpl.print_rate / 3600
        how = (f"body volume / {tpl.print_rate:g} mm^3/s, material.print_rate, PrusaSlicer's "
               "rate at 0.3 mm layers and 20 % infill; the slicer's estimate is the one to "
               "trust")
    else:
        hours = stack_height_mm / tpl.height_rate if tpl.height_rate > 0 else None
        how = (f"stack height / {tpl.height_rate:g} mm/h (material.height_rate: powder-bed "
               "machines take time per layer)")
    out["print_hours"] = None if hours is None else round(hours, 1)
    out["print_time_estimate"] = how
    return out


def material_line(fig: dict) -> str:
    """One summary line of :func:`material_figures`."""
    fil = (f", {fig['filament_m']:g} m of {fig['filament_diameter_mm']:g} mm filament"
           if fig.get("filament_m") else "")
    hours = fig.get("print_hours")
    t = f"; about {hours:g} h to print ({fig['print_time_estimate']})" if hours else ""
    return (f"material: {fig['volume_cm3']:g} cm^3 of {fig['material']} "
            f"({fig['density_g_cm3']:g} g/cm^3): {fig['mass_g']:g} g{fil}{t}")
