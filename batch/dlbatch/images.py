"""Reading images with OpenImageIO's Python bindings (the ``OpenImageIO`` package): size,
metadata and every pixel of an image, as numpy. The same library dlrender writes its images
with, so every format dlrender writes reads back, float pixels exactly (no text in between).

Pixels come back as float64 [height, width, channels]; OpenImageIO converts integer formats
(PNG, JPEG, 8- and 16-bit TIFF) to [0, 1] as it reads them. A file that does not decode whole
(cut short, corrupt) is an ImageReadError naming the file and OpenImageIO's reason.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dlbatch.chunk import first_error_line


class ImageReadError(RuntimeError):
    """OpenImageIO could not read an image whole; the message names the file and has
    OpenImageIO's words."""


@dataclass
class Image:
    path: Path
    width: int
    height: int
    channels: int
    type: str  # the pixel type in the file: "float", "half", "uint8", "uint16"
    format: str  # OpenImageIO's name of the file format: "openexr", "png", "jpeg", "tiff"
    # With metadata=True: the file's attributes by OpenImageIO's names (EXR's typed attributes
    # keep their types; PNG text chunks and TIFF/JPEG descriptions are strings), and
    # "channel list", the channel names as "R, G, B".
    meta: dict
    pixels: np.ndarray  # float64 [height, width, channels]; integer formats scaled to [0, 1]


def attributes(spec: Any) -> dict[str, Any]:
    """An OpenImageIO ImageSpec's attributes, name -> value."""
    return {attribute.name: attribute.value for attribute in spec.extra_attribs}


def read_image(path: str | Path, metadata: bool = True) -> Image:
    """The image at ``path``, every pixel decoded."""
    import OpenImageIO as oiio

    name = str(path)
    image_input = oiio.ImageInput.open(name)
    if image_input is None:
        why = first_error_line(oiio.geterror()) or "OpenImageIO cannot open it"
        raise ImageReadError(f"{name}: {why}")
    try:
        spec = image_input.spec()
        pixels = image_input.read_image(0, 0, 0, spec.nchannels, "float")
        # A decoder may return what it got before an error, so the error decides.
        error = first_error_line(image_input.geterror())
        if pixels is None or error:
            raise ImageReadError(f"{name}: {error or 'OpenImageIO read no pixels'}")
        format_name = image_input.format_name()
    finally:
        image_input.close()
    pixels = np.asarray(pixels, dtype=np.float64).reshape(spec.height, spec.width,
                                                          spec.nchannels)
    meta: dict = {}
    if metadata:
        meta = attributes(spec)
        meta["channel list"] = ", ".join(spec.channelnames)
    return Image(Path(name), spec.width, spec.height, spec.nchannels, str(spec.format),
                 format_name, meta, pixels)


def iter_images(paths: list[str | Path], metadata: bool = True) -> Iterator[Image]:
    """The images at ``paths``, in that order, one at a time (one image in memory)."""
    for path in paths:
        yield read_image(path, metadata=metadata)


def read_images(*paths: str | Path, metadata: bool = True) -> list[Image]:
    return list(iter_images(list(paths), metadata=metadata))
