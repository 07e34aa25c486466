"""Tests of ``validation.analysis``: the one order fit (plateau and saturation rule, ≥ 3 points), the
drift slopes and the invariant errors (SPEC §7) that the study, the stability runs and the tests use.
"""

from __future__ import annotations

import heyoka as hy
import numpy as np
import pytest

from test_study_fakes import rigid_case
from validation.analysis import (
    PLATEAU_FLOOR,
    drift_fit,
    drift_fraction,
    fit_order,
    invariant_errors,
    loglog_slope,
    max_invariant_errors,
    relative_error,
)


# -- the order fit -----------------------------------------------------------------------------
def test_fit_order_recovers_the_slope_and_drops_plateau_and_saturation():
    h = 0.2 / 2.0 ** np.arange(9)
    clean = 3e-2 * h**4
    err = clean + 1e-14  # the round-off plateau takes over at the fine end
    err[0] = 0.5  # a saturated, pre-asymptotic point
    fit = fit_order(h, err)
    assert fit["order"] == pytest.approx(4.0, abs=0.01)
    # kept: from the second point until the error stops falling like h^0.5 or drops below the floor
    assert fit["h_max"] == h[1] and fit["points"] >= 3
    assert fit["h_min"] > h[-1] and np.all(clean[h >= fit["h_min"]] > PLATEAU_FLOOR / 10)


def test_fit_order_needs_three_points():
    h = np.array([0.1, 0.05, 0.025])
    assert fit_order(h, 1e-3 * h)["order"] == pytest.approx(1.0, abs=1e-12)
    fit = fit_order(h, np.array([1e-3, 1e-14, 1e-14]))  # at once on the plateau
    assert np.isnan(fit["order"]) and fit["points"] == 1
    assert np.isnan(fit_order(h[:2], 1e-3 * h[:2])["order"])


# -- drift slopes and invariant errors --------------------------------------------------------
def test_invariant_errors_are_relative_and_zero_at_the_start():
    case = rigid_case()
    model, y0 = case.model, case.state0
    inv0 = model.invariants(y0)
    e0 = invariant_errors(model, y0, inv0)
    assert set(e0) == {"energy", "casimir_L", "L_lab", "orthogonality"}
    assert all(np.all(np.asarray(v) == 0) or k == "orthogonality" for k, v in e0.items())
    y = y0.copy()
    y[9:12] *= 1.001  # L scaled: |L|² and E scale by 1.001², L_lab by 1.001
    e = invariant_errors(model, np.stack([y0, y]), inv0)
    assert np.allclose(e["casimir_L"], [0, 1.001**2 - 1], rtol=1e-9, atol=0)
    assert np.allclose(e["energy"], [0, 1.001**2 - 1], rtol=1e-9, atol=0)
    assert np.allclose(e["L_lab"], [0, 1e-3], rtol=1e-9, atol=0)


def test_drift_fit_recovers_known_slopes():
    t = np.geomspace(1, 1e5, 30)
    assert drift_fit(t, 3e-12 * t)["slope"] == pytest.approx(1.0, abs=1e-12)
    fit = drift_fit(t, 1e-16 * np.sqrt(t))
    assert fit["slope"] == pytest.approx(0.5, abs=1e-12) and fit["t_from"] == pytest.approx(100, rel=0.3)
    assert np.isnan(drift_fit(t[:2], t[:2])["slope"])  # < 3 points: no fit
    # a bounded oscillation: its running maximum is flat once the largest sampled value is reached
    # (until then it rises by at most log10(2.5/0.5) over 3 decades, 0.23; here the first samples
    # come near the top); a linear drift would give 1, and a fit to the samples scatters by ±0.4
    tt = np.geomspace(10, 1e4, 40)
    assert abs(drift_fit(tt, 1e-5 * (1.5 + np.sin(tt)))["slope"]) < 0.1


def test_loglog_slope_skips_unusable_points():
    x = np.array([1.0, 10.0, 100.0, 0.0, 1e3])
    y = np.array([2.0, 20.0, 200.0, 5.0, np.nan])  # x = 0 and y = nan are not on log axes
    slope, icpt = loglog_slope(x, y)
    assert slope == pytest.approx(1.0, abs=1e-12) and icpt == pytest.approx(np.log10(2.0), abs=1e-12)
    assert np.isnan(loglog_slope([1.0], [1.0])[0])


def test_drift_fraction_tells_a_drift_from_an_oscillation():
    t = np.linspace(0, 400, 4001)
    # an oscillation with incommensurate period leaves a trend ≲ amplitude × period / duration (≈ 0.02)
    assert drift_fraction(t, 1e-6 * np.sin(2.3 * t)) < 0.05
    assert drift_fraction(t, 1e-9 * t + 1e-8 * np.sin(2.3 * t)) > 0.5


def test_relative_error_scalars_vectors_and_real128():
    assert np.allclose(relative_error([2.0, 1.0], [1.0, 0.0]), [1.0, 1.0])  # absolute where v0 = 0
    v0 = np.array([3.0, 4.0, 0.0])
    assert relative_error(v0 + [0.0, 0.0, 5e-3], v0, vector=True) == pytest.approx(1e-3, rel=1e-12)
    # real128: differenced before rounding, so a 1e-30 drift is seen (float64 would give 0 or 2e-16)
    q0 = np.array([hy.real128(1) / hy.real128(3)], dtype=hy.real128)
    q = q0 + q0 * hy.real128("1e-30")
    assert relative_error(q, q0)[0] == pytest.approx(1e-30, rel=1e-3)


def test_max_invariant_errors_against_the_first_state():
    case = rigid_case()
    model, y0 = case.model, case.state0
    y = y0.copy()
    y[9:12] *= 1.001
    err = max_invariant_errors(model, np.stack([y0, y]))
    assert set(err) == {"energy", "casimir_L", "L_lab", "orthogonality"}
    assert err["casimir_L"] == pytest.approx(1.001**2 - 1, rel=1e-9)
    assert err == max_invariant_errors(model, np.stack([y0, y]), y0=y0)
