"""End-to-end tests of `dlbatch fit`: the real dlrender and dlfit on a real LocalCluster, on
scenes/cornell32.json at 32x24 pixels with little reference data and few samples, and the
refusals and failures it must report: a bad command line, a failing dlfit, a failed validation
frame. The report's MSEs are checked against the images read back with numpy.

About 30 s on two cores: one full run, one run whose dlfit fails, one whose fitted render of
one frame fails, and the refused command lines (no cluster).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dlbatch.fit import FitError, load_params
from oiio_images import read_images
from test_dlbatch import run_dlbatch

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENE = REPO_ROOT / "scenes" / "cornell32.json"
PARAMETERS = {"estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle",
              "sun", "floor"}
SMALL = ["--resolution", "32x24", "--reference-pixels", "256", "--reference-samples", "8",
         "--max-iterations", "30", "--ground-truth-spp", "64", "--workers", "2"]


def fit_args(dlrender: Path, dlfit: Path, params: Path, *options, frames: str = "1-2",
             spp_list: str = "1,4") -> list:
    return ["fit", SCENE, "--frames", frames, "-o", params, "--dlrender", dlrender,
            "--dlfit", dlfit, "--spp-list", spp_list, *SMALL, *options]


def numbers(value, path: str = "report") -> list[tuple[str, float]]:
    """Every number in a JSON value, with where it is."""
    if isinstance(value, bool):
        return []
    if isinstance(value, (int, float)):
        return [(path, value)]
    if isinstance(value, dict):
        return [n for k, v in value.items() for n in numbers(v, f"{path}.{k}")]
    if isinstance(value, list):
        return [n for i, v in enumerate(value) for n in numbers(v, f"{path}[{i}]")]
    return []


# ------------------------------------------------------------------------------------------------
# The whole of it, once


@pytest.fixture(scope="module")
def fitted(dlrender, dlfit, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("fit")
    result = run_dlbatch(*fit_args(dlrender, dlfit, out / "params.json"), timeout=120)
    return out, result


def test_fit_runs_every_phase(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    for phase in ("[1/4] reference data", "[2/4] dlfit", "[3/4] validation", "[4/4] wrote"):
        assert f"dlbatch: fit: {phase}" in result.stderr, result.stderr
    assert re.search(r"^dlbatch: fit: 4 spp, 2 frames: estimate MSE \S+", result.stderr, re.M)
    assert re.search(r"^dlbatch: fit: fitted .*equal spp.*equal time", result.stderr, re.M)
    assert "dlbatch: error" not in result.stderr
    work = out / "params.json.work"
    assert sorted(p.name for p in (work / "reference").iterdir()) == \
        ["ref.0001.dlref", "ref.0002.dlref"]
    assert not list(out.glob(".*tmp*")), "a temporary file was left"


def test_params_are_dlfits_and_finite(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    params = json.loads((out / "params.json").read_text())
    assert set(params["parameters"]) == PARAMETERS
    assert all(math.isfinite(v) for v in params["parameters"].values())
    assert 0.001 <= params["parameters"]["floor"] <= 1
    for key in ("objective_before", "objective_after", "objective_uniform"):
        assert math.isfinite(params[key]) and params[key] > 0
    # Levenberg-Marquardt starts at the estimate strategy and never goes uphill.
    assert params["objective_after"] <= params["objective_before"]
    assert params["data"]["bytes"] == sum(
        p.stat().st_size for p in (out / "params.json.work" / "reference").glob("*.dlref"))


def test_report_has_every_figure(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    for key in ("format", "version", "scene", "frames", "validation_frames", "params", "workdir",
                "settings", "reference_data", "fit", "ground_truth", "validation", "summary",
                "failed", "conclusion", "plot", "wall_seconds"):
        assert key in report, key
    assert report["scene"] == str(SCENE) and report["frames"] == [1, 2]
    assert report["failed"] == []
    settings = report["settings"]
    assert (settings["seed"], settings["ground_truth_seed"], settings["validation_seed"]) == \
        (0, 1, 2)
    assert settings["spp_list"] == [1, 4] and settings["ground_truth_spp"] == 64
    params = json.loads((out / "params.json").read_text())
    fit = report["fit"]
    assert fit["parameters"] == params["parameters"]
    for key in ("objective_before", "objective_after", "predicted_variance_before",
                "predicted_variance_after"):
        assert fit[key] == params[key]
    assert fit["data"] == params["data"] and fit["seconds"] > 0
    assert report["reference_data"]["bytes"] == params["data"]["bytes"]
    assert report["ground_truth"]["mean_variance"] > 0
    # Every figure is a finite number (and none is missing: no nulls in a clean run).
    text = (out / "params.report.json").read_text()
    assert "null" not in text.replace('"max_iterations": 30', ""), text
    for where, value in numbers(report):
        assert math.isfinite(value), where
    assert isinstance(report["conclusion"], str) and len(report["conclusion"]) > 40


def test_report_figures_agree(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    entries = report["validation"]
    assert [e["spp"] for e in entries] == [1, 4]
    for e in entries:
        assert e["frames"] == [1, 2]
        for method in ("estimate", "fitted"):
            m = e[method]
            assert m["mse"] > 0 and m["seconds_per_frame"] > 0
            assert m["mse"] == pytest.approx(np.mean([f["mse"] for f in m["per_frame"]]))
            assert m["seconds_per_frame"] == pytest.approx(
                np.mean([f["seconds"] for f in m["per_frame"]]))
        est, fit = e["estimate"], e["fitted"]
        assert e["equal_spp_ratio"] == pytest.approx(est["mse"] / fit["mse"])
        assert e["equal_time_ratio"] == pytest.approx(
            est["mse"] * est["seconds_per_frame"] / (fit["mse"] * fit["seconds_per_frame"]))
    # More samples, less error, for both methods.
    for method in ("estimate", "fitted"):
        assert entries[1][method]["mse"] < entries[0][method]["mse"], method
    summary = report["summary"]
    for key, ratio in (("equal_spp", "equal_spp_ratio"), ("equal_time", "equal_time_ratio")):
        geometric = math.exp(np.mean([math.log(e[ratio]) for e in entries]))
        assert summary[key]["ratio"] == pytest.approx(geometric)
        low, high = summary[key]["range"]
        assert low <= summary[key]["ratio"] <= high
        assert summary[key]["mse_reduction"] == pytest.approx(1 - 1 / geometric)
    # The conclusion states the verdict, whichever it is.
    assert re.match(r"fitted (helps|helps only at equal (spp|time)|does not help|makes no "
                    r"difference worth having)", report["conclusion"]), report["conclusion"]


def test_mse_matches_the_images(fitted):
    """The MSE oiiotool measured is numpy's over the same images; the renders are what the
    report says they are: held-out seeds, the ground truth per-light."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    v = out / "params.json.work" / "validation"
    truth, variance, estimate, fitted_ = read_images(
        v / "truth.0002.exr", v / "truth.variance.0002.exr", v / "estimate.spp0001.0002.exr",
        v / "fitted.spp0004.0002.exr")
    entries = {e["spp"]: e for e in report["validation"]}
    for image, spp, method in ((estimate, 1, "estimate"), (fitted_, 4, "fitted")):
        (frame,) = [f for f in entries[spp][method]["per_frame"] if f["frame"] == 2]
        mse = np.mean((image.pixels - truth.pixels) ** 2)
        assert frame["mse"] == pytest.approx(mse, rel=1e-4)
        assert image.meta["dl:seed"] == "2" and image.meta["dl:spp"] == spp
        assert image.meta["dl:mode"] == "union"
    assert fitted_.meta["dl:alpha"] == f"fitted:{out / 'params.json'}"
    assert estimate.meta["dl:alpha"] == "estimate"
    assert truth.meta["dl:mode"] == "per-light" and truth.meta["dl:seed"] == "1"
    assert truth.meta["dl:spp"] == 64
    # The report's mean variance is over both frames; frame 2's is within it of frame 1's.
    assert report["ground_truth"]["mean_variance"] == pytest.approx(variance.pixels.mean(),
                                                                    rel=0.5)


def test_plot_is_a_png(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    plot = out / "params.report.png"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    info = subprocess.run(["oiiotool", "--info", plot], capture_output=True, text=True,
                          timeout=30)
    assert info.returncode == 0, info.stderr
    m = re.search(r":\s+(\d+) x\s+(\d+), [34] channel", info.stdout)
    assert m and (int(m[1]), int(m[2])) == (1000, 420), info.stdout


# ------------------------------------------------------------------------------------------------
# Refused command lines: one message naming the flag or file, exit status 2, nothing written


@pytest.mark.parametrize("change, message", [
    ({"frames": "1-"}, "--frames: frame range '1-'"),
    ({"frames": "1:4"}, "--frames: frame range '1:4': ':' is ambiguous"),
    ({"options": ["--validation-frames", "x"]}, "--validation-frames: frame range 'x'"),
    ({"options": ["--spp-list", "1,x"]}, "--spp-list: '1,x': 'x' is not a whole number"),
    ({"options": ["--spp-list", "0,4"]}, "--spp-list: '0,4': 0 is not at least 1"),
    ({"options": ["--spp-list", "4,4"]}, "--spp-list: '4,4' names a sample count twice"),
    ({"options": ["--spp-list", ""]}, "--spp-list: '': '' is not a whole number"),
    ({"scene": "missing.json"}, "scene missing.json does not exist"),
    ({"output": "params.txt"}, "-o: params.txt: expected the parameters' .json file"),
    ({"options": ["--dlfit", "/nonexistent/dlfit"]},
     "--dlfit: /nonexistent/dlfit is not an executable file"),
    ({"extra": ["--alpha", "power"]}, "dlrender flag --alpha after '--' is set by dlbatch"),
    ({"extra": ["--spp", "8"]}, "dlrender flag --spp after '--' is set by dlbatch; use --spp-list"),
])
def test_refused_command_lines(dlrender, dlfit, tmp_path, monkeypatch, change, message):
    monkeypatch.chdir(tmp_path)
    case = {"scene": SCENE, "frames": "1-2", "output": "params.json", "options": [],
            "extra": [], **change}
    result = run_dlbatch("fit", case["scene"], "--frames", case["frames"], "-o", case["output"],
                         "--dlrender", dlrender, "--dlfit", dlfit, *case["options"],
                         "--", *case["extra"], timeout=30)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("dlbatch: error: "), result.stderr
    assert message in lines[0], lines[0]
    assert list(tmp_path.iterdir()) == [], "a refused command line wrote something"


def test_load_params_refuses_what_dlrender_would(tmp_path):
    path = tmp_path / "params.json"
    for text, message in (("{", "no readable parameters"),
                          ('{"parameters": {}}', "no 'parameters' object"),
                          ('{"parameters": {"floor": NaN}}', "parameters.floor is nan"),
                          ('{"parameters": {"sun": "1"}}', "parameters.sun is '1'")):
        path.write_text(text)
        with pytest.raises(FitError, match=re.escape(message)):
            load_params(str(path))


# ------------------------------------------------------------------------------------------------
# Failures: dlfit, and one validation frame


def test_failing_dlfit_leaves_no_params(dlrender, tmp_path):
    fake = tmp_path / "dlfit"
    fake.write_text("#!/bin/sh\necho 'dlfit: error: ref.0001.dlref: not a reference data file "
                    "(bad magic)' >&2\nexit 1\n")
    fake.chmod(0o755)
    out = tmp_path / "out"
    result = run_dlbatch(*fit_args(dlrender, fake, out / "params.json", frames="1"),
                         timeout=60)
    assert result.returncode == 1, result.stderr
    (line,) = [line for line in result.stderr.splitlines() if "error" in line]
    assert line.startswith("dlbatch: error: dlfit failed (exit status 1): dlfit: error: "
                           "ref.0001.dlref: not a reference data file (bad magic) (log: "), line
    assert sorted(p.name for p in out.iterdir()) == ["params.json.work"]
    log = Path(re.search(r"\(log: (.*)\)$", line)[1])
    assert log.name == "dlfit.log" and "bad magic" in log.read_text()


def test_failed_validation_frame_is_reported(dlrender, dlfit, tmp_path):
    """A dlrender that fails the fitted render of frame 2: the report lists it, compares the
    methods on frame 1 alone, says so in its conclusion, and the exit status is 1."""
    wrapper = tmp_path / "dlrender"
    wrapper.write_text(f"""#!/bin/sh
case " $* " in
  *" --alpha fitted:"*" --frames 2 "*|*" --frames 2 "*" --alpha fitted:"*)
    echo "dlrender: error: frame 2: injected failure" >&2; exit 1;;
esac
exec {dlrender} "$@"
""")
    wrapper.chmod(0o755)
    out = tmp_path / "out"
    result = run_dlbatch(*fit_args(wrapper, dlfit, out / "params.json", "--chunk", "1",
                                   "--retries", "0", spp_list="1"), timeout=90)
    assert result.returncode == 1, result.stderr
    assert re.search(r"^dlbatch: error: validation fitted-1spp frames 2: frame 2: injected "
                     r"failure \(log: .*fitted-1spp\.chunk002\.0002-0002\.try1\.log\)$",
                     result.stderr, re.M), result.stderr
    report = json.loads((out / "params.report.json").read_text())
    (failure,) = report["failed"]
    assert failure["render"] == "fitted-1spp" and failure["frames"] == [2]
    assert "injected failure" in failure["error"]
    (entry,) = report["validation"]
    assert entry["frames"] == [1]
    assert [f["frame"] for f in entry["estimate"]["per_frame"]] == [1]
    assert "1 validation render of a frame failed" in report["conclusion"]
    assert (out / "params.json").is_file() and (out / "params.report.png").is_file()
