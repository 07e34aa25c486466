"""Reference solutions: heyoka Taylor solutions with provenance, stored in HDF5 (issue 4).

::

    from validation import cases, reference
    ref = reference.build("riemann_quartic", fp="real128")   # a name or a cases.Case
    reference.list()                  # names of the available references (embedded + cache)
    ref = reference.load("rigid_asymmetric")                  # ref.t, ref.states, ref.model, ref.meta
    reference.verify("rigid_asymmetric")                      # raises reference.ReferenceError
    errors = reference.score(sol, ref)                        # dict of arrays at the common times

Modules
-------
* :mod:`.library` — the HDF5 library: schema, places, list, load, verify, show, provenance and
  content hash, the :class:`Reference` object;
* :mod:`.build` — building a reference with heyoka (self-checked, written atomically);
* :mod:`.compare` — scoring a solution against a reference (:func:`score`);
* :mod:`.cli` — the ``liegauge reference`` command.

The names below are re-exported so that ``validation.reference.X`` keeps working.  Note that
``validation.reference.build`` is the function :func:`build`; the module that holds it is
``importlib.import_module("validation.reference.build")`` (``from validation.reference.build
import ...`` reaches it too).
"""

from __future__ import annotations

from .build import FB_FAIL, build
from .cli import add_parser
from .compare import score
from .library import (
    DATA_DIR,
    FP_NAMES,
    RESIDUALS,
    SCHEMA,
    VARYING,
    VERIFY_TOL,
    Reference,
    ReferenceError,
    ReferenceVersionWarning,
    cache_dir,
    join_quad,
    list,
    list_references,
    load,
    model_from_spec,
    model_spec,
    potential_from_spec,
    potential_spec,
    show,
    split_quad,
    verify,
)

__all__ = [
    "DATA_DIR", "FB_FAIL", "FP_NAMES", "RESIDUALS", "SCHEMA", "VARYING", "VERIFY_TOL", "Reference", "ReferenceError",
    "ReferenceVersionWarning", "add_parser", "build", "cache_dir", "join_quad", "list", "list_references", "load",
    "model_from_spec", "model_spec", "potential_from_spec", "potential_spec", "score", "show", "split_quad", "verify",
]
