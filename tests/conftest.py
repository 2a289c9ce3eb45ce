"""Fixtures shared by the whole suite (plain helpers: _common.py)."""

from __future__ import annotations

import pytest

from _common import load_mannequin


@pytest.fixture(scope="session")
def mannequin():
    """The bundled mannequin (frozen; loaded once per session)."""
    return load_mannequin()


def pytest_configure(config):
    config.addinivalue_line("markers", "soak: the long random-command soak test "
                                       "(tests/project/test_soak.py); runs by default")
