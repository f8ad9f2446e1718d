"""The seams of the batched kernel (:func:`smartbeam.loop.simulate_batch`): one chunk's
data, its step engines and its reducers.

:func:`prepare_chunk` gathers what every engine reads (:class:`Chunk`: the per-step
record ``R``, the plant, the per-run scalars of the laws, observers, limits and
feedthroughs). A *step engine* fills a block of ``R`` -- the nonlinear scalars of each
sample, the next observer states and plant outputs -- and a *reducer* takes the finished
block: the sampled tip's feedthrough, the divergence test
(:func:`~smartbeam.loop.layout.within_limits`) and the metrics' accumulation. Two of
each, with the same methods:

========================  ====================================  ==========================
interface                 numpy                                 compiled (numba)
========================  ====================================  ==========================
step engine               :class:`NumpySteps` (numpy calls per  :class:`CompiledSteps`
``steps, outputs,         step over the runs; modal or dense    (:func:`~smartbeam.loop.
carry``                   plant)                                batch_compiled.block_steps`)
reducer ``reduce``        :class:`NumpyReducer` (numpy passes;  :class:`CompiledReducer`
                          :class:`~smartbeam.loop.batch_metrics (:func:`~smartbeam.loop.
                          .MetricAccumulator`)                  batch_compiled.reduce_block`)
========================  ====================================  ==========================

The driver (:func:`smartbeam.loop.batch.simulate_batch`'s chunk loop) only calls them
block by block; it has no engine switch. The scalars of a sample are the arithmetic of
:meth:`SlidingModeDesign.torque <smartbeam.gains.SlidingModeDesign.torque>`,
:meth:`SlidingModeObserver.switching_value
<smartbeam.loop.SlidingModeObserver.switching_value>`, :class:`FastChannel
<smartbeam.loop.FastChannel>` (``voltage``, ``switching_value``) and
:meth:`Disturbances.quantise <smartbeam.loop.Disturbances.quantise>`, inlined in each
engine; the tests run each engine's sample on random inputs against those definitions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import batch_compiled
from .batch_plant import DensePlant, ModalPlant

__all__ = ["Chunk", "CompiledReducer", "CompiledSteps", "NumpyReducer", "NumpySteps",
           "RecordRows", "block_signals", "feedthrough", "observer_matrix", "per_run",
           "prepare_chunk", "scalar_or_array"]


# ------------------------------------------------------------------------ helpers
def per_run(x, n_b):
    """A scalar or a value per run as a new contiguous, writable array of one value per run
    (always a copy: a read-only view would be another type for the compiled engine, one
    more specialisation to compile and load)."""
    return np.array(np.broadcast_to(np.asarray(x, dtype=float), (n_b,)))


def scalar_or_array(values):
    """A Python float when every run has the same value, else the array of values."""
    arr = np.asarray(values, dtype=float)
    if np.all(arr == arr[0]):
        return float(arr[0])
    return arr


def feedthrough(loop):
    """((D_vps_tau, D_vps_v), (D_tip_tau, D_tip_v)) of a loop's plant (zeros without)."""
    sys = loop.plant_data()
    d = np.asarray(sys.D, dtype=float)

    def row(name):
        idx = sys.find_output(name)
        return (0.0, 0.0) if idx is None else (float(d[idx, 0]), float(d[idx, 1]))

    return row("v_ps"), row("tip")


class RecordRows:
    """Rows of the per-step record R (one column per run).

    ``x_o`` (observer states: theta_hat, theta_dot_hat, fast-channel states), ``kx``
    (the fast channel's ``u_f = C x_f``), ``theta_hat`` again, ``vps_hat``, ``om`` (the
    rate the slow law reads: ``theta_dot_hat`` plus the fast channel's ``rate_row`` share,
    the hub-load compensation), then the loop's
    nonlinear scalars ``tau, d, v_pa, theta_m, v_ps_m``, the saturated
    ``sigma / alpha`` and the observer switching terms. Rows are ordered so
    that the three saturations and the two output errors are single
    operations on adjacent rows.
    """

    #: The rows after ``x_o``, in order.
    ROWS = ("kx", "th_hat2", "vps_hat", "om", "tau", "d", "v", "thm", "vpsm", "s", "sws", "swf")

    def __init__(self, n_o):
        self.n_o = n_o
        for offset, name in enumerate(self.ROWS):
            setattr(self, name, n_o + offset)
        self.n_rows = n_o + len(self.ROWS)
        self.n_gemm = self.tau  # x_o, kx, theta_hat, vps_hat, om: one matrix product
        # R row of each entry of the StepLayout's n = [tau, d, v, theta_m, v_ps_m, sw_s, sw_f]
        self.n_rows_of_n = (self.tau, self.d, self.v, self.thm, self.vpsm, self.sws, self.swf)


def observer_matrix(loop):
    """Observer rows of a loop's step matrix, on the record's row layout
    (:class:`RecordRows`)."""
    lay = loop.controller_layout
    n_x, n_p = lay.n_states, lay.n_plant
    n_o = n_x - n_p
    s = lay.step_matrix
    if np.any(s[n_p:n_x, :n_p] != 0) or np.any(s[:n_p, n_p:n_x] != 0):
        raise ValueError("simulate_batch needs the plant and the observers to interact only "
                         "through the nonlinear scalars (the StepLayout of a SampledLoop)")
    rows = RecordRows(n_o)
    # outputs: x_o (n_o), kx, theta_hat (copy of x_o[0]), vps_hat, the law's rate
    pick = np.r_[np.arange(n_p, n_x), n_x + 4, n_p, n_x + 5, n_x + 3]
    mo = np.zeros((rows.n_gemm, rows.n_rows))
    mo[:, :n_o] = s[pick][:, n_p:n_x]
    for col, row in enumerate(rows.n_rows_of_n):
        mo[:, row] = s[pick][:, n_x + col]
    return mo


# -------------------------------------------------------------------- the chunk
@dataclass
class Chunk:
    """What the engines and reducers of one chunk read (built by :func:`prepare_chunk`).

    The per-run values are Python floats when every run of the chunk shares them (the
    numpy engine's step is then cheaper), else arrays over the runs.
    """

    n_b: int
    n_steps: int
    t: np.ndarray
    reference: tuple          # theta_d, theta_d_dot, theta_d_ddot on t
    rows: RecordRows
    n_design: int
    has_fast: bool
    mo_shared: np.ndarray | None
    mo_batch: np.ndarray | None
    law: dict                 # lam, k_sw, m_hat, tau_max, v_max, kpg, dv
    use_dv: bool
    divisor: np.ndarray       # (3, runs or 1): alpha, slow and fast observer boundaries
    res: np.ndarray
    quantise: bool
    res_safe: np.ndarray
    has_res: np.ndarray
    g0: object
    tip_limit: np.ndarray
    feed: dict                # d_vps_tau, d_vps_v, d_tip_tau, d_tip_v
    use_feed: bool
    held: tuple               # R rows of the held tau, d, v_pa
    divergence_angle: float
    method: str
    plant: object
    rblk: np.ndarray          # (block + 1, rows, runs): the record
    raw: np.ndarray           # (block + 1, 6, raw width * runs): raw plant outputs
    noise_blk: np.ndarray     # (block + 1, runs): the sensor noise of the block
    any_noise: bool
    pending: tuple = ()       # R rows of the pending tau, v_pa (a computation delay)
    feed_pending: bool = False  # the sensors' feedthrough sees them (a whole-sample delay)

    @property
    def block(self):
        """Samples per block."""
        return self.rblk.shape[0] - 1


def prepare_chunk(loops, modal, trajectory, t_end, dists, initial_states, divergence_angle,
                  block_steps, method, any_noise):
    """The :class:`Chunk` of ``loops`` (same dimensions and rate) over the maneuver, its
    record's row 0 set from the initial states."""
    ref = loops[0]
    n_b = len(loops)
    dt, rate = ref.dt, ref.sample_rate
    n_steps = round(t_end * rate)
    t = np.arange(n_steps + 1) * dt
    reference = trajectory.sample(t)
    n_x, n_p = ref.controller_layout.n_states, ref.controller_layout.n_plant
    n_o = n_x - n_p
    rows = RecordRows(n_o)

    mos = [observer_matrix(lp) for lp in loops]
    shared_obs = all(np.array_equal(mos[0], m) for m in mos[1:])
    slows = [lp.slow_law for lp in loops]
    law = {
        "lam": scalar_or_array([s.slope for s in slows]),
        "k_sw": scalar_or_array([s.switching_gain for s in slows]),
        "m_hat": scalar_or_array([s.inertia for s in slows]),
        "tau_max": scalar_or_array([lp.torque_limit for lp in loops]),
        "v_max": scalar_or_array([lp.voltage_limit for lp in loops]),
        "kpg": scalar_or_array([lp.fast_channel.tau_gain for lp in loops]),
        "dv": scalar_or_array([lp.fast_channel.measurement_gain for lp in loops]),
    }
    divisor = np.array([
        [s.boundary_layer for s in slows],
        [lp.slow_observer.boundary for lp in loops],
        [lp.fast_channel.boundary for lp in loops],
    ])
    if np.all(divisor == divisor[:, :1]):
        divisor = np.ascontiguousarray(divisor[:, :1])
    res = np.array([d.encoder_resolution for d in dists])
    res_safe = np.where(res > 0, res, 1.0)
    # the sensors see the inputs held over the last sample through the plant's
    # feedthrough (truncation correction); the held [tau, d, v_pa] are the last x_o rows
    feeds = [feedthrough(lp) for lp in loops]
    feed = {"d_vps_tau": scalar_or_array([f[0][0] for f in feeds]),
            "d_vps_v": scalar_or_array([f[0][1] for f in feeds]),
            "d_tip_tau": scalar_or_array([f[1][0] for f in feeds]),
            "d_tip_v": scalar_or_array([f[1][1] for f in feeds])}
    use_feed = ref.controller_layout.n_held > 0 and any(np.any(np.asarray(f) != 0) for f in feeds)

    plant = ModalPlant(modal, dt) if method == "modal" else DensePlant(loops)
    lay = ref.controller_layout
    # a computation delay: the pending commands are observer-side states of the record;
    # with a whole-sample delay the inputs held at a sample (the feedthrough's) are they
    pending = tuple(range(lay.delay.start - n_p, lay.delay.stop - n_p)) if lay.n_delay else ()
    delays = {lp.delay_samples for lp in loops}
    if len(delays) > 1 and 1 in delays:
        raise ValueError(f"loops of one batch must all have delay_samples=1 or all "
                         f"below it, got {sorted(delays)}")
    x0 = np.zeros((n_b, n_p))
    if initial_states is None:
        x0[:, 0] = trajectory.theta_0
    else:
        x0[:] = initial_states
    nblk = int(block_steps)
    c = Chunk(
        n_b=n_b, n_steps=n_steps, t=t, reference=reference, rows=rows,
        n_design=ref.model.n_modes, has_fast=ref.fast_channel.estimates_fast_state,
        mo_shared=mos[0] if shared_obs else None,
        mo_batch=None if shared_obs else np.stack(mos),
        law=law, use_dv=bool(np.any(np.asarray(law["dv"]) != 0)), divisor=divisor, res=res,
        quantise=bool(np.any(res > 0)), res_safe=res_safe, has_res=res > 0,
        g0=scalar_or_array([lp.model.quasi_steady_gain[0] for lp in loops]),
        tip_limit=np.array([lp.plant.params.beam.length for lp in loops]),
        feed=feed, use_feed=use_feed, held=(n_o - 3, n_o - 2, n_o - 1),
        divergence_angle=divergence_angle, method=method, plant=plant,
        rblk=np.zeros((nblk + 1, rows.n_rows, n_b)),
        raw=np.zeros((nblk + 1, 6, plant.raw_width * n_b)),
        noise_blk=np.zeros((nblk + 1, n_b)), any_noise=any_noise,
        pending=pending, feed_pending=bool(pending) and 1 in delays,
    )
    # the slow observer starts at rest at the first encoder reading, as in simulate
    theta_0 = np.where(res > 0, np.round(x0[:, 0] / res_safe) * res_safe, x0[:, 0])
    c.rblk[0, 0] = theta_0
    c.rblk[0, rows.th_hat2] = theta_0
    plant.set_state(x0)
    plant.outputs_raw(c.raw[0])
    plant.first_two(c.raw[0], c.rblk[0, rows.thm:rows.vpsm + 1])
    return c


def block_signals(c, rsl, ysl):
    """The signals of a reduced block by name (what the metrics and the traces read)."""
    rows = c.rows
    sig = {"theta": ysl[:, 0], "tip": ysl[:, 2], "theta_dot": ysl[:, 3],
           "tau": rsl[:, rows.tau], "v_pa": rsl[:, rows.v], "theta_hat": rsl[:, 0],
           "theta_dot_hat": rsl[:, 1], "sat_sigma": rsl[:, rows.s], "g0": c.g0}
    if c.has_fast:
        sig.update(z1=ysl[:, 4], w1=ysl[:, 5], z_hat1=rsl[:, 2],
                   w_hat1=rsl[:, 2 + c.n_design])
    return sig


# ------------------------------------------------------------------- step engines
class NumpySteps:
    """The numpy step engine: each sample some forty numpy calls over the runs (the
    Python cost of a step is paid once per chunk); the modal or the dense plant.

    Methods (the step-engine interface, shared with :class:`CompiledSteps`):
    ``steps(k0, nb)`` fills rows ``0 .. nb - 1`` of the record with the samples ``k0 ..
    k0 + nb - 1`` (and row ``nb``'s observer states and measurements, unless the run
    ends); ``outputs(nb)`` the plant's output rows of the block; ``carry(nb, diverged)``
    prepares the next block.
    """

    name = "numpy"

    def __init__(self, c: Chunk):
        self.c = c
        rows, rblk, raw, nblk = c.rows, c.rblk, c.raw, c.block
        i_thm, i_vpsm, i_s, i_tau, i_v, i_d = rows.thm, rows.vpsm, rows.s, rows.tau, rows.v, \
            rows.d
        i_kx, i_err, i_err_end, i_sat_end = rows.kx, rows.th_hat2, rows.vps_hat + 1, rows.swf + 1
        n_gemm = rows.n_gemm
        # views of every row of the block buffers, made once
        self.views = []
        for j in range(nblk + 1):
            r = rblk[j]
            nxt = rblk[min(j + 1, nblk)]
            self.views.append((
                r, r[rows.om], r[i_thm], r[i_vpsm], r[i_s], r[i_thm:i_vpsm + 1],
                r[i_err:i_err_end], r[i_s + 1:i_sat_end], r[i_s:i_sat_end], r[i_tau], r[i_v],
                r[i_kx], r[i_d], nxt[:n_gemm], raw[min(j + 1, nblk)],
                nxt[i_thm:i_vpsm + 1], c.noise_blk[j],
            ))
        self.reference = tuple(x.tolist() for x in c.reference)
        self.work = tuple(np.empty(c.n_b) for _ in range(5))

    def steps(self, k0, nb):
        """Samples ``k0 .. k0 + nb - 1`` into rows ``0 .. nb - 1`` of the record."""
        c = self.c
        law = c.law
        lam, k_sw, m_hat, kpg, dv = law["lam"], law["k_sw"], law["m_hat"], law["kpg"], \
            law["dv"]
        tau_max, v_max = law["tau_max"], law["v_max"]
        neg_tau_max, neg_v_max = -tau_max, -v_max
        d_vps_tau, d_vps_v = c.feed["d_vps_tau"], c.feed["d_vps_v"]
        quantise, any_noise, use_dv, use_feed = c.quantise, c.any_noise, c.use_dv, c.use_feed
        res_safe, has_res, divisor = c.res_safe, c.has_res, c.divisor
        shared_obs, mo_shared, mo_batch = c.mo_shared is not None, c.mo_shared, c.mo_batch
        dense = c.method == "dense"
        plant = c.plant
        plant_step, outputs_raw, first_two = plant.step, plant.outputs_raw, plant.first_two
        td_l, tdd_l, tddd_l = self.reference
        n_steps = c.n_steps
        e, e_dot, tmp, utau, utau_1 = self.work
        delayed = bool(c.pending)
        if delayed:
            i_tau_1, i_v_1 = c.pending
            feed_pending = c.feed_pending
        mul, add, sub, div = np.multiply, np.add, np.subtract, np.divide
        mini, maxi, copyto, rnd = np.minimum, np.maximum, np.copyto, np.round
        ones = 1.0
        views = self.views
        for j in range(nb):
            k = k0 + j
            (r, om_hat, thm, vpsm, sig, meas, est, err, sat, tau, v, kx, d, r_next,
             raw_next, meas_next, nz_j) = views[j]
            if quantise:
                div(thm, res_safe, out=tmp)
                rnd(tmp, out=tmp)
                mul(tmp, res_safe, out=tmp)
                copyto(thm, tmp, where=has_res)
            if any_noise:
                add(vpsm, nz_j, out=vpsm)
            # sliding variable, then the three saturations at once
            sub(thm, td_l[k], out=e)
            sub(om_hat, tdd_l[k], out=e_dot)
            mul(e, lam, out=sig)
            add(sig, e_dot, out=sig)
            sub(meas, est, out=err)  # [theta_m, vps_m] - [theta_hat, vps_hat]
            div(sat, divisor, out=sat)
            mini(sat, ones, out=sat)
            maxi(sat, -ones, out=sat)
            # tau = M (theta_d'' - lam e_dot) - k sat(sigma / alpha); v = kpg tau - K x_f
            mul(e_dot, lam, out=tmp)
            sub(tddd_l[k], tmp, out=tmp)
            mul(tmp, m_hat, out=tmp)
            mul(sig, k_sw, out=e)
            sub(tmp, e, out=tau)
            mini(tau, tau_max, out=tau)
            maxi(tau, neg_tau_max, out=tau)
            mul(tau, kpg, out=v)
            add(v, kx, out=v)
            if use_dv:
                mul(vpsm, dv, out=tmp)
                add(v, tmp, out=v)
            mini(v, v_max, out=v)
            maxi(v, neg_v_max, out=v)
            if k == n_steps:
                break
            if shared_obs:
                np.dot(mo_shared, r, out=r_next)
            else:
                np.einsum("bij,jb->ib", mo_batch, r, out=r_next)
            add(tau, d, out=utau)
            u_feed, v_feed = utau, v
            if delayed:  # the pending commands act over the first part of the step
                tau_1, v_1 = r[i_tau_1], r[i_v_1]
                add(tau_1, d, out=utau_1)
                if dense:
                    plant_step(tau, d, v, tau_1, v_1)
                else:
                    plant_step(utau, v, utau_1, v_1)
                if feed_pending:
                    u_feed, v_feed = utau_1, v_1
            elif dense:
                plant_step(tau, d, v)
            else:
                plant_step(utau, v)
            outputs_raw(raw_next)
            first_two(raw_next, meas_next)
            if use_feed:
                vps_next = meas_next[1]
                mul(u_feed, d_vps_tau, out=tmp)
                add(vps_next, tmp, out=vps_next)
                mul(v_feed, d_vps_v, out=tmp)
                add(vps_next, tmp, out=vps_next)

    def outputs(self, nb):
        """The plant's six output rows of the block, (nb, 6, runs)."""
        return self.c.plant.finish(self.c.raw[:nb])

    def carry(self, nb, diverged):
        """Row ``nb`` of the raw outputs becomes row 0 of the next block (diverged runs
        zeroed)."""
        raw = self.c.raw
        raw[0] = raw[nb]
        if np.any(diverged):
            raw[0][:, np.repeat(diverged, self.c.plant.raw_width)] = 0.0


class CompiledSteps:
    """The compiled step engine: the samples of a block as one compiled function
    (:func:`~smartbeam.loop.batch_compiled.block_steps`) over the modal plant, every
    per-run scalar as an array over the runs, the plant's arrays run-major, split into
    real and imaginary parts; it holds the plant's output rows while it steps.

    The step-engine interface of :class:`NumpySteps`.
    """

    name = "compiled"

    def __init__(self, c: Chunk):
        n_b = c.n_b
        plant, rows = c.plant, c.rows

        def runs(x):
            return per_run(x, n_b)

        def split(x):  # complex (modes, runs) -> (modes, 2, runs)
            return np.ascontiguousarray(np.stack([x.real, x.imag], axis=1))

        self.c = c
        self.plant = plant
        pending = c.pending or (0, 0)
        self.rows = (rows.thm, rows.vpsm, rows.s, rows.sws, rows.swf, rows.tau, rows.v, rows.d,
                     rows.kx, rows.th_hat2, rows.vps_hat, rows.om, rows.n_gemm, *pending)
        self.flags = (c.quantise, c.any_noise, c.use_dv, c.use_feed, bool(plant.use_v),
                      bool(plant.rigid_v), c.mo_shared is not None, bool(c.pending),
                      c.feed_pending)
        law = c.law
        self.law = np.stack([runs(x) for x in (
            law["lam"], law["k_sw"], law["m_hat"], law["tau_max"], law["v_max"], law["kpg"],
            law["dv"], c.feed["d_vps_tau"], c.feed["d_vps_v"])])
        self.divisor = np.array(np.broadcast_to(c.divisor, (3, n_b)), dtype=float)
        self.res_safe = runs(c.res_safe)
        self.has_res = np.ascontiguousarray(c.has_res, dtype=np.bool_)
        self.mo = np.ascontiguousarray(c.mo_shared[None] if c.mo_shared is not None
                                       else c.mo_batch)
        self.lam = split(plant.lam)
        self.beta = np.ascontiguousarray(np.stack([split(plant.beta_tau),
                                                   split(plant.beta_v)], axis=1))
        self.rigid = np.stack([runs(plant.rp_tau), runs(plant.rv_tau), runs(plant.rp_v),
                               runs(plant.rv_v)])
        # a computation delay's pending commands: their modal and rigid terms
        self.beta_1 = np.ascontiguousarray(np.stack([split(plant.beta_1_tau),
                                                     split(plant.beta_1_v)], axis=1))
        rp_t, rp_v, rv_t, rv_v = plant.rigid_1
        self.rigid_1 = np.stack([runs(rp_t), runs(rv_t), runs(rp_v), runs(rv_v)])
        # output rows (6, modes + 1, 2B) interleaved -> (modes + 1, 6, 2, B)
        n_out, n_q = plant.g.shape[:2]
        self.g = np.ascontiguousarray(
            plant.g.reshape(n_out, n_q, n_b, 2).transpose(1, 0, 3, 2))
        self.reference = tuple(np.ascontiguousarray(x, dtype=float) for x in c.reference)
        self.tmp = np.empty(n_b)
        self.work = np.empty((8, n_b))
        self.z = np.empty((n_q, 2, n_b))
        #: the plant's output rows of the block, (steps + 1, 6, runs): row 0 carried over
        self.y = np.zeros((c.block + 1, n_out, n_b))
        self.y[0] = c.raw[0].reshape(n_out, -1, 2).sum(axis=-1)

    def steps(self, k0, nb):
        """Samples ``k0 .. k0 + nb - 1`` into rows ``0 .. nb - 1`` of the record."""
        c, p = self.c, self.plant
        n_q = self.z.shape[0]
        self.z[:] = p.zr.reshape(n_q, -1, 2).transpose(0, 2, 1)
        batch_compiled.block_steps(
            k0, nb, c.n_steps, self.rows, self.flags, c.rblk, self.y, c.noise_blk, self.z,
            self.lam, self.beta, self.rigid, float(p.dt), self.g, self.mo, *self.reference,
            self.law, self.divisor, self.res_safe, self.has_res, self.tmp, self.work,
            self.beta_1, self.rigid_1)
        p.zr[:] = self.z.transpose(0, 2, 1).reshape(n_q, -1)

    def outputs(self, nb):
        """The block's output rows, a view: the reducer corrects them in place (row ``nb``,
        the next block's row 0, is not among them)."""
        return self.y[:nb]

    def carry(self, nb, diverged):
        """Row ``nb`` of the outputs becomes row 0 of the next block."""
        self.y[0] = self.y[nb]
        self.y[0][:, diverged] = 0.0


# ----------------------------------------------------------------------- reducers
class NumpyReducer:
    """The numpy reducer: the tip's feedthrough, the divergence test and
    :meth:`MetricAccumulator.update <smartbeam.loop.batch_metrics.MetricAccumulator.update>`
    as numpy passes over the block.

    ``reduce(k0, nb, rsl, ysl, diverged, diverged_at)`` (the reducer interface, shared with
    :class:`CompiledReducer`) updates ``diverged``, ``diverged_at`` and the metrics and
    zeroes the rows of diverged runs.
    """

    name = "numpy"

    def __init__(self, c: Chunk, metrics):
        self.c = c
        self.metrics = metrics

    def reduce(self, k0, nb, rsl, ysl, diverged, diverged_at):
        c = self.c
        rows, (held_tau, held_d, held_v) = c.rows, c.held
        angle, tip_limit = c.divergence_angle, c.tip_limit
        if c.use_feed:  # the recorded tip is what a sampler sees, as in simulate
            ysl[:, 2] += c.feed["d_tip_tau"] * (rsl[:, held_tau] + rsl[:, held_d]) \
                + c.feed["d_tip_v"] * rsl[:, held_v]
        j0 = 1 if k0 == 0 else 0  # the initial state is not checked (as in simulate)
        th_b, tip_b = ysl[j0:, 0], ysl[j0:, 2]
        # comparisons with NaN are false: a non-finite state fails them too (within
        # a step it reaches theta or the tip)
        # (the block's largest |theta|, |tip|, |tau|, |v_pa| per run first: NaN wins
        # the max and fails the test; the step-by-step test only for a run that fails)
        ok = ((np.abs(th_b).max(axis=0, initial=0.0) < angle)
              & (np.abs(tip_b).max(axis=0, initial=0.0) < tip_limit)
              & (np.abs(rsl[j0:, rows.tau]).max(axis=0, initial=0.0) < np.inf)
              & (np.abs(rsl[j0:, rows.v]).max(axis=0, initial=0.0) < np.inf))
        new_bad = ~ok & ~diverged
        if np.any(new_bad):
            # within_limits, written out over the block
            bad = ~((th_b > -angle) & (th_b < angle) & (tip_b > -tip_limit)
                    & (tip_b < tip_limit))
            bad |= ~np.isfinite(rsl[j0:, rows.tau]) | ~np.isfinite(rsl[j0:, rows.v])
            first = np.argmax(bad, axis=0)
            diverged_at[new_bad] = c.t[k0 + j0 + first[new_bad]]
            diverged |= new_bad
        if np.any(diverged):
            ysl[:, :, diverged] = 0.0
            rsl[:, :, diverged] = 0.0
        self.metrics.update(k0, c.reference[0][k0:k0 + nb], block_signals(c, rsl, ysl))


class CompiledReducer:
    """The compiled reducer: the tip's feedthrough, the divergence test and the metrics'
    accumulation in one compiled pass over the block
    (:func:`~smartbeam.loop.batch_compiled.reduce_block`); the reducer interface of
    :class:`NumpyReducer`. Available when the metrics' decay windows are disjoint
    (:meth:`MetricAccumulator.compiled_arguments
    <smartbeam.loop.batch_metrics.MetricAccumulator.compiled_arguments>`)."""

    name = "compiled"

    def __init__(self, c: Chunk, metrics):
        self.c = c
        self.arguments = metrics.compiled_arguments()
        rows = c.rows
        n_b = c.n_b
        self.rows = (rows.tau, rows.v, *c.held, 2, 2 + c.n_design, rows.s)
        self.feed = np.stack([per_run(c.feed["d_tip_tau"], n_b),
                              per_run(c.feed["d_tip_v"], n_b)])
        self.limits = np.stack([per_run(c.divergence_angle, n_b), per_run(c.tip_limit, n_b)])
        self.g0 = per_run(c.g0, n_b)
        self.first_bad = np.full(n_b, -1, dtype=np.int64)

    def reduce(self, k0, nb, rsl, ysl, diverged, diverged_at):
        c = self.c
        j0 = 1 if k0 == 0 else 0  # the initial state is not checked (as in simulate)
        if batch_compiled.reduce_block(
                k0, nb, j0, rsl, ysl, self.rows, c.reference[0], self.feed, c.use_feed,
                self.limits, diverged, self.first_bad, *self.arguments, self.g0, c.has_fast):
            new_bad = self.first_bad >= 0
            diverged_at[new_bad] = c.t[k0 + self.first_bad[new_bad]]
            self.first_bad[new_bad] = -1
        if np.any(diverged):
            ysl[:, :, diverged] = 0.0
            rsl[:, :, diverged] = 0.0
