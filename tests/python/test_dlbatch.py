"""End-to-end tests of dlbatch: the real dlrender on real Dask clusters (an embedded
LocalCluster; a `dask scheduler` and `dask worker` on loopback), tiny renders of
scenes/cornell2_anim.json, images read back with OpenImageIO (dlbatch.images).

dlbatch runs as `python -m dlbatch` in a session of its own, so that a test that times out can
kill it with its workers. Starting a LocalCluster costs ~3 s, so the tests share renders where
they can; the whole file takes about a minute on two cores.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from importlib.metadata import entry_points
from io import StringIO
from pathlib import Path

import numpy as np
import psutil
import pytest

from dlbatch.chunk import expand_pattern, read_log
from dlbatch.frames import format_frames, parse_frames
from dlbatch.images import read_image
from dlbatch.job import ChunkOutcome, Progress, make_chunks

from cli_checks import run_dlbatch

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENE = REPO_ROOT / "scenes" / "cornell2_anim.json"
TINY = ["--resolution", "16x16", "--spp", "1"]


# ------------------------------------------------------------------------------------------------
# Running dlbatch and reading its results


def render_args(dlrender: Path, output: Path, frames: str, *options, extra=TINY) -> list:
    return ["render", SCENE, "--frames", frames, "-o", output, "--dlrender", dlrender,
            *options, "--", *extra]


def summary(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if re.match(r"dlbatch: \d+ frames: ", line)]
    assert len(lines) == 1, f"no summary line in:\n{stderr}"
    return lines[0]


def check_images(paths: list[Path], width: int, height: int) -> None:
    """Every file is a complete image of width x height: OpenImageIO decodes all its pixels,
    and they are finite."""
    for path in paths:
        image = read_image(path, metadata=False)
        assert (image.width, image.height, image.channels) == (width, height, 3), path
        assert np.isfinite(image.pixels).all(), f"{path}: NaN or infinite pixels"


def frame_files(folder: Path, frames: list[int]) -> list[Path]:
    return [folder / f"shot.{f:04d}.exr" for f in frames]


def job_log_dir(output_folder: Path) -> Path:
    runs = sorted((output_folder / "logs").glob("shot-*"))
    assert len(runs) >= 1, f"no job log folder in {output_folder / 'logs'}"
    return runs[-1]


def leftovers(folder: Path) -> list[str]:
    """Files in the output folder other than the frames and the log folder."""
    return sorted(p.name for p in folder.iterdir()
                  if not re.fullmatch(r"shot\.\d{4}\.exr", p.name) and p.name != "logs")


# ------------------------------------------------------------------------------------------------
# Pieces


def test_console_script_entry_point():
    (script,) = entry_points(group="console_scripts", name="dlbatch")
    assert script.value == "dlbatch.cli:main"


@pytest.mark.parametrize("spec", ["1-240", "1-48x4", "1,5,10-20", "7", "-3-2", "10-12,1-3",
                                  "1,3,4,6,8,10", "1-10x3,11,100-104x2"])
def test_format_frames_round_trips(spec):
    frames = parse_frames(spec)
    assert parse_frames(format_frames(frames)) == frames
    for chunk in make_chunks(frames, 4):
        assert parse_frames(format_frames(chunk)) == chunk


def test_format_frames_is_short():
    assert format_frames(list(range(1, 241))) == "1-240"
    assert format_frames([1, 5, 9, 13]) == "1-13x4"
    assert format_frames([3, 1, 2]) == "3,1-2"


def test_make_chunks():
    assert make_chunks([1, 2, 3, 4, 5], 2) == [[1, 2], [3, 4], [5]]
    assert make_chunks([1, 2], 8) == [[1, 2]]


def test_expand_pattern_matches_dlrender():
    assert expand_pattern("out/shot.####.exr", 7) == "out/shot.0007.exr"
    assert expand_pattern("out/shot.%04d.exr", 12345) == "out/shot.12345.exr"
    assert expand_pattern("shot.##.exr", -3) == "shot.-03.exr"
    assert expand_pattern("shot.%d.exr", 5) == "shot.5.exr"


def test_read_log():
    text = ("dlbatch: dlrender pid 42\n"
            "dlrender: frame 1: /o/s.0001.exr exists, skipped\n"
            "dlrender: wrote /o/s.0002.exr: 16x16, 1 spp, 0.00 s, 447 rays (1e+06 rays/s)\n"
            "dlrender: error: frame 3: /o/s.0003.exr: cannot write image: disk full\n"
            "dlbatch: dlrender exited with status 1 (ran 0.750 s)\n")
    log = read_log(text, {"/o/s.0001.exr": 1, "/o/s.0002.exr": 2, "/o/s.0003.exr": 3})
    assert log["skipped"] == [1] and log["wrote"] == [2] and log["pids"] == [42]
    assert log["failed"] == {3: "/o/s.0003.exr: cannot write image: disk full"}
    assert log["seconds"] == pytest.approx(0.75)


def test_progress_bar_on_a_terminal():
    class Terminal(StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    progress = Progress(total_frames=4, total_chunks=2, stream=stream)
    assert progress.bar is not None
    progress.chunk(ChunkOutcome(index=0, frames=[1, 2], rendered=[1, 2], tries=1))
    progress.chunk(ChunkOutcome(index=1, frames=[3, 4], tries=2, error="frame 3: disk full"))
    progress.close()
    text = stream.getvalue()
    assert "4/4" in text and "frame" in text
    assert "frames 3-4 FAILED, 2 tries: frame 3: disk full" in text


# ------------------------------------------------------------------------------------------------
# Refused command lines: one message, exit status 2, nothing started


@pytest.mark.parametrize("spec", ["1-", "10-1", "1:10", "a-b", "1-10x0", "1,,2", ""])
def test_malformed_frame_ranges_are_refused(dlrender, tmp_path, spec):
    out = tmp_path / "out"
    result = run_dlbatch(*render_args(dlrender, out / "shot.####.exr", spec), timeout=30)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("dlbatch: error: --frames: frame range"), lines[0]
    assert result.stdout == ""
    assert not out.exists()


@pytest.mark.parametrize("options, extra, message", [
    ([], ["--threads", "4"], "dlrender flag --threads after '--' is set by dlbatch"),
    ([], ["-o", "x.exr"], "dlrender flag -o after '--' is set by dlbatch"),
    ([], ["--quiet"], "dlrender flag --quiet after '--' is set by dlbatch"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], [], "--workers is for the LocalCluster"),
    (["--queue", "q"], [], "--queue: only with --slurm or --pbs"),
    (["--slurm", "--cores", "2", "--print-job-script"], [], "--slurm needs --memory"),
    (["--timeout", "0"], [], "is not a positive number of seconds"),
])
def test_other_usage_errors(dlrender, tmp_path, options, extra, message):
    result = run_dlbatch(*render_args(dlrender, tmp_path / "shot.####.exr", "1-4", *options,
                                      extra=extra), timeout=30)
    assert result.returncode == 2, result.stderr
    assert message in result.stderr


def test_single_frame_output_needs_no_pattern_but_ranges_do(dlrender, tmp_path):
    result = run_dlbatch(*render_args(dlrender, tmp_path / "shot.exr", "1-4"), timeout=30)
    assert result.returncode == 2
    assert "has no frame number" in result.stderr and len(result.stderr.splitlines()) == 1


# ------------------------------------------------------------------------------------------------
# A job on the embedded LocalCluster, and its re-run


FRAMES = "1-11x2"  # 6 frames in 3 chunks of 2


@pytest.fixture(scope="module")
def rendered(dlrender, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("rendered")
    result = run_dlbatch(*render_args(dlrender, out / "shot.####.exr", FRAMES, "--chunk", "2",
                                      "--workers", "2"))
    return out, result


def test_every_frame_rendered_and_readable(rendered):
    out, result = rendered
    assert result.returncode == 0, result.stderr
    frames = parse_frames(FRAMES)
    check_images(frame_files(out, frames), 16, 16)
    assert leftovers(out) == []
    assert "6 frames: 6 rendered, 0 skipped, 0 failed, 0 retried" in summary(result.stderr)
    assert "frames/hour" in summary(result.stderr)
    # One progress line per chunk, as each one finishes.
    chunk_lines = re.findall(r"^dlbatch: \[(\d)/3\] frames (\S+) done", result.stderr, re.M)
    assert sorted(n for n, _ in chunk_lines) == ["1", "2", "3"], result.stderr
    assert sorted(f for _, f in chunk_lines) == ["1,3", "5,7", "9,11"]
    # Each chunk's dlrender output is in a log of its own, beside the output.
    logs = job_log_dir(out)
    assert sorted(p.name for p in logs.glob("*.log")) == [
        "chunk001.0001-0003.try1.log", "chunk002.0005-0007.try1.log",
        "chunk003.0009-0011.try1.log"]
    assert "dlrender: wrote" in (logs / "chunk002.0005-0007.try1.log").read_text()
    report = json.loads((logs / "summary.json").read_text())
    assert report["rendered"] == 6 and report["missing"] == []
    assert report["render_seconds"] > 0


def test_rerun_renders_nothing(rendered, dlrender):
    out, first = rendered
    assert first.returncode == 0, first.stderr
    files = frame_files(out, parse_frames(FRAMES))
    before = {p: p.stat().st_mtime_ns for p in files}
    result = run_dlbatch(*render_args(dlrender, out / "shot.####.exr", FRAMES, "--chunk", "3",
                                      "--workers", "1", "--skip-existing"))
    assert result.returncode == 0, result.stderr
    assert "6 frames: 0 rendered, 6 skipped, 0 failed" in summary(result.stderr)
    assert {p: p.stat().st_mtime_ns for p in files} == before
    assert "wrote" not in "".join(p.read_text() for p in job_log_dir(out).glob("*.log"))


# ------------------------------------------------------------------------------------------------
# Faults


def test_worker_killed_mid_chunk(dlrender, tmp_path):
    """SIGKILL to the worker process while its dlrender is between frames 1 and 6 of a chunk:
    dlrender dies with it, nothing partial is left, the death is said on the console, Dask
    reschedules the chunk on the worker the nanny restarts, and the retry keeps frame 1 (what
    the run writes) and renders the rest."""
    out = tmp_path / "out"
    # 6 frames of ~0.4 s at 48 spp on 2 threads: the kill lands well inside the chunk.
    args = render_args(dlrender, out / "shot.####.exr", "1-6", "--chunk", "6", "--workers", "1",
                       "--retries", "1", extra=["--spp", "48"])
    process = subprocess.Popen([sys.executable, "-m", "dlbatch", *map(str, args)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        victim = renderer = None
        while victim is None and time.monotonic() < deadline and process.poll() is None:
            logs = list(out.glob("logs/shot-*/chunk001.0001-0006.try1.log"))
            if logs and "dlrender: wrote" in logs[0].read_text():
                renderer = next(p for p in psutil.Process(process.pid).children(recursive=True)
                                if p.name() == "dlrender")
                victim = renderer.parent()  # the Dask worker process, forked by
                # multiprocessing's forkserver, a child of dlbatch (cluster.py says why)
                assert victim.parent().parent().pid == process.pid
                victim.send_signal(signal.SIGKILL)
            time.sleep(0.01)
        assert victim is not None, "dlrender never wrote frame 1"
        renderer.wait(timeout=10)  # dlrender died with its worker (PR_SET_PDEATHSIG)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 0, stderr
    check_images(frame_files(out, list(range(1, 7))), 64, 64)
    assert leftovers(out) == [], "a partial or temporary file was left"
    assert "6 frames: 6 rendered, 0 skipped, 0 failed, 1 retried" in summary(stderr)
    logs = job_log_dir(out)
    killed = (logs / "chunk001.0001-0006.try1.log").read_text()
    retry = (logs / "chunk001.0001-0006.try2.log").read_text()
    assert "shot.0006.exr" not in killed and "exited" not in killed, killed
    assert "try 1 did not finish" in retry
    assert re.search(r"^dlbatch: frame 1: \S+shot.0001.exr is what this run writes, skipped$",
                     retry, re.M), retry
    assert "--frames 2-6 " in retry, retry
    # The death was said when the scheduler saw it, before the retry's outcome.
    lines = stderr.splitlines()
    death = [i for i, line in enumerate(lines) if re.fullmatch(
        r"dlbatch: worker \S+ died or was lost while rendering frames 1-6: that try is lost; "
        r"the chunk is tried again if it has tries left", line)]
    done = [i for i, line in enumerate(lines) if "[1/1] frames 1-6 done" in line]
    assert len(death) == 1 and len(done) == 1 and death[0] < done[0], stderr


def test_port_8787_taken(dlrender, tmp_path):
    """Another Dask (or dlbatch) on the machine holds port 8787, where a scheduler serves its
    HTTP routes by default: dlbatch's LocalCluster takes a free port, and says nothing of it."""
    import socket

    holder = socket.socket()
    holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        holder.bind(("", 8787))
        holder.listen()
    except OSError:
        pass  # taken already: by someone else, which is the case under test
    try:
        result = run_dlbatch(*render_args(dlrender, tmp_path / "shot.####.exr", "1-2",
                                          "--workers", "1"))
    finally:
        holder.close()
    assert result.returncode == 0, result.stderr
    assert all(line.startswith("dlbatch: ") for line in result.stderr.splitlines()), \
        result.stderr


def test_unwritable_frame_fails_naming_it(dlrender, tmp_path):
    out = tmp_path / "out"
    (out / "shot.0003.exr").mkdir(parents=True)  # a folder where frame 3 goes
    result = run_dlbatch(*render_args(dlrender, out / "shot.####.exr", "1-4", "--chunk", "2",
                                      "--workers", "2", "--retries", "1"))
    assert result.returncode == 1, result.stderr
    assert "4 frames: 3 rendered, 0 skipped, 1 failed, 1 retried" in summary(result.stderr)
    assert "dlbatch: error: missing frames (1 of 4): 3\n" in result.stderr
    assert re.search(r"^dlbatch: error: frames 3-4: frame 3: \S*shot\.0003\.exr: .*Is a directory",
                     result.stderr, re.M), result.stderr
    check_images(frame_files(out, [1, 2, 4]), 16, 16)
    assert leftovers(out) == []
    assert (out / "shot.0003.exr").is_dir()


def test_hung_dlrender_is_killed_after_the_timeout(dlrender, tmp_path):
    """A dlrender stand-in that hangs on its first run: killed at --timeout, the retry renders."""
    hang = tmp_path / "hanging-dlrender"
    pid_file = tmp_path / "hung.pid"
    hang.write_text(f"#!/bin/sh\n"
                    f"if [ ! -e {pid_file} ]; then echo $$ > {pid_file}; exec sleep 60; fi\n"
                    f"exec {dlrender} \"$@\"\n")
    hang.chmod(0o755)
    out = tmp_path / "out"
    started = time.monotonic()
    # The timeout leaves the real dlrender of the retry ample time even in a sanitizer build.
    result = run_dlbatch(*render_args(hang, out / "shot.####.exr", "1-2", "--workers", "1",
                                      "--timeout", "8"))
    assert result.returncode == 0, result.stderr
    assert time.monotonic() - started < 50
    assert "2 frames: 2 rendered, 0 skipped, 0 failed, 1 retried" in summary(result.stderr)
    check_images(frame_files(out, [1, 2]), 16, 16)
    hung = (job_log_dir(out) / "chunk001.0001-0002.try1.log").read_text()
    assert "still running at the 8 s timeout" in hung, hung
    assert not psutil.pid_exists(int(pid_file.read_text())), "the hung process is still there"


# ------------------------------------------------------------------------------------------------
# A running scheduler: `dask scheduler` and `dask worker` on loopback


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory) -> Iterator[str]:
    """The address of a `dask scheduler` on 127.0.0.1 (a port the system picks) with one
    `dask worker` of one thread that cannot import dlbatch: the chunk code must travel with the
    tasks. Both are always stopped."""
    folder = tmp_path_factory.mktemp("scheduler")
    scheduler_file = folder / "scheduler.json"
    bin_dir = Path(sys.executable).parent
    processes: list[subprocess.Popen] = []
    try:
        with open(folder / "scheduler.log", "w") as log:
            processes.append(subprocess.Popen(
                [bin_dir / "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
                 # Its HTTP routes on a free port too: 8787 may be another Dask's.
                 "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                 "--scheduler-file", scheduler_file],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        deadline = time.monotonic() + 30
        while not scheduler_file.exists() and time.monotonic() < deadline:
            assert processes[0].poll() is None, (folder / "scheduler.log").read_text()
            time.sleep(0.05)
        time.sleep(0.1)  # the file is written in one go, but let it land
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = ("import sys; sys.modules['dlbatch'] = None; "
                  "from distributed.cli.dask_worker import main; main()")
        with open(folder / "worker.log", "w") as log:
            processes.append(subprocess.Popen(
                [sys.executable, "-c", worker, "--scheduler-file", scheduler_file,
                 "--nthreads", "1", "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        yield address
    finally:
        for process in reversed(processes):
            _stop(process)


def test_running_scheduler(scheduler, dlrender, tmp_path):
    out = tmp_path / "out"
    result = run_dlbatch(*render_args(dlrender, out / "shot.####.exr", "1-4", "--chunk", "2",
                                      "--scheduler", scheduler))
    assert result.returncode == 0, result.stderr
    assert f"the scheduler at {scheduler}" in result.stderr
    assert "4 frames: 4 rendered, 0 skipped, 0 failed, 0 retried" in summary(result.stderr)
    assert re.search(r"done on tcp://127\.0\.0\.1:\d+", result.stderr)
    check_images(frame_files(out, [1, 2, 3, 4]), 16, 16)


def test_dlrender_refusing_its_flags_stops_the_job(scheduler, dlrender, tmp_path):
    """A usage error of dlrender (exit 2) is not retried: every chunk would fail alike."""
    out = tmp_path / "out"
    result = run_dlbatch(*render_args(dlrender, out / "shot.####.exr", "1-8", "--chunk", "2",
                                      "--scheduler", scheduler, extra=["--spp", "many"]))
    assert result.returncode == 2, result.stderr
    assert "--spp: 'many' is not a decimal number" in result.stderr
    assert "missing frames (8 of 8): 1-8" in result.stderr
    assert "0 retried" in summary(result.stderr)
    assert len(list(job_log_dir(out).glob("*.log"))) == 1  # one try of one chunk


# ------------------------------------------------------------------------------------------------
# SLURM and PBS: the job scripts dask-jobqueue would submit


@pytest.mark.parametrize("system, extra, expected", [
    ("slurm", "--exclusive", ["#SBATCH -J dlbatch", "#SBATCH -p renderq", "#SBATCH -A lighting",
               "#SBATCH --cpus-per-task=6", "#SBATCH --mem=12G", "#SBATCH -t 02:30:00",
               "#SBATCH --exclusive"]),
    ("pbs", "-m abe", ["#PBS -N dlbatch", "#PBS -q renderq", "#PBS -A lighting",
             "#PBS -l select=1:ncpus=6:mem=12GB", "#PBS -l walltime=02:30:00",
             "#PBS -m abe"]),
])
def test_job_scripts(dlrender, tmp_path, system, extra, expected):
    result = run_dlbatch(*render_args(
        dlrender, tmp_path / "out" / "shot.####.exr", "1-240", f"--{system}", "--queue",
        "renderq", "--account", "lighting", "--cores", "6", "--memory", "12GiB", "--walltime",
        "02:30:00", f"--job-extra={extra}", "--print-job-script"), timeout=60)
    assert result.returncode == 0, result.stderr
    script = result.stdout
    for line in expected:
        assert line in script.splitlines(), f"{line!r} not in:\n{script}"
    # One worker per job, under a nanny, offering one dlrender slot with all the job's cores.
    (worker,) = [line for line in script.splitlines() if "distributed.cli.dask_worker" in line]
    assert "--nthreads 6" in worker and "--nanny" in worker
    assert "--resources dlrender=1" in worker
    assert not list((tmp_path / "out").glob("*.exr"))


def test_dlrender_found_without_a_flag(dlrender, tmp_path):
    """Issue 13: with no --dlrender, dlbatch takes $DLRENDER, else dlrender on PATH, else the one
    of the checkout's build tree, so that the README's commands run as written; a $DLRENDER that
    is not an executable is refused, naming the variable."""
    env = {k: v for k, v in os.environ.items() if k != "DLRENDER"}
    env["PATH"] = "/usr/bin:/bin"  # no dlrender on it
    args = ["render", SCENE, "--frames", "1", "-o", tmp_path / "a" / "s.####.exr", "--workers", "1",
            "--", *TINY]
    built = Path(__file__).resolve().parents[2] / "build" / "release" / "tools" / "dlrender"
    if built.is_file():
        result = subprocess.run([sys.executable, "-m", "dlbatch", *map(str, args)], env=env,
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr
        assert (tmp_path / "a" / "s.0001.exr").is_file()
    env["DLRENDER"] = str(dlrender)
    args[5] = tmp_path / "b" / "s.####.exr"
    result = subprocess.run([sys.executable, "-m", "dlbatch", *map(str, args)], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "b" / "s.0001.exr").is_file()
    env["DLRENDER"] = str(tmp_path)
    result = subprocess.run([sys.executable, "-m", "dlbatch", *map(str, args)], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "$DLRENDER" in result.stderr, result.stderr
