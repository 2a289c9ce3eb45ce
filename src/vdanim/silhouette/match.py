"""Matching the model's outer contour samples to the drawn outline, with outliers rejected.

Array forms: contour ``pixels (N, 2)`` and unit outward ``normals (N, 2)`` (the model's);
the drawn figure as a :class:`~vdanim.silhouette.field.MaskField` (its blurred mask, level ½
on the boundary) or its boundary points ``(K, 2)``; matches ``(M,)`` / ``(M, 2)`` pixels.

**Along the normal** (``search="normal"``, the default; ALGORITHMS.md, "Silhouette
fitting"): the figure's field is sampled along p + t·m, |t| ≤ ``max_distance``, every
:data:`STEP` pixels; the outline is where it crosses ½ going *out of* the figure as t grows
(inside → outside along the model's outward normal), refined to a fraction of a pixel by
regula falsi; the crossing nearest t = 0 is the match. A crossing into the figure is a
boundary whose outward normal is opposite to the model's (the far side of a neighbouring limb)
and is not a match. **Nearest** (``search="nearest"``): the nearest boundary point within
``max_distance``.

**Outliers**: a match is dropped when the outline's outward normal there (the field's
gradient) differs from the model's by more than ``max_angle`` degrees, and matches are made
one-to-one — of the samples that reach the same outline pixel only the nearest is kept.
``trim`` drops that fraction of the farthest remaining matches (trimmed ICP); 0 by default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from vdanim.errors import InputError, as_number
from vdanim.silhouette.field import MaskField

__all__ = ["Matches", "match_outline", "SEARCHES", "STEP"]

#: how the outline point of a contour sample is searched
SEARCHES = ("normal", "nearest")
#: pixels between the samples of the figure along a normal (the crossing found between two
#: of them is then refined to a fraction of a pixel)
STEP = 2.5


@dataclass(frozen=True, eq=False)
class Matches:
    """index: (M,) int, the matched contour samples (into the arrays given). source: (M, 2)
    their pixels. target: (M, 2) the outline points they match. distance: (M,) signed
    pixels along the model's outward normal (> 0: the outline lies outside the model)."""

    index: np.ndarray
    source: np.ndarray
    target: np.ndarray
    distance: np.ndarray

    @property
    def count(self) -> int:
        return int(self.index.shape[0])


def match_outline(
    pixels: np.ndarray,
    normals: np.ndarray,
    field: MaskField,
    *,
    max_distance: float,
    max_angle: float = 60.0,
    search: str = "normal",
    boundary: np.ndarray | None = None,
    one_to_one: bool = True,
    trim: float = 0.0,
) -> Matches:
    """Match contour samples ``pixels`` (N, 2) with outward ``normals`` (N, 2) to the drawn
    figure's outline (``field``: its :class:`MaskField`; ``boundary`` (K, 2): its boundary
    points, needed for ``search="nearest"``). max_distance: pixels (> 0). max_angle: degrees
    in [0, 180]. trim: fraction in [0, 1) of the farthest matches dropped."""
    if search not in SEARCHES:
        raise InputError(f"unknown search {search!r}; choose one of {', '.join(SEARCHES)}")
    R = as_number("max_distance", max_distance, positive=True)
    max_angle = as_number("max_angle", max_angle, nonnegative=True)
    if max_angle > 180:
        raise InputError(f"max_angle must be in [0, 180] degrees, got {max_angle}")
    trim = as_number("trim", trim, nonnegative=True)
    if trim >= 1:
        raise InputError(f"trim must be a fraction in [0, 1), got {trim}")
    p = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    m = np.asarray(normals, dtype=np.float64).reshape(-1, 2)
    good = np.all(np.isfinite(p), axis=1) & (np.linalg.norm(m, axis=1) > 0.5)
    idx = np.flatnonzero(good)
    p, m = p[idx], m[idx]
    if search == "normal":
        keep, t = _along_normal(p, m, field, R)
    else:
        if boundary is None or len(boundary) == 0:
            raise InputError("search='nearest' needs the figure's boundary points")
        keep, t = _nearest(p, m, np.asarray(boundary, dtype=np.float64), R)
    idx, p, m, t = idx[keep], p[keep], m[keep], t[keep]
    q = p + t[:, None] * m
    # the outline's outward normal must agree with the model's
    agree = np.einsum("ij,ij->i", field.normals(q), m) >= np.cos(np.radians(max_angle))
    idx, p, q, t = idx[agree], p[agree], q[agree], t[agree]
    if one_to_one and idx.size:
        key = np.floor(q[:, 1]).astype(np.int64) * (field.shape[1] + 1) + np.floor(
            q[:, 0]).astype(np.int64)
        order = np.lexsort((np.abs(t), key))
        first = np.ones(order.size, dtype=bool)
        first[1:] = key[order][1:] != key[order][:-1]
        sel = np.sort(order[first])
        idx, p, q, t = idx[sel], p[sel], q[sel], t[sel]
    if trim > 0 and idx.size:
        n_keep = int(np.ceil((1.0 - trim) * idx.size))
        sel = np.sort(np.argsort(np.abs(t), kind="stable")[:n_keep])
        idx, p, q, t = idx[sel], p[sel], q[sel], t[sel]
    return Matches(idx, p, q, t)


def _along_normal(p: np.ndarray, m: np.ndarray, field: MaskField, R: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(keep (N,) bool, t (N,)) the nearest inside → outside crossing of level ½ along
    p + t m, |t| ≤ R: bracketed every :data:`STEP` pixels, then refined by two steps of
    regula falsi inside the bracket."""
    n = int(np.ceil(R / STEP))
    ts = np.arange(-n, n + 1) * STEP
    s = field.sample(p[:, None, :] + ts[None, :, None] * m[:, None, :]) - 0.5   # (N, T)
    out_cross = (s[:, :-1] >= 0) & (s[:, 1:] < 0)
    mid = np.abs(ts[:-1] + 0.5 * STEP)
    dist = np.where(out_cross & (mid <= R + 0.5 * STEP), mid[None, :], np.inf)
    j = np.argmin(dist, axis=1)
    rows = np.arange(p.shape[0])
    keep = np.isfinite(dist[rows, j])
    # the bracket [a, b] with s(a) ≥ 0 > s(b), refined
    a, b = ts[j], ts[j] + STEP
    sa, sb = s[rows, j], s[rows, j + 1]
    for _ in range(2):
        denom = np.where(sa - sb > 1e-12, sa - sb, 1.0)
        c = a + (b - a) * np.clip(sa / denom, 0.0, 1.0)
        sc = field.sample(p + c[:, None] * m) - 0.5
        inside = sc >= 0
        a, sa = np.where(inside, c, a), np.where(inside, sc, sa)
        b, sb = np.where(inside, b, c), np.where(inside, sb, sc)
    denom = np.where(sa - sb > 1e-12, sa - sb, 1.0)
    t = a + (b - a) * np.clip(sa / denom, 0.0, 1.0)
    keep &= np.abs(t) <= R
    return keep, np.where(keep, t, 0.0)


def _nearest(p: np.ndarray, m: np.ndarray, boundary: np.ndarray, R: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """(keep, t): the nearest boundary point within R, expressed as p + t m only when it
    lies along the normal; otherwise its distance signed by the side it lies on. The match's
    target is then moved onto the normal line (p + t m), the point-to-line form of ICP."""
    d, k = cKDTree(boundary).query(p, distance_upper_bound=R)
    keep = np.isfinite(d)
    q = boundary[np.minimum(k, boundary.shape[0] - 1)]
    t = np.einsum("ij,ij->i", q - p, m)
    return keep, np.where(keep, t, 0.0)
