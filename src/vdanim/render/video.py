"""Frames to files: PNG images, MP4 (H.264) and GIF animations; and reading them back.

Frames are ``(H, W, 3)`` uint8 RGB arrays, row 0 at the top (what
:meth:`vdanim.render.Renderer.render` returns). Every write is atomic
(:func:`vdanim.atomic.atomic_path`): the file is written to a temporary name in the same
folder and then renamed over the target with :func:`os.replace`, so a crash or an
interrupted render never leaves a truncated file under the real name; a new file is
readable by all (0o644), a replaced one keeps its permission bits.

- MP4: H.264 (libx264, yuv420p, CRF from ``quality``) through the ffmpeg binary that the
  ``imageio-ffmpeg`` wheel ships; yuv420p needs an even width and height.
- GIF: Pillow, one adaptive 256-colour palette per frame, looping forever. GIF delays are in
  hundredths of a second, so the frame rate is rounded (24 fps plays at 25 fps); Pillow merges
  identical consecutive frames into one longer frame.
"""

from __future__ import annotations

import ctypes
import errno
import os
import signal
import subprocess
from collections.abc import Iterable
from pathlib import Path

import imageio_ffmpeg
import numpy as np

from vdanim import interrupt
from vdanim.atomic import atomic_path
from vdanim.errors import InputError
from vdanim.render.progress import ProgressBar

__all__ = ["write_png", "write_video", "read_video", "read_png", "VIDEO_FORMATS"]

VIDEO_FORMATS = (".mp4", ".gif")
_PR_SET_PDEATHSIG = 1   # prctl(2)


def _check_frame(frame: object, index: int, size: tuple[int, int] | None) -> np.ndarray:
    img = np.asarray(frame)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise InputError(
            f"frame {index} must be an (H, W, 3) uint8 RGB image, got {img.dtype} {img.shape}"
        )
    if size is not None and img.shape[:2] != size:
        raise InputError(
            f"frame {index} is {img.shape[1]}×{img.shape[0]} but frame 0 was "
            f"{size[1]}×{size[0]}; every frame of a video must have the same size"
        )
    return np.ascontiguousarray(img)


def write_png(path: str | os.PathLike[str], image: object) -> Path:
    """Write ``image`` (H, W, 3) uint8 RGB (or (H, W) grey, or (H, W, 4) RGBA) as a PNG."""
    from PIL import Image

    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (
        img.ndim == 3 and img.shape[2] not in (3, 4)
    ):
        raise InputError(
            f"image must be uint8 (H, W), (H, W, 3) or (H, W, 4), got {img.dtype} {img.shape}"
        )
    with atomic_path(path) as tmp:
        Image.fromarray(np.ascontiguousarray(img)).save(tmp, format="PNG")
    return Path(path)


def read_png(path: str | os.PathLike[str]) -> np.ndarray:
    """An image file (PNG, JPEG, …) as (H, W, 3) uint8 RGB (alpha composited over white), the
    way a viewer shows it: a JPEG's EXIF orientation is applied, so marks clicked in any
    image viewer are pixels of this array.

    This reads back the frames and sheets vdanim writes. Sketches (untrusted files) are read
    by the app layer with :func:`vdanim.io.image.read_image`, which refuses damaged files and
    decompression bombs up front and scales 16-bit greyscale, and passed here as arrays."""
    from PIL import Image, ImageOps

    p = Path(path)
    if not p.is_file():
        raise InputError(f"no such image file: {p}")
    with Image.open(p) as src:
        src.load()
        im = ImageOps.exif_transpose(src)
        if im.mode in ("RGBA", "LA", "P"):
            rgba = im.convert("RGBA")
            paper = Image.new("RGBA", rgba.size, (255, 255, 255, 255))
            return np.asarray(Image.alpha_composite(paper, rgba).convert("RGB"))
        return np.asarray(im.convert("RGB"))


def write_video(
    path: str | os.PathLike[str],
    frames: Iterable[object],
    fps: float = 24.0,
    *,
    quality: float = 8.0,
    total: int | None = None,
    progress: bool | None = None,
) -> int:
    """Write ``frames`` (an iterable of (H, W, 3) uint8 arrays, e.g. a generator that renders
    them) as an MP4 or GIF, chosen by the extension of ``path``. Returns the number of frames.

    ``fps``: frames per second (> 0). ``quality``: MP4 only, 0 (worst) – 10 (lossless);
    8 is CRF 10, visually lossless for toon frames. ``total``: the number of frames, for the
    progress bar (taken from ``len(frames)`` when it has one). ``progress``: show a bar on
    stderr (default: when stderr is a terminal).
    """
    ext = Path(path).suffix.lower()
    if ext not in VIDEO_FORMATS:
        raise InputError(f"video path must end in {' or '.join(VIDEO_FORMATS)}, got {path!s}")
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be positive, got {fps}")
    if not 0.0 <= quality <= 10.0:
        raise InputError(f"quality must be in [0, 10], got {quality}")
    if total is None and hasattr(frames, "__len__"):
        total = len(frames)  # type: ignore[arg-type]
    bar = ProgressBar(total, f"writing {Path(path).name}", enabled=progress)
    with bar, atomic_path(path) as tmp:
        if ext == ".mp4":
            n = _write_mp4(tmp, frames, fps, quality, bar)
        else:
            n = _write_gif(tmp, frames, fps, bar)
    return n


def _die_with_parent() -> None:
    """In the ffmpeg child, before exec: ignore Ctrl-C (vdanim decides: it stops feeding
    frames and removes the file) and ask Linux to kill the encoder when vdanim dies
    (``kill -9``, SIGTERM), so no orphaned encoder keeps writing a file nobody will rename."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):   # not Linux: the encoder stops when its stdin closes
        pass


def _ffmpeg_command(tmp: Path, w: int, h: int, fps: float, quality: float) -> list[str]:
    """The encoder: raw RGB frames on stdin → H.264 (libx264, yuv420p) in an MP4 at ``tmp``;
    ``quality`` 0–10 maps to CRF 51–0 (8 → CRF 10, as imageio-ffmpeg maps it)."""
    crf = int(round((1.0 - quality / 10.0) * 51))
    return [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-nostdin",
            "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:.6g}",
            "-i", "-", "-an", "-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", str(crf),
            "-f", "mp4", "-movflags", "+faststart", str(tmp)]


def _write_mp4(tmp: Path, frames: Iterable[object], fps: float, quality: float,
               bar: ProgressBar) -> int:
    proc = None
    size = None
    n = 0
    err = b""
    try:
        for i, frame in enumerate(frames):
            img = _check_frame(frame, i, size)
            if proc is None:
                size = img.shape[:2]
                h, w = size
                if w % 2 or h % 2:
                    raise InputError(
                        f"MP4 (H.264, yuv420p) needs an even frame size, got {w}×{h}; "
                        "render at an even width and height"
                    )
                proc = subprocess.Popen(_ffmpeg_command(tmp, w, h, fps, quality),
                                        stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, preexec_fn=_die_with_parent)
            interrupt.check()   # a Ctrl-C swallowed by a finaliser still stops the video
            try:
                proc.stdin.write(img.tobytes())
            except BrokenPipeError:       # the encoder stopped: its message says why
                break
            n += 1
            bar.update()
    finally:
        if proc is not None:
            try:
                proc.stdin.close()
            except OSError:
                pass
            err = proc.stderr.read()
            proc.wait()
    interrupt.check()   # the encoder stopped because of a Ctrl-C: report that, not its error
    if proc is not None and proc.returncode != 0:
        msg = " ".join(err.decode(errors="replace").split()) or f"exit {proc.returncode}"
        if "No space left" in msg:
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
        raise InputError(f"the video encoder (ffmpeg) failed writing {tmp.name}: {msg}")
    if n == 0:
        raise InputError("no frames to write")
    return n


def _write_gif(tmp: Path, frames: Iterable[object], fps: float, bar: ProgressBar) -> int:
    from PIL import Image

    size = None
    images = []
    for i, frame in enumerate(frames):
        interrupt.check()
        img = _check_frame(frame, i, size)
        size = img.shape[:2]
        images.append(Image.fromarray(img).quantize(colors=256))
        bar.update()
    if not images:
        raise InputError("no frames to write")
    duration = max(20, int(round(100.0 / fps)) * 10)  # ms, in GIF's 10 ms steps
    images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                   duration=duration, loop=0)
    return len(images)


def read_video(path: str | os.PathLike[str]) -> np.ndarray:
    """Every frame of an MP4 or GIF, as (N, H, W, 3) uint8 RGB."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"no such video file: {p}")
    ext = p.suffix.lower()
    if ext == ".gif":
        from PIL import Image, ImageSequence

        with Image.open(p) as im:
            return np.stack([np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)])
    if ext == ".mp4":
        gen = imageio_ffmpeg.read_frames(str(p))
        meta = gen.__next__()
        w, h = meta["size"]
        out = [np.frombuffer(b, dtype=np.uint8).reshape(h, w, 3) for b in gen]
        return np.stack(out) if out else np.zeros((0, h, w, 3), np.uint8)
    raise InputError(f"video path must end in {' or '.join(VIDEO_FORMATS)}, got {p}")
