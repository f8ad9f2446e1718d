"""Figures of the studies: each plot function takes a result and returns the figure.

:func:`plot_tip_envelope`, :func:`plot_histograms` and :func:`plot_metric_vs_parameter`
draw a :class:`~smartbeam.studies.StudyResult` (Monte Carlo or sweep);
:func:`write_study_figures` writes them as PNG files. :func:`plot_sliding_mode_study`
draws a :class:`~smartbeam.studies.SlidingModeStudy`, :func:`plot_observer_comparison`
an :class:`~smartbeam.studies.ObserverComparison`. Nothing here computes: the
numbers behind every figure are the result's.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from .. import _files
from .._lazy import mpl_figure
from ..loop.metrics import METRIC_NAMES, metric_label
from .montecarlo import SUMMARY_METRICS, StudyResult
from .observer_comparison import ObserverComparison
from .scenario import PARAMETERS
from .sliding_claim import SlidingModeStudy

__all__ = [
    "plot_histograms",
    "plot_metric_vs_parameter",
    "plot_observer_comparison",
    "plot_sliding_mode_study",
    "plot_tip_envelope",
    "write_study_figures",
]


#: What the study figures' PNG files are written with (Pillow's options).
PNG_OPTIONS = {"compress_level": 1}


def _figure(width=6.4, height=3.6, *, margins=None, space=None):
    """A figure with constrained layout, or with fixed ``margins`` (left, bottom, right,
    top as fractions; ``space``: the subplots' (wspace, hspace)): a study writes a figure
    per parameter, and the constrained layout is most of the time of each."""
    if margins is None:
        return mpl_figure.Figure(figsize=(width, height), layout="constrained")
    fig = mpl_figure.Figure(figsize=(width, height))
    left, bottom, right, top = margins
    wspace, hspace = (None, None) if space is None else space
    fig.subplots_adjust(left=left, bottom=bottom, right=right, top=top, wspace=wspace,
                        hspace=hspace)
    return fig


def plot_tip_envelope(result: StudyResult, *, percentiles=(5, 95), t_f=None, ax=None):
    """Envelope of the tip deflection over the runs: min-max, a percentile band, the median.

    Parameters
    ----------
    result : StudyResult
        A study run with ``traces=True``.
    percentiles : (float, float), optional
        Inner band (default 5 and 95 %).
    t_f : float, optional
        Maneuver end, marked with a vertical line (default from the study settings).
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> res = StudyResult([], info={"settings": {"t_f": 0.5}}, trace_time=t,
    ...                   tip_traces=np.outer([1.0, 2.0, 3.0], np.sin(t)) * 1e-3)
    >>> len(plot_tip_envelope(res).axes)
    1
    """
    if result.tip_traces is None:
        raise ValueError("result holds no traces: run the study with traces=True")
    tip = 1e3 * result.tip_traces[np.all(np.isfinite(result.tip_traces), axis=1)]
    if tip.size == 0:
        raise ValueError("result holds no finite trace")
    t = result.trace_time
    fig = _figure(margins=(0.11, 0.13, 0.97, 0.92)) if ax is None else ax.figure
    ax = fig.add_subplot() if ax is None else ax
    lo, hi = np.percentile(tip, percentiles, axis=0)
    ax.fill_between(t, tip.min(axis=0), tip.max(axis=0), color="#1b9e77", alpha=0.18,
                    linewidth=0, label="min - max")
    ax.fill_between(t, lo, hi, color="#1b9e77", alpha=0.45, linewidth=0,
                    label=f"{percentiles[0]:g} - {percentiles[1]:g} %")
    ax.plot(t, np.median(tip, axis=0), color="#222222", linewidth=1.0, label="median")
    t_f = result.info.get("settings", {}).get("t_f") if t_f is None else t_f
    if t_f is not None:
        ax.axvline(t_f, color="#999999", linewidth=0.8, linestyle=(0, (4, 2)))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tip deflection [mm]")
    ax.set_title(f"tip response over {tip.shape[0]} runs")
    ax.legend(loc="upper right")
    return fig


def plot_histograms(result: StudyResult, metrics=SUMMARY_METRICS, *, bins=30):
    """Histograms of metrics over the runs (finite values); by default those of the printed
    summary (:data:`~smartbeam.studies.SUMMARY_METRICS`).

    Parameters
    ----------
    result : StudyResult
        A study's result.
    metrics : sequence of str, optional
        Metric names (:data:`~smartbeam.loop.METRIC_NAMES`), one panel each.
    bins : int, optional
        Bins per histogram (default 30).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per metric, titled with the count of runs without a finite value
        (if any).

    Examples
    --------
    >>> res = StudyResult.from_arrays({"tip_mass": [0.0, 0.01, 0.02]},
    ...                               {"peak_voltage_V": [30.0, 35.0, 41.0]})
    >>> len(plot_histograms(res, ["peak_voltage_V"]).axes)
    1
    """
    metrics = list(metrics)
    for name in metrics:
        if name not in METRIC_NAMES:
            raise ValueError(f"metrics may only name {METRIC_NAMES}, got {name!r}")
    cols = min(2, len(metrics))
    rows = math.ceil(len(metrics) / cols)
    width, height = 3.3 * cols, 2.6 * rows
    # fixed margins: about 0.6 inch left, 0.5 inch below (the x label)
    fig = _figure(width, height, margins=(0.6 / width, 0.5 / height, 1 - 0.15 / width,
                                          1 - 0.25 / height),
                  space=(0.3, 0.4))
    for k, name in enumerate(metrics):
        ax = fig.add_subplot(rows, cols, k + 1)
        x = result.metric(name)
        finite = x[np.isfinite(x)]
        if finite.size:  # one filled outline per panel (the bars' look, a tenth the artists)
            ax.hist(finite, bins=bins, color="#7570b3", alpha=0.85, histtype="stepfilled")
        extra = x.size - finite.size
        ax.set_xlabel(metric_label(name))
        if extra:
            ax.set_title(f"{extra} runs not finite", fontsize=8)
        ax.set_ylabel("runs")
    return fig


def plot_metric_vs_parameter(result: StudyResult, metric, parameter, *, ax=None):
    """A metric against a varied parameter: scatter (Monte Carlo) or lines (sweeps).

    Parameters
    ----------
    result : StudyResult
        A study's result.
    metric : str
        A metric name (:data:`~smartbeam.loop.METRIC_NAMES`).
    parameter : str
        A varied parameter (:data:`PARAMETERS`).
    ax : matplotlib.axes.Axes, optional
        Where to draw (default a new figure).

    Returns
    -------
    matplotlib.figure.Figure
        The figure of ``ax`` (a new one without it).

    Examples
    --------
    >>> res = StudyResult.from_arrays({"tip_mass": [0.0, 0.01, 0.02]},
    ...                               {"peak_voltage_V": [30.0, 35.0, 41.0]})
    >>> fig = plot_metric_vs_parameter(res, "peak_voltage_V", "tip_mass")
    >>> fig.axes[0].get_xlabel()
    'tip_mass [kg]'
    """
    y = result.metric(metric)
    x = result.values(parameter)
    fig = _figure(4.8, 3.4, margins=(0.15, 0.15, 0.97, 0.96)) if ax is None else ax.figure
    ax = fig.add_subplot() if ax is None else ax
    if result.info.get("kind") == "sweep":
        others = [p for p in result.parameter_names if p != parameter
                  and p in result.info.get("grid", {})]
        keys = [tuple(rec["parameters"].get(p) for p in others) for rec in result.records]
        for key in dict.fromkeys(keys):
            sel = np.array([k == key for k in keys])
            order = np.argsort(x[sel])
            label = ", ".join(f"{p}={v:.3g}" for p, v in zip(others, key, strict=True))
            ax.plot(x[sel][order], y[sel][order], marker="o", markersize=3,
                    label=label or None)
        if others:
            ax.legend(fontsize=7)
    else:
        ax.scatter(x, y, s=6, color="#d95f02", alpha=0.7)
    unit = PARAMETERS[parameter][1]
    ax.set_xlabel(f"{parameter} [{unit}]")
    ax.set_ylabel(metric_label(metric))
    return fig



def plot_sliding_mode_study(study: SlidingModeStudy):
    """Tracking error against the bound ``alpha / lambda`` for the three sweeps.

    Parameters
    ----------
    study : SlidingModeStudy
        What :func:`sliding_mode_study` returns.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rows = [{"sweep": "boundary_layer", "value": f, "max_error_rad": 1e-4 * f,
    ...          "bound_rad": 0.01 * f} for f in (0.5, 1.0, 2.0)]
    >>> len(plot_sliding_mode_study(SlidingModeStudy(rows, design={})).axes)
    1
    """
    sweeps = [s for s in ("boundary_layer", "inertia", "disturbance")
              if any(r["sweep"] == s for r in study.rows)]
    fig = _figure(3.2 * len(sweeps), 3.0)
    axes = fig.subplots(1, len(sweeps), squeeze=False)[0]
    xlabels = {"boundary_layer": "alpha / alpha_design",
               "inertia": "plant inertia / model inertia - 1",
               "disturbance": "disturbance torque [N m]"}
    for ax, name in zip(axes, sweeps, strict=True):
        s = study.sweep(name)
        x = s["value"] if name == "boundary_layer" else (
            s["relative_inertia_error"] if name == "inertia" else s["disturbance_Nm"])
        order = np.argsort(x)
        ax.semilogy(x[order], np.degrees(s["max_error_rad"][order]), marker="o",
                    markersize=3, color="#1b9e77", label="max |e| (simulated)")
        ax.semilogy(x[order], np.degrees(s["bound_rad"][order]), color="#d95f02",
                    linestyle=(0, (5, 2)), label="alpha / lambda (theory)")
        if name == "inertia":
            d = study.design["inertia_uncertainty"]
            ax.axvspan(-d, d, color="#dddddd", alpha=0.5, linewidth=0, label="design delta")
        if name == "disturbance":
            ax.axvline(study.design["disturbance_bound"], color="#999999", linewidth=0.8,
                       label="design D")
            ax.axvline(study.design["switching_gain"], color="#7570b3", linewidth=0.8,
                       linestyle=(0, (1, 1)), label="switching gain k")
        ax.set_xlabel(xlabels[name])
        ax.set_ylabel("tracking error [deg]")
        ax.legend(fontsize=6.5)
    return fig


def plot_observer_comparison(result: ObserverComparison, *, cases=None):
    """Rate-estimation error, tip deflection and PZT voltage of each slow observer, one
    column per case.

    Parameters
    ----------
    result : ObserverComparison
    cases : sequence of str, optional
        Which cases to draw (default all of the result's).

    Returns
    -------
    matplotlib.figure.Figure
    """
    cases = list(result.traces) if cases is None else list(cases)
    fig = _figure(2.6 * len(cases), 6.0)
    axes = fig.subplots(3, len(cases), squeeze=False, sharex=True)
    colors = {"linear": "#1b9e77", "super_twisting": "#d95f02"}
    rows = (("rate_error", 1.0, "theta_dot error [rad/s]"), ("tip", 1e3, "tip [mm]"),
            ("v_pa", 1.0, "v_pa [V]"))
    for j, case in enumerate(cases):
        for name, tr in result.traces[case].items():
            for i, (key, scale, label) in enumerate(rows):
                axes[i, j].plot(tr["time"], scale * np.asarray(tr[key]), linewidth=0.7,
                                color=colors.get(name), label=name.replace("_", "-"))
                axes[i, j].set_ylabel(label if j == 0 else "")
        axes[0, j].set_title(case, fontsize=9)
        axes[2, j].set_xlabel("t [s]")
        for ax in axes[:, j]:
            ax.axvline(result.t_f, color="#999999", linewidth=0.6)
    axes[0, 0].legend(fontsize=7)
    return fig


def write_study_figures(result: StudyResult, out, *, metric="tip_rms_after_tf_mm", dpi=150,
                        executor=None):
    """Write the study's figures as PNG files into ``out``; returns ``{name: path}``.

    ``tip_envelope.png`` (if the study kept traces), ``histograms.png`` and one
    ``<metric>_vs_<parameter>.png`` per varied parameter.

    Parameters
    ----------
    result : StudyResult
    out : str or path-like
        Folder (created if missing).
    metric : str, optional
        Metric of the per-parameter figures (default ``tip_rms_after_tf_mm``).
    dpi : float, optional
        Resolution of the PNG files (default 150).
    executor : concurrent.futures.Executor, optional
        Draw the figures in its workers, shared out among them (the study's process pool,
        for example: drawing is most of the time after a study). The files are the same.

    Examples
    --------
    >>> import tempfile
    >>> from smartbeam.studies import sweep
    >>> res = sweep({"tip_mass": [0.0, 0.05]}, plant_modes=4, sample_rate=2000.0, t_end=2.6)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     sorted(write_study_figures(res, tmp))
    ['histograms', 'tip_rms_after_tf_mm_vs_tip_mass']
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    names = []
    if result.tip_traces is not None:
        names.append("tip_envelope")
    names.append("histograms")
    names += [f"{metric}_vs_{name}" for name in result.parameter_names]
    paths = {name: out / f"{name}.png" for name in names}
    if executor is None:
        _write_figures(result, metric, [(name, paths[name]) for name in names], dpi)
        return paths
    # a group of figures per core (a task per figure costs more: each one sends the
    # result and starts a figure afresh); absolute paths: a worker's working directory
    # need not be this process's
    groups = min(len(names), os.cpu_count() or 1)
    futures = [executor.submit(_write_figures, result, metric,
                               [(name, paths[name].resolve()) for name in names[i::groups]],
                               dpi)
               for i in range(groups)]
    for future in futures:
        future.result()
    return paths


def _write_figures(result, metric, targets, dpi):
    """Draw and save the named study figures (top level, so that process pools can run it)."""
    for name, path in targets:
        if name == "tip_envelope":
            fig = plot_tip_envelope(result)
        elif name == "histograms":
            fig = plot_histograms(result)
        else:
            fig = plot_metric_vs_parameter(result, metric, name[len(metric) + len("_vs_"):])
        # zlib's fastest level: a fifth of the time of a figure at the default level, for
        # files about a fifth larger
        _files.save_figure(fig, path, dpi=dpi, pil_kwargs=PNG_OPTIONS)
