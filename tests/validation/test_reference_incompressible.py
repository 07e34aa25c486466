"""Tests of the heyoka reference for the incompressible Riemann ellipsoid (validation.heyoka_models,
validation.reference) and of the incompressible equilibrium cases (validation.cases, issue 7).

Independent answers used here: the numpy vector fields of ``liegauge.incompressible`` (whose
multiplier is written with ξ⁻¹ and Σ p²/(m a²) − m ġ², while the heyoka one uses the cofactor
matrix and e2(ȧ/a)) integrated by scipy's DOP853; the other heyoka form (chart ↔ Cartesian);
numpy determinants of the stored states (for the stored constraint diagnostics); the exact
solution of a relative equilibrium, ξ(t) = exp(t hat ω)ᵗ A exp(t hat λ); and the linear growth
rate of the Maclaurin bar mode (EFE §33) from an mpmath quadrature of B11.  Each tolerance says
where it comes from.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import liegauge as lg
from liegauge import equilibria as eqm
from liegauge.incompressible import IncompressibleRiemannEllipsoid
from liegauge.potentials import Harmonic, SelfGravity
from liegauge.riemann import RiemannEllipsoid
from validation import cases, reference
from validation import heyoka_models as hm

pytestmark = pytest.mark.heyoka

EPS = np.finfo(float).eps
G, MASS, RADIUS, VOLUME = 0.8, 1.3, 0.9, 1.7  # not 1, so that a wrong power of a unit shows
DOP = dict(method="DOP853", rtol=1e-12, atol=1e-14)
EQUILIBRIA = ("jacobi_stable", "dedekind_stable", "s_type_irrotational", "harmonic_nuclear")


@pytest.fixture(autouse=True)
def _empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LIEGAUGE_CACHE", str(tmp_path / "cache"))


def gravity_model(potential=None):
    return IncompressibleRiemannEllipsoid(
        potential=potential or SelfGravity(G), mass=MASS, radius=RADIUS, volume=VOLUME
    )


def generic_state(model):
    """A non-equilibrium state on the constraint, with R, S ≠ I: axes rescaled to the volume,
    ȧ projected onto Σ ȧ_i/a_i = 0."""
    a = np.array([1.4, 1.0, 0.6])
    a *= (model.volume / np.prod(a)) ** (1 / 3)
    adot = np.array([0.05, -0.03, 0.02])
    n = 1 / a
    adot -= (n @ adot) / (n @ n) * n
    return model.state(
        a=a,
        omega=(0.1, -0.2, 0.6),
        lam=(0.05, 0.1, -0.3),
        adot=adot,
        R=lg.SO3.exp(np.array([0.3, -0.2, 0.5])),
        S=lg.SO3.exp(np.array([-0.1, 0.4, 0.2])),
    )


def run(model, form, fp, y0, t, **kw):
    S = hm.system_for(model, form, fp, **kw)
    r = hm.integrate(S, S.system_state0(y0), t)
    return S, r


def rel_drift(v):
    v = np.asarray(v)
    d = (v - v[0]).astype(float)
    return float(np.max(np.abs(d))) / abs(float(v[0]))


# ---------------------------------------------------------------------------------------------
# the vector field and the trajectory against liegauge.incompressible + DOP853


@pytest.mark.parametrize("pot", [SelfGravity(G), Harmonic(1.7)], ids=["gravity", "harmonic"])
@pytest.mark.parametrize("form", ["cartesian", "chart"])
def test_heyoka_field_equals_liegauge_field(form, pot):
    """The heyoka right-hand side (cofactor / e2 form of the multiplier, heyoka.diff of H, carried
    elliptic integrals) at a generic state equals IncompressibleRiemannEllipsoid's numpy field
    (ξ⁻¹ form, hand-written ∂H/∂a, scipy R_D) to 1e-13 relative: round-off of two different
    evaluation orders, the SVD in liegauge's Cartesian force included (measured ≤ 1.3e-15)."""
    import heyoka as hy

    model = gravity_model(pot)
    y0 = generic_state(model)
    S = hm.system_for(model, form)
    f = hy.cfunc([r for _, r in S.sys], S.variables, compact_mode=True)
    s0 = np.array(S.system_state0(y0), dtype=float)
    got = f(s0, pars=np.array(S.pars(), dtype=float))
    want = model.cartesian_rhs(0.0, model.to_cartesian_flat(y0)) if form == "cartesian" else model.rhs(0.0, y0)
    k = want.size
    assert np.max(np.abs(got[:k] - want)) <= 1e-13 * np.max(np.abs(want))
    # the test can fail: the constraint force is a sizeable part of the field
    free = RiemannEllipsoid(potential=pot, mass=MASS, radius=RADIUS)
    want_free = free.cartesian_rhs(0.0, free.to_cartesian_flat(y0)) if form == "cartesian" else free.rhs(0.0, y0)
    assert np.max(np.abs(want_free - want)) > 1e-2 * np.max(np.abs(want))


@pytest.mark.parametrize("form", ["cartesian", "chart"])
def test_heyoka_agrees_with_dop853_on_liegauge_rhs(form):
    """Self-gravitating generic state (G, M, R0, V0 ≠ 1), t ≤ 10 (≈ 1 rotation period, 31 Taylor
    steps): the heyoka reference (double, tol 1e-16) against scipy DOP853 at rtol 1e-12, atol 1e-14
    on ``IncompressibleRiemannEllipsoid.rhs`` (the gauge chart, liegauge's own multiplier and R_D).
    Bound 1e-11 on ξ, ξ̇: the global error DOP853 accumulates at that tolerance over ~900 steps
    (measured 2.9e-13 for both forms; heyoka's own error is ~1e-15, see the real128 comparison)."""
    model = gravity_model()
    y0 = generic_state(model)
    t = np.linspace(0.0, 10.0, 11)
    dop = solve_ivp(model.rhs, (0.0, 10.0), y0, t_eval=t, **DOP)
    assert dop.status == 0
    Xd = model.to_cartesian_flat(dop.y.T)
    S, r = run(model, form, "double", y0, t)
    X = S.cartesian(r.Y)
    assert np.max(np.abs(X - Xd)) <= 1e-11
    # a non-trivial motion (the shape changes by O(0.1)), and DOP853's own constraint drift is
    # ~1e-12 — a level the comparison resolves
    assert np.max(np.abs(X[-1] - X[0])) > 0.1
    assert np.max(np.abs(model.constraint_residual(dop.y.T)[0])) > 1e-14
    # the test can fail: dropping the constraint force changes ξ by O(1) within t = 1 (self-gravity
    # without pressure collapses the figure)
    free = solve_ivp(RiemannEllipsoid(potential=SelfGravity(G), mass=MASS, radius=RADIUS).rhs, (0, 1.0), y0, **DOP)
    assert np.max(np.abs(np.sort(free.y[18:21, -1]) - np.sort(S.model_states(r.Y[1])[18:21]))) > 1e-2


def test_harmonic_trap_agrees_with_dop853():
    """The trap (no carried integrals), t ≤ 1 (before the chart passes within 1.3% of a1 = a2 and
    DOP853 becomes slow): Cartesian reference vs DOP853 on the chart rhs, bound 1e-11 as above."""
    model = gravity_model(Harmonic(1.7))
    y0 = generic_state(model)
    t = np.linspace(0.0, 1.0, 5)
    dop = solve_ivp(model.rhs, (0.0, 1.0), y0, t_eval=t, **DOP)
    S, r = run(model, "cartesian", "double", y0, t)
    assert np.max(np.abs(S.cartesian(r.Y) - model.to_cartesian_flat(dop.y.T))) <= 1e-11


# ---------------------------------------------------------------------------------------------
# the constraint residual


@pytest.mark.parametrize("form", ["cartesian", "chart"])
@pytest.mark.parametrize("fp,tol", [("double", 1e-13), ("real128", 1e-28)])
def test_constraint_residual_stays_at_round_off(form, fp, tol):
    """Generic self-gravitating state, t ≤ 20 (2 periods, ~60 Taylor steps).  The volume error
    det ξ/V0 − 1 (a1a2a3/V0 − 1 in the chart) and the log-volume rate stay at round-off: the
    initial data are projected onto the constraint at 40 digits (heyoka_models.project_on_constraint)
    and the Baumgarte-damped constraint mode (rate α = default_constraint_damping) keeps the
    round-off of each step from accumulating.  Bounds: ~500 ε of the type (1e-13 double, 1e-28
    real128 with ε₁₂₈ = 1.9e-34); measured ≤ 1.6e-15 and ≤ 1.1e-33.  The energy (on which the
    constraint force does no work) is conserved to the same relative level."""
    model = gravity_model()
    y0 = generic_state(model)
    S, r = run(model, form, fp, y0, np.linspace(0.0, 20.0, 41))
    inv = S.invariants(r.Y)
    vol, rate = inv["volume_error"], inv["volume_rate"]
    assert float(np.max(np.abs(vol.astype(float)))) <= tol
    scale = np.max(np.abs(model.adot(S.model_states(r.Y)))) / np.min(model.axes(y0))  # 1/time
    assert float(np.max(np.abs(rate.astype(float)))) <= tol * scale
    assert rel_drift(inv["energy"]) <= tol
    # the stored diagnostic is the determinant of the stored state (numpy, float64): it can fail
    if form == "cartesian":
        det = np.linalg.det(np.asarray(r.Y[:, :9], dtype=float).reshape(-1, 3, 3))
    else:
        det = np.prod(np.asarray(r.Y[:, 18:21], dtype=float), axis=-1)
    assert np.max(np.abs(det / VOLUME - 1 - vol.astype(float))) <= 8 * EPS
    # ... and the multiplier in the stored pressure integral is liegauge's Π = μ a1a2a3
    Pi = model.pressure_integral(S.model_states(r.Y))
    assert np.max(np.abs(inv["pressure_integral"].astype(float) - Pi)) <= 1e-12 * np.max(np.abs(Pi))


def test_constraint_damping_is_what_keeps_the_volume():
    """jacobi_stable over t = 600 (50 periods): with the plain elimination c̈ = 0
    (``constraint_damping=0``) round-off in ċ accumulates and the volume error grows like t²
    (measured 5.5e-12, energy 1.5e-12); with the default Baumgarte rate it stays at round-off
    (measured 2e-15), on the same trajectory (both runs are solutions of
    the same problem: they differ by the phase error the undamped run's energy drift causes,
    ~1e-12 × ω t ≈ 3e-10 measured, bound 3e-9)."""
    case = cases.get("jacobi_stable")
    model, y0 = case.make_model(), case.initial_state()
    t = np.linspace(0.0, 600.0, 61)
    S0, r0 = run(model, "cartesian", "double", y0, t, constraint_damping=0.0)
    S1, r1 = run(model, "cartesian", "double", y0, t)
    assert S0.constraint_damping == 0.0 and S1.constraint_damping == hm.default_constraint_damping(model) > 0
    v0 = np.max(np.abs(S0.invariants(r0.Y)["volume_error"]))
    v1 = np.max(np.abs(S1.invariants(r1.Y)["volume_error"]))
    assert v1 <= 1e-14 < 1e-13 <= v0  # 1e-14: ~50 ε; the undamped error is ≥ 25× larger
    assert np.max(np.abs(r0.Y[:, :18] - r1.Y[:, :18])) <= 3e-9
    with pytest.raises(ValueError, match="constraint_damping"):
        hm.system_for(model, constraint_damping=-1.0)


# ---------------------------------------------------------------------------------------------
# chart vs Cartesian


def test_chart_and_cartesian_references_agree():
    """Two cases of different character: the generic self-gravitating state (t ≤ 20) and the
    irrotational S-type equilibrium (its catalogued chart form against the Cartesian form, over
    its full span of 10 periods).  ξ, ξ̇ agree to 1e-12: each form is accurate to ~1e-15 (see the
    DOP853 and real128 comparisons), the chart one through float64 conversion R, S → ξ (measured
    3.8e-14 and 1.1e-14)."""
    model = gravity_model()
    y0 = generic_state(model)
    t = np.linspace(0.0, 20.0, 21)
    Sc, rc = run(model, "cartesian", "double", y0, t)
    Sk, rk = run(model, "chart", "double", y0, t)
    assert np.max(np.abs(Sc.cartesian(rc.Y) - Sk.cartesian(rk.Y))) <= 1e-12
    case = cases.get("s_type_irrotational")
    assert case.form == "chart"
    model, y0 = case.make_model(), case.initial_state()
    t = np.linspace(0.0, case.t_end, 15)
    Sc, rc = run(model, "cartesian", "double", y0, t)
    Sk, rk = run(model, "chart", "double", y0, t)
    assert np.max(np.abs(Sc.cartesian(rc.Y) - Sk.cartesian(rk.Y))) <= 1e-12
    # the chart form keeps the Kelvin circulation exactly zero; the Cartesian one to round-off
    assert np.max(np.abs(Sk.invariants(rk.Y)["kelvin"])) == 0.0
    assert np.max(np.abs(Sc.invariants(rc.Y)["kelvin"])) <= 1e-15


# ---------------------------------------------------------------------------------------------
# the equilibrium cases


def _exact_relative_equilibrium(rel, t):
    """ξ(t) = R(t)ᵗ A S(t) with R = exp(t hat ω), S = exp(t hat λ) (Ṙ = hat(ω) R, Ṡ = hat(λ) S with
    constant ω, λ and R0 = S0 = I), flattened with ξ̇ = Rᵗ(−hat(ω) A + A hat(λ)) S."""
    A = np.diag(rel.axes)
    out = []
    for tk in t:
        R, S = lg.SO3.exp(tk * rel.omega), lg.SO3.exp(tk * rel.lam)
        xi = R.T @ A @ S
        xd = R.T @ (-lg.SO3.hat(rel.omega) @ A + A @ lg.SO3.hat(rel.lam)) @ S
        out.append(np.concatenate([xi.ravel(), xd.ravel()]))
    return np.array(out)


_EQ = {
    "jacobi_stable": lambda: eqm.jacobi(0.7),
    "dedekind_stable": lambda: eqm.dedekind(0.7),
    "s_type_irrotational": lambda: eqm.s_type(0.6, -2.0),
    "harmonic_nuclear": lambda: eqm.harmonic(0.6, 0.5),
}


@pytest.mark.parametrize("name", EQUILIBRIA)
def test_equilibrium_cases_stay_put(name, tmp_path):
    """Each equilibrium case, built as a double reference over its full span (10–21 rotation or
    vortex periods): the singular values of ξ stay at the equilibrium axes to 1e-12, and the whole
    state (phase of R and S included) follows the exact relative-equilibrium solution to 1e-10 —
    the brief's bound; the phase error grows like ε × (number of steps) × ω t, measured ≤ 4.9e-15
    for the axes and ≤ 1.4e-13 for ξ.  The constraint and the energy hold to 1e-13 (measured ~1e-15).
    The stored model records the volume and rebuilds, and the reference verifies."""
    case = cases.get(name)
    ref = reference.build(case, out=tmp_path / f"{name}.double.h5")
    model = ref.model
    assert isinstance(model, IncompressibleRiemannEllipsoid) and model.volume == 1.0
    assert json.loads(ref.meta["model"])["volume"] == 1.0 and "volume=1.0" in ref.meta["model_repr"]
    rel = _EQ[name]().in_model_units(model)
    X = ref.cartesian
    sv = np.linalg.svd(X[:, :9].reshape(-1, 3, 3), compute_uv=False)
    dev = np.max(np.abs(sv - np.sort(rel.axes)[::-1]), axis=1)
    assert np.max(dev) <= 1e-12
    assert np.max(np.abs(X - _exact_relative_equilibrium(rel, ref.t))) <= 1e-10
    # params record the measured deviation; they must not understate it by more than 10×
    assert np.max(dev) <= 10 * case.params["measured_max_axis_deviation"]
    # the span is what the description says: ≥ 4 periods of the slower of rotation and vortex motion
    assert case.t_end >= 4 * min(rel.period, rel.vortex_period)
    for k in ("volume_error", "volume_rate"):
        assert np.max(np.abs(ref.invariants[k])) <= 1e-13
    assert rel_drift(ref.invariants["energy"]) <= 1e-13
    assert ref.meta["constraint_damping"] == hm.default_constraint_damping(model)
    reference.verify(ref.path)


def test_perturbed_jacobi_stays_near_and_the_test_can_fail(tmp_path):
    """jacobi_perturbed: a 1e-3 kick of a stable Jacobi ellipsoid oscillates at the size of the
    kick without growing (max deviation of the singular values ≤ 3× the kick, later half no larger
    than 1.5× the earlier half — linear stability), while staying on the constraint; the same test
    applied to the unperturbed case would fail the lower bound."""
    case = cases.get("jacobi_perturbed")
    ref = reference.build(case, out=tmp_path / "jp.double.h5")
    rel = eqm.jacobi(0.7).in_model_units(ref.model)
    sv = np.linalg.svd(ref.cartesian[:, :9].reshape(-1, 3, 3), compute_uv=False)
    dev = np.max(np.abs(sv - rel.axes), axis=1)
    half = dev.size // 2
    assert 1e-4 < np.max(dev) <= 3e-3 * np.max(rel.axes)
    assert np.max(dev[half:]) <= 1.5 * np.max(dev[:half])
    assert abs(np.max(dev) - case.params["measured_max_axis_deviation"]) <= 0.05 * np.max(dev)
    assert np.max(np.abs(ref.invariants["volume_error"])) <= 1e-13
    # the state starts on the constraint although the kick changed the axes and ȧ
    vol, rate = ref.model.constraint_residual(case.initial_state())
    assert abs(vol) <= 4 * EPS and abs(rate) <= 1e-15


# ---------------------------------------------------------------------------------------------
# the unstable Maclaurin spheroid


def _bar_growth(ref, t_min=20.0, top=1e-2):
    """Fitted exponential rate of σ1 − σ2 (the bar deformation, frame-free) on t ≥ ``t_min`` (the
    decaying partner mode is down by e^(−2γ t_min) ≈ 4e-4) and below ``top`` (linear regime)."""
    sv = np.linalg.svd(ref.cartesian[:, :9].reshape(-1, 3, 3), compute_uv=False)
    d = sv[:, 0] - sv[:, 1]
    win = (ref.t >= t_min) & (d < top)
    assert win.sum() >= 100
    # an exponential rate (log d against t, not log–log): not validation.analysis's power-law fits
    return float(np.polyfit(ref.t[win], np.log(d[win]), 1)[0]), d


def test_maclaurin_unstable_grows_at_the_linear_rate(tmp_path):
    """maclaurin_unstable (e = 0.97 > 0.95289): σ1 − σ2 grows by 4 decades over the span and its
    fitted rate matches γ = √(Ω² − 4B11) √(πGρ) (EFE §33, B11 by mpmath) to 2e-3 — the bias of a
    straight-line fit from the leftover decaying mode and the onset of nonlinearity at amplitude
    1e-2 (measured 1.0e-4; DOP853 on the numpy field gives the same).  The stable spheroid e = 0.93
    with the same split does not grow: σ1 − σ2 beats between the two stable modes Ω ± (4B11 − Ω²)^½
    and stays ≤ 10× its start (measured 2.5×), where the unstable one gains 1e4."""
    case = cases.get("maclaurin_unstable")
    gamma = cases.maclaurin_bar_growth_rate(0.97)
    assert abs(gamma - case.params["predicted_growth_rate"]) <= 1e-12 * gamma
    assert math.isnan(cases.maclaurin_bar_growth_rate(0.93))
    ref = reference.build(case, out=tmp_path / "mu.double.h5")
    rate, d = _bar_growth(ref)
    assert d[-1] / d[0] > 1e3
    assert abs(rate / gamma - 1) <= 2e-3
    assert abs(abs(rate / gamma - 1) - case.params["measured_growth_rate_relative_error"]) <= 5e-4
    assert np.max(np.abs(ref.invariants["volume_error"])) <= 1e-13
    stable = dataclasses.replace(
        case,
        name="maclaurin_stable_probe",
        state0=lambda model: eqm.maclaurin(0.93).state(model, split=1e-5),
    )
    ref_s = reference.build(stable, out=tmp_path / "ms.double.h5")
    sv = np.linalg.svd(ref_s.cartesian[:, :9].reshape(-1, 3, 3), compute_uv=False)
    d_s = sv[:, 0] - sv[:, 1]
    assert np.max(d_s) <= 10 * d_s[0]


# ---------------------------------------------------------------------------------------------
# the library


def test_incompressible_model_spec_round_trip_and_bad_spec(tmp_path):
    """The file's model JSON records the volume, rebuilding gives the same model, and a spec without
    the volume is refused (an incompressible problem is not defined without it).  The
    real128 build of a short stretch conserves its invariants to ≤ 1e-25 (issue 4) and verifies."""
    model = gravity_model()
    spec = reference.model_spec(model)
    assert spec["volume"] == VOLUME and spec["class"] == "IncompressibleRiemannEllipsoid"
    back = reference.model_from_spec(spec)
    assert isinstance(back, IncompressibleRiemannEllipsoid) and back.volume == VOLUME and back.m == model.m
    with pytest.raises(ValueError, match="volume"):
        reference.model_from_spec({k: v for k, v in spec.items() if k != "volume"})
    case = cases.Case("user_incompressible", model, generic_state, t_end=5.0, n_samples=11)
    ref = reference.build(case, fp="real128", out=tmp_path / "u.real128.h5")
    loaded = reference.load(ref.path)
    assert loaded.model.volume == VOLUME and loaded.system.constraint_damping == ref.meta["constraint_damping"]
    for k in ("energy", "casimir_L", "casimir_C"):
        q = loaded.invariant(k, quad=True)
        assert float(np.max(np.abs((q - q[0]).astype(float)))) <= 1e-25 * abs(float(q[0]))
    assert float(np.max(np.abs(loaded.invariant("volume_error", quad=True).astype(float)))) <= 1e-28
    assert ref.meta["forward_backward_error"] <= 1e-28
    reference.verify(ref.path)
