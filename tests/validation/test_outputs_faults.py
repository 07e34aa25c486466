"""Outputs that survive kills, crowds and full disks (issue 11): exclusive locks held by a real
second process, real SIGKILLs in the middle of a run and in the middle of a write, torn
``tasks.jsonl`` lines, a full disk (an injected ``OSError(ENOSPC)`` at the one write function of
``validation._io``, and a real 1 MiB tmpfs in a private mount namespace where ``unshare`` allows
it), ``study --force`` that moves results aside instead of deleting them, and the clear errors
that replaced raw tracebacks.

The integrator is the fake of tests/validation/test_study_fakes.py (textbook methods on the free
rigid body), so these tests exercise the run and output machinery.  Timings: ``FakeBackend(delay=d)``
sleeps d seconds in every solve call, which is what makes a child process slow enough to be
caught mid-run; the deadlines (60 s) only bound a hung child and are never reached by a passing test.
"""

from __future__ import annotations

import copy
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from test_study_fakes import FakeBackend, count_calls
from validation import _io, engine, study
from validation import stability as S
from validation.cli import main as cli_main
from validation.study import tasks as study_tasks

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
DEADLINE = 60.0  # s: bounds a hung child only

PARAMS = S.RunParams(case="rigid", method="FStrang", h=0.05, steps=1500, ensemble=3, checkpoint_every=200)
PARAMS_SRC = "S.RunParams(case='rigid', method='FStrang', h=0.05, steps=1500, ensemble=3, checkpoint_every=200)"

SMALL = {
    "name": "small",
    "timing_repeats": 1,
    "experiment": [
        {"kind": "convergence", "case": "rigid", "methods": ["FRK4", "FStrang"], "h": [0.1, 0.05, 0.025],
         "n_samples": 4}
    ],
}
SMALL_TOML = """name = "small"
timing_repeats = 1
[[experiment]]
kind = "convergence"
case = "rigid"
methods = ["FRK4", "FStrang"]
h = [0.1, 0.05, 0.025]
n_samples = 4
"""


# -- helpers -----------------------------------------------------------------------------------
#: children skip drawing the study's plots (measured ~1.7 s per study run on this fake study;
#: the plots and their atomic _save are exercised by test_study.py's end-to-end study)
NO_PLOTS = "import validation.plots as _P; _P.study_plots = lambda *a, **k: []\n"


@pytest.fixture
def no_plots(monkeypatch):
    """The study without its plots in this process (see NO_PLOTS)."""
    from validation import plots

    monkeypatch.setattr(plots, "study_plots", lambda *a, **k: [])


def _bitwise_equal(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _same_run(r1, r2):
    for k in ("y0", "state", "sample_step", "t"):
        assert _bitwise_equal(r1[k], r2[k]), k
    assert r1["step"] == r2["step"] and r1["samples"].keys() == r2["samples"].keys()
    for k in r1["samples"]:
        assert _bitwise_equal(r1["samples"][k], r2["samples"][k]), k


def _child(body: str, **kw) -> subprocess.Popen:
    """A Python child process running ``body`` with the tests folder and the repository importable."""
    script = f"import sys; sys.path[:0] = [{HERE!r}, {ROOT!r}]\n" + NO_PLOTS + body
    return subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, **kw)


def _wait_for(pred, proc, what):
    deadline = time.monotonic() + DEADLINE
    while time.monotonic() < deadline:
        if pred():
            return
        if proc.poll() is not None:
            raise AssertionError(f"the child ended (code {proc.returncode}) before {what}")
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def _kill(proc):
    if proc.poll() is None:
        proc.kill()
    proc.wait(10)


def _lock_holder(target):
    """A child that takes ``_io.exclusive(target)`` and sleeps until killed; returned once it holds the lock."""
    proc = _child(
        "import time\nfrom validation import _io\n"
        f"with _io.exclusive({os.fspath(target)!r}):\n    print('locked', flush=True)\n    time.sleep(600)\n",
        stdout=subprocess.PIPE, text=True,
    )
    assert proc.stdout.readline().strip() == "locked"
    return proc


def _failing_write(monkeypatch, name_part, after, exc=None):
    """Make ``_io._write_all`` raise ENOSPC from the (after+1)-th write to a file whose name contains
    ``name_part`` (writes to other files go through); returns the list of failed file names."""
    real = _io._write_all
    seen, failed = [0], []

    def write(fd, data):
        name = os.path.basename(os.readlink(f"/proc/self/fd/{fd}"))
        if name_part in name:
            seen[0] += 1
            if seen[0] > after:
                failed.append(name)
                real(fd, data[: len(data) // 2])  # half of it reached the disk, as on a filling disk
                raise exc or OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd, data)

    monkeypatch.setattr(_io, "_write_all", write)
    return failed


def _temps(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def _comparable(records):
    """Records without their timings and finishing times (which differ between runs)."""
    out = {r["key"]: {k: v for k, v in r.items() if k not in ("cpu_time", "wall_time", "finished")}
           for r in records}
    return json.loads(json.dumps(out, allow_nan=True, sort_keys=True).replace("NaN", '"nan"'))


# -- locks -------------------------------------------------------------------------------------
@pytest.mark.fault("stability", "`--force` run started while another process runs on the same file",
                   "refused: `being written by another run (pid N`; the first run finishes untouched, "
                   "bit-for-bit equal to an uninterrupted run")
def test_a_second_stability_writer_is_refused_and_the_first_runs_on(tmp_path):
    out = tmp_path / "run.h5"
    # 0.05 s per solve call, ~40 calls: the child runs for about 2 s
    proc = _child(
        "from test_study_fakes import FakeBackend\nfrom validation import stability as S\n"
        f"S.run_stability({PARAMS_SRC}, {str(out)!r}, backend=FakeBackend(delay=0.05), progress=False, plot=False)\n"
    )
    try:
        _wait_for(lambda: out.exists() and (tmp_path / "run.h5.lock").exists(), proc, "the first checkpoint")
        held = rf"being written by another run \(pid {proc.pid}, lock file .*run.h5.lock"
        with pytest.raises(_io.Locked, match=held):
            S.run_stability(PARAMS, out, force=True, backend=FakeBackend(), progress=False, plot=False)
        assert proc.poll() is None  # the first run is still going
        assert proc.wait(DEADLINE) == 0
    finally:
        _kill(proc)
    first = S.read_run(out)
    assert first["attrs"]["status"] == "finished"
    full = S.run_stability(PARAMS, tmp_path / "full.h5", backend=FakeBackend(), progress=False, plot=False)
    _same_run(full, first)
    # the lock file of the finished (dead) holder stays and is harmless: the next writer gets the lock
    assert (tmp_path / "run.h5.lock").read_text().strip() == str(proc.pid)
    again = S.run_stability(PARAMS, out, force=True, backend=FakeBackend(), progress=False, plot=False)
    _same_run(full, again)


@pytest.mark.fault("study", "a second `liegauge study --force` on a folder another process holds",
                   "refused with exit 2: `being written by another run (pid N`; nothing in the folder changes")
def test_a_second_study_on_a_held_folder_is_refused(no_plots, tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(), progress=False)
    files = lambda: {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != ".lock"}  # noqa: E731
    before = files()
    (tmp_path / "small.toml").write_text(SMALL_TOML)
    monkeypatch.setattr(study_tasks, "StudyBackend", FakeBackend)
    holder = _lock_holder(out)
    try:
        code = cli_main(["study", "--config", str(tmp_path / "small.toml"), "--out", str(out), "--force",
                         "--workers", "1", "--no-progress"])
    finally:
        _kill(holder)
    err = capsys.readouterr().err
    assert code == 2
    assert f"being written by another run (pid {holder.pid}" in err
    assert files() == before
    assert not list(out.glob("previous-*"))


@pytest.mark.heyoka
@pytest.mark.fault("reference", "`liegauge reference build` of a file another process is building",
                   "refused with exit 2 before integrating: `being written by another run (pid N`; the file is "
                   "untouched")
def test_a_second_reference_build_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LIEGAUGE_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "ref.h5"
    assert cli_main(["reference", "build", "rigid_symmetric_top", "--n-samples", "5", "--t-end", "1",
                     "--out", str(out)]) == 0
    before = out.read_bytes()
    holder = _lock_holder(out)
    try:
        code = cli_main(["reference", "build", "rigid_symmetric_top", "--n-samples", "7", "--t-end", "1",
                         "--out", str(out)])
    finally:
        _kill(holder)
    assert code == 2
    assert f"being written by another run (pid {holder.pid}" in capsys.readouterr().err
    assert out.read_bytes() == before


# -- kills -------------------------------------------------------------------------------------
@pytest.mark.fault("stability", "SIGKILL in the middle of writing a checkpoint (half the temporary file written)",
                   "the run file still holds the previous checkpoint; the next `--resume` removes the "
                   "left-over temporary file and finishes bit-for-bit")
def test_a_kill_mid_checkpoint_write_leaves_the_last_checkpoint(tmp_path):
    out = tmp_path / "cut.h5"
    # the child kills itself with SIGKILL half-way through its 4th write of the run file
    proc = _child(
        "import os, signal\nfrom test_study_fakes import FakeBackend\nfrom validation import _io, stability as S\n"
        "real, n = _io._write_all, [0]\n"
        "def write(fd, data):\n"
        "    if '.cut.h5.' in os.readlink(f'/proc/self/fd/{fd}'):\n"
        "        n[0] += 1\n"
        "        if n[0] == 4:\n"
        "            real(fd, data[: len(data) // 2]); os.kill(os.getpid(), signal.SIGKILL)\n"
        "    real(fd, data)\n"
        "_io._write_all = write\n"
        "S.FLUSH_SECONDS = float('inf')\n"  # checkpoints at the multiples of 200 only (not after a slow import)
        f"S.run_stability({PARAMS_SRC}, {str(out)!r}, backend=FakeBackend(), progress=False, plot=False)\n"
    )
    assert proc.wait(DEADLINE) == -signal.SIGKILL
    left = _temps(tmp_path)
    assert len(left) == 1 and left[0].startswith(".cut.h5.")  # the torn temporary file, never the run file
    cut = S.read_run(out)
    assert cut["step"] == 400 and cut["attrs"]["status"] == "running"  # writes: step 0, 200, 400, (600 torn)
    res = S.run_stability(PARAMS, out, resume=True, backend=FakeBackend(), progress=False, plot=False)
    assert _temps(tmp_path) == []
    full = S.run_stability(PARAMS, tmp_path / "full.h5", backend=FakeBackend(), progress=False, plot=False)
    _same_run(full, res)


@pytest.mark.fault("study", "SIGKILL of a running `study` process, then the same study again",
                   "the finished tasks are reused (not rerun), the rest run, and the records equal an "
                   "uninterrupted study's")
def test_a_killed_study_resumes(no_plots, tmp_path, monkeypatch):
    out = tmp_path / "s"
    # 0.2 s per solve call, 2 calls per task (a warm-up and the run) for the first task of a
    # method, 1 after: 6 tasks take about 2 s; the kill comes after 2 records
    proc = _child(
        "from test_study_fakes import FakeBackend\nfrom validation import study\n"
        f"study.run_study(study.parse_config({SMALL!r}), {str(out)!r}, workers=1, "
        "backend=FakeBackend(delay=0.2), progress=False)\n"
    )
    store = engine.TaskStore(out / "tasks.jsonl")
    try:
        _wait_for(lambda: len(store.load()) >= 2, proc, "two finished tasks")
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(DEADLINE) == -signal.SIGKILL
    finally:
        _kill(proc)
    first = store.load()
    assert 2 <= len(first) < 6
    calls = tmp_path / "calls.txt"
    monkeypatch.setattr(study.tasks, "MIN_TIMING", 0.0)  # one solve call per timed task: the count below
    res = study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(calls_file=calls),
                          progress=False)
    again = {r["key"]: r for r in res["records"]}
    assert len(again) == 6 and all(again[k]["finished"] == r["finished"] for k, r in first.items())
    assert count_calls(calls) <= (6 - len(first)) + 2  # the missing tasks, plus at most one warm-up per method
    full = study.run_study(study.parse_config(SMALL), tmp_path / "full", workers=1, backend=FakeBackend(),
                           progress=False)
    assert _comparable(res["records"]) == _comparable(full["records"])
    assert (out / "results.csv").read_text() != "" and _temps(out) == []


@pytest.mark.fault("study", "SIGKILL in the middle of writing `results.csv`",
                   "`results.csv` stays the previous complete file; the next run removes the temporary file "
                   "and rewrites it")
def test_a_kill_mid_output_write_leaves_the_previous_output(no_plots, tmp_path):
    out = tmp_path / "s"
    study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(), progress=False)
    before = (out / "results.csv").read_bytes()
    proc = _child(
        "import os, signal\nfrom test_study_fakes import FakeBackend\nfrom validation import _io, study\n"
        "real = _io._write_all\n"
        "def write(fd, data):\n"
        "    if '.results.csv.' in os.readlink(f'/proc/self/fd/{fd}'):\n"
        "        real(fd, data[: len(data) // 2]); os.kill(os.getpid(), signal.SIGKILL)\n"
        "    real(fd, data)\n"
        "_io._write_all = write\n"
        f"study.run_study(study.parse_config({SMALL!r}), {str(out)!r}, workers=1, backend=FakeBackend(), "
        "progress=False)\n"
    )
    assert proc.wait(DEADLINE) == -signal.SIGKILL
    assert (out / "results.csv").read_bytes() == before
    assert [n for n in _temps(out) if n.startswith(".results.csv.")]
    study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(), progress=False)
    assert _temps(out) == [] and (out / "results.csv").read_bytes().count(b"\n") == before.count(b"\n")


@pytest.mark.fault("study", "a torn last line in `tasks.jsonl` (a record cut short by a kill)",
                   "the next record is appended on a line of its own; the torn line is skipped, counted and "
                   "reported, and only that task runs again")
def test_a_torn_line_never_costs_the_next_record(no_plots, tmp_path, capsys):
    store = engine.TaskStore(tmp_path / "t.jsonl")
    store.append({"key": "a", "status": "success"})
    with open(store.path, "a") as f:
        f.write('{"key": "b", "stat')  # the kill came here
    store.append({"key": "c", "status": "success"})
    assert sorted(store.load()) == ["a", "c"] and store.skipped == 1
    # through the study: a torn record of a real task is run again and reported
    out = tmp_path / "s"
    study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(), progress=False)
    lines = (out / "tasks.jsonl").read_text().splitlines()
    (out / "tasks.jsonl").write_text("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2])
    calls = tmp_path / "calls.txt"
    res = study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(calls_file=calls),
                          progress=False)
    assert res["skipped_records"] == 1 and res["n_run"] == 1 and len(res["records"]) == 6
    assert "skipped 1 unparsable line(s)" in capsys.readouterr().err
    assert len(engine.TaskStore(out / "tasks.jsonl").load()) == 6


# -- a full disk -------------------------------------------------------------------------------
@pytest.mark.fault("stability", "no space left on device at a checkpoint write (injected `OSError(ENOSPC)`)",
                   "stops with `no space left on device`, the file and `step 400 ... is intact`, no temporary "
                   "file left; `--resume` afterwards finishes bit-for-bit")
def test_a_full_disk_stops_a_stability_run_with_the_checkpoint_intact(tmp_path, monkeypatch):
    out = tmp_path / "cut.h5"
    monkeypatch.setattr(S, "FLUSH_SECONDS", float("inf"))  # checkpoints at the multiples of 200 only
    failed = _failing_write(monkeypatch, ".cut.h5.", after=3)  # writes: step 0, 200, 400, then 600 fails
    with pytest.raises(_io.OutputError) as e:
        S.run_stability(PARAMS, out, backend=FakeBackend(), progress=False, plot=False)
    msg = str(e.value)
    assert failed and "no space left on device" in msg and str(out) in msg
    assert "last checkpoint" in msg and "step 400 of 1500) is intact" in msg and "--resume" in msg
    assert _temps(tmp_path) == []
    monkeypatch.undo()
    assert S.read_run(out)["step"] == 400
    res = S.run_stability(PARAMS, out, resume=True, backend=FakeBackend(), progress=False, plot=False)
    full = S.run_stability(PARAMS, tmp_path / "full.h5", backend=FakeBackend(), progress=False, plot=False)
    _same_run(full, res)


@pytest.mark.fault("study", "no space left on device appending to `tasks.jsonl`, then writing `results.csv` "
                   "(injected `OSError(ENOSPC)`), through `liegauge study`",
                   "exit 1 with the file, `no space left on device` and `finished tasks ... are kept`; the "
                   "previous `results.csv` is unchanged; the same command afterwards completes reusing them")
def test_a_full_disk_stops_a_study_clearly_and_it_resumes(no_plots, tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    (tmp_path / "small.toml").write_text(SMALL_TOML)
    monkeypatch.setattr(study_tasks, "StudyBackend", FakeBackend)
    argv = ["study", "--config", str(tmp_path / "small.toml"), "--out", str(out), "--workers", "1", "--no-progress"]
    with monkeypatch.context() as m:
        _failing_write(m, "tasks.jsonl", after=3)
        assert cli_main(argv) == 1
    err = capsys.readouterr().err
    assert "tasks.jsonl" in err and "no space left on device" in err and "finished tasks recorded" in err
    assert "Traceback" not in err
    kept = engine.TaskStore(out / "tasks.jsonl").load()
    assert len(kept) == 3  # the three records before the full disk; the torn fourth is skipped
    assert cli_main(argv) == 0
    capsys.readouterr()
    before = (out / "results.csv").read_bytes()
    with monkeypatch.context() as m:
        _failing_write(m, ".results.csv.", after=0)
        assert cli_main(argv) == 1  # every task is reused; the outputs are written again
    err = capsys.readouterr().err
    assert "results.csv" in err and "no space left on device" in err and "(the previous file is unchanged)" in err
    assert (out / "results.csv").read_bytes() == before and _temps(out) == []
    assert cli_main(argv) == 0
    assert len(engine.TaskStore(out / "tasks.jsonl").load()) == 6


@pytest.mark.heyoka
@pytest.mark.fault("reference", "no space left on device writing a reference (injected `OSError(ENOSPC)`)",
                   "exit 1: `could not write the reference ... no space left on device (the previous file is "
                   "unchanged)`; the old reference loads; no temporary file left")
def test_a_full_disk_keeps_the_previous_reference(tmp_path, monkeypatch, capsys):
    from validation import reference

    monkeypatch.setenv("LIEGAUGE_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "ref.h5"
    reference.build("rigid_symmetric_top", n_samples=5, t_end=1.0, out=out)
    before = out.read_bytes()
    _failing_write(monkeypatch, ".ref.h5.", after=0)
    assert cli_main(["reference", "build", "rigid_symmetric_top", "--n-samples", "7", "--t-end", "1",
                     "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "could not write the reference rigid_symmetric_top.double" in err and "no space left on device" in err
    assert "(the previous file is unchanged)" in err
    monkeypatch.undo()
    assert out.read_bytes() == before and _temps(tmp_path) == []
    assert len(reference.load(out).t) == 5


def _can_mount_tmpfs():
    if not shutil.which("unshare"):
        return False
    r = subprocess.run(["unshare", "-rm", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                       capture_output=True, timeout=20)
    return r.returncode == 0


@pytest.mark.fault("stability", "a real full filesystem (a 1 MiB tmpfs filled up) under `liegauge stability --resume`",
                   "exit 1 with `no space left on device` and the intact checkpoint named (no segfault); with "
                   "space freed, `--resume` finishes bit-for-bit")
def test_a_real_full_tmpfs_stops_a_stability_run_cleanly(tmp_path):
    if not _can_mount_tmpfs():
        pytest.skip("no private mount namespace with a tmpfs here (unshare -rm / mount tmpfs refused)")
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    report = tmp_path / "report.json"
    body = f"""
import contextlib, io, json, os, shutil
from test_study_fakes import FakeBackend
from validation import stability as S
from validation.cli import main
S.Backend = FakeBackend  # the CLI's backend: the fake integrator
S.FLUSH_SECONDS = float('inf')  # checkpoints at the multiples of 200 only
mnt, out = {str(mnt)!r}, {str(mnt / 'run.h5')!r}
p = {PARAMS_SRC}
try:
    S.run_stability(p, out, backend=FakeBackend(), progress=False, plot=False, interrupt_after=1)
except S.Interrupted:
    pass
size = os.path.getsize(out)
fd = os.open(os.path.join(mnt, 'filler'), os.O_WRONLY | os.O_CREAT)  # fill the disk to the last byte
try:
    while True:
        os.write(fd, b'x' * 4096)
except OSError:
    pass
os.close(fd)
full = os.path.getsize(os.path.join(mnt, 'filler'))
os.truncate(os.path.join(mnt, 'filler'), full - size // 2)  # room for half a run file
argv = ['stability', '--case', 'rigid', '--method', 'FStrang', '--h', '0.05', '--steps', '1500',
        '--ensemble', '3', '--checkpoint-every', '200', '--out', out, '--resume', '--no-progress']
err = io.StringIO()
with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
    code1 = main(argv)
step1 = S.read_run(out)['step']
temps = [n for n in os.listdir(mnt) if n.endswith('.tmp')]
os.unlink(os.path.join(mnt, 'filler'))
with contextlib.redirect_stdout(io.StringIO()):
    code2 = main(argv)
shutil.copy(out, {str(tmp_path / 'resumed.h5')!r})
rep = dict(size=size, code1=code1, err=err.getvalue(), step1=step1, temps=temps, code2=code2)
json.dump(rep, open({str(report)!r}, 'w'))
"""
    script = f"import sys; sys.path[:0] = [{HERE!r}, {ROOT!r}]\n" + body
    r = subprocess.run(["unshare", "-rm", "sh", "-c", 'mount -t tmpfs -o size=1m tmpfs "$0" && exec "$1" -c "$2"',
                        str(mnt), sys.executable, script], cwd=ROOT, capture_output=True, text=True, timeout=DEADLINE)
    assert r.returncode == 0, r.stderr[-2000:]
    rep = json.loads(report.read_text())
    assert rep["code1"] == 1, rep
    assert "no space left on device" in rep["err"] and "step 200 of 1500) is intact" in rep["err"], rep["err"]
    assert rep["step1"] == 200 and rep["temps"] == []
    assert rep["code2"] == 0
    full = S.run_stability(PARAMS, tmp_path / "full.h5", backend=FakeBackend(), progress=False, plot=False)
    _same_run(full, S.read_run(tmp_path / "resumed.h5"))


# -- study --force, duplicates, all failed -----------------------------------------------------
@pytest.mark.fault("study", "`--force` with a typo in the new config",
                   "exit 2 naming the key; `tasks.jsonl` and every output of the old study kept byte for byte")
def test_force_with_a_bad_config_loses_nothing(no_plots, tmp_path, monkeypatch, capsys):
    out = tmp_path / "s"
    study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(), progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    monkeypatch.setattr(study_tasks, "StudyBackend", FakeBackend)
    (tmp_path / "typo.toml").write_text(SMALL_TOML.replace('"FStrang"', '"FStrnag"'))
    assert cli_main(["study", "--config", str(tmp_path / "typo.toml"), "--out", str(out), "--force",
                     "--workers", "1", "--no-progress"]) == 2
    assert "experiment[0].methods: unknown method 'FStrnag'" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert not list(out.glob("previous-*"))


@pytest.mark.fault("study", "`--force` on a folder with finished work",
                   "the previous results are moved into `previous-<timestamp>/` (said on stderr), byte for byte; "
                   "nothing is deleted")
def test_force_moves_the_previous_results_aside(no_plots, tmp_path, capsys):
    out = tmp_path / "s"
    study.run_study(study.parse_config(SMALL), out, workers=1, backend=FakeBackend(), progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != ".lock"}
    capsys.readouterr()
    res = study.run_study(study.parse_config(SMALL), out, workers=1, force=True, backend=FakeBackend(),
                          progress=False)
    moved = res["moved_to"]
    assert moved is not None and moved.parent == out and moved.name.startswith("previous-")
    assert f"moved the previous results of {out} to {moved}" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in moved.iterdir()} == before
    assert len((out / "tasks.jsonl").read_text().splitlines()) == 6  # the new run's own records


@pytest.mark.fault("study", "an experiment listing a method (or an h) twice",
                   "refused: `key experiment[0].'methods' of experiment 'rigid:convergence' lists 'FRK4' more "
                   "than once`")
def test_a_method_listed_twice_is_refused():
    cfg = copy.deepcopy(SMALL)
    cfg["experiment"][0]["methods"] = ["FRK4", "FStrang", "FRK4"]
    twice = r"experiment\[0\]\.'methods' of experiment 'rigid:convergence' lists 'FRK4' more than once"
    with pytest.raises(study.ConfigError, match=twice):
        study.parse_config(cfg)
    cfg = copy.deepcopy(SMALL)
    cfg["experiment"][0]["h"] = [0.1, 0.05, 0.1]
    with pytest.raises(study.ConfigError, match=r"'h' of experiment 'rigid:convergence' lists '0.1' more than once"):
        study.parse_config(cfg)


@pytest.mark.fault("study", "a study whose every task fails",
                   "exit 1: `every one of the 3 tasks failed`; a study with some failed tasks exits 0 and says "
                   "`k of N failed`")
def test_a_study_whose_every_task_fails_exits_nonzero(no_plots, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(study_tasks, "StudyBackend", FakeBackend)
    (tmp_path / "bad.toml").write_text(SMALL_TOML.replace('["FRK4", "FStrang"]', '["FDiverge"]'))
    assert cli_main(["study", "--config", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "bad"),
                     "--workers", "1", "--no-progress"]) == 1
    cap = capsys.readouterr()
    assert "3 of 3 failed" in cap.out and "every one of the 3 tasks failed" in cap.err
    (tmp_path / "some.toml").write_text(SMALL_TOML.replace('["FRK4", "FStrang"]', '["FRK4", "FDiverge"]'))
    assert cli_main(["study", "--config", str(tmp_path / "some.toml"), "--out", str(tmp_path / "some"),
                     "--workers", "1", "--no-progress"]) == 0
    assert "3 of 6 failed" in capsys.readouterr().out


# -- clear errors instead of tracebacks --------------------------------------------------------
@pytest.mark.fault("stability", "`--checkpoint-every 0` (and `-5`, `x`)",
                   "exit 2: `--checkpoint-every must be a positive whole number of steps` naming `--steps = 1500`")
@pytest.mark.parametrize("bad", ["0", "-5", "x"])
def test_checkpoint_every_zero_names_steps(bad, capsys):
    assert cli_main(["stability", "--case", "rigid", "--method", "FStrang", "--h", "0.05", "--steps", "1500",
                     "--checkpoint-every", bad, "--out", "unused.h5", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "--checkpoint-every must be a positive whole number of steps" in err and "--steps = 1500" in err
    assert f"got {bad!r}" in err
    with pytest.raises(S.StabilityError, match=r"--checkpoint-every must be a positive integer \(K >= --steps = 10"):
        S.RunParams("rigid", "FStrang", 0.1, 10, checkpoint_every=0).check()


@pytest.mark.fault("stability", "`--out` naming a folder",
                   "the run is written to `<folder>/rigid-FStrang-h0.05-N300.h5` (said in the output)")
def test_stability_out_folder_gets_the_default_name(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(S, "Backend", FakeBackend)
    assert cli_main(["stability", "--case", "rigid", "--method", "FStrang", "--h", "0.05", "--steps", "300",
                     "--checkpoint-every", "100", "--out", str(tmp_path), "--no-progress"]) == 0
    path = tmp_path / "rigid-FStrang-h0.05-N300.h5"
    assert f"run written to {path}" in capsys.readouterr().out
    assert S.read_run(path)["step"] == 300


@pytest.mark.fault("CLI", "an unwritable `--out` (study, stability; a path under a regular file)",
                   "a clear error naming `--out`, the path and `cannot create the folder`, no traceback")
def test_unwritable_out_is_a_clear_error(no_plots, tmp_path, monkeypatch, capsys):
    # as root every permission check passes, so "unwritable" is a path that cannot be a folder
    (tmp_path / "file").write_text("")
    bad = tmp_path / "file" / "sub"
    monkeypatch.setattr(study_tasks, "StudyBackend", FakeBackend)
    monkeypatch.setattr(S, "Backend", FakeBackend)
    (tmp_path / "small.toml").write_text(SMALL_TOML)
    assert cli_main(["study", "--config", str(tmp_path / "small.toml"), "--out", str(bad), "--workers", "1",
                     "--no-progress"]) == 1
    err = capsys.readouterr().err
    assert f"--out '{bad}': cannot create the folder: Not a directory" in err and "Traceback" not in err
    assert cli_main(["stability", "--case", "rigid", "--method", "FStrang", "--h", "0.05", "--steps", "30",
                     "--out", str(bad / "run.h5"), "--no-progress"]) == 1
    assert f"--out '{bad}': cannot create the folder: Not a directory" in capsys.readouterr().err


@pytest.mark.heyoka
@pytest.mark.fault("reference",
                   "`reference build --out DIR`, an unwritable `--out` and an unwritable `$LIEGAUGE_CACHE`",
                   "DIR gets `NAME.FP.h5`; the unwritable ones exit 1 naming `--out` / `$LIEGAUGE_CACHE`, the path "
                   "and why (`not a folder`, `cannot create the folder`)")
def test_reference_build_out_folder_and_unwritable_places(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LIEGAUGE_CACHE", str(tmp_path / "cache"))
    args = ["reference", "build", "rigid_symmetric_top", "--n-samples", "5", "--t-end", "1"]
    (tmp_path / "refs").mkdir()
    assert cli_main(args + ["--out", str(tmp_path / "refs")]) == 0
    assert f"-> {tmp_path / 'refs' / 'rigid_symmetric_top.double.h5'}" in capsys.readouterr().out
    (tmp_path / "file").write_text("")
    assert cli_main(args + ["--out", str(tmp_path / "file" / "x.h5")]) == 1
    err = capsys.readouterr().err
    assert f"--out '{tmp_path / 'file'}': not a folder (a file of that name exists)" in err
    monkeypatch.setenv("LIEGAUGE_CACHE", str(tmp_path / "file"))
    assert cli_main(args) == 1
    err = capsys.readouterr().err
    assert f"$LIEGAUGE_CACHE='{tmp_path / 'file'}'" in err and "cannot create the folder: Not a directory" in err


@pytest.mark.fault("study", "a malformed `--scheduler` (`foo`, `tcp://10.0.0.5:abc`, `http://x:1`, `tcp://:8786`, "
                   "`127.0.0.1:99999`)",
                   "exit 2 before anything runs: `--scheduler '...'` with the form allowed (`[SCHEME://]HOST:PORT`)")
@pytest.mark.parametrize("bad", ["foo", "tcp://10.0.0.5:abc", "http://x:1", "tcp://:8786", "127.0.0.1:99999"])
def test_malformed_scheduler_is_a_clear_error(bad, tmp_path, capsys):
    assert cli_main(["study", "--out", str(tmp_path / "s"), "--scheduler", bad, "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"--scheduler {bad!r}" in err and "[SCHEME://]HOST:PORT" in err
    assert not (tmp_path / "s").exists()
    with pytest.raises(ValueError, match="--scheduler"):
        list(engine.run_tasks(len, [{"n": 1}], scheduler=bad, progress=False))
