"""dlbatch: renders libdirectlight frame ranges on a Dask cluster (``dlbatch render``) and fits
the ``fitted`` alpha strategy to a scene, validated (``dlbatch fit``)."""

from dlbatch.frames import FrameRangeError, format_frames, parse_frames

__all__ = ["FrameRangeError", "format_frames", "parse_frames"]
