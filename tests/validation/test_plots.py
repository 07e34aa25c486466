"""Tests of the study's plots (validation/plots.py) and of the study's timing loop
(validation/study/tasks.py ``run_task``).

The plots are drawn from small hand-made analysis rows (the shapes ``validation.study.report.analyse``
returns) that contain exact zeros — an error kept to the last bit, as a Casimir of a splitting method
is — so every property below is checked on a case where the old drawing (zeros at a floor of 1e-18,
legends at ``loc="best"`` over the data) would fail.  The figures are caught on their way to
``plots._save``; the properties are geometry of the drawn figure, so they need no tolerance.
"""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from test_study_fakes import FakeBackend
from validation import plots, study
from validation.study import tasks as T

CASE = "rigid_asymmetric"


def _conv_rows():
    """Two fixed-step methods and one adaptive one.  Exact zeros: RKMK4's error (and so its energy
    error) at the smallest h, DOP853's energy error at the smallest tolerance."""
    hs = [0.1, 0.05, 0.025, 0.0125]
    rows = []
    for m, p, errs in (("Strang", 2, [1e-2 * (h / 0.1) ** 2 for h in hs]),
                       ("RKMK4", 4, [1e-4, 6.25e-6, 3.9e-7, 0.0])):
        rows.append({"experiment": "conv", "method": m, "adaptive": False, "order_declared": p,
                     "order_fitted": float(p), "fit_h_min": 0.025, "fit_h_max": 0.1, "error_key": "R+L",
                     "points": [{"h": h, "error": e, "cpu_time": 1e-3 / h * 1e-2, "energy": e / 10,
                                 "casimir": 0.0} for h, e in zip(hs, errs)]})
    rows.append({"experiment": "conv", "method": "DOP853", "adaptive": True, "order_declared": 8,
                 "order_fitted": float("nan"), "fit_h_min": float("nan"), "fit_h_max": float("nan"),
                 "error_key": "R+L",
                 "points": [{"tol": tol, "error": tol * 3, "cpu_time": 1e-3 * (1e-6 / tol) ** 0.125,
                             "energy": 0.0 if tol < 1e-11 else tol, "casimir": tol} for tol in (1e-6, 1e-9, 1e-12)]})
    return rows


def _long_rows():
    """Strang's Casimir error is exactly 0 at its first two samples (kept to the last bit early on)."""
    t = np.geomspace(0.1, 100.0, 12)
    fit = {"slope": 0.5, "t_from": 1.0, "t_to": 100.0, "intercept": -15.0}
    return [
        {"experiment": "long", "method": "Strang", "setting": "h", "series": [
            {"setting": 0.1, "t": t.tolist(), "energy": (1e-6 * np.ones_like(t)).tolist(),
             "casimir": np.concatenate([[0.0, 0.0], 1e-16 * np.sqrt(t[2:])]).tolist(),
             "energy_fit": dict(fit, slope=0.0), "casimir_fit": fit}]},
        {"experiment": "long", "method": "RK4", "setting": "h", "series": [
            {"setting": 0.1, "t": t.tolist(), "energy": (1e-8 * t).tolist(), "casimir": (1e-9 * t).tolist(),
             "energy_fit": dict(fit, slope=1.0), "casimir_fit": dict(fit, slope=1.0)}]},
    ]


EXPS = [
    {"name": "conv", "kind": "convergence", "case": CASE, "t_end": 20.0, "methods": ["Strang", "RKMK4", "DOP853"],
     "h": [0.1, 0.05, 0.025, 0.0125]},
    {"name": "long", "kind": "long", "case": CASE, "t_end": 100.0, "methods": ["Strang", "RK4"], "h": [0.1],
     "ensemble": 4},
]
#: the exact zeros in the rows above, per figure kind: (panel index, x values)
ZEROS = {"convergence": [(0, [0.0125])],
         "work_precision": [(0, [1e-3 / 0.0125 * 1e-2]), (1, [1e-3 / 0.0125 * 1e-2, 1e-3 * (1e-6 / 1e-12) ** 0.125])],
         "long": [(0, []), (1, list(np.geomspace(0.1, 100.0, 12)[:2]))]}


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    """{kind: (figure, info dict)} for the three study figures drawn from the rows above."""
    out = tmp_path_factory.mktemp("plots")
    figs = []
    save = plots._save
    mp = pytest.MonkeyPatch()
    mp.setattr(plots, "_save", lambda fig, path: (figs.append(fig), save(fig, path))[1])
    try:
        infos = plots.study_plots({"convergence": _conv_rows(), "long": _long_rows()}, EXPS, out)
    finally:
        mp.undo()
    assert len(figs) == len(infos) == 3
    return {info["kind"]: (fig, info) for fig, info in zip(figs, infos)}


def _overlap(a, b):
    """Whether two display-space boxes share interior points (touching edges do not count)."""
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


@pytest.mark.parametrize("kind", ["convergence", "work_precision", "long"])
def test_legends_lie_outside_every_data_area_and_inside_the_figure(drawn, kind):
    fig, info = drawn[kind]
    r = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert legends, "no legend drawn"
    for leg in legends:
        box = leg.get_window_extent(r)
        for ax in fig.axes:
            assert not _overlap(box, ax.bbox), f"{kind}: legend over the data area of {ax.get_title()!r}"
        assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1 and fig.bbox.y0 <= box.y0 and box.y1 <= fig.bbox.y1, \
            f"{kind}: legend clipped by the figure edge"
    # nothing else clipped either: the tight box of everything drawn lies inside the figure (inches)
    tight = fig.get_tightbbox(r)
    w, h = fig.get_size_inches()
    assert tight.x0 >= 0 and tight.y0 >= 0 and tight.x1 <= w and tight.y1 <= h, (kind, tight, (w, h))
    legends_text = " ".join(t.get_text() for leg in legends for t in leg.get_texts())
    assert plots.ZERO_LABEL in legends_text, "the legend does not explain the exact-zero markers"


@pytest.mark.parametrize("kind", ["convergence", "work_precision", "long"])
def test_every_panel_title_names_the_case(drawn, kind):
    fig, info = drawn[kind]
    for ax in fig.axes:
        assert CASE in ax.get_title(), (kind, ax.get_title())


@pytest.mark.parametrize("kind", ["convergence", "work_precision", "long"])
def test_exact_zeros_are_marks_on_the_edge_not_data_points(drawn, kind):
    """No data line holds a point at or below 0 or at a made-up floor: the lowest finite value of every
    line is a value of the input that is > 0.  The zeros are "0" marks at y = ZERO_Y in axes coordinates,
    at the x of each zero, and the caption counts them."""
    fig, info = drawn[kind]
    n_zero = 0
    for i, ax in enumerate(fig.axes):
        marks = [ln for ln in ax.get_lines() if ln.get_gid() == plots.ZERO_GID]
        data = [ln for ln in ax.get_lines() if ln.get_gid() != plots.ZERO_GID]
        for ln in data:
            y = np.asarray(ln.get_ydata(), dtype=float)
            assert np.all(y[np.isfinite(y)] > 1e-17), (kind, ln.get_label(), y)  # the inputs' smallest is 1e-16
        xs = sorted(float(x) for ln in marks for x in ln.get_xdata())
        want = dict(ZEROS[kind])[i]
        assert len(xs) == len(want) and np.allclose(xs, sorted(want), rtol=1e-12), (kind, i, xs, want)
        for ln in marks:
            assert np.all(np.asarray(ln.get_ydata()) == plots.ZERO_Y)
            # drawn in axes coordinates: y = ZERO_Y lands just above the bottom edge whatever the y limits
            _, y_disp = ln.get_transform().transform((float(ln.get_xdata()[0]), plots.ZERO_Y))
            assert ax.bbox.y0 <= y_disp <= ax.bbox.y0 + 0.05 * ax.bbox.height
        n_zero += len(xs)
    assert f" {n_zero} exact zeros " in info["caption"]


def test_a_zero_free_plot_has_no_zero_entry(tmp_path):
    rows = [r for r in _conv_rows() if r["method"] == "Strang"]
    figs = []
    save = plots._save
    mp = pytest.MonkeyPatch()
    mp.setattr(plots, "_save", lambda fig, path: (figs.append(fig), save(fig, path))[1])
    try:
        info = plots.convergence_plot(EXPS[0], rows, plots._style(["Strang"]), tmp_path / "c.png")
    finally:
        mp.undo()
    texts = [t.get_text() for t in figs[0].axes[0].get_legend().get_texts()]
    assert plots.ZERO_LABEL not in texts and "exact zeros" not in info["caption"]
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


# -- the timing loop of run_task --------------------------------------------------------------------
def _spec(repeats):
    cfg = study.parse_config({"name": "timing", "timing_repeats": repeats, "experiment": [
        {"kind": "convergence", "case": "rigid", "methods": ["FRK4"], "h": [0.1], "n_samples": 4}]})
    tasks, _ = study.plan(cfg, FakeBackend())
    assert len(tasks) == 1
    return tasks[0]["spec"]


class _Clock:
    """A stand-in for the ``time`` module of validation.study.tasks whose clocks move only inside
    solve calls, by a set duration per call.  The durations are powers of 2 (exact in binary), so
    every sum and mean below is exact and the test needs no tolerance."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        return self.now

    def process_time(self):
        return self.now / 2  # a CPU time unlike the wall time, to see both are averaged per run


class _ClockedBackend(FakeBackend):
    """Call i of solve lasts ``schedule[i]`` seconds of the fake clock (and returns the solution of the
    first call, which is the same every time: the fake methods are deterministic)."""

    def __init__(self, clock, schedule):
        super().__init__()
        self.clock, self.schedule, self.calls, self.sol = clock, list(schedule), 0, None

    def solve(self, *a, **kw):
        self.clock.now += self.schedule[self.calls]
        self.calls += 1
        if self.sol is None:
            self.sol = super().solve(*a, **kw)
        return self.sol


def test_timing_is_the_mean_of_a_batch_of_at_least_min_timing_and_the_fastest_batch_is_kept(monkeypatch):
    """Three batches whose runs last 2⁻⁸, 2⁻⁹ and 2⁻⁷ s (fake clock, about 4, 2 and 8 ms): a correct
    loop repeats each run ceil(MIN_TIMING / d) times back to back, so the schedule below lines up
    with its batches; the recorded time of a run is the fastest batch's mean, 2⁻⁹ s, and the CPU
    time is averaged the same way.  A loop that stopped a batch early, timed one run, or kept the
    last or the mean batch would record another value or call solve a different number of times."""
    spec = _spec(3)
    clock = _Clock()
    monkeypatch.setattr(T, "time", types.SimpleNamespace(perf_counter=clock.perf_counter,
                                                         process_time=clock.process_time))
    monkeypatch.setattr(T, "_WARM", {(spec["case"], spec["method"], 1, None)})  # no warm-up call
    durations = [2.0**-8, 2.0**-9, 2.0**-7]
    counts = [math.ceil(T.MIN_TIMING / d) for d in durations]
    assert all(n >= 2 for n in counts)  # MIN_TIMING is long enough that these short runs are repeated
    schedule = [d for d, n in zip(durations, counts) for _ in range(n)]
    be = _ClockedBackend(clock, schedule + [1.0])  # a call past the schedule would take 1 s and show
    rec = T.run_task(spec, be)
    assert rec["status"] == "success"
    assert be.calls == len(schedule)
    assert rec["wall_time"] == 2.0**-9
    assert rec["cpu_time"] == 2.0**-10


@pytest.mark.parametrize("factor, n_calls", [(2.5, 2), (4.0, 1)])
def test_long_runs_stop_once_the_timing_has_lasted_repeats_times_min_timing(monkeypatch, factor, n_calls):
    """timing_repeats = 3: a run of 2.5 MIN_TIMING fills a batch alone and is run twice (2.5 < 3 after
    the first, 5 >= 3 after the second); a run of 4 MIN_TIMING once.  The record is that run's time."""
    spec = _spec(3)
    clock = _Clock()
    monkeypatch.setattr(T, "time", types.SimpleNamespace(perf_counter=clock.perf_counter,
                                                         process_time=clock.process_time))
    monkeypatch.setattr(T, "_WARM", {(spec["case"], spec["method"], 1, None)})
    d = factor * T.MIN_TIMING
    be = _ClockedBackend(clock, [d] * n_calls + [100.0])
    rec = T.run_task(spec, be)
    assert be.calls == n_calls
    assert rec["wall_time"] == pytest.approx(d, rel=1e-12)  # 1e-12: differences of sums of the fake clock


def _counting(delay=0.0):
    calls = []

    class Counting(FakeBackend):
        def solve(self, *a, **kw):
            calls.append(1)
            return super().solve(*a, **kw)

    return Counting(delay=delay), calls


def test_a_real_batch_of_a_sleeping_run_lasts_at_least_min_timing(monkeypatch):
    """With the real clock: a solve that sleeps d = 10 ms is timed at ≥ d per run (sleep sleeps at
    least d), and the n runs of the batch lasted n × (time per run) ≥ MIN_TIMING; since every run
    lasts ≥ d, the batch stops by ceil(MIN_TIMING / d) runs."""
    d = 0.01
    spec = _spec(1)
    monkeypatch.setattr(T, "_WARM", set())
    be, calls = _counting(delay=d)
    rec = T.run_task(spec, be)
    n = len(calls) - 1  # minus the warm-up call
    assert rec["status"] == "success"
    assert rec["wall_time"] >= d
    assert n >= 1 and n * rec["wall_time"] >= T.MIN_TIMING * (1 - 1e-12)  # 1e-12: the rounding of batch / n * n
    assert n <= math.ceil(T.MIN_TIMING / d)


def test_a_failing_run_is_timed_once(monkeypatch):
    """A run that ends in a failure status is not repeated: its time is no cost to compare."""
    cfg = study.parse_config({"name": "timing", "timing_repeats": 3, "experiment": [
        {"kind": "convergence", "case": "rigid", "methods": ["FDiverge"], "h": [0.1], "n_samples": 4}]})
    tasks, _ = study.plan(cfg, FakeBackend())
    monkeypatch.setattr(T, "_WARM", set())
    be, calls = _counting()
    rec = T.run_task(tasks[0]["spec"], be)
    assert rec["status"] == "diverged"
    assert len(calls) == 2  # the warm-up call and one timed run
