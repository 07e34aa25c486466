"""Tests of the potentials V(a) (SPEC §4).

Every expected value here comes from an independent source — a closed form (sphere, Maclaurin
spheroids, polytrope by hand), an identity (Σ A_i = 2, Euler homogeneity, Coulomb ↔ gravity),
a quadrature of the defining integral, or finite differences — never from the code's own output.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

from liegauge.potentials import (
    Coulomb,
    Custom,
    Harmonic,
    Polytrope,
    Potential,
    Quartic,
    SelfGravity,
    Sum,
    SurfaceTension,
    Zero,
    index_symbols,
    rd,
    rf,
)

EPS = np.finfo(float).eps
MASS, RADIUS = 1.3, 0.8  # not 1, so that a wrong power of M or R0 shows

G, K_C, Q = 0.8, 0.6, 1.7
BUILTINS = {
    "harmonic": Harmonic(1.3),
    "quartic": Quartic(1.0, 0.3),
    "gravity": SelfGravity(G=G),
    "coulomb": Coulomb(charge=Q, k=K_C),
    "polytrope": Polytrope(kappa=2.0, gamma=5.0 / 3.0),
    "surface": SurfaceTension(sigma=0.9),
    "zero": Zero(),
}
BUILTINS["sum"] = sum(BUILTINS.values())
# the potentials that are only defined for a_i > 0 (Carlson integrals, powers of the volume)
POSITIVE_ONLY = ["gravity", "coulomb", "polytrope", "surface"]


def random_shapes(n, seed=0, lo=0.4, hi=2.5, gap=0.05):
    """n shapes with axes in [lo, hi] and all pairwise differences > gap (non-degenerate)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a = rng.uniform(lo, hi, 3)
        if min(abs(a[0] - a[1]), abs(a[1] - a[2]), abs(a[0] - a[2])) > gap:
            out.append(a)
    return np.array(out)


def energy_scale(pot, a):
    """Σ |V_term(a)|: the size of the numbers whose rounding enters a difference quotient."""
    terms = pot.terms if isinstance(pot, Sum) else (pot,)
    return sum(abs(float(t.value(a, MASS, RADIUS))) for t in terms)


# --- gradients ---------------------------------------------------------------------------------


@pytest.mark.parametrize("key", list(BUILTINS))
def test_grad_matches_central_differences(key):
    pot = BUILTINS[key]
    for a in random_shapes(6, seed=1):
        g = pot.grad(a, MASS, RADIUS)
        assert g.shape == (3,)
        scale = energy_scale(pot, a)
        for i in range(3):
            h = 1e-6 * a[i]
            e = np.zeros(3)
            e[i] = h
            fd = (pot.value(a + e, MASS, RADIUS) - pot.value(a - e, MASS, RADIUS)) / (2 * h)
            # Central differences: truncation (h²/6) V''' ~ 1e-12 relative (h/a = 1e-6, V smooth on
            # the scale a), round-off ~ eps Σ|V|/h ~ 2e-10 Σ|V|/a_i.  1e-8 leaves a 50x margin over
            # the round-off and is still 1e8 below an O(1) error in a formula.
            tol = 1e-8 * (abs(g[i]) + scale / a[i])
            assert abs(fd - g[i]) <= tol, (key, a, i, fd, g[i])


def test_surface_tension_grad_against_high_precision_derivative():
    # An independent check of the derived R_G formula that is not limited by finite-difference
    # round-off: differentiate mpmath's area (30 digits, mpmath.elliprg) numerically.
    mpmath.mp.dps = 30
    sigma = 0.9
    pot = SurfaceTension(sigma)
    for a in random_shapes(3, seed=2):

        def area(*ax):
            x = [1 / (t * t) for t in ax]
            return 4 * mpmath.pi * RADIUS**2 * ax[0] * ax[1] * ax[2] * mpmath.elliprg(*x)

        g = pot.grad(a, MASS, RADIUS)
        for i in range(3):
            orders = [0, 0, 0]
            orders[i] = 1
            ref = sigma * float(mpmath.diff(area, [mpmath.mpf(float(t)) for t in a], tuple(orders)))
            # reference good to ~1e-25; scipy's R_F/R_D/R_G are accurate to a few ulp and the
            # formula combines ~6 of them with cancellation of at most a factor ~3 here: 1e-13.
            assert g[i] == pytest.approx(ref, rel=1e-13)


@pytest.mark.parametrize(
    "key, degree",
    [("gravity", -1.0), ("coulomb", -1.0), ("surface", 2.0), ("harmonic", 2.0), ("polytrope", -2.0)],
)
def test_euler_homogeneity(key, degree):
    # V homogeneous of degree p in a  ⇒  a·∇V = p V (Euler).  R_F has degree −1/2 in a² (so W has
    # degree −1), area has degree 2, U = κ P^(1−γ) has degree 3(1−γ) = −2 for γ = 5/3.
    pot = BUILTINS[key]
    for a in random_shapes(4, seed=3):
        lhs = float(np.dot(a, pot.grad(a, MASS, RADIUS)))
        # a few ulp per elliptic integral and three products/sums: 1e-14 relative
        assert lhs == pytest.approx(degree * float(pot.value(a, MASS, RADIUS)), rel=1e-14)


# --- batches -----------------------------------------------------------------------------------


@pytest.mark.parametrize("key", list(BUILTINS))
def test_batch_shapes_equal_loop(key):
    pot = BUILTINS[key]
    a = random_shapes(8, seed=4).reshape(4, 2, 3)
    v = pot.value(a, MASS, RADIUS)
    g = pot.grad(a, MASS, RADIUS)
    assert np.shape(v) == (4, 2)
    assert np.shape(g) == (4, 2, 3)
    for idx in np.ndindex(4, 2):
        # the same scalar operations element by element; 4 eps allows a vectorised reduction
        # (SIMD sum/product) to round differently from the scalar one
        np.testing.assert_allclose(v[idx], pot.value(a[idx], MASS, RADIUS), rtol=4 * EPS, atol=0)
        np.testing.assert_allclose(g[idx], pot.grad(a[idx], MASS, RADIUS), rtol=4 * EPS, atol=0)


def test_batch_helpers():
    a = random_shapes(6, seed=5).reshape(2, 3, 3)
    assert rf(a).shape == (2, 3)
    assert rd(a).shape == (2, 3, 3)
    assert index_symbols(a).shape == (2, 3, 3)
    assert SurfaceTension(1.0).area(a).shape == (2, 3)


# --- closed forms ------------------------------------------------------------------------------


@pytest.mark.parametrize("r", [0.3, 1.0, 2.7])
def test_sphere_gravity_and_coulomb(r):
    a = np.full(3, r)
    w = SelfGravity(G).value(a, MASS, RADIUS)
    # uniform sphere of radius R0 r: W = −(3/5) G M²/(R0 r); scipy's R_F(x, x, x) = x^(−1/2) to ~1 ulp
    assert w == pytest.approx(-0.6 * G * MASS**2 / (RADIUS * r), rel=1e-14)
    # dW/dr = (3/5) G M²/(R0 r²) is shared equally by the three axes
    np.testing.assert_allclose(
        SelfGravity(G).grad(a, MASS, RADIUS), np.full(3, 0.2 * G * MASS**2 / (RADIUS * r * r)), rtol=1e-14
    )
    assert Coulomb(Q, K_C).value(a, MASS, RADIUS) == pytest.approx(0.6 * K_C * Q**2 / (RADIUS * r), rel=1e-14)


@pytest.mark.parametrize("a_eq, c", [(1.4, 0.6), (1.0, 0.2), (2.0, 1.9)])
def test_oblate_spheroid_rf_and_energy(a_eq, c):
    # DLMF §19.2: R_F(a², a², c²) = R_C(c², a²) = arccos(c/a)/sqrt(a² − c²) for c < a
    # (elementary functions: independent of Carlson's duplication algorithm).  arccos near c/a = 1
    # loses ~ eps/(1 − c/a) relative: at most ~2e-15 for these shapes, so 1e-13.
    a = np.array([a_eq, a_eq, c])
    assert rf(a) == pytest.approx(np.arccos(c / a_eq) / np.sqrt(a_eq**2 - c**2), rel=1e-13)
    # Maclaurin spheroid (Chandrasekhar 1969, Ch. 5): W = −(3/5) G M² arcsin(e)/(R0 a e),
    # e² = 1 − c²/a² (arccos(c/a) = arcsin e, sqrt(a² − c²) = a e)
    e = math.sqrt(1 - (c / a_eq) ** 2)
    w_ref = -0.6 * G * MASS**2 * math.asin(e) / (RADIUS * a_eq * e)
    assert SelfGravity(G).value(a, MASS, RADIUS) == pytest.approx(w_ref, rel=1e-13)
    # index symbols of the oblate spheroid (Chandrasekhar 1969, Ch. 3):
    # A1 = A2 = sqrt(1−e²) arcsin(e)/e³ − (1−e²)/e²,  A3 = 2/e² − 2 sqrt(1−e²) arcsin(e)/e³
    s = math.sqrt(1 - e * e)
    a1 = s * math.asin(e) / e**3 - (1 - e * e) / e**2
    a3 = 2 / e**2 - 2 * s * math.asin(e) / e**3
    # the closed forms lose ~eps/e² to cancellation as e → 0; e ≥ 0.31 here (≲ 3e-15), so 1e-12
    np.testing.assert_allclose(index_symbols(a), [a1, a1, a3], rtol=1e-12)


@pytest.mark.parametrize("a_eq, c", [(0.6, 1.4), (0.2, 1.0), (1.9, 2.0)])
def test_prolate_spheroid_rf_and_energy(a_eq, c):
    # DLMF §19.2: R_F(a², a², c²) = R_C(c², a²) = arccosh(c/a)/sqrt(c² − a²) for c > a
    a = np.array([a_eq, a_eq, c])
    assert rf(a) == pytest.approx(np.arccosh(c / a_eq) / np.sqrt(c**2 - a_eq**2), rel=1e-13)
    # prolate spheroid: W = −(3/5) G M² artanh(e)/(R0 c e), e² = 1 − a²/c²
    # (arccosh(c/a) = artanh e, sqrt(c² − a²) = c e); tolerance as for the oblate case
    e = math.sqrt(1 - (a_eq / c) ** 2)
    w_ref = -0.6 * G * MASS**2 * math.atanh(e) / (RADIUS * c * e)
    assert SelfGravity(G).value(a[[2, 0, 1]], MASS, RADIUS) == pytest.approx(w_ref, rel=1e-13)


def test_triaxial_gravity_against_quadrature():
    # R_F(a1², a2², a3²) = ½ ∫₀^∞ dt / sqrt((t+a1²)(t+a2²)(t+a3²)) (DLMF §19.16), by adaptive
    # quadrature (substitution t = s²/(1−s)² maps (0, ∞) to (0, 1)); quad reaches ~1e-13.
    for a in random_shapes(3, seed=6):

        def integrand(s, a=a):
            t = (s / (1 - s)) ** 2
            dt = 2 * s / (1 - s) ** 3
            return 0.5 * dt / np.sqrt(np.prod(t + a * a))

        ref, err = integrate.quad(integrand, 0.0, 1.0, epsabs=0, epsrel=1e-13, limit=200)
        assert err < 1e-12 * ref
        assert rf(a) == pytest.approx(ref, rel=1e-11)
        assert SelfGravity(G).value(a, MASS, RADIUS) == pytest.approx(-0.6 * G * MASS**2 * ref / RADIUS, rel=1e-11)


def test_index_symbols():
    # Σ A_i = 2 for every shape (Chandrasekhar 1969, Ch. 3); rounding of three R_D: 1e-14
    for a in random_shapes(10, seed=7, lo=0.1, hi=5.0):
        assert float(np.sum(index_symbols(a))) == pytest.approx(2.0, rel=1e-14)
    np.testing.assert_allclose(index_symbols([1.7, 1.7, 1.7]), np.full(3, 2.0 / 3.0), rtol=1e-14)
    # also reachable from the potential class, as the heyoka reference models use it
    np.testing.assert_allclose(SelfGravity.index_symbols([1.2, 0.9, 0.5]), index_symbols([1.2, 0.9, 0.5]))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.05, 20.0), min_size=3, max_size=3))
def test_index_symbols_sum_property(a):
    # the same identity over a wide range of aspect ratios (up to 400:1)
    assert float(np.sum(index_symbols(a))) == pytest.approx(2.0, rel=1e-13)


def test_rd_is_rf_derivative():
    # rd(a) is what the reference models carry for ∂R_F/∂a_i = −a_i R_D_i/3: check it by central
    # differences (h = 1e-6 a_i, tolerance as in test_grad_matches_central_differences)
    for a in random_shapes(3, seed=8):
        d = rd(a)
        for i in range(3):
            h = 1e-6 * a[i]
            e = np.zeros(3)
            e[i] = h
            fd = (rf(a + e) - rf(a - e)) / (2 * h)
            assert abs(fd + a[i] * d[i] / 3) <= 1e-8 * (abs(a[i] * d[i]) + rf(a) / a[i])


@pytest.mark.parametrize("r", [0.5, 1.0, 3.0])
def test_sphere_area(r):
    s = SurfaceTension(0.9)
    a = np.full(3, r)
    # 4π R0² r², and d(area)/dr = 8π R0² r shared equally by the three axes; R_G(x,x,x) = sqrt(x)
    assert s.area(a, RADIUS) == pytest.approx(4 * math.pi * RADIUS**2 * r * r, rel=1e-14)
    assert s.value(a, MASS, RADIUS) == pytest.approx(0.9 * 4 * math.pi * RADIUS**2 * r * r, rel=1e-14)
    np.testing.assert_allclose(s.grad(a, MASS, RADIUS), np.full(3, 0.9 * 8 * math.pi * RADIUS**2 * r / 3), rtol=1e-14)


@pytest.mark.parametrize("a_eq, c", [(1.4, 0.6), (1.0, 0.2), (2.0, 1.9)])
def test_oblate_spheroid_area(a_eq, c):
    # Oblate spheroid, equatorial semi-axis a > polar semi-axis c, e² = 1 − c²/a²:
    # S = 2π a² + π (c²/e) ln((1+e)/(1−e)) = 2π a² [1 + (1 − e²)/e · artanh e].
    # artanh/the 1/e factor lose ≲ 1e-15 for these e (0.31–0.98): 1e-13.
    e = math.sqrt(1 - (c / a_eq) ** 2)
    ref = RADIUS**2 * 2 * math.pi * a_eq**2 * (1 + (1 - e * e) / e * math.atanh(e))
    assert SurfaceTension(1.0).area([a_eq, c, a_eq], RADIUS) == pytest.approx(ref, rel=1e-13)


@pytest.mark.parametrize("a_eq, c", [(0.6, 1.4), (0.2, 1.0), (1.9, 2.0)])
def test_prolate_spheroid_area(a_eq, c):
    # Prolate spheroid, equatorial semi-axis a < polar semi-axis c, e² = 1 − a²/c²:
    # S = 2π a² [1 + c/(a e) · arcsin e]; tolerance as for the oblate case.
    e = math.sqrt(1 - (a_eq / c) ** 2)
    ref = RADIUS**2 * 2 * math.pi * a_eq**2 * (1 + c / (a_eq * e) * math.asin(e))
    assert SurfaceTension(1.0).area([c, a_eq, a_eq], RADIUS) == pytest.approx(ref, rel=1e-13)


def test_triaxial_area_against_quadrature():
    # Area of x = a1 sinθ cosφ, y = a2 sinθ sinφ, z = a3 cosθ:
    # dS = sinθ sqrt(a2²a3² sin²θ cos²φ + a1²a3² sin²θ sin²φ + a1²a2² cos²θ) dθ dφ
    # (|r_θ × r_φ|), integrated over the octant ×8.  Smooth integrand: dblquad to ~1e-12.
    a1, a2, a3 = 1.7, 1.1, 0.45

    def ds(phi, th):
        st, ct, sp, cp = math.sin(th), math.cos(th), math.sin(phi), math.cos(phi)
        return st * math.sqrt((a2 * a3 * st * cp) ** 2 + (a1 * a3 * st * sp) ** 2 + (a1 * a2 * ct) ** 2)

    ref, err = integrate.dblquad(ds, 0, math.pi / 2, 0, math.pi / 2, epsabs=0, epsrel=1e-12)
    ref *= 8
    assert SurfaceTension(1.0).area([a1, a2, a3]) == pytest.approx(ref, rel=1e-10)


def test_polytrope_value_and_grad_by_hand():
    # κ = 2, γ = 5/3, a = (1, 2, 4): P = 8, P^(−2/3) = 1/4, U = 1/2;
    # ∂U/∂a_i = (1 − γ) U/a_i = −(1/3)/a_i.  A few roundings in the power: 4 eps.
    pot = Polytrope(2.0, 5.0 / 3.0)
    a = np.array([1.0, 2.0, 4.0])
    assert pot.value(a) == pytest.approx(0.5, rel=4 * EPS)
    np.testing.assert_allclose(pot.grad(a), [-1 / 3, -1 / 6, -1 / 12], rtol=4 * EPS)
    # U does not depend on M or R0 (κ carries them)
    assert pot.value(a, MASS, RADIUS) == pot.value(a)


def test_coulomb_is_scaled_gravity():
    # E_C = +(3/5) k Q² R_F/R0 and W = −(3/5) G M² R_F/R0  ⇒  E_C = −(k Q²/(G M²)) W, grads alike.
    # Only the rounding of the coupling constants differs: 1e-14.
    factor = -K_C * Q**2 / (G * MASS**2)
    grav, coul = SelfGravity(G), Coulomb(Q, K_C)
    a = random_shapes(5, seed=9)
    np.testing.assert_allclose(coul.value(a, MASS, RADIUS), factor * grav.value(a, MASS, RADIUS), rtol=1e-14)
    np.testing.assert_allclose(coul.grad(a, MASS, RADIUS), factor * grav.grad(a, MASS, RADIUS), rtol=1e-14)
    # the sign of Q does not matter, Q = 0 switches the term off
    np.testing.assert_allclose(Coulomb(-Q, K_C).value(a), coul.value(a), rtol=0)
    assert np.all(Coulomb(0.0).value(a) == 0)


def test_scaling_with_mass_and_radius():
    # W ∝ M²/R0, E_C ∝ 1/R0 (no M), σ·area ∝ R0² (no M): exact powers, so 1e-14
    a = np.array([1.3, 1.0, 0.7])
    w1, w2 = SelfGravity(G).value(a, 1.0, 1.0), SelfGravity(G).value(a, 2.0, 3.0)
    assert w2 == pytest.approx(w1 * 4 / 3, rel=1e-14)
    assert Coulomb(Q).value(a, 2.0, 3.0) == pytest.approx(Coulomb(Q).value(a) / 3, rel=1e-14)
    s = SurfaceTension(0.5)
    assert s.value(a, 2.0, 3.0) == pytest.approx(s.value(a) * 9, rel=1e-14)


# --- symmetry ----------------------------------------------------------------------------------


@pytest.mark.parametrize("key", list(BUILTINS))
def test_permutation_invariance(key):
    for a in random_shapes(3, seed=10):
        BUILTINS[key].check_permutation_invariance(a, MASS, RADIUS)


def test_non_invariant_custom_is_rejected():
    with pytest.raises(ValueError, match="not invariant under permutations"):
        Custom(lambda a: a[..., 0], lambda a: np.broadcast_to([1.0, 0.0, 0.0], a.shape))
    # the invariant counterpart is accepted
    Custom(lambda a: np.sum(a, axis=-1), lambda a: np.ones_like(a))


# --- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize("key", POSITIVE_ONLY)
@pytest.mark.parametrize("bad", [-0.5, 0.0, float("nan"), float("inf")])
def test_bad_axes_raise(key, bad):
    pot = BUILTINS[key]
    a = np.array([1.2, bad, 0.8])
    for f in (pot.value, pot.grad):
        with pytest.raises(ValueError, match=rf"a\[1\] = {bad!r}"):
            f(a, MASS, RADIUS)
    # in a batch, the message points at the offending element
    batch = np.ones((2, 3, 3))
    batch[1, 2, 0] = bad
    with pytest.raises(ValueError, match=rf"a\[1, 2, 0\] = {bad!r}"):
        pot.grad(batch, MASS, RADIUS)


@pytest.mark.parametrize("f", [rf, rd, index_symbols, SurfaceTension(1.0).area])
def test_bad_axes_raise_in_helpers(f):
    with pytest.raises(ValueError, match="positive and finite"):
        f([1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        f([1.0, 1.0])


@pytest.mark.parametrize(
    "make, name, bad",
    [
        (lambda v: SelfGravity(G=v), "G", 0.0),
        (lambda v: SelfGravity(G=v), "G", -1.0),
        (lambda v: SelfGravity(G=v), "G", float("nan")),
        (lambda v: Coulomb(charge=v), "charge", float("nan")),
        (lambda v: Coulomb(charge=v), "charge", float("inf")),
        (lambda v: Coulomb(1.0, k=v), "k", 0.0),
        (lambda v: Polytrope(kappa=v, gamma=5 / 3), "kappa", 0.0),
        (lambda v: Polytrope(kappa=v, gamma=5 / 3), "kappa", -2.0),
        (lambda v: Polytrope(kappa=1.0, gamma=v), "gamma", 1.0),
        (lambda v: Polytrope(kappa=1.0, gamma=v), "gamma", 0.5),
        (lambda v: Polytrope(kappa=1.0, gamma=v), "gamma", float("nan")),
        (lambda v: SurfaceTension(sigma=v), "sigma", -0.1),
        (lambda v: SurfaceTension(sigma=v), "sigma", float("inf")),
    ],
)
def test_bad_constructor_arguments(make, name, bad):
    with pytest.raises(ValueError) as info:
        make(bad)
    msg = str(info.value)
    assert msg.startswith(f"{name} must be"), msg  # names the argument and what is allowed
    assert repr(bad) in msg, msg  # shows the value


def test_allowed_edge_arguments():
    # σ = 0 and Q = 0 are allowed (they switch a term off), and give exactly zero
    a = np.array([1.3, 1.0, 0.7])
    assert SurfaceTension(0.0).value(a) == 0
    assert np.all(SurfaceTension(0.0).grad(a) == 0)
    assert Coulomb(0).value(a) == 0


@pytest.mark.parametrize("key", POSITIVE_ONLY)
def test_bad_mass_or_radius(key):
    pot = BUILTINS[key]
    a = np.array([1.3, 1.0, 0.7])
    if key in ("gravity", "coulomb", "surface"):
        with pytest.raises(ValueError, match="radius"):
            pot.value(a, MASS, 0.0)
    if key == "gravity":
        with pytest.raises(ValueError, match="mass"):
            pot.grad(a, -1.0, RADIUS)


# --- names, reprs ------------------------------------------------------------------------------


@pytest.mark.parametrize("key", list(BUILTINS))
def test_repr_round_trips_and_name(key):
    pot = BUILTINS[key]
    assert isinstance(pot.name, str) and pot.name
    namespace = {c.__name__: c for c in (Harmonic, Quartic, SelfGravity, Coulomb, Polytrope, SurfaceTension, Zero)}
    again = eval(repr(pot), namespace)
    assert isinstance(again, Potential)
    a = random_shapes(2, seed=11)
    np.testing.assert_array_equal(again.value(a, MASS, RADIUS), pot.value(a, MASS, RADIUS))


# --- heyoka ------------------------------------------------------------------------------------


@pytest.mark.heyoka
@pytest.mark.parametrize(
    "pot",
    [
        BUILTINS["harmonic"],
        BUILTINS["quartic"],
        BUILTINS["polytrope"],
        Polytrope(0.7, 1.4),
        BUILTINS["harmonic"] + BUILTINS["quartic"] + BUILTINS["polytrope"],
    ],
    ids=repr,
)
def test_heyoka_expression_matches_value(pot):
    hy = pytest.importorskip("heyoka")
    a_vars = hy.make_vars("a1", "a2", "a3")
    cf = hy.cfunc([pot.heyoka(a_vars, MASS, RADIUS)], a_vars)
    shapes = random_shapes(5, seed=12)
    # batch mode: inputs (n_vars, n_points) -> outputs (n_outputs, n_points)
    out = cf(np.ascontiguousarray(shapes.T))[0]
    # the same few double operations in a different order (heyoka may fold constants): 1e-14
    np.testing.assert_allclose(out, pot.value(shapes, MASS, RADIUS), rtol=1e-14, atol=0)


@pytest.mark.parametrize("key", ["gravity", "coulomb", "surface"])
def test_no_heyoka_for_elliptic_integrals(key):
    hy = pytest.importorskip("heyoka")
    a_vars = hy.make_vars("a1", "a2", "a3")
    with pytest.raises(NotImplementedError, match="no elliptic integrals"):
        BUILTINS[key].heyoka(a_vars, MASS, RADIUS)
    # ... and a Sum containing one of them cannot have one either
    with pytest.raises(NotImplementedError):
        (Harmonic() + BUILTINS[key]).heyoka(a_vars, MASS, RADIUS)
