"""The incompressible Riemann ellipsoid: the constraint a1 a2 a3 = const (det ξ = const) with the
pressure as Lagrange multiplier (issue 7; SPEC §4: "a holonomic constraint, not a potential").

Gauge chart (state layout and everything else as ``RiemannEllipsoid``, ``Eq.(riemannrotation)``):

    ṗ = −∂H/∂a + μ ∇(a1 a2 a3),     ∇(a1a2a3) = (P/a1, P/a2, P/a3),  P = a1 a2 a3.

μ is eliminated in closed form by differentiating the constraint twice.  With g = ln P = Σ ln a_i,
ġ = Σ p_i/(m a_i), g̈ = Σ ṗ_i/(m a_i) − Σ p_i²/(m² a_i²), and P̈ = P (g̈ + ġ²) = 0, so with F = −∂H/∂a

    μ = [ Σ p_i²/(m a_i²) − m ġ² − Σ F_i/a_i ] / (P Σ 1/a_i²)

(ġ = 0 on the constraint; the m ġ² term makes P̈ = 0 hold exactly off it as well, as in the Cartesian
form below, so that the two forms agree everywhere).  A small velocity residual ġ ≠ 0 left by an
integrator therefore makes P drift linearly rather than blow up; the diagnostics
``constraint_residual`` report both the volume error and ġ.  μ P = Π = ∫ p dV is the virial pressure
integral (EFE §11); it is positive for a self-gravitating figure at rest.  The constraint force does
no work on the constraint (Σ μ (P/a_i) ȧ_i = μ P ġ = 0), so H is conserved, and it is radial in the
axes, so L_lab, the Kelvin circulation K and the Casimirs stay conserved.

Cartesian form: m ξ̈ = −∂V/∂ξ + μ ∂(det ξ)/∂ξ with ∂det ξ/∂ξ = det ξ ξ^(−ᵗ) (= Rᵗ diag(P/a) S for
ξ = Rᵗ A S, the chart's constraint force).  With B = ξ⁻¹ ξ̇, d²(det ξ)/dt² = det ξ [(tr B)² − tr(B²)
+ tr(ξ⁻¹ ξ̈)] = 0 gives

    μ = [ m (tr(B²) − (tr B)²) − tr(ξ⁻¹ F) ] / (det ξ · tr((ξᵗ ξ)⁻¹)),   F = −∂V/∂ξ.

The exact sub-flows of the unconstrained splitting (SPEC §6) do not respect the constraint (the V kick
and the K drift leave the surface), so ``subflows`` is empty here; the constrained (RATTLE-type)
splitting is ``liegauge.constrained_flows.ConstrainedRiemannEllipsoid``.

Implementation (issue 10): ``generator`` and ``multiplier`` evaluate the compiled kernel
``liegauge.kernels_constrained.incompressible_generator`` row by row, and ``kernels`` hands it to the
compiled RKMK executor of ``integrators.solve`` when the potential has a compiled encoding.  For a
potential without one (a pure-Python ``Custom``, numba ``Custom`` terms, or a subclass overriding ``dV``)
∂V/∂a comes from numpy and the kernel does the rest.  The Cartesian-form methods stay numpy (no kernel yet).
"""

from __future__ import annotations

import numpy as np

from . import kernels_constrained as _KC
from ._model import VibratingModel, positive_scalar
from .riemann import RiemannEllipsoid

_NO_FORCE = np.empty((0, 3))


class IncompressibleRiemannEllipsoid(RiemannEllipsoid):
    """Riemann ellipsoid with a1 a2 a3 = ``volume`` (units R0³; the fluid's volume is (4π/3) R0³ ·
    volume) in a potential V(a); same state layout and protocol as ``RiemannEllipsoid``.

    >>> import liegauge as lg
    >>> from liegauge.incompressible import IncompressibleRiemannEllipsoid
    >>> model = IncompressibleRiemannEllipsoid(potential=lg.potentials.SelfGravity(G=1.0), volume=1.0)
    >>> y = model.state(a=(1.3, 1.0, 1 / 1.3), omega=(0, 0, 0.5))
    """

    #: why Störmer–Verlet and its compositions do not apply (``integrators.protocols.CartesianSystem``)
    cartesian_splitting_refusal = (
        "its Cartesian force −∂V/∂ξ + μ det ξ ξ^(−ᵗ) depends on ξ̇ through the pressure multiplier μ, so the "
        "kick is not an exact flow (and the drift leaves det ξ = volume)"
    )
    #: relative tolerance on a1a2a3 = volume and on Σ ȧ_i/a_i = 0 accepted by ``state`` (user input)
    constraint_tol = 1e-10

    def __init__(self, potential=None, mass=1.0, radius=1.0, volume=1.0, check_potential=True):
        super().__init__(potential=potential, mass=mass, radius=radius, check_potential=check_potential)
        self.volume = positive_scalar("volume", volume)
        # the unconstrained exact sub-flows leave the surface a1a2a3 = const (module docstring)
        self.subflows = {}
        self.splitting = ()

    def __repr__(self):
        return (
            f"IncompressibleRiemannEllipsoid(potential={self.potential!r}, mass={self.mass!r}, "
            f"radius={self.radius!r}, volume={self.volume!r})"
        )

    # -- construction --------------------------------------------------------------------
    def state(self, a, omega=(0.0, 0.0, 0.0), lam=(0.0, 0.0, 0.0), adot=(0.0, 0.0, 0.0), R=None, S=None):
        """As ``RiemannEllipsoid.state``, and raises ``ValueError`` unless the state is on the
        constraint: |a1a2a3/volume − 1| ≤ ``constraint_tol`` and |Σ ȧ_i/a_i| ≤ ``constraint_tol`` ·
        (|ȧ|/min a + 1e-300)."""
        y = super().state(a, omega=omega, lam=lam, adot=adot, R=R, S=S)
        vol_err, rate = self._residuals(y)
        if np.any(np.abs(vol_err) > self.constraint_tol):
            P = np.prod(self.axes(y), axis=-1)
            raise ValueError(
                f"the axes violate the incompressibility constraint: a1 a2 a3 = {np.ravel(P)[0]!r} but the model's "
                f"volume is {self.volume!r} (relative error {np.max(np.abs(vol_err)):.3g} > {self.constraint_tol:g}). "
                "Rescale the axes, e.g. a * (volume / prod(a))**(1/3)."
            )
        ad = self.adot(y)
        scale = np.linalg.norm(ad, axis=-1) / np.min(self.axes(y), axis=-1) + 1e-300
        if np.any(np.abs(rate) > self.constraint_tol * scale):
            raise ValueError(
                "the axis velocities violate the differentiated constraint Σ ȧ_i/a_i = 0 "
                f"(got {np.ravel(rate)[0]!r}): project adot onto it, adot − (n·adot)/(n·n) n with n = 1/a."
            )
        return y

    def check_state(self, y, name="y0", frames=True):
        """As ``RiemannEllipsoid.check_state``, and the state must be on the constraint, to
        ``constraint_tol`` (as ``state`` requires): |a1a2a3/volume − 1| and |Σ ȧ_i/a_i| / (|ȧ|/min a).
        ``integrators.solve`` calls this on y0: a state off the constraint would be snapped onto it
        by the first step (the constrained flows and the projection keep a1a2a3 at the value they
        meet), silently changing the initial condition.  ``project(y)`` puts a state on it."""
        y = super().check_state(y, name, frames)
        vol_err, rate = self._residuals(y)
        ad = self.adot(y)
        scale = np.linalg.norm(ad, axis=-1) / np.min(np.abs(self.axes(y)), axis=-1) + 1e-300
        off_vol = np.abs(vol_err) > self.constraint_tol
        off_rate = np.abs(rate) > self.constraint_tol * scale
        if np.any(off_vol) or np.any(off_rate):
            P = np.prod(self.axes(y), axis=-1)
            i = int(np.argmax(np.ravel(off_vol | off_rate)))
            what = (
                f"a1 a2 a3 = {float(np.ravel(P)[i])!r} but the model's volume is {self.volume!r} (relative error "
                f"{float(np.ravel(vol_err)[i]):.3g})"
                if np.ravel(off_vol)[i]
                else f"Σ ȧ_i/a_i = {float(np.ravel(rate)[i]):.3g} ≠ 0 (relative to |ȧ|/min a: "
                     f"{float(np.ravel(np.abs(rate) / scale)[i]):.3g})"
            )
            where = f"{name}[{i}] (flat index)" if np.ndim(vol_err) else name
            raise ValueError(
                f"{where} is off the incompressibility constraint of {type(self).__name__}: {what}, beyond the "
                f"tolerance constraint_tol = {self.constraint_tol:g}. A run would snap it onto the constraint "
                "in its first step and change the initial condition silently. Put it on the constraint "
                "explicitly with y0 = model.project(y0) (rescales a to the volume, projects ȧ onto Σ ȧ_i/a_i = 0), "
                "or build it with model.state(...)."
            )
        return y

    # -- constraint ------------------------------------------------------------------------
    def _residuals(self, y):
        a, p = self.axes(y), self.p(y)
        return np.prod(a, axis=-1) / self.volume - 1.0, np.sum(p / (self.m * a), axis=-1)

    def constraint_residual(self, y):
        """(a1a2a3/volume − 1, Σ ȧ_i/a_i): the volume error and the rate of the log-volume (1/time)."""
        return self._residuals(y)

    def project(self, y):
        """Projection onto the constraint manifold (for ``integrators.solve(..., project=True)``):
        a ↦ a (V0/a1a2a3)^(1/3), which keeps the axis ratios, then p onto the tangent space
        Σ p_i/a_i = 0 (d/dt a1a2a3 = a1a2a3 Σ ȧ_i/a_i).  R, S, L and C are untouched, so the
        Casimirs, L_lab and K are not affected; the energy changes by O(constraint defect)."""
        y = np.array(y, dtype=float, copy=True)
        oa, op = self.layout["a"][0], self.layout["p"][0]
        a = y[..., oa : oa + 3]
        a *= np.cbrt(self.volume / np.prod(a, axis=-1))[..., None]
        n = 1.0 / a
        p = y[..., op : op + 3]
        p -= (np.sum(p * n, axis=-1) / np.sum(n * n, axis=-1))[..., None] * n
        return y

    def multiplier(self, y):
        """The pressure multiplier μ (closed form, module docstring); μ a1a2a3 = Π = ∫ p dV.
        Evaluated by the compiled generator (``kernels_constrained.generator_rows``)."""
        return self._generator_and_multiplier(y)[1]

    def pressure_integral(self, y):
        """Π = μ a1 a2 a3 = ∫ p dV (energy units)."""
        return self.multiplier(y) * np.prod(self.axes(y), axis=-1)

    def invariants(self, y):
        out = super().invariants(y)
        vol_err, rate = self._residuals(y)
        out["volume_error"] = vol_err
        out["volume_rate"] = rate
        return out

    # -- vector fields ---------------------------------------------------------------------
    def generator(self, y):
        """As ``RiemannEllipsoid.generator`` with ṗ = −∂H/∂a + μ P/a (the constraint force): the
        compiled kernel ``kernels_constrained.incompressible_generator`` evaluated row by row."""
        return self._generator_and_multiplier(y)[0]

    def _generator_and_multiplier(self, y):
        """(f, μ) by ``kernels_constrained.generator_rows``.  For a potential with no compiled
        encoding (a pure-Python ``Custom``, numba ``Custom`` terms, or a subclass overriding ``dV``)
        ∂V/∂a comes from numpy (``self.dV``) and the kernel adds everything else; that gradient is the
        only numpy left on this path."""
        y = np.asarray(y, dtype=float)
        if y.shape[-1:] != (self.n_state,):
            self.block(y, "a")  # raises with the model's words
        batch = y.shape[:-1]
        Y = np.ascontiguousarray(y.reshape(-1, self.n_state))
        params, compiled = self._constrained_params()
        out = np.empty((Y.shape[0], 12))
        mu = np.empty(Y.shape[0])
        if compiled:
            _KC.generator_rows(Y, params, _NO_FORCE, False, out, mu)
        else:
            G = np.ascontiguousarray(np.broadcast_to(self.dV(Y[:, 18:21]), (Y.shape[0], 3)), dtype=float)
            _KC.generator_rows(Y, params, G, True, out, mu)
        return out.reshape(batch + (12,)), mu.reshape(batch)[()]

    def _constrained_params(self):
        """(params, potential compiled?) of ``kernels_constrained.model_params``, cached per set of
        model attributes (they are plain attributes a user may change)."""
        key = (self.potential, self.mass, self.radius, self.volume, getattr(self, "drift", None),
               getattr(self, "geodesic_substep", None), type(self).dV is VibratingModel.dV)
        cached = self.__dict__.get("_params_cache")
        if cached is None or cached[0] != key:
            cached = (key, _KC.model_params(self, compiled_potential=key[-1]))
            self.__dict__["_params_cache"] = cached
        return cached[1]

    # -- the compiled path (Model.kernels) --------------------------------------------------
    _kernel_set = _KC.INCOMPRESSIBLE
    _kernel_methods = ("energy", "kinetic", "omega", "lam", "generator", "_generator_and_multiplier", "multiplier",
                       "exp_act", "V", "dV", "min_gap")

    def _kernel_set_of_instance(self):
        return type(self)._kernel_set

    def _kernel_params(self):
        return self._constrained_params()[0]

    def slow_path_reason(self):
        why = super().slow_path_reason()
        if why is None and not self._constrained_params()[1]:
            why = (f"its potential {self.potential!r} is not compiled into the constrained kernels (numba Custom "
                   "terms are not supported there yet)")
        return why

    # rhs (inherited) is built from generator, so it carries the constraint force too.

    def cartesian_multiplier(self, xi, xidot):
        """μ of the Cartesian form, from d²(det ξ)/dt² = 0 (module docstring); the same multiplier
        as ``multiplier`` in the chart (the constraint det ξ = a1a2a3 is the same)."""
        xi, xidot = np.asarray(xi, dtype=float), np.asarray(xidot, dtype=float)
        F = RiemannEllipsoid.cartesian_force(self, xi)
        xinv = np.linalg.inv(xi)
        B = xinv @ xidot
        trB = np.trace(B, axis1=-2, axis2=-1)
        trBB = np.einsum("...ij,...ji->...", B, B)
        det = np.linalg.det(xi)
        s = np.einsum("...ij,...ij->...", xinv, xinv)  # tr((ξᵗξ)⁻¹) = ‖ξ⁻¹‖_F²
        trXF = np.einsum("...ij,...ji->...", xinv, F)
        return (self.m * (trBB - trB * trB) - trXF) / (det * s)

    def cartesian_force(self, xi, xidot=None):
        """−∂V/∂ξ + μ det ξ ξ^(−ᵗ) (the constraint force ∂(det ξ)/∂ξ = det ξ ξ^(−ᵗ)); needs ξ̇ for μ."""
        if xidot is None:
            raise ValueError("the constrained Cartesian force depends on ξ̇ (through μ): pass xidot")
        xi = np.asarray(xi, dtype=float)
        mu = self.cartesian_multiplier(xi, xidot)
        det = np.linalg.det(xi)
        return RiemannEllipsoid.cartesian_force(self, xi) + (mu * det)[..., None, None] * np.swapaxes(
            np.linalg.inv(xi), -1, -2
        )

    def cartesian_constraint_residual(self, xi, xidot):
        """(det ξ/volume − 1, tr(ξ⁻¹ ξ̇)) — the Cartesian counterparts of ``constraint_residual``."""
        xi, xidot = np.asarray(xi, dtype=float), np.asarray(xidot, dtype=float)
        return np.linalg.det(xi) / self.volume - 1.0, np.trace(np.linalg.solve(xi, xidot), axis1=-2, axis2=-1)

    def cartesian_rhs(self, t, Y):
        """First-order Cartesian system on Y = (ξ, ξ̇) (..., 18) with the constraint force."""
        Y = np.asarray(Y, dtype=float)
        b = Y.shape[:-1]
        xi = Y[..., :9].reshape(b + (3, 3))
        xidot = Y[..., 9:].reshape(b + (3, 3))
        acc = self.cartesian_force(xi, xidot) / self.m
        return np.concatenate([Y[..., 9:], acc.reshape(b + (9,))], axis=-1)


__all__ = ["IncompressibleRiemannEllipsoid"]
