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
   key its own pose), the root their weighted mean; two keyframes' poses slerped in time;
4. IK (rigged): the track's poses slerped per joint, the root linearly; the fade morphs
   weighted ``max(0, 1 − (t − start) / (end − start))``. IK (baked): the two baked frames
   around t, linearly;
5. joint node rotation ``q_rest ⊗ q_pose``, root translation the pose's root.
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
    a rigged export the pose: ``root`` (3,) and ``quats`` (J, 4) (w, x, y, z), else None."""

    morphs: np.ndarray
    root: np.ndarray | None = None
    quats: np.ndarray | None = None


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
            self.rest_t = np.array([doc.gltf.nodes[n].translation for n in self.joint_nodes],
                                   dtype=np.float64)
            self.parents = np.array([self.joint_nodes.index(p) if p in self.joint_nodes else -1
                                     for p in doc.parents[self.joint_nodes]])
            self.rest_q = np.asarray(ext["restRotations"], dtype=np.float64).reshape(-1, 4)
            self.poses = [(np.asarray(p["root"], dtype=np.float64),
                           np.asarray(p["quats"], dtype=np.float64).reshape(-1, 4))
                          for p in ext["poses"]]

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
                ) -> tuple[np.ndarray, np.ndarray] | None:
        """Add sphere s's morph weights (times f) into ``morphs``; its blended pose (rigged)."""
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
            r, q = self.poses[sel[0][0]]
            return r.copy(), q.copy()
        if rest > 0:
            sel.append((base["pose"], float(rest)))
        wa = np.array([x for _, x in sel])
        wa = wa / wa.sum()
        qs = np.stack([self.poses[p][1] for p, _ in sel])
        q = quat_blend(qs, np.broadcast_to(wa[:, None, None], qs.shape[:2] + (1,)))
        root = np.einsum("k,ki->i", wa, np.stack([self.poses[p][0] for p, _ in sel]))
        return root, q

    def stretch_weight(self, direction: np.ndarray, t: float | None = None) -> float:
        """A rigged file's summed weight, for a view and time, of the stretched keys' targets
        (``key:<name>``: squash and stretch carried as bind-space key meshes, which blend
        linearly where vdanim blends bone scales in log space); 0 for a baked file."""
        if self.form != "rigged":
            return 0.0
        idx = [i for i, n in enumerate(self.target_names) if n.startswith("key:")]
        return float(self.state(direction, t).morphs[idx].sum()) if idx else 0.0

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
                root, q = poses[0]
            else:
                s = parts[1][1]
                root = (1 - s) * poses[0][0] + s * poses[1][0]
                q = quat_slerp(poses[0][1], poses[1][1], s)
            return State(morphs, root, q)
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
        r0, q0 = self.poses[track[i]["pose"]]
        if i + 1 < len(times) and t > times[i]:
            r1, q1 = self.poses[track[i + 1]["pose"]]
            s = (t - times[i]) / (times[i + 1] - times[i])
            root, q = (1 - s) * r0 + s * r1, quat_slerp(q0, q1, s)
        else:
            root, q = r0.copy(), q0.copy()
        fade = seg["fade"]
        if fade["end"] > seg["start"]:
            c = float(np.clip(1.0 - (t - seg["start"]) / (fade["end"] - seg["start"]), 0, 1))
            for f in fade["morphs"]:
                morphs[f["morph"]] += c * f["weight"]
        return State(morphs, root, q)

    # -- the mesh ----------------------------------------------------------------------------
    def bone_transforms(self, root: np.ndarray, quats: np.ndarray) -> np.ndarray:
        """(J, 4, 4) ``jointWorld · inverseBind`` for a pose (root (3,), quats (J, 4))."""
        q = quat_multiply(self.rest_q, quats)
        local = np.tile(np.eye(4), (len(q), 1, 1))
        local[:, :3, :3] = quat_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
        local[:, :3, 3] = self.rest_t
        local[0, :3, 3] = root
        world = local.copy()
        for j in range(1, len(q)):
            world[j] = world[self.parents[j]] @ local[j]
        return world @ self.ibm

    def mesh(self, direction: np.ndarray, t: float | None = None) -> np.ndarray:
        """(V, 3) the mesh a viewer shows: base + Σ morph weights · deltas, skinned (rigged)."""
        st = self.state(direction, t)
        x = self.base.copy()
        for k in np.flatnonzero(st.morphs):
            x += st.morphs[k] * self.deltas[k]
        if self.form != "rigged":
            return x
        assert st.root is not None and st.quats is not None
        return linear_blend(x, self.joints, self.weights, self.bone_transforms(st.root, st.quats))
