"""RKMK with the incompressibility constraint handled by projection (issue 7): the effect of
``solve(..., project=True)`` on the invariants, measured against the unprojected run."""

import numpy as np
import pytest

import integrators as itg
import liegauge as lg
from validation.analysis import loglog_slope, max_invariant_errors


def _model_and_state():
    m = lg.IncompressibleRiemannEllipsoid(potential=lg.potentials.SelfGravity(G=1.0), volume=1.0)
    a = np.array([1.3, 1.0, 1 / 1.3])
    ad = np.array([0.1, -0.05, 0.0])
    n = 1 / a
    ad = ad - (n @ ad) / (n @ n) * n  # tangent to a1a2a3 = 1
    return m, m.state(a=a, omega=(0.1, -0.05, 0.5), lam=(0.05, 0.1, -0.2), adot=ad)


def _errors(m, sol):
    """(volume residual, energy error, Casimir error), the largest over the run (validation.analysis)."""
    err = max_invariant_errors(m, sol.states)
    return err["volume_error"], err["energy"], err["casimir_L"]


def test_projection_keeps_the_constraint_and_improves_the_energy():
    m, y0 = _model_and_state()
    res = {}
    for proj in (False, True):
        for h in (0.05, 0.025):
            sol = itg.solve(m, y0, 50.0, h=h, method="RKMK4", save_every=10, project=proj)
            assert sol.status == "success", sol.message
            res[proj, h] = _errors(m, sol)
    # unprojected RKMK4 drifts off the surface at the method's order: the volume defect falls
    # by ≈ 2⁴ when h halves (measured 4.2e-5 → 2.7e-6, slope 3.98)
    slope, _ = loglog_slope([0.05, 0.025], [res[False, 0.05][0], res[False, 0.025][0]])
    assert 3.5 < slope < 4.5, slope
    # projected: the constraint holds to round-off (a few ulps of a1a2a3 = 1; measured 4.4e-16)
    assert res[True, 0.05][0] < 1e-14 and res[True, 0.025][0] < 1e-14
    # and the energy error shrinks (measured 1.1e-5 → 7.8e-7 at h = 0.05): at least 5× better
    for h in (0.05, 0.025):
        assert res[True, h][1] < 0.2 * res[False, h][1]
    # the Casimirs are untouched by the projection (R, S, L, C unchanged): round-off either way
    for key, r in res.items():
        assert r[2] < 1e-13, (key, r)


def test_project_is_idempotent_and_on_the_manifold():
    m, y0 = _model_and_state()
    y = y0.copy()
    y[18:21] *= (1.01, 0.99, 1.002)  # off the surface
    y[21:24] += (0.01, 0.02, -0.03)
    z = m.project(y)
    assert abs(np.prod(m.axes(z)) - 1.0) < 1e-15
    assert abs(np.sum(m.p(z) / m.axes(z))) < 1e-15
    assert np.allclose(m.project(z), z, atol=1e-15)


def test_project_bad_input():
    m, y0 = _model_and_state()
    with pytest.raises(ValueError, match="fixed-step"):
        itg.solve(m, y0, 1.0, rtol=1e-8, atol=1e-8, method="RKMK45", project=True)
    free = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(1.0))
    yf = free.state(a=(1.3, 1.0, 0.7))
    with pytest.raises(ValueError, match="needs model.project"):
        itg.solve(free, yf, 1.0, h=0.1, method="RKMK4", project=True)
