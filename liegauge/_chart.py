"""The gauge chart ξ = Rᵗ A S shared by the Riemann ellipsoid model and the bundle geometry:
one SVD-based chart extraction, one canonical representative, one degenerate-shape check.

Canonical representative of the 24-element ambiguity K (seed §2.4, SPEC §3): a sorted
descending in |a| (as the SVD returns it), det R = det S = +1, and in rows 1 and 2 of R the
entry of largest magnitude is positive; on a tie (two entries equal to TIE_TOL relative) the
first of them counts, so that round-off in the SVD cannot flip the choice (idempotency).
For det ξ < 0 (an axis passed through zero, see ``RiemannEllipsoid.from_cartesian``) the chart
of −ξ is taken and a is negated.
"""

from __future__ import annotations

import numpy as np

from . import kernels as _kern
from ._model import PAIRS


class ChartSingularError(ValueError):
    """The state is at (or too close to) a degenerate shape |a_i| = |a_j| where the chart fails."""


#: relative gap ||a_i| − |a_j|| / max|a| at or below which the chart is refused.  At a gap g the
#: frames R, S are determined only to ~ε/g (the SVD's conditioning), and the velocity split
#: ω_k, λ_k carries ~ε/g² relative error: 1e-8 keeps ξ̇ round trips to ~1e-8 (measured 4e-9 at
#: 1e-8 and 1e-7 at 1e-9), below which a chart state would silently lose digits.
DEGENERATE_TOL = 1e-8
#: relative tolerance for "equal magnitude" in the sign rule (far above SVD round-off, 1e-15)
TIE_TOL = 1e-9


def diag(a):
    """diag(a) for stacks (..., 3) -> (..., 3, 3)."""
    a = np.asarray(a, dtype=float)
    return a[..., :, None] * np.eye(3)


def min_gap(a):
    """min over pairs of min(|a_i − a_j|, |a_i + a_j|) / max|a| — distance to the chart's singular set
    (|a_i + a_j| matters once an axis has passed through zero): the kernel ``kernels.chart_gap``, which
    the compiled chart guard reads too."""
    return _kern.chart_gaps(a)


def check_gaps(a, name, tol=DEGENERATE_TOL, what="the gauge chart ξ = Rᵗ A S"):
    """Raise ``ChartSingularError`` at a degenerate shape |a_i| = |a_j|, explaining the gauge degeneracy."""
    a = np.asarray(a, dtype=float)
    for i, j, k in PAIRS:
        gap = np.abs(np.abs(a[..., i]) - np.abs(a[..., j])) / np.maximum(np.abs(a[..., i]), np.abs(a[..., j]))
        if np.any(gap <= tol):
            raise ChartSingularError(
                f"{name} is degenerate: a_{i + 1} = a_{j + 1} (relative gap {np.min(gap):.3g} <= {tol:g}; "
                f"axes {np.asarray(a).reshape(-1, 3)[0].tolist()}). At a_i = a_j {what} is singular: R and S "
                f"can be rotated together about axis {k + 1} without changing ξ, so only ω_{k + 1} − λ_{k + 1} "
                "is defined (SPEC §3). Perturb the shape slightly, or work in the Cartesian form "
                "(model.cartesian_rhs, the Störmer–Verlet integrators), which has no such singularity."
            )


def canonical_signs(R, S):
    """Fix the D2 freedom (R, S) ↦ (m R, m S), m = diag(±1), det m = 1: the largest-|entry| of rows
    1 and 2 of R is positive (first index among near-ties, TIE_TOL)."""
    R, S = np.array(R, dtype=float, copy=True), np.array(S, dtype=float, copy=True)
    sgn = np.ones(R.shape[:-1])
    for r in (0, 1):
        mag = np.abs(R[..., r, :])
        top = np.max(mag, axis=-1, keepdims=True)
        idx = np.argmax(mag >= top * (1 - TIE_TOL), axis=-1)  # first near-maximal entry
        val = np.take_along_axis(R[..., r, :], idx[..., None], axis=-1)[..., 0]
        sgn[..., r] = np.where(val < 0, -1.0, 1.0)
    sgn[..., 2] = sgn[..., 0] * sgn[..., 1]
    return R * sgn[..., :, None], S * sgn[..., :, None]


def svd_chart(xi, name="xi", tol=DEGENERATE_TOL):
    """(R, a, S) with ξ = Rᵗ diag(a) S in the canonical representative (module docstring).

    Raises ``ValueError`` for non-finite ξ or det ξ = 0, ``ChartSingularError`` at |a_i| = |a_j|.
    Returns also the sign s = sign(det ξ) (a = s·σ) as a fourth item.
    """
    xi = np.asarray(xi, dtype=float)
    if xi.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3); got shape {xi.shape}")
    if not np.all(np.isfinite(xi)):
        raise ValueError(f"{name} contains NaN or inf")
    det = np.linalg.det(xi)
    scale = np.max(np.abs(xi), axis=(-2, -1)) ** 3
    if np.any(np.abs(det) <= 1e-14 * scale):
        raise ValueError(
            f"{name} has det {det.ravel()[np.argmin(np.abs(det).ravel())]:.3g} = 0: an axis has collapsed "
            "(the configuration left GL(3)); the chart ξ = Rᵗ A S needs det ξ ≠ 0"
        )
    s = np.where(det < 0, -1.0, 1.0)
    U, sv, Vt = np.linalg.svd(s[..., None, None] * xi)
    check_gaps(sv, f"the singular values of {name}", tol)
    # det(sξ) > 0 ⇒ det U = det V; if both are −1 flip the third singular pair (D Σ D = Σ)
    flip = np.linalg.det(U) < 0
    U = np.where(flip[..., None, None], U * np.array([1.0, 1.0, -1.0]), U)
    Vt = np.where(flip[..., None, None], Vt * np.array([1.0, 1.0, -1.0])[:, None], Vt)
    R, S = canonical_signs(np.swapaxes(U, -1, -2), Vt)
    return R, s[..., None] * sv, S, s
