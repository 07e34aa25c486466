"""The exact flow of the free rigid body: L(t) by Jacobi elliptic functions, the attitude R(t)
through the incomplete elliptic integral of the third kind.

After Celledoni, Fassò, Säfström & Zanna, *The exact computation of the free rigid body motion
and its use in splitting methods*, SIAM J. Sci. Comput. 30 (2008) 2084–2112 (ACM TOMS
algorithm 903 is their Fortran code).  Their Prop. 2.1 carries published sign errors, so every
formula below is derived here in this package's conventions (``liegauge.rigid_body``: y = (R, L),
``L̇ = L × ω``, ``Ṙ = hat(ω) R`` with the paper's hat, so R maps laboratory to body vectors and
the laboratory momentum ``m = Rᵗ L`` is constant) and checked by the tests against the equations
of motion, the invariants and heyoka real128 references.  The elliptic functions are scipy's:
``ellipj``, ``ellipkinc``, and Carlson's ``elliprf``/``elliprj`` for Π.

Derivation (sorted moments I1 ≤ I2 ≤ I3; E = 2T = Σ L_i²/I_i, G² = |L|²).

*Angular momentum.*  With D = G² − E·I2 > 0 the body turns about the axis of I3 (L3 never
vanishes); with D < 0 about the axis of I1.  For D > 0

    L1 = A1 cn(u), L2 = σ A2 sn(u), L3 = σ A3 dn(u),  u = u0 + λt,  σ = sign L3(0),
    A1² = I1 (E I3 − G²)/(I3 − I1),  A2² = I2 (E I3 − G²)/(I3 − I2),  A3² = I3 (G² − E I1)/(I3 − I1),
    λ² = (I3 − I2)(G² − E I1)/(I1 I2 I3),  m = k² = (I2 − I1)(E I3 − G²)/((I3 − I2)(G² − E I1)),
    1 − m = (I3 − I1) D/((I3 − I2)(G² − E I1)),

which satisfies L̇ = L × ω term by term (d/du cn = −sn dn, sn' = cn dn, dn' = −m sn cn; the sign
conditions are σ1 = σ2σ3, σ2 = σ1σ3, σ3 = σ1σ2, met by σ1 = 1, σ2 = σ3 = σ).  For D < 0 the roles
of axes 1 and 3 swap: L1 = σ A1 dn, L2 = σ A2 sn, L3 = A3 cn with σ = sign L1(0),
A1² = I1 (E I3 − G²)/(I3 − I1), A2² = I2 (G² − E I1)/(I2 − I1), A3² = I3 (G² − E I1)/(I3 − I1),
λ² = (I2 − I1)(E I3 − G²)/(I1 I2 I3), m = (I3 − I2)(G² − E I1)/((I2 − I1)(E I3 − G²)), and
1 − m = −(I3 − I1) D/((I2 − I1)(E I3 − G²)).  If the moments are not in increasing order, the sorted
coordinates are an odd or even permutation P of the body axes; L × ω changes sign under an odd one
(a cross product is a pseudo-vector), which is time reversal, so λ takes the sign of det P.

*Attitude.*  Let a be the body axis L never leaves the hemisphere of (axis 3 if D > 0, else 1),
l = L/G, and P(t) the rotation with rows p1 = a × l/ρ, p2 = (a − (a·l) l)/ρ, p3 = l (ρ = |a × l|).
W(t) = P(t) R(t) R(0)ᵗ P(0)ᵗ maps e3 to e3 (P R m = P L = G e3), so it is the rotation
Rz(ψ(t)) = [[cos ψ, −sin ψ, 0], [sin ψ, cos ψ, 0], [0, 0, 1]] and

    R(t) = P(t)ᵗ Rz(ψ(t)) P(0) R(0).

From Ẇ Wᵗ = Ṗ Pᵗ + P (Ṙ Rᵗ) Pᵗ and Ṙ Rᵗ = −[ω]ₓ (the paper's hat is minus the cross-product
matrix): ψ̇ = ṗ2·p1 − l·ω, and with l̇ = l × ω, ṗ2·p1 = −(a·l) l̇·(a × l)/ρ² this is

    ψ̇ = −G/I_a − G (E − G²/I_a)/(G² − L_a²).

For D > 0, G² − L3² = L1² + L2² = A1² (1 − n sn² u) with n = 1 − A2²/A1² = −I3 (I2 − I1)/(I1 (I3 − I2)) ≤ 0,
and ∫ dt/(1 − n sn² u) = Π(n; am u | m)/λ, so (E − G²/I3)/A1² = (I3 − I1)/(I1 I3) gives

    ψ(t) = −G t/I3 − G (I3 − I1)/(I1 I3 λ) · [Π(n; am u) − Π(n; am u0)];

for D < 0, G² − L1² = A3² (1 − n sn² u) with n = 1 − A2²/A3² = −I1 (I3 − I2)/(I3 (I2 − I1)) ≤ 0 and

    ψ(t) = −G t/I1 + G (I3 − I1)/(I1 I3 λ) · [Π(n; am u) − Π(n; am u0)].

n ≤ 0 always, so 1 − n sin² ≥ 1 and Π has no pole.  Π(n; φ | m) = s R_F(c², 1 − m s², 1)
+ (n/3) s³ R_J(c², 1 − m s², 1, 1 − n s²) for |φ| ≤ π/2 (s = sin φ, c = cos φ; DLMF 19.25.14), and
Π(n; φ + jπ) = Π(n; φ) + 2j Π(n), so u is reduced to r ∈ [−K, K] by u = r + 2jK (sn, cn change
sign with j, dn does not, am u = am r + jπ): the cost per output time does not depend on t.

Steady rotations (L along a principal axis: ω ∥ L, which includes every state of a spherical
body) have L constant and R(t) = exp(−t [ω]ₓ) R(0), the rotation by −|ω| t about ω.  The
separatrix D = 0 with L off the middle axis (the homoclinic orbits, m = 1) is refused.

Precision: the constants that multiply t (λ, K, Π(n), G/I_a, c_ψ/λ) are computed once per
initial state in extended precision (numpy longdouble: 64-bit mantissa on x86-64; K and Π(n) by
the trapezoidal rule, :func:`complete_integrals`), and so are the secular parts of the phases,
so the error stays at a few ε for all t instead of growing like ε·t (against heyoka real128 at
t = 1000: 1.9e-15; with Π(n) in double alone it was 2.7e-13).  On a platform whose longdouble is
a double (Windows, some ARM) the error grows like ε·t again.
"""

from __future__ import annotations

import numpy as np
from scipy import special as sp

__all__ = ["ExactFlowError", "free_rigid_body_flow", "elliptic_pi"]

#: |D| below this fraction of G²·(I3 − I1) is the separatrix (m = 1 to round-off): refused
SEPARATRIX_TOL = 1e-13


class ExactFlowError(ValueError):
    """The exact flow cannot be evaluated for this state (on the separatrix)."""


def elliptic_pi(n, phi, m):
    """Incomplete elliptic integral of the third kind Π(n; φ | m) = ∫₀^φ dθ / ((1 − n sin²θ)
    √(1 − m sin²θ)) for any real φ, from Carlson's R_F and R_J (DLMF 19.25.14) and the
    quasi-periodicity Π(n; φ + jπ) = Π(n; φ) + 2j Π(n | m) (DLMF 19.6); n < 1, 0 ≤ m < 1."""
    phi = np.asarray(phi, dtype=float)
    j = np.round(phi / np.pi)
    r = phi - j * np.pi
    s, c = np.sin(r), np.cos(r)
    s2 = s * s
    part = s * sp.elliprf(c * c, 1.0 - m * s2, 1.0) + (n / 3.0) * s * s2 * sp.elliprj(c * c, 1.0 - m * s2, 1.0,
                                                                                     1.0 - n * s2)
    full = sp.elliprf(0.0, 1.0 - m, 1.0) + (n / 3.0) * sp.elliprj(0.0, 1.0 - m, 1.0, 1.0 - n)
    return part + 2.0 * j * full


def _rotz(psi):
    c, s = np.cos(psi), np.sin(psi)
    Z = np.zeros(np.shape(psi) + (3, 3))
    Z[..., 0, 0] = c
    Z[..., 0, 1] = -s
    Z[..., 1, 0] = s
    Z[..., 1, 1] = c
    Z[..., 2, 2] = 1.0
    return Z


def _cross(u, v):
    w = np.empty(np.broadcast_shapes(np.shape(u), np.shape(v)))
    w[..., 0] = u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1]
    w[..., 1] = u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2]
    w[..., 2] = u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]
    return w


def _frame(L, G, a):
    """P with rows (a × l, a − (a·l) l, l)/ρ… for l = L/G (see the module docstring)."""
    l = L / G
    al = l @ a
    rho = np.sqrt(np.maximum(1.0 - al * al, 0.0))[..., None]
    P = np.empty(np.shape(l)[:-1] + (3, 3))
    P[..., 0, :] = _cross(a, l) / rho
    P[..., 1, :] = (a - al[..., None] * l) / rho
    P[..., 2, :] = l
    return P


def _rotation(axis_angle):
    """Rotation matrices exp(θ [n]ₓ) (Rodrigues) for vectors θ n (..., 3)."""
    th = np.linalg.norm(axis_angle, axis=-1)
    n = np.where(th[..., None] > 0, axis_angle / np.where(th > 0, th, 1.0)[..., None], 0.0)
    K = np.zeros(np.shape(th) + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -n[..., 2], n[..., 1], -n[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = n[..., 2], -n[..., 1], n[..., 0]
    s, c = np.sin(th)[..., None, None], np.cos(th)[..., None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


_LD = np.longdouble
#: π in extended precision (np.pi is a double)
_PI = np.arctan2(_LD(0.0), _LD(-1.0))


def complete_integrals(n, m):
    """K(m) and Π(n | m) in extended precision (numpy longdouble): the trapezoidal rule on the
    periodic integrands (1 − m sin²θ)^(−1/2) and that over (1 − n sin²θ), whose error falls
    exponentially with the number of points (Trefethen & Weideman, SIAM Rev. 56 (2014) 385,
    Thm 3.2; the strip of analyticity shrinks as m → 1 or n → −∞, so the rule doubles its points
    until two estimates agree to 8 units of the last place).  Used only where a double is not
    enough: these two constants multiply t (see the module docstring); m < 1, n ≤ 0.  The tests
    check them against mpmath at 30 digits."""
    n, m = _LD(n), _LD(m)
    tol = 8 * np.finfo(_LD).eps
    prev = None
    N = 32
    while N <= 1 << 22:
        th = (2 * _PI / N) * np.arange(N, dtype=_LD)
        s2 = (1 - np.cos(th)) / 2  # sin²(θ/2) over a full period of θ/2 ∈ [0, π)
        f = 1 / np.sqrt(1 - m * s2)
        K = np.sum(f) * _PI / (2 * N)
        P = np.sum(f / (1 - n * s2)) * _PI / (2 * N)
        if prev is not None and abs(K - prev[0]) <= tol * K and abs(P - prev[1]) <= tol * abs(P):
            return K, P
        prev = (K, P)
        N *= 2
    raise ExactFlowError(f"the complete elliptic integrals did not converge for m = {float(m)!r}, n = {float(n)!r} "
                         "(the state is too close to the separatrix)")


def _constants(I, L0):
    """The constants of the solution from (I, L0), from the exact binary values of the input in
    extended precision (longdouble), so that their rounding to double is the only error: λ, K(m),
    Π(n | m), G/I_a and c_ψ/λ, which multiply t, are kept as longdouble; the bounded ones
    (u0 = F(φ0 | m) by scipy's ``ellipkinc``, Π(n; φ0 | m), A_i, m, n) as double."""
    order = np.argsort(I, kind="stable")
    sgn = int(round(np.linalg.det(np.eye(3)[order])))  # parity of the sorting permutation
    i1, i2, i3 = (_LD(v) for v in I[order])
    x1, x2, x3 = (_LD(v) for v in L0[order])
    G2 = x1 * x1 + x2 * x2 + x3 * x3
    # the differences as sums of terms of one sign each where possible (G² − E I1 ≥ 0, E I3 − G² ≥ 0)
    GmE1 = x2 * x2 * (1 - i1 / i2) + x3 * x3 * (1 - i1 / i3)
    E3mG = x1 * x1 * (i3 / i1 - 1) + x2 * x2 * (i3 / i2 - 1)
    D = x1 * x1 * (1 - i2 / i1) + x3 * x3 * (1 - i2 / i3)
    if abs(D) <= SEPARATRIX_TOL * G2 * (i3 - i1) / i2:
        raise ExactFlowError(
            f"the state lies on the separatrix of the free rigid body (G² − 2T·I2 = {float(D):.3g}, "
            f"relative {float(D / G2):.3g}; the homoclinic orbit has m = 1 and an infinite period): the "
            "exact flow is not evaluated there; use a splitting method (e.g. method='Strang'), or move "
            "the state off it"
        )
    G = np.sqrt(G2)
    if D > 0:  # about the axis of I3
        A = (np.sqrt(i1 * E3mG / (i3 - i1)), np.sqrt(i2 * E3mG / (i3 - i2)), np.sqrt(i3 * GmE1 / (i3 - i1)))
        lam = sgn * np.sqrt((i3 - i2) * GmE1 / (i1 * i2 * i3))
        m = (i2 - i1) * E3mG / ((i3 - i2) * GmE1)
        sig = 1 if x3 > 0 else -1
        # u0: cn u0 = x1/A1, sn u0 = σ x2/A2 (the amplitude φ0: sin φ0 = sn u0, cos φ0 = cn u0)
        phi0 = np.arctan2(sig * x2 / A[1], x1 / A[0])
        n = -i3 * (i2 - i1) / (i1 * (i3 - i2))
        axis, Ia, c_psi = order[2], i3, -G * (i3 - i1) / (i1 * i3)
    else:  # about the axis of I1
        A = (np.sqrt(i1 * E3mG / (i3 - i1)), np.sqrt(i2 * GmE1 / (i2 - i1)), np.sqrt(i3 * GmE1 / (i3 - i1)))
        lam = sgn * np.sqrt((i2 - i1) * E3mG / (i1 * i2 * i3))
        m = (i3 - i2) * GmE1 / ((i2 - i1) * E3mG)
        sig = 1 if x1 > 0 else -1
        phi0 = np.arctan2(sig * x2 / A[1], x3 / A[2])
        n = -i1 * (i3 - i2) / (i3 * (i2 - i1))
        axis, Ia, c_psi = order[0], i1, G * (i3 - i1) / (i1 * i3)
    m = min(max(m, _LD(0)), _LD(1))
    K, Pi_full = complete_integrals(n, m)
    md, nd, phi0d = float(m), float(n), float(phi0)
    return dict(
        order=order, axis=int(axis), pos=bool(D > 0), sig=float(sig), m=md, n=nd,
        A=tuple(float(v) for v in A), G=float(G),
        lam=lam, K=K, u0=_LD(sp.ellipkinc(phi0d, md)), Pi_full=Pi_full, Pi_0=_LD(elliptic_pi(nd, phi0d, md)),
        G_Ia=G / Ia, cl=c_psi / lam, two_pi=2 * _PI,
    )


def free_rigid_body_flow(inertia, R0, L0, t):
    """The exact solution (R(t), L(t)) of the free rigid body with principal moments ``inertia``
    from (R0, L0) at t = 0, at the times ``t`` (any shape; negative times run backwards).

    Returns R (t.shape + (3, 3)) and L (t.shape + (3,)).  Raises :class:`ExactFlowError` on the
    separatrix (m = 1, where the period is infinite).  See the module docstring for the formulas.
    """
    I = np.asarray(inertia, dtype=float)
    R0 = np.asarray(R0, dtype=float)
    L0 = np.asarray(L0, dtype=float)
    t = np.asarray(t, dtype=float)
    G2 = float(L0 @ L0)
    if G2 == 0.0:  # at rest
        return np.broadcast_to(R0, t.shape + (3, 3)).copy(), np.zeros(t.shape + (3,))
    w0 = L0 / I
    if np.linalg.norm(_cross(L0, w0)) <= 1e-15 * np.sqrt(G2) * np.linalg.norm(w0):
        # steady rotation about a principal axis: L constant, Ṙ Rᵗ = −[ω]ₓ
        R = _rotation(-t[..., None] * w0) @ R0
        return R, np.broadcast_to(L0, t.shape + (3,)).copy()
    c = _constants(I, L0)
    # the phase u = u0 + λt and its reduction u = r + 2jK in extended precision (numpy's
    # longdouble: a 64-bit mantissa on x86-64), so that the error does not grow with t
    tl = t.astype(np.longdouble)
    u = c["u0"] + c["lam"] * tl
    j = np.round(u / (2 * c["K"]))
    r = (u - 2 * c["K"] * j).astype(float)
    m, n, sig = c["m"], c["n"], c["sig"]
    sn, cn, dn, am_r = sp.ellipj(r, m)
    flip = np.where(j % 2 == 0, 1.0, -1.0).astype(float)
    sn, cn = flip * sn, flip * cn
    A1, A2, A3 = c["A"]
    Ls = np.empty(t.shape + (3,))
    if c["pos"]:
        Ls[..., 0], Ls[..., 1], Ls[..., 2] = A1 * cn, sig * A2 * sn, sig * A3 * dn
    else:
        Ls[..., 0], Ls[..., 1], Ls[..., 2] = sig * A1 * dn, sig * A2 * sn, A3 * cn
    L = np.empty_like(Ls)
    L[..., c["order"]] = Ls
    # ψ(t) = −G t/I_a + c_ψ/λ · [Π(n; am u) − Π(n; am u0)] with am u = am r + jπ and
    # Π(n; am u) = Π(n; am r) + 2j Π(n): the secular part (linear in t and j) in extended
    # precision, reduced modulo 2π before the bounded part is added in double
    sec = -c["G_Ia"] * tl + c["cl"] * (2 * j * c["Pi_full"] - c["Pi_0"])
    sec = (sec - c["two_pi"] * np.round(sec / c["two_pi"])).astype(float)
    psi = sec + float(c["cl"]) * elliptic_pi(n, am_r, m)
    a = np.zeros(3)
    a[c["axis"]] = 1.0
    P0 = _frame(L0, c["G"], a)
    Pt = _frame(L, c["G"], a)
    R = np.swapaxes(Pt, -1, -2) @ _rotz(psi) @ (P0 @ R0)
    return R, L
