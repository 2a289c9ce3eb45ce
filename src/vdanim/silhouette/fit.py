"""Fitting the posed model to the drawn outline: non-rigid ICP on the lattice (issue 14; the
paper's §7 future work, built from its Algorithm 2).

Array forms: mesh ``(V, 3)`` metres; lattice offsets ``(L, 3)`` metres; pixels ``(N, 2)``;
masks ``(H, W)`` bool. Glossary: *contour samples* — points on the model's contour
generators (:mod:`vdanim.silhouette.contour`); *outer* — those on the boundary of the model's
projected mask; *figure* — the drawn figure (:mod:`vdanim.silhouette.segment`).

One iteration, from the posed mesh (bone scales applied first, :mod:`vdanim.silhouette.stretch`):

1. the model's silhouette through the camera at the sketch's resolution: contour samples,
   visible and outer ones, the projected mask (a numpy z-buffer);
2. each outer sample's outline point along its image normal, outliers rejected
   (:mod:`vdanim.silhouette.match`);
3. Algorithm 2's target of each matched sample: the point of its outline point's ray nearest
   the sample (paper Eq. 4, ``Camera.closest_on_ray``), as :func:`vdanim.deform.deform_to_sketch`
   does for a clicked mark;
4. the lattice solve (:mod:`vdanim.silhouette.solve`) over the rig's lattice unknowns: the
   samples toward their targets, a smoothness term on the lattice, the marks held (joint
   marks and point marks must project onto their pixels: constraints, not free);
5. the IoU of the model's new mask with the figure.

The solve is always from the posed mesh (its regulariser acts on the whole displacement, not
on a sum of steps), and the smoothness is lowered at each iteration (×``smoothness_decay``,
down to ``min_smoothness``): stiff first, while the matches are far and uncertain, then
supple. It stops when the IoU has not improved by ``min_gain`` for ``patience`` iterations,
or after ``max_iterations``, and keeps the best iteration.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from vdanim.camera import Camera
from vdanim.dffd import SurfacePoint, check_in_front, parse_points, point_rows
from vdanim.errors import DegenerateInputError, InputError, as_int, as_number, as_points
from vdanim.lattice import BLENDS, COPIES, Lattice
from vdanim.lattice.binding import Binding
from vdanim.pose import Pose
from vdanim.rig import KeyDeformation, Rig
from vdanim.silhouette.contour import (
    DEFAULT_SPACING,
    MeshEdges,
    ModelSilhouette,
    mesh_edges,
    model_silhouette,
)
from vdanim.silhouette.field import mask_field
from vdanim.silhouette.match import SEARCHES, Matches, match_outline
from vdanim.silhouette.segment import Figure, find_figure, iou, mask_boundary_points
from vdanim.silhouette.solve import LatticeSystem, lattice_system
from vdanim.silhouette.stretch import (
    bone_scale_offsets,
    check_bone_scales,
    stretched_joint_positions,
)
from vdanim.skeleton import Skeleton

if TYPE_CHECKING:
    from vdanim.character import Character

__all__ = ["SilhouetteFit", "fit_silhouette", "DEFAULTS"]

#: the defaults of :func:`fit_silhouette`'s tuning options (measured: docs/silhouette.md)
DEFAULTS: Mapping[str, Any] = {
    "max_iterations": 12,
    "smoothness": 1.0,
    "smoothness_decay": 0.5,
    "min_smoothness": 0.25,
    "damping": 1e-3,
    "max_angle": 60.0,
    "min_gain": 2e-3,
    "patience": 1,
    "mark_stiffness": 1e6,
}


@dataclass(frozen=True, eq=False)
class SilhouetteFit:
    """The result of :func:`fit_silhouette`.

    vertices: (V, 3) the fitted mesh at the pose (equal to
    ``rig.deformed_vertices(pose, key)``). key: the :class:`~vdanim.rig.KeyDeformation`
    (bone scales and fit together, relative to the skeleton: store this). offsets: (L, 3) the
    same as world lattice offsets at the pose; scale_offsets: (L, 3) the part of them that
    the bone scales made. iou, iou_before: of the model's projected mask with the figure, after
    the fit and for the posed mesh (with the bone scales). contour_distance(_before): mean
    distance (pixels) from the figure's boundary points to the model mask's boundary.
    residuals: (M,) pixels, the distance from each matched contour sample of the fitted model
    to its outline point. pairs: (M, 2, 2) those matches' (contour, outline) pixels.
    mark_residuals: (K,) pixels, each mark's distance from its pixel after the fit (joint
    marks first, then point marks). iterations: solves done; history: (iterations + 1,) the
    IoU before and after each; best_iteration: the one kept. figure: the
    :class:`~vdanim.silhouette.segment.Figure` followed. mask: (H, W) bool, the fitted
    model's projected mask. n_outer: outer contour samples of the fitted model.
    """

    vertices: np.ndarray
    key: KeyDeformation
    offsets: np.ndarray
    scale_offsets: np.ndarray
    iou: float
    iou_before: float
    contour_distance: float
    contour_distance_before: float
    residuals: np.ndarray
    pairs: np.ndarray
    mark_residuals: np.ndarray
    iterations: int
    history: tuple[float, ...]
    best_iteration: int
    figure: Figure
    mask: np.ndarray
    n_outer: int
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def mean_residual(self) -> float:
        return float(self.residuals.mean()) if self.residuals.size else 0.0

    def summary(self) -> dict[str, Any]:
        """JSON-safe figures of the fit (for a cache or a report): IoU before/after, contour
        distances, residuals' mean and 90th percentile, mark residuals, iterations, options,
        and the outline followed (:meth:`Figure.to_dict`)."""
        r = self.residuals
        return {
            "iou": round(self.iou, 4),
            "iou_before": round(self.iou_before, 4),
            "contour_distance_px": round(self.contour_distance, 3),
            "contour_distance_before_px": round(self.contour_distance_before, 3),
            "matched": int(r.size),
            "residual_mean_px": round(float(r.mean()), 3) if r.size else None,
            "residual_p90_px": round(float(np.percentile(r, 90)), 3) if r.size else None,
            "mark_residuals_px": [round(float(x), 4) for x in self.mark_residuals],
            "iterations": self.iterations,
            "best_iteration": self.best_iteration,
            "history": [round(h, 4) for h in self.history],
            "options": dict(self.options),
            "figure": self.figure.to_dict(),
        }


#: pixels: after the first iteration the search along the normals reaches twice the 95th
#: percentile of the last matches' distances + 4 px, but never less than this
MIN_REACH = 12.0

# rigs' precomputed topology and lattice systems, kept while the rig lives
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _precomputed(rig: Rig, copies: str) -> tuple[MeshEdges, LatticeSystem]:
    entry = _CACHE.setdefault(rig, {})
    if "edges" not in entry:
        entry["edges"] = mesh_edges(rig.faces, rig.n_vertices)
    if copies not in entry:
        entry[copies] = lattice_system(rig, copies)
    return entry["edges"], entry[copies]


@dataclass(frozen=True, eq=False)
class _Marks:
    rows: sp.csr_matrix          # (K, G) over the unknowns
    lattice_rows: sp.csr_matrix  # (K, L)
    pixels: np.ndarray           # (K, 2)
    kind: tuple[str, ...]        # "joint" or "point" per mark

    @property
    def count(self) -> int:
        return int(self.pixels.shape[0])


def fit_silhouette(
    character: Character | Rig,
    pose: Pose,
    camera: Camera,
    outline: Any,
    *,
    bone_scales: Any = None,
    joint_marks: Any = None,
    point_marks: Sequence[tuple[Any, Sequence[float]]] | None = None,
    seeds: Any = None,
    close_radius: int | None = None,
    threshold: float | None = None,
    max_distance: float | None = None,
    max_angle: float = DEFAULTS["max_angle"],
    search: str = "normal",
    trim: float = 0.0,
    smoothness: float = DEFAULTS["smoothness"],
    smoothness_decay: float = DEFAULTS["smoothness_decay"],
    min_smoothness: float = DEFAULTS["min_smoothness"],
    damping: float = DEFAULTS["damping"],
    mark_stiffness: float = DEFAULTS["mark_stiffness"],
    max_iterations: int = DEFAULTS["max_iterations"],
    min_gain: float = DEFAULTS["min_gain"],
    patience: int = DEFAULTS["patience"],
    spacing: float = DEFAULT_SPACING,
    depth_tolerance: float | None = None,
    copies: str = "limbs",
    blend: str = "linear",
) -> SilhouetteFit:
    """Deform the posed model so that its silhouette through ``camera`` follows the drawn
    ``outline`` (non-rigid ICP on the lattice; see the module docstring).

    character: the :class:`~vdanim.rig.Rig` (or a Character: its default rig). pose: the
    sketch's pose (Algorithm 1's). camera: the sketch's :class:`~vdanim.camera.Camera`; its
    ``image_size`` (width, height) is the sketch's, or the outline's shape when it has none.
    outline: a mask (H, W) bool, a sketch image (H, W) / (H, W, 3) uint8, a closed polyline
    (N, 2) pixels, or a :class:`~vdanim.silhouette.segment.Figure` already found (see
    :func:`~vdanim.silhouette.segment.find_figure`; ``seeds``, ``close_radius`` and
    ``threshold`` are passed to it).

    bone_scales: (J,) stretch factors per bone (1 = unchanged, the root's must be 1), applied
    first (:func:`~vdanim.silhouette.stretch.bone_scale_offsets`). joint_marks:
    ``{joint name: (x, y)}`` or ``[(name, (x, y)), …]`` — the material point at each (stretched)
    joint must project onto its pixel: it is held there (moved onto its ray by Eq. 4 if it is
    not on it). point_marks: ``[(point, (x, y)), …]`` as for
    :func:`~vdanim.deform.deform_to_sketch` (a mesh vertex, a SurfacePoint, (face, bary) or a
    surface point's name), held likewise; they win where the outline pulls elsewhere. seeds:
    (S, 2) pixels inside the figure; default the joint marks' pixels, or else the posed
    skeleton's inner joints projected.

    Tuning (defaults :data:`DEFAULTS`): max_distance — pixels an outline point may be from
    its contour sample (default 8 % of the figure's bounding-box diagonal); max_angle —
    degrees between their normals; search — ``"normal"`` or ``"nearest"``; trim — fraction
    of the farthest matches dropped; smoothness μ, smoothness_decay, min_smoothness; damping
    ε (> 0); mark_stiffness κ; max_iterations, min_gain (IoU), patience (iterations without
    gain); spacing — pixels between contour samples; depth_tolerance — metres (visibility);
    copies — how the DFFD moves copies of a lattice node (``"limbs"``, ``"apart"``,
    ``"together"``); blend — the lattice blend.

    Returns a :class:`SilhouetteFit`. Raises :class:`InputError` for bad input (the outline,
    the marks, an option) and :class:`DegenerateInputError` when no contour sample of the
    model finds the outline (the camera or the pose does not put the model on the figure).
    """
    if not isinstance(camera, Camera):
        raise InputError(f"camera must be a vdanim.camera.Camera, got {type(camera).__name__}")
    if copies not in COPIES:
        raise InputError(f"unknown copies {copies!r}; choose one of {', '.join(COPIES)}")
    if blend not in BLENDS:
        raise InputError(f"unknown blend {blend!r}; choose one of {', '.join(BLENDS)}")
    if search not in SEARCHES:
        raise InputError(f"unknown search {search!r}; choose one of {', '.join(SEARCHES)}")
    opts = {
        "smoothness": as_number("smoothness", smoothness, nonnegative=True),
        "smoothness_decay": as_number("smoothness_decay", smoothness_decay, positive=True),
        "min_smoothness": as_number("min_smoothness", min_smoothness, nonnegative=True),
        "damping": as_number("damping", damping, positive=True),
        "mark_stiffness": as_number("mark_stiffness", mark_stiffness, positive=True),
        "max_iterations": as_int("max_iterations", max_iterations, minimum=0),
        "min_gain": as_number("min_gain", min_gain, nonnegative=True),
        "patience": as_int("patience", patience, minimum=1),
        "max_angle": as_number("max_angle", max_angle, nonnegative=True),
        "trim": as_number("trim", trim, nonnegative=True),
        "search": search, "copies": copies, "blend": blend,
    }
    if opts["smoothness_decay"] > 1:
        raise InputError(f"smoothness_decay must be in (0, 1], got {smoothness_decay}")
    rig = Rig.of(character)
    sk = rig.skeleton
    scales = check_bone_scales(sk, bone_scales)
    topo, system = _precomputed(rig, copies)

    # the posed lattice, stretched
    posed_lat = rig.posed_lattice(pose, blend)
    scale_off = bone_scale_offsets(rig, pose, scales, posed_lat) if scales is not None else \
        np.zeros_like(posed_lat)
    base = posed_lat + scale_off
    B = rig.binding.matrix
    V0 = np.asarray(B @ base)

    # the marks, and the figure (seeded by them)
    marks = _parse_marks(rig, system, joint_marks, point_marks)
    size = _sketch_size(camera, outline)
    if seeds is None:
        seeds = marks.pixels[[k == "joint" for k in marks.kind]] if marks.count else None
        if seeds is None or len(seeds) == 0:
            seeds = _inner_joint_pixels(rig, pose, camera, scales)
    figure = find_figure(outline, image_size=size, seeds=seeds,
                         threshold=threshold, close_radius=close_radius)
    H, W = figure.shape
    fig_field = mask_field(figure.mask)
    boundary = figure.boundary_points
    if max_distance is None:
        rows, cols = np.nonzero(figure.mask)
        max_distance = 0.08 * float(np.hypot(np.ptp(rows) + 1, np.ptp(cols) + 1))
    opts["max_distance"] = as_number("max_distance", max_distance, positive=True)
    opts["spacing"] = as_number("spacing", spacing, positive=True)

    X_marks = np.asarray(marks.lattice_rows @ base) if marks.count else np.zeros((0, 3))
    if marks.count:
        check_in_front(camera, X_marks, "mark")
        c_marks = np.asarray(camera.closest_on_ray(marks.pixels, X_marks)) - X_marks
    else:
        c_marks = np.zeros((0, 3))

    def silhouette(V: np.ndarray) -> ModelSilhouette:
        return model_silhouette(V, rig.faces, camera, (H, W), topology=topo,
                                spacing=opts["spacing"], depth_tolerance=depth_tolerance)

    def match(sil: ModelSilhouette, reach: float) -> tuple[np.ndarray, Matches]:
        outer = np.flatnonzero(sil.outer)
        m = match_outline(sil.pixels[outer], sil.normals[outer], fig_field,
                          max_distance=reach, max_angle=opts["max_angle"],
                          search=search, boundary=boundary, trim=opts["trim"])
        return outer[m.index], m

    sil = silhouette(V0)
    if not sil.outer.any():
        raise DegenerateInputError("no contour of the model is visible through the camera "
                                   "inside the sketch; check the camera and the pose")
    iou0 = iou(sil.mask, figure.mask)
    dist0 = _contour_distance(sil, boundary)
    zero = np.zeros((system.n_unknowns, 3))

    def solve(A: sp.csr_matrix, r: np.ndarray, mu: float) -> np.ndarray:
        return system.solve(A, r, smoothness=mu, damping=opts["damping"],
                            C=marks.rows if marks.count else None, c=c_marks,
                            stiffness=opts["mark_stiffness"])

    # with marks, the posed mesh itself is no candidate: they are held in every result
    best = None if marks.count else (iou0, zero, sil, 0)
    history = [iou0]
    d = zero
    mu = opts["smoothness"]
    stall = 0
    it = 0
    reach = opts["max_distance"]
    for it in range(1, opts["max_iterations"] + 1):
        samples, m = match(sil, reach)
        if m.count == 0:
            if it == 1:
                raise DegenerateInputError(
                    f"no contour point of the model finds the drawn outline within "
                    f"{opts['max_distance']:.0f} px along its normal; check the camera, the "
                    "pose and the outline, or raise max_distance")
            it -= 1
            break
        A = system.vertex_rows(rig.binding, sil.edges[samples, 0], sil.edges[samples, 1],
                               sil.t[samples])
        p = sil.points[samples]
        y = np.asarray(camera.closest_on_ray(m.target, p))                    # Eq. 4
        r = y - p + np.asarray(A @ d)                     # the whole move from the posed mesh
        d = solve(A, r, mu)
        V = V0 + np.asarray(B @ system.expand(d))
        sil = silhouette(V)
        # the next search reaches twice as far as most of these matches moved
        reach = min(opts["max_distance"],
                    max(MIN_REACH, 2.0 * float(np.percentile(np.abs(m.distance), 95)) + 4.0))
        score = iou(sil.mask, figure.mask)
        history.append(score)
        ref = iou0 if best is None else best[0]
        if best is None or score > best[0]:
            best = (score, d.copy(), sil, it)
        if score > ref + opts["min_gain"]:
            stall = 0
        else:
            stall += 1
            if stall >= opts["patience"]:
                break
        mu = max(mu * opts["smoothness_decay"], opts["min_smoothness"])
    if best is None:                                   # no iteration: the marks alone
        d = solve(sp.csr_matrix((0, system.n_unknowns)), np.zeros((0, 3)), mu)
        sil = silhouette(V0 + np.asarray(B @ system.expand(d)))
        best = (iou(sil.mask, figure.mask), d, sil, 0)

    score, d, sil, best_it = best
    dL = system.expand(d)
    offsets = scale_off + dL
    V = V0 + np.asarray(B @ dL)
    samples, m = match(sil, opts["max_distance"])
    key = KeyDeformation.from_world(rig.lattice, sk, pose, offsets, None, blend)
    mark_res = (np.linalg.norm(camera.project(np.asarray(marks.lattice_rows @ (base + dL)))
                               - marks.pixels, axis=1) if marks.count else np.zeros(0))
    pairs = np.stack([m.source, m.target], axis=1) if m.count else np.zeros((0, 2, 2))
    return SilhouetteFit(
        vertices=V, key=key, offsets=offsets, scale_offsets=scale_off, iou=score,
        iou_before=iou0, contour_distance=_contour_distance(sil, boundary),
        contour_distance_before=dist0, residuals=np.abs(m.distance), pairs=pairs,
        mark_residuals=mark_res, iterations=it, history=tuple(history), best_iteration=best_it,
        figure=figure, mask=sil.mask, n_outer=int(sil.outer.sum()), options=opts)


# --- helpers --------------------------------------------------------------------------------
def _sketch_size(camera: Camera, outline: Any) -> tuple[int, int]:
    """(width, height) of the sketch: the camera's, else the outline's."""
    if camera.image_size is not None:
        return camera.image_size
    if isinstance(outline, Figure):
        return (outline.shape[1], outline.shape[0])
    arr = np.asarray(outline)
    if arr.dtype in (bool, np.uint8) and arr.ndim in (2, 3):
        return (int(arr.shape[1]), int(arr.shape[0]))
    raise InputError("the camera has no image_size and the outline is a polyline: give the "
                     "camera its image size (width, height)")


def _inner_joint_pixels(rig: Rig, pose: Pose, camera: Camera, scales: np.ndarray | None
                        ) -> np.ndarray:
    """(S, 2) the posed (stretched) skeleton's joints that have children, projected."""
    sk = rig.skeleton
    from_scales = scales is not None
    P = stretched_joint_positions(sk, pose, scales) if from_scales else sk.joint_positions(pose)
    par = sk.parents
    inner = np.zeros(sk.n_joints, dtype=bool)
    inner[par[(par >= 0) & ~sk.artificial]] = True
    return camera.project(P[inner & ~sk.artificial])


def _parse_marks(rig: Rig, system: LatticeSystem, joint_marks: Any,
                 point_marks: Sequence[tuple[Any, Sequence[float]]] | None) -> _Marks:
    sk = rig.skeleton
    lat = rig.lattice
    rows: list[sp.csr_matrix] = []
    pixels: list[np.ndarray] = []
    kind: list[str] = []
    if joint_marks is not None:
        items = list(joint_marks.items()) if isinstance(joint_marks, Mapping) else \
            list(joint_marks)
        names, pix = [], []
        for k, item in enumerate(items):
            try:
                name, xy = item
            except (TypeError, ValueError):
                raise InputError(f"joint mark {k} must be (joint name, (x, y)), got "
                                 f"{item!r}") from None
            names.append(sk.index(name))
            pix.append(xy)
        if names:
            px = as_points("joint mark pixels", pix, (len(names), 2))
            rows.append(_joint_binding(lat, sk, np.asarray(names)).matrix)
            pixels.append(px)
            kind += ["joint"] * len(names)
    if point_marks is not None and len(point_marks):
        specs, pix = [], []
        named = rig.character.surface_points
        for k, item in enumerate(point_marks):
            try:
                point, xy = item
            except (TypeError, ValueError):
                raise InputError(f"point mark {k} must be (point, (x, y)), got {item!r}") \
                    from None
            if isinstance(point, str):
                if named is None or point not in named.names:
                    raise InputError(f"point mark {k}: no surface point named {point!r} on "
                                     "the character")
                i = named.index(point)
                point = SurfacePoint(int(named.faces[i]), tuple(named.barycentric[i]))
            specs.append(point)
            pix.append(xy)
        pts = parse_points(specs, rig.n_vertices, len(rig.faces))
        rows.append(point_rows(rig.binding, pts, rig.faces))
        pixels.append(as_points("point mark pixels", pix, (len(pts), 2)))
        kind += ["point"] * len(pts)
    if not rows:
        L = lat.n_vertices
        empty = sp.csr_matrix((0, L))
        return _Marks(sp.csr_matrix((0, system.n_unknowns)), empty, np.zeros((0, 2)), ())
    R = sp.csr_matrix(sp.vstack(rows))
    return _Marks(system.lattice_rows(R), R, np.concatenate(pixels), tuple(kind))


def _joint_binding(lat: Lattice, sk: Skeleton, joints: np.ndarray) -> Binding:
    """The material points of ``joints`` (K,) in the lattice: their rest positions bound in
    the copy of their cell whose bone is nearest the joint in the skeleton (the joint's own,
    else the nearest ancestor, else a descendant): where cells are copied (a mannequin's
    pelvis and thigh shells overlap), the joint's own part is what holds it."""
    b = lat.bind(sk.rest_positions[joints], clamp=True)
    # copies of a cell have the same nodes
    key = np.sort(lat.nodes[lat.tets], axis=1)
    _, group = np.unique(key, axis=0, return_inverse=True)
    group = group.reshape(-1)
    cells = b.cells.copy()
    for k, (j, c) in enumerate(zip(joints, b.cells, strict=True)):
        copies = np.flatnonzero(group == group[c])
        if copies.size > 1:
            cost = [_tree_distance(sk.parents, int(j), int(lat.cell_bones[q])) for q in copies]
            cells[k] = copies[int(np.argmin(cost))]
    return Binding(cells, b.bary, lat.tets[cells], lat.n_vertices, b.clamped)


def _tree_distance(parents: np.ndarray, j: int, bone: int) -> float:
    """Steps from joint ``j`` up to ``bone`` (an ancestor, or j itself), or down to it plus ½
    (a descendant: the part beyond the joint), or a large number for an unrelated bone."""
    def chain(x: int) -> list[int]:
        out = [x]
        while parents[out[-1]] >= 0:
            out.append(int(parents[out[-1]]))
        return out
    up = chain(j)
    if bone in up:
        return float(up.index(bone))
    down = chain(bone)
    if j in down:
        return down.index(j) + 0.5
    return 1e6


def _contour_distance(sil: ModelSilhouette, boundary: np.ndarray) -> float:
    """Mean distance (pixels) from the figure's boundary points to the boundary of the
    model's projected mask (both traced at level ½)."""
    model = mask_boundary_points(sil.mask)
    if model.shape[0] == 0 or boundary.shape[0] == 0:
        return float("inf")
    d, _ = cKDTree(model).query(boundary)
    return float(d.mean())
