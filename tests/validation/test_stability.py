"""Tests of ``liegauge stability`` (validation/stability.py): sampling, ensembles, diagnostics,
checkpoints and bit-for-bit resume — after an injected interruption and after a real SIGKILL.

The integrator is a fake (tests/validation/test_study_fakes.py: textbook methods on the free rigid body),
so these tests exercise the run machinery, not the integrators; the last test runs the real
``integrators.solve`` when it is importable.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from test_study_fakes import FakeBackend, rigid_case
from validation import stability as S
from validation.analysis import invariant_errors

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def _bitwise_equal(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _same_run(r1, r2):
    assert _bitwise_equal(r1["y0"], r2["y0"])
    assert r1["step"] == r2["step"]
    assert _bitwise_equal(r1["state"], r2["state"])
    assert _bitwise_equal(r1["sample_step"], r2["sample_step"])
    assert _bitwise_equal(r1["t"], r2["t"])
    assert r1["samples"].keys() == r2["samples"].keys()
    for k in r1["samples"]:
        assert _bitwise_equal(r1["samples"][k], r2["samples"][k]), k


# -- pieces ------------------------------------------------------------------------------------
def test_sample_steps_are_log_spaced_bounded_and_end_at_n():
    s = S.sample_steps(10**9, 10)
    assert s[0] == 1 and s[-1] == 10**9
    assert np.all(np.diff(s) > 0)
    assert len(s) <= 10 * 9 + 1  # bounded: samples_per_decade per decade plus the last step
    # log spacing: consecutive ratios are 10^(1/10) once the rounding to whole steps stops mattering
    r = s[-20:][1:] / s[-20:][:-1]
    assert np.allclose(r, 10**0.1, rtol=1e-6)
    assert list(S.sample_steps(7, 10)) == [1, 2, 3, 4, 5, 6, 7]


def test_chunk_boundaries_hold_samples_checkpoints_and_the_end():
    s = S.sample_steps(2500, 4)
    b = S.chunk_boundaries(2500, s, every=1000, chunk=700)
    assert set(s) <= set(b) and {1000, 2000, 700, 1400, 2100, 2500} <= set(b)
    assert b[-1] == 2500 and np.all(np.diff(b) > 0)


def test_perturb_moves_only_non_frame_blocks_by_the_stated_size():
    case = rigid_case()
    model, y0 = case.model, case.state0
    ys = S.perturb(model, y0, 400, rel=1e-6, seed=3)
    assert ys.shape == (400, model.n_state)
    assert _bitwise_equal(model.R(ys), np.broadcast_to(model.R(y0), (400, 3, 3)))  # frames untouched
    dL = model.L(ys) - model.L(y0)
    # shift = rel·‖L₀‖·z with z ~ N(0, 1): the sample std of 1200 normals is 1 ± 0.04 (2σ ≈ 2/√2400·√2)
    assert abs(np.std(dL) / (1e-6 * np.linalg.norm(model.L(y0))) - 1) < 0.1
    assert _bitwise_equal(ys, S.perturb(model, y0, 400, rel=1e-6, seed=3))  # seeded
    assert not np.array_equal(ys, S.perturb(model, y0, 400, rel=1e-6, seed=4))


# -- runs --------------------------------------------------------------------------------------
PARAMS = S.RunParams(case="rigid", method="FStrang", h=0.05, steps=1500, ensemble=3, checkpoint_every=200)


def test_interrupted_run_resumes_bit_for_bit(tmp_path):
    full = S.run_stability(PARAMS, tmp_path / "full.h5", backend=FakeBackend(), progress=False, plot=False)
    out = tmp_path / "cut.h5"
    with pytest.raises(S.Interrupted):
        S.run_stability(PARAMS, out, backend=FakeBackend(), progress=False, plot=False, interrupt_after=3)
    cut = S.read_run(out)
    assert cut["step"] == 600 and cut["attrs"]["status"] == "running"  # lost nothing past checkpoint 3
    assert np.all(cut["sample_step"] <= 600)
    res = S.run_stability(PARAMS, out, resume=True, backend=FakeBackend(), progress=False, plot=False)
    assert res["attrs"]["status"] == "finished" and res["step"] == 1500
    _same_run(full, res)


def test_sigkilled_run_resumes_bit_for_bit(tmp_path):
    """A real kill -9 in the middle of a run, then --resume: identical to an uninterrupted run."""
    out = tmp_path / "killed.h5"
    script = (
        f"import sys; sys.path.insert(0, {HERE!r})\n"
        "from test_study_fakes import FakeBackend\n"
        "from validation import stability as S\n"
        "p = S.RunParams(case='rigid', method='FStrang', h=0.05, steps=1500, ensemble=3, checkpoint_every=200)\n"
        f"S.run_stability(p, {str(out)!r}, backend=FakeBackend(delay=0.05), progress=False, plot=False)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT)
    try:
        deadline = time.monotonic() + 60
        step = -1
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                break
            if out.exists():
                try:
                    step = S.read_run(out)["step"]
                except S.StabilityError:
                    step = -1
                if step >= 400:
                    break
            time.sleep(0.02)
        assert proc.poll() is None, "the run finished (or crashed) before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    killed = S.read_run(out)
    assert 400 <= killed["step"] < 1500  # the atomically replaced file is readable and mid-run
    res = S.run_stability(PARAMS, out, resume=True, backend=FakeBackend(), progress=False, plot=False)
    full = S.run_stability(PARAMS, tmp_path / "full.h5", backend=FakeBackend(), progress=False, plot=False)
    _same_run(full, res)


def test_drift_slopes_tell_bounded_from_drifting(tmp_path):
    """Explicit Euler drifts the energy linearly (slope 1); Strang keeps it bounded (slope 0, up
    to the scatter of sampling an oscillation) with the Casimir at round-off, growing like
    Brouwer's √t (slope 1/2).  The slope thresholds sit half-way between these textbook values."""
    p = S.RunParams(case="rigid", method="FEuler", h=0.01, steps=3000, ensemble=2, checkpoint_every=1000)
    eul = S.run_stability(p, tmp_path / "euler.h5", backend=FakeBackend(), progress=False)
    p = S.RunParams(case="rigid", method="FStrang", h=0.25, steps=4000, ensemble=3, checkpoint_every=1000)
    stg = S.run_stability(p, tmp_path / "strang.h5", backend=FakeBackend(), progress=False)
    assert eul["fits"]["energy"]["slope"] > 0.75
    assert stg["fits"]["energy"]["slope"] < 0.25
    # bounded: the last decade of t holds no larger energy error than t in [1, 100] (a linear drift
    # would make it 10x larger; 2x allows the sampling scatter of the oscillation)
    t, e = stg["t"], stg["rms"]["energy"]
    assert e[t >= 100].max() < 2 * e[(t >= 1) & (t < 100)].max()
    assert 0.25 < stg["fits"]["casimir_L"]["slope"] < 0.75
    assert stg["rms"]["casimir_L"].max() < 1e-13  # 4000 steps: eps·√4000 ≈ 1.4e-14, a decade of margin
    assert eul["rms"]["casimir_L"][-1] > 1e-3
    png = tmp_path / "strang.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert stg["plot"] == str(png)


def test_failure_is_recorded_with_status_and_message(tmp_path):
    p = S.RunParams(case="rigid", method="FDiverge", h=0.003, steps=1000, checkpoint_every=100)
    res = S.run_stability(p, tmp_path / "div.h5", backend=FakeBackend(), progress=False)
    assert res["attrs"]["status"] == "diverged"
    assert "deliberate failure" in res["attrs"]["message"]
    assert 0 < res["step"] < 1000 and len(res["t"]) > 0  # the good part is kept
    with pytest.raises(S.StabilityError, match="diverged"):
        S.run_stability(p, tmp_path / "div.h5", resume=True, backend=FakeBackend(), progress=False)


@pytest.mark.fault('stability', '`--force --resume` together',
                   'refused: `--force and --resume contradict each other`; the checkpoint is kept byte for byte')
@pytest.mark.fault('stability', 'an adaptive method, `--h -0.1`, `--resume` of a missing file, an existing file '
                   'without `--resume`, a resume with another h',
                   'each refused with the argument named and the allowed values')
def test_bad_input_is_refused_with_the_valid_names(tmp_path):
    b = FakeBackend()
    with pytest.raises(S.StabilityError, match=r"unknown case 'nope'; valid cases: rigid"):
        S.run_stability(S.RunParams("nope", "FStrang", 0.1, 10), tmp_path / "a.h5", backend=b, progress=False)
    with pytest.raises(S.StabilityError, match=r"unknown method 'Nope'; valid methods: FEuler, FRK4, FStrang"):
        S.run_stability(S.RunParams("rigid", "Nope", 0.1, 10), tmp_path / "a.h5", backend=b, progress=False)
    with pytest.raises(S.StabilityError, match=r"'FAdapt' is adaptive.*Fixed-step methods: FEuler"):
        S.run_stability(S.RunParams("rigid", "FAdapt", 0.1, 10), tmp_path / "a.h5", backend=b, progress=False)
    with pytest.raises(S.StabilityError, match="--h must be a positive"):
        S.run_stability(S.RunParams("rigid", "FStrang", -0.1, 10), tmp_path / "a.h5", backend=b, progress=False)
    with pytest.raises(S.StabilityError, match="--resume: .* does not exist"):
        S.run_stability(
            S.RunParams("rigid", "FStrang", 0.1, 10), tmp_path / "a.h5", resume=True, backend=b, progress=False
        )
    p = S.RunParams("rigid", "FStrang", 0.1, 20, checkpoint_every=5)
    S.run_stability(p, tmp_path / "a.h5", backend=b, progress=False, plot=False)
    with pytest.raises(S.StabilityError, match="exists; pass --resume"):
        S.run_stability(p, tmp_path / "a.h5", backend=b, progress=False)
    before = (tmp_path / "a.h5").read_bytes()
    with pytest.raises(S.StabilityError, match="--force and --resume contradict each other"):
        S.run_stability(p, tmp_path / "a.h5", resume=True, force=True, backend=b, progress=False)
    assert (tmp_path / "a.h5").read_bytes() == before  # the checkpoint is kept
    other = S.RunParams("rigid", "FStrang", 0.05, 20, checkpoint_every=5)
    with pytest.raises(S.StabilityError, match=r"was run with h = 0.1, not 0.05"):
        S.run_stability(other, tmp_path / "a.h5", resume=True, backend=b, progress=False)
    assert S._steps("1e8") == 10**8
    for bad in ("1.5", "0", "x"):
        with pytest.raises(S.StabilityError, match="--steps"):
            S._steps(bad)


# -- the real integrators ----------------------------------------------------------------------
def test_real_integrators_resume_bit_for_bit(tmp_path):
    """integrators.solve (chunked from the last state) makes a resumed run bit-identical."""
    try:
        import integrators  # noqa: F401
        from validation import cases  # noqa: F401
    except ImportError as e:
        pytest.skip(f"integrators / validation.cases not importable yet: {e}")
    backend = S.Backend()
    name = backend.case_names()[0]
    method = (
        "Strang" if "Strang" in backend.methods() else next(k for k, m in backend.methods().items() if not m.adaptive)
    )
    p = S.RunParams(case=name, method=method, h=0.01, steps=600, ensemble=2, checkpoint_every=100)
    full = S.run_stability(p, tmp_path / "full.h5", backend=backend, progress=False, plot=False)
    with pytest.raises(S.Interrupted):
        S.run_stability(p, tmp_path / "cut.h5", backend=backend, progress=False, plot=False, interrupt_after=2)
    res = S.run_stability(p, tmp_path / "cut.h5", resume=True, backend=backend, progress=False, plot=False)
    assert full["attrs"]["status"] == "finished", full["attrs"]["message"]
    _same_run(full, res)


def test_classical_method_runs_on_past_the_frame_check(tmp_path):
    """RK4 drifts off SO(3) by design; continuation chunks must not be refused by solve's input
    check (which guards y0 only), and the run must record the drift it came for."""
    backend = S.Backend()
    p = S.RunParams(case="rigid_asymmetric", method="RK4", h=0.5, steps=4000, checkpoint_every=500, chunk=500)
    run = S.run_stability(p, tmp_path / "rk4.h5", backend=backend, progress=False, plot=False)
    assert run["attrs"]["status"] == "finished", run["attrs"]["message"]
    # at h = 0.5 RK4's defect passes solve's 1e-8 input tolerance long before the end
    assert np.nanmax(run["rms"]["orthogonality"]) > 1e-8


def test_constraint_residuals_are_reported_as_their_size():
    """volume_error is a residual (zero on the manifold), not an invariant: dividing by its
    round-off-sized start would report 1e6-size 'errors' (seen before this was fixed)."""
    import liegauge as lg

    m = lg.IncompressibleRiemannEllipsoid(potential=lg.potentials.SelfGravity(G=1.0), volume=1.0)
    y0 = lg.equilibria.jacobi(0.7).state(m)
    y = y0.copy()
    y[18:21] *= (1.0 + 1e-9, 1.0, 1.0)  # volume off by 1e-9
    errs = invariant_errors(m, y[None], m.invariants(y0))
    assert 0.5e-9 < errs["volume_error"][0] < 2e-9
    ys = S.perturb(m, y0, 3, rel=1e-3)
    assert np.max(np.abs(m.invariants(ys)["volume_error"])) < 1e-15  # members put back on the manifold
