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
