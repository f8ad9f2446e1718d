"""Gain design with guarantees: LMI pole regions, PZT-voltage limits, observers, sliding surface.

The fast loop (PZT actuator, paper section 3.2) is a state feedback
``v_pa = -gain @ x_f`` on the fast subsystem of :func:`smartbeam.split`, with
``x_f = [z_f; eps dz_f/dt]``. Its gain is found from linear matrix inequalities
(LMIs) solved with cvxpy:

* pole regions of Chilali and Gahinet (1996), in real time [rad/s]: a minimum
  decay rate ``Re(s) < -alpha``, a minimum damping ratio (the cone of half-angle
  ``acos(zeta)`` about the negative real axis) and a maximum natural frequency
  (the disc ``|s| < r``), any subset of them;
* a PZT voltage limit ``|v_pa(t)| <= v_max`` for every initial fast state in a
  given set, through an invariant ellipsoid ``{x : x' X^-1 x <= 1}`` that
  contains the set (Boyd et al. 1994, section 7.2);
* an optional bound on the size of the gain, and an objective.

With ``Y = -K X`` the LMIs are, for the closed loop ``A_K = A - B K``
(``nu`` and ``kappa`` are extra scalar variables)::

    decay     A X + X A' + B Y + Y' B' + 2 alpha X < 0
    cone      [[sin(t) (M + M'), cos(t) (M - M')],
               [cos(t) (M' - M), sin(t) (M + M')]] < 0,   M = A X + B Y, t = acos(zeta)
    disc      [[-r X, M], [M', -r X]] < 0
    initial   [[1, x0'], [x0, X]] >= 0                       for every vertex x0
    voltage   [[X, Y'], [Y, v_max^2]] >= 0                   (|K x| <= v_max on the ellipsoid)
    gain      X >= nu I,  [[X, Y'], [Y, g^2 nu]] >= 0            (||K|| <= g)
    min_gain  minimise kappa: [[X, Y'], [Y, kappa]] >= 0, X >= beta I
              (K X K' <= kappa, so ||K|| <= sqrt(kappa / beta) in scaled coordinates)
    min_voltage  minimise t: [[X, Y'], [Y, t]] >= 0 with the initial-set LMIs
              (sqrt(t) bounds |v_pa| on the invariant ellipsoid)

The observer gains (paper section 3.3, linear part) come from the dual problem:
the error dynamics ``A - L C`` have the eigenvalues of ``A' - C' L'``, a state
feedback design for ``(A', C')``.

The slow loop (paper section 3.1) is the sliding-mode law of eqs. (11)-(13),
whose slope, switching gain and boundary layer :func:`design_sliding_surface`
picks from a bandwidth and bounds on the disturbance and the inertia error.

Numerics. Every LMI is solved in scaled coordinates: real modal coordinates of
the fast subsystem, each mode scaled to the amplitude the initial set gives it,
time measured in units of the slowest mode's period over 2 pi, voltage in units
of the voltage scale. Strict inequalities are imposed with a margin
(``<= -margin * I``) and the requested region is tightened by a relative
``1e-6``. Clarabel is the default solver; SCS is the fallback when Clarabel
fails numerically. After each solve the answer is checked independently, with
numpy, on the unscaled model: closed-loop eigenvalues in the promised region,
the initial set inside the ellipsoid, the voltage bound and the Lyapunov
inequality. An answer that fails the check is never returned.

References
----------
M. Chilali and P. Gahinet, "H-infinity design with pole placement constraints:
an LMI approach", IEEE Trans. Automat. Contr. 41(3), 358-367, 1996.
S. Boyd, L. El Ghaoui, E. Feron and V. Balakrishnan, *Linear Matrix
Inequalities in System and Control Theory*, SIAM, 1994.
J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991,
chapter 7 (sliding surfaces and boundary layers).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
import warnings

import control
import cvxpy as cp
import numpy as np

from .._compat import renamed_keywords
from ..exceptions import DesignInfeasibleError, SeparationWarning, SplitError

__all__ = [
    "DEFAULT_REQUIREMENTS",
    "OBJECTIVES",
    "SEPARATION_THRESHOLD",
    "SOLVERS",
    "DesignSet",
    "FastFeedbackDesign",
    "FastFeedbackProblem",
    "ObserverDesign",
    "SlidingModeDesign",
    "default_design",
    "design_all",
    "design_fast_feedback",
    "design_fast_observer",
    "design_observer_gains",
    "design_sliding_surface",
    "design_slow_observer",
    "maneuver_initial_set",
]

#: Objectives of the LMI designs. ``'min_gain'``: smallest bound ``K X K'`` with
#: ``X >= I`` in the scaled coordinates (a bound on the gain; with an initial
#: set it is also the peak voltage on an invariant ellipsoid that contains the
#: unit ball); ``'min_voltage'``: smallest peak-voltage bound on the invariant
#: ellipsoid that contains the initial set (fast feedback only);
#: ``'max_decay'``: largest decay rate that the other requirements allow
#: (bisection); ``'feasibility'``: any gain that meets the requirements.
OBJECTIVES = ("min_gain", "min_voltage", "max_decay", "feasibility")

#: Solvers that can be named. Clarabel (interior point) is the default, SCS
#: (first order, less accurate) the fallback.
SOLVERS = ("CLARABEL", "SCS")

#: Largest ratio of a slow-loop frequency to the slowest fast frequency for
#: which the two-time-scale split is taken to hold (fallback; the value of
#: ``smartbeam.model.timescale.SEPARATION_THRESHOLDS['ratio'][0]`` is used when available).
SEPARATION_THRESHOLD = 0.2

#: Peak of the quintic profile's normalised acceleration, max |s''(t)| t_f^2 /
#: (theta_f - theta_0) = 10 / sqrt(3) (paper eq. 16).
_QUINTIC_PEAK = 10.0 / math.sqrt(3.0)

_FORMAT_VERSION = 1
_REQUIREMENT_ORDER = ("v_max", "max_gain", "max_frequency", "min_damping", "decay_rate")
_TIGHTEN = {"CLARABEL": 1e-6, "SCS": 1e-4}
_MARGIN = {"CLARABEL": 1e-7, "SCS": 1e-5}
_SCS_OPTIONS = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 5000}
_CHECK_RTOL = 1e-9


# ---------------------------------------------------------------------- validation
def _positive(name, value, *, allow_none=True, allow_inf=False):
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{name} is required: a number > 0")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {value!r}") from None
    if math.isnan(value) or value <= 0 or (math.isinf(value) and not allow_inf):
        allowed = "> 0 (np.inf for no limit)" if allow_inf else "> 0 and finite"
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return value


def _nonnegative(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number >= 0, got {value!r}") from None
    if not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be >= 0 and finite, got {value!r}")
    return value


def _damping(name, value):
    if value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number with 0 < {name} < 1, got {value!r}") from None
    if not 0.0 < value < 1.0:
        raise ValueError(f"{name} must satisfy 0 < {name} < 1, got {value!r}")
    return value


def _solver_name(solver):
    name = str(solver).upper()
    if name not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    return name


def _objective(objective, allowed=OBJECTIVES):
    if objective not in allowed:
        raise ValueError(f"objective must be one of {allowed}, got {objective!r}")
    return objective


# ------------------------------------------------------------------ model access
def _fast_system(model):
    fast = getattr(model, "fast", None)
    if not isinstance(fast, control.StateSpace):
        raise ValueError(
            "model must be the result of smartbeam.split(arm) (with a control.StateSpace "
            f"'fast' attribute), got {type(model).__name__}"
        )
    return fast


def _column(sys, name):
    idx = sys.find_input(name)
    if idx is None:
        raise ValueError(f"the fast model has no input {name!r} (inputs: {sys.input_labels})")
    return np.asarray(sys.B, dtype=float)[:, [idx]]


def _arm_limit(model, field):
    params = getattr(getattr(model, "arm", None), "params", None)
    value = getattr(params, field, None)
    return None if value is None else float(value)


def _slowest_fast_frequency(model):
    """Smallest modulus of the fast subsystem's open-loop eigenvalues [rad/s]."""
    value = getattr(model, "slowest_fast_frequency", None)
    if value is not None:
        return float(value)
    eig = np.linalg.eigvals(np.asarray(_fast_system(model).A, dtype=float))
    return float(np.min(np.abs(eig)))


def _separation(model, bandwidth):
    """Separation of a slow frequency from the fast subsystem.

    Returns (ratio, threshold, omega_fast, verdict, report). Uses the model's
    ``separation_report`` when it has one (which raises SplitError if the
    bandwidth reaches the fast time scale).
    """
    omega_fast = _slowest_fast_frequency(model)
    ratio = bandwidth / omega_fast
    try:
        from ..model.timescale import SEPARATION_THRESHOLDS
        threshold = float(SEPARATION_THRESHOLDS["ratio"][0])
    except (ImportError, KeyError, TypeError):  # pragma: no cover - stand-in models
        threshold = SEPARATION_THRESHOLD
    report_fn = getattr(model, "separation_report", None)
    if ratio >= 1.0:
        raise SplitError(
            f"bandwidth {bandwidth:.4g} rad/s reaches the slowest fast frequency "
            f"{omega_fast:.4g} rad/s: the two-time-scale split does not hold; lower the "
            f"bandwidth well below it (ratio < {threshold})")
    if callable(report_fn):
        report = report_fn(bandwidth)
        verdict = getattr(report, "verdict", None)
        ratio = float(getattr(report, "ratio", ratio))
    else:
        report = None
        verdict = "holds" if ratio <= threshold else "marginal"
    return ratio, threshold, omega_fast, verdict, report


def _quintic_peak_acceleration(theta_f, t_f, theta_0=0.0):
    """Peak |acceleration| of the quintic rest-to-rest profile of paper eq. (16) [rad/s^2]."""
    return _QUINTIC_PEAK * abs(theta_f - theta_0) / t_f**2


def maneuver_initial_set(model, *, theta_f_deg=60.0, t_f=2.0, torque=None, shape="segment"):
    """Default initial set of the fast loop: the quasi-steady deflection of a maneuver.

    Under a hub torque ``tau`` the flexible coordinates settle at the
    quasi-steady deflection ``z_s = H_qq^-1 H_qt tau`` (paper eq. 9). If the
    torque jumps by ``-tau`` (a release, or the slow loop switching) the fast
    state starts from ``z_f = -z_s`` with ``eps dz_f/dt = 0``. The default set
    is the segment between ``+z_s`` and ``-z_s`` (zero rates) for the peak
    torque of the paper's maneuver ``tau = M_tt * max|theta_d''|`` (quintic of
    eq. 16, 60 deg in 2 s: about 0.44 N m for the paper's arm): every torque
    jump of at most that size. It is conservative: a smooth maneuver excites
    much less than a sudden jump. ``shape='box'`` gives the box
    ``|z_f,i| <= |z_s,i|``, robust to errors in the deflection's shape but with
    ``2 ** (n_modes - 1)`` LMIs (slow beyond 4 modes).

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`; its fast model must have the
        input ``tau_f``.
    theta_f_deg : float, optional
        Maneuver angle [deg].
    t_f : float, optional
        Maneuver duration [s].
    torque : float, optional
        Torque [N m] whose quasi-steady deflection bounds the set; overrides
        the maneuver.
    shape : {'segment', 'box'}, optional
        ``'segment'`` (default): the two vertices ``+-z_s``; ``'box'``: all
        ``2 ** n_modes`` sign combinations of the amplitudes ``|z_s,i|``.

    Returns
    -------
    ndarray, shape (2 n_modes, 2) or (2 n_modes, 2 ** n_modes)
        The vertices, as columns (fast-state order of ``model.fast``).

    Raises
    ------
    ValueError
        If an argument is out of range.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> maneuver_initial_set(model).shape
    (4, 2)
    >>> maneuver_initial_set(model, shape="box").shape
    (4, 4)
    """
    fast = _fast_system(model)
    _nonnegative("theta_f_deg", theta_f_deg)
    t_f = _positive("t_f", t_f, allow_none=False)
    if torque is None:
        inertia = _positive("model.slow_inertia", getattr(model, "slow_inertia", None),
                            allow_none=False)
        torque = inertia * _quintic_peak_acceleration(math.radians(theta_f_deg), t_f)
    torque = _nonnegative("torque", torque)
    a = np.asarray(fast.A, dtype=float)
    n2 = a.shape[0]
    n = n2 // 2
    per_torque = -np.linalg.solve(a, _column(fast, "tau_f")[:, 0])
    if shape == "segment":
        z = per_torque[:n] * torque
        return np.vstack([np.column_stack([z, -z]), np.zeros((n, 2))])
    if shape != "box":
        raise ValueError(f"shape must be 'box' or 'segment', got {shape!r}")
    amplitude = np.abs(per_torque[:n]) * torque
    signs = np.array(list(itertools.product((1.0, -1.0), repeat=n))).T  # (n, 2^n)
    return np.vstack([signs * amplitude[:, None], np.zeros((n, signs.shape[1]))])


def _vertices(initial_set, n_states):
    """Initial set -> (vertices as columns or None, ellipsoid matrix or None)."""
    if isinstance(initial_set, dict):
        if set(initial_set) != {"ellipsoid"}:
            raise ValueError("a dict initial_set must be {'ellipsoid': Q} (the set x' Q^-1 x <= 1)")
        q = np.asarray(initial_set["ellipsoid"], dtype=float)
        if q.shape != (n_states, n_states) or not np.all(np.isfinite(q)):
            raise ValueError(f"initial_set['ellipsoid'] must be a finite {n_states}x{n_states} "
                             f"matrix, got shape {q.shape}")
        q = 0.5 * (q + q.T)
        if np.min(np.linalg.eigvalsh(q)) < -1e-12 * max(1.0, np.max(np.abs(q))):
            raise ValueError("initial_set['ellipsoid'] must be positive semidefinite")
        return None, q
    if isinstance(initial_set, (list, tuple)):
        v = np.column_stack([np.asarray(x, dtype=float).ravel() for x in initial_set])
    else:
        v = np.asarray(initial_set, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        elif v.ndim == 2 and v.shape[0] != n_states and v.shape[1] == n_states:
            v = v.T
    if v.ndim != 2 or v.shape[0] != n_states or v.shape[1] == 0 or not np.all(np.isfinite(v)):
        raise ValueError(f"initial_set must be vertices of length {n_states} (a list of vectors "
                         f"or a matrix of columns) or {{'ellipsoid': Q}}, got shape {v.shape}")
    return v, None


def _symmetric_representatives(v):
    """Drop vertices whose negative is already present (the ellipsoid is symmetric)."""
    keep = []
    for j in range(v.shape[1]):
        x = v[:, j]
        if not np.any(x):
            continue
        if any(np.allclose(x, -v[:, k]) or np.allclose(x, v[:, k]) for k in keep):
            continue
        keep.append(j)
    return v[:, keep]


# ----------------------------------------------------------------------- scaling
def _real_modal_basis(a):
    """Real modal basis T (columns) with A T = T blockdiag(...) or None if ill-conditioned.

    Each complex pair contributes [Re v, Im v] with the phase chosen so the two
    columns are orthogonal; in that basis the mode is the block [[s, w], [-w, s]].
    """
    ev, vec = np.linalg.eig(a)
    n = a.shape[0]
    used = np.zeros(n, dtype=bool)
    cols, sizes = [], []
    for i in np.argsort(np.abs(ev), kind="stable"):
        if used[i]:
            continue
        lam = ev[i]
        if abs(lam.imag) > 1e-10 * max(1.0, abs(lam)):
            cand = [j for j in range(n) if not used[j] and j != i]
            if not cand:
                return None
            j = min(cand, key=lambda k: abs(ev[k] - np.conj(lam)))
            used[[i, j]] = True
            v = vec[:, i] if lam.imag > 0 else vec[:, j]
            p, q = v.real, v.imag
            phi = 0.5 * math.atan2(-2.0 * (p @ q), p @ p - q @ q)
            v = v * np.exp(1j * phi)
            cols += [v.real, v.imag]
            sizes.append(2)
        else:
            used[i] = True
            cols.append(vec[:, i].real)
            sizes.append(1)
    t = np.column_stack(cols)
    if not np.all(np.isfinite(t)) or np.linalg.cond(t) > 1e10:
        return None
    return t, sizes


def _mode_weights(t_inv, sizes, data, floor):
    """Per-state weights: each mode's largest 2-norm in the columns of t_inv @ data."""
    eta = t_inv @ data
    amps, k = [], 0
    for s in sizes:
        amps.append(float(np.max(np.linalg.norm(eta[k:k + s], axis=0))))
        k += s
    amps = np.asarray(amps)
    top = np.max(amps)
    if not top > 0:
        return np.ones(t_inv.shape[0])
    amps = np.maximum(amps, floor * top)
    return np.repeat(amps, sizes)


@dataclasses.dataclass(frozen=True)
class _Scaled:
    """A linear design problem in scaled coordinates.

    Physical state x = T x_s, physical time t = t_s / omega, physical input
    u = u_ref u_s. ``gain_map`` G gives the physical gain as u_ref * K_s @ G.
    For an observer (dual problem) x_s is the scaled error and G = T'.
    """

    a: np.ndarray
    b: np.ndarray
    t: np.ndarray
    t_inv: np.ndarray
    omega: float
    u_ref: float
    gain_map: np.ndarray
    gain_map_inv: np.ndarray
    vertices: np.ndarray | None = None
    ellipsoid: np.ndarray | None = None


def _scale_feedback(a, b, vertices, ellipsoid, u_ref):
    """Scaled data of a state-feedback problem (x' = A x + B u)."""
    basis = _real_modal_basis(a)
    eig = np.abs(np.linalg.eigvals(a))
    nonzero = eig[eig > 1e-9 * max(1.0, eig.max(initial=0.0))]
    omega = float(nonzero.min()) if nonzero.size else 1.0
    if basis is None:
        t = np.eye(a.shape[0])
        t_inv = t
    else:
        t, sizes = basis
        t_inv = np.linalg.inv(t)
        if vertices is not None:
            data = vertices
        elif ellipsoid is not None:
            data = np.linalg.cholesky(ellipsoid + 1e-12 * np.trace(ellipsoid) * np.eye(len(a)))
        else:
            data = b
        # Mode weights: geometric mean of the mode's largest amplitude in the initial set
        # (floored at 5 % of the largest) and of its actuator authority |T_i^-1 B|
        # (rescaled to the same largest value). Scaling by the amplitudes alone makes
        # the weakly excited high modes' columns of B huge; by the authority alone, the
        # initial set's spread huge; the geometric mean halves both spreads (in decades),
        # which keeps Clarabel accurate up to 6 modes and keeps min_gain from spending
        # gain on the high modes.
        w_set = _mode_weights(t_inv, sizes, data, floor=0.05)
        w_b = _mode_weights(t_inv, sizes, b, floor=1e-6)
        w = np.sqrt(w_set * w_b * (np.max(w_set) / np.max(w_b)))
        t = t * w[None, :]
        t_inv = t_inv / w[:, None]
    v_s = None if vertices is None else t_inv @ vertices
    e_s = None if ellipsoid is None else t_inv @ ellipsoid @ t_inv.T
    if basis is None and v_s is not None:
        s = float(np.max(np.abs(v_s)))
        if s > 0:
            t, t_inv, v_s = t * s, t_inv / s, v_s / s
            e_s = None if e_s is None else e_s / s**2
    a_s = t_inv @ a @ t / omega
    b_s = t_inv @ b * (u_ref / omega)
    return _Scaled(a=a_s, b=b_s, t=t, t_inv=t_inv, omega=omega, u_ref=u_ref,
                   gain_map=t_inv, gain_map_inv=t, vertices=v_s, ellipsoid=e_s)


def _scale_observer(a, c, omega_hint):
    """Scaled data of the dual problem (A', C') of an observer design."""
    basis = _real_modal_basis(a)
    eig = np.abs(np.linalg.eigvals(a))
    nonzero = eig[eig > 1e-9 * max(1.0, eig.max(initial=0.0))]
    omega = float(nonzero.min()) if nonzero.size else float(omega_hint)
    if basis is None:
        t = np.eye(a.shape[0])
        t_inv = t
    else:
        t, sizes = basis
        t_inv = np.linalg.inv(t)
        w = _mode_weights(t.T, sizes, c.T, floor=1e-3)  # |C T_i| per mode
        t = t / w[None, :]
        t_inv = t_inv * w[:, None]
    a_s = t_inv @ a @ t / omega
    c_s = c @ t
    # Dual feedback problem x' = A_s' x + C_s' u with gain K_s = L_s' (error dynamics
    # A_s - L_s C_s in scaled time); the physical gain is L = omega T L_s, i.e.
    # L' = omega K_s T'.
    return _Scaled(a=a_s.T, b=c_s.T, t=t, t_inv=t_inv, omega=omega, u_ref=omega,
                   gain_map=t.T, gain_map_inv=t_inv.T)


# ------------------------------------------------------------------ LMI problems
@dataclasses.dataclass(frozen=True)
class _Outcome:
    status: str
    x: np.ndarray | None
    y: np.ndarray | None
    value: float | None
    solver: str
    solve_time: float
    compile_time: float
    wall_time: float
    iterations: int | None

    @property
    def ok(self):
        return self.status in ("optimal", "optimal_inaccurate") and self.x is not None


class _LMIProblem:
    """One cvxpy problem of a given structure; its numbers are cvxpy Parameters."""

    def __init__(self, scaled: _Scaled, *, cone, disc, voltage, gain, objective, use_set):
        a, b = scaled.a, scaled.b
        n, m = b.shape
        eye, eye2 = np.eye(n), np.eye(2 * n)
        x = cp.Variable((n, n), symmetric=True, name="X")
        y = cp.Variable((m, n), name="Y")
        par = {
            "alpha": cp.Parameter(nonneg=True, value=0.0, name="alpha"),
            "margin": cp.Parameter(nonneg=True, value=1e-7, name="margin"),
        }
        ax = a @ x + b @ y
        h = ax + ax.T
        mg = par["margin"]
        cons = [x >> mg * eye, h + 2 * par["alpha"] * x << -mg * eye]
        if cone:
            par["sin"] = cp.Parameter(nonneg=True, value=1.0, name="sin")
            par["cos"] = cp.Parameter(nonneg=True, value=0.0, name="cos")
            s = ax - ax.T
            cons.append(cp.bmat([[par["sin"] * h, par["cos"] * s],
                                 [-par["cos"] * s, par["sin"] * h]]) << -mg * eye2)
        if disc:
            par["radius"] = cp.Parameter(pos=True, value=1.0, name="radius")
            cons.append(cp.bmat([[-par["radius"] * x, ax], [ax.T, -par["radius"] * x]])
                        << -mg * eye2)
        homogeneous = True
        if use_set and scaled.vertices is not None:
            for v in _symmetric_representatives(scaled.vertices).T:
                cons.append(cp.bmat([[np.ones((1, 1)), v[None, :]], [v[:, None], x]]) >> 0)
            homogeneous = False
        if use_set and scaled.ellipsoid is not None:
            cons.append(x >> scaled.ellipsoid)
            homogeneous = False
        value = cp.Constant(0.0)
        if voltage:
            par["v2"] = cp.Parameter(pos=True, value=1.0, name="v2")
        if objective == "min_voltage":
            t_var = cp.Variable(nonneg=True, name="t")
            cons.append(cp.bmat([[x, y.T], [y, t_var * np.eye(m)]]) >> 0)
            if voltage:
                cons.append(t_var <= par["v2"])
            value = t_var
        elif voltage:
            cons.append(cp.bmat([[x, y.T], [y, par["v2"] * np.eye(m)]]) >> 0)
        if gain:
            # Physical X_p = G^-1 X G^-T >= nu I and K_p X_p K_p' <= g^2 nu I give
            # ||K_p|| <= g. With W = G G' (normalised to unit norm, nu absorbs it):
            # X >= nu W and [[X, Y'], [Y, g2 nu I]] >= 0, g2 = (g / u_ref)^2 / ||G G'||.
            par["g2"] = cp.Parameter(pos=True, value=1.0, name="g2")
            nu = cp.Variable(nonneg=True, name="nu")
            w = scaled.gain_map @ scaled.gain_map.T
            w = 0.5 * (w + w.T) / self.gain_weight(scaled)
            cons.append(x >> nu * w)
            cons.append(cp.bmat([[x, y.T], [y, par["g2"] * nu * np.eye(m)]]) >> 0)
        if objective == "min_gain":
            # K X K' <= kappa and X >= beta I give ||K_s||^2 <= kappa / beta.
            par["beta"] = cp.Parameter(nonneg=True, value=1.0, name="beta")
            kappa = cp.Variable(nonneg=True, name="kappa")
            cons.append(cp.bmat([[x, y.T], [y, kappa * np.eye(m)]]) >> 0)
            cons.append(x >> par["beta"] * eye)
            value = kappa
        elif homogeneous and objective != "min_voltage":
            cons.append(x >> eye)  # fixes the scale of a homogeneous problem
        self.problem = cp.Problem(cp.Minimize(value), cons)
        self.x, self.y, self.par = x, y, par
        self.homogeneous = homogeneous

    @staticmethod
    def gain_weight(scaled):
        """Norm of G G' used to normalise the gain-bound LMI."""
        return float(np.linalg.norm(scaled.gain_map @ scaled.gain_map.T, 2))

    def solve(self, values, solver):
        for key, val in values.items():
            if key in self.par:
                self.par[key].value = val
        opts = dict(_SCS_OPTIONS) if solver == "SCS" else {}
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # inaccurate: judged by check()
                self.problem.solve(solver=solver, **opts)
            status = self.problem.status
        except cp.error.SolverError:
            status = "solver_error"
        wall = time.perf_counter() - t0
        stats = self.problem.solver_stats if status != "solver_error" else None
        ok = status in ("optimal", "optimal_inaccurate") and self.x.value is not None
        return _Outcome(
            status=status,
            x=np.array(self.x.value) if ok else None,
            y=np.array(self.y.value) if ok else None,
            value=float(self.problem.value) if ok else None,
            solver=solver,
            solve_time=float(stats.solve_time) if stats and stats.solve_time else float("nan"),
            compile_time=float(self.problem.compilation_time or 0.0),
            wall_time=wall,
            iterations=int(stats.num_iters) if stats and stats.num_iters is not None else None,
        )


def _closed_loop_metrics(poles):
    poles = np.asarray(poles, dtype=complex)
    mod = np.abs(poles)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(mod > 0, -poles.real / np.where(mod > 0, mod, 1.0), 1.0)
    return {
        "decay_rate": float(-np.max(poles.real)),
        "min_damping": float(np.min(zeta)),
        "max_frequency": float(np.max(mod)),
    }


class _RegionEngine:
    """Builds (once per structure), solves, checks and diagnoses region designs."""

    def __init__(self, scaled: _Scaled, a_phys, b_phys, *, kind):
        self.scaled = scaled
        self.a_phys = np.asarray(a_phys, dtype=float)
        self.b_phys = np.asarray(b_phys, dtype=float)
        self.kind = kind  # 'feedback' or 'observer'
        self._problems = {}
        self.n_builds = 0
        self.n_solves = 0

    # -- problems
    def problem(self, spec, objective):
        key = (spec.get("min_damping") is not None, spec.get("max_frequency") is not None,
               spec.get("v_max") is not None,
               spec.get("max_gain") is not None, objective,
               spec.get("v_max") is not None or objective == "min_voltage")
        if key not in self._problems:
            cone, disc, voltage, gain, obj, use_set = key
            self._problems[key] = _LMIProblem(self.scaled, cone=cone, disc=disc, voltage=voltage,
                                              gain=gain, objective=obj, use_set=use_set)
            self.n_builds += 1
        return self._problems[key]

    def values(self, spec, solver, beta=1.0, tighten=1.0):
        s = self.scaled
        tau = _TIGHTEN[solver] * tighten
        out = {"margin": _MARGIN[solver] * tighten, "beta": beta}
        alpha = spec.get("decay_rate") or 0.0
        out["alpha"] = alpha * (1.0 + tau) / s.omega
        if spec.get("min_damping") is not None:
            zeta = min(spec["min_damping"] + tau, 1.0 - 1e-9)
            theta = math.acos(zeta)
            out["sin"], out["cos"] = math.sin(theta), math.cos(theta)
        if spec.get("max_frequency") is not None:
            out["radius"] = spec["max_frequency"] * (1.0 - tau) / s.omega
        if spec.get("v_max") is not None:
            out["v2"] = (spec["v_max"] * (1.0 - tau) / s.u_ref) ** 2
        if spec.get("max_gain") is not None:
            out["g2"] = (spec["max_gain"] * (1.0 - tau) / s.u_ref) ** 2 \
                / _LMIProblem.gain_weight(s)
        return out

    def solve(self, spec, objective, solver, *, beta=1.0, tighten=1.0):
        """One solver call with the margins of ``solver`` times ``tighten``."""
        prob = self.problem(spec, objective)
        out = prob.solve(self.values(spec, solver, beta, tighten), solver)
        self.n_solves += 1
        return out

    # -- answers
    def gain(self, out):
        """Physical gain K (u = -K x) from a scaled solution."""
        s = self.scaled
        k_s = -np.linalg.solve(out.x.T, out.y.T).T  # Y X^-1 with X symmetric
        return s.u_ref * k_s @ s.gain_map

    def check(self, out, spec):
        """Independent numpy check; returns (achieved, list of violations)."""
        s = self.scaled
        k = self.gain(out)
        poles = np.linalg.eigvals(self.a_phys - self.b_phys @ k)
        ach = _closed_loop_metrics(poles)
        bad = []
        tol_f = _CHECK_RTOL * max(s.omega, ach["max_frequency"])
        if spec.get("decay_rate") is not None and ach["decay_rate"] < spec["decay_rate"] - tol_f:
            bad.append(f"decay rate {ach['decay_rate']:.6g} < {spec['decay_rate']:.6g}")
        if ach["decay_rate"] <= 0:
            bad.append(f"closed loop not stable (decay rate {ach['decay_rate']:.3g})")
        if spec.get("min_damping") is not None and \
                ach["min_damping"] < spec["min_damping"] - _CHECK_RTOL:
            bad.append(f"damping {ach['min_damping']:.6g} < {spec['min_damping']:.6g}")
        if spec.get("max_frequency") is not None and \
                ach["max_frequency"] > spec["max_frequency"] + tol_f:
            bad.append(f"|pole| {ach['max_frequency']:.6g} > {spec['max_frequency']:.6g}")
        ach["gain_norm"] = float(np.linalg.norm(k, 2))
        if spec.get("max_gain") is not None and \
                ach["gain_norm"] > spec["max_gain"] * (1 + 1e-7):
            bad.append(f"gain norm {ach['gain_norm']:.6g} > {spec['max_gain']:.6g}")
        x = 0.5 * (out.x + out.x.T)
        if np.min(np.linalg.eigvalsh(x)) <= 0:
            bad.append("certificate X is not positive definite")
            return ach, bad
        k_s = k @ s.gain_map_inv / s.u_ref
        a_cl = s.a - s.b @ k_s
        lyap = a_cl @ x + x @ a_cl.T + 2 * (spec.get("decay_rate") or 0.0) / s.omega * x
        if np.max(np.linalg.eigvalsh(0.5 * (lyap + lyap.T))) > 1e-8 * np.linalg.norm(lyap, 2):
            bad.append("Lyapunov inequality of the certificate fails")
        if self.kind == "feedback":
            # Any multiple c X of the certificate is invariant too: the smallest one that
            # contains the initial set gives the (valid, tightest) peak-voltage bound.
            scale = None
            if s.vertices is not None:
                vs = _symmetric_representatives(s.vertices)
                scale = float(np.max(np.sum(vs * np.linalg.solve(x, vs), axis=0)))
            elif s.ellipsoid is not None:
                l_chol = np.linalg.cholesky(x)
                m_e = np.linalg.solve(l_chol, np.linalg.solve(l_chol, s.ellipsoid).T)
                scale = float(np.max(np.linalg.eigvalsh(0.5 * (m_e + m_e.T))))
            if scale is not None:
                kxk = float(np.max(np.linalg.eigvalsh(k_s @ x @ k_s.T)))
                peak = s.u_ref * math.sqrt(max(scale * kxk, 0.0))
                ach["peak_voltage_bound"] = peak
                ach["initial_voltage_max"] = float(np.max(np.abs(
                    k @ (s.t @ s.vertices)))) if s.vertices is not None else float("nan")
                if spec.get("v_max") is not None and peak > spec["v_max"] * (1 + 1e-7):
                    bad.append(f"peak-voltage bound {peak:.6g} V > v_max {spec['v_max']:.6g} V")
        return ach, bad

    def solve_checked(self, spec, objective, solver, *, beta=1.0):
        """Solve and check independently -> (outcome, fallback, achieved or None).

        An answer (optimal or almost optimal) that fails the check is re-solved
        with 100 times larger margins, then with SCS; a numerical failure of
        Clarabel goes to SCS. An infeasibility certificate of the first solve is
        final. If every attempt returns an answer that fails the check,
        DesignInfeasibleError (status 'verification_failed') is raised.
        """
        first = self.solve(spec, objective, solver, beta=beta)
        bad = None
        if first.ok:
            ach, bad = self.check(first, spec)
            if not bad:
                return first, False, ach
            retries = [(solver, 100.0)] + ([("SCS", 1.0)] if solver == "CLARABEL" else [])
        elif first.status == "infeasible" or solver != "CLARABEL":
            return first, False, None
        else:  # Clarabel failed numerically
            retries = [("SCS", 1.0)]
        out = first
        for sv, tight in retries:
            out = self.solve(spec, objective, sv, beta=beta, tighten=tight)
            if out.ok:
                ach, bad_now = self.check(out, spec)
                if not bad_now:
                    return out, sv != solver, ach
                bad = bad_now
        if bad:
            raise _infeasible(
                "the solver's answer failed the independent check (" + "; ".join(bad)
                + "); the specification is at the edge of feasibility or badly conditioned: "
                  "relax it slightly or try solver='SCS'",
                None, "verification_failed", {})
        return out, out.solver != solver, None

    def feasible(self, spec, solver):
        """(True, outcome) if a checked feasible answer exists; answers at the very edge
        that fail the independent check count as infeasible."""
        try:
            out, _, ach = self.solve_checked(spec, "feasibility", solver)
        except DesignInfeasibleError as err:
            if err.status != "verification_failed":
                raise
            return False, _failed(solver)
        return ach is not None, out

    def attempt(self, spec, objective, solver, *, beta=1.0):
        """solve_checked, with a failed independent check reported as no answer."""
        try:
            return self.solve_checked(spec, objective, solver, beta=beta)
        except DesignInfeasibleError as err:
            if err.status != "verification_failed":
                raise
            return _failed(solver), False, None

    # -- searches
    def bisect(self, spec, name, lo, hi, solver, *, increasing_ok, rtol=1e-3, max_iter=60):
        """Bisection on requirement ``name``.

        ``increasing_ok``: True if feasibility holds for values >= the threshold
        (radius, voltage, gain); False if it holds for values <= it (decay, damping).
        ``lo`` and ``hi`` bracket the threshold: the infeasible end and the feasible end
        are swapped according to ``increasing_ok``. Returns (feasible_value, outcome).
        """
        good, bad = (hi, lo) if increasing_ok else (lo, hi)
        s = dict(spec)
        s[name] = good
        ok, best = self.feasible(s, solver)
        if not ok:
            return None, None
        for _ in range(max_iter):
            if abs(good - bad) <= rtol * max(abs(good), abs(bad), 1e-12):
                break
            mid = 0.5 * (good + bad)
            s[name] = mid
            ok, out = self.feasible(s, solver)
            if ok:
                good, best = mid, out
            else:
                bad = mid
        return good, best

    def limit(self, spec, name, solver):
        """Best value of requirement ``name`` that the other requirements allow."""
        s = {k: v for k, v in spec.items() if k != name}
        if name == "v_max":
            out, _, ach = self.attempt(s, "min_voltage", solver)
            if ach is None:
                return None
            return self.scaled.u_ref * math.sqrt(max(out.value, 0.0))
        if name == "decay_rate":
            value, _ = self.bisect(s, name, 0.0, spec[name], solver, increasing_ok=False,
                                   rtol=1e-2)
            return value
        if name == "min_damping":
            value, _ = self.bisect(s, name, 1e-6, spec[name], solver, increasing_ok=False,
                                   rtol=1e-2)
            return value
        # max_frequency and max_gain: feasible above a threshold; find a feasible upper end.
        hi = spec[name]
        for _ in range(60):
            hi *= 2.0
            s[name] = hi
            if self.feasible(s, solver)[0]:
                value, _ = self.bisect(s, name, spec[name], hi, solver, increasing_ok=True,
                                       rtol=1e-2)
                return value
        return None

    def diagnose(self, spec, solver, status, what):
        """Raise DesignInfeasibleError naming the requirement(s) to relax."""
        present = [n for n in _REQUIREMENT_ORDER if spec.get(n) is not None]
        units = {"v_max": "V", "max_gain": "", "max_frequency": "rad/s",
                 "min_damping": "", "decay_rate": "1/s"}
        verbs = {"v_max": "raise v_max to at least", "max_gain": "raise max_gain to at least",
                 "max_frequency": "raise max_frequency to at least",
                 "min_damping": "lower min_damping to at most",
                 "decay_rate": "lower decay_rate to at most"}
        found = {}
        for name in present:
            rest = {k: v for k, v in spec.items() if k != name}
            if self.feasible(rest, solver)[0]:
                found[name] = self.limit(spec, name, solver)
        if found:
            requirement = next(n for n in present if n in found)
            parts = []
            for name in present:
                if name not in found:
                    continue
                val = found[name]
                if val is None:
                    parts.append(f"drop {name}")
                else:
                    bump = 1.0 + (0.02 if "raise" in verbs[name] else -0.02)
                    parts.append(f"{verbs[name]} {val * bump:.4g} {units[name]}".rstrip()
                                 + f" (now {spec[name]:.4g})")
            msg = (f"{what}: the specification {_spec_text(spec)} is infeasible (solver status "
                   f"{status!r}); '{requirement}' cannot be met together with the rest. "
                   f"Relaxing one requirement is enough: " + "; or ".join(parts) + ".")
            raise _infeasible(msg, requirement, status, found)
        msg = (f"{what}: the specification {_spec_text(spec)} is infeasible (solver status "
               f"{status!r}) and no single requirement can be relaxed to fix it: relax several "
               f"of {present} at once (e.g. a lower decay_rate and min_damping).")
        raise _infeasible(msg, None, status, {})


def _failed(solver):
    return _Outcome("verification_failed", None, None, None, solver, float("nan"), 0.0, 0.0,
                    None)


def _infeasible(message, requirement, status, relaxations):
    """DesignInfeasibleError naming the requirement and the relaxations that fix it."""
    return DesignInfeasibleError(message, requirement=requirement, status=status,
                                 relaxations=relaxations)


def _spec_text(spec):
    items = [f"{k}={v:.4g}" for k, v in spec.items() if v is not None]
    return "{" + ", ".join(items) + "}"


def _region_spec(decay_rate, min_damping, max_frequency):
    spec = {
        "decay_rate": _positive("decay_rate", decay_rate),
        "min_damping": _damping("min_damping", min_damping),
        "max_frequency": _positive("max_frequency", max_frequency),
    }
    if spec["decay_rate"] is not None and spec["max_frequency"] is not None \
            and spec["decay_rate"] >= spec["max_frequency"]:
        raise _infeasible(
            f"the pole region is empty: decay_rate={spec['decay_rate']:.4g} 1/s must be smaller "
            f"than max_frequency={spec['max_frequency']:.4g} rad/s; raise max_frequency or "
            "lower decay_rate", "max_frequency", "empty_region",
            {"max_frequency": None, "decay_rate": None})
    return spec


def _run_design(engine, spec, objective, solver, what):
    """Common solve path of the region designs -> (outcome, achieved, report)."""
    t0 = time.perf_counter()
    solves0 = engine.n_solves
    objective_used = objective
    if objective == "max_decay":
        if spec.get("v_max") is None and spec.get("max_gain") is None \
                and spec.get("max_frequency") is None:
            raise ValueError("objective='max_decay' needs a bound: give v_max, max_gain or "
                             "max_frequency (without one the decay rate is unbounded)")
        lo = spec.get("decay_rate") or 0.0
        s = dict(spec, decay_rate=lo if lo > 0 else None)
        ok, out = engine.feasible(s, solver)
        if not ok:
            engine.diagnose(spec, solver, out.status, what)
        s["decay_rate"] = lo
        if spec.get("max_frequency") is not None:
            hi = spec["max_frequency"]
        else:
            hi = max(2.0 * lo, engine.scaled.omega)
            for _ in range(40):
                s["decay_rate"] = hi
                if not engine.feasible(s, solver)[0]:
                    break
                lo, hi = hi, 2.0 * hi
            else:
                raise ValueError("objective='max_decay': the decay rate appears unbounded for "
                                 "these limits")
        best, _ = engine.bisect(s, "decay_rate", lo, hi, solver, increasing_ok=False,
                                rtol=1e-3)
        final = dict(spec, decay_rate=best if best and best > 0 else None)
        out, fallback, ach = engine.solve_checked(final, "feasibility", solver)
        spec = dict(spec, decay_rate=best)
    else:
        prob = engine.problem(spec, objective)
        # min_gain normalises X >= beta I (scaled), so that ||K_s||^2 <= kappa / beta.
        # A homogeneous problem (no initial set) loses nothing with beta = 1. With an
        # initial set the floor competes with the voltage limit: if beta = 1 is
        # infeasible, beta = 1e-2 is tried, then the plain feasibility problem decides.
        out, fallback, ach = engine.attempt(spec, objective, solver, beta=1.0)
        if ach is None and objective == "min_gain" and not prob.homogeneous:
            out, fallback, ach = engine.attempt(spec, objective, solver, beta=1e-2)
        if ach is None and objective == "min_gain":
            out, fallback, ach = engine.attempt(spec, "feasibility", solver)
            objective_used = "feasibility"
        if ach is None:
            engine.diagnose(spec, solver, out.status, what)
    report = {
        "solver": out.solver,
        "status": out.status,
        "fallback": bool(fallback),
        "solve_time": out.solve_time,
        "compile_time": out.compile_time,
        "design_time": time.perf_counter() - t0,
        "objective": objective_used,
        "objective_value": out.value,
        "iterations": out.iterations,
        "n_solves": engine.n_solves - solves0,
    }
    return out, ach, report, spec


# ----------------------------------------------------------------- serialisation
def _to_jsonable(value):
    if isinstance(value, np.ndarray):
        if np.iscomplexobj(value):
            return {"real": value.real.tolist(), "imag": value.imag.tolist()}
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, dict):
        return {str(k): _to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)  # 'inf' / 'nan': json has no literal for them
    return value


def _float_or_special(value):
    if isinstance(value, str) and value in ("inf", "-inf", "nan"):
        return float(value)
    return value


def _from_jsonable_dict(d):
    return {k: (_from_jsonable_dict(v) if isinstance(v, dict) else _float_or_special(v))
            for k, v in d.items()}


def _array(value, dtype=float):
    if isinstance(value, dict) and set(value) == {"real", "imag"}:
        return np.asarray(value["real"], dtype=float) + 1j * np.asarray(value["imag"], dtype=float)
    return np.asarray(value, dtype=dtype)


def _check_type(data, name):
    if not isinstance(data, dict) or data.get("type") != name:
        got = data.get("type") if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"expected a dict with type {name!r}, got {got!r}")


# ----------------------------------------------------------------- fast feedback
@dataclasses.dataclass(frozen=True, eq=False)
class FastFeedbackDesign:
    """A guaranteed state feedback of the fast subsystem, ``v_pa = -gain @ x_f``.

    Attributes
    ----------
    gain : ndarray, shape (1, 2 n)
        ``[K_p, K_d]`` [V per unit of z_f and of eps dz_f/dt].
    closed_loop_poles : ndarray of complex
        Eigenvalues of ``A - B gain`` (real time) [rad/s].
    achieved : dict
        Computed with numpy from the closed loop: ``decay_rate`` [1/s],
        ``min_damping``, ``max_frequency`` [rad/s] (largest |pole|),
        ``gain_norm`` (2-norm of ``gain``) and, when there is an initial set,
        ``peak_voltage_bound`` [V] (the guaranteed bound on |v_pa(t)|: the
        largest |v_pa| on the smallest multiple ``c X`` of the certificate that
        contains the initial set, itself an invariant ellipsoid) and
        ``initial_voltage_max`` [V] (largest |v_pa| at the vertices, t = 0).
    requirements : dict
        The specification (``None`` for absent requirements) and the objective.
    X : ndarray, shape (2 n, 2 n)
        Certificate: the invariant ellipsoid ``{x : x' X^-1 x <= 1}`` contains the
        initial set, and ``A_K X + X A_K' + 2 decay_rate X < 0``.
    Y : ndarray, shape (1, 2 n)
        ``Y = -gain @ X``.
    solver_report : dict
        ``solver``, ``status``, ``fallback`` (SCS used), ``solve_time`` [s, in
        the solver], ``compile_time`` [s, cvxpy], ``design_time`` [s, whole
        design], ``objective_value``, ``iterations``, ``n_solves``.
    state_labels : tuple of str
        Fast-state names, in the order of the gain's columns.
    initial_set : ndarray or None
        Vertices (columns) of the initial set used for the voltage limit.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> design = smartbeam.design_fast_feedback(model, decay_rate=2.0)
    >>> bool(design.achieved["decay_rate"] >= 2.0), design.gain.shape
    (True, (1, 4))
    """

    gain: np.ndarray
    closed_loop_poles: np.ndarray
    achieved: dict
    requirements: dict
    X: np.ndarray
    Y: np.ndarray
    solver_report: dict
    state_labels: tuple
    initial_set: np.ndarray | None = None

    @property
    def n_modes(self):
        """Number of flexible modes."""
        return self.gain.shape[1] // 2

    @property
    def K_p(self):
        """Gain on z_f [V per unit z_f], shape (1, n)."""
        return self.gain[:, : self.n_modes]

    @property
    def K_d(self):
        """Gain on eps dz_f/dt [V per unit], shape (1, n)."""
        return self.gain[:, self.n_modes:]

    @property
    def P(self):
        """Lyapunov matrix ``X^-1`` of the invariant ellipsoid ``x' P x <= 1``."""
        return np.linalg.inv(self.X)

    def closed_loop(self, model):
        """The fast loop closed by this gain, as a control.StateSpace (input tau_f, output v_ps).

        Parameters
        ----------
        model : TwoTimeScaleModel
            The model the gain was designed for.

        Returns
        -------
        control.StateSpace
            States as in ``model.fast``; outputs those of ``model.fast``
            (``v_ps``) and ``v_pa``.
        """
        fast = _fast_system(model)
        a = np.asarray(fast.A) - _column(fast, "v_pa") @ self.gain
        idx = fast.find_input("tau_f")
        b = np.asarray(fast.B)[:, [idx]] if idx is not None else np.zeros((a.shape[0], 1))
        c = np.vstack([np.asarray(fast.C), -self.gain])
        return control.ss(a, b, c, np.zeros((c.shape[0], 1)), inputs=["tau_f"],
                          outputs=[*fast.output_labels, "v_pa"],
                          states=list(fast.state_labels), name="fast_closed_loop")

    def to_dict(self):
        """Plain-python dict (JSON-serialisable) of the design."""
        return _to_jsonable({
            "type": "FastFeedbackDesign", "version": _FORMAT_VERSION,
            "gain": self.gain, "closed_loop_poles": self.closed_loop_poles,
            "achieved": self.achieved, "requirements": self.requirements,
            "X": self.X, "Y": self.Y, "solver_report": self.solver_report,
            "state_labels": list(self.state_labels), "initial_set": self.initial_set,
        })

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict`."""
        _check_type(data, "FastFeedbackDesign")
        init = data.get("initial_set")
        return cls(
            gain=_array(data["gain"]), closed_loop_poles=_array(data["closed_loop_poles"]),
            achieved=_from_jsonable_dict(data["achieved"]),
            requirements=_from_jsonable_dict(data["requirements"]),
            X=_array(data["X"]), Y=_array(data["Y"]),
            solver_report=_from_jsonable_dict(data["solver_report"]),
            state_labels=tuple(data["state_labels"]),
            initial_set=None if init is None else _array(init),
        )


class FastFeedbackProblem:
    """Reusable LMI design of the fast-loop PZT feedback.

    Built once per model and initial set; :meth:`design` re-solves with new
    requirement values through cvxpy Parameters, so the problem is not built or
    canonicalised again (a problem is built once for each combination of
    *present* requirements and objective).

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`.
    initial_set : array_like or dict, optional
        Initial fast states for the voltage limit: vertices of a polytope (a
        list of vectors, or a (2n, N) array of columns, or an (N, 2n) array of
        rows if N != 2n; state order of ``model.fast``), or ``{'ellipsoid': Q}``
        for ``{x : x' Q^-1 x <= 1}``. Default: :func:`maneuver_initial_set`.
    voltage_scale : float, optional
        Voltage unit of the scaled problem [V]; default the arm's
        ``voltage_limit`` (200 V), else 100 V.

    Attributes
    ----------
    n_builds : int
        Number of cvxpy problems built so far.
    n_solves : int
        Number of solver calls so far.

    See Also
    --------
    design_fast_feedback : one-shot design.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> problem = FastFeedbackProblem(model)
    >>> d1 = problem.design(decay_rate=1.0, min_damping=0.02)
    >>> d2 = problem.design(decay_rate=1.5, min_damping=0.02)
    >>> problem.n_builds, d2.achieved["decay_rate"] >= 1.5
    (1, True)
    """

    def __init__(self, model, *, initial_set=None, voltage_scale=None):
        fast = _fast_system(model)
        self.model = model
        self._a = np.asarray(fast.A, dtype=float)
        self._b = _column(fast, "v_pa")
        self.state_labels = tuple(fast.state_labels)
        n2 = self._a.shape[0]
        if initial_set is None:
            self.initial_set_kind = "maneuver"
            initial_set = maneuver_initial_set(model) if fast.find_input("tau_f") is not None \
                else None
        else:
            self.initial_set_kind = "user"
        if initial_set is None:
            self._vertices, self._ellipsoid = None, None
        else:
            self._vertices, self._ellipsoid = _vertices(initial_set, n2)
        if voltage_scale is None:
            voltage_scale = _arm_limit(model, "voltage_limit") or 100.0
        self.voltage_scale = _positive("voltage_scale", voltage_scale, allow_none=False)
        self._engine = _RegionEngine(
            _scale_feedback(self._a, self._b, self._vertices, self._ellipsoid, self.voltage_scale),
            self._a, self._b, kind="feedback")

    @property
    def n_builds(self):
        return self._engine.n_builds

    @property
    def n_solves(self):
        return self._engine.n_solves

    @property
    def initial_set(self):
        """Vertices (columns) of the initial set, or None (ellipsoid or no set)."""
        return None if self._vertices is None else self._vertices.copy()

    def design(self, *, decay_rate=None, min_damping=None, max_frequency=None, v_max=None,
               max_gain=None, objective="min_gain", solver="CLARABEL"):
        """Design the gain; see :func:`design_fast_feedback` for the parameters."""
        objective = _objective(objective)
        solver = _solver_name(solver)
        spec = _region_spec(decay_rate, min_damping, max_frequency)
        if v_max is None:
            v_max = _arm_limit(self.model, "voltage_limit")
        v_max = _positive("v_max", v_max, allow_inf=True)
        if v_max is not None and math.isinf(v_max):
            v_max = None
        if v_max is not None and self._vertices is None and self._ellipsoid is None:
            raise ValueError("v_max needs an initial_set (the model's fast subsystem has no "
                             "'tau_f' input for the default one); pass initial_set=...")
        if objective == "min_voltage" and self._vertices is None and self._ellipsoid is None:
            raise ValueError("objective='min_voltage' needs an initial_set")
        spec["v_max"] = v_max
        spec["max_gain"] = _positive("max_gain", max_gain)
        out, ach, report, spec = _run_design(self._engine, spec, objective, solver,
                                             "fast-loop feedback")
        engine = self._engine
        s = engine.scaled
        k = engine.gain(out)
        poles = np.linalg.eigvals(self._a - self._b @ k)
        x_phys = s.t @ (0.5 * (out.x + out.x.T)) @ s.t.T
        y_phys = -k @ x_phys
        requirements = dict(spec, objective=objective, initial_set=self.initial_set_kind)
        return FastFeedbackDesign(
            gain=k, closed_loop_poles=_sort_poles(poles), achieved=ach,
            requirements=requirements, X=0.5 * (x_phys + x_phys.T), Y=y_phys,
            solver_report=report, state_labels=self.state_labels,
            initial_set=self.initial_set,
        )


def _sort_poles(poles):
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, np.abs(poles)))]


def design_fast_feedback(model, *, decay_rate=None, min_damping=None, max_frequency=None,
                         v_max=None, initial_set=None, max_gain=None, objective="min_gain",
                         solver="CLARABEL"):
    """Design the fast-loop PZT feedback ``v_pa = -(K_p z_f + K_d eps dz_f/dt)`` by LMIs.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`.
    decay_rate : float, optional
        Minimum decay rate alpha > 0 [1/s]: every closed-loop pole has
        ``Re(s) <= -alpha``. Without it the closed loop is only required to be
        stable.
    min_damping : float, optional
        Minimum damping ratio, 0 < zeta < 1 (poles in the cone of half-angle
        ``acos(zeta)``).
    max_frequency : float, optional
        Maximum natural frequency r > 0 [rad/s] (poles in the disc ``|s| <= r``).
    v_max : float, optional
        PZT voltage limit [V]: ``|v_pa(t)| <= v_max`` for all t >= 0 from every
        initial fast state in ``initial_set``. Default: the arm's
        ``voltage_limit``; ``np.inf`` for no limit.
    initial_set : array_like or dict, optional
        See :class:`FastFeedbackProblem`; default :func:`maneuver_initial_set`.
    max_gain : float, optional
        Upper bound on ``||gain||_2`` in physical units (a sufficient LMI
        condition, conservative by a factor of about 1.7 for the paper's arm).
    objective : {'min_gain', 'min_voltage', 'max_decay', 'feasibility'}, optional
        ``'min_gain'`` (default) minimises the bound ``K X K'`` with ``X >= I``
        in the scaled coordinates (see :data:`OBJECTIVES`; if the floor
        ``X >= I`` conflicts with the voltage limit it is lowered to 1e-2, then
        dropped); ``'min_voltage'`` minimises the peak-voltage bound on the
        invariant ellipsoid; ``'max_decay'`` finds the largest decay rate the
        other requirements allow (bisection; ``decay_rate`` is then a lower
        bound). ``solver_report['objective']`` says which one was solved.
    solver : {'CLARABEL', 'SCS'}, optional
        Conic solver; SCS is also the automatic fallback if Clarabel fails
        numerically.

    Returns
    -------
    FastFeedbackDesign

    Raises
    ------
    ValueError
        If an argument is out of range.
    DesignInfeasibleError
        If the specification cannot be met. ``err.requirement`` names the
        requirement to relax first (limits before pole-region requirements),
        ``err.relaxations`` maps every requirement whose relaxation alone is
        enough to the value that would work, and the message says what to change.

    See Also
    --------
    FastFeedbackProblem : re-solve with changed requirements without rebuilding.
    design_fast_observer : the dual design for the fast observer.

    Notes
    -----
    The LMIs are listed in the module docstring. The achieved region is
    recomputed with numpy from ``A - B gain`` and checked against the
    specification before returning.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 3))
    >>> d = design_fast_feedback(model, decay_rate=1.0, min_damping=0.02, v_max=200.0)
    >>> d.achieved["decay_rate"] >= 1.0, d.achieved["peak_voltage_bound"] <= 200.0
    (True, True)
    """
    problem = FastFeedbackProblem(model, initial_set=initial_set)
    return problem.design(decay_rate=decay_rate, min_damping=min_damping,
                          max_frequency=max_frequency, v_max=v_max, max_gain=max_gain,
                          objective=objective, solver=solver)


# ------------------------------------------------------------------------ observers
@dataclasses.dataclass(frozen=True, eq=False)
class ObserverDesign:
    """Linear observer gain ``L`` with error dynamics ``e' = (A - L C) e``.

    Attributes
    ----------
    gain : ndarray, shape (n_states, n_outputs)
        L.
    error_poles : ndarray of complex
        Eigenvalues of ``A - L C`` [rad/s].
    achieved : dict
        ``decay_rate``, ``min_damping``, ``max_frequency``, ``gain_norm``
        (numpy, from ``A - L C``).
    requirements : dict
        The specification and objective.
    X : ndarray
        Certificate: ``(A - L C)' X + X (A - L C) + 2 decay_rate X < 0`` (X is
        the Lyapunov matrix of the error, V = e' X e).
    Y : ndarray
        ``Y = -L' X`` of the dual LMI.
    solver_report : dict
        As in :class:`FastFeedbackDesign`.
    state_labels, output_labels : tuple of str
        Names of the estimated states and of the outputs used.
    subsystem : str or None
        ``'slow'``, ``'fast'`` or None (a user system).

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> observer = smartbeam.design_slow_observer(model, decay_rate=40.0)
    >>> bool(max(observer.error_poles.real) <= -40.0 * (1 - 1e-6))
    True
    """

    gain: np.ndarray
    error_poles: np.ndarray
    achieved: dict
    requirements: dict
    X: np.ndarray
    Y: np.ndarray
    solver_report: dict
    state_labels: tuple
    output_labels: tuple
    subsystem: str | None = None

    def to_dict(self):
        """Plain-python dict (JSON-serialisable) of the design."""
        return _to_jsonable({
            "type": "ObserverDesign", "version": _FORMAT_VERSION,
            "gain": self.gain, "error_poles": self.error_poles, "achieved": self.achieved,
            "requirements": self.requirements, "X": self.X, "Y": self.Y,
            "solver_report": self.solver_report, "state_labels": list(self.state_labels),
            "output_labels": list(self.output_labels), "subsystem": self.subsystem,
        })

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict`."""
        _check_type(data, "ObserverDesign")
        return cls(
            gain=_array(data["gain"]), error_poles=_array(data["error_poles"]),
            achieved=_from_jsonable_dict(data["achieved"]),
            requirements=_from_jsonable_dict(data["requirements"]),
            X=_array(data["X"]), Y=_array(data["Y"]),
            solver_report=_from_jsonable_dict(data["solver_report"]),
            state_labels=tuple(data["state_labels"]),
            output_labels=tuple(data["output_labels"]), subsystem=data.get("subsystem"),
        )


def _observer_system(system_or_model, output):
    """-> (StateSpace, output row indices, subsystem name)."""
    if isinstance(system_or_model, control.StateSpace):
        sys, subsystem = system_or_model, None
    elif hasattr(system_or_model, "fast") and hasattr(system_or_model, "slow"):
        if output == "theta":
            sys, subsystem = system_or_model.slow, "slow"
        elif output == "v_ps":
            sys, subsystem = system_or_model.fast, "fast"
        else:
            raise ValueError("with a split model, output must be 'theta' (slow observer) or "
                             f"'v_ps' (fast observer), got {output!r}")
    else:
        raise ValueError("system_or_model must be a control.StateSpace or the result of "
                         f"smartbeam.split, got {type(system_or_model).__name__}")
    labels = list(sys.output_labels)
    if output is None:
        rows = list(range(len(labels)))
    else:
        names = [output] if isinstance(output, (str, int, np.integer)) else list(output)
        rows = []
        for o in names:
            if isinstance(o, (int, np.integer)) and 0 <= o < len(labels):
                rows.append(int(o))
            elif isinstance(o, str) and o in labels:
                rows.append(labels.index(o))
            else:
                raise ValueError(f"output {o!r} is not an output of the system {labels}")
    return sys, rows, subsystem


def design_observer_gains(system_or_model, *, decay_rate, min_damping=None, max_frequency=None,
                          output=None, max_gain=None, objective="min_gain", solver="CLARABEL"):
    """Observer gain L by the dual LMIs: the error dynamics ``A - L C`` meet a pole region.

    Parameters
    ----------
    system_or_model : control.StateSpace or TwoTimeScaleModel
        The system whose states are estimated; with a split model, ``output``
        picks the subsystem (``'theta'``: slow, ``'v_ps'``: fast).
    decay_rate : float
        Minimum decay rate of the estimation error [1/s], > 0.
    min_damping : float, optional
        Minimum damping ratio of the error poles, 0 < zeta < 1.
    max_frequency : float, optional
        Maximum |pole| of the error dynamics [rad/s], > decay_rate.
    output : str, int or list, optional
        Measured output(s) (names or indices); default all outputs.
    max_gain : float, optional
        Bound on ``||L||_2``.
    objective : {'min_gain', 'max_decay', 'feasibility'}, optional
        As in :func:`design_fast_feedback` (no voltage objective).
    solver : {'CLARABEL', 'SCS'}, optional
        Conic solver.

    Returns
    -------
    ObserverDesign

    Raises
    ------
    ValueError
        If an argument is out of range.
    DesignInfeasibleError
        If the region cannot be met (e.g. an unobservable mode outside it).

    See Also
    --------
    design_slow_observer, design_fast_observer

    Examples
    --------
    >>> import control
    >>> sys = control.ss([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    >>> obs = design_observer_gains(sys, decay_rate=5.0, min_damping=0.7)
    >>> obs.achieved["decay_rate"] >= 5.0, obs.gain.shape
    (True, (2, 1))
    """
    objective = _objective(objective, ("min_gain", "max_decay", "feasibility"))
    solver = _solver_name(solver)
    decay_rate = _positive("decay_rate", decay_rate, allow_none=False)
    spec = _region_spec(decay_rate, min_damping, max_frequency)
    spec["max_gain"] = _positive("max_gain", max_gain)
    sys, rows, subsystem = _observer_system(system_or_model, output)
    a = np.asarray(sys.A, dtype=float)
    c = np.asarray(sys.C, dtype=float)[rows]
    scaled = _scale_observer(a, c, omega_hint=decay_rate)
    engine = _RegionEngine(scaled, a.T, c.T, kind="observer")
    out, ach, report, spec = _run_design(engine, spec, objective, solver, "observer")
    gain = engine.gain(out).T  # L = K_dual'
    poles = np.linalg.eigvals(a - gain @ c)
    g = scaled.gain_map  # = T'
    x_phys = np.linalg.solve(g, np.linalg.solve(g, 0.5 * (out.x + out.x.T)).T)
    labels = list(sys.output_labels)
    return ObserverDesign(
        gain=gain, error_poles=_sort_poles(poles), achieved=ach,
        requirements=dict(spec, objective=objective), X=0.5 * (x_phys + x_phys.T),
        Y=-gain.T @ x_phys, solver_report=report, state_labels=tuple(sys.state_labels),
        output_labels=tuple(labels[r] for r in rows), subsystem=subsystem,
    )


def design_slow_observer(model, *, decay_rate, min_damping=None, max_frequency=None, **kwargs):
    """Linear part of the slow observer: theta_dot from theta (A = [[0, 1], [0, 0]], C = [1, 0]).

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`.
    decay_rate, min_damping, max_frequency
        Error-pole region, see :func:`design_observer_gains`.
    **kwargs
        ``max_gain``, ``objective``, ``solver`` of :func:`design_observer_gains`.

    Returns
    -------
    ObserverDesign
        ``gain`` has shape (2, 1): ``[l_theta, l_theta_dot]``.

    See Also
    --------
    design_observer_gains

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> design_slow_observer(model, decay_rate=10.0, min_damping=0.7).gain.shape
    (2, 1)
    """
    return design_observer_gains(model, decay_rate=decay_rate, min_damping=min_damping,
                                 max_frequency=max_frequency, output="theta", **kwargs)


def design_fast_observer(model, *, decay_rate, min_damping=None, max_frequency=None, **kwargs):
    """Linear part of the fast observer: z_f and eps dz_f/dt from v_ps (model.fast A, C).

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`.
    decay_rate, min_damping, max_frequency
        Error-pole region in real time, see :func:`design_observer_gains`.
    **kwargs
        ``max_gain``, ``objective``, ``solver`` of :func:`design_observer_gains`.

    Returns
    -------
    ObserverDesign
        ``gain`` has shape (2 n_modes, 1).

    See Also
    --------
    design_observer_gains

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> design_fast_observer(model, decay_rate=5.0, min_damping=0.05).gain.shape
    (4, 1)
    """
    return design_observer_gains(model, decay_rate=decay_rate, min_damping=min_damping,
                                 max_frequency=max_frequency, output="v_ps", **kwargs)


# ----------------------------------------------------------------------- slow loop
@dataclasses.dataclass(frozen=True)
class SlidingModeDesign:
    """Parameters of the slow-loop sliding-mode law (paper eqs. 11-13, corrected).

    ``sigma = slope * e + e_dot`` (e = theta - theta_d) and
    ``tau = inertia * (theta_d'' - slope * e_dot) - switching_gain * sat(sigma / boundary_layer)``.
    See :func:`design_sliding_surface` for the derivation.

    Attributes
    ----------
    slope : float
        lambda [rad/s].
    switching_gain : float
        k [N m].
    boundary_layer : float
        alpha [rad/s].
    reaching_rate : float
        eta [rad/s^2]: ``sigma dsigma/dt <= -eta |sigma|`` outside the layer.
    inertia : float
        Nominal M_theta_theta used by the law [kg m^2].
    disturbance_bound : float
        D [N m].
    inertia_uncertainty : float
        delta: the true inertia is in ``[(1 - delta), (1 + delta)] * inertia``.
    max_reference_acceleration : float
        A = max |theta_d''| [rad/s^2] for which the gain holds.
    max_error_rate : float
        E = max |e_dot| [rad/s] for which the gain holds.
    tracking_error_bound : float
        ``boundary_layer / slope`` [rad]: ultimate bound of |e| inside the layer.
    boundary_layer_pole : float
        Largest pole of the linear loop inside the layer,
        ``k / ((1 - delta) inertia alpha)`` [rad/s].
    peak_torque_bound : float
        ``inertia * (A + lambda E) + k`` [N m].
    separation_ratio : float
        slope / slowest fast frequency.
    separation_threshold : float
        Ratio above which the split is doubtful (SeparationWarning).
    slowest_fast_frequency : float
        [rad/s].
    separation_verdict : str
        Verdict of the model's separation report for ``slope`` ('holds',
        'marginal' or 'fails').

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> smc = smartbeam.design_sliding_surface(model, bandwidth=6.0, disturbance_bound=0.05)
    >>> smc.slope, bool(smc.switching_gain >= 0.05)
    (6.0, True)
    """

    slope: float
    switching_gain: float
    boundary_layer: float
    reaching_rate: float
    inertia: float
    disturbance_bound: float
    inertia_uncertainty: float
    max_reference_acceleration: float
    max_error_rate: float
    tracking_error_bound: float
    boundary_layer_pole: float
    peak_torque_bound: float
    separation_ratio: float
    separation_threshold: float
    slowest_fast_frequency: float
    separation_verdict: str = "holds"

    def sliding_variable(self, e, e_dot):
        """sigma = lambda e + e_dot [rad/s]."""
        return self.slope * np.asarray(e) + np.asarray(e_dot)

    def torque(self, e, e_dot, theta_d_ddot):
        """The control law tau(e, e_dot, theta_d'') [N m] (vectorised)."""
        sigma = self.sliding_variable(e, e_dot)
        return (self.inertia * (np.asarray(theta_d_ddot) - self.slope * np.asarray(e_dot))
                - self.switching_gain * np.clip(sigma / self.boundary_layer, -1.0, 1.0))

    def to_dict(self):
        """Plain-python dict (JSON-serialisable) of the design."""
        d = {"type": "SlidingModeDesign", "version": _FORMAT_VERSION}
        d.update(dataclasses.asdict(self))
        return _to_jsonable(d)

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict`."""
        _check_type(data, "SlidingModeDesign")
        values = {}
        for f in dataclasses.fields(cls):
            if f.name == "separation_verdict":
                values[f.name] = str(data.get(f.name, "holds"))
            else:
                values[f.name] = float(_float_or_special(data[f.name]))
        return cls(**values)


def design_sliding_surface(model, *, bandwidth, disturbance_bound=0.0, inertia_uncertainty=0.0,
                           boundary_layer=None, reaching_rate=None,
                           max_reference_acceleration=None, max_error_rate=None,
                           torque_limit=None):
    """Pick lambda, k and alpha of the slow-loop sliding-mode law from a bandwidth and bounds.

    The slow subsystem is the rigid body ``M theta'' = tau + d`` (paper eq. 9,
    with the erratum: the Schur complement is M_theta_theta) with an unknown
    inertia ``M in [(1 - delta) M0, (1 + delta) M0]`` and a disturbance
    ``|d| <= D``. With ``e = theta - theta_d``, ``sigma = lambda e + e_dot``
    (eq. 11) and the law (eq. 12 corrected, eq. 13 with a continuous boundary
    layer)::

        tau = M0 (theta_d'' - lambda e_dot) - k sat(sigma / alpha),

    let ``u = theta_d'' - lambda e_dot``. Then
    ``dsigma/dt = lambda e_dot + theta'' - theta_d'' = ((M0 - M) u - k sat + d) / M``,
    so for ``|sigma| >= alpha`` (sat = sign sigma)::

        sigma dsigma/dt <= |sigma| (|M0 - M| |u| + D - k) / M.

    The reaching condition ``sigma dsigma/dt <= -eta |sigma|`` therefore holds
    for every admissible M and d if ``k >= |M0 - M| |u| + D + M eta`` for all of
    them, i.e. with ``|u| <= A + lambda E``::

        k = D + delta M0 (A + lambda E) + (1 + delta) M0 eta,

    where A bounds |theta_d''| and E bounds |e_dot|. Trajectories that start in
    the layer ``|sigma| <= alpha`` with ``|e| <= alpha / lambda`` (e.g. at rest on
    the reference) stay there, so then ``|e| <= alpha / lambda`` and
    ``|e_dot| <= |sigma| + lambda |e| <= 2 alpha``: the default E is 2 alpha.
    Inside the layer (nominal M, d = 0) the loop is linear with poles -lambda
    and ``-k / (M alpha)``.

    Choices (documented defaults):

    * ``lambda = bandwidth``: the sliding dynamics ``e' = -lambda e`` have the
      requested bandwidth.
    * ``eta = 0.1 A``: the switching term is a small fraction of the
      feed-forward torque.
    * ``alpha``: the thinnest boundary layer (smallest tracking error
      ``alpha / lambda``) whose inner pole ``k / ((1 - delta) M0 alpha)`` stays
      in the slow time scale, at ``threshold * omega_f`` (omega_f: slowest fast
      frequency; threshold: the split's separation threshold, 0.2), but not
      below lambda.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split` (uses ``slow_inertia`` and the fast
        eigenvalues, and ``separation_report`` if it has one).
    bandwidth : float
        Desired tracking bandwidth lambda [rad/s], > 0.
    disturbance_bound : float, optional
        D >= 0 [N m].
    inertia_uncertainty : float, optional
        Relative inertia error delta, 0 <= delta < 1.
    boundary_layer : float, optional
        alpha > 0 [rad/s]; default from the rule above.
    reaching_rate : float, optional
        eta > 0 [rad/s^2]; default 0.1 A.
    max_reference_acceleration : float, optional
        A >= 0 [rad/s^2]; default the peak of the paper's maneuver (quintic,
        60 deg in 2 s: 1.51 rad/s^2).
    max_error_rate : float, optional
        E >= 0 [rad/s]; default 2 alpha.
    torque_limit : float, optional
        Hub torque limit [N m]; default the arm's ``torque_limit``; ``np.inf``
        for none.

    Returns
    -------
    SlidingModeDesign

    Raises
    ------
    ValueError
        If an argument is out of range.
    SplitError
        If ``bandwidth`` reaches the slowest fast frequency (no time-scale split).
    DesignInfeasibleError
        If the peak-torque bound exceeds the torque limit (requirement
        ``'torque_limit'``).

    Warns
    -----
    SeparationWarning
        If the model's ``separation_report(bandwidth)`` does not find that the
        split holds (ratio to the slowest fast frequency above 0.2, or a
        composite-model error above 10 %), or if a given boundary layer puts
        the inner pole above 0.2 times the slowest fast frequency.

    See Also
    --------
    design_slow_observer : the slow observer's linear gain.

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 3))
    >>> smc = design_sliding_surface(model, bandwidth=4.0, disturbance_bound=0.05)
    >>> smc.slope, smc.switching_gain > 0.05
    (4.0, True)
    """
    lam = _positive("bandwidth", bandwidth, allow_none=False)
    dist = _nonnegative("disturbance_bound", disturbance_bound)
    delta = _nonnegative("inertia_uncertainty", inertia_uncertainty)
    if delta >= 1.0:
        raise ValueError(f"inertia_uncertainty must satisfy 0 <= inertia_uncertainty < 1, "
                         f"got {inertia_uncertainty!r}")
    alpha = _positive("boundary_layer", boundary_layer)
    eta = _positive("reaching_rate", reaching_rate)
    if max_reference_acceleration is None:
        acc = _quintic_peak_acceleration(math.radians(60.0), 2.0)
    else:
        acc = _nonnegative("max_reference_acceleration", max_reference_acceleration)
    err_rate = None if max_error_rate is None else _nonnegative("max_error_rate", max_error_rate)
    if torque_limit is None:
        torque_limit = _arm_limit(model, "torque_limit")
    torque_limit = _positive("torque_limit", torque_limit, allow_inf=True)
    inertia = _positive("model.slow_inertia", getattr(model, "slow_inertia", None),
                        allow_none=False)

    ratio, threshold, omega_f, verdict, report = _separation(model, lam)
    if verdict != "holds":
        worst = getattr(report, "worst_error", None)
        extra = "" if worst is None else f", worst composite error {worst:.2g}"
        warnings.warn(
            f"the two-time-scale split is {verdict} for bandwidth {lam:.4g} rad/s (ratio "
            f"{ratio:.2f} to the slowest fast frequency {omega_f:.4g} rad/s, threshold "
            f"{threshold:.2f}{extra}): the slow design may excite the flexible modes; lower "
            "the bandwidth", SeparationWarning, stacklevel=2)
    if eta is None:
        if acc == 0:
            raise ValueError("reaching_rate must be given (> 0) when "
                             "max_reference_acceleration is 0")
        eta = 0.1 * acc
    pole_target = max(threshold * omega_f, lam)
    # k = c0 + c1 alpha, with the default error-rate bound E = 2 alpha.
    c0 = dist + delta * inertia * acc + (1.0 + delta) * inertia * eta
    if err_rate is None:
        c1 = 2.0 * delta * inertia * lam
    else:
        c0 += delta * inertia * lam * err_rate
        c1 = 0.0
    if alpha is None:
        denom = (1.0 - delta) * inertia * pole_target - c1
        if denom <= 0:
            raise ValueError(
                f"inertia_uncertainty={delta:.3g} is too large for bandwidth {lam:.4g} rad/s: "
                "the boundary layer cannot keep its pole in the slow time scale; lower either")
        alpha = c0 / denom
    k = c0 + c1 * alpha
    if err_rate is None:
        err_rate = 2.0 * alpha
    pole = k / ((1.0 - delta) * inertia * alpha)
    if boundary_layer is not None and pole > threshold * omega_f * (1 + 1e-12):
        warnings.warn(
            f"boundary_layer={alpha:.4g} rad/s puts the inner-layer pole at {pole:.4g} rad/s, "
            f"above {threshold:.2f} x the slowest fast frequency ({omega_f:.4g} rad/s); widen "
            "the boundary layer", SeparationWarning, stacklevel=2)
    peak = inertia * (acc + lam * err_rate) + k
    if torque_limit is not None and not math.isinf(torque_limit) and peak > torque_limit:
        raise _infeasible(
            f"the slow-loop torque bound {peak:.4g} N m exceeds torque_limit "
            f"{torque_limit:.4g} N m: lower disturbance_bound, inertia_uncertainty, the "
            "maneuver's acceleration or the bandwidth, or raise the torque limit",
            "torque_limit", "torque_limit", {"torque_limit": peak})
    return SlidingModeDesign(
        slope=lam, switching_gain=k, boundary_layer=alpha, reaching_rate=eta, inertia=inertia,
        disturbance_bound=dist, inertia_uncertainty=delta, max_reference_acceleration=acc,
        max_error_rate=err_rate, tracking_error_bound=alpha / lam, boundary_layer_pole=pole,
        peak_torque_bound=peak, separation_ratio=ratio, separation_threshold=threshold,
        slowest_fast_frequency=omega_f, separation_verdict=str(verdict),
    )


# ----------------------------------------------------------------------- all three
@dataclasses.dataclass(frozen=True, eq=False)
class DesignSet:
    """The gains of the composite controller: fast feedback, observers, sliding surface.

    Attributes
    ----------
    fast_feedback : FastFeedbackDesign
    slow_observer : ObserverDesign
    fast_observer : ObserverDesign
    sliding_mode : SlidingModeDesign
    metadata : dict
        ``n_modes``, ``epsilon`` and the arguments of :func:`design_all`.

    Examples
    --------
    >>> import json, smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> gains = smartbeam.design_all(model, decay_rate=2.0, min_damping=0.05, bandwidth=6.0)
    >>> again = smartbeam.DesignSet.from_dict(json.loads(json.dumps(gains.to_dict())))
    >>> bool((again.fast_feedback.gain == gains.fast_feedback.gain).all())
    True
    """

    fast_feedback: FastFeedbackDesign
    slow_observer: ObserverDesign
    fast_observer: ObserverDesign
    sliding_mode: SlidingModeDesign
    metadata: dict = dataclasses.field(default_factory=dict)

    def to_dict(self):
        """Plain-python dict (JSON-serialisable) of all designs."""
        return {
            "type": "DesignSet", "version": _FORMAT_VERSION,
            "metadata": _to_jsonable(self.metadata),
            "fast_feedback": self.fast_feedback.to_dict(),
            "slow_observer": self.slow_observer.to_dict(),
            "fast_observer": self.fast_observer.to_dict(),
            "sliding_mode": self.sliding_mode.to_dict(),
        }

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict`."""
        _check_type(data, "DesignSet")
        return cls(
            fast_feedback=FastFeedbackDesign.from_dict(data["fast_feedback"]),
            slow_observer=ObserverDesign.from_dict(data["slow_observer"]),
            fast_observer=ObserverDesign.from_dict(data["fast_observer"]),
            sliding_mode=SlidingModeDesign.from_dict(data["sliding_mode"]),
            metadata=_from_jsonable_dict(data.get("metadata", {})),
        )


@renamed_keywords(decay="decay_rate", damping="min_damping")
def design_all(model, *, decay_rate=1.0, min_damping=0.02, v_max=None, bandwidth=4.0,
               disturbance_bound=0.0, inertia_uncertainty=0.0, slow_observer_decay=None,
               fast_observer_decay=None, solver="CLARABEL"):
    """Design the fast feedback, both observers and the sliding surface in one call.

    Parameters
    ----------
    model : TwoTimeScaleModel
        The result of :func:`smartbeam.split`.
    decay_rate : float, optional
        Fast-loop decay rate [1/s] (default 1, against about 0.2 open loop).
        (Old name ``decay``: deprecated alias.)
    min_damping : float, optional
        Fast-loop minimum damping ratio (default 0.02, against 0.005 open loop).
        (Old name ``damping``: deprecated alias.)
    v_max : float, optional
        PZT voltage limit [V]; default the arm's ``voltage_limit``.
    bandwidth : float, optional
        Slow-loop bandwidth lambda [rad/s] (default 4).
    disturbance_bound, inertia_uncertainty : float, optional
        See :func:`design_sliding_surface`.
    slow_observer_decay : float, optional
        Decay rate of the slow observer error [1/s]; default ``2 * bandwidth``
        (damping 0.7).
    fast_observer_decay : float, optional
        Decay rate of the fast observer error [1/s]; default ``3 * decay_rate``
        (damping at least ``min_damping``).
    solver : {'CLARABEL', 'SCS'}, optional
        Conic solver.

    Returns
    -------
    DesignSet

    Raises
    ------
    ValueError, DesignInfeasibleError, SplitError
        From the individual designs.

    See Also
    --------
    design_fast_feedback, design_slow_observer, design_fast_observer, design_sliding_surface

    Examples
    --------
    >>> import json, smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 2))
    >>> gains = design_all(model)
    >>> sorted(gains.to_dict())[:2]
    ['fast_feedback', 'fast_observer']
    >>> DesignSet.from_dict(json.loads(json.dumps(gains.to_dict()))).sliding_mode.slope
    4.0
    """
    decay = _positive("decay_rate", decay_rate, allow_none=False)
    damping = _damping("min_damping", min_damping)
    bandwidth = _positive("bandwidth", bandwidth, allow_none=False)
    if slow_observer_decay is None:
        slow_observer_decay = 2.0 * bandwidth
    if fast_observer_decay is None:
        fast_observer_decay = 3.0 * decay
    fast = design_fast_feedback(model, decay_rate=decay, min_damping=damping, v_max=v_max,
                                solver=solver)
    smc = design_sliding_surface(model, bandwidth=bandwidth, disturbance_bound=disturbance_bound,
                                 inertia_uncertainty=inertia_uncertainty)
    slow_obs = design_slow_observer(model, decay_rate=slow_observer_decay, min_damping=0.7,
                                    solver=solver)
    fast_obs = design_fast_observer(model, decay_rate=fast_observer_decay,
                                    min_damping=damping, solver=solver)
    metadata = {
        "n_modes": int(getattr(model, "n_modes", fast.n_modes)),
        "epsilon": float(getattr(model, "epsilon", float("nan"))),
        "decay_rate": decay, "min_damping": damping, "v_max": fast.requirements["v_max"],
        "bandwidth": bandwidth, "disturbance_bound": disturbance_bound,
        "inertia_uncertainty": inertia_uncertainty,
        "slow_observer_decay": slow_observer_decay, "fast_observer_decay": fast_observer_decay,
    }
    return DesignSet(fast_feedback=fast, slow_observer=slow_obs, fast_observer=fast_obs,
                     sliding_mode=smc, metadata=metadata)


#: Default design requirements: those of the paper case (the paper tunes by hand and
#: gives no numbers; these are documented choices). Fast loop: decay rate 4 1/s (the
#: first flexible mode's vibration falls by e in 0.25 s, against 4.8 s open
#: loop) and damping ratio >= 0.1 within the 200 V limit for the initial set of
#: :func:`smartbeam.design.maneuver_initial_set` (the LMI design reports that a
#: damping of 0.15 would need 270 V); observers: decay rates above the loops
#: they serve; slow loop: 1 Hz tracking bandwidth, a disturbance bound of
#: 0.05 N m and 10 % inertia uncertainty. The fast observer is kept at 20 1/s
#: because spillover into the 10-mode plant's fourth mode (117 Hz), which the
#: 3-mode design model leaves out, grows with observer speed: the slowest pole
#: of the linearised loop (:meth:`CompositeLoop.linearized_poles`) is -3.6,
#: -3.3, -2.9 and -2.5 1/s for observer decay rates of 10, 20, 30 and 40 1/s.
DEFAULT_REQUIREMENTS = {
    "fast_decay_rate": 4.0,
    "fast_min_damping": 0.1,
    "slow_bandwidth": 2 * math.pi * 1.0,
    "disturbance_bound": 0.05,
    "inertia_uncertainty": 0.1,
    "slow_observer_decay": 40.0,
    "fast_observer_decay": 20.0,
}


def default_design(model, *, v_max=None, **requirements):
    """All gains from :data:`DEFAULT_REQUIREMENTS` (the paper case's documented choices).

    Parameters
    ----------
    model : TwoTimeScaleModel
    v_max : float, optional
        PZT voltage limit of the fast design [V] (default the arm's ``voltage_limit``).
    **requirements
        Overrides of :data:`DEFAULT_REQUIREMENTS` entries (same keys).

    Returns
    -------
    smartbeam.design.DesignSet

    Examples
    --------
    >>> import smartbeam
    >>> model = smartbeam.split(smartbeam.FlexibleArm(smartbeam.ArmParameters.paper(), 3))
    >>> gains = default_design(model)
    >>> bool(gains.fast_feedback.achieved["decay_rate"] >= 4.0 * (1 - 1e-6))
    True
    """
    unknown = set(requirements) - set(DEFAULT_REQUIREMENTS)
    if unknown:
        raise ValueError(f"unknown design requirement(s) {sorted(unknown)}; allowed: "
                         f"{sorted(DEFAULT_REQUIREMENTS)}")
    d = {**DEFAULT_REQUIREMENTS, **requirements}
    return design_all(
        model, decay_rate=d["fast_decay_rate"], min_damping=d["fast_min_damping"],
        v_max=model.arm.params.voltage_limit if v_max is None else v_max,
        bandwidth=d["slow_bandwidth"],
        disturbance_bound=d["disturbance_bound"],
        inertia_uncertainty=d["inertia_uncertainty"],
        slow_observer_decay=d["slow_observer_decay"],
        fast_observer_decay=d["fast_observer_decay"],
    )
