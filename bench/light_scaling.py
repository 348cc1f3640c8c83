#!/usr/bin/env python3
"""How the luminaire-selection strategies scale with the number of luminaires.

For each N of a series of the many-light room (scenes/generate_scenes.py's
`write_manylights_series`: the Cornell-style box with N small ceiling triangles of the same total
power, a quarter of them, and of the power, facing up where they light nothing), and for each
strategy (`--mode union --alpha A` for each A of --alphas, and `--mode per-light`), this renders
the scene with dlrender, times it --repeats times, and measures the image's error against a
high-spp reference of the same N.

    .venv/bin/python bench/light_scaling.py                     # the full series (long)
    .venv/bin/python bench/light_scaling.py --ns 64,256,1024 --spp 4 --alphas uniform,power,estimate \
        --ref-spp 32 --repeats 2                                # a smoke run of a few minutes

Definitions (also in the JSON it writes):
  time        dlrender's render_seconds (rendering only: the scene load, BVH and light-structure
              build are left out) with --time render (the default), or the whole process's wall
              seconds with --time wall; the median of --repeats runs (min and max are reported).
  cost        time / (pixels x spp): seconds per sample (per viewing ray with its shading).
  MSE         mean over all pixels and the three channels of (image - reference)^2, linear
              radiance. Renders use --no-emitted (when dlrender has it), so a pixel holds only
              reflected direct light, which is what the strategies change.
  MSE_true    MSE minus the reference's own noise (the mean of its --variance-out, the variance
              of its pixel means); the test and reference seeds differ, so E[MSE] = E[MSE_true] +
              that noise.
  own_var     the test image's own mean variance of the pixel mean (its --variance-out, from the
              first repeat); about MSE_true for an unbiased strategy.
  efficiency  1 / (MSE_true x time).

The reference of each N is rendered with the first of --ref-candidates (default per-light, then
`--alpha estimate`, then `--alpha power`) whose predicted time at --ref-spp fits
--ref-max-seconds. If none fits (large N: per-light costs N shadow rays per sample and estimate N
alpha evaluations), the reference is the candidate that gives the least noise when it fills the
time budget (spp = budget / cost per sample, up to --ref-spp-max; noise predicted from its test
render's own variance at this N); at large N that is usually `power`, which costs O(log N) per
sample and is unbiased. Only unbiased strategies should be candidates, and preferably not the
one under test: a reference shares a biased strategy's bias, and the MSE would not show it. Which
reference was used, with its spp, time and noise, is in the table and the JSON.

A configuration whose predicted time exceeds --max-seconds is skipped (and recorded as skipped).
Predictions use the measured cost per sample of the same strategy at this N, else a power law
through its last two measured N (exponent clamped to [0, 1.25]; linear from a single point), else
a 32x32, 1 spp probe render.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.dont_write_bytecode = True  # keep scenes/ free of __pycache__
sys.path.insert(0, str(ROOT / "scenes"))
import generate_scenes  # noqa: E402  (scenes/generate_scenes.py: the one copy of the generator)

DEFAULT_NS = [64, 256, 1024, 4096, 16384, 65536]
PER_LIGHT = "per-light"
REF_SEED = 1_000_003
PROBE_SIZE = 32


# --------------------------------------------------------------------------------------------
# dlrender


def default_dlrender() -> Path:
    """build/release/tools/dlrender/dlrender if the build puts it there, else
    build/release/tools/dlrender (the current CMake layout)."""
    for p in (ROOT / "build/release/tools/dlrender/dlrender", ROOT / "build/release/tools/dlrender"):
        if p.is_file():
            return p
    return ROOT / "build/release/tools/dlrender"


@dataclass
class RenderResult:
    ok: bool
    render_seconds: float = math.nan
    wall_seconds: float = math.nan
    stats: dict[str, Any] = field(default_factory=dict)
    error: str = ""
    timed_out: bool = False


class Dlrender:
    def __init__(self, path: Path, threads: int, wait_seconds: float, verbose: bool) -> None:
        self.path = path
        self.threads = threads
        self.wait_seconds = wait_seconds
        self.verbose = verbose
        self.wait_for_binary()
        help_text = subprocess.run([str(self.path), "--help"], capture_output=True, text=True,
                                   check=True).stdout
        self.has_no_emitted = "--no-emitted" in help_text
        self.help_text = help_text

    def wait_for_binary(self) -> None:
        """The other engineer's build replaces the binary now and then: wait for it to be back."""
        deadline = time.monotonic() + self.wait_seconds
        while not (self.path.is_file() and os.access(self.path, os.X_OK)):
            if time.monotonic() > deadline:
                raise SystemExit(f"light_scaling: {self.path}: no dlrender binary "
                                 f"(waited {self.wait_seconds:.0f} s; see --dlrender)")
            time.sleep(5)

    def run(self, scene: Path, strategy: str, spp: int, seed: int, exr: Path, stats: Path,
            resolution: tuple[int, int] | None = None, variance: Path | None = None,
            timeout: float | None = None) -> RenderResult:
        cmd = [str(self.path), str(scene), "-o", str(exr), "--stats-json", str(stats), "-q",
               "--spp", str(spp), "--seed", str(seed), "--threads", str(self.threads),
               *strategy_args(strategy)]
        if self.has_no_emitted:
            cmd.append("--no-emitted")
        if resolution is not None:
            cmd += ["--resolution", f"{resolution[0]}x{resolution[1]}"]
        if variance is not None:
            cmd += ["--variance-out", str(variance)]
        for attempt in range(3):
            self.wait_for_binary()
            t0 = time.monotonic()
            try:
                p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
            except subprocess.TimeoutExpired:
                return RenderResult(ok=False, wall_seconds=time.monotonic() - t0, timed_out=True,
                                    error=f"timed out after {timeout:.0f} s")
            except OSError as e:  # the binary vanished between the check and the exec
                if attempt == 2:
                    return RenderResult(ok=False, error=str(e))
                time.sleep(5)
                continue
            wall = time.monotonic() - t0
            if p.returncode != 0:
                if not self.path.is_file() and attempt < 2:
                    continue  # replaced while it ran: try again
                return RenderResult(ok=False, wall_seconds=wall,
                                    error=(p.stderr.strip() or p.stdout.strip()
                                           or f"exit status {p.returncode}"))
            s = json.loads(stats.read_text())
            s = s[0] if isinstance(s, list) else s
            return RenderResult(ok=True, render_seconds=float(s["render_seconds"]),
                                wall_seconds=wall, stats=s)
        return RenderResult(ok=False, error="dlrender kept failing")


def strategy_args(strategy: str) -> list[str]:
    if strategy == PER_LIGHT:
        return ["--mode", "per-light"]
    return ["--mode", "union", "--alpha", strategy]


def strategy_stem(strategy: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in strategy)


# --------------------------------------------------------------------------------------------
# Images


def read_exr(path: Path) -> Any:
    """An EXR's RGB pixels as a float64 numpy array (height, width, 3): OpenImageIO's Python
    bindings if present, else the project's oiiotool reader (batch/dlbatch/images.py)."""
    import numpy as np

    try:
        import OpenImageIO as oiio  # type: ignore[import-not-found]
    except ImportError:
        oiio = None
    if oiio is not None:
        inp = oiio.ImageInput.open(str(path))
        if inp is None:
            raise RuntimeError(f"{path}: {oiio.geterror()}")
        try:
            a = inp.read_image(format="float")
        finally:
            inp.close()
        return np.asarray(a, dtype=np.float64)[:, :, :3]
    sys.path.insert(0, str(ROOT / "batch"))
    from dlbatch.images import read_image  # noqa: E402

    return read_image(path).pixels[:, :, :3]


# --------------------------------------------------------------------------------------------
# Measurements


@dataclass
class Config:
    n: int
    strategy: str
    spp: int
    pixels: int
    status: str = "ok"              # ok, skipped, timeout, failed, unsupported
    reason: str = ""
    predicted_seconds: float | None = None
    render_seconds: list[float] = field(default_factory=list)
    wall_seconds: list[float] = field(default_factory=list)
    time_min: float = math.nan
    time_median: float = math.nan
    time_max: float = math.nan
    cost_per_sample: float = math.nan   # seconds per sample, from the median time
    shadow_rays: int = 0
    mse: float = math.nan
    mse_true: float = math.nan
    own_var: float = math.nan
    efficiency: float = math.nan


@dataclass
class Reference:
    n: int
    strategy: str
    spp: int
    seconds: float
    noise: float                     # mean variance of its pixel means
    note: str = ""


def finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, list):
        return [finite_or_none(y) for y in x]
    if isinstance(x, dict):
        return {k: finite_or_none(y) for k, y in x.items()}
    return x


class Bench:
    def __init__(self, args: argparse.Namespace, renderer: Dlrender, work: Path) -> None:
        self.args = args
        self.r = renderer
        self.work = work
        self.pixels = args.size * args.size
        self.costs: dict[str, dict[int, float]] = {}  # strategy -> N -> seconds per sample
        self.startup: dict[int, float] = {}          # N -> wall - render seconds (process overhead)
        self.unsupported: dict[str, str] = {}
        self.images: dict[Path, Any] = {}
        self.variance1: dict[tuple[str, int], float] = {}  # (strategy, N) -> one sample's variance

    def log(self, text: str) -> None:
        if not self.args.quiet:
            print(text, flush=True)

    def image(self, path: Path) -> Any:
        if path not in self.images:
            self.images[path] = read_exr(path)
        return self.images[path]

    # --- predictions --------------------------------------------------------------------

    def record_cost(self, strategy: str, n: int, seconds: float, samples: int) -> None:
        if seconds > 0 and samples > 0:
            self.costs.setdefault(strategy, {})[n] = seconds / samples

    def extrapolated_cost(self, strategy: str, n: int) -> float | None:
        known = self.costs.get(strategy, {})
        if n in known:
            return known[n]
        below = sorted(m for m in known if m < n)
        if not below:
            return None
        n1 = below[-1]
        exponent = 1.0
        if len(below) >= 2:
            n0 = below[-2]
            exponent = math.log(known[n1] / known[n0]) / math.log(n1 / n0)
            exponent = min(max(exponent, 0.0), 1.25)
        return known[n1] * (n / n1) ** exponent

    def probe(self, scene: Path, n: int, strategy: str) -> float | None:
        """Seconds per sample from a PROBE_SIZE^2, 1 spp render (None if it failed)."""
        stem = self.work / f"probe_N{n}_{strategy_stem(strategy)}"
        res = self.r.run(scene, strategy, 1, 1, stem.with_suffix(".exr"),
                         stem.with_suffix(".stats.json"), resolution=(PROBE_SIZE, PROBE_SIZE),
                         timeout=max(self.args.max_seconds, 30.0))
        if not res.ok:
            if not res.timed_out:
                self.unsupported.setdefault(strategy, res.error.splitlines()[-1] if res.error
                                            else "failed")
            return None
        self.startup[n] = min(self.startup.get(n, math.inf), res.wall_seconds - res.render_seconds)
        cost = res.render_seconds / (PROBE_SIZE * PROBE_SIZE)
        self.costs.setdefault(strategy, {}).setdefault(n, cost)
        return cost

    def predict(self, scene: Path, n: int, strategy: str, spp: int,
                allow_probe: bool = True) -> float | None:
        """Predicted wall seconds of one render at --size and spp, or None if unknown."""
        cost = self.extrapolated_cost(strategy, n)
        if cost is None and allow_probe:
            cost = self.probe(scene, n, strategy)
        if cost is None:
            return None
        return cost * self.pixels * spp + self.startup.get(n, 0.0)

    # --- test renders -------------------------------------------------------------------

    def measure(self, scene: Path, n: int, strategy: str) -> Config:
        a = self.args
        c = Config(n=n, strategy=strategy, spp=a.spp, pixels=self.pixels)
        if strategy in self.unsupported:
            c.status, c.reason = "unsupported", self.unsupported[strategy]
            return c
        predicted = self.predict(scene, n, strategy, a.spp)
        if strategy in self.unsupported:
            c.status, c.reason = "unsupported", self.unsupported[strategy]
            self.log(f"  N={n:<6} {strategy:<10} unsupported by this dlrender: {c.reason}")
            return c
        c.predicted_seconds = predicted
        if predicted is not None and predicted > a.max_seconds:
            c.status = "skipped"
            c.reason = f"predicted {predicted:.0f} s > --max-seconds {a.max_seconds:g}"
            self.log(f"  N={n:<6} {strategy:<10} skipped: {c.reason}")
            return c
        stem = self.work / f"N{n}_{strategy_stem(strategy)}_spp{a.spp}"
        exr, var = stem.with_suffix(".exr"), stem.with_suffix(".var.exr")
        timeout = max(3 * a.max_seconds, 30.0)
        for rep in range(a.repeats):
            res = self.r.run(scene, strategy, a.spp, a.seed, exr, stem.with_suffix(".stats.json"),
                             variance=var if rep == 0 else None, timeout=timeout)
            if not res.ok:
                c.status = "timeout" if res.timed_out else "failed"
                c.reason = res.error
                if res.timed_out:  # at least this slow: keeps later predictions honest
                    self.record_cost(strategy, n, res.wall_seconds, self.pixels * a.spp)
                self.log(f"  N={n:<6} {strategy:<10} {c.status}: {c.reason}")
                if rep == 0:
                    return c
                break
            c.render_seconds.append(res.render_seconds)
            c.wall_seconds.append(res.wall_seconds)
            c.shadow_rays = int(res.stats.get("shadow_rays", 0))
            self.startup[n] = min(self.startup.get(n, math.inf),
                                  res.wall_seconds - res.render_seconds)
            if rep == 0 and res.wall_seconds > a.max_seconds and a.repeats > 1:
                self.log(f"  N={n:<6} {strategy:<10} {res.wall_seconds:.1f} s > --max-seconds: "
                         f"one repeat only")
                break
        if c.status != "ok":  # a later repeat failed: keep the ones that ran
            c.reason += f" (after {len(c.render_seconds)} repeat(s); kept)"
            c.status = "ok"
        times = c.render_seconds if a.time == "render" else c.wall_seconds
        c.time_min, c.time_median, c.time_max = min(times), statistics.median(times), max(times)
        c.cost_per_sample = c.time_median / (self.pixels * a.spp)
        self.record_cost(strategy, n, statistics.median(c.render_seconds), self.pixels * a.spp)
        c.own_var = float(self.image(var).mean()) if var.exists() and a.spp > 1 else math.nan
        if math.isfinite(c.own_var):
            self.variance1[(strategy, n)] = c.own_var * a.spp
        self.log(f"  N={n:<6} {strategy:<10} {a.time} s min/med/max "
                 f"{c.time_min:.3f}/{c.time_median:.3f}/{c.time_max:.3f}, "
                 f"{c.cost_per_sample * 1e6:.2f} us/sample")
        return c

    # --- references ---------------------------------------------------------------------

    def reference(self, scene: Path, n: int) -> tuple[Reference | None, Path | None]:
        a = self.args
        candidates = [s for s in a.ref_candidates if s not in self.unsupported]
        predictions: list[tuple[str, float]] = []
        chosen: tuple[str, int] | None = None
        for s in candidates:
            p = self.predict(scene, n, s, a.ref_spp)
            if p is None:
                continue
            predictions.append((s, p))
            if p <= a.ref_max_seconds:
                chosen = (s, a.ref_spp)
                break
        passed = ", ".join(f"{q} {t:.0f} s" for q, t in predictions
                           if chosen is None or q != chosen[0])
        note = (f"predicted at {a.ref_spp} spp: {passed} > --ref-max-seconds "
                f"{a.ref_max_seconds:g}" if passed else "")
        if chosen is None and predictions:
            # None fits at --ref-spp: the candidate with the least noise for the whole budget,
            # noise = (variance of one sample) / spp with spp = budget / (cost x pixels), from
            # this N's test renders; the quickest when no test render gave a variance.
            budget = a.ref_max_seconds - self.startup.get(n, 0.0)

            def budget_spp(q: str) -> int:
                cost = self.extrapolated_cost(q, n) or 0.0
                spp = int(budget / (cost * self.pixels)) if cost > 0 else a.ref_spp
                return max(min(spp, a.ref_spp_max), a.spp)

            ranked = [(self.variance1[(q, n)] / budget_spp(q), q) for q, _ in predictions
                      if (q, n) in self.variance1]
            q = min(ranked)[1] if ranked else min(predictions, key=lambda qt: qt[1])[0]
            chosen = (q, budget_spp(q))
            note += f"; {q} at {chosen[1]} spp fills the budget" + (
                " with the least predicted noise" if ranked else " (the quickest)")
        s, spp = chosen
        # The scene's hash in the name: --reuse never takes a reference of another scene.
        digest = hashlib.sha256(scene.read_bytes()).hexdigest()[:12]
        stem = self.work / f"ref_N{n}_{strategy_stem(s)}_spp{spp}_seed{REF_SEED}_{digest}"
        exr, var, stats = (stem.with_suffix(".exr"), stem.with_suffix(".var.exr"),
                           stem.with_suffix(".stats.json"))
        if a.reuse and exr.exists() and var.exists() and stats.exists():
            st = json.loads(stats.read_text())
            seconds = float((st[0] if isinstance(st, list) else st)["render_seconds"])
            self.log(f"  N={n:<6} reference {s} {spp} spp: reused {exr.name}")
        else:
            self.log(f"  N={n:<6} reference {s} {spp} spp ...")
            res = self.r.run(scene, s, spp, REF_SEED, exr, stats, variance=var,
                             timeout=max(3 * a.ref_max_seconds, 60.0))
            if not res.ok:
                self.log(f"  N={n:<6} reference failed: {res.error}")
                return None, None
            seconds = res.render_seconds
            self.log(f"  N={n:<6} reference {s} {spp} spp: {seconds:.1f} s render")
        noise = float(self.image(var).mean())
        return Reference(n=n, strategy=s, spp=spp, seconds=seconds, noise=noise, note=note), exr

    def errors(self, c: Config, ref: Reference, ref_exr: Path) -> None:
        exr = self.work / f"N{c.n}_{strategy_stem(c.strategy)}_spp{c.spp}.exr"
        img, refimg = self.image(exr), self.image(ref_exr)
        c.mse = float(((img - refimg) ** 2).mean())
        c.mse_true = c.mse - ref.noise
        if c.mse_true > 0 and c.time_median > 0:
            c.efficiency = 1.0 / (c.mse_true * c.time_median)


# --------------------------------------------------------------------------------------------
# Output


def fmt(x: float | None, digits: int = 3) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    if x == 0:
        return "0"
    if abs(x) >= 1e5 or abs(x) < 1e-3:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{digits}g}"


def table(configs: list[Config], refs: dict[int, Reference], time_basis: str) -> str:
    head = (f"{'N':>6} {'strategy':<10} {'spp':>4} {time_basis + ' s min/med/max':>24} "
            f"{'us/sample':>10} {'MSE':>9} {'MSE_true':>9} {'own var':>9} {'efficiency':>10} "
            f"{'vs uniform':>10}")
    lines = [head, "-" * len(head)]
    for n in sorted({c.n for c in configs}):
        base = next((c.efficiency for c in configs if c.n == n and c.strategy == "uniform"),
                    math.nan)
        for c in (c for c in configs if c.n == n):
            if c.status != "ok":
                lines.append(f"{c.n:>6} {c.strategy:<10} {c.spp:>4} {c.status}: {c.reason}")
                continue
            t = f"{c.time_min:.3f}/{c.time_median:.3f}/{c.time_max:.3f}"
            rel = c.efficiency / base if base > 0 and math.isfinite(c.efficiency) else math.nan
            lines.append(f"{c.n:>6} {c.strategy:<10} {c.spp:>4} {t:>24} "
                         f"{fmt(c.cost_per_sample * 1e6):>10} {fmt(c.mse):>9} {fmt(c.mse_true):>9} "
                         f"{fmt(c.own_var):>9} {fmt(c.efficiency):>10} {fmt(rel):>10}")
        ref = refs.get(n)
        if ref is not None:
            lines.append(f"{'':>6} reference: {ref.strategy} at {ref.spp} spp, "
                         f"{ref.seconds:.1f} s, noise {fmt(ref.noise)}"
                         + (f"; {ref.note}" if ref.note else ""))
        else:
            lines.append(f"{'':>6} reference: none (no MSE)")
    return "\n".join(lines)


STYLES = {"uniform": ("tab:gray", "o"), "power": ("tab:orange", "s"),
          "estimate": ("tab:blue", "^"), "tree": ("tab:green", "D"),
          PER_LIGHT: ("tab:red", "v"), "center": ("tab:purple", "x")}


def plot(configs: list[Config], path: Path, title: str) -> bool:
    try:
        import matplotlib
    except ImportError:
        print("light_scaling: no matplotlib: no plot (run with .venv/bin/python)", file=sys.stderr)
        return False
    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    fig, (cost_ax, eff_ax) = plt.subplots(1, 2, figsize=(12, 4.5), dpi=100)
    strategies = list(dict.fromkeys(c.strategy for c in configs))
    for s in strategies:
        colour, marker = STYLES.get(s, (None, "o"))
        label = s if s == PER_LIGHT else f"--alpha {s}"
        ok = [c for c in configs if c.strategy == s and c.status == "ok"]
        if ok:  # the median, with bars from the fastest to the slowest repeat
            per_us = 1e6 / (ok[0].spp * 1.0)
            med = [c.time_median / c.pixels * per_us for c in ok]
            low = [m - c.time_min / c.pixels * per_us for m, c in zip(med, ok)]
            high = [c.time_max / c.pixels * per_us - m for m, c in zip(med, ok)]
            cost_ax.errorbar([c.n for c in ok], med, yerr=[low, high], marker=marker,
                             color=colour, label=label, capsize=3)
        pts = [(c.n, c.efficiency) for c in configs
               if c.strategy == s and c.status == "ok" and math.isfinite(c.efficiency)]
        if pts:
            eff_ax.plot(*zip(*pts), marker=marker, color=colour, label=label)
    ns = sorted({c.n for c in configs})
    for ax, ylabel in ((cost_ax, "cost per sample (µs)"),
                       (eff_ax, "efficiency 1 / (MSE_true × seconds)")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("ceiling luminaire triangles N")
        ax.set_ylabel(ylabel)
        ax.set_xticks(ns, [str(n) for n in ns])
        ax.minorticks_off()
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize="small")
    fig.suptitle(title, fontsize="medium")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png")
    plt.close(fig)
    return True


# --------------------------------------------------------------------------------------------
# Main


def int_list(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def str_list(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--ns", type=int_list, default=DEFAULT_NS,
                   help="ceiling luminaire triangle counts, comma-separated (even; 4 r^2 gives a "
                        "2r x r grid) (default: 64,256,1024,4096,16384,65536)")
    p.add_argument("--alphas", type=str_list, default=["uniform", "power", "estimate", "tree"],
                   help="--alpha strategies of --mode union, comma-separated; one dlrender does "
                        "not know is reported and left out (default: uniform,power,estimate,tree)")
    p.add_argument("--per-light", action=argparse.BooleanOptionalAction, default=True,
                   help="also measure --mode per-light (default: yes)")
    p.add_argument("--spp", type=int, default=16, help="samples per pixel of the test renders")
    p.add_argument("--size", type=int, default=128, help="image width and height (default 128)")
    p.add_argument("--threads", type=int, default=2, help="dlrender --threads (default 2)")
    p.add_argument("--seed", type=int, default=1, help="seed of the test renders")
    p.add_argument("--repeats", type=int, default=3, help="timing runs per configuration")
    p.add_argument("--time", choices=["render", "wall"], default="render",
                   help="time basis: dlrender's render_seconds or the process's wall seconds")
    p.add_argument("--max-seconds", type=float, default=120.0,
                   help="skip a test configuration whose predicted time per run exceeds this")
    p.add_argument("--ref-candidates", type=str_list, default=[PER_LIGHT, "estimate", "power"],
                   help="reference strategies in order of preference (per-light or an --alpha "
                        "name) (default: per-light,estimate,power)")
    p.add_argument("--ref-spp", type=int, default=256, help="samples per pixel of the references")
    p.add_argument("--ref-spp-max", type=int, default=65536,
                   help="most samples per pixel of a reference that fills the time budget")
    p.add_argument("--ref-max-seconds", type=float, default=600.0,
                   help="time budget of one reference render")
    p.add_argument("--away", type=float, default=generate_scenes.ML_AWAY,
                   help="fraction of the ceiling luminaires (and of their power) facing up")
    p.add_argument("--power", type=float, default=generate_scenes.ML_POWER,
                   help="total power of the ceiling grid, W (mean over channels)")
    p.add_argument("--mesh-light", action="store_true",
                   help="add manylights.json's emissive torus (480 more luminaires) to every N")
    p.add_argument("--dlrender", type=Path, default=default_dlrender(), help="the renderer")
    p.add_argument("--wait-binary", type=float, default=600.0,
                   help="seconds to wait for a missing dlrender binary (it is rebuilt in place)")
    p.add_argument("--work", type=Path, default=None,
                   help="folder for the scenes and images (default: a temporary folder, removed "
                        "afterwards); kept when given")
    p.add_argument("--reuse", action="store_true",
                   help="reuse the reference renders already in --work")
    p.add_argument("--json", type=Path, default=ROOT / "docs/figures/light_scaling.json",
                   help="results file (default: docs/figures/light_scaling.json)")
    p.add_argument("--plot", type=Path, default=ROOT / "docs/figures/light_scaling.png",
                   help="log-log plot of cost per sample and efficiency against N "
                        "(default: docs/figures/light_scaling.png)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the table")
    a = p.parse_args(argv)
    if a.spp < 1 or a.size < 1 or a.repeats < 1 or a.threads < 0 or a.ref_spp < 1:
        p.error("--spp, --size, --repeats and --ref-spp must be >= 1, --threads >= 0")
    for n in a.ns:
        try:
            generate_scenes.grid_shape(n)
        except ValueError as e:
            p.error(f"--ns: {e}")
    if not 0 <= a.away < 1:
        p.error("--away must be in [0, 1)")
    return a


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        import numpy  # noqa: F401
    except ImportError:
        print("light_scaling: needs numpy: run it with .venv/bin/python", file=sys.stderr)
        return 2
    renderer = Dlrender(a.dlrender, a.threads, a.wait_binary, not a.quiet)
    strategies = list(a.alphas) + ([PER_LIGHT] if a.per_light else [])
    temporary = a.work is None
    work = Path(tempfile.mkdtemp(prefix="light_scaling.")) if temporary else a.work
    work.mkdir(parents=True, exist_ok=True)
    started = time.time()
    load0 = os.getloadavg()
    try:
        bench = Bench(a, renderer, work)
        series = generate_scenes.write_manylights_series(work / "scenes", a.ns, a.mesh_light,
                                                         (a.size, a.size), a.power, a.away)
        if not renderer.has_no_emitted:
            print("light_scaling: this dlrender has no --no-emitted: luminaires seen directly "
                  "stay in the images and the MSE", file=sys.stderr)
        configs: list[Config] = []
        refs: dict[int, Reference] = {}
        for n in a.ns:
            scene, summary = series[n]
            bench.log(f"N = {n}: grid {summary['grid'][0]} x {summary['grid'][1]} quads, "
                      f"{summary['facing_up']} facing up, power {summary['power']} W "
                      f"(down {summary['power_down']}), load {os.getloadavg()[0]:.2f}")
            row = [bench.measure(scene, n, s) for s in strategies]
            ref, ref_exr = bench.reference(scene, n)
            if ref is not None and ref_exr is not None:
                refs[n] = ref
                for c in row:
                    if c.status == "ok":
                        bench.errors(c, ref, ref_exr)
            configs += row
        text = table(configs, refs, a.time)
        print(text)
        for s, why in bench.unsupported.items():
            print(f"not supported by {a.dlrender}: {s}: {why}")
        title = (f"many-light room, {a.size}x{a.size}, {a.spp} spp, {a.threads} threads, "
                 f"{a.time} time (median of {a.repeats}); {a.away:.0%} of the luminaires face up")
        report = {
            "settings": {k: (str(v) if isinstance(v, Path) else v)
                         for k, v in vars(a).items()},
            "definitions": __doc__.split("Definitions (also in the JSON it writes):\n", 1)[1]
                                  .split("\n\nThe reference", 1)[0],
            "dlrender": str(a.dlrender),
            "no_emitted": renderer.has_no_emitted,
            "machine": {"host": platform.node(), "cpus": os.cpu_count(),
                        "python": platform.python_version(),
                        "load_average_start": load0, "load_average_end": os.getloadavg()},
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
            "elapsed_seconds": round(time.time() - started, 1),
            "scenes": {str(n): series[n][1] for n in a.ns},
            "unsupported": bench.unsupported,
            "references": {str(n): dataclasses.asdict(r) for n, r in refs.items()},
            "results": [dataclasses.asdict(c) for c in configs],
        }
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(finite_or_none(report), indent=2, allow_nan=False) + "\n")
        print(f"wrote {a.json}")
        if plot(configs, a.plot, title):
            print(f"wrote {a.plot}")
    finally:
        if temporary:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
