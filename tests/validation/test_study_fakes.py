"""Small, independent stand-ins for ``integrators``, ``validation.cases`` and ``validation.reference``,
injected into the study and the stability runs through their ``backend`` parameter.

They let the study's own machinery (planning, tasks, resume, engines, fits, report) be tested
without the real pieces, with methods whose behaviour is known from textbooks:

* ``FEuler`` — explicit Euler on the flattened ODE: order 1, drifts every invariant;
* ``FRK4`` — classical RK4 on the flattened ODE: order 4, drifts the Casimir slowly;
* ``FStrang`` — symmetric composition h1/2 h2/2 h3 h2/2 h1/2 of the exact axis rotations of the
  free rigid body (McLachlan 1993): order 2, keeps |L|² and L_lab to round-off;
* ``FAdapt`` — scipy DOP853 with rtol = atol = tol (adaptive);
* ``FDiverge`` — explicit Euler that stops with status ``diverged`` (and a message) once |L| has
  grown by 0.01 % (|L₀| = 1 on the case below): the kind of blow-up a real method reports.

The one case ``rigid`` is the asymmetric free rigid body I = (2, 1, 2/3), L₀ = (cos 1.1, 0, sin 1.1)
on [0, 10] (the catalogue's first case); its reference is scipy DOP853 at rtol = atol = 1e-13,
sampled every 0.05.  The module is importable by worker processes (the pool and dask tests).
"""

from __future__ import annotations

import enum
import os
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

import liegauge as lg
from validation.study import StudyBackend

REF_DT = 0.05


class Status(enum.Enum):
    success = "success"
    diverged = "diverged"


@dataclass
class FakeMethod:
    name: str
    order: int
    kind: str
    adaptive: bool = False
    reference: str = "textbook"


METHODS = {
    "FEuler": FakeMethod("FEuler", 1, "classical"),
    "FRK4": FakeMethod("FRK4", 4, "classical"),
    "FStrang": FakeMethod("FStrang", 2, "splitting"),
    "FAdapt": FakeMethod("FAdapt", 8, "scipy", adaptive=True),
    "FDiverge": FakeMethod("FDiverge", 1, "classical"),
}


@dataclass
class FakeSolution:
    t: np.ndarray
    states: np.ndarray
    status: Status
    message: str
    stats: dict = field(default_factory=dict)


@dataclass
class FakeCase:
    name: str
    model: object
    state0: np.ndarray
    t_end: float


@dataclass
class FakeReference:
    t: np.ndarray
    states: np.ndarray
    model: object
    meta: dict
    path: str = ""


def rigid_case():
    body = lg.RigidBody(inertia=(2.0, 1.0, 2.0 / 3.0))
    return FakeCase("rigid", body, body.state(L=(np.cos(1.1), 0.0, np.sin(1.1))), 10.0)


def _rk4(f, y, h):
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _strang(model, y, h):
    fl = model.subflows
    y = fl["h1"](y, h / 2)
    y = fl["h2"](y, h / 2)
    y = fl["h3"](y, h)
    y = fl["h2"](y, h / 2)
    return fl["h1"](y, h / 2)


_REF_CACHE: dict = {}


class FakeBackend(StudyBackend):
    """The study/stability backend with the fakes above.  ``delay`` (s) sleeps in every solve call
    (to make a subprocess slow enough to be killed); ``calls_file`` counts solve calls on disk."""

    def __init__(self, delay=0.0, calls_file=None):
        self.delay = delay
        self.calls_file = calls_file

    def methods(self):
        return dict(METHODS)

    def get_case(self, name):
        if name != "rigid":
            raise KeyError(f"no case {name!r}")
        return rigid_case()

    def case_names(self):
        return ["rigid"]

    def solve(self, model, y0, t_end, h=None, method=None, save_every=1, save_at=None, rtol=None, atol=None, **kw):
        if self.delay:
            time.sleep(self.delay)
        if self.calls_file:
            with open(self.calls_file, "a") as f:
                f.write(f"{method}\n")
        return self._solve(model, y0, t_end, h, method, save_every, save_at, rtol, atol)

    def _solve(self, model, y0, t_end, h, method, save_every=1, save_at=None, rtol=None, atol=None):
        y = np.array(y0, dtype=float)
        f = lambda u: model.rhs(0.0, u)  # noqa: E731 - autonomous
        if method == "FAdapt":  # like integrators.solve: save_at keeps exactly those times
            t_eval = np.asarray(save_at, dtype=float) if save_at is not None else np.array([0.0, t_end])
            rows = []
            for row in y.reshape(-1, y.shape[-1]):
                s = solve_ivp(model.flat_rhs, (0.0, t_end), row, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
                rows.append(s.y.T)
            states = np.stack(rows, axis=1).reshape((len(t_eval),) + y.shape)
            return FakeSolution(t_eval, states, Status.success, "", {"steps": int(s.nfev // 12), "rejected": 0})
        if save_at is not None:  # like integrators.solve: step with h to each save time (multiples of h here)
            saved_t, saved = [], []
            n_prev = 0
            for t in np.asarray(save_at, dtype=float):
                n = int(round(t / h))
                sol = self._solve(model, y, (n - n_prev) * h, h, method, save_every=n - n_prev)
                if sol.status is not Status.success:
                    return FakeSolution(np.array(saved_t), np.array(saved).reshape((-1,) + y.shape), sol.status,
                                        sol.message, {"steps": n_prev})
                y = sol.states[-1]
                saved_t.append(t)
                saved.append(y)
                n_prev = n
            return FakeSolution(np.array(saved_t), np.stack(saved), Status.success, "", {"steps": n_prev})
        n = int(round(t_end / h))
        step = {
            "FEuler": lambda u: u + h * f(u),
            "FRK4": lambda u: _rk4(f, u, h),
            "FStrang": lambda u: _strang(model, u, h),
            "FDiverge": lambda u: u + h * f(u),
        }[method]
        saved_t, saved = [0.0], [y.copy()]
        for i in range(1, n + 1):
            y = step(y)
            if method == "FDiverge" and np.max(np.linalg.norm(model.L(y), axis=-1)) > 1.0001:
                return FakeSolution(
                    np.array(saved_t),
                    np.stack(saved),
                    Status.diverged,
                    f"FDiverge: |L| grew past 1.0001 in step {i} (a deliberate failure)",
                    {"steps": i},
                )
            if save_every and i % save_every == 0:
                saved_t.append(i * h)
                saved.append(y.copy())
        return FakeSolution(np.array(saved_t), np.stack(saved), Status.success, "", {"steps": n, "rejected": 0})

    def load_reference(self, name):
        if name not in _REF_CACHE:
            case = self.get_case(name)
            t = np.round(np.arange(0.0, case.t_end + REF_DT / 2, REF_DT), 12)
            s = solve_ivp(
                case.model.flat_rhs, (0.0, case.t_end), case.state0, method="DOP853", t_eval=t, rtol=1e-13, atol=1e-13
            )
            _REF_CACHE[name] = FakeReference(t, s.y.T, case.model, {"hash": "fake-ref-1", "fp": "double"})
        return _REF_CACHE[name]

    def build_reference(self, case, fp, n_samples):
        return self.load_reference(case.name)

    def score(self, sol, ref):
        idx = np.array([int(np.argmin(np.abs(ref.t - t))) for t in sol.t])
        assert np.allclose(ref.t[idx], sol.t, atol=1e-12, rtol=0), "score at times the reference lacks"
        model = ref.model
        Ry, Rr = model.R(sol.states), model.R(ref.states[idx])
        R = np.linalg.norm(lg.SO3.log(np.swapaxes(Rr, -1, -2) @ Ry, tol=None), axis=-1)
        L_err = np.linalg.norm(model.L(sol.states) - model.L(ref.states[idx]), axis=-1)
        return {"t": sol.t, "source": "samples", "R": R, "L": L_err}  # the keys reference.score gives

    def heyoka_run(self, case, y0, times, tol):
        s = solve_ivp(
            case.model.flat_rhs, (0.0, float(times[-1])), y0, method="DOP853", t_eval=times, rtol=tol, atol=tol
        )
        return s.y.T, int(s.t.size)


def count_calls(path):
    if not os.path.exists(path):
        return 0
    with open(path) as f:
        return sum(1 for _ in f)


def test_fake_strang_is_second_order_and_keeps_the_casimir():
    """The fake methods are what their docstrings say (else the study tests below prove nothing).

    Halving h must divide the Strang error by 4 (order 2: 2² = 4; 3.5..4.5 allows the O(h⁴) term
    at h = 0.1), and the Casimir must stay at round-off (1e-14 = 50 eps over 200 rotations)."""
    b = FakeBackend()
    case = rigid_case()
    ref = b.load_reference("rigid")
    errs = []
    for h in (0.1, 0.05):
        sol = b.solve(case.model, case.state0, 10.0, h=h, method="FStrang", save_every=int(round(10.0 / h)))
        errs.append(np.abs(sol.states[-1] - ref.states[-1]).max())
        cas = case.model.casimir(sol.states[-1])
        assert abs(cas - case.model.casimir(case.state0)) < 1e-14
    assert 3.5 < errs[0] / errs[1] < 4.5
