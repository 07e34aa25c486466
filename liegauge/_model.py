"""Shared machinery of the mechanical systems: flat state layouts, input checks, the Lie-group
action used by RKMK, and the protocol the generic integrators see.

A state is a float array of shape ``(..., n_state)``; its named blocks are described by
``Model.layout`` (name -> (start, shape)).  Rotation matrices are stored row-major.  Leading
axes are batches (ensembles); every method accepts them.

The integrators (package ``integrators``) see a model only through:

* ``rhs(t, y)``                      flattened ODE (classical methods, ``solve_ivp``);
* ``group``, ``generator(y)``, ``exp_act(u, y)``  the Lie-algebra form ẏ = f(y)·y with the group
  acting on the state (RKMK, Crouch–Grossman, commutator-free methods);
* ``subflows`` (name -> exact flow ``phi(y, tau)``) and ``splitting`` (default part order) for
  Lie–Poisson splitting;
* ``energy``, ``invariants`` and ``check_state`` for diagnostics.
"""

from __future__ import annotations

import numpy as np

from .groups import so3 as SO3

#: cyclic (i, j, k), indexed by k: the pair (i, j) that goes with axis k (SPEC §1)
PAIRS = ((1, 2, 0), (2, 0, 1), (0, 1, 2))


def positive_scalar(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number; got {value!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive finite number; got {value!r}")
    return v


def vector3(name, value, batch=None):
    """Float array of shape (..., 3), finite, with a clear error otherwise."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of shape (..., 3) of numbers; got {value!r}") from None
    if v.shape[-1:] != (3,):
        raise ValueError(f"{name} must have shape (..., 3); got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} contains NaN or inf: {v!r}")
    return v


def rotation(name, value, batch_shape, tol=1e-8):
    """A rotation matrix argument: default identity; checked orthogonal to ``tol`` with det +1."""
    if value is None:
        return SO3.identity(batch_shape)
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a (..., 3, 3) rotation matrix; got {value!r}") from None
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3); got shape {R.shape}")
    return SO3.check(R, name, tol=tol)


def positive_axes(name, a):
    a = vector3(name, a)
    if np.any(a <= 0):
        bad = a[a <= 0].ravel()[0]
        raise ValueError(
            f"{name} must be positive axis half-lengths (a_i > 0, in units of R0); got {bad!r} in {a.tolist()}"
        )
    return a


class Model:
    """Base class of the mechanical systems (RigidBody, RotationVibration, RiemannEllipsoid)."""

    #: name -> (offset, shape) of the blocks of a flat state
    layout: dict = {}
    n_state: int = 0
    #: tolerance on ‖RᵗR - I‖ accepted from user input
    orthogonality_tol = 1e-8

    # -- state plumbing -------------------------------------------------------------------
    def block(self, y, name):
        off, shape = self.layout[name]
        size = int(np.prod(shape))
        y = np.asarray(y)
        if y.shape[-1:] != (self.n_state,):
            raise ValueError(
                f"a {type(self).__name__} state has shape (..., {self.n_state}) (layout {list(self.layout)}); "
                f"got shape {y.shape}"
            )
        return y[..., off : off + size].reshape(y.shape[:-1] + tuple(shape))

    def pack(self, **blocks):
        shapes = []
        for name, (_, shape) in self.layout.items():
            b = np.asarray(blocks[name], dtype=float)
            shapes.append(b.shape[: b.ndim - len(shape)])
        batch = np.broadcast_shapes(*shapes)
        y = np.empty(batch + (self.n_state,))
        for name, (off, shape) in self.layout.items():
            size = int(np.prod(shape))
            y[..., off : off + size] = np.broadcast_to(blocks[name], batch + tuple(shape)).reshape(batch + (size,))
        return y

    def unpack(self, y):
        """Dict of named views of the blocks of ``y``."""
        return {name: self.block(y, name) for name in self.layout}

    def check_state(self, y, name="y0", frames=True):
        """Raise ``ValueError`` unless ``y`` is a finite state of this model with orthogonal frames
        (``frames=False`` skips the orthogonality check: for continuing a run of a classical method,
        whose R drifts off SO(3) by design)."""
        try:
            y = np.asarray(y, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a numeric array of shape (..., {self.n_state})") from None
        if y.shape[-1:] != (self.n_state,):
            raise ValueError(
                f"{name} must have shape (..., {self.n_state}) for {type(self).__name__} "
                f"(layout {list(self.layout)}); got shape {y.shape}"
            )
        kern = self.kernels if self.frames else None
        if kern is not None and _clearly_valid(y, self, frames):
            return y  # the compiled test (liegauge.kernels.state_clearly_valid) accepts only what follows accepts
        if not np.all(np.isfinite(y)):
            raise ValueError(f"{name} contains NaN or inf")
        if frames:
            for frame in self.frames:
                SO3.check(self.block(y, frame), f"{name}[{frame}]", tol=self.orthogonality_tol)
        return y

    frames: tuple = ()

    @property
    def kernels(self):
        """The compiled (numba) kernels of this model (``liegauge.kernels``), or None when it has
        none (user subclasses; SelfGravity, Coulomb, SurfaceTension, Custom potentials): then
        ``integrators.solve`` takes the numpy path, which is the readable reference the compiled
        code is tested against (tests/test_compiled.py).

        Built once per instance (a model's parameters are fixed when it is constructed; nothing
        in liegauge changes them afterwards): this is on the path of every ``solve`` call."""
        cached = self.__dict__.get("_kernels_cache")
        if cached is None:
            from .kernels import kernels_for  # numba is imported on first use only

            cached = self.__dict__["_kernels_cache"] = (kernels_for(self),)
        return cached[0]

    def _compiled_rhs(self, y):
        """ẏ from the compiled rhs kernel (``liegauge.kernels``: the generator kernel acting
        infinitesimally), or None when the model has none or ``y`` is not a state of it (the
        numpy formula then runs, or words the shape error)."""
        kern = self.kernels
        if kern is None or kern.set.rhs is None or np.shape(y)[-1:] != (self.n_state,):
            return None
        from .kernels import evaluate_rhs

        return evaluate_rhs(kern, y)

    def orthogonality_defect(self, y):
        """max over the frames of ‖RᵗR - I‖_F (SPEC §7)."""
        return np.max(np.stack([SO3.orthogonality_defect(self.block(y, f)) for f in self.frames]), axis=0)

    # -- Lie-group structure (RKMK) ------------------------------------------------------
    def exp_act(self, u, y):
        """``exp(u) · y`` for an algebra element u of ``self.group`` (see ``act``)."""
        return self.act(self.group.exp(u), y)

    # -- exact sub-flows shared by the models with vibrating axes (a, p) -----------------
    def _flow_kinetic(self, y, tau):
        """K = |p|²/2m drifts a: a ↦ a + τ p/m (exact)."""
        y = np.array(y, dtype=float, copy=True)
        off, poff = self.layout["a"][0], self.layout["p"][0]
        y[..., off : off + 3] += tau * y[..., poff : poff + 3] / self.m
        return y

    def _flow_potential(self, y, tau):
        """V(a) kicks p: p ↦ p − τ ∂V/∂a (exact)."""
        y = np.array(y, dtype=float, copy=True)
        off = self.layout["p"][0]
        y[..., off : off + 3] -= tau * self.dV(self.block(y, "a"))
        return y

    def flat_rhs(self, t, y):
        """``rhs`` for ``scipy.integrate.solve_ivp`` (1-D state)."""
        return self.rhs(t, y)


_STATE_TEST = []  # [liegauge.kernels.state_clearly_valid], imported on first use (numba)


def _clearly_valid(y, model, frames):
    """The compiled acceptance test of ``check_state`` (frames: also the orthogonality of the frames)."""
    if not _STATE_TEST:
        from .kernels import state_clearly_valid

        _STATE_TEST.append(state_clearly_valid)
    offs = type(model).__dict__.get("_frame_offsets")
    if offs is None:
        offs = np.array([model.layout[f][0] for f in model.frames], dtype=np.int64)
        type(model)._frame_offsets = offs
    y2 = y.reshape(-1, model.n_state) if y.ndim != 2 else y
    if not y2.flags.c_contiguous:
        return False
    return bool(_STATE_TEST[0](y2, offs if frames else offs[:0], float(model.orthogonality_tol)))


def rotate_frame(Q, R):
    """``Q R`` for stacks of 3×3 matrices."""
    return Q @ R


def rotate_vec(Q, v):
    return np.einsum("...ij,...j->...i", Q, v)


def axis_rotation(k, angle):
    """``exp(angle e_k)`` in the paper's convention, e.g. ``exp(θ e_3) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]``."""
    angle = np.asarray(angle, dtype=float)
    i, j, _ = PAIRS[k]
    c, s = np.cos(angle), np.sin(angle)
    Q = np.zeros(angle.shape + (3, 3))
    Q[..., k, k] = 1.0
    Q[..., i, i] = c
    Q[..., j, j] = c
    Q[..., i, j] = s
    Q[..., j, i] = -s
    return Q


class VibratingModel(Model):
    """Base of the models whose axes vibrate in a potential V(a) (RotationVibration and
    RiemannEllipsoid): the potential, mass and length unit, m = M R0²/5 (seed §2.3), and the
    accessors of the blocks they share."""

    def _init_potential(self, potential, mass, radius, check_potential):
        from . import potentials as _potentials

        if potential is None:
            potential = _potentials.Zero()
        if not isinstance(potential, _potentials.Potential):
            raise ValueError(
                f"potential must be a liegauge.potentials.Potential (e.g. Harmonic(k=1.0), or "
                f"potentials.Custom(value, grad)); got {potential!r}"
            )
        self.potential = potential
        self.mass = positive_scalar("mass", mass)
        self.radius = positive_scalar("radius", radius)
        #: the mass unit m = M R0²/5 (seed §2.3)
        self.m = self.mass * self.radius**2 / 5.0
        if check_potential:
            potential.check_permutation_invariance(mass=self.mass, radius=self.radius)

    def __repr__(self):
        return f"{type(self).__name__}(potential={self.potential!r}, mass={self.mass!r}, radius={self.radius!r})"

    def V(self, a):
        return self.potential.value(a, self.mass, self.radius)

    def dV(self, a):
        return self.potential.grad(a, self.mass, self.radius)

    def R(self, y):
        return self.block(y, "R")

    def axes(self, y):
        return self.block(y, "a")

    def p(self, y):
        return self.block(y, "p")

    def L(self, y):
        """Angular momentum in the rotating frame (seed §3.3)."""
        return self.block(y, "L")

    def adot(self, y):
        return self.p(y) / self.m
