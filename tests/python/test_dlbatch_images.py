"""dlbatch.images and dlbatch.image_compare: images read through OpenImageIO's Python bindings,
pixels exact (float EXR) or scaled to [0, 1] (8-bit PNG), every pixel decoded or an error naming
the file; the errors of a render against a ground truth on images whose errors are known."""

from __future__ import annotations

import numpy as np
import pytest

from dlbatch.image_compare import ImageCompareError, compare_frame
from dlbatch.images import ImageReadError, read_image, read_images
from oiio_images import write_image as write


def test_float_pixels_and_metadata_exact(tmp_path):
    rng = np.random.default_rng(1)
    pixels = rng.random((5, 7, 3)).astype(np.float32) * 1e-3  # small values: no rounding
    write(tmp_path / "a.exr", pixels, **{"dl:spp": 3, "dl:seed": "7", "dl:frame": 2.5})
    image = read_image(tmp_path / "a.exr")
    assert (image.width, image.height, image.channels) == (7, 5, 3)
    assert (image.format, image.type) == ("openexr", "float")
    assert image.pixels.dtype == np.float64 and np.array_equal(image.pixels, pixels)
    assert (image.meta["dl:spp"], image.meta["dl:seed"], image.meta["dl:frame"]) == (3, "7", 2.5)
    assert image.meta["channel list"] == "R, G, B"
    assert read_image(tmp_path / "a.exr", metadata=False).meta == {}


def test_integer_pixels_scaled(tmp_path):
    codes = np.array([[[0, 51, 255]]], dtype=np.float32) / 255.0
    write(tmp_path / "a.png", codes, type="uint8")
    image = read_image(tmp_path / "a.png")
    assert (image.format, image.type) == ("png", "uint8")
    assert image.pixels[0, 0].tolist() == pytest.approx([0.0, 0.2, 1.0], abs=1e-7)


def test_unreadable_images_name_the_file(tmp_path):
    write(tmp_path / "a.exr", np.ones((64, 64, 3)))
    data = (tmp_path / "a.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) // 2])
    (tmp_path / "notes.txt").write_text("not an image\n")
    for name in ("cut.exr", "notes.txt", "missing.exr"):
        with pytest.raises(ImageReadError, match=rf"^{tmp_path / name}: \S"):
            read_images(tmp_path / "a.exr", tmp_path / name)


def test_compare_frame(tmp_path):
    truth = np.full((4, 4, 3), 0.5)
    render = truth.copy()
    render[0, 0] = [1.5, 0.5, 0.5]  # one channel of one pixel off by 1
    variance = np.full((4, 4, 3), 0.01)
    write(tmp_path / "truth.exr", truth)
    write(tmp_path / "render.exr", render)
    write(tmp_path / "variance.exr", variance)
    errors = compare_frame(str(tmp_path / "truth.exr"), [str(tmp_path / "render.exr")],
                           variance=str(tmp_path / "variance.exr"))
    (measured,) = errors.renders
    assert measured.mse == pytest.approx(1 / 48)
    assert measured.relmse == pytest.approx(1 / 48 / (0.25 + 0.01))
    assert measured.median_error == 0.0  # 15 of 16 pixels exact
    assert errors.truth_noise.mse == pytest.approx(0.01)
    write(tmp_path / "small.exr", np.ones((2, 2, 3)))
    with pytest.raises(ImageCompareError, match=r"small\.exr is 2x2 with 3 channels"):
        compare_frame(str(tmp_path / "truth.exr"), [str(tmp_path / "small.exr")])
    with pytest.raises(ImageCompareError, match=r"missing\.exr"):
        compare_frame(str(tmp_path / "truth.exr"), [str(tmp_path / "missing.exr")])
