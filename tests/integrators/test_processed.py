"""Processed methods π K π⁻¹ (integrators.processed): coefficients and measured order.

Coefficient tier: the derived kernels satisfy their *effective*-order conditions — the ordinary
conditions of π K π⁻¹ (``order_conditions.processed_plan``), checked with the dict-based free
algebra of ``order_conditions`` on three free letters (two letters can cancel accidentally), an
implementation independent of the array series the derivation used — and the kernel alone does
not.  Verification tier: the global error of a processed run against the exact rigid body.
"""

from __future__ import annotations

import numpy as np
import pytest

import integrators as itg
from integrators import processed as P
from integrators.order_conditions import plan_residuals, processed_plan

#: round-off of the coefficient algebra: the residuals are sums of ~10² products of O(1) terms
TOL = 1e-12
LETTERS = ("h1", "h2", "h3")


@pytest.mark.parametrize("table", list(P.CHART_TABLES.values()), ids=lambda t: t.name)
def test_chart_table_has_its_effective_order(table):
    kern, proc = table.kernel_plan(LETTERS), table.processor_plan(LETTERS)
    q = table.effective_order
    res = plan_residuals(processed_plan(kern, proc), q + 1)
    assert max(res[n] for n in range(1, q + 1)) <= TOL, res
    # and not one more: the degree-(q+1) error is the effective error (≈ 1e-2 in the max norm)
    assert res[q + 1] > 1e-4, res


@pytest.mark.parametrize("table", list(P.CHART_TABLES.values()), ids=lambda t: t.name)
def test_chart_kernel_alone_lacks_the_order(table):
    """Without the processor the kernel is only of order 2: its h³ error is a commutator [Y, E2]
    (removable by π) but not zero.  Fails if the kernel happened to have order 4 by itself."""
    res = plan_residuals(table.kernel_plan(LETTERS), table.effective_order)
    assert res[1] <= TOL and res[2] <= TOL
    assert res[3] > 1e-2, res


def test_chart_table_on_five_parts():
    """The Lie–Trotter stages make the conditions independent of the number of parts: the same
    coefficients on the ellipsoid chart's five parts keep effective order 4."""
    t = P.LIE_TROTTER_P4
    parts = ("K", "h1", "h2", "h3", "V")
    res = P.processed_word_residuals(t.kernel_plan(parts), t.processor_plan(parts), 4, letters=parts)
    assert max(res.values()) <= TOL, res


def test_derivation_reproduces_the_table():
    c, res = P.derive_lie_trotter_p4()
    np.testing.assert_allclose(c, P.LIE_TROTTER_P4.kernel, rtol=0, atol=1e-15)
    assert max(res[n] for n in range(1, 5)) <= TOL
    assert res[5] == pytest.approx(P.LIE_TROTTER_P4.effective_error, rel=1e-9)
    # the effective error is what no processor removes, so below the processed plan's own residual
    kern = P.LIE_TROTTER_P4.kernel_plan(("a", "b", "c"))
    form = (lambda x: P.lie_trotter_plan(("a", "b", "c"), x))
    x, pres = P.fit_processor(kern, P.LIE_TROTTER_P4.processor, form, 5)
    np.testing.assert_allclose(x, P.LIE_TROTTER_P4.processor, rtol=0, atol=1e-9)
    assert max(pres[n] for n in range(1, 5)) <= TOL
    assert res[5] <= pres[5] <= 2 * res[5]


def test_array_series_agrees_with_free_series():
    """The derivation's array series against order_conditions' dict series on a processed plan."""
    t = P.LIE_TROTTER_P4
    pp = processed_plan(t.kernel_plan(LETTERS), t.processor_plan(LETTERS))
    ref = plan_residuals(pp, 5)
    s = P._plan_series(pp, LETTERS, 5)
    mx = {n: float(np.max(np.abs(s.a[n] - 1.0 / np.prod(range(1, n + 1))))) for n in range(1, 6)}
    assert mx[5] == pytest.approx(ref[5], rel=1e-10)


def _global_errors(table, hs, t_end=8.0, processed=True):
    from validation.benchmarks.run import rigid_system

    body, y0 = rigid_system()
    kern, parts = body.kernels, tuple(body.splitting)
    ex = itg.solve(body, y0, t_end, h=t_end, method="Exact").states[-1]
    out = []
    for h in hs:
        n = int(round(t_end / h))
        if processed:
            y = P.run_processed(kern, table.kernel_plan(parts), table.processor_plan(parts), y0, h, n, save_every=n)
        else:
            from integrators import compiled as C

            mi, mf = C.plan_arrays(kern, table.kernel_plan(parts))
            y = C.run_splitting(kern, mi, mf, y0, h, n, save_every=n).states
        out.append(float(np.max(np.abs(y[-1] - ex))))
    return np.array(out)


def test_processed_run_has_the_effective_order():
    """Rigid body (I = (2, 1, 2/3), a nonlinear problem) against the exact flow at t = 8; h halved
    four times from 0.4 (errors 1e-4 … 4e-9, above the 1e-13 round-off plateau).  |slope − 4| < 0.35
    is the convergence harness's tolerance (STYLE.md); the kernel without π⁻¹/π converges with
    order 2 (its h² error is bounded, the processor's)."""
    hs = np.array([0.4, 0.2, 0.1, 0.05])
    err = _global_errors(P.LIE_TROTTER_P4, hs)
    slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
    assert abs(slope - 4) < 0.35, (err, slope)
    raw = _global_errors(P.LIE_TROTTER_P4, hs, processed=False)
    raw_slope = np.polyfit(np.log(hs), np.log(raw), 1)[0]
    assert abs(raw_slope - 2) < 0.35, (raw, raw_slope)


@pytest.mark.parametrize("table", list(P.RKN_TABLES.values()), ids=lambda t: t.name)
def test_rkn_table_has_its_effective_order(table):
    """On (drift, kick) modulo [B, [B, [B, A]]] (the Cartesian form's RKN class)."""
    from integrators.order_conditions import plan_residuals_nystrom

    q = table.effective_order
    res = plan_residuals_nystrom(processed_plan(table.kernel_plan(), table.processor_plan()), q + 1)
    assert max(res[n] for n in range(1, q + 1)) <= TOL, res
    assert res[q + 1] > 1e-6, res  # the effective error (≈ 1e-4) is not zero
    alone = plan_residuals_nystrom(table.kernel_plan(), q)
    assert alone[3] > 1e-2, alone  # the kernel alone has order 2 (fails if it had order 4 itself)


@pytest.mark.parametrize("table", list(P.RKN_TABLES.values()), ids=lambda t: t.name)
def test_rkn_derivation_reproduces_the_table(table):
    s, q = table.units, table.effective_order
    kicks, drifts, res = P.derive_rkn(s, q)
    np.testing.assert_allclose(kicks, table.kernel, rtol=0, atol=1e-13)
    np.testing.assert_allclose(drifts, table.kernel_inner, rtol=0, atol=1e-13)
    assert max(res[n] for n in range(1, q + 1)) <= TOL
    assert res[q + 1] == pytest.approx(table.effective_error, rel=1e-6)


def test_processed_rkn4_has_order_4_in_general():
    """ProcessedRKN4's conditions hold for free letters too (its degree-3/5 kernel error is processed
    away without the RKN relation); ProcessedRKN6 keeps order 6 only in the RKN class (general order 4)."""
    r4 = plan_residuals(processed_plan(P.PROCESSED_RKN4.kernel_plan(), P.PROCESSED_RKN4.processor_plan()), 4)
    assert max(r4.values()) <= TOL
    t = P.PROCESSED_RKN6
    r6 = plan_residuals(processed_plan(t.kernel_plan(), t.processor_plan()), 5)
    assert max(r6[n] for n in range(1, 5)) <= TOL and r6[5] > 1e-4


def test_processed_rkn_runs_have_their_effective_order():
    """Harmonic + polytrope ellipsoid on the Cartesian form (nonlinear), t = 8, h = 0.4 … 0.05, against
    BlanesMoanRKN6 at h = 0.005 (its error, ~C·0.005⁶ ≈ 1e-14·C, is far below the smallest error
    here, 2e-9 for ProcessedRKN6 and 2e-7 for ProcessedRKN4).  |slope − q| < 0.35: the convergence
    harness's tolerance (STYLE.md); measured 4.21 and 6.02."""
    from integrators import compiled as C
    from validation import cases
    from validation.study.tasks import case_model, case_state0

    c = cases.get("riemann_harmonic_polytrope")
    model = case_model(c)
    y0 = model.to_cartesian_flat(case_state0(c))
    kern = model.cartesian_kernels
    t_end = 8.0
    ref_m = itg.METHODS["BlanesMoanRKN6"]
    mi, mf = C.plan_arrays(kern, ref_m.plan(*ref_m.table.cartesian_groups))
    n_ref = int(round(t_end / 0.005))
    ref = C.run_splitting(kern, mi, mf, y0, 0.005, n_ref, save_every=n_ref).states[-1]
    hs = np.array([0.4, 0.2, 0.1, 0.05])
    for table in P.RKN_TABLES.values():
        err = []
        for h in hs:
            n = int(round(t_end / h))
            y = P.run_processed(kern, table.kernel_plan(), table.processor_plan(), y0, h, n, save_every=n)[-1]
            err.append(float(np.max(np.abs(y - ref))))
        slope = np.polyfit(np.log(hs), np.log(err), 1)[0]
        assert abs(slope - table.effective_order) < 0.35, (table.name, err, slope)
