"""Tests of the incompressible Riemann ellipsoid (liegauge.incompressible, issue 7).

Independent answers: the Cartesian (Dirichlet) form with its own multiplier (derived from det ξ,
not from the chart's a1a2a3) against the gauge chart; conservation laws (H, L_lab, K, the volume);
the closed-form equilibria of liegauge.equilibria (themselves checked against EFE and mpmath in
test_equilibria.py); the scalar virial theorem (EFE §11); and the linear growth rate of the bar mode
of a Maclaurin spheroid past e = 0.95289 (EFE §33), with B11 by mpmath quadrature.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from liegauge import equilibria as eqm
from liegauge.incompressible import IncompressibleRiemannEllipsoid
from liegauge.potentials import Harmonic, SelfGravity
from liegauge.riemann import RiemannEllipsoid

G, MASS, RADIUS, VOLUME = 0.8, 1.3, 0.9, 1.7  # not 1, so that a wrong power shows
DOP = dict(method="DOP853", rtol=1e-12, atol=1e-14)


def gravity_model():
    return IncompressibleRiemannEllipsoid(potential=SelfGravity(G), mass=MASS, radius=RADIUS, volume=VOLUME)


def generic_state(model):
    """A non-equilibrium state on the constraint: axes rescaled to the volume, ȧ projected."""
    a = np.array([1.4, 1.0, 0.6])
    a *= (model.volume / np.prod(a)) ** (1 / 3)
    adot = np.array([0.05, -0.03, 0.02])
    n = 1 / a
    adot -= (n @ adot) / (n @ n) * n
    return model.state(a=a, omega=(0.1, -0.2, 0.6), lam=(0.05, 0.1, -0.3), adot=adot)


# ------------------------------------------------------------------------------------------
# construction and bad input
# ------------------------------------------------------------------------------------------


def test_state_refuses_shapes_and_velocities_off_the_constraint():
    model = gravity_model()
    with pytest.raises(ValueError, match="incompressibility constraint"):
        model.state(a=(1.0, 0.9, 0.8))
    a = np.array([1.3, 1.0, 0.7]) * (VOLUME / (1.3 * 0.7)) ** (1 / 3)
    with pytest.raises(ValueError, match="Σ ȧ_i/a_i = 0"):
        model.state(a=a, adot=(0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match="volume"):
        IncompressibleRiemannEllipsoid(potential=SelfGravity(G), volume=-1.0)
    assert model.subflows == {}  # the unconstrained exact sub-flows leave the surface
    with pytest.raises(ValueError, match="xidot"):
        model.cartesian_force(np.eye(3))


# ------------------------------------------------------------------------------------------
# dynamics: chart vs Cartesian, invariants, constraint
# ------------------------------------------------------------------------------------------


# (the harmonic run is kept short: by t ≈ 2 it passes within 1.3% of a1 = a2, where the chart is
# stiff (SPEC §3) and DOP853 needs 20× more steps)
@pytest.mark.parametrize("pot, T", [(SelfGravity(G), 3.0), (Harmonic(1.7), 1.0)], ids=["gravity", "harmonic"])
def test_chart_and_cartesian_forms_agree(pot, T):
    model = IncompressibleRiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS, volume=VOLUME)
    y0 = generic_state(model)
    # the two multipliers are derived independently (∇(a1a2a3) in the chart, ∂det ξ/∂ξ = det ξ ξ^(−ᵗ)
    # in Cartesian form); they agree to round-off
    xi, xd = model.to_cartesian(y0)
    assert abs(model.multiplier(y0) - model.cartesian_multiplier(xi, xd)) < 1e-12 * abs(model.multiplier(y0))
    ts = np.linspace(0, T, 7)
    chart = solve_ivp(model.rhs, (0, T), y0, t_eval=ts, **DOP)
    cart = solve_ivp(model.cartesian_rhs, (0, T), model.to_cartesian_flat(y0), t_eval=ts, **DOP)
    assert chart.status == 0 and cart.status == 0
    Y = np.array([model.to_cartesian_flat(y) for y in chart.y.T])
    # 1e-9: two rtol-1e-12 integrations over ~500 steps each, different coordinates
    assert np.max(np.abs(Y - cart.y.T)) < 1e-9
    ys = chart.y.T
    E = model.energy(ys)
    assert np.max(np.abs(E - E[0])) < 1e-10 * abs(E[0])
    for name in ("L_lab", "kelvin"):
        v = model.invariants(ys)[name]
        assert np.max(np.abs(v - v[0])) < 1e-10 * np.max(np.abs(v[0]))
    vol, rate = model.constraint_residual(ys)
    assert np.max(np.abs(vol)) < 1e-11 and np.max(np.abs(rate)) < 1e-10
    cvol, crate = model.cartesian_constraint_residual(cart.y[:9].T.reshape(-1, 3, 3), cart.y[9:].T.reshape(-1, 3, 3))
    assert np.max(np.abs(cvol)) < 1e-11 and np.max(np.abs(crate)) < 1e-10
    # the test can fail: the unconstrained model leaves the volume at once (T/10: before self-gravity
    # without pressure collapses the figure)
    free = solve_ivp(RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS).rhs, (0, T / 10), y0, **DOP)
    assert abs(np.prod(free.y[18:21, -1]) / VOLUME - 1) > 1e-3


# ------------------------------------------------------------------------------------------
# equilibria are stationary
# ------------------------------------------------------------------------------------------


CASES = [
    (eqm.jacobi(0.5), "gravity"),
    (eqm.dedekind(0.5), "gravity"),
    (eqm.s_type(0.6, -2.0), "gravity"),
    (eqm.s_type(0.6, 3.0), "gravity"),
    (eqm.s_type(0.35, -5.0), "gravity"),
    (eqm.harmonic(0.6, 0.5), "harmonic"),
    (eqm.harmonic(0.6, 0.5, adjoint=True), "harmonic"),
]


@pytest.mark.parametrize("eq, family", CASES, ids=[f"{e.kind}-{i}" for i, (e, _) in enumerate(CASES)])
def test_equilibria_are_stationary(eq, family):
    pot = SelfGravity(G) if family == "gravity" else Harmonic(1.7)
    model = IncompressibleRiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS, volume=VOLUME)
    y0 = eq.state(model)  # check=True: relative |ṗ| ≤ 1e-9
    rhs = model.rhs(0.0, y0)
    scale = np.max(np.abs(model.dV(model.axes(y0))))
    # round-off of the closed form: ~1e-15 relative
    assert np.max(np.abs(model.block(rhs, "p"))) < 1e-13 * scale
    assert np.max(np.abs(model.block(rhs, "a"))) == 0.0
    rel = eq.in_model_units(model)
    T = 3 * min(rel.period, rel.vortex_period)
    run = solve_ivp(model.rhs, (0, T), y0, t_eval=np.linspace(0, T, 31), **DOP)
    assert run.status == 0
    # 1e-9: rtol 1e-12 over ~2000 steps, with margin (observed ~1e-13)
    assert np.max(np.abs(run.y[18:21].T - rel.axes)) < 1e-9
    # the pressure integral is positive and satisfies the virial theorem 2T + W + 3Π = 0 (EFE §11;
    # for the trap the virial of V = (k/2)Σa² is −2V, hence 2T − 2V + 3Π = 0)
    Pi = model.pressure_integral(y0)
    T_kin, V = model.kinetic(y0), model.V(model.axes(y0))
    virial = 2 * T_kin + (V if family == "gravity" else -2 * V) + 3 * Pi
    assert Pi > 0 and abs(virial) < 1e-12 * abs(V)


def test_perturbed_s_type_stays_near_and_on_the_constraint():
    # a stable S-type ellipsoid (f = 3, b/a = 0.6): a 1e-6 kick stays O(1e-6) over 8 periods; the
    # volume error stays at the integrator's level (< 1e-10)
    model = gravity_model()
    eq = eqm.s_type(0.6, 3.0)
    rel = eq.in_model_units(model)
    y0 = eq.state(model, da=(1e-6, -2e-6, 0.0), adot=(1e-7, 0.0, -1e-7))
    T = 8 * min(rel.period, rel.vortex_period)
    run = solve_ivp(model.rhs, (0, T), y0, t_eval=np.linspace(0, T, 161), **DOP)
    dev = np.max(np.abs(run.y[18:21].T - rel.axes), axis=1)
    assert dev[0] > 1e-6 and np.max(dev) < 1e-4
    vol, _ = model.constraint_residual(run.y.T)
    assert np.max(np.abs(vol)) < 1e-10


# ------------------------------------------------------------------------------------------
# instability: the bar mode of a Maclaurin spheroid (Cartesian form, no chart singularity)
# ------------------------------------------------------------------------------------------


def _mp_B11(e):
    """B11 = A1 − a1² A11 for the spheroid (1, 1, √(1−e²)) by mpmath quadrature (EFE §21)."""
    c = mpmath.sqrt(1 - mpmath.mpf(e) ** 2)
    A1 = c * mpmath.quad(lambda u: 1 / ((1 + u) ** 2 * mpmath.sqrt(c * c + u)), [0, c * c, 1, mpmath.inf])
    A11 = c * mpmath.quad(lambda u: 1 / ((1 + u) ** 3 * mpmath.sqrt(c * c + u)), [0, c * c, 1, mpmath.inf])
    return float(A1 - A11)


def _bar_deviation(model, eq, periods, d=1e-8):
    xi, xd = eq.cartesian(model)
    rel = eq.in_model_units(model)
    Y = np.concatenate([(np.diag([1 + d, 1 / (1 + d), 1.0]) @ xi).ravel(), xd.ravel()])
    T = periods * rel.period
    ts = np.linspace(0, T, 40 * periods + 1)
    run = solve_ivp(model.cartesian_rhs, (0, T), Y, t_eval=ts, **DOP)
    sv = np.linalg.svd(run.y[:9].T.reshape(-1, 3, 3), compute_uv=False)
    return ts, np.abs(sv[:, 0] - sv[:, 1]), rel


def test_maclaurin_bar_mode_growth_rate():
    # EFE §33: the toroidal second-harmonic modes of the Maclaurin spheroid have σ = Ω ± (4B11 − Ω²)^½
    # (units πGρ); the spheroid is dynamically unstable where Ω² > 4B11, i.e. e > 0.95289.
    model = IncompressibleRiemannEllipsoid(potential=SelfGravity(1.0), volume=1.0)
    # e = 0.93 (stable): the bar deformation stays at the size of the kick
    ts, dev, _ = _bar_deviation(model, eqm.maclaurin(0.93), periods=4)
    assert np.max(dev) < 1e-7
    # e = 0.97 (unstable): exponential growth at the predicted rate
    eq = eqm.maclaurin(0.97)
    ts, dev, rel = _bar_deviation(model, eq, periods=5)
    w_unit = rel.omega[2] / eq.omega[2]  # √(πGρ) in model units
    rate = math.sqrt(eq.Omega2 - 4 * _mp_B11(0.97)) * w_unit
    win = (dev > 1e-6) & (dev < 1e-3)  # linear regime, after the decaying mode has died out
    assert win.sum() > 20
    # an exponential rate (log dev against t, not log–log): not validation.analysis's power-law fits
    slope = np.polyfit(ts[win], np.log(dev[win]), 1)[0]
    # 2e-3: the straight-line fit of log|σ1 − σ2| over ~3 e-foldings is biased by what is left of
    # the decaying and oscillating modes (observed 1.4e-5)
    assert abs(slope / rate - 1) < 2e-3


def test_multiplier_keeps_the_volume_linear_off_the_tangent_space():
    # μ is defined by d²(volume)/dt² = 0 (module docstring), also where the velocity constraint is
    # violated; then the volume drifts *linearly*: P(t) = P0 + Ṗ0 t (not exponentially, as it would
    # with d²(ln P)/dt² = 0).  Checked on both forms with a state whose Σ ȧ_i/a_i = 0.02 ≠ 0 (built
    # without the model's constraint check).
    model = gravity_model()
    a = np.array([1.4, 1.0, 0.6]) * (VOLUME / (1.4 * 0.6)) ** (1 / 3)
    y0 = RiemannEllipsoid.state(model, a=a, omega=(0, 0, 0.5), lam=(0, 0, 0.2), adot=a * 0.02 / 3)
    rate = model.constraint_residual(y0)[1]
    assert abs(rate - 0.02) < 1e-15
    ts = np.linspace(0, 2.0, 9)
    chart = solve_ivp(model.rhs, (0, 2.0), y0, t_eval=ts, **DOP)
    P = np.prod(chart.y[18:21].T, axis=-1)
    # d/dt(a1a2a3) = P Σ ȧ_i/a_i; 1e-10: integrator tolerance
    assert np.max(np.abs(P - VOLUME * (1 + rate * ts))) < 1e-10
    cart = solve_ivp(model.cartesian_rhs, (0, 2.0), model.to_cartesian_flat(y0), t_eval=ts, **DOP)
    D = np.linalg.det(cart.y[:9].T.reshape(-1, 3, 3))
    assert np.max(np.abs(D - VOLUME * (1 + rate * ts))) < 1e-10
