"""The report of ``dlbatch fit``: three views of what the fitted alpha does against the estimate
strategy, and a conclusion that states each, whichever way it comes out; as JSON and as a plot.

1. **The held-out prediction**: dlfit's predicted variance of the fitted parameters and of the
   fit's starting point (the estimate strategy up to the features' clamp) on reference data
   rendered at the validation seed, which the fit never saw. It is the variance of the union's
   one-sample estimate at shading points, the part of the noise alpha can change.
2. **Image errors** against the per-light ground truth, per spp and method: MSE (the mean over
   pixels and channels of the squared error; over frames, their mean), relMSE (each squared
   error over ref^2 + 0.01) and the median pixel error (the median over pixels of the
   luminance's squared error; over frames, the mean of the medians). The means are dominated by
   a few pixels whose noise is the camera's jitter (footprints straddling edges, shadow
   boundaries and, with --with-emitted, luminaires seen directly), the same for every alpha; the
   median says what the typical pixel does. The images hold the reflected direct light alone
   (dlrender --no-emitted) unless --with-emitted is given.
3. **Time**: dlrender's render time per frame, t_m.

With E_m one of the image errors of method m, at each spp:

* equal-spp ratio = E_estimate / E_fitted: > 1 when fitted has less error per sample;
* equal-time ratio = (E_estimate t_estimate) / (E_fitted t_fitted): the ratio of the methods'
  efficiencies 1 / (E t), > 1 when fitted has less error in the same time.

The MSE's ratios have the plain keys (``equal_spp_ratio``, ``summary.equal_spp``), the others
their metric's prefix. The summary of each ratio is its geometric mean over the spp; its range
(about 95%) is two standard errors of the mean log ratio, from the spread of the ratios of the
single frames over all frames and spp. The ground truth's own variance adds to both methods'
errors alike (the renders are independent of it), which pulls the ratios towards 1: the report
states what it adds to each metric, and the conclusion warns when that is not small.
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
VERSION = 1
METHODS = ("estimate", "fitted")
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
    """What the validation renders measured, per frame; frames that failed are absent."""

    truth_noise: dict[int, Errors | None]  # what the ground truth's variance adds to each error
    truth_seconds: dict[int, float]
    errors: dict[tuple[str, int], dict[int, Errors]]  # (method, spp) -> frame -> errors
    seconds: dict[tuple[str, int], dict[int, float]]  # (method, spp) -> frame -> render time


def ratio_keys(metric: str) -> tuple[str, str]:
    """The keys of ``metric``'s equal-spp and equal-time ratios in a validation entry."""
    prefix = "" if metric == "mse" else f"{metric}_"
    return f"{prefix}equal_spp_ratio", f"{prefix}equal_time_ratio"


def summaries(report: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """metric -> {"equal_spp": ..., "equal_time": ...} of the report's summary."""
    summary = report["summary"]
    return {metric: summary if metric == "mse" else summary[metric] for metric in METRICS}


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b is not None and b > 0 and a > 0 else None


def _geometric_summary(ratios: list[float | None], cells: list[float]) -> dict[str, Any]:
    """The geometric mean of ``ratios`` with a range of two standard errors from the spread of
    the log ``cells`` (the per-frame ratios)."""
    logs = [math.log(r) for r in ratios if r is not None]
    if not logs:
        return {"ratio": None, "range": None, "cells": len(cells)}
    centre = sum(logs) / len(logs)
    cell_logs = [math.log(c) for c in cells]
    if len(cell_logs) >= 2:
        m = sum(cell_logs) / len(cell_logs)
        sd = math.sqrt(sum((x - m) ** 2 for x in cell_logs) / (len(cell_logs) - 1))
        half = 2 * sd / math.sqrt(len(cell_logs))
        spread = [math.exp(centre - half), math.exp(centre + half)]
    else:
        spread = None  # one frame at one spp: no spread to judge by
    return {"ratio": math.exp(centre), "range": spread, "cells": len(cells)}


def _spp_entry(spp: int, m: Measurements, frames: list[int]) -> dict[str, Any]:
    """One spp's figures over the frames every render of it (and the ground truth) has."""
    common = [f for f in frames if f in m.truth_noise
              and all(f in m.errors[method, spp] for method in METHODS)]
    entry: dict[str, Any] = {"spp": spp, "frames": common}
    for method in METHODS:
        errors = m.errors[method, spp]
        seconds = m.seconds[method, spp]
        entry[method] = {
            **{metric: _mean([getattr(errors[f], metric) for f in common])
               for metric in METRICS},
            "seconds_per_frame": _mean([seconds[f] for f in common if f in seconds]),
            "per_frame": [{"frame": f, **{metric: getattr(errors[f], metric)
                                          for metric in METRICS},
                           "seconds": seconds.get(f)} for f in common],
        }
    e, f = entry["estimate"], entry["fitted"]
    te, tf = e["seconds_per_frame"], f["seconds_per_frame"]
    entry["time_ratio"] = _ratio(tf, te)  # fitted's time per frame over estimate's
    for metric in METRICS:
        spp_key, time_key = ratio_keys(metric)
        entry[spp_key] = _ratio(e[metric], f[metric])
        entry[time_key] = (_ratio(e[metric] * te, f[metric] * tf)
                           if None not in (e[metric], f[metric], te, tf) else None)
    return entry


def _metric_summary(validation: list[dict[str, Any]], metric: str) -> dict[str, Any]:
    """The geometric means over spp of ``metric``'s two ratios, with the frames' spread."""
    cells: dict[str, list[float]] = {"spp": [], "time": []}
    for entry in validation:
        for e, f in zip(entry["estimate"]["per_frame"], entry["fitted"]["per_frame"]):
            if e[metric] > 0 and f[metric] > 0:
                cells["spp"].append(e[metric] / f[metric])
                if e["seconds"] and f["seconds"]:
                    cells["time"].append(e[metric] * e["seconds"]
                                         / (f[metric] * f["seconds"]))
    spp_key, time_key = ratio_keys(metric)
    result = {
        "equal_spp": _geometric_summary([e[spp_key] for e in validation], cells["spp"]),
        "equal_time": _geometric_summary([e[time_key] for e in validation], cells["time"]),
    }
    reduction = "mse_reduction" if metric == "mse" else "reduction"
    for key in ("equal_spp", "equal_time"):
        r = result[key]["ratio"]
        result[key][reduction] = 1 - 1 / r if r is not None else None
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


def _state(summary: dict[str, Any]) -> str:
    """"better" | "worse" | "same" | "uncertain" (no spread to judge by) | "unknown" (no ratio)
    of a summarized ratio (> 1: fitted better). A change below _NEGLIGIBLE is "same", however
    sure it is."""
    ratio, spread = summary["ratio"], summary["range"]
    if ratio is None:
        return "unknown"
    if spread is None:
        return "uncertain"
    if abs(1 - 1 / ratio if ratio >= 1 else 1 / ratio - 1) < _NEGLIGIBLE:
        return "same"
    if spread[0] > 1:
        return "better"
    if spread[1] < 1:
        return "worse"
    return "same"


_VERDICTS = {"better": "better", "worse": "worse", "same": "no difference",
             "uncertain": "no verdict"}


def _judged(summary: dict[str, Any], invert: bool, where: str) -> str:
    """"0.99x at equal spp (no difference, 2-sigma 0.98x to 1.00x)": the ratio (inverted:
    fitted's error relative to estimate's), where, the verdict and the range."""
    ratio, spread = summary["ratio"], summary["range"]
    text = f"{_times(1 / ratio if invert else ratio)} {where} ({_VERDICTS[_state(summary)]}"
    if spread is not None:
        ends = sorted(1 / r if invert else r for r in spread)
        text += f", 2-sigma {_times(ends[0])} to {_times(ends[1])}"
    return text + ")"


def _metric_phrase(name: str, summary: dict[str, Any]) -> str:
    if summary["equal_spp"]["ratio"] is None:
        return f"{name} not measured"
    text = f"{name} {_judged(summary['equal_spp'], True, 'at equal spp')}"
    if summary["equal_time"]["ratio"] is not None:
        text += f", efficiency {_judged(summary['equal_time'], False, 'at equal time')}"
    return text


def _names(names: list[str]) -> str:
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _grouped(states: dict[str, str]) -> str:
    """"better on relMSE and median pixel error, no different on image MSE"."""
    words = {"better": "better", "worse": "worse", "same": "no different"}
    if len(set(states.values())) == 1:
        (state,) = set(states.values())
        return f"{words[state]} on all {len(states)} image measures"
    return ", ".join(f"{words[state]} on {_names([n for n, s in states.items() if s == state])}"
                     for state in ("better", "same", "worse")
                     if state in states.values())


def _heldout_phrase(report: dict[str, Any]) -> str:
    heldout, fit = report["heldout"], report["fit"]
    ratio = heldout["predicted_variance_ratio_heldout"]
    if ratio is None:
        return f"no held-out prediction ({heldout['error'] or 'no figures'})"
    word = ("lower" if ratio < 1 - _NEGLIGIBLE else "higher" if ratio > 1 + _NEGLIGIBLE
            else "no difference")
    text = f"predicted variance on held-out reference data {_times(ratio)} estimate's ({word}"
    before, after = fit.get("predicted_variance_before"), fit.get("predicted_variance_after")
    if _positive(before) and _number(after):
        text += f"; {_times(after / before)} on the fit's own data"
    return text + ")"


def conclusion(report: dict[str, Any]) -> str:
    """One paragraph that states every view of the fit, with a verdict per metric, whichever
    way they come out."""
    summary = summaries(report)
    phrases = [_heldout_phrase(report)]
    phrases += [_metric_phrase(name, summary[metric]) for metric, name in METRICS.items()]
    slower = report["summary"]["time_ratio"]
    if slower is not None:
        phrases.append(f"fitted takes {_times(slower)} estimate's time per frame")
    frames = sorted({f for e in report["validation"] for f in e["frames"]})
    spps = [e["spp"] for e in report["validation"] if e["equal_spp_ratio"] is not None]
    text = "fitted against estimate: " + "; ".join(phrases)
    if spps:
        text += (f" (image figures: geometric means over spp {','.join(map(str, spps))} and "
                 f"{_count(len(frames), 'frame')}, against a {report['ground_truth']['spp']} "
                 f"spp per-light ground truth)")
    text += "."

    states = {view: {name: _state(summary[metric][view]) for metric, name in METRICS.items()}
              for view in ("equal_spp", "equal_time")}
    every = [s for view in states.values() for s in view.values()]
    if "unknown" in every:
        text += (" No verdict on the images: the validation renders left no frame with the "
                 "ground truth and both methods at some spp.")
    elif "uncertain" in every:
        text += (" No verdict on the images from one frame at one spp, which leaves no spread "
                 "to judge the noise by (give more frames or spp).")
    else:
        paying = [n for n, s in states["equal_time"].items() if s == "better"]
        bottom = ("it does not pay" if not paying else
                  "it pays" if len(paying) == len(METRICS) else f"it pays on {_names(paying)} only")
        text += (f" Verdict: at equal spp fitted is {_grouped(states['equal_spp'])}; at equal "
                 f"time it is {_grouped(states['equal_time'])}, so at equal time {bottom}.")
        spp_states = states["equal_spp"]
        if spp_states["image MSE"] != spp_states["median pixel error"]:
            means = ["image MSE"] + (["relMSE"] if spp_states["relMSE"] == spp_states["image MSE"]
                                     else [])
            text += (f" The measures disagree because the {_names(means)} "
                     f"{'is' if len(means) == 1 else 'are'} dominated by a few pixels whose "
                     f"noise is the camera's jitter (footprints straddling edges, shadow "
                     f"boundaries and, with --with-emitted, luminaires seen directly), the same for every alpha; the median pixel error shows "
                     f"the typical pixel, where alpha acts"
                     + ("" if len(means) == 2 else
                        " (relMSE, relative to each pixel's brightness, sides with it)") + ".")

    truth = report["ground_truth"]
    noisy = [f"{_percent(truth[f'share_of_smallest_{metric}'])} of the smallest {name}"
             for metric, name in METRICS.items()
             if (truth[f"share_of_smallest_{metric}"] or 0) > _TRUTH_NOISE_WARNING]
    if noisy:
        text += (f" Caution: the ground truth's own noise is {_names(noisy)}, which pulls those "
                 f"ratios towards 1; raise --ground-truth-spp.")
    if report["failed"]:
        failed = sum(len(f["frames"]) for f in report["failed"])
        text += (f" {_count(failed, 'validation render')} of a frame failed and "
                 f"{'is' if failed == 1 else 'are'} left out, with the frames of the other "
                 f"method at the same spp (see 'failed').")
    return text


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
    validation = [_spp_entry(spp, m, frames) for spp in sorted(settings.spp_list)]
    time_ratios = [e["time_ratio"] for e in validation if e["time_ratio"] is not None]
    summary = {
        **_metric_summary(validation, "mse"),
        "time_ratio": (math.exp(sum(map(math.log, time_ratios)) / len(time_ratios))
                       if time_ratios else None),
        **{metric: _metric_summary(validation, metric) for metric in METRICS if metric != "mse"},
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
            "ground_truth_spp": settings.ground_truth_spp, "spp_list": sorted(settings.spp_list),
            "max_iterations": settings.max_iterations, "objective": settings.objective,
            "emitted": settings.emitted,
            "chunk": settings.chunk_size,
            "retries": settings.retries, "extra": settings.extra,
            "dlrender": settings.dlrender, "dlfit": settings.dlfit,
        },
        "reference_data": reference,
        "fit": {
            "family": params.get("family"),
            "parameters": params.get("parameters"),
            "objective_before": o_before, "objective_after": o_after,
            "objective_uniform": params.get("objective_uniform"),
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
    """A progress line of one spp's figures."""
    def figures(method: str) -> str:
        e = entry[method]
        if e["mse"] is None:
            return f"{method} -"
        seconds = e["seconds_per_frame"]
        return (f"{method} MSE {e['mse']:.4g} relMSE {e['relmse']:.4g} median "
                f"{e['median_error']:.3g}" + (f" {1000 * seconds:.1f} ms" if seconds else ""))

    def ratios(view: int) -> str:
        values = [(metric, entry[ratio_keys(metric)[view]]) for metric in METRICS]
        return " ".join(f"{metric} {r:.3f}" for metric, r in values if r is not None)

    text = (f"{entry['spp']} spp, {_count(len(entry['frames']), 'frame')}: "
            f"{figures('estimate')}, {figures('fitted')}")
    if entry["equal_spp_ratio"] is not None:
        text += f"; ratio (estimate/fitted) at equal spp: {ratios(0)}"
        if entry["equal_time_ratio"] is not None:
            text += f"; at equal time: {ratios(1)}"
    return text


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


def write_plot(report: dict[str, Any], path: str) -> None:
    """MSE against spp, relMSE against spp, and MSE against render time per frame (the
    equal-time view: lower at the same time is better), log-log, for both methods; what the
    ground truth's noise adds, dashed."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.ticker import NullFormatter

    styles = {"estimate": ("tab:blue", "o", "--alpha estimate"),
              "fitted": ("tab:orange", "s", "--alpha fitted")}
    figure, (by_spp, relative, by_time) = plt.subplots(1, 3, figsize=(15, 4.2), dpi=100)
    panels = ((by_spp, "mse", "spp", "MSE against the ground truth"),
              (relative, "relmse", "spp", "relMSE against the ground truth"),
              (by_time, "mse", "seconds_per_frame", "MSE against the ground truth"))
    truth = report["ground_truth"]
    for axes, metric, x, label in panels:
        for method, (colour, marker, name) in styles.items():
            points = [(e[x] if x == "spp" else e[method][x], e[method][metric])
                      for e in report["validation"] if e[method][metric]]
            points = [p for p in points if p[0]]
            if points:
                axes.plot([p[0] for p in points], [p[1] for p in points], marker=marker,
                          color=colour, label=name)
        noise = truth[_NOISE_KEYS[metric]]
        if noise:
            axes.axhline(noise, color="grey", linestyle="--", linewidth=1,
                         label="ground truth's noise")
        axes.set_xscale("log")
        axes.set_yscale("log")
        axes.set_ylabel(label)
        axes.grid(True, which="both", alpha=0.3)
        axes.legend(fontsize="small")
    spps = [e["spp"] for e in report["validation"]]
    for axes in (by_spp, relative):
        axes.set_xlabel("samples per pixel")
        axes.set_xticks(spps, [str(n) for n in spps])
        axes.xaxis.set_minor_formatter(NullFormatter())
    by_time.set_xlabel("render time per frame (s)")
    by_time.xaxis.set_minor_formatter(NullFormatter())
    title = f"{Path(report['scene']).name}: fitted vs estimate alpha"
    multiples = [f"{name} {_times(1 / summaries(report)[metric]['equal_spp']['ratio'])}"
                 for metric, name in METRICS.items()
                 if summaries(report)[metric]["equal_spp"]["ratio"] is not None]
    if multiples:
        title += f"; fitted's error at equal spp: {', '.join(multiples)} estimate's"
    heldout = report["heldout"]["predicted_variance_ratio_heldout"]
    if heldout is not None:
        title += f"; predicted variance (held-out) {_times(heldout)}"
    figure.suptitle(title, fontsize="medium")
    figure.tight_layout()
    _write_atomically(path, lambda p: figure.savefig(p, format="png"))
    plt.close(figure)
