"""The slow sliding-mode loop with a linear output-feedback compensator on the PZT
(a :class:`~smartbeam.loop.base.SampledLoop`)."""

from __future__ import annotations

import math

import numpy as np

from .. import _validate
from .._lazy import control
from ..gains import SlidingModeDesign
from .base import SampledLoop
from .discretize import zoh
from .layout import DEFAULT_SAMPLE_RATE, FastChannel
from .observers import SlidingModeObserver

__all__ = ["CompensatorLoop"]


class CompensatorLoop(SampledLoop):
    """The slow sliding-mode loop plus a linear output-feedback compensator v_ps -> v_pa.

    Same plant discretisation (exact ZOH), slow law, slow observer, measurement
    model (quantised encoder, noisy sensor) and saturations as
    :class:`~smartbeam.loop.composite.CompositeLoop`; the fast observer and the PD law
    are replaced by the compensator, discretised with a zero-order hold on the
    measured sensor voltage (``x_c[k+1] = A_d x_c[k] + B_d v_ps_m[k]``,
    ``v_pa[k] = sat(C_d x_c[k] + D_d v_ps_m[k])``).

    Parameters
    ----------
    plant : FlexibleArm
    model : TwoTimeScaleModel
        Design model (the slow observer's and the slow law's model).
    slow : SlidingModeDesign
    slow_observer : SlidingModeObserver
    compensator : control.StateSpace
        SISO, input ``v_ps``, output ``v_pa``; continuous time (discretised here)
        or discrete with ``dt = 1 / sample_rate``.
    voltage_limit : float, optional
        Saturation of ``v_pa`` [V] (default the plant's ``voltage_limit``).
    sample_rate : float, optional
        Loop rate [Hz] (default 10 kHz).
    delay_samples : float, optional
        Samples from a measurement to the command computed from it acting on the plant,
        0 (default) to 1 (see :class:`~smartbeam.loop.SampledLoop`).
    observer_form : {'predictor', 'current'}, optional
        The slow law uses the slow observer's prediction or its current estimate (the
        compensator reads ``v_ps_m`` at once through its D in either case).
    computation_delay : float, optional
        Deprecated alias of ``delay_samples`` (it warns).

    Examples
    --------
    >>> from smartbeam import QuinticTrajectory, paper_loop
    >>> from smartbeam.design import ppf_compensator
    >>> base = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> loop = CompensatorLoop(base.plant, base.model, base.controller.slow,
    ...                        base.slow_observer, ppf_compensator(41.9, 0.3, 20.0),
    ...                        sample_rate=2000.0)
    >>> resp = loop.simulate(QuinticTrajectory.paper(), 2.5)
    >>> round(float(resp.outputs["theta"][-1]), 3)
    1.047
    """

    kind = "compensator_loop"

    def __init__(self, plant, model, slow: SlidingModeDesign,
                 slow_observer: SlidingModeObserver, compensator, *, voltage_limit=None,
                 sample_rate=DEFAULT_SAMPLE_RATE, delay_samples=0, observer_form="predictor",
                 computation_delay=None):
        if not isinstance(compensator, control.StateSpace) or compensator.ninputs != 1 \
                or compensator.noutputs != 1:
            raise ValueError("compensator must be a SISO control.StateSpace (v_ps -> v_pa)")
        if not plant.has_actuator or not plant.has_sensor:
            raise ValueError("the plant needs an actuator and a sensor patch")
        limit = plant.params.voltage_limit if voltage_limit is None else voltage_limit
        limit = _validate.real("voltage_limit", limit, low=0, low_open=True, unit="[V]")
        self.slow = slow
        self.compensator = compensator
        self._voltage_limit = float(limit)
        super().__init__(plant, model, slow, slow_observer, sample_rate=sample_rate,
                         delay_samples=delay_samples, observer_form=observer_form,
                         computation_delay=computation_delay)

    def _init_args(self):
        return {"plant": self.plant, "model": self.model, "slow": self.slow,
                "slow_observer": self.slow_observer, "compensator": self.compensator,
                "voltage_limit": self._voltage_limit, "sample_rate": self.sample_rate,
                **self._timing_args()}

    def with_slow_law(self, law):
        """The same loop with another slow sliding-mode law."""
        return self.replace(slow=law)

    def _discrete(self):
        comp = self.compensator
        if comp.isdtime(strict=True):
            if not math.isclose(comp.dt, self.dt, rel_tol=1e-12):
                raise ValueError(f"a discrete compensator must have dt = 1 / sample_rate = "
                                 f"{self.dt:g} s, got {comp.dt!r}")
            return tuple(np.asarray(m, dtype=float) for m in (comp.A, comp.B, comp.C, comp.D))
        ad, bd = zoh(np.asarray(comp.A, float), np.asarray(comp.B, float), self.dt)
        return ad, bd, np.asarray(comp.C, float), np.asarray(comp.D, float)

    def discrete_compensator(self):
        """The compensator as run by the loop (``control.StateSpace``, ``dt`` = sample time)."""
        ad, bd, cd, dd = self._discrete()
        return control.ss(ad, bd, cd, dd, self.dt, inputs=["v_ps_m"], outputs=["v_pa"],
                          name="compensator")

    def _fast_channel(self):
        ad, bd, cd, dd = self._discrete()
        n_c = ad.shape[0]
        b = np.zeros((n_c, 4))
        b[:, 2] = bd[:, 0]  # driven by the measured sensor voltage only
        comp = self.compensator
        poles = np.linalg.eigvals(np.asarray(comp.A, float)) \
            if not comp.isdtime(strict=True) and comp.nstates else np.zeros(0)
        return FastChannel(A=ad, B=b, C=cd.reshape(-1), measurement_gain=float(dd[0, 0]),
                           voltage_limit=self._voltage_limit, poles=poles,
                           state_labels=tuple(f"x_c{j + 1}" for j in range(n_c)))

