"""Figures of a robust analysis: each plot function takes a :class:`RobustReport`.

:func:`plot_robust_decay` (the decay rate at every point evaluated, over the two
parameters it depends on most), :func:`plot_vertex_poles` (the pole map at the box's
vertices) and :func:`plot_margin` (the decay rate along the destabilising ray);
:func:`write_robust_figures` writes them as PNG files. Nothing here computes: the
numbers are the report's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _files
from .._lazy import mpl_figure
from ..design.uncertainty import UNCERTAIN_PARAMETERS
from ..exceptions import InputTypeError
from .robust import RobustReport

__all__ = [
    "plot_margin",
    "plot_robust_decay",
    "plot_vertex_poles",
    "write_robust_figures",
]



def _axis_label(name):
    """An uncertain parameter's axis label with its unit, e.g. ``tip payload [kg]``."""
    what, unit = UNCERTAIN_PARAMETERS.get(name, (name, ""))
    return f"{what} [{unit}]" if unit and unit != "-" else what

def _figure(width=6.4, height=4.0):
    return mpl_figure.Figure(figsize=(width, height), layout="constrained")


def _check(report):
    if not isinstance(report, RobustReport):
        raise InputTypeError(f"report must be a RobustReport, got {type(report).__name__}")


def _axes_pair(report):
    """The two parameters with the largest effect (Lipschitz constant times width)."""
    box = report.uncertainty
    widths = np.array(box.high) - np.array(box.low)
    effect = np.array([report.lipschitz[n] for n in box.names]) * widths
    order = [int(i) for i in np.argsort(-effect) if widths[i] > 0]
    return [box.names[i] for i in order[:2]]


def plot_robust_decay(report: RobustReport):
    """Decay rate at every point of the box the analysis evaluated, with the worst case.

    One panel over the two parameters with the largest effect (colour: decay rate
    [1/s]); with a single uncertain parameter, decay rate against it.

    Parameters
    ----------
    report : RobustReport
        What :func:`robust_analysis` returns.

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(report)
    names = _axes_pair(report)
    box = report.uncertainty
    every = report.evaluations["points"]
    inside = np.array([box.contains({n: every[n][i] for n in box.names})
                       for i in range(len(report.evaluations["decay"]))], dtype=bool)
    pts = {n: np.asarray(every[n])[inside] for n in box.names}  # the margin's rays leave it
    decay = np.asarray(report.evaluations["decay"], dtype=float)[inside]
    fig = _figure()
    ax = fig.add_subplot()
    lo, hi = report.decay_lower_estimate, report.decay_upper_bound
    if len(names) == 1:
        x = np.asarray(pts[names[0]])
        ax.plot(x, decay, "o", markersize=3, color="#1b9e77", label="evaluated")
        ax.axhline(lo, color="#d95f02", linestyle="--", linewidth=1,
                   label=f"Lipschitz estimate of a lower bound {lo:.3g}")
        ax.plot([report.worst_case[names[0]]], [hi], "*", color="#d62728", markersize=12,
                label=f"worst case found {hi:.3g}")
        ax.set_xlabel(_axis_label(names[0]))
        ax.set_ylabel("decay rate [1/s]")
    else:
        x, y = np.asarray(pts[names[0]]), np.asarray(pts[names[1]])
        sc = ax.scatter(x, y, c=decay, s=14, cmap="viridis", vmin=min(lo, decay.min()),
                        vmax=np.percentile(decay, 98))
        fig.colorbar(sc, ax=ax, label="decay rate of the linearised loop [1/s]")
        ax.plot([report.worst_case[names[0]]], [report.worst_case[names[1]]], "*",
                color="#d62728", markersize=14, label=f"worst case found: {hi:.3g} 1/s")
        ax.plot([report.nominal[names[0]]], [report.nominal[names[1]]], "P",
                color="#222222", markersize=10,
                label=f"nominal: {report.nominal_decay:.3g} 1/s")
        ax.set_xlabel(_axis_label(names[0]))
        ax.set_ylabel(_axis_label(names[1]))
    ax.set_title(f"worst decay rate in [{lo:.3g}, {hi:.3g}] 1/s", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    return fig


def plot_vertex_poles(report: RobustReport, *, max_real=None, max_imag=None):
    """Slowest poles of the linearised loop at each vertex of the box.

    Parameters
    ----------
    report : RobustReport
    max_real : float, optional
        Leftmost real part shown [1/s] (default: 5 times the worst slowest pole).
    max_imag : float, optional
        Largest |imaginary part| shown [rad/s] (default: all poles in the strip).

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(report)
    fig = _figure()
    ax = fig.add_subplot()
    worst = max(r["decay"] for r in report.vertices)
    left = -(max_real if max_real is not None else 5.0 * max(worst, 1.0))
    cmap = __import__("matplotlib").colormaps["tab10"]
    for k, row in enumerate(report.vertices):
        p = np.asarray(row["poles"], dtype=complex)
        p = p[p.real >= left]
        if max_imag is not None:
            p = p[np.abs(p.imag) <= max_imag]
        label = ", ".join(f"{n}={v:.3g}" for n, v in row["values"].items())
        ax.plot(p.real, p.imag, "x", color=cmap(k % 10), markersize=6,
                label=f"{label}: {row['decay']:.2f} 1/s")
    ax.axvline(-report.decay_lower_estimate, color="#d95f02", linestyle="--", linewidth=1)
    ax.axvline(0.0, color="#999999", linewidth=0.8)
    ax.set_xlabel("real part [1/s]")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title("slowest poles at the box's vertices (dashed: Lipschitz estimate of the "
                 "worst decay)",
                 fontsize=10)
    ax.legend(fontsize=6, loc="upper left")
    return fig


def plot_margin(report: RobustReport):
    """Decay rate along the ray of the destabilising values, against the box scale.

    Parameters
    ----------
    report : RobustReport
        What :func:`robust_analysis` returns (with a margin).

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check(report)
    m = report.margin
    fig = _figure(height=3.6)
    ax = fig.add_subplot()
    s, d = np.asarray(m["ray"]["scale"]), np.asarray(m["ray"]["decay"])
    if s.size:
        ax.plot(s, d, "o-", color="#1b9e77", markersize=3, label="decay along the ray")
    ax.axhline(0.0, color="#999999", linewidth=0.8)
    if np.isfinite(m.get("lower", np.nan)):
        ax.axvline(m["lower"], color="#d95f02", linestyle="--", linewidth=1,
                   label=f"margin, Lipschitz estimate {m['lower']:.3g}")
    if np.isfinite(m.get("upper", np.nan)):
        ax.axvline(m["upper"], color="#d62728", linestyle="-", linewidth=1,
                   label=f"margin upper bound {m['upper']:.3g}")
    ax.axvline(1.0, color="#222222", linestyle=":", linewidth=1, label="the box (scale 1)")
    ax.set_xlabel("box scale about the nominal point")
    ax.set_ylabel("decay rate [1/s]")
    ax.set_title(f"stability margin ({m.get('limited_by', '')})", fontsize=10)
    ax.legend(fontsize=8)
    return fig


def write_robust_figures(report: RobustReport, out, *, dpi=150):
    """Write ``robust_decay.png``, ``vertex_poles.png`` and (with a margin)
    ``margin.png`` into ``out``; returns ``{name: path}``.

    Parameters
    ----------
    report : RobustReport
        What :func:`robust_analysis` returns.
    out : str or os.PathLike
        Output folder, created if missing.
    dpi : int, optional
        Resolution of the figures (default 150).
    """
    _check(report)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures = {"robust_decay": plot_robust_decay(report),
               "vertex_poles": plot_vertex_poles(report)}
    if report.margin.get("ray", {}).get("scale"):
        figures["margin"] = plot_margin(report)
    paths = {}
    for name, fig in figures.items():
        paths[name] = out / f"{name}.png"
        _files.save_figure(fig, paths[name], dpi=dpi)
    return paths
