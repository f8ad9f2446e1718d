"""What every sampled-data loop shares."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..trajectory import QuinticTrajectory  # noqa: F401
from .disturbances import Disturbances


@dataclass(frozen=True)
class _Run:
    t: np.ndarray
    n_steps: int
    disturbances: Disturbances
    reference: tuple
    noise: np.ndarray
    torque: np.ndarray
    history: np.ndarray


def _run_setup(loop, trajectory, t_end, disturbances, initial_state, *, n_scalars):
    """Checks, sample grid, reference, seeded disturbances and the history buffer
    (first row: plant at ``initial_state`` or at rest at ``theta_0``, observer at rest at
    the initial hub angle) shared by the sampled loops."""
    if t_end is None:
        t_end = trajectory.t_f + 3.0
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a finite number > 0 [s], got {t_end!r}")
    dist = Disturbances() if disturbances is None else disturbances
    n_steps = round(t_end * loop.sample_rate)
    t = np.arange(n_steps + 1) * loop.dt
    noise, torque = dist.sample(t)
    n_x, n_p = loop._n_x, loop._n_p
    history = np.zeros((n_steps + 1, n_x + n_scalars))
    if initial_state is None:
        history[0, 0] = trajectory.theta_0
    else:
        history[0, :n_p] = np.asarray(initial_state, dtype=float)
    history[0, n_p] = history[0, 0]
    return _Run(t, n_steps, dist, trajectory.sample(t), noise, torque, history)


def _zoh(a, b, dt):
    n, m = a.shape[0], b.shape[1]
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a * dt
    block[:n, n:] = b * dt
    expm = scipy.linalg.expm(block)
    return expm[:n, :n], expm[:n, n:]
