"""DesignRequirements: the defaults derived from the arm (checked against the arm's own
frequencies and inertias), the paper's numbers, the file round trip, the reaction torque
against an independent integration, and the one set of defaults of API and command line."""

import dataclasses
import itertools
import json
import math

import numpy as np
import pytest
import scipy.integrate

import smartbeam
from smartbeam import ArmParameters, DesignRequirements, FlexibleArm, QuinticTrajectory, split
from smartbeam.design.requirements import arm_uncertainty, flexible_reaction_torque

P = ArmParameters.paper()


@pytest.fixture(scope="module")
def model():
    return split(FlexibleArm(P.replace(tip_mass=0.1), 2))


def test_paper_requirements_are_the_paper_case_keywords():
    req = DesignRequirements.paper()
    for key, value in smartbeam.DEFAULT_REQUIREMENTS.items():
        assert getattr(req, key) == value, key
    assert req.maneuver == QuinticTrajectory.paper() and req.uncertainty.dim == 0
    assert (req.slow_observer_boundary, req.fast_observer_boundary) == (1e-4, 0.05)


def test_derived_defaults_follow_the_arm(model):
    params = model.arm.params
    req = DesignRequirements().resolve(model)
    omega_1 = 2 * math.pi * FlexibleArm(params, 2).natural_frequencies()[0]  # [Hz] -> rad/s
    assert req.bandwidth == pytest.approx(0.1 * omega_1, rel=1e-9)
    assert req.decay_rate == pytest.approx(0.1 * omega_1, rel=1e-9)
    assert req.fast_observer_decay_rate == pytest.approx(3 * req.decay_rate)
    # the box: payload 0 to the arm's, hub and E +-10 %, d31 +-20 %, damping x0.5-2
    box = req.uncertainty.as_mapping()
    assert box["tip_mass"] == (0.0, 0.1)
    assert box["hub_inertia"] == pytest.approx((0.09, 0.11))
    assert box["youngs_modulus"] == pytest.approx((0.9 * 76e9, 1.1 * 76e9))
    assert sorted(np.abs(box["d31"])) == pytest.approx([0.8 * 110e-12, 1.2 * 110e-12])
    assert box["modal_damping"] == pytest.approx((0.0025, 0.01))
    # the switching gain covers the box's inertia range (a payload m adds m L^2 and its
    # rotary inertia: the lightest arm has none), up to the slow-time-scale cap
    m0 = model.slow_inertia
    light = m0 - 0.1 * params.beam.length**2 - params.tip_inertia - 0.1 * params.hub_inertia
    target = max(0.2 * omega_1, req.bandwidth)
    assert req.inertia_uncertainty == pytest.approx(
        min(1 - light / m0, 0.5 * target / (target + 2 * req.bandwidth)), rel=1e-6)
    # boundary layers from the sensors: never below the encoder step or the noise
    q = 2 * math.pi / 2**14
    assert req.encoder_resolution == pytest.approx(q)
    assert req.slow_observer_boundary == pytest.approx(2 * q)
    assert req.fast_observer_boundary == pytest.approx(5 * req.sensor_noise)
    assert req.min_boundary_layer >= req.bandwidth * q
    design = smartbeam.design_all(model, req)
    assert design.sliding_mode.boundary_layer >= req.min_boundary_layer * (1 - 1e-12)
    assert design.sliding_mode.disturbance_bound == pytest.approx(req.reaction_torque)
    loop = smartbeam.build_loop(design, params, plant_modes=4, sample_rate=2000.0,
                                certify="off")
    assert loop.slow_observer.boundary == pytest.approx(2 * q)
    assert loop.fast_observer.boundary == pytest.approx(5 * req.sensor_noise)


def test_a_coarser_encoder_widens_the_layers(model):
    fine = DesignRequirements().resolve(model)
    coarse = DesignRequirements(encoder_resolution=2 * math.pi / 2**10).resolve(model)
    assert coarse.slow_observer_boundary == pytest.approx(16 * fine.slow_observer_boundary)
    assert coarse.min_boundary_layer == pytest.approx(16 * fine.min_boundary_layer)


def test_reaction_torque_against_an_independent_integration(model):
    """The flexible modes' hub torque with the hub on the reference, by an adaptive
    Runge-Kutta integration of M_qq q'' + D q' + K q = -M_qt theta_d''."""
    traj = QuinticTrajectory.from_degrees(0.0, 60.0, 1.0)
    arm = model.arm
    m, k, d = (np.asarray(x, dtype=float) for x in (arm.M, arm.K, arm.D))
    m_qq, m_qt = m[1:, 1:], m[1:, 0]
    n = m_qq.shape[0]

    def qdd(t, y):
        return np.linalg.solve(m_qq, -k[1:, 1:] @ y[:n] - d[1:, 1:] @ y[n:]
                               - m_qt * traj.acceleration(t))

    t_end = traj.t_f + 5 * 2 * math.pi / model.slowest_fast_frequency
    t = np.linspace(0.0, t_end, 40_001)
    sol = scipy.integrate.solve_ivp(lambda t, y: np.r_[y[n:], qdd(t, y)], (0.0, t_end),
                                    np.zeros(2 * n), t_eval=t, rtol=1e-10, atol=1e-14,
                                    method="DOP853")
    torque = np.array([m_qt @ qdd(ti, yi) for ti, yi in zip(sol.t, sol.y.T, strict=True)])
    assert flexible_reaction_torque(model, traj) == pytest.approx(np.max(np.abs(torque)),
                                                                  rel=2e-3)
    # linear in the angle, and smaller for a slower move
    double = QuinticTrajectory.from_degrees(0.0, 120.0, 1.0)
    assert flexible_reaction_torque(model, double) == pytest.approx(
        2 * flexible_reaction_torque(model, traj), rel=1e-9)
    slower = [flexible_reaction_torque(model, QuinticTrajectory.from_degrees(0, 60, tf))
              for tf in (0.5, 1.0, 2.0, 10.0, 100.0, 1000.0)]
    assert all(a > b for a, b in itertools.pairwise(slower))


def test_round_trip_through_the_gains_file(model, tmp_path):
    req = DesignRequirements(sample_rate=4000.0, computation_delay=1e-4, sensor_noise=0.002,
                             uncertainty={"tip_mass": (0.0, 0.1)}, disturbance_bound=0.02,
                             maneuver=QuinticTrajectory.from_degrees(0, 45, 1.5))
    assert DesignRequirements.from_dict(json.loads(json.dumps(req.to_dict()))) == req
    design = smartbeam.design_all(model, req)
    path = tmp_path / "gains.json"
    design.to_file(path)
    back = smartbeam.DesignSet.from_file(path)
    assert back.requirements == design.requirements and back.requirements.resolved
    assert back.requirements.sample_rate == 4000.0
    assert back.requirements.computation_delay == 1e-4
    assert back.requirements.uncertainty.as_mapping() == {"tip_mass": (0.0, 0.1)}
    assert back.metadata.n_modes == 2 and back.params == model.arm.params
    raw = json.loads(path.read_text())
    assert raw["metadata"]["requirements"]["maneuver"]["t_f"] == 1.5
    # the delay is simulated and certified: 1e-4 s at 4 kHz is 0.4 of a sample
    loop = smartbeam.build_loop(back, model.arm.params, plant_modes=3, sample_rate=4000.0,
                                certify="off")
    assert loop.delay_samples == pytest.approx(0.4, rel=1e-12)
    assert loop.step_layout.n_delay == 2
    with pytest.raises(ValueError, match="computation_delay 0.0001 s is more than one sample"):
        smartbeam.build_loop(back, model.arm.params, plant_modes=3, sample_rate=20000.0)


@pytest.mark.parametrize("field, value, match", [
    ("sample_rate", 0.0, "sample_rate must be finite and > 0"),
    ("min_damping", 1.0, r"min_damping must be in \[0, 1\)"),
    ("sensor_noise", -1.0, "sensor_noise must be finite and >= 0"),
    ("computation_delay", 0.01, "at most one sample period"),
    ("uncertainty", {"mass": (0, 1)}, "unknown parameter 'mass'"),
    ("uncertainty", {"tip_mass": (0.2, 0.1)}, "low <= high"),
])
def test_bad_requirements_name_the_field(field, value, match):
    with pytest.raises(ValueError, match=match):
        DesignRequirements(**{field: value})


def test_arm_uncertainty_leaves_out_what_the_arm_has_not():
    bare = P.replace(actuator=None, sensor=None, modal_damping=0.0)
    assert set(arm_uncertainty(bare).names) == {"hub_inertia", "youngs_modulus"}


def test_api_and_command_line_give_the_same_default_design(tmp_path, capsys):
    from smartbeam.cli import main

    out = tmp_path / "gains.json"
    assert main(["design", "--modes", "2", "--plant-modes", "4", "--rate", "2000",
                 "--no-search", "--out", str(out)]) == 0
    capsys.readouterr()
    cli = smartbeam.DesignSet.from_file(out)
    api = smartbeam.default_design(split(FlexibleArm(P, 2)))
    same = DesignRequirements(sample_rate=2000.0)
    assert cli.requirements == smartbeam.design_all(split(FlexibleArm(P, 2)),
                                                    same).requirements
    assert dataclasses.replace(cli.requirements, sample_rate=10_000.0) == api.requirements
    np.testing.assert_allclose(cli.fast_feedback.gain, api.fast_feedback.gain, rtol=1e-6,
                               atol=1e-9)
    assert cli.sliding_mode == api.sliding_mode


def test_the_boxs_payload_keeps_its_shape():
    """A box that varies the payload scales its rotary inertia with the mass (the same
    body, lighter or heavier): no arm of the box has inertia without mass, and the
    lightest arm is the arm without a payload, built directly."""
    import warnings

    from smartbeam.design.robust_models import rigid_inertia_range
    from smartbeam.design.uncertainty import apply_plant_values

    loaded = P.replace(tip_mass=0.2, tip_inertia=1e-4)
    box = arm_uncertainty(loaded)
    assert box.as_mapping()["tip_mass"] == (0.0, 0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "tip_inertia > 0 with tip_mass = 0" was one
        arms = [apply_plant_values(loaded, v) for v in box.vertices()]
        low, high = rigid_inertia_range(loaded, box)
        DesignRequirements().resolve(loaded)
    for arm in arms:
        assert arm.tip_inertia == pytest.approx(1e-4 * arm.tip_mass / 0.2, rel=1e-12, abs=0)
    assert {arm.tip_mass for arm in arms} == {0.0, 0.2}
    bare = P.replace(tip_mass=0.0, tip_inertia=0.0, hub_inertia=0.9 * P.hub_inertia)
    assert low == pytest.approx(FlexibleArm(bare, 1).rigid_inertia, rel=1e-12)
    # M_tt of the heaviest arm: the beam's, the hub's and the full payload, m L^2 + J
    heavy = FlexibleArm(loaded.replace(hub_inertia=1.1 * P.hub_inertia), 1).rigid_inertia
    assert high == pytest.approx(heavy, rel=1e-12)
    # a box that holds the rotary inertia sets it on its own
    own = apply_plant_values(loaded, {"tip_mass": 0.1, "tip_inertia": 3e-5})
    assert own.tip_inertia == 3e-5
    # an arm without a payload mass keeps its (warned-about) rotary inertia
    with pytest.warns(UserWarning, match="tip_inertia > 0 with tip_mass = 0"):
        odd = P.replace(tip_inertia=1e-4)
    with pytest.warns(UserWarning):
        assert apply_plant_values(odd, {"tip_mass": 0.0}).tip_inertia == 1e-4
