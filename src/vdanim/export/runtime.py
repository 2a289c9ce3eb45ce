"""A numpy reference of what a runtime does with an export: from the file alone (its
accessors and ``VDANIM_view_dependent``), the mesh a viewer shows for a view direction and a
time, with glTF's semantics — morph targets in bind space, then linear blend skinning
(glTF 2.0 §3.7.2–3.7.3). The TypeScript runtime (``web/vdanim-three``) and the Blender add-on
(``blender/vdanim_import``) do the same steps and are tested against vdanim through it.

Per frame (docs/export.md, "The runtime"):

1. direction = camera position − ``origin`` (the character's frame);
2. the segment holding the time (a boundary belongs to the later one; no time: sphere 0);
3. view-dependent: the weights of the keyframe spheres around t
   (:class:`~vdanim.export.viewsphere_data.ViewSphereData`), time-blended linearly; a key's
   weight goes to its morph, the base's (``rest``) to the base's morph;
   rigged (layered): each sphere's pose is the hemisphere quaternion blend of the key poses
   with non-zero weight, then the base pose when rest > 0 (weights renormalised; exactly on a
   key its own pose), the root their weighted mean, the bone scales their weighted geometric
   mean exp(Σ w log s) (a pose without ``scales``: ones); two keyframes' poses slerped in
   time, their scales blended in log space;
4. IK (rigged): the track's poses slerped per joint, the root linearly, the scales in log
   space; the fade morphs weighted ``c = max(0, 1 − (t − start) / (end − start))``, and the
   fade's ``scales`` raised to c into the pose's. IK (baked): the two baked frames around t,
   linearly;
5. joint node rotation ``q_rest ⊗ q_pose``, root translation the pose's root; with
   ``stretch``: every other joint's translation its rest one times its bone scale, and below
   joint j the linear map ``A'_j = I + Σ (s_c − 1) K`` over its terms (the ``:stretch`` and
   ``:skin`` nodes, :mod:`vdanim.export.stretch`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from vdanim.errors import InputError
from vdanim.export.extension import EXTENSION
from vdanim.export.viewsphere_data import ViewSphereData
from vdanim.io.gltf import GltfFile
from vdanim.rotations import quat_blend, quat_multiply, quat_slerp, quat_to_matrix
from vdanim.skinning import linear_blend

__all__ = ["ExportedCharacter", "State"]


@dataclass(frozen=True)
class State:
    """What a runtime sets for one frame: ``morphs`` (T,) the morph target weights, and for
    a rigged export the pose: ``root`` (3,), ``quats`` (J, 4) (w, x, y, z) and the bone
    ``scales`` (J,) (ones without squash and stretch), else None."""

    morphs: np.ndarray
    root: np.ndarray | None = None
    quats: np.ndarray | None = None
    scales: np.ndarray | None = None


class ExportedCharacter:
    """An exported ``.glb``/``.gltf`` read back: its mesh (base, morph deltas, skin) and its
    ``VDANIM_view_dependent`` data, evaluated by :meth:`state` and :meth:`mesh`."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        doc = GltfFile(path)
        ext = (doc.container.doc.get("extensions") or {}).get(EXTENSION)   # the raw JSON
        if not isinstance(ext, dict):
            raise InputError(f"{path}: no {EXTENSION} extension; it is not a vdanim export")
        self.ext = ext
        self.form = ext["form"]
        node = doc.gltf.nodes[ext["mesh"]]
        prim = doc.gltf.meshes[node.mesh].primitives[0]
        self.base = doc.accessor(prim.attributes.POSITION)
        self.faces = doc.accessor(prim.indices).reshape(-1, 3)
        self.deltas = [doc.accessor(t.POSITION) for t in (prim.targets or [])]
        extras = doc.container.doc["meshes"][node.mesh].get("extras") or {}
        #: the morph targets' names (``mesh.extras.targetNames``; "key:<name>", "offsets:…")
        self.target_names = list(extras.get("targetNames") or [])
        self.spheres = [ViewSphereData.from_dict(s["viewSphere"]) for s in ext["spheres"]]
        self.origin = np.asarray(ext["origin"], dtype=np.float64)
        if self.form == "rigged":
            a = prim.attributes
            extra = getattr(a, "JOINTS_1", None)      # pygltflib declares only JOINTS_0
            sets = [(a.JOINTS_0, a.WEIGHTS_0)] + ([(extra, a.WEIGHTS_1)]
                                                  if extra is not None else [])
            self.joints = np.concatenate([doc.accessor(j) for j, _ in sets], axis=1)
            self.weights = np.concatenate([doc.accessor(w) for _, w in sets], axis=1)
            skin = doc.gltf.skins[node.skin]
            self.ibm = np.swapaxes(doc.accessor(skin.inverseBindMatrices).reshape(-1, 4, 4), 1, 2)
            self.joint_nodes = list(ext["joints"])
            self.skin_nodes = [int(n) for n in skin.joints]
            self.rest_t = np.array([doc.gltf.nodes[n].translation for n in self.joint_nodes],
                                   dtype=np.float64)
            self.parents = np.array([self.joint_nodes.index(p) if p in self.joint_nodes else -1
                                     for p in doc.parents[self.joint_nodes]])
            self.rest_q = np.asarray(ext["restRotations"], dtype=np.float64).reshape(-1, 4)
            J = len(self.joint_nodes)
            #: per pose: root (3,), quats (J, 4), log bone scales (J,)
            self.poses = [(np.asarray(p["root"], dtype=np.float64),
                           np.asarray(p["quats"], dtype=np.float64).reshape(-1, 4),
                           np.log(np.asarray(p.get("scales", np.ones(J)), dtype=np.float64)))
                          for p in ext["poses"]]
            st = ext.get("stretch")
            #: the stretch nodes ([stretch, skin] per joint) and terms, or None
            self.stretch_nodes = None if st is None else [list(n) for n in st["nodes"]]
            self.terms = None if st is None else (
                np.array([t["joint"] for t in st["terms"]], dtype=np.int64),
                np.array([t["scale"] for t in st["terms"]], dtype=np.int64),
                np.array([t["matrix"] for t in st["terms"]],
                         dtype=np.float64).reshape(-1, 3, 3))

    @property
    def n_morphs(self) -> int:
        return len(self.deltas)

    # -- the state ---------------------------------------------------------------------------
    def _segment(self, t: float | None) -> dict[str, Any] | None:
        if t is None:
            return None
        segs = self.ext["segments"]
        k = 0
        for i, s in enumerate(segs):
            if t >= s["start"]:
                k = i
        return segs[k]

    def _sphere(self, s: int, d: np.ndarray, f: float, morphs: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """Add sphere s's morph weights (times f) into ``morphs``; its blended pose (rigged):
        root, quats and log bone scales."""
        entry = self.ext["spheres"][s]
        idx, w, rest = self.spheres[s].weights(d)
        keys = self.ext["keys"]
        base = self.ext["bases"][entry["base"]]
        for a, b in zip(idx, w, strict=True):
            m = keys[entry["keys"][int(a)]]["morph"]
            if m is not None:
                morphs[m] += f * b
        if rest > 0 and base["morph"] is not None:
            morphs[base["morph"]] += f * rest
        if self.form != "rigged":
            return None
        sel = [(keys[entry["keys"][int(a)]]["pose"], float(b)) for a, b in zip(idx, w,
                                                                                strict=True)
               if b != 0]
        if rest == 0 and len(sel) == 1:
            r, q, ls = self.poses[sel[0][0]]
            return r.copy(), q.copy(), ls.copy()
        if rest > 0:
            sel.append((base["pose"], float(rest)))
        wa = np.array([x for _, x in sel])
        wa = wa / wa.sum()
        qs = np.stack([self.poses[p][1] for p, _ in sel])
        q = quat_blend(qs, np.broadcast_to(wa[:, None, None], qs.shape[:2] + (1,)))
        root = np.einsum("k,ki->i", wa, np.stack([self.poses[p][0] for p, _ in sel]))
        logs = np.einsum("k,kj->j", wa, np.stack([self.poses[p][2] for p, _ in sel]))
        return root, q, logs

    def state(self, direction: np.ndarray, t: float | None = None) -> State:
        """The morph weights (and the pose, rigged) for a view ``direction`` (3,) from the
        character toward the camera, at time ``t`` (None: the static model, sphere 0)."""
        d = np.asarray(direction, dtype=np.float64)
        morphs = np.zeros(self.n_morphs)
        seg = self._segment(t)
        if seg is None or seg["kind"] == "view_dependent":
            if seg is None:
                parts = [(0, 1.0)]
            else:
                kf = seg["keyframes"]
                times = [k["time"] for k in kf]
                if len(kf) == 1 or t <= times[0]:
                    parts = [(kf[0]["sphere"], 1.0)]
                elif t >= times[-1]:
                    parts = [(kf[-1]["sphere"], 1.0)]
                else:
                    i = int(np.searchsorted(times, t, side="right") - 1)
                    s = (t - times[i]) / (times[i + 1] - times[i])
                    parts = [(kf[i]["sphere"], 1.0 - s), (kf[i + 1]["sphere"], s)]
            parts = [(s, f) for s, f in parts if f != 0.0]
            poses = [self._sphere(s, d, f, morphs) for s, f in parts]
            if self.form != "rigged":
                return State(morphs)
            if len(poses) == 1:
                root, q, logs = poses[0]
            else:
                s = parts[1][1]
                root = (1 - s) * poses[0][0] + s * poses[1][0]
                q = quat_slerp(poses[0][1], poses[1][1], s)
                logs = (1 - s) * poses[0][2] + s * poses[1][2]
            return State(morphs, root, q, np.exp(logs))
        if self.form != "rigged":                    # a baked IK segment: its frames
            fr = seg["frames"]
            times, ms = np.asarray(fr["times"]), fr["morphs"]
            i = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
            if i + 1 < len(times):
                s = float((t - times[i]) / (times[i + 1] - times[i]))
                morphs[ms[i]] += 1.0 - s
                morphs[ms[i + 1]] += s
            else:
                morphs[ms[i]] = 1.0
            return State(morphs)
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
            c = float(np.clip(1.0 - (t - seg["start"]) / (fade["end"] - seg["start"]), 0, 1))
            for f in fade["morphs"]:
                morphs[f["morph"]] += c * f["weight"]
            if "scales" in fade:
                logs = logs + c * np.log(np.asarray(fade["scales"], dtype=np.float64))
        return State(morphs, root, q, np.exp(logs))

    # -- the mesh ----------------------------------------------------------------------------
    def stretch_matrices(self, scales: np.ndarray) -> np.ndarray:
        """(J, 3, 3) each joint's ``A'_j = I + Σ (s_c − 1) K`` for bone scales (J,)."""
        A = np.tile(np.eye(3), (len(self.joint_nodes), 1, 1))
        if self.terms is not None:
            joint, scale, K = self.terms
            np.add.at(A, joint, (scales[scale] - 1.0)[:, None, None] * K)
        return A

    def bone_transforms(self, root: np.ndarray, quats: np.ndarray,
                        scales: np.ndarray | None = None) -> np.ndarray:
        """(S, 4, 4) ``jointWorld · inverseBind`` of the skin's S joints for a pose (root
        (3,), quats (J, 4), bone scales (J,) or None: ones)."""
        q = quat_multiply(self.rest_q, quats)
        J = len(q)
        s = np.ones(J) if scales is None else np.asarray(scales, dtype=np.float64)
        local = np.tile(np.eye(4), (J, 1, 1))
        local[:, :3, :3] = quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
        local[:, :3, 3] = self.rest_t * s[:, None]
        local[0, :3, 3] = root
        world = local.copy()
        for j in range(1, J):
            world[j] = world[self.parents[j]] @ local[j]
        of_node = {n: world[j] for j, n in enumerate(self.joint_nodes)}
        if self.stretch_nodes is not None:
            stretched = world.copy()
            stretched[:, :3, :3] = world[:, :3, :3] @ self.stretch_matrices(s)
            of_node.update({skin: stretched[j] for j, (_, skin) in
                            enumerate(self.stretch_nodes)})
        return np.stack([of_node[n] for n in self.skin_nodes]) @ self.ibm

    def mesh(self, direction: np.ndarray, t: float | None = None) -> np.ndarray:
        """(V, 3) the mesh a viewer shows: base + Σ morph weights · deltas, skinned (rigged)."""
        st = self.state(direction, t)
        x = self.base.copy()
        for k in np.flatnonzero(st.morphs):
            x += st.morphs[k] * self.deltas[k]
        if self.form != "rigged":
            return x
        assert st.root is not None and st.quats is not None
        return linear_blend(x, self.joints, self.weights,
                            self.bone_transforms(st.root, st.quats, st.scales))
