"""CPU seconds and wall time of ``smartbeam montecarlo`` end to end, paired against a
baseline checkout, and the fixed and per-run cost fitted over the study size.

Every command runs in a fresh process; its CPU time is that of the whole process tree
(pool workers included: this script is their subreaper on Linux, so workers that outlive
the command are counted too). On a shared machine the wall times move with the others'
load; the CPU seconds and the paired ratios (this checkout / the baseline, pair by pair)
are the figures that carry.

``--parts`` instead splits the CPU time of this checkout: a 1000-run study in one
process with the time of its parts (the command's imports, loading the compiled kernel,
the design, each run's plant and loop, the batched simulation and, within it, the
compiled steps, the reduction and the noise), and the fixed cost of the pool
(``--runs 2`` with ``--jobs 2`` against ``--jobs 1``); with ``--baseline`` the parts of
both checkouts in turn, ``--pairs`` times.

Run: git worktree add /tmp/smartbeam-base <commit>
     python benchmarks/bench_montecarlo_cpu.py --baseline /tmp/smartbeam-base
        [--pairs 2] [--runs 100 1000 10000] [--jobs 2]
     python benchmarks/bench_montecarlo_cpu.py --parts [--baseline /tmp/smartbeam-base]
"""

from __future__ import annotations

import argparse
import ctypes
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _subreaper():
    """Become the reaper of orphaned descendants (Linux), so that their CPU time counts."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass


def run(tree, runs, jobs, out, extra=()):
    """(wall [s], CPU [s]) of one ``smartbeam montecarlo`` of the checkout ``tree`` (with
    the further options ``extra``)."""
    shutil.rmtree(out, ignore_errors=True)
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "smartbeam", "montecarlo", "--runs",
                           str(runs), "--jobs", str(jobs), "--out", str(out), "--no-progress",
                           *extra],
                          env=env, capture_output=True, text=True, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - start
    while True:  # every descendant reaped: its CPU time is in RUSAGE_CHILDREN
        try:
            os.wait()
        except ChildProcessError:
            break
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


PARTS = r"""
import tempfile, time, warnings
warnings.simplefilter("ignore")
T = time.process_time
t0 = T()
import smartbeam.cli  # noqa: F401  (the command's imports)
from smartbeam import ArmParameters, FlexibleArm, split
from smartbeam.design import default_design
from smartbeam.loop import base, batch_compiled
from smartbeam.studies import monte_carlo, runner, write_study_figures
t1 = T()
spent = {}
def timed(owner, name, label):
    if not hasattr(owner, name):  # not in this checkout
        return
    f = getattr(owner, name)
    def wrapper(*args, **kwargs):
        start = T()
        try:
            return f(*args, **kwargs)
        finally:
            spent[label] = spent.get(label, 0.0) + T() - start
    wrapper.__dict__.update({k: getattr(f, k) for k in ("many",) if hasattr(f, k)})
    setattr(owner, name, wrapper)
timed(runner, "FlexibleArm", "plant")
timed(runner, "_batch_plants", "plant")
timed(base.SampledLoop, "replace", "loop")
timed(runner, "simulate_batch", "simulation")
from smartbeam.loop import batch, batch_engines
timed(batch_engines.CompiledSteps, "steps", "compiled steps")
timed(batch_engines.CompiledReducer, "reduce", "reduction")
timed(batch._NoiseStreams, "block", "noise and torque")
batch_compiled.load_compiled()
t2 = T()
design = default_design(split(FlexibleArm(ArmParameters.paper(), 3)))
t3 = T()
out = tempfile.mkdtemp()
res = monte_carlo(1000, seed=0, executor=None, out=out, plant_modes=10, sample_rate=1e4,
                  t_end=5.0, traces=True, design=design)
t4 = T()
write_study_figures(res, out)
t5 = T()
print(f"imports {t1 - t0:.2f} s, compiled kernel {t2 - t1:.2f} s, design {t3 - t2:.2f} s, "
      f"figures {t5 - t4:.2f} s; per run: " + ", ".join(
          f"{k} {1e3 * v / len(res):.2f} ms" for k, v in spent.items()))
"""


def parts(tree=ROOT, pool=True):
    """The parts of a study's CPU time (of the checkout ``tree``), and the pool's fixed
    cost."""
    env = dict(os.environ, PYTHONPATH=str(tree), MPLBACKEND="Agg")
    print(subprocess.run([sys.executable, "-c", PARTS], env=env, capture_output=True,
                         text=True, check=True, cwd=tempfile.gettempdir()).stdout.strip(),
          flush=True)
    if not pool:
        return
    with tempfile.TemporaryDirectory() as tmp:
        one = run(tree, 2, 1, Path(tmp) / "one")[1]
        two = run(tree, 2, 2, Path(tmp) / "two")[1]
    print(f"pool of 2 workers: {two - one:.2f} CPU s (--runs 2: --jobs 2 {two:.2f}, "
          f"--jobs 1 {one:.2f})")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", help="checkout of the baseline commit")
    parser.add_argument("--parts", action="store_true", help="split this checkout's CPU time")
    parser.add_argument("--pairs", type=int, default=2)
    parser.add_argument("--runs", type=int, nargs="+", default=[100, 1000, 10_000])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    _subreaper()
    if args.parts and args.baseline:  # the parts of both checkouts, in turn
        for _ in range(args.pairs):
            for side, tree in (("A", ROOT), ("B", Path(args.baseline).resolve())):
                print(f"{side}: ", end="", flush=True)
                parts(tree, pool=False)
        return
    if args.parts:
        parts()
        return
    if not args.baseline:
        parser.error("--baseline DIR is needed (or --parts)")
    base = Path(args.baseline).resolve()
    print(f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory() as tmp:
        rows = {}
        for n in args.runs:
            rows[n] = {"A": [], "B": []}
            for _ in range(args.pairs if n == 1000 else 1):
                for side, tree in (("A", ROOT), ("B", base)):
                    if side == "B" and n != 1000:
                        continue
                    wall, cpu = run(tree, n, args.jobs, Path(tmp) / side)
                    rows[n][side].append((wall, cpu))
                    print(f"{side} {n:6d} runs, {args.jobs} jobs: wall {wall:7.2f} s, "
                          f"CPU {cpu:7.2f} s", flush=True)
        pairs = list(zip(rows[1000]["A"], rows[1000]["B"], strict=True)) if 1000 in rows \
            else []
        if pairs:
            cpu_ratio = [a[1] / b[1] for a, b in pairs]
            wall_ratio = [a[0] / b[0] for a, b in pairs]
            print(f"1000 runs, A / B per pair: CPU {' '.join(f'{r:.2f}' for r in cpu_ratio)} "
                  f"(median {statistics.median(cpu_ratio):.2f}); wall "
                  f"{' '.join(f'{r:.2f}' for r in wall_ratio)}")
        points = [(n, c) for n, r in rows.items() for _, c in r["A"]]
        walls = [(n, w) for n, r in rows.items() for w, _ in r["A"]]
        if len({n for n, _ in points}) > 1:
            for label, pts in (("CPU", points), ("wall", walls)):
                x = np.array([p[0] for p in pts], dtype=float)
                y = np.array([p[1] for p in pts])
                per_run, fixed = np.polyfit(x, y, 1)
                print(f"fit A, {label}: {fixed:.2f} s fixed + {1e3 * per_run:.2f} ms per run")


if __name__ == "__main__":
    main()
