"""Constrained Lie–Poisson splitting of the incompressible Riemann ellipsoid (issue 7, "Constraint
dynamics"; liegauge/constrained_flows.py): symmetry, the constraint and the invariants to round-off,
bounded energy error, orders 2 (Strang) and 4 (Yoshida4) against an independent DOP853 run of the
model's ``rhs`` (closed-form multiplier), and a Jacobi ellipsoid that stays put.

Model units: M = R0 = 1 (m = 1/5), volume a1a2a3 = 1, SelfGravity(G=1).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import integrators
import liegauge as lg
from liegauge.constrained_flows import ConstrainedRiemannEllipsoid, rattle_drift
from validation.analysis import drift_fraction, fit_order, max_invariant_errors

EPS = np.finfo(float).eps


def make_model(drift="geodesic", potential=None):
    return ConstrainedRiemannEllipsoid(
        potential=potential if potential is not None else lg.potentials.SelfGravity(G=1.0), volume=1.0, drift=drift
    )


def off_equilibrium_state(model):
    """A tumbling, vibrating, non-equilibrium state on the constraint (adot projected onto Σ ȧ/a = 0)."""
    a = np.array([1.3, 1.0, 1 / 1.3])
    ad = np.array([0.1, -0.05, 0.0])
    n = 1 / a
    ad = ad - (n @ ad) / (n @ n) * n
    return model.state(a=a, omega=(0.1, -0.05, 0.5), lam=(0.05, 0.1, -0.2), adot=ad)


@pytest.fixture(scope="module")
def long_run():
    """Strang, RATTLE drift, h = 0.02, 10⁴ steps (≈ 10 s; ≈ 25 rotation periods, ~2π/0.5 each)."""
    model = make_model("rattle")
    y0 = off_equilibrium_state(model)
    sol = integrators.solve(model, y0, 200.0, h=0.02, method="Strang")
    assert sol.status == "success", sol.message
    return model, sol


def test_subflows_and_base_model():
    model = make_model()
    assert sorted(model.subflows) == ["K", "V", "h1", "h2", "h3"]
    # V last: the same method as (K, V, h1, h2, h3) with one ∂V/∂a per step (V commutes with each h_k;
    # test_potential_kick_commutes_with_the_axis_flows measures the two orders against each other)
    assert model.splitting == ("K", "h1", "h2", "h3", "V")
    with pytest.raises(ValueError, match="drift"):
        make_model("euler")


@pytest.mark.parametrize("potential", [None, lg.potentials.Harmonic(k=0.1)], ids=["gravity", "trap-compiled"])
@pytest.mark.parametrize("drift", ["rattle", "geodesic"])
def test_each_subflow_and_the_strang_step_are_symmetric(drift, potential):
    """ψ_{−τ} ∘ ψ_τ = id.  Tolerances: rattle — ≤ 1e-14, a few ulp of the O(1) state (each flow is a
    closed form plus a Newton solve to 4 ulp); geodesic — ≤ 5e-13: 17 Kahan–Li RATTLE substeps, with
    coefficients up to 0.6, accumulate round-off (measured 4.6e-14 for the Strang step).  Both for
    SelfGravity (V's gradient from numpy) and for the trap, whose V kick is compiled too (measured
    3.0e-14)."""
    model = make_model(drift, potential)
    y0 = off_equilibrium_state(model)
    tol = 1e-14 if drift == "rattle" else 5e-13
    for name, flow in model.subflows.items():
        back = flow(flow(y0, 0.05), -0.05)
        assert np.max(np.abs(back - y0)) <= tol, name
    stepper = integrators.get_method("Strang").make_stepper(model, y0, 0.05)
    back = stepper.step(stepper.step(y0, 0.0, 0.05), 0.0, -0.05)
    assert np.max(np.abs(back - y0)) <= tol


def test_rattle_drift_keeps_the_constraint_and_tangency():
    """One large drift (τ = 0.5): c(a') = 0 to round-off (≤ 4 ulp, the Newton stop) and g(a')·p' = 0."""
    model = make_model("rattle")
    y0 = off_equilibrium_state(model)
    a1, p1 = rattle_drift(model.axes(y0), model.p(y0), 0.5, model.m, model.volume)
    assert abs(np.prod(a1) - 1.0) <= 4 * EPS
    g = np.array([a1[1] * a1[2], a1[0] * a1[2], a1[0] * a1[1]])
    assert abs(g @ p1) <= 4 * EPS * np.linalg.norm(g) * np.linalg.norm(p1)


def test_constraint_and_invariants_over_ten_thousand_steps(long_run):
    """Tolerances from the brief: volume error ≤ 1e-13 (the RATTLE Newton stops at 4 ulp, and the
    kicks and rotations do not move a; measured 5.6e-16), |L|², |C|², L_lab, K ≤ 1e-12 relative
    (only the exact rotations touch R, S, L, C; measured ≤ 4.1e-14 after 10⁴ steps: round-off
    random walk ~ √N ulp)."""
    model, sol = long_run
    inv = model.invariants(sol.states)
    err = max_invariant_errors(model, sol.states)
    assert np.max(np.abs(inv["volume_error"])) <= 1e-13
    assert np.max(np.abs(inv["volume_rate"])) <= 1e-13  # Σ ȧ/a = g·p/(mP): the projection, round-off
    for key in ("casimir_L", "casimir_C", "L_lab", "kelvin"):
        assert err[key] <= 1e-12, (key, err[key])


def test_energy_error_is_bounded_without_drift(long_run):
    """A symmetric, symplectic-on-T*M method: the energy error oscillates at O(h²) without a trend.
    Measured: max|ΔE| = 3.6e-6 in each half of the run, fitted slope × T = −1.8e-8.  Tolerances:
    the second half's amplitude ≤ 1.5 × the first's (a linear drift of the size of the amplitude would
    double it), and slope × T ≤ 0.05 × amplitude; the O(h²) amplitude ≤ 1e-5 (≈ 3 × measured)."""
    model, sol = long_run
    E = model.energy(sol.states)
    dE = E - E[0]
    half = len(dE) // 2
    amp1, amp2 = np.max(np.abs(dE[:half])), np.max(np.abs(dE[half:]))
    assert amp1 <= 1e-5
    assert amp2 <= 1.5 * amp1
    assert drift_fraction(sol.t, dE) <= 0.05  # |slope| × T / max |ΔE|


def test_default_geodesic_drift_keeps_the_invariants():
    """The default drift over 10³ steps (h = 0.02, Strang): the same round-off tolerances as above."""
    model = make_model("geodesic")
    sol = integrators.solve(model, off_equilibrium_state(model), 20.0, h=0.02, method="Strang")
    assert sol.status == "success", sol.message
    inv = model.invariants(sol.states)
    err = max_invariant_errors(model, sol.states)  # against y0, SPEC §7 norms
    assert np.max(np.abs(inv["volume_error"])) <= 1e-13
    for key in ("casimir_L", "casimir_C", "L_lab", "kelvin"):
        assert err[key] <= 1e-12, (key, err[key])


@pytest.fixture(scope="module")
def reference():
    """DOP853 (scipy) at rtol = atol = 1e-13 on the model's rhs — the closed-form multiplier μ, an
    implementation independent of the sub-flows; its error (≲ 1e-11) is below the smallest
    splitting error measured (5.6e-8)."""
    model = make_model()
    y0 = off_equilibrium_state(model)
    T = 2.0
    ref = solve_ivp(model.flat_rhs, (0.0, T), y0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    return y0, T, ref


@pytest.mark.parametrize(
    "method, drift, order, expected",
    [
        ("Strang", "rattle", None, 2),
        ("Strang", "geodesic", None, 2),
        ("Yoshida4", "geodesic", None, 4),
        # a single RATTLE drift may not be merged at the composition's stage boundaries: put K last
        ("Yoshida4", "rattle", ("V", "h1", "h2", "h3", "K"), 4),
    ],
)
def test_convergence_order(reference, method, drift, order, expected):
    """Fitted slope of log(max error at T = 2) vs log h over h = 0.1, 0.05, 0.025 within 0.35 of the
    order (brief).  Measured: Strang 2.00 (both drifts); Yoshida4 4.02 (geodesic), 4.01 (rattle, K last)."""
    y0, T, ref = reference
    model = make_model(drift)
    hs = [0.1, 0.05, 0.025]
    errs = [np.max(np.abs(integrators.solve(model, y0, T, h=h, method=method, order=order).y_final - ref)) for h in hs]
    slope = fit_order(hs, errs)["order"]  # the one harness (3 points, none on the plateau)
    assert abs(slope - expected) <= 0.35, (errs, slope)


def test_yoshida4_with_merged_rattle_drifts_drops_to_order_two(reference):
    """Documented limitation: merge_plan joins the K/2 entries at the stage boundaries, which is exact
    only for an exact flow; a single RATTLE step then leaves an O(h³) local error (measured slope 2.8
    over h = 0.1 … 0.025, tending to 2).  The default geodesic drift avoids this."""
    y0, T, ref = reference
    model = make_model("rattle")
    hs = [0.1, 0.05, 0.025]
    errs = [np.max(np.abs(integrators.solve(model, y0, T, h=h, method="Yoshida4").y_final - ref)) for h in hs]
    slope = fit_order(hs, errs)["order"]  # the one harness (3 points, none on the plateau)
    assert slope < 3.5


def test_jacobi_equilibrium_stays_put():
    """Jacobi ellipsoid b/a = 0.7 (liegauge.equilibria; πGρ = 1 units converted by ``state``) under
    Strang, h = 0.02, 1000 steps (≈ 1.6 rotation periods, Ω = 0.52): with p = 0, L1 = C1 = L2 = C2 = 0
    and λ = 0 the projected V and h3 kicks cancel to the equilibrium's residual force, so the state is
    (to that residual) a fixed point of the step — measured axis deviation 2.8e-12 (5.7e-12 at h = 0.01,
    i.e. not an O(h²) effect but the residual force growing over T).  Tolerance 1e-9: the relative
    force residual that ``state`` certifies for the equilibrium (``RelativeEquilibrium.state``, 1e-9);
    an O(h²) modified-equilibrium offset would show as ≈ 4e-4.  The constraint to round-off (≤ 1e-13)."""
    model = make_model()
    eq = lg.equilibria.jacobi(0.7)
    y0 = eq.state(model)
    sol = integrators.solve(model, y0, 20.0, h=0.02, method="Strang")
    assert sol.status == "success", sol.message
    a = model.axes(sol.states)
    dev = np.max(np.abs(a - a[0]) / a[0])
    assert dev <= 1e-9, dev
    assert np.max(np.abs(model.invariants(sol.states)["volume_error"])) <= 1e-13


def test_harmonic_trap_model_also_runs():
    """The nuclear (harmonic) case: Strang keeps the constraint and |L|² over 10³ steps (same tolerances).
    k = 0.1: with k = 1 this initial state is squeezed to a1 ≈ a2 (the chart guard stops it at t = 0.56)."""
    model = make_model("rattle", potential=lg.potentials.Harmonic(k=0.1))
    sol = integrators.solve(model, off_equilibrium_state(model), 20.0, h=0.02, method="Strang")
    assert sol.status == "success", sol.message
    inv = model.invariants(sol.states)
    assert np.max(np.abs(inv["volume_error"])) <= 1e-13
    assert max_invariant_errors(model, sol.states)["casimir_L"] <= 1e-12


# ------------------------------------------------------------------------------------------
# the compiled path (issue 10): liegauge/kernels_constrained.py through integrators.solve
# ------------------------------------------------------------------------------------------
# Potentials with a compiled encoding (liegauge.kernels.encode_potential); SelfGravity above runs
# the same kernels from Python (model.kernels is None until it gets an encoding).  k = 0.1: the
# harmonic-trap case of test_harmonic_trap_model_also_runs (min gap 0.058 over t = 200).
TRAP = lg.potentials.Harmonic(k=0.1)


def harmonic_custom():
    """The trap as a Custom potential: no compiled encoding, so ∂V/∂a comes from numpy."""
    return lg.potentials.Custom(lambda a: 0.05 * np.sum(np.square(a), axis=-1), lambda a: 0.1 * np.asarray(a, float))


def incompressible(potential=TRAP):
    return lg.IncompressibleRiemannEllipsoid(potential=potential, volume=1.0)


def solve_numpy(model, y0, *args, **kwargs):
    """solve() on its numpy path (compiled=False): PlanStepper walking ``model.subflows``."""
    return integrators.solve(model, y0, *args, compiled=False, **kwargs)


#: (method, model factory, part order) of the compiled-path tests
COMPILED_CASES = [
    ("Strang", lambda: make_model("rattle", TRAP), None),
    ("Strang", lambda: make_model("geodesic", TRAP), None),
    ("Yoshida4", lambda: make_model("rattle", TRAP), ("V", "h1", "h2", "h3", "K")),  # K last: see the module
    ("Yoshida4", lambda: make_model("geodesic", TRAP), None),
    ("RKMK4", incompressible, None),
]
COMPILED_IDS = ["Strang-rattle", "Strang-geodesic", "Yoshida4-rattle", "Yoshida4-geodesic", "RKMK4-incompressible"]


def test_kernels_only_for_compiled_potentials_and_exact_classes():
    model = make_model("geodesic", TRAP)
    assert model.kernels.name == "ConstrainedRiemannEllipsoid"
    assert incompressible().kernels.name == "IncompressibleRiemannEllipsoid"
    with pytest.warns(lg.kernels.SlowPathWarning, match=r"Custom\('custom'\) is pure Python"):
        assert make_model("geodesic", harmonic_custom()).kernels is None
    with pytest.warns(lg.kernels.SlowPathWarning, match=r"Custom\('custom'\) is pure Python"):
        assert incompressible(harmonic_custom()).kernels is None

    class MyEllipsoid(ConstrainedRiemannEllipsoid):  # no physics changed: the same kernels
        pass

    assert MyEllipsoid(potential=TRAP).kernels.name == "ConstrainedRiemannEllipsoid"

    class Stiffer(ConstrainedRiemannEllipsoid):  # overrides a sub-flow: its own physics, numpy path
        def _run_subflow(self, part, y, tau):
            return super()._run_subflow(part, y, 2.0 * tau)

    with pytest.warns(lg.kernels.SlowPathWarning, match="Stiffer overrides _run_subflow"):
        assert Stiffer(potential=TRAP).kernels is None


@pytest.mark.parametrize("method, make, order", COMPILED_CASES, ids=COMPILED_IDS)
def test_solve_takes_the_compiled_path_and_matches_the_python_walk(method, make, order):
    """The compiled path is taken, and it reproduces solve()'s numpy path, which walks the plan (or
    RKMK's stages) in Python over the same kernels.  Splittings: the same kernel in both, measured
    identical to the bit; RKMK4: the numpy path's exp/dexpinv are numpy's (only the generator is
    shared), measured 4.9e-14 after 1000 steps.  Tolerance 2e-12 relative: RUN_RTOL of
    tests/integrators/test_compiled.py (round-off carried along a trajectory)."""
    model = make()
    y0 = off_equilibrium_state(model)
    kw = dict(h=0.02, method=method, order=order, save_every=10)
    sol = integrators.solve(model, y0, 20.0, **kw)
    assert sol.status == "success", sol.message
    assert sol.stats["fast_path"] == f"numba ({model.kernels.name} kernels)"
    ref = solve_numpy(model, y0, 20.0, **kw)
    assert "fast_path" not in ref.stats
    assert ref.message == sol.message and np.array_equal(ref.t, sol.t)
    assert np.max(np.abs(sol.states - ref.states)) <= 2e-12 * np.max(np.abs(ref.states))


@pytest.mark.parametrize("drift", ["rattle", "geodesic"])
def test_compiled_run_keeps_constraint_and_invariants_over_ten_thousand_steps(drift):
    """Compiled Strang, h = 0.02, 10⁴ steps.  Volume error ≤ 4e-15: the Newton stop (4 ulp of max a ≈
    1.3 in a; the kicks and rotations do not move a) plus the rounding of a1a2a3 (measured 6.7e-16);
    Σ ȧ/a ≤ 1e-14 (g·p = 0 to the round-off of the projections; measured 1.4e-16; an unprojected kick
    gives ~1e-2); L_lab, K, |L|², |C|² ≤ 1e-13 relative (brief; only exact rotations touch R, S, L, C,
    and each changes a norm by ~1 ulp: a random walk ~√(10⁵ rotations) ulp ≈ 4e-14, measured ≤ 4.9e-14)."""
    model = make_model(drift, TRAP)
    sol = integrators.solve(model, off_equilibrium_state(model), 200.0, h=0.02, method="Strang")
    assert sol.status == "success", sol.message
    assert "fast_path" in sol.stats and sol.stats["steps"] == 10_000
    inv = model.invariants(sol.states)
    err = max_invariant_errors(model, sol.states)  # against y0, SPEC §7 norms
    assert np.max(np.abs(inv["volume_error"])) <= 4e-15
    assert np.max(np.abs(inv["volume_rate"])) <= 1e-14
    for key in ("casimir_L", "casimir_C", "L_lab", "kelvin"):
        assert err[key] <= 1e-13, (key, err[key])


def test_compiled_rkmk4_keeps_the_group_invariants_over_ten_thousand_steps():
    """RKMK4 on the incompressible model, compiled, h = 0.02, 10⁴ steps: every update is a group
    element acting on the state, so L_lab, K and the Casimirs hold to round-off (≤ 1e-13 as above;
    measured ≤ 1.6e-14), while the constraint is kept only to the method's order: the multiplier
    keeps P̈ = 0, so the O(h⁴) velocity defects of the steps add up to a linear drift of the volume
    (measured 2.5e-5 at t = 200, not round-off: what ``project=True`` of test_constraint_projection.py
    is for; bounds 1e-10 and 1e-3 bracket it by orders of magnitude)."""
    model = incompressible()
    sol = integrators.solve(model, off_equilibrium_state(model), 200.0, h=0.02, method="RKMK4")
    assert sol.status == "success", sol.message
    assert "fast_path" in sol.stats and sol.stats["steps"] == 10_000
    inv = model.invariants(sol.states)
    err = max_invariant_errors(model, sol.states)  # against y0, SPEC §7 norms
    for key in ("casimir_L", "casimir_C", "L_lab", "kelvin"):
        assert err[key] <= 1e-13, (key, err[key])
    assert 1e-10 < np.max(np.abs(inv["volume_error"])) < 1e-3


def test_compiled_harmonic_equilibrium_stays_put():
    """The trap's rigidly rotating equilibrium b/a = 0.6, c/a = 0.5 (``equilibria.harmonic``; the
    compiled counterpart of the Jacobi test above, whose SelfGravity is not compiled yet), compiled
    Strang with the geodesic drift at h = 0.02 for 10⁴ steps: a fixed point of the step up to the
    equilibrium's certified force residual, as for Jacobi (tolerance 1e-9, ``RelativeEquilibrium.state``;
    measured 0: the axes do not move by one ulp); an O(h²) modified-equilibrium offset would be ≈ 1e-3."""
    model = make_model("geodesic", lg.potentials.Harmonic(k=1.0))
    y0 = lg.equilibria.harmonic(0.6, 0.5).state(model)
    sol = integrators.solve(model, y0, 200.0, h=0.02, method="Strang", save_every=100)
    assert sol.status == "success", sol.message
    assert "fast_path" in sol.stats
    a = model.axes(sol.states)
    assert np.max(np.abs(a - a[0]) / a[0]) <= 1e-9


@pytest.fixture(scope="module")
def trap_reference():
    """DOP853 at rtol = atol = 1e-13 on the trap model's rhs (the closed-form multiplier, compiled
    generator; independent of the sub-flows), T = 2; its error is below the smallest method error
    measured (5.2e-8)."""
    model = make_model("geodesic", TRAP)
    y0 = off_equilibrium_state(model)
    T = 2.0
    ref = solve_ivp(model.flat_rhs, (0.0, T), y0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    return y0, T, ref


@pytest.mark.parametrize(
    "method, make, order, expected",
    [(m, mk, o, e) for (m, mk, o), e in zip(COMPILED_CASES, (2, 2, 4, 4, 4))],
    ids=COMPILED_IDS,
)
def test_compiled_convergence_order(trap_reference, method, make, order, expected):
    """Fitted order of the compiled runs, as ``test_convergence_order``: slope of log(max error at
    T = 2) vs log h over h = 0.1, 0.05, 0.025 within 0.35 of the declared order (STYLE.md).  Measured:
    Strang 2.00 (both drifts), Yoshida4 4.01 (both), RKMK4 4.08."""
    y0, T, ref = trap_reference
    model = make()
    hs = [0.1, 0.05, 0.025]
    errs = []
    for h in hs:
        sol = integrators.solve(model, y0, T, h=h, method=method, order=order)
        assert "fast_path" in sol.stats and sol.status == "success", sol.message
        errs.append(np.max(np.abs(sol.y_final - ref)))
    slope = fit_order(hs, errs)["order"]  # the one harness (3 points, none on the plateau)
    assert abs(slope - expected) <= 0.35, (errs, slope)


def test_uncompiled_potential_takes_numpy_gradient_only():
    """A potential with no compiled encoding (the trap written as Custom) runs the same kernels with
    ∂V/∂a from numpy: its sub-flows, generator and multiplier agree with the compiled trap's to round-off
    (≤ 1e-15: the same arithmetic but for the order of two additions in the generator; measured 0 for
    the sub-flows, 2e-17 for the generator), and solve() runs it on the numpy path (no fast_path) to
    the compiled trap's trajectory (2e-12, as above; measured identical)."""
    compiled, custom = make_model("geodesic", TRAP), make_model("geodesic", harmonic_custom())
    y0 = off_equilibrium_state(compiled)
    Y = np.stack([y0, compiled.subflows["h3"](y0, 0.3)])  # a batch
    for name in compiled.subflows:
        assert np.max(np.abs(custom.subflows[name](Y, 0.1) - compiled.subflows[name](Y, 0.1))) <= 1e-15, name
    assert np.max(np.abs(custom.generator(Y) - compiled.generator(Y))) <= 1e-15
    assert np.max(np.abs(custom.multiplier(Y) - compiled.multiplier(Y))) <= 1e-15
    # the V kick is projected: the volume rate Σ ȧ/a stays 0 to a few ulps of its terms (|ȧ/a| ≲ 0.5;
    # the unprojected kick −τ∇V = −0.1 τ a would give Σ ȧ/a = −0.1 τ · 3/m = −0.75)
    assert abs(custom.constraint_residual(custom.subflows["V"](y0, 0.5))[1]) <= 1e-15
    with pytest.warns(lg.kernels.SlowPathWarning, match="runs the generic numpy path"):  # and says so
        a_sol = integrators.solve(custom, y0, 20.0, h=0.02, method="Strang", save_every=100)
    b_sol = integrators.solve(compiled, y0, 20.0, h=0.02, method="Strang", save_every=100)
    assert "fast_path" not in a_sol.stats and "fast_path" in b_sol.stats
    assert np.max(np.abs(a_sol.states - b_sol.states)) <= 2e-12 * np.max(np.abs(b_sol.states))


def test_drift_failures_are_errors_and_statuses():
    """A drift far beyond the surface's curvature scale: ValueError from the sub-flow (Newton does not
    converge, the root lies on another branch, or the geodesic drift would need > 10⁶ substeps), and
    from solve() status diverged with the same words on the compiled and the numpy path."""
    a = np.array([1.3, 1.0, 1 / 1.3])
    n = 1 / a
    p = np.array([0.1, -0.05, 0.0])
    p = 0.2 * (p - (n @ p) / (n @ n) * n)
    with pytest.raises(ValueError, match="did not converge"):
        rattle_drift(a, p, 1e6, 0.2, 1.0)
    with pytest.raises(ValueError, match="another branch"):
        rattle_drift(a, p, 1e2, 0.2, 1.0)
    for drift, h, words in (("rattle", 1e6, "did not converge"), ("geodesic", 1e4, "substeps")):
        model = make_model(drift, TRAP)
        y0 = model.state(a=a, adot=p / model.m)  # no rotation: the chart guard does not stop it first
        sol = integrators.solve(model, y0, 3 * h, h=h, method="Strang")
        ref = solve_numpy(model, y0, 3 * h, h=h, method="Strang")
        assert "fast_path" in sol.stats and "fast_path" not in ref.stats
        assert sol.status == ref.status == "diverged" and words in sol.message
        assert sol.message == ref.message
        assert len(sol.t) == len(ref.t) == 1  # the first step failed; y0 is kept


def test_potential_kick_commutes_with_the_axis_flows():
    """V and every h_k fix a, and their momentum kicks do not depend on p (nor do the h_k rotations),
    so the flows commute: Strang in the order (K, h1, h2, h3, V), with V once per step (the default), is
    the Strang step in the order (K, V, h1, h2, h3) (V twice) up to round-off — the cheaper order when
    ∂V/∂a is expensive (self-gravity).
    Compiled, 100 steps of h = 0.02: measured 1.6e-15 apart; tolerance 1e-13, ~50 ulps of the O(1) state
    (round-off carried along the run; over 10³ steps it grows to 2e-12 near the run's closest approach
    to a1 = a2); swapping the non-commuting K and V instead makes them differ by 2.9e-5."""
    model = make_model("geodesic", TRAP)
    y0 = off_equilibrium_state(model)
    assert model.splitting == ("K", "h1", "h2", "h3", "V")
    one = integrators.solve(model, y0, 2.0, h=0.02, method="Strang", order=("K", "V", "h1", "h2", "h3"))
    two = integrators.solve(model, y0, 2.0, h=0.02, method="Strang")
    assert "fast_path" in one.stats and "fast_path" in two.stats
    assert np.max(np.abs(one.states - two.states)) <= 1e-13


@pytest.mark.parametrize("method", ["RK4", "CF4", "CG3", "RKMK4", "RKMK45"])
def test_incompressible_model_runs_every_lie_and_classical_method_compiled(method):
    """The incompressible Jacobi ellipsoid (self-gravity, the closed-form pressure) on the compiled
    path for the Lie-group and classical methods, against the numpy path over t = 5: fixed steps
    to 2e-12 (RUN_RTOL of tests/integrators/test_compiled.py: round-off along the run); RKMK45 at
    the same times (save_at) to 1e-9 (its steps shift by round-off in the error norm, rtol 1e-10)."""
    model = lg.IncompressibleRiemannEllipsoid(potential=lg.potentials.SelfGravity(1.0))
    y0 = off_equilibrium_state(model)
    kw = dict(rtol=1e-10, atol=1e-12, save_at=np.linspace(0, 5, 6)) if method == "RKMK45" else dict(h=0.05)
    a = integrators.solve(model, y0, 5.0, method=method, **kw)
    b = integrators.solve(model, y0, 5.0, method=method, compiled=False, **kw)
    assert a.success and b.success and "fast_path" in a.stats and "fast_path" not in b.stats
    tol = 1e-9 if method == "RKMK45" else 2e-12
    assert np.max(np.abs(a.states - b.states)) <= tol * max(1.0, np.max(np.abs(b.states)))
