"""auto_design: each certified design checked independently (numpy eigenvalues of the
sampled loop at every vertex of the box, a nonlinear run at the worst vertex), each limit
message checked by running the search with the change it suggests, and the maneuver
scaling of a design (a slower move never asks for a stiffer loop or a faster rate)."""

import dataclasses
import math

import numpy as np
import pytest

import smartbeam
from smartbeam import (
    ArmParameters,
    DesignRequirements,
    Disturbances,
    FlexibleArm,
    NoCertifiedDesignError,
    QuinticTrajectory,
    auto_design,
    build_loop,
    split,
)
from smartbeam.design.uncertainty import apply_plant_values

P = ArmParameters.paper()
RATE = 2000.0
PLANT = 5
#: A small box (4 vertices) and a low rate keep the search cheap.
BOX = {"hub_inertia": (0.09, 0.11), "youngs_modulus": (0.9 * 76e9, 1.1 * 76e9)}
SMALL = dict(plant_modes=PLANT, max_modes=2, interior_points=2, time_budget=20.0)


@pytest.fixture(scope="module")
def result():  # a search of about 20 CPU s: the tests that use it are slow
    req = DesignRequirements(sample_rate=RATE, uncertainty=BOX)
    return auto_design(P, req, **SMALL)


@pytest.mark.slow  # a search
def test_certified_design_is_stable_at_every_vertex_by_numpy(result):
    design, req = result.design, result.design.requirements
    assert req.sample_rate == RATE and result.table and result.search_time > 0
    worst = math.inf
    for values in smartbeam.uncertainty_box(BOX).vertices():
        loop = build_loop(design, P, plant_modes=PLANT, sample_rate=RATE,
                          plant_params=apply_plant_values(P, values), certify="off")
        a = np.asarray(loop.linearized_system().A)
        z = np.linalg.eigvals(a)  # numpy, from the sampled loop's matrix
        assert np.max(np.abs(z)) < 1.0, values
        worst = min(worst, float(np.min(-np.log(np.abs(z)) * RATE)))
    # the search's worst case covers the vertices (it also samples interior points)
    assert result.worst_decay <= worst * (1 + 1e-6)
    assert result.worst_decay >= smartbeam.loop.certify.MIN_DECAY_RATE


@pytest.mark.slow  # a search
def test_certified_design_runs_the_maneuver_at_its_worst_vertex(result):
    design, req = result.design, result.design.requirements
    vertices = smartbeam.uncertainty_box(BOX).vertices()
    decays = []
    for values in vertices:
        loop = build_loop(design, P, plant_modes=PLANT, sample_rate=RATE,
                          plant_params=apply_plant_values(P, values), certify="off")
        decays.append(smartbeam.certify_loop(loop).decay_rate)
    worst = vertices[int(np.argmin(decays))]
    loop = build_loop(design, P, plant_modes=PLANT, sample_rate=RATE,
                      plant_params=apply_plant_values(P, worst), certify="off")
    move = req.maneuver
    t_end = move.t_f + req.settling_time + 1.0
    resp = loop.simulate(move, t_end, disturbances=Disturbances(
        sensor_noise=req.sensor_noise, encoder_resolution=req.encoder_resolution, seed=3))
    t, theta = resp.time, resp.outputs["theta"]
    late = t >= move.t_f + req.settling_time
    assert np.max(np.abs(theta[late] - move.theta_f)) <= req.final_error
    assert np.max(np.abs(resp.outputs["v_pa"])) < P.voltage_limit
    assert np.max(np.abs(resp.outputs["tau"])) < P.torque_limit
    tip = np.abs(resp.outputs["tip"])
    assert np.max(tip[t > t_end - 0.3]) < 0.5 * np.max(tip[t > move.t_f])


@pytest.mark.slow  # a search
def test_result_reports_what_binds_and_what_was_tried(result):
    text = str(result)
    assert "binding:" in text and "worst decay" in text
    assert "certified" in result.table_text()
    assert any(r["result"] == "certified" for r in result.table)
    assert result.design.metadata.n_modes in (1, 2)
    # the design records the box it is certified over, whatever candidate won
    assert result.design.requirements.uncertainty == result.requirements.uncertainty
    assert sorted(result.design.requirements.uncertainty.names) == sorted(BOX)


@pytest.mark.slow  # a search
def test_unreachable_decay_is_relaxed_and_reported():
    req = DesignRequirements(sample_rate=RATE, uncertainty=BOX, decay_rate=40.0,
                             min_damping=0.3)
    res = auto_design(P, req, **dict(SMALL, time_budget=40.0))
    assert "decay_rate" in res.relaxed
    asked, got = res.relaxed["decay_rate"]
    assert asked == 40.0 and got < 40.0
    assert res.design.fast_feedback.achieved["decay_rate"] >= got * (1 - 1e-6)


@pytest.mark.slow  # the refusal's PZT-authority bisection: about 14 LMI designs
def test_a_move_beyond_the_motor_is_refused_before_any_search():
    """The rigid-body torque of the move at the heaviest arm of the box (M_hi times the
    quintic's peak acceleration, from a 1-mode FlexibleArm at the hub-inertia vertex)
    above the motor's limit: no candidate is designed, and the limit names that torque."""
    move = QuinticTrajectory.from_degrees(0.0, 60.0, 0.3)
    req = DesignRequirements(sample_rate=RATE, uncertainty=BOX, maneuver=move)
    m_hi = FlexibleArm(apply_plant_values(P, {"hub_inertia": 0.11}), 1).rigid_inertia
    assert m_hi * move.peak_acceleration > P.torque_limit  # the case is what it says
    with pytest.raises(NoCertifiedDesignError) as info:
        auto_design(P, req, suggest=False, **SMALL)
    err = info.value
    assert err.table == [] and err.search_time < 5.0
    assert err.limits["motor_torque"]["needed"] >= m_hi * move.peak_acceleration
    assert "motor torque" in str(err)


@pytest.mark.slow  # a failing search and the searches confirming its suggestions
def test_limit_message_suggests_a_change_that_certifies():
    """A move too fast for the motor: the error names the torque it needs and a slower
    move; the search with that move certifies."""
    fast = QuinticTrajectory.from_degrees(0.0, 60.0, 0.55)
    req = DesignRequirements(sample_rate=RATE, uncertainty=BOX, maneuver=fast)
    with pytest.raises(NoCertifiedDesignError) as info:
        auto_design(P, req, **SMALL)
    err = info.value
    need = err.limits["motor_torque"]["needed"]
    m_hi = FlexibleArm(apply_plant_values(P, {"hub_inertia": 0.11}), 1).rigid_inertia
    assert need >= m_hi * fast.peak_acceleration
    assert "N m" in str(err) and err.changes
    change = err.changes[0]
    if change["change"] == "t_f":
        again = req.replace(maneuver=QuinticTrajectory.from_degrees(0, 60, change["value"]))
    elif change["change"] == "voltage_limit":
        again = req.replace(voltage_limit=change["value"])
    else:
        pytest.skip(f"change {change['change']}")
    res = auto_design(P, again, **SMALL)
    assert res.worst_decay >= smartbeam.loop.certify.MIN_DECAY_RATE


@pytest.mark.slow  # six designs, about 10 s
def test_a_slower_move_never_needs_a_stiffer_loop_or_a_faster_rate():
    model = split(FlexibleArm(P, 2))
    prev = None
    for t_f in (0.5, 1.0, 2.0, 10.0, 100.0, 1000.0):
        move = QuinticTrajectory.from_degrees(0.0, 60.0, t_f)
        d = smartbeam.design_all(model, DesignRequirements(torque_limit=1e3),
                                 decay_rate=3.0, min_damping=0.05, v_max=1e4, trajectory=move)
        now = (np.linalg.norm(d.fast_feedback.gain),
               np.max(np.abs(d.fast_feedback.closed_loop_poles)),  # the rate it needs
               d.sliding_mode.switching_gain, d.sliding_mode.boundary_layer_pole)
        if prev is not None:
            for a, b, what in zip(now, prev, ("gain", "fast pole", "k", "layer pole"),
                                  strict=True):
                assert a <= b * (1 + 1e-3), (t_f, what, a, b)
        prev = now
    assert prev[1] / (2 * math.pi) < 200.0  # Hz: no kHz pole for the slowest move


def test_nonlinear_check_reads_the_run_as_documented():
    """The criteria's numbers against the same run read directly."""
    from smartbeam.studies.automatic import nonlinear_check

    loop = smartbeam.paper_loop(plant_modes=4, sample_rate=RATE)
    req = DesignRequirements.paper().resolve(P)
    out = nonlinear_check(loop, req, seed=1)
    move = req.maneuver
    t_end = move.t_f + req.settling_time + max(1.0, 0.5 * req.settling_time)
    resp = loop.simulate(move, t_end, disturbances=Disturbances(seed=1))
    t, theta = resp.time, resp.outputs["theta"]
    late = t >= move.t_f + req.settling_time
    assert out["final_error"] == pytest.approx(np.max(np.abs(theta[late] - move.theta_f)))
    assert out["peak_voltage"] == pytest.approx(np.max(np.abs(resp.outputs["v_pa"])))
    assert out["passed"] == (not out["failed"])
    strict = dataclasses.replace(req, final_error=0.1 * out["final_error"])
    assert any("final error" in f for f in nonlinear_check(loop, strict, seed=1)["failed"])


@pytest.mark.slow  # a search through the command line
def test_design_command_searches_by_default(tmp_path, capsys):
    from smartbeam.cli import main

    out = tmp_path / "gains.json"
    assert main(["design", "--plant-modes", str(PLANT), "--rate", str(RATE), "--range",
                 "hub_inertia=10%", "--range", "youngs_modulus=10%", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "searched the design choices" in printed and "binding:" in printed
    back = smartbeam.DesignSet.from_file(out)
    box = back.requirements.uncertainty.as_mapping()
    assert box["hub_inertia"] == pytest.approx((0.09, 0.11))
    assert box["youngs_modulus"] == pytest.approx((0.9 * 76e9, 1.1 * 76e9))
    assert back.requirements.sample_rate == RATE and back.certified


# ------------------------------------------------------------------ the PZT's voltage
def _search(v_max, box, max_modes=1):
    """A search's state for the paper arm with a v_max-volt amplifier (plants and all)."""
    from smartbeam.studies.automatic import _Search

    arm = dataclasses.replace(P, voltage_limit=v_max)
    req = DesignRequirements(sample_rate=RATE, uncertainty=box, voltage_limit=v_max)
    req = req.resolve(arm, split(FlexibleArm(arm, 1)))
    return arm, req, _Search(arm, req, PLANT, max_modes, 0, 30.0)


def test_open_loop_scale_is_the_structural_damping_over_the_targets():
    """One mode with modal damping zeta at omega_1: the open fast loop decays at
    zeta omega_1 with damping ratio zeta (a damped oscillator), so the largest factor
    on (decay, damping) it already meets is min(zeta omega_1 / decay, zeta / damping)."""
    from smartbeam.studies.automatic import _Choice, _open_loop_scale

    model = split(FlexibleArm(P, 1))
    omega, zeta = model.slowest_fast_frequency, P.modal_damping
    for decay, damping in ((4.0, 0.1), (0.01, 0.5)):
        want = 0.98 * min(zeta * omega / decay, zeta / damping)
        got = _open_loop_scale(model, _Choice(1, 1.0, decay, damping, 1.0))
        assert got == pytest.approx(want, rel=1e-3)


@pytest.mark.slow  # nine fast-loop designs: about 3 s
def test_a_patch_too_weak_for_the_targets_gets_the_most_it_gives_within_v_max():
    """Half a volt: the geometric relaxation's five steps all need more; the search then
    asks for the most the patch gives. Checked against the LMI problem (a quarter more
    is infeasible within v_max) and numpy (the fast loop's poles)."""
    from smartbeam.design import FastFeedbackProblem, sizing_trajectory
    from smartbeam.studies.automatic import RELAX_FACTOR, RELAX_STEPS, _Choice

    arm, req, s = _search(0.5, {})
    design, used = s.design(_Choice(1, req.bandwidth, req.decay_rate, req.min_damping,
                                    req.fast_observer_decay_rate))
    scale = used.decay_rate / req.decay_rate
    assert scale < RELAX_FACTOR ** (RELAX_STEPS - 1)  # past the geometric steps
    fast = design.fast_feedback
    assert fast.voltage_limit == 0.5 and fast.achieved["voltage_certificate"] != "saturating"
    model = split(FlexibleArm(arm, 1))
    poles = np.linalg.eigvals(np.asarray(model.fast.A) - np.asarray(
        model.fast.B)[:, [model.fast.find_input("v_pa")]] @ fast.gain)
    assert np.min(-poles.real) >= used.decay_rate * (1 - 1e-6)
    problem = FastFeedbackProblem(model, trajectory=sizing_trajectory(req.maneuver, model))
    with pytest.raises(smartbeam.DesignInfeasibleError):
        problem.design(decay_rate=1.25 * used.decay_rate, min_damping=1.25 * used.min_damping,
                       v_max=0.5)
    # and it asks for more than the structural damping gives by itself
    omega, zeta = model.slowest_fast_frequency, arm.modal_damping
    assert used.decay_rate > 1.05 * zeta * omega


def test_nonlinear_check_allows_the_stated_saturation_time_only():
    """A 3-volt fast loop on the paper case: the PZT sits at its limit after t_f. Only a
    saturation that lasts longer than the allowance fails; the time reported is read
    from the same run."""
    from smartbeam.studies.automatic import nonlinear_check

    base = smartbeam.paper_loop(plant_modes=4, sample_rate=RATE)
    law = base.controller
    fast = dataclasses.replace(law.fast, voltage_limit=3.0)
    loop = base.replace(controller=dataclasses.replace(law, fast=fast))
    req = dataclasses.replace(DesignRequirements.paper().resolve(P), voltage_limit=3.0)
    move = req.maneuver
    t_end = move.t_f + req.settling_time + max(1.0, 0.5 * req.settling_time)
    resp = loop.simulate(move, t_end, disturbances=Disturbances(seed=1))
    t, v = resp.time, np.abs(resp.outputs["v_pa"])
    at = (t >= move.t_f) & (v >= 0.999 * 3.0)
    assert at.any() and np.max(v) <= 3.0 * (1 + 1e-12)
    last = float(t[at][-1] - move.t_f)
    loose = nonlinear_check(loop, req, seed=1, saturation_time=last + 0.01)
    assert loose["voltage_saturated_time"] == pytest.approx(last)
    assert not any("voltage limit" in f or "at a limit" in f for f in loose["failed"])
    short = nonlinear_check(loop, req, seed=1, saturation_time=0.5 * last)
    assert any("PZT at its voltage limit" in f for f in short["failed"])


@pytest.mark.slow  # two candidates of a search and their nonlinear runs: about 4 s
def test_a_saturating_fast_loop_is_certified_and_says_so():
    """A 5-volt amplifier on the paper arm: the fast loop within 5 V leaves the loop
    unstable at a vertex; the one designed for 15 V and clipped at 5 V is certified.
    Checked independently: numpy eigenvalues of the sampled loop at every vertex, a
    nonlinear run at the worst vertex (the PZT at its limit during the maneuver, off it
    within the stated time after t_f), and the file's record."""
    from smartbeam.studies.automatic import SATURATION_TIME, _Choice

    arm, req, s = _search(5.0, BOX)
    choice = _Choice(1, req.bandwidth, req.decay_rate, req.min_damping,
                     req.fast_observer_decay_rate)
    within = s.evaluate(choice)
    assert within["worst_decay"] < smartbeam.loop.certify.MIN_DECAY_RATE
    row = s.evaluate(dataclasses.replace(choice, voltage_factor=3.0))
    assert s.nonlinear(row) and row["result"] == "certified"
    design = row["design"]
    fast, used = design.fast_feedback, design.requirements
    assert fast.voltage_limit == 5.0 and used.voltage_limit == 5.0
    assert fast.achieved["voltage_certificate"] == "saturating"
    record = design.metadata.extra["pzt_saturation"]
    assert record["designed_v_max"] == 15.0 and "saturates" in record["text"]
    back = smartbeam.DesignSet.from_dict(design.to_dict())
    assert back.metadata.extra["pzt_saturation"]["designed_v_max"] == 15.0
    assert back.fast_feedback.voltage_limit == 5.0
    decays = {}
    for values in smartbeam.uncertainty_box(BOX).vertices():
        loop = build_loop(design, arm, plant_modes=PLANT, sample_rate=RATE,
                          plant_params=apply_plant_values(arm, values), certify="off")
        z = np.abs(np.linalg.eigvals(np.asarray(loop.linearized_system().A)))
        decays[tuple(values.items())] = float(np.min(-np.log(z[z > 0]) * RATE))
    assert min(decays.values()) >= smartbeam.loop.certify.MIN_DECAY_RATE
    worst = dict(min(decays, key=decays.get))
    loop = build_loop(design, arm, plant_modes=PLANT, sample_rate=RATE,
                      plant_params=apply_plant_values(arm, worst), certify="off")
    move = used.maneuver
    t_end = move.t_f + used.settling_time + 1.0
    resp = loop.simulate(move, t_end, disturbances=Disturbances(
        sensor_noise=used.sensor_noise, encoder_resolution=used.encoder_resolution, seed=3))
    t, v = resp.time, np.abs(resp.outputs["v_pa"])
    assert np.max(v) <= 5.0 * (1 + 1e-12)
    assert np.any(v[t < move.t_f] >= 0.999 * 5.0)  # clipped during the maneuver
    at = (t >= move.t_f) & (v >= 0.999 * 5.0)
    if at.any():
        assert t[at][-1] - move.t_f <= SATURATION_TIME * used.settling_time
    theta = resp.outputs["theta"]
    late = t >= move.t_f + used.settling_time
    assert np.max(np.abs(theta[late] - move.theta_f)) <= used.final_error
    tip = np.abs(resp.outputs["tip"])
    assert np.max(tip[t > t_end - 0.3]) < 0.5 * np.max(tip[t > move.t_f])


def test_a_slow_observer_that_follows_mode_1_lets_the_hub_torque_damp_it():
    """Physics the search uses: without the PZT, the hub torque is the only actuator and
    is collocated with the encoder. A slow observer at the requirements' rule (twice the
    bandwidth, well below the first flexible frequency) lags the hub's motion in mode 1 and
    leaves that mode no better than the structure's own damping; one fast enough to follow
    it (8 x the rule) lets the sliding-mode law's rate term damp it. Poles by numpy from
    the sampled loop's matrix."""
    model = split(FlexibleArm(P, 1))
    req = DesignRequirements(sample_rate=RATE, uncertainty={}).resolve(model)
    omega_1 = 2 * math.pi * FlexibleArm(P, 3).natural_frequencies()[0]
    structural = P.modal_damping * omega_1  # the open-loop decay of mode 1 [1/s]
    decays = []
    for factor in (1.0, 8.0):
        r = dataclasses.replace(req, slow_observer_decay_rate=factor *
                                req.slow_observer_decay_rate)
        loop = build_loop(smartbeam.design_all(model, r), P, plant_modes=3, sample_rate=RATE,
                          pzt=False, certify="off")
        z = np.linalg.eigvals(np.asarray(loop.linearized_system().A))
        s = np.log(z[np.abs(z) > 1e-12]) * RATE
        near = s[np.abs(np.abs(s.imag) - omega_1) < 0.3 * omega_1]
        decays.append(float(-np.max(near.real)))
    assert decays[0] < structural < 5 * structural < decays[1], (decays, structural)


@pytest.mark.slow  # a search of about 4 CPU s
def test_a_torque_bound_above_the_limit_is_left_to_the_nonlinear_runs():
    """A torque limit below the sliding surface's peak-torque bound but above what the
    maneuver needs: the search certifies a design anyway (the law clips at the limit) and
    says so; checked by numpy eigenvalues at every vertex and a run at the heaviest one that
    is not at the limit after t_f and ends within the final error."""
    limit = 0.6
    req = DesignRequirements(sample_rate=RATE, uncertainty=BOX, torque_limit=limit)
    res = auto_design(P, req, suggest=False, **SMALL)
    design = res.design
    assert design.sliding_mode.peak_torque_bound > limit  # the case is what it says
    assert design.sliding_mode.torque_limit == limit == design.requirements.torque_limit
    assert "torque bound" in str(res) and "above the 0.6 N m limit" in str(res)
    for values in smartbeam.uncertainty_box(BOX).vertices():
        loop = build_loop(design, P, plant_modes=PLANT, sample_rate=RATE,
                          plant_params=apply_plant_values(P, values), certify="off")
        assert np.max(np.abs(np.linalg.eigvals(np.asarray(loop.linearized_system().A)))) < 1
    heavy = apply_plant_values(P, {"hub_inertia": 0.11, "youngs_modulus": 0.9 * 76e9})
    loop = build_loop(design, P, plant_modes=PLANT, sample_rate=RATE, plant_params=heavy,
                      certify="off")
    move, r = design.requirements.maneuver, design.requirements
    resp = loop.simulate(move, move.t_f + r.settling_time + 1.0)
    t, tau = resp.time, np.abs(resp.outputs["tau"])
    assert np.max(tau[t >= move.t_f]) < 0.999 * limit
    late = t >= move.t_f + r.settling_time
    assert np.max(np.abs(resp.outputs["theta"][late] - move.theta_f)) <= r.final_error


@pytest.mark.slow  # the authority's bisection on two arms: about 5 CPU s
def test_pzt_authority_is_the_most_damping_the_patch_gives_within_v_max():
    """The limit's numbers against the LMI problem itself, at the worst arm it names (a
    vertex with the weakest patch and least damping): the damping reported fits within
    v_max and 5 % more does not; the structural share is the box's lowest modal damping;
    the voltage the asked fast loop needs does fit that fast loop."""
    from smartbeam.design import FastFeedbackProblem, sizing_trajectory
    from smartbeam.studies.automatic import physical_limits

    box = dict(BOX, d31=(1.2 * P.actuator.d31, 0.8 * P.actuator.d31),
               modal_damping=(0.0025, 0.01))
    arm = dataclasses.replace(P, voltage_limit=2.0)
    req = DesignRequirements(sample_rate=RATE, uncertainty=box).resolve(arm)
    auth = physical_limits(arm, req)["pzt_authority"]
    zeta, zeta_0 = auth["mode1_damping"], auth["structural_damping"]
    assert zeta_0 == pytest.approx(0.0025, rel=1e-6) and zeta > 1.05 * zeta_0
    assert "structural" in auth["text"] and f"{auth['needed_voltage']:.4g} V" in auth["text"]
    point = auth["point"]  # the worst arm: a vertex with the weakest patch, least damping
    assert point["d31"] == 0.8 * P.actuator.d31 and point["modal_damping"] == 0.0025
    model = split(FlexibleArm(apply_plant_values(arm, point), 1))
    problem = FastFeedbackProblem(model, trajectory=sizing_trajectory(req.maneuver, model))
    omega = model.slowest_fast_frequency

    def fits(z):
        try:
            problem.design(decay_rate=z * omega, min_damping=z, v_max=2.0,
                           objective="feasibility")
            return True
        except smartbeam.DesignInfeasibleError:
            return False

    assert fits(zeta) and not fits(1.05 * zeta)
    problem.design(decay_rate=req.decay_rate, min_damping=req.min_damping,
                   v_max=1.03 * auth["needed_voltage"])


@pytest.mark.slow  # a default search (10-mode plant, 10 kHz): about 20 CPU s
def test_the_own_arm_tutorials_09_m_arm_is_certified_and_checked_by_numpy():
    """The 0.9 m aluminium arm (45 degrees in 1.5 s) under the default requirements: a
    certified design, stable at every vertex of its box by numpy eigenvalues of the sampled
    loop, flying the maneuver at its worst vertex within the final error and the limits,
    with the PZT off its limit within half the settling time after t_f (the allowance every
    candidate gets), which the result reports when it used it."""
    patch = dataclasses.replace(P.actuator, start=0.05, length=0.15, width=0.03)
    arm = ArmParameters(
        beam=smartbeam.Beam(length=0.9, width=0.04, thickness=0.003, youngs_modulus=70e9,
                            density=2700.0),
        hub_inertia=0.05, tip_mass=0.08, tip_inertia=2e-5, actuator=patch,
        sensor=dataclasses.replace(patch, face="bottom"))
    move = QuinticTrajectory.from_degrees(0.0, 45.0, 1.5)
    res = auto_design(arm, DesignRequirements(maneuver=move), suggest=False)
    design, req = res.design, res.design.requirements
    rate, modes = req.sample_rate, 10
    decays = []
    box = smartbeam.uncertainty_box(req.uncertainty, arm)
    for values in box.vertices():
        loop = build_loop(design, arm, plant_modes=modes, sample_rate=rate,
                          plant_params=apply_plant_values(arm, values), certify="off")
        z = np.linalg.eigvals(np.asarray(loop.linearized_system().A))
        decays.append(float(np.min(-np.log(np.abs(z)) * rate)))
    assert min(decays) >= smartbeam.loop.certify.MIN_DECAY_RATE
    assert res.worst_decay <= min(decays) * (1 + 1e-6)
    worst = box.vertices()[int(np.argmin(decays))]
    loop = build_loop(design, arm, plant_modes=modes, sample_rate=rate,
                      plant_params=apply_plant_values(arm, worst), certify="off")
    t_end = move.t_f + req.settling_time + 1.0
    resp = loop.simulate(move, t_end, disturbances=Disturbances(
        sensor_noise=req.sensor_noise, encoder_resolution=req.encoder_resolution, seed=3))
    t, out = resp.time, resp.outputs
    late = t >= move.t_f + req.settling_time
    assert np.max(np.abs(out["theta"][late] - move.theta_f)) <= req.final_error
    assert np.max(np.abs(out["tau"][t >= move.t_f])) < arm.torque_limit
    v = np.abs(out["v_pa"])
    clipped = t[(t >= move.t_f) & (v >= 0.999 * arm.voltage_limit)]
    if clipped.size:
        assert clipped[-1] - move.t_f <= 0.5 * req.settling_time
    if any(r.get("voltage_saturated_time", 0.0) > 0 for r in res.nonlinear):
        assert "PZT clipped at its limit until" in str(res)
