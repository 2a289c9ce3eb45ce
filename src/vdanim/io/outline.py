"""The drawn outline of a sketch file for the silhouette fit (issue 14), correctable by a mask
file beside the sketch.

A drawing's lines are not always closed, so the automatic segmentation
(:func:`vdanim.silhouette.find_figure`) can leak or miss a limb. The animator corrects it by
putting a **mask file** beside the sketch: ``<sketch stem>.mask.png`` (``walk.png`` →
``walk.mask.png``, in the same folder), the figure painted **white** on black, the size of the
sketch. Where it exists it overrides the automatic segmentation: :func:`load_outline` returns
it as the outline to follow. :func:`save_mask` writes one (e.g. the automatic figure, for the
animator to touch up in any paint program).

Reading a mask (:func:`read_mask`): the file passes every check of :mod:`vdanim.io.image`
(regular file, size limits, decodes whole); with transparency (an alpha channel that is not
opaque everywhere) the figure is where it is opaque (alpha ≥ 128), else where it is light
(grey ≥ 128, grey = the mean of R, G, B). A mask with no figure pixel, one that is figure
everywhere (a figure painted black on white reads so), or one of another size than the sketch
is an :class:`~vdanim.errors.InputError` saying what to fix.

This module only reads and writes files (the io layer never imports the algorithms): pass
:attr:`SketchOutline.outline` to :func:`vdanim.silhouette.fit_silhouette` (or
:func:`~vdanim.silhouette.find_figure`), which segments an image and takes a mask as drawn.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from vdanim.atomic import atomic_path
from vdanim.errors import InputError
from vdanim.io.image import read_image

__all__ = ["MASK_SUFFIX", "SketchOutline", "mask_path", "read_mask", "load_outline",
           "save_mask"]

#: the mask file's name: the sketch's stem + this (``walk.png`` → ``walk.mask.png``)
MASK_SUFFIX = ".mask.png"


@dataclass(frozen=True, eq=False)
class SketchOutline:
    """A sketch file's outline. image: (H, W, 3) uint8, the sketch as a viewer shows it.
    mask: (H, W) bool, the figure of the mask file beside it, or None when there is none.
    mask_file: that file's path, or None."""

    image: np.ndarray
    mask: np.ndarray | None
    mask_file: Path | None

    @property
    def outline(self) -> np.ndarray:
        """What the fit follows: the mask file's figure when there is one (taken as drawn),
        else the sketch image (segmented automatically)."""
        return self.image if self.mask is None else self.mask

    @property
    def source(self) -> str:
        """``"mask file"`` or ``"sketch"``: where :attr:`outline` comes from."""
        return "sketch" if self.mask is None else "mask file"

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the sketch, pixels."""
        return (int(self.image.shape[1]), int(self.image.shape[0]))


def mask_path(sketch_path: str | os.PathLike[str]) -> Path:
    """The mask file of ``sketch_path``: beside it, ``<stem>.mask.png``."""
    p = Path(sketch_path)
    if p.name.endswith(MASK_SUFFIX):
        raise InputError(f"{p} is itself a mask file ({MASK_SUFFIX}); give the sketch's path")
    return p.with_name(p.stem + MASK_SUFFIX)


def read_mask(path: str | os.PathLike[str], size: tuple[int, int] | None = None
              ) -> np.ndarray:
    """The figure of a mask file, (H, W) bool (see the module docstring for how it is read).
    size: (width, height) the mask must have (the sketch's), or None."""
    rgba = read_image(path, alpha=True)
    h, w = rgba.shape[:2]
    if size is not None and (w, h) != (int(size[0]), int(size[1])):
        raise InputError(f"{path}: the mask is {w}×{h} px but its sketch is "
                         f"{int(size[0])}×{int(size[1])} px; save the mask at the sketch's "
                         "size")
    alpha = rgba[:, :, 3]
    if (alpha < 255).any():
        mask = alpha >= 128
    else:
        mask = rgba[:, :, :3].astype(np.uint16).sum(axis=2) >= 3 * 128
    if not mask.any():
        raise InputError(f"{path}: the mask has no figure pixel; paint the figure white "
                         "(or opaque) on black (or transparent)")
    if mask.all():
        raise InputError(f"{path}: the mask is figure everywhere; paint the figure white on "
                         "black (not black on white)")
    return mask


def load_outline(sketch_path: str | os.PathLike[str], *, use_mask: bool = True
                 ) -> SketchOutline:
    """The sketch at ``sketch_path`` and, when ``use_mask`` and a mask file is beside it
    (:func:`mask_path`), that mask's figure, which overrides the automatic segmentation.
    Raises :class:`InputError` for an unreadable sketch or mask, or a mask of another size."""
    image = read_image(sketch_path)
    mfile = mask_path(sketch_path)
    if not use_mask or not mfile.exists():
        return SketchOutline(image, None, None)
    mask = read_mask(mfile, (image.shape[1], image.shape[0]))
    return SketchOutline(image, mask, mfile)


def save_mask(sketch_path: str | os.PathLike[str], mask: np.ndarray) -> Path:
    """Write ``mask`` (H, W) bool as the mask file of ``sketch_path`` (white figure on black,
    8-bit grey PNG, atomically); returns its path."""
    m = np.asarray(mask)
    if m.dtype != bool or m.ndim != 2:
        raise InputError(f"mask must be an (H, W) bool array, got {m.dtype} {m.shape}")
    if not m.any():
        raise InputError("the mask has no figure pixel (all False); nothing to save")
    out = mask_path(sketch_path)
    with atomic_path(out) as tmp:
        Image.fromarray(np.where(m, 255, 0).astype(np.uint8), mode="L").save(tmp, format="PNG")
    return out
