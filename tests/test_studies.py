"""Uncertainty studies: reproducibility, chunking/executor independence, resumability."""

import concurrent.futures
import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from smartbeam import FlexibleArm, split
from smartbeam.design import default_design
from smartbeam.loop.metrics import METRIC_NAMES
from smartbeam.model.parameters import ArmParameters
from smartbeam.studies import (
    DEFAULT_DISTRIBUTIONS,
    Normal,
    StudyResult,
    Uniform,
    monte_carlo,
    nominal_values,
    plot_histograms,
    plot_metric_vs_parameter,
    plot_tip_envelope,
    summarize,
    sweep,
)

FAST = dict(plant_modes=4, sample_rate=2000.0, t_end=2.6)
DISTS = {"hub_inertia": Uniform(0.08, 0.12), "tip_mass": Uniform(0.0, 0.05),
         "sensor_noise": Uniform(0.0, 0.01), "disturbance_torque": Uniform(-0.05, 0.05)}


@pytest.fixture(scope="module")
def design():
    return default_design(split(FlexibleArm(ArmParameters.paper(), 3)))


@pytest.fixture(scope="module")
def reference(design):
    return monte_carlo(4, distributions=DISTS, seed=5, chunk_size=4, design=design, **FAST)


def _metrics(res):
    return np.array([[res.metric(m)[i] for m in METRIC_NAMES] for i in range(len(res))])


def _same(a, b):
    assert [r["parameters"] for r in a.records] == [r["parameters"] for r in b.records]
    assert [r["seed"] for r in a.records] == [r["seed"] for r in b.records]
    np.testing.assert_allclose(_metrics(a), _metrics(b), rtol=1e-9, atol=1e-12, equal_nan=True)


def test_reproducible_from_seed_and_independent_of_chunking(reference, design):
    again = monte_carlo(4, distributions=DISTS, seed=5, chunk_size=1, design=design, **FAST)
    _same(reference, again)
    other = monte_carlo(2, distributions=DISTS, seed=6, design=design, **FAST)
    assert other.records[0]["parameters"] != reference.records[0]["parameters"]
    # a longer study with the same seed starts with the same runs
    longer = monte_carlo(5, distributions=DISTS, seed=5, chunk_size=3, design=design, **FAST)
    assert [r["parameters"] for r in longer.records[:4]] == \
        [r["parameters"] for r in reference.records]


def test_process_pool_executor_gives_the_same_runs(reference, design):
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        res = monte_carlo(4, distributions=DISTS, seed=5, chunk_size=2, design=design,
                          executor=pool, **FAST)
    _same(reference, res)


def test_default_process_executor(reference, design):
    res = monte_carlo(4, distributions=DISTS, seed=5, chunk_size=2, design=design,
                      executor="process", jobs=2, **FAST)
    _same(reference, res)


def test_results_are_incremental_and_resumable(reference, design, tmp_path):
    calls = []

    class Stop(Exception):
        pass

    def interrupt(done, total):
        calls.append(done)
        if done >= 2:
            raise Stop  # as if the user pressed Ctrl-C after the first chunk

    kwargs = dict(distributions=DISTS, seed=5, chunk_size=2, design=design, out=tmp_path,
                  **FAST)
    with pytest.raises(Stop):
        monte_carlo(4, progress=interrupt, **kwargs)
    assert len(list(tmp_path.glob("runs-*.jsonl"))) == 1
    partial = StudyResult.load(tmp_path)
    assert [r["index"] for r in partial.records] == [0, 1]

    seen = []
    res = monte_carlo(4, progress=lambda d, n: seen.append((d, n)), **kwargs)
    assert seen == [(2, 4), (4, 4)]  # the first chunk was skipped
    _same(reference, res)
    assert (tmp_path / "summary.json").exists()
    _same(res, StudyResult.load(tmp_path))
    # a finished study is not run again
    seen.clear()
    monte_carlo(4, progress=lambda d, n: seen.append(d), **kwargs)
    assert seen == [4]
    with pytest.raises(ValueError, match="different study"):
        monte_carlo(4, **{**kwargs, "seed": 9})


def test_json_lines_are_strict_json(tmp_path, design):
    monte_carlo(2, distributions={"tip_mass": Uniform(0.0, 0.01)}, design=design,
                out=tmp_path, **FAST)
    for path in tmp_path.glob("runs-*.jsonl"):
        for line in path.read_text().splitlines():
            json.loads(line, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))


def test_sweep_grid_order_traces_and_figures(design):
    res = sweep({"tip_mass": [0.0, 0.1], "disturbance_torque": [0.0, 0.05]}, design=design,
                traces=True, trace_rate=50.0, **FAST)
    assert [tuple(r["parameters"].values()) for r in res.records] == \
        [(0.0, 0.0), (0.0, 0.05), (0.1, 0.0), (0.1, 0.05)]
    assert res.tip_traces.shape == (4, res.trace_time.size)
    assert res.trace_time[1] == pytest.approx(0.02)
    # a heavier payload swings the tip more during the maneuver
    peak = res.metric("tip_peak_mm")
    assert peak[2] > peak[0]
    assert isinstance(plot_tip_envelope(res), Figure)
    assert isinstance(plot_histograms(res, ["tip_peak_mm", "peak_torque_Nm"]), Figure)
    fig = plot_metric_vs_parameter(res, "tip_peak_mm", "tip_mass")
    lines = fig.axes[0].get_lines()
    assert len(lines) == 2 and np.allclose(lines[0].get_ydata(), peak[[0, 2]])


def test_failed_draws_are_recorded_not_fatal(design):
    """A distribution that straddles the valid range: the invalid draws fail one run each."""
    res = monte_carlo(6, distributions={"tip_mass": Uniform(-0.1, 0.1)}, design=design,
                      seed=2, **FAST)
    failed = res.failed
    assert failed.any() and not failed.all()
    bad = int(np.nonzero(failed)[0][0])
    assert "tip_mass" in res.records[bad]["error"]
    assert np.isnan(res.metric("tip_peak_mm")[bad])
    assert summarize(res)["n_failed"] == int(failed.sum())


@pytest.mark.parametrize(("call", "match"), [
    (lambda d: sweep({"hub_inertia": [0.1, -1.0]}, design=d, **FAST), "grid.*hub_inertia"),
    (lambda d: monte_carlo(2, fixed={"sensor_noise": -1.0}, design=d, **FAST), "fixed"),
    (lambda d: monte_carlo(2, fixed={"boundary_layer": 0.0}, design=d, **FAST),
     "boundary_layer"),
    (lambda d: monte_carlo(2, distributions={"modal_damping": Uniform(1.5, 2.0)}, design=d,
                           **FAST), "every draw would fail"),
])
def test_settings_invalid_for_every_run_raise_up_front(design, call, match):
    with pytest.raises(ValueError, match=match):
        call(design)


def test_resume_refuses_run_files_without_study_json(design, tmp_path):
    monte_carlo(2, distributions={"hub_inertia": Uniform(0.09, 0.11)}, design=design,
                chunk_size=1, out=tmp_path, **FAST)
    (tmp_path / "study.json").unlink()
    with pytest.raises(ValueError, match="no study.json"):
        monte_carlo(2, distributions={"hub_inertia": Uniform(0.09, 0.11)}, design=design,
                    chunk_size=1, out=tmp_path, seed=5, **FAST)


def test_summary_statistics():
    recs = []
    for i, v in enumerate([1.0, 2.0, 3.0, float("inf")]):
        recs.append({"index": i, "parameters": {"tip_mass": 0.01 * i}, "seed": 0,
                     "diverged": False, "diverged_at": None,
                     "metrics": {m: (v if m == "tip_settling_time_s" else 0.5)
                                 for m in METRIC_NAMES}})
    res = StudyResult(recs)
    s = summarize(res)["metrics"]["tip_settling_time_s"]
    assert s["n"] == 3 and s["n_nonfinite"] == 1
    assert s["mean"] == 2.0 and s["std"] == 1.0 and s["p50"] == 2.0
    assert s["min"] == 1.0 and s["max"] == 3.0


def test_distributions_and_names():
    rng = np.random.default_rng(1)
    x = [Normal(0.0, 1.0, low=-0.5, high=0.5).sample(rng) for _ in range(200)]
    assert max(np.abs(x)) <= 0.5
    with pytest.raises(ValueError, match="low <= high"):
        Uniform(2.0, 1.0)
    with pytest.raises(ValueError, match="std"):
        Normal(0.0, -1.0)
    with pytest.raises(ValueError, match="unknown parameter 'stiffness'"):
        monte_carlo(1, distributions={"stiffness": Uniform(0, 1)})
    with pytest.raises(ValueError, match="n_runs"):
        monte_carlo(0)
    with pytest.raises(ValueError, match="executor"):
        monte_carlo(1, distributions={"tip_mass": Uniform(0, 0.01)}, executor="threads",
                    **FAST)
    assert set(DEFAULT_DISTRIBUTIONS) <= set(nominal_values())


def test_sliding_mode_bound_holds_within_the_design_assumptions(design):
    from smartbeam.studies import plot_sliding_mode_study, sliding_mode_study

    study = sliding_mode_study(boundary_factors=(0.5, 1.0, 2.0), tip_masses=(0.0, 0.02, 0.3),
                               hub_inertias=(0.08,), disturbances=(0.05, 0.3), design=design,
                               **FAST)
    d = study.design
    assert d["tracking_error_bound"] == pytest.approx(d["boundary_layer"] / d["slope"])
    for row in study.rows:
        if row["within_assumptions"]:
            # the layer is never left, so |e| <= alpha / lambda
            assert row["bound_holds"] and row["max_sigma_over_alpha"] < 1, row
    bl = study.sweep("boundary_layer")
    assert np.all(np.diff(bl["max_error_rad"]) > 0)  # wider layer, larger error ...
    assert np.all(bl["max_error_rad"] < bl["bound_rad"])  # ... within the wider bound
    inertia = study.sweep("inertia")
    heavy = inertia["value"] == 0.3  # +100 % inertia, ten times the design's delta
    assert inertia["relative_inertia_error"][heavy][0] > 10 * d["inertia_uncertainty"]
    assert not inertia["bound_holds"][heavy][0]
    dist = study.sweep("disturbance")
    # above the switching gain k the law cannot hold the layer: the bound fails
    assert dist["value"][1] > d["switching_gain"] and not dist["bound_holds"][1]
    assert isinstance(plot_sliding_mode_study(study), Figure)


def test_design_digest_ignores_solver_timings():
    """A resumed study recomputes the default design: only the gains may count."""
    from smartbeam.studies.montecarlo import _design_digest

    model = split(FlexibleArm(ArmParameters.paper(), 3))
    assert _design_digest(default_design(model)) == _design_digest(default_design(model))
