"""Image errors against a ground truth, measured by OpenImageIO's oiiotool (the environment has
no OIIO bindings): one oiiotool run per frame compares the ground truth with every render of
that frame and takes the mean of the ground truth's variance image.

``oiiotool A B --diff`` prints the mean absolute error and the RMS error over every pixel and
channel, with 6 significant digits (``--printstats`` prints fixed 6 decimals, too coarse for
small errors), and does not pop its images, so one ground truth serves a chain of diffs. The
mean of a non-negative image is its mean absolute difference from itself times 0.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass

_SECTION = re.compile(r'^Computing diff of "(.*)" vs "(.*)"$', re.M)
_MEAN = re.compile(r"^\s*Mean error = (\S+)$", re.M)
_RMS = re.compile(r"^\s*RMS error = (\S+)$", re.M)


class ImageCompareError(RuntimeError):
    """oiiotool could not read or compare the images; the message has its words."""


@dataclass(frozen=True)
class FrameErrors:
    """One frame's figures, means over every pixel and channel."""

    variance_mean: float | None  # the ground truth's variance image, if one was given
    mse: list[float]  # of each render against the ground truth, in the order given


def _diffs(output: str) -> list[tuple[str, str, float, float]]:
    """(first, second, mean absolute error, RMS error) of each --diff in oiiotool's output;
    identical images print PASS and no figures: 0 and 0."""
    starts = list(_SECTION.finditer(output))
    diffs = []
    for n, m in enumerate(starts):
        body = output[m.end(): starts[n + 1].start() if n + 1 < len(starts) else len(output)]
        mean, rms = _MEAN.search(body), _RMS.search(body)
        if (mean is None) != (rms is None) or (mean is None and "PASS" not in body):
            raise ImageCompareError(f"unexpected oiiotool --diff output: {body.strip()!r}")
        diffs.append((m.group(1), m.group(2), float(mean.group(1)) if mean else 0.0,
                      float(rms.group(1)) if rms else 0.0))
    return diffs


def compare_frame(truth: str, renders: list[str], variance: str | None = None,
                  oiiotool: str = "oiiotool", timeout: float = 600) -> FrameErrors:
    """The MSE of each of ``renders`` against ``truth`` (mean over pixels and channels of the
    squared difference) and the mean of ``variance``, from one oiiotool run."""
    command = [oiiotool, "--fail", "0", "--warn", "0"]  # every difference prints its figures
    if variance is not None:
        command += [variance, "--dup", "--mulc", "0", "--diff", "--pop", "--pop"]
    command.append(truth)
    for render in renders:
        command += [render, "--diff", "--pop"]
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise ImageCompareError(f"cannot run {oiiotool}: {e}") from None
    # --diff exits 1 when the images differ; a read error exits 1 too, with "ERROR" on stderr.
    if result.returncode not in (0, 1) or "ERROR" in result.stderr:
        words = next((line for line in result.stderr.splitlines() if "ERROR" in line),
                     result.stderr.strip() or f"exit status {result.returncode}")
        raise ImageCompareError(f"oiiotool: {words}")
    diffs = _diffs(result.stdout)
    expected = (1 if variance is not None else 0) + len(renders)
    if len(diffs) != expected:
        raise ImageCompareError(f"oiiotool printed {len(diffs)} of {expected} diffs of {truth}: "
                                f"{result.stdout.strip()!r}")
    variance_mean = None
    if variance is not None:
        _, _, variance_mean, _ = diffs.pop(0)
    return FrameErrors(variance_mean=variance_mean, mse=[rms * rms for *_, rms in diffs])
