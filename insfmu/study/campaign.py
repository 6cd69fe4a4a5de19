"""Monte Carlo campaigns on the batch engine: one row of figures per run, percentile
envelopes over time, memory bounded.

:func:`run_campaign` splits the runs into contiguous groups of lanes, one process per
group (``workers``, default the two cores), each stepping its lanes with
:func:`insfmu.cosim.batch.run_lanes`. At every recorded tick a :class:`FigureReducer` turns
the truth and navigation outputs of all lanes into the errors of
:func:`insfmu.study.analysis.navigation_errors` and

* folds them into each run's figures on the fly — the maxima per mission segment and the
  requirement table of DESIGN §7, as :func:`insfmu.study.report.build` computes them from a
  run's time series (``segments``, ``requirements``, ``final``; checked against it for a
  run through the FMUs in ``tests/test_batch.py``);
* writes the envelope quantities (:data:`ENVELOPE`) of every lane for that tick to a
  float32 file on disk; when the workers are done, the percentiles over all runs are taken
  tick block by tick block.

So what stays in memory is the state of the lanes and a few numbers per run; the disk
holds rows × runs × 14 float32 (the full mission at 1000 runs: 0.4 GB; in the output
folder's ``parts/``, else a temporary folder) until the envelopes are written, then it is
deleted.

Given an output folder, the campaign claims it (:mod:`insfmu.cosim.outfolder`) and keeps each
finished group's part in ``parts/`` until the end: a worker that dies is reported with the
runs it lost (:class:`LostRuns`), the folder marked failed, and the same command again
runs only those runs.

Public: :func:`run_campaign`, :func:`lane_groups`, :class:`Campaign`, :class:`FigureReducer`, :class:`LostRuns`,
:data:`ENVELOPE`, :data:`PERCENTILES`.
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import pickle
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time as wallclock
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from insfmu.cosim import scratch as process_scratch
from insfmu.cosim.atomic import atomic_write
from insfmu.cosim.batch import BatchError, BatchFailure, Lanes, run_lanes, run_seeds
from insfmu.cosim.interrupts import StopRequest
from insfmu.cosim.outfolder import OutputFolder
from insfmu.cosim.scenario import Scenario
from insfmu.cosim.schedule import make_schedule
from insfmu.study import analysis

#: quantities whose distribution over the runs is kept at every recorded tick
ENVELOPE = ("position", "velocity", "velocity_increment", "attitude", "rate",
            "position_R", "position_S", "position_W", "velocity_R", "velocity_S", "velocity_W",
            "roll", "pitch", "yaw")
#: percentiles of the envelopes
PERCENTILES = (0.0, 5.0, 50.0, 95.0, 100.0)
SEGMENT_QUANTITIES = ("position", "velocity", "velocity_increment", "roll", "pitch", "yaw")
#: the errors at the end of the run: ‖δr‖, ‖δv‖, ‖δθ‖, then δr and δv in the truth's RSW frame, signed
#: (R radial: the altitude error; S along track in the orbit plane; W normal to it)
FINAL_QUANTITIES = ("position", "velocity", "attitude", "position_R", "position_S", "position_W",
                    "velocity_R", "velocity_S", "velocity_W")
#: the segments of :func:`insfmu.study.analysis.segments`: fixed windows and event-ended ones
EVENT_SEGMENTS = {"release to first fix": "fixes_used", "release to first velocity update": "velocity_updates"}
WINDOW = ("390–3345 s", 390.0, 3345.0)


class FigureReducer:
    """The figures of every lane, folded from its recorded rows; envelope rows to ``envelope``
    (an array (rows, lanes, len(ENVELOPE)), e.g. a memmap), if given.

    :meth:`record` keeps a row's truth and navigation outputs (and checks them); the rows
    are folded :data:`ROWS_FOLDED_AT_ONCE` lanes·rows at a time (:meth:`fold`, also called by
    :meth:`figures`), so that one run pays numpy's cost per call once per block of rows,
    not per row. Folding a block gives the figures that folding its rows one by one would:
    the errors are computed element by element, and the figures are maxima and the last row.
    """

    #: lanes × rows kept before they are folded (at most 64 rows: at one run 32 s of the mission)
    ROWS_FOLDED_AT_ONCE = 32768

    def __init__(self, n_lanes: int, t_start: float, t_end: float, truth: str = "Trajectory",
                 nav: str = "Strapdown", envelope: np.ndarray | None = None, seeds: Sequence[int] | None = None):
        self.truth, self.nav, self.envelope = truth, nav, envelope
        self.seeds = list(seeds) if seeds is not None else list(range(n_lanes))   # for messages
        self.t_start, self.t_end = t_start, t_end
        self.spans = {"whole run": (t_start, t_end)}
        if t_end > WINDOW[1]:
            self.spans[WINDOW[0]] = (WINDOW[1], min(WINDOW[2], t_end))
        empty = np.full((n_lanes, len(SEGMENT_QUANTITIES)), -np.inf)
        self.maxima = {name: empty.copy() for name in [*self.spans, *EVENT_SEGMENTS]}
        self.open = {name: np.ones(n_lanes, bool) for name in EVENT_SEGMENTS}
        self.ends = {name: np.full(n_lanes, np.nan) for name in EVENT_SEGMENTS}
        self.rate = np.full((n_lanes, 3), -np.inf)
        self.speed_increment = np.full(n_lanes, -np.inf)
        self.attitude_increment = np.full(n_lanes, -np.inf)
        self.final = None
        self.n_lanes = n_lanes
        self._capacity = max(1, min(64, self.ROWS_FOLDED_AT_ONCE // n_lanes))
        self._rows, self._times = np.zeros(self._capacity, np.int64), np.zeros(self._capacity)
        self._kept = 0
        self._outputs = None   # role → name → (rows, lanes, size): the rows kept (:meth:`_buffers`)
        self._kept_rows = None

    def record(self, row: int, time: float, lanes: Lanes) -> None:
        if self._outputs is None:
            self._buffers(lanes)
        k = self._kept
        for component, role in ((self.truth, "truth"), (self.nav, "nav")):
            out = lanes.blocks[component].out
            for name, kept in self._outputs[role].items():
                kept[k] = out[name]
        if not (np.isfinite(self._kept_rows["truth"][k]).all() and np.isfinite(self._kept_rows["nav"][k]).all()):
            self._refuse_non_finite(time, lanes)
        self._rows[k], self._times[k] = row, time
        self._kept = k + 1
        if self._kept == self._capacity:
            self.fold()

    def _buffers(self, lanes: Lanes) -> None:
        """The arrays that keep the rows: per role, one float array (rows, lanes, outputs' columns)
        that :data:`insfmu.study.analysis.OUTPUTS` name by views (the truth at its own lanes:
        1 for a block stepped once), and the navigation's event counters (rows, lanes)."""
        for component in (self.truth, self.nav):
            if component not in lanes.blocks:
                raise BatchError(f"the campaign figures need the components {self.truth!r} (truth) and "
                                 f"{self.nav!r} (navigation); the scenario has {', '.join(lanes.blocks)}")
        columns = np.cumsum([0, *analysis.OUTPUTS.values()])
        self._kept_rows, self._outputs = {}, {}
        for component, role in ((self.truth, "truth"), (self.nav, "nav")):
            lanes_kept = len(lanes.blocks[component].out["r_i"]) if role == "truth" else self.n_lanes
            rows = np.empty((self._capacity, lanes_kept, columns[-1]))
            self._kept_rows[role] = rows
            self._outputs[role] = {name: rows[..., columns[j]:columns[j + 1]] for j, name in enumerate(analysis.OUTPUTS)}
        for counter in EVENT_SEGMENTS.values():
            self._outputs["nav"][counter] = np.empty((self._capacity, self.n_lanes))

    def _refuse_non_finite(self, time: float, lanes: Lanes) -> None:
        for component in (self.truth, self.nav):
            for name in analysis.OUTPUTS:
                values = lanes.output(component, name)
                lane = analysis.first_non_finite(values)
                if lane is not None:
                    shared = len(values) > 1 and values.strides[0] == 0   # a block stepped once for all
                    run = "every run" if shared else f"the run of seed {self.seeds[lane]}"
                    raise BatchFailure(f"{run}: {component}.{name} is not finite at t = {time:.9g} s (the first "
                                       f"value that is not; no figure or pass_fraction is computed from it)")

    def fold(self) -> None:
        """Fold the rows kept since the last fold into the figures and the envelope."""
        m = self._kept
        if m == 0:
            return
        self._kept = 0
        rows, times = self._rows[:m], self._times[:m]
        truth = {name: kept[:m] for name, kept in self._outputs["truth"].items()}
        nav = {name: kept[:m] for name, kept in self._outputs["nav"].items()}
        e = analysis.navigation_errors(truth, nav)                    # (m, lanes, …)
        position = np.linalg.norm(e.position_i, axis=-1)
        velocity = np.linalg.norm(e.velocity_i, axis=-1)
        increment = np.linalg.norm(e.velocity_increment_i, axis=-1)
        q = np.concatenate([position[..., None], velocity[..., None], increment[..., None], np.abs(e.attitude_b)],
                           axis=-1)
        for name, (start, end) in self.spans.items():
            inside = (start <= times) & (times <= end)
            if inside.any():
                np.maximum(self.maxima[name], q[inside].max(axis=0), out=self.maxima[name])
        for name, counter in EVENT_SEGMENTS.items():
            counted = nav[counter].reshape(m, -1) > 0
            before = np.zeros_like(counted)
            before[1:] = np.logical_or.accumulate(counted, axis=0)[:-1]
            inside = self.open[name] & ~before   # a segment takes the rows up to its event's, that one too
            if inside.any():
                np.maximum(self.maxima[name], np.where(inside[..., None], q, -np.inf).max(axis=0),
                           out=self.maxima[name])
            reached = inside & counted
            ended = reached.any(axis=0)
            self.ends[name][ended] = times[reached.argmax(axis=0)][ended]
            self.open[name] &= ~ended
        after_start = rows > 0
        if after_start.any():
            np.maximum(self.rate, np.abs(e.rate_b[after_start]).max(axis=0), out=self.rate)
            np.maximum(self.speed_increment, np.abs(e.velocity_increment_b[after_start]).max(axis=(0, -1)),
                       out=self.speed_increment)
            np.maximum(self.attitude_increment, np.abs(e.attitude_increment_b[after_start]).max(axis=(0, -1)),
                       out=self.attitude_increment)
        attitude_norm = np.linalg.norm(e.attitude_b, axis=-1)
        self.final = np.column_stack([position[-1], velocity[-1], attitude_norm[-1], e.position_rsw[-1],
                                      e.velocity_rsw[-1]])
        if self.envelope is not None:
            self.envelope[rows] = np.concatenate([
                position[..., None], velocity[..., None], increment[..., None], attitude_norm[..., None],
                np.linalg.norm(e.rate_b, axis=-1)[..., None], e.position_rsw, e.velocity_rsw, e.attitude_b], axis=-1)

    def figures(self, lane: int, isa: dict | None) -> dict:
        """Lane ``lane``'s figures, in the layout of ``report.json`` (segments, requirements, final)."""
        self.fold()
        segments = {}
        for name in self.maxima:
            if name in EVENT_SEGMENTS:
                if self.open[name][lane]:
                    continue  # the run never reached the event: no such segment
                start, end = self.t_start, float(self.ends[name][lane])
            else:
                start, end = self.spans[name]
            segments[name] = {"start": float(start), "end": float(end),
                              **{q: float(v) for q, v in zip(SEGMENT_QUANTITIES, self.maxima[name][lane])}}
        whole = self.maxima["whole run"][lane]
        speed, turn = (float(x[lane]) if np.isfinite(x[lane]) else None
                       for x in (self.speed_increment, self.attitude_increment))
        rows = analysis.requirements_of_maxima(whole[3:6], self.rate[lane], isa, speed, turn)
        return {"segments": dict(sorted(segments.items(), key=lambda s: _SEGMENT_ORDER.index(s[0]))),
                "requirements": [{"name": r.name, "limit": r.limit, "unit": r.unit, "value": r.value,
                                  "margin": r.margin, "passed": r.passed} for r in rows],
                "final": dict(zip(FINAL_QUANTITIES, map(float, self.final[lane])))}


_SEGMENT_ORDER = ["whole run", *EVENT_SEGMENTS, WINDOW[0]]


def _isa(scenario: Scenario, component: str = "ImuSensor") -> dict | None:
    """The effective ISA parameters of ``component`` (as :func:`insfmu.study.report` reads them)."""
    from insfmu.study.report import isa_parameters
    return isa_parameters(next((c.parameters for c in scenario.components if c.name == component), None))


def _run_group(scenario: Scenario, seeds: Sequence[int], envelope_path: str, show_progress: bool,
               stop: StopRequest | None = None) -> dict:
    """One group of lanes: its figures, envelope rows written to ``envelope_path``; with
    ``stop``, :class:`LostRuns` at the first recorded tick after its signal."""
    schedule = make_schedule(scenario)
    envelope = np.lib.format.open_memmap(envelope_path, mode="w+", dtype=np.float32,
                                         shape=(len(schedule.record_ticks()), len(seeds), len(ENVELOPE)))
    reducer = FigureReducer(len(seeds), float(scenario.start_time), float(scenario.stop_time), envelope=envelope,
                            seeds=seeds)
    progress = None
    if show_progress:
        from insfmu.cosim.progress import Progress
        progress = Progress()
    observers = [reducer] if stop is None else [reducer, _Stopper(stop)]
    timings = run_lanes(scenario, seeds, observers, progress=progress)
    reducer.fold()
    envelope.flush()
    isa = _isa(scenario)
    timings["peak_memory_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"figures": [reducer.figures(k, isa) for k in range(len(seeds))], "timings": timings}


class LostRuns(BatchError):
    """Runs of a campaign that did not finish (a worker died, or a signal stopped them);
    ``signal`` is the signal's number if one did, else 0. The message says which runs."""

    def __init__(self, message: str, signal: int = 0):
        super().__init__(message)
        self.signal = signal


class _Stopper:
    """An observer of :func:`insfmu.cosim.batch.run_lanes` that stops the lanes at the first
    recorded tick after ``stop``'s signal."""

    def __init__(self, stop: StopRequest):
        self.stop = stop

    def record(self, row: int, time: float, lanes) -> None:
        if self.stop.signal:
            raise LostRuns(f"interrupted at t = {time:g} s by {self.stop.name}", self.stop.signal)


@dataclass
class Campaign:
    """What :func:`run_campaign` returns (and writes to its ``out`` folder)."""

    seeds: list[int]
    figures: list[dict]                  #: per run, the layout of report.json
    envelope_time: np.ndarray            #: (rows,)
    envelopes: np.ndarray                #: (rows, len(ENVELOPE), len(PERCENTILES))
    wall_time: float
    worker_timings: list[dict]           #: per worker: wall_time, startup_time, peak_memory_mib, ...
    imu_samples: int                     #: IMU samples stepped over all runs

    def summary(self) -> dict:
        """Distributions over the runs of the figures (max, 95th percentile, median) and
        the fraction of runs passing each requirement."""
        out = {}
        for name in self.figures[0]["segments"]:
            values = {q: [f["segments"][name][q] for f in self.figures if name in f["segments"]]
                      for q in SEGMENT_QUANTITIES}
            out[name] = {q: _spread(v) for q, v in values.items() if v}
        passed = {}
        for k, requirement in enumerate(self.figures[0]["requirements"]):
            verdicts = [f["requirements"][k]["passed"] for f in self.figures]
            values = [f["requirements"][k]["value"] for f in self.figures]
            passed[requirement["name"]] = {
                "limit": requirement["limit"], "unit": requirement["unit"],
                "value": None if values[0] is None else _spread(values),
                "pass_fraction": None if verdicts[0] is None else float(np.mean(verdicts))}
        return {"segments": out, "requirements": passed}


def _spread(values) -> dict:
    v = np.asarray(values, float)
    return {"max": float(v.max()), "p95": float(np.percentile(v, 95)), "median": float(np.median(v))}


def run_campaign(scenario: Scenario, runs: int, seed: int | None = None, workers: int | None = None,
                 out: Path | None = None, progress: bool = False,
                 scratch: Path | None = None, stop: StopRequest | None = None) -> Campaign:
    """Run ``runs`` lanes of ``scenario`` (run seeds ``seed``, ``seed`` + 1, …; default the
    scenario's seed) on ``workers`` processes; write the results to ``out`` if given.

    With ``out``, the folder is claimed first (:class:`insfmu.cosim.outfolder.OutputFolder`), and
    each group of lanes keeps its part (figures and envelope rows) in ``out/parts`` once it
    is done: if a worker dies or ``stop``'s signal comes, the folder is marked failed with
    the runs lost (:class:`LostRuns`), and the same campaign again runs only those. Without
    ``out`` the parts go to a temporary folder (in ``scratch``)."""
    seeds = run_seeds(scenario.seed if seed is None else seed, runs)
    workers = min(runs, workers or os.cpu_count() or 1)
    if workers < 1:
        raise BatchError(f"workers={workers}: give at least one")
    stop = stop or StopRequest()
    if out is None:
        folder = Path(tempfile.mkdtemp(prefix="campaign_", dir=scratch or process_scratch.root()))
        try:
            return _campaign(scenario, seeds, workers, folder, progress, stop)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    out = Path(out)
    needs = (_estimated_bytes(scenario, len(seeds)), "the batch (its envelope parts and files)")
    with OutputFolder(out, f"insfmu batch {scenario.name}", needs=needs) as claimed:
        try:
            campaign = _campaign(scenario, seeds, workers, out / PARTS, progress, stop)
        except LostRuns as error:
            claimed.failed(str(error))
            raise
        write_campaign(out, scenario, campaign)
        shutil.rmtree(out / PARTS)
        claimed.done()
    return campaign


def _estimated_bytes(scenario: Scenario, runs: int) -> int:
    """An upper bound of what a campaign writes: the envelope parts (float32 per recorded
    row, run and quantity) and envelopes.csv (25 bytes per value)."""
    rows = len(make_schedule(scenario).record_ticks())
    return rows * runs * len(ENVELOPE) * 4 + rows * (1 + len(ENVELOPE) * len(PERCENTILES)) * 25


#: the subfolder of a campaign's output folder that holds its finished groups' parts
PARTS = "parts"
#: a worker's exit codes: a scenario the batch engine refuses (BatchError), a run that
#: failed (BatchFailure)
BAD_INPUT, FAILED = 2, 3


def lane_groups(seeds: list[int], workers: int) -> list[list[int]]:
    """``seeds`` in ``workers`` contiguous groups of sizes differing by one at most, a
    worker's lanes each."""
    return [[int(s) for s in g] for g in np.array_split(np.array(seeds), workers)]


def _campaign(scenario: Scenario, seeds: list[int], workers: int, parts: Path, progress: bool,
              stop: StopRequest) -> Campaign:
    """The campaign of ``seeds`` in ``workers`` groups, each group's part in ``parts``
    (a part already there from an earlier run of the same campaign is taken as it is)."""
    started = wallclock.perf_counter()
    schedule = make_schedule(scenario)
    groups = lane_groups(seeds, workers)
    keys = [_group_key(scenario, group) for group in groups]
    parts.mkdir(parents=True, exist_ok=True)
    for stale in (p for p in parts.iterdir() if p.stem not in keys):
        stale.unlink()
    todo = [k for k, key in enumerate(keys) if not (parts / f"{key}.result").is_file()]
    kept = [s for k, group in enumerate(groups) if k not in todo for s in group]
    if kept:
        print(f"{_runs_text(kept, seeds)} kept from an earlier run of this batch ({parts}); running the others",
              file=sys.stderr)
    if workers == 1 and todo:
        key = keys[0]
        try:
            part = _run_group(scenario, groups[0], str(parts / f"{key}.npy"), progress, stop)
        except LostRuns as error:
            raise LostRuns(f"{error}: {_runs_text(groups[0], seeds)} lost; the same command again runs them",
                           error.signal) from None
        atomic_write(parts / f"{key}.result", lambda s: pickle.dump(part, s), binary=True)
    elif todo:
        _in_processes(scenario, [groups[k] for k in todo], [keys[k] for k in todo], parts, seeds, progress, stop)
    results = [pickle.loads((parts / f"{key}.result").read_bytes()) for key in keys]
    envelopes = _percentiles([np.load(parts / f"{key}.npy", mmap_mode="r") for key in keys])
    return Campaign(seeds, [f for part in results for f in part["figures"]],
                    schedule.times()[schedule.record_ticks()],
                    envelopes, wallclock.perf_counter() - started,
                    [part["timings"] for part in results],
                    len(seeds) * schedule.step_count(_imu_component(scenario, schedule)))


def _group_key(scenario: Scenario, seeds: list[int]) -> str:
    """What a group's part depends on: the scenario, its seeds and the block code."""
    text = f"{scenario!r}|{seeds}|{_code_digest()}"
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """SHA-256 of the code the batch engine runs (the insfmu package and the FMU families)."""
    from insfmu.fmi.build import FAMILIES, ROOT
    digest = hashlib.sha256()
    for package in ("insfmu", *FAMILIES):
        for path in sorted((ROOT / package).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts:
                digest.update(path.relative_to(ROOT).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def _runs_text(group: list[int], seeds: list[int]) -> str:
    """``runs 2–3 (seeds 44–45)``: a group's run indices and seeds."""
    first, last = group[0] - seeds[0], group[-1] - seeds[0]
    runs = f"run {first}" if first == last else f"runs {first}–{last}"
    return f"{runs} (seed{'s' if first != last else ''} {group[0]}{'' if first == last else f'–{group[-1]}'})"


def _in_processes(scenario: Scenario, groups, keys, parts: Path, seeds: list[int], progress: bool,
                  stop: StopRequest) -> None:
    """Each group of lanes in its own ``python -m insfmu.study.campaign`` process (a fresh
    interpreter: no re-import of the caller's main module, as multiprocessing's spawn
    needs, and no copy of a parent that may hold FMUs, as fork would make), its part
    written to ``parts``; all are waited for, so that every group that can finish does.
    :class:`LostRuns` names the groups that did not, and why."""
    jobs = []
    for k, (group, key) in enumerate(zip(groups, keys)):
        spec = parts / f"{key}.pickle"
        spec.write_bytes(pickle.dumps((scenario, group, str(parts / f"{key}.npy"), progress and k == 0)))
        with open(parts / f"{key}.log", "wb") as log:
            jobs.append((group, key, subprocess.Popen([sys.executable, "-m", "insfmu.study.campaign", str(spec)],
                                                      stderr=None if progress and k == 0 else log)))
    while any(job.poll() is None for _, _, job in jobs):
        if stop.signal:
            for _, _, job in jobs:
                job.terminate()
        wallclock.sleep(0.1)
    refused = [_tail(parts / f"{key}.log") for _, key, job in jobs if job.returncode == BAD_INPUT]
    if refused:  # the same for every group: the scenario cannot be batched
        raise BatchError(refused[0])
    failed = [_tail(parts / f"{key}.log") for _, key, job in jobs if job.returncode == FAILED]
    if failed:
        raise BatchFailure(failed[0])
    lost = [f"{_runs_text(group, seeds)}: {_ended(job.returncode, parts / f'{key}.log')}"
            for group, key, job in jobs if not (parts / f"{key}.result").is_file()]
    if lost:
        done = sum(1 for _, key, _ in jobs if (parts / f"{key}.result").is_file())
        cause = f"interrupted by {stop.name}; " if stop.signal else ""
        raise LostRuns(f"{cause}{len(lost)} of {len(jobs)} campaign workers did not finish, their runs are lost: "
                       + "; ".join(lost) + f". The finished groups ({done}) are kept in {parts}: the same command "
                       "again runs only the lost runs", stop.signal)


def _ended(code: int, log: Path) -> str:
    """How a worker ended: its exit code or signal, and the last lines it wrote."""
    how = f"killed by {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
    tail = _tail(log)
    return f"the worker ended ({how})" + (f": {tail}" if tail else "")


def _tail(log: Path) -> str:
    """The last lines a worker wrote to standard error, joined by `` | ``."""
    return " | ".join(log.read_text(errors="replace").strip().splitlines()[-3:]) if log.is_file() else ""


def _worker(spec: Path) -> None:
    """The body of a worker process: the lanes of ``spec``, the result beside it (written
    atomically: its presence means the group is done)."""
    scenario, seeds, path, progress = pickle.loads(spec.read_bytes())
    try:
        result = _run_group(scenario, seeds, path, progress)
    except BatchError as error:
        sys.stderr.write(f"{error}\n")
        sys.stderr.flush()
        os._exit(FAILED if isinstance(error, BatchFailure) else BAD_INPUT)
    atomic_write(spec.with_suffix(".result"), lambda s: pickle.dump(result, s), binary=True)


def _imu_component(scenario: Scenario, schedule) -> str:
    """The component whose steps count as IMU samples: the ImuSensor, else the fastest."""
    names = [c.name for c in scenario.components]
    return "ImuSensor" if "ImuSensor" in names else min(names, key=lambda n: schedule.periods[n])


def _percentiles(parts: list[np.ndarray], block: int = 256) -> np.ndarray:
    """Percentiles over all runs (the lanes of every part), tick block by tick block."""
    rows = parts[0].shape[0]
    result = np.empty((rows, len(ENVELOPE), len(PERCENTILES)))
    for start in range(0, rows, block):
        chunk = np.concatenate([np.asarray(p[start:start + block], dtype=float) for p in parts], axis=1)
        result[start:start + block] = np.moveaxis(np.percentile(chunk, PERCENTILES, axis=1), 0, -1)
    return result


def write_campaign(out: Path, scenario: Scenario, campaign: Campaign) -> None:
    """``runs.csv`` (one row per run), ``envelopes.csv`` (time, quantity@percentile),
    ``batch.json`` (the scenario, the spread of the figures, timings) and the envelope plots
    :data:`ENVELOPE_PLOTS`, each atomically."""
    out.mkdir(parents=True, exist_ok=True)
    names, rows = _flatten(campaign)
    atomic_write(out / "runs.csv", lambda s: _write_table(s, ["run", "seed", *names], [
        [k, seed, *row] for k, (seed, row) in enumerate(zip(campaign.seeds, rows))]))
    header = ["time", *(f"{q}@p{p:g}" for q in ENVELOPE for p in PERCENTILES)]
    table = np.column_stack([campaign.envelope_time, campaign.envelopes.reshape(len(campaign.envelope_time), -1)])
    atomic_write(out / "envelopes.csv", lambda s: _write_table(s, header, table.tolist()))
    info = {"scenario": scenario.name, "origin": str(scenario.origin) if scenario.origin else None,
            "runs": len(campaign.seeds), "seeds": [campaign.seeds[0], campaign.seeds[-1]],
            "start_time": float(scenario.start_time), "stop_time": float(scenario.stop_time),
            "wall_time_s": campaign.wall_time,
            "workers": [{k: t[k] for k in ("wall_time", "startup_time", "peak_memory_mib")}
                        for t in campaign.worker_timings],
            "imu_samples": campaign.imu_samples,
            "imu_samples_per_s": campaign.imu_samples / campaign.wall_time,
            "envelope_quantities": list(ENVELOPE), "percentiles": list(PERCENTILES),
            "spread": campaign.summary()}
    atomic_write(out / "batch.json", lambda s: json.dump(info, s, indent=2))
    _write_envelope_plots(out, scenario, campaign)


#: the envelope plots of a campaign: file → (quantity, unit scale, y label, title)
ENVELOPE_PLOTS = {"envelope_position.png": ("position", 1.0, "|δr| [m]", "Position error over the runs"),
                  "envelope_velocity.png": ("velocity", 1.0, "|δv| [m/s]", "Velocity error over the runs"),
                  "envelope_attitude.png": ("attitude", 180 / np.pi, "|δθ| [deg]", "Attitude error over the runs")}


def _write_envelope_plots(out: Path, scenario: Scenario, campaign: Campaign) -> None:
    from insfmu.study.report import envelope_figure, mission_phases
    trajectory = next((c.parameters for c in scenario.components if c.name == "Trajectory"), {})
    phases = mission_phases(trajectory)
    at = {p: PERCENTILES.index(p) for p in (5.0, 50.0, 95.0, 100.0)}
    for name, (quantity, scale, ylabel, title) in ENVELOPE_PLOTS.items():
        e = campaign.envelopes[:, ENVELOPE.index(quantity)] * scale
        png = envelope_figure(campaign.envelope_time, e[:, at[5.0]], e[:, at[50.0]], e[:, at[95.0]],
                              e[:, at[100.0]], ylabel, phases, f"{title} ({len(campaign.seeds)} runs)")
        atomic_write(out / name, lambda stream, png=png: stream.write(png), binary=True)


def _flatten(campaign: Campaign) -> tuple[list[str], list[list]]:
    """Column names and per-run values of runs.csv (a segment a run never reached: empty)."""
    segments = list(dict.fromkeys(s for f in campaign.figures for s in f["segments"]))
    names = [f"{s}:{q}" for s in segments for q in ("end", *SEGMENT_QUANTITIES)]
    names += [f"requirement:{r['name']}" for r in campaign.figures[0]["requirements"]]
    names += [f"final:{q}" for q in ("position", "velocity", "attitude")]
    rows = []
    for f in campaign.figures:
        row = [f["segments"].get(s, {}).get(q, "") for s in segments for q in ("end", *SEGMENT_QUANTITIES)]
        row += ["" if r["value"] is None else r["value"] for r in f["requirements"]]
        row += [f["final"][q] for q in ("position", "velocity", "attitude")]
        rows.append(row)
    return names, rows


def _write_table(stream, header: list[str], rows) -> None:
    stream.write(",".join(f'"{h}"' if "," in h else h for h in header) + "\n")
    for row in rows:
        stream.write(",".join(v if isinstance(v, str) else f"{v:.17g}" for v in row) + "\n")


if __name__ == "__main__":
    _worker(Path(sys.argv[1]))
