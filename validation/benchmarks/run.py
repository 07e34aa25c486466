"""Per-step cost of the compiled steppers, side by side with numpy and heyoka, in one run.

    python -m validation.benchmarks.run            # default: 15 interleaved repetitions, < 1 min
    python -m validation.benchmarks.run --repeats 3 --no-heyoka

Targets (issue 3, "Compiled, batched, measured"): rigid-body Strang ≤ 150 ns/step; Riemann
ellipsoid Strang with the harmonic potential ≤ 500 ns/step; RKMK4 ≤ 3× its Strang; an ensemble
of 10⁴ runs on 2 threads ≥ 1.7× the throughput of 1 thread.

Targets (issue 10, the solve() driver): a 10-step solve() ≤ 50 µs (rigid body, Strang, compiled
path); saving every step of 10⁶ ≤ 2× saving none, with peak memory (tracemalloc) ≤ 1.5× what is
returned; one executor launch per solve(), serial for one trajectory; h = 1e-8, t_end = 1e3
returns status max_steps within a second (the 1e11 steps are over the default max_steps = 10⁷
before the run, so solve() runs nothing and says so); DOP853 through solve() ≤ 1.5× plain solve_ivp on a
hand-written numpy rhs, per accepted step; Strang through solve() ≤ 1.3× a minimal fused numba
kernel of the same step (rigid body; Riemann ellipsoid with harmonic + polytrope potential).
The untimed rows (peak memory, launches, the max_steps run) are measured once, after warm-up.

The machine is shared and noisy, so every measurement is repeated, the repetitions of all
measurements are interleaved (round-robin, so a burst of load hits all of them alike), and the
table reports medians; ratios are medians of the per-repetition ratios of measurements taken
back to back.  Compilation (numba, heyoka's LLVM) happens before timing and is reported apart.

Systems (the same for every stepper):

* free rigid body, I = (2, 1, 2/3), L = (cos 1.1, 0, sin 1.1), state (R, L) with R ∈ SO(3);
* Riemann ellipsoid in the harmonic trap V = (k/2) Σ a², k = 1, M = R0 = 1, from
  a = (1.3, 1, 0.7), ω = (0.3, −0.2, 0.5), λ = (0.1, 0.4, −0.2), ȧ = (0.05, −0.02, 0.03).

heyoka (Taylor method, tol 1e-16, double precision) integrates the same chart equations —
Euler's equation with the attitude, L̇ = −ω × L, Ṙ = hat(ω) R, and the Riemann chart ODE
``Eq.(riemannrotation)`` — with its own adaptive steps; its per-step cost is wall time divided
by the step count that ``propagate_until`` returns.  Its steps are far longer than the fixed
steps used here, so the table also gives the cost per unit of simulated time.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import time

import numba
import numpy as np

import liegauge as lg
from integrators import compiled as C
from liegauge import SO3
from liegauge._chart import ChartGuard
from liegauge.kernels import kernels_for
from numba import njit
from validation.cases import harmonic_polytrope_equilibrium, harmonic_polytrope_problem

COMMAND = "python -m validation.benchmarks.run"

def strang_plan(parts):
    """The plan solve() walks for method "Strang" (integrators' registry)."""
    from integrators import METHODS

    return METHODS["Strang"].plan(tuple(parts))


def rkmk4():
    """(a, b, c, dexpinv order) of method "RKMK4" in integrators' registry."""
    from integrators import METHODS

    m = METHODS["RKMK4"]
    return m.tableau.A, m.tableau.b_array, m.tableau.c_array, m.dexpinv_order


# -- the systems ------------------------------------------------------------------------------------
def rigid_system():
    body = lg.RigidBody(inertia=(2.0, 1.0, 2 / 3))
    return body, body.state(L=(np.cos(1.1), 0.0, np.sin(1.1)))


def riemann_system():
    model = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(k=1.0), mass=1.0, radius=1.0)
    y0 = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2), adot=(0.05, -0.02, 0.03))
    return model, y0


def ensemble(model, y0, n, rng):
    """n copies of y0 with random frames (R, S) and 1e-3 relative perturbations of L (and C)."""
    Y = np.repeat(y0[None, :], n, axis=0)
    for frame in model.frames:
        off = model.layout[frame][0]
        Y[:, off : off + 9] = SO3.random(rng, (n,)).reshape(n, 9)
    for block in ("L", "C"):
        if block in model.layout:
            off = model.layout[block][0]
            Y[:, off : off + 3] *= 1.0 + 1e-3 * rng.standard_normal((n, 3))
    return Y


# -- heyoka models of the same chart equations ----------------------------------------------------
def _hat_times(hy_w, M):
    """hat(w) @ M for 3×3 lists, paper convention hat(w) = [[0, w3, −w2], [−w3, 0, w1], [w2, −w1, 0]]."""
    w1, w2, w3 = hy_w
    W = [[None, w3, -w2], [-w3, None, w1], [w2, -w1, None]]
    return [[sum(W[i][k] * M[k][j] for k in range(3) if k != i) for j in range(3)] for i in range(3)]


def _neg_cross(w, v):
    """−w × v."""
    return [-(w[1] * v[2] - w[2] * v[1]), -(w[2] * v[0] - w[0] * v[2]), -(w[0] * v[1] - w[1] * v[0])]


def heyoka_rigid(body, y0, tol):
    import heyoka as hy

    return hy.taylor_adaptive(heyoka_rigid_system(body), np.array(y0, dtype=float), tol=tol)


def heyoka_rigid_system(body):
    """The rigid body's chart equations Ṙ = hat(ω) R, L̇ = −ω × L as heyoka (variable, rhs) pairs."""
    import heyoka as hy

    R = hy.make_vars(*[f"R{i}{j}" for i in range(3) for j in range(3)])
    L = hy.make_vars("L1", "L2", "L3")
    w = [L[k] / float(body.inertia[k]) for k in range(3)]
    Rm = [[R[3 * i + j] for j in range(3)] for i in range(3)]
    dR = _hat_times(w, Rm)
    eqs = [(Rm[i][j], dR[i][j]) for i in range(3) for j in range(3)]
    eqs += list(zip(L, _neg_cross(w, L)))
    return eqs


def heyoka_euler(body, L0, tol):
    """Euler's equation alone, L̇ = −ω × L (3 variables): the system of SPEC §6's heyoka figure."""
    import heyoka as hy

    L = hy.make_vars("L1", "L2", "L3")
    w = [L[k] / float(body.inertia[k]) for k in range(3)]
    return hy.taylor_adaptive(list(zip(L, _neg_cross(w, L))), np.array(L0, dtype=float), tol=tol)


def heyoka_riemann_harmonic(model, y0, tol):
    """heyoka's integrator of :func:`heyoka_riemann_harmonic_system` from ``y0``."""
    import heyoka as hy

    return hy.taylor_adaptive(heyoka_riemann_harmonic_system(model), np.array(y0, dtype=float), tol=tol)


def heyoka_riemann_harmonic_system(model):
    """The chart ODE of ``RiemannEllipsoid.rhs`` with V = (k/2) Σ a², as heyoka (variable, rhs) pairs."""
    import heyoka as hy

    R = hy.make_vars(*[f"R{i}{j}" for i in range(3) for j in range(3)])
    S = hy.make_vars(*[f"S{i}{j}" for i in range(3) for j in range(3)])
    a = hy.make_vars("a1", "a2", "a3")
    p = hy.make_vars("p1", "p2", "p3")
    L = hy.make_vars("L1", "L2", "L3")
    Cv = hy.make_vars("C1", "C2", "C3")
    m, k = model.m, model.potential.k
    w, lam = [None] * 3, [None] * 3
    g = [k * a[q] for q in range(3)]
    for i, j, kk in lg._model.PAIRS:
        s, d = a[i] + a[j], a[i] - a[j]
        Pl, Mn = L[kk] + Cv[kk], L[kk] - Cv[kk]
        sig, dlt = Mn / (m * d**2), Pl / (m * s**2)
        w[kk], lam[kk] = 0.5 * (sig + dlt), 0.5 * (sig - dlt)
        tp, tm = -(Pl**2) / (2 * m * s**3), Mn**2 / (2 * m * d**3)
        g[i] = g[i] + tp - tm
        g[j] = g[j] + tp + tm
    Rm = [[R[3 * i + j] for j in range(3)] for i in range(3)]
    Sm = [[S[3 * i + j] for j in range(3)] for i in range(3)]
    dR, dS = _hat_times(w, Rm), _hat_times(lam, Sm)
    eqs = [(Rm[i][j], dR[i][j]) for i in range(3) for j in range(3)]
    eqs += [(Sm[i][j], dS[i][j]) for i in range(3) for j in range(3)]
    eqs += [(a[q], p[q] / m) for q in range(3)] + [(p[q], -g[q]) for q in range(3)]
    eqs += list(zip(L, _neg_cross(w, L))) + list(zip(Cv, _neg_cross(lam, Cv)))
    return eqs


# -- minimal fused kernels: the floor a solve() of the same step is compared with (issue 10) -----------
# Hand-written numba Strang steps, written here from the sub-flows' formulas (SPEC §6) and not
# from liegauge.kernels: libm sin/cos, no fastmath, one state, no chart guard, no saving.
@njit(cache=True)
def _turn(y, off, i, j, c, s):
    """Rows i, j of the row-major 3×3 block at y[off:off+9] ← exp(θ e_k) applied (c, s = cos θ, sin θ)."""
    for col in range(3):
        ri = y[off + 3 * i + col]
        rj = y[off + 3 * j + col]
        y[off + 3 * i + col] = c * ri + s * rj
        y[off + 3 * j + col] = -s * ri + c * rj


@njit(cache=True)
def _turn_vec(y, off, i, j, c, s):
    vi = y[off + i]
    vj = y[off + j]
    y[off + i] = c * vi + s * vj
    y[off + j] = -s * vi + c * vj


@njit(cache=True)
def _rigid_axis(y, k, tau, inertia):
    """Exact flow of h_k = L_k²/(2 I_k): (R, L) turn about body axis k by τ L_k/I_k."""
    i, j = (k + 1) % 3, (k + 2) % 3
    ang = tau * y[9 + k] / inertia[k]
    c, s = math.cos(ang), math.sin(ang)
    _turn(y, 0, i, j, c, s)
    _turn_vec(y, 9, i, j, c, s)


@njit(cache=True)
def fused_rigid_strang(y0, inertia, h, n):
    """n Strang steps h1/2 h2/2 h3 h2/2 h1/2, the h1 halves of consecutive steps fused (as solve's
    executor does without a guard): 4 axis rotations per step."""
    y = y0.copy()
    _rigid_axis(y, 0, 0.5 * h, inertia)
    for step in range(n):
        _rigid_axis(y, 1, 0.5 * h, inertia)
        _rigid_axis(y, 2, h, inertia)
        _rigid_axis(y, 1, 0.5 * h, inertia)
        _rigid_axis(y, 0, h if step < n - 1 else 0.5 * h, inertia)
    return y


@njit(cache=True)
def _riem_axis(y, k, tau, m):
    """Exact flow of h_k at fixed a: (R, L) turn by τ ω_k, (S, C) by τ λ_k, p kicked by −τ ∂h_k/∂a."""
    i, j = (k + 1) % 3, (k + 2) % 3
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
    _turn(y, 0, i, j, c1, s1)
    _turn_vec(y, 24, i, j, c1, s1)
    _turn(y, 9, i, j, c2, s2)
    _turn_vec(y, 27, i, j, c2, s2)
    tp = -Pl * Pl / (2 * m * (s * s * s))
    tm = Mn * Mn / (2 * m * (d * d * d))
    y[21 + i] -= tau * (tp - tm)
    y[21 + j] -= tau * (tp + tm)


@njit(cache=True)
def _riem_kick(y, tau, k_trap, kappa, gamma):
    """V = (k/2) Σ a² + κ (a1 a2 a3)^(1−γ) kicks p by −τ ∂V/∂a."""
    a0, a1, a2 = y[18], y[19], y[20]
    u = kappa * (a0 * a1 * a2) ** (1.0 - gamma)
    y[21] -= tau * (k_trap * a0 + (1.0 - gamma) * u / a0)
    y[22] -= tau * (k_trap * a1 + (1.0 - gamma) * u / a1)
    y[23] -= tau * (k_trap * a2 + (1.0 - gamma) * u / a2)


@njit(cache=True)
def fused_riemann_strang(y0, m, k_trap, kappa, gamma, h, n):
    """n Strang steps K/2 V/2 h1/2 h2/2 h3 h2/2 h1/2 V/2 K/2 (no fusing across steps: solve()
    does not fuse while the chart guard watches every grid point)."""
    y = y0.copy()
    for _ in range(n):
        for q in range(3):
            y[18 + q] += 0.5 * h * y[21 + q] / m
        _riem_kick(y, 0.5 * h, k_trap, kappa, gamma)
        _riem_axis(y, 0, 0.5 * h, m)
        _riem_axis(y, 1, 0.5 * h, m)
        _riem_axis(y, 2, h, m)
        _riem_axis(y, 1, 0.5 * h, m)
        _riem_axis(y, 0, 0.5 * h, m)
        _riem_kick(y, 0.5 * h, k_trap, kappa, gamma)
        for q in range(3):
            y[18 + q] += 0.5 * h * y[21 + q] / m
    return y


def riemann_polytrope_system(a=(1.4, 1.0, 0.6), k=1.0, gamma=5 / 3):
    """Riemann ellipsoid in a harmonic trap with polytropic pressure, V = (k/2) Σ a² + κ (a1a2a3)^(1−γ),
    near a rotating triaxial equilibrium, perturbed by a few per cent (all gaps |a_i − a_j| stay
    > 0.2): ``validation.cases.harmonic_polytrope_problem``; returns (model, y0, (k, κ, γ))."""
    model, y0 = harmonic_polytrope_problem(a, k, gamma)
    return model, y0, (k, harmonic_polytrope_equilibrium(a, k, gamma)[2], gamma)


def rigid_rhs_numpy(inertia):
    """A hand-written numpy right-hand side of the rigid body (what a user gives solve_ivp):
    Ṙ = hat(ω) R, L̇ = −ω × L, paper convention hat(w) = [[0, w3, −w2], [−w3, 0, w1], [w2, −w1, 0]]."""
    I = np.asarray(inertia, dtype=float)

    def f(t, y):
        R, L = y[:9].reshape(3, 3), y[9:]
        w = L / I
        W = np.array([[0.0, w[2], -w[1]], [-w[2], 0.0, w[0]], [w[1], -w[0], 0.0]])
        return np.concatenate(((W @ R).ravel(), W @ L))

    return f


def riemann_rhs_numpy(m, k_trap):
    """A hand-written numpy chart right-hand side of the Riemann ellipsoid in V = (k/2) Σ a²
    (``Eq.(riemannrotation)``): ω, λ from L, C; Ṙ = hat(ω) R, Ṡ = hat(λ) S, ȧ = p/m, ṗ = −∂H/∂a,
    L̇ = −ω × L, Ċ = −λ × C."""

    def hat(w):
        return np.array([[0.0, w[2], -w[1]], [-w[2], 0.0, w[0]], [w[1], -w[0], 0.0]])

    def f(t, y):
        R, S = y[0:9].reshape(3, 3), y[9:18].reshape(3, 3)
        a, p, L, C = y[18:21], y[21:24], y[24:27], y[27:30]
        i, j = np.array([1, 2, 0]), np.array([2, 0, 1])
        s, d = a[i] + a[j], a[i] - a[j]
        Pl, Mn = L + C, L - C
        sig, dlt = Mn / (m * d * d), Pl / (m * s * s)
        w, lam = 0.5 * (sig + dlt), 0.5 * (sig - dlt)
        tp, tm = -Pl * Pl / (2 * m * s**3), Mn * Mn / (2 * m * d**3)
        dH = k_trap * a
        np.add.at(dH, i, tp - tm)
        np.add.at(dH, j, tp + tm)
        W, Lm = hat(w), hat(lam)
        return np.concatenate(((W @ R).ravel(), (Lm @ S).ravel(), p / m, -dH, W @ L, Lm @ C))

    return f


# -- measurements -------------------------------------------------------------------------------------
class Measure:
    """A named timing: ``fn()`` runs the workload and returns the number of steps it took."""

    def __init__(self, key, label, fn):
        self.key, self.label, self.fn = key, label, fn
        self.samples = []  # ns per step
        self.failures = 0  # timed runs that stopped early (NaN, chart guard): their timing is void

    def run(self):
        t0 = time.perf_counter()
        steps = self.fn()
        dt = time.perf_counter() - t0
        self.samples.append(dt * 1e9 / steps)
        self.failures += bool(getattr(self.fn, "failed", False))

    @property
    def median(self):
        return statistics.median(self.samples)


def _guard():
    """The chart guard's limits for fixed steps (the model's guard, ``liegauge._chart.ChartGuard``), as
    the compiled path applies them."""
    return ChartGuard.limits


def _with_kernels(model):
    """solve() takes the compiled path when the model has ``kernels``; until the models carry the
    attribute themselves, give these instances theirs."""
    if getattr(model, "kernels", None) is None:
        model.kernels = kernels_for(model)
    return model


def build(args):
    import integrators as itg

    scale = args.scale
    rng = np.random.default_rng(2024)
    body, yb = rigid_system()
    riem, yr = riemann_system()
    kb, kr = kernels_for(body), kernels_for(riem)
    pb, cb = C.plan_arrays(kb, strang_plan(body.splitting))
    pr, cr = C.plan_arrays(kr, strang_plan(riem.splitting))
    guard = _guard()
    tab = rkmk4()
    h_rigid, h_riem = 0.01, 1e-3
    n_rb, n_rr = int(1_000_000 * scale), int(400_000 * scale)
    n_kb, n_kr = int(400_000 * scale), int(150_000 * scale)
    n_ens, ens_steps_b, ens_steps_r = 10_000, max(1, int(200 * scale)), max(1, int(60 * scale))
    Yb, Yr = ensemble(body, yb, n_ens, rng), ensemble(riem, yr, n_ens, rng)
    checks = []

    def split(kern, p, c, y, h, n, merge=True, threads=None, g=None):
        def fn():
            run = C.run_splitting(kern, p, c, y, h, n, save_every=n, merge=merge, n_threads=threads, guard=g)
            fn.failed = bool(np.any(run.fail_step >= 0))
            return n * (y.shape[0] if y.ndim == 2 else 1)

        return fn

    def rkmk(kern, y, h, n, g=None):
        def fn():
            run = C.run_rkmk(kern, *tab, y, h, n, save_every=n, guard=g)
            fn.failed = bool(np.any(run.fail_step >= 0))
            return n

        return fn

    def via_solve(model, y, h, n, method):
        _with_kernels(model)

        def fn():
            sol = itg.solve(model, y, t_end=n * h, h=h, method=method, save_every=n)
            fn.failed = not sol.success or "fast_path" not in sol.stats
            return n

        return fn

    def numpy_walk(model, y, h, n):
        plan = strang_plan(model.splitting)
        flows = [(model.subflows[name], frac * h) for name, frac in plan]

        def fn():
            x = y
            for _ in range(n):
                for flow, tau in flows:
                    x = flow(x, tau)
            fn.failed = not np.all(np.isfinite(x))
            return n

        return fn

    riem_label = f"Riemann ellipsoid (harmonic), Strang ({' '.join(riem.splitting)})"
    M = [
        Measure("rigid_strang", f"rigid body, Strang (h1 h2 h3), compiled executor, h = {h_rigid:g}",
                split(kb, pb, cb, yb, h_rigid, n_rb)),
        Measure("rigid_strang_nofuse", "rigid body, Strang, executor without fusing the h1 of consecutive steps",
                split(kb, pb, cb, yb, h_rigid, n_rb, merge=False)),
        Measure("rigid_solve", "rigid body, Strang, through integrators.solve (grid set-up included)",
                via_solve(body, yb, h_rigid, n_rb, "Strang")),
        Measure("rigid_rkmk4", "rigid body, RKMK4, compiled executor", rkmk(kb, yb, h_rigid, n_kb)),
        Measure("riem_strang", f"{riem_label}, compiled, chart guard on (as solve runs it), h = {h_riem:g}",
                split(kr, pr, cr, yr, h_riem, n_rr, g=guard)),
        Measure("riem_strang_noguard", f"{riem_label}, executor without guard (K of consecutive steps fused)",
                split(kr, pr, cr, yr, h_riem, n_rr)),
        Measure("riem_solve", f"{riem_label}, through integrators.solve", via_solve(riem, yr, h_riem, n_rr, "Strang")),
        Measure("riem_rkmk4", "Riemann ellipsoid (harmonic), RKMK4, compiled, chart guard on",
                rkmk(kr, yr, h_riem, n_kr, g=guard)),
        Measure("rigid_numpy", "rigid body, Strang, numpy sub-flows (1 state)",
                numpy_walk(body, yb, h_rigid, max(50, int(1000 * scale)))),
        Measure("riem_numpy", "Riemann ellipsoid, Strang, numpy sub-flows (1 state)",
                numpy_walk(riem, yr, h_riem, max(20, int(300 * scale)))),
    ]
    # issue 10: the expensive potentials and methods against the harmonic Strang step, all through solve()
    # (default part order K h1 h2 h3 V), over the same span and states
    P_ = lg.potentials
    sg = lg.RiemannEllipsoid(potential=P_.SelfGravity(1.0) + P_.Polytrope(0.6, 4 / 3))
    ysg = sg.pack(**{k: v for k, v in riem.unpack(yr).items()})
    n_sg = int(20_000 * scale)
    M += [
        Measure("sg_solve", f"Riemann ellipsoid (self-gravity + polytrope), Strang, through solve(), h = {h_riem:g}",
                via_solve(sg, ysg, h_riem, n_sg, "Strang")),
        Measure("harm_solve_short", f"Riemann ellipsoid (harmonic), Strang, through solve(), h = {h_riem:g}",
                via_solve(riem, yr, h_riem, n_sg, "Strang")),
        Measure("riem_cf4", "Riemann ellipsoid (harmonic), CF4, through solve()",
                via_solve(riem, yr, h_riem, n_sg, "CF4")),
        Measure("riem_rkmk4_solve", "Riemann ellipsoid (harmonic), RKMK4, through solve()",
                via_solve(riem, yr, h_riem, n_sg, "RKMK4")),
    ]
    M += driver_measures(scale, body, yb, riem, yr, h_rigid, via_solve)
    threads = numba.config.NUMBA_NUM_THREADS
    if threads >= 2:
        M += [
            Measure("rigid_ens1", f"rigid body ensemble 10⁴ × {ens_steps_b} steps, 1 thread",
                    split(kb, pb, cb, Yb, h_rigid, ens_steps_b, threads=1)),
            Measure("rigid_ens2", "rigid body ensemble, 2 threads",
                    split(kb, pb, cb, Yb, h_rigid, ens_steps_b, threads=2)),
            Measure("riem_ens1", f"Riemann ensemble 10⁴ × {ens_steps_r} steps, 1 thread (guard on)",
                    split(kr, pr, cr, Yr, h_riem, ens_steps_r, threads=1, g=guard)),
            Measure("riem_ens2", "Riemann ensemble, 2 threads",
                    split(kr, pr, cr, Yr, h_riem, ens_steps_r, threads=2, g=guard)),
        ]

    hey = {}
    if not args.no_heyoka:
        t1 = time.perf_counter()
        tb = heyoka_rigid(body, yb, args.tol)
        tr = heyoka_riemann_harmonic(riem, yr, args.tol)
        te = heyoka_euler(body, body.L(yb), args.tol)
        hey["compile_s"] = time.perf_counter() - t1
        T_b, T_r = 4000.0 * scale, 40.0 * scale

        def hy_fn(ta, y, T, key):
            def fn():
                ta.time = 0.0
                ta.state[:] = y
                out = ta.propagate_until(T)
                hey[key] = (str(out[0]).split(".")[-1].split(":")[0], int(out[3]), T)
                fn.failed = "time_limit" not in str(out[0])
                return int(out[3])

            return fn

        M += [
            Measure("hy_rigid", f"rigid body, heyoka Taylor (order {tb.order}), tol {args.tol:g}",
                    hy_fn(tb, yb, T_b, "rigid")),
            Measure("hy_euler", f"rigid body, Euler equations only (L, 3 variables), heyoka, tol {args.tol:g}",
                    hy_fn(te, body.L(yb), T_b, "euler")),
            Measure("hy_riem", f"Riemann ellipsoid (harmonic), heyoka Taylor (order {tr.order}), tol {args.tol:g}",
                    hy_fn(tr, yr, T_r, "riem")),
        ]
    # compile (or load from numba's cache) and warm up every workload once, untimed; a run that
    # stopped early (NaN, chart guard) would fake a fast one, so each is checked
    t0 = time.perf_counter()
    for m in M:
        m.fn()
        checks.append((m.key, getattr(m.fn, "failed", False)))
    jit_s = time.perf_counter() - t0
    driver = driver_checks(body, yb)
    return M, dict(jit_s=jit_s, checks=checks, hey=hey, h_rigid=h_rigid, h_riem=h_riem, driver=driver)


def driver_measures(scale, body, yb, riem, yr, h_rigid, via_solve):
    """The rows of issue 10 (the solve() driver): per-call overhead, the cost of saving, DOP853
    against plain solve_ivp, and solve() against minimal fused kernels of the same step."""
    import scipy.integrate as si

    import integrators as itg

    n_calls = max(20, int(2000 * scale))

    def solve10():
        def fn():
            for _ in range(n_calls):
                sol = itg.solve(body, yb, t_end=10 * h_rigid, h=h_rigid, method="Strang")
            fn.failed = not sol.success or "fast_path" not in sol.stats
            return n_calls

        return fn

    n_save = int(1_000_000 * scale)

    def saving(every):
        def fn():
            sol = itg.solve(body, yb, t_end=n_save * 1e-3, h=1e-3, method="Strang", save_every=every)
            fn.failed = not sol.success or len(sol.t) != n_save // every + 1
            return n_save

        return fn

    T_dop_b, T_dop_r = 200.0 * scale, 20.0 * scale
    tol = dict(rtol=1e-10, atol=1e-12)

    def dop_solve(model, y, T):
        def fn():
            sol = itg.solve(model, y, t_end=T, method="DOP853", save_every=10**9, **tol)
            fn.failed = not sol.success
            return sol.stats["steps"]

        return fn

    def dop_ivp(f, y, T):
        def fn():
            res = si.solve_ivp(f, (0.0, T), y, method="DOP853", **tol)
            fn.failed = not res.success
            return len(res.t) - 1

        return fn

    hp, yhp, (k_trap, kappa, gamma) = riemann_polytrope_system()
    h_hp, n_fr, n_fb = 0.01, int(200_000 * scale), int(1_000_000 * scale)

    def fused(kernel, *args):
        def fn():
            y = kernel(*args)
            fn.failed = not np.all(np.isfinite(y))
            return args[-1]

        return fn

    hp_label = "Riemann ellipsoid (harmonic + polytrope), Strang"
    return [
        Measure("solve10", "10-step solve(), rigid body, Strang, compiled path (per call)", solve10()),
        Measure("save_all", f"rigid body Strang through solve(), {n_save:.0e} steps, saving every step",
                saving(1)),
        Measure("save_none", "the same, saving only t0 and t_end (save_every = n_steps)", saving(n_save)),
        Measure("dop_solve_rigid", f"DOP853 through solve(), rigid body, rtol 1e-10, T = {T_dop_b:g}",
                dop_solve(body, yb, T_dop_b)),
        Measure("dop_ivp_rigid", "plain scipy solve_ivp(DOP853), hand-written numpy rhs, rigid body",
                dop_ivp(rigid_rhs_numpy(body.inertia), yb, T_dop_b)),
        Measure("dop_solve_riem", f"DOP853 through solve(), Riemann (harmonic), rtol 1e-10, T = {T_dop_r:g}",
                dop_solve(riem, yr, T_dop_r)),
        Measure("dop_ivp_riem", "plain scipy solve_ivp(DOP853), hand-written numpy rhs, Riemann (harmonic)",
                dop_ivp(riemann_rhs_numpy(riem.m, riem.potential.k), yr, T_dop_r)),
        Measure("fused_rigid", "rigid body, minimal fused numba Strang kernel (h1 fused across steps)",
                fused(fused_rigid_strang, yb, np.asarray(body.inertia, float), h_rigid, n_fb)),
        Measure("hp_solve", f"{hp_label} through solve() (chart guard on), h = {h_hp:g}",
                via_solve(hp, yhp, h_hp, n_fr, "Strang")),
        Measure("fused_hp", f"{hp_label}, minimal fused numba kernel (no guard)",
                fused(fused_riemann_strang, yhp, hp.m, k_trap, kappa, gamma, h_hp, n_fr)),
    ]


def driver_checks(body, yb):
    """Untimed measurements of issue 10: peak memory of a fully saved run against what it returns,
    executor launches per solve(), and the time to the max_steps status of h = 1e-8, t_end = 1e3."""
    import tracemalloc

    import integrators as itg

    out = {}
    itg.solve(body, yb, t_end=0.01, h=1e-3, method="Strang")
    tracemalloc.start()
    tracemalloc.reset_peak()
    sol = itg.solve(body, yb, t_end=1000.0, h=1e-3, method="Strang")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    out["peak_ratio"] = peak / (sol.states.nbytes + sol.t.nbytes)
    before = dict(C.LAUNCHES)
    itg.solve(body, yb, t_end=1.234, h=0.01, method="Strang", save_every=7)
    single = {k: C.LAUNCHES[k] - before[k] for k in before}
    before = dict(C.LAUNCHES)
    itg.solve(body, np.stack([yb, yb, yb]), t_end=1.0, h=0.01, method="RKMK4", save_at=[0.1, 0.33, 0.5, 1.0])
    batch = {k: C.LAUNCHES[k] - before[k] for k in before}
    out["launches"] = (single, batch)
    t0 = time.perf_counter()
    sol = itg.solve(body, yb, t_end=1e3, h=1e-8, method="Strang")
    out["max_steps"] = (time.perf_counter() - t0, str(sol.status), sol.stats["steps"])
    return out


def paired_ratio(num, den):
    """Median over repetitions of num/den, each pair measured back to back."""
    return statistics.median(a / b for a, b in zip(num.samples, den.samples))


def best_ratio(num, den):
    """min(num)/min(den): the ratio of the least-disturbed repetitions (timeit's estimator)."""
    return min(num.samples) / min(den.samples)


def fmt_ns(ns):
    return f"{ns / 1000:.2f} µs" if ns >= 10_000 else f"{ns:.0f} ns"


def report(M, info, args):
    by = {m.key: m for m in M}
    rows = []  # (quantity, measured, target, verdict)

    def row(q, v, target="", ok=None):
        rows.append((q, v, target, "" if ok is None else ("yes" if ok else "**no**")))

    rs, rr = by["rigid_strang"], by["riem_strang"]
    row(rs.label, fmt_ns(rs.median) + "/step", "≤ 150 ns", rs.median <= 150)
    for key in ("rigid_strang_nofuse", "rigid_solve"):
        row(by[key].label, fmt_ns(by[key].median) + "/step")
    row(rr.label, fmt_ns(rr.median) + "/step", "≤ 500 ns", rr.median <= 500)
    for key in ("riem_strang_noguard", "riem_solve", "rigid_rkmk4", "riem_rkmk4"):
        row(by[key].label, fmt_ns(by[key].median) + "/step")
    q = paired_ratio(by["rigid_rkmk4"], rs)
    row("RKMK4 / Strang, rigid body", f"{q:.2f}×", "≤ 3×", q <= 3)
    q = paired_ratio(by["riem_rkmk4"], rr)
    row("RKMK4 / Strang, Riemann ellipsoid", f"{q:.2f}×", "≤ 3×", q <= 3)
    if "rigid_ens1" in by:
        pairs = (("rigid bodies", "rigid_ens1", "rigid_ens2"), ("Riemann ellipsoids", "riem_ens1", "riem_ens2"))
        for name, k1, k2 in pairs:
            q = paired_ratio(by[k1], by[k2])
            row(f"ensemble 10⁴ {name}: throughput on 2 threads / 1 thread "
                f"({fmt_ns(by[k2].median)} vs {fmt_ns(by[k1].median)} per run-step)",
                f"{q:.2f}× (best-of: {best_ratio(by[k1], by[k2]):.2f}×)", "≥ 1.7×", q >= 1.7)
    else:
        row("ensemble 2 threads vs 1", "n/a (numba sees 1 core)", "≥ 1.7×")
    for key in ("sg_solve", "harm_solve_short", "riem_cf4", "riem_rkmk4_solve"):
        row(by[key].label, fmt_ns(by[key].median) + "/step")
    q = paired_ratio(by["sg_solve"], by["harm_solve_short"])
    row("self-gravity + polytrope / harmonic Strang step (Carlson R_F, R_D in the kernel)", f"{q:.2f}×", "≤ 4×", q <= 4)
    q = paired_ratio(by["riem_cf4"], by["riem_rkmk4_solve"])
    row("CF4 / RKMK4 per step, Riemann ellipsoid", f"{q:.2f}×", "≤ 3×", q <= 3)
    npb, npr = by["rigid_numpy"], by["riem_numpy"]
    row(npb.label, fmt_ns(npb.median) + "/step", "issue: ≈ 26 µs")
    row("compiled speed-up over numpy, rigid body Strang", f"{npb.median / rs.median:.0f}×")
    row(npr.label, fmt_ns(npr.median) + "/step")
    row("compiled speed-up over numpy, Riemann Strang", f"{npr.median / rr.median:.0f}×")
    # issue 10: the solve() driver
    m = by["solve10"]
    row(m.label, fmt_ns(m.median) + "/call", "≤ 50 µs", m.median <= 50_000)
    q = paired_ratio(by["save_all"], by["save_none"])
    row(f"saving every step / saving none ({fmt_ns(by['save_all'].median)} vs {fmt_ns(by['save_none'].median)} "
        "per step)", f"{q:.2f}×", "≤ 2×", q <= 2)
    d = info["driver"]
    row("peak memory (tracemalloc) / size returned, 10⁶ steps saved", f"{d['peak_ratio']:.2f}×", "≤ 1.5×",
        d["peak_ratio"] <= 1.5)
    single, batch = d["launches"]
    row("executor launches per solve(): 1 trajectory (short last step) / batch of 3 (save_at)",
        f"{single['serial']} serial + {single['parallel']} parallel / {batch['serial']} serial + "
        f"{batch['parallel']} parallel", "1 / 1, serial for 1",
        single == {"serial": 1, "parallel": 0} and batch == {"serial": 0, "parallel": 1})
    dt, st, steps = d["max_steps"]
    row("h = 1e-8, t_end = 1e3 (1e11 steps), default max_steps = 1e7: time to status",
        f"{dt * 1e3:.2g} ms ({st}, {steps} steps run)", "≤ 1 s", dt <= 1.0)
    for sysname, key in (("rigid body", "rigid"), ("Riemann (harmonic)", "riem")):
        a, b = by[f"dop_solve_{key}"], by[f"dop_ivp_{key}"]
        q = paired_ratio(a, b)
        row(f"DOP853 through solve() / plain solve_ivp, {sysname} ({fmt_ns(a.median)} vs {fmt_ns(b.median)} "
            "per accepted step)", f"{q:.2f}×", "≤ 1.5×", q <= 1.5)
    for name, a, b in (("rigid body Strang", "rigid_solve", "fused_rigid"),
                       ("Riemann (harmonic + polytrope) Strang", "hp_solve", "fused_hp")):
        q = paired_ratio(by[a], by[b])
        row(f"{name}: solve() / minimal fused kernel ({fmt_ns(by[a].median)} vs {fmt_ns(by[b].median)} per step)",
            f"{q:.2f}×", "≤ 1.3×", q <= 1.3)
    hey = info["hey"]
    if "hy_rigid" in by:
        for key, sys_, strang, h in (("hy_rigid", "rigid", rs, info["h_rigid"]), ("hy_euler", "euler", None, None),
                                     ("hy_riem", "riem", rr, info["h_riem"])):
            m = by[key]
            outcome, nsteps, T = hey[sys_]
            mean_h = T / nsteps
            row(m.label, f"{fmt_ns(m.median)}/step (mean step {mean_h:.3g}, {outcome})")
            if strang is not None:
                row(f"  per unit of simulated time: heyoka vs compiled Strang at h = {h:g}",
                    f"{fmt_ns(m.median / mean_h)} vs {fmt_ns(strang.median / h)}")

    try:
        load = "load average {:.2f} {:.2f} {:.2f} at the start".format(*info["load"])
    except (KeyError, TypeError):
        load = "load average unknown"
    print()
    print(f"Benchmarks — `{COMMAND}` "
          f"({len(M[0].samples)} interleaved repetitions, medians; {platform.processor() or platform.machine()}, "
          f"{numba.config.NUMBA_NUM_THREADS} numba threads, numpy {np.__version__}, numba {numba.__version__}"
          + (f", heyoka {_heyoka_version()}" if hey else "") + f"; {load})")
    print()
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print(f"| {'measurement':{w0}s} | {'this run':{w1}s} | target | met |")
    print(f"|{'-' * (w0 + 2)}|{'-' * (w1 + 2)}|--------|-----|")
    for qty, val, target, ok in rows:
        print(f"| {qty:{w0}s} | {val:{w1}s} | {target} | {ok} |")
    print()
    notes = [f"compile / cache load and one untimed warm-up run of every workload: {info['jit_s']:.1f} s"]
    if hey:
        notes.append(f"heyoka taylor_adaptive construction {hey['compile_s']:.1f} s")
    if info.get("others") is not None:
        notes.append(f"other processes used {100 * info['others']:.0f}% of the CPUs during the timed repetitions"
                     + (" — timings and the thread speed-up are unreliable" if info["others"] > 0.1 else ""))
    bad = [name for name, failed in info["checks"] if failed] + [m.key for m in M if m.failures]
    notes.append("every timed run reached its last step" if not bad
                 else f"runs that stopped early (NaN or chart guard) in {bad}: their timings are void")
    print("Notes: " + "; ".join(notes) + ".")
    print("Spread (min–max ns/step over repetitions): " + "; ".join(
        f"{m.key} {min(m.samples):.0f}–{max(m.samples):.0f}" for m in M))
    return rows


def _cpu_snapshot():
    """(total, idle) CPU jiffies of the machine from /proc/stat, and this process's CPU seconds."""
    try:
        with open("/proc/stat") as fh:
            vals = [int(v) for v in fh.readline().split()[1:]]
        return sum(vals[:8]), vals[3] + vals[4], sum(os.times()[:2])
    except (OSError, ValueError, IndexError):
        return None


def _others_share(a, b):
    """Fraction of the machine's CPU time used by other processes between two snapshots."""
    if a is None or b is None:
        return None
    total = b[0] - a[0]
    if total <= 0:
        return None
    busy = total - (b[1] - a[1])
    ours = (b[2] - a[2]) * os.sysconf("SC_CLK_TCK")
    return max(0.0, (busy - ours) / total)


def _heyoka_version():
    try:
        import heyoka

        return heyoka.__version__
    except Exception:  # pragma: no cover
        return "?"


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=15, help="interleaved repetitions of every measurement (default 15)")
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the work per measurement (default 1)")
    ap.add_argument("--tol", type=float, default=1e-16, help="heyoka tolerance (default 1e-16)")
    ap.add_argument("--no-heyoka", action="store_true", help="skip the heyoka rows")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.scale <= 0:
        ap.error("--repeats must be >= 1 and --scale > 0")
    t0 = time.perf_counter()
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    M, info = build(args)
    info["load"] = load
    snap0 = _cpu_snapshot()
    for _ in range(args.repeats):
        for m in M:
            m.run()
    info["others"] = _others_share(snap0, _cpu_snapshot())
    report(M, info, args)
    print(f"Total wall time {time.perf_counter() - t0:.0f} s.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
