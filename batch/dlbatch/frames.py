"""Frame ranges in the syntax OpenCue, Deadline and Nuke share: ``1-48``, ``1-48x4``, ``1,5,10-20``."""

from __future__ import annotations

import re

_RANGE = re.compile(r"^(-?\d+)(?:-(-?\d+)(?:x(\d+))?)?$")

# Bounds checked before a single frame is listed, so that a typo such as 1-1000000000 is a
# one-line refusal rather than gigabytes of list: dlrender's (kMaxFrames in
# tools/dlrender/frame_range.h, counted the same way), and each frame a 32-bit int, which is
# what dlrender's --frames reads.
MAX_FRAMES = 1_000_000
MIN_FRAME, MAX_FRAME = -(1 << 31), (1 << 31) - 1


def _cut(text: str, limit: int = 60) -> str:
    """``text`` as an error message shows it: at most ``limit`` characters."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


class FrameRangeError(ValueError):
    """A frame range that cannot be parsed; the message names the range and what is wrong."""


def parse_frames(spec: str) -> list[int]:
    """Returns the frames of ``spec`` in the order given, without duplicates.

    ``:`` is refused as ambiguous (Nuke uses it for steps, others for ranges); so is a spec of
    more than MAX_FRAMES frames (counted with repeats), or a frame outside MIN_FRAME..MAX_FRAME.
    """
    if not spec or not spec.strip():
        raise FrameRangeError("frame range is empty")
    if ":" in spec:
        raise FrameRangeError(f"frame range '{_cut(spec)}': ':' is ambiguous, write 1-10x2")
    parts: list[range] = []
    count = 0
    for part in spec.split(","):
        def bad(why: str, part: str = part) -> FrameRangeError:
            return FrameRangeError(f"frame range '{_cut(spec)}': '{_cut(part)}' {why}")

        m = _RANGE.match(part.strip())
        if not m:
            raise bad("is not N, N-M or N-MxS")
        # Python refuses int() of over 4300 digits; no frame or step needs 20.
        if any(g is not None and len(g.lstrip("-")) > 20 for g in m.groups()):
            raise bad("has a number of more than 20 digits")
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) is not None else first
        step = int(m.group(3)) if m.group(3) is not None else 1
        if last < first:
            raise bad("ends before it starts")
        if step <= 0:
            raise bad("has a step of 0")
        if not (MIN_FRAME <= first and last <= MAX_FRAME):
            raise bad(f"is outside the frames {MIN_FRAME} to {MAX_FRAME}")
        frames_of_part = range(first, last + 1, step)
        count += len(frames_of_part)  # O(1): nothing is listed yet
        if count > MAX_FRAMES:
            raise FrameRangeError(f"frame range '{_cut(spec)}' has more than {MAX_FRAMES} frames")
        parts.append(frames_of_part)
    frames: list[int] = []
    seen: set[int] = set()
    for frames_of_part in parts:
        for f in frames_of_part:
            if f not in seen:
                seen.add(f)
                frames.append(f)
    return frames


def format_frames(frames: list[int]) -> str:
    """The shortest spec in the syntax above that ``parse_frames`` turns back into ``frames``
    (same frames, same order): runs of a constant positive step become ``N-M`` or ``N-MxS``.

    dlrender's ``--frames`` reads the same syntax, so a chunk's frames travel as one argument.
    """
    if not frames:
        raise ValueError("no frames to format")
    parts: list[str] = []
    i = 0
    while i < len(frames):
        j = i + 1
        if j < len(frames) and frames[j] > frames[i]:
            step = frames[j] - frames[i]
            while j + 1 < len(frames) and frames[j + 1] - frames[j] == step:
                j += 1
            # Two frames a step apart are as short written as a list.
            if step == 1 or j - i >= 2:
                first, last = frames[i], frames[j]
                parts.append(f"{first}-{last}" if step == 1 else f"{first}-{last}x{step}")
                i = j + 1
                continue
        parts.append(str(frames[i]))
        i += 1
    return ",".join(parts)
