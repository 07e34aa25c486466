"""``liegauge study``: the integrator comparison study — cases × methods × step sizes (or
tolerances) against the reference library, with a report, plots and a summary (SPEC §6–§7).

A study is described by a TOML file (schema below; ``configs/quick.toml`` is the default).  It
is a list of *experiments*, each on one case:

* ``kind = "convergence"``: every method at every step size ``h`` (fixed-step methods) or
  tolerance ``tol`` (adaptive methods and ``heyoka``), over [0, t_end], sampled at ``n_samples``
  of the reference's own sample times; state errors come from ``validation.reference.score``.
  The fitted order (:func:`validation.analysis.fit_order`), the work–precision plot and the "fastest to a given
  energy error" table are built from these.
* ``kind = "long"``: one long run per method and setting, sampled at ``n_samples``
  logarithmically spaced times in [t_min, t_end]; only the invariants are measured (no reference
  needed), optionally as the RMS over an ensemble of perturbed initial conditions
  (:func:`validation.stability.perturb`).  These give the energy / Casimir error against t on
  log–log axes, with Brouwer's √t line for double precision.
* ``kind = "longtime"`` (issue 12, :mod:`.longtime`): long-time work–precision — every method and
  heyoka at a ladder of tolerances run to t_end ≥ 10⁴ in chunks (each chunk recorded in
  ``tasks.jsonl``, so a killed study resumes from its last chunk, and a larger t_end extends the
  runs), the cost per unit of simulated time from interleaved batches ≥ ``min_batch`` (heyoka's
  compilation outside the timing), the energy, Casimir, L_lab and Kelvin errors, the global error
  against a real128 reference on [0, ``ref_t_end``], each error's growth law (bounded, √t, t;
  :func:`validation.analysis.fit_growth_law`) extrapolated to the ``horizons``, the Pareto fronts,
  and, per energy-error target, the cheapest method and its ratio to the next.

``heyoka`` is a contender like any other method: a double-precision Taylor integration of the
case's heyoka reference model at the given tolerances, timed the same way.

Every (experiment, method, setting) is one task (a JSON spec, hashed by
:func:`validation.engine.task_key`).  Tasks run on a local process pool (``--workers``) or a
dask cluster (``--scheduler``); each finished task is appended to ``DIR/tasks.jsonl`` at once, so
an interrupted study, run again, only does the tasks that are missing.  A failing task
(divergence, chart singularity, an exception) is recorded with its status and message and the
study goes on; ``liegauge study`` exits 1 only when every task failed (else 0, with the count of
failed tasks in its last line).

Outputs are safe against kills, crowds and full disks (:mod:`validation._io`): a study holds an
exclusive lock on its folder (``DIR/.lock``) for the whole run, so a second study on the same
folder is refused with the holder's pid; every output (results.csv, tasks.csv, results.h5,
summary.json, report.md, the plots, study.json) replaces the old one atomically (unique temporary
file, fsync, rename); a line of ``tasks.jsonl`` torn by a kill is terminated before the next
record and skipped (and reported) when read.  The config is planned completely before anything in
the folder changes, and ``--force`` moves the previous study's files into
``DIR/previous-<timestamp>/`` — nothing is deleted.  A full disk stops the study with the file
and the reason named; the finished tasks stay in ``tasks.jsonl`` and the same command resumes.

Modules
-------
* :mod:`.config` — the TOML config: schema (documented there), validation of keys, types and
  names, the config hash;
* :mod:`.tasks` — the plan (the task list), running one task, running them all (local pool or
  dask) with the ``tasks.jsonl`` resume record: :func:`run_study`;
* :mod:`.report` — the report's numbers (:func:`analyse`: the fits come from
  :mod:`validation.analysis`) and the outputs (report.md, summary.json, csv, HDF5, plots);
* :mod:`.cli` — the ``liegauge study`` command.

The names below are re-exported so that ``validation.study.X`` keeps working.
"""

from __future__ import annotations

from ..analysis import EPS, MIN_LOCAL_SLOPE, ORDER_TOL, PLATEAU_FLOOR, SATURATION, fit_order
from .cli import add_parser, main
from .config import (
    CONFIG_DIR,
    CONVERGENCE_ONLY,
    DEFAULT_CONFIG,
    EXPERIMENT_SCHEMA,
    LONG_ONLY,
    TOP_SCHEMA,
    ConfigError,
    config_hash,
    load_config,
    parse_config,
)
from .report import analyse, tidy_rows, write_outputs, write_report
from .tasks import (
    AUTO_ERROR,
    HEYOKA,
    MIN_TIMING,
    TASK_VERSION,
    HeyokaFailure,
    Sampled,
    StudyBackend,
    integrate,
    plan,
    run_study,
    run_task,
)

__all__ = [
    "AUTO_ERROR", "CONFIG_DIR", "CONVERGENCE_ONLY", "DEFAULT_CONFIG", "EPS", "EXPERIMENT_SCHEMA", "HEYOKA",
    "LONG_ONLY", "MIN_LOCAL_SLOPE", "MIN_TIMING",
    "ORDER_TOL", "PLATEAU_FLOOR", "SATURATION", "TASK_VERSION", "TOP_SCHEMA", "ConfigError", "HeyokaFailure",
    "Sampled", "StudyBackend", "add_parser", "analyse", "config_hash", "fit_order", "integrate", "load_config",
    "main", "parse_config", "plan", "run_study", "run_task", "tidy_rows", "write_outputs", "write_report",
]
