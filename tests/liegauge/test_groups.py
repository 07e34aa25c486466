"""Property tests written once and run for every group (STYLE.md: axioms, exp∘log, log∘exp,
exp == expm∘hat, the Ad identity, bracket == vee([hat, hat]), dexpinv∘dexp = id, dexp by
perturbation), plus the paper's convention for SO(3) (seed §2.2, SPEC §1)."""

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import liegauge as lg
from liegauge.groups import GL3, SO3, Product, Rn

# Round-off scale: the verbs are O(10) flops on O(1) numbers, so 1e-13 absolute leaves a
# factor ~500 over double-precision epsilon (2.2e-16) for accumulated rounding.
TOL = 1e-13

floats = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
vec3 = arrays(np.float64, 3, elements=floats)
vec9_small = arrays(np.float64, 9, elements=st.floats(-0.4, 0.4, allow_nan=False))


class GroupCase:
    """Adapter: matrix representation of algebra elements and group elements for each group."""

    def __init__(self, name, G, alg, to_mat, grp_mat, sample_alg):
        self.name, self.G, self.alg, self.to_mat, self.grp_mat, self.sample_alg = (
            name,
            G,
            alg,
            to_mat,
            grp_mat,
            sample_alg,
        )


def _rn_mat(x):
    # R^n as the unipotent matrices [[I, x], [0, 1]]: exp and bracket are checked in that picture
    x = np.asarray(x)
    n = x.shape[-1]
    M = np.zeros(x.shape[:-1] + (n + 1, n + 1))
    M[..., :n, n] = x
    return M


def _rn_grp(g):
    g = np.asarray(g)
    n = g.shape[-1]
    M = np.broadcast_to(np.eye(n + 1), g.shape[:-1] + (n + 1, n + 1)).copy()
    M[..., :n, n] = g
    return M


R4 = Rn(4)
P = Product(SO3, SO3, Rn(2))


def _prod_mat(x):
    a, b, c = P.split(x)
    return scipy.linalg.block_diag(SO3.hat(a), SO3.hat(b), _rn_mat(c))


def _prod_grp(g):
    return scipy.linalg.block_diag(g[0], g[1], _rn_grp(g[2]))


CASES = [
    GroupCase("SO3", SO3, 3, SO3.hat, lambda g: g, lambda rng: rng.uniform(-2, 2, 3)),
    GroupCase("GL3", GL3, 9, GL3.hat, lambda g: g, lambda rng: rng.uniform(-0.4, 0.4, 9)),
    GroupCase("Rn", R4, 4, _rn_mat, _rn_grp, lambda rng: rng.uniform(-2, 2, 4)),
    GroupCase("Product", P, 8, _prod_mat, _prod_grp, lambda rng: rng.uniform(-1.5, 1.5, 8)),
]


@pytest.fixture(params=CASES, ids=lambda c: c.name)
def case(request):
    return request.param


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
@pytest.mark.parametrize("c", CASES, ids=lambda c: c.name)
def test_group_properties(c, seed):
    rng = np.random.default_rng(seed)
    G = c.G
    x, y = c.sample_alg(rng), c.sample_alg(rng)
    g, h = G.exp(x), G.exp(y)
    # exp == expm ∘ hat (the matrix picture)
    assert np.allclose(c.grp_mat(g), scipy.linalg.expm(c.to_mat(x)), atol=1e-12)
    # bracket == vee([hat x, hat y])
    X, Y = c.to_mat(x), c.to_mat(y)
    assert np.allclose(c.to_mat(G.bracket(x, y)), X @ Y - Y @ X, atol=TOL)
    # axioms: identity, inverse, associativity
    e = G.identity()
    assert np.allclose(c.grp_mat(G.compose(g, e)), c.grp_mat(g), atol=TOL)
    assert np.allclose(c.grp_mat(G.compose(g, G.inverse(g))), c.grp_mat(e), atol=1e-12)
    k = G.exp(c.sample_alg(rng))
    lhs = c.grp_mat(G.compose(G.compose(g, h), k))
    rhs = c.grp_mat(G.compose(g, G.compose(h, k)))
    assert np.allclose(lhs, rhs, atol=1e-12)
    # log ∘ exp = id on the principal domain (|x| < π for SO(3): samples stay within 2√3 < π? no —
    # so compare exp(log(g)) = g, which holds everywhere, and log(exp(x)) = x for small x)
    assert np.allclose(c.grp_mat(G.exp(G.log(g))), c.grp_mat(g), atol=1e-11)
    xs = 0.3 * x / max(1.0, np.linalg.norm(x))
    assert np.allclose(G.log(G.exp(xs)), xs, atol=1e-12)
    # Ad identity: hat(Ad_g x) = g hat(x) g⁻¹
    gm = c.grp_mat(g)
    assert np.allclose(c.to_mat(G.Ad(g, y)), gm @ c.to_mat(y) @ np.linalg.inv(gm), atol=1e-11)
    # dexpinv ∘ dexp = id
    assert np.allclose(G.dexpinv(x, G.dexp(x, y)), y, atol=1e-11)
    # dexp by perturbation: d/dε exp(x + ε y)|₀ = hat(dexp_x y) exp(x)   (central difference,
    # error O(ε²) ~ 1e-10 · |third derivative| plus round-off 1e-16/ε ~ 1e-11)
    eps = 1e-5
    d = (c.grp_mat(G.exp(x + eps * y)) - c.grp_mat(G.exp(x - eps * y))) / (2 * eps)
    assert np.allclose(d, c.to_mat(G.dexp(x, y)) @ c.grp_mat(G.exp(x)), atol=1e-8)


# -- SO(3): the paper's convention ----------------------------------------------------------


def test_so3_hat_is_paper_convention():
    # (e_i)_jk = eps_ijk  ⇒  hat(w) = [[0, w3, -w2], [-w3, 0, w1], [w2, -w1, 0]]   (seed §2.2)
    W = SO3.hat([1.0, 2.0, 3.0])
    assert np.array_equal(W, [[0, 3, -2], [-3, 0, 1], [2, -1, 0]])
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1
        for j in range(3):
            for k in range(3):
                assert SO3.hat(e)[j, k] == SO3.EPS[i, j, k]
    # hat(w) x = x × w = −(w × x): the transpose of the robotics map
    w, x = np.array([0.3, -1.2, 2.0]), np.array([1.0, 0.5, -0.7])
    assert np.allclose(SO3.hat(w) @ x, np.cross(x, w), atol=TOL)


def test_so3_exp_e3_matches_seed():
    th = 0.7
    expected = [[np.cos(th), np.sin(th), 0], [-np.sin(th), np.cos(th), 0], [0, 0, 1]]  # seed §2.2
    assert np.allclose(SO3.exp([0, 0, th]), expected, atol=TOL)


def test_so3_is_transpose_of_scipy_rotation():
    from scipy.spatial.transform import Rotation

    w = np.array([0.4, -0.9, 1.3])
    assert np.allclose(SO3.exp(w), Rotation.from_rotvec(w).as_matrix().T, atol=TOL)


def test_so3_bracket_sign():
    # [e_i, e_j] = −eps_ijk e_k  (seed §4.3)
    e = np.eye(3)
    assert np.allclose(SO3.bracket(e[0], e[1]), -e[2])
    assert np.allclose(SO3.hat(SO3.bracket(e[0], e[1])), SO3.hat(e[0]) @ SO3.hat(e[1]) - SO3.hat(e[1]) @ SO3.hat(e[0]))


@pytest.mark.parametrize("scale", [1e-7, 1e-12, 1e-3, 0.5, 3.0])
def test_so3_near_identity_round_off(scale):
    # Closed forms switch to Taylor series near θ = 0; compare with expm/logm (which are accurate
    # there) to a few ulps, relative to the size of w.
    rng = np.random.default_rng(1)
    for _ in range(20):
        w = rng.standard_normal(3)
        w = scale * w / np.linalg.norm(w)
        R = SO3.exp(w)
        # expm itself carries ~1e-15 error at θ = O(1); near the identity both are exact to an ulp
        assert np.allclose(R, scipy.linalg.expm(SO3.hat(w)), atol=4e-16 if scale < 1 else 3e-15, rtol=0)
        # the entries of R are O(1), so log can recover w only to an absolute ~ulp(1) = 2.2e-16
        assert np.allclose(SO3.log(R), w, rtol=1e-12, atol=3e-16)
        v = rng.standard_normal(3)
        # dexpinv against the Bernoulli series (exact to round-off for |w| << 1)
        ser = SO3.dexpinv(w, v, order=12)
        if scale < 1:
            assert np.allclose(SO3.dexpinv(w, v), ser, atol=1e-15 + 1e-12 * scale**2)


def test_so3_log_near_pi():
    rng = np.random.default_rng(2)
    for d in [1e-2, 1e-6, 1e-10, 0.0]:
        for _ in range(10):
            n = rng.standard_normal(3)
            n /= np.linalg.norm(n)
            w = (np.pi - d) * n
            R = SO3.exp(w)
            L = SO3.log(R)
            # exp(log R) = R to round-off; for d > 0 the branch is unique so log(R) = w,
            # to the conditioning of the axis near π (~ε/sin θ ≈ 1e-16/d)
            assert np.allclose(SO3.exp(L), R, atol=1e-14)
            if d >= 1e-6:
                assert np.allclose(L, w, atol=1e-15 / d + 1e-13)
            assert np.linalg.norm(L) <= np.pi + 1e-12


def test_so3_batches():
    assert SO3.exp(np.zeros((4, 2, 3))).shape == (4, 2, 3, 3)
    w = np.random.default_rng(3).standard_normal((5, 3))
    R = SO3.exp(w)
    assert np.allclose(R, np.stack([SO3.exp(x) for x in w]))
    assert SO3.log(R).shape == (5, 3)
    assert SO3.dexpinv(w, w[::-1]).shape == (5, 3)
    assert np.allclose(SO3.Ad(R, w), np.einsum("nij,nj->ni", R, w))


def test_so3_dexpinv_truncation_order():
    # The Bernoulli series truncated after q terms differs from the closed form by O(|u|^q)
    rng = np.random.default_rng(4)
    u0, v = rng.standard_normal(3), rng.standard_normal(3)
    for q in (1, 2, 3, 4, 5):
        errs = [np.linalg.norm(SO3.dexpinv(s * u0, v, order=q) - SO3.dexpinv(s * u0, v)) for s in (1e-1, 5e-2)]
        slope = np.log(errs[0] / errs[1]) / np.log(2)
        # B_3 = B_5 = 0, so even truncation orders gain one power
        expected = q + (1 if q in (3, 5) else 0)
        assert abs(slope - expected) < 0.3, (q, slope)


def test_gl3_log_off_branch():
    with pytest.raises(ValueError, match="negative real axis"):
        GL3.log(np.diag([-1.0, -2.0, 1.0]))


def test_gl3_dexpinv_truncation_parameter():
    x = np.random.default_rng(5).uniform(-0.3, 0.3, 9)
    y = np.random.default_rng(6).uniform(-1, 1, 9)
    # order=1 keeps only y; order=2 adds −½[x, y]
    assert np.allclose(GL3.dexpinv(x, y, order=1), y)
    assert np.allclose(GL3.dexpinv(x, y, order=2), y - 0.5 * GL3.bracket(x, y))


def test_so3_check_rejects():
    with pytest.raises(ValueError, match="not orthogonal"):
        SO3.check(np.eye(3) * 1.01)
    with pytest.raises(ValueError, match="det"):
        SO3.check(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="NaN"):
        SO3.check(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="shape"):
        SO3.hat([1.0, 2.0])


def test_public_names():
    assert lg.SO3 is SO3 and lg.GL3 is GL3


@pytest.mark.parametrize("c", CASES, ids=lambda c: c.name)
def test_ad_matrix_is_bracket(c):
    rng = np.random.default_rng(11)
    x, y = c.sample_alg(rng), c.sample_alg(rng)
    assert np.allclose(np.asarray(c.G.ad(x)) @ y, c.G.bracket(x, y), atol=TOL)


def test_product_act_and_hat():
    rng = np.random.default_rng(12)
    x = rng.uniform(-1, 1, P.dim)
    g = P.exp(x)
    pts = (rng.standard_normal(3), rng.standard_normal(3), rng.standard_normal(2))  # SO(3) acts on R³
    moved = P.act(g, pts)
    assert np.allclose(moved[0], g[0] @ pts[0]) and np.allclose(moved[1], g[1] @ pts[1])
    assert np.allclose(moved[2], g[2] + pts[2])
    assert np.allclose(P.vee(P.hat(x)), x)


def test_dexpinv_singularities_raise():
    # dexp_u is singular at |u| = 2π on so(3); the gl(3) Bernoulli series diverges past radius 2π
    with pytest.raises(ValueError, match="2π"):
        SO3.dexpinv([2 * np.pi, 0.0, 0.0], [1.0, 0.0, 0.0])
    X = SO3.hat([0.0, 0.0, 4.0]).ravel()  # eigenvalues ±4i: ad has radius 8 > 2π
    with pytest.raises(ValueError, match="diverges"):
        GL3.dexpinv(X, np.ones(9))


def test_gl3_series_converge_for_larger_arguments():
    # ‖x‖ ≈ 2 (ad radius < 2π): dexpinv ∘ dexp = id to round-off once the series sum to convergence
    rng = np.random.default_rng(13)
    x = rng.uniform(-0.8, 0.8, 9)
    y = rng.uniform(-1, 1, 9)
    assert np.allclose(GL3.dexpinv(x, GL3.dexp(x, y)), y, atol=1e-12)
