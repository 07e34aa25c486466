"""The models meet integrators only through the typed protocols of ``integrators.protocols``."""

import ast
import pathlib

import numpy as np

import liegauge as lg
from integrators import protocols as Pr
from liegauge.constrained_flows import ConstrainedRiemannEllipsoid
from liegauge.incompressible import IncompressibleRiemannEllipsoid

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_builtin_models_implement_the_protocols():
    pot = lg.potentials.Harmonic(1.0) + lg.potentials.Polytrope(0.5, 5 / 3)
    models = [lg.RigidBody(), lg.RotationVibration(potential=pot), lg.RiemannEllipsoid(potential=pot),
              IncompressibleRiemannEllipsoid(potential=pot), ConstrainedRiemannEllipsoid(potential=pot)]
    for m in models:
        assert isinstance(m, Pr.System) and isinstance(m, Pr.LieSystem), m
        assert isinstance(m.group, Pr.Group)
        assert isinstance(m.kernels, Pr.Kernels)
    for m in models[:3] + models[4:]:
        assert isinstance(m, Pr.SplitSystem), m
    assert isinstance(models[2], Pr.CartesianSystem) and not isinstance(models[0], Pr.CartesianSystem)
    assert isinstance(models[2].cartesian_kernels, Pr.Kernels)
    assert not isinstance(object(), Pr.System)
    assert np.isfinite(models[2].energy(models[2].state(a=(1.3, 1.0, 0.7))))


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module


def test_integrators_never_imports_liegauge_or_validation():
    """The import graph points one way: validation → liegauge → integrators (STYLE.md)."""
    bad = [(p.name, mod) for p in (ROOT / "integrators").rglob("*.py") for mod in _imports(p)
           if mod.split(".")[0] in ("liegauge", "validation")]
    assert bad == []
    bad = [(p.name, mod) for p in (ROOT / "liegauge").rglob("*.py") for mod in _imports(p)
           if mod.split(".")[0] == "validation"]
    assert bad == []
