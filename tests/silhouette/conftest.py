"""Fixtures of the silhouette-fit tests (plain helpers live in helpers.py)."""

from __future__ import annotations

import pytest

from vdanim.io import load_character
from vdanim.rig import Rig


@pytest.fixture(scope="session")
def mannequin_rig() -> Rig:
    return Rig.of(load_character("mannequin"))
