"""Tests of the relative equilibria (liegauge.equilibria, issue 7).

Independent answers used here, never the module's own output:

* published values: Chandrasekhar, *Ellipsoidal Figures of Equilibrium* (1969) [EFE], and the
  Tohline wiki pages quoted at each test (which quote EFE and Chandrasekhar 1965, ApJ 142, 890);
* an mpmath recomputation of the index symbols from their defining integrals (EFE §21) and of
  Chandrasekhar's own forms of the conditions (Jacobi: a1²a2²A12 = a3²A3, Ω² = 2B12, EFE §39;
  S-type: the Euler equation for his velocity field u = (−a1²ζ x2, a2²ζ x1, 0)/(a1²+a2²), EFE §48),
  which share no code with the chart/Hamiltonian route of the module;
* identities: Dedekind's theorem (EFE §47), zero circulation of the irrotational f = −2 sequence,
  the scalar virial theorem 2T + W + 3Π = 0 (EFE §11);
* dynamics: scipy DOP853 on the RiemannEllipsoid chart ODE of the compressible model.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import liegauge as lg
from liegauge import equilibria as eqm
from liegauge.potentials import Harmonic, SelfGravity
from liegauge.riemann import ChartSingularError

EPS = np.finfo(float).eps
G, MASS, RADIUS = 0.8, 1.3, 0.9  # not 1, so that a wrong power of G, M or R0 shows

mpmath.mp.dps = 20


# ------------------------------------------------------------------------------------------
# independent mpmath index symbols (EFE §21: A_i = a1a2a3 ∫ du/((a_i²+u)Δ), A_ij likewise)
# ------------------------------------------------------------------------------------------


def _mp_points(a):
    # break points at every decade between the smallest and largest a_i²: a single panel across
    # scales was seen to be wrong by 1e-6 (scipy quad, a3 = 1e-6) — the same care for mpmath
    lo = min(float(x) for x in a) ** 2
    hi = max(float(x) for x in a) ** 2
    n = max(1, int(math.ceil(math.log10(hi / lo))))
    return [0, *[lo * (hi / lo) ** (k / n) for k in range(n + 1)], mpmath.inf]


def mp_index(a, i, j=None):
    a = [mpmath.mpf(x) for x in a]
    P = a[0] * a[1] * a[2]

    def integrand(u):
        d = mpmath.sqrt((a[0] ** 2 + u) * (a[1] ** 2 + u) * (a[2] ** 2 + u))
        den = (a[i] ** 2 + u) * d
        if j is not None:
            den *= a[j] ** 2 + u
        return 1 / den

    return P * mpmath.quad(integrand, _mp_points(a))


def mp_jacobi(b, c0):
    """(c/a, Ω²/πGρ) of the Jacobi ellipsoid a2/a1 = b by mpmath: EFE §39 Eqs. (4), (5)."""

    def cond(c):
        a = (1, b, c)
        return b * b * mp_index(a, 0, 1) - c * c * mp_index(a, 2)

    c = mpmath.findroot(cond, (c0 * 0.98, c0 * 1.02), solver="secant", tol=1e-18)
    a = (1, b, c)
    B12 = mp_index(a, 1) - mp_index(a, 0, 1)  # B12 = A2 − a1² A12 (EFE §21 Eq. (105)), a1 = 1
    return float(c), float(2 * B12)


# ------------------------------------------------------------------------------------------
# published values
# ------------------------------------------------------------------------------------------


def test_maclaurin_maximum_rotation():
    # EFE §32 (p. 79-80): Ω²/(πGρ) reaches its maximum 0.449331 at e = 0.92995.  Ω² is given to
    # half a unit of its last digit; e is *truncated* there (mpmath: e_max = 0.92995568546), so it
    # gets a full unit.  Against the mpmath argmax: 1e-7, because at a flat maximum a minimiser
    # locates e only to ~√eps (Ω² itself to eps).
    e, w2 = eqm.maclaurin_max_rotation()
    assert 0.0 <= e - 0.92995 < 1e-5
    assert abs(w2 - 0.449331) < 5e-7
    f = lambda e: 2 * mpmath.sqrt(1 - e * e) * (3 - 2 * e * e) * mpmath.asin(e) / e**3 - 6 * (1 - e * e) / e**2
    e_mp = mpmath.re(mpmath.findroot(lambda x: mpmath.diff(f, x), 0.93))
    assert abs(e - float(e_mp)) < 1e-7
    assert abs(w2 - float(f(e_mp))) < 4 * EPS
    # and the closed form itself against mpmath at 50 digits on the whole range (the series branch
    # e < 0.35 included); 1e-13 = the cancellation of the closed form near e = 0.35 (6/e² ≈ 50)
    for e in (1e-4, 0.01, 0.2, 0.3499, 0.35, 0.6, 0.9, 0.99):
        with mpmath.workdps(50):  # the closed form cancels ~log10(6/e²) digits near e = 0
            ref = float(f(mpmath.mpf(e)))
        assert abs(eqm.maclaurin_omega2(e) - ref) <= 1e-13 * ref


def test_jacobi_bifurcation_from_maclaurin():
    # EFE §33 and §39: the Jacobi sequence branches off at e = 0.81267, Ω²/(πGρ) = 0.37423,
    # where T/|W| = 0.1375 (the point of secular instability, EFE §33); a3/a1 = 0.582724 there
    # (Tohline, tohline.education "MacSphCriticalPoints": (b/a, c/a) = (1, 0.582724), from EFE).
    e, w2 = eqm.jacobi_bifurcation()
    assert abs(e - 0.81267) < 5e-6
    assert abs(w2 - 0.37423) < 5e-6
    j = eqm.jacobi(1.0)
    assert abs(j.c_over_a - 0.582724) < 5e-7
    assert abs(j.t_over_w - 0.1375) < 5e-5
    # the same point is on the Maclaurin sequence: the two formulas agree there (round-off of the
    # quadrature branch of A12 at b/a = 1 is ~1e-14)
    m = eqm.maclaurin(e)
    assert abs(m.Omega2 - w2) < 1e-12
    assert abs(m.c_over_a - j.c_over_a) < 1e-12


def test_maclaurin_dynamical_instability_point():
    # EFE §33: the Maclaurin spheroid becomes dynamically unstable at e = 0.95289, T/|W| = 0.2738
    assert abs(eqm.maclaurin(0.95289).t_over_w - 0.2738) < 5e-5


@pytest.mark.parametrize(
    "b, c_pub, w2_pub",
    [
        # EFE §39-40: the Jacobi ellipsoid where the third-harmonic (pear-shaped) sequence branches
        # off, a2/a1 = 0.432232, a3/a1 = 0.345069, Ω²/(πGρ) = 0.284030 (Chandrasekhar's Table IV
        # row, quoted from the book; the mpmath recomputation below is the actual check)
        (0.432232, 0.345069, 0.284030),
    ],
)
def test_jacobi_published_row(b, c_pub, w2_pub):
    j = eqm.jacobi(b)
    assert abs(j.c_over_a - c_pub) < 5e-7
    assert abs(j.Omega2 - w2_pub) < 5e-7


@pytest.mark.parametrize("b", [0.9, 0.5, 0.3])
def test_jacobi_against_mpmath(b):
    # independent: mpmath quadrature of EFE's A12, A3, B12 and a secant root of a1²a2²A12 = a3²A3;
    # tolerance 1e-12: the brentq root (xtol 1e-15) and the Carlson index symbols are good to ~1e-15,
    # the 20-digit mpmath quadrature to ~1e-18
    j = eqm.jacobi(b)
    c, w2 = mp_jacobi(b, j.c_over_a)
    assert abs(j.c_over_a - c) < 1e-12
    assert abs(j.Omega2 - w2) < 1e-12
    assert j.lam[2] == 0.0 and j.omega[0] == j.omega[1] == 0.0
    if b == 0.5:
        # The brief guessed "c/a ≈ 0.3858, Ω² ≈ 0.2955" for b/a = 0.5; the independent computation
        # gives c/a = 0.383309, Ω²/(πGρ) = 0.309557, so those guesses are not reproduced.
        assert abs(c - 0.383309) < 5e-7 and abs(w2 - 0.309557) < 5e-7


def test_lower_self_adjoint_sequence_meets_maclaurin():
    # Tohline, tohline.education "MacSphCriticalPoints": the self-adjoint sequences (x = ±1,
    # Chandrasekhar 1965) meet the Maclaurin sequence at (b/a, c/a) = (1, 1) and (1, 0.30333).
    # Self-adjoint means ω = ±λ.  ω = −λ (i.e. f = (a1²+a2²)/(a1a2)): as b/a → 1, (ω + λ)² = Y + 2X = 0.
    b = 1.0 - 1e-9
    s = eqm.s_type(b, (1 + b * b) / b)
    assert abs(s.c_over_a - 0.30333) < 5e-6
    assert abs(s.omega[2] + s.lam[2]) < 1e-6
    # ω = +λ: the upper one ends at the sphere (ω − λ = 0 there is no rotation at all)
    s = eqm.s_type(0.999, -(1 + 0.999**2) / 0.999)
    assert s.c_over_a > 0.99


# ------------------------------------------------------------------------------------------
# identities: λ ↔ ζ, Dedekind, irrotational, Euler equation, virial theorem
# ------------------------------------------------------------------------------------------


def euler_residual(eq):
    """Residual of the x1, x2 components of Euler's equation in the rotating frame (EFE §48) for
    Chandrasekhar's velocity u1 = Q1 x2, u2 = Q2 x1 with Q1 = −a1²ζ/(a1²+a2²), Q2 = a2²ζ/(a1²+a2²),
    pressure p = p_c(1 − Σ x_i²/a_i²) eliminated with the x3 component; index symbols by mpmath.

        Q1Q2 − 2ΩQ2 − Ω² = 2p/a1² − 2A1,   Q1Q2 + 2ΩQ1 − Ω² = 2p/a2² − 2A2,   0 = 2p/a3² − 2A3
    (p = p_c/ρ in units πGρ = 1)."""
    a = [float(x) for x in eq.axes]
    A = [float(mp_index(a, i)) for i in range(3)]
    W, z = float(eq.omega[2]), eq.zeta
    s2 = a[0] ** 2 + a[1] ** 2
    Q1, Q2 = -(a[0] ** 2) * z / s2, a[1] ** 2 * z / s2
    p = A[2] * a[2] ** 2
    r1 = Q1 * Q2 - 2 * W * Q2 - W * W - 2 * p / a[0] ** 2 + 2 * A[0]
    r2 = Q1 * Q2 + 2 * W * Q1 - W * W - 2 * p / a[1] ** 2 + 2 * A[1]
    return max(abs(r1), abs(r2))


@pytest.mark.parametrize("b, f", [(0.8, -2.0), (0.5, -2.0), (0.6, 3.0), (0.3, -5.0), (0.9, 0.5), (0.4, 20.0)])
def test_s_type_satisfies_chandrasekhars_euler_equation(b, f):
    # the λ ↔ ζ relation (λ3 = −a1a2ζ/(a1²+a2²), module docstring) and the S-type conditions, checked
    # against Chandrasekhar's own form; a wrong sign of λ ↔ ζ leaves the linear −2ΩQ2 term unbalanced.
    # 1e-12: Carlson vs mpmath index symbols ~1e-15, brentq root ~1e-15, times O(10) coefficients
    s = eqm.s_type(b, f)
    assert abs(s.f - f) < 1e-12 * max(1.0, abs(f))
    assert s.b_over_a == b and s.axes[0] == 1.0
    assert euler_residual(s) < 1e-12
    assert s.residual() < 1e-13


def test_jacobi_dedekind_satisfy_euler_equation():
    for eq in (eqm.jacobi(0.6), eqm.dedekind(0.6)):
        assert euler_residual(eq) < 1e-12


def test_s_type_a3_can_exceed_a2():
    # the brief's remark, and EFE §48 Fig. 12: for f < 0 near b/a = 1 the S-type figures have a3 > a2
    s = eqm.s_type(0.95, -2.0)
    assert s.c_over_a > s.b_over_a


def test_dedekind_theorem():
    # EFE §47: the adjoint has the same figure, Ω† = a1a2ζ/(a1²+a2²), ζ† = (a1²+a2²)Ω/(a1a2).
    for b in (0.9, 0.5, 0.2):
        j, d = eqm.jacobi(b), eqm.dedekind(b)
        a1, a2 = j.axes[0], j.axes[1]
        assert np.array_equal(j.axes, d.axes)
        assert d.omega[2] == 0.0 and j.lam[2] == 0.0
        assert abs(d.zeta - (a1**2 + a2**2) * j.omega[2] / (a1 * a2)) < 1e-14
        assert d.zeta > 0 and math.isinf(d.f)
        # in the paper's language (ξ ↦ ξᵗ swaps R and S): L and C trade places, the energy is shared
        assert abs(d.angular_momentum - j.circulation) < 1e-14
        assert abs(d.circulation - j.angular_momentum) < 1e-14
        assert abs(d.energy - j.energy) < 1e-14
        assert d.residual() < 1e-13
    # and for an S-type pair: f† = (a1²+a2²)²/(a1²a2² f), the adjoint satisfies the conditions too
    s = eqm.s_type(0.6, 3.0)
    sa = s.adjoint()
    b = s.b_over_a
    assert abs(sa.f - (1 + b * b) ** 2 / (b * b * s.f)) < 1e-12
    assert euler_residual(sa) < 1e-12


def test_irrotational_sequence_has_zero_circulation():
    # f = −2: no vorticity in the inertial frame, so the paper's C3 = m a1a2(2Ω + ζ) vanishes
    # (seed §4, irrotational connection λ_k = 2a_ia_j ω_k/(a_i²+a_j²))
    for b in (0.9, 0.6, 0.3):
        s = eqm.s_type(b, -2.0)
        assert abs(s.circulation) < 1e-15
        a1, a2 = s.axes[0], s.axes[1]
        assert abs(s.lam[2] - 2 * a1 * a2 * s.omega[2] / (a1**2 + a2**2)) < 1e-15


def test_f_zero_is_jacobi():
    s, j = eqm.s_type(0.55, 0.0), eqm.jacobi(0.55)
    assert abs(s.c_over_a - j.c_over_a) < 1e-13 and abs(s.Omega2 - j.Omega2) < 1e-13


def test_s_type_member_is_unique_on_a_scan():
    # the claim in s_type_members' docstring: one member each on this grid (a3/a1 ∈ (0, 50))
    # (a denser grid, f ∈ {−100, −20, −10, −6 … 6, 10, 20, 100} × 13 values of b/a, was scanned while
    # writing the module, with the same result; this subset keeps the test fast)
    for f in (-100.0, -3.0, -2.0, -1.0, 1.0, 2.0, 100.0):
        for b in (0.999, 0.6, 0.05):
            assert len(eqm.s_type_members(b, f)) == 1, (b, f)


def test_virial_theorem_with_pressure():
    # EFE §11: 2T + W + 3Π = 0 for a steady state, with Π = ∫ p dV = μ a1a2a3 the multiplier of
    # relative_equilibrium; and for a sphere at rest Π = G M²/(5 R) (p_c = (2π/3) G ρ² R²)
    pot = SelfGravity(G)
    for eq in (eqm.jacobi(0.5), eqm.s_type(0.6, 3.0), eqm.dedekind(0.4)):
        model = lg.RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS)
        rel = eq.in_model_units(model, volume=1.7)
        sol = eqm.relative_equilibrium(
            pot, rel, volume=1.7, mass=MASS, radius=RADIUS, b_over_a=eq.b_over_a, lam=float(rel.lam[2])
        )
        a = sol.axes
        m = model.m
        w, l = sol.omega[2], sol.lam[2]
        T = 0.5 * m * ((a[0] ** 2 + a[1] ** 2) * (w * w + l * l) - 4 * a[0] * a[1] * w * l)
        W = float(pot.value(a, MASS, RADIUS))
        Pi = sol.mu * np.prod(a)
        assert abs(2 * T + W + 3 * Pi) < 1e-12 * abs(W)
    sphere = eqm.relative_equilibrium(
        pot,
        {"axes": (1.1, 1.1, 1.1), "omega": 0.0, "lam": 0.0},
        volume=1.331,
        mass=MASS,
        radius=RADIUS,
        b_over_a=1.0,
        omega=0.0,
        lam=0.0,
    )
    Pi = sphere.mu * 1.331
    assert abs(Pi - G * MASS**2 / (5 * RADIUS * 1.1)) < 1e-13


# ------------------------------------------------------------------------------------------
# harmonic-trap family
# ------------------------------------------------------------------------------------------


def test_harmonic_family():
    # V = (k/2)Σa²: for any shape, ω²+λ² = k/m and ωλ = (k/m) a3²/(2a1a2) (module docstring);
    # checked here through the generic force balance in model units with k, M, R0 ≠ 1
    k = 1.7
    pot = Harmonic(k)
    model = lg.RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS)
    for b, c in ((0.6, 0.5), (0.9, 0.2), (0.5, 0.7)):
        for adj in (False, True):
            h = eqm.harmonic(b, c, adjoint=adj)
            w, l = h.omega[2], h.lam[2]
            assert abs(w * w + l * l - 1) < 1e-15 and abs(w * l - c * c / (2 * b)) < 1e-15
            assert (w >= l) != adj and w >= 0 and l >= 0
            rel = h.in_model_units(model, volume=0.8)
            r, mu = eqm.force_residual(pot, rel.axes, rel.omega, rel.lam, MASS, RADIUS)
            assert np.max(np.abs(r)) < 1e-14 * k and mu > 0
    with pytest.raises(ValueError, match="needs \\(c/a\\)² <= b/a"):
        eqm.harmonic(0.5, 0.8)


# ------------------------------------------------------------------------------------------
# the generic solver reproduces the closed forms
# ------------------------------------------------------------------------------------------


def _scaled_guess(eq, volume, pot=None, jitter=(1.04, 0.97, 1.03), wj=1.08, lj=0.93):
    pot = SelfGravity(G) if pot is None else pot
    model = lg.RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS)
    rel = eq.in_model_units(model, volume)
    return {"axes": rel.axes * np.array(jitter), "omega": rel.omega[2] * wj, "lam": rel.lam[2] * lj + 0.01}, rel


@pytest.mark.parametrize(
    "eq, specs",
    [
        (eqm.jacobi(0.5), {"b_over_a": 0.5, "lam": 0.0}),
        (eqm.jacobi(0.2), {"b_over_a": 0.2, "lam": 0.0}),
        (eqm.dedekind(0.5), {"b_over_a": 0.5, "omega": 0.0}),
        (eqm.s_type(0.6, -2.0), {"b_over_a": 0.6, "f": -2.0}),
        (eqm.s_type(0.6, 3.0), {"b_over_a": 0.6, "f": 3.0}),
        (eqm.s_type(0.3, -5.0), {"b_over_a": 0.3, "f": -5.0}),
    ],
    ids=lambda x: getattr(x, "kind", ""),
)
def test_generic_solver_finds_the_sequences(eq, specs):
    volume = 1.7
    guess, rel = _scaled_guess(eq, volume)
    sol = eqm.relative_equilibrium(SelfGravity(G), guess, volume=volume, mass=MASS, radius=RADIUS, **specs)
    # 1e-12 relative: both solutions are converged to ~1e-15; the scaled residual tol is 1e-11
    assert np.allclose(sol.axes, rel.axes, rtol=1e-12, atol=0)
    wscale = abs(rel.omega[2]) + abs(rel.lam[2])
    assert abs(sol.omega[2] - rel.omega[2]) < 1e-12 * wscale
    assert abs(sol.lam[2] - rel.lam[2]) < 1e-12 * wscale
    assert sol.mu > 0 and sol.residual < 1e-11


def test_generic_solver_spheroid_and_momentum_specs():
    # a spheroid needs three specifications (only ω − λ enters at a1 = a2); fix Ω of maclaurin(0.9)
    m = eqm.maclaurin(0.9)
    guess, rel = _scaled_guess(m, 1.0, jitter=(1.02, 1.02, 0.95), lj=0.0)
    sol = eqm.relative_equilibrium(
        SelfGravity(G), guess, volume=1.0, mass=MASS, radius=RADIUS, b_over_a=1.0, lam=0.0, omega=float(rel.omega[2])
    )
    assert np.allclose(sol.axes, rel.axes, rtol=1e-10)
    # the Jacobi ellipsoid of given angular momentum (L3 of jacobi(0.5))
    j = eqm.jacobi(0.5)
    guess, rel = _scaled_guess(j, 1.0)
    L3 = rel.momenta()[0][2]
    sol = eqm.relative_equilibrium(SelfGravity(G), guess, volume=1.0, mass=MASS, radius=RADIUS, L=L3, lam=0.0)
    assert np.allclose(sol.axes, rel.axes, rtol=1e-10)


def test_kinetic_gradient_matches_the_chart_hamiltonian():
    # ∂T/∂a|_(ω,λ) = ∂V/∂a − ∂H/∂a|_(L,C) (Legendre transform) at random non-degenerate states, and
    # against central differences of T (h = 1e-6: error ~h² ~ 1e-12, round-off ~eps/h ~ 1e-10)
    rng = np.random.default_rng(7)
    model = lg.RiemannEllipsoid(potential=SelfGravity(G), mass=MASS, radius=RADIUS)
    for _ in range(5):
        a = rng.uniform(0.6, 1.6, 3) + np.array([0.0, 0.2, 0.4])
        w, l = rng.normal(size=3), rng.normal(size=3)
        y = model.state(a=a, omega=w, lam=l)
        g = eqm.kinetic_gradient(a, w, l, model.m)
        assert np.allclose(g, model.dV(a) - model.dH_da(y), rtol=1e-12, atol=1e-12)
        T = lambda a_, w=w, l=l: model.kinetic(model.state(a=a_, omega=w, lam=l))
        h = 1e-6
        fd = [(T(a + h * e) - T(a - h * e)) / (2 * h) for e in np.eye(3)]
        assert np.allclose(g, fd, rtol=0, atol=1e-8)


# ------------------------------------------------------------------------------------------
# dynamics: a compressible equilibrium (SelfGravity + Polytrope) stays put under the chart ODE
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("eq", [eqm.jacobi(0.5), eqm.s_type(0.6, -2.0), eqm.dedekind(0.7)], ids=lambda e: e.kind)
def test_compressible_equilibrium_is_stationary(eq):
    gamma, volume = 2.0, 1.3
    poly = eqm.polytrope_for(eq, gamma, G=G, mass=MASS, radius=RADIUS, volume=volume)
    pot = SelfGravity(G) + poly
    model = lg.RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS)
    # the generic solver, compressible (no volume), from a perturbed guess finds the same figure:
    # in the affine model the polytrope's pressure acts like the incompressible multiplier
    guess, rel = _scaled_guess(eq, volume, pot=pot)
    spec = {"omega": 0.0} if eq.kind == "dedekind" else {"f": eq.f}
    sol = eqm.relative_equilibrium(pot, guess, mass=MASS, radius=RADIUS, b_over_a=eq.b_over_a, **spec)
    assert np.allclose(sol.axes, rel.axes, rtol=1e-11)
    y0 = eq.state(model, volume=volume)  # check=True: |ṗ| ≤ 1e-9 relative
    T = 3 * min(rel.period, rel.vortex_period)
    run = solve_ivp(model.rhs, (0, T), y0, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=np.linspace(0, T, 31))
    assert run.status == 0
    a = run.y[18:21].T
    # 1e-9: the integrator's tolerance (rtol 1e-12) accumulated over ~2000 steps, with margin
    assert np.max(np.abs(a - rel.axes)) < 1e-9
    # and the test can fail: the same state without the pressure collapses visibly within a period
    bare = lg.RiemannEllipsoid(potential=SelfGravity(G), mass=MASS, radius=RADIUS)
    with pytest.raises(ValueError, match="not an equilibrium"):
        eq.state(bare, volume=volume)
    y1 = eq.state(bare, volume=volume, check=False)
    # (1/20 of a rotation period: free fall displaces the axes by ~½ ω²a t² ≈ 0.05 a, before collapse)
    run = solve_ivp(bare.rhs, (0, T / 60), y1, method="DOP853", rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(run.y[18:21, -1] - rel.axes)) > 1e-3


def test_perturbed_state_oscillates_about_a_stable_jacobi_ellipsoid():
    # Jacobi ellipsoids are stable to second-harmonic (affine) perturbations (EFE §43); a 1e-6 kick
    # in the compressible model stays O(1e-6) over 10 periods (bound 1e-4: allows growth by ≤ 100)
    eq = eqm.jacobi(0.6)
    pot = SelfGravity(G) + eqm.polytrope_for(eq, 2.0, G=G, mass=MASS, radius=RADIUS, volume=1.0)
    model = lg.RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS)
    rel = eq.in_model_units(model, 1.0)
    y0 = eq.state(model, volume=1.0, da=(1e-6, -1e-6, 0.0))
    T = 10 * rel.period
    run = solve_ivp(model.rhs, (0, T), y0, method="DOP853", rtol=1e-12, atol=1e-14, t_eval=np.linspace(0, T, 201))
    dev = np.max(np.abs(run.y[18:21].T - rel.axes), axis=1)
    assert dev[0] > 5e-7 and np.max(dev) < 1e-4


# ------------------------------------------------------------------------------------------
# states, Cartesian form, degenerate shapes
# ------------------------------------------------------------------------------------------


def test_maclaurin_state_is_refused_in_the_chart_and_given_in_cartesian_form():
    m = eqm.maclaurin(0.85)
    model = lg.RiemannEllipsoid(potential=SelfGravity(G), mass=MASS, radius=RADIUS)
    with pytest.raises(ChartSingularError, match="cartesian"):
        m.state(model)
    xi, xidot = m.cartesian(model)
    rel = m.in_model_units(model)
    # L_lab = vee(m(ξξ̇ᵗ − ξ̇ξᵗ)) = I Ω e3 with I = m(a1² + a2²) (SPEC §2)
    L = model.cartesian_L_lab(xi, xidot)
    assert np.allclose(L, [0, 0, model.m * 2 * rel.axes[0] ** 2 * rel.omega[2]], rtol=1e-14, atol=1e-15)
    assert m.cartesian(model, flat=True).shape == (18,)
    # split: a chart state near the spheroid (not an equilibrium, so no check)
    y = m.state(model, split=1e-6)
    assert abs(model.axes(y)[1] / model.axes(y)[0] - (1 - 1e-6)) < 1e-15


def test_state_needs_the_matching_potential():
    with pytest.raises(ValueError, match="SelfGravity"):
        eqm.jacobi(0.5).state(lg.RiemannEllipsoid(potential=Harmonic(1.0)))
    with pytest.raises(ValueError, match="Harmonic"):
        eqm.harmonic(0.5, 0.5).state(lg.RiemannEllipsoid(potential=SelfGravity(1.0)))


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("b", [0.0, -0.2, 1.2, float("nan"), "x"])
def test_bad_b_over_a(b):
    for fn in (eqm.jacobi, eqm.dedekind, lambda v: eqm.s_type(v, 1.0)):
        with pytest.raises(ValueError, match="b_over_a"):
            fn(b)


@pytest.mark.parametrize("e", [1.0, -0.1, 1.5, float("inf")])
def test_bad_eccentricity(e):
    with pytest.raises(ValueError, match="eccentricity"):
        eqm.maclaurin(e)


def test_bad_f_and_member():
    with pytest.raises(ValueError, match="dedekind"):
        eqm.s_type(0.5, float("inf"))
    with pytest.raises(ValueError, match="member"):
        eqm.s_type(0.5, 1.0, member=3)


def test_solver_reports_non_convergence_with_the_residual():
    # self-gravity without pressure has no compressible equilibrium: the search fails and says so
    with pytest.raises(ValueError, match="did not converge: max scaled residual|ran away"):
        eqm.relative_equilibrium(SelfGravity(1.0), eqm.jacobi(0.5), b_over_a=0.5, lam=0.0)
    with pytest.raises(ValueError, match="exactly two"):
        eqm.relative_equilibrium(SelfGravity(1.0), eqm.jacobi(0.5), volume=1.0, b_over_a=0.5)
    with pytest.raises(ValueError, match="unknown specification"):
        eqm.relative_equilibrium(SelfGravity(1.0), eqm.jacobi(0.5), volume=1.0, b_over_a=0.5, zeta=1.0)
    with pytest.raises(ValueError, match="volume"):
        eqm.relative_equilibrium(SelfGravity(1.0), eqm.jacobi(0.5), volume=-1.0, b_over_a=0.5, lam=0.0)


# ------------------------------------------------------------------------------------------
# tables and plots
# ------------------------------------------------------------------------------------------


def test_sequence_table_and_plot(tmp_path):
    rows = eqm.sequence_table("jacobi", [0.9, 0.5])
    assert [r["b_over_a"] for r in rows] == [0.9, 0.5]
    assert set(rows[0]) >= {"b_over_a", "c_over_a", "Omega2", "J", "C", "E", "T_over_W"}
    # the Jacobi energy decreases and J increases along the sequence away from the bifurcation (EFE §39)
    assert rows[1]["J"] > rows[0]["J"]
    rows = eqm.sequence_table("s_type", [(0.5, -2.0), (0.5, 1.0)])
    assert rows[0]["C"] == pytest.approx(0.0, abs=1e-15)
    assert len(eqm.sequence_table("maclaurin", [0.1, 0.5])) == 2
    assert len(eqm.sequence_table("harmonic", [(0.6, 0.5)])) == 1
    assert "Omega2" in eqm.format_table(rows)
    with pytest.raises(ValueError, match="kind"):
        eqm.sequence_table("roche", [0.5])
    with pytest.raises(ValueError, match="pairs"):
        eqm.sequence_table("s_type", [0.5])
    path = eqm.plot_sequences(tmp_path / "seq.png", f_values=(-2.0, 1.0), n=12)
    assert path.stat().st_size > 10_000
