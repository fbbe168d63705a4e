"""Plates of whole piles (issue 11.1): a stack that fits no single plate of the bed is cut
into plates of whole piles (printers.choose_split, plate_groups), each plate its own print
job (plate-N.3mf / .stl), the tree hinges between two plates printed as closure clips (plate
joints); the checks cover every plate (stacked, printable and plates as printed, folded and
shape over the whole joined shape), and each rule has a negative test."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.printers import (
    MAX_PLATES,
    PRINTERS,
    Bed,
    choose_fit,
    choose_split,
    fits,
    plate_groups,
    plate_joints,
    snake_room,
    stack_size,
    with_edge,
)
from fabkit.surface.models import model

SMALL_BED = "50x50x50"
"""A bed that holds no stack of l-14 on one plate (26 mm panels: one pile per plate)."""


@pytest.fixture(scope="module")
def split_build():
    """l-14 built for a 50 mm cube: 2 piles, one per plate, every check run (no plan)."""
    from fabkit.pipeline import build_model
    from fabkit.printers import parse_bed

    b = build_model(model("l-14"), bed=parse_bed(SMALL_BED))
    b.check(motion=False)
    return b


def test_a_bed_too_small_for_one_plate_splits_into_plates_of_whole_piles():
    """choose_fit refuses l-14 on a 50 mm cube; choose_split cuts it into plates whose
    blocks of piles each fit the bed, at the largest panel edge with that few plates."""
    bed = Bed(50, 50, 50)
    with pytest.raises(InputError, match="does not fit"):
        choose_fit(14, "fdm-pla", [], bed)
    fit = choose_split(14, "fdm-pla", [], bed)
    assert fit is not None and fit.plates == 2 and fit.block == (1, 1)
    tpl = with_edge("fdm-pla", [], fit.edge)
    assert fits(stack_size(tpl, fit.block, fit.levels), bed)
    bigger = with_edge("fdm-pla", [], fit.edge + 0.5)  # the largest such edge
    assert not fits(stack_size(bigger, fit.block, fit.levels), bed)
    assert "2 plates" in fit.reason and "plate joints" in fit.reason
    # nothing splits a bed lower than two levels, or narrower than one pile
    assert choose_split(14, "fdm-pla", [], Bed(50, 50, 5)) is None
    assert choose_split(14, "fdm-pla", [], Bed(20, 20, 50)) is None
    # a template without closures cannot join plates
    assert choose_split(14, "fdm-pla", ["hinge.closures=false"], bed) is None


def test_table_1964_splits_with_room_for_the_snake():
    """table-1964 on prusa-mk4 (refused on one plate at any panel): 2 plates, the grid the
    blocks' union (at least 1.5 cells per pile for the domino snake's walk), each block's
    stack fitting the bed."""
    s = model("table-1964")
    bed = PRINTERS["prusa-mk4"].bed()
    room = snake_room(s)
    with pytest.raises(InputError):
        choose_fit(s.n_faces, "fdm-pla", [], bed, room=room)
    fit = choose_split(s.n_faces, "fdm-pla", [], bed, room=room)
    assert fit is not None and 2 <= fit.plates <= MAX_PLATES
    assert fit.grid[0] * fit.grid[1] >= room * fit.piles
    assert fit.grid[0] % fit.block[0] == 0 and fit.grid[1] % fit.block[1] == 0
    assert fit.plates == (fit.grid[0] // fit.block[0]) * (fit.grid[1] // fit.block[1])
    assert fits(stack_size(with_edge("fdm-pla", [], fit.edge), fit.block, fit.levels), bed)


def test_plate_groups_cut_whole_piles_into_blocks(split_build):
    st = split_build.stacking
    one = plate_groups(st, (8, 8))
    assert set(one.tolist()) == {0} and not plate_joints(st, (8, 8))
    at = plate_groups(st, (1, 1))
    cells = st.cells()
    assert len(set(at.tolist())) == len({tuple(c) for c in cells.tolist()})
    # whole piles: every panel of one cell on one plate; plate 1 holds pile 1
    for c in {tuple(c) for c in cells.tolist()}:
        assert len({int(a) for a, cc in zip(at, cells.tolist(), strict=True)
                    if tuple(cc) == c}) == 1
    from fabkit.piles import pile_index

    assert at[int(np.flatnonzero(pile_index(st)[0] == 0)[0])] == 0
    joints = plate_joints(st, (1, 1))
    crossing = {(min(h.parent, h.child), max(h.parent, h.child)) for h in st.hinges
                if at[h.parent] != at[h.child]}
    assert joints == crossing and joints


def test_split_build_prints_joints_as_clips_and_every_check_holds(split_build):
    b = split_build
    asm = b.assembly
    assert b.block == (1, 1) and asm.joints
    assert not (asm.joints & asm.joined)
    joint_clips = [c for c in asm.closures if c.joint]
    assert {(c.a, c.b) for c in joint_clips} == set(asm.joints)
    assert len(asm.printed_hinges()) == len(asm.axes) - len(asm.joints)
    assert b.scale["stack_plates"] == 2 and b.scale["plate_piles"] == [1, 1]
    assert b.scale["plate_joints"] == len(asm.joints) and b.scale["fits"] is True
    stacks = [p for p in b.plates if p.piles]
    assert len(stacks) == 2 and all(fits(p.stack, Bed(50, 50, 50)) for p in stacks)
    status = {c.name: c.status for c in b.checks.results}
    assert all(v == "ok" for v in status.values()), status
    got = {c.name: c for c in b.checks.results}
    assert got["plates"].measured["hinges_across_plates"] == 0
    assert got["hinge clearance"].measured["hinges"] == len(asm.printed_hinges())


def test_the_checks_fail_on_a_tampered_split(split_build):
    """Negative tests: the same plates with the joints printed as hinges (a hinge across two
    plates), a plate's piles moved back onto another plate (they overlap: stacked fails;
    they leave their plate: plates fails), and joints that are no tree hinges."""
    from fabkit.checks.plates import check_plates
    from fabkit.checks.solids import check_stacked
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.printers import body_boxes, lay_out_plates

    b = split_build
    bed = Bed(50, 50, 50)
    whole = build_assembly(b.stacking, b.template)  # no joints: every tree hinge printed
    plates = lay_out_plates(whole, bed, block=b.block)
    res = check_plates(whole, plates)
    assert not res.ok and res.measured["hinges_across_plates"] == len(b.assembly.joints)
    assert "joined by a printed hinge" in " ".join(res.worst)

    asm = b.assembly
    keep = asm.plate_moves.copy()
    try:
        asm.plate_moves = np.repeat(np.eye(4)[None], len(asm.bodies), axis=0)  # as stacked
        res = check_plates(asm, b.plates)
        assert not res.ok and "leaves plate 2" in " ".join(res.worst)
        two = [i for i, p in enumerate(asm.piles.tolist()) if p != asm.piles[0]]
        one = [i for i in range(len(asm.bodies)) if i not in two]
        boxes = body_boxes(asm, asm.bodies, asm.transforms())
        asm.plate_moves = keep.copy()  # plate 2's pile moved onto plate 1's: they overlap
        asm.plate_moves[two, :2, 3] = boxes[one, 0, :2].min(axis=0) - boxes[two, 0, :2].min(
            axis=0)
        assert not check_stacked(asm).ok
    finally:
        asm.plate_moves = keep
    assert check_stacked(asm).ok and check_plates(asm, b.plates).ok
    with pytest.raises(ValueError, match="tree hinges"):
        build_assembly(b.stacking, b.template, joints=frozenset({(0, 0)}))


def test_cli_split_build_writes_plate_files_and_rechecks(tmp_path, capsys):
    """`fabkit build l-14 --bed 50x50x50`: exit 0 on plates of whole piles; every plate its
    own plate-N.3mf / .stl (in its own bed's coordinates); run.json names them and the piles
    each holds; the BOM lists the joints as clips; `fabkit check` rebuilds the same split."""
    out = tmp_path / "run"
    assert main(["build", "l-14", "--bed", SMALL_BED, "--no-motion", "--no-step",
                 "--no-report", "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "on 2 plates of whole piles" in text and "plate joints" in text
    run = json.loads((out / "run.json").read_text())
    sc = run["scale"]
    assert sc["stack_plates"] == 2 and sc["plate_piles"] == [1, 1] and sc["fits"] is True
    assert run["fit"]["plate_piles"] == "1x1"
    stacks = [p for p in sc["plate_list"] if p.get("piles")]
    assert [p["piles"] for p in stacks] == [[1], [2]]
    for p in sc["plate_list"]:
        for f in p["files"]:
            assert (out / f).is_file() and f in run["files"]
    import trimesh

    for p in stacks:  # each plate file stands on its own bed, inside its margin
        m = trimesh.load(out / f"plate-{p['plate']}.stl")
        lo, hi = m.bounds
        assert lo[0] >= 5 - 1e-6 and lo[1] >= 5 - 1e-6 and abs(lo[2]) < 1e-6
        assert hi[0] <= 45 + 1e-6 and hi[1] <= 45 + 1e-6 and hi[2] <= 50
    rows = list(csv.DictReader((out / "bom.csv").open()))
    joints = [r for r in rows if "(plate joint)" in r["hinges"]]
    assert len(joints) == sc["plate_joints"] >= 1
    checks = json.loads((out / "checks.json").read_text())["checks"]
    assert all(c["status"] == "ok" for c in checks)
    assert main(["check", str(out), "--no-motion", "--quiet"]) == 0
    bad = json.loads((out / "run.json").read_text())
    bad["scale"]["plate_piles"] = [0, 1]
    (out / "run.json").write_text(json.dumps(bad))
    assert main(["check", str(out), "--no-motion", "--quiet"]) == 2
    assert "scale.plate_piles" in capsys.readouterr().err
