"""Bad command lines, outputs that cannot be written, full disks and signals, for dlrender and
dlfit, table-driven. Every case checks the same promises: no death by a signal (other than the
exit statuses 130/143 a signal asks for), no hang (every run has a timeout), exit 1 or 2 with
exactly one "TOOL: error:" line naming the flag or file, and nothing partial left in the output
folder (no temporary ".NAME.tmp-PID-N.EXT", no truncated file)."""

from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest

from cli_checks import error_line, files_in
from conftest import tiny_scene_description
from oiio_images import read_image

REPO_ROOT = Path(__file__).resolve().parents[2]
TIMEOUT = 60  # a hang bound, generous on a loaded machine: none of these runs takes a second

# The bounds the tools document (tools/dlrender/frame_range.h, README).
MAX_FRAMES = 1_000_000
MAX_FRAME_WIDTH = 32


def run(*args, timeout: float = TIMEOUT, preexec_fn=None) -> subprocess.CompletedProcess:
    result = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                            preexec_fn=preexec_fn)
    assert result.returncode >= 0, f"killed by signal {-result.returncode}: {result.stderr!r}"
    return result


def leftovers(folder: Path, keep: set[str] = frozenset()) -> list[str]:
    """What a refused or failed run left in `folder`, besides `keep`."""
    return [name for name in files_in(folder) if name not in keep]


@dataclass
class Paths:
    """The files a case may name: a scene, an output folder, and things that are not files."""
    scene: Path
    out: Path
    fifo: Path
    folder_target: Path  # an existing folder named like an output file
    dlref: Path | None = None


@dataclass
class Case:
    id: str
    args: Callable[[Paths], list]
    exit_code: int
    names: Callable[[Paths], list] = field(default=lambda p: [])


@pytest.fixture
def paths(tmp_path: Path) -> Paths:
    scene = tmp_path / "scene" / "tiny.json"
    scene.parent.mkdir()
    scene.write_text(json.dumps(tiny_scene_description()))
    out = tmp_path / "out"
    out.mkdir()
    special = tmp_path / "special"
    special.mkdir()
    fifo = special / "fifo.json"
    os.mkfifo(fifo)
    (special / "loop.dlref").symlink_to(special / "loop.dlref")
    (out / "folder.exr").mkdir()
    return Paths(scene=scene, out=out, fifo=fifo, folder_target=out / "folder.exr")


# ------------------------------------------------------------------------------------------------
# dlrender: refused before any work (exit 2, the flag named, nothing written)

DLRENDER_REFUSALS = [
    # Frame ranges: bounded before anything is allocated for them.
    Case("frames-1e9", lambda p: [p.scene, "--frames", "1-1000000000", "-o", p.out / "f.####.exr"], 2,
         lambda p: ["--frames", str(MAX_FRAMES)]),
    Case("frames-int-range", lambda p: [p.scene, "--frames", "-2147483648-2147483647", "-o",
                                        p.out / "f.####.exr"], 2, lambda p: ["--frames", str(MAX_FRAMES)]),
    Case("frames-parts-add-up", lambda p: [p.scene, "--frames", "1-600000,1-600000", "-o",
                                           p.out / "f.####.exr"], 2, lambda p: ["--frames"]),
    Case("frames-past-int", lambda p: [p.scene, "--frames", "1-99999999999", "-o", p.out / "f.####.exr"], 2,
         lambda p: ["--frames"]),
    Case("frames-empty", lambda p: [p.scene, "--frames", "", "-o", p.out / "f.####.exr"], 2,
         lambda p: ["--frames"]),
    Case("frames-garbage", lambda p: [p.scene, "--frames", "1-x", "-o", p.out / "f.####.exr"], 2,
         lambda p: ["--frames"]),
    Case("frame-nan", lambda p: [p.scene, "--frame", "nan", "-o", p.out / "f.exr"], 2, lambda p: ["--frame"]),
    # Pattern widths: bounded, and never an exception from parsing a huge width.
    Case("width-4e9", lambda p: [p.scene, "--frames", "1-2", "-o", p.out / "o.%4000000000d.exr"], 2,
         lambda p: ["-o", str(MAX_FRAME_WIDTH)]),
    Case("width-past-ulong", lambda p: [p.scene, "--frames", "1-2", "-o",
                                        p.out / "o.%999999999999999999999d.exr"], 2, lambda p: ["-o"]),
    Case("width-one-frame", lambda p: [p.scene, "-o", p.out / "o.%999999999999999999999d.exr"], 2,
         lambda p: ["-o"]),
    Case("width-hashes", lambda p: [p.scene, "--frames", "1-2", "-o", p.out / ("o." + "#" * 33 + ".exr")], 2,
         lambda p: ["-o", str(MAX_FRAME_WIDTH)]),
    Case("width-many-hashes", lambda p: [p.scene, "--frames", "1-2", "-o",
                                         p.out / ("o." + "#" * 100000 + ".exr")], 2, lambda p: ["-o"]),
    Case("width-variance", lambda p: [p.scene, "--frames", "1-2", "-o", p.out / "o.####.exr",
                                      "--variance-out", p.out / "v.%40d.exr"], 2, lambda p: ["--variance-out"]),
    Case("width-reference", lambda p: [p.scene, "--frames", "1-2", "--reference-data",
                                       p.out / "r.%0100d.dlref"], 2, lambda p: ["--reference-data"]),
    # Numbers.
    Case("spp-0", lambda p: [p.scene, "--spp", "0", "-o", p.out / "a.exr"], 2, lambda p: ["--spp"]),
    Case("spp-huge", lambda p: [p.scene, "--spp", "1" + "0" * 40, "-o", p.out / "a.exr"], 2, lambda p: ["--spp"]),
    Case("spp-hex", lambda p: [p.scene, "--spp", "0x10", "-o", p.out / "a.exr"], 2, lambda p: ["--spp"]),
    Case("seed-2^64", lambda p: [p.scene, "--seed", str(2**64), "-o", p.out / "a.exr"], 2, lambda p: ["--seed"]),
    Case("threads", lambda p: [p.scene, "--threads", "99999", "-o", p.out / "a.exr"], 2, lambda p: ["--threads"]),
    Case("resolution-0", lambda p: [p.scene, "--resolution", "0x0", "-o", p.out / "a.exr"], 2,
         lambda p: ["--resolution"]),
    Case("resolution-huge", lambda p: [p.scene, "--resolution", "16385x16385", "-o", p.out / "a.exr"], 2,
         lambda p: ["--resolution"]),
    Case("exposure-inf", lambda p: [p.scene, "--exposure", "inf", "-o", p.out / "a.png"], 2,
         lambda p: ["--exposure"]),
    Case("fps-0", lambda p: [p.scene, "--fps", "0", "-o", p.out / "a.exr"], 2, lambda p: ["--fps"]),
    Case("unknown-flag", lambda p: [p.scene, "--bogus", "-o", p.out / "a.exr"], 2, lambda p: ["--bogus"]),
    Case("unknown-mode", lambda p: [p.scene, "--mode", "bogus", "-o", p.out / "a.exr"], 2, lambda p: ["--mode"]),
    # Outputs: folders that cannot be made or written (a missing folder is made when the file is
    # written: test_output_folders.py), /proc, things that are not regular files.
    Case("o-folder-under-a-file", lambda p: [p.scene, "-o", p.scene / "missing" / "a.exr"], 2,
         lambda p: ["-o", "is not a folder"]),
    Case("o-proc", lambda p: [p.scene, "-o", "/proc/dl-test.exr"], 2, lambda p: ["-o", "/proc"]),
    Case("o-proc-self", lambda p: [p.scene, "-o", "/proc/self/dl-test.exr"], 2, lambda p: ["-o", "/proc/self"]),
    Case("o-sys", lambda p: [p.scene, "-o", "/sys/dl-test.png"], 2, lambda p: ["-o", "/sys"]),
    Case("o-is-a-folder", lambda p: [p.scene, "-o", p.folder_target], 2,
         lambda p: ["-o", p.folder_target, "not a regular file"]),
    Case("o-pattern-proc", lambda p: [p.scene, "--frames", "1-2", "-o", "/proc/f.####.exr"], 2,
         lambda p: ["-o", "/proc"]),
    Case("variance-proc", lambda p: [p.scene, "-o", p.out / "a.exr", "--variance-out", "/proc/v.exr"], 2,
         lambda p: ["--variance-out", "/proc"]),
    Case("variance-under-a-file", lambda p: [p.scene, "-o", p.out / "a.exr", "--variance-out",
                                             p.scene / "no" / "v.exr"], 2,
         lambda p: ["--variance-out", "is not a folder"]),
    Case("reference-proc", lambda p: [p.scene, "--reference-data", "/proc/r.dlref"], 2,
         lambda p: ["--reference-data", "/proc"]),
    Case("stats-under-a-file", lambda p: [p.scene, "-o", p.out / "a.exr", "--stats-json",
                                          p.scene / "no" / "s.json"], 2,
         lambda p: ["--stats-json", "is not a folder"]),
    Case("stats-proc", lambda p: [p.scene, "-o", p.out / "a.exr", "--stats-json", "/proc/s.json"], 2,
         lambda p: ["--stats-json", "/proc"]),
    Case("stats-folder", lambda p: [p.scene, "-o", p.out / "a.exr", "--stats-json", p.out], 2,
         lambda p: ["--stats-json", "not a regular file"]),
    Case("stats-dev-null", lambda p: [p.scene, "-o", p.out / "a.exr", "--stats-json", "/dev/null"], 2,
         lambda p: ["--stats-json", "/dev/null"]),
    Case("stats-empty", lambda p: [p.scene, "-o", p.out / "a.exr", "--stats-json", ""], 2,
         lambda p: ["--stats-json"]),
    # Parameters files that are not regular files: refused without blocking on the FIFO.
    Case("alpha-fifo", lambda p: [p.scene, "--alpha", f"fitted:{p.fifo}", "-o", p.out / "a.exr"], 2,
         lambda p: ["--alpha", p.fifo, "FIFO"]),
    Case("alpha-dev-zero", lambda p: [p.scene, "--alpha", "fitted:/dev/zero", "-o", p.out / "a.exr"], 2,
         lambda p: ["--alpha", "/dev/zero"]),
    Case("alpha-folder", lambda p: [p.scene, "--alpha", f"fitted:{p.out}", "-o", p.out / "a.exr"], 2,
         lambda p: ["--alpha", "folder"]),
]


@pytest.mark.parametrize("case", DLRENDER_REFUSALS, ids=lambda c: c.id)
def test_dlrender_refuses_before_any_work(dlrender, paths, case):
    start = time.monotonic()
    result = run(dlrender, *case.args(paths), "-q")
    error_line(result, *case.names(paths), exit_code=case.exit_code)
    assert leftovers(paths.out) == ["folder.exr"], "a refused run wrote into the output folder"
    # Refused before any allocation or render: at once (the bound is for a loaded machine).
    assert time.monotonic() - start < 20


def test_a_huge_frame_range_is_echoed_cut_and_escaped(dlrender, paths):
    """A 12 KB frame range with a newline in it: one short error line, the echo cut and the
    newline escaped (issue 15, item 10)."""
    spec = "1," * 6000 + "x\ny"
    result = run(dlrender, paths.scene, "--frames", spec, "-o", paths.out / "f.####.exr", "-q")
    line = error_line(result, "--frames", exit_code=2)
    assert len(line) < 400 and "..." in line, line


# ------------------------------------------------------------------------------------------------
# dlrender: a failing frame fails alone; no exception ever aborts

def exr_complete(path: Path) -> bool:
    image = read_image(path)
    return image is not None and image.width > 0


def test_a_failing_frame_fails_alone(dlrender, paths):
    """--frames 1-3 with frame 2's file unwritable (a folder in its place): frames 1 and 3 are
    rendered, frame 2 is one error line naming it, exit 1, no temporary file left."""
    (paths.out / "f.0002.exr").mkdir()
    result = run(dlrender, paths.scene, "--frames", "1-3", "-o", paths.out / "f.####.exr", "-q")
    line = error_line(result, "frame 2", paths.out / "f.0002.exr", exit_code=1)
    assert "frame 1" not in line and "frame 3" not in line
    assert leftovers(paths.out) == ["f.0001.exr", "f.0002.exr", "f.0003.exr", "folder.exr"]
    assert exr_complete(paths.out / "f.0001.exr") and exr_complete(paths.out / "f.0003.exr")


def test_a_degenerate_camera_at_one_frame_fails_that_frame_alone(dlrender, paths):
    """A camera.position track that reaches look_at at frame 2 (the Embree abort of issue 15):
    frames 1 and 3 are rendered, frame 2 is one error line, exit 1."""
    description = tiny_scene_description()
    description["animation"] = {"frames": [1, 3], "tracks": [
        {"target": "camera.position", "keys": [[1, [0, 1, 3]], [2, [0, 0, 0]], [3, [0, 1, 3]]]}]}
    paths.scene.write_text(json.dumps(description))
    result = run(dlrender, paths.scene, "--frames", "1-3", "-o", paths.out / "f.####.exr", "-q")
    error_line(result, "frame 2", exit_code=1)
    assert leftovers(paths.out) == ["f.0001.exr", "f.0003.exr", "folder.exr"]


def address_space(limit: int) -> Callable[[], None]:
    return lambda: resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def test_out_of_memory_is_one_line(dlrender, paths):
    """std::bad_alloc (a 16384^2 film under a 3 GB address space) is one error line, exit 1."""
    result = run(dlrender, paths.scene, "--resolution", "16384x16384", "--spp", "1", "-o",
                 paths.out / "a.exr", "-q", preexec_fn=address_space(3 << 30))
    error_line(result, "out of memory", exit_code=1)
    assert leftovers(paths.out) == ["folder.exr"]


def test_scene_that_is_a_symlink_loop_is_one_line(dlrender, paths):
    loop = paths.scene.parent / "loop.json"
    loop.symlink_to(loop)
    result = run(dlrender, loop, "-o", paths.out / "a.exr", "-q")
    error_line(result, "loop.json", exit_code=1)
    assert leftovers(paths.out) == ["folder.exr"]


# ------------------------------------------------------------------------------------------------
# Full disks: a small tmpfs where the test may mount one, and RLIMIT_FSIZE (EFBIG on the write
# past the limit, SIGXFSZ ignored as a shell's `ulimit -f` with a trap would) everywhere.

def can_mount_tmpfs(where: Path) -> str | None:
    """None if a tmpfs can be mounted on `where`, else why not."""
    if os.geteuid() != 0:
        return "mounting a tmpfs needs root"
    probe = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(where)],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot mount a tmpfs: {probe.stderr.strip()}"
    subprocess.run(["umount", str(where)], check=True)
    return None


def file_size_limit(limit: int) -> Callable[[], None]:
    def limit_writes():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return limit_writes


@dataclass
class FullDisk:
    folder: Path          # where writes fail for want of space
    reason: str           # what the error line says
    rlimit: bool = False  # RLIMIT_FSIZE: every file of the process is limited, not the folder's

    def preexec_fn(self, limit: int = 4096) -> Callable[[], None] | None:
        return file_size_limit(limit) if self.rlimit else None


@pytest.fixture(params=["tmpfs", "rlimit-fsize"])
def full_disk(request, tmp_path: Path):
    folder = tmp_path / "full"
    folder.mkdir()
    if request.param == "tmpfs":
        why_not = can_mount_tmpfs(folder)
        if why_not:
            pytest.skip(why_not)
        subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(folder)], check=True)
        try:
            # Filled to the last block: every write of a new file fails with ENOSPC.
            with open(folder / "filler", "wb", buffering=0) as f:
                try:
                    while True:
                        f.write(b"\0" * 4096)
                except OSError:
                    pass
            yield FullDisk(folder, "No space left on device")
        finally:
            subprocess.run(["umount", str(folder)], check=True)
    else:
        (folder / "filler").write_bytes(b"")
        yield FullDisk(folder, "File too large", rlimit=True)


# Outputs large enough not to fit: 256x256 at 1 spp is noise, which no codec compresses to 4 KB.
BIG = ["--resolution", "256x256", "--spp", "1"]


@pytest.mark.parametrize("name", ["a.exr", "a.png", "a.jpg", "a.tif"])
def test_image_on_a_full_disk(dlrender, paths, full_disk, name):
    result = run(dlrender, paths.scene, *BIG, "-o", full_disk.folder / name, "-q",
                 preexec_fn=full_disk.preexec_fn())
    error_line(result, full_disk.folder / name, full_disk.reason, exit_code=1)
    assert leftovers(full_disk.folder) == ["filler"], "a partial or temporary file was left"


def test_variance_on_a_full_disk(dlrender, paths, full_disk):
    """The image is written, its variance does not fit: one line, no variance file. The tmpfs case
    only: RLIMIT_FSIZE would stop the (as large) image first."""
    if full_disk.rlimit:
        pytest.skip("RLIMIT_FSIZE limits the image as well as the variance")
    result = run(dlrender, paths.scene, *BIG, "-o", paths.out / "a.exr", "--variance-out",
                 full_disk.folder / "v.exr", "-q")
    error_line(result, full_disk.folder / "v.exr", full_disk.reason, exit_code=1)
    assert leftovers(full_disk.folder) == ["filler"]


def test_reference_data_on_a_full_disk(dlrender, paths, full_disk):
    result = run(dlrender, paths.scene, "--reference-data", full_disk.folder / "r.dlref",
                 "--reference-pixels", 4096, "--reference-samples", 1, "-q", preexec_fn=full_disk.preexec_fn())
    error_line(result, full_disk.folder / "r.dlref", full_disk.reason, exit_code=1)
    assert leftovers(full_disk.folder) == ["filler"]


def test_stats_json_on_a_full_disk(dlrender, paths, full_disk):
    """--stats-json is written after every frame: its failure is one line, exit 1, and no invalid
    file is left (the frames' own images are whole)."""
    if full_disk.rlimit:
        # A frame range's JSON past 4 KB, images under it.
        args = ["--frames", "1-40", "-o", paths.out / "f.####.exr", "--resolution", "4x4", "--spp", "1"]
    else:
        args = ["--frames", "1-2", "-o", paths.out / "f.####.exr"]
    result = run(dlrender, paths.scene, *args, "--stats-json", full_disk.folder / "s.json", "-q",
                 preexec_fn=full_disk.preexec_fn())
    error_line(result, "--stats-json", full_disk.folder / "s.json", full_disk.reason, exit_code=1)
    assert leftovers(full_disk.folder) == ["filler"]
    frames = [n for n in leftovers(paths.out) if n.startswith("f.")]
    assert frames and all(exr_complete(paths.out / n) for n in frames)


# ------------------------------------------------------------------------------------------------
# Signals: SIGINT/SIGTERM mid-render stop the render, leave no partial file, exit 128 + signal.

def interrupt_mid_render(command: list, sig: int) -> subprocess.CompletedProcess:
    """Runs `command` (a render of minutes), waits for its first progress line (printed 2 s into
    a frame: it is mid-render), sends `sig`, and returns the finished process."""
    process = subprocess.Popen([str(a) for a in command], stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                               text=True)
    try:
        lines = []
        for line in process.stderr:
            lines.append(line)
            if "%" in line and "eta" in line:
                break
        else:
            pytest.fail(f"the render ended before its first progress line: {lines}")
        process.send_signal(sig)
        rest, out = process.stderr.read(), process.stdout.read()
        returncode = process.wait(timeout=TIMEOUT)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return subprocess.CompletedProcess(command, returncode, out, "".join(lines) + rest)


# Minutes of work in short rows: the render stops at the end of a row (16 pixels at 4096 spp,
# a fraction of a second), where the progress callback sees the signal.
LONG = ["--resolution", "16x4096", "--spp", "4096"]


@pytest.mark.parametrize("sig, code, name", [(signal.SIGINT, 130, "SIGINT"), (signal.SIGTERM, 143, "SIGTERM")])
@pytest.mark.parametrize("what", ["image", "frames", "reference"])
def test_signal_mid_render(dlrender, paths, sig, code, name, what):
    if what == "image":
        args = [*LONG, "-o", paths.out / "a.png", "--stats-json", paths.out / "s.json"]
    elif what == "frames":
        args = [*LONG, "--frames", "1-3", "-o", paths.out / "f.####.exr", "--variance-out",
                paths.out / "v.####.exr"]
    else:
        args = ["--reference-data", paths.out / "r.dlref", "--reference-pixels", 16384,
                "--reference-samples", 1 << 20]
    result = interrupt_mid_render([dlrender, paths.scene, *args], sig)
    assert result.returncode == code, f"exit status {result.returncode}: {result.stderr!r}"
    errors = [line for line in result.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and errors[0].startswith(f"dlrender: error: interrupted by {name}"), errors
    assert leftovers(paths.out) == ["folder.exr"], "a partial or temporary file was left"


# ------------------------------------------------------------------------------------------------
# dlfit

@pytest.fixture(scope="module")
def fit_inputs(dlrender, tmp_path_factory) -> tuple[Path, Path]:
    """A .dlref of cornell2 (two luminaires: something to fit), and its folder."""
    folder = tmp_path_factory.mktemp("fit")
    dlref = folder / "c2.dlref"
    subprocess.run([str(dlrender), str(REPO_ROOT / "scenes" / "cornell2.json"), "--reference-data", str(dlref),
                    "--reference-pixels", "256", "--reference-samples", "4", "-q"], check=True, timeout=TIMEOUT)
    return dlref, folder


DLFIT_REFUSALS = [
    Case("data-dev-zero", lambda p: ["/dev/zero", "-o", p.out / "p.json"], 1, lambda p: ["/dev/zero"]),
    Case("data-fifo", lambda p: [p.fifo, "-o", p.out / "p.json"], 1, lambda p: [p.fifo, "FIFO"]),
    Case("data-folder", lambda p: [p.out, "-o", p.out / "p.json"], 1, lambda p: [p.out, "folder"]),
    Case("data-missing", lambda p: [p.out / "none.dlref", "-o", p.out / "p.json"], 1,
         lambda p: [p.out / "none.dlref"]),
    Case("data-loop", lambda p: [p.fifo.parent / "loop.dlref", "-o", p.out / "p.json"], 1,
         lambda p: ["loop.dlref"]),
    Case("evaluate-fifo", lambda p: [p.dlref, "--evaluate", p.fifo], 1, lambda p: ["--evaluate", p.fifo]),
    Case("evaluate-dev-zero", lambda p: [p.dlref, "--evaluate", "/dev/zero"], 1, lambda p: ["--evaluate"]),
    Case("o-proc", lambda p: [p.dlref, "-o", "/proc/p.json"], 2, lambda p: ["-o", "/proc"]),
    Case("o-folder-under-a-file", lambda p: [p.dlref, "-o", p.dlref / "no" / "p.json"], 2,
         lambda p: ["-o", "is not a folder"]),
    Case("o-folder", lambda p: [p.dlref, "-o", p.folder_target], 2, lambda p: ["-o", "folder"]),
    Case("o-dev-null", lambda p: [p.dlref, "-o", "/dev/null"], 2, lambda p: ["-o", "/dev/null"]),
    Case("max-iterations-0", lambda p: [p.dlref, "-o", p.out / "p.json", "--max-iterations", "0"], 2,
         lambda p: ["--max-iterations"]),
    Case("max-iterations-huge", lambda p: [p.dlref, "-o", p.out / "p.json", "--max-iterations", "9" * 30], 2,
         lambda p: ["--max-iterations"]),
    Case("threads-negative", lambda p: [p.dlref, "-o", p.out / "p.json", "--threads", "-1"], 2,
         lambda p: ["--threads"]),
    Case("objective", lambda p: [p.dlref, "-o", p.out / "p.json", "--objective", "bogus"], 2,
         lambda p: ["--objective"]),
    Case("hold", lambda p: [p.dlref, "-o", p.out / "p.json", "--hold", "bogus"], 2, lambda p: ["--hold"]),
    Case("unknown-flag", lambda p: [p.dlref, "--bogus"], 2, lambda p: ["--bogus"]),
]


@pytest.mark.parametrize("case", DLFIT_REFUSALS, ids=lambda c: c.id)
def test_dlfit_refuses(dlfit, paths, fit_inputs, case):
    paths.dlref = fit_inputs[0]
    result = run(dlfit, *case.args(paths), "-q")
    error_line(result, *case.names(paths), exit_code=case.exit_code, program="dlfit")
    assert leftovers(paths.out) == ["folder.exr"], "a refused run wrote into the output folder"


def test_dlfit_parameters_on_a_full_disk(dlfit, fit_inputs, full_disk):
    dlref = fit_inputs[0]
    # params.json is about 2 KB: a limit under it.
    result = run(dlfit, dlref, "-o", full_disk.folder / "params.json", "-q",
                 preexec_fn=full_disk.preexec_fn(limit=512))
    error_line(result, full_disk.folder / "params.json", full_disk.reason, exit_code=1, program="dlfit")
    assert leftovers(full_disk.folder) == ["filler"]


def test_dlfit_evaluation_to_a_full_stdout(dlfit, fit_inputs, tmp_path):
    """--evaluate without -o prints to stdout; /dev/full makes that write fail: one line, exit 1."""
    dlref = fit_inputs[0]
    params = tmp_path / "params.json"
    subprocess.run([str(dlfit), str(dlref), "-o", str(params), "-q"], check=True, timeout=TIMEOUT)
    with open("/dev/full", "w") as full:
        result = subprocess.run([str(dlfit), str(dlref), "--evaluate", str(params)], stdout=full,
                                stderr=subprocess.PIPE, text=True, timeout=TIMEOUT)
    assert result.returncode == 1, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dlfit: error: ") and "standard output" in lines[0], lines
