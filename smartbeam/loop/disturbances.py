"""Measurement imperfections and disturbance torque of a simulated run."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Disturbances"]


@dataclass(frozen=True)
class Disturbances:
    """Measurement imperfections and disturbance torque, reproducible from a seed.

    Parameters
    ----------
    sensor_noise : float, optional
        RMS white noise added to the sensor voltage at every sample [V].
    encoder_resolution : float, optional
        Quantisation step of the hub-angle encoder [rad] (0: ideal).
    torque : float, optional
        Constant disturbance torque on the hub from ``torque_start`` on [N m].
    torque_start : float, optional
        Time the constant disturbance starts [s].
    torque_rate : float, optional
        Slope of a ramp disturbance [N m/s]: from ``torque_start`` on the disturbance
        torque is ``torque + torque_rate (t - torque_start)`` (a slowly varying load).
    torque_noise : float, optional
        RMS white torque noise, held over each sample [N m].
    seed : int, optional
        Seed of the random generator (numpy ``default_rng``).

    Examples
    --------
    >>> import numpy as np
    >>> dist = Disturbances(sensor_noise=0.01, encoder_resolution=2 * np.pi / 16384, seed=1)
    >>> noise, torque = dist.sample(np.linspace(0.0, 1.0, 5))
    >>> noise.shape, float(dist.quantise(0.001) / dist.encoder_resolution)
    ((5,), 3.0)
    """

    sensor_noise: float = 0.0
    encoder_resolution: float = 0.0
    torque: float = 0.0
    torque_start: float = 0.0
    torque_noise: float = 0.0
    seed: int = 0
    torque_rate: float = 0.0

    def __post_init__(self):
        for name in ("sensor_noise", "encoder_resolution", "torque_noise", "torque_start"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"Disturbances.{name} must be a finite number >= 0, "
                                 f"got {value!r}")
        for name in ("torque", "torque_rate"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, (int, float))
                                               and math.isfinite(value)):
                raise ValueError(f"Disturbances.{name} must be a finite number, got {value!r}")

    def sample(self, t):
        """(sensor noise, disturbance torque) arrays on the sample grid ``t``."""
        rng = np.random.default_rng(self.seed)
        noise = self.sensor_noise * rng.standard_normal(t.size)
        torque = self.deterministic_torque(t)
        torque = torque + self.torque_noise * rng.standard_normal(t.size)
        return noise, torque

    def deterministic_torque(self, t):
        """The disturbance torque without its noise [N m]: the step and the ramp."""
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.torque_start,
                        self.torque + self.torque_rate * (t - self.torque_start), 0.0)

    def quantise(self, theta):
        """Encoder reading of ``theta``."""
        if self.encoder_resolution == 0:
            return theta
        return np.round(np.asarray(theta) / self.encoder_resolution) * self.encoder_resolution
