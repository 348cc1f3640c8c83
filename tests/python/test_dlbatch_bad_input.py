"""dlbatch given bad input, one category per table row: it never shows a traceback, never hangs,
and never believes a dlrender that says it is done.

* refusals (frame ranges, -o, --log-dir, scenes, schedulers, flags): exactly one
  "dlbatch: error:" line naming what is wrong, the documented exit status, nothing created;
* dlrender stand-ins that exit 0 without writing, or write truncated frames: the chunk fails
  and is retried, exit 1 with the frames listed, no partial file left under a frame's name;
* Ctrl-C (SIGINT to dlbatch's process group, as a terminal sends it) during the cluster's start
  and in the middle of a chunk: one line "dlbatch: interrupted", exit 130, nothing left running.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from cli_checks import error_line, files_in
from test_dlbatch import SCENE, TINY, check_images, frame_files, run_dlbatch, summary


def render(dlrender, output, frames="1-2", *options, scene=SCENE):
    return ["render", scene, "--frames", frames, "-o", output, "--dlrender", dlrender,
            *options, "--", *TINY]


def closed_port() -> int:
    """A loopback port nothing listens on (the system picked it free a moment ago)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def script(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text)
    path.chmod(0o755)
    return path


def no_traceback(result: subprocess.CompletedProcess) -> None:
    assert "Traceback" not in result.stderr and "Exception" not in result.stderr, result.stderr


# ------------------------------------------------------------------------------------------------
# Refusals: one line, nothing started, nothing created


def _fifo(tmp: Path) -> Path:
    os.mkfifo(tmp / "scene.json")
    return tmp / "scene.json"


def _file(tmp: Path) -> Path:
    (tmp / "a-file").write_text("not a folder")
    return tmp / "a-file"


# (name, arguments from (dlrender, tmp folder), exit status, words of the error line)
REFUSALS = [
    ("frames 10^9", lambda d, t: render(d, t / "o" / "shot.####.exr", "1-1000000000"), 2,
     ["--frames", "has more than 1000000 frames"]),
    ("frames 10^6 twice", lambda d, t: render(d, t / "o" / "s.####.exr", "1-600000,1-600000"),
     2, ["--frames", "more than 1000000 frames"]),
    ("frame past int32", lambda d, t: render(d, t / "o" / "shot.####.exr", "2147483648"), 2,
     ["--frames", "outside the frames -2147483648 to 2147483647"]),
    ("frame of 5000 digits", lambda d, t: render(d, t / "o" / "s.####.exr", "1-" + "9" * 5000),
     2, ["--frames", "more than 20 digits"]),
    ("-o width 4e9", lambda d, t: render(d, t / "o" / "o.%4000000000d.exr"), 2,
     ["-o", "padded to more than 32 digits"]),
    ("-o width 1e21", lambda d, t: render(d, t / "o" / "o.%999999999999999999999d.exr"), 2,
     ["-o", "padded to more than 32 digits"]),
    ("-o 33 #", lambda d, t: render(d, t / "o" / ("o." + "#" * 33 + ".exr")), 2,
     ["-o", "padded to more than 32 digits"]),
    ("-o folder under /proc", lambda d, t: render(d, "/proc/dlbatch-test/shot.####.exr"), 2,
     ["-o", "cannot create the folder /proc/dlbatch-test"]),
    ("-o in /proc", lambda d, t: render(d, "/proc/shot.####.exr"), 2,
     ["-o", "cannot write in the folder /proc"]),
    ("-o folder is a file", lambda d, t: render(d, _file(t) / "shot.####.exr"), 2,
     ["-o", "a-file is not a folder"]),
    ("-o folder under a file", lambda d, t: render(d, _file(t) / "sub" / "shot.####.exr"), 2,
     ["-o", "cannot create the folder", "Not a directory"]),
    ("--log-dir under /proc", lambda d, t: render(d, t / "o" / "shot.####.exr", "1-2",
                                                  "--log-dir", "/proc/dlbatch-logs"), 2,
     ["--log-dir", "/proc/dlbatch-logs"]),
    ("scene is a directory", lambda d, t: render(d, t / "o" / "s.####.exr", scene=t), 2,
     ["scene", "is a directory"]),
    ("scene missing", lambda d, t: render(d, t / "o" / "s.####.exr", scene=t / "no.json"), 2,
     ["scene", "no.json does not exist"]),
    ("scene is a FIFO", lambda d, t: render(d, t / "o" / "s.####.exr", scene=_fifo(t)), 2,
     ["scene", "is not a regular file"]),
    ("fit scene is a directory", lambda d, t: ["fit", t, "--frames", "1", "-o", t / "p.json",
                                               "--dlrender", d], 2, ["scene", "is a directory"]),
    ("fit -o under /proc", lambda d, t: ["fit", SCENE, "--frames", "1", "-o",
                                         "/proc/dlbatch-test/p.json", "--dlrender", d], 2,
     ["-o", "cannot create the folder /proc/dlbatch-test"]),
    ("--connect-timeout 0", lambda d, t: render(d, t / "o" / "s.####.exr", "1-2", "--scheduler",
                                                "tcp://127.0.0.1:1", "--connect-timeout", "0"),
     2, ["--connect-timeout", "not a positive number of seconds"]),
    ("--connect-timeout alone", lambda d, t: render(d, t / "o" / "s.####.exr", "1-2",
                                                    "--connect-timeout", "1"), 2,
     ["--connect-timeout", "only with --scheduler"]),
    ("--chunk x", lambda d, t: render(d, t / "o" / "s.####.exr", "1-2", "--chunk", "x"), 2,
     ["--chunk", "'x' is not a whole number"]),
    ("unknown flag", lambda d, t: render(d, t / "o" / "s.####.exr", "1-2", "--bogus"), 2,
     ["unrecognized arguments: --bogus"]),
]


@pytest.mark.parametrize("make_args, exit_code, words",
                         [row[1:] for row in REFUSALS], ids=[row[0] for row in REFUSALS])
def test_refused(dlrender, tmp_path, make_args, exit_code, words):
    args = make_args(dlrender, tmp_path)
    before = files_in(tmp_path)
    result = run_dlbatch(*args, timeout=30)
    error_line(result, *words, exit_code=exit_code, program="dlbatch")
    no_traceback(result)
    assert files_in(tmp_path) == before, "a refusal created files"


def test_a_huge_echo_is_one_short_line(dlrender, tmp_path):
    """A scene path of 5,000 characters with a newline in it (issue 15, item 10): one line, the
    echo cut and the newline escaped, the reason still at its end."""
    scene = tmp_path / ("s" * 5000 + "\nx.json")
    result = run_dlbatch(*render(dlrender, tmp_path / "o" / "s.####.exr", scene=scene), timeout=30)
    line = error_line(result, "scene", "File name too long", exit_code=2, program="dlbatch")
    assert len(line) < 600 and "..." in line, line
    no_traceback(result)


def regular_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if not p.is_dir())


@pytest.mark.parametrize("address, exit_code, words", [
    ("bogus://127.0.0.1:1", 2, ["unknown address scheme 'bogus'"]),
    # Nothing listens there: reported within --connect-timeout 1 (it was a fixed 20 s).
    ("tcp://127.0.0.1:PORT", 1, ["cannot start or reach the cluster", "after 1 s"]),
], ids=["unknown scheme", "nothing listening"])
def test_unreachable_scheduler(dlrender, tmp_path, address, exit_code, words):
    """One line, no traceback, in well under the 15 s bound (which leaves room for Python and
    Dask to import); the -o and log folders exist by then (checked before connecting), but no
    file in them."""
    address = address.replace("PORT", str(closed_port()))
    started = time.monotonic()
    result = run_dlbatch(*render(dlrender, tmp_path / "o" / "s.####.exr", "1-2", "--scheduler",
                                 address, "--connect-timeout", "1"), timeout=60)
    assert time.monotonic() - started < 15, "not reported within the bound"
    error_line(result, *words, exit_code=exit_code, program="dlbatch")
    no_traceback(result)
    assert regular_files(tmp_path) == []


# ------------------------------------------------------------------------------------------------
# dlrender saying it is done when it is not


def silent_dlrender(tmp: Path, real: Path) -> Path:
    return script(tmp, "silent-dlrender", "#!/bin/sh\nexit 0\n")


def truncating_dlrender(tmp: Path, real: Path, once: bool = False) -> Path:
    """The real dlrender, then every frame it says it wrote cut to half its size (on its first
    run only, with ``once``), and its status passed on."""
    marker = tmp / "truncated-once"
    return script(tmp, "truncating-dlrender", f"""#!{sys.executable}
import os, re, subprocess, sys
run = subprocess.run([{str(real)!r}, *sys.argv[1:]], stderr=subprocess.PIPE, text=True)
sys.stderr.write(run.stderr)
if not {once!r} or not os.path.exists({str(marker)!r}):
    open({str(marker)!r}, "w").close()
    for file in re.findall(r"^dlrender: wrote (.+?): \\d+x\\d+, ", run.stderr, re.M):
        os.truncate(file, os.path.getsize(file) // 2)
sys.exit(run.returncode)
""")


@pytest.mark.parametrize("fake, ext, why", [
    (silent_dlrender, "exr", "neither written nor skipped by dlrender (dlrender exited with "
                             "status 0)"),
    # OpenImageIO's words follow ("Some scanline chunks were missing or corrupted").
    (truncating_dlrender, "exr", "shot.0001.exr: not a complete image: "),
    # Cut in half, a PNG loses its IEND chunk first: dlbatch says so before decoding it.
    (truncating_dlrender, "png", "not a complete image (it ends early) (removed)"),
], ids=["exits 0 without writing", "truncates its EXRs", "truncates its PNGs"])
def test_dlrender_not_done_is_a_failure(dlrender, tmp_path, fake, ext, why):
    """Never "skipped" or "rendered": each try fails, is retried (--retries 1), and the job
    exits 1 with both frames missing; a truncated frame is removed, not left under its name."""
    out = tmp_path / "out"
    result = run_dlbatch(*render(fake(tmp_path, dlrender), out / f"shot.####.{ext}", "1-2",
                                 "--workers", "1", "--retries", "1"))
    no_traceback(result)
    assert result.returncode == 1, result.stderr
    assert "2 frames: 0 rendered, 0 skipped, 2 failed, 1 retried" in summary(result.stderr)
    assert "dlbatch: error: missing frames (2 of 2): 1-2\n" in result.stderr
    assert why in result.stderr
    assert files_in(out) == ["logs"], "a frame file was left"
    logs = sorted(out.glob("logs/shot-*/chunk001.*.try*.log"))
    assert [p.name[-8:] for p in logs] == ["try1.log", "try2.log"]
    # Nothing whole was left to skip: the retry renders both frames again.
    assert "--frames 1-2 " in logs[1].read_text() and "--skip-existing" not in logs[1].read_text()


def test_truncated_frames_are_rendered_again(dlrender, tmp_path):
    """Frames truncated on the first try: the retry renders them again, whole."""
    out = tmp_path / "out"
    result = run_dlbatch(*render(truncating_dlrender(tmp_path, dlrender, once=True),
                                 out / "shot.####.exr", "1-2", "--workers", "1"))
    assert result.returncode == 0, result.stderr
    assert "2 frames: 2 rendered, 0 skipped, 0 failed, 1 retried" in summary(result.stderr)
    check_images(frame_files(out, [1, 2]), 16, 16)
    first = next(out.glob("logs/shot-*/chunk001.0001-0002.try1.log")).read_text()
    assert "dlbatch: frame 1: " in first and "not a complete image" in first, first
    assert "(removed)" in first


@pytest.mark.parametrize("cut", ["half", "last 12 bytes"])
@pytest.mark.parametrize("ext", ["exr", "png"])
def test_check_frames_reads_every_pixel(dlrender, tmp_path, ext, cut):
    """check_frames refuses a truncated image, even one cut only in its PNG IEND chunk (whose
    pixels OpenImageIO still reads), and passes the whole one; a missing frame is not there."""
    from dlbatch.chunk import check_frames

    whole = tmp_path / f"whole.{ext}"
    subprocess.run([dlrender, SCENE, "-o", whole, *TINY], check=True, capture_output=True)
    data = whole.read_bytes()
    cut_file = tmp_path / f"cut.{ext}"
    cut_file.write_bytes(data[: len(data) // 2] if cut == "half" else data[:-12])
    bad = check_frames({1: str(whole), 2: str(cut_file), 3: str(tmp_path / f"no.{ext}")},
                       images=True)
    assert sorted(bad) == [2, 3], bad
    assert bad[2][1] is True and "not a complete image" in bad[2][0]
    assert bad[3] == (f"{tmp_path / f'no.{ext}'}: not there", False)


# ------------------------------------------------------------------------------------------------
# Ctrl-C


def _session_alive(session: int) -> list[str]:
    alive = []
    for p in psutil.process_iter(["pid", "status", "cmdline"]):
        try:
            if os.getsid(p.pid) == session and p.info["status"] != psutil.STATUS_ZOMBIE:
                alive.append(" ".join(p.info["cmdline"] or []))
        except (ProcessLookupError, psutil.Error):
            pass
    return alive


def _inherited_sigint(disposition: signal.Handlers):
    """A preexec_fn starting dlbatch with SIGINT at `disposition`, whatever pytest's own is (a
    test runner, or a shell's background job, may have started pytest with SIGINT ignored)."""
    return lambda: signal.signal(signal.SIGINT, disposition)


@pytest.mark.parametrize("inherited", [signal.SIG_DFL, signal.SIG_IGN], ids=["default", "ignored"])
@pytest.mark.parametrize("when", ["cluster starting", "mid-chunk"])
def test_ctrl_c(tmp_path, when, inherited):
    """SIGINT to the whole process group, as a terminal's Ctrl-C: one line, exit 130, the
    LocalCluster and the (slow) dlrender gone, no traceback from dlbatch or its workers. Also
    when dlbatch was started with SIGINT ignored (cli.py says why it acts on it then too)."""
    pid_file = tmp_path / "dlrender.pid"
    slow = script(tmp_path, "slow-dlrender", f"#!/bin/sh\necho $$ > {pid_file}\nexec sleep 60\n")
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "dlbatch", *map(str, render(slow, out / "s.####.exr", "1-2",
                                                           "--workers", "1"))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=_inherited_sigint(inherited))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and process.poll() is None:
            if when == "mid-chunk" and pid_file.exists() and pid_file.read_text().strip():
                break
            if when == "cluster starting" and any("forkserver" in c for c in
                                                  _session_alive(process.pid)):
                break
            time.sleep(0.01)
        assert process.poll() is None, process.communicate()
        os.killpg(process.pid, signal.SIGINT)
        stdout, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr, stderr
    lines = stderr.splitlines()
    assert lines[-1] == "dlbatch: interrupted", stderr
    assert [line for line in lines if not line.startswith("dlbatch: 2 frames (1-2)")] == \
        ["dlbatch: interrupted"], stderr
    deadline = time.monotonic() + 15
    while _session_alive(process.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _session_alive(process.pid) == [], "the cluster's processes outlived dlbatch"
    if when == "mid-chunk":
        dlrender_pid = int(pid_file.read_text())
        while psutil.pid_exists(dlrender_pid) and time.monotonic() < deadline:
            if psutil.Process(dlrender_pid).status() == psutil.STATUS_ZOMBIE:
                break
            time.sleep(0.1)
        assert not psutil.pid_exists(dlrender_pid) or \
            psutil.Process(dlrender_pid).status() == psutil.STATUS_ZOMBIE, "dlrender still runs"
    assert [p for p in files_in(out) if p != "logs"] == [] if out.exists() else True
