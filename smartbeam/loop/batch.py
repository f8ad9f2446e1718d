"""Batched simulation: many loops, one vectorised time loop.

:func:`simulate_batch` runs B loops of one kind (any
:class:`~smartbeam.loop.base.SampledLoop`: composite, motor-only, LQR, PPF, SRF; same
state dimensions and sample rate; each with its own plant, controller scalars, noise
and disturbance) over the same maneuver at once. Every step is the step of
:meth:`SampledLoop.simulate` -- the same :class:`~smartbeam.loop.base.StepLayout`, same
nonlinear scalars (saturated torque and voltage, quantised and noisy
measurements, observer switching terms) -- evaluated for the whole batch with
numpy, so the Python cost of a step is paid once per batch, not once per run.

Two representations of the plant are available:

* ``'modal'`` (the default whenever it applies): the free-hub modes decouple
  the plant (``M``-orthonormal modes and classical modal damping), so its exact
  zero-order-hold step is one complex multiply per flexible mode plus the
  rigid-body double integrator. Cost per run and step: O(modes), against
  O(states^2) for a dense matrix.
* ``'dense'``: the loop's own discrete plant matrices (``CompositeLoop``'s
  stacked step matrix), batched matrix-vector products. Slower, but valid for
  any plant.

The observers are linear between their switching terms and do not depend on
the plant parameters: when every loop has the same observers (the robustness
question: nominal controller, perturbed plant), their step is one matrix
product for the whole batch.

Per-run metrics (:func:`run_metrics`, the per-run set of ``metrics.json``) are
accumulated block by block, so memory stays small; the tip and hub-angle
traces can be kept decimated. A run that diverges is flagged (its time of
divergence recorded, its metrics NaN) instead of stopping the batch.

The kernel runs every ``delay_samples`` (the pending commands act through the modal
or dense plant's exact fractional-delay terms) but only the default observers: the
linear slow observer (:class:`~smartbeam.loop.SlidingModeObserver`) and
``observer_form='predictor'``. A loop with another option is refused with a ValueError
naming it (:meth:`~smartbeam.loop.SampledLoop.require_default_options`); run it with
:meth:`~smartbeam.loop.SampledLoop.simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _validate
from .._compat import renamed_keywords
from .._validate import real
from ..exceptions import InputTypeError
from ..trajectory import QuinticTrajectory
from . import batch_compiled
from .base import SampledLoop
from .batch_engines import (
    CompiledReducer,
    CompiledSteps,
    NumpyReducer,
    NumpySteps,
    block_signals,
    prepare_chunk,
)
from .batch_metrics import MetricAccumulator
from .batch_plant import modal_data
from .disturbances import Disturbances, step_and_ramp
from .engine import resolve_engine
from .layout import check_history
from .metrics import METRIC_NAMES

__all__ = [
    "BatchResult",
    "simulate_batch",
]

_TRACE_NAMES = ("theta", "tip", "tau", "v_pa", "sigma", "theta_hat", "theta_dot_hat")
_METHODS = ("auto", "modal", "dense")
# the compiled engine's batch and block: runs simulated together, and run-steps between
# reductions (with the numpy engine the Python cost of a step favours large batches)
_COMPILED_CHUNK = 100
_COMPILED_BLOCK = 25_000
_COMPILED_MAX_BLOCK_STEPS = 5000  # a batch of one: longer blocks gain nothing


# --------------------------------------------------------------------------- result
@dataclass
class BatchResult:
    """Per-run metrics (and optionally decimated traces) of a batch.

    Attributes
    ----------
    metrics : dict of str to ndarray, shape (B,)
        One array per name of :data:`METRIC_NAMES`; NaN for runs that diverged.
    diverged : ndarray of bool, shape (B,)
    diverged_at : ndarray, shape (B,)
        Time [s] at which a run left the valid range (NaN if it did not).
    time : ndarray
        The full sample grid [s].
    trace_time : ndarray
        Sample times of the decimated traces [s].
    traces : dict of str to ndarray, shape (B, len(trace_time))
        Decimated signals (names from ``theta, tip, tau, v_pa, sigma,
        theta_hat, theta_dot_hat``); empty unless requested.
    theta_d : ndarray
        Reference on ``trace_time`` [rad].
    method : str
        Plant representation used (``'modal'`` or ``'dense'``).
    engine : str
        Engine that stepped the batch (``'compiled'`` or ``'numpy'``, see
        :mod:`smartbeam.loop.engine`).

    Examples
    --------
    >>> from smartbeam import paper_loop
    >>> from smartbeam.trajectory import QuinticTrajectory
    >>> res = simulate_batch([paper_loop(plant_modes=4, sample_rate=2000.0)],
    ...                      QuinticTrajectory.paper(), 2.5, traces=("tip",), decimate=50)
    >>> res.traces["tip"].shape, float(res.trace_time[1])
    ((1, 101), 0.025)
    >>> res.engine in ("compiled", "numpy")
    True
    >>> sorted(res.run(0)) == sorted(METRIC_NAMES)
    True
    """

    metrics: dict
    diverged: np.ndarray
    diverged_at: np.ndarray
    time: np.ndarray
    trace_time: np.ndarray
    traces: dict = field(default_factory=dict)
    theta_d: np.ndarray | None = None
    method: str = "modal"
    engine: str = "numpy"

    def __len__(self):
        return int(self.diverged.size)

    def run(self, index):
        """Metrics of run ``index`` as a plain dict (keys :data:`METRIC_NAMES`)."""
        return {name: float(self.metrics[name][index]) for name in METRIC_NAMES}

    def records(self):
        """All runs as a list of dicts (metrics plus ``diverged`` and ``diverged_at``)."""
        rows = []
        for i in range(len(self)):
            row = self.run(i)
            row["diverged"] = bool(self.diverged[i])
            row["diverged_at"] = float(self.diverged_at[i])
            rows.append(row)
        return rows

    @classmethod
    def concatenate(cls, results):
        """Join results of consecutive sub-batches (same time grid and traces)."""
        results = list(results)
        if not results:
            raise ValueError("results must hold at least one BatchResult")
        first = results[0]
        return cls(
            metrics={k: np.concatenate([r.metrics[k] for r in results]) for k in first.metrics},
            diverged=np.concatenate([r.diverged for r in results]),
            diverged_at=np.concatenate([r.diverged_at for r in results]),
            time=first.time, trace_time=first.trace_time,
            traces={k: np.concatenate([r.traces[k] for r in results]) for k in first.traces},
            theta_d=first.theta_d, method=first.method, engine=first.engine,
        )


# ----------------------------------------------------------------------- the batch
def _check_loops(loops):
    if isinstance(loops, SampledLoop):
        loops = [loops]
    loops = list(loops)
    if not loops:
        raise ValueError("loops must hold at least one loop (a SampledLoop)")
    for i, lp in enumerate(loops):
        if not isinstance(lp, SampledLoop):
            raise InputTypeError(f"loops[{i}] must be a loop (a smartbeam SampledLoop: "
                                 f"CompositeLoop, CompensatorLoop), got {type(lp).__name__}")
        # the kernel runs the linear slow observer and the predictor form (any delay)
        lp.require_default_options(f"simulate_batch (loops[{i}])", computation_delay=True)
    ref = loops[0]
    r_lay = ref.controller_layout
    for i, lp in enumerate(loops[1:], start=1):
        lay = lp.controller_layout
        if (lay.n_states, lay.n_plant, lay.n_held) != (r_lay.n_states, r_lay.n_plant,
                                                       r_lay.n_held) \
                or lp.model.n_modes != ref.model.n_modes:
            raise ValueError(
                f"loops[{i}] has state dimensions (n_x={lay.n_states}, n_p={lay.n_plant}, "
                f"design modes {lp.model.n_modes}); all loops must match loops[0] "
                f"(n_x={r_lay.n_states}, n_p={r_lay.n_plant}, design modes "
                f"{ref.model.n_modes})")
        if lp.sample_rate != ref.sample_rate:
            raise ValueError(f"loops[{i}].sample_rate is {lp.sample_rate:g} Hz; all loops must "
                             f"run at loops[0]'s {ref.sample_rate:g} Hz")
        if lp.fast_channel.estimates_fast_state != ref.fast_channel.estimates_fast_state:
            raise ValueError(f"loops[{i}] and loops[0] differ in having a fast observer")
    return loops


def _disturbance_list(disturbances, n_b):
    if disturbances is None:
        return [Disturbances()] * n_b
    if isinstance(disturbances, Disturbances):
        return [disturbances] * n_b
    dist = list(disturbances)
    if len(dist) != n_b:
        raise ValueError(f"disturbances must be None, one Disturbances or a list of {n_b} "
                         f"(one per loop), got a list of {len(dist)}")
    for i, d in enumerate(dist):
        if not isinstance(d, Disturbances):
            raise InputTypeError(f"disturbances[{i}] must be a Disturbances, got "
                                 f"{type(d).__name__}")
    return dist


class _NoiseStreams:
    """Per-run noise, block by block, identical to ``Disturbances.sample`` on the full grid."""

    def __init__(self, dists, n_samples):
        self.dists = dists
        self.n_samples = n_samples
        self.sensor = np.array([d.sensor_noise for d in dists])
        self.torque = np.array([d.torque for d in dists])
        self.start = np.array([d.torque_start for d in dists])
        self.rate = np.array([d.torque_rate for d in dists])
        self.torque_noise = np.array([d.torque_noise for d in dists])
        self.gen_sensor = [np.random.default_rng(d.seed) if d.sensor_noise > 0 else None
                           for d in dists]
        self.gen_torque = []
        for d in dists:
            if d.torque_noise > 0:
                g = np.random.default_rng(d.seed)
                left = n_samples
                while left > 0:  # skip the sensor-noise draws of the same stream
                    take = min(left, 65536)
                    g.standard_normal(take)
                    left -= take
                self.gen_torque.append(g)
            else:
                self.gen_torque.append(None)

    #: Sensor-noise samples drawn per run at a time (a generator call per run and block
    #: costs more than the block's steps; the stream is the same however it is cut).
    BUFFER = 4096

    def _sensor_noise(self, out):
        """The next ``len(out)`` samples of every run's sensor noise into ``out`` (nb, B): its
        stream's standard normal draws times its RMS (zeros for runs without sensor
        noise)."""
        nb, n_b = out.shape[0], len(self.dists)
        if not any(g is not None for g in self.gen_sensor):
            out[:] = 0.0
            return
        if not hasattr(self, "_buf"):
            self._buf = np.zeros((n_b, min(self.BUFFER, self.n_samples)))
            self._pos = self._buf.shape[1]
        buf, done = self._buf, 0
        while done < nb:
            if self._pos == buf.shape[1]:
                for b, g in enumerate(self.gen_sensor):
                    if g is not None:
                        g.standard_normal(out=buf[b])
                self._pos = 0
            take = min(nb - done, buf.shape[1] - self._pos)
            np.multiply(buf[:, self._pos:self._pos + take].T, self.sensor,
                        out=out[done:done + take])
            self._pos += take
            done += take

    def block(self, t_block, noise_out, torque_out):
        """The sensor noise and the disturbance torque of the samples ``t_block`` into
        ``noise_out`` and ``torque_out``, each (len(t_block), B)."""
        self._sensor_noise(noise_out)
        if not (np.any(self.torque != 0) or np.any(self.rate != 0)):
            torque_out[:] = 0.0  # no step or ramp in any run: zero, as step_and_ramp gives
        elif not np.any(self.rate != 0) and t_block[0] >= self.start.max():
            torque_out[:] = self.torque  # every step on and no ramp: step_and_ramp's value
        else:
            torque_out[:] = step_and_ramp(t_block[:, None], self.torque, self.start, self.rate)
        for b, g in enumerate(self.gen_torque):
            if g is not None:
                torque_out[:, b] += self.torque_noise[b] * g.standard_normal(t_block.size)


@renamed_keywords(chunk_size="batch_size")
def simulate_batch(loops, trajectory: QuinticTrajectory, t_end=None, disturbances=None, *,
                   initial_states=None, divergence_angle=100.0, traces=None, decimate=10,
                   method="auto", batch_size=500, block_steps=None, settle_threshold=1e-3,
                   fine_threshold=5e-5, late_window=0.5, engine="auto"):
    """Simulate many composite loops over the same maneuver, vectorised over the batch.

    Each run is the run of :meth:`CompositeLoop.simulate` with the same
    arguments (its metrics agree with :func:`run_metrics` of the single run to
    round-off); the batch only shares the Python loop over time steps.

    Parameters
    ----------
    loops : sequence of CompositeLoop
        Closed loops with equal state dimensions and sample rate (plants,
        controller scalars and observers may differ).
    trajectory : QuinticTrajectory
        Reference, shared by all runs.
    t_end : float, optional
        Final time [s] (default ``trajectory.t_f + 3``).
    disturbances : Disturbances or list of Disturbances, optional
        One per loop (or one for all; default none).
    initial_states : array_like, shape (B, n_plant_states), optional
        Plant states at t = 0 (default: at rest at ``theta_0``).
    divergence_angle : float, optional
        |theta| [rad] beyond which a run counts as diverged (as in ``simulate``);
        a run also diverges if |tip| exceeds the beam length or a value is not finite.
    traces : sequence of str, optional
        Signals to keep, decimated: any of ``theta, tip, tau, v_pa, sigma,
        theta_hat, theta_dot_hat`` (default none).
    decimate : int, optional
        Keep every ``decimate``-th sample of the traces (default 10: 1 kHz at 10 kHz).
    method : {'auto', 'modal', 'dense'}, optional
        Plant representation (see the module notes); 'auto' takes 'modal'
        when every plant decouples in its free-hub modes.
    batch_size : int, optional
        Runs simulated together (default 500: large enough to spread the Python cost
        of a step, small enough for the step's arrays to stay in cache; ``chunk_size`` is
        its deprecated name).
    block_steps : int, optional
        Steps between metric reductions (default: about 2e5 / batch_size; with the
        compiled engine, at most 100 runs together and about 2.5e4 / runs steps, so
        that a block stays in cache).
    settle_threshold, fine_threshold, late_window : float, optional
        Metric settings, as in :func:`run_metrics`.
    engine : {'auto', 'numpy', 'compiled'}, optional
        What steps the batch: numpy calls per step, or one compiled function per block
        (:mod:`smartbeam.loop.batch_compiled`; needs numba, see
        :mod:`smartbeam.loop.engine`, and the modal plant). 'auto' (the default) takes
        'compiled' when numba is installed and the plant is modal. The engines agree to
        round-off (1e-12), not to the bit; :attr:`BatchResult.engine` says which ran.

    Returns
    -------
    BatchResult

    Raises
    ------
    ValueError
        If the loops do not match, or an argument is out of range.

    Examples
    --------
    >>> import dataclasses
    >>> from smartbeam import ArmParameters, Disturbances
    >>> from smartbeam import paper_loop
    >>> from smartbeam.trajectory import QuinticTrajectory
    >>> loop = paper_loop(plant_modes=4, sample_rate=2000.0)
    >>> loops = [loop, loop]
    >>> noise = [Disturbances(), Disturbances(sensor_noise=0.01, seed=1)]
    >>> res = simulate_batch(loops, QuinticTrajectory.paper(), 2.5, noise)
    >>> len(res), res.method
    (2, 'modal')
    >>> bool(res.metrics["tip_peak_mm"][0] > 0)
    True
    """
    loops = _check_loops(loops)
    n_b = len(loops)
    _validate.instance("trajectory", trajectory, QuinticTrajectory)
    if t_end is None:
        t_end = trajectory.t_f + 3.0
    t_end = real("t_end", t_end, low=0.0, low_open=True, unit="[s]")
    divergence_angle = real("divergence_angle", divergence_angle, low=0.0, low_open=True,
                            unit="[rad]")
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    batch_size = _validate.integer("batch_size", batch_size, low=1)
    decimate = _validate.integer("decimate", decimate, low=1)
    block_steps = _validate.integer("block_steps", block_steps, low=1, allow_none=True)
    if not (divergence_angle > 0):
        raise ValueError(f"divergence_angle must be > 0 [rad], got {divergence_angle!r}")
    resolve_engine(engine, applicable=True)  # the argument, before any work
    traces = tuple(traces or ())
    for name in traces:
        if name not in _TRACE_NAMES:
            raise ValueError(f"traces may only name {_TRACE_NAMES}, got {name!r}")
    # the reference (4 arrays over the run) and the kept traces, before any allocation
    check_history(t_end * loops[0].sample_rate, len(traces), every=int(decimate),
                  n_runs=n_b, what="simulate_batch", per_step=8 * 4,
                  hint="lower t_end or the sample rate, keep fewer traces or raise decimate")
    dists = _disturbance_list(disturbances, n_b)
    n_p = loops[0].controller_layout.n_plant
    if initial_states is not None:
        initial_states = np.asarray(initial_states, dtype=float)
        if initial_states.shape != (n_b, n_p):
            raise ValueError(f"initial_states must have shape ({n_b}, {n_p}) (runs x plant "
                             f"states), got {initial_states.shape}")

    modal = None
    if method in ("auto", "modal"):
        by_loop = {}  # a loop given several times (runs differing in noise only): once
        modal = [by_loop[id(lp)] if id(lp) in by_loop
                 else by_loop.setdefault(id(lp), modal_data(lp)) for lp in loops]
        if any(m is None for m in modal):
            if method == "modal":
                bad = next(i for i, m in enumerate(modal) if m is None)
                raise ValueError(f"method='modal' needs plants that decouple in their free-hub "
                                 f"modes; loops[{bad}].plant does not (use method='dense')")
            modal = None
    used = "modal" if modal is not None else "dense"
    compiled = resolve_engine(
        engine, available=batch_compiled.COMPILED_AVAILABLE, applicable=used == "modal",
        why_not="it needs the modal plant (plants that decouple in their free-hub modes); "
                "use engine='numpy'") == "compiled"

    if compiled:
        # the compiled steps are cheap enough that memory traffic decides: a block of
        # about _COMPILED_BLOCK run-steps stays in a core's cache (measured in
        # benchmarks/bench_batch.py: 0.5x the time of blocks of 2e5 run-steps)
        batch_size = min(batch_size, _COMPILED_CHUNK)
    results = []
    for start in range(0, n_b, batch_size):
        stop = min(start + batch_size, n_b)
        results.append(_simulate_chunk(
            loops[start:stop], None if modal is None else modal[start:stop], trajectory,
            t_end, dists[start:stop],
            None if initial_states is None else initial_states[start:stop],
            divergence_angle, traces, int(decimate), block_steps, used,
            dict(settle_threshold=settle_threshold, fine_threshold=fine_threshold,
                 late_window=late_window), compiled))
    return BatchResult.concatenate(results)


def _simulate_chunk(loops, modal, trajectory, t_end, dists, initial_states, divergence_angle,
                    traces, decimate, block_steps, method, metric_options, compiled=False):
    """One chunk: its data, one step engine and one reducer, driven block by block."""
    n_b = len(loops)
    if block_steps is None:
        block_steps = (max(16, min(_COMPILED_MAX_BLOCK_STEPS, _COMPILED_BLOCK // n_b))
                       if compiled
                       else max(16, min(2000, 200_000 // n_b)))
    noise = _NoiseStreams(dists, round(t_end * loops[0].sample_rate) + 1)
    c = prepare_chunk(loops, modal, trajectory, t_end, dists, initial_states,
                      divergence_angle, block_steps, method,
                      any_noise=bool(np.any(noise.sensor > 0)))
    metrics = MetricAccumulator(c.t, trajectory, n_b, has_fast_observer=c.has_fast,
                                **metric_options)
    engine = CompiledSteps(c) if compiled else NumpySteps(c)
    # the compiled engine reduces a block in one compiled pass as well, where it can
    reducer = CompiledReducer(c, metrics) if compiled and metrics.compiled_arguments() \
        else NumpyReducer(c, metrics)
    diverged = np.zeros(n_b, dtype=bool)
    diverged_at = np.full(n_b, np.nan)
    t, n_steps, rblk, nblk = c.t, c.n_steps, c.rblk, c.block
    trace_idx = np.arange(0, t.size, decimate)
    trace_out = {name: np.zeros((n_b, trace_idx.size)) for name in traces}
    with np.errstate(all="ignore"):
        k0 = 0
        while k0 <= n_steps:
            k1 = min(k0 + nblk, n_steps + 1)  # rows k0 .. k1-1 get their nonlinear scalars
            nb = k1 - k0
            noise.block(t[k0:k1], c.noise_blk[:nb], rblk[:nb, c.rows.d])
            engine.steps(k0, nb)
            rsl, ysl = rblk[:nb], engine.outputs(nb)
            reducer.reduce(k0, nb, rsl, ysl, diverged, diverged_at)
            if trace_out:
                _record_traces(c, trace_out, trace_idx, decimate, k0, k1, rsl, ysl)
            if k1 > n_steps:
                break
            rblk[0] = rblk[nb]  # carry the last row into the next block
            engine.carry(nb, diverged)
            if np.any(diverged):
                c.plant.zero_runs(diverged)
                rblk[0][:, diverged] = 0.0
            k0 = k1

    # a diverged run's rows were zeroed from its block on to keep the batch finite: its
    # trace is marked missing (NaN), never left as zeros that would pass for a response
    for arr in trace_out.values():
        arr[diverged] = np.nan
    return BatchResult(
        metrics=metrics.result(diverged), diverged=diverged, diverged_at=diverged_at, time=t,
        trace_time=t[trace_idx], traces=trace_out, theta_d=c.reference[0][trace_idx],
        method=method, engine=engine.name,
    )


def _record_traces(c, trace_out, trace_idx, decimate, k0, k1, rsl, ysl):
    """The decimated samples of a reduced block into the traces."""
    sel = trace_idx[(trace_idx >= k0) & (trace_idx < k1)]
    if not sel.size:
        return
    slot = sel // decimate
    sig = block_signals(c, rsl, ysl)
    theta_d, theta_d_dot, _ = c.reference
    for name, arr in trace_out.items():
        if name == "sigma":
            val = (c.law["lam"] * (rsl[sel - k0, c.rows.thm] - theta_d[sel][:, None])
                   + (rsl[sel - k0, c.rows.om] - theta_d_dot[sel][:, None]))  # the law's rate
        else:
            val = sig[name][sel - k0]
        arr[:, slot] = val.T
