"""The study's numbers and outputs: :func:`analyse` (fitted orders — by
:func:`validation.analysis.fit_order` — error maxima, fastest-to-target, long-run drift slopes),
and the files: tasks.csv, results.csv, results.h5, summary.json, report.md and the plots
(:mod:`validation.plots`).
"""

from __future__ import annotations

import json
import math
import pathlib
import time

import numpy as np

from .. import _io, plots, plots_longtime
from ..analysis import MIN_LOCAL_SLOPE, ORDER_TOL, PLATEAU_FLOOR, SATURATION, drift_fit, fit_order
from ..plots import fmt
from . import longtime
from .config import config_hash


# -- analysis ----------------------------------------------------------------------------------
def _casimir_max(rec):
    vals = [v for k, v in rec.get("max", {}).items() if k.startswith("casimir")]
    return max(vals) if vals else float("nan")


def analyse(records: list, exps: list, cfg: dict, longtime_results=None) -> dict:
    """Fitted orders, error maxima, fastest-to-target and long-run slopes (the report's numbers);
    ``longtime_results`` (validation.study.longtime.run_experiments) adds "longtime": one
    :func:`validation.study.longtime.analyse` per longtime experiment."""
    by_exp = {e["name"]: [] for e in exps}
    for r in records:
        by_exp.setdefault(r["experiment"], []).append(r)
    out = {"convergence": [], "long": [], "fastest": [], "summary": {}, "longtime": []}
    for ex in exps:
        if ex["kind"] == "longtime":
            if longtime_results and ex["name"] in longtime_results:
                out["longtime"].append(longtime.analyse(ex, longtime_results[ex["name"]]))
            continue
        recs = by_exp.get(ex["name"], [])
        for m in ex["methods"]:
            rs = [r for r in recs if r["spec"]["method"] == m]
            adaptive = ex["adaptive"][m]
            setting = "tol" if adaptive else "h"
            rs.sort(key=lambda r: -r["spec"][setting])
            ok = [r for r in rs if r["status"] == "success"]
            row = {"experiment": ex["name"], "kind": ex["kind"], "case": ex["case"], "method": m,
                   "setting": setting, "order_declared": ex["declared"][m], "adaptive": adaptive,
                   "t_end": ex["t_end"], "tasks": len(rs), "failed": len(rs) - len(ok),
                   "energy_error_max": _nanmax([r["max"].get("energy", np.nan) for r in ok]),
                   "casimir_error_max": _nanmax([_casimir_max(r) for r in ok]),
                   "wall_time": float(sum(r.get("wall_time", 0.0) for r in rs)),
                   "implementation": "/".join(sorted({r.get("implementation") or "?" for r in ok})) or "—",
                   "cpu_time": float(sum(r.get("cpu_time", 0.0) for r in rs)),
                   "failures": [f"{setting} = {r['spec'][setting]:g}: {r['status']}: {r['message']}"
                                for r in rs if r["status"] != "success"]}
            if ex["kind"] == "convergence":
                pts = [(r["spec"][setting], r.get("error", np.nan), r["cpu_time"], r["max"].get("energy", np.nan),
                        _casimir_max(r), r["steps"]) for r in ok]
                row["points"] = [dict(zip((setting, "error", "cpu_time", "energy", "casimir", "steps"), p))
                                 for p in pts]
                if not adaptive and pts:
                    fit = fit_order([p[0] for p in pts], [p[1] for p in pts])
                else:
                    fit = {"order": float("nan"), "h_min": float("nan"), "h_max": float("nan"), "points": 0}
                row.update(order_fitted=fit["order"], fit_h_min=fit["h_min"], fit_h_max=fit["h_max"],
                           fit_points=fit["points"])
                d = row["order_declared"]
                row["as_declared"] = bool(d is not None and np.isfinite(fit["order"])
                                          and abs(fit["order"] - d) < ORDER_TOL)
                out["convergence"].append(row)
            else:
                row["series"] = []
                for r in ok:
                    t = np.asarray(r["t"])
                    ser = {"setting": r["spec"][setting], "t": r["t"],
                           "energy": r["errors"].get("energy", []),
                           "casimir": np.max([r["errors"][k] for k in r["errors"] if k.startswith("casimir")],
                                             axis=0).tolist() if any(k.startswith("casimir") for k in r["errors"])
                           else [],
                           "orthogonality": r["errors"].get("orthogonality", [])}
                    ser["energy_fit"] = drift_fit(t, ser["energy"], decades=2)
                    ser["casimir_fit"] = drift_fit(t, ser["casimir"], decades=2) if ser["casimir"] else None
                    row["series"].append(ser)
                out["long"].append(row)
            s = out["summary"].setdefault(ex["case"], {}).setdefault(m, {
                "order_declared": row["order_declared"], "order_fitted": None, "fit_range": None,
                "energy_error_max": float("nan"), "casimir_error_max": float("nan"), "wall_time": 0.0,
                "failed_tasks": 0, "implementation": row["implementation"]})
            if ex["kind"] == "convergence" and np.isfinite(row.get("order_fitted", np.nan)):
                s["order_fitted"] = row["order_fitted"]
                s["fit_range"] = {"h_min": row["fit_h_min"], "h_max": row["fit_h_max"], "points": row["fit_points"]}
            s["energy_error_max"] = _nanmax([s["energy_error_max"], row["energy_error_max"]])
            s["casimir_error_max"] = _nanmax([s["casimir_error_max"], row["casimir_error_max"]])
            s["wall_time"] += row["wall_time"]
            s["failed_tasks"] += row["failed"]
        if ex["kind"] == "convergence":
            out["fastest"].extend(_fastest(ex, recs, cfg["energy_targets"]))
    return out


def _nanmax(vals):
    vals = [v for v in vals if v is not None and np.isfinite(v)]
    return float(max(vals)) if vals else float("nan")


def _fastest(ex, recs, targets):
    """Per energy target: each method's cheapest run whose energy error stays below it over [0, t_end]."""
    rows = []
    for eps in targets:
        cands = []
        for m in ex["methods"]:
            setting = "tol" if ex["adaptive"][m] else "h"
            good = [r for r in recs if r["spec"]["method"] == m and r["status"] == "success"
                    and r["max"].get("energy", np.inf) <= eps]
            if good:
                best = min(good, key=lambda r: r["cpu_time"])
                cands.append({"method": m, "setting": setting, "value": best["spec"][setting],
                              "cpu_time": best["cpu_time"], "energy_error": best["max"]["energy"],
                              "steps": best["steps"]})
        cands.sort(key=lambda c: c["cpu_time"])
        missed = [m for m in ex["methods"] if m not in {c["method"] for c in cands}]
        rows.append({"experiment": ex["name"], "case": ex["case"], "t_end": ex["t_end"], "target": eps,
                     "ranking": cands, "never": missed})
    return rows


# -- outputs -----------------------------------------------------------------------------------
def tidy_rows(records):
    """(task rows, sample rows): one row per task, and one row per task and sample time."""
    err_keys = sorted({k for r in records for k in r.get("errors", {})})
    task_rows, sample_rows = [], []
    for r in records:
        s = r["spec"]
        base = {"key": r["key"], "experiment": r["experiment"], "kind": s["kind"], "case": s["case"],
                "method": s["method"], "h": s.get("h", float("nan")), "tol": s.get("tol", float("nan")),
                "t_end": s["t_end"], "status": r["status"], "message": r.get("message", ""),
                "steps": r.get("steps", 0), "rejected": r.get("rejected", 0),
                "cpu_time": r.get("cpu_time", float("nan")), "wall_time": r.get("wall_time", float("nan")),
                "implementation": r.get("implementation", ""),
                "error_key": r.get("error_key") or "", "error": r.get("error", float("nan"))}
        task_rows.append(dict(base, **{f"max_{k}": r.get("max", {}).get(k, float("nan")) for k in err_keys}))
        for i, t in enumerate(r.get("t", [])):
            row = dict(base, t=t)
            for k in err_keys:
                v = r.get("errors", {}).get(k)
                row[k] = v[i] if v is not None and i < len(v) else float("nan")
            sample_rows.append(row)
    return task_rows, sample_rows


def _write_csv(path, rows):
    """The rows as CSV, replacing ``path`` atomically (validation._io)."""
    import csv
    import io

    buf = io.StringIO(newline="")
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    _io.write_text(path, buf.getvalue(), what="study table")


def _write_h5(path, tables):
    """The tables as HDF5 (built in memory, then replacing ``path`` atomically: validation._io)."""
    import h5py

    def fill(f):
        f.attrs["schema"] = ("one group per table (tasks: one row per task; samples: one row per task and "
                             "sample time); one dataset per column")
        for name, rows in tables.items():
            g = f.create_group(name)
            if not rows:
                continue
            for col in rows[0]:
                vals = [r[col] for r in rows]
                if all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in vals):
                    g.create_dataset(col, data=np.asarray(vals, dtype=float if any(
                        isinstance(v, (float, np.floating)) for v in vals) else np.int64))
                else:
                    g.create_dataset(col, data=np.asarray([str(v) for v in vals], dtype=object),
                                     dtype=h5py.string_dtype())

    _io.write_bytes(path, _io.h5_bytes(fill), what="study table")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_outputs(out_dir, cfg, exps, records, analysis, total_wall, where, config_path=None):
    out_dir = pathlib.Path(out_dir)
    task_rows, sample_rows = tidy_rows(records)
    _write_csv(out_dir / "tasks.csv", task_rows)
    _write_csv(out_dir / "results.csv", sample_rows)
    _write_h5(out_dir / "results.h5", {"tasks": task_rows, "samples": sample_rows})
    figures = plots.study_plots(analysis, [e for e in exps if e["kind"] != "longtime"], out_dir)
    lt = analysis.get("longtime", [])
    if lt:
        figures += plots_longtime.longtime_plots(lt, longtime.METRICS, out_dir)
        _write_csv(out_dir / "longtime.csv", longtime_rows(lt))
    summary = {"study": cfg["name"], "config_hash": config_hash(cfg), "tasks": len(records),
               "failed": sum(r["status"] != "success" for r in records), "wall_time": total_wall,
               "cases": analysis["summary"], "fastest": analysis["fastest"],
               "long": [{k: v for k, v in row.items() if k != "series"} | {"fits": [
                   {"setting": s["setting"], "energy": s["energy_fit"], "casimir": s["casimir_fit"]}
                   for s in row["series"]]} for row in analysis["long"]],
               "longtime": [_longtime_summary(an) for an in lt]}
    _io.write_text(out_dir / "summary.json", json.dumps(_jsonable(summary), indent=2, allow_nan=False),
                   what="study summary")
    write_report(out_dir / "report.md", cfg, exps, records, analysis, figures, total_wall, where, config_path)
    return out_dir / "report.md"


# -- the report --------------------------------------------------------------------------------
def _figure_block(f, cmd):
    name = pathlib.Path(f["path"]).name
    return [f"![{f['title']}]({name})", "", f"*{f['caption']}* (`{name}`, from `{cmd}`)", ""]


def write_report(path, cfg, exps, records, analysis, figures, total_wall, where, config_path=None):
    """``report.md``: orders, work–precision, long-time errors, invariants, fastest table, failures."""
    path = pathlib.Path(path)
    out_dir = path.parent
    figs = {}
    for f in figures:
        figs.setdefault((f["experiment"], f["kind"]), []).append(f)
    n_fail = sum(r["status"] != "success" for r in records)
    cmd = f"liegauge study --out {out_dir}" + (f" --config {config_path}" if config_path else "")
    L = [f"# Integrator study: {cfg['name']}", ""]
    if cfg["description"]:
        L += [cfg["description"].strip(), ""]
    L += [f"Written {time.strftime('%Y-%m-%d %H:%M')} — {len(records)} tasks ({n_fail} failed); this run took "
          f"{total_wall:.1f} s on {where} (tasks reused from an earlier run take no time). Every number and "
          f"figure here comes from `{cmd}`; running it again on the same folder reuses the finished tasks and "
          "redraws everything.", ""]
    conv_exps = [e for e in exps if e["kind"] == "convergence"]
    long_exps = [e for e in exps if e["kind"] == "long"]

    if conv_exps:
        L += ["## Convergence orders", "",
              "Fitted order = least-squares slope of log(max global error) against log h over the fit range, "
              f"after dropping the round-off plateau (error < {PLATEAU_FLOOR:.1e}, or falling slower than "
              f"h^{MIN_LOCAL_SLOPE}) and saturated points (error > {SATURATION:g}); at least 3 points. "
              f"'as declared' means |fitted − declared| < {ORDER_TOL}. The global error is the largest, over "
              "the sample times, of ‖ξ − ξ_ref‖_F (Riemann ellipsoids) or of the rotation distance "
              "‖log(R_refᵗ R)‖ and the relative L error (rigid body), against the stored reference.", "",
              "| case | t_end | method | declared | fitted | fit range (h) | points | as declared |",
              "|---|---|---|---|---|---|---|---|"]
        for r in analysis["convergence"]:
            if r["adaptive"]:
                continue
            rng = f"{fmt(r['fit_h_min'])} – {fmt(r['fit_h_max'])}" if np.isfinite(r["order_fitted"]) else "—"
            ok = "yes" if r["as_declared"] else ("no" if np.isfinite(r["order_fitted"]) else "no fit")
            L.append(f"| {r['case']} | {r['t_end']:g} | {r['method']} | {fmt(r['order_declared'])} | "
                     f"{fmt(r['order_fitted'])} | {rng} | {r['fit_points']} | {ok} |")
        L.append("")
        for ex in conv_exps:
            for f in figs.get((ex["name"], "convergence"), []):
                L += [f"### {f['title']}", ""] + _figure_block(f, cmd)
        L += ["## Work–precision", ""]
        for ex in conv_exps:
            for f in figs.get((ex["name"], "work_precision"), []):
                L += [f"### {f['title']}", ""] + _figure_block(f, cmd)

    if long_exps:
        L += ["## Long-time energy and Casimir errors", ""]
        for ex in long_exps:
            for f in figs.get((ex["name"], "long"), []):
                L += [f"### {f['title']}", ""] + _figure_block(f, cmd)
            L += ["| method | setting | energy error at t_end | energy slope | Casimir error at t_end | "
                  "Casimir slope | orthogonality defect at t_end |", "|---|---|---|---|---|---|---|"]
            for r in analysis["long"]:
                if r["experiment"] != ex["name"]:
                    continue
                for sr in r["series"]:
                    cf = sr["casimir_fit"] or {}
                    L.append(f"| {r['method']} | {r['setting']} = {sr['setting']:g} | {fmt(_last(sr['energy']))} | "
                             f"{_fmt_slope(sr['energy_fit']['slope'])} | {fmt(_last(sr['casimir']))} | "
                             f"{_fmt_slope(cf.get('slope'))} | {fmt(_last(sr['orthogonality']))} |")
                for msg in r["failures"]:
                    L.append(f"| {r['method']} | failed: {msg} | | | | | |")
            L += ["", "Slopes: log–log slope of the error's running maximum over the last two decades of t "
                  "(0: bounded, 1/2: round-off random walk, 1: linear drift).", ""]

    L += ["## Invariants", "",
          "Largest relative energy error and Casimir error (max of ||L|²−|L₀|²|/|L₀|² and the same for C) over "
          "all the runs of a method on a case (every experiment), the total wall time of those runs, and the code "
          "that ran them (numba: the compiled fast path of integrators.solve; numba rhs: scipy's stepper on the "
          "compiled right-hand side; numpy: the generic implementation; heyoka: LLVM-compiled Taylor method) — "
          "costs compare what a user gets.", "",
          "| case | method | max energy error | max Casimir error | wall time (s) | failed runs | code |",
          "|---|---|---|---|---|---|---|"]
    for case, ms in analysis["summary"].items():
        for m, sm in ms.items():
            L.append(f"| {case} | {m} | {fmt(sm['energy_error_max'])} | {fmt(sm['casimir_error_max'])} | "
                     f"{sm['wall_time']:.3g} | {sm['failed_tasks']} | {sm['implementation']} |")
    L.append("")

    if analysis["fastest"]:
        L += ["## Fastest to a given energy error", "",
              "For each convergence experiment (case, time span [0, T]) and energy-error target: the methods whose "
              "cheapest run kept the relative energy error below the target at every sample time, fastest first "
              "(CPU time of that run, and its step size or tolerance).", "",
              "| case | T | energy error ≤ | fastest | runner-up | others | never reached it |",
              "|---|---|---|---|---|---|---|"]
        for row in analysis["fastest"]:
            rk = [f"{c['method']} ({c['setting']} = {c['value']:g}, {c['cpu_time']:.3g} s)" for c in row["ranking"]]
            L.append(f"| {row['case']} | {row['t_end']:g} | {row['target']:g} | {rk[0] if rk else '—'} | "
                     f"{rk[1] if len(rk) > 1 else '—'} | {'; '.join(rk[2:]) or '—'} | "
                     f"{', '.join(row['never']) or '—'} |")
        L.append("")

    for an in analysis.get("longtime", []):
        L += longtime_section(an, figs, cmd)

    fails = [r for r in records if r["status"] != "success"]
    L += ["## Failed tasks", ""]
    if fails:
        L += ["A failing task is recorded with its status and message, and the study goes on.", "",
              "| experiment | method | setting | status | message |", "|---|---|---|---|---|"]
        for r in fails:
            sp = r["spec"]
            st = f"h = {sp['h']:g}" if "h" in sp else f"tol = {sp['tol']:g}"
            msg = str(r.get("message", "")).replace("|", "\\|").replace("\n", " ")
            L.append(f"| {r['experiment']} | {sp['method']} | {st} | {r['status']} | {msg} |")
    else:
        L.append("None.")
    L += ["", "## Files", "",
          "- `tasks.csv`, `results.h5:/tasks` — one row per task (status, message, steps, CPU and wall time, maxima).",
          "- `results.csv`, `results.h5:/samples` — one row per task and sample time (the errors at that time).",
          "- `summary.json` — per case and method: order_fitted, order_declared, fit_range, energy_error_max, "
          "casimir_error_max, wall_time; the fastest table; the long-run slopes.",
          "- `tasks.jsonl` — the finished task records (what a resumed study reuses); `study.json` — the config.", ""]
    if analysis.get("longtime"):
        L[-1:] = ["- `longtime.csv` — one row per long-time run: cost per unit time, and per metric the largest error, "
                  "the fitted growth law and the extrapolations to the horizons; `tasks.jsonl` also holds every "
                  "finished chunk of those runs (end state, errors, maxima so far: what a resumed study continues "
                  "from).", ""]
    _io.write_text(path, "\n".join(L), what="study report")
    return path


def _last(v):
    return v[-1] if len(v) else float("nan")


# -- the long-time work–precision experiment -----------------------------------------------------
def _us(x):
    """A cost in s per unit time as µs per unit time."""
    return "—" if x is None or not np.isfinite(x) else f"{1e6 * x:.3g}"


def _run_label(r):
    return f"{r['method']} ({r['setting']} = {r['value']:g})"


def longtime_rows(analyses):
    """One row per longtime run: cost, and per metric the largest error, the fitted law and the
    extrapolations (longtime.csv)."""
    out = []
    for an in analyses:
        for r in an["rows"]:
            row = {"experiment": an["experiment"], "case": an["case"], "method": r["method"], "setting": r["setting"],
                   "value": r["value"], "status": r["status"], "t_reached": r["t_reached"],
                   "cost_s_per_time": r["cost"], "cpu_cost_s_per_time": r["cpu_cost"],
                   "cost_spread": r["cost_spread"], "steps_per_time": r["steps_per_time"]}
            for key in longtime.METRICS:
                m = r["metrics"].get(key, {})
                row[f"{key}_max"] = m.get("max", float("nan"))
                row[f"{key}_law"] = (m.get("fit") or {}).get("law") or ""
                for H in an["horizons"]:
                    row[f"{key}_at_{H:g}"] = m.get("at", {}).get(str(H), float("nan"))
            out.append(row)
    return out


def _longtime_summary(an):
    rows = []
    for r in an["rows"]:
        rows.append({k: v for k, v in r.items() if k != "metrics"} | {"metrics": {
            k: {kk: vv for kk, vv in m.items() if kk not in ("t", "err")} for k, m in r["metrics"].items()}})
    return {k: v for k, v in an.items() if k != "rows"} | {"rows": rows}


def _verdict(t):
    """One sentence on who wins a target row, stating heyoka's place honestly."""
    best, hey, other = t["cheapest"], t["heyoka"], t["best_other"]
    if best is None:
        return "no run meets it"
    if best["method"] == longtime.HEYOKA:
        return (f"heyoka wins ({best['setting']} = {best['value']:g}): {fmt(1 / t['heyoka_ratio'])}× cheaper than "
                f"{_run_label(other)}"
                if other else "heyoka wins: no other method meets it")
    if hey is None:
        return f"{best['method']} wins; no heyoka tolerance meets it"
    return (f"{best['method']} wins: heyoka's cheapest ({hey['setting']} = {hey['value']:g}) costs "
            f"{fmt(t['heyoka_ratio'])}×")


def longtime_section(an, figs, cmd):
    """The report section of one longtime experiment."""
    H = an["horizons"]
    L = [f"## Long-time work–precision: {an['experiment']}", "",
         f"Case `{an['case']}`, every run from t = 0 to t_end = {an['t_end']:g} in chunks (resumable); the global "
         f"error against the reference over t ≤ {an['ref_t_end']:g}. Cost = wall time per unit of simulated time of "
         f"the fastest of {an.get('repeats')} interleaved (round-robin) batches of ≥ {an.get('min_batch')} s each, "
         "all measured in one timing task (one process, serially), from the initial state; heyoka's integrator is "
         "built before the timing (its build time below). The error of each metric is extrapolated to the horizons "
         "from its fitted growth law: bounded (≈ const), √t or t fitted to the running maximum over the last three "
         "decades of t (log-spaced samples); the law with the least mean squared log10 residual is chosen, and the "
         "extrapolation is never below the error already seen. A run that did not reach t_end is not extrapolated.", ""]
    for f in figs.get((an["experiment"], "longtime_pareto"), []) + figs.get((an["experiment"], "longtime_growth"), []):
        L += [f"### {f['title']}", ""] + _figure_block(f, cmd)
    L += ["| method | setting | cost (µs / unit t) | batch spread | steps / unit t | energy max | law | "
          + " | ".join(f"energy at {h:g}" for h in H) + " | Casimir max | L_lab drift | K drift | global error (key) |",
          "|---|---|---|---|---|---|---|" + "---|" * len(H) + "---|---|---|---|"]
    for r in an["rows"]:
        m = r["metrics"]
        e = m.get("energy", {})
        g = m.get("global", {})
        status = "" if r["complete"] else f" — stopped at t = {r['t_reached']:g}: {r['status']} {r['message']}"
        L.append(f"| {r['method']}{status} | {r['setting']} = {r['value']:g} | {_us(r['cost'])} | "
                 f"{fmt(r['cost_spread'])} | {fmt(r['steps_per_time'])} | {fmt(e.get('max'))} | "
                 f"{(e.get('fit') or {}).get('law') or '—'} | "
                 + " | ".join(fmt(e.get("at", {}).get(str(h))) for h in H)
                 + f" | {fmt(m.get('casimir', {}).get('max'))} | {fmt(m.get('L_lab', {}).get('max'))} | "
                 f"{fmt(m.get('kelvin', {}).get('max'))} | {fmt(g.get('max'))} ({g.get('key', '') or '—'}) |")
    L.append("")
    if an["compile"]:
        L += ["heyoka integrator build (LLVM compilation with heyoka's caches off: what a first run pays), not in "
              "any cost: "
              + ", ".join(f"tol {c['tol']:g}: {c['seconds']:.2f} s" for c in an["compile"]) + ".", ""]
    L += [f"### Cheapest to an energy-error target at the horizon ({an['experiment']})", "",
          "For each horizon H and target ε: the cheapest run whose extrapolated energy error at H is ≤ ε, the next "
          "cheapest other method (ratio = its cost / the cheapest's), and heyoka's place.", "",
          "| H | energy error ≤ | cheapest | cost (µs / unit t) | next cheapest | ratio | verdict | never |",
          "|---|---|---|---|---|---|---|---|"]
    for t in an["tables"]:
        b, n = t["cheapest"], t["next"]
        L.append(f"| {t['horizon']:g} | {t['target']:g} | {_run_label(b) if b else '—'} | "
                 f"{_us(b['cost']) if b else '—'} | {_run_label(n) if n else '—'} | {fmt(t['ratio'])} | "
                 f"{_verdict(t)} | {', '.join(t['never']) or '—'} |")
    L.append("")
    if an["failures"]:
        L += ["Runs that raised (they run again on resume): " + "; ".join(an["failures"]), ""]
    return L


def _fmt_slope(x):
    return "—" if x is None or not np.isfinite(x) else f"{x:+.2f}"
