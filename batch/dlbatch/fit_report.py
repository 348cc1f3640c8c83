"""The report of ``dlbatch fit``: three views of what the fitted alpha does against a baseline
(by default dlrender's own default, ``--mode auto --alpha tree``: what a user gets without the
fit; with --baseline NAME, ``--mode MODE --alpha NAME``), and a conclusion that states each,
whichever way it comes out; as JSON and as a plot.

1. **The held-out prediction**: dlfit's predicted variance of the fitted parameters and of the
   fit's starting point (tree x visibility: the light tree; the six features: the estimate
   strategy up to their clamp) on reference data rendered at the validation seed, which the fit
   never saw. It is the variance of the union's one-sample estimate at shading points, the part
   of the noise alpha can change.
2. **Image errors** against the per-light ground truth, per spp and method: MSE (the mean over
   pixels and channels of the squared error; over frames and seeds, their mean), relMSE (each squared
   error over ref^2 + 0.01) and the median pixel error (the median over pixels of the
   luminance's squared error; over frames and seeds, the mean of the medians). The means are dominated by
   a few pixels whose noise is the camera's jitter (footprints straddling edges, shadow
   boundaries and, with --with-emitted, luminaires seen directly), the same for every alpha; the
   median says what the typical pixel does. The images hold the reflected direct light alone
   (dlrender --no-emitted) unless --with-emitted is given.
3. **Time**: dlrender's render time per frame, t_m.

With E_m one of the image errors of method m (``baseline`` or ``fitted``), at each spp, every
ratio is **fitted over the baseline: below 1, fitted has less error**:

* ``METRIC_ratio_fitted_over_baseline_equal_spp`` = E_fitted / E_baseline;
* ``METRIC_ratio_fitted_over_baseline_equal_time`` = (E_fitted t_fitted) / (E_baseline
  t_baseline): the error fitted would have in the baseline's time, over the baseline's (the
  inverse of the ratio of efficiencies 1 / (E t));
* ``time_ratio_fitted_over_baseline`` = t_fitted / t_baseline.

Every compared render is repeated at --validation-seeds seeds (3 by default); each ratio holds
its value (the ratio of the means over frames and seeds), its standard error from the spread of
the per-seed ratios (in the log, by the delta method) and a range of two standard errors. The
summary, under the same keys, is the geometric mean over the spp with the combined standard
error of the per-spp logs, and the trend: the weighted slope of the log ratio over log2 spp,
"falls" or "rises" when it is clear (more than two standard errors and a change of more than
1% over the spp measured). A clear trend with spp that disagree is "depends on spp", never "no
difference". The conclusion's first line is the verdict on the fit's own measure (MSE, or
relMSE with --objective relative), then one sentence per view.

The ground truth's own variance adds to both methods' errors alike (the renders are independent
of it), which pulls the ratios towards 1: the report states what it adds to each metric, and the
conclusion warns when that is not small.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from dlbatch.fit import FitSettings
    from dlbatch.image_compare import Errors

FORMAT = "dlbatch-fit-report"
# 2: every ratio fitted over the baseline, with standard errors from seeds. 3: the baseline is
# chosen (--baseline, by default dlrender's default rather than --alpha estimate), so its method
# key is "baseline", not "estimate", and settings record its name and flags; the fit may be
# tree x visibility (fit.visibility instead of fit.parameters).
VERSION = 3
METHODS = ("baseline", "fitted")
# dlrender's own defaults: what the baseline "default" renders with, by giving neither flag.
DLRENDER_DEFAULT = "--mode auto --alpha tree"
# The image errors (fields of image_compare.Errors) and their names in the conclusion.
METRICS = {"mse": "image MSE", "relmse": "relMSE", "median_error": "median pixel error"}
# What the ground truth's noise adds to each metric, under ground_truth.
_NOISE_KEYS = {"mse": "mean_variance", "relmse": "mean_relative_variance",
               "median_error": "median_luminance_variance"}
# The ground truth's noise as a share of the smallest error above which the conclusion warns.
_TRUTH_NOISE_WARNING = 0.1
# A change smaller than this is no difference worth having, however sure it is.
_NEGLIGIBLE = 0.01


@dataclass
class Measurements:
    """What the validation renders measured, per frame; renders that failed are absent."""

    truth_noise: dict[int, Errors | None]  # what the ground truth's variance adds to each error
    truth_seconds: dict[int, float]
    # (method, spp, seed index) -> frame -> errors, and -> frame -> render time
    errors: dict[tuple[str, int, int], dict[int, Errors]]
    seconds: dict[tuple[str, int, int], dict[int, float]]


def family_of(params: dict[str, Any]) -> str:
    """The family of a params.json that fit.load_params accepted: "visibility" (tree x
    visibility) or "features" (the six features)."""
    return "visibility" if "visibility" in params else "features"


def _model(params: dict[str, Any]) -> dict[str, Any]:
    """What the report holds of the fitted model: the features' parameters and the objective
    at uniform alpha; or the visibility grid's shape (its weights stay in params.json), the
    range of its log weights, and the fit's grid and smoothness settings."""
    if family_of(params) == "features":
        return {"parameters": params.get("parameters"),
                "objective_uniform": params.get("objective_uniform")}
    grid = params["visibility"]
    weights = grid["log_weights"]
    return {"visibility": {**{k: v for k, v in grid.items() if k != "log_weights"},
                           "weights": len(weights),
                           "log_weight_range": [min(weights), max(weights)]},
            "grid": params.get("grid"), "smoothness": params.get("smoothness")}


def baseline_description(name: str, flags: list[str]) -> str:
    """What the baseline renders with: "dlrender's default: --mode auto --alpha tree" or its
    flags, "--mode union --alpha estimate"."""
    return f"dlrender's default: {DLRENDER_DEFAULT}" if name == "default" else " ".join(flags)


def baseline_phrase(name: str, flags: list[str]) -> str:
    """"the baseline (dlrender's default: --mode auto --alpha tree)", for every text that
    names it."""
    return f"the baseline ({baseline_description(name, flags)})"


def _baseline_of(report: dict[str, Any]) -> str:
    settings = report["settings"]
    return baseline_phrase(settings["baseline"], settings["baseline_flags"])


def ratio_keys(metric: str) -> tuple[str, str]:
    """The keys of ``metric``'s equal-spp and equal-time ratios (fitted over the baseline) in a
    validation entry and in the summary."""
    return (f"{metric}_ratio_fitted_over_baseline_equal_spp",
            f"{metric}_ratio_fitted_over_baseline_equal_time")


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b is not None and b > 0 and a > 0 else None


def _with_error(ratio: float | None, log_se: float | None, seeds: int) -> dict[str, Any]:
    """A ratio with its standard error (from the log's, by the delta method) and a range of two
    standard errors either side in the log, which stays positive."""
    if ratio is None:
        return {"ratio": None, "standard_error": None, "log_standard_error": None,
                "range": None, "seeds": seeds}
    spread = ([ratio * math.exp(-2 * log_se), ratio * math.exp(2 * log_se)]
              if log_se is not None else None)
    return {"ratio": ratio, "standard_error": ratio * log_se if log_se is not None else None,
            "log_standard_error": log_se, "range": spread, "seeds": seeds}


def _seed_log_se(per_seed: list[float | None]) -> float | None:
    """The standard error of the mean log ratio over the seeds; None below two seeds."""
    logs = [math.log(r) for r in per_seed if r is not None]
    if len(logs) < 2:
        return None
    m = sum(logs) / len(logs)
    return math.sqrt(sum((x - m) ** 2 for x in logs) / (len(logs) - 1) / len(logs))


def _spp_entry(spp: int, m: Measurements, frames: list[int], seeds: int) -> dict[str, Any]:
    """One spp's figures over the frames every render of it at every seed (and the ground
    truth) has. Each seed is an independent repeat of the whole comparison; the ratios' error
    bars come from their spread over the seeds."""
    keys = [(method, spp, s) for method in METHODS for s in range(seeds)]
    common = [f for f in frames if f in m.truth_noise
              and all(f in m.errors.get(k, {}) for k in keys)]
    entry: dict[str, Any] = {"spp": spp, "frames": common, "seeds": seeds}

    def mean_of(method: str, metric: str, s: int | None = None) -> float | None:
        chosen = range(seeds) if s is None else [s]
        return _mean([getattr(m.errors[method, spp, i][f], metric) for i in chosen
                      for f in common])

    def time_of(method: str, s: int | None = None) -> float | None:
        chosen = range(seeds) if s is None else [s]
        values = [m.seconds.get((method, spp, i), {}).get(f) for i in chosen for f in common]
        return None if None in values else _mean(values)  # type: ignore[arg-type]

    for method in METHODS:
        entry[method] = {
            **{metric: mean_of(method, metric) for metric in METRICS},
            "seconds_per_frame": time_of(method),
            "per_render": [{"frame": f, "seed_index": s,
                            **{metric: getattr(m.errors[method, spp, s][f], metric)
                               for metric in METRICS},
                            "seconds": m.seconds.get((method, spp, s), {}).get(f)}
                           for s in range(seeds) for f in common],
        }
    b, f = entry["baseline"], entry["fitted"]
    time_ratio = _ratio(f["seconds_per_frame"], b["seconds_per_frame"])
    entry["time_ratio_fitted_over_baseline"] = time_ratio
    for metric in METRICS:
        spp_key, time_key = ratio_keys(metric)
        per_seed = [_ratio(mean_of("fitted", metric, s), mean_of("baseline", metric, s))
                    for s in range(seeds)] if common else []
        per_seed_time = [_ratio(r * tf, tb) if r is not None and tf and tb else None
                         for r, tf, tb in zip(per_seed, (time_of("fitted", s) for s in
                                                         range(seeds)),
                                              (time_of("baseline", s) for s in range(seeds)))]
        ratio = _ratio(f[metric], b[metric])
        entry[spp_key] = _with_error(ratio, _seed_log_se(per_seed), seeds)
        entry[time_key] = _with_error(
            ratio * time_ratio if ratio is not None and time_ratio is not None else None,
            _seed_log_se(per_seed_time), seeds)
    return entry


def _trend(points: list[tuple[int, dict[str, Any]]]) -> dict[str, Any] | None:
    """The slope of the log ratio over log2 spp, weighted by the seeds' standard errors, with
    its own standard error; "falls" or "rises" when it is more than two of them from 0 and the
    fitted line moves the ratio by more than _NEGLIGIBLE over the spp measured, else "flat"."""
    usable = [(math.log2(spp), math.log(r["ratio"]), r["log_standard_error"])
              for spp, r in points if r["ratio"] is not None and r["log_standard_error"]]
    if len(usable) < 2 or len({x for x, _, _ in usable}) < 2:
        return None
    w = [1 / se ** 2 for _, _, se in usable]
    xm = sum(wi * x for wi, (x, _, _) in zip(w, usable)) / sum(w)
    ym = sum(wi * y for wi, (_, y, _) in zip(w, usable)) / sum(w)
    sxx = sum(wi * (x - xm) ** 2 for wi, (x, _, _) in zip(w, usable))
    slope = sum(wi * (x - xm) * (y - ym) for wi, (x, y, _) in zip(w, usable)) / sxx
    slope_se = math.sqrt(1 / sxx)
    span = max(x for x, _, _ in usable) - min(x for x, _, _ in usable)
    clear = abs(slope) > 2 * slope_se and abs(slope * span) > math.log1p(_NEGLIGIBLE)
    return {"log_ratio_per_doubling": slope, "standard_error": slope_se,
            "direction": ("falls" if slope < 0 else "rises") if clear else "flat"}


def _metric_summary(validation: list[dict[str, Any]], metric: str) -> dict[str, Any]:
    """The geometric means over spp of ``metric``'s two ratios, with the standard error of the
    mean log ratio from the per-spp ones (the spp are independent renders), and the trend."""
    result: dict[str, Any] = {}
    for key in ratio_keys(metric):
        cells = [e[key] for e in validation if e[key]["ratio"] is not None]
        if not cells:
            result[key] = {**_with_error(None, None, 0), "error_reduction": None, "trend": None}
            continue
        centre = sum(math.log(c["ratio"]) for c in cells) / len(cells)
        ses = [c["log_standard_error"] for c in cells]
        log_se = (math.sqrt(sum(se ** 2 for se in ses)) / len(ses)
                  if None not in ses else None)
        summary = _with_error(math.exp(centre), log_se, min(c["seeds"] for c in cells))
        summary["error_reduction"] = 1 - summary["ratio"]
        summary["trend"] = _trend([(e["spp"], e[key]) for e in validation])
        result[key] = summary
    return result


# ------------------------------------------------------------------------------------------------
# The conclusion


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _percent(x: float) -> str:
    """A share as a percentage with two significant digits at most: 23%, 4.5%, 0.012%."""
    p = 100 * x
    if abs(p) >= 9.95:
        return f"{p:.0f}%"
    if abs(p) >= 0.995:
        return f"{p:.1f}%"
    return f"{p:.2g}%"


def _times(x: float) -> str:
    """A ratio as a multiple: 0.77x, 2.41x, 0.042x; within 10% of 1, three decimals (0.986x),
    so that a small change does not read as none."""
    if abs(x - 1) < 0.1:
        return f"{x:.3f}x"
    return f"{x:.2f}x" if 0.0995 <= x < 99.5 else f"{x:.2g}x"


def state(ratio: dict[str, Any]) -> str:
    """The verdict on one ratio of fitted over the baseline (below 1: fitted has less error):
    "better" | "worse" (its two-standard-error range is below or above 1) | "no clear
    difference" (the range holds 1) | "no difference" (within _NEGLIGIBLE of 1, however sure)
    | "uncertain" (one seed: no error bar) | "unknown" (not measured)."""
    r, spread = ratio["ratio"], ratio["range"]
    if r is None:
        return "unknown"
    if spread is None:
        return "uncertain"
    if abs(math.log(r)) < math.log1p(_NEGLIGIBLE):
        return "no difference"
    if spread[1] < 1:
        return "better"
    if spread[0] > 1:
        return "worse"
    return "no clear difference"


def _overall(summary: dict[str, Any], per_spp: list[tuple[int, str]]) -> str:
    """A metric's verdict over all spp: the summary's, unless the trend is clear and the spp
    disagree: then "depends on spp: worse at 1 spp, better at 4, 16 spp", never "no
    difference"."""
    trend = summary["trend"]
    if trend and trend["direction"] != "flat" and len({s for _, s in per_spp}) > 1:
        groups: dict[str, list[int]] = {}
        for spp, verdict in per_spp:
            groups.setdefault(verdict, []).append(spp)
        return "depends on spp: " + ", ".join(
            f"{verdict} at {', '.join(map(str, spps))} spp" for verdict, spps in groups.items())
    return state(summary)


def _pm(ratio: dict[str, Any]) -> str:
    """"0.82x +- 0.03" (one standard error), or the ratio alone without one."""
    text = _times(ratio["ratio"])
    if ratio["standard_error"] is not None:
        text += f" +- {ratio['standard_error']:.2g}"
    return text


def _view_phrase(summary: dict[str, Any], verdict: str, where: str) -> str:
    text = f"{_times(summary['ratio'])} {where} ({verdict}"
    if summary["range"] is not None:
        text += f", 2 s.e. {_times(summary['range'][0])} to {_times(summary['range'][1])}"
    return text + ")"


def _metric_sentence(report: dict[str, Any], metric: str) -> str:
    """"On the image MSE, fitted has 0.82x the baseline's at equal spp (better, ...), 1.05x at equal
    time (worse, ...); per spp 1.27x +- 0.04 at 1, ...: falls with spp."."""
    name = METRICS[metric]
    summary = report["summary"]
    spp_key, time_key = ratio_keys(metric)
    if summary[spp_key]["ratio"] is None:
        return f"The {name} was not measured."
    rows = [e for e in report["validation"] if e[spp_key]["ratio"] is not None]
    views = []
    for key, where in ((spp_key, "the baseline's at equal spp"), (time_key, "at equal time")):
        if summary[key]["ratio"] is not None:
            verdict = _overall(summary[key], [(e["spp"], state(e[key])) for e in rows])
            views.append(_view_phrase(summary[key], verdict, where))
    # "On the median pixel error, ...", not "Median pixel error: ...": a line with "error:"
    # reads as an error line to whoever greps the log.
    text = f"On the {name}, fitted has {', '.join(views)}"
    text += "; per spp " + ", ".join(f"{_pm(e[spp_key])} at {e['spp']}" for e in rows)
    trend = summary[spp_key]["trend"]
    if trend is not None:
        text += (f": {trend['direction']} with spp" if trend["direction"] != "flat"
                 else ": no clear trend with spp")
    return text + "."


def verdict_line(report: dict[str, Any]) -> str:
    """The report's first line: who won on the fit's own measure (relMSE for --objective
    relative, else the image MSE), at equal spp and at equal time."""
    metric = "relmse" if report["settings"]["objective"] == "relative" else "mse"
    name = {"mse": "MSE", "relmse": "relMSE"}[metric]
    summary = report["summary"]
    spp_key, time_key = ratio_keys(metric)
    if summary[spp_key]["ratio"] is None:
        return (f"No verdict: the validation renders left no frame with the ground truth and "
                f"both methods at some spp.")
    parts = []
    for key, where in ((spp_key, "equal spp"), (time_key, "equal time")):
        if summary[key]["ratio"] is not None:
            verdict = _overall(summary[key], [(e["spp"], state(e[key]))
                                              for e in report["validation"]
                                              if e[key]["ratio"] is not None])
            parts.append((_times(summary[key]["ratio"]), where, verdict))
    (r0, w0, v0), rest = parts[0], parts[1:]
    text = f"fitted has {r0} the {name} of {_baseline_of(report)} at {w0} ({v0})"
    text += "".join(f", {r} at {w} ({v})" for r, w, v in rest)
    if "uncertain" in (v for _, _, v in parts):
        text += "; one seed leaves no error bar (give --validation-seeds 2 or more)"
    return text + "."


def _heldout_sentence(report: dict[str, Any]) -> str:
    heldout, fit = report["heldout"], report["fit"]
    ratio = heldout["predicted_variance_ratio_heldout"]
    if ratio is None:
        return f"No held-out prediction ({heldout['error'] or 'no figures'})."
    word = ("lower" if ratio < 1 - _NEGLIGIBLE else "higher" if ratio > 1 + _NEGLIGIBLE
            else "no difference")
    text = (f"Predicted variance on held-out reference data: fitted has {_times(ratio)} the "
            f"start's ({word}")
    before, after = fit.get("predicted_variance_before"), fit.get("predicted_variance_after")
    if _positive(before) and _number(after):
        text += f"; {_times(after / before)} on the fit's own data"
    return text + ")."


def conclusion(report: dict[str, Any]) -> str:
    """The verdict line, then one sentence per view of the fit, whichever way they come out.
    Every ratio is fitted over the baseline: below 1, fitted has less error."""
    lines = [verdict_line(report), _heldout_sentence(report)]
    lines += [_metric_sentence(report, metric) for metric in METRICS]
    spp_states = {metric: state(report["summary"][ratio_keys(metric)[0]]) for metric in METRICS}
    if spp_states["mse"] != spp_states["median_error"] and "unknown" not in spp_states.values():
        lines.append("The measures disagree: the means (MSE, relMSE) are dominated by a few "
                     "pixels, the brightest for the MSE and the dimmest for relMSE, often those "
                     "whose noise is the camera's jitter (footprints straddling edges, shadow "
                     "boundaries and, with --with-emitted, luminaires seen directly), the same "
                     "for every alpha; the median pixel error shows the typical pixel, where "
                     "alpha acts.")
    slower = report["summary"]["time_ratio_fitted_over_baseline"]
    if slower is not None:
        lines.append(f"Time per frame: fitted takes {_times(slower)} the baseline's.")
    frames = sorted({f for e in report["validation"] for f in e["frames"]})
    spps = [e["spp"] for e in report["validation"] if e["frames"]]
    if spps:
        seeds = report["settings"]["validation_seeds"]
        lines.append(f"Ratios are fitted over {_baseline_of(report)}, below 1 where fitted "
                     f"has less error; geometric means over spp {','.join(map(str, spps))}, "
                     f"{_count(len(frames), 'frame')} and {_count(seeds, 'seed')}, against a "
                     f"{report['ground_truth']['spp']} spp per-light ground truth; +- is one "
                     f"standard error from the spread over the seeds.")
    truth = report["ground_truth"]
    noisy = [f"{_percent(truth[f'share_of_smallest_{metric}'])} of the smallest {name}"
             for metric, name in METRICS.items()
             if (truth[f"share_of_smallest_{metric}"] or 0) > _TRUTH_NOISE_WARNING]
    if noisy:
        lines.append(f"Caution: the ground truth's own noise is {_names(noisy)}, which pulls "
                     f"those ratios towards 1; raise --ground-truth-spp.")
    if report["failed"]:
        failed = sum(len(f["frames"]) for f in report["failed"])
        lines.append(f"{_count(failed, 'validation render')} of a frame failed and "
                     f"{'is' if failed == 1 else 'are'} left out, with that frame's other "
                     f"renders at the same spp (see 'failed').")
    return "\n".join(lines)


def _names(names: list[str]) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


# ------------------------------------------------------------------------------------------------
# The report


def _heldout(prediction: dict[str, Any]) -> dict[str, Any]:
    start, fitted = prediction["predicted_variance_start"], prediction["predicted_variance_fitted"]
    return {**prediction,
            "predicted_variance_ratio_heldout": (fitted / start if _positive(start)
                                                 and _number(fitted) else None)}


def build_report(settings: FitSettings, params: dict[str, Any], fit_seconds: float,
                 reference: dict[str, Any], prediction: dict[str, Any], m: Measurements,
                 failed: list[dict[str, Any]], wall_seconds: float) -> dict[str, Any]:
    frames = settings.validation_frames
    validation = [_spp_entry(spp, m, frames, settings.validation_seeds)
                  for spp in sorted(settings.spp_list)]
    time_ratios = [e["time_ratio_fitted_over_baseline"] for e in validation
                   if e["time_ratio_fitted_over_baseline"] is not None]
    summary = {
        "time_ratio_fitted_over_baseline": (
            math.exp(sum(map(math.log, time_ratios)) / len(time_ratios)) if time_ratios
            else None),
        **{key: value for metric in METRICS
           for key, value in _metric_summary(validation, metric).items()},
    }

    noises = [n for n in m.truth_noise.values() if n is not None]
    ground_truth: dict[str, Any] = {"mode": "per-light", "spp": settings.ground_truth_spp,
                                    "frames": sorted(m.truth_noise)}
    for metric, key in _NOISE_KEYS.items():
        noise = _mean([getattr(n, metric) for n in noises])
        smallest = [e[method][metric] for e in validation for method in METHODS
                    if e[method][metric] is not None]
        ground_truth[key] = noise
        ground_truth[f"share_of_smallest_{metric}"] = (
            noise / min(smallest) if noise is not None and smallest and min(smallest) > 0
            else None)
    ground_truth["seconds_per_frame"] = _mean(list(m.truth_seconds.values()))

    solver = params.get("solver", {}) if isinstance(params.get("solver"), dict) else {}
    before, after = params.get("predicted_variance_before"), params.get("predicted_variance_after")
    o_before, o_after = params.get("objective_before"), params.get("objective_after")
    report: dict[str, Any] = {
        "format": FORMAT,
        "version": VERSION,
        "scene": settings.scene,
        "frames": settings.frames,
        "validation_frames": frames,
        "params": settings.params,
        "workdir": settings.workdir,
        "log_dir": settings.log_dir,
        "plot": settings.plot,
        "settings": {
            "mode": settings.mode, "resolution": settings.resolution,
            "reference_pixels": settings.reference_pixels,
            "reference_samples": settings.reference_samples, "seed": settings.seed,
            "ground_truth_seed": settings.ground_truth_seed,
            "validation_seed": settings.validation_seed,
            "validation_seeds": settings.validation_seeds,
            "ground_truth_spp": settings.ground_truth_spp, "spp_list": sorted(settings.spp_list),
            "max_iterations": settings.max_iterations, "objective": settings.objective,
            "family": settings.family, "objective_spp": settings.objective_spp,
            "baseline": settings.baseline,
            "baseline_flags": settings.method_flags("baseline"),
            "fitted_flags": settings.method_flags("fitted"),
            "emitted": settings.emitted,
            "chunk": settings.chunk_size,
            "retries": settings.retries, "extra": settings.extra,
            "dlrender": settings.dlrender, "dlfit": settings.dlfit,
        },
        "reference_data": reference,
        "fit": {
            "family": family_of(params),
            "formula": params.get("family"),
            **_model(params),
            "objective_spp": params.get("objective_spp"),
            "objective_before": o_before, "objective_after": o_after,
            "objective_reduction": (1 - o_after / o_before
                                    if _positive(o_before) and _number(o_after) else None),
            "predicted_variance_before": before, "predicted_variance_after": after,
            "predicted_variance_reduction": (1 - after / before
                                             if _positive(before) and _number(after) else None),
            "seconds": fit_seconds,
            "solver_seconds": solver.get("seconds"),
            "iterations": solver.get("iterations"),
            "termination": solver.get("termination"),
            "successful": solver.get("successful"),
            "data": params.get("data"),
        },
        "heldout": _heldout(prediction),
        "ground_truth": ground_truth,
        "validation": validation,
        "summary": summary,
        "failed": failed,
        "wall_seconds": wall_seconds,
    }
    report["conclusion"] = conclusion(report)
    return report


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _positive(x: Any) -> bool:
    return _number(x) and x > 0


def spp_line(entry: dict[str, Any]) -> str:
    """A progress line of one spp: each metric's ratio fitted over the baseline with its
    standard error, at equal spp and at equal time, then the methods' own figures."""
    head = (f"{entry['spp']} spp, {_count(len(entry['frames']), 'frame')} x "
            f"{_count(entry['seeds'], 'seed')}")
    if entry["baseline"]["mse"] is None:
        return head + ": not measured"
    ratios = []
    for metric in METRICS:
        spp_key, time_key = ratio_keys(metric)
        if entry[spp_key]["ratio"] is not None:
            text = f"{metric} {_pm(entry[spp_key])}"
            if entry[time_key]["ratio"] is not None:
                text += f" (equal time {_pm(entry[time_key])})"
            ratios.append(text)

    def figures(method: str) -> str:
        e = entry[method]
        seconds = e["seconds_per_frame"]
        return (f"{method} MSE {e['mse']:.4g} relMSE {e['relmse']:.4g} median "
                f"{e['median_error']:.3g}" + (f" {1000 * seconds:.1f} ms" if seconds else ""))

    return (f"{head}: fitted/baseline {', '.join(ratios)}; "
            f"{figures('baseline')}, {figures('fitted')}")


def _write_atomically(path: str, write) -> None:
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = target.with_name(f".{target.stem}.tmp-{os.getpid()}{target.suffix}")
    try:
        write(temporary)
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)


def write_json(report: dict[str, Any], path: str) -> None:
    # allow_nan=False: a NaN would make the file unreadable to strict JSON parsers.
    text = json.dumps(report, indent=2, allow_nan=False) + "\n"
    _write_atomically(path, lambda p: p.write_text(text))


def _fit_axis(axes, values: list[float], axis: str) -> None:
    """Limits from the data with a margin; log scale where the values span a decade or more."""
    values = [v for v in values if v is not None and v > 0 and math.isfinite(v)]
    if not values:
        return
    low, high = min(values), max(values)
    setter = axes.set_xlim if axis == "x" else axes.set_ylim
    if high / low >= 10:
        (axes.set_xscale if axis == "x" else axes.set_yscale)("log")
        margin = (high / low) ** 0.05
        setter(low / margin, high * margin)
    else:
        margin = 0.08 * (high - low) or 0.05 * high
        setter(max(low - margin, 0), high + margin)


def write_plot(report: dict[str, Any], path: str) -> None:
    """Four panels: the MSE and the median pixel error against spp for both methods (what the
    ground truth's noise adds, dashed); every ratio fitted over the baseline against spp with
    two-standard-error bars from the seeds (below the line at 1, fitted has less error); the
    MSE against render time per frame (the equal-time view). Axes fit the data."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.ticker import NullFormatter

    settings = report["settings"]
    styles = {"baseline": ("tab:blue", "o", "baseline: " + baseline_description(
                  settings["baseline"], settings["baseline_flags"])),
              "fitted": ("tab:orange", "s", f"fitted: --mode {settings['mode']} --alpha "
                                            f"fitted ({report['fit']['family']} family)")}
    figure, (mse, median, ratios, by_time) = plt.subplots(1, 4, figsize=(18, 4.2), dpi=100)
    validation = [e for e in report["validation"] if e["frames"]]
    spps = [e["spp"] for e in validation]
    truth = report["ground_truth"]
    for axes, metric, x, label in ((mse, "mse", "spp", "MSE against the ground truth"),
                                   (median, "median_error", "spp", "median pixel error"),
                                   (by_time, "mse", "seconds_per_frame",
                                    "MSE against the ground truth")):
        xs, ys = [], []
        for method, (colour, marker, name) in styles.items():
            points = [(e["spp"] if x == "spp" else e[method][x], e[method][metric])
                      for e in validation]
            points = [p for p in points if p[0] and p[1]]
            if points:
                axes.plot([p[0] for p in points], [p[1] for p in points], marker=marker,
                          color=colour, label=name)
                xs += [p[0] for p in points]
                ys += [p[1] for p in points]
        noise = truth[_NOISE_KEYS[metric]]
        # Drawn only where it is near the data: a line far below would stretch the axis over
        # decades that hold nothing.
        if noise and ys and noise >= min(ys) / 10:
            axes.axhline(noise, color="grey", linestyle="--", linewidth=1,
                         label="ground truth's noise")
            ys.append(noise)
        _fit_axis(axes, xs, "x")
        _fit_axis(axes, ys, "y")
        axes.set_ylabel(label)
        axes.grid(True, which="both", alpha=0.3)
        axes.legend(fontsize="small")

    colours = {"mse": "tab:red", "relmse": "tab:green", "median_error": "tab:purple"}
    spread = [1.0]
    for i, metric in enumerate(METRICS):
        key = ratio_keys(metric)[0]
        rows = [e for e in validation if e[key]["ratio"] is not None]
        if not rows:
            continue
        # Side by side around each spp so that the bars do not hide each other.
        xs = [e["spp"] * 2 ** (0.06 * (i - 1)) for e in rows]
        ys = [e[key]["ratio"] for e in rows]
        bars = [[r - e[key]["range"][0] for r, e in zip(ys, rows)],
                [e[key]["range"][1] - r for r, e in zip(ys, rows)]] \
            if all(e[key]["range"] for e in rows) else None
        ratios.errorbar(xs, ys, yerr=bars, marker="o", capsize=3, color=colours[metric],
                        label=METRICS[metric])
        spread += ys + ([e[key]["range"][j] for e in rows for j in (0, 1)] if bars else [])
    ratios.axhline(1, color="black", linewidth=1)
    _fit_axis(ratios, spread, "y")
    ratios.set_ylabel("error ratio fitted / baseline at equal spp\n(below 1: fitted better)")
    ratios.grid(True, which="both", alpha=0.3)
    ratios.legend(fontsize="small")

    for axes in (mse, median, ratios):
        axes.set_xscale("log")
        axes.set_xlabel("samples per pixel")
        if spps:
            axes.set_xlim(min(spps) / 1.3, max(spps) * 1.3)
            axes.set_xticks(spps, [str(n) for n in spps])
        axes.xaxis.set_minor_formatter(NullFormatter())
    by_time.set_xlabel("render time per frame (s)")
    by_time.xaxis.set_minor_formatter(NullFormatter())
    title = f"{Path(report['scene']).name}: {verdict_line(report)}"
    figure.suptitle(title, fontsize="medium")
    figure.tight_layout()
    _write_atomically(path, lambda p: figure.savefig(p, format="png"))
    plt.close(figure)
