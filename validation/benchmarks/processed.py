"""Processed splittings against the existing ones: work–precision (issue 12, "methods with smaller
error constants": processed methods, Blanes, Casas & Ros 1999).

    python -m validation.benchmarks.processed [--repeats 5] [--t-energy 10000] [--only rigid,cartesian,chart]

A processed method runs π⁻¹ once on y0, its kernel K for every step, and π on each saved state
(``integrators.processed.run_processed``); every contender here walks its plan with the same compiled
executor (``integrators.compiled.run_splitting``), so the costs differ only by the plans.

Problems and contenders:

* ``rigid``: the free rigid body of ``validation.benchmarks.run.rigid_system`` on its chart
  (parts h1, h2, h3): Strang, Yoshida4, Suzuki4, McLachlan4, KahanLi6 and the processed
  ``LIE_TROTTER_P4`` (``integrators.processed``); global error against method ``Exact`` (the exact
  flow) at t = 1, 2, …, ``--t-err``.
* ``cartesian``: the harmonic + polytrope Riemann ellipsoid (case ``riemann_harmonic_polytrope``, the
  long-time study's) on the Cartesian form (drift, kick): McLachlan2, BlanesMoanRKN4, BlanesMoanRKN6
  and the processed RKN kernels of ``integrators.processed``; global error in (ξ, ξ̇) against
  BlanesMoanRKN6 at h = 0.005 (its error there, ~1e-14 · 9e-7 · t, is below round-off).
* ``chart``: the same ellipsoid on the chart's five parts (K, h1, h2, h3, V): Strang, Yoshida4 and
  ``LIE_TROTTER_P4``, energy only (the chart guard of 0.5 rad per step is not applied here).

Per method and step h: the largest relative energy error |E/E0 − 1| over t ≤ ``--t-energy`` (saved
every unit of time, post-processed), the largest global error over t ≤ ``--t-err``, and the cost per
unit of simulated time of the kernel's steps alone (one launch of the compiled executor over
t ≈ 100, no saves), each timing repeated until it lasts ≥ 0.2 s, the repetitions of all runs
interleaved (round-robin), the median kept; "with π" adds what π costs with an output every unit
of time, its sub-flows at the kernel's cost per sub-flow (``run_processed`` itself launches three
times, one launch parallel over the saved states: ms of overhead that a compiled π would not pay).
For each target: the cheapest run that meets it, and the cost at which each method's ladder reaches
it (log–log interpolation), best processed against best other.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import integrators as itg
from integrators import compiled as C
from integrators import processed as P
from validation.benchmarks.exact_rigid import Timed

COMMAND = "python -m validation.benchmarks.processed"
TARGETS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-10)


def _plan_of(name, parts):
    return itg.METHODS[name].plan(tuple(parts))


def rigid_contenders():
    from validation.benchmarks.run import rigid_system

    body, y0 = rigid_system()
    parts = tuple(body.splitting)
    ladder = (0.2, 0.1, 0.05, 0.025, 0.0125)  # h per Strang-equivalent stage (4 sub-flows on 3 parts)
    runs = []
    for name, units in (("Strang", 1), ("Yoshida4", 3), ("Suzuki4", 5), ("McLachlan4", 5), ("KahanLi6", 9)):
        runs += [(name, _plan_of(name, parts), None, units * hs) for hs in ladder]
    for table in P.CHART_TABLES.values():
        runs += [(table.name, table.kernel_plan(parts), table.processor_plan(parts), table.units * hs)
                 for hs in ladder]
    return body, y0, body.kernels, runs


def cartesian_contenders():
    from validation import cases
    from validation.study.tasks import case_model, case_state0

    c = cases.get("riemann_harmonic_polytrope")
    model, y_chart = case_model(c), case_state0(c)
    kern = model.cartesian_kernels
    y0 = model.to_cartesian_flat(y_chart)
    runs = []
    ladders = {"McLachlan2": (0.4, 0.2, 0.1, 0.05), "BlanesMoanRKN4": (1.0, 0.8, 0.5, 0.25, 0.125),
               "BlanesMoanRKN6": (1.5, 1.0, 0.8, 0.5, 0.25)}
    for name, hs in ladders.items():
        m = itg.METHODS[name]
        plan = m.plan(*m.table.cartesian_groups)
        runs += [(name, plan, None, h) for h in hs]
    for table in P.RKN_TABLES.values():
        runs += [(table.name, table.kernel_plan(), table.processor_plan(), h) for h in table.ladder]
    return model, y0, kern, runs


def chart_contenders():
    from validation import cases
    from validation.study.tasks import case_model, case_state0

    c = cases.get("riemann_harmonic_polytrope")
    model, y0 = case_model(c), case_state0(c)
    parts = tuple(model.splitting)
    runs = [("Strang", _plan_of("Strang", parts), None, h) for h in (0.2, 0.1, 0.05)]
    runs += [("Yoshida4", _plan_of("Yoshida4", parts), None, h) for h in (0.3, 0.15, 0.075)]
    for table in P.CHART_TABLES.values():
        runs += [(table.name, table.kernel_plan(parts), table.processor_plan(parts), table.units * h)
                 for h in (0.1, 0.05, 0.025)]
    return model, y0, model.kernels, runs


def _states(kern, plan, processor, y0, h, n, every):
    if processor is None:
        mi, mf = C.plan_arrays(kern, plan)
        return C.run_splitting(kern, mi, mf, y0, h, n, save_every=every).states
    return P.run_processed(kern, plan, processor, y0, h, n, save_every=every)


def measure(problem, repeats=5, t_energy=1e4, t_err=100.0, energy=None, reference=None):
    """Rows (method, h, flows per step, energy error, global error, cost µs / unit t)."""
    model, y0, kern, runs = problem
    rows, timers = [], []
    E0 = float(energy(y0))
    ref = reference(y0, t_err) if reference is not None else None
    for name, plan, proc, h in runs:
        every = max(1, int(round(1.0 / h)))
        dt = every * h
        n = int(round(t_energy / dt)) * every
        st = _states(kern, plan, proc, y0, h, n, every)
        try:
            with np.errstate(all="ignore"):
                e = np.abs(energy(st) / E0 - 1.0)
            e_max = float(np.nanmax(e)) if np.all(np.isfinite(e)) else float("inf")
        except ValueError:  # a chart run that blew up (an axis through zero): the energy has no value
            e_max = float("inf")
        g = float("nan")
        if ref is not None:
            k = int(round(t_err / dt))
            t_ref, y_ref = ref
            tt = dt * np.arange(k + 1)
            idx = np.searchsorted(t_ref, tt - 1e-9)
            ok = (idx < t_ref.size) & (np.abs(t_ref[np.minimum(idx, t_ref.size - 1)] - tt) < 1e-9)
            g = float(np.max(np.abs(st[: k + 1][ok] - y_ref[idx[ok]]))) if ok.any() else float("nan")
            if not np.isfinite(g):
                g = float("inf")
        # the kernel's steps alone over t ≈ 100, one launch (run_processed's three launches, one of
        # them parallel over the saved states, cost ~ms: a prototype's overhead, not the method's)
        n_time = max(int(round(100.0 / h)), 1)
        mi, mf = C.plan_arrays(kern, plan)
        fn = (lambda mi=mi, mf=mf, h=h, n=n_time: C.run_splitting(kern, mi, mf, y0, h, n, save_every=n))
        timer = Timed(fn, f"{name} h={h:g}")
        timers.append((timer, n_time * h))
        flows = len(plan) - (1 if plan[0][0] == plan[-1][0] else 0)
        rows.append(dict(method=name, h=h, flows=flows, energy=e_max, glob=g, processor=len(proc or ())))
    for t, _ in timers:
        t.calibrate()
    for _ in range(repeats):  # interleaved: a burst of load hits every run alike
        for t, _ in timers:
            t.run()
    for row, (t, span) in zip(rows, timers):
        row["cost"] = 1e6 * t.median / span
        # with an output every unit of time, π costs its sub-flows once per output: at the kernel's
        # cost per sub-flow, a fraction processor / (flows · steps per unit time) on top
        row["cost_pi"] = row["cost"] * (1.0 + row["processor"] / (row["flows"] * (1.0 / row["h"])))
    return rows


def winners(rows, key, targets=TARGETS):
    out = []
    for eps in targets:
        ok = sorted((r for r in rows if r[key] <= eps), key=lambda r: r["cost"])
        if not ok:
            out.append((eps, None, None))
            continue
        best = ok[0]
        other = next((r for r in ok if r["method"] != best["method"]), None)
        out.append((eps, best, other))
    return out


def cost_to_reach(rows, key, eps):
    """Cost per unit time at which one method's runs reach error ``eps``: log–log interpolation
    between the two runs of its ladder that bracket ``eps`` (the ladder's points are where the runs
    are; a target between them would otherwise go to whichever method has a point just below it).
    ``(cost, exact)``: exact False when even the cheapest run is below ``eps`` (its cost is an upper
    bound); None when no run reaches it."""
    # an exact zero (method Exact's global error) meets every target
    pts = sorted(((r["cost"], max(r[key], 1e-300)) for r in rows if np.isfinite(r[key])), key=lambda p: p[0])
    for i, (c, e) in enumerate(pts):
        if e <= eps:
            if i == 0:
                return c, False
            c0, e0 = pts[i - 1]
            if e0 <= eps:
                return c0, True
            f = (np.log(eps) - np.log(e0)) / (np.log(e) - np.log(e0))
            return float(np.exp(np.log(c0) + f * (np.log(c) - np.log(c0)))), True
    return None


def interpolated(rows, key, targets=TARGETS):
    """{target: {method: (cost, exact)}} from :func:`cost_to_reach`."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    return {eps: {m: cost_to_reach([r for r in rows if r["method"] == m], key, eps) for m in methods}
            for eps in targets}


def report(title, rows):
    print(f"\n## {title}\n")
    print("| method | h | flows / step | energy max | global max | cost (µs / unit t) | processor flows | "
          "cost with π per unit t |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['method']} | {r['h']:g} | {r['flows']} | {r['energy']:.3g} | {r['glob']:.3g} | "
              f"{r['cost']:.3g} | {r['processor'] or '—'} | {r['cost_pi']:.3g} |")
    for key, label in (("energy", "energy error"), ("glob", "global error")):
        if all(not np.isfinite(r[key]) for r in rows):
            continue
        print(f"\n| {label} ≤ | cheapest | cost | next other method | ratio |\n|---|---|---|---|---|")
        for eps, best, other in winners(rows, key):
            if best is None:
                print(f"| {eps:g} | — | — | — | — |")
                continue
            nxt = f"{other['method']} (h = {other['h']:g})" if other else "—"
            ratio = f"{other['cost'] / best['cost']:.2f}" if other else "—"
            print(f"| {eps:g} | {best['method']} (h = {best['h']:g}) | {best['cost']:.3g} | {nxt} | {ratio} |")
        names = set(P.CHART_TABLES) | set(P.RKN_TABLES)
        print(f"\nInterpolated along each ladder ({label}, µs / unit t; '≤': the cheapest run is already below "
              "the target): the best processed (kernel alone / with π per output) and the best other method, "
              "and the ratio other / processed (> 1: processed cheaper)\n")
        print("| target | best processed | kernel alone | with π | best other | cost | ratio (alone) | "
              "ratio (with π) |\n|---|---|---|---|---|---|---|---|")
        inter = interpolated(rows, key)
        inter_pi = interpolated([dict(r, cost=r["cost_pi"]) for r in rows], key)
        for eps in inter:
            got = {m: v for m, v in inter[eps].items() if v is not None}
            pro = min(((m, v) for m, v in got.items() if m in names), key=lambda z: z[1][0], default=None)
            oth = min(((m, v) for m, v in got.items() if m not in names), key=lambda z: z[1][0], default=None)

            def fmt(v):
                return f"{'' if v[1] else '≤ '}{v[0]:.3g}"

            if pro is None or oth is None:
                print(f"| {eps:g} | {pro[0] if pro else '—'} | {fmt(pro[1]) if pro else '—'} | — | "
                      f"{oth[0] if oth else '—'} | {fmt(oth[1]) if oth else '—'} | — | — |")
                continue
            wpi = inter_pi[eps][pro[0]]
            print(f"| {eps:g} | {pro[0]} | {fmt(pro[1])} | {fmt(wpi)} | {oth[0]} | {fmt(oth[1])} | "
                  f"{oth[1][0] / pro[1][0]:.2f} | {oth[1][0] / wpi[0]:.2f} |")


def _exact_row(body, y0, repeats, t_energy):
    """Method Exact (the exact flow, ``liegauge.rigid_exact``) with an output every unit of time: its
    cost is per output, so per unit of time at that spacing; its error is round-off."""
    E0 = float(body.energy(y0))
    sol = itg.solve(body, y0, t_energy, h=1.0, method="Exact")
    e = float(np.max(np.abs(body.energy(sol.states) / E0 - 1.0)))
    timer = Timed(lambda: itg.solve(body, y0, 100.0, h=1.0, method="Exact"), "Exact")
    timer.calibrate()
    for _ in range(repeats):
        timer.run()
    cost = 1e6 * timer.median / 100.0
    return dict(method="Exact (output every 1)", h=1.0, flows=0, energy=e, glob=0.0, processor=0, cost=cost,
                cost_pi=cost)


def _rigid_reference(body):
    def ref(y0, t_err):
        sol = itg.solve(body, y0, t_err, h=0.0125 * 4, method="Exact")  # output every 0.05, exact
        return np.asarray(sol.t), np.asarray(sol.states)

    return ref


def _cartesian_reference(kern):
    m = itg.METHODS["BlanesMoanRKN6"]
    plan = m.plan(*m.table.cartesian_groups)

    def ref(y0, t_err):
        h = 0.005
        every = 10  # saves every 0.05
        mi, mf = C.plan_arrays(kern, plan)
        r = C.run_splitting(kern, mi, mf, y0, h, int(round(t_err / h)), save_every=every)
        return h * r.steps, r.states

    return ref


def main(argv=None):
    ap = argparse.ArgumentParser(prog=COMMAND, description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="interleaved timing repetitions (default 5)")
    ap.add_argument("--t-energy", type=float, default=1e4, help="span of the energy error (default 1e4)")
    ap.add_argument("--t-err", type=float, default=100.0, help="span of the global error (default 100)")
    ap.add_argument("--only", default="rigid,cartesian,chart", help="problems (comma-separated)")
    args = ap.parse_args(argv)
    start = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    t0 = time.perf_counter()
    print(f"# {COMMAND} (started {start}; repeats {args.repeats}, energy over t ≤ {args.t_energy:g}, "
          f"global error over t ≤ {args.t_err:g})")
    only = set(args.only.split(","))
    if "rigid" in only:
        prob = rigid_contenders()
        body = prob[0]
        rows = measure(prob, args.repeats, args.t_energy, args.t_err, energy=body.energy,
                       reference=_rigid_reference(body))
        rows.append(_exact_row(body, prob[1], args.repeats, args.t_energy))
        report("free rigid body (chart: h1, h2, h3); global error in (R, L) against Exact", rows)
    if "cartesian" in only:
        prob = cartesian_contenders()
        model, kern = prob[0], prob[2]

        def energy(Y):
            Y = np.asarray(Y)
            b = Y.shape[:-1]
            return model.cartesian_energy(Y[..., :9].reshape(b + (3, 3)), Y[..., 9:].reshape(b + (3, 3)))

        rows = measure(prob, args.repeats, args.t_energy, args.t_err, energy=energy,
                       reference=_cartesian_reference(kern))
        report("harmonic + polytrope ellipsoid, Cartesian form (drift, kick); global error in (ξ, ξ̇) "
               "against BlanesMoanRKN6 at h = 0.005", rows)
    if "chart" in only:
        prob = chart_contenders()
        model = prob[0]
        rows = measure(prob, args.repeats, min(args.t_energy, 1e3), args.t_err, energy=model.energy)
        report("harmonic + polytrope ellipsoid, chart (K, h1, h2, h3, V); energy over t ≤ 1000", rows)
    print(f"\n(finished in {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
