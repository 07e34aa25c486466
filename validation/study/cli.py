"""``liegauge study``: the command line of the study (:func:`validation.study.run_study`).

Exit status: 0 when the study ran and at least one task (or long-time run) succeeded (failed ones
are counted in the last line and listed in report.md); 1 when every task and long-time run failed,
or an output could not be written
(the message says what is kept); 2 when the command was refused before running (a bad argument or
config, a folder held by another study or another run).
"""

from __future__ import annotations

import sys

from .. import _io, engine
from ..stability import StabilityError
from .config import DEFAULT_CONFIG, ConfigError, load_config
from .tasks import run_study


def add_parser(sub):
    p = sub.add_parser(
        "study",
        help="compare integrators: cases x methods x step sizes against the reference library",
        description="Run a study (default: the quick study, validation/configs/quick.toml) and write "
        "tasks.csv, results.csv, results.h5, summary.json, report.md and PNG plots to --out.",
        epilog="Exit status: 0 if at least one task succeeded (the failed ones are counted and listed in "
        "report.md), 1 if every task failed or an output could not be written, 2 if refused before running.",
    )
    p.add_argument("--config", help="study config (TOML); see validation/configs/ and `validation.study` docs")
    p.add_argument("--quick", action="store_true", help="the quick study (the default)")
    p.add_argument("--out", default="out/study",
                   help="output folder (default out/study); a running study holds --out/.lock, so a second "
                   "study on the same folder is refused")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", help="dask.distributed scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--resume", action="store_true",
                   help="reuse the finished tasks in --out even if it holds a different study")
    p.add_argument("--force", action="store_true",
                   help="start over: once the new config is checked, the previous results in --out are moved "
                   "into --out/previous-<timestamp>/ (nothing is deleted)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)
    return p


def main(args):
    try:
        if args.config and args.quick:
            raise ConfigError("--quick and --config exclude each other (--quick is the default config)")
        if args.workers is not None and args.workers < 1:
            raise ConfigError(f"--workers must be >= 1; got {args.workers}")
        if args.scheduler is not None:
            try:
                engine.check_scheduler_address(args.scheduler)
            except ValueError as e:
                raise ConfigError(str(e)) from None
        path = args.config or DEFAULT_CONFIG
        cfg = load_config(path)
        res = run_study(cfg, args.out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                        force=args.force, progress=not args.no_progress, config_path=path)
    except (ConfigError, StabilityError, _io.Locked) as e:
        print(f"liegauge study: error: {e}", file=sys.stderr)
        return 2
    except _io.OutputError as e:  # a full disk, an unwritable --out: the message says what is kept
        print(f"liegauge study: error: {e}", file=sys.stderr)
        return 1
    except RuntimeError as e:  # e.g. an unreachable dask scheduler
        print(f"liegauge study: error: {e}", file=sys.stderr)
        return 2
    n = len(res["records"])
    n_fail = sum(r["status"] != "success" for r in res["records"])
    n_long, n_long_bad = res.get("longtime_runs", 0), res.get("longtime_incomplete", 0)
    long = f"; {n_long} long-time runs, {n_long_bad} incomplete" if n_long else ""
    print(f"study {cfg['name']!r}: {n} tasks ({res['n_run']} run in {res['wall_time']:.1f} s, "
          f"{res['n_reused']} reused; {n_fail} of {n} failed{long}); report: {res['report']}")
    if n + n_long and n_fail + n_long_bad == n + n_long:
        what = f"{n} tasks" + (f" and {n_long} long-time runs" if n_long else "")
        print(f"liegauge study: error: every one of the {what} failed (their statuses and messages are in "
              f"{res['report']}, section 'Failed tasks')", file=sys.stderr)
        return 1
    return 0
