"""Pictures and report.html of a run folder (fabkit.report, ``fabkit report``)."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
import trimesh
from matplotlib.image import imread

from fabkit.cli import main
from fabkit.errors import InputError
from fabkit.exchange.stacking_json import read_stacking
from fabkit.graph import dual_graph
from fabkit.kinematics import axis_rotations, hinge_axes, poses_of, stacked_frame, unfold_frames
from fabkit.report import render_pictures, render_solids, viewer_data, write_report
from fabkit.report.html import read_checks
from fabkit.report.pictures import palette, pile_index
from fabkit.report.viewer import DISPLAY, panel_centres


@pytest.fixture()
def stackings(mountain_stackings):
    """(one-pile, two-pile) mountain-34 stackings of the real ``fabkit stack`` (conftest)."""
    return mountain_stackings


def _orange_pixels(path) -> int:
    img = imread(path)[..., :3]
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(((r > 0.55) & (g > 0.3) & (g < 0.65) & (b < 0.3)).sum())


def test_pictures_written_and_piles_coloured(stackings, tmp_path):
    one, two = stackings
    p1 = render_pictures(one, tmp_path / "one")
    p2 = render_pictures(two, tmp_path / "two")
    assert [p.name for p in p2] == ["model.png", "stacked.png", "tree.png"]
    for p in p1 + p2:
        img = imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 300
        assert len(np.unique(img.reshape(-1, img.shape[2])[::7], axis=0)) > 50  # not blank
    # pile 2 is orange: present with two piles, absent with one pile
    assert _orange_pixels(tmp_path / "two" / "model.png") > 2000
    assert _orange_pixels(tmp_path / "two" / "stacked.png") > 2000
    assert _orange_pixels(tmp_path / "one" / "model.png") < 50
    # an explicit pile_of recolours: everything one pile
    render_pictures(two, tmp_path / "same", pile_of=np.zeros(two.n, dtype=int))
    assert _orange_pixels(tmp_path / "same" / "model.png") < 50


def test_pictures_are_deterministic(stackings, tmp_path):
    a = render_pictures(stackings[1], tmp_path / "a")
    b = render_pictures(stackings[1], tmp_path / "b")
    for x, y in zip(a, b, strict=True):
        assert x.read_bytes() == y.read_bytes()


def test_pile_index_follows_pile_heights(stackings):
    two = stackings[1]
    piles, cells = pile_index(two)
    assert np.bincount(piles).tolist() == two.metrics["pile_heights"]
    assert cells.tolist() == sorted(cells.tolist())
    assert len({tuple(c) for c in palette(40).round(3)}) == 40


def _big_stacking():
    from fabkit.stacking.hamiltonian import hamiltonian_stacking
    from fabkit.surface import surface_from_voxels

    vox = [(x, y, z) for x in range(22) for y in range(22) for z in range(7)]
    vox += [(x, y, 7) for x in range(5, 16) for y in range(5, 16)]
    return hamiltonian_stacking(surface_from_voxels(np.array(vox), "block"), time_limit=30)


def test_pictures_at_2000_panels(tmp_path):
    """The three pictures of a ~1600-panel stacking are drawn (their speed is
    bench/component_bench.py's)."""
    from fabkit.report.pictures import render_model, render_stacked, render_tree

    st = _big_stacking()
    assert st.n > 1600
    for fn in (render_model, render_stacked, render_tree):
        fn(st, tmp_path / f"{fn.__name__}.png")
        assert len(np.unique(imread(tmp_path / f"{fn.__name__}.png").reshape(-1, 4)[::7],
                             axis=0)) > 20, fn.__name__


def test_render_solids(tmp_path):
    boxes = [trimesh.creation.box(extents=(1, 1, 0.1)).apply_translation((0, 0, 0.2 * i))
             for i in range(5)]
    folded = [trimesh.creation.box(extents=(1, 0.1, 1)).apply_translation((i, 0, 0))
              for i in range(5)]
    paths = render_solids(boxes, folded, tmp_path, name="five")
    assert [p.name for p in paths] == ["solids-stacked.png", "solids-folded.png"]
    for p in paths:
        assert len(np.unique(imread(p).reshape(-1, 4)[::5], axis=0)) > 20
    assert render_solids([], folded, tmp_path / "f") == [tmp_path / "f" / "solids-folded.png"]
    # many triangles: drawn as bounding boxes, still quick
    spheres = [trimesh.creation.icosphere(subdivisions=4).apply_translation((2 * i, 0, 0))
               for i in range(30)]
    (png,) = render_solids(spheres, [], tmp_path / "s")
    assert len(np.unique(imread(png).reshape(-1, 4)[::5], axis=0)) > 20


def _compose(data: dict, t: float) -> np.ndarray:
    """The viewer's per-frame composition, in numpy, from the embedded data only."""
    frames = np.array(data["frames"], dtype=float).reshape(-1, 4, 4)
    out = frames.copy()
    inv = np.linalg.inv(frames)
    by_parent: dict[int, list[dict]] = {}
    for h in data["hinges"]:
        by_parent.setdefault(h["parent"], []).append(h)
    order = [data["root"]]
    for p in order:
        for h in by_parent.get(p, []):
            rot = axis_rotations(np.array(h["point"]), np.array(h["direction"]),
                                 np.array(t * (h["folded"] - h["stacked"])))
            out[h["child"]] = out[p] @ inv[p] @ rot @ frames[h["child"]]
            order.append(h["child"])
    return out


def test_viewer_data_reproduces_unfold_frames(stackings):
    two = stackings[1]
    data = json.loads(json.dumps(viewer_data(two)))
    graph = dual_graph(two.surface)
    poses = poses_of(two.stacked)
    frames = np.stack([stacked_frame(p, DISPLAY) for p in poses])
    axes = hinge_axes(graph, poses, [(h.parent, h.child, h.fold) for h in two.hinges], DISPLAY)
    for t in (0.0, 0.3, 1.0):
        assert np.allclose(_compose(data, t), unfold_frames(frames, axes, two.root, t), atol=1e-5)
    # the 3D state at t = 1 has every panel at its model position up to one rigid motion
    c1 = panel_centres(two, 1.0)
    model = two.surface.centers() * DISPLAY.cell
    d = np.linalg.norm(c1[:, None] - c1[None], axis=2)
    dm = np.linalg.norm(model[:, None] - model[None], axis=2)
    # thick panels meet at corners with their offset hinges: distances agree to a few
    # offsets; the stacked state (t = 0) is far from the model
    slack = 2 * (DISPLAY.offset + DISPLAY.gap + DISPLAY.thickness)
    assert np.abs(d - dm).max() < slack
    c0 = panel_centres(two, 0.0)
    assert np.abs(np.linalg.norm(c0[:, None] - c0[None], axis=2) - dm).max() > 5 * slack
    up = np.array(data["upright"]).reshape(3, 3)
    assert np.allclose(up @ up.T, np.eye(3), atol=1e-6) and np.isclose(np.linalg.det(up), 1)


def test_viewer_data_negative_wrong_angle_breaks_composition(stackings):
    two = stackings[1]
    data = json.loads(json.dumps(viewer_data(two)))
    good = _compose(data, 1.0)
    data["hinges"][5]["folded"] += 0.5
    assert not np.allclose(_compose(data, 1.0), good, atol=1e-3)


def test_write_report_build_folder(build_run, tmp_path):
    """report.html of a real ``fabkit build`` folder shows what the build wrote."""
    folder = shutil.copytree(build_run, tmp_path / "run")
    two = read_stacking(folder / "stacking.json")
    page = write_report(folder)
    text = page.read_text()
    assert page.name == "report.html"
    for name in ("model.png", "stacked.png", "tree.png"):
        assert (folder / name).is_file() and f'src="{name}"' in text
    # figures of merit against the Hamiltonian baseline
    merit = text[text.index('id="merit"'):text.index('id="piles"')]
    assert "Hamiltonian one pile" in merit and "<code>vr</code>" in merit
    assert "better" in merit  # two piles of 7 beat one pile of 14 on max_height
    # every check that checks.json holds, every file linked
    checks = text[text.index('id="checks"'):text.index('id="template"')]
    data = json.loads((folder / "checks.json").read_text())
    status = {c["name"]: c["status"] for c in data["checks"]}
    assert len(status) >= 5 and all(f">{name}<" in checks for name in status), status
    count = {w: list(status.values()).count(w) for w in ("ok", "finding", "failed")}
    assert (f"{len(status)} checks: {count['ok']} ok, {count['finding']} finding"
            f"{'s' * (count['finding'] != 1)}, {count['failed']} failed") in checks
    # the template as the build used it (template.json), not a "no template" hint
    template = json.loads((folder / "template.json").read_text())
    assert "No template" not in text
    assert f"thickness = {json.dumps(template['panel']['thickness'])}" in text
    for f in folder.iterdir():  # every file but fabkit's hidden run-folder marker is linked
        assert f.name.startswith(".") or f'href="{f.name}"' in text, f.name
    # offline: three.js inlined, nothing fetched from the network
    assert '"three":"data:text/javascript;base64,' in text
    assert not re.search(r'(src|href)="(https?:)?//', text)
    data = text[text.index('id="fabkit-data">') + 17:]
    data = json.loads(data[:data.index("</script>")])
    assert len(data["frames"]) == two.n and len(data["hinges"]) == two.n - 1
    # same folder -> same bytes
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    write_report(folder)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_report_shows_a_failed_check_of_the_build(build_run, tmp_path):
    """The same real build folder with its first check marked failed in checks.json (the
    layout checks/run.py writes): the report must say failed for it and count it."""
    folder = shutil.copytree(build_run, tmp_path / "failed")
    data = json.loads((folder / "checks.json").read_text())
    name = data["checks"][0]["name"]
    data["checks"][0]["status"] = "failed"
    (folder / "checks.json").write_text(json.dumps(data))
    text = write_report(folder, pictures=False).read_text()
    checks = text[text.index('id="checks"'):text.index('id="template"')]
    row = checks[checks.rindex("<tr>", 0, checks.index(f">{name}<")):]
    assert '<span class="fail">failed</span>' in row[:row.index("</tr>")]
    assert " 0 failed" not in checks and " 1 failed" in checks


def test_write_report_tolerates_missing_optional_files(stack_runs, tmp_path):
    folder = shutil.copytree(stack_runs[2], tmp_path / "bare")
    (folder / "run.json").unlink()
    text = write_report(folder).read_text()
    assert "No checks.json" in text and "No template.json" in text
    assert "No baseline" in text
    (folder / "run.json").write_text("{ not json")  # a damaged record is refused, one line
    with pytest.raises(InputError, match="run.json: not JSON"):
        write_report(folder, pictures=False)


def test_write_report_draws_solids_from_stl(build_run, tmp_path):
    folder = shutil.copytree(build_run, tmp_path / "stl")
    for name in ("solids-stacked.png", "solids-folded.png"):
        (folder / name).unlink(missing_ok=True)
    text = write_report(folder).read_text()
    for name in ("solids-stacked.png", "solids-folded.png"):
        assert (folder / name).is_file() and f'src="{name}"' in text
    # without folded.stl only the stacked solids are drawn
    (folder / "folded.stl").unlink()
    (folder / "solids-folded.png").unlink()
    text = write_report(folder).read_text()
    assert 'src="solids-stacked.png"' in text and not (folder / "solids-folded.png").exists()


def test_write_report_without_stacking(tmp_path):
    with pytest.raises(InputError, match="no stacking.json"):
        write_report(tmp_path)


def test_read_checks_takes_only_the_checks_run_layout():
    good = {"format": "fabkit.checks/1", "checks": [
        {"name": "a", "status": "ok", "measured": {"n": 1}, "worst": []},
        {"name": "b", "status": "finding", "measured": {}, "worst": ["x"]}]}
    assert read_checks(good) == [{"name": "a", "status": "ok", "detail": "n=1"},
                                 {"name": "b", "status": "finding", "detail": "; x"}]
    assert isinstance(read_checks({"checks": [{"name": "x", "passed": True}]}), str)
    bad = {"format": "fabkit.checks/1", "checks": [{"name": "a", "ok": True, "fails": True}]}
    assert "no status" in read_checks(bad)


def test_cli_report(stack_runs, tmp_path, capsys):
    folder = shutil.copytree(stack_runs[2], tmp_path / "cli")
    assert main(["report", str(folder), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["report"].endswith("report.html") and "model.png" in out["pictures"]
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "no such folder" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty")]) == 2
    assert "no stacking.json" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["report", "--help"])
    assert "fabkit report out/m34" in capsys.readouterr().out


def test_file_list_sizes_do_not_depend_on_the_seconds(tmp_path):
    """run.json / checks.json carry the run's seconds, so their sizes may differ between two
    identical runs: the page lists them without a size; any other file keeps its size."""
    from fabkit.report.html import _files

    for name, text in (("run.json", '{"seconds": 1.5}'), ("stacking.json", "{}")):
        (tmp_path / name).write_text(text)
    before = _files(tmp_path, ["report.html"])
    (tmp_path / "run.json").write_text('{"seconds": 1.523456789' + " " * 200 + "}")
    assert _files(tmp_path, ["report.html"]) == before
    (tmp_path / "stacking.json").write_text("{" + " " * 2000 + "}")
    assert _files(tmp_path, ["report.html"]) != before


@pytest.fixture(scope="module")
def rerooted(tmp_path_factory):
    """(stacking, plan, folder) of a 3-panel accordion printed with its root (panel 0) upside
    down: the unfolding keeps panel 1 fixed (fabkit.motion.upright), so its hinge to panel 0
    runs child -> parent against the stacking's tree (the README build's case, cheaply).
    The folder is written with the real writers."""
    from helpers import strip_stacking

    from fabkit.exchange.stacking_json import write_stacking
    from fabkit.exchange.unfold_json import write_unfold
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template
    from fabkit.motion import plan_unfolding

    st = strip_stacking(3, "valley", root_facing=-1)
    plan = plan_unfolding(build_assembly(st, load_template("fdm-pla")))
    folder = tmp_path_factory.mktemp("rerooted")
    write_stacking(st, folder / "stacking.json")
    write_unfold(plan, folder / "unfold.json")
    return st, plan, folder


def _guide_steps(text: str) -> int:
    return len(re.findall(r'<img class="guide-pic" data-step="\d+"', text))


def test_report_plays_a_plan_rooted_elsewhere(rerooted, tmp_path):
    from helpers import plan_view_errors

    st, plan, folder = rerooted
    reversed_ = {(h.parent, h.child) for h in plan.hinges} - {
        (f"panel-{h.parent:04d}", f"panel-{h.child:04d}") for h in st.hinges}
    assert plan.root != f"panel-{st.root:04d}" and reversed_  # what this test is about
    d = shutil.copytree(folder, tmp_path / "run")
    text = write_report(d, pictures=False, own_plan=True).read_text()
    assert _guide_steps(text) == len(plan.steps) >= 2
    assert "no unfold.json" not in text and "plan-error" not in text.split("</style>")[1]
    data = json.loads(re.search(r'id="fabkit-data"[^>]*>(.*?)</script>', text, re.S).group(1))
    assert len(data["plan"]["columns"]) == len(st.hinges)
    assert data["plan"]["root"] == 1 != data["root"]
    # the plan's shape is turned upright otherwise than the straight unfolding's (its root
    # was printed upside down): the page must use the plan's ("upright" below measures it)
    assert not np.allclose(data["plan"]["upright"], data["upright"], atol=0.1)
    err = plan_view_errors(st, plan)
    assert max(err.values()) < 1e-6, err  # every figure of plan_view_errors


def _flip_axis(plan, k: int):
    """The same motion with hinge k's axis written the other way: its two points swapped
    and its angles negated (R(-d, -q) = R(d, q), unfold-format.md)."""
    from dataclasses import replace

    hinges = list(plan.hinges)
    hinges[k] = replace(hinges[k], axis=(hinges[k].axis[1], hinges[k].axis[0]))
    frames = np.array(plan.frames, dtype=float)
    frames[:, k] *= -1
    return replace(plan, hinges=hinges, frames=frames)


def test_plan_with_axes_written_the_other_way_plays_the_same(rerooted):
    from helpers import plan_view_errors

    from fabkit.report.viewer import plan_centres

    st, plan, _ = rerooted
    flipped = plan
    for k in range(len(plan.hinges)):
        flipped = _flip_axis(flipped, k)
    err = plan_view_errors(st, flipped)
    assert max(err.values()) < 1e-6, err  # every figure of plan_view_errors
    mid = int(np.argmin(np.abs(np.abs(plan.frames[:, 0]) - 90)))  # hinge 0 half open
    assert 45 < abs(plan.frames[mid, 0]) < 135
    assert np.allclose(plan_centres(st, flipped, mid), plan_centres(st, plan, mid), atol=1e-9)
    # negative: angles negated without the axis flipped is another motion; the measure sees it
    wrong = _flip_axis(plan, 0)
    wrong = type(plan)(wrong.root, wrong.bodies, list(plan.hinges), wrong.steps, wrong.frames)
    bad = plan_view_errors(st, wrong)
    assert not np.allclose(plan_centres(st, wrong, mid), plan_centres(st, plan, mid), atol=1e-3)
    # a plan that ends off the shape is caught by "last" (the first frame still stacked)
    short = type(plan)(plan.root, plan.bodies, list(plan.hinges), plan.steps,
                       np.array(plan.frames) * 0.5)
    assert plan_view_errors(st, short)["last"] > 0.1 and bad["first"] < 1e-9


def _tamper_hinge_parent(d):
    d["hinges"][0]["parent"], d["hinges"][0]["child"] = "panel-0002", "panel-0000"
    return "hinges[0] hinge-0000-0001: no hinge of stacking.json joins panel-0002 and panel-0000"


def _tamper_not_a_panel(d):
    d["hinges"][1]["child"] = "panel-0099"
    return "'panel-0099' is no panel of stacking.json"


def _tamper_twice(d):
    d["hinges"][1] = dict(d["hinges"][0], name="hinge-copy")
    return "hinge-copy: the hinge of"


def _tamper_axis(d):
    (x0, y0, z0), _ = d["hinges"][0]["axis"]
    d["hinges"][0]["axis"][1] = [x0, y0, z0 + 10.0]
    return "its axis does not run along the edge"


def _tamper_missing(d):
    del d["hinges"][1]
    d["frames"] = [row[:1] for row in d["frames"]]
    return "1 hinges, stacking.json's tree has 2"


def _tamper_unreadable(d):
    d["frames"][3] = d["frames"][3][:1]
    return "frames[3]: must hold one angle per hinge"


@pytest.mark.parametrize("tamper", [_tamper_hinge_parent, _tamper_not_a_panel, _tamper_twice,
                                    _tamper_axis, _tamper_missing, _tamper_unreadable])
def test_a_plan_that_does_not_fit_is_named_in_the_page(rerooted, tmp_path, tamper):
    import html

    st, plan, folder = rerooted
    d = shutil.copytree(folder, tmp_path / "run")
    data = json.loads((d / "unfold.json").read_text())
    why = tamper(data)
    (d / "unfold.json").write_text(json.dumps(data))
    text = write_report(d, pictures=False).read_text()
    body = text.split("</style>")[1]
    assert 'id="plan-error"' in body and "unfold.json is here but cannot be played" in body
    assert html.escape(why) in body, why
    assert "no unfold.json" not in body and _guide_steps(text) == 0
    assert '"plan":' not in body  # the viewer plays the straight unfolding
    # the build's own report of a plan it wrote: a bug, never a quiet page
    with pytest.raises(RuntimeError, match="cannot be played"):
        write_report(d, pictures=False, own_plan=True)


def test_cli_report_names_an_unplayable_plan_on_the_terminal(rerooted, tmp_path, capsys):
    """`fabkit report` on a folder whose unfold.json is not of its stacking: the page is
    written (exit 0) and one warning line on stderr names the file and why; a playable plan
    gives no warning (the negative case)."""
    _st, _plan, folder = rerooted
    good = shutil.copytree(folder, tmp_path / "good")
    assert main(["report", str(good), "--no-pictures", "--json"]) == 0
    cap = capsys.readouterr()
    assert "warning" not in cap.err and json.loads(cap.out)["plan_error"] is None
    bad = shutil.copytree(folder, tmp_path / "bad")
    data = json.loads((bad / "unfold.json").read_text())
    why = _tamper_missing(data)
    (bad / "unfold.json").write_text(json.dumps(data))
    assert main(["report", str(bad), "--no-pictures"]) == 0
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fabkit: warning: ")
    assert str(bad / "unfold.json") in lines[0] and why in lines[0]
    assert "cannot be played" in (bad / "report.html").read_text()
    assert "wrote" in cap.out
