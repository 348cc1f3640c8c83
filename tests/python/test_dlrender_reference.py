"""End-to-end tests of dlrender's reference data for the alpha fit and of the `fitted` strategy:
--reference-data, --reference-pixels, --reference-samples and --alpha fitted:PARAMS.json.

The .dlref files are parsed here with struct at the offsets of docs/alpha_fitting.md, independently
of the library's reader. Everything is tiny (at most 16x16 pixels, a few hundred reference pixels);
independent runs go concurrently, as in test_dlrender.py, since starting dlrender costs more than
the work.
"""

from __future__ import annotations

import json
import math
import os
import re
import struct
import subprocess
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from cli_checks import error_line, files_in
from oiio_images import read_image

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENES = REPO_ROOT / "scenes"
JOBS = (os.cpu_count() or 2) + 1
PARAMETER_NAMES = ["estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle",
                   "sun", "floor"]

# ------------------------------------------------------------------------------------------------
# Running dlrender


def run(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout)


def run_many(commands: list[list]) -> list[subprocess.CompletedProcess]:
    with ThreadPoolExecutor(max_workers=JOBS) as pool:
        return list(pool.map(lambda c: run(*c), commands))


def ok(result: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert result.returncode == 0, f"{result.args} failed ({result.returncode}): {result.stderr}"
    return result


# ------------------------------------------------------------------------------------------------
# The .dlref file, read at the offsets of docs/alpha_fitting.md

# magic, version, features, lights, settings, samples, scene hash, tree leaf size, lanes
# (version 3); then the lanes' parents and each luminaire's lane (int32 each)
HEADER = struct.Struct("<8sIIIIQQII")
# The settings word of dlrender's default densities (auto, solid-angle), by mode: each byte is the
# enumerator + 1 (docs/alpha_fitting.md).
DEFAULT_SETTINGS = {"union": 0x030402, "sun+union": 0x030403}
RECORD = struct.Struct("<iiiI3f")  # frame, x, y, reserved, position; then 1 + lanes tree terms
ENTRY = struct.Struct("<I6ffdd")  # flags, features, tree_below, m1, m2
assert (HEADER.size, RECORD.size, ENTRY.size) == (48, 28, 48)
UNDEFINED = -1.0
ESTIMATE, POWER, DISTANCE, COS_RECEIVER, COS_LUMINAIRE, SOLID_ANGLE = range(6)  # feature order


@dataclass
class Entry:
    flags: int
    features: tuple[float, ...]
    tree_below: float
    m1: float
    m2: float

    @property
    def contributes(self) -> bool:
        return bool(self.flags & 1)

    @property
    def is_sun(self) -> bool:
        return bool(self.flags & 2)


@dataclass
class Record:
    frame: int
    x: int
    y: int
    reserved: int
    position: tuple[float, float, float]
    terms: tuple[float, ...]  # the sun's, then each lane's
    entries: list[Entry]


@dataclass
class Dlref:
    version: int
    features: int
    lights: int
    reserved: int
    samples: int
    scene_hash: str
    tree_leaf_size: int
    lane_parent: list[int]
    lane_of: list[int]
    records: list[Record]


def read_dlref(path: Path) -> Dlref:
    """Parses a .dlref of version 3, asserting the layout: the magic and a size of exactly
    48 + 4 (lanes + lights) + records * (28 + 4 (1 + lanes) + lights * 48) bytes."""
    data = path.read_bytes()
    assert len(data) >= HEADER.size, f"{path}: {len(data)} bytes, shorter than the header"
    (magic, version, features, lights, reserved, samples, scene_hash, leaf_size,
     lanes) = HEADER.unpack_from(data, 0)
    assert magic == b"DLREFDAT", f"{path}: magic {magic!r}"
    assert version == 3, f"{path}: version {version}"
    assert lights >= 1, f"{path}: {lights} luminaires per record"
    at = HEADER.size
    lane_parent = list(struct.unpack_from(f"<{lanes}i", data, at))
    at += 4 * lanes
    lane_of = list(struct.unpack_from(f"<{lights}i", data, at))
    at += 4 * lights
    terms = struct.Struct(f"<{1 + lanes}f")
    record_size = RECORD.size + terms.size + lights * ENTRY.size
    body = len(data) - at
    assert body % record_size == 0, (
        f"{path}: {body} bytes after the header, records of {record_size}")
    records = []
    for _ in range(body // record_size):
        frame, x, y, record_reserved, *position = RECORD.unpack_from(data, at)
        at += RECORD.size
        record_terms = terms.unpack_from(data, at)
        at += terms.size
        entries = []
        for _ in range(lights):
            flags, *values, tree_below, m1, m2 = ENTRY.unpack_from(data, at)
            at += ENTRY.size
            entries.append(Entry(flags, tuple(values), tree_below, m1, m2))
        records.append(Record(frame, x, y, record_reserved, tuple(position), record_terms,
                              entries))
    assert at == len(data)
    return Dlref(version, features, lights, reserved, samples, f"{scene_hash:016x}", leaf_size,
                 lane_parent, lane_of, records)


def check_dlref(ref: Dlref, *, lights: int, samples: int, width: int, height: int,
                frame: int | None = None, sun: int | None = None,
                sun_in_union: bool = True) -> None:
    """Everything docs/alpha_fitting.md promises of one frame's file."""
    settings = DEFAULT_SETTINGS["union" if sun_in_union else "sun+union"]
    assert (ref.version, ref.features, ref.lights, ref.reserved, ref.samples) == (
        3, 6, lights, settings, samples)
    # The light tree's lanes: parents before children, every luminaire but the sun in one.
    assert ref.tree_leaf_size == 1 and len(ref.lane_of) == lights
    assert all(-1 <= p < i for i, p in enumerate(ref.lane_parent)), ref.lane_parent
    assert all((lane == -1) == (i == sun) for i, lane in enumerate(ref.lane_of)), ref.lane_of
    assert re.fullmatch(r"[0-9a-f]{16}", ref.scene_hash) and ref.scene_hash != "0" * 16
    assert ref.records, "no records"
    for r in ref.records:
        if frame is not None:
            assert r.frame == frame
        assert 0 <= r.x < width and 0 <= r.y < height, (r.x, r.y)
        assert r.reserved == 0
        assert all(math.isfinite(v) for v in r.position) and r.position != (0.0, 0.0, 0.0)
        assert all(math.isfinite(v) and (v >= 0 or v == -1) for v in r.terms), r.terms
        assert len(r.entries) == lights
        for i, e in enumerate(r.entries):
            assert e.flags & ~3 == 0, f"unknown flag bits {e.flags:#x}"
            assert 0 <= e.tree_below <= 1 and (not e.is_sun or e.tree_below == 0)
            assert e.is_sun == (i == sun), f"luminaire {i}: sun flag {e.is_sun}"
            if e.is_sun and not sun_in_union:
                assert not e.contributes, "the sun contributes in sun+union"
            assert all(math.isfinite(v) and (v >= 0 or v == UNDEFINED) for v in e.features), e
            assert math.isfinite(e.m1) and math.isfinite(e.m2) and e.m1 >= 0
            assert e.m2 >= e.m1 * e.m1 * (1 - 1e-9), (e.m1, e.m2)
            if not e.contributes:
                assert (e.m1, e.m2) == (0.0, 0.0), "moments on a luminaire that does not contribute"
            elif e.is_sun:
                assert [e.features[k] for k in (DISTANCE, COS_LUMINAIRE, SOLID_ANGLE)] == [
                    UNDEFINED] * 3, e.features
            else:
                assert UNDEFINED not in e.features, e.features


def pixel_count(ref: Dlref) -> int:
    return len({(r.x, r.y) for r in ref.records})


# ------------------------------------------------------------------------------------------------
# Scenes and parameter files


def write_json(path: Path, content) -> Path:
    path.write_text(json.dumps(content, indent=2) if not isinstance(content, str) else content)
    return path


def small_copy(name: str, folder: Path, width: int, height: int) -> Path:
    description = json.loads((SCENES / name).read_text())
    description["camera"]["resolution"] = [width, height]
    return write_json(folder / name, description)


def params(**overrides) -> dict:
    """A params.json as dlfit writes it, with parameters far from the default `estimate`."""
    p = {"estimate": 0.6, "power": 0.4, "distance": -1.5, "cos_receiver": 0.8,
         "cos_luminaire": 1.2, "solid_angle": 0.5, "sun": 2.0, "floor": 0.02}
    p.update(overrides)
    return {"parameters": {k: v for k, v in p.items() if v is not None},
            "objective": {"before": 2.0, "after": 1.0}}


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    out.mkdir()
    return out


# ------------------------------------------------------------------------------------------------
# 1. The file


def test_reference_data_has_the_documented_layout(dlrender, tiny_scene, folder):
    out = folder / "tiny.dlref"
    result = ok(run(dlrender, tiny_scene, "--reference-data", out, "--reference-pixels", 200,
                    "--reference-samples", 8, "--seed", 3))
    assert files_in(folder) == ["tiny.dlref"], "reference data alone: no image"
    ref = read_dlref(out)
    check_dlref(ref, lights=2, samples=8, width=16, height=12, frame=1)  # the lamp's 2 triangles
    # Rays that miss give no record: the floor takes a fifth of the tiny scene's view.
    assert 20 < len(ref.records) < 100
    assert pixel_count(ref) > 20, "the pixels are drawn at random"
    # The lamp faces the floor: on it, its triangles light every point, with the same power
    # feature everywhere and a distance feature no less than the lamp's height.
    entries = [e for r in ref.records for e in r.entries if e.contributes]
    assert len(entries) > len(ref.records)
    assert {e.features[POWER] for e in entries} == {entries[0].features[POWER]}
    assert entries[0].features[POWER] > 0
    assert min(e.features[DISTANCE] for e in entries) >= 1.5 - 1e-6
    assert sum(e.m1 > 0 for e in entries) > len(ref.records)
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and re.fullmatch(
        rf"dlrender: wrote {re.escape(str(out))}: {len(ref.records)} records of 2 luminaires, "
        r"8 samples each, \d+\.\d\d s", lines[0]), lines


@pytest.mark.parametrize("mode", ["union", "sun+union"])
def test_the_sun_is_flagged_and_out_of_the_union_in_sun_plus_union(dlrender, folder, mode):
    scene = small_copy("sunroom.json", folder, 16, 12)
    out = folder / "sun.dlref"
    # Enough pixels for the thin sunlit stripe on the floor (some 0.3 % of the view) to get some.
    ok(run(dlrender, scene, "--mode", mode, "--reference-data", out, "--reference-pixels", 4000,
           "--reference-samples", 1, "-q"))
    ref = read_dlref(out)
    # Eight ceiling quads of two triangles, then the sun.
    check_dlref(ref, lights=17, samples=1, width=16, height=12, sun=16,
                sun_in_union=mode == "union")
    sun_records = [r.entries[16] for r in ref.records]
    if mode == "union":
        assert any(e.contributes for e in sun_records)
        assert any(e.m1 > 0 for e in sun_records), "no reference pixel in the sunlit stripe"
    else:
        assert not any(e.contributes or e.m1 or e.m2 for e in sun_records)


def test_one_file_per_frame_with_its_frame_number(dlrender, folder):
    scene = small_copy("cornell2_anim.json", folder, 12, 12)
    result = ok(run(dlrender, scene, "--frames", "2-8x3", "--reference-data",
                    folder / "ref.####.dlref", "--reference-pixels", 64, "--reference-samples", 2))
    names = [f"ref.{f:04d}.dlref" for f in (2, 5, 8)]
    assert files_in(folder) == sorted(["cornell2_anim.json", *names])
    refs = {}
    for frame, name in zip((2, 5, 8), names):
        refs[frame] = read_dlref(folder / name)
        check_dlref(refs[frame], lights=2, samples=2, width=12, height=12, frame=frame)
    # The frames are the animation's: lamp_warm (luminaire 1) dims over the shot, so its power
    # feature falls from frame to frame, while lamp_cool's stays.
    def power(frame: int, i: int) -> set[float]:
        return {r.entries[i].features[POWER] for r in refs[frame].records
                if r.entries[i].contributes}
    assert all(len(power(f, i)) == 1 for f in refs for i in (0, 1))
    warm = [power(f, 1).pop() for f in (2, 5, 8)]
    assert warm[0] > warm[1] > warm[2] > 0, warm
    assert power(2, 0) == power(5, 0) == power(8, 0)
    assert result.stderr.splitlines()[-1].startswith("dlrender: 3 frames: 3 rendered, 0 skipped")


def test_skip_existing_skips_a_complete_file_and_redoes_a_truncated_one(dlrender, folder):
    scene = small_copy("cornell2_anim.json", folder, 12, 12)
    args = [dlrender, scene, "--frames", "1-3", "--reference-data", folder / "ref.####.dlref",
            "--reference-pixels", 64, "--reference-samples", 2]
    ok(run(*args, "-q"))
    complete, truncated, missing = (folder / f"ref.{f:04d}.dlref" for f in (1, 2, 3))
    original = {p: p.read_bytes() for p in (complete, truncated, missing)}
    mtime = complete.stat().st_mtime_ns
    with truncated.open("r+b") as f:
        f.truncate(truncated.stat().st_size - 10)
    missing.unlink()

    result = ok(run(*args, "--skip-existing"))
    lines = result.stderr.splitlines()
    assert any("frame 1" in line and str(complete) in line and "skipped" in line
               for line in lines), lines
    assert complete.stat().st_mtime_ns == mtime, "a complete file was rewritten"
    for path in (truncated, missing):
        assert any(line.startswith(f"dlrender: wrote {path}: ") for line in lines), lines
        assert path.read_bytes() == original[path], "redone, the same seed gives the same data"
    assert lines[-1].startswith("dlrender: 3 frames: 2 rendered, 1 skipped, 0 failed")


def test_same_seed_same_bytes_at_any_thread_count(dlrender, folder):
    scene = small_copy("cornell2.json", folder, 16, 16)
    runs = {(seed, threads): folder / f"s{seed}-t{threads}.dlref"
            for seed, threads in ((5, 1), (5, 2), (5, 7), (6, 2))}
    for result in run_many([[dlrender, scene, "--seed", seed, "--threads", threads, "-q",
                             "--reference-data", out, "--reference-pixels", 300,
                             "--reference-samples", 4] for (seed, threads), out in runs.items()]):
        ok(result)
    data = {key: path.read_bytes() for key, path in runs.items()}
    assert data[(5, 1)] == data[(5, 2)] == data[(5, 7)]
    assert data[(6, 2)] != data[(5, 2)], "the seed matters"
    check_dlref(read_dlref(runs[(5, 1)]), lights=2, samples=4, width=16, height=16)


def test_output_image_and_reference_data_together(dlrender, tiny_scene, folder):
    image, ref, stats = folder / "tiny.exr", folder / "tiny.dlref", folder / "stats.json"
    result = ok(run(dlrender, tiny_scene, "-o", image, "--reference-data", ref, "--spp", 2,
                    "--reference-pixels", 50, "--reference-samples", 3, "--stats-json", stats))
    assert files_in(folder) == ["stats.json", "tiny.dlref", "tiny.exr"]
    lines = result.stderr.splitlines()
    assert lines[0].startswith(f"dlrender: wrote {image}: 16x12, 2 spp")
    assert lines[1].startswith(f"dlrender: wrote {ref}: ")
    data = read_dlref(ref)
    check_dlref(data, lights=2, samples=3, width=16, height=12)
    (frame,) = json.loads(stats.read_text())
    assert frame["output"] == str(image) and frame["reference_data"] == str(ref)
    assert frame["reference_records"] == len(data.records)
    assert frame["reference_samples"] == 3
    picture = read_image(image)
    assert (picture.width, picture.height) == (16, 12) and picture.pixels.mean() > 0


# ------------------------------------------------------------------------------------------------
# 2. --alpha fitted:PARAMS.json


def test_fitted_alpha_renders_and_is_recorded_in_the_metadata(dlrender, folder):
    scene = small_copy("cornell2.json", folder, 16, 16)
    p = write_json(folder / "params.json", params())
    runs = {name: (folder / f"{name}.exr", folder / f"{name}.var.exr", extra) for name, extra in (
        ("fitted", ["--alpha", f"fitted:{p}", "--seed", 1]),
        ("per-light", ["--mode", "per-light", "--seed", 2]))}
    for result in run_many([[dlrender, scene, "-o", image, "--variance-out", variance,
                             "--spp", 256, *extra] for image, variance, extra in runs.values()]):
        ok(result)
    fitted, per_light = ({"image": read_image(image), "variance": read_image(variance)}
                         for image, variance, _ in runs.values())
    assert fitted["image"].meta["dl:alpha"] == f"fitted:{p}"
    assert fitted["image"].meta["dl:mode"] == "union"
    assert np.isfinite(fitted["image"].pixels).all() and fitted["image"].pixels.min() >= 0
    # Unbiased: the image means agree with per-light's, channel by channel, within a normal bound
    # for a false-alarm rate of 0.001 over the three channels (estimator_test has the thorough
    # comparisons; this one checks that the tool passes the parameters on).
    z = 3.59
    n = fitted["image"].pixels[..., 0].size
    for c in range(3):
        a, b = fitted["image"].pixels[..., c].mean(), per_light["image"].pixels[..., c].mean()
        va = fitted["variance"].pixels[..., c].sum() / n**2
        vb = per_light["variance"].pixels[..., c].sum() / n**2
        assert abs(a - b) <= z * math.sqrt(va + vb), (
            f"channel {c}: {a} vs {b}, variances {va}, {vb}")


def test_fitted_alpha_ignores_the_false_zero_guard_flag(dlrender, folder):
    scene = small_copy("cornell2.json", folder, 8, 8)
    p = write_json(folder / "params.json", params(floor=0.001, estimate=3.0))
    a, b = folder / "guard.exr", folder / "noguard.exr"
    for result in run_many([[dlrender, scene, "-o", a, "--alpha", f"fitted:{p}", "--spp", 4],
                            [dlrender, scene, "-o", b, "--alpha", f"fitted:{p}", "--spp", 4,
                             "--no-false-zero-guard"]]):
        ok(result)
    assert np.array_equal(read_image(a).pixels, read_image(b).pixels)


# ------------------------------------------------------------------------------------------------
# 3. Refusals: exit status 2, one line naming the flag (and the file), nothing written


@dataclass
class Refusal:
    id: str
    args: list  # after the scene; {dir} is the case's folder
    names: list  # in the error line; {dir} as above
    exit_code: int = 2


REFUSALS = [
    Refusal("variance-without-image",
            ["--reference-data", "{dir}/ref.dlref", "--variance-out", "{dir}/var.exr"],
            ["--variance-out", "-o"]),
    Refusal("fitted-without-file", ["-o", "{dir}/out.exr", "--alpha", "fitted"],
            ["--alpha", "fitted"]),
    Refusal("fitted-empty-path", ["-o", "{dir}/out.exr", "--alpha", "fitted:"], ["--alpha"]),
    Refusal("fitted-missing-file", ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/missing.json"],
            ["--alpha", "{dir}/missing.json"]),
    Refusal("fitted-floor-zero", ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/floor0.json"],
            ["--alpha", "{dir}/floor0.json", "floor"]),
    Refusal("fitted-floor-above-one",
            ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/floor2.json"],
            ["--alpha", "{dir}/floor2.json", "floor"]),
    Refusal("fitted-missing-parameter",
            ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/no_distance.json"],
            ["--alpha", "{dir}/no_distance.json", "distance"]),
    Refusal("fitted-unknown-parameter",
            ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/typo.json"],
            ["--alpha", "{dir}/typo.json", "cos_reciever"]),
    Refusal("fitted-not-json", ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/broken.json"],
            ["--alpha", "{dir}/broken.json"]),
    Refusal("fitted-number-overflow",
            ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/overflow.json"],
            ["--alpha", "{dir}/overflow.json"]),
    Refusal("fitted-params-is-a-folder",
            ["-o", "{dir}/out.exr", "--alpha", "fitted:{dir}/folder.json"],
            ["--alpha", "{dir}/folder.json"]),
    Refusal("reference-wrong-extension", ["--reference-data", "{dir}/x.bin"],
            ["--reference-data", "{dir}/x.bin", ".dlref"]),
    Refusal("reference-no-frame-number",
            ["--frames", "1-3", "--reference-data", "{dir}/ref.dlref"],
            ["--reference-data", "{dir}/ref.dlref", "####"]),
    # A missing folder is made (test_output_folders.py); one under a file cannot be.
    Refusal("reference-folder-under-a-file", ["--reference-data", "{dir}/tiny.json/no/ref.dlref"],
            ["--reference-data", "{dir}/tiny.json", "is not a folder"]),
    Refusal("reference-pixels-zero",
            ["--reference-data", "{dir}/r.dlref", "--reference-pixels", "0"],
            ["--reference-pixels", "0"]),
    Refusal("reference-pixels-too-many",
            ["--reference-data", "{dir}/r.dlref", "--reference-pixels", str(2**24 + 1)],
            ["--reference-pixels"]),
    Refusal("reference-samples-not-a-number",
            ["--reference-data", "{dir}/r.dlref", "--reference-samples", "abc"],
            ["--reference-samples", "abc"]),
    Refusal("reference-samples-zero",
            ["--reference-data", "{dir}/r.dlref", "--reference-samples", "0"],
            ["--reference-samples"]),
    Refusal("no-output-at-all", ["--spp", "1"], ["-o", "--reference-data"]),
]

PARAMS_FILES = {
    "floor0.json": params(floor=0),
    "floor2.json": params(floor=2),
    "no_distance.json": params(distance=None),
    "typo.json": {"parameters": {**params()["parameters"], "cos_reciever": 1.0}},
    "broken.json": '{"parameters": {"estimate": 1,',
    "overflow.json": json.dumps(params()).replace('"power": 0.4', '"power": 1e999'),
}


@pytest.fixture(scope="module")
def error_runs(dlrender, tiny_description, tmp_path_factory) -> dict:
    """id -> (case folder, result) of every REFUSALS case, run concurrently."""
    prepared = {}
    for case in REFUSALS:
        case_dir = tmp_path_factory.mktemp(case.id)
        scene = write_json(case_dir / "tiny.json", tiny_description())
        for name, content in PARAMS_FILES.items():
            write_json(case_dir / name, content)
        (case_dir / "folder.json").mkdir()
        args = [a.replace("{dir}", str(case_dir)) for a in case.args]
        prepared[case.id] = (case_dir, [dlrender, scene, *args])
    results = run_many([command for _, command in prepared.values()])
    return {id: (case_dir, result)
            for (id, (case_dir, _)), result in zip(prepared.items(), results)}


@pytest.mark.parametrize("case", REFUSALS, ids=lambda c: c.id)
def test_refusal(error_runs, case):
    case_dir, result = error_runs[case.id]
    error_line(result, *[n.replace("{dir}", str(case_dir)) for n in case.names],
               exit_code=case.exit_code)
    written = sorted(set(files_in(case_dir)) - {"tiny.json", "folder.json", *PARAMS_FILES})
    assert written == [], f"files left although dlrender refused: {written}"


def test_a_folder_in_the_way_is_refused_before_any_work(dlrender, tiny_scene, folder):
    """A folder where the one .dlref should be is a bad --reference-data: refused before the
    scene is rendered (exit 2), with or without --skip-existing; the folder is left alone."""
    (folder / "ref.dlref").mkdir()
    for extra in ([], ["--skip-existing"]):
        result = run(dlrender, tiny_scene, "--reference-data", folder / "ref.dlref",
                     "--reference-pixels", 16, "--reference-samples", 1, *extra)
        error_line(result, "--reference-data", folder / "ref.dlref", "not a regular file")
        assert files_in(folder) == ["ref.dlref"] and (folder / "ref.dlref").is_dir()


def test_skip_existing_with_a_folder_in_the_way_fails_the_frame(dlrender, tiny_scene, folder):
    """In a frame range, a folder where one frame's .dlref should be is not a complete file: that
    frame is redone, fails to move into place, and dlrender says so (exit 1), without crashing;
    the other frame is written."""
    (folder / "ref.0002.dlref").mkdir()
    result = run(dlrender, tiny_scene, "--frames", "1-2", "--reference-data", folder / "ref.####.dlref",
                 "--reference-pixels", 16, "--reference-samples", 1, "--skip-existing", "-q")
    assert result.returncode == 1, f"exit status {result.returncode}: {result.stderr!r}"
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dlrender: error: frame 2: "), lines
    assert str(folder / "ref.0002.dlref") in lines[0]
    assert files_in(folder) == ["ref.0001.dlref", "ref.0002.dlref"], "a temporary file was left"


def test_settings_word_and_the_warning_on_a_mismatch(dlrender, dlfit, tmp_path):
    """The header records the mode and densities; dlfit carries them into params.json, and
    dlrender warns, once, when it renders with parameters fitted to other settings."""
    scene = REPO_ROOT / "scenes" / "cornell2.json"
    data = tmp_path / "area.dlref"
    ok(run(dlrender, scene, "--resolution", "16x12", "--reference-data", data, "--reference-pixels",
           300, "--triangle-sampling", "area", "--sphere-sampling", "visible", "-q"))
    assert read_dlref(data).reserved == 2 | 1 << 8 | 2 << 16  # union, area, visible
    params = tmp_path / "params.json"
    ok(run(dlfit, data, "-o", params, "-q"))
    assert json.loads(params.read_text())["data"]["gathered_with"] == {
        "mode": "union", "triangle_sampling": "area", "sphere_sampling": "visible"}
    same = ok(run(dlrender, scene, "--resolution", "16x12", "--spp", 1, "--alpha",
                  f"fitted:{params}", "--triangle-sampling", "area", "--sphere-sampling",
                  "visible", "-o", tmp_path / "same.exr"))
    assert "warning" not in same.stderr
    other = ok(run(dlrender, scene, "--resolution", "16x12", "--spp", 1, "--alpha",
                   f"fitted:{params}", "-o", tmp_path / "other.exr"))
    warnings = [line for line in other.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "union, area, visible" in warnings[0] and \
        "union, auto, solid-angle" in warnings[0], other.stderr


def test_a_fit_knows_its_scene(dlrender, dlfit, tiny_scene, tmp_path):
    """The .dlref header holds the scene's hash (dl:sceneHash); dlfit carries each scene and its
    luminaire count into params.json; dlrender says so once when the fit is from another scene,
    and refuses one fitted to another luminaire count, before writing anything."""
    data = tmp_path / "tiny.dlref"
    image = tmp_path / "probe.exr"
    ok(run(dlrender, tiny_scene, "--reference-data", data, "--reference-pixels", 200, "-o", image,
           "--spp", 1, "-q"))
    scene_hash = read_image(image).meta["dl:sceneHash"]
    assert read_dlref(data).scene_hash == scene_hash
    params = tmp_path / "params.json"
    ok(run(dlfit, data, "-o", params, "-q"))
    assert json.loads(params.read_text())["data"]["scenes"] == [{"hash": scene_hash, "lights": 2}]

    def render(scene: Path, out: str) -> subprocess.CompletedProcess:
        return run(dlrender, scene, "--spp", 1, "--alpha", f"fitted:{params}", "-o", tmp_path / out)

    assert "warning" not in ok(render(tiny_scene, "same.exr")).stderr
    # The same luminaires in another file (another hash): rendered, with one warning.
    moved = tmp_path / "moved.json"
    moved.write_text(tiny_scene.read_text().replace('"fov_y": 40', '"fov_y": 41'))
    warnings = [line for line in ok(render(moved, "moved.exr")).stderr.splitlines()
                if "warning" in line]
    assert len(warnings) == 1 and "another scene" in warnings[0] and scene_hash in warnings[0], \
        warnings
    # Other luminaires: refused, naming both counts, and nothing written.
    other = REPO_ROOT / "scenes" / "cornell32.json"
    result = render(other, "other.exr")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert lines[-1].startswith("dlrender: error: --alpha:") and "2 luminaires" in lines[-1] \
        and "cornell32.json has" in lines[-1], lines
    assert not (tmp_path / "other.exr").exists()
