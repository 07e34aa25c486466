"""Behaviour of the mechanical systems: API shapes, batches, and bad input (issue: foundation)."""

import numpy as np
import pytest

import liegauge as lg
from liegauge.groups import so3 as SO3

H = lg.potentials.Harmonic(k=1.0)


@pytest.fixture
def model():
    return lg.RiemannEllipsoid(potential=H, mass=1.0, radius=1.0)


def triaxial(model, **kw):
    return model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2), adot=(0.05, -0.02, 0.03), **kw)


def test_public_api_shapes(model):
    y = triaxial(model)
    assert y.shape == (30,)
    for f in (model.L, model.C, model.L_lab, model.kelvin, model.axes, model.omega, model.lam):
        assert np.asarray(f(y)).shape == (3,)
    xi, xd = model.to_cartesian(y)
    assert xi.shape == (3, 3) and xd.shape == (3, 3)
    assert np.isclose(model.energy(model.from_cartesian(xi, xd)), model.energy(y), rtol=1e-14)
    assert np.allclose(model.omega(y), (0.3, -0.2, 0.5)) and np.allclose(model.lam(y), (0.1, 0.4, -0.2))


def test_batches_match_loops(model):
    rng = np.random.default_rng(0)
    a = np.array([1.3, 1.0, 0.7]) + rng.uniform(-0.05, 0.05, (4, 2, 3))
    w, l, ad = (rng.uniform(-0.5, 0.5, (4, 2, 3)) for _ in range(3))
    R = SO3.random(rng, (4, 2))
    yb = model.state(a=a, omega=w, lam=l, adot=ad, R=R)
    assert yb.shape == (4, 2, 30)
    E = model.energy(yb)
    assert E.shape == (4, 2)
    for n in range(4):
        for m in range(2):
            y1 = model.state(a=a[n, m], omega=w[n, m], lam=l[n, m], adot=ad[n, m], R=R[n, m])
            assert np.allclose(yb[n, m], y1)
            assert np.isclose(E[n, m], model.energy(y1))
    for f in (model.L_lab, model.kelvin, model.casimir, model.rhs.__func__):
        out = f(yb) if f is not model.rhs.__func__ else model.rhs(0.0, yb)
        assert out.shape[:2] == (4, 2)
    xi, xd = model.to_cartesian(yb)
    assert xi.shape == (4, 2, 3, 3)
    assert np.allclose(model.energy(model.from_cartesian(xi, xd)), E)
    # the api_contract batch: zero velocities broadcast
    yz = model.state(
        a=np.tile([1.3, 1.0, 0.7], (4, 1)), omega=np.zeros((4, 3)), lam=np.zeros((4, 3)), adot=np.zeros((4, 3))
    )
    assert model.energy(yz).shape == (4,)


def test_rigid_body_api():
    body = lg.RigidBody(inertia=(2.0, 1.0, 2 / 3))
    x = body.state(L=(np.cos(1.1), 0.0, np.sin(1.1)))
    assert x.shape == (12,)
    assert np.isclose(body.casimir(x), 1.0)
    L = np.array([np.cos(1.1), 0.0, np.sin(1.1)])
    assert np.isclose(body.energy(x), 0.5 * np.sum(L**2 / np.array([2.0, 1.0, 2 / 3])))
    assert np.allclose(body.L_lab(x), L)  # R = I
    R = SO3.exp([0.4, 0.2, -0.3])
    x2 = body.state(L=L, R=R)
    assert np.allclose(body.L_lab(x2), R.T @ L)
    xb = body.state(L=np.tile(L, (5, 1)))
    assert body.energy(xb).shape == (5,) and body.L_lab(xb).shape == (5, 3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(a=(1.0, -1.0, 0.5)), "positive axis"),
        (dict(a=(1.0, 0.0, 0.5)), "positive axis"),
        (dict(a=(1.0, np.nan, 0.5)), "NaN"),
        (dict(a=(1.0, 0.5)), r"shape \(\.\.\., 3\)"),
        (dict(a=(1.3, 1.0, 0.7), omega=(0.0, np.inf, 0.0)), "omega contains NaN or inf"),
        (dict(a=(1.3, 1.0, 0.7), R=np.eye(3) * 1.1), "not orthogonal"),
        (dict(a=(1.3, 1.0, 0.7), S=np.diag([1.0, 1.0, -1.0])), "det"),
        (dict(a=(1.0, 1.0, 0.7)), "degenerate"),
    ],
)
def test_state_bad_input(model, kwargs, match):
    with pytest.raises(ValueError, match=match):
        model.state(**kwargs)


def test_degenerate_message_explains_gauge(model):
    with pytest.raises(lg.ChartSingularError) as err:
        model.state(a=(1.0, 0.7, 0.7))
    msg = str(err.value)
    assert "a_2 = a_3" in msg and "ω_1 − λ_1" in msg and "Cartesian" in msg


def test_from_cartesian_bad_input(model):
    y = triaxial(model)
    xi, xd = model.to_cartesian(y)
    # det ξ < 0 (an axis passed through zero): the same physical state with signed axes
    y_neg = model.from_cartesian(-xi, -xd)
    assert np.all(model.axes(y_neg) < 0)
    assert np.allclose(model.axes(y_neg), -model.axes(model.canonical(y)), atol=1e-14)
    assert np.isclose(model.energy(y_neg), model.energy(y), rtol=1e-14)  # even potential
    assert np.allclose(model.to_cartesian(y_neg)[0], -xi, atol=1e-14)
    assert np.allclose(model.to_cartesian(y_neg)[1], -xd, atol=1e-14)
    assert np.allclose(model.L_lab(y_neg), model.L_lab(y), atol=1e-14)
    with pytest.raises(ValueError, match="det"):
        model.from_cartesian(np.diag([1.0, 1.0, 0.0]), xd)  # an axis collapsed
    with pytest.raises(ValueError, match="NaN"):
        model.from_cartesian(np.full((3, 3), np.nan), xd)
    with pytest.raises(lg.ChartSingularError, match="degenerate"):
        model.from_cartesian(SO3.exp([0.1, 0.2, 0.3]) @ np.diag([1.0, 1.0, 0.6]), xd)
    with pytest.raises(ValueError, match="xidot"):
        model.from_cartesian(xi, np.zeros((3, 2)))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(mass=0.0), "mass must be a positive"),
        (dict(mass=-1.0), "mass must be a positive"),
        (dict(radius=np.nan), "radius must be a positive"),
        (dict(potential="harmonic"), "potential must be a liegauge.potentials.Potential"),
    ],
)
def test_model_constructor_bad_input(kwargs, match):
    args = dict(potential=H, mass=1.0, radius=1.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        lg.RiemannEllipsoid(**args)


@pytest.mark.parametrize("inertia, match", [((1.0, 0.0, 1.0), r"I2"), ((1.0, 2.0), "three"), ((1, -1, 1), "I2")])
def test_rigid_body_bad_inertia(inertia, match):
    with pytest.raises(ValueError, match=match):
        lg.RigidBody(inertia=inertia)


def test_non_invariant_potential_rejected():
    bad = lg.potentials.Custom(
        lambda a: a[..., 0] ** 2, lambda a: np.stack([2 * a[..., 0], 0 * a[..., 0], 0 * a[..., 0]], -1), check=False
    )
    with pytest.raises(ValueError, match="not invariant under permutations"):
        lg.RiemannEllipsoid(potential=bad)


def test_check_state(model):
    y = triaxial(model)
    model.check_state(y)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 30\)"):
        model.check_state(y[:12])
    z = y.copy()
    z[5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        model.check_state(z)
    z = y.copy()
    z[0] += 1e-3
    with pytest.raises(ValueError, match="not orthogonal"):
        model.check_state(z)


def test_rotation_vibration_api():
    rv = lg.RotationVibration(potential=H)
    y = rv.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), adot=(0.01, 0.0, -0.02))
    assert y.shape == (18,)
    assert np.allclose(rv.omega(y), (0.3, -0.2, 0.5))
    assert np.isfinite(rv.energy(y)) and rv.L_lab(y).shape == (3,)
    with pytest.raises(ValueError, match="positive axis"):
        rv.state(a=(1.0, 0.0, 1.0))


def _models_and_states():
    rng = np.random.default_rng(21)
    body = lg.RigidBody(inertia=(2.0, 1.0, 2 / 3))
    rv = lg.RotationVibration(potential=lg.potentials.Quartic(1.0, 0.3))
    rm = lg.RiemannEllipsoid(potential=lg.potentials.Quartic(1.0, 0.3), mass=1.3, radius=0.8)
    return [
        (body, body.state(L=(0.3, -0.8, 0.5), R=SO3.random(rng))),
        (rv, rv.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), adot=(0.02, 0.01, -0.03), R=SO3.random(rng))),
        (rm, triaxial(rm, R=SO3.random(rng), S=SO3.random(rng))),
    ]


@pytest.mark.parametrize("k", range(3))
def test_lie_algebra_form_matches_flat_rhs(k):
    # The RKMK form ẏ = f(y)·y: d/dε exp(ε f(y))·y at ε = 0 equals the flattened ODE rhs(y)
    # (central difference, error O(ε²) = 1e-12 plus round-off 1e-16/ε = 1e-10).
    model, y = _models_and_states()[k]
    f = model.generator(y)
    assert f.shape == (model.group.dim,)
    eps = 1e-6
    d = (model.exp_act(eps * f, y) - model.exp_act(-eps * f, y)) / (2 * eps)
    assert np.allclose(d, model.rhs(0.0, y), atol=1e-9)
    # and the action is a group action: exp(u)·(exp(v)·y) = (exp(u) exp(v))·y
    u, v = 0.3 * f, -0.2 * f[::-1].copy()
    lhs = model.exp_act(u, model.exp_act(v, y))
    rhs = model.act(model.group.compose(model.group.exp(u), model.group.exp(v)), y)
    assert np.allclose(lhs, rhs, atol=1e-14)


def test_observables_check_state_length(model):
    body = lg.RigidBody(inertia=(2.0, 1.0, 2 / 3))
    with pytest.raises(ValueError, match=r"RigidBody state has shape \(\.\.\., 12\)"):
        body.energy(triaxial(model))
    with pytest.raises(ValueError, match=r"\(\.\.\., 30\)"):
        model.energy(np.zeros(12))


def test_canonical_is_idempotent_at_sign_ties(model):
    # R = exp(π/4 e_3) has rows with two entries of equal magnitude: round-off in the SVD must not
    # flip the sign choice (the rule breaks ties by the first near-maximal entry).
    for R in (SO3.exp([0, 0, np.pi / 4]), SO3.exp([np.pi / 4, 0, 0]), SO3.exp([0, np.pi / 2, 0])):
        y = triaxial(model, R=R, S=SO3.exp([0.0, np.pi / 4, 0.0]))
        c1 = model.canonical(y)
        for _ in range(5):
            c2 = model.canonical(c1)
            assert np.allclose(c2, c1, atol=1e-13)
            c1 = c2


def test_check_state_rejects_collapsed_or_degenerate_axes(model):
    y = triaxial(model)
    z = y.copy()
    z[18:21] = (1.0, 1.0, 0.5)
    with pytest.raises(lg.ChartSingularError):
        model.check_state(z)
    z[18:21] = (1.0, 0.0, 0.5)
    with pytest.raises(ValueError, match="zero axis"):
        model.check_state(z)
    z[18:21] = (1.3, 1.0, -0.7)  # a signed axis (after a collapse) is a valid chart point
    model.check_state(z)


@pytest.mark.parametrize("method", ["LieTrotter", "Strang", "Yoshida4"])
@pytest.mark.parametrize("kind", ["riemann", "rotvib"])
def test_default_part_order_puts_V_last_and_is_the_same_method(kind, method):
    """V commutes with each h_k (both act at fixed a and their p kicks do not read p), so the default
    order (K, h1, h2, h3, V) gives the same map as (K, V, h1, h2, h3) in exact arithmetic.  Measured
    after 200 steps: ≤ 8.1e-15 apart; tolerance 1e-13 (round-off carried along the run), while the
    non-commuting swap (V before K) differs by the splitting error, 1.2e-10 (Yoshida4) to 5e-3
    (LieTrotter) — checked too (> 1e-10), so that the comparison can fail."""
    import integrators as itg

    pot = lg.potentials.Quartic(1.0, 0.3) + lg.potentials.Polytrope(0.5, 5 / 3)
    if kind == "riemann":
        model = lg.RiemannEllipsoid(potential=pot)
        y0 = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2), adot=(0.05, 0, -0.02))
    else:
        model = lg.RotationVibration(potential=pot)
        y0 = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), adot=(0.05, 0, -0.02))
    assert model.splitting == ("K", "h1", "h2", "h3", "V")
    default = itg.solve(model, y0, 0.4, h=0.002, method=method)
    old = itg.solve(model, y0, 0.4, h=0.002, method=method, order=("K", "V", "h1", "h2", "h3"))
    swapped = itg.solve(model, y0, 0.4, h=0.002, method=method, order=("V", "K", "h1", "h2", "h3"))
    assert default.success and old.success and swapped.success
    assert np.max(np.abs(default.states - old.states)) <= 1e-13
    assert np.max(np.abs(default.states - swapped.states)) > 1e-10


def test_degenerate_shape_raises_instead_of_returning_inf():
    """At a_1 = a_2 the chart's energy and velocities are infinite ((L_k − C_k)²/(a_i − a_j)², SPEC §3):
    energy, generator and rhs raise the ChartSingularError that explains it, not inf/NaN."""
    model = lg.RiemannEllipsoid(potential=lg.potentials.Harmonic(1.0))
    y = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2))
    y[19] = y[18]  # a_2 = a_1
    for f in (model.energy, model.generator, lambda z: model.rhs(0.0, z)):
        with pytest.raises(lg.ChartSingularError, match="a_1 = a_2"):
            f(y)
    nan = np.full_like(y, np.nan)  # a NaN state stays NaN (the drivers call it diverged)
    assert np.isnan(model.energy(nan))
