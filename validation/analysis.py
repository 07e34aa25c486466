"""The one analysis of the measuring arm: the empirical order, the drift slope and the invariant
errors (SPEC §7; STYLE.md "One convergence harness for all methods").

Every order fit, slope fit and invariant error of ``validation`` (the study, the stability runs,
the long equilibrium runs, the reference summaries and scores) and of the tests comes from here:

* :func:`fit_order` — halve h, drop the saturated points and the round-off plateau (ONE rule,
  below), fit the log–log slope on at least 3 points; ``|order − declared| < ORDER_TOL``.
* :func:`loglog_slope` — the least-squares line of log10 y against log10 x (the fit behind both).
* :func:`drift_fit` — the log–log slope of an error's running maximum over the last decades of t
  (0: bounded, 1/2: Brouwer's round-off random walk, 1: linear drift).
* :func:`drift_fraction` — the linear trend of a signed error over a run, relative to its size
  (≈ 1 for a drift, ≪ 1 for a bounded oscillation about zero).
* :func:`relative_error` and :func:`invariant_errors` — relative energy error, Casimir errors
  ``||L|² − |L₀|²|/|L₀|²`` (and for C), drifts ``‖L_lab − L_lab,0‖/‖L_lab,0‖`` and of Kelvin's
  circulation K, the constraint residuals and the orthogonality defect ``‖RᵗR − I‖_F``.

The plateau rule of :func:`fit_order`
-------------------------------------
Points with err > ``SATURATION`` (pre-asymptotic: the error of a state of size O(1) saturates at
O(1)) or non-finite are dropped.  Walking from coarse to fine h, the first point with
err < ``floor`` (default ``PLATEAU_FLOOR``), or whose error did not fall by at least
(h_prev/h)^``MIN_LOCAL_SLOPE`` (2^0.5 when h halves), starts the round-off plateau: it and every
finer point are dropped.  Fewer than ``min_points`` (3) left: no fit (order = nan).
"""

from __future__ import annotations

import numpy as np

EPS = float(np.finfo(float).eps)

#: fit_order: errors below this are the round-off plateau.  Accumulated round-off of N steps is
#: about eps·√N in states of size O(1) — 2e-14 at N = 10⁴, 2e-13 at N = 10⁶ — so 1000·eps is
#: above it for the step counts of a convergence study.
PLATEAU_FLOOR = 1e3 * EPS
#: fit_order: errors above this are outside the asymptotic range (the error of a state of size
#: O(1) saturates at O(1))
SATURATION = 1e-1
#: fit_order: halving h must cut the error by at least 2^0.5 (local slope ≥ 0.5), else the
#: points from there on are plateau
MIN_LOCAL_SLOPE = 0.5
#: a fitted order within this of the declared one is "as declared" (STYLE: convergence harness)
ORDER_TOL = 0.35
#: drift_fit: decades of t at the end of a run over which drift slopes are fitted
FIT_DECADES = 3.0
#: diagnostics that are constraint residuals (zero on the manifold), not conserved quantities
RESIDUALS = frozenset({"volume_error", "volume_rate"})


# -- slopes ------------------------------------------------------------------------------------
def loglog_slope(x, y):
    """Least-squares slope and intercept of log10 y against log10 x over the points with x, y > 0.

    Returns (nan, nan) with fewer than 2 usable points.  The one fit used for convergence orders
    (:func:`fit_order`) and drift slopes (:func:`drift_fit`).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return float("nan"), float("nan")
    slope, icpt = np.polyfit(np.log10(x[ok]), np.log10(y[ok]), 1)
    return float(slope), float(icpt)


def fit_order(h, err, floor=PLATEAU_FLOOR, saturation=SATURATION, min_points=3):
    """Empirical order: the log–log slope of err against h over the asymptotic range.

    Points with err > ``saturation`` (pre-asymptotic) or non-finite are dropped; walking from
    coarse to fine h, the first point with err < ``floor`` or whose error did not fall by
    (h_prev/h)^MIN_LOCAL_SLOPE starts the round-off plateau, and it and all finer points are
    dropped.  Returns dict(order, h_min, h_max, points) with order = nan when fewer than
    ``min_points`` remain.
    """
    h, err = np.asarray(h, dtype=float), np.asarray(err, dtype=float)
    ok = np.isfinite(h) & np.isfinite(err) & (h > 0) & (err > 0) & (err <= saturation)
    h, err = h[ok], err[ok]
    o = np.argsort(-h)
    h, err = h[o], err[o]
    keep = 0
    for i in range(len(h)):
        if err[i] < floor:
            break
        if i > 0 and err[i] > err[i - 1] * (h[i] / h[i - 1]) ** MIN_LOCAL_SLOPE:
            break
        keep = i + 1
    h, err = h[:keep], err[:keep]
    if keep < min_points:
        return {"order": float("nan"), "h_min": float("nan"), "h_max": float("nan"), "points": int(keep)}
    slope, _ = loglog_slope(h, err)
    return {"order": slope, "h_min": float(h.min()), "h_max": float(h.max()), "points": int(keep)}


def drift_fit(t, err, decades: float = FIT_DECADES) -> dict:
    """Drift slope: the log–log slope of the error's running maximum (its envelope: the largest
    error so far) over the last ``decades`` of t (all of t if the run is shorter).

    The envelope of a bounded, oscillating error is flat (slope 0), of a linear drift slope 1, of
    a round-off random walk slope 1/2 (Brouwer); fitting the envelope rather than the samples keeps
    the sampling phase of an oscillation out of the slope.
    """
    t, err = np.asarray(t, dtype=float), np.asarray(err, dtype=float)
    ok = (t > 0) & np.isfinite(err) & (err > 0)
    nan = float("nan")
    if ok.sum() < 3:
        return {"slope": nan, "intercept": nan, "t_from": nan, "t_to": nan, "points": int(ok.sum())}
    t, env = t[ok], np.maximum.accumulate(err[ok])
    t_to = float(t.max())
    sel = t >= t_to / 10**decades
    if sel.sum() < 3:
        sel = np.ones_like(t, dtype=bool)
    slope, icpt = loglog_slope(t[sel], env[sel])
    return {"slope": slope, "intercept": icpt, "t_from": float(t[sel].min()), "t_to": t_to, "points": int(sel.sum())}


def drift_fraction(t, err) -> float:
    """|least-squares linear trend of ``err`` × duration| / max |err|, for a *signed* error (e.g.
    E − E₀): ≈ 1 for a drift, ≪ 1 for a bounded oscillation about zero.  Unlike :func:`drift_fit`
    (a power law in t on log–log axes) this needs no decades of t: it judges one run on a linear
    time axis."""
    t, err = np.asarray(t, dtype=float), np.asarray(err, dtype=float)
    slope = np.polyfit(t, err, 1)[0]
    return float(abs(slope) * (t[-1] - t[0]) / np.max(np.abs(err)))


# -- invariant errors --------------------------------------------------------------------------
def relative_error(v, v0, vector=False):
    """|v − v₀|/|v₀| (scalars) or ‖v − v₀‖/‖v₀‖ over the last axis (``vector``); absolute where
    v₀ = 0.  The difference is taken in the arrays' own precision and then rounded to float64, so
    real128 values (references) keep their ~1e-34 resolution."""
    d = (np.asarray(v) - np.asarray(v0)).astype(float)
    v0 = np.asarray(v0).astype(float)
    if vector:
        err, scale = np.linalg.norm(d, axis=-1), np.linalg.norm(v0, axis=-1)
    else:
        err, scale = np.abs(d), np.abs(v0)
    return err / np.where(scale > 0, scale, 1.0)


def invariant_errors(model, states, inv0: dict) -> dict:
    """Relative error of every invariant of ``states`` against ``inv0`` (SPEC §7).

    Scalars: |v − v₀|/|v₀|; vectors: ‖v − v₀‖/‖v₀‖ (absolute when v₀ = 0); plus
    ``orthogonality`` = the frames' defect.  Constraint residuals (keys in ``RESIDUALS``, e.g. the
    incompressible model's ``volume_error``, already relative and zero on the manifold) are
    reported as their size |v|, not relative to their round-off-sized starting value.  Arrays keep
    the leading axes of ``states``.
    """
    states = np.asarray(states, dtype=float)
    batch = states.shape[:-1]
    inv = model.invariants(states)
    out = {}
    for key, v0 in inv0.items():
        v, v0 = np.asarray(inv[key], dtype=float), np.asarray(v0, dtype=float)
        if key in RESIDUALS:
            out[key] = np.abs(v)
            continue
        # a vector invariant (L_lab, kelvin) has a trailing axis of 3; else a scalar one
        out[key] = relative_error(v, v0, vector=v.shape == batch + (3,))
    if getattr(model, "frames", ()):
        out["orthogonality"] = np.asarray(model.orthogonality_defect(states), dtype=float)
    return out


def max_invariant_errors(model, states, y0=None) -> dict:
    """The largest of each :func:`invariant_errors` over ``states`` (all leading axes), against the
    invariants of ``y0`` (default: the first state, as saved by a run from t = 0)."""
    states = np.asarray(states, dtype=float)
    inv0 = model.invariants(states[0] if y0 is None else np.asarray(y0, dtype=float))
    return {k: float(np.max(v)) for k, v in invariant_errors(model, states, inv0).items()}


# -- growth laws of long-time errors (issue 12) ----------------------------------------------------
#: the growth laws :func:`fit_growth_law` chooses from: name -> power p of err ≈ c·t^p
#: (bounded: a symplectic method's energy error; √t: Brouwer's round-off random walk; t: a drift)
GROWTH_LAWS = {"bounded": 0.0, "sqrt": 0.5, "linear": 1.0}


def error_envelope(t, err):
    """(t, running maximum of err) over the samples with t > 0 and finite err > 0, sorted by t."""
    t, err = np.asarray(t, dtype=float), np.asarray(err, dtype=float)
    ok = (t > 0) & np.isfinite(err) & (err > 0)
    o = np.argsort(t[ok], kind="stable")
    return t[ok][o], np.maximum.accumulate(err[ok][o])


def fit_growth_law(t, err, laws=None, decades: float = FIT_DECADES, min_points: int = 3) -> dict:
    """The growth law of an error history: which of ``laws`` (default :data:`GROWTH_LAWS`,
    err ≈ c·t^p with p fixed) fits its envelope best.

    The envelope (running maximum: :func:`error_envelope`) over the last ``decades`` of t is
    fitted in log10: for each law, log10 c = mean(log10 env − p log10 t), and the residual is the
    mean squared log10 residual.  **Rule: the law with the least mean squared log10 residual wins**
    (no penalty: every law has one free parameter).  Fitting the envelope, not the samples, keeps
    the phase of an oscillating error out of the fit (as :func:`drift_fit`); the samples should be
    logarithmically spaced so every decade weighs the same.

    Returns dict(law, power, log10_c, residual (of the chosen law), residuals (every law),
    t_from, t_to, points, last (the envelope at t_to)); law = None with fewer than ``min_points``
    usable samples (and law = "exact" when every error is exactly 0: an invariant kept bit-exactly).
    """
    laws = dict(GROWTH_LAWS if laws is None else laws)
    t_all = np.asarray(t, dtype=float)
    e_all = np.asarray(err, dtype=float)
    nan = float("nan")
    out = {"law": None, "power": nan, "log10_c": nan, "residual": nan, "residuals": {}, "t_from": nan,
           "t_to": nan, "points": 0, "last": nan}
    tt, env = error_envelope(t_all, e_all)
    fin = np.isfinite(e_all) & (t_all > 0)
    if len(tt) == 0 and fin.sum() >= min_points and np.all(e_all[fin] == 0):
        return dict(out, law="exact", power=0.0, last=0.0, points=int(fin.sum()), t_to=float(t_all[fin].max()))
    if len(tt) < min_points:
        return dict(out, points=int(len(tt)))
    t_to = float(tt.max())
    sel = tt >= t_to / 10**decades
    if sel.sum() < min_points:
        sel = np.ones_like(tt, dtype=bool)
    lt, le = np.log10(tt[sel]), np.log10(env[sel])
    res = {}
    icpt = {}
    for name, p in laws.items():
        icpt[name] = float(np.mean(le - p * lt))
        res[name] = float(np.mean((le - p * lt - icpt[name]) ** 2))
    best = min(res, key=lambda k: (res[k], laws[k]))  # an exact tie goes to the slower growth
    return {"law": best, "power": float(laws[best]), "log10_c": icpt[best], "residual": res[best], "residuals": res,
            "t_from": float(tt[sel].min()), "t_to": t_to, "points": int(sel.sum()), "last": float(env[-1])}


def extrapolate_error(fit: dict, horizon: float) -> float:
    """The error at ``horizon`` by the fitted law: c·horizon^p, and never less than the envelope
    at the end of the run (the error so far is a lower bound of the largest error up to any later
    time).  nan without a law; 0 for law "exact"."""
    law = fit.get("law")
    if law is None:
        return float("nan")
    if law == "exact":
        return 0.0
    if not (np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be a positive time; got {horizon!r}")
    return float(max(10.0 ** (fit["log10_c"] + fit["power"] * np.log10(horizon)), fit["last"]))


def pareto_front(cost, err) -> np.ndarray:
    """Indices of the points (cost, err) on the Pareto frontier (no other point is at most as
    costly *and* at most as wrong, with one of the two strictly less), sorted by cost.  Points
    with a non-finite or non-positive cost, or a non-finite error, are never on it."""
    cost, err = np.asarray(cost, dtype=float), np.asarray(err, dtype=float)
    ok = np.flatnonzero(np.isfinite(cost) & (cost > 0) & np.isfinite(err))
    order = ok[np.lexsort((err[ok], cost[ok]))]
    front, best = [], np.inf
    for i in order:
        if err[i] < best:
            front.append(int(i))
            best = err[i]
    return np.asarray(front, dtype=int)
