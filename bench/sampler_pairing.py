#!/usr/bin/env python3
"""Variance of dlrender's default against a baseline build's, at equal spp (a benchmark, not a
test): what a change to the sample numbers (sampler.h) buys, scene by scene.

For each scene and spp, renders --seeds seed pairs with each binary (128 x 128, reflected light
only, 2 threads) and estimates each binary's per-pixel variance from the pairs: the mean over
pixels and channels of (a - b)^2 / 2 for two renders a, b of different seeds, which needs no
reference image. Reports each pair's ratio new / baseline (below 1: the new numbers are quieter)
and the range over the pairs.

  git worktree add --detach /tmp/base <commit> && (cd /tmp/base && cmake --preset release &&
      cmake --build --preset release --target dlrender)
  .venv/bin/python bench/sampler_pairing.py --baseline /tmp/base/build/release/tools/dlrender \\
      [--scenes sunroom,cornell2] [--spp 4,16,64] [--pairs 2] [--markdown out.md]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

ROOT = Path(__file__).resolve().parent.parent
DLRENDER = ROOT / "build" / "release" / "tools" / "dlrender"
SCENES = ["sunroom", "figure10", "cornell2", "cornell-box", "spheres", "cornell32", "glossy"]


def render(binary: Path, scene: str, spp: int, seed: int, out: Path) -> np.ndarray:
    subprocess.run([binary, ROOT / "scenes" / f"{scene}.json", "--spp", str(spp), "--resolution",
                    "128x128", "--threads", "2", "--no-emitted", "--seed", str(seed), "-q", "-o", out],
                   check=True)
    image = oiio.ImageInput.open(str(out))
    pixels = image.read_image("float")[..., :3]
    image.close()
    return pixels


def variances(binary: Path, scene: str, spp: int, pairs: int, work: Path) -> list[float]:
    result = []
    for p in range(pairs):
        a = render(binary, scene, spp, 2 * p + 1, work / "a.exr")
        b = render(binary, scene, spp, 2 * p + 2, work / "b.exr")
        result.append(float(np.mean((a - b) ** 2) / 2))
    return result


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--baseline", type=Path, required=True, help="the other build's dlrender")
    p.add_argument("--dlrender", type=Path, default=DLRENDER)
    p.add_argument("--scenes", type=lambda s: s.split(","), default=SCENES)
    p.add_argument("--spp", type=lambda s: [int(x) for x in s.split(",")], default=[4, 16, 64])
    p.add_argument("--pairs", type=int, default=2, help="seed pairs per configuration")
    p.add_argument("--markdown", type=Path, help="also write the table here")
    args = p.parse_args(argv)
    rows = ["| scene | spp | baseline variance | new variance | new / baseline |",
            "| --- | --- | --- | --- | --- |"]
    with tempfile.TemporaryDirectory() as tmp:
        for scene in args.scenes:
            for spp in args.spp:
                base = variances(args.baseline, scene, spp, args.pairs, Path(tmp))
                new = variances(args.dlrender, scene, spp, args.pairs, Path(tmp))
                ratios = [n / b for n, b in zip(new, base)]
                row = (f"| {scene} | {spp} | {min(base):.3g}-{max(base):.3g} | {min(new):.3g}-{max(new):.3g}"
                       f" | {min(ratios):.2f}-{max(ratios):.2f} |")
                rows.append(row)
                print(row, flush=True)
    if args.markdown:
        args.markdown.write_text("\n".join(rows) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
