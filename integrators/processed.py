"""Processed splitting methods ψ_h = π ∘ K_h ∘ π⁻¹: derivation of the coefficients and the run-time.

n steps of a processed method are π ∘ K^n ∘ π⁻¹: the processor's inverse π⁻¹ once at the start, the
kernel K every step, π once per *output* state (Blanes, Casas & Ros 1999, key ``BlanesCasasRos1999``).
The order conditions are those of π K π⁻¹ (``order_conditions.processed_plan``), but K alone need only
satisfy its *effective*-order conditions: with log K = hY + Σ_k h^k w_k (Y the sum of the parts) and
π = exp(Σ_k h^k p_k), log(π K π⁻¹) = e^{ad_p}(log K), so an error term w_n that is a commutator
[Y, q] with some q of degree n − 1 is removed by the processor (p_{n−1} = q): it contributes a
bounded error, not a secular one.  The *effective error* at degree n is what is left when the
processor has removed all it can (:func:`effective_residuals`).

Two kernel families are derived here (the coefficients were derived in this repository with the
functions below; no published digits were available, see docs/structure.md):

* **chart (three or more exact parts)**: a Strang-composition kernel gains nothing from processing
  below order 5 (its h³ term is not a commutator with Y).  Blanes, Casas & Escorihuela-Tomàs (2024,
  key ``BlanesCasasEscorihuela2024``) compose instead the first-order Lie–Trotter map
  χ_h = φ^[m]_h ∘ … ∘ φ^[1]_h and its adjoint χ*_h = φ^[1]_h ∘ … ∘ φ^[m]_h: with
  log χ_h = hY + h² E2 + h³ E3 + …, a symmetric composition
  K = χ_{c_s h} ∘ χ*_{c_{s−1} h} ∘ … ∘ χ_{c_2 h} ∘ χ*_{c_1 h} (c_{s+1−i} = c_i) has effective
  order 4 iff Σc = 1 and Σc³ = 0 — the [Y, E2] term of its h³ error is processed away — where
  order 4 needs a third condition (that term's coefficient zero).  s = 6 leaves one free coefficient,
  whose best value (effective error 7.3e-2 at degree 5) lies on the edge of the real solutions;
  ``LIE_TROTTER_P4`` takes s = 8 (16 sub-flows per step on three parts, as four Strang steps), its
  two free coefficients minimising the degree-5 effective error (5.8e-3, against 0.52 for Yoshida4).
* **Cartesian form (drift/kick, Runge–Kutta–Nyström class, [B, [B, [B, A]]] = 0)**: symmetric
  velocity-first kernels (Blanes, Casas & Ros 1999's setting).  Effective order 4 needs one
  condition beyond consistency (order 4: two), effective order 6 three (order 6 for RKN: six), so
  4 force evaluations give effective order 4 with two coefficients free (``PROCESSED_RKN4``) and 5
  give effective order 6 with one free (``PROCESSED_RKN6``), against 6 and 11 for BlanesMoanRKN4/6.

The processors are of the kernels' form (Lie–Trotter stages; alternating kicks and drifts), fitted
to the best processor's log through degree q − 1 (:func:`fit_processor`); their cost is paid per
output, not per step.  None of these is registered as a method: measured against the registered
splittings they won no target (``python -m validation.benchmarks.processed``; docs/structure.md,
"Not added").

Both are verified against the ordinary conditions of π K π⁻¹ with free letters
(``order_conditions.plan_residuals`` on three letters, ``plan_residuals_nystrom`` for the RKN class)
in tests/integrators/test_processed.py.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from .order_conditions import _ideal_basis, _nystrom_relation, processed_plan
from .plans import alternating, inverse_plan, merge_plan

# --------------------------------------------------------------------------------------------
# Graded truncated series in the free associative algebra, one array per degree
# --------------------------------------------------------------------------------------------
# The engine of the derivation (the searches evaluate it thousands of times): word index in base
# n_letters, one array per degree.  The derived coefficients are then checked by a different
# algorithm, order_conditions.FreeSeries (a dict of words, letters of any degree), which checks every
# registered method's coefficients: an independent answer, not a second copy kept as a reference
# (tests/integrators/test_processed.py).


class _Series:
    """Σ_n a[n] (a[n]: coefficients of the words of degree n, index Σ x_i L^{n−i}), truncated at N."""

    def __init__(self, n_letters, N, a=None):
        self.L, self.N = n_letters, N
        self.a = a if a is not None else [np.ones(1)] + [np.zeros(n_letters**n) for n in range(1, N + 1)]

    def times_exp(self, letter, c):
        """self · exp(c X_letter)."""
        L, N = self.L, self.N
        idx = [0] * (N + 1)
        for k in range(1, N + 1):
            idx[k] = idx[k - 1] * L + letter
        new = [x.copy() for x in self.a]
        for n in range(1, N + 1):
            f = 1.0
            for k in range(1, n + 1):
                f = f * c / k
                new[n].reshape(L ** (n - k), L**k)[:, idx[k]] += self.a[n - k] * f
        return _Series(L, N, new)

    def __mul__(self, o):
        new = [np.zeros(self.L**n) for n in range(self.N + 1)]
        for n in range(self.N + 1):
            for k in range(n + 1):
                new[n] += np.outer(self.a[k], o.a[n - k]).ravel()
        return _Series(self.L, self.N, new)

    def log(self):
        """log of a series with constant term 1 (Σ (−1)^{k+1} x^k / k, x = self − 1): {degree: vector}."""
        x = _Series(self.L, self.N, [np.zeros(1)] + [v.copy() for v in self.a[1:]])
        out = [np.zeros(self.L**n) for n in range(self.N + 1)]
        p = x
        for k in range(1, self.N + 1):
            for n in range(self.N + 1):
                out[n] = out[n] + p.a[n] * ((-1) ** (k + 1) / k)
            p = p * x
        return {n: out[n] for n in range(1, self.N + 1)}


def _plan_series(plan, letters, N):
    ix = {p: i for i, p in enumerate(letters)}
    s = _Series(len(letters), N)
    for part, c in reversed(tuple(plan)):  # the first entry applied is the rightmost factor
        s = s.times_exp(ix[part], c)
    return s


def _bracket(u, v):
    return np.outer(u, v).ravel() - np.outer(v, u).ravel()


def _lie_basis(n_letters, n):
    """Orthonormal basis (word coordinates) of the degree-n part of the free Lie algebra."""
    vecs = []
    e = np.eye(n_letters)
    for w in itertools.product(range(n_letters), repeat=n):
        v = e[w[-1]]
        for x in reversed(w[:-1]):
            v = _bracket(e[x], v)
        vecs.append(v)
    U, s, _ = np.linalg.svd(np.array(vecs).T, full_matrices=False)
    return U[:, : int((s > 1e-9).sum())]


def _nystrom_complements(letters, N, drift, kick):
    """P[n]: rows spanning the orthogonal complement of the degree-n part of the ideal of
    [B, [B, [B, A]]] (``order_conditions._nystrom_relation``): P[n] v is v modulo the RKN ideal."""
    rel = _nystrom_relation(drift, kick)
    P = {}
    for n in range(1, N + 1):
        _, M = _ideal_basis(n, tuple(letters), rel)
        if M.shape[1]:
            U, s, _ = np.linalg.svd(M, full_matrices=True)
            P[n] = U[:, int((s > 1e-10).sum()):].T
        else:
            P[n] = np.eye(len(letters) ** n)
    return P


def _conjugate(p, Z, N):
    """Degree ≤ N part of e^{ad_p} Z for graded Lie elements p, Z ({degree: vector})."""
    out, T = dict(Z), dict(Z)
    for j in range(1, N):
        nxt = {}
        for a, x in p.items():
            for b, y in T.items():
                if a + b <= N:
                    nxt[a + b] = nxt.get(a + b, 0) + _bracket(x, y) / j
        if not nxt:
            break
        T = nxt
        for k, v in T.items():
            out[k] = out.get(k, 0) + v
    return out


_CACHE = {}


def _setup(letters, N, nystrom):
    key = (tuple(letters), N, nystrom)
    if key not in _CACHE:
        L = len(letters)
        proj = _nystrom_complements(letters, N, letters[0], letters[1]) if nystrom else None
        Y = np.ones(L)
        ad = {}
        for n in range(2, N + 1):
            B = _lie_basis(L, n - 1)
            M = np.array([_bracket(B[:, i], Y) for i in range(B.shape[1])]).T
            if proj is not None:
                M = proj[n] @ M
            ad[n] = (B, M, np.linalg.pinv(M, rcond=1e-10))
        _CACHE[key] = (proj, ad)
    return _CACHE[key]


def effective_residuals(kernel_plan, max_degree, letters=None, nystrom=False):
    """The effective-order residuals of a kernel: ``(res, p)`` with ``res[n]`` the 2-norm of the
    degree-n error of π K π⁻¹ left after the best processor π = exp(Σ h^k p_k) (least squares,
    degree by degree: p_{n−1} removes the component of the degree-n error in [L_{n−1}, Y]), and ``p``
    that processor's log ({degree: word vector}, degrees 1..max_degree − 2; degree max_degree − 1
    is the one that would minimise ``res[max_degree]``, returned too).

    The kernel has effective order q iff res[1..q] vanish; res[q + 1] is its *effective error*,
    the secular part of the error (what no processor removes).  ``nystrom=True``: the Runge–Kutta–
    Nyström class on two letters (letters = (drift, kick)), residuals taken modulo the ideal of
    [B, [B, [B, A]]].
    """
    letters = tuple(letters or sorted({p for p, _ in kernel_plan}))
    proj, ad = _setup(letters, max_degree, nystrom)
    P = (lambda n, v: v) if proj is None else (lambda n, v: proj[n] @ v)
    Z = _plan_series(kernel_plan, letters, max_degree).log()
    Y = np.ones(len(letters))
    res = {1: float(np.linalg.norm(P(1, Z[1] - Y)))}
    p = {}
    for n in range(2, max_degree + 1):
        r = P(n, _conjugate(p, Z, n).get(n, np.zeros(len(letters) ** n)))
        B, M, Mp = ad[n]
        c = -Mp @ r
        res[n] = float(np.linalg.norm(r + M @ c))
        p[n - 1] = B @ c
    return res, p


def processed_word_residuals(kernel_plan, processor_plan, max_degree, letters=None, nystrom=False):
    """2-norms by degree of the word mismatch of π K π⁻¹ against exp(hY) (modulo the RKN ideal when
    ``nystrom``): the processed method's ordinary residuals, in the norm of the effective error."""
    plan = processed_plan(kernel_plan, processor_plan)
    letters = tuple(letters or sorted({p for p, _ in plan}))
    proj, _ = _setup(letters, max_degree, nystrom)
    s = _plan_series(plan, letters, max_degree)
    out = {}
    for n in range(1, max_degree + 1):
        d = s.a[n] - 1.0 / math.factorial(n)
        out[n] = float(np.linalg.norm(d if proj is None else proj[n] @ d))
    return out


# --------------------------------------------------------------------------------------------
# Kernel and processor plans
# --------------------------------------------------------------------------------------------


def lie_trotter_plan(parts, coeffs):
    """The plan of χ_{c_s h} ∘ χ*_{c_{s−1} h} ∘ … ∘ χ*_{c_1 h} (χ*_{c_1 h} applied first; the stages
    alternate χ*, χ): χ_h = φ^[m]_h ∘ … ∘ φ^[1]_h runs the parts in order, χ*_h in reverse order;
    adjacent flows of the same part are merged."""
    parts = tuple(parts)
    plan = []
    for i, c in enumerate(coeffs):
        seq = parts[::-1] if i % 2 == 0 else parts
        plan += [(p, float(c)) for p in seq]
    return merge_plan(plan)


def two_part_plan_of(outer_name, inner_name, outer, inner):
    """``e^{o_1 h O} e^{i_1 h I} e^{o_2 h O} …`` (``outer`` one coefficient longer than ``inner``), merged."""
    return merge_plan(alternating(outer, inner, outer_name, inner_name))


# --------------------------------------------------------------------------------------------
# Derivation: kernel coefficients from their effective-order conditions, processors fitted to them
# --------------------------------------------------------------------------------------------
#: the two free kernel coefficients of LIE_TROTTER_P4 (c_1, c_2), from minimising the degree-5
#: effective error over the family Σc = 1, Σc³ = 0 of symmetric 8-stage kernels
#: (:func:`derive_lie_trotter_p4` with ``search=True``: SLSQP from 16 random starts, 5.8125e-3)
_LT_P4_FREE = (0.2588138879127494, 0.37161885170637055)


def derive_lie_trotter_p4(free=_LT_P4_FREE, search=False, starts=16, seed=100):
    """The symmetric 8-stage Lie–Trotter kernel of effective order 4 (c_1..c_4, c_{9−i} = c_i).

    Conditions (three free letters, ``effective_residuals``): Σ_{i≤8} c_i = 1 (consistency) and
    Σ c_i³ = 0 (the E3 term of h³; its [Y, E2] term is a commutator with Y and is processed away);
    the even degrees vanish by symmetry.  Two coefficients are free: ``free`` = (c_1, c_2), and c_3,
    c_4 solve the two conditions (in closed form: a quadratic).  ``search=True`` first minimises the
    degree-5 effective error over (c_1, c_2) (scipy SLSQP from ``starts`` random starts; a few
    minutes).  Returns ``(c, residuals)``: the 8 coefficients (first stage, a χ*, applied first) and
    ``effective_residuals`` by degree (1..5) on three letters.
    """
    from scipy.optimize import minimize

    def e5(x):
        return effective_residuals(lie_trotter_plan(("a", "b", "c"), list(x) + list(x[::-1])), 5)[0][5]

    if search:
        cons = [{"type": "eq", "fun": lambda x: 2 * np.sum(x) - 1}, {"type": "eq", "fun": lambda x: np.sum(x**3)}]
        best = None
        for t in range(starts):
            x0 = np.random.default_rng(seed + t).uniform(-1, 1, 4)
            r = minimize(e5, x0, method="SLSQP", constraints=cons, options={"ftol": 1e-14, "maxiter": 500})
            if r.success and (best is None or r.fun < best.fun):
                best = r
        free = tuple(best.x[:2])
    c1, c2 = (float(v) for v in free)
    # c3 + c4 = s, c3³ + c4³ = q: c3 c4 = (s³ − q)/(3s), the root pair of t² − s t + c3 c4; the
    # branch with c3 < 0 is the optimum's
    s = 0.5 - c1 - c2
    q = -(c1**3 + c2**3)
    prod = (s**3 - q) / (3 * s)
    disc = s * s - 4 * prod
    if disc < 0:
        raise ValueError(f"no real kernel with c_1 = {c1!r}, c_2 = {c2!r} (Σc³ = 0 has no real solution)")
    c3, c4 = (s - math.sqrt(disc)) / 2, (s + math.sqrt(disc)) / 2
    half = [c1, c2, c3, c4]
    c = tuple(half + half[::-1])
    return c, effective_residuals(lie_trotter_plan(("a", "b", "c"), c), 5)[0]


def fit_processor(kernel_plan, start, form, max_degree, letters=None, nystrom=False, weight=1e3, polish_only=True):
    """Processor coefficients for a kernel: π's log must match the best processor's
    (``effective_residuals``' p) through degree ``max_degree − 2`` (what the effective order needs),
    and the processed degree-``max_degree`` error is minimised (weighted least squares, then the
    conditions polished to round-off).  ``form(coeffs)`` -> π's plan.  ``polish_only``: only the
    polishing step from ``start`` (what the tests run: seconds); else the weighted fit first.
    Returns (coefficients, processed residual norms by degree)."""
    from scipy.optimize import least_squares

    letters = tuple(letters or sorted({p for p, _ in kernel_plan}))
    _, p = effective_residuals(kernel_plan, max_degree, letters, nystrom)
    proj, _ = _setup(letters, max_degree, nystrom)
    Pj = (lambda n, v: v) if proj is None else (lambda n, v: proj[n] @ v)
    low = max_degree - 2

    def conditions(c):
        lg = _plan_series(form(c), letters, low).log()
        return np.concatenate([Pj(n, lg[n] - p.get(n, 0 * lg[n])) for n in range(1, low + 1)])

    def weighted(c):
        d = processed_word_residual_vector(kernel_plan, form(c), max_degree, letters, nystrom)
        return np.concatenate([weight * conditions(c), d])

    x = np.asarray(start, dtype=float)
    if not polish_only:
        x = least_squares(weighted, x, xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=3000).x
    x = least_squares(conditions, x, xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400).x
    return tuple(float(v) for v in x), processed_word_residuals(kernel_plan, form(x), max_degree, letters, nystrom)


def processed_word_residual_vector(kernel_plan, processor_plan, n, letters, nystrom=False):
    """The degree-n word mismatch vector of π K π⁻¹ (modulo the RKN ideal when ``nystrom``)."""
    proj, _ = _setup(tuple(letters), n, nystrom)
    s = _plan_series(processed_plan(kernel_plan, processor_plan), tuple(letters), n)
    d = s.a[n] - 1.0 / math.factorial(n)
    return d if proj is None else proj[n] @ d


def rkn_kernel_coefficients(s, free):
    """(kicks, drifts) of a symmetric velocity-first (BAB) kernel with s force evaluations (s + 1
    kicks, the last merging with the next step's first; s drifts), from its free coefficients:
    the first ⌈(s+1)/2⌉ − 1 kicks then the first ⌈s/2⌉ − 1 drifts; the middle ones close the sums
    (Σ kicks = Σ drifts = 1)."""
    free = [float(v) for v in free]
    nk, nd = (s + 2) // 2 - 1, (s + 1) // 2 - 1
    if len(free) != nk + nd:
        raise ValueError(f"a BAB kernel with {s} evaluations has {nk + nd} free coefficients; got {len(free)}")

    def close(half, odd):
        return half + [1 - 2 * sum(half)] + half[::-1] if odd else half + [0.5 - sum(half)] * 2 + half[::-1]

    return tuple(close(free[:nk], (s + 1) % 2 == 1)), tuple(close(free[nk:], s % 2 == 1))


#: free coefficients (``rkn_kernel_coefficients``) of the processed RKN kernels: from random starts,
#: the effective-order conditions solved and the degree-(q+1) effective error minimised (penalised
#: least squares, then the conditions polished: :func:`derive_rkn`)
_RKN_FREE = {
    (4, 4): (0.2556799559334749, -0.4628833031652383, 0.5231249768798069),
    (5, 6): (0.0806913596677617, -0.051241716365443675, -0.36164967558511607, 0.6369022890943121),
}


def derive_rkn(s, order, free=None, search=False, starts=12, seed=0, weight=1e4):
    """A symmetric BAB Runge–Kutta–Nyström kernel with ``s`` force evaluations and effective order
    ``order`` (4 or 6) on the Cartesian form (drift, kick; [B, [B, [B, A]]] = 0).

    Conditions (``effective_residuals(..., nystrom=True)``): Σ kicks = Σ drifts = 1, one at degree 3
    (the RKN h³ error has two components, one of them [Y, [A, B]]), and for order 6 two more at
    degree 5; the even degrees vanish by symmetry.  Free coefficients beyond the conditions minimise
    the effective error at degree order + 1.  From ``free`` (default: the stored optimum) only the
    conditions are polished (least squares, to round-off); ``search=True`` repeats the search
    from ``starts`` random starts (minutes).  Returns (kicks, drifts, effective residuals)."""
    from scipy.optimize import least_squares

    N = order + 1

    def F(x, w):
        kk, dd = rkn_kernel_coefficients(s, x)
        plan = two_part_plan_of("kick", "drift", kk, dd)
        res_vec = _effective_vectors(plan, N)
        c = np.concatenate(res_vec[:order])
        return c if w is None else np.concatenate([w * c, res_vec[order]])

    if search:
        best = None
        k = len(_RKN_FREE.get((s, order), ())) or ((s + 2) // 2 + (s + 1) // 2 - 2)
        for t in range(starts):
            x0 = np.random.default_rng(seed + t).uniform(-0.6, 0.6, k)
            r0 = least_squares(F, x0, args=(None,), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400)
            if np.linalg.norm(r0.fun) > 1e-8:
                continue
            r = least_squares(F, r0.x, args=(weight,), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
            e = effective_residuals(two_part_plan_of("kick", "drift", *rkn_kernel_coefficients(s, r.x)), N,
                                    ("drift", "kick"), True)[0][N]
            if best is None or e < best[0]:
                best = (e, r.x)
        free = best[1]
    x = np.asarray(free if free is not None else _RKN_FREE[(s, order)], dtype=float)
    x = least_squares(F, x, args=(None,), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400).x
    kk, dd = rkn_kernel_coefficients(s, x)
    res = effective_residuals(two_part_plan_of("kick", "drift", kk, dd), N, ("drift", "kick"), True)[0]
    return kk, dd, res


def _effective_vectors(plan, N):
    """Residual vectors by degree of :func:`effective_residuals` (RKN class, letters drift, kick)."""
    letters = ("drift", "kick")
    proj, ad = _setup(letters, N, True)
    Z = _plan_series(plan, letters, N).log()
    Y = np.ones(2)
    out = [proj[1] @ (Z[1] - Y)]
    p = {}
    for n in range(2, N + 1):
        r = proj[n] @ _conjugate(p, Z, n).get(n, np.zeros(2**n))
        B, M, Mp = ad[n]
        c = -Mp @ r
        out.append(r + M @ c)
        p[n - 1] = B @ c
    return out


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ProcessedTable:
    """A processed method: kernel and processor coefficients (first stage applied first).

    ``form = "lie-trotter"``: both are :func:`lie_trotter_plan` compositions (stages χ*, χ, χ*, …)
    over the model's parts, in any number ≥ 3 of parts.  ``form = "rkn"``: both are two-part plans
    on the Cartesian form, ``kernel_outer``/``kernel_inner`` with the outer part ``outer``, the
    processor ``processor`` a plan over alternating (``outer``, other) parts."""

    name: str
    form: str
    kernel: tuple
    processor: tuple
    effective_order: int
    #: the effective error: 2-norm of the degree-(q+1) residual that no processor removes (three free
    #: letters, or the RKN class), from ``effective_residuals``
    effective_error: float
    reference: str
    source: str
    #: cost of a step in Strang-equivalent stages (chart: 4 sub-flows of three parts per unit;
    #: RKN: force evaluations)
    units: int
    kernel_inner: tuple = ()
    outer: str = "kick"
    #: step sizes of the benchmark (validation.benchmarks.processed)
    ladder: tuple = ()

    def kernel_plan(self, parts=None):
        if self.form == "lie-trotter":
            return lie_trotter_plan(parts, self.kernel)
        inner = "drift" if self.outer == "kick" else "kick"
        return two_part_plan_of(self.outer, inner, self.kernel, self.kernel_inner)

    def processor_plan(self, parts=None):
        if self.form == "lie-trotter":
            return lie_trotter_plan(parts, self.processor)
        inner = "drift" if self.outer == "kick" else "kick"
        return merge_plan([((self.outer, inner)[i % 2], float(c)) for i, c in enumerate(self.processor)])


#: Effective order 4, 8 Lie–Trotter stages (χ*, χ, …; c_{9−i} = c_i), from
#: :func:`derive_lie_trotter_p4` (effective residuals ≤ 2e-16 at degrees 1–4, effective error 5.81e-3
#: at degree 5 on three letters, against 0.52 / 7.3e-3 / 1.5e-2 for Yoshida4 / Suzuki4 /
#: McLachlan4 (the processed optimum of each), whose steps cost 3 / 5 / 5 Strang steps to this
#: kernel's 4); processor: 6 Lie–Trotter stages fitted by :func:`fit_processor` (processed degree-5
#: residual 1.00e-2 in the same norm, degrees 1–4 ≤ 1e-15).
LIE_TROTTER_P4 = ProcessedTable(
    "ProcessedLieTrotter4",
    "lie-trotter",
    kernel=(0.2588138879127494, 0.37161885170637055, -0.4824005480925389, 0.35196780847341896,
            0.35196780847341896, -0.4824005480925389, 0.37161885170637055, 0.2588138879127494),
    processor=(0.2413507942040172, 0.006602412933351841, 0.1814884653357587, -0.25885600212309545,
               -0.1385387260194328, -0.03204694433059951),
    effective_order=4,
    effective_error=5.812512221028823e-3,
    reference="BlanesCasasEscorihuela2024",
    source="kernel and processor of Lie–Trotter stages (Blanes, Casas & Escorihuela-Tomàs 2024); "
           "coefficients derived here (integrators.processed.derive_lie_trotter_p4, fit_processor)",
    units=4,
)

#: Cartesian form, effective order 4: BAB kernel with 4 force evaluations (``derive_rkn(4, 4)``:
#: effective residuals ≤ 1.4e-16 at degrees 1–4, RKN effective error 2.33e-4 at degree 5, against
#: BlanesMoanRKN4's 2.8e-5 with 6 evaluations: per unit of error, 4·(2.3e-4)^{1/4} = 0.49 against
#: 6·(2.8e-5)^{1/4} = 0.44); processor of 10 alternating kicks/drifts (``fit_processor``, processed
#: degree-5 residual 2.33e-4: the processor removes all it can)
PROCESSED_RKN4 = ProcessedTable(
    "ProcessedRKN4",
    "rkn",
    kernel=(0.2556799559334749, -0.4628833031652383, 1.4144066944635267, -0.4628833031652383, 0.2556799559334749),
    kernel_inner=(0.5231249768798069, -0.023124976879806858, -0.023124976879806858, 0.5231249768798069),
    processor=(-0.04427184744492173, -0.14884462066380588, -0.1295138591053772, 0.3506753348728024,
               -0.03044729571942085, -0.5154755300751062, -0.18312627970987652, 0.07465573490757903,
               0.3873592819795963, 0.2389890809585306),
    effective_order=4,
    effective_error=2.3251821399897362e-4,
    reference="BlanesCasasRos1999",
    source="processed RKN kernel (Blanes, Casas & Ros 1999's setting); coefficients derived here "
           "(integrators.processed.derive_rkn(4, 4), fit_processor)",
    units=4,
    ladder=(0.8, 0.6, 0.4, 0.2, 0.1),
)

#: Cartesian form, effective order 6: BAB kernel with 5 force evaluations (``derive_rkn(5, 6)``: the
#: fewest for effective order 6 among symmetric BAB kernels — 5 conditions; effective residuals
#: ≤ 4e-16 at degrees 1–6, RKN effective error 7.85e-5 at degree 7, against BlanesMoanRKN6's
#: 1.1e-6 with 11 evaluations: 5·(7.85e-5)^{1/6} = 1.04 against 11·(1.1e-6)^{1/6} = 1.11);
#: processor of 12 alternating kicks/drifts (``fit_processor``: processed degree-7 residual 3.0e-4,
#: the best of the starts tried — 14 entries gave 2.9e-4; what is left above 7.85e-5 is a coboundary,
#: a bounded error)
PROCESSED_RKN6 = ProcessedTable(
    "ProcessedRKN6",
    "rkn",
    kernel=(0.0806913596677617, -0.051241716365443675, 0.47055035669768197, 0.47055035669768197,
            -0.051241716365443675, 0.0806913596677617),
    kernel_inner=(-0.36164967558511607, 0.6369022890943121, 0.4494947729816079, 0.6369022890943121,
                  -0.36164967558511607),
    processor=(-0.08842894157619072, 0.07208942480532984, 0.1645363655134061, -0.44449823959624923,
               -0.04963648576387808, 0.2943640893290282, 0.018384822200659946, 0.24733926237904136,
               -0.1352973020410754, 0.15979228172656706, 0.09044154166707813, -0.3290868186437172),
    effective_order=6,
    effective_error=7.847447856132466e-5,
    reference="BlanesCasasRos1999",
    source="processed RKN kernel (Blanes, Casas & Ros 1999's setting); coefficients derived here "
           "(integrators.processed.derive_rkn(5, 6), fit_processor)",
    units=5,
    ladder=(1.0, 0.8, 0.5, 0.25, 0.125),
)

#: the derived tables, measured by validation.benchmarks.processed; none is registered as a method
#: (none won a target: docs/structure.md, "Not added")
CHART_TABLES = {t.name: t for t in (LIE_TROTTER_P4,)}
RKN_TABLES = {t.name: t for t in (PROCESSED_RKN4, PROCESSED_RKN6)}


def run_processed(kern, kernel_plan, processor_plan, y0, h, n_steps, save_every=1):
    """n steps of π ∘ K ∘ π⁻¹ on the compiled executor: π⁻¹ once on ``y0`` (one step of its plan),
    K for ``n_steps`` steps saving every ``save_every``-th (``compiled.run_splitting``), then π on the
    batch of saved states (one step of π's plan).  Returns the post-processed saved states
    (…, n_save, n_state), as ``CompiledRun.states``."""
    from . import compiled as C

    def walk(plan, y, n, every):
        mi, mf = C.plan_arrays(kern, plan)
        return C.run_splitting(kern, mi, mf, y, h, n, save_every=every)

    y = walk(inverse_plan(processor_plan), y0, 1, 1).last
    states = np.asarray(walk(kernel_plan, y, n_steps, save_every).states)
    flat = states.reshape(-1, states.shape[-1])
    return walk(tuple(processor_plan), np.ascontiguousarray(flat), 1, 1).last.reshape(states.shape)
