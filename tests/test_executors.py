"""Batches and executors of the study runner: the same numbers to the last bit wherever
and in whatever order the batches run, resumes that lose nothing, and Dask for real.

The Dask tests need the ``distributed`` extra (``pip install -e ".[distributed]"``) and
are skipped without it. They start a LocalCluster of two worker processes (a few
seconds each: every worker imports smartbeam).
"""

import os
import pickle
import signal
import sys

import numpy as np
import pytest

from smartbeam import QuinticTrajectory
from smartbeam.cli import main
from smartbeam.loop.metrics import METRIC_NAMES
from smartbeam.studies import Uniform, controller_loops, monte_carlo, read_study, sweep
from smartbeam.studies.executors import LOCAL_CLUSTER_OPTIONS, check_executor, open_executor
from smartbeam.studies.runner import batch_runs

FAST = dict(plant_modes=4, sample_rate=2000.0, t_end=2.6)
DISTS = {"hub_inertia": Uniform(0.08, 0.12), "tip_mass": Uniform(0.0, 0.05),
         "sensor_noise": Uniform(0.0, 0.01), "disturbance_torque": Uniform(-0.05, 0.05)}
# 8 runs, one file per run, batches of 2 runs: four batches, each written as two chunks
STUDY = dict(distributions=DISTS, seed=11, chunk_size=1, batch_size=2, traces=True, **FAST)


class Stop(Exception):
    pass


@pytest.fixture(scope="module")
def design(design3):
    return design3


@pytest.fixture(scope="module")
def reference(design):
    """The study in this process."""
    return monte_carlo(8, design=design, **STUDY)


def assert_identical(a, b):
    """The same runs and the same numbers, to the last bit."""
    assert [r["parameters"] for r in a.records] == [r["parameters"] for r in b.records]
    assert [r["seed"] for r in a.records] == [r["seed"] for r in b.records]
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(a.metric(name), b.metric(name), err_msg=name)
    np.testing.assert_array_equal(a.diverged, b.diverged)
    if a.tip_traces is not None or b.tip_traces is not None:
        np.testing.assert_array_equal(a.tip_traces, b.tip_traces)


# --------------------------------------------------------------------------- batches
def test_batch_size_rule():
    assert batch_runs(1000, 100) == 500  # two batches of the default size
    assert batch_runs(200, 100) == 100  # a small study still makes two batches
    assert batch_runs(10_000, 100) == 500
    assert batch_runs(8, 1, batch_size=4) == 4
    assert batch_runs(8, 3, batch_size=4) == 6  # whole chunks
    assert batch_runs(1, 1) == 1
    with pytest.raises(ValueError, match="batch_size"):
        monte_carlo(2, batch_size=0, **FAST)


def test_study_below_two_chunks_is_shared_by_two_workers(design, tmp_path, monkeypatch):
    """A study of fewer than two chunks is split in half (two workers share it) when each
    half has at least MIN_SHARED_BATCH runs; each half is a chunk file of its own, every
    run once, and the folder reads back and resumes."""
    from smartbeam.studies import runner

    assert batch_runs(100, 100) == 50  # the default chunk: two batches, not one
    half = runner.MIN_SHARED_BATCH
    assert batch_runs(2 * half, 100) == half
    assert batch_runs(2 * half - 2, 100) == 100  # too small to share
    assert batch_runs(100, 100, batch_size=10) == 100  # an explicit size: whole chunks
    monkeypatch.setattr(runner, "MIN_SHARED_BATCH", 3)  # the same rule on a cheap study
    out = tmp_path / "study"
    res = monte_carlo(6, design=design, out=out, seed=3, **FAST)
    assert sorted(p.name for p in out.glob("runs-*.jsonl")) == [
        "runs-0000000-0000002.jsonl", "runs-0000003-0000005.jsonl"]
    assert [r["index"] for r in res.records] == list(range(6))
    again = monte_carlo(6, design=design, out=out, seed=3, **FAST)  # resumes: nothing to do
    np.testing.assert_array_equal(again.metric("tip_rms_after_tf_mm"),
                                  res.metric("tip_rms_after_tf_mm"))


def test_process_pool_gives_the_same_bits(reference, design):
    assert_identical(reference, monte_carlo(8, design=design, executor="process", jobs=2,
                                            **STUDY))


def test_loops_survive_pickling():
    """Every loop kind (they hold control.StateSpace systems, which the standard pickler
    refuses) pickles, and the copy simulates the same numbers to the last bit."""
    loops, _ = controller_loops(plant_modes=4, sample_rate=2000.0)
    traj = QuinticTrajectory.paper()
    for name, loop in loops.items():
        copy = pickle.loads(pickle.dumps(loop))
        assert type(copy) is type(loop), name
        np.testing.assert_array_equal(copy.simulate(traj, 2.2).outputs,
                                      loop.simulate(traj, 2.2).outputs, err_msg=name)
        sys = copy.plant.linear_system()
        assert sys.input_labels == loop.plant.linear_system().input_labels
        np.testing.assert_array_equal(sys.A, loop.plant.linear_system().A)


@pytest.mark.parametrize("kind", ["pd", pytest.param("ppf", marks=pytest.mark.slow)])
def test_process_pool_study_of_a_given_loop_equals_the_serial_one(kind):
    """``monte_carlo(loop=...)`` on a process pool: the loop travels to the workers."""
    loop = controller_loops(plant_modes=4, sample_rate=2000.0, controllers=(kind,))[0][kind]
    study = dict(distributions=DISTS, seed=3, chunk_size=1, batch_size=2, t_end=2.6,
                 traces=True)
    serial = monte_carlo(4, loop=loop, **study)
    pooled = monte_carlo(4, loop=loop, executor="process", jobs=2, **study)
    assert_identical(serial, pooled)
    assert pooled.info["loop"] == loop.kind


def test_interrupted_inside_a_batch_resumes_to_the_same_bits(reference, design, tmp_path):
    """A batch is always simulated whole: a resume that finds half of a batch on disk
    simulates it again (writing only the missing chunks), so the runs are the ones of the
    uninterrupted study, not of a smaller batch."""
    def interrupt(done, total):
        if done >= 1:  # one chunk of the first batch written, one still to write
            raise Stop

    with pytest.raises(Stop):
        monte_carlo(8, design=design, out=tmp_path, progress=interrupt, **STUDY)
    assert len(list(tmp_path.glob("runs-*.jsonl"))) == 1
    seen = []
    res = monte_carlo(8, design=design, out=tmp_path, progress=lambda d, n: seen.append(d),
                      **STUDY)
    assert seen == [1, 2, 3, 4, 5, 6, 7, 8]
    assert len(list(tmp_path.glob("runs-*.jsonl"))) == 8
    assert_identical(reference, res)
    assert_identical(reference, read_study(tmp_path))


def test_batches_finish_in_any_order(reference, design):
    """An executor that runs the batches last-submitted first."""
    import concurrent.futures

    class Reversed(concurrent.futures.Executor):
        def __init__(self):
            self.calls = []

        def submit(self, fn, *args):
            fut = concurrent.futures.Future()
            self.calls.append((fut, fn, args))
            if len(self.calls) == 4:  # the study's four batches, last first
                for f, g, a in reversed(self.calls):
                    f.set_result(g(*a))
            return fut

    pool = Reversed()
    assert_identical(reference, monte_carlo(8, design=design, executor=pool, **STUDY))
    assert len(pool.calls) == 4


def test_executor_arguments_are_checked():
    with pytest.raises(ValueError, match="executor must be"):
        check_executor("threads", None)
    with pytest.raises(ValueError, match="executor must be"):
        check_executor(object(), None)
    with pytest.raises(ValueError, match="jobs"):
        check_executor("process", 0)
    with pytest.raises(ValueError, match="needs executor='dask'"):
        monte_carlo(2, scheduler="tcp://localhost:8786", **FAST)
    with pytest.raises(ValueError, match="needs executor='dask'"):
        sweep({"tip_mass": [0.0]}, executor="process", scheduler="tcp://localhost:8786",
              **FAST)
    with open_executor(None) as pool:
        assert pool is None


def test_dask_without_the_extra_is_a_clear_error(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    with pytest.raises(ValueError, match=r"smartbeam\[distributed\]"):
        monte_carlo(2, executor="dask", **FAST)
    code = main(["montecarlo", "--runs", "2", "--executor", "dask", "--out", str(tmp_path),
                 "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "smartbeam[distributed]" in err[0]


def test_cli_scheduler_needs_dask(capsys, tmp_path):
    code = main(["montecarlo", "--runs", "2", "--scheduler", "tcp://localhost:8786",
                 "--out", str(tmp_path)])
    assert code == 2
    assert "executor='dask'" in capsys.readouterr().err


# ------------------------------------------------------------------------------ Dask
@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  **LOCAL_CLUSTER_OPTIONS) as lc:
        yield lc


@pytest.fixture(scope="module")
def process_reference(design):
    """The study on the process pool (the executor Dask must agree with)."""
    return monte_carlo(8, design=design, executor="process", jobs=2, **STUDY)


def test_dask_client_and_its_executor_give_the_process_pool_bits(cluster, design,
                                                                  process_reference):
    import distributed

    with distributed.Client(cluster) as client:
        by_client = monte_carlo(8, design=design, executor=client, **STUDY)
        by_executor = monte_carlo(8, design=design, executor=client.get_executor(), **STUDY)
        assert client.status == "running"  # a client passed in is left open
    assert_identical(process_reference, by_client)
    assert_identical(process_reference, by_executor)


@pytest.mark.slow  # a local Dask cluster, a worker killed: seconds of process start-up
def test_dask_worker_killed_mid_study_loses_nothing(cluster, design, process_reference,
                                                    tmp_path):
    """The worker processes killed while the study runs (the first batch is on disk, the
    next ones are running): Dask runs the lost batches again once the nannies have
    restarted the workers; every chunk is written, the numbers are the process pool's."""
    import distributed

    with distributed.Client(cluster) as client:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_workers(done, total):
            if done >= 2 and not killed:
                for pid in pids:
                    os.kill(pid, signal.SIGKILL)
                killed.extend(pids)

        res = monte_carlo(8, design=design, executor=client, out=tmp_path,
                          progress=kill_workers, **STUDY)
        assert killed
        assert set(client.run(os.getpid).values()).isdisjoint(killed)  # new processes
        client.wait_for_workers(2, timeout=60)  # the nanny brought it back
    assert len(list(tmp_path.glob("runs-*.jsonl"))) == 8
    assert_identical(process_reference, res)
    assert_identical(process_reference, read_study(tmp_path))


def test_dask_study_interrupted_and_resumed(cluster, design, process_reference, tmp_path):
    import distributed

    def interrupt(done, total):
        if done >= 4:
            raise Stop

    with distributed.Client(cluster) as client:
        with pytest.raises(Stop):
            monte_carlo(8, design=design, executor=client, out=tmp_path, progress=interrupt,
                        **STUDY)
        assert 4 <= len(list(tmp_path.glob("runs-*.jsonl"))) < 8
        res = monte_carlo(8, design=design, executor=client, out=tmp_path, **STUDY)
    assert_identical(process_reference, res)


@pytest.mark.slow  # two CLI studies, one on a process pool (the library's pool is tested)
def test_cli_process_pool_equals_one_process(tmp_path, capsys):
    """``--jobs 2``: the command's pool runs the study and draws the figures; the same
    study and the same figure files as with one process."""
    args = ["montecarlo", "--runs", "3", "--t-end", "2.5", "--plant-modes", "4", "--rate",
            "2000", "--no-progress", "--out"]
    assert main([*args, str(tmp_path / "pool"), "--jobs", "2"]) == 0
    assert main([*args, str(tmp_path / "one")]) == 0
    capsys.readouterr()
    assert_identical(read_study(tmp_path / "pool"), read_study(tmp_path / "one"))
    figures = sorted(p.name for p in (tmp_path / "one").glob("*.png"))
    assert figures and figures == sorted(p.name for p in (tmp_path / "pool").glob("*.png"))
    for name in figures:
        assert (tmp_path / "pool" / name).read_bytes() == (tmp_path / "one" / name).read_bytes()


@pytest.mark.slow  # the CLI starting a local Dask cluster (the library's is tested)
def test_cli_dask_local_cluster(tmp_path, capsys):
    """``--executor dask`` without a scheduler: a local cluster of --jobs workers."""
    pytest.importorskip("distributed")
    args = ["montecarlo", "--runs", "2", "--jobs", "2", "--executor", "dask", "--t-end", "2.5",
            "--plant-modes", "4", "--rate", "2000", "--no-progress", "--out", str(tmp_path)]
    assert main(args) == 0
    assert "2 runs, 0 diverged" in capsys.readouterr().out
    serial = main(args[:3] + args[7:-1] + [str(tmp_path / "serial")])
    assert serial == 0
    assert_identical(read_study(tmp_path), read_study(tmp_path / "serial"))
