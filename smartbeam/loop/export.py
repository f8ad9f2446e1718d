"""Export the discrete controller for an embedded implementation.

:func:`export_controller` writes everything a microcontroller needs to run a loop's
controller (any :class:`~smartbeam.loop.base.SampledLoop`: the composite controller,
motor-only, LQR, PPF or SRF) at its sample rate, as a plain JSON document
(:mod:`smartbeam._json` conventions, format ``smartbeam-discrete-controller`` version 6):
the slow law's parameters, the slow observer's and the fast channel's zero-order-hold
matrices, limits and boundary layers, its timing (``delay_samples``,
``observer_form``), the reference trajectory (``reference``: the quintic's ``theta_0``,
``theta_f``, ``t_f``), the initial values (``initial_state``), the order of the
operations of one sample (``algorithm``, one statement per element, :data:`ALGORITHM`)
and where it came from (``provenance``: toolbox version, the loop's certificate, the
arm's and the design's digests when given). Every name in ``algorithm`` is either a key
of the file, written as its path (``slow_observer.Phi``, ``fast_channel.boundary``), a
measurement (``theta_m``, ``v_ps_m``) or a variable the algorithm assigns before it
reads it. Versions 3 to 5 are read as well (version 5 names the delay ``computation_delay``;
versions 3 and 4 have no reference, provenance or initial values; version 3 no timing
block).

No smartbeam code is needed to run it; :func:`reference_step` runs one sample with the
package's own law objects, and the tests check that a plain re-implementation from the
JSON alone, and the C99 code of :func:`smartbeam.loop.export_c.write_c_controller`,
reproduce the simulated controller.

Notes on the algorithm: ``slow_observer.current_gain`` and ``fast_channel.current_gain``
are zero in predictor form (the current estimate's measurement update otherwise, see
:meth:`~smartbeam.loop.SampledLoop.current_correction`); with ``delay_samples = 1``
the commands computed at a sample are output at the next one. ``u_prev`` is the
previous sample's commands: the sensor voltage sampled at ``t_k`` includes the
actuator's feedthrough (the truncation correction) of the commands held up to ``t_k``,
which the fast observer takes out of the measurement. The composite controller's fast
channel is the fast observer (``x_f = [z_hat, eps_dz_hat]``) with ``C = -K`` and
``tau_gain = K_p . g`` (``z_f = z - tau g``); a compensator's is its discretised state
space (``measurement_gain`` = its D). A fast channel without a boundary layer has
``fast_channel.boundary = inf`` (``sw_f = 0``).
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import math
import warnings
from pathlib import Path

import numpy as np

from .. import _json, _validate
from ..exceptions import FileFormatError, InputTypeError
from ..gains import SlidingModeDesign, sat
from ..trajectory import QuinticTrajectory
from .base import SampledLoop

__all__ = [
    "ALGORITHM",
    "BOUNDARY_ENCODER_STEPS",
    "BOUNDARY_NOISE_SIGMAS",
    "FORMAT",
    "INITIAL_STATE",
    "export_controller",
    "fit_boundaries",
    "read_controller",
    "reference_step",
    "run_controller",
    "write_controller",
]

#: Name and version of the exported format.
FORMAT = {"name": "smartbeam-discrete-controller", "version": 6}
#: Versions :func:`read_controller` reads (3: no timing block, default timing; 3 and 4: no
#: reference, initial values or provenance; 4 and 5: the timing's ``delay_samples`` named
#: ``computation_delay``).
READABLE_VERSIONS = (3, 4, 5, 6)

#: The initial values of the controller's state (``initial_state`` in the file).
INITIAL_STATE = {"k": 0, "x_s": "[theta_m, 0] with the first sample's theta_m",
                 "x_f": "zeros", "u_prev": [0.0, 0.0], "pending": [0.0, 0.0]}

#: The algorithm of one sample, one statement per element, as written into the file.
#: Inputs: ``theta_m`` (encoder angle [rad]) and ``v_ps_m`` (sensor voltage [V]); outputs
#: ``tau_a`` [N m] and ``v_a`` [V], held until the next sample. ``a . b`` is a dot
#: product, ``M x`` a matrix-vector product, ``clip(x, lo, hi)`` a saturation.
ALGORITHM = (
    "if k == 0: x_s = [theta_m, 0]",
    "t = k * sample_time",
    "s = clip(t / reference.t_f, 0, 1)",
    "d = reference.theta_f - reference.theta_0",
    "theta_d = reference.theta_0 + d * s^3 * (10 - 15 * s + 6 * s^2)",
    "theta_d_dot = d / reference.t_f * 30 * s^2 * (1 - s)^2",
    "theta_d_ddot = d / reference.t_f^2 * 60 * s * (1 - s) * (1 - 2 * s)",
    "e_s = theta_m - slow_observer.C . x_s",
    "sw_s = clip(e_s / slow_observer.boundary, -1, 1)",
    "e_f = v_ps_m - fast_channel.output_row . x_f - fast_channel.held_output . u_prev",
    "sw_f = clip(e_f / fast_channel.boundary, -1, 1)",
    "e = theta_m - theta_d",
    "e_dot = x_s[1] + slow_observer.current_gain . [e_s, sw_s] + fast_channel.rate_row . x_f "
    "- theta_d_dot",
    "sigma = slow_law.slope * e + e_dot",
    "tau = slow_law.inertia * (theta_d_ddot - slow_law.slope * e_dot) "
    "- slow_law.switching_gain * clip(sigma / slow_law.boundary_layer, -1, 1)",
    "tau = clip(tau, -slow_law.torque_limit, slow_law.torque_limit)",
    "v_pa = fast_channel.C . x_f + fast_channel.current_gain . [e_f, sw_f, e_s, sw_s] "
    "+ fast_channel.tau_gain * tau + fast_channel.measurement_gain * v_ps_m",
    "v_pa = clip(v_pa, -fast_channel.voltage_limit, fast_channel.voltage_limit)",
    "[tau_a, v_a] = [tau, v_pa] if timing.delay_samples == 0 else pending",
    "pending = [tau, v_pa]",
    "x_s = slow_observer.Phi x_s + slow_observer.Gamma [tau_a, theta_m, sw_s]",
    "x_f = fast_channel.A x_f + fast_channel.B [tau_a, v_a, v_ps_m, sw_f] "
    "+ fast_channel.held_gain u_prev + fast_channel.slow_coupling [e_s, sw_s]",
    "u_prev = [tau_a, v_a]",
    "k = k + 1",
    "output tau_a, v_a",
)


#: The smallest boundary layers the sensors allow (:func:`fit_boundaries`): the slow
#: observer's at least this many encoder steps, the fast observer's at least this many
#: times the RMS sensor noise.
BOUNDARY_ENCODER_STEPS, BOUNDARY_NOISE_SIGMAS = 1.0, 3.0


def fit_boundaries(loop, *, encoder_resolution=0.0, sensor_noise=0.0):
    """The loop with observer boundary layers no smaller than the sensors allow.

    Inside its boundary layer an observer's switching term is linear in the output
    error; a layer narrower than the measurement's own resolution makes every encoder
    count (or every noise excursion) saturate the term, a chattering the design never
    assumed. The slow observer's layer is widened to at least
    ``BOUNDARY_ENCODER_STEPS`` encoder steps and the fast observer's to at least
    ``BOUNDARY_NOISE_SIGMAS`` times the RMS sensor noise. Each switching gain is
    scaled with its layer, so that the slope inside the layer (``switching /
    boundary``), and with it the linearised loop and its certificate, is unchanged.

    Parameters
    ----------
    loop : SampledLoop
    encoder_resolution : float, optional
        One encoder step [rad] (``2 pi / 2**bits``; 0: ideal).
    sensor_noise : float, optional
        RMS noise of the sensor voltage [V] (0: none).

    Returns
    -------
    (SampledLoop, dict)
        The loop (the same object if nothing changed) and, per observer
        (``slow_observer``, ``fast_observer``), ``boundary`` (the loop's),
        ``minimum`` (what the sensor allows), ``widened`` (bool) and ``unit``.

    Examples
    --------
    >>> import math
    >>> from smartbeam import paper_loop
    >>> loop = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> fitted, report = fit_boundaries(loop, encoder_resolution=2 * math.pi / 2**14)
    >>> report["slow_observer"]["widened"], fitted.slow_observer.boundary >= 3.83e-4
    (True, True)
    """
    encoder_resolution = float(encoder_resolution)
    sensor_noise = float(sensor_noise)
    for name, value in (("encoder_resolution", encoder_resolution),
                        ("sensor_noise", sensor_noise)):
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    report, changes = {}, {}
    wanted = (("slow_observer", BOUNDARY_ENCODER_STEPS * encoder_resolution, "rad"),
              ("fast_observer", BOUNDARY_NOISE_SIGMAS * sensor_noise, "V"))
    for attr, minimum, unit in wanted:
        obs = getattr(loop, attr, None)
        if obs is None or not hasattr(obs, "boundary"):
            continue
        widened = obs.boundary < minimum
        report[attr] = {"boundary": float(max(obs.boundary, minimum)), "minimum": minimum,
                        "designed": float(obs.boundary), "widened": bool(widened),
                        "unit": unit}
        if widened:
            changes[attr] = dataclasses.replace(
                obs, boundary=minimum, switching=obs.switching * (minimum / obs.boundary))
    return (loop.replace(**changes) if changes else loop), report


def export_controller(loop, *, sample_rate=None, trajectory=None, provenance=None):
    """The discrete controller of a loop as a JSON-serialisable dict.

    Parameters
    ----------
    loop : SampledLoop
        Any loop (:class:`CompositeLoop`, :class:`CompensatorLoop`).
    sample_rate : float, optional
        Rate of the exported controller [Hz] (default the loop's); another rate
        rebuilds the loop at that rate (with its sample-rate checks).
    trajectory : QuinticTrajectory, optional
        The reference the controller flies (default the paper's, 60 degrees in 2 s; give
        the design's maneuver, ``DesignSet.maneuver``).
    provenance : mapping, optional
        Added to the ``provenance`` block (e.g. ``arm_digest``, ``design_digest``: what
        the controller came from).

    Returns
    -------
    dict
        ``format``, ``kind``, ``sample_rate``, ``sample_time``, ``slow_law``,
        ``slow_observer``, ``fast_channel``, ``timing``, ``reference``,
        ``initial_state``, ``signals``, ``algorithm`` and ``provenance`` (``toolbox``
        version and ``certificate``: the loop's verdict and slowest pole, when it was
        certified).

    Raises
    ------
    ValueError
        For a loop with the super-twisting slow observer (the format holds a linear
        slow observer with one switching value), or with a computation delay that is a
        fraction of a sample.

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
        raise InputTypeError(f"loop must be a smartbeam loop (CompositeLoop or a CompensatorLoop), "
                             f"got {type(loop).__name__}")
    if sample_rate is not None:
        sample_rate = _validate.real("sample_rate", sample_rate, low=0, low_open=True,
                                     unit="[Hz]")
        if float(sample_rate) != loop.sample_rate:
            loop = loop.replace(sample_rate=float(sample_rate))
    if loop.slow_observer_kind != "linear":
        raise ValueError("export_controller does not support the super-twisting slow "
                         "observer (slow_observer=SuperTwistingObserver): the format holds a "
                         "linear SlidingModeObserver; export the loop with that one")
    if loop.delay_samples not in (0, 1):
        raise ValueError(f"export_controller supports delay_samples 0 or 1 [samples] (a "
                         f"computation_delay of 0 or {loop.dt:.4g} s at {loop.sample_rate:g} "
                         f"Hz), got {loop.delay_samples:.4g} (a fraction of a sample, which the "
                         "format's timing does not hold): export at a sample rate where the "
                         "delay is a whole sample or none")
    if trajectory is None:
        trajectory = QuinticTrajectory.paper()
    if not isinstance(trajectory, QuinticTrajectory):
        raise ValueError(f"trajectory must be a QuinticTrajectory, got "
                         f"{type(trajectory).__name__}")
    law, so, fc = loop.slow_law, loop.slow_observer, loop.fast_channel
    phi_s, gamma_s = so.discretize(loop.dt)
    corr_s, corr_f = loop.current_correction()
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
                          "current_gain": corr_s[1, :2]},
        "fast_channel": {"A": fc.A, "B": fc.B, "inputs": ["tau", "v_pa", "v_ps_m", "sw_f"],
                         "C": fc.C, "tau_gain": fc.tau_gain,
                         "measurement_gain": fc.measurement_gain,
                         "voltage_limit": fc.voltage_limit, "output_row": fc.output_row,
                         "boundary": fc.boundary, "states": list(fc.state_labels),
                         "held_gain": fc.held_gain, "held_output": fc.held_output,
                         "slow_coupling": fc.slow_coupling, "rate_row": fc.rate_row,
                         "current_gain": corr_f,
                         "held_inputs": ["tau_prev", "v_pa_prev"]},
        "timing": {"delay_samples": loop.delay_samples,
                   "observer_form": loop.observer_form},
        "reference": {"kind": "quintic", "theta_0": trajectory.theta_0,
                      "theta_f": trajectory.theta_f, "t_f": trajectory.t_f,
                      "note": "theta_d holds theta_f after t_f"},
        "initial_state": {**INITIAL_STATE, "x_f": [0.0] * int(np.size(fc.C))},
        "signals": {"theta_m": "encoder hub angle [rad]", "v_ps_m": "sensor voltage [V]",
                    "tau_a": "hub torque command [N m]", "v_a": "actuator voltage [V]"},
        "algorithm": list(ALGORITHM),
        "provenance": _provenance(loop, provenance),
    })


def _toolbox_version():
    try:
        return importlib.metadata.version("smartbeam")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree
        return "unknown"


def _provenance(loop, extra):
    out = {"toolbox": f"smartbeam {_toolbox_version()}"}
    cert = getattr(loop, "certificate", None)
    if cert is not None:
        pole = complex(cert.slowest_pole)
        out["certificate"] = {"verdict": cert.verdict, "max_real_part": cert.max_real_part,
                              "slowest_pole": [pole.real, pole.imag],
                              "validation_plant_modes": int(loop.plant.n_modes),
                              "sample_rate": loop.sample_rate}
    out.update(dict(extra or {}))
    return out


def write_controller(loop, path, *, sample_rate=None, trajectory=None, provenance=None):
    """Write :func:`export_controller` to a JSON file; returns the path.

    Parameters
    ----------
    loop : SampledLoop
        The loop whose controller is exported.
    path : str or os.PathLike
        The JSON file to write.
    sample_rate, trajectory, provenance : optional
        As in :func:`export_controller`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from smartbeam import paper_loop
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     p = write_controller(paper_loop(plant_modes=4, sample_rate=2000.0),
    ...                          pathlib.Path(tmp) / "controller.json")
    ...     read_controller(p)["kind"]
    'composite_loop'
    """
    path = Path(path)
    _json.write(path, export_controller(loop, sample_rate=sample_rate, trajectory=trajectory,
                                        provenance=provenance))
    return path


def read_controller(path):
    """Read an exported controller (:func:`write_controller`); matrices come back as numpy
    arrays.

    Parameters
    ----------
    path : str or os.PathLike
        The controller file.

    Returns
    -------
    dict
        The document of :func:`export_controller`, decoded.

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
    ...     read_controller(p)
    Traceback (most recent call last):
    ...
    smartbeam.exceptions.FileFormatError: ...
    """
    data = _json.read(path)
    _json.check_format(data, FORMAT["name"], set(READABLE_VERSIONS), source=str(path))
    version = data["format"]["version"]
    data = _json.decode(data)
    if version == 3:  # no timing, no current-estimate gains: the version-3 algorithm
        data.setdefault("timing", {"delay_samples": 0, "observer_form": "predictor"})
        for block, size in (("slow_observer", 2), ("fast_channel", 4)):
            if isinstance(data.get(block), dict):
                data[block].setdefault("current_gain", np.zeros(size))
    if isinstance(data.get("fast_channel"), dict) and "rate_row" not in data["fast_channel"] \
            and "A" in data["fast_channel"]:  # before the hub-load estimate: none
        data["fast_channel"]["rate_row"] = np.zeros(np.shape(data["fast_channel"]["A"])[0])
    for block, arrays in (("slow_observer", ("Phi", "Gamma", "C", "current_gain")),
                          ("fast_channel", ("A", "B", "C", "output_row", "held_gain",
                                            "held_output", "slow_coupling",
                                            "rate_row", "current_gain"))):
        if not isinstance(data.get(block), dict):
            raise FileFormatError(f"{path} has no {block!r} block")
        for key in arrays:
            if key not in data[block]:
                raise FileFormatError(f"{path}: {block!r} has no {key!r}")
            data[block][key] = np.asarray(data[block][key], dtype=float)
    if not isinstance(data.get("slow_law"), dict):
        raise FileFormatError(f"{path} has no 'slow_law' block")
    timing = data.get("timing")
    if version in (4, 5) and isinstance(timing, dict) and "computation_delay" in timing:
        # the whole samples of delay, named so before version 6
        timing = data["timing"] = {("delay_samples" if k == "computation_delay" else k): v
                                   for k, v in timing.items()}
    if not isinstance(timing, dict) or timing.get("delay_samples") not in (0, 1) \
            or timing.get("observer_form") not in ("predictor", "current"):
        raise FileFormatError(
            f"{path}: 'timing' must hold delay_samples 0 or 1 and observer_form "
            f"'predictor' or 'current', got {timing!r}")
    if version >= 5:
        for block in ("reference", "initial_state", "provenance"):
            if not isinstance(data.get(block), dict):
                raise FileFormatError(f"{path} has no {block!r} block")
    numbers = {None: ("sample_rate", "sample_time"),
               **({"reference": ("theta_0", "theta_f", "t_f")} if version >= 5 else {}),
               "slow_law": ("slope", "switching_gain", "boundary_layer", "inertia",
                            "torque_limit"),
               "slow_observer": ("boundary",),
               "fast_channel": ("tau_gain", "measurement_gain", "voltage_limit", "boundary")}
    for block, keys in numbers.items():
        where = data if block is None else data[block]
        for key in keys:
            value = where.get(key)
            if not _validate.is_real(value) or math.isnan(value):
                name = key if block is None else f"{block}.{key}"
                raise FileFormatError(f"{path}: {name!r} must be a number, got "
                                            f"{value!r}")
    return data


def reference_step(data, state, theta_m, v_ps_m, theta_d, theta_d_dot, theta_d_ddot):
    """One sample of an exported controller (the algorithm of the module notes), run with
    the package's law objects.

    Parameters
    ----------
    data : dict
        :func:`read_controller` (or :func:`export_controller`) output.
    state : dict or None
        ``{"x_s", "x_f", "u_prev", "pending"}``; None at the first sample.
    theta_m, v_ps_m, theta_d, theta_d_dot, theta_d_ddot : float
        Measurements and reference of this sample.

    Returns
    -------
    tau, v_pa : float
        The commands output at this sample (computed at the previous one with
        ``delay_samples = 1``).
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
    law = SlidingModeDesign(**_json.decode(data["slow_law"]))
    phi_f = np.asarray(fc["A"], dtype=float)
    if state is None:
        state = {"x_s": np.array([theta_m, 0.0]), "x_f": np.zeros(phi_f.shape[0]),
                 "u_prev": np.zeros(2), "pending": np.zeros(2)}
    x_s, x_f, u_prev = state["x_s"], state["x_f"], state["u_prev"]
    timing = data.get("timing", {"delay_samples": 0})
    e_s = theta_m - float(np.dot(so["C"], x_s))
    sw_s = float(sat(e_s / so["boundary"]))
    boundary_f = float(_json.decode(fc["boundary"]))
    predicted = float(np.dot(fc["output_row"], x_f)) + float(np.dot(fc["held_output"], u_prev))
    e_f = v_ps_m - predicted
    sw_f = float(sat(e_f / boundary_f))
    rate = float(x_s[1]) + float(np.dot(so.get("current_gain", np.zeros(2)), [e_s, sw_s])) \
        + float(np.dot(fc.get("rate_row", np.zeros(phi_f.shape[0])), x_f))
    tau = float(law.torque(theta_m - theta_d, rate - theta_d_dot, theta_d_ddot))
    v_max = float(_json.decode(fc["voltage_limit"]))
    u_f = float(np.dot(fc["C"], x_f)) \
        + float(np.dot(fc.get("current_gain", np.zeros(4)), [e_f, sw_f, e_s, sw_s]))
    v = float(np.clip(u_f + fc["tau_gain"] * tau + fc["measurement_gain"] * v_ps_m,
                      -v_max, v_max))
    held_gain = np.asarray(fc["held_gain"], dtype=float).reshape(-1, 2)
    slow_coupling = np.asarray(fc["slow_coupling"], dtype=float).reshape(-1, 2)
    tau_a, v_a = (tau, v) if timing["delay_samples"] == 0 \
        else tuple(float(x) for x in state.get("pending", np.zeros(2)))
    return tau_a, v_a, {
        "x_s": np.asarray(so["Phi"]) @ x_s + np.asarray(so["Gamma"]) @ [tau_a, theta_m, sw_s],
        "x_f": phi_f @ x_f + np.asarray(fc["B"], dtype=float) @ [tau_a, v_a, v_ps_m, sw_f]
        + held_gain @ u_prev + slow_coupling @ [e_s, sw_s],
        "u_prev": np.array([tau_a, v_a]),
        "pending": np.array([tau, v]),
    }


def load_controller(path):
    """Deprecated name of :func:`read_controller`."""
    warnings.warn("load_controller is deprecated, use read_controller", FutureWarning,
                  stacklevel=2)
    return read_controller(path)


def run_controller(data, theta_m, v_ps_m, *, trajectory=None):
    """Run an exported controller over a record of measurements, sample by sample
    (:func:`reference_step`), with the reference of its file.

    Parameters
    ----------
    data : dict
        :func:`read_controller` (or :func:`export_controller`) output.
    theta_m, v_ps_m : array_like
        The measurements of samples ``k = 0, 1, ...`` [rad], [V].
    trajectory : QuinticTrajectory, optional
        The reference (default the file's ``reference`` block; a version-3 or -4 file
        has none and needs it), sampled at ``t = k * sample_time``.

    Returns
    -------
    tau_a, v_a : ndarray
        The commands output at each sample [N m], [V].

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> data = export_controller(paper_loop(plant_modes=4, sample_rate=2000.0))
    >>> tau, v = run_controller(data, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    >>> tau.shape, float(tau[0]), bool(tau[2] > 0)  # the reference starts to move at k = 1
    ((3,), 0.0, True)
    """
    if trajectory is None:
        ref = data.get("reference")
        if not isinstance(ref, dict):
            raise ValueError("data has no 'reference' block (a version-3 or -4 file): give "
                             "trajectory=")
        trajectory = QuinticTrajectory(float(ref["theta_0"]), float(ref["theta_f"]),
                                       float(ref["t_f"]))
    theta_m = np.asarray(theta_m, dtype=float).ravel()
    v_ps_m = np.asarray(v_ps_m, dtype=float).ravel()
    if theta_m.shape != v_ps_m.shape:
        raise ValueError(f"theta_m and v_ps_m must have one value per sample each, got "
                         f"{theta_m.size} and {v_ps_m.size}")
    t = np.arange(theta_m.size) * float(data["sample_time"])
    ref = trajectory.sample(t)
    tau, v = np.empty(theta_m.size), np.empty(theta_m.size)
    state = None
    for k in range(theta_m.size):
        tau[k], v[k], state = reference_step(data, state, theta_m[k], v_ps_m[k], ref[0][k],
                                             ref[1][k], ref[2][k])
    return tau, v
