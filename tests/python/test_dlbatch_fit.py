"""End-to-end tests of `dlbatch fit`: the real dlrender and dlfit on a real LocalCluster, on
scenes/cornell32.json at 32x24 pixels with little reference data and few samples, and the
refusals and failures it must report: a bad command line, a failing dlfit, a failed validation
frame with a failing held-out evaluation. The defaults (dlfit's tree x visibility family, at
dlfit --spp of the largest spp compared, against dlrender's default alpha, tree, in the fit's
mode) and, in a second, smaller run, the six-feature family against --baseline default
(dlrender's defaults) with --sampler=independent. The
report's MSEs are checked against OpenImageIO's
ImageBufAlgo.compare, its relMSE and median pixel errors against numpy on the images read
back, its held-out prediction against dlfit --evaluate; the conclusion's verdicts against the
report's figures. The report's own logic (verdict line, ratio directions, error bars from
seeds, trend, plot axes) is tested on made-up measurements through build_report directly.

About 25 s on two shared cores: one full run (3 seeds), one small run of the features family
(1 frame, 2 seeds), one run whose dlfit fails, one whose fitted render of one frame and held-out
evaluation fail (2 seeds), the refused command lines (no cluster) and the synthetic reports.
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
from dlbatch.fit import FitError, FitSettings, load_params
from oiio_images import ImageReadError, read_images
from test_dlbatch import run_dlbatch

REPO_ROOT = Path(__file__).resolve().parents[2]
SCENE = REPO_ROOT / "scenes" / "cornell32.json"
PARAMETERS = {"estimate", "power", "distance", "cos_receiver", "cos_luminaire", "solid_angle",
              "sun", "floor"}
# Small and quick: what is tested is what dlbatch does with the fit, not how good it is (five
# iterations of dlfit's visibility fit take about 0.8 s here, thirty 3 s).
SMALL = ["--resolution", "32x24", "--reference-pixels", "256", "--reference-samples", "8",
         "--max-iterations", "5", "--ground-truth-spp", "64", "--workers", "2"]
METRICS = ("mse", "relmse", "median_error")
RATIO_KEYS = {metric: (f"{metric}_ratio_fitted_over_baseline_equal_spp",
                       f"{metric}_ratio_fitted_over_baseline_equal_time") for metric in METRICS}
NAMES = {"mse": "image MSE", "relmse": "relMSE", "median_error": "median pixel error"}
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
DEFAULT_BASELINE = "the baseline (dlrender's default: --mode auto --alpha tree)"
ESTIMATE_BASELINE = "the baseline (--mode union --alpha estimate)"
TREE_BASELINE = "the baseline (--mode union --alpha tree)"
VISIBILITY_KEYS = {"cells", "min", "max", "lanes", "tree_leaf_size", "log_weights"}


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


@pytest.fixture(scope="module")
def features_fit(dlrender, dlfit, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """The six-feature family against --baseline default (dlrender's defaults), its renders with
    the independent sampler (written --sampler=independent, as one word): small, 1 frame and 2
    seeds."""
    out = tmp_path_factory.mktemp("features")
    result = run_dlbatch(*fit_args(dlrender, dlfit, out / "params.json", "--family", "features",
                                   "--baseline", "default", "--validation-seeds", "2",
                                   "--", "--sampler=independent", frames="1"), timeout=120)
    return out, result


def test_fit_runs_every_phase(fitted):
    out, result = fitted
    assert result.returncode == 0, result.stderr
    for phase in ("[1/4] reference data", "[2/4] dlfit --family auto --spp 4 on 2 files",
                  "fitted visibility in", f"[3/4] validation: 2 frames (1-2) x (a per-light "
                  f"ground truth at 64 spp + held-out reference data + {TREE_BASELINE} and "
                  f"fitted at spp 1,4 x 3 seeds)", "[4/4] wrote"):
        assert f"dlbatch: fit: {phase}" in result.stderr, result.stderr
    assert re.search(r"^dlbatch: fit: 4 spp, 2 frames x 3 seeds: fitted/baseline mse \S+x \+- "
                     r"\S+ \(equal time \S+x \+- \S+\), .*; baseline MSE \S+ relMSE \S+ median \S+",
                     result.stderr, re.M), result.stderr
    assert re.search(r"^dlbatch: fit: held-out prediction \(\d+ records of 2 frames \(1-2\)\): "
                     r"predicted variance \S+ at the start, \S+ fitted$", result.stderr, re.M)
    assert re.search(rf"^dlbatch: fit: fitted has \S+x the MSE of {re.escape(TREE_BASELINE)} "
                     rf"at equal spp \(.*\), \S+x at equal time \(.*\)\.$", result.stderr,
                     re.M), result.stderr
    assert "estimate" not in result.stderr
    assert "dlbatch: error" not in result.stderr
    work = out / "params.json.work"
    assert sorted(p.name for p in (work / "reference").iterdir()) == \
        ["ref.0001.dlref", "ref.0002.dlref"]
    assert sorted(p.name for p in (work / "heldout").iterdir()) == \
        ["evaluate.fitted.json", "evaluate.start.json", "ref.0001.dlref", "ref.0002.dlref"]
    assert not list(out.glob(".*tmp*")), "a temporary file was left"


def _log_commands(log: Path) -> list[list[str]]:
    """The commands a dlbatch log file says it ran ("dlbatch: /path/to/tool ARGS")."""
    return [line.split()[1:] for line in log.read_text().splitlines()
            if line.startswith("dlbatch: /")]


def _dlfit_commands(out: Path) -> dict[str, list[str]]:
    """dlfit's command line of the fit and of each --evaluate, from the run's logs."""
    (log_dir,) = (out / "params.json.work" / "logs").iterdir()
    return {log.stem: command for log in log_dir.glob("dlfit*.log")
            for command in _log_commands(log)}


def _flag(command: list[str], flag: str) -> str | None:
    return command[command.index(flag) + 1] if flag in command else None


def test_params_are_dlfits_and_finite(fitted):
    """By default dlfit fits its own default family, tree x visibility, for the largest spp
    compared (--spp 4 of --spp-list 1,4), and so does each held-out evaluation."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    params = json.loads((out / "params.json").read_text())
    assert "parameters" not in params and set(params["visibility"]) == VISIBILITY_KEYS
    weights = params["visibility"]["log_weights"]
    assert weights and all(math.isfinite(w) for w in weights)
    assert any(w != 0 for w in weights), "the fit moved no weight"
    assert params["objective_spp"] == 4
    commands = _dlfit_commands(out)
    assert sorted(commands) == ["dlfit", "dlfit-evaluate-fitted", "dlfit-evaluate-start"]
    assert _flag(commands["dlfit"], "--family") == "auto"
    for name, command in commands.items():
        assert _flag(command, "--spp") == "4", name
    work = out / "params.json.work"
    for label in ("start", "fitted"):
        evaluation = json.loads((work / "heldout" / f"evaluate.{label}.json").read_text())
        assert evaluation["objective_spp"] == 4
    for key in ("objective_before", "objective_after"):
        assert math.isfinite(params[key]) and params[key] > 0
    # Levenberg-Marquardt starts at the tree (every weight 0) and never goes uphill.
    assert params["objective_after"] <= params["objective_before"]
    assert params["data"]["bytes"] == sum(p.stat().st_size
                                          for p in (work / "reference").glob("*.dlref"))


def _render_commands(out: Path, method: str) -> list[list[str]]:
    """The dlrender command lines of ``method``'s validation renders, from their chunk logs."""
    (log_dir,) = (out / "params.json.work" / "logs").iterdir()
    logs = sorted((log_dir / "validation").glob(f"{method}-*spp-seed*.chunk*.try*.log"))
    assert logs, f"no {method} render logs in {log_dir}"
    return [command for log in logs for command in _log_commands(log)]


def _estimator_flags(command: list[str]) -> list[str]:
    return [w for i, w in enumerate(command)
            if w in ("--mode", "--alpha") or command[i - 1] in ("--mode", "--alpha")]


def test_renders_carry_their_methods_flags(fitted, features_fit):
    """The default baseline, tree, renders with --mode union --alpha tree; --baseline default
    with neither --mode nor --alpha (dlrender's own defaults); fitted always with --mode union
    --alpha fitted:PARAMS. The report records the baseline's flags as they were given."""
    for (out, result), baseline in ((fitted, ["--mode", "union", "--alpha", "tree"]),
                                    (features_fit, [])):
        assert result.returncode == 0, result.stderr
        report = json.loads((out / "params.report.json").read_text())
        assert report["settings"]["baseline_flags"] == baseline
        for command in _render_commands(out, "baseline"):
            assert _estimator_flags(command) == baseline, command
        for command in _render_commands(out, "fitted"):
            assert _estimator_flags(command) == ["--mode", "union", "--alpha",
                                                 f"fitted:{out / 'params.json'}"], command


def test_features_family_end_to_end(features_fit, dlfit):
    """--family features: dlfit fits the six features, the report holds their parameters and
    compares them with dlrender's defaults (named so in the verdict), and the start is the
    features' own (estimate 1, floor 0.1), dlfit's starting point. --sampler=independent after
    '--' makes every dlfit run --spp 1 (no strata to weigh), though --spp-list goes to 4."""
    out, result = features_fit
    assert result.returncode == 0, result.stderr
    assert "dlbatch: fit: [2/4] dlfit --family features --spp 1 on 1 files" in result.stderr
    params = json.loads((out / "params.json").read_text())
    assert "visibility" not in params and set(params["parameters"]) == PARAMETERS
    assert all(math.isfinite(v) for v in params["parameters"].values())
    assert 0.001 <= params["parameters"]["floor"] <= 1
    assert params["objective_after"] <= params["objective_before"]
    assert params["objective_spp"] == 1
    commands = _dlfit_commands(out)
    assert _flag(commands["dlfit"], "--family") == "features"
    for name, command in commands.items():
        assert _flag(command, "--spp") == "1", name
    report = json.loads((out / "params.report.json").read_text())
    assert (report["settings"]["family"], report["settings"]["objective_spp"]) == ("features", 1)
    assert report["settings"]["baseline"] == "default"
    fit = report["fit"]
    assert fit["family"] == "features" and "visibility" not in fit
    assert fit["parameters"] == params["parameters"]
    assert fit["objective_uniform"] == params["objective_uniform"] > 0
    assert f"the MSE of {DEFAULT_BASELINE} at equal spp" in report["conclusion"].splitlines()[0]
    (entry, *_) = report["validation"]
    assert entry["frames"] == [1] and entry["seeds"] == 2 and entry["baseline"]["mse"] > 0
    start = json.loads(Path(report["heldout"]["start_params"]).read_text())
    assert start == {"format": params["format"], "version": params["version"],
                     "parameters": {name: {"estimate": 1.0, "floor": 0.1}.get(name, 0.0)
                                    for name in PARAMETERS}}
    work = out / "params.json.work"
    assert _own_start_variance(dlfit, work, report["heldout"]["start_params"], 1) == \
        pytest.approx(params["predicted_variance_before"], rel=1e-9)
    images = read_images(work / "validation" / "baseline.spp0004.seed1.0001.exr",
                         work / "validation" / "fitted.spp0004.seed1.0001.exr")
    assert [(i.meta["dl:alpha"], i.meta["dl:mode"], i.meta["dl:sampler"]) for i in images] == \
        [("tree", "per-light", "independent"),  # cornell32's 32 luminaires: auto is per-light
         (f"fitted:{out / 'params.json'}", "union", "independent")]


@pytest.mark.parametrize("extra, spp", [
    ([], 16), (["--sampler", "independent"], 1), (["--sampler=independent"], 1),
    (["--sampler", "sobol"], 16), (["--sampler=independent", "--sampler", "sobol"], 16),
    (["--shadow-rays", "2", "--sampler", "independent"], 1)])
def test_objective_spp(extra, spp):
    """dlfit --spp is the largest of --spp-list, or 1 when dlrender's last --sampler after '--'
    is independent, in either spelling."""
    settings = FitSettings(scene="s.json", frames=[1], validation_frames=[1], params="p.json",
                           workdir="w", report="r.json", plot="r.png", log_dir="l",
                           dlrender="dlrender", dlfit="dlfit", spp_list=[1, 16, 4], extra=extra)
    assert settings.objective_spp == spp


@pytest.mark.parametrize("baseline", ["default", "tree", "estimate", "power", "uniform", "center"])
def test_method_flags(baseline):
    """The baseline renders with --mode MODE --alpha NAME, "default" with neither; fitted always
    with --mode MODE --alpha fitted:PARAMS."""
    settings = FitSettings(scene="s.json", frames=[1], validation_frames=[1], params="p.json",
                           workdir="w", report="r.json", plot="r.png", log_dir="l",
                           dlrender="dlrender", dlfit="dlfit", mode="sun+union", baseline=baseline)
    assert settings.method_flags("baseline") == (
        [] if baseline == "default" else ["--mode", "sun+union", "--alpha", baseline])
    assert settings.method_flags("fitted") == ["--mode", "sun+union", "--alpha", "fitted:p.json"]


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
    assert settings["validation_seeds"] == 3
    assert (settings["family"], settings["objective_spp"]) == ("auto", 4)
    # The baseline is dlrender's default alpha in the fit's mode.
    assert (settings["baseline"], settings["baseline_flags"]) == \
        ("tree", ["--mode", "union", "--alpha", "tree"])
    assert settings["fitted_flags"] == ["--mode", "union", "--alpha",
                                        f"fitted:{out / 'params.json'}"]
    params = json.loads((out / "params.json").read_text())
    fit = report["fit"]
    assert fit["family"] == "visibility" and fit["formula"] == params["family"]
    assert "parameters" not in fit
    grid = params["visibility"]
    assert fit["visibility"] == {**{k: v for k, v in grid.items() if k != "log_weights"},
                                 "weights": len(grid["log_weights"]),
                                 "log_weight_range": [min(grid["log_weights"]),
                                                      max(grid["log_weights"])]}
    for key in ("objective_spp", "objective_before", "objective_after",
                "predicted_variance_before", "predicted_variance_after", "grid", "smoothness"):
        assert fit[key] == params[key], key
    assert fit["data"] == params["data"] and fit["seconds"] > 0
    assert report["reference_data"]["bytes"] == params["data"]["bytes"]
    truth = report["ground_truth"]
    for key in ("mean_variance", "mean_relative_variance", "median_luminance_variance",
                "share_of_smallest_mse", "share_of_smallest_relmse",
                "share_of_smallest_median_error"):
        assert truth[key] > 0, key
    for e in report["validation"]:
        assert e["time_ratio_fitted_over_baseline"] > 0
        for key in (k for keys in RATIO_KEYS.values() for k in keys):
            assert e[key]["ratio"] > 0 and e[key]["standard_error"] > 0, key
            assert e[key]["seeds"] == 3, key
    for key in (k for keys in RATIO_KEYS.values() for k in keys):
        assert report["summary"][key]["ratio"] > 0, key
    # No key of the old, two-directional report is left.
    old = {"equal_spp_ratio", "equal_time_ratio", "time_ratio", "equal_spp", "equal_time",
           "estimate"}
    assert not old & set(report["summary"]) and not old & set(report["validation"][0])
    assert report["version"] == 3
    # Every figure is a finite number, and none is missing: the only nulls of a clean run are
    # the held-out prediction's error and trends, which two spp without a clear one may lack.
    assert [n for n in nulls(report) if not n.endswith(".trend")] == ["report.heldout.error"], \
        nulls(report)
    for where, value in numbers(report):
        assert math.isfinite(value), where
    assert isinstance(report["conclusion"], str) and len(report["conclusion"]) > 40


def test_report_figures_agree(fitted):
    """Every ratio is fitted over the baseline, computed from the report's own per-render
    figures; its standard error is the seeds' spread, its summary the geometric mean."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    entries = report["validation"]
    assert [e["spp"] for e in entries] == [1, 4]
    for e in entries:
        assert e["frames"] == [1, 2] and e["seeds"] == 3
        for method in ("baseline", "fitted"):
            m = e[method]
            assert m["seconds_per_frame"] > 0
            assert sorted((r["seed_index"], r["frame"]) for r in m["per_render"]) == \
                [(s, f) for s in range(3) for f in (1, 2)]
            for metric in METRICS:
                assert m[metric] > 0
                assert m[metric] == pytest.approx(np.mean([r[metric] for r in m["per_render"]]))
            assert m["seconds_per_frame"] == pytest.approx(
                np.mean([r["seconds"] for r in m["per_render"]]))
        est, fit = e["baseline"], e["fitted"]
        time_ratio = fit["seconds_per_frame"] / est["seconds_per_frame"]
        assert e["time_ratio_fitted_over_baseline"] == pytest.approx(time_ratio)
        for metric, (spp_key, time_key) in RATIO_KEYS.items():
            assert e[spp_key]["ratio"] == pytest.approx(fit[metric] / est[metric])
            assert e[time_key]["ratio"] == pytest.approx(
                fit[metric] * fit["seconds_per_frame"] / (est[metric] * est["seconds_per_frame"]))
            per_seed = [np.mean([r[metric] for r in fit["per_render"] if r["seed_index"] == s])
                        / np.mean([r[metric] for r in est["per_render"] if r["seed_index"] == s])
                        for s in range(3)]
            log_se = np.std(np.log(per_seed), ddof=1) / math.sqrt(3)
            assert e[spp_key]["log_standard_error"] == pytest.approx(log_se)
            assert e[spp_key]["standard_error"] == pytest.approx(e[spp_key]["ratio"] * log_se)
    # More samples, less error, for both methods and every metric.
    for method in ("baseline", "fitted"):
        for metric in METRICS:
            assert entries[1][method][metric] < entries[0][method][metric], (method, metric)
    summary = report["summary"]
    for keys in RATIO_KEYS.values():
        for key in keys:
            geometric = math.exp(np.mean([math.log(e[key]["ratio"]) for e in entries]))
            assert summary[key]["ratio"] == pytest.approx(geometric)
            low, high = summary[key]["range"]
            assert low < summary[key]["ratio"] < high
            assert summary[key]["error_reduction"] == pytest.approx(1 - geometric)
    assert summary["time_ratio_fitted_over_baseline"] == pytest.approx(
        math.exp(np.mean([math.log(e["time_ratio_fitted_over_baseline"]) for e in entries])))


def _own_start_variance(dlfit: Path, work: Path, start: str, spp: int) -> float:
    """dlfit --evaluate's predicted variance of ``start`` on the fit's own reference data."""
    own = subprocess.run([dlfit, *sorted((work / "reference").glob("*.dlref")), "--evaluate",
                          start, "--spp", str(spp), "-q"], capture_output=True, text=True,
                         timeout=60)
    assert own.returncode == 0, own.stderr
    return json.loads(own.stdout)["predicted_variance"]


def test_heldout_prediction_is_dlfits(fitted, dlfit, dlrender, tmp_path):
    """The held-out reference data is the validation frames at the validation seed; the report's
    predicted variances are dlfit --evaluate's on it, of the fitted parameters and of a start
    file that is exactly dlfit's starting point: the fitted grid with every weight 0, which
    evaluated on the fit's own data gives the fit's predicted_variance_before and which dlrender
    renders exactly as --alpha tree."""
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
    grid = params["visibility"]
    assert start == {"format": params["format"], "version": params["version"],
                     "visibility": {**grid, "log_weights": [0.0] * len(grid["log_weights"])}}
    assert _own_start_variance(dlfit, work, heldout["start_params"], 4) == \
        pytest.approx(params["predicted_variance_before"], rel=1e-9)
    images = []
    for alpha, name in ((f"fitted:{heldout['start_params']}", "start.exr"), ("tree", "tree.exr")):
        render = subprocess.run([dlrender, SCENE, "--resolution", "16x12", "--spp", "2",
                                 "--mode", "union", "--alpha", alpha, "-o", tmp_path / name,
                                 "-q"], capture_output=True, text=True, timeout=60)
        assert render.returncode == 0, render.stderr
        images.append(read_images(tmp_path / name)[0].pixels)
    assert np.array_equal(*images), "the start is not the light tree"
    # The reference data of the fit and the held-out data differ (other seed).
    assert (work / "heldout" / "ref.0001.dlref").read_bytes() != \
        (work / "reference" / "ref.0001.dlref").read_bytes()


def _verdict(ratio: dict) -> str:
    """The verdict the report must give a ratio fitted over the baseline (below 1: better)."""
    r, (low, high) = ratio["ratio"], ratio["range"]
    if abs(math.log(r)) < math.log(1.01):
        return "no difference"
    return "better" if high < 1 else "worse" if low > 1 else "no clear difference"


def shown(value: float):
    """A ratio as the conclusion shows it, with two decimals ("0.13x", "2.47x") or three near 1
    ("0.986x"): within 0.005, or 2% of a large one."""
    return pytest.approx(value, rel=0.02, abs=0.005)


def test_conclusion_states_every_view(fitted):
    """The verdict first, then the held-out prediction, one sentence per metric with the
    report's own numbers and verdicts, the time, and what the ratios are."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    lines = report["conclusion"].splitlines()
    summary = report["summary"]
    spp_key, time_key = RATIO_KEYS["mse"]
    m = re.fullmatch(rf"fitted has (\S+)x the MSE of {re.escape(TREE_BASELINE)} at equal spp "
                     rf"\(([^)]+)\), (\S+)x at equal time \(([^)]+)\)\.", lines[0])
    assert m, lines[0]
    assert float(m[1]) == shown(summary[spp_key]["ratio"])
    assert float(m[3]) == shown(summary[time_key]["ratio"])
    for verdict, key in ((m[2], spp_key), (m[4], time_key)):
        per_spp = {_verdict(e[key]) for e in report["validation"]}
        assert verdict == _verdict(summary[key]) or (
            verdict.startswith("depends on spp: ") and len(per_spp) > 1), verdict
    assert result.stderr.splitlines()[-len(lines):] == [f"dlbatch: fit: {x}" for x in lines]

    ratio = report["heldout"]["predicted_variance_ratio_heldout"]
    m = re.fullmatch(r"Predicted variance on held-out reference data: fitted has (\S+)x the "
                     r"start's \((lower|higher|no difference); \S+x on the fit's own data\)\.",
                     lines[1])
    assert m, lines[1]
    assert float(m[1]) == shown(ratio)
    assert m[2] == ("lower" if ratio < 0.99 else "higher" if ratio > 1.01 else "no difference")
    for line, (metric, name) in zip(lines[2:5], NAMES.items()):
        spp_key, time_key = RATIO_KEYS[metric]
        m = re.match(rf"On the {name}, fitted has (\S+)x the baseline's at equal "
                     rf"spp \((.+), 2 s\.e\. \S+x to \S+x\), (\S+)x at equal time \((.+), 2 "
                     rf"s\.e\. \S+x to \S+x\); per spp (\S+)x \+- \S+ at 1, (\S+)x \+- \S+ at 4",
                     line)
        assert m, line
        assert float(m[1]) == shown(summary[spp_key]["ratio"])
        assert float(m[3]) == shown(summary[time_key]["ratio"])
        for value, entry in zip((m[5], m[6]), report["validation"]):
            assert float(value) == shown(entry[spp_key]["ratio"])
    # Where the MSE's verdict and the median's differ, one sentence says why.
    states = {fit_report.state(summary[RATIO_KEYS[k][0]]) for k in ("mse", "median_error")}
    if len(states) > 1:
        assert lines.pop(5).startswith("The measures disagree: the means (MSE, relMSE) are "
                                       "dominated by a few pixels"), lines
    m = re.fullmatch(r"Time per frame: fitted takes (\S+)x the baseline's\.", lines[5])
    assert m and float(m[1]) == shown(summary["time_ratio_fitted_over_baseline"]), lines[5]
    assert lines[6].startswith(f"Ratios are fitted over {TREE_BASELINE}, below 1 where "
                               f"fitted has less error; geometric means over spp 1,4, 2 frames "
                               f"and 3 seeds, against a 64 spp per-light ground truth"), lines[6]


def _synthetic_report(factors: list[float], slower: float = 1.0, jitter: float = 0.02,
                      seeds: int = 3, median: list[float] | None = None,
                      objective: str = "absolute", baseline: str = "default") -> dict:
    """build_report over made-up measurements of 2 frames at spp 1, 4, 16 and ``seeds`` seeds:
    fitted's errors ``factors[i]`` times the baseline's at the i-th spp (the median error
    ``median[i]`` times), scattered over the seeds by ``jitter``; fitted ``slower`` times
    the baseline's time."""
    from dlbatch.image_compare import Errors

    spps = [1, 4, 16]
    settings = FitSettings(scene="scene.json", frames=[1, 2], validation_frames=[1, 2],
                           params="p.json", workdir="w", report="r.json", plot="r.png",
                           log_dir="l", dlrender="dlrender", dlfit="dlfit", spp_list=spps,
                           validation_seeds=seeds, objective=objective, baseline=baseline)
    errors, seconds = {}, {}
    for i, spp in enumerate(spps):
        for s in range(seeds):
            wobble = 1 + jitter * (s - (seeds - 1) / 2)
            k = factors[i] * wobble
            km = (median[i] if median else factors[i]) * wobble
            errors["baseline", spp, s] = {f: Errors(1.0 / spp, 0.1 / spp, 0.01 / spp)
                                          for f in (1, 2)}
            errors["fitted", spp, s] = {f: Errors(k / spp, 0.1 * k / spp, 0.01 * km / spp)
                                        for f in (1, 2)}
            seconds["baseline", spp, s] = {f: 0.01 * spp for f in (1, 2)}
            seconds["fitted", spp, s] = {f: 0.01 * spp * slower for f in (1, 2)}
    m = fit_report.Measurements(truth_noise={f: Errors(1e-6, 1e-7, 1e-9) for f in (1, 2)},
                                truth_seconds={1: 1.0, 2: 1.0}, errors=errors, seconds=seconds)
    prediction = {"predicted_variance_start": 2.0, "predicted_variance_fitted": 1.5,
                  "error": None}
    params = {"parameters": {}, "predicted_variance_before": 1.0,
              "predicted_variance_after": 0.8}
    return fit_report.build_report(settings, params, 1.0, {}, prediction, m, [], 1.0)


def state_of(report: dict) -> str:
    return fit_report.state(report["summary"]["mse_ratio_fitted_over_baseline_equal_spp"])


@pytest.mark.parametrize("factors, slower, jitter, first", [
    # Fitted has less error everywhere and costs nothing: better, better.
    ([0.8, 0.8, 0.8], 1.0, 0.02, f"fitted has 0.80x the MSE of {DEFAULT_BASELINE} at equal spp "
                                 "(better), 0.80x at equal time (better)."),
    # Less error per sample, but slower by more than it gains: better, then worse.
    ([0.8, 0.8, 0.8], 1.5, 0.02, f"fitted has 0.80x the MSE of {DEFAULT_BASELINE} at equal spp "
                                 "(better), 1.20x at equal time (worse)."),
    # More error per sample: worse, worse.
    ([1.2, 1.2, 1.2], 1.0, 0.02, f"fitted has 1.20x the MSE of {DEFAULT_BASELINE} at equal spp "
                                 "(worse), 1.20x at equal time (worse)."),
    # A 3% change the seeds' scatter of 20% cannot tell from none.
    ([1.03, 1.03, 1.03], 1.0, 0.2, f"fitted has 1.030x the MSE of {DEFAULT_BASELINE} at equal "
                                   "spp (no clear difference), 1.030x at equal time (no clear "
                                   "difference)."),
    # Within 1% of 1, however sure: no difference.
    ([1.005, 1.005, 1.005], 1.0, 0.001, f"fitted has 1.005x the MSE of {DEFAULT_BASELINE} at "
                                        "equal spp (no difference), 1.005x at equal time (no "
                                        "difference)."),
    # The trend, 1.27x, 0.92x, 0.82x: it depends on spp, never "no difference".
    ([1.27, 0.92, 0.82], 1.0, 0.02, f"fitted has 0.986x the MSE of {DEFAULT_BASELINE} at equal "
                                    "spp (depends on spp: worse at 1 spp, better at 4, 16 spp), "
                                    "0.986x at equal time (depends on spp: worse at 1 spp, "
                                    "better at 4, 16 spp)."),
])
def test_verdict_line(factors, slower, jitter, first):
    report = _synthetic_report(factors, slower, jitter)
    lines = report["conclusion"].splitlines()
    assert lines[0] == first, lines[0]
    assert fit_report.verdict_line(report) == first
    assert lines[1] == ("Predicted variance on held-out reference data: fitted has 0.75x the "
                        "start's (lower; 0.80x on the fit's own data).")
    assert not any(x.startswith("The measures disagree") for x in lines)
    assert "error:" not in report["conclusion"]  # no line may read as an error line
    disagree = _synthetic_report(factors, slower, jitter, median=[0.3, 0.3, 0.3])
    assert any(x.startswith("The measures disagree") for x in
               disagree["conclusion"].splitlines()) == (state_of(report) != "better")


def test_trend_is_stated_per_spp():
    """The trend of the issue is a clear fall with spp, in the summary and in the sentence."""
    report = _synthetic_report([1.27, 0.92, 0.82])
    summary = report["summary"]["mse_ratio_fitted_over_baseline_equal_spp"]
    assert summary["trend"]["direction"] == "falls"
    assert summary["trend"]["log_ratio_per_doubling"] < 0
    (mse_line,) = [x for x in report["conclusion"].splitlines() if x.startswith("On the image MSE,")]
    assert re.search(r"; per spp 1\.27x \+- \S+ at 1, 0\.920x \+- \S+ at 4, 0\.82x \+- \S+ at "
                     r"16: falls with spp\.$", mse_line), mse_line
    assert "no difference" not in mse_line
    flat = _synthetic_report([0.8, 0.8, 0.8])
    assert flat["summary"]["mse_ratio_fitted_over_baseline_equal_spp"]["trend"]["direction"] \
        == "flat"
    assert "no clear trend with spp" in flat["conclusion"]


def test_every_ratio_is_fitted_over_the_baseline():
    """Fitted with half the baseline's error and twice its time: every equal-spp ratio is 0.5
    (below 1: fitted better), every equal-time ratio 1.0, the time ratio 2, per spp and in the
    summary; the spp line and the verdict read the same way."""
    report = _synthetic_report([0.5, 0.5, 0.5], slower=2.0, jitter=0.0)
    summary = report["summary"]
    assert summary["time_ratio_fitted_over_baseline"] == pytest.approx(2.0)
    for spp_key, time_key in RATIO_KEYS.values():
        for where in (summary, *report["validation"]):
            assert where[spp_key]["ratio"] == pytest.approx(0.5)
            assert where[time_key]["ratio"] == pytest.approx(1.0)
        assert summary[spp_key]["error_reduction"] == pytest.approx(0.5)
    for entry in report["validation"]:
        assert entry["time_ratio_fitted_over_baseline"] == pytest.approx(2.0)
        line = fit_report.spp_line(entry)
        assert f"{entry['spp']} spp, 2 frames x 3 seeds: fitted/baseline mse 0.50x +- 0 " \
               "(equal time 1.000x +- 0)" in line, line
    assert report["conclusion"].startswith(f"fitted has 0.50x the MSE of {DEFAULT_BASELINE} at "
                                           "equal spp (better)")
    assert "Time per frame: fitted takes 2.00x the baseline's." in report["conclusion"]
    # --objective relative: the verdict line names relMSE; the median, twice as bad, is worse.
    # A named baseline is named by its flags, in the verdict and in what the ratios are.
    relative = _synthetic_report([0.5, 0.5, 0.5], median=[2.0, 2.0, 2.0], objective="relative",
                                 baseline="estimate")
    assert relative["conclusion"].startswith(f"fitted has 0.50x the relMSE of "
                                             f"{ESTIMATE_BASELINE} at equal spp (better)")
    assert f"Ratios are fitted over {ESTIMATE_BASELINE}, below 1" in relative["conclusion"]
    assert relative["settings"]["baseline_flags"] == ["--mode", "union", "--alpha", "estimate"]
    (median_line,) = [x for x in relative["conclusion"].splitlines()
                      if x.startswith("On the median pixel error,")]
    assert median_line.startswith("On the median pixel error, fitted has 2.00x the baseline's "
                                  "at equal spp (worse"), median_line


def test_error_bars_from_three_seeds():
    """Per-seed ratios 0.9, 1.0, 1.1 at every spp (jitter 0.1 around 1): the ratio is the
    ratio of the means over seeds, 1.0; its standard error the per-seed logs' over sqrt(3); the
    range two of them either side in the log. One seed: no error bar, and the verdict says so."""
    report = _synthetic_report([1.0, 1.0, 1.0], jitter=0.1)
    logs = np.log([0.9, 1.0, 1.1])
    log_se = np.std(logs, ddof=1) / math.sqrt(3)
    for entry in report["validation"]:
        ratio = entry["mse_ratio_fitted_over_baseline_equal_spp"]
        assert ratio["seeds"] == 3 and entry["seeds"] == 3
        assert len(entry["fitted"]["per_render"]) == 6  # 2 frames x 3 seeds
        assert ratio["ratio"] == pytest.approx(1.0)
        assert ratio["log_standard_error"] == pytest.approx(log_se)
        assert ratio["standard_error"] == pytest.approx(log_se)
        assert ratio["range"] == pytest.approx([math.exp(-2 * log_se), math.exp(2 * log_se)])
    summary = report["summary"]["mse_ratio_fitted_over_baseline_equal_spp"]
    # Three independent spp: the mean of their logs has sqrt(3) times less error.
    assert summary["log_standard_error"] == pytest.approx(log_se / math.sqrt(3))
    one = _synthetic_report([0.8, 0.8, 0.8], seeds=1)
    entry = one["validation"][0]["mse_ratio_fitted_over_baseline_equal_spp"]
    assert entry["standard_error"] is None and entry["range"] is None
    assert one["conclusion"].splitlines()[0] == (
        f"fitted has 0.80x the MSE of {DEFAULT_BASELINE} at equal spp (uncertain), 0.80x at "
        "equal time (uncertain); one seed leaves no error bar (give --validation-seeds 2 or "
        "more).")


def test_plot_axes_fit_the_data(tmp_path):
    """The plot of a synthetic report: four panels (MSE, median pixel error, the ratios with
    error bars, MSE against time), limits from the data; log where the ratios span decades."""
    from matplotlib import pyplot as plt

    captured = {}
    real_savefig = plt.Figure.savefig

    def capture(figure, *args, **kwargs):
        captured["axes"] = figure.axes
        return real_savefig(figure, *args, **kwargs)

    for factors, scale in (([1.27, 0.92, 0.82], "linear"), ([30.0, 1.0, 0.05], "log")):
        report = _synthetic_report(factors)
        plt.Figure.savefig = capture
        try:
            fit_report.write_plot(report, str(tmp_path / "plot.png"))
        finally:
            plt.Figure.savefig = real_savefig
        mse, median, ratios, by_time = captured["axes"]
        assert "median pixel error" in median.get_ylabel()
        assert "fitted / baseline" in ratios.get_ylabel() and "below 1" in ratios.get_ylabel()
        assert [t.get_text() for t in mse.get_legend().get_texts()][:2] == [
            "baseline: dlrender's default: --mode auto --alpha tree",
            "fitted: --mode union --alpha fitted (features family)"]
        assert ratios.get_yscale() == scale
        low, high = ratios.get_ylim()
        values = [e["mse_ratio_fitted_over_baseline_equal_spp"]["ratio"]
                  for e in report["validation"]]
        assert low < min(values) and max(values) < high
        assert high / low < 2 * max(values) / min(values)  # a margin, not the decades of old
        lo, hi = mse.get_ylim()
        errors = [e[m]["mse"] for e in report["validation"] for m in ("baseline", "fitted")]
        # The ground truth's 1e-6, far below, is not drawn and does not stretch the axis.
        assert min(errors) / 2 < lo < min(errors) and max(errors) < hi < 2 * max(errors)
    assert (tmp_path / "plot.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_errors_match_the_images(fitted):
    """The MSE is OpenImageIO's ImageBufAlgo.compare over the same files, relMSE and the
    median pixel error numpy's over the images read back; the renders are what the report says
    they are: held-out seeds, the ground truth per-light, the baseline dlrender's default alpha
    in the union, fitted the union."""
    out, result = fitted
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "params.report.json").read_text())
    v = out / "params.json.work" / "validation"
    paths = (v / "truth.0002.exr", v / "truth.variance.0002.exr",
             v / "baseline.spp0001.seed0.0002.exr", v / "fitted.spp0004.seed2.0002.exr")
    truth, variance, baseline, fitted_ = read_images(*paths)
    entries = {e["spp"]: e for e in report["validation"]}
    for image, path, spp, method, seed in ((baseline, paths[2], 1, "baseline", 0),
                                           (fitted_, paths[3], 4, "fitted", 2)):
        (frame,) = [r for r in entries[spp][method]["per_render"]
                    if r["frame"] == 2 and r["seed_index"] == seed]
        assert frame["mse"] == pytest.approx(oiio_mse(paths[0], path), rel=1e-4)
        error = image.pixels - truth.pixels
        assert frame["relmse"] == pytest.approx(
            np.mean(error ** 2 / (truth.pixels ** 2 + 0.01)), rel=1e-9)
        assert frame["median_error"] == pytest.approx(np.median((error @ LUMINANCE) ** 2),
                                                      rel=1e-9)
        assert image.meta["dl:seed"] == str(2 + seed) and image.meta["dl:spp"] == spp
    assert fitted_.meta["dl:alpha"] == f"fitted:{out / 'params.json'}"
    assert fitted_.meta["dl:mode"] == "union"
    assert (baseline.meta["dl:alpha"], baseline.meta["dl:mode"]) == ("tree", "union")
    assert truth.meta["dl:mode"] == "per-light" and truth.meta["dl:seed"] == "1"
    assert truth.meta["dl:sampler"] == "independent"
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
    assert (image.width, image.height, image.channels in (3, 4)) == (1800, 420, True)


# ------------------------------------------------------------------------------------------------
# Refused command lines: one message naming the flag or file, exit status 2, nothing written


@pytest.mark.parametrize("change, message", [
    ({"frames": "1-"}, "--frames: frame range '1-'"),
    ({"frames": "1:4"}, "--frames: frame range '1:4': ':' is ambiguous"),
    ({"options": ["--validation-frames", "x"]}, "--validation-frames: frame range 'x'"),
    ({"options": ["--spp-list", "1,x"]}, "--spp-list: '1,x': 'x' is not a whole number"),
    ({"options": ["--spp-list", "0,4"]}, "--spp-list: '0,4': 0 is not at least 1"),
    ({"options": ["--validation-seeds", "0"]}, "argument --validation-seeds: 0 is not at least 1"),
    ({"options": ["--spp-list", "4,4"]}, "--spp-list: '4,4' names a sample count twice"),
    ({"options": ["--spp-list", ""]}, "--spp-list: '': '' is not a whole number"),
    ({"scene": "missing.json"}, "scene missing.json does not exist"),
    ({"output": "params.txt"}, "-o: params.txt: expected the parameters' .json file"),
    ({"options": ["--dlfit", "/nonexistent/dlfit"]},
     "--dlfit: /nonexistent/dlfit is not an executable file"),
    ({"options": ["--baseline", "fitted"]}, "argument --baseline: invalid choice: 'fitted'"),
    ({"options": ["--baseline", ""]}, "argument --baseline: invalid choice: ''"),
    ({"options": ["--family", "tree"]}, "argument --family: invalid choice: 'tree'"),
    ({"extra": ["--alpha", "power"]}, "dlrender flag --alpha after '--' is set by dlbatch; use "
                                      "--baseline"),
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


def _visibility(**change) -> str:
    grid = {"cells": [1, 1, 1], "min": [0, 0, 0], "max": [1, 1, 1], "lanes": 1,
            "tree_leaf_size": 1, "log_weights": [0.5, -0.25]}
    grid.update(change)
    return json.dumps({"visibility": {k: v for k, v in grid.items() if v is not None}})


def test_load_params_refuses_what_dlrender_would(tmp_path):
    """Either family's params.json loads; a file with neither, both, or a non-finite or
    missing number dlbatch relies on is refused in one line naming the file and the key."""
    path = tmp_path / "params.json"
    for text, message in (("{", "no readable parameters"),
                          ("[]", "not a JSON object"),
                          ("{}", "no 'parameters' or 'visibility' object"),
                          ('{"parameters": {}}', "no 'parameters' or 'visibility' object"),
                          ('{"parameters": {"floor": NaN}}', "parameters.floor is nan"),
                          ('{"parameters": {"sun": "1"}}', "parameters.sun is '1'"),
                          ('{"parameters": {"sun": 1}, "visibility": {}}',
                           "both a 'parameters' and a 'visibility' object"),
                          ('{"visibility": [1]}', "'visibility' is [1], not an object"),
                          (_visibility(log_weights=None), "visibility.log_weights is missing"),
                          (_visibility(cells=None), "visibility.cells is missing"),
                          (_visibility(log_weights=[]), "visibility.log_weights is [], not a "
                                                        "non-empty list"),
                          (_visibility(log_weights=0.5), "visibility.log_weights is 0.5, not a "
                                                         "non-empty list"),
                          (_visibility(log_weights=[0.5, float("nan")]),
                           "visibility.log_weights[1] is nan, not a finite number"),
                          (_visibility(log_weights=[float("inf")]),
                           "visibility.log_weights[0] is inf, not a finite number"),
                          (_visibility(log_weights=[True]),
                           "visibility.log_weights[0] is True, not a finite number")):
        path.write_text(text)
        with pytest.raises(FitError) as caught:
            load_params(str(path))
        line = str(caught.value)
        assert message in line and str(path) in line and "\n" not in line, line
    path.write_text(_visibility())
    assert load_params(str(path))["visibility"]["log_weights"] == [0.5, -0.25]
    path.write_text('{"parameters": {"estimate": 1, "floor": 0.1}}')
    assert load_params(str(path))["parameters"] == {"estimate": 1, "floor": 0.1}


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
    alone (at both seeds of --validation-seeds 2), says why there is no held-out prediction, and
    the exit status is 1."""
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
                                   "--retries", "0", "--validation-seeds", "2", spp_list="1"),
                         timeout=90)
    assert result.returncode == 1, result.stderr
    for seed in (0, 1):
        assert re.search(rf"^dlbatch: error: validation fitted-1spp-seed{seed} frames 2: frame 2: "
                         rf"injected failure \(log: .*fitted-1spp-seed{seed}\.chunk002\."
                         rf"0002-0002\.try1\.log\)$", result.stderr, re.M), result.stderr
    assert re.search(r"^dlbatch: error: held-out prediction: dlfit --evaluate fitted failed "
                     r"\(exit status 1\): dlfit: error: injected evaluation failure \(log: "
                     r".*dlfit-evaluate-fitted\.log\)$", result.stderr, re.M), result.stderr
    report = json.loads((out / "params.report.json").read_text())
    assert sorted(f["render"] for f in report["failed"]) == ["fitted-1spp-seed0",
                                                             "fitted-1spp-seed1"]
    for failure in report["failed"]:
        assert failure["frames"] == [2] and "injected failure" in failure["error"]
    (entry,) = report["validation"]
    assert entry["frames"] == [1] and entry["seeds"] == 2
    assert sorted((r["seed_index"], r["frame"]) for r in entry["baseline"]["per_render"]) == \
        [(0, 1), (1, 1)]
    assert entry["mse_ratio_fitted_over_baseline_equal_spp"]["seeds"] == 2
    heldout = report["heldout"]
    assert "injected evaluation failure" in heldout["error"]
    assert heldout["predicted_variance_fitted"] is None
    assert heldout["predicted_variance_ratio_heldout"] is None
    lines = report["conclusion"].splitlines()
    assert lines[0].startswith("fitted has "), lines
    assert lines[1].startswith("No held-out prediction (dlfit --evaluate fitted failed"), lines
    assert "2 validation renders of a frame failed" in lines[-1], lines
    assert (out / "params.json").is_file() and (out / "params.report.png").is_file()
