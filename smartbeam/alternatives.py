"""Alternative fast-loop (PZT) controllers, compared on the paper's maneuver and plant.

The slow loop stays the paper's sliding-mode law with its sliding-mode
observer; only the vibration controller on the PZT changes:

``none``
    No PZT control (``v_pa = 0``).
``pd``
    The paper's PD on the fast state ``[z_f, eps dz_f/dt]`` estimated by the
    fast sliding-mode observer (:class:`~smartbeam.simulate.CompositeLoop`
    with the LMI gains of :func:`smartbeam.paper.default_design`).
``lqr``
    The same observer-based structure with an LQR gain on the fast model
    (:func:`control.lqr`; state weight: the mechanical energy of the fast
    modes; the input weight is set so that the first mode decays as fast as
    with the PD design -- equal performance, compare the rest).
``ppf``
    Positive position feedback on the sensor voltage: a second-order filter
    tuned to the first flexible mode, ``xi'' + 2 zeta_f w_f xi' + w_f^2 xi =
    w_f^2 v_ps``, ``v_pa = s g xi`` (``s`` the sign of the static gain
    v_pa -> v_ps, so the loop is positive feedback).
``srf``
    Strain-rate feedback: ``v_pa = -s g d(v_ps)/dt`` through a second-order
    roll-off at ``w_c`` (default ten times the first mode).

PPF and SRF are output-feedback dynamic compensators: :class:`CompensatorLoop`
runs them (discretised exactly at the loop rate, zero-order hold on the
measured ``v_ps``) around the same plant discretisation and slow loop as
:class:`~smartbeam.simulate.CompositeLoop`. Their gains (and the PPF filter's
frequency and damping) are tuned on the design model's fast subsystem for the
largest damping of the poles near the first mode.

:func:`compare_controllers` runs all five on the nominal plant and on plants
with a perturbed beam modulus (the controllers stay tuned to the nominal
model) and tabulates residual settling, RMS tip after ``t_f``, peak voltage and
the linearised closed loop's stability and first-mode damping.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg
from matplotlib.figure import Figure

from .controllers import CompositeController, FastFeedback, SlidingModeController
from .exceptions import SimulationDivergedError
from .model import FlexibleArm
from .observers import SlidingModeObserver
from .paper import default_design, paper_loop, response_metrics
from .parameters import ArmParameters
from .simulate import CompositeLoop, _run_setup, _zoh
from .split import split
from .trajectory import QuinticTrajectory

__all__ = [
    "CONTROLLERS",
    "ComparisonResult",
    "CompensatorLoop",
    "compare_controllers",
    "comparison_table",
    "controller_loops",
    "first_mode_summary",
    "lqr_fast_feedback",
    "plot_comparison",
    "plot_sensitivity",
    "ppf_compensator",
    "srf_compensator",
    "tune_alternatives",
    "tune_ppf",
    "tune_srf",
    "write_comparison",
]

#: Names of the compared fast-loop controllers, in table order.
CONTROLLERS = ("none", "pd", "lqr", "ppf", "srf")


# ----------------------------------------------------------------------- compensators
def _fast_channel(model):
    """(A, b, c) of the design model's fast subsystem, v_pa -> v_ps."""
    fast = model.fast
    if "v_pa" not in fast.input_labels or "v_ps" not in fast.output_labels:
        raise ValueError("the PZT controllers need an actuator and a sensor patch")
    b = fast.B[:, fast.input_labels.index("v_pa")]
    c = fast.C[fast.output_labels.index("v_ps")]
    return fast.A, b, c


def _static_sign(model):
    a, b, c = _fast_channel(model)
    g0 = float(c @ np.linalg.solve(-a, b))
    return 1.0 if g0 > 0 else -1.0, abs(g0)


def ppf_compensator(omega_f, zeta_f, gain, *, sign=1.0, name="ppf"):
    """Positive position feedback filter v_ps -> v_pa (continuous time).

    ``xi'' + 2 zeta_f omega_f xi' + omega_f^2 xi = omega_f^2 v_ps``,
    ``v_pa = sign * gain * xi``.

    Parameters
    ----------
    omega_f : float
        Filter frequency [rad/s], > 0 (near the mode to damp).
    zeta_f : float
        Filter damping ratio, > 0.
    gain : float
        g >= 0 [V/V].
    sign : {1, -1}, optional
        Sign of the static gain v_pa -> v_ps (the feedback is positive in the loop).

    Returns
    -------
    control.StateSpace
        Input ``v_ps``, output ``v_pa``, states ``xi``, ``xi_dot``.

    Examples
    --------
    >>> ppf = ppf_compensator(40.0, 0.3, 2.0)
    >>> float(control.dcgain(ppf))
    2.0
    """
    for name_, value, low in (("omega_f", omega_f, 0.0), ("zeta_f", zeta_f, 0.0)):
        if not (math.isfinite(value) and value > low):
            raise ValueError(f"{name_} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(gain) and gain >= 0):
        raise ValueError(f"gain must be a finite number >= 0, got {gain!r}")
    if sign not in (1, -1, 1.0, -1.0):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    w = float(omega_f)
    return control.ss([[0.0, 1.0], [-w * w, -2.0 * zeta_f * w]], [[0.0], [w * w]],
                      [[sign * gain, 0.0]], [[0.0]], inputs=["v_ps"], outputs=["v_pa"],
                      states=["xi", "xi_dot"], name=name)


def srf_compensator(gain, omega_c, *, order=1, zeta_c=0.7, sign=1.0, name="srf"):
    """Strain-rate feedback with a roll-off, v_ps -> v_pa (continuous time).

    ``v_pa = -sign * gain * s F(s) v_ps``: the derivative of the sensor voltage
    below ``omega_c``, rolled off above by ``F(s) = omega_c / (s + omega_c)``
    (``order=1``) or ``omega_c^2 / (s^2 + 2 zeta_c omega_c s + omega_c^2)``
    (``order=2``, strictly proper).

    Parameters
    ----------
    gain : float
        g >= 0 [V s/V].
    omega_c : float
        Roll-off frequency [rad/s], > 0.
    order : {1, 2}, optional
        Order of the roll-off (default 1: least phase lag at the modes).
    zeta_c : float, optional
        Damping ratio of a second-order roll-off (default 0.7).
    sign : {1, -1}, optional
        Sign of the static gain v_pa -> v_ps.

    Returns
    -------
    control.StateSpace
        Input ``v_ps``, output ``v_pa``.

    Examples
    --------
    >>> srf = srf_compensator(0.01, 400.0)
    >>> resp = srf(1j * 1.0)          # at 1 rad/s: about -g * j * omega
    >>> bool(abs(complex(resp) - (-0.01j)) < 1e-4)
    True
    """
    if not (math.isfinite(gain) and gain >= 0):
        raise ValueError(f"gain must be a finite number >= 0, got {gain!r}")
    for name_, value in (("omega_c", omega_c), ("zeta_c", zeta_c)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name_} must be a finite number > 0, got {value!r}")
    if sign not in (1, -1, 1.0, -1.0):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order!r}")
    w = float(omega_c)
    if order == 1:
        # s w / (s + w) = w (1 - w / (s + w))
        return control.ss([[-w]], [[1.0]], [[sign * gain * w * w]], [[-sign * gain * w]],
                          inputs=["v_ps"], outputs=["v_pa"], states=["xi"], name=name)
    return control.ss([[0.0, 1.0], [-w * w, -2.0 * zeta_c * w]], [[0.0], [w * w]],
                      [[0.0, -sign * gain]], [[0.0]], inputs=["v_ps"], outputs=["v_pa"],
                      states=["xi", "xi_dot"], name=name)


def _closed_fast(model, comp):
    """Continuous closed loop of the design model's fast subsystem with compensator comp."""
    a, b, c = _fast_channel(model)
    ac, bc, cc, dc = (np.asarray(m, dtype=float) for m in (comp.A, comp.B, comp.C, comp.D))
    n = a.shape[0]
    top = np.hstack([a + dc[0, 0] * np.outer(b, c), np.outer(b, cc[0])])
    bottom = np.hstack([np.outer(bc[:, 0], c), ac])
    return np.vstack([top, bottom])[: n + ac.shape[0]]


def first_mode_summary(poles, omega_1, band=(0.7, 1.4)):
    """Least-damped oscillatory pole near the first mode.

    Parameters
    ----------
    poles : array_like
        Continuous-time poles [1/s].
    omega_1 : float
        First flexible mode [rad/s].
    band : (float, float), optional
        Poles with ``|p|`` in ``band * omega_1`` count as first-mode poles.

    Returns
    -------
    dict
        ``max_real_part_per_s`` (all poles), ``min_damping`` (least damped
        oscillatory pole), ``first_mode_pole`` ([re, im]), ``first_mode_damping``,
        ``first_mode_decay_per_s``.

    Examples
    --------
    >>> s = first_mode_summary([-1 + 40j, -1 - 40j, -20.0], 40.0)
    >>> round(s["first_mode_damping"], 4), s["max_real_part_per_s"]
    (0.025, -1.0)
    """
    poles = np.asarray(poles, dtype=complex)
    osc = poles[(poles.imag > 1e-6) & (np.abs(poles) >= band[0] * omega_1)
                & (np.abs(poles) <= band[1] * omega_1)]
    out = {"max_real_part_per_s": float(np.max(poles.real))}
    every = poles[poles.imag > 1e-6]
    out["min_damping"] = float(np.min(-every.real / np.abs(every))) if every.size else math.nan
    if osc.size == 0:
        out.update(first_mode_pole=[math.nan, math.nan], first_mode_damping=math.nan,
                   first_mode_decay_per_s=math.nan)
        return out
    damping = -osc.real / np.abs(osc)
    p = osc[int(np.argmin(damping))]
    out.update(first_mode_pole=[float(p.real), float(p.imag)],
               first_mode_damping=float(-p.real / abs(p)), first_mode_decay_per_s=float(-p.real))
    return out


def _score(model, comp):
    """First-mode damping of the design model's fast loop; -inf if unstable or if any mode
    ends up less damped than half the open-loop minimum (no mode may be made worse)."""
    poles = np.linalg.eigvals(_closed_fast(model, comp))
    if np.max(poles.real) >= 0:
        return -math.inf
    summary = first_mode_summary(poles, float(model.fast_frequencies[0]))
    if summary["min_damping"] < 0.5 * model.fast_damping:
        return -math.inf
    return summary["first_mode_damping"]


def _static_voltages(model, trajectory):
    """Peaks of the quasi-static sensor voltage and of its rate during the maneuver
    (the part of v_ps an output-feedback law sees even without vibration)."""
    n = model.n_modes
    per_nm = float(model.fast_output_matrix("v_ps")[:n] @ model.quasi_steady_gain)
    t = np.linspace(0.0, trajectory.t_f, 2001)
    tau = model.slow_inertia * trajectory.acceleration(t)
    tau_rate = model.slow_inertia * trajectory.jerk(t)
    return abs(per_nm) * float(np.max(np.abs(tau))), abs(per_nm) * float(
        np.max(np.abs(tau_rate)))


def tune_ppf(model, *, zetas=(0.1, 0.2, 0.3, 0.5, 0.7), ratios=(0.8, 0.9, 1.0, 1.1, 1.2, 1.4),
             n_gains=40, max_loop_gain=0.9, voltage_budget=0.5, trajectory=None):
    """PPF filter and gain with the most damping of the first mode on the design model.

    Grid search over the filter damping ``zetas``, the filter frequency
    ``ratios * omega_1`` and ``n_gains`` gains up to ``max_loop_gain`` times the
    static stability limit ``g |G(0)| < 1``. Two constraints: no mode of the
    design model may end up with less than half its open-loop damping, and the
    PPF response to the quasi-static strain of the maneuver (PPF has static
    gain g) may use at most ``voltage_budget`` of the voltage limit.

    Parameters
    ----------
    model : TwoTimeScaleModel
    zetas, ratios : sequence of float, optional
    n_gains : int, optional
    max_loop_gain : float, optional
        Largest ``g |G(0)|`` tried, < 1.
    voltage_budget : float, optional
        Share of the voltage limit the static strain may take (default 0.5).
    trajectory : QuinticTrajectory, optional
        Maneuver that sets the static strain (default the paper's).

    Returns
    -------
    dict
        ``omega_f``, ``zeta_f``, ``gain``, ``sign``, ``damping`` (first-mode damping
        of the design model's fast loop) and ``compensator``.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> t = tune_ppf(split(FlexibleArm(ArmParameters.paper(), 3)), n_gains=10)
    >>> bool(t["damping"] > 0.02)
    True
    """
    if not 0 < max_loop_gain < 1:
        raise ValueError(f"max_loop_gain must be in (0, 1), got {max_loop_gain!r}")
    if not 0 < voltage_budget <= 1:
        raise ValueError(f"voltage_budget must be in (0, 1], got {voltage_budget!r}")
    sign, g0 = _static_sign(model)
    w1 = float(model.fast_frequencies[0])
    traj = QuinticTrajectory.paper() if trajectory is None else trajectory
    v_static, _ = _static_voltages(model, traj)
    g_max = min(max_loop_gain / g0,
                voltage_budget * model.arm.params.voltage_limit / max(v_static, 1e-300))
    best = None
    for zeta in zetas:
        for ratio in ratios:
            for g in np.linspace(g_max / n_gains, g_max, n_gains):
                comp = ppf_compensator(ratio * w1, zeta, float(g), sign=sign)
                score = _score(model, comp)
                if best is None or score > best["damping"]:
                    best = {"omega_f": ratio * w1, "zeta_f": zeta, "gain": float(g),
                            "sign": sign, "damping": score, "compensator": comp}
    return best


def tune_srf(model, *, roll_off=20.0, order=1, n_gains=80, voltage_budget=0.5,
             trajectory=None):
    """Strain-rate feedback gain with the most first-mode damping on the design model.

    Same constraints as :func:`tune_ppf` (no mode made worse; the response to the
    rate of the quasi-static strain within ``voltage_budget`` of the limit).

    Parameters
    ----------
    model : TwoTimeScaleModel
    roll_off : float, optional
        Roll-off frequency in units of the first mode (default 20).
    order : {1, 2}, optional
        Order of the roll-off.
    n_gains : int, optional
        Gains scanned (log grid).
    voltage_budget : float, optional
    trajectory : QuinticTrajectory, optional

    Returns
    -------
    dict
        ``gain``, ``omega_c``, ``order``, ``sign``, ``damping``, ``compensator``.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> t = tune_srf(split(FlexibleArm(ArmParameters.paper(), 3)), n_gains=20)
    >>> bool(t["damping"] > 0.05)
    True
    """
    if not (math.isfinite(roll_off) and roll_off > 0):
        raise ValueError(f"roll_off must be a finite number > 0, got {roll_off!r}")
    if not 0 < voltage_budget <= 1:
        raise ValueError(f"voltage_budget must be in (0, 1], got {voltage_budget!r}")
    sign, g0 = _static_sign(model)
    w1 = float(model.fast_frequencies[0])
    wc = roll_off * w1
    traj = QuinticTrajectory.paper() if trajectory is None else trajectory
    _, v_rate = _static_voltages(model, traj)
    g_max = voltage_budget * model.arm.params.voltage_limit / max(v_rate, 1e-300)
    best = None
    # velocity feedback: loop gain ~ g w1 |G(0)| near the first mode
    for g in np.geomspace(1e-3 / (w1 * g0), g_max, n_gains):
        comp = srf_compensator(float(g), wc, order=order, sign=sign)
        score = _score(model, comp)
        if best is None or score > best["damping"]:
            best = {"gain": float(g), "omega_c": wc, "order": order, "sign": sign,
                    "damping": score, "compensator": comp}
    return best


def lqr_fast_feedback(model, *, decay_rate=None, reference_gain=None):
    """LQR gain on the fast model with the first mode decaying at ``decay_rate``.

    State weight: the mechanical energy of the fast modes,
    ``Q = blockdiag(K^-1, K^-1 M_t K^-1 / eps^2)`` in ``[z_f, eps dz_f/dt]``
    (``M_t`` the hub-free mass); the input weight ``R`` is found by bisection
    so that the first-mode decay rate of ``A - B K`` equals ``decay_rate``.

    Parameters
    ----------
    model : TwoTimeScaleModel
    decay_rate : float, optional
        First-mode decay [1/s]; default that of ``reference_gain``.
    reference_gain : array_like, optional
        A fast feedback gain (e.g. the PD design's) whose first-mode decay to match.

    Returns
    -------
    dict
        ``gain`` (shape (2n,), ``v_pa = -gain @ x_f``), ``R``, ``decay_rate``, ``poles``.

    Examples
    --------
    >>> from smartbeam import ArmParameters, FlexibleArm, split
    >>> res = lqr_fast_feedback(split(FlexibleArm(ArmParameters.paper(), 3)), decay_rate=3.0)
    >>> bool(abs(res["decay_rate"] - 3.0) < 0.01)
    True
    """
    a, b, _ = _fast_channel(model)
    w1 = float(model.fast_frequencies[0])
    if decay_rate is None:
        if reference_gain is None:
            raise ValueError("give decay_rate (> 0 [1/s]) or reference_gain")
        k_ref = np.asarray(reference_gain, dtype=float).ravel()
        decay_rate = first_mode_summary(np.linalg.eigvals(a - np.outer(b, k_ref)),
                                        w1)["first_mode_decay_per_s"]
    if not (math.isfinite(decay_rate) and decay_rate > 0):
        raise ValueError(f"decay_rate must be a finite number > 0 [1/s], got {decay_rate!r}")
    arm = model.arm
    k_inv = np.linalg.inv(arm.K_qq)
    m_t = arm.hub_free_mass
    eps = model.epsilon
    q = scipy.linalg.block_diag(k_inv, k_inv @ m_t @ k_inv / eps**2)

    def decay(log_r):
        k, _, _ = control.lqr(a, b[:, None], q, np.array([[math.exp(log_r)]]))
        poles = np.linalg.eigvals(a - b[:, None] @ k)
        return first_mode_summary(poles, w1)["first_mode_decay_per_s"], k, poles

    lo, hi = -40.0, 40.0  # small R: fast decay; large R: open-loop decay
    open_decay = decay(hi)[0]
    if decay_rate <= open_decay:
        raise ValueError(f"decay_rate must exceed the open-loop first-mode decay "
                         f"{open_decay:.4g} 1/s, got {decay_rate!r}")
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if decay(mid)[0] > decay_rate:
            lo = mid
        else:
            hi = mid
    d, k, poles = decay(0.5 * (lo + hi))
    return {"gain": np.ravel(k), "R": math.exp(0.5 * (lo + hi)), "decay_rate": d,
            "poles": poles}


# ----------------------------------------------------------------------- the loop
class CompensatorLoop:
    """The slow sliding-mode loop plus a linear output-feedback compensator v_ps -> v_pa.

    Same plant discretisation (exact ZOH), slow law, slow observer, measurement
    model (quantised encoder, noisy sensor) and saturations as
    :class:`~smartbeam.simulate.CompositeLoop`; the fast observer and the PD law
    are replaced by the compensator, discretised with a zero-order hold on the
    measured sensor voltage (``x_c[k+1] = A_d x_c[k] + B_d v_ps_m[k]``,
    ``v_pa[k] = sat(C_d x_c[k] + D_d v_ps_m[k])``).

    Parameters
    ----------
    plant : FlexibleArm
    model : TwoTimeScaleModel
        Design model (the slow observer's and the slow law's model).
    slow : SlidingModeController
    slow_observer : SlidingModeObserver
    compensator : control.StateSpace
        SISO, input ``v_ps``, output ``v_pa``; continuous time (discretised here)
        or discrete with ``dt = 1 / sample_rate``.
    voltage_limit : float, optional
        Saturation of ``v_pa`` [V] (default the plant's ``voltage_limit``).
    sample_rate : float, optional
        Loop rate [Hz] (default 10 kHz).

    Examples
    --------
    >>> from smartbeam.paper import paper_loop
    >>> base = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> loop = CompensatorLoop(base.plant, base.model, base.controller.slow,
    ...                        base.slow_observer, ppf_compensator(41.9, 0.3, 20.0),
    ...                        sample_rate=2000.0)
    >>> resp = loop.simulate(QuinticTrajectory.paper(), 2.5)
    >>> round(float(resp.outputs[resp.output_labels.index("theta")][-1]), 3)
    1.047
    """

    def __init__(self, plant, model, slow: SlidingModeController,
                 slow_observer: SlidingModeObserver, compensator, *, voltage_limit=None,
                 sample_rate=10_000.0):
        if not (isinstance(sample_rate, (int, float)) and math.isfinite(sample_rate)
                and sample_rate > 0):
            raise ValueError(f"sample_rate must be a finite number > 0 [Hz], got "
                             f"{sample_rate!r}")
        if not isinstance(compensator, control.StateSpace) or compensator.ninputs != 1 \
                or compensator.noutputs != 1:
            raise ValueError("compensator must be a SISO control.StateSpace (v_ps -> v_pa)")
        if not plant.has_actuator or not plant.has_sensor:
            raise ValueError("the plant needs an actuator and a sensor patch")
        self.plant = plant
        self.model = model
        self.slow = slow
        self.slow_observer = slow_observer
        self.compensator = compensator
        self.sample_rate = float(sample_rate)
        self.dt = 1.0 / self.sample_rate
        self.voltage_limit = plant.params.voltage_limit if voltage_limit is None \
            else float(voltage_limit)
        if not self.voltage_limit > 0:
            raise ValueError(f"voltage_limit must be > 0 [V], got {voltage_limit!r}")
        if compensator.isdtime(strict=True):
            if not math.isclose(compensator.dt, self.dt, rel_tol=1e-12):
                raise ValueError(f"a discrete compensator must have dt = 1 / sample_rate = "
                                 f"{self.dt:g} s, got {compensator.dt!r}")
            self._comp_d = tuple(np.asarray(m, dtype=float) for m in
                                 (compensator.A, compensator.B, compensator.C, compensator.D))
        else:
            ad, bd = _zoh(np.asarray(compensator.A, float), np.asarray(compensator.B, float),
                          self.dt)
            self._comp_d = (ad, bd, np.asarray(compensator.C, float),
                            np.asarray(compensator.D, float))
        self._check_rate()
        self._build()

    def discrete_compensator(self):
        """The compensator as run by the loop (``control.StateSpace``, ``dt`` = sample time)."""
        ad, bd, cd, dd = self._comp_d
        return control.ss(ad, bd, cd, dd, self.dt, inputs=["v_ps_m"], outputs=["v_pa"],
                          name="compensator")

    def _check_rate(self):
        f_plant = float(self.plant.natural_frequencies()[-1])
        comp = self.compensator
        poles = [self.slow_observer.error_poles, self.slow_observer.inner_error_poles]
        if not comp.isdtime(strict=True) and comp.nstates:
            poles.append(np.linalg.eigvals(np.asarray(comp.A, float)))
        f_loop = float(np.max(np.abs(np.concatenate(poles)))) / (2 * math.pi)
        needed = max(2.0 * f_plant, 10.0 * f_loop)
        if self.sample_rate < needed:
            raise ValueError(f"sample_rate {self.sample_rate:g} Hz is too slow: it must be >= "
                             f"{needed:.4g} Hz (twice the plant's highest mode and ten times "
                             "the fastest observer or compensator pole)")

    def _build(self):
        sys = self.plant.linear_system()
        n_p = sys.nstates
        phi_p, gamma_p = _zoh(sys.A, sys.B, self.dt)
        phi_s, gamma_s = self.slow_observer.discretize(self.dt)  # [tau, theta_m, sw_s]
        ad, bd, cd, dd = self._comp_d
        n_c = ad.shape[0]
        n_x = n_p + 2 + n_c
        # X = [x_p, x_s, x_c]; n = [tau, d, v, theta_m, vps_m, sw_s]
        a = np.zeros((n_x, n_x))
        bn = np.zeros((n_x, 6))
        a[:n_p, :n_p] = phi_p
        bn[:n_p, 0] = bn[:n_p, 1] = gamma_p[:, 0]
        bn[:n_p, 2] = gamma_p[:, 1]
        s = slice(n_p, n_p + 2)
        a[s, s] = phi_s
        bn[s, 0], bn[s, 3], bn[s, 5] = gamma_s[:, 0], gamma_s[:, 1], gamma_s[:, 2]
        c = slice(n_p + 2, n_x)
        a[c, c] = ad
        bn[c, 4] = bd[:, 0]
        # signals: theta, v_ps, theta_hat, theta_dot_hat, C_d x_c, tip
        c_sig = np.zeros((6, n_x))
        c_sig[0, :n_p] = sys.C[sys.output_labels.index("theta")]
        c_sig[1, :n_p] = sys.C[sys.output_labels.index("v_ps")]
        c_sig[2, n_p] = c_sig[3, n_p + 1] = 1.0
        c_sig[4, c] = cd[0]
        c_sig[5, :n_p] = sys.C[sys.output_labels.index("tip")]
        self._a, self._bn, self._c_sig = a, bn, c_sig
        self._dd = float(dd[0, 0])
        self._step = np.vstack([np.hstack([a, bn]), np.hstack([c_sig @ a, c_sig @ bn])])
        self._n_x, self._n_p, self._n_c = n_x, n_p, n_c
        self._plant_sys = sys

    @property
    def output_labels(self):
        """Names of the simulation outputs."""
        return ["theta", "theta_d", "theta_dot", "theta_dot_d", "theta_hat", "theta_dot_hat",
                "theta_m", "tip", "v_ps", "v_ps_m", "tau", "v_pa", "sigma", "disturbance"]

    def simulate(self, trajectory: QuinticTrajectory, t_end=None, *, disturbances=None,
                 initial_state=None, divergence_angle=100.0):
        """Simulate the maneuver (same conventions as :meth:`CompositeLoop.simulate`).

        Returns
        -------
        control.TimeResponseData
            Outputs :attr:`output_labels`, plant states.

        Raises
        ------
        SimulationDivergedError
            If |theta| exceeds ``divergence_angle``, |tip| the beam length, or a value
            is not finite.
        """
        run = _run_setup(self, trajectory, t_end, disturbances, initial_state, n_scalars=6)
        t, dist, n_steps, hist = run.t, run.disturbances, run.n_steps, run.history
        theta_d, theta_d_dot, theta_d_ddot = run.reference
        noise, torque_dist = run.noise, run.torque
        n_x, n_p = self._n_x, self._n_p
        x0 = hist[0, :n_x]
        sigma_hist = np.empty(n_steps + 1)
        slow = self.slow
        lam, k_sw, alpha, m_hat = slow.slope, slow.switching_gain, slow.boundary_layer, \
            slow.inertia
        tau_max = min(slow.torque_limit, self.plant.params.torque_limit)
        v_max = self.voltage_limit
        delta_s = self.slow_observer.boundary
        res = dist.encoder_resolution
        dd = self._dd
        top, bottom = self._step[:n_x], self._step[n_x:]
        td, tdd, tddd = theta_d.tolist(), theta_d_dot.tolist(), theta_d_ddot.tolist()
        noise_l, dist_l = noise.tolist(), torque_dist.tolist()
        th, vps, th_hat, om_hat, cx, tip = (self._c_sig @ x0).tolist()
        tip_limit = self.plant.params.beam.length
        # Inlined like CompositeLoop.simulate's step (a call per step would cost more
        # than the step): a change to the slow law or the observer must go in both.
        for k in range(n_steps + 1):
            theta_m = round(th / res) * res if res else th
            vps_m = vps + noise_l[k]
            e = theta_m - td[k]
            e_dot = om_hat - tdd[k]
            sigma = lam * e + e_dot
            s = sigma / alpha
            s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
            tau = m_hat * (tddd[k] - lam * e_dot) - k_sw * s
            tau = tau_max if tau > tau_max else (-tau_max if tau < -tau_max else tau)
            v = cx + dd * vps_m
            v = v_max if v > v_max else (-v_max if v < -v_max else v)
            sw_s = (theta_m - th_hat) / delta_s
            sw_s = 1.0 if sw_s > 1.0 else (-1.0 if sw_s < -1.0 else sw_s)
            row = hist[k]
            row[n_x:] = (tau, dist_l[k], v, theta_m, vps_m, sw_s)
            sigma_hist[k] = sigma
            if k == n_steps:
                break
            np.dot(top, row, out=hist[k + 1, :n_x])
            th, vps, th_hat, om_hat, cx, tip = (bottom @ row).tolist()
            if not (-divergence_angle < th < divergence_angle and -tip_limit < tip < tip_limit):
                raise SimulationDivergedError(
                    f"simulation diverged at t = {t[k + 1]:.6g} s (hub angle {th:.4g} rad, "
                    f"tip {tip:.4g} m): the compensator destabilises this plant; lower its "
                    "gain or retune it", time=float(t[k + 1]), state=hist[k + 1, :n_p].copy())
        x_p = hist[:, :n_p]
        sys = self._plant_sys
        y = sys.C @ x_p.T
        tau_h, d_h, v_h = hist[:, n_x], hist[:, n_x + 1], hist[:, n_x + 2]
        n_q = self.plant.n_modes
        outputs = np.vstack([
            y[sys.output_labels.index("theta")], theta_d, x_p[:, 1 + n_q], theta_d_dot,
            hist[:, n_p], hist[:, n_p + 1], hist[:, n_x + 3], y[sys.output_labels.index("tip")],
            y[sys.output_labels.index("v_ps")], hist[:, n_x + 4], tau_h, v_h, sigma_hist, d_h,
        ])
        return control.TimeResponseData(
            t, outputs, x_p.T, np.vstack([tau_h + d_h, v_h]), output_labels=self.output_labels,
            state_labels=sys.state_labels, input_labels=["tau_plant", "v_pa"],
            sysname="compensator_loop", plot_inputs=False, title="compensator loop")

    # ------------------------------------------------------------- linearisation
    def linearized_system(self, *, name="compensator_loop_lin"):
        """The sampled loop linearised inside the boundary layers (no saturation active).

        Returns
        -------
        control.StateSpace
            Discrete time; inputs ``theta_d, theta_d_dot, theta_d_ddot, d, n_v``;
            outputs ``theta, tip, v_ps, tau, v_pa``.
        """
        n_x = self._n_x
        theta, v_ps, theta_hat, theta_dot_hat, cx, tip = self._c_sig
        slow = self.slow
        lam, m_hat = slow.slope, slow.inertia
        gain = slow.switching_gain / slow.boundary_layer
        n = np.zeros((6, n_x))
        r = np.zeros((6, 5))
        n[0] = -m_hat * lam * theta_dot_hat - gain * (lam * theta + theta_dot_hat)
        r[0] = [gain * lam, m_hat * lam + gain, m_hat, 0.0, 0.0]
        r[1, 3] = 1.0
        n[2] = cx + self._dd * v_ps
        r[2, 4] = self._dd
        n[3] = theta
        n[4] = v_ps
        r[4, 4] = 1.0
        n[5] = (theta - theta_hat) / self.slow_observer.boundary
        c = np.vstack([theta, tip, v_ps, n[0], n[2]])
        d = np.vstack([np.zeros((3, 5)), r[0], r[2]])
        return control.ss(self._a + self._bn @ n, self._bn @ r, c, d, self.dt, name=name,
                          inputs=["theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v"],
                          outputs=["theta", "tip", "v_ps", "tau", "v_pa"])

    def linearized_poles(self):
        """Continuous-time equivalents ``log(z) / dt`` of the linearised poles [1/s]."""
        z = np.linalg.eigvals(self.linearized_system().A).astype(complex)
        poles = np.log(z) / self.dt
        return poles[np.argsort(np.abs(poles))]

    # --------------------------------------------------------- python-control form
    def interconnect(self, *, name="compensator_loop"):
        """The same sampled loop as a python-control interconnection.

        External inputs ``theta_d, theta_d_dot, theta_d_ddot, d, n_v``; outputs
        ``theta, tip, v_ps, tau, v_pa, sigma``. For :func:`control.input_output_response`.
        """
        dt = self.dt
        sys = self._plant_sys
        phi, gamma = _zoh(sys.A, sys.B, dt)
        plant = control.ss(phi, gamma, sys.C, np.zeros((sys.noutputs, 2)), dt,
                           inputs=["tau_plant", "v_pa"], outputs=sys.output_labels,
                           states=sys.state_labels, name="plant")
        meas = control.ss([], [], [], [[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]], dt,
                          inputs=["theta", "v_ps", "n_v"], outputs=["theta_m", "v_ps_m"],
                          name="measurement")
        slow = self.slow
        tau_max = min(slow.torque_limit, self.plant.params.torque_limit)

        def law(t, x, u, params):
            e = u[0] - u[2]
            e_dot = u[1] - u[3]
            tau = float(np.clip(slow.torque(e, e_dot, u[4]), -tau_max, tau_max))
            return np.array([tau, slow.sigma(e, e_dot)])

        ctrl = control.nlsys(None, law, inputs=["theta_m", "theta_dot_hat", "theta_d",
                                                "theta_d_dot", "theta_d_ddot"],
                             outputs=["tau", "sigma"], dt=dt, name="slow_law")
        v_max = self.voltage_limit
        sat = control.nlsys(None, lambda t, x, u, p: np.clip(u, -v_max, v_max),
                            inputs=["v_raw"], outputs=["v_pa"], dt=dt, name="saturation")
        comp = self.discrete_compensator()
        comp = control.ss(comp.A, comp.B, comp.C, comp.D, dt, inputs=["v_ps_m"],
                          outputs=["v_raw"], name="compensator")
        tau_sum = control.summing_junction(["tau", "d"], "tau_plant", dt=dt, name="tau_sum")
        blocks = [plant, meas, ctrl, sat, comp, tau_sum,
                  self.slow_observer.io_system(dt=dt, name="slow_observer")]
        inplist = ["theta_d", "theta_d_dot", "theta_d_ddot", "d", "n_v"]
        outlist = ["theta", "tip", "v_ps", "tau", "v_pa", "sigma"]
        return control.interconnect(blocks, name=name, inplist=inplist, outlist=outlist,
                                    inputs=inplist, outputs=outlist, check_unused=False)


# ------------------------------------------------------------------- the comparison
def _backed_off(tuning, nominal, make, *, factor=0.8, max_steps=60):
    """Scale a tuned gain down until the linearised loop on the nominal validation plant is
    stable with no mode below half the plant's modal damping (spillover check)."""
    floor = 0.5 * nominal.plant.params.modal_damping
    w1 = 2 * math.pi * float(nominal.plant.natural_frequencies()[0])
    gain = tuning["gain"]
    for step in range(max_steps + 1):
        comp = make(gain)
        loop = CompensatorLoop(nominal.plant, nominal.model, nominal.controller.slow,
                               nominal.slow_observer, comp,
                               voltage_limit=nominal.plant.params.voltage_limit,
                               sample_rate=nominal.sample_rate)
        summary = first_mode_summary(loop.linearized_poles(), w1)
        if summary["max_real_part_per_s"] < 0 and summary["min_damping"] >= floor:
            out = dict(tuning, gain=gain, compensator=comp, design_gain=tuning["gain"],
                       back_off=gain / tuning["gain"], back_off_steps=step,
                       validation_first_mode_damping=summary["first_mode_damping"])
            return out
        gain *= factor
    raise ValueError("no gain of the tuned compensator keeps the validation plant stable; "
                     "retune it (lower roll-off, other filter)")


def tune_alternatives(nominal, *, controllers=("ppf", "srf", "lqr")):
    """Tune PPF, SRF and LQR for a nominal paper loop.

    PPF and SRF are tuned on the design model (:func:`tune_ppf`, :func:`tune_srf`)
    and then backed off (gain times 0.8 per step) until the linearised loop on the
    nominal validation plant -- the modes the design model leaves out included --
    is stable with every mode keeping at least half the plant's modal damping: the
    same spillover check that set the paper design's fast-observer decay. LQR
    matches the PD design's first-mode decay (:func:`lqr_fast_feedback`).

    Parameters
    ----------
    nominal : CompositeLoop
        The paper loop on the nominal plant (:func:`smartbeam.paper.paper_loop`).
    controllers : sequence of {'ppf', 'srf', 'lqr'}, optional

    Returns
    -------
    dict
        Name -> tuning dict (with ``compensator`` for PPF and SRF, ``gain``, the
        design-model ``damping``, ``back_off`` and ``validation_first_mode_damping``).

    Examples
    --------
    >>> from smartbeam.paper import paper_loop
    >>> tun = tune_alternatives(paper_loop(plant_modes=4, sample_rate=2000.0),
    ...                         controllers=("srf",))
    >>> 0 < tun["srf"]["back_off"] <= 1
    True
    """
    model = nominal.model
    out = {}
    for name in controllers:
        if name == "ppf":
            t = tune_ppf(model)
            out[name] = _backed_off(t, nominal, lambda g, t=t: ppf_compensator(
                t["omega_f"], t["zeta_f"], g, sign=t["sign"]))
        elif name == "srf":
            t = tune_srf(model)
            out[name] = _backed_off(t, nominal, lambda g, t=t: srf_compensator(
                g, t["omega_c"], order=t["order"], sign=t["sign"]))
        elif name == "lqr":
            if nominal.controller.fast is None:
                raise ValueError("nominal must have the PD law (pzt=True) for the LQR match")
            out[name] = lqr_fast_feedback(model, reference_gain=nominal.controller.fast.gain)
        else:
            raise ValueError(f"controllers may only name 'ppf', 'srf', 'lqr', got {name!r}")
    return out


def controller_loops(params=None, *, plant_params=None, design_modes=3, plant_modes=10,
                     sample_rate=10_000.0, design=None, tunings=None,
                     controllers=CONTROLLERS):
    """The five closed loops on one plant (controllers tuned on the nominal design model).

    Parameters
    ----------
    params : ArmParameters, optional
        Design (nominal) parameters (default :meth:`ArmParameters.paper`).
    plant_params : ArmParameters, optional
        Parameters of the simulated plant (default ``params``).
    design_modes, plant_modes, sample_rate : optional
        As in :func:`smartbeam.paper.paper_loop`.
    design : DesignSet, optional
        Gains of the paper's design (default :func:`~smartbeam.paper.default_design`).
    tunings : dict, optional
        Result of a previous call's ``tunings`` (skips the PPF/SRF/LQR tuning).
    controllers : sequence of str, optional
        Subset of :data:`CONTROLLERS`.

    Returns
    -------
    loops : dict
        Name -> :class:`CompositeLoop` (none, pd, lqr) or :class:`CompensatorLoop`.
    tunings : dict
        ``ppf``, ``srf``, ``lqr`` tuning results (see :func:`tune_ppf` etc.).

    Examples
    --------
    >>> loops, tun = controller_loops(plant_modes=4, sample_rate=2000.0,
    ...                               controllers=("none", "ppf"))
    >>> sorted(loops), type(loops["ppf"]).__name__
    (['none', 'ppf'], 'CompensatorLoop')
    """
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"controllers may only name {CONTROLLERS}, got {c!r}")
    params = ArmParameters.paper() if params is None else params
    model = split(FlexibleArm(params, design_modes))
    design = default_design(model) if design is None else design
    base = paper_loop(params, design_modes=design_modes, plant_modes=plant_modes,
                      sample_rate=sample_rate, design=design, plant_params=plant_params)
    tunings = dict(tunings or {})
    missing = [c for c in ("ppf", "srf", "lqr") if c in controllers and c not in tunings]
    if missing:
        nominal = base if plant_params is None else paper_loop(
            params, design_modes=design_modes, plant_modes=plant_modes,
            sample_rate=sample_rate, design=design)
        tunings.update(tune_alternatives(nominal, controllers=missing))
    slow = base.controller.slow
    loops = {}
    for name in controllers:
        if name == "pd":
            loops[name] = base
        elif name == "none":
            loops[name] = CompositeLoop(base.plant, base.model, CompositeController(slow, None),
                                        base.slow_observer, base.fast_observer,
                                        sample_rate=sample_rate)
        elif name == "lqr":
            law = FastFeedback(tunings["lqr"]["gain"], base.model.quasi_steady_gain,
                               params.voltage_limit)
            loops[name] = CompositeLoop(base.plant, base.model, CompositeController(slow, law),
                                        base.slow_observer, base.fast_observer,
                                        sample_rate=sample_rate)
        else:
            loops[name] = CompensatorLoop(base.plant, base.model, slow, base.slow_observer,
                                          tunings[name]["compensator"],
                                          voltage_limit=params.voltage_limit,
                                          sample_rate=sample_rate)
    return loops, tunings


#: The response metrics a comparison row carries (see :func:`smartbeam.paper.response_metrics`).
_ROW_METRICS = ("tip_settling_time_s", "tip_settling_time_fine_s", "tip_rms_after_tf_mm",
                "tip_peak_after_tf_mm", "peak_voltage_V", "max_tracking_error_deg")


def _response_metrics(resp, t_f, settle_threshold, fine_threshold):
    metrics = response_metrics(resp, t_f, settle_threshold=settle_threshold,
                               fine_threshold=fine_threshold)
    return {key: metrics[key] for key in _ROW_METRICS}


@dataclass
class ComparisonResult:
    """Rows of the controller comparison and the nominal responses.

    Attributes
    ----------
    rows : list of dict
        One per (controller, modulus factor): ``controller``, ``modulus_factor``,
        the response metrics (``tip_settling_time_s``, ``tip_settling_time_fine_s``,
        ``tip_rms_after_tf_mm``, ``tip_peak_after_tf_mm``, ``peak_voltage_V``,
        ``max_tracking_error_deg``; NaN if the run diverged, with ``diverged``
        True) and the linearised loop's ``max_real_part_per_s``, ``min_damping``,
        ``first_mode_damping``, ``first_mode_decay_per_s``.
    responses : dict
        Controller -> TimeResponseData on the nominal plant.
    tunings : dict
        Tuning results of PPF, SRF and LQR.
    settings : dict

    Examples
    --------
    >>> res = ComparisonResult([{"controller": "pd", "modulus_factor": 1.0,
    ...                          "peak_voltage_V": 26.6}])
    >>> res.row("pd")["peak_voltage_V"]
    26.6
    """

    rows: list
    responses: dict = field(default_factory=dict)
    tunings: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)

    def row(self, controller, modulus_factor=1.0):
        """The row of ``controller`` at ``modulus_factor``."""
        for r in self.rows:
            if r["controller"] == controller and math.isclose(r["modulus_factor"],
                                                               modulus_factor):
                return r
        raise ValueError(f"no row for controller={controller!r}, "
                         f"modulus_factor={modulus_factor!r}")

    def to_dict(self):
        """JSON-serialisable form (rows, tunings without the compensator objects, settings)."""
        tun = {}
        for k, v in self.tunings.items():
            tun[k] = {kk: (np.asarray(vv).tolist() if isinstance(vv, np.ndarray)
                           and np.isrealobj(vv) else vv)
                      for kk, vv in v.items() if kk not in ("compensator", "poles")}
        return {"rows": self.rows, "tunings": tun, "settings": self.settings}


def compare_controllers(params=None, *, modulus_factors=(0.8, 1.0, 1.2), controllers=CONTROLLERS,
                        design_modes=3, plant_modes=10, sample_rate=10_000.0, theta_f_deg=60.0,
                        t_f=2.0, t_end=5.0, disturbances=None, settle_threshold=5e-5,
                        fine_threshold=1e-5):
    """Run every fast-loop controller on the maneuver, nominal and with a perturbed modulus.

    The controllers are designed/tuned on the nominal parameters; the plant's
    beam modulus is scaled by each of ``modulus_factors``.

    Parameters
    ----------
    params : ArmParameters, optional
        Nominal parameters (default the paper's).
    modulus_factors : sequence of float, optional
        Plant beam modulus / nominal (default 0.8, 1, 1.2: the +-20 % study).
    controllers : sequence of str, optional
        Subset of :data:`CONTROLLERS`.
    design_modes, plant_modes, sample_rate, theta_f_deg, t_f, t_end : optional
        As for the paper case.
    disturbances : Disturbances, optional
    settle_threshold, fine_threshold : float, optional
        Tip thresholds of the settling times [m] (default 0.05 and 0.01 mm: the
        residual vibration of this maneuver stays below 1 mm).

    Returns
    -------
    ComparisonResult

    Examples
    --------
    >>> res = compare_controllers(modulus_factors=(1.0,), controllers=("none", "srf"),
    ...                           plant_modes=4, sample_rate=2000.0, t_end=3.0)
    >>> r = res.row("srf")
    >>> bool(r["tip_rms_after_tf_mm"] < res.row("none")["tip_rms_after_tf_mm"])
    True
    """
    params = ArmParameters.paper() if params is None else params
    factors = [float(f) for f in modulus_factors]
    if not factors or not all(math.isfinite(f) and f > 0 for f in factors):
        raise ValueError(f"modulus_factors must hold numbers > 0, got {modulus_factors!r}")
    traj = QuinticTrajectory.from_degrees(0.0, theta_f_deg, t_f)
    design = default_design(split(FlexibleArm(params, design_modes)))
    tunings = None
    rows, responses = [], {}
    for factor in factors:
        plant_params = dataclasses.replace(params, beam=dataclasses.replace(
            params.beam, youngs_modulus=params.beam.youngs_modulus * factor))
        loops, tunings = controller_loops(params, plant_params=plant_params,
                                          design_modes=design_modes, plant_modes=plant_modes,
                                          sample_rate=sample_rate, design=design,
                                          tunings=tunings, controllers=controllers)
        w1 = 2 * math.pi * float(loops[controllers[0]].plant.natural_frequencies()[0])
        for name in controllers:
            loop = loops[name]
            row = {"controller": name, "modulus_factor": factor}
            try:
                resp = loop.simulate(traj, t_end, disturbances=disturbances)
                row.update(_response_metrics(resp, t_f, settle_threshold, fine_threshold))
                row["diverged"] = False
                if math.isclose(factor, 1.0):
                    responses[name] = resp
            except SimulationDivergedError:
                row.update(dict.fromkeys(_ROW_METRICS, math.nan))
                row["diverged"] = True
            lin = first_mode_summary(loop.linearized_poles(), w1)
            row.update(max_real_part_per_s=lin["max_real_part_per_s"],
                       min_damping=lin["min_damping"],
                       first_mode_damping=lin["first_mode_damping"],
                       first_mode_decay_per_s=lin["first_mode_decay_per_s"])
            rows.append(row)
    settings = {"modulus_factors": factors, "controllers": list(controllers),
                "design_modes": design_modes, "plant_modes": plant_modes,
                "sample_rate_Hz": sample_rate, "theta_f_deg": theta_f_deg, "t_f": t_f,
                "t_end": t_end, "settle_threshold_m": settle_threshold,
                "fine_threshold_m": fine_threshold}
    return ComparisonResult(rows=rows, responses=responses, tunings=tunings or {},
                            settings=settings)


_TABLE_COLUMNS = (
    ("controller", "controller", "{}"),
    ("modulus_factor", "E/E0", "{:.2f}"),
    ("tip_settling_time_s", "settle 0.05 mm [s]", "{:.3f}"),
    ("tip_settling_time_fine_s", "settle 0.01 mm [s]", "{:.3f}"),
    ("tip_rms_after_tf_mm", "RMS tip after t_f [mm]", "{:.4f}"),
    ("peak_voltage_V", "peak |v_pa| [V]", "{:.1f}"),
    ("max_real_part_per_s", "max Re(pole) [1/s]", "{:.3f}"),
    ("first_mode_damping", "mode-1 damping", "{:.4f}"),
    ("min_damping", "min damping", "{:.4f}"),
)


def comparison_table(result: ComparisonResult, *, fmt="markdown"):
    """The comparison as a text table.

    Parameters
    ----------
    result : ComparisonResult
    fmt : {'markdown', 'rst'}, optional
        Markdown pipe table or reStructuredText simple table.

    Returns
    -------
    str

    Examples
    --------
    >>> rows = [{"controller": "none", "modulus_factor": 1.0, "tip_settling_time_s": 1.0,
    ...          "tip_settling_time_fine_s": 2.0, "tip_rms_after_tf_mm": 0.1,
    ...          "peak_voltage_V": 0.0, "max_real_part_per_s": -0.1,
    ...          "first_mode_damping": 0.1, "min_damping": 0.005}]
    >>> print(comparison_table(ComparisonResult(rows)).splitlines()[2])
    | none | 1.00 | 1.000 | 2.000 | 0.1000 | 0.0 | -0.100 | 0.1000 | 0.0050 |
    """
    if fmt not in ("markdown", "rst"):
        raise ValueError(f"fmt must be 'markdown' or 'rst', got {fmt!r}")
    head = [h for _, h, _ in _TABLE_COLUMNS]
    body = []
    for r in result.rows:
        cells = []
        for key, _, f in _TABLE_COLUMNS:
            v = r.get(key, math.nan)
            if isinstance(v, float) and not math.isfinite(v):
                cells.append("diverged" if r.get("diverged") else str(v))
            else:
                cells.append(f.format(v))
        body.append(cells)
    if fmt == "markdown":
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        lines += ["| " + " | ".join(c) + " |" for c in body]
        return "\n".join(lines)
    widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(head)]
    rule = "  ".join("=" * w for w in widths)
    lines = [rule, "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)), rule]
    lines += ["  ".join(c.ljust(w) for c, w in zip(cells, widths, strict=True))
              for cells in body]
    lines.append(rule)
    return "\n".join(lines)


_COLORS = {"none": "#999999", "pd": "#222222", "lqr": "#7570b3", "ppf": "#d95f02",
           "srf": "#1b9e77"}


def plot_comparison(result: ComparisonResult):
    """Tip deflection and PZT voltage of every controller on the nominal plant.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> res = compare_controllers(modulus_factors=(1.0,), controllers=("none",),
    ...                           plant_modes=4, sample_rate=2000.0, t_end=2.5)
    >>> len(plot_comparison(res).axes)
    2
    """
    if not result.responses:
        raise ValueError("result holds no nominal responses (modulus factor 1 not run)")
    fig = Figure(figsize=(7.0, 5.0), layout="constrained")
    ax_tip, ax_v = fig.subplots(2, 1, sharex=True)
    t_f = result.settings.get("t_f", 2.0)
    for name, resp in result.responses.items():
        s = dict(zip(resp.output_labels, resp.outputs, strict=True))
        style = {"color": _COLORS.get(name), "linewidth": 1.0}
        ax_tip.plot(resp.time, 1e3 * s["tip"], label=name, **style)
        ax_v.plot(resp.time, s["v_pa"], label=name, **style)
    for ax in (ax_tip, ax_v):
        ax.axvline(t_f, color="#bbbbbb", linewidth=0.8, linestyle=(0, (4, 2)))
    ax_tip.set_ylabel("tip deflection [mm]")
    ax_v.set_ylabel("v_pa [V]")
    ax_v.set_xlabel("time [s]")
    ax_tip.legend(ncols=len(result.responses), fontsize=7, loc="upper right")
    ax_tip.set_title("fast-loop controllers on the paper's maneuver (nominal plant)")
    return fig


def plot_sensitivity(result: ComparisonResult, metric="tip_rms_after_tf_mm"):
    """A metric of every controller against the plant's modulus factor.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rows = [{"controller": "pd", "modulus_factor": f, "tip_rms_after_tf_mm": 0.03 * f}
    ...         for f in (0.8, 1.0, 1.2)]
    >>> len(plot_sensitivity(ComparisonResult(rows)).axes[0].get_lines())
    1
    """
    fig = Figure(figsize=(4.8, 3.4), layout="constrained")
    ax = fig.add_subplot()
    names = list(dict.fromkeys(r["controller"] for r in result.rows))
    for name in names:
        rows = sorted((r for r in result.rows if r["controller"] == name),
                      key=lambda r: r["modulus_factor"])
        ax.plot([r["modulus_factor"] for r in rows], [r.get(metric, math.nan) for r in rows],
                marker="o", markersize=3, color=_COLORS.get(name), label=name)
    ax.set_xlabel("plant beam modulus / design modulus")
    ax.set_ylabel(metric)
    ax.legend(fontsize=7)
    return fig


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else ("nan" if math.isnan(v) else
                                           ("inf" if v > 0 else "-inf"))
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    return value


def write_comparison(result: ComparisonResult, out, *, dpi=150):
    """Write the comparison into ``out``; returns ``{name: path}``.

    ``comparison.json`` (rows, tunings, settings; strict JSON, non-finite numbers
    as strings), ``comparison.md`` (:func:`comparison_table`), ``comparison.png``
    (:func:`plot_comparison`) and ``sensitivity.png`` (:func:`plot_sensitivity`).

    Examples
    --------
    >>> import tempfile
    >>> rows = [{"controller": "none", "modulus_factor": 1.0, "tip_rms_after_tf_mm": 0.1}]
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     sorted(write_comparison(ComparisonResult(rows), tmp))
    ['json', 'sensitivity', 'table']
    """
    import json
    from pathlib import Path

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "comparison.json", "table": out / "comparison.md"}
    paths["json"].write_text(json.dumps(_jsonable(result.to_dict()), indent=2))
    paths["table"].write_text(comparison_table(result) + "\n")
    if result.responses:
        paths["figure"] = out / "comparison.png"
        plot_comparison(result).savefig(paths["figure"], dpi=dpi)
    paths["sensitivity"] = out / "sensitivity.png"
    plot_sensitivity(result).savefig(paths["sensitivity"], dpi=dpi)
    return paths
