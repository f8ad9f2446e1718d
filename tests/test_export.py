"""Exported discrete controller: a plain re-implementation from the JSON alone reproduces the
simulated controller outputs."""

import json

import numpy as np
import pytest

from smartbeam.design.compensators import ppf_compensator, srf_compensator
from smartbeam.loop import Disturbances
from smartbeam.loop.compensator import CompensatorLoop
from smartbeam.loop.export import (
    export_controller,
    load_controller,
    reference_step,
    write_controller,
)
from smartbeam.report.paper import paper_loop
from smartbeam.trajectory import QuinticTrajectory

RATE = 2000.0
DIST = Disturbances(sensor_noise=0.02, encoder_resolution=2 * np.pi / 4096, torque=0.03,
                    torque_start=1.0, seed=2)


@pytest.fixture(scope="module")
def loop():
    return paper_loop(plant_modes=4, sample_rate=RATE)


def _sig(resp, name):
    return resp.outputs[resp.output_labels.index(name)]


def _plain_composite(path, theta_m, v_ps_m, ref):
    """Written from the JSON's algorithm text only: no smartbeam import."""
    with open(path) as f:
        c = json.load(f)
    law, so, fo, fl = c["slow_law"], c["slow_observer"], c["fast_observer"], c["fast_law"]
    phi_s, gam_s, c_s = np.array(so["Phi"]), np.array(so["Gamma"]), np.array(so["C"])
    phi_f, gam_f, c_f = np.array(fo["Phi"]), np.array(fo["Gamma"]), np.array(fo["C"])
    gain = np.array(fl["gain"])
    x_s = np.array([theta_m[0], 0.0])
    x_f = np.zeros(phi_f.shape[0])
    tau_out, v_out = [], []
    for k in range(theta_m.size):
        td, tdd, tddd = ref[0][k], ref[1][k], ref[2][k]
        e = theta_m[k] - td
        e_dot = x_s[1] - tdd
        sigma = law["slope"] * e + e_dot
        tau = law["inertia"] * (tddd - law["slope"] * e_dot) - law["switching_gain"] * np.clip(
            sigma / law["boundary_layer"], -1, 1)
        tau = float(np.clip(tau, -law["torque_limit"], law["torque_limit"]))
        v = float(np.clip(fl["kpg"] * tau - gain @ x_f, -fl["voltage_limit"],
                          fl["voltage_limit"]))
        sw_s = np.clip((theta_m[k] - c_s @ x_s) / so["boundary"], -1, 1)
        sw_f = np.clip((v_ps_m[k] - c_f @ x_f) / fo["boundary"], -1, 1)
        x_s = phi_s @ x_s + gam_s @ np.array([tau, theta_m[k], sw_s])
        u_f = ([v] if fo["inputs"][0] == "v_pa" else []) + [tau, v_ps_m[k], sw_f]
        x_f = phi_f @ x_f + gam_f @ np.array(u_f)
        tau_out.append(tau)
        v_out.append(v)
    return np.array(tau_out), np.array(v_out)


def test_plain_reimplementation_reproduces_the_composite_controller(loop, tmp_path):
    traj = QuinticTrajectory.paper()
    resp = loop.simulate(traj, 2.5, disturbances=DIST)
    path = write_controller(loop, tmp_path / "controller.json")
    ref = traj.sample(resp.time)
    tau, v = _plain_composite(path, _sig(resp, "theta_m"), _sig(resp, "v_ps_m"), ref)
    for name, ours in (("tau", tau), ("v_pa", v)):
        sim = _sig(resp, name)
        assert np.max(np.abs(ours - sim)) <= 1e-9 * np.max(np.abs(sim)), name
    assert np.max(np.abs(v)) > 1.0  # the PZT law did act


@pytest.mark.parametrize("comp", [ppf_compensator(45.0, 0.3, 20.0), srf_compensator(0.5, 800.0)])
def test_compensator_export_and_reference_step(loop, comp, tmp_path):
    cl = CompensatorLoop(loop.plant, loop.model, loop.controller.slow, loop.slow_observer, comp,
                         sample_rate=RATE)
    traj = QuinticTrajectory.paper()
    resp = cl.simulate(traj, 2.2, disturbances=DIST)
    data = load_controller(write_controller(cl, tmp_path / "c.json"))
    assert data["kind"] == "compensator"
    state = None
    tau, v = [], []
    td, tdd, tddd = traj.sample(resp.time)
    for k, (th, vp) in enumerate(zip(_sig(resp, "theta_m"), _sig(resp, "v_ps_m"), strict=True)):
        a, b, state = reference_step(data, state, th, vp, td[k], tdd[k], tddd[k])
        tau.append(a)
        v.append(b)
    for name, ours in (("tau", tau), ("v_pa", v)):
        sim = _sig(resp, name)
        assert np.max(np.abs(np.array(ours) - sim)) <= 1e-9 * np.max(np.abs(sim)), name


def test_reference_step_matches_the_composite_loop(loop):
    traj = QuinticTrajectory.paper()
    resp = loop.simulate(traj, 0.5, disturbances=DIST)
    data = export_controller(loop)
    state = None
    td, tdd, tddd = traj.sample(resp.time)
    v = []
    for k, (th, vp) in enumerate(zip(_sig(resp, "theta_m"), _sig(resp, "v_ps_m"), strict=True)):
        _, b, state = reference_step(data, state, th, vp, td[k], tdd[k], tddd[k])
        v.append(b)
    sim = _sig(resp, "v_pa")
    assert np.max(np.abs(np.array(v) - sim)) <= 1e-9 * np.max(np.abs(sim))


def test_other_sample_rate_is_an_exact_zoh(loop):
    slow = export_controller(loop)
    fine = export_controller(loop, sample_rate=2 * RATE)
    assert fine["sample_time"] == pytest.approx(slow["sample_time"] / 2)
    for block in ("slow_observer", "fast_observer"):
        phi_h, gam_h = np.array(fine[block]["Phi"]), np.array(fine[block]["Gamma"])
        phi, gam = np.array(slow[block]["Phi"]), np.array(slow[block]["Gamma"])
        np.testing.assert_allclose(phi_h @ phi_h, phi, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(phi_h @ gam_h + gam_h, gam, rtol=1e-10, atol=1e-12)


def test_bad_input(loop, tmp_path):
    with pytest.raises(ValueError, match="sample_rate"):
        export_controller(loop, sample_rate=-1.0)
    with pytest.raises(ValueError, match="CompositeLoop or a CompensatorLoop"):
        export_controller("loop")
    bad = tmp_path / "x.json"
    bad.write_text(json.dumps({"format": {"name": "other"}}))
    with pytest.raises(ValueError, match="not a smartbeam-discrete-controller"):
        load_controller(bad)


def test_export_refuses_a_rate_the_loop_cannot_run_at():
    with pytest.raises(ValueError, match="too slow"):
        export_controller(paper_loop(), sample_rate=300.0)
