"""The client side of a job: splits the frames into chunks, hands them to Dask, gathers the
results as they complete and accounts for every frame."""

from __future__ import annotations

import json
import queue
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

from dlbatch import chunk as chunk_module
from dlbatch.chunk import ChunkResult, ChunkSpec, run_chunk
from dlbatch.frames import format_frames

# The worker resource dlbatch's own workers offer: one dlrender at a time per worker.
RESOURCE = "dlrender"


@dataclass(frozen=True)
class Job:
    """A render job; paths absolute, as the workers see them."""

    scene: str
    frames: list[int]
    output: str  # pattern with #### or %04d
    log_dir: str  # this job's log folder
    dlrender: str
    chunk_size: int = 4
    retries: int = 2
    skip_existing: bool = False
    timeout: float | None = None
    threads: int | None = None
    extra: list[str] = field(default_factory=list)
    # Several jobs can run together in one log folder (dlbatch fit): the name prefixes their
    # chunks' log files and progress lines, and must differ between them.
    name: str = ""
    output_flag: str = "-o"  # the dlrender flag of the output pattern ("--reference-data")


@dataclass
class ChunkOutcome:
    """The last word on one chunk: its result, or why it failed."""

    index: int
    frames: list[int]
    name: str = ""  # its job's name
    rendered: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    tries: int = 0
    error: str = ""
    log: str = ""
    render_seconds: float = 0.0
    process_seconds: float = 0.0
    worker: str = ""
    # Frames that were there but are not what this run writes: re-rendered (or tried); frame
    # -> the first difference, e.g. "dl:spp 16 != requested 64"
    rerendered: dict[int, str] = field(default_factory=dict)


@dataclass
class Report:
    """What a job did. ``missing`` frames were neither rendered nor found complete."""

    frames: int
    rendered: int
    skipped: int
    missing: list[int]
    retries: int  # tries beyond the first, over all chunks
    wall_seconds: float  # from the first chunk handed out to the last result
    render_seconds: float  # dlrender's own render time, summed over chunks
    process_seconds: float  # dlrender processes' wall time, summed over chunks
    chunks: list[ChunkOutcome]
    log_dir: str
    refused: bool = False  # dlrender refused its command line: the job stopped at once

    @property
    def frames_per_hour(self) -> float:
        return 3600.0 * self.rendered / self.wall_seconds if self.wall_seconds > 0 else 0.0

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["frames_per_hour"] = self.frames_per_hour
        return data


def make_chunks(frames: list[int], size: int) -> list[list[int]]:
    """``frames`` in order, cut into lists of ``size`` (the last one may be shorter)."""
    if size < 1:
        raise ValueError(f"chunk size {size} is not positive")
    return [frames[i:i + size] for i in range(0, len(frames), size)]


def chunk_specs(job: Job, first_index: int = 0) -> list[ChunkSpec]:
    """The chunks of ``job``, numbered from ``first_index`` (jobs run together number on)."""
    width = max(4, max(len(str(abs(f))) for f in job.frames))
    prefix = f"{job.name}." if job.name else ""
    specs: list[ChunkSpec] = []
    for n, frames in enumerate(make_chunks(job.frames, job.chunk_size)):
        first, last = (str(frames[0]).zfill(width), str(frames[-1]).zfill(width))
        specs.append({
            "index": first_index + n, "label": f"{prefix}chunk{n + 1:03d}.{first}-{last}",
            "name": job.name, "frames": frames, "frames_spec": format_frames(frames),
            "dlrender": job.dlrender, "scene": job.scene, "output": job.output,
            "output_flag": job.output_flag, "log_dir": job.log_dir, "threads": job.threads,
            "skip_existing": job.skip_existing, "timeout": job.timeout,
            "extra": list(job.extra),
        })
    return specs


# ------------------------------------------------------------------------------------------------
# Progress


class Progress:
    """One line per finished chunk on stderr, or a tqdm bar when stderr is a terminal."""

    def __init__(self, total_frames: int, total_chunks: int, stream: TextIO | None = None,
                 bar: bool | None = None, quiet: bool = False) -> None:
        self.stream = stream or sys.stderr
        self.total_chunks = total_chunks
        self.finished = 0
        self.quiet = quiet
        self.bar = None
        if bar is None:
            bar = not quiet and self.stream.isatty()
        if bar:
            from tqdm import tqdm

            self.bar = tqdm(total=total_frames, unit="frame", file=self.stream,
                            dynamic_ncols=True, desc="dlbatch")

    def print(self, line: str) -> None:
        if self.bar is not None:
            self.bar.write(line, file=self.stream)
        else:
            print(line, file=self.stream, flush=True)

    def chunk(self, outcome: ChunkOutcome) -> None:
        if outcome.rerendered:  # not what was asked for (skip them): said even with --quiet
            self.print(rerendered_line(outcome))
        self.finished += 1
        if self.bar is not None:
            self.bar.update(len(outcome.frames))
            if outcome.error:
                self.print(_outcome_line(outcome, self.finished, self.total_chunks))
        elif not self.quiet or outcome.error:
            self.print(_outcome_line(outcome, self.finished, self.total_chunks))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def rerendered_line(o: ChunkOutcome) -> str:
    """One line for the frames of a chunk that were there but not skipped, with the first
    reason."""
    frames = sorted(o.rerendered)
    first = frames[0]
    more = f" (and {len(frames) - 1} more: see {o.log})" if len(frames) > 1 and o.log else ""
    what = f"{o.name} frame" if o.name else "frame"
    return (f"dlbatch: {what}{'s' if len(frames) > 1 else ''} {format_frames(frames)} "
            f"{'were' if len(frames) > 1 else 'was'} there but not what this run writes, "
            f"re-rendered: frame {first}: {o.rerendered[first]}{more}")


def worker_lost_line(message: dict[str, Any], chunks: dict[str, ChunkSpec]) -> str | None:
    """The console line for one of the scheduler's "remove-worker" events (``message``) or
    None when it is not a worker lost: the frames of ``chunks`` (task key -> spec) it was
    rendering, if any."""
    if not isinstance(message, dict) or message.get("action") != "remove-worker" or \
            message.get("expected"):
        return None
    worker = message.get("worker", "a worker")
    lost = [chunks[key] for key in message.get("processing-tasks", ()) if key in chunks]
    if not lost:
        return f"dlbatch: worker {worker} died or was lost (it was rendering nothing of ours)"
    frames = "; ".join((f"{s['name']} frames " if s["name"] else "frames ")
                       + format_frames(s["frames"]) for s in lost)
    return (f"dlbatch: worker {worker} died or was lost while rendering {frames}: that try is "
            f"lost; the chunk is tried again if it has tries left")


def _outcome_line(o: ChunkOutcome, finished: int, total: int) -> str:
    frames = f"{o.name} frames " if o.name else "frames "
    frames += format_frames(o.frames)
    tries = f", {o.tries} tries" if o.tries > 1 else ""
    if o.error:
        return (f"dlbatch: [{finished}/{total}] {frames} FAILED{tries}: {o.error}"
                + (f" (log: {o.log})" if o.log else ""))
    where = f" on {o.worker}" if o.worker else ""
    return (f"dlbatch: [{finished}/{total}] {frames} done{where}: {len(o.rendered)} "
            f"rendered, {len(o.skipped)} skipped, {o.process_seconds:.1f} s{tries}")


# ------------------------------------------------------------------------------------------------
# Running


def _count_tries(log_dir: str, label: str) -> int:
    return len(list(Path(log_dir).glob(f"{label}.try*.log")))


def _outcome_from_result(result: ChunkResult, name: str) -> ChunkOutcome:
    return ChunkOutcome(index=result["index"], frames=result["frames"], name=name,
                        rendered=result["rendered"], skipped=result["skipped"],
                        tries=result["attempt"], error=result["error"], log=result["log"],
                        render_seconds=result["render_seconds"],
                        process_seconds=result["process_seconds"], worker=result["worker"],
                        rerendered=dict(result.get("rerendered", {})))


def _outcome_from_error(spec: ChunkSpec, error: BaseException) -> ChunkOutcome:
    from distributed.scheduler import KilledWorker

    result = error.args[1] if len(error.args) > 1 and isinstance(error.args[1], dict) else None
    if result is not None:  # chunk_error(): dlrender ran and left frames undone
        outcome = _outcome_from_result(result, spec["name"])  # type: ignore[arg-type]
        outcome.error = outcome.error or str(error.args[0])
        return outcome
    tries = _count_tries(spec["log_dir"], spec["label"])
    if isinstance(error, KilledWorker):
        why = f"the worker running it died on each of {tries or 'its'} tries (KilledWorker)"
    else:
        why = f"{type(error).__name__}: {error}"
    logs = sorted(Path(spec["log_dir"]).glob(f"{spec['label']}.try*.log"))
    return ChunkOutcome(index=spec["index"], frames=spec["frames"], name=spec["name"],
                        tries=tries, error=why, log=str(logs[-1]) if logs else "")


def worker_slots(client: Any, resource: str | None) -> int:
    """How many chunks the cluster runs at once now: each worker's ``resource`` (or, without
    one, its threads)."""
    try:
        info = client.scheduler_info(n_workers=-1)
    except TypeError:  # older distributed: no n_workers, and every worker listed
        info = client.scheduler_info()
    workers = info.get("workers", {})
    if resource:
        return sum(int(w.get("resources", {}).get(resource, 0)) for w in workers.values())
    return sum(int(w.get("nthreads", 1)) for w in workers.values())


def run_job(client: Any, job: Job, progress: Progress, resource: str | None = None,
            clock: Callable[[], float] = time.monotonic) -> Report:
    """Runs ``job`` on the cluster behind ``client``, accounts for every frame and writes the
    report to ``summary.json`` in the job's log folder (see ``run_jobs``)."""
    (report,) = run_jobs(client, [job], progress, resource, clock)
    (Path(job.log_dir) / "summary.json").write_text(json.dumps(report.to_json(), indent=2) + "\n")
    return report


def run_jobs(client: Any, jobs: list[Job], progress: Progress, resource: str | None = None,
             clock: Callable[[], float] = time.monotonic) -> list[Report]:
    """Runs ``jobs`` together on the cluster behind ``client``, chunks handed out in the order
    of the jobs, and accounts for every frame of each: one Report per job (their wall time is
    that of the whole run). Jobs sharing a log folder need different names.

    Chunks are handed to Dask no faster than the cluster has slots for them (so that a worker
    dying fails only the chunk it was rendering, not a queue of chunks waiting behind it), with
    Dask's ``retries``; ``resource`` (e.g. "dlrender") restricts them to workers offering it.
    A chunk whose dlrender refuses its command line stops every job.
    """
    import cloudpickle
    from distributed import as_completed, wait

    # Workers need not have dlbatch installed: the chunk code travels with each task. Dask
    # pickles a task with pickle, by reference, unless that fails; a closure makes it fail, so
    # Dask uses cloudpickle, which sends run_chunk and its module's functions by value.
    cloudpickle.register_pickle_by_value(chunk_module)

    def render_chunk(spec: ChunkSpec) -> ChunkResult:
        return run_chunk(spec)

    job_specs: list[list[ChunkSpec]] = []
    for job in jobs:
        Path(job.log_dir).mkdir(parents=True, exist_ok=True)
        job_specs.append(chunk_specs(job, sum(len(specs) for specs in job_specs)))
    specs = [spec for specs in job_specs for spec in specs]
    keys = [(spec["log_dir"], spec["label"]) for spec in specs]
    if len(set(keys)) != len(keys):
        raise ValueError("jobs sharing a log folder need different names")
    retries = {spec["index"]: job.retries for job, js in zip(jobs, job_specs) for spec in js}
    waiting = deque(specs)
    running: dict[Any, ChunkSpec] = {}
    outcomes: dict[int, ChunkOutcome] = {}
    start = clock()
    completed = as_completed(raise_errors=False)
    keys_to_specs: dict[str, ChunkSpec] = {}

    # A worker's death is said when the scheduler sees it, not only in the outcome of its
    # chunk: the scheduler's "remove-worker" events reach this client through a subscription
    # (handled in the client's event loop thread, so queued and printed here).
    events: queue.SimpleQueue = queue.SimpleQueue()
    try:
        client.subscribe_topic("all", lambda event: events.put(event[1]))
        subscribed = True
    except Exception:  # noqa: BLE001  (a scheduler without events: deaths show per chunk)
        subscribed = False

    def say_events() -> None:
        while not events.empty():
            if line := worker_lost_line(events.get(), keys_to_specs):
                progress.print(line)

    def hand_out() -> None:
        free = max(1, worker_slots(client, resource)) - len(running)
        while waiting and free > 0:
            spec = waiting.popleft()
            # The job's folder name is unique, and so are the task keys.
            key = f"dlbatch-{Path(spec['log_dir']).name}-{spec['label']}"
            keys_to_specs[key] = spec
            future = client.submit(render_chunk, spec, key=key,
                                   retries=retries[spec["index"]], pure=False,
                                   resources={resource: 1} if resource else None)
            running[future] = spec
            completed.add(future)
            free -= 1

    def give_up(why: str) -> None:
        for spec in list(waiting):
            outcomes[spec["index"]] = ChunkOutcome(index=spec["index"], frames=spec["frames"],
                                                   name=spec["name"], error=why)
        waiting.clear()
        for future, spec in list(running.items()):
            future.cancel()
            outcomes[spec["index"]] = ChunkOutcome(index=spec["index"], frames=spec["frames"],
                                                   name=spec["name"], error=why)
        running.clear()

    def finish(future: Any) -> bool:
        """Accounts for a completed chunk; True when it stops the job (a usage error)."""
        spec = running.pop(future, None)
        if spec is None:  # cancelled by give_up
            return False
        result: ChunkResult | None = None
        if future.status == "finished":
            result = future.result()
            outcome = _outcome_from_result(result, spec["name"])
        elif future.status == "cancelled":
            outcome = ChunkOutcome(index=spec["index"], frames=spec["frames"],
                                   name=spec["name"], error="cancelled")
        else:
            outcome = _outcome_from_error(spec, future.exception())
        outcomes[spec["index"]] = outcome
        progress.chunk(outcome)
        return result is not None and result["usage_error"]

    refused = False
    try:
        hand_out()
        while running:
            # Wakes on the first result, or after a second to hand chunks to new workers.
            try:
                wait(list(running), timeout=1.0, return_when="FIRST_COMPLETED")
                batch = completed.next_batch(block=True)
            except TimeoutError:
                batch = completed.next_batch(block=False)
            say_events()
            if [future for future in batch if finish(future)]:
                give_up("not run: dlrender refused its command line")
                refused = True
                break
            hand_out()
        say_events()
    except KeyboardInterrupt:
        give_up("interrupted")
        raise
    finally:
        if subscribed:
            try:
                client.unsubscribe_topic("all")
            except Exception:  # noqa: BLE001  (the client is closing anyway)
                pass
        progress.close()
    wall = clock() - start

    reports = []
    for job, js in zip(jobs, job_specs):
        ordered = [outcomes[s["index"]] for s in js]
        done: set[int] = set()
        for o in ordered:
            done.update(o.rendered)
            done.update(o.skipped)
        reports.append(Report(
            frames=len(job.frames),
            rendered=sum(len(o.rendered) for o in ordered),
            skipped=sum(len(o.skipped) for o in ordered),
            missing=[f for f in job.frames if f not in done],
            retries=sum(max(0, o.tries - 1) for o in ordered),
            wall_seconds=wall,
            render_seconds=sum(o.render_seconds for o in ordered),
            process_seconds=sum(o.process_seconds for o in ordered),
            chunks=ordered,
            log_dir=job.log_dir,
            refused=refused,
        ))
    return reports


def summary_lines(report: Report) -> list[str]:
    """The job's summary as dlbatch prints it."""
    lines = [
        f"dlbatch: {report.frames} frames: {report.rendered} rendered, {report.skipped} skipped, "
        f"{len(report.missing)} failed, {report.retries} retried; "
        f"{report.wall_seconds:.1f} s wall, {report.frames_per_hour:.0f} frames/hour "
        f"(logs: {report.log_dir})"
    ]
    if report.missing:
        lines.append(f"dlbatch: error: missing frames ({len(report.missing)} of "
                     f"{report.frames}): {format_frames(report.missing)}")
        # One line per distinct error, with the frames of every chunk it stopped.
        errors: dict[str, list[ChunkOutcome]] = {}
        for o in report.chunks:
            if o.error:
                errors.setdefault(o.error, []).append(o)
        for error, chunks in errors.items():
            frames = sorted(f for o in chunks for f in o.frames)
            logs = [o.log for o in chunks if o.log]
            lines.append(f"dlbatch: error: frames {format_frames(frames)}: {error}"
                         + (f" (log: {logs[0]})" if len(logs) == 1 else ""))
    return lines
