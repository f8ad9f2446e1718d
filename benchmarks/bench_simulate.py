"""Speed of the composite-loop simulator (issue 5).

One 5-second maneuver on the 10-mode plant with both observers at a 10 kHz control rate
(target < 0.25 s), measured side by side with control.input_output_response on the same
closed loop (control.interconnect of the same blocks), and `smartbeam paper` end to end.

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
    label = "" if args.io_seconds == 5.0 else f" (scaled from {args.io_seconds:g} s)"
    print(f"control.input_output_response, same loop, 5 s    {io_5s:8.3f} s{label}")
    print(f"speed-up                                          {io_5s / ours:8.0f} x")
    print(f"max |tip difference| over the compared span        {diff:8.2e} m")
    print(f"smartbeam paper end to end (subprocess)           {paper:8.3f} s")


if __name__ == "__main__":
    main()
