"""Constrained Lie–Poisson splitting of the incompressible Riemann ellipsoid (issue 7, "Constraint
dynamics"): sub-flows on the constraint manifold a1 a2 a3 = volume, for the splitting and
composition methods of ``integrators`` (``solve(model, y0, t_end, h=..., method="Strang")``).

The phase space is T*M with M = {c(a) = a1a2a3 − V0 = 0} (× the rotation groups), and the hidden
constraint g(a)·p = 0 with g = ∇c = (a2a3, a1a3, a1a2).  H = K + V + h1 + h2 + h3 (SPEC §6),
each part restricted to it (the kinetic metric on the axes is m|da|², so "tangent" is Euclidean):

* ``h1, h2, h3`` — exact: at fixed a, L_k and C_k stay constant, R, L and S, C rotate about axis k
  exactly as in ``RiemannEllipsoid``; the momentum kick −τ ∂h_k/∂a is constant along the flow, and
  on T*M the constrained flow adds μ g(a) with μ keeping g·p = 0, i.e. the kick is projected:
  p ↦ p − τ Π_a ∂h_k/∂a, Π_a = I − g gᵗ/|g|².  Exact flows: φ_σ ∘ φ_τ = φ_{σ+τ}, φ_τ⁻¹ = φ_{−τ}.
* ``V`` — exact: p ↦ p − τ Π_a ∂V/∂a.
* ``K`` — geodesic drift on M (K = |p|²/2m).  ``drift="rattle"``: one RATTLE step
  (Andersen 1983; Leimkuhler & Skeel 1994; Hairer–Lubich–Wanner, GNI §VII.1.4)
  a' = a + τ p/m + ν g(a), ν from c(a') = 0 (Newton on the cubic, to round-off), p½ = m(a' − a)/τ,
  p' = Π_{a'} p½ — symmetric, symplectic on T*M, order 2 for the geodesic flow, c(a') = 0 to
  round-off.  ``drift="geodesic"`` (default): the same RATTLE step composed as Kahan–Li s17odr8
  (order 8, symmetric) over n substeps with n chosen so that the turn of the velocity per substep
  |τ p| /(n m min a) ≤ ``geodesic_substep``: the geodesic flow to ≈ round-off, so that adjacent K
  entries of a composition plan may be merged (``integrators.splitting.merge_plan`` assumes
  φ_σ ∘ φ_τ = φ_{σ+τ}, which a single RATTLE step satisfies only to O(τ³) — with ``drift="rattle"``
  Yoshida4 with K as first part drops to order 2; put K last, ``order=("V","h1","h2","h3","K")``,
  so that K is never merged).

Every sub-flow is symmetric (ψ_τ ∘ ψ_{−τ} = id to round-off), so a palindromic plan (Strang, and
the compositions of Strang) is symmetric; the constraint c(a) = 0 and g·p = 0 are kept to
round-off by every sub-flow; L_lab = Rᵗ L, the Kelvin circulation K = Sᵗ C and |L|², |C|² are
kept exactly (the rotations are the only sub-flows that touch R, S, L, C, and they rotate R with L
and S with C).

``IncompressibleRiemannEllipsoid`` itself keeps ``subflows = {}`` (its tests pin that); the model
carrying these sub-flows is ``ConstrainedRiemannEllipsoid`` (same state, rhs, invariants).

Implementation (issue 10): the sub-flows are the compiled kernels of ``liegauge.kernels_constrained``
(``constrained_subflow``; ``model.kernels`` hands them to ``integrators.solve``'s compiled path);
``subflows[name](y, τ)`` evaluates the same kernel row by row, so the two paths cannot disagree.
The only numpy left is the gradient ∂V/∂a of a potential with no compiled encoding (a pure-Python
``Custom``; numba ``Custom`` terms are not inlined into these kernels yet), which
the V sub-flow then takes from ``potential.grad`` and projects in the kernel; ``model.kernels`` is
None for those, so ``solve`` walks the plan in Python, over the same kernels.  The geodesic drift
counts its substeps per state (an ensemble member's flow does not depend on the other members).
"""

from __future__ import annotations

import numpy as np

from . import kernels_constrained as _KC
from .incompressible import _NO_FORCE, IncompressibleRiemannEllipsoid


def rattle_drift(a, p, tau, m, volume):
    """One RATTLE step of the free motion (K = |p|²/2m) on a1a2a3 = volume; returns (a', p')
    (the compiled kernel ``kernels_constrained.rattle``, row by row over the leading axes).

    Raises ``ValueError`` when Newton does not converge (the step leaves the branch of the surface,
    e.g. τ far beyond the curvature scale)."""
    a = np.asarray(a, dtype=float)
    p = np.asarray(p, dtype=float)
    batch = np.broadcast_shapes(a.shape, p.shape)[:-1]
    Y = np.zeros((int(np.prod(batch, dtype=int)), 30))
    Y[:, 18:21] = np.broadcast_to(a, batch + (3,)).reshape(-1, 3)
    Y[:, 21:24] = np.broadcast_to(p, batch + (3,)).reshape(-1, 3)
    KC = _KC
    # the Zero potential: K does not read it; m, volume and the drift kind go in the tail of params
    params = np.concatenate([[float(m), 0.0], [0.0, float(volume), float(KC.DRIFT_RATTLE), 1.0]])
    _raise_on_failure(KC.subflow_rows(0, Y, float(tau), params, _NO_FORCE, False), KC, Y.shape[0])
    return Y[:, 18:21].reshape(batch + (3,)), Y[:, 21:24].reshape(batch + (3,))


def _raise_on_failure(result, KC, n_rows):
    row, code, x1, x2 = result
    if row < 0:
        return
    where = f" (ensemble member {row}, flat index)" if n_rows > 1 else ""
    if code == KC.NEWTON_FAILED:
        raise ValueError(
            f"RATTLE drift: Newton for the constraint multiplier did not converge in {KC.NEWTON_MAXIT} "
            f"iterations (residual {x1:.3g}; step τ = {x2!r} too large for the surface's curvature){where}"
        )
    if code == KC.LEFT_BRANCH:
        raise ValueError(
            f"RATTLE drift: the step τ = {x2!r} lands on another branch of the constraint surface (an axis "
            f"passes through zero: min a'_i/a_i = {x1:.3g}); τ is too large for the surface's curvature{where}"
        )
    raise ValueError(
        f"geodesic drift: τ = {x2!r} would need {x1:.3g} Kahan–Li substeps (more than {KC.MAX_SUBSTEPS}): "
        f"the velocity |p|/(m min a) is out of range for this step{where}"
    )


class ConstrainedRiemannEllipsoid(IncompressibleRiemannEllipsoid):
    """``IncompressibleRiemannEllipsoid`` with the constrained sub-flows K, V, h1, h2, h3 of the
    module docstring (for Strang and the compositions of Strang).

    ``drift``: "geodesic" (default; K is the geodesic flow to ≈ round-off, so every composition of
    Strang keeps its order with any part order) or "rattle" (one RATTLE step: order 2, cheaper;
    keep K out of the merged end slots of a composition — see the module docstring).
    ``geodesic_substep``: largest velocity turn |τ p|/(m min a) per Kahan–Li substep (default 0.1,
    an order-8 local error ~0.1⁹ times the error constant; with it Yoshida4 keeps order 4 in
    tests/liegauge/test_constrained_splitting.py — the geodesic drift is not checked against an exact
    geodesic there).

    >>> import liegauge as lg
    >>> from liegauge.constrained_flows import ConstrainedRiemannEllipsoid
    >>> model = ConstrainedRiemannEllipsoid(potential=lg.potentials.SelfGravity(G=1.0), volume=1.0)
    >>> sorted(model.subflows)
    ['K', 'V', 'h1', 'h2', 'h3']
    """

    def __init__(
        self,
        potential=None,
        mass=1.0,
        radius=1.0,
        volume=1.0,
        check_potential=True,
        drift="geodesic",
        geodesic_substep=0.1,
    ):
        super().__init__(potential=potential, mass=mass, radius=radius, volume=volume, check_potential=check_potential)
        if drift not in ("geodesic", "rattle"):
            raise ValueError(f"drift must be 'geodesic' or 'rattle'; got {drift!r}")
        geodesic_substep = float(geodesic_substep)
        if not (np.isfinite(geodesic_substep) and geodesic_substep > 0):
            raise ValueError(f"geodesic_substep must be a positive number; got {geodesic_substep!r}")
        self.drift = drift
        self.geodesic_substep = geodesic_substep
        parts = ("K", "V", "h1", "h2", "h3")  # the part indices of kernels_constrained.CONSTRAINED
        self.subflows = {name: self._make_subflow(name, part) for part, name in enumerate(parts)}
        # Default part order: V last.  V and every h_k act at fixed a and change p by amounts that do
        # not read p (and V reads neither L nor C), so V commutes with each h_k, and a Strang step over
        # (K, h1, h2, h3, V) is the same map as over (K, V, h1, h2, h3) in exact arithmetic — with one
        # evaluation of ∂V/∂a per step instead of two (self-gravity: three Carlson R_D each).
        self.splitting = ("K", "h1", "h2", "h3", "V")

    def __repr__(self):
        return (
            f"ConstrainedRiemannEllipsoid(potential={self.potential!r}, mass={self.mass!r}, "
            f"radius={self.radius!r}, volume={self.volume!r}, drift={self.drift!r})"
        )

    # -- sub-flows ------------------------------------------------------------------------
    def _make_subflow(self, name, part):
        def flow(y, tau):
            return self._run_subflow(part, y, tau)

        flow.__name__ = name
        flow.__doc__ = f"Sub-flow {name} on the constraint manifold (module docstring): the compiled kernel " \
                       f"``kernels_constrained.constrained_subflow`` (part {part}), row by row over the batch."
        return flow

    def _run_subflow(self, part, y, tau):
        """Apply ``constrained_subflow(part, ·, τ)`` to a copy of y (..., 30).

        For a potential with no compiled encoding (``_constrained_params`` says so: a
        pure-Python Custom, a subclass overriding ``dV``) the V kick takes ∂V/∂a from numpy and the
        kernel projects it; K, h1, h2, h3 do not read the potential and are compiled in every case."""
        Y = np.array(y, dtype=float, order="C", copy=True)
        if Y.shape[-1:] != (self.n_state,):
            self.block(Y, "a")  # raises with the model's words
        flat = Y.reshape(-1, self.n_state)
        params, compiled = self._constrained_params()
        KC = _KC
        tau = float(tau)
        if part == 1 and not compiled:
            G = np.ascontiguousarray(np.broadcast_to(self.dV(flat[:, 18:21]), (flat.shape[0], 3)), dtype=float)
            res = KC.subflow_rows(part, flat, tau, params, G, True)
        else:
            res = KC.subflow_rows(part, flat, tau, params, _NO_FORCE, False)
        _raise_on_failure(res, KC, flat.shape[0])
        return Y

    _kernel_set = _KC.CONSTRAINED
    _kernel_methods = IncompressibleRiemannEllipsoid._kernel_methods + ("_run_subflow", "_make_subflow")


__all__ = ["ConstrainedRiemannEllipsoid", "rattle_drift"]
