"""Calibration: update an arm's physical parameters from measurements.

A user's datasheet values (moduli, densities, the glue, the clamp) are always a few
per cent off. :func:`calibrate` adjusts chosen parameters of an
:class:`~smartbeam.ArmParameters` so that the assumed-modes model
(:class:`~smartbeam.FlexibleArm`) reproduces measurements of the real arm:

* :class:`FrequencyData`: natural frequencies [Hz] (and, optionally, damping ratios)
  from a tap test, with the hub locked (the clamped-free beam) or free (the arm on its
  motor);
* :class:`FreeDecayData`: a free-decay record (time in s, one signal); each visible
  mode's frequency and damping are first identified from it (:func:`identify_modes`:
  a sum of damped sinusoids with an offset and a linear trend, the saturated start
  left out), then fitted like :class:`FrequencyData` with the identification's own
  standard deviations;
* :class:`FrequencyResponseData`: a measured frequency response on any channel
  (``v_pa -> v_ps``, ``tau -> theta``, ``tau -> tip``, ``v_pa -> tip``), fitted in
  log-magnitude and phase.

The free parameters are named by :data:`CALIBRATION_PARAMETERS`. The fit is a weighted
nonlinear least-squares problem (:func:`scipy.optimize.least_squares`, trust-region
reflective, with bounds) in parameters scaled by their initial values; at the optimum
the Jacobian's singular values give its conditioning and name the combinations of
parameters the measurements cannot separate (an unidentifiable request raises
:class:`UnidentifiableError`), and its inverse gives the covariance and confidence
intervals. :class:`CalibrationResult` holds the calibrated arm, the intervals and an
uncertainty box (``name -> (low, high)``, the form of
:func:`smartbeam.design.uncertainty_box`) ready for robust and automatic design.

Measurement files are CSV with a header row (:func:`read_measurement`); a file in the
wrong units, with missing columns or sampled too slowly for the modes asked for raises
:class:`MeasurementError` naming the file and the problem.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import re
import warnings
from pathlib import Path

import numpy as np

from .. import _files
from ..exceptions import SmartbeamError
from .arm import FlexibleArm
from .parameters import ArmParameters, RayleighDamping
from .shapes import MAX_MODES, sections

__all__ = [
    "CALIBRATION_PARAMETERS",
    "FRF_CHANNELS",
    "MEASUREMENT_FILE_LIMIT",
    "MIN_MODE_AMPLITUDE",
    "MODEL_MATCH_FACTOR",
    "CalibrationResult",
    "CalibrationWarning",
    "FreeDecayData",
    "FrequencyData",
    "FrequencyResponseData",
    "MeasurementError",
    "ModalEstimate",
    "UnidentifiableError",
    "calibrate",
    "identify_modes",
    "model_response",
    "read_measurement",
]

#: The automatic mode count of a free decay (no ``n_modes``) does not count a component
#: whose amplitude is below this fraction of the strongest mode's: a weak component of a
#: measured record (a nonlinearity, the sensor, the mounting) more often than a mode the
#: fit can determine. Set ``n_modes`` to identify weaker modes.
MIN_MODE_AMPLITUDE = 0.1
#: The automatic mode count of a free decay in :func:`calibrate` (no ``n_modes``) leaves
#: out an identified mode whose nearest mode of the start model lies more than this factor
#: above or below it: a component the beam model has no mode for.
MODEL_MATCH_FACTOR = 1.25

#: Parameters :func:`calibrate` can free: name -> (what it changes, unit).
#: ``coupling_scale`` multiplies the d31 of every patch (the actuator's force and the
#: sensor's charge per unit strain); ``modal_damping`` gives every mode one ratio,
#: ``modal_damping_<k>`` (k = 1, 2, ...) the ratio of mode k alone (the calibrated arm
#: then has one ratio per mode); ``rayleigh_alpha`` and ``rayleigh_beta`` are the
#: coefficients of :class:`~smartbeam.model.RayleighDamping`. ``root_stiffness`` is the
#: hub-beam joint of :class:`~smartbeam.ArmParameters` (a rigid arm's fit starts from a
#: joint 50 times the root section's EI / L, which lowers the first clamped frequency by
#: about 3 %); ``root_inertia`` a clamp block beyond that joint.
CALIBRATION_PARAMETERS = {
    "youngs_modulus": ("beam Young's modulus", "Pa"),
    "density": ("beam density", "kg/m^3"),
    "patch_youngs_modulus": ("Young's modulus of every patch", "Pa"),
    "patch_density": ("density of every patch", "kg/m^3"),
    "hub_inertia": ("hub inertia", "kg m^2"),
    "tip_mass": ("tip payload mass", "kg"),
    "tip_inertia": ("payload rotary inertia", "kg m^2"),
    "root_stiffness": ("rotational stiffness of the hub-beam joint", "N m/rad"),
    "root_inertia": ("rotary inertia of a clamp block beyond the joint", "kg m^2"),
    "coupling_scale": ("factor on the d31 of every patch", "-"),
    "modal_damping": ("damping ratio of every mode", "-"),
    "modal_damping_<k>": ("damping ratio of mode k", "-"),
    "rayleigh_alpha": ("Rayleigh mass-proportional damping", "1/s"),
    "rayleigh_beta": ("Rayleigh stiffness-proportional damping", "s"),
}

#: Largest measurement file :func:`read_measurement` reads [bytes] (a million rows of a
#: free decay at about 30 bytes a row).
MEASUREMENT_FILE_LIMIT = 64 * 2**20

#: Channels of :class:`FrequencyResponseData`: (input, output) pairs, by hub condition.
FRF_CHANNELS = {
    "free": (("tau", "theta"), ("tau", "tip"), ("tau", "v_ps"), ("v_pa", "v_ps"),
             ("v_pa", "tip"), ("v_pa", "theta")),
    "locked": (("v_pa", "v_ps"), ("v_pa", "tip")),
}

_HUBS = ("free", "locked")
_PER_MODE = re.compile(r"^modal_damping_([1-9][0-9]*)$")


class MeasurementError(SmartbeamError, ValueError):
    """A measurement (a file or arrays) cannot be used: wrong units, missing or
    non-numeric columns, too few samples, a sample rate too low for the modes asked
    for. The message names the file (or argument) and says what to change.

    Examples
    --------
    >>> try:
    ...     FrequencyData([12.0, -3.0])
    ... except MeasurementError as err:
    ...     print(err)
    frequencies must be finite and > 0 [Hz], got [12.0, -3.0]
    """


class UnidentifiableError(SmartbeamError, ValueError):
    """The measurements cannot separate the free parameters: a parameter they do not
    depend on, or a combination of parameters they only see together (the Jacobian of
    the fit is singular along it). The message names the combination; fix one of its
    parameters or add a measurement that depends on it.

    Attributes
    ----------
    combinations : list of str
        The unidentifiable directions, in words.

    Examples
    --------
    >>> UnidentifiableError("x", combinations=["a and b"]).combinations
    ['a and b']
    """

    def __init__(self, message, combinations=()):
        super().__init__(message)
        self.combinations = list(combinations)


class CalibrationWarning(UserWarning):
    """A fit that ran but deserves a look: it stopped before converging, or a parameter
    sits on its bound.

    Examples
    --------
    >>> issubclass(CalibrationWarning, UserWarning)
    True
    """


# ----------------------------------------------------------------------- measurements
def _hub(hub):
    if hub not in _HUBS:
        raise ValueError(f"hub must be 'free' (the arm on its motor) or 'locked' (the hub "
                         f"clamped), got {hub!r}")
    return hub


def _vector(name, values, *, positive=False):
    try:
        arr = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise MeasurementError(f"{name} must be numbers, got {values!r}") from None
    bad = ~np.isfinite(arr) | ((arr <= 0) if positive else False)
    if arr.size == 0 or bad.any():
        raise MeasurementError(f"{name} must be finite{' and > 0' if positive else ''}"
                               f"{' [Hz]' if 'freq' in name else ''}, got "
                               f"{arr.tolist()!r}")
    return arr


@dataclasses.dataclass(frozen=True)
class FrequencyData:
    """Measured natural frequencies (and optionally damping ratios) of the arm.

    Parameters
    ----------
    frequencies : array_like
        Natural frequencies [Hz], one per measured mode.
    hub : {'locked', 'free'}, optional
        ``'locked'``: the hub was clamped (the clamped-free beam, the usual tap test);
        ``'free'``: the arm on its motor (free-hub modes).
    modes : array_like of int, optional
        Mode number (1 = lowest flexible mode) of each frequency; default 1, 2, ...
    damping : array_like, optional
        Measured damping ratio of each mode (NaN where not measured).
    sigma : array_like, optional
        Standard deviation of each frequency [Hz]; default 0.1 % of it.
    damping_sigma : array_like, optional
        Standard deviation of each damping ratio; default 5 % of it plus 1e-4.
    source : str, optional
        Where the data came from (a file name), for messages.

    Examples
    --------
    >>> data = FrequencyData([4.1, 23.7], hub="locked", damping=[0.005, 0.004])
    >>> data.modes, data.sigma.round(4)
    ((1, 2), array([0.0041, 0.0237]))
    """

    frequencies: np.ndarray
    hub: str = "locked"
    modes: tuple | None = None
    damping: np.ndarray | None = None
    sigma: np.ndarray | None = None
    damping_sigma: np.ndarray | None = None
    source: str = "frequencies"

    def __post_init__(self):
        f = _vector("frequencies", self.frequencies, positive=True)
        object.__setattr__(self, "frequencies", f)
        _hub(self.hub)
        modes = tuple(range(1, f.size + 1)) if self.modes is None else self.modes
        try:
            modes = tuple(int(m) for m in np.atleast_1d(modes))
        except (TypeError, ValueError):
            raise MeasurementError(f"modes must be integers >= 1, got {self.modes!r}") \
                from None
        if len(modes) != f.size or min(modes) < 1 or len(set(modes)) != len(modes):
            raise MeasurementError(f"modes must be {f.size} distinct integers >= 1 (one per "
                                   f"frequency), got {self.modes!r}")
        object.__setattr__(self, "modes", modes)
        sigma = 1e-3 * f if self.sigma is None else _vector("sigma", self.sigma,
                                                             positive=True)
        if sigma.size != f.size:
            raise MeasurementError(f"sigma must have one value per frequency ({f.size}), "
                                   f"got {sigma.size}")
        object.__setattr__(self, "sigma", sigma)
        if self.damping is not None:
            z = np.asarray(self.damping, dtype=float).ravel()
            if z.size != f.size or np.any(z[np.isfinite(z)] < 0) \
                    or np.any(z[np.isfinite(z)] >= 1):
                raise MeasurementError(f"damping must have one ratio in [0, 1) per frequency "
                                       f"({f.size}; NaN where not measured), got "
                                       f"{self.damping!r}")
            object.__setattr__(self, "damping", z)
            zs = 0.05 * np.nan_to_num(z) + 1e-4 if self.damping_sigma is None \
                else _vector("damping_sigma", self.damping_sigma, positive=True)
            object.__setattr__(self, "damping_sigma", zs)

    @property
    def kind(self):
        return "frequencies"


@dataclasses.dataclass(frozen=True)
class ModalEstimate:
    """Modes identified from a free-decay record by :func:`identify_modes`.

    Attributes
    ----------
    frequencies, damping : ndarray
        Damped-oscillation frequencies turned into natural frequencies [Hz], and
        damping ratios, ascending in frequency.
    frequency_std, damping_std : ndarray
        Their standard deviations from the fit's covariance.
    amplitudes : ndarray
        Initial amplitude of each mode in the signal's unit.
    offset, trend : float
        The fitted DC offset and linear trend [unit, unit/s].
    start : float
        Time [s] the fit starts at (after a saturated start).
    rms_residual : float
        RMS of the fit's residual (the noise), in the signal's unit.
    phases : ndarray
        Initial phase of each mode [rad].
    """

    frequencies: np.ndarray
    damping: np.ndarray
    frequency_std: np.ndarray
    damping_std: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray
    offset: float
    trend: float
    start: float
    rms_residual: float

    def signal(self, time, frequencies=None, damping=None):
        """The fitted decay at ``time`` [s] (optionally with other frequencies and
        damping ratios, as a model would give them)."""
        f = self.frequencies if frequencies is None else np.asarray(frequencies)
        z = self.damping if damping is None else np.asarray(damping)
        t = np.asarray(time, dtype=float) - self.start
        out = self.offset + self.trend * t
        for a, p, fk, zk in zip(self.amplitudes, self.phases, f, z, strict=True):
            w = 2 * np.pi * fk
            out = out + a * np.exp(-zk * w * t) * np.cos(w * np.sqrt(1 - zk**2) * t + p)
        return out


@dataclasses.dataclass(frozen=True)
class FreeDecayData:
    """A free-decay record: the arm released (or tapped) and left to ring down.

    Parameters
    ----------
    time : array_like
        Sample times [s], increasing and (nearly) uniformly spaced.
    signal : array_like
        The measured signal (any unit: a sensor voltage, a strain, an acceleration).
    hub : {'locked', 'free'}, optional
        Hub clamped (the clamped-free beam) or free (the arm on its motor).
    n_modes : int, optional
        Number of modes to identify (default: every visible one, at most 4: see
        :func:`identify_modes` for what counts as one).
    max_frequency : float, optional
        Highest frequency [Hz] to look for modes at; must lie below 0.4 times the
        sample rate.
    source : str, optional
        Where the data came from (a file name), for messages.

    Examples
    --------
    >>> t = np.arange(0, 2, 1e-3)
    >>> data = FreeDecayData(t, np.exp(-0.5 * t) * np.cos(2 * np.pi * 8 * t))
    >>> round(data.sample_rate)
    1000
    """

    time: np.ndarray
    signal: np.ndarray
    hub: str = "locked"
    n_modes: int | None = None
    max_frequency: float | None = None
    source: str = "free decay"

    def __post_init__(self):
        t = _vector(f"{self.source}: time", self.time)
        y = _vector(f"{self.source}: signal", self.signal)
        if t.size != y.size:
            raise MeasurementError(f"{self.source}: time and signal differ in length "
                                   f"({t.size} and {y.size})")
        if t.size < 32:
            raise MeasurementError(f"{self.source}: {t.size} samples are too few for a "
                                   "free-decay fit (at least 32; a few periods of the "
                                   "slowest mode)")
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise MeasurementError(f"{self.source}: the time column must increase strictly "
                                   f"(row {int(np.argmax(dt <= 0)) + 2} does not)")
        step = float(np.median(dt))
        if np.max(np.abs(dt - step)) > 0.05 * step:
            raise MeasurementError(f"{self.source}: the samples are not uniformly spaced "
                                   f"(steps from {dt.min():.4g} to {dt.max():.4g} s); "
                                   "resample the record")
        _hub(self.hub)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "signal", y)
        if self.n_modes is not None and (isinstance(self.n_modes, bool)
                                         or int(self.n_modes) != self.n_modes
                                         or not 1 <= self.n_modes <= 8):
            raise ValueError(f"n_modes must be an integer from 1 to 8, got {self.n_modes!r}")
        if self.max_frequency is not None:
            fmax = float(self.max_frequency)
            if not fmax > 0:
                raise ValueError(f"max_frequency must be > 0 [Hz], got {self.max_frequency!r}")
            self.check_rate(fmax)

    @property
    def sample_rate(self) -> float:
        """Samples per second [Hz]."""
        return 1.0 / float(np.median(np.diff(self.time)))

    def check_rate(self, frequency, what="the modes asked for"):
        """Raise :class:`MeasurementError` unless ``frequency`` [Hz] lies below 0.4 times
        the sample rate (2.5 samples per period of the fastest mode)."""
        fs = self.sample_rate
        if frequency > 0.4 * fs:
            raise MeasurementError(
                f"{self.source}: the sample rate {fs:.4g} Hz is too low for {what} (up to "
                f"{frequency:.4g} Hz): record at {2.5 * frequency:.4g} Hz or more, or ask "
                f"for modes below {0.4 * fs:.4g} Hz")

    @property
    def kind(self):
        return "free-decay"


def _base_signal(name):
    """``v_pa`` for ``v_pa_patchN``, ``v_ps`` for ``v_ps_patchN`` (the further patches'
    channels of :meth:`~smartbeam.FlexibleArm.linear_system`), else ``name``."""
    match = re.fullmatch(r"(v_pa|v_ps)_patch[1-9][0-9]*", str(name))
    return match.group(1) if match else name


@dataclasses.dataclass(frozen=True)
class FrequencyResponseData:
    """A measured frequency response of one channel of the arm.

    Parameters
    ----------
    frequency : array_like
        Frequencies [Hz], > 0.
    response : array_like of complex
        The response (output per input, SI units: V/V, rad/(N m), m/(N m), m/V).
    input, output : str
        The channel: ``v_pa -> v_ps``, ``tau -> theta``, ``tau -> tip``, ``v_pa -> tip``
        ... (:data:`FRF_CHANNELS`); with the hub free, a further patch of the arm's
        ``ArmParameters.extra_patches`` as ``v_pa_patchN`` or
        ``v_ps_patchN``.
    hub : {'free', 'locked'}, optional
        The arm on its motor or with the hub clamped (only ``v_pa`` inputs then).
    sigma : array_like, optional
        Relative standard deviation of each point (default 0.01: 1 % in magnitude and
        0.01 rad in phase).
    source : str, optional
        Where the data came from (a file name), for messages.

    Examples
    --------
    >>> f = np.array([1.0, 2.0, 3.0])
    >>> data = FrequencyResponseData(f, [1 + 0j, 2j, -1.0], "v_pa", "v_ps")
    >>> data.channel
    ('v_pa', 'v_ps')
    """

    frequency: np.ndarray
    response: np.ndarray
    input: str = "v_pa"
    output: str = "v_ps"
    hub: str = "free"
    sigma: np.ndarray | None = None
    source: str = "frequency response"

    def __post_init__(self):
        f = _vector(f"{self.source}: frequency", self.frequency, positive=True)
        try:
            h = np.asarray(self.response, dtype=complex).ravel()
        except (TypeError, ValueError):
            raise MeasurementError(f"{self.source}: response must be complex numbers") \
                from None
        if h.size != f.size:
            raise MeasurementError(f"{self.source}: frequency and response differ in length "
                                   f"({f.size} and {h.size})")
        if not np.all(np.isfinite(h)) or np.any(h == 0):
            raise MeasurementError(f"{self.source}: the response must be finite and non-zero "
                                   "at every frequency (drop the points of no coherence)")
        _hub(self.hub)
        if (_base_signal(self.input), _base_signal(self.output)) not in FRF_CHANNELS[self.hub] \
                or (self.hub == "locked" and self.input != "v_pa"):
            raise ValueError(f"{self.source}: channel {self.input} -> {self.output} with the "
                             f"hub {self.hub}: allowed "
                             f"{', '.join(f'{i} -> {o}' for i, o in FRF_CHANNELS[self.hub])}")
        sigma = np.full(f.size, 0.01) if self.sigma is None else np.broadcast_to(
            _vector("sigma", self.sigma, positive=True), f.shape).copy()
        object.__setattr__(self, "frequency", f)
        object.__setattr__(self, "response", h)
        object.__setattr__(self, "sigma", sigma)

    @property
    def channel(self):
        """``(input, output)``."""
        return self.input, self.output

    @property
    def kind(self):
        return "frf"


# --------------------------------------------------------------------- file readers
_NAME = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_ ]*?)\s*(?:[\[(]\s*([^\])]*)\s*[\])])?\s*$")


def _header(path, row):
    """Column names and units of a header row: ``time [s]``, ``time_s``, ``f (Hz)``."""
    out = []
    for cell in row:
        m = _NAME.match(cell)
        if not m:
            raise MeasurementError(f"{path}: cannot read the header cell {cell!r} (write "
                                   "name [unit], e.g. time [s])")
        name, unit = m.group(1).strip().lower().replace(" ", "_"), (m.group(2) or "").strip()
        if not unit:
            for suffix in ("_hz", "_khz", "_rad_s", "_ms", "_s", "_deg", "_rad", "_db"):
                if name.endswith(suffix) and name != suffix[1:]:
                    name, unit = name[: -len(suffix)], suffix[1:].replace("rad_s", "rad/s")
                    break
        out.append((name, unit.lower()))
    return out


def _read_csv(path):
    path = Path(path)
    try:
        text = _files.read_text(path, limit=MEASUREMENT_FILE_LIMIT, what="measurement file",
                                encoding="utf-8-sig")
    except OSError as err:
        raise MeasurementError(f"cannot read {path}: {err.strerror or err}") from err
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 2:
        raise MeasurementError(f"{path}: a measurement file needs a header row and data "
                               "rows (CSV)")
    dialect = csv.Sniffer().sniff(lines[0], delimiters=",;\t ") if "," not in lines[0] \
        else csv.excel
    rows = list(csv.reader(lines, dialect))
    header = _header(path, [c for c in rows[0] if c.strip()])
    try:
        float(rows[0][0])
    except ValueError:
        pass
    else:
        raise MeasurementError(f"{path}: the first row must be a header naming the columns "
                               "(e.g. time [s], signal [V])")
    data = []
    for i, row in enumerate(rows[1:], start=2):
        cells = [c for c in row if c.strip()]
        if len(cells) != len(header):
            raise MeasurementError(f"{path}: row {i} has {len(cells)} values, the header "
                                   f"{len(header)} columns")
        try:
            data.append([complex(c.strip().replace("i", "j")) if "j" in c or "i" in c
                         else float(c) for c in cells])
        except ValueError:
            raise MeasurementError(f"{path}: row {i} holds a value that is not a number: "
                                   f"{row!r}") from None
    return header, data


def _column(path, header, data, names, what, *, units=None, required=True):
    """The column whose name is one of ``names``: (values, unit)."""
    for j, (name, unit) in enumerate(header):
        if name in names:
            if units is not None and unit not in units:
                raise MeasurementError(
                    f"{path}: column {name!r} is in {unit or 'no unit'!r}; {what} must be in "
                    f"{' or '.join(repr(u) for u in units if u) or 'SI units'}")
            return np.array([row[j] for row in data]), unit
    if required:
        columns = ", ".join(n for n, _ in header)
        raise MeasurementError(f"{path}: no {what.removeprefix('the ')} column (header "
                               f"{columns}; expected one of {', '.join(names)})")
    return None, None


def _hz(path, header, data):
    values, unit = _column(path, header, data, ("frequency", "freq", "f"), "the frequency",
                           units=("hz", "", "khz", "rad/s"))
    if unit == "rad/s":
        raise MeasurementError(f"{path}: frequencies are in rad/s; give them in Hz (divide "
                               "by 2 pi)")
    values = np.real(values).astype(float)
    return values * (1e3 if unit == "khz" else 1.0)


def read_measurement(path, kind, *, hub="locked", input="v_pa", output="v_ps",
                     n_modes=None, max_frequency=None):
    """Read a measurement file (CSV with a header row).

    Parameters
    ----------
    path : str or Path
    kind : {'frequencies', 'free-decay', 'frf'}
        * ``'frequencies'``: columns ``frequency [Hz]``, optionally ``mode``,
          ``damping`` (ratio), ``sigma [Hz]``;
        * ``'free-decay'``: ``time [s]`` first, then the signal (one column; any unit);
        * ``'frf'``: ``frequency [Hz]`` and either ``real, imag`` or
          ``magnitude, phase [deg]`` (``magnitude [dB]`` and ``phase [rad]`` are read
          too); a single column of complex numbers (``response``, ``1+2j``) works too.
    hub : {'locked', 'free'}, optional
    input, output : str, optional
        The channel of a frequency response (:data:`FRF_CHANNELS`).
    n_modes, max_frequency : optional
        Of a free decay (see :class:`FreeDecayData`).

    Returns
    -------
    FrequencyData, FreeDecayData or FrequencyResponseData

    Raises
    ------
    MeasurementError
        Naming the file: missing columns, wrong units (frequencies in rad/s, time in
        ms), values that are not numbers, a sample rate too low for the modes asked for.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = pathlib.Path(tmp) / "tap.csv"
    ...     _ = path.write_text("mode,frequency [Hz]\\n1,4.12\\n2,23.8\\n")
    ...     read_measurement(path, "frequencies").frequencies
    array([ 4.12, 23.8 ])
    """
    source = str(path)
    header, data = _read_csv(path)
    if kind == "frequencies":
        f = _hz(path, header, data)
        modes, _ = _column(path, header, data, ("mode", "modes", "n"), "mode", required=False)
        zeta, _ = _column(path, header, data, ("damping", "zeta", "damping_ratio"),
                          "the damping ratio", units=("", "-"), required=False)
        sigma, _ = _column(path, header, data, ("sigma", "std"), "sigma",
                           units=("hz", ""), required=False)
        return FrequencyData(f, hub=hub, modes=None if modes is None else np.real(modes),
                             damping=None if zeta is None else np.real(zeta),
                             sigma=None if sigma is None else np.real(sigma), source=source)
    if kind == "free-decay":
        name, unit = header[0]
        if name not in ("time", "t"):
            raise MeasurementError(f"{path}: the first column must be the time [s], got "
                                   f"{name!r}")
        if unit not in ("s", ""):
            raise MeasurementError(f"{path}: the time column is in {unit!r}; give it in "
                                   "seconds (s)")
        if len(header) != 2:
            raise MeasurementError(f"{path}: a free-decay file has two columns (time [s], "
                                   f"then the signal), got {len(header)}")
        t = np.real(np.array([row[0] for row in data]))
        y = np.real(np.array([row[1] for row in data]))
        return FreeDecayData(t, y, hub=hub, n_modes=n_modes, max_frequency=max_frequency,
                             source=source)
    if kind == "frf":
        f = _hz(path, header, data)
        names = [n for n, _ in header]
        if "real" in names or "re" in names:
            re_, _ = _column(path, header, data, ("real", "re"), "real part")
            im_, _ = _column(path, header, data, ("imag", "im", "imaginary"), "imaginary part")
            h = np.real(re_) + 1j * np.real(im_)
        elif "magnitude" in names or "mag" in names:
            mag, mu = _column(path, header, data, ("magnitude", "mag"), "magnitude")
            ph, pu = _column(path, header, data, ("phase",), "phase",
                             units=("deg", "rad", "degrees", ""))
            mag, ph = np.real(mag), np.real(ph)
            if pu == "":
                raise MeasurementError(f"{path}: the phase column needs its unit (phase [deg] "
                                       "or phase [rad])")
            mag = 10 ** (mag / 20) if mu == "db" else mag
            h = mag * np.exp(1j * (np.deg2rad(ph) if pu.startswith("deg") else ph))
        else:
            h, _ = _column(path, header, data, ("response", "h", "frf"),
                           "response (or real, imag; or magnitude, phase)")
        return FrequencyResponseData(f, h, input=input, output=output, hub=hub,
                                     source=source)
    raise ValueError(f"kind must be 'frequencies', 'free-decay' or 'frf', got {kind!r}")


# -------------------------------------------------------------- free-decay analysis
def _saturated_start(y):
    """Index of the first sample after a saturated (clipped) start: if the record sits
    at its maximum (or minimum) for three samples in a row, the fit starts after the
    last sample at that level."""
    span = np.ptp(y)
    if span == 0:
        return 0
    tol = 1e-6 * span
    last = 0
    for extreme in (y.max(), y.min()):
        at = np.abs(y - extreme) <= tol
        runs = at[:-2] & at[1:-1] & at[2:]
        if runs.any():
            last = max(last, int(np.flatnonzero(at).max()) + 1)
    return last


def _strongest_peak(t, y, max_frequency, exclude, guard=2):
    """Frequency [Hz] of the strongest peak of the record's spectrum (half-Hann window,
    zero padding) that stands 10 times above the spectrum's median and lies more than
    ``guard`` frequency bins (of the record, ``1 / T``) from every frequency of
    ``exclude``; None if there is none."""
    import scipy.signal  # not at the top: 0.4 s to import (with scipy.stats)
    dt = t[1] - t[0]
    yd = scipy.signal.detrend(y)
    n_fft = 1 << math.ceil(math.log2(8 * y.size))
    # the falling half of a Hann window: full weight on the start, where a decay is
    # strongest, tapered to zero at the end to keep the side lobes low
    taper = np.hanning(2 * y.size)[y.size:]
    spec = np.abs(np.fft.rfft(yd * taper, n_fft))
    freq = np.fft.rfftfreq(n_fft, dt)
    df_record = 1.0 / (t[-1] - t[0])
    keep = (freq >= 3 * df_record) & (freq <= max_frequency)
    for f in exclude:
        keep &= np.abs(freq - f) > guard * df_record
    if not keep.any():
        return None
    floor = np.median(spec[(freq >= 3 * df_record) & (freq <= max_frequency)])
    peaks, props = scipy.signal.find_peaks(np.where(keep, spec, 0.0), height=10.0 * floor)
    if peaks.size == 0:
        return None
    return float(freq[peaks[np.argmax(props["peak_heights"])]])


def _decay_basis(tau, f, z):
    cols = [np.ones_like(tau), tau]
    for fk, zk in zip(f, z, strict=True):
        w = 2 * np.pi * fk
        env = np.exp(-zk * w * tau)
        wd = w * np.sqrt(max(1 - zk**2, 1e-12))
        cols += [env * np.cos(wd * tau), env * np.sin(wd * tau)]
    return np.column_stack(cols)


def identify_modes(data: FreeDecayData, *, frequencies=None):
    """Frequencies and damping ratios of the modes visible in a free-decay record.

    The record after its saturated start (if any) is fitted with
    ``offset + trend t + sum_k A_k exp(-zeta_k w_k t) cos(w_k sqrt(1 - zeta_k^2) t + p_k)``
    by variable projection: the amplitudes, offset and trend are linear least squares
    inside a nonlinear least-squares fit of the frequencies and damping ratios, started
    from the spectrum's peaks.

    The modes are added one at a time, the strongest spectral peak of the residual first,
    each kept if the fit determines it (frequency to 1 %, damping ratio below 0.45) and
    it lowers the residual by more than 50 noise variances. Without ``data.n_modes`` (the
    automatic count) a component is not counted as a mode either if its frequency lies
    within the record's frequency resolution ``1 / T`` (``T`` the record's length) of a
    stronger mode's (two components a record of that length cannot resolve: one mode
    whose frequency drifts with the amplitude), or if its amplitude is below
    :data:`MIN_MODE_AMPLITUDE` times the strongest mode's (and then the search stops:
    the peaks left are weaker still); a spectral peak within ``3 / T`` of a mode found is
    not tried (its side lobe, or its drift). :func:`calibrate` also leaves out, in the
    automatic count, a mode farther than :data:`MODEL_MATCH_FACTOR` from every mode of
    the model.

    Parameters
    ----------
    data : FreeDecayData
    frequencies : array_like, optional
        Starting frequencies [Hz] (default: the spectrum's visible peaks).

    Returns
    -------
    ModalEstimate

    Raises
    ------
    MeasurementError
        If no mode is visible, or a mode lies above 0.4 times the sample rate.

    Examples
    --------
    >>> t = np.arange(0, 4, 2e-3)
    >>> w, zeta = 2 * np.pi * 5.0, 0.02
    >>> y = 0.1 + np.exp(-zeta * w * t) * np.cos(w * np.sqrt(1 - zeta**2) * t)
    >>> est = identify_modes(FreeDecayData(t, y))
    >>> est.frequencies.round(4), est.damping.round(4)
    (array([5.]), array([0.02]))
    """
    if not isinstance(data, FreeDecayData):
        raise ValueError(f"data must be a FreeDecayData, got {type(data).__name__}")
    start = _saturated_start(data.signal)
    t, y = data.time[start:], data.signal[start:]
    if t.size < 32:
        raise MeasurementError(f"{data.source}: after the saturated start only {t.size} "
                               "samples are left")
    fmax = 0.4 * data.sample_rate if data.max_frequency is None else data.max_frequency
    tau = t - t[0]
    scale = np.std(y) or 1.0
    yn = y / scale
    if frequencies is None:
        est = _greedy_modes(t, tau, yn, fmax, data.n_modes or 4,
                            automatic=data.n_modes is None)
    else:
        f0 = np.sort(_vector("frequencies", frequencies, positive=True))
        data.check_rate(float(f0.max()), "the modes asked for")
        est = _fit_decay(tau, yn, f0)
    if est is None:
        raise MeasurementError(f"{data.source}: no decaying oscillation is visible in the "
                               f"record (below {fmax:.4g} Hz)")
    data.check_rate(float(est[0].max()), "the modes found")
    f, z, fstd, zstd, _, _ = est
    k = f.size
    basis = _decay_basis(tau, f, z)
    coef, *_ = np.linalg.lstsq(basis, y, rcond=None)
    resid = basis @ coef - y
    s2 = float(resid @ resid) / max(resid.size - 4 * k - 2, 1)
    c, s = coef[2::2], coef[3::2]
    amps, phases = np.hypot(c, s), np.arctan2(-s, c)
    std = np.r_[fstd, zstd]
    # damped frequency w sqrt(1 - z^2) was fitted through w: f is the natural frequency
    order = np.argsort(f)
    return ModalEstimate(
        frequencies=f[order], damping=z[order], frequency_std=std[:k][order],
        damping_std=std[k:][order], amplitudes=amps[order], phases=phases[order],
        offset=float(coef[0]), trend=float(coef[1]), start=float(t[0]),
        rms_residual=float(np.sqrt(s2)))


def _decay_jacobian(tau, yn, x, k):
    """Jacobian of the variable-projection residual (Kaufman's approximation: the
    derivative of the basis times the linear coefficients, projected off the basis)."""
    f, z = x[:k], x[k:]
    basis = _decay_basis(tau, f, z)
    q, _ = np.linalg.qr(basis)
    coef, *_ = np.linalg.lstsq(basis, yn, rcond=None)
    cols = []
    for j in range(k):
        w = 2 * np.pi * f[j]
        root = np.sqrt(max(1 - z[j] ** 2, 1e-12))
        env = np.exp(-z[j] * w * tau)
        c, s = coef[2 + 2 * j], coef[3 + 2 * j]
        cos, sin = np.cos(w * root * tau), np.sin(w * root * tau)
        mode = env * (c * cos + s * sin)
        dphase = env * (-c * sin + s * cos)  # d/d(phase argument)
        # d/df: envelope rate z w and oscillation w root both scale with f
        d_f = 2 * np.pi * tau * (-z[j] * mode + root * dphase)
        d_z = tau * (-w * mode - w * z[j] / root * dphase)
        cols += [d_f, d_z]
    d = np.column_stack(cols)
    d = d - q @ (q.T @ d)
    out = np.empty((tau.size, 2 * k))
    out[:, :k], out[:, k:] = d[:, 0::2], d[:, 1::2]
    return out


def _greedy_modes(t, tau, yn, fmax, max_modes, automatic=False):
    """Modes one at a time: the strongest spectral peak of what the modes found so far
    leave unexplained is added if the fit then determines it (frequency to 1 %, damping
    below 0.45) and it lowers the residual by more than 50 noise variances; with
    ``automatic`` also if no other mode lies within the record's resolution of it and its
    amplitude is at least :data:`MIN_MODE_AMPLITUDE` of the strongest (else the search
    ends)."""
    found, est, tried = np.array([]), None, []
    resolution = 1.0 / (t[-1] - t[0])
    rss = float(np.sum((yn - np.polyval(np.polyfit(tau, yn, 1), tau)) ** 2))
    for _ in range(max_modes + 6):
        if found.size == max_modes:
            break
        resid = yn if est is None else est[5]
        # automatic: a peak within 3 bins of a mode found is its side lobe or its drift
        peak = _strongest_peak(t, resid, fmax, [*found, *tried], guard=3 if automatic else 2)
        if peak is None:
            break
        trial = _fit_decay(tau, yn, np.r_[found, peak])
        f, z, fstd, _, amps, r = trial
        s2 = float(r @ r) / max(r.size - 4 * f.size - 2, 1)
        determined = np.all(fstd < 0.01 * f) and np.all(z < 0.45) \
            and np.all(amps > 1e-3 * amps.max())
        if determined and automatic and found.size:
            new = _new_component(f, found)
            others = np.delete(f, new)
            if amps[new] < MIN_MODE_AMPLITUDE * amps.max():
                break  # the remaining peaks are weaker still
            determined = np.min(np.abs(others - f[new])) > resolution
        if determined and rss - float(r @ r) > 50 * s2:
            found, est, rss = f, trial, float(r @ r)
        else:
            tried.append(peak)
    return est


def _new_component(f, found):
    """Index in ``f`` (a fit's frequencies) of the component added to the modes ``found``
    before: the one left when each of those takes its nearest component."""
    left = list(range(len(f)))
    for old in found:
        left.remove(min(left, key=lambda i: abs(f[i] - old)))
    return left[0]


def _fit_decay(tau, yn, f0):
    """Variable-projection fit of damped sinusoids: (f, zeta, f_std, zeta_std, amps,
    residual)."""
    import scipy.optimize  # not at the top: 0.2 s to import

    k = f0.size

    def residual(x):
        basis = _decay_basis(tau, x[:k], x[k:])
        coef, *_ = np.linalg.lstsq(basis, yn, rcond=None)
        return basis @ coef - yn

    lower = np.r_[0.8 * f0, np.zeros(k)]
    upper = np.r_[1.2 * f0, np.full(k, 0.5)]
    best = None
    for z_start in (0.01, 0.1):
        sol = scipy.optimize.least_squares(residual, np.r_[f0, np.full(k, z_start)],
                                           jac=lambda x: _decay_jacobian(tau, yn, x, k),
                                           bounds=(lower, upper),
                                           x_scale=np.r_[1e-3 * f0, np.full(k, 1e-3)])
        if best is None or sol.cost < best.cost:
            best = sol
        if best.cost < 0.5 * 1e-2 * yn.size:  # residual below 10 % of the signal: done
            break
    x, r = best.x, best.fun
    s2 = float(r @ r) / max(r.size - 4 * k - 2, 1)
    cov = s2 * np.linalg.pinv(best.jac.T @ best.jac)
    std = np.sqrt(np.abs(np.diag(cov)))
    basis = _decay_basis(tau, x[:k], x[k:])
    coef, *_ = np.linalg.lstsq(basis, yn, rcond=None)
    amps = np.hypot(coef[2::2], coef[3::2])
    return x[:k], x[k:], std[:k], std[k:], amps, r


# --------------------------------------------------------------------- the model side
def _apply(base, names, values, ref_omega):
    """``base`` with the calibration parameters ``names`` set to ``values``."""
    top, beam, patch = {}, {}, {}
    damping = base.modal_damping
    per_mode = {}
    rayleigh = {}
    for name, value in zip(names, values, strict=True):
        value = float(value)
        if name in ("youngs_modulus", "density"):
            beam[name] = value
        elif name in ("patch_youngs_modulus", "patch_density"):
            patch[name[6:]] = value
        elif name in ("hub_inertia", "tip_mass", "tip_inertia", "root_stiffness",
                      "root_inertia"):
            top[name] = value
        elif name == "coupling_scale":
            patch["d31_scale"] = value
        elif name == "modal_damping":
            damping = value
        elif name in ("rayleigh_alpha", "rayleigh_beta"):
            rayleigh[name[9:]] = value
        else:
            per_mode[int(_PER_MODE.match(name).group(1))] = value
    if per_mode:
        n = max(max(per_mode), len(damping) if isinstance(damping, tuple) else 1)
        current = base.damping_ratios(ref_omega[:n]) if not isinstance(damping, float) \
            else np.full(n, damping)
        ratios = list(np.resize(current, n))
        for k, value in per_mode.items():
            ratios[k - 1] = value
        damping = tuple(float(r) for r in ratios)
    if rayleigh:
        start = _rayleigh_start(base, ref_omega)
        damping = RayleighDamping(rayleigh.get("alpha", start.alpha),
                                  rayleigh.get("beta", start.beta))
    if beam:
        top["beam"] = dataclasses.replace(base.beam, **beam)
    if patch:
        scale = patch.pop("d31_scale", 1.0)

        def change(p):
            return dataclasses.replace(p, d31=p.d31 * scale, **patch)

        for name in ("actuator", "sensor"):
            if getattr(base, name) is not None:
                top[name] = change(getattr(base, name))
        if base.extra_patches:
            top["extra_patches"] = tuple((r, change(p)) for r, p in base.extra_patches)
    top["modal_damping"] = damping
    return dataclasses.replace(base, **top)


def _rayleigh_start(base, omega):
    if isinstance(base.modal_damping, RayleighDamping):
        return base.modal_damping
    z = base.damping_ratios(omega[:1])[0]
    return RayleighDamping(z * omega[0], z / omega[0])


def _initial_value(base, name, omega):
    if name in ("youngs_modulus", "density"):
        return getattr(base.beam, name)
    if name in ("patch_youngs_modulus", "patch_density"):
        patch = base.actuator or base.sensor
        return getattr(patch, name[6:])
    if name in ("hub_inertia", "tip_mass", "tip_inertia", "root_inertia"):
        return getattr(base, name)
    if name == "root_stiffness":
        return base.root_stiffness if not base.rigid_root else _ROOT_START * _root_scale(base)
    if name == "coupling_scale":
        return 1.0
    if name == "modal_damping":
        return float(np.mean(base.damping_ratios(omega[:1])))
    if name.startswith("rayleigh_"):
        return getattr(_rayleigh_start(base, omega), name[9:])
    k = int(_PER_MODE.match(name).group(1))
    return float(base.damping_ratios(omega[:k])[k - 1])


#: A rigid arm's joint fit starts at this many times the root section's EI / L.
_ROOT_START = 50.0


def _root_scale(base):
    """EI / L of the root section [N m/rad]: the joint stiffness that matters."""
    return sections(base)[0].bending_stiffness / base.beam.length


def _default_bounds(base, name, value, omega):
    beam = base.beam
    if name == "root_stiffness":
        return 0.5 * _root_scale(base), 1e5 * _root_scale(base)
    if name == "root_inertia":
        return 0.0, max(beam.inertia_about_root, 5 * value)
    if name in ("tip_mass",):
        return 0.0, max(10 * beam.mass, 5 * value)
    if name == "tip_inertia":
        return 0.0, max(beam.mass * beam.length**2, 5 * value)
    if name == "coupling_scale":
        return 0.05, 20.0
    if name == "modal_damping" or _PER_MODE.match(name):
        return 0.0, 0.5
    if name == "rayleigh_alpha":
        return 0.0, float(omega[0])
    if name == "rayleigh_beta":
        return 0.0, 1.0 / float(omega[0])
    return value / 5.0, value * 5.0


def _reference_scale(base, name, value, omega):
    if value > 0:
        return value
    beam = base.beam
    return {"tip_mass": 0.05 * beam.mass, "tip_inertia": 1e-3 * beam.mass * beam.length**2,
            "root_inertia": 1e-3 * beam.inertia_about_root,
            "rayleigh_alpha": 0.01 * omega[0], "rayleigh_beta": 0.01 / omega[0]}.get(
                name, 0.01)


def _check_free(base, free):
    if isinstance(free, str):
        free = [n.strip() for n in free.split(",") if n.strip()]
    free = list(free)
    if not free:
        raise ValueError("free must name at least one parameter; allowed: "
                         f"{', '.join(CALIBRATION_PARAMETERS)}")
    for name in free:
        if (name not in CALIBRATION_PARAMETERS and not _PER_MODE.match(name)) \
                or name == "modal_damping_<k>":
            raise ValueError(f"free names an unknown parameter {name!r}; allowed: "
                             f"{', '.join(CALIBRATION_PARAMETERS)}")
    if len(set(free)) != len(free):
        raise ValueError(f"free names a parameter twice: {free!r}")
    kinds = {("uniform" if n == "modal_damping" else "per-mode" if _PER_MODE.match(n)
              else "rayleigh") for n in free if "damping" in n or n.startswith("rayleigh")}
    if len(kinds) > 1:
        raise ValueError(f"free mixes damping forms ({', '.join(sorted(kinds))}): free "
                         "modal_damping, or modal_damping_1, modal_damping_2, ..., or "
                         "rayleigh_alpha and rayleigh_beta")
    if any(n.startswith("patch_") or n == "coupling_scale" for n in free) and not base.patches:
        raise ValueError("free names a patch parameter, but the arm has no patches")
    return free


#: An identified mode whose nearest model mode is taken by a stronger one is matched to
#: the next free model mode only if that lies within this factor of its frequency.
_NEXT_MODE_FACTOR = 1.5


def _match_modes(est, model_f, source, automatic=False):
    """Match the modes of a free decay to the model's (strongest first): each to its
    nearest model mode, or, if a stronger one took it, to the nearest free one within
    :data:`_NEXT_MODE_FACTOR`; an estimate with neither is left out with a warning (two
    estimates on one mode: an amplitude-dependent frequency, or close modes the beam
    model has not, such as torsion). With ``automatic`` (the record's modes counted
    automatically) an estimate farther than :data:`MODEL_MATCH_FACTOR` from every model
    mode is left out too, with a warning. Returns (indices kept, ascending; their
    modes)."""
    taken = {}
    for k in np.argsort(-np.asarray(est.amplitudes)):
        f = est.frequencies[k]
        order = np.argsort(np.abs(np.log(model_f / f)))
        near = float(model_f[order[0]])
        if automatic and abs(math.log(near / f)) > math.log(MODEL_MATCH_FACTOR):
            warnings.warn(f"{source}: the identified mode at {f:.4g} Hz is left out: no mode "
                          f"of the model lies within a factor {MODEL_MATCH_FACTOR:g} of it "
                          f"(the nearest: {near:.4g} Hz), so it is a component the beam "
                          "model has not; set n_modes (--decay-modes) to count it",
                          CalibrationWarning, stacklevel=3)
            continue
        free = [int(i) for i in order if int(i) not in taken.values()]
        if free and (free[0] == int(order[0])
                     or abs(math.log(model_f[free[0]] / f)) <= math.log(_NEXT_MODE_FACTOR)):
            taken[int(k)] = free[0]
            continue
        warnings.warn(f"{source}: the identified mode at {f:.4g} Hz is left out: the model's "
                      f"nearest mode ({near:.4g} Hz) matches a stronger identified mode and "
                      f"no other model mode lies within a factor {_NEXT_MODE_FACTOR:g} (an "
                      "amplitude-dependent frequency, or a mode the beam model has not; fit "
                      "a window of smaller amplitude or set n_modes)",
                      CalibrationWarning, stacklevel=3)
    keep = sorted(taken)
    return np.array(keep, dtype=int), [taken[k] + 1 for k in keep]


def _modes_of(arm, hub, need_damping):
    if hub == "free":
        return arm.natural_frequencies(), (arm.damping_ratios() if need_damping else None)
    f = arm.clamped_frequencies()
    return f, (arm.params.damping_ratios(2 * np.pi * f) if need_damping else None)


def model_response(arm, data: FrequencyResponseData):
    """The model's frequency response on the channel of ``data`` at its frequencies.

    Parameters
    ----------
    arm : FlexibleArm
    data : FrequencyResponseData

    Returns
    -------
    ndarray of complex

    Examples
    --------
    >>> arm = FlexibleArm(ArmParameters.paper(), 4)
    >>> data = FrequencyResponseData([0.1], [1.0], "v_pa", "v_ps", hub="locked")
    >>> h = model_response(arm, data)
    >>> bool(abs(h[0] / arm.locked_static_gains()[0] - 1) < 1e-3)
    True
    """
    if data.hub == "locked":
        system = arm.locked_system()
    else:
        system = arm.linear_system(all_patches=(data.input, data.output) != (
            _base_signal(data.input), _base_signal(data.output)))
    if data.input not in system.input_labels or data.output not in system.output_labels:
        raise ValueError(f"{data.source}: the arm has no {data.input} -> {data.output} channel "
                         f"(inputs {system.input_labels}, outputs {system.output_labels})")
    i, o = system.input_labels.index(data.input), system.output_labels.index(data.output)
    a, b, c, d = system.A, system.B[:, i], system.C[o], system.D[o, i]
    s = 2j * np.pi * data.frequency
    eye = np.eye(a.shape[0])
    x = np.linalg.solve(s[:, None, None] * eye[None] - a[None], np.broadcast_to(
        b, (s.size, b.size))[..., None])[..., 0]
    return x @ c + d


def _resonance_peaks(data, arm):
    """The resonance peaks of a measured frequency response (local maxima of the
    magnitude at least 6 dB above their surroundings, placed by a parabola through the
    three points around each) as :class:`FrequencyData` matched to the nearest modes of
    ``arm``; None if there is none."""
    import scipy.signal  # not at the top: 0.4 s to import (with scipy.stats)
    logmag = np.log(np.abs(data.response))
    found, _ = scipy.signal.find_peaks(logmag, prominence=np.log(2.0))
    found = found[(found > 0) & (found < logmag.size - 1)]
    if found.size == 0:
        return None
    logf = np.log(data.frequency)
    peaks = []
    for i in found:
        x, y = logf[i - 1:i + 2], logmag[i - 1:i + 2]
        a, b, _ = np.polyfit(x - x[1], y, 2)
        shift = -b / (2 * a) if a < 0 else 0.0
        peaks.append(float(np.exp(x[1] + np.clip(shift, x[0] - x[1], x[2] - x[1]))))
    peaks = np.array(peaks)
    model_f, _ = _modes_of(arm, data.hub, False)
    modes = []
    for f in peaks:
        order = np.argsort(np.abs(np.log(model_f / f)))
        modes.append(int(next(i for i in order if i + 1 not in modes)) + 1)
    spacing = np.gradient(data.frequency)[found]
    return FrequencyData(peaks, hub=data.hub, modes=modes, sigma=spacing, source=data.source)


# ------------------------------------------------------------------------ the result
@dataclasses.dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes
    ----------
    params, initial : ArmParameters
        The calibrated arm and the one the fit started from.
    free : tuple of str
        The fitted parameters.
    values, initial_values, std : dict
        ``name -> value`` after the fit, before it, and its standard deviation.
    intervals : dict
        ``name -> (low, high)``: the ``level`` confidence interval of each parameter.
    level : float
        The intervals' confidence level (0.95).
    correlation : ndarray
        Correlation matrix of the fitted parameters.
    condition_number : float
        Of the weighted Jacobian with each column scaled to unit norm (1: orthogonal
        effects; above about 1e4 the fit cannot separate the parameters).
    singular_values : ndarray
        Of that scaled Jacobian, relative to the largest.
    weak_combinations : list of str
        The poorly determined directions, in words (relative singular value < 0.01).
    rms_before, rms_after : float
        RMS of the weighted residuals before and after the fit (about 1 when the model
        matches the data to its stated accuracy).
    measurements : tuple
        The measurements fitted (free decays as their identified modes).
    raw_measurements : tuple
        The measurements as given.
    estimates : tuple
        The :class:`ModalEstimate` of each free decay (None for the other kinds).
    n_modes : int
        Assumed modes of the model used in the fit.
    nfev : int
        Model evaluations.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> paper = ArmParameters.paper()
    >>> measured = FlexibleArm(paper.replace(tip_mass=0.02), 6).clamped_frequencies()[:3]
    >>> result = calibrate(paper, FrequencyData(measured), free=["tip_mass"])
    >>> round(result.params.tip_mass, 5), list(result.uncertainty)
    (0.02, ['tip_mass'])
    """

    params: ArmParameters
    initial: ArmParameters
    free: tuple
    values: dict
    initial_values: dict
    std: dict
    intervals: dict
    level: float
    correlation: np.ndarray
    condition_number: float
    singular_values: np.ndarray
    weak_combinations: list
    rms_before: float
    rms_after: float
    measurements: tuple
    raw_measurements: tuple
    estimates: tuple
    n_modes: int
    nfev: int

    @property
    def uncertainty(self):
        """``{name: (low, high)}`` of the box the intervals span, in the names of
        :data:`smartbeam.design.uncertainty.UNCERTAIN_PARAMETERS` (pass it as
        ``uncertainty=`` to a robust design, or to
        :func:`smartbeam.design.uncertainty_box`). Patch moduli and densities have no
        box entry (the calibrated arm carries their fitted values); ``coupling_scale``
        becomes a d31 range; damping parameters a ``damping_scale`` range (the widest
        relative interval among them)."""
        out = {}
        patch = self.params.actuator or self.params.sensor
        scales = []
        for name in self.free:
            lo, hi = self.intervals[name]
            value = self.values[name]
            if name in ("youngs_modulus", "density", "hub_inertia", "root_stiffness"):
                out[name] = (max(lo, 1e-3 * value), hi)
            elif name in ("tip_mass", "tip_inertia", "root_inertia"):
                out[name] = (max(lo, 0.0), hi)
            elif name == "coupling_scale":
                d = patch.d31
                ends = sorted((d * max(lo, 1e-3) / value, d * hi / value))
                out["d31"] = tuple(ends)
            elif "damping" in name or name.startswith("rayleigh"):
                if value > 0:
                    scales.append((max(lo, 0.0) / value, hi / value))
        if scales:
            out["damping_scale"] = (min(s[0] for s in scales), max(s[1] for s in scales))
        return out

    def predictions(self, params=None):
        """Model values next to each measurement, for ``params`` (default the calibrated
        arm): a list of dicts (``kind``, ``measured``, ``model`` and the abscissa)."""
        params = self.params if params is None else params
        arm = FlexibleArm(params, self.n_modes)
        out = []
        for data, est in zip(self.measurements, self.estimates, strict=True):
            if isinstance(data, FrequencyResponseData):
                out.append({"kind": "frf", "frequency": data.frequency,
                            "measured": data.response, "model": model_response(arm, data),
                            "channel": data.channel, "hub": data.hub})
                continue
            f, z = _modes_of(arm, data.hub, True)
            idx = np.array(data.modes) - 1
            item = {"kind": "frequencies" if est is None else "free-decay", "hub": data.hub,
                    "modes": data.modes, "measured": data.frequencies, "model": f[idx],
                    "measured_damping": data.damping, "model_damping": z[idx]}
            if est is not None:
                item["estimate"] = est
            out.append(item)
        return out

    def to_dict(self):
        """JSON-ready summary (the ``smartbeam-calibration`` document of ``smartbeam
        fit``)."""
        return {
            "format": {"name": "smartbeam-calibration", "version": 1},
            "free": list(self.free),
            "values": dict(self.values), "initial_values": dict(self.initial_values),
            "std": dict(self.std),
            "intervals": {k: list(v) for k, v in self.intervals.items()},
            "level": self.level, "condition_number": self.condition_number,
            "singular_values": self.singular_values,
            "weak_combinations": list(self.weak_combinations),
            "correlation": self.correlation,
            "rms_before": self.rms_before, "rms_after": self.rms_after,
            "n_modes": self.n_modes, "nfev": self.nfev,
            "uncertainty": {k: list(v) for k, v in self.uncertainty.items()},
            "params": self.params.to_dict(),
        }

    def __str__(self):
        lines = [f"Calibration of {len(self.free)} parameter(s) ({self.n_modes} assumed "
                 f"modes, {self.nfev} model evaluations)",
                 f"  weighted RMS residual {self.rms_before:.4g} -> {self.rms_after:.4g}",
                 f"  {'parameter':<22s} {'initial':>12s} {'fitted':>12s} "
                 f"{round(self.level * 100)}% interval"]
        for name in self.free:
            lo, hi = self.intervals[name]
            lines.append(f"  {name:<22s} {self.initial_values[name]:>12.6g} "
                         f"{self.values[name]:>12.6g} [{lo:.6g}, {hi:.6g}]")
        lines.append(f"  Jacobian condition number {self.condition_number:.3g}")
        lines += [f"  weakly determined: {w}" for w in self.weak_combinations]
        return "\n".join(lines)


# ------------------------------------------------------------------------ calibrate
def _combination_text(vector, names, singular):
    order = np.argsort(-np.abs(vector))
    main = [i for i in order if abs(vector[i]) >= 0.2 * abs(vector[order[0]])]
    effect = "changes nothing measured" if singular else "is poorly determined"
    if len(main) == 1:
        return (f"{names[main[0]]} (the measurements do not depend on it)" if singular
                else f"{names[main[0]]} (the measurements depend on it only weakly)")
    terms = " ".join(f"{'+' if vector[i] * vector[main[0]] > 0 else '-'} "
                     f"{abs(vector[i]):.2f} {names[i]}" for i in main)
    return (f"{' and '.join(names[i] for i in main)} only together (the direction "
            f"{terms.lstrip('+ ')}, in relative changes, {effect})")


def _default_modes(base, measurements):
    """Enough modes for the model's highest frequency to lie 1.5 times above the highest
    measured natural frequency, and 25 times above the highest frequency of a measured
    response (the modes above shift its zeros: a PZT channel's residues do not decay
    with the mode number, and the static correction holds their static part only), at
    least 4 and two more than the highest mode measured."""
    highest, fmax = 1, 0.0
    for data in measurements:
        if isinstance(data, FrequencyData):
            highest = max(highest, max(data.modes))
            fmax = max(fmax, 1.5 * float(data.frequencies.max()))
        else:
            fmax = max(fmax, 25.0 * float(data.frequency.max()))
    n = max(4, highest + 2)
    while n < MAX_MODES:
        arm = FlexibleArm(base, n, correction="none")
        if min(arm.natural_frequencies()[-1], arm.clamped_frequencies()[-1]) > fmax:
            break
        n += 1
    return min(n, MAX_MODES)


def calibrate(params, measurements, free, *, n_modes=None, bounds=None, level=0.95,
              absolute_sigma=False, on_unidentifiable="raise"):
    """Fit free parameters of an arm to measurements (weighted nonlinear least squares).

    Parameters
    ----------
    params : ArmParameters
        The arm from its datasheet values: the start of the fit and the source of every
        parameter not freed.
    measurements : measurement or sequence of them
        :class:`FrequencyData`, :class:`FreeDecayData`, :class:`FrequencyResponseData`
        (any mix; see :func:`read_measurement` for files).
    free : sequence of str or str
        Names from :data:`CALIBRATION_PARAMETERS` (a comma-separated string works too).
    n_modes : int, optional
        Assumed modes of the model (default: enough to put the model's highest mode
        1.5 times above the highest measured natural frequency and 25 times above the
        highest frequency of a measured response, at least 4).
    bounds : dict, optional
        ``name -> (low, high)`` overriding the default bounds (moduli, densities and
        the hub inertia within a factor 5 of their start; a tip mass up to ten beam
        masses; damping ratios 0-0.5; coupling scale 0.05-20; a joint stiffness 0.5 to
        1e5 times the root section's EI / L).
    level : float, optional
        Confidence level of the intervals (default 0.95).
    absolute_sigma : bool, optional
        Take the measurements' standard deviations as exact (default False: scale the
        covariance by the residual variance, as :func:`scipy.optimize.curve_fit` does).
    on_unidentifiable : {'raise', 'warn'}, optional
        What to do when the measurements cannot separate the free parameters
        (relative singular value of the scaled Jacobian below 1e-6, or fewer
        measured values than free parameters).

    Returns
    -------
    CalibrationResult

    Raises
    ------
    UnidentifiableError
        Naming the combination the measurements do not see (with the default
        ``on_unidentifiable='raise'``).
    ValueError
        For an unknown parameter name, a bad bound or a channel the arm has not.

    See Also
    --------
    read_measurement, identify_modes

    Examples
    --------
    A tap test of the clamped beam whose modulus is 5 % below the datasheet's:

    >>> import dataclasses
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> paper = ArmParameters.paper()
    >>> true = paper.replace(beam=dataclasses.replace(paper.beam, youngs_modulus=72.2e9))
    >>> measured = FlexibleArm(true, 6).clamped_frequencies()[:3]
    >>> result = calibrate(paper, FrequencyData(measured, hub="locked"),
    ...                    free=["youngs_modulus"])
    >>> round(result.values["youngs_modulus"] / 1e9, 3)
    72.2
    """
    if not isinstance(params, ArmParameters):
        raise ValueError(f"params must be an ArmParameters, got {type(params).__name__}")
    if isinstance(measurements, (FrequencyData, FreeDecayData, FrequencyResponseData)):
        measurements = [measurements]
    measurements = list(measurements)
    if not measurements:
        raise ValueError("measurements must hold at least one measurement")
    for data in measurements:
        if not isinstance(data, (FrequencyData, FreeDecayData, FrequencyResponseData)):
            raise ValueError(f"measurements must be FrequencyData, FreeDecayData or "
                             f"FrequencyResponseData, got {type(data).__name__}")
    if on_unidentifiable not in ("raise", "warn"):
        raise ValueError(f"on_unidentifiable must be 'raise' or 'warn', got "
                         f"{on_unidentifiable!r}")
    if not 0 < level < 1:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    free = _check_free(params, free)
    estimates = [identify_modes(d) if isinstance(d, FreeDecayData) else None
                 for d in measurements]
    if n_modes is None:
        n_modes = _default_modes(params, [FrequencyData(e.frequencies, hub=d.hub)
                                          if e is not None else d
                                          for d, e in zip(measurements, estimates,
                                                          strict=True)])
    start_arm = FlexibleArm(params, n_modes)
    omega = 2 * np.pi * start_arm.natural_frequencies()

    # free decays -> identified modes, matched to the nearest modes of the start model
    fitted = []
    for data, est in zip(measurements, estimates, strict=True):
        if isinstance(data, FreeDecayData):
            model_f, _ = _modes_of(start_arm, data.hub, False)
            keep, modes = _match_modes(est, model_f, data.source,
                                       automatic=data.n_modes is None)
            if keep.size == 0:
                raise MeasurementError(
                    f"{data.source}: none of the identified modes "
                    f"({', '.join(f'{x:.4g}' for x in est.frequencies)} Hz) lies within a "
                    f"factor {MODEL_MATCH_FACTOR:g} of a mode of the model ("
                    f"{', '.join(f'{x:.4g}' for x in model_f[:3])}, ... Hz): check the arm "
                    "file and the hub (locked or free), or set n_modes (--decay-modes)")
            sigma = np.maximum(est.frequency_std, 1e-6 * est.frequencies)[keep]
            zsig = np.maximum(est.damping_std, 1e-5)[keep]
            fitted.append(FrequencyData(est.frequencies[keep], hub=data.hub, modes=modes,
                                        damping=est.damping[keep], sigma=sigma,
                                        damping_sigma=zsig, source=data.source))
        else:
            fitted.append(data)
    for data in fitted:
        if isinstance(data, FrequencyData) and max(data.modes) > n_modes:
            raise ValueError(f"{data.source}: mode {max(data.modes)} is measured but the model "
                             f"has {n_modes} modes: raise n_modes")

    initial = np.array([_initial_value(params, n, omega) for n in free])
    ref = np.array([_reference_scale(params, n, v, omega) for n, v in zip(free, initial,
                                                                              strict=True)])
    lower, upper = [], []
    bounds = {} if bounds is None else dict(bounds)
    for name in bounds:
        if name not in free:
            raise ValueError(f"bounds names {name!r}, which is not free ({', '.join(free)})")
    for name, value in zip(free, initial, strict=True):
        lo, hi = bounds.get(name, _default_bounds(params, name, value, omega))
        lo, hi = float(lo), float(hi)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"bounds[{name!r}] = ({lo!r}, {hi!r}): need finite low < high")
        lower.append(lo)
        upper.append(hi)
    lower, upper = np.array(lower) / ref, np.array(upper) / ref
    x0 = np.clip(initial / ref, lower, upper)
    x0 = np.where(x0 == upper, upper - 1e-9 * (upper - lower), x0)
    x0 = np.where(x0 == lower, lower + 1e-9 * (upper - lower), x0)
    need_damping = {id(d): d.damping is not None for d in fitted
                    if isinstance(d, FrequencyData)}

    def residuals(x):
        try:
            p = _apply(params, free, x * ref, omega)
            arm = FlexibleArm(p, n_modes)
        except ValueError:
            return None
        out = []
        for data in fitted:
            if isinstance(data, FrequencyResponseData):
                h = model_response(arm, data)
                ratio = np.log(h / data.response)
                ratio.imag = np.angle(np.exp(1j * ratio.imag))
                out += [ratio.real / data.sigma, ratio.imag / data.sigma]
                continue
            f, z = _modes_of(arm, data.hub, need_damping[id(data)])
            idx = np.array(data.modes) - 1
            out.append((f[idx] - data.frequencies) / data.sigma)
            if data.damping is not None:
                ok = np.isfinite(data.damping)
                out.append(((z[idx] - np.nan_to_num(data.damping)) / data.damping_sigma)[ok])
        return np.concatenate(out)

    r0 = residuals(x0)
    if r0 is None:
        raise ValueError("the starting arm is invalid for the calibration")
    size = r0.size

    def safe(x):
        r = residuals(x)
        return np.full(size, 1e6) if r is None else r

    import scipy.optimize  # not at the top: 0.2 s to import

    def solve(fun, start):
        return scipy.optimize.least_squares(fun, start, bounds=(lower, upper), x_scale=1.0,
                                            method="trf", xtol=1e-12, ftol=1e-12,
                                            gtol=1e-12, diff_step=1e-6,
                                            max_nfev=200 * len(free))

    starts = [x0]
    peaks = [_resonance_peaks(d, start_arm) for d in fitted
             if isinstance(d, FrequencyResponseData)]
    peaks = [d for d in peaks if d is not None]
    if peaks:
        # A frequency response of light damping has a cost with many local minima (the
        # phase turns by pi across each resonance): first move the model's frequencies
        # onto the measured resonance peaks (a weak pull to the start keeps that fit
        # well posed), and start the full fit from there as well.
        def pre(x):
            try:
                arm = FlexibleArm(_apply(params, free, x * ref, omega), n_modes)
            except ValueError:
                return np.full(sum(d.frequencies.size for d in peaks) + x.size, 1e6)
            out = []
            for d in peaks:
                f, _ = _modes_of(arm, d.hub, False)
                out.append((f[np.array(d.modes) - 1] - d.frequencies) / d.sigma)
            return np.concatenate([*out, 1e-2 * (x - x0)])

        starts.append(solve(pre, x0).x)
    sol = min((solve(safe, start) for start in starts), key=lambda s: s.cost)
    x = sol.x
    r = sol.fun
    jac = sol.jac
    m, p = r.size, len(free)
    norms = np.linalg.norm(jac, axis=0)
    problems = []
    if m < p:
        problems.append(f"{m} measured values cannot determine {p} parameters")
    scaled = jac / np.where(norms > 0, norms, 1.0)
    _, sv, vt = np.linalg.svd(scaled, full_matrices=False)
    rel = sv / sv[0] if sv[0] > 0 else np.zeros_like(sv)
    names = list(free)
    for j in np.flatnonzero(norms <= 1e-12 * max(norms.max(), 1e-300)):
        problems.append(f"{names[j]} (the measurements do not depend on it)")
    weak = []
    for k in range(len(rel)):
        if rel[k] < 1e-2:
            text = _combination_text(vt[k], names, rel[k] < 1e-6)
            weak.append(text)
            if rel[k] < 1e-6 and not any(text.split(" ")[0] in q for q in problems):
                problems.append(text)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    if problems:
        message = ("calibrate: the measurements cannot identify every free parameter: "
                   + "; ".join(problems)
                   + ": fix one of these parameters (leave it out of free) or add a "
                   "measurement that depends on it")
        if on_unidentifiable == "raise":
            raise UnidentifiableError(message, combinations=problems)
        warnings.warn(message, CalibrationWarning, stacklevel=2)
    dof = m - p
    chi2 = float(r @ r)
    s2 = 1.0 if absolute_sigma or dof <= 0 else chi2 / dof
    jtj = jac.T @ jac
    cov_x = s2 * np.linalg.pinv(jtj, rcond=1e-12)
    std_x = np.sqrt(np.abs(np.diag(cov_x)))
    if problems:
        for j in range(p):
            if any(names[j] in q for q in problems):
                std_x[j] = math.inf
    import scipy.stats  # not at the top: 0.4 s to import

    quantile = float(scipy.stats.t.ppf(0.5 + level / 2, dof)) if dof > 0 and not \
        absolute_sigma else float(scipy.stats.norm.ppf(0.5 + level / 2))
    values = {n: float(v) for n, v in zip(names, x * ref, strict=True)}
    std = {n: float(s) for n, s in zip(names, std_x * ref, strict=True)}
    intervals = {n: (values[n] - quantile * std[n], values[n] + quantile * std[n])
                 for n in names}
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.sqrt(np.abs(np.diag(cov_x)))
        corr = cov_x / np.outer(d, d)
    on_bound = [n for n, v, lo, hi in zip(names, x, lower, upper, strict=True)
                if min(v - lo, hi - v) <= 1e-6 * (hi - lo)]
    if on_bound:
        warnings.warn(f"calibrate: {', '.join(on_bound)} ended on its bound: widen the "
                      "bound or check the measurement and the other parameters",
                      CalibrationWarning, stacklevel=2)
    if not sol.success:
        warnings.warn(f"calibrate: the fit stopped before converging ({sol.message})",
                      CalibrationWarning, stacklevel=2)
    return CalibrationResult(
        params=_apply(params, free, x * ref, omega), initial=params, free=tuple(names),
        values=values, initial_values={n: float(v) for n, v in zip(names, initial,
                                                                     strict=True)},
        std=std, intervals=intervals, level=float(level), correlation=corr,
        condition_number=cond, singular_values=rel, weak_combinations=weak,
        rms_before=float(np.sqrt(np.mean(r0**2))), rms_after=float(np.sqrt(np.mean(r**2))),
        measurements=tuple(fitted), raw_measurements=tuple(measurements),
        estimates=tuple(estimates), n_modes=int(n_modes),
        nfev=int(sol.nfev))
