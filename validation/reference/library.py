"""The reference library: the HDF5 schema, the places (embedded set and cache), list, load,
verify and show, the :class:`Reference` object, and the provenance and content hash of a file.

Names and places
----------------
A reference is called ``"<case>.<fp>"`` (``rigid_asymmetric.real128``) and lives in
``<case>.<fp>.h5``.  ``load``/``verify``/``show`` accept that name, a bare case name (then the
real128 reference is preferred to the double one) or a path to a file.  Two places are searched,
in this order: the embedded set ``validation/data/`` (shipped with the code, used by the tests)
and the cache, ``$LIEGAUGE_CACHE/references`` (default ``$XDG_CACHE_HOME/liegauge`` or
``~/.cache/liegauge``); ``build`` writes to the cache unless given ``out``.  Pass
``source="cache"`` to ``load`` to read a rebuilt copy of an embedded reference.

HDF5 schema (``schema = "liegauge-reference/1"``)
--------------------------------------------------
Datasets (float64, gzip + shuffle; n = number of samples, d = heyoka state dimension)::

    /t                  (n,)        sample times (exact float64; the grid of propagate_grid)
    /y                  (n, d)      heyoka state at the samples; for fp = real128 its nearest float64
    /y_tail             (n, d, 2)   real128 only: y_quad = y + (y_tail[..., 0] + y_tail[..., 1]),
                                    exact (binary128 has 113 bits: a float64 pair holds at most
                                    107, so a third float64 is needed — see split_quad)
    /states             (n, n_state) model (chart) states, float64; for a Cartesian reference the
                                    canonical chart representative of each sample
                                    (validation.heyoka_models.chart_from_cartesian)
    /cartesian          (n, 18)     (ξ, ξ̇) row-major, chart-form Riemann references only (for the
                                    Cartesian form it is /y[:, :18])
    /state0             (n_state,)  the case's initial chart state (float64)
    /invariants/<name>  (n,) | (n, 3)  energy, casimir_L, casimir_C, L_lab, kelvin and closure
                                    diagnostics (aux_*), evaluated in the run's fp by heyoka.cfunc;
                                    incompressible models add the constraint diagnostics
                                    volume_error, volume_rate and pressure_integral
    /invariants/<name>_tail  (..., 2)  real128 only, as /y_tail

Root attributes: ``schema``, ``name``, ``case``, ``description``, ``kind`` (rigid | riemann |
rotvib), ``form`` (rigid | cartesian | chart | rotvib), ``fp`` (double | real128), ``tol``
(string), ``high_accuracy``, ``compact_mode``, ``taylor_order``, ``variables`` and
``aux_variables`` (JSON lists: the heyoka state layout), ``model`` (JSON spec to rebuild the
model: class, mass, radius, potential, and for an IncompressibleRiemannEllipsoid its ``volume``
a1a2a3), ``model_repr``, ``params`` (JSON), ``t0``, ``t_end``, ``n_samples``, ``n_steps``,
``min_h``, ``max_h``, ``wall_time_s``, ``cost_per_step_us``, ``forward_backward_error``
(max |y_back(t0) − y(t0)| / max(1, max|y(t0)|) after integrating back from t_end),
``heyoka_version``, ``liegauge_version``, ``numpy_version``, ``scipy_version``,
``h5py_version``, ``mpmath_version``, ``python_version``, ``platform``, ``constraint_damping``
(incompressible models only: the Baumgarte rate α of the volume constraint, 1/time), ``git_commit``
(``git rev-parse HEAD`` or "unknown"), ``date_utc`` (ISO 8601) and ``sha256``: the SHA-256 of,
for every dataset in sorted path order, its path, dtype, shape and little-endian bytes, followed
by the JSON of all other root attributes (so provenance cannot be edited silently either).
"""

from __future__ import annotations

import builtins
import hashlib
import json
import os
import platform
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import heyoka as hy
import numpy as np

import liegauge as lg
from liegauge import potentials as P

from .. import cases as _cases
from .. import heyoka_models as hm
from ..analysis import RESIDUALS, relative_error

SCHEMA = "liegauge-reference/1"
DATA_DIR = Path(__file__).resolve().parent.parent / "data"
FP_NAMES = ("double", "real128")

#: ``verify``: allowed relative difference between stored samples and a re-integration of a short
#: stretch (same heyoka settings).  Same machine and version: bitwise equal from t0, and ~ε·steps
#: from a mid-run restart (the step sequence differs); other platforms differ by round-off only.
VERIFY_TOL = {"double": 1e-12, "real128": 1e-27}


#: stored diagnostics that are residuals (ideally 0: the summary shows their size: ``RESIDUALS`` of
#: validation.analysis) and quantities that are not conserved (the summary shows their range);
#: closure identities ``aux_*`` are residuals
VARYING = ("pressure_integral",)


class ReferenceError(Exception):
    """A reference file is missing, damaged, fails its hash or does not reproduce."""


class ReferenceVersionWarning(UserWarning):
    """The reference was built by another heyoka version than the one installed."""


# ---------------------------------------------------------------------------------------------
# places


def cache_dir():
    """Folder of the built references: ``$LIEGAUGE_CACHE/references`` (default
    ``$XDG_CACHE_HOME/liegauge/references`` or ``~/.cache/liegauge/references``)."""
    root = os.environ.get("LIEGAUGE_CACHE")
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "liegauge"
    return Path(root) / "references"


def _places(source=None):
    if source is None:
        return [DATA_DIR, cache_dir()]
    if source == "embedded":
        return [DATA_DIR]
    if source == "cache":
        return [cache_dir()]
    raise ValueError(f"source must be None, 'embedded' or 'cache'; got {source!r}")


def _ref_name(case_name, fp):
    return f"{case_name}.{fp}"


def _resolve(name, source=None):
    """Path of the reference called ``name`` (see module docstring)."""
    if isinstance(name, Path) or str(name).endswith(".h5") or os.sep in str(name):
        p = Path(name)
        if not p.exists():
            raise ReferenceError(f"reference file {p} does not exist")
        return p
    name = str(name)
    wanted = [name] if name.rsplit(".", 1)[-1] in FP_NAMES else [_ref_name(name, fp) for fp in ("real128", "double")]
    for place in _places(source):
        for w in wanted:
            p = place / f"{w}.h5"
            if p.exists():
                return p
    avail = list_references(source)
    raise ReferenceError(
        f"no reference called {name!r} in {', '.join(str(p) for p in _places(source))}; "
        f"available: {', '.join(avail) or '(none)'}; build one with `liegauge reference build {name.split('.')[0]}` "
        f"(case names: {', '.join(_cases.names())})"
    )


def list_references(source=None):
    """Names of the available references (embedded set and cache), sorted."""
    out = set()
    for place in _places(source):
        if place.is_dir():
            out.update(p.name[: -len(".h5")] for p in place.glob("*.h5"))
    return sorted(out)


# ---------------------------------------------------------------------------------------------
# lossless real128 <-> float64 triples


def split_quad(x):
    """(hi, tail) float64 arrays with ``x == hi + (tail[..., 0] + tail[..., 1])`` exactly in real128.

    hi = fl64(x), mid = fl64(x − hi), lo = fl64(x − hi − mid): each subtraction is exact in
    binary128 and the 113-bit significand is covered by 3 × 53 bits.  Two float64 are *not*
    enough in general (a double-double holds 106–107 bits).  The identity is checked and a
    ``ValueError`` raised if it fails (it can only for values whose tail underflows float64).
    """
    x = np.asarray(x)
    if x.dtype != hy.real128:
        raise ValueError(f"split_quad needs a real128 array; got dtype {x.dtype}")
    hi = x.astype(float)
    r = x - hi.astype(hy.real128)
    mid = r.astype(float)
    lo = (r - mid.astype(hy.real128)).astype(float)
    tail = np.stack([mid, lo], axis=-1)
    if not np.all(join_quad(hi, tail) == x):
        raise ValueError("real128 values not representable as a float64 triple (tail underflow)")
    return hi, tail


def join_quad(hi, tail):
    """Inverse of :func:`split_quad`: real128 array ``hi + (tail[..., 0] + tail[..., 1])``."""
    hi = np.asarray(hi, dtype=float).astype(hy.real128)
    tail = np.asarray(tail, dtype=float)
    return hi + (tail[..., 0].astype(hy.real128) + tail[..., 1].astype(hy.real128))


# ---------------------------------------------------------------------------------------------
# model <-> JSON spec


def potential_spec(p):
    if isinstance(p, P.Sum):
        return {"class": "Sum", "terms": [potential_spec(t) for t in p.terms]}
    fields = {
        "Harmonic": ("k",),
        "Quartic": ("k", "g"),
        "Polytrope": ("kappa", "gamma"),
        "SelfGravity": ("G",),
        "Coulomb": ("charge", "k"),
        "SurfaceTension": ("sigma",),
        "Zero": (),
    }
    cls = type(p).__name__
    if cls in fields and getattr(P, cls, None) is type(p):
        return {"class": cls, **{f: float(getattr(p, f)) for f in fields[cls]}}
    return {"class": cls, "repr": repr(p), "serializable": False}


def potential_from_spec(spec):
    cls = spec["class"]
    if cls == "Sum":
        return P.Sum(*[potential_from_spec(t) for t in spec["terms"]])
    if spec.get("serializable") is False or not hasattr(P, cls):
        raise ValueError(f"potential {spec.get('repr', cls)} cannot be rebuilt from a file (user-supplied)")
    return getattr(P, cls)(**{k: v for k, v in spec.items() if k != "class"})


def model_spec(model):
    if isinstance(model, lg.RigidBody):
        return {"class": "RigidBody", "inertia": [float(x) for x in model.inertia]}
    if isinstance(model, (lg.RiemannEllipsoid, lg.RotationVibration)):
        spec = {
            "class": type(model).__name__,
            "mass": float(model.mass),
            "radius": float(model.radius),
            "potential": potential_spec(model.potential),
        }
        if isinstance(model, lg.IncompressibleRiemannEllipsoid):
            spec["volume"] = float(model.volume)  # a1 a2 a3 = volume (units R0³): part of the problem
        return spec
    raise ValueError(f"no spec for model {model!r}")


def model_from_spec(spec):
    cls = spec["class"]
    if cls == "RigidBody":
        return lg.RigidBody(inertia=spec["inertia"])
    if cls in ("RiemannEllipsoid", "RotationVibration"):
        return getattr(lg, cls)(
            potential=potential_from_spec(spec["potential"]), mass=spec["mass"], radius=spec["radius"]
        )
    if cls == "IncompressibleRiemannEllipsoid":
        if "volume" not in spec:
            raise ValueError("the spec of an IncompressibleRiemannEllipsoid lacks its volume")
        return lg.IncompressibleRiemannEllipsoid(
            potential=potential_from_spec(spec["potential"]),
            mass=spec["mass"],
            radius=spec["radius"],
            volume=spec["volume"],
        )
    raise ValueError(f"unknown model class {cls!r}")


# ---------------------------------------------------------------------------------------------
# the Reference object


class Reference:
    """A stored reference solution (see the module docstring for the fields).

    ``t`` (n,), ``states`` (n, n_state) float64 chart states, ``cartesian`` (n, 18) or None,
    ``y`` (n, d) the heyoka state (float64), ``y_quad`` its real128 values (real128 references),
    ``invariants`` (dict of float64 arrays), ``model``, ``meta`` (dict of the root attributes),
    ``path``, ``name``, ``fp``, ``form``.
    """

    def __init__(self, path, meta, data, model=None):
        self.path = Path(path) if path is not None else None
        self.meta = meta
        self.name = meta["name"]
        self.fp = meta["fp"]
        self.form = meta["form"]
        self.kind = meta["kind"]
        self.t = data["t"]
        self.y = data["y"]
        self.y_tail = data.get("y_tail")
        self.states = data["states"]
        self.cartesian = data.get("cartesian")
        if self.cartesian is None and self.form == "cartesian":
            self.cartesian = self.y[:, :18]
        self.state0 = data["state0"]
        self.invariants = {k: v for k, v in data["invariants"].items() if not k.endswith("_tail")}
        self._inv_tails = {k[: -len("_tail")]: v for k, v in data["invariants"].items() if k.endswith("_tail")}
        if model is None:
            try:
                model = model_from_spec(json.loads(meta["model"]))
            except (ValueError, KeyError, TypeError) as e:
                warnings.warn(f"reference {self.name}: model not rebuilt ({e}); pass model= to load", stacklevel=3)
        self.model = model
        self._system = None

    def __repr__(self):
        return (
            f"Reference({self.name!r}, fp={self.fp}, form={self.form}, t = {self.t[0]:g} → {self.t[-1]:g}, "
            f"n = {self.t.size}, path={str(self.path)!r})"
        )

    # -- precision ----------------------------------------------------------------------
    @property
    def y_quad(self):
        """real128 heyoka states (n, d), or None for a double reference."""
        return None if self.y_tail is None else join_quad(self.y, self.y_tail)

    @property
    def states_quad(self):
        """real128 chart states, for references integrated in the model's own variables."""
        if self.y_tail is None:
            return None
        if self.form == "cartesian":
            raise ValueError(
                f"{self.name} was integrated in Cartesian form: its quadruple-precision values are "
                "ref.cartesian_quad (ξ, ξ̇); the chart states exist in float64 only (from an SVD)"
            )
        return self.y_quad[:, : self.states.shape[1]]

    @property
    def cartesian_quad(self):
        if self.y_tail is None or self.form != "cartesian":
            return None
        return self.y_quad[:, :18]

    def invariant(self, name, quad=False):
        """Invariant ``name`` along the samples; with ``quad=True`` real128 values (real128 refs)."""
        v = self.invariants[name]
        if quad:
            if name not in self._inv_tails:
                raise ValueError(f"{self.name} has no quadruple-precision values (fp = {self.fp})")
            return join_quad(v, self._inv_tails[name])
        return v

    @property
    def system(self):
        if self._system is None:
            if self.model is None:
                raise ReferenceError(f"reference {self.name} ({self.path}): its model cannot be rebuilt")
            # the Baumgarte rate of an incompressible reference is part of its system (heyoka_models)
            alpha = self.meta.get("constraint_damping", "auto")
            self._system = hm.system_for(self.model, self.form, self.fp, constraint_damping=alpha)
        return self._system

    # -- evaluation off the samples -------------------------------------------------------
    def at(self, t):
        """Reference values at arbitrary times in [t0, t_end]: heyoka restarts from the nearest
        sample at or before each time (full stored precision).  Returns a dict with ``t``, ``Y``
        (heyoka states in the reference's fp), ``states`` and ``cartesian`` (float64)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if np.any(t < self.t[0] - 1e-12 * max(1.0, abs(self.t[0]))) or np.any(t > self.t[-1] * (1 + 1e-15) + 1e-15):
            raise ValueError(f"times outside the reference span [{self.t[0]:g}, {self.t[-1]:g}]")
        src = self.y_quad if self.y_tail is not None else self.y
        order = np.argsort(t, kind="stable")
        Y = np.empty((t.size, self.y.shape[1]), dtype=src.dtype)
        k = np.clip(np.searchsorted(self.t, t[order], side="right") - 1, 0, self.t.size - 1)
        tol = self.meta.get("tol")
        ta = None
        for kk in np.unique(k):
            sel = order[k == kk]
            on = t[sel] == self.t[kk]  # exactly a sample: no integration (grids must increase strictly)
            Y[sel[on]] = src[kk]
            sel = sel[~on]
            if sel.size == 0:
                continue
            grid = np.concatenate([[self.t[kk]], t[sel]])
            state = src[kk]
            if ta is None:
                ta = self.system.integrator(
                    builtins.list(state),
                    tol,
                    bool(self.meta.get("high_accuracy", True)),
                    self.meta.get("compact_mode"),
                    time=grid[0],
                )
            run = hm.integrate(self.system, state, grid, ta=ta)
            Y[sel] = run.Y[1:]
        return {"t": t, "Y": Y, "states": self.system.model_states(Y), "cartesian": self.system.cartesian(Y)}

    def summary(self):
        m = self.meta
        lines = [
            f"reference {self.name}  ({self.path})",
            f"  case        {m.get('case')}: {m.get('description')}",
            f"  model       {m.get('model_repr')}",
            f"  form        {self.form}, {self.y.shape[1]} variables {json.loads(m.get('variables', '[]'))[:6]}...",
            f"  fp / tol    {self.fp}, tol {m.get('tol')}, high_accuracy {m.get('high_accuracy')}, "
            f"compact_mode {m.get('compact_mode')}, order {m.get('taylor_order')}",
            f"  span        t = {m.get('t0')} → {m.get('t_end')}, {m.get('n_samples')} samples",
            f"  steps       {m.get('n_steps')} (h in [{m.get('min_h'):.3g}, {m.get('max_h'):.3g}]), "
            f"{m.get('cost_per_step_us'):.3g} µs/step, {m.get('wall_time_s'):.3g} s",
            f"  self-check  forward–backward error {m.get('forward_backward_error'):.3e}",
            f"  provenance  heyoka {m.get('heyoka_version')}, liegauge {m.get('liegauge_version')}, "
            f"git {m.get('git_commit')}, {m.get('date_utc')}",
            f"  sha256      {m.get('sha256')}",
        ]
        for name, v in self.invariants.items():
            if name in RESIDUALS or name.startswith("aux_"):
                # residuals of a constraint or closure identity: their size, not a drift from t0
                q = self.invariant(name, quad=True) if name in self._inv_tails else v
                lines.append(
                    f"  diagnostic  {name:12s} max |residual|     {float(np.max(np.abs(q.astype(float)))):.3e}"
                )
                continue
            if name in VARYING:
                lines.append(f"  diagnostic  {name:12s} range [{float(np.min(v)):.6g}, {float(np.max(v)):.6g}]")
                continue
            # real128 values where stored: relative_error differences them before rounding
            q = self.invariant(name, quad=True) if name in self._inv_tails else v
            drift = float(np.max(relative_error(q, q[0], vector=q.ndim > 1)))
            lines.append(f"  invariant   {name:12s} max relative drift {drift:.3e}")
        return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# hashing and I/O


def _attr_value(v):
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return v


def _content_hash(f):
    h = hashlib.sha256()
    names = []
    f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
    for name in sorted(names):
        arr = np.ascontiguousarray(f[name][()])
        arr = arr.astype(arr.dtype.newbyteorder("<"), copy=False)
        h.update(name.encode())
        h.update(arr.dtype.str.encode())
        h.update(repr(arr.shape).encode())
        h.update(arr.tobytes())
    attrs = {k: _attr_value(v) for k, v in f.attrs.items() if k != "sha256"}
    h.update(json.dumps(attrs, sort_keys=True, default=str).encode())
    return h.hexdigest()


def _write_hash(path):
    """(Re)compute and store the content hash of a file (used by ``build``; tests use it to
    produce a consistent file with altered provenance)."""
    with h5py.File(path, "r+") as f:
        f.attrs["sha256"] = _content_hash(f)


def _read(path):
    try:
        with h5py.File(path, "r") as f:
            meta = {k: _attr_value(v) for k, v in f.attrs.items()}
            if meta.get("schema") != SCHEMA:
                raise ReferenceError(
                    f"{path}: not a liegauge reference (schema {meta.get('schema')!r}, expected {SCHEMA!r})"
                )
            digest = _content_hash(f)
            data = {k: f[k][()] for k in ("t", "y", "y_tail", "states", "cartesian", "state0") if k in f}
            data["invariants"] = {k: f["invariants"][k][()] for k in f["invariants"]}
    except ReferenceError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as e:
        raise ReferenceError(f"reference file {path} is damaged or truncated and cannot be read: {e}") from None
    if digest != meta.get("sha256"):
        raise ReferenceError(
            f"reference file {path} fails its content hash (stored {meta.get('sha256')}, computed {digest}): "
            "the file was modified or damaged; rebuild it with `liegauge reference build`"
        )
    for k in ("t", "y", "states", "state0"):
        if k not in data:
            raise ReferenceError(f"reference file {path} lacks the dataset /{k}")
    return meta, data


def load(name, source=None, model=None):
    """Load a reference by name or path (module docstring); checks the content hash and warns
    (:class:`ReferenceVersionWarning`) if it was built by another heyoka version."""
    path = _resolve(name, source)
    meta, data = _read(path)
    built = meta.get("heyoka_version")
    if built != hy.__version__:
        warnings.warn(
            f"reference {meta.get('name')} ({path}) was built with heyoka {built}; this is heyoka "
            f"{hy.__version__}. Check it with `liegauge reference verify {meta.get('name')}`.",
            ReferenceVersionWarning,
            stacklevel=2,
        )
    return Reference(path, meta, data, model=model)


def _git_commit():
    try:
        r = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
        )
        return r.stdout.strip() if r.returncode == 0 and r.stdout.strip() else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _versions():
    import mpmath
    import scipy

    return {
        "heyoka_version": hy.__version__,
        "liegauge_version": lg.__version__,
        "numpy_version": np.__version__,
        "scipy_version": scipy.__version__,
        "h5py_version": h5py.__version__,
        "mpmath_version": mpmath.__version__,
        "python_version": sys.version.split()[0],
        "platform": platform.platform(),
    }


# ---------------------------------------------------------------------------------------------
# verify


def _rel_diff(A, B):
    A = np.asarray(A)
    B = np.asarray(B)
    d = np.abs((A - B).astype(float)) if A.dtype == hy.real128 else np.abs(A - B)
    scale = np.maximum(1.0, np.max(np.abs(np.asarray(B, dtype=float))))
    return float(np.max(d)) / scale


def verify(name, n_intervals=8, source=None):
    """Check a reference: content hash, invariants recomputed from the stored states, and a
    re-integration of two short stretches (from t0 and from the middle sample, ``n_intervals``
    sample intervals each) against the stored samples (``VERIFY_TOL``).  Raises
    :class:`ReferenceError` on any failure; returns a dict of the measured differences."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ReferenceVersionWarning)
        ref = load(name, source=source)
    fp = ref.fp
    tolv = VERIFY_TOL[fp]
    src = ref.y_quad if fp == "real128" else ref.y
    system = ref.system
    report = {}
    # invariants recomputed from the stored states, in the reference's precision
    inv = system.invariants(src)
    worst = 0.0
    for k, v in inv.items():
        stored = ref.invariant(k, quad=(fp == "real128"))
        worst = max(worst, _rel_diff(v, stored))
    report["invariants"] = worst
    if worst > tolv:
        raise ReferenceError(f"{ref.path}: stored invariants differ from those of the stored states by {worst:.3e}")
    # chart states re-derived from the stored heyoka states
    d_states = float(np.max(np.abs(system.model_states(src) - ref.states)))
    report["states"] = d_states
    if d_states > 1e-9:
        raise ReferenceError(f"{ref.path}: /states differ from the chart states of /y by {d_states:.3e}")
    # short re-integrations
    n = ref.t.size
    m = max(1, min(int(n_intervals), n - 1))
    starts = sorted({0, (n - 1) // 2 if n - 1 - (n - 1) // 2 >= m else max(0, n - 1 - m)})
    ta = None
    for k0 in starts:
        k1 = min(n - 1, k0 + m)
        grid = ref.t[k0 : k1 + 1]
        if ta is None:
            ta = system.integrator(
                builtins.list(src[k0]),
                ref.meta.get("tol"),
                bool(ref.meta.get("high_accuracy", True)),
                ref.meta.get("compact_mode"),
                time=grid[0],
            )
        try:
            run = hm.integrate(system, src[k0], grid, ta=ta)
        except hm.IntegrationError as e:
            raise ReferenceError(f"{ref.path}: re-integration from t = {grid[0]:g} failed: {e}") from None
        d = _rel_diff(run.Y, src[k0 : k1 + 1])
        report[f"reintegration_from_{grid[0]:g}"] = d
        if d > tolv:
            raise ReferenceError(
                f"{ref.path}: re-integrating t = {grid[0]:g} → {grid[-1]:g} differs from the stored samples by "
                f"{d:.3e} (relative; allowed {tolv:g}): the file does not reproduce"
            )
    return report


def show(name, source=None):
    """A text summary of a reference (provenance, step statistics, invariant drifts)."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always", ReferenceVersionWarning)
        ref = load(name, source=source)
    text = ref.summary()
    for x in w:
        text += f"\n  warning     {x.message}"
    return text


# ``list`` is part of the public API (issue 4); defined last so the module body can use the builtin
def list(source=None):  # noqa: A001 - the documented API name
    """Names of the available references (embedded set + cache)."""
    return list_references(source)
