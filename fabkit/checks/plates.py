"""The plates check (issue 11.1): everything that prints stands on its plate's bed.

A build for a bed (``--bed`` / ``--printer``) lays what it prints onto plates
(:func:`fabkit.printers.lay_out_plates`): the stack and the closure clips beside it, standing
in towers (clips of one kind on each other, the template's gap apart: the stacked and
printable checks see them so too), towers left over on plates of their own. This check takes
the placed bodies as the files have them (the stacked bodies, and the clips where
closures.3mf puts them) and measures, for every body, how far its box leaves its plate's bed
less the margin (x, y) or the bed's height (z, from the bed at z = 0). It fails when a body
leaves its plate, when a body is on no plate or on two, or when a plate names a body that is
not printed: the stated fit ("fits", "plates") is then not true. A build split into plates of
whole piles (:func:`fabkit.printers.choose_split`) has each plate's piles moved onto its own
bed (``Assembly.plate_moves``); the check also fails when a printed hinge joins two bodies on
different plates (only the plate joints, printed as closure clips, may join two plates).
"""

from __future__ import annotations

import time

from fabkit.checks.solids import CheckResult
from fabkit.printers import MARGIN_MM, Plate, body_boxes

TOLERANCE_MM = 1e-6
"""How far a body may pass its plate's border before it counts as leaving it (rounding)."""


def check_plates(asm, plates: list[Plate], margin: float = MARGIN_MM) -> CheckResult:
    """Every printed body (asm.printed(): stacked bodies and clips) inside its plate: x and y
    within the bed less ``margin``, z within [0, bed height]. Returns the check's result:
    plates, bodies, the largest excess (mm; <= 0 when every body is inside) and the worst
    bodies. Cost: O(bodies)."""
    t0 = time.perf_counter()
    bodies, tr = asm.printed()
    boxes = body_boxes(asm, bodies, tr)
    index = {b.name: i for i, b in enumerate(bodies)}
    seen: dict[str, int] = {}
    worst: list[tuple[float, str]] = []
    excess = -float("inf")
    for p in plates:
        ox, oy = p.origin
        w, d, h = p.size
        lo_lim = (ox + margin, oy + margin, 0.0)
        hi_lim = (ox + w - margin, oy + d - margin, h)
        for name in p.bodies:
            if name not in index:
                worst.append((float("inf"), f"plate {p.number}: {name} is not a printed body"))
                continue
            seen[name] = seen.get(name, 0) + 1
            lo, hi = boxes[index[name]]
            out = max(max(lo_lim[a] - lo[a], hi[a] - hi_lim[a]) for a in range(3))
            excess = max(excess, float(out))
            if out > TOLERANCE_MM:
                axis = max(range(3), key=lambda a: max(lo_lim[a] - lo[a], hi[a] - hi_lim[a]))
                worst.append((float(out), f"{name} leaves plate {p.number} by {out:.3g} mm "
                              f"along {'xyz'[axis]}"))
    for b in bodies:
        if seen.get(b.name, 0) != 1:
            worst.append((float("inf"), f"{b.name} is on {seen.get(b.name, 0)} plates"))
    plate_of = {name: p.number for p in plates for name in p.bodies}
    across = 0
    for i, j in sorted(asm.joined):  # a printed hinge holds its panels on one plate
        a, b = bodies[i].name, bodies[j].name
        if a in plate_of and b in plate_of and plate_of[a] != plate_of[b]:
            across += 1
            worst.append((float("inf"), f"{a} (plate {plate_of[a]}) and {b} (plate "
                          f"{plate_of[b]}) are joined by a printed hinge"))
    worst.sort(key=lambda w: (-w[0], w[1]))
    measured = {"plates": len(plates), "bodies": len(bodies),
                "max_excess_mm": round(excess, 6) if plates else None,
                "margin_mm": margin, "leaving": len(worst) - across,
                "hinges_across_plates": across,
                "plate_joints": len(getattr(asm, "joints", ()))}
    return CheckResult("plates", not worst, measured, [w for _, w in worst],
                       seconds=time.perf_counter() - t0)
