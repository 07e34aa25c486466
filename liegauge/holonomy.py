"""Horizontal lifts and holonomy on the Riemann ellipsoid bundle (seed §4).

A base curve t ↦ q(t) = R(t)ᵗ A(t)² R(t) lifts horizontally to ξ(t) = R(t)ᵗ A(t) S(t) with

    Ṡ = Λ S,   Λ = hat(λ),   λ_k = Γ_k(a) ω_k,   hat(ω) = Ω = Ṙ Rᵗ        (seed §4, SPEC §5)

(equivalently Ṡ = −hat(𝒜(q̇)) S with the pulled-back connection form 𝒜 = τ*ω).  The linear
equation is integrated on G = SO(3) by the fourth-order Magnus method of ``integrators.magnus``
(two Gauss–Legendre nodes per step; the update is an exact rotation).

Holonomy of a closed loop in Q, in the gauge of the trivialisation along the loop:
``H = S(1) S(0)⁻¹`` (independent of S(0)).  When the loop's chart closes only up to the symmetry
group K (R(1) = k R(0), a(1) = k·a(0), same q) the returned value is the general formula
``τ(q(0))⁻¹ ξ(1) S(0)⁻¹``, i.e. ξ(1) = ξ(0)·(S(0)⁻¹ H S(0)).

Small loops (non-abelian Stokes).  For the loop x(s) = ε[(cos 2πs − 1) u + sin 2πs v] in the
exponential chart (R, a) = (exp(x_rot) R0, a0 + x_a) — base point (R0, a0), oriented area πε² in
the (u, v) plane — the holonomy is ``H = exp(−2 π ε² F(u, v) + O(ε³))`` with F = τ*Ω the curvature
in the Kobayashi–Nomizu convention of ``liegauge.connections`` (−2F = −ω([hX, hY]) is the
"physics" curvature).  The error exponent 3 is measured in tests/liegauge/test_gauge_holonomy.py.
"""

from __future__ import annotations

import numpy as np

from ._model import positive_axes
from integrators.magnus import magnus4

from . import connections
from .connections import check_connection
from .groups import so3 as SO3

__all__ = [
    "horizontal_lift",
    "holonomy",
    "small_loop",
    "small_loop_prediction",
    "small_loop_errors",
    "plot_small_loop_holonomy",
    "plot_horizontal_lift",
    "falling_cat_loop",
    "fit_slope",
    "SMALL_LOOP_PLANES",
    "MAX_SAMPLE_ROTATION",
]

#: largest rotation (rad) allowed between consecutive samples of a sampled R_path: the 4-point
#: stencil then spans ≤ 3 rad < π, where the logarithm used by the interpolation is unambiguous.
MAX_SAMPLE_ROTATION = 1.0
#: orthogonality tolerance on user rotations (as the models')
ORTHO_TOL = 1e-8


def _lagrange(X, t):
    """Lagrange basis values ℓ_m(t) and derivatives ℓ'_m(t) on the node rows X (N, k) at t (N,),
    written as products (no division by t − x_l, so t may coincide with a node)."""
    N, k = X.shape
    L = np.empty((N, k))
    dL = np.empty((N, k))
    for m in range(k):
        others = [l for l in range(k) if l != m]
        den = np.prod([X[:, m] - X[:, l] for l in others], axis=0)
        fac = [t - X[:, l] for l in others]
        L[:, m] = np.prod(fac, axis=0) / den
        dL[:, m] = sum(np.prod([f for p, f in enumerate(fac) if p != q], axis=0) for q in range(len(fac))) / den
    return L, dL


class _SampledPath:
    """Base path from samples: local cubic Lagrange interpolation through 4 neighbouring samples, in
    exponential coordinates about the left sample of each interval for R (R(t) = exp(u(t)) R_n,
    ω = dexp_u u̇), and componentwise for a.  It interpolates the samples, errors are O(h⁴) in
    (R, a) and the lifted S is 4th-order accurate in the sample spacing h (measured in the tests).
    With fewer than 4 samples the stencil has all of them (order n − 1)."""

    def __init__(self, ts, R, a):
        self.ts, self.R, self.a = ts, R, a
        n = ts.size
        k = min(4, n)
        steps = np.linalg.norm(SO3.log(R[1:] @ np.swapaxes(R[:-1], -1, -2)), axis=-1)
        if np.any(steps > MAX_SAMPLE_ROTATION):
            m = int(np.argmax(steps))
            raise ValueError(
                f"R_path turns by {steps[m]:.3g} rad between samples {m} and {m + 1} (t = {ts[m]:g} -> "
                f"{ts[m + 1]:g}); at most {MAX_SAMPLE_ROTATION:g} rad per sample is allowed for the "
                "interpolation: sample the path more finely, or pass callables R_path(t), a_path(t)"
            )
        m0 = np.clip(np.arange(n - 1) - 1, 0, n - k)
        self.idx = m0[:, None] + np.arange(k)  # (n-1, k) stencil of each interval
        # exponential coordinates of the stencil about the interval's left sample
        self.U = SO3.log(R[self.idx] @ np.swapaxes(R[:-1], -1, -2)[:, None])  # (n-1, k, 3)

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        m = np.clip(np.searchsorted(self.ts, t, side="right") - 1, 0, self.ts.size - 2)
        idx = self.idx[m]
        L, dL = _lagrange(self.ts[idx], t)
        u = np.einsum("nk,nki->ni", L, self.U[m])
        du = np.einsum("nk,nki->ni", dL, self.U[m])
        return np.einsum("nk,nki->ni", L, self.a[idx]), SO3.dexp(u, du)


class _CallablePath:
    """Base path from callables; ω = vee(Ṙ Rᵗ) by 4th-order central differences of R(t) unless an
    ``omega(t)`` callable is given.  Step δ = min(h/10, 1e-3 (t_end − t_0)) for Magnus step h: the
    stencil t ± 2δ stays inside the step (Gauss nodes lie 0.21 h from its ends); error
    ~ (δ/τ)⁴/30 for a motion on time scale τ, plus round-off ~ 1e-16/δ.

    ``vectorized``: the callables accept an array of N times and return stacked values (N, 3, 3),
    (N, 3); otherwise they are called once per time."""

    def __init__(self, R_fn, a_fn, omega_fn, delta, vectorized=False, names=("R_path", "a_path", "omega")):
        self.R_fn, self.a_fn, self.omega_fn, self.delta = R_fn, a_fn, omega_fn, delta
        self.vectorized = vectorized
        self.names = names

    def _eval(self, fn, t, shape, name):
        if self.vectorized:
            out = np.asarray(fn(t), dtype=float)
        else:
            out = np.stack([np.asarray(fn(float(ti)), dtype=float) for ti in t]) if t.size else np.empty((0,) + shape)
        if out.shape != t.shape + shape:
            if self.vectorized:
                raise ValueError(
                    f"{name}(t) for {t.size} times must return the stacked shape {t.shape + shape}; got {out.shape}"
                )
            raise ValueError(f"{name}(t) must return shape {shape}; got {out.shape[1:]}")
        if not np.all(np.isfinite(out)):
            first = t[np.argwhere(~np.isfinite(out))[0][0]]
            raise ValueError(f"{name}(t) returned NaN or inf (first at t = {first:g})")
        return out

    def R(self, t):
        R = self._eval(self.R_fn, t, (3, 3), self.names[0])
        return SO3.check(R, f"{self.names[0]}(t)", tol=ORTHO_TOL)

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        a = positive_axes(f"{self.names[1]}(t)", self._eval(self.a_fn, t, (3,), self.names[1]))
        if self.omega_fn is not None:
            return a, self._eval(self.omega_fn, t, (3,), self.names[2])
        d = self.delta
        Rd = (-self.R(t + 2 * d) + 8 * self.R(t + d) - 8 * self.R(t - d) + self.R(t - 2 * d)) / (12 * d)
        return a, SO3.vee(Rd @ np.swapaxes(self.R(t), -1, -2))


def _times(ts):
    try:
        ts = np.asarray(ts, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"ts must be a 1-D array of times; got {ts!r}") from None
    if ts.ndim != 1 or ts.size < 2:
        raise ValueError(f"ts must be a 1-D array of at least 2 times; got shape {ts.shape}")
    if not np.all(np.isfinite(ts)) or not np.all(np.diff(ts) > 0):
        raise ValueError("ts must be finite and strictly increasing")
    return ts


def _lift(conn, path, ts, S0, substeps):
    """Magnus-4 on G with λ(t) = Γ(a(t)) ω(t) evaluated at all Gauss nodes in one batch."""
    # imported here, not at module level: liegauge re-exports this module's functions, and
    # `import liegauge` should not load the whole integrators package (and numba) with it

    def lam(t):
        a, w = path(t)
        return conn.christoffel(a) * w

    return magnus4(lam, ts, S0, substeps=substeps, group=SO3, vectorized=True)


def horizontal_lift(conn, ts, R_path, a_path, S0=None, *, omega=None, substeps=1, vectorized=False):
    """Horizontal lift S(t) of the base curve (R(t), a(t)) for the connection ``conn``.

    Parameters
    ----------
    conn : Connection
    ts : (n,) strictly increasing times; S is returned at each of them.
    R_path : (n, 3, 3) rotations sampled at ``ts``, or a callable t -> R(t).
    a_path : (n, 3) axes sampled at ``ts``, or a callable t -> a(t) (a_i > 0).
    S0 : initial vortex frame S(ts[0]) (default identity).
    omega : optional callable t -> ω(t), the exact angular velocity Ω = Ṙ Rᵗ = hat(ω); if omitted,
        ω comes from the interpolant of the samples (arrays) or from central differences of R(t)
        (callables) — see ``_SampledPath`` / ``_CallablePath`` for the accuracy.
    substeps : Magnus-4 steps per interval of ``ts``.
    vectorized : the callables (R_path, a_path, omega) accept an array of times and return stacked
        values; much faster than one call per time.

    Returns
    -------
    S : (n, 3, 3) with ``Ṡ = hat(Γ(a) ∘ ω) S`` (seed §4), S[0] = S0.
    """
    check_connection(conn)
    ts = _times(ts)
    S0 = SO3.identity() if S0 is None else SO3.check(np.asarray(S0, dtype=float), "S0", tol=ORTHO_TOL)
    if S0.shape != (3, 3):
        raise ValueError(f"S0 must be a single 3×3 rotation; got shape {S0.shape}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer; got {substeps!r}")
    if omega is not None and not callable(omega):
        raise ValueError(f"omega must be a callable t -> ω(t) (3-vector) or None; got {omega!r}")
    if callable(R_path) != callable(a_path):
        raise ValueError("R_path and a_path must both be sampled arrays or both be callables of t")
    if callable(R_path):
        delta = min(0.1 * np.min(np.diff(ts)) / substeps, 1e-3 * (ts[-1] - ts[0]))
        path = _CallablePath(R_path, a_path, omega, delta, vectorized)
    else:
        R = np.asarray(R_path, dtype=float)
        a = np.asarray(a_path, dtype=float)
        if R.shape != (ts.size, 3, 3):
            raise ValueError(f"R_path must have shape (len(ts), 3, 3) = ({ts.size}, 3, 3); got {R.shape}")
        if a.shape != (ts.size, 3):
            raise ValueError(f"a_path must have shape (len(ts), 3) = ({ts.size}, 3); got {a.shape}")
        SO3.check(R, "R_path", tol=ORTHO_TOL)
        positive_axes("a_path", a)
        path = _SampledPath(ts, R, a)
        if omega is not None:
            interp = path
            wpath = _CallablePath(None, None, omega, 0.0, vectorized)
            path = lambda t: (interp(t)[0], wpath._eval(omega, np.atleast_1d(t), (3,), "omega"))
    return _lift(conn, path, ts, S0, substeps)


def _q(R, a):
    return R.T @ np.diag(a * a) @ R


def holonomy(conn, loop, n_steps=400, *, omega=None, closure_tol=1e-9, vectorized=False, return_lift=False):
    """Holonomy H = S(1) S(0)⁻¹ of the closed base loop s ↦ (R(s), a(s)), s ∈ [0, 1] (module docstring).

    ``loop(s)`` returns ``(R(s), a(s))``; ω is obtained by central differences of R(s) unless
    ``omega(s)`` is given.  Closure is checked on q = Rᵗ A² R: if ``‖q(1) − q(0)‖/‖q(0)‖ >
    closure_tol`` a ``ValueError`` says by how much.  ``n_steps`` uniform Magnus-4 steps (error
    O(n_steps⁻⁴)).  ``vectorized=True``: loop (and omega) accept an array of N parameters and
    return stacked values (R (N, 3, 3), a (N, 3)).  With ``return_lift=True`` returns ``(H, s, S)``
    with S(s) on the grid.
    """
    check_connection(conn)
    if not callable(loop):
        raise ValueError(f"loop must be a callable s -> (R(s), a(s)) on [0, 1]; got {loop!r}")
    if int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be a positive integer; got {n_steps!r}")
    n_steps = int(n_steps)

    def parts(s):
        out = loop(s)
        try:
            R, a = out
        except (TypeError, ValueError):
            raise ValueError(f"loop(s) must return a pair (R(s), a(s)); got {out!r} at s = {s}") from None
        return np.asarray(R, dtype=float), np.asarray(a, dtype=float)

    if vectorized:
        Rs, As = parts(np.array([0.0, 1.0]))
        if Rs.shape != (2, 3, 3) or As.shape != (2, 3):
            raise ValueError(
                "vectorized loop(s) must return stacked (R (N, 3, 3), a (N, 3)); "
                f"for N = 2 got shapes {Rs.shape}, {As.shape}"
            )
        (R0, R1), (a0, a1) = Rs, As
    else:
        R0, a0 = parts(0.0)
        R1, a1 = parts(1.0)
    R0 = SO3.check(R0, "R(0)", tol=ORTHO_TOL)
    R1 = SO3.check(R1, "R(1)", tol=ORTHO_TOL)
    a0 = positive_axes("a(0)", a0)
    a1 = positive_axes("a(1)", a1)
    q0, q1 = _q(R0, a0), _q(R1, a1)
    gap = np.linalg.norm(q1 - q0) / np.linalg.norm(q0)
    if not gap <= closure_tol:
        raise ValueError(
            f"the base loop does not close: ‖q(1) − q(0)‖/‖q(0)‖ = {gap:.3g} > closure_tol = {closure_tol:g} "
            f"(q = Rᵗ A² R; a(0) = {a0.tolist()}, a(1) = {a1.tolist()}). A holonomy needs a closed loop "
            "in Q: make loop(1) describe the same ellipsoid as loop(0)."
        )
    s = np.linspace(0.0, 1.0, n_steps + 1)
    path = _CallablePath(
        lambda t: parts(t)[0], lambda t: parts(t)[1], omega, 0.1 / n_steps, vectorized, ("loop:R", "loop:a", "omega")
    )
    S = _lift(conn, path, s, SO3.identity(), 1)
    if np.array_equal(R1, R0) and np.array_equal(a1, a0):
        H = S[-1]
    else:
        # ξ(1) = R(1)ᵗ A(1) S(1) = τ(q0) H with τ(q0) = R(0)ᵗ A(0); project on SO(3) (q closes to closure_tol)
        M = np.diag(1.0 / a0) @ R0 @ R1.T @ np.diag(a1) @ S[-1]
        U, _, Vt = np.linalg.svd(M)
        H = U @ Vt
    return (H, s, S) if return_lift else H


# -- small loops ----------------------------------------------------------------------------------
def _direction(u, name):
    u = np.asarray(u, dtype=float)
    if u.shape != (6,) or not np.all(np.isfinite(u)):
        raise ValueError(
            f"{name} must be a base direction (δθ_1, δθ_2, δθ_3, δa_1, δa_2, δa_3) of shape (6,); got {u!r}"
        )
    return u


def small_loop(a0, u, v, eps, R0=None):
    """The loop s ↦ (exp(x_rot(s)) R0, a0 + x_a(s)), x(s) = ε[(cos 2πs − 1) u + sin 2πs v] (x ∈ R⁶:
    rotation vector, then Δa).  Base point (R0, a0), oriented area π ε² in the (u, v) plane.

    Returns ``(loop, omega)``: the loop and its exact angular velocity ω(s) = dexp_{x_rot}(ẋ_rot);
    both accept scalars or arrays of s (pass ``vectorized=True`` to :func:`holonomy`)."""
    a0 = positive_axes("a0", a0)
    u, v = _direction(u, "u"), _direction(v, "v")
    R0 = SO3.identity() if R0 is None else SO3.check(np.asarray(R0, dtype=float), "R0", tol=ORTHO_TOL)
    tau = 2 * np.pi

    def x(s):
        s = np.asarray(s, dtype=float)[..., None]
        return eps * ((np.cos(tau * s) - 1) * u + np.sin(tau * s) * v)

    def dx(s):
        s = np.asarray(s, dtype=float)[..., None]
        return eps * tau * (-np.sin(tau * s) * u + np.cos(tau * s) * v)

    def loop(s):
        xs = x(s)
        return SO3.exp(xs[..., :3]) @ R0, a0 + xs[..., 3:]

    def omega(s):
        return SO3.dexp(x(s)[..., :3], dx(s)[..., :3])

    return loop, omega


def small_loop_prediction(conn, a0, u, v, eps):
    """Leading-order holonomy of :func:`small_loop`: ``exp(−2 π ε² F(u, v))`` (F at the base point)."""
    u, v = _direction(u, "u"), _direction(v, "v")
    return SO3.exp(-2 * np.pi * eps**2 * conn.curvature_form(a0, u, v))


def small_loop_errors(conn, a0, u, v, eps_values, n_steps=200):
    """Group distance ‖log(H_pred⁻¹ H)‖ between the computed and predicted holonomy for each ε, and
    the size of the prediction's angle 2πε²|F(u, v)|.  Returns ``(errors, angles)``."""
    errs, angles = [], []
    for eps in eps_values:
        loop, om = small_loop(a0, u, v, eps)
        H = holonomy(conn, loop, n_steps=n_steps, omega=om, vectorized=True)
        P = small_loop_prediction(conn, a0, u, v, eps)
        errs.append(float(np.linalg.norm(SO3.log(P.T @ H))))
        angles.append(float(np.linalg.norm(SO3.log(P))))
    return np.array(errs), np.array(angles)


#: planes of the small-loop study, (label, u, v) in chart velocities (ω, ȧ).  Since ω = e_k is the
#: base vector −R_{e_k}:  F(δa_1, rot e_3) = −T_13 e_3,  F(δa_2, rot e_1) = −T_21 e_1,
#: F(rot e_1, rot e_2) = F(R_{e_1}, R_{e_2}) = R_3 e_3 (non-abelian: R_3 contains Γ_1 Γ_2).
SMALL_LOOP_PLANES = (
    ("δa_1 ∧ rotation about e_3", np.array([0, 0, 0, 1.0, 0, 0]), np.array([0, 0, 1.0, 0, 0, 0])),
    ("δa_2 ∧ rotation about e_1", np.array([0, 0, 0, 0, 1.0, 0]), np.array([1.0, 0, 0, 0, 0, 0])),
    ("rotation about e_1 ∧ rotation about e_2", np.array([1.0, 0, 0, 0, 0, 0]), np.array([0, 1.0, 0, 0, 0, 0])),
)


def fit_slope(x, y):
    """Least-squares slope of log y against log x."""
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def plot_small_loop_holonomy(path, conns=None, a0=(1.3, 1.0, 0.7), eps_values=None, n_steps=200):
    """Plot holonomy error vs loop size ε (log–log) for small loops in the planes of
    ``SMALL_LOOP_PLANES``, for each connection; writes a PNG to ``path`` (matplotlib, Agg backend).

    Returns ``{(connection name, plane label): (eps, errors, fitted slope)}``; the expected slope is 3.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker


    if conns is None:
        conns = [connections.irrotational(), connections.falling_cat(), connections.s_type(-1.0)]
    eps_values = np.asarray(eps_values if eps_values is not None else np.geomspace(0.08, 0.005, 6))
    a0 = np.asarray(a0, dtype=float)
    fig, axes = plt.subplots(1, len(SMALL_LOOP_PLANES), figsize=(14, 4.2), sharey=True)
    out = {}
    for ax, (label, u, v) in zip(axes, SMALL_LOOP_PLANES):
        for conn in conns:
            errs, angles = small_loop_errors(conn, a0, u, v, eps_values, n_steps)
            if np.max(angles) > 0:
                slope = fit_slope(eps_values, errs)
                ax.loglog(eps_values, errs, "o-", label=f"{conn.name}: slope {slope:.2f}")
            else:  # F = 0 in this plane (e.g. S-type, rotations about e_1, e_2): H = I to round-off
                slope = float("nan")
                ax.plot([], [], "o-", label=f"{conn.name}: flat here, max error {np.max(errs):.0e}")
            out[(conn.name, label)] = (eps_values, errs, slope)
        top = max((e[0] for (_, lab), (_, e, _) in out.items() if lab == label and e[0] > 0), default=1e-6)
        ax.loglog(eps_values, top * (eps_values / eps_values[0]) ** 3, "k--", lw=1, label="ε³")
        ax.set_title(f"loop in the plane {label}", fontsize=10)
        ax.set_xlabel("loop radius ε (area πε²)")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("‖log(exp(−2πε² F)⁻¹ H)‖")
    fig.suptitle(f"Small-loop holonomy vs curvature (non-abelian Stokes), a0 = {a0.tolist()}", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return out


def plot_horizontal_lift(path, conn=None, a0=(1.3, 1.0, 0.7), n_steps=400):
    """Figure of a horizontal lift: for the falling-cat loop of docs/gauge.md, the base motion
    (axes a(s), rotation angle of R) and the lifted vortex frame S(s) (rotation angle and axis)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt


    conn = conn or connections.falling_cat()
    loop, om = falling_cat_loop(a0)
    H, s, S = holonomy(conn, loop, n_steps=n_steps, omega=om, vectorized=True, return_lift=True)
    Rs, a = loop(s)
    thR = np.linalg.norm(SO3.log(Rs), axis=-1)
    wS = SO3.log(S)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    axes[0].plot(s, a)
    axes[0].set_title("shape a(s)")
    axes[0].legend(["a1", "a2", "a3"], fontsize=8)
    axes[1].plot(s, np.degrees(thR))
    axes[1].set_title("boundary rotation |log R(s)| (deg)")
    axes[2].plot(s, np.degrees(wS))
    axes[2].set_title(f"vortex frame log S(s) (deg), {conn.name}")
    axes[2].legend(["θ1", "θ2", "θ3"], fontsize=8)
    for ax in axes:
        ax.set_xlabel("s")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return H


def falling_cat_loop(a0=(1.3, 1.0, 0.7), breathe=0.1, turn=1.0):
    """The worked example of docs/gauge.md, s ∈ [0, 1]: axes 1 and 2 breathe out of phase while the
    body turns about axis 3 and back,

        a_1(s) = a0_1 + b sin 2πs,   a_2(s) = a0_2 − b sin 2πs,   a_3 = a0_3,
        R(s) = exp(θ(s) e_3),        θ(s) = θ_max (1 − cos 2πs)/2       (b = breathe, θ_max = turn).

    The loop encloses the oriented area π b θ_max/2 in each of the (δa_1, θ) and (δa_2, θ) planes.
    Returns ``(loop, omega)`` with the exact ω(s) = θ'(s) e_3 (both vectorized in s)."""
    a0 = positive_axes("a0", a0)
    tau = 2 * np.pi

    def loop(s):
        s = np.asarray(s, dtype=float)
        th = turn * 0.5 * (1 - np.cos(tau * s))
        sn = breathe * np.sin(tau * s)
        rot = np.stack([np.zeros_like(th), np.zeros_like(th), th], axis=-1)
        da = np.stack([sn, -sn, np.zeros_like(sn)], axis=-1)
        return SO3.exp(rot), a0 + da

    def omega(s):
        s = np.asarray(s, dtype=float)
        w3 = turn * 0.5 * tau * np.sin(tau * s)
        return np.stack([np.zeros_like(w3), np.zeros_like(w3), w3], axis=-1)

    return loop, omega
