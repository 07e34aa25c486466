"""Building references: integrate a case with heyoka (double or real128), self-check it
forward–backward, and store it with its provenance (:func:`build`).

Building never replaces a good file with a failed one: the reference is built in memory, written
to a unique temporary file in the target folder (:func:`validation._io.write_bytes`) and moved over
the old one with ``os.replace`` only after the integration, the forward–backward self-check, the
write and a read-back (hash included) have succeeded.  A build holds an exclusive lock on its
target (``NAME.h5.lock``) from before the integration to the rename, so two builds of one file
never interleave: the second is refused, naming the first's pid.
"""

from __future__ import annotations

import builtins
import datetime as _dt
import json
import os
from pathlib import Path

import heyoka as hy
import numpy as np

from .. import _io
from .. import cases as _cases
from .. import heyoka_models as hm
from .library import (
    FP_NAMES,
    SCHEMA,
    Reference,
    ReferenceError,
    _content_hash,
    _git_commit,
    _read,
    _ref_name,
    _versions,
    cache_dir,
    model_spec,
    split_quad,
)

#: forward–backward self-check thresholds above which a build counts as failed.  A Taylor run at
#: tol below ε returns to t0 with an error of order (steps)·ε times the growth of perturbations;
#: these bounds are ~1e8 times that for the catalogue's cases, so only a broken run trips them.
FB_FAIL = {"double": 1e-6, "real128": 1e-20}


def _dataset(f, name, arr):
    arr = np.asarray(arr)
    if arr.ndim == 0 or arr.size < 64:
        f.create_dataset(name, data=arr)
    else:
        f.create_dataset(name, data=arr, compression="gzip", compression_opts=6, shuffle=True)


# ---------------------------------------------------------------------------------------------
# build


def build(
    case_or_name,
    fp="double",
    n_samples=None,
    out=None,
    tol=None,
    t_end=None,
    form=None,
    high_accuracy=True,
    compact_mode=None,
    constraint_damping="auto",
):
    """Integrate a case with heyoka and store the reference; returns the :class:`Reference`.

    ``case_or_name``: a catalogue name or a :class:`validation.cases.Case`.  ``fp``: "double" or
    "real128".  ``n_samples``: dense samples on a uniform grid over [t0, t_end] (default the
    case's).  ``out``: target file, or a folder to build ``<case>.<fp>.h5`` in (default
    ``cache_dir()/<case>.<fp>.h5``).  ``tol``: Taylor
    tolerance (default ``heyoka_models.DEFAULT_TOL``).  ``form``: heyoka form (default the case's,
    else Cartesian for Riemann ellipsoids).  ``constraint_damping``: Baumgarte rate of an
    incompressible model ("auto" or a rate ≥ 0, see ``heyoka_models``; stored as the attribute
    ``constraint_damping``).  Raises :class:`ReferenceError` if the run fails; an existing file at
    ``out`` is then left untouched.
    """
    case = _cases.get(case_or_name)
    if fp not in FP_NAMES:
        raise ValueError(f"fp must be one of {FP_NAMES}; got {fp!r}")
    n = int(n_samples if n_samples is not None else case.n_samples)
    if n < 2:
        raise ValueError(f"n_samples must be >= 2; got {n_samples!r}")
    t_end = float(case.t_end if t_end is None else t_end)
    if not (np.isfinite(t_end) and t_end > case.t0):
        raise ValueError(f"t_end must be finite and > t0 = {case.t0}; got {t_end!r}")
    model = case.make_model()
    y0 = case.initial_state()
    form = form or case.form or hm.default_form(model)
    system = hm.system_for(model, form, fp, constraint_damping=constraint_damping)
    compact_mode = system.default_compact_mode if compact_mode is None else bool(compact_mode)
    tol_s = str(hm.DEFAULT_TOL[fp] if tol is None else tol)
    name = _ref_name(case.name, fp)
    if out is None:
        out = cache_dir() / f"{name}.h5"
        root = os.environ.get("LIEGAUGE_CACHE")
        arg = f"$LIEGAUGE_CACHE={root!r}: its references folder" if root else "the reference cache folder"
    else:
        arg = "--out"
        if os.path.isdir(out) or str(out).endswith(("/", os.sep)):
            out = Path(out) / f"{name}.h5"
        out = Path(out)
    _io.ensure_dir(out.parent, arg)
    with _io.exclusive(out, what="reference file", arg=arg):
        _io.remove_stale_temps(out)
        return _build_locked(case, fp, n, t_end, model, y0, form, system, compact_mode, tol_s, name, out,
                             high_accuracy)


def _build_locked(case, fp, n, t_end, model, y0, form, system, compact_mode, tol_s, name, out, high_accuracy):
    t = np.linspace(case.t0, t_end, n)
    try:
        s0 = system.system_state0(y0)
        ta = system.integrator(s0, tol_s, high_accuracy, compact_mode, time=t[0])
        run = hm.integrate(system, s0, t, ta=ta)
        # forward–backward self-check: integrate from t_end back to t0 (an incompressible system's
        # constraint damping is reversed with time, heyoka_models.ReferenceSystem.pars)
        if system.constraint_damping is not None:
            ta.pars[:] = np.asarray(hm.to_fp(system.pars(backward=True), fp), dtype=ta.pars.dtype)
        back = ta.propagate_until(hm.FP_TYPES[fp](t[0]))
        if back[0] != hy.taylor_outcome.time_limit:
            raise hm.IntegrationError(f"backward integration stopped with {back[0]}")
        Y0 = np.asarray(s0, dtype=run.Y.dtype)
        fb = float(np.max(np.abs(ta.state - Y0))) / max(1.0, float(np.max(np.abs(Y0))))
        if not np.isfinite(fb) or fb > FB_FAIL[fp]:
            raise hm.IntegrationError(
                f"forward–backward self-check failed: error {fb:.3e} > {FB_FAIL[fp]:g} after returning to t0"
            )
        inv = system.invariants(run.Y)
        states = system.model_states(run.Y)
        cart = system.cartesian(run.Y)
    except (hm.IntegrationError, ValueError, ArithmeticError) as e:
        raise ReferenceError(
            f"building reference {name} failed: {e}"
            + (f"; the existing file {out} is left untouched" if out.exists() else "")
        ) from e

    meta = {
        "schema": SCHEMA,
        "name": name,
        "case": case.name,
        "description": case.description,
        "kind": case.model_kind(),
        "form": form,
        "fp": fp,
        "tol": tol_s,
        "high_accuracy": bool(high_accuracy),
        "compact_mode": bool(compact_mode),
        "taylor_order": int(ta.order),
        "variables": json.dumps(system.names),
        "aux_variables": json.dumps(builtins.list(system.aux_names)),
        "model": json.dumps(model_spec(model)),
        "model_repr": repr(model),
        "params": json.dumps(case.params, default=str),
        "t0": float(t[0]),
        "t_end": float(t[-1]),
        "n_samples": int(n),
        "n_steps": int(run.n_steps),
        "min_h": float(run.min_h),
        "max_h": float(run.max_h),
        "wall_time_s": float(run.wall),
        "cost_per_step_us": float(run.cost_us),
        "forward_backward_error": fb,
        **_versions(),
        "git_commit": _git_commit(),
        "date_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }
    if system.constraint_damping is not None:
        meta["constraint_damping"] = float(system.constraint_damping)

    def fill(f):
        for k, v in meta.items():
            f.attrs[k] = v
        _dataset(f, "t", t)
        if fp == "real128":
            hi, tail = split_quad(run.Y)
            _dataset(f, "y", hi)
            _dataset(f, "y_tail", tail)
        else:
            _dataset(f, "y", np.asarray(run.Y, dtype=float))
        _dataset(f, "states", states)
        if cart is not None and form != "cartesian":
            _dataset(f, "cartesian", cart)
        _dataset(f, "state0", y0)
        g = f.create_group("invariants")
        for k, v in inv.items():
            if fp == "real128":
                hi, tail = split_quad(v)
                _dataset(g, k, hi)
                _dataset(g, f"{k}_tail", tail)
            else:
                _dataset(g, k, np.asarray(v, dtype=float))
        f.attrs["sha256"] = _content_hash(f)

    # the file reads back and its hash holds before it replaces anything; the mode is the umask's
    # (a reference is meant to be shared)
    _io.write_bytes(out, _io.h5_bytes(fill), what=f"reference {name}", check=_read)
    meta, data = _read(out)
    return Reference(out, meta, data, model=model)
