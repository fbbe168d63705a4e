"""report.html in headless Chromium: it loads from file:// with no console errors, draws the
fold viewer, and the slider (and the #t= URL hash) fold it through unfold_frames' states.

Chromium runs with ``--dump-dom`` (the page writes its state into data attributes of <html>:
data-status, data-errors, data-t, data-last-call, data-probe with the panel centres) and
``--screenshot``; a fresh profile each time, network features off. Skipped only when no
chromium binary is found (``.ci/install-browser.sh`` installs Debian's).
"""

from __future__ import annotations

import html
import json
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from fabkit.exchange.stacking_json import read_stacking
from fabkit.report import write_report
from fabkit.report.viewer import panel_centres

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM = next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-unsafe-swiftshader", "--hide-scrollbars", "--window-size=1280,900",
         "--virtual-time-budget=5000"]

pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="no chromium binary on PATH (run .ci/install-browser.sh as root)")


def _chromium(args: list[str]) -> str:
    with tempfile.TemporaryDirectory(prefix="fabkit-chromium-") as profile:
        proc = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=90)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


class _HtmlAttrs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.attrs: dict[str, str] = {}

    def handle_starttag(self, tag, attrs):
        if tag == "html" and not self.attrs:
            self.attrs = {k: v or "" for k, v in attrs}


def page_state(url: str) -> dict[str, str]:
    """The data attributes of <html> after the page ran (chromium --dump-dom)."""
    parser = _HtmlAttrs()
    parser.feed(_chromium(["--dump-dom", url]))
    return parser.attrs


def screenshot(url: str, path: Path) -> np.ndarray:
    _chromium([f"--screenshot={path}", url])
    return imread(path)[..., :3]


@pytest.fixture(scope="module")
def report(build_run, tmp_path_factory):
    """report.html of a real ``fabkit build`` folder (conftest), regenerated in a copy."""
    folder = shutil.copytree(build_run, tmp_path_factory.mktemp("browser") / "run")
    return read_stacking(folder / "stacking.json"), write_report(folder)


def _assert_clean(state: dict[str, str]) -> None:
    assert json.loads(state.get("data-errors", '["no data-errors"]')) == []
    assert state.get("data-status") == "ready", state.get("data-status")


def test_page_loads_without_errors_and_folds_like_unfold_frames(report):
    two, page = report
    state = page_state(page.as_uri() + "#t=0.5&probe")
    _assert_clean(state)
    assert state["data-t"] == "0.5000" and state["data-last-call"] == "hash"
    probe = np.array(json.loads(state["data-probe"]))
    assert np.allclose(probe, panel_centres(two, 0.5), atol=1e-3)


def test_slider_input_handler_sets_the_fold(report):
    two, page = report
    state = page_state(page.as_uri() + "#input=0.7&probe")
    _assert_clean(state)
    assert state["data-last-call"] == "input" and state["data-t"] == "0.7000"
    probe = np.array(json.loads(state["data-probe"]))
    assert np.allclose(probe, panel_centres(two, 0.7), atol=1e-3)
    assert not np.allclose(probe, panel_centres(two, 0.5), atol=1e-2)


def test_canvas_drawn_and_slider_changes_picture(report, tmp_path):
    _, page = report
    x, y, w, h = json.loads(page_state(page.as_uri() + "#t=0")["data-canvas-rect"])
    assert w > 300 and h > 300
    shots = [screenshot(page.as_uri() + f"#t={t}", tmp_path / f"t{t}.png") for t in (0, 1)]
    regions = [s[y + 2:y + h - 2, x + 2:x + w - 2] for s in shots]
    for r in regions:
        colours = np.unique((r.reshape(-1, 3) * 255).round().astype(np.uint8), axis=0)
        assert len(colours) > 20  # panels drawn, not a blank canvas
    changed = np.abs(regions[0] - regions[1]).max(axis=2) > 0.05
    assert changed.mean() > 0.01


def test_broken_page_is_reported(report, tmp_path):
    """Negative test: a page whose data cannot be parsed shows up in data-errors."""
    _, page = report
    text = page.read_text()
    broken = tmp_path / "broken.html"
    broken.write_text(text.replace('<script type="application/json" id="fabkit-data">{',
                                   '<script type="application/json" id="fabkit-data">{oops'))
    state = page_state(broken.as_uri())
    assert json.loads(state["data-errors"]) != []
    assert state.get("data-status") != "ready"
    # and the blank-canvas check would catch it: the canvas area is one colour
    shot = screenshot(broken.as_uri(), tmp_path / "broken.png")
    region = shot[260:700, 80:1180]
    assert len(np.unique((region.reshape(-1, 3) * 255).round(), axis=0)) <= 2


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """A run folder with an unfolding plan (unfold.json) of a 3-panel accordion, its root
    printed upside down: the plan keeps panel 1 fixed and runs hinge 0 child -> parent
    against the stacking's tree (as the README build's plan does)."""
    from dataclasses import replace

    from helpers import strip_stacking

    from fabkit.exchange.stacking_json import write_stacking
    from fabkit.exchange.unfold_json import write_unfold
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template
    from fabkit.motion import plan_unfolding
    from fabkit.stacking.metrics import compute_metrics

    st = strip_stacking(3, "valley", root_facing=-1)
    st = replace(st, metrics=compute_metrics(st))
    plan = plan_unfolding(build_assembly(st, load_template("fdm-pla")))
    assert plan.root != f"panel-{st.root:04d}"
    # a strip is no built-in model, so its folder is written with the real writers
    folder = tmp_path_factory.mktemp("planned")
    write_stacking(st, folder / "stacking.json")
    write_unfold(plan, folder / "unfold.json")
    return st, plan, write_report(folder)


def test_viewer_plays_the_plan_step_by_step(planned):
    from fabkit.report.viewer import plan_centres

    st, plan, page = planned
    assert len(plan.steps) >= 2
    for k, step in enumerate(plan.steps, start=1):
        state = page_state(page.as_uri() + f"#step={k}&probe")
        _assert_clean(state)
        assert state["data-step"] == str(k)
        probe = np.array(json.loads(state["data-probe"]))
        assert np.allclose(probe, plan_centres(st, plan, step.end), atol=1e-3)
    # halfway through the page's time is not the straight unfolding's halfway state
    state = page_state(page.as_uri() + "#t=0.5&probe")
    probe = np.array(json.loads(state["data-probe"]))
    assert not np.allclose(probe, panel_centres(st, 0.5), atol=1e-2)


def test_step_text_and_guide_pictures_are_shown(planned):
    _, plan, page = planned
    dom = _chromium(["--dump-dom", page.as_uri() + "#step=1"])
    parser = _HtmlAttrs()
    parser.feed(dom)
    assert parser.attrs.get("data-guide") == str(len(plan.steps))
    assert f"Step 1 of {len(plan.steps)}: {plan.steps[0].text}" in dom
    import re

    pics = len(re.findall(r'<img class="guide-pic" data-step="\d+"', dom))
    drawn = len(re.findall(r'<img class="guide-pic" data-step="\d+"[^>]*src="data:image/png;'
                           r'base64,[A-Za-z0-9+/]{200}', dom))
    assert pics == len(plan.steps) and drawn == pics
    for s in plan.steps:
        assert s.text in dom


def test_page_without_a_plan_says_so(report):
    _, page = report
    text = page.read_text()
    # the guide says why there is no plan (the build ran with --no-motion: run.json's note)
    run = json.loads((page.parent / "run.json").read_text())
    why = (run.get("motion") or {}).get("note") or "no unfold.json"
    assert html.escape(why) in text and '<img class="guide-pic" data-step="1"' not in text
    state = page_state(page.as_uri() + "#t=0.5")
    _assert_clean(state)
    assert "data-guide" not in state
