"""Export the discrete controller for an embedded implementation.

:func:`export_controller` writes everything a microcontroller needs to run the
composite controller (or a :class:`~smartbeam.loop.compensator.CompensatorLoop`
compensator) at a given sample rate: the observers' zero-order-hold
matrices, the gains, limits and boundary layers, and the order of the
operations of one sample, as a plain JSON-serialisable dict (numbers as
decimal floats that round-trip exactly). No smartbeam code is needed to run
it: :func:`reference_step` is the whole algorithm in a few lines of numpy, and
the tests check that a plain re-implementation from the JSON alone reproduces
the simulated controller outputs.

One sample of the composite controller (inputs: encoder angle ``theta_m``,
sensor voltage ``v_ps_m``, reference ``theta_d, theta_d_dot, theta_d_ddot``;
state: slow observer ``x_s`` (2), fast observer ``x_f`` (2n))::

    e     = theta_m - theta_d
    e_dot = x_s[1] - theta_d_dot
    sigma = slope * e + e_dot
    tau   = clip(inertia * (theta_d_ddot - slope * e_dot)
                 - switching_gain * clip(sigma / boundary_layer, -1, 1), -tau_max, tau_max)
    v_pa  = clip(kpg * tau - K . x_f, -v_max, v_max)
    sw_s  = clip((theta_m - x_s[0]) / slow_boundary, -1, 1)
    sw_f  = clip((v_ps_m - C_f . x_f) / fast_boundary, -1, 1)
    x_s   = Phi_s x_s + Gamma_s [tau, theta_m, sw_s]
    x_f   = Phi_f x_f + Gamma_f [v_pa, tau, v_ps_m, sw_f]
    output tau, v_pa (held until the next sample)

Initial state: ``x_s = [theta_m(0), 0]``, ``x_f = 0``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .base import _zoh
from .compensator import CompensatorLoop
from .composite import CompositeLoop

__all__ = [
    "FORMAT",
    "export_controller",
    "load_controller",
    "reference_step",
    "write_controller",
]

#: Name and version of the exported format.
FORMAT = {"name": "smartbeam-discrete-controller", "version": 1}

_ALGORITHM_COMPOSITE = [
    "e = theta_m - theta_d",
    "e_dot = x_s[1] - theta_d_dot",
    "sigma = slow_law.slope * e + e_dot",
    "tau = clip(slow_law.inertia * (theta_d_ddot - slow_law.slope * e_dot) - "
    "slow_law.switching_gain * clip(sigma / slow_law.boundary_layer, -1, 1), "
    "-slow_law.torque_limit, slow_law.torque_limit)",
    "v_pa = clip(fast_law.kpg * tau - dot(fast_law.gain, x_f), -fast_law.voltage_limit, "
    "fast_law.voltage_limit)   (v_pa = 0 without fast_law)",
    "sw_s = clip((theta_m - dot(slow_observer.C, x_s)) / slow_observer.boundary, -1, 1)",
    "sw_f = clip((v_ps_m - dot(fast_observer.C, x_f)) / fast_observer.boundary, -1, 1)",
    "x_s = slow_observer.Phi @ x_s + slow_observer.Gamma @ [tau, theta_m, sw_s]",
    "x_f = fast_observer.Phi @ x_f + fast_observer.Gamma @ "
    "([v_pa] if fast_observer.inputs[0] == 'v_pa' else []) + [tau, v_ps_m, sw_f]",
    "output tau, v_pa; hold them until the next sample",
]

_ALGORITHM_COMPENSATOR = [
    "e, e_dot, sigma, tau, sw_s and x_s as for the composite controller",
    "v_pa = clip(dot(compensator.C, x_c) + compensator.D * v_ps_m, -compensator.voltage_limit, "
    "compensator.voltage_limit)",
    "x_c = compensator.A @ x_c + compensator.B * v_ps_m",
    "output tau, v_pa; hold them until the next sample",
]


def _floats(a):
    return np.asarray(a, dtype=float).tolist()


def _check_rate(loop, sample_rate):
    if sample_rate is None:
        return loop.dt
    if not (isinstance(sample_rate, (int, float)) and math.isfinite(sample_rate)
            and sample_rate > 0):
        raise ValueError(f"sample_rate must be a finite number > 0 [Hz], got {sample_rate!r}")
    # the same limits the simulated loop obeys (aliasing, fastest loop pole)
    f_plant = float(loop.plant.natural_frequencies()[-1])
    f_loop = float(np.max(np.abs(loop.closed_loop_poles()))) / (2 * math.pi) \
        if hasattr(loop, "closed_loop_poles") else 0.0
    needed = max(2.0 * f_plant, 10.0 * f_loop)
    if sample_rate < needed:
        raise ValueError(
            f"sample_rate {sample_rate:g} Hz is too slow for this loop: it must be >= "
            f"{needed:.4g} Hz (twice the plant's highest mode, ten times the fastest observer "
            "or fast-loop pole)")
    return 1.0 / float(sample_rate)


def _slow_parts(loop, dt):
    slow = loop.controller.slow if isinstance(loop, CompositeLoop) else loop.slow
    tau_max = min(slow.torque_limit, loop.plant.params.torque_limit)
    phi, gamma = loop.slow_observer.discretize(dt)
    law = {"slope": slow.slope, "switching_gain": slow.switching_gain,
           "boundary_layer": slow.boundary_layer, "inertia": slow.inertia,
           "torque_limit": tau_max}
    observer = {"Phi": _floats(phi), "Gamma": _floats(gamma),
                "inputs": ["tau", "theta_m", "sw_s"], "C": _floats(loop.slow_observer.C),
                "boundary": loop.slow_observer.boundary,
                "states": ["theta_hat", "theta_dot_hat"],
                "initial_state": "[theta_m(0), 0]"}
    return law, observer


def export_controller(loop, *, sample_rate=None):
    """The discrete controller of a loop as a JSON-serialisable dict.

    Parameters
    ----------
    loop : CompositeLoop or smartbeam.loop.compensator.CompensatorLoop
        The designed closed loop (only its controller and observers are exported).
    sample_rate : float, optional
        Rate [Hz] to discretise for (default the loop's own rate). The
        observers and a compensator given in continuous time are re-discretised
        exactly (zero-order hold); a compensator given in discrete time can
        only be exported at its own rate.

    Returns
    -------
    dict
        ``format``, ``kind`` (``'composite'`` or ``'compensator'``),
        ``sample_time`` [s], ``signals``, ``slow_law``, ``slow_observer`` and
        ``fast_observer`` / ``fast_law`` (composite) or ``compensator``, and
        ``algorithm`` (the operations of one sample, in order). Units are SI.

    Raises
    ------
    ValueError
        For a bad ``sample_rate`` or a loop type it cannot export.

    Examples
    --------
    >>> import json
    >>> from smartbeam.report.paper import paper_loop
    >>> data = export_controller(paper_loop(plant_modes=4, sample_rate=2000.0))
    >>> data["kind"], data["sample_time"], len(data["fast_law"]["gain"])
    ('composite', 0.0005, 6)
    >>> json.loads(json.dumps(data)) == data
    True
    """

    if not isinstance(loop, (CompositeLoop, CompensatorLoop)):
        raise ValueError(f"loop must be a CompositeLoop or a CompensatorLoop, got "
                         f"{type(loop).__name__}")
    dt = _check_rate(loop, sample_rate)
    signals = {"inputs": ["theta_m", "v_ps_m", "theta_d", "theta_d_dot", "theta_d_ddot"],
               "outputs": ["tau", "v_pa"],
               "units": {"theta_m": "rad", "v_ps_m": "V", "theta_d": "rad",
                         "theta_d_dot": "rad/s", "theta_d_ddot": "rad/s^2", "tau": "N m",
                         "v_pa": "V"}}
    out = {"format": dict(FORMAT), "sample_time": dt, "signals": signals}
    if isinstance(loop, CompositeLoop):
        law, observer = _slow_parts(loop, dt)
        out.update(kind="composite", slow_law=law, slow_observer=observer)
        fo = loop.fast_observer
        if fo is not None:
            phi, gamma = fo.discretize(dt)
            out["fast_observer"] = {
                "Phi": _floats(phi), "Gamma": _floats(gamma),
                "inputs": [*fo.input_labels, "v_ps_m", "sw_f"], "C": _floats(fo.C),
                "boundary": fo.boundary, "states": list(fo.state_labels),
                "initial_state": "zeros"}
        fast = loop.controller.fast
        if fast is not None:
            v_max = min(loop.plant.params.voltage_limit, fast.voltage_limit)
            out["fast_law"] = {"gain": _floats(fast.gain), "kpg": float(loop._kpg),
                               "quasi_steady_gain": _floats(fast.quasi_steady_gain),
                               "voltage_limit": v_max,
                               "note": "v_pa = kpg * tau - gain . x_f, kpg = K_p . "
                                       "quasi_steady_gain (z_f = z - tau * quasi_steady_gain)"}
        out["algorithm"] = list(_ALGORITHM_COMPOSITE)
        return out
    if isinstance(loop, CompensatorLoop):
        law, observer = _slow_parts(loop, dt)
        comp = loop.compensator
        if comp.isdtime(strict=True):
            if not math.isclose(comp.dt, dt, rel_tol=1e-12):
                raise ValueError(f"the compensator is discrete with dt = {comp.dt!r} s; it can "
                                 f"only be exported at that rate, got sample time {dt!r} s")
            a, b, c, d = (np.asarray(m, dtype=float) for m in (comp.A, comp.B, comp.C, comp.D))
        else:
            a, b = _zoh(np.asarray(comp.A, float), np.asarray(comp.B, float), dt)
            c, d = np.asarray(comp.C, float), np.asarray(comp.D, float)
        out.update(kind="compensator", slow_law=law, slow_observer=observer,
                   compensator={"A": _floats(a), "B": _floats(b[:, 0]), "C": _floats(c[0]),
                                "D": float(d[0, 0]), "voltage_limit": loop.voltage_limit,
                                "input": "v_ps_m", "initial_state": "zeros"})
        out["algorithm"] = list(_ALGORITHM_COMPENSATOR)
        return out
    raise ValueError(f"loop must be a CompositeLoop or a CompensatorLoop, got "
                     f"{type(loop).__name__}")


def write_controller(loop, path, *, sample_rate=None):
    """Write :func:`export_controller` to a JSON file; returns the path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from smartbeam.report.paper import paper_loop
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = write_controller(paper_loop(plant_modes=4, sample_rate=2000.0),
    ...                          pathlib.Path(tmp) / "controller.json")
    ...     load_controller(p)["kind"]
    'composite'
    """
    path = Path(path)
    path.write_text(json.dumps(export_controller(loop, sample_rate=sample_rate), indent=1))
    return path


def load_controller(path):
    """Read an exported controller; matrices come back as numpy arrays.

    Raises
    ------
    ValueError
        If the file is not an exported smartbeam controller of a known version.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = pathlib.Path(tmp) / "x.json"
    ...     _ = p.write_text(json.dumps({"format": {"name": "other"}}))
    ...     load_controller(p)
    Traceback (most recent call last):
    ...
    ValueError: ...
    """
    data = json.loads(Path(path).read_text())
    fmt = data.get("format", {}) if isinstance(data, dict) else {}
    if fmt.get("name") != FORMAT["name"] or fmt.get("version") != FORMAT["version"]:
        raise ValueError(f"{str(path)!r} is not a {FORMAT['name']} file of version "
                         f"{FORMAT['version']} (format {fmt!r})")
    for block in ("slow_observer", "fast_observer", "compensator", "fast_law"):
        if block in data:
            for key, value in data[block].items():
                if isinstance(value, list) and value and not isinstance(value[0], str):
                    data[block][key] = np.asarray(value, dtype=float)
    return data


def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def reference_step(data, state, theta_m, v_ps_m, theta_d, theta_d_dot, theta_d_ddot):
    """One sample of an exported controller (the algorithm of the module notes).

    Parameters
    ----------
    data : dict
        :func:`load_controller` (or :func:`export_controller`) output.
    state : dict or None
        ``{"x_s", "x_f"}`` or ``{"x_s", "x_c"}``; None at the first sample.
    theta_m, v_ps_m, theta_d, theta_d_dot, theta_d_ddot : float
        Measurements and reference of this sample.

    Returns
    -------
    tau, v_pa : float
    state : dict
        The state for the next sample.

    Examples
    --------
    >>> from smartbeam.report.paper import paper_loop
    >>> data = export_controller(paper_loop(plant_modes=4, sample_rate=2000.0))
    >>> tau, v, state = reference_step(data, None, 0.0, 0.0, 0.0, 0.0, 0.0)
    >>> tau, v
    (0.0, 0.0)
    """
    law, so = data["slow_law"], data["slow_observer"]
    if state is None:
        state = {"x_s": np.array([theta_m, 0.0])}
        if data["kind"] == "composite" and "fast_observer" in data:
            state["x_f"] = np.zeros(np.asarray(data["fast_observer"]["Phi"]).shape[0])
        if data["kind"] == "compensator":
            state["x_c"] = np.zeros(np.asarray(data["compensator"]["A"]).shape[0])
    x_s = state["x_s"]
    e = theta_m - theta_d
    e_dot = x_s[1] - theta_d_dot
    sigma = law["slope"] * e + e_dot
    tau = law["inertia"] * (theta_d_ddot - law["slope"] * e_dot) \
        - law["switching_gain"] * _clip(sigma / law["boundary_layer"], -1.0, 1.0)
    tau = _clip(tau, -law["torque_limit"], law["torque_limit"])
    sw_s = _clip((theta_m - float(np.dot(so["C"], x_s))) / so["boundary"], -1.0, 1.0)
    new = {"x_s": np.asarray(so["Phi"]) @ x_s + np.asarray(so["Gamma"]) @ [tau, theta_m, sw_s]}
    if data["kind"] == "composite":
        v = 0.0
        if "fast_law" in data:
            fl = data["fast_law"]
            v = _clip(fl["kpg"] * tau - float(np.dot(fl["gain"], state["x_f"])),
                      -fl["voltage_limit"], fl["voltage_limit"])
        if "fast_observer" in data:
            fo = data["fast_observer"]
            x_f = state["x_f"]
            sw_f = _clip((v_ps_m - float(np.dot(fo["C"], x_f))) / fo["boundary"], -1.0, 1.0)
            u = ([v] if fo["inputs"][0] == "v_pa" else []) + [tau, v_ps_m, sw_f]
            new["x_f"] = np.asarray(fo["Phi"]) @ x_f + np.asarray(fo["Gamma"]) @ u
        return float(tau), float(v), new
    comp = data["compensator"]
    x_c = state["x_c"]
    v = _clip(float(np.dot(comp["C"], x_c)) + comp["D"] * v_ps_m, -comp["voltage_limit"],
              comp["voltage_limit"])
    new["x_c"] = np.asarray(comp["A"]) @ x_c + np.asarray(comp["B"]) * v_ps_m
    return float(tau), float(v), new
