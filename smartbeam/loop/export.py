"""Export the discrete controller for an embedded implementation.

:func:`export_controller` writes everything a microcontroller needs to run a loop's
controller (any :class:`~smartbeam.loop.base.SampledLoop`: the composite controller,
motor-only, LQR, PPF or SRF) at its sample rate: the slow law's parameters, the slow
observer's and the fast channel's zero-order-hold matrices, limits and boundary
layers, and the order of the operations of one sample, as a plain JSON document
(:mod:`smartbeam._json` conventions, format ``smartbeam-discrete-controller``
version 3). No smartbeam code is needed to run it; :func:`reference_step` runs one
sample with the package's own law objects, and the tests check that a plain
re-implementation from the JSON alone reproduces the simulated controller.

One sample (inputs: encoder angle ``theta_m``, sensor voltage ``v_ps_m``, reference
``theta_d, theta_d_dot, theta_d_ddot``; state: slow observer ``x_s`` (2), fast
channel ``x_f``)::

    e     = theta_m - theta_d
    e_dot = x_s[1] - theta_d_dot
    sigma = slope * e + e_dot
    tau   = clip(inertia * (theta_d_ddot - slope * e_dot)
                 - switching_gain * clip(sigma / boundary_layer, -1, 1), -tau_max, tau_max)
    v_pa  = clip(C . x_f + tau_gain * tau + measurement_gain * v_ps_m, -v_max, v_max)
    sw_s  = clip((theta_m - x_s[0]) / slow_boundary, -1, 1)
    sw_f  = clip((v_ps_m - output_row . x_f - held_output . u_prev) / fast_boundary, -1, 1)
            (0 if no boundary)
    x_s   = Phi_s x_s + Gamma_s [tau, theta_m, sw_s]
    x_f   = A_f x_f + B_f [tau, v_pa, v_ps_m, sw_f] + held_gain u_prev
            + slow_coupling [theta_m - x_s[0], sw_s]
    u_prev = [tau, v_pa]
    output tau, v_pa (held until the next sample)

Initial state: ``x_s = [theta_m(0), 0]``, ``x_f = 0``, ``u_prev = [0, 0]``. ``u_prev`` is
the previous sample's commands: the sensor voltage sampled at ``t_k`` includes the
actuator's feedthrough (the truncation correction) of the commands held up to ``t_k``,
which the fast observer takes out of the measurement. The composite controller's
fast channel is the fast observer (``x_f = [z_hat, eps_dz_hat]``) with
``C = -K`` and ``tau_gain = K_p . g`` (``z_f = z - tau g``); a compensator's is its
discretised state space (``measurement_gain`` = its D).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import _json
from .base import SampledLoop
from .laws import SlidingModeController, sat

__all__ = [
    "FORMAT",
    "export_controller",
    "load_controller",
    "reference_step",
    "write_controller",
]

#: Name and version of the exported format.
FORMAT = {"name": "smartbeam-discrete-controller", "version": 3}

#: The algorithm of one sample, as written into the file (the module notes).
ALGORITHM = tuple(line.strip() for line in __doc__.split("::")[1].split("Initial state")[0]
                  .strip().splitlines() if line.strip())


def export_controller(loop, *, sample_rate=None):
    """The discrete controller of a loop as a JSON-serialisable dict.

    Parameters
    ----------
    loop : SampledLoop
        Any loop (:class:`CompositeLoop`, :class:`CompensatorLoop`).
    sample_rate : float, optional
        Rate of the exported controller [Hz] (default the loop's); another rate
        rebuilds the loop at that rate (with its sample-rate checks).

    Returns
    -------
    dict
        ``format``, ``kind``, ``sample_rate``, ``sample_time``, ``slow_law``,
        ``slow_observer``, ``fast_channel``, ``signals`` and ``algorithm``.

    Examples
    --------
    >>> import json
    >>> from smartbeam import paper_loop
    >>> data = export_controller(paper_loop(plant_modes=4, sample_rate=2000.0))
    >>> data["kind"], data["fast_channel"]["states"][:2]
    ('composite_loop', ['z1', 'z2'])
    >>> json.loads(json.dumps(data)) == data
    True
    """
    if not isinstance(loop, SampledLoop):
        raise ValueError(f"loop must be a smartbeam loop (CompositeLoop or a CompensatorLoop), "
                         f"got {type(loop).__name__}")
    if sample_rate is not None:
        if isinstance(sample_rate, bool) or not isinstance(
                sample_rate, (int, float, np.integer, np.floating)) \
                or not math.isfinite(sample_rate) or sample_rate <= 0:
            raise ValueError(f"sample_rate must be a finite number > 0 [Hz], got "
                             f"{sample_rate!r}")
        if float(sample_rate) != loop.sample_rate:
            loop = loop.replace(sample_rate=float(sample_rate))
    law, so, fc = loop.slow_law, loop.slow_observer, loop.fast_channel
    phi_s, gamma_s = so.discretize(loop.dt)
    return _json.encode({
        "format": dict(FORMAT),
        "kind": loop.kind,
        "sample_rate": loop.sample_rate,
        "sample_time": loop.dt,
        "slow_law": {"slope": law.slope, "switching_gain": law.switching_gain,
                     "boundary_layer": law.boundary_layer, "inertia": law.inertia,
                     "torque_limit": loop.torque_limit},
        "slow_observer": {"Phi": phi_s, "Gamma": gamma_s, "inputs": ["tau", "theta_m", "sw_s"],
                          "C": so.C, "boundary": so.boundary,
                          "states": ["theta_hat", "theta_dot_hat"],
                          "initial_state": "[theta_m(0), 0]"},
        "fast_channel": {"A": fc.A, "B": fc.B, "inputs": ["tau", "v_pa", "v_ps_m", "sw_f"],
                         "C": fc.C, "tau_gain": fc.tau_gain,
                         "measurement_gain": fc.measurement_gain,
                         "voltage_limit": fc.voltage_limit, "output_row": fc.output_row,
                         "boundary": fc.boundary, "states": list(fc.state_labels),
                         "held_gain": fc.held_gain, "held_output": fc.held_output,
                         "slow_coupling": fc.slow_coupling,
                         "held_inputs": ["tau_prev", "v_pa_prev"],
                         "initial_state": "zeros"},
        "signals": {"theta_m": "encoder hub angle [rad]", "v_ps_m": "sensor voltage [V]",
                    "tau": "hub torque command [N m]", "v_pa": "actuator voltage [V]"},
        "algorithm": list(ALGORITHM),
    })


def write_controller(loop, path, *, sample_rate=None):
    """Write :func:`export_controller` to a JSON file; returns the path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from smartbeam import paper_loop
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = write_controller(paper_loop(plant_modes=4, sample_rate=2000.0),
    ...                          pathlib.Path(tmp) / "controller.json")
    ...     load_controller(p)["kind"]
    'composite_loop'
    """
    path = Path(path)
    _json.write(path, export_controller(loop, sample_rate=sample_rate))
    return path


def load_controller(path):
    """Read an exported controller; matrices come back as numpy arrays.

    Raises
    ------
    FileFormatError
        If the file is not an exported smartbeam controller of a known version, or a
        block of it is missing.

    Examples
    --------
    >>> import json, tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = pathlib.Path(tmp) / "x.json"
    ...     _ = p.write_text(json.dumps({"format": {"name": "other"}}))
    ...     load_controller(p)
    Traceback (most recent call last):
    ...
    smartbeam._json.FileFormatError: ...
    """
    data = _json.read(path)
    _json.check_format(data, FORMAT["name"], {FORMAT["version"]}, source=str(path))
    data = _json.decode(data)
    for block, arrays in (("slow_observer", ("Phi", "Gamma", "C")),
                          ("fast_channel", ("A", "B", "C", "output_row", "held_gain",
                                            "held_output", "slow_coupling"))):
        if not isinstance(data.get(block), dict):
            raise _json.FileFormatError(f"{path} has no {block!r} block")
        for key in arrays:
            if key not in data[block]:
                raise _json.FileFormatError(f"{path}: {block!r} has no {key!r}")
            data[block][key] = np.asarray(data[block][key], dtype=float)
    if not isinstance(data.get("slow_law"), dict):
        raise _json.FileFormatError(f"{path} has no 'slow_law' block")
    numbers = {None: ("sample_rate", "sample_time"),
               "slow_law": ("slope", "switching_gain", "boundary_layer", "inertia",
                            "torque_limit"),
               "slow_observer": ("boundary",),
               "fast_channel": ("tau_gain", "measurement_gain", "voltage_limit", "boundary")}
    for block, keys in numbers.items():
        where = data if block is None else data[block]
        for key in keys:
            value = where.get(key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or math.isnan(value):
                name = key if block is None else f"{block}.{key}"
                raise _json.FileFormatError(f"{path}: {name!r} must be a number, got "
                                            f"{value!r}")
    return data


def reference_step(data, state, theta_m, v_ps_m, theta_d, theta_d_dot, theta_d_ddot):
    """One sample of an exported controller (the algorithm of the module notes), run with
    the package's law objects.

    Parameters
    ----------
    data : dict
        :func:`load_controller` (or :func:`export_controller`) output.
    state : dict or None
        ``{"x_s", "x_f", "u_prev"}``; None at the first sample.
    theta_m, v_ps_m, theta_d, theta_d_dot, theta_d_ddot : float
        Measurements and reference of this sample.

    Returns
    -------
    tau, v_pa : float
    state : dict
        The state for the next sample.

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> data = export_controller(paper_loop(plant_modes=4, sample_rate=2000.0))
    >>> tau, v, state = reference_step(data, None, 0.0, 0.0, 0.0, 0.0, 0.0)
    >>> tau, v
    (0.0, 0.0)
    """
    so, fc = data["slow_observer"], data["fast_channel"]
    law = SlidingModeController(**_json.decode(data["slow_law"]))
    phi_f = np.asarray(fc["A"], dtype=float)
    if state is None:
        state = {"x_s": np.array([theta_m, 0.0]), "x_f": np.zeros(phi_f.shape[0]),
                 "u_prev": np.zeros(2)}
    x_s, x_f, u_prev = state["x_s"], state["x_f"], state["u_prev"]
    tau = float(law.torque(theta_m - theta_d, x_s[1] - theta_d_dot, theta_d_ddot))
    v_max = float(_json.decode(fc["voltage_limit"]))
    v = float(np.clip(float(np.dot(fc["C"], x_f)) + fc["tau_gain"] * tau
                      + fc["measurement_gain"] * v_ps_m, -v_max, v_max))
    sw_s = float(sat((theta_m - float(np.dot(so["C"], x_s))) / so["boundary"]))
    boundary_f = float(_json.decode(fc["boundary"]))
    held_gain = np.asarray(fc["held_gain"], dtype=float).reshape(-1, 2)
    slow_coupling = np.asarray(fc["slow_coupling"], dtype=float).reshape(-1, 2)
    e_s = theta_m - float(x_s[0])
    predicted = float(np.dot(fc["output_row"], x_f)) + float(np.dot(fc["held_output"], u_prev))
    sw_f = float(sat((v_ps_m - predicted) / boundary_f))
    return tau, v, {
        "x_s": np.asarray(so["Phi"]) @ x_s + np.asarray(so["Gamma"]) @ [tau, theta_m, sw_s],
        "x_f": phi_f @ x_f + np.asarray(fc["B"], dtype=float) @ [tau, v, v_ps_m, sw_f]
        + held_gain @ u_prev + slow_coupling @ [e_s, sw_s],
        "u_prev": np.array([tau, v]),
    }
