"""Atomic runs: an interrupted or failed run leaves the earlier result exactly as it was.

``fabkit stack`` writes into a temporary folder beside ``--out`` and swaps it in only when
everything succeeded (``fabkit.export.folder.atomic_output_dir``). Killed from outside (SIGTERM,
Ctrl-C = SIGINT) in the middle of the solver or while writing, failing in the solver or while
writing: ``--out`` keeps its earlier result byte for byte and no temporary folder remains.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fabkit.cli import main
from fabkit.errors import SolverFailed
from fabkit.export import folder as common

BIG = ("table-1964", "--piles", "6", "--inexact")  # several seconds of solver work: time to kill it


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _siblings(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir())


@pytest.fixture(scope="module")
def earlier(tmp_path_factory) -> Path:
    """A real earlier result: ``fabkit stack mountain-34 --piles 2`` with its report."""
    out = tmp_path_factory.mktemp("earlier") / "run"
    assert main(["stack", "mountain-34", "--piles", "2", "--out", str(out), "--quiet"]) == 0
    assert (out / "stacking.json").is_file() and (out / "report.html").is_file()
    return out


@pytest.fixture
def run_dir(earlier, tmp_path) -> Path:
    """A copy of the earlier result in a folder of its own (nothing else beside it)."""
    out = tmp_path / "runs" / "result"
    shutil.copytree(earlier, out)
    return out


def _default_signals() -> None:
    # a suite started in the background by a shell without job control ('pytest &' in a
    # script) ignores SIGINT, and under nohup SIGHUP; the child would inherit that and run on
    # to exit 0: give it the dispositions an interactive user's command has
    for s in (signal.SIGINT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(s, signal.SIG_DFL)


def _start(args, cwd: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-m", "fabkit", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_signals)


def _wait_for(p: subprocess.Popen, needle: str, timeout: float = 60) -> list[str]:
    """Read stderr lines until one contains ``needle``; returns the lines read."""
    seen: list[str] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        line = p.stderr.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return seen
    raise AssertionError(f"{needle!r} never appeared; stderr so far: {''.join(seen)}")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP],
                         ids=["SIGTERM", "SIGINT", "SIGHUP"])
def test_killed_in_the_solver_keeps_the_earlier_result(run_dir, sig):
    before, siblings = _snapshot(run_dir), _siblings(run_dir)
    p = _start(["stack", *BIG, "--out", str(run_dir)], run_dir.parent)
    _wait_for(p, "tree stacking ...")  # input read, solver started
    time.sleep(1.0)
    assert p.poll() is None, "the run ended before it could be interrupted"
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode in (130, -sig, 128 + sig), (p.returncode, err)
    assert "Traceback" not in err, err
    if p.returncode == 130:
        assert err.strip().splitlines()[-1].startswith("fabkit: interrupted"), err
    assert _snapshot(run_dir) == before
    assert _siblings(run_dir) == siblings, "a temporary folder was left behind"


def test_sigterm_while_writing_keeps_old_or_gives_complete_new(run_dir):
    """Killed right after the solver, during the writing of pictures: either the earlier
    result is untouched or (if the run got through) the new one is complete; nothing else."""
    before, siblings = _snapshot(run_dir), _siblings(run_dir)
    p = _start(["stack", "table-1964", "--piles", "1", "--inexact", "--out", str(run_dir)],
               run_dir.parent)
    _wait_for(p, "figures of merit done")  # next: writing stacking.json, pictures, report
    time.sleep(0.4)  # into the writing, which takes about 3 s here
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert "Traceback" not in err, err
    after = _snapshot(run_dir)
    if p.returncode == 0:
        assert {"stacking.json", "run.json", "report.html"} <= set(after)
        assert after["stacking.json"] != before["stacking.json"]
    else:
        assert p.returncode in (130, -signal.SIGTERM), (p.returncode, err)
        assert after == before
    assert _siblings(run_dir) == siblings, "a temporary folder was left behind"


def test_sigterm_inside_the_output_block(run_dir, monkeypatch, capsys):
    """SIGTERM delivered while files are half written (in-process, deterministic)."""
    from fabkit.export import run

    before, siblings = _snapshot(run_dir), _siblings(run_dir)
    real = run.STACK_WRITERS[0]

    def half_then_sigterm(job, folder, opts):
        (folder / "stacking.json").write_text("{half")
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises before this ends
        return real(job, folder, opts)

    monkeypatch.setattr(run, "STACK_WRITERS", [half_then_sigterm, *run.STACK_WRITERS[1:]])
    handler = signal.getsignal(signal.SIGTERM)
    assert main(["stack", "l-14", "--piles", "1", "--inexact", "--out", str(run_dir),
                 "--quiet"]) == 130
    assert signal.getsignal(signal.SIGTERM) == handler, "SIGTERM handler not restored"
    assert "interrupted" in capsys.readouterr().err
    assert _snapshot(run_dir) == before
    assert _siblings(run_dir) == siblings


def test_interrupted_between_the_two_renames(run_dir, monkeypatch):
    """The swap is two renames (old away, new in); a signal between them must not lose the
    earlier result (it used to stay under a hidden '.old-PID' name)."""
    before, siblings = _snapshot(run_dir), _siblings(run_dir)
    real, calls = os.rename, []

    def rename(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:  # the new folder moving in
            raise KeyboardInterrupt
        return real(src, dst)

    monkeypatch.setattr(common.os, "rename", rename)
    with pytest.raises(KeyboardInterrupt):
        with common.atomic_output_dir(run_dir) as tmp:
            (tmp / "stacking.json").write_text("new\n")
    monkeypatch.undo()
    assert _snapshot(run_dir) == before
    assert _siblings(run_dir) == siblings


def test_solver_failure_keeps_the_earlier_result(run_dir, capsys):
    """A real SolverFailed (14 piles of 14 panels cannot join): exit 1, one error line."""
    before, siblings = _snapshot(run_dir), _siblings(run_dir)
    code = main(["stack", "l-14", "--piles", "14", "--out", str(run_dir), "--quiet",
                 "--time-limit", "5"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.count("\n") == 1 and err.startswith("fabkit: error: l-14: "), err
    assert _snapshot(run_dir) == before
    assert _siblings(run_dir) == siblings


def test_failure_while_writing_keeps_the_earlier_result(run_dir, monkeypatch, capsys):
    """The disk fills up while writing: one line, exit status 1, earlier result kept."""
    from fabkit.exchange import stacking_json

    before, siblings = _snapshot(run_dir), _siblings(run_dir)

    def full(st, path):
        Path(path).write_text("{")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(stacking_json, "write_stacking", full)
    code = main(["stack", "l-14", "--piles", "1", "--inexact", "--out", str(run_dir),
                 "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "No space left" in err, err
    assert "Traceback" not in err
    assert _snapshot(run_dir) == before
    assert _siblings(run_dir) == siblings


def _fake_earlier(out: Path) -> None:
    out.mkdir()
    common._write_marker(out)
    (out / "run.json").write_text("old\n")


def test_any_error_inside_removes_the_temporary_folder(tmp_path):
    out = tmp_path / "run"
    _fake_earlier(out)
    for exc in (SolverFailed("x"), ValueError("bug"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with common.atomic_output_dir(out) as tmp:
                (tmp / "run.json").write_text("new\n")
                raise exc
        assert (out / "run.json").read_text() == "old\n"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_success_replaces_as_a_whole_and_leaves_nothing_beside(tmp_path):
    out = tmp_path / "run"
    _fake_earlier(out)
    (out / "stale.png").write_text("from the earlier run\n")
    with common.atomic_output_dir(out) as tmp:
        (tmp / "run.json").write_text("new\n")
    assert sorted(p.name for p in out.iterdir()) == [common.MARKER, "run.json"]
    assert (out / "run.json").read_text() == "new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    mask = os.umask(0)
    os.umask(mask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~mask, "run folder not an ordinary folder"
