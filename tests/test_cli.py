"""Command line: every command runs and prints what it promises; bad input gets a message."""

import json
import math

import numpy as np
import pytest

from smartbeam import ArmParameters, DesignSet, FlexibleArm, split
from smartbeam.cli import main


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for command in ("model", "analyze", "design", "paper"):
        assert command in out


def test_model_prints_parameters_and_frequencies(capsys):
    assert main(["model", "--modes", "4", "--hub-inertia", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "hub inertia" in out and "kg m^2" in out and "0.2" in out
    expected = FlexibleArm(ArmParameters.paper().replace(hub_inertia=0.2), 4)
    for f in expected.natural_frequencies():
        assert f"{f:.4f}" in out
    for f in expected.clamped_frequencies():
        assert f"{f:.4f}" in out


def test_modal_damping_flag_and_its_old_name(capsys):
    assert main(["model", "--modes", "2", "--modal-damping", "0.0123"]) == 0
    new = capsys.readouterr()
    assert "0.0123" in new.out and new.err == ""
    assert main(["model", "--modes", "2", "--damping", "0.0123"]) == 0
    old = capsys.readouterr()
    assert old.out == new.out
    warning = old.err.strip().splitlines()
    assert len(warning) == 1
    assert "--damping is deprecated" in warning[0] and "--modal-damping" in warning[0]
    with pytest.raises(SystemExit):
        main(["model", "--help"])
    text = capsys.readouterr().out
    assert "--modal-damping" in text and "--damping " not in text


def test_model_bad_input(capsys):
    assert main(["model", "--modes", "0"]) == 2
    assert "--modes must be an integer from 1 to 40" in capsys.readouterr().err
    assert main(["model", "--tip-mass", "-1"]) == 2
    assert "--tip-mass must be >= 0" in capsys.readouterr().err


def test_analyze_writes_figures(tmp_path, capsys):
    assert main(["analyze", "--modes", "3", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "verdict: the split holds" in out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["bode_tau_theta.png", "bode_tau_tip.png", "bode_vpa_vps.png",
                    "mode_shapes.png", "pole_zero.png"]
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob("*.png"))


def test_analyze_refuses_bandwidth_above_fast_mode(capsys):
    assert main(["analyze", "--bandwidth", "100"]) == 2
    assert "does not hold" in capsys.readouterr().err


DESIGN_FLAGS = {  # new flag, its deprecated alias, a value
    "--decay-rate": ("--decay", "3"),
    "--min-damping": ("--damping-ratio", "0.08"),
    "--slow-observer-decay-rate": ("--slow-observer-decay", "30"),
    "--fast-observer-decay-rate": ("--fast-observer-decay", "12"),
    "--modal-damping": ("--damping", "0.006"),
}


def test_design_writes_json(tmp_path, capsys):
    out = tmp_path / "gains.json"
    args = [arg for new, (_, value) in DESIGN_FLAGS.items() for arg in (new, value)]
    assert main(["design", "--modes", "3", *args, "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "closed-loop fast poles" in printed.out and printed.err.strip() == ""
    data = json.loads(out.read_text())
    assert data["format"] == {"name": "smartbeam-design", "version": 3}
    assert {"fast_feedback", "slow_observer", "fast_observer", "sliding_mode"} <= set(data)
    gains = DesignSet.from_file(out)
    # the flags reached the design: poles recomputed from the model with the given damping
    model = split(FlexibleArm(ArmParameters.paper().replace(modal_damping=0.006), 3))
    fast = model.fast
    b = np.asarray(fast.B)[:, [fast.find_input("v_pa")]]
    poles = np.linalg.eigvals(np.asarray(fast.A) - b @ gains.fast_feedback.gain)
    assert -poles.real.max() >= 3 * (1 - 1e-7)
    assert np.min(-poles.real / np.abs(poles)) >= 0.08 - 1e-7
    for part, rate in (("slow_observer", 30.0), ("fast_observer", 12.0)):
        assert -getattr(gains, part).error_poles.real.max() >= rate * (1 - 1e-7)


def test_design_old_flags_warn_once_each_and_give_the_same_gains(tmp_path, capsys):
    new_out, old_out = tmp_path / "new.json", tmp_path / "old.json"
    new_args = [arg for new, (_, value) in DESIGN_FLAGS.items() for arg in (new, value)]
    old_args = [arg for old, value in DESIGN_FLAGS.values() for arg in (old, value)]
    assert main(["design", "--modes", "2", *new_args, "--out", str(new_out)]) == 0
    capsys.readouterr()
    assert main(["design", "--modes", "2", *old_args, "--out", str(old_out)]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == len(DESIGN_FLAGS)
    for (new, (old, _)), line in zip(DESIGN_FLAGS.items(), lines, strict=True):
        assert f"{old} is deprecated, use {new}" in line
    a, b = DesignSet.from_file(new_out), DesignSet.from_file(old_out)
    for part in ("fast_feedback", "slow_observer", "fast_observer"):
        assert np.array_equal(getattr(a, part).gain, getattr(b, part).gain)
    assert a.sliding_mode == b.sliding_mode


def test_design_help_hides_the_old_flags(capsys):
    with pytest.raises(SystemExit):
        main(["design", "--help"])
    text = capsys.readouterr().out
    for new, (old, _) in DESIGN_FLAGS.items():
        assert new in text
        assert f"{old} " not in text and f"{old}\n" not in text


def test_design_infeasible_says_what_to_relax(tmp_path, capsys):
    assert main(["design", "--no-search", "--decay-rate", "50", "--v-max", "5", "--out",
                 str(tmp_path / "g.json")]) == 2
    assert "v_max" in capsys.readouterr().err


def test_paper_writes_figures_and_metrics(tmp_path, capsys):
    assert main(["paper", "--t-end", "3", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "with PZT" in out and "motor only" in out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["settings"]["t_end"] == 3.0
    # which engine simulated: in the summary's first line and in metrics.json
    assert metrics["engine"] in ("compiled", "numpy")
    assert f"engine {metrics['engine']}" in out.splitlines()[0]
    assert len(list(tmp_path.glob("fig*.png"))) == 7


def test_montecarlo_writes_resumable_study(tmp_path, capsys):
    args = ["montecarlo", "--runs", "4", "--chunk-size", "2", "--t-end", "2.5", "--no-progress",
            "--plant-modes", "6", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "4 runs, 0 diverged" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["engines"] and f"engine {summary['engines'][0]}" in out
    assert (tmp_path / "summary.json").exists()
    chunks = sorted(tmp_path.glob("runs-*.jsonl"))
    assert len(chunks) == 2
    stamp = [c.stat().st_mtime_ns for c in chunks]
    assert main(args) == 0  # resumes: nothing re-run, chunk files untouched
    assert [c.stat().st_mtime_ns for c in chunks] == stamp


def test_sweep_runs_the_grid_and_refuses_a_bad_one(tmp_path, capsys):
    from smartbeam.studies import read_study

    args = ["sweep", "--grid", "tip_mass=0,0.1", "--grid", "hub_inertia=0.1,0.2",
            "--t-end", "2.5", "--no-progress", "--plant-modes", "4", "--rate", "2000",
            "--out", str(tmp_path / "sw")]
    assert main(args) == 0
    assert "4 runs, 0 diverged" in capsys.readouterr().out
    res = read_study(tmp_path / "sw")
    # the full-factorial grid in itertools.product order of the names as given
    assert res.values("tip_mass").tolist() == [0.0, 0.0, 0.1, 0.1]
    assert res.values("hub_inertia").tolist() == [0.1, 0.2, 0.1, 0.2]
    heavier = res.metric("tip_peak_mm")
    assert heavier[2] > heavier[0]  # a payload deflects the tip more on the same maneuver
    for bad in (["--grid", "tip_mass=a"], ["--grid", "tip_mass=0", "--grid", "tip_mass=1"]):
        assert main(["sweep", *bad, "--out", str(tmp_path / "bad")]) == 2
        _one_error_line(capsys.readouterr().err, "sweep")
    assert not (tmp_path / "bad").exists()


def test_compare_prints_table(tmp_path, capsys):
    assert main(["compare", "--controllers", "none", "pd", "--modulus-factors", "1.0",
                 "--t-end", "3", "--plant-modes", "6", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| pd |" in out and "| none |" in out
    assert (tmp_path / "comparison.json").exists()


# ----------------------------------------------------------- arm files, gains, certificates
def _one_error_line(err, command):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"smartbeam {command}: error: ") and "Traceback" not in err
    return lines[0]


def _user_error_cases(tmp):
    arm = tmp / "arm.toml"
    ArmParameters.paper().to_file(arm)
    slip = tmp / "slip.toml"
    slip.write_text(arm.read_text().replace("thickness = 0.004", "thickness = 4"))
    imperial = tmp / "imperial.toml"
    imperial.write_text(arm.read_text().replace('units = "SI"', 'units = "inch"'))
    return [
        (["model", "--arm", str(tmp / "missing.toml")], "cannot read"),
        (["model", "--arm", str(slip)], "Beam.thickness"),
        (["analyze", "--arm", str(tmp / "arm.yaml")], ".toml or .json"),
        (["design", "--arm", str(imperial), "--out", str(tmp / "g.json")], "SI units"),
        # the direct design refuses the move (the default search relaxes the targets instead)
        (["design", "--no-search", "--theta-f-deg", "90", "--t-f", "1",
          "--out", str(tmp / "g.json")], "gentler maneuver"),
        (["paper", "--gains", str(tmp / "missing.json"), "--out", str(tmp / "p")],
         "cannot read"),
        (["paper", "--t-f", "0", "--out", str(tmp / "p")], "--t-f must be > 0"),
        (["paper", "--arm", str(arm), "--tip-mass", "-1", "--out", str(tmp / "p")],
         "--tip-mass must be >= 0"),
        (["montecarlo", "--arm", str(slip), "--out", str(tmp / "mc")], "Beam.thickness"),
        (["compare", "--modulus-factors", "-1", "--plant-modes", "4", "--rate", "2000",
          "--out", str(tmp / "c")], "--modulus-factors must be > 0"),
        (["export", "--rate", "300", "--plant-modes", "3", "--out", str(tmp / "c.json")],
         "sampling check"),
        (["init-arm", str(arm)], "--force"),
    ]


def test_every_user_error_is_one_line_and_status_2(tmp_path, capsys):
    for argv, needle in _user_error_cases(tmp_path):
        assert main(argv) == 2, argv
        line = _one_error_line(capsys.readouterr().err, argv[0])
        assert needle in line, (argv, line)


def test_paper_refuses_an_unstable_loop(tmp_path, capsys):
    from smartbeam import certify_loop, paper_loop

    cert = certify_loop(paper_loop(design_modes=4, certify="off"))
    assert cert.verdict == "unstable"
    assert main(["paper", "--modes", "4", "--t-end", "2.2", "--out", str(tmp_path)]) == 1
    line = _one_error_line(capsys.readouterr().err, "paper")
    assert f"slowest pole {cert.slowest_pole.real:+.4g}" in line
    assert f"plant mode {cert.mode}" in line and "--allow-unstable" in line
    assert "fewer or more design modes" in line and not (tmp_path / "metrics.json").exists()
    assert main(["paper", "--modes", "4", "--t-end", "2.2", "--allow-unstable", "--out",
                 str(tmp_path)]) == 0
    printed = capsys.readouterr()
    assert "warning: loop unstable" in printed.err and "loop unstable" in printed.out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["certificate"]["max_real_part_per_s"] == pytest.approx(cert.max_real_part)


def test_paper_warns_on_a_maneuver_beyond_its_design(tmp_path, capsys):
    assert main(["paper", "--theta-f-deg", "90", "--t-f", "1", "--plant-modes", "4", "--rate",
                 "2000", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("smartbeam paper: warning: maneuver 90 deg")
    # 6 x the design's peak acceleration: the 90-degree move within it takes sqrt(6 * 90/60) s
    assert f"t_f >= {2 * math.sqrt(90 / 60):.4g} s" in err[0]
    assert json.loads((tmp_path / "metrics.json").read_text())["settings"]["t_end"] == 4.0


def test_paper_reads_the_gains_of_design(tmp_path, capsys):
    gains = tmp_path / "gains.json"
    assert main(["design", "--modes", "2", "--theta-f-deg", "30", "--t-f", "2", "--plant-modes",
                 "4", "--rate", "2000", "--out", str(gains)]) == 0
    assert "sized for 30 deg in 2 s" in capsys.readouterr().out
    assert main(["paper", "--gains", str(gains), "--plant-modes", "4", "--rate", "2000",
                 "--out", str(tmp_path / "p")]) == 0
    printed = capsys.readouterr()
    assert "30 deg in 2 s, design model 2 modes" in printed.out \
        and printed.err.strip() == ""
    assert main(["paper", "--gains", str(gains), "--modes", "3", "--out", str(tmp_path)]) == 2
    assert "contradicts the gains file" in capsys.readouterr().err
    assert main(["paper", "--gains", str(gains), "--hub-inertia", "0.2", "--out",
                 str(tmp_path)]) == 2
    assert "designed for another arm" in capsys.readouterr().err


def test_design_recommends_modes(tmp_path, capsys):
    from smartbeam import recommend_design_modes

    rec = recommend_design_modes(candidates=(1, 2, 3), plant_modes=6, sample_rate=4000.0)
    out = tmp_path / "gains.json"
    assert main(["design", "--recommend-modes", "--max-modes", "3", "--plant-modes", "6",
                 "--rate", "4000", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"recommended: {rec.best} design modes" in text
    assert f"smartbeam design: {rec.best}-mode design model" in text
    assert DesignSet.from_file(out).fast_feedback.n_modes == rec.best


def test_cli_init_arm_writes_the_template(tmp_path, capsys):
    from smartbeam.model import arm_template

    path = tmp_path / "arm.toml"
    assert main(["init-arm", str(path)]) == 0
    assert path.read_text() == arm_template()
    assert "MEASURE" in capsys.readouterr().out
    assert main(["init-arm", str(path)]) == 2  # no overwrite without --force
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err
    assert main(["init-arm", "--force", str(path)]) == 0


def test_robust_reads_the_gains_of_design(tmp_path, capsys):
    gains = tmp_path / "gains.json"
    assert main(["design", "--modes", "2", "--plant-modes", "4", "--rate", "2000", "--out",
                 str(gains)]) == 0
    capsys.readouterr()
    out = tmp_path / "robust"
    assert main(["robust", "--gains", str(gains), "--range", "tip_mass=0,0.05", "--budget", "8",
                 "--spillover-modes", "6", "--no-margin", "--plant-modes", "4", "--rate", "2000",
                 "--out", str(out)]) == 0
    assert f"the design of {gains} (2-mode model)" in capsys.readouterr().out
    assert (out / "robust.json").exists()
    assert main(["robust", "--gains", str(gains), "--design", "robust", "--out", str(out)]) == 2
    assert "give one of them" in _one_error_line(capsys.readouterr().err, "robust")


@pytest.mark.parametrize("argv", [["model", "--modes", "three"], ["paper", "--no-such-option"],
                                  ["export", "--rate"], ["nonsense"]])
def test_usage_errors_are_one_line_and_status_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("smartbeam") and "error:" in err


def test_export_at_1_khz_when_the_loop_it_forms_is_certified(tmp_path, capsys):
    """Modes above the Nyquist frequency alias but the exact ZOH plant keeps them: a 1 kHz
    controller is exported when its loop with the 10-mode plant is certified stable."""
    from smartbeam import certify_loop, paper_loop
    from smartbeam.loop.export import read_controller

    assert certify_loop(paper_loop(sample_rate=1000.0, certify="off")).stable
    out = tmp_path / "ctl.json"
    assert main(["export", "--rate", "1000", "--out", str(out)]) == 0
    assert read_controller(out)["sample_rate"] == 1000.0


def test_model_prints_the_truncation_report(capsys):
    """The report's numbers are the package's truncation_report of the same arm."""
    from smartbeam import FlexibleArm, truncation_report

    assert main(["model", "--modes", "3"]) == 0
    out = capsys.readouterr().out
    expected = str(truncation_report(FlexibleArm(ArmParameters.paper(), 3)))
    assert expected.splitlines()[0] in out and expected.splitlines()[-1] in out


def test_design_v_max_above_the_arm_is_the_amplifier_the_file_flies(tmp_path, capsys):
    """--v-max above the arm's voltage_limit: the design, its certified loop and the file's
    arm use that amplifier, so a command flying the file clips at it; the arm file with the
    lower limit is another arm (refused by name)."""
    gains, arm = tmp_path / "g.json", tmp_path / "arm.toml"
    assert main(["init-arm", str(arm)]) == 0
    limit = ArmParameters.from_file(arm).voltage_limit
    v_max = 1.5 * limit
    assert main(["design", "--modes", "2", "--plant-modes", "4", "--rate", "2000",
                 "--v-max", f"{v_max:g}", "--arm", str(arm), "--out", str(gains)]) == 0
    assert f"above the arm's voltage_limit {limit:g} V" in capsys.readouterr().out
    design = DesignSet.from_file(gains)
    assert design.requirements.voltage_limit == pytest.approx(v_max)
    assert design.fast_feedback.voltage_limit == pytest.approx(v_max)
    exported = tmp_path / "c.json"
    assert main(["export", "--gains", str(gains), "--rate", "2000", "--plant-modes", "4",
                 "--out", str(exported)]) == 0
    capsys.readouterr()
    fast_channel = json.loads(exported.read_text())["fast_channel"]
    assert float(fast_channel["voltage_limit"]) == pytest.approx(v_max)
    assert main(["export", "--gains", str(gains), "--arm", str(arm), "--rate", "2000",
                 "--plant-modes", "4", "--out", str(tmp_path / "d.json")]) == 2
    assert "another arm" in capsys.readouterr().err
