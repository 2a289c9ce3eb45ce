"""Offscreen frames of a mesh ``V (V, 3)``, ``F (F, 3)`` seen through a camera ``P (3, 4)``.

:class:`Renderer` owns the GPU buffers and framebuffers for one frame size and reuses them
across frames: per frame it recomputes normals (:mod:`vdanim.render.normals`), uploads the
vertex buffer, draws the geometry pass (back faces of closed parts culled,
:mod:`vdanim.render.culling`) — straight into the frame for an opaque model, else into a
texture — then the outline (or composite) pass in bands around the projected mesh, and the
overlays, and reads the frame back as an ``(H, W, 3)`` uint8 array in numpy row order
(row 0 = top).

Looks (``style``):

- ``"toon"``: cel shading in three tone bands (shadow, mid, lit) plus a small specular band,
  with dark silhouette, inner-contour and crease outlines of ``outline_px`` pixels.
- ``"plain"``: smooth Lambert + hemisphere + Blinn shading, no outlines (silhouette softened).

The key light sits above-left of the camera, toward the viewer, so the lighting reads the same
from every viewpoint. Overlays (always in front): the skeleton (bones as lines, joints as
dots), the lattice (edges), and a background image — the sketch, with the model semi-
transparent (``overlay_alpha``) or outline-only (``overlay_alpha=0``) over it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from vdanim.errors import InputError, as_points
from vdanim.render.camera_gl import GLCamera, camera_matrix, gl_camera
from vdanim.render.culling import cull_order
from vdanim.render.frame_helpers import (
    background_image,
    box_corners,
    depth_slope_coefficients,
    key_light,
    lattice_arrays,
    rgb,
    set_uniform,
    skeleton_arrays,
    write,
)
from vdanim.render.gl import gl_context, programs, renderer_name, signals_held
from vdanim.render.normals import vertex_face_matrix, vertex_normals

__all__ = ["Renderer", "STYLES", "PALETTE"]

STYLES = ("toon", "plain")

#: Default colours, linear 0–1 RGB(A).
PALETTE: dict[str, tuple[float, ...]] = {
    "model": (0.96, 0.68, 0.47),         # warm apricot
    "shadow_tint": (0.60, 0.50, 0.68),   # cool violet shadows (multiplies the model colour)
    "outline": (0.10, 0.08, 0.11),
    "background": (0.95, 0.94, 0.91),    # warm paper
    "bone": (0.12, 0.40, 0.82, 0.95),
    "joint_fill": (1.0, 1.0, 1.0, 1.0),
    "joint_edge": (0.12, 0.40, 0.82, 1.0),
    "lattice": (0.10, 0.58, 0.40, 0.75),
}

#: overlay sizes, pixels
BONE_HALFWIDTH = 1.25
JOINT_RADIUS = 4.0
JOINT_BORDER = 1.5
LATTICE_HALFWIDTH = 0.6
#: inner contour when the depth jumps by more than this fraction of the mesh's diagonal
DEPTH_JUMP_FRACTION = 0.02
#: model opacity over a background image when ``overlay_alpha`` is not given
DEFAULT_OVERLAY_ALPHA = 0.55
#: the screen-space passes run in horizontal bands at least this high (pixels), each over the
#: projected mesh's extent in it (:meth:`Renderer._screen_rects`)
BAND_PX = 24


class Renderer:
    """Renders frames of ``width × height`` pixels; reuse one instance for a whole animation.

    ``outline_px``: total width of toon outlines, pixels (default 2). ``cull``: cull the back
    faces of closed, consistently wound parts of the mesh (:mod:`vdanim.render.culling`;
    the same picture at about half the triangle set-up cost); False draws every face
    two-sided (for a mesh a deformation turns inside out). The GL context is shared
    by every renderer in the process (:func:`vdanim.render.gl.gl_context`); raises
    :class:`vdanim.render.gl.RenderBackendError` when OpenGL is unavailable. Call
    :meth:`close` (or use ``with``) to free the GPU memory.
    """

    def __init__(self, width: int = 1280, height: int = 720, *, outline_px: float = 2.0,
                 cull: bool = True):
        if int(width) != width or int(height) != height or width < 1 or height < 1:
            raise InputError(f"frame size must be positive integers, got {width}×{height}")
        if not 0.0 <= outline_px <= 2.0:
            raise InputError(f"outline_px must be in [0, 2] pixels, got {outline_px}")
        self.width, self.height = int(width), int(height)
        self.outline_px = float(outline_px)
        self.cull = bool(cull)
        ctx = gl_context()
        limit = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
        if max(self.width, self.height) > limit:
            raise InputError(f"frame size {width}×{height} exceeds this GPU's limit of {limit}")
        self._ctx = ctx
        self._prog = programs()
        size = (self.width, self.height)
        self._col = ctx.texture(size, 4)
        self._depth = ctx.depth_texture(size)
        self._depth.compare_func = ""  # sample raw depth values, no shadow comparison
        self._geom_fbo = ctx.framebuffer([self._col], self._depth)
        self._out = ctx.renderbuffer(size, 4)
        self._out_fbo = ctx.framebuffer([self._out])
        # the direct path (an opaque model): the mesh is drawn straight into the output,
        # over the background, and the outline pass blends the lines on top
        self._direct_fbo = ctx.framebuffer([self._out], self._depth)
        self._col.filter = (ctx.LINEAR, ctx.LINEAR)
        self._depth.filter = (ctx.NEAREST, ctx.NEAREST)
        for tex in (self._col, self._depth):
            tex.repeat_x = tex.repeat_y = False
        self._bg_tex: Any = None
        self._background_vao = ctx.vertex_array(self._prog["background"], [])
        self._fullscreen = {
            name: ctx.vertex_array(prog, [])
            for name, prog in self._prog.items()
            if name.startswith("composite:") or name == "outline"
        }
        # mesh buffers, grown on demand
        self._vbo = ctx.buffer(reserve=24)
        self._cbo = ctx.buffer(reserve=12)
        self._ibo = ctx.buffer(reserve=12)
        self._mesh_vao = {}
        for name, prog in self._prog.items():
            if name.startswith("mesh:"):
                attrs = [(self._vbo, "3f 3f", "in_pos", "in_nrm")]
                if name.endswith("1"):
                    attrs.append((self._cbo, "3f", "in_col"))
                self._mesh_vao[name] = ctx.vertex_array(prog, attrs, self._ibo)
        self._faces: np.ndarray | None = None        # as given, to recognise the topology
        self._draw_faces: np.ndarray | None = None   # as drawn: cullable first (culling.py)
        self._n_closed = 0
        self._edges: tuple[np.ndarray, np.ndarray] | None = None   # unique mesh edges
        self._incidence: Any = None
        self._colors: np.ndarray | None = None
        # overlay buffers
        self._ovbo = ctx.buffer(reserve=12)
        self._oibo = ctx.buffer(reserve=8)
        self._line_vao = ctx.vertex_array(
            self._prog["lines"], [(self._ovbo, "3f", "in_pos")], self._oibo
        )
        self._dot_vao = ctx.vertex_array(self._prog["dots"], [(self._ovbo, "3f", "in_pos")])
        self.last_camera: GLCamera | None = None

    # ------------------------------------------------------------------ public API

    @property
    def info(self) -> str:
        """The OpenGL renderer in use (``llvmpipe …`` on CPU, the GPU's name otherwise)."""
        return renderer_name()

    def render(
        self,
        vertices: object,
        faces: object,
        camera: object,
        *,
        style: str = "toon",
        color: object = None,
        background: object = None,
        overlay_alpha: float | None = None,
        skeleton: object = None,
        lattice: object = None,
        outline: bool | None = None,
        outline_color: object = None,
        image_size: tuple[int, int] | None = None,
        near: float | None = None,
        far: float | None = None,
    ) -> np.ndarray:
        """Render one frame; returns an (H, W, 3) uint8 image, row 0 at the top.

        ``vertices``: (V, 3) world positions, metres. ``faces``: (F, 3) int (F may be 0).
        ``camera``: a ``Camera`` (anything with ``.P``) or a (3, 4) matrix, homogeneous world →
        homogeneous pixels of an image of ``image_size`` (w, h) pixels, origin at its top-left
        corner; that image is what the frame shows, scaled to the renderer's size.
        ``image_size`` defaults to ``camera.image_size`` if the camera has one, else to the
        background image's size when one is given, else to the renderer's (width, height);
        its aspect ratio must match the renderer's.
        ``style``: ``"toon"`` or ``"plain"``. ``color``: RGB (3,) or per-vertex (V, 3) in
        [0, 1]; default :data:`PALETTE` ``["model"]``. ``background``: None (paper colour), an
        RGB colour (3,), or an image (h, w[, 3|4]) uint8 or float in [0, 1] — the sketch —
        stretched to the frame.
        ``overlay_alpha``: opacity of the model's fill, 0 (outline only) – 1 (opaque); default 1,
        or 0.55 over a background image. ``skeleton``: (positions (J, 3), parents (J,)) drawn as
        joints and bones. ``lattice``: (points (L, 3), edges (E, 2)) drawn as edges.
        ``outline``: draw outlines (default: True for toon, False for plain).
        ``outline_color``: RGB (3,) in [0, 1]; default :data:`PALETTE` ``["outline"]`` (over
        a pencil sketch a coloured outline tells the model's line from the drawn one).
        ``near``/``far``: depth range override (see :func:`vdanim.render.camera_gl.depth_range`).
        """
        if style not in STYLES:
            raise InputError(f"style must be one of {STYLES}, got {style!r}")
        V = as_points("vertices", vertices, (None, 3))
        F = self._check_faces(faces, V)
        P = camera_matrix(camera)
        col = rgb("color", PALETTE["model"] if color is None else color, V.shape[0])
        bg_img = None
        bg_col = np.asarray(PALETTE["background"])
        if background is not None:
            b = np.asarray(background)
            if b.ndim == 1:
                bg_col = rgb("background", b)
            else:
                bg_img = background_image(b)
        if image_size is None:
            image_size = getattr(camera, "image_size", None)
        if image_size is None:
            image_size = (
                (bg_img.shape[1], bg_img.shape[0]) if bg_img is not None
                else (self.width, self.height)
            )
        iw, ih = int(image_size[0]), int(image_size[1])
        if iw < 1 or ih < 1:
            raise InputError(f"image_size must be positive, got {image_size}")
        if abs(iw * self.height - ih * self.width) > 0.01 * iw * self.height:
            raise InputError(
                f"image_size {iw}×{ih} has another aspect ratio than the frame "
                f"{self.width}×{self.height}; the picture would be stretched. Use a renderer "
                f"of the image's aspect, e.g. Renderer({self.width}, "
                f"{max(1, round(self.width * ih / iw))})"
            )
        if overlay_alpha is None:
            overlay_alpha = DEFAULT_OVERLAY_ALPHA if bg_img is not None else 1.0
        if not 0.0 <= float(overlay_alpha) <= 1.0:
            raise InputError(f"overlay_alpha must be in [0, 1], got {overlay_alpha}")
        if outline is None:
            outline = style == "toon"
        line_col = rgb("outline_color", PALETTE["outline"] if outline_color is None
                        else outline_color)
        skel = None if skeleton is None else skeleton_arrays(skeleton)
        latt = None if lattice is None else lattice_arrays(lattice)

        # the mesh enters the depth range and the outline pass's scissor box through the 8
        # corners of its bounding box: conservative, and 24k vertices cost nothing extra
        box = box_corners(V) if F.shape[0] else np.zeros((0, 3))
        drawn = [box] + [a[0] for a in (skel, latt) if a is not None]
        cam = gl_camera(P, (iw, ih), np.concatenate(drawn, axis=0), near, far)
        self.last_camera = cam

        direct = bool(outline) and float(overlay_alpha) >= 1.0 and self.outline_px > 0.0
        buf = bytearray(self.width * self.height * 3)
        with signals_held():   # a Ctrl-C comes after the frame, not inside Mesa
            if direct:   # opaque with outlines (the toon look): no composite of the fill
                self._background(self._direct_fbo, bg_img, bg_col)
                X = self._draw_mesh(V, F, col, cam, style, self._direct_fbo)
                self._outline(cam, box, line_col, self._screen_rects(cam, box, X))
            else:
                self._geom_fbo.use()
                self._geom_fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                X = self._draw_mesh(V, F, col, cam, style, self._geom_fbo)
                self._composite(cam, box, bg_img, bg_col, float(overlay_alpha),
                                bool(outline), line_col, self._screen_rects(cam, box, X))
            self._draw_overlays(cam, skel, latt)
            self._out_fbo.read_into(buf, components=3)
        return np.frombuffer(buf, dtype=np.uint8).reshape(self.height, self.width, 3)

    def close(self) -> None:
        """Free this renderer's GPU objects (the shared context stays)."""
        for obj in (
            *self._mesh_vao.values(), self._line_vao, self._dot_vao, *self._fullscreen.values(),
            self._background_vao, self._vbo,
            self._cbo, self._ibo, self._ovbo, self._oibo, self._geom_fbo, self._out_fbo,
            self._direct_fbo, self._col, self._depth, self._out, self._bg_tex,
        ):
            if obj is not None:
                obj.release()
        self._bg_tex = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ passes

    def _check_faces(self, faces: object, V: np.ndarray) -> np.ndarray:
        """``faces`` checked; on a new topology, ordered for culling (:mod:`culling`), the
        index buffer and the normals' incidence matrix rebuilt. Returns the faces as drawn."""
        n_vertices = V.shape[0]
        F = np.asarray(faces)
        if F.ndim != 2 or F.shape[1] != 3 or (F.size and F.dtype.kind not in "iu"):
            raise InputError(f"faces must be ints of shape (F, 3), got {F.dtype} {F.shape}")
        cached = self._faces
        if (
            cached is not None and cached.shape == F.shape and self._incidence is not None
            and self._incidence.shape[0] == n_vertices and np.array_equal(cached, F)
        ):
            return self._draw_faces
        if F.size and (F.min() < 0 or F.max() >= n_vertices):
            raise InputError(f"faces must index the {n_vertices} vertices (0 … {n_vertices - 1})")
        self._faces = np.array(F, copy=True)
        order = cull_order(F, V)
        self._draw_faces, self._n_closed = order.faces, order.n_closed if self.cull else 0
        self._incidence = vertex_face_matrix(order.faces, n_vertices)
        e = np.sort(np.concatenate([order.faces[:, [0, 1]], order.faces[:, [1, 2]],
                                    order.faces[:, [2, 0]]]), axis=1).astype(np.int64)
        e = np.unique(e[:, 0] * n_vertices + e[:, 1])
        self._edges = ((e // n_vertices).astype(np.int32), (e % n_vertices).astype(np.int32))
        write(self._ibo, order.faces)
        self._colors = None
        return self._draw_faces

    def _background(self, fbo: Any, bg_img: np.ndarray | None, bg_col: np.ndarray) -> None:
        """Clear ``fbo`` (colour and depth) and put the background in its colour buffer."""
        ctx = self._ctx
        fbo.use()
        ctx.scissor = None
        fbo.clear(*(float(c) for c in bg_col), 1.0, depth=1.0)
        if bg_img is not None:
            ctx.enable_only(0)
            self._background_image(bg_img)

    def _background_image(self, bg_img: np.ndarray) -> None:
        """Draw ``bg_img`` (h, w, 3) uint8 stretched over the bound framebuffer."""
        ctx = self._ctx
        h, w = bg_img.shape[:2]
        if self._bg_tex is None or self._bg_tex.size != (w, h):
            if self._bg_tex is not None:
                self._bg_tex.release()
            self._bg_tex = ctx.texture((w, h), 3)
            self._bg_tex.filter = (ctx.LINEAR, ctx.LINEAR)
            self._bg_tex.repeat_x = self._bg_tex.repeat_y = False
        self._bg_tex.write(bg_img)
        self._bg_tex.use(2)
        bgp = self._prog["background"]
        bgp["u_bg"].value = 2
        bgp["u_viewport"].value = (float(self.width), float(self.height))
        self._background_vao.render(vertices=3)

    def _draw_mesh(
        self, V: np.ndarray, F: np.ndarray, col: np.ndarray, cam: GLCamera, style: str,
        fbo: Any,
    ) -> np.ndarray:
        """The geometry pass into ``fbo`` (already cleared): the faces of closed components
        with back faces culled, the others two-sided. Returns the vertices as uploaded,
        (V, 3) float32."""
        ctx = self._ctx
        fbo.use()
        if F.shape[0] == 0:
            return np.zeros((0, 3), np.float32)
        vb = np.empty((V.shape[0], 6), dtype=np.float32)   # interleaved position, normal
        vb[:, :3] = V
        vb[:, 3:] = vertex_normals(vb[:, :3], F, self._incidence)
        write(self._vbo, vb)
        per_vertex = col.ndim == 2
        name = f"mesh:{int(style == 'toon')}{int(per_vertex)}"
        prog = self._prog[name]
        if per_vertex:
            col32 = np.ascontiguousarray(col, dtype=np.float32)
            if self._colors is None or self._colors.shape != col32.shape or not np.array_equal(
                self._colors, col32
            ):
                write(self._cbo, col32)
                self._colors = col32
        else:
            prog["u_color"].value = tuple(float(c) for c in col)
        prog["u_clip"].write(cam.clip.T.astype("f4").tobytes())
        prog["u_eye"].value = tuple(cam.eye)
        prog["u_light"].value = tuple(key_light(cam))
        set_uniform(prog, "u_shadow_tint", PALETTE["shadow_tint"])
        vao = self._mesh_vao[name]
        n_cull = 3 * self._n_closed
        if n_cull:
            # outward faces wind clockwise in the framebuffer: it holds the picture in numpy
            # row order, mirrored in GL's y (camera_gl.py)
            ctx.enable_only(ctx.DEPTH_TEST | ctx.CULL_FACE)
            ctx.front_face = "cw"
            ctx.cull_face = "back"
            vao.render(vertices=n_cull)
        if F.size > n_cull:
            ctx.enable_only(ctx.DEPTH_TEST)
            vao.render(vertices=F.size - n_cull, first=n_cull)
        ctx.enable_only(0)
        return vb[:, :3]

    def _outline(self, cam: GLCamera, box: np.ndarray, outline_color: np.ndarray,
                 rects: list[tuple[int, int, int, int]]) -> None:
        """The outline pass of the direct path: edges found in the depth buffer, blended
        over the frame, only inside ``rects`` (where the projected mesh is)."""
        if not rects:
            return
        ctx = self._ctx
        name = "outline"
        prog = self._prog[name]
        self._out_fbo.use()
        ctx.enable_only(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        self._depth.use(1)
        self._set_outline_uniforms(prog, cam, box, outline_color)
        for rect in rects:
            ctx.scissor = rect
            self._fullscreen[name].render(vertices=3)
        ctx.scissor = None
        ctx.enable_only(0)

    def _set_outline_uniforms(self, prog: Any, cam: GLCamera, box: np.ndarray,
                              outline_color: np.ndarray) -> None:
        hw = 0.5 * self.outline_px
        set_uniform(prog, "u_z", 1)
        # opacity of a pixel whose differing neighbour is at distance 1 (4-neighbour) or √2:
        # the coverage of a band of half-width hw centred on an edge that lies about half a
        # pixel short of that neighbour, i.e. clamp(hw + 1 − distance)
        set_uniform(prog, "u_outline_weight", (
            float(np.clip(hw, 0.0, 1.0)), float(np.clip(hw + 1.0 - np.sqrt(2.0), 0.0, 1.0))
        ))
        set_uniform(prog, "u_outline_color", tuple(float(c) for c in outline_color))
        set_uniform(prog, "u_dzdd", tuple(depth_slope_coefficients(cam)))
        diag = float(np.linalg.norm(box[-1] - box[0])) if box.shape[0] else 1.0
        set_uniform(prog, "u_depth_jump", DEPTH_JUMP_FRACTION * max(diag, 1e-9))

    def _composite(
        self,
        cam: GLCamera,
        box: np.ndarray,
        bg_img: np.ndarray | None,
        bg_col: np.ndarray,
        fill_alpha: float,
        outline: bool,
        outline_color: np.ndarray,
        rects: list[tuple[int, int, int, int]],
    ) -> None:
        """The composite pass (a translucent model, or no outlines): the background, the
        mesh's colour texture at ``fill_alpha`` over it, and the outlines or the plain look's
        softened silhouette."""
        ctx = self._ctx
        outline = outline and self.outline_px > 0.0
        name = f"composite:{int(outline)}{int(bg_img is not None)}"
        prog = self._prog[name]
        self._out_fbo.use()
        ctx.enable_only(0)
        ctx.scissor = None
        if bg_img is not None:
            self._background_image(bg_img)
        else:
            self._out_fbo.clear(*(float(c) for c in bg_col), 1.0)
        # the pass costs ~10 ns a pixel on llvmpipe: run it only where the model is
        if not rects:
            return
        self._col.use(0)
        self._depth.use(1)
        set_uniform(prog, "u_col", 0)
        set_uniform(prog, "u_bg", 2)
        set_uniform(prog, "u_bg_color", tuple(float(c) for c in bg_col))
        set_uniform(prog, "u_fill_alpha", fill_alpha)
        self._set_outline_uniforms(prog, cam, box, outline_color)
        for rect in rects:
            ctx.scissor = rect
            self._fullscreen[name].render(vertices=3)
        ctx.scissor = None

    def _screen_rects(self, cam: GLCamera, box: np.ndarray, X: np.ndarray
                      ) -> list[tuple[int, int, int, int]]:
        """Scissor boxes (x, y, w, h), window pixels, that hold every pixel the screen-space
        pass can change: the projected mesh ``X`` (V, 3) and the outline's reach around it.

        The mesh's screen box (:meth:`_screen_rect`) is cut into horizontal bands no lower
        than the tallest projected mesh edge (and :data:`BAND_PX`); each band keeps the
        x-range of the vertices in it and in the bands above and below, grown by the
        outline's reach. Every edge then has both ends within one band of any of its points,
        so every triangle — and every silhouette or contour, which runs along triangle
        edges — lies inside the boxes. A standing figure fills ~15 % of its screen box; the
        bands hold ~25 %. The whole box when the bands would not help (few bands, a point
        behind a projective camera).
        """
        rect = self._screen_rect(cam, box)
        if rect is None:
            return []
        if self._edges is None or X.shape[0] == 0:
            return [rect]
        x0, y0, rw, rh = rect
        C = cam.clip[[0, 1, 3]].astype(np.float32)
        clip = X @ C[:, :3].T + C[:, 3]
        w = clip[:, 2]
        if not w.min() > 1e-6:
            return [rect]
        px = (clip[:, 0] / w + 1.0) * (0.5 * self.width)
        py = (clip[:, 1] / w + 1.0) * (0.5 * self.height)
        e0, e1 = self._edges
        tallest = float(np.abs(np.take(py, e0) - np.take(py, e1)).max())
        hb = max(BAND_PX, int(np.ceil(tallest)) + 1)
        nb = -(-rh // hb)
        if nb < 3:
            return [rect]
        cell = 8   # x resolution of the bands' extents, pixels
        cols = -(-self.width // cell)
        # (a product and a cast toward zero: float floor division is ~10× slower; pixels
        # left of or above the box fall in its first column or band either way)
        band = np.clip(((py - y0) * np.float32(1.0 / hb)).astype(np.int32), 0, nb - 1)
        col = np.clip((px * np.float32(1.0 / cell)).astype(np.int32), 0, cols - 1)
        occ = np.zeros((nb, cols), bool)
        occ[band, col] = True
        near = occ.copy()
        near[1:] |= occ[:-1]
        near[:-1] |= occ[1:]
        used = near.any(axis=1)
        first = np.argmax(near, axis=1)
        last = cols - 1 - np.argmax(near[:, ::-1], axis=1)
        rects = []
        for k in np.flatnonzero(used):
            xa = max(x0, int(first[k]) * cell - 3)
            xb = min(x0 + rw, (int(last[k]) + 1) * cell + 3)
            ya, yb = y0 + int(k) * hb, min(y0 + rh, y0 + (int(k) + 1) * hb)
            if xb <= xa or yb <= ya:
                continue
            last_rect = rects[-1] if rects else None
            if last_rect and last_rect[0] == xa and last_rect[2] == xb - xa \
                    and last_rect[1] + last_rect[3] == ya:   # the band above, as wide: merge
                rects[-1] = (xa, last_rect[1], xb - xa, yb - last_rect[1])
            else:
                rects.append((xa, ya, xb - xa, yb - ya))
        return rects

    def _screen_rect(self, cam: GLCamera, box: np.ndarray) -> tuple[int, int, int, int] | None:
        """Scissor box (x, y, w, h) in window pixels (y = image row) around the projected
        points ``box`` (the mesh's box corners; the projection of a convex box in front of the
        camera lies inside its corners' hull), grown by the outline's reach; the whole frame if
        some point is at or behind the plane of a projective camera; None when nothing is
        drawn."""
        if box.shape[0] == 0:
            return None
        full = (0, 0, self.width, self.height)
        C = cam.clip[[0, 1, 3]]
        clip = box @ C[:, :3].T + C[:, 3]
        w = clip[:, 2]
        if not np.all(w > 1e-9):
            return full
        ndc = clip[:, :2] / w[:, None]
        size = np.array([self.width, self.height], dtype=np.float64)
        lo = np.floor((ndc.min(axis=0) + 1.0) * 0.5 * size) - 3
        hi = np.ceil((ndc.max(axis=0) + 1.0) * 0.5 * size) + 3
        lo = np.clip(lo, 0, size).astype(int)
        hi = np.clip(hi, 0, size).astype(int)
        if np.any(hi <= lo):
            return None
        return (int(lo[0]), int(lo[1]), int(hi[0] - lo[0]), int(hi[1] - lo[1]))

    def _draw_overlays(
        self,
        cam: GLCamera,
        skel: tuple[np.ndarray, np.ndarray] | None,
        latt: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        if skel is None and latt is None:
            return
        ctx = self._ctx
        pts = [a[0] for a in (latt, skel) if a is not None]
        X = np.concatenate(pts, axis=0).astype(np.float32)
        n_latt = 0 if latt is None else latt[0].shape[0]
        edges = []
        if latt is not None:
            edges.append(latt[1])
        if skel is not None:
            edges.append(skel[1] + n_latt)
        E = np.concatenate(edges, axis=0).astype(np.int32)
        n_latt_edges = 0 if latt is None else latt[1].shape[0]
        if X.shape[0] == 0:
            return
        write(self._ovbo, X)
        if E.size:
            write(self._oibo, E)
        ctx.enable_only(ctx.BLEND)
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        clip = cam.clip.T.astype("f4").tobytes()
        viewport = (float(self.width), float(self.height))
        lines = self._prog["lines"]
        lines["u_clip"].write(clip)
        lines["u_viewport"].value = viewport
        if latt is not None and n_latt_edges:
            lines["u_halfwidth"].value = LATTICE_HALFWIDTH
            lines["u_color"].value = PALETTE["lattice"]
            self._line_vao.render(self._ctx.LINES, vertices=2 * n_latt_edges, first=0)
        if skel is not None:
            n_bones = skel[1].shape[0]
            if n_bones:
                lines["u_halfwidth"].value = BONE_HALFWIDTH
                lines["u_color"].value = PALETTE["bone"]
                self._line_vao.render(
                    self._ctx.LINES, vertices=2 * n_bones, first=2 * n_latt_edges
                )
            dots = self._prog["dots"]
            dots["u_clip"].write(clip)
            dots["u_viewport"].value = viewport
            dots["u_radius"].value = JOINT_RADIUS
            dots["u_border"].value = JOINT_BORDER
            dots["u_fill"].value = PALETTE["joint_fill"]
            dots["u_edge"].value = PALETTE["joint_edge"]
            self._dot_vao.render(self._ctx.POINTS, vertices=skel[0].shape[0], first=n_latt)
        ctx.enable_only(0)
