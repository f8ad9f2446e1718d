"""The compiled engine of the batched kernel (the optional ``fast`` extra: numba).

:func:`smartbeam.loop.simulate_batch` steps its batch with numpy by default: each step
is some forty numpy calls on arrays of one value per run, whose fixed cost dominates at
the batch sizes of a study. With numba installed (``pip install "smartbeam[fast]"``)
the same steps of a block -- the same arithmetic in the same order per run, on the same
buffers -- run as one compiled function over steps and runs. Only sums over several
terms (the observers' matrix product, the six output rows of the modal plant) add in
another order than numpy's, so the two engines agree to round-off, not to the bit; the
tests check them equal to 1e-12 (and the numpy engine against the loop's own
:meth:`~smartbeam.loop.SampledLoop.simulate` and the laws of
:mod:`smartbeam.loop.laws`).

The compiled function is cached on disk (numba's ``cache=True``): a process that finds
the cache loads it in a fraction of a second; the first ever call compiles it (a few
seconds).
"""

from __future__ import annotations

import numpy as np

__all__ = ["COMPILED_AVAILABLE", "block_steps"]

try:  # the optional extra
    import numba
except ImportError:  # pragma: no cover - depends on the environment
    numba = None

#: Whether numba is installed, so that ``engine='compiled'`` is available.
COMPILED_AVAILABLE = numba is not None

# up to this many runs the observer product sums run by run even when the runs share
# one observer: its loops over the runs cost more than they save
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
                 td, tdd, tddd, law, divisor, res_safe, has_res, tmp_a):
    """Steps ``k0 .. k0 + nb - 1`` of a block, as the numpy loop of ``_simulate_chunk``.

    ``R`` is the block record (steps, rows, runs), ``Y`` the plant's six output rows
    (steps, 6, runs); the plant's arrays are run-major: the modal state ``z`` (runs,
    modes + 1, 2) (real and imaginary part; the last row is the rigid position and
    velocity), ``lam`` and ``beta`` (runs, modes, 2) and (runs, modes, 2, 2) (of tau and
    v_pa), ``g`` (runs, modes + 1, 6, 2) the output rows on ``z``, ``rigid`` (4, runs)
    the rigid-body input terms (rp_tau, rv_tau, rp_v, rv_v); ``law`` holds the per-run
    scalars (slope, switching gain, inertia, torque limit, voltage limit, tau gain,
    measurement gain, v_ps feedthrough of tau and of v). Returns the steps done.
    """
    (i_thm, i_vpsm, i_s, i_sws, i_swf, i_tau, i_v, i_d, i_kx, i_th2, i_vpsh,
     n_gemm) = rows
    quantise, any_noise, use_dv, use_feed, use_v, rigid_v, shared = flags
    n_b = R.shape[2]
    m = lam.shape[1]
    n_rows = R.shape[1]
    n_mo = mo.shape[0]
    for j in range(nb):
        k = k0 + j
        r = R[j]
        td_k = td[k]
        tdd_k = tdd[k]
        tddd_k = tddd[k]
        for b in range(n_b):
            thm = r[i_thm, b]
            if quantise and has_res[b]:
                thm = np.rint(thm / res_safe[b]) * res_safe[b]
                r[i_thm, b] = thm
            vpsm = r[i_vpsm, b]
            if any_noise:
                vpsm = vpsm + noise[j, b]
                r[i_vpsm, b] = vpsm
            e = thm - td_k
            e_dot = r[1, b] - tdd_k
            slope = law[0, b]
            sig = _clip_unit((e * slope + e_dot) / divisor[0, b])
            r[i_s, b] = sig
            r[i_sws, b] = _clip_unit((thm - r[i_th2, b]) / divisor[1, b])
            r[i_swf, b] = _clip_unit((vpsm - r[i_vpsh, b]) / divisor[2, b])
            tau = _clip((tddd_k - e_dot * slope) * law[2, b] - sig * law[1, b], law[3, b])
            r[i_tau, b] = tau
            v = tau * law[5, b] + r[i_kx, b]
            if use_dv:
                v = v + vpsm * law[6, b]
            r[i_v, b] = _clip(v, law[4, b])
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
        # the modal plant, run by run: Z <- lam Z + beta u per flexible mode, the rigid
        # double integrator, then the six output rows of the new state
        y = Y[j + 1]
        for b in range(n_b):
            u = r[i_tau, b] + r[i_d, b]
            vv = r[i_v, b]
            zb = z[b]
            for q in range(m):
                zre = zb[q, 0]
                zim = zb[q, 1]
                lre = lam[b, q, 0]
                lim = lam[b, q, 1]
                nre = (zre * lre - zim * lim) + beta[b, q, 0, 0] * u
                nim = (zre * lim + zim * lre) + beta[b, q, 0, 1] * u
                if use_v:
                    nre = nre + beta[b, q, 1, 0] * vv
                    nim = nim + beta[b, q, 1, 1] * vv
                zb[q, 0] = nre
                zb[q, 1] = nim
            pos = zb[m, 0]
            vel = zb[m, 1]
            pos = pos + vel * dt
            pos = pos + u * rigid[0, b]
            vel = vel + u * rigid[1, b]
            if rigid_v:
                pos = pos + vv * rigid[2, b]
                vel = vel + vv * rigid[3, b]
            zb[m, 0] = pos
            zb[m, 1] = vel
            # the six rows at once, in registers: independent sums, no chain of
            # dependent additions
            gb = g[b]
            a0 = a1 = a2 = a3 = a4 = a5 = 0.0
            c0 = c1 = c2 = c3 = c4 = c5 = 0.0
            for q in range(m + 1):
                zre = zb[q, 0]
                zim = zb[q, 1]
                gq = gb[q]
                a0 += gq[0, 0] * zre
                c0 += gq[0, 1] * zim
                a1 += gq[1, 0] * zre
                c1 += gq[1, 1] * zim
                a2 += gq[2, 0] * zre
                c2 += gq[2, 1] * zim
                a3 += gq[3, 0] * zre
                c3 += gq[3, 1] * zim
                a4 += gq[4, 0] * zre
                c4 += gq[4, 1] * zim
                a5 += gq[5, 0] * zre
                c5 += gq[5, 1] * zim
            y[0, b] = a0 + c0
            y[1, b] = a1 + c1
            y[2, b] = a2 + c2
            y[3, b] = a3 + c3
            y[4, b] = a4 + c4
            y[5, b] = a5 + c5
            nxt[i_thm, b] = y[0, b]
            vps = y[1, b]
            if use_feed:
                vps = vps + u * law[7, b]
                vps = vps + vv * law[8, b]
            nxt[i_vpsm, b] = vps
    return nb


if numba is not None:
    _clip_unit = numba.njit(cache=True, inline="always")(_clip_unit)
    _clip = numba.njit(cache=True, inline="always")(_clip)
    block_steps = numba.njit(cache=True, fastmath=False)(_block_steps)
else:  # pragma: no cover - depends on the environment
    block_steps = None
