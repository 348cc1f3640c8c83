#!/usr/bin/env python3
"""Samples per second of dlrender's default against the fused Embree loop (a benchmark, not a
test).

For each scene, in turn and --repeat times (so that the machine's drift reaches both alike):
bench/ray_rate (one camera ray, a uniformly chosen luminaire, its cheapest density and one
shadow ray per sample, no shading, no accumulation: what Embree alone costs) and dlrender with
its defaults at the same size, spp and 2 threads, timed by its own --stats-json render_seconds
(scene loading and the image write excluded, as ray_rate excludes the BVH build). Reports the
fastest of the repeats of each, samples per second, and their ratio dlrender / ray_rate.

  .venv/bin/python bench/sample_rate.py [scenes ...] [--spp 16] [--repeat 5] [-o out.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUILD = ROOT / "build" / "release"
SCENES = ["cornell2", "cornell32", "spheres", "sunroom"]


def ray_rate(scene: Path, spp: int, work: Path) -> float:
    out = work / "ray_rate.json"
    subprocess.run([BUILD / "bench" / "ray_rate", scene, "--spp", str(spp), "--repeat", "1",
                    "--json", out], check=True, capture_output=True)
    record = json.loads(out.read_text())
    run = next(r for r in record["runs"] if r["threads"] == 2)
    return record["width"] * record["height"] * spp / run["seconds"]


def dlrender(scene: Path, spp: int, work: Path) -> tuple[float, dict]:
    stats = work / "stats.json"
    subprocess.run([BUILD / "tools" / "dlrender", scene, "--spp", str(spp), "--threads", "2",
                    "-o", work / "image.exr", "-q", "--stats-json", stats],
                   check=True, capture_output=True)
    frame = json.loads(stats.read_text())[0]
    return frame["width"] * frame["height"] * spp / frame["render_seconds"], frame


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scenes", nargs="*", default=[str(ROOT / "scenes" / f"{s}.json") for s in SCENES])
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("-o", "--output", type=Path)
    args = p.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for scene in map(Path, args.scenes):
            fused, ours, frame = [], [], {}
            for _ in range(args.repeat):
                fused.append(ray_rate(scene, args.spp, work))
                rate, frame = dlrender(scene, args.spp, work)
                ours.append(rate)
            row = {"scene": scene.stem, "width": frame["width"], "height": frame["height"],
                   "spp": args.spp, "mode": frame["mode"], "alpha": frame["alpha"],
                   "shadow_rays_per_sample": frame["shadow_rays"] / (frame["width"] * frame["height"] * args.spp),
                   "fused_samples_per_second": max(fused), "dlrender_samples_per_second": max(ours),
                   "fused_runs": fused, "dlrender_runs": ours}
            row["ratio"] = row["dlrender_samples_per_second"] / row["fused_samples_per_second"]
            rows.append(row)
            print(f"{scene.stem:10s} {frame['width']}x{frame['height']} {args.spp} spp: fused Embree loop "
                  f"{row['fused_samples_per_second'] / 1e6:.2f} M samples/s, dlrender default "
                  f"({frame['mode']}, {frame['alpha']}, {row['shadow_rays_per_sample']:.2f} shadow rays "
                  f"per sample) {row['dlrender_samples_per_second'] / 1e6:.2f} M samples/s: "
                  f"{row['ratio']:.2f}", flush=True)
    if args.output:
        args.output.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
