"""Robust analysis: checked against independent computations (numpy eigenvalues of the
loops rebuilt here, random sampling, simulations), never against pasted numbers."""

import json
import math

import numpy as np
import pytest

import smartbeam
from smartbeam import FlexibleArm, QuinticTrajectory, robust_analysis
from smartbeam.cli import main
from smartbeam.design.uncertainty import (
    UNCERTAIN_PARAMETERS,
    apply_plant_values,
    default_uncertainty,
    plant_values,
    uncertainty_box,
)
from smartbeam.studies import scenario
from smartbeam.studies.robust_figures import (
    plot_margin,
    plot_robust_decay,
    plot_vertex_poles,
    write_robust_figures,
)

BOX = {"tip_mass": (0.0, 0.5), "hub_inertia": (0.05, 0.5)}


@pytest.fixture(scope="module")
def loop(small_paper_loop):
    # without the hub-load compensation: BOX reaches hubs 2.6 times the design's inertia,
    # far outside its 10 % (where design_load_compensation would give none), and the
    # margin tests follow the flexible instability the analysis finds there
    return small_paper_loop.replace(load_compensation=False)


@pytest.fixture(scope="module")
def report(loop):
    return robust_analysis(loop, uncertainty=BOX, spillover_modes=(4, 6), maneuver=True)


def _decay(loop, values):
    """Slowest decay rate of the loop rebuilt at ``values``, from numpy eigenvalues of the
    discrete linearised closed loop (log z / dt)."""
    plant = FlexibleArm(apply_plant_values(loop.plant.params, values), loop.plant.n_modes)
    z = np.linalg.eigvals(loop.replace(plant=plant).linearized_system().A).astype(complex)
    return float(-np.log(np.max(np.abs(z))) / loop.dt)  # the largest |z| decays slowest


# ------------------------------------------------------------------ the box
def test_box_checks_name_the_entry():
    with pytest.raises(ValueError, match=r"uncertainty\['tip_mass'\].*low must not exceed"):
        uncertainty_box({"tip_mass": (0.3, 0.1)})
    with pytest.raises(ValueError, match="unknown parameter 'stiffness'"):
        uncertainty_box({"stiffness": (1.0, 2.0)})
    with pytest.raises(ValueError, match=r"uncertainty\['hub_inertia'\] must be a \(low, high\)"):
        uncertainty_box({"hub_inertia": 0.3})
    with pytest.raises(ValueError, match=r"uncertainty\['tip_mass'\].*tip_mass"):
        uncertainty_box({"tip_mass": (-0.1, 0.2)})  # ArmParameters names the field
    with pytest.raises(ValueError, match="finite"):
        uncertainty_box({"tip_mass": (0.0, math.inf)})
    with pytest.raises(ValueError, match="non-empty mapping"):
        uncertainty_box({})
    with pytest.raises(ValueError, match=r"--range\['x'\]|--range names"):
        uncertainty_box({"x": (0, 1)}, what="--range")


def test_box_geometry():
    box = uncertainty_box({**BOX, "youngs_modulus": (70e9, 70e9)})
    assert box.names == ("hub_inertia", "tip_mass", "youngs_modulus")
    assert box.free == (0, 1)
    assert len(box.vertices()) == 4  # the fixed entry adds no vertex
    for v in box.vertices() + box.sample(20, seed=3):
        assert box.contains(v)
        assert box.point(box.normalized(v)) == pytest.approx(v)
    scaled = box.scaled(2.0, plant_values())
    assert scaled.as_mapping()["tip_mass"] == pytest.approx((0.0, 1.0))
    assert scaled.as_mapping()["hub_inertia"] == pytest.approx((0.0, 0.9))
    assert set(default_uncertainty().names) == {"tip_mass", "hub_inertia", "youngs_modulus"}


def test_studies_apply_the_same_values():
    """Monte Carlo's apply_values is the design's apply_plant_values (one definition)."""
    p = smartbeam.ArmParameters.paper()
    values = {"hub_inertia": 0.2, "tip_mass": 0.1, "tip_inertia": 1e-3,
              "youngs_modulus": 70e9, "density": 2700.0, "d31": -100e-12,
              "permittivity": 1.4e-8, "modal_damping": 0.01, "sensor_noise": 0.1}
    assert scenario.apply_values(p, values) == apply_plant_values(p, values)
    assert set(UNCERTAIN_PARAMETERS) <= set(scenario.PARAMETERS)


# ---------------------------------------------------------------- the search
def test_worst_case_is_the_loop_at_those_values(loop, report):
    assert report.decay_upper_bound == pytest.approx(_decay(loop, report.worst_case),
                                                     rel=1e-9)
    assert report.nominal_decay == pytest.approx(_decay(loop, report.nominal), rel=1e-9)
    assert report.uncertainty.contains(report.worst_case)
    assert report.decay_lower_estimate <= report.decay_upper_bound
    assert report.decay_upper_bound <= min(r["decay"] for r in report.vertices) + 1e-12
    for row in report.vertices:  # the stored pole maps are the loops' own
        assert -np.max(np.real(row["poles"])) == pytest.approx(_decay(loop, row["values"]),
                                                                rel=1e-9)


@pytest.mark.parametrize("n", [pytest.param(120), pytest.param(500, marks=pytest.mark.slow)])
def test_random_sampling_does_not_beat_the_worst_case(loop, report, n):
    """Random points of the box (500 in the slow run): none decays more slowly than the
    worst case found, and none falls below the Lipschitz estimate of the lower bound
    (an estimate: here it holds)."""
    decays = np.array([_decay(loop, v) for v in report.uncertainty.sample(n, seed=12)])
    assert decays.min() >= report.decay_upper_bound - 1e-9
    assert decays.min() >= report.decay_lower_estimate


def test_destabilizing_values_destabilize_the_simulated_loop(loop, report):
    m = report.margin
    assert m["limited_by"] == "instability"
    assert 1.0 < m["lower"] <= m["upper"] < m["max_scale"]
    values = m["destabilizing"]
    assert m["destabilizing_decay"] < 0
    assert _decay(loop, values) == pytest.approx(m["destabilizing_decay"], rel=1e-9)
    # the destabilising point lies on the boundary of the box scaled by (about) the margin
    scaled = report.uncertainty.scaled(m["upper"] * 1.05, report.nominal)
    assert scaled.contains(values)
    # simulate: the loop at those values grows, the nominal one settles
    traj = QuinticTrajectory.paper()
    plant = FlexibleArm(apply_plant_values(loop.plant.params, values), loop.plant.n_modes)
    bad = loop.replace(plant=plant)
    t_end = traj.t_f + 4.0

    def growth(lp):
        try:
            resp = lp.simulate(traj, t_end)
        except smartbeam.SimulationDivergedError:
            return math.inf
        t, tip = resp.time, np.abs(resp.outputs["tip"])
        early = tip[(t > traj.t_f + 0.5) & (t <= traj.t_f + 1.5)].max()
        late = tip[t > t_end - 1.0].max()
        return late / early

    assert growth(bad) > 2.0
    assert growth(loop) < 0.5


def test_margin_bounds_are_consistent(loop, report):
    """Inside the box scaled to the margin's lower bound, random points are stable."""
    inner = report.uncertainty.scaled(report.margin["lower"] * 0.999, report.nominal)
    for v in inner.sample(40, seed=5):
        assert _decay(loop, v) > 0


def test_spillover_and_maneuver(loop, report):
    rows = {r["plant_modes"]: r for r in report.spillover}
    assert set(rows) == {4, 6}
    assert rows[4]["worst_case_decay"] == pytest.approx(report.decay_upper_bound, rel=1e-9)
    six = loop.replace(plant=FlexibleArm(apply_plant_values(loop.plant.params,
                                                            report.worst_case), 6))
    assert rows[6]["worst_case_decay"] == pytest.approx(
        -np.max(six.linearized_poles().real), rel=1e-9)
    # the nominal arm too: the search's own plant at 4 modes, rebuilt here with 6
    assert rows[4]["nominal_decay"] == pytest.approx(report.nominal_decay, rel=1e-9)
    six_nominal = loop.replace(plant=FlexibleArm(loop.plant.params, 6))
    assert rows[6]["nominal_decay"] == pytest.approx(
        -np.max(six_nominal.linearized_poles().real), rel=1e-9)
    man = report.maneuver
    traj = QuinticTrajectory.paper()
    resp = six.replace(plant=FlexibleArm(apply_plant_values(loop.plant.params,
                                                            report.worst_case), 4)
                       ).simulate(traj, man["t_end"])
    assert man["worst_case"]["peak_voltage_V"] == pytest.approx(
        np.max(np.abs(resp.outputs["v_pa"])), rel=1e-12)
    assert man["worst_case"]["peak_torque_Nm"] == pytest.approx(
        np.max(np.abs(resp.outputs["tau"])), rel=1e-12)
    # the nonlinear story at the worst case, recomputed from the run
    worst, out, t = man["worst_case"], resp.outputs, resp.time
    after = t >= traj.t_f
    outside = np.abs(out["sigma"]) >= loop.slow_law.boundary_layer
    assert worst["sigma_outside_after_tf_s"] == pytest.approx(
        np.count_nonzero(outside & after) * (t[1] - t[0]), rel=1e-12)
    assert worst["max_tracking_error_after_tf_rad"] == pytest.approx(
        np.max(np.abs(out["theta"] - out["theta_d"])[after]), rel=1e-12)
    inertia = worst["reaching_assumptions"]["inertia"]
    m_plant = FlexibleArm(apply_plant_values(loop.plant.params, report.worst_case), 4).M[0, 0]
    assert inertia["value"] == pytest.approx(abs(m_plant / loop.slow_law.inertia - 1))
    assert inertia["met"] == (inertia["value"] <= loop.slow_law.inertia_uncertainty)
    met = all(a["met"] for a in worst["reaching_assumptions"].values())
    assert (worst["reaching"] == "outside its scope") == (not met)
    assert "sigma outside the layer" in str(report)


def test_report_json_and_figures(report, tmp_path):
    data = json.loads(json.dumps(report.to_dict()))
    assert data["format"] == {"name": "smartbeam-robust", "version": 1}
    assert data["decay_upper_bound"] == report.decay_upper_bound
    assert "worst decay rate" in str(report)
    for fig in (plot_robust_decay(report), plot_vertex_poles(report), plot_margin(report)):
        assert fig.axes
    assert sorted(write_robust_figures(report, tmp_path)) == ["margin", "robust_decay",
                                                               "vertex_poles"]


def test_bad_arguments(loop):
    with pytest.raises(ValueError, match="budget"):
        robust_analysis(loop, uncertainty=BOX, budget=0)
    with pytest.raises(ValueError, match=r"uncertainty\['tip_mass'\]"):
        robust_analysis(loop, uncertainty={"tip_mass": (1.0, 0.0)})
    with pytest.raises(ValueError, match="plant_modes"):
        robust_analysis(loop, uncertainty=BOX, plant_modes=0)
    with pytest.raises(ValueError, match="spillover_modes"):
        robust_analysis(loop, uncertainty=BOX, spillover_modes=(-3,))


def test_cli_robust(tmp_path, capsys):
    out = tmp_path / "rob"
    code = main(["robust", "--out", str(out), "--range", "tip_mass=0,0.2", "--plant-modes",
                 "4", "--rate", "2000", "--budget", "10", "--spillover-modes", "4",
                 "--no-margin"])
    assert code == 0
    data = json.loads((out / "robust.json").read_text())
    assert data["uncertainty"] == {"tip_mass": [0.0, 0.2]}
    assert (out / "robust_decay.png").exists() and (out / "vertex_poles.png").exists()
    assert "worst decay rate" in capsys.readouterr().out
    assert main(["robust", "--out", str(out), "--range", "tip_mass=0;2"]) == 2
    assert "--range" in capsys.readouterr().err
    # the robust design of the box, with a relative range
    assert main(["robust", "--out", str(out), "--design", "robust", "--range",
                 "youngs_modulus=10%", "--plant-modes", "4", "--rate", "2000", "--budget", "6",
                 "--spillover-modes", "--no-margin"]) == 0
    data = json.loads((out / "robust.json").read_text())
    assert data["uncertainty"]["youngs_modulus"] == pytest.approx([0.9 * 76e9, 1.1 * 76e9])
    assert "robust design" in capsys.readouterr().out


def test_lower_value_is_called_an_estimate(report):
    """The Lipschitz value is an estimate (its slopes are measured, not bounded): the
    report says so, and the old name warns."""
    assert "estimate" in str(report)
    assert "decay_lower_estimate" in report.to_dict()
    with pytest.warns(FutureWarning, match="decay_lower_estimate"):
        assert report.decay_lower_bound == report.decay_lower_estimate
