"""Order conditions, computed from the coefficients alone (the coefficient tier of the tests).

* Runge–Kutta tableaux: for every rooted tree t with |t| ≤ p the elementary weight must match,
  ``Σ_i b_i Φ_i(t) = 1/γ(t)`` (Butcher 2008, Ch. 3, key ``Butcher2008``; Hairer–Nørsett–
  Wanner, Sect. II.2).  Trees are generated, not tabulated, so any order can be checked.
* Compositions and splittings: the product of exponentials is expanded in the free associative
  algebra on non-commuting letters, truncated at a degree, and compared word by word with the
  exact flow (Hairer–Lubich–Wanner, Ch. III, key ``HairerLubichWanner2006``).  With
  free letters the conditions are the general ones (no accidental cancellation):

  - a composition ``Φ_{γ_s h} ∘ … ∘ Φ_{γ_1 h}`` of a *symmetric* method is modelled by
    ``Φ_h = exp(h X1 + h³ X3 + h⁵ X5 + …)`` (a symmetric method has an odd expansion) and must
    reproduce ``exp(h X1)``; this contains Σγ = 1, Σγ³ = 0, Σγ⁵ = 0, … and the nested conditions;
  - a splitting plan ``∏ exp(c_j h X_{part_j})`` must reproduce ``exp(h Σ_k X_k)``, whose word
    coefficients are ``1/|w|!``.

The residual of degree n is the largest coefficient mismatch over the words of degree n; a
method has order p when the residuals of degrees 1..p vanish (to round-off).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from .plans import inverse_plan

# --------------------------------------------------------------------------------------------
# Rooted trees and elementary weights (Runge–Kutta)
# --------------------------------------------------------------------------------------------
# A rooted tree is the sorted tuple of its children's trees; the single node is ().


@cache
def rooted_trees(n: int) -> tuple:
    """All rooted trees with exactly ``n`` nodes (1, 1, 2, 4, 9, 20, 48, 115 for n = 1..8)."""
    if n < 1:
        return ()
    if n == 1:
        return ((),)
    out = set()
    for children in _forests(n - 1, n - 1):
        out.add(tuple(sorted(children)))
    return tuple(sorted(out))


def _forests(n, max_part):
    """Multisets of trees with total order n, as lists (each part of order ≤ max_part)."""
    if n == 0:
        yield []
        return
    for k in range(min(n, max_part), 0, -1):
        for t in rooted_trees(k):
            for rest in _forests(n - k, k):
                # canonical: the parts of order k appear in non-increasing tree order
                if rest and _order(rest[0]) == k and rest[0] > t:
                    continue
                yield [t] + rest


def _order(t) -> int:
    return 1 + sum(_order(c) for c in t)


def tree_order(t) -> int:
    """|t|, the number of nodes."""
    return _order(t)


def tree_density(t) -> int:
    """γ(t) = |t| Π γ(t_k) over the children t_k."""
    return _order(t) * math.prod(tree_density(c) for c in t)


def elementary_weights(A, t) -> np.ndarray:
    """Stage vector Φ(t): Φ(•) = 1, Φ([t_1, …, t_m]) = Π_k (A Φ(t_k)) (elementwise)."""
    A = np.asarray(A, dtype=float)
    phi = np.ones(A.shape[0])
    for child in t:
        phi = phi * (A @ elementary_weights(A, child))
    return phi


def rk_order_residuals(A, b, max_order: int) -> dict:
    """``{n: max_t |b·Φ(t) − 1/γ(t)| over the trees with n nodes}`` for n = 1..max_order."""
    b = np.asarray(b, dtype=float)
    return {
        n: max(abs(float(b @ elementary_weights(A, t)) - 1.0 / tree_density(t)) for t in rooted_trees(n))
        for n in range(1, max_order + 1)
    }


def rk_order(A, b, tol: float = 1e-12, max_order: int = 8) -> int:
    """The largest p ≤ max_order such that all order conditions up to p hold to ``tol``."""
    res = rk_order_residuals(A, b, max_order)
    p = 0
    for n in range(1, max_order + 1):
        if res[n] > tol:
            break
        p = n
    return p


# --------------------------------------------------------------------------------------------
# Truncated series in the free associative algebra (compositions and splittings)
# --------------------------------------------------------------------------------------------


class FreeSeries:
    """A truncated element of the free associative algebra: {word: coefficient}.

    A word is a tuple of letters; ``weights[letter]`` is its degree (the power of h it carries).
    Terms of degree > ``max_degree`` are dropped on every product.
    """

    def __init__(self, terms, weights, max_degree):
        self.terms = dict(terms)
        self.weights = weights
        self.max_degree = max_degree

    def degree(self, word):
        return sum(self.weights[x] for x in word)

    @classmethod
    def one(cls, weights, max_degree):
        return cls({(): 1.0}, weights, max_degree)

    def __mul__(self, other):
        out = {}
        W, N = self.weights, self.max_degree
        deg_o = [(w, c, sum(W[x] for x in w)) for w, c in other.terms.items()]
        for w1, c1 in self.terms.items():
            d1 = sum(W[x] for x in w1)
            for w2, c2, d2 in deg_o:
                if d1 + d2 <= N:
                    key = w1 + w2
                    out[key] = out.get(key, 0.0) + c1 * c2
        return FreeSeries(out, W, N)

    def times_exp_letter(self, letter, c):
        """``self · exp(c X_letter)`` (a single-letter exponential: Σ cⁿ Xⁿ/n!)."""
        W, N = self.weights, self.max_degree
        dl = W[letter]
        out = {}
        for w, cw in self.terms.items():
            d = sum(W[x] for x in w)
            n, coef = 0, cw
            while d + n * dl <= N:
                key = w + (letter,) * n
                out[key] = out.get(key, 0.0) + coef
                n += 1
                coef = coef * c / n
        return FreeSeries(out, W, N)

    def exp(self):
        """exp of a series without constant term, truncated at ``max_degree``."""
        if self.terms.get((), 0.0) != 0.0:
            raise ValueError("exp needs a series without constant term")
        result = FreeSeries.one(self.weights, self.max_degree)
        power = FreeSeries.one(self.weights, self.max_degree)
        min_deg = min(self.degree(w) for w in self.terms)
        for n in range(1, self.max_degree // min_deg + 1):
            power = power * self
            for w, c in power.terms.items():
                result.terms[w] = result.terms.get(w, 0.0) + c / math.factorial(n)
        return result


def _residuals_by_degree(series, exact, max_degree):
    res = {n: 0.0 for n in range(1, max_degree + 1)}
    for w in set(series.terms) | set(exact):
        d = series.degree(w)
        if d == 0:
            continue
        r = abs(series.terms.get(w, 0.0) - exact.get(w, 0.0))
        res[d] = max(res[d], r)
    return res


def composition_residuals(gammas, max_degree: int) -> dict:
    """Order-condition residuals of the composition ``Φ_{γ_s h} ∘ … ∘ Φ_{γ_1 h}`` of a symmetric
    method, by degree: ``{n: max |coefficient mismatch| over the words of degree n}``.

    The composition has order p iff the residuals of degrees 1..p vanish.  (The order in which
    the stages are applied does not matter for a palindromic γ; for a general γ the first stage
    applied is γ_1.)
    """
    letters = {f"X{2 * j + 1}": 2 * j + 1 for j in range((max_degree + 1) // 2)}
    prod = FreeSeries.one(letters, max_degree)
    for g in gammas:
        Z = FreeSeries({(name,): g**d for name, d in letters.items()}, letters, max_degree)
        # operators compose right to left: the flow applied first is the rightmost factor
        prod = Z.exp() * prod
    exact = {("X1",) * n: 1.0 / math.factorial(n) for n in range(max_degree + 1)}
    return _residuals_by_degree(prod, exact, max_degree)


def plan_residuals(plan, max_degree: int) -> dict:
    """Order-condition residuals of a splitting plan ``((part, c_1), (part, c_2), …)`` (the first
    entry is applied first) against the exact flow of the sum of all parts appearing in it."""
    parts = sorted({p for p, _ in plan})
    letters = {p: 1 for p in parts}
    prod = FreeSeries.one(letters, max_degree)
    # φ_plan = exp(c_n X_n) ⋯ exp(c_1 X_1): multiply on the right in reverse application order
    for part, c in reversed(tuple(plan)):
        prod = prod.times_exp_letter(part, c)
    exact = {}
    for n in range(max_degree + 1):
        for w in _words(tuple(parts), n):
            exact[w] = 1.0 / math.factorial(n)
    return _residuals_by_degree(prod, exact, max_degree)


def _words(alphabet, n):
    if n == 0:
        yield ()
        return
    for w in _words(alphabet, n - 1):
        for x in alphabet:
            yield w + (x,)


def order_from_residuals(res: dict, tol: float = 1e-12) -> int:
    """The largest p with residuals of degrees 1..p all ≤ tol."""
    p = 0
    for n in sorted(res):
        if res[n] > tol:
            break
        p = n
    return p


# --------------------------------------------------------------------------------------------
# Runge–Kutta–Nyström splittings and processed methods
# --------------------------------------------------------------------------------------------
def _nystrom_relation(drift, kick):
    """ad_B³ A = BBBA − 3 BBAB + 3 BABB − ABBB (A = drift, B = kick) as {word: coefficient}.

    For H = T(p) + V(q) with T quadratic in p (the Cartesian form: T = (m/2) tr ξ̇ξ̇ᵗ) the Poisson
    bracket {V, {V, {V, T}}} vanishes ({V, T} is linear in p, {V, {V, T}} a function of q alone),
    so the Lie operators satisfy [B, [B, [B, A]]] = 0 (McLachlan & Quispel, Acta Numerica 11
    (2002) 341, Sect. 3.2; Blanes & Moan, JCAM 142 (2002) 313): the order conditions of a
    Runge–Kutta–Nyström splitting are those of the free algebra modulo the ideal this generates."""
    A, B = drift, kick
    return {(B, B, B, A): 1.0, (B, B, A, B): -3.0, (B, A, B, B): 3.0, (A, B, B, B): -1.0}


def _ideal_basis(n, alphabet, relation):
    """Columns spanning the degree-n part of the two-sided ideal generated by ``relation`` (a
    homogeneous element of degree 4, {word: coefficient}), on the word index of ``alphabet``ⁿ."""
    words = list(_words(alphabet, n))
    index = {w: i for i, w in enumerate(words)}
    d = len(next(iter(relation)))
    cols = []
    for k in range(n - d + 1):
        for u in _words(alphabet, k):
            for v in _words(alphabet, n - d - k):
                col = np.zeros(len(words))
                for w, c in relation.items():
                    col[index[u + w + v]] += c
                cols.append(col)
    return words, (np.array(cols).T if cols else np.zeros((len(words), 0)))


def plan_residuals_nystrom(plan, max_degree: int, drift="drift", kick="kick") -> dict:
    """Order-condition residuals of a two-part plan over (``drift``, ``kick``) for the
    Runge–Kutta–Nyström class (T quadratic in the momenta, V of the positions alone): the
    degree-n mismatch of :func:`plan_residuals` taken modulo the ideal generated by
    [B, [B, [B, A]]] (:func:`_nystrom_relation`), i.e. the distance (max norm of the least-squares
    remainder) of the mismatch vector from the ideal.  An RKN-optimised method (Blanes & Moan
    2002's SRKN) has order p here and only order 2 in :func:`plan_residuals`."""
    parts = sorted({p for p, _ in plan})
    if sorted(parts) != sorted((drift, kick)):
        raise ValueError(f"plan_residuals_nystrom: the plan must use exactly the parts {drift!r} and {kick!r}; "
                         f"got {parts}")
    letters = {p: 1 for p in parts}
    prod = FreeSeries.one(letters, max_degree)
    for part, c in reversed(tuple(plan)):
        prod = prod.times_exp_letter(part, c)
    alphabet = tuple(parts)
    rel = _nystrom_relation(drift, kick)
    res = {}
    for n in range(1, max_degree + 1):
        words, M = _ideal_basis(n, alphabet, rel)
        diff = np.array([prod.terms.get(w, 0.0) - 1.0 / math.factorial(n) for w in words])
        if M.shape[1]:
            coef, *_ = np.linalg.lstsq(M, diff, rcond=None)
            diff = diff - M @ coef
        res[n] = float(np.max(np.abs(diff)))
    return res


def processed_plan(kernel, processor):
    """The plan of one step of a processed method seen from outside, π ∘ K ∘ π⁻¹ (π⁻¹ applied
    first): ``processor`` is the plan of π (the first entry applied first), π⁻¹ its reverse with
    every fraction negated (exact flows: φ_{−c} ∘ φ_c = id).  Its order conditions are the
    processed method's (Blanes, Casas & Ros, SIAM J. Sci. Comput. 21 (1999) 711): the kernel K
    needs only its *effective* order, n steps being π K^n π⁻¹."""
    return inverse_plan(processor) + tuple(kernel) + tuple(processor)
