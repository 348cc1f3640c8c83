"""dlrender on hostile scene input (issue 15), one table row per case: malformed files, wrong
types, numeric edges, paths (symlink loops and escapes, FIFOs, long names), deep nesting and a
frame of an animation that cannot be traced. A refusal must be exit 1 with exactly one
"dlrender: error:" line, no signal, no hang and no output file; an accepted edge renders with
exit 0 and finite pixels."""

from __future__ import annotations

import json
import os
import struct
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from conftest import tiny_scene_description
from oiio_images import read_image

TIMEOUT = 60  # seconds: generous, only a hang exceeds it

# --- Scene builders: each writes its files into `folder` and returns the scene to render -------


def _json(folder: Path, text: str, name: str = "scene.json") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _scene(folder: Path, edit: Callable[[dict], None] | None = None) -> Path:
    description = tiny_scene_description()
    if edit:
        edit(description)
    return _json(folder, json.dumps(description))


def _set(*keys, value):
    """An edit setting description[k0][k1]... = value."""
    def edit(d: dict) -> None:
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return edit


def _with_shape(shape: dict) -> Callable[[dict], None]:
    return lambda d: d["shapes"].append(shape)


TRIANGLE_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


def _symlink_loop(folder: Path) -> Path:
    (folder / "a.json").symlink_to("b.json")
    (folder / "b.json").symlink_to("a.json")
    return folder / "a.json"


def _shape_loop(folder: Path) -> Path:
    (folder / "a.obj").symlink_to("b.obj")
    (folder / "b.obj").symlink_to("a.obj")
    return _scene(folder, _with_shape({"type": "obj", "file": "a.obj"}))


def _fifo_scene(folder: Path) -> Path:
    os.mkfifo(folder / "fifo.json")
    return folder / "fifo.json"


def _fifo_shape(folder: Path) -> Path:
    os.mkfifo(folder / "fifo.obj")
    return _scene(folder, _with_shape({"type": "obj", "file": "fifo.obj"}))


def _shape_escape(folder: Path) -> Path:
    (folder.parent / "outside.obj").write_text(TRIANGLE_OBJ)
    (folder / "link.obj").symlink_to(folder.parent / "outside.obj")
    return _scene(folder, _with_shape({"type": "obj", "file": "link.obj"}))


def _mtllib_escape(folder: Path) -> Path:
    (folder.parent / "outside.mtl").write_text("newmtl m\nKd 0.5 0.5 0.5\n")
    (folder / "link.mtl").symlink_to(folder.parent / "outside.mtl")
    (folder / "m.obj").write_text("mtllib link.mtl\n" + TRIANGLE_OBJ.replace("f ", "usemtl m\nf "))
    return _scene(folder, _with_shape({"type": "obj", "file": "m.obj"}))


def _gltf(folder: Path, gltf: dict, name: str = "t.gltf") -> Path:
    """A scene with a glTF shape: `gltf` plus one triangle in an embedded buffer."""
    positions = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    base = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"uri": "t.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
    }
    base.update(gltf)
    (folder / "t.bin").write_bytes(positions)
    (folder / name).write_text(json.dumps(base))
    return _scene(folder, _with_shape({"type": "gltf", "file": name}))


def _gltf_deep(folder: Path) -> Path:
    path = _gltf(folder, {})
    text = (folder / "t.gltf").read_text()
    deep = "[" * 20000 + "]" * 20000
    (folder / "t.gltf").write_text(text.replace('"nodes": [{"mesh": 0}]', '"nodes": [{"mesh": 0, "extras": ' + deep + "}]"))
    return path


def _glb_long_chunk(folder: Path) -> Path:
    """A GLB whose BIN chunk declares more bytes than the file holds."""
    document = json.dumps({
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"byteLength": 36}], "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
    }).encode()
    document += b" " * (-len(document) % 4)
    binary = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
    total = 12 + 8 + len(document) + 8 + len(binary)
    data = (b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(document)) + b"JSON" + document
            + struct.pack("<I", 4000) + b"BIN\0" + binary)
    (folder / "t.glb").write_bytes(data)
    return _scene(folder, _with_shape({"type": "gltf", "file": "t.glb"}))


def _light(intensity: float) -> dict:
    return {"nodes": [{"mesh": 0, "extensions": {"KHR_lights_punctual": {"light": 0}}}],
            "extensionsUsed": ["KHR_lights_punctual"],
            "extensions": {"KHR_lights_punctual": {"lights": [{"type": "directional", "intensity": intensity}]}}}


def _animated_camera(folder: Path) -> Path:
    """Three frames; at frame 2 the camera sits on its look_at."""
    def edit(d: dict) -> None:
        d["animation"] = {"frames": [1, 3], "tracks": [{"target": "camera.position", "keys": [
            [1, [0, 1, 3]], [2, [0, 0, 0]], [3, [0, 1, 2]]]}]}
    return _scene(folder, edit)


REFUSED = {
    # malformed
    "invalid JSON": lambda f: _json(f, '{"directlight": 1, "camera": {'),
    "empty file": lambda f: _json(f, ""),
    "top level array": lambda f: _json(f, "[1, 2]"),
    "duplicate key": lambda f: _json(f, json.dumps(tiny_scene_description())[:-1] + ', "shapes": []}'),
    # wrong types
    "camera a number": lambda f: _scene(f, _set("camera", value=1)),
    "position a string": lambda f: _scene(f, _set("camera", "position", value="here")),
    "glTF mesh index a string": lambda f: _gltf(f, {"nodes": [{"mesh": "zero"}]}),
    # numeric edges
    "scale 1e20": lambda f: _scene(f, lambda d: d["shapes"][1].update(transform={"scale": 1e20})),
    "sphere radius 1e19": lambda f: _scene(f, _with_shape({"type": "sphere", "center": [0, 0, 0], "radius": 1e19})),
    "camera at 3e38": lambda f: _scene(f, _set("camera", "position", value=[0, 0, 3e38])),
    "emission 1e16": lambda f: _scene(f, _set("shapes", 1, "emission", value=[1e16, 1, 1])),
    "sun irradiance 1e35": lambda f: _scene(f, _set("sun", value={"direction": [0, 1, 0], "irradiance": [1e35, 1, 1]})),
    "sun diameter 1e-20": lambda f: _scene(f, _set("sun", value={"direction": [0, 1, 0], "irradiance": [1, 1, 1],
                                                                 "angular_diameter": 1e-20})),
    "glTF light 1e300": lambda f: _gltf(f, _light(1e300)),
    # paths
    "scene symlink loop": _symlink_loop,
    "shape symlink loop": _shape_loop,
    "5000-character path": lambda f: _scene(f, _with_shape({"type": "obj", "file": "a" * 5000 + ".obj"})),
    "shape symlink leaving the folder": _shape_escape,
    "mtllib symlink leaving the folder": _mtllib_escape,
    "FIFO scene": _fifo_scene,
    "FIFO shape": _fifo_shape,
    "scene a directory": lambda f: (f / "dir.json").mkdir() or f / "dir.json",
    "GLB chunk past the end": _glb_long_chunk,
    # nesting
    "JSON nested 20000 deep": lambda f: _json(
        f, json.dumps(tiny_scene_description())[:-1] + ', "x": ' + "[" * 20000 + "]" * 20000 + "}"),
    "glTF extras nested 20000 deep": _gltf_deep,
}


def _run(dlrender: Path, scene: Path, out: Path, *flags: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(dlrender), str(scene), "--spp", "2", "-o", str(out), *flags],
                          capture_output=True, text=True, timeout=TIMEOUT)


def _error_lines(result: subprocess.CompletedProcess) -> list[str]:
    return [line for line in result.stderr.splitlines() if line.startswith("dlrender: error:")]


@pytest.mark.parametrize("case", list(REFUSED))
def test_refused(case: str, dlrender: Path, tmp_path: Path):
    folder = tmp_path / "scene"
    folder.mkdir()
    scene = REFUSED[case](folder)
    out = tmp_path / "out" / "image.exr"
    out.parent.mkdir()
    result = _run(dlrender, scene, out)
    assert result.returncode == 1, f"{case}: exit {result.returncode}; stderr: {result.stderr[-2000:]!r}"
    errors = _error_lines(result)
    assert len(errors) == 1, f"{case}: {result.stderr[-2000:]!r}"
    assert len(errors[0]) < 600, errors[0]
    # Every other line is dlrender's own (a warning), never an unprefixed library message.
    assert all(line.startswith("dlrender: ") for line in result.stderr.splitlines()), result.stderr[-2000:]
    assert list(out.parent.iterdir()) == [], f"{case}: left {list(out.parent.iterdir())}"


def test_a_frame_that_cannot_be_traced_fails_alone(dlrender: Path, tmp_path: Path):
    scene = _animated_camera(tmp_path)
    result = _run(dlrender, scene, tmp_path / "f.####.exr", "--frames", "1-3")
    assert result.returncode == 1, result.stderr
    errors = _error_lines(result)
    assert len(errors) == 1 and "frame 2" in errors[0] and "camera" in errors[0], result.stderr
    assert sorted(p.name for p in tmp_path.glob("f.*")) == ["f.0001.exr", "f.0003.exr"]


ACCEPTED = {
    "ordinary scene": lambda f: _scene(f),
    "emission 1e15": lambda f: _scene(f, _set("shapes", 1, "emission", value=[1e15, 1e15, 1e15])),
    "sun irradiance 1e10": lambda f: _scene(f, _set("sun", value={"direction": [0, 1, 0.2], "irradiance": [1e10, 1e10, 1e10]})),
    "sun diameter 0.001": lambda f: _scene(f, _set("sun", value={"direction": [0, 1, 0.2], "irradiance": [1e5, 1e5, 1e5],
                                                                 "angular_diameter": 0.001})),
    # A floor reaching 1e16 seen from 3e15 away: inside the bound of 1e17, and no power overflows.
    "floor scaled 1e16": lambda f: _scene(f, lambda d: (
        d["shapes"][0].update(transform={"scale": 1e16}),
        d["camera"].update(position=[0, 1e15, 3e15]))),
    "glTF light 1e10": lambda f: _gltf(f, _light(1e10)),
    "symlink inside the folder": lambda f: (
        (f / "meshes").mkdir(), (f / "meshes" / "t.obj").write_text(TRIANGLE_OBJ),
        (f / "t.obj").symlink_to("meshes/t.obj"),
        _scene(f, _with_shape({"type": "obj", "file": "t.obj"})))[-1],
}


@pytest.mark.parametrize("case", list(ACCEPTED))
def test_accepted_edges_render_finite_pixels(case: str, dlrender: Path, tmp_path: Path):
    folder = tmp_path / "scene"
    folder.mkdir()
    scene = ACCEPTED[case](folder)
    out = tmp_path / "image.exr"
    result = _run(dlrender, scene, out, "--variance-out", str(tmp_path / "variance.exr"))
    assert result.returncode == 0, f"{case}: {result.stderr[-2000:]!r}"
    assert _error_lines(result) == []
    for image in (out, tmp_path / "variance.exr"):
        pixels = read_image(image).pixels
        assert np.isfinite(pixels).all(), f"{case}: {image.name} has non-finite pixels"
