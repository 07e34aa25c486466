"""Misuse of ``integrators.solve`` at set-up (issue 11): a clear TypeError/ValueError naming the
argument, the value and what is allowed, never a raw traceback from deep inside."""

import numpy as np
import pytest

import integrators as itg
import liegauge as lg
from liegauge import potentials as P


@pytest.fixture(scope="module")
def ellipsoid():
    model = lg.RiemannEllipsoid(potential=P.Harmonic(k=1.0) + P.Polytrope(kappa=0.5, gamma=5 / 3))
    return model, model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2))


@pytest.mark.fault("solve", "`solve(None, ...)` (no model)", "TypeError: 'model must be a model instance ... got None'")
def test_solve_refuses_no_model(ellipsoid):
    _, y0 = ellipsoid
    with pytest.raises(TypeError, match="model must be a model instance .* got None"):
        itg.solve(None, y0, 1.0, h=0.1)


@pytest.mark.fault("solve", "`solve(lg.RiemannEllipsoid, ...)` (the class, not an instance)",
                   "TypeError naming the class and saying to call it")
def test_solve_refuses_a_class(ellipsoid):
    _, y0 = ellipsoid
    with pytest.raises(TypeError, match=r"not the class RiemannEllipsoid: call it first, e.g. RiemannEllipsoid\(...\)"):
        itg.solve(lg.RiemannEllipsoid, y0, 1.0, h=0.1)


@pytest.mark.fault("solve", "`solve(object(), ...)` (not a model)", "TypeError naming the missing protocol members")
def test_solve_refuses_an_object_without_the_protocol(ellipsoid):
    _, y0 = ellipsoid
    with pytest.raises(TypeError, match="System protocol .* has no check_state, n_state"):
        itg.solve(object(), y0, 1.0, h=0.1)


@pytest.fixture(scope="module")
def jacobi_constrained():
    model = lg.ConstrainedRiemannEllipsoid(potential=P.SelfGravity(G=1.0), volume=1.0)
    return model, lg.equilibria.jacobi(0.7).state(model)


@pytest.mark.fault("solve", "`ConstrainedRiemannEllipsoid` started 1 % off its constraint a1a2a3 = volume",
                   "ValueError with the relative error 0.01, the tolerance and `model.project(y0)`; nothing run")
@pytest.mark.parametrize("compiled", [True, False])
def test_solve_refuses_a_state_off_the_constraint(jacobi_constrained, compiled):
    model, y0 = jacobi_constrained
    y = y0.copy()
    off = model.layout["a"][0]
    y[off:off + 3] *= 1.01 ** (1 / 3)  # a1a2a3 1 % above the volume
    with pytest.raises(ValueError) as e:
        itg.solve(model, y, 1.0, h=0.1, method="Strang", compiled=compiled)
    msg = str(e.value)
    assert "off the incompressibility constraint" in msg and "relative error 0.01" in msg
    assert f"constraint_tol = {model.constraint_tol:g}" in msg and "model.project(y0)" in msg
    # the fix the message gives works, and keeps the state on the constraint (1e-12: round-off of
    # the cube root and of 10 constrained Strang steps, measured 2e-15)
    sol = itg.solve(model, model.project(y), 1.0, h=0.1, method="Strang", compiled=compiled)
    assert sol.success, sol.message
    assert np.max(np.abs(model.constraint_residual(sol.states)[0])) < 1e-12


@pytest.mark.fault("solve", "`ConstrainedRiemannEllipsoid` started with Σ ȧ_i/a_i ≠ 0 (off the velocity constraint)",
                   "ValueError naming Σ ȧ_i/a_i, the tolerance and `model.project(y0)`")
def test_solve_refuses_a_velocity_off_the_constraint(jacobi_constrained):
    model, y0 = jacobi_constrained
    y = y0.copy()
    y[model.layout["p"][0]:model.layout["p"][0] + 3] = model.m * np.array([0.01, 0.01, 0.01])  # Σ ȧ/a > 0
    with pytest.raises(ValueError, match=r"Σ ȧ_i/a_i = .* ≠ 0 .*constraint_tol = 1e-10.*model.project\(y0\)"):
        itg.solve(model, y, 1.0, h=0.1, method="RKMK4")


@pytest.mark.fault("solve", "`StormerVerlet` (and its compositions) on the constrained model",
                   "ValueError at set-up naming the method, the model, why, and the methods that apply")
@pytest.mark.parametrize("method", ["StormerVerlet", "StormerVerletYoshida4", "StormerVerletYoshida6"])
@pytest.mark.parametrize("cls", [lg.ConstrainedRiemannEllipsoid, lg.IncompressibleRiemannEllipsoid])
def test_cartesian_splitting_refused_on_the_constrained_model(cls, method):
    model = cls(potential=P.SelfGravity(G=1.0), volume=1.0)
    y0 = lg.equilibria.jacobi(0.7).state(model)
    with pytest.raises(ValueError) as e:
        itg.solve(model, y0, 1.0, h=0.1, method=method)
    msg = str(e.value)
    assert f"method {method}" in msg and f"does not apply to model {cls.__name__}" in msg
    assert "depends on ξ̇ through the pressure multiplier" in msg
    applies = msg.split(f"Methods that apply to {cls.__name__}: ")[1].split(", ")
    assert "RKMK4" in applies and not any(m.startswith("StormerVerlet") for m in applies)
    assert ("Strang" in applies) == (cls is lg.ConstrainedRiemannEllipsoid)  # only it has exact sub-flows
    for name in applies:  # each listed method really runs (one step)
        kw = dict(rtol=1e-6, atol=1e-9) if itg.METHODS[name].adaptive else dict(h=0.1)
        assert itg.solve(model, y0, 0.1, method=name, **kw).success, name
