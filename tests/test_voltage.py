"""Voltage certificates: the exact peaks against python-control simulations of the same
closed fast loop, and the default design's voltage budget over payload and hub inertia."""

import control
import numpy as np
import pytest

import smartbeam
from smartbeam import ArmParameters, FlexibleArm, QuinticTrajectory, split
from smartbeam.design.voltage import maneuver_peak, vertex_peak

P = ArmParameters.paper()


def _fast_loop(model, design):
    a = np.asarray(model.fast.A) - np.asarray(model.fast.B)[:, [0]] @ design.gain
    return a, design.gain


@pytest.fixture(scope="module")
def nominal():
    model = split(FlexibleArm(P, 3))
    return model, smartbeam.default_design(model).fast_feedback


def test_vertex_peak_is_the_simulated_peak(nominal):
    model, fast = nominal
    a, k = _fast_loop(model, fast)
    out = vertex_peak(a, k, fast.initial_set, fast.X)
    sys = control.ss(a, np.zeros((a.shape[0], 1)), -k, 0)
    t = np.linspace(0.0, 8.0, 160_001)
    sim = max(np.max(np.abs(control.initial_response(sys, t, v).outputs))
              for v in fast.initial_set.T)
    assert sim <= out["peak"] <= 1.01 * sim  # the issue asks for 1.5x
    assert fast.achieved["peak_voltage"] == pytest.approx(out["peak"], rel=1e-9)
    # the peak over the set is at a vertex: interior initial states stay below it
    rng = np.random.default_rng(4)
    for w in rng.uniform(-1.0, 1.0, 6):
        x0 = 0.5 * ((1 + w) * fast.initial_set[:, 0] + (1 - w) * fast.initial_set[:, 1])
        assert np.max(np.abs(control.initial_response(sys, t, x0).outputs)) <= out["peak"]
    # and the invariant-ellipsoid bound is looser
    assert fast.achieved["peak_voltage_bound"] > out["peak"]


def test_maneuver_peak_is_the_simulated_peak(nominal):
    model, fast = nominal
    a, k = _fast_loop(model, fast)
    traj = QuinticTrajectory.paper()
    e = np.r_[-model.quasi_steady_gain, np.zeros(model.n_modes)]
    out = maneuver_peak(a, k, e, fast.X, traj, model.slow_inertia)
    t = np.linspace(0.0, 8.0, 400_001)
    sys = control.ss(a, e[:, None], -k, 0)
    sim = np.max(np.abs(control.forced_response(sys, t, model.slow_inertia * traj.jerk(t))
                        .outputs))
    assert sim * (1 - 1e-4) <= out["peak"] <= 1.01 * sim
    assert fast.achieved["maneuver_peak_voltage"] == pytest.approx(out["peak"], rel=1e-9)


@pytest.mark.filterwarnings("ignore::smartbeam.exceptions.SeparationWarning")
@pytest.mark.parametrize("values", [{"tip_mass": 0.2}, {"hub_inertia": 0.05},
                                    {"hub_inertia": 1.0}])
def test_default_design_is_feasible_at_200_V(values):
    """The issue's budget: the default design at 200 V for a 0.2 kg payload and hub
    inertias of 0.05 to 1 kg m^2 (the ellipsoid bound alone rejects the payload and
    the 1 kg m^2 hub)."""
    params = P.replace(**values)
    model = split(FlexibleArm(params, 3))
    fast = smartbeam.default_design(model).fast_feedback
    ach = fast.achieved
    assert ach["voltage_certificate"] in ("ellipsoid", "vertex_peak", "maneuver_peak")
    key = {"ellipsoid": "peak_voltage_bound", "vertex_peak": "peak_voltage",
           "maneuver_peak": "maneuver_peak_voltage"}[ach["voltage_certificate"]]
    assert ach[key] <= 200.0
    assert ach["decay_rate"] >= 4.0 * (1 - 1e-6) and ach["min_damping"] >= 0.1 - 1e-6
    if values != {"hub_inertia": 0.05}:
        with pytest.raises(smartbeam.DesignInfeasibleError):
            smartbeam.design_fast_feedback(model, decay_rate=4.0, min_damping=0.1, v_max=200.0,
                                           voltage_bound="ellipsoid")


def test_no_certificate_names_v_max_and_its_fix_works(nominal):
    model, _ = nominal
    with pytest.raises(smartbeam.DesignInfeasibleError) as info:
        smartbeam.design_fast_feedback(model, decay_rate=4.0, min_damping=0.1, v_max=5.0)
    err = info.value
    assert err.requirement == "v_max" and "certified" in str(err)
    suggested = 1.02 * err.relaxations["v_max"]  # the boundary, and the message's 2 % beyond
    assert f"raise v_max to at least {suggested:.4g} V" in str(err)
    fixed = smartbeam.design_fast_feedback(model, decay_rate=4.0, min_damping=0.1,
                                           v_max=suggested)
    assert fixed.achieved["voltage_certificate"] == "maneuver_peak"
    assert fixed.achieved["maneuver_peak_voltage"] <= suggested
    with pytest.raises(ValueError, match="voltage_bound"):
        smartbeam.design_fast_feedback(model, decay_rate=1.0, voltage_bound="exact")
