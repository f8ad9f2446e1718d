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
from ..exceptions import InputTypeError, MarginalLoopWarning, UnstableLoopError
from ..model.shapes import MAX_MODES

__all__ = [
    "CERTIFICATE_SCOPES",
    "MIN_DECAY_RATE",
    "CertificateCheck",
    "CertificateReport",
    "LoopCertificate",
    "ModeRecommendation",
    "certify_loop",
    "check_certificates",
    "check_loop",
    "recommend_design_modes",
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
    from .base import SampledLoop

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
    if not (isinstance(threshold, (int, float)) and math.isfinite(threshold)
            and threshold >= 0):
        raise ValueError(f"threshold must be a finite number >= 0 [1/s], got {threshold!r}")
    _check_is_loop(loop)
    poles = loop.linearized_poles()
    worst = complex(poles[int(np.argmax(poles.real))])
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


@dataclass(frozen=True)
class ModeRecommendation:
    """Certified decay of the loop for each design-model mode count.

    Attributes
    ----------
    rows : list of dict
        One per candidate: ``design_modes``, ``verdict``, ``decay_rate_per_s``,
        ``mode`` (plant mode of the slowest pole) and ``error`` (why no loop was built,
        e.g. an infeasible design) or None.
    best : int or None
        The mode count with the largest certified decay rate among the stable loops.
    """

    rows: list
    best: int | None

    def __str__(self):
        lines = ["design modes  verdict    slowest decay [1/s]  near plant mode"]
        for r in self.rows:
            if r["error"]:
                lines.append(f"{r['design_modes']:>12}  -          ({r['error']})")
                continue
            mode = "-" if r["mode"] is None else str(r["mode"])
            lines.append(f"{r['design_modes']:>12}  {r['verdict']:<9}  "
                         f"{r['decay_rate_per_s']:>19.4g}  {mode:>15}")
        lines.append(f"recommended: {self.best} design modes" if self.best is not None
                     else "no candidate gives a stable loop")
        return "\n".join(lines)


def recommend_design_modes(params=None, *, candidates=(1, 2, 3, 4, 5, 6), plant_modes=10,
                           sample_rate=10_000.0, **requirements):
    """Design with each mode count and certify the loop it forms with the validation plant.

    More design modes is not always better: every mode the design model keeps widens the
    fast observer's band and its spillover into the modes it leaves out (see the theory
    page). This tries each count with the same requirements and recommends the one with
    the best certified margin.

    Parameters
    ----------
    params : ArmParameters, optional
        Default :meth:`ArmParameters.paper`.
    candidates : sequence of int, optional
        Design-model mode counts to try.
    plant_modes : int, optional
        Modes of the validation plant (default 10).
    sample_rate : float, optional
        Loop rate [Hz].
    **requirements
        Design requirements (the keys of :data:`smartbeam.design.DEFAULT_REQUIREMENTS`).

    Returns
    -------
    ModeRecommendation

    Examples
    --------
    >>> rec = recommend_design_modes(candidates=(2, 3), plant_modes=6, sample_rate=4000.0)
    >>> [r["design_modes"] for r in rec.rows], rec.best in (2, 3)
    ([2, 3], True)
    """
    from ..design import default_design
    from ..exceptions import SmartbeamError
    from ..model import ArmParameters, FlexibleArm, split
    from .factory import build_loop

    params = ArmParameters.paper() if params is None else params
    if isinstance(candidates, (str, bytes)) or not hasattr(candidates, "__iter__"):
        raise InputTypeError(f"candidates must be a sequence of mode counts, got "
                             f"{type(candidates).__name__}")
    candidates = [_validate.integer("candidates[]", n, low=1, high=MAX_MODES)
                  for n in candidates]
    if not candidates:
        raise ValueError("candidates must hold at least one mode count")
    rows = []
    for n in candidates:
        row = {"design_modes": int(n), "verdict": None, "decay_rate_per_s": math.nan,
               "mode": None, "error": None}
        try:
            design = default_design(split(FlexibleArm(params, int(n))), **requirements)
            cert = certify_loop(build_loop(design, params, plant_modes=max(plant_modes, n),
                                           sample_rate=sample_rate, certify="off"))
            row.update(verdict=cert.verdict, decay_rate_per_s=cert.decay_rate, mode=cert.mode)
        except (SmartbeamError, ValueError) as err:
            row["error"] = str(err).split(";")[0]
        rows.append(row)
    stable = [r for r in rows if r["verdict"] in ("stable", "marginal")]
    best = max(stable, key=lambda r: r["decay_rate_per_s"])["design_modes"] if stable else None
    return ModeRecommendation(rows=rows, best=best)


#: What each certificate the toolbox reports covers (model, feedback, forcing).
CERTIFICATE_SCOPES = {
    "loop_stability": "the sampled-data loop with the validation plant, linearised inside "
                      "every boundary layer and below the limits (certify_loop)",
    "fast_pole_region": "the design model's fast subsystem under full-state feedback "
                        "(design_fast_feedback): not the observer-based loop, not the "
                        "validation plant's extra modes",
    "voltage_bound": "the design model's fast subsystem under full-state feedback, "
                     "unforced, from the initial set (the invariant ellipsoid "
                     "x' (c X)^-1 x <= 1 that holds it)",
    "sliding_reaching": "the rigid slow model with an inertia within the designed "
                        "uncertainty and a total hub disturbance below the designed bound D; "
                        "the flexible reaction torque on the hub counts as disturbance",
    "tracking_bound": "|e| <= alpha / lambda once sigma is inside the boundary layer, under "
                      "the reaching condition's assumptions",
}


@dataclass(frozen=True)
class CertificateCheck:
    """One certificate held against a simulated run.

    Attributes
    ----------
    name : str
        A key of :data:`CERTIFICATE_SCOPES`.
    scope : str
        What the certificate covers.
    holds : bool or None
        Whether the run stayed within it (None: not applicable to this loop).
    margin : float
        Certified value / observed value (> 1: held with room to spare), NaN if n/a.
    detail : str
        The numbers behind the verdict.
    """

    name: str
    scope: str
    holds: bool | None
    margin: float
    detail: str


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
        return {c.name: {"holds": c.holds, "margin": c.margin, "detail": c.detail,
                         "scope": c.scope} for c in self.checks}

    def __str__(self):
        lines = []
        for c in self.checks:
            verdict = "n/a " if c.holds is None else ("held" if c.holds else "FAIL")
            lines.append(f"{verdict}  {c.name}: {c.detail}  [covers: {c.scope}]")
        return "\n".join(lines)


def _reaction_torque(loop, response):
    """The flexible modes' reaction torque on the hub, -M_tq q'' [N m], along the run."""
    plant = loop.plant
    sys = loop.plant_system()
    x = np.asarray(response.states)  # (n_p, T)
    u = np.asarray(response.inputs)  # (2, T): applied torque (with disturbance), voltage
    x_dot = np.asarray(sys.A) @ x + np.asarray(sys.B) @ u
    n_q = plant.n_modes
    q_ddot = x_dot[2 + n_q:2 + 2 * n_q]
    m_tq = np.asarray(plant.M)[0, 1:1 + n_q]
    return -(m_tq @ q_ddot)


def check_certificates(loop, response, trajectory):
    """Hold every certificate of a loop against a simulated run of it.

    Parameters
    ----------
    loop : SampledLoop
    response : control.TimeResponseData
        ``loop.simulate(trajectory, ...)``.
    trajectory : QuinticTrajectory

    Returns
    -------
    CertificateReport
        One :class:`CertificateCheck` per certificate of :data:`CERTIFICATE_SCOPES`: which
        held in this run, by what margin, and what each covers.

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> loop = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> traj = QuinticTrajectory.paper()
    >>> report = check_certificates(loop, loop.simulate(traj, 2.5), traj)
    >>> report.check("loop_stability").holds
    True
    """
    _check_is_loop(loop)
    if not hasattr(response, "outputs") or not hasattr(response, "output_labels"):
        raise InputTypeError(f"response must be the control.TimeResponseData of "
                             f"loop.simulate, got {type(response).__name__}")
    out = response.outputs
    checks = []
    cert = certify_loop(loop)
    checks.append(CertificateCheck(
        "loop_stability", CERTIFICATE_SCOPES["loop_stability"], cert.stable,
        math.nan if cert.max_real_part >= 0 else cert.decay_rate / max(cert.threshold, 1e-300),
        f"slowest linearised pole {cert.slowest_pole.real:.4g} 1/s ({cert.verdict})"))

    law = getattr(loop, "controller", None)
    fast = None if law is None else law.fast
    achieved = {} if fast is None else dict(fast.achieved or {})
    if fast is not None and "decay_rate" in achieved:
        required = (fast.requirements or {}).get("decay_rate")
        checks.append(CertificateCheck(
            "fast_pole_region", CERTIFICATE_SCOPES["fast_pole_region"], True,
            math.nan if not required else achieved["decay_rate"] / required,
            f"design-model decay {achieved['decay_rate']:.4g} 1/s (required {required}); the "
            f"validation loop's slowest pole is {cert.slowest_pole.real:.4g} 1/s"))
    else:
        checks.append(CertificateCheck("fast_pole_region", CERTIFICATE_SCOPES["fast_pole_region"],
                                       None, math.nan, "no LMI fast-feedback design"))

    peak_v = float(np.max(np.abs(out["v_pa"])))
    bound = achieved.get("peak_voltage_bound")
    if fast is not None and bound is not None and fast.X is not None:
        n = loop.model.n_modes
        x_f = np.vstack([[out[f"z_f{j + 1}"] for j in range(n)],
                         [out[f"eps_dz_f{j + 1}"] for j in range(n)]])
        # the certified set is the smallest multiple c X of the certificate holding the
        # initial set: the bound is max |K x| on it, sqrt(c K X K')
        k = np.asarray(fast.gain, dtype=float).reshape(1, -1)
        c = bound**2 / float((k @ fast.X @ k.T).item())
        level = float(np.max(np.einsum("it,ij,jt->t", x_f, np.linalg.inv(c * fast.X), x_f)))
        checks.append(CertificateCheck(
            "voltage_bound", CERTIFICATE_SCOPES["voltage_bound"], peak_v <= bound,
            bound / max(peak_v, 1e-300),
            f"certified {bound:.4g} V, run peak {peak_v:.4g} V; the true fast state reached "
            f"{level:.3g} x the invariant ellipsoid ({'inside' if level <= 1 else 'outside'}: "
            "the certificate's assumptions " + ("held" if level <= 1 else "did not hold") + ")"))
    else:
        checks.append(CertificateCheck("voltage_bound", CERTIFICATE_SCOPES["voltage_bound"],
                                       None, math.nan, f"no voltage certificate; peak "
                                       f"{peak_v:.4g} V"))

    slow = loop.slow_law
    reaction = _reaction_torque(loop, response)
    disturbance = np.asarray(out["disturbance"])
    total = float(np.max(np.abs(reaction + disturbance)))
    d_bound = slow.disturbance_bound
    if math.isfinite(d_bound):
        checks.append(CertificateCheck(
            "sliding_reaching", CERTIFICATE_SCOPES["sliding_reaching"], total <= d_bound,
            d_bound / max(total, 1e-300),
            f"designed disturbance bound D = {d_bound:.4g} N m; hub disturbance plus flexible "
            f"reaction torque peaked at {total:.4g} N m (reaction alone "
            f"{float(np.max(np.abs(reaction))):.4g} N m)"))
    else:
        checks.append(CertificateCheck("sliding_reaching", CERTIFICATE_SCOPES["sliding_reaching"],
                                       None, math.nan, "the slow law records no design bound"))

    t = response.time
    sigma = np.asarray(out["sigma"])
    inside = np.nonzero(np.abs(sigma) < slow.boundary_layer)[0]
    error = np.abs(np.asarray(out["theta"]) - np.asarray(out["theta_d"]))
    bound_e = slow.tracking_error_bound
    if inside.size:
        worst = float(np.max(error[inside[0]:]))
        checks.append(CertificateCheck(
            "tracking_bound", CERTIFICATE_SCOPES["tracking_bound"], worst <= bound_e,
            bound_e / max(worst, 1e-300),
            f"alpha/lambda = {bound_e:.4g} rad; largest |e| after entering the layer at "
            f"t = {t[inside[0]]:.3g} s: {worst:.4g} rad"))
    else:
        checks.append(CertificateCheck("tracking_bound", CERTIFICATE_SCOPES["tracking_bound"],
                                       False, 0.0, "sigma never entered the boundary layer"))
    del trajectory  # the run's own reference (theta_d) is what the bounds are checked on
    return CertificateReport(checks)
