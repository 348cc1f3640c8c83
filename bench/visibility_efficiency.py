#!/usr/bin/env python3
"""`--alpha fitted:` (tree x visibility, dlfit's defaults) against dlrender's default `--alpha
tree`, at equal render time, on held-out seeds (issue 14 item 3; docs/alpha_fitting.md).

For each scene (cornell32 judged by MSE with dlfit's default --objective absolute; sunroom by
relative MSE with --objective relative), in `--mode union`, --resolution 128x128, 2 threads,
reflected light only (--no-emitted):

  1. reference data: dlrender --reference-data at seed 0 (4096 pixels, 64 samples each);
  2. the fit: dlfit with its defaults (tree x visibility) and, for comparison, --family features
     (the six-feature softmax); dlfit's wall time;
  3. a per-light reference at --ref-spp (seed 1000003) with its --variance-out;
  4. --repeats renders of each method at --spp on held-out seeds 11, 12, ... (never the data's),
     interleaved so that load changes fall on every method alike; dlrender's render_seconds.

  MSE         mean over pixels and channels of (image - reference)^2, minus the reference's own
              mean variance (an unbiased estimate of the MSE against the exact image)
  relMSE      the same of (image - reference)^2 / (reference^2 + 0.01), over pixels and channels (as dlbatch)
  efficiency  1 / (error x median render seconds); the table's ratios are each method's over
              the tree's (above 1: more efficient than the default)
  median      the median over pixels of the luminance's squared error (dlbatch fit's third
              measure: what the typical pixel does; the means are dominated by a few pixels)
  cost        median render seconds x threads / camera rays: ns per sample, all of it

  --fit-records N also times dlfit on N records of cornell32 (reference data at 8 samples per
  luminaire: the fit's time does not depend on them).

    /work/main/.venv/bin/python bench/visibility_efficiency.py --json /tmp/ve.json
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.dont_write_bytecode = True
sys.path.insert(0, str(ROOT / "bench"))
import light_scaling as ls  # noqa: E402  (its EXR reader)

SCENES = {"cornell32": "absolute", "sunroom": "relative"}
REF_SEED = 1000003


def run(command: list[Any]) -> subprocess.CompletedProcess:
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, command))}: {result.stderr.strip()}")
    return result


def render(a: argparse.Namespace, scene: Path, flags: list[str], spp: int, seed: int, out: Path,
           variance: Path | None = None) -> float:
    stats = out.with_suffix(".stats.json")
    command = [a.dlrender, scene, "--resolution", a.resolution, "--threads", a.threads,
               "--no-emitted", "--spp", spp, "--seed", seed, "-o", out, "--stats-json", stats, "-q",
               *flags]
    if variance:
        command += ["--variance-out", variance]
    run(command)
    return float(json.loads(stats.read_text())[0]["render_seconds"])


def errors(image: Any, ref: Any, ref_var: Any) -> tuple[float, float, float]:
    import numpy as np

    d2 = (image - ref) ** 2
    mse = float(np.mean(d2) - np.mean(ref_var))
    rel = float(np.mean((d2 - ref_var) / (ref ** 2 + 0.01)))  # dlbatch.image_compare's offset
    lum = np.array([0.2126, 0.7152, 0.0722])
    median = float(np.median(((image - ref) @ lum) ** 2))
    return mse, rel, median


def scene_run(a: argparse.Namespace, name: str, objective: str, work: Path) -> dict[str, Any]:
    scene = ROOT / "scenes" / f"{name}.json"
    data = work / f"{name}.dlref"
    run([a.dlrender, scene, "--mode", "union", "--resolution", a.resolution, "--threads", a.threads,
         "--reference-data", data, "--seed", 0, "-q"])
    fits: dict[str, dict[str, Any]] = {}
    for family in ("visibility", "features"):
        params = work / f"{name}.{family}.json"
        started = time.monotonic()
        flags = ["--objective", objective] + ([] if family == "visibility" else ["--family", "features"])
        run([a.dlfit, data, "-o", params, "--threads", a.threads, "-q", *flags])
        fitted = json.loads(params.read_text())
        fits[family] = {"params": params, "seconds": time.monotonic() - started,
                        "predicted_variance_before": fitted["predicted_variance_before"],
                        "predicted_variance_after": fitted["predicted_variance_after"]}
    ref, ref_var = work / f"{name}.ref.exr", work / f"{name}.ref.var.exr"
    ref_seconds = render(a, scene, ["--mode", "per-light"], a.ref_spp, REF_SEED, ref, ref_var)
    reference, reference_var = ls.read_exr(ref), ls.read_exr(ref_var)
    methods = {"tree": ["--mode", "union", "--alpha", "tree"],
               "fitted (visibility)": ["--mode", "union", "--alpha", f"fitted:{fits['visibility']['params']}"],
               "fitted (features)": ["--mode", "union", "--alpha", f"fitted:{fits['features']['params']}"]}
    measured: dict[str, dict[str, list[float]]] = {m: {"seconds": [], "mse": [], "rel": [], "median": []}
                                                   for m in methods}
    for r in range(a.repeats):
        for method, flags in methods.items():
            out = work / f"{name}.{method.split()[0]}{len(method)}.{r}.exr"
            seconds = render(a, scene, flags, a.spp, 11 + r, out)
            mse, rel, median = errors(ls.read_exr(out), reference, reference_var)
            measured[method]["median"].append(median)
            measured[method]["seconds"].append(seconds)
            measured[method]["mse"].append(mse)
            measured[method]["rel"].append(rel)
    w, h = (int(v) for v in a.resolution.split("x"))
    samples = w * h * a.spp
    rows: dict[str, dict[str, float]] = {}
    for method, m in measured.items():
        t = statistics.median(m["seconds"])
        rows[method] = {"seconds": t, "ns_per_sample": t * int(a.threads) / samples * 1e9,
                        "mse": statistics.mean(m["mse"]), "rel_mse": statistics.mean(m["rel"]),
                        "median_error": statistics.mean(m["median"]),
                        "mse_sd": statistics.stdev(m["mse"]) if len(m["mse"]) > 1 else 0.0,
                        "rel_mse_sd": statistics.stdev(m["rel"]) if len(m["rel"]) > 1 else 0.0}
    tree = rows["tree"]
    for row in rows.values():
        row["efficiency_vs_tree_mse"] = (tree["mse"] * tree["seconds"]) / (row["mse"] * row["seconds"])
        row["efficiency_vs_tree_rel_mse"] = (tree["rel_mse"] * tree["seconds"]) / (row["rel_mse"] * row["seconds"])
        row["efficiency_vs_tree_median"] = (tree["median_error"] * tree["seconds"]) / (row["median_error"] * row["seconds"])
        row["cost_vs_tree"] = row["seconds"] / tree["seconds"]
    return {"scene": name, "objective": objective, "judged_by": "MSE" if objective == "absolute" else "relMSE",
            "reference": {"spp": a.ref_spp, "seconds": ref_seconds},
            "fits": {k: {kk: (str(vv) if isinstance(vv, Path) else vv) for kk, vv in v.items()} for k, v in fits.items()},
            "methods": rows}


def fit_timing(a: argparse.Namespace, records: int, work: Path) -> dict[str, Any]:
    scene = ROOT / "scenes" / "cornell32.json"
    data = work / "many.dlref"
    run([a.dlrender, scene, "--mode", "union", "--resolution", a.resolution, "--threads", a.threads,
         "--reference-data", data, "--reference-pixels", records, "--reference-samples", 8, "-q"])
    out = {}
    for family in ("visibility", "features"):
        started = time.monotonic()
        run([a.dlfit, data, "-o", work / f"many.{family}.json", "--threads", a.threads, "-q", "--family", family])
        fitted = json.loads((work / f"many.{family}.json").read_text())
        out[family] = {"seconds": time.monotonic() - started, "records": fitted["data"]["records"],
                       "fitted_records": fitted["data"]["fitted_records"], "terms": fitted["data"]["terms"],
                       "solver_seconds": fitted["solver"]["seconds"], "iterations": fitted["solver"]["iterations"]}
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dlrender", default=str(ROOT / "build/release/tools/dlrender"))
    p.add_argument("--dlfit", default=str(ROOT / "build/release/tools/dlfit"))
    p.add_argument("--resolution", default="128x128")
    p.add_argument("--threads", default="2")
    p.add_argument("--spp", type=int, default=32)
    p.add_argument("--ref-spp", type=int, default=512)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--scenes", default=",".join(SCENES))
    p.add_argument("--fit-records", type=int, default=0)
    p.add_argument("--json")
    a = p.parse_args()
    results: dict[str, Any] = {"settings": vars(a), "scenes": []}
    with tempfile.TemporaryDirectory(prefix="visibility_efficiency_") as tmp:
        work = Path(tmp)
        for name in a.scenes.split(","):
            r = scene_run(a, name, SCENES[name], work)
            results["scenes"].append(r)
            key = "efficiency_vs_tree_mse" if r["judged_by"] == "MSE" else "efficiency_vs_tree_rel_mse"
            print(f"{name} (judged by {r['judged_by']}, --objective {r['objective']}):")
            for family, f in r["fits"].items():
                print(f"  fit {family}: {f['seconds']:.2f} s, predicted variance {f['predicted_variance_before']:.4g}"
                      f" -> {f['predicted_variance_after']:.4g}")
            for method, row in r["methods"].items():
                print(f"  {method:20s} {row['seconds']:.3f} s ({row['ns_per_sample']:.0f} ns/sample, "
                      f"{row['cost_vs_tree']:.2f}x tree), MSE {row['mse']:.4g} +- {row['mse_sd']:.2g}, "
                      f"relMSE {row['rel_mse']:.4g} +- {row['rel_mse_sd']:.2g}, efficiency vs tree "
                      f"{row[key]:.2f}x ({r['judged_by']}); by MSE {row['efficiency_vs_tree_mse']:.2f}x, "
                      f"relMSE {row['efficiency_vs_tree_rel_mse']:.2f}x, median pixel error "
                      f"{row['efficiency_vs_tree_median']:.2f}x")
        if a.fit_records:
            results["fit_timing"] = fit_timing(a, a.fit_records, work)
            for family, t in results["fit_timing"].items():
                print(f"fit of {t['records']} records ({t['fitted_records']} with light, {t['terms']} "
                      f"point-luminaire terms), {family}: {t['seconds']:.2f} s wall, {t['iterations']} iterations")
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
