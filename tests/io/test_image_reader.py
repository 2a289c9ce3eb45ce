"""Tests of vdanim.io.image: sketches read as a viewer shows them, and every bad image (a zero
size, a truncated file, a decompression-bomb header, a text file named .png) refused up front
with a clear InputError."""

from __future__ import annotations

import os
import struct
import tracemalloc
import zlib

import numpy as np
import pytest
from PIL import Image, ImageOps

from _audit import opened_files
from vdanim.errors import InputError
from vdanim.io import image as vimage
from vdanim.io.image import (
    check_image,
    image_size,
    read_header,
    read_image,
    to_uint8,
)
from vdanim.render.video import read_png


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def png_with_header(w: int, h: int, idat: bytes = zlib.compress(b"\0" * 16)) -> bytes:
    """A PNG whose IHDR says w × h (8-bit RGB), with whatever image data ``idat`` holds."""
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat)
            + _chunk(b"IEND", b""))


def noise(h: int, w: int, c: int = 3, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (h, w, c), dtype=np.uint8)


# -- sizes and orientation -------------------------------------------------------------------
def test_image_size_reads_png_and_jpeg_headers(tmp_path):
    Image.new("RGB", (123, 45)).save(tmp_path / "a.jpg", quality=80)
    Image.new("RGB", (67, 89)).save(tmp_path / "b.png")
    assert image_size(tmp_path / "a.jpg") == (123, 45)
    assert image_size(tmp_path / "b.png") == (67, 89)
    exif = Image.Exif()
    exif[0x0112] = 6   # rotate 90° clockwise to display
    Image.new("RGB", (123, 45)).save(tmp_path / "turned.jpg", exif=exif)
    Image.new("RGB", (123, 45)).save(tmp_path / "turned.png", exif=exif)
    for name in ("turned.jpg", "turned.png"):
        assert image_size(tmp_path / name) == (45, 123)
        assert read_header(tmp_path / name).orientation == 6
        assert read_image(tmp_path / name).shape == (123, 45, 3)
        assert check_image(tmp_path / name) == (45, 123)
    (tmp_path / "c.png").write_bytes(b"not an image")
    with pytest.raises(InputError, match="not a PNG or JPEG"):
        image_size(tmp_path / "c.png")


def test_image_size_decodes_nothing(tmp_path, monkeypatch):
    Image.fromarray(noise(30, 40)).save(tmp_path / "a.png")
    monkeypatch.setattr(vimage.Image, "open", lambda *a, **k: pytest.fail("decoded"))
    assert image_size(tmp_path / "a.png") == (40, 30)


@pytest.mark.parametrize("orientation", range(1, 9))
@pytest.mark.parametrize("fmt", ["JPEG", "PNG"])
def test_every_exif_orientation_is_shown_as_pillow_shows_it(tmp_path, orientation, fmt):
    exif = Image.Exif()
    exif[0x0112] = orientation
    path = tmp_path / f"o.{fmt.lower()}"
    Image.fromarray(noise(30, 50)).save(path, format=fmt, exif=exif, **(
        {"quality": 95} if fmt == "JPEG" else {}))
    with Image.open(path) as im:
        expected = np.asarray(ImageOps.exif_transpose(im).convert("RGB"))
    got = read_image(path)
    np.testing.assert_array_equal(got, expected)
    assert image_size(path) == (got.shape[1], got.shape[0])


# -- refused up front ------------------------------------------------------------------------
@pytest.mark.parametrize("w, h, match", [
    (0, 480, r"the PNG header says 0×480 pixels; an image needs a width and a height of at "
             r"least 1"),
    (640, 0, r"says 640×0 pixels"),
    (100_000, 100_000, r"100000×100000 = 10000\.0 megapixels, more than the limit of 50 MP"),
    (4_294_967_295, 480, r"4294967295×480 = 2061584\.3 megapixels, more than the limit"),
    (20_000, 20_000, r"20000×20000 = 400\.0 megapixels"),
])
def test_bad_sizes_are_refused_from_the_header_without_decoding(tmp_path, monkeypatch, w, h,
                                                                  match):
    p = tmp_path / "bomb.png"
    p.write_bytes(png_with_header(w, h))
    monkeypatch.setattr(vimage.Image, "open", lambda *a, **k: pytest.fail("decoded"))
    for fn in (image_size, read_image, check_image):
        tracemalloc.start()
        try:
            with pytest.raises(InputError, match=match) as info:
                fn(p)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 1_000_000                       # nothing the size of the image
        assert str(info.value).startswith(f"{p}: ")


def test_a_jpeg_bomb_header_is_refused_too(tmp_path):
    Image.fromarray(noise(16, 16)).save(tmp_path / "a.jpg")
    data = bytearray((tmp_path / "a.jpg").read_bytes())
    sof = data.find(b"\xff\xc0")
    data[sof + 5:sof + 9] = struct.pack(">HH", 60000, 60000)   # height, width
    (tmp_path / "bomb.jpg").write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"60000×60000 = 3600\.0 megapixels"):
        read_image(tmp_path / "bomb.jpg")


def test_pillows_own_bomb_check_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr(vimage, "MAX_IMAGE_PIXELS", 10**9)   # let Pillow's check fire first
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 1000)
    Image.fromarray(noise(100, 100)).save(tmp_path / "error.png")    # > 2× Pillow's limit
    Image.fromarray(noise(40, 40)).save(tmp_path / "warning.png")    # > Pillow's limit
    for name in ("error.png", "warning.png"):
        with pytest.raises(InputError, match=r"more pixels than Pillow allows \(0\.001 "
                                             r"megapixels: a decompression bomb\?\)"):
            read_image(tmp_path / name)


def test_truncated_and_damaged_files_are_refused(tmp_path):
    Image.fromarray(noise(64, 64)).save(tmp_path / "full.png")
    Image.fromarray(noise(64, 64)).save(tmp_path / "full.jpg", quality=90)
    png = (tmp_path / "full.png").read_bytes()
    jpg = (tmp_path / "full.jpg").read_bytes()
    cases = [
        (png[: len(png) // 2], "a damaged or truncated PNG"),        # cut inside IDAT
        (png[:40], "a damaged or truncated PNG \\(no image data\\)"),
        (png[:20], "the image header is cut short"),
        (jpg[: len(jpg) // 2], "a damaged or truncated JPEG"),
        (jpg[:30], "cut short|damaged or truncated JPEG"),
        (png_with_header(3, 2, idat=b"not zlib data"), "a damaged or truncated PNG"),
        (b"\x89PNG\r\n\x1a\n" + _chunk(b"IEND", b""), "first chunk is not IHDR"),
        (b"", "not a PNG or JPEG"),
    ]
    for data, match in cases:
        p = tmp_path / "bad.png"
        p.write_bytes(data)
        with pytest.raises(InputError, match=match) as info:
            check_image(p)
        assert str(info.value).count(str(p)) == 1


def test_a_text_file_named_png_and_files_that_are_not_files(tmp_path):
    (tmp_path / "notes.png").write_text("these are my notes, not a sketch\n")
    with pytest.raises(InputError, match=r"notes.png: not a PNG or JPEG image .*save the "
                                         r"sketch as PNG or JPEG"):
        check_image(tmp_path / "notes.png")
    os.mkfifo(tmp_path / "pipe.png")
    (tmp_path / "dir.png").mkdir()
    with opened_files() as log:
        with pytest.raises(InputError, match="pipe.png: is a device, FIFO or socket"):
            read_image(tmp_path / "pipe.png")
        with pytest.raises(InputError, match="dir.png: is a folder"):
            image_size(tmp_path / "dir.png")
        with pytest.raises(InputError, match="gone.png: no such file"):
            read_image(tmp_path / "gone.png")
    assert log == []
    # the format comes from the content, not the name; only the file itself is opened
    Image.fromarray(noise(5, 7)).save(tmp_path / "really_a_jpeg.png", format="JPEG")
    with opened_files() as log:
        assert read_image(tmp_path / "really_a_jpeg.png").shape == (5, 7, 3)
    assert log == [(tmp_path / "really_a_jpeg.png").resolve()]


# -- modes -----------------------------------------------------------------------------------
def test_a_16_bit_greyscale_sketch_is_scaled_not_clipped(tmp_path):
    v = np.linspace(0, 65535, 512).round().astype(np.uint16)
    grad = np.tile(v, (4, 1))                                  # a left-to-right gradient
    Image.fromarray(grad).save(tmp_path / "g16.png")
    with Image.open(tmp_path / "g16.png") as im:
        assert im.mode in ("I;16", "I")                        # a real 16-bit PNG
    img = read_image(tmp_path / "g16.png")
    assert img.dtype == np.uint8 and img.shape == (4, 512, 3)
    expected = np.rint(v / 257.0).astype(np.uint8)             # 65535 → 255; no ties exist
    np.testing.assert_array_equal(img[2, :, 0], expected)
    np.testing.assert_array_equal(img[..., 0], img[..., 2])
    assert img.min() == 0 and img.max() == 255 and len(np.unique(img)) == 256
    assert (img == 255).mean() < 0.01                          # not blank white


def test_modes_convert_as_a_viewer_shows_them(tmp_path):
    g = noise(6, 8, 1, seed=1)[:, :, 0]
    a = noise(6, 8, 1, seed=2)[:, :, 0]
    Image.fromarray(np.dstack([g, a]), "LA").save(tmp_path / "la.png")
    over = (g.astype(int) * a + 255 * (255 - a.astype(int)) + 127) // 255
    np.testing.assert_array_equal(read_image(tmp_path / "la.png")[..., 1], over)
    np.testing.assert_array_equal(read_image(tmp_path / "la.png", alpha=True)[..., 3], a)

    rgba = noise(6, 8, 4, seed=3)
    Image.fromarray(rgba, "RGBA").save(tmp_path / "rgba.png")
    over = (rgba[..., :3].astype(int) * rgba[..., 3:] + 255 * (255 - rgba[..., 3:].astype(int))
            + 127) // 255
    np.testing.assert_array_equal(read_image(tmp_path / "rgba.png"), over)
    np.testing.assert_array_equal(read_image(tmp_path / "rgba.png", alpha=True), rgba)

    pal = Image.fromarray(np.arange(48, dtype=np.uint8).reshape(6, 8) % 4, "P")
    pal.putpalette([255, 0, 0, 0, 255, 0, 0, 0, 255, 9, 9, 9] + [0] * 756)
    pal.save(tmp_path / "p.png", transparency=3)
    img = read_image(tmp_path / "p.png")
    idx = np.arange(48).reshape(6, 8) % 4
    np.testing.assert_array_equal(img[idx == 0], [[255, 0, 0]] * int((idx == 0).sum()))
    np.testing.assert_array_equal(img[idx == 3], [[255, 255, 255]] * int((idx == 3).sum()))

    bits = np.arange(48).reshape(6, 8) % 3 == 0
    Image.fromarray(bits).save(tmp_path / "one.png")
    with Image.open(tmp_path / "one.png") as im:
        assert im.mode == "1"
    np.testing.assert_array_equal(read_image(tmp_path / "one.png")[..., 0], bits * 255)

    Image.new("CMYK", (8, 6), (10, 200, 30, 40)).save(tmp_path / "cmyk.jpg")
    with Image.open(tmp_path / "cmyk.jpg") as im:
        assert im.mode == "CMYK"
        expected = np.asarray(im.convert("RGB"))
    np.testing.assert_array_equal(read_image(tmp_path / "cmyk.jpg"), expected)
    assert read_image(tmp_path / "cmyk.jpg", alpha=True).shape == (6, 8, 4)


def test_to_uint8_other_modes():
    ints = Image.fromarray(np.array([[-5, 0, 257, 65535, 70000]], dtype=np.int32))
    assert ints.mode == "I"
    np.testing.assert_array_equal(to_uint8(ints)[0, :, 0], [0, 0, 1, 255, 255])
    floats = Image.fromarray(np.array([[-0.5, 0.0, 0.25, 1.0, 2.0, np.nan]], np.float32))
    assert floats.mode == "F"
    np.testing.assert_array_equal(to_uint8(floats)[0, :, 1], [0, 0, 64, 255, 255, 0])
    for mode in ("LAB", "HSV"):
        with pytest.raises(InputError, match=f"mode '{mode}' are not supported"):
            to_uint8(Image.new(mode, (2, 2)))


def test_read_image_agrees_with_the_renderers_reader(tmp_path):
    # render.read_png stays the reader of vdanim's own frames; on 8-bit files the two agree
    Image.fromarray(noise(20, 30)).save(tmp_path / "rgb.png")
    Image.fromarray(noise(20, 30, 4), "RGBA").save(tmp_path / "rgba.png")
    np.testing.assert_array_equal(read_image(tmp_path / "rgb.png"), read_png(tmp_path / "rgb.png"))
    diff = read_image(tmp_path / "rgba.png").astype(int) - read_png(tmp_path / "rgba.png")
    assert np.abs(diff).max() <= 1                             # compositing rounding only

