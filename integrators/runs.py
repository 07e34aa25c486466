"""What every driver of ``solve`` shares (the numpy loops of ``solver`` and the compiled paths of
``compiled``): the Solution builder, the exceptions a model may raise during a run and their
statuses, the starting step of the adaptive methods, and the model's own step guard."""

from __future__ import annotations

import numpy as np

from .solution import Solution, Status


def step_guard(model, fixed_step):
    """The model's check before each step (``integrators.protocols.StepGuard``, e.g. the Riemann
    ellipsoid's chart guard), or None for a model without one.  A new guard per run."""
    make = getattr(model, "step_guard", None)
    return make(fixed_step) if callable(make) else None


def finish(problem, stepper, ts, Ys, status, message, steps, rejected, t_final, Y_final, extra=None):
    """The Solution of a run: ``ts`` and ``Ys`` are the saved times and states, as arrays (the
    fixed-step drivers write into a preallocated array) or lists (the adaptive ones)."""
    meth = problem["method"]
    batch = problem["y0"].shape[:-1]
    is_cart = getattr(stepper, "representation", "chart") == "cartesian"
    if isinstance(Ys, np.ndarray):
        Yarr = Ys
    elif Ys:
        Yarr = np.stack(Ys)
    else:
        n = 18 if is_cart else problem["y0"].shape[-1]
        Yarr = np.empty((0,) + batch + (n,))
    cart = cart_final = None
    if is_cart:
        cart, cart_final = Yarr, Y_final
        states, failed = stepper.to_chart(Yarr) if len(Yarr) else (np.empty((0,) + problem["y0"].shape), 0)
        y_final, failed_final = stepper.to_chart(Y_final)
        if failed or failed_final:
            message += (
                f" {failed} saved state(s) could not be converted to the chart (degenerate shape a_i = a_j: "
                "ChartSingularError); they are NaN in `states`, and Solution.cartesian holds all (ξ, ξ̇)."
            )
    else:
        states, y_final = Yarr, Y_final
    stats = {"steps": steps, "rejected": rejected, "wall_time": 0.0, "method": meth.name}
    if problem["h"] is not None and not meth.adaptive:
        stats["h"] = problem["h"]
    if extra:
        stats.update(extra)
    return Solution(
        t=np.asarray(ts, dtype=float),
        states=states,
        status=status,
        message=message,
        stats=stats,
        method=meth.name,
        t_final=float(t_final),
        y_final=y_final,
        cartesian=cart,
        cartesian_final=cart_final,
    )


#: exceptions a model may raise from inside a step when the state left its domain (e.g. a
#: potential refusing a_i <= 0, or ChartSingularError): during a run they become a status
RUN_ERRORS = (ValueError, ArithmeticError)


def status_of(exc):
    """The status of a model's exception during a run: the exception's own ``status`` (a model's
    ``ChartSingularError`` carries ``status = "chart_singular"``), else diverged."""
    return Status(getattr(exc, "status", Status.DIVERGED.value))


def _rms(x, scale):
    return float(np.max(np.sqrt(np.mean((x / scale) ** 2, axis=-1))))


def initial_step(model, y0, t0, t_end, order, rtol, atol):
    """Hairer–Nørsett–Wanner, Sect. II.4 (the starting step used by scipy's solvers), with ẏ from
    ``model.rhs``; the ensemble takes its smallest estimate."""
    f0 = model.rhs(t0, y0)
    scale = atol + rtol * np.abs(y0)
    d0, d1 = _rms(y0, scale), _rms(f0, scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, t_end - t0)
    f1 = model.rhs(t0 + h0, y0 + h0 * f0)
    d2 = _rms(f1 - f0, scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if max(d1, d2) <= 1e-15 else (0.01 / max(d1, d2)) ** (1.0 / (order + 1))
    return min(100 * h0, h1, t_end - t0)


def short_last_step(grid):
    """The message's note on a shortened last step (h longer than the span, or not dividing it)."""
    hl = float(grid.st_hl[-1])
    return "" if hl == grid.h else f" (the last step shortened to {hl:.10g})"
