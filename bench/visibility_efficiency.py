#!/usr/bin/env python3
"""`--alpha fitted:` (tree x visibility, dlfit's defaults) against dlrender's default alpha (`tree`,
in the same mode) and against dlrender's defaults (no flags: `--mode auto --alpha tree`, which is
per-light on cornell32 and sun+union on sunroom), at equal render time, on held-out seeds (issue
14 item 3; docs/alpha_fitting.md).

For each scene (cornell32 judged by MSE with dlfit's default --objective absolute; sunroom by
relative MSE with --objective relative), --resolution 128x128, 2 threads, reflected light only
(--no-emitted, as dlbatch fit validates):

  1. reference data: dlrender --reference-data at seed 0 (4096 pixels, 64 samples each), in each
     --fit-modes mode (union; sunroom also sun+union, dlrender's auto there);
  2. the fit: dlfit with its defaults (tree x visibility, --spp 16) on it; dlfit's wall time;
  3. a per-light reference at --ref-spp with independent samples (seed 1000003) and its
     --variance-out (exact for independent samples);
  4. at each --spp, --repeats renders of the defaults, of `--alpha tree` and of the fit in each
     fit mode, on held-out seeds 11, 12, ... (never the data's), interleaved so that load changes
     fall on every method alike; dlrender's render_seconds.

  MSE         mean over pixels and channels of (image - reference)^2, minus the reference's own
              mean variance (an unbiased estimate of the MSE against the exact image)
  relMSE      the same of (image - reference)^2 / (reference^2 + 0.01) (as dlbatch)
  efficiency  1 / (error x median render seconds), each method's over `--alpha tree`'s in the
              same mode ("vs tree") and over the defaults' ("vs default"); above 1: more
              efficient. Its range: each seed's error over the baseline's mean error
  cost        median render seconds over the same mode's tree

  sunroom's relMSE is split in two: the pixels the sun reaches (a 256 spp render of the scene
  with its lamps off, any sun light, dilated by one pixel: the stripe and its penumbra) and the
  rest of the room.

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

SCENES = {"cornell32": ("absolute", ["union"]), "sunroom": ("relative", ["union", "sun+union"])}
REF_SEED = 1000003


def run(command: list[Any]) -> subprocess.CompletedProcess:
    result = subprocess.run([str(c) for c in command], capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, command))}: {result.stderr.strip()}")
    return result


def render(a: argparse.Namespace, scene: Path, flags: list[Any], spp: int, seed: int, out: Path,
           variance: Path | None = None) -> float:
    stats = out.with_suffix(".stats.json")
    command = [a.dlrender, scene, "--resolution", a.resolution, "--threads", a.threads,
               "--no-emitted", "--spp", spp, "--seed", seed, "-o", out, "--stats-json", stats, "-q",
               *flags]
    if variance:
        command += ["--variance-out", variance]
    run(command)
    return float(json.loads(stats.read_text())[0]["render_seconds"])


def sun_mask(a: argparse.Namespace, scene: Path, work: Path) -> Any:
    """The pixels the sun reaches, dilated by one: the scene with its lamps off, 256 spp."""
    import numpy as np

    text = json.loads(scene.read_text())
    for shape in text.get("shapes", []):
        if "emission" in shape:
            shape["emission"] = [0, 0, 0]
    dark = work / f"{scene.stem}.sun_only.json"
    dark.write_text(json.dumps(text))
    out = work / f"{scene.stem}.sun_only.exr"
    render(a, dark, [], 256, 7, out)
    lit = ls.read_exr(out).mean(axis=2) > 1e-6
    mask = lit.copy()
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            mask |= np.roll(np.roll(lit, dy, 0), dx, 1)
    return mask


def errors(image: Any, ref: Any, ref_var: Any, mask: Any) -> dict[str, float]:
    import numpy as np

    d2 = (image - ref) ** 2
    rel = ((d2 - ref_var) / (ref ** 2 + 0.01)).mean(axis=2)  # dlbatch.image_compare's offset
    out = {"mse": float(np.mean(d2) - np.mean(ref_var)), "rel_mse": float(rel.mean())}
    if mask is not None:  # each part's share of the whole image's relMSE
        out["rel_mse_sunlit"] = float(rel[mask].sum() / rel.size)
        out["rel_mse_rest"] = float(rel[~mask].sum() / rel.size)
    return out


def scene_run(a: argparse.Namespace, name: str, work: Path) -> dict[str, Any]:
    objective, fit_modes = SCENES[name]
    scene = ROOT / "scenes" / f"{name}.json"
    methods: dict[str, list[Any]] = {"default": []}
    tree_of: dict[str, str] = {"default": "default"}
    fits: dict[str, dict[str, Any]] = {}
    for mode in fit_modes:
        data, params = work / f"{name}.{mode}.dlref", work / f"{name}.{mode}.json"
        run([a.dlrender, scene, "--mode", mode, "--resolution", a.resolution, "--threads", a.threads,
             "--reference-data", data, "--seed", 0, "-q"])
        started = time.monotonic()
        run([a.dlfit, data, "-o", params, "--threads", a.threads, "-q", "--objective", objective])
        fitted = json.loads(params.read_text())
        fits[mode] = {"seconds": time.monotonic() - started,
                      "predicted_variance_before": fitted["predicted_variance_before"],
                      "predicted_variance_after": fitted["predicted_variance_after"]}
        methods[f"tree ({mode})"] = ["--mode", mode, "--alpha", "tree"]
        methods[f"fitted ({mode})"] = ["--mode", mode, "--alpha", f"fitted:{params}"]
        tree_of[f"tree ({mode})"] = tree_of[f"fitted ({mode})"] = f"tree ({mode})"
    ref, ref_var = work / f"{name}.ref.exr", work / f"{name}.ref.var.exr"
    ref_seconds = render(a, scene, ["--mode", "per-light", "--sampler", "independent"], a.ref_spp,
                         REF_SEED, ref, ref_var)
    reference, reference_var = ls.read_exr(ref), ls.read_exr(ref_var)
    mask = sun_mask(a, scene, work) if name == "sunroom" else None
    rows: dict[int, dict[str, dict[str, Any]]] = {}
    for spp in a.spp:
        measured: dict[str, list[tuple[float, dict[str, float]]]] = {m: [] for m in methods}
        for r in range(a.repeats):
            for method, flags in methods.items():
                out = work / f"{name}.{len(method)}.{spp}.{r}.exr"
                seconds = render(a, scene, flags, spp, 11 + r, out)
                measured[method].append((seconds, errors(ls.read_exr(out), reference, reference_var, mask)))
        row: dict[str, dict[str, Any]] = {}
        for method, m in measured.items():
            t = statistics.median(s for s, _ in m)
            row[method] = {"seconds": t, **{k: statistics.mean(e[k] for _, e in m) for k in m[0][1]},
                           "per_seed": [e for _, e in m]}
        key = "mse" if objective == "absolute" else "rel_mse"
        for method, r_ in row.items():
            for name, base in (("tree", row[tree_of[method]]), ("default", row["default"])):
                r_[f"cost_vs_{name}"] = r_["seconds"] / base["seconds"]
                r_[f"efficiency_vs_{name}"] = (base[key] * base["seconds"]) / (r_[key] * r_["seconds"])
                per = [(base[key] * base["seconds"]) / (e[key] * r_["seconds"]) for e in r_["per_seed"]]
                r_[f"efficiency_vs_{name}_range"] = [min(per), max(per)]
        rows[spp] = row
    return {"scene": name, "objective": objective, "judged_by": "MSE" if objective == "absolute" else "relMSE",
            "reference": {"spp": a.ref_spp, "seconds": ref_seconds}, "fits": fits, "spp": rows}


def fit_timing(a: argparse.Namespace, records: int, work: Path) -> dict[str, Any]:
    scene = ROOT / "scenes" / "cornell32.json"
    data = work / "many.dlref"
    run([a.dlrender, scene, "--mode", "union", "--resolution", a.resolution, "--threads", a.threads,
         "--reference-data", data, "--reference-pixels", records, "--reference-samples", 8, "-q"])
    started = time.monotonic()
    run([a.dlfit, data, "-o", work / "many.json", "--threads", a.threads, "-q"])
    fitted = json.loads((work / "many.json").read_text())
    return {"seconds": time.monotonic() - started, "records": fitted["data"]["records"],
            "fitted_records": fitted["data"]["fitted_records"], "terms": fitted["data"]["terms"],
            "solver_seconds": fitted["solver"]["seconds"], "iterations": fitted["solver"]["iterations"]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dlrender", default=str(ROOT / "build/release/tools/dlrender"))
    p.add_argument("--dlfit", default=str(ROOT / "build/release/tools/dlfit"))
    p.add_argument("--resolution", default="128x128")
    p.add_argument("--threads", default="2")
    p.add_argument("--spp", type=lambda s: [int(x) for x in s.split(",")], default=[4, 16, 64])
    p.add_argument("--ref-spp", type=int, default=2048)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--scenes", default=",".join(SCENES))
    p.add_argument("--fit-records", type=int, default=0)
    p.add_argument("--json")
    a = p.parse_args()
    results: dict[str, Any] = {"settings": vars(a), "scenes": []}
    with tempfile.TemporaryDirectory(prefix="visibility_efficiency_") as tmp:
        work = Path(tmp)
        for name in a.scenes.split(","):
            r = scene_run(a, name, work)
            results["scenes"].append(r)
            print(f"{name} (judged by {r['judged_by']}, --objective {r['objective']}):")
            for mode, f in r["fits"].items():
                print(f"  fit in {mode}: {f['seconds']:.2f} s, predicted variance "
                      f"{f['predicted_variance_before']:.4g} -> {f['predicted_variance_after']:.4g}")
            for spp, row in r["spp"].items():
                for method, m in row.items():
                    parts = (f", relMSE sunlit {m['rel_mse_sunlit']:.3g} + rest {m['rel_mse_rest']:.3g}"
                             if "rel_mse_sunlit" in m else "")
                    versus = "; ".join(
                        f"vs {name} {m[f'efficiency_vs_{name}']:.2f}x "
                        f"({m[f'efficiency_vs_{name}_range'][0]:.2f}-{m[f'efficiency_vs_{name}_range'][1]:.2f})"
                        for name in ("tree", "default"))
                    print(f"  {spp:4d} spp {method:18s} {m['seconds']:.3f} s ({m['cost_vs_tree']:.2f}x tree), "
                          f"MSE {m['mse']:.4g}, relMSE {m['rel_mse']:.4g}{parts}; efficiency {versus}")
        if a.fit_records:
            t = results["fit_timing"] = fit_timing(a, a.fit_records, work)
            print(f"fit of {t['records']} records ({t['fitted_records']} with light, {t['terms']} "
                  f"point-luminaire terms): {t['seconds']:.2f} s wall, {t['iterations']} iterations")
    if a.json:
        Path(a.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
