"""Curvature, commutators, Bianchi and Cartan identities of seed §4.4–4.5, computed two ways.

The independent route: vector fields on the 9-dimensional space M_3(R) ⊃ GL+(3), their Lie brackets
by central differences with Richardson extrapolation (``bundle.lie_bracket``), and the connection
form.  Conventions: Kobayashi–Nomizu, Ω(X, Y) = −½ ω([X, Y]) for horizontal X, Y (as the paper).

Tolerances.  ``FD_TOL = 1e-9``: the finite differences (relative step 2e-4, one Richardson step)
have error ≲ 2e-10 on the O(1) quantities here — measured: ≲ 1e-11 for exact invariant-field
brackets (test_bracket_accuracy), ≲ 1e-11 for the frame commutators, ≲ 2e-10 for the curvature,
where chart-defined horizontal spaces vary on the axis-gap scale 0.3 (bundle.directional_derivative
docstring).  1e-9 leaves a factor ≥ 5 for the sums of six finite-difference terms in the Bianchi and
Cartan checks.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from liegauge import bundle as B
from liegauge import connections as C
from liegauge._model import PAIRS
from liegauge.groups import so3 as SO3

FD_TOL = 1e-9
EXACT_BRACKET_TOL = 1e-11
A0 = np.array([1.3, 1.0, 0.7])
EPS = SO3.EPS


def random_user_connection():
    """A smooth user connection that is NOT permutation covariant: Γ_k = c_k + d_k tanh(a_i a_j)."""
    c = np.array([0.3, -0.2, 0.5])
    d = np.array([0.7, 1.1, -0.4])
    return C.custom(lambda a: c + d * np.tanh(a[..., [1, 2, 0]] * a[..., [2, 0, 1]]), name="tanh-user")


CONNECTIONS = {
    "rigid": C.rigid,
    "irrotational": C.irrotational,
    "falling_cat": C.falling_cat,
    "s_type(-1.3)": lambda: C.s_type(-1.3),
    "s_type(-0.4, axis=2)": lambda: C.s_type(-0.4, axis=2),
    "tanh-user": random_user_connection,
}


def point(seed=3, a=A0):
    rng = np.random.default_rng(seed)
    R, S = SO3.random(rng), SO3.random(rng)
    xi = B.compose_chart(R, a, S)
    return xi, (R, np.asarray(a, float), S), rng


def frame_fields(conn, ref):
    """The horizontal frame (E_1, E_2, E_3, ∂/∂a_1, ∂/∂a_2, ∂/∂a_3) as vector fields on M_3(R)."""
    return [lambda x, n=n: B.horizontal_lifts(conn, x, ref)[n] for n in range(6)]


def fundamental_of(xi, S, v):
    """(Ad_{S⁻¹} hat(v))* at ξ: the matrix ξ Sᵗ hat(v) S."""
    return xi @ S.T @ SO3.hat(v) @ S


def test_bracket_accuracy():
    # exact: [R_X, R_Y] = R_[X,Y] (seed §2.2, "representation of the Lie algebra") and [L_X, L_Y] = L_[X,Y]
    xi, _, rng = point()
    X, Y = rng.standard_normal((2, 3, 3))
    br = B.lie_bracket(lambda x: -X @ x, lambda x: -Y @ x, xi)
    assert np.max(np.abs(br - (-(X @ Y - Y @ X) @ xi))) < EXACT_BRACKET_TOL
    br = B.lie_bracket(lambda x: x @ X, lambda x: x @ Y, xi)
    assert np.max(np.abs(br - xi @ (X @ Y - Y @ X))) < EXACT_BRACKET_TOL


@pytest.mark.parametrize("name", CONNECTIONS)
def test_commutators_of_horizontal_frame(name):
    """Paper's commutators: [∂_i, ∂_j] = 0, [∂_i, E_j] = −∂Γ_j/∂a_i (Ad_{S⁻¹}e_j)*,
    [E_i, E_j] = −ε_ijk (E_k + (Γ_k − Γ_iΓ_j)(Ad_{S⁻¹}e_k)*)."""
    conn = CONNECTIONS[name]()
    xi, ref, _ = point()
    R, a, S = ref
    fields = frame_fields(conn, ref)
    E = B.horizontal_lifts(conn, xi, ref)
    G = conn.christoffel(a)
    J = conn.christoffel_jacobian(a)
    I3 = np.eye(3)
    for i in range(3):
        for j in range(3):
            br = B.lie_bracket(fields[3 + i], fields[3 + j], xi)
            assert np.max(np.abs(br)) < FD_TOL
            br = B.lie_bracket(fields[3 + i], fields[j], xi)
            assert np.max(np.abs(br - (-J[i, j]) * fundamental_of(xi, S, I3[j]))) < FD_TOL
    for i, j, k in PAIRS:
        br = B.lie_bracket(fields[i], fields[j], xi)
        expected = -(E[k] + (G[k] - G[i] * G[j]) * fundamental_of(xi, S, I3[k]))
        assert np.max(np.abs(br - expected)) < FD_TOL


@pytest.mark.parametrize("name", CONNECTIONS)
def test_curvature_bracket_equals_field_tensors(name):
    """Ω(V, W) = −½ ω([hX̃, hỸ]) (numerical brackets of horizontally projected right-invariant
    fields) equals Ad_{S⁻¹} F(π_*V, π_*W) built from T_ij = ½∂Γ_j/∂a_i, R_k = ½(Γ_k − Γ_iΓ_j)."""
    conn = CONNECTIONS[name]()
    xi, ref, rng = point()
    for _ in range(3):
        V, W = rng.standard_normal((2, 3, 3))
        num = B.curvature_numeric(conn, xi, V, W)
        closed = B.curvature(conn, xi, V, W, ref)
        assert np.max(np.abs(num - closed)) < FD_TOL


@pytest.mark.parametrize(
    "name, horizontal, form",
    [
        ("irrotational", B.orthogonal_horizontal, B.orthogonal_connection_form),
        ("falling_cat", B.symmetric_horizontal, B.symmetric_connection_form),
    ],
)
def test_curvature_chart_free(name, horizontal, form):
    """The same with no chart at all in the numerical route: horizontal = metric complement of the
    fibre (irrotational) or ξ·m (falling cat); compared with the paper's closed form."""
    conn = CONNECTIONS[name]()
    xi, ref, rng = point(seed=11)
    xinv = np.linalg.inv(xi)
    for _ in range(3):
        V, W = rng.standard_normal((2, 3, 3))
        X = lambda x, V=V: horizontal(x, V @ xinv @ x)
        Y = lambda x, W=W: horizontal(x, W @ xinv @ x)
        num = -0.5 * form(xi, B.lie_bracket(X, Y, xi))
        assert np.max(np.abs(num - B.curvature(conn, xi, V, W, ref))) < FD_TOL


def test_curvature_named_components():
    """Ω(∂/∂a_i, E_j) = T_ij Ad_{S⁻¹}e_j and Ω(E_i, E_j) = ε_ijk R_k Ad_{S⁻¹}e_k, numerically."""
    conn = C.falling_cat()
    xi, ref, _ = point(seed=5)
    R, a, S = ref
    E = B.horizontal_lifts(conn, xi, ref)
    T, Rk = conn.field_tensors(a)
    for i in range(3):
        for j in range(3):
            num = B.curvature_numeric(conn, xi, E[3 + i], E[j])
            assert np.max(np.abs(num - T[i, j] * S.T[:, j])) < FD_TOL
    for i, j, k in PAIRS:
        num = B.curvature_numeric(conn, xi, E[i], E[j])
        assert np.max(np.abs(num - Rk[k] * S.T[:, k])) < FD_TOL


# -- Bianchi identities ------------------------------------------------------------------------
class TensorialForm(C.Connection):
    """The connection ``base`` but with its curvature replaced by an arbitrary horizontal equivariant
    2-form Θ of the same shape: Θ(∂_i, R_j) = T'_ij e_j, Θ(R_i, R_j) = ε_ijk R'_k e_k, Θ(∂_i, ∂_j) = 0.
    For Θ ≠ Ω the covariant derivative DΘ need not vanish, which tests the paper's formulas."""

    def __init__(self, base, Tfun, Rfun):
        super().__init__(base.name + "+Θ", base._gamma, base._jacobian, base.derivative, "test form")
        self.Tfun, self.Rfun = Tfun, Rfun

    def field_tensors(self, a):
        a = np.asarray(a, float)
        return self.Tfun(a), self.Rfun(a)


def dform3(conn, xi, ref, fields, trip):
    """3 DΘ(X, Y, Z) by Eq.(threeform) for horizontal fields, Θ = the closed-form curvature of conn."""
    X, Y, Z = (fields[n] for n in trip)
    Om = lambda V, W, x=xi: B.curvature(conn, x, V, W, ref)
    total = np.zeros(3)
    for P, Q, Rr in ((X, Y, Z), (Y, Z, X), (Z, X, Y)):
        total += B.directional_derivative(lambda x, Q=Q, Rr=Rr: B.curvature(conn, x, Q(x), Rr(x), ref), xi, P(xi))
        total -= Om(B.lie_bracket(P, Q, xi), Rr(xi))
    return total


def d_field_tensors(conn, a, h=1e-3):
    """∂T_ij/∂a_l and ∂R_k/∂a_l by 4th-order central differences: dT[l, i, j], dR[l, k]."""
    dT = np.empty((3, 3, 3))
    dR = np.empty((3, 3))
    for l in range(3):
        e = np.zeros(3)
        e[l] = h
        vals = [conn.field_tensors(a + s * e) for s in (2, 1, -1, -2)]
        dT[l] = (-vals[0][0] + 8 * vals[1][0] - 8 * vals[2][0] + vals[3][0]) / (12 * h)
        dR[l] = (-vals[0][1] + 8 * vals[1][1] - 8 * vals[2][1] + vals[3][1]) / (12 * h)
    return dT, dR


def paper_bianchi1(T, dT, i, j, k, prefactor):
    """Eq.(bianchi1): 3DΩ(E_i, ∂_j, ∂_k) = prefactor (∂T_ki/∂a_j − ∂T_ji/∂a_k) Ad_{S⁻¹}e_i (so(3) vector
    at S = I); the paper has prefactor ½."""
    out = np.zeros(3)
    out[i] = prefactor * (dT[j, k, i] - dT[k, j, i])
    return out


def paper_bianchi2(G, T, dR, i, j, k):
    """Eq.(bianchi2): 3DΩ(E_i, E_j, ∂_k) = ε_ijm (Γ_i T_kj + Γ_j T_ki − T_km + ∂R_m/∂a_k) e_m."""
    out = np.zeros(3)
    for m in range(3):
        out[m] = EPS[i, j, m] * (G[i] * T[k, j] + G[j] * T[k, i] - T[k, m] + dR[k, m])
    return out


@pytest.mark.parametrize("name", CONNECTIONS)
def test_bianchi_numerical_DOmega_vanishes(name):
    """DΩ = 0 (Bianchi identity) on every triple of the horizontal frame, by Eq.(threeform) with
    numerical derivatives and brackets.  True for any connection: tested for all, incl. tanh-user."""
    conn = CONNECTIONS[name]()
    xi, ref, _ = point(seed=7)
    fields = frame_fields(conn, ref)
    for trip in itertools.combinations(range(6), 3):
        assert np.max(np.abs(dform3(conn, xi, ref, fields, trip))) < FD_TOL, trip


@pytest.mark.parametrize("name", CONNECTIONS)
def test_paper_bianchi_formulas_vanish_for_field_tensors(name):
    """The right-hand sides of Eq.(bianchi1) and Eq.(bianchi2), evaluated with the field tensors and
    their a-derivatives (finite differences, error ~1e-11), vanish for every connection."""
    conn = CONNECTIONS[name]()
    for a in (A0, np.array([0.9, 1.6, 1.2])):
        G = conn.christoffel(a)
        T, _ = conn.field_tensors(a)
        dT, dR = d_field_tensors(conn, a)
        for i, j, k in itertools.product(range(3), repeat=3):
            assert np.max(np.abs(paper_bianchi1(T, dT, i, j, k, 0.5))) < FD_TOL
            assert np.max(np.abs(paper_bianchi2(G, T, dR, i, j, k))) < FD_TOL


def generic_tensors():
    """Arbitrary smooth T'(a), R'(a) — not derived from any Γ — so that DΘ ≠ 0."""
    P = np.array([[0.3, -1.1, 0.7], [0.9, 0.2, -0.5], [-0.4, 0.6, 1.3]])
    Q = np.array([0.8, -0.3, 0.45])
    Tfun = lambda a: np.sin(P * a[:, None] + np.outer(a, a) * 0.3 + 0.2 * np.prod(a))
    Rfun = lambda a: np.cos(Q * a[[1, 2, 0]] + a)
    return Tfun, Rfun


def test_bianchi_formulas_for_a_generic_form():
    """Test of the paper's algebra that can fail: for a horizontal equivariant 2-form Θ with
    arbitrary T', R', compare 3DΘ computed numerically with the paper's expressions.

    Eq.(bianchi2) holds as written.  Eq.(bianchi1) holds with prefactor 1, not the paper's ½: the
    derivation from Eq.(threeform) gives ∂_j Θ(∂_k, E_i) + ∂_k Θ(E_i, ∂_j) = (∂T_ki/∂a_j − ∂T_ji/∂a_k)
    Ad_{S⁻¹}e_i.  (Irrelevant for the curvature itself, where both sides vanish.)"""
    base = C.falling_cat()
    Tfun, Rfun = generic_tensors()
    form = TensorialForm(base, Tfun, Rfun)
    R = SO3.identity()
    S = SO3.identity()  # at S = I, Ad_{S⁻¹} e_m = e_m: the paper's vectors are read directly
    xi = B.compose_chart(R, A0, S)
    ref = (R, A0, S)
    fields = frame_fields(base, ref)
    G = base.christoffel(A0)
    T, _ = form.field_tensors(A0)
    dT, dR = d_field_tensors(form, A0)
    worst_half, worst_one, worst2 = 0.0, 0.0, 0.0
    size1 = 0.0
    for i, j, k in itertools.product(range(3), repeat=3):
        if j != k:
            num = dform3(form, xi, ref, fields, (i, 3 + j, 3 + k))
            size1 = max(size1, np.max(np.abs(num)))
            worst_one = max(worst_one, np.max(np.abs(num - paper_bianchi1(T, dT, i, j, k, 1.0))))
            worst_half = max(worst_half, np.max(np.abs(num - paper_bianchi1(T, dT, i, j, k, 0.5))))
        if i != j:
            num = dform3(form, xi, ref, fields, (i, j, 3 + k))
            worst2 = max(worst2, np.max(np.abs(num - paper_bianchi2(G, T, dR, i, j, k))))
    assert size1 > 0.1  # DΘ ≠ 0: the comparison is not vacuous
    assert worst_one < FD_TOL
    assert worst2 < FD_TOL
    assert worst_half > 0.05  # the paper's ½ is off by a factor 2 for a generic form


# -- the base manifold: pullbacks and dF + [𝒜, F] = 0 -------------------------------------------
def base_point(seed=2, a=A0):
    rng = np.random.default_rng(seed)
    R = SO3.random(rng)
    q = R.T @ np.diag(np.asarray(a) ** 2) @ R
    return q, (R, np.asarray(a, float)), rng


def sym(rng):
    M = rng.standard_normal((3, 3))
    return M + M.T


def pullback_numeric(conn, q, qdot, ref, h=2e-4):
    """𝒜(q̇) = ω(τ_* q̇): τ_* by finite differences of the trivialisation τ(q) = Rᵗ A, ω from the
    bundle's connection form at τ(q) (S = I).  Independent of the closed form −Γ∘ω."""
    tau = lambda x: B.trivialisation(x, ref)
    return conn.connection_form(tau(q), B.directional_derivative(tau, q, qdot, h), ref=ref)


@pytest.mark.parametrize("name", CONNECTIONS)
def test_pullback_of_connection_form(name):
    """Seed §4.5: 𝒜(∂/∂a_k) = 0, 𝒜(R_{e_k}) = Γ_k e_k, with 𝒜 = τ*ω computed numerically."""
    conn = CONNECTIONS[name]()
    q, ref, rng = base_point()
    R, a = ref
    G = conn.christoffel(a)
    for k in range(3):
        w = np.zeros(3)
        w[k] = -1.0  # R_{e_k}: Ṙ = −e_k R
        qdot = B.base_tangent(R, a, w, np.zeros(3))
        assert np.max(np.abs(pullback_numeric(conn, q, qdot, ref) - G[k] * np.eye(3)[k])) < FD_TOL
        qdot = B.base_tangent(R, a, np.zeros(3), np.eye(3)[k])
        assert np.max(np.abs(pullback_numeric(conn, q, qdot, ref))) < FD_TOL
    for _ in range(2):
        qdot = sym(rng)
        assert np.max(np.abs(pullback_numeric(conn, q, qdot, ref) - B.pullback(conn, q, qdot, ref))) < FD_TOL


def base_fields(conn, ref, Bs):
    """Constant vector fields q ↦ B on Sym(3) (they commute); 𝒜 and F evaluated in the chart at q."""

    def A_of(Bm):
        return lambda q: B.pullback(conn, q, Bm, ref)

    def F_of(B1, B2):
        def f(q):
            a = B.base_chart(q, ref)[1]
            return conn.curvature_form(a, B.base_velocity(q, B1, ref), B.base_velocity(q, B2, ref))

        return f

    return A_of, F_of


@pytest.mark.parametrize("name", CONNECTIONS)
def test_cartan_form_on_base(name):
    """Eq.(Cartanform): dF + [𝒜, F] = 0 on Q, with 3dF(X,Y,Z) = X F(Y,Z) + Y F(Z,X) + Z F(X,Y)
    (constant fields commute) and 3[𝒜, F](X,Y,Z) = [𝒜(X), F(Y,Z)] + cyclic (paper's definition)."""
    conn = CONNECTIONS[name]()
    q, ref, rng = base_point(seed=4)
    Bs = [sym(rng) for _ in range(4)]
    A_of, F_of = base_fields(conn, ref, Bs)
    size = 0.0
    for X, Y, Z in itertools.combinations(Bs, 3):
        dF = sum(B.directional_derivative(F_of(Q, Rr), q, P) for P, Q, Rr in ((X, Y, Z), (Y, Z, X), (Z, X, Y))) / 3
        AF = sum(SO3.bracket(A_of(P)(q), F_of(Q, Rr)(q)) for P, Q, Rr in ((X, Y, Z), (Y, Z, X), (Z, X, Y))) / 3
        assert np.max(np.abs(dF + AF)) < FD_TOL
        size = max(size, np.max(np.abs(dF)))
    # not vacuous where the gauge group acts non-abelianly (rigid: F = 0; S-type: 𝒜, F ∥ e_axis, dF = 0)
    if not (name == "rigid" or name.startswith("s_type")):
        assert size > 1e-3


@pytest.mark.parametrize("name", CONNECTIONS)
def test_structure_equation_on_base(name):
    """F = d𝒜 + ½[𝒜, 𝒜] (KN: F(X,Y) = ½(X𝒜(Y) − Y𝒜(X)) + ½[𝒜(X), 𝒜(Y)] for commuting X, Y), with 𝒜
    from the numerical pullback τ*ω — a third route to the field tensors, through neither the
    commutators nor the closed form of 𝒜."""
    conn = CONNECTIONS[name]()
    q, ref, rng = base_point(seed=6)
    _, F_of = base_fields(conn, ref, [])
    # nested differences (a derivative of a derivative): step h = 1e-3 for both, because the
    # eigenvector round-off (~1e-15) is divided by (h‖q‖)² — measured error 3e-9 at h = 1e-3
    # (3e-7 at h = 2e-4); tolerance 1e-7
    h = 1e-3
    for _ in range(3):
        X, Y = sym(rng), sym(rng)
        dA = 0.5 * (
            B.directional_derivative(lambda x, Y=Y: pullback_numeric(conn, x, Y, ref, h), q, X, h)
            - B.directional_derivative(lambda x, X=X: pullback_numeric(conn, x, X, ref, h), q, Y, h)
        )
        F = dA + 0.5 * SO3.bracket(pullback_numeric(conn, q, X, ref, h), pullback_numeric(conn, q, Y, ref, h))
        assert np.max(np.abs(F - F_of(X, Y)(q))) < 1e-7
