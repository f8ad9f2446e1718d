"""Time the robust analysis and measure the robust design.

Run: python benchmarks/bench_robust.py [--repeats N] [--no-tradeoff] [--analysis-only]

* robust_analysis of the nominal and the robust design over the default box (payload
  0-0.5 kg, hub inertia 0.05-0.5 kg m^2, Young's modulus +-20 %) with a 10-mode plant
  at 10 kHz: wall and CPU time (aim: under 30 s for a 3-parameter box), loop
  evaluations, the worst decay rate (Lipschitz bound, worst case found), the margin;
* a 7 x 7 x 7 grid of the same box for each design: the grid's worst decay rate, which
  the worst case found must not exceed;
* the design times (nominal, robust) and the voltage certificates of the default design
  for a 0.2 kg payload and a 1 kg m^2 hub;
* the trade-off between robustness and the PZT's payoff (:data:`TRADEOFF`): for nominal and robust
  designs, the worst decay over the box (worst case found by robust_analysis and the
  grid's minimum), the nominal paper case's 0.5 % settling ratio without / with PZT
  and its peak PZT voltage (run_paper_case), and the spillover check (the weakest
  decay robust_analysis finds with 20 and 30 plant modes). ``--no-tradeoff`` skips it.
"""

import argparse
import itertools
import time
import warnings

import numpy as np

import smartbeam
from smartbeam.design import DEFAULT_REQUIREMENTS, ROBUST_REQUIREMENTS
from smartbeam.design.uncertainty import apply_plant_values
from smartbeam.report.paper import run_paper_case

BAND = "tip_settling_time_05pct_s"
#: The trade-off table: label, whether the design serves the box, design_all keywords
#: (v_max = 200 V, 3-mode model of the paper arm). The knobs that make the robust
#: design's worst decay reach 2 1/s (a stiff hub loop: the sliding surface's decay over
#: the inertia range, a fast slow observer) are those that take the ratio to 1, and
#: those that raise the ratio (a softer hub loop, a stronger PZT loop) break the decay.
TRADEOFF = (
    ("nominal: DEFAULT_REQUIREMENTS", False, DEFAULT_REQUIREMENTS),
    ("nominal: default, damping 0.2", False, {**DEFAULT_REQUIREMENTS, "min_damping": 0.2}),
    ("nominal: decay 6, damping 0.15, fast obs 30", False,
     {**DEFAULT_REQUIREMENTS, "decay_rate": 6.0, "min_damping": 0.15,
      "fast_observer_decay_rate": 30.0}),
    ("nominal: ROBUST_REQUIREMENTS", False, ROBUST_REQUIREMENTS),
    ("robust: ROBUST_REQUIREMENTS (target)", True, ROBUST_REQUIREMENTS),
    ("robust: slow observer 100 1/s", True,
     {**ROBUST_REQUIREMENTS, "slow_observer_decay_rate": 100.0}),
    ("robust SMC only: bw 6.5, damping 0.1, slow obs 100", True,
     {**ROBUST_REQUIREMENTS, "min_damping": 0.1, "bandwidth": 6.5,
      "slow_observer_decay_rate": 100.0, "robust_parts": ("sliding_mode",)}),
    ("robust SMC only: decay 4, damping 0.1", True,
     {**ROBUST_REQUIREMENTS, "decay_rate": 4.0, "min_damping": 0.1,
      "robust_parts": ("sliding_mode",)}),
    ("robust: slow observer 30 1/s", True,
     {**ROBUST_REQUIREMENTS, "slow_observer_decay_rate": 30.0}),
    ("robust: slow observer 20 1/s", True,
     {**ROBUST_REQUIREMENTS, "slow_observer_decay_rate": 20.0}),
    ("robust: slow observer 17 1/s", True,
     {**ROBUST_REQUIREMENTS, "slow_observer_decay_rate": 17.0}),
    ("robust: sliding_decay_rate 2.5", True,
     {**ROBUST_REQUIREMENTS, "sliding_decay_rate": 2.5}),
    ("robust SMC only: decay 6, damping 0.15, fast obs 20", True,
     {**ROBUST_REQUIREMENTS, "decay_rate": 6.0, "min_damping": 0.15,
      "fast_observer_decay_rate": 20.0, "robust_parts": ("sliding_mode",)}),
    ("robust: fast obs 20 1/s (robust observer)", True,
     {**ROBUST_REQUIREMENTS, "fast_observer_decay_rate": 20.0}),
)


def grid_worst(design, params, box, points=7):
    loop = smartbeam.build_loop(design, params, plant_modes=10, certify="off")
    g = np.linspace(0.0, 1.0, points)
    plants = smartbeam.FlexibleArm.many(  # the grid's plants built together
        [apply_plant_values(params, box.point(u)) for u in itertools.product(*(g,) * box.dim)],
        10)
    return min(-np.max(loop.replace(plant=plant).linearized_poles().real) for plant in plants)


def tradeoff(params, model, box, points):
    """Print the :data:`TRADEOFF` table (see the module docstring)."""
    print("trade-off (3-mode design, 200 V; decay over the box with a 10-mode plant; "
          "ratio: nominal paper case, 0.5 % band, without / with PZT):")
    print(f"  {'configuration':<52s} {'worst':>7s} {'grid':>7s} {'ratio':>6s} "
          f"{'with s':>7s} {'w/o s':>7s} {'peak V':>7s} {'20/30 modes':>12s}")
    for label, robust, kw in TRADEOFF:
        design = smartbeam.design_all(model, v_max=200.0, uncertainty=box if robust else None,
                                      **kw)
        m = run_paper_case(params, design=design, certify="off").metrics
        rep = smartbeam.robust_analysis(design, params, box, margin=False, maneuver=False)
        spill = min(min(s["min_decay"], s["worst_case_decay"]) for s in rep.spillover
                    if s["plant_modes"] > 10)
        print(f"  {label:<52s} {rep.decay_upper_bound:7.3f} "
              f"{grid_worst(design, params, box, points):7.3f} "
              f"{m['pzt_settling_ratio'][BAND]:6.2f} {m[BAND]['with_pzt']:7.3f} "
              f"{m[BAND]['without_pzt']:7.3f} {m['peak_voltage_V']:7.1f} {spill:12.3f}")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--grid", type=int, default=7, help="grid points per parameter")
    parser.add_argument("--no-tradeoff", action="store_true",
                        help="skip the trade-off table (about 2 minutes)")
    parser.add_argument("--analysis-only", action="store_true",
                        help="time robust_analysis alone: no grid, certificates or trade-off "
                             "(the times of every repeat; the first of a process includes "
                             "loading the compiled engine for the maneuver)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    params = smartbeam.ArmParameters.paper()
    model = smartbeam.split(smartbeam.FlexibleArm(params, 3))
    box = smartbeam.default_uncertainty(params)
    t0 = time.perf_counter()
    nominal = smartbeam.design_all(model, v_max=200.0, **ROBUST_REQUIREMENTS)
    t1 = time.perf_counter()
    robust = smartbeam.design_all(model, v_max=200.0, uncertainty=box, **ROBUST_REQUIREMENTS)
    t2 = time.perf_counter()
    print(f"box: {box}")
    print(f"design: nominal {t1 - t0:.2f} s, robust {t2 - t1:.2f} s")
    print(f"{'design':<8s} {'wall s':>7s} {'cpu s':>7s} {'evals':>6s} {'nominal':>8s} "
          f"{'lower':>7s} {'worst':>7s} {'grid':>7s} {'margin':>14s}")
    for name, design in (("nominal", nominal), ("robust", robust)):
        times = []
        for _ in range(args.repeats):
            rep = smartbeam.robust_analysis(design, params, box)
            times.append((rep.timing["total_s"], rep.timing["cpu_s"]))
        if args.analysis_only:
            print(f"{name:<8s} " + "  ".join(f"{w:.2f}/{c:.2f}" for w, c in times)
                  + f" s (wall/cpu), {rep.timing['n_evaluations']} evaluations, worst "
                  f"{rep.decay_upper_bound:.6f}, lower {rep.decay_lower_estimate:.6f}, margin "
                  f"{rep.margin['lower']:.6g}-{rep.margin['upper']:.6g}")
            continue
        grid = grid_worst(design, params, box, args.grid)
        m = rep.margin
        print(f"{name:<8s} {rep.timing['total_s']:7.1f} {rep.timing['cpu_s']:7.1f} "
              f"{rep.timing['n_evaluations']:6d} {rep.nominal_decay:8.3f} "
              f"{rep.decay_lower_estimate:7.3f} {rep.decay_upper_bound:7.3f} {grid:7.3f} "
              f"{m['lower']:6.3g}-{m['upper']:<6.3g}")
    if args.analysis_only:
        return
    print("default design at 200 V (voltage certificates):")
    for values in ({}, {"tip_mass": 0.2}, {"hub_inertia": 0.05}, {"hub_inertia": 1.0}):
        fast = smartbeam.default_design(smartbeam.split(smartbeam.FlexibleArm(
            params.replace(**values), 3))).fast_feedback
        a = fast.achieved
        print(f"  {values!s:24s} ellipsoid {a['peak_voltage_bound']:6.1f} V  vertex peak "
              f"{a['peak_voltage']:6.1f} V  maneuver peak {a['maneuver_peak_voltage']:6.1f} V"
              f"  -> {a['voltage_certificate']}")
    if not args.no_tradeoff:
        tradeoff(params, model, box, args.grid)


if __name__ == "__main__":
    main()
