#!/usr/bin/env python3
"""Efficiency of MIS (dlrender --mis) against light sampling alone, on the example scenes.

For each scene this renders, at --resolution (128x96 unless the scene's aspect says otherwise),
--spp (16) and --threads (2), with --no-emitted:

    default        dlrender's defaults (--mode auto, --alpha tree)       with and without --mis
    union          --mode union --alpha tree                             with and without --mis
    per-light      --mode per-light                                      with and without --mis

each --repeats (3) times with seeds 1, 2, ..., interleaved (repeat 1 of every configuration, then
repeat 2, ...) so that a change in the machine's load falls on all alike, and compares every
image with a per-light reference without MIS at --ref-spp (1024), seed 1000003.

    .venv/bin/python bench/mis_efficiency.py                  # the full run (~3 min)
    .venv/bin/python bench/mis_efficiency.py --scenes scenes/glossy.json --repeats 1

MSE is the mean over pixels and channels of (image - reference)^2 less the reference's own noise
(its --variance-out mean), time dlrender's render_seconds (median of the repeats), efficiency
1 / (MSE x time). "MIS / light" is the efficiency with --mis over that without, per pair; above 1
means MIS wins at equal time. The table goes to stdout and, with --markdown, to a file.
"""
from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.dont_write_bytecode = True
sys.path.insert(0, str(ROOT / "bench"))
import light_scaling as ls  # noqa: E402  (the EXR reader and the default dlrender)

SCENES = ["scenes/glossy.json", "scenes/cornell2.json", "scenes/spheres.json", "scenes/sunroom.json"]
CONFIGS = {"default": [], "union": ["--mode", "union", "--alpha", "tree"],
           "per-light": ["--mode", "per-light"]}
REF_SEED = 1000003


def render(dlrender: Path, scene: Path, args: list[str], spp: int, seed: int, out: Path,
           a: argparse.Namespace, variance: Path | None = None) -> float:
    stats = out.with_suffix(".json")
    cmd = [str(dlrender), str(scene), "-o", str(out), "-q", "--no-emitted", "--spp", str(spp),
           "--seed", str(seed), "--threads", str(a.threads), "--resolution", a.resolution,
           "--stats-json", str(stats), *args]
    if variance is not None:
        cmd += ["--variance-out", str(variance)]
    subprocess.run(cmd, check=True)
    data = json.loads(stats.read_text())
    frames = data["frames"] if isinstance(data, dict) and "frames" in data else data
    frame = frames[0] if isinstance(frames, list) else frames
    return float(frame["render_seconds"])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--dlrender", type=Path, default=ls.default_dlrender())
    p.add_argument("--scenes", nargs="+", default=SCENES)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--ref-spp", type=int, default=1024)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--resolution", default="128x96")
    p.add_argument("--markdown", type=Path)
    a = p.parse_args(argv)

    lines = ["| scene | estimator | MSE light | MSE MIS | time light (s) | time MIS (s) | "
             "MIS / light (efficiency) |", "|---|---|---:|---:|---:|---:|---:|"]
    with tempfile.TemporaryDirectory(prefix="mis_eff_") as tmp:
        t = Path(tmp)
        for scene_name in a.scenes:
            scene = ROOT / scene_name
            ref, ref_var = t / "ref.exr", t / "ref_var.exr"
            render(a.dlrender, scene, CONFIGS["per-light"], a.ref_spp, REF_SEED, ref, a, ref_var)
            reference = ls.read_exr(ref)
            noise = float(ls.read_exr(ref_var).mean())
            runs: dict[tuple[str, bool], list[tuple[float, float]]] = {}
            for r in range(a.repeats):
                for name, args in CONFIGS.items():
                    for mis in (False, True):
                        out = t / f"{name}_{int(mis)}_{r}.exr"
                        seconds = render(a.dlrender, scene, args + (["--mis"] if mis else []),
                                         a.spp, r + 1, out, a)
                        mse = float(((ls.read_exr(out) - reference) ** 2).mean()) - noise
                        runs.setdefault((name, mis), []).append((mse, seconds))
            for name in CONFIGS:
                cells = []
                eff = {}
                for mis in (False, True):
                    mse = statistics.mean(m for m, _ in runs[(name, mis)])
                    sec = statistics.median(s for _, s in runs[(name, mis)])
                    eff[mis] = 1.0 / (max(mse, 1e-30) * sec)
                    cells.append((mse, sec))
                ratios = [(1 / (m1 * s1)) / (1 / (m0 * s0)) for (m0, s0), (m1, s1)
                          in zip(runs[(name, False)], runs[(name, True)])]
                lines.append(f"| {Path(scene_name).stem} | {name} | {cells[0][0]:.3g} | "
                             f"{cells[1][0]:.3g} | {cells[0][1]:.3f} | {cells[1][1]:.3f} | "
                             f"{eff[True] / eff[False]:.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |")
                print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    print(text)
    if a.markdown:
        a.markdown.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
