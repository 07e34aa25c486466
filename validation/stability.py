"""``liegauge stability``: long-time runs (10⁸–10⁹ steps) with streamed diagnostics, ensembles,
checkpoints and bit-for-bit resume (SPEC §7).

How a run goes
--------------
The run integrates ``N = --steps`` fixed steps of size ``h`` of one method from the case's
initial state, for an ensemble of M perturbed initial conditions at once (a batch: leading axis
M).  It calls ``integrators.solve`` repeatedly, each time from the last state, over *chunks*
whose boundaries are fixed by (N, the sample steps, the checkpoint interval K, ``CHUNK``) alone.
A resumed run therefore walks exactly the same chunks from the same states as an uninterrupted
one, and fixed-step methods make the result bit-for-bit identical.  A chunk that fails (status
``diverged``, ``chart_singular``, …) ends the run with that status and its message; so does
``solve`` refusing to restart from the last state (status ``refused``: a classical method such as
RK4 lets R drift off SO(3), and past solve's orthogonality check of its input a run cannot
continue).

Diagnostics (:func:`validation.analysis.invariant_errors`) are taken at logarithmically spaced step counts
(``samples_per_decade`` per decade, plus the last step): at most ``samples_per_decade · log10 N + 1``
samples, so memory stays bounded whatever N is.  Per member and sample: the relative energy
error ``|E − E₀|/|E₀|``, the Casimir errors ``||L|² − |L₀|²|/|L₀|²`` (and for C), the drifts
``‖L_lab − L_lab,0‖/‖L_lab,0‖`` and ``‖K − K₀‖/‖K₀‖``, and the orthogonality defect
``max ‖RᵗR − I‖_F`` over the frames; and their ensemble RMS.

The ensemble (:func:`perturb`)
------------------------------
Member j's initial state is the case's ``state0`` with every block that is not a rotation frame
(e.g. a, p, L, C of the Riemann ellipsoid; L of the rigid body) shifted by
``rel · ‖block‖ · z``, z standard normal per component, drawn from ``numpy.random.PCG64(seed)``.
The frames R, S are left exactly orthogonal.  ``rel`` (default 1e-6) only needs to decorrelate
the round-off of the members; each member's errors are measured against its own initial
invariants.

Files
-----
``RUN.h5`` (rewritten atomically at every checkpoint — built in memory, written to a unique
temporary file ``.RUN.h5.XXXX.tmp`` beside it, fsynced, then ``os.replace`` (:mod:`validation._io`) —
so a kill or a full disk never leaves a damaged file; a full disk stops the run with a message
naming the intact checkpoint, and ``--resume`` continues from it).  A run holds an exclusive lock
(``RUN.h5.lock``, holding its pid) from before it reads the file to its last write: a second run
on the same file, ``--force`` or not, is refused with the holder's pid, and the temporary files of
killed writers are removed under that lock.  ``--out`` naming a folder writes
``FOLDER/<case>-<method>-h<h>-N<steps>.h5``.

* attributes: ``format = "liegauge-stability/1"``, case, method, h, steps, ensemble, seed,
  rel_perturbation, perturbation (the text above), checkpoint_every, chunk, samples_per_decade,
  status (``running`` / ``finished`` / a solver status), message, steps_done, wall_time, created,
  versions;
* ``y0`` (M, n_state): the perturbed initial states;  ``checkpoint/state`` (M, n_state) at step
  ``checkpoint/state.attrs["step"]``;
* ``samples/step`` (n,), ``samples/t`` (n,), ``samples/<diag>`` (n, M), ``samples/<diag>_rms`` (n,);
* ``fits/<diag>``: attributes slope, t_from, t_to of the log–log fit of the RMS drift.

Checkpoints are written at every multiple of K, at the end, and at a sample boundary when more
than ``FLUSH_SECONDS`` passed since the last write; killing the process loses at most K steps.
``RUN.png`` beside it plots every invariant's RMS drift with its fitted slope.
"""

from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

from . import _io

# the fits and invariant errors are validation.analysis's (re-exported: the public names of this module)
from .analysis import FIT_DECADES, RESIDUALS, drift_fit, invariant_errors, loglog_slope  # noqa: F401

#: longest stretch handed to one ``solve`` call (steps): bounds the memory of a call and sets
#: the granularity of the progress bar.  Part of the chunk layout, so it is stored and checked.
CHUNK = 1_000_000
#: a sample boundary is also a checkpoint when the last write is older than this (seconds)
FLUSH_SECONDS = 10.0
FORMAT = "liegauge-stability/1"
PERTURBATION = (
    "member j: every non-frame block b of state0 shifted by rel*||b||*z, z ~ N(0, 1) per component "
    "from numpy.random.PCG64(seed); rotation frames unchanged"
)
#: the parameters that fix a run's result; a resume must match all of them
RUN_KEYS = ("case", "method", "h", "steps", "ensemble", "seed", "rel_perturbation", "checkpoint_every",
            "chunk", "samples_per_decade")
#: most checkpoints a run may ask for (each rewrites the file; the chunk list stays small)
MAX_CHECKPOINTS = 100_000


class StabilityError(ValueError):
    """Bad input to a stability run (unknown name, bad number, clashing output file)."""


class Interrupted(RuntimeError):
    """Raised by the test hook ``interrupt_after`` after that many checkpoints."""


# -- the seam to the rest of the project -------------------------------------------------------
class Backend:
    """What the stability runs and the study use of ``integrators`` and ``validation.cases``.

    Tests pass a fake with the same methods; it must be picklable (module-level class) so that
    study tasks can carry it to worker processes.
    """

    def solve(self, model, y0, t_end, **kw):
        import integrators

        return integrators.solve(model, y0, t_end, **kw)

    def methods(self) -> dict:
        import integrators

        return dict(integrators.METHODS)

    def get_case(self, name):
        from validation import cases

        return cases.get(name)

    def case_names(self) -> list:
        from validation import cases

        for attr in ("names", "list", "list_cases"):
            f = getattr(cases, attr, None)
            if callable(f):
                return list(f())
        for attr in ("CASES", "CATALOGUE", "catalogue"):
            d = getattr(cases, attr, None)
            if isinstance(d, dict):
                return list(d)
        return []


def case_model(case):
    """The case's model (``validation.cases.Case.make_model`` builds it from a factory)."""
    make = getattr(case, "make_model", None)
    return make() if callable(make) else case.model


def case_state0(case) -> np.ndarray:
    """The case's initial chart state as float64 (``Case.initial_state`` when it has one)."""
    init = getattr(case, "initial_state", None)
    return np.array(init() if callable(init) else case.state0, dtype=float)


def resolve_case(backend, name):
    """The case called ``name``; an unknown name raises ``StabilityError`` listing the valid ones."""
    try:
        return backend.get_case(name)
    except (KeyError, ValueError, LookupError) as e:
        valid = ", ".join(backend.case_names()) or "(see `liegauge reference list`)"
        raise StabilityError(f"unknown case {name!r}; valid cases: {valid}. ({e})") from None


def resolve_method(backend, name, fixed_step=False):
    methods = backend.methods()
    if name not in methods:
        raise StabilityError(f"unknown method {name!r}; valid methods: {', '.join(methods)}")
    m = methods[name]
    if fixed_step and getattr(m, "adaptive", False):
        fixed = [k for k, v in methods.items() if not getattr(v, "adaptive", False)]
        raise StabilityError(
            f"method {name!r} is adaptive; a stability run takes fixed steps of size h so that its chunks "
            f"resume bit-for-bit. Fixed-step methods: {', '.join(fixed)}"
        )
    return m


def status_name(sol) -> str:
    """The solution's status as a lower-case word ("success", "diverged", "chart_singular", ...)."""
    s = getattr(sol, "status", "success")
    v = getattr(s, "value", None)
    return str(v if isinstance(v, str) else getattr(s, "name", s)).lower()


def last_state(sol, batch: int | None) -> np.ndarray:
    """The final state of ``sol`` as (batch, n) (or (n,) when ``batch`` is None): ``sol.y_final``
    (integrators.Solution), else the last saved state."""
    yf = getattr(sol, "y_final", None)
    if yf is not None:
        return np.array(yf, dtype=float, copy=True)
    st = np.asarray(sol.states, dtype=float)
    nt = len(sol.t)
    if batch is None:
        return np.array(st[-1], copy=True)
    # time-first (nt, M, n) is the documented layout; accept (M, nt, n) when unambiguous
    if st.shape[0] == nt:
        return np.array(st[-1], copy=True)
    if st.ndim == 3 and st.shape[1] == nt and st.shape[0] == batch:
        return np.array(st[:, -1], copy=True)
    raise RuntimeError(f"cannot read the final ensemble state from states of shape {st.shape} with {nt} times")


# -- diagnostics -------------------------------------------------------------------------------
def perturb(model, y0, members: int, rel: float = 1e-6, seed: int = 0) -> np.ndarray:
    """(members, n_state) perturbed copies of ``y0`` (module docstring, *The ensemble*)."""
    y0 = np.asarray(y0, dtype=float)
    rng = np.random.Generator(np.random.PCG64(seed))
    ys = np.repeat(y0[None, :], members, axis=0)
    frames = set(getattr(model, "frames", ()))
    for name, (off, shape) in model.layout.items():
        if name in frames:
            continue
        size = int(np.prod(shape))
        block = y0[off : off + size]
        ys[:, off : off + size] += rel * np.linalg.norm(block) * rng.standard_normal((members, size))
    project = getattr(model, "project", None)
    if callable(project):
        # a constrained model (the incompressible ellipsoid): put the members back on the
        # constraint manifold, or every method would see the same off-manifold drift
        ys = project(ys)
    return ys


def sample_steps(n_steps: int, per_decade: int) -> np.ndarray:
    """Logarithmically spaced step counts 1 … n_steps (unique, sorted, n_steps included)."""
    k_max = int(np.floor(per_decade * np.log10(n_steps) + 1e-9))
    s = np.unique(np.round(10.0 ** (np.arange(k_max + 1) / per_decade)).astype(np.int64))
    s = s[(s >= 1) & (s <= n_steps)]
    return np.unique(np.append(s, np.int64(n_steps)))


def chunk_boundaries(n_steps: int, samples: np.ndarray, every: int, chunk: int = CHUNK) -> np.ndarray:
    """Sorted step counts at which one ``solve`` call ends: samples ∪ multiples of K and CHUNK ∪ {N}."""
    parts = [samples, np.arange(every, n_steps + 1, every, dtype=np.int64),
             np.arange(chunk, n_steps + 1, chunk, dtype=np.int64), np.array([n_steps], dtype=np.int64)]
    b = np.unique(np.concatenate(parts))
    return b[(b > 0) & (b <= n_steps)]


# -- the run -----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RunParams:
    case: str
    method: str
    h: float
    steps: int
    ensemble: int = 1
    seed: int = 0
    rel_perturbation: float = 1e-6
    checkpoint_every: int = 1_000_000
    chunk: int = CHUNK
    samples_per_decade: int = 10

    def check(self):
        if not (np.isfinite(self.h) and self.h > 0):
            raise StabilityError(f"--h must be a positive step size; got {self.h!r}")
        for name in ("steps", "ensemble", "checkpoint_every", "chunk", "samples_per_decade"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                bound = f" (K >= --steps = {self.steps} writes only at the end)" if name == "checkpoint_every" else ""
                raise StabilityError(f"--{name.replace('_', '-')} must be a positive integer{bound}; got {v!r}")
        if self.steps // self.checkpoint_every > MAX_CHECKPOINTS:
            raise StabilityError(
                f"--checkpoint-every {self.checkpoint_every} gives {self.steps // self.checkpoint_every} checkpoints "
                f"for {self.steps} steps (each rewrites the run file); use at least "
                f"{-(-self.steps // MAX_CHECKPOINTS)} steps"
            )
        if not (np.isfinite(self.rel_perturbation) and self.rel_perturbation >= 0):
            raise StabilityError(f"--perturbation must be >= 0; got {self.rel_perturbation!r}")
        return self

    def attrs(self) -> dict:
        return {k: getattr(self, k) for k in RUN_KEYS}


def _versions():
    out = {}
    for mod in ("liegauge", "integrators", "numpy", "heyoka"):
        try:
            m = __import__(mod)
            out[mod] = str(getattr(m, "__version__", "?"))
        except Exception:  # noqa: BLE001 - provenance only
            pass
    return out


def _write_run(path, params, y0, state, step, samples, status, message, wall_time, created, fits=None):
    """Replace the run file atomically (validation._io: built in memory, unique temporary file,
    fsync, ``os.replace``); an :class:`validation._io.OutputError` leaves the previous file intact."""

    def fill(f):
        f.attrs["format"] = FORMAT
        for k, v in params.attrs().items():
            f.attrs[k] = v
        f.attrs["perturbation"] = PERTURBATION
        f.attrs["status"] = status
        f.attrs["message"] = message
        f.attrs["steps_done"] = int(step)
        f.attrs["wall_time"] = float(wall_time)
        f.attrs["created"] = created
        f.attrs["written"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        for k, v in _versions().items():
            f.attrs[f"version_{k}"] = v
        f.create_dataset("y0", data=y0)
        ck = f.create_dataset("checkpoint/state", data=state)
        ck.attrs["step"] = int(step)
        g = f.create_group("samples")
        g.create_dataset("step", data=np.asarray(samples["step"], dtype=np.int64))
        g.create_dataset("t", data=np.asarray(samples["step"], dtype=np.int64) * params.h)
        for key, rows in samples["diag"].items():
            arr = np.asarray(rows, dtype=float).reshape(len(rows), params.ensemble)
            g.create_dataset(key, data=arr)
            g.create_dataset(f"{key}_rms", data=np.sqrt(np.mean(arr**2, axis=1)) if len(rows) else np.zeros(0))
        if fits:
            fg = f.create_group("fits")
            for key, fit in fits.items():
                d = fg.create_group(key)
                for k2, v2 in fit.items():
                    d.attrs[k2] = v2

    _io.write_bytes(path, _io.h5_bytes(fill), what=f"stability run file (step {int(step)})")


def read_run(path) -> dict:
    """A run file as a dict: attrs, y0, state, step, t, samples (name -> (n, M)), rms, fits."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise StabilityError(f"{path}: not a readable stability run file ({e})") from None
    with f:
        if f.attrs.get("format") != FORMAT:
            raise StabilityError(f"{path}: not a liegauge stability run (format {f.attrs.get('format')!r})")
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        g = f["samples"]
        names = [k for k in g if k not in ("step", "t") and not k.endswith("_rms")]
        out = {
            "attrs": attrs,
            "y0": f["y0"][()],
            "state": f["checkpoint/state"][()],
            "step": int(f["checkpoint/state"].attrs["step"]),
            "sample_step": g["step"][()],
            "t": g["t"][()],
            "samples": {k: g[k][()] for k in names},
            "rms": {k: g[f"{k}_rms"][()] for k in names},
            "fits": {k: dict(f["fits"][k].attrs) for k in f["fits"]} if "fits" in f else {},
        }
    return out


def default_name(params: RunParams) -> str:
    """The run file's name when ``--out`` names a folder: ``<case>-<method>-h<h>-N<steps>.h5``."""
    return f"{params.case}-{params.method}-h{params.h:g}-N{params.steps}.h5"


def resolve_out(out, params: RunParams) -> str:
    """``--out`` as a file path: a folder (existing, or written with a trailing ``/``) gets
    :func:`default_name` inside it."""
    out = os.fspath(out)
    if not out:
        raise StabilityError("--out must name a run file (RUN.h5) or a folder; got ''")
    if os.path.isdir(out) or out.endswith(os.sep) or (os.altsep and out.endswith(os.altsep)):
        return os.path.join(out, default_name(params))
    return out


def run_stability(params: RunParams, out, *, resume=False, force=False, backend=None, progress=True,
                  interrupt_after=None, plot=True) -> dict:
    """Run (or resume) a stability run into the HDF5 file ``out``; returns :func:`read_run` of it
    (plus ``path``, the file written: ``out`` itself, or :func:`default_name` in the folder ``out``).

    The run holds an exclusive lock on ``out`` (``out.lock``, :func:`validation._io.exclusive`)
    from before it looks at the file until its last write: a second run on the same file is
    refused (:class:`validation._io.Locked`, naming the holder's pid) and the first is untouched.
    A write that fails (a full disk: :class:`validation._io.OutputError`) stops the run with the
    last checkpoint intact; ``--resume`` continues from it.

    ``interrupt_after`` (tests): raise :class:`Interrupted` right after that many checkpoints
    have been written in this call, as a kill would, but at a known place.
    """
    backend = backend or Backend()
    params.check()
    out = resolve_out(out, params)
    case = resolve_case(backend, params.case)
    resolve_method(backend, params.method, fixed_step=True)
    if resume and force:
        raise StabilityError(
            "--force and --resume contradict each other: --resume continues the run in --out from its last "
            "checkpoint, --force starts it again (discarding that checkpoint); pass one of them"
        )
    _io.ensure_dir(os.path.dirname(os.path.abspath(out)), "--out")
    with _io.exclusive(out, what="stability run file", arg="--out"):
        # temporaries of killed writers of this file (and the fixed-name one of older versions)
        _io.remove_stale_temps(out)
        if os.path.isfile(f"{out}.tmp"):
            os.unlink(f"{out}.tmp")
        res = _run(params, out, case, backend, resume, force, progress, interrupt_after, plot)
    res["path"] = out
    return res


def _run(params, out, case, backend, resume, force, progress, interrupt_after, plot):
    model = case_model(case)
    M = params.ensemble
    if os.path.isdir(out):
        raise StabilityError(f"--out {out!r} is a folder; name a run file (RUN.h5)")
    exists = os.path.exists(out)
    if exists and not (resume or force):
        raise StabilityError(f"{out} exists; pass --resume to continue that run or --force to start it again")
    if resume and not exists:
        raise StabilityError(f"--resume: {out} does not exist")

    created = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    samples = {"step": [], "diag": {}}
    wall0 = 0.0
    if resume:
        run = read_run(out)
        clash = [k for k in RUN_KEYS if _differs(run["attrs"].get(k), getattr(params, k))]
        if clash:
            k = clash[0]
            raise StabilityError(
                f"--resume: {out} was run with {k} = {run['attrs'].get(k)!r}, not {getattr(params, k)!r} "
                f"(differing: {', '.join(clash)}); a resumed run must repeat the original parameters"
            )
        y0, state, step = run["y0"], run["state"], run["step"]
        created = run["attrs"].get("created", created)
        wall0 = float(run["attrs"].get("wall_time", 0.0))
        keep = run["sample_step"] <= step
        samples["step"] = list(run["sample_step"][keep])
        samples["diag"] = {k: list(v[keep]) for k, v in run["samples"].items()}
        if run["attrs"].get("status") not in ("running", "finished"):
            raise StabilityError(
                f"--resume: {out} stopped with status {run['attrs'].get('status')!r} "
                f"({run['attrs'].get('message')}); resuming would fail again — change h or the method"
            )
    else:
        y0 = case_state0(case)[None, :]
        if M > 1:  # a single run is the case itself; an ensemble is M perturbed copies
            y0 = perturb(model, y0[0], M, params.rel_perturbation, params.seed)
        state, step = np.array(y0, copy=True), 0
    #: the step of the checkpoint on disk (None: nothing of this run written yet)
    on_disk = [step if resume else None]
    try:
        return _steps_loop(params, out, model, backend, y0, state, step, samples, wall0, created, progress,
                           interrupt_after, plot, on_disk)
    except _io.OutputError as e:
        if isinstance(e, _io.Locked):
            raise
        if on_disk[0] is None:
            kept = (f"nothing of this run was written{' (the previous file is unchanged)' if exists else ''}; "
                    "free space and start it again")
        else:
            kept = (f"the last checkpoint in {out} (step {on_disk[0]} of {params.steps}) is intact; free space and "
                    "continue it with --resume")
        raise _io.OutputError(f"stability run stopped: {e}; {kept}") from None


def _steps_loop(params, out, model, backend, y0, state, step, samples, wall0, created, progress,
                interrupt_after, plot, on_disk):
    M = params.ensemble
    inv0 = model.invariants(y0)
    n = params.steps
    s_steps = sample_steps(n, params.samples_per_decade)
    s_set = set(int(s) for s in s_steps)
    bounds = chunk_boundaries(n, s_steps, params.checkpoint_every, params.chunk)

    status, message = "running", ""
    t_start = time.perf_counter()
    last_write = time.monotonic()
    written = 0
    from tqdm.auto import tqdm

    bar = tqdm(total=n, initial=step, desc=f"{params.case}/{params.method} h={params.h:g}", unit="step",
               unit_scale=True, disable=not progress, dynamic_ncols=True)
    with bar:
        if step == 0:
            _write_run(out, params, y0, state, step, samples, status, message, wall0, created)
            on_disk[0] = 0
        for b in bounds[bounds > step]:
            k = int(b) - step
            y_in = state if M > 1 else state[0]
            try:
                # continuation chunks skip the frame check: a classical method's R drifts off SO(3)
                # by design, and that drift is what the run measures
                sol = backend.solve(model, y_in, k * params.h, h=params.h, method=params.method, save_every=k,
                                    **({} if step == 0 else {"check_frames": False}))
            except ValueError as e:  # e.g. a classical method's R drifted off SO(3) past solve's input check
                status = "refused"
                message = (f"integrators.solve refused to continue from the state at step {step} "
                           f"(t = {step * params.h:g}): {e}")
                break
            st = status_name(sol)
            new = last_state(sol, M if M > 1 else None).reshape(M, -1)
            if st == "success" and not np.all(np.isfinite(new)):
                st, sol_msg = "diverged", "NaN or inf in the state"
            else:
                sol_msg = getattr(sol, "message", "")
            if st != "success":
                status = st
                message = f"{st} in the chunk of steps {step}..{int(b)}: {sol_msg}"
                break
            state, step = new, int(b)
            bar.update(k)
            if step in s_set:
                errs = invariant_errors(model, state, inv0)
                samples["step"].append(step)
                for key, v in errs.items():
                    samples["diag"].setdefault(key, []).append(np.asarray(v, dtype=float).reshape(M))
            due = step % params.checkpoint_every == 0 or step == n or (
                step in s_set and time.monotonic() - last_write > FLUSH_SECONDS)
            if due and step < n:
                wall = wall0 + time.perf_counter() - t_start
                _write_run(out, params, y0, state, step, samples, status, message, wall, created)
                on_disk[0] = step
                last_write = time.monotonic()
                written += 1
                if interrupt_after is not None and written >= interrupt_after:
                    raise Interrupted(f"interrupted after {written} checkpoints at step {step}")
    if status == "running":
        status = "finished"
    wall = wall0 + time.perf_counter() - t_start
    t = np.asarray(samples["step"], dtype=np.int64) * params.h
    fits = {}
    for key, rows in samples["diag"].items():
        arr = np.asarray(rows, dtype=float).reshape(len(rows), M)
        fits[key] = drift_fit(t, np.sqrt(np.mean(arr**2, axis=1)))
    _write_run(out, params, y0, state, step, samples, status, message, wall, created, fits=fits)
    on_disk[0] = step
    result = read_run(out)
    if plot:
        from . import plots

        result["plot"] = plots.stability_plot(result, os.path.splitext(out)[0] + ".png")
    return result


def _differs(a, b):
    if isinstance(b, float):
        return a is None or float(a) != b
    if isinstance(b, (int, np.integer)):
        return a is None or int(a) != int(b)
    return a != b


# -- command line ------------------------------------------------------------------------------
def _steps(text, name="--steps", steps=None):
    """A whole number of steps given as text ("1e8"); ``name`` is the argument named in errors
    (``steps``: the run's --steps, named in the error of --checkpoint-every)."""
    bound = "" if steps is None else f" (at most --steps = {steps} matters: K >= --steps writes only at the end)"
    msg = f"{name} must be a positive whole number of steps (e.g. 1e6){bound}; got {text!r}"
    try:
        v = float(text)
    except ValueError:
        raise StabilityError(msg) from None
    if not np.isfinite(v) or v != np.floor(v) or v < 1:
        raise StabilityError(msg)
    return int(v)


def add_parser(sub):
    p = sub.add_parser(
        "stability",
        help="long-time run of one method: streamed invariant drift, ensembles, checkpoints, resume",
        description="Integrate N fixed steps, streaming the drift of every invariant at log-spaced times to "
        "RUN.h5 (checkpointed; --resume continues bit-for-bit) and plotting it with fitted slopes to RUN.png.",
        epilog="Exit status: 0 finished, 1 the run stopped (a solver status, or a write failed: the message names "
        "the intact checkpoint), 2 refused before running (a bad argument, --out held by another run).",
    )
    p.add_argument("--case", required=True, help="case name (see `liegauge reference list`)")
    p.add_argument("--method", required=True, help="fixed-step method name from integrators.METHODS")
    p.add_argument("--h", type=float, required=True, help="step size")
    p.add_argument("--steps", type=str, required=True, help="number of steps N, e.g. 1e8")
    p.add_argument("--ensemble", type=int, default=1, help="M perturbed initial conditions (default 1)")
    p.add_argument("--perturbation", type=float, default=1e-6,
                   help="ensemble members: every non-frame block b of the initial state (a, p, L, C) shifted by "
                   "rel*||b||*N(0,1) per component, seeded by --seed; R, S untouched (default rel = 1e-6)")
    p.add_argument("--seed", type=int, default=0, help="seed of the perturbations (0)")
    p.add_argument("--out", required=True,
                   help="run file RUN.h5 (the plot goes to RUN.png); a folder gets CASE-METHOD-hH-NSTEPS.h5 inside it. "
                   "The run holds RUN.h5.lock for its whole duration: a second run on the same file is refused")
    p.add_argument("--checkpoint-every", type=str, default="1e6", help="checkpoint interval K in steps (1e6)")
    p.add_argument("--samples-per-decade", type=int, default=10, help="diagnostic samples per decade of t (10)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)
    return p


def main(args):
    import sys

    try:
        params = RunParams(
            case=args.case, method=args.method, h=float(args.h), steps=_steps(args.steps),
            ensemble=args.ensemble, seed=args.seed, rel_perturbation=float(args.perturbation),
            checkpoint_every=_steps(args.checkpoint_every, "--checkpoint-every", _steps(args.steps)),
            samples_per_decade=args.samples_per_decade,
        )
        res = run_stability(params, args.out, resume=args.resume, force=args.force,
                            progress=not args.no_progress)
    except (StabilityError, _io.Locked) as e:  # refused before anything was written
        print(f"liegauge stability: error: {e}", file=sys.stderr)
        return 2
    except _io.OutputError as e:  # a write failed (full disk, unwritable --out): the message says what is kept
        print(f"liegauge stability: error: {e}", file=sys.stderr)
        return 1
    a = res["attrs"]
    print(f"{a['status']}: {res['step']} of {params.steps} steps, wall time {a['wall_time']:.1f} s"
          + (f" — {a['message']}" if a["message"] else ""))
    for key, fit in res["fits"].items():
        final = res["rms"][key][-1] if len(res["rms"][key]) else float("nan")
        print(f"  {key:14s} RMS at t = {res['t'][-1] if len(res['t']) else 0:.4g}: {final:.3e}, "
              f"slope {fit['slope']:+.2f} over t in [{fit['t_from']:.3g}, {fit['t_to']:.3g}]")
    print(f"run written to {res['path']}; plot {res.get('plot')}")
    return 0 if a["status"] == "finished" else 1
