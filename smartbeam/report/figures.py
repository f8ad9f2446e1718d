"""Figures of the paper's maneuver (Figs. 2-8), from :class:`smartbeam.report.paper.PaperResult`.

Each function takes results and returns a :class:`matplotlib.figure.Figure`;
nothing here computes anything the metrics do not already hold.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _files
from .._compat import renamed_keywords
from .._lazy import mpl_figure

__all__ = [
    "plot_control_effort",
    "plot_fast_observer",
    "plot_hub_angle",
    "plot_hub_rate",
    "plot_slow_observer",
    "plot_tip_and_sensor",
    "write_paper_figures",
]

WITH = {"color": "#1f77b4", "lw": 1.3}
WITHOUT = {"color": "#d62728", "lw": 1.0, "alpha": 0.8}
#: The reference: dashed on top of the response it is compared with (drawn after it), so
#: that it shows where the two coincide.
REF = {"color": "k", "lw": 1.2, "ls": (0, (4, 3)), "zorder": 3}
EST = {"color": "#ff7f0e", "lw": 1.0, "ls": "--"}


def _sig(resp, name):
    return resp.outputs[name]


def _figure(rows, cols=1, height=2.4, width=6.4):
    fig = mpl_figure.Figure(figsize=(width, height * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    return fig, axes


def _mark_tf(ax, t_f):
    ax.axvline(t_f, color="0.5", lw=0.8, ls=":")


def _two_panel(result, top, bottom, *, legend_loc, title):
    """Two stacked panels of the with-PZT run; each panel a list of (signal fn, label, style)."""
    r, t_f = result.with_pzt, result.trajectory.t_f
    fig, ax = _figure(2)
    for axis, (curves, ylabel) in zip(ax[:, 0], (top, bottom), strict=True):
        for signal, label, style in curves:
            axis.plot(r.time, signal(r), label=label, **style)
        axis.set_ylabel(ylabel)
        _mark_tf(axis, t_f)
    if any(label for _, label, _ in top[0]):
        ax[0, 0].legend(loc=legend_loc)
    ax[1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{title}, {_maneuver_text(result)}")
    return fig


def _maneuver_text(result):
    traj = result.trajectory
    return f"{np.degrees(traj.theta_f - traj.theta_0):.4g} deg in {traj.t_f:.4g} s"


def _deg(name, minus=None):
    if minus is None:
        return lambda r: np.degrees(_sig(r, name))
    return lambda r: np.degrees(_sig(r, name) - _sig(r, minus))


def plot_hub_angle(result):
    """Fig. 2: hub angle and its tracking error.

    Parameters
    ----------
    result : PaperResult
        What :func:`run_paper_case` returns.
    """
    return _two_panel(
        result,
        ([(_deg("theta"), r"$\theta$", WITH), (_deg("theta_d"), r"$\theta_d$", REF)],
         "hub angle [deg]"),
        ([(_deg("theta", "theta_d"), None, WITH)], r"$\theta-\theta_d$ [deg]"),
        legend_loc="lower right", title="Hub angle tracking (Fig. 2)")


def plot_hub_rate(result):
    """Fig. 3: hub angular velocity and its tracking error.

    Parameters
    ----------
    result : PaperResult
        What :func:`run_paper_case` returns.
    """
    return _two_panel(
        result,
        ([(_deg("theta_dot"), r"$\dot\theta$", WITH),
          (_deg("theta_dot_d"), r"$\dot\theta_d$", REF)], "hub rate [deg/s]"),
        ([(_deg("theta_dot", "theta_dot_d"), None, WITH)],
         r"$\dot\theta-\dot\theta_d$ [deg/s]"),
        legend_loc="upper right", title="Hub rate tracking (Fig. 3)")


def _running_peak(time, values, window):
    """Largest |value| over the trailing window (the vibration envelope, for display)."""
    step = max(1, round(window / (time[1] - time[0])))
    padded = np.concatenate([np.zeros(step - 1), np.abs(values)])
    return np.lib.stride_tricks.sliding_window_view(padded, step).max(axis=1)


def plot_tip_and_sensor(result):
    """Fig. 4: tip deflection and sensor voltage, with and without the PZT loop.

    Left, the whole record: during the maneuver the quasi-steady deflection (the same
    in both runs) fills the scale and the curves overlap. Right, the same signals in
    the first second after ``t_f`` on their own scale (micrometres, millivolts), where
    the PZT loop's effect is. Bottom, the envelope of the residual tip vibration on a log scale,
    where the two decay rates can be read.

    Parameters
    ----------
    result : PaperResult
        What :func:`run_paper_case` returns.
    """
    t_f = result.trajectory.t_f
    fig = mpl_figure.Figure(figsize=(9.0, 7.2), layout="constrained")
    grid = fig.add_gridspec(3, 2)
    ax_tip, ax_tip_after = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    ax_v, ax_v_after = fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])
    ax_env = fig.add_subplot(grid[2, :])
    for resp, style, label in ((result.without_pzt, WITHOUT, "motor only"),
                               (result.with_pzt, WITH, "with PZT loop")):
        tip, v_ps, after = _sig(resp, "tip"), _sig(resp, "v_ps"), resp.time >= t_f
        ax_tip.plot(resp.time, 1e3 * tip, label=label, **style)
        ax_v.plot(resp.time, v_ps, label=label, **style)
        ax_tip_after.plot(resp.time[after], 1e6 * tip[after], label=label, **style)
        ax_v_after.plot(resp.time[after], 1e3 * v_ps[after], label=label, **style)
        envelope = _running_peak(resp.time[after], tip[after], 0.05)
        ax_env.semilogy(resp.time[after], 1e3 * np.maximum(envelope, 1e-12), label=label,
                        **style)
    ax_tip.set_ylabel("tip deflection [mm]")
    ax_v.set_ylabel(r"sensor voltage $v_{ps}$ [V]")
    ax_tip_after.set_ylabel(r"tip after $t_f$ [$\mu$m]")
    ax_v_after.set_ylabel(r"$v_{ps}$ after $t_f$ [mV]")
    ax_env.set_ylabel("residual |tip| envelope [mm]")
    ax_env.set_xlim(ax_tip.get_xlim())
    for a in (ax_tip_after, ax_v_after):  # the first second after t_f holds the difference
        a.set_xlim(t_f, min(t_f + 1.0, result.with_pzt.time[-1]))
    ax_tip.legend(loc="upper right")
    ax_env.legend(loc="upper right")
    for a in fig.axes:
        a.grid(True, alpha=0.3)
        a.set_xlabel("time [s]")
    for a in (ax_tip, ax_v, ax_env):
        _mark_tf(a, t_f)
    fig.suptitle(f"Tip vibration with and without the PZT loop (Fig. 4), "
                 f"{_maneuver_text(result)}")
    return fig


def plot_control_effort(result):
    """Fig. 5: hub torque and PZT actuator voltage.

    Parameters
    ----------
    result : PaperResult
        What :func:`run_paper_case` returns.
    """
    return _two_panel(
        result,
        ([(lambda r: _sig(r, "tau"), None, WITH)], r"hub torque $\tau$ [N m]"),
        ([(lambda r: _sig(r, "v_pa"), None, WITH)], r"PZT voltage $v_{pa}$ [V]"),
        legend_loc="upper right", title="Control effort (Fig. 5)")


def plot_slow_observer(result):
    """Fig. 6: estimation errors of the slow sliding-mode observer.

    Parameters
    ----------
    result : PaperResult
        What :func:`run_paper_case` returns.
    """
    return _two_panel(
        result,
        ([(_deg("theta", "theta_hat"), None, WITH)], r"$\theta-\hat\theta$ [deg]"),
        ([(_deg("theta_dot", "theta_dot_hat"), None, WITH)],
         r"$\dot\theta-\hat{\dot\theta}$ [deg/s]"),
        legend_loc="upper right", title="Slow observer errors (Fig. 6)")


def _fast_state_unit(result):
    """Unit of the fast states z = K_qq q (and eps dz/dt): that of K_qq times the modal
    coordinate, which the normalisation of the assumed modes sets."""
    arm = getattr(getattr(result.loop, "model", None), "arm", None)
    if getattr(arm, "normalization", "mass") == "tip":
        return "N"  # q in m (unit tip deflection), K_qq in N/m
    return r"kg$^{1/2}$ m/s$^2$"  # q in kg^1/2 m (unit modal mass), K_qq in 1/s^2


def plot_fast_observer(result, state="z_f1", *, zones=None):
    """Figs. 7 and 8: a fast state and its estimate, the error, and two zoomed zones.

    Parameters
    ----------
    result : PaperResult
    state : str, optional
        ``'z_f1'`` (Fig. 7) or ``'eps_dz_f1'`` (Fig. 8), or any other fast state.
    zones : list of (float, float), optional
        Time windows of the zoomed panels (default the first 0.3 s of the
        maneuver and 0.3 s around ``t_f``).
    """
    r, t_f = result.with_pzt, result.trajectory.t_f
    base = state.rstrip("0123456789")
    estimate = f"{base}_hat{state[len(base):]}"
    true, est = _sig(r, state), _sig(r, estimate)
    label = {"z_f": r"$z_{f,%s}$", "eps_dz_f": r"$\varepsilon\dot z_{f,%s}$"}.get(base, state)
    label = label % state[len(base):] if "%s" in label else label
    zones = zones or [(0.0, 0.3), (t_f - 0.1, t_f + 0.2)]
    fig = mpl_figure.Figure(figsize=(8.0, 6.0), layout="constrained")
    grid = fig.add_gridspec(3, 2)
    ax_state = fig.add_subplot(grid[0, :])
    ax_err = fig.add_subplot(grid[1, :])
    ax_state.plot(r.time, true, label="actual", **WITH)
    ax_state.plot(r.time, est, label="estimate", **EST)
    unit = _fast_state_unit(result)
    ax_state.set_ylabel(f"{label} [{unit}]")
    ax_state.legend(loc="upper right")
    ax_err.plot(r.time, true - est, **WITH)
    ax_err.set_ylabel(f"estimation error [{unit}]")
    ax_err.set_xlabel("time [s]")
    for k, (a, b) in enumerate(zones):
        ax = fig.add_subplot(grid[2, k])
        window = (r.time >= a) & (r.time <= b)
        ax.plot(r.time[window], true[window], **WITH)
        ax.plot(r.time[window], est[window], **EST)
        ax.set_title(f"Zone {'I' * (k + 1)}: {a:.2f}-{b:.2f} s", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{label} [{unit}]")
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"Fast observer: {label} (Fig. {7 if base == 'z_f' else 8}), "
                 f"{_maneuver_text(result)}")
    return fig


@renamed_keywords(out_dir="out")
def write_paper_figures(result, out, *, dpi=150):
    """Write Figs. 2-8 as PNG files.

    Parameters
    ----------
    result : dict
        What :func:`run_paper_case` returns.
    out : str or os.PathLike
        Directory, created if missing (``out_dir`` is its deprecated name).
    dpi : int, optional
        Resolution (default 150).

    Returns
    -------
    dict
        Figure name -> path.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "fig2_hub_angle": plot_hub_angle(result),
        "fig3_hub_rate": plot_hub_rate(result),
        "fig4_tip_sensor": plot_tip_and_sensor(result),
        "fig5_control": plot_control_effort(result),
        "fig6_slow_observer": plot_slow_observer(result),
        "fig7_fast_observer_z1": plot_fast_observer(result, "z_f1"),
        "fig8_fast_observer_eps_dz1": plot_fast_observer(result, "eps_dz_f1"),
    }
    paths = {}
    for name, fig in figures.items():
        path = out / f"{name}.png"
        _files.save_figure(fig, path, dpi=dpi)
        paths[name] = path
    return paths
