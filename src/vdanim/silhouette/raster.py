"""A vectorised numpy z-buffer: triangle depths rasterised at a sketch's resolution, so the
silhouette fit (an algorithms-layer module) can test visibility and measure the model's
projected mask without the OpenGL renderer.

Array forms: ``pixels (V, 2)`` float, the projected mesh vertices in pixels (x right, y down,
the image origin at the top-left *corner*: pixel ``[row, col]`` has its centre at
``(col + ½, row + ½)``, docs/architecture.md); ``depth (V,)`` float, the vertices' depth along
the camera's viewing direction (metres, larger is farther); ``faces (F, 3)`` int; the buffer
``(H, W)`` float, the nearest depth over each pixel centre (``inf`` where no triangle covers
it).

A pixel is covered by a triangle when its centre lies inside the projected triangle (edge
functions ≥ 0, both orientations: front- and back-facing triangles are drawn alike). The depth
at a pixel centre is interpolated linearly in the image for an affine camera and as 1/depth for
a projective one (perspective-correct). Triangles are processed in chunks of at most
:data:`CHUNK` candidate pixels (their bounding boxes), so memory stays bounded whatever the
triangles' size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdanim.errors import InputError, as_points

__all__ = ["Raster", "rasterize", "CHUNK", "window_of"]

#: the most candidate pixels (bounding-box pixels of triangles) handled in one numpy pass
CHUNK = 1_500_000


@dataclass(frozen=True, eq=False)
class Raster:
    """A depth buffer over a window of an image.

    shape: (H, W) of the whole image. window: ``(r0, r1, c0, c1)``, the rows r0..r1−1 and
    columns c0..c1−1 the buffer covers (everything drawn lies inside it). depth: (r1 − r0,
    c1 − c0) float, the nearest depth per pixel centre, ``inf`` where empty. face: same shape,
    int, the triangle that wrote it (−1 where empty).
    """

    shape: tuple[int, int]
    window: tuple[int, int, int, int]
    depth: np.ndarray
    face: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(H, W) bool, the pixels some triangle covers (the projected mask)."""
        out = np.zeros(self.shape, dtype=bool)
        r0, r1, c0, c1 = self.window
        out[r0:r1, c0:c1] = self.face >= 0
        return out

    def sample(self, pixels: np.ndarray) -> np.ndarray:
        """(N,) the buffer's depth at the pixels holding points ``pixels`` (N, 2) (``inf``
        outside the window or where empty)."""
        r0, r1, c0, c1 = self.window
        with np.errstate(invalid="ignore"):
            c = np.floor(pixels[:, 0]) - c0
            r = np.floor(pixels[:, 1]) - r0
            ok = (c >= 0) & (c < c1 - c0) & (r >= 0) & (r < r1 - r0)
        out = np.full(pixels.shape[0], np.inf)
        out[ok] = self.depth[r[ok].astype(np.int64), c[ok].astype(np.int64)]
        return out


def window_of(pixels: np.ndarray, shape: tuple[int, int], margin: int = 0
              ) -> tuple[int, int, int, int]:
    """``(r0, r1, c0, c1)``: the rows r0..r1−1 and columns c0..c1−1 of an image of ``shape``
    (H, W) that hold the points ``pixels`` (N, 2), grown by ``margin`` pixels and clipped."""
    H, W = shape
    finite = pixels[np.all(np.isfinite(pixels), axis=1)]
    if finite.size == 0:
        return 0, 0, 0, 0
    lo = np.floor(finite.min(axis=0)).astype(np.int64) - margin
    hi = np.ceil(finite.max(axis=0)).astype(np.int64) + margin + 1
    return (int(np.clip(lo[1], 0, H)), int(np.clip(hi[1], 0, H)),
            int(np.clip(lo[0], 0, W)), int(np.clip(hi[0], 0, W)))


def rasterize(pixels: np.ndarray, depth: np.ndarray, faces: np.ndarray,
              shape: tuple[int, int], *, perspective: bool,
              draw: np.ndarray | None = None) -> Raster:
    """Rasterise triangles into a depth buffer of ``shape`` (H, W).

    pixels: (V, 2) float, projected vertices, pixels. depth: (V,) float, their depth along the
    view (metres; for ``perspective`` it must be > 0 to be drawn — triangles with a vertex on
    or behind the camera plane are skipped). faces: (F, 3) int. perspective: interpolate
    1/depth (a projective camera) rather than depth (an affine one). draw: (F,) bool, the
    triangles to draw (e.g. only the front-facing ones of a closed mesh, which cover the same
    pixels at the same nearest depth); None draws all.
    Returns a :class:`Raster`.

    Scan conversion by spans: for every triangle and pixel row its bounding box crosses, the
    row's span of covered pixel centres is found from the three edges, and only the pixels of
    the spans are expanded (no per-pixel inside test).
    """
    xy = as_points("pixels", pixels, (None, 2), finite=False)
    z = as_points("depth", depth, (xy.shape[0],), finite=False)
    F = np.asarray(faces)
    if F.ndim != 2 or F.shape[1] != 3 or F.dtype.kind not in "iu":
        raise InputError(f"faces must be (F, 3) ints, got {F.dtype} {F.shape}")
    if F.size and (F.min() < 0 or F.max() >= xy.shape[0]):
        raise InputError(f"faces index vertices 0..{xy.shape[0] - 1}")
    if draw is not None:
        draw = np.asarray(draw)
        if draw.shape != (F.shape[0],) or draw.dtype != bool:
            raise InputError(f"draw must be ({F.shape[0]},) bool, got {draw.dtype} {draw.shape}")
    H, W = (int(s) for s in shape)
    ids = np.arange(F.shape[0]) if draw is None else np.flatnonzero(draw)
    # one contiguous 1D array per corner and coordinate: numpy is slow along short axes
    Fd = F[ids]
    xs, ys = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
    X = [xs[Fd[:, k]] for k in range(3)]
    Y = [ys[Fd[:, k]] for k in range(3)]
    Z = [z[Fd[:, k]] for k in range(3)]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(X[0] + X[1] + X[2] + Y[0] + Y[1] + Y[2] + Z[0] + Z[1] + Z[2])
        if perspective:
            ok &= (Z[0] > 0) & (Z[1] > 0) & (Z[2] > 0)
        x_lo = np.minimum(np.minimum(X[0], X[1]), X[2])
        x_hi = np.maximum(np.maximum(X[0], X[1]), X[2])
        y_lo = np.minimum(np.minimum(Y[0], Y[1]), Y[2])
        y_hi = np.maximum(np.maximum(Y[0], Y[1]), Y[2])
    # the window: what the drawable triangles cover, within the image
    if ok.any():
        lo = (float(x_lo[ok].min()), float(y_lo[ok].min()))
        hi = (float(x_hi[ok].max()), float(y_hi[ok].max()))
        win = window_of(np.array([lo, hi]), (H, W), margin=1)
    else:
        win = (0, 0, 0, 0)
    r0w, r1w, c0w, c1w = win
    h, w = r1w - r0w, c1w - c0w
    zbuf = np.full(h * w, np.inf)
    fbuf = np.full(h * w, -1, dtype=np.int64)

    def result() -> Raster:
        return Raster((H, W), win, zbuf.reshape(h, w), fbuf.reshape(h, w))

    if h == 0 or w == 0:
        return result()
    with np.errstate(invalid="ignore"):
        # twice the signed area; edge-on triangles cover no pixel centre robustly
        area = (X[1] - X[0]) * (Y[2] - Y[0]) - (X[2] - X[0]) * (Y[1] - Y[0])
        ok &= np.abs(area) > 1e-12
        r0 = np.ceil(y_lo - 0.5)                        # rows whose centre (r + ½) can be in
        r1 = np.floor(y_hi - 0.5)
        ok &= (r1 >= 0) & (r0 <= H - 1) & (r1 >= r0) & (x_hi >= 0.5) & (x_lo <= W - 0.5)
    keep = np.flatnonzero(ok)
    if keep.size == 0:
        return result()
    ids, area = ids[keep], area[keep]
    X, Y, Z = ([a[keep] for a in c] for c in (X, Y, Z))
    r0 = np.clip(r0[keep], 0, H - 1).astype(np.int64)
    r1 = np.clip(r1[keep], 0, H - 1).astype(np.int64)
    # the depth (or 1/depth) as an affine function a x + b y + c of the pixel centre
    Zf = [1.0 / Zk for Zk in Z] if perspective else Z
    inv = 1.0 / area
    plane = np.zeros((3, ids.size))
    for k in range(3):                       # λ_k = (α x + β y + γ) / area, times Z_k
        i, j = (k + 1) % 3, (k + 2) % 3
        wk = inv * Zf[k]
        plane[0] += (Y[i] - Y[j]) * wk
        plane[1] += (X[j] - X[i]) * wk
        plane[2] += (X[i] * Y[j] - X[j] * Y[i]) * wk

    # the corners sorted by y (a compare-swap network): the long edge 0→2 crosses every row
    # of the triangle, the short side is 0→1 above y₁ and 1→2 below; each edge as x = c + s·y
    for i, j in ((0, 1), (1, 2), (0, 1)):
        swap = Y[j] < Y[i]
        X[i], X[j] = np.where(swap, X[j], X[i]), np.where(swap, X[i], X[j])
        Y[i], Y[j] = np.where(swap, Y[j], Y[i]), np.where(swap, Y[i], Y[j])
    y_mid = Y[1]
    lines = []
    for i, j in ((0, 2), (0, 1), (1, 2)):
        dy = Y[j] - Y[i]
        flat_edge = dy <= 0
        slope = np.where(flat_edge, 0.0, (X[j] - X[i]) / np.where(flat_edge, 1.0, dy))
        # a flat lower edge (y₁ = y₂) is met only on its own row: x from x₁ to x₂
        c = np.where(flat_edge & (i == 1), X[i], X[i] - Y[i] * slope)
        lines.append((c, slope))

    n_rows = r1 - r0 + 1
    ends = np.cumsum(n_rows)
    start = 0
    while start < ids.size:
        base = ends[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(ends, base + CHUNK // 8, side="right")))
        counts = n_rows[start:stop]
        tri = np.repeat(np.arange(start, stop), counts)
        row = r0[tri] + np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts,
                                                                 counts)
        y = row + 0.5
        (c02, s02), (c01, s01), (c12, s12) = lines
        x_long = c02[tri] + s02[tri] * y
        upper = y < y_mid[tri]
        x_short = np.where(upper, c01[tri] + s01[tri] * y, c12[tri] + s12[tri] * y)
        xl = np.minimum(x_long, x_short)
        xr = np.maximum(x_long, x_short)
        cl = np.maximum(np.ceil(xl - 0.5), 0)
        cr = np.minimum(np.floor(xr - 0.5), W - 1)
        span = cr - cl + 1                               # ≤ 0 where the row misses
        has = span > 0
        tri, row = tri[has], row[has]
        cl, span = cl[has], span[has].astype(np.int64)
        # along a span the depth is v₀ + a·k and the buffer index f₀ + k, k = 0 … span − 1
        a = plane[0, tri]
        v0 = a * (cl + 0.5) + plane[1, tri] * (row + 0.5) + plane[2, tri]
        f0 = (row - r0w) * w + (cl.astype(np.int64) - c0w)
        starts = np.cumsum(span) - span
        k = np.arange(int(span.sum())) - np.repeat(starts, span)
        val = np.repeat(v0, span) + np.repeat(a, span) * k
        flat = np.repeat(f0, span) + k
        d = 1.0 / val if perspective else val
        np.minimum.at(zbuf, flat, d)
        won = np.flatnonzero(d <= zbuf[flat])
        # the triangle of each winning pixel: its span's, found by bisection of the starts
        fbuf[flat[won]] = ids[tri[np.searchsorted(starts, won, side="right") - 1]]
        start = stop
    return result()
