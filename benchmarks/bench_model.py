"""Time building the assumed-modes model (issue 2: 30 modes well under 50 ms).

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
    print(f"{'n_modes':>8s} {'best [ms]':>10s} {'median [ms]':>12s}  (FlexibleArm(params, n))")
    for n in (3, 6, 10, 30, 40):
        best, median = best_of(lambda n=n: FlexibleArm(params, n))
        print(f"{n:>8d} {1e3 * best:>10.2f} {1e3 * median:>12.2f}")
    best, median = best_of(lambda: FlexibleArm(params, 10).linear_system())
    print(f"{'10 + ss':>8s} {1e3 * best:>10.2f} {1e3 * median:>12.2f}  (with linear_system())")


if __name__ == "__main__":
    main()
