"""Method "Exact": the model's own exact flow through solve() (the free rigid body,
liegauge.rigid_exact), with the output times of the other methods."""

import numpy as np
import pytest

import integrators as itg
import liegauge as lg
from integrators.solution import Status
from liegauge.rigid_exact import free_rigid_body_flow


@pytest.fixture
def body():
    b = lg.RigidBody(inertia=(2.0, 1.0, 2.0 / 3.0))
    return b, b.state(L=(np.cos(1.1), 0.0, np.sin(1.1)))


def test_exact_is_registered_and_documented():
    m = itg.METHODS["Exact"]
    assert m.kind == "exact" and not m.adaptive
    assert "Celledoni" in m.reference


def test_outputs_follow_the_grid_save_at_and_the_final_time(body):
    """Without h: t0 and t_end; with h and save_every: the fixed grid (t_end always saved);
    save_at: those times.  Every state equals the flow evaluated directly, bit for bit (the same
    function at the same times)."""
    model, y0 = body
    R0, L0 = y0[:9].reshape(3, 3), y0[9:]
    sol = itg.solve(model, y0, 1000.0, method="Exact")
    assert sol.success and sol.t.tolist() == [0.0, 1000.0] and sol.t_final == 1000.0
    R, L = free_rigid_body_flow(model.inertia, R0, L0, 1000.0)
    np.testing.assert_array_equal(sol.y_final, np.concatenate([R.ravel(), L]))
    np.testing.assert_array_equal(sol.states[-1], sol.y_final)
    g = itg.solve(model, y0, 1.0, h=0.03, save_every=7, method="Exact")
    ref = itg.solve(model, y0, 1.0, h=0.03, save_every=7, method="Strang")
    np.testing.assert_array_equal(g.t, ref.t)  # the same output grid as a fixed-step method
    assert g.t[-1] == 1.0
    sa = itg.solve(model, y0, 5.0, method="Exact", save_at=[0.5, 2.0, 5.0])
    assert sa.t.tolist() == [0.5, 2.0, 5.0]


def test_strang_converges_to_exact(body):
    """Strang at h and h/2 over t = 10: its global error against Exact falls by 4 (order 2;
    the ratio within 3.6–4.4 for these h, where the next term of the error expansion is O(h²)
    relative)."""
    model, y0 = body
    ex = itg.solve(model, y0, 10.0, method="Exact").y_final
    e1 = np.max(np.abs(itg.solve(model, y0, 10.0, h=0.02, method="Strang").y_final - ex))
    e2 = np.max(np.abs(itg.solve(model, y0, 10.0, h=0.01, method="Strang").y_final - ex))
    assert 3.6 < e1 / e2 < 4.4


def test_an_ensemble_is_evaluated_member_by_member(body):
    model, y0 = body
    Y0 = np.stack([y0, model.state(L=(0.2, -0.5, -0.9))])
    sol = itg.solve(model, Y0, 3.0, method="Exact")
    assert sol.states.shape == (2, 2, 12)
    for k in range(2):
        one = itg.solve(model, Y0[k], 3.0, method="Exact")
        np.testing.assert_array_equal(sol.y_final[k], one.y_final)


@pytest.mark.fault("solve", "`method=\"Exact\"` on the rigid body's separatrix",
                   "ValueError at set-up naming the separatrix and the alternative (a splitting method)")
def test_the_separatrix_is_refused_at_set_up():
    model = lg.RigidBody(inertia=(1.0, 2.0, 3.0))
    y0 = model.state(L=(1.0, 0.5, np.sqrt(3.0)))
    with pytest.raises(ValueError, match=r"separatrix.*method='Strang'"):
        itg.solve(model, y0, 1.0, method="Exact")


@pytest.mark.fault("solve", "`method=\"Exact\"` on a model without an exact flow (a Riemann ellipsoid)",
                   "ValueError naming the method and what the model lacks")
def test_a_model_without_an_exact_flow_is_refused():
    model = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(1.0))
    y0 = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5))
    with pytest.raises(ValueError, match=r"method Exact needs the model's exact flow"):
        itg.solve(model, y0, 1.0, method="Exact")


def test_status_is_success(body):
    model, y0 = body
    assert itg.solve(model, y0, 2.0, method="Exact").status is Status.SUCCESS
