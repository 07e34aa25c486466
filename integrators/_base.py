"""The method protocol shared by every integrator in the registry.

A *method* is data plus a factory: ``make_stepper(model, y0, h, order)`` checks that the method
applies to the model (``ValueError`` with a precise sentence otherwise) and returns a
*stepper*, the small object the generic drivers in :mod:`integrators.solver` call:

* ``initial(y0)`` -> the working state (the chart state itself, or (ξ, ξ̇) for Cartesian methods);
* ``step(y, t, h)`` -> the working state one step later (fixed-step methods);
* ``to_chart(Y)`` -> chart states for the solution (identity except for Cartesian methods);
* ``chart_guard``: whether the working state is a chart state that the chart-singularity
  guard must watch.
"""

from __future__ import annotations

from .references import REFERENCES


class Method:
    #: registry name, e.g. "RKMK4"
    name: str = ""
    #: classical order of convergence (global error ∝ h^order)
    order: int = 0
    #: family: "rkmk", "cg", "cf", "splitting", "composition", "two-part-splitting",
    #: "classical", "cartesian-splitting", "scipy"
    kind: str = ""
    #: key into integrators.references.REFERENCES
    reference_key: str = ""
    #: step-size control (rtol/atol) instead of a fixed h
    adaptive: bool = False
    #: number of stages (vector-field evaluations, or Strang/Verlet stages for compositions)
    stages: int = 0
    #: does the method take ``order=`` (the order of the exact sub-flows)?
    takes_part_order: bool = False

    @property
    def reference(self) -> str:
        """Full citation (from the one bibliography, integrators.references)."""
        return REFERENCES[self.reference_key]

    def __repr__(self):
        return f"<{type(self).__name__} {self.name}: order {self.order}, {self.kind}, {self.stages} stages>"

    def make_stepper(self, model, y0, h, order=None):  # pragma: no cover - abstract
        raise NotImplementedError


class Stepper:
    """Default stepper plumbing for methods that work on the chart state directly."""

    chart_guard = True

    def initial(self, y0):
        return y0

    def to_chart(self, Y):
        return Y, 0

    def step(self, y, t, h):  # pragma: no cover - abstract
        raise NotImplementedError


class MethodNotApplicable(ValueError):
    """The method does not apply to this model (raised by ``make_stepper``); ``solve`` adds the
    methods of the registry that do apply to the message."""


def require(model, attrs, method_name, what):
    """ValueError unless ``model`` has every attribute in ``attrs``."""
    missing = [a for a in attrs if getattr(model, a, None) is None]
    if missing:
        raise MethodNotApplicable(
            f"method {method_name} needs {what}; model {type(model).__name__} has no {', '.join(missing)}")
