"""Command line of smartbeam: ``smartbeam {model,analyze,design,paper} ...``.

This is the only place in the package that prints. Renamed options keep their old
spelling for one release as hidden aliases that print one warning line to stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from . import _json
from .design import DEFAULT_REQUIREMENTS
from .exceptions import SmartbeamError
from .model import ArmParameters, FlexibleArm
from .model.shapes import MAX_MODES

__all__ = ["main"]


class _DeprecatedAlias(argparse.Action):
    """A renamed option's old spelling: stores into the new option's dest and warns once."""

    def __init__(self, option_strings, dest, *, new_option, **kwargs):
        kwargs.setdefault("default", argparse.SUPPRESS)
        kwargs.setdefault("help", argparse.SUPPRESS)
        super().__init__(option_strings, dest, **kwargs)
        self.new_option = new_option

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stderr.write(f"{parser.prog}: warning: {option_string} is deprecated, use "
                         f"{self.new_option} (the old name will be removed in the next release)\n")
        setattr(namespace, self.dest, values)


def _add_renamed(parser, new, old, **kwargs):
    """Add option ``new`` and its deprecated hidden alias ``old`` (same dest and type)."""
    action = parser.add_argument(new, **kwargs)
    parser.add_argument(old, dest=action.dest, type=kwargs.get("type"),
                        metavar=kwargs.get("metavar"), action=_DeprecatedAlias, new_option=new)
    return action


def _add_arm_options(parser, default_modes=6):
    group = parser.add_argument_group("arm (defaults: ArmParameters.paper())")
    group.add_argument("--modes", type=int, default=default_modes,
                       help=f"number of assumed modes, 1 to {MAX_MODES} (default {default_modes})")
    group.add_argument("--hub-inertia", type=float, default=None, metavar="I",
                       help="hub inertia [kg m^2] (default 0.1)")
    group.add_argument("--tip-mass", type=float, default=None, metavar="M",
                       help="tip payload [kg] (default 0)")
    _add_renamed(group, "--modal-damping", "--damping", type=float, default=None,
                 metavar="ZETA", help="modal damping ratio of the arm's flexible modes "
                                      "(default 0.005)")
    group.add_argument("--no-patches", action="store_true",
                       help="bare beam: no actuator and no sensor")


def _params_from(args) -> ArmParameters:
    params = ArmParameters.paper()
    changes = {}
    if args.hub_inertia is not None:
        changes["hub_inertia"] = args.hub_inertia
    if args.tip_mass is not None:
        changes["tip_mass"] = args.tip_mass
    if args.modal_damping is not None:
        changes["modal_damping"] = args.modal_damping
    if args.no_patches:
        changes.update(actuator=None, sensor=None)
    return dataclasses.replace(params, **changes)


def format_parameters(params: ArmParameters) -> str:
    """Parameters as an aligned table with units."""
    beam = params.beam
    rows = [
        ("beam length", beam.length, "m"), ("beam width", beam.width, "m"),
        ("beam thickness", beam.thickness, "m"), ("beam modulus", beam.youngs_modulus, "Pa"),
        ("beam density", beam.density, "kg/m^3"), ("hub inertia", params.hub_inertia, "kg m^2"),
        ("tip mass", params.tip_mass, "kg"), ("modal damping", params.modal_damping, "-"),
        ("torque limit", params.torque_limit, "N m"),
        ("voltage limit", params.voltage_limit, "V"),
    ]
    for name, patch in params.patches.items():
        rows += [
            (f"{name} face / polarity", f"{patch.face} / {patch.polarity:+d}", ""),
            (f"{name} start .. end", f"{patch.start:g} .. {patch.end:g}", "m"),
            (f"{name} width x thickness", f"{patch.width:g} x {patch.thickness:g}", "m"),
            (f"{name} modulus", patch.youngs_modulus, "Pa"),
            (f"{name} density", patch.density, "kg/m^3"),
            (f"{name} d31", patch.d31, "m/V"),
            (f"{name} permittivity", patch.permittivity, "F/m"),
            (f"{name} capacitance", patch.capacitance, "F"),
        ]
    if not params.patches:
        rows.append(("patches", "none (bare beam)", ""))
    lines = []
    for name, value, unit in rows:
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {name:<28s} {text:>18s} {unit}")
    return "\n".join(lines)


def format_frequencies(arm: FlexibleArm) -> str:
    """Free-hub and clamped frequencies as a table."""
    free = arm.natural_frequencies()
    clamped = arm.clamped_frequencies()
    lines = [f"  {'mode':>4s} {'free hub [Hz]':>15s} {'hub locked [Hz]':>16s}"]
    for j, (f, c) in enumerate(zip(free, clamped, strict=True), start=1):
        lines.append(f"  {j:>4d} {f:>15.4f} {c:>16.4f}")
    return "\n".join(lines)


def _cmd_model(args):
    params = _params_from(args)
    arm = FlexibleArm(params, args.modes)
    print("smartbeam model: parameters")
    print(format_parameters(params))
    print(f"\n  rigid inertia M_theta_theta  {arm.rigid_inertia:18.6g} kg m^2")
    print(f"\nnatural frequencies, {arm.n_modes} assumed modes")
    print(format_frequencies(arm))
    return 0


def _cmd_analyze(args):
    from .model import analysis_summary, split

    model = split(FlexibleArm(_params_from(args), args.modes))
    print(analysis_summary(model, args.bandwidth))
    if args.out:
        from .model.plotting import write_analysis_figures

        paths = write_analysis_figures(model, args.out, bandwidth=args.bandwidth)
        print("\nfigures written:")
        for path in paths.values():
            print(f"  {path}")
    return 0


def format_metrics(metrics) -> str:
    """The paper-case metrics as a summary table."""
    runs = metrics["runs"]
    rows = [
        ("final angle error", "final_angle_error_deg", "deg", "{:.2e}"),
        ("max tracking error", "max_tracking_error_deg", "deg", "{:.4f}"),
        ("peak tip deflection", "tip_peak_mm", "mm", "{:.3f}"),
        ("peak tip after t_f", "tip_peak_after_tf_mm", "mm", "{:.4f}"),
        ("RMS tip after t_f", "tip_rms_after_tf_mm", "mm", "{:.4f}"),
        ("RMS tip after t_f + 0.5 s", "tip_rms_late_mm", "mm", "{:.2e}"),
        ("peak tip, last 0.5 s", "tip_peak_final_window_mm", "mm", "{:.2e}"),
        ("tip settling (1 mm)", "tip_settling_time_s", "s", "{:.3f}"),
        ("tip settling (0.05 mm)", "tip_settling_time_fine_s", "s", "{:.3f}"),
        ("tip settling (2 % of peak)", "tip_settling_time_2pct_s", "s", "{:.3f}"),
        ("tip settling (0.5 % of peak)", "tip_settling_time_05pct_s", "s", "{:.3f}"),
        ("tip decay rate", "tip_decay_rate_per_s", "1/s", "{:.3f}"),
        ("peak torque", "peak_torque_Nm", "N m", "{:.4f}"),
        ("peak PZT voltage", "peak_voltage_V", "V", "{:.2f}"),
        ("slow observer RMS theta_dot err", "slow_observer_rms_theta_dot_rad_s", "rad/s", "{:.2e}"),
        ("fast observer RMS z_f1 err", "fast_observer_rms_z_f1", "-", "{:.3e}"),
        ("fast observer RMS eps dz_f1 err", "fast_observer_rms_eps_dz_f1", "-", "{:.3e}"),
    ]
    lines = [f"  {'metric':<34s} {'with PZT':>12s} {'motor only':>12s}  unit"]
    for label, key, unit, fmt in rows:
        a, b = runs["with_pzt"][key], runs["without_pzt"][key]
        lines.append(f"  {label:<34s} {fmt.format(a):>12s} {fmt.format(b):>12s}  {unit}")
    ratio = metrics.get("pzt_settling_ratio")
    if ratio:
        lines.append("  PZT settling-time ratio (motor only / with PZT): "
                     f"{ratio['tip_settling_time_05pct_s']:.2f} (0.5 % of peak), "
                     f"{ratio['tip_settling_time_2pct_s']:.2f} (2 % of peak)")
    linear = metrics.get("linearized")
    if linear:
        lines.append("  closed loop linearised in its boundary layers (10-mode plant):")
        for label, key, fmt in (("slowest pole, real part", "max_real_part_per_s", "{:.3f}"),
                                ("first flexible mode decay", "first_mode_decay_per_s", "{:.3f}"),
                                ("first flexible mode damping", "first_mode_damping", "{:.3f}")):
            a, b = linear["with_pzt"][key], linear["without_pzt"][key]
            unit = "1/s" if "decay" in key or "real" in key else "-"
            lines.append(f"    {label:<32s} {fmt.format(a):>12s} {fmt.format(b):>12s}  {unit}")
    return "\n".join(lines)


def _cmd_paper(args):
    from pathlib import Path

    from .loop import Disturbances
    from .report import run_paper_case, write_paper_figures

    disturbances = Disturbances(
        sensor_noise=args.sensor_noise,
        encoder_resolution=(2 * np.pi / 2**args.encoder_bits) if args.encoder_bits else 0.0,
        torque=args.disturbance,
    )
    result = run_paper_case(
        _params_from(args), theta_f_deg=args.theta_f_deg, t_f=args.t_f, t_end=args.t_end,
        sample_rate=args.rate, design_modes=args.modes, plant_modes=args.plant_modes,
        disturbances=disturbances, seed=args.seed,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = write_paper_figures(result, out)
    metrics_path = out / "metrics.json"
    _json.write(metrics_path, result.metrics)
    print(f"smartbeam paper: {args.theta_f_deg:g} deg in {args.t_f:g} s, design model "
          f"{args.modes} modes, plant {args.plant_modes} modes, {args.rate:g} Hz, seed {args.seed}")
    print(format_metrics(result.metrics))
    print(f"\nwritten to {out}/: metrics.json, " + ", ".join(p.name for p in paths.values()))
    return 0


def _cmd_design(args):
    from .design import default_design
    from .model import split

    model = split(FlexibleArm(_params_from(args), args.modes))
    designs = default_design(model, v_max=args.v_max,
                             **{key: getattr(args, key) for key in DEFAULT_REQUIREMENTS})
    designs.to_file(args.out)
    fast, smc = designs.fast_feedback, designs.sliding_mode
    print(f"smartbeam design: {model.n_modes}-mode design model, eps = {model.epsilon:.5f} s")
    print(f"  fast feedback K_p = {np.array2string(np.ravel(fast.K_p), precision=4)}")
    print(f"                K_d = {np.array2string(np.ravel(fast.K_d), precision=4)}")
    print(f"  closed-loop fast poles: "
          f"{np.array2string(np.sort_complex(fast.closed_loop_poles), precision=2)}")
    print(f"  slow SMC: lambda = {smc.slope:.4g} 1/s, k = {smc.switching_gain:.4g} N m, "
          f"alpha = {smc.boundary_layer:.4g} rad/s")
    slow_gain = np.array2string(np.ravel(designs.slow_observer.gain), precision=4)
    print(f"  slow observer L = {slow_gain}")
    print(f"  fast observer error poles: decay >= "
          f"{np.min(-np.real(designs.fast_observer.error_poles)):.4g} 1/s")
    print(f"written to {args.out}")
    return 0


def _progress(done, total):
    width = 30
    filled = width * done // total
    sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs")
    sys.stderr.flush()
    if done == total:
        sys.stderr.write("\n")


def _cmd_montecarlo(args):
    from .studies import monte_carlo, write_study_figures

    result = monte_carlo(
        args.runs, seed=args.seed, executor="process" if args.jobs > 1 else None,
        jobs=args.jobs, chunk_size=args.chunk_size, out=args.out,
        progress=None if args.no_progress else _progress, plant_modes=args.plant_modes,
        sample_rate=args.rate, t_end=args.t_end, traces=True,
    )
    figures = write_study_figures(result, args.out)
    summary = result.summary()
    print(f"smartbeam montecarlo: {summary['n_runs']} runs, {summary['n_diverged']} diverged, "
          f"{summary['n_failed']} failed (seed {args.seed})")
    for key in ("tip_rms_after_tf_mm", "tip_settling_time_fine_s", "max_tracking_error_deg",
                "peak_voltage_V"):
        stats = summary["metrics"][key]
        print(f"  {key:32s} mean {stats.get('mean', float('nan')):10.4g}  "
              f"p95 {stats.get('p95', float('nan')):10.4g}")
    print(f"written to {args.out}/:")
    for path in figures.values():
        print(f"  {path}")
    return 0


def _cmd_compare(args):
    from .studies import compare_controllers, comparison_table, write_comparison

    result = compare_controllers(
        modulus_factors=args.modulus_factors, controllers=args.controllers,
        plant_modes=args.plant_modes, sample_rate=args.rate, t_end=args.t_end,
    )
    paths = write_comparison(result, args.out)
    print(comparison_table(result))
    print(f"written to {args.out}/:")
    for path in paths.values():
        print(f"  {path}")
    return 0


def _cmd_robust(args):
    from .design import ROBUST_REQUIREMENTS, design_all, uncertainty_box
    from .design.uncertainty import default_uncertainty, plant_values
    from .model import split
    from .studies import robust_analysis, write_robust_figures

    params = _params_from(args)
    box = default_uncertainty(params).as_mapping()
    if args.range:
        box, nominal = {}, plant_values(params)
        for item in args.range:
            name, _, text = item.partition("=")
            name = name.strip().replace("-", "_")
            try:
                if text.strip().endswith("%"):  # name=20%: nominal +- 20 %
                    frac = float(text.strip()[:-1]) / 100.0
                    center = nominal.get(name)
                    if center is None:
                        raise ValueError
                    box[name] = (center * (1 - frac), center * (1 + frac))
                else:
                    lo, hi = (float(x) for x in text.split(","))
                    box[name] = (lo, hi)
            except (TypeError, ValueError):
                raise ValueError(f"--range {item!r}: expected NAME=LOW,HIGH or NAME=PCT% "
                                 "(e.g. tip_mass=0,0.2 or youngs_modulus=20%)") from None
    box = uncertainty_box(box, params, what="--range")
    model = split(FlexibleArm(params, args.modes))
    if args.design == "robust":
        design = design_all(model, uncertainty=box.as_mapping(), v_max=params.voltage_limit,
                            **ROBUST_REQUIREMENTS)
    else:
        design = design_all(model, v_max=params.voltage_limit, **DEFAULT_REQUIREMENTS)
    report = robust_analysis(design, params, box, plant_modes=args.plant_modes,
                             sample_rate=args.rate, budget=args.budget,
                             spillover_modes=args.spillover_modes, margin=not args.no_margin)
    from pathlib import Path

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _json.write(out / "robust.json", report.to_dict())
    paths = write_robust_figures(report, out)
    print(f"smartbeam robust: {args.design} design ({args.modes}-mode model), plant "
          f"{args.plant_modes} modes, {args.rate:g} Hz")
    print(report)
    print(f"written to {out}/: robust.json, " + ", ".join(p.name for p in paths.values()))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``smartbeam`` command."""
    parser = argparse.ArgumentParser(
        prog="smartbeam",
        description="Model, split, design and simulate controllers for a smart "
                    "(PZT-actuated) single-link flexible arm.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p_model = sub.add_parser("model", help="print the parameters and the natural frequencies")
    _add_arm_options(p_model)
    p_model.set_defaults(func=_cmd_model)

    p_analyze = sub.add_parser(
        "analyze", help="two-time-scale split: separation report, eigenvalues, Bode/pole-zero/"
                        "mode-shape figures")
    _add_arm_options(p_analyze, default_modes=6)
    p_analyze.add_argument("--bandwidth", type=float, default=None, metavar="RAD_S",
                           help="slow closed-loop bandwidth to check the split against [rad/s] "
                                "(default: 0.1 x the slowest fast frequency)")
    p_analyze.add_argument("--out", default=None, metavar="DIR",
                           help="write the figures as PNG files into DIR")
    p_analyze.set_defaults(func=_cmd_analyze)

    p_design = sub.add_parser(
        "design", help="LMI design of the fast feedback and observers, and the slow SMC surface")
    _add_arm_options(p_design, default_modes=3)
    d = DEFAULT_REQUIREMENTS
    _add_renamed(p_design, "--decay-rate", "--decay", type=float, default=d["decay_rate"],
                 help="minimum decay rate of the fast closed loop [1/s] "
                      f"(default {d['decay_rate']:g})")
    _add_renamed(p_design, "--min-damping", "--damping-ratio", type=float,
                 default=d["min_damping"],
                 help="minimum damping ratio of the fast closed loop "
                      f"(default {d['min_damping']:g})")
    p_design.add_argument("--v-max", type=float, default=None,
                          help="PZT voltage limit [V] (default the arm's voltage_limit)")
    p_design.add_argument("--bandwidth", type=float, default=d["bandwidth"],
                          help="slow tracking bandwidth [rad/s] "
                               f"(default {d['bandwidth']:.4g})")
    p_design.add_argument("--disturbance-bound", type=float, default=d["disturbance_bound"],
                          help="bound on the hub disturbance torque [N m] "
                               f"(default {d['disturbance_bound']:g})")
    p_design.add_argument("--inertia-uncertainty", type=float,
                          default=d["inertia_uncertainty"],
                          help="relative inertia uncertainty "
                               f"(default {d['inertia_uncertainty']:g})")
    _add_renamed(p_design, "--slow-observer-decay-rate", "--slow-observer-decay", type=float,
                 default=d["slow_observer_decay_rate"],
                 help="decay rate of the slow observer error [1/s] "
                      f"(default {d['slow_observer_decay_rate']:g})")
    _add_renamed(p_design, "--fast-observer-decay-rate", "--fast-observer-decay", type=float,
                 default=d["fast_observer_decay_rate"],
                 help="decay rate of the fast observer error [1/s] "
                      f"(default {d['fast_observer_decay_rate']:g})")
    p_design.add_argument("--out", default="gains.json", help="JSON file (default gains.json)")
    p_design.set_defaults(func=_cmd_design)

    p_paper = sub.add_parser(
        "paper", help="the paper's 60-degree, 2-second maneuver with and without PZT: "
                      "figures 2-8 and metrics.json")
    _add_arm_options(p_paper, default_modes=3)
    p_paper.add_argument("--plant-modes", type=int, default=10,
                         help="modes of the validation plant (default 10)")
    p_paper.add_argument("--theta-f-deg", type=float, default=60.0,
                         help="maneuver angle [deg] (default 60)")
    p_paper.add_argument("--t-f", type=float, default=2.0, help="maneuver time [s] (default 2)")
    p_paper.add_argument("--t-end", type=float, default=5.0,
                         help="simulated time [s] (default 5)")
    p_paper.add_argument("--rate", type=float, default=10_000.0,
                         help="controller/observer sample rate [Hz] (default 10000)")
    p_paper.add_argument("--sensor-noise", type=float, default=0.0,
                         help="RMS sensor-voltage noise [V] (default 0)")
    p_paper.add_argument("--encoder-bits", type=int, default=0,
                         help="encoder resolution in bits per turn (default 0: ideal)")
    p_paper.add_argument("--disturbance", type=float, default=0.0,
                         help="constant disturbance torque [N m] (default 0)")
    p_paper.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p_paper.add_argument("--out", default="results", help="output folder (default results)")
    p_paper.set_defaults(func=_cmd_paper)

    p_mc = sub.add_parser(
        "montecarlo", help="Monte Carlo over plant parameters, noise and disturbance with the "
                           "nominal design (resumable)")
    p_mc.add_argument("--runs", type=int, default=100, help="number of runs (default 100)")
    p_mc.add_argument("--jobs", type=int, default=1,
                      help="worker processes (default 1: in this process)")
    p_mc.add_argument("--out", default="montecarlo",
                      help="output folder; re-running resumes (default montecarlo)")
    p_mc.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p_mc.add_argument("--chunk-size", type=int, default=100,
                      help="runs per chunk written to disk (default 100)")
    p_mc.add_argument("--plant-modes", type=int, default=10,
                      help="modes of the validation plant (default 10)")
    p_mc.add_argument("--rate", type=float, default=10_000.0,
                      help="controller sample rate [Hz] (default 10000)")
    p_mc.add_argument("--t-end", type=float, default=5.0, help="simulated time [s] (default 5)")
    p_mc.add_argument("--no-progress", action="store_true", help="no progress bar")
    p_mc.set_defaults(func=_cmd_montecarlo)

    from .studies import CONTROLLERS

    p_cmp = sub.add_parser(
        "compare", help="PD (paper), LQR, PPF, SRF and no PZT control on the same maneuver "
                        "and plant, with modulus errors")
    p_cmp.add_argument("--out", default="compare", help="output folder (default compare)")
    p_cmp.add_argument("--plant-modes", type=int, default=10,
                       help="modes of the validation plant (default 10)")
    p_cmp.add_argument("--rate", type=float, default=10_000.0,
                       help="controller sample rate [Hz] (default 10000)")
    p_cmp.add_argument("--t-end", type=float, default=5.0, help="simulated time [s] (default 5)")
    p_cmp.add_argument("--modulus-factors", type=float, nargs="+", default=[0.8, 1.0, 1.2],
                       help="plant modulus factors of the sensitivity study (default 0.8 1 1.2)")
    p_cmp.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                       help="controllers to compare (default all)")
    p_cmp.set_defaults(func=_cmd_compare)

    p_rob = sub.add_parser(
        "robust", help="robust analysis over a box of plant parameters: worst decay rate, "
                       "stability margin, maneuver peaks and spillover")
    _add_arm_options(p_rob, default_modes=3)
    p_rob.add_argument("--range", action="append", default=None, metavar="NAME=LOW,HIGH",
                       help="an uncertain parameter and its range, repeatable (NAME=PCT%% for "
                            "nominal +- PCT %%); default tip_mass=0,0.5 hub_inertia=0.05,0.5 "
                            "youngs_modulus=20%%")
    p_rob.add_argument("--design", choices=("nominal", "robust"), default="nominal",
                       help="the default design (DEFAULT_REQUIREMENTS, nominal arm) or the "
                            "robust one for the whole box (ROBUST_REQUIREMENTS); default "
                            "nominal")
    p_rob.add_argument("--plant-modes", type=int, default=10,
                       help="modes of the validation plant (default 10)")
    p_rob.add_argument("--rate", type=float, default=10_000.0,
                       help="controller sample rate [Hz] (default 10000)")
    p_rob.add_argument("--budget", type=int, default=200,
                       help="loop evaluations of the worst-case search (default 200)")
    p_rob.add_argument("--spillover-modes", type=int, nargs="*", default=[10, 20, 30],
                       help="plant mode counts of the spillover check (default 10 20 30)")
    p_rob.add_argument("--no-margin", action="store_true", help="skip the stability margin")
    p_rob.add_argument("--out", default="robust", help="output folder (default robust)")
    p_rob.set_defaults(func=_cmd_robust)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``smartbeam`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    np.set_printoptions(precision=5, suppress=True)
    try:
        return args.func(args)
    except (ValueError, SmartbeamError) as err:
        print(f"smartbeam {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
