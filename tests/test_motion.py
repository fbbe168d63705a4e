"""Motion planning (fabkit.motion), unfold.json (exchange.unfold_json) and its replay check
(checks.replay): a plan that holds replays clean; a plan with a jump, one through a panel,
one that ends off the shape and a file missing a body fail."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from helpers import strip_stacking

from fabkit.checks.replay import read_folder, replay, replay_folder
from fabkit.errors import InputError
from fabkit.exchange.unfold_json import dumps_unfold, plan_from_dict, read_unfold, write_unfold
from fabkit.export.run import export_all
from fabkit.fabrication.assembly import build_assembly
from fabkit.fabrication.template import load_template
from fabkit.motion import MotionBlocked, plan_unfolding
from fabkit.motion.planner import Scene
from fabkit.motion.tree import HingeTree


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A 3-panel accordion (one pile, two 180-degree folds): assembly, plan, build folder."""
    asm = build_assembly(strip_stacking(3, "valley"), load_template("fdm-pla"))
    plan = plan_unfolding(asm)
    d = tmp_path_factory.mktemp("accordion")
    export_all(asm, d, step=False)
    write_unfold(plan, d / "unfold.json")
    return asm, plan, d


def _edit(src, tmp_path, change):
    d = tmp_path / "edited"
    shutil.copytree(src, d)
    data = json.loads((d / "unfold.json").read_text())
    change(data)
    (d / "unfold.json").write_text(json.dumps(data))
    return d


def test_tree_kinematics_is_the_assemblys_unfolding(built):
    asm, _, _ = built
    scene = Scene(asm)
    m = scene.tree.motions(scene.final)
    assert np.allclose(m @ asm.frames, asm.panel_frames(1.0), atol=1e-9)


def test_plan_goes_from_the_stack_to_the_shape_in_small_steps(built):
    asm, plan, _ = built
    assert np.all(plan.frames[0] == 0)
    final = [90 * round(math.degrees(a.folded_angle - a.stacked_angle) / 90) for a in asm.axes]
    assert np.allclose(plan.frames[-1], final)
    # steps cover the frames in order, each one hinge turning
    assert plan.steps[0].start == 1 and plan.steps[-1].end == plan.n_frames - 1
    for a, b in zip(plan.steps, plan.steps[1:], strict=False):
        assert b.start == a.end + 1
    assert all("hinge-" in s.text and "degrees" in s.text for s in plan.steps)
    names = {b.name for b in asm.bodies}
    assert {n for n, _ in plan.bodies} == names


def test_file_round_trip_is_byte_stable(built, tmp_path):
    _, plan, d = built
    text = (d / "unfold.json").read_text()
    again = read_unfold(d / "unfold.json")
    assert dumps_unfold(again) == text
    assert json.loads(text)["format"] == "fabkit.unfold/1"


def test_good_plan_replays_clean(built):
    _, _, d = built
    r = replay_folder(d)
    assert r.ok, r.line()
    assert r.measured["max_step_mm"] <= 2.0
    assert r.measured["end_max_mm"] <= 0.05


def test_plan_with_a_jump_fails(built, tmp_path):
    _, _, d = built

    def jump(data):
        data["frames"] = data["frames"][:2] + data["frames"][-1:]
        data["steps"] = [{"text": "all at once", "frames": [1, 2]}]
    r = replay_folder(_edit(d, tmp_path, jump))
    assert not r.ok and r.measured["frames_over_step"] >= 1
    assert any("moves" in w for w in r.worst)


def _wrong_way(data):
    """First turn hinge 0 the wrong way, into its parent, and back (20 colliding frames)."""
    n = len(data["hinges"])
    out = [[-1.0 * k if j == 0 else 0.0 for j in range(n)] for k in range(1, 21)]
    back = out[::-1][1:] + [[0.0] * n]
    data["frames"] = data["frames"][:1] + out + back + data["frames"][1:]
    for s in data["steps"]:
        s["frames"] = [s["frames"][0] + 40, s["frames"][1] + 40]


def test_plan_through_a_panel_fails(built, tmp_path):
    _, _, d = built
    r = replay_folder(_edit(d, tmp_path, _wrong_way))
    assert not r.ok and r.measured["colliding_frames"] >= 1, r.line()
    assert r.measured["frames_over_step"] == 0 and r.measured["end_max_mm"] <= 0.05
    assert any("overlap" in w for w in r.worst)


def test_replay_in_parts_finds_what_one_part_finds(built, tmp_path, monkeypatch):
    """A long plan's frames are replayed in parts (forked processes): the same verdict, the
    same colliding frames and pairs as in one part, and the same figures whether the parts
    run in forked processes or in this one."""
    import fabkit.checks.replay as rp

    _, _, d = built
    bad = _edit(d, tmp_path, _wrong_way)
    f = read_folder(bad)
    monkeypatch.setattr(rp, "PART_FRAMES", 10**9)
    one = replay(f)
    monkeypatch.setattr(rp, "PART_FRAMES", 1)
    monkeypatch.setattr(rp, "REPLAY_PARTS", 3)
    assert len(rp._parts(f.plan.n_frames)) == 3
    forked = replay(f)
    monkeypatch.setattr(rp, "_workers", lambda _parts: 1)
    here = replay(f)
    assert not one.ok and one.measured["colliding_frames"] >= 1
    assert forked.measured == here.measured and forked.worst == here.worst
    for k in ("colliding_frames", "max_overlap_mm3", "pairs_tested", "max_step_mm",
              "frames_over_step", "end_max_mm"):
        assert forked.measured[k] == one.measured[k], k
    assert forked.ok == one.ok and forked.worst == one.worst


def test_plan_that_ends_off_the_shape_fails(built, tmp_path):
    _, _, d = built

    def stop_early(data):
        data["frames"] = data["frames"][:-10]
        data["steps"][-1]["frames"][1] = len(data["frames"]) - 1
    r = replay_folder(_edit(d, tmp_path, stop_early))
    assert not r.ok and r.measured["end_max_mm"] > 0.05
    assert any("from folded.3mf" in w for w in r.worst)


def test_file_missing_a_body_fails(built, tmp_path):
    _, _, d = built
    r = replay_folder(_edit(d, tmp_path, lambda data: data["bodies"].pop(1)))
    assert not r.ok and r.measured["complete"] is False
    assert any("is not in unfold.json" in w for w in r.worst)


def test_hinges_that_are_not_a_tree_fail(built, tmp_path):
    _, _, d = built

    def loop(data):
        data["hinges"][1]["child"] = data["root"]
    r = replay_folder(_edit(d, tmp_path, loop))
    assert not r.ok and any("tree" in w for w in r.worst)


@pytest.mark.parametrize("change, field", [
    (lambda d: d.update(format="fabkit.unfold/2"), "format"),
    (lambda d: d["frames"][1].pop(), "frames[1]"),
    (lambda d: d["hinges"][0].update(axis=[[0, 0, 0], [0, 0, 0]]), "hinges[0].axis"),
    (lambda d: d["steps"][0].update(frames=[0, 10 ** 6]), "steps[0].frames"),
    (lambda d: d["bodies"][0].pop("carrier"), "bodies[0].carrier"),
])
def test_reader_names_the_bad_field(built, change, field):
    _, _, d = built
    data = json.loads((d / "unfold.json").read_text())
    change(data)
    with pytest.raises(InputError, match=field.replace("[", r"\[").replace("]", r"\]")):
        plan_from_dict(data, "unfold.json")


def test_replay_reads_one_named_object_per_body_too(built, tmp_path):
    """The older 3MF form (a named object per body, placed by components) replays the same."""
    from fabkit.export.meshes import MeshCache

    asm, plan, d = built
    f = read_folder(d)
    cache = MeshCache(lambda k: asm.builder.pin() if k == "pin" else asm.builder.panel(k))
    tr = asm.transforms()
    ns = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
    objs, items = [], []
    for i, (b, m) in enumerate(zip(asm.bodies, tr, strict=True)):
        v, t = cache.get(b.part)
        vx = "".join(f'<vertex x="{x!r}" y="{y!r}" z="{z!r}"/>' for x, y, z in v.tolist())
        tx = "".join(f'<triangle v1="{a}" v2="{b_}" v3="{c}"/>' for a, b_, c in t.tolist())
        objs.append(f'<object id="{2 * i + 1}" type="model"><mesh><vertices>{vx}</vertices>'
                    f'<triangles>{tx}</triangles></mesh></object>')
        r = m[:3, :3]
        tt = " ".join(repr(float(x)) for x in [*r[:, 0], *r[:, 1], *r[:, 2], *m[:3, 3]])
        objs.append(f'<object id="{2 * i + 2}" type="model" name="{b.name}"><components>'
                    f'<component objectid="{2 * i + 1}" transform="{tt}"/></components></object>')
        items.append(f'<item objectid="{2 * i + 2}"/>')
    import zipfile
    path = tmp_path / "stacked.3mf"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("3D/3dmodel.model", f'<model unit="millimeter" xmlns="{ns}"><resources>'
                   f'{"".join(objs)}</resources><build>{"".join(items)}</build></model>')
    from fabkit.checks.replay import read_3mf_bodies
    other = read_3mf_bodies(path)
    assert set(other) == set(f.stacked)
    for n, b in f.stacked.items():
        assert np.allclose(other[n].vertices, b.vertices, atol=1e-3)
    f.stacked = other
    assert replay(f).ok


def test_blocked_plan_names_the_hinge_and_the_pair(built):
    """A panel bolted onto the stack (a body that is not part of any hinge's motion) blocks
    every turn; the planner says which hinge and which bodies."""
    asm, _, _ = built
    tree = HingeTree.build(1, 0, [], [], np.zeros((0, 3)), np.zeros((0, 3)))
    assert tree.motions(np.zeros(0)).shape == (1, 4, 4)
    st = strip_stacking(3, "valley")
    asm2 = build_assembly(st, load_template("fdm-pla"))
    # put a copy of panel 2 on top of panel 1's level, riding on the root: it is in the way
    from dataclasses import replace
    top = asm2.bodies[2]
    lift = np.eye(4)
    lift[2, 3] = asm2.template.pitch
    blocker = replace(top, name="panel-0009", panel=0, local=np.linalg.inv(asm2.frames[0])
                      @ asm2.frames[2] @ lift)
    asm2.bodies.append(blocker)
    with pytest.raises(MotionBlocked) as e:
        plan_unfolding(asm2, budget=20_000)
    lines = [b.line() for b in e.value.blockers]
    assert lines and all("blocked at" in x for x in lines)
    assert any("panel-0009" in x for x in lines)


def test_build_without_a_plan_names_the_blocking_hinges(built):
    """Too small a work budget: the unfold result fails and says which hinges stay closed."""
    from fabkit.unfolding import plan_for_build

    asm, _, _ = built
    plan, res, record = plan_for_build(asm, budget=30)
    assert plan is None and not res.ok and res.fails
    assert record["planned"] is False and record["blocked"]
    assert any(("blocked at" in w or "work budget" in w) and "hinge-" in w for w in res.worst)


def _blocked_accordion():
    """The accordion with a copy of panel 2 bolted on above panel 1, riding on the root: in
    the way of every turn (no plan)."""
    from dataclasses import replace

    asm2 = build_assembly(strip_stacking(3, "valley"), load_template("fdm-pla"))
    lift = np.eye(4)
    lift[2, 3] = asm2.template.pitch
    asm2.bodies.append(replace(asm2.bodies[2], name="panel-0009", panel=0,
                               local=np.linalg.inv(asm2.frames[0]) @ asm2.frames[2] @ lift))
    return asm2


def test_a_blocked_stacking_falls_back_to_the_next_that_plans(built, monkeypatch):
    """Issue 10.4: the first stacking has no plan; the next-best ones are tried in rank order
    (one that does not fold cleanly is skipped, not counted) and the first that plans wins;
    when none does, the first's blocking hinges are named and the tries are listed."""
    import fabkit.unfolding as uf

    asm, _, _ = built
    monkeypatch.setattr(uf, "ALTERNATIVE_BUDGET", 20_000)
    blocked = _blocked_accordion()
    made = []

    def alts(*found):
        for rank, a in found:
            yield rank, (lambda a=a, rank=rank: made.append(rank) or a)

    plan, res, record, rank, got = uf.plan_with_alternatives(
        blocked, alts((2, None), (3, asm)), budget=20_000)
    assert plan is not None and res.ok and rank == 3 and got is asm and made == [2, 3]
    assert record["first_blocked"] and record["alternatives_tried"] == [
        {"stacking_rank": 3, "planned": True, "blocked": 0}]
    plan, res, record, rank, got = uf.plan_with_alternatives(
        blocked, alts((2, _blocked_accordion())), budget=20_000)
    assert plan is None and not res.ok and rank is None and got is blocked
    assert any("panel-0009" in w for w in res.worst)
    assert "do not plan either (ranks 2)" in res.worst[-1]
    assert record["alternatives_tried"][0]["planned"] is False


def test_the_planning_step_keeps_to_its_total_work(built):
    """A blocked first stacking that leaves less than MIN_ALTERNATIVE of the total: no
    next-best stacking is made or planned, and the refusal names the blocking hinges, the
    work spent and the forecast (negative); with that much left, the next one is planned."""
    import fabkit.unfolding as uf

    asm, _, _ = built
    made = []

    def alts():
        yield 2, (lambda: made.append(2) or asm)

    _, _, first = uf.plan_for_build(_blocked_accordion(), budget=20_000)
    spent = first["spent"]
    assert 0 < spent <= 20_000 and first["forecast"]["turning"] == 2
    plan, res, record, rank, got = uf.plan_with_alternatives(
        _blocked_accordion(), alts(), budget=20_000, total=spent + uf.MIN_ALTERNATIVE - 1)
    assert plan is None and rank is None and made == []
    assert record["alternatives_tried"] == [] and record["spent_all"] == spent
    assert any("panel-0009" in w for w in res.worst)
    assert res.worst[-1].startswith("forecast (motion.plannability): swing load")
    # with room for one more, the same call plans the next stacking
    plan, res, record, rank, got = uf.plan_with_alternatives(
        _blocked_accordion(), alts(), budget=20_000, total=spent + uf.MIN_ALTERNATIVE)
    assert plan is not None and rank == 2 and made == [2]
    assert record["spent_all"] <= spent + uf.MIN_ALTERNATIVE


def test_a_stacking_forecast_unlikely_gets_the_reduced_budget(monkeypatch):
    """A forecast swing load from UNLIKELY_LOAD on (here every load, the threshold set to 0):
    the search has UNLIKELY_BUDGET and the refusal says so; the planning step's total is
    UNLIKELY_WORK."""
    import fabkit.unfolding as uf

    monkeypatch.setattr(uf, "UNLIKELY_LOAD", 0.0)
    monkeypatch.setattr(uf, "UNLIKELY_BUDGET", 5_000)
    plan, res, record = uf.plan_for_build(_blocked_accordion(), budget=20_000)
    assert plan is None and res.measured["budget"] == 5_000 and record["spent"] <= 5_000
    assert "reduced budget" in res.worst[-1]
    assert record["orders"] and all(o.startswith("top first") for o in record["orders"])
    monkeypatch.setattr(uf, "UNLIKELY_LOAD", 1e9)
    plan, res, record = uf.plan_for_build(_blocked_accordion(), budget=20_000)
    assert res.measured["budget"] == 20_000 and "reduced" not in res.worst[-1]
    assert record["orders"][0] == "root first"  # the likely ones: root first, then top first


def test_large_models_skip_the_planner_with_a_note(built, monkeypatch):
    import fabkit.unfolding as bs

    asm, _, _ = built
    monkeypatch.setattr(bs, "PLAN_MAX_PANELS", 2)
    plan, res, record = bs.plan_for_build(asm)
    assert plan is None and not res.ok and not res.fails  # a finding, not a failure
    assert "above the planner's limit" in record["note"]


@pytest.mark.slow
def test_cli_build_writes_a_plan_that_check_replays(tmp_path, capsys):
    from fabkit.cli import main

    out = tmp_path / "run"
    # the README build: exact, and it has an unfolding plan (l-14's exact ones do not yet)
    assert main(["build", "mountain-34", "--piles", "2", "--out", str(out), "--no-step",
                 "--quiet", "--no-report"]) == 0
    run = json.loads((out / "run.json").read_text())
    assert run["motion"]["planned"] and run["motion"]["steps"] >= 1
    assert main(["check", str(out), "--quiet"]) == 0
    data = json.loads((out / "checks.json").read_text())
    unfold = next(c for c in data["checks"] if c["name"] == "unfold")
    assert unfold["status"] == "ok" and unfold["measured"]["max_step_mm"] <= 2.0
    # a tampered plan (one frame dropped mid-move) fails the check: exit 1
    d = json.loads((out / "unfold.json").read_text())
    del d["frames"][5]
    for s in d["steps"]:
        s["frames"] = [max(0, s["frames"][0] - (s["frames"][0] > 5)), s["frames"][1] - 1]
    (out / "unfold.json").write_text(json.dumps(d))
    assert main(["check", str(out), "--quiet"]) == 1
    (out / "unfold.json").unlink()
    assert main(["check", str(out), "--quiet"]) == 1


def _narrow_scene(built):
    """The accordion's bodies as a Narrow of the planner, and its hinge-0 bodies."""
    asm, _, _ = built
    scene = Scene(asm)
    return scene, scene.narrow


def test_narrow_proofs_agree_with_the_boolean(built):
    """Every shortcut of the narrow phase (the hinge-pair cylinder bound, FCL's disjointness
    proof) answers as the manifold3d boolean does, at placements near and through each other:
    above the limit exactly when the boolean is, and then with the boolean's volume."""
    from fabkit.motion.collide import Narrow

    scene, narrow = _narrow_scene(built)
    exact = Narrow(scene.bodies, scene.t0, use_fcl=False)  # the boolean alone
    rng = np.random.default_rng(3)
    m, w = scene.world(np.zeros(len(scene.final)))
    n_b = len(w)
    checked = over = over_joined = 0
    for h in range(len(scene.final)):
        for ang in np.radians([0.0, 3.0, -4.0, 30.0, -60.0, 90.0, 150.0, 180.0, -120.0]):
            q = np.zeros(len(scene.final))
            q[h] = ang
            _, wq = scene.world(q)
            for a in range(n_b):
                for b in range(a + 1, n_b):
                    if scene.carrier[a] == scene.carrier[b]:
                        continue
                    tb = wq[b].copy()
                    joined = narrow.joint(a, b) is not None  # moves only about its hinge
                    if not joined and rng.random() < 0.3:  # some pairs pushed into each other
                        tb[:3, 3] += rng.normal(0, 2.0, 3)
                    v = narrow.overlap(a, b, wq[a], tb, 1.0)
                    want = exact.volume(a, b, wq[a], tb)
                    checked += 1
                    if want > 1.0:
                        over += 1
                        over_joined += joined
                        assert v == pytest.approx(want), (h, ang, a, b)
                    else:
                        assert v <= 1.0, (h, ang, a, b, v, want)
    assert checked > 50 and over > over_joined > 0  # both paths met real overlaps
    # the hinge-pair cylinder bound certifies pairs whose near body is a small part around the
    # joint; since each pin is one body with its inner panel (fab, issue 9.5) hinged pairs are
    # panel pairs, which it rarely certifies: only FCL's proofs must have been used; the
    # turns of a joined pair near one proved apart (FCL distance / reach) answered unasked
    assert narrow.fcl_tests > 0 and narrow.interval_hits > 0


def _sweep_joined(scene, narrow, exact) -> tuple[int, int, int]:
    """Turn each hinge of ``scene`` alone through every degree from -180 to 180, in order,
    and compare the narrow phase's answer on the hinge's two bodies with the boolean's:
    (disagreements, angles over the limit, angles answered by a turn interval)."""
    bad = over = 0
    for h in range(len(scene.final)):
        pair = [i for i in range(len(scene.carrier))
                if scene.carrier[i] in (scene.tree.parent[h], scene.tree.child[h])]
        a, b = pair[0], pair[1]
        for deg in range(-180, 181):
            q = np.zeros(len(scene.final))
            q[h] = math.radians(deg)
            _, w = scene.world(q)
            want = exact.volume(a, b, w[a], w[b]) > 1.0
            over += want
            bad += (narrow.overlap(a, b, w[a], w[b], 1.0) > 1.0) != want
    return bad, over, narrow.interval_hits


def test_turn_intervals_of_a_hinge_pair_agree_with_the_boolean(built, monkeypatch):
    """The turn intervals a hinge pair is proved apart on (FCL distances to the pieces of
    the second body near and far from the axis, each over its own radius) answer every
    degree of a full turn as the boolean does; with the pieces' radii understated 100
    times (intervals too wide) they do not (negative)."""
    from fabkit.motion import collide
    from fabkit.motion.collide import Narrow

    scene, _ = _narrow_scene(built)
    exact = Narrow(scene.bodies, scene.t0, use_fcl=False)
    bad, over, hits = _sweep_joined(scene, Scene(built[0]).narrow, exact)
    assert bad == 0 and over > 0 and hits > 100
    shells = collide.Narrow._shells
    monkeypatch.setattr(collide.Narrow, "_shells", lambda self, *a: [
        (obj, r / 100) for obj, r in shells(self, *a)])
    bad, over, _ = _sweep_joined(scene, Scene(built[0]).narrow, exact)
    assert bad > 0


def test_narrow_finds_a_body_wholly_inside_another(built):
    """No surfaces meet when one body sits inside the other: the FCL path must not call that
    disjoint (the probe vertex test sends it to the boolean)."""
    from manifold3d import Manifold

    from fabkit.motion.collide import BodySet, Narrow, local_boxes

    parts = {"big": Manifold.cube([40, 40, 40], True), "small": Manifold.cube([4, 4, 4], True)}
    keys = ["big", "small"]
    bodies = BodySet(keys, parts.__getitem__, local_boxes(keys, parts.__getitem__))
    narrow = Narrow(bodies)
    eye = np.eye(4)
    assert narrow.overlap(0, 1, eye, eye, 1.0) == pytest.approx(64.0)
    far = eye.copy()
    far[:3, 3] = [30.0, 0.0, 0.0]
    assert narrow.overlap(0, 1, eye, far, 1.0) == 0.0 and narrow.booleans == 1


def test_narrow_remembers_a_placement_it_tested():
    """A placement of a pair tested before is answered from memory (touch_hits, counted in
    the planner's work as the FCL test it stands for), the same answer: apart stays apart,
    nested stays nested; a placement moved by 1e-6 mm is tested again."""
    from manifold3d import Manifold

    from fabkit.motion.collide import BodySet, Narrow, local_boxes

    parts = {"big": Manifold.cube([40, 40, 40], True), "small": Manifold.cube([4, 4, 4], True)}
    keys = ["big", "small"]
    bodies = BodySet(keys, parts.__getitem__, local_boxes(keys, parts.__getitem__))
    narrow = Narrow(bodies)
    eye, far = np.eye(4), np.eye(4)
    far[:3, 3] = [30.0, 0.0, 0.0]
    assert narrow.overlap(0, 1, eye, far, 1.0) == 0.0
    tests, work = narrow.fcl_tests, narrow.work
    moved = np.eye(4)
    moved[:3, 3] = 5.0  # the same placement of the pair, both bodies moved
    far2 = moved @ far
    assert narrow.overlap(0, 1, moved, far2, 1.0) == 0.0
    assert narrow.touch_hits == 1 and narrow.fcl_tests == tests and narrow.work == work + 1
    assert narrow.overlap(0, 1, eye, eye, 1.0) == pytest.approx(64.0)
    assert narrow.overlap(0, 1, moved, moved, 1.0) == pytest.approx(64.0)
    assert narrow.touch_hits == 2
    near = far.copy()
    near[0, 3] += 1e-6
    narrow.overlap(0, 1, eye, near, 1.0)
    assert narrow.touch_hits == 2 and narrow.fcl_tests == tests + 2


def test_a_blocked_move_is_not_tested_again_until_its_pair_moves():
    """The planner's memo of blocked moves (Scene.sweep): the same move with the colliding
    pair where it was is answered without a test, with the same collision; once the hinge's
    parent has turned against the obstacle's carrier the move is tested again."""
    from fabkit.motion.planner import _Search

    asm = _blocked_accordion()
    scene = Scene(asm)
    s = _Search(np.zeros(len(scene.final)))
    h = next(h for h in range(len(scene.final)) if int(scene.tree.parent[h]) != scene.tree.root)
    q = np.zeros(len(scene.final))
    first = scene.sweep(q, h, float(scene.final[h]), False, s)
    assert first[1] is not None and scene.skipped == 0
    work = s.work
    again = scene.sweep(q, h, float(scene.final[h]), False, s)
    assert scene.skipped == 1 and s.work == work and again[0] == first[0]
    assert (again[1].a, again[1].b, again[1].frame) == (first[1].a, first[1].b, first[1].frame)
    # the parent panel turned a little (about its own hinge): the pair moved, test again
    g = int(scene.parent_hinge[int(scene.tree.parent[h])])
    q2 = q.copy()
    q2[g] = math.copysign(math.radians(5.0), scene.final[g])
    scene.sweep(q2, h, float(scene.final[h]), False, s)
    assert scene.skipped == 1 and s.work > work


def test_the_planner_tries_root_first_then_top_first():
    """Two hinge orders: root first (restarted with its blocking hinges first), then the
    piles peeled from the top (restarted the same way), in one work budget."""
    with pytest.raises(MotionBlocked) as e:
        plan_unfolding(_blocked_accordion(), budget=20_000)
    names = [t["order"] for t in e.value.partial.stats["tried"]]
    bases = [n.split(",")[0] for n in names]
    assert names[0] == "root first" and "top first" in bases
    assert bases == sorted(bases)  # every root-first try before the top-first ones



def test_swept_pairs_keep_every_pair_that_meets_at_some_angle():
    """collide.swept_pairs (the planner's per-move broad phase): spheres turning about the z
    axis against fixed ones; every pair whose spheres meet at one of 360 angles is kept, and
    candidate_triples restricted to the kept pairs returns the same triples as without."""
    from manifold3d import Manifold

    from fabkit.kinematics import axis_rotations
    from fabkit.motion.collide import BodySet, candidate_triples, local_boxes, swept_pairs

    rng = np.random.default_rng(3)
    keys = ["a"] * 12 + ["b"] * 30
    part = {"a": Manifold.cube([4, 2, 1], True), "b": Manifold.cube([3, 3, 3], True)}
    bodies = BodySet(keys, part.__getitem__, local_boxes(keys, part.__getitem__))
    w = np.tile(np.eye(4), (len(keys), 1, 1))
    w[:, :3, 3] = rng.uniform(-12, 12, (len(keys), 3))
    mov, sta = np.arange(12), np.arange(12, 42)
    c = w[:, :3, 3]
    rad = bodies.radius
    qa, qb = swept_pairs(c[mov, 2], np.hypot(c[mov, 0], c[mov, 1]), c[sta, 2],
                         np.hypot(c[sta, 0], c[sta, 1]), rad[mov][:, None] + rad[sta][None])
    kept = set(zip(qa.tolist(), qb.tolist(), strict=True))
    assert 0 < len(kept) < len(mov) * len(sta)
    rots = axis_rotations(np.zeros(3), np.array([0.0, 0.0, 1.0]),
                          np.radians(np.arange(360.0)))
    wm = rots[:, None] @ w[mov][None]
    cm = wm[..., :3, 3]
    d = np.linalg.norm(cm[:, :, None] - c[sta][None, None], axis=-1)
    meets = (d <= (rad[mov][:, None] + rad[sta][None])[None]).any(axis=0)
    ia, ib = np.nonzero(meets)
    assert set(zip(ia.tolist(), ib.tolist(), strict=True)) <= kept
    full = candidate_triples(bodies, wm, mov, w[sta][None], sta)
    cut = candidate_triples(bodies, wm, mov, w[sta][None], sta, pairs=(qa, qb))
    assert len(full[0]) > 0
    assert all(np.array_equal(x, y) for x, y in zip(full, cut, strict=True))



def test_two_hinges_turned_together_open_the_accordion_in_small_free_steps(built):
    """Scene.sweep_together: the accordion's two hinges opening at once (the way an
    accordion opens) is free, every frame within the 2 mm step in the output's tree, and a
    plan made of that one step replays clean; the same move with one hinge turned the wrong
    way (through its pile neighbour) collides."""
    from fabkit.checks.replay import folder_from_assembly
    from fabkit.motion.planner import STEP_MM, _commit_rows, _Search, _to_plan

    asm, _, _ = built
    scene = Scene(asm)
    s = _Search(np.zeros(len(scene.final)))
    s.rows.append(s.q.copy())
    rows, hit = scene.sweep_together(s.q, scene.final.copy(), s)
    assert hit is None and np.array_equal(rows[-1], scene.final)
    frames = np.vstack([s.q[None], rows])
    w = scene.out_tree.motions_many(frames)[:, scene.carrier] @ scene.t0
    c = np.einsum("nbij,bkj->nbki", w[..., :3, :3], scene.corners) + w[:, :, None, :3, 3]
    assert np.linalg.norm(np.diff(c, axis=0), axis=-1).max() <= STEP_MM
    _commit_rows(s, rows)
    plan = _to_plan(scene, s)
    assert len(plan.steps) == 1 and plan.steps[0].text.count("hinge-") == 2
    r = replay(folder_from_assembly(asm, plan))
    assert r.ok, r.line()
    wrong = scene.final.copy()
    wrong[0] = -wrong[0]
    _, hit = scene.sweep_together(np.zeros(len(scene.final)), wrong, _Search(s.q * 0))
    assert hit is not None and hit.volume > 1.0


@pytest.mark.parametrize("stall, calls", [(3, 3), (10**6, 40)])
def test_repairs_stop_when_they_open_nothing(monkeypatch, stall, calls):
    """planner.STALL_REPAIRS: repairs that open no hinge beyond the most ever open (here a
    stand-in that commits nothing and reports a repair each time, on the accordion blocked
    by a bolted panel) stop after STALL_REPAIRS of them, so the moves of two hinges at once
    get the budget; without the rule they go on to MAX_REPAIRS per hinge (20 x 2 here)."""
    import fabkit.motion.planner as pl

    scene = Scene(_blocked_accordion())
    seen = []

    def no_progress(scene, s, h, hit):
        seen.append(h)
        return h

    monkeypatch.setattr(pl, "_repair", no_progress)
    monkeypatch.setattr(pl, "MAX_REPAIRS", 20)
    monkeypatch.setattr(pl, "STALL_REPAIRS", stall)
    s, info = pl._search(scene, list(scene.tree.order), 50_000, lambda k: None)
    assert len(seen) == calls and info["repairs"] == calls and info["pending"]
    assert info["stale_max"] == calls
