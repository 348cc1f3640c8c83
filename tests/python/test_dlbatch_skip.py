"""dlbatch's --skip-existing (and every retry) skips a frame only if it is what the run writes:
an existing frame's dl: metadata, pixel type and size against what dlrender writes with the same
flags (a 1x1 probe). Most tests call run_chunk, the code a worker runs, directly with the real
dlrender on the tiny scene (no cluster: a tenth of a second each); one runs dlbatch on a
LocalCluster for the console line. And a worker's death is said when it happens: the line from
the scheduler's event, and a dlrender stand-in that kills its own worker on a real cluster.
"""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import psutil
import pytest

from dlbatch.chunk import (ChunkSpec, FrameFile, dl_metadata, frame_list, mismatch,
                           read_frame_file, run_chunk)
from dlbatch.job import ChunkOutcome, rerendered_line, worker_lost_line

from cli_checks import run_dlbatch
from oiio_images import write_image

TINY = ["--spp", "1"]


def spec_for(tmp: Path, dlrender: Path, scene: Path, output: str, frames: list[int],
             extra: list[str], skip: bool = True) -> ChunkSpec:
    log_dir = tmp / "logs"
    log_dir.mkdir(exist_ok=True)
    label = f"chunk{len(list(log_dir.glob('*.try1.log'))) + 1:03d}"
    return {"index": 0, "label": label, "name": "", "frames": frames,
            "frames_spec": frame_list(frames), "dlrender": str(dlrender), "scene": str(scene),
            "output": output, "output_flag": "-o", "log_dir": str(log_dir), "threads": 1,
            "skip_existing": skip, "timeout": 60.0, "extra": list(extra)}


def render(dlrender: Path, scene: Path, out: Path, frame: int, *flags) -> None:
    subprocess.run([dlrender, scene, "--frame", str(frame), "-o", out, "-q", *map(str, flags)],
                   check=True, capture_output=True, timeout=60)


@pytest.fixture
def scene(tiny_scene: Path, tiny_description) -> Path:
    """The tiny scene with an animation track: frames 1-4 differ."""
    description = tiny_description()
    description["animation"] = {"frames": [1, 8], "tracks": [
        {"target": "camera.position", "keys": [[1, [0, 1, 3]], [8, [0.5, 1, 3]]]}]}
    tiny_scene.write_text(json.dumps(description))
    return tiny_scene


# ------------------------------------------------------------------------------------------------
# The comparison, piece by piece


def frame_file(meta: dict, width: int = 16, height: int = 12, type: str = "float") -> FrameFile:
    return {"width": width, "height": height, "channels": 3, "type": type, "meta": meta}


WANTED = {"dl:spp": 4, "dl:seed": "0", "dl:sceneHash": "89dbaf64421880cd", "dl:frame": 2.0,
          "dl:renderTimeSeconds": 0.01, "dl:commandLine": "dlrender a.json -o probe.exr",
          "dl:scene": "/tmp/probe/a.json"}


@pytest.mark.parametrize("have, resolution, why", [
    ({**WANTED, "dl:renderTimeSeconds": 3.5, "dl:commandLine": "x", "dl:scene": "b.json"}, None,
     None),
    ({}, None, "no dl: metadata (not written by dlrender)"),
    ({**WANTED, "dl:spp": 16}, None, "dl:spp 16 != requested 4"),
    ({**WANTED, "dl:sceneHash": "0123456789abcdef"}, None,
     "dl:sceneHash 0123456789abcdef != requested 89dbaf64421880cd"),
    ({**WANTED, "dl:frame": 3.0}, None, "dl:frame 3 != requested 2"),
    ({k: v for k, v in WANTED.items() if k != "dl:seed"}, None, "no dl:seed (requested 0)"),
    ({**WANTED, "dl:treeLeafSize": 8}, None, "dl:treeLeafSize 8, which this run does not write"),
    (WANTED, "32x24", "16x12 pixels != requested --resolution 32x24"),
    (WANTED, "16x12", None),
    ({**WANTED, "dl:commandLine": "dlrender a.json --resolution 16x12 -o x.exr"}, None,
     "rendered with --resolution 16x12, this run asks for the scene's size"),
], ids=["same", "none", "spp", "scene", "frame", "missing key", "extra key", "size",
        "same size", "size override"])
def test_mismatch(have, resolution, why):
    assert mismatch(frame_file(have), frame_file(WANTED, 1, 1), resolution) == why


def test_mismatch_pixel_type():
    assert mismatch(frame_file(WANTED, type="half"), frame_file(WANTED, 1, 1), None) == \
        "3 channels of half != requested 3 of float"


def test_dl_metadata_from_every_format():
    exr = {"dl:spp": 4, "compression": "zip", "dl:frame": 2.0}
    assert dl_metadata(exr) == {"dl:spp": 4, "dl:frame": 2.0}
    # JPEG: the description is the record; the reader's attributes from its comment are not.
    jpeg = {"dl:colorspace=sRGB\ndl": "spp=4\ndl:frame=2",
            "ImageDescription": "dl:colorspace=sRGB\ndl:spp=4\ndl:frame=2\nnot a key\nx=1"}
    assert dl_metadata(jpeg) == {"dl:colorspace": "sRGB", "dl:spp": "4", "dl:frame": "2"}
    assert dl_metadata({"ImageDescription": "a photo"}) == {}


def test_frame_list():
    assert frame_list([1, 2, 3, 5, 7, 8]) == "1-3,5,7-8"
    assert frame_list([-2, -1, 0, 4]) == "-2-0,4"
    assert frame_list([9]) == "9"


def test_rerendered_line():
    o = ChunkOutcome(index=0, frames=[1, 2, 3], rerendered={3: "dl:spp 16 != requested 64"},
                     log="/logs/chunk001.try1.log")
    assert rerendered_line(o) == ("dlbatch: frame 3 was there but not what this run writes, "
                                  "re-rendered: frame 3: dl:spp 16 != requested 64")
    o.rerendered[1] = "no dl: metadata (not written by dlrender)"
    assert rerendered_line(o) == (
        "dlbatch: frames 1,3 were there but not what this run writes, re-rendered: frame 1: "
        "no dl: metadata (not written by dlrender) (and 1 more: see /logs/chunk001.try1.log)")


def test_worker_lost_line():
    specs = {"dlbatch-job-chunk001": {"name": "", "frames": [1, 2, 3, 4]},
             "dlbatch-job-chunk002": {"name": "truth", "frames": [5, 7]}}
    event = {"action": "remove-worker", "worker": "tcp://127.0.0.1:4000", "expected": False,
             "processing-tasks": {"dlbatch-job-chunk002", "someone-else"}}
    assert worker_lost_line(event, specs) == (
        "dlbatch: worker tcp://127.0.0.1:4000 died or was lost while rendering truth frames "
        "5,7: that try is lost; the chunk is tried again if it has tries left")
    assert worker_lost_line({**event, "processing-tasks": set()}, specs) == (
        "dlbatch: worker tcp://127.0.0.1:4000 died or was lost (it was rendering nothing of "
        "ours)")
    assert worker_lost_line({**event, "expected": True}, specs) is None  # closed on purpose
    assert worker_lost_line({"action": "add-worker", "worker": "w"}, specs) is None


def test_read_frame_file_bounds_what_it_decodes(tmp_path):
    """A header larger than any frame dlrender writes is refused before its pixels are
    decoded, and not as a verdict (the file is left alone); a plain EXR reads back whole."""
    write_image(tmp_path / "wide.exr", np.zeros((1, 16385, 3)))
    image, why, verdict = read_frame_file(str(tmp_path / "wide.exr"))
    assert image is None and verdict is False
    assert why == ("not a frame dlrender writes: 16385x1 pixels of 3 channels (at most 16384 a "
                   "side and 4 channels)")
    write_image(tmp_path / "plain.exr", np.ones((5, 7, 3)), **{"dl:spp": 3})
    image, why, verdict = read_frame_file(str(tmp_path / "plain.exr"))
    assert (why, verdict) == ("", True)
    assert image == {"width": 7, "height": 5, "channels": 3, "type": "float",
                     "meta": {"dl:spp": 3}}


def test_read_frame_file_failures(tmp_path, monkeypatch):
    """Not an image: a verdict (the file can go). No OpenImageIO package on this machine: no
    verdict on the file, and the message names the host."""
    (tmp_path / "notes.exr").write_text("not an image\n")
    image, why, verdict = read_frame_file(str(tmp_path / "notes.exr"))
    assert image is None and verdict is True and why.startswith("not a complete image: "), why
    write_image(tmp_path / "plain.exr", np.ones((2, 2, 3)))
    monkeypatch.setitem(sys.modules, "OpenImageIO", None)  # import fails
    image, why, verdict = read_frame_file(str(tmp_path / "plain.exr"))
    assert image is None and verdict is False
    assert why.startswith("cannot read it back: OpenImageIO's Python package is not installed "
                          f"on {socket.gethostname()} ("), why


# ------------------------------------------------------------------------------------------------
# run_chunk with the real dlrender


def test_skip_checks_every_frame(dlrender, scene, tmp_path, tiny_description):
    """Frames 1-6 of a --skip-existing chunk at --spp 1: one as asked (skipped), one at another
    spp, one of another scene, one with another flag, one written by another tool, one cut
    short, one missing; all but the first are rendered, and the result says why."""
    out = tmp_path / "out"
    out.mkdir()
    render(dlrender, scene, out / "shot.0001.exr", 1, *TINY)
    render(dlrender, scene, out / "shot.0002.exr", 2, "--spp", 2)
    other = scene.with_name("other.json")
    description = json.loads(scene.read_text())
    description["shapes"][1]["emission"] = [5, 5, 5]
    other.write_text(json.dumps(description))
    render(dlrender, other, out / "shot.0003.exr", 3, *TINY)
    render(dlrender, scene, out / "shot.0004.exr", 4, *TINY, "--sampler", "independent")
    write_image(out / "shot.0005.exr", np.full((12, 16, 3), 0.5))
    render(dlrender, scene, out / "shot.0006.exr", 6, *TINY)
    data = (out / "shot.0006.exr").read_bytes()
    (out / "shot.0006.exr").write_bytes(data[: len(data) // 2])
    before = (out / "shot.0001.exr").stat().st_mtime_ns

    result = run_chunk(spec_for(tmp_path, dlrender, scene, str(out / "shot.####.exr"),
                                [1, 2, 3, 4, 5, 6, 7], TINY))
    assert result["error"] == "", result
    assert result["skipped"] == [1] and result["rendered"] == [2, 3, 4, 5, 6, 7]
    assert (out / "shot.0001.exr").stat().st_mtime_ns == before
    why = result["rerendered"]
    assert why[2] == "dl:spp 2 != requested 1"
    assert re.fullmatch(r"dl:sceneHash [0-9a-f]{16} != requested [0-9a-f]{16}", why[3]), why[3]
    assert why[4] == "dl:sampler independent != requested sobol"
    assert why[5] == "no dl: metadata (not written by dlrender)"
    assert why[6].startswith("not a complete image: "), why[6]
    assert sorted(why) == [2, 3, 4, 5, 6]  # frame 7 was not there: nothing to say
    log = Path(result["log"]).read_text()
    assert "--frames 2-7 " in log and "--skip-existing" not in log
    # Every frame is now what the run writes: run again, nothing is rendered.
    again = run_chunk(spec_for(tmp_path, dlrender, scene, str(out / "shot.####.exr"),
                               [1, 2, 3, 4, 5, 6, 7], TINY))
    assert again["skipped"] == [1, 2, 3, 4, 5, 6, 7] and again["rendered"] == []
    assert again["rerendered"] == {}
    assert "dlrender not run: every frame is there" in Path(again["log"]).read_text()


@pytest.mark.parametrize("ext", ["png", "jpg", "tif"])
def test_display_images_are_checked_too(dlrender, scene, tmp_path, ext):
    """PNG text chunks and the TIFF/JPEG ImageDescription hold the same keys: a frame as asked
    is skipped, one of another spp re-rendered."""
    out = tmp_path / "out"
    out.mkdir()
    render(dlrender, scene, out / f"shot.0001.{ext}", 1, *TINY)
    render(dlrender, scene, out / f"shot.0002.{ext}", 2, "--spp", 3)
    result = run_chunk(spec_for(tmp_path, dlrender, scene, str(out / f"shot.####.{ext}"),
                                [1, 2], TINY))
    assert result["error"] == "", result
    assert (result["skipped"], result["rendered"]) == ([1], [2])
    assert result["rerendered"] == {2: "dl:spp 3 != requested 1"}
    image, _, _ = read_frame_file(str(out / f"shot.0002.{ext}"))
    assert image is not None and image["meta"]["dl:spp"] == "1"


@pytest.mark.parametrize("first, then, why", [
    (["--resolution", "8x6"], ["--resolution", "8x6"], None),
    (["--resolution", "8x6"], ["--resolution=16x12"], "8x6 pixels != requested --resolution 16x12"),
    (["--resolution", "8x6"], [], "rendered with --resolution 8x6, this run asks for the "
                                  "scene's size"),
    (["--half"], [], "3 channels of half != requested 3 of float"),
    ([], ["--mode", "union"], "dl:mode per-light != requested union"),
    (["--mode", "per-light"], [], None),  # what --mode auto resolves to on this scene
    (["--no-emitted"], [], "dl:emitted off != requested on"),
], ids=["same size", "other size", "size override", "half", "mode", "auto resolved", "emitted"])
def test_flags_dlrender_records(dlrender, scene, tmp_path, first, then, why):
    out = tmp_path / "out"
    out.mkdir()
    render(dlrender, scene, out / "shot.0001.exr", 1, *TINY, *first)
    result = run_chunk(spec_for(tmp_path, dlrender, scene, str(out / "shot.####.exr"), [1],
                                [*TINY, *then]))
    assert result["error"] == "", result
    if why is None:
        assert (result["skipped"], result["rerendered"]) == ([1], {})
    else:
        assert (result["rendered"], result["rerendered"]) == ([1], {1: why})


def test_probe_writes_nothing_beside_the_frames(dlrender, scene, tmp_path):
    """--variance-out is left out of the probe: no variance file of 1x1 appears, and the
    render's own variance file is written for the frame rendered."""
    out = tmp_path / "out"
    out.mkdir()
    render(dlrender, scene, out / "shot.0001.exr", 1, "--spp", 2)
    extra = [*TINY, "--variance-out", str(out / "var.####.exr")]
    result = run_chunk(spec_for(tmp_path, dlrender, scene, str(out / "shot.####.exr"), [1],
                                extra))
    assert result["rerendered"] == {1: "dl:spp 2 != requested 1"}
    image, _, _ = read_frame_file(str(out / "var.0001.exr"))
    assert image is not None and (image["width"], image["height"]) == (16, 12)


def test_probe_failing_means_rendering(dlrender, scene, tmp_path):
    """A dlrender that cannot say what it would write (here: it writes nothing but exits 0 on
    its probe, a stand-in) gets every existing frame to render, with the reason."""
    out = tmp_path / "out"
    out.mkdir()
    render(dlrender, scene, out / "shot.0001.exr", 1, *TINY)
    fake = tmp_path / "probe-less-dlrender"
    fake.write_text(f"#!/bin/sh\ncase \"$*\" in *'--resolution 1x1'*) echo 'dlrender: error: "
                    f"no probe today' >&2; exit 1;; esac\nexec {dlrender} \"$@\"\n")
    fake.chmod(0o755)
    result = run_chunk(spec_for(tmp_path, fake, scene, str(out / "shot.####.exr"), [1], TINY))
    assert result["rendered"] == [1]
    assert result["rerendered"] == {1: "cannot tell what this run writes (dlrender: no probe "
                                       "today)"}


def test_probe_past_the_timeout_means_rendering(dlrender, scene, tmp_path):
    """A probe still running at the chunk's --timeout is killed (its whole session: the
    stand-in's sleep too), and the frames are rendered."""
    out = tmp_path / "out"
    out.mkdir()
    render(dlrender, scene, out / "shot.0001.exr", 1, *TINY)
    fake = tmp_path / "slow-probe-dlrender"
    pid_file = tmp_path / "sleep.pid"
    fake.write_text(f"#!/bin/sh\ncase \"$*\" in *'--resolution 1x1'*) sleep 60 & echo $! > "
                    f"{pid_file}; wait;; esac\nexec {dlrender} \"$@\"\n")
    fake.chmod(0o755)
    spec = spec_for(tmp_path, fake, scene, str(out / "shot.####.exr"), [1], TINY)
    spec["timeout"] = 1.0
    result = run_chunk(spec)
    assert result["rendered"] == [1]
    assert result["rerendered"] == {1: "cannot tell what this run writes (dlrender: still "
                                       "running at the 1 s timeout)"}
    try:  # killed with the probe's session: gone within 5 s (else TimeoutExpired)
        psutil.Process(int(pid_file.read_text())).wait(timeout=5)
    except psutil.NoSuchProcess:
        pass


def test_no_dlrender_to_ask(scene, tmp_path):
    """A dlrender that cannot be run: the probe says so for the frame there, and the try fails
    naming the binary (Dask retries it)."""
    out = tmp_path / "out"
    out.mkdir()
    write_image(out / "shot.0001.exr", np.ones((12, 16, 3)))
    spec = spec_for(tmp_path, tmp_path / "no-dlrender", scene, str(out / "shot.####.exr"), [1],
                    TINY)
    with pytest.raises(RuntimeError) as raised:
        run_chunk(spec)
    message, result = raised.value.args
    assert re.fullmatch(r"cannot run \S+/no-dlrender on \S+: No such file or directory",
                        message), message
    assert re.fullmatch(r"cannot tell what this run writes \(dlrender: cannot run \S+/"
                        r"no-dlrender: No such file or directory\)", result["rerendered"][1])


# ------------------------------------------------------------------------------------------------
# On a cluster: the console


def test_console_says_what_it_re_renders(dlrender, scene, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for frame in (1, 2, 4):
        render(dlrender, scene, out / f"shot.{frame:04d}.exr", frame, *TINY)
    render(dlrender, scene, out / "shot.0003.exr", 3, "--spp", 2)
    result = run_dlbatch("render", scene, "--frames", "1-4", "-o", out / "shot.####.exr",
                         "--dlrender", dlrender, "--workers", "1", "--skip-existing", "-q",
                         "--", *TINY)
    assert result.returncode == 0, result.stderr
    assert ("dlbatch: frame 3 was there but not what this run writes, re-rendered: frame 3: "
            "dl:spp 2 != requested 1\n") in result.stderr
    assert "4 frames: 1 rendered, 3 skipped, 0 failed, 0 retried" in result.stderr


def test_a_worker_killed_by_its_chunk_is_said_each_time(tmp_path, scene):
    """A dlrender stand-in that SIGKILLs the worker running it: each death is a line when the
    scheduler sees it (the nanny restarts the worker, Dask retries the chunk), and after
    --retries 1 the chunk fails with KilledWorker."""
    fake = tmp_path / "worker-killing-dlrender"
    fake.write_text("#!/bin/sh\nkill -KILL $PPID\nsleep 30\n")
    fake.chmod(0o755)
    out = tmp_path / "out"
    result = run_dlbatch("render", scene, "--frames", "1-2", "-o", out / "shot.####.exr",
                         "--dlrender", fake, "--workers", "1", "--retries", "1", "--", *TINY)
    assert result.returncode == 1, result.stderr
    deaths = re.findall(r"^dlbatch: worker (\S+) died or was lost while rendering frames 1-2: "
                        r"that try is lost; the chunk is tried again if it has tries left$",
                        result.stderr, re.M)
    assert len(deaths) == 2, result.stderr
    lines = result.stderr.splitlines()
    failed = next(i for i, line in enumerate(lines) if "frames 1-2 FAILED" in line)
    assert all(lines.index(line) < failed for line in lines if "died or was lost" in line)
    assert "KilledWorker" in lines[failed], lines[failed]
