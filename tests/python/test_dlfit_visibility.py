"""dlfit's tree x visibility family end to end (docs/alpha_fitting.md, "Tree x visibility"):
dlfit's default on dlrender's version 3 data writes a "visibility" grid that dlrender renders
with and dlfit --evaluate reads; its flags and refusals are one line naming the flag or file;
dlrender refuses a grid of another tree naming the parameters file."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from cli_checks import error_line


def run(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=timeout)


def ok(result: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert result.returncode == 0, f"{result.args} failed ({result.returncode}): {result.stderr}"
    return result


@pytest.fixture
def data(dlrender, tiny_scene, tmp_path) -> Path:
    path = tmp_path / "tiny.dlref"
    ok(run(dlrender, tiny_scene, "--mode", "union", "--reference-data", path,
           "--reference-pixels", 300, "--reference-samples", 8, "-q"))
    return path


def test_the_default_family_is_a_grid_that_renders(dlrender, dlfit, tiny_scene, data, tmp_path):
    params = tmp_path / "params.json"
    ok(run(dlfit, data, "-o", params, "--grid", 3, "--smoothness", 0.5, "-q"))
    fit = json.loads(params.read_text())
    assert "parameters" not in fit and fit["version"] == 2
    grid = fit["visibility"]
    cells = grid["cells"][0] * grid["cells"][1] * grid["cells"][2]
    assert max(grid["cells"]) == 3 and len(grid["log_weights"]) == cells * (grid["lanes"] + 1)
    assert all(a < b for a, b in zip(grid["min"], grid["max"]))
    assert fit["objective_after"] <= fit["objective_before"]
    assert (fit["grid"], fit["smoothness"]) == (3, 0.5)
    assert fit["data"]["scenes"][0]["lights"] == 2
    # dlfit --evaluate reads it back: the objective of the fit on its own data.
    evaluation = json.loads(ok(run(dlfit, data, "--evaluate", params)).stdout)
    assert evaluation["objective"] == pytest.approx(fit["objective_after"], rel=1e-6)
    image = tmp_path / "fitted.exr"
    result = ok(run(dlrender, tiny_scene, "--mode", "union", "--alpha", f"fitted:{params}",
                    "--spp", 2, "-o", image))
    assert "warning" not in result.stderr and image.exists()
    # --family features still fits the six exponents from the same data.
    features = tmp_path / "features.json"
    ok(run(dlfit, data, "-o", features, "--family", "features", "--max-iterations", 5, "-q"))
    assert "parameters" in json.loads(features.read_text())


@pytest.mark.parametrize("flags, names", [
    (["--family", "grid"], ["--family", "grid"]),
    (["--grid", "0"], ["--grid"]),
    (["--grid", "17"], ["--grid"]),
    (["--smoothness", "-1"], ["--smoothness"]),
    (["--smoothness", "nan"], ["--smoothness"]),
    (["--family", "visibility", "--hold", "sun"], ["--hold"]),
    (["--family", "features", "--grid", "4"], ["--grid"]),
])
def test_bad_flags_are_refused_before_any_work(dlfit, data, tmp_path, flags, names):
    out = tmp_path / "p.json"
    error_line(run(dlfit, data, "-o", out, *flags), *names, program="dlfit")
    assert not out.exists()


def test_older_data_is_refused_for_the_visibility_family(dlfit, data, tmp_path):
    # A version 2 file made from the version 3 one (docs/alpha_fitting.md's layouts).
    b = data.read_bytes()
    lanes, lights = int.from_bytes(b[44:48], "little"), int.from_bytes(b[16:20], "little")
    body = b[48 + 4 * (lanes + lights):]
    record = 28 + 4 * (1 + lanes) + 48 * lights
    v2 = bytearray(b[:40])
    v2[8:12] = (2).to_bytes(4, "little")
    for at in range(0, len(body), record):
        v2 += body[at:at + 16]
        for i in range(lights):
            entry = bytearray(body[at + 28 + 4 * (1 + lanes) + 48 * i:][:48])
            entry[28:32] = bytes(4)  # tree_below: a reserved 0 in version 2
            v2 += entry
    old = tmp_path / "v2.dlref"
    old.write_bytes(bytes(v2))
    out = tmp_path / "p.json"
    line = error_line(run(dlfit, old, "-o", out, "--family", "visibility"), str(old), "positions",
                      exit_code=1, program="dlfit")
    assert "--family features" in line
    assert not out.exists()
    # The default (auto) falls back to the six features on such data.
    ok(run(dlfit, old, "-o", out, "--max-iterations", 3, "-q"))
    assert "parameters" in json.loads(out.read_text())


def test_a_grid_of_another_tree_is_refused_naming_the_file(dlrender, dlfit, tiny_scene, data,
                                                           tmp_path):
    params = tmp_path / "params.json"
    ok(run(dlfit, data, "-o", params, "--grid", 2, "-q"))
    fit = json.loads(params.read_text())
    grid = fit["visibility"]
    grid["lanes"] += 1
    cells = grid["cells"][0] * grid["cells"][1] * grid["cells"][2]
    grid["log_weights"] = [0.0] * (cells * (grid["lanes"] + 1))
    del fit["data"]  # no recorded scene: only the tree can tell
    other = tmp_path / "other.json"
    other.write_text(json.dumps(fit))
    out = tmp_path / "out.exr"
    error_line(run(dlrender, tiny_scene, "--mode", "union", "--alpha", f"fitted:{other}",
                   "--spp", 1, "-o", out), str(other), "lanes", exit_code=1)
    assert not out.exists()
    # And a malformed grid is refused before anything, naming the file and the key.
    grid["log_weights"] = grid["log_weights"][:-1]
    other.write_text(json.dumps(fit))
    error_line(run(dlrender, tiny_scene, "--alpha", f"fitted:{other}", "-o", out), str(other),
               "log_weights", exit_code=2)
    assert not out.exists()
