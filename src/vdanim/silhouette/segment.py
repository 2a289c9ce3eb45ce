"""The drawn figure: the region a sketch's outline encloses, and its outer boundary.

Array forms: images ``(H, W)`` or ``(H, W, 3|4)`` uint8 (dark lines on light paper); masks
``(H, W)`` bool (True inside the figure); polylines and boundaries ``(K, 2)`` float pixels
(x right, y down; pixel ``[row, col]`` is centred at ``(col + ½, row + ½)``); seeds ``(S, 2)``
pixels.

What the outline can be (:func:`find_figure`), told apart by dtype:

- a **mask**: ``(H, W)`` bool, taken as drawn (e.g. a correction painted beside the sketch);
- a **sketch image**: ``(H, W)`` or ``(H, W, 3|4)`` uint8, pencil or ink lines on paper, from
  which the figure is found:

  1. *threshold* — the image in grey, blurred by σ = 1 px (paper grain), is ink where it is
     darker than Otsu's threshold (``skimage.filters.threshold_otsu``; or ``threshold``);
  2. *close the gaps* — the ink is dilated by a disk of ``close_radius`` pixels, which joins
     line ends up to 2 × ``close_radius`` apart (``skimage.morphology.dilation``);
  3. *fill from the inside* — everything the dilated lines enclose is filled
     (``scipy.ndimage.binary_fill_holes``), interior lines (a belt, an arm drawn across the
     body) included: only the figure's outer boundary is an outline;
  4. *undo the dilation* — the fill is eroded by the same disk, plus half the lines' width
     (estimated as 2 · area / perimeter of the ink), so the boundary runs along the middle of
     the outline's stroke (``skimage.morphology.erosion``);
- a **closed polyline**: ``(N, 2)`` float or int pixels, filled as a polygon
  (``skimage.draw.polygon2mask``).

Then, for every kind, the figure is the connected components (8-connected) that hold the
``seeds`` (e.g. the sketch's joint marks, or the posed skeleton's joints projected): a seed
within ``seed_tolerance`` pixels of a component holds it. Without seeds the largest component
is the figure. A seed that no component holds is an :class:`InputError` naming it — for a
sketch image this usually means the outline has a gap wider than 2 × ``close_radius`` and the
fill leaked out, and the message says to raise ``close_radius`` or give a mask. The boundary
is traced at level ½ between pixel centres (``skimage.measure.find_contours``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage
from skimage import color, draw, filters, measure, morphology

from vdanim.errors import InputError, as_int, as_number, as_points

__all__ = ["Figure", "find_figure", "SOURCES", "default_close_radius", "iou",
           "mask_boundary_points"]

#: what a :class:`Figure` was found from
SOURCES = ("mask", "image", "polyline")


def default_close_radius(shape: tuple[int, int]) -> int:
    """The default gap-closing radius (pixels) for an image of ``shape`` (H, W): 1 % of its
    larger side, at least 2 (8 px for an 800-pixel sketch: gaps up to 16 px close)."""
    return max(2, round(0.01 * max(shape)))


@dataclass(frozen=True, eq=False)
class Figure:
    """A drawn figure. mask: (H, W) bool, the filled figure. boundary: its edge, a tuple of
    closed polylines (K, 2) float pixels (the last point repeats the first), longest first.
    source: one of :data:`SOURCES`. ink: (H, W) bool, the lines found in a sketch image (None
    for the other sources). seeds: (S, 2) the seed pixels used, or None. close_radius: the
    gap-closing radius used (pixels), threshold: the ink threshold used (grey levels 0–255),
    stroke_width: the estimated width of the lines (pixels) — all three None unless the
    figure came from an image."""

    mask: np.ndarray
    boundary: tuple[np.ndarray, ...]
    source: str
    ink: np.ndarray | None = None
    seeds: np.ndarray | None = None
    close_radius: int | None = None
    threshold: float | None = None
    stroke_width: float | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the image."""
        return (int(self.mask.shape[0]), int(self.mask.shape[1]))

    @property
    def area(self) -> int:
        """Pixels inside the figure."""
        return int(self.mask.sum())

    @property
    def boundary_points(self) -> np.ndarray:
        """(K, 2) every boundary point (all polylines, closing points dropped)."""
        return np.concatenate([b[:-1] for b in self.boundary]) if self.boundary else \
            np.zeros((0, 2))

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe description (the boundary polylines rounded to 0.01 px, the options
        used); the mask itself is not included — save it as an image if needed."""
        return {
            "source": self.source,
            "image_size": [self.shape[1], self.shape[0]],
            "area": self.area,
            "boundary": [np.round(b, 2).tolist() for b in self.boundary],
            "close_radius": self.close_radius,
            "threshold": self.threshold,
            "stroke_width": self.stroke_width,
        }


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union |a ∩ b| / |a ∪ b| of two masks (H, W) bool (0 if both are
    empty)."""
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


def mask_boundary_points(mask: np.ndarray) -> np.ndarray:
    """(K, 2) pixels: the boundary of ``mask`` (H, W) bool traced at level ½ between pixel
    centres (every closed polyline's points, closing points dropped)."""
    parts = _boundary(mask)
    return np.concatenate([b[:-1] for b in parts]) if parts else np.zeros((0, 2))


def find_figure(
    outline: Any,
    *,
    image_size: tuple[int, int] | None = None,
    seeds: Any = None,
    threshold: float | None = None,
    close_radius: int | None = None,
    seed_tolerance: float | None = None,
) -> Figure:
    """The drawn figure of ``outline``: a mask, a sketch image or a closed polyline (see the
    module docstring), or a :class:`Figure` (returned as is after the size check).

    image_size: (width, height) pixels of the sketch (e.g. the camera's ``image_size``): a
    mask or image of another size is refused; a polyline needs it. seeds: (S, 2) pixels
    inside the figure. threshold: ink below this grey level (0–255; default Otsu's).
    close_radius: pixels (≥ 1; default :func:`default_close_radius`). seed_tolerance: how far
    (pixels) outside the figure a seed may lie (default 2 % of the image's larger side, at
    least 3).
    """
    size = _image_size(image_size)
    S = None if seeds is None else as_points("seeds", seeds, (None, 2))
    if S is not None and S.shape[0] == 0:
        S = None
    if isinstance(outline, Figure):
        if size is not None and outline.shape != size:
            raise InputError(_size_message("the figure", outline.shape, size))
        return outline
    arr = np.asarray(outline)
    ink = thr = width = radius = None
    if arr.dtype == bool:
        if arr.ndim != 2:
            raise InputError(f"an outline mask must be (H, W) bool, got shape {arr.shape}")
        _check_size("the outline mask", arr.shape, size)
        mask, source = arr.copy(), "mask"
    elif arr.dtype == np.uint8:
        if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] in (3, 4))):
            raise InputError(f"a sketch image must be (H, W) or (H, W, 3|4) uint8, got shape "
                             f"{arr.shape}")
        _check_size("the sketch image", arr.shape[:2], size)
        radius = default_close_radius(arr.shape[:2]) if close_radius is None else \
            as_int("close_radius", close_radius, minimum=1)
        mask, ink, thr, width = _segment_image(arr, threshold, radius)
        source = "image"
    elif arr.ndim == 2 and arr.shape[1] == 2 and arr.dtype.kind in "fiu":
        if size is None:
            raise InputError("a polyline outline needs image_size (width, height) to be "
                             "filled; pass the camera's image size")
        mask, source = _polygon_mask(arr, size), "polyline"
    else:
        raise InputError(
            f"outline must be a (H, W) bool mask, a (H, W) or (H, W, 3) uint8 sketch image or "
            f"a closed (N, 2) polyline of pixels; got {arr.dtype} {arr.shape}")
    if not mask.any():
        if source == "image":
            raise InputError(f"no closed figure was found in the sketch (ink below grey "
                             f"{thr:.0f}, gaps closed up to {2 * (radius or 0)} px); raise "
                             "close_radius, set threshold, or give a mask")
        raise InputError("the outline mask is empty (no True pixel)" if source == "mask"
                         else "the polyline encloses no pixel centre")
    tol_px = (max(3.0, 0.02 * max(mask.shape)) if seed_tolerance is None
              else as_number("seed_tolerance", seed_tolerance, nonnegative=True))
    mask = _keep_seeded(mask, S, tol_px, source, radius)
    return Figure(mask, _boundary(mask), source, ink, S, radius, thr, width)


# --- helpers --------------------------------------------------------------------------------
def _image_size(image_size: Any) -> tuple[int, int] | None:
    """(H, W) from (width, height), or None."""
    if image_size is None:
        return None
    try:
        w, h = (int(v) for v in image_size)
    except (TypeError, ValueError):
        raise InputError(f"image_size must be (width, height) pixels, got {image_size!r}") \
            from None
    if w <= 0 or h <= 0:
        raise InputError(f"image_size must be positive, got {image_size!r}")
    return (h, w)


def _size_message(what: str, shape: tuple[int, ...], size: tuple[int, int]) -> str:
    return (f"{what} is {shape[1]}×{shape[0]} pixels but the sketch (the camera's image size) "
            f"is {size[1]}×{size[0]}; give an outline of the sketch's size")


def _check_size(what: str, shape: tuple[int, ...], size: tuple[int, int] | None) -> None:
    if shape[0] == 0 or shape[1] == 0:
        raise InputError(f"{what} has no pixels (shape {shape})")
    if size is not None and tuple(shape[:2]) != size:
        raise InputError(_size_message(what, shape, size))


def _segment_image(img: np.ndarray, threshold: float | None, radius: int
                   ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(figure mask, ink mask, threshold, stroke width) of a sketch image."""
    if img.ndim == 3:
        gray = color.rgb2gray(img[..., :3])                       # float in [0, 1]
    else:
        gray = img.astype(np.float64) / 255.0
    gray = filters.gaussian(gray, sigma=1.0) * 255.0
    if threshold is None:
        if np.ptp(gray) < 1.0:
            raise InputError("the sketch image is blank (one grey level); nothing is drawn")
        thr = float(filters.threshold_otsu(gray))
    else:
        thr = as_number("threshold", threshold)
        if not 0 < thr <= 255:
            raise InputError(f"threshold must be a grey level in (0, 255], got {thr}")
    ink = gray < thr
    if not ink.any():
        raise InputError(f"no ink in the sketch image darker than grey {thr:.0f}; set "
                         "threshold higher")
    # the lines' width from their area and perimeter (a stroke of length l, width w has
    # area l·w and perimeter ≈ 2l)
    per = float(measure.perimeter(ink))
    width = float(2.0 * ink.sum() / per) if per > 0 else 1.0
    # work on the window around the ink (+ room for the dilation)
    r0, r1, c0, c1 = _window(ink, radius + 2)
    sub = ink[r0:r1, c0:c1]
    closed = morphology.dilation(sub, morphology.disk(radius, decomposition="crosses"))
    filled = ndimage.binary_fill_holes(closed)
    # erosion by the disk of radius r, then by half the stroke: one disk of the summed radius
    extra = int(round(width / 2.0))
    fig = morphology.erosion(filled, morphology.disk(radius + extra, decomposition="crosses"))
    mask = np.zeros(ink.shape, dtype=bool)
    mask[r0:r1, c0:c1] = fig
    return mask, ink, thr, width


def _window(mask: np.ndarray, margin: int) -> tuple[int, int, int, int]:
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    H, W = mask.shape
    return (max(int(rows[0]) - margin, 0), min(int(rows[-1]) + 1 + margin, H),
            max(int(cols[0]) - margin, 0), min(int(cols[-1]) + 1 + margin, W))


def _polygon_mask(poly: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    P = as_points("outline polyline", poly.astype(np.float64), (None, 2))
    if P.shape[0] < 3:
        raise InputError(f"a polyline outline needs at least 3 points, got {P.shape[0]}")
    # polygon2mask takes (row, col) with pixel centres at integers
    return draw.polygon2mask(shape, np.column_stack([P[:, 1] - 0.5, P[:, 0] - 0.5]))


def _keep_seeded(mask: np.ndarray, seeds: np.ndarray | None, tol_px: float, source: str,
                 radius: int | None) -> np.ndarray:
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=bool))
    if seeds is None:
        sizes = np.bincount(labels.ravel())[1:]
        return labels == (int(np.argmax(sizes)) + 1)
    H, W = mask.shape
    held = np.zeros(n + 1, dtype=bool)
    lost = []
    reach = int(np.ceil(tol_px))
    for k, (x, y) in enumerate(seeds):
        c, r = int(np.floor(x)), int(np.floor(y))
        if 0 <= r < H and 0 <= c < W and labels[r, c]:
            held[labels[r, c]] = True
            continue
        # the nearest figure pixel within the tolerance
        ra, rb = max(r - reach, 0), min(r + reach + 1, H)
        ca, cb = max(c - reach, 0), min(c + reach + 1, W)
        if ra < rb and ca < cb:
            win = labels[ra:rb, ca:cb]
            rr, cc = np.nonzero(win)
            if rr.size:
                d = np.hypot(cc + ca + 0.5 - x, rr + ra + 0.5 - y)
                j = int(np.argmin(d))
                if d[j] <= tol_px:
                    held[win[rr[j], cc[j]]] = True
                    continue
        lost.append(k)
    if lost:
        shown = ", ".join(f"{k} at ({seeds[k][0]:.0f}, {seeds[k][1]:.0f})" for k in lost[:6])
        hint = (f"the outline may have a gap wider than {2 * radius} px (the fill leaked "
                "out): raise close_radius, or give a mask" if source == "image"
                else "check the outline and the marks")
        raise InputError(f"{len(lost)} of {len(seeds)} seed points lie outside the figure "
                         f"(more than {tol_px:.0f} px): {shown}; {hint}")
    held[0] = False
    return held[labels]


def _boundary(mask: np.ndarray) -> tuple[np.ndarray, ...]:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return ()
    cols = np.flatnonzero(mask.any(axis=0))
    r0, c0 = int(rows[0]), int(cols[0])
    sub = mask[r0:int(rows[-1]) + 1, c0:int(cols[-1]) + 1]
    padded = np.pad(sub, 1).astype(np.float64)
    contours = measure.find_contours(padded, 0.5)
    # (row, col) of the padded window → (x, y) pixels: x = col − 1 + c0 + ½
    out = [np.column_stack([c[:, 1] + (c0 - 0.5), c[:, 0] + (r0 - 0.5)]) for c in contours]
    out.sort(key=lambda b: -b.shape[0])
    return tuple(out)
