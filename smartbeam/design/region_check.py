"""The numpy check of an achieved pole region: the closed-loop metrics of a set of poles
and the requirements they miss. Every LMI design (:mod:`smartbeam.design.lmi`,
:mod:`smartbeam.design.extended_lmi`) checks its answer with it before returning."""

from __future__ import annotations

import numpy as np

__all__ = ["closed_loop_metrics", "region_violations"]

#: Relative tolerance of the check (the solvers' feasibility tolerance is about 1e-8).
_CHECK_RTOL = 1e-9


def region_violations(spec, ach, gain, omega):
    """The requirements of ``spec`` that the achieved metrics ``ach`` (numpy) miss, as
    messages; sets ``ach['gain_norm']``."""
    bad, tol_f = [], _CHECK_RTOL * max(omega, ach["max_frequency"])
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
    ach["gain_norm"] = float(np.linalg.norm(gain, 2))
    if spec.get("max_gain") is not None and ach["gain_norm"] > spec["max_gain"] * (1 + 1e-7):
        bad.append(f"gain norm {ach['gain_norm']:.6g} > {spec['max_gain']:.6g}")
    return bad


def closed_loop_metrics(poles):
    """The decay rate, the smallest damping ratio and the largest modulus of ``poles``."""
    poles = np.asarray(poles, dtype=complex)
    mod = np.abs(poles)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = np.where(mod > 0, -poles.real / np.where(mod > 0, mod, 1.0), 1.0)
    return {
        "decay_rate": float(-np.max(poles.real)),
        "min_damping": float(np.min(zeta)),
        "max_frequency": float(np.max(mod)),
    }
