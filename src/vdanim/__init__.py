"""vdanim — sketch-driven, view-dependent 3D character animation.

An implementation of Chaudhuri, Kalra & Banerjee, *A System for View-Dependent Animation*
(Eurographics 2004): recover a camera from 2D–3D joint correspondences clicked on a sketch,
pose the skeleton by view-dependent inverse kinematics, deform the mesh by direct free-form
deformation of an enclosing tetrahedral lattice, and blend the resulting key deformations over
a view sphere (Rademacher 1999) as the camera moves.

Glossary of array names
-----------------------
Short names follow the papers; shapes are always given in the docstrings that use them.

================  ==================  ==================================================
name              shape               meaning
================  ==================  ==================================================
``V``             (V, 3) float        mesh vertex positions, world, metres
``F``             (F, 3) int          triangle vertex indices
``J``             int                 number of joints; joint data is indexed by number
``names``         list[str] (J)       joint names, beside every per-joint array
``parents``       (J,) int            parent of each joint, ``parents[i] < i``, root −1
``P``             (3, 4) float        camera, homogeneous world → homogeneous pixels
``K, R, t``       (3,3) (3,3) (3,)    intrinsics, world→camera rotation, translation
``x``             (N, 2) float        image points, pixels (x right, y down, top-left)
``X``             (N, 3) float        world points; ``Xh`` (N, 4) homogeneous
``v``             (J, 3) float        exponential-map rotation vectors, radians
``q``             (..., 4) float      unit quaternions in (w, x, y, z) order
``L``             (L, 3) float        lattice vertex positions
``T``             (T, 4) int          tetrahedra (lattice cells), indices into ``L``
``B``             (V, L) sparse       barycentric binding of mesh to lattice vertices
``W``             (L, J) float        bone weights of lattice vertices (rows sum to 1)
``skin_joints``   (V, K) int          the K joints (bones) that move each mesh vertex
``skin_weights``  (V, K) float        their weights, ≥ 0, rows sum to 1
``bc``            (N, 4) float        barycentric coordinates in a tetrahedron
================  ==================  ==================================================

Conventions (each pinned by a test named ``test_convention_*``)
---------------------------------------------------------------
- **World**: right-handed, +Y up, metres, the character facing +Z (glTF's convention).
- **Image**: pixels, origin at the top-left *corner* of the sketch, x right, y down: pixel
  ``[row, col]`` covers ``[col, col+1) × [row, row+1)`` and its centre is
  ``(col + ½, row + ½)`` (as a browser reports clicks). Marks are stored in pixels of the
  original image, together with the image size.
- **Camera**: ``P`` (3×4) maps homogeneous world points to homogeneous pixels. Projective
  cameras decompose as ``K [R | t]`` with the camera looking along its +z (x right, y down),
  ``diag(K) > 0`` and ``det R = +1``. Affine cameras have last row (0, 0, 0, 1).
- **Viewpoint**: the unit vector from the target (the skeleton root) toward the camera centre,
  or toward the centre at infinity for affine cameras. This is what the view sphere stores.
- **Rotations**: exponential-map vectors (Grassia 1998) for joint state, reparametrised near
  |v| = π; unit quaternions in (w, x, y, z) order for interpolation; rotation matrices act on
  column vectors (``x' = R @ x``).
- **Skeleton**: joints in topological order (parent before child), root parent −1, rest local
  transforms (4×4) relative to the parent. A joint's world transform is
  ``W[i] = W[parents[i]] @ rest_local[i] @ Rot(v[i])``; the root's translation is the pose's
  root position.
- **Arrays**: ``(N, 3)`` float64 points in the core, ``(F, 3)`` int triangles, ``(T, 4)`` int
  tetrahedra, ``(N, 4)`` barycentric coordinates.
- **Errors**: bad input raises a subclass of :class:`ValueError` from :mod:`vdanim.errors`
  that says what was wrong and what to do; no ``LinAlgError`` escapes the public API.
"""

__version__ = "0.1.0"
