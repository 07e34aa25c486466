"""Fourth-order Magnus integrator for linear problems Ẏ = A(t) Y on a matrix Lie group.

Method (S. Blanes, F. Casas, J. A. Oteo, J. Ros, *The Magnus expansion and some of its
applications*, Phys. Rep. 470 (2009) 151–238, the fourth-order Magnus integrator with the two
Gauss–Legendre nodes; also Iserles, Munthe-Kaas, Nørsett, Zanna, Acta Numerica 9 (2000), §4):

    c_{1,2} = 1/2 ∓ √3/6,      A_1 = A(t_n + c_1 h),   A_2 = A(t_n + c_2 h)
    Ω^[4]   = (h/2)(A_1 + A_2) − (√3/12) h² [A_1, A_2]
    Y_{n+1} = exp(Ω^[4]) Y_n.

Ω^[4] reproduces the Magnus series Ω_1 + Ω_2 to O(h⁵) (local error O(h⁵), global order 4); the
update stays on the group exactly because it is an exponential of an algebra element.  Derivation
check (tests/integrators/test_gauge_magnus.py): for A(t) = a_0 + a_1 (t − h/2), Ω_2 = −(h³/12)[a_0, a_1] and
−(√3/12) h² [A_1, A_2] = −(h³/12)[a_0, a_1].

Generic: this module knows nothing of the physics.  It sees the group either as plain matrices
(``group=None``: A(t) returns (..., d, d) arrays, commutator bracket, ``scipy.linalg.expm``, left
multiplication) or through the small protocol of the ``liegauge.groups`` modules (``group.exp``,
``group.bracket``, ``group.compose``; A(t) then returns algebra vectors (..., dim)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["MagnusMethod", "MAGNUS4", "magnus4_step", "magnus4"]

REFERENCE = (
    "S. Blanes, F. Casas, J. A. Oteo, J. Ros, The Magnus expansion and some of its applications, "
    "Phys. Rep. 470 (2009) 151-238 (fourth-order Magnus integrator with two Gauss-Legendre nodes)."
)


@dataclass(frozen=True)
class MagnusMethod:
    """A Magnus integrator as data: quadrature nodes and the coefficient of the commutator term."""

    name: str
    order: int
    nodes: tuple
    weights: tuple
    commutator: float  #: Ω = h Σ b_i A_i + commutator · h² [A_1, A_2]
    reference: str

    def __post_init__(self):
        if abs(sum(self.weights) - 1.0) > 1e-15:
            raise ValueError(f"{self.name}: quadrature weights must sum to 1; got {sum(self.weights)!r}")
        if len(self.nodes) != len(self.weights):
            raise ValueError(f"{self.name}: {len(self.nodes)} nodes but {len(self.weights)} weights")


_S3 = np.sqrt(3.0)
MAGNUS4 = MagnusMethod(
    name="Magnus4",
    order=4,
    nodes=(0.5 - _S3 / 6, 0.5 + _S3 / 6),
    weights=(0.5, 0.5),
    commutator=-_S3 / 12,
    reference=REFERENCE,
)


def _matrix_ops():
    def bracket(X, Y):
        return X @ Y - Y @ X

    def exp(X):
        return scipy.linalg.expm(X)

    def compose(g, Y):
        return g @ Y

    return exp, bracket, compose


def _ops(group):
    if group is None:
        return _matrix_ops()
    for verb in ("exp", "bracket", "compose"):
        if not callable(getattr(group, verb, None)):
            raise ValueError(
                f"group must provide exp, bracket and compose (liegauge.groups protocol); {group!r} lacks {verb!r}"
            )
    return group.exp, group.bracket, group.compose


def magnus4_step(A, t, h, Y, group=None):
    """One step ``Y(t) ↦ Y(t + h)`` of :data:`MAGNUS4` for Ẏ = A(t) Y."""
    exp, bracket, compose = _ops(group)
    c1, c2 = MAGNUS4.nodes
    A1 = np.asarray(A(t + c1 * h), dtype=float)
    A2 = np.asarray(A(t + c2 * h), dtype=float)
    Om = 0.5 * h * (A1 + A2) + MAGNUS4.commutator * h * h * bracket(A1, A2)
    return compose(exp(Om), Y)


def magnus4(A, ts, Y0, substeps=1, group=None, vectorized=False):
    """Solve Ẏ = A(t) Y, Y(ts[0]) = Y0, returning Y at every time of ``ts`` (shape (len(ts),) + Y0.shape).

    Each interval [ts[n], ts[n+1]] is covered by ``substeps`` equal Magnus-4 steps; ``ts`` must be
    strictly monotone (integration backwards in time is allowed).  A is only evaluated strictly
    inside the intervals (at the Gauss nodes), never at the sample times.

    ``vectorized=True``: A accepts a 1-D array of N times and returns the N values stacked on a
    leading axis.  Because A(t) does not depend on Y, all Ω^[4] and their exponentials are then
    formed in one batch and only the products exp(Ω_N)···exp(Ω_1) Y0 remain sequential.
    """
    ts = np.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts.size < 2:
        raise ValueError(f"ts must be a 1-D array of at least 2 times; got shape {ts.shape}")
    if not np.all(np.isfinite(ts)):
        raise ValueError("ts contains NaN or inf")
    dt = np.diff(ts)
    if not (np.all(dt > 0) or np.all(dt < 0)):
        raise ValueError("ts must be strictly increasing (or strictly decreasing)")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer; got {substeps!r}")
    substeps = int(substeps)
    Y = np.asarray(Y0, dtype=float)
    out = np.empty((ts.size,) + Y.shape)
    out[0] = Y
    if not vectorized:
        for n in range(ts.size - 1):
            h = dt[n] / substeps
            for m in range(substeps):
                Y = magnus4_step(A, ts[n] + m * h, h, Y, group)
            out[n + 1] = Y
        return out
    exp, bracket, compose = _ops(group)
    h = np.repeat(dt / substeps, substeps)  # (N,) step of every Magnus step
    t0 = np.repeat(ts[:-1], substeps) + np.tile(np.arange(substeps), ts.size - 1) * h
    c1, c2 = MAGNUS4.nodes
    A1 = np.asarray(A(t0 + c1 * h), dtype=float)
    A2 = np.asarray(A(t0 + c2 * h), dtype=float)
    if A1.shape[:1] != h.shape or A2.shape != A1.shape:
        raise ValueError(
            f"vectorized A(t) must return one value per time stacked on axis 0: {h.size} times gave shape {A1.shape}"
        )
    hb = h.reshape(h.shape + (1,) * (A1.ndim - 1))
    Om = 0.5 * hb * (A1 + A2) + MAGNUS4.commutator * hb * hb * bracket(A1, A2)
    G = exp(Om)
    for n in range(ts.size - 1):
        for m in range(substeps):
            Y = compose(G[n * substeps + m], Y)
        out[n + 1] = Y
    return out
