"""Uncertainty studies: reproducibility, chunking/executor independence, resumability."""

import concurrent.futures
import dataclasses
import json

import numpy as np
import pytest
from matplotlib.figure import Figure

from smartbeam import FlexibleArm, split
from smartbeam.design import DesignRequirements, default_design, design_all
from smartbeam.exceptions import FileFormatError
from smartbeam.loop.metrics import METRIC_NAMES
from smartbeam.model.parameters import ArmParameters
from smartbeam.studies import (
    DEFAULT_DISTRIBUTIONS,
    Normal,
    StudyResult,
    Uniform,
    design_digest,
    monte_carlo,
    nominal_values,
    plot_histograms,
    plot_metric_vs_parameter,
    plot_sliding_mode_study,
    plot_tip_envelope,
    read_study,
    sliding_mode_study,
    summarize,
    sweep,
    write_study_figures,
)
from smartbeam.studies.executors import open_executor
from smartbeam.studies.runner import STUDY_FORMAT
from smartbeam.studies.scenario import distribution_from_dict

FAST = dict(plant_modes=4, sample_rate=2000.0, t_end=2.6)
DISTS = {"hub_inertia": Uniform(0.08, 0.12), "tip_mass": Uniform(0.0, 0.05),
         "sensor_noise": Uniform(0.0, 0.01), "disturbance_torque": Uniform(-0.05, 0.05)}


@pytest.fixture(scope="module")
def design():  # the paper case's design (its 10 % inertia and 0.05 N m assumptions)
    return design_all(split(FlexibleArm(ArmParameters.paper(), 3)), DesignRequirements.paper())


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
    partial = read_study(tmp_path)
    assert [r["index"] for r in partial.records] == [0, 1]

    seen = []
    res = monte_carlo(4, progress=lambda d, n: seen.append((d, n)), **kwargs)
    assert seen == [(2, 4), (4, 4)]  # the first chunk was skipped
    _same(reference, res)
    assert (tmp_path / "summary.json").exists()
    _same(res, read_study(tmp_path))
    # a finished study is not run again
    seen.clear()
    monte_carlo(4, progress=lambda d, n: seen.append(d), **kwargs)
    assert seen == [4]
    with pytest.raises(ValueError, match="different study"):
        monte_carlo(4, **{**kwargs, "seed": 9})


def _strict(text):
    return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))


def test_json_lines_are_strict_json(tmp_path, design):
    monte_carlo(2, distributions={"tip_mass": Uniform(0.0, 0.01)}, design=design,
                out=tmp_path, **FAST)
    for path in tmp_path.glob("runs-*.jsonl"):
        for line in path.read_text().splitlines():
            _strict(line)


def test_every_study_file_carries_the_format_and_nan_survives(tmp_path, design):
    """study.json, summary.json and every chunk header name the format; a failed run's
    NaN metrics are written as "nan" (not null) and read back as NaN."""
    res = monte_carlo(4, distributions={"tip_mass": Uniform(-0.1, 0.1)}, design=design, seed=2,
                      chunk_size=2, out=tmp_path, **FAST)
    assert res.failed.any()
    expected = {"name": "smartbeam-study", "version": 3}
    assert STUDY_FORMAT == expected
    for name in ("study.json", "summary.json"):
        assert _strict((tmp_path / name).read_text())["format"] == expected, name
    lines = {}
    for path in sorted(tmp_path.glob("runs-*.jsonl")):
        header, *runs = [_strict(line) for line in path.read_text().splitlines()]
        assert header["format"] == expected
        assert header["runs"] == [runs[0]["index"], runs[-1]["index"]]
        lines.update({r["index"]: r for r in runs})
    bad = int(np.nonzero(res.failed)[0][0])
    assert set(lines[bad]["metrics"].values()) == {"nan"}
    loaded = read_study(tmp_path)
    assert np.isnan(loaded.metric("tip_peak_mm")[bad])
    _same(res, loaded)
    # the summary on disk is the summary of the runs
    on_disk = _strict((tmp_path / "summary.json").read_text())
    assert on_disk["n_failed"] == int(res.failed.sum())
    assert on_disk["metrics"]["tip_peak_mm"]["max"] == np.nanmax(res.metric("tip_peak_mm"))


def _previous_release_folder(folder):
    """A study folder as the previous release wrote it: study.json with "format": 1 and
    chunk files without a header, NaN written as null."""
    folder.mkdir()
    (folder / "study.json").write_text(json.dumps({"kind": "monte_carlo", "format": 1,
                                                   "seed": 0, "n_runs": 1}))
    run = {"index": 0, "parameters": {"tip_mass": -0.01}, "seed": 1, "error": "bad",
           "diverged": False, "diverged_at": None,
           "metrics": dict.fromkeys(METRIC_NAMES, None)}
    (folder / "runs-0000000-0000000.jsonl").write_text(json.dumps(run) + "\n")
    return {p.name: p.read_bytes() for p in folder.iterdir()}


def test_a_previous_release_folder_is_refused_not_resumed(tmp_path, design):
    folder = tmp_path / "old"
    before = _previous_release_folder(folder)
    with pytest.raises(FileFormatError, match=r"study.json.*previous.*start a new folder"):
        read_study(folder)
    with pytest.raises(FileFormatError, match=r"study.json.*previous.*start a new folder"):
        monte_carlo(1, distributions={"tip_mass": Uniform(0.0, 0.01)}, design=design,
                    out=folder, **FAST)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before  # left untouched


def test_study_files_of_another_format_are_refused_naming_the_file(tmp_path, design):
    kwargs = dict(distributions={"tip_mass": Uniform(0.0, 0.01)}, design=design, chunk_size=1,
                  out=tmp_path, **FAST)
    monte_carlo(2, **kwargs)
    info = json.loads((tmp_path / "study.json").read_text())
    (tmp_path / "study.json").write_text(json.dumps({**info, "format": {
        "name": "smartbeam-study", "version": 99}}))
    with pytest.raises(FileFormatError, match=r"study.json has .* version 99"):
        read_study(tmp_path)
    (tmp_path / "study.json").write_text(json.dumps({**info, "format": {
        "name": "smartbeam-comparison", "version": 2}}))
    with pytest.raises(FileFormatError, match="study.json is not a 'smartbeam-study'"):
        monte_carlo(2, **kwargs)
    (tmp_path / "study.json").write_text(json.dumps(info))
    chunk = sorted(tmp_path.glob("runs-*.jsonl"))[1]
    chunk.write_text("\n".join(chunk.read_text().splitlines()[1:]) + "\n")  # no header
    with pytest.raises(FileFormatError, match=chunk.name):
        monte_carlo(2, **kwargs)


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


@pytest.mark.slow  # a process pool's start-up (figures of the serial study: tested)
def test_figures_drawn_in_a_process_pool_are_the_same_files(design, tmp_path):
    """write_study_figures(executor=) shares the figures out among the workers: the same
    names and the same PNG bytes as drawn here."""
    res = sweep({"tip_mass": [0.0, 0.1], "hub_inertia": [0.1, 0.2]}, design=design,
                traces=True, trace_rate=50.0, **FAST)
    here = write_study_figures(res, tmp_path / "here")
    with open_executor("process", 2) as pool:
        there = write_study_figures(res, tmp_path / "pool", executor=pool)
    assert list(there) == list(here) == [
        "tip_envelope", "histograms", "tip_rms_after_tf_mm_vs_tip_mass",
        "tip_rms_after_tf_mm_vs_hub_inertia"]
    for name, path in here.items():
        assert there[name].read_bytes() == path.read_bytes(), name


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
    params = ArmParameters.paper()
    factors, tips, hubs, torques = (0.5, 1.0, 2.0), (0.0, 0.02, 0.3), (0.08,), (0.05, 0.3)
    study = sliding_mode_study(boundary_factors=factors, tip_masses=tips, hub_inertias=hubs,
                               disturbances=torques, design=design, **FAST)
    d = study.design
    assert d["tracking_error_bound"] == pytest.approx(d["boundary_layer"] / d["slope"])
    # which rows the design's assumptions cover, from the inputs: a payload m at the tip
    # adds m L^2 to the rigid inertia, a hub inertia its change; M0 is the design model's
    m0 = split(FlexibleArm(params, 3)).slow_inertia
    length = params.beam.length
    error = ([0.0] * len(factors) + [(m - params.tip_mass) * length**2 / m0 for m in tips]
             + [(h - params.hub_inertia) / m0 for h in hubs] + [0.0] * len(torques))
    torque = [0.0] * (len(factors) + len(tips) + len(hubs)) + list(torques)
    np.testing.assert_allclose([r["relative_inertia_error"] for r in study.rows], error,
                               atol=1e-12)
    assert [r["disturbance_Nm"] for r in study.rows] == torque
    within = [abs(e) <= d["inertia_uncertainty"] and abs(t) <= d["disturbance_bound"] * (1 + 1e-9)
              for e, t in zip(error, torque, strict=True)]
    assert [r["within_assumptions"] for r in study.rows] == within
    # the three boundary layers, payloads 0 and 20 g and hub 0.08 (|error| < 7 %, delta is
    # 10 %) and the disturbance at the design's bound D = 0.05 N m; not 300 g nor 0.3 N m
    assert d["inertia_uncertainty"] == 0.1 and d["disturbance_bound"] == 0.05
    assert sum(within) == 3 + 2 + 1 + 1
    for row in (r for r, w in zip(study.rows, within, strict=True) if w):
        # the layer is never left, so |e| <= alpha / lambda
        assert row["bound_holds"] and row["max_sigma_over_alpha"] < 1, row
        assert row["max_error_rad"] <= row["bound_rad"], row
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
    model = split(FlexibleArm(ArmParameters.paper(), 3))
    first, again = default_design(model), default_design(model)
    a, b = first.to_dict(), again.to_dict()
    timings = [k for k in a if isinstance(a[k], dict) and "solver_report" in a[k]]
    assert timings and any(a[k]["solver_report"] != b[k]["solver_report"] for k in timings)
    assert all(np.array_equal(x.gain, y.gain) for x, y in (
        (first.fast_feedback, again.fast_feedback), (first.slow_observer, again.slow_observer),
        (first.fast_observer, again.fast_observer)))
    assert design_digest(first) == design_digest(again)
    other = design_all(model, decay_rate=2.0)
    assert not np.array_equal(other.fast_feedback.gain, first.fast_feedback.gain)
    assert design_digest(other) != design_digest(first)


def test_resume_recomputes_the_default_design_and_refuses_another(tmp_path):
    kwargs = dict(distributions={"tip_mass": Uniform(0.0, 0.01)}, chunk_size=1, out=tmp_path,
                  **FAST)
    monte_carlo(1, **kwargs)  # the default design, computed here ...
    seen = []
    monte_carlo(2, progress=lambda d, n: seen.append(d), **kwargs)  # ... and again: resumes
    assert seen == [1, 2]
    model = split(FlexibleArm(ArmParameters.paper(), 3))
    # (another design; its requirements allow sigma another settling time too)
    with pytest.raises(ValueError, match=r"different study \(differs in \['design'"):
        monte_carlo(2, design=design_all(model, decay_rate=2.0), **kwargs)


def test_distributions_round_trip_through_the_study_file(tmp_path, design):
    dists = {"density": Normal(2840.0, 50.0, low=0.0), "tip_mass": Uniform(0.0, 0.01)}
    monte_carlo(1, distributions=dists, design=design, out=tmp_path, **FAST)
    info = read_study(tmp_path).info
    assert {k: distribution_from_dict(v) for k, v in info["distributions"].items()} == dists
    assert info["params"]["beam"] == dataclasses.asdict(ArmParameters.paper().beam)


def test_runs_with_the_same_plant_share_it(design, monkeypatch):
    """A sweep over the sensor noise builds its one plant once, and gives the numbers of
    runs that build their own."""
    import smartbeam.studies.runner as runner

    built = []

    def counting(params, n_modes):
        built.append(params)
        return FlexibleArm(params, n_modes)

    monkeypatch.setattr(runner, "FlexibleArm", counting)
    grid = {"sensor_noise": [0.0, 0.005, 0.01]}
    shared = sweep(grid, design=design, **FAST)
    assert len(built) == 1
    monkeypatch.setattr(runner, "_shared_key", lambda *args: None)
    own = sweep(grid, design=design, **FAST)
    assert len(built) == 4
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(shared.metric(name), own.metric(name), err_msg=name)
    assert shared.metric("tip_peak_mm")[0] != shared.metric("tip_peak_mm")[2]  # the noise


def test_plants_built_together_give_the_runs_of_plants_built_alone(reference, design,
                                                                   monkeypatch):
    """A batch's drawn plants are built together (FlexibleArm.many): the runs equal those
    of plants built one by one, to round-off (carried through the closed loop: about 1e-10
    of the late, small metrics, 1e-12 of the others)."""
    import smartbeam.studies.runner as runner

    together = []
    many = FlexibleArm.many

    def counting(params_seq, n_modes):
        together.append(len(params_seq))
        return many(params_seq, n_modes)

    monkeypatch.setattr(FlexibleArm, "many", counting)
    again = monte_carlo(4, distributions=DISTS, seed=5, chunk_size=4, design=design, **FAST)
    assert together == [4]
    monkeypatch.setattr(runner, "_batch_plants", lambda params, n: [None] * len(params))
    alone = monte_carlo(4, distributions=DISTS, seed=5, chunk_size=4, design=design, **FAST)
    assert together == [4]
    np.testing.assert_array_equal(_metrics(again), _metrics(reference))
    np.testing.assert_allclose(_metrics(again), _metrics(alone), rtol=1e-9, atol=1e-14,
                               equal_nan=True)
