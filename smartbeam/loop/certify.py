"""Certify a loop before use: the linearised sampled-data loop on its validation plant.

A design is made on a few-mode model; the loop it forms with a plant that has more
modes can be unstable through spillover (the fast observer feeds the left-out modes'
sensor signal back to the PZT). A short simulation may not show it: a slow divergence
or a high-frequency limit cycle hides behind the voltage limit. :func:`certify_loop`
checks the loop exactly where it is linear -- inside every boundary layer, below the
limits (:meth:`SampledLoop.linearized_poles`) -- and says which plant mode the slowest
pole belongs to and what to change. :func:`build_loop` runs it on every loop it builds.

What the certificate covers: the sampled-data loop with the validation plant (its mode
count and parameters), linearised inside the boundary layers and below the torque and
voltage limits, no quantisation. It says nothing about large errors (the sliding-mode
reaching phase, saturation) or about plants other than the validation plant.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .. import _validate
from ..design.region_check import closed_loop_metrics
from ..exceptions import InputTypeError, MarginalLoopWarning, UnstableLoopError
from .base import SampledLoop

__all__ = [
    "CERTIFICATE_SCOPES",
    "MIN_DECAY_RATE",
    "VERDICTS",
    "CertificateAssumption",
    "CertificateCheck",
    "CertificateReport",
    "LoopCertificate",
    "certify_loop",
    "check_certificates",
    "check_loop",
]

#: Slowest decay rate [1/s] a certified loop must have: slower than this (a time constant
#: above 10 s) the loop is reported as marginal.
MIN_DECAY_RATE = 0.1


@dataclass(frozen=True)
class LoopCertificate:
    """Stability of a loop linearised inside its boundary layers, on its validation plant.

    Attributes
    ----------
    poles : ndarray of complex
        Continuous-time equivalents of the discrete loop's poles [1/s].
    max_real_part : float
        Largest real part [1/s] (``-decay rate`` of the slowest pole).
    slowest_pole : complex
    mode : int or None
        Free-hub plant mode (1 = first flexible mode) whose frequency is nearest to the
        slowest pole's, or None for a non-oscillatory pole.
    mode_frequency_hz : float
        That mode's frequency [Hz] (NaN without one).
    design_modes : int
        Modes of the design model: a ``mode`` above it is one the design leaves out.
    threshold : float
        The certification decay rate [1/s] (:data:`MIN_DECAY_RATE`).
    verdict : {'stable', 'marginal', 'unstable'}
    advice : str
        What to change when the verdict is not 'stable'.

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> cert = paper_loop(plant_modes=6, sample_rate=2000.0).certificate
    >>> cert.verdict, cert.design_modes
    ('stable', 3)
    """

    poles: np.ndarray
    max_real_part: float
    slowest_pole: complex
    mode: int | None
    mode_frequency_hz: float
    design_modes: int
    threshold: float
    verdict: str
    advice: str

    @property
    def stable(self) -> bool:
        """True unless the verdict is 'unstable'."""
        return self.verdict != "unstable"

    @property
    def decay_rate(self) -> float:
        """Slowest decay rate [1/s] (``-max_real_part``)."""
        return -self.max_real_part

    def to_dict(self) -> dict:
        """Plain-python summary (no pole list)."""
        return {"verdict": self.verdict, "max_real_part_per_s": self.max_real_part,
                "slowest_pole": [self.slowest_pole.real, self.slowest_pole.imag],
                "mode": self.mode, "mode_frequency_hz": self.mode_frequency_hz,
                "design_modes": self.design_modes, "threshold_per_s": self.threshold,
                "advice": self.advice}

    def __str__(self):
        where = (f"near plant mode {self.mode} ({self.mode_frequency_hz:.4g} Hz"
                 + (", left out of the design model)" if self.mode > self.design_modes
                    else ")") if self.mode is not None else "non-oscillatory")
        text = (f"loop {self.verdict}: slowest pole {self.slowest_pole.real:+.4g} "
                f"{self.slowest_pole.imag:+.4g}j 1/s, {where}; certified decay rate >= "
                f"{self.threshold:g} 1/s")
        return text + (f". {self.advice}" if self.advice else "")


def _advice(verdict, mode, design_modes):
    if verdict == "stable":
        return ""
    if mode is not None and mode > design_modes:
        return (f"mode {mode} is left out of the {design_modes}-mode design model: spillover "
                "through the fast observer; use fewer or more design modes (see "
                "recommend_design_modes), a slower fast observer (fast_observer_decay_rate) "
                "or a lower fast decay_rate")
    if mode is not None:
        return ("a designed mode: lower the fast decay_rate or fast_observer_decay_rate, or "
                "raise the sample rate")
    return ("a slow or non-oscillatory pole: check the sliding surface (bandwidth, boundary "
            "layer) and the slow observer's decay rate")


def _check_is_loop(loop, what="loop"):
    if not isinstance(loop, SampledLoop):
        raise InputTypeError(f"{what} must be a smartbeam loop (CompositeLoop, "
                             f"CompensatorLoop: build_loop), got {type(loop).__name__}")


def certify_loop(loop, *, threshold=MIN_DECAY_RATE):
    """Certify a loop: the stability of its linearised sampled-data form.

    Parameters
    ----------
    loop : SampledLoop
        Any loop (:class:`CompositeLoop`, :class:`CompensatorLoop`).
    threshold : float, optional
        Decay rate [1/s] below which a stable loop is 'marginal' (default
        :data:`MIN_DECAY_RATE`).

    Returns
    -------
    LoopCertificate

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> cert = certify_loop(paper_loop(plant_modes=6, sample_rate=2000.0))
    >>> cert.verdict, bool(cert.decay_rate > 1.0)
    ('stable', True)
    """
    threshold = _validate.real("threshold", threshold, low=0, unit="[1/s]")
    _check_is_loop(loop)
    poles = loop.linearized_poles()
    worst = complex(poles[int(np.argmax(poles.real))])
    # of a conjugate pair, the member in the upper half plane, so that the report does not
    # depend on the eigen-solver's order
    worst = complex(worst.real, abs(worst.imag))
    frequencies = np.asarray(loop.plant.natural_frequencies(), dtype=float)
    mode = None
    f_mode = math.nan
    f_pole = abs(worst.imag) / (2 * math.pi)
    nyquist = 0.5 * loop.sample_rate
    if abs(worst.imag) > 1e-6 * max(abs(worst), 1.0) and frequencies.size:
        # a mode above the Nyquist frequency appears at its alias in the sampled loop
        rate = loop.sample_rate
        folded = np.abs(frequencies - np.round(frequencies / rate) * rate)
        j = int(np.argmin(np.abs(folded - f_pole)))
        # a pole is a mode's only if it is near that mode's (folded) frequency
        if abs(folded[j] - f_pole) <= 0.3 * folded[j]:
            mode, f_mode = j + 1, float(frequencies[j])
    max_real = float(worst.real)
    verdict = "unstable" if max_real >= 0 else ("marginal" if -max_real < threshold
                                                else "stable")
    advice = _advice(verdict, mode, int(loop.model.n_modes))
    if verdict != "stable" and mode is None and f_pole > 0.25 * nyquist:
        advice = (f"a pole at {f_pole:.4g} Hz, far above the plant modes and near the Nyquist "
                  f"frequency ({nyquist:.4g} Hz): a high-frequency loop through the "
                  "controller's feedthrough and the PZT sensor's (the truncation correction) "
                  "or through the sample delay; lower the high-frequency gain of the "
                  "controller or raise the sample rate")
    return LoopCertificate(poles=poles, max_real_part=max_real, slowest_pole=worst, mode=mode,
                           mode_frequency_hz=f_mode, design_modes=int(loop.model.n_modes),
                           threshold=float(threshold), verdict=verdict, advice=advice)


def check_loop(loop, *, certify="raise", threshold=MIN_DECAY_RATE, stacklevel=2):
    """Certify ``loop`` and act on the verdict.

    Parameters
    ----------
    loop : SampledLoop
    certify : {'raise', 'warn', 'off'}, optional
        'raise': an unstable loop raises :class:`UnstableLoopError`, a marginal one
        warns (:class:`MarginalLoopWarning`); 'warn': both warn; 'off': no check.
    threshold : float, optional
        As in :func:`certify_loop`.
    stacklevel : int, optional
        Stack level of the warning, as for :func:`warnings.warn`.

    Returns
    -------
    LoopCertificate or None
        None when ``certify='off'``.
    """
    if certify not in ("raise", "warn", "off"):
        raise ValueError(f"certify must be 'raise', 'warn' or 'off', got {certify!r}")
    if certify == "off":
        return None
    cert = certify_loop(loop, threshold=threshold)
    if cert.verdict == "unstable" and certify == "raise":
        raise UnstableLoopError(f"{cert} (pass certify='warn' or 'off' to build it anyway)",
                                certificate=cert)
    if cert.verdict != "stable":
        warnings.warn(str(cert), MarginalLoopWarning, stacklevel=stacklevel + 1)
    return cert


#: The verdicts of a certificate check: the run was within the certificate's assumptions
#: and the claim held or failed, or an assumption did not hold (the claim says nothing).
VERDICTS = ("held", "failed", "outside its scope")

#: What each certificate the toolbox reports claims and assumes.
CERTIFICATE_SCOPES = {
    "loop_stability": "the sampled-data loop with the validation plant, linearised inside "
                      "the boundary layer and below the limits, is stable (certify_loop); a "
                      "run is within its scope while |sigma| < alpha and |tau|, |v_pa| stay "
                      "below their limits (the observers' own layers are not recorded in a "
                      "run)",
    "fast_pole_region": "the poles of the design model's fast subsystem closed by the PD gain "
                        "the loop runs (full-state feedback) lie in the pole region the "
                        "design asked for: not the observer-based loop, not the validation "
                        "plant's extra modes",
    "voltage_bound": "|v_pa| <= the certified bound sqrt(c K X K') while the true fast state "
                     "stays in the invariant ellipsoid x' (c X)^-1 x <= 1 of the design "
                     "model's fast subsystem (the smallest one holding the initial set)",
    "sliding_reaching": "outside the boundary layer sigma dsigma/dt <= -eta |sigma|, so "
                        "|sigma(t)| <= max(alpha, |sigma(0)| - eta t), for a rigid inertia "
                        "within the designed uncertainty delta of the model's, a total hub "
                        "disturbance (the external torque plus the flexible modes' reaction "
                        "torque) below the designed bound D, |theta_d''| <= A and |e_dot| <= E",
    "tracking_bound": "after the last entry of sigma into the boundary layer at t0, "
                      "|e(t)| <= alpha/lambda + (|e(t0)| - alpha/lambda)^+ exp(-lambda (t - "
                      "t0)) (e' = -lambda e + sigma with |sigma| < alpha); within its scope "
                      "if sigma ends the run inside the layer",
}

#: Relative allowance of the run-based tests for the sampling of the recorded signals.
_RUN_RTOL = 0.01


@dataclass(frozen=True)
class CertificateAssumption:
    """One assumption of a certificate, measured on a run or on the plant.

    Attributes
    ----------
    name : str
    value : float
        The observed number (on the plant or over the run).
    limit : float
        What the certificate assumes.
    met : bool
    detail : str
        The comparison in words, with units.
    """

    name: str
    value: float
    limit: float
    met: bool
    detail: str


@dataclass(frozen=True)
class CertificateCheck:
    """One certificate held against a simulated run.

    Attributes
    ----------
    name : str
        A key of :data:`CERTIFICATE_SCOPES`.
    scope : str
        What the certificate claims and assumes.
    verdict : {'held', 'failed', 'outside its scope'}
        'held' / 'failed': every assumption was met on this plant and run, and the claim
        held / did not hold; 'outside its scope': an assumption was not met (see
        ``assumptions``) or the loop has no such certificate, so the claim says nothing
        about this run.
    margin : float
        Certified value / observed value (> 1: the claim held with room), NaN if none.
    detail : str
        The numbers behind the verdict.
    value : float
        The run's number the claim is about (NaN if none).
    bound : float
        The certified number (NaN if none).
    assumptions : tuple of CertificateAssumption
        Each assumption with its measured value.
    """

    name: str
    scope: str
    verdict: str
    margin: float
    detail: str
    value: float = math.nan
    bound: float = math.nan
    assumptions: tuple = ()

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"CertificateCheck.verdict must be one of {VERDICTS}, got "
                             f"{self.verdict!r}")

    @property
    def holds(self) -> bool | None:
        """True if held, False if failed, None if the run was outside its scope."""
        return None if self.verdict == VERDICTS[2] else self.verdict == "held"

    @property
    def in_scope(self) -> bool:
        """Whether every assumption held (the verdict is 'held' or 'failed')."""
        return self.verdict != VERDICTS[2]


@dataclass(frozen=True)
class CertificateReport:
    """Every certificate of a loop, checked against one simulated run.

    Attributes
    ----------
    checks : list of CertificateCheck
    """

    checks: list

    def check(self, name):
        """The :class:`CertificateCheck` called ``name``."""
        for c in self.checks:
            if c.name == name:
                return c
        raise ValueError(f"no certificate {name!r}; have {[c.name for c in self.checks]}")

    def to_dict(self):
        """Plain-python form."""
        return {c.name: {"verdict": c.verdict, "holds": c.holds, "margin": c.margin,
                         "value": c.value, "bound": c.bound, "detail": c.detail,
                         "scope": c.scope,
                         "assumptions": {a.name: {"value": a.value, "limit": a.limit,
                                                  "met": a.met, "detail": a.detail}
                                         for a in c.assumptions}}
                for c in self.checks}

    def __str__(self):
        lines = []
        for c in self.checks:
            verdict = {"held": "held", "failed": "FAILED"}.get(c.verdict, "outside its scope")
            lines.append(f"{verdict}  {c.name}: {c.detail}  [covers: {c.scope}]")
        return "\n".join(lines)


def _reaction_torque(loop, response):
    """The flexible modes' reaction torque on the hub, -M_tq q'' [N m], along the run."""
    plant = loop.plant
    sys = loop.plant_data()
    x = np.asarray(response.states)  # (n_p, T)
    u = np.asarray(response.inputs)  # (2, T): applied torque (with disturbance), voltage
    x_dot = np.asarray(sys.A) @ x + np.asarray(sys.B) @ u
    n_q = plant.n_modes
    q_ddot = x_dot[2 + n_q:2 + 2 * n_q]
    m_tq = np.asarray(plant.M)[0, 1:1 + n_q]
    return -(m_tq @ q_ddot)


def _ratio(bound, value):
    return float(bound) / max(float(value), 1e-300)


def _last_entry(inside):
    """Index of the last entry of a boolean run into True (0 if always True), or None if
    the run ends outside."""
    if not inside.size or not inside[-1]:
        return None
    outside = np.nonzero(~inside)[0]
    return 0 if not outside.size else int(outside[-1]) + 1


def _linear_region(loop, out):
    """Boolean per sample: inside the slow law's boundary layer and below the limits."""
    sigma = np.asarray(out["sigma"])
    inside = np.abs(sigma) < loop.slow_law.boundary_layer
    tau_max = loop.torque_limit
    if math.isfinite(tau_max):
        inside &= np.abs(np.asarray(out["tau"])) < tau_max * (1 - 1e-12)
    v_max = loop.fast_channel.voltage_limit
    if loop.pzt_on and math.isfinite(v_max) and v_max > 0:
        inside &= np.abs(np.asarray(out["v_pa"])) < v_max * (1 - 1e-12)
    return inside


def _check_loop_stability(loop, response):
    out, t = response.outputs, np.asarray(response.time)
    cert = certify_loop(loop)
    scope = CERTIFICATE_SCOPES["loop_stability"]
    margin = math.nan if cert.max_real_part >= 0 else cert.decay_rate / max(cert.threshold,
                                                                           1e-300)
    pole = f"slowest linearised pole {cert.slowest_pole.real:.4g} 1/s ({cert.verdict})"
    inside = _linear_region(loop, out)
    dt = np.diff(t, append=t[-1] + (t[1] - t[0] if t.size > 1 else 0.0))
    time_out = float(np.sum(dt[~inside]))
    region = CertificateAssumption(
        "linear_region", time_out, 0.0, time_out == 0.0,
        f"{time_out:.4g} s of the run outside the boundary layer or at a limit")
    if not cert.stable:
        return CertificateCheck("loop_stability", scope, "failed", margin,
                                f"{pole}: the linearised loop itself is unstable",
                                cert.max_real_part, -cert.threshold, (region,))
    if time_out > 0:
        first = float(t[int(np.argmax(~inside))])
        back = _last_entry(inside)
        end = ("and ended there" if back is None else
               f"back in it from t = {t[back]:.4g} s")
        return CertificateCheck(
            "loop_stability", scope, VERDICTS[2], margin,
            f"{pole}; the run spent {time_out:.4g} s outside the linear region (left it at "
            f"t = {first:.4g} s, {end}), where the linearisation says nothing",
            cert.max_real_part, -cert.threshold, (region,))
    return CertificateCheck("loop_stability", scope, "held", margin,
                            f"{pole}; the whole run inside the linear region",
                            cert.max_real_part, -cert.threshold, (region,))


def _check_fast_region(loop, law):
    scope = CERTIFICATE_SCOPES["fast_pole_region"]
    fast = None if law is None else getattr(law, "fast", None)
    if fast is None or not fast.requirements:
        return CertificateCheck("fast_pole_region", scope, VERDICTS[2], math.nan,
                                "no designed fast feedback (no pole region to check)")

    # the gain the loop's fast channel runs (its coefficients on the fast estimate)
    n = loop.model.n_modes
    gain = -np.asarray(loop.fast_channel.C, dtype=float)[:2 * n].reshape(1, -1)
    sys = loop.model.fast_data
    b_v = np.asarray(sys.B, dtype=float)[:, [sys.find_input("v_pa")]]
    poles = np.linalg.eigvals(np.asarray(sys.A, dtype=float) - b_v @ gain)
    got = closed_loop_metrics(poles)
    req = fast.requirements
    misses, parts, ratios = [], [], []
    if req.get("decay_rate") is not None:
        parts.append(f"decay {got['decay_rate']:.4g} 1/s (required >= {req['decay_rate']:g})")
        ratios.append(_ratio(got["decay_rate"], req["decay_rate"]))
        if got["decay_rate"] < req["decay_rate"] * (1 - 1e-6):
            misses.append("decay rate")
    if req.get("min_damping") is not None:
        parts.append(f"damping {got['min_damping']:.4g} (required >= {req['min_damping']:g})")
        ratios.append(_ratio(got["min_damping"], req["min_damping"]))
        if got["min_damping"] < req["min_damping"] - 1e-6:
            misses.append("damping")
    if req.get("max_frequency") is not None:
        parts.append(f"|pole| {got['max_frequency']:.4g} rad/s (required <= "
                     f"{req['max_frequency']:g})")
        ratios.append(_ratio(req["max_frequency"], got["max_frequency"]))
        if got["max_frequency"] > req["max_frequency"] * (1 + 1e-6):
            misses.append("largest pole modulus")
    if got["decay_rate"] <= 0:
        misses.append("stability")
    if not parts:
        parts.append(f"decay {got['decay_rate']:.4g} 1/s (no region required)")
    verdict = "failed" if misses else "held"
    detail = ("the fast loop of the gain the loop runs: " + ", ".join(parts)
              + (f"; misses: {', '.join(misses)}" if misses else ""))
    return CertificateCheck("fast_pole_region", scope, verdict,
                            min(ratios) if ratios else math.nan, detail,
                            got["decay_rate"], req.get("decay_rate") or math.nan)


def _check_voltage(loop, law, out):
    scope = CERTIFICATE_SCOPES["voltage_bound"]
    fast = None if law is None else getattr(law, "fast", None)
    achieved = {} if fast is None else dict(fast.achieved or {})
    peak_v = float(np.max(np.abs(out["v_pa"])))
    bound = achieved.get("peak_voltage_bound")
    if fast is None or bound is None or fast.X is None:
        return CertificateCheck("voltage_bound", scope, VERDICTS[2], math.nan,
                                f"no voltage certificate; peak {peak_v:.4g} V", peak_v)
    n = loop.model.n_modes
    x_f = np.vstack([[out[f"z_f{j + 1}"] for j in range(n)],
                     [out[f"eps_dz_f{j + 1}"] for j in range(n)]])
    # the certified set is the smallest multiple c X of the certificate holding the
    # initial set: the bound is max |K x| on it, sqrt(c K X K')
    k = np.asarray(fast.gain, dtype=float).reshape(1, -1)
    c = bound**2 / float((k @ fast.X @ k.T).item())
    levels = np.einsum("it,ij,jt->t", x_f, np.linalg.inv(c * fast.X), x_f)
    level = float(np.max(levels))
    t = np.asarray(out["theta"]).size
    first = int(np.argmax(levels > 1.0)) if level > 1.0 else t
    member = CertificateAssumption(
        "ellipsoid_membership", level, 1.0, level <= 1.0,
        f"the true fast state reached {level:.3g} x the invariant ellipsoid")
    numbers = f"certified {bound:.4g} V, run peak {peak_v:.4g} V"
    if level > 1.0:
        return CertificateCheck(
            "voltage_bound", scope, VERDICTS[2], _ratio(bound, peak_v),
            f"{numbers}; the true fast state left the invariant ellipsoid (reached {level:.3g} "
            f"x it, first at sample {first}): the bound says nothing about this run",
            peak_v, bound, (member,))
    verdict = "held" if peak_v <= bound else "failed"
    return CertificateCheck(
        "voltage_bound", scope, verdict, _ratio(bound, peak_v),
        f"{numbers}; the true fast state stayed in the invariant ellipsoid (at most "
        f"{level:.3g} x it)", peak_v, bound, (member,))


def _check_reaching(loop, response, trajectory):
    scope = CERTIFICATE_SCOPES["sliding_reaching"]
    out, t = response.outputs, np.asarray(response.time)
    slow = loop.slow_law
    d_bound, delta = slow.disturbance_bound, slow.inertia_uncertainty
    if not (math.isfinite(d_bound) and math.isfinite(delta)):
        return CertificateCheck("sliding_reaching", scope, VERDICTS[2], math.nan,
                                "the slow law records no design bounds (D, delta)")
    assumptions = []
    m_plant = float(np.asarray(loop.plant.M)[0, 0])
    off = abs(m_plant / slow.inertia - 1.0)
    assumptions.append(CertificateAssumption(
        "inertia", off, delta, off <= delta * (1 + 1e-9),
        f"plant rigid inertia {m_plant:.4g} kg m^2 is {100 * off:.3g} % off the model's "
        f"{slow.inertia:.4g} (designed for {100 * delta:.3g} %)"))
    reaction = _reaction_torque(loop, response)
    total = float(np.max(np.abs(reaction + np.asarray(out["disturbance"]))))
    assumptions.append(CertificateAssumption(
        "disturbance", total, d_bound, total <= d_bound,
        f"hub disturbance plus flexible reaction torque peaked at {total:.4g} N m "
        f"(reaction alone {float(np.max(np.abs(reaction))):.4g} N m; designed D = "
        f"{d_bound:.4g} N m)"))
    a_bound, e_bound = slow.max_reference_acceleration, slow.max_error_rate
    if math.isfinite(a_bound):
        acc = float(np.max(np.abs(trajectory.sample(t)[2])))
        assumptions.append(CertificateAssumption(
            "reference_acceleration", acc, a_bound, acc <= a_bound * (1 + 1e-9),
            f"max |theta_d''| {acc:.4g} rad/s^2 (designed A = {a_bound:.4g})"))
    if math.isfinite(e_bound):
        e_dot = float(np.max(np.abs(np.asarray(out["theta_dot_hat"])
                                    - np.asarray(out["theta_dot_d"]))))
        assumptions.append(CertificateAssumption(
            "error_rate", e_dot, e_bound, e_dot <= e_bound,
            f"max |e_dot| (as the law sees it) {e_dot:.4g} rad/s (designed E = "
            f"{e_bound:.4g})"))
    # the claim: |sigma(t)| <= max(alpha, |sigma(0)| - eta t)
    sigma = np.abs(np.asarray(out["sigma"]))
    alpha, eta = slow.boundary_layer, slow.reaching_rate
    eta = eta if math.isfinite(eta) else 0.0
    envelope = np.maximum(alpha, sigma[0] - eta * (t - t[0]))
    ratio = float(np.max(sigma / envelope))
    claim = ratio <= 1.0 + _RUN_RTOL
    numbers = (f"max |sigma| / max(alpha, |sigma(0)| - eta t) = {ratio:.3g} "
               f"(alpha = {alpha:.4g} rad/s, eta = {eta:.4g} rad/s^2)")
    broken = [a for a in assumptions if not a.met]
    if broken:
        return CertificateCheck(
            "sliding_reaching", scope, VERDICTS[2], _ratio(1.0, ratio),
            "; ".join(a.detail for a in broken) + f": outside the assumptions ({numbers})",
            ratio, 1.0, tuple(assumptions))
    return CertificateCheck(
        "sliding_reaching", scope, "held" if claim else "failed", _ratio(1.0, ratio),
        numbers + "; every assumption met (" + "; ".join(a.detail for a in assumptions) + ")",
        ratio, 1.0, tuple(assumptions))


def _check_tracking(loop, out, t):
    scope = CERTIFICATE_SCOPES["tracking_bound"]
    slow = loop.slow_law
    alpha, lam = slow.boundary_layer, slow.slope
    bound_e = slow.tracking_error_bound
    sigma = np.asarray(out["sigma"])
    entry = _last_entry(np.abs(sigma) < alpha)
    if entry is None:
        return CertificateCheck(
            "tracking_bound", scope, VERDICTS[2], math.nan,
            f"sigma ends the run outside the boundary layer (|sigma| = {abs(sigma[-1]):.4g}, "
            f"alpha = {alpha:.4g} rad/s): no entry to measure from", math.nan, bound_e)
    error = np.abs(np.asarray(out["theta"]) - np.asarray(out["theta_d"]))
    t0 = float(t[entry])
    after = error[entry:]
    envelope = bound_e + max(error[entry] - bound_e, 0.0) * np.exp(-lam * (t[entry:] - t0))
    ratio = float(np.max(after / envelope))
    worst = float(np.max(after))
    verdict = "held" if ratio <= 1.0 + _RUN_RTOL else "failed"
    return CertificateCheck(
        "tracking_bound", scope, verdict, _ratio(1.0, ratio),
        f"alpha/lambda = {bound_e:.4g} rad; last entry into the layer at t = {t0:.4g} s "
        f"(|e| = {error[entry]:.4g} rad), largest |e| after it {worst:.4g} rad, at most "
        f"{ratio:.3g} x the bound's envelope", worst, bound_e)


def check_certificates(loop, response, trajectory):
    """Hold every certificate of a loop against a simulated run of it.

    Each certificate's assumptions are measured on the plant and the run (the plant's
    rigid inertia against the design's uncertainty, the hub disturbance and reaction
    torque against the designed bound, the fast state's membership of the invariant
    ellipsoid over the whole run, the linear region of the run, the pole region of the gain
    the loop runs); when they hold, the claim is tested on the run.

    Parameters
    ----------
    loop : SampledLoop
    response : control.TimeResponseData
        ``loop.simulate(trajectory, ...)``.
    trajectory : QuinticTrajectory
        The reference of the run (its acceleration is an assumption of the reaching
        condition).

    Returns
    -------
    CertificateReport
        One :class:`CertificateCheck` per certificate of :data:`CERTIFICATE_SCOPES`, each
        'held', 'failed' or 'outside its scope' (:data:`VERDICTS`) with its numbers.

    See Also
    --------
    certify_loop : the linearised loop's certificate.

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> loop = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> traj = QuinticTrajectory.paper()
    >>> report = check_certificates(loop, loop.simulate(traj, 2.5), traj)
    >>> report.check("loop_stability").verdict
    'held'
    """
    _check_is_loop(loop)
    if not hasattr(response, "outputs") or not hasattr(response, "output_labels"):
        raise InputTypeError(f"response must be the control.TimeResponseData of "
                             f"loop.simulate, got {type(response).__name__}")
    if not hasattr(trajectory, "sample"):
        raise InputTypeError(f"trajectory must be the run's reference (a QuinticTrajectory), "
                             f"got {type(trajectory).__name__}")
    out, t = response.outputs, np.asarray(response.time)
    law = getattr(loop, "controller", None)
    checks = [_check_loop_stability(loop, response), _check_fast_region(loop, law),
              _check_voltage(loop, law, out), _check_reaching(loop, response, trajectory),
              _check_tracking(loop, out, t)]
    return CertificateReport(checks)
