"""Splitting and composition methods with exact sub-flows.

A splitting method is a coefficient list compiled into a flat *plan*: a tuple of
``(part_name, fraction_of_h)`` pairs, applied left to right; the executor only walks the plan
(``PlanStepper``), each sub-flow is the model's exact flow ``model.subflows[name](y, τ)``.
Adjacent entries of the same part are merged (φ_a ∘ φ_b = φ_{a+b} for an exact autonomous flow).
Plans are plain data, so a compiled stepper can take the same tuple.

* ``LieTrotter``: φ_{h,p_n} ∘ … ∘ φ_{h,p_1} (order 1).
* ``Strang``: the symmetric palindrome over all parts, e.g. for ("K","V","h1","h2","h3")
  K/2 V/2 h1/2 h2/2 h3 h2/2 h1/2 V/2 K/2 (order 2; Strang 1968).
* Compositions ``S_{γ_s h} ∘ … ∘ S_{γ_1 h}`` of Strang with the coefficient tables below
  (Yoshida, Suzuki, McLachlan, Kahan–Li); the order conditions of a composition of a symmetric
  method are checked by :func:`integrators.order_conditions.composition_residuals`.
* Two-part methods (Blanes–Moan) ``e^{a_1 hA} e^{b_1 hB} e^{a_2 hA} …`` for H = A + B with A and
  B *each* exactly solvable (see :class:`TwoPartSplitting` for how the parts are grouped).

The order of the parts is a parameter (``order=("h1", "h3", "h2")``): Fassò, J. Comput. Phys.
189 (2003) shows the ordering changes the error constant of rigid-body splittings.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ._base import Method, MethodNotApplicable, Stepper
from .cartesian import CARTESIAN_PARTS, CartesianPlanStepper, check_cartesian
from .plans import (  # noqa: F401 (re-export)
    alternating,
    compose_plan,
    merge_plan,
    nested_plan,
    strang_plan,
    trotter_plan,
    two_part_plan,
)
from .references import REFERENCES

# --------------------------------------------------------------------------------------------
# Coefficient tables (stored with their source; tested in tests/integrators/test_integrators_coefficients.py)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CompositionTable:
    """Coefficients γ of a composition of a symmetric base method, first stage applied first."""

    name: str
    gammas: tuple
    order: int
    reference: str
    source: str

    def __post_init__(self):
        object.__setattr__(self, "gammas", tuple(float(g) for g in self.gammas))
        if self.reference not in REFERENCES:
            raise ValueError(f"{self.name}: unknown reference key {self.reference!r}")

    @property
    def stages(self):
        return len(self.gammas)


def _palindrome(half, middle=None):
    half = [float(x) for x in half]
    return tuple(half + ([] if middle is None else [float(middle)]) + half[::-1])


_CBRT2 = 2.0 ** (1.0 / 3.0)
_CBRT4 = 4.0 ** (1.0 / 3.0)

#: Yoshida (1990), the triple jump: γ1 = γ3 = 1/(2 − 2^{1/3}), γ2 = −2^{1/3}/(2 − 2^{1/3})
YOSHIDA4 = CompositionTable(
    "Yoshida4",
    (1 / (2 - _CBRT2), -_CBRT2 / (2 - _CBRT2), 1 / (2 - _CBRT2)),
    4,
    "Yoshida1990",
    "Yoshida, PLA 150 (1990), the triple jump",
)

#: Suzuki (1990), the 5-stage fractal: p = 1/(4 − 4^{1/3}) four times and 1 − 4p in the middle
_P = 1 / (4 - _CBRT4)
SUZUKI4 = CompositionTable(
    "Suzuki4", (_P, _P, 1 - 4 * _P, _P, _P), 4, "Suzuki1990", "Suzuki, PLA 146 (1990), fractal with s = 5"
)

#: McLachlan (1995), the 5-stage symmetric order-4 composition of a symmetric method with the
#: smallest error constant; γ3 = 1 − 2(γ1 + γ2) (also Hairer–Lubich–Wanner, GNI, Sect. V.3)
_M1, _M2 = 0.28, 0.62546642846767004501
MCLACHLAN4 = CompositionTable(
    "McLachlan4",
    _palindrome((_M1, _M2), 1 - 2 * (_M1 + _M2)),
    4,
    "McLachlan1995",
    "McLachlan, SISC 16 (1995) (m = 5, order 4); GNI Sect. V.3",
)

#: Yoshida (1990) Table 1, solution A: w1, w2, w3 and w0 = 1 − 2(w1 + w2 + w3); applied as
#: S(w3) S(w2) S(w1) S(w0) S(w1) S(w2) S(w3) (digits as reproduced in GNI, Sect. V.3)
_W1, _W2, _W3 = -1.17767998417887100694641568, 0.23557321335935813368479318, 0.78451361047755726381949763
YOSHIDA6 = CompositionTable(
    "Yoshida6",
    _palindrome((_W3, _W2, _W1), 1 - 2 * (_W1 + _W2 + _W3)),
    6,
    "Yoshida1990",
    "Yoshida, PLA 150 (1990), Table 1, solution A",
)

#: Kahan & Li (1997), s9odr6a (all 9 published values; the middle one is not recomputed, so the
#: coefficient-sum test checks the published digits)
KAHANLI6 = CompositionTable(
    "KahanLi6",
    _palindrome(
        (
            0.39216144400731413927925056,
            0.33259913678935943859974864,
            -0.70624617255763935980996482,
            0.08221359629355080023149045,
        ),
        0.79854399093482996339895035,
    ),
    6,
    "KahanLi1997",
    "Kahan & Li, Math. Comp. 66 (1997), s9odr6a",
)

#: Kahan & Li (1997), s17odr8a (all 17 published values)
KAHANLI8 = CompositionTable(
    "KahanLi8",
    _palindrome(
        (
            0.13020248308889008087881763,
            0.56116298177510838456196441,
            -0.38947496264484728640807860,
            0.15884190655515560089621075,
            -0.39590389413323757733623154,
            0.18453964097831570709183254,
            0.25837438768632204729397911,
            0.29501172360931029887096624,
        ),
        -0.60550853383003451169892108,
    ),
    8,
    "KahanLi1997",
    "Kahan & Li, Math. Comp. 66 (1997), s17odr8a",
)

COMPOSITIONS = {t.name: t for t in (YOSHIDA4, SUZUKI4, MCLACHLAN4, YOSHIDA6, KAHANLI6, KAHANLI8)}


@dataclass(frozen=True)
class TwoPartTable:
    """Symmetric two-part splitting ``e^{a_1 hA} e^{b_1 hB} e^{a_2 hA} … e^{b_1 hB} e^{a_1 hA}``
    (``a`` has one entry more than ``b``; A acts first)."""

    name: str
    a: tuple
    b: tuple
    order: int
    reference: str
    source: str
    #: True for a Runge–Kutta–Nyström splitting: its order holds only where T is quadratic in the
    #: momenta and V a function of the positions alone ([B, [B, [B, A]]] = 0 with B = the kick:
    #: ``order_conditions.plan_residuals_nystrom``), i.e. on the Cartesian form's drift and kick,
    #: with A = the Cartesian part ``outer``
    nystrom: bool = False
    #: the Cartesian part that plays A (the outer flow, one coefficient more): "drift" (ABA,
    #: position-first) or "kick" (BAB, velocity-first)
    outer: str = "drift"

    def __post_init__(self):
        object.__setattr__(self, "a", tuple(float(x) for x in self.a))
        object.__setattr__(self, "b", tuple(float(x) for x in self.b))
        if len(self.a) != len(self.b) + 1:
            raise ValueError(f"{self.name}: a needs one coefficient more than b")
        if self.outer not in CARTESIAN_PARTS:
            raise ValueError(f"{self.name}: outer must be one of {CARTESIAN_PARTS}, got {self.outer!r}")

    @property
    def cartesian_groups(self):
        """(group_A, group_B) on the Cartesian form: A = ``outer``."""
        inner = "kick" if self.outer == "drift" else "drift"
        return (self.outer,), (inner,)

    @property
    def stages(self):
        """Number of B flows (force evaluations in the drift/kick case); for a velocity-first
        (outer = "kick") table the force evaluations per step, the last kick merging with the next
        step's first."""
        if self.outer == "kick":
            return sum(1 for x in self.a if x != 0.0) - 1
        return sum(1 for x in self.b if x != 0.0)

    def sequence(self):
        return alternating(self.a, self.b)


#: Blanes & Moan (2002), S4 (s = 6, order 4): a4 = 1 − 2(a1 + a2 + a3), b3 = ½ − (b1 + b2)
_BA = (0.0792036964311957, 0.353172906049774, -0.0420650803577195)
_BB = (0.209515106613362, -0.143851773179818)
BLANESMOAN4 = TwoPartTable(
    "BlanesMoan4",
    _palindrome(_BA, 1 - 2 * sum(_BA)),
    _palindrome(_BB + (0.5 - sum(_BB),)),
    4,
    "BlanesMoan2002",
    "Blanes & Moan, JCAM 142 (2002), S4 (6 stages)",
)

#: Blanes & Moan (2002), S6 (s = 10, order 6): a6 = 1 − 2 Σ_{i≤5} a_i, b5 = ½ − Σ_{i≤4} b_i
_BA6 = (0.0502627644003922, 0.413514300428344, 0.0450798897943977, -0.188054853819569, 0.541960678450780)
_BB6 = (0.148816447901042, -0.132385865767784, 0.067307604692185, 0.432666402578175)
BLANESMOAN6 = TwoPartTable(
    "BlanesMoan6",
    _palindrome(_BA6, 1 - 2 * sum(_BA6)),
    _palindrome(_BB6 + (0.5 - sum(_BB6),)),
    6,
    "BlanesMoan2002",
    "Blanes & Moan, JCAM 142 (2002), S6 (10 stages)",
)

#: McLachlan (1995), the two-stage second-order splitting with the smallest leading error:
#: e^{b hA} e^{h/2 B} e^{(1−2b) hA} e^{h/2 B} e^{b hA}, b = 0.1931833275037836 (the same value is
#: Omelyan, Mryglod & Folk's (2002) "minimum-norm" velocity/position Verlet-like algorithm)
_MCL2 = 0.1931833275037836
MCLACHLAN2 = TwoPartTable(
    "McLachlan2",
    (_MCL2, 1 - 2 * _MCL2, _MCL2),
    (0.5, 0.5),
    2,
    "McLachlan1995",
    "McLachlan, SIAM J. Sci. Comput. 16 (1995) 151, two-stage order 2 (b = 0.1931833275037836)",
)

#: Omelyan, Mryglod & Folk (2002) PEFRL, the position-extended Forest–Ruth-like order-4 splitting
#: with 4 B-flows: a = (ξ, χ, 1 − 2(χ + ξ), χ, ξ), b = (½ − λ, λ, λ, ½ − λ)
_OMF_XI, _OMF_LAMBDA, _OMF_CHI = 0.1786178958448091, -0.2123418310626054, -0.06626458266981849
OMELYAN4 = TwoPartTable(
    "Omelyan4",
    (_OMF_XI, _OMF_CHI, 1 - 2 * (_OMF_CHI + _OMF_XI), _OMF_CHI, _OMF_XI),
    (0.5 - _OMF_LAMBDA, _OMF_LAMBDA, _OMF_LAMBDA, 0.5 - _OMF_LAMBDA),
    4,
    "OmelyanMryglodFolk2002",
    "Omelyan, Mryglod & Folk, Comput. Phys. Commun. 146 (2002) 188, eq. (30)-(31) (PEFRL)",
)

#: Blanes & Moan (2002) SRKN_6^b: the optimised Runge–Kutta–Nyström splitting of order 4 with 6
#: force evaluations (7 kicks, the last merging with the next step's first), velocity-first (BAB):
#: kick b1 drift a1 kick b2 … ; b4 = 1 − 2(b1 + b2 + b3), a3 = ½ − (a1 + a2).  Order 4 for every
#: problem (``plan_residuals``) with its fifth-order error optimised for RKN problems
#: (``plan_residuals_nystrom``: 1.5e-5 against BlanesMoan4's 1.9e-4 in the same norm)
_RKN6B_KICK = (0.0829844064174052, 0.396309801498368, -0.0390563049223486)
_RKN6B_DRIFT = (0.245298957184271, 0.604872665711080)
BLANESMOAN_RKN4 = TwoPartTable(
    "BlanesMoanRKN4",
    _palindrome(_RKN6B_KICK, 1 - 2 * sum(_RKN6B_KICK)),
    _palindrome(_RKN6B_DRIFT + (0.5 - sum(_RKN6B_DRIFT),)),
    4,
    "BlanesMoan2002",
    "Blanes & Moan, JCAM 142 (2002), SRKN_6^b (order 4, 6 force evaluations, BAB)",
    nystrom=True,
    outer="kick",
)
#: Blanes & Moan (2002) SRKN_11^b: order 6 for RKN problems (order 4 in general) with 11 force
#: evaluations, BAB: b6 = ½ − Σ_{i≤5} b_i, a6 = 1 − 2 Σ_{i≤5} a_i
_RKN11B_KICK = (0.0414649985182624, 0.198128671918067, -0.0400061921041533, 0.0752539843015807,
                -0.0115113874206879)
_RKN11B_DRIFT = (0.123229775946271, 0.290553797799558, -0.127049212625417, -0.246331761062075,
                 0.357208872795928)
BLANESMOAN_RKN6 = TwoPartTable(
    "BlanesMoanRKN6",
    _palindrome(_RKN11B_KICK + (0.5 - sum(_RKN11B_KICK),)),
    _palindrome(_RKN11B_DRIFT, 1 - 2 * sum(_RKN11B_DRIFT)),
    6,
    "BlanesMoan2002",
    "Blanes & Moan, JCAM 142 (2002), SRKN_11^b (order 6 for RKN problems, 11 force evaluations, BAB)",
    nystrom=True,
    outer="kick",
)
#: Blanes & Moan (2002) SRKN_14^a: order 6 for RKN problems with 14 force evaluations, position-first
#: (ABA): a8 = 1 − 2 Σ_{i≤7} a_i, b7 = ½ − Σ_{i≤6} b_i
_RKN14A_DRIFT = (0.0378593198406116, 0.102635633102435, -0.0258678882665587, 0.314241403071447,
                 -0.130144459517415, 0.106417700369543, -0.00879424312851058)
_RKN14A_KICK = (0.0917191526244617, 0.183983170005006, -0.0565343658328883, 0.00491468877471285,
                0.143761127168358, 0.328567693746804)
BLANESMOAN_RKN6A = TwoPartTable(
    "BlanesMoanRKN6a",
    _palindrome(_RKN14A_DRIFT, 1 - 2 * sum(_RKN14A_DRIFT)),
    _palindrome(_RKN14A_KICK + (0.5 - sum(_RKN14A_KICK),)),
    6,
    "BlanesMoan2002",
    "Blanes & Moan, JCAM 142 (2002), SRKN_14^a (order 6 for RKN problems, 14 force evaluations, ABA)",
    nystrom=True,
    outer="drift",
)
#: the RKN tables measured in docs/structure.md; only those registered in ``solver._registry`` are methods
RKN_TABLES = {t.name: t for t in (BLANESMOAN_RKN4, BLANESMOAN_RKN6, BLANESMOAN_RKN6A)}

TWO_PART = {t.name: t for t in (MCLACHLAN2, BLANESMOAN4, OMELYAN4, BLANESMOAN6)}

class PlanStepper(Stepper):
    """Walks a plan of exact sub-flows: ``y ↦ φ_{c_n h, p_n} ∘ … ∘ φ_{c_1 h, p_1}(y)``."""

    def __init__(self, flows, plan):
        self.plan = tuple(plan)
        self._bound = tuple((flows[p], c) for p, c in self.plan)

    def step(self, y, t, h):
        for flow, c in self._bound:
            y = flow(y, c * h)
        return y


def check_part_order(method_name, model, order):
    """The part order for a model: ``order`` (a permutation of the model's sub-flows) or the
    model's default ``splitting``; ValueError with the reason otherwise."""
    subflows = getattr(model, "subflows", None)
    if not subflows:
        raise MethodNotApplicable(
            f"method {method_name} needs exact sub-flows; model {type(model).__name__} has none "
            "(it defines no `subflows`); use a Lie-group method such as RKMK4 instead"
        )
    if order is None:
        parts = tuple(getattr(model, "splitting", None) or tuple(subflows))
    else:
        if isinstance(order, str):
            raise ValueError(
                f"order must be a sequence of sub-flow names, e.g. {tuple(subflows)}; got the string {order!r}"
            )
        parts = tuple(order)
    unknown = [p for p in parts if p not in subflows]
    if unknown:
        raise ValueError(
            f"order contains {unknown[0]!r}, which is not a sub-flow of {type(model).__name__}; "
            f"its sub-flows are {tuple(subflows)}"
        )
    if sorted(parts) != sorted(subflows):
        raise ValueError(
            f"order must name every sub-flow of {type(model).__name__} exactly once (a permutation of "
            f"{tuple(subflows)}); got {parts} — a splitting that leaves out or repeats a part of H does "
            "not approximate the flow of H"
        )
    return parts


class Splitting(Method):
    """LieTrotter, Strang and compositions of Strang over the model's exact sub-flows."""

    takes_part_order = True

    def __init__(self, name, base, order, reference_key, gammas=(1.0,), kind=None):
        if base not in ("trotter", "strang"):
            raise ValueError(f"base must be 'trotter' or 'strang'; got {base!r}")
        self.name, self.base, self.order, self.reference_key = name, base, order, reference_key
        self.gammas = tuple(float(g) for g in gammas)
        self.stages = len(self.gammas)
        self.kind = kind or ("splitting" if len(self.gammas) == 1 else "composition")

    def plan(self, parts):
        """The flat plan of (part, fraction of h) for the part order ``parts`` (a tuple: built
        once per part order and kept, since every solve() asks for it)."""
        parts = tuple(parts)
        cache = self.__dict__.setdefault("_plans", {})
        plan = cache.get(parts)
        if plan is None:
            base = trotter_plan(parts) if self.base == "trotter" else strang_plan(parts)
            plan = cache[parts] = compose_plan(base, self.gammas)
        return plan

    def make_stepper(self, model, y0, h, order=None):
        parts = check_part_order(self.name, model, order)
        return PlanStepper(model.subflows, self.plan(parts))


class NestedSplitting(Method):
    """A second-order two-part table over a model's sub-flows with the first part of the part order
    as A and the Strang composition of the others as B (``plans.nested_plan``).

    ``NestedMcLachlan2``: McLachlan's (1995) two-stage splitting
    ``e^{b hA} S_B(h/2) e^{(1−2b) hA} S_B(h/2) e^{b hA}``, b = 0.1931833275037836, with A = K (the
    shape drift, the first part of the chart models' default order) and S_B the Strang step over
    (h1, h2, h3, V).  It costs two Strang stages per step; on the harmonic + polytrope ellipsoid
    its energy error at h is about half Strang's at h/2 (equal cost;
    ``python -m validation.benchmarks.error_constants``).  The nesting keeps order 2 (S_B is
    symmetric and of order 2); tables of order > 2 would drop to 2, so only order-2 tables are taken.
    """

    kind = "splitting"
    takes_part_order = True

    def __init__(self, name, table: TwoPartTable):
        if table.order != 2:
            raise ValueError(
                f"{name}: a nested splitting replaces B's flow by a Strang step, which keeps order 2 only; "
                f"table {table.name} has order {table.order}"
            )
        self.name, self.table, self.order, self.reference_key = name, table, 2, table.reference
        self.stages = table.stages

    def plan(self, parts):
        parts = tuple(parts)
        cache = self.__dict__.setdefault("_plans", {})
        plan = cache.get(parts)
        if plan is None:
            plan = cache[parts] = nested_plan(self.table, parts[0], parts[1:])
        return plan

    def make_stepper(self, model, y0, h, order=None):
        parts = check_part_order(self.name, model, order)
        if len(parts) < 2:
            raise ValueError(f"method {self.name} needs at least two sub-flows; {type(model).__name__} has {parts}")
        return PlanStepper(model.subflows, self.plan(parts))


def _max_rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(a)))))


def commuting(model, p, q, y0, h, tol=1e-11):
    """Do the exact sub-flows p and q commute at y0 (checked numerically at τ = h and τ = 0.37 h)?

    Used to decide whether a group of parts has an exact flow (the composition of commuting
    exact flows is the exact flow of their sum).  ``tol``: the two orders of a pair of exact
    flows agree to round-off (≈1e-15) when the flows commute, and differ at O(τ²{p, q}) ≫ 1e-11
    otherwise for any τ the splitting is used with.
    """
    fp, fq = model.subflows[p], model.subflows[q]
    for tau in (h, 0.37 * h):
        if _max_rel(fp(fq(y0, tau), tau), fq(fp(y0, tau), tau)) > tol:
            return False
    return True


def _same_split(order, two):
    """Is ``order`` the model's two-part split ``two`` (two groups of names, in either order)?"""
    try:
        groups = [tuple(g) for g in order]
    except TypeError:
        return False
    return (len(groups) == 2 and all(not isinstance(g, str) for g in order)
            and sorted(map(sorted, groups)) == sorted(map(sorted, two)))


class TwoPartSplitting(Method):
    """Blanes–Moan two-part splittings: ``e^{a_1 hA} e^{b_1 hB} … e^{a_1 hA}`` for H = A + B.

    The method keeps its order only if the flows of A and of B are *exact*.  How A and B are
    chosen, in this order:

    1. ``order=("drift", "kick")`` / ``("kick", "drift")``, or no ``order`` on a model with the
       Cartesian form (``cartesian_force``): A and B are the Cartesian drift ξ ↦ ξ + τ ξ̇ and kick
       ξ̇ ↦ ξ̇ + τ F(ξ)/m (default A = drift), both exact — the natural two-part splitting of the
       Riemann ellipsoid, m ξ̈ = −∂V/∂ξ.
    2. No ``order`` (or ``order`` = the same two groups, in either order) on a model that declares
       ``two_part = (group_A, group_B)``: the model's own split into two exactly solvable parts,
       whose flows may be exact flows of sums of sub-flows listed in ``grouped_subflows`` (name ->
       flow) — RotationVibration: A = K, B = rot = V + h1 + h2 + h3 (the free rigid body at fixed
       shape, with its exact momentum kick).
    3. ``order=(group_A, group_B)`` (two tuples of sub-flow names covering every sub-flow once),
       or no ``order`` on a model whose sub-flows can be so grouped: the parts inside a group
       must commute pairwise (checked numerically at y0, :func:`commuting`), because then the
       group's flow is the exact composition of its members' flows.  With no ``order`` the
       grouping is found as a 2-colouring of the graph of non-commuting pairs.

    Why not "A = K, B = Strang composition of the rest": the Strang composition of V, h1, h2, h3
    is only a second-order approximation of the flow of B, so the method would drop to order 2.
    On the Riemann ellipsoid's sub-flows no grouping exists — h1, h2, h3 do not commute pairwise (their
    Lie–Poisson brackets {L_i, L_j} ≠ 0), and three mutually non-commuting parts cannot be put
    into two commuting groups — so the method refuses those sub-flows with a ValueError.
    """

    kind = "two-part-splitting"
    takes_part_order = True

    def __init__(self, table: TwoPartTable):
        self.table = table
        self.name, self.order, self.reference_key = table.name, table.order, table.reference
        self.stages = table.stages

    def plan(self, group_a, group_b):
        return two_part_plan(self.table, group_a, group_b)

    def make_stepper(self, model, y0, h, order=None):
        if order is not None and not isinstance(order, str) and all(isinstance(o, str) for o in order):
            parts = tuple(order)
            if sorted(parts) == sorted(CARTESIAN_PARTS):
                check_cartesian(self.name, model)
                if self.table.nystrom and parts[0] != self.table.outer:
                    want = self.table.cartesian_groups[0] + self.table.cartesian_groups[1]
                    raise ValueError(
                        f"method {self.name} is a Runge–Kutta–Nyström splitting whose outer flow is the "
                        f"{self.table.outer}: pass order={want!r} "
                        f"(or no order); with A = {parts[0]!r} it loses its order {self.order}; got {order!r}"
                    )
                return CartesianPlanStepper(model, self.plan((parts[0],), (parts[1],)))
            raise ValueError(
                f"method {self.name} is a two-part splitting: pass order=('drift', 'kick') for the "
                "Cartesian form, or order=(group_A, group_B) as two tuples of commuting sub-flow names; "
                f"got {order!r}"
            )
        if (order is None and getattr(model, "cartesian_force", None) is not None
                and not getattr(model, "cartesian_splitting_refusal", None)):
            return CartesianPlanStepper(model, self.plan(*self.table.cartesian_groups))
        if self.table.nystrom:
            check_cartesian(self.name, model)  # says why a model without the Cartesian form is refused
            raise MethodNotApplicable(
                f"method {self.name} is a Runge–Kutta–Nyström splitting: its order {self.order} needs "
                "H = T(p) + V(q) with T quadratic in the momenta (the Cartesian form's drift and kick), "
                f"not the sub-flows of {type(model).__name__}; got order={order!r}"
            )
        two = getattr(model, "two_part", None)
        if two is not None and (order is None or _same_split(order, two)):
            ga, gb = (tuple(g) for g in (two if order is None else order))
            return PlanStepper({**model.subflows, **model.grouped_subflows}, self.plan(ga, gb))
        subflows = getattr(model, "subflows", None)
        if not subflows:
            raise MethodNotApplicable(
                f"method {self.name} needs two exactly solvable parts: either exact sub-flows or the "
                f"Cartesian form (cartesian_force); model {type(model).__name__} has neither"
            )
        y1 = np.asarray(y0, dtype=float)
        if order is None:
            groups = self._find_groups(model, y1, h)
        else:
            groups = self._check_groups(model, y1, h, order)
        return PlanStepper(subflows, self.plan(*groups))

    def _noncommuting_pairs(self, model, y0, h, parts):
        return [(p, q) for p, q in itertools.combinations(parts, 2) if not commuting(model, p, q, y0, h)]

    def _find_groups(self, model, y0, h):
        parts = tuple(getattr(model, "splitting", None) or tuple(model.subflows))
        bad = self._noncommuting_pairs(model, y0, h, parts)
        colour = {}
        for start in parts:
            if start in colour:
                continue
            colour[start] = 0
            stack = [start]
            while stack:
                p = stack.pop()
                for a, b in bad:
                    if p in (a, b):
                        q = b if p == a else a
                        if q not in colour:
                            colour[q] = 1 - colour[p]
                            stack.append(q)
                        elif colour[q] == colour[p]:
                            raise ValueError(self._refusal(model, bad))
        ga = tuple(p for p in parts if colour[p] == 0)
        gb = tuple(p for p in parts if colour[p] == 1)
        if not gb:
            ga, gb = parts[:1], parts[1:]
        return ga, gb

    def _refusal(self, model, bad):
        pairs = ", ".join(f"{p}/{q}" for p, q in bad)
        return (
            f"method {self.name} is a two-part splitting (H = A + B with the flows of A and B exact) and "
            f"cannot keep its order {self.order} on {type(model).__name__}: its sub-flows cannot be put into "
            f"two groups of mutually commuting parts (non-commuting pairs at y0: {pairs}), and approximating "
            "a group's flow by a Strang composition would drop the method to order 2. Use a composition of "
            "Strang instead (Yoshida4, Suzuki4, McLachlan4, Yoshida6, KahanLi6, KahanLi8)"
            + (
                ", or the Cartesian form with order=('drift', 'kick')"
                if getattr(model, "cartesian_force", None) is not None
                else ""
            )
            + "."
        )

    def _check_groups(self, model, y0, h, order):
        try:
            ga, gb = (tuple(g) for g in order)
        except (TypeError, ValueError):
            raise ValueError(
                f"order for {self.name} must be two groups of sub-flow names, e.g. (('K',), ('V',)); got {order!r}"
            ) from None
        parts = ga + gb
        check_part_order(self.name, model, parts)
        bad = self._noncommuting_pairs(model, y0, h, ga) + self._noncommuting_pairs(model, y0, h, gb)
        if bad:
            p, q = bad[0]
            raise ValueError(
                f"method {self.name} needs the flow of each group to be exact, but {p} and {q} in the same "
                f"group do not commute at y0, so the group's flow is not the composition of its parts and "
                f"the order {self.order} would be lost. " + self._refusal(model, bad)
            )
        return ga, gb
