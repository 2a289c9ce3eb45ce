"""What the add-on computes every frame from a rigged export's ``VDANIM_view_dependent`` data
(numpy only, no bpy, so it is tested outside Blender too): the view-sphere weights of a
direction (the rule of docs/export.md, "The view-sphere data", step for step as vdanim's
``ViewSphereData.weights``), the layered pose blend (hemisphere quaternion blend, as vdanim's
``KeyLayers.state``; the bone scales of squash and stretch in log space) and the timeline's
segments (as ``vdanim.export.runtime``).

Quaternions are (w, x, y, z); directions go from the character toward the camera, in the
export's (glTF) frame.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SphereWeights", "Runtime", "Skeleton", "quat_blend", "quat_slerp", "quat_matrix",
           "quat_mul"]


def _angle(a, b):
    return float(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b))


class SphereWeights:
    """The weights of one sphere's view-sphere data (a dict as the export holds it)."""

    def __init__(self, data):
        self.kind = data["kind"]
        self.keys = np.asarray(data["keys"], dtype=np.float64).reshape(-1, 3)
        virtual = np.asarray(data["virtual"], dtype=np.float64).reshape(-1, 3)
        self.points = np.vstack([self.keys, virtual])
        self.triangles = np.asarray(data["triangles"], dtype=np.int64).reshape(-1, 3)
        self.inverse = (np.linalg.inv(np.transpose(self.points[self.triangles], (0, 2, 1)))
                        if len(self.triangles) else np.zeros((0, 3, 3)))
        a = data["sharpness"]
        self.alpha = np.inf if a == "inf" else float(a)
        self.rule = data["sharpening"]
        self.snap = float(data["snap"])

    def _snap(self, w):
        w = np.where(w < self.snap, 0.0, w)
        w = w / w.sum()
        k = int(np.argmax(w))
        if w[k] > 1.0 - self.snap:
            w = np.zeros_like(w)
            w[k] = 1.0
        return w

    def _sharpen(self, w, theta):
        a = self.alpha
        if a == 1.0:
            return w
        if self.rule == "power":
            if np.isinf(a):
                out = np.zeros_like(w)
                out[int(np.argmax(w))] = 1.0
                return out
            r = np.power(w / w.max(), a)
            return r / r.sum()
        pos = w > 0
        near = int(np.argmin(np.where(pos, theta, np.inf)))
        if np.isinf(a):
            out = np.zeros_like(w)
            out[near] = 1.0
            return out
        logt = np.log(np.maximum(theta, np.finfo(np.float64).tiny))
        gap = np.where(pos, logt - logt[near], 0.0)
        with np.errstate(divide="ignore"):
            z = np.log(w) - (a - 1.0) * gap
        z -= z.max()
        r = np.exp(z)
        return r / r.sum()

    def weights(self, direction):
        """(idx (m,), w (m,), rest) for a direction (3,) of any non-zero length."""
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.abs(d).max()
        d = d / np.linalg.norm(d)
        if self.kind == "single":
            return np.zeros(1, dtype=np.int64), np.ones(1), 0.0
        if self.kind == "pair":
            ta, tb = _angle(d, self.keys[0]), _angle(d, self.keys[1])
            w = np.array([tb, ta]) / (ta + tb)
            w = self._snap(self._sharpen(self._snap(w), np.array([ta, tb])))
            return np.arange(2), w, 0.0
        b = self.inverse @ d
        f = int(np.argmax(b.min(axis=1)))
        bary = np.maximum(b[f], 0.0)
        bary = bary / bary.sum()
        corners = self.triangles[f]
        if self.alpha != 1.0:
            c = self.points[corners]
            theta = 2.0 * np.arctan2(np.linalg.norm(d - c, axis=1), np.linalg.norm(d + c, axis=1))
            bary = self._sharpen(self._snap(bary), theta)
        bary = self._snap(bary)
        virtual = corners >= len(self.keys)
        return corners[~virtual], bary[~virtual], float(bary[virtual].sum())


def quat_blend(qs, w):
    """Hemisphere blend of quaternions qs (K, J, 4) with weights w (K,) summing to 1."""
    sign = np.where(np.einsum("kji,ji->kj", qs, qs[0]) < 0, -1.0, 1.0)
    s = np.einsum("k,kj,kji->ji", w, sign, qs)
    return s / np.linalg.norm(s, axis=1, keepdims=True)


def quat_slerp(q0, q1, t):
    """Per-row slerp (J, 4), the short way round."""
    dot = np.einsum("ji,ji->j", q0, q1)
    q1 = np.where(dot[:, None] < 0, -q1, q1)
    om = 2.0 * np.arctan2(np.linalg.norm(q1 - q0, axis=1), np.linalg.norm(q1 + q0, axis=1))
    small = om < 1e-6
    so = np.where(small, 1.0, np.sin(om))
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * om) / so)
    w1 = np.where(small, t, np.sin(t * om) / so)
    q = w0[:, None] * q0 + w1[:, None] * q1
    return q / np.linalg.norm(q, axis=1, keepdims=True)


class Runtime:
    """A rigged export's data (``ext``, the ``VDANIM_view_dependent`` dict), evaluated by
    :meth:`state`: ``(morphs (T,), root (3,), quats (J, 4), scales (J,))`` for a direction
    and time (scales: the bone scales, ones without squash and stretch)."""

    def __init__(self, ext, n_morphs):
        if ext.get("form") != "rigged":
            raise ValueError("the vdanim add-on imports rigged exports (vdanim export --form "
                             "rigged); this file is a baked one — any glTF importer plays it")
        self.ext = ext
        self.n_morphs = n_morphs
        self.spheres = [SphereWeights(s["viewSphere"]) for s in ext["spheres"]]
        J = len(ext["joints"])
        # per pose: root (3,), quats (J, 4), log bone scales (J,)
        self.poses = [(np.asarray(p["root"], dtype=np.float64),
                       np.asarray(p["quats"], dtype=np.float64).reshape(-1, 4),
                       np.log(np.asarray(p.get("scales", np.ones(J)), dtype=np.float64)))
                      for p in ext["poses"]]
        self.origin = np.asarray(ext["origin"], dtype=np.float64)

    def _sphere(self, s, d, f, morphs):
        entry = self.ext["spheres"][s]
        keys, base = self.ext["keys"], self.ext["bases"][entry["base"]]
        idx, w, rest = self.spheres[s].weights(d)
        for a, b in zip(idx, w, strict=True):
            m = keys[entry["keys"][int(a)]]["morph"]
            if m is not None:
                morphs[m] += f * b
        if rest > 0 and base["morph"] is not None:
            morphs[base["morph"]] += f * rest
        sel = [(keys[entry["keys"][int(a)]]["pose"], float(b))
               for a, b in zip(idx, w, strict=True) if b != 0]
        if rest == 0 and len(sel) == 1:
            r, q, ls = self.poses[sel[0][0]]
            return r.copy(), q.copy(), ls.copy()
        if rest > 0:
            sel.append((base["pose"], float(rest)))
        wa = np.array([x for _, x in sel])
        wa = wa / wa.sum()
        qs = np.stack([self.poses[p][1] for p, _ in sel])
        root = np.einsum("k,ki->i", wa, np.stack([self.poses[p][0] for p, _ in sel]))
        logs = np.einsum("k,kj->j", wa, np.stack([self.poses[p][2] for p, _ in sel]))
        return root, quat_blend(qs, wa), logs

    def state(self, direction, t=None):
        morphs, root, q, logs = self._state(direction, t)
        return morphs, root, q, np.exp(logs)

    def _state(self, direction, t):
        morphs = np.zeros(self.n_morphs)
        d = np.asarray(direction, dtype=np.float64)
        if t is None:
            return (morphs, *self._sphere(0, d, 1.0, morphs))
        segs = self.ext["segments"]
        seg = segs[max(i for i, s in enumerate(segs) if t >= s["start"] or i == 0)]
        if seg["kind"] == "view_dependent":
            kf = seg["keyframes"]
            times = [k["time"] for k in kf]
            if len(kf) == 1 or t <= times[0]:
                return (morphs, *self._sphere(kf[0]["sphere"], d, 1.0, morphs))
            if t >= times[-1]:
                return (morphs, *self._sphere(kf[-1]["sphere"], d, 1.0, morphs))
            i = int(np.searchsorted(times, t, side="right") - 1)
            s = (t - times[i]) / (times[i + 1] - times[i])
            r0, q0, l0 = self._sphere(kf[i]["sphere"], d, 1.0 - s, morphs)
            r1, q1, l1 = self._sphere(kf[i + 1]["sphere"], d, s, morphs)
            return (morphs, (1 - s) * r0 + s * r1, quat_slerp(q0, q1, s),
                    (1 - s) * l0 + s * l1)
        track = seg["track"]
        times = [k["time"] for k in track]
        i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
        r0, q0, l0 = self.poses[track[i]["pose"]]
        if i + 1 < len(times) and t > times[i]:
            r1, q1, l1 = self.poses[track[i + 1]["pose"]]
            s = (t - times[i]) / (times[i + 1] - times[i])
            root, q, logs = (1 - s) * r0 + s * r1, quat_slerp(q0, q1, s), (1 - s) * l0 + s * l1
        else:
            root, q, logs = r0.copy(), q0.copy(), l0.copy()
        fade = seg["fade"]
        if fade["end"] > seg["start"]:
            c = min(1.0, max(0.0, 1.0 - (t - seg["start"]) / (fade["end"] - seg["start"])))
            for f in fade["morphs"]:
                morphs[f["morph"]] += c * f["weight"]
            if "scales" in fade:
                logs = logs + c * np.log(np.asarray(fade["scales"], dtype=np.float64))
        return morphs, root, q, logs


def quat_matrix(q):
    """(..., 3, 3) rotation matrices of unit quaternions q (..., 4) (w, x, y, z)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def quat_mul(a, b):
    """Hamilton product a ⊗ b of (..., 4) quaternions (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], -1)


class Skeleton:
    """The joints of a rigged export (glTF frame): parents (J,) (−1: the root), the rest
    local rotations (J, 4) and translations (J, 3), and the export's ``stretch`` data (or
    None). The nodes it poses are the J joints and, with ``stretch``, each joint's
    ``:stretch`` node and the ``:skin`` node under it (J each, in that order: 3J).
    :meth:`relative` gives, for a pose, each node's skin matrix relative to its parent's,
    ``K_b = M_p⁻¹ · M_b`` with ``M_b = world_b · world_b(rest)⁻¹`` (glTF §3.7.3; the root's
    parent: I) — what a Blender pose bone's ``matrix_basis`` is made of (docs/export.md, "The
    Blender add-on")."""

    def __init__(self, parents, rest_q, rest_t, stretch=None):
        self.parents = np.asarray(parents, dtype=np.int64)
        self.rest_q = np.asarray(rest_q, dtype=np.float64).reshape(-1, 4)
        self.rest_t = np.asarray(rest_t, dtype=np.float64).reshape(-1, 3)
        if any(p >= j for j, p in enumerate(self.parents)):
            raise ValueError("the export's joints are not listed parents first")
        J = len(self.parents)
        self.terms = None
        if stretch is not None:
            t = stretch["terms"]
            self.terms = (np.array([x["joint"] for x in t], dtype=np.int64),
                          np.array([x["scale"] for x in t], dtype=np.int64),
                          np.array([x["matrix"] for x in t], dtype=np.float64).reshape(-1, 3, 3))
        self.rest_local = self.local(self.rest_t[0], np.tile([1.0, 0, 0, 0], (J, 1)))
        self.rest_world = self.world(self.rest_local)
        self.rest_world_inv = np.linalg.inv(self.rest_world)

    @property
    def n_nodes(self):
        """3J with stretch nodes, else J."""
        return len(self.parents) * (1 if self.terms is None else 3)

    def local(self, root, quats, scales=None):
        """(J, 4, 4) the joint nodes' local transforms at a pose: rotation q_rest ⊗ q_pose,
        translation the rest one times the bone scale (the root's: the pose's root)."""
        J = len(self.parents)
        s = np.ones(J) if scales is None else np.asarray(scales, dtype=np.float64)
        out = np.tile(np.eye(4), (J, 1, 1))
        out[:, :3, :3] = quat_matrix(quat_mul(self.rest_q, np.asarray(quats, dtype=np.float64)))
        out[:, :3, 3] = self.rest_t * s[:, None]
        out[0, :3, 3] = root
        return out

    def world(self, local):
        out = local.copy()
        for j, p in enumerate(self.parents):
            if p >= 0:
                out[j] = out[p] @ local[j]
        return out

    def stretch_matrices(self, scales):
        """(J, 3, 3) each joint's ``A'_j = I + Σ (s_c − 1) K`` (identities without stretch)."""
        A = np.tile(np.eye(3), (len(self.parents), 1, 1))
        if self.terms is not None and scales is not None:
            joint, scale, K = self.terms
            np.add.at(A, joint, (np.asarray(scales, dtype=np.float64)[scale] - 1.0)[:, None,
                                                                                    None] * K)
        return A

    def stretch_nodes(self, scales):
        """(J, 3, 3) twice: the ``:stretch`` nodes' linear maps ``U·diag(σ)`` and the
        ``:skin`` nodes' ``Vᵀ``, from the SVD ``A' = U·diag(σ)·Vᵀ`` (U, V proper rotations:
        each a rotation and a scale, which a Blender pose bone holds without shear)."""
        A = self.stretch_matrices(scales)
        us, vt = np.tile(np.eye(3), (len(A), 1, 1)), np.tile(np.eye(3), (len(A), 1, 1))
        moved = np.flatnonzero(np.abs(A - np.eye(3)).max(axis=(1, 2)) > 0)
        if moved.size:
            U, S, V = np.linalg.svd(A[moved])
            flip = np.linalg.det(U) < 0              # det A' > 0: U and V flip together
            U[flip, :, 2] *= -1.0
            V[flip, 2, :] *= -1.0
            us[moved] = U * S[:, None, :]
            vt[moved] = V
        return us, vt

    def _nodes(self, root, quats, scales):
        """(n_nodes, 4, 4) local transforms and parents (n_nodes,) of every posed node."""
        L = self.local(root, quats, scales)
        if self.terms is None:
            return L, self.parents
        J = len(self.parents)
        us, vt = self.stretch_nodes(scales)
        a, b = np.tile(np.eye(4), (J, 1, 1)), np.tile(np.eye(4), (J, 1, 1))
        a[:, :3, :3], b[:, :3, :3] = us, vt
        parents = np.concatenate([self.parents, np.arange(J), np.arange(J, 2 * J)])
        return np.concatenate([L, a, b]), parents

    def relative(self, root, quats, scales=None):
        """(n_nodes, 4, 4) ``K_b = Rest_p · L_b · Rest_b⁻¹`` (Rest_p = I for the root): the
        pose's node local transforms L between the rest world frames, which is
        ``M_p⁻¹ · M_b``. A ``:stretch`` or ``:skin`` node is the identity at rest, on its
        joint's rest frame."""
        L, parents = self._nodes(root, quats, scales)
        rest = np.concatenate([self.rest_world] * (len(L) // len(self.parents)))
        rest_inv = np.concatenate([self.rest_world_inv] * (len(L) // len(self.parents)))
        rest_p = np.stack([rest[p] if p >= 0 else np.eye(4) for p in parents])
        return rest_p @ L @ rest_inv

    def skin_matrices(self, root, quats, scales=None):
        """(S, 4, 4) ``M = jointWorld · Rest⁻¹`` of the skin's joints: the J joints, then
        (with stretch) the J ``:skin`` nodes (the file's inverse bind matrices are the rest
        world transforms inverted)."""
        L, parents = self._nodes(root, quats, scales)
        W = L.copy()
        for b, p in enumerate(parents):
            if p >= 0:
                W[b] = W[p] @ L[b]
        J = len(self.parents)
        skin = W[:J] if self.terms is None else np.concatenate([W[:J], W[2 * J:]])
        return skin @ np.concatenate([self.rest_world_inv] * (len(skin) // J))
