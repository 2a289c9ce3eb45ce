"""Direct free-form deformation through a tetrahedral lattice (Hsu, Hughes & Kaufman 1992,
"Direct manipulation of free-form deformations", with the tetrahedral barycentric basis of
paper §4.3.2), and its radial decay.

Array forms: the mesh is ``M = B L`` with ``B (V, L)`` the sparse barycentric binding
(:mod:`vdanim.lattice.binding`). Constrained points are mesh vertices (int) or surface points
(:class:`SurfacePoint`: a face and barycentric coordinates in it); their lattice rows
``B_S (S, L)`` are the rows of B, or the barycentric combination of the face vertices' rows.

**Solve (HHK92 §3).** To move the points by ``D (S, 3)`` the lattice moves by the
minimum-norm ``ΔL = B_S⁺ D`` (Moore–Penrose pseudo-inverse, through the SVD of B_S restricted
to the lattice vertices it touches). When B_S has full row rank the points land exactly on
their targets; otherwise ΔL is the minimum-norm least-squares solution. Every mesh vertex
then moves by ``B ΔL`` — the whole cells around the points follow.

**Copies of a lattice node.** A lattice that follows an artist's skin copies cells where
they hold independently skinned parts (:mod:`vdanim.lattice.skin_fit`); copies that are joined
are one lattice vertex, so they always move together and no connected mesh piece tears.
Copies that are split may be moved as one unknown too: with ``unknowns`` (L,) (see
:meth:`vdanim.lattice.Lattice.unknowns`) the solve is over ``B_S E`` with E (L, G) the 0/1
expansion of the G unknowns to the lattice vertices, ``ΔL = E (B_S E)⁺ D`` — the
minimum-norm change of the unknowns, i.e. of the lattice nodes, as on a lattice without
copies.

**Radial decay (paper §4.3.2).** Vertex j's move is damped to ``w_j · (B ΔL)_j`` with
``w_j = max_s φ(‖x_j − x_s‖ / r)`` over the moved points s; as φ decreases, that is φ of the
distance to the nearest moved point. φ is Wendland's C² function ``φ(t) = (1 − t)⁴ (4t + 1)``
for t < 1 and 0 beyond (Wendland 1995), so φ(0) = 1 and a vertex at distance ≥ r does not
move at all. The default radius is one lattice cell (:attr:`Lattice.cell_size`). The decay
changes the points' own parametrisation to ``w ∘ B``, so the solve uses those damped rows and
the constrained points still land exactly on their targets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from vdanim.errors import DegenerateInputError, InputError, as_int, as_number, as_points
from vdanim.lattice.binding import Binding
from vdanim.tolerances import tol

__all__ = [
    "SurfacePoint",
    "RadialDecay",
    "DECAY_FUNCTIONS",
    "DffdSolver",
    "DffdSolution",
    "parse_points",
    "point_coefficients",
    "point_rows",
    "check_in_front",
    "point_positions",
    "decay_weights",
    "resolve_decay",
    "solve_dffd",
    "displacement",
]

#: decay functions φ(t), t = distance / radius ∈ [0, 1): φ(0) = 1, φ(1) = 0, decreasing
DECAY_FUNCTIONS = ("wendland", "smoothstep", "linear")


@dataclass(frozen=True)
class SurfacePoint:
    """A point on the mesh surface: ``face`` (int) and ``bary`` (3,) barycentric coordinates
    in that triangle (≥ 0, summing to 1)."""

    face: int
    bary: tuple[float, float, float]

    def __post_init__(self) -> None:
        face = as_int("surface point face", self.face, minimum=0)
        try:
            b = np.asarray(self.bary, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise InputError(f"a surface point needs 3 barycentric coordinates, got "
                             f"{self.bary!r}") from None
        if b.shape != (3,) or not np.all(np.isfinite(b)):
            raise InputError(f"a surface point needs 3 finite barycentric coordinates, got {b}")
        if np.any(b < -1e-9) or abs(b.sum() - 1.0) > 1e-6:
            raise InputError(f"surface point barycentric coordinates {b.tolist()} must be ≥ 0 "
                             "and sum to 1")
        object.__setattr__(self, "face", face)
        object.__setattr__(self, "bary", tuple(float(x) for x in b))


@dataclass(frozen=True)
class RadialDecay:
    """Radial decay of a DFFD move: ``radius`` in metres, ``function`` one of
    :data:`DECAY_FUNCTIONS` (``"wendland"`` (1 − t)⁴(4t + 1), ``"smoothstep"`` 1 − 3t² + 2t³,
    ``"linear"`` 1 − t)."""

    radius: float
    function: str = "wendland"

    def __post_init__(self) -> None:
        try:
            r = as_number("decay radius", self.radius, positive=True)
        except InputError:
            raise InputError(f"decay radius must be a positive length in metres, got "
                             f"{self.radius!r}") from None
        if self.function not in DECAY_FUNCTIONS:
            raise InputError(f"unknown decay function {self.function!r}; choose one of "
                             f"{', '.join(DECAY_FUNCTIONS)}")
        object.__setattr__(self, "radius", r)

    def phi(self, t: np.ndarray) -> np.ndarray:
        """φ(t) for t = distance / radius (any shape); 0 for t ≥ 1."""
        t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
        if self.function == "wendland":
            out = (1.0 - t) ** 4 * (4.0 * t + 1.0)
        elif self.function == "smoothstep":
            out = 1.0 - t * t * (3.0 - 2.0 * t)
        else:
            out = 1.0 - t
        return np.where(t < 1.0, out, 0.0)


def resolve_decay(decay: Any, cell_size: float) -> RadialDecay | None:
    """None/False → no decay; True → Wendland with radius one cell; a number → Wendland with
    that radius (metres); a :class:`RadialDecay` as is."""
    if decay is None or decay is False or decay is np.False_:
        return None
    if decay is True or decay is np.True_:
        return RadialDecay(cell_size)
    if isinstance(decay, RadialDecay):
        return decay
    if isinstance(decay, int | float | np.floating | np.integer):
        return RadialDecay(float(decay))
    raise InputError(f"decay must be None, True, a radius in metres or a RadialDecay, "
                     f"got {type(decay).__name__}")


# --- constrained points ---------------------------------------------------------------------
def parse_points(points: Sequence[Any] | np.ndarray, n_vertices: int,
                 n_faces: int | None = None) -> list[int | SurfacePoint]:
    """Normalise point specs: an int (mesh vertex), a :class:`SurfacePoint`, or a
    ``(face, (b0, b1, b2))`` pair."""
    if isinstance(points, np.ndarray) and points.dtype.kind in "iu":
        points = points.reshape(-1).tolist()
    out: list[int | SurfacePoint] = []
    for k, p in enumerate(points):
        if isinstance(p, SurfacePoint):
            sp_ = p
        elif isinstance(p, int | np.integer) and not isinstance(p, bool):
            if not 0 <= int(p) < n_vertices:
                raise InputError(f"point {k}: mesh vertex {int(p)} out of range "
                                 f"0..{n_vertices - 1}")
            out.append(int(p))
            continue
        elif isinstance(p, Sequence) and len(p) == 2 and np.ndim(p[0]) == 0 \
                and np.shape(p[1]) == (3,):
            sp_ = SurfacePoint(p[0], tuple(p[1]))
        else:
            raise InputError(f"point {k} must be a mesh vertex index, a SurfacePoint or "
                             f"(face, (b0, b1, b2)); got {p!r}")
        if n_faces is None:
            raise InputError(f"point {k} is a surface point: pass the mesh faces")
        if not 0 <= sp_.face < n_faces:
            raise InputError(f"point {k}: face {sp_.face} out of range 0..{n_faces - 1}")
        out.append(sp_)
    if not out:
        raise InputError("no points to move")
    return out


def point_coefficients(points: Sequence[int | SurfacePoint], n_vertices: int,
                       faces: np.ndarray | None = None) -> sp.csr_matrix:
    """(S, V) sparse: each point as a combination of mesh vertices (a vertex is its own
    unit row; a surface point is its barycentric coordinates on its face's vertices)."""
    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    verts = [(k, p) for k, p in enumerate(points) if not isinstance(p, SurfacePoint)]
    surf = [(k, p) for k, p in enumerate(points) if isinstance(p, SurfacePoint)]
    if verts:
        k, v = zip(*verts, strict=True)
        rows.append(np.asarray(k))
        cols.append(np.asarray(v))
        vals.append(np.ones(len(k)))
    if surf:
        if faces is None:
            raise InputError("surface points need the mesh faces")
        F = np.asarray(faces, dtype=np.int64)
        k = np.asarray([s[0] for s in surf])
        f = np.asarray([s[1].face for s in surf])
        b = np.asarray([s[1].bary for s in surf])
        rows.append(np.repeat(k, 3))
        cols.append(F[f].ravel())
        vals.append(b.ravel())
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(len(points), n_vertices))


def point_positions(points: Sequence[int | SurfacePoint], vertices: np.ndarray,
                    faces: np.ndarray | None = None) -> np.ndarray:
    """(S, 3) positions of the points on a mesh with ``vertices`` (V, 3)."""
    V = np.asarray(vertices, dtype=np.float64)
    return np.asarray(point_coefficients(points, V.shape[0], faces) @ V)


def point_rows(binding: Binding, points: Sequence[int | SurfacePoint],
               faces: np.ndarray | None = None,
               vertex_weights: np.ndarray | None = None) -> sp.csr_matrix:
    """(S, L) lattice rows of the points: ``C · diag(w) · B`` with C from
    :func:`point_coefficients` and w the decay weights (all 1 when None)."""
    C = point_coefficients(points, binding.n_points, faces)
    B = binding.matrix
    if vertex_weights is not None:
        B = sp.diags(np.asarray(vertex_weights, dtype=np.float64)) @ B
    return sp.csr_matrix(C @ B)


def decay_weights(vertices: np.ndarray, centres: np.ndarray, decay: RadialDecay,
                  pinned: np.ndarray | None = None) -> np.ndarray:
    """(V,) ``w_j = max_s φ(‖x_j − c_s‖ / r)`` for mesh ``vertices`` (V, 3) and moved points
    ``centres`` (S, 3); vertices in ``pinned`` (moved vertices themselves) get 1."""
    X = np.asarray(vertices, dtype=np.float64)
    c = np.asarray(centres, dtype=np.float64)
    d, _ = cKDTree(c).query(X, k=1, distance_upper_bound=decay.radius)
    w = decay.phi(np.where(np.isfinite(d), d / decay.radius, 1.0))
    if pinned is not None:
        w[np.asarray(pinned, dtype=np.int64)] = 1.0
    return w


# --- the solve ------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DffdSolution:
    """offsets: (L, 3) lattice displacement ΔL, metres. vertex_weights: (V,) decay weights
    (None without decay). residuals: (S,) metres, distance between where each point went and
    its target. rank: rank of the point rows. exact: every residual below tolerance."""

    offsets: np.ndarray
    vertex_weights: np.ndarray | None
    residuals: np.ndarray
    rank: int
    exact: bool


class DffdSolver:
    """The pseudo-inverse of the point rows ``B_S (S, L)``, factored once (SVD over the
    unknowns the rows touch), then :meth:`solve` per right-hand side.

    unknowns: (L,) int, optional — lattice vertices with the same number move as one
    unknown (copies of one lattice node, :meth:`vdanim.lattice.Lattice.unknowns`): the solve
    is then over the columns ``B_S E`` with E (L, G) the 0/1 expansion of unknowns to
    lattice vertices, and ΔL = E (B_S E)⁺ D, the minimum-norm change of the unknowns. None:
    every lattice vertex is its own unknown.
    damping: ε ≥ 0 of the damped solution ``B_Sᵀ (B_S B_Sᵀ + ε I)⁻¹ D`` (0 = the exact
    minimum-norm one); singular values below ``tol.rank · σ_max`` count as zero.
    """

    def __init__(self, rows: sp.spmatrix, damping: float = 0.0,
                 unknowns: np.ndarray | None = None) -> None:
        if not sp.issparse(rows):
            rows = as_points("rows", rows, (None, None))
        R = sp.csr_matrix(rows, dtype=np.float64)
        if R.shape[0] == 0:
            raise InputError("no points to move")
        if R.nnz and not np.all(np.isfinite(R.data)):
            raise InputError("the point rows contain NaN or inf")
        damping = as_number("damping", damping, nonnegative=True)
        self.n_lattice = R.shape[1]
        self._rows = R
        if unknowns is None:
            self._group = None
            cols = np.unique(R.indices)
            A = R[:, cols].toarray()                               # (S, m), m ≤ 4S
        else:
            g = np.asarray(unknowns)
            if g.shape != (self.n_lattice,) or g.dtype.kind not in "iu" or \
                    (g.size and g.min() < 0):
                raise InputError(f"unknowns must be ({self.n_lattice},) non-negative ints, "
                                 f"got {g.dtype} {g.shape}")
            g = g.astype(np.int64)
            # the unknowns the rows touch, and the rows summed over each one's vertices
            touched = np.unique(g[R.indices])
            local = np.searchsorted(touched, g[R.indices])
            Rc = sp.csr_matrix((R.data, local, R.indptr), shape=(R.shape[0], touched.size))
            A = Rc.toarray()                                        # duplicates summed
            self._group = g
            cols = touched
        self.cols = cols
        self.A = A
        try:
            U, s, Vt = np.linalg.svd(A, full_matrices=False)
        except np.linalg.LinAlgError:
            raise DegenerateInputError("the DFFD system could not be factored (SVD did not "
                                       "converge); check the points for NaN") from None
        smax = s[0] if s.size else 0.0
        if smax <= tol.zero:
            raise DegenerateInputError("the points to move have no lattice influence")
        keep = s > tol.rank * smax
        self.rank = int(keep.sum())
        s = s[keep]
        self._U = U[:, keep]
        self._V = Vt[keep].T
        self._sinv = s / (s * s + damping) if damping else 1.0 / s

    @property
    def n_points(self) -> int:
        return int(self.A.shape[0])

    def solve(self, D: np.ndarray) -> np.ndarray:
        """(L, 3) lattice displacement for point displacements ``D`` (S, 3)."""
        D = as_points("displacements", D, (self.n_points, 3))
        sub = self._V @ (self._sinv[:, None] * (self._U.T @ D))
        out = np.zeros((self.n_lattice, 3))
        if self._group is None:
            out[self.cols] = sub
        else:                                   # every vertex of a touched unknown moves
            pos = np.searchsorted(self.cols, self._group)
            hit = (pos < self.cols.size) & (self.cols[np.minimum(pos, self.cols.size - 1)]
                                            == self._group)
            out[hit] = sub[pos[hit]]
        return out

    def apply(self, offsets: np.ndarray) -> np.ndarray:
        """(S, 3) how far the points move when the lattice moves by ``offsets`` (L, 3):
        ``B_S ΔL``."""
        return np.asarray(self._rows @ as_points("offsets", offsets, (self.n_lattice, 3)))


def solve_dffd(
    binding: Binding,
    points: Sequence[Any],
    targets: np.ndarray,
    vertices: np.ndarray,
    *,
    faces: np.ndarray | None = None,
    decay: Any = None,
    cell_size: float | None = None,
    damping: float = 0.0,
    unknowns: np.ndarray | None = None,
) -> DffdSolution:
    """Move mesh ``points`` to ``targets`` (S, 3) by the minimum-norm lattice displacement.

    binding: the mesh's binding. points: mesh vertex indices and/or surface points (see
    :func:`parse_points`). vertices: (V, 3) the mesh as it is now (``binding.apply`` of the
    current lattice), from which the points' positions and the decay distances are taken.
    decay: see :func:`resolve_decay` (its default radius is ``cell_size``).
    unknowns: (L,) int, lattice vertices that move as one (see :class:`DffdSolver`; e.g.
    ``lattice.unknowns("limbs", skeleton)``, as :func:`vdanim.deform.deform_to_sketch`
    does); None: each lattice vertex on its own.
    Returns a :class:`DffdSolution`; the mesh moves by :func:`displacement`.
    """
    V = as_points("vertices", vertices, (binding.n_points, 3))
    F = None if faces is None else np.asarray(faces, dtype=np.int64)
    pts = parse_points(points, binding.n_points, None if F is None else F.shape[0])
    X = as_points("targets", targets, (len(pts), 3))
    E = point_positions(pts, V, F)
    dec = resolve_decay(decay, cell_size if cell_size is not None else 1.0)
    if decay is True and cell_size is None:
        raise InputError("decay=True needs cell_size (the default radius); give a radius")
    w = None
    if dec is not None:
        pinned = np.asarray([p for p in pts if not isinstance(p, SurfacePoint)], dtype=np.int64)
        w = decay_weights(V, E, dec, pinned)
    solver = DffdSolver(point_rows(binding, pts, F, w), damping, unknowns)
    dL = solver.solve(X - E)
    res = np.linalg.norm(solver.apply(dL) - (X - E), axis=1)
    scale = max(float(np.abs(X - E).max(initial=0.0)), float(np.ptp(V, axis=0).max()), 1.0)
    return DffdSolution(dL, w, res, solver.rank, bool(np.all(res <= 1e-9 * scale)))


def displacement(binding: Binding, offsets: np.ndarray,
                 vertex_weights: np.ndarray | None = None) -> np.ndarray:
    """(V, 3) how the mesh moves for lattice offsets (L, 3): ``w ∘ (B ΔL)``."""
    d = binding.apply(offsets)
    if vertex_weights is not None:
        d = d * np.asarray(vertex_weights, dtype=np.float64)[:, None]
    return d


def check_in_front(camera: Any, points: np.ndarray, what: str = "point") -> None:
    """Raise :class:`DegenerateInputError` for points (N, 3) behind a projective camera: they
    project onto their marks only through the sign ambiguity of homogeneous coordinates."""
    if camera.is_affine:
        return
    C = camera.center()
    depth = (points - C[:3] / C[3]) @ camera.forward()
    behind = np.flatnonzero(depth <= 0)
    if behind.size:
        raise DegenerateInputError(
            f"mark {', '.join(str(int(k)) for k in behind[:6])}: the {what} lies behind the "
            "camera (depth ≤ 0); check the camera and the marks")
