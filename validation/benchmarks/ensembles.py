"""An ensemble of free rigid bodies (or of harmonic Riemann ellipsoids): liegauge's compiled Strang
against heyoka's ensemble mode, scalar and batch (SIMD) integrators, on the same ensemble (issue 12,
"Ensembles that use the vector units").

    python -m validation.benchmarks.ensembles [--members 10000] [--t-end 10] [--repeats 3]
    python -m validation.benchmarks.ensembles --system riemann --members 1000 --h 0.001 --t-end 10

The ensemble is the benchmark's (``validation.benchmarks.run.ensemble``: the rigid body of SPEC §6
with random frames and L perturbed by 1e-3).  Every contender advances all members from t = 0 to
t_end on this machine's threads (numba's ``prange``, heyoka's ``ensemble_propagate_until`` with
its multithreaded algorithm); heyoka's integrators are built once outside the timing (and its
``gen`` callback, which sets each member's state, is part of its ensemble API and of the time).
The repetitions are interleaved, each after a 0.5 s pause (heyoka's TBB workers keep spinning for
a while after their work and would slow numba's threads down); the table gives medians, the cost per member and unit of
simulated time, and the largest relative energy error of the ensemble at t_end, since the
contenders do not reach the same accuracy.

``--per-step`` measures instead what limits a vectorised ensemble on one core (issue 12's target:
per trajectory-step cost ≤ 1/3 of the single-trajectory compiled step), interleaved in one run:
the single-trajectory compiled Strang step; solve()'s compiled ensemble walk on one thread —
lock-step tiles (``integrators.compiled.lanes_for``: 8 members of the rigid body advanced one
sub-flow at a time, each with the same kernel, ``kern.subflow``; the ellipsoids' larger states one
member at a time), on the plan arrays (a short run) and on the unrolled plan (a run longer than
``ENSEMBLE_UNROLL_WORK``); the benchmark's earlier prototype, a structure-of-arrays lock-step walk
(the same kernel on column views of the whole ensemble); and the cost of the sin/cos pairs a Strang
step needs (one pair per rotation of the merged plan), with numba's scalar libm calls, against
the same loop with sin/cos replaced by a polynomial (what a loop costs when LLVM vectorises it).
numba vectorises ``math.sin``/``math.cos`` only through Intel's SVML, which needs an
SVML-patched llvmlite; ``numba -s`` reports whether SVML is operational.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba
import numpy as np

import integrators as itg
from validation.benchmarks.run import (ensemble, heyoka_riemann_harmonic_system, heyoka_rigid_system, riemann_system,
                                       rigid_system)

COMMAND = "python -m validation.benchmarks.ensembles"


def ellipsoid_system():
    """The harmonic Riemann ellipsoid of the ensemble comparison with heyoka: a state whose ensemble
    (random frames, L and C perturbed by 1e-3) stays off the chart's singular set a_i = a_j over
    t = 10 (closest relative gap 0.009 in 256 members; ``riemann_system``'s state, timed per step
    elsewhere, comes within 0.011 alone and sends members of an ensemble into the chart guard)."""
    import liegauge as lg

    model = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(k=1.0), mass=1.0, radius=1.0)
    return model, model.state(a=(1.5, 1.0, 0.6), omega=(0.2, -0.1, 0.3), lam=(0.05, 0.2, -0.1), adot=(0.0, 0.0, 0.0))


def _soa_walk_factory(kern):
    """A lock-step walk over a structure-of-arrays ensemble Y[q, b] (state component q, member b):
    for each plan entry, the inner loop over members calls the model's own sub-flow kernel on the
    column Y[:, b] (no second copy of any sub-flow)."""
    subflow = kern.subflow

    @numba.njit(cache=False)
    def walk(parts, coeffs, Y, h, n_steps, params):
        n = Y.shape[1]
        for _ in range(n_steps):
            for e in range(parts.size):
                tau = coeffs[e] * h
                p = parts[e]
                for b in range(n):
                    subflow(p, Y[:, b], tau, params)
        return Y

    return walk


@numba.njit(cache=False)
def _sincos_libm(x):
    s = 0.0
    for i in range(x.size):
        s += math.sin(x[i]) * math.cos(x[i])
    return s


@numba.njit(cache=False)
def _sincos_poly(x):
    # a stand-in of the same flop count class without a libm call: LLVM vectorises this loop
    s = 0.0
    for i in range(x.size):
        y = x[i]
        y2 = y * y
        s += (y * (1.0 - y2 * (1.0 / 6.0 - y2 / 120.0))) * (1.0 - y2 * (0.5 - y2 / 24.0))
    return s


def per_step(members=10_000, steps=200, repeats=5, h=0.01, system="rigid"):
    """Costs per trajectory-step (ns) on one thread, interleaved repetitions, medians.

    ``system``: "rigid" (the benchmark's rigid body, plan h1 h2 h3) or "riemann" (the harmonic
    Riemann ellipsoid of ``validation.benchmarks.run.riemann_system``, plan K h1 h2 h3 V)."""
    import integrators.compiled as C
    from integrators.plans import strang_plan
    from liegauge.kernels import kernels_for

    body, y0 = rigid_system() if system == "rigid" else riemann_system()
    kern = kernels_for(body)
    Y = ensemble(body, y0, members, np.random.default_rng(0))
    parts, coeffs = C.plan_arrays(kern, strang_plan(body.splitting))
    # sin/cos pairs per step: one per rotation entry of the plan with the first entry of
    # consecutive steps fused (rigid body: h1 h2 h3 h2 → 4); the ellipsoid's h_k turn R and S (2 each)
    rot = [kern.parts[p].startswith("h") for p in parts[:-1]]
    rotations = sum(rot) * (1 if system == "rigid" else 2)
    params = np.ascontiguousarray(kern.params, dtype=np.float64)
    walk = _soa_walk_factory(kern)
    single_steps = steps * members  # each timed task does about as much work (≥ 0.2 s at the defaults)
    w = C.lanes_for(kern)
    lanes = f"lock-step tiles of {w}" if w > 1 else "one member at a time"

    def _unroll(on, fn):
        keep = C.ENSEMBLE_UNROLL_WORK
        C.ENSEMBLE_UNROLL_WORK = 0 if on else 10**18
        try:
            return fn()
        finally:
            C.ENSEMBLE_UNROLL_WORK = keep
    x = np.random.default_rng(1).uniform(-1.0, 1.0, members * rotations)
    numba.set_num_threads(1)
    try:
        tasks = {
            "single trajectory, compiled Strang (ns per step)":
                (lambda: C.run_splitting(kern, parts, coeffs, y0, h, single_steps, save_every=single_steps),
                 single_steps),
            # solve()'s ensemble path: lock-step tiles for small states (C.lanes_for), the plan
            # arrays for a short run, the unrolled plan for a long one (C.ENSEMBLE_UNROLL_WORK)
            f"ensemble, compiled ({lanes}), plan arrays, 1 thread (ns per member-step)":
                (lambda: _unroll(False, lambda: C.run_splitting(kern, parts, coeffs, Y, h, steps, save_every=steps,
                                                                n_threads=1)), steps * members),
            f"ensemble, compiled ({lanes}), unrolled plan, 1 thread (ns per member-step)":
                (lambda: _unroll(True, lambda: C.run_splitting(kern, parts, coeffs, Y, h, steps, save_every=steps,
                                                               n_threads=1)), steps * members),
            "prototype: structure of arrays (column views), lock-step, 1 thread (ns per member-step)":
                (lambda: walk(parts, coeffs, np.ascontiguousarray(Y.T), h, steps, params), steps * members),
            f"{rotations} sin/cos pairs, numba scalar libm (ns per member-step)":
                (lambda: [_sincos_libm(x) for _ in range(steps)], steps * members),
            f"{rotations} polynomial stand-ins, vectorised (ns per member-step)":
                (lambda: [_sincos_poly(x) for _ in range(steps)], steps * members),
        }
        for fn, _ in tasks.values():
            fn()  # compile / warm up
        samples = {k: [] for k in tasks}
        for _ in range(repeats):
            for k, (fn, count) in tasks.items():
                t0 = time.perf_counter()
                fn()
                samples[k].append((time.perf_counter() - t0) / count * 1e9)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    return {k: statistics.median(v) for k, v in samples.items()}


def main(argv=None):
    import heyoka as hy

    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, default=10_000)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--h", type=float, default=0.01, help="Strang's step (default 0.01)")
    ap.add_argument("--tols", default="1e-6,1e-10", help="heyoka tolerances (comma-separated)")
    ap.add_argument("--also", default=None,
                    help="more liegauge contenders, METHOD:h,… (default for --system riemann: the Cartesian-form "
                         "methods McLachlan2:0.01,BlanesMoanRKN4:0.05; none for the rigid body)")
    ap.add_argument("--per-step", action="store_true", help="one-core costs per trajectory-step (see above)")
    ap.add_argument("--system", default="rigid", choices=("rigid", "riemann"),
                    help="rigid bodies or harmonic Riemann ellipsoids (validation.benchmarks.run's systems)")
    args = ap.parse_args(argv)
    if args.per_step:
        res = per_step(members=args.members, repeats=max(args.repeats, 5), h=args.h, system=args.system)
        single = next(iter(res.values()))
        print(f"# {COMMAND} --per-step --system {args.system} --members {args.members}: one thread, medians of "
              "interleaved repetitions")
        for k, v in res.items():
            print(f"{k:<76} {v:8.1f} ns   {v / single:5.2f}× the single-trajectory step")
        print("# target (issue 12): ensemble per member-step <= 1/3 of the single-trajectory step")
        return
    rigid = args.system == "rigid"
    body, y0 = rigid_system() if rigid else ellipsoid_system()
    Y = ensemble(body, y0, args.members, np.random.default_rng(0))
    T, n = args.t_end, args.members
    E0 = body.energy(Y)
    eqs = heyoka_rigid_system(body) if rigid else heyoka_riemann_harmonic_system(body)
    simd = hy.recommended_simd_size()

    def rel_energy_error(Yend):
        return float(np.max(np.abs(body.energy(Yend) - E0) / np.abs(E0)))

    def strang():
        sol = itg.solve(body, Y, T, h=args.h, method="Strang", save_every=10**9)
        if sol.status != "success":  # a benchmark of a run that stopped early would compare nothing
            raise RuntimeError(f"the Strang ensemble run did not reach t_end: {sol.message}")
        return sol.y_final

    contenders = [(f"liegauge Strang h = {args.h:g}, {numba.get_num_threads()} threads", strang)]
    also = args.also if args.also is not None else ("" if rigid else "McLachlan2:0.01,BlanesMoanRKN4:0.05")
    for item in filter(None, also.split(",")):
        meth, h_m = item.split(":")

        def other(meth=meth, h_m=float(h_m)):
            sol = itg.solve(body, Y, T, h=h_m, method=meth, save_every=10**9)
            if sol.status != "success":
                raise RuntimeError(f"the {meth} ensemble run did not reach t_end: {sol.message}")
            return sol.y_final

        # on an ellipsoid the two-part methods run on the Cartesian form m ξ̈ = −∂V/∂ξ (no chart
        # singularity); with the harmonic potential that form is linear, which favours them
        two_part = itg.get_method(meth).kind in ("two-part-splitting", "cartesian-splitting")
        where = ", Cartesian form" if not rigid and two_part else ""
        contenders.append((f"liegauge {meth} h = {float(h_m):g}{where}", other))
    for tol in (float(x) for x in args.tols.split(",")):
        ta = hy.taylor_adaptive(eqs, np.array(y0, dtype=float), tol=tol)

        def scalar(ta=ta):
            def gen(t, i):
                t.time = 0.0
                t.state[:] = Y[i]
                return t

            res = hy.ensemble_propagate_until(ta, T, n, gen)
            return np.stack([r[0].state for r in res])

        contenders.append((f"heyoka ensemble, scalar, tol {tol:g}", scalar))
        if n % simd == 0:
            tb = hy.taylor_adaptive_batch(eqs, np.ascontiguousarray(Y[:simd].T), tol=tol)

            def batch(tb=tb):
                def gen(t, i):
                    t.set_time(0.0)
                    t.state[:] = Y[i * simd:(i + 1) * simd].T
                    return t

                res = hy.ensemble_propagate_until_batch(tb, T, n // simd, gen)
                return np.concatenate([r[0].state.T for r in res])

            contenders.append((f"heyoka ensemble, batch of {simd} (SIMD), tol {tol:g}", batch))
    results = {name: fn() for name, fn in contenders}  # warm-up (numba's cache, heyoka's first run)
    samples = {name: [] for name, _ in contenders}
    for _ in range(args.repeats):
        for name, fn in contenders:
            time.sleep(0.5)  # let the other runtime's worker threads (TBB, numba) go idle first
            t0 = time.perf_counter()
            results[name] = fn()
            samples[name].append(time.perf_counter() - t0)
    what = "rigid bodies" if rigid else "harmonic Riemann ellipsoids"
    print(f"# {COMMAND} --system {args.system} --members {n} --t-end {T:g} --h {args.h:g} --repeats {args.repeats}: "
          f"{n} {what} to t = {T:g}")
    print(f"{'contender':<52} {'wall':>9} {'per member·unit t':>18} {'max rel. energy error':>22}")
    for name, _ in contenders:
        w = statistics.median(samples[name])
        print(f"{name:<52} {w:8.3f}s {w / (n * T) * 1e9:15.0f} ns {rel_energy_error(results[name]):22.2e}")


if __name__ == "__main__":
    main()
