"""The free rigid body on SO(3) (seed §2).

State ``y = (R, L)``: attitude R ∈ SO(3) (row-major, 9 entries; a body point x has laboratory
position Rᵗ x, seed §2.3) and body angular momentum L (3).  With principal moments I_k:

* ω_k = L_k / I_k, Ω = hat(ω) = Ṙ Rᵗ (body angular velocity, seed §2.2);
* energy ``H = Σ L_k²/(2 I_k)`` (seed §2.3, ``T = ½ Σ I_k ω_k²``);
* Euler–Lax equations ``d/dt L̃ = [Ω, L̃]`` ⇔ ``L̇ = -ω × L`` (``Eq.(rigidrotation)``), ``Ṙ = Ω R``;
* conserved: H, ``L_lab = Rᵗ L`` (Noether, right invariance of the metric) and the Casimir |L|².

Because ``L = R L_lab`` with L_lab constant, advancing R on SO(3) by a group element Q and
L by the same Q keeps |L|² and L_lab exactly: that is the Lie-group form used by RKMK
(``generator`` returns ω, ``act`` applies Q to both blocks).
"""

from __future__ import annotations

import numpy as np

from . import kernels as _kern
from ._model import PAIRS, Model, positive_scalar, rotate_vec, rotation, vector3
from .groups import Product
from .groups import so3 as SO3
from .rigid_exact import free_rigid_body_flow


class RigidBody(Model):
    """Free rigid body with principal moments ``inertia = (I1, I2, I3)`` (all > 0).

    >>> body = RigidBody(inertia=(2.0, 1.0, 2/3))
    >>> x = body.state(L=(0.45, 0.0, 0.89))
    """

    layout = {"R": (0, (3, 3)), "L": (9, (3,))}
    n_state = 12
    frames = ("R",)
    _kernel_set = _kern.RIGID_BODY
    _action_set = _kern.RIGID_BODY
    _kernel_methods = ("energy", "omega", "generator", "act", "exp_act", "rhs", "_make_axis_flow")

    def _kernel_params(self):
        """(I1, I2, I3) (``liegauge.kernels``)."""
        return self._params

    def __init__(self, inertia=(1.0, 1.0, 1.0)):
        try:
            I = np.asarray(inertia, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"inertia must be three positive numbers (I1, I2, I3); got {inertia!r}") from None
        if I.shape != (3,):
            raise ValueError(f"inertia must be three positive numbers (I1, I2, I3); got shape {I.shape}")
        for n, v in enumerate(I):
            positive_scalar(f"inertia[{n}] (I{n + 1})", v)
        self.inertia = I
        self._params = np.array(I, dtype=np.float64)
        self.group = Product(SO3)
        self.subflows = {f"h{k + 1}": self._make_axis_flow(k) for k in range(3)}
        #: default order of the exact sub-flows in a splitting; Fassò, J. Comput. Phys. 189 (2003)
        #: shows that the ordering changes the error constant, so methods take it as a parameter
        self.splitting = ("h1", "h2", "h3")

    @classmethod
    def from_ellipsoid(cls, a, mass=1.0, radius=1.0):
        """Rigid homogeneous ellipsoid: ``I_k = m (a_i² + a_j²)``, m = M R0²/5 (seed §2.3)."""
        a = vector3("a", a)
        m = positive_scalar("mass", mass) * positive_scalar("radius", radius) ** 2 / 5
        return cls(inertia=[m * (a[i] ** 2 + a[j] ** 2) for (i, j, _k) in PAIRS])

    def __repr__(self):
        return f"RigidBody(inertia={tuple(self.inertia.tolist())})"

    # -- construction --------------------------------------------------------------------
    def state(self, L, R=None):
        """State from the body angular momentum L (..., 3) and attitude R (default identity)."""
        L = vector3("L", L)
        R = rotation("R", R, L.shape[:-1], self.orthogonality_tol)
        return self.pack(R=R, L=L)

    # -- observables ---------------------------------------------------------------------
    def R(self, y):
        return self.block(y, "R")

    def L(self, y):
        return self.block(y, "L")

    def omega(self, y):
        """ω = L / I (``rigid_generator``)."""
        return _kern.batch_generator(_kern.RIGID_BODY, y, self._params)

    def energy(self, y):
        """H = Σ L_k²/(2 I_k) (``rigid_energy``)."""
        return _kern.batch_energy(_kern.RIGID_BODY, y, self._params)

    def casimir(self, y):
        """|L|² (the Casimir of the Lie–Poisson bracket on so(3)*)."""
        L = self.L(y)
        return np.sum(L * L, axis=-1)

    def L_lab(self, y):
        """Laboratory angular momentum ``Rᵗ L`` (conserved)."""
        return np.einsum("...ji,...j->...i", self.R(y), self.L(y))

    def invariants(self, y):
        return {"energy": self.energy(y), "casimir_L": self.casimir(y), "L_lab": self.L_lab(y)}

    def exact_flow(self, y0, t):
        """The exact solution from one state ``y0`` at the times ``t`` (len(t), 12): L by Jacobi
        elliptic functions, R through the elliptic integral of the third kind
        (``liegauge.rigid_exact``; method ``"Exact"`` of ``integrators.solve``).  Raises
        ``rigid_exact.ExactFlowError`` (a ValueError) on the separatrix."""
        y0 = np.asarray(y0, dtype=float)
        R, L = free_rigid_body_flow(self.inertia, self.R(y0), self.L(y0), np.asarray(t, dtype=float))
        return np.concatenate([R.reshape(R.shape[:-2] + (9,)), L], axis=-1)

    # -- vector fields -------------------------------------------------------------------
    def generator(self, y):
        """Lie-algebra form: ẏ = ω(y)·y with SO(3) acting by ``Q·(R, L) = (Q R, Q L)``."""
        return self.omega(y)

    def act(self, g, y):
        (Q,) = g
        return self.pack(R=Q @ self.R(y), L=rotate_vec(Q, self.L(y)))

    def exp_act(self, u, y):
        """``exp(u)·(R, L) = (Q R, Q L)``, Q = exp(hat u) (``rigid_exp_act``)."""
        return _kern.batch_exp_act(_kern.RIGID_BODY, u, y)

    def _make_axis_flow(self, k):
        def flow(y, tau):
            """Exact flow of h_k = L_k²/(2 I_k): rotation about body axis k at ω_k = L_k/I_k (``rigid_subflow``)."""
            return _kern.batch_subflow(_kern.RIGID_BODY, k, y, tau, self._params)

        flow.__name__ = f"h{k + 1}"
        return flow
