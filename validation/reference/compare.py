"""Scoring a solution against a reference (:func:`score`): state errors (ξ, the axes, the group
distances of R and S modulo the chart's symmetries) and invariant errors at the common times."""

from __future__ import annotations

import numpy as np

from liegauge.groups import so3 as SO3

from .. import heyoka_models as hm
from ..analysis import relative_error
from .library import ReferenceError


# ---------------------------------------------------------------------------------------------
# score


def _signed_permutations():
    """The 24 rotation matrices among the signed permutations, grouped by permutation."""
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        Pm = np.zeros((3, 3))
        Pm[np.arange(3), perm] = 1.0
        for signs in itertools.product((1.0, -1.0), repeat=3):
            g = np.diag(signs) @ Pm
            if np.linalg.det(g) > 0:
                out.append((perm, g))
    return out


_SIGNED = _signed_permutations()


def _align_chart(Rs, Ss, Rr, Sr):
    """Chart symmetries (R, A, S) ↦ (g R, g A hᵗ, h S) with g, h ∈ SO(3) signed permutations of
    one permutation (they leave ξ = Rᵗ A S unchanged): pick, per sample, the pair bringing
    (R, S) closest to (R_ref, S_ref).  Returns g, h of shape (n, 3, 3)."""
    G = np.array([g for _, g in _SIGNED])  # (24, 3, 3)
    perms = [p for p, _ in _SIGNED]
    MR = Rs @ np.swapaxes(Rr, -1, -2)  # tr(R_refᵗ g R) = tr(g R R_refᵗ)
    MS = Ss @ np.swapaxes(Sr, -1, -2)
    tR = np.einsum("gij,nji->ng", G, MR)
    tS = np.einsum("gij,nji->ng", G, MS)
    same = np.array([[perms[a] == perms[b] for b in range(24)] for a in range(24)])
    cost = -(tR[:, :, None] + tS[:, None, :])  # larger traces = smaller angles
    cost = np.where(same[None], cost, np.inf)
    idx = np.argmin(cost.reshape(cost.shape[0], -1), axis=1)
    return G[idx // 24], G[idx % 24]


def _angle(Ra, Rb):
    """‖log(Ra^t Rb)‖ (rotation angle)."""
    # tol=None: the frames of classical methods are not rotations; the angle of log is the error measure
    return np.linalg.norm(SO3.log(np.swapaxes(Ra, -1, -2) @ Rb, tol=None), axis=-1)


def _get(sol, key):
    if isinstance(sol, dict):
        return sol.get(key)
    return getattr(sol, key, None)


def score(sol, ref, rtol_time=1e-12):
    """Errors of a solution against a reference at their common times.

    ``sol`` has ``t`` (m,) and ``states`` (m, n_state) chart states, or for Cartesian methods
    ``cartesian`` (m, 18) (chart states are then derived); dicts work too.  Times of ``sol``
    that coincide with sample times of ``ref`` (to ``rtol_time``) are used; if there are none,
    the reference is evaluated at ``sol.t`` by :meth:`Reference.at`.

    Returns a dict of arrays over those times: ``t``; ``energy`` (relative), ``casimir_L``
    (relative |L|² error), ``L_lab`` (relative vector error); for Riemann ellipsoids also
    ``casimir_C``, ``kelvin``, ``xi`` (‖ξ − ξ_ref‖_F), ``xidot``, ``axes`` (max |a − a_ref| after
    aligning the chart representatives), ``R`` and ``S`` (group distances ‖log(R_refᵗ R)‖
    modulo the chart's symmetries (R, A, S) ↦ (gR, gAhᵗ, hS)); for rigid bodies ``L`` (relative
    body-frame error) and ``R``; for rotation–vibration ``axes``, ``R``, ``L``.  ``source`` tells
    whether stored samples or re-integrated values were compared.
    """
    model = ref.model
    if model is None:
        raise ReferenceError(f"reference {ref.name}: no model to evaluate invariants with")
    t = np.asarray(_get(sol, "t"), dtype=float).ravel()
    states = _get(sol, "states")
    cart = _get(sol, "cartesian")
    if states is None and cart is None:
        raise ValueError("sol needs .t and .states (chart states) or .cartesian ((ξ, ξ̇) flattened)")
    kind = ref.kind
    if states is None:
        states = hm.chart_from_cartesian(model, np.asarray(cart, dtype=float))
    states = np.asarray(states, dtype=float).reshape(t.size, -1)
    if states.shape[1] != model.n_state:
        raise ValueError(f"sol.states must have shape (m, {model.n_state}) for {model!r}; got {states.shape}")
    # common times
    k = np.searchsorted(ref.t, t)
    k = np.clip(k, 0, ref.t.size - 1)
    km = np.clip(k - 1, 0, ref.t.size - 1)
    near = np.where(np.abs(ref.t[km] - t) < np.abs(ref.t[k] - t), km, k)
    hit = np.abs(ref.t[near] - t) <= rtol_time * np.maximum(1.0, np.abs(t))
    if np.any(hit):
        idx = near[hit]
        ts, ys = t[hit], states[hit]
        cs = None if cart is None else np.asarray(cart, float)[hit]
        yr = ref.states[idx]
        cr = None if ref.cartesian is None else ref.cartesian[idx]
        invr = {kk: v[idx] for kk, v in ref.invariants.items()}
        source = "samples"
    else:
        ev = ref.at(t)
        ts, ys, cs = t, states, (None if cart is None else np.asarray(cart, float))
        yr, cr = ev["states"], ev["cartesian"]
        invr = {kk: np.asarray(v, dtype=float) for kk, v in ref.system.invariants(ev["Y"]).items()}
        source = "reintegrated"
    out = {"t": ts, "source": source}
    if kind == "riemann":
        if cs is None:
            cs = model.to_cartesian_flat(ys)
        E = model.cartesian_energy(cs[:, :9].reshape(-1, 3, 3), cs[:, 9:].reshape(-1, 3, 3))
        Llab = model.cartesian_L_lab(cs[:, :9].reshape(-1, 3, 3), cs[:, 9:].reshape(-1, 3, 3))
        Kel = model.cartesian_kelvin(cs[:, :9].reshape(-1, 3, 3), cs[:, 9:].reshape(-1, 3, 3))
        out["energy"] = relative_error(E, invr["energy"])
        out["casimir_L"] = relative_error(np.sum(Llab**2, -1), invr["casimir_L"])
        out["casimir_C"] = relative_error(np.sum(Kel**2, -1), invr["casimir_C"])
        out["L_lab"] = relative_error(Llab, invr["L_lab"], vector=True)
        out["kelvin"] = relative_error(Kel, invr["kelvin"], vector=True)
        out["xi"] = np.linalg.norm(cs[:, :9] - cr[:, :9], axis=-1)
        out["xidot"] = np.linalg.norm(cs[:, 9:] - cr[:, 9:], axis=-1)
        Rs, Ss, Rr, Sr = model.R(ys), model.S(ys), model.R(yr), model.S(yr)
        g, h = _align_chart(Rs, Ss, Rr, Sr)
        As = g @ (model.axes(ys)[..., :, None] * np.eye(3)) @ np.swapaxes(h, -1, -2)
        out["axes"] = np.max(np.abs(np.diagonal(As, axis1=-2, axis2=-1) - model.axes(yr)), axis=-1)
        out["R"] = _angle(Rr, g @ Rs)
        out["S"] = _angle(Sr, h @ Ss)
    else:
        out["energy"] = relative_error(model.energy(ys), invr["energy"])
        L = model.L(ys)
        out["casimir_L"] = relative_error(np.sum(L * L, -1), invr["casimir_L"])
        out["L_lab"] = relative_error(model.L_lab(ys), invr["L_lab"], vector=True)
        out["L"] = relative_error(L, model.L(yr), vector=True)
        out["R"] = _angle(model.R(yr), model.R(ys))
        if kind == "rotvib":
            out["axes"] = np.max(np.abs(model.axes(ys) - model.axes(yr)), axis=-1)
    return out
