"""Compiled (numba) physics kernels of the built-in models: the fast path ``integrators.solve``
uses for them.

These are the *same* algorithms as the numpy methods of :class:`~liegauge.RigidBody`,
:class:`~liegauge.RiemannEllipsoid` and :class:`~liegauge.RotationVibration` — the exact
sub-flows of SPEC §6, the Lie-algebra generator, the group action and the energy — written
for one 1-D state at a time so that a compiled executor (``integrators.compiled``) can call
them in a tight loop.  The numpy methods are the readable reference; ``tests/test_compiled.py``
checks every kernel against them to round-off, so the two cannot drift apart silently.
This module never steps time (STYLE.md: liegauge is geometry and physics).

Conventions are the paper's (SPEC §1): ``hat(w) = [[0, w3, -w2], [-w3, 0, w1], [w2, -w1, 0]]``,
``exp(θ e_3) = [[c, s, 0], [-s, c, 0], [0, 0, 1]]``; rotation matrices are stored row-major in
the flat state, with the layouts of the models (``Model.layout``).

Kernel signatures (``y``, ``u``, ``v``, ``out`` are float64 1-D arrays, ``params`` the
model's float64 parameter vector built by :func:`kernels_for`):

* ``subflow(part, y, tau, params)``  — apply the exact flow of sub-Hamiltonian ``part`` for
  time ``tau`` to ``y`` in place.  Part indices (``Kernels.parts`` gives the names in order):

  - RigidBody:                     ``h1, h2, h3 = 0, 1, 2``
  - RiemannEllipsoid, RotationVibration: ``K, V, h1, h2, h3 = 0, 1, 2, 3, 4``

* ``generator(y, params, out)``      — the algebra element f(y) of ẏ = f(y)·y
  (rigid: ω; Riemann: (ω, λ, ȧ, ṗ); rotation–vibration: (ω, ȧ, ṗ));
* ``exp_act(u, y, out)``             — ``exp(u)·y``; ``out`` may be ``y`` itself;
* ``stage_act(u, y, out)``           — the same on the blocks ``generator`` reads (all but the
  frames R, S), for the stage states of RKMK, where the frames are never used;
* ``dexpinv(u, v, order, out)``      — dexpinv on SO(3)ⁿ × Rᵐ, the Bernoulli series truncated
  after the terms an RKMK method of order ``order`` needs (``so3.dexpinv(order=q)``), or the
  closed form for ``order = 0`` (``so3.dexpinv(order=None)``); ``out`` must not alias ``u``/``v``;
* ``energy(y, params)``              — H(y);
* ``chart_monitor(y, params)``       — (min_gap, max(|ω|, |λ|)) for the chart-singularity guard
  (Riemann ellipsoid; the other models return (inf, 0) and set ``has_chart_monitor = False``).

Potentials with a compiled path: ``Zero``, ``Harmonic``, ``Quartic``, ``Polytrope`` and
``Sum``s of them.  They are encoded in ``params`` as a list of terms (code, p1, p2) read at run
time, so one compiled kernel set serves every such potential.  The elliptic-integral potentials
(``SelfGravity``, ``Coulomb``, ``SurfaceTension``) and ``Custom`` ones have none:
:func:`kernels_for` returns ``None`` and the numpy path is used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from . import potentials as _pot
from .rigid_body import RigidBody
from .riemann import RiemannEllipsoid
from .rotation_vibration import RotationVibration

__all__ = ["Kernels", "KernelSet", "kernels_for", "RIGID_BODY", "RIEMANN", "ROTATION_VIBRATION", "encode_potential"]

_jit = njit(cache=True, error_model="numpy")

# -- potential terms --------------------------------------------------------------------------
#: term codes in the params vector (value = code; the two numbers after it are the term's constants)
_HARMONIC, _QUARTIC, _POLYTROPE = 1, 2, 3


def encode_potential(potential):
    """Flat float64 terms ``[n_terms, code, p1, p2, ...]`` for a compiled potential, or ``None``.

    ``Harmonic(k)`` -> (1, k, 0); ``Quartic(k, g)`` -> (2, k, g); ``Polytrope(κ, γ)`` -> (3, κ, γ);
    ``Zero()`` -> no term; ``Sum`` -> its terms.  Anything else (elliptic-integral or user
    potentials) has no compiled path and gives ``None``.
    """
    terms = potential.terms if isinstance(potential, _pot.Sum) else (potential,)
    flat = []
    for t in terms:
        # exact types: a user subclass may override value/grad, so it must not take this path
        if type(t) is _pot.Zero:
            continue
        if type(t) is _pot.Harmonic:
            flat += [_HARMONIC, t.k, 0.0]
        elif type(t) is _pot.Quartic:
            flat += [_QUARTIC, t.k, t.g]
        elif type(t) is _pot.Polytrope:
            flat += [_POLYTROPE, t.kappa, t.gamma]
        else:
            return None
    return np.array([len(flat) // 3] + flat, dtype=np.float64)


@_jit
def _dV(a0, a1, a2, params, off):
    """∂V/∂a of the encoded potential terms starting at ``params[off]`` (potentials.py formulas)."""
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    n = int(params[off])
    for t in range(n):
        q = off + 1 + 3 * t
        code = int(params[q])
        c1 = params[q + 1]
        c2 = params[q + 2]
        if code == _HARMONIC:  # V = (k/2) Σ a²
            g0 += c1 * a0
            g1 += c1 * a1
            g2 += c1 * a2
        elif code == _QUARTIC:  # V = Σ (k/2) a² + (g/4) a⁴
            g0 += c1 * a0 + c2 * (a0 * a0 * a0)
            g1 += c1 * a1 + c2 * (a1 * a1 * a1)
            g2 += c1 * a2 + c2 * (a2 * a2 * a2)
        elif code == _POLYTROPE:  # U = κ (a1 a2 a3)^(1−γ), ∂U/∂a_i = (1−γ) U / a_i
            u = c1 * (a0 * a1 * a2) ** (1.0 - c2)
            g0 += (1.0 - c2) * u / a0
            g1 += (1.0 - c2) * u / a1
            g2 += (1.0 - c2) * u / a2
    return g0, g1, g2


@_jit
def _V(a0, a1, a2, params, off):
    v = 0.0
    n = int(params[off])
    for t in range(n):
        q = off + 1 + 3 * t
        code = int(params[q])
        c1 = params[q + 1]
        c2 = params[q + 2]
        if code == _HARMONIC:
            v += 0.5 * c1 * (a0 * a0 + a1 * a1 + a2 * a2)
        elif code == _QUARTIC:
            s0, s1, s2 = a0 * a0, a1 * a1, a2 * a2
            v += (0.5 * c1 * s0 + 0.25 * c2 * s0 * s0) + (0.5 * c1 * s1 + 0.25 * c2 * s1 * s1)
            v += 0.5 * c1 * s2 + 0.25 * c2 * s2 * s2
        elif code == _POLYTROPE:
            v += c1 * (a0 * a1 * a2) ** (1.0 - c2)
    return v


# -- SO(3) pieces shared by the models ----------------------------------------------------------
@_jit
def _rotate_axis(y, off, k, c, s):
    """``M ← exp(θ e_k) M`` for the row-major 3×3 block at ``y[off:off+9]``, (c, s) = (cos θ, sin θ).

    exp(θ e_k) mixes rows i and j only (``_model.axis_rotation``): row_i ← c row_i + s row_j,
    row_j ← −s row_i + c row_j.
    """
    i = (k + 1) % 3
    j = (k + 2) % 3
    for col in range(3):
        ri = y[off + 3 * i + col]
        rj = y[off + 3 * j + col]
        y[off + 3 * i + col] = c * ri + s * rj
        y[off + 3 * j + col] = -s * ri + c * rj


@_jit
def _rotate_axis_vec(y, off, k, c, s):
    i = (k + 1) % 3
    j = (k + 2) % 3
    vi = y[off + i]
    vj = y[off + j]
    y[off + i] = c * vi + s * vj
    y[off + j] = -s * vi + c * vj


@_jit
def _series_coeffs(t2):
    """(sin θ/θ, (1−cos θ)/θ²) for θ² = t2, with the Taylor series for θ < 1e-2 (the branch of
    ``so3._series_coeffs``; truncation error < 1e-18 there).

    The series is evaluated in Horner form with multiplications by the reciprocal factorials:
    a division by a constant is not turned into a multiplication without fast-math, and the
    chain of divisions was the latency bottleneck of the RKMK stages.  The result differs from
    ``so3._series_coeffs`` by round-off in the θ² correction terms only.
    """
    if t2 < 1e-4:
        A = 1.0 + t2 * (-1.0 / 6.0 + t2 * (1.0 / 120.0 + t2 * (-1.0 / 5040.0 + t2 * (1.0 / 362880.0))))
        B = 0.5 + t2 * (-1.0 / 24.0 + t2 * (1.0 / 720.0 + t2 * (-1.0 / 40320.0 + t2 * (1.0 / 3628800.0))))
    else:
        th = math.sqrt(t2)
        A = math.sin(th) / th
        B = (1.0 - math.cos(th)) / t2
    return A, B


@_jit
def _rodrigues(u, uoff):
    """The entries of ``exp(hat(w))``, w = u[uoff:uoff+3] (Rodrigues, ``so3.exp``), row by row:
    exp(W) = I + A W + B W² with W = hat(w), and W² = w wᵗ − θ² I in the paper's convention."""
    w0 = u[uoff]
    w1 = u[uoff + 1]
    w2 = u[uoff + 2]
    t2 = w0 * w0 + w1 * w1 + w2 * w2
    A, B = _series_coeffs(t2)
    b01 = B * w0 * w1
    b02 = B * w0 * w2
    b12 = B * w1 * w2
    return (1.0 + B * (w0 * w0 - t2), A * w2 + b01, -A * w1 + b02,
            -A * w2 + b01, 1.0 + B * (w1 * w1 - t2), A * w0 + b12,
            A * w1 + b02, -A * w0 + b12, 1.0 + B * (w2 * w2 - t2))


@_jit
def _apply_mat(E, y, roff, out):
    """out[roff:roff+9] = E @ M for the row-major 3×3 block M = y[roff:roff+9] (out may be y)."""
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = E
    for col in range(3):
        x0 = y[roff + col]
        x1 = y[roff + 3 + col]
        x2 = y[roff + 6 + col]
        out[roff + col] = e00 * x0 + e01 * x1 + e02 * x2
        out[roff + 3 + col] = e10 * x0 + e11 * x1 + e12 * x2
        out[roff + 6 + col] = e20 * x0 + e21 * x1 + e22 * x2


@_jit
def _apply_vec(E, y, voff, out):
    """out[voff:voff+3] = E @ y[voff:voff+3] (out may be y)."""
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = E
    x0 = y[voff]
    x1 = y[voff + 1]
    x2 = y[voff + 2]
    out[voff] = e00 * x0 + e01 * x1 + e02 * x2
    out[voff + 1] = e10 * x0 + e11 * x1 + e12 * x2
    out[voff + 2] = e20 * x0 + e21 * x1 + e22 * x2


#: Bernoulli numbers B_0..B_8 (B_1 = −1/2) divided by k!: the coefficients of dexpinv's series
_BERN_OVER_FACT = np.array(
    [1.0, -0.5, 1.0 / 12.0, 0.0, -1.0 / 720.0, 0.0, 1.0 / 30240.0, 0.0, -1.0 / 1209600.0]
)


@_jit
def _dexpinv_so3n(n_so3, u, v, order, out):
    """dexpinv on SO(3)^n_so3 × R^m: the SO(3) factors by ``so3.dexpinv``, identity on R^m.

    ``order = q ≥ 1``: ``Σ_{k<q} B_k/k! ad_u^k v`` with ``ad_u w = −u × w`` (``so3._dexpinv_series``);
    ``order = 0``: the closed form ``v + ½ u×v + c(θ) u×(u×v)``, c(θ) = (1 − (θ/2)cot(θ/2))/θ², valid
    for |u| < 2π (its pole; ``so3.dexpinv`` raises there, this kernel does not check — RKMK uses ``order ≥ 1``).
    """
    for q in range(3 * n_so3, v.shape[0]):
        out[q] = v[q]
    for f in range(n_so3):
        o = 3 * f
        u0, u1, u2 = u[o], u[o + 1], u[o + 2]
        t0, t1, t2 = v[o], v[o + 1], v[o + 2]
        if order == 0:
            th2 = u0 * u0 + u1 * u1 + u2 * u2
            if th2 < 1e-2:
                c = 1.0 / 12.0 + th2 * (1.0 / 720.0 + th2 * (1.0 / 30240.0 + th2 * (1.0 / 1209600.0
                                                                     + th2 * (1.0 / 47900160.0))))
            else:
                th = math.sqrt(th2)
                c = (1 - 0.5 * th / math.tan(0.5 * th)) / (th * th)
            x0 = u1 * t2 - u2 * t1
            x1 = u2 * t0 - u0 * t2
            x2 = u0 * t1 - u1 * t0
            z0 = u1 * x2 - u2 * x1
            z1 = u2 * x0 - u0 * x2
            z2 = u0 * x1 - u1 * x0
            out[o] = t0 + 0.5 * x0 + c * z0
            out[o + 1] = t1 + 0.5 * x1 + c * z1
            out[o + 2] = t2 + 0.5 * x2 + c * z2
        else:
            s0, s1, s2 = t0, t1, t2
            kmax = min(order, _BERN_OVER_FACT.shape[0])
            for k in range(1, kmax):
                # term ← ad_u term = −u × term
                n0 = -(u1 * t2 - u2 * t1)
                n1 = -(u2 * t0 - u0 * t2)
                n2 = -(u0 * t1 - u1 * t0)
                t0, t1, t2 = n0, n1, n2
                bk = _BERN_OVER_FACT[k]
                if bk != 0.0:
                    s0 += bk * t0
                    s1 += bk * t1
                    s2 += bk * t2
            out[o] = s0
            out[o + 1] = s1
            out[o + 2] = s2


# -- RigidBody: y = (R[0:9], L[9:12]); params = (I1, I2, I3) -----------------------------------------
@_jit
def rigid_subflow(part, y, tau, params):
    """Exact flow of h_k = L_k²/(2 I_k), k = part: rotation about body axis k by τ L_k/I_k
    (``RigidBody._make_axis_flow``)."""
    k = part
    ang = tau * y[9 + k] / params[k]
    c = math.cos(ang)
    s = math.sin(ang)
    _rotate_axis(y, 0, k, c, s)
    _rotate_axis_vec(y, 9, k, c, s)


@_jit
def rigid_generator(y, params, out):
    """ω = L/I (``RigidBody.generator``)."""
    for k in range(3):
        out[k] = y[9 + k] / params[k]


@_jit
def rigid_exp_act(u, y, out):
    """exp(u)·(R, L) = (Q R, Q L), Q = exp(hat u) (``RigidBody.act``)."""
    E = _rodrigues(u, 0)
    _apply_mat(E, y, 0, out)
    _apply_vec(E, y, 9, out)


@_jit
def rigid_stage_act(u, y, out):
    """``exp_act`` on the blocks ``generator`` reads (L); R is left out (RKMK stage states)."""
    _apply_vec(_rodrigues(u, 0), y, 9, out)


@_jit
def rigid_dexpinv(u, v, order, out):
    _dexpinv_so3n(1, u, v, order, out)


@_jit
def rigid_energy(y, params):
    """H = Σ L_k²/(2 I_k)."""
    e = 0.0
    for k in range(3):
        e += y[9 + k] * y[9 + k] / params[k]
    return 0.5 * e


# -- RiemannEllipsoid: y = (R[0:9], S[9:18], a[18:21], p[21:24], L[24:27], C[27:30]);
#    params = (m, potential terms...) ---------------------------------------------------------------
@_jit
def riemann_subflow(part, y, tau, params):
    """Exact sub-flows of H = K + V + h1 + h2 + h3 (SPEC §6; ``RiemannEllipsoid.subflows``).

    part 0 (K): a ← a + τ p/m;  part 1 (V): p ← p − τ ∂V/∂a;  part 2 + k (h_{k+1}) at fixed a:
    L_k, C_k constant, (R, L) rotate about axis k by τ ω_k and (S, C) by τ λ_k, and
    p is kicked by −τ ∂h_k/∂a.
    """
    m = params[0]
    if part == 0:
        for q in range(3):
            y[18 + q] += tau * y[21 + q] / m
    elif part == 1:
        g0, g1, g2 = _dV(y[18], y[19], y[20], params, 1)
        y[21] -= tau * g0
        y[22] -= tau * g1
        y[23] -= tau * g2
    else:
        k = part - 2
        i = (k + 1) % 3
        j = (k + 2) % 3
        s = y[18 + i] + y[18 + j]
        d = y[18 + i] - y[18 + j]
        Pl = y[24 + k] + y[27 + k]
        Mn = y[24 + k] - y[27 + k]
        sig = Mn / (m * d * d)
        dlt = Pl / (m * s * s)
        a1 = tau * 0.5 * (sig + dlt)
        a2 = tau * 0.5 * (sig - dlt)
        c1, s1 = math.cos(a1), math.sin(a1)
        c2, s2 = math.cos(a2), math.sin(a2)
        _rotate_axis(y, 0, k, c1, s1)
        _rotate_axis_vec(y, 24, k, c1, s1)
        _rotate_axis(y, 9, k, c2, s2)
        _rotate_axis_vec(y, 27, k, c2, s2)
        tp = -Pl * Pl / (2 * m * (s * s * s))
        tm = Mn * Mn / (2 * m * (d * d * d))
        y[21 + i] -= tau * (tp - tm)
        y[21 + j] -= tau * (tp + tm)


@_jit
def riemann_generator(y, params, out):
    """f = (ω, λ, ȧ, ṗ) = (∂H/∂L, −∂H/∂C, p/m, −∂H/∂a) (``RiemannEllipsoid.generator``)."""
    m = params[0]
    g0, g1, g2 = _dV(y[18], y[19], y[20], params, 1)
    out[9] = -g0
    out[10] = -g1
    out[11] = -g2
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        s = y[18 + i] + y[18 + j]
        d = y[18 + i] - y[18 + j]
        Pl = y[24 + k] + y[27 + k]
        Mn = y[24 + k] - y[27 + k]
        sig = Mn / (m * (d * d))
        dlt = Pl / (m * (s * s))
        out[k] = 0.5 * (sig + dlt)
        out[3 + k] = 0.5 * (sig - dlt)
        tp = -Pl * Pl / (2 * m * (s * s * s))
        tm = Mn * Mn / (2 * m * (d * d * d))
        out[9 + i] -= tp - tm
        out[9 + j] -= tp + tm
    for q in range(3):
        out[6 + q] = y[21 + q] / m


@_jit
def riemann_chart_monitor(y, params):
    """(gap, rate) for the chart-singularity guard of ``integrators.solver.ChartGuard``:
    gap = min |a_i − a_j| / max(a) (``RiemannEllipsoid.min_gap``) and rate = max(|ω|, |λ|),
    the norms of the SO(3) blocks of ``generator`` (the gauge rotation rates)."""
    a0, a1, a2 = y[18], y[19], y[20]
    gap = min(abs(a1 - a2), abs(a2 - a0), abs(a0 - a1)) / max(a0, max(a1, a2))
    m = params[0]
    w2 = 0.0
    l2 = 0.0
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        s = y[18 + i] + y[18 + j]
        d = y[18 + i] - y[18 + j]
        sig = (y[24 + k] - y[27 + k]) / (m * (d * d))
        dlt = (y[24 + k] + y[27 + k]) / (m * (s * s))
        w = 0.5 * (sig + dlt)
        lm = 0.5 * (sig - dlt)
        w2 += w * w
        l2 += lm * lm
    return gap, math.sqrt(max(w2, l2))


@_jit
def no_chart_monitor(y, params):
    """Models without the a_i = a_j chart singularity: never singular (gap = inf, rate = 0)."""
    return math.inf, 0.0


@_jit
def riemann_exp_act(u, y, out):
    """exp(Q1, Q2, v)·y: R → Q1 R, L → Q1 L, S → Q2 S, C → Q2 C, (a, p) += v (``RiemannEllipsoid.act``)."""
    E1 = _rodrigues(u, 0)
    E2 = _rodrigues(u, 3)
    _apply_mat(E1, y, 0, out)
    _apply_vec(E1, y, 24, out)
    _apply_mat(E2, y, 9, out)
    _apply_vec(E2, y, 27, out)
    for q in range(6):
        out[18 + q] = y[18 + q] + u[6 + q]


@_jit
def riemann_stage_act(u, y, out):
    """``exp_act`` on the blocks ``generator`` reads (a, p, L, C); the frames R, S are left out."""
    _apply_vec(_rodrigues(u, 0), y, 24, out)
    _apply_vec(_rodrigues(u, 3), y, 27, out)
    for q in range(6):
        out[18 + q] = y[18 + q] + u[6 + q]


@_jit
def riemann_dexpinv(u, v, order, out):
    _dexpinv_so3n(2, u, v, order, out)


@_jit
def riemann_energy(y, params):
    """H = |p|²/2m + Σ h_k + V(a) (SPEC §2)."""
    m = params[0]
    e = (y[21] * y[21] + y[22] * y[22] + y[23] * y[23]) / (2 * m)
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        s = y[18 + i] + y[18 + j]
        d = y[18 + i] - y[18 + j]
        Pl = y[24 + k] + y[27 + k]
        Mn = y[24 + k] - y[27 + k]
        e += (Pl * Pl / (s * s) + Mn * Mn / (d * d)) / (4 * m)
    return e + _V(y[18], y[19], y[20], params, 1)


# -- RotationVibration: y = (R[0:9], a[9:12], p[12:15], L[15:18]); params = (m, potential terms...) --
@_jit
def rotvib_subflow(part, y, tau, params):
    """Exact sub-flows of H = K + V + Σ L_k²/(2 I_k(a)) (``RotationVibration.subflows``):
    part 0 (K) drifts a, part 1 (V) kicks p, part 2 + k rotates (R, L) about axis k by
    τ L_k/I_k at fixed a and kicks p by −τ ∂h_k/∂a."""
    m = params[0]
    if part == 0:
        for q in range(3):
            y[9 + q] += tau * y[12 + q] / m
    elif part == 1:
        g0, g1, g2 = _dV(y[9], y[10], y[11], params, 1)
        y[12] -= tau * g0
        y[13] -= tau * g1
        y[14] -= tau * g2
    else:
        k = part - 2
        i = (k + 1) % 3
        j = (k + 2) % 3
        ai = y[9 + i]
        aj = y[9 + j]
        Ik = m * (ai * ai + aj * aj)
        Lk = y[15 + k]
        ang = tau * Lk / Ik
        c = math.cos(ang)
        s = math.sin(ang)
        _rotate_axis(y, 0, k, c, s)
        _rotate_axis_vec(y, 15, k, c, s)
        cc = -m * (Lk * Lk) / (Ik * Ik)
        y[12 + i] -= tau * cc * ai
        y[12 + j] -= tau * cc * aj


@_jit
def rotvib_generator(y, params, out):
    """f = (ω, ȧ, ṗ) with ω_k = L_k/I_k(a) (``RotationVibration.generator``)."""
    m = params[0]
    g0, g1, g2 = _dV(y[9], y[10], y[11], params, 1)
    out[6] = -g0
    out[7] = -g1
    out[8] = -g2
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        ai = y[9 + i]
        aj = y[9 + j]
        Ik = m * (ai * ai + aj * aj)
        Lk = y[15 + k]
        out[k] = Lk / Ik
        cc = -m * (Lk * Lk) / (Ik * Ik)
        out[6 + i] -= cc * ai
        out[6 + j] -= cc * aj
    for q in range(3):
        out[3 + q] = y[12 + q] / m


@_jit
def rotvib_exp_act(u, y, out):
    """exp(Q, v)·(R, a, p, L) = (Q R, (a, p) + v, Q L) (``RotationVibration.act``)."""
    E = _rodrigues(u, 0)
    _apply_mat(E, y, 0, out)
    _apply_vec(E, y, 15, out)
    for q in range(6):
        out[9 + q] = y[9 + q] + u[3 + q]


@_jit
def rotvib_stage_act(u, y, out):
    """``exp_act`` on the blocks ``generator`` reads (a, p, L); R is left out."""
    _apply_vec(_rodrigues(u, 0), y, 15, out)
    for q in range(6):
        out[9 + q] = y[9 + q] + u[3 + q]


@_jit
def rotvib_dexpinv(u, v, order, out):
    _dexpinv_so3n(1, u, v, order, out)


@_jit
def rotvib_energy(y, params):
    m = params[0]
    e = (y[12] * y[12] + y[13] * y[13] + y[14] * y[14]) / (2 * m)
    for k in range(3):
        i = (k + 1) % 3
        j = (k + 2) % 3
        Ik = m * (y[9 + i] * y[9 + i] + y[9 + j] * y[9 + j])
        e += 0.5 * y[15 + k] * y[15 + k] / Ik
    return e + _V(y[9], y[10], y[11], params, 1)


# -- kernel sets ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class KernelSet:
    """The compiled kernels of one model class (static: shared by every instance).

    ``integrators.compiled`` builds and caches one executor per kernel set.
    """

    name: str
    subflow: object
    generator: object
    exp_act: object
    dexpinv: object
    energy: object
    n_state: int
    #: dimension of the Lie algebra (length of ``generator``'s output)
    dim: int
    #: sub-flow names in part-index order
    parts: tuple
    #: ``stage_act(u, y, out)``: ``exp_act`` on the blocks the generator reads only (the frames
    #: R, S are not read by ``generator``: the body-frame symmetry), for RKMK's stage states
    stage_act: object = None
    #: ``chart_monitor(y, params) -> (gap, rate)`` for the chart-singularity guard
    chart_monitor: object = no_chart_monitor
    #: whether the model has a chart singularity to watch (``min_gap``)
    has_chart_monitor: bool = False
    #: ``rhs(y, params, out)``: ẏ of the flat state (the generator acting infinitesimally), for
    #: the classical and scipy methods; ``rhs_batch(Y, params, out)`` the same over rows
    rhs: object = None
    rhs_batch: object = None


RIGID_BODY = KernelSet("RigidBody", rigid_subflow, rigid_generator, rigid_exp_act, rigid_dexpinv, rigid_energy,
                       12, 3, ("h1", "h2", "h3"), rigid_stage_act)
RIEMANN = KernelSet("RiemannEllipsoid", riemann_subflow, riemann_generator, riemann_exp_act, riemann_dexpinv,
                    riemann_energy, 30, 12, ("K", "V", "h1", "h2", "h3"), riemann_stage_act,
                    riemann_chart_monitor, True)
ROTATION_VIBRATION = KernelSet("RotationVibration", rotvib_subflow, rotvib_generator, rotvib_exp_act,
                               rotvib_dexpinv, rotvib_energy, 18, 9, ("K", "V", "h1", "h2", "h3"), rotvib_stage_act)


@dataclass(frozen=True, eq=False)  # eq=False: identity hash (params is an array)
class Kernels:
    """Kernel set of a model plus this instance's parameter vector.

    ``part_index[name]`` maps a sub-flow name of ``model.subflows`` to its ``part`` argument.
    """

    set: KernelSet
    params: np.ndarray

    def __getattr__(self, name):  # kern.subflow, kern.n_state, ... forward to the kernel set
        return getattr(object.__getattribute__(self, "set"), name)

    @property
    def part_index(self):
        return {p: i for i, p in enumerate(self.set.parts)}


def kernels_for(model):
    """The compiled kernels of ``model``, or ``None`` when it has no compiled path.

    RigidBody: params = (I1, I2, I3).  RiemannEllipsoid and RotationVibration: params =
    (m, n_terms, code, p1, p2, ...) with the potential encoded by :func:`encode_potential`;
    ``None`` for potentials with no compiled path (SelfGravity, Coulomb, SurfaceTension, Custom)
    and for subclasses of the models (they may change the physics).
    """
    cls = type(model)
    if cls is RigidBody:
        return Kernels(RIGID_BODY, np.array(model.inertia, dtype=np.float64))
    if cls is RiemannEllipsoid or cls is RotationVibration:
        terms = encode_potential(model.potential)
        if terms is None:
            return None
        params = np.concatenate([[model.m], terms]).astype(np.float64)
        return Kernels(RIEMANN if cls is RiemannEllipsoid else ROTATION_VIBRATION, params)
    return None


# -- appended: a fast acceptance test of input states, and the flattened vector fields ------------
@_jit
def state_clearly_valid(y, frame_offsets, tol):
    """True when every entry of the (batch, n_state) array ``y`` is finite and every 3×3 frame
    block (row-major, at ``frame_offsets``) is orthogonal to well within ``tol``
    (‖RᵗR − I‖_F ≤ tol/2) with det R > 0 — the test of ``so3.check`` with a margin.

    ``Model.check_state`` accepts such states at once; anything else (a bad state, or one within
    a factor 2 of the tolerance, where rounding could decide) goes to ``so3.check``, which
    decides and words the refusal.  So this never refuses what numpy would accept, and accepts
    only what numpy accepts.
    """
    nb, n = y.shape
    for b in range(nb):
        for q in range(n):
            if not np.isfinite(y[b, q]):
                return False
        r = y[b]
        for f in range(frame_offsets.shape[0]):
            o = frame_offsets[f]
            d2 = 0.0
            for i in range(3):
                for j in range(3):  # (RᵗR − I)_ij
                    g = r[o + i] * r[o + j] + r[o + 3 + i] * r[o + 3 + j] + r[o + 6 + i] * r[o + 6 + j]
                    if i == j:
                        g -= 1.0
                    d2 += g * g
            if not math.sqrt(d2) <= 0.5 * tol:
                return False
            det = (r[o] * (r[o + 4] * r[o + 8] - r[o + 5] * r[o + 7])
                   - r[o + 1] * (r[o + 3] * r[o + 8] - r[o + 5] * r[o + 6])
                   + r[o + 2] * (r[o + 3] * r[o + 7] - r[o + 4] * r[o + 6]))
            if not det > 0.0:
                return False
    return True


@_jit
def _hat_mat(w0, w1, w2, y, off, out):
    """out[off:off+9] = hat(w) M for the row-major 3×3 block M = y[off:off+9], in the paper's
    convention hat(w) = [[0, w3, −w2], [−w3, 0, w1], [w2, −w1, 0]] (SPEC §1): the infinitesimal
    action of w on a frame, d/dτ exp(τ hat w) M at τ = 0.  ``out`` must not be ``y``."""
    for col in range(3):
        m0 = y[off + col]
        m1 = y[off + 3 + col]
        m2 = y[off + 6 + col]
        out[off + col] = w2 * m1 - w1 * m2
        out[off + 3 + col] = -w2 * m0 + w0 * m2
        out[off + 6 + col] = w1 * m0 - w0 * m1


@_jit
def _hat_vec(w0, w1, w2, y, off, out):
    """out[off:off+3] = hat(w) v = v × w = −w × v for v = y[off:off+3] (``out`` must not be ``y``)."""
    v0 = y[off]
    v1 = y[off + 1]
    v2 = y[off + 2]
    out[off] = w2 * v1 - w1 * v2
    out[off + 1] = -w2 * v0 + w0 * v2
    out[off + 2] = w1 * v0 - w0 * v1


@_jit
def rigid_rhs(y, params, out):
    """ẏ of the flat state (``RigidBody.rhs``): the generator ω = L/I acting infinitesimally,
    Ṙ = hat(ω) R, L̇ = hat(ω) L = −ω × L (``Eq.(rigidrotation)``).  ``out`` must not be ``y``."""
    rigid_generator(y, params, out)  # ω in out[0:3], overwritten last
    w0, w1, w2 = out[0], out[1], out[2]
    _hat_vec(w0, w1, w2, y, 9, out)
    _hat_mat(w0, w1, w2, y, 0, out)


@_jit
def riemann_rhs(y, params, out):
    """ẏ of the flat chart state (``RiemannEllipsoid.rhs``, ``Eq.(riemannrotation)``): the
    generator f = (ω, λ, ȧ, ṗ) acting infinitesimally, Ṙ = hat(ω) R, Ṡ = hat(λ) S, L̇ = −ω × L,
    Ċ = −λ × C, and (ȧ, ṗ) the translation part.  ``out`` must not be ``y``."""
    riemann_generator(y, params, out)  # f in out[0:12]; each block is read before it is overwritten
    w0, w1, w2 = out[0], out[1], out[2]
    l0, l1, l2 = out[3], out[4], out[5]
    for q in range(6):
        out[18 + q] = out[6 + q]  # (ȧ, ṗ) -> y blocks a, p
    _hat_vec(w0, w1, w2, y, 24, out)
    _hat_vec(l0, l1, l2, y, 27, out)
    _hat_mat(l0, l1, l2, y, 9, out)
    _hat_mat(w0, w1, w2, y, 0, out)


@_jit
def rotvib_rhs(y, params, out):
    """ẏ of the flat state (``RotationVibration.rhs``): f = (ω, ȧ, ṗ) acting infinitesimally,
    Ṙ = hat(ω) R, L̇ = −ω × L, and (ȧ, ṗ).  ``out`` must not be ``y``."""
    rotvib_generator(y, params, out)  # f in out[0:9]
    w0, w1, w2 = out[0], out[1], out[2]
    for q in range(6):
        out[9 + q] = out[3 + q]  # (ȧ, ṗ) -> y blocks a, p (sources 3..8 lie below the targets 9..14)
    _hat_vec(w0, w1, w2, y, 15, out)
    _hat_mat(w0, w1, w2, y, 0, out)


@_jit
def rigid_rhs_batch(Y, params, out):
    """``rigid_rhs`` over the rows of a (batch, 12) array."""
    for b in range(Y.shape[0]):
        rigid_rhs(Y[b], params, out[b])


@_jit
def riemann_rhs_batch(Y, params, out):
    for b in range(Y.shape[0]):
        riemann_rhs(Y[b], params, out[b])


@_jit
def rotvib_rhs_batch(Y, params, out):
    for b in range(Y.shape[0]):
        rotvib_rhs(Y[b], params, out[b])


def _with_rhs(kset, rhs, rhs_batch):
    import dataclasses

    return dataclasses.replace(kset, rhs=rhs, rhs_batch=rhs_batch)


RIGID_BODY = _with_rhs(RIGID_BODY, rigid_rhs, rigid_rhs_batch)
RIEMANN = _with_rhs(RIEMANN, riemann_rhs, riemann_rhs_batch)
ROTATION_VIBRATION = _with_rhs(ROTATION_VIBRATION, rotvib_rhs, rotvib_rhs_batch)


def evaluate_rhs(kern, y):
    """ẏ = rhs(y) of a state or batch ``(..., n_state)`` with the compiled kernel of ``kern``."""
    y = np.ascontiguousarray(y, dtype=np.float64)
    out = np.empty_like(y)
    if y.ndim == 1:
        kern.set.rhs(y, kern.params, out)
    else:
        kern.set.rhs_batch(y.reshape(-1, y.shape[-1]), kern.params, out.reshape(-1, y.shape[-1]))
    return out
