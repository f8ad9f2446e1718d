"""Command line: every command runs and prints what it promises; bad input gets a message."""

import json

import pytest

from smartbeam import ArmParameters, FlexibleArm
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


def test_model_bad_input(capsys):
    assert main(["model", "--modes", "0"]) == 2
    assert "n_modes must be an integer from 1 to 40" in capsys.readouterr().err
    assert main(["model", "--tip-mass", "-1"]) == 2
    assert "ArmParameters.tip_mass" in capsys.readouterr().err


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


def test_design_writes_json(tmp_path, capsys):
    out = tmp_path / "gains.json"
    assert main(["design", "--modes", "3", "--decay", "3", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert {"fast_feedback", "slow_observer", "fast_observer", "sliding_mode"} <= set(data)
    assert "closed-loop fast poles" in capsys.readouterr().out


def test_design_infeasible_says_what_to_relax(tmp_path, capsys):
    assert main(["design", "--decay", "50", "--v-max", "5", "--out",
                 str(tmp_path / "g.json")]) == 2
    assert "v_max" in capsys.readouterr().err


def test_paper_writes_figures_and_metrics(tmp_path, capsys):
    assert main(["paper", "--t-end", "3", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "with PZT" in out and "motor only" in out
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["settings"]["t_end"] == 3.0
    assert len(list(tmp_path.glob("fig*.png"))) == 7


def test_montecarlo_writes_resumable_study(tmp_path, capsys):
    args = ["montecarlo", "--runs", "4", "--chunk-size", "2", "--t-end", "2.5", "--no-progress",
            "--plant-modes", "6", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "4 runs, 0 diverged" in out
    assert (tmp_path / "summary.json").exists()
    chunks = sorted(tmp_path.glob("runs-*.jsonl"))
    assert len(chunks) == 2
    stamp = [c.stat().st_mtime_ns for c in chunks]
    assert main(args) == 0  # resumes: nothing re-run, chunk files untouched
    assert [c.stat().st_mtime_ns for c in chunks] == stamp


def test_compare_prints_table(tmp_path, capsys):
    assert main(["compare", "--controllers", "none", "pd", "--modulus-factors", "1.0",
                 "--t-end", "3", "--plant-modes", "6", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| pd |" in out and "| none |" in out
    assert (tmp_path / "comparison.json").exists()
