"""Energy error at equal cost of the Cartesian two-part splittings (issue 12, "methods with smaller
error constants").

    python -m validation.benchmarks.error_constants

Every method runs over t = 10 with h = (force evaluations per step) × ``--per-eval`` (default
0.04 and 0.02), so that all spend the same number of force evaluations per unit time; the table
gives the largest energy error |E − E0| over the saved steps (``model.energy``)
and, per pair of methods of equal order, the ratio at equal cost.  Deterministic (no timing).
"""

from __future__ import annotations

import argparse

import numpy as np

import integrators as itg
from validation import cases
from validation.study.tasks import case_model, case_state0

COMMAND = "python -m validation.benchmarks.error_constants"
#: (method, force evaluations per step)
METHODS = (("StormerVerlet", 1), ("McLachlan2", 2), ("StormerVerletYoshida4", 3), ("Omelyan4", 4), ("BlanesMoan4", 6))
PAIRS = (("StormerVerlet", "McLachlan2"), ("StormerVerletYoshida4", "Omelyan4"),
         ("StormerVerletYoshida4", "BlanesMoan4"))


def energy_errors(case_name, per_eval, t_end=10.0):
    c = cases.get(case_name)
    model, y0 = case_model(c), case_state0(c)
    E0 = float(model.energy(y0))
    out = {}
    for meth, n_eval in METHODS:
        sol = itg.solve(model, y0, t_end, h=per_eval * n_eval, method=meth)
        if not sol.success:
            raise RuntimeError(f"{meth} on {case_name}: {sol.status}: {sol.message}")
        out[meth] = float(np.max(np.abs(model.energy(sol.states) - E0)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    ap.add_argument("--per-eval", default="0.04,0.02", help="time per force evaluation (comma-separated)")
    ap.add_argument("--cases", default="riemann_quartic,riemann_selfgravity_polytrope")
    args = ap.parse_args(argv)
    print(f"# {COMMAND}: max |E − E0| over t = 10 at equal force evaluations per unit time")
    for name in args.cases.split(","):
        for per in (float(x) for x in args.per_eval.split(",")):
            err = energy_errors(name, per)
            cells = "  ".join(f"{m} {e:.2e}" for m, e in err.items())
            ratios = "  ".join(f"{a}/{b} {err[a] / err[b]:.1f}×" for a, b in PAIRS)
            print(f"{name:30s} h/eval {per:g}:  {cells}\n{'':30s} ratios at equal cost:  {ratios}")


if __name__ == "__main__":
    main()
