"""One chunk of a job, as a Dask worker runs it: one dlrender process over a few frames.

This module is the only dlbatch code that runs on workers. It uses nothing but the standard
library, and dlbatch sends its functions to the workers by value (cloudpickle), so a farm worker
needs Python, distributed, the dlrender binary and oiiotool (to read the frames back), not
dlbatch. For the same reason results and
errors are plain dicts and RuntimeErrors, never classes of this module.

Every try of a chunk has a log file of its own in the job's log folder (which, like the output
folder, must be visible to the workers): the try number comes from creating that file
exclusively, so a retry, whether Dask retries after an error or reschedules after the worker
died, knows it is one and what the tries before it did.

The outcome of a try:

* dlrender exited 0, and every frame it wrote or skipped reads back as a whole image (oiiotool
  reads all its pixels; reference data must exist): returns a ChunkResult. A frame that does
  not is undone, however dlrender exited: a file positively incomplete is removed, and the try
  fails as below.
* dlrender exited 2 (a usage error: a bad flag, an unusable output folder): no try would do
  better; returns a ChunkResult with ``usage_error`` set, so that Dask does not retry it.
* anything else (exit 1, a signal, killed after the timeout, a frame undone): raises
  RuntimeError, which Dask retries up to the job's ``--retries``; retries pass
  ``--skip-existing`` to dlrender, so the frames already written whole are kept.
"""

from __future__ import annotations

import ctypes
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, TypedDict


class ChunkSpec(TypedDict):
    """What a worker needs to render one chunk; all paths absolute."""

    index: int  # 0-based, in job order (over all the jobs run together)
    label: str  # names the chunk's log files: "chunk003.0009-0012", "truth.chunk001.0001-0002"
    name: str  # the job's name in progress lines ("" for a plain render job)
    frames: list[int]
    frames_spec: str  # the same frames as dlrender's --frames reads them: "9-12"
    dlrender: str
    scene: str
    output: str  # the output pattern, e.g. /renders/shot.####.exr
    output_flag: str  # the dlrender flag the pattern goes with: "-o" or "--reference-data"
    log_dir: str  # the job's log folder
    threads: int | None  # dlrender --threads; None leaves dlrender's default (all cores)
    skip_existing: bool  # pass --skip-existing on the first try too
    timeout: float | None  # seconds a dlrender run may take before it is killed
    extra: list[str]  # further dlrender flags


class ChunkResult(TypedDict):
    """What a try of a chunk did. ``rendered`` counts frames this job wrote, in this try or an
    earlier one of the same chunk; ``skipped`` frames existed before the job started."""

    index: int
    frames: list[int]
    attempt: int  # 1 for the first try
    host: str
    worker: str  # the Dask worker's address, "" if unknown
    returncode: int | None
    rendered: list[int]
    skipped: list[int]
    failed: dict[int, str]  # frame -> dlrender's reason
    render_seconds: float  # dlrender's own render time (--stats-json), tries that finished
    process_seconds: float  # wall time of the dlrender processes, tries that finished
    log: str  # this try's log file
    error: str  # "" when every frame is done
    usage_error: bool


def chunk_error(message: str, result: ChunkResult) -> RuntimeError:
    """The exception of a try that left frames undone, which Dask retries: a plain
    RuntimeError whose ``args`` are (message, ChunkResult), so that it unpickles anywhere."""
    return RuntimeError(message, result)


# ------------------------------------------------------------------------------------------------
# Frame patterns, as dlrender expands them (tools/dlrender/frame_range.cpp)

_PLACEHOLDER = re.compile(r"#+|%0?(\d*)d")


def has_placeholder(pattern: str) -> bool:
    return _PLACEHOLDER.search(pattern) is not None


# Widths above this are refused before any work (cli.py), as dlrender refuses them
# (kMaxFrameWidth in tools/dlrender/frame_range.h): a frame number has at most 10 digits, and a
# width of billions would be a string of gigabytes.
MAX_FRAME_WIDTH = 32


def placeholder_width(pattern: str) -> int | None:
    """The zero-padded width of the first ``####`` or ``%04d`` of ``pattern``; None without one.
    A width of 10 digits or more is returned as 10**9 (more than any limit), since Python's
    int() refuses strings of more than 4300 digits."""
    m = _PLACEHOLDER.search(pattern)
    if not m:
        return None
    if m.group(0)[0] == "#":
        return len(m.group(0))
    if not m.group(1):
        return 1
    digits = m.group(1).lstrip("0") or "0"
    return int(digits) if len(digits) < 10 else 10 ** 9


def expand_pattern(pattern: str, frame: int) -> str:
    """``pattern`` with its first ``####`` or ``%04d`` replaced by ``frame``, zero-padded."""
    m = _PLACEHOLDER.search(pattern)
    if not m:
        return pattern
    digits = str(abs(frame)).rjust(placeholder_width(pattern) or 0, "0")
    return pattern[: m.start()] + ("-" if frame < 0 else "") + digits + pattern[m.end():]


def temporary_files(output: str, pid: int) -> list[Path]:
    """The temporary files a dlrender process `pid` may have left beside ``output`` when it was
    killed while writing (lib/src/image_io.cpp names them .STEM.tmp-PID-N.EXT)."""
    path = Path(output)
    return sorted(path.parent.glob(f".{path.stem}.tmp-{pid}-*{path.suffix}"))


# ------------------------------------------------------------------------------------------------
# Reading dlrender's output

_WROTE = re.compile(r"^dlrender: wrote (.+?): \d+x\d+, ")
_SKIPPED = re.compile(r"^dlrender: frame (\S+): (.+) exists, skipped$")
_FRAME_ERROR = re.compile(r"^dlrender: error: frame (\S+): (.*)$")
_ERROR = re.compile(r"^dlrender: error: (.*)$")
_PID = re.compile(r"^dlbatch: dlrender pid (\d+)$")
_ENDED = re.compile(r"^dlbatch: .* \(ran ([0-9.]+) s\)$")


class _TryLog(TypedDict):
    wrote: list[int]
    skipped: list[int]
    failed: dict[int, str]
    errors: list[str]  # "dlrender: error:" lines that name no frame
    pids: list[int]
    seconds: float  # the dlrender process's wall time, 0 if the try never finished


def _frame_number(text: str) -> int | None:
    try:
        return int(float(text))  # dlrender prints frames with %g
    except ValueError:
        return None


def read_log(text: str, file_to_frame: dict[str, int]) -> _TryLog:
    """The frames a try's log says were written, skipped or failed, and dlrender's pids."""
    log: _TryLog = {"wrote": [], "skipped": [], "failed": {}, "errors": [], "pids": [],
                    "seconds": 0.0}
    for line in text.splitlines():
        if m := _WROTE.match(line):
            if (frame := file_to_frame.get(m.group(1))) is not None:
                log["wrote"].append(frame)
        elif m := _SKIPPED.match(line):
            if (frame := _frame_number(m.group(1))) is not None:
                log["skipped"].append(frame)
        elif m := _FRAME_ERROR.match(line):
            if (frame := _frame_number(m.group(1))) is not None:
                log["failed"][frame] = m.group(2)
        elif m := _ERROR.match(line):
            log["errors"].append(m.group(1))
        elif m := _PID.match(line):
            log["pids"].append(int(m.group(1)))
        elif m := _ENDED.match(line):
            log["seconds"] += float(m.group(1))
    return log


def _read_stats(path: Path) -> list[dict[str, Any]]:
    try:
        stats = json.loads(path.read_text())
    except (OSError, ValueError):
        return []
    return stats if isinstance(stats, list) else []


# ------------------------------------------------------------------------------------------------
# Reading the frames back: dlrender's word that it wrote or skipped a frame is not taken for it

# The last bytes of a whole PNG (its IEND chunk) and JPEG (the EOI marker): readers return the
# pixels of a file cut inside these, so they are checked apart.
_TRAILERS = {".png": b"\x00\x00\x00\x00IEND\xaeB`\x82", ".jpg": b"\xff\xd9",
             ".jpeg": b"\xff\xd9"}
_READ_BACK_TIMEOUT = 600.0  # seconds for oiiotool to read one chunk's frames


def _trailer_missing(path: Path) -> bool:
    trailer = _TRAILERS.get(path.suffix.lower())
    if trailer is None:
        return False
    try:
        with open(path, "rb") as f:
            f.seek(max(0, path.stat().st_size - len(trailer)))
            return f.read() != trailer
    except OSError:
        return True


def _oiiotool_error(oiiotool: str, paths: list[str]) -> tuple[str, bool] | None:
    """None when oiiotool reads every pixel of every one of ``paths`` (--stats reads them all;
    --info alone reads only the header, which a truncated file still has), else its words and
    whether they are a verdict on the files (not a timeout or an oiiotool that cannot run)."""
    try:
        result = subprocess.run([oiiotool, "--stats", *paths], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                errors="replace", timeout=_READ_BACK_TIMEOUT)
    except subprocess.TimeoutExpired:
        return f"oiiotool still reading after {_READ_BACK_TIMEOUT:g} s", False
    except OSError as e:
        return f"cannot run {oiiotool}: {e.strerror or e}", False
    if result.returncode == 0:
        return None
    lines = [line.strip() for line in result.stderr.splitlines() if line.strip()]
    return next((line for line in lines if "ERROR" in line),
                lines[0] if lines else f"oiiotool exited with status {result.returncode}"), True


def check_frames(files: dict[int, str], images: bool) -> dict[int, tuple[str, bool]]:
    """The frames of ``files`` that are not complete on disk: frame -> (why, whether the file
    is positively incomplete, so that it should go). A frame must be a non-empty regular file
    and, when ``images``, an image whose every pixel oiiotool reads (and, for PNG and JPEG,
    whose last bytes are there); other files (.dlref) are only checked to exist."""
    bad: dict[int, tuple[str, bool]] = {}
    present: dict[int, str] = {}
    for frame, file in files.items():
        path = Path(file)
        if not path.is_file():
            bad[frame] = (f"{file}: not there", False)
        elif path.stat().st_size == 0:
            bad[frame] = (f"{file}: empty", True)
        elif images and _trailer_missing(path):
            bad[frame] = (f"{file}: not a complete image (it ends early)", True)
        else:
            present[frame] = file
    if not images or not present:
        return bad
    oiiotool = shutil.which("oiiotool")
    if oiiotool is None:  # cannot tell: say so, and leave the files alone
        for frame, file in present.items():
            bad[frame] = (f"{file}: cannot read it back: oiiotool is not on PATH on "
                          f"{socket.gethostname()}", False)
        return bad
    # One oiiotool run for the chunk; one per frame only to name the bad ones.
    if _oiiotool_error(oiiotool, list(present.values())) is not None:
        for frame, file in present.items():
            if (error := _oiiotool_error(oiiotool, [file])) is not None:
                why, verdict = error
                bad[frame] = (f"{file}: " + ("not a complete image: " if verdict else
                                             "cannot read it back: ") + why, verdict)
    return dict(sorted(bad.items()))


# ------------------------------------------------------------------------------------------------
# Running dlrender


def _claim_try(log_dir: Path, label: str) -> tuple[int, Path]:
    """The first try number whose log file does not exist yet, and that file, created."""
    attempt = 1
    while True:
        path = log_dir / f"{label}.try{attempt}.log"
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            attempt += 1
            continue
        os.close(fd)
        return attempt, path


def _child_setup() -> Any:
    """A preexec_fn for dlrender. It puts SIGINT back to its default: the workers of dlbatch's
    LocalCluster ignore it (cluster.py), and an ignored signal stays ignored across exec. On
    Linux it also makes the child get SIGKILL when the thread that started it dies
    (PR_SET_PDEATHSIG): a worker killed with SIGKILL takes its dlrender along. The worker thread
    that starts dlrender waits for it, so the thread lives as long as the process. (ctypes, as
    the signal module only works in the main thread, and the child is a copy of a worker
    thread.)"""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
    except OSError:
        return None
    linux = sys.platform.startswith("linux")
    parent = os.getpid()
    pr_set_pdeathsig = 1
    sig_dfl = 0

    def preexec() -> None:
        libc.signal(signal.SIGINT, sig_dfl)
        if linux:
            libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
            if os.getppid() != parent:  # the parent died before prctl
                os._exit(1)

    return preexec


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return ""


def _describe_status(returncode: int | None, timed_out: bool, timeout: float | None) -> str:
    if timed_out:
        return f"dlrender killed: still running at the {timeout:g} s timeout"
    if returncode is not None and returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"dlrender killed by {name}"
    return f"dlrender exited with status {returncode}"


def run_chunk(spec: ChunkSpec) -> ChunkResult:
    """Renders the frames of ``spec`` with one dlrender process (see the module's docstring)."""
    log_dir = Path(spec["log_dir"])
    frames = spec["frames"]
    files = {frame: expand_pattern(spec["output"], frame) for frame in frames}
    file_to_frame = {file: frame for frame, file in files.items()}
    if not log_dir.is_dir():
        raise RuntimeError(f"the log folder {log_dir} is not there on {socket.gethostname()}: "
                           "the output and log folders must be shared with every worker")
    attempt, log_path = _claim_try(log_dir, spec["label"])

    # What the earlier tries of this chunk did: frames they wrote count as this job's, their
    # render times add up, and the temporary files of a dlrender killed mid-write go.
    earlier_wrote: set[int] = set()
    unfinished: list[str] = []
    render_seconds = 0.0
    process_seconds = 0.0
    for n in range(1, attempt):
        earlier_log = log_dir / f"{spec['label']}.try{n}.log"
        try:
            earlier = read_log(earlier_log.read_text(errors="replace"), file_to_frame)
        except OSError:
            continue
        earlier_wrote.update(earlier["wrote"])
        process_seconds += earlier["seconds"]
        if earlier["pids"] and not earlier["seconds"]:
            unfinished.append(f"try {n} did not finish (its worker died?); it wrote frames "
                              f"{sorted(earlier['wrote']) or 'none'}")
        for stat in _read_stats(log_dir / f"{spec['label']}.try{n}.stats.json"):
            render_seconds += float(stat.get("render_seconds", 0.0))
        for pid in earlier["pids"]:
            for file in files.values():
                for tmp in temporary_files(file, pid):
                    tmp.unlink(missing_ok=True)

    stats_path = log_dir / f"{spec['label']}.try{attempt}.stats.json"
    stats_path.unlink(missing_ok=True)
    skip = spec["skip_existing"] or attempt > 1
    command = [spec["dlrender"], spec["scene"], "--frames", spec["frames_spec"],
               spec["output_flag"], spec["output"], "--stats-json", str(stats_path)]
    if spec["threads"] is not None:
        command += ["--threads", str(spec["threads"])]
    if skip:
        command.append("--skip-existing")
    command += spec["extra"]

    host = socket.gethostname()
    worker = _worker_address()
    returncode: int | None = None
    timed_out = False
    start = time.monotonic()
    # Append mode: dlbatch's lines and dlrender's output share the file without overwriting.
    with open(log_path, "a", buffering=1, errors="replace") as log:
        log.write(f"dlbatch: chunk {spec['index'] + 1} try {attempt} on {host} "
                  f"({worker or 'no worker'}), {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        for note in unfinished:
            log.write(f"dlbatch: {note}\n")
        log.write("dlbatch: " + " ".join(command) + "\n")
        try:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log,
                                       stderr=subprocess.STDOUT, start_new_session=True,
                                       preexec_fn=_child_setup())
        except OSError as e:
            message = f"cannot run {spec['dlrender']} on {host}: {e.strerror or e}"
            log.write(f"dlbatch: {message}\n")
            raise chunk_error(message, _result(spec, attempt, host, worker, None, [], [], {},
                                              render_seconds, process_seconds, log_path,
                                              message, False)) from None
        log.write(f"dlbatch: dlrender pid {process.pid}\n")
        try:
            returncode = process.wait(timeout=spec["timeout"])
        except subprocess.TimeoutExpired:
            timed_out = True
            # dlrender's whole session: a wrapper script's children too.
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            returncode = process.wait()
        seconds = time.monotonic() - start
        process_seconds += seconds
        status = _describe_status(returncode, timed_out, spec["timeout"])
        log.write(f"dlbatch: {status} (ran {seconds:.3f} s)\n")
    if returncode != 0:
        for file in files.values():
            for tmp in temporary_files(file, process.pid):
                tmp.unlink(missing_ok=True)

    this_try = read_log(log_path.read_text(errors="replace"), file_to_frame)
    stats = _read_stats(stats_path)
    render_seconds += sum(float(s.get("render_seconds", 0.0)) for s in stats)
    wrote = set(this_try["wrote"])
    wrote.update(f for s in stats if (f := _frame_number(str(s.get("frame")))) is not None)
    rendered = wrote | (earlier_wrote - set(this_try["failed"]))
    skipped = {f for f in this_try["skipped"] if f in files and f not in rendered}
    failed = {f: why for f, why in this_try["failed"].items() if f in files}
    if returncode == 0 and not timed_out:
        # dlrender exits 0 when it has done every frame: one it neither wrote nor skipped is
        # not done, whatever the status says.
        for f in frames:
            if f not in rendered and f not in skipped and f not in failed:
                failed[f] = f"{files[f]}: neither written nor skipped by dlrender ({status})"
    # Every frame counted as done must read back whole, else it is not done (the try fails and
    # is retried); a file positively incomplete goes, so that nothing partial keeps its name.
    unreadable = check_frames({f: files[f] for f in frames if f in rendered or f in skipped},
                              images=spec["output_flag"] == "-o")
    if unreadable:
        with open(log_path, "a", errors="replace") as log:
            for f, (why, incomplete) in unreadable.items():
                if incomplete:
                    Path(files[f]).unlink(missing_ok=True)
                    why += " (removed)"
                failed[f] = why
                log.write(f"dlbatch: frame {f}: {why}\n")
        rendered -= unreadable.keys()
        skipped -= unreadable.keys()
    done = rendered | skipped

    if not failed and returncode == 0 and not timed_out:
        error = ""
    elif failed:
        error = "; ".join(f"frame {f}: {why}" for f, why in sorted(failed.items()))
    elif this_try["errors"]:
        error = f"{status}: {this_try['errors'][-1]}"
    else:
        undone = [f for f in frames if f not in done]
        error = f"{status} with {len(undone)} of {len(frames)} frames undone"
    usage_error = returncode == 2 and not timed_out
    result = _result(spec, attempt, host, worker, returncode,
                     [f for f in frames if f in rendered], [f for f in frames if f in skipped],
                     failed, render_seconds, process_seconds, log_path, error, usage_error)
    if error and not usage_error:
        raise chunk_error(error, result)
    return result


def _result(spec: ChunkSpec, attempt: int, host: str, worker: str, returncode: int | None,
            rendered: list[int], skipped: list[int], failed: dict[int, str],
            render_seconds: float, process_seconds: float, log: Path, error: str,
            usage_error: bool) -> ChunkResult:
    return {"index": spec["index"], "frames": list(spec["frames"]), "attempt": attempt,
            "host": host, "worker": worker, "returncode": returncode, "rendered": rendered,
            "skipped": skipped, "failed": failed, "render_seconds": render_seconds,
            "process_seconds": process_seconds, "log": str(log), "error": error,
            "usage_error": usage_error}
