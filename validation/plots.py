"""PNG plots of the study and of the stability runs (matplotlib, Agg; no pyplot global state).

Every figure function returns a dict ``{"path", "title", "caption"}`` that the report uses.
Errors are drawn on log axes; an error that is exactly 0 (an invariant kept bit-exactly) is
drawn at ``DISPLAY_FLOOR`` and the caption says so.
"""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np

EPS = float(np.finfo(float).eps)
#: where exact zeros are drawn on log axes
DISPLAY_FLOOR = 1e-18
MARKERS = "osD^v<>pPX*h"


def _figure(ncols=1, width=6.4, height=4.6):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _style(methods):
    """A fixed colour and marker per method (the same in every figure of a study); heyoka in black.
    Colours cycle through tab10 and markers through MARKERS, so no two of 60 methods look alike."""
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    out, n = {}, 0
    for m in methods:
        if m == "heyoka":
            out[m] = {"color": "black", "marker": "*"}
        else:
            out[m] = {"color": cmap(n % 10), "marker": MARKERS[n % len(MARKERS)]}
            n += 1
    return out


def _slug(text):
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def _floor(v):
    v = np.asarray(v, dtype=float)
    return np.where(v > 0, v, DISPLAY_FLOOR)


def _save(fig, path):
    """Render ``fig`` in memory and replace ``path`` atomically (validation._io: unique
    temporary file, fsync, rename), so a kill or a full disk never leaves a torn image."""
    import io

    from . import _io

    path = pathlib.Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format=path.suffix.lstrip(".") or "png")
    _io.write_bytes(path, buf.getvalue(), what="plot")
    return str(path)


# -- study ---------------------------------------------------------------------------------------
def study_plots(analysis, exps, out_dir):
    """All figures of a study: per convergence experiment an order plot and a work–precision plot,
    per long experiment the energy / Casimir error against t."""
    out_dir = pathlib.Path(out_dir)
    all_methods = []
    for ex in exps:
        all_methods += [m for m in ex["methods"] if m not in all_methods]
    style = _style(all_methods)
    figs = []
    for ex in exps:
        if ex["kind"] == "convergence":
            rows = [r for r in analysis["convergence"] if r["experiment"] == ex["name"]]
            figs.append(convergence_plot(ex, rows, style, out_dir / f"convergence_{_slug(ex['name'])}.png"))
            figs.append(work_precision_plot(ex, rows, style, out_dir / f"work_precision_{_slug(ex['name'])}.png"))
        else:
            rows = [r for r in analysis["long"] if r["experiment"] == ex["name"]]
            figs.append(long_plot(ex, rows, style, out_dir / f"long_{_slug(ex['name'])}.png"))
    return figs


def convergence_plot(ex, rows, style, path):
    fig, (ax,) = _figure()
    for r in rows:
        if r["adaptive"] or not r["points"]:
            continue
        h = np.array([p["h"] for p in r["points"]])
        e = np.array([p["error"] for p in r["points"]])
        lab = f"{r['method']} (declared {r['order_declared']}"
        lab += f", fitted {r['order_fitted']:.2f})" if np.isfinite(r["order_fitted"]) else ", no fit)"
        ax.loglog(h, _floor(e), ls="-", lw=1, **style[r["method"]], label=lab)
        if np.isfinite(r["order_fitted"]):
            sel = (h >= r["fit_h_min"]) & (h <= r["fit_h_max"])
            c = np.exp(np.mean(np.log(e[sel]) - r["order_fitted"] * np.log(h[sel])))
            hh = np.array([r["fit_h_min"], r["fit_h_max"]])
            ax.loglog(hh, c * hh ** r["order_fitted"], ls=":", lw=2.5, color=style[r["method"]]["color"], alpha=0.6)
    key = next((r.get("error_key") for r in rows if r.get("error_key")), None)
    ax.set_xlabel("step size h")
    ax.set_ylabel(f"max global error over t ≤ {ex['t_end']:g}" + (f" ({key})" if key else ""))
    ax.set_title(f"Convergence — {ex['case']}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    title = f"Convergence on {ex['case']}"
    cap = (f"Maximum over the sample times of the global error against the reference, against h "
           f"(t ≤ {ex['t_end']:g}). Dotted: the fitted slope over its fit range (round-off plateau and "
           f"saturated points dropped, ≥ 3 points).")
    return {"path": _save(fig, path), "title": title, "caption": cap, "experiment": ex["name"], "kind": "convergence"}


def work_precision_plot(ex, rows, style, path):
    fig, (ax1, ax2) = _figure(ncols=2, width=5.6)
    for r in rows:
        if not r["points"]:
            continue
        cpu = np.array([p["cpu_time"] for p in r["points"]])
        err = np.array([p["error"] for p in r["points"]])
        en = np.array([p["energy"] for p in r["points"]])
        o = np.argsort(cpu)
        lab = r["method"] + (" (tol)" if r["adaptive"] else "")
        ax1.loglog(cpu[o], _floor(err[o]), ls="-", lw=1, **style[r["method"]], label=lab)
        ax2.loglog(cpu[o], _floor(en[o]), ls="-", lw=1, **style[r["method"]], label=lab)
    ax1.set_ylabel("max global error")
    ax2.set_ylabel("max relative energy error")
    for ax in (ax1, ax2):
        ax.set_xlabel("CPU time (s)")
        ax.grid(True, which="both", alpha=0.3)
    ax1.set_title(f"Work–precision — {ex['case']}, t ≤ {ex['t_end']:g}")
    ax2.set_title("energy error vs cost")
    ax1.legend(fontsize=7, loc="best")
    cap = (f"Error against CPU time of one run over [0, {ex['t_end']:g}] (one core per task; tasks under "
           f"0.2 s timed up to 3 times, minimum kept). Fixed-step methods vary h, adaptive ones and heyoka "
           f"vary the tolerance. Lower left is better. Exact zeros drawn at {DISPLAY_FLOOR:g}.")
    return {"path": _save(fig, path), "title": f"Work–precision on {ex['case']}", "caption": cap,
            "experiment": ex["name"], "kind": "work_precision"}


def brouwer_line(t, h):
    """Brouwer's law for double precision: RMS round-off error ε·√(t/h) after t/h steps."""
    t = np.asarray(t, dtype=float)
    return EPS * np.sqrt(t / h)


def long_plot(ex, rows, style, path):
    fig, (ax1, ax2) = _figure(ncols=2, width=5.6)
    t_all = []
    for r in rows:
        for s in r["series"]:
            t = np.asarray(s["t"], dtype=float)
            if not len(t):
                continue
            t_all.append(t)
            lab = f"{r['method']} ({r['setting']} = {s['setting']:g})"
            ef = s["energy_fit"]
            if ef and np.isfinite(ef["slope"]):
                lab += f", slope {ef['slope']:.2f}"
            st = dict(style[r["method"]], markersize=3)
            ax1.loglog(t, _floor(s["energy"]), lw=1, label=lab, **st)
            if len(s["casimir"]):
                ax2.loglog(t, _floor(s["casimir"]), lw=1, label=r["method"], **st)
    h_line = min(ex["h"]) if ex.get("h") else None
    if t_all:
        tt = np.geomspace(min(x.min() for x in t_all), max(x.max() for x in t_all), 50)
        if h_line:
            lab = f"Brouwer ε√(t/h), h = {h_line:g}"
            y = brouwer_line(tt, h_line)
        else:
            lab, y = "Brouwer ε√t", EPS * np.sqrt(tt)
        for ax in (ax1, ax2):
            ax.loglog(tt, y, color="grey", ls="--", lw=1.5, label=lab)
    ens = f", RMS over {ex['ensemble']} perturbed initial states" if ex.get("ensemble", 1) > 1 else ""
    ax1.set_title(f"Energy error — {ex['case']}{ens}", fontsize=9)
    ax2.set_title("Casimir error max(|ΔL²|/L², |ΔC²|/C²)", fontsize=9)
    ax1.set_ylabel("|E − E₀| / |E₀|")
    ax2.set_ylabel("relative Casimir error")
    for ax in (ax1, ax2):
        ax.set_xlabel("t")
        ax.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=7, loc="best")
    ax2.legend(fontsize=7, loc="best")
    cap = (f"Relative energy error (left) and Casimir error (right) against t on log–log axes{ens}. "
           f"Dashed grey: Brouwer's law ε√(t/h) of double-precision round-off (ε = {EPS:.3g}). A bounded error "
           f"has slope 0, a linear drift slope 1, round-off alone slope 1/2 (slopes of the running maximum of the "
           f"error over the last two decades of t). Exact zeros drawn at {DISPLAY_FLOOR:g}.")
    return {"path": _save(fig, path), "title": f"Long-time energy and Casimir errors on {ex['case']}",
            "caption": cap, "experiment": ex["name"], "kind": "long"}


# -- stability runs ------------------------------------------------------------------------------
def stability_plot(run, path):
    """The RMS drift of every invariant of a stability run (``stability.read_run``), with fitted slopes."""
    a = run["attrs"]
    fig, (ax,) = _figure(width=7.2, height=5.0)
    t = np.asarray(run["t"], dtype=float)
    names = list(run["rms"])
    style = _style(names)
    for k in names:
        y = np.asarray(run["rms"][k], dtype=float)
        if not len(y):
            continue
        fit = run["fits"].get(k, {})
        lab = k
        slope = fit.get("slope", float("nan"))
        if np.isfinite(slope):
            lab += f": slope {slope:+.2f}"
        ax.loglog(t, _floor(y), lw=1, markersize=3, label=lab, **style[k])
        if np.isfinite(slope):
            tt = np.geomspace(fit["t_from"], fit["t_to"], 20)
            ax.loglog(tt, 10 ** fit["intercept"] * tt**slope, color=style[k]["color"], ls=":", lw=2.5, alpha=0.7)
    if len(t):
        ax.loglog(t, brouwer_line(t, float(a["h"])), color="grey", ls="--", lw=1.5,
                  label="Brouwer ε√(t/h)")
    ens = f", RMS over {a['ensemble']} members" if int(a["ensemble"]) > 1 else ""
    ax.set_title(f"{a['case']} — {a['method']}, h = {float(a['h']):g}, {int(run['step']):.3g} steps{ens}",
                 fontsize=9)
    ax.set_xlabel("t")
    ax.set_ylabel("relative error of the invariant")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    if a.get("status") not in ("finished", "running"):
        ax.text(0.98, 0.02, f"stopped: {a['status']}", transform=ax.transAxes, ha="right", color="red")
    return _save(fig, path)


def fmt(x, digits=3):
    """Compact number for tables: 1.23e-14, 0.5, '—' for nan/None."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    return f"{x:.{digits}g}"
