"""The long-time work–precision experiment (issue 12): the growth-law fit and extrapolation
(validation.analysis), the Pareto frontier, the config checks, and the study kind
``longtime`` (validation.study.longtime) on the fake backends of test_study_fakes: chunked runs
that resume, the cheapest-method table, heyoka's compile time kept out of the timing."""

from __future__ import annotations

import numpy as np
import pytest

from validation import analysis

# log-spaced sample times, 10 per decade over 1e-1..1e4 (what the experiment records)
T = np.geomspace(0.1, 1e4, 51)


# -- growth laws ---------------------------------------------------------------------------------
def _noise(seed, n, amp):
    """Multiplicative noise in [1, 1 + amp] (seeded)."""
    return 1.0 + amp * np.random.default_rng(seed).random(n)


@pytest.mark.parametrize("law, power", [("bounded", 0.0), ("sqrt", 0.5), ("linear", 1.0)])
def test_growth_law_picks_the_law_of_synthetic_errors_and_extrapolates_within_a_factor(law, power):
    """err = c·t^p·(1 + 0.2 u), u ~ U(0, 1), plus for the bounded law an oscillation: the fit must
    name the law and extrapolate from t ≤ 1e4 to 1e8 within a factor 1.5 of the noise-free c·t^p.
    Why 1.5: the envelope (running max) of a noise factor in [1, 1.2] lies within 1.2 of c·t^p·1.2,
    and the fitted c within 1.2 of that: 1.2² = 1.44 < 1.5."""
    c = 3e-7
    err = c * T**power * _noise(7, T.size, 0.2)
    if law == "bounded":
        err = err * (0.5 + 0.5 * np.abs(np.sin(T)))  # a bounded oscillation below c·1.2
    fit = analysis.fit_growth_law(T, err)
    assert fit["law"] == law, fit["residuals"]
    assert fit["power"] == power
    truth = c * 1e8**power
    got = analysis.extrapolate_error(fit, 1e8)
    assert truth / 1.5 < got < truth * 1.5


def test_growth_law_of_a_random_walk_is_sqrt():
    """Brouwer's law for real: the running max of |W(n)| of a Gaussian random walk (sampled at
    log-spaced n up to 1e6) grows like √n; the fit must say 'sqrt', not 'bounded' or 'linear'
    (seeded, so the test is deterministic; seeds 0..4 all give sqrt)."""
    n = np.unique(np.geomspace(1, 1e6, 61).astype(int))
    for seed in range(5):
        w = np.cumsum(np.random.default_rng(seed).standard_normal(int(n[-1])))
        fit = analysis.fit_growth_law(n, 1e-16 * np.abs(w[n - 1]))
        assert fit["law"] == "sqrt", (seed, fit["residuals"])


def test_growth_law_edge_cases():
    """Too few usable points: no law (nan extrapolation); all exactly zero: 'exact' (0 at any
    horizon); a bounded law never extrapolates below the error already seen."""
    fit = analysis.fit_growth_law([1.0, 2.0], [1e-3, 2e-3])
    assert fit["law"] is None and np.isnan(analysis.extrapolate_error(fit, 1e6))
    fit = analysis.fit_growth_law(T, np.zeros_like(T))
    assert fit["law"] == "exact" and analysis.extrapolate_error(fit, 1e8) == 0.0
    err = np.full_like(T, 1e-6)
    err[-1] = 2e-6  # the last sample is the largest: the extrapolation keeps it
    fit = analysis.fit_growth_law(T, err)
    assert fit["law"] == "bounded"
    assert analysis.extrapolate_error(fit, 1e8) == 2e-6
    with pytest.raises(ValueError, match="horizon"):
        analysis.extrapolate_error(fit, 0.0)


def test_pareto_front():
    """Hand-made points: (1, 1e-3), (2, 1e-6), (3, 1e-5) dominated by (2, 1e-6), (4, 1e-9),
    (5, 1e-9) dominated by (4, 1e-9), a nan error and a zero cost are never on the frontier."""
    cost = [3.0, 1.0, 4.0, 2.0, 5.0, 0.5, 0.0]
    err = [1e-5, 1e-3, 1e-9, 1e-6, 1e-9, np.nan, 1e-12]
    assert analysis.pareto_front(cost, err).tolist() == [1, 3, 2]


# -- the catalogue case --------------------------------------------------------------------------
def test_harmonic_polytrope_case_is_the_benchmark_problem():
    """The catalogue case rebuilds validation.benchmarks.run.riemann_polytrope_system exactly
    (same potential, same initial state bit for bit), and starts off every chart singularity."""
    from validation import cases
    from validation.benchmarks.run import riemann_polytrope_system

    case = cases.get("riemann_harmonic_polytrope")
    model, y0, (k, kappa, gamma) = riemann_polytrope_system()
    assert repr(case.make_model().potential) == repr(model.potential)
    assert np.array_equal(case.initial_state(), y0)
    a = case.make_model().axes(y0)
    assert min(abs(a[0] - a[1]), abs(a[1] - a[2]), abs(a[0] - a[2])) > 0.2


# -- the study kind on the fake backends ---------------------------------------------------------
import json  # noqa: E402
import time  # noqa: E402

from scipy.integrate import solve_ivp  # noqa: E402
from test_study_fakes import FakeBackend  # noqa: E402

from validation.study import ConfigError, parse_config, run_study  # noqa: E402
from validation.study import longtime  # noqa: E402


class FakeHeyoka:
    """A stand-in for a built heyoka integrator: scipy DOP853 at rtol = atol = tol on the flattened
    ODE; its 'heyoka state' is the model state."""

    def __init__(self, model, tol):
        self.model, self.tol = model, tol

    def state0(self, y0):
        return np.asarray(y0, dtype=float)

    def advance(self, state, t0, times):
        times = np.asarray(times, dtype=float)
        s = solve_ivp(self.model.flat_rhs, (t0, float(times[-1])), state, method="DOP853", t_eval=times,
                      rtol=self.tol, atol=self.tol)
        return s.y.T, int(s.t.size)

    def model_states(self, Y):
        return np.asarray(Y, dtype=float)


class LongBackend(FakeBackend):
    """FakeBackend plus a fake heyoka whose build (the 'compilation') sleeps ``build_delay`` s and
    is logged to ``builds_file``."""

    def __init__(self, build_delay=0.0, builds_file=None, **kw):
        super().__init__(**kw)
        self.build_delay, self.builds_file = build_delay, builds_file

    def heyoka_build(self, case, tol, cold=False):
        if self.builds_file:
            with open(self.builds_file, "a") as f:
                f.write(f"{tol!r} cold={cold}\n")
        time.sleep(self.build_delay)
        return FakeHeyoka(case.model, tol)


def _cfg(**over):
    ex = {"kind": "longtime", "case": "rigid", "methods": ["FStrang", "FRK4", "heyoka"], "h": [0.1], "tol": [1e-8],
          "t_end": 40.0, "chunk": 10.0, "t_min": 0.1, "samples_per_decade": 5, "ref_t_end": 10.0,
          "min_batch": 0.005, "horizons": [1e4], "targets": [1e-3, 1e-8]}
    ex.update(over)
    return parse_config({"name": "lt", "timing_repeats": 2, "experiment": [ex]})


def _records(path):
    return [json.loads(line) for line in open(path) if line.strip()]


def test_longtime_study_runs_chunks_and_reports(tmp_path):
    """An uninterrupted run on the fakes: 4 chunks per run, each recorded once with its end state
    and the maxima so far (non-decreasing); the report has the section, the target table and the
    two figures.  FStrang keeps the Casimir |L|² to round-off (1e-14: 50 eps over 400 steps, as in
    test_study_fakes) while FRK4 does not."""
    res = run_study(_cfg(), tmp_path, workers=1, backend=LongBackend(), progress=False)
    recs = [r for r in _records(tmp_path / "tasks.jsonl") if isinstance(r.get("spec"), dict) and "chunk" in r["spec"]]
    keys = [r["key"] for r in recs]
    assert len(keys) == len(set(keys)) == 3 * 4
    for r in recs:
        assert r["status"] == "success" and len(r["state"]) == 12
    (an,) = res["analysis"]["longtime"]
    rows = {r["method"]: r for r in an["rows"]}
    assert all(r["complete"] and r["t_reached"] == 40.0 and r["cost"] > 0 for r in rows.values())
    assert rows["FStrang"]["metrics"]["casimir"]["max"] < 1e-14 < rows["FRK4"]["metrics"]["casimir"]["max"]
    for m in rows:  # the maxima so far never decrease from chunk to chunk
        chunks = sorted((r for r in recs if r["spec"]["run"]["method"] == m), key=lambda r: r["spec"]["chunk"])
        for a, b in zip(chunks, chunks[1:]):
            assert all(b["max"][k] >= a["max"][k] for k in a["max"])
    assert rows["FStrang"]["metrics"]["global"]["key"] == "R+L"
    text = (tmp_path / "report.md").read_text()
    assert "## Long-time work–precision: rigid:longtime" in text and "Cheapest to an energy-error target" in text
    assert (tmp_path / "longtime_pareto_rigid_longtime.png").stat().st_size > 0
    assert (tmp_path / "longtime_growth_rigid_longtime.png").stat().st_size > 0
    assert "longtime" in json.loads((tmp_path / "summary.json").read_text())


def _chunk_records(path):
    return [r for r in _records(path) if isinstance(r.get("spec"), dict) and "chunk" in r["spec"]]


def test_longtime_interrupted_study_resumes_without_redoing_chunks(tmp_path):
    """chunk_limit = 2 stops every run after 2 of its 4 chunks (as a kill would, but at a known
    place): Interrupted, the 2 chunks of each run are in tasks.jsonl.  The same study run again
    continues each run from its last chunk: every chunk is recorded exactly once (a redone chunk
    would append a second record), the first call's chunk records are untouched, and the end
    states and error histories equal, bit for bit, those of an uninterrupted study (the chunks
    are fixed by the spec, the fake methods are deterministic)."""
    cfg = _cfg()
    a, b = tmp_path / "a", tmp_path / "b"
    with pytest.raises(longtime.Interrupted):
        run_study(cfg, a, workers=1, backend=LongBackend(), progress=False, chunk_limit=2)
    first = _chunk_records(a / "tasks.jsonl")
    assert sorted(r["spec"]["chunk"] for r in first) == [0, 0, 0, 1, 1, 1]
    run_study(cfg, a, workers=1, backend=LongBackend(), progress=False)
    resumed = _chunk_records(a / "tasks.jsonl")
    assert len(resumed) == len({r["key"] for r in resumed}) == 12
    assert resumed[: len(first)] == first  # appended after, never rewritten
    run_study(cfg, b, workers=1, backend=LongBackend(), progress=False)
    whole = {r["key"]: r for r in _chunk_records(b / "tasks.jsonl")}
    for r in resumed:
        w = whole[r["key"]]
        assert r["state"] == w["state"] and r["errors"] == w["errors"] and r["max"] == w["max"]


def test_longtime_run_extended_to_a_longer_t_end_reuses_its_chunks(tmp_path):
    """A study run to t_end = 40, then the same with t_end = 60 (same chunks of 10): the 4
    chunks of every run are reused (recorded once), 2 more are appended, and the extended run
    equals, bit for bit, a fresh run to 60 (the sample grid t_min·10^(k/spd) and the chunk
    boundaries do not depend on t_end)."""
    a, b = tmp_path / "a", tmp_path / "b"
    run_study(_cfg(), a, workers=1, backend=LongBackend(), progress=False)
    short = {r["key"] for r in _chunk_records(a / "tasks.jsonl")}
    run_study(_cfg(t_end=60.0), a, workers=1, backend=LongBackend(), progress=False, resume=True)
    longer = _chunk_records(a / "tasks.jsonl")
    assert len(longer) == len({r["key"] for r in longer}) == 3 * 6 and short <= {r["key"] for r in longer}
    run_study(_cfg(t_end=60.0), b, workers=1, backend=LongBackend(), progress=False)
    fresh = {r["key"]: r for r in _chunk_records(b / "tasks.jsonl")}
    assert set(fresh) == {r["key"] for r in longer}
    for r in longer:
        assert r["state"] == fresh[r["key"]]["state"] and r["errors"] == fresh[r["key"]]["errors"]


@pytest.mark.fault("study longtime", "a run diverges in its first chunk (FDiverge: |L| grows past 1.0001)",
                   "recorded with its status; no extrapolation, not in the tables; not rerun on resume")
def test_longtime_failing_run_is_recorded_and_left_out(tmp_path):
    cfg = _cfg(methods=["FStrang", "FDiverge"])
    res = run_study(cfg, tmp_path, workers=1, backend=LongBackend(), progress=False)
    rows = {r["method"]: r for r in res["analysis"]["longtime"][0]["rows"]}
    bad = rows["FDiverge"]
    assert bad["status"] == "diverged" and not bad["complete"] and "1.0001" in bad["message"]
    energy = bad["metrics"].get("energy", {"at": {}})  # absent when it failed before its first sample
    assert all(np.isnan(v) for v in energy["at"].values())
    for t in res["analysis"]["longtime"][0]["tables"]:
        assert all(c["method"] != "FDiverge" for c in t["ranking"]) and "FDiverge" in t["never"]
    assert "FDiverge — stopped at t = " in (tmp_path / "report.md").read_text()
    assert res["longtime_runs"] == 2 and res["longtime_incomplete"] == 1
    n = len(_records(tmp_path / "tasks.jsonl"))
    run_study(cfg, tmp_path, workers=1, backend=LongBackend(), progress=False)
    assert len(_records(tmp_path / "tasks.jsonl")) == n  # a failed run is finished: not run again


def test_longtime_chunks_run_on_a_process_pool(tmp_path):
    """With 2 worker processes the workers append their chunk records themselves (the study's
    task store): all 4 chunks of each of the 2 runs are recorded once, and a second call reuses
    them all (no run or timing task left to do: the records do not grow)."""
    cfg = _cfg(methods=["FStrang", "FRK4"])
    run_study(cfg, tmp_path, workers=2, backend=LongBackend(), progress=False)
    recs = _chunk_records(tmp_path / "tasks.jsonl")
    assert len(recs) == len({r["key"] for r in recs}) == 8
    n = len(_records(tmp_path / "tasks.jsonl"))
    run_study(cfg, tmp_path, workers=2, backend=LongBackend(), progress=False)
    assert len(_records(tmp_path / "tasks.jsonl")) == n


def test_heyoka_build_is_outside_the_timing(tmp_path):
    """The fake heyoka's build sleeps 1 s (its 'LLVM compilation'); the timing task must build
    each tolerance's integrator once (cold: heyoka's caches off, what a first run pays), report
    that time apart (≥ 1 s), and time batches that do not contain it: every batch lasts less than
    0.5 s (a batch grows only until it passes min_batch = 0.005 s; 0.5 s leaves 100× for a loaded
    machine), and every cost is the fastest of ``repeats`` batches over the span."""
    builds = tmp_path / "builds.txt"
    be = LongBackend(build_delay=1.0, builds_file=str(builds))
    payload = {"kind": "longtime-timing", "case": "rigid", "repeats": 3, "min_batch": 0.005, "max_steps": 10**6,
               "runs": [{"method": "heyoka", "tol": 1e-6}, {"method": "FStrang", "h": 0.1},
                        {"method": "heyoka", "tol": 1e-9}]}
    rec = longtime.time_runs(payload, be)
    # one build per tolerance, in the order of the runs, asking for a compilation without caches
    assert builds.read_text().splitlines() == ["1e-06 cold=True", "1e-09 cold=True"]
    assert [c["tol"] for c in rec["compile"]] == [1e-6, 1e-9]
    assert all(c["seconds"] >= 1.0 for c in rec["compile"])
    for c in rec["costs"]:
        assert c["status"] == "success" and len(c["walls"]) == 3
        assert max(c["walls"]) < 0.5 and c["cost"] > 0
        assert c["cost"] == pytest.approx(min(c["walls"]) / c["span"])


def test_time_runs_interleaves_the_methods(tmp_path, monkeypatch):
    """The repeats go round-robin over the methods (A B A B ...), not A A B B: the order of the
    timed batches, recorded through the timer hook, alternates."""
    order = []
    real = longtime._timed

    def spy(fn, span):
        order.append(id(fn))
        return real(fn, span)

    monkeypatch.setattr(longtime, "_timed", spy)
    payload = {"kind": "longtime-timing", "case": "rigid", "repeats": 3, "min_batch": 0.005, "max_steps": 10**6,
               "runs": [{"method": "FStrang", "h": 0.1}, {"method": "FRK4", "h": 0.1}]}
    longtime.time_runs(payload, LongBackend())
    a, b = order[-6], order[-5]  # the last 6 batches are the 3 rounds
    assert a != b and order[-6:] == [a, b, a, b, a, b]


def _row(method, value, cost, at):
    setting = "tol" if method == "heyoka" else "h"
    return {"method": method, "setting": setting, "value": value, "cost": cost,
            "metrics": {"energy": {"at": {"1000000.0": at}}}}


def test_target_table_picks_the_cheapest_and_the_ratio_to_the_next():
    """Hand-made rows with known costs (s per unit time) and extrapolated energy errors at 1e6:
    target 1e-3 is met by Strang h=0.1 (2e-6 s), Strang h=0.05 (4e-6), Yoshida4 (5e-6) and
    heyoka 1e-6 (1.6e-5): cheapest Strang h=0.1, next other method Yoshida4 (ratio 2.5), heyoka
    8× the cheapest.  Target 1e-8 only by heyoka 1e-12 (3e-5) and Yoshida4 h=0.05 (6e-5): heyoka
    wins, ratio 2.  Target 1e-14: nobody."""
    rows = [_row("Strang", 0.1, 2e-6, 1e-4), _row("Strang", 0.05, 4e-6, 2e-5), _row("Yoshida4", 0.1, 5e-6, 1e-6),
            _row("Yoshida4", 0.05, 6e-5, 5e-9), _row("heyoka", 1e-6, 1.6e-5, 8e-4), _row("heyoka", 1e-12, 3e-5, 1e-9),
            _row("RKMK4", 0.1, 1e-6, 0.5), _row("DOP853", 1e-8, float("nan"), 1e-10)]
    t = longtime.cheapest_table(rows, 1e6, 1e-3)
    assert (t["cheapest"]["method"], t["cheapest"]["value"]) == ("Strang", 0.1)
    assert t["next"]["method"] == "Yoshida4" and t["ratio"] == pytest.approx(2.5)
    assert t["heyoka"]["value"] == 1e-6 and t["heyoka_ratio"] == pytest.approx(8.0)
    assert t["never"] == ["DOP853", "RKMK4"]  # no cost (its timing failed) counts as not meeting it
    t = longtime.cheapest_table(rows, 1e6, 1e-8)
    assert t["cheapest"]["method"] == "heyoka" and t["next"]["method"] == "Yoshida4"
    assert t["ratio"] == pytest.approx(2.0) and t["heyoka_ratio"] == pytest.approx(0.5)
    t = longtime.cheapest_table(rows, 1e6, 1e-14)
    assert t["cheapest"] is None and np.isnan(t["ratio"])


# -- bad config inputs ---------------------------------------------------------------------------
@pytest.mark.fault("study config", "longtime: a key of another kind (ensemble) or of no kind",
                   "ConfigError naming the key and the kind")
def test_longtime_config_refuses_keys_of_other_kinds():
    with pytest.raises(ConfigError, match=r"experiment\[0\]\.'ensemble' does not apply to kind = 'longtime'"):
        _cfg(ensemble=2)
    with pytest.raises(ConfigError, match=r"unknown key experiment\[0\]\.'horizon'"):
        _cfg(horizon=[1e6])
    with pytest.raises(ConfigError, match=r"experiment\[0\]\.'horizons' does not apply to kind = 'convergence'"):
        parse_config({"name": "x", "experiment": [{"kind": "convergence", "case": "rigid", "methods": ["FRK4"],
                                                    "h": [0.1], "horizons": [1e6]}]})


@pytest.mark.fault("study config", "longtime: horizons <= 0", "ConfigError naming experiment[0].'horizons'")
@pytest.mark.parametrize("bad", [[0.0], [1e6, -1.0], []])
def test_longtime_config_refuses_bad_horizons(bad):
    with pytest.raises(ConfigError, match=r"key experiment\[0\]\.'horizons' must be a non-empty list of positive"):
        _cfg(horizons=bad)


@pytest.mark.fault("study config", "longtime: energy targets outside (0, 1)",
                   "ConfigError naming experiment[0].'targets'")
@pytest.mark.parametrize("bad", [[0.0], [1e-3, 1.0], [2.0]])
def test_longtime_config_refuses_bad_targets(bad):
    with pytest.raises(ConfigError, match=r"key experiment\[0\]\.'targets' must be a non-empty list of numbers in"):
        _cfg(targets=bad)


@pytest.mark.fault("study config", "longtime: a step longer than a chunk, a ref_t_end beyond the reference",
                   "ConfigError naming the key, before anything runs")
def test_longtime_plan_refuses_bad_chunks_and_reference_spans(tmp_path):
    with pytest.raises(ConfigError, match=r"experiment\[0\]\.h: h = 0.1 is longer than a chunk"):
        run_study(_cfg(chunk=0.05), tmp_path, workers=1, backend=LongBackend(), progress=False)
    with pytest.raises(ConfigError, match=r"experiment\[0\]\.ref_t_end: the reference of 'rigid' covers t <= 10"):
        run_study(_cfg(ref_t_end=20.0), tmp_path, workers=1, backend=LongBackend(), progress=False)
    assert not (tmp_path / "tasks.jsonl").exists()


@pytest.mark.slow
def test_longtime_real_small_run(tmp_path):
    """A real run (integrators, heyoka, the embedded real128 reference) of the self-gravitating
    polytrope to t = 200 in 2 chunks.  Bounds from the quick study's block (t ≤ 2000, h = 0.1,
    measured on this machine): Strang's energy error bounded at 1.4e-6 (here ≤ 1e-5: 7× margin),
    its Casimir error 4e-14 (≤ 1e-12: round-off, 25×); heyoka at tol 1e-12 has a global error of
    1.1e-11 against real128 over t ≤ 100 (≤ 1e-9: 100×) and its build time is reported apart."""
    cfg = parse_config({"name": "lt-real", "timing_repeats": 2, "experiment": [{
        "kind": "longtime", "case": "riemann_selfgravity_polytrope", "methods": ["Strang", "heyoka"], "h": [0.1],
        "tol": [1e-12], "t_end": 200.0, "chunk": 100.0, "t_min": 1.0, "min_batch": 0.05}]})
    res = run_study(cfg, tmp_path, workers=1, progress=False)
    (an,) = res["analysis"]["longtime"]
    rows = {r["method"]: r for r in an["rows"]}
    s, h = rows["Strang"], rows["heyoka"]
    assert s["complete"] and h["complete"] and s["cost"] > 0 and h["cost"] > 0
    assert s["metrics"]["energy"]["max"] <= 1e-5 and s["metrics"]["casimir"]["max"] <= 1e-12
    assert h["metrics"]["global"]["max"] <= 1e-9 and h["metrics"]["global"]["key"] == "xi"
    assert [c["tol"] for c in an["compile"]] == [1e-12]
