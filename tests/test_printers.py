"""Printers: build volumes, the stack's size formula against the built solids, the fit choice
(fewest piles, else smaller panels, else a refusal that says what would fit), and the scale
figures every build reports."""

from __future__ import annotations

import json

import pytest

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.printers import (
    MARGIN_MM,
    PRINTERS,
    SNAKE_ROOM,
    SNAKE_SLACK,
    SNAKE_TALL_ROOM,
    Bed,
    choose_fit,
    choose_snake_fit,
    cut_edges,
    fits,
    grids_for,
    parse_bed,
    resolve_bed,
    scale_figures,
    smallest_edge,
    snake_room,
    stack_size,
    with_edge,
)
from fabkit.stacking.hamiltonian import hamiltonian_stacking
from fabkit.surface.readers import load_surface


def test_bed_and_printer_options():
    assert parse_bed("256x256x256") == Bed(256, 256, 256)
    assert parse_bed(" 250 X 210 x 220.5 ") == Bed(250, 210, 220.5)
    for bad in ("256x256", "0x10x10", "axbxc", "1e400x1x1", ""):
        with pytest.raises(InputError, match="--bed"):
            parse_bed(bad)
    assert resolve_bed(None, "Prusa-MINI") == Bed(180, 180, 180, "prusa-mini")
    assert resolve_bed(None, None) is None
    with pytest.raises(InputError, match="no such preset; choose one of prusa-mk4"):
        resolve_bed(None, "makerbot")
    with pytest.raises(InputError, match="give one of them"):
        resolve_bed("100x100x100", "prusa-mk4")
    assert {"prusa-mk4", "prusa-mini", "bambu-x1", "bambu-p1", "ender-3", "voron-350"} <= set(
        PRINTERS)
    assert all(p.source for p in PRINTERS.values())


def test_stack_size_formula_is_the_built_stack():
    tpl = load_template("fdm-pla")
    asm = build_assembly(hamiltonian_stacking(load_surface("l-14")), tpl)
    got = scale_figures(asm, None)["stack_size_mm"]
    want = stack_size(tpl, (1, 1), 14)
    assert got == pytest.approx(list(want), abs=0.01)
    assert scale_figures(asm, None)["fits"] is None


def test_fits_keeps_the_margin_and_turns():
    size = (100.0, 50.0, 80.0)
    assert fits(size, Bed(100 + 2 * MARGIN_MM, 50 + 2 * MARGIN_MM, 80))
    assert fits(size, Bed(50 + 2 * MARGIN_MM, 100 + 2 * MARGIN_MM, 80))  # turned by 90 degrees
    assert not fits(size, Bed(100 + 2 * MARGIN_MM - 0.1, 50 + 2 * MARGIN_MM, 80))
    assert not fits(size, Bed(100 + 2 * MARGIN_MM, 50 + 2 * MARGIN_MM - 0.1, 80))
    assert not fits(size, Bed(200, 200, 79.9))


def test_grids_have_no_empty_rows():
    assert grids_for(1) == [(1, 1)]
    assert grids_for(4)[0] == (2, 2) and (4, 1) in grids_for(4) and (3, 2) not in grids_for(4)


def test_a_many_pile_domino_snake_gets_a_roomier_grid():
    """Above 6 piles the domino snake's grid walk needs about room k cells (snake_room):
    only exact builds of models without odd facets get them; up to 6 piles nothing changes."""
    assert grids_for(37, 1.5)[0] == (8, 7) and grids_for(37)[0] == (8, 5)
    assert grids_for(6, 1.5) == grids_for(6) and grids_for(37, 1.0) == grids_for(37)
    table = load_surface("table-1964")
    assert snake_room(table) == SNAKE_ROOM and snake_room(table, exact=False) == 1.0
    assert snake_room(load_surface("l-14")) == 1.0  # odd facets: the ladder, compact grids
    clips, dihedrals = cut_edges(table)
    fit = choose_fit(1964, "fdm-pla", [], resolve_bed(None, "bambu-x1"), clips=clips,
                     dihedrals=dihedrals, room=SNAKE_ROOM)
    assert (fit.piles, fit.grid) == (37, (8, 7)) and fits(fit.size, resolve_bed(None, "bambu-x1"))
    with pytest.raises(InputError, match="domino snake, needs the room above 6 piles"):
        choose_fit(1964, "fdm-pla", [], resolve_bed(None, "prusa-mk4"), clips=clips,
                   dihedrals=dihedrals, room=SNAKE_ROOM)
    assert choose_fit(1964, "fdm-pla", [], resolve_bed(None, "prusa-mk4"), clips=clips,
                      dihedrals=dihedrals).grid == (8, 6)  # compact: the walk never found one


def test_a_snake_without_a_plate_gets_height_room_on_a_compact_grid():
    """The 822-panel ball split 2 x 2 (3288 panels, no odd facet: the domino snake) on a 256 mm
    bed: no one-plate fit with 1.5 cells per pile (choose_fit), but with SNAKE_SLACK levels of
    headroom an odd pile count on a compact 9 x 9 grid at the smallest panel (17 mm) fits, the
    walk capped at the bed's 55 levels. An even --piles gets no room; without 67 no count
    fits 9 x 9; a bed too low for any count up to SNAKE_MAX_PILES is refused."""
    bed = parse_bed("256x256x256")
    with pytest.raises(InputError, match="domino snake, needs the room above 6 piles"):
        choose_fit(3288, "fdm-pla", [], bed, room=SNAKE_ROOM)
    fit = choose_snake_fit(3288, "fdm-pla", [], bed)
    assert (fit.piles, fit.grid, fit.edge, fit.max_levels) == (67, (9, 9), 17.0, 55)
    assert fit.levels == -(-3288 // 67) + SNAKE_SLACK and fits(fit.size, bed)
    assert fit.grid[0] * fit.grid[1] >= SNAKE_TALL_ROOM * fit.piles
    assert "may reach 55 levels" in fit.reason
    with pytest.raises(InputError, match="1.2 grid cells per pile"):  # 69 need 83 cells
        choose_snake_fit(3288, "fdm-pla", [], bed, exclude={67})
    with pytest.raises(InputError, match="odd --piles above 6"):
        choose_snake_fit(3288, "fdm-pla", [], bed, piles=68)
    with pytest.raises(InputError, match="does not fit"):
        choose_snake_fit(3288, "fdm-pla", [], parse_bed("180x180x180"))


def test_choose_fit_fewest_piles_then_smaller_panels_then_refuses():
    tall = choose_fit(34, "fdm-pla", [], Bed(256, 256, 256))
    assert tall.piles == 1 and tall.edge == 50 and fits(tall.size, Bed(256, 256, 256))
    low = choose_fit(34, "fdm-pla", [], Bed(256, 256, 120))  # one pile is 222 mm tall
    assert low.piles > 1 and low.size[2] <= 120
    s_min = smallest_edge("fdm-pla", [])
    assert 10 < s_min < 20  # scaled to the process minimums (issue 11.3): 12 mm
    # under 60 mm tall, 34 panels need 5 piles: 3x2 cells of 50 mm panels need 206 mm
    bed = Bed(203, 140, 60)
    narrow = choose_fit(34, "fdm-pla", [], bed)
    assert narrow.piles >= 5 and s_min <= narrow.edge < 50 and fits(narrow.size, bed)
    with pytest.raises(InputError, match=r"needs a bed of at least .* or \d+ plates"):
        choose_fit(34, "fdm-pla", [], Bed(50, 50, 50))
    with pytest.raises(InputError, match="at the panel edge you gave"):
        choose_fit(34, "fdm-pla", [], Bed(150, 150, 150), edge=80)


def test_the_smallest_bed_a_refusal_names_fits_and_small_panels_are_chosen():
    """The refusal's bed (rounded up) takes the stack; a bed too low for 50 mm panels gets
    scaled small panels (thinner, so the stack is lower too)."""
    import re

    with pytest.raises(InputError) as exc:
        choose_fit(34, "fdm-pla", [], Bed(50, 50, 50))
    x, y, z = map(int, re.search(r"at least (\d+) x (\d+) x (\d+) mm", str(exc.value)).groups())
    got = choose_fit(34, "fdm-pla", [], Bed(x, y, z))
    assert fits(got.size, Bed(x, y, z))
    low = choose_fit(34, "fdm-pla", [], Bed(100, 100, 40))
    assert low.edge < 25 and fits(low.size, Bed(100, 100, 40))
    assert with_edge("fdm-pla", [], low.edge).thickness < 6.25


def test_build_reports_scale_and_fits_the_printer(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["build", "l-14", "--printer", "prusa-mini", "--out", str(out), "--no-step",
                 "--no-report", "--no-motion"]) == 0
    text = capsys.readouterr().out
    assert "scale: panel 50 mm edge, 6.25 mm thick" in text and "fits" in text
    run = json.loads((out / "run.json").read_text())
    sc = run["scale"]
    assert sc["fits"] is True and sc["bed_mm"] == [180, 180, 180]
    # one plate: the 15 closure clips lie beside the stack (issue 11.1), the check says so
    assert sc["clips"] == 15 and sc["clips_fit_beside"] is True and sc["plates"] == 1
    assert "; 1 plate" in text and "plates          ok" in text
    assert max(sc["stack_size_mm"]) + 0 <= 180 and min(sc["shape_size_mm"]) > 0
    assert run["fit"]["piles"] == run["metrics"]["piles"]


def test_build_without_bed_says_so(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["build", "l-14", "--piles", "2", "--out", str(out), "--no-step",
                 "--no-report", "--no-motion"]) == 0
    assert "bed not given" in capsys.readouterr().out
    assert json.loads((out / "run.json").read_text())["scale"]["fits"] is None


def test_build_refuses_a_bed_too_small_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "run"
    # narrower than one pile even at the smallest panel: no plates of whole piles help
    assert main(["build", "mountain-34", "--bed", "20x20x50", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "needs a bed of at least" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("template,edge", [("fdm-pla", 30), ("fdm-pla", 20), ("sls-nylon", 20),
                                           ("sls-nylon", 15)])
def test_small_panel_refusal_gives_advice_that_is_accepted(template, edge):
    import re

    with pytest.raises(InputError) as exc:
        load_template(template, [f"panel.edge={edge}"])
    msg = str(exc.value)
    assert "hinge.knuckles" not in msg  # 3 knuckles is the least: never advise fewer
    at_least = re.search(r"panels of at least ([0-9.]+) mm \(panel\.edge\)", msg)
    assert at_least, msg
    load_template(template, [f"panel.edge={at_least.group(1)}"])  # the advice holds
    below = float(at_least.group(1)) - 0.2
    with pytest.raises(InputError):  # and it is the least edge that holds
        load_template(template, [f"panel.edge={below:g}"])
    shorter = re.search(r"knuckles of at most ([0-9.]+) mm", msg)
    if shorter:
        load_template(template, [f"panel.edge={edge}", f"hinge.knuckle_length={shorter.group(1)}"])


def test_a_stack_solved_taller_than_predicted_moves_the_choice_on():
    bed = Bed(256, 256, 256)
    first = choose_fit(34, "fdm-pla", [], bed)
    assert first.piles == 1  # 34 levels: 222 mm
    # had the one pile come out 6 levels taller (262 mm), the next try adds them everywhere
    again = choose_fit(34, "fdm-pla", [], bed, exclude={1}, extra_levels=6)
    assert again.piles == 2 and again.levels == 18 + 6 and fits(again.size, bed)


def test_a_refusal_counts_the_plates_of_whole_piles_that_would_print_it():
    """Too big for one plate: the refusal names the fewest plates of whole piles whose blocks
    each fit the bed on their own (printers.plate_split), and the block really fits while a
    block one pile wider or deeper does not."""
    import re

    from fabkit.printers import label_digits, plate_split, stack_size, with_edge

    bed = Bed(180, 180, 180)
    with pytest.raises(InputError) as exc:
        choose_fit(1964, "fdm-pla", [], bed)
    text = str(exc.value)
    m = re.search(r"or (\d+) plates of this bed \((\d+) piles on a (\d+)x(\d+) grid, at most "
                  r"(\d+)x(\d+) whole piles per plate", text)
    assert m, text
    plates, k, gw, gd, w, d = map(int, m.groups())
    tpl = with_edge("fdm-pla", [], smallest_edge("fdm-pla", [], label_digits(1964)), 4)
    split = plate_split(1964, tpl, bed, list(range(1, 65)))
    assert (split.plates, split.piles, split.grid, split.per_plate) == (plates, k, (gw, gd),
                                                                         (w, d))
    assert plates >= 2 and -(-gw // w) * -(-gd // d) == plates and gw * gd >= k
    assert fits(stack_size(tpl, (w, d), split.levels), bed)
    assert not fits(stack_size(tpl, (w + 1, d), split.levels), bed) or w == gw
    assert not fits(stack_size(tpl, (w, d + 1), split.levels), bed) or d == gd
    # one plate of the bed the refusal names instead holds the whole stack
    x, y, z = map(int, re.search(r"at least (\d+) x (\d+) x (\d+) mm", text).groups())
    assert choose_fit(1964, "fdm-pla", [], Bed(x, y, z)).piles >= 1


def test_no_plate_split_when_even_the_shortest_pile_is_too_tall():
    from fabkit.printers import plate_split, with_edge

    tpl = with_edge("fdm-pla", [], 20)
    assert plate_split(400, tpl, Bed(300, 300, 20), list(range(1, 65))) is None
    with pytest.raises(InputError, match="no split into plates of whole piles helps"):
        choose_fit(400, "fdm-pla", [], Bed(300, 300, 20))


def test_the_automatic_fit_keeps_hinges_on_their_half_edges():
    """A centred layout may meet the neighbour pile's hinges (mountain-34 on a 60 mm cube took
    13.5 mm centred panels and failed the stacked check), so the fit stops at the smallest
    half-edge panel and refuses below it."""
    from fabkit.printers import label_digits, with_edge

    half = smallest_edge("fdm-pla", [], label_digits(34), half=True)
    # below it the hinge fits only centred (without labels; with them the numbers' wall from
    # the closure sockets needs 17 mm too: PartBuilder.label_layout)
    assert half > smallest_edge("fdm-pla", [])
    assert half >= smallest_edge("fdm-pla", [], label_digits(34))
    assert not with_edge("fdm-pla", [], half).centred
    assert with_edge("fdm-pla", [], half - 0.5).centred
    with pytest.raises(InputError, match=f"smallest panel \\({half:g} mm\\)"):
        choose_fit(34, "fdm-pla", [], Bed(60, 60, 60))
    got = choose_fit(34, "fdm-pla", [], Bed(90, 90, 90))
    assert got.edge >= half and not with_edge("fdm-pla", [], got.edge).centred


def test_closure_clips_beside_the_stack_count_as_a_plate_when_they_do_not_fit():
    """The clips (closures.3mf) lie beside the stack on the bed: scale_figures measures their
    block, and a bed that takes the stack but not stack and clips together prints 2 plates."""
    import fabkit.pipeline as P
    from fabkit.printers import scale_figures

    b = P.build(P.stack(P.load("l-14"), 2, workers=1), "fdm-pla")
    asm = b.assembly
    assert asm.closures
    fig = scale_figures(asm, None)
    sx, sy, sz = fig["stack_size_mm"]
    bx, by, bz = fig["stack_and_clips_size_mm"]
    assert fig["clips"] == len(asm.closures) and bx > sx and fig["plates"] == 1
    roomy = Bed(bx + 11, by + 11, bz + 1)
    tight = Bed(sx + 11, sy + 11, sz + 1)  # the stack alone, not the clips beside it
    assert fits((sx, sy, sz), tight) and not fits((bx, by, bz), tight)
    one, two = scale_figures(asm, roomy), scale_figures(asm, tight)
    assert (one["clips_fit_beside"], one["plates"]) == (True, 1)
    assert (two["fits"], two["clips_fit_beside"], two["plates"]) == (True, False, 2)
    from fabkit.printers import scale_line

    assert "print them as their own plate; 2 plates" in scale_line(two)


# --- plates (issue 11.1): everything that prints, laid out on the bed, and checked -----------
def _l14_build():
    import fabkit.pipeline as P

    return P.build(P.stack(P.load("l-14"), 2, workers=1), "fdm-pla")


def test_column_packing_stays_in_its_regions_and_matches_the_capacity_formula():
    from fabkit.printers import clip_capacity, free_regions, pack_columns

    stack, room, foot, sp = (133.0, 70.0), (170.0, 170.0), (22.8, 20.35), 5.0
    regions = free_regions(stack, room, sp)
    placed = pack_columns([foot] * 500, regions, sp)
    assert len(placed) == clip_capacity(stack, room, foot, sp) > 15
    for x, y in placed:  # each box inside one region, clear of the stack by the spacing
        assert any(x0 - 1e-9 <= x and x + foot[0] <= x1 + 1e-9 and y0 - 1e-9 <= y
                   and y + foot[1] <= y1 + 1e-9 for x0, y0, x1, y1 in regions)
        assert x >= stack[0] + sp - 1e-9 or y >= stack[1] + sp - 1e-9
    boxes = sorted(placed)
    for i, a in enumerate(boxes):  # and apart from each other
        for b in boxes[i + 1:]:
            assert (abs(a[0] - b[0]) >= foot[0] + sp - 1e-9
                    or abs(a[1] - b[1]) >= foot[1] + sp - 1e-9)
    assert pack_columns([(200.0, 1.0)], regions, sp) == []  # fits nowhere: not placed


def test_the_clip_footprint_holds_every_real_clip():
    import numpy as np

    from fabkit.fabrication.parts import ClipKind, PartBuilder
    from fabkit.printers import clip_footprint

    tpl = load_template("fdm-pla")
    foot = clip_footprint(tpl)
    pb = PartBuilder(tpl)
    sizes = []
    for d in (0, 90, -90):
        for face in ("front", "back"):
            b = np.asarray(pb.part(ClipKind(d, face)).bounding_box())
            sizes.append(b[3:] - b[:3])
            assert all(sizes[-1] <= np.array(foot) + 1e-6)
    assert np.allclose(np.max(sizes, axis=0), foot, atol=1e-6)  # and is no larger


def test_l14_on_prusa_mini_is_one_plate_with_its_clips_beside_the_stack():
    """The issue's case: the 15 clips of l-14 lie in the bed's free room beside the 2-pile
    stack, so prusa-mini prints it as one plate, and the plates check holds."""
    from fabkit.checks.plates import check_plates
    from fabkit.printers import cut_edges, lay_out_plates

    bed = PRINTERS["prusa-mini"].bed()
    clips = cut_edges(load_surface("l-14"))[0]
    assert clips == 15
    fit = choose_fit(14, "fdm-pla", [], bed, exclude={1}, clips=clips)  # k=1: no stacking
    assert (fit.piles, fit.edge, fit.clips_beside) == (2, 50, True)
    assert "its 15 clips beside it" in fit.reason
    b = _l14_build()
    plates = lay_out_plates(b.assembly, bed)
    assert len(plates) == 1 and plates[0].what == "stack and clips"
    res = check_plates(b.assembly, plates)
    assert res.ok and res.measured["bodies"] == 14 + 15 and res.measured["max_excess_mm"] <= 0
    fig = scale_figures(b.assembly, bed, plates)
    assert (fig["plates"], fig["clips_fit_beside"]) == (1, True)
    assert fits(tuple(fig["stack_and_clips_size_mm"]), bed)


def test_the_plates_check_fails_when_a_body_leaves_its_plate():
    """Negative tests: a clip moved off the bed, a bed too small for the stack, a body on no
    plate, and a plate naming a body that is not printed all fail the check."""
    from dataclasses import replace

    from fabkit.checks.plates import check_plates
    from fabkit.printers import lay_out_plates

    b = _l14_build()
    asm = b.assembly
    plates = lay_out_plates(asm, PRINTERS["prusa-mini"].bed())
    assert check_plates(asm, plates).ok
    c = asm.closures[3]
    keep = c.bed.copy()
    c.bed = keep.copy()
    c.bed[0, 3] += 180.0  # off the bed along x
    res = check_plates(asm, plates)
    assert not res.ok and res.status == "failed" and c.name in res.worst[0]
    assert "along x" in res.worst[0]
    c.bed = keep
    small = [replace(plates[0], size=(120.0, 120.0, 180.0))]  # the 133 mm stack leaves it
    assert not check_plates(asm, small).ok
    low = [replace(plates[0], size=(180.0, 180.0, 40.0))]  # the 52 mm stack is too tall
    res = check_plates(asm, low)
    assert not res.ok and "along z" in res.worst[0]
    missing = [replace(plates[0], bodies=plates[0].bodies[:-1])]
    assert "on 0 plates" in " ".join(check_plates(asm, missing).worst)
    extra = [replace(plates[0], bodies=(*plates[0].bodies, "panel-9999"))]
    assert not check_plates(asm, extra).ok


def test_clips_that_do_not_fit_beside_the_stack_take_plates_of_their_own():
    """A bed that holds the stack with no room beside it: the clips fill plates of their own,
    each on its own bed in the files' coordinates, every body on one plate (check holds), and
    the scale figures count them."""
    from fabkit.checks.plates import check_plates
    from fabkit.printers import lay_out_plates, scale_line

    b = _l14_build()
    asm = b.assembly
    sx, sy, sz = scale_figures(asm, None)["stack_size_mm"]
    bed = Bed(sx + 2 * MARGIN_MM + 1, sy + 2 * MARGIN_MM + 1, sz + 1)
    plates = lay_out_plates(asm, bed)
    assert len(plates) >= 2 and plates[0].what == "stack"
    assert all(p.what == "clips" for p in plates[1:])
    assert sum(len(p.bodies) for p in plates[1:]) == len(asm.closures)
    assert check_plates(asm, plates).ok
    fig = scale_figures(asm, bed, plates)
    assert (fig["plates"], fig["clips_fit_beside"]) == (len(plates), False)
    assert f"0 beside the stack, {len(asm.closures)} on {len(plates) - 1} plate" in \
        scale_line(fig)
    # the fit says so too: the clips never make the panels smaller
    fit = choose_fit(14, "fdm-pla", [], bed, piles=2, clips=len(asm.closures))
    assert fit.clips_beside is False and fit.edge == 50
    assert "do not fit beside the stack" in fit.reason


def test_a_bed_build_stops_after_three_pile_counts_the_solver_cannot_stack(monkeypatch):
    """Each unsolved pile count is a whole solve (tower-462 on prusa-mini took 237 s for 8),
    so the build for a bed stops after MAX_UNSOLVED and its one line says what was tried and
    what is left."""
    import fabkit.pipeline as P
    from fabkit.errors import SolverFailed

    calls = []

    def no_stacking(surface, k, **_kw):
        calls.append(k)
        raise SolverFailed(f"m: no exact stacking in {k} piles found: runs left panels "
                           "unplaced; try another --piles, or --inexact (thin panels only)")

    monkeypatch.setattr(P, "stack", no_stacking)
    with pytest.raises(SolverFailed) as exc:
        P.build_for_bed(P.load("mountain-34"), Bed(256, 256, 256))
    assert len(calls) == P.MAX_UNSOLVED == len(set(calls))
    msg = str(exc.value)
    assert f"tried {', '.join(map(str, sorted(calls)))} piles" in msg
    assert "--inexact builds one" in msg and "; try another" not in msg


def test_fabkit_check_of_a_bed_build_checks_its_plates(tmp_path, capsys):
    """fabkit check rebuilds the plates from run.json's bed (the clips where closures.3mf has
    them), and a run.json whose bed is not three sizes is refused in one line."""
    out = tmp_path / "run"
    assert main(["build", "l-14", "--printer", "prusa-mini", "--out", str(out), "--no-step",
                 "--no-report", "--no-motion"]) == 0
    capsys.readouterr()
    assert main(["check", str(out), "--no-motion"]) == 0
    assert "plates          ok" in capsys.readouterr().out
    checks = json.loads((out / "checks.json").read_text())
    assert [c["status"] for c in checks["checks"] if c["name"] == "plates"] == ["ok"]
    import fabkit.pipeline as P

    run = json.loads((out / "run.json").read_text())
    b = P.load_build(out)  # the plates, scale and material the one way the build has them
    assert json.loads(json.dumps(b.scale)) == run["scale"]
    assert json.loads(json.dumps(b.material)) == run["material"]
    run = json.loads((out / "run.json").read_text())
    run["scale"]["bed_mm"] = [180, -1, 180]
    (out / "run.json").write_text(json.dumps(run))
    assert main(["check", str(out), "--no-motion"]) == 2
    err = capsys.readouterr().err
    assert "scale.bed_mm must be three sizes" in err and "Traceback" not in err


# --- clip towers (issue 11.1): clips stand on each other, the gap g apart --------------------
def _towers(asm):
    """{(x, y): [closure indices, bottom up]} of the clips as laid out on the bed."""
    out: dict = {}
    for i, c in enumerate(asm.closures):
        out.setdefault((round(float(c.bed[0, 3]), 6), round(float(c.bed[1, 3]), 6)),
                       []).append(i)
    return {k: sorted(v, key=lambda i: asm.closures[i].bed[2, 3]) for k, v in out.items()}


def test_clips_stand_in_towers_of_one_kind_and_every_check_holds():
    """The clips stand in towers as tall as the stack (prusa-mini, l-14: 5 of 10 mm each in a
    52 mm stack's height: 4 towers for 15 clips of 2 kinds), one kind per tower, each clip the
    template's gap above the one under it; solids, stacked, printable and plates all hold on
    that layout."""
    import numpy as np

    from fabkit.checks.plates import check_plates
    from fabkit.checks.printable import check_printable
    from fabkit.checks.solids import check_solids, check_stacked
    from fabkit.printers import lay_out_plates, tower_size

    asm = _l14_build().assembly
    tpl = asm.template
    plates = lay_out_plates(asm, PRINTERS["prusa-mini"].bed())
    assert len(plates) == 1
    towers = _towers(asm)
    h = float(np.asarray(asm.builder.bounds(asm.closures[0].part))[5]
              - np.asarray(asm.builder.bounds(asm.closures[0].part))[2])
    per = tower_size(scale_figures(asm, None)["stack_size_mm"][2], h, tpl.gap)
    kinds: dict = {}
    for c in asm.closures:
        kinds[repr(c.part)] = kinds.get(repr(c.part), 0) + 1
    assert per == 5 and max(len(t) for t in towers.values()) == per
    assert len(towers) == sum(-(-n // per) for n in kinds.values()) < len(asm.closures) / 3
    for t in towers.values():
        assert len({repr(asm.closures[i].part) for i in t}) == 1
        z = [float(asm.closures[i].bed[2, 3]) for i in t]
        assert np.allclose(np.diff(z), h + tpl.gap)
    for res in (check_solids(asm), check_stacked(asm), check_printable(asm),
                check_plates(asm, plates)):
        assert res.ok, (res.name, res.worst[:3])


def test_a_tampered_tower_fails_its_checks():
    """Negative tests on the towers: a clip lifted 1 mm (more than two empty layers under it)
    is an island (printable fails), one lowered into the gap is too close to the clip under
    it (stacked fails), one lifted past the bed's height leaves its plate (plates fails), and
    a stretched placement is no rigid motion (solids fails)."""
    from fabkit.checks.plates import check_plates
    from fabkit.checks.printable import check_printable
    from fabkit.checks.solids import check_solids, check_stacked
    from fabkit.printers import lay_out_plates

    asm = _l14_build().assembly
    plates = lay_out_plates(asm, PRINTERS["prusa-mini"].bed())
    t = next(v for v in _towers(asm).values() if len(v) >= 3)
    c = asm.closures[t[2]]
    keep = c.bed.copy()
    c.bed = keep.copy()
    c.bed[2, 3] += 1.0
    res = check_printable(asm)
    assert not res.ok and c.name in " ".join(res.worst) and "(closure)" in res.worst[0]
    c.bed = keep.copy()
    c.bed[2, 3] -= 0.2  # 0.1 mm over the clip under it: less than the gap g = 0.3
    res = check_stacked(asm)
    assert not res.ok and c.name in " ".join(res.worst)
    c.bed = keep.copy()
    c.bed[2, 3] += 180.0
    res = check_plates(asm, plates)
    assert not res.ok and c.name in res.worst[0] and "along z" in res.worst[0]
    c.bed = keep.copy()
    c.bed[2, 2] = 1.01
    assert not check_solids(asm).ok
    c.bed = keep
    assert all(f.ok for f in (check_printable(asm), check_stacked(asm),
                              check_plates(asm, plates), check_solids(asm)))


def test_the_fit_never_promises_clips_beside_the_stack_that_the_layout_cannot_lay():
    """choose_fit's prediction (clips_beside: the largest clip kind for every clip, in towers
    as tall as the bed) against lay_out_plates on the built l-14: wherever it says the clips
    lie beside the stack, they do (one plate), on beds from roomy to the stack's own size."""
    from fabkit.printers import ALL_DIHEDRALS, clip_footprint, clips_beside, lay_out_plates

    asm = _l14_build().assembly
    tpl = asm.template
    sx, sy, sz = scale_figures(asm, None)["stack_size_mm"]
    foot = clip_footprint(tpl)
    said = []
    for extra in (0.0, 12.0, 24.0, 30.0, 60.0):
        for height in (sz + 1, 2 * sz, 180.0):
            bed = Bed(sx + 2 * MARGIN_MM + extra, sy + 2 * MARGIN_MM + 1, height)
            ok = clips_beside((sx, sy, sz), bed, len(asm.closures), foot, gap=tpl.gap,
                              kinds=len(ALL_DIHEDRALS))
            said.append(ok)
            if ok:
                assert len(lay_out_plates(asm, bed)) == 1, bed
    assert True in said and False in said


def test_centred_choice_reads_only_fabkit_errors_as_no_stacking(monkeypatch):
    """A restack that finds no stacking (SolverFailed) is no advice; any other exception is a
    bug and propagates instead of being read as "no stacking"."""
    import fabkit.pipeline as P
    import fabkit.stacking.centred as C
    from fabkit.errors import SolverFailed
    from fabkit.printers import centred_choice, edge_overrides

    r = P.stack(P.load("l-14"), 2, workers=1)
    monkeypatch.setattr(C, "centred_clear", lambda st, g=None: None)  # no stacking has room
    over = edge_overrides("sls-nylon", [], 15)
    tpl = load_template("sls-nylon", over)

    def none(k):
        raise SolverFailed(f"no stacking in {k} piles")

    def bug(k):
        raise ValueError("a bug")

    with pytest.raises(InputError, match=r"; use --panel \d"):
        centred_choice(r, tpl, over, none)
    with pytest.raises(ValueError, match="a bug"):
        centred_choice(r, tpl, over, bug)


def test_a_build_on_several_plates_writes_each_plate_as_its_own_files(tmp_path):
    """A bed that holds the stack but not its clips: plate-N.3mf / plate-N.stl per plate, each
    the plate's bodies by name (as run.json's plate_list says) in its own bed's coordinates,
    inside the bed less the margin; together every printed body once. One plate: no plate
    files (stacked.3mf with closures.3mf is that plate)."""
    import numpy as np

    import fabkit.pipeline as P
    from fabkit.export.meshes import read_3mf_bodies

    r = P.stack(P.load("l-14"), 2, workers=1)
    sx, sy, sz = scale_figures(P.build(r, "fdm-pla").assembly, None)["stack_size_mm"]
    bed = Bed(sx + 2 * MARGIN_MM + 1, sy + 2 * MARGIN_MM + 1, sz + 1)
    b = P.build(r, "fdm-pla", bed=bed)
    out = tmp_path / "run"
    b.check(motion=False)
    files = b.export(out, step=False, report=False)
    assert len(b.plates) >= 2
    run = json.loads((out / "run.json").read_text())
    listed = run["scale"]["plate_list"]
    seen = []
    for p, rec in zip(b.plates, listed, strict=True):
        f3, fs = p.files()
        assert rec["files"] == [f3, fs] and f3 in files and fs in files and f3 in run["files"]
        got = read_3mf_bodies(out / f3)
        assert sorted(got) == sorted(p.bodies)
        pts = np.concatenate([v for v, _ in got.values()])
        assert pts.min(axis=0)[:2].min() >= MARGIN_MM - 1e-6 and pts.min(axis=0)[2] >= -1e-6
        assert pts.max(axis=0)[0] <= bed.width - MARGIN_MM + 1e-6
        assert pts.max(axis=0)[1] <= bed.depth - MARGIN_MM + 1e-6
        assert pts.max(axis=0)[2] <= bed.height + 1e-6
        assert (out / fs).stat().st_size == 84 + 50 * sum(len(t) for _, t in got.values())
        seen += list(got)
    assert sorted(seen) == sorted(x.name for x in b.assembly.printed()[0])
    one = P.build(r, "fdm-pla", bed=PRINTERS["prusa-mini"].bed())
    assert len(one.plates) == 1
    one.check(motion=False)
    assert not [f for f in one.export(tmp_path / "one", step=False, report=False)
                if f.startswith("plate-")]


def test_a_slightly_smaller_panel_is_chosen_when_it_prints_everything_as_one_plate():
    """No room beside the 50 mm stack for its clips, but at a smaller edge (within
    ONE_PLATE_SHRINK) stack and clips fit one plate: the fit takes the largest such edge and
    says why; with the edge fixed (--panel) it keeps it and the clips take a plate of their
    own."""
    from fabkit.printers import ONE_PLATE_SHRINK, cut_edges

    sx, sy, sz = stack_size(load_template("fdm-pla"), (2, 1), 8)  # l-14 in 2 piles
    bed = Bed(sx + 2 * MARGIN_MM + 1, sy + 2 * MARGIN_MM + 15, sz + 1)
    clips = cut_edges(load_surface("l-14"))[0]
    at50 = choose_fit(14, "fdm-pla", [], bed, piles=2, edge=50, clips=clips)
    assert (at50.edge, at50.clips_beside) == (50, False)
    got = choose_fit(14, "fdm-pla", [], bed, piles=2, clips=clips)
    assert got.clips_beside is True and ONE_PLATE_SHRINK * 50 <= got.edge < 50
    assert "print as one plate" in got.reason and "at 50 mm the clips would need" in got.reason
    bigger = choose_fit(14, "fdm-pla", [], bed, piles=2, edge=got.edge + 0.5, clips=clips)
    assert bigger.clips_beside is False  # the largest edge that gives one plate


def test_towers_are_never_taller_than_the_bed():
    """A stack taller than the bed (the plates check fails on it) still gets clip towers the
    bed can print: at most the bed's height."""
    from fabkit.printers import body_boxes, lay_out_plates

    asm = _l14_build().assembly
    bed = Bed(400, 400, 25)  # the 52 mm stack is too tall for it
    lay_out_plates(asm, bed)
    boxes = body_boxes(asm, asm.closure_bodies(), [c.bed for c in asm.closures])
    assert boxes[:, 1, 2].max() <= 25 + 1e-6 and boxes[:, 0, 2].min() >= -1e-6
    assert boxes[:, 1, 2].max() > 20  # two clips a tower
