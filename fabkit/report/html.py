"""``report.html`` of a run folder: one offline page with a fold viewer.

The page holds the figures of merit against Hamiltonian one-pile stacking, the pile heights,
the pictures (PNG files beside it), the fabrication template, the checks and links to every
file of the folder, and an interactive 3D view whose slider folds the structure between the
stacked state and the 3D state. three.js (``vendor/three.module.min.js``) is inlined through
an import map to a ``data:`` URL, so the page works from ``file://`` with no network.
Same folder contents -> same bytes.
"""

from __future__ import annotations

import base64
import html
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from fabkit.errors import InputError
from fabkit.exchange.checks_json import STATUSES, read_checks_file
from fabkit.exchange.run_json import read_run, read_template_fields
from fabkit.piles import palette, pile_index
from fabkit.report.pictures import render_pictures, render_solids
from fabkit.report.viewer import viewer_data
from fabkit.stacking.model import Stacking

HERE = Path(__file__).parent
THREE = HERE / "vendor" / "three.module.min.js"
VIEWER = HERE / "viewer.js"
PICTURES = (("model.png", "The 3D model, each panel coloured by its pile; hinges run between "
             "panel centres, bridges (side folds between piles) in red."),
            ("stacked.png", "The stacked state: every panel at its level in its pile (level "
             "spacing exaggerated); the number on a pile is its height."),
            ("tree.png", "The hinge tree: chain components in colour, high-degree nodes "
             "(3 or more hinges) as black dots, the root as a star; each panel carries its "
             "number N, the one debossed on the part and named panel-N in the BOM and the "
             "unfolding guide."),
            ("solids-stacked.png", "The printable bodies in the stacked state, as printed."),
            ("solids-folded.png", "The bodies folded into the 3D state."))

# name, what it is, which way is better (-1 lower, +1 higher, 0 neither)
METRICS = (
    ("panels", "panels n", 0),
    ("piles", "piles k (occupied stacked cells)", 0),
    ("max_height", "tallest pile, in panels", -1),
    ("ideal_height", "ideal height ceil(n / k)", 0),
    ("levels", "stacked height, in levels", -1),
    ("footprint", "footprint W_s x D_s, in cells", 0),
    ("vr", "volume ratio, Eq. 7 (stacked / model box)", -1),
    ("cr", "compactness ratio, Eq. 8", -1),
    ("hdn", "high-degree nodes (3 or 4 hinges)", 1),
    ("chains", "chain components", 0),
    ("avg_chain", "mean chain size, in panels", -1),
    ("avg_chain_norm", "mean chain size / n (one Hamiltonian pile: 1.0)", -1),
    ("max_chain", "largest chain, in panels", -1),
    ("tree_depth", "tree depth: most hinges from the root", -1),
    ("position_error", "position error under 0.01 rad hinge noise, panel units", -1),
    ("seconds", "wall time of the solve, s", -1),
)


@dataclass
class RunFolder:
    """What a run folder holds; every part but the stacking is optional."""

    path: Path
    stacking: Stacking
    run: dict = field(default_factory=dict)
    checks: list[dict] | str | None = None  # read_checks(); None: no checks.json
    template: str | None = None  # template_text() of template.json
    plan: object | None = None  # fabkit.motion.plan.Plan from unfold.json, when there is one
    plan_error: str | None = None  # why unfold.json is there but cannot be played (one line)


def read_stacking(path: Path) -> Stacking:
    """The stacking file at ``path`` through :mod:`fabkit.exchange.stacking_json`, every rule
    of the format checked (a crafted file is one line, exit 2)."""
    from fabkit.exchange.stacking_json import read_verified_stacking

    return read_verified_stacking(path, "rerun 'fabkit stack' or 'fabkit build' for the folder")




def read_checks(data: object) -> list[dict] | str:
    """The checks of a ``checks.json`` as :mod:`fabkit.checks.run` writes it
    (``fabkit.checks/1``: ``checks`` is a list of {name, status, measured, worst, seconds}),
    each as {name, status, detail}; or a one-line reason why the file is not that layout."""
    if not isinstance(data, dict) or data.get("format") != "fabkit.checks/1":
        return "checks.json is not a fabkit.checks/1 file (written by fabkit build)"
    out = []
    for c in data.get("checks") or []:
        if not isinstance(c, dict) or c.get("status") not in STATUSES:
            return f"checks.json: entry {c!r:.60} has no status of {'/'.join(STATUSES)}"
        measured = c.get("measured") or {}
        detail = ", ".join(f"{k}={_plain_value(v)}" for k, v in measured.items()
                           if not isinstance(v, dict))
        worst = [str(w) for w in (c.get("worst") or [])][:3]
        out.append({"name": str(c.get("name", "?")), "status": c["status"],
                    "detail": detail + ("; " + "; ".join(worst) if worst and
                                        c["status"] != "ok" else "")})
    return out


def _plain_value(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_plain_value(x) for x in v) + "]"
    return str(v)


def template_text(fields: object) -> str | None:
    """``template.json`` (the template as used, overrides applied) as TOML-like text."""
    if not isinstance(fields, dict):
        return None
    lines = []
    for sec, values in fields.items():
        if isinstance(values, dict):
            lines.append(f"[{sec}]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
            lines.append("")
        else:
            lines.append(f"{sec} = {json.dumps(values)}")
    return "\n".join(lines).rstrip() + "\n"


def load_run(run_dir: Path | str, stacking: Stacking | None = None) -> RunFolder:
    """Read a run folder (``stacking.json`` required; ``run.json``, ``checks.json`` and
    ``template.json`` optional). Raises InputError if there is no stacking file."""
    folder = Path(run_dir)
    if stacking is None:
        sj = folder / "stacking.json"
        if not sj.is_file():
            raise InputError(f"{folder}: no stacking.json here; give the folder that "
                             "'fabkit stack' or 'fabkit build' wrote (its --out)")
        stacking = read_stacking(sj)
    run = read_run(folder / "run.json")  # validated: wrong types are one line, exit 2
    template = read_template_fields(folder / "template.json")
    checks = None
    data = read_checks_file(folder / "checks.json")  # validated: one line, exit 2
    if data is not None:
        checks = read_checks(data)
    plan, plan_error = _read_plan(folder / "unfold.json", stacking)
    return RunFolder(path=folder, stacking=stacking, run=run if isinstance(run, dict) else {},
                     checks=checks, template=template_text(template), plan=plan,
                     plan_error=plan_error)


def _read_plan(path: Path, stacking: Stacking):
    """(the plan of ``unfold.json``, None) when it is there and fits ``stacking``
    (:func:`fabkit.report.viewer.plan_columns`); (None, None) when there is no such file;
    (None, the one-line reason) when the file cannot be read or is not of this stacking (the
    page says so in the guide and shows the straight unfolding; the replay check of
    ``fabkit check`` fails on such a file too). Cost: reading the file, O(hinges)."""
    if not path.is_file():
        return None, None
    from fabkit.exchange.unfold_json import read_unfold
    from fabkit.report.viewer import PlanMismatch, plan_columns

    try:
        plan = read_unfold(path)
        plan_columns(plan, stacking)
    except (InputError, PlanMismatch) as exc:
        return None, str(exc)
    return plan, None


def _guide(folder: RunFolder) -> str:
    """The unfolding guide: the plan's numbered steps, each with a picture of the state after
    it (drawn by the viewer), or why there is none."""
    plan = folder.plan
    if folder.plan_error is not None:
        return (f'<p class="hint plan-error" id="plan-error">unfold.json is here but cannot be '
                f"played: {html.escape(folder.plan_error)}</p>")
    if plan is None:
        motion = folder.run.get("motion") if isinstance(folder.run, dict) else None
        why = (motion.get("note") if isinstance(motion, dict) and motion.get("note") else
               "This folder has no unfold.json, so there is no unfolding plan to follow.")
        return f'<p class="hint">{html.escape(str(why))}</p>'
    items = "".join(
        f'<li><a href="#step={k}"><img class="guide-pic" data-step="{k}" width="240" '
        f'height="170" alt="the state after step {k}"></a><span><b>Step {k}.</b> '
        f"{html.escape(s.text)}"
        f' <span class="frames">(frames {s.start}-{s.end})</span></span></li>'
        for k, s in enumerate(plan.steps, start=1))
    return (f"<p>{len(plan.steps)} steps, {plan.n_frames} frames (unfold.json); the root "
            f"{html.escape(plan.root)} stays where it is, hold it down. Click a picture to "
            f'show that state above.</p><ol id="guide">{items}</ol>')


def _metrics_of(folder: RunFolder) -> dict:
    m = dict(folder.stacking.metrics or {})
    m.update(folder.run.get("metrics") or {})
    if not m:
        from fabkit.stacking.metrics import compute_metrics

        m = compute_metrics(folder.stacking)
    if "seconds" not in m and isinstance(folder.run.get("seconds"), int | float):
        m["seconds"] = folder.run["seconds"]
    return m


def _fmt(v: object) -> str:
    if v is None:
        return "&mdash;"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "&mdash;"
        return f"{v:.4g}" if abs(v) < 1e5 else f"{v:.3e}"
    if isinstance(v, list):
        if len(v) == 2 and all(isinstance(x, int) for x in v):
            return f"{v[0]} &times; {v[1]}"
        return html.escape(", ".join(str(x) for x in v[:20]) + (" ..." if len(v) > 20 else ""))
    return html.escape(str(v))


def _better(a: object, b: object, sense: int) -> str:
    if sense == 0 or not isinstance(a, int | float) or not isinstance(b, int | float):
        return ""
    if a == b:
        return '<span class="same">same</span>'
    good = (a < b) if sense < 0 else (a > b)
    ratio = f"{a / b:.2f}&times;" if b else ""
    cls = "good" if good else "bad"
    return f'<span class="{cls}">{"better" if good else "worse"} {ratio}</span>'


def _metrics_table(m: dict, base: dict | None) -> str:
    rows = []
    for name, what, sense in METRICS:
        if name not in m and (not base or name not in base):
            continue
        a, b = m.get(name), (base or {}).get(name)
        arrow = {-1: "lower is better", 1: "higher is better", 0: ""}[sense]
        rows.append(f'<tr><th scope="row"><code>{name}</code></th><td>{html.escape(what)}'
                    f'<div class="hint">{arrow}</div></td><td class="num">{_fmt(a)}</td>'
                    f'<td class="num">{_fmt(b)}</td><td>{_better(a, b, sense)}</td></tr>')
    note = ("" if base else '<p class="hint">No baseline in run.json: the Hamiltonian column '
            "is empty.</p>")
    return ('<table class="metrics"><thead><tr><th>figure of merit</th><th></th><th>this run'
            '</th><th>Hamiltonian one pile</th><th></th></tr></thead><tbody>'
            + "".join(rows) + "</tbody></table>" + note)


def _pile_chart(stacking: Stacking) -> str:
    piles, cells = pile_index(stacking)
    heights = [int(x) for x in (piles[:, None] == range(len(cells))).sum(axis=0)]
    pal = palette(len(cells))
    top = max(heights) if heights else 1
    n = stacking.n
    ideal = -(-n // max(len(cells), 1))
    bars = []
    for i, (h, cell) in enumerate(zip(heights, cells, strict=True)):
        r, g, b = (int(round(255 * c)) for c in pal[i])
        bars.append(f'<div class="bar"><span class="lab">pile {i + 1} <small>cell ({cell[0]}, '
                    f'{cell[1]})</small></span><span class="track"><span class="fill" '
                    f'style="width:{100 * h / top:.1f}%;background:rgb({r},{g},{b})"></span>'
                    f'</span><span class="num">{h}</span></div>')
    return (f'<p>{n} panels in {len(cells)} pile{"s" * (len(cells) != 1)}; ideal height '
            f'ceil(n / k) = {ideal}, tallest {top}.</p><div class="bars">' + "".join(bars)
            + "</div>")


def _checks_table(checks: list[dict] | str | None) -> str:
    if checks is None:
        return '<p class="hint">No checks.json in this folder (written by fabkit build).</p>'
    if isinstance(checks, str):
        return f'<p class="hint">{html.escape(checks)}</p>'
    if not checks:
        return "<p>checks.json lists no checks.</p>"
    css = {"ok": "pass", "finding": "finding", "failed": "fail"}
    rows = []
    for c in checks:
        badge = f'<span class="{css[c["status"]]}">{c["status"]}</span>'
        rows.append(f"<tr><td>{badge}</td><th scope=\"row\">{html.escape(c['name'])}</th>"
                    f"<td>{html.escape(c['detail'])}</td></tr>")
    count = {s: sum(c["status"] == s for c in checks) for s in STATUSES}
    head = (f"<p>{len(checks)} checks: {count['ok']} ok, {count['finding']} finding"
            f"{'s' * (count['finding'] != 1)}, {count['failed']} failed (a finding is "
            "reported, not a failure).</p>")
    return head + '<table class="checks"><tbody>' + "".join(rows) + "</tbody></table>"


UNSIZED = ("report.html", "run.json", "checks.json")
"""Files the page lists without a size (their bytes depend on the page itself or on time)."""


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


def _files(folder: Path, extra: list[str]) -> str:
    names = sorted({p.name for p in folder.iterdir() if p.is_file()
                    and not p.name.startswith(".")} | set(extra))
    items = []
    for name in names:
        p = folder / name
        # left out, for identical bytes: the page's own size changes as it is rewritten, and
        # run.json / checks.json carry the run's seconds, whose digits move their size
        size = (_size(p.stat().st_size) if p.exists() and name not in UNSIZED else "")
        items.append(f'<li><a href="{html.escape(name)}">{html.escape(name)}</a> '
                     f'<span class="hint">{size}</span></li>')
    return '<ul class="files">' + "".join(items) + "</ul>"


def _pictures(folder: Path) -> str:
    out = []
    for name, caption in PICTURES:
        if (folder / name).is_file():
            out.append(f'<figure><a href="{name}"><img src="{name}" alt="{html.escape(caption)}" '
                       f'loading="lazy"></a><figcaption>{html.escape(caption)}</figcaption>'
                       "</figure>")
    return "".join(out) or '<p class="hint">No pictures.</p>'


def _script_json(data: object) -> str:
    return json.dumps(data, separators=(",", ":"), sort_keys=True).replace("</", "<\\/")


def _solids_from_files(folder: Path) -> list[Path]:
    """Pictures of stacked.stl / folded.stl when the build wrote no solids pictures."""
    want = {"stacked": folder / "stacked.stl", "folded": folder / "folded.stl"}
    todo = {k: p for k, p in want.items() if p.is_file()
            and not (folder / f"solids-{k}.png").is_file()}
    if not todo:
        return []
    import trimesh

    meshes = {}
    for k, p in todo.items():
        try:
            m = trimesh.load(p, force="mesh")
            meshes[k] = [m] if len(m.faces) else []
        except Exception:  # a broken export must not stop the report
            meshes[k] = []
    return render_solids(meshes.get("stacked", []), meshes.get("folded", []), folder,
                         colors=[(0.36, 0.55, 0.75)])


def _scale_table(scale, fit, material=None) -> str:
    """The build's sizes (run.json "scale", printers.scale_figures), the fit choice and the
    material totals (run.json "material", fabkit.material)."""
    if not isinstance(scale, dict):
        return '<p class="hint">No sizes in run.json (written by fabkit build).</p>'

    def mm(v):
        return " x ".join(f"{x:.0f}" for x in v) + " mm" if isinstance(v, list) else "-"

    bed = scale.get("bed_mm")
    fits = scale.get("fits")
    rows = [("panel edge", f"{scale.get('panel_edge_mm')} mm"),
            ("panel thickness", f"{scale.get('panel_thickness_mm')} mm"),
            ("shape (folded)", mm(scale.get("shape_size_mm"))),
            ("stack (as printed)", mm(scale.get("stack_size_mm"))),
            ("bed", (f"{scale.get('printer') or ''} {mm(bed)}".strip() if bed else
                     "not given (--bed WxDxH or --printer NAME)")),
            ("fits", "-" if fits is None else ("yes" if fits else "NO")
             + f" ({scale.get('margin_mm')} mm margin)"),
            ("closure clips", (f"{scale.get('clips')} in closures.3mf, "
                               f"{mm(scale.get('clips_size_mm'))}"
                               + {True: ": they fit beside the stack",
                                  False: ": not beside the stack, their own plate"}.get(
                                   scale.get("clips_fit_beside"), "")
                               if scale.get("clips") else "none")),
            ("plates", str(scale.get("plates")))]
    if isinstance(fit, dict):
        rows.append(("chosen", str(fit.get("reason"))))
    for k, v in (material if isinstance(material, dict) else {}).items():
        rows.append((k.replace("_", " "), str(v)))
    body = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>"
                   for k, v in rows)
    return f'<table class="scale">{body}</table>'


def build_html(folder: RunFolder, pictures_html: str, files_html: str) -> str:
    """The page text of ``folder`` (pictures and files already listed)."""
    st = folder.stacking
    run = folder.run
    m = _metrics_of(folder)
    base = run.get("baseline") if isinstance(run.get("baseline"), dict) else None
    name = st.surface.name
    vdata = viewer_data(st)
    if folder.plan is not None:
        from fabkit.report.viewer import plan_view

        vdata["plan"] = plan_view(folder.plan, st, vdata["upright"])  # load_run: it fits
    three = base64.b64encode(THREE.read_bytes()).decode("ascii")
    importmap = _script_json({"imports": {"three": f"data:text/javascript;base64,{three}"}})
    cmd = str(run.get("command") or "")  # run.json's rerunnable command line (add --out DIR)
    seconds = run.get("seconds")
    sub = [f"{st.n} panels"]
    if isinstance(m.get("piles"), int):
        sub.append(f"{m['piles']} pile{'s' * (m['piles'] != 1)}")
    if isinstance(seconds, int | float):
        sub.append(f"solved in {seconds:.2f} s")
    template = (f"<pre>{html.escape(folder.template)}</pre>" if folder.template is not None
                else '<p class="hint">No template.json in this folder (written by fabkit '
                     "build).</p>")
    try:
        from importlib.metadata import version

        fk = version("fabkit")
    except Exception:
        fk = ""
    return PAGE.format(
        title=html.escape(f"fabkit report: {name}"),
        name=html.escape(name),
        sub=html.escape(", ".join(sub)),
        cmd=(f'rerun: <code>{html.escape(cmd)} --out DIR</code>' if cmd else ""),
        metrics=_metrics_table(m, base),
        scale=_scale_table(run.get("scale"), run.get("fit"), run.get("material")),
        piles=_pile_chart(st),
        pictures=pictures_html,
        checks=_checks_table(folder.checks),
        template=template,
        files=files_html,
        guide=_guide(folder),
        hint=(VIEW_HINT_PLAN if folder.plan is not None else VIEW_HINT_STRAIGHT),
        importmap=importmap,
        data=_script_json(vdata),
        viewer=VIEWER.read_text(),
        version=html.escape(fk),
        css=CSS,
        head_js=HEAD_JS,
    )


def write_report(run_dir: Path | str | RunFolder, stacking: Stacking | None = None,
                 pictures: bool = True, own_plan: bool = False) -> Path:
    """Write ``report.html`` (and, with ``pictures``, the PNGs it shows) into ``run_dir``.

    ``run_dir``: a folder, or the :class:`RunFolder` that :func:`load_run` read from it (so a
    caller that looks at it too, such as ``fabkit report`` naming an unplayable plan on the
    terminal, reads the run once). ``stacking`` defaults to the folder's ``stacking.json``;
    ``run.json``, ``checks.json``, ``template.json`` and the solids (``stacked.stl`` /
    ``folded.stl``) are used when present. An ``unfold.json`` that cannot be played is named
    in the page's guide (:attr:`RunFolder.plan_error`); with ``own_plan`` (the build that just
    wrote it) that is fabkit's bug and raises RuntimeError instead. Returns the page's path.
    Cost: the pictures (about 1 s at 2000 panels) plus O(F). Raises InputError if the folder
    has no stacking file.
    """
    folder = run_dir if isinstance(run_dir, RunFolder) else load_run(run_dir, stacking)
    if own_plan and folder.plan_error is not None:
        raise RuntimeError(f"report.html: the unfold.json this build wrote cannot be played "
                           f"({folder.plan_error}); this is a bug of fabkit")
    if pictures:
        render_pictures(folder.stacking, folder.path)
        _solids_from_files(folder.path)
    out = folder.path / "report.html"
    text = build_html(folder, _pictures(folder.path), _files(folder.path, ["report.html"]))
    tmp = out.with_name(".report.html.tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    return out


VIEW_HINT_PLAN = ("The motion is the unfolding plan of unfold.json: one hinge turns at a "
                  "time, in the order of the guide below (the root panel stays put).")
VIEW_HINT_STRAIGHT = ("Every hinge turns at the same rate from its stacked angle to its angle "
                      "in the shape (the root panel stays put); this is not a plan to follow.")

HEAD_JS = """
window.__fabkitErrors = [];
(function () {
  var root = document.documentElement;
  function note(msg) {
    window.__fabkitErrors.push(String(msg));
    root.setAttribute('data-errors', JSON.stringify(window.__fabkitErrors));
  }
  root.setAttribute('data-errors', '[]');
  root.setAttribute('data-status', 'loading');
  window.addEventListener('error', function (e) {
    var what = (e.target && (e.target.src || e.target.href)) || 'a resource';
    note(e.message || ('failed to load ' + what));
  }, true);
  window.addEventListener('unhandledrejection', function (e) {
    note('unhandled rejection: ' + ((e.reason && e.reason.message) || e.reason));
  });
  var ce = console.error.bind(console);
  console.error = function () {
    note(Array.prototype.map.call(arguments, String).join(' '));
    ce.apply(null, arguments);
  };
})();
"""

CSS = """
:root { --ink:#1d2330; --mute:#6b7280; --line:#e3e6ea; --bg:#ffffff; --panel:#f7f8fa; }
* { box-sizing: border-box; }
body { margin:0; font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;
       color:var(--ink); background:var(--bg); }
header { padding:18px 28px 10px; border-bottom:1px solid var(--line); }
header h1 { margin:0; font-size:22px; }
header .sub { color:var(--mute); }
header code { font-size:13px; background:var(--panel); padding:2px 6px; border-radius:4px; }
nav { margin-top:6px; font-size:13px; }
nav a { margin-right:14px; color:#2f5fa7; text-decoration:none; }
main { padding:8px 28px 40px; max-width:1240px; }
section { margin:22px 0; }
h2 { font-size:18px; margin:0 0 8px; border-bottom:1px solid var(--line); padding-bottom:4px; }
#fold-step { min-height:1.5em; margin:6px 2px; font-weight:600; }
#guide { list-style:decimal; padding-left:28px; display:grid;
         grid-template-columns:repeat(auto-fill, minmax(260px, 1fr)); gap:12px; }
#guide li { background:var(--panel); border:1px solid var(--line); border-radius:6px;
            padding:6px; font-size:13px; }
#guide img { display:block; width:240px; height:170px; background:#f4f5f7; border-radius:4px; }
#guide .frames { color:var(--mute); }
.viewer { background:var(--panel); border:1px solid var(--line); border-radius:8px; padding:10px; }
#fold-canvas { width:100%; height:520px; display:block; border-radius:6px; background:#f4f5f7;
               touch-action:none; cursor:grab; }
.controls { display:flex; align-items:center; gap:12px; margin-top:8px; }
.controls input[type=range] { flex:1; }
.controls button { font:inherit; padding:3px 14px; border:1px solid #b8bec8; border-radius:5px;
                   background:#fff; cursor:pointer; }
.controls .end { color:var(--mute); font-size:13px; white-space:nowrap; }
#fold-value { font-variant-numeric:tabular-nums; width:3em; text-align:right; }
.hint { color:var(--mute); font-size:12.5px; }
#fold-message { color:#a33; }
.plan-error { color:#b42318; font-size:13.5px; font-weight:600; }
table { border-collapse:collapse; }
th, td { padding:4px 10px; border-bottom:1px solid var(--line); text-align:left;
         vertical-align:top; }
thead th { font-size:13px; color:var(--mute); font-weight:600; }
td.num { text-align:right; font-variant-numeric:tabular-nums; white-space:nowrap; }
.metrics td .hint { margin-top:-2px; }
.good { color:#1b7f3b; font-weight:600; } .bad { color:#b42318; } .same { color:var(--mute); }
.pass { background:#e6f4ea; color:#1b7f3b; padding:1px 8px; border-radius:9px; font-weight:600; }
.fail { background:#fde8e8; color:#b42318; padding:1px 8px; border-radius:9px; font-weight:700; }
.finding { background:#fff4e0; color:#8a5a00; padding:1px 8px; border-radius:9px; font-weight:600; }
.bars { max-width:760px; }
.bar { display:flex; align-items:center; gap:10px; margin:2px 0; font-size:13px; }
.bar .lab { width:170px; }
.bar .track { flex:1; background:#eef0f3; height:14px; border-radius:3px; }
.bar .fill { display:block; height:14px; border-radius:3px; }
.bar .num { width:3.5em; text-align:right; }
figure { margin:0 0 18px; }
figure img { max-width:100%; border:1px solid var(--line); border-radius:6px; }
figcaption { color:var(--mute); font-size:13px; }
pre { background:var(--panel); border:1px solid var(--line); border-radius:6px; padding:10px;
      overflow:auto; font-size:13px; }
.files { columns:2; font-size:14px; }
footer { color:var(--mute); font-size:12px; padding:0 28px 24px; }
"""

PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<script>{head_js}</script>
<style>{css}</style>
<script type="importmap">{importmap}</script>
</head>
<body>
<header>
<h1>{name}</h1>
<div class="sub">{sub}</div>
<div class="cmd">{cmd}</div>
<nav><a href="#viewer">fold viewer</a><a href="#guide-section">unfolding guide</a>
<a href="#scale">scale</a><a href="#merit">figures of merit</a>
<a href="#piles">piles</a><a href="#pictures">pictures</a><a href="#checks">checks</a>
<a href="#template">template</a><a href="#files">files</a></nav>
</header>
<main>
<section id="viewer"><h2>Fold viewer</h2>
<div class="viewer">
<canvas id="fold-canvas" aria-label="3D view of the folding structure"></canvas>
<div class="controls">
<button id="fold-play" type="button">Play</button>
<span class="end">stacked</span>
<input id="fold-slider" type="range" min="0" max="1" step="0.001" value="0"
 aria-label="fold between the stacked state (0) and the 3D shape (1)">
<span class="end">3D shape</span>
<span id="fold-value">0.00</span>
</div>
<div id="fold-step" aria-live="polite"></div>
<div class="hint">Drag to turn, wheel to zoom, double-click to reset. Colours are piles; the
lighter face of a panel is its front. {hint}</div>
<div id="fold-message"></div>
</div>
</section>
<section id="guide-section"><h2>Unfolding guide</h2>{guide}</section>
<section id="scale"><h2>Scale and printer</h2>{scale}</section>
<section id="merit"><h2>Figures of merit</h2>{metrics}</section>
<section id="piles"><h2>Pile heights</h2>{piles}</section>
<section id="pictures"><h2>Pictures</h2>{pictures}</section>
<section id="checks"><h2>Checks</h2>{checks}</section>
<section id="template"><h2>Template</h2>{template}</section>
<section id="files"><h2>Files</h2>{files}</section>
</main>
<footer>fabkit {version} &middot; this page works offline; the pictures and files are
beside it.</footer>
<script type="application/json" id="fabkit-data">{data}</script>
<script type="module">
{viewer}
</script>
</body>
</html>
"""
