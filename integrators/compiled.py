"""Compiled (numba) executors: the splitting and RKMK steppers for models that ship kernels.

Generic, like the rest of ``integrators``: nothing here knows the physics.  A model's compiled
kernels (``liegauge.kernels.kernels_for(model)``) come in as a namespace with

* ``subflow(part, y, tau, params)``   exact sub-flow ``part`` for time ``tau``, in place;
* ``generator(y, params, out)``       algebra element f(y) of ẏ = f(y)·y;
* ``exp_act(u, y, out)``              ``exp(u)·y`` (``out`` may be ``y``);
* ``stage_act(u, y, out)`` (optional) ``exp(u)·y`` on the blocks ``generator`` reads;
* ``dexpinv(u, v, order, out)``       dexpinv truncated at ``order`` (0: closed form);
* ``chart_monitor(y, params)`` -> (gap, rate²) and ``has_chart_monitor``: what the chart guard tests;
* ``n_state``, ``dim``, ``parts`` (sub-flow names in part-index order) and ``params``.

The executors are the same algorithms as the numpy ones in this package — a splitting plan
walked entry by entry (STYLE.md: "the executor only walks the plan"), and the RKMK stage loop
of Munthe-Kaas (BIT 38 (1998) 92–111) for any explicit Butcher tableau — compiled with the
kernels inlined, one state at a time, and run in parallel over the batch with ``prange``
(ensembles) or serially for a single trajectory (no thread pool).

They take the time grid as a description (stretches of equal steps, each ending with its
shortened last step, see the comment above ``_SUBFLOW``), never as arrays of step times, and
write the saved states into a preallocated (n_save, batch, n_state) array: memory is
O(saved states), and one solve() is one launch (``LAUNCHES`` counts them).

One executor is compiled per kernel set and flavour, cached on disk by numba (see the comment
above ``_SUBFLOW``), and kept for the process.

:func:`solve_fast_path` is what ``integrators.solve`` calls first (``solve(compiled=False)`` skips it): for a
model whose ``kernels`` attribute is not None, fixed-step splittings, compositions and RKMK
methods run here, with the same grid, saves, chart guard, statuses and messages as the numpy
driver ``solver._run_fixed`` (tests/integrators/test_compiled.py compares the two paths).

Failures come back as data, never as exceptions from inside compiled code: ``fail_step[b]`` is
the first step after which trajectory ``b`` held a NaN or inf (−1 if none); its later save slots
are NaN and the states saved before are kept (``solve`` turns this into ``status='diverged'``).
"""

from __future__ import annotations

import hashlib
import math
import time
import types
from dataclasses import dataclass

import numba
import numpy as np
from numba import njit, prange

from . import runs as R
from ._kernel_cache import fingerprint as _fingerprint
from .compiled_adaptive import CHART, DONE, ENERGY as _A_ENERGY, MAX_STEPS, UNDERFLOW, run_adaptive_rkmk
from .solution import Status
from .cartesian import CartesianPlanStepper
from .splitting import PlanStepper

__all__ = ["CompiledRun", "Grid", "run_splitting", "run_rkmk", "execute", "executor", "plan_arrays", "save_steps",
           "solve_fast_path", "LAUNCHES", "OK", "DIVERGED", "CHART_SINGULAR"]


def save_steps(n_steps, save_every):
    """Steps at which the executors save: multiples of ``save_every`` and the last step."""
    s = list(range(0, n_steps + 1, save_every))
    if s[-1] != n_steps:
        s.append(n_steps)
    return np.array(s, dtype=np.int64)


def plan_arrays(kern, plan):
    """``((part_name, fraction_of_h), ...)`` -> (int64 part indices, float64 fractions) for ``kern``."""
    index = {p: i for i, p in enumerate(kern.parts + getattr(kern, "extra_parts", ()))}
    try:
        parts = np.array([index[name] for name, _ in plan], dtype=np.int64)
    except KeyError as e:
        raise ValueError(
            f"the splitting plan names sub-flow {e.args[0]!r}, but the compiled kernels of "
            f"{kern.name} have only {list(index)}"
        ) from None
    return parts, np.array([float(f) for _, f in plan], dtype=np.float64)


# -- executors ----------------------------------------------------------------------------------
# The executors are written once, below, as templates that call the kernels through the
# module-level names _SUBFLOW, _GENERATOR, _EXP_ACT, _DEXPINV and _DIM.  `_specialise` makes a
# copy of a template whose globals bind those names to one kernel set and compiles it; numba
# freezes global functions and ints at compile time, so the kernels are inlined.
#
# Why not a closure: numba keys its disk cache on the pickled closure cells, and a dispatcher
# pickles with a per-process id, so a closure over kernels is recompiled (seconds) in every
# process.  A template copy has no closure; it gets its own cache file through a qualname that
# names the kernel set and a hash of the kernels' source file, because numba's cache only
# watches the executor's own file (compiled.py) and would otherwise keep executors with stale
# kernels inlined after kernels.py changed.
#
# Layers: `_walk_splitting` / `_walk_rkmk` advance ONE trajectory over a range of steps of the
# grid; `_drive` runs a walk for every member of the batch (prange) and, for solve(), takes
# the ensemble back to the last step at which every member was good — all in one call, so a
# solve() launches its executor once.  `_drive` is compiled twice per (kernel set, method
# kind): with parallel=True for ensembles and without (prange is then range) for a single
# trajectory, which must not pay for starting numba's thread pool (~10 µs to ms under load).
#
# The grid is passed as a description, never as arrays of step times: stretch s has st_n[s]
# steps, all of size st_h[s] but the last, of size st_hl[s] (the shortened step that lands on
# the end of the stretch: t_end, or a save_at time), and st_save[s] != 0 saves the state at
# its end.  Global step g (1-based) saves when save_every > 0 and g % save_every == 0, when it
# ends a stretch with st_save set, or (save_last) when it is the last step of the run.
# bound per kernel set by _specialise
_SUBFLOW = _GENERATOR = _EXP_ACT = _STAGE_ACT = _DEXPINV = _MONITOR = _ENERGY = None
_DIM = 0
_RHS = None  # the flat rhs kernel, bound for the classical RK walk
_chart_check = None  # the compiled _chart_check_template of the kernel set, bound likewise
_energy_check = None  # the compiled _energy_check_template of the kernel set, bound likewise
_WALK = None  # the compiled walk (splitting or RKMK) of the kernel set, bound into _drive

_EXECUTORS = {}

#: exit codes of a trajectory (``CompiledRun.code``): ENERGY is the energy bound (``runs.EnergyWatch``)
OK, DIVERGED, CHART_SINGULAR, ENERGY = 0, 1, 2, 3

#: executor launches from Python, by flavour: a test counts them (one per solve() call, and the
#: serial flavour for a single trajectory)
LAUNCHES = {"serial": 0, "parallel": 0}


@njit(cache=True)
def _locate(st_n, g):
    """(stretch, local index) of 0-based step g of the grid (g may equal the step count)."""
    s = 0
    k = g
    while s < st_n.shape[0] and k >= st_n[s]:
        k -= st_n[s]
        s += 1
    return s, k


@njit(cache=True)
def _step_size(st_n, st_h, st_hl, s, k):
    """Size of local step k of stretch s (0.0 past the end of the grid)."""
    if s >= st_n.shape[0]:
        return 0.0
    return st_h[s] if k < st_n[s] - 1 else st_hl[s]


@njit(cache=True)
def _last_save(st_n, st_save, save_every, save0, g):
    """(step, slot) of the last state saved at or before grid point g; slot −1: none (the run
    starts from y0).  Only used to take an ensemble back to a good step after a failure."""
    if save_every > 0:  # save_every mode: point 0 (slot 0) and every save_every-th point
        j = (g // save_every) * save_every
        return j, g // save_every
    best_step, best_slot = 0, (0 if save0 else -1)
    count = 1 if save0 else 0
    cum = 0
    for s in range(st_n.shape[0]):
        cum += st_n[s]
        if cum > g:
            break
        if st_save[s] != 0:
            best_step, best_slot = cum, count
            count += 1
    return best_step, best_slot


# The four walks below share their outer loop (stretches, guard, saves) on purpose: folded into one
# walk calling a per-method step with its scratch, the rigid-body Strang step went from 128 to
# 234 ns (the fused-sub-flow fraction kept in a scratch array instead of a local, and every store
# into y then forcing the loop's numbers to be reloaded).  Keep each loop's state in locals.
def _walk_splitting_template(mi, mf, y, params, st_n, st_h, st_hl, st_save, g_from, g_to, save_every,
                             save_last, write, merge, guard, out, isave, prev, ginfo, eref, b):
    """Walk the plan (mi = part indices, mf = fractions of h) over grid steps g_from+1 .. g_to,
    advancing ``y`` in place; returns (failed step or −1, exit code, next save slot, guard's gap)."""
    m = mi.shape[0]
    n = y.shape[0]
    c_first = mf[0]
    c_last = mf[m - 1]
    s, k = _locate(st_n, g_from)
    # The last sub-flow of a step and the first of the next are the same flow when the plan
    # starts and ends with the same part (Strang, palindromic compositions).  Exact flows of
    # one Hamiltonian form a one-parameter group, φ_s ∘ φ_t = φ_{s+t}, so they are applied
    # as one call (FSAL-like), except where a state is saved, the run ends, or h changes (the
    # short last step of a stretch).  The guard reads the full state at every grid point, so
    # the caller turns merging off while it watches.
    pending = 0.0
    g = g_from
    nxt = (g_from // save_every + 1) * save_every if save_every > 0 else -1  # next save_every save
    # the energy bound (runs.EnergyWatch): after every guard[4]-th step and the last; locals, as nxt
    every_e = int(guard[4])
    echeck = every_e > 0
    enext = (g_from // every_e + 1) * every_e if echeck else -1
    while g < g_to:
        # one stretch: its numbers in locals, so the step loop reads nothing from the grid arrays
        # (stores into y could alias them, and would force reloads on every step)
        k_last = st_n[s] - 1
        h_s = st_h[s]
        h_l = st_hl[s]
        keep_end = write and st_save[s] != 0
        h_after = _step_size(st_n, st_h, st_hl, s + 1, 0)  # first step of the next stretch
        stop = min(k_last + 1, k + (g_to - g))
        for kk in range(k, stop):
            hk = h_s if kk < k_last else h_l
            if guard[0] > 0.0:
                st, prev = _chart_check(y, params, hk, prev, guard, ginfo, b)
                if st != 0:
                    return g + 1, st, isave, prev
            g += 1
            save = write and (g == nxt or (kk == k_last and keep_end) or (save_last and g == g_to))
            if g == nxt:
                nxt += save_every
            echk = echeck and (g == enext or g == g_to)  # the energy is checked after this step
            if g == enext:
                enext += every_e
            _PLAN_HEAD(mi, mf, y, (c_first + pending) * hk, hk, params)
            pending = 0.0
            if m > 1:
                # the next step has this h unless this one is the second-to-last or last of its stretch
                h_next = h_s if kk + 1 < k_last else (h_l if kk + 1 == k_last else h_after)
                if merge and not save and not echk and g < g_to and h_next == hk:  # a checked state is whole
                    pending = c_last
                else:
                    _PLAN_LAST(mi, mf, y, c_last * hk, params)
            if not _finite(y):
                return g, 1, isave, prev
            if echk and not _energy_check(y, params, eref, ginfo, b):
                return g, 3, isave, prev
            if save and isave < out.shape[0]:  # the caller sized out exactly; the test keeps memory safe
                for q in range(n):
                    out[isave, b, q] = y[q]
                isave += 1
        s += 1
        k = 0
    return -1, 0, isave, prev


# The sub-flows of one step of a splitting plan: all but the last (``_PLAN_HEAD``, the first
# with its time ``tau0``, which carries a merged sub-flow of the step before) and the last
# (``_PLAN_LAST``).  Generic: read from the plan arrays (mi, mf).  A plan of at most
# ``UNROLL_MAX`` entries, run for a single trajectory, gets its own copy of the walk with the
# part indices and fractions bound as compile-time constants (``_unrolled_head_template``):
# numba freezes them, each sub-flow call is inlined with its branch resolved, and the state
# stays in registers across the sub-flows — the Riemann-ellipsoid Strang step drops from ~1.7x
# to ~1.15x a hand-fused kernel of the same step (validation/benchmarks/run.py).  Longer plans
# (the high-order compositions) walk the arrays: their copies would cost seconds of compilation
# each, for a dispatch that is a small fraction of their step; so do ensembles, unless the run is
# long enough to pay for one more copy (``ENSEMBLE_UNROLL_WORK``; the lanes' copies below).
def _generic_head_template(mi, mf, y, tau0, hk, params):
    _SUBFLOW(mi[0], y, tau0, params)
    for e in range(1, mi.shape[0] - 1):
        _SUBFLOW(mi[e], y, mf[e] * hk, params)


def _generic_last_template(mi, mf, y, tau, params):
    _SUBFLOW(mi[mi.shape[0] - 1], y, tau, params)


UNROLL_MAX = 24
_PLAN_M = 0  # bound per plan: the number of entries, then part _Pe and fraction _Ce of entry e
_P0 = 0
_C0 = 0.0
_P1 = 0
_C1 = 0.0
_P2 = 0
_C2 = 0.0
_P3 = 0
_C3 = 0.0
_P4 = 0
_C4 = 0.0
_P5 = 0
_C5 = 0.0
_P6 = 0
_C6 = 0.0
_P7 = 0
_C7 = 0.0
_P8 = 0
_C8 = 0.0
_P9 = 0
_C9 = 0.0
_P10 = 0
_C10 = 0.0
_P11 = 0
_C11 = 0.0
_P12 = 0
_C12 = 0.0
_P13 = 0
_C13 = 0.0
_P14 = 0
_C14 = 0.0
_P15 = 0
_C15 = 0.0
_P16 = 0
_C16 = 0.0
_P17 = 0
_C17 = 0.0
_P18 = 0
_C18 = 0.0
_P19 = 0
_C19 = 0.0
_P20 = 0
_C20 = 0.0
_P21 = 0
_C21 = 0.0
_P22 = 0
_C22 = 0.0
_P23 = 0
_C23 = 0.0


def _unrolled_head_template(mi, mf, y, tau0, hk, params):
    _SUBFLOW(_P0, y, tau0, params)
    if _PLAN_M > 2:
        _SUBFLOW(_P1, y, _C1 * hk, params)
    if _PLAN_M > 3:
        _SUBFLOW(_P2, y, _C2 * hk, params)
    if _PLAN_M > 4:
        _SUBFLOW(_P3, y, _C3 * hk, params)
    if _PLAN_M > 5:
        _SUBFLOW(_P4, y, _C4 * hk, params)
    if _PLAN_M > 6:
        _SUBFLOW(_P5, y, _C5 * hk, params)
    if _PLAN_M > 7:
        _SUBFLOW(_P6, y, _C6 * hk, params)
    if _PLAN_M > 8:
        _SUBFLOW(_P7, y, _C7 * hk, params)
    if _PLAN_M > 9:
        _SUBFLOW(_P8, y, _C8 * hk, params)
    if _PLAN_M > 10:
        _SUBFLOW(_P9, y, _C9 * hk, params)
    if _PLAN_M > 11:
        _SUBFLOW(_P10, y, _C10 * hk, params)
    if _PLAN_M > 12:
        _SUBFLOW(_P11, y, _C11 * hk, params)
    if _PLAN_M > 13:
        _SUBFLOW(_P12, y, _C12 * hk, params)
    if _PLAN_M > 14:
        _SUBFLOW(_P13, y, _C13 * hk, params)
    if _PLAN_M > 15:
        _SUBFLOW(_P14, y, _C14 * hk, params)
    if _PLAN_M > 16:
        _SUBFLOW(_P15, y, _C15 * hk, params)
    if _PLAN_M > 17:
        _SUBFLOW(_P16, y, _C16 * hk, params)
    if _PLAN_M > 18:
        _SUBFLOW(_P17, y, _C17 * hk, params)
    if _PLAN_M > 19:
        _SUBFLOW(_P18, y, _C18 * hk, params)
    if _PLAN_M > 20:
        _SUBFLOW(_P19, y, _C19 * hk, params)
    if _PLAN_M > 21:
        _SUBFLOW(_P20, y, _C20 * hk, params)
    if _PLAN_M > 22:
        _SUBFLOW(_P21, y, _C21 * hk, params)
    if _PLAN_M > 23:
        _SUBFLOW(_P22, y, _C22 * hk, params)


def _unrolled_last_template(mi, mf, y, tau, params):
    _SUBFLOW(_PLAST, y, tau, params)


_PLAST = 0
_PLAN_HEAD = _PLAN_LAST = None  # bound per kernel set (generic) or per plan (unrolled)


def _walk_rkmk_template(mi, mf, y, params, st_n, st_h, st_hl, st_save, g_from, g_to, save_every,
                        save_last, write, merge, guard, out, isave, prev, ginfo, eref, b):
    """RKMK over grid steps g_from+1 .. g_to: mi = (dexpinv order, stages s), mf = (a row-major
    s×s, b); same contract as the splitting walk (``merge`` is unused)."""
    order = mi[0]
    ns = mi[1]
    n = y.shape[0]
    yi = np.empty(n)
    K = np.empty((ns, _DIM))
    u = np.empty(_DIM)
    f = np.empty(_DIM)
    gg = np.empty(_DIM)  # rows of K are filled by copy: a view K[i] per stage costs refcounting
    s, k = _locate(st_n, g_from)
    g = g_from
    nxt = (g_from // save_every + 1) * save_every if save_every > 0 else -1  # next save_every save
    # the energy bound (runs.EnergyWatch): after every guard[4]-th step and the last; locals, as nxt
    every_e = int(guard[4])
    echeck = every_e > 0
    enext = (g_from // every_e + 1) * every_e if echeck else -1
    while g < g_to:
        k_last = st_n[s] - 1  # one stretch, its numbers in locals (see the splitting walk)
        h_s = st_h[s]
        h_l = st_hl[s]
        keep_end = write and st_save[s] != 0
        stop = min(k_last + 1, k + (g_to - g))
        for kk in range(k, stop):
            h = h_s if kk < k_last else h_l
            if guard[0] > 0.0:
                st, prev = _chart_check(y, params, h, prev, guard, ginfo, b)
                if st != 0:
                    return g + 1, st, isave, prev
            g += 1
            save = write and (g == nxt or (kk == k_last and keep_end) or (save_last and g == g_to))
            if g == nxt:
                nxt += save_every
            echk = echeck and (g == enext or g == g_to)  # the energy is checked after this step
            if g == enext:
                enext += every_e
            # RKMK (Munthe-Kaas 1998): u_i = h Σ_j a_ij k_j, k_i = dexpinv_{u_i} f(exp(u_i)·y),
            # y ← exp(h Σ_j b_j k_j)·y.  Stage 0 of an explicit tableau has u_0 = 0, where
            # exp(0)·y = y and dexpinv_0 = id.
            _GENERATOR(y, params, f)
            for q in range(_DIM):
                K[0, q] = f[q]
            for i in range(1, ns):
                for q in range(_DIM):
                    acc = 0.0
                    for j in range(i):
                        acc += mf[i * ns + j] * K[j, q]
                    u[q] = h * acc
                _STAGE_ACT(u, y, yi)  # exp(u_i)·y on the blocks f reads: the frames are not needed
                _GENERATOR(yi, params, f)
                _DEXPINV(u, f, order, gg)
                for q in range(_DIM):
                    K[i, q] = gg[q]
            for q in range(_DIM):
                acc = 0.0
                for j in range(ns):
                    acc += mf[ns * ns + j] * K[j, q]
                u[q] = h * acc
            _EXP_ACT(u, y, y)
            if not _finite(y):
                return g, 1, isave, prev
            if echk and not _energy_check(y, params, eref, ginfo, b):
                return g, 3, isave, prev
            if save and isave < out.shape[0]:  # the caller sized out exactly; the test keeps memory safe
                for q in range(n):
                    out[isave, b, q] = y[q]
                isave += 1
        s += 1
        k = 0
    return -1, 0, isave, prev


def _walk_expprod_template(mi, mf, y, params, st_n, st_h, st_hl, st_save, g_from, g_to, save_every,
                           save_last, write, merge, guard, out, isave, prev, ginfo, eref, b):
    """Exponential-product Lie-group methods (Crouch–Grossman, J. Nonlinear Sci. 3 (1993);
    commutator-free CF4, Celledoni–Marthinsen–Owren, FGCS 19 (2003)): stage i applies its
    exponentials exp(h Σ_j e_j F_j), in order, to y_n and evaluates F_i = f(Y_i); the update applies
    its exponentials to y_n.  mi = (s, number of exponentials of stage 0 … s−1, of the update),
    mf = their coefficient rows (length s each) in that order.  Same contract as the splitting walk."""
    ns = mi[0]
    n = y.shape[0]
    yi = np.empty(n)
    F = np.empty((ns, _DIM))
    u = np.empty(_DIM)
    f = np.empty(_DIM)
    s, k = _locate(st_n, g_from)
    g = g_from
    nxt = (g_from // save_every + 1) * save_every if save_every > 0 else -1
    # the energy bound (runs.EnergyWatch): after every guard[4]-th step and the last; locals, as nxt
    every_e = int(guard[4])
    echeck = every_e > 0
    enext = (g_from // every_e + 1) * every_e if echeck else -1
    while g < g_to:
        k_last = st_n[s] - 1
        h_s = st_h[s]
        h_l = st_hl[s]
        keep_end = write and st_save[s] != 0
        stop = min(k_last + 1, k + (g_to - g))
        for kk in range(k, stop):
            h = h_s if kk < k_last else h_l
            if guard[0] > 0.0:
                st, prev = _chart_check(y, params, h, prev, guard, ginfo, b)
                if st != 0:
                    return g + 1, st, isave, prev
            g += 1
            save = write and (g == nxt or (kk == k_last and keep_end) or (save_last and g == g_to))
            if g == nxt:
                nxt += save_every
            echk = echeck and (g == enext or g == g_to)  # the energy is checked after this step
            if g == enext:
                enext += every_e
            row = 0
            for i in range(ns):
                ne = mi[1 + i]
                if ne == 0:
                    _GENERATOR(y, params, f)
                else:
                    for q in range(n):
                        yi[q] = y[q]
                    for e in range(ne):
                        for q in range(_DIM):
                            acc = 0.0
                            for j in range(i):
                                acc += mf[(row + e) * ns + j] * F[j, q]
                            u[q] = h * acc
                        _STAGE_ACT(u, yi, yi)  # the stage states need only the blocks f reads
                    row += ne
                    _GENERATOR(yi, params, f)
                for q in range(_DIM):
                    F[i, q] = f[q]
            for e in range(mi[1 + ns]):
                for q in range(_DIM):
                    acc = 0.0
                    for j in range(ns):
                        acc += mf[(row + e) * ns + j] * F[j, q]
                    u[q] = h * acc
                _EXP_ACT(u, y, y)
            if not _finite(y):
                return g, 1, isave, prev
            if echk and not _energy_check(y, params, eref, ginfo, b):
                return g, 3, isave, prev
            if save and isave < out.shape[0]:
                for q in range(n):
                    out[isave, b, q] = y[q]
                isave += 1
        s += 1
        k = 0
    return -1, 0, isave, prev


def _walk_rk_template(mi, mf, y, params, st_n, st_h, st_hl, st_save, g_from, g_to, save_every,
                      save_last, write, merge, guard, out, isave, prev, ginfo, eref, b):
    """Classical explicit Runge–Kutta on the flat ODE ẏ = rhs(y) (the baseline; R and S as
    9-vectors, so they leave SO(3) by O(h^p) per step): mi = (s,), mf = (a row-major s×s, b).
    Same contract as the splitting walk."""
    ns = mi[0]
    n = y.shape[0]
    yi = np.empty(n)
    Kr = np.empty((ns, n))
    f = np.empty(n)
    s, k = _locate(st_n, g_from)
    g = g_from
    nxt = (g_from // save_every + 1) * save_every if save_every > 0 else -1
    # the energy bound (runs.EnergyWatch): after every guard[4]-th step and the last; locals, as nxt
    every_e = int(guard[4])
    echeck = every_e > 0
    enext = (g_from // every_e + 1) * every_e if echeck else -1
    while g < g_to:
        k_last = st_n[s] - 1
        h_s = st_h[s]
        h_l = st_hl[s]
        keep_end = write and st_save[s] != 0
        stop = min(k_last + 1, k + (g_to - g))
        for kk in range(k, stop):
            h = h_s if kk < k_last else h_l
            if guard[0] > 0.0:
                st, prev = _chart_check(y, params, h, prev, guard, ginfo, b)
                if st != 0:
                    return g + 1, st, isave, prev
            g += 1
            save = write and (g == nxt or (kk == k_last and keep_end) or (save_last and g == g_to))
            if g == nxt:
                nxt += save_every
            echk = echeck and (g == enext or g == g_to)  # the energy is checked after this step
            if g == enext:
                enext += every_e
            for i in range(ns):
                for q in range(n):
                    acc = 0.0
                    for j in range(i):
                        acc += mf[i * ns + j] * Kr[j, q]
                    yi[q] = y[q] + h * acc
                _RHS(yi, params, f)
                for q in range(n):
                    Kr[i, q] = f[q]
            for q in range(n):
                acc = 0.0
                for j in range(ns):
                    acc += mf[ns * ns + j] * Kr[j, q]
                y[q] += h * acc
            if not _finite(y):
                return g, 1, isave, prev
            if echk and not _energy_check(y, params, eref, ginfo, b):
                return g, 3, isave, prev
            if save and isave < out.shape[0]:
                for q in range(n):
                    out[isave, b, q] = y[q]
                isave += 1
        s += 1
        k = 0
    return -1, 0, isave, prev


def _drive_template(mi, mf, y0, params, st_n, st_h, st_hl, st_save, n_limit, save_every, save0, save_last,
                    merge, guard, fixup, out, fail, code, last, gprev, ginfo, eref):
    """Run ``n_limit`` grid steps for every member of the batch ``y0`` (nb, n), saving into the
    preallocated ``out`` (n_save, nb, n): slots after a member's failure are NaN.

    ``fixup``: the ensemble stops at its earliest failing step (solve()'s semantics), so every
    member is taken back to the step before it — from its last saved state at or before that
    step, re-walked without saving — and ``last`` holds that state; otherwise ``last`` is the
    state at which each member stopped.  Returns the earliest failing step (−1: none failed).
    """
    nb, n = y0.shape
    n_save = out.shape[0]
    for b in prange(nb):
        y = y0[b].copy()
        isave = 0
        if save0:
            for q in range(n):
                out[0, b, q] = y[q]
            isave = 1
        failed, status, isave, prev = _WALK(mi, mf, y, params, st_n, st_h, st_hl, st_save, 0, n_limit, save_every,
                                            save_last, True, merge, guard, out, isave, gprev[b], ginfo, eref, b)
        for r in range(isave, n_save):
            for q in range(n):
                out[r, b, q] = np.nan
        for q in range(n):
            last[b, q] = y[q]
        fail[b] = failed
        code[b] = status
        gprev[b] = prev
    return _FINISH(mi, mf, y0, params, st_n, st_h, st_hl, st_save, save_every, save0, merge, fixup, out, fail,
                   last, ginfo, eref)


def _drive_lanes_template(mi, mf, y0, params, st_n, st_h, st_hl, st_save, n_limit, save_every, save0, save_last,
                          merge, guard, fixup, out, fail, code, last, gprev, ginfo, eref):
    """``_drive_template`` for a splitting plan walked in lock-step (``_walk_splitting_lanes_template``):
    the batch in tiles of ``_LANES`` members, the tiles in parallel; same arguments and results."""
    nb, n = y0.shape
    n_save = out.shape[0]
    for t in prange((nb + _LANES - 1) // _LANES):
        b0 = t * _LANES
        T = np.zeros((_LANES, n))
        live = np.zeros(_LANES, dtype=np.bool_)
        isv = np.zeros(_LANES, dtype=np.int64)
        fl = np.full(_LANES, -1, dtype=np.int64)
        cd = np.zeros(_LANES, dtype=np.int64)
        for w in range(min(_LANES, nb - b0)):
            b = b0 + w
            live[w] = True
            for q in range(n):
                T[w, q] = y0[b, q]
            if save0:
                for q in range(n):
                    out[0, b, q] = y0[b, q]
                isv[w] = 1
        _WALK_LANES(mi, mf, T, live, params, st_n, st_h, st_hl, st_save, 0, n_limit, save_every, save_last, True,
                    merge, guard, out, isv, ginfo, eref, b0, fl, cd)
        for w in range(min(_LANES, nb - b0)):
            b = b0 + w
            for r in range(isv[w], n_save):
                for q in range(n):
                    out[r, b, q] = np.nan
            for q in range(n):
                last[b, q] = T[w, q]
            fail[b] = fl[w]
            code[b] = cd[w]  # (gprev stays as given: tiled kernel sets have no chart guard, see lanes_for)
    return _FINISH(mi, mf, y0, params, st_n, st_h, st_hl, st_save, save_every, save0, merge, fixup, out, fail,
                   last, ginfo, eref)


def _finish_template(mi, mf, y0, params, st_n, st_h, st_hl, st_save, save_every, save0, merge, fixup, out, fail,
                     last, ginfo, eref):
    """The earliest failing step of the batch (−1: none); with ``fixup``, every member taken back
    to the step before it (see ``_drive_template``), re-walked one member at a time."""
    nb, n = y0.shape
    jf = -1
    for b in range(nb):
        if fail[b] >= 0 and (jf < 0 or fail[b] < jf):
            jf = fail[b]
    if fixup:
        if jf > 0:
            good = jf - 1
            off = np.zeros(5)  # the guards are off for the re-walk: every step of it was accepted
            for b in prange(nb):
                g0, slot = _last_save(st_n, st_save, save_every, save0, good)
                y = y0[b].copy() if slot < 0 else out[slot, b].copy()
                if g0 < good:
                    _WALK(mi, mf, y, params, st_n, st_h, st_hl, st_save, g0, good, save_every, False, False, merge,
                          off, out, 0, -1.0, ginfo, eref, b)
                for q in range(n):
                    last[b, q] = y[q]
    return jf


@njit(cache=True, error_model="numpy")
def _finite(y):
    # no early exit: |y_q| < inf is false for NaN and ±inf, and the AND over the state is a
    # branch-free reduction that LLVM vectorises (~20 ns less per step than testing each entry)
    ok = True
    for q in range(y.shape[0]):
        ok &= abs(y[q]) < np.inf
    return ok


def _chart_check_template(y, params, h, prev, guard, ginfo, b):
    """The test of the model's step guard (``liegauge._chart.ChartGuard.check``) for a fixed step h, on one trajectory.

    guard = (on, MIN_GAP, MAX_ROTATION_PER_STEP, MAX_GAP_CLOSING_PER_STEP); prev < 0: no previous
    gap yet.  Returns (code, new prev); on a refusal ginfo[b] = (gap, prev, rate).
    """
    gap, rate2 = _MONITOR(y, params)  # the rate squared: no square root on the path of every step
    if not np.isfinite(gap):
        return 0, prev  # the NaN check reports it (and, as in ChartGuard, prev is not updated)
    lim = guard[2] / h  # rate·h > MAX_ROT ⇔ rate² > (MAX_ROT/h)² for h > 0
    bad = gap < guard[1] or rate2 > lim * lim or (prev >= 0.0 and prev - gap > guard[3] * gap)
    if bad:
        ginfo[b, 0] = gap
        ginfo[b, 1] = prev
        ginfo[b, 2] = math.sqrt(rate2)
        return 2, gap
    return 0, gap


def _energy_check_template(y, params, eref, ginfo, b):
    """The test of ``runs.EnergyWatch.check`` on one trajectory: |E − E0| ≤ allowed with
    eref[b] = (E0, allowed) and E the kernel set's ``energy`` (the kernel behind ``model.energy``);
    on a failure ginfo[b, 0] = E.  A NaN energy fails."""
    E = _ENERGY(y, params)
    if abs(E - eref[b, 0]) <= eref[b, 1]:
        return True
    ginfo[b, 0] = E
    return False


# Ensembles walk a splitting plan in lock-step: the members of a tile of ``_LANES`` rows advance
# one sub-flow at a time (every lane through entry e, then every lane through entry e + 1), the
# same kernel called on each row.  The lanes are independent chains of arithmetic, so the CPU
# overlaps one member's sub-flow with the next one's (a single trajectory's step is one long
# dependency chain); numba cannot vectorise across lanes (the sub-flows call scalar libm sin/cos,
# no SVML with llvmlite's wheels), so the gain is instruction-level, not SIMD.  On one core
# (validation/benchmarks/ensembles.py --per-step) the rigid body's member-step falls from 1.2x to
# ~0.75x the single-trajectory step.  The walk is _walk_splitting_template's, with each member's
# NaN test, energy test and saves applied per lane; a failed lane drops out (live[w]) and keeps the
# state at which it stopped, as a failed single walk does.  Kernel sets with a chart monitor are
# never tiled (lanes_for), so this walk has no chart guard (``guard[0]`` is 0 here).
def _walk_splitting_lanes_template(mi, mf, T, live, params, st_n, st_h, st_hl, st_save, g_from, g_to,
                                   save_every, save_last, write, merge, guard, out, isave, ginfo, eref, b0,
                                   fail, code):
    """Walk the plan over grid steps g_from+1 .. g_to for the tile T (lanes, n): row w is member
    b0 + w, walked while live[w]; per lane, on return, fail[w]/code[w]/isave[w] are what
    ``_walk_splitting_template`` returns for that member (fail −1: it did not fail; no chart guard
    here, see ``lanes_for``)."""
    m = mi.shape[0]
    nw, n = T.shape
    c_first = mf[0]
    c_last = mf[m - 1]
    s, k = _locate(st_n, g_from)
    pending = 0.0  # the merged end sub-flow (see _walk_splitting_template): one for all lanes
    g = g_from
    nxt = (g_from // save_every + 1) * save_every if save_every > 0 else -1
    every_e = int(guard[4])
    echeck = every_e > 0
    enext = (g_from // every_e + 1) * every_e if echeck else -1
    alive = 0
    for w in range(nw):
        if live[w]:
            alive += 1
    while g < g_to and alive > 0:
        k_last = st_n[s] - 1
        h_s = st_h[s]
        h_l = st_hl[s]
        keep_end = write and st_save[s] != 0
        h_after = _step_size(st_n, st_h, st_hl, s + 1, 0)
        stop = min(k_last + 1, k + (g_to - g))
        for kk in range(k, stop):
            hk = h_s if kk < k_last else h_l
            g += 1
            save = write and (g == nxt or (kk == k_last and keep_end) or (save_last and g == g_to))
            if g == nxt:
                nxt += save_every
            echk = echeck and (g == enext or g == g_to)
            if g == enext:
                enext += every_e
            _LANES_HEAD(mi, mf, T, live, (c_first + pending) * hk, hk, params)
            pending = 0.0
            if m > 1:
                h_next = h_s if kk + 1 < k_last else (h_l if kk + 1 == k_last else h_after)
                if merge and not save and not echk and g < g_to and h_next == hk:
                    pending = c_last
                else:
                    _LANES_LAST(mi, mf, T, live, c_last * hk, params)
            for w in range(nw):
                if live[w]:
                    if not _finite(T[w]):
                        fail[w] = g
                        code[w] = 1
                        live[w] = False
                        alive -= 1
                    elif echk and not _energy_check(T[w], params, eref, ginfo, b0 + w):
                        fail[w] = g
                        code[w] = 3
                        live[w] = False
                        alive -= 1
                    elif save and isave[w] < out.shape[0]:
                        for q in range(n):
                            out[isave[w], b0 + w, q] = T[w, q]
                        isave[w] += 1
            if alive == 0:
                return
        s += 1
        k = 0


def _lanes_entry_template(p, T, live, tau, params):
    """One plan entry (sub-flow ``p`` for time ``tau``) on every live lane of the tile (inlined
    into the heads below at numba's IR level, so an unrolled head's ``p`` is a constant)."""
    for w in range(_LANES):
        if live[w]:
            _SUBFLOW(p, T[w], tau, params)


def _generic_lanes_head_template(mi, mf, T, live, tau0, hk, params):
    _ENTRY(mi[0], T, live, tau0, params)
    for e in range(1, mi.shape[0] - 1):
        _ENTRY(mi[e], T, live, mf[e] * hk, params)


def _generic_lanes_last_template(mi, mf, T, live, tau, params):
    _ENTRY(mi[mi.shape[0] - 1], T, live, tau, params)


def _unrolled_lanes_head_template(mi, mf, T, live, tau0, hk, params):
    _ENTRY(_P0, T, live, tau0, params)
    if _PLAN_M > 2:
        _ENTRY(_P1, T, live, _C1 * hk, params)
    if _PLAN_M > 3:
        _ENTRY(_P2, T, live, _C2 * hk, params)
    if _PLAN_M > 4:
        _ENTRY(_P3, T, live, _C3 * hk, params)
    if _PLAN_M > 5:
        _ENTRY(_P4, T, live, _C4 * hk, params)
    if _PLAN_M > 6:
        _ENTRY(_P5, T, live, _C5 * hk, params)
    if _PLAN_M > 7:
        _ENTRY(_P6, T, live, _C6 * hk, params)
    if _PLAN_M > 8:
        _ENTRY(_P7, T, live, _C7 * hk, params)
    if _PLAN_M > 9:
        _ENTRY(_P8, T, live, _C8 * hk, params)
    if _PLAN_M > 10:
        _ENTRY(_P9, T, live, _C9 * hk, params)
    if _PLAN_M > 11:
        _ENTRY(_P10, T, live, _C10 * hk, params)
    if _PLAN_M > 12:
        _ENTRY(_P11, T, live, _C11 * hk, params)
    if _PLAN_M > 13:
        _ENTRY(_P12, T, live, _C12 * hk, params)
    if _PLAN_M > 14:
        _ENTRY(_P13, T, live, _C13 * hk, params)
    if _PLAN_M > 15:
        _ENTRY(_P14, T, live, _C14 * hk, params)
    if _PLAN_M > 16:
        _ENTRY(_P15, T, live, _C15 * hk, params)
    if _PLAN_M > 17:
        _ENTRY(_P16, T, live, _C16 * hk, params)
    if _PLAN_M > 18:
        _ENTRY(_P17, T, live, _C17 * hk, params)
    if _PLAN_M > 19:
        _ENTRY(_P18, T, live, _C18 * hk, params)
    if _PLAN_M > 20:
        _ENTRY(_P19, T, live, _C19 * hk, params)
    if _PLAN_M > 21:
        _ENTRY(_P20, T, live, _C20 * hk, params)
    if _PLAN_M > 22:
        _ENTRY(_P21, T, live, _C21 * hk, params)
    if _PLAN_M > 23:
        _ENTRY(_P22, T, live, _C22 * hk, params)


def _unrolled_lanes_last_template(mi, mf, T, live, tau, params):
    _ENTRY(_PLAST, T, live, tau, params)


_LANES = 1  # bound per kernel set: the rows of an ensemble tile (lanes_for)
_ENTRY = _LANES_HEAD = _LANES_LAST = _WALK_LANES = _FINISH = None


_LANE_HEADS = (_generic_lanes_head_template, _generic_lanes_last_template, _unrolled_lanes_head_template,
               _unrolled_lanes_last_template)

#: sub-flow calls (members × steps × plan entries) from which an ensemble's launch gets the
#: unrolled copy of its plan: about a second of work or more, against a few seconds of compiling
#: (once per machine: numba's disk cache keeps it)
ENSEMBLE_UNROLL_WORK = 2 * 10**7


def lanes_for(kern):
    """The rows of an ensemble tile for the kernel set ``kern`` (see ``_walk_splitting_lanes_template``):
    8 for states of at most 16 numbers without a chart monitor (the rigid body), else 1 (one member at
    a time: the ellipsoids' larger states gained nothing from tiles, and the tiled walk has no chart guard)."""
    return 8 if kern.n_state <= 16 and not kern.has_chart_monitor else 1


_WALKS = {"splitting": _walk_splitting_template, "rkmk": _walk_rkmk_template,
          "expprod": _walk_expprod_template, "rk": _walk_rk_template}


def _specialise(template, kern, parallel=False, walk=None, plan=None):
    """The compiled copy of ``template`` with the kernels of ``kern`` bound (cached per process
    and on disk); ``walk`` ("splitting" or "rkmk") binds the walk into ``_drive_template``;
    ``plan`` = (part indices, fractions) of a short splitting plan binds it as constants into the
    splitting walk (see ``_unrolled_head_template``)."""
    key = (template.__name__, walk, parallel, plan, kern.name, id(kern.subflow), id(kern.generator),
           id(kern.exp_act), id(kern.stage_act), id(kern.dexpinv), id(kern.chart_monitor), id(kern.energy))
    ex = _EXECUTORS.get(key)
    if ex is not None:
        return ex
    binds = dict(_SUBFLOW=kern.subflow, _GENERATOR=kern.generator, _EXP_ACT=kern.exp_act,
                 _STAGE_ACT=kern.stage_act or kern.exp_act, _DEXPINV=kern.dexpinv, _MONITOR=kern.chart_monitor,
                 _ENERGY=kern.energy, _DIM=int(kern.dim))
    if getattr(kern, "rhs", None) is not None:
        binds["_RHS"] = kern.rhs
    if template not in (_chart_check_template, _energy_check_template):
        binds["_chart_check"] = _specialise(_chart_check_template, kern)
        binds["_energy_check"] = _specialise(_energy_check_template, kern)
    binds["_LANES"] = lanes_for(kern)
    lanes = template is _drive_lanes_template
    if walk is not None:
        binds["_WALK"] = _specialise(_WALKS[walk], kern, plan=plan if walk == "splitting" and not lanes else None)
        # the end of a run (earliest failure, fix-up re-walk): the walk bound above, or for a tiled
        # ensemble the generic one-member walk (a re-walk after a failure does not need the unrolled copy)
        if template in (_drive_template, _drive_lanes_template):
            binds["_FINISH"] = _specialise(_finish_template, kern, parallel, walk, None if lanes else plan)
    if lanes:
        binds["_WALK_LANES"] = _specialise(_walk_splitting_lanes_template, kern, plan=plan)
    if template is _walk_splitting_template:
        head, last = ((_unrolled_head_template, _unrolled_last_template) if plan is not None
                      else (_generic_head_template, _generic_last_template))
        binds["_PLAN_HEAD"] = _specialise(head, kern, plan=plan)
        binds["_PLAN_LAST"] = _specialise(last, kern, plan=plan)
    if template is _walk_splitting_lanes_template:
        head, last = ((_unrolled_lanes_head_template, _unrolled_lanes_last_template) if plan is not None
                      else (_generic_lanes_head_template, _generic_lanes_last_template))
        binds["_LANES_HEAD"] = _specialise(head, kern, plan=plan)
        binds["_LANES_LAST"] = _specialise(last, kern, plan=plan)
    if template in _LANE_HEADS:
        binds["_ENTRY"] = _specialise(_lanes_entry_template, kern)
    if template in (_unrolled_head_template, _unrolled_last_template, _unrolled_lanes_head_template,
                    _unrolled_lanes_last_template):
        parts, fracs = plan
        binds.update(_PLAN_M=len(parts), _PLAST=int(parts[-1]))
        for e, (p_, c_) in enumerate(zip(parts, fracs)):
            binds[f"_P{e}"], binds[f"_C{e}"] = int(p_), float(c_)
    g = dict(template.__globals__)
    g.update(binds)
    fn = types.FunctionType(template.__code__, g, template.__name__)
    safe = "".join(ch if ch.isalnum() else "_" for ch in kern.name)
    flavour = f"_{walk}{'_par' if parallel else ''}" if walk else ""
    if plan is not None:  # the disk cache knows a copy by its name only: the name carries the plan
        flavour += "_plan" + hashlib.sha256(repr(plan).encode()).hexdigest()[:12]
    fn.__qualname__ = f"{template.__name__}{flavour}__{safe}_{_fingerprint(kern)}"
    fn.__module__ = template.__module__
    fn.__doc__ = template.__doc__
    # kernel sets recompiled with a user's functions (numba Custom potentials) are never cached on
    # disk: their names are not keys of the user's code, and another process could load them
    cache = bool(getattr(kern, "cacheable", True))
    # the lane entry is inlined at numba's IR level into the heads (its part index a constant there)
    opts = dict(inline="always") if template is _lanes_entry_template else {}
    try:
        ex = njit(parallel=parallel, error_model="numpy", cache=cache, **opts)(fn)
    except Exception:  # pragma: no cover - an unwritable cache directory only costs compile time
        ex = njit(parallel=parallel, error_model="numpy", **opts)(fn)
    _EXECUTORS[key] = ex
    return ex


#: (id(kernel set), walk, parallel) -> (kernel set, executor): the lookup on solve()'s path
#: (hashing a KernelSet hashes all its fields; its identity is enough, and is kept alive here)
_BY_SET = {}


def executor(kern, walk, parallel, plan=None):
    """The compiled driver of ``kern`` for ``walk`` ("splitting" or "rkmk"), parallel over the
    batch or serial (for a single trajectory: no thread pool); ``plan`` (see ``plan_key``) gives a
    short splitting plan its own unrolled copy."""
    kset = getattr(kern, "set", kern)
    hit = _BY_SET.get((id(kset), walk, parallel, plan))
    if hit is not None and hit[0] is kset:
        return hit[1]
    # an ensemble walks a splitting plan in lock-step tiles (_walk_splitting_lanes_template)
    template = _drive_lanes_template if parallel and walk == "splitting" and lanes_for(kset) > 1 else _drive_template
    ex = _specialise(template, kset, parallel, walk, plan)
    _BY_SET[(id(kset), walk, parallel, plan)] = (kset, ex)
    return ex


def plan_key(walk, mi, mf):
    """The plan a splitting walk is unrolled for — (part indices, fractions) as tuples — or None
    (other walks, and plans longer than ``UNROLL_MAX`` entries, walk the arrays)."""
    if walk != "splitting" or mi.shape[0] > UNROLL_MAX:
        return None
    return tuple(int(p) for p in mi), tuple(float(c) for c in mf)


# -- Python entry points -----------------------------------------------------------------------
@dataclass(frozen=True)
class Grid:
    """A fixed-step grid as the executors take it: stretch s has ``st_n[s]`` steps of size
    ``st_h[s]``, the last of size ``st_hl[s]``, and ``st_save[s]`` (0/1) saves the state at its
    end (``integrators.solver.FixedGrid`` has the same four attributes)."""

    st_n: np.ndarray
    st_h: np.ndarray
    st_hl: np.ndarray
    st_save: np.ndarray

    @classmethod
    def equal(cls, h, n_steps):
        return cls(np.array([n_steps], np.int64), np.array([h]), np.array([h]), np.zeros(1, np.int64))


_UNSET = object()


def execute(kern, walk, mi, mf, y0, grid, n_limit, n_out, save_every, save0, save_last, merge, guard,
            gap_prev=None, fixup=False, n_threads=None, eref=None, plan=_UNSET):
    """One launch of the compiled driver: ``n_limit`` steps of ``grid`` for the batch ``y0``
    (nb, n_state) into a preallocated (n_out, nb, n_state) output.  Returns the raw buffers
    (out, fail, code, last, gprev, ginfo) and the earliest failing step; see ``_drive_template``."""
    nb, n = y0.shape
    parallel = nb > 1
    # a single trajectory runs the unrolled copy of a short plan; so does an ensemble whose run
    # is long enough to pay for one more compilation (ENSEMBLE_UNROLL_WORK), others walk the plan arrays
    if plan is _UNSET:
        plan = plan_key(walk, mi, mf)
    if parallel and nb * n_limit * mi.shape[0] < ENSEMBLE_UNROLL_WORK:
        plan = None
    ex = executor(kern, walk, parallel, plan)
    out = R.output_array((n_out, nb, n))
    ints = np.empty((2, nb), dtype=np.int64)
    fail, code = ints[0], ints[1]
    last = np.empty((nb, n))
    if gap_prev is None:
        gp = np.empty(nb)
        gp.fill(-1.0)
    else:
        gp = np.array(np.broadcast_to(gap_prev, (nb,)), dtype=np.float64)
    ginfo = np.empty((nb, 3))
    ginfo.fill(np.nan)
    params = np.ascontiguousarray(kern.params, dtype=np.float64)
    args = (mi, mf, y0, params, grid.st_n, grid.st_h, grid.st_hl, grid.st_save, n_limit, save_every, save0,
            save_last, merge, guard, fixup, out, fail, code, last, gp, ginfo,
            _NO_EREF if eref is None else eref)
    if parallel:
        LAUNCHES["parallel"] += 1
        with _threads(n_threads):
            jf = ex(*args)
    else:
        LAUNCHES["serial"] += 1
        jf = ex(*args)
    return out, fail, code, last, gp, ginfo, jf


#: the guard array: (chart guard on, MIN_GAP, MAX_ROTATION_PER_STEP, MAX_GAP_CLOSING_PER_STEP,
#: energy check cadence (0: off))
_NO_GUARD = np.zeros(5)
_NO_EREF = np.zeros((1, 2))


def _guard_array(kern, guard):
    if guard is None:
        return _NO_GUARD
    if not kern.has_chart_monitor:
        raise ValueError(f"the compiled kernels of {kern.name} have no chart monitor; pass guard=None")
    g = np.array([1.0, *map(float, guard), 0.0], dtype=np.float64)
    if g.shape != (5,):
        raise ValueError("guard must be (min_gap, max_rotation_per_step, max_gap_closing_per_step)")
    return g


def _prepare(kern, y0, h, n_steps, save_every):
    y = np.ascontiguousarray(y0, dtype=np.float64)
    single = y.ndim == 1
    if single:
        y = y[None, :]
    if y.ndim != 2 or y.shape[1] != kern.n_state:
        raise ValueError(f"y0 must have shape (n_state,) or (batch, n_state) with n_state = {kern.n_state}; "
                         f"got {np.shape(y0)}")
    h = float(h)
    if not np.isfinite(h) or h == 0.0:
        raise ValueError(f"h must be a finite nonzero step; got {h!r}")
    if int(n_steps) != n_steps or n_steps < 0:
        raise ValueError(f"n_steps must be an integer >= 0; got {n_steps!r}")
    if int(save_every) != save_every or save_every < 1:
        raise ValueError(f"save_every must be an integer >= 1; got {save_every!r}")
    return y, single, h, int(n_steps), int(save_every)


@dataclass(frozen=True)
class CompiledRun:
    """Result of a compiled run (leading batch axis dropped for a 1-D ``y0``).

    states:    (batch, n_save, n_state) saved states; slots after a failure are NaN;
    steps:     (n_save,) int64 step numbers of the saved states (0, save_every, 2·save_every, …,
               and always n_steps), so the times are ``t0 + h * steps``;
    fail_step: (batch,) int64: the step that failed (NaN/inf after it, or refused by the chart
               guard before it), −1 if none;
    code:      (batch,) int64: ``OK``, ``DIVERGED`` or ``CHART_SINGULAR``;
    last:      (batch, n_state): the state when the run ended — the final state, or for
               ``CHART_SINGULAR`` the (finite) state the guard refused to step from;
    gap_prev:  (batch,) the chart guard's last gap (−1: none), to continue a guarded run;
    chart_info:(batch, 3) (gap, previous gap, rate) where the guard refused, else NaN.
    """

    states: np.ndarray
    steps: np.ndarray
    fail_step: np.ndarray
    code: np.ndarray
    last: np.ndarray
    gap_prev: np.ndarray
    chart_info: np.ndarray

    @property
    def diverged(self):
        return bool(np.any(self.code == DIVERGED))

    @property
    def failed(self):
        return bool(np.any(self.fail_step >= 0))


def _run_equal(kern, walk, mi, mf, y0, h, n_steps, save_every, merge, n_threads, guard, gap_prev):
    y, single, h, n_steps, save_every = _prepare(kern, y0, h, n_steps, save_every)
    g = _guard_array(kern, guard)
    steps = save_steps(n_steps, save_every) if n_steps > 0 else np.zeros(1, np.int64)
    out, fail, code, last, gp, ginfo, _ = execute(kern, walk, mi, mf, y, Grid.equal(h, n_steps), n_steps, steps.size,
                                                  save_every, True, True, merge, g, gap_prev, False, n_threads)
    states = out.transpose(1, 0, 2)  # (batch, n_save, n_state), a view
    if single:
        return CompiledRun(states[0], steps, fail[0].copy(), code[0].copy(), last[0], gp[0].copy(), ginfo[0])
    return CompiledRun(states, steps, fail, code, last, gp, ginfo)


class _threads:
    """Run with ``n`` numba threads (None: leave the setting alone), restoring it afterwards.

    The batch is handed out in chunks of ``CHUNK`` work items (trajectories, or tiles of
    ``lanes_for`` trajectories) on demand instead of one equal
    share per thread (numba's default): on a shared machine one thread may run slower than the
    other, and with equal shares the run waits for the slowest one.
    """

    def __init__(self, n):
        self.n = n

    def __enter__(self):
        self.old_chunk = numba.get_parallel_chunksize()
        numba.set_parallel_chunksize(CHUNK)
        if self.n is not None:
            self.old = numba.get_num_threads()
            numba.set_num_threads(int(self.n))

    def __exit__(self, *exc):
        numba.set_parallel_chunksize(self.old_chunk)
        if self.n is not None:
            numba.set_num_threads(self.old)


#: trajectories per work item of a parallel run (each is ≥ µs of work, so the scheduling is cheap)
CHUNK = 16


def _check_plan(kern, plan_parts, plan_coeffs):
    parts = np.ascontiguousarray(plan_parts, dtype=np.int64)
    coeffs = np.ascontiguousarray(plan_coeffs, dtype=np.float64)
    if parts.ndim != 1 or parts.shape != coeffs.shape or parts.size == 0:
        raise ValueError("plan_parts and plan_coeffs must be 1-D arrays of the same nonzero length")
    names = kern.parts + getattr(kern, "extra_parts", ())
    if parts.min() < 0 or parts.max() >= len(names):
        raise ValueError(f"plan part indices must lie in 0..{len(names) - 1} ({list(names)}); got {parts}")
    return parts, coeffs


def _check_tableau(a, b, c, order):
    A = np.ascontiguousarray(a, dtype=np.float64)
    bw = np.ascontiguousarray(b, dtype=np.float64)
    cc = np.asarray(c, dtype=np.float64)
    s = bw.size
    if A.shape != (s, s) or cc.shape != (s,) or s == 0:
        raise ValueError(f"tableau shapes do not match: a {A.shape}, b {bw.shape}, c {cc.shape}")
    if np.any(np.triu(A) != 0.0):
        raise ValueError("run_rkmk needs an explicit tableau (a strictly lower triangular)")
    if not np.allclose(A.sum(axis=1), cc, rtol=0, atol=1e-14):
        raise ValueError("tableau rows of a must sum to c")
    if int(order) != order or order < 0:
        raise ValueError(f"order must be an integer >= 0 (0: exact dexpinv); got {order!r}")
    return np.array([int(order), s], dtype=np.int64), np.concatenate([A.ravel(), bw])


def run_splitting(kern, plan_parts, plan_coeffs, y0, h, n_steps, save_every=1, merge=True, n_threads=None,
                  guard=None, gap_prev=None):
    """Walk a splitting plan ``n_steps`` times with step ``h`` — compiled, parallel over the batch
    (serial for a single trajectory).

    ``plan_parts`` (int64, part indices of ``kern.parts``) and ``plan_coeffs`` (float64,
    fractions of h) are the flat plan of a composition (``plan_arrays`` converts a
    ``((name, fraction), ...)`` plan).  ``merge`` fuses the last sub-flow of a step with the
    first of the next when they are the same part (exact when the sub-flows are exact flows; off
    while a guard watches every grid point).  ``guard = (min_gap, max_rotation_per_step,
    max_gap_closing_per_step)`` checks each trajectory before every step as
    the model's step guard does (``gap_prev``: its last gap, from an earlier run).
    Returns a :class:`CompiledRun`.
    """
    parts, coeffs = _check_plan(kern, plan_parts, plan_coeffs)
    merge = bool(merge) and guard is None and parts.size > 1 and parts[0] == parts[-1]
    return _run_equal(kern, "splitting", parts, coeffs, y0, h, n_steps, save_every, merge, n_threads, guard,
                      gap_prev)


def run_rkmk(kern, a, b, c, order, y0, h, n_steps, save_every=1, n_threads=None, guard=None, gap_prev=None):
    """RKMK with the explicit Butcher tableau (a, b, c) and dexpinv truncated at ``order`` — compiled.

    ``order = q`` keeps the terms k < q of dexpinv's Bernoulli series (``so3.dexpinv(order=q)``;
    0: the closed form).  The model is autonomous, so ``c`` is only checked (row sums of ``a``).
    ``guard``/``gap_prev`` as in :func:`run_splitting`.  Returns a :class:`CompiledRun`.
    """
    mi, mf = _check_tableau(a, b, c, order)
    return _run_equal(kern, "rkmk", mi, mf, y0, h, n_steps, save_every, False, n_threads, guard, gap_prev)


# -- the fast path of integrators.solve ----------------------------------------------------------
#: method kinds whose numpy stepper walks a plan of exact sub-flows (``splitting.PlanStepper``)
_PLAN_KINDS = ("splitting", "composition", "two-part-splitting")

#: (id(kernel set), id(method), plan) -> (kernel set, method, (walk, mi, mf, mergeable, unrolled plan)): what
#: solve() hands the executor, built once per process (kernel sets and registry methods do not
#: change; the plan, which depends on the part order, is part of the key)
_PLANS = {}


def _method_arrays(kset, meth, stepper):
    """(walk, mi, mf, mergeable, unrolled plan or None) of a method on a kernel set, or None if it
    has no compiled path."""
    if meth.kind in ("rkmk", "cg", "cf") or (meth.kind == "classical" and kset.rhs is not None):
        key = (id(kset), id(meth), None)
    elif type(stepper) in (PlanStepper, CartesianPlanStepper) and (
            meth.kind in _PLAN_KINDS or meth.kind == "cartesian-splitting"):
        key = (id(kset), id(meth), stepper.plan)
    else:
        return None
    got = _PLANS.get(key)
    if got is not None and got[0] is kset and got[1] is meth:
        return got[2]
    if meth.kind == "rkmk":
        tab = meth.tableau
        mi, mf = _check_tableau(tab.A, tab.b_array, tab.c_array, int(meth.dexpinv_order))
        spec = ("rkmk", mi, mf, False, None)
    elif meth.kind == "classical":  # on the flat rhs kernel: mi = (s,), mf = (a row-major, b)
        tab = meth.tableau
        mi = np.array([tab.stages], dtype=np.int64)
        mf = np.concatenate([np.asarray(tab.A, float).ravel(), np.asarray(tab.b_array, float)])
        spec = ("rk", mi, mf, False, None)
    elif meth.kind in ("cg", "cf"):  # exponential products: mi = (s, #exps per stage, #update exps)
        s_ = meth.stages
        rows = [e for st in meth.stage_exps for e in st] + list(meth.update_exps)
        mi = np.array([s_] + [len(st) for st in meth.stage_exps] + [len(meth.update_exps)], dtype=np.int64)
        mf = np.array(rows, dtype=np.float64).ravel() if rows else np.zeros(0)
        spec = ("expprod", mi, mf, False, None)
    else:
        parts, coeffs = plan_arrays(kset, stepper.plan)
        spec = ("splitting", parts, coeffs, bool(parts.size > 1 and parts[0] == parts[-1]),
                plan_key("splitting", parts, coeffs))
    _PLANS[key] = (kset, meth, spec)  # the objects are kept, so their ids stay theirs
    return spec


def solve_fast_path(problem):
    """``integrators.solve`` hook: run a fixed-step splitting, composition or RKMK method with the
    compiled executors when the model ships kernels (``model.kernels``, see
    ``liegauge.kernels.kernels_for``); None otherwise, and solve takes the numpy path.

    It reproduces ``solver._run_fixed`` — the same grid (``solver.FixedGrid``: equal steps, a
    shortened last step, ``save_at`` stretches), saves, NaN check after each step
    and the model's step-guard test before each step, statuses and messages — on the same plan
    (``stepper.plan``) or tableau, so the numpy stepper is the readable reference of this one.
    The whole run is ONE launch of the executor (serial for a single trajectory), writing the
    saved states into the array that becomes ``Solution.states``.  One difference for
    ensembles: each member is guarded on its own gap history (numpy guards the ensemble's
    smallest gap); as in numpy, the whole ensemble stops at the first step at which any member
    fails, and ``y_final`` is the ensemble at the last good step.  The failing step itself is
    judged as the numpy driver judges it (:func:`_failed_step`).
    """
    meth, model, stepper = problem["method"], problem["model"], problem["stepper"]
    if meth.adaptive:
        return _adaptive_fast_path(problem) if meth.kind == "rkmk" else None
    if problem["h"] is None:
        return None
    # the Störmer–Verlet family walks the Cartesian form's drift/kick kernels on (ξ, ξ̇)
    cartesian = type(stepper) is CartesianPlanStepper  # Störmer–Verlet, or a two-part method on (drift, kick)
    kern = getattr(model, "cartesian_kernels" if cartesian else "kernels", None)
    if kern is None:
        return None
    # what this problem runs, kept in the set-up's memo (solve() caches set-ups of repeated calls)
    memo = problem.get("memo")
    hit = memo.get("compiled") if memo is not None else None
    if hit is None or hit[0] is not kern:
        spec = _method_arrays(kern.set, meth, stepper)
        # the model's own guard (integrators.protocols.StepGuard) says what the compiled monitor tests
        g = R.step_guard(model, fixed_step=True) if stepper.chart_guard else None
        guarded = g is not None
        if guarded and not (kern.set.has_chart_monitor and getattr(g, "limits", None) is not None):
            spec = None  # the model has a guard that these kernels cannot evaluate
        limits = np.array([1.0, *g.limits, 0.0]) if guarded and spec is not None else _NO_GUARD.copy()
        watched = limits.copy()
        watched[4] = R.ENERGY_CHECK_EVERY  # the energy bound's cadence (runs.EnergyWatch)
        hit = (kern, spec, guarded, (limits, watched))
        if memo is not None:
            memo["compiled"] = hit
    _, spec, guarded, guards = hit
    if spec is None:
        return None
    kset = kern.set
    walk, mi, mf, mergeable, plan = spec

    start = time.perf_counter()
    grid, n_done, n_out = problem["grid"], problem["n_done"], problem["n_out"]
    y0 = stepper.initial(problem["y0"]) if cartesian else problem["y0"]
    batch, n_state = y0.shape[:-1], y0.shape[-1]
    Y = np.ascontiguousarray(y0.reshape(-1, n_state))
    every = grid.save_every if grid.save_at is None else 0
    watch = R.problem_energy_watch(problem, stepper, problem["y0"])
    guard = guards[0] if watch is None else guards[1]
    # a watched splitting does not merge the end sub-flows into the next step at the steps whose
    # state the energy check reads (_walk_splitting_template): it reads whole steps, as numpy does
    out, fail, code, last, _gp, ginfo, jf = execute(
        kern, walk, mi, mf, Y, grid, n_done, n_out, every, grid.save0, n_done == grid.total,
        mergeable and not guarded, guard, None, True, None, None if watch is None else watch.eref, plan=plan)
    if jf > 0 and np.any(code[fail == jf] == ENERGY):
        # the bound is checked every ENERGY_CHECK_EVERY steps: the steps up to the failed check are
        # run again with a check after each, and the run ends before the first step past the bound
        # (as solver._first_step_past_the_bound does on the numpy path)
        each = guard.copy()
        each[4] = 1.0
        again = execute(kern, walk, mi, mf, Y, grid, jf, grid.n_saved(jf), every, grid.save0, jf == grid.total,
                        False, each, None, True, None, watch.eref, plan=plan)
        if 0 < again[-1] <= jf:
            out, fail, code, last, _gp, ginfo, jf = again
    if jf < 0:
        done, n_keep, Y_end = n_done, n_out, last  # n_done == grid.total: solve() runs no grid over budget
        status = Status.SUCCESS
        message = (f"reached t_end = {problem['t_end']:g} in {grid.total} steps of h = {problem['h']:g}"
                   + R.short_last_step(grid))
    else:
        # the earliest failing step across the ensemble; at equal steps the guard (before the
        # step) comes before the NaN check (after it), as in solver._run_fixed
        failing = np.flatnonzero(fail >= 0)
        f = fail[failing]
        order = np.lexsort((failing, code[failing] != CHART_SINGULAR, f))
        member = int(failing[order[0]])
        done = int(fail[member]) - 1  # steps that every member took well
        n_keep = grid.n_saved(done)
        Y_end = last  # the executor took the ensemble back to step `done`
        t, hk = grid.step(done)
        who = f" (ensemble member {member}, flat index)" if batch else ""
        run = CompiledRun(None, None, fail, code, last, None, ginfo)
        status, message = _failed_step(model, stepper, run, member, last.reshape(batch + (n_state,)), done, t, hk,
                                       watch, grid.total)
        if "ensemble member" not in message:  # the energy watch's words already name the member
            message += who
    states = out[:n_keep].reshape((n_keep,) + batch + (n_state,))
    sol = R.finish(problem, stepper, grid.saved_times(done), states, status, message, done, 0, grid.time(done),
                    Y_end.reshape(batch + (n_state,)))
    sol.stats["wall_time"] = time.perf_counter() - start
    sol.stats["fast_path"] = f"numba ({kset.name} kernels)"
    return sol


def _adaptive_fast_path(problem):
    """``integrators.solve`` for RKMK45 on a model with kernels: ``compiled_adaptive`` runs
    ``solver._run_adaptive_loop``'s algorithm (same controller, saves, ``max_steps``, chart limit)
    compiled; this turns its exit into the same statuses and messages."""
    meth, model, stepper = problem["method"], problem["model"], problem["stepper"]
    kern = getattr(model, "kernels", None)
    guard = R.step_guard(model, fixed_step=False)
    if kern is None or (guard is not None and not (kern.set.has_chart_monitor and hasattr(guard, "limits"))):
        return None
    start = time.perf_counter()
    t0, t_end, rtol, atol = problem["t0"], problem["t_end"], problem["rtol"], problem["atol"]
    save_at, max_steps = problem["save_at"], problem["max_steps"]
    y0 = problem["y0"]
    batch, n_state = y0.shape[:-1], y0.shape[-1]
    Y = np.ascontiguousarray(y0.reshape(-1, n_state))
    f0 = model.generator(Y)
    tab = meth.tableau
    h = problem["h"] or R.initial_step(model, y0, t0, t_end, tab.order_embedded, rtol, atol)
    h_cap = problem["max_step"] or np.inf
    h = min(h, h_cap)
    save_first = save_at is None or save_at[0] == t0
    watch = R.problem_energy_watch(problem, stepper, y0, adaptive=True)
    code, ts, states, t, Yf, acc, rej, nonfinite, efail = run_adaptive_rkmk(
        kern, tab, meth.dexpinv_order, Y, f0, t0, t_end, h, h_cap, rtol, atol, meth.safety, meth.factor_min,
        meth.factor_max, meth.error_exponent, max_steps, problem["save_every"], save_at,
        guard.limits[0] if guard is not None else -np.inf, save_first,
        None if watch is None else watch.eref, 0 if watch is None else watch.every)
    Yb = Yf.reshape(batch + (n_state,))
    if code == DONE:
        status, message = Status.SUCCESS, f"reached t_end = {t_end:g} in {acc} accepted steps ({rej} rejected)"
    elif code == MAX_STEPS:
        status = Status.MAX_STEPS
        message = (f"max_steps = {max_steps} (accepted + rejected attempts) reached at t = {t:.10g} before "
                   f"t_end = {t_end:g}")
    elif code == CHART:
        status = Status.CHART_SINGULAR
        message = guard.check(Yb, t, h) or (
            f"chart singular at t = {t:.10g} (the compiled guard's gap limit {guard.limits[0]:g})")
    elif code == UNDERFLOW:
        status = Status.STEP_SIZE_UNDERFLOW
        why = " (rejected trial states were not finite: the model's domain, e.g. a_i <= 0)" if nonfinite else ""
        message = (f"step size underflow at t = {t:.10g}: the error control asked for a step below the "
                   f"floating-point spacing of t ({10 * abs(np.nextafter(t, np.inf) - t):.3g}); the solution may be "
                   f"singular there{why}")
    elif code == _A_ENERGY:
        # the message from the numpy stepper's retake of the refused attempt, as solver._run_adaptive_loop words it
        status, message = Status.DIVERGED, None
        E, h_try, member = efail
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                y_new, _, _ = stepper.attempt(Yb, model.generator(Yb), h_try, rtol, atol)
                message = watch.check(y_new, acc + 1, t, h_try)
        except R.RUN_ERRORS as exc:
            message = (f"the model refused the state in step {acc + 1} (t = {t:.10g} -> {t + h_try:.10g}, "
                       f"h = {h_try:g}): {type(exc).__name__}: {exc}")
        if not message:  # round-off at the threshold: what the compiled run saw
            message = (f"diverged: the energy left the sane bound in step {acc + 1} (t = {t:.10g} -> "
                       f"{t + h_try:.10g}, h = {h_try:g}) in the compiled run: E = {E:.3g} (member {member})")
    else:  # pragma: no cover - the executor returns one of the codes above
        raise RuntimeError(f"compiled adaptive RKMK returned code {code}")
    states = states.reshape((states.shape[0],) + batch + (n_state,))
    sol = R.finish(problem, stepper, ts, states, status, message, acc, rej, t, Yb)
    sol.stats["wall_time"] = time.perf_counter() - start
    sol.stats["fast_path"] = f"numba ({kern.set.name} kernels)"
    return sol


def _failed_step(model, stepper, run, member, Y_good, done, t, hk, watch=None, total=None):
    """Status and message of the step at which the compiled run stopped, decided as
    ``solver._run_fixed_loop`` decides it: the chart guard first (from the member's state and gap
    history), else the numpy stepper retakes the step from the same state, so that the model's
    own refusals (a potential rejecting a_i <= 0: ValueError) come out with numpy's words.  The
    messages are solver's; tests/integrators/test_compiled.py compares them with the numpy path's."""
    status = message = None
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            if run.code[member] == CHART_SINGULAR:
                g = R.step_guard(model, fixed_step=True)
                prev = float(run.chart_info[member, 1])
                g.prev_gap = prev if prev >= 0 else None
                message = g.check(run.last[member], t, hk)
                if message:
                    status = Status.CHART_SINGULAR
            if status is None:
                y_try = stepper.step(Y_good, t, hk)
                if not np.all(np.isfinite(y_try)):
                    status = Status.DIVERGED
                    message = (f"diverged: the state became NaN or inf in step {done + 1} (t = {t:.10g} -> "
                               f"{t + hk:.10g}, h = {hk:g})")
                elif watch is not None and (watch.due(done + 1, total) or run.code[member] == ENERGY):
                    # (an energy failure is located to its step by a re-run checking every step)
                    message = watch.check(y_try, done + 1, t, hk)
                    if message:
                        status = Status.DIVERGED
    except R.RUN_ERRORS as exc:
        status = R.status_of(exc)
        message = (f"the model refused the state in step {done + 1} (t = {t:.10g} -> {t + hk:.10g}, h = {hk:g}): "
                   f"{type(exc).__name__}: {exc}")
    if status is None:  # numpy would have gone on: round-off at a threshold; report what the compiled run saw
        if run.code[member] == CHART_SINGULAR:
            gap, _, rate = run.chart_info[member]
            status = Status.CHART_SINGULAR
            message = (f"chart singular at t = {t:.10g}: relative gap {gap:.3g} of a_i = a_j, gauge rotation "
                       f"rate {rate:.3g} at h = {hk:.3g} (at the guard's threshold)")
        elif run.code[member] == ENERGY:
            status = Status.DIVERGED
            message = (f"diverged: the energy left the sane bound in step {done + 1} (t = {t:.10g} -> {t + hk:.10g}, "
                       f"h = {hk:g}) in the compiled run: E = {run.chart_info[member, 0]:.3g} "
                       "(at the bound's threshold)")
        else:
            status = Status.DIVERGED
            message = (f"diverged: the state became NaN or inf in step {done + 1} (t = {t:.10g} -> "
                       f"{t + hk:.10g}, h = {hk:g}) in the compiled run")
    return status, message



def one_step_map(problem):
    """The compiled one-step map of the fixed-step method of ``problem``, or None where
    :func:`solve_fast_path` would not run it: ``step(w, t, tau)`` -> the working state one step of
    size ``tau`` after ``w`` (the executor's own step, whole: no merged sub-flows, no guard — the
    step was accepted in the run).  ``integrators.events`` re-takes shortened steps with it to
    locate events and for dense output (one launch per call, ~µs instead of the numpy step)."""
    meth, model, stepper = problem["method"], problem["model"], problem["stepper"]
    if meth.adaptive or problem["h"] is None:
        return None
    cartesian = type(stepper) is CartesianPlanStepper
    kern = getattr(model, "cartesian_kernels" if cartesian else "kernels", None)
    if kern is None:
        return None
    spec = _method_arrays(kern.set, meth, stepper)
    if spec is None:
        return None
    walk, mi, mf, _mergeable, plan = spec

    def step(w, t, tau):
        Y = np.array(np.asarray(w, dtype=float).reshape(1, -1))
        res = execute(kern, walk, mi, mf, Y, Grid.equal(float(tau), 1), 1, 0, 0, False, False, False, _NO_GUARD,
                      plan=plan)
        return res[3][0]

    return step
