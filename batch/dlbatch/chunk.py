"""One chunk of a job, as a Dask worker runs it: one dlrender process over a few frames.

This module is the only dlbatch code that runs on workers. It uses nothing but the standard
library and, to read the frames back, OpenImageIO's Python bindings (imported where they are
used); dlbatch sends its functions to the workers by value (cloudpickle), so a farm worker
needs Python, distributed, the OpenImageIO package and the dlrender binary, not dlbatch. For
the same reason results and errors are plain dicts and RuntimeErrors, never classes of this
module.

Every try of a chunk has a log file of its own in the job's log folder (which, like the output
folder, must be visible to the workers): the try number comes from creating that file
exclusively, so a retry, whether Dask retries after an error or reschedules after the worker
died, knows it is one and what the tries before it did.

With --skip-existing, and on every retry, a frame whose image is there is skipped only if it
reads back whole and is what this run would write (its dl: metadata against dlrender's own
answer: frames_to_skip); the others are rendered again, and the result says why.

The outcome of a try:

* dlrender exited 0, and every frame it wrote or dlbatch skipped reads back as a whole image
  (OpenImageIO decodes all its pixels; reference data must exist): returns a ChunkResult. A
  frame that does not is undone, however dlrender exited: a file positively incomplete is
  removed, and the try fails as below.
* dlrender exited 2 (a usage error: a bad flag, an unusable output folder): no try would do
  better; returns a ChunkResult with ``usage_error`` set, so that Dask does not retry it.
* anything else (exit 1, a signal, killed after the timeout, a frame undone): raises
  RuntimeError, which Dask retries up to the job's ``--retries``; retries skip the frames
  already written whole (reference data: dlrender's ``--skip-existing``).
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
import tempfile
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
    # Frames whose files were there but are not what this run writes (--skip-existing and
    # retries), re-rendered or tried: frame -> the first difference, e.g. "dl:spp 16 !=
    # requested 64"
    rerendered: dict[int, str]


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
_RERENDER = re.compile(r"^dlbatch: frame (\S+): (.+), re-rendering$")
_ENDED = re.compile(r"^dlbatch: .* \(ran ([0-9.]+) s\)$")


class _TryLog(TypedDict):
    wrote: list[int]
    skipped: list[int]
    failed: dict[int, str]
    errors: list[str]  # "dlrender: error:" lines that name no frame
    pids: list[int]
    seconds: float  # the dlrender process's wall time, 0 if the try never finished
    rerendered: dict[int, str]  # frames there but not what the run writes -> why


def _frame_number(text: str) -> int | None:
    try:
        return int(float(text))  # dlrender prints frames with %g
    except ValueError:
        return None


def read_log(text: str, file_to_frame: dict[str, int]) -> _TryLog:
    """The frames a try's log says were written, skipped or failed, and dlrender's pids."""
    log: _TryLog = {"wrote": [], "skipped": [], "failed": {}, "errors": [], "pids": [],
                    "seconds": 0.0, "rerendered": {}}
    frame_to_file = {frame: file for file, frame in file_to_frame.items()}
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
        elif m := _RERENDER.match(line):
            if (frame := _frame_number(m.group(1))) is not None:
                log["rerendered"][frame] = m.group(2).removeprefix(
                    f"{frame_to_file.get(frame, '')}: ")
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


def first_error_line(text: str) -> str:
    """OpenImageIO's error text as one line: its first (a reader may say the same thing on
    each of several lines)."""
    return next((" ".join(line.split()) for line in text.splitlines() if line.strip()), "")


class FrameFile(TypedDict):
    """An image file as read back whole: what the skip check compares."""

    width: int
    height: int
    channels: int
    type: str  # pixel type in the file: "float", "half", "uint8", "uint16"
    meta: dict[str, Any]  # its dl: metadata (dl_metadata)


def dl_metadata(attributes: dict[str, Any]) -> dict[str, Any]:
    """The dl: keys dlrender wrote, from an image's attributes: EXR keeps them as typed
    attributes, PNG as text chunks (strings), TIFF and JPEG as "key=value" lines of the
    ImageDescription (lib/src/oiio_image.cpp), which take precedence where present (a JPEG
    reader also makes attributes of its comment's "name: value", with mangled names)."""
    meta = {k: v for k, v in attributes.items()
            if k.startswith("dl:") and "=" not in k and "\n" not in k}
    description = attributes.get("ImageDescription")
    if isinstance(description, str):
        for line in description.splitlines():
            key, sep, value = line.partition("=")
            if sep and key.startswith("dl:"):
                meta[key] = value
    return meta


# What dlrender writes at most (kMaxSide, kMaxChannels in lib/src/oiio_image.cpp): a header
# claiming more is refused before anything is allocated for it.
MAX_SIDE, MAX_CHANNELS = 16384, 4
_BAND = 64  # rows decoded at a time: memory stays at 64 rows of the widest frame


def read_frame_file(path: str) -> tuple[FrameFile | None, str, bool]:
    """``path`` read back with OpenImageIO, every pixel decoded: (the file, "", _) when it is
    whole, else (None, why, whether that is a verdict on the file, that it is incomplete,
    rather than on this machine or on a file that is no frame of dlrender's)."""
    try:
        import OpenImageIO as oiio
    except ImportError as e:
        return None, (f"cannot read it back: OpenImageIO's Python package is not installed on "
                      f"{socket.gethostname()} ({e})"), False
    image_input = oiio.ImageInput.open(path)
    if image_input is None:
        why = first_error_line(oiio.geterror()) or "cannot open it"
        return None, f"not a complete image: {why}", True
    try:
        spec = image_input.spec()
        width, height, channels = spec.width, spec.height, spec.nchannels
        if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE and
                0 < channels <= MAX_CHANNELS):
            return None, (f"not a frame dlrender writes: {width}x{height} pixels of {channels} "
                          f"channels (at most {MAX_SIDE} a side and {MAX_CHANNELS} channels)"), \
                False
        for y in range(spec.y, spec.y + height, _BAND):
            rows = image_input.read_scanlines(0, 0, y, min(y + _BAND, spec.y + height), 0, 0,
                                              channels, "float")
            # A decoder may hand back what it decoded before an error: the error decides.
            error = first_error_line(image_input.geterror())
            if rows is None or error:
                return None, f"not a complete image: {error or 'rows missing'}", True
        attributes = {a.name: a.value for a in spec.extra_attribs}
    finally:
        image_input.close()
    return {"width": width, "height": height, "channels": channels, "type": str(spec.format),
            "meta": dl_metadata(attributes)}, "", True


def check_frames(files: dict[int, str], images: bool) -> dict[int, tuple[str, bool]]:
    """The frames of ``files`` that are not complete on disk: frame -> (why, whether the file
    is positively incomplete, so that it should go). A frame must be a non-empty regular file
    and, when ``images``, an image whose every pixel OpenImageIO decodes (and, for PNG and
    JPEG, whose last bytes are there); other files (.dlref) are only checked to exist."""
    return read_back(files, images)[0]


def read_back(files: dict[int, str],
              images: bool) -> tuple[dict[int, tuple[str, bool]], dict[int, FrameFile]]:
    """check_frames' verdicts, and the images that are whole, as read."""
    bad: dict[int, tuple[str, bool]] = {}
    whole: dict[int, FrameFile] = {}
    for frame, file in files.items():
        path = Path(file)
        if not path.is_file():
            bad[frame] = (f"{file}: not there", False)
        elif path.stat().st_size == 0:
            bad[frame] = (f"{file}: empty", True)
        elif images and _trailer_missing(path):
            bad[frame] = (f"{file}: not a complete image (it ends early)", True)
        elif images:
            image, why, verdict = read_frame_file(file)
            if image is None:
                bad[frame] = (f"{file}: {why}", verdict)
            else:
                whole[frame] = image
    return dict(sorted(bad.items())), whole


# ------------------------------------------------------------------------------------------------
# --skip-existing: an existing frame is skipped only if it is what this run would write.
#
# What this run would write is asked of dlrender itself, not rebuilt here: one dlrender run of
# the frames in question with the chunk's own flags, at 1x1 pixel, into a temporary folder (the
# probe). Its dl: metadata has the scene's hash, each flag's value with dlrender's defaults
# filled in, and what --mode auto resolves to; its pixel type follows --half. An existing frame
# must have every dl: key the probe has, with the same value, and no other, except these:

_NOT_COMPARED = {
    "dl:renderTimeSeconds",  # a measurement
    "dl:commandLine",  # paths, --threads, --stats-json differ from run to run
    "dl:scene",  # the scene's path: dl:sceneHash says whether its bytes are the same
}
# The probe's own size (1x1) says nothing: the size is compared with --resolution when this run
# gives one; without it, the scene decides it (dl:sceneHash), so a frame rendered with
# --resolution (its dl:commandLine says so) is not the scene's own size.
_RESOLUTION = re.compile(r"(?:^| )--resolution[ =](\S+)")
# Flags of the chunk's dlrender command that the probe leaves out: it writes nothing but its
# 1x1 images (the value of each follows it, or is joined with '=').
_PROBE_DROPS = ("--resolution", "--variance-out", "--reference-data")


def _flag_value(extra: list[str], flag: str) -> str | None:
    """The value of the last ``flag`` in ``extra`` (``--flag V`` or ``--flag=V``)."""
    value = None
    for i, arg in enumerate(extra):
        if arg == flag and i + 1 < len(extra):
            value = extra[i + 1]
        elif arg.startswith(flag + "="):
            value = arg[len(flag) + 1:]
    return value


def _without_flags(extra: list[str], flags: tuple[str, ...]) -> list[str]:
    kept: list[str] = []
    skip_next = False
    for arg in extra:
        if skip_next:
            skip_next = False
        elif arg in flags:
            skip_next = True
        elif not arg.startswith(tuple(f + "=" for f in flags)):
            kept.append(arg)
    return kept


def frame_list(frames: list[int]) -> str:
    """``frames`` as dlrender's --frames reads them, runs of consecutive frames as ``a-b``."""
    parts: list[str] = []
    i = 0
    while i < len(frames):
        j = i
        while j + 1 < len(frames) and frames[j + 1] == frames[j] + 1:
            j += 1
        parts.append(str(frames[i]) if j == i else f"{frames[i]}-{frames[j]}")
        i = j + 1
    return ",".join(parts)


def _shown(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def mismatch(existing: FrameFile, wanted: FrameFile, resolution: str | None) -> str | None:
    """None when ``existing`` is what the probe ``wanted`` says this run writes (at the size
    ``resolution``, WxH, if the run gives one), else the first difference, e.g.
    "dl:spp 16 != requested 64"."""
    have, want = existing["meta"], wanted["meta"]
    if not have:
        return "no dl: metadata (not written by dlrender)"
    for key in sorted(want.keys() - _NOT_COMPARED):
        if key not in have:
            return f"no {key} (requested {_shown(want[key])})"
        if have[key] != want[key]:
            return f"{key} {_shown(have[key])} != requested {_shown(want[key])}"
    for key in sorted(have.keys() - want.keys() - _NOT_COMPARED):
        return f"{key} {_shown(have[key])}, which this run does not write"
    if (existing["type"], existing["channels"]) != (wanted["type"], wanted["channels"]):
        return (f"{existing['channels']} channels of {existing['type']} != requested "
                f"{wanted['channels']} of {wanted['type']}")
    size = f"{existing['width']}x{existing['height']}"
    if resolution is not None:
        if size != resolution:
            return f"{size} pixels != requested --resolution {resolution}"
    elif m := _RESOLUTION.search(str(have.get("dl:commandLine", ""))):
        return f"rendered with --resolution {m.group(1)}, this run asks for the scene's size"
    return None


def _probe(spec: ChunkSpec, frames: list[int], log: Any) -> tuple[dict[int, FrameFile], str]:
    """What dlrender writes for ``frames`` with the chunk's flags (see above): frame -> its
    probe image, and dlrender's error if it wrote not all of them. The command and its output
    go to the try's ``log``."""
    suffix = Path(spec["output"]).suffix
    with tempfile.TemporaryDirectory(prefix="dlbatch-probe-") as folder:
        pattern = os.path.join(folder, "probe.#####" + suffix)
        command = [spec["dlrender"], spec["scene"], "--frames", frame_list(frames), "-o",
                   pattern, "--resolution", "1x1", "--threads", "1", "-q",
                   *_without_flags(spec["extra"], _PROBE_DROPS)]
        log.write("dlbatch: what this run writes, asked of dlrender: " + " ".join(command) + "\n")
        output = ""
        try:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                       text=True, errors="replace", start_new_session=True,
                                       preexec_fn=_child_setup())
        except OSError as e:
            status = f"cannot run {spec['dlrender']}: {e.strerror or e}"
        else:
            try:
                output = process.communicate(timeout=spec["timeout"])[0]
                status = f"exit status {process.returncode}"
            except subprocess.TimeoutExpired:
                try:  # its whole session, as for a render (a wrapper's children too)
                    os.killpg(process.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                output = process.communicate()[0]
                status = f"still running at the {spec['timeout']:g} s timeout"
        for line in output.splitlines():
            log.write(f"dlbatch: probe: {line}\n")
        wanted: dict[int, FrameFile] = {}
        for frame in frames:
            image, _, _ = read_frame_file(expand_pattern(pattern, frame))
            if image is not None:
                wanted[frame] = image
    errors = [line for line in output.splitlines() if line.startswith("dlrender: error: ")]
    return wanted, (errors[-1][len("dlrender: error: "):] if errors else status)


def frames_to_skip(spec: ChunkSpec, files: dict[int, str], log: Any
                   ) -> tuple[list[int], dict[int, str]]:
    """Of the chunk's frames, those whose files are whole and what this run would write
    (skipped), and those whose files are there but are not (frame -> why: re-rendered). Each
    decision is a line of the try's ``log``."""
    existing = {f: file for f, file in files.items() if Path(file).is_file()}
    if not existing:
        return [], {}
    bad, whole = read_back(existing, images=True)
    rerender = {f: why.removeprefix(f"{files[f]}: ") for f, (why, _) in bad.items()}
    skip: list[int] = []
    if whole:
        wanted, error = _probe(spec, sorted(whole), log)
        resolution = _flag_value(spec["extra"], "--resolution")
        for frame in sorted(whole):
            if frame not in wanted:
                rerender[frame] = f"cannot tell what this run writes (dlrender: {error})"
            elif (why := mismatch(whole[frame], wanted[frame], resolution)) is not None:
                rerender[frame] = why
            else:
                skip.append(frame)
    for frame in skip:
        log.write(f"dlbatch: frame {frame}: {files[frame]} is what this run writes, skipped\n")
    for frame, why in sorted(rerender.items()):
        log.write(f"dlbatch: frame {frame}: {files[frame]}: {why}, re-rendering\n")
    return skip, dict(sorted(rerender.items()))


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
    images = spec["output_flag"] == "-o"
    if not log_dir.is_dir():
        raise RuntimeError(f"the log folder {log_dir} is not there on {socket.gethostname()}: "
                           "the output and log folders must be shared with every worker")
    attempt, log_path = _claim_try(log_dir, spec["label"])

    # What the earlier tries of this chunk did: frames they wrote count as this job's, their
    # render times add up, and the temporary files of a dlrender killed mid-write go.
    earlier_wrote: set[int] = set()
    rerendered: dict[int, str] = {}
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
        rerendered.update(earlier["rerendered"])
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
    host = socket.gethostname()
    worker = _worker_address()
    returncode: int | None = None
    timed_out = False
    status = "dlrender not run: every frame is there"
    to_render = list(frames)
    kept: list[int] = []  # frames dlbatch found there and skipped
    # Append mode: dlbatch's lines and dlrender's output share the file without overwriting.
    with open(log_path, "a", buffering=1, errors="replace") as log:
        log.write(f"dlbatch: chunk {spec['index'] + 1} try {attempt} on {host} "
                  f"({worker or 'no worker'}), {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        for note in unfinished:
            log.write(f"dlbatch: {note}\n")
        # Images: dlbatch decides what to skip (an existing frame must be what this run
        # writes), and dlrender renders the rest; reference data: dlrender's --skip-existing.
        if skip and images:
            kept, now_rerendered = frames_to_skip(spec, files, log)
            rerendered.update(now_rerendered)
            to_render = [f for f in frames if f not in kept]
        command = [spec["dlrender"], spec["scene"], "--frames",
                   spec["frames_spec"] if to_render == frames else frame_list(to_render),
                   spec["output_flag"], spec["output"], "--stats-json", str(stats_path)]
        if spec["threads"] is not None:
            command += ["--threads", str(spec["threads"])]
        if skip and not images:
            command.append("--skip-existing")
        command += spec["extra"]
        if to_render:
            returncode, timed_out, seconds, pid = _run_dlrender(spec, command, log, host, attempt,
                                                                worker, render_seconds,
                                                                process_seconds, log_path,
                                                                rerendered)
            process_seconds += seconds
            status = _describe_status(returncode, timed_out, spec["timeout"])
            log.write(f"dlbatch: {status} (ran {seconds:.3f} s)\n")
            if returncode != 0:
                for file in files.values():
                    for tmp in temporary_files(file, pid):
                        tmp.unlink(missing_ok=True)
        else:
            returncode = 0
            log.write(f"dlbatch: {status}\n")

    this_try = read_log(log_path.read_text(errors="replace"), file_to_frame)
    stats = _read_stats(stats_path)
    render_seconds += sum(float(s.get("render_seconds", 0.0)) for s in stats)
    wrote = set(this_try["wrote"])
    wrote.update(f for s in stats if (f := _frame_number(str(s.get("frame")))) is not None)
    rendered = wrote | (earlier_wrote - set(this_try["failed"]))
    skipped = {f for f in [*this_try["skipped"], *kept] if f in files and f not in rendered}
    failed = {f: why for f, why in this_try["failed"].items() if f in files}
    if returncode == 0 and not timed_out:
        # dlrender exits 0 when it has done every frame: one it neither wrote nor skipped is
        # not done, whatever the status says.
        for f in frames:
            if f not in rendered and f not in skipped and f not in failed:
                failed[f] = f"{files[f]}: neither written nor skipped by dlrender ({status})"
    # Every frame counted as done must read back whole, else it is not done (the try fails and
    # is retried); a file positively incomplete goes, so that nothing partial keeps its name.
    # Frames dlbatch skipped were read whole just now.
    unreadable = check_frames({f: files[f] for f in frames
                               if (f in rendered or f in skipped) and f not in kept},
                              images=images)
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
                     failed, render_seconds, process_seconds, log_path, error, usage_error,
                     {f: why for f, why in sorted(rerendered.items()) if f in files})
    if error and not usage_error:
        raise chunk_error(error, result)
    return result


def _run_dlrender(spec: ChunkSpec, command: list[str], log: Any, host: str, attempt: int,
                  worker: str, render_seconds: float, process_seconds: float,
                  log_path: Path, rerendered: dict[int, str]) -> tuple[int, bool, float, int]:
    """Runs ``command`` with its output in ``log``, killed with its session at the chunk's
    timeout: (its status, whether it timed out, seconds, pid). A dlrender that cannot start
    fails the try (raises the chunk's error)."""
    start = time.monotonic()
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
                                          message, False, dict(rerendered))) from None
    log.write(f"dlbatch: dlrender pid {process.pid}\n")
    timed_out = False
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
    return returncode, timed_out, time.monotonic() - start, process.pid


def _result(spec: ChunkSpec, attempt: int, host: str, worker: str, returncode: int | None,
            rendered: list[int], skipped: list[int], failed: dict[int, str],
            render_seconds: float, process_seconds: float, log: Path, error: str,
            usage_error: bool, rerendered: dict[int, str]) -> ChunkResult:
    return {"index": spec["index"], "frames": list(spec["frames"]), "attempt": attempt,
            "host": host, "worker": worker, "returncode": returncode, "rendered": rendered,
            "skipped": skipped, "failed": failed, "render_seconds": render_seconds,
            "process_seconds": process_seconds, "log": str(log), "error": error,
            "usage_error": usage_error, "rerendered": rerendered}
