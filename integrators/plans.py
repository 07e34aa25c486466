"""Splitting plans: a method is data, compiled to a flat plan of (sub-flow, fraction of h) pairs
that an executor only walks (STYLE.md).  Shared by the chart splittings (``splitting``) and the
Cartesian Störmer–Verlet family (``cartesian``)."""

from __future__ import annotations


def merge_plan(plan):
    """Merge adjacent entries of the same part and drop exact zeros (exact flows compose)."""
    out = []
    for part, c in plan:
        if c == 0.0:
            continue
        if out and out[-1][0] == part:
            out[-1] = (part, out[-1][1] + c)
        else:
            out.append((part, float(c)))
    return tuple(out)


def alternating(a, b, first="A", second="B"):
    """``((first, a_1), (second, b_1), (first, a_2), …)``: a two-part sequence, ``a`` one entry
    longer than ``b`` (not merged; ``splitting.TwoPartTable.sequence``)."""
    seq = []
    for i, ai in enumerate(a):
        seq.append((first, float(ai)))
        if i < len(b):
            seq.append((second, float(b[i])))
    return tuple(seq)


def inverse_plan(plan):
    """The inverse of a plan of exact flows: reversed, every fraction negated (φ_{−c} ∘ φ_c = id)."""
    return tuple((p, -c) for p, c in reversed(tuple(plan)))


def trotter_plan(parts):
    return tuple((p, 1.0) for p in parts)


def strang_plan(parts):
    """Symmetric Strang palindrome: p_1/2 … p_{n−1}/2 p_n p_{n−1}/2 … p_1/2."""
    parts = tuple(parts)
    half = [(p, 0.5) for p in parts[:-1]]
    return tuple(half + [(parts[-1], 1.0)] + half[::-1])


def compose_plan(base, gammas):
    """The plan of ``base_{γ_s h} ∘ … ∘ base_{γ_1 h}`` (γ_1 applied first), merged."""
    return merge_plan([(p, g * c) for g in gammas for (p, c) in base])


def two_part_plan(table, group_a, group_b):
    """Expand the A/B sequence of a two-part table (``splitting.TwoPartTable``) into the parts of
    each (commuting) group."""
    groups = {"A": tuple(group_a), "B": tuple(group_b)}
    return merge_plan([(p, c) for letter, c in table.sequence() for p in groups[letter]])


def nested_plan(table, first, rest):
    """The plan of a two-part table (``splitting.TwoPartTable``) with A = the flow of ``first`` and
    B's flow replaced by the Strang plan over ``rest``: ``e^{a_1 hA} S_B(b_1 h) e^{a_2 hA} …``.

    The Strang plan is a symmetric second-order approximation of the flow of B, so the result is
    symmetric and of order 2 whatever the table's order (a table of higher order needs B exact:
    ``two_part_plan``)."""
    inner = strang_plan(rest)
    seq = []
    for letter, c in table.sequence():
        if letter == "A":
            seq.append((first, c))
        else:
            seq += [(p, c * f) for p, f in inner]
    return merge_plan(seq)
