"""Per-step cost of the compiled constrained splitting (issue 10), against the compiled Riemann ellipsoid.

    python -m validation.benchmarks.constrained                 # 9 interleaved repetitions, ~10 s
    python -m validation.benchmarks.constrained --repeats 15 --min-time 0.3

Target (issue 10, "One compiled implementation of every model"): the Strang step of the
incompressible Jacobi ellipsoid with the constrained sub-flows (``ConstrainedRiemannEllipsoid``,
geodesic drift, h = 0.2) costs at most 6× the Strang step of the compiled harmonic + polytrope
``RiemannEllipsoid``.

Systems:

* constrained: the Jacobi ellipsoid b/a = 0.7 (``liegauge.equilibria.jacobi(0.7)``, the
  ``jacobi_stable`` case of ``validation.cases``: SelfGravity(G = 1), M = R0 = 1, a1a2a3 = 1) when its
  potential has a compiled encoding; until then (``ConstrainedRiemannEllipsoid.kernels`` is None for
  SelfGravity) the harmonic-trap equilibrium of the same kind, ``equilibria.harmonic(0.6, 0.5)`` in
  V = ½ Σ a² (the ``harmonic_nuclear`` case) — the output says which.  Both are rigidly rotating
  figures (p = 0), where a drift is one Kahan–Li pass of 17 RATTLE steps with one Newton iteration
  each.  A second line times the same model from a perturbed state (axes ±1e-3, ȧ ~ 1e-3, the
  ``jacobi_perturbed`` recipe): p ≠ 0, so Newton takes more iterations; a third times the part order
  (K, h1, h2, h3, V), the same method (V commutes with every h_k) with one potential gradient per
  step instead of two — the cheaper order once V is the self-gravity's elliptic integrals;
* reference: ``RiemannEllipsoid`` in V = (k/2) Σ a² + κ (a1a2a3)^(1−γ), k = 1, γ = 5/3, near its
  rotating triaxial equilibrium a = (1.4, 1, 0.6) (the one of tests/integrators/test_compiled.py), perturbed by
  0.05 so that it oscillates far from the chart singularity; h = 0.01.

Every run goes through ``integrators.compiled.run_splitting`` with the chart guard on (as
``integrators.solve`` runs these models: the guard also switches off the fusing of the last
sub-flow of a step with the first of the next, which a single RATTLE drift would not allow).
The machine is shared and noisy: the repetitions of the measurements are interleaved
(round-robin), each timing lasts at least ``--min-time`` seconds, and the report gives medians;
the ratio is the median of the per-repetition ratios of measurements taken back to back.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

import liegauge as lg
from integrators import METHODS
from integrators import compiled as C
from liegauge._chart import ChartGuard
from liegauge.constrained_flows import ConstrainedRiemannEllipsoid

COMMAND = "python -m validation.benchmarks.constrained"
#: the issue's target: constrained Jacobi Strang step ≤ TARGET × the harmonic + polytrope Riemann step
TARGET = 6.0
H_CONSTRAINED, H_RIEMANN = 0.2, 0.01


def constrained_system():
    """(model, y_eq, y_perturbed, description): the Jacobi ellipsoid b/a = 0.7 (self-gravity, compiled)."""
    model = ConstrainedRiemannEllipsoid(potential=lg.potentials.SelfGravity(G=1.0), volume=1.0, drift="geodesic")
    if model.kernels is None:  # a benchmark of the compiled step must not time the numpy path
        raise SystemExit(f"the constrained Jacobi model has no compiled kernels: {model.slow_path_reason()}")
    eq = lg.equilibria.jacobi(0.7)
    what = "Jacobi ellipsoid b/a = 0.7 (jacobi_stable: SelfGravity(G=1), a1a2a3 = 1)"
    y_eq = eq.state(model)
    y_pert = eq.state(model, da=(1e-3, -1e-3, 0.0), adot=(1e-3, 0.0, -1e-3))
    return model, y_eq, y_pert, what


def riemann_system():
    """The rotating triaxial equilibrium in the harmonic trap with polytropic pressure (∂H/∂a = 0,
    L and C along axis 3; tests/integrators/test_compiled.py ``triaxial_equilibrium``), perturbed by 0.05."""
    a = np.array([1.4, 1.0, 0.6])
    k, gamma = 1.0, 5 / 3
    kappa = k * a[2] ** 2 * np.prod(a) ** (gamma - 1) / (gamma - 1)  # axis 3: trap and pressure balance
    model = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(k) + lg.potentials.Polytrope(kappa, gamma))
    F = model.dV(a)
    s, d = a[0] + a[1], a[0] - a[1]
    Pl, Mn = np.sqrt(model.m * s**3 * (F[0] + F[1])), np.sqrt(model.m * d**3 * (F[0] - F[1]))
    y = model.pack(R=np.eye(3), S=np.eye(3), a=a, p=np.zeros(3), L=[0, 0, (Pl + Mn) / 2], C=[0, 0, (Pl - Mn) / 2])
    y = model.state(a=a + 0.05 * np.array([1.0, -0.6, 0.3]), omega=model.omega(y) + 0.05,
                    lam=model.lam(y) - 0.05, adot=(0.05, -0.03, 0.02))
    return model, y


class Measure:
    """A compiled Strang run of ``n`` steps from ``y0``; ``samples`` in ns per step."""

    def __init__(self, key, label, model, y0, h, order=None):
        self.key, self.label, self.y0, self.h = key, label, y0, h
        self.kern = model.kernels
        if self.kern is None:
            raise RuntimeError(f"{key}: the model has no compiled kernels")
        self.parts, self.coeffs = C.plan_arrays(self.kern, METHODS["Strang"].plan(order or model.splitting))
        self.guard = ChartGuard.limits
        self.n = 1000
        self.samples = []
        self.failed = False

    def _run(self, n):
        t0 = time.perf_counter()
        run = C.run_splitting(self.kern, self.parts, self.coeffs, self.y0, self.h, n, save_every=n, guard=self.guard)
        dt = time.perf_counter() - t0
        self.failed |= bool(run.failed)  # a run that stopped early would fake a fast one
        return dt

    def calibrate(self, min_time):
        """Compile (or load numba's cache), then choose n so that one timing lasts ≥ min_time."""
        self._run(10)
        while (dt := self._run(self.n)) < min_time:
            self.n = int(self.n * max(2.0, 1.2 * min_time / max(dt, 1e-9)))

    def run(self):
        self.samples.append(self._run(self.n) * 1e9 / self.n)

    @property
    def median(self):
        return statistics.median(self.samples)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9, help="interleaved repetitions of every timing (≥ 7)")
    ap.add_argument("--min-time", type=float, default=0.2, help="seconds per timing (≥ 0.2)")
    args = ap.parse_args(argv)
    if args.repeats < 7 or args.min_time < 0.2:
        ap.error("use --repeats ≥ 7 and --min-time ≥ 0.2 (noisy shared machine)")

    model, y_eq, y_pert, what = constrained_system()
    riem, y_r = riemann_system()
    M = [
        Measure("constrained",
                f"constrained Strang (default order K h1 h2 h3 V), geodesic drift, h = {H_CONSTRAINED:g}, "
                "at the equilibrium",
                model, y_eq, H_CONSTRAINED),
        Measure("constrained_perturbed", "the same from the perturbed state (p ≠ 0)", model, y_pert, H_CONSTRAINED),
        # V commutes with h1, h2, h3 (all fix a; their p kicks do not depend on p), so the default order
        # (K, h1, h2, h3, V) is the same method as this one, which evaluates V twice per step, not once
        Measure("constrained_V_twice", "the same at the equilibrium, order (K, V, h1, h2, h3): V twice per step",
                model, y_eq, H_CONSTRAINED, order=("K", "V", "h1", "h2", "h3")),
        Measure("riemann", f"RiemannEllipsoid harmonic + polytrope Strang, h = {H_RIEMANN:g}", riem, y_r, H_RIEMANN),
    ]
    t0 = time.perf_counter()
    for m in M:
        m.calibrate(args.min_time)
    setup = time.perf_counter() - t0
    for _ in range(args.repeats):
        for m in M:
            m.run()
    by = {m.key: m for m in M}
    ratio = statistics.median(a / b for a, b in zip(by["constrained"].samples, by["riemann"].samples))
    ratio_p = statistics.median(a / b for a, b in zip(by["constrained_perturbed"].samples, by["riemann"].samples))

    print(f"Constrained splitting benchmark — `{COMMAND}` ({args.repeats} interleaved repetitions, "
          f"≥ {args.min_time:g} s each, medians)")
    print(f"constrained system: {what}")
    print(f"kernels: {model.kernels.name} vs {riem.kernels.name}; chart guard on")
    print()
    for m in M:
        print(f"  {m.label:95s} {m.median:9.0f} ns/step  (spread {min(m.samples):.0f}–{max(m.samples):.0f}, "
              f"{m.n} steps per timing)")
    print()
    print(f"  ratio constrained / Riemann (at the equilibrium)   {ratio:6.2f}×   target ≤ {TARGET:g}×   "
          f"{'met' if ratio <= TARGET else 'NOT met'}")
    print(f"  ratio constrained / Riemann (perturbed state)      {ratio_p:6.2f}×")
    ratio_v = statistics.median(a / b for a, b in zip(by["constrained_V_twice"].samples, by["riemann"].samples))
    print(f"  ratio constrained / Riemann (order K V h1 h2 h3)   {ratio_v:6.2f}×")
    period_steps = 6.1e5  # the README's 10⁴-period Jacobi run: 6.1·10⁵ Strang steps of h = 0.2
    print(f"  10⁴ rotation periods of the Jacobi ellipsoid (6.1·10⁵ steps of h = 0.2) at this cost: "
          f"{period_steps * by['constrained'].median * 1e-9:.2f} s")
    print()
    bad = [m.key for m in M if m.failed]
    print(f"Notes: compile / cache load and calibration {setup:.1f} s; "
          + ("every timed run reached its last step." if not bad
             else f"runs that stopped early (NaN or chart guard) in {bad}: their timings are void."))
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
