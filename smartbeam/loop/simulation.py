"""The single run of a sampled loop: :meth:`SampledLoop.simulate
<smartbeam.loop.SampledLoop.simulate>` and its two step engines.

One sample of every loop is ``X[k+1] = A X[k] + B n[k]`` with the loop's eight nonlinear
scalars ``n`` (:class:`~smartbeam.loop.StepLayout`). The scalars of a sample -- the
quantised encoder angle (:meth:`Disturbances.quantise
<smartbeam.loop.Disturbances.quantise>`), the noisy sensor voltage, the slow observer's
switching values (:meth:`SlidingModeObserver.switching_value
<smartbeam.loop.SlidingModeObserver.switching_value>` or
:func:`~smartbeam.gains.super_twisting_injection`), the fast channel's
(:meth:`FastChannel.switching_value <smartbeam.loop.FastChannel.switching_value>`), the
estimates the laws use (prediction or current estimate), the saturated torque
(:meth:`SlidingModeDesign.torque <smartbeam.gains.SlidingModeDesign.torque>`) and voltage
(:meth:`FastChannel.voltage <smartbeam.loop.FastChannel.voltage>`) -- and the divergence
test (:func:`~smartbeam.loop.layout.within_limits`) are evaluated by one of two engines
(:mod:`smartbeam.loop.engine`):

* ``'numpy'``: a Python loop over the samples, the scalars as inlined scalar code and the
  step as one matrix-vector product ``[[A, B], [C A, C B]] @ [X, n]``;
* ``'compiled'`` (numba): the same loop compiled, the product written out.

Both run every loop kind and every loop option (super-twisting slow observer,
``delay_samples``, ``observer_form``): the options live in the step matrix and in
two flags of the scalars. The engines differ only in the order of the sums of the
matrix-vector product, so their responses agree to round-off; the tests check both
engines' scalars against the one definitions above on random inputs
(``tests/test_engines.py``), and the responses against each other and against
python-control's simulation of :meth:`SampledLoop.interconnect
<smartbeam.loop.SampledLoop.interconnect>`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._lazy import control
from .._validate import real
from ..exceptions import InputTypeError, SimulationDivergedError
from ..trajectory import QuinticTrajectory
from . import engine as engine_module
from .disturbances import Disturbances
from .engine import numba, resolve_engine
from .layout import BASE_OUTPUTS, BLOCK_STEPS, SCALARS, check_history

__all__ = ["PARAMETERS", "compiled_block", "diverged", "numpy_block", "response",
           "run_parameters", "setup_run", "simulate_loop"]

#: The per-run scalars of a block, in the order of the ``par`` array of
#: :func:`numpy_block` and :func:`compiled_block`: encoder resolution, the slow law's
#: slope, switching gain, boundary layer, inertia and torque limit, the fast channel's
#: voltage limit, tau gain and measurement gain, the slow and fast observers' boundary
#: layers (``inf`` for none), and the current estimate's coefficients (zeros in
#: predictor form; :meth:`SampledLoop.current_correction
#: <smartbeam.loop.SampledLoop.current_correction>`).
PARAMETERS = ("encoder_resolution", "slope", "switching_gain", "boundary_layer", "inertia",
              "torque_limit", "voltage_limit", "tau_gain", "measurement_gain",
              "slow_boundary", "fast_boundary", "cs0", "cs1", "cs2", "cf0", "cf1", "cf2",
              "cf3")


def numpy_block(step, n_x, buf, sig, y, td, tdd, tddd, noise, dist, par, sto, current, last,
                limit, tip_limit):
    """Samples ``0 .. len(td) - 1`` of a block, with Python scalars and numpy's product.

    Parameters
    ----------
    step : ndarray, shape (n_x + 7, n_x + 8)
        :attr:`StepLayout.step_matrix <smartbeam.loop.StepLayout.step_matrix>`.
    n_x : int
        States of ``X``.
    buf : ndarray, shape (>= len(td) + 1 or len(td), n_x + 8)
        Row ``j``: ``X`` and the scalars of sample ``j`` (row 0's ``X`` given; each
        sample writes its scalars and the next row's ``X``).
    sig : ndarray
        The sliding variable of each sample (written).
    y : list of float
        The signals :data:`~smartbeam.loop.layout.SIGNALS` of row 0.
    td, tdd, tddd, noise, dist : list of float
        Reference, its derivatives, sensor noise and disturbance torque per sample.
    par : sequence of float
        :data:`PARAMETERS`.
    sto, current : bool
        Super-twisting slow observer; current-estimate form.
    last : int
        The run's final sample within the block (no step after it), or beyond it.
    limit, tip_limit : float
        Divergence limits of ``|theta|`` [rad] and ``|tip|`` [m].

    Returns
    -------
    bad : int
        The first row whose signals failed the divergence test, or -1.
    y : list of float
        The signals of the row after the block (carried into the next block).
    """
    (res, lam, k_sw, alpha, m_hat, tau_max, v_max, kpg, dv, delta_s, delta_f,
     cs0, cs1, cs2, cf0, cf1, cf2, cf3) = par
    th, vps, th_hat, om_hat, uf, vps_hat, tip = y
    states = buf[:, :n_x]
    sw_s2 = 0.0
    # The sample is inlined scalar code (a function call per sample would cost more than
    # the sample); tests run it on random inputs against the one definitions (module notes).
    for j in range(len(td)):
        theta_m = round(th / res) * res if res else th
        vps_m = vps + noise[j]
        e_s = theta_m - th_hat
        if sto:
            sw_s2 = 1.0 if e_s > 0.0 else (-1.0 if e_s < 0.0 else 0.0)
            sw_s = sw_s2 * math.sqrt(abs(e_s))
        else:
            sw_s = e_s / delta_s
            sw_s = 1.0 if sw_s > 1.0 else (-1.0 if sw_s < -1.0 else sw_s)
        e_f = vps_m - vps_hat
        sw_f = e_f / delta_f
        sw_f = 1.0 if sw_f > 1.0 else (-1.0 if sw_f < -1.0 else sw_f)
        if current:  # the current estimate: the prediction plus its update
            om_used = om_hat + cs0 * e_s + cs1 * sw_s + cs2 * sw_s2
            uf_used = uf + cf0 * e_f + cf1 * sw_f + cf2 * e_s + cf3 * sw_s
        else:
            om_used, uf_used = om_hat, uf
        e = theta_m - td[j]
        e_dot = om_used - tdd[j]
        sigma = lam * e + e_dot
        s = sigma / alpha
        s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
        tau = m_hat * (tddd[j] - lam * e_dot) - k_sw * s
        tau = tau_max if tau > tau_max else (-tau_max if tau < -tau_max else tau)
        v = uf_used + kpg * tau + dv * vps_m
        v = v_max if v > v_max else (-v_max if v < -v_max else v)
        row = buf[j]
        row[n_x:] = (tau, dist[j], v, theta_m, vps_m, sw_s, sw_f, sw_s2)
        sig[j] = sigma
        if j == last:
            break
        nxt = step @ row  # the next state and its signals, in one product
        states[j + 1] = nxt[:n_x]
        th, vps, th_hat, om_hat, uf, vps_hat, tip = nxt[n_x:].tolist()
        if not (-limit < th < limit and -tip_limit < tip < tip_limit):  # NaN too
            return j + 1, [th, vps, th_hat, om_hat, uf, vps_hat, tip]
    return -1, [th, vps, th_hat, om_hat, uf, vps_hat, tip]


def _compiled_block(step, n_x, buf, sig, y, td, tdd, tddd, noise, dist, par, sto, current,
                    last, limit, tip_limit):
    """:func:`numpy_block` compiled: the same arithmetic in the same order, the product
    ``step @ row`` written out (each sum over the columns in order); ``y``
    is an array (updated in place) and only ``bad`` is returned."""
    res, lam, k_sw, alpha, m_hat = par[0], par[1], par[2], par[3], par[4]
    tau_max, v_max, kpg, dv, delta_s, delta_f = par[5], par[6], par[7], par[8], par[9], \
        par[10]
    cs0, cs1, cs2, cf0, cf1, cf2, cf3 = par[11], par[12], par[13], par[14], par[15], \
        par[16], par[17]
    n_rows, n_cols = step.shape
    # the product column by column over the step matrix's nonzero columns: each output's
    # sum runs over the columns in order, as a row-by-row product would, while the rows
    # of one column are independent (vector instructions)
    step_t = np.ascontiguousarray(step.T)
    used = np.zeros(n_cols, dtype=np.int64)
    n_used = 0
    for c in range(n_cols):
        for i in range(n_rows):
            if step_t[c, i] != 0.0:
                used[n_used] = c
                n_used += 1
                break
    th, vps, th_hat, om_hat, uf, vps_hat, tip = y[0], y[1], y[2], y[3], y[4], y[5], y[6]
    sw_s2 = 0.0
    nxt = np.empty(n_rows)
    for j in range(td.shape[0]):
        theta_m = np.rint(th / res) * res if res != 0.0 else th
        vps_m = vps + noise[j]
        e_s = theta_m - th_hat
        if sto:
            sw_s2 = 1.0 if e_s > 0.0 else (-1.0 if e_s < 0.0 else 0.0)
            sw_s = sw_s2 * math.sqrt(abs(e_s))
        else:
            sw_s = e_s / delta_s
            sw_s = 1.0 if sw_s > 1.0 else (-1.0 if sw_s < -1.0 else sw_s)
        e_f = vps_m - vps_hat
        sw_f = e_f / delta_f
        sw_f = 1.0 if sw_f > 1.0 else (-1.0 if sw_f < -1.0 else sw_f)
        if current:
            om_used = om_hat + cs0 * e_s + cs1 * sw_s + cs2 * sw_s2
            uf_used = uf + cf0 * e_f + cf1 * sw_f + cf2 * e_s + cf3 * sw_s
        else:
            om_used = om_hat
            uf_used = uf
        e = theta_m - td[j]
        e_dot = om_used - tdd[j]
        sigma = lam * e + e_dot
        s = sigma / alpha
        s = 1.0 if s > 1.0 else (-1.0 if s < -1.0 else s)
        tau = m_hat * (tddd[j] - lam * e_dot) - k_sw * s
        tau = tau_max if tau > tau_max else (-tau_max if tau < -tau_max else tau)
        v = uf_used + kpg * tau + dv * vps_m
        v = v_max if v > v_max else (-v_max if v < -v_max else v)
        row = buf[j]
        row[n_x] = tau
        row[n_x + 1] = dist[j]
        row[n_x + 2] = v
        row[n_x + 3] = theta_m
        row[n_x + 4] = vps_m
        row[n_x + 5] = sw_s
        row[n_x + 6] = sw_f
        row[n_x + 7] = sw_s2
        sig[j] = sigma
        if j == last:
            break
        for i in range(n_rows):
            nxt[i] = 0.0
        for m in range(n_used):
            c = used[m]
            x = row[c]
            col = step_t[c]
            for i in range(n_rows):
                nxt[i] += col[i] * x
        new = buf[j + 1]
        for i in range(n_x):
            new[i] = nxt[i]
        th, vps, th_hat, om_hat = nxt[n_x], nxt[n_x + 1], nxt[n_x + 2], nxt[n_x + 3]
        uf, vps_hat, tip = nxt[n_x + 4], nxt[n_x + 5], nxt[n_x + 6]
        if not (-limit < th < limit and -tip_limit < tip < tip_limit):
            y[0], y[1], y[2], y[3], y[4], y[5], y[6] = th, vps, th_hat, om_hat, uf, vps_hat, tip
            return j + 1
    y[0], y[1], y[2], y[3], y[4], y[5], y[6] = th, vps, th_hat, om_hat, uf, vps_hat, tip
    return -1


if numba is not None:
    compiled_block = numba.njit(cache=True, fastmath=False)(_compiled_block)
else:  # pragma: no cover - depends on the environment
    compiled_block = None


# ------------------------------------------------------------------- the run
def setup_run(loop, trajectory, t_end, disturbances, initial_state, output_rate=None,
              order="C"):
    """Checked arguments of a run and its history, row 0 set: ``(n_steps, every,
    disturbances, history)``."""
    if not isinstance(trajectory, QuinticTrajectory):
        raise InputTypeError(f"trajectory must be a QuinticTrajectory, got "
                             f"{type(trajectory).__name__}")
    if t_end is None:
        t_end = trajectory.t_f + 3.0
    t_end = real("t_end", t_end, low=0.0, low_open=True, unit="[s]")
    dist = Disturbances() if disturbances is None else disturbances
    if not isinstance(dist, Disturbances):
        raise InputTypeError(f"disturbances must be a Disturbances, got "
                             f"{type(dist).__name__}")
    every = 1
    if output_rate is not None:
        output_rate = real("output_rate", output_rate, low=0.0, low_open=True,
                           high=loop.sample_rate, unit="[Hz] (at most sample_rate)")
        every = max(1, round(loop.sample_rate / output_rate))
    lay = loop.step_layout
    width = lay.n_states + len(SCALARS)
    check_history(t_end * loop.sample_rate, width, every=every, what="simulate")
    n_steps = round(t_end * loop.sample_rate)
    n_out = n_steps // every + 1 + (n_steps % every > 0)  # the run's end kept too
    history = np.zeros((n_out, width), order=order)
    if initial_state is None:
        history[0, 0] = trajectory.theta_0
    else:
        x0 = np.asarray(initial_state, dtype=float) \
            if not isinstance(initial_state, str) else np.zeros(0)
        if x0.shape != (lay.n_plant,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"initial_state must hold the plant's {lay.n_plant} states "
                             f"(finite numbers), got shape {x0.shape}")
        history[0, :lay.n_plant] = x0
    # the slow observer starts at rest at the first encoder reading (all a controller
    # knows; the exported controller does the same)
    history[0, lay.n_plant] = dist.quantise(history[0, 0])
    return n_steps, every, dist, history


def simulate_loop(loop, trajectory, t_end=None, *, disturbances=None,
             initial_state=None, divergence_angle=100.0, output_rate=None,
             engine="auto"):
    """The run of :meth:`SampledLoop.simulate <smartbeam.loop.SampledLoop.simulate>`
    (its arguments and result) on the engine ``engine`` selects."""
    used = resolve_engine(engine, available=engine_module.COMPILED_AVAILABLE)
    compiled = used == "compiled"
    # the compiled engine writes a column-major history (each signal contiguous, for
    # the response built from it); the numpy engine writes its rows
    n_steps, every, dist, hist = setup_run(loop, trajectory, t_end, disturbances,
                                           initial_state, output_rate,
                                           order="F" if compiled else "C")
    limit = real("divergence_angle", divergence_angle, low=0.0, low_open=True,
                 unit="[rad]")
    beyond = _beyond_actuator(loop, dist, n_steps * loop.dt)
    try:
        return _run(loop, trajectory, n_steps, every, dist, hist, limit, compiled, used)
    except SimulationDivergedError as err:
        if not beyond:
            raise
        raise SimulationDivergedError(f"{beyond}; the run left the linear range at t = "
                                      f"{err.time:.6g} s", time=err.time,
                                      state=err.state) from None


def _beyond_actuator(loop, dist, t_end):
    """A sentence naming the disturbance torque if it exceeds what the motor can apply
    (``loop.torque_limit``) during a run of ``t_end`` s, and a warning saying so; ``""``
    if it does not."""
    if dist.torque_start >= t_end:
        return ""
    ramp_end = dist.torque + dist.torque_rate * (t_end - dist.torque_start)
    peak = max(abs(dist.torque), abs(ramp_end)) + 3.0 * dist.torque_noise
    if peak <= loop.torque_limit:
        return ""
    text = (f"the disturbance torque reaches {peak:.4g} N m (step, ramp and 3 x its noise), "
            f"above the motor's torque limit {loop.torque_limit:.4g} N m: no controller can "
            "hold the hub against it; lower the disturbance (Disturbances.torque, torque_rate, "
            "torque_noise) or raise the arm's torque_limit")
    warnings.warn(text, UserWarning, stacklevel=4)
    return text


def run_parameters(loop, dist):
    """The per-run scalars :data:`PARAMETERS` of ``loop`` under ``dist`` (a tuple of floats,
    the ``par`` argument of :func:`numpy_block` and :func:`compiled_block`)."""
    law, fc = loop.slow_law, loop.fast_channel
    sto = loop.slow_observer_kind == "super_twisting"
    corr_s, corr_f = loop.current_correction()
    par = (float(dist.encoder_resolution), law.slope, law.switching_gain,
           law.boundary_layer, law.inertia, loop.torque_limit, fc.voltage_limit,
           fc.tau_gain, fc.measurement_gain,
           math.inf if sto else loop.slow_observer.boundary, fc.boundary,
           *corr_s[1], *corr_f)
    return tuple(float(p) for p in par)


def _run(loop, trajectory, n_steps, every, dist, hist, limit, compiled, used):
    """The sample loop of :func:`simulate_loop` (its checked arguments)."""
    lay = loop.step_layout
    n_x, n_p = lay.n_states, lay.n_plant
    sigma_hist = np.empty(hist.shape[0])
    sto = loop.slow_observer_kind == "super_twisting"
    par = run_parameters(loop, dist)
    current = loop.observer_form == "current"
    step = lay.step_matrix
    y = (lay.C @ hist[0, :n_x]).tolist()
    tip_limit = float(loop.plant.params.beam.length)
    t_all = np.arange(n_steps + 1) * loop.dt
    # the whole run in one block into the history; decimated, blocks of BLOCK_STEPS
    # into a work buffer whose every k-th row is kept
    block = BLOCK_STEPS if every > 1 else n_steps + 1
    if every > 1:
        buf = np.zeros((block + 1, hist.shape[1]), order="F" if compiled else "C")
        sig = np.empty(block)
        buf[0] = hist[0]
    else:
        buf, sig = hist, sigma_hist
    if compiled:
        y = np.array(y)
        par = np.array(par)
    noise_blocks = dist.sample_blocks(t_all, block)
    for start in range(0, n_steps + 1, block):
        t_block = t_all[start:start + block]
        ref = trajectory.sample(t_block)
        noise_b, torque_b = next(noise_blocks)
        last = n_steps - start  # the run's final step, if in this block
        if compiled:
            bad = compiled_block(
                step, n_x, buf, sig, y, *(np.ascontiguousarray(r, dtype=float)
                                         for r in (*ref, noise_b, torque_b)),
                par, sto, current, last, limit, tip_limit)
        else:
            bad, y = numpy_block(
                step, n_x, buf, sig, y, *(r.tolist() for r in (*ref, noise_b, torque_b)),
                par, sto, current, last, limit, tip_limit)
        if bad >= 0:
            diverged(loop, (start + bad) * loop.dt, buf[bad, :n_p], float(y[0]),
                           float(y[6]), limit)
        if every > 1:  # keep every k-th sample; the next block starts at the next state
            m = t_block.size
            first = -start % every
            hist[(start + first) // every:(start + m - 1) // every + 1] = buf[first:m:every]
            sigma_hist[(start + first) // every:(start + m - 1) // every + 1] = \
                sig[first:m:every]
            if last < m and n_steps % every:  # the final sample, off the decimated grid
                hist[-1], sigma_hist[-1] = buf[last], sig[last]
            buf[0, :n_x] = buf[m, :n_x]
    if not np.all(np.isfinite(hist)):
        bad = int(np.argmax(~np.all(np.isfinite(hist), axis=1)))
        diverged(loop, bad * every * loop.dt, hist[bad, :n_p], math.nan, math.nan, limit)
    t_out = t_all[::every]
    if n_steps % every:  # the last interval is shorter: the run ends at t_end
        t_out = np.append(t_out, t_all[-1])
    theta_d, theta_d_dot, _ = trajectory.sample(t_out)
    return response(loop, t_out, hist, sigma_hist, theta_d, theta_d_dot, used)


def diverged(loop, time, state, theta, tip, limit):
    """Raise the :class:`~smartbeam.exceptions.SimulationDivergedError` of a run."""
    raise SimulationDivergedError(
        f"simulation diverged at t = {time:.6g} s (hub angle {theta:.4g} rad, limit "
        f"+/-{limit:g} rad; tip deflection {tip:.4g} m, limit +/- the beam length): the "
        f"{loop.kind.replace('_', ' ')} is unstable on this plant; reduce the gains, raise "
        "the sample rate or check the design against the plant's modes "
        "(linearized_poles())",
        time=float(time), state=np.array(state),
    )


def response(loop, t, hist, sigma, theta_d, theta_d_dot, engine="numpy"):
    """The ``control.TimeResponseData`` of a run from its history (every signal of
    :data:`~smartbeam.loop.layout.BASE_OUTPUTS`, the loop's extra outputs, the plant
    states and the inputs acting on the plant)."""
    lay = loop.step_layout
    n_x, n_p = lay.n_states, lay.n_plant
    h = hist.T  # one row per state or scalar (contiguous when hist is column-major)
    x_p = h[:n_p]
    sys = loop.plant_data()
    labels = list(sys.output_labels)
    # per sample the same sum whatever the number of samples (a BLAS product's rounding can
    # depend on it): a decimated run ends on the full run's last bit
    y = np.einsum("ij,jk->ik", np.asarray(sys.C), x_p, optimize=False)
    if lay.n_held:  # what the sensors see at t_k: the inputs held over the last sample
        held = h[lay.held]
        y = y + sys.D @ np.vstack([held[0] + held[1], held[2]])
    tau, dist_torque, v = h[n_x], h[n_x + 1], h[n_x + 2]
    theta_m, vps_m = h[n_x + 3], h[n_x + 4]
    # the commands acting on the plant (one sample late with a whole-sample computation
    # delay; with a fraction f of a sample the new ones, from t_k + f dt on)
    tau_app, v_app = (h[lay.delay] if lay.n_delay and loop.delay_samples == 1
                      else (tau, v))
    x_s = h[lay.slow_observer]
    if loop.observer_form == "current":  # the estimates the laws used
        e_s = theta_m - x_s[0]
        x_s = x_s + loop.current_correction()[0] @ np.vstack([e_s, h[n_x + 5], h[n_x + 7]])
    n_q = loop.plant.n_modes
    v_ps = y[labels.index("v_ps")] if "v_ps" in labels else np.zeros(t.size)
    rows = [y[labels.index("theta")], theta_d, x_p[1 + n_q], theta_d_dot,
            x_s[0], x_s[1], theta_m, y[labels.index("tip")], v_ps, vps_m,
            tau, v, sigma, dist_torque]
    extra_labels, extra_rows = loop.extra_outputs(hist, tau)
    # one list of rows: TimeResponseData copies them into its array once
    outputs = rows + [r for block in extra_rows for r in np.atleast_2d(block)]
    response = control.TimeResponseData(
        t, outputs, x_p, [tau_app + dist_torque, v_app],
        output_labels=list(BASE_OUTPUTS) + list(extra_labels),
        state_labels=sys.state_labels, input_labels=["tau_plant", "v_pa"],
        sysname=loop.kind, plot_inputs=False, title=loop.kind.replace("_", " "),
    )
    response.engine = engine  # which engine ran (smartbeam.loop.engine)
    # the slow law's boundary layer: what run_metrics' sigma_out_of_layer_s compares with
    response.boundary_layer = float(loop.slow_law.boundary_layer)
    return response
