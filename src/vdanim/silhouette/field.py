"""Masks as smooth fields: sub-pixel boundary positions and outward normals of a figure.

Array forms: masks ``(H, W)`` bool (True inside); points ``(N, 2)`` float pixels (x right,
y down, pixel ``[row, col]`` centred at ``(col + ½, row + ½)``); windows ``(r0, r1, c0, c1)``,
the rows r0..r1−1 and columns c0..c1−1 of an image.

A mask blurred by a Gaussian of σ = :data:`SMOOTHING` pixels (:func:`scipy.ndimage.gaussian_filter`)
is a smooth field that is 1 deep inside, 0 far outside and ½ on the boundary of the mask (for
a boundary straight over a few σ); its level ½ is the boundary to a fraction of a pixel, and
minus its gradient, normalised, is the outward normal. Blurring is linear in the pixels, so
it is computed once over a window around the figure; for the model, whose mask changes at
every iteration of the fit, the gradient is instead evaluated at the contour samples only
(:func:`normals_at`: the derivative-of-Gaussian weights of the pixels around each point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["MaskField", "mask_field", "normals_at", "mask_window", "SMOOTHING"]

#: σ in pixels of the Gaussian that smooths a mask's boundary
SMOOTHING = 1.0


def mask_window(mask: np.ndarray, margin: int) -> tuple[int, int, int, int]:
    """(r0, r1, c0, c1): the bounding box of ``mask`` (H, W) bool grown by ``margin`` pixels
    and clipped to the image; (0, 0, 0, 0) for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return 0, 0, 0, 0
    H, W = mask.shape
    return (max(int(rows[0]) - margin, 0), min(int(rows[-1]) + 1 + margin, H),
            max(int(cols[0]) - margin, 0), min(int(cols[-1]) + 1 + margin, W))


@dataclass(frozen=True, eq=False)
class MaskField:
    """A mask blurred over ``window`` = (r0, r1, c0, c1) of an image of ``shape`` (H, W).
    values, gx, gy: (r1 − r0, c1 − c0) float — the blurred mask (1 inside, 0 outside, ½ on
    the boundary) and its gradient along x and y (per pixel). Beyond the window the value is
    0 (outside). Sampling is bilinear (``scipy.ndimage.map_coordinates``, order 1)."""

    shape: tuple[int, int]
    window: tuple[int, int, int, int]
    values: np.ndarray
    gx: np.ndarray
    gy: np.ndarray

    def _interp(self, a: np.ndarray, points: np.ndarray) -> np.ndarray:
        r0, _, c0, _ = self.window
        if a.size == 0:
            return np.zeros(points.shape[:-1])
        # array coordinates (row, col) of the points; pixel centres are at integers + ½
        coords = np.stack([points[..., 1] - (0.5 + r0), points[..., 0] - (0.5 + c0)])
        coords = np.where(np.isfinite(coords), coords, -10.0)
        return ndimage.map_coordinates(a, coords.reshape(2, -1), order=1, mode="constant",
                                       cval=0.0, prefilter=False).reshape(points.shape[:-1])

    def sample(self, points: np.ndarray) -> np.ndarray:
        """The blurred mask at ``points`` (..., 2), bilinear: shape (...)."""
        return self._interp(self.values, points)

    def normals(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) unit outward normals (minus the normalised gradient) at ``points`` (N, 2);
        zero where the gradient vanishes (far from the boundary)."""
        g = -np.stack([self._interp(self.gx, points), self._interp(self.gy, points)], axis=-1)
        return _unit(g)


def mask_field(mask: np.ndarray, margin: int = 8, sigma: float = SMOOTHING) -> MaskField:
    """The :class:`MaskField` of ``mask`` (H, W) bool over its bounding box grown by
    ``margin`` pixels (at least 4σ, so the blur is not cut), blurred by σ = ``sigma`` px."""
    H, W = mask.shape
    win = mask_window(mask, max(int(margin), int(np.ceil(4 * sigma)) + 1))
    r0, r1, c0, c1 = win
    m = np.asarray(mask[r0:r1, c0:c1], dtype=np.float64)
    if m.size == 0:
        z = np.zeros((0, 0))
        return MaskField((H, W), win, z, z, z)
    vals = ndimage.gaussian_filter(m, sigma, mode="constant")
    gy, gx = np.gradient(vals) if min(m.shape) > 1 else (np.zeros_like(m),) * 2
    return MaskField((H, W), win, vals, gx, gy)


def normals_at(mask: np.ndarray, points: np.ndarray, sigma: float = 1.5,
               origin: tuple[int, int] = (0, 0)) -> np.ndarray:
    """(N, 2) unit outward normals of ``mask`` (h, w) bool at ``points`` (N, 2) pixels: minus
    the gradient of the mask blurred by a Gaussian of σ = ``sigma`` px, evaluated at each
    point from the pixels within 3σ (derivative-of-Gaussian weights). ``origin`` (r0, c0):
    the image row and column of ``mask[0, 0]`` (a window of a larger image). Zero where the
    mask is flat around a point."""
    k = int(np.ceil(3 * sigma))
    offs = np.arange(-k, k + 1)
    h, w = mask.shape
    # the array coordinates of each point and the pixels around it
    u = points[:, 0] - 0.5 - origin[1]
    v = points[:, 1] - 0.5 - origin[0]
    finite = np.isfinite(u) & np.isfinite(v)
    u = np.where(finite, u, -1e6)
    v = np.where(finite, v, -1e6)
    ci = np.round(u).astype(np.int64)[:, None] + offs[None, :]       # (N, 2k+1) columns
    ri = np.round(v).astype(np.int64)[:, None] + offs[None, :]       # rows
    dx = ci - u[:, None]
    dy = ri - v[:, None]
    gxw = np.exp(-0.5 * (dx / sigma) ** 2)
    gyw = np.exp(-0.5 * (dy / sigma) ** 2)
    inside_c = (ci >= 0) & (ci < w)
    inside_r = (ri >= 0) & (ri < h)
    vals = mask[np.clip(ri, 0, max(h - 1, 0))[:, :, None],
                np.clip(ci, 0, max(w - 1, 0))[:, None, :]]
    vals = vals & inside_r[:, :, None] & inside_c[:, None, :]                # (N, rows, cols)
    m = vals.astype(np.float64)
    # ∂/∂x of Σ m G(x − cᵢ) G(y − rⱼ) is Σ m (cᵢ − x)/σ² G G (with ∂/∂x of the point)
    gx = np.einsum("nrc,nr,nc->n", m, gyw, gxw * dx) / sigma ** 2
    gy = np.einsum("nrc,nr,nc->n", m, gyw * dy, gxw) / sigma ** 2
    return _unit(-np.stack([gx, gy], axis=1) * finite[:, None])


def _unit(g: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(g, axis=-1, keepdims=True)
    return np.where(n > 1e-12, g / np.where(n > 1e-12, n, 1.0), 0.0)
