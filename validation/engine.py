"""Task execution for the study: in-process, a local process pool, or a dask.distributed cluster.

A *task* is a JSON-serialisable ``dict`` (its spec); a *task function* maps a spec to a JSON-
serialisable record.  Tasks are identified by :func:`task_key`, a hash of the canonical JSON of
the spec, so the same task has the same key on every machine and in every run — that is what
lets an interrupted study resume without redoing finished tasks (:class:`TaskStore`).

Executors (all yield ``(key, record)`` in completion order, with a tqdm progress bar):

* ``workers=1``: in this process, one task after the other (no pickling; what tests use);
* ``workers=N > 1``: a ``concurrent.futures.ProcessPoolExecutor`` with the *spawn* start method
  (fork after numba/LLVM/heyoka have started threads can deadlock), each worker pinned to one
  thread so that N workers on N cores time their tasks fairly;
* ``scheduler="tcp://host:port"``: a dask.distributed cluster (the ``dist`` extra).  Workers must
  be able to import the task function (install liegauge on them).

A task function that raises does not stop the others: the exception comes back as a record with
``status = "error"`` and the message.  A worker that dies (segfault, OOM kill, lost connection)
gives ``status = "worker_lost"``; such records are *not* treated as finished by a resumed study.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import traceback
from collections.abc import Callable, Iterable, Iterator

from . import _io

#: statuses that mean the task itself never completed; a resumed study runs these again
RETRY_STATUSES = frozenset({"worker_lost"})

#: environment set in every worker before it imports numpy/numba: one thread per worker process,
#: so that per-task wall times measure one core (the study's work–precision plot compares them)
SINGLE_THREAD_ENV = {
    "NUMBA_NUM_THREADS": "1",
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}


def canonical_json(obj) -> str:
    """JSON with sorted keys and no whitespace: equal specs give equal strings."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def task_key(spec: dict) -> str:
    """16 hex digits of the SHA-256 of the spec's canonical JSON."""
    return hashlib.sha256(canonical_json(spec).encode()).hexdigest()[:16]


def default_workers() -> int:
    """The number of cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


# -- the finished-task store -------------------------------------------------------------------
class TaskStore:
    """Finished task records, one JSON line per task, appended as each task finishes.

    A process killed in the middle of a write leaves at most one partial last line.
    :meth:`append` terminates such a torn line before it writes the next record (so the torn
    line never swallows a good one), and :meth:`load` skips lines that do not parse — that task
    simply runs again — and counts them in :attr:`skipped`.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        #: unparsable lines met by the last :meth:`load`
        self.skipped = 0

    def load(self) -> dict:
        """key -> record of the finished tasks (the last record of a key wins)."""
        records = {}
        self.skipped = 0
        if not os.path.exists(self.path):
            return records
        with open(self.path, encoding="utf-8", errors="replace") as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    self.skipped += 1  # the partial line of an interrupted write
                    continue
                if isinstance(rec, dict) and "key" in rec:
                    records[rec["key"]] = rec
                else:
                    self.skipped += 1
        return records

    def append(self, record: dict) -> None:
        """Append one record (flushed and fsynced); :class:`validation._io.OutputError` if it cannot."""
        line = json.dumps(record, separators=(",", ":"), allow_nan=True)
        _io.append_line(self.path, line, what=f"record of task {record.get('key', '?')}")

    def clear(self) -> None:
        if os.path.exists(self.path):
            os.remove(self.path)


# -- running one task --------------------------------------------------------------------------
def _worker_setup():
    for k, v in SINGLE_THREAD_ENV.items():
        os.environ[k] = v


def guarded_call(func: Callable, spec: dict) -> dict:
    """``func(spec)``, with any exception turned into a record (status "error", message)."""
    try:
        rec = func(spec)
    except Exception as e:  # noqa: BLE001 - one failing task must not stop a study
        tb = traceback.extract_tb(e.__traceback__)
        where = f" (at {tb[-1].filename}:{tb[-1].lineno})" if tb else ""
        return {"status": "error", "message": f"{type(e).__name__}: {e}{where}"}
    if not isinstance(rec, dict):
        return {"status": "error", "message": f"task function returned {type(rec).__name__}, not a dict"}
    return rec


def _progress(total, desc, enabled):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="task", disable=not enabled, dynamic_ncols=True, leave=True)


# -- executors ---------------------------------------------------------------------------------
#: a dask.distributed address: [scheme://]host:port (distributed.comm's schemes)
_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")
_ADDRESS = re.compile(r"^(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):"
                      r"(?P<port>[^:]*)$")


def check_scheduler_address(address: str) -> str:
    """``address`` if it has the form of a dask scheduler address ([tcp://]HOST:PORT); else
    ``ValueError`` naming ``--scheduler``, the value and the form allowed."""
    allowed = f"expected [SCHEME://]HOST:PORT with SCHEME one of {', '.join(_SCHEMES)} and PORT in 1..65535, " \
              "e.g. tcp://10.0.0.5:8786"
    m = _ADDRESS.match(str(address)) if isinstance(address, str) else None
    if m is None:
        raise ValueError(f"--scheduler {address!r} is not a dask scheduler address; {allowed}")
    if m["scheme"] is not None and m["scheme"] not in _SCHEMES:
        raise ValueError(f"--scheduler {address!r}: unknown scheme {m['scheme']!r}; {allowed}")
    if not (m["port"].isdigit() and 1 <= int(m["port"]) <= 65535):
        raise ValueError(f"--scheduler {address!r}: port {m['port']!r} is not a number in 1..65535; {allowed}")
    return address


def run_tasks(
    func: Callable[[dict], dict],
    specs: Iterable[dict],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    desc: str = "tasks",
    connect_timeout: str = "20s",
) -> Iterator[tuple[str, dict]]:
    """Run ``func`` on every spec; yield ``(task_key(spec), record)`` as tasks finish.

    ``func`` must be a module-level function (picklable by reference) for the pool and dask.
    Specs with equal keys are run once.
    """
    todo = {}
    for spec in specs:
        todo.setdefault(task_key(spec), spec)
    if not todo:
        return
    if scheduler:
        check_scheduler_address(scheduler)
        yield from _run_dask(func, todo, scheduler, progress, desc, connect_timeout)
        return
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    if workers == 1 or len(todo) == 1:
        yield from _run_serial(func, todo, progress, desc)
    else:
        yield from _run_pool(func, todo, min(workers, len(todo)), progress, desc)


def _run_serial(func, todo, progress, desc):
    with _progress(len(todo), desc, progress) as bar:
        for key, spec in todo.items():
            rec = guarded_call(func, spec)
            bar.update(1)
            yield key, rec


def _run_pool(func, todo, workers, progress, desc):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_worker_setup)
    try:
        futures = {pool.submit(guarded_call, func, spec): key for key, spec in todo.items()}
        with _progress(len(todo), desc, progress) as bar:
            for fut in as_completed(futures):
                key = futures[fut]
                try:
                    rec = fut.result()
                except BrokenProcessPool as e:
                    rec = {"status": "worker_lost", "message": f"a worker process died: {e}"}
                except Exception as e:  # noqa: BLE001 - e.g. an unpicklable result
                    rec = {"status": "error", "message": f"{type(e).__name__}: {e}"}
                bar.update(1)
                yield key, rec
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    else:
        pool.shutdown(wait=True)


def _run_dask(func, todo, address, progress, desc, connect_timeout):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RuntimeError(
            "--scheduler needs dask.distributed: pip install 'liegauge[dist]' (or dask[distributed])"
        ) from None
    import uuid

    try:
        client = Client(address, timeout=connect_timeout)
    except (OSError, TimeoutError) as e:
        raise RuntimeError(f"cannot reach the dask scheduler at {address!r}: {e}") from None
    except (ValueError, TypeError, AssertionError) as e:  # distributed's own parse of the address
        raise RuntimeError(f"--scheduler {address!r} is not a usable dask scheduler address: "
                           f"{type(e).__name__}: {e}") from None
    token = uuid.uuid4().hex[:8]
    try:
        client.run(_worker_setup)
        keys = list(todo)
        futures = client.map(
            guarded_call,
            [func] * len(keys),
            [todo[k] for k in keys],
            key=[f"liegauge-{k}-{token}" for k in keys],
        )
        by_future = {f.key: k for f, k in zip(futures, keys)}
        with _progress(len(keys), desc, progress) as bar:
            for fut in as_completed(futures):
                key = by_future[fut.key]
                try:
                    rec = fut.result()
                except Exception as e:  # noqa: BLE001 - e.g. KilledWorker
                    rec = {"status": "worker_lost", "message": f"{type(e).__name__}: {e}"}
                bar.update(1)
                yield key, rec
    finally:
        client.close()
