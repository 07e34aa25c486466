"""Connections on the Riemann ellipsoid bundle P = GL+(3) → Q with structure group G = SO(3) (seed §4).

A connection of the paper is given by *diagonal Christoffel symbols* Γ_k(a): the horizontal lift of
a base motion (R(t), a(t)) has the vortex velocity (seed §4, ``Γ^a_i(q) = δ^a_i λ_i/ω_i``)

    λ_k = Γ_k(a) ω_k        (Ω = Ṙ Rᵗ = hat(ω), Λ = Ṡ Sᵗ = hat(λ), SPEC §1 hat map).

Built-ins (seed §4 and §5; (i, j, k) cyclic, ``PAIRS``):

* ``rigid()``          Γ = 0 (λ = 0);
* ``irrotational()``   Γ_k = 2 a_i a_j/(a_i² + a_j²) — the Riemannian connection (horizontal =
  metric-orthogonal to the fibres), equivalent to zero Kelvin circulation C = 0;
* ``falling_cat()``    Γ_k = (a_i² + a_j²)/(2 a_i a_j) — the invariant connection of the split
  M_3(R) = g ⊕ m, equivalent to zero angular momentum L = 0;
* ``s_type(f)``        Γ_1 = −f a_2 a_3/(a_2² + a_3²), Γ_2 = Γ_3 = 0, f ∈ [−2, 0]
  (f = 0 rigid, f = −2 irrotational on axis 1; seed §5);
* ``custom(gamma_fn)`` any smooth user Γ(a).

Field tensors (``Eq.(fieldtensors)``), checked against Lie brackets of horizontal vector fields on
GL+(3) and against small-loop holonomy (tests/liegauge/test_gauge_curvature.py, test_gauge_holonomy.py):

    T_ij = ½ ∂Γ_j/∂a_i,       R_k = ½ (Γ_k − Γ_i Γ_j).

Curvature convention (Kobayashi–Nomizu, as the paper): ``dω(X, Y) = ½{X ω(Y) − Y ω(X) − ω([X, Y])}``
and Ω(X, Y) = dω(hX, hY), so ``Ω(X, Y) = −½ ω([X, Y])`` for horizontal X, Y.  In the base frame
(R_{e_1}, R_{e_2}, R_{e_3}, ∂/∂a_1, ∂/∂a_2, ∂/∂a_3) of seed §4 the pulled-back curvature F = τ*Ω is

    F(∂/∂a_i, ∂/∂a_j) = 0,   F(∂/∂a_i, R_{e_j}) = T_ij e_j,   F(R_{e_i}, R_{e_j}) = ε_ijk R_k e_k.

The "physics" curvature −ω([hX, hY]) is twice this; a small loop of (oriented) area ε² spanned by
X then Y has holonomy ``exp(−2 ε² F(X, Y))`` to leading order (see ``liegauge.holonomy``).

Base tangent vectors are given by their chart velocities ``v = (ω_1, ω_2, ω_3, ȧ_1, ȧ_2, ȧ_3)``;
the components in the paper's frame are ``(−ω, ȧ)`` because the base tangent is
``T = Σ(−ω_i R_{e_i} + ȧ_i ∂/∂a_i)`` (seed §4; ``R_{e_i}`` is the tangent −e_i R, ``Eq.(diffop)``).
"""

from __future__ import annotations

import numpy as np

from . import bundle
from ._model import PAIRS, positive_axes, vector3

__all__ = [
    "Connection",
    "rigid",
    "irrotational",
    "falling_cat",
    "s_type",
    "custom",
    "frame_components",
    "check_connection",
    "BASE_FRAME",
]

#: names of the base frame used by :meth:`Connection.curvature` (seed §4: e_i = R_{e_i}, e_{i+3} = ∂/∂a_i)
BASE_FRAME = ("R_e1", "R_e2", "R_e3", "d/da1", "d/da2", "d/da3")

#: a generic shape (distinct axes) where user-supplied Γ are probed when a connection is built
PROBE_AXES = np.array([1.3, 1.0, 0.7])

#: 4th-order central differences for user Γ: step relative to |a_i|.  Truncation ~ (h⁴/30)|Γ⁽⁵⁾|
#: ≈ 5e-13, round-off ~ 1.5 ε |Γ|/h ≈ 1.7e-13, so |error| ≲ 1e-12 (Γ of unit size on the scale of a).
FD_REL_STEP = 2e-3
#: complex step: exact to round-off for any step below ~1e-8 (no subtractive cancellation)
CS_REL_STEP = 1e-30


class Connection:
    """A connection on P = GL+(3) → Q given by diagonal Christoffel symbols Γ_k(a) (seed §4).

    Everything is vectorised over leading batch axes of ``a``: ``a`` is ``(..., 3)``.
    """

    def __init__(self, name, gamma, jacobian, derivative, description, params=None):
        self.name = name
        self._gamma = gamma
        self._jacobian = jacobian
        #: how ∂Γ/∂a is computed: "analytic", "complex-step" or "central-4"
        self.derivative = derivative
        self.description = description
        self.params = dict(params or {})

    def __repr__(self):
        p = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"Connection({self.name}{', ' if p else ''}{p})"

    # -- Christoffel symbols and field tensors --------------------------------------------
    def christoffel(self, a):
        """Diagonal Christoffel symbols ``Γ_k(a)``, shape (..., 3): λ_k = Γ_k ω_k (seed §4)."""
        a = positive_axes("a", a)
        return self._gamma(a)

    def christoffel_jacobian(self, a):
        """``J[..., i, j] = ∂Γ_j/∂a_i``, shape (..., 3, 3) (analytic for the built-ins)."""
        a = positive_axes("a", a)
        return self._jacobian(a)

    def field_tensors(self, a):
        """``(T, R)`` with ``T[..., i, j] = T_ij = ½ ∂Γ_j/∂a_i`` and ``R[..., k] = R_k = ½(Γ_k − Γ_iΓ_j)``.

        ``Eq.(fieldtensors)``.  Both closed forms are confirmed by the independent computations
        (Lie brackets on GL+(3), small-loop holonomy): see docs/gauge.md, "Notes on the paper".
        """
        a = positive_axes("a", a)
        G = self._gamma(a)
        T = 0.5 * self._jacobian(a)
        R = np.empty_like(G)
        for i, j, k in PAIRS:
            R[..., k] = 0.5 * (G[..., k] - G[..., i] * G[..., j])
        return T, R

    # -- the connection on the base ---------------------------------------------------------
    def lam(self, a, omega):
        """Vortex velocity of the horizontal lift, ``λ_k = Γ_k(a) ω_k``."""
        return self.christoffel(a) * vector3("omega", omega)

    def pullback(self, a, omega, adot=None):
        """Pulled-back connection form 𝒜 = τ*ω (seed §4.5) on a base vector with chart velocities
        (ω, ȧ), as an so(3) vector: ``𝒜 = −Γ∘ω`` (ȧ does not enter: 𝒜(∂/∂a_k) = 0).

        Hence ``𝒜(R_{e_k}) = Γ_k e_k`` (R_{e_k} has ω = −δ_k) and ``𝒜(q̇) = −λ``: the horizontal lift
        solves ``Ṡ = −hat(𝒜(q̇)) S``.
        """
        if adot is not None:
            vector3("adot", adot)
        return -self.lam(a, omega)

    def curvature(self, a):
        """Pulled-back curvature ``F = τ*Ω`` in the base frame (R_{e_1..3}, ∂/∂a_{1..3}).

        ``F[..., α, β, :]`` is the so(3) vector of ``F(e_α, e_β)``, shape (..., 6, 6, 3); KN
        convention (module docstring).  On the bundle, ``Ω(E_α, E_β) = Ad_{S⁻¹} F(e_α, e_β)``.
        """
        T, R = self.field_tensors(a)
        F = np.zeros(T.shape[:-2] + (6, 6, 3))
        for i in range(3):
            for j in range(3):
                # F(∂/∂a_i, R_{e_j}) = T_ij e_j
                F[..., 3 + i, j, j] = T[..., i, j]
                F[..., j, 3 + i, j] = -T[..., i, j]
        for i, j, k in PAIRS:
            F[..., i, j, k] = R[..., k]  # F(R_{e_i}, R_{e_j}) = ε_ijk R_k e_k
            F[..., j, i, k] = -R[..., k]
        return F

    def curvature_form(self, a, X, Y):
        """``F(X, Y)`` (so(3) vector) for base vectors X, Y given by chart velocities (..., 6) = (ω, ȧ)."""
        X = np.asarray(X, dtype=float)
        Y = np.asarray(Y, dtype=float)
        if X.shape[-1:] != (6,) or Y.shape[-1:] != (6,):
            raise ValueError(
                f"X and Y must be base tangent vectors (ω_1, ω_2, ω_3, ȧ_1, ȧ_2, ȧ_3) of shape (..., 6); "
                f"got shapes {X.shape} and {Y.shape}"
            )
        F = self.curvature(a)
        return np.einsum("...a,...b,...abm->...m", frame_components(X), frame_components(Y), F)

    # -- the connection on the bundle (delegates to liegauge.bundle) ------------------------
    def horizontal(self, xi, V, ref=None):
        """Horizontal part ``hV`` of the tangent vector V (a 3×3 matrix) at ξ."""
        return bundle.horizontal_part(self, xi, V, ref=ref)

    def vertical(self, xi, V, ref=None):
        """Vertical part ``V − hV`` of the tangent vector V at ξ."""
        return bundle.vertical_part(self, xi, V, ref=ref)

    def connection_form(self, xi, V, ref=None):
        """Connection 1-form ω(V) ∈ g as an so(3) vector (seed §4.4): ``vertical_part = (ω(V))*``."""
        return bundle.connection_form(self, xi, V, ref=ref)

    def horizontal_lifts(self, xi, ref=None):
        """Horizontal lifts (E_1, E_2, E_3, ∂/∂a_1, ∂/∂a_2, ∂/∂a_3) of the base frame at ξ, (..., 6, 3, 3)."""
        return bundle.horizontal_lifts(self, xi, ref=ref)


def frame_components(v):
    """Components in the paper's base frame (R_{e_1..3}, ∂/∂a_{1..3}) of chart velocities v = (ω, ȧ):
    ``(−ω, ȧ)`` (seed §4: T = Σ(−ω_i R_{e_i} + ȧ_i ∂/∂a_i))."""
    v = np.asarray(v, dtype=float)
    return np.concatenate([-v[..., :3], v[..., 3:]], axis=-1)


# -- built-in connections -------------------------------------------------------------------
def _pair(g, gx, gy):
    """Γ_k = g(a_i, a_j) for (i, j, k) cyclic, with analytic partials gx = ∂g/∂x, gy = ∂g/∂y."""

    def gamma(a):
        G = np.empty(a.shape)
        for i, j, k in PAIRS:
            G[..., k] = g(a[..., i], a[..., j])
        return G

    def jac(a):
        J = np.zeros(a.shape + (3,))
        for i, j, k in PAIRS:
            J[..., i, k] = gx(a[..., i], a[..., j])
            J[..., j, k] = gy(a[..., i], a[..., j])
        return J

    return gamma, jac


def _irr(x, y):
    return 2 * x * y / (x * x + y * y)


def _irr_x(x, y):
    return 2 * y * (y * y - x * x) / (x * x + y * y) ** 2


def _cat(x, y):
    return (x * x + y * y) / (2 * x * y)


def _cat_x(x, y):
    return (x * x - y * y) / (2 * x * x * y)


def rigid():
    """Rigid rotation, Γ = 0: the vortex frame does not move (λ = 0)."""
    return Connection(
        "rigid",
        lambda a: np.zeros(a.shape),
        lambda a: np.zeros(a.shape + (3,)),
        "analytic",
        "rigid rotation: Γ_k = 0 (λ = 0)",
    )


def irrotational():
    """Riemannian (irrotational) connection Γ_k = 2 a_i a_j/(a_i² + a_j²) ⇔ C = 0 (seed §4.2).

    The horizontal space is the metric-orthogonal complement of the fibre; Γ_k ≤ 1.
    """
    g, j = _pair(_irr, _irr_x, lambda x, y: _irr_x(y, x))
    return Connection("irrotational", g, j, "analytic", "irrotational flow (Riemannian connection): C = 0")


def falling_cat():
    """Invariant ("falling cat") connection Γ_k = (a_i² + a_j²)/(2 a_i a_j) ⇔ L = 0 (seed §4.3).

    The horizontal space is {ξ Y : Y symmetric} from the split M_3(R) = g ⊕ m; Γ_k ≥ 1.
    """
    g, j = _pair(_cat, _cat_x, lambda x, y: _cat_x(y, x))
    return Connection("falling_cat", g, j, "analytic", "falling cat (invariant connection): L = 0")


def s_type(f, axis=1):
    """S-type Riemann ellipsoids (seed §5): Γ_axis = −f a_j a_k/(a_j² + a_k²), the other two Γ = 0.

    ``f ∈ [−2, 0]``: f = 0 is rigid rotation, f = −2 irrotational flow about ``axis`` (1-based, as
    in the paper, default 1).  Not permutation covariant: the axis label is part of the connection.
    """
    try:
        fv = float(f)
    except (TypeError, ValueError):
        raise ValueError(f"f must be a number in [-2, 0]; got {f!r}") from None
    if not np.isfinite(fv) or fv < -2.0 or fv > 0.0:
        raise ValueError(
            f"f must lie in [-2, 0] for S-type ellipsoids (f = 0 rigid rotation, f = -2 irrotational "
            f"flow; seed §5); got f = {f!r}"
        )
    if axis not in (1, 2, 3):
        raise ValueError(f"axis must be 1, 2 or 3 (the paper's 1-based axis labels); got {axis!r}")
    k = axis - 1
    i, j, _ = PAIRS[k]
    c = -0.5 * fv  # Γ_axis = c · (irrotational Γ_axis)

    def gamma(a):
        G = np.zeros(a.shape)
        G[..., k] = c * _irr(a[..., i], a[..., j])
        return G

    def jac(a):
        J = np.zeros(a.shape + (3,))
        J[..., i, k] = c * _irr_x(a[..., i], a[..., j])
        J[..., j, k] = c * _irr_x(a[..., j], a[..., i])
        return J

    return Connection(
        "s_type",
        gamma,
        jac,
        "analytic",
        f"S-type: Γ_{axis} = -f a_i a_j/(a_i²+a_j²), f = {fv:g}",
        params={"f": fv, "axis": axis},
    )


def _call_user(gamma_fn, a, what="gamma_fn"):
    try:
        out = gamma_fn(a)
    except Exception as exc:  # noqa: BLE001 - re-raised with context
        raise ValueError(f"{what}(a) raised {type(exc).__name__}: {exc} (at a = {np.asarray(a).tolist()})") from exc
    try:
        out = np.asarray(out)
    except Exception:  # noqa: BLE001
        raise ValueError(f"{what}(a) must return an array of shape (..., 3); it returned {out!r}") from None
    a = np.asarray(a)
    if out.shape != a.shape:
        raise ValueError(
            f"{what}(a) must return the Christoffel symbols Γ(a) with the shape of a, {a.shape} (one Γ_k "
            f"per axis, batch axes kept); it returned shape {out.shape}: {out.tolist()!r} "
            f"for a = {a.tolist()}"
        )
    if not np.issubdtype(out.dtype, np.number):
        raise ValueError(f"{what}(a) must return numbers; it returned dtype {out.dtype}: {out.tolist()!r}")
    if not np.all(np.isfinite(out)):
        bad = np.argwhere(~np.isfinite(out))[0]
        raise ValueError(
            f"{what}(a) returned non-finite Christoffel symbols {out.tolist()!r} (first at index "
            f"{tuple(int(b) for b in bad)}) for a = {a.tolist()}; Γ(a) must be finite for all a_i > 0"
        )
    return out


def _central_jacobian(gamma, a):
    """∂Γ_j/∂a_i by 4th-order central differences (accuracy: see ``FD_REL_STEP``)."""
    J = np.empty(a.shape + (3,))
    for i in range(3):
        h = FD_REL_STEP * a[..., i]
        e = np.zeros(3)
        e[i] = 1.0
        hh = h[..., None] * e
        d = (-gamma(a + 2 * hh) + 8 * gamma(a + hh) - 8 * gamma(a - hh) + gamma(a - 2 * hh)) / 12.0
        J[..., i, :] = d / h[..., None]
    return J


def _complex_jacobian(gamma_fn, a):
    """∂Γ_j/∂a_i = Im Γ(a + i h e_i)/h (complex step: exact to round-off for analytic Γ)."""
    J = np.empty(a.shape + (3,))
    for i in range(3):
        h = CS_REL_STEP * a[..., i]
        z = a.astype(complex)
        z[..., i] += 1j * h
        out = np.asarray(gamma_fn(z))
        if out.shape != a.shape or not np.iscomplexobj(out) or not np.all(np.isfinite(out)):
            raise TypeError("gamma_fn does not propagate complex arguments")
        J[..., i, :] = out.imag / h[..., None]
    return J


def _pointwise(fn):
    """Evaluate a single-point function a (3,) -> Γ (3,) over leading batch axes."""

    def g(a):
        a = np.asarray(a)
        if a.ndim == 1:
            return fn(a)
        outs = [np.asarray(fn(x)) for x in a.reshape(-1, 3)]
        return np.stack(outs).reshape(a.shape[:-1] + outs[0].shape)

    return g


def custom(gamma_fn, jacobian=None, derivative="auto", name="custom", vectorized=True):
    """A user connection from ``gamma_fn(a) -> Γ`` (shape (..., 3) for a of shape (..., 3)).

    ``vectorized=False`` declares a ``gamma_fn`` that only takes a single shape a (3,): it is then
    called once per point of a batch.

    ``gamma_fn`` must be smooth and finite for a_i > 0; its output is checked on every call (shape,
    numbers, finiteness: a ``ValueError`` names what was returned).  Derivatives ∂Γ_j/∂a_i (for the
    field tensors) come from

    * ``jacobian(a) -> J[..., i, j] = ∂Γ_j/∂a_i`` if given ("analytic");
    * ``derivative="complex-step"``: Im Γ(a + i h e_i)/h, exact to round-off (~1e-16 relative) for
      Γ written with analytic numpy functions (no abs, max, real casts);
    * ``derivative="central"``: 4th-order central differences, |error| ≲ 1e-12 for Γ of unit
      size varying on the scale of a (see ``FD_REL_STEP``);
    * ``derivative="auto"`` (default): complex step if ``gamma_fn`` accepts complex input and its
      result agrees with central differences to 1e-7 at the probe shape ``PROBE_AXES``; else central.

    The connection is probed once at ``PROBE_AXES`` = (1.3, 1.0, 0.7) when built, so a wrong shape or
    a NaN is reported at construction.
    """
    if not callable(gamma_fn):
        raise ValueError(f"gamma_fn must be a callable a -> Γ(a) of shape (..., 3); got {gamma_fn!r}")
    if derivative not in ("auto", "complex-step", "central"):
        raise ValueError(f"derivative must be 'auto', 'complex-step' or 'central'; got {derivative!r}")
    if not vectorized:
        gamma_fn = _pointwise(gamma_fn)

    def gamma(a):
        return np.asarray(_call_user(gamma_fn, a), dtype=float)

    gamma(PROBE_AXES)  # fail early, with the message of _call_user
    if vectorized:
        # a gamma_fn written for one shape can pass the (3,) probe yet misread a batch (e.g. a batch of
        # 3 shapes looks like a 3×3 matrix): compare a (2, 3) batch with pointwise calls
        batch = np.stack([PROBE_AXES, PROBE_AXES[::-1] * 1.1])
        try:
            gb = gamma(batch)
            ok = gb.shape == (2, 3) and np.allclose(gb, np.stack([gamma(b) for b in batch]), rtol=1e-12, atol=1e-14)
        except (ValueError, TypeError, IndexError) as exc:
            raise ValueError(
                f"gamma_fn failed on a batch of shapes (a of shape (2, 3)): {exc}. If it only takes a single "
                "shape a (3,), pass vectorized=False"
            ) from exc
        if not ok:
            raise ValueError(
                "gamma_fn(a) for a batch a of shape (2, 3) does not equal its values row by row: it is not "
                "vectorised over leading axes. Write it with a[..., i] indexing, or pass vectorized=False"
            )
    if jacobian is not None:
        if not callable(jacobian):
            raise ValueError(f"jacobian must be a callable a -> ∂Γ_j/∂a_i of shape (..., 3, 3); got {jacobian!r}")

        def jac(a):
            J = np.asarray(jacobian(a), dtype=float)
            if J.shape != a.shape + (3,) or not np.all(np.isfinite(J)):
                raise ValueError(
                    f"jacobian(a) must return finite J[..., i, j] = ∂Γ_j/∂a_i of shape {a.shape + (3,)}; "
                    f"it returned shape {J.shape}: {J.tolist()!r}"
                )
            return J

        jac(PROBE_AXES)
        how = "analytic"
    else:
        use_cs = False
        if derivative in ("auto", "complex-step"):
            try:
                Jc = _complex_jacobian(gamma_fn, PROBE_AXES)
                Jf = _central_jacobian(gamma, PROBE_AXES)
                use_cs = derivative == "complex-step" or bool(np.all(np.abs(Jc - Jf) <= 1e-7 * (1 + np.abs(Jf))))
            except Exception as exc:  # noqa: BLE001
                if derivative == "complex-step":
                    raise ValueError(
                        f"derivative='complex-step' needs gamma_fn to accept complex a and return complex "
                        f"Γ (analytic numpy functions only); it failed: {exc}"
                    ) from exc
        if use_cs:

            def jac(a):
                return _complex_jacobian(gamma_fn, a)

            how = "complex-step"
        else:

            def jac(a):
                return _central_jacobian(gamma, a)

            how = "central-4"
    return Connection(
        name, gamma, jac, how, f"user-supplied Γ(a) ({how} derivatives)", params={"vectorized": vectorized}
    )


def check_connection(conn, name="conn"):
    """Raise ``ValueError`` unless ``conn`` is a :class:`Connection`."""
    if not isinstance(conn, Connection):
        raise ValueError(
            f"{name} must be a liegauge.connections.Connection (e.g. connections.irrotational(), "
            f"connections.custom(gamma_fn)); got {conn!r}"
        )
    return conn
