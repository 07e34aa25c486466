"""Bad inputs to the geometry and physics (issue 11): each is refused with an error that names the
argument, the value and what is allowed, instead of a raw traceback or a silent answer."""

import numpy as np
import pytest

import liegauge as lg
from liegauge import potentials as P


@pytest.mark.fault("groups", "`SO3.log` of a non-rotation: `2I`, `2R`, `diag(1, 1, -1)`",
                   "ValueError naming `R`, the defect ‖RᵗR − I‖, det R and the tolerance")
@pytest.mark.parametrize("which", ["2I", "2R", "reflection"])
def test_so3_log_refuses_a_non_rotation(which):
    R = lg.SO3.exp(np.array([0.3, -0.2, 0.9]))
    M = {"2I": 2 * np.eye(3), "2R": 2 * R, "reflection": np.diag([1.0, 1.0, -1.0])}[which]
    # the defect and det computed here from their definitions, not read from the code
    defect = np.linalg.norm(M.T @ M - np.eye(3))
    det = np.linalg.det(M)
    with pytest.raises(ValueError) as e:
        lg.SO3.log(M)
    msg = str(e.value)
    assert "R is not a rotation" in msg and "tolerance" in msg and f"{lg.SO3.LOG_TOL:g}" in msg
    assert f"= {defect:.3g}" in msg and f"det R = {det:.3g}" in msg


@pytest.mark.fault("groups", "`SO3.log` of a batch with one reflection among rotations",
                   "ValueError naming the index of the bad matrix")
def test_so3_log_names_the_bad_member_of_a_batch():
    Rs = np.stack([lg.SO3.exp(np.array([0.1, 0.2, 0.3])), np.diag([1.0, 1.0, -1.0])])
    with pytest.raises(ValueError, match=r"R\[1\] is not a rotation"):
        lg.SO3.log(Rs)


def test_so3_log_still_takes_rotations_and_slightly_drifted_frames():
    w = np.array([0.3, -0.2, 0.9])
    R = lg.SO3.exp(w)
    np.testing.assert_allclose(lg.SO3.log(R), w, rtol=1e-13)
    # a frame that drifted by 1e-6 (a classical method's frame) is still a rotation to LOG_TOL = 1e-4;
    # the angle moves by O(drift) (1e-6 here; 3e-6 allows the factor of the Frobenius norm)
    drift = R @ (np.eye(3) + 1e-6 * np.diag([1.0, -1.0, 0.5]))
    assert np.max(np.abs(lg.SO3.log(drift) - w)) < 3e-6
    assert np.all(np.isnan(lg.SO3.log(np.full((3, 3), np.nan))))  # NaN in, NaN out (not an answer)


@pytest.mark.fault("potentials", "`Harmonic(k=\"abc\")` (a string for a number)",
                   "ValueError naming `k`, the value and 'a positive finite number'")
@pytest.mark.parametrize("make, name, bad", [
    (lambda v: P.Harmonic(k=v), "k", "abc"),
    (lambda v: P.Harmonic(k=v), "k", [1.0, 2.0]),
    (lambda v: P.Harmonic(k=v), "k", None),
    (lambda v: P.Quartic(k=1.0, g=v), "g", "0.3x"),
    (lambda v: P.SelfGravity(G=v), "G", "big"),
    (lambda v: P.Coulomb(charge=v), "charge", "q"),
    (lambda v: P.Polytrope(kappa=v, gamma=5 / 3), "kappa", object()),
    (lambda v: P.SurfaceTension(sigma=v), "sigma", "s"),
])
def test_potential_refuses_a_non_numeric_parameter(make, name, bad):
    with pytest.raises(ValueError) as e:
        make(bad)
    msg = str(e.value)
    assert msg.startswith(f"{name} must be a ") and repr(bad) in msg and "number" in msg


@pytest.mark.fault("potentials", "`Harmonic(k=-1)`, `k=nan`, `SelfGravity(G=0)`, `SurfaceTension(sigma=-1)`, "
                   "`Polytrope(gamma=1)`, `Quartic(g=-1)`",
                   "ValueError naming the parameter, the value and the allowed range")
@pytest.mark.parametrize("make, name, bad", [
    (lambda v: P.Harmonic(k=v), "k", -1.0),
    (lambda v: P.Harmonic(k=v), "k", float("nan")),
    (lambda v: P.Harmonic(k=v), "k", float("inf")),
    (lambda v: P.SelfGravity(G=v), "G", 0.0),
    (lambda v: P.SurfaceTension(sigma=v), "sigma", -1.0),
    (lambda v: P.Polytrope(kappa=0.5, gamma=v), "gamma", 1.0),
    (lambda v: P.Quartic(k=1.0, g=v), "g", -1.0),
    (lambda v: P.Coulomb(charge=v), "charge", float("inf")),
])
def test_potential_refuses_a_parameter_the_physics_forbids(make, name, bad):
    with pytest.raises(ValueError) as e:
        make(bad)
    assert str(e.value).startswith(f"{name} must be") and repr(bad) in str(e.value)


@pytest.mark.fault("models",
                   "`jacobi(0.7).state(RigidBody())` (an equilibrium's state for a model it does not belong to)",
                   "TypeError naming the model's type and the models that apply")
def test_equilibrium_state_refuses_a_model_it_does_not_belong_to():
    eq = lg.equilibria.jacobi(0.7)
    with pytest.raises(TypeError, match=r"got a model of type RigidBody.*RiemannEllipsoid, IncompressibleRiemann"):
        eq.state(lg.RigidBody())
    with pytest.raises(TypeError, match="got the class IncompressibleRiemannEllipsoid itself"):
        eq.state(lg.IncompressibleRiemannEllipsoid)
    rel = eq.in_model_units(lg.IncompressibleRiemannEllipsoid(potential=P.SelfGravity(G=1.0)))
    with pytest.raises(TypeError, match="got a model of type RotationVibration"):
        rel.state(lg.RotationVibration())
    # the model it belongs to still works
    y = eq.state(lg.IncompressibleRiemannEllipsoid(potential=P.SelfGravity(G=1.0)))
    assert np.all(np.isfinite(y))
