"""csg.pruned: a description without the pieces that miss a box is the same solid inside it."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import strip_stacking
from manifold3d import Manifold

from fabkit.fabrication import csg
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template


@pytest.fixture(scope="module")
def pile():
    return build_assembly(strip_stacking(4, "valley"), load_template("fdm-pla"))


def test_pruned_is_the_same_solid_inside_the_box(pile):
    rng = np.random.default_rng(0)
    pb = pile.builder
    s = pb.s
    checked = 0
    for b in pile.bodies:
        node = pb.describe(b.part)
        full = pb.part(b.part)
        for _ in range(6):
            lo = rng.uniform(-12, s, 3)
            lo[2] = rng.uniform(-4, 6)
            hi = lo + rng.uniform(2, 20, 3)
            box = csg.to_manifold(csg.box(lo, hi))
            cut = csg.pruned(node, lo, hi)
            want = (full ^ box).volume()
            got = 0.0 if cut is None else (csg.to_manifold(cut) ^ box).volume()
            assert got == pytest.approx(want, abs=1e-6), (b.name, lo, hi)
            checked += cut is not None and cut != node
    assert checked  # some boxes did prune pieces away


def test_pruned_keeps_a_piece_that_reaches_into_the_box():
    far = csg.box((0, 0, 0), (1, 1, 1))
    reach = csg.moved(csg.box((0, 0, 0), (10, 1, 1)), np.eye(4))
    u = csg.union(far, reach)
    assert csg.pruned(u, (5, 0, 0), (6, 1, 1)) == reach
    assert csg.pruned(csg.difference(reach, far), (5, 0, 0), (6, 1, 1)) == reach
    assert csg.pruned(far, (5, 0, 0), (6, 1, 1)) is None


def test_a_flat_union_of_boxes_is_the_same_solid_as_the_3d_union():
    """The digits (boxes over one z range) are extruded from the 2D union of their rectangles
    (csg._flat_union): the same volume, box and point set as the boolean union of the boxes."""
    from manifold3d import Manifold, OpType

    digits = csg.seven_segment("2048", 6.0, 0.8, (3.0, 4.0), -1.0, 0.6, mirrored=True)
    flat = csg.to_manifold(digits)
    boxes = Manifold.batch_boolean([csg.to_manifold(b) for b in digits.parts], OpType.Add)
    assert flat.volume() == pytest.approx(boxes.volume(), rel=1e-12)
    np.testing.assert_allclose(flat.bounding_box(), boxes.bounding_box(), atol=1e-9)
    assert (flat - boxes).volume() < 1e-9 and (boxes - flat).volume() < 1e-9
    mixed = csg.union(csg.box((0, 0, 0), (1, 1, 1)), csg.box((0.5, 0, 0), (2, 1, 2)))
    assert csg.to_manifold(mixed).volume() == pytest.approx(1 + 3 - 0.5, rel=1e-12)


def test_quarter_turns_of_a_label_are_exact_and_the_same_solid_turned():
    """csg.quarter_turn turns a rectangle about a point exactly (four turns: itself), and a
    turned number is the unturned one rotated by 90 degrees about that point; a wrong centre
    gives another solid."""
    assert csg.quarter_turn((1.0, 2.0), (4.0, 3.0), 1, (0.0, 0.0)) == ((-3.0, 1.0), (-2.0, 4.0))
    assert csg.quarter_turn((1.0, 2.0), (4.0, 3.0), 4, (5.0, 5.0)) == ((1.0, 2.0), (4.0, 3.0))
    about = (8.5, 8.5)
    flat = csg.to_manifold(csg.seven_segment("4096", 4.0, 0.8, (2.2, 4.5), 0.0, 0.6, True))

    def turned_by(turn: int, centre) -> Manifold:
        c, s = np.cos(np.pi / 2 * turn), np.sin(np.pi / 2 * turn)
        return flat.transform(np.array([[c, -s, 0, centre[0] - c * centre[0] + s * centre[1]],
                                        [s, c, 0, centre[1] - s * centre[0] - c * centre[1]],
                                        [0, 0, 1, 0]]))

    for turn in range(1, 4):
        turned = csg.to_manifold(csg.seven_segment("4096", 4.0, 0.8, (2.2, 4.5), 0.0, 0.6, True,
                                                   turn=turn, about=about))
        rotated = turned_by(turn, about)
        assert (turned ^ rotated).volume() == pytest.approx(turned.volume(), rel=1e-9)
        assert turned.volume() == pytest.approx(flat.volume(), rel=1e-9)
    off = csg.to_manifold(csg.seven_segment("4096", 4.0, 0.8, (2.2, 4.5), 0.0, 0.6, True,
                                            turn=1, about=(8.5, 9.0)))
    assert (off ^ turned_by(1, about)).volume() < 0.99 * off.volume()
