"""Missing output folders: dlrender and dlfit make them when they write a file (as Blender,
Houdini's output drivers and dlbatch do), after every check of the command line, so a refused or
failed run leaves no folder behind. What cannot become a folder (a name under a file or a
device, /proc) is still refused before any work: test_bad_flags.py."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from cli_checks import error_line
from conftest import tiny_scene_description

TIMEOUT = 60


def run(*args, cwd: Path | None = None) -> subprocess.CompletedProcess:
    result = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=TIMEOUT,
                            cwd=cwd)
    assert result.returncode >= 0, f"killed by signal {-result.returncode}: {result.stderr!r}"
    return result


def tree(folder: Path) -> list[str]:
    """Every path under `folder`, relative, sorted: files and folders."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def write_scene(folder: Path) -> Path:
    scene = folder / "tiny.json"
    scene.write_text(json.dumps(tiny_scene_description()))
    return scene


def test_dlrender_makes_every_output_folder(dlrender, tmp_path):
    scene = write_scene(tmp_path)
    work = tmp_path / "work"
    work.mkdir()
    result = run(dlrender, scene, "--spp", "1", "-q", "-o", "img/a/b.exr", "--variance-out", "var/v.exr",
                 "--reference-data", "ref/c.dlref", "--reference-pixels", "16", "--reference-samples", "2",
                 "--stats-json", "stats/deep/s.json", cwd=work)
    assert result.returncode == 0, result.stderr
    assert tree(work) == ["img", "img/a", "img/a/b.exr", "ref", "ref/c.dlref", "stats", "stats/deep",
                          "stats/deep/s.json", "var", "var/v.exr"]


def test_dlrender_makes_each_frames_folder(dlrender, tmp_path):
    """A frame number in a folder's name: each frame's folder is made for that frame."""
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    result = run(dlrender, scene, "--frames", "1-2", "--spp", "1", "-q", "-o", out / "####" / "beauty.exr")
    assert result.returncode == 0, result.stderr
    assert tree(out) == ["0001", "0001/beauty.exr", "0002", "0002/beauty.exr"]


def test_a_refused_run_makes_no_folder(dlrender, tmp_path):
    scene = write_scene(tmp_path)
    out = tmp_path / "out"
    # A bad flag (exit 2, before any work) and a scene that does not load (exit 1, after the
    # outputs were checked): neither leaves the folder it would have written to.
    error_line(run(dlrender, scene, "--spp", "0", "-o", out / "a" / "b.exr"), "--spp", exit_code=2)
    error_line(run(dlrender, tmp_path / "none.json", "-o", out / "a" / "b.exr"), "none.json", exit_code=1)
    assert not out.exists()


def test_dlrender_names_a_folder_it_cannot_make(dlrender, tmp_path):
    """A name too long for the file system: refused before any work, naming the flag."""
    scene = write_scene(tmp_path)
    long_name = "x" * 300
    result = run(dlrender, scene, "-o", tmp_path / long_name / "a.exr")
    error_line(result, "-o", "File name too long", exit_code=2)
    assert tree(tmp_path) == ["tiny.json"]


def test_dlfit_makes_the_parameters_folder(dlrender, dlfit, tmp_path):
    scene = write_scene(tmp_path)
    dlref = tmp_path / "ref" / "c.dlref"
    result = run(dlrender, scene, "--reference-data", dlref, "--reference-pixels", "64",
                 "--reference-samples", "4", "-q")
    assert result.returncode == 0, result.stderr
    params = tmp_path / "fit" / "v1" / "params.json"
    result = run(dlfit, dlref, "-o", params, "--max-iterations", "5", "-q")
    assert result.returncode == 0, result.stderr
    fitted = json.loads(params.read_text())
    assert "visibility" in fitted or "parameters" in fitted  # dlfit's default family: visibility
