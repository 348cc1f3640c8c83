"""The report of ``dlbatch fit``: MSE against the ground truth per spp and method, time per frame,
the equal-spp and equal-time ratios, a conclusion that says what they show whichever way, and a
plot of MSE against spp and against time.

With MSE_m the mean squared error of method m against the ground truth (over pixels, channels
and frames) and t_m its render time per frame, at each spp:

* equal-spp ratio = MSE_estimate / MSE_fitted: > 1 when fitted has less error per sample;
* equal-time ratio = (MSE_estimate t_estimate) / (MSE_fitted t_fitted): the ratio of the
  methods' efficiencies 1 / (MSE t), > 1 when fitted has less error in the same time.

The summary is the geometric mean of each ratio over the spp; its range (about 95%) is two
standard errors of the mean log ratio, from the spread of the ratios of the single frames over
all frames and spp. The ground truth's own variance adds to both MSEs alike (the renders are
independent of it), which pulls the ratios towards 1: the report states it, and the conclusion
warns when it is not small against the MSEs.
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

FORMAT = "dlbatch-fit-report"
VERSION = 1
METHODS = ("estimate", "fitted")
# The ground truth's variance as a share of the smallest MSE above which the conclusion warns.
_TRUTH_NOISE_WARNING = 0.1
# A change of MSE smaller than this is no difference worth having, however sure it is.
_NEGLIGIBLE = 0.01


@dataclass
class Measurements:
    """What the validation renders measured, per frame; frames that failed are absent."""

    truth_variance: dict[int, float | None]  # the ground truth's mean variance of the mean
    truth_seconds: dict[int, float]
    mse: dict[tuple[str, int], dict[int, float]]  # (method, spp) -> frame -> MSE
    seconds: dict[tuple[str, int], dict[int, float]]  # (method, spp) -> frame -> render time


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
    common = [f for f in frames if f in m.truth_variance
              and all(f in m.mse[method, spp] for method in METHODS)]
    entry: dict[str, Any] = {"spp": spp, "frames": common}
    for method in METHODS:
        mse = m.mse[method, spp]
        seconds = m.seconds[method, spp]
        entry[method] = {
            "mse": _mean([mse[f] for f in common]),
            "seconds_per_frame": _mean([seconds[f] for f in common if f in seconds]),
            "per_frame": [{"frame": f, "mse": mse[f], "seconds": seconds.get(f)}
                          for f in common],
        }
    e, f = entry["estimate"], entry["fitted"]
    entry["equal_spp_ratio"] = _ratio(e["mse"], f["mse"])
    te, tf = e["seconds_per_frame"], f["seconds_per_frame"]
    entry["time_ratio"] = _ratio(tf, te)  # fitted's time per frame over estimate's
    entry["equal_time_ratio"] = (_ratio(e["mse"] * te, f["mse"] * tf)
                                 if None not in (e["mse"], f["mse"], te, tf) else None)
    return entry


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


def _effect(summary: dict[str, Any]) -> tuple[str, str]:
    """("better" | "worse" | "same" | "uncertain" (no spread) | "unknown" (no ratio), a phrase
    like "lowers MSE by 23% (2-sigma range 18% to 27%)"). Fitted's MSE relative to estimate's is 1 / ratio; a change below
    _NEGLIGIBLE is "same" however sure it is."""
    ratio, spread = summary["ratio"], summary["range"]
    if ratio is None:
        return "unknown", "cannot be measured"
    lowers = ratio >= 1
    change = 1 - 1 / ratio if lowers else 1 / ratio - 1
    only = "only " if change < _NEGLIGIBLE else ""
    word = f"{'lowers' if lowers else 'raises'} MSE by {only}{_percent(change)}"
    if spread is None:  # one frame at one spp
        return "uncertain", word
    ends = ([1 - 1 / spread[0], 1 - 1 / spread[1]] if lowers
            else [1 / spread[1] - 1, 1 / spread[0] - 1])
    bounds = f" (2-sigma range {_percent(ends[0])} to {_percent(ends[1])})"
    if only:
        return "same", word + bounds
    if spread[0] > 1:
        return "better", word + bounds
    if spread[1] < 1:
        return "worse", word + bounds
    return "same", f"{word}, within the noise{bounds}"


def conclusion(report: dict[str, Any]) -> str:
    """One paragraph that says what the measurements show, whichever way they come out."""
    summary = report["summary"]
    spp_state, spp_phrase = _effect(summary["equal_spp"])
    time_state, time_phrase = _effect(summary["equal_time"])
    if "unknown" in (spp_state, time_state):
        text = ("no conclusion: the validation renders left no frame with the ground truth and "
                "both methods at any spp")
    elif "uncertain" in (spp_state, time_state):
        text = (f"no verdict from one frame at one spp, which leaves no spread to judge the "
                f"noise by (give more frames or spp): at equal spp fitted {spp_phrase}; at equal "
                f"time it {time_phrase}")
    elif spp_state == "better" and time_state == "better":
        text = f"fitted helps: it {spp_phrase} at equal spp and {time_phrase} at equal time"
    elif spp_state == "better":
        slower = summary["time_ratio"]
        cost = (f"; it takes {_percent(slower - 1)} more time per frame" if slower and slower > 1
                else "")
        text = (f"fitted helps only at equal spp: it {spp_phrase} at equal spp, but at equal "
                f"time it {time_phrase}{cost}")
    elif time_state == "better":
        text = (f"fitted helps only at equal time: it {time_phrase} at equal time, but at equal "
                f"spp it {spp_phrase}")
    elif spp_state == "same" and time_state == "same":
        text = (f"fitted makes no difference worth having: at equal spp it {spp_phrase}; at "
                f"equal time it {time_phrase}")
    else:
        text = (f"fitted does not help: at equal spp it {spp_phrase}; at equal time it "
                f"{time_phrase}")
    frames = sorted({f for e in report["validation"] for f in e["frames"]})
    spps = [e["spp"] for e in report["validation"] if e["equal_spp_ratio"] is not None]
    text += (f" (geometric means over spp {','.join(map(str, spps))} and "
             f"{_count(len(frames), 'frame')}, against a {report['ground_truth']['spp']} spp "
             f"per-light ground truth)")
    fit = report["fit"]
    if fit.get("predicted_variance_reduction") is not None:
        text += (f". On its own reference data the fit predicted "
                 f"{_percent(fit['predicted_variance_reduction'])} less variance than its "
                 f"starting point (the estimate strategy)")
    share = report["ground_truth"]["share_of_smallest_mse"]
    if share is not None and share > _TRUTH_NOISE_WARNING:
        text += (f". Caution: the ground truth's own variance is {_percent(share)} of the "
                 f"smallest MSE, which pulls the ratios towards 1; raise --ground-truth-spp")
    if report["failed"]:
        failed = sum(len(f["frames"]) for f in report["failed"])
        text += (f". {_count(failed, 'validation render')} of a frame failed and "
                 f"{'is' if failed == 1 else 'are'} left out, with the frames of the other "
                 f"method at the same spp (see 'failed')")
    return text + "."


def build_report(settings: FitSettings, params: dict[str, Any], fit_seconds: float,
                 reference: dict[str, Any], m: Measurements, failed: list[dict[str, Any]],
                 wall_seconds: float) -> dict[str, Any]:
    frames = settings.validation_frames
    validation = [_spp_entry(spp, m, frames) for spp in sorted(settings.spp_list)]
    cells: dict[str, list[float]] = {"spp": [], "time": []}
    for entry in validation:
        for e, f in zip(entry["estimate"]["per_frame"], entry["fitted"]["per_frame"]):
            if e["mse"] > 0 and f["mse"] > 0:
                cells["spp"].append(e["mse"] / f["mse"])
                if e["seconds"] and f["seconds"]:
                    cells["time"].append(e["mse"] * e["seconds"] / (f["mse"] * f["seconds"]))
    time_ratios = [e["time_ratio"] for e in validation if e["time_ratio"] is not None]
    summary = {
        "equal_spp": _geometric_summary([e["equal_spp_ratio"] for e in validation],
                                        cells["spp"]),
        "equal_time": _geometric_summary([e["equal_time_ratio"] for e in validation],
                                         cells["time"]),
        "time_ratio": (math.exp(sum(map(math.log, time_ratios)) / len(time_ratios))
                       if time_ratios else None),
    }
    for key in ("equal_spp", "equal_time"):
        r = summary[key]["ratio"]
        summary[key]["mse_reduction"] = 1 - 1 / r if r is not None else None

    variances = [v for f, v in m.truth_variance.items() if v is not None]
    truth_variance = _mean(variances)
    mses = [e[method]["mse"] for e in validation for method in METHODS
            if e[method]["mse"] is not None]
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
            "max_iterations": settings.max_iterations, "chunk": settings.chunk_size,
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
        "ground_truth": {
            "mode": "per-light", "spp": settings.ground_truth_spp,
            "frames": sorted(m.truth_variance),
            "mean_variance": truth_variance,
            "share_of_smallest_mse": (truth_variance / min(mses)
                                      if truth_variance is not None and mses and min(mses) > 0
                                      else None),
            "seconds_per_frame": _mean(list(m.truth_seconds.values())),
        },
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
        return f"{method} MSE {e['mse']:.4g}" + (f" {1000 * seconds:.1f} ms" if seconds else "")

    ratios = ""
    if entry["equal_spp_ratio"] is not None:
        ratios = f"; ratio {entry['equal_spp_ratio']:.3f} at equal spp"
        if entry["equal_time_ratio"] is not None:
            ratios += f", {entry['equal_time_ratio']:.3f} at equal time"
    return (f"{entry['spp']} spp, {_count(len(entry['frames']), 'frame')}: "
            f"{figures('estimate')}, "
            f"{figures('fitted')}{ratios}")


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
    """MSE against spp, and against render time per frame (the equal-time view: lower at the
    same time is better), log-log, for both methods; the ground truth's variance dashed."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.ticker import NullFormatter

    styles = {"estimate": ("tab:blue", "o", "--alpha estimate"),
              "fitted": ("tab:orange", "s", "--alpha fitted")}
    figure, (by_spp, by_time) = plt.subplots(1, 2, figsize=(10, 4.2), dpi=100)
    for method, (colour, marker, label) in styles.items():
        points = [(e["spp"], e[method]["mse"], e[method]["seconds_per_frame"])
                  for e in report["validation"] if e[method]["mse"]]
        if points:
            by_spp.plot([p[0] for p in points], [p[1] for p in points], marker=marker,
                        color=colour, label=label)
            timed = [p for p in points if p[2]]
            by_time.plot([p[2] for p in timed], [p[1] for p in timed], marker=marker,
                         color=colour, label=label)
    variance = report["ground_truth"]["mean_variance"]
    for axes in (by_spp, by_time):
        if variance:
            axes.axhline(variance, color="grey", linestyle="--", linewidth=1,
                         label="ground truth's variance")
        axes.set_xscale("log")
        axes.set_yscale("log")
        axes.set_ylabel("MSE against the ground truth")
        axes.grid(True, which="both", alpha=0.3)
        axes.legend(fontsize="small")
    by_spp.set_xlabel("samples per pixel")
    spps = [e["spp"] for e in report["validation"]]
    by_spp.set_xticks(spps, [str(n) for n in spps])
    by_spp.xaxis.set_minor_formatter(NullFormatter())
    by_time.set_xlabel("render time per frame (s)")
    by_time.xaxis.set_minor_formatter(NullFormatter())
    ratio = report["summary"]["equal_spp"]["ratio"]
    title = f"{Path(report['scene']).name}: fitted vs estimate alpha"
    if ratio is not None:
        title += (f" (MSE ratio {ratio:.3f} at equal spp, "
                  f"{report['summary']['equal_time']['ratio'] or float('nan'):.3f} at equal time)")
    figure.suptitle(title, fontsize="medium")
    figure.tight_layout()
    _write_atomically(path, lambda p: figure.savefig(p, format="png"))
    plt.close(figure)
