"""Tests of the reference-solution library (validation.reference) and the case catalogue.

Accuracy claims of issue 4 are checked on the embedded references (validation/data), whose
provenance is in the files; bad input and damage are checked on copies in a temporary folder.
Every test runs with LIEGAUGE_CACHE pointing at an empty temporary folder, so a user's cache
cannot change the outcome.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import warnings

import h5py
import heyoka as hy
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import liegauge as lg
from liegauge import potentials as P
from validation import cases, reference
from validation.analysis import relative_error
from validation.cli import main as cli_main

pytestmark = pytest.mark.heyoka

EMBEDDED = ("rigid_asymmetric", "riemann_harmonic_triaxial")


@pytest.fixture(autouse=True)
def _empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("LIEGAUGE_CACHE", str(tmp_path / "cache"))


def _copy(name, tmp_path):
    src = reference.DATA_DIR / f"{name}.h5"
    dst = tmp_path / f"{name}.h5"
    shutil.copyfile(src, dst)
    return dst


def _quad_drift(ref, name):
    """Largest relative drift of a stored invariant from its first sample, differenced in real128."""
    q = ref.invariant(name, quad=True)
    return float(np.max(relative_error(q, q[0], vector=q.ndim > 1)))


# ---------------------------------------------------------------------------------------------
# the catalogue


def test_catalogue_names_and_unknown_names():
    required = {
        "rigid_asymmetric",
        "rigid_symmetric_top",
        "rigid_dzhanibekov",
        "riemann_harmonic_triaxial",
        "riemann_harmonic_fast",
        "riemann_near_degenerate",
        "riemann_quartic",
        "riemann_selfgravity_polytrope",
        "rotvib_harmonic",
        "rotvib_polytrope",
    }
    assert required <= set(cases.names())
    for name in cases.names():
        case = cases.get(name)
        y0 = case.initial_state()
        assert y0.shape == (case.make_model().n_state,) and case.t_end > case.t0
        assert case.description and case.params
    with pytest.raises(ValueError, match="unknown case 'nope'.*rigid_asymmetric.*rotvib_harmonic"):
        cases.get("nope")
    with pytest.raises(ValueError, match="unknown case"):
        reference.build("nope")
    with pytest.raises(reference.ReferenceError, match="no reference called 'nope'.*rigid_asymmetric"):
        reference.load("nope")
    with pytest.raises(ValueError, match="t0 < t_end"):
        cases.Case("bad", lg.RigidBody(), np.zeros(12), t_end=-1.0)
    with pytest.raises(ValueError, match="fp must be one of"):
        reference.build("rigid_asymmetric", fp="float80")


def test_catalogue_cases_do_what_they_say():
    """rigid_asymmetric's L0; the Dzhanibekov case is within 1e-5 (relative energy) of the
    separatrix E = |L|²/(2 I2) and flips three times; the near-degenerate case's documented
    closest approach (relative singular-value gap 5.86e-4 at t ≈ 2.665, DOP853 at rtol 1e-11)."""
    y = cases.get("rigid_asymmetric").initial_state()
    assert np.allclose(y[9:], [np.cos(1.1), 0.0, np.sin(1.1)], rtol=0, atol=0)
    case = cases.get("rigid_dzhanibekov")
    body, y = case.make_model(), case.initial_state()
    sep = body.casimir(y) / (2 * body.inertia[1])
    assert 1e-8 < abs(body.energy(y) - sep) / sep < 1e-5  # near the separatrix, not on it
    ref = reference.build(case, n_samples=2001)
    assert np.count_nonzero(np.diff(np.sign(ref.states[:, 10]))) == 3  # three flips of L2 in t ≤ 100
    case = cases.get("riemann_near_degenerate")
    model, y0 = case.make_model(), case.initial_state()
    sol = solve_ivp(
        model.cartesian_rhs,
        (0, 2.7),
        model.to_cartesian_flat(y0),
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        dense_output=True,
    )
    t = np.linspace(2.6, 2.7, 20001)
    sv = np.linalg.svd(sol.sol(t).T[:, :9].reshape(-1, 3, 3), compute_uv=False)
    gap = (sv[:, 0] - sv[:, 1]) / sv[:, 0]
    assert abs(gap.min() - 5.86e-4) < 0.02e-4 and abs(t[gap.argmin()] - 2.665) < 1e-3


# ---------------------------------------------------------------------------------------------
# the embedded set


def test_embedded_set_is_listed_and_small():
    names = reference.list()
    for case in EMBEDDED:
        for fp in ("double", "real128"):
            assert f"{case}.{fp}" in names
    total = sum(p.stat().st_size for p in reference.DATA_DIR.glob("*.h5"))
    assert total < 2_000_000  # issue 4: < 5 MB in all; we keep the embedded set under 2 MB


@pytest.mark.parametrize("name", [f"{c}.{fp}" for c in EMBEDDED for fp in ("double", "real128")])
def test_embedded_references_verify(name):
    rep = reference.verify(name)
    assert set(rep) >= {"invariants", "states"} and any(k.startswith("reintegration") for k in rep)
    ref = reference.load(name)
    for key in (
        "schema",
        "heyoka_version",
        "fp",
        "tol",
        "high_accuracy",
        "compact_mode",
        "git_commit",
        "date_utc",
        "forward_backward_error",
        "sha256",
        "params",
        "model",
        "variables",
        "n_steps",
        "cost_per_step_us",
    ):
        assert key in ref.meta, key
    assert ref.meta["high_accuracy"] is True and len(ref.meta["sha256"]) == 64
    assert ref.t[0] == 0.0 and ref.t[-1] == 100.0
    # the first sample is the case's initial state (canonical chart of ξ0 for a Cartesian reference)
    assert np.allclose(ref.states[0], cases.get(ref.meta["case"]).initial_state(), rtol=0, atol=2e-15)


@pytest.mark.parametrize("case", EMBEDDED)
def test_real128_invariants_conserved(case):
    """Issue 4: real128 references conserve their invariants to ≤ 1e-25 relative (measured
    ≤ 1.3e-32: a few ulp of binary128 per quantity, tol 1e-34)."""
    ref = reference.load(f"{case}.real128")
    names = ["energy", "casimir_L", "L_lab"] + (["casimir_C", "kelvin"] if ref.kind == "riemann" else [])
    for name in names:
        assert _quad_drift(ref, name) <= 1e-25, name
    assert ref.meta["forward_backward_error"] <= 1e-30


@pytest.mark.parametrize("case", EMBEDDED)
def test_double_and_real128_agree_at_t100(case):
    """Issue 4: double and real128 references agree to ≤ 1e-13 relative at t = 100 (the double
    run's round-off random walk over ~250 steps plus linear phase growth: measured ~1e-14)."""
    d, q = reference.load(f"{case}.double"), reference.load(f"{case}.real128")
    assert d.t[-1] == q.t[-1] == 100.0
    yq = q.y_quad[-1]
    err = np.max(np.abs((d.y[-1].astype(hy.real128) - yq).astype(float))) / np.max(np.abs(yq.astype(float)))
    assert err <= 1e-13
    assert err > 1e-17  # a double run cannot be that good: the comparison really compares


def test_quad_round_trip_is_exact():
    """real128 -> (hi, mid, lo) float64 -> real128 is the identity on the stored data and on random
    113-bit values; a hi + lo pair alone is not (binary128 has 113 significand bits, two float64
    cover 106–107), which is why the files carry two tail planes."""
    ref = reference.load("riemann_harmonic_triaxial.real128")
    yq = ref.y_quad
    hi, tail = reference.split_quad(yq)
    assert np.array_equal(hi, ref.y) and np.array_equal(tail, ref.y_tail)
    assert np.all(reference.join_quad(hi, tail) == yq)
    rng = np.random.default_rng(0)
    x = np.array([hy.real128(str(v)) / hy.real128(3) for v in rng.uniform(-10, 10, 1000)], dtype=hy.real128)
    x = x * np.array([hy.real128(2.0) ** int(e) for e in rng.integers(-200, 200, 1000)], dtype=hy.real128)
    hi, tail = reference.split_quad(x)
    assert np.all(reference.join_quad(hi, tail) == x)
    pair = hi.astype(hy.real128) + tail[:, 0].astype(hy.real128)
    assert np.mean(pair != x) > 0.9


# ---------------------------------------------------------------------------------------------
# build, load, list


def test_build_load_list_roundtrip():
    ref = reference.build("rigid_symmetric_top", n_samples=21, t_end=5.0)
    assert ref.path.parent == reference.cache_dir() and ref.path.name == "rigid_symmetric_top.double.h5"
    assert "rigid_symmetric_top.double" in reference.list()
    loaded = reference.load("rigid_symmetric_top")
    assert np.array_equal(loaded.t, np.linspace(0, 5, 21)) and np.array_equal(loaded.states, ref.states)
    assert isinstance(loaded.model, lg.RigidBody) and np.array_equal(loaded.model.inertia, [1.0, 1.0, 0.5])
    assert json.loads(loaded.meta["params"])["inertia"] == [1.0, 1.0, 0.5]
    assert loaded.meta["fp"] == "double" and loaded.meta["heyoka_version"] == hy.__version__
    assert oct(ref.path.stat().st_mode & 0o777) != oct(0o600)  # shareable, not mkstemp's 0600
    # a user Case object (model instance, not a factory) and a real128 build of a chart-form model
    case = cases.Case(
        "user_rotvib",
        lg.RotationVibration(P.Quartic(1.0, 0.3)),
        lambda m: m.state(a=(1.2, 1.0, 0.8), omega=(0.1, 0.2, 0.3)),
        t_end=2.0,
        n_samples=5,
    )
    r = reference.build(case, fp="real128")
    assert r.name == "user_rotvib.real128" and r.states_quad.shape == (5, 18)
    assert reference.verify(r.path)["invariants"] == 0.0


def test_at_matches_exact_harmonic_solution():
    """Reference.at re-integrates from the stored samples: between samples it reproduces the exact
    harmonic solution to the double reference's accuracy (1e-13, as above)."""
    ref = reference.load("riemann_harmonic_triaxial.double")
    t = np.array([0.1234, 37.5, 99.99])
    got = ref.at(t)["cartesian"]
    Y0 = ref.cartesian[0]
    Om = np.sqrt(1.0 / ref.model.m)
    exact = np.stack(
        [
            np.concatenate(
                [
                    Y0[:9] * np.cos(Om * s) + Y0[9:] / Om * np.sin(Om * s),
                    -Y0[:9] * Om * np.sin(Om * s) + Y0[9:] * np.cos(Om * s),
                ]
            )
            for s in t
        ]
    )
    assert np.max(np.abs(got - exact)) <= 1e-13


# ---------------------------------------------------------------------------------------------
# damage and bad input


def test_truncated_file_names_the_file(tmp_path):
    p = _copy("rigid_asymmetric.real128", tmp_path)
    size = p.stat().st_size
    with open(p, "r+b") as f:
        f.truncate(size // 2)
    with pytest.raises(reference.ReferenceError, match=str(p)):
        reference.load(p)


@pytest.mark.parametrize("dataset", ["y", "states", "invariants/energy"])
def test_corrupted_bytes_name_the_file(tmp_path, dataset):
    """Flip 64 bytes inside the stored (compressed) chunk of a dataset — not in the file's unused
    space, whose damage is harmless and rightly goes unnoticed."""
    p = _copy("rigid_asymmetric.double", tmp_path)
    with h5py.File(p, "r") as f:
        info = f[dataset].id.get_chunk_info(0)
    data = bytearray(p.read_bytes())
    at = info.byte_offset + info.size // 2
    data[at : at + 64] = bytes(255 - b for b in data[at : at + 64])
    p.write_bytes(bytes(data))
    with pytest.raises(reference.ReferenceError, match=str(p)):
        reference.load(p)


def test_hash_mismatch_names_the_file(tmp_path):
    p = _copy("riemann_harmonic_triaxial.double", tmp_path)
    with h5py.File(p, "r+") as f:
        y = f["y"][()]
        y[200, 3] += 1e-15
        f["y"][...] = y
    with pytest.raises(reference.ReferenceError, match=f"{p}.*fails its content hash"):
        reference.load(p)
    # editing provenance breaks the hash too
    (tmp_path / "b").mkdir()
    p2 = _copy("riemann_harmonic_triaxial.double", tmp_path / "b")
    with h5py.File(p2, "r+") as f:
        f.attrs["git_commit"] = "0" * 40
    with pytest.raises(reference.ReferenceError, match="content hash"):
        reference.load(p2)


def test_verify_catches_samples_that_do_not_reproduce(tmp_path):
    """A consistently re-hashed file whose samples were altered passes ``load`` but not ``verify``."""
    p = _copy("rigid_asymmetric.double", tmp_path)
    with h5py.File(p, "r+") as f:
        y = f["y"][()]
        y[3, 9] *= 1 + 1e-9
        f["y"][...] = y
    reference.library._write_hash(p)
    reference.load(p)
    with pytest.raises(reference.ReferenceError, match=str(p)):
        reference.verify(p)


def test_other_heyoka_version_warns_with_both_versions(tmp_path):
    p = _copy("rigid_asymmetric.double", tmp_path)
    with h5py.File(p, "r+") as f:
        f.attrs["heyoka_version"] = "0.0.1"
    reference.library._write_hash(p)
    with pytest.warns(reference.ReferenceVersionWarning, match=rf"heyoka 0\.0\.1; this is heyoka {hy.__version__}"):
        ref = reference.load(p)
    assert ref.meta["heyoka_version"] == "0.0.1"


def test_failed_build_never_overwrites_a_good_reference(tmp_path, monkeypatch):
    out = tmp_path / "ref.h5"
    reference.build("rigid_symmetric_top", n_samples=5, t_end=1.0, out=out)
    before = out.read_bytes()
    # (1) the physics fails: a potential unbounded below blows up in finite time
    blow = P.Custom(
        lambda a: -np.sum(a**4, -1) / 4, lambda a: -(a**3), heyoka=lambda a: -(a[0] ** 4 + a[1] ** 4 + a[2] ** 4) / 4
    )
    case = cases.Case(
        "blowup",
        lambda: lg.RotationVibration(blow),
        lambda m: m.state(a=(1.3, 1.0, 0.7), adot=(1.0, 0, 0)),
        t_end=100.0,
        n_samples=11,
    )
    with pytest.raises(reference.ReferenceError, match="building reference blowup.double failed.*left untouched"):
        reference.build(case, out=out)
    assert out.read_bytes() == before

    # (2) writing fails half-way (after the temporary file exists)
    def broken(*args, **kw):
        raise OSError("disk full (simulated)")

    # the build module's own name (validation.reference.build, the attribute, is the function build)
    monkeypatch.setattr(importlib.import_module("validation.reference.build"), "_content_hash", broken)
    with pytest.raises(OSError, match="disk full"):
        reference.build("rigid_symmetric_top", n_samples=7, t_end=1.0, out=out)
    monkeypatch.undo()
    assert out.read_bytes() == before
    assert [q.name for q in tmp_path.rglob("*.tmp")] == []
    reference.load(out)


# ---------------------------------------------------------------------------------------------
# score


def test_score_of_the_reference_itself_is_zero_and_symmetry_blind():
    ref = reference.load("riemann_harmonic_triaxial.double")
    sol = {"t": ref.t[::10], "states": ref.states[::10]}
    err = reference.score(sol, ref)
    assert err["source"] == "samples"
    for k, v in err.items():
        if k not in ("t", "source"):
            # the chart states of a Cartesian reference come from an SVD: ~ε/gap with relative axis
            # gaps down to 0.014 on this trajectory, i.e. ~1e-14
            assert np.max(v) <= 1e-13, k
    # a different chart representative of the same states: (R, A, S) -> (gR, gAhᵗ, hS)
    g = np.array([[0.0, 1, 0], [-1, 0, 0], [0, 0, 1]])  # a signed permutation in SO(3)
    h = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    m = ref.model
    y = sol["states"]
    A = m.axes(y)[..., :, None] * np.eye(3)
    A2 = g @ A @ h.T
    y2 = m.pack(
        R=g @ m.R(y),
        S=h @ m.S(y),
        a=np.diagonal(A2, axis1=-2, axis2=-1),
        p=np.diagonal(g @ (m.p(y)[..., :, None] * np.eye(3)) @ h.T, axis1=-2, axis2=-1),
        L=np.einsum("ij,nj->ni", g, m.L(y)),
        C=np.einsum("ij,nj->ni", h, m.C(y)),
    )
    assert np.allclose(m.to_cartesian_flat(y2), m.to_cartesian_flat(y), atol=1e-14)
    err2 = reference.score({"t": sol["t"], "states": y2}, ref)
    assert np.max(err2["R"]) <= 1e-14 and np.max(err2["S"]) <= 1e-14 and np.max(err2["axes"]) <= 1e-14


def test_score_of_dop853_solutions():
    """DOP853 at rtol 1e-10 scored against the references: errors of the size DOP853 makes
    (ξ within 1e-7, energy within 1e-8) but above round-off (> 1e-13): score measures something."""
    ref = reference.load("riemann_harmonic_triaxial.real128")
    m = ref.model
    t = ref.t[:81]
    s = solve_ivp(m.cartesian_rhs, (0, t[-1]), ref.cartesian[0], method="DOP853", rtol=1e-10, atol=1e-10, t_eval=t)
    err = reference.score({"t": t, "cartesian": s.y.T}, ref)
    assert 1e-13 < np.max(err["xi"]) < 1e-7 and np.max(err["energy"]) < 1e-8
    assert np.max(err["R"]) < 1e-5 and np.max(err["S"]) < 1e-5  # away from det ξ = 0 R, S are well defined
    # rigid body, at times that are not samples: the reference is re-integrated there
    rref = reference.load("rigid_asymmetric.double")
    body = rref.model
    tt = np.array([0.37, 12.3, 77.7])
    sb = solve_ivp(body.rhs, (0, tt[-1]), rref.states[0], method="DOP853", rtol=1e-12, atol=1e-12, t_eval=tt)
    eb = reference.score({"t": tt, "states": sb.y.T}, rref)
    assert eb["source"] == "reintegrated"
    assert 1e-15 < np.max(eb["R"]) < 1e-9 and np.max(eb["L"]) < 1e-9 and np.max(eb["energy"]) < 1e-10
    with pytest.raises(ValueError, match="states"):
        reference.score({"t": tt}, rref)


# ---------------------------------------------------------------------------------------------
# CLI


def test_cli(tmp_path, capsys):
    assert cli_main(["reference", "list"]) == 0
    out = capsys.readouterr().out
    assert "rigid_asymmetric.real128" in out and "riemann_quartic" in out
    assert cli_main(["reference", "show", "rigid_asymmetric"]) == 0
    out = capsys.readouterr().out
    assert "real128" in out and "sha256" in out and "forward–backward" in out
    assert cli_main(["reference", "verify", "riemann_harmonic_triaxial.double"]) == 0
    target = tmp_path / "top.h5"
    assert (
        cli_main(
            ["reference", "build", "rigid_symmetric_top", "--out", str(target), "--n-samples", "5", "--t-end", "1"]
        )
        == 0
    )
    assert target.exists()
    assert cli_main(["reference", "build", "no_such_case"]) == 1
    assert "unknown case" in capsys.readouterr().err
    assert cli_main(["reference", "verify", "no_such_case"]) == 1


# ---------------------------------------------------------------------------------------------
# slow: references of the whole catalogue


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in cases.names()])
def test_catalogue_references_real128(name):
    """Every case builds in real128 over its span (short for the expensive ones), conserves its
    invariants to ≤ 1e-25 relative and passes verify."""
    case = cases.get(name)
    t_end = min(case.t_end, 20.0)
    ref = reference.build(name, fp="real128", n_samples=41, t_end=t_end)
    for inv in ("energy", "casimir_L", "L_lab") + (("casimir_C", "kelvin") if ref.kind == "riemann" else ()):
        v = ref.invariant(inv, quad=True)
        if inv in ("casimir_C", "kelvin") and float(np.max(np.abs(v[0].astype(float)))) == 0.0:
            continue
        assert _quad_drift(ref, inv) <= 1e-25, inv
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        reference.verify(ref.path)
    os.remove(ref.path)


@pytest.mark.slow
def test_near_degenerate_search_reproduces():
    """cases.search_near_degenerate reproduces the documented trial (seed 2024, trial 51): gap
    5.92e-4 at t = 2.665 before rounding (5.86e-4 after), and the case's velocities are its
    4-digit rounding."""
    res = cases.search_near_degenerate(n_trials=52)
    gap, t, trial, d = next(r for r in res if r[2] == 51)
    assert abs(gap - 5.917e-4) < 0.01e-4 and abs(t - 2.665) < 1e-3
    base = np.array([cases.TRIAXIAL["omega"], cases.TRIAXIAL["lam"], cases.TRIAXIAL["adot"]])
    nd = np.array([cases.NEAR_DEGENERATE["omega"], cases.NEAR_DEGENERATE["lam"], cases.NEAR_DEGENERATE["adot"]])
    assert np.allclose(base + np.round(d, 4), nd, atol=1e-12)
