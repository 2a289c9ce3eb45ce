"""Fixtures of the posing tests (plain helpers live in helpers.py)."""

from __future__ import annotations

import pytest

from vdanim.io import load_character


@pytest.fixture(scope="module")
def mannequin():
    return load_character("mannequin")
