"""Test tiers (STYLE.md): ``tests/liegauge`` (geometry and physics: groups, models, the paper's
equations, potentials, gauge geometry, equilibria, constrained dynamics), ``tests/integrators``
(coefficients, behaviour, verification of the methods; the compiled path and the driver), and
``tests/validation`` (references, analysis, study, stability runs, CLI, docs).  The default run
(``make test``) leaves out the ``slow`` marker (``make test-slow`` runs it).

Shared helpers live beside this file (``problems.py``: test problems with known answers); this
folder is put on ``sys.path`` so that every tier imports them the same way.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)
