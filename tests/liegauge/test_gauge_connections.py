"""Connections of seed §4 and §5: Christoffel symbols, their derivatives, field tensors, bad input.

Expected values come from the paper's formulas typed here independently, from the momenta of
``RiemannEllipsoid`` (C = 0 ⇔ irrotational, L = 0 ⇔ falling cat), or from derivatives of those
formulas by complex step (exact to round-off, ~1e-16: no subtractive cancellation) — never from the
code under test.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import liegauge as lg
from liegauge import connections as C
from liegauge._model import PAIRS

ROUND = 1e-14  # a handful of flops on O(1) numbers
CS_TOL = 1e-14  # complex-step reference: round-off of a few flops
A0 = np.array([1.3, 1.0, 0.7])

axes = st.lists(st.floats(0.2, 5.0), min_size=3, max_size=3).map(np.array)


def paper_irrotational(a):
    return np.array([2 * a[i] * a[j] / (a[i] ** 2 + a[j] ** 2) for i, j, _ in PAIRS])


def paper_cat(a):
    return np.array([(a[i] ** 2 + a[j] ** 2) / (2 * a[i] * a[j]) for i, j, _ in PAIRS])


def cs_jacobian(f, a, h=1e-30):
    """J[i, j] = ∂f_j/∂a_i = Im f(a + i h e_i)/h (complex step)."""
    J = np.empty((3, 3))
    for i in range(3):
        z = a.astype(complex)
        z[i] += 1j * h
        J[i] = np.imag(f(z)) / h
    return J


BUILTINS = {
    "rigid": (C.rigid, lambda a: np.zeros(3, dtype=np.asarray(a).dtype)),
    "irrotational": (C.irrotational, paper_irrotational),
    "falling_cat": (C.falling_cat, paper_cat),
    "s_type(-0.7)": (lambda: C.s_type(-0.7), lambda a: np.array([0.35 * paper_irrotational(a)[0], 0.0, 0.0])),
}


@pytest.mark.parametrize("name", BUILTINS)
def test_christoffel_values(name):
    make, formula = BUILTINS[name]
    conn = make()
    for a in (A0, np.array([0.5, 2.0, 1.1])):
        assert np.max(np.abs(conn.christoffel(a) - formula(a))) < ROUND


@given(axes)
@settings(max_examples=50, deadline=None)
def test_irrotational_at_most_one_cat_at_least_one(a):
    # seed §4: "the irrotational Christoffel symbols are at most one and the falling cat's are at least one";
    # and Γ_cat = 1/Γ_irr (used in docs/gauge.md for the Dedekind-dual reading of the falling cat)
    g_irr, g_cat = C.irrotational().christoffel(a), C.falling_cat().christoffel(a)
    assert np.all(g_irr <= 1 + ROUND) and np.all(g_cat >= 1 - ROUND)
    assert np.max(np.abs(g_irr * g_cat - 1)) < 1e-12


@pytest.mark.parametrize("name", BUILTINS)
def test_analytic_jacobian_matches_finite_differences(name):
    make, formula = BUILTINS[name]
    conn = make()
    for a in (A0, np.array([0.5, 2.0, 1.1])):
        assert np.max(np.abs(conn.christoffel_jacobian(a) - cs_jacobian(formula, a))) < CS_TOL


def test_momentum_characterisations():
    """C = 0 ⇔ λ_k = Γ^irr_k ω_k and L = 0 ⇔ λ_k = Γ^cat_k ω_k, with L, C from RiemannEllipsoid."""
    model = lg.RiemannEllipsoid()
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(0.5, 2.0, 3)
        w = rng.standard_normal(3)
        L, Cc = model.momenta(a, w, C.irrotational().lam(a, w))
        assert np.max(np.abs(Cc)) < ROUND * 10 and np.max(np.abs(L)) > 1e-3
        L, Cc = model.momenta(a, w, C.falling_cat().lam(a, w))
        assert np.max(np.abs(L)) < ROUND * 10 and np.max(np.abs(Cc)) > 1e-3


def test_s_type_endpoints_and_range():
    a = np.array([0.9, 1.4, 0.6])
    assert np.array_equal(C.s_type(0.0).christoffel(a), C.rigid().christoffel(a))
    g = C.s_type(-2.0).christoffel(a)
    assert abs(g[0] - C.irrotational().christoffel(a)[0]) < ROUND and g[1] == g[2] == 0.0
    g = C.s_type(-2.0, axis=3).christoffel(a)
    assert abs(g[2] - C.irrotational().christoffel(a)[2]) < ROUND and g[0] == g[1] == 0.0
    for bad in (0.5, -2.5, float("nan"), "x"):
        with pytest.raises(ValueError, match=r"\[-2, 0\]"):
            C.s_type(bad)
    with pytest.raises(ValueError, match="axis"):
        C.s_type(-1.0, axis=0)


@pytest.mark.parametrize("name", BUILTINS)
def test_field_tensors_definition(name):
    """Eq.(fieldtensors): T_ij = ½ ∂Γ_j/∂a_i (derivative index first), R_k = ½(Γ_k − Γ_iΓ_j)."""
    make, formula = BUILTINS[name]
    conn = make()
    a = np.array([1.1, 0.6, 1.7])
    T, R = conn.field_tensors(a)
    J = cs_jacobian(formula, a)
    assert np.max(np.abs(T - 0.5 * J)) < CS_TOL
    G = formula(a)
    for i, j, k in PAIRS:
        assert abs(R[k] - 0.5 * (G[k] - G[i] * G[j])) < ROUND


def test_batch_shapes():
    a = np.random.default_rng(1).uniform(0.5, 2.0, (4, 5, 3))
    for make, _ in BUILTINS.values():
        conn = make()
        assert conn.christoffel(a).shape == (4, 5, 3)
        T, R = conn.field_tensors(a)
        assert T.shape == (4, 5, 3, 3) and R.shape == (4, 5, 3)
        assert conn.curvature(a).shape == (4, 5, 6, 6, 3)
    conn = C.irrotational()
    assert np.allclose(conn.christoffel(a)[2, 3], conn.christoffel(a[2, 3]), rtol=0, atol=ROUND)


def test_curvature_frame_layout():
    conn = C.falling_cat()
    F = conn.curvature(A0)
    T, R = conn.field_tensors(A0)
    assert np.allclose(F, -np.swapaxes(F, 0, 1), atol=0)  # a 2-form
    assert np.all(F[3:, 3:] == 0)  # F(∂/∂a_i, ∂/∂a_j) = 0
    assert F[3 + 0, 2, 2] == T[0, 2]  # F(∂/∂a_1, R_e3) = T_13 e_3
    assert F[0, 1, 2] == R[2]  # F(R_e1, R_e2) = R_3 e_3
    # chart velocities: ω = e_3 is the base vector −R_{e_3}
    u, v = np.array([0, 0, 0, 1.0, 0, 0]), np.array([0, 0, 1.0, 0, 0, 0])
    assert np.allclose(conn.curvature_form(A0, u, v), [0, 0, -T[0, 2]], atol=0)


def test_pullback_closed_form():
    conn = C.irrotational()
    G = conn.christoffel(A0)
    for k in range(3):
        w = np.zeros(3)
        w[k] = -1.0  # R_{e_k}
        assert np.allclose(conn.pullback(A0, w), G[k] * np.eye(3)[k], atol=0)
        assert np.all(conn.pullback(A0, np.zeros(3), adot=np.eye(3)[k]) == 0)


# -- user connections -------------------------------------------------------------------------
def tanh_gamma(a):
    return np.array([0.3, -0.2, 0.5]) + np.array([0.7, 1.1, -0.4]) * np.tanh(a[..., [1, 2, 0]] * a[..., [2, 0, 1]])


def test_custom_complex_step_is_exact():
    conn = C.custom(tanh_gamma)
    assert conn.derivative == "complex-step"
    a = np.array([0.8, 1.3, 0.5])
    # analytic derivative of c_k + d_k tanh(a_i a_j): d_k sech²(a_i a_j) (a_j e_i + a_i e_j)
    d = np.array([0.7, 1.1, -0.4])
    J = np.zeros((3, 3))
    for i, j, k in PAIRS:
        s = d[k] / np.cosh(a[i] * a[j]) ** 2
        J[i, k] += s * a[j]
        J[j, k] += s * a[i]
    assert np.max(np.abs(conn.christoffel_jacobian(a) - J)) < ROUND


def real_only(a):
    if np.iscomplexobj(a):
        raise TypeError("this Γ accepts real a only")
    return np.sqrt(a)


def test_custom_falls_back_to_central_differences_for_non_analytic_code():
    # abs() is not complex-analytic (complex step would give 0): 'auto' must detect it at the probe
    conn = C.custom(lambda a: np.abs(a - 0.9))
    assert conn.derivative == "central-4"
    a = np.array([1.3, 1.0, 0.7])
    assert np.max(np.abs(conn.christoffel_jacobian(a) - np.diag(np.sign(a - 0.9)))) < 1e-10
    with pytest.raises(ValueError, match="complex"):
        C.custom(real_only, derivative="complex-step")


def test_custom_central_differences_accuracy():
    conn = C.custom(tanh_gamma, derivative="central")
    exact = C.custom(tanh_gamma, derivative="complex-step")
    a = np.array([0.8, 1.3, 0.5])
    # stated accuracy of the 4th-order central differences (connections.FD_REL_STEP): ≲ 1e-12 here
    assert np.max(np.abs(conn.christoffel_jacobian(a) - exact.christoffel_jacobian(a))) < 1e-11


def test_custom_pointwise_and_explicit_jacobian():
    pointwise = C.custom(lambda a: np.array([a[1] * a[2], 0.0, 1.0 / a[0]]), vectorized=False)
    a = np.random.default_rng(2).uniform(0.5, 2, (2, 4, 3))
    G = pointwise.christoffel(a)
    assert G.shape == (2, 4, 3) and np.allclose(G[..., 0], a[..., 1] * a[..., 2], atol=0)
    jac = lambda a: np.array([[0, 0, -1 / a[0] ** 2], [a[2], 0, 0], [a[1], 0, 0]])
    conn = C.custom(lambda a: np.array([a[1] * a[2], 0.0, 1.0 / a[0]]), jacobian=jac, vectorized=False)
    assert conn.derivative == "analytic"
    assert np.allclose(conn.field_tensors(A0)[0], 0.5 * jac(A0), atol=0)


@pytest.mark.parametrize(
    "fn, msg",
    [
        (lambda a: np.ones(2), r"shape of a, \(3,\).*returned shape \(2,\)"),
        (lambda a: np.ones((3, 3)), r"returned shape \(3, 3\)"),
        (lambda a: np.array([1.0, np.nan, 0.0]), "non-finite"),
        (lambda a: np.array([1.0, np.inf, 0.0]), "non-finite"),
        (lambda a: np.array(["a", "b", "c"]), "numbers"),
        (lambda a: 1 / 0, "ZeroDivisionError"),
    ],
)
def test_custom_bad_gamma(fn, msg):
    with pytest.raises(ValueError, match=msg):
        C.custom(fn)


def test_custom_bad_values_later_and_bad_arguments():
    conn = C.custom(lambda a: np.where(a > 2.0, np.nan, a))  # fine at the probe, NaN for a_i > 2
    with pytest.raises(ValueError, match="non-finite.*a = "):
        conn.christoffel(np.array([2.5, 1.0, 0.5]))
    with pytest.raises(ValueError, match="callable"):
        C.custom(3.0)
    with pytest.raises(ValueError, match="derivative"):
        C.custom(tanh_gamma, derivative="spline")
    with pytest.raises(ValueError, match="jacobian"):
        C.custom(tanh_gamma, jacobian=lambda a: np.ones(3))


@pytest.mark.parametrize("bad", [[1.0, -0.5, 0.3], [1.0, np.nan, 0.3], [1.0, 2.0]])
def test_bad_axes(bad):
    with pytest.raises(ValueError, match="a "):
        C.irrotational().christoffel(bad)


def test_custom_non_vectorised_gamma_is_caught():
    # written for a single shape: a batch of 3 shapes would be misread as a 3×3 matrix
    fn = lambda a: np.array([a[1] * a[2], a[2] * a[0], a[0] * a[1]]) / (a @ a)
    with pytest.raises(ValueError, match="vectorized=False"):
        C.custom(fn)
    conn = C.custom(fn, vectorized=False)
    a = np.array([[1.3, 1.0, 0.7], [1.1, 0.9, 0.6], [1.5, 1.2, 0.4]])
    assert np.allclose(conn.christoffel(a), np.stack([fn(x) for x in a]))
