"""Analysis tools: modal tables, frequency responses, pole-zero and mode-shape data.

Computation only (no plotting; see :mod:`smartbeam.model.plotting` for the figures).
Every result is a python-control object (``FrequencyResponseData``,
``PoleZeroData``) or a small frozen dataclass of numpy arrays.

Channels are named ``'<input>-><output>'`` after the signals of
:meth:`FlexibleArm.linear_system`: inputs ``tau`` [N m] and ``v_pa`` [V],
outputs ``theta`` [rad], ``v_ps`` [V] and ``tip`` [m] (tip deflection in the hub
frame). The standard ones are :data:`CHANNELS`.

The rigid-body pole pair at s = 0 makes every response from ``tau`` to
``theta`` infinite at omega = 0, so frequency grids here are strictly positive
and nothing is ever evaluated at a pole: no warning reaches the user.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _validate
from .._lazy import control
from ..exceptions import InputTypeError
from .arm import FlexibleArm
from .timescale import SEPARATION_THRESHOLDS, TwoTimeScaleModel, split

__all__ = [
    "CHANNELS",
    "ModalTable",
    "ModeShapeData",
    "analysis_summary",
    "channel_system",
    "default_bandwidth",
    "frequency_grid",
    "frequency_responses",
    "modal_table",
    "mode_shape_data",
    "pole_zero_data",
]

#: The standard channels of the analysis: collocated hub torque -> hub angle,
#: non-collocated hub torque -> tip deflection, collocated actuator -> sensor.
CHANNELS = ("tau->theta", "tau->tip", "v_pa->v_ps")

#: Legend names of the systems in :func:`frequency_responses`.
SYSTEM_NAMES = {
    "full": "full model",
    "slow": "slow subsystem",
    "quasi-steady": "slow (quasi-steady)",
    "fast": "fast subsystem",
}

_HZ = 1.0 / (2.0 * math.pi)


# --------------------------------------------------------------------- helpers
def as_model(model) -> TwoTimeScaleModel:
    """A TwoTimeScaleModel from a TwoTimeScaleModel or a FlexibleArm."""
    if isinstance(model, TwoTimeScaleModel):
        return model
    if isinstance(model, FlexibleArm):
        return split(model)
    raise InputTypeError(
        "model must be a TwoTimeScaleModel (from smartbeam.split) or a FlexibleArm, "
        f"got {type(model).__name__}"
    )


def as_arm(model) -> FlexibleArm:
    """The FlexibleArm of a FlexibleArm or a TwoTimeScaleModel."""
    if isinstance(model, FlexibleArm):
        return model
    if isinstance(model, TwoTimeScaleModel):
        return model.arm
    raise InputTypeError(
        "model must be a FlexibleArm or a TwoTimeScaleModel (from smartbeam.split), "
        f"got {type(model).__name__}"
    )


def available_channels(full):
    return [f"{i}->{o}" for i in full.input_labels for o in full.output_labels]


def _parse_channel(full, channel):
    """(input, output) of a channel name of the full model; ValueError if unknown."""
    allowed = available_channels(full)
    if not isinstance(channel, str) or channel.replace(" ", "") not in allowed:
        raise ValueError(f"channel must be one of {allowed}, got {channel!r}")
    inp, out = channel.replace(" ", "").split("->")
    return inp, out


def _siso(sys, inp, out, name):
    """SISO sub-system of a state-space model, keeping the state names."""
    j = sys.input_labels.index(inp)
    i = sys.output_labels.index(out)
    return control.ss(sys.A, sys.B[:, [j]], sys.C[[i], :], sys.D[[i]][:, [j]],
                      inputs=[inp], outputs=[out], states=sys.state_labels, name=name)


def _check_bandwidth(bandwidth):
    return _validate.real("bandwidth", bandwidth, low=0, low_open=True, unit="[rad/s]")


def channel_system(model, channel, *, name=None):
    """The SISO state-space model of one channel of the full arm.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
        The model (only its full arm is used).
    channel : str
        ``'<input>-><output>'``, e.g. ``'tau->theta'`` (see :data:`CHANNELS`).
    name : str, optional
        System name (default ``'full model <channel>'``).

    Returns
    -------
    control.StateSpace
        All 2(n+1) states of the full model (not reduced: the rigid-body pair
        stays, cancelled by zeros at 0 in channels that do not see it).

    Raises
    ------
    ValueError
        If ``channel`` is not an input/output pair of the full model.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> arm = FlexibleArm(ArmParameters.paper(), n_modes=3)
    >>> g = channel_system(arm, 'tau->theta')
    >>> g.input_labels, g.output_labels, g.nstates
    (['tau'], ['theta'], 8)
    """
    full = as_arm(model).linear_system()
    inp, out = _parse_channel(full, channel)
    return _siso(full, inp, out, name or f"{SYSTEM_NAMES['full']} {inp}->{out}")


def default_bandwidth(model) -> float:
    """A nominal slow bandwidth: half the largest one the split 'holds' for [rad/s].

    ``0.5 * SEPARATION_THRESHOLDS['ratio'][0] * slowest fast frequency``, i.e.
    0.1 times the first free-hub frequency with the default thresholds. Used
    when no design bandwidth is given.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The split model (:func:`split`).

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> round(default_bandwidth(model) / model.slowest_fast_frequency, 3)
    0.1
    """
    model = as_model(model)
    return 0.5 * SEPARATION_THRESHOLDS["ratio"][0] * model.slowest_fast_frequency


# ----------------------------------------------------------------- modal table
@dataclass(frozen=True, eq=False)
class ModalTable:
    """Eigenvalues, natural frequencies and damping of one or more systems.

    One row per real eigenvalue and one per complex-conjugate pair (shown by
    its member with positive imaginary part). Rows are sorted by natural
    frequency within each system, systems keep the order given.

    Conventions: ``wn = |s|`` (for discrete-time systems ``s = log(z) / dt``)
    and ``zeta = -Re(s) / |s|``. An eigenvalue at the origin (the rigid body,
    ``|s|`` below ``zero_tol``) is stored as exactly 0 with ``wn = 0`` and
    ``zeta = NaN``: its damping is undefined.

    Attributes
    ----------
    system : tuple of str
        System name of each row.
    eigenvalue : ndarray of complex
        Continuous-time eigenvalue s [1/s] (``Im s >= 0``).
    wn : ndarray
        Natural frequency [rad/s].
    frequency : ndarray
        Natural frequency [Hz] (``wn / 2 pi``).
    zeta : ndarray
        Damping ratio (NaN at the origin).
    pair : ndarray of bool
        True if the row stands for a complex-conjugate pair.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> table = modal_table([model.slow, model.fast])
    >>> table.names
    ('slow', 'fast')
    >>> table.select('fast').frequency.round(3)
    array([ 6.662, 24.741, 62.442])
    >>> table.select('slow').wn
    array([0., 0.])
    """

    system: tuple
    eigenvalue: np.ndarray
    wn: np.ndarray
    frequency: np.ndarray
    zeta: np.ndarray
    pair: np.ndarray

    def __post_init__(self):
        for name in ("eigenvalue", "wn", "frequency", "zeta", "pair"):
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "system", tuple(self.system))

    def __len__(self):
        return len(self.system)

    @property
    def names(self) -> tuple:
        """System names, in the order given."""
        return tuple(dict.fromkeys(self.system))

    def select(self, name) -> ModalTable:
        """The rows of one system.

        Raises
        ------
        ValueError
            If ``name`` is not one of :attr:`names`.
        """
        if name not in self.names:
            raise ValueError(f"name must be one of {list(self.names)}, got {name!r}")
        keep = np.array([s == name for s in self.system], dtype=bool)
        return ModalTable(
            system=tuple(s for s in self.system if s == name),
            eigenvalue=self.eigenvalue[keep], wn=self.wn[keep],
            frequency=self.frequency[keep], zeta=self.zeta[keep], pair=self.pair[keep],
        )

    def to_dict(self) -> dict:
        """Column-wise plain data (JSON serialisable; NaN damping becomes None)."""
        return {
            "system": list(self.system),
            "real": [float(v) for v in self.eigenvalue.real],
            "imag": [float(v) for v in self.eigenvalue.imag],
            "wn": [float(v) for v in self.wn],
            "frequency_hz": [float(v) for v in self.frequency],
            "zeta": [None if math.isnan(v) else float(v) for v in self.zeta],
            "pair": [bool(v) for v in self.pair],
        }

    def to_pandas(self):
        """The table as a :class:`pandas.DataFrame` (needs pandas)."""
        try:
            import pandas as pd
        except ImportError as err:  # pragma: no cover - pandas is installed in CI
            raise ImportError(
                "ModalTable.to_pandas needs pandas: pip install 'smartbeam[pandas]'"
            ) from err
        return pd.DataFrame({
            "system": list(self.system), "eigenvalue": self.eigenvalue,
            "wn": self.wn, "frequency_hz": self.frequency, "zeta": self.zeta,
            "pair": self.pair,
        })

    def __str__(self):
        width = max([6, *(len(s) for s in self.system)])
        head = (f"  {'system':<{width}s}  {'eigenvalue [1/s]':>28s}  {'wn [rad/s]':>11s}"
                f"  {'f [Hz]':>9s}  {'zeta':>8s}")
        lines = ["Eigenvalues (conjugate pairs shown once)", head,
                 "  " + "-" * (len(head) - 2)]
        previous = None
        for name, s, wn, f, z, pair in zip(self.system, self.eigenvalue, self.wn,
                                           self.frequency, self.zeta, self.pair, strict=True):
            if previous is not None and name != previous:
                lines.append("")
            previous = name
            re = 0.0 if abs(s.real) <= 1e-12 * abs(s) else s.real
            if pair:
                eig = f"{re:.5g} ± {s.imag:.6g}j"
            else:
                eig = f"{re:.6g}"
            z = 0.0 if abs(z) <= 1e-12 else z
            zeta = "  (rigid)" if math.isnan(z) else f"{z:8.5f}"
            lines.append(f"  {name:<{width}s}  {eig:>28s}  {wn:11.4f}  {f:9.4f}  {zeta:>8s}")
        return "\n".join(lines)

    def __repr__(self):
        return f"ModalTable(systems={list(self.names)}, rows={len(self)})"


def _system_rows(sys, zero_tol):
    poles = np.asarray(sys.poles(), dtype=complex)
    if sys.isdtime(strict=True):
        dt = 1.0 if sys.dt is True else float(sys.dt)
        with np.errstate(divide="ignore"):
            poles = np.log(poles) / dt
        # a pole at z = 0 (pure delay) has no continuous equivalent
        poles = poles[np.isfinite(poles)]
    if poles.size == 0:
        return []
    scale = max(1.0, float(np.max(np.abs(poles))))
    tiny = zero_tol * scale
    rows = []
    for s in poles:
        mag = abs(s)
        if mag <= tiny:
            rows.append((0j, 0.0, math.nan, False))
        elif abs(s.imag) <= 1e-12 * mag + tiny:
            rows.append((complex(s.real, 0.0), mag, -s.real / mag, False))
        elif s.imag > 0:
            rows.append((s, mag, -s.real / mag, True))
    rows.sort(key=lambda r: (r[1], r[0].imag, r[0].real))
    return rows


def modal_table(systems, names=None, *, zero_tol=1e-9) -> ModalTable:
    """Eigenvalues, natural frequencies and damping ratios of LTI systems, in one table.

    Computed from ``sys.poles()`` with numpy (nothing is printed).

    Parameters
    ----------
    systems : LTI, sequence of LTI, or mapping of name -> LTI
        python-control systems (StateSpace or TransferFunction), e.g.
        ``arm.linear_system()``, ``model.slow``, ``model.fast`` or closed loops.
    names : sequence of str, optional
        One name per system (default: the mapping keys, else each system's
        ``name``).
    zero_tol : float, optional
        Eigenvalues with ``|s| <= zero_tol * max(1, max |s|)`` count as the
        rigid-body eigenvalue 0 (``wn = 0``, ``zeta = NaN``).

    Returns
    -------
    ModalTable

    Raises
    ------
    ValueError
        If a system is not a python-control LTI system or ``names`` has the
        wrong length.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> table = modal_table({'full': model.arm.linear_system(), 'slow': model.slow})
    >>> len(table.select('full'))                   # rigid pair + 3 flexible pairs
    5
    >>> round(float(table.select('full').zeta[-1]), 6)
    0.005
    """
    if isinstance(systems, Mapping):
        keys = list(systems.keys())
        systems = list(systems.values())
        if names is None:
            names = [str(k) for k in keys]
    elif isinstance(systems, control.LTI) or not isinstance(systems, Sequence):
        systems = [systems]
    else:
        systems = list(systems)
    for k, sys in enumerate(systems):
        if not isinstance(sys, (control.StateSpace, control.TransferFunction)):
            raise InputTypeError(
                f"systems[{k}] must be a python-control StateSpace or TransferFunction, "
                f"got {type(sys).__name__}"
            )
    if names is None:
        names = [getattr(sys, "name", None) or f"sys[{k}]" for k, sys in enumerate(systems)]
    elif isinstance(names, str) or len(names) != len(systems):
        raise ValueError(
            f"names must be a sequence of {len(systems)} strings (one per system), got {names!r}"
        )
    zero_tol = _validate.real("zero_tol", zero_tol, low=0, high=1, high_open=True)
    cols = {"system": [], "eigenvalue": [], "wn": [], "zeta": [], "pair": []}
    for name, sys in zip(names, systems, strict=True):
        for s, wn, zeta, pair in _system_rows(sys, zero_tol):
            cols["system"].append(str(name))
            cols["eigenvalue"].append(s)
            cols["wn"].append(wn)
            cols["zeta"].append(zeta)
            cols["pair"].append(pair)
    wn = np.array(cols["wn"], dtype=float)
    return ModalTable(
        system=tuple(cols["system"]), eigenvalue=np.array(cols["eigenvalue"], dtype=complex),
        wn=wn, frequency=wn * _HZ, zeta=np.array(cols["zeta"], dtype=float),
        pair=np.array(cols["pair"], dtype=bool),
    )


# ---------------------------------------------------------- frequency response
def _resonances(model, channels):
    """Poles of the full model and zeros of the channels: (wn, zeta) of lightly damped ones."""
    full = model.arm.linear_system()
    roots = [np.asarray(full.poles(), dtype=complex)]
    for channel in channels:
        inp, out = _parse_channel(full, channel)
        roots.append(np.asarray(_siso(full, inp, out, "g").zeros(), dtype=complex))
    roots = np.concatenate(roots)
    roots = roots[np.isfinite(roots) & (roots.imag > 0)]
    return np.abs(roots), -roots.real / np.abs(roots)


def frequency_grid(model, *, bandwidth=None, num=2000, channels=None):
    """Strictly positive frequency grid that resolves every resonance [rad/s].

    A log grid of ``num`` points from ``0.1 * bandwidth`` (default
    ``0.1 * SEPARATION_THRESHOLDS['ratio'][0] * slowest fast frequency``, a
    decade below the largest slow band for which the split holds) to 3 times
    the highest free-hub frequency, plus 25 points across ``+-6 zeta wn``
    around every lightly damped pole and zero (``zeta < 0.2``). Points within
    1e-9 (relative) of an undamped pole are dropped, so that no evaluation is
    singular.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
    bandwidth : float, optional
        Slow closed-loop bandwidth [rad/s]; sets the lower end.
    num : int, optional
        Points of the base log grid (default 2000).
    channels : sequence of str, optional
        Channels whose zeros are refined (default: the available ones of
        :data:`CHANNELS`).

    Returns
    -------
    ndarray
        Sorted, unique, > 0.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> w = frequency_grid(model)
    >>> bool(w[0] > 0), w.size > 2000
    (True, True)
    """
    model = as_model(model)
    num = _validate.integer("num", num, low=2)
    channels = default_channels(model) if channels is None else list(channels)
    if bandwidth is None:
        w_lo = 0.1 * SEPARATION_THRESHOLDS["ratio"][0] * model.slowest_fast_frequency
    else:
        w_lo = 0.1 * _check_bandwidth(bandwidth)
    w_hi = 3.0 * float(np.max(model.fast_frequencies))
    if w_lo >= w_hi:
        raise ValueError(
            f"bandwidth must be below 30 x the highest fast frequency ({w_hi / 3:.4g} rad/s) "
            f"for a useful grid, got {bandwidth!r}"
        )
    parts = [np.geomspace(w_lo, w_hi, int(num))]
    wn, zeta = _resonances(model, channels)
    offsets = np.linspace(-6.0, 6.0, 25)
    for w, z in zip(wn, zeta, strict=True):
        if z < 0.2:
            parts.append(w * (1.0 + max(z, 1e-4) * offsets))
    grid = np.unique(np.concatenate(parts))
    grid = grid[(grid > 0) & (grid >= w_lo) & (grid <= w_hi)]
    for w in wn[zeta <= 1e-12]:
        grid = grid[np.abs(grid - w) > 1e-9 * w]
    return grid


def default_channels(model):
    full = model.arm.linear_system()
    allowed = available_channels(full)
    return [c for c in CHANNELS if c in allowed]


def _check_omega(omega):
    try:
        omega = np.asarray(omega, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"omega must be a 1-D array of finite frequencies > 0 [rad/s], got "
                             f"{type(omega).__name__} {omega!r}") from None
    if omega.ndim != 1 or omega.size < 1 or not np.all(np.isfinite(omega)) \
            or np.any(omega <= 0):
        raise ValueError(
            "omega must be a 1-D array of finite frequencies > 0 [rad/s] (the rigid-body "
            "pole at s = 0 makes the response infinite at omega = 0)"
        )
    return np.unique(omega)


def frequency_responses(model, omega=None, channels=None, *, bandwidth=None):
    """Frequency responses of the full model with the slow and fast models overlaid.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
        The split model (a FlexibleArm is split first).
    omega : array_like, optional
        Frequencies [rad/s], all > 0. Default :func:`frequency_grid`.
    channels : str or sequence of str, optional
        Channels ``'<input>-><output>'``; default the standard :data:`CHANNELS`
        the arm has (``'v_pa->v_ps'`` needs both patches).
    bandwidth : float, optional
        Slow bandwidth [rad/s] for the default grid's lower end.

    Returns
    -------
    dict
        ``channel -> {'full': FRD, 'slow': FRD, 'fast': FRD}`` of
        ``control.FrequencyResponseData`` from ``control.frequency_response``,
        with only the approximations that exist for the channel:

        * ``'full'``: the channel of ``model.arm.linear_system()``;
        * ``'slow'``: from ``tau`` only. To ``theta`` the rigid body
          ``model.slow``; to ``tip`` / ``v_ps`` the quasi-steady static gain
          (``model.quasi_steady(1.0)``);
        * ``'fast'``: to ``tip`` / ``v_ps`` only, from ``model.fast_model``
          (input ``tau`` maps to the fast torque ``tau_f``). For the linear
          arm the fast model is exact in q, so this curve lies on the full one
          (to about 1e-11): the overlay shows that only theta carries an
          approximation; the slow curve shows what the split neglects in the
          controller's band.

        The FRDs' system names (``'full model'``, ``'slow subsystem'``,
        ``'slow (quasi-steady)'``, ``'fast subsystem'``) are the legend
        labels of ``control.bode_plot``.

    Raises
    ------
    ValueError
        On an unknown channel (the message lists the allowed ones) or an
        omega that is not > 0.

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> resp = frequency_responses(model, omega=np.logspace(0, 3, 200))
    >>> sorted(resp), sorted(resp['tau->tip'])
    (['tau->theta', 'tau->tip', 'v_pa->v_ps'], ['fast', 'full', 'slow'])
    >>> resp['tau->theta']['slow'].sysname
    'slow subsystem'
    """
    model = as_model(model)
    arm = model.arm
    full = arm.linear_system()
    if channels is None:
        channels = default_channels(model)
    elif isinstance(channels, str):
        channels = [channels]
    parsed = {c.replace(" ", ""): _parse_channel(full, c) for c in channels}
    if omega is None:
        omega = frequency_grid(model, bandwidth=bandwidth, channels=list(parsed))
    else:
        omega = _check_omega(omega)

    quasi = model.quasi_steady(1.0)
    out = {}
    for channel, (inp, outp) in parsed.items():
        systems = {"full": _siso(full, inp, outp, SYSTEM_NAMES["full"])}
        if inp == "tau":
            if outp == "theta":
                systems["slow"] = _siso(model.slow, "tau", "theta", SYSTEM_NAMES["slow"])
            elif outp in ("tip", "v_ps"):
                gain = float(quasi[outp])
                systems["slow"] = control.ss([], [], [], [[gain]], inputs=["tau"],
                                             outputs=[outp], name=SYSTEM_NAMES["quasi-steady"])
        if outp in ("tip", "v_ps"):
            fast = model.fast_model(outputs=[outp])
            systems["fast"] = _siso(fast, "tau_f" if inp == "tau" else inp, outp,
                                    SYSTEM_NAMES["fast"])
        out[channel] = {key: control.frequency_response(sys, omega)
                        for key, sys in systems.items()}
    return out


# ---------------------------------------------------------- pole-zero / shapes
def pole_zero_data(model, channel):
    """Poles and zeros of one SISO channel of the full model.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
    channel : str
        ``'<input>-><output>'``, e.g. ``'tau->theta'`` or ``'v_pa->v_ps'``.

    Returns
    -------
    control.PoleZeroData
        From ``control.pole_zero_map`` of :func:`channel_system`. For the
        collocated channels the (lightly damped) poles and zeros interlace
        along the imaginary axis; the zeros of ``tau->theta`` are the hub-locked
        frequencies. In channels that do not see the rigid body (from
        ``v_pa``, or to ``tip``) its double pole at 0 is cancelled by a double
        zero at 0.

    Examples
    --------
    >>> import numpy as np
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> arm = FlexibleArm(ArmParameters.paper(), n_modes=3)
    >>> pz = pole_zero_data(arm, 'tau->theta')
    >>> z = pz.zeros[pz.zeros.imag > 0]
    >>> np.allclose(np.sort(np.abs(z)) / (2 * np.pi), arm.clamped_frequencies())
    True
    """
    return control.pole_zero_map(channel_system(model, channel))


@dataclass(frozen=True, eq=False)
class ModeShapeData:
    """Mode shapes sampled along the beam, for plotting.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Positions along the beam [m].
    shapes : ndarray, shape (nx, n)
        Transverse displacement of each mode, scaled to unit tip displacement
        (absolute displacement ``x theta + w`` for the free hub).
    frequencies : ndarray, shape (n,)
        Natural frequencies [Hz].
    hub : {'free', 'locked'}
    """

    x: np.ndarray
    shapes: np.ndarray
    frequencies: np.ndarray
    hub: str


def mode_shape_data(arm, x=None, n=3, hub="free") -> ModeShapeData:
    """The first ``n`` mode shapes of the arm with the hub free or locked.

    Parameters
    ----------
    arm : FlexibleArm or TwoTimeScaleModel
    x : array_like, optional
        Positions in [0, L] [m] (default 201 points).
    n : int, optional
        Number of modes, 1 to ``arm.n_modes`` (default 3, or all if fewer).
    hub : {'free', 'locked'}
        Free-hub vibration modes or hub-locked (clamped) modes.

    Returns
    -------
    ModeShapeData

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm
    >>> arm = FlexibleArm(ArmParameters.paper(), n_modes=3)
    >>> data = mode_shape_data(arm, n=2, hub='locked')
    >>> data.shapes.shape, data.shapes[-1].round(6)
    ((201, 2), array([1., 1.]))
    """
    arm = as_arm(arm)
    if hub not in ("free", "locked"):
        raise ValueError(f"hub must be one of ['free', 'locked'], got {hub!r}")
    n = _validate.integer("n", n, low=1, high=arm.n_modes)
    length = arm.params.beam.length
    if x is None:
        x = np.linspace(0.0, length, 201)
    x = np.atleast_1d(np.asarray(x, dtype=float))
    if x.ndim != 1 or not np.all(np.isfinite(x)) or np.any(x < 0) \
            or np.any(x > length * (1 + 1e-12)):
        raise ValueError(f"x must be a 1-D array of positions in [0, {length:g}] m")
    shapes = arm.mode_shapes(x, hub=hub)[:, :n]
    freqs = arm.natural_frequencies() if hub == "free" else arm.clamped_frequencies()
    return ModeShapeData(x=x, shapes=shapes, frequencies=np.asarray(freqs[:n]), hub=hub)


# --------------------------------------------------------------------- summary
def analysis_summary(model, bandwidth=None) -> str:
    """Separation report and eigenvalue table of the full, slow and fast models.

    This is what ``smartbeam analyze`` prints.

    Parameters
    ----------
    model : TwoTimeScaleModel or FlexibleArm
    bandwidth : float, optional
        Slow closed-loop bandwidth [rad/s] for the separation check (default
        :func:`default_bandwidth`).

    Returns
    -------
    str

    Raises
    ------
    SplitError
        If the bandwidth is at or above the slowest fast frequency.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> model = split(FlexibleArm(ArmParameters.paper(), n_modes=3))
    >>> text = analysis_summary(model, bandwidth=4.0)
    >>> 'verdict' in text and 'fast' in text
    True
    """
    model = as_model(model)
    arm = model.arm
    if bandwidth is None:
        bandwidth = default_bandwidth(model)
        note = " (default: 0.1 x slowest fast frequency)"
    else:
        bandwidth = _check_bandwidth(bandwidth)
        note = ""
    report = model.separation_report(bandwidth)
    table = modal_table({"full": arm.linear_system(), "slow": model.slow, "fast": model.fast})
    free, clamped = arm.natural_frequencies(), arm.clamped_frequencies()
    lines = [
        f"smartbeam analysis: {arm.n_modes} assumed modes ({arm.normalization} "
        f"normalisation), M_theta_theta = {arm.rigid_inertia:.6g} kg m^2",
        f"slow bandwidth {bandwidth:.4g} rad/s{note}",
        "",
        str(report),
        "",
        str(table),
        "",
        "free-hub frequencies [Hz]   " + ", ".join(f"{f:.4f}" for f in free),
        "hub-locked frequencies [Hz] " + ", ".join(f"{f:.4f}" for f in clamped),
    ]
    return "\n".join(lines)
