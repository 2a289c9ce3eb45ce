"""Shared fixtures of the export tests: the bundled example built once and exported in
both forms (session scope: the build takes a while), and a shot whose timeline has IK
segments around a view-dependent one."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from vdanim.animation import PoseTrack
from vdanim.camerapath import orbit
from vdanim.demo import bundled_example
from vdanim.export import export_baked, export_rigged
from vdanim.export.project_export import export_project
from vdanim.io import load_character
from vdanim.pose import Pose
from vdanim.project import load_project
from vdanim.rig import KeyDeformation
from vdanim.timeline import IKSegment, Timeline, ViewDependentSegment
from vdanim.vdd import ViewDependentModel
from vdanim.viewsphere import ViewSphere


@pytest.fixture(scope="session")
def example(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    shutil.copytree(bundled_example(), root / "mannequin",
                    ignore=shutil.ignore_patterns("cache"))
    proj = load_project(root / "mannequin")
    # the view sphere's orbit, without the example's shot (its timeline: tests/test_shot.py
    # exports that); only the view sphere's six sketches are built
    proj.timeline_spec = None
    proj.sketches = [s for s in proj.sketches if s.name in proj.view_sphere["sketches"]]
    proj.view_sphere = {k: v for k, v in proj.view_sphere.items() if k != "sketches"}
    proj.save()
    proj = load_project(root / "mannequin")
    built = proj.build()
    files = {
        "baked": export_project(proj, root / "baked.glb", "baked", built=built),
        "rigged": export_project(proj, root / "rigged.glb", "rigged", built=built),
        "rigged8": export_project(proj, root / "rigged8.gltf", "rigged", built=built,
                                  max_influences=8),
    }
    path = proj.camera_path()
    return proj, built, path, proj.timeline(built, path), files


@pytest.fixture(scope="session")
def ik_shot(tmp_path_factory):
    ch = load_character("mannequin")
    rig = ch.default_rig
    sk = ch.skeleton

    def pose(shoulder=0.0, elbow=0.0):
        p = Pose.rest(sk)
        p.rotations[sk.index("L_Shoulder")] = [0.0, 0.0, shoulder]
        p.rotations[sk.index("R_Elbow")] = [elbow, 0.0, 0.0]
        return p

    lat = rig.lattice
    r = np.linalg.norm(lat.vertices - lat.vertices[100], axis=1)
    bump = KeyDeformation(0.04 * np.exp(-((r / 0.2) ** 2))[:, None] * np.array([1.0, 0.5, 0]))
    dirs = [[1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]
    models = {f"k{i}": ViewDependentModel(d, pose(0.5 * i - 1.0), bump if i == 2 else None)
              for i, d in enumerate(dirs)}
    later = [ViewDependentModel(d, pose(0.5 * i - 0.7)) for i, d in enumerate(dirs)]
    segs = [IKSegment(0.0, 1.0, PoseTrack.from_poses([0.0, 1.0], [pose(), pose(0.7, 0.4)])),
            ViewDependentSegment(1.0, 3.0, [(1.0, list(models.values())), (3.0, later)]),
            IKSegment(3.0, 4.0, PoseTrack.from_poses([3.5, 4.0], [pose(elbow=-0.5),
                                                                  pose(-0.3)]))]
    cam = orbit(sk.rest_positions[0], 4.0, elevation_deg=20, start_azimuth_deg=10, turns=0.8)
    root = tmp_path_factory.mktemp("ik")
    sphere = ViewSphere(list(models.values()), character=rig)
    tl = Timeline(rig, segs, cam, mode="vertex")
    baked = export_baked(rig, models, sphere, cam, tl, root / "ik_baked.glb", fps=12)
    rigged = export_rigged(rig, models, sphere, cam, tl, root / "ik_rigged.glb", fps=12)
    return rig, tl, baked, rigged


@pytest.fixture(scope="session")
def stretched_ik_shot(tmp_path_factory):
    """A timeline with IK segments around a view-dependent one, squash and stretch
    everywhere: every key deformation stretches bones (bone_scales) and moves the lattice
    (offsets), one key pose has its own scales, the first IK track's poses stretch, and the
    second IK segment fades stretched keys out."""
    ch = load_character("mannequin")
    rig, sk = ch.default_rig, ch.skeleton
    J = sk.n_joints
    rng = np.random.default_rng(4)

    def scales(**named):
        s = np.ones(J)
        for n, v in named.items():
            s[sk.index(n)] = v
        return s

    def pose(shoulder=0.0, elbow=0.0, s=None):
        p = Pose.rest(sk)
        p.rotations[sk.index("L_Shoulder")] = [0.0, 0.0, shoulder]
        p.rotations[sk.index("R_Elbow")] = [elbow, 0.0, 0.0]
        return p.with_scales(s)

    lat = rig.lattice
    r = np.linalg.norm(lat.vertices - lat.vertices[100], axis=1)
    bump = 0.04 * np.exp(-((r / 0.2) ** 2))[:, None] * np.array([1.0, 0.5, 0])
    limbs = [sk.index(n) for n in ("L_Hip", "R_Knee", "Spine2", "L_Elbow", "R_Shoulder")]

    def bone_scales():
        s = np.ones(J)
        s[limbs] = np.exp(rng.normal(scale=0.2, size=len(limbs)))
        return s

    keys = [KeyDeformation(bump * rng.uniform(0.5, 1.5), bone_scales=bone_scales())
            for _ in range(5)]
    dirs = [[1, 0, 0], [0, 0, -1], [-1, 0, 0], [0, 1, 0], [0, -1, 0]]
    models = {f"k{i}": ViewDependentModel(
        d, pose(0.5 * i - 1.0, s=scales(L_Knee=0.8, Spine1=1.2) if i == 1 else None), keys[i])
        for i, d in enumerate(dirs)}
    later = [ViewDependentModel(d, pose(0.5 * i - 0.7), keys[(i + 1) % 5])
             for i, d in enumerate(dirs)]
    segs = [IKSegment(0.0, 1.0, PoseTrack.from_poses(
                [0.0, 1.0], [pose(s=scales(R_Elbow=1.3)), pose(0.7, 0.4, scales(L_Hip=0.8))])),
            ViewDependentSegment(1.0, 3.0, [(1.0, list(models.values())), (3.0, later)]),
            IKSegment(3.0, 4.0, PoseTrack.from_poses([3.5, 4.0], [pose(elbow=-0.5),
                                                                  pose(-0.3)]))]
    cam = orbit(sk.rest_positions[0], 4.0, elevation_deg=20, start_azimuth_deg=10, turns=0.8)
    sphere = ViewSphere(list(models.values()), character=rig)
    tl = Timeline(rig, segs, cam, mode="layered")
    rigged = export_rigged(rig, models, sphere, cam, tl,
                           tmp_path_factory.mktemp("sik") / "stretched_ik.glb", fps=12)
    return rig, models, sphere, tl, rigged
