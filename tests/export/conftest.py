"""Shared fixtures of the export tests: the bundled example built once and exported in
both forms (session scope: the build takes a while)."""

from __future__ import annotations

import shutil

import pytest

from vdanim.demo import bundled_example
from vdanim.export.project_export import export_project
from vdanim.project import load_project


@pytest.fixture(scope="session")
def example(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    shutil.copytree(bundled_example(), root / "mannequin",
                    ignore=shutil.ignore_patterns("cache"))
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


