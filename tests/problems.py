"""Small test problems shared by the integrator test modules."""

import numpy as np


class HenonHeiles:
    """H = (p1² + p2²)/2 + (q1² + q2²)/2 + q1² q2 − q2³/3 with three exact sub-flows: the drifts
    T1, T2 (which commute) and the kick V — two exactly solvable groups {T1, T2} and {V}."""

    n_state = 4
    frames = ()

    def __init__(self):
        self.subflows = {"T1": self._t1, "T2": self._t2, "V": self._v}
        self.splitting = ("T1", "T2", "V")

    def check_state(self, y, name="y0"):
        y = np.asarray(y, dtype=float)
        if y.shape[-1:] != (4,) or not np.all(np.isfinite(y)):
            raise ValueError(f"{name} must be a finite (..., 4) array")
        return y

    def _t1(self, y, tau):
        y = np.array(y, dtype=float)
        y[..., 0] += tau * y[..., 2]
        return y

    def _t2(self, y, tau):
        y = np.array(y, dtype=float)
        y[..., 1] += tau * y[..., 3]
        return y

    def _v(self, y, tau):
        y = np.array(y, dtype=float)
        q1, q2 = y[..., 0].copy(), y[..., 1].copy()
        y[..., 2] -= tau * (q1 + 2 * q1 * q2)
        y[..., 3] -= tau * (q2 + q1**2 - q2**2)
        return y

    def rhs(self, t, y):
        q1, q2, p1, p2 = np.moveaxis(np.asarray(y, dtype=float), -1, 0)
        return np.stack([p1, p2, -(q1 + 2 * q1 * q2), -(q2 + q1**2 - q2**2)], axis=-1)

    def energy(self, y):
        q1, q2, p1, p2 = np.moveaxis(np.asarray(y, dtype=float), -1, 0)
        return 0.5 * (p1**2 + p2**2 + q1**2 + q2**2) + q1**2 * q2 - q2**3 / 3


# -- registry ----------------------------------------------------------------------------


def central_difference(f, x, h=1e-6):
    """∇f(x) by central differences, step h: truncation O(h²) ~ 1e-12 and round-off ~ ε/h ~ 1e-10 on O(1)
    values, hence the 1e-8 tolerances of the tests that use it."""
    x = np.asarray(x, float)
    g = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        g[i] = (f(x + e) - f(x - e)) / (2 * h)
    return g
