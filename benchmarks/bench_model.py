"""Time building the assumed-modes model.

Budgets: 30 modes well under 50 ms (issue 2); with the truncation correction (the default,
``correction="static"``) 6 modes under 20 ms (issue 11). The in-band correction builds a
second, larger model for the modes left out and is timed too.

Run: python benchmarks/bench_model.py
"""

import statistics
import time

from smartbeam import ArmParameters, FlexibleArm


def best_of(fn, repeats=20):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times)


def main():
    params = ArmParameters.paper()
    FlexibleArm(params, 3)  # warm up imports and caches of numpy/scipy
    print(f"{'n_modes':>8s} {'correction':>11s} {'best [ms]':>10s} {'median [ms]':>12s}"
          "  (FlexibleArm(params, n, correction))")
    for n in (3, 6, 10, 30, 40):
        for correction in ("none", "static", "inband"):
            if correction == "inband" and n not in (3, 6):
                continue
            best, median = best_of(lambda n=n, c=correction: FlexibleArm(params, n, c))
            print(f"{n:>8d} {correction:>11s} {1e3 * best:>10.2f} {1e3 * median:>12.2f}")
    best, median = best_of(lambda: FlexibleArm(params, 10).linear_system())
    print(f"{'10 + ss':>8s} {'static':>11s} {1e3 * best:>10.2f} {1e3 * median:>12.2f}"
          "  (with linear_system())")
    best, median = best_of(lambda: FlexibleArm(params, 3).truncation_report(), repeats=3)
    print(f"{'3':>8s} {'report':>11s} {1e3 * best:>10.2f} {1e3 * median:>12.2f}"
          "  (truncation_report(), 40-mode reference)")


if __name__ == "__main__":
    main()
