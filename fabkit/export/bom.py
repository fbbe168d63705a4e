"""Bill of materials: every part with its pile, level, hinges, size, volume and mass (CSV,
deterministic)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from fabkit.fabrication.assembly import Assembly
from fabkit.material import part_figures
from fabkit.piles import pile_number

COLUMNS = ("part", "kind", "label", "pile", "level", "facing", "cell_x", "cell_y", "fold",
           "angle_3d_deg", "hinges", "length_mm", "width_mm", "height_mm", "volume_mm3",
           "mass_g")
"""label: the number debossed on a panel's back face (the N of its name; empty for hinges and
when label.enabled is off); length / width / height: the part's box in its own frame, largest
first; mass from the
template's material.density (fabkit.material). Totals: run.json "material"."""


def bom_rows(asm: Assembly) -> list[dict]:
    """One row per body (a panel, with the hinges it carries: name, own role, stacked fold and
    3D angle; each pin is one body with its inner panel); piles
    numbered from 1 (pile 1 = the first occupied cell in (x, y) order); then one row per
    closure clip (kind "closure": the two panels it joins, its edge's dihedral)."""
    st = asm.stacking
    cells = st.cells()
    folds = {(h.parent, h.child): h.fold for h in st.hinges}
    carried: dict[int, list[str]] = {i: [] for i in range(st.n)}
    for h in asm.printed_hinges():  # a plate joint prints as a clip (its own row)
        ax = asm.axes[h]
        what = (f"{asm.hinge_name(h)}", f"{folds[(ax.parent, ax.child)]}, "
                f"{round(math.degrees(ax.folded_angle))} deg")
        carried[ax.parent].append(f"{what[0]} (parent, {what[1]})")
        carried[ax.child].append(f"{what[0]} (child, {what[1]})")
    rows = []
    closures = {c.name: c for c in asm.closures}
    for b, fig in zip(asm.printed()[0], part_figures(asm), strict=True):
        if b.kind == "closure":  # a loose clip, printed beside the stack (closures.3mf)
            c = closures[b.name]
            # its pile is panel a's (the colour it gets in closures.3mf)
            rows.append({"part": b.name, "kind": "closure", "label": "",
                         "pile": pile_number(asm.piles[c.a]),
                         "level": "", "facing": "", "cell_x": "", "cell_y": "", "fold": "",
                         "angle_3d_deg": c.dihedral,
                         "hinges": f"closes panel-{c.a:04d} / panel-{c.b:04d} "
                                   + ("(plate joint)" if c.joint else "(cut edge)"),
                         "length_mm": fig.size_mm[0], "width_mm": fig.size_mm[1],
                         "height_mm": fig.size_mm[2], "volume_mm3": fig.volume_mm3,
                         "mass_g": fig.mass_g})
            continue
        p = asm.poses[b.panel]
        row = {"part": b.name, "pile": pile_number(asm.piles[b.panel]), "level": p.z,
               "cell_x": int(cells[b.panel][0]), "cell_y": int(cells[b.panel][1])}
        # every body is a panel: each hinge's pin is one body with its inner panel
        lab = b.part[4].text if len(b.part) > 4 else ""
        row.update(kind="panel", label=lab, facing=p.f, fold="", angle_3d_deg="",
                   hinges="; ".join(carried[b.panel]))
        row.update(length_mm=fig.size_mm[0], width_mm=fig.size_mm[1],
                   height_mm=fig.size_mm[2], volume_mm3=fig.volume_mm3, mass_g=fig.mass_g)
        rows.append(row)
    return rows


def write_bom(path: Path, asm: Assembly) -> int:
    """Write bom.csv; returns the number of rows. Level/pile of a hinge are its parent's."""
    rows = bom_rows(asm)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    return len(rows)
