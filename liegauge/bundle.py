"""The principal bundle P = GL+(3) → Q = GL+(3)/SO(3) of the Riemann ellipsoid (seed §3.1, §4).

Points of P are matrices ξ (9-dimensional: the paper's "Euclidean coordinate system" of M_3(R));
tangent vectors at ξ are 3×3 matrices V (the velocity ξ̇).  Conventions, all the paper's:

* projection ``π(ξ) = ξ ξᵗ = q`` (the quadrupole tensor), base Q = symmetric positive definite q;
* chart ``ξ = Rᵗ A S`` (``Eq.(localchart)`` with the trivialisation ``τ(q) = Rᵗ A``), R ∈ SO(3),
  A = diag(a), S ∈ G = SO(3);
* right action of G: ``R_g(ξ) = ξ g⁻¹`` (seed §3.1), i.e. ``(q; S) ↦ (q; S g⁻¹)``;
* invariant vector fields (``Eq.(diffop)``): the right-invariant field ``R_X`` is the tangent to
  θ ↦ exp(−θX) ξ, i.e. the matrix ``−X ξ``; the left-invariant ``L_Y`` is ``ξ Y``;
* fundamental vector fields: ``Λ* = L_Λ`` on the fibre (seed §4), the tangent ``ξ Λ`` (ξ exp(θΛ));
  the vertical space at ξ is ``V_ξ = {ξ Z : Z antisymmetric} = ker π_*``;
* metric ``g_ξ(R_X, R_Y) = tr(X ξ ξᵗ Yᵗ)``; for tangent matrices V = −Xξ, W = −Yξ this is
  ``tr(V Wᵗ)``, the flat metric of M_3(R) (kinetic energy (m/2) tr(ξ̇ ξ̇ᵗ), SPEC §2);
* chart velocities (``Eq.(threeterms)``): ``V = Rᵗ(−Ω A + Ȧ + A Λ) S`` with Ω = hat(ω), Λ = hat(λ)
  (SPEC §1 hat map); inverting it is singular at a_i = a_j.

Choice of chart representative (the chart is 24-to-1, SPEC §3).  Without ``ref``: a sorted
descending, det R = det S = +1, and in rows 1 and 2 of R the entry of largest magnitude positive —
the representative of ``RiemannEllipsoid.from_cartesian``.  With ``ref = (R_ref, a_ref)``: the
representative nearest to it (axes in the order of a_ref, signs of the rows of R matching R_ref);
this is the smooth local section needed to differentiate chart-defined fields.  Connections whose Γ
is not permutation covariant (S-type, many custom Γ) depend on which axis is called 1: the chart
representative decides.

Degenerate shapes a_i = a_j (relative gap ≤ ``DEGENERATE_TOL``) raise ``ChartSingularError``.

Connection-dependent objects (for a ``liegauge.connections.Connection``): horizontal and vertical
parts, the connection form ω (so(3) vector: ``vertical part = (ω(V))*``), horizontal lifts E_i of the
base frame, the closed-form curvature, and numerical tools (directional derivatives and Lie brackets
of vector fields on M_3(R)) used to check the closed forms.  Two chart-free horizontal distributions —
the metric-orthogonal complement of the fibres and the symmetric part of the split M_3 = g ⊕ m — give
the independent derivations of the irrotational and falling-cat Christoffel symbols.
"""

from __future__ import annotations

import numpy as np

from ._model import PAIRS, positive_axes, vector3
from .groups import glp3 as GL3
from .groups import so3 as SO3
from ._chart import DEGENERATE_TOL, ChartSingularError, canonical_signs as _canonical_signs, check_gaps, svd_chart
from ._chart import diag as _diag

__all__ = [
    "DEGENERATE_TOL",
    "ChartSingularError",
    "projection",
    "chart",
    "compose_chart",
    "base_chart",
    "trivialisation",
    "right_action",
    "fundamental",
    "vertical_basis",
    "right_invariant",
    "left_invariant",
    "metric",
    "inner",
    "push_forward",
    "tangent",
    "chart_velocity",
    "base_tangent",
    "base_velocity",
    "horizontal_part",
    "vertical_part",
    "connection_form",
    "horizontal_lift_vector",
    "horizontal_lifts",
    "pullback",
    "curvature",
    "orthogonal_horizontal",
    "orthogonal_connection_form",
    "symmetric_horizontal",
    "symmetric_connection_form",
    "christoffel_matrix",
    "directional_derivative",
    "lie_bracket",
    "curvature_numeric",
]


def _check_connection(conn, name="conn"):
    """Raise ``ValueError`` unless ``conn`` is a connection (``liegauge.connections.Connection``: the
    objects this module reads, ``christoffel``, ``pullback``, ``curvature_form``).  Duck-typed, so that
    this module, which ``connections`` builds on, does not import it back."""
    if not all(callable(getattr(conn, m, None)) for m in ("christoffel", "pullback", "curvature_form")):
        raise ValueError(
            f"{name} must be a liegauge.connections.Connection (e.g. connections.irrotational(), "
            f"connections.custom(gamma_fn)); got {conn!r}"
        )
    return conn

def _mat(X, name):
    X = np.asarray(X, dtype=float)
    if X.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must be a (..., 3, 3) matrix; got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} contains NaN or inf")
    return X


def _check_gaps(a, name):
    check_gaps(a, name, what="the trivialisation τ(q) = Rᵗ A")


def _ref(ref):
    if ref is None:
        return None
    try:
        R_ref, a_ref = ref[0], ref[1]
    except (TypeError, IndexError):
        raise ValueError(f"ref must be a tuple (R_ref, a_ref[, S_ref]) from chart(); got {ref!r}") from None
    return np.asarray(R_ref, dtype=float), np.asarray(a_ref, dtype=float)


def _representative(Rt_cols, s, Vt, ref):
    """Pick the chart representative from an orthogonal decomposition ξ = U diag(s) Vt (s descending).

    ``Rt_cols`` = U (columns = rows of R).  Returns (R, a, S); S is None when Vt is None (base chart).
    """
    R = np.swapaxes(Rt_cols, -1, -2).copy()
    S = None if Vt is None else np.array(Vt, copy=True)
    a = np.array(s, copy=True)
    if ref is None:
        neg = np.linalg.det(R) < 0  # flip one row pair (R, S) together: ξ and q unchanged
        flip = np.where(neg[..., None], np.array([1.0, 1.0, -1.0]), 1.0)
        R = R * flip[..., :, None]
        if S is not None:
            S = S * flip[..., :, None]
        R, S2 = _canonical_signs(R, R if S is None else S)
        return R, a, (None if S is None else S2)
    R_ref, a_ref = ref
    # axes in the order of a_ref: position p gets the singular value of rank(a_ref[p])
    rank = np.argsort(np.argsort(-a_ref, axis=-1), axis=-1)
    rank = np.broadcast_to(rank, a.shape)
    a = np.take_along_axis(a, rank, axis=-1)
    R = np.take_along_axis(R, rank[..., :, None], axis=-2)
    if S is not None:
        S = np.take_along_axis(S, rank[..., :, None], axis=-2)
    overlap = np.sum(R * R_ref, axis=-1)  # row-wise <R_p, R_ref,p>
    sgn = np.where(overlap < 0, -1.0, 1.0)
    # keep det R = +1: if the row signs alone would give det −1, flip the least-aligned row back
    det = np.linalg.det(R * sgn[..., :, None])
    weakest = np.argmin(np.abs(overlap), axis=-1)
    fix = np.where((det < 0)[..., None] & (np.arange(3) == weakest[..., None]), -1.0, 1.0)
    sgn = sgn * fix
    R = R * sgn[..., :, None]
    if S is not None:
        S = S * sgn[..., :, None]
    return R, a, S


def projection(xi):
    """``π(ξ) = ξ ξᵗ`` (seed §3.1)."""
    xi = GL3.check(xi, "xi")
    return xi @ np.swapaxes(xi, -1, -2)


def chart(xi, ref=None):
    """Chart coordinates ``(R, a, S)`` with ``ξ = Rᵗ diag(a) S`` (module docstring for the choice).

    From the SVD ξ = U Σ Vᵗ: R = Uᵗ, a = Σ, S = Vᵗ, then the representative is chosen.  Raises
    ``ChartSingularError`` (a ValueError) where two axes coincide, ``ValueError`` if det ξ ≤ 0.
    """
    xi = GL3.check(xi, "xi")
    if ref is None:
        R, a, S, _ = svd_chart(xi, "xi")  # the model's canonical representative (liegauge._chart)
        return R, a, S
    U, s, Vt = np.linalg.svd(xi)
    _check_gaps(s, "xi")
    return _representative(U, s, Vt, _ref(ref))


def compose_chart(R, a, S):
    """``ξ = Rᵗ diag(a) S``."""
    a = positive_axes("a", a)
    return np.swapaxes(_mat(R, "R"), -1, -2) @ _diag(a) @ _mat(S, "S")


def _check_q(q, name="q"):
    q = _mat(q, name)
    asym = np.max(np.abs(q - np.swapaxes(q, -1, -2)))
    scale = np.max(np.abs(q))
    if asym > 1e-12 * max(scale, 1.0):
        raise ValueError(f"{name} must be symmetric (a point of Q); max |{name} - {name}ᵗ| = {asym:.3g}")
    w = np.linalg.eigvalsh(0.5 * (q + np.swapaxes(q, -1, -2)))
    if np.any(w <= 0):
        raise ValueError(f"{name} must be positive definite (q = ξ ξᵗ); its smallest eigenvalue is {np.min(w):.3g}")
    return 0.5 * (q + np.swapaxes(q, -1, -2))


def base_chart(q, ref=None):
    """``(R, a)`` with ``q = Rᵗ diag(a)² R`` from the eigendecomposition of q, with the same choice of
    representative as :func:`chart` (so ``base_chart(π(ξ)) == chart(ξ)[:2]``)."""
    q = _check_q(q)
    w, V = np.linalg.eigh(q)
    s = np.sqrt(w[..., ::-1])
    _check_gaps(s, "q")
    return _representative(V[..., :, ::-1], s, None, _ref(ref))[:2]


def trivialisation(q, ref=None):
    """The local section ``τ(q) = Rᵗ A`` (seed §3.1) with the representative of :func:`base_chart`."""
    R, a = base_chart(q, ref)
    return np.swapaxes(R, -1, -2) * a[..., None, :]


def right_action(xi, g):
    """``R_g(ξ) = ξ g⁻¹`` (seed §3.1); π ∘ R_g = π."""
    xi = GL3.check(xi, "xi")
    g = SO3.check(_mat(g, "g"), "g")
    return xi @ np.swapaxes(g, -1, -2)


def fundamental(xi, lam):
    """Fundamental vector field ``Λ*`` at ξ for Λ = hat(λ): the tangent ``ξ Λ`` (seed §4)."""
    return GL3.check(xi, "xi") @ SO3.hat(vector3("lam", lam))


def vertical_basis(xi):
    """Basis ``(e_1)*, (e_2)*, (e_3)*`` of the vertical space V_ξ = ker π_*, shape (..., 3, 3, 3)."""
    xi = GL3.check(xi, "xi")
    return np.einsum("...ij,ajk->...aik", xi, SO3.basis)


def right_invariant(xi, X):
    """Tangent at ξ of the right-invariant field ``R_X``: ``−X ξ`` (``Eq.(diffop)``)."""
    return -_mat(X, "X") @ GL3.check(xi, "xi")


def left_invariant(xi, Y):
    """Tangent at ξ of the left-invariant field ``L_Y``: ``ξ Y``."""
    return GL3.check(xi, "xi") @ _mat(Y, "Y")


def metric(xi, X, Y):
    """``g_ξ(R_X, R_Y) = tr(X ξ ξᵗ Yᵗ)`` for X, Y ∈ M_3(R) (seed §3.3)."""
    q = projection(xi)
    return np.einsum("...ij,...jk,...ik->...", _mat(X, "X"), q, _mat(Y, "Y"))


def inner(V, W):
    """The same metric on tangent matrices: ``g(V, W) = tr(V Wᵗ)`` (V = −Xξ, W = −Yξ)."""
    return np.sum(_mat(V, "V") * _mat(W, "W"), axis=(-2, -1))


def push_forward(xi, V):
    """``π_* V = V ξᵗ + ξ Vᵗ`` (a symmetric matrix: tangent to Q at ξ ξᵗ)."""
    xi = GL3.check(xi, "xi")
    V = _mat(V, "V")
    P = V @ np.swapaxes(xi, -1, -2)
    return P + np.swapaxes(P, -1, -2)


def tangent(R, a, S, omega, adot, lam):
    """``ξ̇ = Rᵗ(−Ω A + Ȧ + A Λ) S`` for chart velocities (ω, ȧ, λ) (``Eq.(threeterms)``·ξ)."""
    a = positive_axes("a", a)
    Om, La = SO3.hat(vector3("omega", omega)), SO3.hat(vector3("lam", lam))
    A, Ad = _diag(a), _diag(vector3("adot", adot))
    return np.swapaxes(_mat(R, "R"), -1, -2) @ (-Om @ A + Ad + A @ La) @ _mat(S, "S")


def _velocities(R, a, S, V):
    """Invert Eq.(threeterms): with M = R V Sᵗ = −ΩA + Ȧ + AΛ, ȧ_i = M_ii and for (i, j, k) cyclic
    M_ij = −a_j ω_k + a_i λ_k, M_ji = a_i ω_k − a_j λ_k (determinant a_j² − a_i²: singular at a_i = a_j)."""
    M = R @ V @ np.swapaxes(S, -1, -2)
    w = np.empty(M.shape[:-1])
    lam = np.empty_like(w)
    for i, j, k in PAIRS:
        ai, aj = a[..., i], a[..., j]
        Mij, Mji = M[..., i, j], M[..., j, i]
        d = ai * ai - aj * aj
        w[..., k] = (aj * Mij + ai * Mji) / d
        lam[..., k] = (ai * Mij + aj * Mji) / d
    return w, np.diagonal(M, axis1=-2, axis2=-1).copy(), lam


def chart_velocity(xi, V, ref=None):
    """Chart velocities ``(ω, ȧ, λ)`` of the tangent vector V at ξ (inverse of :func:`tangent`)."""
    R, a, S = chart(xi, ref)
    return _velocities(R, a, S, _mat(V, "V"))


def base_tangent(R, a, omega, adot):
    """Tangent to Q at q = Rᵗ A² R of the base motion (ω, ȧ): ``q̇ = Rᵗ([A², Ω] + 2 A Ȧ) R``."""
    a = positive_axes("a", a)
    Om = SO3.hat(vector3("omega", omega))
    A2 = _diag(a * a)
    R = _mat(R, "R")
    return np.swapaxes(R, -1, -2) @ (A2 @ Om - Om @ A2 + 2 * _diag(a * vector3("adot", adot))) @ R


def base_velocity(q, qdot, ref=None):
    """Chart velocities ``v = (ω, ȧ)`` (shape (..., 6)) of the base tangent q̇ at q.

    With N = R q̇ Rᵗ = [A², Ω] + 2AȦ: ȧ_i = N_ii/(2a_i) and ω_k = N_ij/(a_i² − a_j²), (i, j, k) cyclic.
    """
    R, a = base_chart(q, ref)
    N = R @ _mat(qdot, "qdot") @ np.swapaxes(R, -1, -2)
    w = np.empty(N.shape[:-1])
    for i, j, k in PAIRS:
        w[..., k] = N[..., i, j] / (a[..., i] ** 2 - a[..., j] ** 2)
    adot = np.diagonal(N, axis1=-2, axis2=-1) / (2 * a)
    return np.concatenate([w, adot], axis=-1)


# -- connection-dependent objects ---------------------------------------------------------------
def _vertical_from_chart(conn, R, a, S, V):
    w, adot, lam = _velocities(R, a, S, V)
    dl = lam - conn.christoffel(a) * w  # vertical velocity of the vortex frame
    return w, adot, dl


def connection_form(conn, xi, V, ref=None):
    """Connection form ω(V) ∈ g (seed §4.4) as an so(3) vector: ``Sᵗ(λ − Γ∘ω)``.

    The vertical part of V is the fundamental field of ``Ad_{S⁻¹} hat(λ − Γ∘ω) = Sᵗ hat(λ − Γ∘ω) S``.
    Properties (tested): ω(V) = 0 iff V horizontal; ω(Λ*) = Λ; ω((R_g)_* V) = Ad_g ω(V).
    """
    _check_connection(conn)
    R, a, S = chart(xi, ref)
    _, _, dl = _vertical_from_chart(conn, R, a, S, _mat(V, "V"))
    return np.einsum("...ji,...j->...i", S, dl)


def vertical_part(conn, xi, V, ref=None):
    """Vertical part of V at ξ: ``ξ hat(ω(V))`` = Rᵗ A hat(λ − Γ∘ω) S."""
    xi = GL3.check(xi, "xi")
    return xi @ SO3.hat(connection_form(conn, xi, V, ref))


def horizontal_part(conn, xi, V, ref=None):
    """Horizontal part ``hV`` of V at ξ: same (ω, ȧ), vortex velocity replaced by λ = Γ∘ω."""
    return _mat(V, "V") - vertical_part(conn, xi, V, ref)


def horizontal_lift_vector(conn, xi, v, ref=None):
    """Horizontal lift at ξ of the base vector with chart velocities v = (ω, ȧ) (shape (..., 6))."""
    _check_connection(conn)
    v = np.asarray(v, dtype=float)
    if v.shape[-1:] != (6,):
        raise ValueError(
            f"v must be base chart velocities (ω_1, ω_2, ω_3, ȧ_1, ȧ_2, ȧ_3), shape (..., 6); got {v.shape}"
        )
    R, a, S = chart(xi, ref)
    w = v[..., :3]
    return tangent(R, a, S, w, v[..., 3:], conn.christoffel(a) * w)


def horizontal_lifts(conn, xi, ref=None):
    """Horizontal lifts of the paper's base frame at ξ, shape (..., 6, 3, 3) (seed §4):

    ``E_k = (R_{e_k})_R + Γ_k (R_{e_k})_S`` — the matrix ``Rᵗ(e_k A − Γ_k A e_k) S`` — for k = 1, 2, 3,
    then ``∂/∂a_k`` — the matrix ``Rᵗ E_kk S`` (vibrations are horizontal for every connection here).
    """
    _check_connection(conn)
    R, a, S = chart(xi, ref)
    G = conn.christoffel(a)
    A = _diag(a)
    Rt = np.swapaxes(R, -1, -2)
    out = np.empty(a.shape[:-1] + (6, 3, 3))
    for k in range(3):
        e = SO3.basis[k]
        out[..., k, :, :] = Rt @ (e @ A - G[..., k, None, None] * (A @ e)) @ S
        Ekk = np.zeros((3, 3))
        Ekk[k, k] = 1.0
        out[..., 3 + k, :, :] = Rt @ Ekk @ S
    return out


def pullback(conn, q, qdot, ref=None):
    """``𝒜(q̇) = ω(τ_* q̇)`` at q (seed §4.5) from the closed form −Γ∘ω (so(3) vector)."""
    _check_connection(conn)
    v = base_velocity(q, qdot, ref)
    R, a = base_chart(q, ref)
    return conn.pullback(a, v[..., :3])


def curvature(conn, xi, V, W, ref=None):
    """Closed-form curvature ``Ω(V, W) = Ad_{S⁻¹} F(π_*V, π_*W)`` (so(3) vector) from the field tensors.

    Ω is horizontal and equivariant, so only the base parts (ω, ȧ) of V and W enter.
    """
    _check_connection(conn)
    R, a, S = chart(xi, ref)
    wV, aV, _ = _velocities(R, a, S, _mat(V, "V"))
    wW, aW, _ = _velocities(R, a, S, _mat(W, "W"))
    F = conn.curvature_form(a, np.concatenate([wV, aV], -1), np.concatenate([wW, aW], -1))
    return np.einsum("...ji,...j->...i", S, F)


# -- chart-free horizontal distributions (independent derivations) -----------------------------
def orthogonal_connection_form(xi, V):
    """ω(V) for the horizontal space V_ξ^⊥ (metric-orthogonal complement of the fibre, seed §4.2).

    The vertical part ξ hat(z) is the g-orthogonal projection of V on V_ξ: G z = b with the Gram
    matrix ``G_ab = tr(ξ e_a e_bᵗ ξᵗ)`` and ``b_a = tr(V (ξ e_a)ᵗ)``.  No chart is used.
    """
    B = vertical_basis(xi)
    V = _mat(V, "V")
    G = np.einsum("...aij,...bij->...ab", B, B)
    b = np.einsum("...ij,...aij->...a", V, B)
    return np.linalg.solve(G, b[..., None])[..., 0]


def orthogonal_horizontal(xi, V):
    """Horizontal part of V for the metric-orthogonal connection (chart-free)."""
    xi = GL3.check(xi, "xi")
    return _mat(V, "V") - xi @ SO3.hat(orthogonal_connection_form(xi, V))


def symmetric_connection_form(xi, V):
    """ω(V) for the invariant connection of M_3(R) = g ⊕ m (seed §4.3): the antisymmetric part of
    ξ⁻¹V, as an so(3) vector (V = ξ(Y_m + Y_g) with Y_m symmetric (horizontal), Y_g antisymmetric)."""
    xi = GL3.check(xi, "xi")
    return SO3.vee(np.linalg.solve(xi, _mat(V, "V")))


def symmetric_horizontal(xi, V):
    """Horizontal part ``ξ sym(ξ⁻¹V)`` of V for the invariant connection (chart-free)."""
    xi = GL3.check(xi, "xi")
    Y = np.linalg.solve(xi, _mat(V, "V"))
    return xi @ (0.5 * (Y + np.swapaxes(Y, -1, -2)))


def christoffel_matrix(horizontal, xi, ref=None):
    """Christoffel symbols ``Γ^a_i`` (returned as G[..., i, a]) of a horizontal distribution given by
    its projection ``horizontal(xi, V)``, read off in the chart at ξ (seed §4: E_i = R_{e_i} + Γ^a_i R_{f_a}).

    The rotational base vector R_{e_i} (chart velocity ω = −δ_i) is projected; its horizontal part
    has the same base velocity and vortex velocity λ = Γ^a_i ω_i e_a, so Γ^a_i = −λ_a.  Also returns
    the largest change of base velocity |Δ(ω, ȧ)| (zero for a genuine horizontal projection).
    """
    R, a, S = chart(xi, ref)
    xi = np.swapaxes(R, -1, -2) @ _diag(a) @ S
    G = np.empty(a.shape[:-1] + (3, 3))
    dev = 0.0
    for i in range(3):
        w = np.zeros(a.shape)
        w[..., i] = -1.0
        V = tangent(R, a, S, w, np.zeros(a.shape), np.zeros(a.shape))
        w2, ad2, lam2 = _velocities(R, a, S, horizontal(xi, V))
        dev = max(dev, float(np.max(np.abs(w2 - w))), float(np.max(np.abs(ad2))))
        G[..., i, :] = -lam2
    return G, dev


# -- numerical differential geometry on M_3(R) ------------------------------------------------
def directional_derivative(f, xi, V, h=2e-4):
    """``d/dt f(ξ + tV)`` at t = 0 by central differences with one Richardson extrapolation.

    The step is relative, ``t = h ‖ξ‖/‖V‖``.  Truncation is O(h⁴) with the constant set by the scale
    on which f varies — for chart-defined fields the smallest axis gap δ = min|a_i − a_j|, so
    ~ (h‖ξ‖/δ)⁴ ≈ 1e-11 at δ ≈ 0.3 — and round-off is ≈ 1e-16/h ≈ 1e-12 relative to f.  Measured in
    tests/liegauge/test_gauge_curvature.py: ≲ 1e-11 against exact brackets of invariant fields, ≲ 1e-11 for
    the commutators of the horizontal frame and ≲ 2e-10 for the curvature of every connection at
    a = (1.3, 1.0, 0.7) (chart-defined horizontal spaces vary on the gap scale).
    """
    xi = np.asarray(xi, dtype=float)
    V = np.asarray(V, dtype=float)
    nv = np.linalg.norm(V)
    if nv == 0:
        return np.zeros_like(np.asarray(f(xi), dtype=float))
    t = h * np.linalg.norm(xi) / nv

    def d(s):
        return (np.asarray(f(xi + s * V), dtype=float) - np.asarray(f(xi - s * V), dtype=float)) / (2 * s)

    return (4 * d(t / 2) - d(t)) / 3


def lie_bracket(X, Y, xi, h=2e-4):
    """Lie bracket of vector fields on M_3(R) at ξ: ``[X, Y] = DY·X − DX·Y``.

    X, Y are callables ξ ↦ 3×3 tangent matrices.  Convention ``[X, Y] f = X(Y f) − Y(X f)``, for which
    ``[R_X, R_Y] = R_{[X, Y]}`` (seed §2.2).  Accuracy that of :func:`directional_derivative`.
    """
    xi = np.asarray(xi, dtype=float)
    return directional_derivative(Y, xi, X(xi), h) - directional_derivative(X, xi, Y(xi), h)


def curvature_numeric(conn, xi, V, W, h=2e-4):
    """Curvature ``Ω(V, W) = −½ ω([hX̃, hỸ])`` (KN convention) from a numerical Lie bracket.

    V and W are extended to the right-invariant fields X̃(ξ') = V ξ⁻¹ ξ' and Ỹ(ξ') = W ξ⁻¹ ξ' (so
    X̃(ξ) = V), projected horizontally with ``conn`` at every point (chart tracked continuously from
    ξ), bracketed by :func:`lie_bracket`, and fed to the connection form.  Uses neither the field
    tensors nor the paper's commutators.
    """
    _check_connection(conn)
    xi = GL3.check(xi, "xi")
    ref = chart(xi)
    xinv = np.linalg.inv(xi)
    X = lambda x: horizontal_part(conn, x, _mat(V, "V") @ xinv @ x, ref)
    Y = lambda x: horizontal_part(conn, x, _mat(W, "W") @ xinv @ x, ref)
    return -0.5 * connection_form(conn, xi, lie_bracket(X, Y, xi, h), ref)
