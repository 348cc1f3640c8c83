#!/usr/bin/env python3
"""Draws a mitsuba_compare.py record as error against time, one panel per scene (a figure for
the docs, not a benchmark of its own).

Every configuration of both renderers is a point (render seconds, corrected MSE) on log-log
axes; efficiency 1 / (MSE x seconds) is constant along lines of slope -1, so the dashed line
through Mitsuba's best configuration is equal efficiency and the dotted one the design's 3x.
A point below and left of a line beats it. dlrender's default is the filled star; a baseline
build's default (--dlrender-baseline) the open one. Points whose MSE is only a bound (lost in
the reference's noise) are drawn hollow.

  .venv/bin/python bench/plot_mitsuba_compare.py docs/figures/mitsuba_compare.json \\
      -o docs/figures/mitsuba_compare.png
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("record", type=Path, help="the JSON that mitsuba_compare.py -o wrote")
    p.add_argument("-o", "--output", type=Path, required=True, help="the picture (.png, .svg)")
    args = p.parse_args(argv)
    try:
        record = json.loads(args.record.read_text())
        scenes = record["scenes"]
    except (OSError, ValueError, KeyError) as e:
        print(f"plot_mitsuba_compare: {args.record}: not a mitsuba_compare.py record ({e})",
              file=sys.stderr)
        return 1
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    baseline = record.get("settings", {}).get("baseline_name")
    cols = min(3, len(scenes))
    rows = math.ceil(len(scenes) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.8 * rows), squeeze=False)
    for ax, scene in zip(axes.flat, scenes):
        results = [r for r in scene["results"] if r["mse_corrected"] and r["seconds_median"]]
        best = next(r for r in results if r["config"] == scene["best_mitsuba"])
        for r in results:
            mitsuba = r["engine"] == "mitsuba"
            default = "(default)" in r["config"]
            base = baseline is not None and f" {baseline} " in r["config"]
            colour = "tab:orange" if mitsuba else "tab:blue"
            marker, size = ("*", 220) if default or base else ("o", 28)
            hollow = base or r.get("efficiency_is_lower_bound")
            ax.scatter(r["seconds_median"], r["mse_corrected"], s=size, marker=marker, zorder=3,
                       facecolors="none" if hollow else colour, edgecolors=colour)
        # Equal efficiency through Mitsuba's best, and 3x it, across the panel's time span.
        times = [r["seconds_median"] for r in results]
        t = [min(times) / 2, max(times) * 2]
        e = best["seconds_median"] * best["mse_corrected"]
        ax.plot(t, [e / x for x in t], "--", color="tab:orange", lw=1, label="Mitsuba's best")
        ax.plot(t, [e / 3 / x for x in t], ":", color="tab:orange", lw=1, label="3x its efficiency")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(t)
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())  # decades only
        name = Path(scene["scene"]).stem
        ax.set_title(f"{name} ({scene['luminaires']} luminaires)", fontsize=10)
        ax.set_xlabel("render seconds")
        ax.set_ylabel("MSE (reference noise subtracted)")
        ax.grid(True, which="both", alpha=0.2)
    for ax in axes.flat[len(scenes):]:
        ax.axis("off")
    handles = [
        plt.Line2D([], [], marker="*", ls="", ms=12, color="tab:blue", label="dlrender default"),
        plt.Line2D([], [], marker="o", ls="", color="tab:blue", label="dlrender, other"),
        plt.Line2D([], [], marker="o", ls="", color="tab:orange", label="Mitsuba 3"),
        plt.Line2D([], [], ls="--", color="tab:orange", label="Mitsuba's best, equal efficiency"),
        plt.Line2D([], [], ls=":", color="tab:orange", label="3x Mitsuba's best"),
    ]
    if baseline:
        handles.insert(1, plt.Line2D([], [], marker="*", ls="", ms=12, mfc="none",
                                     color="tab:blue", label=f"{baseline}'s default"))
    fig.legend(handles=handles, loc="lower right", fontsize=9, frameon=False,
               bbox_to_anchor=(0.98, 0.06) if len(scenes) % cols else (0.98, -0.02))
    fig.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    print(f"plot_mitsuba_compare: wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
