"""Tests of the heyoka reference models (validation.heyoka_models).

Independent answers used here: closed-form solutions (symmetric top, harmonic trap), mpmath
evaluations of Carlson's integrals at 50 digits and their finite differences (for the carried
elliptic-integral closures), mpmath quadrature (the K_p closure), the hand-written numpy vector
fields of liegauge (the heyoka ones are derived separately, with heyoka.diff), and scipy's
DOP853.  Each tolerance says where it comes from.
"""

from __future__ import annotations

import math

import heyoka as hy
import mpmath
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import liegauge as lg
from liegauge import potentials as P
from validation import cases
from validation import heyoka_models as hm
from validation.analysis import loglog_slope

pytestmark = pytest.mark.heyoka

EPS = np.finfo(float).eps
EPS128 = 2.0**-112
SG = P.SelfGravity(G=1.0) + P.Polytrope(kappa=0.3, gamma=5.0 / 3.0)
PAIRS = hm.PAIRS


def rhs_cfunc(system, fp):
    return hy.cfunc([r for _, r in system.sys], system.variables, fp_type=hm.FP_TYPES[fp], compact_mode=True)


def rng_state(model, seed=0):
    rng = np.random.default_rng(seed)
    a = np.array([1.4, 1.0, 0.75]) + 0.05 * rng.standard_normal(3)
    R = lg.SO3.exp(rng.standard_normal(3))
    S = lg.SO3.exp(rng.standard_normal(3))
    return model.state(
        a=a,
        omega=0.4 * rng.standard_normal(3),
        lam=0.4 * rng.standard_normal(3),
        adot=0.1 * rng.standard_normal(3),
        R=R,
        S=S,
    )


# ---------------------------------------------------------------------------------------------
# the closures of the carried elliptic integrals, at 50 digits


def mp_FJ(X):
    """(F, J0, J1, J2) of q = X Xᵗ by direct quadrature-free formulas at the current mp precision."""
    q = X * X.T
    x = mpmath.eigsy(q, eigvals_only=True)
    x = [x[i] for i in range(3)]
    F = mpmath.elliprf(*x)
    d = [mpmath.elliprd(x[i], x[j], x[k]) for i, j, k in PAIRS]
    c = [1 / ((x[(k + 1) % 3] - x[k]) * (x[(k + 2) % 3] - x[k])) for k in range(3)]
    J = [mpmath.mpf(2) / 3 * sum(c[k] * (-x[k]) ** n * d[k] for k in range(3)) for n in range(3)]
    return [F] + J


def test_cartesian_closure_K_from_quadrature():
    """The 3×3 system of heyoka_models for K0..K2 (and K3, K4 by elimination) reproduces
    K_p = ∫ tᵖ Δ^(−5/2) dt by mpmath quadrature (25 digits; quadrature accuracy ~1e-20)."""
    with mpmath.workdps(25):
        x = [mpmath.mpf("2.1"), mpmath.mpf("1.0"), mpmath.mpf("0.45")]
        I1, I2, I3 = sum(x), x[0] * x[1] + x[1] * x[2] + x[2] * x[0], x[0] * x[1] * x[2]
        Delta = lambda t: (t + x[0]) * (t + x[1]) * (t + x[2])  # noqa: E731
        quad = lambda f: mpmath.quad(f, [0, 1, 10, mpmath.inf])  # noqa: E731
        J = [quad(lambda t, n=n: t**n * Delta(t) ** mpmath.mpf(-1.5)) for n in range(3)]
        K = [quad(lambda t, n=n: t**n * Delta(t) ** mpmath.mpf(-2.5)) for n in range(5)]
        M = mpmath.matrix([[I2, 2 * I1, 3], [3 * I3, 2 * I2, I1], [I1 * I3, I1 * I2 - 3 * I3, I1**2 - 2 * I2]])
        r = mpmath.matrix(
            [mpmath.mpf(2) / 3 * I3 ** mpmath.mpf(-1.5), mpmath.mpf(7) / 3 * J[0], I1 * J[0] - mpmath.mpf(5) / 3 * J[1]]
        )
        k = mpmath.lu_solve(M, r)
        K3 = J[0] - I3 * k[0] - I2 * k[1] - I1 * k[2]
        K4 = J[1] - I3 * k[1] - I2 * k[2] - I1 * K3
        for got, want in zip([k[0], k[1], k[2], K3, K4], K):
            assert abs(got - want) <= 1e-18 * abs(want)
        # the 5×5 determinant is minus the discriminant (the spheroid singularity of the closure)
        A = mpmath.matrix(
            [
                [I2, 2 * I1, 3, 0, 0],
                [0, I2, 2 * I1, 3, 0],
                [0, 0, I2, 2 * I1, 3],
                [I3, I2, I1, 1, 0],
                [0, I3, I2, I1, 1],
            ]
        )
        disc = ((x[0] - x[1]) * (x[1] - x[2]) * (x[2] - x[0])) ** 2
        assert abs(mpmath.det(A) + disc) <= 1e-20 * disc
        # the identities kept as run-time diagnostics
        assert abs(3 * J[2] + 2 * I1 * J[1] + I2 * J[0] - 2 / mpmath.sqrt(I3)) <= 1e-18
        F = mpmath.elliprf(*x)
        assert abs((I1 * J[2] + 2 * I2 * J[1] + 3 * I3 * J[0]) / 2 - F) <= 1e-18


def test_cartesian_selfgravity_rhs_against_finite_differences():
    """The heyoka right-hand side of the carried (F, J0, J1, J2) and the self-gravity force,
    evaluated in real128, equal central differences of the 50-digit mpmath values along
    ξ̇ = η (step 1e-15: truncation ~1e-30, round-off ~1e-35).  Tolerance 1e-28 relative: real128
    evaluation of the Cramer solution (~100 ulp of 2e-34, times the conditioning of the 3×3
    system, ≈ 1/disc ≈ 1e3 here)."""
    model = lg.RiemannEllipsoid(SG, mass=1.3, radius=0.9)  # M, R0 ≠ 1 so that wrong factors show
    sysq = hm.riemann_cartesian_system(model, "real128")
    cf = rhs_cfunc(sysq, "real128")
    rng = np.random.default_rng(3)
    xi = np.diag([1.5, 1.0, 0.7]) @ lg.SO3.exp(0.3 * rng.standard_normal(3)) + 0.05 * rng.standard_normal((3, 3))
    xi = lg.SO3.exp(rng.standard_normal(3)) @ xi
    eta = 0.3 * rng.standard_normal((3, 3))
    with mpmath.workdps(50):
        c = -mpmath.mpf(3) / 5 * mpmath.mpf(1.3) ** 2 / mpmath.mpf(0.9)  # −(3/5) G M²/R0, float64 M, R0
        X = mpmath.matrix(xi.tolist())
        E = mpmath.matrix(eta.tolist())
        aux = mp_FJ(X)
        h = mpmath.mpf("1e-15")
        up, dn = mp_FJ(X + h * E), mp_FJ(X - h * E)
        want_aux = [(u - d) / (2 * h) for u, d in zip(up, dn)]
        # force −∂(c F)/∂ξ_ij by central differences, plus the smooth polytrope part by hand
        force = []
        for i in range(3):
            for j in range(3):
                Eij = mpmath.zeros(3, 3)
                Eij[i, j] = 1
                dF = (mp_FJ(X + h * Eij)[0] - mp_FJ(X - h * Eij)[0]) / (2 * h)
                force.append(-c * dF)
        det = mpmath.det(X)
        cof = (X**-1).T * det
        kappa, gamma = mpmath.mpf(0.3), mpmath.mpf(5.0 / 3.0)
        for i in range(3):
            for j in range(3):
                force[3 * i + j] -= kappa * (1 - gamma) * det ** (-gamma) * cof[i, j]
        m = mpmath.mpf(float(model.m))  # the model's float64 m = M R0²/5
        state = [mpmath.mpf(float(v)) for v in xi.ravel()] + [mpmath.mpf(float(v)) for v in eta.ravel()] + aux
        Y = np.array([[hy.real128(mpmath.nstr(v, 45))] for v in state], dtype=hy.real128)
        out = cf(Y)[:, 0]
        for n in range(4):
            got = mpmath.mpf(str(out[18 + n]))
            assert abs(got - want_aux[n]) <= 1e-28 * abs(want_aux[n]), (n, got, want_aux[n])
        for n in range(9):
            got = mpmath.mpf(str(out[9 + n]))
            want = force[n] / m
            assert abs(got - want) <= 1e-28 * max(abs(want), 1), (n, got, want)


def test_chart_selfgravity_rhs_against_finite_differences():
    """Chart closure: dR_F/dt and dD_i/dt from the heyoka system (real128) equal central
    differences of 50-digit mpmath R_F(a²), R_D(...) along ȧ (tolerance as above)."""
    model = lg.RiemannEllipsoid(SG, mass=1.3, radius=0.9)
    sysq = hm.riemann_chart_system(model, "real128")
    cf = rhs_cfunc(sysq, "real128")
    y = rng_state(model, seed=5)
    with mpmath.workdps(50):
        a = [mpmath.mpf(float(v)) for v in model.axes(y)]
        # ȧ = p/m with the float64 m = M R0²/5 of the model (the problem's data)
        ad = [mpmath.mpf(float(v)) / mpmath.mpf(float(model.m)) for v in model.p(y)]

        def vals(aa):
            x = [v * v for v in aa]
            return [mpmath.elliprf(*x)] + [mpmath.elliprd(x[i], x[j], x[k]) for i, j, k in PAIRS]

        h = mpmath.mpf("1e-15")
        aux = vals(a)
        want = [
            (u - d) / (2 * h)
            for u, d in zip(vals([a[i] + h * ad[i] for i in range(3)]), vals([a[i] - h * ad[i] for i in range(3)]))
        ]
        state = [mpmath.mpf(float(v)) for v in y] + aux
        Y = np.array([[hy.real128(mpmath.nstr(v, 45))] for v in state], dtype=hy.real128)
        out = cf(Y)[:, 0]
        for n in range(4):
            got = mpmath.mpf(str(out[30 + n]))
            assert abs(got - want[n]) <= 1e-28 * abs(want[n]), (n, got, want[n])


# ---------------------------------------------------------------------------------------------
# heyoka vector fields against the hand-written numpy ones (independent derivations)


@pytest.mark.parametrize("potential", [P.Quartic(k=1.0, g=0.3), SG], ids=["quartic", "selfgravity"])
def test_chart_rhs_matches_liegauge(potential):
    """heyoka chart field (ṗ = −heyoka.diff(H, a); carried R_F, R_D exact) equals
    RiemannEllipsoid.rhs (hand-written ∂H/∂a, scipy R_D) to 1e-13 relative (round-off of the
    (a_i − a_j)⁻³ terms: ~10² ε times the gap conditioning)."""
    model = lg.RiemannEllipsoid(potential, mass=1.3, radius=0.9)
    S = hm.riemann_chart_system(model)
    cf = rhs_cfunc(S, "double")
    for seed in range(3):
        y = rng_state(model, seed)
        state = np.array(S.system_state0(y), dtype=float)
        got = cf(state[:, None])[:30, 0]
        want = model.rhs(0.0, y)
        assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))


@pytest.mark.parametrize(
    "potential",
    [P.Harmonic(k=1.3), P.Quartic(k=1.0, g=0.3), P.Polytrope(0.3, 5 / 3) + P.Harmonic(0.5), SG],
    ids=["harmonic", "quartic", "polytrope", "selfgravity"],
)
def test_cartesian_rhs_matches_liegauge(potential):
    """heyoka Cartesian force (V in the invariants of q, heyoka.diff; self-gravity from the carried
    J's) equals RiemannEllipsoid.cartesian_rhs (SVD + ∂V/∂a) to 1e-12 relative (SVD round-off
    ~1e-15 amplified by 1/gap ~ 10, and the partial-fraction J's cancellation)."""
    model = lg.RiemannEllipsoid(potential, mass=1.3, radius=0.9)
    S = hm.riemann_cartesian_system(model)
    cf = rhs_cfunc(S, "double")
    for seed in range(3):
        y = rng_state(model, seed)
        state = np.array(S.system_state0(y), dtype=float)
        got = cf(state[:, None])[:18, 0]
        want = model.cartesian_rhs(0.0, state[:18])
        assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


def test_rotvib_rhs_matches_liegauge():
    model = lg.RotationVibration(P.Quartic(1.0, 0.3) + P.Polytrope(0.2, 1.4), mass=1.3, radius=0.9)
    S = hm.rotation_vibration_system(model)
    cf = rhs_cfunc(S, "double")
    y = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), adot=(0.05, -0.02, 0.03), R=lg.SO3.exp([0.3, 0.1, -0.7]))
    got = cf(np.asarray(y)[:, None])[:, 0]
    want = model.rhs(0.0, y)
    assert np.max(np.abs(got - want)) <= 1e-13 * np.max(np.abs(want))


def test_unsupported_potentials_are_refused_with_a_reason():
    sigma = lg.RiemannEllipsoid(P.SurfaceTension(0.1))
    with pytest.raises(NotImplementedError, match="SurfaceTension"):
        hm.riemann_chart_system(sigma)
    with pytest.raises(NotImplementedError, match="Cartesian"):
        hm.riemann_cartesian_system(sigma)
    custom = lg.RiemannEllipsoid(
        P.Custom(lambda a: np.sum(a**6, -1), lambda a: 6 * a**5, heyoka=lambda a: a[0] ** 6 + a[1] ** 6 + a[2] ** 6)
    )
    with pytest.raises(NotImplementedError, match="cartesian_potential"):
        hm.riemann_cartesian_system(custom)

    # with a user Cartesian expression (Σ a⁶ = tr q³) it works and matches the chart form
    def tr_q3(xi):
        q = hm._matmul(xi, hm._transpose(xi))
        return hm._frob(hm._matmul(q, q), q)

    S = hm.riemann_cartesian_system(custom, cartesian_potential=tr_q3)
    y = rng_state(custom, 1)
    state = np.array(S.system_state0(y), dtype=float)
    got = rhs_cfunc(S, "double")(state[:, None])[:18, 0]
    want = custom.cartesian_rhs(0.0, state[:18])
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))


# ---------------------------------------------------------------------------------------------
# exact solutions


def _hat128(w):
    z = hy.real128(0)
    return [[z, w[2], -w[1]], [-w[2], z, w[0]], [w[1], -w[0], z]]


def _mm(A, B):
    return [[sum((A[i][k] * B[k][j] for k in range(3)), hy.real128(0)) for j in range(3)] for i in range(3)]


def _exp128(w):
    """exp(hat(w)) in real128 by Rodrigues' formula (paper convention, SPEC §1)."""
    th = np.sqrt(np.array([sum((x * x for x in w), hy.real128(0))], dtype=hy.real128))[0]
    W = _hat128(w)
    W2 = _mm(W, W)
    s = np.sin(np.array([th], dtype=hy.real128))[0] / th
    c = (1 - np.cos(np.array([th], dtype=hy.real128))[0]) / (th * th)
    return [[(1 if i == j else 0) + s * W[i][j] + c * W2[i][j] for j in range(3)] for i in range(3)]


def symmetric_top_exact(I1, I3, L0, t):
    """L = exp(ν t e3) L0 and R = exp(ν t e3) exp((t/I1) L_lab) (R0 = I), ν = L3 (1/I3 − 1/I1);
    derived from ω = L/I1 + ν e3 and hat(R w) = R hat(w) Rᵗ (see cases.rigid_symmetric_top)."""
    q = lambda v: hy.real128(float(v))  # noqa: E731
    I1, I3, t = q(I1), q(I3), q(t)
    L0 = [q(v) for v in L0]
    nu = L0[2] * (1 / I3 - 1 / I1)
    Q = _exp128([q(0), q(0), nu * t])
    Pm = _exp128([v * t / I1 for v in L0])
    R = _mm(Q, Pm)
    L = [sum((Q[i][k] * L0[k] for k in range(3)), q(0)) for i in range(3)]
    return np.array([R[i][j] for i in range(3) for j in range(3)] + L, dtype=hy.real128)


@pytest.mark.parametrize("fp,tol", [("double", 1e-13), ("real128", 1e-29)])
def test_symmetric_top_exact(fp, tol):
    """Rigid body vs the exact regular precession at t = 100.  Tolerances: double — Brouwer-law
    round-off ~ε √steps growing linearly in phase (≈ 250 steps ⇒ ~1e-14); real128 — same with
    ε₁₂₈ = 1.9e-34 (⇒ ~1e-31; 1e-29 leaves a margin for the real128 sin/cos of the check)."""
    case = cases.get("rigid_symmetric_top")
    body = case.make_model()
    S = hm.system_for(body, fp=fp)
    run = hm.integrate(S, S.system_state0(case.initial_state()), [0.0, 50.0, 100.0])
    exact = symmetric_top_exact(1.0, 0.5, (0.6, 0.0, 0.8), 100.0)
    err = np.max(np.abs((np.asarray(run.Y[-1]).astype(hy.real128) - exact).astype(float)))
    assert err <= tol
    if fp == "double":  # the exact solution is sensitive to the hat convention: a transposed hat fails
        wrong = symmetric_top_exact(1.0, 0.5, (0.6, 0.0, 0.8), -100.0)
        assert np.max(np.abs((np.asarray(run.Y[-1]).astype(hy.real128) - wrong).astype(float))) > 1e-2


def test_harmonic_cartesian_exact_in_both_precisions():
    """riemann_harmonic_triaxial: ξ(t) = ξ0 cos Ωt + (η0/Ω) sin Ωt, Ω = √(k/m).  At t = 100
    (≈ 36 periods): double within 1e-13 of exact (Brouwer growth of ε over ~200 steps, linear
    phase drift), real128 within 1e-29."""
    case = cases.get("riemann_harmonic_triaxial")
    model = case.make_model()
    for fp, tol in (("double", 1e-13), ("real128", 1e-29)):
        S = hm.system_for(model, fp=fp)
        s0 = S.system_state0(case.initial_state())
        run = hm.integrate(S, s0, [0.0, 100.0])
        Y0 = np.asarray(s0, dtype=hy.real128)
        Om = np.sqrt(np.array([hy.real128(1.0) / hy.real128(float(model.m))], dtype=hy.real128))[0]
        th = np.array([Om * hy.real128(100.0)], dtype=hy.real128)
        cos, sin = np.cos(th)[0], np.sin(th)[0]
        exact = np.concatenate([Y0[:9] * cos + Y0[9:] / Om * sin, -Y0[:9] * Om * sin + Y0[9:] * cos])
        err = np.max(np.abs((np.asarray(run.Y[-1]).astype(hy.real128) - exact).astype(float)))
        assert err <= tol, (fp, err)


# ---------------------------------------------------------------------------------------------
# cross-checks between forms and with scipy


def test_cartesian_and_chart_models_agree_quartic():
    """riemann_quartic for t ≤ 20 (non-degenerate, though a2 + a3 comes within 0.02 at t ≈ 4):
    ξ from the chart model vs the Cartesian model within 1e-11 (both at tol 1e-16; the chart's
    ~10× more steps near the near-singularity and 1/gap amplification of round-off, measured
    ~1e-13)."""
    case = cases.get("riemann_quartic")
    model = case.make_model()
    y0 = case.initial_state()
    t = np.linspace(0.0, 20.0, 41)
    runs = {}
    for form in ("cartesian", "chart"):
        S = hm.system_for(model, form)
        runs[form] = (S, hm.integrate(S, S.system_state0(y0), t))
    Xc = runs["cartesian"][0].cartesian(runs["cartesian"][1].Y)
    Xk = runs["chart"][0].cartesian(runs["chart"][1].Y)
    assert np.max(np.abs(Xc - Xk)) <= 1e-11
    # and the chart model's own invariants hold
    inv = runs["chart"][0].invariants(runs["chart"][1].Y)
    assert np.max(np.abs(inv["energy"] - inv["energy"][0])) <= 1e-12 * abs(inv["energy"][0])


def test_double_heyoka_agrees_with_dop853():
    """heyoka (double, tol 1e-16) vs scipy DOP853 at rtol = atol = 1e-13 on independent code
    paths (heyoka expressions vs liegauge's numpy fields): within 1e-10, the global error DOP853
    accumulates at that tolerance over t = 10 (measured ~1e-12)."""
    t = np.linspace(0.0, 10.0, 11)
    case = cases.get("riemann_quartic")
    model = case.make_model()
    y0 = case.initial_state()
    S = hm.system_for(model)
    run = hm.integrate(S, S.system_state0(y0), t)
    sol = solve_ivp(
        model.cartesian_rhs, (0, 10), model.to_cartesian_flat(y0), method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t
    )
    assert np.max(np.abs(sol.y.T - run.Y[:, :18])) <= 1e-10
    body_case = cases.get("rigid_asymmetric")
    body = body_case.make_model()
    Sb = hm.system_for(body)
    yb = body_case.initial_state()
    runb = hm.integrate(Sb, Sb.system_state0(yb), t)
    solb = solve_ivp(body.rhs, (0, 10), yb, method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t)
    assert np.max(np.abs(solb.y.T - runb.Y)) <= 1e-10


@pytest.mark.parametrize("form", ["cartesian", "chart"])
def test_carried_elliptic_integrals_match_scipy(form):
    """riemann_selfgravity_polytrope, t ≤ 100: the carried (F, J0, J1, J2) (Cartesian) or
    (R_F, D_1..3) (chart) equal scipy's values along the trajectory to 1e-12 relative (issue 4;
    measured ≤ 5e-14, most of it the cancellation in scipy's partial fractions for J), and the
    closure identities hold to 1e-13; the energy with the carried R_F is conserved to 1e-14."""
    case = cases.get("riemann_selfgravity_polytrope")
    model = case.make_model()
    S = hm.system_for(model, form)
    run = hm.integrate(S, S.system_state0(case.initial_state()), np.linspace(0.0, case.t_end, 201))
    Y = np.asarray(run.Y, dtype=float)
    exact = hm.cartesian_aux_scipy(Y[:, :18]) if form == "cartesian" else hm.chart_aux_scipy(Y[:, 18:21])
    rel = np.abs(Y[:, -4:] - exact) / np.abs(exact)
    assert np.max(rel) <= 1e-12
    inv = S.invariants(Y)
    for k in [k for k in inv if k.startswith("aux_")]:
        assert np.max(np.abs(inv[k])) <= 1e-13, k
    assert np.max(np.abs(inv["energy"] - inv["energy"][0])) <= 1e-14 * abs(inv["energy"][0])
    # bounded, triaxial, rotating: the case's claims
    sv = np.linalg.svd(Y[:, :9].reshape(-1, 3, 3), compute_uv=False) if form == "cartesian" else np.abs(Y[:, 18:21])
    assert 0.8 < sv.min() and sv.max() < 2.6
    gaps = np.min(np.abs(sv[:, :, None] - sv[:, None, :]) + 9 * np.eye(3), axis=(1, 2)) / sv.max(axis=1)
    assert gaps.min() > 0.04


def test_chart_from_cartesian_handles_det_below_zero():
    """The harmonic trap turns every ellipsoid inside out (det ξ(t + π/Ω) = −det ξ(t)); the chart
    representative used then reproduces ξ and the conserved L_lab, K."""
    case = cases.get("riemann_harmonic_triaxial")
    model = case.make_model()
    Y = model.to_cartesian_flat(case.initial_state())
    Yneg = Y.copy()
    Yneg[:9] *= -1
    Yneg[9:] *= -1
    y = hm.chart_from_cartesian(model, Yneg)
    assert np.all(model.axes(y) < 0)
    assert np.allclose(model.to_cartesian_flat(y), Yneg, atol=1e-14)
    xi, xd = Y[:9].reshape(3, 3), Y[9:].reshape(3, 3)
    assert np.allclose(model.L_lab(y), model.cartesian_L_lab(xi, xd), atol=1e-14)
    assert np.allclose(model.kelvin(y), model.cartesian_kelvin(xi, xd), atol=1e-14)


def test_integration_failure_is_reported():
    """A potential unbounded below (V = −Σ a⁴) blows up in finite time: IntegrationError, not NaNs."""
    pot = P.Custom(
        lambda a: -np.sum(a**4, -1) / 4, lambda a: -(a**3), heyoka=lambda a: -(a[0] ** 4 + a[1] ** 4 + a[2] ** 4) / 4
    )
    model = lg.RotationVibration(pot)
    S = hm.system_for(model)
    y0 = model.state(a=(1.3, 1.0, 0.7), adot=(1.0, 0.0, 0.0))
    with pytest.raises(hm.IntegrationError, match="outcome"):
        hm.integrate(S, S.system_state0(y0), [0.0, 100.0])


# ---------------------------------------------------------------------------------------------
# Brouwer's law and cost (slow)


@pytest.mark.slow
def test_brouwer_law_rigid_body():
    """16 perturbed asymmetric rigid bodies, double, tol 1e-16, high accuracy: the RMS relative
    energy error grows like √t (slope 0.5 ± 0.15) over t = 10 → 1e5 (4 decades).  The energy of
    each double state is evaluated in extended precision (np.longdouble) so that the evaluation's
    own round-off (~1e-16) does not flatten the early times."""
    body = lg.RigidBody((2.0, 1.0, 2.0 / 3.0))
    S = hm.system_for(body)
    rng = np.random.default_rng(7)
    t = np.geomspace(10.0, 1e5, 25)
    grid = np.concatenate([[0.0], t])
    I = np.asarray(body.inertia, dtype=np.longdouble)
    errs = []
    ta = None
    for _ in range(16):
        L0 = np.array([np.cos(1.1), 0.0, np.sin(1.1)]) + 0.05 * rng.standard_normal(3)
        y0 = body.state(L=L0)
        s0 = S.system_state0(y0)
        if ta is None:
            ta = S.integrator(s0)
        run = hm.integrate(S, s0, grid, ta=ta)
        L = run.Y[:, 9:].astype(np.longdouble)
        E = 0.5 * np.sum(L * L / I, axis=1)
        errs.append((E[1:] - E[0]) / E[0])
    rms = np.sqrt(np.mean(np.square(np.array(errs, dtype=float)), axis=0))
    slope, _ = loglog_slope(t, rms)  # Brouwer: the RMS itself, not drift_fit's running maximum
    assert abs(slope - 0.5) <= 0.15, (slope, rms)
    assert rms[-1] < 1e-12  # and the size is Brouwer's: ~1e-16 × √(steps ≈ 2.5e5) ≈ 1e-13


@pytest.mark.slow
def test_brouwer_law_quartic_ellipsoid():
    """Same on the nonlinear Riemann ellipsoid (Cartesian, riemann_quartic perturbed),
    t = 10 → 1e4 (3 decades), energy in extended precision."""
    case = cases.get("riemann_quartic")
    model = case.make_model()
    S = hm.system_for(model)
    rng = np.random.default_rng(11)
    t = np.geomspace(10.0, 1e4, 19)
    grid = np.concatenate([[0.0], t])
    m = np.longdouble(model.m)
    errs = []
    ta = None
    for _ in range(16):
        Y0 = model.to_cartesian_flat(case.initial_state()) + 1e-3 * rng.standard_normal(18)
        s0 = list(Y0)
        if ta is None:
            ta = S.integrator(s0)
        run = hm.integrate(S, s0, grid, ta=ta)
        Y = run.Y.astype(np.longdouble)
        xi = Y[:, :9].reshape(-1, 3, 3)
        q = np.einsum("nij,nkj->nik", xi, xi)
        E = (
            0.5 * m * np.sum(Y[:, 9:] ** 2, axis=1)
            + 0.5 * np.trace(q, axis1=1, axis2=2)
            + 0.075 * np.sum(q * q, axis=(1, 2))
        )
        errs.append((E[1:] - E[0]) / E[0])
    rms = np.sqrt(np.mean(np.square(np.array(errs, dtype=float)), axis=0))
    slope, _ = loglog_slope(t, rms)  # Brouwer: the RMS itself, not drift_fit's running maximum
    assert abs(slope - 0.5) <= 0.15, (slope, rms)


@pytest.mark.slow
def test_cost_per_step(capsys):
    """µs per Taylor step (propagate_until, no dense output) on the rigid body and the harmonic and
    quartic ellipsoids (Cartesian), double and real128; printed for the README.  Guards: double
    under 50 µs/step (a JIT or compact-mode regression shows), real128 at least 20× dearer."""
    rows = []
    for name, t_dbl, t_q in (
        ("rigid_asymmetric", 2e4, 100.0),
        ("riemann_harmonic_triaxial", 2e4, 100.0),
        ("riemann_quartic", 2e3, 20.0),
    ):
        case = cases.get(name)
        model = case.make_model()
        cost = {}
        for fp, T in (("double", t_dbl), ("real128", t_q)):
            S = hm.system_for(model, fp=fp)
            ta = S.integrator(S.system_state0(case.initial_state()))
            import time

            w = time.perf_counter()
            res = ta.propagate_until(hm.FP_TYPES[fp](T))
            cost[fp] = 1e6 * (time.perf_counter() - w) / res[3]
        rows.append((name, cost["double"], cost["real128"]))
    with capsys.disabled():
        print("\nheyoka cost per step (µs):")
        for name, d, q in rows:
            print(f"  {name:28s} double {d:8.2f}   real128 {q:9.1f}   ratio {q / d:6.0f}")
    for _, d, q in rows:
        assert d < 50 and q > 20 * d
    assert math.isfinite(sum(r[1] for r in rows))
