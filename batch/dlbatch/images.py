"""Reading images with OpenImageIO's oiiotool (the environment has no OIIO bindings): size,
metadata and pixels of several images from one ``oiiotool [--info -v] --dumpdata`` run, parsed
into numpy as the text arrives, one image at a time.

Why text: of what this oiiotool (2.4) writes, --dumpdata is the one numpy reads without another
library or a hand-written file parser. Its FITS writer puts a row of zeros before the rows
(stored bottom-up) and reads its own channels back as "Y, unknown, unknown"; it has no PFM
writer; a float TIFF needs a TIFF parser (Pillow reads no RGB float TIFF). --dumpdata prints
float pixels with 9 decimals, so values above about 0.01 keep float32's precision and smaller
ones are exact to 1e-9: right for error statistics, not for bitwise comparisons (use
``oiiotool --diff`` for those). Integer images print their codes, scaled here to [0, 1].

Measured on 11 EXRs of 256x192 (2 cores): 1.1 s of oiiotool and 0.6 s of parsing, against
3.2 s for a regular expression per pixel line.
"""

from __future__ import annotations

import re
import subprocess
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np


class ImageReadError(RuntimeError):
    """oiiotool could not read the images, or printed what this reader does not understand;
    the message has oiiotool's words."""


@dataclass
class Image:
    path: Path
    width: int
    height: int
    channels: int
    type: str  # "float", "half", "uint8", "uint16"
    format: str  # "openexr", "png", "jpeg", "tiff"
    meta: dict  # with metadata=True: oiiotool --info -v's "name: value" lines
    pixels: np.ndarray  # float64 [height, width, channels]; integer formats scaled to [0, 1]


_HEADER = re.compile(r"^(\S.*?)\s*:\s+(\d+) x\s+(\d+), (\d+) channel, (\w+) (\w+)")
_PIXEL = "    Pixel ("
_COORDINATES = re.compile(r"^\s+Pixel \((\d+), (\d+)\):")
_SCALE = {"uint8": 255.0, "uint16": 65535.0}


def _metadata_value(text: str):
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return text[1:-1]
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return text


class _Section:
    """One image's lines as oiiotool prints them: the header, metadata, then one line per pixel
    in scanline order, "    Pixel (x, y): v v v" (integer images add "(normalized values)")."""

    def __init__(self, path: str, header: re.Match):
        self.path = path
        self.width, self.height, self.channels = int(header[2]), int(header[3]), int(header[4])
        self.type, self.format = header[5], header[6]
        self.meta: dict = {}
        self.values: list[str] = []
        self.first = self.last = ""

    def add(self, line: str) -> None:
        if line.startswith(_PIXEL):
            if not self.first:
                self.first = line
            self.last = line
            self.values.append(line.partition("):")[2].partition("(")[0])
        else:
            key, sep, value = line.strip().partition(": ")
            if sep:
                self.meta[key] = _metadata_value(value.strip())

    def _at(self, line: str) -> tuple[int, int] | None:
        m = _COORDINATES.match(line)
        return (int(m[1]), int(m[2])) if m else None

    def image(self) -> Image:
        w, h, c = self.width, self.height, self.channels
        if len(self.values) != w * h:
            raise ImageReadError(f"{self.path}: oiiotool dumped {len(self.values)} of {w}x{h} "
                                 f"pixels")
        if self._at(self.first) != (0, 0) or self._at(self.last) != (w - 1, h - 1):
            raise ImageReadError(f"{self.path}: pixels not dumped in scanline order from (0, 0): "
                                 f"{self.first.strip()!r} ... {self.last.strip()!r}")
        try:
            pixels = np.array(" ".join(self.values).split(), dtype=np.float64)
        except ValueError as e:
            raise ImageReadError(f"{self.path}: unreadable pixel values: {e}") from None
        if pixels.size != w * h * c:
            raise ImageReadError(f"{self.path}: {pixels.size} values for {w}x{h} pixels of "
                                 f"{c} channels")
        pixels = pixels.reshape(h, w, c)
        pixels /= _SCALE.get(self.type, 1.0)
        return Image(Path(self.path), w, h, c, self.type, self.format, self.meta, pixels)


def iter_images(paths: list[str | Path], metadata: bool = True, oiiotool: str = "oiiotool",
                timeout: float = 600) -> Iterator[Image]:
    """The images at ``paths``, in that order, from one oiiotool run; each is yielded as soon
    as oiiotool has printed it, so the text of one image at a time is held. Without
    ``metadata`` the images' ``meta`` is empty and oiiotool prints less."""
    paths = [str(p) for p in paths]
    command = [oiiotool, *(["--info", "-v"] if metadata else []), "--dumpdata", *paths]
    with tempfile.TemporaryFile(mode="w+", errors="replace") as stderr:
        try:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                       stderr=stderr, text=True, errors="replace")
        except OSError as e:
            raise ImageReadError(f"cannot run {oiiotool}: {e}") from None
        timed_out = threading.Event()

        def kill() -> None:
            timed_out.set()
            process.kill()

        timer = threading.Timer(timeout, kill)
        timer.start()
        try:
            section: _Section | None = None
            count = 0  # images begun
            for line in process.stdout:
                line = line.rstrip("\n")
                if header := _HEADER.match(line):
                    if count == len(paths) or header[1] != paths[count]:
                        raise ImageReadError(f"oiiotool printed an image not asked for, or out "
                                             f"of order: {line!r}")
                    if section is not None:
                        yield section.image()
                    section = _Section(paths[count], header)
                    count += 1
                elif section is not None and line.startswith(" "):
                    section.add(line)
            status = process.wait()
            if timed_out.is_set():
                raise ImageReadError(f"oiiotool took more than {timeout:g} s to read {len(paths)} "
                                     f"images ({paths[0]}, ...)")
            if status != 0:
                stderr.seek(0)
                lines = [line.strip() for line in stderr.read().splitlines() if line.strip()]
                words = next((line for line in lines if "ERROR" in line), " ".join(lines))
                raise ImageReadError(f"oiiotool cannot read the images: "
                                     f"{words or f'exit status {status}'}")
            if section is None or count != len(paths):
                raise ImageReadError(f"oiiotool printed {count} of {len(paths)} images")
            yield section.image()
        finally:
            timer.cancel()
            if process.poll() is None:  # the caller stopped early, or an error
                process.kill()
            process.stdout.close()
            process.wait()


def read_images(*paths: str | Path, metadata: bool = True) -> list[Image]:
    """Reads images with one oiiotool run."""
    return list(iter_images(list(paths), metadata=metadata))


def read_image(path: str | Path) -> Image:
    return read_images(path)[0]
