"""The compiled engine of the batched kernel (numba).

The numpy engine of :func:`smartbeam.loop.simulate_batch` steps its batch with some forty
numpy calls per step on arrays of one value per run, whose fixed cost dominates at the
batch sizes of a study. With numba (a dependency of smartbeam where it installs, see
:mod:`smartbeam.loop.engine`), the default, the same steps of a block -- the same
arithmetic in the same order per run, on the same buffers -- run as one compiled function
over steps and runs. Only sums over several terms (the observers' matrix product, the six
output rows of the modal plant) add in another order than numpy's, so the two engines
agree to round-off, not to the bit; the tests check them equal to 1e-12 (and the numpy
engine against the loop's own :meth:`~smartbeam.loop.SampledLoop.simulate` and the laws of
:mod:`smartbeam.gains`). A finished block is reduced by one compiled pass as well
(:func:`reduce_block`: the divergence test and the metrics' accumulation), which the same
tests check against the numpy engine's reduction and against
:func:`~smartbeam.loop.metrics.run_metrics`.

The compiled function is cached on disk (numba's ``cache=True``): a process that finds the
cache loads it in a fraction of a second; the first ever call compiles it (a few seconds).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ACCUMULATORS", "block_steps", "load_compiled", "reduce_block"]

from .engine import COMPILED_AVAILABLE, numba  # noqa: F401 (batch.py reads it here)

#: The rows of the metric accumulators' array (one column per run), in the order
#: :func:`reduce_block` indexes them; :class:`~smartbeam.loop.batch_metrics.MetricAccumulator`
#: names its arrays after them.
ACCUMULATORS = ("max_err", "final_err", "peak_maneuver", "ss_after", "ss_late", "peak_final",
                "peak_after", "peak", "peak_tau", "peak_v", "ss_obs_theta", "ss_obs_omega",
                "ss_obs_z", "ss_obs_w", "ss_z")
# the same rows as the compiled code names them (numba reads module integers as
# constants); a wrong order would show as metrics that differ between the engines
(_MAX_ERR, _FINAL_ERR, _PEAK_MANEUVER, _SS_AFTER, _SS_LATE, _PEAK_FINAL, _PEAK_AFTER, _PEAK,
 _PEAK_TAU, _PEAK_V, _SS_OBS_THETA, _SS_OBS_OMEGA, _SS_OBS_Z, _SS_OBS_W,
 _SS_Z) = range(len(ACCUMULATORS))

# up to this many runs the observer product sums run by run even when the runs share
# one observer, and the output rows sum run by run in registers: loops over so few runs
# cost more than they save
_FEW_RUNS = 8


def _clip_unit(x):
    # np.minimum / np.maximum semantics: NaN stays NaN
    if x > 1.0:
        return 1.0
    if x < -1.0:
        return -1.0
    return x


def _clip(x, hi):
    if x > hi:
        return hi
    if x < -hi:
        return -hi
    return x


def _block_steps(k0, nb, n_steps, rows, flags, R, Y, noise, z, lam, beta, rigid, dt, g, mo,
                 td, tdd, tddd, law, divisor, res_safe, has_res, tmp_a, work, beta_1, rigid_1):
    """Steps ``k0 .. k0 + nb - 1`` of a block, as the numpy step engine
    (:class:`~smartbeam.loop.batch_engines.NumpySteps`).

    ``R`` is the block record (steps, rows, runs), ``Y`` the plant's six output rows
    (steps, 6, runs); the plant's arrays have the runs last: the modal state ``z``
    (modes + 1, 2, runs) (real and imaginary part; the last row is the rigid position and
    velocity), ``lam`` and ``beta`` (modes, 2, runs) and (modes, 2, 2, runs) (of tau and
    v_pa), ``g`` (modes + 1, 6, 2, runs) the output rows on ``z``, ``rigid`` (4, runs)
    the rigid-body input terms (rp_tau, rv_tau, rp_v, rv_v); ``law`` holds the per-run
    scalars (slope, switching gain, inertia, torque limit, voltage limit, tau gain,
    measurement gain, v_ps feedthrough of tau and of v); ``work`` (8, runs) is scratch.
    With a computation delay (``delayed``) the record's rows ``i_tau_1, i_v_1`` hold the
    pending commands, which act through ``beta_1`` and ``rigid_1`` (the shapes of ``beta``
    and ``rigid``); ``feed_pending``: the sensor's feedthrough sees them.
    Returns the steps done.
    """
    (i_thm, i_vpsm, i_s, i_sws, i_swf, i_tau, i_v, i_d, i_kx, i_th2, i_vpsh, i_om,
     n_gemm, i_tau_1, i_v_1) = rows
    quantise, any_noise, use_dv, use_feed, use_v, rigid_v, shared, delayed, feed_pending = flags
    n_b = R.shape[2]
    m = lam.shape[0]
    n_rows = R.shape[1]
    n_mo = mo.shape[0]
    u = work[0]  # tau + d of the step
    y_im = work[1:7]
    u_1 = work[7]  # the pending tau + d of the step (a computation delay)
    for j in range(nb):
        k = k0 + j
        r = R[j]
        td_k = td[k]
        tdd_k = tdd[k]
        tddd_k = tddd[k]
        # the nonlinear sample, in loops small enough for the compiler to vectorise (each
        # with few rows of the record: it cannot prove the rows apart, and checks them at
        # run time); the arithmetic of each value as in one loop
        r_thm = r[i_thm]
        r_vpsm = r[i_vpsm]
        r_om = r[i_om]
        r_s = r[i_s]
        r_tau = r[i_tau]
        r_v = r[i_v]
        if quantise:
            for b in range(n_b):
                thm = r_thm[b]
                if has_res[b]:
                    thm = np.rint(thm / res_safe[b]) * res_safe[b]
                r_thm[b] = thm
        if any_noise:
            noise_j = noise[j]
            for b in range(n_b):
                r_vpsm[b] = r_vpsm[b] + noise_j[b]
        slope_r = law[0]
        div0 = divisor[0]
        for b in range(n_b):
            e = r_thm[b] - td_k
            e_dot = r_om[b] - tdd_k
            r_s[b] = _clip_unit((e * slope_r[b] + e_dot) / div0[b])
        r_sws = r[i_sws]
        r_th2 = r[i_th2]
        div1 = divisor[1]
        for b in range(n_b):
            r_sws[b] = _clip_unit((r_thm[b] - r_th2[b]) / div1[b])
        r_swf = r[i_swf]
        r_vpsh = r[i_vpsh]
        div2 = divisor[2]
        for b in range(n_b):
            r_swf[b] = _clip_unit((r_vpsm[b] - r_vpsh[b]) / div2[b])
        law1 = law[1]
        law2 = law[2]
        law3 = law[3]
        for b in range(n_b):
            e_dot = r_om[b] - tdd_k
            r_tau[b] = _clip((tddd_k - e_dot * slope_r[b]) * law2[b] - r_s[b] * law1[b],
                             law3[b])
        r_kx = r[i_kx]
        law4 = law[4]
        law5 = law[5]
        law6 = law[6]
        for b in range(n_b):
            v = r_tau[b] * law5[b] + r_kx[b]
            if use_dv:
                v = v + r_vpsm[b] * law6[b]
            r_v[b] = _clip(v, law4[b])
        if k == n_steps:
            return j + 1
        # the observers: R[j + 1][:n_gemm] = mo @ R[j] (one matrix for all, or one per run)
        nxt = R[j + 1]
        if shared and n_b > _FEW_RUNS:
            for i in range(n_gemm):
                for b in range(n_b):
                    tmp_a[b] = 0.0
                for c in range(n_rows):
                    coef = mo[0, i, c]
                    if coef != 0.0:
                        for b in range(n_b):
                            tmp_a[b] += coef * r[c, b]
                for b in range(n_b):
                    nxt[i, b] = tmp_a[b]
        else:
            for b in range(n_b):
                for i in range(n_gemm):
                    dot = 0.0
                    for c in range(n_rows):
                        dot += mo[b % n_mo, i, c] * r[c, b]
                    nxt[i, b] = dot
        # the modal plant: Z <- lam Z + beta u per flexible mode, the rigid double
        # integrator, then the six output rows of the new state, every loop over the runs
        # innermost (contiguous arrays: vector instructions) -- but for a few runs the
        # output sums run by run, in registers. Each run's sums add in the same order
        # either way (over its modes, real and imaginary parts apart).
        vv = r[i_v]
        vv_1 = r[i_v_1]
        for b in range(n_b):
            u[b] = r[i_tau, b] + r[i_d, b]
        if delayed:
            for b in range(n_b):
                u_1[b] = r[i_tau_1, b] + r[i_d, b]
        y = Y[j + 1]
        for q in range(m):
            zq = z[q]
            lq = lam[q]
            bq = beta[q]
            for b in range(n_b):
                zre = zq[0, b]
                zim = zq[1, b]
                lre = lq[0, b]
                lim = lq[1, b]
                nre = (zre * lre - zim * lim) + bq[0, 0, b] * u[b]
                nim = (zre * lim + zim * lre) + bq[0, 1, b] * u[b]
                if use_v:
                    nre = nre + bq[1, 0, b] * vv[b]
                    nim = nim + bq[1, 1, b] * vv[b]
                if delayed:
                    b1 = beta_1[q]
                    nre = nre + b1[0, 0, b] * u_1[b]
                    nim = nim + b1[0, 1, b] * u_1[b]
                    nre = nre + b1[1, 0, b] * vv_1[b]
                    nim = nim + b1[1, 1, b] * vv_1[b]
                zq[0, b] = nre
                zq[1, b] = nim
        zm = z[m]
        for b in range(n_b):
            pos = zm[0, b]
            vel = zm[1, b]
            pos = pos + vel * dt
            pos = pos + u[b] * rigid[0, b]
            vel = vel + u[b] * rigid[1, b]
            if rigid_v:
                pos = pos + vv[b] * rigid[2, b]
                vel = vel + vv[b] * rigid[3, b]
            if delayed:
                pos = pos + u_1[b] * rigid_1[0, b] + vv_1[b] * rigid_1[2, b]
                vel = vel + u_1[b] * rigid_1[1, b] + vv_1[b] * rigid_1[3, b]
            zm[0, b] = pos
            zm[1, b] = vel
        if n_b <= _FEW_RUNS:
            for b in range(n_b):
                a0 = a1 = a2 = a3 = a4 = a5 = 0.0
                c0 = c1 = c2 = c3 = c4 = c5 = 0.0
                for q in range(m + 1):
                    zre = z[q, 0, b]
                    zim = z[q, 1, b]
                    a0 += g[q, 0, 0, b] * zre
                    c0 += g[q, 0, 1, b] * zim
                    a1 += g[q, 1, 0, b] * zre
                    c1 += g[q, 1, 1, b] * zim
                    a2 += g[q, 2, 0, b] * zre
                    c2 += g[q, 2, 1, b] * zim
                    a3 += g[q, 3, 0, b] * zre
                    c3 += g[q, 3, 1, b] * zim
                    a4 += g[q, 4, 0, b] * zre
                    c4 += g[q, 4, 1, b] * zim
                    a5 += g[q, 5, 0, b] * zre
                    c5 += g[q, 5, 1, b] * zim
                y[0, b] = a0 + c0
                y[1, b] = a1 + c1
                y[2, b] = a2 + c2
                y[3, b] = a3 + c3
                y[4, b] = a4 + c4
                y[5, b] = a5 + c5
        else:
            # the rows' sums over the real parts in y, over the imaginary parts in y_im
            for i in range(6):
                for b in range(n_b):
                    y[i, b] = 0.0
                    y_im[i, b] = 0.0
            for q in range(m + 1):
                zq = z[q]
                gq = g[q]
                for i in range(6):
                    g_re = gq[i, 0]
                    g_im = gq[i, 1]
                    y_i = y[i]
                    y_im_i = y_im[i]
                    for b in range(n_b):
                        y_i[b] += g_re[b] * zq[0, b]
                        y_im_i[b] += g_im[b] * zq[1, b]
            for i in range(6):
                for b in range(n_b):
                    y[i, b] = y[i, b] + y_im[i, b]
        for b in range(n_b):
            nxt[i_thm, b] = y[0, b]
            vps = y[1, b]
            if use_feed and feed_pending:
                vps = vps + u_1[b] * law[7, b]
                vps = vps + vv_1[b] * law[8, b]
            elif use_feed:
                vps = vps + u[b] * law[7, b]
                vps = vps + vv[b] * law[8, b]
            nxt[i_vpsm, b] = vps
    return nb


def _reduce_block(k0, nb, j0, R, Y, rows, theta_d, feed, use_feed, limits, diverged,
                  first_bad, acc, last_abs, last_rel, last_out, win_peak, window_of, thresholds,
                  fractions, marks, g0, has_fast):
    """What the numpy engine does with a finished block, in one pass: the sampled tip's
    feedthrough correction, the divergence test and
    :meth:`~smartbeam.loop.batch_metrics.MetricAccumulator.update`.

    The second definition of that update (a pass over the block in compiled code costs a
    fraction of forty numpy passes); the tests check the engines' metrics equal to
    round-off and both against :func:`~smartbeam.loop.metrics.run_metrics`. ``R`` and ``Y``
    are the block's record and output rows (steps, rows, runs); the tip row of ``Y`` is
    corrected in place. ``rows`` = (tau, v_pa, held tau, held d, held v_pa, z_hat_1,
    eps dz_hat_1/dt, sat(sigma / alpha)) rows of ``R``; ``last_out`` (runs) the last
    sample after t_f with ``|sat(sigma / alpha)| >= 1``; ``feed`` (2, runs) the tip's
    feedthrough of the held tau + d and v_pa; ``limits`` (2, runs) the divergence angle
    and tip limit; ``marks`` = (samples, first sample after t_f, first of the late
    window, first of the final window). A run not yet ``diverged`` that fails the test
    at step ``j >= j0`` gets ``diverged`` and ``first_bad = j``; runs diverged before
    the block are not accumulated (their metrics are NaN). Returns the number of runs
    that diverged here.
    """
    i_tau, i_v, h_tau, h_d, h_v, i_zh, i_wh, i_s = rows
    n_samples, i_after, i_late, i_final = marks
    n_b = Y.shape[2]
    n_thr = thresholds.shape[0]
    n_frac = fractions.shape[0]
    was = diverged.copy()
    n_new = 0
    for j in range(nb):
        k = k0 + j
        ref = theta_d[k]
        yj = Y[j]
        rj = R[j]
        check = j >= j0
        before = k < i_after
        late = k >= i_late
        final = k >= i_final
        last = k == n_samples - 1
        w = window_of[k]
        for b in range(n_b):
            if was[b]:
                continue
            th = yj[0, b]
            tip = yj[2, b]
            if use_feed:
                tip = tip + (feed[0, b] * (rj[h_tau, b] + rj[h_d, b]) + feed[1, b] * rj[h_v, b])
                yj[2, b] = tip
            tau = rj[i_tau, b]
            v = rj[i_v, b]
            if check and not diverged[b]:
                a = limits[0, b]
                lim = limits[1, b]
                if not (th > -a and th < a and tip > -lim and tip < lim
                        and np.isfinite(tau) and np.isfinite(v)):
                    diverged[b] = True
                    first_bad[b] = j
                    n_new += 1
            err = th - ref
            if last:
                acc[_FINAL_ERR, b] = err
            err = abs(err)
            if err > acc[_MAX_ERR, b]:
                acc[_MAX_ERR, b] = err
            atip = abs(tip)
            if atip > acc[_PEAK, b]:
                acc[_PEAK, b] = atip
            if before:
                if atip > acc[_PEAK_MANEUVER, b]:
                    acc[_PEAK_MANEUVER, b] = atip
            else:
                for f in range(n_frac):
                    if atip >= fractions[f] * acc[_PEAK_MANEUVER, b]:
                        last_rel[f, b] = k
                if atip > acc[_PEAK_AFTER, b]:
                    acc[_PEAK_AFTER, b] = atip
                acc[_SS_AFTER, b] += tip * tip
                for i in range(n_thr):
                    if atip >= thresholds[i]:
                        last_abs[i, b] = k
                if abs(rj[i_s, b]) >= 1.0:
                    last_out[b] = k
            if late:
                acc[_SS_LATE, b] += tip * tip
            if final and atip > acc[_PEAK_FINAL, b]:
                acc[_PEAK_FINAL, b] = atip
            if w >= 0 and atip > win_peak[w, b]:
                win_peak[w, b] = atip
            if abs(tau) > acc[_PEAK_TAU, b]:
                acc[_PEAK_TAU, b] = abs(tau)
            if abs(v) > acc[_PEAK_V, b]:
                acc[_PEAK_V, b] = abs(v)
            d = th - rj[0, b]
            acc[_SS_OBS_THETA, b] += d * d
            d = yj[3, b] - rj[1, b]
            acc[_SS_OBS_OMEGA, b] += d * d
            if has_fast:
                # z_f - z_f_hat = (z - tau g) - (z_hat - tau g), as in CompositeLoop.extra_outputs
                tau_g = tau * g0[b]
                d = yj[4, b] - tau_g
                acc[_SS_Z, b] += d * d
                d = d - (rj[i_zh, b] - tau_g)
                acc[_SS_OBS_Z, b] += d * d
                d = yj[5, b] - rj[i_wh, b]
                acc[_SS_OBS_W, b] += d * d
    return n_new


if numba is not None:
    # error_model='numpy': a division by zero gives numpy's inf or nan (as the numpy
    # engine does) instead of a test and a raise around every division, which kept the
    # compiler from vectorising the nonlinear sample's loops over the runs
    _clip_unit = numba.njit(cache=True, inline="always", error_model="numpy")(_clip_unit)
    _clip = numba.njit(cache=True, inline="always", error_model="numpy")(_clip)
    block_steps = numba.njit(cache=True, fastmath=False, error_model="numpy")(_block_steps)
    reduce_block = numba.njit(cache=True, fastmath=False)(_reduce_block)
else:  # pragma: no cover - depends on the environment
    block_steps = reduce_block = None


def load_compiled():
    """Load the compiled functions now rather than at their first block.

    A call on empty arrays of the types :func:`~smartbeam.loop.simulate_batch` passes
    (every array C-contiguous and writable: the engine copies read-only views, so that a
    batch of any size has these types, one specialisation to compile once and load)
    makes numba load them from its cache (about a quarter of a second); a study's worker
    processes do it while they wait for their first batch. Returns whether the compiled
    engine is available.
    """
    if numba is None:  # pragma: no cover - depends on the environment
        return False
    real = np.zeros
    ints = np.zeros(0, dtype=np.int64)
    flags = np.zeros(0, dtype=np.bool_)
    block = real((0, 0, 0))
    block_steps(0, 0, 0, (0,) * 15, (False,) * 9, block, block, real((0, 0)), block, block,
                real((0, 0, 0, 0)), real((0, 0)), 0.0, real((0, 0, 0, 0)), block, real(0),
                real(0), real(0), real((0, 0)), real((0, 0)), real(0), flags, real(0),
                real((8, 0)), real((0, 0, 0, 0)), real((0, 0)))
    reduce_block(0, 0, 0, block, block, (0,) * 8, real(0), real((0, 0)), False, real((0, 0)),
                 flags, ints, real((0, 0)), np.zeros((0, 0), dtype=np.int64),
                 np.zeros((0, 0), dtype=np.int64), ints, real((0, 0)), ints, real(0), real(0),
                 (0,) * 4, real(0), False)
    return True
