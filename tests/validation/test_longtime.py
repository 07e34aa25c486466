"""The long-time work–precision experiment (issue 12): the growth-law fit and extrapolation
(validation.analysis), the Pareto frontier, the config checks, and the study kind
``longtime`` (validation.study.longtime) on the fake backends of test_study_fakes: chunked runs
that resume, the cheapest-method table, heyoka's compile time kept out of the timing."""

from __future__ import annotations

import numpy as np
import pytest

from validation import analysis

# log-spaced sample times, 10 per decade over 1e-1..1e4 (what the experiment records)
T = np.geomspace(0.1, 1e4, 51)


# -- growth laws ---------------------------------------------------------------------------------
def _noise(seed, n, amp):
    """Multiplicative noise in [1, 1 + amp] (seeded)."""
    return 1.0 + amp * np.random.default_rng(seed).random(n)


@pytest.mark.parametrize("law, power", [("bounded", 0.0), ("sqrt", 0.5), ("linear", 1.0)])
def test_growth_law_picks_the_law_of_synthetic_errors_and_extrapolates_within_a_factor(law, power):
    """err = c·t^p·(1 + 0.2 u), u ~ U(0, 1), plus for the bounded law an oscillation: the fit must
    name the law and extrapolate from t ≤ 1e4 to 1e8 within a factor 1.5 of the noise-free c·t^p.
    Why 1.5: the envelope (running max) of a noise factor in [1, 1.2] lies within 1.2 of c·t^p·1.2,
    and the fitted c within 1.2 of that: 1.2² = 1.44 < 1.5."""
    c = 3e-7
    err = c * T**power * _noise(7, T.size, 0.2)
    if law == "bounded":
        err = err * (0.5 + 0.5 * np.abs(np.sin(T)))  # a bounded oscillation below c·1.2
    fit = analysis.fit_growth_law(T, err)
    assert fit["law"] == law, fit["residuals"]
    assert fit["power"] == power
    truth = c * 1e8**power
    got = analysis.extrapolate_error(fit, 1e8)
    assert truth / 1.5 < got < truth * 1.5


def test_growth_law_of_a_random_walk_is_sqrt():
    """Brouwer's law for real: the running max of |W(n)| of a Gaussian random walk (sampled at
    log-spaced n up to 1e6) grows like √n; the fit must say 'sqrt', not 'bounded' or 'linear'
    (seeded, so the test is deterministic; seeds 0..4 all give sqrt)."""
    n = np.unique(np.geomspace(1, 1e6, 61).astype(int))
    for seed in range(5):
        w = np.cumsum(np.random.default_rng(seed).standard_normal(int(n[-1])))
        fit = analysis.fit_growth_law(n, 1e-16 * np.abs(w[n - 1]))
        assert fit["law"] == "sqrt", (seed, fit["residuals"])


def test_growth_law_edge_cases():
    """Too few usable points: no law (nan extrapolation); all exactly zero: 'exact' (0 at any
    horizon); a bounded law never extrapolates below the error already seen."""
    fit = analysis.fit_growth_law([1.0, 2.0], [1e-3, 2e-3])
    assert fit["law"] is None and np.isnan(analysis.extrapolate_error(fit, 1e6))
    fit = analysis.fit_growth_law(T, np.zeros_like(T))
    assert fit["law"] == "exact" and analysis.extrapolate_error(fit, 1e8) == 0.0
    err = np.full_like(T, 1e-6)
    err[-1] = 2e-6  # the last sample is the largest: the extrapolation keeps it
    fit = analysis.fit_growth_law(T, err)
    assert fit["law"] == "bounded"
    assert analysis.extrapolate_error(fit, 1e8) == 2e-6
    with pytest.raises(ValueError, match="horizon"):
        analysis.extrapolate_error(fit, 0.0)


def test_pareto_front():
    """Hand-made points: (1, 1e-3), (2, 1e-6), (3, 1e-5) dominated by (2, 1e-6), (4, 1e-9),
    (5, 1e-9) dominated by (4, 1e-9), a nan error and a zero cost are never on the frontier."""
    cost = [3.0, 1.0, 4.0, 2.0, 5.0, 0.5, 0.0]
    err = [1e-5, 1e-3, 1e-9, 1e-6, 1e-9, np.nan, 1e-12]
    assert analysis.pareto_front(cost, err).tolist() == [1, 3, 2]


# -- the catalogue case --------------------------------------------------------------------------
def test_harmonic_polytrope_case_is_the_benchmark_problem():
    """The catalogue case rebuilds validation.benchmarks.run.riemann_polytrope_system exactly
    (same potential, same initial state bit for bit), and starts off every chart singularity."""
    from validation import cases
    from validation.benchmarks.run import riemann_polytrope_system

    case = cases.get("riemann_harmonic_polytrope")
    model, y0, (k, kappa, gamma) = riemann_polytrope_system()
    assert repr(case.make_model().potential) == repr(model.potential)
    assert np.array_equal(case.initial_state(), y0)
    a = case.make_model().axes(y0)
    assert min(abs(a[0] - a[1]), abs(a[1] - a[2]), abs(a[0] - a[2])) > 0.2
