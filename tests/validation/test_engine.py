"""Tests of the task engine (validation/engine.py): task keys, the finished-task store, failure
capture, and that a process pool and a real dask.distributed cluster on loopback give the same
records as running in-process."""

from __future__ import annotations

import json

import numpy as np
import pytest

from test_study_fakes import FakeBackend
from validation import engine, study


def square_sum(spec):
    """A deterministic task (module level, so worker processes can import it)."""
    if spec["n"] == 3:
        raise ZeroDivisionError("task 3 fails on purpose")
    x = np.linspace(0.0, 1.0, 1000) ** spec["n"]
    return {"status": "success", "value": float(np.sum(x * x)), "n": spec["n"]}


def test_task_key_is_canonical():
    a = {"case": "rigid", "h": 0.1, "method": "RK4"}
    b = {"method": "RK4", "h": 0.1, "case": "rigid"}
    assert engine.task_key(a) == engine.task_key(b)
    assert engine.task_key(a) != engine.task_key(dict(a, h=0.05))
    assert len(engine.task_key(a)) == 16


def test_store_skips_a_partial_last_line(tmp_path):
    store = engine.TaskStore(tmp_path / "tasks.jsonl")
    store.append({"key": "a", "status": "success", "x": float("nan")})
    store.append({"key": "b", "status": "error"})
    with open(tmp_path / "tasks.jsonl", "a") as f:
        f.write('{"key": "c", "status": "succ')  # a kill in the middle of a write
    got = store.load()
    assert sorted(got) == ["a", "b"] and np.isnan(got["a"]["x"])
    store.clear()
    assert store.load() == {}


def test_a_failing_task_becomes_a_record_and_the_others_run():
    recs = dict(engine.run_tasks(square_sum, [{"n": n} for n in range(1, 6)], workers=1, progress=False))
    assert len(recs) == 5
    bad = recs[engine.task_key({"n": 3})]
    assert bad["status"] == "error" and "ZeroDivisionError: task 3 fails on purpose" in bad["message"]
    assert sum(r["status"] == "success" for r in recs.values()) == 4


def test_process_pool_equals_in_process():
    specs = [{"n": n} for n in range(1, 7)] + [{"n": 1}]  # a duplicate spec runs once
    serial = dict(engine.run_tasks(square_sum, specs, workers=1, progress=False))
    pool = dict(engine.run_tasks(square_sum, specs, workers=2, progress=False))
    assert len(serial) == 6
    assert serial == pool  # bitwise: the same numpy on the same machine


def test_workers_must_be_positive():
    with pytest.raises(ValueError, match="workers must be >= 1"):
        list(engine.run_tasks(square_sum, [{"n": 1}], workers=0, progress=False))


TINY = {
    "name": "tiny",
    "timing_repeats": 1,
    "energy_targets": [1e-3],
    "experiment": [
        {
            "kind": "convergence",
            "case": "rigid",
            "methods": ["FRK4", "FStrang", "FAdapt", "FDiverge"],
            "h": [0.1, 0.05, 0.025],
            "tol": [1e-6, 1e-9],
            "n_samples": 4,
        },
        {
            "kind": "long",
            "case": "rigid",
            "methods": ["FStrang"],
            "h": [0.1],
            "t_end": 20.0,
            "n_samples": 6,
            "ensemble": 2,
        },
    ],
}


def _comparable(records):
    """Everything of a record but its timings, the worker and the time it finished."""
    out = {}
    for r in records:
        out[r["key"]] = {k: v for k, v in r.items() if k not in ("cpu_time", "wall_time", "finished")}
    return json.loads(json.dumps(out, allow_nan=True, sort_keys=True).replace("NaN", '"nan"'))


def test_dask_localcluster_gives_the_local_results(tmp_path):
    distributed = pytest.importorskip("distributed", reason="the dask 'dist' extra is not installed")
    cfg = study.parse_config(TINY)
    local = study.run_study(cfg, tmp_path / "local", workers=1, backend=FakeBackend(), progress=False)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = study.run_study(
            cfg, tmp_path / "dask", scheduler=cluster.scheduler_address, backend=FakeBackend(), progress=False
        )
    # 3 fixed-step methods x 3 h, FAdapt x 2 tol, 1 long run
    assert len(remote["records"]) == len(local["records"]) == 3 * 3 + 2 + 1
    assert _comparable(remote["records"]) == _comparable(local["records"])
    assert "dask scheduler tcp://127.0.0.1" in (tmp_path / "dask" / "report.md").read_text()
    assert any(r["status"] == "diverged" for r in remote["records"])


def test_unreachable_scheduler_is_a_clear_error():
    pytest.importorskip("distributed", reason="the dask 'dist' extra is not installed")
    with pytest.raises(RuntimeError, match="cannot reach the dask scheduler at 'tcp://127.0.0.1:9'"):
        list(
            engine.run_tasks(
                square_sum, [{"n": 1}], scheduler="tcp://127.0.0.1:9", progress=False, connect_timeout="1s"
            )
        )
