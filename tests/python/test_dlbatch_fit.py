"""End-to-end tests of `dlbatch fit`: the real dlrender and dlfit on a real LocalCluster, on
scenes/cornell32.json at 32x24 pixels with little reference data and few samples, and the
refusals and failures it must report: a bad command line, a failing dlfit, a failed validation
frame with a failing held-out evaluation. The report's MSEs are checked against OpenImageIO's
ImageBufAlgo.compare, its relMSE and median pixel errors against numpy on the images read
back, its held-out prediction against dlfit --evaluate; the conclusion's verdicts against the
report's figures.

About 25 s on two idle cores (35 s beside a build): one full run, one run whose dlfit fails, one whose fitted render of
one frame and held-out evaluation fail, and the refused command lines (no cluster).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from dlbatch import fit_report
from dlbatch.fit import FitError, load_params
from oiio_images import ImageReadError, read_images
from test_dlbatch import run_dlbatch

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENE = REPO_ROOT / "scenes" / "cornell32.json"
PARAMETERS = {"estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle",
              "sun", "floor"}
SMALL = ["--resolution", "32x24", "--reference-pixels", "256", "--reference-samples", "8",
         "--max-iterations", "30", "--ground-truth-spp", "64", "--workers", "2"]
METRICS = ("mse", "relmse", "median_error")
RATIO_KEYS = {"mse": ("equal_spp_ratio", "equal_time_ratio"),
              "relmse": ("relmse_equal_spp_ratio", "relmse_equal_time_ratio"),
              "median_error": ("median_error_equal_spp_ratio", "median_error_equal_time_ratio")}
NAMES = {"mse": "image MSE", "relmse": "relMSE", "median_error": "median pixel error"}
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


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


def nulls(value, path: str = "report") -> list[str]:
    """Where a JSON value holds null."""
    if value is None:
        return [path]
    if isinstance(value, dict):
        return [n for k, v in value.items() for n in nulls(v, f"{path}.{k}")]
    if isinstance(value, list):
        return [n for i, v in enumerate(value) for n in nulls(v, f"{path}[{i}]")]
    return []


def metric_summary(report: dict, metric: str) -> dict:
    return report["summary"] if metric == "mse" else report["summary"][metric]


def oiio_mse(truth: Path, image: Path) -> float:
    """RMS error squared, from OpenImageIO's ImageBufAlgo.compare: its own arithmetic on the
    files, not dlbatch's numpy."""
    import OpenImageIO as oiio

    a, b = oiio.ImageBuf(str(image)), oiio.ImageBuf(str(truth))
    assert a.read() and b.read(), f"{a.geterror()} {b.geterror()}"
    # Thresholds no pixel reaches: `error` then means that the comparison itself failed.
    result = oiio.ImageBufAlgo.compare(a, b, 1e30, 1e30)
    assert not result.error, oiio.geterror()
    return float(result.rms_error) ** 2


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
    assert re.search(r"^dlbatch: fit: 4 spp, 2 frames: estimate MSE \S+ relMSE \S+ median \S+",
                     result.stderr, re.M)
    assert re.search(r"^dlbatch: fit: held-out prediction \(\d+ records of 2 frames \(1-2\)\): "
                     r"predicted variance \S+ at the start, \S+ fitted$", result.stderr, re.M)
    assert re.search(r"^dlbatch: fit: fitted against estimate: predicted variance on held-out "
                     r".*equal spp.*equal time", result.stderr, re.M)
    assert "dlbatch: error" not in result.stderr
    work = out / "params.json.work"
    assert sorted(p.name for p in (work / "reference").iterdir()) == \
        ["ref.0001.dlref", "ref.0002.dlref"]
    assert sorted(p.name for p in (work / "heldout").iterdir()) == \
        ["evaluate.fitted.json", "evaluate.start.json", "ref.0001.dlref", "ref.0002.dlref"]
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
                "settings", "reference_data", "fit", "heldout", "ground_truth", "validation",
                "summary", "failed", "conclusion", "plot", "wall_seconds"):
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
    truth = report["ground_truth"]
    for key in ("mean_variance", "mean_relative_variance", "median_luminance_variance",
                "share_of_smallest_mse", "share_of_smallest_relmse",
                "share_of_smallest_median_error"):
        assert truth[key] > 0, key
    for e in report["validation"]:
        for key in ("time_ratio", *(k for keys in RATIO_KEYS.values() for k in keys)):
            assert e[key] > 0, key
    for metric in METRICS:
        for view in ("equal_spp", "equal_time"):
            assert metric_summary(report, metric)[view]["ratio"] > 0, (metric, view)
    # Every figure is a finite number, and none is missing: the only null of a clean run is
    # the held-out prediction's error.
    assert nulls(report) == ["report.heldout.error"], nulls(report)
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
            assert m["seconds_per_frame"] > 0
            for metric in METRICS:
                assert m[metric] > 0
                assert m[metric] == pytest.approx(np.mean([f[metric] for f in m["per_frame"]]))
            assert m["seconds_per_frame"] == pytest.approx(
                np.mean([f["seconds"] for f in m["per_frame"]]))
        est, fit = e["estimate"], e["fitted"]
        assert e["time_ratio"] == pytest.approx(fit["seconds_per_frame"] / est["seconds_per_frame"])
        for metric, (spp_key, time_key) in RATIO_KEYS.items():
            assert e[spp_key] == pytest.approx(est[metric] / fit[metric])
            assert e[time_key] == pytest.approx(
                est[metric] * est["seconds_per_frame"] / (fit[metric] * fit["seconds_per_frame"]))
    # More samples, less error, for both methods and every metric.
    for method in ("estimate", "fitted"):
        for metric in METRICS:
            assert entries[1][method][metric] < entries[0][method][metric], (method, metric)
    for metric, keys in RATIO_KEYS.items():
        summary = metric_summary(report, metric)
        reduction = "mse_reduction" if metric == "mse" else "reduction"
        for view, ratio in zip(("equal_spp", "equal_time"), keys):
            geometric = math.exp(np.mean([math.log(e[ratio]) for e in entries]))
            assert summary[view]["ratio"] == pytest.approx(geometric)
            low, high = summary[view]["range"]
            assert low <= summary[view]["ratio"] <= high
            assert summary[view]["cells"] == 4
            assert summary[view][reduction] == pytest.approx(1 - 1 / geometric)
    assert report["summary"]["time_ratio"] == pytest.approx(
        math.exp(np.mean([math.log(e["time_ratio"]) for e in entries])))


def test_heldout_prediction_is_dlfits(fitted, dlfit):
    """The held-out reference data is the validation frames at the validation seed; the report's
    predicted variances are dlfit --evaluate's on it, of the fitted parameters and of a start
    file that is exactly dlfit's starting point (evaluated on the fit's own data it gives the
    fit's predicted_variance_before)."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    work = out / "params.json.work"
    heldout = report["heldout"]
    assert heldout["frames"] == [1, 2] and heldout["seed"] == 2 and heldout["files"] == 2
    assert heldout["bytes"] == sum(p.stat().st_size for p in (work / "heldout").glob("*.dlref"))
    assert heldout["records"] > 0 and heldout["seconds"] > 0 and heldout["evaluate_seconds"] > 0
    assert heldout["error"] is None
    for label in ("start", "fitted"):
        evaluation = json.loads((work / "heldout" / f"evaluate.{label}.json").read_text())
        assert heldout[f"predicted_variance_{label}"] == evaluation["predicted_variance"] > 0
        assert heldout[f"objective_{label}"] == evaluation["objective"] > 0
        assert evaluation["records"] == heldout["records"]
    assert heldout["predicted_variance_ratio_heldout"] == pytest.approx(
        heldout["predicted_variance_fitted"] / heldout["predicted_variance_start"])
    start = json.loads(Path(heldout["start_params"]).read_text())
    params = json.loads((out / "params.json").read_text())
    assert set(start["parameters"]) == PARAMETERS
    assert start["parameters"] == {name: {"estimate": 1.0, "floor": 0.1}.get(name, 0.0)
                                   for name in PARAMETERS}
    own = subprocess.run([dlfit, *sorted((work / "reference").glob("*.dlref")), "--evaluate",
                          heldout["start_params"], "-q"], capture_output=True, text=True,
                         timeout=60)
    assert own.returncode == 0, own.stderr
    assert json.loads(own.stdout)["predicted_variance"] == \
        pytest.approx(params["predicted_variance_before"], rel=1e-9)
    # The reference data of the fit and the held-out data differ (other seed).
    assert (work / "heldout" / "ref.0001.dlref").read_bytes() != \
        (work / "reference" / "ref.0001.dlref").read_bytes()


def _verdict(summary: dict) -> str:
    """The verdict the conclusion must give a summarized ratio (> 1: fitted better)."""
    ratio, (low, high) = summary["ratio"], summary["range"]
    change = 1 - 1 / ratio if ratio >= 1 else 1 / ratio - 1
    if change < 0.01:
        return "no difference"
    return "better" if low > 1 else "worse" if high < 1 else "no difference"


def test_conclusion_states_every_view(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    text = report["conclusion"]
    ratio = report["heldout"]["predicted_variance_ratio_heldout"]
    m = re.match(r"fitted against estimate: predicted variance on held-out reference data "
                 r"(\S+)x estimate's \((lower|higher|no difference); \S+x on the fit's own "
                 r"data\); ", text)
    assert m, text
    assert float(m[1]) == pytest.approx(ratio, abs=0.01)
    assert m[2] == ("lower" if ratio < 0.99 else "higher" if ratio > 1.01 else "no difference")
    for metric, name in NAMES.items():
        summary = metric_summary(report, metric)
        m = re.search(rf"{name} (\S+)x at equal spp \(([a-z ]+), 2-sigma \S+x to \S+x\), "
                      rf"efficiency (\S+)x at equal time \(([a-z ]+), 2-sigma", text)
        assert m, (name, text)
        assert float(m[1]) == pytest.approx(1 / summary["equal_spp"]["ratio"], abs=0.01)
        assert float(m[3]) == pytest.approx(summary["equal_time"]["ratio"], abs=0.01)
        assert (m[2], m[4]) == (_verdict(summary["equal_spp"]), _verdict(summary["equal_time"]))
    m = re.search(r"fitted takes (\S+)x estimate's time per frame", text)
    assert m and float(m[1]) == pytest.approx(report["summary"]["time_ratio"], abs=0.01), text
    assert "geometric means over spp 1,4 and 2 frames, against a 64 spp per-light" in text
    assert re.search(r"Verdict: at equal spp fitted is .*; at equal time it is .*, so at equal "
                     r"time it (does not pay|pays|pays on .* only)\.", text), text


def _synthetic_report(median_factor: float, slower: float) -> dict:
    """build_report over made-up measurements of 2 frames at 2 spp: fitted with estimate's MSE
    and relMSE, ``median_factor`` times its median error, ``slower`` times its time."""
    from dlbatch.fit import FitSettings
    from dlbatch.image_compare import Errors

    settings = FitSettings(scene="scene.json", frames=[1, 2], validation_frames=[1, 2],
                           params="p.json", workdir="w", report="r.json", plot="r.png",
                           log_dir="l", dlrender="dlrender", dlfit="dlfit", spp_list=[1, 4])
    errors, seconds = {}, {}
    for spp in (1, 4):
        for method in ("estimate", "fitted"):
            factor = median_factor if method == "fitted" else 1.0
            errors[method, spp] = {f: Errors(mse=1.0 / spp, relmse=0.1 / spp,
                                             median_error=factor * (1 + 0.01 * f) / spp)
                                   for f in (1, 2)}
            seconds[method, spp] = {f: spp * (slower if method == "fitted" else 1.0)
                                    * (1 + 0.01 * f) for f in (1, 2)}
    m = fit_report.Measurements(truth_noise={f: Errors(1e-3, 1e-4, 1e-6) for f in (1, 2)},
                                truth_seconds={1: 1.0, 2: 1.0}, errors=errors, seconds=seconds)
    prediction = {"predicted_variance_start": 2.0, "predicted_variance_fitted": 1.5,
                  "error": None}
    params = {"parameters": {}, "predicted_variance_before": 1.0,
              "predicted_variance_after": 0.8}
    return fit_report.build_report(settings, params, 1.0, {}, prediction, m, [], 1.0)


@pytest.mark.parametrize("median_factor, slower, verdict", [
    (0.5, 1.25, "at equal time it is better on median pixel error, worse on image MSE and "
                "relMSE, so at equal time it pays on median pixel error only."),
    (0.5, 1.0, "at equal time it is better on median pixel error, no different on image MSE "
               "and relMSE, so at equal time it pays on median pixel error only."),
    (1.0, 2.0, "at equal spp fitted is no different on all 3 image measures; at equal time it "
               "is worse on all 3 image measures, so at equal time it does not pay."),
])
def test_conclusion_verdicts(median_factor, slower, verdict):
    report = _synthetic_report(median_factor, slower)
    text = report["conclusion"]
    assert text.startswith("fitted against estimate: predicted variance on held-out reference "
                           "data 0.75x estimate's (lower; 0.80x on the fit's own data); "), text
    assert verdict in text, text
    assert ("The measures disagree" in text) == (median_factor != 1.0), text
    assert report["heldout"]["predicted_variance_ratio_heldout"] == pytest.approx(0.75)


def test_errors_match_the_images(fitted):
    """The MSE is OpenImageIO's ImageBufAlgo.compare over the same files, relMSE and the
    median pixel error numpy's over the images read back; the renders are what the report says
    they are: held-out seeds, the ground truth per-light."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    v = out / "params.json.work" / "validation"
    paths = (v / "truth.0002.exr", v / "truth.variance.0002.exr", v / "estimate.spp0001.0002.exr",
             v / "fitted.spp0004.0002.exr")
    truth, variance, estimate, fitted_ = read_images(*paths)
    entries = {e["spp"]: e for e in report["validation"]}
    for image, path, spp, method in ((estimate, paths[2], 1, "estimate"),
                                     (fitted_, paths[3], 4, "fitted")):
        (frame,) = [f for f in entries[spp][method]["per_frame"] if f["frame"] == 2]
        assert frame["mse"] == pytest.approx(oiio_mse(paths[0], path), rel=1e-4)
        error = image.pixels - truth.pixels
        assert frame["relmse"] == pytest.approx(
            np.mean(error ** 2 / (truth.pixels ** 2 + 0.01)), rel=1e-9)
        assert frame["median_error"] == pytest.approx(np.median((error @ LUMINANCE) ** 2),
                                                      rel=1e-9)
        assert image.meta["dl:seed"] == "2" and image.meta["dl:spp"] == spp
        assert image.meta["dl:mode"] == "union"
    assert fitted_.meta["dl:alpha"] == f"fitted:{out / 'params.json'}"
    assert estimate.meta["dl:alpha"] == "estimate"
    assert truth.meta["dl:mode"] == "per-light" and truth.meta["dl:seed"] == "1"
    assert truth.meta["dl:spp"] == 64
    # The report's noise figures are over both frames; frame 2's are within them of frame 1's.
    ground = report["ground_truth"]
    assert ground["mean_variance"] == pytest.approx(variance.pixels.mean(), rel=0.5)
    assert ground["mean_relative_variance"] == pytest.approx(
        np.mean(variance.pixels / (truth.pixels ** 2 + 0.01)), rel=0.5)


def test_image_reader_refuses_what_it_cannot_read(tmp_path):
    (tmp_path / "notes.txt").write_text("not an image\n")
    with pytest.raises(ImageReadError, match=r"missing\.exr"):
        read_images(tmp_path / "missing.exr")
    with pytest.raises(ImageReadError, match=r"notes\.txt"):
        read_images(tmp_path / "notes.txt")


def test_plot_is_a_png(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    plot = out / "params.report.png"
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    image = read_images(plot)[0]
    assert (image.width, image.height, image.channels in (3, 4)) == (1500, 420, True)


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
    """A dlrender that fails the fitted render of frame 2, and a dlfit whose held-out evaluation
    of the fitted parameters fails: the report lists the frame, compares the methods on frame 1
    alone (one frame at one spp: no verdict), says why there is no held-out prediction, and the
    exit status is 1."""
    wrapper = tmp_path / "dlrender"
    wrapper.write_text(f"""#!/bin/sh
case " $* " in
  *" --alpha fitted:"*" --frames 2 "*|*" --frames 2 "*" --alpha fitted:"*)
    echo "dlrender: error: frame 2: injected failure" >&2; exit 1;;
esac
exec {dlrender} "$@"
""")
    wrapper.chmod(0o755)
    fake_dlfit = tmp_path / "dlfit"
    fake_dlfit.write_text(f"""#!/bin/sh
case " $* " in
  *" --evaluate "*"/params.json "*)
    echo "dlfit: error: injected evaluation failure" >&2; exit 1;;
esac
exec {dlfit} "$@"
""")
    fake_dlfit.chmod(0o755)
    out = tmp_path / "out"
    result = run_dlbatch(*fit_args(wrapper, fake_dlfit, out / "params.json", "--chunk", "1",
                                   "--retries", "0", spp_list="1"), timeout=90)
    assert result.returncode == 1, result.stderr
    assert re.search(r"^dlbatch: error: validation fitted-1spp frames 2: frame 2: injected "
                     r"failure \(log: .*fitted-1spp\.chunk002\.0002-0002\.try1\.log\)$",
                     result.stderr, re.M), result.stderr
    assert re.search(r"^dlbatch: error: held-out prediction: dlfit --evaluate fitted failed "
                     r"\(exit status 1\): dlfit: error: injected evaluation failure \(log: "
                     r".*dlfit-evaluate-fitted\.log\)$", result.stderr, re.M), result.stderr
    report = json.loads((out / "params.report.json").read_text())
    (failure,) = report["failed"]
    assert failure["render"] == "fitted-1spp" and failure["frames"] == [2]
    assert "injected failure" in failure["error"]
    (entry,) = report["validation"]
    assert entry["frames"] == [1]
    assert [f["frame"] for f in entry["estimate"]["per_frame"]] == [1]
    heldout = report["heldout"]
    assert "injected evaluation failure" in heldout["error"]
    assert heldout["predicted_variance_fitted"] is None
    assert heldout["predicted_variance_ratio_heldout"] is None
    text = report["conclusion"]
    assert text.startswith("fitted against estimate: no held-out prediction (dlfit --evaluate "
                           "fitted failed"), text
    assert "No verdict on the images from one frame at one spp" in text
    assert "1 validation render of a frame failed" in text
    assert (out / "params.json").is_file() and (out / "params.report.png").is_file()
