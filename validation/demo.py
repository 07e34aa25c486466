"""``liegauge demo``: integrate one Riemann ellipsoid and print its invariants (a smoke run)."""

from __future__ import annotations

import numpy as np


def add_parser(sub):
    p = sub.add_parser("demo", help="integrate one Riemann ellipsoid with scipy DOP853 and print its invariants")
    p.add_argument("--t-end", type=float, default=20.0, help="final time (default 20)")
    p.set_defaults(func=run)
    return p


def run(args):
    from scipy.integrate import solve_ivp

    import liegauge as lg

    t_end = float(args.t_end)
    if not (np.isfinite(t_end) and t_end > 0):
        raise SystemExit(
            f"liegauge demo: --t-end must be a finite number > 0 (the run starts at t = 0); got {args.t_end!r}"
        )

    # a harmonic trap alone lets an axis pass through zero (det ξ changes sign); polytropic pressure
    # keeps the body in GL+(3): over t = 20 the axes stay in [0.48, 1.33] and 5e-3 away from a_i = a_j
    P = lg.potentials
    model = lg.RiemannEllipsoid(potential=P.Harmonic(k=1.0) + P.Polytrope(kappa=0.5, gamma=5 / 3), mass=1.0, radius=1.0)
    y0 = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2), adot=(0.05, -0.02, 0.03))
    sol = solve_ivp(model.rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-12)
    y1 = sol.y[:, -1]
    inv0, inv1 = model.invariants(y0), model.invariants(y1)
    print(f"{model!r}, t = 0 → {args.t_end:g}, {sol.t.size - 1} DOP853 steps")
    print(f"{'invariant':12s} {'t = 0':>40s} {'relative change':>18s}")
    for key in inv0:
        a, b = np.atleast_1d(inv0[key]), np.atleast_1d(inv1[key])
        rel = np.linalg.norm(b - a) / max(np.linalg.norm(a), 1e-300)
        print(f"{key:12s} {np.array2string(a, precision=12):>40s} {rel:18.3e}")
    a = model.axes(sol.y.T)
    print(
        f"axes stayed in [{a.min():.3f}, {a.max():.3f}], "
        f"closest approach to a_i = a_j: {model.min_gap(sol.y.T).min():.2e}"
    )
    print(
        f"orthogonality defect of R, S at t_end: {model.orthogonality_defect(y1):.2e} (DOP853 does not stay on SO(3))"
    )
    return 0
