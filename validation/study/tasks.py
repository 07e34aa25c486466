"""The study's tasks: the plan (every experiment × method × setting is one task, a JSON spec
hashed by :func:`validation.engine.task_key`), running one task (integrators or heyoka, timed,
scored against the reference), and running them all on a local process pool or a dask
cluster with ``DIR/tasks.jsonl`` as the resume record (:func:`run_study`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import pathlib
import sys
import time

import numpy as np

from .. import _io, engine
from ..analysis import invariant_errors
from ..stability import Backend, case_model, case_state0, perturb, status_name
from . import longtime
from .config import DEFAULT_CONFIG, ConfigError, config_hash
from .report import analyse, write_outputs

#: bump when a task's computation changes, so old records are not reused
TASK_VERSION = 2  # 2: timings are batches of back-to-back runs lasting >= MIN_TIMING (a record of 1 is re-run)
#: shortest timed batch (s): a run is repeated back to back until its batch lasts this long, and
#: the time of a run is the batch's mean.  Measured on this project's 2-core machine under load
#: (load average 4.6-4.9, other sessions' test suites running) on the quick study's rigid-body RK4
#: run at h = 0.1 (0.49 ms of CPU a run), as the spread of the CPU time per run around its median:
#: single runs p10 -7 %, p90 +63 %, max +199 % (the timer itself resolves 1 ns and costs 0.4 us a
#: call: the noise is the machine's other work); batches of >= 0.1 s -5 % / +9 % / +20 %; batches
#: of >= 0.2 s -3 % / +3 % / +5 %, and the minimum over 3 such batches varied by 5 %.
MIN_TIMING = 0.2


# -- the seam to integrators / cases / references ----------------------------------------------
class StudyBackend(Backend):
    """:class:`validation.stability.Backend` plus the reference library and heyoka."""

    def load_reference(self, name):
        from validation import reference

        return reference.load(name)

    def reference_names(self):
        from validation import reference

        return list(reference.list())

    def build_reference(self, case, fp, n_samples):
        from validation import reference

        return reference.build(case, fp=fp, n_samples=n_samples)

    def score(self, sol, ref):
        from validation import reference

        return reference.score(sol, ref)

    def heyoka_run(self, case, y0, times, tol):
        """(chart states (n_times, n_state), Taylor steps) of a heyoka double-precision run of the
        case's primary reference system (``validation.heyoka_models.system_for``) from ``y0``,
        sampled at ``times`` by heyoka's dense output, at tolerance ``tol`` with high accuracy."""
        from validation import heyoka_models as hm

        system = _HEYOKA_SYSTEMS.get(case.name)
        if system is None:
            system = hm.system_for(case_model(case), getattr(case, "form", None), "double")
            _HEYOKA_SYSTEMS[case.name] = system
        state0 = system.system_state0(y0)
        grid = np.concatenate([[0.0], np.asarray(times, dtype=float)])
        try:
            run = hm.integrate(system, state0, grid, tol=tol, high_accuracy=True)
        except hm.IntegrationError as e:
            raise HeyokaFailure(str(e)) from None
        return system.model_states(run.Y[1:]), run.n_steps


    def heyoka_build(self, case, tol, cold=False):
        """A :class:`HeyokaHandle`: heyoka's double-precision integrator of the case's primary
        reference system at tolerance ``tol`` (high accuracy), built — LLVM-compiled — once, so
        that the long-time runs and their timings advance it without compiling again.
        ``cold=True`` compiles with heyoka's in-memory and on-disk caches of compiled code off
        (the disk cache is restored after), so that timing the build measures the compilation a
        first run pays, not a cache hit (measured: 0.6–2.8 s against ~0.02 s from the cache)."""
        import heyoka as hy

        from validation import heyoka_models as hm

        system = _HEYOKA_SYSTEMS.get(case.name)
        if system is None:
            system = hm.system_for(case_model(case), getattr(case, "form", None), "double")
            _HEYOKA_SYSTEMS[case.name] = system
        state0 = system.system_state0(case_state0(case))
        if not cold:
            return HeyokaHandle(system, system.integrator(state0, tol, high_accuracy=True))
        disk = hy.llvm_state.get_diskcache_enabled()
        hy.llvm_state.set_diskcache_enabled(False)
        hy.llvm_state.clear_memcache()
        try:
            ta = system.integrator(state0, tol, high_accuracy=True)
        finally:
            hy.llvm_state.set_diskcache_enabled(disk)
        return HeyokaHandle(system, ta)


class HeyokaHandle:
    """A built heyoka integrator of a reference system (``StudyBackend.heyoka_build``): the
    long-time kind's view of heyoka (validation.study.longtime)."""

    def __init__(self, system, ta):
        self.system, self.ta = system, ta

    def state0(self, y0):
        """heyoka's initial state (float64) for the model state ``y0``."""
        return np.asarray(self.system.system_state0(y0), dtype=float)

    def advance(self, state, t0, times):
        """(heyoka states at ``times`` (n, d), Taylor steps) from ``state`` at ``t0``, by dense output;
        :class:`validation.study.longtime.RunFailure` if heyoka stops before the last time."""
        from validation import heyoka_models as hm

        grid = np.concatenate([[float(t0)], np.asarray(times, dtype=float)])
        try:
            run = hm.integrate(self.system, np.asarray(state, dtype=float), grid, ta=self.ta)
        except hm.IntegrationError as e:
            raise longtime.RunFailure(str(e)) from None
        return np.asarray(run.Y[1:], dtype=float), run.n_steps

    def model_states(self, Y):
        return self.system.model_states(Y)


class HeyokaFailure(RuntimeError):
    """heyoka stopped before the last sample time."""


#: heyoka systems by case name (per process: building one is symbolic work)
_HEYOKA_SYSTEMS: dict = {}


@dataclasses.dataclass
class Sampled:
    """A solution sampled at given times, in the shape ``reference.score`` takes (like integrators.Solution)."""

    t: np.ndarray
    states: np.ndarray
    model: object = None
    status: str = "success"
    message: str = ""


# -- planning ----------------------------------------------------------------------------------
HEYOKA = "heyoka"


def _is_adaptive(methods, name):
    return name == HEYOKA or bool(getattr(methods[name], "adaptive", False))


def _declared_order(methods, name):
    if name == HEYOKA:
        return None
    return getattr(methods[name], "order", None)


def _ref_hash(ref):
    meta = getattr(ref, "meta", {}) or {}
    for k in ("hash", "content_hash", "sha256"):
        if k in meta:
            return str(meta[k])
    return None


def _reference_times(ref, t_end, n_samples, hs):
    """About ``n_samples`` equally strided reference sample times in (0, t_end], ending at the last
    one, keeping only times that every step size in ``hs`` divides (so fixed steps land on them)."""
    t = np.asarray(ref.t, dtype=float)
    t = t[(t > 0) & (t <= t_end * (1 + 1e-12))]
    for h in hs:
        n = t / h
        t = t[np.abs(n - np.round(n)) <= 1e-9 * np.maximum(n, 1)]
    if len(t) == 0:
        return t
    stride = max(1, len(t) // n_samples)
    return t[len(t) - 1 :: -stride][::-1]


def plan(cfg: dict, backend) -> tuple[list, list]:
    """Check a config against the catalogues and return (tasks, experiments).

    A task is a JSON spec ``{"experiment", "spec"}`` where "spec" alone is hashed.  Raises
    ConfigError for unknown cases or methods (listing the valid ones), missing ``h`` / ``tol``,
    step sizes that cannot reach t_end in ``max_steps`` steps, and references that do not cover
    the experiment.
    """
    methods = backend.methods()
    valid = list(methods) + [HEYOKA]
    tasks, exps = [], []
    refs = {}
    for i, ex in enumerate(cfg["experiment"]):
        where = f"experiment[{i}]"
        try:
            case = backend.get_case(ex["case"])
        except (KeyError, ValueError, LookupError) as e:
            names = ", ".join(backend.case_names()) or "(see `liegauge reference list`)"
            raise ConfigError(f"{where}.case: unknown case {ex['case']!r}; valid cases: {names}. ({e})") from None
        bad = [m for m in ex["methods"] if m not in valid]
        if bad:
            raise ConfigError(f"{where}.methods: unknown method {bad[0]!r}; valid methods: {', '.join(valid)}")
        t_end = ex["t_end"] if ex["t_end"] is not None else float(case.t_end)
        pm = ex["per_method"]
        fixed = [m for m in ex["methods"] if not _is_adaptive(methods, m)]
        adaptive = [m for m in ex["methods"] if _is_adaptive(methods, m)]
        lacking = [m for m in fixed if not ex["h"] and m not in pm]
        if lacking:
            raise ConfigError(f"{where}.h: the fixed-step methods {', '.join(lacking)} need step sizes 'h'")
        lacking = [m for m in adaptive if not ex["tol"] and m not in pm]
        if lacking:
            raise ConfigError(f"{where}.tol: the adaptive methods {', '.join(lacking)} need tolerances 'tol'")
        settings = {m: pm.get(m, ex["tol"] if m in adaptive else ex["h"]) for m in ex["methods"]}
        all_h = sorted({h for m in fixed for h in settings[m]}, reverse=True)
        if fixed and ex["kind"] != "longtime":  # a longtime run's budget is per chunk (longtime.plan_experiment)
            for h in all_h:
                n = math.ceil(t_end / h - 1e-9)
                if h > t_end:
                    raise ConfigError(f"{where}.h: h = {h:g} is longer than t_end = {t_end:g}")
                if n > cfg["max_steps"]:
                    raise ConfigError(
                        f"{where}.h: h = {h:g} needs {n} steps to reach t_end = {t_end:g}, more than "
                        f"max_steps = {cfg['max_steps']}; raise max_steps or use a larger h"
                    )
        info = {"index": i, "name": ex["name"], "kind": ex["kind"], "case": ex["case"], "t_end": t_end,
                "methods": list(ex["methods"]), "h": all_h, "tol": ex["tol"], "ensemble": ex["ensemble"],
                "settings": settings,
                "declared": {m: _declared_order(methods, m) for m in ex["methods"]},
                "adaptive": {m: _is_adaptive(methods, m) for m in ex["methods"]}}
        base = {"v": TASK_VERSION, "kind": ex["kind"], "case": ex["case"], "t_end": t_end,
                "timing_repeats": cfg["timing_repeats"], "max_steps": cfg["max_steps"]}
        if ex["kind"] == "longtime":  # its runs are chunked: validation.study.longtime, not tasks here
            if ex["case"] not in refs:
                refs[ex["case"]] = _get_reference(case, cfg, backend, where)
            try:
                info["longtime"] = longtime.plan_experiment(ex, where, cfg, t_end, settings, info["adaptive"],
                                                            refs[ex["case"]], _ref_hash(refs[ex["case"]]))
            except ValueError as e:
                raise ConfigError(str(e)) from None
            exps.append(info)
            continue
        if ex["kind"] == "convergence":
            if ex["case"] not in refs:
                refs[ex["case"]] = _get_reference(case, cfg, backend, where)
            ref = refs[ex["case"]]
            t_ref = float(np.max(ref.t))
            if t_end > t_ref * (1 + 1e-12):
                raise ConfigError(
                    f"{where}.t_end: the reference of {ex['case']!r} covers t <= {t_ref:g}, not t_end = {t_end:g}"
                )
            times = _reference_times(ref, t_end, ex["n_samples"], all_h)
            if len(times) < 3:
                raise ConfigError(
                    f"{where}.h: fewer than 3 of the reference's sample times in (0, {t_end:g}] are whole "
                    f"multiples of every h in {all_h}; use step sizes that divide the reference's spacing "
                    f"({float(np.median(np.diff(np.asarray(ref.t, float)))):g})"
                )
            base.update(times=[float(x) for x in times], error=ex["error"], reference=_ref_hash(ref))
            info["t_end"] = float(times[-1])
        else:
            t_min = ex["t_min"] if ex["t_min"] is not None else t_end / 1e4
            if t_min >= t_end:
                raise ConfigError(f"{where}.t_min: t_min = {t_min:g} must be below t_end = {t_end:g}")
            base.update(n_samples=ex["n_samples"], t_min=t_min, ensemble=ex["ensemble"])
        for m in ex["methods"]:
            for s in settings[m]:
                spec = dict(base, method=m, **({"tol": s} if info["adaptive"][m] else {"h": s}))
                tasks.append({"experiment": ex["name"], "spec": spec})
        exps.append(info)
    return tasks, exps


def _get_reference(case, cfg, backend, where):
    try:
        return backend.load_reference(case.name)
    except Exception as e:  # noqa: BLE001 - not in the library yet: build it
        first = e
    print(f"reference for {case.name!r} not in the library ({first}); building it "
          f"(fp = {cfg['reference_fp']}, {cfg['reference_samples'] or 'the case default'} samples)", file=sys.stderr)
    try:
        return backend.build_reference(case, cfg["reference_fp"], cfg["reference_samples"])
    except Exception as e:  # noqa: BLE001
        raise ConfigError(f"{where}.case: no reference for {case.name!r} and building one failed: {e}") from e


# -- one task ----------------------------------------------------------------------------------
_WARM: set = set()
_REFS: dict = {}


def _stat(stats, name):
    if stats is None:
        return 0
    if isinstance(stats, dict):
        return int(stats.get(name, 0) or 0)
    return int(getattr(stats, name, 0) or 0)


def integrate(backend, model, y0, times, method, h=None, tol=None, max_steps=None):
    """States at ``times`` (increasing, > 0) from ``y0`` at t = 0: one ``solve`` with
    ``save_at = times`` (fixed steps land on them exactly: :func:`plan` makes them multiples of h;
    adaptive methods keep one controller over the whole run).  Returns a dict (states
    (n_times, ...), steps, rejected, status, message, n_done = samples reached, implementation).
    """
    y = np.asarray(y0, dtype=float)
    times = np.asarray(times, dtype=float)
    out = np.full((len(times),) + y.shape, np.nan)
    res = {"states": out, "steps": 0, "rejected": 0, "status": "success", "message": "", "n_done": 0,
           "implementation": "numpy"}
    kw = {"max_steps": int(max_steps)} if max_steps else {}
    if h is None:
        kw.update(rtol=tol, atol=tol)
    else:
        kw.update(h=h)
    sol = backend.solve(model, y, float(times[-1]), method=method, save_at=times, **kw)
    stats = getattr(sol, "stats", None)
    if isinstance(stats, dict) and stats.get("fast_path"):
        res["implementation"] = str(stats["fast_path"]).split(" ")[0]  # "numba (rigid kernels)" -> "numba"
    elif isinstance(stats, dict) and stats.get("rhs") == "numba":
        res["implementation"] = "numba rhs"  # scipy's stepper on the compiled right-hand side
    res["steps"] = _stat(stats, "steps")
    res["rejected"] = _stat(stats, "rejected")
    st = status_name(sol)
    if st != "success":
        res["status"], res["message"] = st, str(getattr(sol, "message", ""))
    st_t = np.asarray(sol.t, dtype=float)
    sts = np.asarray(sol.states, dtype=float)
    for i, t in enumerate(times):  # the saved times are copies of the requested ones
        j = np.flatnonzero(np.abs(st_t - t) <= 1e-12 * max(1.0, abs(t)))
        if len(j) == 0:
            break
        out[i] = sts[j[0]]
        res["n_done"] = i + 1
    return _check_finite(res, times)


def _check_finite(res, times):
    """Cut the samples at the first non-finite state (a run can blow up without NaN checks)."""
    st = res["states"][: res["n_done"]]
    if not len(st):
        return res
    bad = ~np.all(np.isfinite(st.reshape(len(st), -1)), axis=1)
    if np.any(bad):
        i = int(np.argmax(bad))
        res["n_done"] = i
        if res["status"] == "success":
            res["status"], res["message"] = "diverged", f"NaN or inf in the state by t = {times[i]:g}"
    return res


def _run_heyoka(backend, case, y0, times, tol):
    y0 = np.asarray(y0, dtype=float)
    members = y0 if y0.ndim == 2 else y0[None]
    try:
        res = [backend.heyoka_run(case, m, times, tol) for m in members]
    except HeyokaFailure as e:
        return {"states": np.full((len(times),) + y0.shape, np.nan), "steps": 0, "rejected": 0,
                "status": "diverged", "message": str(e), "n_done": 0}
    states = np.stack([np.asarray(r[0], dtype=float) for r in res], axis=1)
    if y0.ndim == 1:
        states = states[:, 0]
    return {"states": states, "steps": int(sum(r[1] for r in res)), "rejected": 0, "status": "success",
            "message": "", "n_done": len(times), "implementation": "heyoka"}


def _run_once(backend, case, y0, times, spec):
    if spec["method"] == HEYOKA:
        return _run_heyoka(backend, case, y0, times, spec["tol"])
    return integrate(backend, case_model(case), y0, times, spec["method"], h=spec.get("h"), tol=spec.get("tol"),
                     max_steps=spec.get("max_steps"))


def _sample_times(spec):
    if spec["kind"] == "convergence":
        return np.asarray(spec["times"], dtype=float)
    t = np.geomspace(spec["t_min"], spec["t_end"], spec["n_samples"])
    if "h" in spec:  # whole numbers of steps, at least one
        n = np.unique(np.maximum(np.round(t / spec["h"]), 1).astype(np.int64))
        t = n * spec["h"]
    return t


def run_task(spec: dict, backend=None) -> dict:
    """Run one task (a spec made by :func:`plan`) and return its record (JSON-serialisable)."""
    backend = backend or StudyBackend()
    case = backend.get_case(spec["case"])
    model = case_model(case)
    y0 = case_state0(case)
    if spec.get("ensemble", 1) > 1:
        y0 = perturb(model, y0, spec["ensemble"], seed=0)
    times = _sample_times(spec)
    warm = (spec["case"], spec["method"], y0.ndim, spec.get("tol") if spec["method"] == HEYOKA else None)
    if warm not in _WARM:  # the first call compiles (numba / LLVM): keep that out of the timing
        _run_once(backend, case, y0, np.array([_warm_t(spec, times)]), spec)
        _WARM.add(warm)
    best, spent = None, 0.0
    for _ in range(spec["timing_repeats"]):
        # one batch: the run repeated back to back until the batch lasts MIN_TIMING; the time of a
        # run is the batch's mean, and the fastest of timing_repeats batches is kept.  A run so long
        # that the batches so far have lasted timing_repeats * MIN_TIMING is far above the noise:
        # more batches would only cost (the quick study's slowest run takes seconds).
        runs = 0
        c0, w0 = time.process_time(), time.perf_counter()
        while True:
            res = _run_once(backend, case, y0, times, spec)
            runs += 1
            wall = time.perf_counter() - w0
            if wall >= MIN_TIMING or res["status"] != "success":
                break
        spent += wall
        cpu, wall = (time.process_time() - c0) / runs, wall / runs
        best = (cpu, wall) if best is None else (min(best[0], cpu), min(best[1], wall))
        if res["status"] != "success" or spent >= spec["timing_repeats"] * MIN_TIMING:
            break
    rec = {"status": res["status"], "message": res["message"], "steps": res["steps"],
           "implementation": res.get("implementation", ""),
           "rejected": res["rejected"], "cpu_time": best[0], "wall_time": best[1],
           "t": times[: res["n_done"]].tolist()}
    states = res["states"][: res["n_done"]]
    errors = {}
    if res["n_done"]:
        inv0 = model.invariants(y0)
        for key, v in invariant_errors(model, states, inv0).items():
            v = np.asarray(v, dtype=float)
            errors[key] = (np.sqrt(np.mean(v**2, axis=1)) if v.ndim == 2 else v).tolist()
        if spec["kind"] == "convergence":
            ref = _REFS.get(spec["case"])
            if ref is None:
                ref = _REFS[spec["case"]] = backend.load_reference(spec["case"])
            sc = backend.score(Sampled(t=times[: res["n_done"]], states=states, model=model), ref)
            arrays = {}
            for key, v in sc.items():
                if key == "t" or isinstance(v, str):
                    continue
                v = np.asarray(v, dtype=float)
                if v.ndim == 1 and len(v) == res["n_done"]:
                    arrays[key] = v
                    errors[f"ref_{key}"] = v.tolist()
            keys = _error_keys(spec.get("error", "auto"), arrays)
            rec["error_key"] = "+".join(keys)
            rec["error"] = float(np.max([arrays[k] for k in keys])) if keys else float("nan")
    rec["errors"] = errors
    rec["max"] = {k: (float(np.max(v)) if len(v) else float("nan")) for k, v in errors.items()}
    if res["status"] != "success" and spec["kind"] == "convergence":
        rec["error"] = float("nan")  # a run that did not reach t_end has no global error
    return rec


def _warm_t(spec, times):
    return spec["h"] * 2 if "h" in spec else min(times[0], 1e-3 * spec["t_end"])


#: "auto" global error: ‖ξ − ξ_ref‖_F for Riemann ellipsoids (chart-free); else the largest of
#: the group distance of R and the relative errors of L and the axes that the score provides
AUTO_ERROR = (("xi",), ("R", "L", "axes"))


def _error_keys(choice, arrays):
    if choice != "auto":
        if choice not in arrays:
            raise KeyError(f"error = {choice!r} is not a key of reference.score; it has {', '.join(arrays)}")
        return [choice]
    for group in AUTO_ERROR:
        keys = [k for k in group if k in arrays]
        if keys:
            return keys
    return []


def _task_func(spec, backend=None):
    """The task function handed to the engine (module level, so worker processes can import it)."""
    return run_task(spec, backend)


# -- the command -------------------------------------------------------------------------------
#: the files a study writes into its folder (besides the plots, :data:`PLOT_GLOBS`); ``--force``
#: moves these aside into ``previous-<timestamp>/``
STUDY_FILES = ("study.json", "tasks.jsonl", "tasks.csv", "results.csv", "results.h5", "summary.json", "report.md",
               "longtime.csv")
PLOT_GLOBS = ("convergence_*.png", "work_precision_*.png", "long_*.png", "longtime_*.png")


def _study_files(out_dir):
    files = [out_dir / n for n in STUDY_FILES if (out_dir / n).exists()]
    for g in PLOT_GLOBS:
        files += sorted(out_dir.glob(g))
    return files


def _move_aside(out_dir):
    """Move the previous study's files into a new ``out_dir/previous-<timestamp>/``; returns it."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    dest = out_dir / f"previous-{stamp}"
    i = 1
    while dest.exists():
        i += 1
        dest = out_dir / f"previous-{stamp}-{i}"
    try:
        dest.mkdir()
        for f in _study_files(out_dir):
            f.replace(dest / f.name)
    except OSError as e:
        raise _io.OutputError(f"--force: could not move the previous results of {out_dir} into {dest}: "
                              f"{e.strerror or e}; nothing was deleted") from None
    return dest


def run_study(cfg, out_dir, *, workers=None, scheduler=None, resume=False, force=False, backend=None,
              progress=True, config_path=None, chunk_limit=None) -> dict:
    """Run a study (a checked config) into ``out_dir``; returns dict(report, records, analysis, ...).

    The study holds an exclusive lock on its folder (``out_dir/.lock``, :func:`validation._io.exclusive`)
    for the whole run: a second study on the same folder is refused, naming the holder's pid.  The
    config is planned (every case, method, step size and reference checked) before anything in the
    folder changes; ``force`` then moves the previous study's files into ``previous-<timestamp>/``
    (``moved_to`` in the result) — nothing is deleted.  Every output is replaced atomically.
    ``chunk_limit`` (tests): the long-time runs advance at most that many chunks, then
    :class:`validation.study.longtime.Interrupted` is raised (their chunks stay recorded).
    """
    backend = backend or StudyBackend()
    out_dir = pathlib.Path(out_dir)
    _io.ensure_dir(out_dir, "--out")
    if scheduler:
        engine.check_scheduler_address(scheduler)
    with _io.exclusive(out_dir, what="study folder", arg="--out"):
        for name in STUDY_FILES:  # temporaries of killed writers
            _io.remove_stale_temps(out_dir / name)
        for f in out_dir.glob(".*.png.*.tmp"):
            f.unlink(missing_ok=True)
        if (out_dir / "results.h5.tmp").is_file():  # the fixed temporary name of older versions
            (out_dir / "results.h5.tmp").unlink()
        return _run_study(cfg, out_dir, workers, scheduler, resume, force, backend, progress, config_path,
                          chunk_limit)


def _run_study(cfg, out_dir, workers, scheduler, resume, force, backend, progress, config_path, chunk_limit=None):
    meta_path = out_dir / "study.json"
    store = engine.TaskStore(out_dir / "tasks.jsonl")
    h = config_hash(cfg)
    previous = store.load()
    if meta_path.exists():
        try:
            old = json.loads(meta_path.read_text())
        except (OSError, json.JSONDecodeError):
            old = {}
        if old.get("config_hash") != h and not (force or resume):
            raise ConfigError(
                f"{out_dir} holds a different study ({old.get('name', '?')!r}, config hash "
                f"{old.get('config_hash')}); pass --resume to reuse its finished tasks where they match, "
                f"--force to move them aside (into {out_dir}/previous-<timestamp>/) and start over, "
                "or choose another --out"
            )
    elif previous and not (force or resume):
        raise ConfigError(f"{out_dir} holds task records of an unknown study; pass --resume or --force")
    # everything is checked before anything in the folder changes: a typo in the config costs nothing
    tasks, exps = plan(cfg, backend)
    moved = None
    if force and (meta_path.exists() or previous or _study_files(out_dir)):
        moved = _move_aside(out_dir)
        print(f"--force: moved the previous results of {out_dir} to {moved}", file=sys.stderr)
        previous, store.skipped = {}, 0
    if store.skipped:
        print(f"{store.path}: skipped {store.skipped} unparsable line(s) (a record cut short by a kill or a "
              "full disk); those tasks run again", file=sys.stderr)
    _io.write_text(meta_path, json.dumps({"name": cfg["name"], "config_hash": h, "config": cfg,
                                          "source": str(config_path) if config_path else None}, indent=2),
                   what="study config")

    done = {k: r for k, r in previous.items() if r.get("status") not in engine.RETRY_STATUSES}
    by_key = {}
    for t in tasks:
        by_key.setdefault(engine.task_key(t["spec"]), t)
    todo = [t["spec"] for k, t in by_key.items() if k not in done]
    if done and progress:
        n_reused = len(by_key) - len(todo)
        print(f"{out_dir}: {n_reused} of {len(by_key)} tasks already finished; running {len(todo)}", file=sys.stderr)
    t0 = time.perf_counter()
    func = functools.partial(_task_func, backend=backend)
    kept = (f"the finished tasks recorded in {store.path} are kept; free space (or fix the folder) and run the "
            "same command again: it reuses them")
    try:
        for key, rec in engine.run_tasks(func, todo, workers=workers, scheduler=scheduler, progress=progress,
                                         desc=f"study {cfg['name']}"):
            rec = dict(rec, key=key, spec=by_key[key]["spec"], finished=time.strftime("%Y-%m-%dT%H:%M:%S"))
            rec.setdefault("t", [])
            rec.setdefault("errors", {})
            rec.setdefault("max", {})
            for k in ("steps", "rejected", "cpu_time", "wall_time"):
                rec.setdefault(k, 0)
            store.append(rec)
            done[key] = rec
    except _io.OutputError as e:
        raise _io.OutputError(f"study stopped: {e}; {kept}") from None
    lt_exps = [e for e in exps if e["kind"] == "longtime"]
    lt_results = {}
    if lt_exps:
        try:
            lt_results = longtime.run_experiments(lt_exps, store, done, backend, workers=workers, scheduler=scheduler,
                                                  progress=progress, chunk_limit=chunk_limit, error_keys=_error_keys)
        except _io.OutputError as e:
            raise _io.OutputError(f"study stopped: {e}; {kept}") from None
    total = time.perf_counter() - t0
    records = []
    for t in tasks:
        k = engine.task_key(t["spec"])
        records.append(dict(done[k], experiment=t["experiment"], spec=t["spec"]))
    analysis = analyse(records, exps, cfg, longtime_results=lt_results)
    where = f"dask scheduler {scheduler}" if scheduler else \
        f"{workers or engine.default_workers()} local worker process(es)"
    try:
        report_path = write_outputs(out_dir, cfg, exps, records, analysis, total, where,
                                    None if config_path in (None, DEFAULT_CONFIG) else config_path)
    except _io.OutputError as e:
        raise _io.OutputError(f"study stopped writing its outputs: {e}; {kept}") from None
    return {"report": report_path, "records": records, "analysis": analysis, "wall_time": total,
            "n_run": len(todo), "n_reused": len(by_key) - len(todo), "moved_to": moved,
            "skipped_records": store.skipped,
            # the longtime runs (not in "records": they are chunked, validation.study.longtime)
            "longtime_runs": sum(len(r["rows"]) for r in analysis.get("longtime", [])),
            "longtime_incomplete": sum(not row["complete"] for r in analysis.get("longtime", []) for row in r["rows"])}
