"""The fourth-order Magnus integrator (integrators/magnus.py): coefficients, order, group protocol.

Reference problems with exact solutions:
* A(t) = W + e^{tW} C e^{−tW} (non-commuting, non-polynomial in t): Y(t) = e^{tW} e^{tC} Y0, since
  d/dt(e^{tW} e^{tC}) = W e^{tW} e^{tC} + e^{tW} C e^{tC} = A(t) Y.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from integrators import magnus as M
from liegauge.groups import so3 as SO3
from validation.analysis import ORDER_TOL, fit_order

ROUND = 1e-13  # accumulated round-off of a few hundred 3×3 exponentials and products


def rotating_problem(seed=0, d=3):
    rng = np.random.default_rng(seed)
    W = rng.standard_normal((d, d))
    W -= W.T  # e^{tW} bounded
    C = 0.7 * rng.standard_normal((d, d))
    A = lambda t: W + scipy.linalg.expm(t * W) @ C @ scipy.linalg.expm(-t * W)
    Y = lambda t: scipy.linalg.expm(t * W) @ scipy.linalg.expm(t * C)
    return A, Y


def test_coefficients_are_gauss_legendre_and_magnus():
    c1, c2 = M.MAGNUS4.nodes
    # Gauss–Legendre nodes on [0, 1]: roots of P_2(2c − 1) = (3(2c − 1)² − 1)/2
    for c in (c1, c2):
        assert abs(3 * (2 * c - 1) ** 2 - 1) < 1e-15
    assert M.MAGNUS4.weights == (0.5, 0.5)
    # for A(t) = a0 + a1 (t − h/2): Ω_2 = ½∫∫_{s<t}[A(t), A(s)] = −(h³/12)[a0, a1] (exact);
    # the method's commutator term must reproduce it
    rng = np.random.default_rng(1)
    a0, a1 = rng.standard_normal((2, 3, 3))
    h = 0.37
    A1 = a0 + a1 * (c1 - 0.5) * h
    A2 = a0 + a1 * (c2 - 0.5) * h
    term = M.MAGNUS4.commutator * h * h * (A1 @ A2 - A2 @ A1)
    assert np.allclose(term, -(h**3 / 12) * (a0 @ a1 - a1 @ a0), atol=1e-15, rtol=0)


def test_weights_checked():
    with pytest.raises(ValueError, match="sum to 1"):
        M.MagnusMethod("bad", 4, (0.2, 0.8), (0.5, 0.6), 0.0, "none")


def test_order_four_on_exact_problem():
    A, Y = rotating_problem()
    Y0 = np.eye(3)
    T = 2.0
    ns = [8, 16, 32, 64]
    errs = []
    for n in ns:
        Ys = M.magnus4(A, np.linspace(0, T, n + 1), Y0)
        errs.append(np.linalg.norm(Ys[-1] - Y(T)))
    # the one harness (validation.analysis.fit_order): plateau below 1000 eps, ≥ 3 points, |slope − order|
    # < ORDER_TOL (STYLE.md); errors 3.8e-4 … 9.6e-8, all 4 points kept, fitted 3.99
    fit = fit_order([T / n for n in ns], errs)
    assert fit["points"] >= 3, errs
    assert abs(fit["order"] - M.MAGNUS4.order) < ORDER_TOL


def test_substeps_equal_finer_grid_and_vectorized_equal_loop():
    A, _ = rotating_problem(seed=2)
    ts = np.linspace(0, 1.5, 7)
    fine = M.magnus4(A, np.linspace(0, 1.5, 25), np.eye(3))
    sub = M.magnus4(A, ts, np.eye(3), substeps=4)
    assert np.max(np.abs(sub - fine[::4])) < ROUND
    Av = lambda t: np.stack([A(ti) for ti in np.atleast_1d(t)])
    vec = M.magnus4(Av, ts, np.eye(3), substeps=4, vectorized=True)
    assert np.max(np.abs(vec - sub)) < ROUND


def test_group_protocol_so3_matches_matrix_mode_and_stays_on_group():
    # A(t) = hat(w(t)) in so(3): vector mode through liegauge.groups.so3 (exp, bracket, compose)
    w = lambda t: np.array([np.cos(t), np.sin(2 * t), 0.5 + t])
    ts = np.linspace(0, 3, 31)
    vec = M.magnus4(w, ts, np.eye(3), group=SO3)
    mat = M.magnus4(lambda t: SO3.hat(w(t)), ts, np.eye(3))
    assert np.max(np.abs(vec - mat)) < ROUND
    assert np.max(SO3.orthogonality_defect(vec)) < ROUND


def test_backwards_in_time_inverts():
    A, _ = rotating_problem(seed=3)
    fwd = M.magnus4(A, np.linspace(0, 1, 11), np.eye(3))
    back = M.magnus4(A, np.linspace(1, 0, 11), fwd[-1])
    # the 2-node Gauss Magnus method is symmetric (time-reversible): stepping back undoes the steps
    assert np.max(np.abs(back[-1] - np.eye(3))) < 1e-12


@pytest.mark.parametrize(
    "kwargs, msg",
    [
        ({"ts": [0.0]}, "at least 2"),
        ({"ts": [0.0, 1.0, 0.5]}, "strictly"),
        ({"ts": [0.0, np.nan]}, "NaN"),
        ({"substeps": 0}, "substeps"),
        ({"group": object()}, "exp, bracket and compose"),
    ],
)
def test_bad_input(kwargs, msg):
    args = {"A": lambda t: np.zeros((3, 3)), "ts": [0.0, 1.0], "Y0": np.eye(3)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=msg):
        M.magnus4(args.pop("A"), args.pop("ts"), args.pop("Y0"), **args)


def test_generic_module_does_not_import_the_physics():
    code = "import sys, integrators.magnus; bad = [m for m in sys.modules if m.startswith('liegauge')]; print(bad)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
