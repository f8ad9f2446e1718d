"""Speed of the composite-loop simulator (issue 5).

One 5-second maneuver on the 10-mode plant with both observers at a 10 kHz control rate
(target < 0.25 s), measured side by side with control.input_output_response on the same
closed loop (control.interconnect of the same blocks), and `smartbeam paper` end to end.

The same run as a batch of one, ``simulate_batch([loop], ...)`` with every traced signal at
the full rate: with the numpy engine and, with numba installed (the fast extra), the
compiled one (issue 14's stretch target: 60 ms), and the largest difference of its tip
trace from ``loop.simulate``.

Run: python benchmarks/bench_simulate.py [--io-seconds T]
(--io-seconds shortens the python-control run, which costs about a millisecond per step;
its time is then scaled to 5 s and reported as an estimate.)
"""

import argparse
import subprocess
import sys
import tempfile
import time

import control
import numpy as np

from smartbeam.loop import simulate_batch
from smartbeam.loop.batch import _TRACE_NAMES
from smartbeam.loop.batch_compiled import COMPILED_AVAILABLE
from smartbeam.report.paper import paper_loop
from smartbeam.trajectory import QuinticTrajectory


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--io-seconds", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    start = time.perf_counter()
    loop = paper_loop(plant_modes=10, design_modes=3, sample_rate=10_000.0)
    build = time.perf_counter() - start
    traj = QuinticTrajectory.paper()
    loop.simulate(traj, 0.1)  # warm up
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        fast = loop.simulate(traj, 5.0)
        times.append(time.perf_counter() - start)
    ours = min(times)

    batch = {}
    for engine in ("numpy", "compiled") if COMPILED_AVAILABLE else ("numpy",):
        simulate_batch([loop], traj, 0.1, engine=engine)  # warm up (loads the compiled code)
        best = np.inf
        for _ in range(args.repeats):
            start = time.perf_counter()
            one = simulate_batch([loop], traj, 5.0, engine=engine, traces=_TRACE_NAMES,
                                 decimate=1)
            best = min(best, time.perf_counter() - start)
        batch[engine] = (best, np.max(np.abs(one.traces["tip"][0] - fast.outputs["tip"])))

    closed = loop.interconnect()
    t = np.arange(round(args.io_seconds * loop.sample_rate) + 1) * loop.dt
    u = np.vstack([*traj.sample(t), np.zeros((2, t.size))])
    start = time.perf_counter()
    ref = control.input_output_response(closed, t, u)
    io_time = time.perf_counter() - start
    io_5s = io_time * 5.0 / args.io_seconds
    n = t.size
    diff = np.max(np.abs(fast.outputs["tip"][:n] - ref.outputs["tip"]))

    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "smartbeam.cli", "paper", "--out", tmp],
                       check=True, capture_output=True)
        paper = time.perf_counter() - start

    steps = round(5.0 * loop.sample_rate)
    print(f"loop build (design + plant + discretisation)      {build:8.3f} s")
    print(f"smartbeam simulate, 5 s at 10 kHz, 10-mode plant  {ours:8.3f} s  "
          f"({1e6 * ours / steps:.2f} us/step, best of {args.repeats})")
    for engine, (best, tip_diff) in batch.items():
        print(f"simulate_batch of one run, engine {engine:8s}      {best:8.3f} s  "
              f"(every trace at 10 kHz; max |tip - simulate| {tip_diff:.1e} m)")
    if not COMPILED_AVAILABLE:
        print("numba is not installed: the compiled engine is not measured")
    label = "" if args.io_seconds == 5.0 else f" (scaled from {args.io_seconds:g} s)"
    print(f"control.input_output_response, same loop, 5 s    {io_5s:8.3f} s{label}")
    print(f"speed-up                                          {io_5s / ours:8.0f} x")
    print(f"max |tip difference| over the compared span        {diff:8.2e} m")
    print(f"smartbeam paper end to end (subprocess)           {paper:8.3f} s")


if __name__ == "__main__":
    main()
