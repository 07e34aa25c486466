"""The rotation group SO(3) in the paper's convention.

Convention (seed §2.2, SPEC §1): the basis of so(3) is ``(e_i)_{jk} = eps_{ijk}``, so::

    hat(w) = [[0, w3, -w2], [-w3, 0, w1], [w2, -w1, 0]],   hat(w) @ x = x × w = -(w × x)
    vee(W) = (W[1,2], W[2,0], W[0,1])
    exp(θ e_3) = [[cos θ, sin θ, 0], [-sin θ, cos θ, 0], [0, 0, 1]]

This is the TRANSPOSE of the robotics convention (Sophus, manif, scipy's ``Rotation``):
``hat_paper(w) = hat_robotics(w).T``.  The group law is ordinary matrix multiplication, so the
rotation matrices themselves are the same objects; only the parametrisation of the algebra
differs: ``exp_paper(w) = exp_robotics(-w) = exp_robotics(w).T``.

Consequences used throughout (each is tested in ``tests/liegauge/test_groups.py``):

* bracket: ``[hat a, hat b] = hat(-a × b)``, i.e. ``[e_i, e_j] = -eps_ijk e_k`` (seed §4.3);
* ``ad_a b = -a × b``;
* ``hat(Ad_R w) = R hat(w) Rᵗ`` with ``Ad_R w = R w`` (seed §2.2);
* ``d/dt exp(u(t)) = hat(dexp_u u̇) exp(u)`` (right trivialisation, as RKMK uses it).

Every verb takes leading batch axes: vectors are ``(..., 3)``, matrices ``(..., 3, 3)``.
The closed forms switch to Taylor series near θ = 0 (accurate to round-off, not a zeroth-order
cut-off); ``log`` switches to the symmetric part of R near θ = π.
"""

from __future__ import annotations

import numpy as np

from .. import kernels as _kern

name = "SO(3)"
dim = 3  #: dimension of the Lie algebra
matrix_shape = (3, 3)

_EPS = np.zeros((3, 3, 3))
for _i, _j, _k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
    _EPS[_i, _j, _k] = 1.0
    _EPS[_i, _k, _j] = -1.0
#: Levi-Civita symbol; the basis matrices are ``basis[i] = EPS[i]`` = e_i with (e_i)_jk = eps_ijk.
EPS = _EPS
basis = _EPS.copy()


def _vec(w, name="w"):
    w = np.asarray(w, dtype=float)
    if w.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3); got shape {w.shape}")
    return w


def _mat(W, name="R"):
    W = np.asarray(W, dtype=float)
    if W.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3); got shape {W.shape}")
    return W


def hat(w):
    """so(3) vector -> antisymmetric matrix, ``hat(w) = Σ w_i e_i``, ``(e_i)_jk = eps_ijk``."""
    w = _vec(w)
    W = np.zeros(w.shape + (3,))
    W[..., 0, 1] = w[..., 2]
    W[..., 0, 2] = -w[..., 1]
    W[..., 1, 0] = -w[..., 2]
    W[..., 1, 2] = w[..., 0]
    W[..., 2, 0] = w[..., 1]
    W[..., 2, 1] = -w[..., 0]
    return W


def vee(W):
    """Inverse of :func:`hat` on antisymmetric matrices: ``(W[1,2], W[2,0], W[0,1])``.

    Only the antisymmetric part is read (``vee(W) = vee((W - Wᵗ)/2)``), so a slightly
    non-antisymmetric input is projected rather than misread.
    """
    W = _mat(W, "W")
    return 0.5 * np.stack(
        [W[..., 1, 2] - W[..., 2, 1], W[..., 2, 0] - W[..., 0, 2], W[..., 0, 1] - W[..., 1, 0]], axis=-1
    )


def cross(a, b):
    return np.cross(a, b)


def bracket(a, b):
    """Lie bracket in vector form: ``hat(bracket(a, b)) = [hat a, hat b]``; equals ``-a × b``."""
    return -np.cross(_vec(a, "a"), _vec(b, "b"))


def ad(a):
    """Matrix of ``ad_a``: ``ad(a) @ b = bracket(a, b) = -a × b``.  Note ``ad(a) = hat(a)``."""
    return hat(a)


def _theta2(w):
    return np.sum(w * w, axis=-1)


def _series_coeffs(t2):
    """Return (sin θ/θ, (1-cos θ)/θ², (θ - sin θ)/θ³) for θ² = t2, accurate for all θ."""
    t2 = np.asarray(t2, dtype=float)
    small = t2 < 1e-4  # |θ| < 1e-2: series to θ^8 has relative error < 1e-18
    th = np.sqrt(np.where(small, 1.0, t2))
    s = np.where(small, 1.0, np.sin(th))
    c = np.where(small, 1.0, np.cos(th))
    A = np.where(small, 1 - t2 / 6 * (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72))), s / th)
    B = np.where(small, 0.5 * (1 - t2 / 12 * (1 - t2 / 30 * (1 - t2 / 56 * (1 - t2 / 90)))), (1 - c) / (th * th))
    C = np.where(
        small,
        (1.0 / 6) * (1 - t2 / 20 * (1 - t2 / 42 * (1 - t2 / 72 * (1 - t2 / 110)))),
        (th - s) / (th * th * th),
    )
    return A, B, C


def exp(w):
    """Exponential map, Rodrigues' formula ``exp(W) = I + (sin θ/θ) W + ((1-cos θ)/θ²) W²``.

    With the paper's hat map ``exp(θ e_3) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]`` (seed §2.2).
    """
    return _kern.so3_exp(_vec(w))  # the compiled Rodrigues kernel (liegauge.kernels._rodrigues)


#: ‖RᵗR − I‖_F above which ``log`` refuses its argument: far above round-off and the drift of a
#: frame carried by a Lie-group method or a heyoka reference (≲ 1e-12), and a frame continued from a
#: classical method at a sensible step (RK4 at h = 0.01: ~1e-9); far below the defect of anything
#: that is not near a rotation (2I: 5.2; a reflection has det −1).  For a defect d the returned
#: angle is off by O(d).  Error measures on frames that are not rotations pass ``tol=None``.
LOG_TOL = 1e-4


def log(R, tol=LOG_TOL, name="R"):
    """Principal logarithm, θ ∈ [0, π]: ``exp(log(R)) = R``.

    ``R`` must be a rotation: ``ValueError`` (naming ``name``, the defect ‖RᵗR − I‖_F, det R and
    ``tol``) if ‖RᵗR − I‖_F > ``tol`` (``LOG_TOL``) or det R ≤ 0 — the formulas below read an
    angle out of any matrix, so a non-rotation would silently get an answer.  A matrix holding
    NaN or inf (e.g. a failed run's saved state) gives NaN, as every other verb does.
    ``tol=None`` skips the check, on purpose: for error measures on frames that are not rotations
    (the frames of the classical methods, which leave SO(3) by their truncation error,
    ``validation.reference.compare``), where the formula's angle is the wanted diagnostic.

    θ is computed with ``atan2(|vee(R - Rᵗ)|/2, (tr R - 1)/2)`` (well conditioned everywhere);
    near θ = π the axis is read from the symmetric part ``(R + Rᵗ)/2 = cos θ I + (1 - cos θ) n nᵗ``
    and its sign from the antisymmetric part, because ``sin θ → 0`` there.
    """
    R = _mat(R, name)
    if tol is not None:
        _check_rotation_for_log(R, tol, name)
    return _log(R)


def _check_rotation_for_log(R, tol, name):
    finite = np.all(np.isfinite(R), axis=(-2, -1))
    with np.errstate(invalid="ignore"):
        d = orthogonality_defect(R)
        det = np.linalg.det(np.where(finite[..., None, None], R, _I3))
    bad = finite & ~((d <= tol) & (det > 0))
    if np.any(bad):
        i = np.unravel_index(int(np.argmax(bad)), bad.shape) if bad.ndim else ()
        raise ValueError(
            f"log: {name}{[int(x) for x in i] if i else ''} is not a rotation: ‖{name}ᵗ{name} − I‖_F = "
            f"{float(d[i]):.3g} (tolerance {tol:g}) and det {name} = {float(det[i]):.3g} (must be +1). log is "
            "defined on SO(3) only; pass a rotation matrix (e.g. liegauge.SO3.exp(w)), or re-orthogonalise a "
            "frame that drifted (its polar factor U Vᵗ from the SVD), or pass tol=None for an error measure"
        )


def _log(R):
    v = vee(R)  # = (sin θ) n  for R = exp(θ n)
    s = np.linalg.norm(v, axis=-1)
    c = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    th = np.arctan2(s, c)
    t2 = th * th
    small = t2 < 1e-4
    # θ / sin θ with a series near 0
    ratio = np.where(small, 1 + t2 / 6 + 7 * t2 * t2 / 360 + 31 * t2**3 / 15120, th / np.where(small, 1.0, np.sin(th)))
    w = ratio[..., None] * v
    near_pi = c < -0.99  # θ > 3.0: sin θ < 0.15 loses digits, read the axis from R + Rᵗ instead
    if np.any(near_pi):
        shape = w.shape
        w = w.reshape(-1, 3).copy()
        Rf, vf, cf, thf = R.reshape(-1, 3, 3), v.reshape(-1, 3), c.reshape(-1), th.reshape(-1)
        for n_ in np.flatnonzero(near_pi.reshape(-1)):
            nn = (0.5 * (Rf[n_] + Rf[n_].T) - cf[n_] * np.eye(3)) / (1.0 - cf[n_])  # = n nᵗ
            i = int(np.argmax(np.diag(nn)))
            axis = nn[i] / np.sqrt(nn[i, i])
            if axis @ vf[n_] < 0:  # v = sin θ · n fixes the sign (for θ < π)
                axis = -axis
            w[n_] = thf[n_] * axis / np.linalg.norm(axis)
        w = w.reshape(shape)
    return w


def Ad(R, w):
    """Adjoint action ``Ad_R w = R w``, defined by ``hat(Ad_R w) = R hat(w) Rᵗ`` (seed §2.2)."""
    return np.einsum("...ij,...j->...i", _mat(R), _vec(w))


def _ad2(u, v):
    return np.cross(u, np.cross(u, v))  # ad_u² v = (-u×)(-u×) v


def dexp(u, v):
    """``dexp_u v = Σ_k ad_u^k v/(k+1)! = v + B ad_u v + C ad_u² v`` with
    ``B = (1-cos θ)/θ²``, ``C = (θ - sin θ)/θ³`` and ``ad_u v = -u × v``.

    Defined by ``d/dt exp(u(t)) = hat(dexp_{u} u̇) exp(u)``.
    """
    u = _vec(u, "u")
    v = _vec(v, "v")
    _, B, C = _series_coeffs(_theta2(u))
    return v - B[..., None] * np.cross(u, v) + C[..., None] * _ad2(u, v)


def dexpinv(u, v, order=None):
    """Inverse of :func:`dexp`: ``dexpinv_u v = v - ½ ad_u v + c(θ) ad_u² v`` with
    ``c(θ) = (1 - (θ/2) cot(θ/2))/θ²`` (closed form on so(3); Munthe-Kaas, BIT 38 (1998)).

    ``order=q`` truncates the Bernoulli series ``Σ_{k<q} B_k/k! ad_u^k v`` after the terms an
    RKMK method of order q needs (``q=None``: the exact closed form).
    """
    u = _vec(u, "u")
    v = _vec(v, "v")
    if order is not None:  # the kernel's order 0 is the closed form; a truncation after 0 terms keeps v
        return _kern.so3_dexpinv(u, v, max(int(order), 1))
    t2 = _theta2(u)
    if np.any(t2 >= (2 * np.pi - 1e-6) ** 2):
        # (θ/2) cot(θ/2) has a pole at θ = 2π: dexp_u is singular there (not invertible)
        raise ValueError(
            f"dexpinv_u is undefined at |u| = 2π (dexp_u is singular); got |u| = {np.sqrt(np.max(t2)):.6g}. "
            "Lie-group methods keep |u| = O(h); reduce the step"
        )
    return _kern.so3_dexpinv(u, v, 0)  # the compiled kernel (liegauge.kernels._dexpinv_so3n)


#: Bernoulli numbers B_0..B_8 (B_1 = -1/2) of the truncated dexpinv series (the kernel stores B_k/k!).
BERNOULLI = (1.0, -0.5, 1 / 6, 0.0, -1 / 30, 0.0, 1 / 42, 0.0, -1 / 30)


def inverse(R):
    """Group inverse ``R⁻¹ = Rᵗ``."""
    return np.swapaxes(_mat(R), -1, -2)


def compose(R1, R2):
    """Group product ``R1 R2``."""
    return _mat(R1, "R1") @ _mat(R2, "R2")


def act(R, x):
    """Action on vectors ``x ↦ R x`` (the same action as :func:`Ad` on so(3) ≅ R³)."""
    return np.einsum("...ij,...j->...i", _mat(R), np.asarray(x, dtype=float))


def identity(batch_shape=()):
    return np.broadcast_to(np.eye(3), tuple(batch_shape) + (3, 3)).copy()


_I3 = np.eye(3)


def orthogonality_defect(R):
    """``‖RᵗR - I‖_F``: zero on SO(3); the diagnostic of SPEC §7."""
    R = _mat(R)
    G = np.swapaxes(R, -1, -2) @ R
    G -= _I3
    return np.sqrt(np.einsum("...ij,...ij->...", G, G))


def check(R, name="R", tol=1e-8):
    """Raise ``ValueError`` unless R is finite, of shape (..., 3, 3), orthogonal to ``tol`` and det +1."""
    R = _mat(R, name)
    d = orthogonality_defect(R)
    if not (d <= tol).all():  # also catches NaN/inf, which make d NaN (the message tells them apart)
        if not np.all(np.isfinite(R)):
            raise ValueError(f"{name} contains NaN or inf; a rotation matrix must be finite")
        raise ValueError(
            f"{name} is not orthogonal: ‖{name}ᵗ{name} - I‖ = {np.max(d):.3g} > tolerance {tol:g}; "
            "pass a rotation matrix (e.g. liegauge.SO3.exp(w))"
        )
    det = np.linalg.det(R)
    if (det < 0).any():
        raise ValueError(f"{name} has determinant {np.min(det):.3g}; a rotation must have det +1, not -1")
    return R


def random(rng, batch_shape=()):
    """Haar-uniform random rotations (from unit quaternions)."""
    q = rng.standard_normal(tuple(batch_shape) + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    th = 2 * np.arccos(np.clip(np.abs(q[..., 0]), 0, 1))
    n = q[..., 1:] * np.sign(q[..., :1] + (q[..., :1] == 0))
    nn = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(nn > 0, n / np.where(nn > 0, nn, 1), 0)
    return exp(th[..., None] * n)
