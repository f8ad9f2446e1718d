"""Where the PZT pays off: the settling-time ratio without / with PZT control over arms and
maneuvers.

:func:`pzt_payoff` runs one design on a grid of plants and maneuvers, with and without
its PZT loop, and compares the tip settling times into a band relative to the
maneuver's peak deflection (:data:`smartbeam.loop.metrics.RELATIVE_BANDS`, 0.5 % by
default): over hub inertia x maneuver time, and over payload. A ratio of 2 means the
PZT loop settles twice as fast as the motor alone. The runs are batched
(:func:`smartbeam.loop.simulate_batch`); :func:`plot_pzt_payoff` draws the result.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import _json, _validate
from .._lazy import mpl_figure
from ..design.uncertainty import apply_plant_values
from ..exceptions import InputTypeError
from ..loop.batch import simulate_batch
from ..loop.factory import build_loop
from ..loop.layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE
from ..loop.metrics import RELATIVE_BANDS
from ..model.parameters import ArmParameters
from ..trajectory import QuinticTrajectory

__all__ = ["PZTPayoff", "plot_pzt_payoff", "pzt_payoff"]


def _ratio(without, with_):
    """without / with, inf if only the PZT loop settles at once, NaN if neither settles."""
    a, b = np.asarray(without, dtype=float), np.asarray(with_, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = a / b
    r = np.where((b == 0) & (a > 0), np.inf, r)
    r = np.where(np.isinf(a) & np.isinf(b), np.nan, r)
    return np.where((a == 0) & (b == 0), np.nan, r)


@dataclasses.dataclass(frozen=True)
class PZTPayoff:
    """Settling times with and without the PZT loop over a grid (see :func:`pzt_payoff`).

    Attributes
    ----------
    hub_inertia, maneuver_time, tip_mass : ndarray
        The grid [kg m^2], [s], [kg].
    with_pzt, without_pzt : dict
        ``map``: settling times over (hub_inertia, maneuver_time), shape
        (n_hub, n_time); ``payload``: over tip_mass at the nominal hub and the
        payload maneuver time, shape (n_tip,) [s] (inf: not settled by the end of
        the record; NaN: diverged).
    ratio_map, ratio_payload : ndarray
        ``without_pzt / with_pzt``.
    metric : str
        The settling metric (a key of :data:`~smartbeam.loop.metrics.RELATIVE_BANDS`).
    settings : dict

    Examples
    --------
    >>> import numpy as np
    >>> res = PZTPayoff(np.array([0.1]), np.array([2.0]), np.array([0.0]),
    ...                 {"map": np.array([[0.3]]), "payload": np.array([0.3])},
    ...                 {"map": np.array([[0.6]]), "payload": np.array([0.5])},
    ...                 np.array([[2.0]]), np.array([0.5 / 0.3]), "tip_settling_time_05pct_s", {})
    >>> float(res.ratio_map[0, 0])
    2.0
    """

    hub_inertia: np.ndarray
    maneuver_time: np.ndarray
    tip_mass: np.ndarray
    with_pzt: dict
    without_pzt: dict
    ratio_map: np.ndarray
    ratio_payload: np.ndarray
    metric: str
    settings: dict

    def to_dict(self):
        """JSON-ready dict (conventions of :mod:`smartbeam._json`)."""
        return _json.encode({f.name: getattr(self, f.name) for f in dataclasses.fields(self)})


def pzt_payoff(design, params=None, *, hub_inertia=(0.05, 0.1, 0.2, 0.5, 1.0),
               maneuver_time=(0.7, 1.0, 1.5, 2.0, 3.0),
               tip_mass=(0.0, 0.05, 0.1, 0.2, 0.3, 0.5), payload_time=2.0,
               theta_f_deg=60.0, settle_time=4.0, plant_modes=DEFAULT_PLANT_MODES,
               sample_rate=DEFAULT_SAMPLE_RATE,
               metric="tip_settling_time_05pct_s"):
    """Settling-time ratio without / with PZT control over hub inertia x maneuver time and
    over payload, for one design.

    Parameters
    ----------
    design : DesignSet
        The gains (the nominal or a robust design); every plant of the grid runs them.
    params : ArmParameters, optional
        The arm the design was made for (default the paper's); the grid's values are
        applied to it for the plants.
    hub_inertia : sequence of float, optional
        Hub inertias of the map [kg m^2].
    maneuver_time : sequence of float, optional
        Durations t_f of the quintic maneuver [s].
    tip_mass : sequence of float, optional
        Payloads of the second study [kg] (nominal hub, ``payload_time``).
    payload_time : float, optional
        Maneuver time of the payload study [s].
    theta_f_deg : float, optional
        Maneuver angle [deg].
    settle_time : float, optional
        Simulated time after t_f [s].
    plant_modes : int, optional
        Modes of the validation plants.
    sample_rate : float, optional
        Loop rate [Hz].
    metric : str, optional
        A key of :data:`~smartbeam.loop.metrics.RELATIVE_BANDS` (default the 0.5 % band).

    Returns
    -------
    PZTPayoff

    Raises
    ------
    ValueError
        If an argument is invalid.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 3))
    >>> res = pzt_payoff(smartbeam.default_design(model), hub_inertia=(0.1,),
    ...                  maneuver_time=(2.0,), tip_mass=(0.0,), plant_modes=4,
    ...                  sample_rate=2000.0, settle_time=1.5)
    >>> res.ratio_map.shape, bool(res.ratio_map[0, 0] > 1.0)
    ((1, 1), True)
    """
    if metric not in RELATIVE_BANDS:
        raise ValueError(f"metric must be one of {sorted(RELATIVE_BANDS)}, got {metric!r}")
    params = ArmParameters.paper() if params is None else params
    hubs = np.asarray(hub_inertia, dtype=float).ravel()
    times = np.asarray(maneuver_time, dtype=float).ravel()
    tips = np.asarray(tip_mass, dtype=float).ravel()
    for name, arr in (("hub_inertia", hubs), ("maneuver_time", times)):
        if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise ValueError(f"{name} must be a non-empty sequence of numbers > 0")
    if not np.all(np.isfinite(tips)) or np.any(tips < 0):
        raise ValueError("tip_mass must be a sequence of numbers >= 0")
    settle_time = _validate.real("settle_time", settle_time, low=0, low_open=True, unit="[s]")

    def loops_for(values_list):
        out = []
        for values in values_list:
            plant = apply_plant_values(params, values)
            for pzt in (True, False):
                out.append(build_loop(design, params, plant_modes=plant_modes,
                                      plant_params=plant, sample_rate=sample_rate, pzt=pzt,
                                      certify="off"))
        return out

    def settle(loops, t_f):
        traj = QuinticTrajectory.from_degrees(0.0, theta_f_deg, float(t_f))
        res = simulate_batch(loops, traj, traj.t_f + settle_time)
        m = np.asarray(res.metrics[metric], dtype=float)
        return m[0::2], m[1::2]

    grid_loops = loops_for([{"hub_inertia": h} for h in hubs])
    w_map = np.zeros((hubs.size, times.size))
    wo_map = np.zeros_like(w_map)
    for j, t_f in enumerate(times):
        w_map[:, j], wo_map[:, j] = settle(grid_loops, t_f)
    if tips.size:
        w_pay, wo_pay = settle(loops_for([{"tip_mass": m} for m in tips]), payload_time)
    else:
        w_pay = wo_pay = np.zeros(0)
    return PZTPayoff(
        hub_inertia=hubs, maneuver_time=times, tip_mass=tips,
        with_pzt={"map": w_map, "payload": w_pay},
        without_pzt={"map": wo_map, "payload": wo_pay},
        ratio_map=_ratio(wo_map, w_map), ratio_payload=_ratio(wo_pay, w_pay), metric=metric,
        settings={"theta_f_deg": float(theta_f_deg), "settle_time": float(settle_time),
                  "payload_time": float(payload_time), "plant_modes": int(plant_modes),
                  "sample_rate": float(sample_rate), "nominal_hub_inertia": params.hub_inertia,
                  "band": RELATIVE_BANDS[metric]},
    )


def plot_pzt_payoff(result: PZTPayoff, *, label=None, fig=None):
    """Two panels: the ratio over hub inertia x maneuver time, and over payload.

    A cell where only the PZT loop settles within the record reads "PZT only", one
    where neither settles "-".

    Parameters
    ----------
    result : PZTPayoff
    label : str, optional
        Title prefix (e.g. which design).
    fig : matplotlib.figure.Figure, optional
        Draw into this figure (two new axes side by side).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(result, PZTPayoff):
        raise InputTypeError(f"result must be a PZTPayoff, got {type(result).__name__}")
    fig = mpl_figure.Figure(figsize=(9.0, 3.8), layout="constrained") if fig is None else fig
    ax1, ax2 = fig.subplots(1, 2, width_ratios=(1.3, 1.0))
    finite = np.where(np.isfinite(result.ratio_map), result.ratio_map, np.nan)
    top = max(2.0, np.nanmax(finite) if np.any(np.isfinite(finite)) else 2.0)
    # inf: only the PZT loop settles (drawn at the top of the scale); NaN: neither does
    shown = np.where(np.isposinf(result.ratio_map), top, finite)
    mesh = ax1.imshow(shown, origin="lower", aspect="auto", cmap="viridis",
                      vmin=min(1.0, np.nanmin(finite) if np.any(np.isfinite(finite)) else 1.0),
                      vmax=top)
    ax1.set_xticks(range(result.maneuver_time.size),
                   [f"{t:g}" for t in result.maneuver_time])
    ax1.set_yticks(range(result.hub_inertia.size), [f"{h:g}" for h in result.hub_inertia])
    for i in range(result.hub_inertia.size):
        for j in range(result.maneuver_time.size):
            r = result.ratio_map[i, j]
            text = "PZT only" if np.isposinf(r) else ("-" if not np.isfinite(r) else f"{r:.2f}")
            ax1.text(j, i, text, ha="center", va="center", fontsize=8,
                     color="white" if np.isfinite(r) and r < 0.7 * top else "black")
    ax1.set_xlabel("maneuver time t_f [s]")
    ax1.set_ylabel("hub inertia [kg m^2]")
    fig.colorbar(mesh, ax=ax1, label="settling time: motor only / with PZT")
    band = 100 * result.settings.get("band", RELATIVE_BANDS[result.metric])
    ax1.set_title(f"{label + ': ' if label else ''}{band:g} % band", fontsize=10)
    ax2.plot(result.tip_mass, result.ratio_payload, "o-", color="#1b9e77")
    ax2.axhline(1.0, color="#999999", linewidth=0.8)
    ax2.axhline(2.0, color="#d95f02", linewidth=0.8, linestyle="--")
    ax2.set_xlabel("payload [kg]")
    ax2.set_ylabel("motor only / with PZT")
    ax2.set_title(f"over payload (t_f = {result.settings.get('payload_time', 2.0):g} s)",
                  fontsize=10)
    return fig
