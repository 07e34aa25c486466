"""Long-time work–precision (issue 12): the study kind ``longtime``.

Where structure pays is long spans at modest accuracy, so this kind measures, for each case and
method (fixed-step methods at their h, adaptive methods and heyoka at their tolerances), the
**cost per unit of simulated time** against

(a) the maximum relative energy error over [0, t_end],
(b) the Casimir error (the larger of the |L|² and |C|² errors),
(c) the drifts ‖L_lab − L_lab,0‖/‖L_lab,0‖ and ‖K − K₀‖/‖K₀‖ (:func:`validation.analysis.invariant_errors`),
(d) the global error against the case's (real128) reference on the shorter span [0, ref_t_end]
    (``reference.score``; the key chosen as for the convergence kind, ``error = "auto"``),

and extrapolates each error to the horizons (10⁶, 10⁸) from its fitted growth law
(:func:`validation.analysis.fit_growth_law`: bounded, √t or t, the least squared log-residual wins).

Three kinds of work, all recorded in the study's task store (``DIR/tasks.jsonl``)
------------------------------------------------------------------------------------
* **Chunked runs.**  A run advances from t = 0 to t_end in chunks whose boundaries are fixed by
  the run's spec alone (``chunk`` time units; for a fixed step a whole number of steps), so an
  interrupted and resumed run walks the same chunks from the same states, and a fixed-step run
  is bit-for-bit the uninterrupted one (as :mod:`validation.stability`).  The errors are sampled
  at ``samples_per_decade`` log-spaced times per decade from ``t_min`` (plus every chunk end).
  Each finished chunk is one record ``{"run": spec, "chunk": i}`` appended at once (by the worker
  that ran it, through :class:`validation.engine.TaskStore`, i.e. :func:`validation._io.append_line`)
  with its end state and the maxima so far; a study run again continues every run from its last
  recorded chunk.  A chunk is identified without t_end (:func:`chunk_spec`; the sample grid
  t_min·10^(k/samples_per_decade) does not depend on it either), so a study whose t_end is
  raised (say from 10⁴ to 10⁶), run with ``--resume`` on the same folder, continues every run
  from where the shorter one ended.  (On a dask cluster the workers cannot reach the folder: their chunk records
  come back with the task and are appended by the study, so a kill there loses the runs in flight.)
  Adaptive methods restart their step-size controller at each chunk boundary (heyoka keeps its
  integrator and restarts its step); chunks of 10³ time units make that a ≤ 1e-3 effect on cost.
* **Global-error runs**: one run per method and setting over [0, ref_t_end], sampled at
  log-spaced sample times of the reference that every step size divides.
* **Timing**: one task per experiment, run after every chunk has finished and *serially* (one
  process, the other cores idle), so that the costs are one run's and their ratios are
  meaningful.  heyoka's integrator is built (LLVM-compiled, with heyoka's caches of compiled
  code off: what a first run pays) before anything is timed and its build time reported apart;
  every method warms up (numba compiles) untimed; then each method's
  span is grown (at least doubled each time) until one batch lasts ≥ ``min_batch`` s (0.2 s: above the noise of a loaded
  2-core machine), and the batches are repeated ``timing_repeats`` times round-robin over the
  methods (interleaved, so a change of machine load hits all alike).  The cost is the fastest
  batch's wall time over its span (s per unit time), from the initial state.

Targets: for each horizon H and energy-error target ε, the cheapest method and setting whose
extrapolated energy error at H is ≤ ε, its cost, the ratio to the next cheapest method (another
method's cheapest setting that meets ε), and heyoka's cheapest tolerance that meets it with its
ratio to the cheapest structure-preserving run.
"""

from __future__ import annotations

import math
import time
import types

import numpy as np

from .. import engine
from ..analysis import extrapolate_error, fit_growth_law, invariant_errors, pareto_front
from ..stability import case_model, case_state0, status_name

#: bump when the computation of a chunk, a global-error run or a timing changes
LT_VERSION = 1
HEYOKA = "heyoka"
#: the metrics of the report, in order: key -> (label, where the history comes from)
METRICS = {
    "energy": "relative energy error",
    "casimir": "Casimir error (max of |L|², |C|²)",
    "L_lab": "L_lab drift ‖L_lab − L_lab,0‖/‖L_lab,0‖",
    "kelvin": "Kelvin's K drift ‖K − K₀‖/‖K₀‖",
    "global": "global error against the reference",
}
#: global-error samples: about this many log-spaced reference sample times in (0, ref_t_end]
REF_SAMPLES = 24


class Interrupted(RuntimeError):
    """Raised by :func:`run_experiments` when the test hook ``chunk_limit`` stopped runs early."""


class RunFailure(RuntimeError):
    """A run (heyoka, or a backend's own) stopped before the end of its chunk."""


# -- planning ------------------------------------------------------------------------------------
def _is_heyoka(run):
    return run["method"] == HEYOKA


def _setting(run):
    return ("tol", run["tol"]) if "tol" in run else ("h", run["h"])


def sample_times(run):
    """The log-spaced sample times t_min·10^(k/samples_per_decade) ≤ t_end of a run (for a fixed
    step rounded to whole numbers of steps, at least one), as (times, steps or None).  The grid
    does not depend on t_end, so a longer run shares every chunk of a shorter one (see
    :func:`chunk_key`); every chunk end is sampled too (:func:`chunk_layout`)."""
    t_min, t_end, spd = run["t_min"], run["t_end"], run["samples_per_decade"]
    k = np.arange(int(math.floor(spd * math.log10(t_end / t_min) + 1e-9)) + 1)
    t = t_min * 10.0 ** (k / spd)
    if "h" in run:
        steps = np.unique(np.maximum(np.round(t / run["h"]), 1).astype(np.int64))
        return steps * run["h"], steps
    return t, None


def chunk_layout(run) -> list:
    """The chunks of a run: dicts t0, t1 and the sample times in (t0, t1] (t1 included); for a
    fixed step also n0, n1 and the sample step counts.  Fixed by the spec alone: chunk i ends at
    (i + 1)·chunk (a whole number of steps), the last at t_end."""
    t_end, chunk = run["t_end"], run["chunk"]
    times, steps = sample_times(run)
    if "h" in run:
        h = run["h"]
        n_end = int(math.ceil(t_end / h - 1e-9))
        k = max(1, int(round(chunk / h)))
        ends = list(range(k, n_end, k)) + [n_end]
        out, n0 = [], 0
        for n1 in ends:
            s = steps[(steps > n0) & (steps < n1)]
            s = np.append(s, n1).astype(np.int64)
            out.append({"t0": n0 * h, "t1": n1 * h, "n0": n0, "n1": n1, "steps": s.tolist(),
                        "times": (s * h).tolist()})
            n0 = n1
        return out
    n_chunks = max(1, int(math.ceil(t_end / chunk - 1e-9)))
    ends = [min(t_end, (i + 1) * chunk) for i in range(n_chunks)]
    out, t0 = [], 0.0
    for t1 in ends:
        s = times[(times > t0) & (times < t1 * (1 - 1e-12))]
        out.append({"t0": t0, "t1": t1, "times": np.append(s, t1).tolist()})
        t0 = t1
    return out


def _ref_times(ref, t_end, hs, n):
    """About ``n`` log-spaced sample times of the reference in (0, t_end] that every h divides."""
    t = np.asarray(ref.t, dtype=float)
    t = t[(t > 0) & (t <= t_end * (1 + 1e-12))]
    for h in hs:
        q = t / h
        t = t[np.abs(q - np.round(q)) <= 1e-9 * np.maximum(q, 1)]
    if len(t) <= n:
        return t
    want = np.geomspace(t[0], t[-1], n)
    idx = np.unique([int(np.argmin(np.abs(t - w))) for w in want])
    return t[idx]


def plan_experiment(ex, where, cfg, t_end, settings, adaptive, ref, ref_hash) -> dict:
    """The runs, global-error runs and the timing task of one longtime experiment (what
    ``validation.study.tasks.plan`` stores as ``info["longtime"]``).  Raises ``ValueError`` with
    the key named for a setting the experiment cannot use (the caller turns it into ConfigError)."""
    chunk = ex["chunk"] if ex["chunk"] is not None else t_end / 10
    t_min = ex["t_min"] if ex["t_min"] is not None else min(1.0, t_end / 100)
    if t_min >= t_end:
        raise ValueError(f"{where}.t_min: t_min = {t_min:g} must be below t_end = {t_end:g}")
    t_ref = float(np.max(ref.t))
    ref_t_end = min(ex["ref_t_end"] if ex["ref_t_end"] is not None else t_ref, t_end)
    if ref_t_end > t_ref * (1 + 1e-12):
        raise ValueError(f"{where}.ref_t_end: the reference of {ex['case']!r} covers t <= {t_ref:g}, "
                         f"not ref_t_end = {ref_t_end:g}")
    for m in ex["methods"]:
        if adaptive[m]:
            continue
        for h in settings[m]:
            if h > chunk:
                raise ValueError(f"{where}.h: h = {h:g} is longer than a chunk ({chunk:g}; key 'chunk')")
            n = int(round(chunk / h))
            if n > cfg["max_steps"]:
                raise ValueError(f"{where}.chunk: a chunk of {chunk:g} takes {n} steps of h = {h:g}, more than "
                                 f"max_steps = {cfg['max_steps']}; use a shorter chunk or raise max_steps")
    base = {"v": LT_VERSION, "kind": "longtime", "case": ex["case"], "t_end": t_end, "chunk": float(chunk),
            "t_min": float(t_min), "samples_per_decade": ex["samples_per_decade"], "max_steps": cfg["max_steps"]}
    runs = []
    for m in ex["methods"]:
        for s in settings[m]:
            runs.append(dict(base, method=m, **({"tol": s} if adaptive[m] else {"h": s})))
    hs = sorted({r["h"] for r in runs if "h" in r})
    times = _ref_times(ref, ref_t_end, hs, REF_SAMPLES)
    if len(times) < 3:
        raise ValueError(f"{where}.ref_t_end: fewer than 3 of the reference's sample times in (0, {ref_t_end:g}] "
                         f"are whole multiples of every h in {hs}")
    refs = [{"v": LT_VERSION, "kind": "longtime-ref", "run": r, "times": [float(x) for x in times],
             "reference": ref_hash, "error": ex["error"]} for r in runs]
    timing = {"v": LT_VERSION, "kind": "longtime-timing", "case": ex["case"],
              "runs": [{"method": r["method"], **dict([_setting(r)])} for r in runs],
              "repeats": cfg["timing_repeats"], "min_batch": ex["min_batch"], "max_steps": cfg["max_steps"]}
    return {"runs": runs, "refs": refs, "timing": timing, "horizons": list(ex["horizons"]),
            "targets": list(ex["targets"]), "ref_t_end": float(times[-1]), "chunk": float(chunk)}


def chunk_spec(run, i, t1) -> dict:
    """What identifies chunk ``i`` (ending at ``t1``) of ``run``: the run's spec without t_end
    (the chunks before the end do not depend on it: a run extended to a longer t_end reuses every
    chunk of the shorter one), the index and the end time."""
    return {"run": {k: v for k, v in run.items() if k != "t_end"}, "chunk": i, "t1": t1}


def chunk_key(run, i, t1) -> str:
    """The task-store key of chunk ``i`` (ending at ``t1``) of ``run``."""
    return engine.task_key(chunk_spec(run, i, t1))


# -- advancing a run -----------------------------------------------------------------------------
#: per process: heyoka handles (built integrators) by (case, tol), reference by case
_HANDLES: dict = {}
_REFS: dict = {}


def _handle(backend, case, tol):
    key = (case.name, tol)
    if key not in _HANDLES:
        _HANDLES[key] = backend.heyoka_build(case, tol)
    return _HANDLES[key]


def _advance(backend, case, model, run, state, chunk, first):
    """Advance ``state`` over one chunk; returns dict(states (n, n_state) model states at the
    chunk's sample times, state (the end state: a model state, or heyoka's own for heyoka), steps,
    status, message, n_done)."""
    times = np.asarray(chunk["times"], dtype=float)
    out = {"states": None, "state": None, "steps": 0, "status": "success", "message": "", "n_done": 0}
    if _is_heyoka(run):
        hd = _handle(backend, case, run["tol"])
        try:
            Y, steps = hd.advance(np.asarray(state, dtype=float), chunk["t0"], times)
        except RunFailure as e:
            return dict(out, status="diverged", message=str(e))
        Y = np.asarray(Y, dtype=float)
        out.update(states=np.asarray(hd.model_states(Y), dtype=float), state=Y[-1], steps=int(steps),
                   n_done=len(times))
    else:
        if "h" in run:  # relative times as whole numbers of steps: exact multiples of h
            rel = (np.asarray(chunk["steps"], dtype=np.int64) - chunk["n0"]) * run["h"]
            kw = {"h": run["h"]}
        else:
            rel = times - chunk["t0"]
            kw = {"rtol": run["tol"], "atol": run["tol"]}
        if not first:  # a classical method's frames drift off SO(3) by design; that is measured
            kw["check_frames"] = False
        try:
            sol = backend.solve(model, np.asarray(state, dtype=float), float(rel[-1]), method=run["method"],
                                save_at=rel, max_steps=run["max_steps"], **kw)
        except ValueError as e:  # solve refused the state (e.g. a frame past its check)
            return dict(out, status="refused", message=f"integrators.solve refused to continue from "
                        f"t = {chunk['t0']:g}: {e}")
        st_t, sts = np.asarray(sol.t, dtype=float), np.asarray(sol.states, dtype=float)
        states = np.full((len(rel),) + np.shape(state), np.nan)
        n_done = 0
        for i, t in enumerate(rel):  # the saved times are copies of the requested ones
            j = np.flatnonzero(np.abs(st_t - t) <= 1e-12 * max(1.0, abs(t)))
            if len(j) == 0:
                break
            states[i] = sts[j[0]]
            n_done = i + 1
        stats = getattr(sol, "stats", None) or {}
        out.update(states=states, steps=int((stats.get("steps") if isinstance(stats, dict) else 0) or 0),
                   n_done=n_done)
        st = status_name(sol)
        if st != "success" or n_done < len(rel):
            out.update(status=st if st != "success" else "incomplete",
                       message=str(getattr(sol, "message", "")) or f"{n_done} of {len(rel)} samples reached")
        if n_done:
            out["state"] = states[n_done - 1]
    st = out["states"][: out["n_done"]]
    bad = ~np.all(np.isfinite(st.reshape(len(st), -1)), axis=1) if len(st) else np.zeros(0, bool)
    if np.any(bad):
        i = int(np.argmax(bad))
        out["n_done"] = i
        out["state"] = None
        if out["status"] == "success":
            out.update(status="diverged", message=f"NaN or inf in the state by t = {times[i]:g}")
    return out


def _errors(model, states, inv0):
    """Per metric key the relative errors at the states (invariant_errors), casimir_* also combined
    into "casimir" (their max)."""
    errs = {k: np.asarray(v, dtype=float) for k, v in invariant_errors(model, states, inv0).items()}
    cas = [v for k, v in errs.items() if k.startswith("casimir")]
    if cas:
        errs["casimir"] = np.max(cas, axis=0)
    return {k: v.tolist() for k, v in errs.items()}


def run_chunks(payload, backend):
    """The worker side of a run: advance from chunk ``payload["start"]`` (state ``payload["state"]``)
    to the end; append each chunk's record to the store ``payload["store"]`` (or return them)."""
    run = payload["run"]
    case = backend.get_case(run["case"])
    model = case_model(case)
    y0 = case_state0(case)
    inv0 = model.invariants(y0)
    layout = chunk_layout(run)
    start = payload["start"]
    if payload["state"] is not None:
        state = np.asarray(payload["state"], dtype=float)
    else:
        state = np.asarray(_handle(backend, case, run["tol"]).state0(y0), dtype=float) if _is_heyoka(run) else y0
    maxima = dict(payload.get("max") or {})
    store = engine.TaskStore(payload["store"]) if payload.get("store") else None
    kept, n = [], 0
    status = "success"
    for i in range(start, len(layout)):
        if payload.get("chunk_limit") is not None and n >= payload["chunk_limit"]:
            status = "interrupted"
            break
        c0, w0 = time.process_time(), time.perf_counter()
        res = _advance(backend, case, model, run, state, layout[i], first=(i == 0))
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        nd = res["n_done"]
        errors = _errors(model, res["states"][:nd], inv0) if nd else {}
        for k, v in errors.items():
            maxima[k] = max(maxima.get(k, 0.0), float(np.max(v)))
        t1 = layout[i]["t1"]
        rec = {"key": chunk_key(run, i, t1), "spec": chunk_spec(run, i, t1), "status": res["status"],
               "message": res["message"], "t": layout[i]["times"][:nd], "errors": errors, "max": dict(maxima),
               "state": None if res["state"] is None else np.asarray(res["state"], dtype=float).tolist(),
               "t_reached": layout[i]["times"][nd - 1] if nd else layout[i]["t0"], "steps": res["steps"],
               "cpu_time": cpu, "wall_time": wall,
               "finished": time.strftime("%Y-%m-%dT%H:%M:%S")}
        if store is not None:
            store.append(rec)
        else:
            kept.append(rec)
        n += 1
        if res["status"] != "success":
            status = res["status"]
            break
        state = np.asarray(res["state"], dtype=float)
    return {"status": status, "message": "", "chunks": kept, "n_run": n}


def run_reference(payload, backend, error_keys):
    """The worker side of a global-error run: [0, ref_t_end] at the reference's sample times,
    scored by ``backend.score``; the key(s) chosen by ``error_keys`` (the convergence kind's rule)."""
    run = payload["run"]
    case = backend.get_case(run["case"])
    model = case_model(case)
    y0 = case_state0(case)
    times = np.asarray(payload["times"], dtype=float)
    chunk = {"t0": 0.0, "t1": float(times[-1]), "times": times.tolist()}
    if "h" in run:
        chunk.update(n0=0, steps=np.round(times / run["h"]).astype(np.int64).tolist())
    state = np.asarray(_handle(backend, case, run["tol"]).state0(y0), dtype=float) if _is_heyoka(run) else y0
    res = _advance(backend, case, model, run, state, chunk, first=True)
    nd = res["n_done"]
    rec = {"status": res["status"], "message": res["message"], "t": times[:nd].tolist(), "error": [],
           "error_key": "", "error_max": float("nan")}
    if nd:
        ref = _REFS.get(run["case"])
        if ref is None:
            ref = _REFS[run["case"]] = backend.load_reference(run["case"])
        sol = types.SimpleNamespace(t=times[:nd], states=res["states"][:nd], model=model)
        sc = backend.score(sol, ref)
        arrays = {k: np.asarray(v, dtype=float) for k, v in sc.items()
                  if k != "t" and not isinstance(v, str) and np.ndim(v) == 1 and len(v) == nd}
        keys = error_keys(payload.get("error", "auto"), arrays)
        if keys:
            err = np.max([arrays[k] for k in keys], axis=0)
            rec.update(error=err.tolist(), error_key="+".join(keys), error_max=float(np.max(err)))
    return rec


# -- timing --------------------------------------------------------------------------------------
def _timed(fn, span):
    c0, w0 = time.process_time(), time.perf_counter()
    ok, msg = fn(span)
    return time.perf_counter() - w0, time.process_time() - c0, ok, msg


def _runner(backend, case, model, y0, r, build_times):
    """A function span -> (ok, message) that runs ``r`` from the initial state over [0, span]."""
    if r["method"] == HEYOKA:
        w0 = time.perf_counter()
        hd = backend.heyoka_build(case, r["tol"], cold=True)  # LLVM compilation, uncached: outside every timing
        build_times.append({"tol": r["tol"], "seconds": time.perf_counter() - w0})
        s0 = np.asarray(hd.state0(y0), dtype=float)

        def fn(span):
            try:
                hd.advance(s0, 0.0, np.array([span]))
            except RunFailure as e:
                return False, str(e)
            return True, ""

        return fn
    kw = {"h": r["h"]} if "h" in r else {"rtol": r["tol"], "atol": r["tol"]}

    def fn(span):
        sol = backend.solve(model, y0, span, method=r["method"], save_at=np.array([span]), **kw)
        st = status_name(sol)
        return st == "success", str(getattr(sol, "message", "")) if st != "success" else ""

    return fn


def time_runs(payload, backend):
    """The timing task of one experiment (module docstring): calibrated spans, round-robin
    repeats, the fastest batch per run.  Returns dict(status, costs, compile)."""
    case = backend.get_case(payload["case"])
    model = case_model(case)
    y0 = case_state0(case)
    min_batch, max_steps = payload["min_batch"], payload["max_steps"]
    build = []
    entries = []
    for r in payload["runs"]:
        e = {"method": r["method"], "setting": _setting(r)[0], "value": _setting(r)[1], "status": "success",
             "message": "", "walls": [], "cpus": []}
        entries.append(e)
        fn = _runner(backend, case, model, y0, r, build)
        h = r.get("h")
        span = h * max(1, round(1.0 / h)) if h else 1.0
        ok, msg = fn(span)  # warm-up: numba compiles, caches fill; not timed
        while ok:
            wall, cpu, ok, msg = _timed(fn, span)
            if not ok or wall >= min_batch:
                break
            grow = min(100.0, max(2.0, 1.5 * min_batch / max(wall, 1e-6)))
            new = span * grow
            if h:
                n = min(int(math.ceil(new / h)), max_steps)
                if n * h <= span:  # the step budget caps the span: time what it allows
                    break
                new = n * h
            span = new
        e["span"] = span
        e["fn"] = fn
        if not ok:
            e.update(status="failed", message=msg)
    for _ in range(payload["repeats"]):  # interleaved: one batch of every run per round
        for e in entries:
            if e["status"] != "success":
                continue
            wall, cpu, ok, msg = _timed(e["fn"], e["span"])
            if not ok:
                e.update(status="failed", message=msg)
                continue
            e["walls"].append(wall)
            e["cpus"].append(cpu)
    costs = []
    for e in entries:
        e.pop("fn")
        w = e["walls"]
        e["cost"] = min(w) / e["span"] if w else float("nan")
        e["cpu_cost"] = min(e["cpus"]) / e["span"] if e["cpus"] else float("nan")
        e["spread"] = max(w) / min(w) if w else float("nan")
        costs.append(e)
    return {"status": "success", "message": "", "costs": costs, "compile": build,
            "min_batch": min_batch, "repeats": payload["repeats"]}


def task_func(payload, backend=None, error_keys=None):
    """The function the engine runs (module level: picklable for worker processes)."""
    kind = payload.get("kind")
    if kind == "longtime-chunks":
        return run_chunks(payload, backend)
    if kind == "longtime-ref":
        return run_reference(payload, backend, error_keys)
    if kind == "longtime-timing":
        return time_runs(payload, backend)
    raise ValueError(f"unknown longtime task kind {kind!r}")


# -- the study side ------------------------------------------------------------------------------
def collect_chunks(run, done):
    """The consecutive finished chunk records 0, 1, … of ``run`` in ``done`` (key -> record)."""
    out = []
    for i, c in enumerate(chunk_layout(run)):
        rec = done.get(chunk_key(run, i, c["t1"]))
        if rec is None:
            break
        out.append(rec)
        if rec.get("status") != "success":
            break
    return out


def _finished(run, chunks):
    return bool(chunks) and (chunks[-1].get("status") != "success" or len(chunks) == len(chunk_layout(run)))


def run_experiments(exps, store, done, backend, *, workers=None, scheduler=None, progress=True,
                    chunk_limit=None, error_keys=None) -> dict:
    """Run what is missing of the longtime experiments ``exps`` (the plan's infos): chunked runs and
    global-error runs on the pool, then the timing tasks serially; ``done`` (key -> record, the
    task store's) is updated.  Returns {experiment name: {"runs": [...], "refs": [...], "timing": rec}}.
    ``chunk_limit`` (tests): each run advances at most that many chunks in this call, and
    :class:`Interrupted` is raised at the end, as a kill would leave it (the chunks are kept)."""
    import functools

    func = functools.partial(task_func, backend=backend, error_keys=error_keys)
    payloads, ref_keys = [], set()
    for ex in exps:
        lt = ex["longtime"]
        for run in lt["runs"]:
            chunks = collect_chunks(run, done)
            if _finished(run, chunks):
                continue
            last = chunks[-1] if chunks else None
            p = {"kind": "longtime-chunks", "run": run, "start": len(chunks),
                 "state": last["state"] if last else None, "max": last["max"] if last else {},
                 "store": None if scheduler else store.path, "chunk_limit": chunk_limit}
            payloads.append(p)
        for ref in lt["refs"]:
            k = engine.task_key(ref)
            if k not in done:
                payloads.append(dict(ref))
                ref_keys.add(k)
    interrupted = False
    failures = []
    for key, rec in engine.run_tasks(func, payloads, workers=workers, scheduler=scheduler, progress=progress,
                                     desc="longtime runs"):
        if key in ref_keys:  # a global-error run: the study appends its record
            rec = dict(rec, key=key, finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
            store.append(rec)
            done[key] = rec
            continue
        for c in rec.get("chunks", []):  # the records a remote worker could not append
            store.append(c)
        if rec.get("status") == "interrupted":
            interrupted = True
        elif rec.get("status") in ("error", "worker_lost"):
            r = next(p["run"] for p in payloads if engine.task_key(p) == key)
            failures.append(f"{r['case']} {r['method']} {'/'.join(f'{k} = {v:g}' for k, v in [_setting(r)])}: "
                            f"{rec.get('status')}: {rec.get('message', '')}")
    loaded = store.load()  # what the workers appended
    done.update({k: v for k, v in loaded.items() if k not in done})
    if interrupted:
        raise Interrupted(f"chunk_limit = {chunk_limit}: runs stopped early (their chunks are recorded)")
    timing = [ex["longtime"]["timing"] for ex in exps]
    todo = [t for t in timing if engine.task_key(t) not in done]
    for key, rec in engine.run_tasks(func, todo, workers=1, progress=progress, desc="longtime timing"):
        rec = dict(rec, key=key, finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
        store.append(rec)
        done[key] = rec
    out = {}
    for ex in exps:
        lt = ex["longtime"]
        out[ex["name"]] = {
            "runs": [collect_chunks(r, done) for r in lt["runs"]],
            "refs": [done.get(engine.task_key(r), {"status": "missing", "message": "not run"}) for r in lt["refs"]],
            "timing": done.get(engine.task_key(lt["timing"]), {"status": "missing", "costs": [], "compile": []}),
            "failures": failures,
        }
    return out


# -- analysis ------------------------------------------------------------------------------------
def _history(chunks, key):
    t, v = [], []
    for c in chunks:
        e = c.get("errors", {}).get(key)
        if e is None:
            continue
        t += c["t"][: len(e)]
        v += e
    return np.asarray(t, dtype=float), np.asarray(v, dtype=float)


def analyse(ex, result) -> dict:
    """The numbers of one longtime experiment: a row per run (cost, errors, growth laws,
    extrapolations), the Pareto frontier of each metric, the target tables."""
    lt = ex["longtime"]
    costs = {(c["method"], c["value"]): c for c in result["timing"].get("costs", [])}
    rows = []
    for run, chunks, ref in zip(lt["runs"], result["runs"], result["refs"]):
        setting, value = _setting(run)
        c = costs.get((run["method"], value), {})
        last = chunks[-1] if chunks else {}
        status = last.get("status", "missing") if chunks else "missing"
        done_all = bool(chunks) and status == "success" and len(chunks) == len(chunk_layout(run))
        if status == "success" and not done_all:  # its task raised or was lost: it continues on resume
            status = "incomplete"
        row = {"method": run["method"], "setting": setting, "value": value, "status": status,
               "message": last.get("message", ""), "t_reached": float(last.get("t_reached", 0.0)) if chunks else 0.0,
               "t_end": run["t_end"], "complete": done_all,
               "cost": float(c.get("cost", float("nan"))), "cpu_cost": float(c.get("cpu_cost", float("nan"))),
               "cost_spread": float(c.get("spread", float("nan"))), "timing_status": c.get("status", "missing"),
               "timing_message": c.get("message", ""), "batch_span": c.get("span"),
               "steps_per_time": (sum(ch.get("steps", 0) for ch in chunks) / last["t_reached"])
               if chunks and last.get("t_reached") else float("nan"),
               "run_wall_time": float(sum(ch.get("wall_time", 0.0) for ch in chunks)),
               "metrics": {}}
        for key in METRICS:
            if key == "global":
                t = np.asarray(ref.get("t", []), dtype=float)
                v = np.asarray(ref.get("error", []), dtype=float)
                span = float(t[-1]) if len(t) else float("nan")
                label = ref.get("error_key", "")
            else:
                t, v = _history(chunks, key)
                span = row["t_reached"]
                label = key
            if not len(v):
                continue
            fit = fit_growth_law(t, v)
            ok = done_all if key != "global" else ref.get("status") == "success"
            row["metrics"][key] = {
                "max": float(np.max(v)), "span": span, "key": label, "fit": fit, "complete": ok,
                "t": t.tolist(), "err": v.tolist(),
                # a run that stopped early has no extrapolation: its error is not the method's
                "at": {str(H): (extrapolate_error(fit, H) if ok else float("nan")) for H in lt["horizons"]},
            }
        rows.append(row)
    fronts = {}
    for key in METRICS:
        pts = [(i, r["cost"], r["metrics"][key]["max"]) for i, r in enumerate(rows)
               if key in r["metrics"] and r["metrics"][key]["complete"]]
        if pts:
            idx = pareto_front([p[1] for p in pts], [p[2] for p in pts])
            fronts[key] = [pts[j][0] for j in idx]
    tables = [cheapest_table(rows, H, eps) for H in lt["horizons"] for eps in lt["targets"]]
    return {"experiment": ex["name"], "case": ex["case"], "t_end": ex["t_end"], "rows": rows, "fronts": fronts,
            "tables": tables, "compile": result["timing"].get("compile", []),
            "timing_status": result["timing"].get("status"), "ref_t_end": lt["ref_t_end"],
            "horizons": lt["horizons"], "targets": lt["targets"], "failures": result.get("failures", []),
            "repeats": result["timing"].get("repeats"), "min_batch": result["timing"].get("min_batch")}


def cheapest_table(rows, horizon, target, metric="energy") -> dict:
    """For one horizon and target: every run whose extrapolated ``metric`` error at ``horizon`` is
    ≤ ``target`` (and that has a cost), cheapest first; the cheapest, the next cheapest *other
    method* and their cost ratio; heyoka's cheapest qualifying tolerance and the cheapest
    non-heyoka one with the ratio heyoka / other (> 1: the other method is cheaper)."""
    key = str(horizon)
    cands = []
    for r in rows:
        m = r["metrics"].get(metric)
        if m is None or not np.isfinite(r["cost"]):
            continue
        e = m["at"].get(key, float("nan"))
        if np.isfinite(e) and e <= target:
            cands.append({"method": r["method"], "setting": r["setting"], "value": r["value"], "cost": r["cost"],
                          "error": e})
    cands.sort(key=lambda c: c["cost"])
    best = cands[0] if cands else None
    nxt = next((c for c in cands[1:] if c["method"] != best["method"]), None) if best else None
    hey = next((c for c in cands if c["method"] == HEYOKA), None)
    other = next((c for c in cands if c["method"] != HEYOKA), None)
    met = {c["method"] for c in cands}
    return {"horizon": horizon, "target": target, "metric": metric, "ranking": cands, "cheapest": best,
            "next": nxt, "ratio": (nxt["cost"] / best["cost"]) if nxt else float("nan"),
            "heyoka": hey, "best_other": other,
            "heyoka_ratio": (hey["cost"] / other["cost"]) if hey and other else float("nan"),
            "never": sorted({r["method"] for r in rows} - met)}
