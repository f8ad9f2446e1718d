"""Timing options of the sampled loop: computation delay and predictor/current observers,
against a closed loop built by hand, the step loop against its linearisation, the export,
and the refusals of the paths that do not support them. Also the ramp disturbance."""

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from smartbeam import Disturbances, simulate_batch
from smartbeam.loop.assembly import delayed_zoh
from smartbeam.loop.export import export_controller, read_controller, reference_step
from smartbeam.trajectory import QuinticTrajectory

DIST = Disturbances(sensor_noise=0.02, encoder_resolution=2 * np.pi / 4096, torque=0.03,
                    torque_start=1.0, seed=3)


@pytest.fixture(scope="module")
def loop(small_paper_loop):
    return small_paper_loop


@pytest.fixture(scope="module")
def motor_only(small_motor_only_loop):
    # without the hub-load compensation: the hand-built slow loop has none
    return small_motor_only_loop.replace(load_compensation=False)


def _zoh(a, b, dt):
    """Zero-order hold by the matrix exponential of the augmented matrix (no smartbeam)."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = scipy.linalg.expm(big * dt)
    return e[:n, :n], e[:n, n:]


def _delayed_zoh_by_substeps(a, b, dt, delay, n_sub=50):
    """``(Phi, Gamma_0, Gamma_1)`` of ``x' = A x + B u`` when the previous input acts over
    ``(0, delay)`` and the new one over ``(delay, dt)``: a plain fine-step simulation (the
    sample cut into ``n_sub`` steps, scipy's zero-order hold of each; ``delay`` a multiple
    of ``dt / n_sub``)."""
    m = round(delay / dt * n_sub)
    assert abs(m * dt / n_sub - delay) < 1e-15
    n, k = b.shape
    phi_h, gam_h, *_ = scipy.signal.cont2discrete((a, b, np.eye(n), np.zeros((n, k))),
                                                  dt / n_sub, method="zoh")
    phi, g0, g1 = np.eye(n), np.zeros((n, k)), np.zeros((n, k))
    for j in range(n_sub):  # x <- phi_h x + gam_h u_j, u_j the previous input for j < m
        phi, g0, g1 = phi_h @ phi, phi_h @ g0, phi_h @ g1
        if j < m:
            g1 = g1 + gam_h
        else:
            g0 = g0 + gam_h
    return phi, g0, g1


@pytest.mark.parametrize("fraction", [0.0, 0.26, 0.5, 1.0])
def test_delayed_zoh_is_a_fine_step_simulation(motor_only, fraction):
    """The plant's exact discretisation with a fractional input delay against 50 scipy
    zero-order-hold sub-steps with the input switching at t_k + delay."""
    sys = motor_only.plant_system()
    a, b, dt = np.asarray(sys.A), np.asarray(sys.B), motor_only.dt
    got = delayed_zoh(a, b, dt, fraction * dt)
    for g, r in zip(got, _delayed_zoh_by_substeps(a, b, dt, fraction * dt), strict=True):
        np.testing.assert_allclose(g, r, rtol=0, atol=1e-9 * np.max(np.abs(r)))
    if fraction == 0.0:
        assert not np.any(got[2])
    with pytest.raises(ValueError, match="delay must be in"):
        delayed_zoh(a, b, dt, 1.5 * dt)


def test_a_fractional_delay_run_is_the_continuous_plant_under_delayed_commands(loop):
    """loop.simulate with delay_samples=0.4: its plant states at every sample equal a
    fine-step simulation of the continuous plant (scipy ZOH over tenths of a sample) under
    the commands it recorded, each acting from t_k + 0.4 dt (the previous one before),
    plus the disturbance; and the run differs from the undelayed one."""
    f = 0.4
    lp = loop.replace(delay_samples=f)
    traj = QuinticTrajectory.paper()
    resp = lp.simulate(traj, 0.3, disturbances=DIST)
    sys = lp.plant_system()
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    n = a.shape[0]
    phi_h, gam_h, *_ = scipy.signal.cont2discrete((a, b, np.eye(n), np.zeros((n, 2))),
                                                  lp.dt / 10, method="zoh")
    tau, v, d = (np.asarray(resp.outputs[k]) for k in ("tau", "v_pa", "disturbance"))
    x = np.asarray(resp.states)[:, 0].copy()
    u_prev = np.zeros(2)
    worst = 0.0
    for k in range(len(resp.time) - 1):
        u_new = np.array([tau[k], v[k]])
        for j in range(10):
            u = u_prev if j < 4 else u_new
            x = phi_h @ x + gam_h @ (u + np.array([d[k], 0.0]))
        u_prev = u_new
        worst = max(worst, np.max(np.abs(x - resp.states[:, k + 1])))
    assert worst <= 1e-9 * np.max(np.abs(resp.states)), worst
    plain = loop.simulate(traj, 0.3, disturbances=DIST)
    assert np.max(np.abs(plain.outputs["tip"] - resp.outputs["tip"])) > 1e-6


@pytest.mark.parametrize("fraction", [0.4, 1])
def test_batch_engines_run_the_computation_delay(loop, fraction):
    """simulate_batch (modal plant on both engines, dense plant on numpy) equals
    loop.simulate with the same delay, on two plants."""
    from smartbeam import FlexibleArm

    lp = loop.replace(delay_samples=fraction)
    heavy = lp.replace(plant=FlexibleArm(lp.plant.params.replace(tip_mass=0.08),
                                         lp.plant.n_modes))
    traj = QuinticTrajectory.paper()
    refs = [x.simulate(traj, 0.4, disturbances=DIST) for x in (lp, heavy)]
    for method, engine in (("modal", "numpy"), ("modal", "compiled"), ("dense", "numpy")):
        res = simulate_batch([lp, heavy], traj, 0.4, disturbances=[DIST, DIST], decimate=1,
                             traces=["theta", "tip", "v_pa"], method=method, engine=engine)
        for i, ref in enumerate(refs):
            for name in ("theta", "tip", "v_pa"):
                r = np.asarray(ref.outputs[name])
                assert np.max(np.abs(res.traces[name][i] - r)) <= 1e-8 * np.max(np.abs(r)), \
                    (method, engine, name)


def _hand_built_slow_loop(lp, delay):
    """The motor-only loop linearised inside its boundary layers, written out: plant ZOH,
    the slow observer (the rigid model e^{A dt} with the torque and the output error and
    its sat held: ``x+ = e^{A dt} x + G [tau, e, sat]``), the sliding-mode law's linear
    form, and a pending-torque state if ``delay`` (a fraction of a sample: the plant's
    delayed zero-order hold, the observer's model input the fraction ``delay`` of the
    pending torque and the rest of the new one)."""
    dt = lp.dt
    sys = lp.plant.linear_system()
    a_p, b_p = np.asarray(sys.A), np.asarray(sys.B)[:, [sys.find_input("tau")]]
    c_th = np.asarray(sys.C)[sys.find_output("theta")]
    assert np.all(np.asarray(sys.D)[sys.find_output("theta")] == 0)  # the encoder: no D
    phi_p, gam_p = _zoh(a_p, b_p, dt)
    phi_r, gam_0 = _zoh(a_p, b_p, (1 - delay) * dt)
    gam_1 = phi_r @ _zoh(a_p, b_p, delay * dt)[1]
    so = lp.slow_observer
    assert so.hold == "innovation"
    a_o = np.array([[0.0, 1.0], [0.0, 0.0]])
    phi_o, gam_o = _zoh(a_o, np.column_stack([[0.0, 1.0 / lp.model.slow_inertia], so.gain,
                                              so.switching]), dt)
    g_u, g_y, g_s = gam_o[:, 0], gam_o[:, 1], gam_o[:, 2] / so.boundary
    phi_o = phi_o - np.outer(g_y, [1.0, 0.0])  # the held error e = theta_m - theta_hat
    law = lp.slow_law
    k_a = law.switching_gain / law.boundary_layer
    c_e, c_edot = -k_a * law.slope, -(law.inertia * law.slope + k_a)  # the law, written out
    n_p = phi_p.shape[0]
    n = n_p + 2 + (1 if delay else 0)
    a = np.zeros((n, n))
    obs = slice(n_p, n_p + 2)
    a[:n_p, :n_p] = phi_p
    a[obs, :n_p] = np.outer(g_y + g_s, c_th)
    a[obs, obs] = phi_o - np.outer(g_s, [1.0, 0.0])
    tau_row = np.zeros(n)
    tau_row[:n_p] = c_e * c_th
    tau_row[n_p + 1] = c_edot
    if delay:  # the torque computed at t_k acts from t_k + delay dt
        a[:n_p, -1] = gam_1[:, 0]
        a[:n_p] += np.outer(gam_0[:, 0], tau_row)
        a[obs, -1] = delay * g_u
        a[obs] += np.outer((1 - delay) * g_u, tau_row)
        a[-1] = tau_row
    else:
        a[:n_p] += np.outer(gam_p[:, 0], tau_row)
        a[obs] += np.outer(g_u, tau_row)
    return a


@pytest.mark.parametrize("delay", [0, 1, 0.3])
def test_linearised_poles_match_a_loop_built_by_hand(motor_only, delay):
    """Every eigenvalue of the hand-built loop is an eigenvalue of linearized_system (the
    rest are the fast observer's, which the motor-only loop does not feed back, and the
    held inputs'); the hand-built loop of the other delay does not match."""
    lin = motor_only.replace(delay_samples=delay).linearized_system()
    z_lin = np.linalg.eigvals(np.asarray(lin.A))
    for d, should_match in ((delay, True), (1 - delay, False)):
        z_hand = np.linalg.eigvals(_hand_built_slow_loop(motor_only, d))
        gaps = np.array([np.min(np.abs(z_lin - z)) for z in z_hand])
        assert bool(np.all(gaps < 1e-9)) is should_match, (d, gaps.max())


@pytest.mark.parametrize(("delay", "form"), [(1, "predictor"), (0, "current"), (1, "current")])
def test_step_loop_equals_its_linearisation(loop, delay, form):
    """A 0.01-degree maneuver saturates nothing: the step loop and python-control's
    forced_response of the linearised loop (delay states and current estimate included)
    agree."""
    lp = loop.replace(delay_samples=delay, observer_form=form)
    traj = QuinticTrajectory.from_degrees(0.0, 0.01, 0.5)
    sim = lp.simulate(traj, 0.8)
    lin = lp.linearized_system()
    t = sim.time
    u = np.vstack([*traj.sample(t), np.zeros((2, t.size))])
    ref = control.forced_response(lin, t, u, X0=np.zeros(lin.nstates))
    for name in ("theta", "tip", "tau", "v_pa"):
        r = ref.outputs[name]
        assert np.max(np.abs(sim.outputs[name] - r)) <= 1e-9 * np.max(np.abs(r)), name
    assert np.max(np.abs(sim.outputs["sigma"])) < lp.slow_law.boundary_layer


def test_delay_applies_the_previous_command(loop):
    """With delay_samples=1 the plant input recorded at t_k is the command of t_{k-1}."""
    resp = loop.replace(delay_samples=1).simulate(QuinticTrajectory.paper(), 0.5,
                                                      disturbances=DIST)
    tau_plant = resp.inputs[0] - resp.outputs["disturbance"]
    np.testing.assert_allclose(tau_plant[1:], resp.outputs["tau"][:-1], rtol=0, atol=1e-15)
    assert tau_plant[0] == 0.0
    np.testing.assert_allclose(resp.inputs[1][1:], resp.outputs["v_pa"][:-1], rtol=0,
                               atol=1e-15)


def test_current_estimate_reads_the_current_measurement(loop):
    """Predictor: v_pa at t_k holds sensor samples up to t_{k-1} (no feedthrough from the
    sensor noise n_v); current: it reads v_ps at t_k."""
    for form, direct in (("predictor", False), ("current", True)):
        lin = loop.replace(observer_form=form).linearized_system()
        d = float(np.asarray(lin.D)[lin.find_output("v_pa"), lin.find_input("n_v")])
        assert (abs(d) > 1e-6) is direct, (form, d)


def test_timing_margins_of_the_four_combinations(loop):
    """All four stable; the measured effect of one sample of delay is a slower slowest
    pole (the fourth plant mode's, near 117 Hz on the 10-mode paper plant)."""
    from smartbeam.studies import observer_timing_margins

    margins = observer_timing_margins(loop)
    assert set(margins) == {(0, "predictor"), (0, "current"), (1, "predictor"),
                            (1, "current")}
    assert all(m["slowest_decay"] > 0 for m in margins.values())
    for form in ("predictor", "current"):
        assert margins[(1, form)]["slowest_decay"] < margins[(0, form)]["slowest_decay"]


@pytest.mark.parametrize(("delay", "form"), [(1, "predictor"), (0, "current"), (1, "current")])
def test_export_records_the_timing_and_reproduces_the_loop(loop, tmp_path, delay, form):
    lp = loop.replace(delay_samples=delay, observer_form=form)
    traj = QuinticTrajectory.paper()
    resp = lp.simulate(traj, 1.0, disturbances=DIST)
    from smartbeam.loop.export import FORMAT, write_controller

    data = read_controller(write_controller(lp, tmp_path / "c.json"))
    assert data["format"] == FORMAT
    assert data["timing"] == {"delay_samples": delay, "observer_form": form}
    state, tau, v = None, [], []
    td, tdd, tddd = traj.sample(resp.time)
    for k, (th, vp) in enumerate(zip(resp.outputs["theta_m"], resp.outputs["v_ps_m"],
                                     strict=True)):
        a, b, state = reference_step(data, state, th, vp, td[k], tdd[k], tddd[k])
        tau.append(a)
        v.append(b)
    # the reference step outputs what acts on the plant: the simulated plant inputs
    applied_tau = resp.inputs[0] - resp.outputs["disturbance"]
    for ours, sim in ((tau, applied_tau), (v, resp.inputs[1])):
        assert np.max(np.abs(np.array(ours) - sim)) <= 1e-9 * np.max(np.abs(sim))


def test_loader_checks_the_timing_and_reads_version_3(loop, tmp_path):
    import json

    from smartbeam import FileFormatError
    from smartbeam._json import encode

    data = export_controller(loop)
    bad = json.loads(json.dumps(data))
    bad["timing"]["delay_samples"] = 2
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(FileFormatError, match="delay_samples"):
        read_controller(tmp_path / "bad.json")
    old = json.loads(json.dumps(data))
    old["format"]["version"] = 3
    del old["timing"], old["slow_observer"]["current_gain"], old["fast_channel"]["current_gain"]
    (tmp_path / "v3.json").write_text(json.dumps(encode(old)))
    v3 = read_controller(tmp_path / "v3.json")
    assert v3["timing"] == {"delay_samples": 0, "observer_form": "predictor"}
    now = export_controller(loop)
    args = (0.01, 0.0, 0.0, 0.0, 1.0)
    assert reference_step(v3, None, *args)[:2] == reference_step(now, None, *args)[:2]


def test_bad_timing_options_are_refused(loop):
    with pytest.raises(ValueError, match=r"delay_samples must be >= 0 and <= 1"):
        loop.replace(delay_samples=2)
    with pytest.raises(ValueError, match="delay_samples"):
        loop.replace(delay_samples=True)
    with pytest.raises(ValueError, match="observer_form must be one of"):
        loop.replace(observer_form="filter")
    # the loop's 2 kHz: a whole sample is 0.5 ms
    with pytest.raises(ValueError, match=r"export_controller supports delay_samples 0 or 1 "
                       r"\[samples\] \(a computation_delay of 0 or 0.0005 s at 2000 Hz\)"):
        export_controller(loop.replace(delay_samples=0.5))


def test_a_version_5_file_names_the_delay_computation_delay(loop, tmp_path):
    """Before version 6 the timing's whole samples of delay were named computation_delay:
    such a file reads as delay_samples and runs the same sample as the file written now."""
    import json

    from smartbeam import FileFormatError
    from smartbeam._json import encode

    now = export_controller(loop.replace(delay_samples=1))
    old = json.loads(json.dumps(encode(now)))
    old["format"]["version"] = 5
    old["timing"] = {"computation_delay": 1, "observer_form": "predictor"}
    (tmp_path / "v5.json").write_text(json.dumps(old))
    v5 = read_controller(tmp_path / "v5.json")
    assert v5["timing"] == {"delay_samples": 1, "observer_form": "predictor"}
    state_5 = state_now = None
    for theta in (0.0, 0.01, 0.02):  # with one sample of delay, the second outputs the first
        tau_5, v_5, state_5 = reference_step(v5, state_5, theta, 0.0, 0.0, 0.0, 1.0)
        tau_now, v_now, state_now = reference_step(now, state_now, theta, 0.0, 0.0, 0.0, 1.0)
        assert (tau_5, v_5) == (tau_now, v_now)
    old["timing"] = {"computation_delay": 1, "observer_form": "predictor"}
    old["format"]["version"] = 6
    (tmp_path / "v6.json").write_text(json.dumps(old))
    with pytest.raises(FileFormatError, match="delay_samples 0 or 1"):
        read_controller(tmp_path / "v6.json")


def test_batch_and_interconnect_refuse_the_options_by_name(loop):
    traj = QuinticTrajectory.paper()
    for change, word in (({"delay_samples": 1}, "delay_samples=1"),
                         ({"observer_form": "current"}, "observer_form='current'")):
        lp = loop.replace(**change)
        if "observer_form" in change:  # the batch runs every computation delay
            with pytest.raises(ValueError, match=word):
                simulate_batch([loop, lp], traj, 0.1)
        with pytest.raises(ValueError, match=word):
            lp.interconnect()


def _static_tip(plant, v):
    """Tip deflection of the plant at rest under a constant PZT voltage, from the linear
    system's steady state (hub acceleration and every rate zero; the hub torque that
    holds it is solved for, and must vanish: the PZT moment is internal to the beam)."""
    sys = plant.linear_system()
    a, b = np.asarray(sys.A), np.asarray(sys.B)
    n_q = plant.n_modes
    pos = np.arange(1, 1 + n_q)  # q (theta is free: it does not enter the dynamics)
    acc = np.arange(1 + n_q, 2 + 2 * n_q)  # the rows of theta'' and q''
    i_tau, i_v = sys.find_input("tau"), sys.find_input("v_pa")
    lhs = np.column_stack([a[np.ix_(acc, pos)], b[acc, i_tau]])
    sol = np.linalg.solve(lhs, -b[acc, i_v] * v)
    x = np.zeros(a.shape[0])
    x[pos] = sol[:n_q]
    row = sys.find_output("tip")
    tip = np.asarray(sys.C)[row] @ x + np.asarray(sys.D)[row] @ [sol[n_q], v]
    return float(tip), float(sol[n_q])


@pytest.mark.parametrize("torque_model", ["estimated", "commanded"])
def test_ramp_hub_disturbance_steady_state(loop, torque_model):
    """Under a slowly growing hub torque d = r (t - t_0) the linear loop settles, for
    'estimated', on the exact affine steady state of its linear system: the hub torque
    cancels d at every sample (no hub acceleration), v_pa is constant (the slow
    observer's low-pass lags the ramp by a constant) and the beam holds the static
    deflection of that voltage. 'commanded' follows tau = -d with its quasi-steady term,
    so v_pa grows with the ramp instead."""
    rate, t0, t_end = 0.01, 2.5, 14.0
    lp = loop.replace(quasi_steady_torque=torque_model)
    resp = lp.simulate(QuinticTrajectory.paper(), t_end,
                       disturbances=Disturbances(torque_rate=rate, torque_start=t0))
    out, t = resp.outputs, resp.time
    d = np.asarray(out["disturbance"])
    assert d[-1] == pytest.approx(rate * (t_end - t0))
    assert abs(out["tau"][-1] + d[-1]) < 1e-6 * d[-1]  # no torque left to accelerate
    v_late, v_end = out["v_pa"][t <= t_end - 2.0][-1], out["v_pa"][-1]
    if torque_model == "commanded":
        assert abs(v_end) > abs(v_late) + 5.0  # still growing (about 5 V/s)
        return
    # the exact steady state of the discrete linear loop: x[k] = a + k b under d = rho k
    lin = lp.linearized_system()
    a_m, b_m = np.asarray(lin.A), np.asarray(lin.B)
    eye = np.eye(a_m.shape[0])
    rho = rate * lp.dt
    k_end = round((t_end - t0) / lp.dt)
    b = np.linalg.solve(eye - a_m, b_m[:, 3] * rho)
    a = np.linalg.solve(eye - a_m, -b)
    u = np.zeros(5)
    u[0] = QuinticTrajectory.paper().theta_f
    x_ref = np.linalg.solve(eye - a_m, b_m @ u)  # the constant target
    u[3] = rho * k_end
    y = np.asarray(lin.C) @ (a + k_end * b + x_ref) + np.asarray(lin.D) @ u
    expected = dict(zip(lin.output_labels, y, strict=True))
    assert v_end == pytest.approx(expected["v_pa"], rel=1e-6)
    assert out["tip"][-1] == pytest.approx(expected["tip"], rel=1e-6)
    assert abs(v_end - v_late) < 1e-2 * abs(v_end)  # settled, not growing
    # a constant lag, against the growing quasi-steady voltage K_p g d of 'commanded'
    assert abs(v_end) < 0.2 * abs(lp.fast_channel.tau_gain * d[-1])
    tip_static, tau_static = _static_tip(lp.plant, v_end)
    assert out["tip"][-1] == pytest.approx(tip_static, rel=1e-3)
    assert abs(tau_static) < 1e-9


def test_the_requirements_delay_in_seconds_is_the_loops_delay(design3, paper_params):
    """DesignRequirements.computation_delay [s] reaches build_loop's loop as
    ``delay_samples = delay * sample_rate``: the step loop's run equals python-control's
    forced_response of its linearisation, whose eigenvalues hold those of the loop built by
    hand with that fraction of a sample (and not those of the undelayed loop)."""
    import dataclasses

    import smartbeam

    rate, seconds = 2000.0, 1.5e-4  # 0.3 of a 0.5 ms sample
    req = dataclasses.replace(design3.requirements, sample_rate=rate, computation_delay=seconds)
    design = dataclasses.replace(design3, metadata=dataclasses.replace(design3.metadata,
                                                                        requirements=req))
    lp = smartbeam.build_loop(design, paper_params, plant_modes=4, sample_rate=rate,
                              pzt=False, load_compensation=False, certify="off")
    assert lp.delay_samples == pytest.approx(seconds * rate, rel=1e-12)
    lin = lp.linearized_system()
    z_lin = np.linalg.eigvals(np.asarray(lin.A))
    for d, should_match in ((seconds * rate, True), (0.0, False)):
        z_hand = np.linalg.eigvals(_hand_built_slow_loop(lp, d))
        gaps = np.array([np.min(np.abs(z_lin - z)) for z in z_hand])
        assert bool(np.all(gaps < 1e-9)) is should_match, (d, gaps.max())
    traj = QuinticTrajectory.from_degrees(0.0, 0.01, 0.2)
    sim = lp.simulate(traj, 0.3)
    u = np.vstack([*traj.sample(sim.time), np.zeros((2, sim.time.size))])
    ref = control.forced_response(lin, sim.time, u, X0=np.zeros(lin.nstates))
    for name in ("theta", "tau"):
        r = np.asarray(ref.outputs[name])
        assert np.max(np.abs(sim.outputs[name] - r)) <= 1e-9 * np.max(np.abs(r)), name


def test_the_loop_keyword_computation_delay_is_a_deprecated_alias(loop):
    """The loop's old keyword (samples) warns naming delay_samples and builds the same loop;
    both at once, or a delay past one sample under either name, are refused by name."""
    with pytest.warns(DeprecationWarning, match="delay_samples"):
        old = loop.replace(delay_samples=0, computation_delay=1)
    new = loop.replace(delay_samples=1)
    assert old.delay_samples == new.delay_samples == 1
    np.testing.assert_array_equal(old.step_layout.A, new.step_layout.A)
    with pytest.warns(DeprecationWarning, match="delay_samples"):
        assert new.computation_delay == 1
    with pytest.raises(ValueError, match="not both"):
        loop.replace(delay_samples=1, computation_delay=1)
    with pytest.warns(DeprecationWarning), \
            pytest.raises(ValueError, match=r"computation_delay must be >= 0 and <= 1"):
        loop.replace(computation_delay=1.5)
