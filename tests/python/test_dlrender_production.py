"""End-to-end tests of dlrender's production features: frame ranges and output patterns, EXR
format and typed metadata, display images through OpenColorIO, progress and statistics,
determinism across thread counts, safe and idempotent writes, and refusal of bad input.

Starting dlrender or oiiotool costs ~0.3 s of CPU (loading OpenImageIO and OpenColorIO), far more
than the 16x16 renders, so every independent run is declared in RUNS and all of them run
concurrently in one module fixture (`farm`), whose images are then read back with one
`oiiotool --info -v --dumpdata`. Each test checks its runs. Only the tests that need several
steps (--skip-existing) or a long render (progress) run dlrender themselves.

EXR attribute types and exact pixels are read from the files directly (oiiotool prints an int and
a whole float alike, and floats with 9 decimals). Every run strips $OCIO from the environment
unless it sets one, so that the built-in OCIO config is the default.
"""

from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
ANIM_SCENE = REPO_ROOT / "scenes" / "cornell2_anim.json"
LONG_SCENE = REPO_ROOT / "scenes" / "cornell32.json"
BUILTIN_OCIO_CONFIG = REPO_ROOT / "share" / "ocio" / "config.ocio"
JOBS = (os.cpu_count() or 2) + 1
SPP = 2
IMAGE_SUFFIXES = {".exr", ".png", ".jpg", ".tif"}

# ------------------------------------------------------------------------------------------------
# Running programs


def _env(ocio: str | Path | None = None) -> dict:
    env = dict(os.environ)
    env.pop("OCIO", None)
    if ocio is not None:
        env["OCIO"] = str(ocio)
    return env


def run(*args, ocio: str | Path | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout,
                          env=_env(ocio))


def ok(result: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert result.returncode == 0, f"{result.args} failed ({result.returncode}): {result.stderr}"
    return result



def temp_leftovers(folder: Path) -> list[str]:
    """Temporary files of dlrender's write-then-rename (".NAME.tmp-PID-N.EXT")."""
    return sorted(p.name for p in folder.iterdir() if ".tmp-" in p.name)


# ------------------------------------------------------------------------------------------------
# Reading images back


from cli_checks import error_line, files_in  # noqa: E402
from oiio_images import Image, read_images  # noqa: E402


def _exr_header(data: bytes) -> tuple[dict[str, tuple[str, object]], int]:
    """The attributes of a single-part scanline EXR, name -> (type, value), and where they end."""
    assert data[:4] == b"\x76\x2f\x31\x01", "not an OpenEXR file"
    pos, attributes = 8, {}
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        name, kind = data[pos:name_end].decode(), data[name_end + 1:type_end].decode()
        (size,) = struct.unpack_from("<i", data, type_end + 1)
        raw = data[type_end + 5:type_end + 5 + size]
        pos = type_end + 5 + size
        if kind == "int":
            value = struct.unpack("<i", raw)[0]
        elif kind == "float":
            value = struct.unpack("<f", raw)[0]
        elif kind == "string":
            value = raw.decode()
        elif kind == "compression":
            value = raw[0]
        elif kind == "box2i":
            value = struct.unpack("<4i", raw)
        elif kind == "chlist":  # name\0, pixel type, pLinear + 3 reserved, xSampling, ySampling
            value, i = {}, 0
            while raw[i] != 0:
                end = raw.index(b"\0", i)
                value[raw[i:end].decode()] = struct.unpack_from("<i", raw, end + 1)[0]
                i = end + 17
        else:
            value = raw
        attributes[name] = (kind, value)
    return attributes, pos + 1


def exr_attributes(path: Path) -> dict[str, tuple[str, object]]:
    return _exr_header(path.read_bytes())[0]


EXR_ZIP_COMPRESSION = 3  # OpenEXR's ZIP_COMPRESSION (blocks of 16 scanlines)
EXR_HALF, EXR_FLOAT = 1, 2  # OpenEXR's pixel types


def exr_pixels(path: Path) -> np.ndarray:
    """The exact pixels [height, width, RGB] of a zip-compressed scanline RGB EXR."""
    data = path.read_bytes()
    attributes, pos = _exr_header(data)
    assert attributes["compression"][1] == EXR_ZIP_COMPRESSION, f"{path}: not zip"
    x0, y0, x1, y1 = attributes["dataWindow"][1]
    width, height = x1 - x0 + 1, y1 - y0 + 1
    channels = sorted(attributes["channels"][1].items())  # stored in name order: B, G, R
    dtypes = {EXR_HALF: np.dtype("<f2"), EXR_FLOAT: np.dtype("<f4")}
    blocks = -(-height // 16)
    offsets = struct.unpack_from(f"<{blocks}Q", data, pos)
    rows = []
    for offset in offsets:
        _, size = struct.unpack_from("<2i", data, offset)
        packed = np.frombuffer(zlib.decompress(data[offset + 8:offset + 8 + size]), np.uint8)
        deltas = packed.astype(np.int64)
        deltas[1:] -= 128  # undo the predictor...
        predicted = (np.cumsum(deltas) & 0xFF).astype(np.uint8)
        raw = np.empty_like(predicted)  # ...and the split into odd and even bytes
        half = (len(raw) + 1) // 2
        raw[0::2], raw[1::2] = predicted[:half], predicted[half:]
        at = 0
        while at < len(raw):
            line = []
            for _, kind in channels:
                n = width * dtypes[kind].itemsize
                values = np.frombuffer(raw[at:at + n].tobytes(), dtypes[kind])
                line.append(values.astype(np.float64))
                at += n
            rows.append(np.stack(line, axis=-1))
    names = [name for name, _ in channels]
    image = np.stack(rows)
    return image[:, :, [names.index(c) for c in "RGB"]]


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


# ------------------------------------------------------------------------------------------------
# Scenes and OCIO configs


def config_with_display(path: Path, display: str) -> Path:
    """A copy of the built-in config with one more display, `display`, first (so the default) and
    with views 'Linear' (raw: the clamped linear values) and 'Standard' (sRGB), 'Linear' first."""
    text = BUILTIN_OCIO_CONFIG.read_text()
    text = text.replace(
        "displays:\n",
        f"displays:\n  {display}:\n"
        "    - !<View> {name: Linear, colorspace: raw}\n"
        "    - !<View> {name: Standard, colorspace: sRGB}\n", 1)
    text = text.replace("active_displays: [sRGB]", f"active_displays: [{display}, sRGB]")
    text = text.replace("active_views: [Standard, Raw]", "active_views: [Linear, Standard, Raw]")
    assert f"  {display}:" in text and f"[{display}, sRGB]" in text, "the built-in config changed"
    path.write_text(text)
    return path


@dataclass
class Context:
    """What a run's arguments may refer to: the scene, the run's own (empty) output folder, and
    the OCIO configs (EnvDisplay's for $OCIO, FlagDisplay's for --ocio-config, broken ones)."""
    scene: Path
    out: Path
    env_config: Path
    flag_config: Path
    garbage_config: Path
    missing_config: Path


@dataclass
class Run:
    args: list
    ocio: Path | None = None
    out: Path | None = None
    result: subprocess.CompletedProcess | None = None
    images: dict[str, Image] = field(default_factory=dict)  # file name -> image

    def image(self, name: str) -> Image:
        assert name in self.images, f"{name} not written or unreadable: {files_in(self.out)}"
        return self.images[name]


RUNS: dict[str, Callable[[Context], list | tuple[list, Path]]] = {}


def declare(id: str, make: Callable[[Context], list | tuple[list, Path]]) -> None:
    assert id not in RUNS, id
    RUNS[id] = make


@pytest.fixture(scope="module")
def farm(dlrender, tmp_path_factory) -> dict[str, Run]:
    """Every run of RUNS, done concurrently, with the images each wrote read back."""
    root = tmp_path_factory.mktemp("production")
    scene_folder = root / "scene"
    scene_folder.mkdir()
    description = json.loads(ANIM_SCENE.read_text())
    description["camera"]["resolution"] = [16, 16]
    scene = scene_folder / "anim.json"
    scene.write_text(json.dumps(description, indent=2))
    configs = root / "configs"
    configs.mkdir()
    garbage = configs / "garbage.ocio"
    garbage.write_text("displays: [this is not\n  an OCIO config: {\n")
    runs: dict[str, Run] = {}
    for id, make in RUNS.items():
        out = root / "runs" / id
        out.mkdir(parents=True)
        context = Context(scene, out, config_with_display(configs / "env.ocio", "EnvDisplay"),
                          config_with_display(configs / "flag.ocio", "FlagDisplay"), garbage,
                          configs / "no-such.ocio")
        made = make(context)
        args, ocio = made if isinstance(made, tuple) else (made, None)
        runs[id] = Run([dlrender, *args], ocio, out)
    # The long run first, so that it overlaps the others.
    order = sorted(runs.values(), key=lambda r: r.out.name != "progress")
    with ThreadPoolExecutor(max_workers=JOBS) as pool:
        results = list(pool.map(lambda r: run(*r.args, ocio=r.ocio), order))
    for r, result in zip(order, results):
        r.result = result

    written = [p for r in runs.values() for p in sorted(r.out.iterdir())
               if p.is_file() and p.suffix in IMAGE_SUFFIXES and ".tmp-" not in p.name]
    try:
        images = read_images(*written) if written else []
    except AssertionError:  # one unreadable file: read one by one, to blame the right test
        images = []
        for path in written:
            try:
                images += read_images(path)
            except AssertionError:
                pass
    for image in images:
        runs[image.path.parent.name].images[image.path.name] = image
    return runs


# ------------------------------------------------------------------------------------------------
# 1. Frame ranges and output patterns


FRAME_LINE = re.compile(r"^dlrender: wrote (\S+): 16x16, \d+ spp, ")
SUMMARY = re.compile(r"^dlrender: (\d+) frames: (\d+) rendered, (\d+) skipped, (\d+) failed, "
                     r"\d+\.\ds$")

RANGES = {"1-6x2": [1, 3, 5], "1,3,5-6": [1, 3, 5, 6]}
for _spec in RANGES:
    declare(f"range-{_spec}", lambda c, s=_spec: [c.scene, "--frames", s, "-o",
                                                  c.out / "shot.####.exr", "--spp", SPP,
                                                  "--seed", 3])


@pytest.mark.parametrize("spec", RANGES)
def test_frame_range_renders_exactly_those_frames(farm, spec):
    r, frames = farm[f"range-{spec}"], RANGES[spec]
    ok(r.result)
    names = [f"shot.{f:04d}.exr" for f in frames]
    assert files_in(r.out) == names

    lines = r.result.stderr.splitlines()
    wrote = [FRAME_LINE.match(line) for line in lines[:-1]]
    assert all(wrote), lines
    assert [Path(m[1]).name for m in wrote] == names, "one 'wrote' line per frame, in order"
    summary = SUMMARY.match(lines[-1])
    assert summary, lines[-1]
    assert summary.groups() == (str(len(frames)), str(len(frames)), "0", "0")

    for frame, name in zip(frames, names):
        image = r.image(name)
        assert (image.format, image.width, image.height) == ("openexr", 16, 16)
        assert image.meta["dl:frame"] == frame, name
        assert exr_attributes(r.out / name)["dl:frame"] == ("float", frame)
    # The lamp dims from frame to frame: every frame differs from the previous one, and darkens.
    pixels = [exr_pixels(r.out / n) for n in names]
    for a, b, pa, pb in zip(names, names[1:], pixels, pixels[1:]):
        assert not np.array_equal(pa, pb), f"{a} and {b} are the same image"
        # Over the pixels that see no lamp directly: at 2 spp a lamp's edge that the moving camera
        # brings into one sample of a pixel outweighs the dimming in the image mean.
        lit = (pa.max(axis=2) < 1.0) & (pb.max(axis=2) < 1.0)
        assert pb[lit].mean() < pa[lit].mean(), f"{b} is not darker than {a}"


PATTERNS = {
    "printf-04": ("shot.%04d.exr", "1-2", ["shot.0001.exr", "shot.0002.exr"]),
    "two-hashes": ("shot.##.exr", "1,10,100", ["shot.01.exr", "shot.10.exr", "shot.100.exr"]),
    "six-hashes": ("shot.######.exr", "7", ["shot.000007.exr"]),
    "one-hash": ("shot.#.exr", "9-10", ["shot.10.exr", "shot.9.exr"]),
    "printf-d": ("shot_%d.exr", "3", ["shot_3.exr"]),
}
for _id, (_pattern, _spec, _) in PATTERNS.items():
    declare(f"pattern-{_id}", lambda c, p=_pattern, s=_spec: [
        c.scene, "--frames", s, "-o", c.out / p, "--spp", 1, "-q"])


@pytest.mark.parametrize("id", PATTERNS)
def test_frame_number_padding(farm, id):
    r = farm[f"pattern-{id}"]
    ok(r.result)
    assert files_in(r.out) == PATTERNS[id][2]


declare("negative-frames", lambda c: [c.scene, "--frames", "-2--1", "-o", c.out / "shot.####.exr",
                                      "--spp", 1])


def test_negative_frames(farm):
    """Frames before the animation's first are legal: each gets a file of its own, named with a
    minus sign before the (zero-padded) digits, and its frame in dl:frame."""
    r = farm["negative-frames"]
    ok(r.result)
    names = files_in(r.out)
    assert len(names) == 2, names
    by_frame = {}
    for name in names:
        m = re.fullmatch(r"shot\.-(0{2,3})([12])\.exr", name)
        assert m, f"{name}: not a zero-padded negative frame number"
        by_frame[-int(m[2])] = name
    assert sorted(by_frame) == [-2, -1]
    assert len({len(n) for n in names}) == 1, "both frames padded alike"
    for frame, name in by_frame.items():
        image = r.image(name)
        assert image.meta["dl:frame"] == frame
        assert np.isfinite(image.pixels).all() and image.pixels.min() >= 0
    assert SUMMARY.match(r.result.stderr.splitlines()[-1])


declare("range-without-frame-number", lambda c: [c.scene, "--frames", "1-3", "-o",
                                                 c.out / "shot.exr", "--spp", 1])


def test_frame_range_needs_a_frame_number_in_the_output(farm):
    r = farm["range-without-frame-number"]
    error_line(r.result, "-o", "shot.exr")
    assert files_in(r.out) == []


BAD_RANGES = ["10-1", "1-10x0", "a-b", "", "1:10", "1-", ","]
for _spec in BAD_RANGES:
    declare(f"bad-range-{_spec}", lambda c, s=_spec: [c.scene, "--frames", s, "-o",
                                                      c.out / "shot.####.exr", "--spp", 1])


@pytest.mark.parametrize("spec", BAD_RANGES)
def test_malformed_frame_range_is_refused(farm, spec):
    r = farm[f"bad-range-{spec}"]
    error_line(r.result, "--frames")
    assert files_in(r.out) == []


declare("frame-then-frames", lambda c: [c.scene, "--frame", 2, "--frames", "1-3", "-o",
                                        c.out / "shot.####.exr"])
declare("frames-then-frame", lambda c: [c.scene, "--frames", "1-3", "--frame", 2, "-o",
                                        c.out / "shot.####.exr"])


@pytest.mark.parametrize("id", ["frame-then-frames", "frames-then-frame"])
def test_frame_and_frames_exclude_each_other(farm, id):
    r = farm[id]
    error_line(r.result, "--frame", "--frames")
    assert files_in(r.out) == []


# ------------------------------------------------------------------------------------------------
# 2. EXR: scene-linear float (or half), zip, typed metadata


declare("exr-typed", lambda c: [c.scene, "-o", c.out / "a.exr", "--spp", 3, "--seed", 5,
                                "--mode", "per-light", "--frame", 3, "--shadow-rays", 2])
SEED = 4  # of the renders compared with the EXR of run "linear"
# "linear" and "standard.png" are also the one-thread halves of the determinism test.
declare("linear", lambda c: [c.scene, "-o", c.out / "a.exr", "--spp", SPP, "--seed", SEED,
                             "--threads", 1])
declare("exr-half", lambda c: [c.scene, "-o", c.out / "a.exr", "--spp", SPP, "--seed", SEED,
                               "--half"])


def test_exr_is_float_zip_with_typed_metadata(farm):
    r = farm["exr-typed"]
    ok(r.result)
    exr, image = r.out / "a.exr", r.image("a.exr")
    assert (image.format, image.type) == ("openexr", "float")
    assert image.meta["compression"] == "zip"

    attributes = exr_attributes(exr)
    assert attributes["compression"] == ("compression", EXR_ZIP_COMPRESSION)
    assert attributes["channels"] == ("chlist", {"B": EXR_FLOAT, "G": EXR_FLOAT, "R": EXR_FLOAT})
    assert attributes["dl:spp"] == ("int", 3)
    assert attributes["dl:shadowRays"] == ("int", 2)
    assert attributes["dl:frame"] == ("float", 3.0)
    kind, seconds = attributes["dl:renderTimeSeconds"]
    assert kind == "float" and 0.0 <= seconds < 60.0
    assert attributes["dl:seed"] == ("string", "5")
    assert attributes["dl:mode"] == ("string", "per-light")
    assert attributes["dl:alpha"] == ("string", "tree")
    assert attributes["dl:colorspace"] == ("string", "scene-linear Rec.709")
    scene = r.args[1]
    assert attributes["dl:scene"] == ("string", str(scene))
    kind, command_line = attributes["dl:commandLine"]
    assert kind == "string"
    for given in ("--spp 3", "--seed 5", "--mode per-light", "--frame 3", "--shadow-rays 2",
                  f"-o {exr}", str(scene)):
        assert given in command_line, f"dl:commandLine lacks {given!r}: {command_line!r}"
    pixels = exr_pixels(exr)
    np.testing.assert_allclose(image.pixels, pixels, atol=1e-8)  # the decoder reads it right
    assert np.isfinite(pixels).all() and pixels.max() > 0.0


def test_exr_output_does_not_announce_a_config(farm):
    assert "OCIO" not in ok(farm["linear"].result).stderr


def test_half_exr(farm):
    full, half = farm["linear"], farm["exr-half"]
    ok(full.result), ok(half.result)
    assert (full.image("a.exr").type, half.image("a.exr").type) == ("float", "half")
    attributes = exr_attributes(half.out / "a.exr")
    assert attributes["channels"] == ("chlist", {"B": EXR_HALF, "G": EXR_HALF, "R": EXR_HALF})
    assert attributes["compression"] == ("compression", EXR_ZIP_COMPRESSION)
    assert attributes["dl:spp"] == ("int", SPP)
    # The same render rounded to half.
    pfull, phalf = exr_pixels(full.out / "a.exr"), exr_pixels(half.out / "a.exr")
    assert pfull.max() > 0.0
    np.testing.assert_array_equal(phalf, pfull.astype(np.float16).astype(np.float64))


# ------------------------------------------------------------------------------------------------
# 3. Display images through OpenColorIO


declare("builtin-frames", lambda c: [c.scene, "--frames", "1-3", "-o", c.out / "shot.####.png",
                                     "--spp", 1])


def test_builtin_config_is_announced_once(farm):
    r = farm["builtin-frames"]
    ok(r.result)
    assert files_in(r.out) == ["shot.0001.png", "shot.0002.png", "shot.0003.png"]
    lines = r.result.stderr.splitlines()
    announced = [line for line in lines if "OCIO" in line]
    assert len(announced) == 1, lines
    assert "built-in" in announced[0] and "'sRGB'" in announced[0] and "'Standard'" in announced[0]
    assert lines[0] == announced[0], "announced before the first frame"
    assert r.image("shot.0002.png").meta["dl:colorspace"] == "sRGB / Standard"


for _ext in (".png", ".tif", ".jpg"):
    declare(f"standard{_ext}", lambda c, e=_ext: [c.scene, "-o", c.out / f"a{e}", "--spp", SPP,
                                                  "--seed", SEED, "--threads", 1])
declare("raw.png", lambda c: [c.scene, "-o", c.out / "a.png", "--spp", SPP, "--seed", SEED,
                              "--display", "sRGB", "--view", "Raw"])
declare("raw.tif", lambda c: [c.scene, "-o", c.out / "a.tif", "--spp", SPP, "--seed", SEED,
                              "--view", "Raw"])
declare("exposed-raw.png", lambda c: [c.scene, "-o", c.out / "a.png", "--spp", SPP, "--seed", SEED,
                                      "--view", "Raw", "--exposure", 1])
declare("ocio-env", lambda c: ([c.scene, "-o", c.out / "a.png", "--spp", SPP, "--seed", SEED],
                               c.env_config))
declare("ocio-flag-over-env", lambda c: ([c.scene, "-o", c.out / "a.png", "--spp", 1,
                                          "--ocio-config", c.flag_config], c.env_config))
declare("ocio-flag", lambda c: [c.scene, "-o", c.out / "a.png", "--spp", 1,
                                "--ocio-config", c.flag_config])
declare("ocio-flag-display-view", lambda c: [c.scene, "-o", c.out / "a.png", "--spp", 1,
                                             "--ocio-config", c.flag_config,
                                             "--display", "FlagDisplay", "--view", "Standard"])


def linear_pixels(farm) -> np.ndarray:
    r = farm["linear"]
    ok(r.result)
    pixels = exr_pixels(r.out / "a.exr")
    assert (pixels > 0.1).any() and (pixels < 0.4).any()
    return pixels


# OCIO's CPU processor evaluates the sRGB curve with a fast approximate pow (relative error ~5e-4),
# visible at 16 bits.
OCIO_POW_ERROR = 5e-4


def test_standard_view_is_the_srgb_encoding(farm):
    """.png (8-bit), .tif (16-bit) and .jpg (8-bit, lossy) of the default view: sRGB-encoded."""
    encoded = srgb_encode(linear_pixels(farm))
    png, tif, jpg = (ok(farm[f"standard{e}"].result) and farm[f"standard{e}"].image(f"a{e}")
                     for e in (".png", ".tif", ".jpg"))
    assert (png.format, png.type) == ("png", "uint8")
    assert (tif.format, tif.type) == ("tiff", "uint16")
    assert (jpg.format, jpg.type) == ("jpeg", "uint8")
    np.testing.assert_allclose(png.pixels, encoded, atol=0.51 / 255)
    np.testing.assert_allclose(tif.pixels, encoded, rtol=OCIO_POW_ERROR, atol=0.51 / 65535)
    assert np.abs(jpg.pixels - encoded).mean() < 0.05, "the JPEG is not the sRGB encoding"


def test_raw_view_is_the_clamped_linear_values(farm):
    linear = linear_pixels(farm)
    clamped = np.clip(linear, 0.0, 1.0)
    png, tif = (ok(farm[f"raw{e}"].result) and farm[f"raw{e}"].image(f"a{e}")
                for e in (".png", ".tif"))
    np.testing.assert_allclose(png.pixels, clamped, atol=0.51 / 255)
    np.testing.assert_allclose(tif.pixels, clamped, atol=0.51 / 65535)
    assert png.meta["dl:colorspace"] == "sRGB / Raw"
    assert "view 'Raw'" in farm["raw.png"].result.stderr
    # Raw is not Standard: unencoded, the mid-tones are darker.
    assert png.pixels.mean() < srgb_encode(linear).mean() - 0.05


def test_exposure_doubles_the_linear_values(farm):
    doubled = np.minimum(1.0, 2.0 * np.clip(linear_pixels(farm), 0.0, None))
    assert (doubled == 1.0).any() and (doubled < 0.9).any()
    r = farm["exposed-raw.png"]
    ok(r.result)
    np.testing.assert_allclose(r.image("a.png").pixels, doubled, atol=0.51 / 255)


def test_ocio_from_the_environment(farm):
    r = farm["ocio-env"]
    line = ok(r.result).stderr.splitlines()[0]
    assert str(r.ocio) in line and "'EnvDisplay'" in line and "'Linear'" in line, line
    assert "built-in" not in r.result.stderr
    image = r.image("a.png")
    assert image.meta["dl:colorspace"] == "EnvDisplay / Linear"
    np.testing.assert_allclose(image.pixels, np.clip(linear_pixels(farm), 0, 1), atol=0.51 / 255)


@pytest.mark.parametrize("id", ["ocio-flag-over-env", "ocio-flag"])
def test_ocio_config_flag_is_used_and_wins_over_the_environment(farm, id):
    r = farm[id]
    line = ok(r.result).stderr.splitlines()[0]
    flag_config = r.args[r.args.index("--ocio-config") + 1]
    assert str(flag_config) in line and "'FlagDisplay'" in line, line
    assert "EnvDisplay" not in r.result.stderr and "built-in" not in r.result.stderr
    assert r.image("a.png").meta["dl:colorspace"] == "FlagDisplay / Linear"


def test_display_and_view_of_a_config_are_chosen(farm):
    r = farm["ocio-flag-display-view"]
    ok(r.result)
    assert "display 'FlagDisplay', view 'Standard'" in r.result.stderr
    assert r.image("a.png").meta["dl:colorspace"] == "FlagDisplay / Standard"


INVALID_CONFIGS = [f"{where}-{kind}" for where in ("flag", "env")
                   for kind in ("garbage", "missing")]
for _id in INVALID_CONFIGS:
    def _invalid(c, id=_id):
        config = c.garbage_config if id.endswith("garbage") else c.missing_config
        args = [c.scene, "-o", c.out / "a.png", "--spp", 1]
        return (args + ["--ocio-config", config], None) if id.startswith("flag") else (args, config)
    declare(f"invalid-config-{_id}", _invalid)


@pytest.mark.parametrize("id", INVALID_CONFIGS)
def test_invalid_ocio_config_is_refused_before_rendering(farm, id):
    r = farm[f"invalid-config-{id}"]
    config = r.args[-1] if id.startswith("flag") else r.ocio
    error_line(r.result, "--ocio-config" if id.startswith("flag") else "$OCIO", config)
    assert files_in(r.out) == []


MISSING_DISPLAY_VIEW = {
    "builtin-display": (False, ["--display", "Nope"], ["'Nope'", "sRGB"]),
    "builtin-view": (False, ["--view", "Nope"], ["'Nope'", "Standard, Raw"]),
    "config-display": (True, ["--display", "Nope"], ["'Nope'", "FlagDisplay, sRGB"]),
    "config-view": (True, ["--display", "sRGB", "--view", "Linear"],
                    ["'Linear'", "'sRGB'", "Standard, Raw"]),
}
for _id, (_config, _flags, _) in MISSING_DISPLAY_VIEW.items():
    declare(f"missing-{_id}", lambda c, config=_config, flags=_flags: [
        c.scene, "-o", c.out / "a.png", "--spp", 1,
        *(["--ocio-config", c.flag_config] if config else []), *flags])


@pytest.mark.parametrize("id", MISSING_DISPLAY_VIEW)
def test_missing_display_or_view_is_refused(farm, id):
    r = farm[f"missing-{id}"]
    error_line(r.result, *MISSING_DISPLAY_VIEW[id][2])
    assert files_in(r.out) == []


# ------------------------------------------------------------------------------------------------
# 4. Messages: progress, --quiet, statistics


PROGRESS = re.compile(r"^dlrender: frame \S+: +\d+\.\d% \S+ samples/s elapsed \S+s eta \S+s$")


# The one slow run (~3 s; started first, it overlaps the others): one thread, 32 luminaires,
# per-light.
declare("progress", lambda c: [LONG_SCENE, "-o", c.out / "long.exr", "--resolution", "64x64",
                               "--spp", 32, "--threads", 1, "--mode", "per-light"])


def test_progress_lines_of_a_long_render(farm):
    """Progress comes every 2 s, so a fast machine may print none; every line printed must have
    the progress format, and the last is the 'wrote' line."""
    r = farm["progress"]
    exr = r.out / "long.exr"
    lines = ok(r.result).stderr.splitlines()
    assert lines[-1].startswith(f"dlrender: wrote {exr}: 64x64, 32 spp, "), lines
    for line in lines[:-1]:
        assert PROGRESS.match(line), f"not a progress line: {line!r}"
    percents = [float(re.search(r"(\d+\.\d)%", line)[1]) for line in lines[:-1]]
    assert percents == sorted(percents) and all(0 <= p < 100 for p in percents)


declare("quiet", lambda c: [c.scene, "--frames", "1-2", "-o", c.out / "shot.####.png", "--spp", 1,
                            "--quiet"])


def test_quiet_prints_nothing_at_all(farm):
    r = farm["quiet"]
    assert (ok(r.result).stdout, r.result.stderr) == ("", "")
    assert files_in(r.out) == ["shot.0001.png", "shot.0002.png"]


declare("stats", lambda c: [c.scene, "--frames", "2-4", "-o", c.out / "shot.####.exr", "--spp", 3,
                            "--stats-json", c.out / "stats.json", "-q"])


def test_stats_json(farm):
    r = farm["stats"]
    ok(r.result)
    records = json.loads((r.out / "stats.json").read_text())
    assert isinstance(records, list) and len(records) == 3
    for frame, record in zip((2, 3, 4), records):
        assert record["frame"] == frame
        assert record["output"] == str(r.out / f"shot.{frame:04d}.exr")
        assert record["spp"] == 3
        assert record["camera_rays"] == 16 * 16 * 3
        assert isinstance(record["shadow_rays"], int) and record["shadow_rays"] > 0
        assert record["render_seconds"] >= 0
        assert record["rays_per_second"] > 0


# ------------------------------------------------------------------------------------------------
# 5. Determinism


# The one-thread renders are "linear" and "standard.png".
for _ext in ("exr", "png"):
    declare(f"threads-2.{_ext}", lambda c, e=_ext: [c.scene, "-o", c.out / f"a.{e}", "--spp", SPP,
                                                    "--seed", SEED, "--threads", 2])


def test_same_seed_bit_identical_with_one_and_two_threads(farm):
    one_exr, two_exr, one_png, two_png = (farm[id] for id in (
        "linear", "threads-2.exr", "standard.png", "threads-2.png"))
    for r in (one_exr, two_exr, one_png, two_png):
        ok(r.result)
    assert "--threads 1" in exr_attributes(one_exr.out / "a.exr")["dl:commandLine"][1]
    one, two = exr_pixels(one_exr.out / "a.exr"), exr_pixels(two_exr.out / "a.exr")
    assert one.max() > 0
    assert np.array_equal(one, two), "--threads 2 changes the EXR's pixels"
    assert np.array_equal(one_png.image("a.png").pixels, two_png.image("a.png").pixels), (
        "--threads 2 changes the PNG's pixels")


# ------------------------------------------------------------------------------------------------
# 6. Safe, idempotent writes


declare("skip-existing", lambda c: [c.scene, "--frames", "1-4", "-o", c.out / "shot.####.exr",
                                    "--spp", 1, "-q"])


def test_skip_existing(farm):
    first = farm["skip-existing"]
    ok(first.result)
    out = first.out
    complete, truncated, missing, kept = (out / f"shot.{f:04d}.exr" for f in (1, 2, 3, 4))
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in (complete, kept)}
    size = truncated.stat().st_size
    with truncated.open("r+b") as f:
        f.truncate(size // 2)
    missing.unlink()

    stats = out / "stats.json"
    args = [a for a in first.args if a != "-q"]
    result = ok(run(*args, "--skip-existing", "--stats-json", stats))
    for path, (data, mtime) in before.items():
        assert (path.read_bytes(), path.stat().st_mtime_ns) == (data, mtime), f"{path} was touched"
    lines = result.stderr.splitlines()
    for frame, path in ((1, complete), (4, kept)):
        assert any(f"frame {frame}" in line and str(path) in line and "skipped" in line
                   for line in lines), f"no 'skipped' line for frame {frame}: {lines}"
    for path in (truncated, missing):
        assert any(line.startswith(f"dlrender: wrote {path}: ") for line in lines), lines
    m = SUMMARY.match(lines[-1])
    assert m and m.groups() == ("4", "2", "2", "0"), lines[-1]
    assert [r["frame"] for r in json.loads(stats.read_text())] == [2, 3]

    assert truncated.stat().st_size > size // 2
    for frame, path in ((2, truncated), (3, missing)):  # complete again: every pixel decodes
        assert exr_attributes(path)["dl:frame"] == ("float", frame)
        assert np.isfinite(exr_pixels(path)).all()
    assert files_in(out) == [f"shot.{f:04d}.exr" for f in (1, 2, 3, 4)] + ["stats.json"]


def _failing_frame(c: Context) -> list:
    (c.out / "shot.0003.exr").mkdir()  # frame 3 cannot be moved into place
    return [c.scene, "--frames", "1-4", "-o", c.out / "shot.####.exr", "--spp", 1]


declare("failed-frame", _failing_frame)


def test_failed_frame_leaves_no_partial_file(farm):
    r = farm["failed-frame"]
    assert r.result.returncode == 1, r.result.stderr
    lines = r.result.stderr.splitlines()
    errors = [line for line in lines if line.startswith("dlrender: error: ")]
    assert len(errors) == 1, lines
    assert "frame 3" in errors[0] and "shot.0003.exr" in errors[0], errors[0]
    assert "directory" in errors[0].lower(), f"the error does not say why: {errors[0]!r}"
    m = SUMMARY.match(lines[-1])
    assert m and m.groups() == ("4", "3", "0", "1"), lines
    assert files_in(r.out) == [f"shot.{f:04d}.exr" for f in (1, 2, 3, 4)]
    assert (r.out / "shot.0003.exr").is_dir() and files_in(r.out / "shot.0003.exr") == []
    assert temp_leftovers(r.out) == []
    assert [r.image(f"shot.{f:04d}.exr").meta["dl:frame"] for f in (1, 2, 4)] == [1, 2, 4]


# ------------------------------------------------------------------------------------------------
# 7. Bad input: one line naming the flag, non-zero exit, no output


BAD_FLAGS = {
    "resolution-zero": (["--resolution", "0x16"], ["--resolution"]),
    "resolution-too-large": (["--resolution", "16385x16"], ["--resolution", "16385"]),
    "resolution-not-wxh": (["--resolution", "16"], ["--resolution", "16"]),
    "resolution-letters": (["--resolution", "axb"], ["--resolution"]),
    "exposure-nan": (["--exposure", "nan"], ["--exposure", "nan"]),
    "fps-zero": (["--fps", "0"], ["--fps"]),
    "variance-not-exr": (["--variance-out", "var.png"], ["--variance-out", "var.png"]),
}
for _id, (_flags, _) in BAD_FLAGS.items():
    declare(f"bad-{_id}", lambda c, flags=_flags: [
        c.scene, "-o", c.out / "a.exr", "--spp", 1,
        *(str(c.out / f) if f.endswith(".png") else f for f in flags)])


@pytest.mark.parametrize("id", BAD_FLAGS)
def test_bad_flag_is_refused(farm, id):
    r = farm[f"bad-{id}"]
    error_line(r.result, *BAD_FLAGS[id][1])
    assert files_in(r.out) == []


declare("bad-output-folder-under-a-file", lambda c: [c.scene, "-o", c.scene / "no/such/a.exr",
                                                     "--spp", 1])
declare("bad-output-extension", lambda c: [c.scene, "-o", c.out / "a.bmp", "--spp", 1])
declare("bad-output-unwritable", lambda c: [c.scene, "-o", "/proc/dlrender-test.exr", "--spp", 1])


@pytest.mark.parametrize("id, names", [
    # A missing folder is made (test_output_folders.py); one under a file cannot be.
    ("folder-under-a-file", ["-o", "is not a folder"]),
    ("extension", ["-o", "a.bmp"]),
    # /proc takes no new files even from root, whom permission bits do not stop.
    ("unwritable", ["/proc/dlrender-test.exr"]),
])
def test_bad_output_is_refused(farm, id, names):
    r = farm[f"bad-output-{id}"]
    error_line(r.result, *names, exit_code=None)
    assert files_in(r.out) == []
    assert not Path("/proc/dlrender-test.exr").exists()
