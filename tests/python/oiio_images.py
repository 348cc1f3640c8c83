"""Reading and writing images in the tests with OpenImageIO's Python bindings. The reader is
dlbatch's (batch/dlbatch/images.py), which dlbatch fit measures its renders with; the tests use
the same one. The writer makes files as another tool would, without dlrender's keys."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dlbatch.images import Image, ImageReadError, iter_images, read_image, read_images

__all__ = ["Image", "ImageReadError", "iter_images", "read_image", "read_images", "write_image"]


def write_image(path: Path, pixels: np.ndarray, type: str = "float", **attributes) -> None:
    """Writes `pixels` (height, width, channels) to `path` in `type` with `attributes`."""
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], pixels.shape[2], type)
    for name, value in attributes.items():
        spec.attribute(name, value)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec) and out.write_image(pixels.astype(np.float32)), \
        out.geterror()
    out.close()
