"""Fixtures shared by the whole suite (plain helpers: _common.py)."""

from __future__ import annotations

import pytest

from _common import load_mannequin


@pytest.fixture(scope="session")
def mannequin():
    """The bundled mannequin (frozen; loaded once per session)."""
    return load_mannequin()
