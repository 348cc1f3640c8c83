"""End-to-end tests of the dlrender tool: renders, image files, metadata, determinism, errors.

Every render is tiny (at most 32x32 pixels, at most 4 spp). Images are read back with
OpenImageIO's command-line tools: `oiiotool --info -v --dumpdata` for resolution, metadata and
pixels, `oiiotool A B --fail 0 --diff` for exact comparisons.

Starting any of these programs costs about 0.3 s (loading OpenImageIO), far more than the renders,
so independent commands run concurrently (`run_many`) and images are read in batches.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
REPO_SCENES = sorted(p.name for p in (REPO_ROOT / "scenes").glob("*.json"))
EXPECTED_SCENES = {"cornell2.json", "cornell32.json", "spheres.json", "sunroom.json",
                   "cornell-box.json", "cornell2_anim.json"}
SPP = 2
JOBS = (os.cpu_count() or 2) + 1

# ------------------------------------------------------------------------------------------------
# Running programs


def _command(args) -> list[str]:
    return [str(a) for a in args]


def run(*args, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run(_command(args), capture_output=True, text=True, timeout=timeout)


def run_many(commands: list[list]) -> list[subprocess.CompletedProcess]:
    """Runs independent commands concurrently; results in the order of `commands`."""
    with ThreadPoolExecutor(max_workers=JOBS) as pool:
        return list(pool.map(lambda c: run(*c), commands))


def render_command(dlrender: Path, scene: Path, output: Path, *extra) -> list:
    command = [dlrender, scene, "-o", output, *extra]
    if "--spp" not in map(str, extra):
        command += ["--spp", SPP]
    return command


def check_rendered(command: list, result: subprocess.CompletedProcess) -> None:
    output = Path(command[command.index("-o") + 1])
    assert result.returncode == 0, (
        f"{_command(command)} failed ({result.returncode}): {result.stderr}")
    assert output.is_file(), f"dlrender exited 0 but wrote no {output}"


def render(dlrender: Path, scene: Path, output: Path, *extra) -> subprocess.CompletedProcess:
    """Renders and asserts success, at SPP samples per pixel unless `extra` holds --spp."""
    command = render_command(dlrender, scene, output, *extra)
    result = run(*command)
    check_rendered(command, result)
    return result


def render_many(dlrender: Path, jobs: list[tuple]) -> list[subprocess.CompletedProcess]:
    """Renders concurrently; each job is (scene, output, *extra). Asserts every one succeeded."""
    commands = [render_command(dlrender, *job) for job in jobs]
    results = run_many(commands)
    for command, result in zip(commands, results):
        check_rendered(command, result)
    return results


# ------------------------------------------------------------------------------------------------
# Reading images back


from oiio_images import Image, read_image, read_images  # noqa: E402


def identical(a: Path, b: Path) -> bool:
    """Whether two images hold exactly the same pixel values."""
    result = run("oiiotool", a, b, "--fail", "0", "--warn", "0", "--diff")
    assert result.returncode in (0, 1), f"oiiotool --diff {a} {b}: {result.stderr}{result.stdout}"
    return result.returncode == 0


# ------------------------------------------------------------------------------------------------
# Scenes and other helpers


def write_scene(path: Path, description: dict) -> Path:
    path.write_text(json.dumps(description, indent=2))
    return path


def resized_copy(source: Path, folder: Path, width: int, height: int) -> Path:
    """A copy of scene `source` at width x height in `folder`, which must hold the files the
    scene references."""
    description = json.loads(source.read_text())
    description["camera"]["resolution"] = [width, height]
    return write_scene(folder / f"{source.stem}-{width}x{height}.json", description)


@pytest.fixture(scope="session")
def small_scenes(tmp_path_factory) -> Path:
    """A copy of the whole scenes/ folder (so that the OBJ and glTF files the scenes reference,
    relative to the scene, still resolve) with every JSON scene rewritten at 16x16 pixels."""
    folder = tmp_path_factory.mktemp("scenes") / "scenes"
    shutil.copytree(REPO_ROOT / "scenes", folder)
    for name in REPO_SCENES:
        description = json.loads((folder / name).read_text())
        description["camera"]["resolution"] = [16, 16]
        write_scene(folder / name, description)
    return folder


def temp_leftovers(folder: Path) -> list[str]:
    """Temporary files of dlrender's write-then-rename (".NAME.tmp-PID-N.EXT")."""
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


# ------------------------------------------------------------------------------------------------
# Every repository scene renders, to .exr and to .png


def test_repo_scenes_are_all_there():
    assert EXPECTED_SCENES <= set(REPO_SCENES), f"scenes/ holds {REPO_SCENES}"


@pytest.fixture(scope="module")
def repo_renders(dlrender, small_scenes, tmp_path_factory) -> dict:
    """(scene, ext) -> (command, result, Image or None) of every repository scene at 16x16."""
    folder = tmp_path_factory.mktemp("renders")
    jobs = [(scene, ext) for scene in REPO_SCENES for ext in (".exr", ".png")]
    commands = [render_command(dlrender, small_scenes / scene, folder / (Path(scene).stem + ext),
                               "--spp", SPP, "--seed", 7) for scene, ext in jobs]
    results = run_many(commands)
    written = [Path(c[3]) for c, r in zip(commands, results)
               if r.returncode == 0 and Path(c[3]).is_file()]
    try:
        images = {i.path: i for i in read_images(*written)} if written else {}
    except AssertionError:  # one unreadable file: read one by one, to blame the right test
        images = {}
        for path in written:
            try:
                images[path] = read_image(path)
            except AssertionError:
                pass
    return {job: (c, r, images.get(Path(c[3]))) for job, c, r in zip(jobs, commands, results)} | {
        "leftovers": temp_leftovers(folder)}


@pytest.mark.parametrize("ext", [".exr", ".png"])
@pytest.mark.parametrize("scene", REPO_SCENES)
def test_repo_scene_renders(repo_renders, scene, ext):
    command, result, image = repo_renders[(scene, ext)]
    check_rendered(command, result)
    for line in result.stderr.splitlines():
        assert line.startswith(("dlrender: wrote ", "dlrender: warning: ",
                                "dlrender: display images through ")), line
    assert image is not None, f"oiiotool cannot read {command[3]}"
    assert repo_renders["leftovers"] == []

    assert (image.width, image.height, image.channels) == (16, 16, 3)
    assert image.meta.get("channel list") == "R, G, B"
    assert np.isfinite(image.pixels).all(), f"{scene}: NaN or Inf pixels"
    assert image.pixels.min() >= 0.0, f"{scene}: negative radiance"
    assert image.pixels.mean() > 0.0, f"{scene}: the image is all black"
    if ext == ".exr":
        assert (image.format, image.type) == ("openexr", "float")
        assert image.meta["compression"] == "zip"
        assert image.meta["dl:spp"] == SPP
        assert image.meta["dl:seed"] == "7"
        has_sun = "sun" in json.loads((REPO_ROOT / "scenes" / scene).read_text())
        # --mode auto: sun+union with a sun, else per-light up to 32 luminaires, else union
        expected = "sun+union" if has_sun else "union" if scene == "manylights.json" else "per-light"
        assert image.meta["dl:mode"] == expected
        assert image.meta["dl:alpha"] == "tree"
        assert image.meta["dl:sampler"] == "sobol"  # the default
        assert image.meta["dl:shadowRays"] == 1
        # The sun's rays, recorded where there is a sun (sun+union) and only there.
        assert image.meta.get("dl:sunRays") == (4 if has_sun else None)
        assert isinstance(image.meta["dl:frame"], (int, float))
        assert image.meta["dl:renderTimeSeconds"] >= 0.0
    else:
        assert (image.format, image.type) == ("png", "uint8")
        assert image.pixels.max() <= 1.0


# ------------------------------------------------------------------------------------------------
# Output and messages


def test_resolution_metadata_and_message(dlrender, tiny_scene, tmp_path):
    out = tmp_path / "tiny.exr"
    result = render(dlrender, tiny_scene, out, "--spp", 3)
    image = read_image(out)
    assert (image.width, image.height) == (16, 12)
    assert image.meta["dl:spp"] == 3
    assert image.meta["dl:seed"] == "0"  # the default seed
    assert image.meta["dl:frame"] == 1  # a scene without animation is at frame 1
    assert result.stdout == ""
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"dlrender: wrote {out}: 16x12, 3 spp"), lines
    assert temp_leftovers(tmp_path) == []


def test_quiet_prints_nothing(dlrender, tiny_scene, tmp_path):
    for result in render_many(dlrender, [(tiny_scene, tmp_path / "q.exr", "-q"),
                                         (tiny_scene, tmp_path / "q.png", "--quiet")]):
        assert (result.stdout, result.stderr) == ("", "")


def test_quiet_with_more_threads_than_cores(dlrender, tiny_scene, tmp_path):
    threads = 2 * (os.cpu_count() or 1) + 1
    result = render(dlrender, tiny_scene, tmp_path / "q.exr", "-q", "--threads", threads)
    assert (result.stdout, result.stderr) == ("", "")


def test_png_is_the_srgb_encoding_of_the_exr(dlrender, tiny_scene, tmp_path):
    exr, png = tmp_path / "a.exr", tmp_path / "a.png"
    render_many(dlrender, [(tiny_scene, exr, "--seed", 3), (tiny_scene, png, "--seed", 3)])
    linear, encoded = read_images(exr, png)
    assert linear.pixels.max() > 0.0
    np.testing.assert_allclose(encoded.pixels, srgb_encode(linear.pixels), atol=0.6 / 255)


def test_one_sided_luminaire_emits_only_to_its_front(dlrender, tiny_description, tmp_path):
    """The tiny scene's lamp faces down and lights the floor; turned over, it lights nothing."""
    dark = tiny_description()
    lamp = dark["shapes"][1]
    lamp["edge1"], lamp["edge2"] = lamp["edge2"], lamp["edge1"]  # now faces up
    render_many(dlrender, [
        (write_scene(tmp_path / "lit.json", tiny_description()), tmp_path / "lit.exr"),
        (write_scene(tmp_path / "dark.json", dark), tmp_path / "dark.exr")])
    lit, dark = read_images(tmp_path / "lit.exr", tmp_path / "dark.exr")
    assert lit.pixels.mean() > 0.0
    assert dark.pixels.max() == 0.0


def test_overwrites_an_existing_output(dlrender, tiny_scene, tmp_path):
    out = tmp_path / "a.exr"
    out.write_text("not an image")
    render(dlrender, tiny_scene, out)
    assert read_image(out).width == 16
    assert temp_leftovers(tmp_path) == []


# ------------------------------------------------------------------------------------------------
# Determinism


@pytest.fixture(scope="module")
def cornell32x32(small_scenes) -> Path:
    return resized_copy(small_scenes / "cornell2.json", small_scenes, 32, 32)


def test_same_seed_same_pixels_at_any_thread_count(dlrender, cornell32x32, tmp_path):
    outs = {t: tmp_path / f"threads{t}.exr" for t in (1, 2, 3, 0)}
    render_many(dlrender, [(cornell32x32, out, "--spp", 4, "--seed", 11, "--threads", t)
                           for t, out in outs.items()])
    for t in (2, 3, 0):
        assert identical(outs[1], outs[t]), f"--threads {t} changes the pixels"
    assert read_image(outs[1]).pixels.mean() > 0.0


def test_samplers_are_deterministic_named_and_sobol_is_nearer_the_reference(dlrender, cornell32x32,
                                                                          tmp_path):
    outs = {name: tmp_path / f"{name}.exr" for name in ("ref", "sobol1", "sobol2", "ind1", "ind2", "odd")}
    common = ("--no-emitted", "--seed", 5, "--spp", 16)
    render_many(dlrender, [
        (cornell32x32, outs["ref"], "--no-emitted", "--sampler", "independent", "--spp", 1024),
        (cornell32x32, outs["sobol1"], "--threads", 1, *common),
        (cornell32x32, outs["sobol2"], "--threads", 2, "--sampler", "sobol", *common),
        (cornell32x32, outs["ind1"], "--threads", 1, "--sampler", "independent", *common),
        (cornell32x32, outs["ind2"], "--threads", 2, "--sampler", "independent", *common),
        (cornell32x32, outs["odd"], "--no-emitted", "--spp", 24)])  # not a power of two
    assert identical(outs["sobol1"], outs["sobol2"]), "--sampler sobol depends on --threads"
    assert identical(outs["ind1"], outs["ind2"]), "--sampler independent depends on --threads"
    ref, sobol, ind, odd = read_images(outs["ref"], outs["sobol1"], outs["ind1"], outs["odd"])
    assert (sobol.meta["dl:sampler"], ind.meta["dl:sampler"]) == ("sobol", "independent")
    mse = {name: float(((image.pixels - ref.pixels) ** 2).mean())
           for name, image in (("sobol", sobol), ("independent", ind), ("odd", odd))}
    # Measured 0.2-0.3 (the C++ test Sobol.LowerErrorThanIndependentNumbersAtEqualSamples).
    assert mse["sobol"] < 0.6 * mse["independent"], mse
    assert mse["odd"] < mse["independent"], mse
    assert abs(odd.pixels.mean() - ref.pixels.mean()) < 0.02 * ref.pixels.mean()


def test_different_seed_different_pixels(dlrender, cornell32x32, tmp_path):
    a, b = tmp_path / "s1.exr", tmp_path / "s2.exr"
    render_many(dlrender, [(cornell32x32, a, "--seed", 1), (cornell32x32, b, "--seed", 2)])
    assert not identical(a, b), "--seed changes nothing"
    ia, ib = read_images(a, b)
    assert (ia.meta["dl:seed"], ib.meta["dl:seed"]) == ("1", "2")
    # Two estimates of the same image: their means agree roughly.
    assert abs(ia.pixels.mean() - ib.pixels.mean()) < 0.25 * max(ia.pixels.mean(), ib.pixels.mean())


# ------------------------------------------------------------------------------------------------
# Animation


def test_animated_scene_frames_differ(dlrender, small_scenes, tmp_path):
    scene = small_scenes / "cornell2_anim.json"
    first, last, default, half = (tmp_path / f"{n}.exr" for n in ("f1", "f24", "fdefault", "f12.5"))
    render_many(dlrender, [(scene, first, "--frame", 1, "--seed", 4),
                           (scene, last, "--frame", 24, "--seed", 4),
                           (scene, default, "--seed", 4),
                           (scene, half, "--frame", 12.5, "--seed", 4)])
    i1, i24, idefault, ihalf = read_images(first, last, default, half)
    assert (i1.meta["dl:frame"], i24.meta["dl:frame"]) == (1, 24)
    assert ihalf.meta["dl:frame"] == pytest.approx(12.5)
    assert not identical(first, last), "--frame changes nothing"
    # The warm lamp dims tenfold from frame 1 to frame 24: the last frame is darker.
    assert i24.pixels.mean() < i1.pixels.mean()
    # Without --frame: the scene's first frame.
    assert idefault.meta["dl:frame"] == 1
    assert identical(default, first)


# ------------------------------------------------------------------------------------------------
# Help and version


def test_help(dlrender):
    long, short = run_many([[dlrender, "--help"], [dlrender, "-h"]])
    assert long.returncode == 0, long.stderr
    for flag in ("--spp", "--seed", "--threads", "--frame", "--output", "--quiet", "--version"):
        assert flag in long.stdout, f"--help does not mention {flag}"
    assert (short.returncode, short.stdout) == (0, long.stdout)


def test_version(dlrender):
    result = run(dlrender, "--version")
    assert result.returncode == 0, result.stderr
    assert re.fullmatch(r"dlrender \d+\.\d+\.\d+\s*", result.stdout), result.stdout


# ------------------------------------------------------------------------------------------------
# Errors: the right exit status, one line on stderr naming the culprit, nothing on stdout, and
# neither the output file nor a temporary file left in the output folder.
#
# All cases run concurrently in one fixture; each case is then checked by its own test.


@dataclass
class ErrorCase:
    id: str
    exit_code: int  # 2: command line; 1: scene or output
    # Given the tiny scene, a fresh folder and a fresh copy of the tiny scene's description:
    # (arguments, output path or None, strings the error line must contain).
    setup: Callable[[Path, Path, dict], tuple[list, Path | None, list]]


def _flag_case(name: str, *flag_args, names=None) -> ErrorCase:
    def setup(scene, folder, description):
        out = folder / "out.exr"
        return [scene, "-o", out, *flag_args], out, list(names if names is not None else flag_args)
    return ErrorCase(name, 2, setup)


def _bad_scene(name: str, edit: Callable[[dict], None], names: list[str]) -> ErrorCase:
    def setup(scene, folder, description):
        edit(description)
        bad = write_scene(folder / f"{name}.json", description)
        out = folder / "out.exr"
        return [bad, "-o", out], out, [bad, *names]
    return ErrorCase(name, 1, setup)


def _misspell_emission(d):
    d["shapes"][1]["emision"] = d["shapes"][1].pop("emission")


def _negative_emission(d):
    d["shapes"][1]["emission"] = [10, -1, 8]


def _missing_scene(scene, folder, description):
    missing, out = folder / "nowhere.json", folder / "out.exr"
    return [missing, "-o", out], out, [missing]


def _scene_is_a_folder(scene, folder, description):
    out = folder / "out.exr"
    return [scene.parent, "-o", out], out, [scene.parent]


def _invalid_json(scene, folder, description):
    bad, out = folder / "broken.json", folder / "out.exr"
    bad.write_text('{"directlight": 1, "camera": ')
    return [bad, "-o", out], out, [bad]


def _no_luminaires(scene, folder, description):
    """--alpha tree on a scene whose only lamp has lost its emission: nothing to build over."""
    del description["shapes"][1]["emission"]
    dark = write_scene(folder / "dark.json", description)
    out = folder / "out.exr"
    return [dark, "-o", out, "--alpha", "tree"], out, ["--alpha tree", dark, "no emissive"]


def _output_case(name: str, relative: str) -> ErrorCase:
    def setup(scene, folder, description):
        (folder / "plain-file").write_text("")
        out = folder / relative
        return [scene, "-o", out, "--spp", 1], out, [out]
    return ErrorCase(name, 2, setup)


ERROR_CASES = [
    _flag_case("unknown-flag", "--bogus"),
    _flag_case("spp-zero", "--spp", "0"),
    _flag_case("spp-negative", "--spp", "-3"),
    _flag_case("spp-not-a-number", "--spp", "abc"),
    _flag_case("spp-overflow", "--spp", "99999999999999999999"),
    _flag_case("spp-too-large", "--spp", str(2**24 + 1)),
    _flag_case("spp-fraction", "--spp", "2.5"),
    _flag_case("spp-without-value", "--spp", names=["--spp"]),
    _flag_case("threads-negative", "--threads", "-1"),
    _flag_case("seed-not-a-number", "--seed", "abc"),
    _flag_case("frame-not-a-number", "--frame", "x"),
    _flag_case("frame-nan", "--frame", "nan"),
    _flag_case("frame-infinite", "--frame", "inf"),
    _flag_case("threads-hex", "--threads", "0x2"),
    _flag_case("unknown-triangle-sampling", "--triangle-sampling", "uniform"),
    _flag_case("unknown-sphere-sampling", "--sphere-sampling", "cone"),
    _flag_case("unknown-mode", "--mode", "automatic"),
    _flag_case("unknown-alpha", "--alpha", "trees"),
    _flag_case("unknown-sampler", "--sampler", "halton"),
    _flag_case("tree-leaf-size-zero", "--alpha", "tree", "--tree-leaf-size", "0",
               names=["--tree-leaf-size", "0"]),
    _flag_case("tree-leaf-size-too-large", "--alpha", "tree", "--tree-leaf-size", "65",
               names=["--tree-leaf-size", "65"]),
    _flag_case("tree-leaf-size-not-a-number", "--alpha", "tree", "--tree-leaf-size", "eight",
               names=["--tree-leaf-size", "eight"]),
    _flag_case("tree-leaf-size-without-tree", "--alpha", "estimate", "--tree-leaf-size", "4",
               names=["--tree-leaf-size", "--alpha tree", "estimate"]),
    _flag_case("sun-rays-zero", "--sun-rays", "0", names=["--sun-rays", "0"]),
    _flag_case("sun-rays-too-large", "--sun-rays", "65", names=["--sun-rays", "65"]),
    _flag_case("sun-rays-not-a-number", "--sun-rays", "four", names=["--sun-rays", "four"]),
    _flag_case("sun-rays-without-sun-mode", "--mode", "per-light", "--sun-rays", "8",
               names=["--sun-rays", "sun+union", "per-light"]),
    ErrorCase("tree-without-luminaires", 2, lambda s, f, d: _no_luminaires(s, f, d)),
    ErrorCase("no-output-flag", 2, lambda s, f, d: ([s, "--spp", 1], None, ["--output"])),
    ErrorCase("no-scene", 2, lambda s, f, d: (["-o", f / "out.exr"], f / "out.exr", ["scene"])),
    ErrorCase("two-scenes", 2, lambda s, f, d: ([s, s, "-o", f / "out.exr"], f / "out.exr", [])),
    ErrorCase("missing-scene-file", 1, _missing_scene),
    ErrorCase("scene-is-a-folder", 1, _scene_is_a_folder),
    ErrorCase("invalid-json", 1, _invalid_json),
    _bad_scene("misspelt-key", _misspell_emission, ["shapes[1]", "emision"]),
    _bad_scene("negative-emission", _negative_emission, ["shapes[1].emission"]),
    _bad_scene("unknown-version", lambda d: d.update(directlight=2), ["directlight"]),
    _bad_scene("zero-resolution", lambda d: d["camera"].update(resolution=[0, 12]),
               ["camera.resolution"]),
    _output_case("output-bmp", "out.bmp"),
    _output_case("output-gif", "out.gif"),
    _output_case("output-no-extension", "out"),
    _output_case("output-exr-txt", "out.exr.txt"),
    _output_case("output-folder-is-a-file", "plain-file/out.png"),
]


@pytest.fixture(scope="module")
def error_runs(dlrender, tiny_description, tmp_path_factory) -> dict:
    """id -> (arguments, output, names, folder, result) for every ERROR_CASES entry."""
    prepared = {}
    for case in ERROR_CASES:
        folder = tmp_path_factory.mktemp(case.id)
        scene_folder = folder / "tiny"
        scene_folder.mkdir()
        scene = write_scene(scene_folder / "tiny.json", tiny_description())
        prepared[case.id] = (*case.setup(scene, folder, tiny_description()), folder)
    results = run_many([[dlrender, *args] for args, *_ in prepared.values()])
    return {id: (*p, r) for (id, p), r in zip(prepared.items(), results)}


def assert_fails(result: subprocess.CompletedProcess, exit_code: int, names: list,
                 output: Path | None, folders: list[Path]) -> str:
    assert result.returncode == exit_code, (
        f"exit status {result.returncode}, expected {exit_code}; stderr: {result.stderr!r}")
    lines = result.stderr.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {lines!r}"
    line = lines[0]
    assert line.startswith("dlrender: error: "), line
    for name in names:
        assert str(name) in line, f"the error does not name {str(name)!r}: {line!r}"
    assert result.stdout == "", f"unexpected stdout: {result.stdout!r}"
    if output is not None:
        assert not output.exists(), f"{output} was written although dlrender failed"
    for folder in folders:
        if folder.is_dir():
            assert temp_leftovers(folder) == [], f"temporary file left in {folder}"
    return line


@pytest.mark.parametrize("case", ERROR_CASES, ids=lambda c: c.id)
def test_error(error_runs, case):
    args, output, names, folder, result = error_runs[case.id]
    folders = [folder, folder / "tiny"] + ([output.parent] if output is not None else [])
    assert_fails(result, case.exit_code, names, output, folders)
    assert sorted(p.name for p in (folder / "tiny").iterdir()) == ["tiny.json"]


def test_missing_output_folders_are_made(dlrender, tiny_scene, tmp_path):
    """A missing folder is made when the image is written (more in test_output_folders.py)."""
    out = tmp_path / "no" / "such" / "folder" / "out.exr"
    result = run(dlrender, tiny_scene, "-o", out, "--spp", 1, "-q")
    assert result.returncode == 0, result.stderr
    assert out.is_file() and temp_leftovers(out.parent) == []


def test_failed_render_keeps_the_previous_output(dlrender, tiny_description, tmp_path):
    description = tiny_description()
    _negative_emission(description)
    scene, out = write_scene(tmp_path / "negative.json", description), tmp_path / "out.exr"
    out.write_bytes(b"previous")
    result = run(dlrender, scene, "-o", out)
    assert result.returncode == 1
    assert out.read_bytes() == b"previous"
    assert temp_leftovers(tmp_path) == []


def test_out_of_range_seed_is_refused(dlrender, tiny_scene, tmp_path):
    values = ["-1", str(2**64), "99999999999999999999999", "0x10"]
    outs = [tmp_path / f"seed{i}.exr" for i in range(len(values))]
    results = run_many([[dlrender, tiny_scene, "-o", out, "--spp", 1, "--seed", v]
                        for v, out in zip(values, outs)])
    for value, out, result in zip(values, outs, results):
        assert_fails(result, 2, ["--seed", value], out, [tmp_path])


def test_largest_seed(dlrender, tiny_scene, tmp_path):
    out = tmp_path / "out.exr"
    render(dlrender, tiny_scene, out, "--seed", 2**64 - 1)
    assert read_image(out).meta["dl:seed"] == str(2**64 - 1)


# ------------------------------------------------------------------------------------------------
# Luminaire densities chosen on the command line


def _sphere_scene(folder: Path) -> Path:
    scene = folder / "sphere.json"
    scene.write_text(json.dumps({
        "directlight": 1,
        "camera": {"position": [0, 2, 3], "look_at": [0, 0, 0], "resolution": [16, 12]},
        "shapes": [
            {"type": "quad", "corner": [-2, 0, -2], "edge1": [0, 0, 4], "edge2": [4, 0, 0]},
            {"type": "sphere", "center": [0, 0.8, 0], "radius": 0.3, "emission": [4, 4, 4]}]}))
    return scene


@pytest.mark.parametrize("flag,names", [
    ("--triangle-sampling", ["area", "unit-triangle", "spherical", "auto"]),
    ("--sphere-sampling", ["area", "visible", "solid-angle"])])
def test_every_density_renders_the_same_light(dlrender, tiny_scene, tmp_path, flag, names):
    scene = tiny_scene if flag == "--triangle-sampling" else _sphere_scene(tmp_path)
    outs = [tmp_path / f"{name}.exr" for name in names]
    for out, result in zip(outs, run_many([[dlrender, scene, "-o", out, flag, name, "--spp", 256]
                                           for name, out in zip(names, outs)])):
        assert result.returncode == 0, result.stderr
    images = read_images(*outs)
    key = "dl:triangleSampling" if flag == "--triangle-sampling" else "dl:sphereSampling"
    assert [image.meta[key] for image in images] == names
    means = [float(image.pixels.mean()) for image in images]
    # Unbiased densities of one integral: the image means agree (each is ~50k samples).
    assert max(means) - min(means) < 0.03 * max(means), means


# ------------------------------------------------------------------------------------------------
# The light tree and the automatic mode


def test_tree_renders_the_same_light_and_is_deterministic(dlrender, cornell32x32, tmp_path):
    outs = {name: tmp_path / f"{name}.exr" for name in ("tree1", "tree2", "leaf8", "estimate")}
    # Reflected light only: the lamps seen directly would add the same jitter noise to all.
    common = ("--spp", 16, "--seed", 3, "--no-emitted")
    render_many(dlrender, [
        (cornell32x32, outs["tree1"], "--threads", 1, *common),
        (cornell32x32, outs["tree2"], "--alpha", "tree", "--threads", 2, *common),
        (cornell32x32, outs["leaf8"], "--alpha", "tree", "--tree-leaf-size", 8, *common),
        (cornell32x32, outs["estimate"], "--alpha", "estimate", *common)])
    assert identical(outs["tree1"], outs["tree2"]), "--alpha tree depends on --threads"
    tree, leaf8, estimate = read_images(outs["tree1"], outs["leaf8"], outs["estimate"])
    assert tree.meta["dl:alpha"] == "tree" and tree.meta["dl:treeLeafSize"] == 1  # the default
    assert leaf8.meta["dl:treeLeafSize"] == 8
    assert "dl:treeLeafSize" not in estimate.meta
    # Three unbiased estimates of one image: their means agree roughly (the estimator tests
    # compare them pixel by pixel with confidence bounds).
    for other in (leaf8, estimate):
        assert abs(tree.pixels.mean() - other.pixels.mean()) < 0.05 * other.pixels.mean()


def test_auto_mode_says_what_it_chose(dlrender, tiny_description, tmp_path):
    with_sun = tiny_description()
    with_sun["sun"] = {"direction": [0.2, 1, 0.1], "irradiance": [2, 2, 2]}
    sunny = write_scene(tmp_path / "sunny.json", with_sun)
    plain = write_scene(tmp_path / "plain.json", tiny_description())
    a, b, c, d = (tmp_path / f"{name}.exr" for name in "abcd")
    ra, rb, rc, rd = run_many([[dlrender, sunny, "-o", a, "--spp", 1],
                               [dlrender, plain, "-o", b, "--spp", 1],
                               [dlrender, sunny, "-o", c, "--spp", 1, "--mode", "union"],
                               [dlrender, plain, "-o", d, "--spp", 1, "--alpha", "estimate"]])
    assert ", 1 spp, sun+union (--mode auto), " in ra.stderr, ra.stderr
    assert ", 1 spp, per-light (--mode auto), " in rb.stderr, rb.stderr  # 2 luminaires
    assert ", 1 spp, union, " in rc.stderr and "(--mode auto)" not in rc.stderr, rc.stderr
    assert ", 1 spp, union (--mode auto), " in rd.stderr, rd.stderr  # another alpha: its union
    images = read_images(a, b, c, d)
    assert [image.meta["dl:mode"] for image in images] == ["sun+union", "per-light", "union", "union"]


def test_default_tree_renders_a_scene_without_luminaires(dlrender, tiny_description, tmp_path):
    """The tree is the default: a scene with nothing to build it over (here: no luminaire at all,
    and one lit by a sun alone) still renders; only --alpha tree asked by name is refused."""
    dark = tiny_description()
    del dark["shapes"][1]["emission"]
    sunlit = tiny_description()
    del sunlit["shapes"][1]["emission"]
    sunlit["sun"] = {"direction": [0.2, 1, 0.1], "irradiance": [2, 2, 2]}
    a, b = tmp_path / "dark.exr", tmp_path / "sunlit.exr"
    render_many(dlrender, [(write_scene(tmp_path / "dark.json", dark), a),
                           (write_scene(tmp_path / "sunlit.json", sunlit), b)])
    ia, ib = read_images(a, b)
    assert ia.pixels.max() == 0.0 and ib.pixels.mean() > 0.0


# ------------------------------------------------------------------------------------------------
# Start-up: OpenImageIO is loaded only for display images


def test_exr_needs_no_openimageio_and_a_missing_module_is_a_clear_error(dlrender, tiny_scene,
                                                                       tmp_path):
    """libdirectlight writes EXR through OpenEXR and loads OpenImageIO's module (directlight/
    beside the library) only for .png/.jpg/.tif: without the module, EXR still works and a PNG
    is refused before rendering with one line naming -o and the module, leaving no file."""
    alone = tmp_path / "alone"
    alone.mkdir()
    library = dlrender.resolve().parents[1] / "lib"  # build/release/tools/dlrender
    copies = list(library.glob("libdirectlight_*.so*"))  # _core and _io
    assert copies and (library / "directlight" / "libdirectlight_oiio.so").is_file(), library
    for so in copies:
        shutil.copy2(so, alone / so.name, follow_symlinks=False)
    env = dict(os.environ, LD_LIBRARY_PATH=str(alone))  # before dlrender's own RUNPATH

    def render(out):
        return subprocess.run([str(dlrender), str(tiny_scene), "-o", str(out), "--spp", "1", "-q"],
                              capture_output=True, text=True, timeout=60, env=env)

    exr = render(tmp_path / "a.exr")
    assert exr.returncode == 0 and exr.stderr == "", exr.stderr
    assert read_image(tmp_path / "a.exr").pixels.mean() > 0
    png = render(tmp_path / "a.png")
    assert png.returncode == 1
    lines = png.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dlrender: error: "), lines
    assert lines[0].startswith(f"dlrender: error: -o: {tmp_path / 'a.png'}: "), lines
    assert "OpenImageIO module" in lines[0] and "libdirectlight_oiio.so" in lines[0], lines
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr", "alone", "tiny"]
