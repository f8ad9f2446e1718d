"""Output-feedback alternatives for the fast (PZT) loop: PPF, SRF and an LQR gain.

PPF and SRF are dynamic compensators ``v_ps -> v_pa`` (``control.StateSpace``)
tuned on the design model's fast subsystem for the largest damping of the
poles near the first flexible mode; :func:`lqr_fast_feedback` is a state
feedback for the same observer-based structure as the paper's PD law.
:class:`~smartbeam.loop.compensator.CompensatorLoop` runs the compensators.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from .. import _validate
from .._lazy import control
from ..trajectory import QuinticTrajectory

__all__ = [
    "first_mode_summary",
    "lqr_fast_feedback",
    "ppf_compensator",
    "srf_compensator",
    "tune_ppf",
    "tune_srf",
]


# ----------------------------------------------------------------------- compensators
def _fast_channel(model):
    """(A, b, c, d) of the design model's fast subsystem, v_pa -> v_ps (``d``: the
    truncation correction's feedthrough)."""
    fast = model.fast
    if "v_pa" not in fast.input_labels or "v_ps" not in fast.output_labels:
        raise ValueError("the PZT controllers need an actuator and a sensor patch")
    i, j = fast.find_output("v_ps"), fast.find_input("v_pa")
    return fast.A, fast.B[:, j], fast.C[i], float(np.asarray(fast.D)[i, j])


def _static_sign(model):
    a, b, c, d = _fast_channel(model)
    g0 = float(c @ np.linalg.solve(-a, b)) + d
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
    name : str, optional
        Name of the returned system (default ``'ppf'``).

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
    omega_f = _validate.real("omega_f", omega_f, low=0, low_open=True, unit="[rad/s]")
    zeta_f = _validate.real("zeta_f", zeta_f, low=0, low_open=True)
    gain = _validate.nonnegative("gain", gain)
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
    name : str, optional
        Name of the returned system (default ``'srf'``).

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
    gain = _validate.nonnegative("gain", gain)
    omega_c = _validate.real("omega_c", omega_c, low=0, low_open=True, unit="[rad/s]")
    zeta_c = _validate.real("zeta_c", zeta_c, low=0, low_open=True)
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
    """Continuous closed loop of the design model's fast subsystem with compensator comp
    (the sensor's feedthrough ``d`` closes an algebraic loop with the compensator's D)."""
    a, b, c, d = _fast_channel(model)
    ac, bc, cc, dc = (np.asarray(m, dtype=float) for m in (comp.A, comp.B, comp.C, comp.D))
    dc = float(dc[0, 0])
    if abs(1.0 - dc * d) < 1e-12:
        raise ValueError("the compensator's feedthrough cancels the sensor's: the loop is "
                         "ill-posed")
    s = 1.0 / (1.0 - dc * d)  # v = s (cc xc + dc c x)
    cc = cc[0]
    top = np.hstack([a + s * dc * np.outer(b, c), s * np.outer(b, cc)])
    bottom = np.hstack([(1.0 + s * dc * d) * np.outer(bc[:, 0], c),
                        ac + s * d * np.outer(bc[:, 0], cc)])
    return np.vstack([top, bottom])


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
    per_nm = float(model.quasi_steady(1.0)["v_ps"])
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
    roll_off = _validate.real("roll_off", roll_off, low=0, low_open=True)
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
    a, b, _, _ = _fast_channel(model)
    w1 = float(model.fast_frequencies[0])
    if decay_rate is None:
        if reference_gain is None:
            raise ValueError("give decay_rate (> 0 [1/s]) or reference_gain")
        k_ref = np.asarray(reference_gain, dtype=float).ravel()
        decay_rate = first_mode_summary(np.linalg.eigvals(a - np.outer(b, k_ref)),
                                        w1)["first_mode_decay_per_s"]
    decay_rate = _validate.real("decay_rate", decay_rate, low=0, low_open=True, unit="[1/s]")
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
