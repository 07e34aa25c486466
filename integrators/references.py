"""The one bibliography of the integrators package: citation key -> full citation.

Methods, tableaux and coefficient tables cite by key (``reference="MuntheKaas1999"``); the
method table in the docs is generated from ``integrators.METHODS`` and this dict.
"""

from __future__ import annotations

REFERENCES: dict[str, str] = {
    "Butcher2008": (
        "J. C. Butcher, Numerical Methods for Ordinary Differential Equations, 2nd ed., Wiley (2008): "
        "rooted trees, elementary weights and the order conditions (Ch. 3)."
    ),
    "HairerNorsettWanner1993": (
        "E. Hairer, S. P. Nørsett, G. Wanner, Solving Ordinary Differential Equations I, 2nd ed., "
        "Springer (1993): Sect. II.1 (classical methods), Sect. II.4 (step-size control, "
        "safety factor, factor limits, starting step), Sect. II.5 (Dormand-Prince 5(4))."
    ),
    "Kutta1901": "W. Kutta, Z. Math. Phys. 46 (1901) 435-453 (classical RK4 and Kutta's third-order method).",
    "Heun1900": "K. Heun, Z. Math. Phys. 45 (1900) 23-38 (Heun's second-order method).",
    "DormandPrince1980": (
        "J. R. Dormand, P. J. Prince, A family of embedded Runge-Kutta formulae, "
        "J. Comput. Appl. Math. 6 (1980) 19-26 (the 5(4) pair RK5(4)7M)."
    ),
    "MuntheKaas1998": (
        "H. Munthe-Kaas, Runge-Kutta methods on Lie groups, BIT 38 (1998) 92-111 "
        "(RKMK: y_{n+1} = exp(sum_i b_i k_i) y_n, k_i = dexpinv_{u_i}(h f(exp(u_i) y_n)))."
    ),
    "MuntheKaas1999": (
        "H. Munthe-Kaas, High order Runge-Kutta methods on manifolds, Appl. Numer. Math. 29 (1999) "
        "115-127 (dexpinv may be truncated after ad^{p-2} for order p; embedded pairs)."
    ),
    "IserlesMuntheKaasNorsettZanna2000": (
        "A. Iserles, H. Z. Munthe-Kaas, S. P. Nørsett, A. Zanna, Lie-group methods, Acta Numerica 9 "
        "(2000) 215-365 (RKMK and the truncated dexpinv series)."
    ),
    "CrouchGrossman1993": (
        "P. E. Crouch, R. Grossman, Numerical integration of ordinary differential equations on "
        "manifolds, J. Nonlinear Sci. 3 (1993) 1-33."
    ),
    "OwrenMarthinsen1999": (
        "B. Owren, A. Marthinsen, Runge-Kutta methods adapted to manifolds and based on rigid frames, "
        "BIT 39 (1999) 116-142 (order conditions of Crouch-Grossman methods; the 3-stage order-3 "
        "method with c = (0, 3/4, 17/24), b = (13/51, -2/3, 24/17))."
    ),
    "CelledoniMarthinsenOwren2003": (
        "E. Celledoni, A. Marthinsen, B. Owren, Commutator-free Lie group methods, Future Gener. "
        "Comput. Syst. 19 (2003) 341-352 (the 4-stage order-4 method with two exponentials of "
        "linear combinations in the update)."
    ),
    "McLachlan1993": (
        "R. I. McLachlan, Explicit Lie-Poisson integration and the Euler equations, "
        "Phys. Rev. Lett. 71 (1993) 3043-3046 (free rigid body as exact rotations)."
    ),
    "TrotterStrang": (
        "H. F. Trotter, Proc. Amer. Math. Soc. 10 (1959) 545-551; G. Strang, On the construction and "
        "comparison of difference schemes, SIAM J. Numer. Anal. 5 (1968) 506-517."
    ),
    "DullweberLeimkuhlerMcLachlan1997": (
        "A. Dullweber, B. Leimkuhler, R. McLachlan, Symplectic splitting methods for rigid body "
        "molecular dynamics, J. Chem. Phys. 107 (1997) 5840-5851."
    ),
    "Fasso2003": (
        "F. Fassò, Comparison of splitting algorithms for the rigid body, J. Comput. Phys. 189 "
        "(2003) 527-538 (the ordering of the sub-flows changes the error constant)."
    ),
    "CelledoniFassoSafstromZanna2008": (
        "E. Celledoni, F. Fassò, N. Säfström, A. Zanna, The exact computation of the free rigid body "
        "motion and its use in splitting methods, SIAM J. Sci. Comput. 30 (2008) 2084-2112 (ACM TOMS "
        "algorithm 903; liegauge.rigid_exact re-derives each formula in this package's conventions)."
    ),
    "Yoshida1990": (
        "H. Yoshida, Construction of higher order symplectic integrators, Phys. Lett. A 150 (1990) "
        "262-268 (the triple jump; Table 1: the sixth-order solution A)."
    ),
    "Suzuki1990": (
        "M. Suzuki, Fractal decomposition of exponential operators with applications to many-body "
        "theories and Monte Carlo simulations, Phys. Lett. A 146 (1990) 319-323 (the 5-stage "
        "fractal, p_1 = p_2 = p_4 = p_5 = 1/(4 - 4^{1/3}))."
    ),
    "McLachlan1995": (
        "R. I. McLachlan, On the numerical integration of ordinary differential equations by "
        "symmetric composition methods, SIAM J. Sci. Comput. 16 (1995) 151-168 (the 5-stage "
        "order-4 symmetric composition, gamma_1 = 0.28, gamma_2 = 0.62546642846767004501; "
        "reproduced in Hairer-Lubich-Wanner, Geometric Numerical Integration, Sect. V.3.2; and the "
        "two-stage second-order splitting of smallest error, b = 0.1932, also derived by "
        "Omelyan-Mryglod-Folk 2002)."
    ),
    "KahanLi1997": (
        "W. Kahan, R.-C. Li, Composition constants for raising the orders of unconventional schemes "
        "for ordinary differential equations, Math. Comp. 66 (1997) 1089-1099 (s9odr6a and "
        "s17odr8a; 26-digit values as reproduced in Hairer-Lubich-Wanner, GNI, Sect. V.3.2)."
    ),
    "OmelyanMryglodFolk2002": (
        "I. P. Omelyan, I. M. Mryglod, R. Folk, Optimized Forest-Ruth- and Suzuki-like algorithms for "
        "integration of motion in many-body systems, Comput. Phys. Commun. 146 (2002) 188-202 (PEFRL, "
        "the order-4 position-extended Forest-Ruth-like splitting)."
    ),
    "BlanesMoan2002": (
        "S. Blanes, P. C. Moan, Practical symplectic partitioned Runge-Kutta and Runge-Kutta-Nyström "
        "methods, J. Comput. Appl. Math. 142 (2002) 313-330 (S4, the 6-stage order-4 and "
        "S6, the 10-stage order-6 symmetric splittings for a general two-part H = A + B)."
    ),
    "HairerLubichWanner2006": (
        "E. Hairer, C. Lubich, G. Wanner, Geometric Numerical Integration, 2nd ed., Springer (2006): "
        "Sect. II.5 (composition of a symmetric method), Sect. III.3-III.5 (order conditions of "
        "compositions and splittings via the BCH formula), Sect. V.3 (symmetric compositions)."
    ),
    "Verlet1967": (
        "L. Verlet, Computer 'experiments' on classical fluids I, Phys. Rev. 159 (1967) 98-103; "
        "E. Hairer, C. Lubich, G. Wanner, Geometric numerical integration illustrated by the "
        "Störmer-Verlet method, Acta Numerica 12 (2003) 399-450."
    ),
    "BlanesCasasRos1999": (
        "S. Blanes, F. Casas, J. Ros, Symplectic integration with processing: a general study, "
        "SIAM J. Sci. Comput. 21 (1999) 711-727 (processed methods pi K pi^-1: the kernel K needs only "
        "its effective order; the Runge-Kutta-Nystrom case)."
    ),
    "BlanesCasasEscorihuela2024": (
        "S. Blanes, F. Casas, A. Escorihuela-Tomàs, Families of efficient low order processed composition "
        "methods, arXiv:2404.04340 (2024) (kernels and processors composed of the Lie-Trotter map and its "
        "adjoint, for splittings into three or more parts)."
    ),
    "ScipySolveIvp": (
        "P. Virtanen et al., SciPy 1.0, Nat. Methods 17 (2020) 261-272; scipy.integrate.solve_ivp "
        "with the Dormand-Prince RK45 (DormandPrince1980) and Hairer's DOP853 "
        "(Hairer-Nørsett-Wanner, Solving ODE I) methods."
    ),
}


def cite(key: str) -> str:
    """Full citation of ``key``; a clear error for an unknown key."""
    try:
        return REFERENCES[key]
    except KeyError:
        raise KeyError(f"unknown reference key {key!r}; known: {sorted(REFERENCES)}") from None
