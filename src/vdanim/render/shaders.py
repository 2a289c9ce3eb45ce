"""GLSL 3.30 sources of the renderer's three programs.

1. ``MESH``: the geometry pass. Writes the shaded colour (toon bands or smooth) with alpha = 1
   and the depth buffer — straight into the frame over its background (the direct path, an
   opaque model), or into a texture cleared to 0 (premultiplied colour) for the composite.
2. ``COMPOSITE``: a full-screen pass. Background (image or colour), the model's fill at
   ``u_fill_alpha``, and outlines found in screen space from the depth buffer: silhouettes
   (covered vs. empty) and inner contours (depth jumps much larger than the local depth
   slope), one pixel on each side of the edge with a softer diagonal fringe. The direct
   path runs only its outline part (``OUTLINE_ONLY``), blended over the frame.
3. ``LINES`` / ``DOTS``: anti-aliased screen-space lines and disks (geometry shaders expand
   them to quads) for the skeleton and lattice overlays.

Clip coordinates come from :func:`vdanim.render.camera_gl.clip_from_camera`; the framebuffer
holds the image in numpy row order (see that module), so ``gl_FragCoord.y`` grows downward in
the picture.
"""

from __future__ import annotations

#: The mesh programs are compiled with ``#define TOON`` (else plain shading) and
#: ``#define VERTEX_COLOR`` (per-vertex colours; else one ``u_color``) as needed: llvmpipe
#: runs both sides of a uniform branch, and each varying costs in its single-threaded vertex
#: stage, so the variants are separate programs (:func:`vdanim.render.gl.programs`).
MESH_VS = """
in vec3 in_pos;
in vec3 in_nrm;
#ifdef VERTEX_COLOR
in vec3 in_col;
out vec3 v_col;
#endif
uniform mat4 u_clip;     // world -> clip
uniform vec4 u_eye;      // (C, 1) projective, (-forward, 0) affine
out vec3 v_nrm;
out vec3 v_view;
void main() {
    vec4 X = vec4(in_pos, 1.0);
    gl_Position = u_clip * X;
    v_nrm = in_nrm;
    v_view = u_eye.xyz - u_eye.w * in_pos;
#ifdef VERTEX_COLOR
    v_col = in_col;
#endif
}
"""

MESH_FS = """
in vec3 v_nrm;
in vec3 v_view;
#ifdef VERTEX_COLOR
in vec3 v_col;
#else
uniform vec3 u_color;
#endif
uniform vec3 u_light;        // unit vector toward the key light, world
uniform vec3 u_shadow_tint;  // multiplies the base colour in the shadow band
out vec4 o_col;

// a step of half-width one pixel's worth of x, so band edges are anti-aliased
float aastep(float edge, float x) {
    float w = max(fwidth(x), 1e-4);
    return smoothstep(edge - w, edge + w, x);
}

void main() {
    vec3 n = normalize(v_nrm);
    vec3 e = normalize(v_view);
    if (dot(n, e) < 0.0) n = -n;           // two-sided: winding never matters
    vec3 h = normalize(u_light + e);
    float ndl = dot(n, u_light);
#ifdef VERTEX_COLOR
    vec3 base = v_col;
#else
    vec3 base = u_color;
#endif
    vec3 c;
#ifdef TOON
    {
        vec3 shadow = base * u_shadow_tint;
        vec3 mid = base * mix(vec3(0.86), u_shadow_tint, 0.25);
        c = mix(shadow, mid, aastep(0.0, ndl));
        c = mix(c, base, aastep(0.55, ndl));
        float spec = pow(max(dot(n, h), 0.0), 60.0);
        c = mix(c, mix(base, vec3(1.0), 0.55), aastep(0.5, spec) * 0.8);
    }
#else
    {
        float diff = max(ndl, 0.0);
        float hemi = 0.5 + 0.5 * dot(n, normalize(vec3(0.0, 1.0, 0.0)));
        float spec = pow(max(dot(n, h), 0.0), 32.0);
        c = base * (0.22 + 0.18 * hemi + 0.68 * diff) + vec3(0.12 * spec);
    }
#endif
    o_col = vec4(c, 1.0);
}
"""

FULLSCREEN_VS = """
#version 330
// one triangle covering the viewport; no vertex buffer needed
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

#: Compiled with ``#define OUTLINE`` (toon outlines; else the plain silhouette softening) and
#: ``#define BACKGROUND_IMAGE`` as needed: llvmpipe runs both sides of a uniform branch, so the
#: variants are separate programs (see :func:`vdanim.render.gl.programs`). With
#: ``OUTLINE_ONLY`` too it writes only the lines, (outline colour, coverage) to be blended over
#: a frame that already holds the opaque model (the renderer's direct path).
COMPOSITE_FS = """
uniform sampler2D u_col;          // mesh colour, premultiplied: (rgb, 1) covered, 0 empty
uniform sampler2D u_z;            // mesh depth buffer, window z in [0, 1]; 1 = empty
uniform sampler2D u_bg;           // background image (stretched to the frame)
uniform vec3 u_bg_color;
uniform float u_fill_alpha;       // opacity of the model's fill over the background
uniform vec2 u_outline_weight;    // outline opacity for a differing 4- / diagonal neighbour
uniform vec3 u_outline_color;
uniform vec3 u_dzdd;              // dz/d(depth) at window z: u_dzdd.x (u_dzdd.y z + u_dzdd.z)²
uniform float u_depth_jump;       // inner contour when depth jumps by more (world units)
out vec4 o_col;

float maxc(vec4 v) { return max(max(v.x, v.y), max(v.z, v.w)); }

// Edges (0/1 per component) between the centre (window depth zc, covered cc) and four
// neighbours z, with their opposite neighbours zo for the local slope: a silhouette where
// coverage differs, an inner contour where the depth jumps by more than the threshold tz and
// by much more than the slope on the other side. Window z is affine in screen position on a
// plane (it is affine in 1/depth), so a plane's slope is the same on both sides.
vec4 edges(float zc, bool cc, vec4 z, vec4 zo, float tz) {
    bvec4 cov = lessThan(z, vec4(1.0));
    vec4 sil = vec4(notEqual(cov, bvec4(cc)));
    vec4 jump = abs(z - zc);
    vec4 slope = abs(zc - zo) * vec4(lessThan(zo, vec4(1.0)));
    vec4 cont = vec4(greaterThan(jump, max(vec4(tz), 3.0 * slope + 0.5 * tz)));
    return max(sil, cont * vec4(cov) * float(cc));
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec2 size = vec2(textureSize(u_z, 0));
    vec2 uv = gl_FragCoord.xy / size;
#ifndef OUTLINE_ONLY
#ifdef BACKGROUND_IMAGE
    vec3 bg = texture(u_bg, uv).rgb;
#else
    vec3 bg = u_bg_color;
#endif
    vec4 c = texelFetch(u_col, p, 0);
    vec3 col = mix(bg, c.rgb, u_fill_alpha * c.a);
#endif
#ifdef OUTLINE
    // the 3×3 neighbourhood in four gathers: at the texel corner p + o a gather returns the
    // texels at offsets x: (-1, 0), y: (0, 0), z: (0, -1), w: (-1, -1) from p + o
    vec2 q = vec2(p);
    vec4 g00 = textureGather(u_z, q / size);
    vec4 g10 = textureGather(u_z, (q + vec2(1.0, 0.0)) / size);
    vec4 g01 = textureGather(u_z, (q + vec2(0.0, 1.0)) / size);
    vec4 g11 = textureGather(u_z, (q + vec2(1.0, 1.0)) / size);
    float zc = g00.y;
    // 4-neighbours (R, L, D, U) and diagonals (DR, UL, DL, UR); D is +y, down the image
    vec4 z4 = vec4(g10.y, g00.x, g01.y, g00.z);
    vec4 zd = vec4(g11.y, g00.w, g01.x, g10.z);
    // the depth threshold in window z at this pixel: tz = jump · dz/dd(zc)
    float k = u_dzdd.y * zc + u_dzdd.z;
    float tz = u_depth_jump * u_dzdd.x * k * k;
    bool cc = zc < 1.0;
    vec4 e4 = edges(zc, cc, z4, z4.yxwz, tz);
    vec4 ed = edges(zc, cc, zd, zd.yxwz, tz);
    float a = max(maxc(e4) * u_outline_weight.x, maxc(ed) * u_outline_weight.y);
#ifdef OUTLINE_ONLY
    if (a <= 0.0) discard;             // blended over the frame: only the lines are written
    o_col = vec4(u_outline_color, a);
    return;
#else
    col = mix(col, u_outline_color, a);
#endif
#else
    // no outline: soften the silhouette with a [1 2 1]² blur of the premultiplied colour
    vec2 h = 0.5 / size;
    vec4 b = 0.25 * (texture(u_col, uv + h) + texture(u_col, uv - h)
                     + texture(u_col, uv + vec2(h.x, -h.y)) + texture(u_col, uv - vec2(h.x, -h.y)));
    if (c.a < 1.0 && b.a > 0.0) col = mix(bg, b.rgb / b.a, u_fill_alpha * b.a);
    else if (c.a > 0.0 && b.a < 1.0) col = mix(bg, c.rgb, u_fill_alpha * (0.5 + 0.5 * b.a));
#endif
#ifndef OUTLINE_ONLY
    o_col = vec4(col, 1.0);
#endif
}
"""

BACKGROUND_FS = """
#version 330
uniform sampler2D u_bg;   // background image, stretched to the frame
uniform vec2 u_viewport;  // frame size, pixels
out vec4 o_col;
void main() {
    o_col = vec4(texture(u_bg, gl_FragCoord.xy / u_viewport).rgb, 1.0);
}
"""

OVERLAY_VS = """
#version 330
in vec3 in_pos;
uniform mat4 u_clip;
void main() { gl_Position = u_clip * vec4(in_pos, 1.0); }
"""

LINES_GS = """
#version 330
layout(lines) in;
layout(triangle_strip, max_vertices = 4) out;
uniform vec2 u_viewport;     // frame size, pixels
uniform float u_halfwidth;   // pixels
out float g_d;               // signed distance across the line, pixels
void main() {
    vec4 a = gl_in[0].gl_Position, b = gl_in[1].gl_Position;
    if (a.w <= 0.0 || b.w <= 0.0) return;    // an end behind a projective camera
    vec2 pa = (a.xy / a.w * 0.5 + 0.5) * u_viewport;
    vec2 pb = (b.xy / b.w * 0.5 + 0.5) * u_viewport;
    vec2 d = pb - pa;
    float len = length(d);
    if (len < 1e-6) return;
    d /= len;
    vec2 nrm = vec2(-d.y, d.x);
    float r = u_halfwidth + 1.0;
    vec2 ends[2] = vec2[2](pa - d * 0.5, pb + d * 0.5);
    for (int i = 0; i < 2; ++i) {
        for (int s = -1; s <= 1; s += 2) {
            vec2 q = ends[i] + float(s) * r * nrm;
            gl_Position = vec4(q / u_viewport * 2.0 - 1.0, 0.0, 1.0);
            g_d = float(s) * r;
            EmitVertex();
        }
    }
    EndPrimitive();
}
"""

LINES_FS = """
#version 330
in float g_d;
uniform float u_halfwidth;
uniform vec4 u_color;
out vec4 o_col;
void main() {
    float a = clamp(u_halfwidth + 0.5 - abs(g_d), 0.0, 1.0);
    o_col = vec4(u_color.rgb, u_color.a * a);
}
"""

DOTS_GS = """
#version 330
layout(points) in;
layout(triangle_strip, max_vertices = 4) out;
uniform vec2 u_viewport;
uniform float u_radius;      // pixels
out vec2 g_uv;               // offset from the centre, pixels
void main() {
    vec4 a = gl_in[0].gl_Position;
    if (a.w <= 0.0) return;
    vec2 c = (a.xy / a.w * 0.5 + 0.5) * u_viewport;
    float r = u_radius + 1.0;
    for (int j = -1; j <= 1; j += 2) {
        for (int i = -1; i <= 1; i += 2) {
            vec2 o = vec2(float(i), float(j)) * r;
            gl_Position = vec4((c + o) / u_viewport * 2.0 - 1.0, 0.0, 1.0);
            g_uv = o;
            EmitVertex();
        }
    }
    EndPrimitive();
}
"""

DOTS_FS = """
#version 330
in vec2 g_uv;
uniform float u_radius;
uniform float u_border;      // pixels of border ring
uniform vec4 u_fill;
uniform vec4 u_edge;
out vec4 o_col;
void main() {
    float d = length(g_uv);
    float a = clamp(u_radius + 0.5 - d, 0.0, 1.0);
    float ring = clamp(d - (u_radius - u_border) + 0.5, 0.0, 1.0);
    vec4 c = mix(u_fill, u_edge, ring);
    o_col = vec4(c.rgb, c.a * a);
}
"""
