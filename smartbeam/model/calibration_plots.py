"""Figures of a calibration: measured against model, before and after the fit.

:func:`plot_calibration` takes a :class:`~smartbeam.model.calibration.CalibrationResult`
and returns a :class:`matplotlib.figure.Figure` (object API, no pyplot: nothing is
shown, nothing needs closing), one panel per measurement: natural frequencies and
damping ratios as relative errors per mode, a free decay as the record against the
decay with the model's frequencies and damping, a frequency response as a Bode
magnitude and phase.
"""

from __future__ import annotations

import textwrap

import numpy as np

from .._lazy import mpl_figure
from .calibration import CalibrationResult

__all__ = ["plot_calibration"]

_BEFORE = {"color": "#d95f02", "linestyle": (0, (4, 2)), "linewidth": 1.2}
_AFTER = {"color": "#1b9e77", "linestyle": "-", "linewidth": 1.4}
_MEASURED = {"color": "#222222", "marker": ".", "linestyle": "none", "markersize": 3}


def _frequencies_panel(ax, before, after):
    modes = np.asarray(before["modes"])
    width = 0.35
    for shift, item, style, label in ((-width / 2, before, _BEFORE, "before"),
                                      (width / 2, after, _AFTER, "after")):
        err = 100 * (item["model"] / item["measured"] - 1)
        ax.bar(modes + shift, err, width, color=style["color"], label=f"{label} fit")
    ax.axhline(0.0, color="#222222", linewidth=0.6)
    ax.set_xticks(modes)
    ax.set_xlabel("mode")
    ax.set_ylabel("model / measured - 1 [%]")
    hub = "hub locked" if before["hub"] == "locked" else "hub free"
    ax.set_title(f"natural frequencies ({hub})")
    ax.legend(loc="best")


def _decay_panel(ax, data, before, after):
    est = after["estimate"]
    t = data.time
    keep = t >= est.start
    ax.plot(t, data.signal, color="#222222", linewidth=0.8, label="record", zorder=3)
    for item, style, label in ((before, _BEFORE, "model before"),
                               (after, _AFTER, "model after")):
        ax.plot(t[keep], est.signal(t[keep], item["model"], item["model_damping"]),
                label=label, **style)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("signal")
    ax.set_title("free decay (amplitudes from the record)")
    ax.legend(loc="upper right")


def _frf_panels(ax_mag, ax_phase, before, after):
    f = before["frequency"]
    ax_mag.loglog(f, np.abs(before["measured"]), label="measured", **_MEASURED)
    ax_phase.semilogx(f, np.degrees(np.angle(before["measured"])), **_MEASURED)
    for item, style, label in ((before, _BEFORE, "model before"),
                               (after, _AFTER, "model after")):
        ax_mag.loglog(f, np.abs(item["model"]), label=label, **style)
        ax_phase.semilogx(f, np.degrees(np.angle(item["model"])), **style)
    inp, out = before["channel"]
    ax_mag.set_title(f"frequency response {inp} -> {out} (hub {before['hub']})")
    ax_mag.set_ylabel("magnitude")
    ax_phase.set_ylabel("phase [deg]")
    ax_phase.set_xlabel("frequency [Hz]")
    ax_mag.legend(loc="best")


def plot_calibration(result: CalibrationResult):
    """Measured against model before and after a calibration.

    Parameters
    ----------
    result : CalibrationResult

    Returns
    -------
    matplotlib.figure.Figure
        One panel per measurement (two, magnitude and phase, per frequency response).

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> from smartbeam.model.calibration import FrequencyData, calibrate
    >>> paper = ArmParameters.paper()
    >>> measured = FlexibleArm(paper.replace(tip_mass=0.02), 6).clamped_frequencies()[:3]
    >>> result = calibrate(paper, FrequencyData(measured), free=["tip_mass"])
    >>> fig = plot_calibration(result)
    >>> len(fig.axes)
    1
    """
    if not isinstance(result, CalibrationResult):
        raise ValueError(f"result must be a CalibrationResult, got {type(result).__name__}")
    before = result.predictions(result.initial)
    after = result.predictions()
    rows = sum(2 if b["kind"] == "frf" else 1 for b in before)
    fig = mpl_figure.Figure(figsize=(7.0, 2.6 * rows + 0.4), layout="constrained")
    axes = fig.subplots(rows, 1, squeeze=False)[:, 0]
    row = 0
    for raw, b, a in zip(result.raw_measurements, before, after, strict=True):
        if b["kind"] == "frf":
            _frf_panels(axes[row], axes[row + 1], b, a)
            row += 2
            continue
        if b["kind"] == "free-decay":
            _decay_panel(axes[row], raw, b, a)
        else:
            _frequencies_panel(axes[row], b, a)
        row += 1
    fig.suptitle("\n".join(textwrap.wrap(f"calibration of {', '.join(result.free)}", 70)),
                 fontsize=10)
    return fig
