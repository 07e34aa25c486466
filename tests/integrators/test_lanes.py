"""Ensembles of the compiled splitting walk in lock-step tiles (``integrators.compiled``,
``_walk_splitting_lanes_template``; issue 12, "Ensembles that use the vector units").

A tile advances ``lanes_for(kern)`` members one sub-flow at a time, calling the same kernel as the
single-trajectory walk on each row, with each member's NaN test, energy bound and saves applied per
lane.  So every member of a tiled ensemble must come out bit for bit as the same member run alone
(the same kernel calls with the same arguments in the same order; numba contracts no multiply-adds
without fastmath): the same saved states, the same failing step and code, and a failed member must
keep the state at which it stopped while the others go on.  Exact equality matters: a tile that did
not merge the end sub-flows of consecutive steps would differ by only ~4e-15 relative.
"""

from __future__ import annotations

import numpy as np
import pytest

import integrators as itg
from integrators import compiled as C
from integrators.plans import strang_plan
from liegauge.kernels import kernels_for
from validation.benchmarks.run import ensemble, riemann_system, rigid_system

#: solve()'s numpy path against the compiled one: numpy's SIMD sin/cos and matmul round differently,
#: ~1 ulp per step of phase round-off on the rigid body (see test_compiled.py)
RUN_RTOL = 2e-12


@pytest.fixture
def drivers(monkeypatch):
    """The names of the compiled drivers that ran (integrators.compiled.executor's picks), in order."""
    ran = []
    pick = C.executor

    def recording(kern, walk, parallel, plan=None):
        ex = pick(kern, walk, parallel, plan)
        ran.append((ex.py_func.__name__, plan is not None))
        return ex

    monkeypatch.setattr(C, "executor", recording)
    return ran


def _single(kern, parts, coeffs, y, h, n, every, eref=None, guard=C._NO_GUARD):
    """Member by member, each alone (the serial one-trajectory driver)."""
    grid = C.Grid.equal(h, n)
    n_out = C.save_steps(n, every).size
    outs, fails, codes, lasts = [], [], [], []
    for b in range(y.shape[0]):
        er = None if eref is None else eref[b:b + 1]
        out, fail, code, last, *_ = C.execute(kern, "splitting", parts, coeffs, y[b:b + 1], grid, n, n_out, every,
                                              True, True, True, guard, None, False, None, er)
        outs.append(out[:, 0])
        fails.append(fail[0])
        codes.append(code[0])
        lasts.append(last[0])
    return np.stack(outs, axis=1), np.array(fails), np.array(codes), np.stack(lasts)


@pytest.mark.parametrize("method,unrolled", [("Strang", False), ("Strang", True), ("Yoshida4", True),
                                             ("KahanLi8", False)])
def test_a_tiled_ensemble_equals_its_members_run_alone(method, unrolled, monkeypatch, drivers):
    body, y0 = rigid_system()
    kern = kernels_for(body)
    assert C.lanes_for(kern) > 1  # the rigid body's 12 numbers are walked in tiles
    Y = ensemble(body, y0, 13, np.random.default_rng(5))  # 13: one full tile of 8 and a part-filled one
    plan = itg.get_method(method).plan(body.splitting)
    parts, coeffs = C.plan_arrays(kern, plan)
    if unrolled:  # short enough to unroll (KahanLi8's 69 entries are not: it always walks the arrays)
        assert C.plan_key("splitting", parts, coeffs) is not None
    monkeypatch.setattr(C, "ENSEMBLE_UNROLL_WORK", 0 if unrolled else 10**18)
    h, n, every = 0.05, 61, 7
    run = C.run_splitting(kern, parts, coeffs, Y, h, n, save_every=every)
    assert drivers == [("_drive_lanes_template", unrolled)]
    want, fail, code, last = _single(kern, parts, coeffs, Y, h, n, every)
    assert np.all(run.fail_step == -1) and np.all(fail == -1)
    np.testing.assert_array_equal(run.states.transpose(1, 0, 2), want)
    np.testing.assert_array_equal(run.last, last)
    assert np.max(np.abs(run.states[:, -1] - Y)) > 1e-2  # the members moved: the comparison can fail


def test_a_failed_lane_stops_alone_and_keeps_its_state():
    """Member 3 holds an inf (NaN after its first step), member 10 has an energy bound it breaks
    at a later check; the other members of both tiles run to the end, as each does alone."""
    body, y0 = rigid_system()
    kern = kernels_for(body)
    Y = ensemble(body, y0, 13, np.random.default_rng(6))
    Y[3, 10] = np.inf  # bypasses solve()'s input checks on purpose: the executor must catch it
    parts, coeffs = C.plan_arrays(kern, strang_plan(body.splitting))
    E = body.energy(np.where(np.isfinite(Y), Y, 0.0))
    eref = np.stack([E, np.full(13, 1.0)], axis=1)
    # Strang's energy error at h = 0.2 oscillates at ~1e-4 of E (measured); 1e-9 of E is broken
    # within the first checks, 1.0 never
    eref[10, 1] = 1e-9 * abs(E[10])
    guard = C._NO_GUARD.copy()
    guard[4] = 5.0  # the energy is checked after every 5th step and the last
    h, n, every = 0.2, 40, 3
    grid = C.Grid.equal(h, n)
    n_out = C.save_steps(n, every).size
    out, fail, code, last, *_ = C.execute(kern, "splitting", parts, coeffs, Y, grid, n, n_out, every, True, True,
                                          True, guard, None, False, None, eref)
    want, wfail, wcode, wlast = _single(kern, parts, coeffs, Y, h, n, every, eref, guard)
    assert fail[3] == 1 and code[3] == 1  # the NaN, after step 1
    assert fail[10] == 5 and code[10] == 3  # the energy bound, at its first check
    others = [b for b in range(13) if b not in (3, 10)]
    assert np.all(fail[others] == -1)
    np.testing.assert_array_equal(fail, wfail)
    np.testing.assert_array_equal(code, wcode)
    assert np.isnan(out[1:, 3]).all() and np.isfinite(out[:, others]).all()  # NaN after each failure
    np.testing.assert_array_equal(out, want)  # (NaN slots compare equal)
    np.testing.assert_array_equal(last, wlast)


def test_solve_stops_a_tiled_ensemble_at_its_first_failure_like_numpy(drivers):
    """solve()'s semantics on the tiled path: the whole ensemble stops at the earliest failing
    step, y_final is every member at the last good step, with numpy's status and words.  Member 6
    (|L| × 1.5) breaks a tight energy bound first: Strang's energy error at h = 0.05 grows to
    4.6e-4 of its scale by step 19 (the numpy path locates it), the others stay below 3e-4 longer."""
    body, y0 = rigid_system()
    Y = ensemble(body, y0, 11, np.random.default_rng(7))
    Y[6, 9:] *= 1.5
    kwargs = dict(t_end=2.0, h=0.05, method="Strang", save_every=4, energy_bound=3e-4)
    ref = itg.solve(body, Y, compiled=False, **kwargs)
    sol = itg.solve(body, Y, **kwargs)
    assert "fast_path" in sol.stats and "fast_path" not in ref.stats
    assert drivers and all(name == "_drive_lanes_template" for name, _ in drivers)  # the run and its re-run
    assert str(ref.status) == "diverged" and "member 6" in ref.message and ref.stats["steps"] == 18
    assert sol.status is ref.status and sol.message == ref.message
    assert sol.stats["steps"] == ref.stats["steps"]
    np.testing.assert_array_equal(sol.t, ref.t)
    scale = np.max(np.abs(ref.states))
    assert np.max(np.abs(sol.states - ref.states)) <= RUN_RTOL * scale
    assert np.max(np.abs(sol.y_final - ref.y_final)) <= RUN_RTOL * scale


def test_ellipsoid_ensembles_walk_the_unrolled_plan_one_member_at_a_time(monkeypatch, drivers):
    """States of 24+ numbers (with a chart monitor) are not tiled (docs/structure.md: tiles were
    slower in trials); a long ensemble run gets the unrolled plan instead."""
    model, y0 = riemann_system()
    kern = kernels_for(model)
    assert C.lanes_for(kern) == 1
    Y = ensemble(model, y0, 3, np.random.default_rng(8))
    parts, coeffs = C.plan_arrays(kern, strang_plan(model.splitting))
    monkeypatch.setattr(C, "ENSEMBLE_UNROLL_WORK", 0)
    run = C.run_splitting(kern, parts, coeffs, Y, 0.01, 50, save_every=10)
    assert drivers == [("_drive_template", True)]
    want, *_ = _single(kern, parts, coeffs, Y, 0.01, 50, 10)
    np.testing.assert_array_equal(run.states.transpose(1, 0, 2), want)
    assert np.max(np.abs(run.states[:, -1] - Y)) > 1e-3
