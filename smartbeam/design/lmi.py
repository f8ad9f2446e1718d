"""The LMI engine of the gain designs: scaling, cvxpy problems, solver handling, checks.

A *region design* finds a state feedback ``u = -K x`` of ``x' = A x + B u`` whose
closed loop ``A_K = A - B K`` has its poles in a region, from linear matrix
inequalities (LMIs) solved with cvxpy. The fast feedback
(:mod:`smartbeam.design.fast_feedback`) is one directly; an observer gain
(:mod:`smartbeam.design.observer_gains`) is the dual problem ``(A', C')``. The
requirements are:

* pole regions of Chilali and Gahinet (1996), in real time [rad/s]: a minimum
  decay rate ``Re(s) < -alpha``, a minimum damping ratio (the cone of half-angle
  ``acos(zeta)`` about the negative real axis) and a maximum natural frequency
  (the disc ``|s| < r``), any subset of them;
* a voltage limit ``|u(t)| <= v_max`` for every initial state in a given set,
  through an invariant ellipsoid ``{x : x' X^-1 x <= 1}`` that contains the set
  (Boyd et al. 1994, section 7.2);
* an optional bound on the size of the gain, and an objective.

With ``Y = -K X`` the LMIs are (``nu`` and ``kappa`` are extra scalar variables)::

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
              (sqrt(t) bounds |u| on the invariant ellipsoid)

Numerics. Every LMI is solved in scaled coordinates: real modal coordinates of
the system, each mode scaled to the amplitude the initial set gives it, time
measured in units of the slowest mode's period over 2 pi, the input in units of
the voltage scale. Strict inequalities are imposed with a margin
(``<= -margin * I``) and the requested region is tightened by a relative
``1e-6``. Clarabel is the default solver; SCS is the fallback when Clarabel
fails numerically. After each solve the answer is checked independently, with
numpy, on the unscaled model: closed-loop eigenvalues in the promised region,
the initial set inside the ellipsoid, the voltage bound and the Lyapunov
inequality. An answer that fails the check is never returned; an infeasible
specification raises :class:`~smartbeam.DesignInfeasibleError` naming the
requirement to relax and by how much.

The names in ``__all__`` are public within :mod:`smartbeam.design` (the design
modules build on them); only :data:`OBJECTIVES` and :data:`SOLVERS` are
re-exported by the package.

References
----------
M. Chilali and P. Gahinet, "H-infinity design with pole placement constraints:
an LMI approach", IEEE Trans. Automat. Contr. 41(3), 358-367, 1996.
S. Boyd, L. El Ghaoui, E. Feron and V. Balakrishnan, *Linear Matrix
Inequalities in System and Control Theory*, SIAM, 1994.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import numpy as np

from ..exceptions import DesignInfeasibleError
from .inputs import damping_ratio, positive
from .region_check import closed_loop_metrics, region_violations

__all__ = [
    "OBJECTIVES",
    "SOLVERS",
    "RegionEngine",
    "check_objective",
    "check_solver",
    "initial_set_vertices",
    "region_spec",
    "sort_poles",
    "time_scale",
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

_REQUIREMENT_ORDER = ("v_max", "max_gain", "max_frequency", "min_damping", "decay_rate")
_TIGHTEN = {"CLARABEL": 1e-6, "SCS": 1e-4}
_MARGIN = {"CLARABEL": 1e-7, "SCS": 1e-5}
_SCS_OPTIONS = {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 5000}


def check_solver(solver):
    """The solver's name, upper case; ``ValueError`` unless it is one of :data:`SOLVERS`."""
    name = str(solver).upper()
    if name not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    return name


def check_objective(objective, allowed=OBJECTIVES):
    """``objective`` if it is in ``allowed`` (default :data:`OBJECTIVES`); ``ValueError`` if not."""
    if objective not in allowed:
        raise ValueError(f"objective must be one of {allowed}, got {objective!r}")
    return objective


# ------------------------------------------------------------------ initial sets
def initial_set_vertices(initial_set, n_states):
    """Check an initial set -> (vertices as columns or None, ellipsoid matrix or None).

    ``initial_set`` is a list of vectors, an (n_states, N) array of columns (or an
    (N, n_states) array of rows if N != n_states), or ``{'ellipsoid': Q}`` for the set
    ``x' Q^-1 x <= 1``; a ``ValueError`` says which form was expected.
    """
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
    models: tuple = ()


def time_scale(a, default_omega):
    """Time scale of the scaled problem of ``A`` [rad/s]: the slowest nonzero |eigenvalue|
    of ``A``, or ``default_omega`` if every eigenvalue is zero (a rigid body)."""
    eig = np.abs(np.linalg.eigvals(a))
    nonzero = eig[eig > 1e-9 * max(1.0, eig.max(initial=0.0))]
    return float(nonzero.min()) if nonzero.size else float(default_omega)


def _modal_frame(a, default_omega):
    """``(basis, omega, T, T^-1)``: the real modal basis of A (None if it has none), the
    time scale (:func:`time_scale`) and the coordinate change to scale in (identity
    without a basis)."""
    basis = _real_modal_basis(a)
    omega = time_scale(a, default_omega)
    if basis is None:
        return None, omega, np.eye(a.shape[0]), np.eye(a.shape[0])
    return basis, omega, basis[0], np.linalg.inv(basis[0])


def _scale_feedback(a, b, vertices, ellipsoid, u_ref, models=()):
    """Scaled data of a state-feedback problem (x' = A x + B u); ``models``: further
    (A_i, B_i) in the same coordinates (robust design), scaled like the first."""
    basis, omega, t, t_inv = _modal_frame(a, 1.0)
    if basis is not None:
        sizes = basis[1]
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
    extra = tuple((t_inv @ ai @ t / omega, t_inv @ bi * (u_ref / omega)) for ai, bi in models)
    return _Scaled(a=a_s, b=b_s, t=t, t_inv=t_inv, omega=omega, u_ref=u_ref,
                   gain_map=t_inv, gain_map_inv=t, vertices=v_s, ellipsoid=e_s, models=extra)


def _scale_observer(a, c, omega_hint, models=()):
    """Scaled data of the dual problem (A', C') of an observer design; ``models``: further
    (A_i, C_i) in the same coordinates (robust design)."""
    basis, omega, t, t_inv = _modal_frame(a, omega_hint)
    if basis is not None:
        w = _mode_weights(t.T, basis[1], c.T, floor=1e-3)  # |C T_i| per mode
        t = t / w[None, :]
        t_inv = t_inv * w[:, None]
    a_s = t_inv @ a @ t / omega
    c_s = c @ t
    # Dual feedback problem x' = A_s' x + C_s' u with gain K_s = L_s' (error dynamics
    # A_s - L_s C_s in scaled time); the physical gain is L = omega T L_s, i.e.
    # L' = omega K_s T'.
    extra = tuple(((t_inv @ ai @ t / omega).T, (ci @ t).T) for ai, ci in models)
    return _Scaled(a=a_s.T, b=c_s.T, t=t, t_inv=t_inv, omega=omega, u_ref=omega,
                   gain_map=t.T, gain_map_inv=t_inv.T, models=extra)


# ------------------------------------------------------------------ LMI problems
@dataclasses.dataclass(frozen=True)
class LMIOutcome:
    """What one solve of an :class:`LMIProblem` returned: the solver's status, the
    (scaled) ``X`` and ``Y``, the objective value and the solver's timings."""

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


class LMIProblem:
    """One cvxpy problem of a given structure; its numbers are cvxpy Parameters."""

    def __init__(self, scaled: _Scaled, *, cone, disc, voltage, gain, objective, use_set):
        import cvxpy as cp  # on first use: a study's workers never design

        a, b = scaled.a, scaled.b
        n, m = b.shape
        eye, eye2 = np.eye(n), np.eye(2 * n)
        x = cp.Variable((n, n), symmetric=True, name="X")
        y = cp.Variable((m, n), name="Y")
        par = {
            "alpha": cp.Parameter(nonneg=True, value=0.0, name="alpha"),
            "margin": cp.Parameter(nonneg=True, value=1e-7, name="margin"),
        }
        mg = par["margin"]
        cons = [x >> mg * eye]
        if cone:
            par["sin"] = cp.Parameter(nonneg=True, value=1.0, name="sin")
            par["cos"] = cp.Parameter(nonneg=True, value=0.0, name="cos")
        if disc:
            par["radius"] = cp.Parameter(pos=True, value=1.0, name="radius")
        # one set of region LMIs per model, with the common X and Y (robust design)
        for a_i, b_i in ((a, b), *scaled.models):
            ax = a_i @ x + b_i @ y
            h = ax + ax.T
            cons.append(h + 2 * par["alpha"] * x << -mg * eye)
            if cone:
                s = ax - ax.T
                cons.append(cp.bmat([[par["sin"] * h, par["cos"] * s],
                                     [-par["cos"] * s, par["sin"] * h]]) << -mg * eye2)
            if disc:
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
        return LMIOutcome(**solve_once(self.problem, self.par, values, solver, self.x, self.y))


def solve_once(problem, parameters, values, solver, x, y):
    """Set the cvxpy Parameters, solve ``problem`` once (SCS with its options) and return
    the fields of an outcome: status, ``x`` and ``y`` (None unless solved), the value, the
    solver's times and iterations."""
    import cvxpy as cp

    for key, val in values.items():
        if key in parameters:
            parameters[key].value = val
    opts = dict(_SCS_OPTIONS) if solver == "SCS" else {}
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # inaccurate: judged by check()
            problem.solve(solver=solver, warm_start=False, **opts)
        status = problem.status
    except cp.error.SolverError:
        status = "solver_error"
    wall = time.perf_counter() - t0
    stats = problem.solver_stats if status != "solver_error" else None
    ok = status in ("optimal", "optimal_inaccurate") and x.value is not None
    return dict(
        status=status, x=np.array(x.value) if ok else None,
        y=np.array(y.value) if ok else None, value=float(problem.value) if ok else None,
        solver=solver,
        solve_time=float(stats.solve_time) if stats and stats.solve_time else float("nan"),
        compile_time=float(problem.compilation_time or 0.0), wall_time=wall,
        iterations=int(stats.num_iters) if stats and stats.num_iters is not None else None)


class RegionEngine:
    """Builds (once per structure), solves, checks and diagnoses region designs.

    Make one with :meth:`for_feedback` or :meth:`for_observer`, then call
    :meth:`design` with a specification (a dict with the keys ``decay_rate``,
    ``min_damping``, ``max_frequency`` from :func:`region_spec`, and optionally
    ``v_max`` and ``max_gain``; ``None`` for absent requirements). A cvxpy problem
    is built once for each combination of present requirements and objective and
    re-solved through cvxpy Parameters. :meth:`gain` and
    :meth:`physical_certificate` turn the returned outcome into physical units.

    Attributes
    ----------
    n_builds : int
        Number of cvxpy problems built so far.
    n_solves : int
        Number of solver calls so far.
    """

    def __init__(self, scaled: _Scaled, a_phys, b_phys, *, kind, models_phys=()):
        self.scaled = scaled
        self.a_phys = np.asarray(a_phys, dtype=float)
        self.b_phys = np.asarray(b_phys, dtype=float)
        #: further (A_i, B_i) of a robust design, physical units (dual pairs for observers)
        self.models_phys = tuple((np.asarray(ai, dtype=float), np.asarray(bi, dtype=float))
                                 for ai, bi in models_phys)
        self.kind = kind  # 'feedback' or 'observer'
        self._problems = {}
        self.n_builds = 0
        self.n_solves = 0

    @classmethod
    def for_feedback(cls, a, b, vertices, ellipsoid, u_ref, models=()):
        """State feedback ``u = -K x`` of ``x' = A x + B u``.

        ``vertices`` (columns) or ``ellipsoid`` describe the initial set of the
        voltage limit (both None: no set); ``u_ref`` is the input scale [V].
        ``models``: further ``(A_i, B_i)`` in the same coordinates that the gain must
        serve too (robust design: common X and Y, every region LMI on every model).
        """
        return cls(_scale_feedback(a, b, vertices, ellipsoid, u_ref, models), a, b,
                   kind="feedback", models_phys=models)

    @classmethod
    def for_observer(cls, a, c, omega_hint, models=()):
        """Observer gain ``L`` (error dynamics ``A - L C``) as the dual feedback of ``(A', C')``.

        ``omega_hint`` [rad/s] is the time scale used if ``A`` has no nonzero eigenvalue;
        ``models``: further ``(A_i, C_i)`` for a robust gain.
        """
        return cls(_scale_observer(a, c, omega_hint, models), a.T, c.T, kind="observer",
                   models_phys=tuple((ai.T, ci.T) for ai, ci in models))

    @property
    def omega(self):
        """Time scale of the scaled problem [rad/s]: the slowest nonzero open-loop mode."""
        return self.scaled.omega

    def design(self, spec, objective, solver, what):
        """Solve, check and, if infeasible, diagnose -> (outcome, achieved, report, spec).

        ``achieved`` holds the region metrics recomputed with numpy (and the
        peak-voltage bound of a feedback design with an initial set), ``report``
        the solver report, ``spec`` the specification met (with the decay rate
        found by ``objective='max_decay'``). ``what`` names the design in error
        messages.

        Raises
        ------
        DesignInfeasibleError
            Naming the requirement to relax and the value that would work.
        """
        return _run_design(self, spec, objective, solver, what)

    # -- problems
    def problem(self, spec, objective):
        key = (spec.get("min_damping") is not None, spec.get("max_frequency") is not None,
               spec.get("v_max") is not None,
               spec.get("max_gain") is not None, objective,
               spec.get("v_max") is not None or objective == "min_voltage")
        if key not in self._problems:
            cone, disc, voltage, gain, obj, use_set = key
            self._problems[key] = LMIProblem(self.scaled, cone=cone, disc=disc, voltage=voltage,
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
                / LMIProblem.gain_weight(s)
        return out

    def solve(self, spec, objective, solver, *, beta=1.0, tighten=1.0):
        """One solver call with the margins of ``solver`` times ``tighten``."""
        prob = self.problem(spec, objective)
        out = prob.solve(self.values(spec, solver, beta, tighten), solver)
        self.n_solves += 1
        return out

    # -- answers
    def gain(self, out):
        """Physical gain K (u = -K x) from a scaled solution (for an observer: ``L'``)."""
        s = self.scaled
        k_s = -np.linalg.solve(out.x.T, out.y.T).T  # Y X^-1 with X symmetric
        return s.u_ref * k_s @ s.gain_map

    def physical_certificate(self, out):
        """Certificate X of a scaled solution in physical coordinates (not symmetrised).

        Feedback: the invariant ellipsoid ``{x : x' X^-1 x <= 1}`` of the closed
        loop; observer: the Lyapunov matrix of the error, ``V = e' X e``.
        """
        s = self.scaled
        x = 0.5 * (out.x + out.x.T)
        if self.kind == "feedback":
            return s.t @ x @ s.t.T
        g = s.gain_map  # = T'
        return np.linalg.solve(g, np.linalg.solve(g, x).T)

    def check(self, out, spec):
        """Independent numpy check; returns (achieved, list of violations)."""
        s = self.scaled
        k = self.gain(out)
        poles = np.linalg.eigvals(self.a_phys - self.b_phys @ k)
        ach = closed_loop_metrics(poles)
        if self.models_phys:  # robust: the region must hold on every model
            nominal = dict(ach)
            for a_i, b_i in self.models_phys:
                m = closed_loop_metrics(np.linalg.eigvals(a_i - b_i @ k))
                ach = {"decay_rate": min(ach["decay_rate"], m["decay_rate"]),
                       "min_damping": min(ach["min_damping"], m["min_damping"]),
                       "max_frequency": max(ach["max_frequency"], m["max_frequency"])}
            ach["nominal"] = nominal
            ach["n_models"] = 1 + len(self.models_phys)
        bad = region_violations(spec, ach, k, s.omega)
        x = 0.5 * (out.x + out.x.T)
        if np.min(np.linalg.eigvalsh(x)) <= 0:
            bad.append("certificate X is not positive definite")
            return ach, bad
        k_s = k @ s.gain_map_inv / s.u_ref
        for a_i, b_i in ((s.a, s.b), *s.models):
            a_cl = a_i - b_i @ k_s
            lyap = a_cl @ x + x @ a_cl.T + 2 * (spec.get("decay_rate") or 0.0) / s.omega * x
            if np.max(np.linalg.eigvalsh(0.5 * (lyap + lyap.T))) > \
                    1e-8 * np.linalg.norm(lyap, 2):
                bad.append("Lyapunov inequality of the certificate fails")
                break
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
    return LMIOutcome("verification_failed", None, None, None, solver, float("nan"), 0.0, 0.0,
                    None)


def _infeasible(message, requirement, status, relaxations):
    """DesignInfeasibleError naming the requirement and the relaxations that fix it."""
    return DesignInfeasibleError(message, requirement=requirement, status=status,
                                 relaxations=relaxations)


def _spec_text(spec):
    items = [f"{k}={v:.4g}" for k, v in spec.items() if v is not None]
    return "{" + ", ".join(items) + "}"


def region_spec(decay_rate, min_damping, max_frequency):
    """Checked pole-region specification (a dict; ``None`` for absent requirements).

    Raises
    ------
    ValueError
        If a value is out of range.
    DesignInfeasibleError
        If the region is empty (``decay_rate >= max_frequency``).
    """
    spec = {
        "decay_rate": positive("decay_rate", decay_rate),
        "min_damping": damping_ratio("min_damping", min_damping),
        "max_frequency": positive("max_frequency", max_frequency),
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
    """Common solve path of the region designs (see :meth:`RegionEngine.design`)."""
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
            hi = max(2.0 * lo, engine.omega)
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


def sort_poles(poles):
    """Poles as a complex array sorted by modulus, then imaginary part."""
    poles = np.asarray(poles, dtype=complex)
    return poles[np.lexsort((poles.imag, np.abs(poles)))]

