"""The fixed-step driver of ``integrators.solve`` (issue 10): a grid that is a description, not an
array; the step budget and the output size settled before anything is allocated; one compiled
launch per solve, serial for one trajectory; saves written in place; and the compiled rhs kernels
that the classical and scipy methods evaluate.

No timings here (performance is measured by ``validation/benchmarks/run.py``); memory is
measured with tracemalloc, which sees numpy's allocations.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

import integrators as itg
import liegauge as lg
from integrators import compiled as C
from integrators import solver
from integrators.solution import Status
from liegauge import SO3
from liegauge import potentials as P

from test_compiled import _EQ_MODEL, _collapse_case, perturbed_equilibrium, random_states


def _body():
    body = lg.RigidBody(inertia=(2.0, 1.0, 2 / 3))
    return body, body.state(L=(np.cos(1.1), 0.0, np.sin(1.1)), R=SO3.exp([0.3, -0.2, 0.9]))


def _peak(fn):
    """(result, peak bytes allocated while fn ran).  Call it on warmed-up paths: loading numba's
    compiled executors on first use allocates ~20 MB of Python objects."""
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


# -- the grid is a description --------------------------------------------------------------------
@pytest.mark.parametrize(
    "t0,t_end,h,save_every,save_at",
    [
        (0.0, 1.0, 0.1, 1, None),  # an integer ratio: the last step absorbs round-off
        (0.0, 1.234, 0.01, 7, None),  # a shortened last step
        (0.5, 3.0, 0.3, 2, None),
        (0.0, 1.0, 0.03, 1, [0.1, 0.33, 0.5, 1.0]),
        (0.0, 2.0, 0.25, 1, [0.0, 0.6, 1.7]),  # t0 saved, t_end not
    ],
)
def test_fixed_grid_description_matches_the_materialised_grid(t0, t_end, h, save_every, save_at):
    """FixedGrid.step/time/saved_times reproduce fixed_grid's arrays bit for bit (the arithmetic
    a + k·h, and the stretch ends as exact copies of the save times)."""
    sa = None if save_at is None else np.asarray(save_at, float)
    starts, steps, times, save = solver.fixed_grid(t0, t_end, h, save_every, sa)
    grid = solver.FixedGrid(t0, t_end, h, save_every, sa)
    assert grid.total == len(steps)
    for g in range(grid.total):
        assert grid.step(g) == (starts[g], steps[g])
    for g in range(grid.total + 1):
        assert grid.time(g) == times[g]
        np.testing.assert_array_equal(grid.saved_times(g), times[: g + 1][save[: g + 1]])
        assert grid.n_saved(g) == int(np.count_nonzero(save[: g + 1]))


@pytest.mark.fault('solve', '`h = 1e-8, t_end = 1e3` (10¹¹ steps, grid of 5.6 TB)',
                   'status `max_steps` at once, < 0.5 MB allocated')
@pytest.mark.parametrize("fast", [True, False], ids=["compiled", "numpy"])
def test_huge_step_count_allocates_no_grid(fast, monkeypatch):
    """h = 1e-8 to t_end = 1e3 is 1e11 steps (a materialised grid: 5.6 TB), over the default
    max_steps = 1e7 before the run starts: solve() returns status max_steps at once, having run
    nothing, and allocates O(1) memory — here below 0.5 MB, against a grid of 5.6 TB and the
    1 GB that running and saving the 1e7 allowed steps would take."""
    body, y0 = _body()
    itg.solve(body, y0, t_end=1e-7, h=1e-8, method="Strang", compiled=fast)  # warm-up (see _peak)
    sol, peak = _peak(lambda: itg.solve(body, y0, t_end=1e3, h=1e-8, method="Strang", compiled=fast))
    assert sol.status is Status.MAX_STEPS and "max_steps = 10000000 is too few" in sol.message
    assert "needs 100000000000 steps" in sol.message
    assert sol.stats["steps"] == 0 and sol.states.shape == (1, 12) and sol.t_final == 0.0
    assert peak < 5e5, f"peak {peak / 1e6:.2f} MB"


def test_output_that_does_not_fit_is_refused_before_allocation(monkeypatch):
    """The issue's case, h = 1e-6 to t_end = 1e4 saving every step with max_steps = 1e10, would
    save 1e10 states (≈ 1 TB): a ValueError that names save_every and h, raised before anything
    of that size is allocated (peak below 1 MB).  With 1 MB of memory available (patched) a
    1e7-state output is refused the same way; save_every large enough for it to fit runs."""
    body, y0 = _body()
    itg.solve(body, y0, t_end=1e-5, h=1e-6, method="RKMK4")  # warm-up (see _peak)
    with pytest.raises(ValueError, match=r"save_every.*h") as err:
        _peak(lambda: itg.solve(body, y0, t_end=1e4, h=1e-6, method="Strang", max_steps=10**10))
    assert "10000000001 saved states" in str(err.value)
    monkeypatch.setattr(solver, "available_memory", lambda: 1 << 20)

    def run():
        with pytest.raises(ValueError, match=r"save_every = \d+ would fit"):
            itg.solve(body, y0, t_end=10.0, h=1e-6, method="RKMK4")

    _, peak = _peak(run)
    assert peak < 1e6
    sol = itg.solve(body, y0, t_end=0.01, h=1e-6, method="Strang", save_every=10**4)
    assert sol.success and len(sol.t) == 2


def test_save_every_step_of_a_million():
    """10⁶ steps saved at every step: 10⁶ + 1 states, the last at t_end (exactly) and equal to
    y_final; the peak memory of the run is at most 1.5× what it returns (the states are written
    in place: no list of states and no stacking copy)."""
    body, y0 = _body()
    n, h = 10**6, 1e-3
    itg.solve(body, y0, t_end=0.1, h=h, method="Strang")  # warm-up (see _peak)
    sol, peak = _peak(lambda: itg.solve(body, y0, t_end=n * h, h=h, method="Strang"))
    assert sol.success and "fast_path" in sol.stats
    assert sol.states.shape == (n + 1, 12) and sol.t.shape == (n + 1,)
    assert sol.t[-1] == n * h == sol.t_final
    np.testing.assert_array_equal(sol.states[-1], sol.y_final)
    np.testing.assert_array_equal(sol.states[0], y0)
    assert np.all(np.diff(sol.t) > 0)
    returned = sol.states.nbytes + sol.t.nbytes
    assert peak <= 1.5 * returned, f"peak {peak / 1e6:.1f} MB for {returned / 1e6:.1f} MB returned"


# -- one launch per solve, serial for one trajectory --------------------------------------------------
def _launches(fn):
    before = dict(C.LAUNCHES)
    out = fn()
    return out, {k: C.LAUNCHES[k] - before[k] for k in before}


def _ensemble_with_a_collapse():
    """Four perturbed equilibria, member 2 driven through a_3 = 0 (it fails after a few steps,
    between two saves, while the others go on)."""
    model = _EQ_MODEL
    Y = perturbed_equilibrium(np.random.default_rng(5), 4)
    a, om, la = model.axes(Y[2]), model.omega(Y[2]), model.lam(Y[2])
    Y[2] = model.state(a=a, omega=om, lam=la, adot=(0.0, 0.0, -4.0), R=model.R(Y[2]), S=model.S(Y[2]))
    return model, Y


LAUNCH_CASES = [
    ("short-last-step", _body, dict(t_end=1.234, h=0.01, method="Strang", save_every=7), "success"),
    ("save_at", _body, dict(t_end=1.0, h=0.03, method="RKMK4", save_at=[0.1, 0.33, 0.5, 1.0]), "success"),
    ("chart-guard-refusal", _collapse_case, dict(t_end=10.0, h=0.05, method="Strang"), "chart_singular"),
    ("ensemble-failure", _ensemble_with_a_collapse, dict(t_end=5.0, h=0.05, method="Strang", save_every=4),
     "chart_singular"),
    ("ensemble-failure-RKMK4", _ensemble_with_a_collapse, dict(t_end=5.0, h=0.05, method="RKMK4", save_every=3),
     "chart_singular"),
]


@pytest.mark.parametrize("case,kwargs,status", [c[1:] for c in LAUNCH_CASES], ids=[c[0] for c in LAUNCH_CASES])
def test_one_launch_per_solve_and_same_answer_as_numpy(case, kwargs, status, monkeypatch):
    """Every solve() on the compiled path launches its executor once — the shortened last step,
    the save_at stretches and the way back to the last good step of an ensemble after a failure
    happen inside it — the serial flavour for one trajectory, the parallel one for a batch; and
    it gives what the numpy path gives (times, states to test_compiled's RUN_RTOL = 2e-12, status,
    message, steps, final state).  The ensemble cases stop between two saves, so the final state
    comes from the executor's way back to the last good step."""
    model, y0 = case()
    sol, n = _launches(lambda: itg.solve(model, y0, **kwargs))
    assert "fast_path" in sol.stats and str(sol.status) == status, sol.message
    batch = y0.ndim > 1
    if batch:  # the failure is between two saves: the state at the last good step is not saved
        assert sol.stats["steps"] % kwargs["save_every"] != 0
    assert n == {"serial": 0 if batch else 1, "parallel": 1 if batch else 0}
    with np.errstate(all="ignore"):
        ref = itg.solve(model, y0, compiled=False, **kwargs)
    assert sol.status is ref.status
    if batch:  # each member is guarded on its own gaps (numpy: the ensemble's smallest), so the
        # guard's numbers differ; where and when it stopped must not
        assert sol.message.split(":")[0] == ref.message.split(":")[0]
    else:
        assert sol.message.split(" got ")[0] == ref.message.split(" got ")[0]
    np.testing.assert_array_equal(sol.t, ref.t)
    assert sol.stats["steps"] == ref.stats["steps"] and sol.t_final == ref.t_final
    scale = max(1.0, float(np.max(np.abs(ref.states))))
    assert sol.states.shape == ref.states.shape
    assert np.max(np.abs(sol.states - ref.states), initial=0.0) <= 2e-12 * scale
    assert np.max(np.abs(sol.y_final - ref.y_final)) <= 2e-12 * scale


def test_single_trajectory_executor_is_serial():
    """The executor a single trajectory runs is compiled without numba's parallel backend, so it
    cannot start the thread pool; a batch gets the parallel one."""
    body, y0 = _body()
    kern = body.kernels
    assert C.executor(kern, "splitting", False).targetoptions.get("parallel") in (None, False)
    assert C.executor(kern, "splitting", True).targetoptions.get("parallel")
    _, n = _launches(lambda: C.run_splitting(kern, [0, 1, 2], [0.5, 1.0, 0.5], y0, 0.1, 5))
    assert n == {"serial": 1, "parallel": 0}
    _, n = _launches(lambda: C.run_splitting(kern, [0, 1, 2], [0.5, 1.0, 0.5], np.stack([y0, y0]), 0.1, 5))
    assert n == {"serial": 0, "parallel": 1}


# -- the compiled rhs kernels ------------------------------------------------------------------------
def _subflow_derivative(model, y, eps=1e-3):
    """ẏ = Σ_p d/dτ φ_p(y, τ) at τ = 0 (H = Σ_p H_p, so the vector field is the sum of the
    sub-flows' fields), by the 4th-order central difference of the numpy exact sub-flows:
    truncation ≈ ε⁴/30 |y⁽⁵⁾| ~ 1e-13, round-off ≈ 1.5 ε_mach/ε ~ 3e-13 of the state's scale."""
    d = np.zeros_like(y)
    for flow in model.subflows.values():
        d += (8 * (flow(y, eps) - flow(y, -eps)) - (flow(y, 2 * eps) - flow(y, -2 * eps))) / (12 * eps)
    return d


MODELS = [
    lg.RigidBody(inertia=(2.0, 1.0, 2 / 3)),
    lg.RiemannEllipsoid(potential=P.Harmonic(k=1.3) + P.Polytrope(kappa=0.3, gamma=4 / 3), mass=1.3, radius=0.8),
    lg.RotationVibration(potential=P.Quartic(k=1.0, g=0.3), mass=0.9, radius=1.1),
]


@pytest.mark.parametrize("model", MODELS, ids=["rigid", "riemann", "rotvib"])
def test_rhs_kernel_is_the_time_derivative_of_the_exact_subflows(model):
    """The compiled rhs (the generator kernel acting infinitesimally) against an independent
    statement of the paper's equations: the derivative at τ = 0 of the exact sub-flows.  The
    tolerance 1e-9 of the largest entry of ẏ is 3000× the difference formula's error estimate
    above (the sub-flows' angles are O(1) per unit τ here), and far below any wrong term."""
    from liegauge.kernels import evaluate_rhs

    kern = model.kernels
    assert kern.rhs is not None
    ys = random_states(model, np.random.default_rng(17), 5)
    for y in ys:
        want = _subflow_derivative(model, y)
        got = evaluate_rhs(kern, y)
        scale = max(1.0, float(np.max(np.abs(want))))
        assert np.max(np.abs(got - want)) <= 1e-9 * scale
    # the model's rhs evaluates the kernel, over batches too (bit for bit the row-by-row values)
    np.testing.assert_array_equal(model.rhs(0.0, ys), np.stack([evaluate_rhs(kern, y) for y in ys]))


def test_rhs_kernel_convention():
    """Ṙ = hat(ω) R with hat(w) = [[0, w3, −w2], [−w3, 0, w1], [w2, −w1, 0]] (SPEC §1): at R = I,
    L = I ω with ω = (0, 0, 1), Ṙ = hat(e_3), and L̇ = −ω × L (here 0: L ∥ ω) — exact numbers."""
    body = lg.RigidBody(inertia=(2.0, 1.0, 3.0))
    y = body.state(L=(0.0, 0.0, 3.0))
    d = body.rhs(0.0, y)
    np.testing.assert_array_equal(d[:9].reshape(3, 3), [[0, 1, 0], [-1, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(d[9:], 0.0)


def test_dop853_uses_the_rhs_kernel_and_agrees_with_numpy(monkeypatch):
    """solve(method='DOP853') on a model with kernels calls the compiled rhs; the trajectory
    equals the one with the numpy formula to 1e-12 (the two rhs differ by round-off, ~1e-16 per
    evaluation, which rtol = 1e-10 adaptive stepping keeps at that level over t = 5)."""
    model = MODELS[1]
    y0 = random_states(model, np.random.default_rng(3), 1)[0]
    assert solver._flat_rhs(model) is not model.rhs
    sol = itg.solve(model, y0, t_end=5.0, method="DOP853", rtol=1e-10, atol=1e-12)
    monkeypatch.setitem(model.__dict__, "_kernels_cache", (None,))  # no kernels: the numpy formula
    ref = itg.solve(model, y0, t_end=5.0, method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.success and ref.success
    assert abs(sol.stats["steps"] - ref.stats["steps"]) <= 1
    np.testing.assert_allclose(sol.y_final, ref.y_final, rtol=0, atol=1e-12 * np.max(np.abs(ref.y_final)))


# -- repeated calls (solve() caches the set-up of a call by its arguments) ------------------------
def test_repeated_calls_check_and_use_their_own_y0(monkeypatch):
    """A repeated call reuses the set-up but not y0: a second initial state gives its own
    trajectory (equal to the numpy path's to test_compiled's RUN_RTOL = 2e-12), and an invalid
    one is still refused.  A model whose kernels went away takes the numpy path."""
    body, y0 = _body()
    y1 = body.state(L=(0.2, 0.9, -0.3), R=SO3.exp([-1.0, 0.4, 0.1]))
    kwargs = dict(t_end=0.5, h=0.01, method="Strang", save_every=10)
    a = itg.solve(body, y0, **kwargs)
    b = itg.solve(body, y1, **kwargs)
    assert "fast_path" in a.stats and "fast_path" in b.stats
    np.testing.assert_array_equal(b.states[0], y1)
    ref = itg.solve(body, y1, compiled=False, **kwargs)
    assert np.max(np.abs(b.states - ref.states)) <= 2e-12 * max(1.0, np.max(np.abs(ref.states)))
    bad = y1.copy()
    bad[0] += 1e-3  # R no longer orthogonal
    with pytest.raises(ValueError, match="not orthogonal"):
        itg.solve(body, bad, **kwargs)
    monkeypatch.setattr(type(body), "kernels", property(lambda self: None))  # no kernels any more
    c = itg.solve(body, y1, **kwargs)
    assert "fast_path" not in c.stats
    np.testing.assert_array_equal(c.states, ref.states)


def test_scipy_methods_say_which_rhs_they_stepped():
    """DOP853 steps the compiled rhs kernel of a model with kernels (stats['rhs'] == 'numba') and the
    model's own rhs otherwise (a pure-Python potential: 'numpy')."""
    body, y0 = _body()
    assert itg.solve(body, y0, 1.0, method="DOP853", rtol=1e-8, atol=1e-10).stats["rhs"] == "numba"
    custom = P.Custom(lambda a: 0.5 * np.sum(a * a, axis=-1), lambda a: np.asarray(a, float))
    model = lg.RiemannEllipsoid(potential=custom + P.Polytrope(0.5, 5 / 3))
    y = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5))
    with pytest.warns(lg.kernels.SlowPathWarning):
        sol = itg.solve(model, y, 0.5, method="DOP853", rtol=1e-8, atol=1e-10)
    assert sol.success and sol.stats["rhs"] == "numpy"


def test_no_shortened_step_note_when_h_divides_the_span():
    """t_end = 20, h = 0.01: the last step absorbs only the round-off of t0 + k·h (|Δ| ~ 1e-15), so
    the message has no "shortened" note; t_end = 1.234, h = 0.01 does shorten it (to 0.004)."""
    body, y0 = _body()
    sol = itg.solve(body, y0, t_end=20.0, h=0.01, method="Strang", save_every=2000)
    assert sol.success and "shortened" not in sol.message
    sol = itg.solve(body, y0, t_end=1.234, h=0.01, method="Strang")
    assert "the last step shortened to 0.004" in sol.message


def test_large_outputs_are_prefaulted_mappings_that_memory_measurements_see():
    """An output of ≥ PREFAULT_BYTES is an anonymous pre-populated mapping (runs.output_array):
    writable, of the asked shape, counted by tracemalloc while alive (numpy's domain) and
    released with the array; a smaller one is a plain numpy array."""
    import gc
    import tracemalloc

    from integrators import runs

    small = runs.output_array((10, 12))
    assert small.shape == (10, 12) and small.base is None
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        big = runs.output_array((200_000, 1, 12))  # 19.2 MB
        big[:] = 1.0
        assert big.shape == (200_000, 1, 12) and big.flags.writeable and float(big.sum()) == 2.4e6
        assert tracemalloc.get_traced_memory()[0] - before >= big.nbytes
        del big
        gc.collect()
        assert tracemalloc.get_traced_memory()[0] - before < 1e6
    finally:
        tracemalloc.stop()
