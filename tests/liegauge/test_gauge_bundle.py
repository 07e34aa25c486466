"""The bundle P = GL+(3) → Q (seed §3.1, §4): projection, trivialisation, right action, vertical
space, fundamental fields, metric, horizontal/vertical splitting and the connection form; the
independent (chart-free) derivations of the irrotational and falling-cat Christoffel symbols.

Tolerances: ``ROUND = 1e-13`` for identities that hold exactly in exact arithmetic (a few dozen
flops on O(1) matrices, plus SVD/eigh round-off ~1e-15 relative amplified by 1/gap ≈ 3 at the
axes used here); ``FD_TOL = 1e-8`` for tangents obtained from curves by central differences at
step 1e-5 (truncation h² ≈ 1e-10 × third derivatives, round-off 1e-16/1e-5 = 1e-11).
"""

from __future__ import annotations

import numpy as np
import pytest

import liegauge as lg
from liegauge import bundle as B
from liegauge import connections as C
from liegauge.groups import so3 as SO3

ROUND = 1e-13
FD_TOL = 1e-8
FD_H = 1e-5
A0 = np.array([1.3, 1.0, 0.7])

CONNECTIONS = {
    "rigid": C.rigid,
    "irrotational": C.irrotational,
    "falling_cat": C.falling_cat,
    "s_type(-1.3)": lambda: C.s_type(-1.3),
    "tanh-user": lambda: C.custom(
        lambda a: (
            np.array([0.3, -0.2, 0.5]) + np.array([0.7, 1.1, -0.4]) * np.tanh(a[..., [1, 2, 0]] * a[..., [2, 0, 1]])
        )
    ),
}


def sample(seed=0, a=A0):
    rng = np.random.default_rng(seed)
    R, S = SO3.random(rng), SO3.random(rng)
    return R, np.asarray(a, float), S, rng


def curve_tangent(f, h=FD_H):
    """d/dθ f(θ) at θ = 0 by central differences."""
    return (f(h) - f(-h)) / (2 * h)


# -- projection, chart, trivialisation ----------------------------------------------------------
def test_chart_round_trip_and_canonical_choice():
    R, a, S, _ = sample()
    xi = B.compose_chart(R, a, S)
    Rc, ac, Sc = B.chart(xi)
    assert np.max(np.abs(B.compose_chart(Rc, ac, Sc) - xi)) < ROUND
    assert np.all(np.diff(ac) < 0)  # a sorted descending
    assert abs(np.linalg.det(Rc) - 1) < ROUND and abs(np.linalg.det(Sc) - 1) < ROUND
    # the same representative as RiemannEllipsoid.from_cartesian
    model = lg.RiemannEllipsoid()
    y = model.from_cartesian(xi, np.zeros((3, 3)))
    assert np.max(np.abs(model.R(y) - Rc)) < ROUND and np.max(np.abs(model.S(y) - Sc)) < ROUND
    # idempotent
    assert all(np.max(np.abs(u - v)) < ROUND for u, v in zip(B.chart(B.compose_chart(Rc, ac, Sc)), (Rc, ac, Sc)))


def test_chart_follows_reference_representative():
    # a not sorted and R, S not canonical: with ref the chart returns exactly this representative
    R, _, S, rng = sample(seed=1)
    a = np.array([0.7, 1.3, 1.0])
    xi = B.compose_chart(R, a, S)
    Rr, ar, Sr = B.chart(xi, ref=(R, a))
    assert np.max(np.abs(Rr - R)) < ROUND and np.max(np.abs(ar - a)) < ROUND and np.max(np.abs(Sr - S)) < ROUND
    # and stays continuous under a small perturbation
    xi2 = xi + 1e-6 * rng.standard_normal((3, 3))
    R2, a2, S2 = B.chart(xi2, ref=(R, a))
    assert np.max(np.abs(R2 - R)) < 1e-5 and np.max(np.abs(a2 - a)) < 1e-5


def test_projection_and_trivialisation():
    R, a, S, _ = sample(seed=2)
    xi = B.compose_chart(R, a, S)
    q = B.projection(xi)
    assert np.max(np.abs(q - R.T @ np.diag(a**2) @ R)) < ROUND
    tau = B.trivialisation(q)
    assert np.max(np.abs(B.projection(tau) - q)) < ROUND  # π ∘ τ = id
    Rq, aq = B.base_chart(q)
    Rc, ac, _ = B.chart(xi)
    assert np.max(np.abs(Rq - Rc)) < ROUND and np.max(np.abs(aq - ac)) < ROUND
    assert np.max(np.abs(tau - Rq.T @ np.diag(aq))) < ROUND  # τ(q) = Rᵗ A
    # ξ = τ(q) S: ξ and τ(q) lie in the same fibre, τ(q)⁻¹ ξ ∈ SO(3)
    g = np.linalg.solve(tau, xi)
    assert SO3.orthogonality_defect(g) < ROUND


def test_right_action():
    R, a, S, rng = sample(seed=3)
    xi = B.compose_chart(R, a, S)
    g = SO3.random(rng)
    xg = B.right_action(xi, g)
    assert np.max(np.abs(B.projection(xg) - B.projection(xi))) < ROUND  # π ∘ R_g = π
    # in the chart: (q; S) ↦ (q; S g⁻¹)
    assert np.max(np.abs(B.chart(xg, ref=(R, a))[2] - S @ g.T)) < ROUND
    # R_{g1} R_{g2} = R_{g1 g2} (seed §4: a homomorphism)
    g2 = SO3.random(rng)
    assert np.max(np.abs(B.right_action(B.right_action(xi, g2), g) - B.right_action(xi, g @ g2))) < ROUND


# -- tangent vectors, invariant fields, metric --------------------------------------------------
def test_invariant_fields_are_curve_tangents():
    R, a, S, rng = sample(seed=4)
    xi = B.compose_chart(R, a, S)
    X = rng.standard_normal((3, 3))
    lam = rng.standard_normal(3)
    # Eq.(diffop): R_X is the tangent of θ ↦ exp(−θX) ξ; L_Y of θ ↦ ξ exp(θY); Λ* of θ ↦ ξ exp(θΛ)
    from scipy.linalg import expm

    assert np.max(np.abs(B.right_invariant(xi, X) - curve_tangent(lambda t: expm(-t * X) @ xi))) < FD_TOL
    assert np.max(np.abs(B.left_invariant(xi, X) - curve_tangent(lambda t: xi @ expm(t * X)))) < FD_TOL
    assert np.max(np.abs(B.fundamental(xi, lam) - curve_tangent(lambda t: xi @ SO3.exp(t * lam)))) < FD_TOL
    # Eq.(vorterm): (R_Λ)_S, the tangent of S ↦ exp(−θΛ) S, is −(Ad_{S⁻¹} Λ)*
    RL = curve_tangent(lambda t: B.compose_chart(R, a, SO3.exp(-t * lam) @ S))
    assert np.max(np.abs(RL + B.fundamental(xi, S.T @ lam))) < FD_TOL


def test_vertical_space_is_kernel_of_projection():
    R, a, S, rng = sample(seed=5)
    xi = B.compose_chart(R, a, S)
    V = B.vertical_basis(xi)
    assert V.shape == (3, 3, 3)
    for Z in V:
        assert np.max(np.abs(B.push_forward(xi, Z))) < ROUND
    # dimension 3 and ker π_* exactly 3-dimensional (π_* onto the 6-dim T_q Q)
    J = np.stack([B.push_forward(xi, E).ravel() for E in np.eye(9).reshape(9, 3, 3)])
    assert np.linalg.matrix_rank(J, tol=1e-10) == 6
    assert np.linalg.matrix_rank(V.reshape(3, 9), tol=1e-10) == 3
    # π_* V equals the derivative of the projection along a curve
    W = rng.standard_normal((3, 3))
    assert np.max(np.abs(B.push_forward(xi, W) - curve_tangent(lambda t: B.projection(xi + t * W)))) < FD_TOL


def test_metric_definition_and_invariance():
    R, a, S, rng = sample(seed=6)
    xi = B.compose_chart(R, a, S)
    X, Y = rng.standard_normal((2, 3, 3))
    g = B.metric(xi, X, Y)
    assert abs(g - np.trace(X @ xi @ xi.T @ Y.T)) < ROUND
    assert abs(g - B.inner(B.right_invariant(xi, X), B.right_invariant(xi, Y))) < ROUND
    # left SO(3) (L_r* R_X = R_{Ad_r X}) and right G invariance (seed §3.4)
    r, h = SO3.random(rng), SO3.random(rng)
    assert abs(B.metric(r @ xi, r @ X @ r.T, r @ Y @ r.T) - g) < ROUND
    assert abs(B.metric(B.right_action(xi, h), X, Y) - g) < ROUND


def test_kinetic_energy_from_metric():
    """(m/2) g(ξ̇, ξ̇) = Eq.(Riemannkinetic) in the SPEC §2 component form."""
    R, a, S, rng = sample(seed=7)
    w, lam, adot = rng.standard_normal((3, 3))
    V = B.tangent(R, a, S, w, adot, lam)
    T = 0.0
    for i, j, k in lg._model.PAIRS:
        s2, c2 = a[i] ** 2 + a[j] ** 2, a[i] * a[j]
        T += s2 * (w[k] ** 2 + lam[k] ** 2) - 4 * c2 * w[k] * lam[k]
    T += np.sum(adot**2)
    assert abs(B.inner(V, V) - T) < ROUND * 10


def test_tangent_and_chart_velocity_round_trip():
    R, a, S, rng = sample(seed=8)
    xi = B.compose_chart(R, a, S)
    w, lam, adot = rng.standard_normal((3, 3))
    V = B.tangent(R, a, S, w, adot, lam)
    # Eq.(threeterms): the tangent of t ↦ R(t)ᵗ A(t) S(t) with Ṙ = ΩR, Ṡ = ΛS
    Vc = curve_tangent(lambda t: B.compose_chart(SO3.exp(t * w) @ R, a + t * adot, SO3.exp(t * lam) @ S))
    assert np.max(np.abs(V - Vc)) < FD_TOL
    w2, ad2, l2 = B.chart_velocity(xi, V, ref=(R, a))
    assert max(np.max(np.abs(w2 - w)), np.max(np.abs(ad2 - adot)), np.max(np.abs(l2 - lam))) < ROUND * 10
    # base tangent / base velocity
    q = B.projection(xi)
    qdot = B.base_tangent(R, a, w, adot)
    assert np.max(np.abs(qdot - B.push_forward(xi, V))) < ROUND * 10
    assert np.max(np.abs(B.base_velocity(q, qdot, ref=(R, a)) - np.concatenate([w, adot]))) < ROUND * 10


# -- connections on the bundle -------------------------------------------------------------------
@pytest.mark.parametrize("name", CONNECTIONS)
def test_connection_form_properties(name):
    """Seed §4.4: ω(X) = 0 iff X horizontal; ω(Λ*) = Λ; ω((R_g)_* X) = Ad_g ω(X); and the split
    V = hV + vV with π_* hV = π_* V, vV vertical, h idempotent."""
    conn = CONNECTIONS[name]()
    R, a, S, rng = sample(seed=9)
    xi = B.compose_chart(R, a, S)
    ref = (R, a)
    V = rng.standard_normal((3, 3))
    hV, vV = conn.horizontal(xi, V, ref), conn.vertical(xi, V, ref)
    assert np.max(np.abs(hV + vV - V)) < ROUND
    assert np.max(np.abs(B.push_forward(xi, hV) - B.push_forward(xi, V))) < ROUND * 10
    assert np.max(np.abs(B.push_forward(xi, vV))) < ROUND * 10
    assert np.max(np.abs(conn.horizontal(xi, hV, ref) - hV)) < ROUND * 10
    assert np.max(np.abs(conn.connection_form(xi, hV, ref))) < ROUND * 10
    lam = rng.standard_normal(3)
    assert np.max(np.abs(conn.connection_form(xi, B.fundamental(xi, lam), ref) - lam)) < ROUND * 10
    g = SO3.random(rng)
    # (R_g)_* V = V g⁻¹ at ξ g⁻¹ (the differential of ξ ↦ ξ g⁻¹)
    lhs = conn.connection_form(B.right_action(xi, g), V @ g.T, ref)
    assert np.max(np.abs(lhs - g @ conn.connection_form(xi, V, ref))) < ROUND * 10


@pytest.mark.parametrize("name", CONNECTIONS)
def test_horizontal_lifts_of_base_frame(name):
    conn = CONNECTIONS[name]()
    R, a, S, _ = sample(seed=10)
    xi = B.compose_chart(R, a, S)
    E = conn.horizontal_lifts(xi, ref=(R, a))
    G = conn.christoffel(a)
    for k in range(3):
        ek = np.eye(3)[k]
        # E_k = (R_{e_k})_R + Γ_k (R_{e_k})_S: tangent of θ ↦ (exp(−θ e_k) R)ᵗ A (exp(−θ Γ_k e_k) S)
        Ek = curve_tangent(lambda t, ek=ek, g=G[k]: B.compose_chart(SO3.exp(-t * ek) @ R, a, SO3.exp(-t * g * ek) @ S))
        assert np.max(np.abs(E[k] - Ek)) < FD_TOL
        dak = curve_tangent(lambda t, ek=ek: B.compose_chart(R, a + t * ek, S))
        assert np.max(np.abs(E[3 + k] - dak)) < FD_TOL
        assert np.max(np.abs(conn.connection_form(xi, E[k], (R, a)))) < ROUND * 10
        assert np.max(np.abs(conn.connection_form(xi, E[3 + k], (R, a)))) < ROUND * 10
    # π_* E_k = base tangent of R_{e_k} (ω = −e_k); a basis of the 6-dim horizontal space
    assert np.linalg.matrix_rank(E.reshape(6, 9), tol=1e-10) == 6
    v = np.concatenate([-np.eye(3)[1], np.zeros(3)])
    assert np.max(np.abs(B.horizontal_lift_vector(conn, xi, v, (R, a)) - E[1])) < ROUND


def test_riemannian_connection_is_orthogonal_complement():
    """Seed §4.2, derived independently: horizontal = g-orthogonal complement of V_ξ (no chart in the
    projection); read off Γ^a_i in the chart: diagonal, equal to 2a_ja_k/(a_j² + a_k²)."""
    R, a, S, rng = sample(seed=11)
    xi = B.compose_chart(R, a, S)
    V = rng.standard_normal((3, 3))
    hV = B.orthogonal_horizontal(xi, V)
    for Z in B.vertical_basis(xi):
        assert abs(B.inner(hV, Z)) < ROUND * 10
    # H_ξ = {R_Y : Y symmetric} (seed §4.2): hV ξ⁻¹ is symmetric
    Y = -hV @ np.linalg.inv(xi)
    assert np.max(np.abs(Y - Y.T)) < ROUND * 10
    G, dev = B.christoffel_matrix(B.orthogonal_horizontal, xi, ref=(R, a))
    assert dev < ROUND * 10
    expected = np.diag(
        [
            2 * a[1] * a[2] / (a[1] ** 2 + a[2] ** 2),
            2 * a[2] * a[0] / (a[2] ** 2 + a[0] ** 2),
            2 * a[0] * a[1] / (a[0] ** 2 + a[1] ** 2),
        ]
    )
    assert np.max(np.abs(G - expected)) < ROUND * 10
    assert np.max(np.abs(C.irrotational().horizontal(xi, V, (R, a)) - hV)) < ROUND * 10


def test_invariant_connection_is_symmetric_split():
    """Seed §4.3, derived independently: M_3 = g ⊕ m, horizontal = ξ·m (left-invariant symmetric);
    Γ^a_i diagonal, equal to (a_j² + a_k²)/(2 a_j a_k)."""
    R, a, S, rng = sample(seed=12)
    xi = B.compose_chart(R, a, S)
    V = rng.standard_normal((3, 3))
    G, dev = B.christoffel_matrix(B.symmetric_horizontal, xi, ref=(R, a))
    assert dev < ROUND * 10
    expected = np.diag(
        [
            (a[1] ** 2 + a[2] ** 2) / (2 * a[1] * a[2]),
            (a[2] ** 2 + a[0] ** 2) / (2 * a[2] * a[0]),
            (a[0] ** 2 + a[1] ** 2) / (2 * a[0] * a[1]),
        ]
    )
    assert np.max(np.abs(G - expected)) < ROUND * 10
    assert np.max(np.abs(C.falling_cat().horizontal(xi, V, (R, a)) - B.symmetric_horizontal(xi, V))) < ROUND * 10
    # ω(V) = antisymmetric part of ξ⁻¹V
    form = C.falling_cat().connection_form(xi, V, (R, a))
    assert np.max(np.abs(form - B.symmetric_connection_form(xi, V))) < ROUND * 10


def test_s_type_family_endpoints_on_bundle():
    R, a, S, rng = sample(seed=13)
    xi = B.compose_chart(R, a, S)
    ref = (R, a)
    V = rng.standard_normal((3, 3))
    assert np.max(np.abs(C.s_type(0.0).horizontal(xi, V, ref) - C.rigid().horizontal(xi, V, ref))) < ROUND
    # f = −2 is irrotational on axis 1: the lifts of R_{e_1} and of the vibrations agree
    E_s = C.s_type(-2.0).horizontal_lifts(xi, ref)
    E_i = C.irrotational().horizontal_lifts(xi, ref)
    for n in (0, 3, 4, 5):
        assert np.max(np.abs(E_s[n] - E_i[n])) < ROUND


def test_pullback_closed_form_on_base():
    R, a, S, _ = sample(seed=14)
    q = R.T @ np.diag(a**2) @ R
    conn = C.falling_cat()
    G = conn.christoffel(a)
    for k in range(3):
        w = -np.eye(3)[k]  # R_{e_k}
        A_rot = B.pullback(conn, q, B.base_tangent(R, a, w, np.zeros(3)), (R, a))
        assert np.max(np.abs(A_rot - G[k] * np.eye(3)[k])) < ROUND * 10
        A_vib = B.pullback(conn, q, B.base_tangent(R, a, np.zeros(3), np.eye(3)[k]), (R, a))
        assert np.max(np.abs(A_vib)) < ROUND * 10


def test_batched_bundle_operations():
    rng = np.random.default_rng(15)
    R, S = SO3.random(rng, (4,)), SO3.random(rng, (4,))
    a = np.array([1.3, 1.0, 0.7]) * rng.uniform(0.8, 1.2, (4, 1))
    xi = B.compose_chart(R, a, S)
    V = rng.standard_normal((4, 3, 3))
    conn = C.irrotational()
    hb = conn.horizontal(xi, V)
    for n in range(4):
        assert np.max(np.abs(hb[n] - conn.horizontal(xi[n], V[n]))) < ROUND
    assert conn.horizontal_lifts(xi).shape == (4, 6, 3, 3)


# -- bad input ---------------------------------------------------------------------------------------
def test_degenerate_shape_errors():
    R, _, S, _ = sample(seed=16)
    xi = B.compose_chart(R, np.array([1.2, 1.2, 0.7]), S)
    with pytest.raises(lg.ChartSingularError, match=r"degenerate: a_1 = a_2.*Cartesian form"):
        B.chart(xi)
    with pytest.raises(ValueError, match="a_1 = a_2"):
        B.trivialisation(B.projection(xi))
    with pytest.raises(ValueError, match="a_1 = a_2"):
        C.irrotational().horizontal(xi, np.eye(3))


def test_bad_points():
    with pytest.raises(ValueError, match="det"):
        B.chart(np.diag([1.0, 1.0, -2.0]))
    with pytest.raises(ValueError, match="NaN"):
        B.projection(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="symmetric"):
        B.trivialisation(np.array([[2.0, 1.0, 0], [0, 1.0, 0], [0, 0, 0.5]]))
    with pytest.raises(ValueError, match="positive definite"):
        B.trivialisation(np.diag([2.0, -1.0, 0.5]))
    with pytest.raises(ValueError, match="Connection"):
        B.connection_form("irrotational", np.eye(3), np.eye(3))
    with pytest.raises(ValueError, match="shape"):
        B.horizontal_lift_vector(C.rigid(), np.diag([1.3, 1.0, 0.7]), np.zeros(3))
