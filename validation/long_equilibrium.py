"""Long runs of incompressible equilibria with the constrained splitting (issue 7, Stability).

``python -m validation.long_equilibrium --periods 1e4 --h 0.2 [--perturb 1e-3]`` integrates the
self-gravitating Jacobi ellipsoid b/a = 0.7 (``liegauge.equilibria.jacobi``) with
``ConstrainedRiemannEllipsoid`` and Strang for the given number of rotation periods, and prints
the largest relative axis deviation, in the first and the last tenth of the run, and the
constraint, energy and Casimir errors.  A perturbation ``--perturb ε`` moves a1 by ε a1 and a2
by −ε a2 (a3 follows from a1a2a3 = V0): for a stable equilibrium the deviation stays O(ε) with no
growth between the first and last tenth.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from .analysis import max_invariant_errors


def run(periods=1e4, h=0.2, perturb=0.0, method="Strang", b_over_a=0.7):
    import integrators
    import liegauge as lg
    from liegauge.constrained_flows import ConstrainedRiemannEllipsoid

    model = ConstrainedRiemannEllipsoid(potential=lg.potentials.SelfGravity(G=1.0), volume=1.0, drift="rattle")
    eq = lg.equilibria.jacobi(b_over_a)
    y_eq = eq.state(model)
    y0 = y_eq.copy()
    if perturb:
        a = model.axes(y_eq).copy()
        a[0] *= 1 + perturb
        a[1] *= 1 - perturb
        a[2] = 1.0 / (a[0] * a[1])  # stay on a1 a2 a3 = V0 = 1
        y0 = model.state(a=a, omega=model.omega(y_eq), lam=model.lam(y_eq), R=model.R(y_eq), S=model.S(y_eq))
    period = 2 * np.pi / abs(model.omega(y_eq)[2])
    t0 = time.perf_counter()
    sol = integrators.solve(model, y0, periods * period, h=h, method=method, save_every=max(1, int(period / h / 4)))
    wall = time.perf_counter() - t0
    a = model.axes(sol.states)
    a_eq = model.axes(y_eq)
    dev = np.max(np.abs(a - a_eq) / a_eq, axis=-1)
    n = len(dev)
    err = max_invariant_errors(model, sol.states)
    return {
        "status": str(sol.status), "message": sol.message, "steps": sol.stats["steps"], "wall_time": wall,
        "period": period, "t_end": float(sol.t[-1]),
        "dev_first_tenth": float(np.max(dev[: max(1, n // 10)])),
        "dev_last_tenth": float(np.max(dev[-max(1, n // 10) :])),
        "volume_error": err["volume_error"],
        "energy_error": err["energy"],
        "casimir_error": err["casimir_L"],
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--periods", type=float, default=1e4)
    p.add_argument("--h", type=float, default=0.2)
    p.add_argument("--perturb", type=float, default=0.0)
    p.add_argument("--method", default="Strang")
    args = p.parse_args(argv)
    out = run(args.periods, args.h, args.perturb, args.method)
    for k, v in out.items():
        print(f"{k:16s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
