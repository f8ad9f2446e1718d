"""Command line of smartbeam: ``smartbeam {model,analyze,design,paper} ...``.

This is the only place in the package that prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import numpy as np

from .model import FlexibleArm
from .parameters import ArmParameters
from .shapes import MAX_MODES

__all__ = ["main"]


def _add_arm_options(parser, default_modes=6):
    group = parser.add_argument_group("arm (defaults: ArmParameters.paper())")
    group.add_argument("--modes", type=int, default=default_modes,
                       help=f"number of assumed modes, 1 to {MAX_MODES} (default {default_modes})")
    group.add_argument("--hub-inertia", type=float, default=None, metavar="I",
                       help="hub inertia [kg m^2] (default 0.1)")
    group.add_argument("--tip-mass", type=float, default=None, metavar="M",
                       help="tip payload [kg] (default 0)")
    group.add_argument("--damping", type=float, default=None, metavar="ZETA",
                       help="modal damping ratio of the flexible modes (default 0.005)")
    group.add_argument("--no-patches", action="store_true",
                       help="bare beam: no actuator and no sensor")


def _params_from(args) -> ArmParameters:
    params = ArmParameters.paper()
    changes = {}
    if args.hub_inertia is not None:
        changes["hub_inertia"] = args.hub_inertia
    if args.tip_mass is not None:
        changes["tip_mass"] = args.tip_mass
    if args.damping is not None:
        changes["modal_damping"] = args.damping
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
    from .analysis import analysis_summary
    from .split import split

    model = split(FlexibleArm(_params_from(args), args.modes))
    print(analysis_summary(model, args.bandwidth))
    if args.out:
        from .plotting import write_analysis_figures

        paths = write_analysis_figures(model, args.out, bandwidth=args.bandwidth)
        print("\nfigures written:")
        for path in paths.values():
            print(f"  {path}")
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
    except ValueError as err:
        print(f"smartbeam {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
