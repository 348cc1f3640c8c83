#!/usr/bin/env python3
"""Efficiency of the luminaire-selection strategies (--alpha) on the example scenes.

For each scene of --scenes this renders, with dlrender at --resolution (128x128), --threads (2)
and --spp (64), always with --no-emitted and an explicit --mode:

    per-light                      --mode per-light
    estimate                       --mode union --alpha estimate
    tree/L  (L of --leaf-sizes)    --mode union --alpha tree --tree-leaf-size L
    power                          --mode union --alpha power
    sun+union estimate             --mode sun+union --alpha estimate      (scenes with a sun)
    sun+union tree/L               --mode sun+union --alpha tree --tree-leaf-size L  (--sun-leaf-size)

Each configuration is rendered --repeats times with seeds --seed, --seed + 1, ...; the repeats
are interleaved (repeat 1 of every configuration of a scene, then repeat 2, ...) so that a change
in the machine's load falls on all configurations alike. Every image is compared with a
high-spp reference of the same scene (seed 1000003, light_scaling.py's REF_SEED).

    .venv/bin/python bench/alpha_efficiency.py                    # the full run (~20 min)
    .venv/bin/python bench/alpha_efficiency.py --scenes scenes/cornell2.json --spp 8 \\
        --ref-spp 64 --repeats 2 --json /tmp/ae.json              # a smoke run

Definitions (also in the JSON it writes):
  time        dlrender's render_seconds (rendering only: scene load, BVH and light-structure
              build left out); min / median / max over the repeats.
  MSE         mean over all pixels and the three channels of (image - reference)^2, linear
              radiance, reflected direct light only (--no-emitted); the mean over the repeats.
  MSE_true    MSE minus the reference's own noise (the mean of its --variance-out): an unbiased
              estimate of the MSE against the exact image (test and reference seeds differ).
  mse_rel_sd  standard deviation of the repeats' MSEs over their mean (how well MSE is known).
  own_var     the image's own mean variance of the pixel mean (its --variance-out, first repeat;
              spp > 1 only); about MSE_true for an unbiased strategy.
  efficiency  1 / (MSE_true x median time). Only ratios matter: "vs per-light" and
              "vs estimate" are the efficiency over that of per-light and of
              `--mode union --alpha estimate` on the same scene.

A configuration whose predicted time per render exceeds --max-seconds (per-light and estimate on
manylights.json: thousands of luminaires, each visited per sample) is rendered at the largest
power of two spp that fits instead (at least 1), and says so. For an unbiased strategy MSE is
proportional to 1/spp and time to spp, so efficiency does not depend on spp; the ratios stay
comparable.

The reference of a scene is per-light at --ref-spp if its predicted time fits --ref-max-seconds.
Otherwise (manylights.json) it is light_scaling.py's fallback (its Bench.reference, reused here):
of --ref-candidates (default per-light, estimate, power: unbiased, and not the tree under test),
the one with the least predicted noise when it fills --ref-budget-seconds (spp = budget / cost
per sample, up to --ref-spp-max; noise from its own test render's variance on this scene). Which
reference was used, with its spp, time and noise, is printed and in the JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.dont_write_bytecode = True
sys.path.insert(0, str(ROOT / "bench"))
import light_scaling as ls  # noqa: E402  (bench/light_scaling.py: dlrender runner, EXR reader,
                            #               reference choice)

DEFAULT_SCENES = ["scenes/cornell2.json", "scenes/cornell32.json", "scenes/spheres.json",
                  "scenes/sunroom.json", "scenes/figure10.json", "scenes/cornell-box.json",
                  "scenes/manylights.json"]
PAPER_SCENES = ["cornell2", "cornell32", "spheres", "sunroom", "figure10", "cornell-box"]
PER_LIGHT = ls.PER_LIGHT          # "per-light"
ESTIMATE = "estimate"             # light_scaling's name of --mode union --alpha estimate

# light_scaling.Dlrender.run turns a strategy name into flags with light_scaling.strategy_args
# ("per-light", or an --alpha name of --mode union). Here a strategy may also be the literal
# dlrender flags ("--mode sun+union --alpha tree --tree-leaf-size 8"): extend that function.
_light_scaling_strategy_args = ls.strategy_args


def strategy_args(strategy: str) -> list[str]:
    if strategy.startswith("--"):
        return strategy.split()
    return _light_scaling_strategy_args(strategy)


ls.strategy_args = strategy_args


class Renderer(ls.Dlrender):
    """light_scaling's Dlrender with a default --resolution: its Bench renders references
    without one (its scenes are generated at the right size; these are not)."""

    def __init__(self, path: Path, threads: int, wait_seconds: float, verbose: bool,
                 resolution: tuple[int, int]) -> None:
        super().__init__(path, threads, wait_seconds, verbose)
        self.resolution = resolution

    def run(self, scene: Path, strategy: str, spp: int, seed: int, exr: Path, stats: Path,
            resolution: tuple[int, int] | None = None, variance: Path | None = None,
            timeout: float | None = None) -> ls.RenderResult:
        return super().run(scene, strategy, spp, seed, exr, stats,
                           resolution=resolution or self.resolution, variance=variance,
                           timeout=timeout)


class SceneBench(ls.Bench):
    """light_scaling's Bench keyed by the index of a scene where it expects the N of a series:
    no extrapolation of costs from one N to the next (they are different scenes), only costs
    measured on the same scene (a probe render, then its test renders)."""

    def extrapolated_cost(self, strategy: str, n: int) -> float | None:
        return self.costs.get(strategy, {}).get(n)


# --------------------------------------------------------------------------------------------
# Configurations


@dataclass
class Config:
    scene: str
    label: str                    # e.g. "tree/8", "sun+union estimate"
    strategy: str                 # what light_scaling.Dlrender.run gets
    flags: list[str]
    spp: int
    status: str = "ok"            # ok, failed
    reason: str = ""
    predicted_seconds: float | None = None
    seeds: list[int] = field(default_factory=list)
    render_seconds: list[float] = field(default_factory=list)
    wall_seconds: list[float] = field(default_factory=list)
    time_min: float = math.nan
    time_median: float = math.nan
    time_max: float = math.nan
    shadow_rays: int = 0
    mse_repeats: list[float] = field(default_factory=list)
    mse: float = math.nan
    mse_rel_sd: float = math.nan
    mse_true: float = math.nan
    own_var: float = math.nan
    efficiency: float = math.nan
    vs_per_light: float = math.nan
    vs_estimate: float = math.nan


def has_sun(scene: Path) -> bool:
    if scene.suffix.lower() != ".json":
        return False
    try:
        return bool(json.loads(scene.read_text()).get("sun"))
    except (OSError, ValueError, AttributeError):
        return False


def configurations(scene: Path, a: argparse.Namespace) -> list[tuple[str, str]]:
    """(label, strategy) of every configuration of a scene."""
    out = [("per-light", PER_LIGHT), ("estimate", ESTIMATE)]
    out += [(f"tree/{n}", f"--mode union --alpha tree --tree-leaf-size {n}")
            for n in a.leaf_sizes]
    out += [("power", "power")]
    if has_sun(scene):
        out += [("sun+union estimate", "--mode sun+union --alpha estimate"),
                (f"sun+union tree/{a.sun_leaf_size}",
                 f"--mode sun+union --alpha tree --tree-leaf-size {a.sun_leaf_size}")]
    return out


# --------------------------------------------------------------------------------------------
# Measurements


def mse(image: Any, reference: Any) -> float:
    return float(((image - reference) ** 2).mean())


def fitting_spp(spp: int, predicted: float | None, max_seconds: float) -> int:
    """spp, or the largest power of two below it whose predicted time fits max_seconds."""
    if predicted is None or predicted <= max_seconds:
        return spp
    per_spp = predicted / spp
    s = 1
    while s * 2 < spp and s * 2 * per_spp <= max_seconds:
        s *= 2
    return s


class Run:
    def __init__(self, a: argparse.Namespace, renderer: Renderer, work: Path) -> None:
        self.a = a
        self.r = renderer
        self.work = work
        w, h = a.resolution
        # light_scaling's Bench, for its predictions (probe renders, cost per sample) and its
        # choice of reference.
        self.bench = SceneBench(argparse.Namespace(
            size=w, quiet=a.quiet, max_seconds=a.max_seconds, spp=a.spp, reuse=a.reuse,
            ref_candidates=list(a.ref_candidates), ref_spp=a.ref_spp,
            ref_spp_max=a.ref_spp_max, ref_max_seconds=a.ref_max_seconds), renderer, work)
        self.bench.pixels = w * h

    def log(self, text: str) -> None:
        if not self.a.quiet:
            print(text, flush=True)

    def scene_configs(self, index: int, scene: Path) -> list[Config]:
        a = self.a
        configs = []
        for label, strategy in configurations(scene, a):
            predicted = self.bench.predict(scene, index, strategy, a.spp)
            spp = fitting_spp(a.spp, predicted, a.max_seconds)
            c = Config(scene=scene.stem, label=label, strategy=strategy,
                       flags=strategy_args(strategy), spp=spp, predicted_seconds=predicted)
            if strategy in self.bench.unsupported:
                c.status, c.reason = "failed", self.bench.unsupported[strategy]
            elif spp != a.spp:
                c.reason = (f"{spp} spp: {a.spp} spp predicted {predicted:.0f} s > "
                            f"--max-seconds {a.max_seconds:g}")
            configs.append(c)
        return configs

    def render(self, index: int, scene: Path, c: Config, rep: int) -> None:
        a = self.a
        stem = self.work / f"{scene.stem}_{ls.strategy_stem(c.label)}_spp{c.spp}_r{rep}"
        seed = a.seed + rep
        exr = stem.with_suffix(".exr")
        var = stem.with_suffix(".var.exr") if rep == 0 else None
        res = self.r.run(scene, c.strategy, c.spp, seed, exr, stem.with_suffix(".stats.json"),
                         variance=var, timeout=max(10 * a.max_seconds, 120.0))
        if not res.ok:
            c.status, c.reason = "failed", res.error.splitlines()[-1] if res.error else "failed"
            self.log(f"  {c.label:<22} repeat {rep + 1}: {c.reason}")
            return
        c.seeds.append(seed)
        c.render_seconds.append(res.render_seconds)
        c.wall_seconds.append(res.wall_seconds)
        c.shadow_rays = int(res.stats.get("shadow_rays", 0))
        if var is not None and c.spp > 1:
            c.own_var = float(ls.read_exr(var).mean())
            self.bench.variance1[(c.strategy, index)] = c.own_var * c.spp
        self.log(f"  {c.label:<22} {c.spp:>5} spp seed {seed}: {res.render_seconds:7.2f} s "
                 f"(load {os.getloadavg()[0]:.1f})")

    def measure(self, index: int, scene: Path) -> tuple[list[Config], dict[str, Any] | None]:
        a = self.a
        configs = self.scene_configs(index, scene)
        for rep in range(a.repeats):
            for c in configs:
                if c.status == "ok":
                    self.render(index, scene, c, rep)
        for c in configs:
            if c.render_seconds:
                c.time_min, c.time_max = min(c.render_seconds), max(c.render_seconds)
                c.time_median = statistics.median(c.render_seconds)
                self.bench.record_cost(c.strategy, index, c.time_median,
                                       self.bench.pixels * c.spp)
        ref, ref_exr = self.reference(index, scene)
        if ref is None or ref_exr is None:
            return configs, None
        ref_img = self.bench.image(ref_exr)
        for c in configs:
            if not c.render_seconds:
                continue
            for rep, _ in enumerate(c.seeds):
                stem = self.work / f"{scene.stem}_{ls.strategy_stem(c.label)}_spp{c.spp}_r{rep}"
                c.mse_repeats.append(mse(ls.read_exr(stem.with_suffix(".exr")), ref_img))
            c.mse = statistics.fmean(c.mse_repeats)
            if len(c.mse_repeats) > 1 and c.mse > 0:
                c.mse_rel_sd = statistics.stdev(c.mse_repeats) / c.mse
            c.mse_true = c.mse - ref.noise
            if c.mse_true > 0 and c.time_median > 0:
                c.efficiency = 1.0 / (c.mse_true * c.time_median)
        base = {c.label: c.efficiency for c in configs}
        for c in configs:
            for attr, key in (("vs_per_light", "per-light"), ("vs_estimate", "estimate")):
                b = base.get(key, math.nan)
                if math.isfinite(c.efficiency) and math.isfinite(b) and b > 0:
                    setattr(c, attr, c.efficiency / b)
        r = dataclasses.asdict(ref)
        del r["n"]
        r["flags"] = strategy_args(ref.strategy)
        r["seed"] = ls.REF_SEED
        return configs, r

    def reference(self, index: int, scene: Path) -> tuple[ls.Reference | None, Path | None]:
        """Per-light at --ref-spp if it fits --ref-max-seconds, else light_scaling's
        least-noise-for-the-budget choice among --ref-candidates."""
        a, b = self.a, self.bench
        predicted = b.predict(scene, index, PER_LIGHT, a.ref_spp)
        fits = predicted is not None and predicted <= a.ref_max_seconds
        saved = (b.args.ref_candidates, b.args.ref_spp, b.args.ref_max_seconds)
        if fits:
            b.args.ref_candidates = [PER_LIGHT]
            prefix = f"per-light predicted {predicted:.0f} s at {a.ref_spp} spp"
        else:
            # Nothing "fits" at the most spp allowed, so Bench.reference takes its fallback:
            # the candidate with the least predicted noise when it fills the budget.
            b.args.ref_spp, b.args.ref_max_seconds = a.ref_spp_max, a.ref_budget_seconds
            prefix = (f"per-light predicted {predicted or math.nan:.0f} s at {a.ref_spp} spp > "
                      f"--ref-max-seconds {a.ref_max_seconds:g}: light_scaling's fallback, budget "
                      f"{a.ref_budget_seconds:g} s")
        try:
            ref, exr = b.reference(scene, index)
        finally:
            b.args.ref_candidates, b.args.ref_spp, b.args.ref_max_seconds = saved
        if ref is not None:
            ref.note = prefix + (f" ({ref.note})" if ref.note else "")
        return ref, exr


# --------------------------------------------------------------------------------------------
# Output


def table(scene: str, configs: list[Config], ref: dict[str, Any] | None) -> str:
    f = ls.fmt
    head = (f"{'configuration':<22} {'spp':>4} {'render s min/med/max':>22} {'MSE':>9} "
            f"{'±rel':>5} {'MSE_true':>9} {'own var':>9} {'efficiency':>10} "
            f"{'vs per-light':>12} {'vs estimate':>11}")
    lines = [f"== {scene}", head, "-" * len(head)]
    for c in configs:
        if c.status != "ok" and not c.render_seconds:
            lines.append(f"{c.label:<22} {c.spp:>4} {c.status}: {c.reason}")
            continue
        t = f"{c.time_min:.2f}/{c.time_median:.2f}/{c.time_max:.2f}"
        sd = f"{c.mse_rel_sd:.0%}" if math.isfinite(c.mse_rel_sd) else "-"
        lines.append(f"{c.label:<22} {c.spp:>4} {t:>22} {f(c.mse):>9} {sd:>5} "
                     f"{f(c.mse_true):>9} {f(c.own_var):>9} {f(c.efficiency):>10} "
                     f"{f(c.vs_per_light):>12} {f(c.vs_estimate):>11}")
        if c.reason:
            lines.append(f"{'':<22} ({c.reason})")
    if ref is not None:
        lines.append(f"reference: {' '.join(ref['flags'])} --spp {ref['spp']} --seed "
                     f"{ref['seed']}, {ref['seconds']:.1f} s, noise {f(ref['noise'])}; "
                     f"{ref['note']}")
    else:
        lines.append("reference: none (no MSE)")
    return "\n".join(lines)


def summary(results: dict[str, list[Config]]) -> dict[str, Any]:
    """The comparisons the run was made for, computed from the table."""
    out: dict[str, Any] = {}
    tree_vs_est: dict[str, Any] = {}
    for scene, configs in results.items():
        by = {c.label: c for c in configs}
        trees = {c.label: c.vs_estimate for c in configs
                 if c.label.startswith("tree/") and math.isfinite(c.vs_estimate)}
        if not trees:
            continue
        best = max(trees, key=lambda k: trees[k])
        entry = {"tree_vs_estimate": trees, "best_tree": best, "best_tree_vs_estimate": trees[best],
                 "every_tree_at_least_estimate": all(v >= 1 for v in trees.values()),
                 "union_estimate_vs_per_light": by["estimate"].vs_per_light
                 if "estimate" in by else None,
                 "best_tree_vs_per_light": by[best].vs_per_light}
        sun = [c for c in configs if c.label.startswith("sun+union")]
        if sun:
            entry["sun+union_vs_estimate"] = {c.label: c.vs_estimate for c in sun}
        tree_vs_est[scene] = entry
    out["per_scene"] = tree_vs_est
    paper = [s for s in PAPER_SCENES if s in tree_vs_est]
    if paper:
        # leaf size with the best geometric-mean efficiency ratio over the paper scenes
        leaves = sorted({k for s in paper for k in tree_vs_est[s]["tree_vs_estimate"]},
                        key=lambda k: int(k.split("/")[1]))
        gm = {}
        for k in leaves:
            vals = [tree_vs_est[s]["tree_vs_estimate"].get(k) for s in paper]
            if all(v is not None and v > 0 for v in vals):
                gm[k] = math.exp(statistics.fmean(math.log(v) for v in vals))
        out["paper_scenes"] = paper
        out["tree_vs_estimate_geomean_over_paper_scenes"] = gm
        out["best_tree_on_every_paper_scene_at_least_estimate"] = all(
            tree_vs_est[s]["best_tree_vs_estimate"] >= 1 for s in paper)
    return out


# --------------------------------------------------------------------------------------------
# Main


def resolution(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WxH, e.g. 128x128") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: width and height must be >= 1")
    return w, h


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--scenes", type=ls.str_list, default=DEFAULT_SCENES,
                   help="scene files, comma-separated, relative to the repository or absolute "
                        "(default: the seven example scenes)")
    p.add_argument("--spp", type=int, default=64, help="samples per pixel of the test renders")
    p.add_argument("--resolution", type=resolution, default=(128, 128),
                   help="image size WxH of every render (default 128x128)")
    p.add_argument("--threads", type=int, default=2, help="dlrender --threads (default 2)")
    p.add_argument("--seed", type=int, default=1,
                   help="seed of the first repeat; repeat r uses seed + r (default 1)")
    p.add_argument("--repeats", type=int, default=3, help="renders per configuration (default 3)")
    p.add_argument("--leaf-sizes", type=ls.int_list, default=[1, 4, 8, 16],
                   help="--tree-leaf-size values of --mode union --alpha tree (default 1,4,8,16)")
    p.add_argument("--sun-leaf-size", type=int, default=8,
                   help="--tree-leaf-size of --mode sun+union --alpha tree (default 8)")
    p.add_argument("--max-seconds", type=float, default=30.0,
                   help="a test configuration predicted slower than this per render runs at the "
                        "largest power-of-two spp that fits (default 30)")
    p.add_argument("--ref-spp", type=int, default=1024,
                   help="samples per pixel of a per-light reference (default 1024)")
    p.add_argument("--ref-max-seconds", type=float, default=400.0,
                   help="a per-light reference predicted slower than this is replaced by "
                        "light_scaling's fallback (default 400)")
    p.add_argument("--ref-budget-seconds", type=float, default=240.0,
                   help="time budget of a fallback reference (default 240)")
    p.add_argument("--ref-candidates", type=ls.str_list, default=[PER_LIGHT, "estimate", "power"],
                   help="fallback reference strategies: per-light or a --mode union --alpha name "
                        "(default per-light,estimate,power)")
    p.add_argument("--ref-spp-max", type=int, default=65536,
                   help="most samples per pixel of a fallback reference (default 65536)")
    p.add_argument("--dlrender", type=Path, default=ls.default_dlrender(), help="the renderer")
    p.add_argument("--wait-binary", type=float, default=600.0,
                   help="seconds to wait for a missing dlrender binary (it is rebuilt in place)")
    p.add_argument("--work", type=Path, default=None,
                   help="folder for the images (default: a temporary folder, removed afterwards)")
    p.add_argument("--reuse", action="store_true",
                   help="reuse the reference renders already in --work")
    p.add_argument("--json", type=Path, default=ROOT / "docs/figures/alpha_efficiency.json",
                   help="results file (default docs/figures/alpha_efficiency.json)")
    p.add_argument("-q", "--quiet", action="store_true", help="print only the tables")
    a = p.parse_args(argv)
    if min(a.spp, a.repeats, a.ref_spp, a.ref_spp_max) < 1 or a.threads < 0:
        p.error("--spp, --repeats, --ref-spp and --ref-spp-max must be >= 1, --threads >= 0")
    if not all(1 <= n <= 64 for n in [*a.leaf_sizes, a.sun_leaf_size]):
        p.error("--leaf-sizes and --sun-leaf-size: 1 to 64 (dlrender's range)")
    a.scenes = [Path(s) if Path(s).is_absolute() else ROOT / s for s in a.scenes]
    for s in a.scenes:
        if not s.is_file():
            p.error(f"--scenes: {s}: no such file")
    return a


def git_head() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def main(argv: list[str] | None = None) -> int:
    a = parse_args(argv)
    try:
        import numpy  # noqa: F401
    except ImportError:
        print("alpha_efficiency: needs numpy: run it with .venv/bin/python", file=sys.stderr)
        return 2
    renderer = Renderer(a.dlrender, a.threads, a.wait_binary, not a.quiet, a.resolution)
    if not renderer.has_no_emitted:
        print("alpha_efficiency: this dlrender has no --no-emitted", file=sys.stderr)
        return 2
    temporary = a.work is None
    work = Path(tempfile.mkdtemp(prefix="alpha_efficiency.")) if temporary else a.work
    work.mkdir(parents=True, exist_ok=True)
    started, load0 = time.time(), os.getloadavg()
    try:
        run = Run(a, renderer, work)
        results: dict[str, list[Config]] = {}
        refs: dict[str, dict[str, Any] | None] = {}
        tables = []
        for i, scene in enumerate(a.scenes):
            t0 = time.time()
            run.log(f"{scene.name}: load {os.getloadavg()[0]:.2f}")
            configs, ref = run.measure(i, scene)
            results[scene.stem], refs[scene.stem] = configs, ref
            tables.append(table(scene.stem, configs, ref))
            run.log(tables[-1])
            run.log(f"  ({time.time() - t0:.0f} s for {scene.name})\n")
        if a.quiet:
            print("\n\n".join(tables))
        summ = summary(results)
        print("\nsummary:", json.dumps(ls.finite_or_none(summ), indent=1))
        report = {
            "settings": {k: ([str(x) for x in v] if k == "scenes" else
                             str(v) if isinstance(v, Path) else v)
                         for k, v in vars(a).items()},
            "command": " ".join([Path(sys.executable).name, *sys.argv]),
            "definitions": __doc__.split("Definitions (also in the JSON it writes):\n", 1)[1]
                                  .split("\n\nA configuration", 1)[0],
            "dlrender": str(a.dlrender),
            "git_head": git_head(),
            "machine": {"host": platform.node(), "cpus": os.cpu_count(),
                        "python": platform.python_version(),
                        "load_average_start": load0, "load_average_end": os.getloadavg()},
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
            "elapsed_seconds": round(time.time() - started, 1),
            "unsupported": run.bench.unsupported,
            "references": refs,
            "results": {s: [dataclasses.asdict(c) for c in cs] for s, cs in results.items()},
            "summary": summ,
        }
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(ls.finite_or_none(report), indent=2, allow_nan=False) + "\n")
        print(f"wrote {a.json} ({time.time() - started:.0f} s)")
    finally:
        if temporary:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
