"""Shared fixtures of the end-to-end tests: the dlrender binary and a tiny scene."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DLRENDER = REPO_ROOT / "build" / "release" / "tools" / "dlrender"


def _binary(name: str, variable: str, default: Path, where: str) -> Path:
    """A tool's binary: $VARIABLE if set, else `default` (`where` says what that is). Fails,
    never skips, when it is missing."""
    from_env = os.environ.get(variable)
    binary = Path(from_env) if from_env else default
    if not binary.is_file() or not os.access(binary, os.X_OK):
        origin = f"${variable}" if from_env else where
        pytest.fail(
            f"{name} binary not found at {binary} ({origin}); build it with "
            f"'cmake --preset release && cmake --build --preset release --target {name}' "
            f"or point {variable} at an existing binary",
            pytrace=False,
        )
    return binary.resolve()


@pytest.fixture(scope="session")
def dlrender() -> Path:
    """The dlrender binary: $DLRENDER if set, else the release build's."""
    return _binary("dlrender", "DLRENDER", DEFAULT_DLRENDER, "the default path")


def tiny_scene_description() -> dict:
    """16x12 pixels: a floor quad facing up, lit by a one-sided emissive quad above it facing
    down. Returns a fresh dict on every call."""
    return {
        "directlight": 1,
        "camera": {"position": [0, 1, 3], "look_at": [0, 0, 0], "up": [0, 1, 0],
                   "fov_y": 40, "resolution": [16, 12]},
        "materials": {"white": {"albedo": [0.7, 0.7, 0.7]},
                      "black": {"albedo": [0, 0, 0]}},
        "shapes": [
            # edge1 x edge2 = (0, 4, 0): the floor's front faces up.
            {"type": "quad", "name": "floor", "corner": [-1, 0, -1], "edge1": [0, 0, 2],
             "edge2": [2, 0, 0], "material": "white"},
            # edge1 x edge2 = (0, -0.25, 0): the lamp emits downwards only.
            {"type": "quad", "name": "lamp", "corner": [-0.25, 1.5, -0.25], "edge1": [0.5, 0, 0],
             "edge2": [0, 0, 0.5], "material": "black", "emission": [10, 9, 8]},
        ],
    }


@pytest.fixture(scope="session")
def tiny_description():
    """A function returning a fresh copy of the tiny scene's description, to edit."""
    return tiny_scene_description


@pytest.fixture
def tiny_scene(tmp_path: Path) -> Path:
    """Path of a small valid scene file (16x12) in a folder of its own inside tmp_path."""
    folder = tmp_path / "tiny"
    folder.mkdir()
    path = folder / "tiny.json"
    path.write_text(json.dumps(tiny_scene_description(), indent=2))
    return path


@pytest.fixture(scope="session")
def dlfit(dlrender: Path) -> Path:
    """The dlfit binary: $DLFIT if set, else the one beside dlrender."""
    return _binary("dlfit", "DLFIT", dlrender.parent / "dlfit", "beside dlrender")
