"""Running a study: batches of runs on an executor, written to a resumable folder.

:func:`run_study` takes a :class:`StudySpec` (everything a worker needs to build
and simulate a run) and a list of runs ``(index, values, noise_seed)``, cuts
them into batches and simulates every batch as one vectorised
:func:`~smartbeam.loop.batch.simulate_batch` call.

Batches and chunks
    A *chunk* (``chunk_size`` runs, default 100) is the unit of the files in the
    study folder and of the progress reports; a *batch* (:func:`batch_runs`: whole
    chunks, up to about 500 runs -- the batched kernel's cost per run falls until
    then -- or half of a study smaller than two chunks) is the unit of work of the
    executor. Batches are aligned to fixed run
    indices (batch ``k`` holds runs ``k G .. (k + 1) G - 1``) and a batch is always
    simulated whole, even when some of its chunks are already on disk, so the numbers
    of a run depend on the seed, its index, ``n_runs``, ``chunk_size`` and
    ``batch_size`` only -- not on the executor, the number of workers, the order in
    which batches finish, or an interruption and resume. (The batch's size and
    composition move results at round-off, about 1e-11 relative, since BLAS sums a
    product in an order that depends on the matrix width.)

Scale-out
    ``executor`` is ``None`` (this process), ``'process'`` (a local process pool of
    ``jobs`` workers), ``'dask'`` (a Dask cluster: ``scheduler`` address, or a local
    cluster of ``jobs`` workers), a ``dask.distributed.Client`` or any
    :class:`concurrent.futures.Executor`; see :mod:`smartbeam.studies.executors`.
    Results are written by the calling process, so workers need no shared file
    system; they need smartbeam installed.

The study folder (``out=DIR``)
    ``DIR/study.json`` records the study's settings; every finished chunk is
    written at once as ``DIR/runs-<first>-<last>.jsonl`` -- a header line
    ``{"format": ..., "runs": [first, last]}`` and then one JSON object per run --
    plus ``runs-<first>-<last>.npz`` with the decimated tip traces if requested;
    ``DIR/summary.json`` holds the statistics of a finished study. Every JSON
    file is written with :mod:`smartbeam._json` (``NaN`` as ``"nan"``) and
    carries the format :data:`STUDY_FORMAT`. Re-running the same call skips the
    runs already on disk; an interrupted study keeps every chunk that finished.
    A folder of the previous release (study format 1, ``NaN`` written as
    ``null``) is refused, not resumed: start a new folder (the same call
    reproduces the same runs).

Integrity
    A study holds the folder's lock (``DIR/.smartbeam.lock``, created exclusively,
    with its pid and host; ``smartbeam._files.FolderLock``) from before it reads
    ``study.json`` until it returns, so two studies started at once into one folder
    cannot both write it; a lock left by a process that no longer runs on this machine
    is taken over with a warning. ``study.json`` carries a digest of its own content,
    and every chunk's header the digest of the study's settings
    (:func:`settings_digest`), its run range (also in its file name), a digest of its
    run lines and one of its traces: a hand-edited ``study.json``, a chunk of another
    study, a copied, edited or duplicated chunk and swapped traces are refused on resume
    and on reading, naming the file. Traces are read with ``allow_pickle=False``.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import hashlib
import json
import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import _files, _json, _validate
from .._files import FolderLock
from ..design import DesignRequirements, design_all
from ..exceptions import FileFormatError, InputTypeError, ParameterWarning, ResourceLimitError
from ..loop.base import SampledLoop
from ..loop.batch import simulate_batch
from ..loop.factory import build_loop
from ..loop.layout import DEFAULT_PLANT_MODES, DEFAULT_SAMPLE_RATE, check_history
from ..loop.metrics import METRIC_NAMES
from ..model.arm import FlexibleArm
from ..model.parameters import ArmParameters
from ..model.timescale import split
from ..trajectory import QuinticTrajectory
from .executors import check_executor, open_executor
from .scenario import apply_law_values, apply_values, run_disturbances

__all__ = [
    "DEFAULT_BATCH_SIZE",
    "MAX_STUDY_RUNS",
    "MIN_SHARED_BATCH",
    "STUDY_FORMAT",
    "StudySpec",
    "batch_runs",
    "check_chunking",
    "check_out_folder",
    "design_digest",
    "make_spec",
    "params_digest",
    "probe_writable",
    "read_study_fields",
    "run_study",
    "settings_digest",
    "write_summary",
]

#: The ``format`` header of every JSON file of a study folder (study.json, summary.json,
#: the chunk files' first line).
STUDY_FORMAT = {"name": "smartbeam-study", "version": 3}

_PREVIOUS_FORMAT = 1  # the unnamed integer format of the previous release

#: Runs per batch by default (see :func:`batch_runs`): the batched kernel's cost per run
#: and step falls with the batch up to about this size (its Python overhead per step is
#: shared by the batch) and rises beyond it (the step's arrays leave the cache).
DEFAULT_BATCH_SIZE = 500

#: The smallest half a study of fewer than two chunks is split into by default (see
#: :func:`batch_runs`): two workers share a study of at least twice this many runs; a
#: smaller one stays one batch (a second batch's own cost, about 50 ms, would outweigh
#: the share).
MIN_SHARED_BATCH = 32


# ----------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class StudySpec:
    """Everything a worker needs to build and run a chunk (picklable).

    Build it with :func:`make_spec` (which checks the arguments).

    Attributes
    ----------
    params : ArmParameters
        Nominal parameters (the design's and, with a scenario's values applied,
        each run's plant).
    design : DesignSet
        The nominal gains.
    design_modes, plant_modes : int
    sample_rate : float
        Loop rate [Hz].
    theta_f_deg, t_f, t_end, torque_start : float
        Maneuver [deg], its time, the simulated time and the disturbance start [s].
    pzt : bool
    trace_decimate : int or None
        Keep every ``trace_decimate``-th sample of the tip (None: no traces).
    loop : SampledLoop or None
        The nominal loop, when the study was given one (any loop kind); None: the
        composite loop of ``design`` (:func:`~smartbeam.loop.build_loop`).

    Examples
    --------
    >>> spec = make_spec(None, None, plant_modes=4, sample_rate=2000.0, t_end=2.6,
    ...                  traces=True, trace_rate=100.0)
    >>> spec.trace_decimate, spec.settings()["t_end"]
    (20, 2.6)
    """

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
    loop: object = None

    def settings(self):
        """The settings as recorded in ``study.json``."""
        return {"design_modes": self.design_modes, "plant_modes": self.plant_modes,
                "sample_rate_Hz": self.sample_rate, "theta_f_deg": self.theta_f_deg,
                "t_f": self.t_f, "t_end": self.t_end, "torque_start": self.torque_start,
                "pzt": self.pzt, "trace_decimate": self.trace_decimate}

    def trace_time(self):
        """Times of the kept tip traces [s], or None."""
        if not self.trace_decimate:
            return None
        t = np.arange(round(self.t_end * self.sample_rate) + 1) / self.sample_rate
        return t[::self.trace_decimate]


def make_spec(params, design, *, design_modes=3, plant_modes=DEFAULT_PLANT_MODES,
              sample_rate=DEFAULT_SAMPLE_RATE,
              theta_f_deg=60.0, t_f=2.0, t_end=None, torque_start=0.0, pzt=True,
              traces=False, trace_rate=100.0, loop=None):
    """A checked :class:`StudySpec` (arguments as in :func:`~smartbeam.studies.monte_carlo`).

    ``params`` None is :meth:`ArmParameters.paper`; ``design`` None is
    the paper case's design (``design_all(model, DesignRequirements.paper())``) on
    ``design_modes`` modes; ``t_end``
    None is ``t_f + 3``. With a ``loop`` (any :class:`~smartbeam.loop.SampledLoop`), the
    study perturbs that loop: its plant's parameters, mode count and its sample rate
    replace ``params``, ``plant_modes`` and ``sample_rate``, and ``design`` is unused.

    Raises
    ------
    ValueError
        Naming the bad argument.

    Examples
    --------
    >>> make_spec(None, None, t_f=2.0, t_end=1.0)
    Traceback (most recent call last):
    ...
    ValueError: t_end must be a finite number > t_f = 2.0 [s], got 1.0
    """
    if loop is not None:
        _validate.instance("loop", loop, SampledLoop,
                           "a smartbeam loop (CompositeLoop, CompensatorLoop)")
        if params is not None or design is not None:
            raise ValueError("give either loop or params/design, not both: a loop carries its "
                             "plant's parameters and its gains")
        params, plant_modes, sample_rate = (loop.plant.params, loop.plant.n_modes,
                                            loop.sample_rate)
        design_modes, pzt = loop.model.n_modes, loop.pzt_on
    params = ArmParameters.paper() if params is None else params
    _validate.instance("params", params, ArmParameters, "an ArmParameters")
    pzt = _validate.boolean("pzt", pzt)
    design_modes = _validate.integer("design_modes", design_modes, low=1)
    plant_modes = _validate.integer("plant_modes", plant_modes, low=1)
    sample_rate = _validate.real("sample_rate", sample_rate, low=0.0, low_open=True,
                                 unit="[Hz]")
    theta_f_deg = _validate.real("theta_f_deg", theta_f_deg)
    t_f = _validate.real("t_f", t_f, low=0.0, low_open=True, unit="[s]")
    torque_start = _validate.real("torque_start", torque_start, low=0.0, unit="[s]")
    if t_end is None:
        t_end = t_f + 3.0
    try:
        t_end = _validate.real("t_end", t_end, low=t_f, low_open=True)
    except ValueError as err:
        if isinstance(err, TypeError):
            raise
        raise ValueError(f"t_end must be a finite number > t_f = {t_f!r} [s], got "
                         f"{t_end!r}") from None
    trace_rate = _validate.real("trace_rate", trace_rate, low=0.0, low_open=True,
                                high=sample_rate, unit="[Hz] (at most sample_rate)")
    QuinticTrajectory.from_degrees(0.0, theta_f_deg, t_f)  # a maneuver any arm can fly
    n_steps = t_end * sample_rate
    check_history(n_steps, 1 if traces else 0, n_runs=DEFAULT_BATCH_SIZE, per_step=32,
                  every=max(1, round(sample_rate / trace_rate)) if traces else n_steps + 1,
                  what="a study's batch",
                  hint="lower t_end or sample_rate, or the trace_rate of the kept traces")
    if design is None and loop is None:
        design = design_all(split(FlexibleArm(params, design_modes)), DesignRequirements.paper())
    decimate = max(1, round(sample_rate / trace_rate)) if traces else None
    return StudySpec(params=params, design=design, design_modes=int(design_modes),
                     plant_modes=int(plant_modes), sample_rate=float(sample_rate),
                     theta_f_deg=float(theta_f_deg), t_f=float(t_f), t_end=float(t_end),
                     torque_start=float(torque_start), pzt=bool(pzt),
                     trace_decimate=decimate, loop=loop)


def design_digest(design):
    """A short hash of a design's gains, recorded in ``study.json``.

    A resumed study recomputes its default design; the solver reports
    (``solver_report`` entries, which hold timings) are left out, so only the gains
    and settings count.

    Parameters
    ----------
    design : DesignSet or object
        Anything with a ``to_dict()`` (otherwise its ``repr`` is hashed).

    Returns
    -------
    str
        16 hexadecimal digits.

    Examples
    --------
    >>> class Gains:
    ...     def __init__(self, k, seconds):
    ...         self.k, self.seconds = k, seconds
    ...     def to_dict(self):
    ...         return {"k": self.k, "solver_report": {"solve_time": self.seconds}}
    >>> design_digest(Gains(2.0, 0.1)) == design_digest(Gains(2.0, 0.3))
    True
    >>> design_digest(Gains(2.0, 0.1)) == design_digest(Gains(2.5, 0.1))
    False
    """
    def strip(value):
        if isinstance(value, dict):
            return {k: strip(v) for k, v in value.items() if k != "solver_report"}
        if isinstance(value, (list, tuple)):
            return [strip(v) for v in value]
        return value

    to_dict = getattr(design, "to_dict", None)
    data = _json.encode(strip(to_dict())) if to_dict else repr(design)
    text = _canonical(data)
    return _digest(text)[:16]


def params_digest(params):
    """The nominal parameters as recorded in ``study.json`` (encoded JSON form).

    Examples
    --------
    >>> params_digest(ArmParameters.paper())["hub_inertia"] == ArmParameters.paper().hub_inertia
    True
    """
    return _json.encode(dataclasses.asdict(params))


# ------------------------------------------------------------------- argument checks
#: Most runs one study call may have (Monte Carlo runs, grid points).
MAX_STUDY_RUNS = 1_000_000


def check_chunking(n_runs, chunk_size, batch_size=None):
    """Raise ValueError unless ``n_runs`` and ``chunk_size`` are integers >= 1 and
    ``batch_size`` is None or one.

    Examples
    --------
    >>> check_chunking(10, 0)
    Traceback (most recent call last):
    ...
    ValueError: chunk_size must be an integer >= 1, got 0
    """
    n_runs = _validate.integer("n_runs", n_runs, low=1)
    if n_runs > MAX_STUDY_RUNS:
        raise ResourceLimitError(
            f"a study of {n_runs} runs is above the {MAX_STUDY_RUNS} runs one study call "
            "may have (its run list alone would fill the memory, and at about 10 ms per run "
            "it would take days): split it into studies of fewer runs (other seeds) or a "
            "coarser grid", needed=n_runs, limit=MAX_STUDY_RUNS)
    _validate.integer("chunk_size", chunk_size, low=1)
    _validate.integer("batch_size", batch_size, low=1, allow_none=True)


def batch_runs(n_runs, chunk_size, batch_size=None):
    """Runs per batch: ``batch_size`` (default: :data:`DEFAULT_BATCH_SIZE`, or half the
    study if that is smaller, so that two workers share a small study) rounded up to
    whole chunks -- except that by default a study of fewer than two chunks is split in
    half (a batch, and a chunk file, of less than ``chunk_size`` runs) when each half
    has at least :data:`MIN_SHARED_BATCH` runs.

    Batch ``k`` holds the runs ``k G .. (k + 1) G - 1`` of ``G = batch_runs(...)``.

    Examples
    --------
    >>> batch_runs(1000, 100), batch_runs(200, 100), batch_runs(10_000, 100)
    (500, 100, 500)
    >>> batch_runs(100, 100), batch_runs(150, 100), batch_runs(60, 100)
    (50, 75, 100)
    >>> batch_runs(10_000, 100, batch_size=250), batch_runs(10, 1000)
    (300, 1000)
    """
    if batch_size is not None:
        target = batch_size
    else:
        target = min(DEFAULT_BATCH_SIZE, math.ceil(n_runs / 2))
        if MIN_SHARED_BATCH <= target < chunk_size:
            return target
    return int(chunk_size) * max(1, math.ceil(target / chunk_size))


# ---------------------------------------------------------------------- one batch
def _shared_key(plant_params, slow):
    """The key under which runs share a loop, or None when the values cannot be hashed."""
    key = (plant_params, slow)
    try:
        hash(key)
    except TypeError:
        return None
    return key


def _batch_plants(plant_params, n_modes):
    """The plant of each of ``plant_params`` (None where it is to be built on its own): the
    distinct ones built together (:meth:`FlexibleArm.many`, their eigen-solves in one
    iteration), equal parameters sharing one plant."""
    distinct, where = [], []
    seen = {}
    for p in plant_params:
        try:
            slot = seen.setdefault(p, len(distinct))
        except TypeError:  # unhashable: a plant of its own
            slot = len(distinct)
        if slot == len(distinct):
            distinct.append(p)
        where.append(slot)
    if len(distinct) < 2:  # nothing to share: built with its loop
        return [None] * len(plant_params)
    try:
        arms = FlexibleArm.many(distinct, n_modes)
    except ValueError:  # built one by one, each run with its own error
        return [None] * len(plant_params)
    return [arms[slot] for slot in where]


def _simulate_runs(spec: StudySpec, runs):
    """Build and simulate runs = [(index, values, noise_seed), ...] as one batch.

    Returns (records, traces or None) in the order of ``runs``. The nominal loop (the
    same for every run) is built once; each run replaces its plant (and its slow law,
    if the run varies the law's scalars). Runs whose plant and law values are the same
    (a sweep over noise or disturbance, a grid's repeated plants) share one plant and
    loop: the same object gives the same numbers.
    """
    nominal = spec.loop if spec.loop is not None else build_loop(
        spec.design, spec.params, plant_modes=spec.plant_modes, pzt=spec.pzt,
        sample_rate=spec.sample_rate)
    traj = QuinticTrajectory.from_degrees(0.0, spec.theta_f_deg, spec.t_f)
    loops, dists, ok, records = [], [], [], []
    drawn = []  # (position, plant parameters, slow law, values, seed) of the runs to build
    for index, values, seed in runs:
        rec = {"index": int(index), "parameters": {k: float(v) for k, v in values.items()},
               "seed": int(seed)}
        records.append(rec)
        try:
            with warnings.catch_warnings():  # the study checked its ends up front, once
                warnings.simplefilter("ignore", ParameterWarning)
                plant_params = apply_values(spec.params, values)
            slow = apply_law_values(nominal.slow_law, values)
        except ValueError as exc:
            rec["error"] = str(exc)
            continue
        drawn.append((len(records) - 1, plant_params, slow, values, seed))
    plants = _batch_plants([d[1] for d in drawn], spec.plant_modes)
    built = {}  # (plant parameters, slow law) -> the loop of the runs that have them
    for (pos, plant_params, slow, values, seed), plant in zip(drawn, plants, strict=True):
        rec = records[pos]
        try:
            key = _shared_key(plant_params, slow)
            loop = built.get(key) if key is not None else None
            if loop is None:
                if plant is None:
                    plant = FlexibleArm(plant_params, spec.plant_modes)
                loop = nominal.replace(plant=plant)
                if slow is not nominal.slow_law:
                    loop = loop.with_slow_law(slow)
                if key is not None:
                    built[key] = loop
            dist = run_disturbances(values, seed, spec.torque_start)
        except ValueError as exc:
            rec["error"] = str(exc)
            continue
        loops.append(loop)
        dists.append(dist)
        ok.append(pos)
    traces = None
    if spec.trace_decimate:
        traces = np.full((len(records), spec.trace_time().size), np.nan)
    if loops:
        res = simulate_batch(loops, traj, spec.t_end, dists,
                             traces=("tip",) if spec.trace_decimate else None,
                             decimate=spec.trace_decimate or 1)
        for j, pos in enumerate(ok):
            records[pos]["diverged"] = bool(res.diverged[j])
            records[pos]["diverged_at"] = float(res.diverged_at[j])
            records[pos]["metrics"] = {k: float(v) for k, v in res.run(j).items()}
            records[pos]["engine"] = res.engine
            if traces is not None:
                traces[pos] = res.traces["tip"][j]
    for rec in records:
        rec.setdefault("diverged", False)
        rec.setdefault("diverged_at", math.nan)
        rec.setdefault("metrics", dict.fromkeys(METRIC_NAMES, math.nan))
    return records, traces


def _run_batch(spec: StudySpec, runs, pieces):
    """Simulate one batch and return its records cut into ``pieces`` (lists of run
    indices: the chunks to write), as ``[(records, traces or None), ...]``.

    Top level, so that process pools can pickle it.
    """
    records, traces = _simulate_runs(spec, runs)
    where = {rec["index"]: j for j, rec in enumerate(records)}
    out = []
    for piece in pieces:
        rows = [where[i] for i in piece]
        out.append(([records[j] for j in rows], None if traces is None else traces[rows]))
    return out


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


def _batches(n_runs, done, chunk_size, batch):
    """The batches to simulate: ``[(members, pieces)]`` -- every run of each aligned batch
    that still has a run to do, and those runs cut into the chunks to write."""
    tasks = []
    for first in range(0, n_runs, batch):
        members = list(range(first, min(first + batch, n_runs)))
        todo = [i for i in members if i not in done]
        if todo:
            tasks.append((members, _chunks(todo, chunk_size)))
    return tasks


# ------------------------------------------------------------------- the folder
def _check_document(raw, path):
    """Check the format header of a study file, with a clear word for the previous release."""
    previous = isinstance(raw, dict) and (raw.get("format") == _PREVIOUS_FORMAT
                                          or ("format" not in raw and "index" in raw))
    if previous:
        raise FileFormatError(
            f"{path} was written by the previous smartbeam release (study format "
            f"{_PREVIOUS_FORMAT}, NaN written as null), which this release neither reads "
            f"nor resumes; start a new folder (out=...): the same call reproduces the same "
            f"runs")
    _json.check_format(raw, STUDY_FORMAT["name"], {STUDY_FORMAT["version"]}, source=str(path))


def _digest(text):
    return hashlib.sha256(text.encode() if isinstance(text, str) else text).hexdigest()


def _canonical(data):
    """The one canonical JSON text of a record that digests are taken of."""
    return json.dumps(data, sort_keys=True, allow_nan=False)


def settings_digest(info):
    """The digest of a study's settings: of ``study.json`` without ``n_runs`` (a study may
    be extended) and without its own ``digest``; every chunk records it.

    Examples
    --------
    >>> settings_digest({"seed": 1, "n_runs": 4}) == settings_digest({"seed": 1, "n_runs": 8})
    True
    >>> settings_digest({"seed": 1}) == settings_digest({"seed": 2})
    False
    """
    data = {k: v for k, v in _json.encode(info).items() if k not in ("n_runs", "digest")}
    return _digest(_canonical(data))[:32]


def _info_digest(raw):
    """The digest ``study.json`` carries of its own content (everything but the digest)."""
    data = {k: v for k, v in raw.items() if k != "digest"}
    return _digest(_canonical(data))[:32]


def _read_info(path):
    raw = _json.read(path)
    _check_document(raw, path)
    if raw.get("digest") != _info_digest(raw):
        raise FileFormatError(
            f"{path} was edited (or damaged) after the study wrote it: its digest does not "
            f"match its content, so the runs in this folder cannot be trusted to be of the "
            f"settings it states; restore it, or start a new folder (out=...)")
    return raw


def _write_info(path, info):
    raw = _json.encode({k: v for k, v in info.items() if k != "digest"})
    _json.write(path, {**raw, "digest": _info_digest(raw)})


class _CorruptChunk(FileFormatError):
    """A chunk file that is damaged (truncated, not JSON lines, runs missing): its runs
    can be recomputed, unlike a file of another format."""


_RERUN = "re-run the same study call into this folder to recompute its runs"


_CHUNK_NAME = "runs-{:07d}-{:07d}"


def _traces_digest(time, tip):
    time = np.ascontiguousarray(time, dtype=float)
    tip = np.ascontiguousarray(tip, dtype=float)
    return _digest(repr((time.shape, tip.shape)).encode() + time.tobytes()
                   + tip.tobytes())[:32]


def _foreign(path, why):
    return FileFormatError(
        f"{path} {why}; remove it (or move it away) to recompute its runs, or use a new "
        f"folder (out=...)")


def _read_chunk(path, study=None):
    """Records of one chunk file (decoded), after checking its header line.

    With ``study`` (the settings digest) the chunk must be of that study, carry the runs
    its name says and the content its digest says; a foreign, renamed (copied) or edited
    chunk raises FileFormatError naming it. Returns ``(records, header)``."""
    try:
        text = _files.read_text(path, what="chunk file")
    except (OSError, _files.FileKindError) as err:
        raise _CorruptChunk(f"cannot read {path}: {err}; {_RERUN}") from err
    lines = [line for line in text.splitlines() if line.strip()]
    docs = []
    for number, line in enumerate(lines, start=1):
        try:
            docs.append(json.loads(line))
        except json.JSONDecodeError as err:
            raise _CorruptChunk(f"{path} is not valid JSON lines (line {number}: "
                                f"{err.msg}); {_RERUN}") from err
    if not docs:
        raise _CorruptChunk(f"{path} is empty (no format header); {_RERUN}")
    _check_document(docs[0], path)
    records = [_json.decode(doc) for doc in docs[1:]]
    span = docs[0].get("runs")
    try:
        first, last = (int(x) for x in span)
        indices = [int(rec["index"]) for rec in records]
    except (TypeError, ValueError, KeyError) as err:
        raise _CorruptChunk(f"{path}: a run record or the header's 'runs' is malformed "
                            f"({type(err).__name__}: {err}); {_RERUN}") from None
    if indices != list(range(first, last + 1)):
        raise _CorruptChunk(f"{path} holds runs {indices[:3]}... but its header says "
                            f"{first}-{last} (truncated?); {_RERUN}")
    header = docs[0]
    if study is not None:
        if header.get("study") != study:
            raise _foreign(path, "belongs to another study (its settings digest differs from "
                                 "study.json's)")
        if path.name != _CHUNK_NAME.format(first, last) + ".jsonl":
            raise _foreign(path, f"holds runs {first}-{last} under another name (a copy?), "
                                 f"not {_CHUNK_NAME.format(first, last)}.jsonl")
        if header.get("content") != _digest("\n".join(lines[1:]))[:32]:
            raise _foreign(path, "was edited after the study wrote it (its runs do not match "
                                 "the digest in its header)")
    return records, header


def _read_traces(path, n_runs, digest=None):
    """``(time, tip)`` of a chunk's traces file, read without pickle; a damaged file, or
    one whose rows do not match the chunk's ``n_runs`` runs, raises
    :class:`~smartbeam.exceptions.FileFormatError` naming it."""
    _files.check_input(path, limit=_files.MAX_TRACE_BYTES, what="traces file")
    try:
        with np.load(path, allow_pickle=False) as data:
            time, tip = np.asarray(data["time"], dtype=float), np.asarray(data["tip"],
                                                                          dtype=float)
    except Exception as err:  # zip, npy header, missing key, object arrays
        raise FileFormatError(
            f"{path} is not a readable traces file (a numpy .npz of float arrays 'time' "
            f"and 'tip'; {type(err).__name__}: {err}); {_RERUN}") from None
    if time.ndim != 1 or tip.ndim != 2 or tip.shape != (n_runs, time.size):
        raise FileFormatError(
            f"{path} holds traces of shape {tip.shape} on {time.size} samples, but its chunk "
            f"has {n_runs} runs (an edited or swapped file?); {_RERUN}")
    if digest is not None and _traces_digest(time, tip) != digest:
        raise _foreign(path, "does not hold the traces its chunk file recorded (swapped or "
                             "edited)")
    return time, tip


def _write_chunk(out, records, traces, trace_time, study):
    first, last = records[0]["index"], records[-1]["index"]
    stem = out / _CHUNK_NAME.format(first, last)
    if traces is not None:
        _files.save_npz(stem.with_suffix(".npz"), time=trace_time, tip=traces)
    lines = [json.dumps(_json.encode(doc), allow_nan=False) for doc in records]
    header = {"format": STUDY_FORMAT, "runs": [first, last], "study": study,
              "content": _digest("\n".join(lines))[:32],
              "traces": None if traces is None else _traces_digest(trace_time, traces)}
    lines.insert(0, json.dumps(_json.encode(header), allow_nan=False))
    # the .jsonl, written last, marks the chunk as done
    _files.write_text(stem.with_suffix(".jsonl"), "".join(line + "\n" for line in lines))


def _set_aside(path, reason):
    """Rename a damaged chunk file (and its traces) to ``*.damaged`` and warn: its runs
    are recomputed (nothing is deleted)."""
    moved = []
    for part in (path, path.with_suffix(".npz")):
        if part.exists():
            target = part.with_name(part.name + ".damaged")
            n = 1
            while target.exists():
                target = part.with_name(f"{part.name}.damaged{n}")
                n += 1
            os.replace(part, target)
            moved.append(target.name)
    warnings.warn(f"{reason}; its runs are recomputed (the file is kept as "
                  f"{', '.join(moved)})", UserWarning, stacklevel=4)


def _done_indices(out, study, traces=False):
    """Runs already on disk; a damaged chunk (or one missing its traces) is set aside and
    its runs recomputed; a foreign, copied or edited chunk is refused (naming it)."""
    done, owner = set(), {}
    for path in sorted(out.glob("runs-*.jsonl")):
        try:
            records, header = _read_chunk(path, study)
        except _CorruptChunk as err:
            _set_aside(path, str(err).split("; " + _RERUN)[0])
            continue
        npz = path.with_suffix(".npz")
        if traces and not npz.exists():
            _set_aside(path, f"{path} has no traces file {npz.name}")
            continue
        if traces:
            _read_traces(npz, len(records), header.get("traces"))
        indices = {int(rec["index"]) for rec in records}
        twice = sorted(indices & done)
        if twice:
            raise _foreign(path, f"holds runs {twice[0]}-{twice[-1]}, which "
                                 f"{owner[twice[0]]} holds too (a duplicated chunk)")
        owner.update(dict.fromkeys(indices, path.name))
        done |= indices
    return done


def _prepare_out(out, info):
    out = check_out_folder(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.json"
    if not path.exists() and any(out.glob("runs-*.jsonl")):
        raise ValueError(
            f"out={str(out)!r} holds run files but no study.json, so they cannot be checked "
            "against this study's settings; use a new folder or remove the run files")
    new = _json.encode(info)
    if path.exists():
        old = _read_info(path)
        keys = [k for k in new if k != "n_runs"]
        diff = [k for k in keys if old.get(k) != new[k]]
        if diff:
            raise ValueError(
                f"out={str(out)!r} holds a different study (differs in {diff}); use a new "
                "folder or the same settings to resume")
        held, asked = old.get("n_runs"), new.get("n_runs")
        if isinstance(held, int) and isinstance(asked, int) and asked < held:
            raise ValueError(
                f"out={str(out)!r} holds a study of {held} runs and this call asks for "
                f"{asked}: its outputs (study.json, summary.json, figures) would describe "
                f"fewer runs than the folder holds; ask for n_runs >= {held} (the same seed "
                "resumes or extends it), read it with read_study, or use a new folder")
    _write_info(path, info)
    return out


def check_out_folder(out, what="out"):
    """Refuse an output folder that cannot be one, before any computation: a path that is
    a file, or under a file, or in a folder that cannot be written.

    Returns the path (``None`` passes: no folder).

    Raises
    ------
    ValueError
        Naming ``what`` and the path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     afile = pathlib.Path(tmp) / "afile.txt"
    ...     _ = afile.write_text("x")
    ...     try:
    ...         check_out_folder(afile)
    ...     except ValueError as err:
    ...         print(str(err).endswith("is a file, not a folder"))
    True
    """
    if out is None:
        return None
    _validate.instance(what, out, (str, os.PathLike), "a folder path (str or Path)")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what}={str(path)!r} is a file, not a folder")
    parent = path
    while not parent.exists():  # the nearest existing ancestor will hold the new folders
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{what}={str(path)!r} is under {str(parent)!r}, which is a file, "
                         "not a folder")
    probe_writable(parent, f"{what}={str(path)!r}")
    return path


def probe_writable(folder, what):
    """Raise ValueError naming ``what`` unless a file can be created in ``folder`` (an
    existing folder): a temporary file is created and removed, which also catches
    read-only file systems and the folders that even root cannot write."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise ValueError(f"{what}: cannot write into {str(folder)!r} "
                         f"({err.strerror or err})") from None


def read_study_fields(out):
    """The fields of the study in a folder written with ``out=`` (complete or not):
    what :func:`smartbeam.studies.read_study` builds its result from.

    Parameters
    ----------
    out : str or os.PathLike
        The study folder.

    Returns
    -------
    dict
        ``records`` (decoded, sorted by index), ``info`` (``study.json``),
        ``trace_time`` and ``tip_traces`` (None unless every run has a trace): the
        fields of :class:`~smartbeam.studies.StudyResult`.

    Raises
    ------
    ValueError
        If ``out`` holds no ``study.json``.
    smartbeam.exceptions.FileFormatError
        For a file of another format or version (naming the file), e.g. a folder of
        the previous release.

    Examples
    --------
    >>> import tempfile
    >>> from smartbeam.studies import sweep
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     res = sweep({"tip_mass": [0.0, 0.05]}, out=tmp, plant_modes=4,
    ...                 sample_rate=2000.0, t_end=2.6)
    ...     back = read_study_fields(tmp)
    >>> [r["parameters"] for r in back["records"]] == [r["parameters"] for r in res.records]
    True
    """
    out = Path(out)
    info_path = out / "study.json"
    if not info_path.exists():
        raise ValueError(f"out={str(out)!r} holds no study (no study.json)")
    raw = _read_info(info_path)
    info = _json.decode(raw)
    study = settings_digest(raw)
    records, traces, t_tr, owner = [], {}, None, {}
    want_traces = bool((info.get("settings") or {}).get("trace_decimate"))
    for path in sorted(out.glob("runs-*.jsonl")):
        chunk, header = _read_chunk(path, study)
        for rec in chunk:
            if rec["index"] in owner:
                raise _foreign(path, f"holds run {rec['index']}, which {owner[rec['index']]} "
                                     "holds too (a duplicated chunk)")
            owner[rec["index"]] = path.name
        records.extend(chunk)
        npz = path.with_suffix(".npz")
        if want_traces and not npz.exists():
            raise FileFormatError(
                f"{npz} is missing: the study keeps traces and the runs of {path.name} have "
                f"none; {_RERUN}")
        if npz.exists():
            t_tr, tip = _read_traces(npz, len(chunk), header.get("traces"))
            for rec, row in zip(chunk, tip, strict=True):
                traces[rec["index"]] = row
    records.sort(key=lambda r: r["index"])
    tip = None
    if traces and len(traces) == len(records):
        tip = np.array([traces[r["index"]] for r in records])
    return {"records": records, "info": info, "trace_time": t_tr, "tip_traces": tip}


def write_summary(out, summary):
    """Write ``summary`` (see :func:`~smartbeam.studies.summarize`) as ``out/summary.json``
    with the :data:`STUDY_FORMAT` header; returns the path.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     _json.read(write_summary(tmp, {"n_runs": 0}))["format"] == STUDY_FORMAT
    True
    """
    path = Path(out) / "summary.json"
    _json.write(path, {"format": STUDY_FORMAT, **summary})
    return path


# ---------------------------------------------------------------------- the runner
def run_study(spec, info, run_list, *, executor=None, jobs=None, chunk_size=100,
              batch_size=None, out=None, progress=None, scheduler=None):
    """Simulate the runs of a study, batch by batch, on an executor (see the module notes).

    Parameters
    ----------
    spec : StudySpec
    info : dict
        The study's settings, written to ``out/study.json``; a folder holding a study
        whose settings differ (except in ``n_runs``) is refused.
    run_list : list of (int, dict, int)
        ``(index, values, noise_seed)`` of every run, indices ``0 .. n - 1`` in order.
    executor, jobs, chunk_size, batch_size, out, progress, scheduler : optional
        As in :func:`~smartbeam.studies.monte_carlo`.

    Returns
    -------
    dict
        ``records``, ``info``, ``trace_time``, ``tip_traces`` of the first
        ``len(run_list)`` runs: the fields of :class:`~smartbeam.studies.StudyResult`.

    Examples
    --------
    >>> spec = make_spec(None, None, plant_modes=4, sample_rate=2000.0, t_end=2.6)
    >>> runs = [(0, {"tip_mass": 0.0}, 1), (1, {"tip_mass": -1.0}, 2)]
    >>> res = run_study(spec, {"kind": "example"}, runs)
    >>> [("error" in r, r["diverged"]) for r in res["records"]]
    [(False, False), (True, False)]
    """
    check_executor(executor, jobs, scheduler)
    n_runs = len(run_list)
    check_chunking(max(n_runs, 1), chunk_size, batch_size)
    done = set()
    study = settings_digest(info)
    lock = None
    if out is not None:
        out = check_out_folder(out)
        out.mkdir(parents=True, exist_ok=True)
        lock = FolderLock(out)  # before study.json is checked and written
    try:
        if out is not None:
            out = _prepare_out(out, info)
            done = _done_indices(out, study, traces=bool(spec.trace_decimate)) \
                & set(range(n_runs))
        return _run_locked(spec, info, run_list, executor, jobs, chunk_size, batch_size, out,
                           progress, scheduler, done, study)
    finally:
        if lock is not None:
            lock.release()


def _run_locked(spec, info, run_list, executor, jobs, chunk_size, batch_size, out, progress,
                scheduler, done, study):
    n_runs = len(run_list)
    trace_time = spec.trace_time()
    tasks = _batches(n_runs, done, chunk_size, batch_runs(n_runs, chunk_size, batch_size))
    collected = {}  # in memory when out is None
    finished = len(done)
    if progress is not None:
        progress(finished, n_runs)

    def handle(pieces):
        nonlocal finished
        for records, traces in pieces:
            if out is not None:
                _write_chunk(out, records, traces, trace_time, study)
            else:
                for j, rec in enumerate(records):
                    collected[rec["index"]] = (rec, None if traces is None else traces[j])
            finished += len(records)
            if progress is not None:
                progress(finished, n_runs)

    with open_executor(executor, jobs, scheduler, n_tasks=len(tasks)) as pool:
        if pool is None:
            for members, pieces in tasks:
                handle(_run_batch(spec, [run_list[i] for i in members], pieces))
        else:
            futures = [pool.submit(_run_batch, spec, [run_list[i] for i in members], pieces)
                       for members, pieces in tasks]
            for fut in futures:
                if not isinstance(fut, concurrent.futures.Future):
                    raise InputTypeError(
                        f"executor.submit must return a concurrent.futures.Future, got "
                        f"{type(fut).__name__}: give a concurrent.futures.Executor, a "
                        f"dask.distributed.Client, 'process', 'dask' or None")
            try:
                for fut in concurrent.futures.as_completed(futures):
                    handle(fut.result())
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise

    if out is not None:
        result = read_study_fields(out)
        result["records"] = [r for r in result["records"] if r["index"] < n_runs]
        if result["tip_traces"] is not None:
            result["tip_traces"] = result["tip_traces"][:n_runs]
        return result
    records = [collected[i][0] for i in range(n_runs)]
    tip = None
    if spec.trace_decimate:
        tip = np.array([collected[i][1] for i in range(n_runs)])
    return {"records": records, "info": info, "trace_time": trace_time, "tip_traces": tip}
