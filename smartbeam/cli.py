"""Command line of smartbeam: ``smartbeam {model,analyze,design,paper,...} ...``.

This is the only place in the package that prints. Renamed options keep their old
spelling for one release as hidden aliases that print one warning line to stderr.

Every command takes ``--arm FILE`` (an arm file, :meth:`ArmParameters.from_file`);
the commands that run a loop take ``--gains FILE`` (``smartbeam design --out``), whose
recorded arm and maneuver are their defaults. Exit status: 0 done; 1 the loop is not
certified (unstable on its validation plant; ``--allow-unstable`` runs it anyway where
offered); 2 a user error (bad value, unreadable file, infeasible design), reported as
one line on stderr. Warnings are one line each on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import warnings

import numpy as np

from . import _json
from ._cli_checks import check_args as _check_args
from ._cli_format import format_frequencies, format_metrics, format_parameters
from .design import DEFAULT_ENCODER_BITS, DEFAULT_REQUIREMENTS
from .exceptions import NoCertifiedDesignError, SmartbeamError, UnstableLoopError
from .loop.layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE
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


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} "
                     "--help)\n")


def _add_renamed(parser, new, old, **kwargs):
    """Add option ``new`` and its deprecated hidden alias ``old`` (same dest and type)."""
    action = parser.add_argument(new, **kwargs)
    parser.add_argument(old, dest=action.dest, type=kwargs.get("type"),
                        metavar=kwargs.get("metavar"), action=_DeprecatedAlias, new_option=new)
    return action


def _add_arm_options(parser, default_modes=6, modes_help=None):
    group = parser.add_argument_group(
        "arm (default: the --arm file, else the --gains file's arm, else ArmParameters.paper())")
    group.add_argument("--arm", default=None, metavar="FILE",
                       help="arm file (.toml or .json; `smartbeam init-arm FILE` writes a "
                            "template); the options below change its values")
    group.add_argument("--modes", type=int, default=default_modes,
                       help=modes_help or f"number of assumed modes, 1 to {MAX_MODES} "
                                          f"(default {default_modes})")
    group.add_argument("--hub-inertia", type=float, default=None, metavar="I",
                       help="hub inertia [kg m^2]")
    group.add_argument("--tip-mass", type=float, default=None, metavar="M",
                       help="tip payload [kg]")
    _add_renamed(group, "--modal-damping", "--damping", type=float, default=None,
                 metavar="ZETA", help="modal damping ratio of the arm's flexible modes")
    group.add_argument("--no-patches", action="store_true",
                       help="bare beam: no actuator and no sensor")
    group.add_argument("--root-stiffness", type=float, default=None, metavar="K",
                       help="rotational stiffness of the hub-beam joint [N m/rad] (inf: a "
                            "rigid clamp, the default)")
    group.add_argument("--pair", default=None, metavar="ACTUATOR,SENSOR",
                       help="the patches that drive the PZT loop, by name (actuator, "
                            "sensor, patch1, ...: `smartbeam model` lists them), or 'all': "
                            "every actuator patch on the one amplifier and every sensor "
                            "patch wired in parallel; default the arm file's wiring")


def _add_loop_options(parser, *, gains=True, maneuver=True):
    """--gains and the maneuver: what the loop commands read from ``smartbeam design``."""
    if gains:
        parser.add_argument("--gains", default=None, metavar="FILE",
                            help="gains from `smartbeam design --out FILE` (default: design "
                                 "with the paper case's requirements for the arm)")
    if maneuver:
        parser.add_argument("--theta-f-deg", type=float, default=None,
                            help="maneuver angle [deg] (default: the --gains file's maneuver, "
                                 "else 60)")
        parser.add_argument("--t-f", type=float, default=None,
                            help="maneuver time [s] (default: the --gains file's, else 2)")


def _params_from(args, design=None) -> ArmParameters:
    """The arm: --arm file, else the design's recorded arm, else the paper's; then the
    options that change it."""
    if getattr(args, "arm", None):
        params = ArmParameters.from_file(args.arm, check=False)
    else:
        params = getattr(design, "params", None) or ArmParameters.paper()
    changes = {}
    if args.hub_inertia is not None:
        changes["hub_inertia"] = args.hub_inertia
    if args.tip_mass is not None:
        changes["tip_mass"] = args.tip_mass
    if args.modal_damping is not None:
        changes["modal_damping"] = args.modal_damping
    if getattr(args, "root_stiffness", None) is not None:
        changes["root_stiffness"] = args.root_stiffness
    if args.no_patches:
        changes.update(actuator=None, sensor=None, extra_patches=(), wiring="pair")
    params = dataclasses.replace(params, **changes)
    if getattr(args, "pair", None):
        names = [n.strip() for n in args.pair.split(",")]
        if names == ["all"]:
            params = params.with_pair("all")
        elif len(names) != 2:
            raise ValueError(f"--pair {args.pair!r}: give ACTUATOR,SENSOR, two patch names "
                             f"of {list(params.patches)}, or 'all'")
        else:
            params = params.with_pair(actuator=names[0], sensor=names[1])
    params.check(warn=True)
    # a file that records its arm refuses another one by name (_loop_gains); one that
    # does not is flown on this arm, whose amplifier may clip below the certified limit
    certified = getattr(getattr(design, "requirements", None), "voltage_limit", None)
    if getattr(design, "params", None) is None and certified is not None \
            and params.voltage_limit < certified * (1 - 1e-9):
        warnings.warn(f"the gains file's design is certified with a {certified:g} V PZT "
                      f"voltage limit, above this arm's voltage_limit {params.voltage_limit:g} "
                      f"V: the loops flown clip at {params.voltage_limit:g} V (set "
                      f"voltage_limit = {certified:g} in the arm file to fly the design's)",
                      stacklevel=2)
    return params


def _design_from(args):
    """The --gains file's DesignSet, or None."""
    from .design import DesignSet

    path = getattr(args, "gains", None)
    return DesignSet.from_file(path) if path else None


def _design_modes(args, design, default=3):
    """The design-model mode count: the gains file's (a different --modes is an error)."""
    if design is None:
        return default if args.modes is None else args.modes
    n = int(design.fast_feedback.n_modes)
    if args.modes is not None and args.modes != n:
        raise ValueError(f"--modes {args.modes} contradicts the gains file, designed on {n} "
                         "modes; drop --modes")
    return n


def _trajectory_from(args, design=None):
    """The maneuver: --theta-f-deg/--t-f, else the design's, else the paper's."""
    from .trajectory import QuinticTrajectory

    recorded = getattr(design, "maneuver", None) or QuinticTrajectory.paper()
    theta = math.degrees(recorded.theta_f - recorded.theta_0) if args.theta_f_deg is None \
        else args.theta_f_deg
    t_f = recorded.t_f if args.t_f is None else args.t_f
    if not (math.isfinite(theta) and math.isfinite(t_f) and t_f > 0):
        raise ValueError(f"--theta-f-deg must be finite and --t-f > 0 [s], got {theta!r} and "
                         f"{t_f!r}")
    return QuinticTrajectory.from_degrees(0.0, theta, t_f)


def _default_gains(params, n_modes):
    """The loop commands' gains without --gains: the paper case's requirements (from the
    cache on disk when the same arm, modes and code designed them before: smartbeam._cache;
    the same object to the bit, the same warnings)."""
    from ._cache import cached
    from .design import DesignRequirements, design_all
    from .model import split

    requirements = DesignRequirements.paper()
    return cached("default-gains", (params, int(n_modes), requirements),
                  lambda: design_all(split(FlexibleArm(params, n_modes)), requirements))


def _loop_gains(args, maneuver=True):
    """(params, design, trajectory) of a loop command: the --gains file (its arm and its
    maneuver are the defaults) or the paper case's design for the arm (sized for the
    paper's maneuver); the trajectory flown is --theta-f-deg/--t-f or the design's."""
    design = _design_from(args)
    params = _params_from(args, design)
    if design is None:
        if maneuver:  # the maneuver's torque against the limit, before designing
            _check_torque(FlexibleArm(params, 1).rigid_inertia, params,
                          _trajectory_from(args, None))
        design = _default_gains(params, _design_modes(args, None))
    else:
        _design_modes(args, design)
        recorded = design.params
        if recorded is not None and recorded != params:
            raise ValueError(
                f"{args.gains} was designed for another arm than the one --arm and the arm "
                "options give: drop them (the gains file records its arm) or redesign with "
                "`smartbeam design` for this arm")
    args.settings_source = _loop_settings(args, design if getattr(args, "gains", None)
                                          else None)
    trajectory = _trajectory_from(args, design) if maneuver else None
    if trajectory is not None:
        _check_torque(design.sliding_mode.inertia, params, trajectory)
    return params, design, trajectory


def _check_torque(inertia, params, trajectory):
    """Refuse a maneuver whose rigid-body feed-forward torque alone (``inertia`` times the
    peak acceleration) exceeds the torque limit: the hub cannot follow it (the run would
    end far from the target)."""
    inertia = float(inertia)
    need = inertia * trajectory.peak_acceleration
    if need > params.torque_limit:
        angle = math.degrees(abs(trajectory.theta_f - trajectory.theta_0))
        t_min = trajectory.t_f * math.sqrt(need / params.torque_limit)
        raise ValueError(
            f"the maneuver {angle:.4g} deg in {trajectory.t_f:.4g} s needs a peak "
            f"acceleration of {trajectory.peak_acceleration:.4g} rad/s^2, a rigid-body torque "
            f"of {need:.4g} N m (inertia {inertia:.4g} kg m^2), above the torque limit "
            f"{params.torque_limit:g} N m: the hub cannot follow it; fly it in --t-f >= "
            f"{t_min:.4g} s or raise the arm's torque_limit")


def _maneuver_check(design, trajectory):
    from .loop.maneuver import check_maneuver

    return check_maneuver(design, trajectory, stacklevel=3)


def _cmd_model(args):
    params = _params_from(args)
    arm = FlexibleArm(params, args.modes)
    print("smartbeam model: parameters")
    print(format_parameters(params))
    print(f"\n  rigid inertia M_theta_theta  {arm.rigid_inertia:18.6g} kg m^2")
    print(f"\nnatural frequencies, {arm.n_modes} assumed modes")
    print(format_frequencies(arm))
    if (arm.has_actuator or arm.has_sensor) and arm.n_modes < MAX_MODES:
        print(f"\n{arm.truncation_report()}")
    elif arm.has_actuator or arm.has_sensor:
        print(f"\ntruncation report: not available for {arm.n_modes} modes (it compares with "
              f"a reference of more modes; {MAX_MODES} is the basis's most)")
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


def _compensation_line(loop, designs):
    """One line on the loop's hub-load compensation: its order and ``|Q(j w1)|``, or why
    it has none."""
    from .design.load_compensation import MAX_ATTENUATION

    comp = loop.load_compensation
    if comp is not None:
        miss = "" if not comp.attenuation > MAX_ATTENUATION else (
            f", above the {MAX_ATTENUATION:g} target: the first mode's reaction reaches the "
            "torque")
        return (f"hub-load compensation: order {comp.order}, |Q(j w1)| = "
                f"{comp.attenuation:.3g}{miss}")
    meta = designs.metadata
    if loop.quasi_steady_torque == "commanded":
        reason = "the paper's structure (--paper-structure) has none"
    elif meta.load_compensation is None and meta.inertia_range is not None:
        reason = (f"the design's box reaches a hub of {meta.inertia_range[1]:.3g} kg m^2, on "
                  "which the compensation would slow the loop")
    else:
        reason = "the design records none (a design of an earlier release)"
    return (f"hub-load compensation: none ({reason}; the hub keeps a steady error under a "
            "constant load)")


def _cmd_paper(args):
    from pathlib import Path

    from .loop import Disturbances
    from .report import run_paper_case, write_paper_figures

    if getattr(args, "gains", None) and _is_scheduled_file(args.gains):
        return _paper_scheduled(args, args.gains)
    params, design, trajectory = _loop_gains(args)
    if abs(args.disturbance) > params.torque_limit:
        raise ValueError(f"--disturbance {args.disturbance:g} N m is above the arm's torque "
                         f"limit {params.torque_limit:g} N m: the motor cannot hold the hub "
                         "against it, whatever the controller; lower --disturbance")
    noise, resolution, source = _file_sensors(args, design, noise=0.0, resolution=0.0)
    disturbances = Disturbances(sensor_noise=noise, encoder_resolution=resolution,
                                torque=args.disturbance)
    theta_f_deg = math.degrees(trajectory.theta_f)
    t_end = trajectory.t_f + 3.0 if args.t_end is None else args.t_end
    result = run_paper_case(
        params, trajectory=trajectory, t_end=t_end,
        sample_rate=args.rate, plant_modes=args.plant_modes, disturbances=disturbances,
        seed=args.seed, design=design, certify=_certify_mode(args),
        quasi_steady_torque="commanded" if args.paper_structure else None,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = write_paper_figures(result, out)
    metrics_path = out / "metrics.json"
    _json.write(metrics_path, result.metrics)
    print(f"smartbeam paper: {theta_f_deg:g} deg in {trajectory.t_f:g} s, design model "
          f"{result.loop.model.n_modes} modes, plant {args.plant_modes} modes, "
          f"{args.rate:g} Hz, seed {args.seed}; engine {result.with_pzt.engine}")
    print(f"  settings: {_study_settings_line(args, design, trajectory)}")
    print(f"  {_sensor_text(noise, resolution, source)}")
    print(f"  {result.loop.certificate}")
    print(f"  {_compensation_line(result.loop, design)}")
    tip_normalized = getattr(result.loop.model.arm, "normalization", "mass") == "tip"
    print(format_metrics(result.metrics, fast_unit="N" if tip_normalized else "kg^1/2 m/s^2"))
    print(f"\nwritten to {out}/: metrics.json, " + ", ".join(p.name for p in paths.values()))
    return 0


def _parse_ranges(items, params, option="--range"):
    """``NAME=LOW,HIGH`` / ``NAME=PCT%`` items -> a box mapping (``none``: no box)."""
    from .design.uncertainty import plant_values

    if items == ["none"]:
        return {}
    box, nominal = {}, plant_values(params)
    for item in items:
        name, _, text = item.partition("=")
        name = name.strip().replace("-", "_")
        if name in box:
            raise ValueError(f"{option} {item!r}: {name} is given twice; give each parameter "
                             "once")
        try:
            if text.strip().endswith("%"):  # name=20%: nominal +- 20 %
                frac = float(text.strip()[:-1]) / 100.0
                center = nominal.get(name)
                if center is None:
                    raise ValueError
                box[name] = tuple(sorted((center * (1 - frac), center * (1 + frac))))
            else:
                lo, hi = (float(x) for x in text.split(","))
                box[name] = (lo, hi)
        except (TypeError, ValueError):
            raise ValueError(f"{option} {item!r}: expected NAME=LOW,HIGH or NAME=PCT% (e.g. "
                             "tip_mass=0,0.2 or youngs_modulus=20%), or 'none'") from None
    return box


#: `smartbeam design` options that are fields of DesignRequirements (dest = field name).
_REQUIREMENT_OPTIONS = ("decay_rate", "min_damping", "bandwidth", "disturbance_bound",
                        "inertia_uncertainty", "slow_observer_decay_rate",
                        "fast_observer_decay_rate", "sensor_noise", "computation_delay")


def _requirements_from(args, params, trajectory):
    """The DesignRequirements of `smartbeam design`: DesignRequirements() (or the paper's,
    --paper-requirements) with the options given."""
    from .design import DesignRequirements
    from .design.uncertainty import uncertainty_box

    base = DesignRequirements.paper() if args.paper_requirements else DesignRequirements()
    changes = {key: getattr(args, key) for key in _REQUIREMENT_OPTIONS
               if getattr(args, key, None) is not None}
    changes["maneuver"] = trajectory
    changes["sample_rate"] = args.rate
    if args.v_max is not None:
        changes["voltage_limit"] = args.v_max
    if args.encoder_bits is not None:
        changes["encoder_resolution"] = _encoder_step(args.encoder_bits)
    if args.range:
        box = _parse_ranges(args.range, params)
        changes["uncertainty"] = uncertainty_box(box, params, what="--range") if box else {}
    return base.replace(**changes)


def _cmd_design(args):
    from .design import design_all, with_certification
    from .loop import build_loop, certify_loop
    from .loop.maneuver import certified_voltage_bound, check_maneuver
    from .model import split
    from .studies import recommend_design_modes
    from .trajectory import QuinticTrajectory

    params = _params_from(args)
    theta = 60.0 if args.theta_f_deg is None else args.theta_f_deg
    t_f = 2.0 if args.t_f is None else args.t_f
    trajectory = QuinticTrajectory.from_degrees(0.0, theta, t_f)
    _check_torque(FlexibleArm(params, 1).rigid_inertia, params, trajectory)
    requirements = _requirements_from(args, params, trajectory)
    if args.v_max is not None and args.v_max > params.voltage_limit:
        # the amplifier the user asks for: the search's plants and the loop certified
        # here clip at it (auto_design does the same), and the file records it
        print(f"smartbeam design: --v-max {args.v_max:g} V is above the arm's voltage_limit "
              f"{params.voltage_limit:g} V: designed and flown with a {args.v_max:g} V "
              f"amplifier (set voltage_limit = {args.v_max:g} in the arm file so that later "
              "commands fly it too)")
        params = dataclasses.replace(params, voltage_limit=args.v_max)
    if args.schedule is not None:
        return _design_scheduled(args, params, requirements)
    n_modes = 3 if args.modes is None else args.modes
    if args.recommend_modes:
        candidates = range(1, min(args.max_modes, args.plant_modes) + 1)
        rec = recommend_design_modes(params, candidates=candidates, plant_modes=args.plant_modes,
                                     sample_rate=args.rate, requirements=requirements)
        print(f"smartbeam design: certified decay of the loop on the {args.plant_modes}-mode "
              f"validation plant at {args.rate:g} Hz, per design-model mode count")
        print("  " + str(rec).replace("\n", "\n  "))
        if args.modes is None:
            if rec.best is None:
                raise UnstableLoopError("no design-model mode count gives a certified loop: "
                                        "lower --decay-rate or the observer decay rates")
            n_modes = rec.best
    if args.modes is None and not args.recommend_modes and not args.no_search:
        from .studies import auto_design

        result = auto_design(params, requirements, plant_modes=args.plant_modes)
        print(f"smartbeam design: searched the design choices ({len(result.table)} "
              f"candidates, {result.search_time:.1f} s); best = certified, then the largest "
              "worst-case decay over the box, then the lowest peak voltage")
        print("  " + result.table_text().replace("\n", "\n  "))
        print("  " + str(result).replace("\n", "\n  "))
        designs = result.design
        n_modes = designs.metadata.n_modes
        model = split(FlexibleArm(params, n_modes))
    else:
        model = split(FlexibleArm(params, n_modes))
        designs = design_all(model, requirements)
    requirements = designs.requirements
    origin = "the paper case's" if args.paper_requirements else "derived from the arm unless given"
    print(f"smartbeam design: requirements ({origin})")
    for line in requirements.summary():
        print(f"  {line}")
    if designs.metadata.uncertainty is not None:  # --range: one design for the whole box
        print(f"smartbeam design: robust over {designs.metadata.uncertainty}")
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
    ratio = designs.metadata.get("slow_observer_time_scale_ratio")
    if ratio is not None:
        from .design.observer_gains import OBSERVER_TIME_SCALE_RATIO as rule

        rate = designs.metadata.get("slow_observer_decay_rate")
        fix = "" if ratio <= rule or not rate else (
            f"; --slow-observer-decay-rate {_round_down(0.99 * rate * rule / ratio):g} meets it "
            "(the poles scale about with it)")
        print(f"  slow observer's fastest error pole: {ratio:.3g} x the first flexible "
              f"frequency ({'within' if ratio <= rule else 'above'} the {rule:g} time-scale "
              f"rule{fix}; see the theory page, observers)")
    print(f"  fast observer error poles: decay >= "
          f"{np.min(-np.real(designs.fast_observer.error_poles)):.4g} 1/s")
    report = check_maneuver(designs, trajectory, warn=False)  # the design's own maneuver
    bound, kind = certified_voltage_bound(fast)
    saturation = designs.metadata.extra.get("pzt_saturation")
    voltage = (f"certified PZT peak voltage {bound:.4g} V ({_CERTIFICATE_NAMES.get(kind, kind)}"
               f"; limit {fast.voltage_limit:g})" if not saturation else
               f"PZT clipped at its limit {fast.voltage_limit:g} V during the maneuver (fast "
               f"loop designed for {saturation['designed_v_max']:.4g} V)")
    print(f"  sized for {theta:g} deg in {t_f:g} s: peak acceleration "
          f"{report.design_acceleration:.4g} rad/s^2, sliding-mode torque bound "
          f"{report.design_torque_bound:.4g} N m (limit {params.torque_limit:g}), {voltage}")
    plant_modes = max(args.plant_modes, n_modes)
    loop = build_loop(designs, params, plant_modes=plant_modes, sample_rate=args.rate,
                      certify="off")
    cert = certify_loop(loop)
    print(f"  on the {loop.plant.n_modes}-mode validation plant at {args.rate:g} Hz: {cert}")
    print(f"  {_compensation_line(loop, designs)}")
    if cert.verdict == "unstable" and not args.allow_unstable:
        raise UnstableLoopError(f"{cert}; nothing written to {args.out}", certificate=cert)
    if cert.verdict != "stable":
        warnings.warn(f"{cert} (smartbeam design --recommend-modes lists the certified decay "
                      "per mode count)", UserWarning, stacklevel=1)
    designs = with_certification(designs, cert, plant_modes=plant_modes,
                                 sample_rate=args.rate)
    designs.to_file(args.out)
    mark = " (marked uncertified: every reader warns)" if cert.verdict == "unstable" else ""
    print(f"written to {args.out}{mark}")
    return 0


def _schedule_points(text):
    """The payload split points of --schedule (kg, comma-separated, or 'auto')."""
    if text.strip() == "auto":
        return "auto"
    try:
        points = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"--schedule must be 'auto' or payloads [kg] separated by commas, "
                         f"e.g. 0.1 or 0.05,0.1; got {text!r}") from None
    return points


def _design_scheduled(args, params, requirements):
    """`smartbeam design --schedule`: a certified payload schedule (auto_design)."""
    from .studies import auto_design

    if args.modes is not None and args.modes > 3:
        raise ValueError(f"--modes {args.modes}: a schedule's design model has at most 3 modes")
    max_modes = 3 if args.modes is None else args.modes
    if args.plant_modes <= max_modes:
        raise ValueError(f"--plant-modes must be above the design model's {max_modes} modes, "
                         f"got {args.plant_modes}")
    sched = auto_design(params, requirements, plant_modes=args.plant_modes,
                        max_modes=max_modes, schedule=_schedule_points(args.schedule))
    cert = sched.certificate
    print(f"smartbeam design: scheduled on the payload, {len(sched.designs)} designs "
          f"({max_modes}-mode design model), certified on the {args.plant_modes}-mode plant "
          f"at {args.rate:g} Hz over {sched.certificate['uncertainty']}")
    for iv in cert["intervals"]:
        low, high = iv["payload"]
        role = " (flies every maneuver until the estimate)" if iv["index"] == sched.start \
            else ""
        print(f"  payload {low:g}-{high:g} kg: worst decay {iv['worst_decay']:.3f} 1/s over "
              f"{len(iv['cells'])} sub-box(es){role}")
    worst = max(cert["switch"], key=lambda s: s["transient_bound_mm"]
                / max(s["residual_replaced_mm"], 1e-300), default=None)
    if worst is not None:
        print(f"  switch: {len(cert['switch'])} points held; largest transient bound "
              f"{worst['transient_bound_mm']:.3g} mm against the "
              f"{worst['residual_replaced_mm']:.3g} mm residual it replaces")
    print(f"  payload estimate at {sched.estimate_fraction:g} t_f, tolerance "
          f"{sched.tolerance:g} kg")
    sched.to_file(args.out)
    print(f"written to {args.out}")
    return 0


def _paper_scheduled(args, path):
    """`smartbeam paper --gains SCHEDULE`: one maneuver of the scheduled design."""
    from pathlib import Path

    from .design import ScheduledDesign
    from .design.uncertainty import apply_plant_values
    from .loop import Disturbances
    from .studies import simulate_scheduled

    sched = ScheduledDesign.from_file(path)
    start = sched.designs[sched.start]
    params = _params_from(args, start)
    if dataclasses.replace(params, tip_mass=sched.params.tip_mass) != sched.params:
        raise ValueError(f"{path} was designed for another arm than the one --arm and the arm "
                         "options give: drop them (the file records its arm; --tip-mass sets "
                         "the payload flown)")
    plant_params = sched.params
    if args.tip_mass is not None:  # the payload the schedule estimates
        low, high, what = _schedule_payload_range(sched)
        if not low <= args.tip_mass <= high:
            raise ValueError(f"--tip-mass {args.tip_mass:g} kg is outside the schedule's "
                             f"{what} payload range [{low:g}, {high:g}] kg")
        # the payload's rotary inertia scales with its mass, as in the uncertainty box
        plant_params = apply_plant_values(sched.params, {"tip_mass": args.tip_mass})
    settings = (sched.certificate or {}).get("settings") or {}
    if args.rate is None:  # the rate and plant the schedule was certified at
        args.rate = float(settings.get("sample_rate") or _DEFAULT_RATE)
    if args.plant_modes is None:
        args.plant_modes = int(settings.get("plant_modes") or _DEFAULT_PLANT_MODES)
    trajectory = _trajectory_from(args, start)
    t_end = trajectory.t_f + 3.0 if args.t_end is None else args.t_end
    if args.paper_structure:
        raise ValueError("--paper-structure does not apply to a scheduled design")
    noise, resolution, source = _file_sensors(args, start, noise=0.0, resolution=0.0)
    disturbances = Disturbances(sensor_noise=noise, encoder_resolution=resolution,
                                torque=args.disturbance, seed=args.seed)
    run = simulate_scheduled(sched, plant_params=plant_params, trajectory=trajectory,
                             t_end=t_end, plant_modes=args.plant_modes, sample_rate=args.rate,
                             disturbances=disturbances,
                             certify=_certify_mode(args))
    est, sw, m = run.estimate, run.switch, run.metrics
    print(f"smartbeam paper: scheduled design ({len(sched.designs)} designs), "
          f"{math.degrees(trajectory.theta_f):g} deg in {trajectory.t_f:g} s, plant "
          f"{args.plant_modes} modes, {args.rate:g} Hz")
    print(f"  payload estimate {est['payload']:.4f} kg at {run.switch_time:g} s (true "
          f"{est['true_payload']:g} kg) -> design {run.selected} "
          f"(payload {sched.intervals[run.selected][0]:g}-{sched.intervals[run.selected][1]:g}"
          f" kg)")
    print(f"  {_sensor_text(noise, resolution, source)}")
    for i, cert in enumerate(run.certificates):
        if cert is not None:
            print(f"  design {i}: {cert}")
    if run.selected != sched.start:
        print(f"  switch: transient {sw['transient_peak_mm']:.3g} mm after t_f against the "
              f"{sw['residual_replaced_mm']:.3g} mm residual it replaces")
    print(f"  tip settling 0.5 %: {m['tip_settling_time_05pct_s']:.3f} s, 2 %: "
          f"{m['tip_settling_time_2pct_s']:.3f} s; peak PZT {m['peak_voltage_V']:.1f} V, "
          f"peak torque {m['peak_torque_Nm']:.3g} N m")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _json.write(out / "metrics.json", {"estimate": est, "selected": run.selected,
                                       "switch_time_s": run.switch_time, "switch": sw,
                                       **m})
    print(f"\nwritten to {out}/: metrics.json")
    return 0


def _schedule_payload_range(sched):
    """``(low, high, 'certified' or 'design box')``: the payloads [kg] the schedule holds
    for (its certificate's box, else the default box of its arm)."""
    from .design.uncertainty import default_uncertainty

    box = (sched.certificate or {}).get("uncertainty") or {}
    if "tip_mass" in box:
        low, high = box["tip_mass"]
        return float(low), float(high), "certified"
    low, high = default_uncertainty(sched.params).as_mapping()["tip_mass"]
    return float(low), float(high), "design box's (the file has no certificate)"


def _is_scheduled_file(path):
    """Whether ``path`` holds a smartbeam-scheduled-design document."""
    from .design import SCHEDULED_FORMAT

    try:
        data = _json.read(path)
    except (OSError, ValueError):
        return False  # the gains reader names the problem
    fmt = data.get("format") if isinstance(data, dict) else None
    return isinstance(fmt, dict) and fmt.get("name") == SCHEDULED_FORMAT[0]


def _round_down(value, digits=3):
    """``value`` rounded down to ``digits`` significant digits (an option value to type
    that stays on the safe side)."""
    if not value > 0:
        return value
    scale = 10 ** (math.floor(math.log10(value)) - digits + 1)
    return math.floor(value / scale) * scale


#: How `smartbeam design` names each voltage certificate.
_CERTIFICATE_NAMES = {"ellipsoid": "invariant-ellipsoid bound",
                      "vertex_peak": "exact peak from the initial set's vertices",
                      "maneuver_peak": "exact peak over the design maneuver"}


def _cmd_init_arm(args):
    from pathlib import Path

    from .model.arm_file import write_arm

    path = Path(args.file)
    if path.exists() and not args.force:
        raise ValueError(f"{path} exists; pass --force to overwrite it")
    write_arm(ArmParameters.paper(), path)
    print(f"written {path}: the paper's arm as a template. Replace every value marked "
          f"MEASURE or DATASHEET with your arm's (SI units), then check it with "
          f"`smartbeam model --arm {path}`")
    return 0


def _cmd_export(args):
    from pathlib import Path

    from .loop import Disturbances, build_loop, certify_loop
    from .loop.export import FORMAT, export_controller, fit_boundaries
    from .loop.export_c import write_c_controller
    from .studies.runner import design_digest
    from .trajectory import QuinticTrajectory

    params, design, _ = _loop_gains(args, maneuver=False)
    rate = float(args.rate)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"--rate must be a finite number > 0 [Hz], got {args.rate!r}")
    n_design = int(design.fast_feedback.n_modes)
    plant_modes = args.plant_modes
    # the two sampling conditions, read from the loop at a rate that passes both
    probe = build_loop(design, params, plant_modes=plant_modes, sample_rate=1e6, certify="off")
    f_plant = np.asarray(probe.plant.natural_frequencies(), dtype=float)
    f_ctrl = float(np.max(np.abs(probe.closed_loop_poles()))) / (2 * math.pi)
    nyquist = rate / 2
    print(f"smartbeam export: {n_design}-mode design, {plant_modes}-mode validation plant, "
          f"{rate:g} Hz")
    if rate < 10 * f_ctrl:
        raise ValueError(
            f"sampling check: at {rate:g} Hz the controller cannot realise its own dynamics: "
            f"its fastest observer or fast-loop pole is {f_ctrl:.4g} Hz and the rate must be "
            f">= 10 x that, {10 * f_ctrl:.4g} Hz; raise --rate, or design with fewer modes or "
            "slower observers")
    print(f"  sampling check: fastest controller pole {f_ctrl:.4g} Hz, {rate:g} Hz >= "
          f"{10 * f_ctrl:.4g} Hz: ok")
    above = np.flatnonzero(f_plant > nyquist)
    certify = _certify_mode(args)
    try:
        loop = build_loop(design, params, plant_modes=plant_modes, sample_rate=rate,
                          certify=certify)
    except ValueError:
        if not above.size:
            raise
        # the controller's own sampling check passed (above): the loop class's rule that no
        # plant mode may alias is what refused the rate
        first, last = int(above[0]), int(above[-1])
        raise ValueError(
            f"sampling check: plant modes {first + 1}-{last + 1} of the {plant_modes}-mode "
            f"validation plant ({f_plant[first]:.4g}-{f_plant[last]:.4g} Hz) are above the "
            f"Nyquist frequency {nyquist:.4g} Hz, and SampledLoop (smartbeam/loop/base.py) "
            "refuses a rate below twice the plant's top mode even when the loop they form "
            "would certify stable; certify on the modes below Nyquist with --plant-modes "
            f"{first} (modes {first + 1}-{last + 1} then go unchecked) or raise --rate to "
            f">= {2 * f_plant[last]:.4g} Hz") from None
    if above.size:
        print(f"  aliasing: plant modes {int(above[0]) + 1}-{int(above[-1]) + 1} are above the "
              f"Nyquist frequency {nyquist:.4g} Hz and alias; the certification includes them")
    else:
        print(f"  aliasing: no plant mode above the Nyquist frequency {nyquist:.4g} Hz (top "
              f"mode {f_plant[-1]:.4g} Hz)")
    print(f"  certification (spillover: the loop with the validation plant at {rate:g} Hz): "
          f"{loop.certificate}")
    noise, step, source = _file_sensors(args, design, noise=0.0,
                                        resolution=_encoder_step(DEFAULT_ENCODER_BITS))
    fitted, fit = fit_boundaries(loop, encoder_resolution=step, sensor_noise=noise)
    print(f"  boundary layers against the sensors: {_sensor_text(noise, step, source)}:")
    for name, entry in fit.items():
        what = name.replace("_", " ")
        rule = "one encoder step" if name == "slow_observer" else "3 x the RMS noise"
        if entry["widened"]:
            print(f"    {what}: {entry['designed']:.4g} {entry['unit']} is below {rule} "
                  f"({entry['minimum']:.4g} {entry['unit']}): widened to "
                  f"{entry['boundary']:.4g} {entry['unit']} (switching gain scaled with it: "
                  "the loop inside the layer, and its certificate, are the same)")
        else:
            print(f"    {what}: {entry['boundary']:.4g} {entry['unit']} >= {rule} "
                  f"({entry['minimum']:.4g} {entry['unit']}): ok")
    if fitted is not loop:
        cert = certify_loop(fitted)
        if cert.verdict == "unstable" and not args.allow_unstable:
            raise UnstableLoopError(f"{cert} (after widening the boundary layers)",
                                    certificate=cert)
        fitted.certificate = cert
        loop = fitted
    trajectory = design.maneuver or QuinticTrajectory.paper()
    provenance = {"arm_digest": design_digest(params), "design_digest": design_digest(design),
                  "gains_file": str(args.gains) if args.gains else "default design",
                  "encoder_resolution": step, "sensor_noise": noise}
    data = export_controller(loop, trajectory=trajectory, provenance=provenance)
    fc = loop.fast_channel
    angle = math.degrees(trajectory.theta_f - trajectory.theta_0)
    if args.format == "json":
        path = Path(args.out)
        _json.write(path, data)
        print(f"written {path}: {FORMAT['name']} version {FORMAT['version']}, sample time "
              f"{1e3 / rate:.4g} ms, slow observer 2 states, fast channel {fc.n_states} "
              f"states, reference {angle:.4g} deg in {trajectory.t_f:.4g} s")
        print("  each sample: read theta_m [rad] and v_ps_m [V], compute tau_a [N m] and v_a "
              "[V] as its 'algorithm' lists, one statement per element (docs: Your own arm, "
              "Bringing it to hardware)")
        return 0
    path = Path(args.out if args.out != "controller.json" else "controller.c")
    disturbances = Disturbances(sensor_noise=noise or 2e-3, encoder_resolution=step, seed=0)
    resp = loop.simulate(trajectory, trajectory.t_f + 1.0, disturbances=disturbances)
    vectors = {name: resp.outputs[name] for name in ("theta_m", "v_ps_m", "tau", "v_pa")}
    paths = write_c_controller(data, path, real=args.real, vectors=vectors)
    print(f"written {paths['source']} and {paths['header']}: C99, {args.real}, no allocation, "
          f"one step function (sb_init, sb_step), sample time {1e3 / rate:.4g} ms, reference "
          f"{angle:.4g} deg in {trajectory.t_f:.4g} s inside")
    print(f"  test vectors {paths['vectors']}: {resp.time.size} samples of the maneuver with "
          f"encoder steps and {noise or 2e-3:g} V RMS sensor noise, and the Python "
          f"controller's commands; check: cc -std=c99 {paths['source']} {paths['test']} -lm "
          f"-o controller_test && ./controller_test {paths['vectors']}")
    return 0


def _progress(done, total):
    width = 30
    filled = width * done // total
    sys.stderr.write(f"\r  [{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs")
    sys.stderr.flush()
    if done == total:
        sys.stderr.write("\n")


def _parse_grid(items):
    """``--grid NAME=V1,V2,...`` options -> ``{name: [values]}``."""
    grid = {}
    for item in items:
        name, _, text = item.partition("=")
        name = name.strip().replace("-", "_")
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise ValueError(f"--grid {item!r}: expected NAME=V1,V2,... (e.g. "
                             "tip_mass=0,0.1,0.2)") from None
        if not name or name in grid:
            raise ValueError(f"--grid {item!r}: each parameter once, as NAME=V1,V2,...")
        grid[name] = values
    return grid


def _cmd_study(args):
    """``montecarlo`` and ``sweep``: the same loop, executor, files and summary."""
    from .loop import build_loop
    from .loop.metrics import metric_label
    from .studies import SUMMARY_METRICS, monte_carlo, sweep, write_study_figures
    from .studies.executors import open_executor

    grid = _parse_grid(args.grid) if args.command == "sweep" else None
    executor = "dask" if args.executor == "dask" else ("process" if args.jobs > 1 else None)
    if executor == "process":  # the forked workers draw the figures: matplotlib imported
        import matplotlib.figure  # noqa: F401  once, here, not in each of them
    # the pool first: its workers import smartbeam while this process designs and
    # certifies the loop; after the study they draw the figures
    from .studies.runner import batch_runs

    n_runs = math.prod(len(v) for v in grid.values()) if grid is not None else args.runs
    n_tasks = -(-n_runs // batch_runs(n_runs, args.chunk_size))
    with open_executor(executor, args.jobs, args.scheduler, warm_up=True,
                       n_tasks=n_tasks) as pool:
        params, design, trajectory = _loop_gains(args)
        build_loop(design, params, plant_modes=args.plant_modes, sample_rate=args.rate)
        _maneuver_check(design, trajectory)
        settings = dict(
            seed=args.seed, executor=pool, jobs=args.jobs, chunk_size=args.chunk_size,
            out=args.out, progress=None if args.no_progress else _progress,
            plant_modes=args.plant_modes, sample_rate=args.rate,
            t_end=trajectory.t_f + 3.0 if args.t_end is None else args.t_end,
            traces=True, params=params, design=design,
            design_modes=design.fast_feedback.n_modes,
            trajectory=trajectory,
        )
        noise, resolution, source = _file_sensors(args, design, noise=None,
                                                  resolution=0.0)
        fixed = {}
        if noise is not None:
            fixed["sensor_noise"] = noise
        if resolution:
            fixed["encoder_resolution"] = resolution
        drawn = None
        if grid is None:
            drawn, drawn_from = _study_distributions(args, params, design, fixed)
            settings["distributions"] = drawn
        else:  # the grid's values win over the gains file's sensors
            fixed = {k: v for k, v in fixed.items()
                     if k not in grid or source[k] == "option"}
        if grid is not None and set(fixed) & set(grid):
            raise ValueError(f"--grid and --sensor-noise/--encoder-bits both set "
                             f"{sorted(set(fixed) & set(grid))}: give one")
        settings["fixed"] = fixed
        print(f"smartbeam {args.command}: {_study_settings_line(args, design, trajectory)}")
        if drawn is not None:
            for line in _drawn_lines(drawn, drawn_from, design, args):
                print(line)
        print(f"  sensors: {_sensor_text(noise, resolution, source)}")
        result = sweep(grid, **settings) if grid is not None else monte_carlo(args.runs,
                                                                               **settings)
        # figures are files of this machine: drawn by a Dask cluster's workers they could
        # land on other machines
        figures = write_study_figures(result, args.out,
                                      executor=pool if executor == "process" else None)
    summary = result.summary()
    print(f"smartbeam {args.command}: {summary['n_runs']} runs, {summary['n_diverged']} "
          f"diverged, {summary['n_failed']} failed (seed {args.seed}; engine "
          f"{', '.join(summary['engines']) or 'none'})")
    for line in _outcome_lines(summary):
        print(line)
    for key in SUMMARY_METRICS:
        stats = summary["metrics"][key]
        unfinite = f"  ({stats['n_nonfinite']} not finite)" if stats["n_nonfinite"] else ""
        print(f"  {metric_label(key):38s} mean {stats.get('mean', float('nan')):10.4g}  "
              f"p95 {stats.get('p95', float('nan')):10.4g}{unfinite}")
    print(f"written to {args.out}/:")
    for path in figures.values():
        print(f"  {path}")
    return 0


def _study_distributions(args, params, design, fixed):
    """What montecarlo draws, ``({name: distribution}, {name: where it came from})``.

    With a gains file that records its requirements: exactly its uncertainty, every
    parameter of its box uniformly over the box and the disturbance torque uniformly
    within its disturbance bound (none for a bound of 0); ``--default-distributions``
    adds the default distributions (:func:`~smartbeam.studies.default_distributions`,
    the payload from 0) for what the file leaves out. Without one (or with a file that
    records no requirements): the default distributions, the payload from 0 (a user's
    nominal payload may be taken off) and the design's box. Nothing the options fix is
    drawn."""
    from .design import arm_uncertainty
    from .studies import Uniform, default_distributions

    req = getattr(design, "requirements", None) if getattr(args, "gains", None) else None
    drawn, source = {}, {}
    if req is None or args.default_distributions:
        what = "--default-distributions" if req is not None else "default"
        drawn = default_distributions(params)
        drawn["tip_mass"] = Uniform(0.0, params.tip_mass + 0.05)
        source = dict.fromkeys(drawn, what)
        if req is None:
            req = getattr(design, "requirements", None)  # the default design's box
            where = "design"
            if getattr(args, "gains", None):
                where = "default: the gains file records no requirements"
                req = None
            box = getattr(req, "uncertainty", None)
            box = {} if box is None else box.as_mapping()
            for name, (low, high) in box.items():
                drawn[name], source[name] = Uniform(float(low), float(high)), where
            return _not_fixed(drawn, source, fixed)
    box = req.uncertainty if req.uncertainty is not None else arm_uncertainty(params)
    for name, (low, high) in box.as_mapping().items():
        drawn[name], source[name] = Uniform(float(low), float(high)), "gains file"
    bound = float(req.disturbance_bound)
    if bound > 0:
        drawn["disturbance_torque"] = Uniform(-bound, bound)
        source["disturbance_torque"] = "gains file"
    return _not_fixed(drawn, source, fixed)


def _not_fixed(drawn, source, fixed):
    keep = sorted(k for k in drawn if k not in fixed)
    return {k: drawn[k] for k in keep}, {k: source[k] for k in keep}


def _drawn_lines(drawn, source, design, args):
    """The "drawn" lines of montecarlo: what it draws, grouped by where it came from, and
    the disturbance it does not draw."""
    lines = []
    for where in sorted(dict.fromkeys(source.values()), key=lambda w: w != "gains file"):
        names = [n for n in drawn if source[n] == where]
        label = {"gains file": "the gains file's uncertainty"}.get(where, where)
        lines.append(f"  drawn ({label}): " + ", ".join(
            f"{name} {_distribution_text(drawn[name])}" for name in names))
    if not drawn:
        lines.append("  drawn: nothing (the gains file's uncertainty box is empty)")
    req = getattr(design, "requirements", None) if getattr(args, "gains", None) else None
    if "disturbance_torque" not in drawn and req is not None:
        lines.append(f"  disturbance torque 0 (the gains file's disturbance bound "
                     f"{req.disturbance_bound:g} N m; --default-distributions draws one)")
    return lines


def _distribution_text(dist):
    """``U(low, high)`` or ``N(mean, std)`` of a study distribution."""
    if hasattr(dist, "mean"):
        return f"N({dist.mean:.4g}, {dist.std:.3g})"
    return f"U({dist.low:.4g}, {dist.high:.4g})"


def _study_settings_line(args, design, trajectory):
    """The settings a loop command runs with and where each came from."""
    source = getattr(args, "settings_source", {})
    angle = math.degrees(trajectory.theta_f - trajectory.theta_0)
    maneuver = "options" if (args.theta_f_deg is not None or args.t_f is not None) else \
        ("gains file" if getattr(args, "gains", None) else "default")
    return (f"{angle:.4g} deg in {trajectory.t_f:.4g} s ({maneuver}), {args.rate:g} Hz "
            f"({source.get('rate', 'option')}), {args.plant_modes}-mode plant "
            f"({source.get('plant_modes', 'option')}), {design.fast_feedback.n_modes}-mode "
            f"design ({args.gains if getattr(args, 'gains', None) else 'default design'})")


def _outcome_lines(summary):
    """The study's runs that went wrong, one line per kind, with what separates them, and
    one line for the kinds counted that no run shows."""
    from .studies import OUTCOMES

    def what(kind, entry):
        if kind == "outside_layer":
            return f"{OUTCOMES[kind]} (settling_time {entry['limit']:.3g} s)"
        return OUTCOMES[kind]

    n = summary["n_runs"]
    lines, none = [], []
    for kind, entry in summary.get("outcomes", {}).items():
        if kind == "diverged":
            continue
        if not entry["n"]:
            none.append(what(kind, entry))
            continue
        text = f"  {entry['n']} runs ({entry['n'] / n:.0%}): {what(kind, entry)}"
        seps = [f"{e['parameter']} (median {e['median']:.4g} against {e['median_rest']:.4g} "
                f"in the other runs)" for e in entry["separated_by"][:2]]
        text += "; separated by " + ", ".join(seps) if seps else \
            "; no varied parameter separates them"
        lines.append(text)
    if none:
        lines.append("  0 runs: " + "; ".join(none))
    return lines


def _cmd_compare(args):
    from .studies import compare_controllers, comparison_table, write_comparison

    params, design, trajectory = _loop_gains(args)
    _maneuver_check(design, trajectory)
    print(f"smartbeam compare: {_study_settings_line(args, design, trajectory)}")
    result = compare_controllers(
        params, modulus_factors=args.modulus_factors, controllers=args.controllers,
        plant_modes=args.plant_modes, sample_rate=args.rate,
        t_end=trajectory.t_f + 3.0 if args.t_end is None else args.t_end, design=design,
        trajectory=trajectory,
    )
    paths = write_comparison(result, args.out)
    print(comparison_table(result))
    print(f"written to {args.out}/:")
    for path in paths.values():
        print(f"  {path}")
    return 0


_EPILOG = ("exit status: 0 done; 1 the loop is not certified (unstable on its validation "
           "plant); 2 a user error (one line on stderr); 3 an internal error; 130 "
           "interrupted")


def _cmd_robust(args):
    from .design import (
        ROBUST_REQUIREMENTS,
        DesignRequirements,
        design_all,
        uncertainty_box,
        with_certification,
    )
    from .design.uncertainty import default_uncertainty
    from .loop import build_loop, certify_loop
    from .model import split
    from .studies import robust_analysis, write_robust_figures

    if args.gains:  # analyse the gains of `smartbeam design` on their own arm
        if args.design == "robust":
            raise ValueError("--gains analyses the gains file's design, --design robust "
                             "designs new gains over the box: give one of them")
        params, design, _ = _loop_gains(args, maneuver=False)
    else:
        params, design = _params_from(args), None
        _loop_settings(args, None)
    n_modes = _design_modes(args, design)
    recorded = (design.metadata or {}).get("uncertainty") if design is not None else None
    box = _parse_ranges(args.range, params) if args.range else \
        (recorded or default_uncertainty(params).as_mapping())
    box = uncertainty_box(box, params, what="--range")
    trajectory = _trajectory_from(args, design)
    model = split(FlexibleArm(params, n_modes))
    if design is not None:
        pass
    elif args.design == "robust":
        design = design_all(model, DesignRequirements(inertia_uncertainty=0.0,
                                                      reaction_torque=0.0),
                            uncertainty=box.as_mapping(), v_max=params.voltage_limit,
                            trajectory=trajectory, **ROBUST_REQUIREMENTS)
    else:
        design = design_all(model, DesignRequirements.paper(), v_max=params.voltage_limit,
                            trajectory=trajectory)
    angle = math.degrees(trajectory.theta_f - trajectory.theta_0)
    print(f"smartbeam robust: {angle:.4g} deg in {trajectory.t_f:.4g} s, box {box}")
    if args.gains_out:
        loop = build_loop(design, params, plant_modes=args.plant_modes, sample_rate=args.rate,
                          certify="off")
        cert = certify_loop(loop)
        if cert.verdict == "unstable":
            raise UnstableLoopError(f"{cert}; nothing written to {args.gains_out}",
                                    certificate=cert)
        with_certification(design, cert, plant_modes=args.plant_modes,
                           sample_rate=args.rate).to_file(args.gains_out)
        print(f"  gains written to {args.gains_out} ({cert}); paper, montecarlo, compare and "
              "export read it with --gains")
    report = robust_analysis(design, params, box, plant_modes=args.plant_modes,
                             sample_rate=args.rate, budget=args.budget,
                             spillover_modes=args.spillover_modes, margin=not args.no_margin,
                             trajectory=trajectory)
    from pathlib import Path

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    _json.write(out / "robust.json", report.to_dict())
    paths = write_robust_figures(report, out)
    what = f"the design of {args.gains}" if args.gains else f"{args.design} design"
    print(f"smartbeam robust: {what} ({n_modes}-mode model), plant "
          f"{args.plant_modes} modes, {args.rate:g} Hz")
    print(report)
    print(f"written to {out}/: robust.json, " + ", ".join(p.name for p in paths.values()))
    return 0


def _cmd_fit(args):
    from pathlib import Path

    from . import _files
    from .design import uncertainty_box
    from .model.arm_file import ARM_FORMAT
    from .model.calibration import calibrate, read_measurement

    params = ArmParameters.from_file(args.arm, check=False) if args.arm \
        else ArmParameters.paper()
    out = Path(args.out)
    if out.suffix.lower() not in (".toml", ".json"):
        raise ValueError(f"--out {args.out!r}: the calibrated arm file is .toml or .json")
    report = Path(args.report) if args.report else out.with_suffix(".calibration.json")
    inputs = [("--arm", args.arm), ("--data", args.data)]
    _files.check_output(out, kind=ARM_FORMAT["name"], inputs=inputs, force=args.force)
    _files.check_output(report, kind="smartbeam-calibration", inputs=inputs,
                        force=args.force, what="--report")
    if args.figure:
        _files.check_output(args.figure, kind=(), inputs=inputs, force=True, what="--figure")
    if args.max_frequency is not None and not args.max_frequency > 0:
        raise ValueError(f"--max-frequency must be > 0 [Hz], got {args.max_frequency!r}")
    hub = args.hub
    for option, value in (("--decay-start", args.decay_start),
                          ("--decay-modes", args.decay_modes)):
        if value is not None and args.kind != "free-decay":
            raise ValueError(f"{option} applies to --kind free-decay only")
    if args.decay_modes is not None and not 1 <= args.decay_modes <= 8:
        raise ValueError(f"--decay-modes must be 1 to 8, got {args.decay_modes}")
    data = read_measurement(args.data, args.kind, hub=hub, input=args.input,
                            output=args.output, max_frequency=args.max_frequency,
                            n_modes=args.decay_modes)
    if args.decay_start is not None:
        keep = data.time >= args.decay_start
        if not math.isfinite(args.decay_start) or keep.sum() < 32:
            raise ValueError(f"--decay-start {args.decay_start!r}: the record runs from "
                             f"{data.time[0]:.4g} to {data.time[-1]:.4g} s; leave at least "
                             "32 samples after it")
        data = dataclasses.replace(data, time=data.time[keep], signal=data.signal[keep])
    free = [n.strip() for n in args.free.split(",") if n.strip()]
    result = calibrate(params, data, free, n_modes=args.modes)
    box = uncertainty_box(result.uncertainty, result.params, what="the fitted intervals") \
        if result.uncertainty else None
    print(f"smartbeam fit: {args.kind} from {args.data} (hub {hub}), arm "
          f"{args.arm or 'ArmParameters.paper()'}")
    for est in result.estimates:
        if est is not None:
            print("  identified modes: " + ", ".join(
                f"{f:.5g} Hz (zeta {z:.3g})" for f, z in zip(est.frequencies, est.damping,
                                                            strict=True))
                  + (f"; fit from t = {est.start:.4g} s (saturated start left out)"
                     if est.start > float(data.time[0]) else ""))
    print(result)
    if box is not None:
        print(f"  uncertainty box ({round(100 * result.level)} % intervals): {box}")
    result.params.to_file(out)
    document = result.to_dict()
    document["uncertainty"] = box.to_dict() if box is not None else {}
    from . import _json

    _json.write(report, document)
    written = [str(out), str(report)]
    if args.figure:
        from .model.calibration_plots import plot_calibration

        _files.save_figure(plot_calibration(result), args.figure, dpi=150)
        written.append(str(args.figure))
    print("written: " + ", ".join(written))
    return 0


#: The loop's plant modes and rate when neither an option nor the gains file gives them.
_DEFAULT_PLANT_MODES, _DEFAULT_RATE = DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE


def _add_plant_modes(parser, help="modes of the validation plant (default: the --gains "
                                  "file's, else 10)", default=None):
    parser.add_argument("--plant-modes", type=int, default=default, help=help)


def _add_rate(parser, help="controller sample rate [Hz] (default: the --gains file's, else "
                           "10000)", default=None):
    parser.add_argument("--rate", type=float, default=default, help=help)


def _encoder_step(bits):
    """One step [rad] of an encoder of ``bits`` bits per turn (0 bits: ideal, step 0)."""
    return 2 * math.pi / 2**bits if bits else 0.0


def _certify_mode(args):
    """The loop builders' ``certify=``: an uncertified loop refused, or only warned of
    under ``--allow-unstable``."""
    return "warn" if args.allow_unstable else "raise"


def _file_sensors(args, design, *, noise=None, resolution=None):
    """``(sensor noise [V], encoder step [rad], where each came from)``: the options, else
    the gains file's requirements (its sensors), else ``noise`` and ``resolution``."""
    req = getattr(design, "requirements", None) if getattr(args, "gains", None) else None
    if args.sensor_noise is not None:
        n, n_from = float(args.sensor_noise), "option"
    elif req is not None:
        n, n_from = float(req.sensor_noise), "gains file"
    else:
        n, n_from = noise, "default"
    if args.encoder_bits is not None:
        r = _encoder_step(args.encoder_bits)
        r_from = "option"
    elif req is not None:
        r, r_from = float(req.encoder_resolution), "gains file"
    else:
        r, r_from = resolution, "default"
    return n, r, {"sensor_noise": n_from, "encoder_resolution": r_from}


def _sensor_text(noise, resolution, source):
    bits = f" ({round(math.log2(2 * math.pi / resolution))} bits)" if resolution else ""
    step = f"encoder step {resolution:.4g} rad{bits}" if resolution else "ideal encoder"
    text = "no sensor noise" if noise == 0 else (
        "sensor noise drawn" if noise is None else f"sensor noise {noise:g} V RMS")
    return (f"{text} ({source['sensor_noise']}), {step} "
            f"({source['encoder_resolution']})")


def _loop_settings(args, design):
    """Fill ``--rate`` and ``--plant-modes`` left out with the gains file's (the rate and
    validation plant it was certified at), else the defaults; returns what came from
    where, for the command to print."""
    cert = (getattr(design, "certification", None) or {}) if design is not None else {}
    recorded = {"rate": (design.metadata or {}).get("sample_rate") if design is not None
                else None, "plant_modes": cert.get("plant_modes")}
    defaults = {"rate": _DEFAULT_RATE, "plant_modes": _DEFAULT_PLANT_MODES}
    source = {}
    for key in ("rate", "plant_modes"):
        if not hasattr(args, key):
            continue
        if getattr(args, key) is not None:
            source[key] = "option"
        elif recorded[key] is not None:
            setattr(args, key, type(defaults[key])(recorded[key]))
            source[key] = "gains file"
        else:
            setattr(args, key, defaults[key])
            source[key] = "default"
    return source


def _add_loop_command(sub, name, help, *, out, out_help=None, seed=False, maneuver=True,
                      rate_help=None, plant_help=None, unstable_help=None, epilog=_EPILOG):
    """A subcommand that builds a loop: the arm, gains, maneuver, plant, rate and output
    options (``out``: the default output; ``seed``: a --seed option too;
    ``unstable_help``: an --allow-unstable option with that help)."""
    parser = sub.add_parser(name, help=help, epilog=epilog)
    parser.add_argument("--out", default=out,
                        help=out_help or f"output folder (default {out})")
    if seed:
        parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    _add_arm_options(parser, default_modes=None,
                     modes_help="design-model modes when no --gains is given (default 3)")
    _add_loop_options(parser, maneuver=maneuver)
    _add_plant_modes(parser, **({} if plant_help is None else {"help": plant_help}))
    _add_rate(parser, **({} if rate_help is None else {"help": rate_help}))
    if unstable_help is not None:
        parser.add_argument("--allow-unstable", action="store_true", help=unstable_help)
    if maneuver:
        parser.add_argument("--t-end", type=float, default=None,
                            help="simulated time [s] (default t_f + 3)")
    return parser


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``smartbeam`` command."""
    parser = _Parser(
        prog="smartbeam",
        description="Model, split, design and simulate controllers for a smart "
                    "(PZT-actuated) single-link flexible arm.",
        epilog=_EPILOG,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p_init = sub.add_parser(
        "init-arm", help="write an arm file: the paper's arm as a commented template that "
                         "lists which values to measure", epilog=_EPILOG)
    p_init.add_argument("file", metavar="FILE", help="the arm file to write (.toml or .json)")
    p_init.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    p_init.set_defaults(func=_cmd_init_arm)

    p_model = sub.add_parser("model", help="print the parameters and the natural frequencies",
                             epilog=_EPILOG)
    _add_arm_options(p_model)
    p_model.set_defaults(func=_cmd_model)

    p_analyze = sub.add_parser(
        "analyze", help="two-time-scale split: separation report, eigenvalues, Bode/pole-zero/"
                        "mode-shape figures", epilog=_EPILOG)
    _add_arm_options(p_analyze, default_modes=6)
    p_analyze.add_argument("--bandwidth", type=float, default=None, metavar="RAD_S",
                           help="slow closed-loop bandwidth to check the split against [rad/s] "
                                "(default: 0.1 x the slowest fast frequency)")
    p_analyze.add_argument("--out", default=None, metavar="DIR",
                           help="write the figures as PNG files into DIR")
    p_analyze.set_defaults(func=_cmd_analyze)

    p_design = sub.add_parser(
        "design", help="LMI design of the fast feedback and observers, and the slow SMC "
                       "surface, for a maneuver; certified on the validation plant",
        epilog=_EPILOG)
    _add_arm_options(p_design, default_modes=None,
                     modes_help=f"design-model modes, 1 to {MAX_MODES} (default 3, or the "
                                "recommended count with --recommend-modes)")
    # (flag, deprecated flag, requirement, help); the default is DEFAULT_REQUIREMENTS[key]
    requirement_options = (
        ("--decay-rate", "--decay", "decay_rate",
         "minimum decay rate of the fast closed loop [1/s]"),
        ("--min-damping", "--damping-ratio", "min_damping",
         "minimum damping ratio of the fast closed loop"),
        ("--bandwidth", None, "bandwidth", "slow tracking bandwidth [rad/s]"),
        ("--disturbance-bound", None, "disturbance_bound",
         "bound on the external hub disturbance torque [N m] (the flexible modes' reaction "
         "torque is added)"),
        ("--inertia-uncertainty", None, "inertia_uncertainty", "relative inertia uncertainty"),
        ("--slow-observer-decay-rate", "--slow-observer-decay", "slow_observer_decay_rate",
         "decay rate of the slow observer error [1/s]"),
        ("--fast-observer-decay-rate", "--fast-observer-decay", "fast_observer_decay_rate",
         "decay rate of the fast observer error [1/s]"),
    )
    for flag, old, key, text in requirement_options:
        kwargs = {"type": float, "default": None,
                  "help": f"{text} (default: derived from the arm, see DesignRequirements; "
                          f"the paper case's {DEFAULT_REQUIREMENTS[key]:.4g} with "
                          "--paper-requirements)"}
        if old is None:
            p_design.add_argument(flag, **kwargs)
        else:
            _add_renamed(p_design, flag, old, **kwargs)
    p_design.add_argument("--v-max", type=float, default=None,
                          help="PZT voltage limit [V] (default the arm's voltage_limit)")
    p_design.add_argument("--encoder-bits", type=int, default=None,
                          help="encoder resolution in bits per turn (default 14; 0: ideal); "
                               "sets the slow observer's and the sliding surface's boundary "
                               "layers")
    p_design.add_argument("--sensor-noise", type=float, default=None, metavar="V",
                          help="RMS noise of the PZT sensor voltage [V] (default 0.005); sets "
                               "the fast observer's boundary layer")
    p_design.add_argument("--computation-delay", type=float, default=None, metavar="S",
                          help="delay from sampling to output [s] (default 0; at most one "
                               "sample; simulated and certified)")
    p_design.add_argument("--range", action="append", default=None, metavar="NAME=LOW,HIGH",
                          help="the arm's uncertainty, repeatable (NAME=PCT%% for nominal +- "
                               "PCT %%; 'none' for no box), e.g. tip_mass=0,0.3: the design is "
                               "robust over a box given here (recorded; montecarlo and robust "
                               "use it); default payload 0 to the arm's, hub inertia and E "
                               "+-10 %%, d31 +-20 %%, modal damping x0.5-2 (for the switching "
                               "gain and the certification)")
    p_design.add_argument("--schedule", default=None, metavar="M1[,M2...]",
                          help="design scheduled on the payload: split points [kg] (or "
                               "'auto': 0.1), a light design below the last, the robust one "
                               "above, certified over the box (auto_design(schedule=...)); "
                               "`smartbeam paper --gains` flies it")
    p_design.add_argument("--no-search", action="store_true",
                          help="design once with the requirements as given; by default (no "
                               "--modes) the design choices are searched (auto_design) for the "
                               "best design certified over the uncertainty box")
    p_design.add_argument("--paper-requirements", action="store_true",
                          help="start from the paper case's requirements "
                               "(DesignRequirements.paper()) instead of the arm's")
    p_design.add_argument("--theta-f-deg", type=float, default=None,
                          help="the maneuver to design for: angle [deg] (default 60)")
    p_design.add_argument("--t-f", type=float, default=None,
                          help="the maneuver to design for: time [s] (default 2)")
    p_design.add_argument("--recommend-modes", action="store_true",
                          help="design with 1 to --max-modes modes, certify each loop and "
                               "print the certified decay per count; design with the best "
                               "unless --modes is given")
    p_design.add_argument("--max-modes", type=int, default=6,
                          help="largest mode count --recommend-modes tries (default 6)")
    _add_plant_modes(p_design, help="modes of the validation plant the design is certified on "
                               "(default 10)", default=_DEFAULT_PLANT_MODES)
    _add_rate(p_design, help="sample rate of the certified loop [Hz] (default 10000); "
                             "recorded in the file, the rate of every command that reads it",
             default=_DEFAULT_RATE)
    p_design.add_argument("--allow-unstable", action="store_true",
                          help="write the file even if the loop is unstable on the "
                               "validation plant, marked so that every reader warns "
                               "(default: exit 1 and write nothing)")
    p_design.add_argument("--out", default="gains.json",
                          help="JSON file (default gains.json); paper, montecarlo, compare "
                               "and export read it with --gains")
    p_design.add_argument("--force", action="store_true",
                          help="replace --out even if it is an input or a file of another "
                               "kind")
    p_design.set_defaults(func=_cmd_design)

    p_paper = _add_loop_command(
        sub, "paper", "the maneuver (the paper's 60 degrees in 2 s) with and without PZT: "
                      "figures 2-8 and metrics.json", out="results", seed=True,
        unstable_help="run a loop that is not certified stable (default: exit 1)",
        rate_help="controller/observer sample rate [Hz] (default: the --gains file's, else "
                  "10000)")
    p_paper.add_argument("--sensor-noise", type=float, default=None,
                         help="RMS sensor-voltage noise [V] (default: the --gains file's "
                              "sensors, else 0)")
    p_paper.add_argument("--encoder-bits", type=int, default=None,
                         help="encoder resolution in bits per turn, 0 for ideal (default: the "
                              "--gains file's sensors, else ideal)")
    p_paper.add_argument("--disturbance", type=float, default=0.0,
                         help="constant disturbance torque [N m] (default 0)")
    p_paper.add_argument("--paper-structure", action="store_true",
                         help="the paper's own loop: the quasi-steady deflection follows the "
                              "commanded torque, no hub-load compensation (default: the "
                              "estimated torque and the design's compensation)")
    p_paper.set_defaults(func=_cmd_paper)

    for name, help_text in (
            ("montecarlo", "Monte Carlo over plant parameters, noise and disturbance with the "
                           "nominal design (resumable)"),
            ("sweep", "full-factorial sweep of the nominal design over a grid of plant "
                      "parameters (resumable)")):
        p_study = _add_loop_command(
            sub, name, help_text, out=name, seed=True,
            out_help=f"output folder; re-running resumes (default {name})")
        if name == "montecarlo":
            p_study.add_argument("--runs", type=int, default=100,
                                 help="number of runs (default 100)")
        else:
            p_study.add_argument("--grid", action="append", required=True,
                                 metavar="NAME=V1,V2,...",
                                 help="a parameter and its values, repeatable (the runs are "
                                      "every combination), e.g. tip_mass=0,0.1,0.2")
        p_study.add_argument("--sensor-noise", type=float, default=None, metavar="V",
                             help="RMS sensor-voltage noise of every run [V] (default: the "
                                  "--gains file's sensors, else drawn from 0 to 10 mV)"
                                  if name == "montecarlo" else
                                  "RMS sensor-voltage noise of every run [V] (default: the "
                                  "--gains file's sensors, else 0)")
        p_study.add_argument("--encoder-bits", type=int, default=None,
                             help="encoder resolution of every run in bits per turn, 0 for "
                                  "ideal (default: the --gains file's sensors, else ideal)")
        if name == "montecarlo":
            p_study.add_argument(
                "--default-distributions", action="store_true",
                help="with --gains: draw also the default distributions around the arm (hub "
                     "inertia +-20 %%, the payload from 0, modulus and density, PZT "
                     "coefficients, damping, a disturbance torque up to 0.05 N m) for what "
                     "the file's uncertainty leaves out (default: exactly the file's "
                     "uncertainty box and disturbance bound; without --gains the default "
                     "distributions are drawn)")
        p_study.add_argument("--jobs", type=int, default=1,
                             help="worker processes (default 1: in this process)")
        p_study.add_argument("--executor", choices=("process", "dask"), default="process",
                             help="where the workers run: processes on this machine (default) "
                                  "or a Dask cluster (needs: pip install "
                                  "\"smartbeam[distributed]\")")
        p_study.add_argument("--scheduler", default=None, metavar="ADDRESS",
                             help="Dask scheduler address, e.g. tcp://host:8786 (with "
                                  "--executor dask; default: a local cluster of --jobs "
                                  "workers)")
        p_study.add_argument("--chunk-size", type=int, default=100,
                             help="runs per chunk written to disk (default 100)")
        p_study.add_argument("--no-progress", action="store_true", help="no progress bar")
        p_study.set_defaults(func=_cmd_study)

    from .studies import CONTROLLERS

    p_cmp = _add_loop_command(
        sub, "compare", "PD (paper), LQR, PPF, SRF and no PZT control on the same maneuver "
                        "and plant, with modulus errors", out="compare")
    p_cmp.add_argument("--modulus-factors", type=float, nargs="+", default=[0.8, 1.0, 1.2],
                       help="plant modulus factors of the sensitivity study (default 0.8 1 1.2)")
    p_cmp.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS),
                       help="controllers to compare (default all)")
    p_cmp.set_defaults(func=_cmd_compare)

    p_exp = _add_loop_command(
        sub, "export", "the discrete controller as JSON for an embedded implementation, after "
                       "the sampling check and the certification at that rate", maneuver=False,
        out="controller.json", out_help="JSON file (default controller.json)",
        rate_help="sample rate of the exported controller [Hz] (default: the --gains file's, "
                  "else 10000)",
        plant_help="modes of the validation plant it is certified on (default: the --gains "
                   "file's, else 10)",
        unstable_help="export a controller whose loop is not certified stable")
    p_exp.add_argument("--force", action="store_true",
                       help="replace --out even if it is an input or a file of another kind")
    p_exp.add_argument("--format", choices=("json", "c"), default="json",
                       help="json: the controller as data (default); c: a C99 source and "
                            "header (--out FILE.c, default controller.c) with a test-vector "
                            "file and a test program")
    p_exp.add_argument("--real", choices=("double", "float"), default="double",
                       help="the C number type with --format c (default double)")
    p_exp.add_argument("--encoder-bits", type=int, default=None,
                       help="encoder resolution in bits per turn: the slow observer's "
                            "boundary layer is at least one step (default: the --gains "
                            "file's sensors, else 14)")
    p_exp.add_argument("--sensor-noise", type=float, default=None, metavar="V",
                       help="RMS sensor-voltage noise [V]: the fast observer's boundary layer "
                            "is at least 3 x it (default: the --gains file's sensors, else 0)")
    p_exp.set_defaults(func=_cmd_export)

    p_rob = _add_loop_command(
        sub, "robust", "robust analysis over a box of plant parameters: worst decay rate, "
                       "stability margin, maneuver peaks and spillover", maneuver=False,
        out="robust")
    p_rob.add_argument("--range", action="append", default=None, metavar="NAME=LOW,HIGH",
                       help="an uncertain parameter and its range, repeatable (NAME=PCT%% for "
                            "nominal +- PCT %%); default the --gains file's box, else "
                            "tip_mass=0,0.5 hub_inertia=0.05,0.5 youngs_modulus=20%%")
    p_rob.add_argument("--design", choices=("nominal", "robust"), default="nominal",
                       help="the default design (DEFAULT_REQUIREMENTS, nominal arm) or the "
                            "robust one for the whole box (ROBUST_REQUIREMENTS); default "
                            "nominal")
    p_rob.add_argument("--budget", type=int, default=200,
                       help="loop evaluations of the worst-case search (default 200)")
    p_rob.add_argument("--spillover-modes", type=int, nargs="*", default=[10, 20, 30],
                       help="plant mode counts of the spillover check (default 10 20 30)")
    p_rob.add_argument("--no-margin", action="store_true", help="skip the stability margin")
    p_rob.add_argument("--gains-out", default=None, metavar="FILE",
                       help="also write the analysed design as a gains file (refused if its "
                            "loop is unstable on the validation plant)")
    _add_loop_options(p_rob, gains=False)
    p_rob.set_defaults(func=_cmd_robust)

    p_fit = sub.add_parser(
        "fit", help="calibrate the arm to a measurement (natural frequencies, a free decay or "
                    "a frequency response): fitted values, intervals, a calibrated arm file",
        epilog="Free parameters: youngs_modulus, density, patch_youngs_modulus, "
               "patch_density, hub_inertia, tip_mass, tip_inertia, coupling_scale, "
               "modal_damping, modal_damping_1, modal_damping_2, ..., rayleigh_alpha, "
               "rayleigh_beta.")
    p_fit.add_argument("--arm", default=None, metavar="FILE",
                       help="the arm to calibrate (default ArmParameters.paper())")
    p_fit.add_argument("--data", required=True, metavar="FILE",
                       help="the measurement, CSV with a header row")
    p_fit.add_argument("--kind", required=True, choices=("frequencies", "free-decay", "frf"),
                       help="frequencies: frequency [Hz] (mode, damping optional); "
                            "free-decay: time [s], signal; frf: frequency [Hz] and real, imag "
                            "or magnitude, phase [deg]")
    p_fit.add_argument("--hub", required=True, choices=("free", "locked"),
                       help="locked: the hub was clamped (clamped-free beam); free: the arm "
                            "on its motor")
    p_fit.add_argument("--free", required=True, metavar="NAME,NAME",
                       help="the parameters to fit, comma separated")
    p_fit.add_argument("--input", default="v_pa", metavar="SIGNAL",
                       help="input of a frequency response: v_pa (default), tau, or "
                            "v_pa_patchN for a further actuator patch")
    p_fit.add_argument("--output", default="v_ps", metavar="SIGNAL",
                       help="output of a frequency response: v_ps (default), theta, tip, "
                            "or v_ps_patchN for a further sensor patch")
    p_fit.add_argument("--max-frequency", type=float, default=None, metavar="HZ",
                       help="highest mode frequency to identify in a free decay [Hz]")
    p_fit.add_argument("--decay-start", type=float, default=None, metavar="SECONDS",
                       help="fit a free decay from this time on [s] (its small-amplitude, "
                            "linear part, when the frequency drifts with the amplitude)")
    p_fit.add_argument("--decay-modes", type=int, default=None, metavar="N",
                       help="modes to identify in a free decay, 1 to 8 (default: every "
                            "visible one, at most 4, leaving out components weaker than a "
                            "tenth of the strongest or far from every model mode)")
    p_fit.add_argument("--modes", type=int, default=None,
                       help="assumed modes of the model (default: automatic)")
    p_fit.add_argument("--out", required=True, metavar="FILE",
                       help="the calibrated arm file (.toml or .json)")
    p_fit.add_argument("--report", default=None, metavar="FILE",
                       help="the fit's JSON report: values, intervals, conditioning, the "
                            "uncertainty box (default: OUT with suffix .calibration.json)")
    p_fit.add_argument("--figure", default=None, metavar="FILE",
                       help="figure of measured against model before and after (.png, .pdf)")
    p_fit.add_argument("--force", action="store_true",
                       help="replace --out or --report even if it is a file of another kind")
    p_fit.set_defaults(func=_cmd_fit)
    return parser


#: The number options of every command and their ranges, checked before any computation:
def _warning_printer(command):
    """``warnings.showwarning`` of the command line: one line per distinct warning."""
    seen = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text not in seen:
            seen.add(text)
            sys.stderr.write(f"smartbeam {command}: warning: {text}\n")

    return show


def _one_line(err):
    return " ".join(str(err).split())


def main(argv=None) -> int:
    """Entry point of the ``smartbeam`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    np.set_printoptions(precision=5, suppress=True)
    with warnings.catch_warnings():
        warnings.simplefilter("always", UserWarning)
        warnings.showwarning = _warning_printer(args.command)
        try:
            _check_args(args)
            return args.func(args)
        except UnstableLoopError as err:
            cert = getattr(err, "certificate", None)
            text = str(cert) if cert is not None else _one_line(err)
            hint = "; --allow-unstable runs it anyway" if hasattr(args, "allow_unstable") \
                else ""
            if args.command == "design":
                hint = (f"; nothing written to {args.out} (--allow-unstable writes it, "
                        "marked uncertified)")
            print(f"smartbeam {args.command}: error: {_one_line(text)} (smartbeam design "
                  f"--recommend-modes lists the certified decay per mode count){hint}",
                  file=sys.stderr)
            return 1
        except NoCertifiedDesignError as err:
            print(f"smartbeam {args.command}: error: no certified design for this arm and "
                  "these requirements", file=sys.stderr)
            for item in err.limits.values():
                print(f"  limit: {item['text']}", file=sys.stderr)
            for change in err.changes:
                print(f"  what works: {change['text']} (certified, worst decay "
                      f"{change['worst_decay']:.3g} 1/s)", file=sys.stderr)
            if not err.changes:
                print("  what works: none of the changes tried (slower move, narrower payload "
                      "range, higher voltage) certifies alone", file=sys.stderr)
            return 1
        except (ValueError, SmartbeamError) as err:
            if not isinstance(err, SmartbeamError) and _raised_by_library(err):
                return _internal_error(args.command, err)  # not a check of ours: a bug
            print(f"smartbeam {args.command}: error: {_one_line(err)}", file=sys.stderr)
            return 2
        except BrokenPipeError:  # the output was piped into `head` and closed: not an error
            return 0
        except OSError as err:
            where = f" {err.filename}" if err.filename else ""
            print(f"smartbeam {args.command}: error: cannot access{where}: "
                  f"{err.strerror or err}", file=sys.stderr)
            return 2
        except OverflowError as err:
            print(f"smartbeam {args.command}: error: a number is too large ({_one_line(err)}); "
                  "check the options' values", file=sys.stderr)
            return 2
        except MemoryError:
            print(f"smartbeam {args.command}: error: out of memory: lower --t-end, --rate, "
                  "--runs or --plant-modes", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print(f"smartbeam {args.command}: interrupted", file=sys.stderr)
            return 130
        except Exception as err:  # a bug: one line, not a traceback (SMARTBEAM_TRACEBACK=1)
            return _internal_error(args.command, err)


def _raised_by_library(err):
    """Whether ``err`` was raised inside another package (numpy, scipy, cvxpy, control,
    the standard library), not by one of smartbeam's own checks: then it is no user error
    the command found but a failure of the computation (exit status 3)."""
    import os

    tb = err.__traceback__
    last = None
    while tb is not None:
        last = tb
        tb = tb.tb_next
    if last is None:
        return False
    here = os.path.dirname(os.path.abspath(__file__))
    where = os.path.abspath(last.tb_frame.f_code.co_filename)
    return not where.startswith(here + os.sep)


def _internal_error(command, err):
    """An internal failure: one line on stderr (the traceback too with
    SMARTBEAM_TRACEBACK=1), exit status 3."""
    import os

    if os.environ.get("SMARTBEAM_TRACEBACK"):
        import traceback

        traceback.print_exception(err, file=sys.stderr)
    print(f"smartbeam {command}: internal error: {type(err).__name__}: "
          f"{_one_line(err)} (please report it; SMARTBEAM_TRACEBACK=1 shows the "
          "traceback)", file=sys.stderr)
    return 3


def run():
    """The ``smartbeam`` console script: :func:`main`, then a quick exit.

    By the time :func:`main` returns every file the command wrote is closed, so the
    process ends without tearing down its interpreter (:mod:`smartbeam._exit`). Code that
    calls :func:`main` itself keeps the normal exit.
    """
    from ._exit import exit_now

    try:
        code = main()
    except SystemExit as exc:  # argparse: --help, --version, a usage error
        code = exc.code
    if code is None:
        code = 0
    elif not isinstance(code, int):
        print(code, file=sys.stderr)
        code = 1
    exit_now(code)


if __name__ == "__main__":  # pragma: no cover
    run()
