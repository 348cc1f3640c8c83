"""Image errors against a ground truth. Per frame, OpenImageIO reads the ground truth, its
variance image and every render of that frame (dlbatch.images: each image's pixels once, one
render in memory beside the ground truth), and numpy measures each render:

* MSE: the mean over pixels and channels of (img - ref)^2;
* relMSE: the mean over pixels and channels of (img - ref)^2 / (ref^2 + 0.01), the relative MSE
  of rendering papers: an error counts relative to the brightness it is seen against, and the
  0.01 keeps black pixels from dominating;
* median error: the median over pixels of the squared error of the luminance (Rec. 709
  weights: the renders' primaries). The means are dominated by the few pixels of the largest
  error (edges and luminaires seen directly, whose noise is the camera's jitter, the same for
  every alpha); the median is what the typical pixel does.

The ground truth's own noise adds to each figure alike for both methods (it is independent of
the renders). What it adds is measured from its variance image (the variance of the mean, per
channel): its mean, its mean over ref^2 + 0.01, and the median of the luminance's variance with
the channels taken as fully correlated (an upper bound; a per-light render's channels nearly
are).
"""

from __future__ import annotations

from contextlib import closing
from dataclasses import dataclass

import numpy as np

from dlbatch.images import Image, ImageReadError, iter_images

# relMSE's offset: (img - ref)^2 / (ref^2 + RELMSE_EPSILON).
RELMSE_EPSILON = 0.01
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 / sRGB primaries


class ImageCompareError(RuntimeError):
    """The images could not be read or do not match; the message says which and why."""


@dataclass(frozen=True)
class Errors:
    """One image's errors against the ground truth."""

    mse: float
    relmse: float
    median_error: float  # median over pixels of the luminance's squared error


@dataclass(frozen=True)
class FrameErrors:
    """One frame's figures."""

    truth_noise: Errors | None  # what the ground truth's variance adds to each, if given
    renders: list[Errors]  # of each render against the ground truth, in the order given


def luminance(pixels: np.ndarray) -> np.ndarray:
    """[height, width] luminance of [height, width, channels] linear RGB; an image of fewer
    than 3 channels: their mean."""
    if pixels.shape[2] >= 3:
        return pixels[:, :, :3] @ LUMINANCE
    return pixels.mean(axis=2)


def errors(image: np.ndarray, truth: np.ndarray) -> Errors:
    squared = (image - truth) ** 2
    return Errors(mse=float(squared.mean()),
                  relmse=float((squared / (truth ** 2 + RELMSE_EPSILON)).mean()),
                  median_error=float(np.median((luminance(image) - luminance(truth)) ** 2)))


def truth_noise(variance: np.ndarray, truth: np.ndarray) -> Errors:
    """The ground truth's expected contribution to each figure, from its variance image."""
    spread = np.sqrt(np.maximum(variance, 0.0))
    return Errors(mse=float(variance.mean()),
                  relmse=float((variance / (truth ** 2 + RELMSE_EPSILON)).mean()),
                  median_error=float(np.median(luminance(spread) ** 2)))


def _check(image: Image, truth: Image) -> None:
    if image.pixels.shape != truth.pixels.shape:
        raise ImageCompareError(
            f"{image.path} is {image.width}x{image.height} with {image.channels} channels, its "
            f"ground truth {truth.path} {truth.width}x{truth.height} with {truth.channels}")
    if not np.isfinite(image.pixels).all():
        raise ImageCompareError(f"{image.path} has NaN or infinite pixels")


def compare_frame(truth: str, renders: list[str], variance: str | None = None) -> FrameErrors:
    """The errors of each of ``renders`` against ``truth`` and, if ``variance`` is given,
    what the ground truth's noise adds to them; one image in memory beside the ground
    truth."""
    paths = [truth, *([variance] if variance is not None else []), *renders]
    noise = None
    measured = []
    try:
        with closing(iter_images(paths, metadata=False)) as images:
            reference = next(images)
            _check(reference, reference)
            if variance is not None:
                image = next(images)
                _check(image, reference)
                noise = truth_noise(image.pixels, reference.pixels)
            for image in images:
                _check(image, reference)
                measured.append(errors(image.pixels, reference.pixels))
    except ImageReadError as e:
        raise ImageCompareError(str(e)) from None
    return FrameErrors(truth_noise=noise, renders=measured)
