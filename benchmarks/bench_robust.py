"""Time the robust analysis and measure issue 12's targets.

Run: python benchmarks/bench_robust.py [--repeats N]

* robust_analysis of the nominal and the robust design over the default box (payload
  0-0.5 kg, hub inertia 0.05-0.5 kg m^2, Young's modulus +-20 %) with a 10-mode plant
  at 10 kHz: wall and CPU time (issue target: under 30 s for a 3-parameter box), loop
  evaluations, the worst decay rate (Lipschitz bound, worst case found), the margin;
* a 7 x 7 x 7 grid of the same box for each design: the grid's worst decay rate, which
  the worst case found must not exceed;
* the design times (nominal, robust) and the voltage certificates of the default design
  for a 0.2 kg payload and a 1 kg m^2 hub.
"""

import argparse
import itertools
import time
import warnings

import numpy as np

import smartbeam
from smartbeam.design import ROBUST_REQUIREMENTS
from smartbeam.design.uncertainty import apply_plant_values


def grid_worst(design, params, box, points=7):
    loop = smartbeam.build_loop(design, params, plant_modes=10, certify="off")
    g = np.linspace(0.0, 1.0, points)
    worst = np.inf
    for u in itertools.product(*(g,) * box.dim):
        plant = smartbeam.FlexibleArm(apply_plant_values(params, box.point(u)), 10)
        worst = min(worst, -np.max(loop.replace(plant=plant).linearized_poles().real))
    return worst


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--grid", type=int, default=7, help="grid points per parameter")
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
        for _ in range(args.repeats):
            rep = smartbeam.robust_analysis(design, params, box)
        grid = grid_worst(design, params, box, args.grid)
        m = rep.margin
        print(f"{name:<8s} {rep.timing['total_s']:7.1f} {rep.timing['cpu_s']:7.1f} "
              f"{rep.timing['n_evaluations']:6d} {rep.nominal_decay:8.3f} "
              f"{rep.decay_lower_bound:7.3f} {rep.decay_upper_bound:7.3f} {grid:7.3f} "
              f"{m['lower']:6.3g}-{m['upper']:<6.3g}")
    print("default design at 200 V (voltage certificates):")
    for values in ({}, {"tip_mass": 0.2}, {"hub_inertia": 0.05}, {"hub_inertia": 1.0}):
        fast = smartbeam.default_design(smartbeam.split(smartbeam.FlexibleArm(
            params.replace(**values), 3))).fast_feedback
        a = fast.achieved
        print(f"  {values!s:24s} ellipsoid {a['peak_voltage_bound']:6.1f} V  vertex peak "
              f"{a['peak_voltage']:6.1f} V  maneuver peak {a['maneuver_peak_voltage']:6.1f} V"
              f"  -> {a['voltage_certificate']}")


if __name__ == "__main__":
    main()
