"""Method ``"Exact"``: the model's own exact flow, evaluated at the output times.

Generic like the rest of ``integrators``: a model that knows its exact solution implements the
protocol :class:`integrators.protocols.ExactFlow` — ``exact_flow(y0, t)`` returns the states at
the times ``t`` (from ``y0`` at t = 0) — and ``solve(model, y0, t_end, method="Exact")`` returns
them in a :class:`Solution` like any other method (``liegauge.RigidBody``: the free rigid body by
Jacobi elliptic functions and the elliptic integral of the third kind; Celledoni, Fassò,
Säfström & Zanna, SIAM J. Sci. Comput. 30 (2008) 2084).

Output times: ``save_at`` if given; else, with ``h``, the fixed grid of the other methods
(t0, t0 + h·save_every, …, and t_end); else only t0 and t_end.  Nothing is stepped: each output
time costs the same whatever its distance from t0, and ``stats['steps']`` counts the output
times evaluated.
"""

from __future__ import annotations

import numpy as np

from ._base import Method, require
from .solution import Status


class ExactMethod(Method):
    name = "Exact"
    kind = "exact"
    order = 0  # by convention: not a discretisation, exact to round-off (the method table says "exact")
    stages = 0
    reference_key = "CelledoniFassoSafstromZanna2008"

    def make_stepper(self, model, y0, h, order=None):
        require(model, ("exact_flow",), self.name, "the model's exact flow exact_flow(y0, t)")
        return _ExactStepper(model)


class _ExactStepper:
    chart_guard = False
    representation = "chart"

    def __init__(self, model):
        self.model = model

    def initial(self, y0):
        return y0

    def to_chart(self, Y):
        return Y, 0


def output_times(problem):
    """The times at which method Exact evaluates the flow (module docstring)."""
    t0, t_end = problem["t0"], problem["t_end"]
    if problem.get("save_at") is not None:
        return np.asarray(problem["save_at"], dtype=float)
    grid = problem.get("grid")
    if grid is not None:
        return grid.saved_times(grid.total)
    return np.array([t0, t_end])


def run_exact(problem, finish):
    """The Solution of method Exact: ``model.exact_flow`` at :func:`output_times` (ensemble members
    one by one), with the final state at t_end."""
    model, y0, t0 = problem["model"], problem["y0"], problem["t0"]
    ts = output_times(problem)
    want = np.append(ts, problem["t_end"]) - t0
    batch = y0.shape[:-1]
    flat = y0.reshape(-1, y0.shape[-1])
    Y = np.stack([np.asarray(model.exact_flow(y, want), dtype=float) for y in flat], axis=1)
    Y = Y.reshape((len(want),) + batch + (y0.shape[-1],))
    message = f"evaluated the exact flow at {len(ts)} output times up to t_end = {problem['t_end']:g}"
    return finish(problem, problem["stepper"], ts, Y[:-1], Status.SUCCESS, message, len(ts), 0, problem["t_end"],
                  Y[-1])
