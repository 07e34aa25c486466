"""The paper's equations, walked by label (seed = Rosensteel & Troupe, LaTeX labels in
``\\label{}``), each checked numerically against an independent computation.

Finite differences are central, step 1e-6 on O(1) quantities: truncation O(h²) ~ 1e-12, round-off
~ 1e-16/1e-6 = 1e-10, hence the 1e-8 tolerances on derivatives below.
"""

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import liegauge as lg
from problems import central_difference
from liegauge._model import PAIRS
from liegauge.groups import so3 as SO3

FD_H = 1e-6
FD_TOL = 1e-8
ROUND = 1e-13  # a few dozen flops on O(1) numbers


def model_and_state(seed=0, potential=None):
    rng = np.random.default_rng(seed)
    model = lg.RiemannEllipsoid(potential=potential or lg.potentials.Quartic(1.0, 0.3), mass=1.7, radius=0.9)
    a = np.sort(rng.uniform(0.6, 1.6, 3))[::-1] + np.array([0.2, 0.1, 0.0])
    y = model.state(
        a=a,
        omega=rng.uniform(-0.6, 0.6, 3),
        lam=rng.uniform(-0.6, 0.6, 3),
        adot=rng.uniform(-0.1, 0.1, 3),
        R=SO3.random(rng),
        S=SO3.random(rng),
    )
    return model, y


def riemann_kinetic(m, a, w, l, adot):
    """Eq.(Riemannkinetic) in its trace form, (m/2)(−tr(A²Ω²) + tr(Ȧ²) − tr(A²Λ²) + 2 tr(Ω A Λ A))."""
    A, Om, La, Ad = np.diag(a), SO3.hat(w), SO3.hat(l), np.diag(adot)
    return (
        0.5
        * m
        * (-np.trace(A @ A @ Om @ Om) + np.trace(Ad @ Ad) - np.trace(A @ A @ La @ La) + 2 * np.trace(Om @ A @ La @ A))
    )


def fd(f, x, h=FD_H):
    return central_difference(f, x, h)


@pytest.mark.parametrize("seed", range(4))
def test_Riemannkinetic_equals_trace_of_xidot(seed):
    model, y = model_and_state(seed)
    xi, xd = model.to_cartesian(y)
    T_trace = 0.5 * model.m * np.trace(xd @ xd.T)  # (MR0²/10) tr(ξ̇ ξ̇ᵗ), seed §3.2
    T_paper = riemann_kinetic(model.m, model.axes(y), model.omega(y), model.lam(y), model.adot(y))
    assert np.isclose(T_paper, T_trace, rtol=ROUND)
    assert np.isclose(model.kinetic(y), T_trace, rtol=ROUND)  # the Hamiltonian form of SPEC §2
    # the expanded sum of SPEC §2
    a, w, l = model.axes(y), model.omega(y), model.lam(y)
    s = sum((a[i] ** 2 + a[j] ** 2) * (w[k] ** 2 + l[k] ** 2) - 4 * a[i] * a[j] * w[k] * l[k] for i, j, k in PAIRS)
    assert np.isclose(0.5 * model.m * (s + np.sum(model.adot(y) ** 2)), T_trace, rtol=ROUND)


@pytest.mark.parametrize("seed", range(3))
def test_momenta_are_derivatives_of_T(seed):
    # L_k = ∂T/∂ω_k and C_k = −∂T/∂λ_k (seed §3.3), by finite differences of Eq.(Riemannkinetic)
    model, y = model_and_state(seed)
    a, w, l, ad = model.axes(y), model.omega(y), model.lam(y), model.adot(y)
    dT_dw = fd(lambda v: riemann_kinetic(model.m, a, v, l, ad), w)
    dT_dl = fd(lambda v: riemann_kinetic(model.m, a, w, v, ad), l)
    assert np.allclose(model.L(y), dT_dw, atol=FD_TOL)
    assert np.allclose(model.C(y), -dT_dl, atol=FD_TOL)


@pytest.mark.parametrize("seed", range(3))
def test_hamiltonian_derivatives(seed):
    # ∂H/∂L = ω, ∂H/∂C = −λ, ∂H/∂p = ȧ (SPEC §2), by finite differences of model.energy
    model, y = model_and_state(seed)
    off = {k: v[0] for k, v in model.layout.items()}

    def H_of(block):
        def f(v):
            z = y.copy()
            z[off[block] : off[block] + 3] = v
            return model.energy(z)

        return f

    assert np.allclose(fd(H_of("L"), model.L(y)), model.omega(y), atol=FD_TOL)
    assert np.allclose(fd(H_of("C"), model.C(y)), -model.lam(y), atol=FD_TOL)
    assert np.allclose(fd(H_of("p"), model.p(y)), model.adot(y), atol=FD_TOL)
    assert np.allclose(fd(H_of("a"), model.axes(y)), model.dH_da(y), atol=FD_TOL * 10)


@pytest.mark.parametrize("seed", range(3))
def test_axisvibrations_lagrangian_form(seed):
    # Eq.(axisvibrations): m ä_i = ∂T/∂a_i − ∂V/∂a_i with T(a, ω, λ, ȧ) at fixed velocities
    # (Lagrangian); this must equal the Hamiltonian ṗ = −∂H/∂a at fixed momenta.
    model, y = model_and_state(seed)
    a, w, l, ad = model.axes(y), model.omega(y), model.lam(y), model.adot(y)
    dT_da = fd(lambda v: riemann_kinetic(model.m, v, w, l, ad), a)
    pdot = model.rhs(0.0, y)[21:24]
    assert np.allclose(pdot, dT_da - model.dV(a), atol=FD_TOL * 10)


@pytest.mark.parametrize("seed", range(3))
def test_threeterms(seed):
    # Eq.(threeterms): u = ξ̇ ξ⁻¹ = Rᵗ(−Ω + A⁻¹Ȧ + A Λ A⁻¹) R
    model, y = model_and_state(seed)
    xi, xd = model.to_cartesian(y)
    R, a = model.R(y), model.axes(y)
    A = np.diag(a)
    Ai = np.diag(1 / a)
    u = R.T @ (-SO3.hat(model.omega(y)) + Ai @ np.diag(model.adot(y)) + A @ SO3.hat(model.lam(y)) @ Ai) @ R
    assert np.allclose(xd @ np.linalg.inv(xi), u, atol=ROUND)


@pytest.mark.parametrize("seed", range(3))
def test_gl3velocity(seed):
    # Eq.(gl3velocity): the velocity of t ↦ R(t)ᵗ A(t) S(t) is the sum of the rotational term
    # (Ω R)_ij ∂/∂R_ij, the vibrational ȧ_i ∂/∂a_i and the vortex term (Λ S)_ij ∂/∂S_ij.
    # Build the curve from the three flows independently and differentiate it numerically.
    model, y = model_and_state(seed)
    R, S, a = model.R(y), model.S(y), model.axes(y)
    w, l, ad = model.omega(y), model.lam(y), model.adot(y)

    def xi_at(t):
        Rt = SO3.exp(t * w) @ R  # Ṙ = Ω R
        St = SO3.exp(t * l) @ S  # Ṡ = Λ S
        return Rt.T @ np.diag(a + t * ad) @ St

    h = 1e-5
    dxi = (xi_at(h) - xi_at(-h)) / (2 * h)
    _, xd = model.to_cartesian(y)
    assert np.allclose(dxi, xd, atol=1e-9)  # O(h²) = 1e-10 truncation


def test_metric_invariance():
    # g_ξ(R_X, R_Y) = tr(X ξξᵗ Yᵗ) is invariant under left SO(3) (with Ad_r on X, Y) and right G.
    rng = np.random.default_rng(7)

    def g(xi, X, Y):
        return np.trace(X @ xi @ xi.T @ Y.T)

    for _ in range(5):
        xi = rng.standard_normal((3, 3))
        xi *= np.sign(np.linalg.det(xi))
        X, Y = rng.standard_normal((3, 3)), rng.standard_normal((3, 3))
        r, q = SO3.random(rng), SO3.random(rng)
        assert np.isclose(g(r @ xi, r @ X @ r.T, r @ Y @ r.T), g(xi, X, Y), rtol=ROUND)
        assert np.isclose(g(xi @ q.T, X, Y), g(xi, X, Y), rtol=ROUND)
    # and therefore the kinetic energy (m/2)tr(ξ̇ξ̇ᵗ) is invariant: T(rξ, rξ̇) = T(ξg⁻¹, ξ̇g⁻¹) = T
    model, y = model_and_state(1)
    xi, xd = model.to_cartesian(y)
    r, q = SO3.random(rng), SO3.random(rng)
    E = model.cartesian_energy(xi, xd)
    assert np.isclose(model.cartesian_energy(r @ xi, r @ xd), E, rtol=ROUND)
    assert np.isclose(model.cartesian_energy(xi @ q.T, xd @ q.T), E, rtol=ROUND)


def test_rigid_moments():
    # λ = 0 reduces the Riemann momenta to rigid rotation: L_k = I_k ω_k, I_k = m(a_i² + a_j²) (seed §2.3)
    model, y = model_and_state(2)
    a, w = model.axes(y), model.omega(y)
    L, _ = model.momenta(a, w, np.zeros(3))
    body = lg.RigidBody.from_ellipsoid(a, mass=model.mass, radius=model.radius)
    assert np.allclose(L, body.inertia * w, rtol=ROUND)
    I_expected = [
        model.m * (a[1] ** 2 + a[2] ** 2),
        model.m * (a[2] ** 2 + a[0] ** 2),
        model.m * (a[0] ** 2 + a[1] ** 2),
    ]
    assert np.allclose(body.inertia, I_expected, rtol=ROUND)
    # rigid kinetic energy −(m/2) tr(A² Ω²) = ½ Σ I_k ω_k²  (seed §2.3, (Ω²)_ij = ω_iω_j − δ_ij|ω|²)
    A, Om = np.diag(a), SO3.hat(w)
    assert np.isclose(-0.5 * model.m * np.trace(A @ A @ Om @ Om), 0.5 * np.sum(body.inertia * w * w), rtol=ROUND)
    assert np.allclose(Om @ Om, np.outer(w, w) - np.dot(w, w) * np.eye(3), atol=ROUND)


@pytest.mark.parametrize("seed", range(3))
def test_lax_equations_conserve_lab_momentum_and_kelvin(seed):
    # Eq.(riemannrotation): L̇ = −ω×L, Ċ = −λ×C with Ṙ = ΩR, Ṡ = ΛS  ⇔  d/dt(RᵗL) = 0, d/dt(SᵗC) = 0
    model, y = model_and_state(seed)
    dy = model.rhs(0.0, y)
    R, S, L, C = model.R(y), model.S(y), model.L(y), model.C(y)
    dR, dS, dL, dC = (model.block(dy, k) for k in ("R", "S", "L", "C"))
    assert np.allclose(dR.T @ L + R.T @ dL, 0, atol=ROUND)
    assert np.allclose(dS.T @ C + S.T @ dC, 0, atol=ROUND)
    # Lax form: d/dt L̃ = [Ω, L̃]
    Om, La = SO3.hat(model.omega(y)), SO3.hat(model.lam(y))
    assert np.allclose(SO3.hat(dL), Om @ SO3.hat(L) - SO3.hat(L) @ Om, atol=ROUND)
    assert np.allclose(SO3.hat(dC), La @ SO3.hat(C) - SO3.hat(C) @ La, atol=ROUND)


def test_rigidrotation_euler_equation():
    # Eq.(rigidrotation): L̇ = −ω × L and Ṙ = ΩR, hence d/dt RᵗL = 0 and dH/dt = 0
    body = lg.RigidBody(inertia=(2.0, 1.0, 2 / 3))
    x = body.state(L=(np.cos(1.1), 0.0, np.sin(1.1)), R=SO3.exp([0.3, -0.1, 0.7]))
    dx = body.rhs(0.0, x)
    R, L, dR, dL = body.R(x), body.L(x), body.block(dx, "R"), body.block(dx, "L")
    w = L / body.inertia
    assert np.allclose(dL, -np.cross(w, L), atol=ROUND)
    assert np.allclose(dR.T @ L + R.T @ dL, 0, atol=ROUND)
    assert np.isclose(np.dot(w, dL), 0, atol=ROUND)  # dH/dt = ω·L̇
    assert np.isclose(body.casimir(x), 1.0, rtol=ROUND)


def test_kineticrv_and_rotation_vibration():
    # Eq.(kineticrv): T = (m/2)(−tr(A²Ω²) + tr(Ȧ²)); Eq.(axisvibrations) with this T
    model = lg.RotationVibration(potential=lg.potentials.Quartic(1.0, 0.3), mass=1.3, radius=1.1)
    a, w, ad = np.array([1.4, 1.0, 0.6]), np.array([0.3, -0.5, 0.2]), np.array([0.02, -0.03, 0.05])
    y = model.state(a=a, omega=w, adot=ad, R=SO3.exp([0.2, 0.1, -0.4]))

    def T(a_, w_, ad_):
        A, Om = np.diag(a_), SO3.hat(w_)
        return 0.5 * model.m * (-np.trace(A @ A @ Om @ Om) + np.dot(ad_, ad_))

    assert np.isclose(model.kinetic(y), T(a, w, ad), rtol=ROUND)
    assert np.allclose(model.L(y), fd(lambda v: T(a, v, ad), w), atol=FD_TOL)
    pdot = model.block(model.rhs(0.0, y), "p")
    assert np.allclose(pdot, fd(lambda v: T(v, w, ad), a) - model.dV(a), atol=FD_TOL * 10)
    # and it is the Riemann ellipsoid with λ ≡ 0 at this instant (S frozen)
    rm = lg.RiemannEllipsoid(potential=model.potential, mass=model.mass, radius=model.radius)
    yr = rm.state(a=a, omega=w, lam=np.zeros(3), adot=ad, R=model.R(y))
    assert np.isclose(rm.kinetic(yr), model.kinetic(y), rtol=ROUND)


def test_symmetry_group_K_and_canonical_representative():
    # ξ = Rᵗ A S is invariant under (R, A, S) ↦ (kR, kAkᵗ, kS) for the 24 signed permutations k
    # of det 1 (seed §2.4); from_cartesian picks one canonical representative, idempotently.
    model, y = model_and_state(3)
    xi, xd = model.to_cartesian(y)
    R, S, a = model.R(y), model.S(y), model.axes(y)
    ks = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1, -1), repeat=3):
            k = np.zeros((3, 3))
            k[range(3), perm] = signs
            if np.linalg.det(k) > 0:
                ks.append(k)
    assert len(ks) == 24
    E = model.energy(y)
    canon = model.canonical(y)
    for k in ks:
        A2 = k @ np.diag(a) @ k.T
        assert np.allclose(np.diag(np.diag(A2)), A2)
        assert np.allclose((k @ R).T @ A2 @ (k @ S), xi, atol=ROUND)
        # the same physical state expressed with the transformed chart point
        Rk, Sk, ak = k @ R, k @ S, np.diag(A2)
        yk = model.from_cartesian(Rk.T @ np.diag(ak) @ Sk, xd)
        assert np.allclose(yk, canon, atol=1e-12)
        assert np.isclose(model.energy(yk), E, rtol=1e-12)
    # idempotent, sorted descending, det +1
    assert np.allclose(model.canonical(canon), canon, atol=ROUND)
    assert np.all(np.diff(model.axes(canon)) < 0)
    assert np.isclose(np.linalg.det(model.R(canon)), 1) and np.isclose(np.linalg.det(model.S(canon)), 1)
    # invariants agree between the chart and the Cartesian formulas of SPEC §2
    assert np.allclose(model.cartesian_L_lab(xi, xd), model.L_lab(y), atol=ROUND)
    assert np.allclose(model.cartesian_kelvin(xi, xd), model.kelvin(y), atol=ROUND)
    assert np.allclose(model.L_lab(canon), model.L_lab(y), atol=ROUND)


def test_cartesian_force_is_gradient():
    # ∂V/∂ξ = Rᵗ diag(∂V/∂a) S (SPEC §2): compare −force with finite differences of V(singular values)
    model, y = model_and_state(0)
    xi, _ = model.to_cartesian(y)

    def V_of(x):
        return model.V(np.linalg.svd(x.reshape(3, 3), compute_uv=False))

    g = fd(V_of, xi.ravel()).reshape(3, 3)
    assert np.allclose(-model.cartesian_force(xi), g, atol=FD_TOL * 10)


def test_chart_and_cartesian_forms_agree_over_t20():
    # Integrate both forms with scipy DOP853 at rtol = atol = 1e-12 from the same non-degenerate
    # state; the issue expects ξ(t) to agree to ~1e-9 or better (global error of each solve is
    # ~1e-11 over t = 20 for this smooth orbit).  Pressure keeps the orbit in GL+(3): with a trap
    # alone a_3 passes through zero at t ≈ 0.7.
    P = lg.potentials
    model = lg.RiemannEllipsoid(potential=P.Harmonic(1.0) + P.Polytrope(kappa=0.5, gamma=5 / 3))
    y0 = model.state(a=(1.3, 1.0, 0.7), omega=(0.3, -0.2, 0.5), lam=(0.1, 0.4, -0.2), adot=(0.05, -0.02, 0.03))
    ts = np.linspace(0, 20, 11)
    s1 = solve_ivp(model.rhs, (0, 20), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=ts)
    s2 = solve_ivp(
        model.cartesian_rhs, (0, 20), model.to_cartesian_flat(y0), method="DOP853", rtol=1e-12, atol=1e-12, t_eval=ts
    )
    xi_chart = model.to_cartesian_flat(s1.y.T)[:, :9]
    assert np.max(np.abs(xi_chart - s2.y.T[:, :9])) < 1e-9
    assert np.min(model.axes(s1.y.T)) > 0.4  # stays in GL+(3) (measured min 0.48 on a fine grid)
    assert np.min(model.min_gap(s1.y.T)) > 1e-3  # and away from a_i = a_j (measured 4.9e-3)
    # the invariants of SPEC §2 along the chart solution (DOP853 is not conservative: 1e-10 bound)
    inv0 = model.invariants(y0)
    for yk in s1.y.T:
        inv = model.invariants(yk)
        assert abs(inv["energy"] - inv0["energy"]) < 1e-10 * abs(inv0["energy"])
        assert np.allclose(inv["L_lab"], inv0["L_lab"], atol=1e-10)
        assert np.allclose(inv["kelvin"], inv0["kelvin"], atol=1e-10)


def test_subflows_are_exact_and_conservative():
    # Each sub-flow of H = K + V + h1 + h2 + h3 (SPEC §6) is the exact flow of its Hamiltonian:
    # compare with solve_ivp on the sub-Hamiltonian's own vector field, and check conservation.
    model, y = model_and_state(5)
    tau = 0.37
    inv0 = model.invariants(y)
    for flow in model.subflows.values():
        z = flow(y, tau)
        inv = model.invariants(z)
        for key in ("casimir_L", "casimir_C"):
            assert np.isclose(inv[key], inv0[key], rtol=ROUND)
        assert np.allclose(inv["L_lab"], inv0["L_lab"], atol=ROUND)
        assert np.allclose(inv["kelvin"], inv0["kelvin"], atol=ROUND)
        assert model.orthogonality_defect(z) < 1e-14
        # the group property of an exact flow: φ_τ ∘ φ_τ = φ_2τ
        assert np.allclose(flow(flow(y, tau), tau), flow(y, 2 * tau), atol=1e-12)
    # h_k flow against direct integration of ẏ = X_{h_k}(y): ω = ω_k e_k, λ = λ_k e_k, ṗ = −∂h_k/∂a
    for k in range(3):

        def field(t, z, k=k):
            zz = z.copy()
            w, l = model.omega(zz), model.lam(zz)
            wk, lk = np.zeros(3), np.zeros(3)
            wk[k], lk[k] = w[k], l[k]
            # ∂h_k/∂a from dH_da (itself checked against finite differences above) with the other
            # axes' momenta zeroed, so that h_l = 0 for l ≠ k, minus the potential's part
            zk = zz.copy()
            for l_ in range(3):
                if l_ != k:
                    zk[24 + l_] = 0.0
                    zk[27 + l_] = 0.0
            dh = model.dH_da(zk) - model.dV(model.axes(zk))
            return model.pack(
                R=SO3.hat(wk) @ model.R(zz),
                S=SO3.hat(lk) @ model.S(zz),
                a=np.zeros(3),
                p=-dh,
                L=-np.cross(wk, model.L(zz)),
                C=-np.cross(lk, model.C(zz)),
            )

        ref = solve_ivp(field, (0, tau), y, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
        assert np.allclose(model.subflows[f"h{k + 1}"](y, tau), ref, atol=1e-11)
