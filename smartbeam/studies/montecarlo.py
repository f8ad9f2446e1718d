"""Uncertainty studies: Monte Carlo and grid sweeps of the designed loop on perturbed plants.

The controller and observers stay the nominal design (:func:`smartbeam.design.default_design`
on the nominal parameters); only the plant, the measurement noise and the
disturbance change from run to run -- the robustness question. (Two controller
scalars of the slow law, ``boundary_layer`` and ``switching_gain``, can be
varied too, for the sliding-mode study.)

Reproducibility
    Run ``i`` of a study draws its parameters from
    ``numpy.random.SeedSequence(seed, spawn_key=(i, 0))`` and its noise seed
    from ``spawn_key=(i, 1)``: the results depend on the seed and the run
    index only, not on the chunking, the executor or the order in which
    chunks finish. A study can therefore be extended (more runs, same seed)
    or resumed.

Incremental results
    With ``out=DIR`` every finished chunk of runs is written at once, as
    ``DIR/runs-<first>-<last>.jsonl`` (one JSON object per run; ``NaN`` is
    written as ``null`` and infinities as ``"inf"``) plus
    ``runs-<first>-<last>.npz`` with the decimated tip traces if requested.
    ``DIR/study.json`` records the study's settings. Re-running the same
    call skips the runs already on disk; an interrupted study keeps every
    chunk that finished.

Scale-out
    ``executor`` is any :class:`concurrent.futures.Executor`: ``None`` runs
    the chunks in this process, ``'process'`` uses a
    :class:`~concurrent.futures.ProcessPoolExecutor` with ``jobs`` workers
    (started with ``spawn``, with single-threaded BLAS: one process per core is
    faster than BLAS threads competing for the cores -- when passing your own
    process pool, set ``OPENBLAS_NUM_THREADS=1`` for its workers too), and an
    executor object is used as given (and not shut down). A Dask cluster works
    unchanged through its executor::

        from dask.distributed import Client
        client = Client("scheduler-address:8786")   # or Client() for a local cluster
        result = monte_carlo(10_000, executor=client.get_executor(), out="mc")

    Results are written by the calling process, so workers need no shared
    file system; they need smartbeam installed.

Figures are in the ``plot_*`` functions at the end: each takes a
:class:`StudyResult` and returns a :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import itertools
import json
import math
import multiprocessing
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..design import default_design
from ..loop.batch import simulate_batch
from ..loop.composite import CompositeLoop
from ..loop.disturbances import Disturbances
from ..loop.factory import build_loop
from ..loop.laws import CompositeController
from ..loop.metrics import METRIC_NAMES
from ..model.arm import FlexibleArm
from ..model.parameters import ArmParameters
from ..model.timescale import split
from ..trajectory import QuinticTrajectory

__all__ = [
    "DEFAULT_DISTRIBUTIONS",
    "PARAMETERS",
    "Normal",
    "SlidingModeStudy",
    "StudyResult",
    "Uniform",
    "default_distributions",
    "monte_carlo",
    "nominal_values",
    "plot_histograms",
    "plot_metric_vs_parameter",
    "plot_sliding_mode_study",
    "plot_tip_envelope",
    "sliding_mode_study",
    "summarize",
    "sweep",
    "write_study_figures",
]

_FORMAT = 1

#: Parameters a study can vary: name -> (what it changes, unit). ``d31`` and
#: ``permittivity`` change both PZT patches; ``disturbance_torque`` is the
#: constant hub torque of :class:`~smartbeam.loop.disturbances.Disturbances` (from
#: ``torque_start`` on); ``boundary_layer`` and ``switching_gain`` are the slow
#: sliding-mode law's alpha and k (controller, not plant).
PARAMETERS = {
    "hub_inertia": ("plant: hub inertia I_h", "kg m^2"),
    "tip_mass": ("plant: tip payload", "kg"),
    "youngs_modulus": ("plant: beam Young's modulus", "Pa"),
    "density": ("plant: beam density", "kg/m^3"),
    "d31": ("plant: PZT d31 of both patches", "m/V"),
    "permittivity": ("plant: PZT permittivity eps33 of both patches", "F/m"),
    "modal_damping": ("plant: modal damping ratio", "-"),
    "sensor_noise": ("measurement: RMS sensor-voltage noise", "V"),
    "encoder_resolution": ("measurement: encoder step", "rad"),
    "disturbance_torque": ("disturbance: constant hub torque", "N m"),
    "torque_noise": ("disturbance: RMS hub torque noise", "N m"),
    "boundary_layer": ("controller: sliding-mode boundary layer alpha", "rad/s"),
    "switching_gain": ("controller: sliding-mode switching gain k", "N m"),
}


@dataclass(frozen=True)
class Uniform:
    """Uniform distribution on ``[low, high]``.

    Examples
    --------
    >>> Uniform(1.0, 2.0).sample(np.random.default_rng(0)) < 2.0
    True
    """

    low: float
    high: float

    def __post_init__(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(f"Uniform needs finite low <= high, got low={self.low!r}, "
                             f"high={self.high!r}")

    def sample(self, rng):
        """One draw."""
        return float(rng.uniform(self.low, self.high))

    def to_dict(self):
        """JSON form."""
        return {"type": "Uniform", "low": self.low, "high": self.high}


@dataclass(frozen=True)
class Normal:
    """Normal distribution, truncated to ``[low, high]`` by rejection.

    Examples
    --------
    >>> d = Normal(1.0, 0.1, low=0.0)
    >>> round(d.sample(np.random.default_rng(0)), 4)
    1.0126
    """

    mean: float
    std: float
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self):
        if not (math.isfinite(self.mean) and math.isfinite(self.std) and self.std >= 0):
            raise ValueError(f"Normal needs a finite mean and a finite std >= 0, got "
                             f"mean={self.mean!r}, std={self.std!r}")
        if not self.low < self.high or not self.low <= self.mean <= self.high:
            raise ValueError(f"Normal needs low < high with the mean inside, got low="
                             f"{self.low!r}, mean={self.mean!r}, high={self.high!r}")

    def sample(self, rng):
        """One draw (redrawn until inside the bounds)."""
        for _ in range(10_000):
            value = float(rng.normal(self.mean, self.std))
            if self.low <= value <= self.high:
                return value
        raise ValueError(f"Normal({self.mean!r}, {self.std!r}) almost never falls in "
                         f"[{self.low!r}, {self.high!r}]")

    def to_dict(self):
        """JSON form (infinite bounds as strings)."""
        return {"type": "Normal", "mean": self.mean, "std": self.std,
                "low": _json_float(self.low), "high": _json_float(self.high)}


def default_distributions(params: ArmParameters | None = None):
    """The default Monte Carlo distributions around ``params`` (default the paper's).

    Hub inertia +-20 % (uniform; the design assumes 10 % on the total inertia, of
    which the hub is about a third), a tip payload of 0 to 50 g (up to +16 % of
    the rigid inertia, beyond the design's 10 %), beam modulus and density
    normal with 3 % and 2 % standard deviation, PZT d31 and permittivity 10 %,
    modal damping 0.2-1 %, sensor noise up to 10 mV RMS and a constant
    disturbance torque within the sliding-mode design's bound of 0.05 N m.

    Examples
    --------
    >>> d = default_distributions()
    >>> d["hub_inertia"].high, d["tip_mass"]
    (0.12, Uniform(low=0.0, high=0.05))
    """
    p = ArmParameters.paper() if params is None else params
    out = {
        "hub_inertia": Uniform(0.8 * p.hub_inertia, 1.2 * p.hub_inertia),
        "tip_mass": Uniform(p.tip_mass, p.tip_mass + 0.05),
        "youngs_modulus": Normal(p.beam.youngs_modulus, 0.03 * p.beam.youngs_modulus, low=0.0),
        "density": Normal(p.beam.density, 0.02 * p.beam.density, low=0.0),
        "modal_damping": Uniform(0.4 * p.modal_damping, min(2.0 * p.modal_damping, 0.999)),
        "sensor_noise": Uniform(0.0, 0.01),
        "disturbance_torque": Uniform(-0.05, 0.05),
    }
    patch = p.actuator or p.sensor
    if patch is not None:
        out["d31"] = Normal(patch.d31, 0.1 * abs(patch.d31),
                            **({"high": 0.0} if patch.d31 < 0 else {"low": 0.0}))
        out["permittivity"] = Normal(patch.permittivity, 0.1 * patch.permittivity, low=0.0)
    return dict(sorted(out.items()))


#: :func:`default_distributions` of :meth:`ArmParameters.paper`.
DEFAULT_DISTRIBUTIONS = default_distributions()


def nominal_values(params: ArmParameters | None = None):
    """Nominal value of every name of :data:`PARAMETERS` (plant, noise and disturbance 0).

    Examples
    --------
    >>> nominal_values()["hub_inertia"]
    0.1
    """
    p = ArmParameters.paper() if params is None else params
    patch = p.actuator or p.sensor
    return {
        "hub_inertia": p.hub_inertia, "tip_mass": p.tip_mass,
        "youngs_modulus": p.beam.youngs_modulus, "density": p.beam.density,
        "d31": None if patch is None else patch.d31,
        "permittivity": None if patch is None else patch.permittivity,
        "modal_damping": p.modal_damping, "sensor_noise": 0.0, "encoder_resolution": 0.0,
        "disturbance_torque": 0.0, "torque_noise": 0.0,
        "boundary_layer": None, "switching_gain": None,
    }


def _check_names(names, what):
    for name in names:
        if name not in PARAMETERS:
            raise ValueError(f"{what} names an unknown parameter {name!r}; allowed: "
                             f"{sorted(PARAMETERS)}")


# ------------------------------------------------------------------------ JSON helpers
def _json_float(x):
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def _from_json_float(x):
    if x is None:
        return math.nan
    if isinstance(x, str):
        return float(x)
    return float(x)


def _dist_from_dict(d):
    kind = d.get("type")
    if kind == "Uniform":
        return Uniform(d["low"], d["high"])
    if kind == "Normal":
        return Normal(d["mean"], d["std"], _from_json_float(d["low"]),
                      _from_json_float(d["high"]))
    raise ValueError(f"unknown distribution type {kind!r}")


# ----------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class _Spec:
    """Everything a worker needs to build and run a chunk (picklable)."""

    params: ArmParameters
    design: object
    design_modes: int
    plant_modes: int
    sample_rate: float
    theta_f_deg: float
    t_f: float
    t_end: float
    torque_start: float
    pzt: bool
    trace_decimate: int | None

    def settings(self):
        return {"design_modes": self.design_modes, "plant_modes": self.plant_modes,
                "sample_rate_Hz": self.sample_rate, "theta_f_deg": self.theta_f_deg,
                "t_f": self.t_f, "t_end": self.t_end, "torque_start": self.torque_start,
                "pzt": self.pzt, "trace_decimate": self.trace_decimate}


def _apply(params, values):
    """Plant parameters with the plant entries of ``values`` applied."""
    p = params
    top = {k: values[k] for k in ("hub_inertia", "tip_mass", "modal_damping") if k in values}
    beam = {k: values[k] for k in ("youngs_modulus", "density") if k in values}
    patch = {k: values[k] for k in ("d31", "permittivity") if k in values}
    if beam:
        top["beam"] = dataclasses.replace(p.beam, **beam)
    if patch:
        for name in ("actuator", "sensor"):
            if getattr(p, name) is not None:
                top[name] = dataclasses.replace(getattr(p, name), **patch)
    return dataclasses.replace(p, **top) if top else p


def _disturbances(values, seed, torque_start):
    return Disturbances(
        sensor_noise=float(values.get("sensor_noise", 0.0)),
        encoder_resolution=float(values.get("encoder_resolution", 0.0)),
        torque=float(values.get("disturbance_torque", 0.0)),
        torque_start=float(torque_start),
        torque_noise=float(values.get("torque_noise", 0.0)),
        seed=int(seed),
    )


def _check_values(params, values, torque_start, what):
    """Raise ValueError, naming ``what``, if ``values`` cannot build a run at all.

    Settings that are invalid for every run must fail the study up front, not give a
    study of failed runs; only random draws may fail one run at a time.
    """
    try:
        _apply(params, values)
        _disturbances(values, 0, torque_start)
        for name in ("boundary_layer", "switching_gain"):
            if name in values:
                value = float(values[name])
                if not math.isfinite(value) or value < 0 or (name == "boundary_layer"
                                                             and value == 0):
                    bound = "> 0" if name == "boundary_layer" else ">= 0"
                    raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    except ValueError as err:
        raise ValueError(f"{what}: {err}") from None


def _fails(params, values):
    try:
        _check_values(params, values, 0.0, "")
    except ValueError:
        return True
    return False


def _run_chunk(spec: _Spec, runs):
    """Build and simulate one chunk: runs = [(index, values, noise_seed), ...].

    Returns (records, traces or None). Top level, so that process pools can pickle it.
    """
    nominal = build_loop(spec.design, spec.params, plant_modes=spec.plant_modes,
                         pzt=spec.pzt, sample_rate=spec.sample_rate)
    traj = QuinticTrajectory.from_degrees(0.0, spec.theta_f_deg, spec.t_f)
    loops, dists, ok, records = [], [], [], []
    for index, values, noise_seed in runs:
        rec = {"index": int(index), "parameters": {k: float(v) for k, v in values.items()},
               "seed": int(noise_seed)}
        try:
            plant_params = _apply(spec.params, values)
            slow = nominal.controller.slow
            if "boundary_layer" in values or "switching_gain" in values:
                slow = dataclasses.replace(
                    slow, boundary_layer=float(values.get("boundary_layer",
                                                          slow.boundary_layer)),
                    switching_gain=float(values.get("switching_gain", slow.switching_gain)))
            loop = CompositeLoop(FlexibleArm(plant_params, spec.plant_modes), nominal.model,
                                 CompositeController(slow, nominal.controller.fast),
                                 nominal.slow_observer, nominal.fast_observer,
                                 sample_rate=spec.sample_rate)
            dist = _disturbances(values, noise_seed, spec.torque_start)
        except ValueError as exc:
            rec["error"] = str(exc)
            records.append(rec)
            continue
        loops.append(loop)
        dists.append(dist)
        ok.append(len(records))
        records.append(rec)
    traces = None
    if spec.trace_decimate:
        n_tr = len(range(0, round(spec.t_end * spec.sample_rate) + 1, spec.trace_decimate))
        traces = np.full((len(records), n_tr), np.nan)
    if loops:
        res = simulate_batch(loops, traj, spec.t_end, dists,
                             traces=("tip",) if spec.trace_decimate else None,
                             decimate=spec.trace_decimate or 1)
        for j, pos in enumerate(ok):
            records[pos]["diverged"] = bool(res.diverged[j])
            records[pos]["diverged_at"] = _json_float(res.diverged_at[j])
            records[pos]["metrics"] = {k: _json_float(v) for k, v in res.run(j).items()}
            if traces is not None:
                traces[pos] = res.traces["tip"][j]
    for rec in records:
        rec.setdefault("diverged", False)
        rec.setdefault("diverged_at", None)
        rec.setdefault("metrics", {k: None for k in METRIC_NAMES})
    return records, traces


# ------------------------------------------------------------------------ results
@dataclass
class StudyResult:
    """Per-run parameters and metrics of a study.

    Attributes
    ----------
    records : list of dict
        One per run, sorted by ``index``: ``parameters`` (the varied values),
        ``seed`` (noise seed), ``diverged``, ``diverged_at``, ``metrics``
        (:data:`~smartbeam.loop.metrics.METRIC_NAMES`) and ``error`` if the plant could
        not be built.
    info : dict
        The study's settings (as in ``study.json``).
    trace_time : ndarray or None
        Times of the decimated tip traces [s].
    tip_traces : ndarray, shape (n_runs, len(trace_time)), or None
        Tip deflection [m] of every run (NaN rows for failed runs).

    Examples
    --------
    >>> recs = [{"index": i, "parameters": {"tip_mass": 0.01 * i}, "seed": 0,
    ...          "diverged": False, "diverged_at": None,
    ...          "metrics": {m: 0.1 * (i + 1) for m in METRIC_NAMES}} for i in range(3)]
    >>> res = StudyResult(recs, info={"kind": "monte_carlo"})
    >>> res.values("tip_mass").tolist(), res.metric("peak_voltage_V").round(2).tolist()
    ([0.0, 0.01, 0.02], [0.1, 0.2, 0.3])
    """

    records: list
    info: dict = field(default_factory=dict)
    trace_time: np.ndarray | None = None
    tip_traces: np.ndarray | None = None

    def __len__(self):
        return len(self.records)

    @property
    def parameter_names(self):
        """Names of the varied parameters."""
        names = []
        for rec in self.records:
            for k in rec["parameters"]:
                if k not in names:
                    names.append(k)
        return names

    def values(self, name):
        """Array of parameter ``name`` over the runs."""
        if name not in self.parameter_names:
            raise ValueError(f"name must be one of the varied parameters "
                             f"{self.parameter_names}, got {name!r}")
        return np.array([rec["parameters"].get(name, math.nan) for rec in self.records])

    def metric(self, name):
        """Array of metric ``name`` over the runs (NaN for diverged or failed runs)."""
        if name not in METRIC_NAMES:
            raise ValueError(f"name must be one of {METRIC_NAMES}, got {name!r}")
        return np.array([_from_json_float(rec["metrics"].get(name)) for rec in self.records])

    @property
    def diverged(self):
        """Boolean array: runs that left the valid range."""
        return np.array([bool(rec["diverged"]) for rec in self.records])

    @property
    def failed(self):
        """Boolean array: runs whose plant could not be built (see ``error``)."""
        return np.array(["error" in rec for rec in self.records])

    def summary(self, percentiles=(5, 25, 50, 75, 95)):
        """Summary statistics of every metric (see :func:`summarize`)."""
        return summarize(self, percentiles=percentiles)

    @classmethod
    def load(cls, out):
        """Read a study written with ``out=`` (complete or not)."""
        out = Path(out)
        info_path = out / "study.json"
        if not info_path.exists():
            raise ValueError(f"out={str(out)!r} holds no study (no study.json)")
        info = json.loads(info_path.read_text())
        records, traces, t_tr = [], {}, None
        for path in sorted(out.glob("runs-*.jsonl")):
            chunk = [json.loads(line) for line in path.read_text().splitlines() if line]
            records.extend(chunk)
            npz = path.with_suffix(".npz")
            if npz.exists():
                with np.load(npz) as data:
                    t_tr = data["time"]
                    for rec, row in zip(chunk, data["tip"], strict=True):
                        traces[rec["index"]] = row
        records.sort(key=lambda r: r["index"])
        tip = None
        if traces and len(traces) == len(records):
            tip = np.array([traces[r["index"]] for r in records])
        return cls(records=records, info=info, trace_time=t_tr, tip_traces=tip)


def summarize(result: StudyResult, percentiles=(5, 25, 50, 75, 95)):
    """Mean, standard deviation, extremes and percentiles of every metric.

    Statistics are over the runs with a finite value (diverged and failed runs and
    infinite settling times are counted, not averaged).

    Returns
    -------
    dict
        ``{"n_runs", "n_diverged", "n_failed", "metrics": {name: {"n", "n_nonfinite",
        "mean", "std", "min", "max", "p5", ...}}}`` (JSON-serialisable).

    Examples
    --------
    >>> recs = [{"index": i, "parameters": {"tip_mass": 0.01 * i}, "seed": 0,
    ...          "diverged": False, "diverged_at": None,
    ...          "metrics": {m: 0.1 * (i + 1) for m in METRIC_NAMES}} for i in range(3)]
    >>> res = StudyResult(recs, info={"kind": "monte_carlo"})
    >>> s = summarize(res)["metrics"]["peak_voltage_V"]
    >>> round(s["mean"], 6), round(s["p50"], 6), s["n"]
    (0.2, 0.2, 3)
    """
    out = {"n_runs": len(result), "n_diverged": int(result.diverged.sum()),
           "n_failed": int(result.failed.sum()), "metrics": {}}
    for name in METRIC_NAMES:
        x = result.metric(name)
        finite = x[np.isfinite(x)]
        stats = {"n": int(finite.size), "n_nonfinite": int(x.size - finite.size)}
        if finite.size:
            stats.update(mean=float(finite.mean()),
                         std=float(finite.std(ddof=1)) if finite.size > 1 else 0.0,
                         min=float(finite.min()), max=float(finite.max()))
            for p, v in zip(percentiles, np.percentile(finite, percentiles), strict=True):
                stats[f"p{p:g}"] = float(v)
        out["metrics"][name] = stats
    return out


# ------------------------------------------------------------------------- driver
def _make_spec(params, design, *, design_modes, plant_modes, sample_rate, theta_f_deg, t_f,
               t_end, torque_start, pzt, traces, trace_rate):
    params = ArmParameters.paper() if params is None else params
    if not isinstance(params, ArmParameters):
        raise ValueError(f"params must be an ArmParameters, got {type(params).__name__}")
    if design is None:
        design = default_design(split(FlexibleArm(params, design_modes)))
    if t_end is None:
        t_end = t_f + 3.0
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > t_f):
        raise ValueError(f"t_end must be a finite number > t_f = {t_f!r} [s], got {t_end!r}")
    if not (trace_rate > 0):
        raise ValueError(f"trace_rate must be > 0 [Hz], got {trace_rate!r}")
    decimate = max(1, round(sample_rate / trace_rate)) if traces else None
    return _Spec(params=params, design=design, design_modes=int(design_modes),
                 plant_modes=int(plant_modes), sample_rate=float(sample_rate),
                 theta_f_deg=float(theta_f_deg), t_f=float(t_f), t_end=float(t_end),
                 torque_start=float(torque_start), pzt=bool(pzt), trace_decimate=decimate)


def _check_chunking(n_runs, chunk_size):
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise ValueError(f"n_runs must be an integer >= 1, got {n_runs!r}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) \
            or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")


def _chunks(indices, chunk_size):
    """Consecutive runs of indices cut into chunks of at most chunk_size."""
    chunks, current = [], []
    for i in indices:
        if current and (i != current[-1] + 1 or len(current) == chunk_size):
            chunks.append(current)
            current = []
        current.append(i)
    if current:
        chunks.append(current)
    return chunks


def _write_chunk(out, records, traces, trace_time):
    first, last = records[0]["index"], records[-1]["index"]
    stem = out / f"runs-{first:07d}-{last:07d}"
    if traces is not None:
        tmp = stem.with_name(stem.name + ".tmp.npz")
        np.savez(tmp, time=trace_time, tip=traces)
        os.replace(tmp, stem.with_suffix(".npz"))
    tmp = stem.with_name(stem.name + ".jsonl.tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in records))
    os.replace(tmp, stem.with_suffix(".jsonl"))  # the .jsonl marks the chunk as done


def _done_indices(out):
    done = set()
    for path in out.glob("runs-*.jsonl"):
        for line in path.read_text().splitlines():
            if line:
                done.add(int(json.loads(line)["index"]))
    return done


def _prepare_out(out, info):
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.json"
    if not path.exists() and any(out.glob("runs-*.jsonl")):
        raise ValueError(
            f"out={str(out)!r} holds run files but no study.json, so they cannot be checked "
            "against this study's settings; use a new folder or remove the run files")
    if path.exists():
        old = json.loads(path.read_text())
        keys = [k for k in info if k != "n_runs"]
        if any(old.get(k) != info[k] for k in keys):
            diff = [k for k in keys if old.get(k) != info[k]]
            raise ValueError(
                f"out={str(out)!r} holds a different study (differs in {diff}); use a new "
                "folder or the same settings to resume")
    path.write_text(json.dumps(info, indent=2))
    return out


def _executor(executor, jobs, *, create=True):
    if executor is None:
        return None, False
    if executor == "process":
        if jobs is not None and (not isinstance(jobs, int) or jobs < 1):
            raise ValueError(f"jobs must be None or an integer >= 1, got {jobs!r}")
        if not create:
            return None, False
        # fresh interpreters (spawn) so that the single-threaded BLAS set in _blas_env
        # applies: one process per core beats BLAS threads fighting over the cores
        return concurrent.futures.ProcessPoolExecutor(
            max_workers=jobs, mp_context=multiprocessing.get_context("spawn")), True
    if isinstance(executor, str):
        raise ValueError(f"executor must be None, 'process' or a concurrent.futures.Executor, "
                         f"got {executor!r}")
    if not hasattr(executor, "submit"):
        raise ValueError(f"executor must be None, 'process' or a concurrent.futures.Executor, "
                         f"got {type(executor).__name__}")
    return executor, False


_BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _blas_env(active):
    """Single-threaded BLAS for worker processes started meanwhile (unless the user chose)."""
    saved = {k: os.environ.get(k) for k in _BLAS_THREADS}
    if active:
        for k in _BLAS_THREADS:
            os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        if active:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v


@contextlib.contextmanager
def _shutdown(pool):
    try:
        yield
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def _run_study(spec, info, run_list, *, executor, jobs, chunk_size, out, progress):
    n_runs = len(run_list)
    trace_time = None
    if spec.trace_decimate:
        t = np.arange(round(spec.t_end * spec.sample_rate) + 1) / spec.sample_rate
        trace_time = t[::spec.trace_decimate]
    done = set()
    if out is not None:
        out = _prepare_out(out, info)
        done = _done_indices(out) & set(range(n_runs))
    todo = [i for i in range(n_runs) if i not in done]
    chunks = _chunks(todo, chunk_size)
    collected = {}  # in memory when out is None
    finished = len(done)
    if progress is not None:
        progress(finished, n_runs)

    def handle(records, traces):
        nonlocal finished
        if out is not None:
            _write_chunk(out, records, traces, trace_time)
        else:
            for j, rec in enumerate(records):
                collected[rec["index"]] = (rec, None if traces is None else traces[j])
        finished += len(records)
        if progress is not None:
            progress(finished, n_runs)

    pool, owned = _executor(executor, jobs)
    with _blas_env(owned), _shutdown(pool if owned else None):
        if pool is None:
            for chunk in chunks:
                handle(*_run_chunk(spec, [run_list[i] for i in chunk]))
        else:
            futures = [pool.submit(_run_chunk, spec, [run_list[i] for i in chunk])
                       for chunk in chunks]
            try:
                for fut in concurrent.futures.as_completed(futures):
                    handle(*fut.result())
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise

    if out is not None:
        result = StudyResult.load(out)
        result.records = [r for r in result.records if r["index"] < n_runs]
        if result.tip_traces is not None:
            result.tip_traces = result.tip_traces[:n_runs]
        (out / "summary.json").write_text(json.dumps(summarize(result), indent=2))
        return result
    records = [collected[i][0] for i in range(n_runs)]
    tip = None
    if spec.trace_decimate:
        tip = np.array([collected[i][1] for i in range(n_runs)])
    return StudyResult(records=records, info=info, trace_time=trace_time, tip_traces=tip)


def monte_carlo(n_runs, *, distributions=None, fixed=None, seed=0, executor=None, jobs=None,
                chunk_size=100, out=None, progress=None, params=None, design=None,
                design_modes=3, plant_modes=10, sample_rate=10_000.0, theta_f_deg=60.0,
                t_f=2.0, t_end=5.0, torque_start=0.0, pzt=True, traces=False,
                trace_rate=100.0):
    """Monte Carlo study of the nominal design on randomly perturbed plants.

    Parameters
    ----------
    n_runs : int
        Number of runs (>= 1).
    distributions : dict, optional
        Parameter name (:data:`PARAMETERS`) -> :class:`Uniform` or :class:`Normal`
        (default :func:`default_distributions` of ``params``).
    fixed : dict, optional
        Parameter name -> value held for every run (e.g. ``{"sensor_noise": 0.005}``).
    seed : int, optional
        Seed of the study (see the module notes on reproducibility).
    executor : None, 'process' or concurrent.futures.Executor, optional
        Where chunks run (default: this process). See the module notes for Dask.
    jobs : int, optional
        Workers of the ``'process'`` pool (default: the CPU count).
    chunk_size : int, optional
        Runs per chunk: the unit of work of the executor, of the batched
        simulation and of the files in ``out`` (default 100).
    out : path, optional
        Folder for incremental, resumable results (default: keep in memory).
    progress : callable, optional
        ``progress(done_runs, n_runs)``, called after every chunk.
    params : ArmParameters, optional
        Nominal parameters (default :meth:`ArmParameters.paper`).
    design : smartbeam.design.DesignSet, optional
        Gains (default :func:`smartbeam.design.default_design` on the nominal model).
    design_modes, plant_modes : int, optional
        Modes of the design model and of the simulated plants (defaults 3 and 10).
    sample_rate : float, optional
        Loop rate [Hz] (default 10 kHz).
    theta_f_deg, t_f, t_end : float, optional
        Maneuver angle [deg], time [s] and simulated time [s] (the paper's 60, 2; 5).
    torque_start : float, optional
        Time the constant disturbance torque starts [s] (default 0).
    pzt : bool, optional
        False: the motor-only loop (no PZT control).
    traces : bool, optional
        Keep every run's tip deflection at ``trace_rate`` (for :func:`plot_tip_envelope`).
    trace_rate : float, optional
        Rate of the kept traces [Hz] (default 100).

    Returns
    -------
    StudyResult

    Raises
    ------
    ValueError
        For unknown parameter names, bad arguments, or an ``out`` folder that holds a
        study with other settings.

    Examples
    --------
    >>> res = monte_carlo(2, distributions={"hub_inertia": Uniform(0.09, 0.11)},
    ...                   plant_modes=4, sample_rate=2000.0, t_end=2.6)
    >>> len(res), res.parameter_names
    (2, ['hub_inertia'])
    >>> res.summary()["n_diverged"]
    0
    """
    _check_chunking(n_runs, chunk_size)
    _executor(executor, jobs, create=False)
    dists = default_distributions(params) if distributions is None else dict(distributions)
    fixed = dict(fixed or {})
    _check_names(dists, "distributions")
    _check_names(fixed, "fixed")
    for name, d in dists.items():
        if not isinstance(d, (Uniform, Normal)):
            raise ValueError(f"distributions[{name!r}] must be a Uniform or Normal, "
                             f"got {type(d).__name__}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    spec = _make_spec(params, design, design_modes=design_modes, plant_modes=plant_modes,
                      sample_rate=sample_rate, theta_f_deg=theta_f_deg, t_f=t_f, t_end=t_end,
                      torque_start=torque_start, pzt=pzt, traces=traces,
                      trace_rate=trace_rate)
    _check_values(spec.params, fixed, torque_start, "fixed")
    for name, d in dists.items():
        ends = (d.low, d.high) if isinstance(d, Uniform) else (d.mean,)
        if all(_fails(spec.params, {name: v}) for v in ends):
            raise ValueError(f"distributions[{name!r}] = {d!r} lies outside the valid range of "
                             f"{name}: every draw would fail")
    names = sorted(dists)
    run_list = []
    for i in range(n_runs):
        rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(i, 0)))
        values = {name: dists[name].sample(rng) for name in names}
        values.update(fixed)
        noise_seed = int(np.random.SeedSequence(int(seed), spawn_key=(i, 1))
                         .generate_state(1, np.uint64)[0])
        run_list.append((i, values, noise_seed))
    info = {"kind": "monte_carlo", "format": _FORMAT, "seed": int(seed), "n_runs": n_runs,
            "distributions": {k: v.to_dict() for k, v in sorted(dists.items())},
            "fixed": {k: float(v) for k, v in sorted(fixed.items())},
            "settings": spec.settings(), "params": _params_digest(spec.params),
            "design": _design_digest(spec.design)}
    return _run_study(spec, info, run_list, executor=executor, jobs=jobs,
                      chunk_size=chunk_size, out=out, progress=progress)


def sweep(grid, *, fixed=None, seed=0, executor=None, jobs=None, chunk_size=100, out=None,
          progress=None, params=None, design=None, design_modes=3, plant_modes=10,
          sample_rate=10_000.0, theta_f_deg=60.0, t_f=2.0, t_end=5.0, torque_start=0.0,
          pzt=True, traces=False, trace_rate=100.0):
    """Full-factorial sweep of the nominal design over a grid of parameter values.

    Parameters
    ----------
    grid : dict
        Parameter name (:data:`PARAMETERS`) -> sequence of values; the runs are
        the Cartesian product, in ``itertools.product`` order of the names as given.
    fixed, seed, executor, jobs, chunk_size, out, progress, params, design, design_modes,
    plant_modes, sample_rate, theta_f_deg, t_f, t_end, torque_start, pzt, traces, trace_rate
        As in :func:`monte_carlo` (``seed`` only seeds the measurement noise).

    Returns
    -------
    StudyResult

    Examples
    --------
    >>> res = sweep({"tip_mass": [0.0, 0.1]}, plant_modes=4, sample_rate=2000.0, t_end=2.6)
    >>> res.values("tip_mass").tolist()
    [0.0, 0.1]
    """
    _executor(executor, jobs, create=False)
    if not isinstance(grid, dict) or not grid:
        raise ValueError("grid must be a non-empty dict: parameter name -> list of values")
    _check_names(grid, "grid")
    fixed = dict(fixed or {})
    _check_names(fixed, "fixed")
    axes = []
    for name, values in grid.items():
        values = [float(v) for v in np.atleast_1d(np.asarray(values, dtype=float))]
        if not values or not all(math.isfinite(v) for v in values):
            raise ValueError(f"grid[{name!r}] must hold at least one finite value")
        axes.append(values)
    points = list(itertools.product(*axes))
    _check_chunking(len(points), chunk_size)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    spec = _make_spec(params, design, design_modes=design_modes, plant_modes=plant_modes,
                      sample_rate=sample_rate, theta_f_deg=theta_f_deg, t_f=t_f, t_end=t_end,
                      torque_start=torque_start, pzt=pzt, traces=traces,
                      trace_rate=trace_rate)
    _check_values(spec.params, fixed, torque_start, "fixed")
    for name, values in zip(grid, axes, strict=True):
        for value in values:
            _check_values(spec.params, {name: value}, torque_start, f"grid[{name!r}]")
    names = list(grid)
    run_list = []
    for i, point in enumerate(points):
        values = dict(zip(names, point, strict=True))
        values.update(fixed)
        noise_seed = int(np.random.SeedSequence(int(seed), spawn_key=(i, 1))
                         .generate_state(1, np.uint64)[0])
        run_list.append((i, values, noise_seed))
    info = {"kind": "sweep", "format": _FORMAT, "seed": int(seed), "n_runs": len(points),
            "grid": {k: list(v) for k, v in zip(names, axes, strict=True)},
            "fixed": {k: float(v) for k, v in sorted(fixed.items())},
            "settings": spec.settings(), "params": _params_digest(spec.params),
            "design": _design_digest(spec.design)}
    return _run_study(spec, info, run_list, executor=executor, jobs=jobs,
                      chunk_size=chunk_size, out=out, progress=progress)


def _design_digest(design):
    """Hash of the gains (to detect a resumed study with another design)."""
    import hashlib

    def strip(value):  # solver reports hold timings: not part of the gains
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k != "solver_report"}
        return value

    to_dict = getattr(design, "to_dict", None)
    text = json.dumps(strip(to_dict()) if to_dict else repr(design), sort_keys=True,
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _params_digest(params):
    """JSON form of the nominal parameters (to detect a resumed study with other ones)."""
    return json.loads(json.dumps(dataclasses.asdict(params), default=str))


# ========================================================================== figures
def _figure(width=6.4, height=3.6):
    fig = Figure(figsize=(width, height), layout="constrained")
    return fig


def plot_tip_envelope(result: StudyResult, *, percentiles=(5, 95), t_f=None, ax=None):
    """Envelope of the tip deflection over the runs: min-max, a percentile band, the median.

    Parameters
    ----------
    result : StudyResult
        A study run with ``traces=True``.
    percentiles : (float, float), optional
        Inner band (default 5 and 95 %).
    t_f : float, optional
        Maneuver end, marked with a vertical line (default from the study settings).
    ax : matplotlib.axes.Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> res = StudyResult([], info={"settings": {"t_f": 0.5}}, trace_time=t,
    ...                   tip_traces=np.outer([1.0, 2.0, 3.0], np.sin(t)) * 1e-3)
    >>> len(plot_tip_envelope(res).axes)
    1
    """
    if result.tip_traces is None:
        raise ValueError("result holds no traces: run the study with traces=True")
    tip = 1e3 * result.tip_traces[np.all(np.isfinite(result.tip_traces), axis=1)]
    if tip.size == 0:
        raise ValueError("result holds no finite trace")
    t = result.trace_time
    fig = _figure() if ax is None else ax.figure
    ax = fig.add_subplot() if ax is None else ax
    lo, hi = np.percentile(tip, percentiles, axis=0)
    ax.fill_between(t, tip.min(axis=0), tip.max(axis=0), color="#1b9e77", alpha=0.18,
                    linewidth=0, label="min - max")
    ax.fill_between(t, lo, hi, color="#1b9e77", alpha=0.45, linewidth=0,
                    label=f"{percentiles[0]:g} - {percentiles[1]:g} %")
    ax.plot(t, np.median(tip, axis=0), color="#222222", linewidth=1.0, label="median")
    t_f = result.info.get("settings", {}).get("t_f") if t_f is None else t_f
    if t_f is not None:
        ax.axvline(t_f, color="#999999", linewidth=0.8, linestyle=(0, (4, 2)))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tip deflection [mm]")
    ax.set_title(f"tip response over {tip.shape[0]} runs")
    ax.legend(loc="upper right")
    return fig


def plot_histograms(result: StudyResult, metrics=("tip_settling_time_s", "tip_rms_after_tf_mm",
                                                  "max_tracking_error_deg", "peak_voltage_V"),
                    *, bins=30):
    """Histograms of metrics over the runs (finite values).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> recs = [{"index": i, "parameters": {"tip_mass": 0.01 * i}, "seed": 0,
    ...          "diverged": False, "diverged_at": None,
    ...          "metrics": {m: 0.1 * (i + 1) for m in METRIC_NAMES}} for i in range(3)]
    >>> res = StudyResult(recs, info={"kind": "monte_carlo"})
    >>> len(plot_histograms(res, ["peak_voltage_V"]).axes)
    1
    """
    metrics = list(metrics)
    for name in metrics:
        if name not in METRIC_NAMES:
            raise ValueError(f"metrics may only name {METRIC_NAMES}, got {name!r}")
    cols = min(2, len(metrics))
    rows = math.ceil(len(metrics) / cols)
    fig = _figure(3.3 * cols, 2.6 * rows)
    for k, name in enumerate(metrics):
        ax = fig.add_subplot(rows, cols, k + 1)
        x = result.metric(name)
        finite = x[np.isfinite(x)]
        if finite.size:
            ax.hist(finite, bins=bins, color="#7570b3", alpha=0.85)
        extra = x.size - finite.size
        ax.set_title(name + (f" ({extra} not finite)" if extra else ""))
        ax.set_ylabel("runs")
    return fig


def plot_metric_vs_parameter(result: StudyResult, metric, parameter, *, ax=None):
    """A metric against a varied parameter: scatter (Monte Carlo) or lines (sweeps).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> recs = [{"index": i, "parameters": {"tip_mass": 0.01 * i}, "seed": 0,
    ...          "diverged": False, "diverged_at": None,
    ...          "metrics": {m: 0.1 * (i + 1) for m in METRIC_NAMES}} for i in range(3)]
    >>> res = StudyResult(recs, info={"kind": "monte_carlo"})
    >>> fig = plot_metric_vs_parameter(res, "peak_voltage_V", "tip_mass")
    >>> fig.axes[0].get_xlabel()
    'tip_mass [kg]'
    """
    y = result.metric(metric)
    x = result.values(parameter)
    fig = _figure(4.8, 3.4) if ax is None else ax.figure
    ax = fig.add_subplot() if ax is None else ax
    if result.info.get("kind") == "sweep":
        others = [p for p in result.parameter_names if p != parameter
                  and p in result.info.get("grid", {})]
        keys = [tuple(rec["parameters"].get(p) for p in others) for rec in result.records]
        for key in dict.fromkeys(keys):
            sel = np.array([k == key for k in keys])
            order = np.argsort(x[sel])
            label = ", ".join(f"{p}={v:.3g}" for p, v in zip(others, key, strict=True))
            ax.plot(x[sel][order], y[sel][order], marker="o", markersize=3,
                    label=label or None)
        if others:
            ax.legend(fontsize=7)
    else:
        ax.scatter(x, y, s=6, color="#d95f02", alpha=0.7)
    unit = PARAMETERS[parameter][1]
    ax.set_xlabel(f"{parameter} [{unit}]")
    ax.set_ylabel(metric)
    return fig


# ==================================================================== sliding-mode claim
@dataclass
class SlidingModeStudy:
    """Tracking error of the sliding-mode loop against the bound ``alpha / lambda``.

    Attributes
    ----------
    rows : list of dict
        One per run: ``sweep`` (``'boundary_layer'``, ``'inertia'`` or
        ``'disturbance'``), ``value`` (the swept quantity: boundary-layer factor,
        tip payload [kg] or hub inertia [kg m^2], disturbance torque [N m]),
        ``alpha`` [rad/s], ``bound_rad`` (``alpha / lambda``),
        ``relative_inertia_error`` (plant rigid inertia / model - 1),
        ``disturbance_Nm``, ``within_assumptions`` (inertia error within the
        design's ``delta`` and ``|d| <= D``), ``max_error_rad`` (max
        ``|theta - theta_d|`` of the plant), ``final_error_rad``,
        ``max_sigma_over_alpha`` (1: the edge of the boundary layer),
        ``bound_holds`` and ``diverged``.
    design : dict
        ``slope``, ``switching_gain``, ``boundary_layer``, ``inertia``,
        ``inertia_uncertainty``, ``disturbance_bound``, ``tracking_error_bound``.

    Examples
    --------
    >>> s = SlidingModeStudy([{"sweep": "disturbance", "value": 0.1, "max_error_rad": 0.01}],
    ...                      design={})
    >>> s.sweep("disturbance")["max_error_rad"].tolist()
    [0.01]
    """

    rows: list
    design: dict

    def sweep(self, name):
        """Rows of one sweep, as a dict of arrays."""
        rows = [r for r in self.rows if r["sweep"] == name]
        if not rows:
            raise ValueError(f"name must be one of {sorted({r['sweep'] for r in self.rows})}, "
                             f"got {name!r}")
        return {k: np.array([r[k] for r in rows]) for k in rows[0] if k != "sweep"}


def sliding_mode_study(*, boundary_factors=(0.25, 0.5, 1.0, 2.0, 4.0),
                       tip_masses=(0.0, 0.02, 0.05, 0.1, 0.2),
                       hub_inertias=(0.08, 0.12), disturbances=(0.025, 0.05, 0.1, 0.2, 0.4),
                       disturbance_start=0.0, params=None, design=None, design_modes=3,
                       plant_modes=10, sample_rate=10_000.0, theta_f_deg=60.0, t_f=2.0,
                       t_end=5.0, chunk_size=500):
    """Test the sliding-mode claim: ``|e| <= alpha / lambda`` inside the boundary layer.

    :func:`smartbeam.design.design_sliding_surface` promises that, for an
    inertia within ``(1 +- delta) M0`` and a disturbance ``|d| <= D``, a
    trajectory that starts inside the boundary layer (at rest on the reference)
    stays there, so the tracking error never exceeds ``alpha / lambda``. Three
    sweeps on the full loop (10-mode plant, observers, PZT loop on):

    * the boundary-layer width ``alpha`` (``boundary_factors`` times the design's;
      the bound scales with it),
    * the plant's inertia: tip payloads and hub inertias (the controller keeps
      the nominal ``M0``; ``relative_inertia_error`` says how far off it is),
    * a constant disturbance torque (from ``disturbance_start``).

    Parameters
    ----------
    boundary_factors, tip_masses, hub_inertias, disturbances : sequence of float, optional
        The swept values (an empty sequence skips that sweep).
    disturbance_start : float, optional
        Start of the disturbance torque [s].
    params, design, design_modes, plant_modes, sample_rate, theta_f_deg, t_f, t_end : optional
        As in :func:`monte_carlo`.
    chunk_size : int, optional
        Runs per batched simulation.

    Returns
    -------
    SlidingModeStudy

    Examples
    --------
    >>> study = sliding_mode_study(boundary_factors=(1.0,), tip_masses=(), hub_inertias=(),
    ...                            disturbances=(0.05,), plant_modes=4, sample_rate=2000.0,
    ...                            t_end=3.0)
    >>> all(r["bound_holds"] for r in study.rows if r["within_assumptions"])
    True
    """
    params = ArmParameters.paper() if params is None else params
    model = split(FlexibleArm(params, design_modes))
    design = default_design(model) if design is None else design
    nominal = build_loop(design, params, plant_modes=plant_modes, sample_rate=sample_rate)
    smc = design.sliding_mode
    slow = nominal.controller.slow
    delta, bound_d = smc.inertia_uncertainty, smc.disturbance_bound
    traj = QuinticTrajectory.from_degrees(0.0, theta_f_deg, t_f)
    m0 = slow.inertia
    cases = []  # (sweep, value, loop, disturbance)
    for f in boundary_factors:
        if not (math.isfinite(f) and f > 0):
            raise ValueError(f"boundary_factors must hold numbers > 0, got {f!r}")
        law = dataclasses.replace(slow, boundary_layer=slow.boundary_layer * f)
        loop = CompositeLoop(nominal.plant, nominal.model,
                             CompositeController(law, nominal.controller.fast),
                             nominal.slow_observer, nominal.fast_observer,
                             sample_rate=sample_rate)
        cases.append(("boundary_layer", float(f), loop, Disturbances()))
    for name, values in (("tip_mass", tip_masses), ("hub_inertia", hub_inertias)):
        for value in values:
            plant = FlexibleArm(dataclasses.replace(params, **{name: float(value)}),
                                plant_modes)
            loop = CompositeLoop(plant, nominal.model, nominal.controller,
                                 nominal.slow_observer, nominal.fast_observer,
                                 sample_rate=sample_rate)
            cases.append(("inertia", float(value), loop, Disturbances()))
    for d in disturbances:
        if not math.isfinite(d):
            raise ValueError(f"disturbances must hold finite numbers [N m], got {d!r}")
        cases.append(("disturbance", float(d), nominal,
                      Disturbances(torque=float(d), torque_start=disturbance_start)))
    if not cases:
        raise ValueError("every sweep is empty: give at least one value")
    res = simulate_batch([c[2] for c in cases], traj, t_end, [c[3] for c in cases],
                         traces=("sigma",), decimate=1, chunk_size=chunk_size)
    rows = []
    for i, (sweep_name, value, loop, dist) in enumerate(cases):
        law = loop.controller.slow
        alpha = law.boundary_layer
        bound = alpha / law.slope
        rel = loop.plant.rigid_inertia / m0 - 1.0
        max_err = math.radians(res.metrics["max_tracking_error_deg"][i])
        within = abs(rel) <= delta * (1 + 1e-9) and abs(dist.torque) <= bound_d * (1 + 1e-9)
        rows.append({
            "sweep": sweep_name, "value": value, "alpha": alpha, "bound_rad": bound,
            "relative_inertia_error": rel, "disturbance_Nm": dist.torque,
            "within_assumptions": bool(within), "max_error_rad": max_err,
            "final_error_rad": math.radians(res.metrics["final_angle_error_deg"][i]),
            "max_sigma_over_alpha": float(np.max(np.abs(res.traces["sigma"][i]))) / alpha,
            "bound_holds": bool(max_err <= bound), "diverged": bool(res.diverged[i]),
        })
    info = {"slope": slow.slope, "switching_gain": slow.switching_gain,
            "boundary_layer": slow.boundary_layer, "inertia": m0,
            "inertia_uncertainty": delta, "disturbance_bound": bound_d,
            "tracking_error_bound": slow.boundary_layer / slow.slope}
    return SlidingModeStudy(rows=rows, design=info)


def plot_sliding_mode_study(study: SlidingModeStudy):
    """Tracking error against the bound ``alpha / lambda`` for the three sweeps.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> rows = [{"sweep": "boundary_layer", "value": f, "max_error_rad": 1e-4 * f,
    ...          "bound_rad": 0.01 * f} for f in (0.5, 1.0, 2.0)]
    >>> len(plot_sliding_mode_study(SlidingModeStudy(rows, design={})).axes)
    1
    """
    sweeps = [s for s in ("boundary_layer", "inertia", "disturbance")
              if any(r["sweep"] == s for r in study.rows)]
    fig = _figure(3.2 * len(sweeps), 3.0)
    axes = fig.subplots(1, len(sweeps), squeeze=False)[0]
    xlabels = {"boundary_layer": "alpha / alpha_design",
               "inertia": "plant inertia / model inertia - 1",
               "disturbance": "disturbance torque [N m]"}
    for ax, name in zip(axes, sweeps, strict=True):
        s = study.sweep(name)
        x = s["value"] if name == "boundary_layer" else (
            s["relative_inertia_error"] if name == "inertia" else s["disturbance_Nm"])
        order = np.argsort(x)
        ax.semilogy(x[order], np.degrees(s["max_error_rad"][order]), marker="o",
                    markersize=3, color="#1b9e77", label="max |e| (simulated)")
        ax.semilogy(x[order], np.degrees(s["bound_rad"][order]), color="#d95f02",
                    linestyle=(0, (5, 2)), label="alpha / lambda (theory)")
        if name == "inertia":
            d = study.design["inertia_uncertainty"]
            ax.axvspan(-d, d, color="#dddddd", alpha=0.5, linewidth=0, label="design delta")
        if name == "disturbance":
            ax.axvline(study.design["disturbance_bound"], color="#999999", linewidth=0.8,
                       label="design D")
            ax.axvline(study.design["switching_gain"], color="#7570b3", linewidth=0.8,
                       linestyle=(0, (1, 1)), label="switching gain k")
        ax.set_xlabel(xlabels[name])
        ax.set_ylabel("tracking error [deg]")
        ax.legend(fontsize=6.5)
    return fig


def write_study_figures(result: StudyResult, out, *, metric="tip_rms_after_tf_mm", dpi=150):
    """Write the study's figures as PNG files into ``out``; returns ``{name: path}``.

    ``tip_envelope.png`` (if the study kept traces), ``histograms.png`` and one
    ``<metric>_vs_<parameter>.png`` per varied parameter.

    Examples
    --------
    >>> import tempfile
    >>> res = sweep({"tip_mass": [0.0, 0.05]}, plant_modes=4, sample_rate=2000.0, t_end=2.6)
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     sorted(write_study_figures(res, tmp))
    ['histograms', 'tip_rms_after_tf_mm_vs_tip_mass']
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    figures = {}
    if result.tip_traces is not None:
        figures["tip_envelope"] = plot_tip_envelope(result)
    figures["histograms"] = plot_histograms(result)
    for name in result.parameter_names:
        figures[f"{metric}_vs_{name}"] = plot_metric_vs_parameter(result, metric, name)
    for name, fig in figures.items():
        paths[name] = out / f"{name}.png"
        fig.savefig(paths[name], dpi=dpi)
    return paths
