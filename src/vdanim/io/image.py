"""Sketch images (PNG, JPEG): the one place that reads them, and the checks they must pass.

An image is an array ``(H, W, 3)`` uint8 RGB (or ``(H, W, 4)`` RGBA with ``alpha=True``),
row 0 at the top, **as a viewer shows it**: the EXIF orientation is applied (a phone photo
stored sideways comes out upright, width and height swapped for orientations 5–8), so marks
clicked in any image viewer are pixels of this array.

- :func:`read_header` / :func:`image_size` — the format, stored size and EXIF orientation from
  the file's header alone (PNG ``IHDR`` and an ``eXIf`` chunk before the image data; JPEG
  ``SOFn`` and the first ``APP1`` Exif segment), without decoding a pixel.
- :func:`read_image` — the pixels, decoded with Pillow after the header passed its checks.
- :func:`check_image` — decodes the whole image (the check ``add-sketch`` runs before
  anything is saved) and returns its size as shown.
- :func:`to_uint8` — a Pillow image of any supported mode to 8-bit RGB(A).

Checks (each failure an :class:`~vdanim.errors.InputError` naming the file and what to do):

- a regular file (not a FIFO or device) of at most :data:`MAX_IMAGE_BYTES`, whose header is
  a PNG or JPEG one (a text file named ``.png`` is refused);
- width and height ≥ 1, and at most :data:`MAX_IMAGE_PIXELS` pixels — checked from the
  header **before** decoding, so a header claiming 100000 × 100000 or 4294967295 × 480
  pixels (a decompression bomb) is refused without allocating anything; Pillow's own
  ``DecompressionBombError``/``Warning`` is turned into the same error;
- the whole image decodes (truncated or damaged data is refused, not read as grey).

Modes, converted as a viewer shows them: ``1``, ``L``, ``RGB``, ``RGBX``, ``CMYK``, ``YCbCr``
→ RGB; ``LA``, ``PA``, ``RGBA``, ``P`` (with a palette, transparency kept) → RGBA, and
without ``alpha=True`` composited over white paper; 16-bit greyscale (``I;16``, ``I;16B``,
``I;16L``, ``I;16N``, and ``I`` as older Pillow reads it) **scaled** to 8 bits,
``round(v / 257)`` (65535 → 255), never clipped — clipping made a 16-bit sketch blank white;
``F`` (32-bit float, not produced by PNG or JPEG) read as 0–1 → 0–255, clipped.
"""

from __future__ import annotations

import os
import struct
import warnings
import zlib
from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np
from PIL import Image

from vdanim.errors import InputError
from vdanim.io.files import open_regular

__all__ = ["ImageHeader", "read_header", "image_size", "read_image", "check_image",
           "to_uint8", "MAX_IMAGE_PIXELS", "MAX_IMAGE_BYTES", "FORMATS", "MODES"]

#: most pixels (width × height) in a sketch: 50 megapixels, e.g. 8660 × 5773 — an A3 page
#: scanned at 600 dpi is 7016 × 9921 ≈ 70 MP, scan at 400 dpi (or downscale) instead. Decoded
#: RGBA it is 200 MB; Pillow's own bomb limit is 89 MP (warning) and 179 MP (error)
MAX_IMAGE_PIXELS = 50_000_000
#: largest image file read (bytes): a 50 MP PNG stored without compression is ~200 MB
MAX_IMAGE_BYTES = 256 * 2**20
#: the formats read (Pillow is told to try no other decoder)
FORMATS = ("PNG", "JPEG")

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_MAX_CHUNKS = 4096          # PNG chunks, JPEG segments before the image data
_MAX_JUNK = 4096            # stray bytes tolerated between JPEG segments
_MAX_EXIF = 1 << 20         # largest PNG eXIf chunk read for the orientation
_ALPHA_MODES = ("LA", "PA", "RGBA", "P")
_RGB_MODES = ("1", "L", "RGB", "RGBX", "CMYK", "YCbCr")
_SIXTEEN_BIT = ("I;16", "I;16B", "I;16L", "I;16N", "I")
#: the Pillow modes :func:`to_uint8` converts
MODES = _ALPHA_MODES + _RGB_MODES + _SIXTEEN_BIT + ("F",)

# Pillow's transpose for each EXIF orientation (EXIF 2.3 §4.6.4, tag 0x0112), as numpy ops on
# an (H, W, C) array
_ORIENT = {
    2: lambda a: a[:, ::-1],                       # mirrored left-right
    3: lambda a: a[::-1, ::-1],                    # turned 180°
    4: lambda a: a[::-1],                          # mirrored top-bottom
    5: lambda a: a.transpose(1, 0, 2),             # transposed
    6: lambda a: np.rot90(a, -1),                  # turned 90° clockwise to display
    7: lambda a: a[::-1, ::-1].transpose(1, 0, 2),  # transversed
    8: lambda a: np.rot90(a, 1),                   # turned 90° counter-clockwise
}
# what Pillow raises for a damaged or truncated file
_DECODE_ERRORS = (OSError, SyntaxError, ValueError, EOFError, struct.error, zlib.error,
                  IndexError)


@dataclass(frozen=True)
class ImageHeader:
    """What an image's header says. ``format``: ``"PNG"`` or ``"JPEG"``; ``width``,
    ``height``: pixels as stored; ``orientation``: the EXIF orientation, 1–8 (1: shown as
    stored; 0 and unknown values are read as 1, as viewers do)."""

    format: str
    width: int
    height: int
    orientation: int = 1

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels as a viewer shows the image (5–8 swap them)."""
        if self.orientation in (5, 6, 7, 8):
            return self.height, self.width
        return self.width, self.height


def _tiff_orientation(data: bytes) -> int:
    """The orientation tag (0x0112) of IFD0 of an Exif block (TIFF layout, optionally after
    ``Exif\\0\\0``); 1 when there is none or the block is damaged (viewers ignore it then)."""
    if data[:6] == b"Exif\x00\x00":
        data = data[6:]
    e = {b"II": "<", b"MM": ">"}.get(data[:2])
    if e is None or len(data) < 8:
        return 1
    magic, ifd = struct.unpack(e + "HI", data[2:8])
    if magic != 42 or ifd + 2 > len(data):
        return 1
    (n,) = struct.unpack(e + "H", data[ifd:ifd + 2])
    for k in range(min(n, (len(data) - ifd - 2) // 12)):
        off = ifd + 2 + 12 * k
        tag, typ, count = struct.unpack(e + "HHI", data[off:off + 8])
        if tag != 0x0112:
            continue
        if typ == 3 and count >= 1:      # SHORT
            (v,) = struct.unpack(e + "H", data[off + 8:off + 10])
        elif typ == 4 and count >= 1:    # LONG
            (v,) = struct.unpack(e + "I", data[off + 8:off + 12])
        else:
            return 1
        return v if 1 <= v <= 8 else 1
    return 1


def _read(fh: BinaryIO, n: int, where: str) -> bytes:
    b = fh.read(n)
    if len(b) < n:
        raise InputError(f"{where}: the image header is cut short (a truncated file)")
    return b


def _png_header(fh: BinaryIO, where: str) -> ImageHeader:
    length, ctype = struct.unpack(">I4s", _read(fh, 8, where))
    if ctype != b"IHDR" or length != 13:
        raise InputError(f"{where}: a damaged PNG (its first chunk is not IHDR)")
    w, h = struct.unpack(">II", _read(fh, 8, where))
    fh.seek(5 + 4, 1)          # bit depth … interlace, CRC
    orientation = None
    for _ in range(_MAX_CHUNKS):
        head = fh.read(8)
        if len(head) < 8:
            raise InputError(f"{where}: a damaged or truncated PNG (no image data)")
        length, ctype = struct.unpack(">I4s", head)
        if length > 2**31 - 1:
            raise InputError(f"{where}: a damaged PNG (a chunk of {length} bytes)")
        if ctype == b"IDAT":
            return ImageHeader("PNG", int(w), int(h), orientation or 1)
        if ctype == b"IEND":
            raise InputError(f"{where}: a damaged PNG (it ends before any image data)")
        if ctype == b"eXIf" and orientation is None and length <= _MAX_EXIF:
            orientation = _tiff_orientation(_read(fh, length, where))
            fh.seek(4, 1)
        else:
            fh.seek(length + 4, 1)
    raise InputError(f"{where}: more than {_MAX_CHUNKS} PNG chunks before the image data")


def _jpeg_header(fh: BinaryIO, where: str) -> ImageHeader:
    orientation = None
    for _ in range(_MAX_CHUNKS):
        b = fh.read(1)
        junk = 0
        while b and b != b"\xff":
            junk += 1
            if junk > _MAX_JUNK:
                raise InputError(f"{where}: a damaged JPEG (no marker where one should be)")
            b = fh.read(1)
        while b == b"\xff":
            b = fh.read(1)
        if not b:
            raise InputError(f"{where}: a damaged or truncated JPEG (no frame header)")
        marker = b[0]
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:      # no length field
            continue
        if marker in (0xD9, 0xDA):
            raise InputError(f"{where}: a damaged JPEG (image data before a frame header)")
        (length,) = struct.unpack(">H", _read(fh, 2, where))
        if length < 2:
            raise InputError(f"{where}: a damaged JPEG (a segment of length {length})")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            if length < 8:
                raise InputError(f"{where}: a damaged JPEG (a short frame header)")
            h, w = struct.unpack(">HH", _read(fh, 5, where)[1:5])
            return ImageHeader("JPEG", int(w), int(h), orientation or 1)
        data = _read(fh, length - 2, where) if marker == 0xE1 else None
        if data is None:
            fh.seek(length - 2, 1)
        elif orientation is None and data[:6] == b"Exif\x00\x00":
            orientation = _tiff_orientation(data)
    raise InputError(f"{where}: more than {_MAX_CHUNKS} JPEG segments before the frame header")


def _parse_header(fh: BinaryIO, where: str) -> ImageHeader:
    head = fh.read(8)
    if head == _PNG_SIGNATURE:
        return _png_header(fh, where)
    if head[:3] == b"\xff\xd8\xff":
        fh.seek(2)
        return _jpeg_header(fh, where)
    raise InputError(f"{where}: not a PNG or JPEG image (or a damaged one); save the sketch "
                     "as PNG or JPEG")


def _check_size(hdr: ImageHeader, where: str) -> None:
    w, h = hdr.width, hdr.height
    if w < 1 or h < 1:
        raise InputError(f"{where}: the {hdr.format} header says {w}×{h} pixels; an image "
                         "needs a width and a height of at least 1 (a damaged file?)")
    if w * h > MAX_IMAGE_PIXELS:
        raise InputError(f"{where}: {w}×{h} = {w * h / 1e6:.1f} megapixels, more than the "
                         f"limit of {MAX_IMAGE_PIXELS / 1e6:g} MP; scale the sketch down")


def read_header(path: str | os.PathLike[str]) -> ImageHeader:
    """The :class:`ImageHeader` of a PNG or JPEG file, checked (size ≥ 1 × 1 and at most
    :data:`MAX_IMAGE_PIXELS`) without decoding the image; :class:`InputError` otherwise."""
    where = str(path)
    with open_regular(path, what=where, max_bytes=MAX_IMAGE_BYTES) as fh:
        hdr = _parse_header(fh, where)
    _check_size(hdr, where)
    return hdr


def image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """(width, height) in pixels of a PNG or JPEG file as a viewer shows it (its EXIF
    orientation applied), from its header alone (:func:`read_header`)."""
    return read_header(path).size


def to_uint8(image: Any) -> np.ndarray:
    """A loaded Pillow image as a uint8 array as stored (no orientation applied): (H, W, 4)
    RGBA when the mode carries alpha (``LA``, ``PA``, ``RGBA``, ``P``, or a ``1``/``L``/
    ``RGB`` image with a transparent colour), else (H, W, 3) RGB. 16-bit modes are scaled
    ``round(v / 257)``, ``F`` maps 0–1 to 0–255; other modes raise :class:`InputError`."""
    mode = image.mode
    if mode in _SIXTEEN_BIT:
        v = np.clip(np.asarray(image), 0, 65535).astype(np.uint32)
        grey = ((v * 255 + 32767) // 65535).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if mode == "F":
        f = np.nan_to_num(np.asarray(image, dtype=np.float64), nan=0.0)
        grey = np.rint(np.clip(f, 0.0, 1.0) * 255).astype(np.uint8)
        return np.repeat(grey[:, :, None], 3, axis=2)
    if mode in _ALPHA_MODES or (mode in ("1", "L", "RGB") and "transparency" in image.info):
        return np.array(image.convert("RGBA"), dtype=np.uint8)
    if mode in _RGB_MODES:
        return np.array(image.convert("RGB"), dtype=np.uint8)
    raise InputError(f"images of mode {mode!r} are not supported; save the sketch as an 8- or "
                     "16-bit greyscale, RGB or RGBA PNG, or a JPEG")


def _over_white(rgba: np.ndarray) -> np.ndarray:
    """(H, W, 4) uint8 composited over opaque white → (H, W, 3) uint8 (rounded)."""
    a = rgba[:, :, 3:4].astype(np.uint32)
    rgb = rgba[:, :, :3].astype(np.uint32)
    return ((rgb * a + 255 * (255 - a) + 127) // 255).astype(np.uint8)


def read_image(path: str | os.PathLike[str], *, alpha: bool = False) -> np.ndarray:
    """The pixels of a PNG or JPEG file as a viewer shows them (EXIF orientation applied):
    (H, W, 3) uint8 RGB, transparent parts composited over white; with ``alpha=True``
    (H, W, 4) uint8 RGBA (alpha 255 where the file has none). Every check of the module
    docstring runs first; a failure is an :class:`InputError` naming the file."""
    where = str(path)
    with open_regular(path, what=where, max_bytes=MAX_IMAGE_BYTES) as fh:
        hdr = _parse_header(fh, where)
        _check_size(hdr, where)
        fh.seek(0)
        arr = _decode(fh, hdr, where)
    if arr.shape[2] == 4 and not alpha:
        arr = _over_white(arr)
    elif arr.shape[2] == 3 and alpha:
        arr = np.concatenate([arr, np.full(arr.shape[:2] + (1,), 255, np.uint8)], axis=2)
    turn = _ORIENT.get(hdr.orientation)
    return np.ascontiguousarray(arr if turn is None else turn(arr))


def check_image(path: str | os.PathLike[str]) -> tuple[int, int]:
    """Decode the whole image and return its (width, height) in pixels as a viewer shows it;
    :class:`InputError` for every failure :func:`read_image` refuses."""
    h, w = read_image(path, alpha=True).shape[:2]
    return int(w), int(h)


def _decode(fh: BinaryIO, hdr: ImageHeader, where: str) -> np.ndarray:
    limit = (f"{where}: more pixels than Pillow allows ({Image.MAX_IMAGE_PIXELS / 1e6:g} "
             "megapixels: a decompression bomb?); scale the sketch down")
    with warnings.catch_warnings():
        warnings.simplefilter("error", Image.DecompressionBombWarning)
        try:
            with Image.open(fh, formats=[hdr.format]) as im:
                if im.size != (hdr.width, hdr.height):
                    raise InputError(f"{where}: a damaged {hdr.format} (its header gives two "
                                     f"sizes, {hdr.width}×{hdr.height} and "
                                     f"{im.size[0]}×{im.size[1]})")
                if im.mode not in MODES:
                    raise InputError(f"{where}: {hdr.format} of mode {im.mode!r} is not "
                                     "supported; save it as 8- or 16-bit greyscale, RGB or "
                                     "RGBA")
                im.load()
                arr = to_uint8(im)
        except (Image.DecompressionBombError, Image.DecompressionBombWarning):
            raise InputError(limit) from None
        except Image.UnidentifiedImageError:
            raise InputError(f"{where}: Pillow cannot read it as a {hdr.format} (a damaged "
                             "file?)") from None
        except MemoryError:
            raise InputError(f"{where}: not enough memory to decode it; scale the sketch "
                             "down") from None
        except _DECODE_ERRORS as exc:
            raise InputError(f"{where}: a damaged or truncated {hdr.format} ({exc}); "
                             "re-export the sketch") from None
    if arr.shape[:2] != (hdr.height, hdr.width):
        raise InputError(f"{where}: decoded to {arr.shape[1]}×{arr.shape[0]} pixels, not the "
                         f"{hdr.width}×{hdr.height} of its header")
    return arr
