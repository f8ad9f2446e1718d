"""The engines of the single run (loop.simulate): numpy and compiled agree for every loop
kind and option, and each engine's inlined sample is the one definition of its formulas
(laws, observers, fast channel, quantiser, divergence test) on random inputs."""

import dataclasses
import math
import warnings

import numpy as np
import pytest
from conftest import RATE

from smartbeam import SimulationDivergedError
from smartbeam.design import ppf_compensator
from smartbeam.gains import SlidingModeDesign, super_twisting_injection
from smartbeam.loop import (
    CompensatorLoop,
    Disturbances,
    FastChannel,
    simulation,
    super_twisting_observer,
)
from smartbeam.loop.batch_engines import (
    CompiledReducer,
    CompiledSteps,
    NumpyReducer,
    NumpySteps,
    RecordRows,
    prepare_chunk,
)
from smartbeam.loop.batch_metrics import MetricAccumulator
from smartbeam.loop.batch_plant import modal_data
from smartbeam.loop.engine import COMPILED_AVAILABLE, resolve_engine
from smartbeam.loop.layout import within_limits
from smartbeam.report.paper import paper_loop
from smartbeam.trajectory import QuinticTrajectory

T_END = 2.5
DIST = Disturbances(sensor_noise=0.02, encoder_resolution=2 * np.pi / 4096, torque=0.03,
                    torque_start=1.0, torque_noise=0.01, seed=3)
needs_numba = pytest.mark.skipif(not COMPILED_AVAILABLE, reason="the compiled engine needs numba")
BOTH = ["numpy", pytest.param("compiled", marks=needs_numba)]


@pytest.fixture(scope="module")
def loop(small_paper_loop):
    return small_paper_loop


@pytest.fixture(scope="module")
def variants(loop):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sto = loop.replace(slow_observer=super_twisting_observer(loop.model,
                                                                 sliding_mode=loop.slow_law))
    ppf = CompensatorLoop(loop.plant, loop.model, loop.controller.slow, loop.slow_observer,
                          ppf_compensator(41.9, 0.3, 20.0), sample_rate=RATE)
    return {
        "composite": loop,
        "motor_only": paper_loop(plant_modes=4, sample_rate=RATE, pzt=False),
        "delay_current": loop.replace(delay_samples=1, observer_form="current"),
        "estimated_torque": loop.replace(quasi_steady_torque="estimated"),
        "super_twisting": sto,
        "super_twisting_current": sto.replace(observer_form="current"),
        "ppf_delay": ppf.replace(delay_samples=1, observer_form="current"),
    }


@needs_numba
@pytest.mark.parametrize("kind", ["composite", "motor_only", "delay_current",
                                  "estimated_torque", "super_twisting",
                                  "super_twisting_current", "ppf_delay"])
def test_engines_give_the_same_response(variants, kind):
    """Every signal and plant state of the two engines equal to round-off (they differ only in
    the order of the step product's sums), with noise, quantisation and a disturbance."""
    lp = variants[kind]
    traj = QuinticTrajectory.paper()
    a = lp.simulate(traj, T_END, disturbances=DIST, engine="numpy")
    b = lp.simulate(traj, T_END, disturbances=DIST, engine="compiled")
    assert (a.engine, b.engine) == ("numpy", "compiled")
    assert a.output_labels == b.output_labels and a.state_labels == b.state_labels
    np.testing.assert_array_equal(a.time, b.time)
    for name, x, y in [*zip(a.output_labels, a.outputs, b.outputs, strict=True),
                       *zip(a.state_labels, a.states, b.states, strict=True),
                       *zip(a.input_labels, a.inputs, b.inputs, strict=True)]:
        if np.all(np.isnan(x)):  # an estimate the loop has not got
            assert np.all(np.isnan(y)), name
            continue
        # angles (and what is taken from them): the round-off of ~1 rad values
        floor = 1.0 if name.startswith(("theta", "sigma", "q0", "x0")) else 1e-12
        scale = max(np.max(np.abs(x)), floor)
        assert np.max(np.abs(x - y)) <= 1e-10 * scale, (kind, name)
    # the encoder reading is quantised: equal readings (round-off cannot cross a step here)
    np.testing.assert_array_equal(a.outputs[a.output_labels.index("theta_m")],
                                  b.outputs[b.output_labels.index("theta_m")])


@needs_numba
def test_engines_decimated_and_diverging(loop):
    traj = QuinticTrajectory.paper()
    a, b = (loop.simulate(traj, T_END, disturbances=DIST, output_rate=100.0, engine=e)
            for e in ("numpy", "compiled"))
    assert a.time.size == b.time.size == round(T_END * 100) + 1
    scale = np.maximum(np.nanmax(np.abs(a.outputs), axis=1, keepdims=True), 1.0)
    np.testing.assert_allclose(b.outputs / scale, a.outputs / scale, rtol=0, atol=1e-10)
    start = np.zeros(loop.step_layout.n_plant)
    start[0] = 2.5
    errors = []
    for engine in ("numpy", "compiled"):
        with pytest.raises(SimulationDivergedError) as info:
            loop.simulate(traj, T_END, initial_state=start, divergence_angle=2.0, engine=engine)
        errors.append(info.value)
    assert errors[0].time == errors[1].time == pytest.approx(loop.dt)
    np.testing.assert_allclose(errors[1].state, errors[0].state, rtol=1e-12)


def test_engine_argument(loop):
    traj = QuinticTrajectory.paper()
    with pytest.raises(ValueError, match="engine must be one of"):
        loop.simulate(traj, 0.01, engine="fortran")
    assert loop.simulate(traj, 0.01).engine == resolve_engine("auto")
    assert loop.simulate(traj, 0.01, engine="numpy").engine == "numpy"


# ------------------------------------------------------------- the inlined sample
def _random_cases(rng, n):
    """Random signals, references and settings of one sample; a fifth of the errors at
    exactly zero and some settings at their extremes (no quantisation, no fast observer,
    a saturating gain)."""
    def pick(size, scale):
        x = rng.normal(0.0, scale, size)
        x[rng.random(size) < 0.2] = 0.0
        return x

    y = np.column_stack([pick(n, 1.0), pick(n, 0.3), pick(n, 1.0), pick(n, 3.0),
                         pick(n, 30.0), pick(n, 0.3), pick(n, 0.01)])
    y[:, 2] = np.where(rng.random(n) < 0.2, y[:, 0], y[:, 2])  # e_s = 0
    y[:, 5] = np.where(rng.random(n) < 0.2, y[:, 1], y[:, 5])  # e_f = 0 (no noise)
    ref = np.column_stack([pick(n, 1.0), pick(n, 3.0), pick(n, 30.0)])
    noise, dist = pick(n, 0.05), pick(n, 0.1)
    par = np.column_stack([
        np.where(rng.random(n) < 0.3, 0.0, 2 * np.pi / 2 ** rng.integers(8, 16, n)),
        rng.uniform(1, 10, n), rng.uniform(0.1, 5, n), rng.uniform(0.01, 1, n),
        rng.uniform(0.1, 2, n), rng.uniform(0.5, 20, n), rng.uniform(10, 200, n),
        pick(n, 5.0), pick(n, 3.0), rng.uniform(1e-3, 0.1, n),
        np.where(rng.random(n) < 0.3, math.inf, rng.uniform(1e-3, 0.1, n)),
        *(pick(n, 1.0) for _ in range(7))])
    return y, ref, noise, dist, par


def _expected(y, ref, noise, dist, p, sto, current):
    """The sample from the one definitions: Disturbances.quantise, the observers'
    switching values, FastChannel, SlidingModeDesign, the current estimate's coefficients."""
    th, vps, th_hat, om_hat, uf, vps_hat, _ = y
    res, lam, k_sw, alpha, m_hat, tau_max, v_max, kpg, dv, delta_s, delta_f = p[:11]
    cs, cf = p[11:14], p[14:18]
    theta_m = float(Disturbances(encoder_resolution=res).quantise(th))
    vps_m = vps + noise
    e_s = theta_m - th_hat
    if sto:
        sw_s, sw_s2 = (float(x) for x in super_twisting_injection(e_s))
    else:
        sw_s, sw_s2 = float(np.clip(e_s / delta_s, -1, 1)), 0.0  # SlidingModeObserver's
    fc = FastChannel(A=np.zeros((1, 1)), B=np.zeros((1, 4)), C=np.zeros(1), tau_gain=kpg,
                     measurement_gain=dv, voltage_limit=v_max, boundary=delta_f)
    e_f = vps_m - vps_hat
    sw_f = float(fc.switching_value(e_f))
    om_used = om_hat + (cs @ [e_s, sw_s, sw_s2] if current else 0.0)
    uf_used = uf + (cf @ [e_f, sw_f, e_s, sw_s] if current else 0.0)
    law = SlidingModeDesign(slope=lam, switching_gain=k_sw, boundary_layer=alpha,
                            inertia=m_hat, torque_limit=tau_max)
    e, e_dot = theta_m - ref[0], om_used - ref[1]
    tau = float(law.torque(e, e_dot, ref[2]))
    v = float(fc.voltage(uf_used, tau, vps_m))
    return np.array([tau, dist, v, theta_m, vps_m, sw_s, sw_f, sw_s2]), law.sigma(e, e_dot)


@pytest.mark.parametrize("engine", BOTH)
@pytest.mark.parametrize(("sto", "current"), [(False, False), (False, True), (True, False),
                                              (True, True)])
def test_inlined_sample_is_the_one_definition(engine, sto, current):
    """Each engine's sample (its inlined scalar code) on random inputs: one sample of a block
    (``last = 0``: no step after it), checked against the definitions."""
    rng = np.random.default_rng(7 + 2 * sto + current)
    cases = _random_cases(rng, 300)
    n_x = 3
    step = np.zeros((n_x + 7, n_x + 8))
    for y, ref, noise, dist, p in zip(*cases, strict=True):
        if sto:
            p = p.copy()
            p[9] = math.inf  # the super-twisting observer has no boundary layer
        # column-major, as simulate passes it (one compiled version)
        buf, sig = np.zeros((2, n_x + 8), order="F"), np.zeros(1)
        args = (ref[:1], ref[1:2], ref[2:], np.array([noise]), np.array([dist]))
        if engine == "numpy":
            bad, _ = simulation.numpy_block(step, n_x, buf, sig, list(y),
                                            *(a.tolist() for a in args), tuple(p), sto,
                                            current, 0, 100.0, 1.0)
        else:
            bad = simulation.compiled_block(step, n_x, buf, sig, y.copy(), *args, p, sto,
                                            current, 0, 100.0, 1.0)
        want, sigma = _expected(y, ref, noise, dist, p, sto, current)
        assert bad == -1
        np.testing.assert_allclose(buf[0, n_x:], want, rtol=1e-13, atol=1e-13)
        assert sig[0] == pytest.approx(sigma, rel=1e-13, abs=1e-13)


@pytest.mark.parametrize("engine", BOTH)
def test_inlined_divergence_test_is_within_limits(engine):
    """The engines' divergence test against within_limits on random signals (NaN, infinities
    and values at the limits among them): a step whose identity product carries the random
    signals into the next row's test."""
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.normal(0, 2, 40), [np.nan, np.inf, -np.inf, 2.0, -2.0, 0.0]])
    n_x = 7
    step = np.zeros((n_x + 7, n_x + 8))
    step[n_x:, :n_x] = np.eye(7)  # the signals of row 1 are row 0's states
    for th in values:
        for tip in values[::5]:
            buf, sig = np.zeros((2, n_x + 8), order="F"), np.zeros(2)
            buf[0, 0], buf[0, 6] = th, tip
            args = (np.zeros(2),) * 5
            par = np.ones(len(simulation.PARAMETERS))
            if engine == "numpy":
                with np.errstate(invalid="ignore"):  # inf times the zeros of the product
                    bad, _ = simulation.numpy_block(step, n_x, buf, sig, [0.0] * 7,
                                                    *(a.tolist() for a in args), tuple(par),
                                                    False, False, 1, 2.0, 0.5)
            else:
                bad = simulation.compiled_block(step, n_x, buf, sig, np.zeros(7), *args, par,
                                                False, False, 1, 2.0, 0.5)
            assert (bad == -1) == bool(within_limits(th, tip, 2.0, 0.5)), (th, tip)


# ------------------------------------------------------- the batched kernel's sample
@pytest.fixture(scope="module")
def batch_loops(loop):
    law = loop.slow_law
    return [loop, paper_loop(plant_modes=4, sample_rate=RATE, pzt=False),
            loop.with_slow_law(dataclasses.replace(law, slope=2.0 * law.slope,
                                                   switching_gain=0.5 * law.switching_gain,
                                                   boundary_layer=0.3 * law.boundary_layer)),
            loop.with_slow_law(dataclasses.replace(law, torque_limit=0.05))]


@pytest.mark.parametrize("engine", BOTH)
def test_batch_sample_is_the_one_definition(batch_loops, engine):
    """Each batch engine's sample (its inlined scalar code, over the runs) on random signals
    against the definitions: the final sample of a run (no step after it) of a chunk whose
    record row holds random values, per-run laws and encoder resolutions."""
    traj = QuinticTrajectory.paper()
    rng = np.random.default_rng(11)
    loops = batch_loops * 3
    modal = [modal_data(lp) for lp in loops]
    for _ in range(15):
        res = np.where(rng.random(len(loops)) < 0.3, 0.0,
                       2 * np.pi / 2 ** rng.integers(6, 14, len(loops)))
        dists = [Disturbances(encoder_resolution=r) for r in res]
        c = prepare_chunk(loops, modal, traj, 2 * loops[0].dt, dists, None, 100.0, 4,
                          "modal", any_noise=True)
        rows, r0 = c.rows, c.rblk[0]
        n_b = len(loops)
        for row, scale in ((rows.thm, 1.0), (rows.vpsm, 0.3), (rows.th_hat2, 1.0), (rows.om, 3.0),
                           (rows.kx, 30.0), (rows.vps_hat, 0.3)):
            r0[row] = rng.normal(0.0, scale, n_b) * (rng.random(n_b) > 0.15)
        r0[rows.th_hat2] = np.where(rng.random(n_b) < 0.2, r0[rows.thm], r0[rows.th_hat2])
        r0[0] = r0[rows.th_hat2]
        c.noise_blk[0] = rng.normal(0.0, 0.05, n_b)
        for x, scale in zip(c.reference, (1.0, 3.0, 30.0), strict=True):
            x[-1] = rng.normal(0.0, scale)
        raw = r0.copy()
        steps = CompiledSteps(c) if engine == "compiled" else NumpySteps(c)
        steps.steps(c.n_steps, 1)
        td, tdd, tddd = (x[-1] for x in c.reference)
        for b, lp in enumerate(loops):
            theta_m = float(dists[b].quantise(raw[rows.thm, b]))
            vps_m = raw[rows.vpsm, b] + c.noise_blk[0, b]
            law = dataclasses.replace(lp.slow_law, torque_limit=lp.torque_limit)
            e, e_dot = theta_m - td, raw[rows.om, b] - tdd  # the rate the law reads
            tau = float(law.torque(e, e_dot, tddd))
            want = {rows.thm: theta_m, rows.vpsm: vps_m,
                    rows.s: float(np.clip(law.sigma(e, e_dot) / law.boundary_layer, -1, 1)),
                    rows.sws: float(lp.slow_observer.switching_value(
                        theta_m - raw[rows.th_hat2, b])),
                    rows.swf: float(lp.fast_channel.switching_value(
                        vps_m - raw[rows.vps_hat, b])),
                    rows.tau: tau,
                    rows.v: float(lp.fast_channel.voltage(raw[rows.kx, b], tau, vps_m))}
            for row, value in want.items():
                assert r0[row, b] == pytest.approx(value, rel=1e-13, abs=1e-13), \
                    (engine, b, RecordRows.ROWS[row - rows.n_o])


@pytest.mark.parametrize("engine", BOTH)
def test_batch_divergence_test_is_within_limits(batch_loops, engine):
    """Each reducer's divergence test on a block of random signals (NaN, infinities, values
    at the limits among them) against within_limits and finite commands: the runs flagged
    and the first failing sample of each."""
    traj = QuinticTrajectory.paper()
    rng = np.random.default_rng(5)
    loops = batch_loops * 5
    n_b = len(loops)
    c = prepare_chunk(loops, [modal_data(lp) for lp in loops], traj, 0.02, [Disturbances()] * n_b,
                      None, 1.5, 30, "modal", any_noise=False)
    metrics = MetricAccumulator(c.t, traj, n_b, has_fast_observer=c.has_fast,
                                settle_threshold=1e-3, fine_threshold=5e-5, late_window=0.5)
    reducer = (CompiledReducer if engine == "compiled" else NumpyReducer)(c, metrics)
    nb = 30
    specials = np.array([np.nan, np.inf, -np.inf, 1.5, -1.5, 0.2, -0.2])
    rsl = rng.normal(0.0, 0.01, (nb, c.rows.n_rows, n_b))
    rsl[:, list(c.held)] = 0.0  # no feedthrough correction of the tip
    ysl = np.zeros((nb, 6, n_b))
    ysl[:, 0] = rng.normal(0.0, 0.4, (nb, n_b))
    ysl[:, 2] = rng.normal(0.0, 0.05, (nb, n_b))
    for arr, row in ((ysl, 0), (ysl, 2), (rsl, c.rows.tau), (rsl, c.rows.v)):
        hit = rng.random((nb, n_b)) < 0.02
        arr[:, row][hit] = rng.choice(specials, hit.sum())
    th, tip, tau, v = ysl[:, 0].copy(), ysl[:, 2].copy(), rsl[:, c.rows.tau].copy(), \
        rsl[:, c.rows.v].copy()
    diverged, diverged_at = np.zeros(n_b, dtype=bool), np.full(n_b, np.nan)
    with np.errstate(all="ignore"):
        reducer.reduce(0, nb, rsl, ysl, diverged, diverged_at)
    ok = within_limits(th, tip, 1.5, c.tip_limit) & np.isfinite(tau) & np.isfinite(v)
    ok[0] = True  # the initial state is not checked
    expected = ~ok.all(axis=0)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(diverged, expected)
    np.testing.assert_array_equal(diverged_at[expected], c.t[np.argmax(~ok, axis=0)][expected])


@pytest.mark.parametrize("engine", BOTH)
def test_batch_sigma_out_of_layer_is_the_one_definition(batch_loops, engine):
    """Each reducer's boundary-layer metric on blocks of random saturated sigma / alpha
    (exactly +-1 outside, NaN among them, runs outside at the last sample, runs never
    outside) against sigma_out_of_layer_time of the same signal, over blocks that
    straddle t_f."""
    from smartbeam.loop.metrics import sigma_out_of_layer_time

    traj = QuinticTrajectory.from_degrees(0.0, 1.0, 0.02)
    rng = np.random.default_rng(8)
    loops = batch_loops * 3
    n_b = len(loops)
    c = prepare_chunk(loops, [modal_data(lp) for lp in loops], traj, 0.05, [Disturbances()] * n_b,
                      None, 1.5, 25, "modal", any_noise=False)
    metrics = MetricAccumulator(c.t, traj, n_b, has_fast_observer=c.has_fast,
                                settle_threshold=1e-3, fine_threshold=5e-5, late_window=0.5)
    reducer = (CompiledReducer if engine == "compiled" else NumpyReducer)(c, metrics)
    n = c.t.size
    ratio = rng.uniform(-1.5, 1.5, (n, n_b))        # sigma / alpha
    ratio[:, 0] = 0.5                                # never outside
    ratio[:, 1] = np.where(c.t < traj.t_f, 2.0, 0.1)  # outside only before t_f
    ratio[-1, 2] = -1.0                              # on the layer's edge at the end
    ratio[-1, 3:] = 0.0
    ratio[rng.random((n, n_b)) < 0.03] = np.nan
    sigma = 0.7 * ratio                              # alpha = 0.7
    want = [sigma_out_of_layer_time(c.t, sigma[:, b], traj.t_f, 0.7) for b in range(n_b)]
    diverged, diverged_at = np.zeros(n_b, dtype=bool), np.full(n_b, np.nan)
    for k0 in range(0, n, c.block):
        nb = min(c.block, n - k0)
        rsl = np.zeros((nb, c.rows.n_rows, n_b))
        with np.errstate(invalid="ignore"):
            rsl[:, c.rows.s] = np.clip(ratio[k0:k0 + nb], -1.0, 1.0)
        ysl = np.zeros((nb, 6, n_b))
        reducer.reduce(k0, nb, rsl, ysl, diverged, diverged_at)
    got = metrics.result(diverged)["sigma_out_of_layer_s"]
    assert not diverged.any()
    assert want[0] == want[1] == 0.0 and want[2] == math.inf
    assert np.isfinite(want[3:]).all() and min(want[3:]) > 0
    assert got.tolist() == want
