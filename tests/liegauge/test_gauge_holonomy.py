"""Horizontal lifts and holonomy (liegauge.holonomy): free Riemann dynamics is horizontal, lifts of
prescribed curves, holonomy of closed loops, small-loop holonomy vs curvature (non-abelian Stokes),
the falling-cat worked example of docs/gauge.md, and bad input.
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

import liegauge as lg
from liegauge import bundle as B
from liegauge import connections as C
from liegauge.groups import so3 as SO3
from validation.analysis import ORDER_TOL, fit_order  # STYLE.md convergence harness

# importlib, not `from liegauge import holonomy`: once liegauge re-exports the *function* holonomy,
# the package attribute `liegauge.holonomy` is that function and shadows the submodule
Hm = importlib.import_module("liegauge.holonomy")

#: DOP853 at rtol = atol = 1e-12 over t ≤ 1.2 with ~250 steps: global error ≲ 1e-11 (observed
#: 5e-12 to 7e-12 against the 4× finer Magnus lift below); the dense output is of the same order
DYN_TOL = 1e-10
ROUND = 1e-13
A0 = np.array([1.3, 1.0, 0.7])


def free_motion(conn):
    """Free Riemann dynamics (harmonic trap, k = 0.05) started on the horizontal space of ``conn``:
    λ = Γ(a)∘ω, i.e. C = 0 (irrotational) or L = 0 (falling cat).  Over t ≤ 1.2 the motion stays at
    least 0.3 from a collapse and 0.1 (relative) from a degenerate shape (asserted)."""
    model = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(k=0.05))
    w = np.array([0.6, -0.5, 0.8])
    rng = np.random.default_rng(0)
    y0 = model.state(
        a=A0,
        omega=w,
        lam=conn.christoffel(A0) * w,
        adot=np.array([0.05, -0.04, 0.03]),
        R=SO3.random(rng),
        S=SO3.random(rng),
    )
    T = 1.2
    sol = solve_ivp(model.rhs, (0, T), y0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
    assert sol.success
    ts = np.linspace(0, T, 61)
    Y = sol.sol(ts).T
    assert np.min(model.axes(Y)) > 0.3 and np.min(model.min_gap(Y)) > 0.1
    return model, sol, ts, Y


@pytest.mark.parametrize("name, momentum", [("irrotational", "C"), ("falling_cat", "L")])
def test_free_dynamics_is_horizontal(name, momentum):
    conn = getattr(C, name)()
    model, sol, ts, Y = free_motion(conn)
    # the conserved zero: C = 0 (resp. L = 0) all along
    assert np.max(np.abs(getattr(model, momentum)(Y))) < DYN_TOL
    # λ_k = Γ_k(a) ω_k at all times
    assert np.max(np.abs(model.lam(Y) - conn.christoffel(model.axes(Y)) * model.omega(Y))) < DYN_TOL
    # the bundle velocity ξ̇ is horizontal: ω(ξ̇) = 0, also for the chart-free connection forms
    xi, xidot = model.to_cartesian(Y)
    form = B.orthogonal_connection_form if name == "irrotational" else B.symmetric_connection_form
    for n in range(0, ts.size, 6):
        assert np.max(np.abs(conn.connection_form(xi[n], xidot[n]))) < DYN_TOL
        assert np.max(np.abs(form(xi[n], xidot[n]))) < DYN_TOL
    # and S(t) of the dynamics is the horizontal lift of its own base curve (R(t), a(t))
    S_dyn = model.S(Y)
    S_exact_w = Hm.horizontal_lift(
        conn,
        ts,
        lambda t: model.R(sol.sol(t)),
        lambda t: model.axes(sol.sol(t)),
        S_dyn[0],
        omega=lambda t: model.omega(sol.sol(t)),
        substeps=4,
    )
    assert np.max(np.abs(S_exact_w - S_dyn)) < DYN_TOL
    # from the samples alone (cubic interpolation, h = 0.02: error ~ h⁴ ≈ 1e-8 times derivatives)
    S_samp = Hm.horizontal_lift(conn, ts, model.R(Y), model.axes(Y), S_dyn[0])
    assert np.max(np.abs(S_samp - S_dyn)) < 1e-8


def test_lift_from_samples_is_fourth_order():
    """Sampled paths: local cubic interpolation in exponential coordinates → 4th order in the
    sample spacing (reference: the callable path with exact ω and 8 Magnus substeps)."""
    conn = C.falling_cat()
    u = lambda t: np.stack([0.8 * np.sin(t), 0.5 * np.cos(1.3 * t) - 0.5, 0.3 * t], -1)
    du = lambda t: np.stack([0.8 * np.cos(t), -0.65 * np.sin(1.3 * t), 0.3 + 0 * t], -1)
    Rf = lambda t: SO3.exp(u(t))
    wf = lambda t: SO3.dexp(u(t), du(t))  # exact: d/dt exp(u) = hat(dexp_u u̇) exp(u)
    af = lambda t: A0 + 0.1 * np.stack([np.sin(2 * t), np.cos(t) - 1, np.sin(t) ** 2], -1)
    T = 2.0
    ref = Hm.horizontal_lift(conn, np.linspace(0, T, 401), Rf, af, omega=wf, substeps=8, vectorized=True)[-1]
    ns = [20, 40, 80, 160]
    errs = []
    for n in ns:
        ts = np.linspace(0, T, n + 1)
        S = Hm.horizontal_lift(conn, ts, Rf(ts), af(ts))
        errs.append(np.linalg.norm(SO3.log(S[-1].T @ ref)))
    slope = fit_order(T / np.array(ns), errs)["order"]  # the one harness: all 4 points kept, 3.90
    assert abs(slope - 4) < ORDER_TOL, (slope, errs)
    # callables without ω: central differences of R(t) (step 6e-5: round-off ~2e-12 per node,
    # observed 1e-12) agree with the exact-ω lift
    S_fd = Hm.horizontal_lift(conn, np.linspace(0, T, 401), Rf, af, substeps=8, vectorized=True)[-1]
    assert np.linalg.norm(SO3.log(S_fd.T @ ref)) < 1e-10


def test_lift_is_right_invariant_in_S0():
    conn = C.irrotational()
    Rf = lambda t: SO3.exp(np.stack([t, 0.3 * t**2, -0.2 * t], -1))
    af = lambda t: A0 + 0.05 * np.stack([t, -t, t * t], -1)
    ts = np.linspace(0, 1, 11)
    S0 = SO3.exp(np.array([0.3, -1.0, 2.0]))
    S_id = Hm.horizontal_lift(conn, ts, Rf, af, vectorized=True)
    S_g = Hm.horizontal_lift(conn, ts, Rf, af, S0, vectorized=True)
    assert np.max(np.abs(S_g - S_id @ S0)) < ROUND  # Ṡ = ΛS is right-invariant: S(t) = U(t) S0
    # rigid: S constant
    assert np.max(np.abs(Hm.horizontal_lift(C.rigid(), ts, Rf, af, S0, vectorized=True) - S0)) < ROUND


# -- holonomy ---------------------------------------------------------------------------------------
def test_falling_cat_worked_example():
    """docs/gauge.md: the breathing-and-turning loop, with the falling-cat connection (L = 0)."""
    conn = C.falling_cat()
    loop, om = Hm.falling_cat_loop()
    H, s, S = Hm.holonomy(conn, loop, n_steps=200, omega=om, vectorized=True, return_lift=True)
    # abelian here (rotations about e_3 only): H = exp(φ e_3), φ = ∮ Γ_3(a(s)) θ'(s) ds (1-D quadrature)
    phi, _ = quad(lambda t: conn.christoffel(loop(t)[1])[2] * om(t)[2], 0, 1, epsabs=1e-13, limit=200)
    assert np.max(np.abs(SO3.log(H) - [0, 0, phi])) < 1e-11
    assert abs(phi - 0.0746425633) < 1e-9  # the number quoted in docs/gauge.md (4.277°)
    # L = 0 along the lifted curve, from the Cartesian formula L_lab = vee(m(ξ ξ̇ᵗ − ξ̇ ξᵗ)) with ξ̇ by
    # central differences of ξ(s) = R(s)ᵗ A(s) S(s) on the grid (error O(Δs²) ≈ 1e-4 relative)
    Rs, As = loop(s)
    xi = np.swapaxes(Rs, -1, -2) @ (As[:, :, None] * S)
    ds = s[1] - s[0]
    xidot = (xi[2:] - xi[:-2]) / (2 * ds)
    L_lab = SO3.vee(xi[1:-1] @ np.swapaxes(xidot, -1, -2) - xidot @ np.swapaxes(xi[1:-1], -1, -2))
    scale = np.max(np.linalg.norm(xidot, axis=(-2, -1)))
    assert np.max(np.abs(L_lab)) < 1e-3 * scale
    # while the Kelvin circulation is not zero (the fluid circulates internally)
    K = SO3.vee(np.swapaxes(xidot, -1, -2) @ xi[1:-1] - np.swapaxes(xi[1:-1], -1, -2) @ xidot)
    assert np.max(np.abs(K)) > 0.1 * scale


def test_falling_cat_dual_reading():
    """Dedekind duality ξ ↦ ξᵗ swaps (R, S) and (L, C): prescribing the internal motion (a(s), S(s))
    with L = 0 makes the body turn by ω = Γ^irr(a) λ — the horizontal lift of (S, a) for the
    irrotational connection.  Checked: L_lab = 0 along the resulting curve."""
    loop, om = Hm.falling_cat_loop()
    H, s, Rl = Hm.holonomy(C.irrotational(), loop, n_steps=200, omega=om, vectorized=True, return_lift=True)
    Ss, As = loop(s)  # the loop's rotation now plays the vortex frame S(s)
    xi = np.swapaxes(Rl, -1, -2) @ (As[:, :, None] * Ss)
    ds = s[1] - s[0]
    xidot = (xi[2:] - xi[:-2]) / (2 * ds)
    L_lab = SO3.vee(xi[1:-1] @ np.swapaxes(xidot, -1, -2) - xidot @ np.swapaxes(xi[1:-1], -1, -2))
    assert np.max(np.abs(L_lab)) < 1e-3 * np.max(np.linalg.norm(xidot, axis=(-2, -1)))
    # the net turn of the body per cycle (quoted in docs/gauge.md): the loop is abelian (all about
    # e_3), so the angle is the line integral ∮ Γ^irr_3(a(s)) θ'(s) ds — an independent 1-D
    # quadrature (asked for 1e-11 relative) against the Magnus lift (error O(h⁴) ~ 1e-10)
    from scipy.integrate import quad

    conn = C.irrotational()

    def integrand(s_):
        _, a_ = loop(np.array([s_]))
        return conn.christoffel(a_[0])[2] * om(np.array([s_]))[0][2]

    phi, _ = quad(integrand, 0.0, 1.0, epsabs=1e-13, epsrel=1e-11, limit=200)
    assert abs(SO3.log(H)[2] - phi) < 1e-9
    assert phi < 0  # the drop turns against the internal flow (−3.906°)


def test_holonomy_closing_up_to_K():
    """Loop closing in Q but not in the chart: half a turn about e_3 (R(1) = diag(−1, −1, 1) ∈ K).
    ξ(s) = exp(πs e_3)ᵗ A exp(πs Γ_3 e_3) gives ξ(1) = ξ(0)·exp(π(1 + Γ_3) e_3)."""
    for conn in (C.rigid(), C.irrotational(), C.falling_cat()):
        loop = lambda s: (SO3.exp(np.array([0, 0, np.pi * s])), A0)
        H = Hm.holonomy(conn, loop, n_steps=100)
        G3 = conn.christoffel(A0)[2]
        assert np.max(np.abs(H - SO3.exp(np.array([0, 0, np.pi * (1 + G3)])))) < 1e-10


def test_holonomy_of_contractible_back_and_forth_path_is_trivial():
    # a loop that retraces itself encloses no area: H = I for any connection
    conn = C.custom(lambda a: 0.3 + np.sin(a))
    loop = lambda s: (SO3.exp(np.array([0.4, -0.2, 0.9]) * np.sin(np.pi * s) ** 2), A0 + 0.1 * np.sin(np.pi * s) ** 2)
    H = Hm.holonomy(conn, loop, n_steps=200)
    assert np.max(np.abs(H - np.eye(3))) < 1e-10


@pytest.mark.parametrize("name", ["irrotational", "falling_cat"])
@pytest.mark.parametrize("plane", [0, 2])  # δa_1 ∧ rot e_3 (abelian), rot e_1 ∧ rot e_2 (non-abelian)
def test_small_loop_holonomy_converges_to_curvature(name, plane):
    """Non-abelian Stokes: H = exp(−2πε² F(u, v)) · (1 + O(ε³)) with F = τ*Ω from the field tensors
    (KN convention) — sign, factor and index of Eq.(fieldtensors) are what this measures."""
    conn = getattr(C, name)()
    label, u, v = Hm.SMALL_LOOP_PLANES[plane]
    eps = np.geomspace(0.04, 0.005, 4)
    errs, angles = Hm.small_loop_errors(conn, A0, u, v, eps, n_steps=100)
    assert np.all(angles > 0)
    slope = fit_order(eps, errs)["order"]  # the error's order in ε, by the one harness (4 points kept)
    assert abs(slope - 3) < ORDER_TOL, (label, slope, errs)
    assert np.all(errs / angles < eps * 3)  # relative error O(ε): the leading term is right
    # a wrong sign or a factor 2 in F would leave an O(ε²) error: the measured one is far below
    loop, om = Hm.small_loop(A0, u, v, eps[-1])
    H = Hm.holonomy(conn, loop, n_steps=100, omega=om, vectorized=True)
    P = Hm.small_loop_prediction(conn, A0, u, v, eps[-1])
    good = np.linalg.norm(SO3.log(P.T @ H))
    for wrong in (P.T, SO3.exp(0.5 * SO3.log(P)), P @ P):  # opposite sign, half, double
        assert good < 0.05 * np.linalg.norm(SO3.log(wrong.T @ H))


def test_small_loop_flat_planes():
    # S-type: Γ_2 = Γ_3 = 0 ⇒ F(∂/∂a_1, R_e3) = T_13 e_3 = 0 and R_3 = ½(Γ_3 − Γ_1Γ_2) = 0: H = I exactly
    conn = C.s_type(-1.0)
    for plane in (0, 2):
        _, u, v = Hm.SMALL_LOOP_PLANES[plane]
        errs, angles = Hm.small_loop_errors(conn, A0, u, v, [0.05], n_steps=50)
        assert angles[0] == 0 and errs[0] < ROUND


def test_plot_small_loop_holonomy(tmp_path):
    path = tmp_path / "small_loops.png"
    out = Hm.plot_small_loop_holonomy(
        path, conns=[C.irrotational(), C.s_type(-1.0)], eps_values=np.geomspace(0.04, 0.005, 4), n_steps=60
    )
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    # these slopes are liegauge.holonomy.fit_slope's (the plot's legend; liegauge does not import validation)
    slopes = [v[2] for v in out.values() if np.isfinite(v[2])]
    assert len(slopes) == 4 and all(abs(s - 3) < ORDER_TOL for s in slopes)


def test_plot_horizontal_lift(tmp_path):
    path = tmp_path / "lift.png"
    H = Hm.plot_horizontal_lift(path, n_steps=100)
    assert path.stat().st_size > 10_000 and SO3.orthogonality_defect(H) < ROUND


# -- bad input -----------------------------------------------------------------------------------------
def test_open_loop_is_refused_with_the_gap():
    loop = lambda s: (SO3.exp(np.array([0, 0, 0.3 * s])), A0 + np.array([0.01 * s, 0, 0]))
    with pytest.raises(ValueError, match=r"does not close: ‖q\(1\) − q\(0\)‖/‖q\(0\)‖ = [0-9.e-]+ > closure_tol"):
        Hm.holonomy(C.irrotational(), loop)


@pytest.mark.parametrize(
    "loop, msg",
    [
        (lambda s: np.eye(3), "pair"),
        (lambda s: (2 * np.eye(3), A0), "orthogonal"),
        (lambda s: (np.eye(3), np.array([1.0, -1.0, 0.5])), "positive"),
    ],
)
def test_bad_loops(loop, msg):
    with pytest.raises(ValueError, match=msg):
        Hm.holonomy(C.rigid(), loop)


def test_bad_lift_input():
    conn = C.irrotational()
    ts = np.linspace(0, 1, 5)
    R = SO3.exp(np.outer(ts, [0, 0, 0.5]))
    a = np.tile(A0, (5, 1))
    with pytest.raises(ValueError, match=r"R_path must have shape \(len\(ts\), 3, 3\)"):
        Hm.horizontal_lift(conn, ts, R[:4], a)
    with pytest.raises(ValueError, match="a_path must have shape"):
        Hm.horizontal_lift(conn, ts, R, a[:, :2])
    with pytest.raises(ValueError, match="strictly increasing"):
        Hm.horizontal_lift(conn, ts[::-1], R, a)
    with pytest.raises(ValueError, match="both"):
        Hm.horizontal_lift(conn, ts, lambda t: np.eye(3), a)
    with pytest.raises(ValueError, match="turns by"):
        Hm.horizontal_lift(conn, ts, SO3.exp(np.outer(ts, [0, 0, 6.0])), a)
    with pytest.raises(ValueError, match="S0"):
        Hm.horizontal_lift(conn, ts, R, a, S0=2 * np.eye(3))
    with pytest.raises(ValueError, match="positive"):
        Hm.horizontal_lift(conn, ts, R, -a)
    with pytest.raises(ValueError, match="Connection"):
        Hm.horizontal_lift(lambda a: a, ts, R, a)
    with pytest.raises(ValueError, match="substeps"):
        Hm.horizontal_lift(conn, ts, R, a, substeps=0)
