"""An ensemble of free rigid bodies: liegauge's compiled Strang against heyoka's ensemble mode,
scalar and batch (SIMD) integrators, on the same ensemble (issue 12, "Ensembles that use the
vector units").

    python -m validation.benchmarks.ensembles [--members 10000] [--t-end 10] [--repeats 3]

The ensemble is the benchmark's (``validation.benchmarks.run.ensemble``: the rigid body of SPEC §6
with random frames and L perturbed by 1e-3).  Every contender advances all members from t = 0 to
t_end on this machine's threads (numba's ``prange``, heyoka's ``ensemble_propagate_until`` with
its multithreaded algorithm); heyoka's integrators are built once outside the timing (and its
``gen`` callback, which sets each member's state, is part of its ensemble API and of the time).
The repetitions are interleaved, each after a 0.5 s pause (heyoka's TBB workers keep spinning for
a while after their work and would slow numba's threads down); the table gives medians, the cost per member and unit of
simulated time, and the largest relative energy error of the ensemble at t_end, since the
contenders do not reach the same accuracy.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numba
import numpy as np

import integrators as itg
from validation.benchmarks.run import ensemble, heyoka_rigid_system, rigid_system

COMMAND = "python -m validation.benchmarks.ensembles"


def main(argv=None):
    import heyoka as hy

    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, default=10_000)
    ap.add_argument("--t-end", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--h", type=float, default=0.01, help="Strang's step (default 0.01)")
    ap.add_argument("--tols", default="1e-6,1e-10", help="heyoka tolerances (comma-separated)")
    args = ap.parse_args(argv)
    body, y0 = rigid_system()
    Y = ensemble(body, y0, args.members, np.random.default_rng(0))
    T, n = args.t_end, args.members
    E0 = body.energy(Y)
    eqs = heyoka_rigid_system(body)
    simd = hy.recommended_simd_size()

    def rel_energy_error(Yend):
        return float(np.max(np.abs(body.energy(Yend) - E0) / np.abs(E0)))

    def strang():
        sol = itg.solve(body, Y, T, h=args.h, method="Strang", save_every=10**9)
        return sol.y_final

    contenders = [(f"liegauge Strang h = {args.h:g}, {numba.get_num_threads()} threads", strang)]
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
    print(f"# {COMMAND} --members {n} --t-end {T:g} --repeats {args.repeats}: {n} rigid bodies to t = {T:g}")
    print(f"{'contender':<52} {'wall':>9} {'per member·unit t':>18} {'max rel. energy error':>22}")
    for name, _ in contenders:
        w = statistics.median(samples[name])
        print(f"{name:<52} {w:8.3f}s {w / (n * T) * 1e9:15.0f} ns {rel_energy_error(results[name]):22.2e}")


if __name__ == "__main__":
    main()
