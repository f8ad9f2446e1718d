"""Uncertainty studies: Monte Carlo and grid sweeps of the designed loop on perturbed plants.

The controller and observers stay the nominal design (:func:`smartbeam.design.default_design`
on the nominal parameters); only the plant, the measurement noise and the
disturbance change from run to run -- the robustness question. (Two controller
scalars of the slow law, ``boundary_layer`` and ``switching_gain``, can be
varied too, for the sliding-mode study.) The varied names and their
distributions are in :mod:`smartbeam.studies.scenario`.

Reproducibility
    Run ``i`` of a study draws its parameters from
    ``numpy.random.SeedSequence(seed, spawn_key=(i, 0))`` and its noise seed
    from ``spawn_key=(i, 1)``: the runs depend on the seed and the run index
    only. Their numbers do not depend on the executor, the number of workers,
    the order in which batches finish or an interruption and resume (to the
    last bit); the batch a run is simulated in (``chunk_size``, ``batch_size``,
    ``n_runs``) moves them at round-off only. A study can therefore be
    extended (more runs, same seed) or resumed.

Incremental results and scale-out
    With ``out=DIR`` every finished chunk of runs is written at once and a
    re-run of the same call resumes; ``executor`` runs the batches on a process
    pool, a Dask cluster or any :class:`concurrent.futures.Executor`. The folder
    layout and the batches are described in :mod:`smartbeam.studies.runner`, the
    executors in :mod:`smartbeam.studies.executors`.

A study returns a :class:`StudyResult`; :func:`summarize` gives its statistics and
the figures are in :mod:`smartbeam.studies.figures`.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import _validate
from .._compat import trajectory_keyword
from ..loop.export import export_controller
from ..loop.layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE
from ..loop.metrics import METRIC_NAMES
from .executors import check_executor, open_executor
from .runner import (
    STUDY_FORMAT,
    batch_runs,
    check_chunking,
    check_out_folder,
    design_digest,
    make_spec,
    params_digest,
    read_study_fields,
    run_study,
    write_summary,
)
from .scenario import (
    check_distributions,
    check_parameter_names,
    check_run_values,
    default_distributions,
    grid_values,
    noise_seed,
    real_values,
    sample_values,
)

__all__ = [
    "OUTCOMES",
    "SUMMARY_METRICS",
    "StudyResult",
    "monte_carlo",
    "outcomes",
    "read_study",
    "summarize",
    "sweep",
]

#: The metrics a study's printed summary and its histograms show (the same four).
SUMMARY_METRICS = ("tip_rms_after_tf_mm", "tip_settling_time_2pct_s", "max_tracking_error_deg",
                   "peak_voltage_V")

#: The runs a study summary counts apart (:func:`outcomes`): name -> what it means.
OUTCOMES = {
    "diverged": "left the valid range",
    "not_settled": "tip vibration still above 2 % of the maneuver's peak at the end",
    "voltage_limit": "PZT voltage reached the voltage limit",
    "torque_limit": "hub torque reached the torque limit",
    "outside_layer": "sigma outside its boundary layer after t_f longer than the design "
                     "allows",
}

#: A run "reached" a limit when its peak is within this fraction of it (the commands
#: are clipped to the limit exactly).
_LIMIT_TOLERANCE = 1e-6
#: A parameter "separates" a group of runs from the rest when the probability that a run
#: of the group has the larger value (the ROC area of the parameter as a classifier) is
#: at least this far from 1/2.
_SEPARATION = 0.25


# ------------------------------------------------------------------------ results
@dataclass
class StudyResult:
    """Per-run parameters and metrics of a study.

    Attributes
    ----------
    records : list of dict
        One per run, sorted by ``index``: ``parameters`` (the varied values),
        ``seed`` (noise seed), ``diverged``, ``diverged_at`` (time [s], NaN if
        the run did not diverge), ``metrics``
        (:data:`~smartbeam.loop.metrics.METRIC_NAMES`; NaN for diverged runs),
        ``engine`` (the engine that simulated it, :mod:`smartbeam.loop.engine`) and
        ``error`` if the plant could not be built.
    info : dict
        The study's settings (as in ``study.json``).
    trace_time : ndarray or None
        Times of the decimated tip traces [s].
    tip_traces : ndarray, shape (n_runs, len(trace_time)), or None
        Tip deflection [m] of every run (NaN rows for failed runs).

    Examples
    --------
    >>> recs = [{"index": i, "parameters": {"tip_mass": 0.01 * i}, "seed": 0,
    ...          "diverged": False, "diverged_at": float("nan"),
    ...          "metrics": {m: 0.1 * (i + 1) for m in METRIC_NAMES}} for i in range(3)]
    >>> res = StudyResult(recs, info={"kind": "monte_carlo"})
    >>> res.values("tip_mass").tolist() == [0.0, 0.01, 0.02]
    True
    >>> bool(np.all(res.metric("peak_voltage_V") == [0.1 * (i + 1) for i in range(3)]))
    True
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
        """Array of metric ``name`` over the runs (NaN for diverged or failed runs and for
        a metric a record does not hold)."""
        if name not in METRIC_NAMES:
            raise ValueError(f"name must be one of {METRIC_NAMES}, got {name!r}")
        values = (rec["metrics"].get(name) for rec in self.records)
        return np.array([math.nan if v is None else float(v) for v in values])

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

    def outcomes(self, **limits):
        """The runs that went wrong, by kind (:data:`OUTCOMES`), and the parameters that
        separate them; keywords as in :func:`outcomes`."""
        return outcomes(self, **limits)

    @classmethod
    def from_arrays(cls, parameters, metrics, *, info=None):
        """A study result from per-run arrays, e.g. of runs made elsewhere (on hardware).

        Parameters
        ----------
        parameters : mapping
            ``name -> values`` of the varied parameters, one value per run.
        metrics : mapping
            ``name -> values`` (names of :data:`~smartbeam.loop.metrics.METRIC_NAMES`),
            one value per run; a NaN marks a run without that metric.
        info : dict, optional
            The study's settings (default ``{"kind": "monte_carlo"}``).

        Returns
        -------
        StudyResult
            No run diverged, every seed 0.

        Examples
        --------
        >>> res = StudyResult.from_arrays({"tip_mass": [0.0, 0.01, 0.02]},
        ...                               {"peak_voltage_V": [30.0, 35.0, 41.0]})
        >>> len(res), res.values("tip_mass").tolist(), res.metric("peak_voltage_V")[2]
        (3, [0.0, 0.01, 0.02], np.float64(41.0))
        """
        columns = {**{("parameters", k): v for k, v in parameters.items()},
                   **{("metrics", k): v for k, v in metrics.items()}}
        unknown = sorted(set(metrics) - set(METRIC_NAMES))
        if unknown:
            raise ValueError(f"metrics may only name {METRIC_NAMES}, got {unknown}")
        arrays = {key: np.asarray(v, dtype=float).reshape(-1) for key, v in columns.items()}
        sizes = {a.size for a in arrays.values()}
        if len(sizes) != 1:
            raise ValueError("parameters and metrics must hold one value per run each, got "
                             f"lengths {sorted(sizes)}")
        n = sizes.pop()
        records = [{"index": i, "seed": 0, "diverged": False, "diverged_at": math.nan,
                    "parameters": {k: float(a[i]) for (part, k), a in arrays.items()
                                   if part == "parameters"},
                    "metrics": {k: float(a[i]) for (part, k), a in arrays.items()
                                if part == "metrics"}} for i in range(n)]
        return cls(records, info={"kind": "monte_carlo"} if info is None else dict(info))

    @classmethod
    def load(cls, out):
        """Deprecated name of :func:`read_study`."""
        warnings.warn("StudyResult.load is deprecated, use smartbeam.studies.read_study",
                      FutureWarning, stacklevel=2)
        return read_study(out)

    def __getitem__(self, key):
        """Deprecated: the fields by name, as the dict :func:`read_study` once returned."""
        if key not in ("records", "info", "trace_time", "tip_traces"):
            raise KeyError(key)
        warnings.warn(f"result[{key!r}] is deprecated, use result.{key}", FutureWarning,
                      stacklevel=2)
        return getattr(self, key)


def read_study(out):
    """Read a study folder written with ``out=`` (complete or not).

    Parameters
    ----------
    out : str or os.PathLike
        The study folder (``monte_carlo(..., out=...)``, ``sweep``, ``smartbeam
        montecarlo --out``).

    Returns
    -------
    StudyResult

    Raises
    ------
    ValueError
        If ``out`` holds no ``study.json``.
    FileFormatError
        For a file of another format or version (naming the file), e.g. a folder of
        the previous release: re-run that study into a new folder.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     res = sweep({"tip_mass": [0.0, 0.05]}, out=tmp, plant_modes=4,
    ...                 sample_rate=2000.0, t_end=2.6)
    ...     back = read_study(tmp)
    >>> back.values("tip_mass").tolist() == res.values("tip_mass").tolist()
    True
    """
    return StudyResult(**read_study_fields(out))


def summarize(result: StudyResult, percentiles=(5, 25, 50, 75, 95)):
    """Mean, standard deviation, extremes and percentiles of every metric.

    Statistics are over the runs with a finite value (diverged and failed runs and
    infinite settling times are counted, not averaged).

    Parameters
    ----------
    result : StudyResult
        A study's result.
    percentiles : sequence of float, optional
        Percentiles to report, in percent.

    Returns
    -------
    dict
        ``{"n_runs", "n_diverged", "n_failed", "engines", "metrics": {name: {"n",
        "n_nonfinite", "mean", "std", "min", "max", "p5", ...}}, "outcomes"}``;
        ``engines`` lists the engines that simulated the runs
        (:mod:`smartbeam.loop.engine`), ``outcomes`` the runs that did not settle, ran
        into a limit or stayed outside the boundary layer too long, and what separates
        them (:func:`outcomes`).

    Examples
    --------
    >>> res = StudyResult.from_arrays({"tip_mass": [0.0, 0.01, 0.02]},
    ...                               {"peak_voltage_V": [0.1, 0.2, 0.3]})
    >>> s = summarize(res)["metrics"]["peak_voltage_V"]
    >>> bool(np.isclose(s["mean"], 0.2) and np.isclose(s["p50"], 0.2)), s["n"]
    (True, 3)
    """
    out = {"n_runs": len(result), "n_diverged": int(result.diverged.sum()),
           "n_failed": int(result.failed.sum()),
           "engines": sorted({rec["engine"] for rec in result.records if rec.get("engine")}),
           "metrics": {}}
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
    out["outcomes"] = outcomes(result)
    return out


def _roc_area(x, flagged):
    """P(x of a flagged run > x of another), ties half (Mann-Whitney U / n1 n0)."""
    a, b = x[flagged], x[~flagged]
    greater = (a[:, None] > b[None, :]).sum() + 0.5 * (a[:, None] == b[None, :]).sum()
    return float(greater / (a.size * b.size))


def outcomes(result: StudyResult, *, voltage_limit=None, torque_limit=None,
             settling_time=None):
    """The runs that went wrong, by kind, and the parameters that separate them.

    Parameters
    ----------
    result : StudyResult
    voltage_limit, torque_limit : float, optional
        [V], [N m]; default the study's recorded arm's (``info['params']``); a limit
        that is not known is not counted.
    settling_time : float, optional
        Time after ``t_f`` [s] by which the sliding variable must be back inside its
        boundary layer for good (the design requirements' ``settling_time``, which the
        automatic design certifies); default the study's (``info['settling_time']``,
        recorded from the design's requirements). A run whose ``sigma_out_of_layer_s``
        (:func:`~smartbeam.loop.sigma_out_of_layer_time`) exceeds it is counted as
        ``outside_layer``; not counted when the time is not known.

    Returns
    -------
    dict
        For each kind of :data:`OUTCOMES` with a known criterion: ``n`` (runs), ``runs``
        (their indices), ``limit`` (the criterion's value: the limit [V], [N m] or
        ``settling_time`` [s]; None for the others) and ``separated_by``, a list
        (strongest first) of the varied
        parameters whose values tell those runs from the rest: ``parameter``,
        ``roc_area`` (probability that such a run has the larger value; 1: every one
        larger, 0: every one smaller), ``median`` of the group and ``median_rest``.
        A parameter is listed when its ROC area is at least 0.25 from 1/2.

    Examples
    --------
    >>> res = StudyResult.from_arrays(
    ...     {"tip_mass": [0.0, 0.1, 0.2, 0.3]},
    ...     {"peak_voltage_V": [90.0, 120.0, 150.0, 150.0],
    ...      "tip_settling_time_2pct_s": [0.5, 0.7, float("inf"), float("inf")]})
    >>> out = outcomes(res, voltage_limit=150.0)
    >>> out["voltage_limit"]["n"], out["not_settled"]["runs"]
    (2, [2, 3])
    >>> out["not_settled"]["separated_by"][0]["parameter"]
    'tip_mass'
    """
    info = result.info or {}
    params = info.get("params") or {}
    if voltage_limit is None:
        voltage_limit = params.get("voltage_limit")
    if torque_limit is None:
        torque_limit = params.get("torque_limit")
    if settling_time is None:
        settling_time = info.get("settling_time")
    index = np.array([int(rec.get("index", i)) for i, rec in enumerate(result.records)])
    ok = ~(result.diverged | result.failed)
    flags = {"diverged": result.diverged,
             "not_settled": ok & np.isposinf(result.metric("tip_settling_time_2pct_s"))}
    limits = {}
    for kind, metric, limit, scale in (
            ("voltage_limit", "peak_voltage_V", voltage_limit, 1 - _LIMIT_TOLERANCE),
            ("torque_limit", "peak_torque_Nm", torque_limit, 1 - _LIMIT_TOLERANCE),
            ("outside_layer", "sigma_out_of_layer_s", settling_time, None)):
        if limit is not None and math.isfinite(float(limit)):
            x = result.metric(metric)
            with np.errstate(invalid="ignore"):
                flags[kind] = ok & (x >= scale * float(limit) if scale is not None
                                    else x > float(limit))
            limits[kind] = float(limit)
    names = result.parameter_names
    out = {}
    for kind, flagged in flags.items():
        entry = {"n": int(flagged.sum()), "runs": index[flagged].tolist(),
                 "limit": limits.get(kind), "separated_by": []}
        if 0 < flagged.sum() < flagged.size:
            for name in names:
                x = result.values(name)
                if not np.all(np.isfinite(x)) or np.ptp(x) == 0:
                    continue
                area = _roc_area(x, flagged)
                if abs(area - 0.5) >= _SEPARATION:
                    entry["separated_by"].append(
                        {"parameter": name, "roc_area": area,
                         "median": float(np.median(x[flagged])),
                         "median_rest": float(np.median(x[~flagged]))})
            entry["separated_by"].sort(key=lambda e: -abs(e["roc_area"] - 0.5))
        out[kind] = entry
    return out


# ------------------------------------------------------------------------- driver
def _check_seed(seed):
    _validate.seed("seed", seed)


def _check_overlap(fixed, varied, what):
    """Refuse a ``fixed`` entry that would silently override a varied one."""
    both = sorted(set(fixed) & set(varied))
    if both:
        raise ValueError(f"fixed and {what} both name {both}: a parameter is either held "
                         f"(fixed) or varied ({what}); drop it from one of them")


def _info(kind, seed, n_runs, spec, entries, fixed):
    """The study's settings, as written to study.json."""
    return {"format": STUDY_FORMAT, "kind": kind, "seed": int(seed), "n_runs": n_runs,
            **entries, "fixed": {k: float(v) for k, v in sorted(fixed.items())},
            "settings": spec.settings(), "params": params_digest(spec.params),
            "design": design_digest(spec.design if spec.loop is None else _LoopGains(spec.loop)),
            "settling_time": _settling_time(spec),
            **({"loop": spec.loop.kind} if spec.loop is not None else {})}


def _settling_time(spec):
    """The design requirements' ``settling_time`` [s] (how long after ``t_f`` sigma may
    stay outside its boundary layer), or None for gains without requirements."""
    req = None if spec.loop is not None else getattr(spec.design, "requirements", None)
    value = getattr(req, "settling_time", None)
    return None if value is None else float(value)


class _LoopGains:
    """A given loop's controller as a design for the digest: its exported form."""

    def __init__(self, loop):
        self.loop = loop

    def to_dict(self):
        return export_controller(self.loop)


def _run(spec, info, run_list, out, **kwargs):
    result = StudyResult(**run_study(spec, info, run_list, out=out, **kwargs))
    if out is not None:
        write_summary(out, summarize(result))
    return result


@trajectory_keyword
def monte_carlo(n_runs, *, distributions=None, fixed=None, seed=0, executor=None, jobs=None,
                chunk_size=100, out=None, progress=None, batch_size=None, scheduler=None,
                params=None, design=None,
                design_modes=3, plant_modes=DEFAULT_PLANT_MODES, sample_rate=DEFAULT_SAMPLE_RATE,
                theta_f_deg=60.0,
                t_f=2.0, t_end=5.0, torque_start=0.0, pzt=True, traces=False,
                trace_rate=100.0, loop=None):
    """Monte Carlo study of the nominal design on randomly perturbed plants.

    Parameters
    ----------
    n_runs : int
        Number of runs (>= 1).
    distributions : dict, optional
        Parameter name (:data:`~smartbeam.studies.PARAMETERS`) ->
        :class:`~smartbeam.studies.Uniform` or :class:`~smartbeam.studies.Normal`
        (default :func:`~smartbeam.studies.default_distributions` of ``params``).
    fixed : dict, optional
        Parameter name -> value held for every run (e.g. ``{"sensor_noise": 0.005}``); it
        replaces a default distribution of the same name, but may not name one of
        explicit ``distributions`` (an error: a parameter is held or varied).
    seed : int, optional
        Seed of the study (see the module notes on reproducibility).
    executor : None, 'process', 'dask', dask.distributed.Client or concurrent.futures.Executor
        Where the batches run (default: this process): a local process pool, a Dask
        cluster (the ``distributed`` extra), or any executor; see
        :mod:`smartbeam.studies.executors`. The results do not depend on it.
    jobs : int, optional
        Workers of the ``'process'`` pool or of the local Dask cluster (default: the CPU
        count).
    chunk_size : int, optional
        Runs per chunk: the unit of the files in ``out`` and of ``progress`` (default 100).
    out : path, optional
        Folder for incremental, resumable results (default: keep in memory).
    progress : callable, optional
        ``progress(done_runs, n_runs)``, called after every chunk.
    batch_size : int, optional
        Runs simulated together in one vectorised batch, the unit of work of the
        executor (rounded up to whole chunks; default: up to 500 runs, half the study if
        that is less, and half of a study of fewer than two chunks when each half has at
        least 32 runs; see ``smartbeam.studies.runner.batch_runs``). Smaller batches
        spread a study over more workers, at a higher cost per run.
    scheduler : str, optional
        Address of a running Dask scheduler (``"tcp://host:8786"``) for
        ``executor='dask'``; default: a local cluster of ``jobs`` workers.
    params : ArmParameters, optional
        Nominal parameters (default :meth:`ArmParameters.paper`).
    design : smartbeam.design.DesignSet, optional
        Gains (default :func:`smartbeam.design.default_design` on the nominal model).
    design_modes, plant_modes : int, optional
        Modes of the design model and of the simulated plants (defaults 3 and 10).
    sample_rate : float, optional
        Loop rate [Hz] (default 10 kHz).
    trajectory : QuinticTrajectory, optional
        The maneuver, flown as its amplitude from 0 (default the paper's, 60 degrees in
        2 s: :meth:`QuinticTrajectory.paper`); ``theta_f_deg`` and ``t_f`` are its
        deprecated form.
    t_end : float, optional
        Simulated time [s] (default 5).
    torque_start : float, optional
        Time the constant disturbance torque starts [s] (default 0).
    pzt : bool, optional
        False: the motor-only loop (no PZT control).
    traces : bool, optional
        Keep every run's tip deflection at ``trace_rate`` (for
        :func:`~smartbeam.studies.plot_tip_envelope`).
    trace_rate : float, optional
        Rate of the kept traces [Hz] (default 100).
    loop : SampledLoop, optional
        Study this loop instead of the composite loop of ``design``: any loop kind
        (composite, motor-only, LQR, PPF, SRF; see :func:`smartbeam.studies.controller_loops`).
        Each run replaces its plant (and its slow law's boundary layer or switching gain
        when the scenario varies them); ``params``, ``design``, ``plant_modes``,
        ``sample_rate`` and ``pzt`` come from the loop. The loop travels to the workers
        of any executor (pickled; its python-control systems as their matrices).

    Returns
    -------
    StudyResult

    Raises
    ------
    ValueError
        For unknown parameter names, bad arguments, or an ``out`` folder that holds a
        study with other settings (a :class:`~smartbeam.exceptions.FileFormatError` if it
        holds a study of another format, e.g. of the previous release).

    Examples
    --------
    >>> from smartbeam.studies import Uniform
    >>> res = monte_carlo(2, distributions={"hub_inertia": Uniform(0.09, 0.11)},
    ...                   plant_modes=4, sample_rate=2000.0, t_end=2.6)
    >>> len(res), res.parameter_names
    (2, ['hub_inertia'])
    >>> res.summary()["n_diverged"]
    0
    """
    check_chunking(n_runs, chunk_size, batch_size)
    check_executor(executor, jobs, scheduler)
    check_out_folder(out)
    dists = default_distributions(params) if distributions is None else dict(distributions)
    fixed = real_values({} if fixed is None else fixed, "fixed")
    check_parameter_names(dists, "distributions")
    check_parameter_names(fixed, "fixed")
    if distributions is not None:  # fixed values hold names of the default ones (documented)
        _check_overlap(fixed, dists, "distributions")
    _check_seed(seed)
    def plan(spec):
        check_distributions(spec.params, dists)
        return ([sample_values(dists, seed, i) for i in range(n_runs)],
                {"distributions": {k: v.to_dict() for k, v in sorted(dists.items())}})

    return _study("monte_carlo", plan, n_runs=n_runs, seed=seed, fixed=fixed,
                  executor=executor, jobs=jobs,
                  scheduler=scheduler, out=out, chunk_size=chunk_size, batch_size=batch_size,
                  progress=progress, params=params, design=design, design_modes=design_modes,
                  plant_modes=plant_modes, sample_rate=sample_rate, theta_f_deg=theta_f_deg,
                  t_f=t_f, t_end=t_end, torque_start=torque_start, pzt=pzt, traces=traces,
                  trace_rate=trace_rate, loop=loop)


def _study(kind, plan, *, n_runs, seed, fixed, executor, jobs, scheduler, out, chunk_size,
           batch_size, progress, **spec_settings):
    """What :func:`monte_carlo` and :func:`sweep` share: the executor started first (its
    workers import while the nominal design is computed here), the spec, the runs of
    ``plan(spec) -> (values per run, study settings)`` with ``fixed`` applied, and the
    resumable run."""
    n_tasks = -(-n_runs // batch_runs(n_runs, chunk_size, batch_size))
    with open_executor(executor, jobs, scheduler, warm_up=True, n_tasks=n_tasks) as pool:
        spec = make_spec(**spec_settings)
        check_run_values(spec.params, fixed, spec_settings["torque_start"], "fixed")
        points, settings = plan(spec)
        run_list = [(i, {**values, **fixed}, noise_seed(seed, i))
                    for i, values in enumerate(points)]
        info = _info(kind, seed, len(run_list), spec, settings, fixed)
        return _run(spec, info, run_list, out, executor=pool, chunk_size=chunk_size,
                    batch_size=batch_size, progress=progress)


@trajectory_keyword
def sweep(grid, *, fixed=None, seed=0, executor=None, jobs=None, chunk_size=100, out=None,
          progress=None, batch_size=None, scheduler=None, params=None, design=None,
          design_modes=3, plant_modes=DEFAULT_PLANT_MODES,
          sample_rate=DEFAULT_SAMPLE_RATE, theta_f_deg=60.0, t_f=2.0, t_end=5.0, torque_start=0.0,
          pzt=True, traces=False, trace_rate=100.0, loop=None):
    """Full-factorial sweep of the nominal design over a grid of parameter values.

    Parameters
    ----------
    grid : dict
        Parameter name (:data:`~smartbeam.studies.PARAMETERS`) -> sequence of values;
        the runs are the Cartesian product, in ``itertools.product`` order of the names
        as given.
    fixed, seed, executor, jobs, chunk_size, out, progress, batch_size, scheduler, params,
    design, design_modes, plant_modes, sample_rate, trajectory, t_end, torque_start, pzt,
    traces, trace_rate, loop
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
    check_executor(executor, jobs, scheduler)
    check_out_folder(out)
    _validate.instance("grid", grid, dict, "a dict: parameter name -> list of values")
    if not grid:
        raise ValueError("grid must be a non-empty dict: parameter name -> list of values")
    check_parameter_names(grid, "grid")
    fixed = real_values({} if fixed is None else fixed, "fixed")
    check_parameter_names(fixed, "fixed")
    _check_overlap(fixed, grid, "grid")
    axes = [grid_values(name, values) for name, values in grid.items()]
    check_chunking(math.prod(len(a) for a in axes), chunk_size, batch_size)  # before listing
    points = list(itertools.product(*axes))
    _check_seed(seed)
    names = list(grid)

    def plan(spec):
        for name, values in zip(names, axes, strict=True):
            for value in values:
                check_run_values(spec.params, {name: value}, torque_start,
                                 f"grid[{name!r}]")
        return ([dict(zip(names, point, strict=True)) for point in points],
                {"grid": {k: list(v) for k, v in zip(names, axes, strict=True)}})

    return _study("sweep", plan, n_runs=len(points), seed=seed, fixed=fixed,
                  executor=executor, jobs=jobs,
                  scheduler=scheduler, out=out, chunk_size=chunk_size, batch_size=batch_size,
                  progress=progress, params=params, design=design, design_modes=design_modes,
                  plant_modes=plant_modes, sample_rate=sample_rate, theta_f_deg=theta_f_deg,
                  t_f=t_f, t_end=t_end, torque_start=torque_start, pzt=pzt, traces=traces,
                  trace_rate=trace_rate, loop=loop)
