"""Figures of the analysis: Bode plots, pole-zero maps and mode shapes.

Every function takes a model (or the results of :mod:`smartbeam.model.analysis`)
and returns its :class:`matplotlib.figure.Figure` or python-control
:class:`~control.ControlPlot`; nothing is shown or printed. Figures are built
with the matplotlib object API (``matplotlib.figure.Figure``), not pyplot: they
are not registered with any GUI backend, need no closing, and render to files
with :meth:`~matplotlib.figure.Figure.savefig` under any backend.

Colours and line styles are shared by all figures: :data:`STYLE`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import _files, _validate
from .._compat import renamed_keywords
from .._lazy import control, mpl, mpl_figure
from .analysis import (
    as_arm,
    as_model,
    available_channels,
    default_channels,
    frequency_responses,
    mode_shape_data,
    pole_zero_data,
)
from .calibration_plots import plot_calibration

__all__ = [
    "STYLE",
    "plot_bode",
    "plot_calibration",
    "plot_mode_shapes",
    "plot_pole_zero",
    "write_analysis_figures",
]

#: Line styles of the figures (colour-blind safe "Dark2" colours).
STYLE = {
    "full": {"color": "#222222", "linestyle": "-", "linewidth": 1.6},
    "slow": {"color": "#d95f02", "linestyle": (0, (5, 2)), "linewidth": 1.5},
    "fast": {"color": "#1b9e77", "linestyle": (0, (1.5, 1.5)), "linewidth": 1.8},
    "free": {"color": "#7570b3", "linestyle": (0, (1, 2)), "linewidth": 0.8},
    "locked": {"color": "#999999", "linestyle": (0, (4, 2)), "linewidth": 0.7},
    "bandwidth": {"color": "#e7298a", "linestyle": "-", "linewidth": 0.9},
    "pole": {"color": "#d62728"},
    "zero": {"color": "#1f5fa8"},
    "patch": {"color": "#e6e0c8"},
    "modes": ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02"),
}

_RC = {
    "font.size": 9.0,
    "axes.labelsize": 9.0,
    "axes.titlesize": 9.5,
    "figure.titlesize": 10.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "axes.grid": True,
    "grid.color": "0.88",
    "grid.linewidth": 0.6,
    "legend.framealpha": 0.92,
    "legend.edgecolor": "0.8",
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.03,
}

#: TeX names and units of the signals.
_SIGNALS = {
    "tau": (r"\tau", "N m"),
    "v_pa": (r"v_{pa}", "V"),
    "theta": (r"\theta", "rad"),
    "v_ps": (r"v_{ps}", "V"),
    "tip": (r"w_{tip}", "m"),
}
_WORDS = {
    "tau": "hub torque", "v_pa": "actuator voltage", "theta": "hub angle",
    "v_ps": "sensor voltage", "tip": "tip deflection",
}
_HZ = 1.0 / (2.0 * math.pi)


def _tex(signal):
    return _SIGNALS.get(signal, (signal.replace("_", r"\_"), ""))[0]


def _unit(signal):
    return _SIGNALS.get(signal, ("", "-"))[1]


def _channel_tex(inp, out):
    return rf"${_tex(inp)} \to {_tex(out)}$"


def _ratio_unit(out, inp):
    num, den = _unit(out), _unit(inp)
    return f"{num}/({den})" if " " in den else f"{num}/{den}"


def _channel_words(inp, out):
    return (f"{_WORDS.get(inp, inp).capitalize()} ${_tex(inp)}$ $\\to$ "
            f"{_WORDS.get(out, out)} ${_tex(out)}$")


# ------------------------------------------------------------------------ Bode
def plot_bode(model, channel, omega=None, *, bandwidth=None, mark_frequencies=True):
    """Bode plot of one channel: the full model with its slow and fast models overlaid.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
        The split model (a FlexibleArm is split first).
    channel : str
        ``'<input>-><output>'``, e.g. ``'tau->theta'``, ``'tau->tip'`` or
        ``'v_pa->v_ps'``.
    omega : array_like, optional
        Frequencies [rad/s], > 0 (default
        :func:`smartbeam.model.analysis.frequency_grid`).
    bandwidth : float, optional
        Slow closed-loop bandwidth [rad/s]: drawn as a vertical line and sets
        the lower end of the default grid.
    mark_frequencies : bool, optional
        Draw thin vertical lines at the free-hub and hub-locked natural
        frequencies (default True).

    Returns
    -------
    control.ControlPlot
        From ``control.bode_plot`` (magnitude in dB, frequency in Hz, phase in
        degrees); ``.lines[0, 0]`` holds one line per model (full, slow,
        fast, as available), ``.figure`` the figure.

    Raises
    ------
    ValueError
        On an unknown channel (the message lists the allowed ones).

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> cplt = plot_bode(model, 'tau->theta')
    >>> cplt.axes.shape, len(cplt.lines[0, 0])
    ((2, 1), 2)
    """
    model = as_model(model)
    arm = model.arm
    resp = frequency_responses(model, omega, [channel], bandwidth=bandwidth)
    ((name, frds),) = resp.items()
    inp, out = name.split("->")
    keys = list(frds)  # 'full', then 'slow' and/or 'fast'
    with mpl.rc_context(_RC):
        fig = mpl_figure.Figure(figsize=(6.4, 5.0), layout="constrained")
        axes = fig.subplots(2, 1, sharex=True, squeeze=False)
        cplt = control.bode_plot(
            [frds[k] for k in keys], ax=axes, dB=True, Hz=True, deg=True, grid=True,
            legend_loc=False, rcParams=_RC,
            magnitude_label=rf"$|{_tex(out)}/{_tex(inp)}|$ [dB re 1 {_ratio_unit(out, inp)}]",
            phase_label="Phase [deg]", freq_label="Frequency [Hz]",
        )
        ax_mag, ax_phase = cplt.axes[0, 0], cplt.axes[1, 0]
        for key, line in zip(keys, cplt.lines[0, 0], strict=True):
            line.set(**STYLE[key], zorder=3 if key == "full" else 4)
        for key, line in zip(keys, cplt.lines[1, 0], strict=True):
            line.set(**STYLE[key], zorder=3 if key == "full" else 4)
        handles = list(cplt.lines[0, 0])
        if mark_frequencies:
            for key, freqs, label in (("free", arm.natural_frequencies(), "free-hub modes"),
                                      ("locked", arm.clamped_frequencies(),
                                       "hub-locked modes")):
                for ax in (ax_mag, ax_phase):
                    for k, f in enumerate(freqs):
                        line = ax.axvline(f, **STYLE[key], zorder=1,
                                          label=label if k == 0 else "_nolegend_")
                        if k == 0 and ax is ax_mag:
                            handles.append(line)
        if bandwidth is not None:
            for ax in (ax_mag, ax_phase):
                line = ax.axvline(bandwidth * _HZ, **STYLE["bandwidth"], zorder=2,
                                  label="slow bandwidth")
            handles.append(ax_mag.get_lines()[-1])
        w = frds["full"].omega
        ax_mag.set_xlim(w[0] * _HZ, w[-1] * _HZ)
        legend = ax_mag.legend(handles=handles, loc="best", handlelength=2.6)
        cplt.legend = np.array([[legend], [None]], dtype=object)
        cplt.set_plot_title(
            f"{_channel_words(inp, out)}: full model and two-time-scale models "
            f"({arm.n_modes} modes)", frame="figure",
        )
    return cplt


# ------------------------------------------------------------------ pole-zero
def _upper(roots, tol):
    roots = np.asarray(roots, dtype=complex)
    return roots[roots.imag > tol]


def plot_pole_zero(model, channels=None):
    """Pole-zero maps of SISO channels of the full model (upper half plane).

    Each channel gets a map (Re s against Im s, with Im s also in Hz on the
    right; poles x, zeros o; the conjugates below the real axis are omitted)
    and, beneath it, the flexible poles and zeros in ascending frequency, which
    shows the pole-zero interlacing of the collocated channels even where a
    pole and a zero lie too close to tell apart on the map.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
    channels : sequence of str, optional
        Default ``('tau->theta', 'v_pa->v_ps')`` (those the arm has).

    Returns
    -------
    matplotlib.figure.Figure
        Two axes per channel (map, then frequency order), in that order in
        ``fig.axes``. An unknown channel raises ValueError (as in :func:`plot_bode`).

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> fig = plot_pole_zero(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> len(fig.axes)
    4
    """
    arm = as_arm(model)
    full = arm.linear_system()
    if channels is None:
        allowed = available_channels(full)
        channels = [c for c in ("tau->theta", "v_pa->v_ps") if c in allowed]
    elif isinstance(channels, str):
        channels = [channels]
    data = [(c, pole_zero_data(arm, c)) for c in channels]  # validates the names
    ncol = len(data)
    with mpl.rc_context(_RC):
        fig = mpl_figure.Figure(figsize=(3.4 * ncol + 0.4, 5.6), layout="constrained")
        grid = fig.add_gridspec(2, ncol, height_ratios=(4.2, 1.0))
        for col, (channel, pz) in enumerate(data):
            inp, out = channel.split("->")
            ax = fig.add_subplot(grid[0, col])
            ladder = fig.add_subplot(grid[1, col])
            poles, zeros = np.asarray(pz.poles), np.asarray(pz.zeros)
            scale = max(1.0, float(np.max(np.abs(poles))))
            tol = 1e-9 * scale
            p_up, z_up = _upper(poles, tol), _upper(zeros, tol)
            n_p0 = int(np.sum(np.abs(poles) <= tol))
            n_z0 = int(np.sum(np.abs(zeros) <= tol))
            p_axis = poles[(np.abs(poles.imag) <= tol) & (np.abs(poles) > tol)]
            z_axis = zeros[(np.abs(zeros.imag) <= tol) & (np.abs(zeros) > tol)]
            p_plot = np.r_[p_up, p_axis, np.zeros(min(n_p0, 1))]
            z_plot = np.r_[z_up, z_axis, np.zeros(min(n_z0, 1))]

            for f in np.abs(p_up):
                ax.axhline(f, color=STYLE["pole"]["color"], lw=0.5, alpha=0.35, zorder=1)
            for f in np.abs(z_up):
                ax.axhline(f, color=STYLE["zero"]["color"], lw=0.5, alpha=0.35,
                           ls=(0, (3, 2)), zorder=1)
            ax.axvline(0.0, color="0.3", lw=0.7, zorder=1)
            ax.axhline(0.0, color="0.3", lw=0.7, zorder=1)
            ax.plot(p_plot.real, p_plot.imag, "x", ms=8, mew=1.6, zorder=4, label="poles",
                    **STYLE["pole"])
            ax.plot(z_plot.real, z_plot.imag, "o", ms=8, mew=1.4, mfc="none", zorder=3,
                    label="zeros", **STYLE["zero"])
            extent = float(np.max(np.abs(np.r_[p_plot.imag, z_plot.imag, 1.0])))
            reals = np.r_[p_plot.real, z_plot.real, -1e-3 * extent]
            left = 1.35 * float(np.min(reals))
            ax.set_xlim(left, -0.45 * left)
            ax.set_ylim(-0.04 * extent, 1.08 * extent)
            if n_p0 or n_z0:
                parts = []
                if n_p0:
                    parts.append(f"{n_p0} pole{'s' * (n_p0 > 1)}")
                if n_z0:
                    parts.append(f"{n_z0} zero{'s' * (n_z0 > 1)}")
                note = "\n+ ".join(parts) + " at 0"
                if n_p0 and n_z0:
                    note += "\n(cancel)"
                elif n_p0 == 2:
                    note += "\n(rigid body)"
                ax.annotate(note, xy=(0.0, 0.0), xytext=(8, 8), textcoords="offset points",
                            ha="left", va="bottom", fontsize=7, color="0.25")
            ax.set_xlabel(r"Re $s$ [1/s]")
            if col == 0:
                ax.set_ylabel(r"Im $s$ [rad/s]")
            sec = ax.secondary_yaxis("right", functions=(lambda w: w * _HZ,
                                                         lambda f: f / _HZ))
            if col == ncol - 1:
                sec.set_ylabel(r"Im $s$ / $2\pi$ [Hz]")
            kind = "collocated" if (inp, out) in (("tau", "theta"), ("v_pa", "v_ps")) \
                else "non-collocated"
            ax.set_title(f"{_channel_tex(inp, out)} ({kind})")
            ax.legend(loc="lower left")

            # frequency order of the flexible roots
            roots = sorted([(abs(s), "p") for s in p_up] + [(abs(s), "z") for s in z_up])
            for k, (_, kind) in enumerate(roots):
                if kind == "p":
                    ladder.plot(k, 0, "x", ms=7, mew=1.5, **STYLE["pole"])
                else:
                    ladder.plot(k, 0, "o", ms=7, mew=1.3, mfc="none", **STYLE["zero"])
            ladder.plot(range(len(roots)), np.zeros(len(roots)), color="0.6", lw=0.6, zorder=0)
            ladder.set_xticks(range(len(roots)))
            ladder.set_xticklabels([f"{w * _HZ:.2f}" for w, _ in roots], rotation=45,
                                   fontsize=7)
            ladder.set_yticks([])
            ladder.set_xlim(-0.6, len(roots) - 0.4)
            ladder.set_ylim(-1.0, 1.0)
            ladder.grid(False)
            for spine in ("left", "right", "top"):
                ladder.spines[spine].set_visible(False)
            ladder.set_xlabel("flexible poles and zeros in frequency order [Hz]")
        fig.suptitle(f"Pole-zero maps of the full model ({arm.n_modes} modes, "
                     "upper half plane)")
    return fig


# ---------------------------------------------------------------- mode shapes
def plot_mode_shapes(arm, n=3):
    """Mode shapes with the hub free and with the hub locked (two panels).

    Parameters
    ----------
    arm : FlexibleArm or TwoTimeScaleModel
    n : int, optional
        Number of modes, 1 to ``arm.n_modes`` (default 3, capped at n_modes).

    Returns
    -------
    matplotlib.figure.Figure
        Two axes (free hub, hub locked), ``n`` mode lines each; the spans of
        the PZT patches are shaded.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> fig = plot_mode_shapes(FlexibleArm(ArmParameters.paper(), n_modes=4), n=3)
    >>> len(fig.axes)
    2
    """
    arm = as_arm(arm)
    if isinstance(n, (int, np.integer)) and not isinstance(n, bool):
        n = min(int(n), arm.n_modes) if n >= 1 else n
    datasets = [mode_shape_data(arm, n=n, hub=hub) for hub in ("free", "locked")]
    params = arm.params
    length = params.beam.length
    with mpl.rc_context(_RC):
        fig = mpl_figure.Figure(figsize=(7.0, 3.5 + 0.16 * math.ceil(n / 2)), layout="constrained")
        axes = fig.subplots(1, 2, sharey=True)
        titles = {"free": r"Free hub (absolute displacement $x\theta + w$)",
                  "locked": "Hub locked (clamped root)"}
        for ax, data in zip(axes, datasets, strict=True):
            spans = {}
            for name, patch in params.patches.items():
                spans.setdefault((patch.start, patch.end), []).append(name)
            for (start, end), names in spans.items():
                ax.axvspan(start, end, zorder=0, lw=0, **STYLE["patch"])
                ax.text(0.5 * (start + end), 0.97, "PZT " + " / ".join(names),
                        transform=ax.get_xaxis_transform(), rotation=90, ha="center",
                        va="top", fontsize=7, color="0.35")
            ax.axhline(0.0, color="0.35", lw=0.7, zorder=1)
            for j in range(data.shapes.shape[1]):
                color = STYLE["modes"][j % len(STYLE["modes"])]
                ax.plot(data.x, data.shapes[:, j], color=color, lw=1.6, zorder=3,
                        label=f"mode {j + 1}: {data.frequencies[j]:.2f} Hz")
            ax.set_xlim(0.0, length)
            ax.set_xlabel("Position along the beam $x$ [m]")
            ax.set_title(titles[data.hub])
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=min(2, n),
                      columnspacing=1.2, handlelength=1.6, frameon=False)
        axes[0].set_ylabel("Displacement (tip = 1)")
        fig.suptitle(f"Mode shapes of the arm ({arm.n_modes} assumed modes)")
    return fig


# ---------------------------------------------------------------------- files
_BODE_FILES = {"tau->theta": "bode_tau_theta", "tau->tip": "bode_tau_tip",
               "v_pa->v_ps": "bode_vpa_vps"}


@renamed_keywords(out_dir="out")
def write_analysis_figures(model, out, bandwidth=None, *, dpi=150):
    """Write the analysis figures as PNG files.

    Files: ``bode_tau_theta.png``, ``bode_tau_tip.png``, ``bode_vpa_vps.png``
    (if the arm has both patches), ``pole_zero.png`` and ``mode_shapes.png``.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
    out : str or os.PathLike
        Directory, created if missing (``out_dir`` is its deprecated name).
    bandwidth : float, optional
        Slow closed-loop bandwidth [rad/s], marked on the Bode plots.
    dpi : int, optional
        Resolution (default 150).

    Returns
    -------
    dict
        Figure name (file stem) -> :class:`pathlib.Path` of the file written.

    Examples
    --------
    >>> import tempfile
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     paths = write_analysis_figures(model, tmp)
    ...     sorted(paths)
    ['bode_tau_theta', 'bode_tau_tip', 'bode_vpa_vps', 'mode_shapes', 'pole_zero']
    """
    model = as_model(model)
    dpi = _validate.real("dpi", dpi, low=10, high=1200)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"out must be a directory, got the file {str(out)!r}")
    out.mkdir(parents=True, exist_ok=True)
    figures = {}
    for channel in default_channels(model):
        figures[_BODE_FILES[channel]] = plot_bode(model, channel, bandwidth=bandwidth).figure
    figures["pole_zero"] = plot_pole_zero(model)
    figures["mode_shapes"] = plot_mode_shapes(model.arm, n=min(3, model.n_modes))
    paths = {}
    for name, fig in figures.items():
        path = out / f"{name}.png"
        with mpl.rc_context(_RC):
            _files.save_figure(fig, path, dpi=dpi)
        fig.clear()  # figures are not pyplot-managed: clearing frees them
        paths[name] = path
    return paths
