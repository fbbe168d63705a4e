"""Fabrication benchmark: `fabkit build` per model -> docs/fabrication-benchmarks.md.

Runs each case as a separate process (so peak memory is that run's alone) with
``--no-step`` (build + all checks + STL + 3MF), and the target cases once more with the STEP
exports too; reads the step timings from the run folder's run.json and what every check
measured, and its seconds, from checks.json: the shape fit residual and worst cut edge, the
printable islands, the folded overlaps. ``--raster`` also times rasterised layer support
(numpy/scipy on a 0.2 mm grid) against the CrossSection one the printable check uses.

The cases are the exact stackings the solver finds today (EXACTNESS.md: l-14, donut-32,
mountain-34, panel-81 at k = 2..4, table-154 at k = 5), the README build with the powder-bed
template and with cut-edge closures off (they are on by default). ``--matrix`` runs the issue
9.3 matrix instead (:func:`matrix`): every built-in model at k = 1..6, Eden polycubes of
100..2000 panels and a voxelized torus STL at k = 2..6, each built or refused.
``--motion`` also plans and replays the unfolding
(motion's benchmark, bench/motion_bench.py, measures it; it dominates the time), ``--step``
exports STEP for the README build (lib's, bench/run_bench.py).

``--targets`` runs only the issue 9.6 build-speed commands (:data:`TARGETS`, as typed, with
start-up, CPU seconds and the load average) into their own section.

Usage: python bench/fab_bench.py [--out docs] [--quick] [--raster] [--motion] [--step]
       python bench/fab_bench.py --matrix [--results FILE.jsonl] [--only NAME,...]
       python bench/fab_bench.py --targets
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

OPEN = ("hinge.closures=false",)
CASES = (("mountain-34", 2, "fdm-pla", True, ()),
         *((m, k, "fdm-pla", False, ()) for m in ("l-14", "donut-32", "panel-81")
           for k in (2, 3, 4)),
         ("mountain-34", 3, "fdm-pla", False, ()), ("mountain-34", 4, "fdm-pla", False, ()),
         ("table-154", 5, "fdm-pla", False, ()),
         ("mountain-34", 2, "sls-nylon", False, ()), ("mountain-34", 2, "fdm-pla", False, OPEN))
"""(model, piles, template, also with STEP (with --step), --set overrides)."""
QUICK = (("mountain-34", 2, "fdm-pla", False, ()),)
CHECK_ORDER = ("solids", "stacked", "hinge clearance", "folded", "shape", "printable", "unfold")


def _tree_rss_mib(pid: int) -> float:
    """Resident MiB of process ``pid`` and all its descendants (from /proc; 0 if gone)."""
    kids: dict[int, list[int]] = {}
    rss: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            kids.setdefault(int(fields[1]), []).append(int(d.name))
            rss[int(d.name)] = int(fields[21])  # resident pages
        except (OSError, ValueError, IndexError):
            continue
    total, todo = 0, [pid]
    while todo:
        q = todo.pop()
        total += rss.get(q, 0)
        todo += kids.get(q, [])
    return total * os.sysconf("SC_PAGE_SIZE") / 2**20


def _watch_memory(proc: subprocess.Popen, max_mib: float, stopped: list) -> None:
    """Poll the build's process tree every second; past ``max_mib`` resident MiB kill its
    process group and note the figure in ``stopped``."""
    import signal

    while proc.poll() is None:
        mib = _tree_rss_mib(proc.pid)
        if mib > max_mib:
            stopped.append(mib)
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            return
        time.sleep(1.0)


def run(model: str, k: int, template: str, step: bool, folder: Path, sets=(),
        motion: bool = False, extra=(), max_mib: float | None = None) -> dict:
    """One `fabkit build` process (``extra``: more of its options): exit code, wall and CPU
    seconds (its own and its workers', from wait4), peak MiB, run.json, checks.json. With
    ``max_mib``, a build whose process tree holds more resident memory is stopped
    (``"stopped_mib"``: what it held)."""
    argv = [sys.executable, "-m", "fabkit", "build", model, "--piles", str(k), "--template",
            template, "--out", str(folder), "--quiet", "--no-report"] + ([] if step else
                                                                          ["--no-step"])
    argv += [] if motion else ["--no-motion"]
    argv += list(extra)
    for s in sets:
        argv += ["--set", s]
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out_f, tempfile.TemporaryFile("w+") as err_f:
        proc = subprocess.Popen(argv, stdout=out_f, stderr=err_f, text=True,
                                start_new_session=max_mib is not None)
        stopped: list[float] = []
        if max_mib is not None:
            import threading

            threading.Thread(target=_watch_memory, args=(proc, max_mib, stopped),
                             daemon=True).start()
        _, status, usage = os.wait4(proc.pid, 0)  # this child's own peak resident set
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        out_f.seek(0)
        err_f.seek(0)
        out, err = out_f.read(), err_f.read()
    peak = usage.ru_maxrss  # KiB on Linux
    info = _json(folder / "run.json")
    checks = _json(folder / "checks.json")
    last = (out.strip().splitlines() or err.strip().splitlines() or [""])[-1]
    if stopped:
        last = (f"stopped by the bench: the build's processes held {stopped[0]:.0f} MiB "
                f"(limit {max_mib:.0f})")
    return {"exit": proc.returncode, "wall": wall, "peak_mib": peak / 1024,
            "cpu": usage.ru_utime + usage.ru_stime,
            "timings": info.get("timings", {}), "checks": checks, "ok_line": last,
            **({"stopped_mib": round(stopped[0])} if stopped else {})}


def _json(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


def _by_name(checks: dict) -> dict:
    return {c["name"]: c for c in checks.get("checks", [])}


def _status(c: dict | None) -> str:
    if c is None:
        return "-"
    if "status" in c:
        return str(c["status"])
    return "ok" if c.get("ok") else ("failed" if c.get("fails", True) else "finding")


def quality_row(model: str, k: int, tpl: str, r: dict) -> str:
    """Markdown row: what the shape, printable and folded checks measured."""
    c = _by_name(r["checks"])
    sh = c.get("shape", {}).get("measured", {})
    pr = c.get("printable", {}).get("measured", {})
    fo = c.get("folded", {}).get("measured", {})
    feats = ", ".join(f"{v} {k_}" for k_, v in pr.get("islands_by_feature", {}).items()) or "-"

    def f(d, key, fmt="{:.2f}"):
        v = d.get(key)
        return fmt.format(v) if isinstance(v, (int, float)) else "-"

    closures = (f"{fo['closures']} / {fo['closures'] + fo['open_cut_edges']}"
                if "closures" in fo else "-")
    return (f"| {model} | {k} | {tpl} | {f(sh, 'residual_max_mm')} | {f(sh, 'residual_rms_mm')}"
            f" | {f(sh, 'normal_max_deg')} | {f(sh, 'cut_edge_max_mm')} | "
            f"{f(sh, 'cut_edges_over_tol', '{:d}')} / {f(sh, 'cut_edges', '{:d}')} | "
            f"{_status(c.get('shape'))} | {f(pr, 'islands', '{:d}')} ({feats}) | "
            f"{f(pr, 'air_max_mm', '{:.1f}')} | {_status(c.get('printable'))} | "
            f"{f(fo, 'overlapping', '{:d}')} | {closures} | {_status(c.get('folded'))} |")


def timing_row(model: str, k: int, tpl: str, step: bool, r: dict) -> str:
    t = r["timings"]
    c = _by_name(r["checks"])
    per = " | ".join(f"{c[n]['seconds']:.2f}" if n in c else "-" for n in CHECK_ORDER)
    return (f"| {model} | {k} | {tpl} | {'yes' if step else 'no'} | "
            + " | ".join(f"{t.get(x, float('nan')):.2f}"
                         for x in ("stack", "build", "checks", "export", "total"))
            + f" | {per} | {r['wall']:.1f} | {r['peak_mib']:.0f} | {r['ok_line']} |")


def kept_sections(path: Path, mine: set[str]) -> list[str]:
    """The ``## `` sections of the existing file that this script does not write (other
    benchmarks write theirs into the same file: motion planning, STEP export; notes added by
    hand go with the run they describe), as lines."""
    if not path.is_file():
        return []
    out, keep = [], False
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            keep = line not in mine and not line.startswith("## Notes on this run")
        if keep:
            out.append(line)
    return out


def raster_compare(model: str, k: int, template: str) -> list[str]:
    """Seconds of the printable check's own-layer support (every distinct slice: its regions
    and whether each rests on the layer below within 45 degrees) with CrossSection booleans,
    and the same on a 0.2 mm raster (PIL polygon fill, scipy label and dilation). Lines of
    markdown."""
    import numpy as np
    from PIL import Image, ImageDraw
    from scipy import ndimage

    from fabkit.checks import printable
    from fabkit.exchange.stacking_json import read_stacking
    from fabkit.fabrication.assembly import build_assembly
    from fabkit.fabrication.template import load_template

    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "fabkit", "stack", model, "--piles", str(k),
                        "--out", tmp, "--quiet"], check=True, capture_output=True)
        st = read_stacking(Path(tmp) / "stacking.json")
    asm = build_assembly(st, load_template(template))
    h = printable.layer_height(asm)
    sl = printable._Slicer(asm, h, asm.transforms())
    keys = {}
    for i in range(len(asm.bodies)):
        keys.setdefault(sl.keys[i], i)
    t0 = time.perf_counter()
    layers = {}
    for key, i in keys.items():
        part = asm.part(asm.bodies[i])
        _, f, base, n = key
        layers[key] = [part.slice(base + f * j * h) for j in range(n)]
    t_slice = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_cs = 0
    for secs in layers.values():
        below = None
        for sec in secs:
            cs = [c for c in sec.decompose() if c.area() > printable.AREA_TOL]
            n_cs += sum(below is not None and sl._rests(c, below) for c in cs)
            below = None if sec.is_empty() else sec
    t_cs = time.perf_counter() - t0
    px = 0.2
    t0 = time.perf_counter()
    n_r = 0
    grow = np.ones((3, 3), bool)
    for secs in layers.values():
        below = None
        for sec in secs:
            if sec.is_empty():
                below = None
                continue
            x0, y0, x1, y1 = sec.bounds()
            ox, oy = x0 - 2 * px, y0 - 2 * px
            w, hgt = int((x1 - x0) / px) + 5, int((y1 - y0) / px) + 5
            img = Image.new("1", (w, hgt), 0)
            draw = ImageDraw.Draw(img)
            for poly in sec.to_polygons():  # outer contours and holes: even-odd by XOR
                layer = Image.new("1", (w, hgt), 0)
                ImageDraw.Draw(layer).polygon([((x - ox) / px, (y - oy) / px)
                                               for x, y in poly], fill=1)
                img = Image.fromarray(np.asarray(img) ^ np.asarray(layer))
            del draw
            grid = np.asarray(img, bool)
            lab, n = ndimage.label(grid)
            if below is not None:
                bgrid, box = below
                g = np.zeros_like(grid)
                # place the layer below on this grid (same part frame, shifted origin)
                dx, dy = int(round((box[0] - ox) / px)), int(round((box[1] - oy) / px))
                ys, xs = np.nonzero(ndimage.binary_dilation(bgrid, grow))
                xs, ys = xs + dx, ys + dy
                keep = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < hgt)
                g[ys[keep], xs[keep]] = True
                n_r += len(np.unique(lab[g & grid]))
            below = (grid, (ox, oy))
    t_r = time.perf_counter() - t0
    return [f"Printable check, own-layer support of {model} k={k} ({template}): "
            f"{len(layers)} distinct slice keys, {sum(map(len, layers.values()))} slices "
            f"({t_slice:.2f} s to slice). CrossSection booleans: {t_cs:.2f} s "
            f"({n_cs} regions resting on their layer below); 0.2 mm raster (PIL + scipy): "
            f"{t_r:.2f} s ({n_r}). The check uses CrossSections"
            + (" (faster here)." if t_cs <= t_r else " (exact; the raster was faster here).")]


MATRIX_MODELS = ("l-14", "donut-32", "mountain-34", "panel-81", "table-154", "tower-462",
                 "fish-852", "table-1964")
MATRIX_POLYS = (100, 250, 500, 1000, 2000)
MATRIX_TITLE = "## The issue 9.3 matrix: every model and k builds clean or refuses"
MATRIX_CHECKS = ("stacked", "hinge clearance", "folded", "shape", "printable")


def matrix_order() -> list[tuple[str, int]]:
    """(label, k) of every matrix case, cheapest first: the built-in models at k = 1..6, Eden
    polycubes (labels ``poly<n>-s0``) and the torus (``torus.stl``) at k = 2..6."""
    ks = range(2, 7)
    out = [(m, k) for m in MATRIX_MODELS[:5] for k in range(1, 7)]
    out += [("torus.stl", k) for k in ks]
    for n, model in ((100, None), (250, "tower-462"), (500, "fish-852"), (1000, "table-1964"),
                     (2000, None)):  # cheapest first: partial runs keep the small cases
        out += [(f"poly{n}-s0", k) for k in ks]
        if model:
            out += [(model, k) for k in range(1, 7)]
    return out


def matrix_cases(tmp: Path) -> list[tuple[str, str, int]]:
    """(label, input argument, k) of the matrix in :func:`matrix_order`: the built-in models
    by name, Eden polycubes (bench/run_bench.py's generator, seed 0) written to ``tmp`` as a
    voxel .npy and a voxelized torus STL (trimesh, major radius 10, minor 4; fabkit's default
    resolution)."""
    import numpy as np
    import trimesh

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run_bench import random_polycube_voxels

    args = {m: m for m in MATRIX_MODELS}
    for n in MATRIX_POLYS:
        path = tmp / f"poly{n}-s0.npy"
        vox = random_polycube_voxels(n, 0)
        vox = vox - vox.min(axis=0)
        grid = np.zeros(vox.max(axis=0) + 1, bool)  # the .npy voxel input: a 3D boolean array
        grid[tuple(vox.T)] = True
        np.save(path, grid)
        args[path.stem] = str(path)
    torus = tmp / "torus.stl"
    trimesh.creation.torus(major_radius=10, minor_radius=4).export(torus)
    args["torus.stl"] = str(torus)
    return [(label, args[label], k) for label, k in matrix_order()]


MATRIX_OPTIONS = ("--workers", "1")
"""Every matrix build on one worker (the stackings are the same for any number)."""

SUBDIVIDE = "--subdivide 2"
"""The advice of a refusal whose model has odd facets; the matrix runs it (:func:`matrix`)."""


MATRIX_MAX_MIB = 8192.0
"""A matrix build whose processes hold more resident memory is stopped (and recorded so)."""


def code_commit() -> str:
    """The short commit of the fabkit the builds run (the checkout ``fabkit`` is imported
    from), with "+" when its tracked files differ from that commit."""
    import fabkit

    root = Path(fabkit.__file__).resolve().parent.parent
    git = ["git", "-C", str(root)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip() or "?"
    dirty = subprocess.run([*git, "diff", "--quiet", "HEAD", "--", "fabkit"]).returncode
    return head + ("+" if dirty else "")


def _matrix_row(label: str, k: int, r: dict, panels: int | None, advice_of: str | None,
                load_before: float | None = None, commit: str | None = None) -> dict:
    c = _by_name(r["checks"])
    return {"label": label, "k": k, "exit": r["exit"], "wall": round(r["wall"], 1),
            "cpu": round(r["cpu"], 1), "peak_mib": round(r["peak_mib"]), "line": r["ok_line"],
            "timings": r["timings"], "load": os.getloadavg()[0], "commit": commit or code_commit(),
            **({"load_before": load_before} if load_before is not None else {}),
            **({"stopped_mib": r["stopped_mib"]} if "stopped_mib" in r else {}),
            "checks": {n: {"status": v.get("status"), "seconds": v.get("seconds"),
                           "measured": {x: y for x, y in v.get("measured", {}).items()
                                        if not isinstance(y, dict)}}
                       for n, v in c.items()},
            "panels": panels, "advice_of": advice_of}


def parse_case(text: str) -> tuple[str, int]:
    """``"LABEL:K"`` (LABEL as in the matrix: ``table-154``, ``torus.stl``, ``poly500-s0``,
    any of them followed by `` --subdivide 2`` for the advised run) -> (label, k)."""
    label, _, k = text.rpartition(":")
    if not label or not k.isdigit():
        raise SystemExit(f"--case {text!r}: give LABEL:K, e.g. 'tower-462 --subdivide 2:3'")
    return label.strip(), int(k)


def run_cases(results: Path, wanted: list[tuple[str, int]],
              max_mib: float = MATRIX_MAX_MIB) -> None:
    """Run the matrix cases ``wanted`` ((label, k), advised ones labelled "<input>
    --subdivide 2") in the given order, one process at a time, each appended to ``results``
    as it ends (re-run rows replace the older ones of the same case when the section is
    written); a build holding more than ``max_mib`` resident MiB is stopped."""
    from fabkit.pipeline import load

    with tempfile.TemporaryDirectory() as tmp:
        args = {c[0]: c[1] for c in matrix_cases(Path(tmp))}
        for label, k in wanted:
            base = label.removesuffix(f" {SUBDIVIDE}")
            if base not in args:
                raise SystemExit(f"--case {label}:{k}: no matrix input {base!r}; one of "
                                 + ", ".join(sorted(args)))
        for label, k in wanted:
            base = label.removesuffix(f" {SUBDIVIDE}")
            advised = base != label
            n = load(args[base]).n_faces * (4 if advised else 1)
            extra = (*MATRIX_OPTIONS, *(SUBDIVIDE.split() if advised else ()))
            load0, commit = os.getloadavg()[0], code_commit()
            r = run(args[base], k, "fdm-pla", False,
                    Path(tmp) / f"{base}-{k}{'-x2' if advised else ''}", extra=extra,
                    max_mib=max_mib)
            row = _matrix_row(label, k, r, n, base if advised else None, load0, commit)
            with results.open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            print(label, k, row["exit"], f"{row['wall']:.1f} s", f"{row['cpu']:.1f} s CPU",
                  f"{row['peak_mib']} MiB", f"load {load0:.1f}-{row['load']:.1f}",
                  row["line"][:200], flush=True)


def matrix(results: Path, only: set[str] | None, advice_max_panels: int | None = None,
           advice: bool = True) -> None:
    """Run every matrix case not yet in ``results`` (JSON lines, one per case: resumable),
    one `fabkit build --no-motion --no-step --no-report --workers 1` process at a time; then,
    with ``advice``, for every refusal that advises ``--subdivide 2``, the advised build
    (label "<input> --subdivide 2"): every input's lowest k first, cheapest input first, then
    the next k of each, up to ``advice_max_panels`` panels after the split (the ones above
    are left out and listed as not run)."""
    from fabkit.pipeline import load

    def done() -> dict:
        if not results.is_file():
            return {}
        rows = map(json.loads, results.read_text().splitlines())
        return {(r["label"], r["k"]): r for r in rows}

    def write(row: dict) -> None:
        with results.open("a") as fh:
            fh.write(json.dumps(row) + "\n")
        print(row["label"], row["k"], row["exit"], f"{row['wall']:.1f} s",
              f"{row['cpu']:.1f} s CPU", f"{row['peak_mib']} MiB", row["line"][:160],
              flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        cases = [c for c in matrix_cases(Path(tmp)) if not only or c[0] in only]
        panels = {arg: load(arg).n_faces for _, arg in {(c[0], c[1]) for c in cases}}
        have = done()
        for label, arg, k in cases:
            if (label, k) in have:
                continue
            r = run(arg, k, "fdm-pla", False, Path(tmp) / f"{label}-{k}", extra=MATRIX_OPTIONS)
            write(_matrix_row(label, k, r, panels[arg], None))
        if not advice:
            return
        have = done()
        todo = [(4 * panels[arg], label, arg, k) for label, arg, k in cases
                if (label, k) in have and have[label, k]["exit"] == 1
                and SUBDIVIDE in have[label, k]["line"]
                and (f"{label} {SUBDIVIDE}", k) not in have]
        # every input's first advised k before any input's second (cheapest input first):
        # a partial run covers every kind of model
        rank = {t: sum(1 for u in todo if u[1] == t[1] and u[3] < t[3]) for t in todo}
        for n, label, arg, k in sorted(todo, key=lambda t: (rank[t], t[0], t[1], t[3])):
            if advice_max_panels is not None and n > advice_max_panels:
                continue
            r = run(arg, k, "fdm-pla", False, Path(tmp) / f"{label}-{k}-x2",
                    extra=(*MATRIX_OPTIONS, *SUBDIVIDE.split()))
            write(_matrix_row(f"{label} {SUBDIVIDE}", k, r, n, label))


def _clean(r: dict) -> bool:
    return r["exit"] == 0 and bool(r["checks"]) and all(v["status"] == "ok"
                                                        for v in r["checks"].values())


def advice_verdict(r: dict, rows: dict) -> str:
    """Whether refusal ``r``'s advice works, from the matrix ``rows`` ((label, k) -> row):
    ``--subdivide 2``: its advised run built clean; ``--piles N (an exact stacking was found
    there)``: that case built; ``--piles 2 or more`` / ``another --piles``: some other k of
    the input built. "works", "FAILS" or "not run"."""
    import re

    line = r["line"]
    if SUBDIVIDE in line:
        got = rows.get((f"{r['label']} {SUBDIVIDE}", r["k"]))
        return "not run" if got is None else ("works" if _clean(got) else "FAILS")
    m = re.search(r"--piles (\d+) \(an exact stacking was found there\)", line)
    ks = ([int(m.group(1))] if m else
          [k for (lab, k) in rows if lab == r["label"] and k != r["k"]
           and ("or more" not in line or k >= 2)])
    got = [rows[r["label"], k] for k in ks if (r["label"], k) in rows]
    if not got:
        return "not run"
    return "works" if any(_clean(g) for g in got) else "FAILS"


MATRIX_COLUMNS = ("input", "k", "panels", "result", "advice", "fit mm", "worst cut edge mm",
                  "islands", "folded overlaps", "closures (stepped)", "stack s", "build s",
                  *(f"{n} s" for n in MATRIX_CHECKS), "wall s", "CPU s", "peak MiB", "load",
                  "commit", "refusal or verdict")
"""The matrix table's columns (:func:`matrix_section` writes them, :func:`doc_rows` reads
them back)."""


def doc_rows(path: Path, commit: str) -> list[dict]:
    """The matrix rows of the section already in ``path`` (docs/fabrication-benchmarks.md),
    read back from its table as result rows (what the table shows of them; a table without
    a commit column ran on ``commit``): so a run of a few cases replaces their rows and keeps
    the others."""
    if not path.is_file():
        return []
    lines = path.read_text().splitlines()
    if MATRIX_TITLE not in lines:
        return []
    i = lines.index(MATRIX_TITLE) + 1
    while i < len(lines) and not lines[i].startswith("| input |"):
        i += 1
    if i == len(lines):
        return []
    head = [c.strip() for c in lines[i].strip("|").split(" | ")]
    rows = []
    for line in lines[i + 2:]:
        if not line.startswith("| "):
            break
        cells = dict(zip(head, (c.strip() for c in line[2:-2].split(" | ")), strict=True))

        def num(key, kind=float, _c=cells):
            v = _c.get(key, "-")
            return None if v in ("-", "nan") else kind(v)

        what = cells["result"]
        exit_ = (0 if what == "built" else 1 if what == "refused" else None if
                 what.startswith("stopped") else int(what.split("exit ")[1].rstrip(")")))
        checks = {}
        if what == "built":
            clos = cells["closures (stepped)"]
            measured = {"residual_max_mm": num("fit mm"),
                        "cut_edge_max_mm": num("worst cut edge mm"),
                        "islands": num("islands", int),
                        "overlapping": num("folded overlaps", int)}
            if clos != "-":
                got, rest = clos.split(" / ")
                total, stepped = rest.split(" (")
                measured |= {"closures": int(got), "open_cut_edges": int(total) - int(got),
                             "stepped_closures": int(stepped.rstrip(")"))}
            keys = {"shape": ("residual_max_mm", "cut_edge_max_mm"), "printable": ("islands",),
                    "folded": ("overlapping", "closures", "open_cut_edges",
                               "stepped_closures")}
            checks = {n: {"status": "ok", "seconds": num(f"{n} s"),
                          "measured": {x: measured[x] for x in keys.get(n, ())
                                       if measured.get(x) is not None}}
                      for n in MATRIX_CHECKS}
        label = cells["input"]
        rows.append({"label": label, "k": int(cells["k"]), "exit": exit_,
                     "wall": num("wall s"), "cpu": num("CPU s"), "peak_mib": num("peak MiB", int),
                     "line": "ok" if what == "built" else cells["refusal or verdict"],
                     "timings": {t: num(f"{t} s") for t in ("stack", "build")
                                 if num(f"{t} s") is not None},
                     "load": num("load"), "commit": cells.get("commit", commit),
                     "checks": checks, "panels": num("panels", int),
                     "advice_of": (label.removesuffix(f" {SUBDIVIDE}")
                                   if label.endswith(f" {SUBDIVIDE}") else None)})
    return rows


def _result(r: dict) -> str:
    """built / refused / stopped (memory) / BUG (exit N) of a matrix row."""
    if "stopped_mib" in r or (r["exit"] is None and "stopped" in r["line"]):
        return "stopped (memory)"
    if _clean(r):
        return "built"
    return "refused" if r["exit"] == 1 and not r["checks"] else f"BUG (exit {r['exit']})"


def matrix_section(results: Path, kept: list[dict] = ()) -> list[str]:
    """The matrix's section of docs/fabrication-benchmarks.md from ``results`` (JSON lines;
    the last row of a case counts) over the rows ``kept`` (:func:`doc_rows`): a row per case
    in :func:`matrix_order`, the advised runs after the refusal they answer."""
    rows = list(kept) + ([json.loads(x) for x in results.read_text().splitlines()]
                         if results.is_file() else [])
    by_key = {(r["label"], r["k"]): r for r in rows}
    place = {key: n for n, key in enumerate(matrix_order())}
    base = sorted((r for r in by_key.values() if not r.get("advice_of")),
                  key=lambda r: place.get((r["label"], r["k"]), len(place)))
    ordered = []
    for r in base:
        ordered.append(r)
        adv = by_key.get((f"{r['label']} {SUBDIVIDE}", r["k"]))
        if adv is not None:
            ordered.append(adv)
    loads = [r["load"] for r in ordered if r.get("load") is not None]
    commits = sorted({r.get("commit", "?") for r in ordered})
    lines = [MATRIX_TITLE, "",
             f"`python bench/fab_bench.py --matrix` ({len(base)} cases and "
             f"{len(ordered) - len(base)} advised runs; fdm-pla, closures on, exact "
             "stackings, `fabkit build --no-motion "
             "--no-step --no-report --workers 1` per case, one process at a time per stream; "
             "`--case LABEL:K` re-runs single cases, whose rows replace the older ones; "
             f"commit = the main commit a row ran on ({', '.join(commits)}); "
             f"load = the machine's 1-minute load average after the case ({min(loads):.1f}-"
             f"{max(loads):.1f}), shared by six developers: wall seconds are upper bounds, CPU "
             "seconds (user + sys of the build process) the figure to read). built = exit 0 "
             "with every check ok; refused = exit 1 with the one line shown, and whether its "
             "advice works: `--subdivide 2` run as advised (the row after it), `--piles N` / "
             "`another --piles` looked up in the other rows of that input; stopped (memory) = "
             f"the bench stopped a build past {MATRIX_MAX_MIB / 1024:g} GiB resident; anything "
             "else is a bug. Fit / cut edge: the shape check (mm); islands: printable; "
             "overlaps: folded; closures: engaged clips / cut edges (stepped: clips stepped "
             "around an edge two voxels share).", "",
             "| " + " | ".join(MATRIX_COLUMNS) + " |",
             "|---|---:|---:|---|---|---:|---:|---:|---:|---:|---:|---:|"
             + "---:|" * len(MATRIX_CHECKS) + "---:|---:|---:|---:|---|---|"]
    counts: dict[str, int] = {}
    for r in ordered:
        c, t = r["checks"], r["timings"]
        what = _result(r)
        clean = what == "built"
        verdict = (advice_verdict(r, by_key) if what == "refused" and not r.get("advice_of")
                   else "")
        key = ("advised: " if r.get("advice_of") else "") + what.split(" ")[0] + (
            f" (advice {verdict})" if verdict else "")
        counts[key] = counts.get(key, 0) + 1

        def m(name, key, fmt="{:.2f}", _c=c):
            v = _c.get(name, {}).get("measured", {}).get(key)
            return fmt.format(v) if isinstance(v, (int, float)) else "-"

        def sec(v, fmt="{:.1f}"):
            return "-" if v is None else fmt.format(v)

        fo = c.get("folded", {}).get("measured", {})
        clos = (f"{fo['closures']} / {fo['closures'] + fo['open_cut_edges']} "
                f"({fo.get('stepped_closures', 0)})" if "closures" in fo else "-")
        secs = " | ".join(sec(c[n]["seconds"], "{:.2f}") if n in c else "-"
                          for n in MATRIX_CHECKS)
        line = r["line"].replace("|", "/")
        lines.append(f"| {r['label']} | {r['k']} | {r.get('panels') or '-'} | {what} | "
                     f"{verdict or '-'} | {m('shape', 'residual_max_mm')} | "
                     f"{m('shape', 'cut_edge_max_mm')} | {m('printable', 'islands', '{:d}')} | "
                     f"{m('folded', 'overlapping', '{:d}')} | {clos} | "
                     f"{t.get('stack', float('nan')):.1f} | {t.get('build', float('nan')):.1f}"
                     f" | {secs} | {sec(r['wall'])} | {sec(r.get('cpu'))} | "
                     f"{r['peak_mib']} | {sec(r.get('load'))} | {r.get('commit', '?')} | "
                     f"{line if not clean else 'ok'} |")
    lines += ["", "Totals: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) + ".",
              ""]
    return lines


MATRIX_OLD_COMMIT = "9262a82"
"""The commit of the matrix rows written before the table had a commit column."""


def write_matrix(out: Path, results: Path, keep_rows: bool = False) -> None:
    """Replace (or append) the matrix section of ``out``, keeping every other section and
    the notes after the section's totals line; with ``keep_rows``, also the rows of its
    table that ``results`` does not re-run (:func:`doc_rows`)."""
    text = out.read_text().splitlines() if out.is_file() else ["# Fabrication benchmark", ""]
    kept_rows = doc_rows(out, MATRIX_OLD_COMMIT) if keep_rows else []
    kept, notes, skip, at = [], [], False, None
    for line in text:
        if line.startswith("## ") or line.startswith("<!-- "):
            if skip and line.startswith("<!-- "):
                skip = False
            if line.startswith("## "):
                skip = line == MATRIX_TITLE
                if skip:
                    at, notes_on = len(kept), False
        if skip:
            if notes_on:
                notes.append(line)
            notes_on = notes_on or line.startswith("Totals: ")
        else:
            kept.append(line)
    section = matrix_section(results, kept_rows)
    while notes and not notes[0].strip():
        notes.pop(0)
    section += notes + ([""] if notes and notes[-1].strip() else [])
    if at is None:
        kept += [""] + section
    else:
        kept[at:at] = section
    out.write_text("\n".join(kept) + ("\n" if text and out.read_text().endswith("\n") else ""))


TARGETS_TITLE = "## Build-speed targets (issue 9.6)"
TARGETS = (("README build: mountain-34 k=2, full (plan, STEP, report)",
            ["mountain-34", "--piles", "2"], 15.0),
           ("table-1964 k=6 --inexact, no STEP (report on)",
            ["table-1964", "--piles", "6", "--inexact", "--no-step", "--no-motion"], 60.0),
           ("table-1964 k=6 exact, no STEP (report on)",
            ["table-1964", "--piles", "6", "--no-step", "--no-motion"], 60.0),
           ("table-1964 k=6 --inexact, with STEP (report on)",
            ["table-1964", "--piles", "6", "--inexact", "--no-motion"], 120.0))
"""(what, `fabkit build` arguments, wall-second target): the issue 9.6 commands as a user types
them (table-1964 --inexact, the figure the issue was judged on, whose shape check fails, and
the exact stacking, domino accordion, exact's since this session)."""


def run_target(args: list[str], folder: Path) -> dict:
    """One `fabkit build ARGS --out folder` process: wall and CPU seconds (its own and its
    workers', from wait4), peak MiB (the largest single process), the load average before and
    after, and run.json's step timings."""
    argv = [sys.executable, "-m", "fabkit", "build", *args, "--out", str(folder), "--quiet"]
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out_f:
        proc = subprocess.Popen(argv, stdout=out_f, stderr=out_f, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        out_f.seek(0)
        last = (out_f.read().strip().splitlines() or [""])[-1]
    info = _json(folder / "run.json")
    return {"exit": os.waitstatus_to_exitcode(status), "wall": wall,
            "cpu": usage.ru_utime + usage.ru_stime, "peak_mib": usage.ru_maxrss / 1024,
            "load": (load0, os.getloadavg()[0]), "timings": info.get("timings", {}),
            "line": last}


def write_targets(out: Path) -> None:
    """Run :data:`TARGETS` one after the other and replace (or append) their section of
    ``out``, keeping every other section."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, (what, args, target) in enumerate(TARGETS):
            r = run_target(args, Path(tmp) / str(n))
            print(what, f"{r['wall']:.1f} s wall, {r['cpu']:.1f} s CPU, "
                  f"{r['peak_mib']:.0f} MiB, load {r['load'][0]:.1f}-{r['load'][1]:.1f}",
                  flush=True)
            t = r["timings"]
            steps = " | ".join(f"{t[x]:.1f}" if x in t else "-"
                               for x in ("stack", "build", "plan", "checks", "export"))
            met = "met" if r["wall"] < target else "NOT met"
            rows.append(f"| {what} | `fabkit build {' '.join(args)}` | {r['exit']} | {steps} | "
                        f"{r['wall']:.1f} | {r['cpu']:.1f} | {r['peak_mib']:.0f} | "
                        f"{r['load'][0]:.1f} / {r['load'][1]:.1f} | {target:g} s: {met} |")
    lines = [TARGETS_TITLE, "",
             "Written by `bench/fab_bench.py --targets` "
             f"({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
             "shared): each command as its own process, start-up included. Step seconds from "
             "run.json (wall); CPU = user + system of the process and its workers; peak = "
             "the largest single process (the workers are forked); load = the 1-minute load "
             "average before / after the run (under load, wall seconds are upper bounds).", "",
             "| what | command | exit | stack s | build s | plan s | checks s | export s | wall s "
             "| CPU s | peak MiB | load | target |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|", *rows, ""]
    text = out.read_text().splitlines() if out.is_file() else ["# Fabrication benchmark", ""]
    kept, skip, placed = [], False, False
    for line in text:
        if line.startswith("## "):
            skip = line == TARGETS_TITLE
            if line == "## Time and memory" or skip:  # the targets go before the big table
                if not placed:
                    kept += lines
                    placed = True
        if not skip:
            kept.append(line)
    if not placed:
        kept += [""] + lines
    out.write_text("\n".join(kept))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent.parent / "docs"))
    ap.add_argument("--quick", action="store_true", help="mountain-34 k=2 only (a smoke run)")
    ap.add_argument("--raster", action="store_true",
                    help="also time rasterised layer support on table-1964 k=6")
    ap.add_argument("--motion", action="store_true",
                    help="also plan and replay the unfolding (slow; motion's benchmark)")
    ap.add_argument("--step", action="store_true", help="also export STEP for the README build")
    ap.add_argument("--matrix", action="store_true", help="the issue 9.3 matrix instead")
    ap.add_argument("--results", default="fab-matrix.jsonl",
                    help="the matrix's results, one JSON line per case (resumed)")
    ap.add_argument("--only", default="", help="matrix inputs to run, comma-separated")
    ap.add_argument("--advice-max-panels", type=int, default=None,
                    help="matrix: run the advised --subdivide 2 builds up to this many panels")
    ap.add_argument("--no-advice", action="store_true",
                    help="matrix: do not run the advised --subdivide 2 builds")
    ap.add_argument("--write-only", action="store_true",
                    help="matrix: only write the section from --results (comma-separated "
                         "files are joined)")
    ap.add_argument("--case", action="append", default=[], metavar="LABEL:K",
                    help="matrix: run only these cases, in this order (e.g. 'table-154:3', "
                         "'tower-462 --subdivide 2:4'), and replace their rows of the "
                         "table, keeping the others")
    ap.add_argument("--keep-rows", action="store_true",
                    help="matrix: keep the table's rows that --results does not hold")
    ap.add_argument("--targets", action="store_true",
                    help="only the issue 9.6 build-speed commands (their own section)")
    args = ap.parse_args()
    if args.targets:
        write_targets(Path(args.out) / "fabrication-benchmarks.md")
        print("wrote", Path(args.out) / "fabrication-benchmarks.md")
        return 0
    if args.matrix:
        files = [Path(f) for f in args.results.split(",")]
        results = files[0]
        if args.write_only and len(files) > 1:
            results = Path(tempfile.mkstemp(suffix=".jsonl")[1])
            results.write_text("".join(f.read_text() for f in files))
        if args.case:
            run_cases(results, [parse_case(c) for c in args.case])
        elif not args.write_only:
            matrix(results, set(filter(None, args.only.split(","))) or None,
                   args.advice_max_panels, not args.no_advice)
        write_matrix(Path(args.out) / "fabrication-benchmarks.md", results,
                     keep_rows=bool(args.case) or args.keep_rows)
        print("wrote", Path(args.out) / "fabrication-benchmarks.md")
        return 0
    cases = QUICK if args.quick else CASES
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, (model, k, tpl, with_step, sets) in enumerate(cases):
            for step in (False, True) if with_step and args.step else (False,):
                r = run(model, k, tpl, step, Path(tmp) / f"{n}-{step}", sets, args.motion)
                label = tpl + "".join(f" {s}" for s in sets)
                rows.append((model, k, label, step, r))
                print(model, k, label, "with STEP" if step else "no STEP", f"{r['wall']:.1f} s",
                      f"{r['peak_mib']:.0f} MiB", r["ok_line"], flush=True)
    load = os.getloadavg()
    lines = ["# Fabrication benchmark", "",
             "Written by `bench/fab_bench.py`: `fabkit build` as a separate process per run "
             "(`--no-report`, `--no-step`" + ("" if args.motion else ", `--no-motion`: no "
                                              "unfolding plan, see docs/motion benchmarks")
             + "): build + every check + STL + 3MF, on the exact stackings the solver finds "
             "(the default). Seconds from the run folder's `run.json` and `checks.json`; peak "
             "memory is each build process's own largest resident set.", "",
             f"Machine: {platform.machine()}, {os.cpu_count()} cores, Python "
             f"{platform.python_version()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
             f"; load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} when it finished "
             "(the machine is shared: timings under load are upper bounds).", "",
             "## What the checks measured", "",
             "Shape (folded panels fitted to the scaled model; tolerance 0.5 mm, 0.5 deg), "
             "printable (islands of the stacked state at the template's layer height: regions "
             "that rest on nothing; air = mm of air under the worst one) and folded (overlapping "
             "pairs in the 3D state; closures = cut edges with an engaged closure / all cut "
             "edges, `hinge.closures`). Status as in checks.json (`finding` = reported, does "
             "not fail the build).", "",
             "| model | piles | template | fit residual max mm | RMS mm | normals deg | worst "
             "cut edge mm | cut edges > 0.5 mm | shape | islands | air mm | printable | folded "
             "overlaps | closures | folded |",
             "|---|---:|---|---:|---:|---:|---:|---:|---|---|---:|---|---:|---:|---|"]
    seen = set()
    for model, k, tpl, _step, r in rows:
        if (model, k, tpl) not in seen:
            seen.add((model, k, tpl))
            lines.append(quality_row(model, k, tpl, r))
    lines += ["", "## Time and memory", "",
              "Per-check seconds in order: " + ", ".join(CHECK_ORDER) + ".", "",
              "| model | piles | template | STEP | stack s | build s | checks s | export s | "
              "total s | " + " | ".join(f"{n} s" for n in CHECK_ORDER)
              + " | wall s (with start-up) | peak MiB | result |",
              "|---|---:|---|---|" + "---:|" * (5 + len(CHECK_ORDER)) + "---:|---:|---|"]
    for model, k, tpl, step, r in rows:
        lines.append(timing_row(model, k, tpl, step, r))
    lines += ["", "Targets (issues 9.6 and the fabrication issue): mountain-34 in 2 piles "
              "under 15 s wall for build, check and export; ~2000 panels (table-1964) at k = 6: "
              "build + all checks + STL and 3MF under 60 s, STEP under 120 s, peak memory under "
              "4 GiB.", ""]
    if args.raster:
        lines += ["## Printable check: CrossSection or raster", ""]
        lines += raster_compare("table-1964", 6, "fdm-pla") + [""]
    out = Path(args.out) / "fabrication-benchmarks.md"
    mine = {ln for ln in lines if ln.startswith("## ")}
    lines += kept_sections(out, mine)
    out.write_text("\n".join(lines))
    print("wrote", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
