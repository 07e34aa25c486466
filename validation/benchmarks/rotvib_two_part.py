"""Two-part against five-part splittings on the rotation–vibration model: work–precision.

    python -m validation.benchmarks.rotvib_two_part [--repeats 5] [--t-err 20] [--t-energy 1000]

The five-part split H = K + h1 + h2 + h3 + V (Strang and its compositions: Yoshida4, McLachlan4,
KahanLi6, KahanLi8) against the two-part split H = K + rot, rot = V + h1 + h2 + h3 at fixed shape
(the exact free rigid body with I(a) and its exact momentum kick; McLachlan2, Omelyan4,
BlanesMoan4, BlanesMoan6), all through ``integrators.solve`` on the compiled path.  The system is
the bounded oscillation of the verification tier: V = Σa²/2 + 1/(a1a2a3) (harmonic trap and a
γ = 2 polytrope, equilibrium a = (1, 1, 1)), mass 1.3, radius 0.9, a = (1.2, 1, 0.85),
ω = (0.3, −0.2, 0.5), ȧ = (0.05, −0.02, 0.03).

For each method and step h of a ladder:

* global error: max |Δy| at t = ``--t-err`` against heyoka (double, tolerance ε, built from the
  Hamiltonian's expression, ``validation.heyoka_models``);
* energy error: max |E − E0|/|E0| over t ≤ ``--t-energy`` (sampled every 10 steps);
* cost: wall time per unit of simulated time of a ``solve`` to ``--t-energy`` without saving,
  each timing repeated until it lasts ≥ 0.2 s, the repetitions of all runs interleaved, the
  median kept.

It prints every point, the Pareto frontier of each metric, and for each target the cheapest
method that meets it with the ratio to the cheapest of the other split.  Timings on a shared
machine are noisy: ratios measured side by side in one run are what to compare.
"""

from __future__ import annotations

import argparse
import statistics

import numpy as np

from validation.benchmarks.exact_rigid import Timed  # the one batch timer of the benchmarks
from validation.analysis import pareto_front

COMMAND = "python -m validation.benchmarks.rotvib_two_part"
FIVE_PART = ("Strang", "Yoshida4", "McLachlan4", "KahanLi6", "KahanLi8")
TWO_PART = ("McLachlan2", "Omelyan4", "BlanesMoan4", "BlanesMoan6")
#: step ladders (h = 0.4 / 2^j): where each method's global error is between ~1e-2 and the plateau
LADDERS = {"Strang": (0.1, 0.05, 0.025, 0.0125, 0.00625), "Yoshida4": (0.2, 0.1, 0.05, 0.025),
           "McLachlan4": (0.4, 0.2, 0.1, 0.05, 0.025), "KahanLi6": (0.4, 0.2, 0.1, 0.05),
           "KahanLi8": (0.4, 0.2, 0.1, 0.05), "McLachlan2": (0.2, 0.1, 0.05, 0.025, 0.0125),
           "Omelyan4": (0.4, 0.2, 0.1, 0.05, 0.025), "BlanesMoan4": (0.4, 0.2, 0.1, 0.05),
           "BlanesMoan6": (0.4, 0.2, 0.1, 0.05)}
TARGETS = {"global": (1e-4, 1e-6, 1e-8, 1e-10), "energy": (1e-4, 1e-6, 1e-8, 1e-10)}


def system():
    import liegauge as lg

    P = lg.potentials
    model = lg.RotationVibration(P.Harmonic(1.0) + P.Polytrope(1.0, 2.0), mass=1.3, radius=0.9)
    y0 = model.state(a=(1.2, 1.0, 0.85), omega=(0.3, -0.2, 0.5), adot=(0.05, -0.02, 0.03),
                     R=lg.SO3.exp([0.3, 0.1, -0.7]))
    return model, y0


def pareto(points, key):
    """The points not dominated in (cost, key) (``validation.analysis.pareto_front``), by cost."""
    idx = pareto_front([p["cost"] for p in points], [p[key] for p in points])
    return [points[i] for i in idx]


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="interleaved timing repetitions (default 5)")
    ap.add_argument("--t-err", type=float, default=20.0, help="time of the global error (default 20)")
    ap.add_argument("--t-energy", type=float, default=1000.0, help="span of the energy error and timing (default 1000)")
    args = ap.parse_args(argv)

    import integrators as itg
    from validation import heyoka_models as hm

    model, y0 = system()
    S = hm.rotation_vibration_system(model)
    ref = S.model_states(np.asarray(hm.integrate(S, S.system_state0(y0), np.array([0.0, args.t_err])).Y))[-1]
    E0 = float(model.energy(y0))

    points = []
    for method in FIVE_PART + TWO_PART:
        for h in LADDERS[method]:
            sol = itg.solve(model, y0, args.t_err, h=h, method=method)
            g = float(np.max(np.abs(sol.y_final - ref))) if sol.success else np.inf
            n = int(round(args.t_energy / h))
            long = itg.solve(model, y0, args.t_energy, h=h, method=method, save_every=10)
            e = float(np.max(np.abs(model.energy(long.states) - E0)) / abs(E0)) if long.success else np.inf

            def run(method=method, h=h, n=n):
                return itg.solve(model, y0, args.t_energy, h=h, method=method, save_every=n)

            points.append(dict(method=method, split="five-part" if method in FIVE_PART else "two-part", h=h,
                               global_=g, energy=e, timer=Timed(run), steps=n))
    for p in points:
        p["timer"].calibrate()
    for _ in range(args.repeats):
        for p in points:
            p["timer"].run()
    for p in points:
        p["cost"] = p["timer"].median / args.t_energy * 1e6  # µs per unit time
        p["per_step"] = p["timer"].median / p["steps"] * 1e9
        p["global"] = p.pop("global_")

    print(f"# {COMMAND} --repeats {args.repeats} --t-err {args.t_err:g} --t-energy {args.t_energy:g}")
    print("# rotation–vibration, V = Σa²/2 + 1/(a1 a2 a3); global error at t_err vs heyoka (tol ε); "
          "energy error max over t_energy; cost = median wall time per unit time (compiled solve)")
    print(f"{'method':<12} {'split':<10} {'h':>8} {'µs/unit t':>10} {'ns/step':>9} {'global err':>11} {'max dE/E':>10}")
    for p in points:
        print(f"{p['method']:<12} {p['split']:<10} {p['h']:8.5f} {p['cost']:10.1f} {p['per_step']:9.0f} "
              f"{p['global']:11.2e} {p['energy']:10.2e}")
    for key in ("global", "energy"):
        print(f"\nPareto frontier ({key} error against cost):")
        for p in pareto(points, key):
            print(f"  {p['method']:<12} h={p['h']:<8g} {p['cost']:9.1f} µs/unit t  {key} {p[key]:.2e}")
        for target in TARGETS[key]:
            ok = [p for p in points if p[key] <= target]
            if not ok:
                print(f"  target {key} ≤ {target:g}: no point of the ladders meets it")
                continue
            best = min(ok, key=lambda p: p["cost"])
            other = [p for p in ok if p["split"] != best["split"]]
            line = (f"  target {key} ≤ {target:g}: cheapest {best['method']} ({best['split']}) h={best['h']:g}, "
                    f"{best['cost']:.1f} µs/unit t")
            if other:
                o = min(other, key=lambda p: p["cost"])
                line += f"; cheapest {o['split']}: {o['method']} h={o['h']:g}, {o['cost'] / best['cost']:.2f}× the cost"
            print(line)
    per_step = {m: statistics.median(p["per_step"] for p in points if p["method"] == m)
                for m in ("Strang", "McLachlan2")}
    print(f"\ncost per step (median over h): Strang {per_step['Strang']:.0f} ns (9 sub-flows: 4 rotations about "
          f"a principal axis, 2 trig calls each), McLachlan2 {per_step['McLachlan2']:.0f} ns (2 exact rigid-body "
          "flows: ellipj and 5 Carlson integrals each)")


if __name__ == "__main__":
    main()
