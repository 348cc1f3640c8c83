#!/usr/bin/env python3
"""Cost per sample of dlrender's default choice against the number of luminaires, without the
per-frame set-up (a benchmark, not a test).

dlrender's render_seconds holds the whole frame: the light tree's build (O(N log N), about 0.1 s
at 65,536 luminaires) as well as the samples. At few samples per pixel the build dominates and
the "cost per sample" grows with N for a reason that is not the choice's. This script renders
each N of the many-light series (scenes/generate_scenes.py's write_manylights_series: N ceiling
triangles of one total power, a quarter facing away) at two sample counts, --low and --high spp,
and takes the marginal cost (t_high - t_low) / (pixels x (high - low)): what one more sample
costs. The intercept, t_low minus low spp at that cost, is the frame's fixed cost (the build and
the set-up). Times are the fastest of --repeats runs of `--mode union --alpha tree` (the
default's choice beyond 32 luminaires), 128 x 128, 2 threads, reflected light only.

  .venv/bin/python bench/light_growth.py [--ns 64,1024,65536] [--low 16] [--high 128] [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scenes"))
import generate_scenes  # noqa: E402

DLRENDER = ROOT / "build" / "release" / "tools" / "dlrender"
SIZE = 128


def render_seconds(dlrender: Path, scene: Path, spp: int, work: Path, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        stats = work / "stats.json"
        subprocess.run([dlrender, scene, "--mode", "union", "--alpha", "tree", "--spp", str(spp),
                        "--resolution", f"{SIZE}x{SIZE}", "--threads", "2", "--no-emitted", "-q",
                        "-o", work / "image.exr", "--stats-json", stats], check=True)
        best = min(best, json.loads(stats.read_text())[0]["render_seconds"])
    return best


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ns", type=lambda s: [int(x) for x in s.split(",")],
                   default=[64, 256, 1024, 4096, 16384, 65536])
    p.add_argument("--low", type=int, default=16)
    p.add_argument("--high", type=int, default=128)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--dlrender", type=Path, default=DLRENDER)
    args = p.parse_args(argv)
    pixels = SIZE * SIZE
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        series = generate_scenes.write_manylights_series(work / "scenes", args.ns, resolution=(SIZE, SIZE))
        print("| N | s at low spp | s at high spp | us per sample (marginal, wall, 2 threads) | fixed s per frame |")
        print("| --- | --- | --- | --- | --- |")
        for n in args.ns:
            scene = series[n][0]
            low = render_seconds(args.dlrender, scene, args.low, work, args.repeats)
            high = render_seconds(args.dlrender, scene, args.high, work, args.repeats)
            cost = (high - low) / (pixels * (args.high - args.low))
            fixed = low - cost * pixels * args.low
            rows.append((n, cost))
            print(f"| {n} | {low:.3f} | {high:.3f} | {1e6 * cost:.3f} | {fixed:.3f} |", flush=True)
    first = rows[0][1]
    print(f"\ngrowth of the marginal cost per sample from {rows[0][0]} to {rows[-1][0]} luminaires: "
          f"{rows[-1][1] / first:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
