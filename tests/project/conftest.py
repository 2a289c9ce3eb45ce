"""Fixtures of the project tests: ``copy``, a fresh copy of the module's ``project`` fixture
for each test that changes it. Isolation: a command run in-process and interrupted by a real signal
(test_messages.py) leaves vdanim.interrupt's flag set — a CLI process exits then, so that is
right for it — and a later in-process render would stop at its first frame; each test starts
with the flag clear."""

import shutil

import pytest

from vdanim import interrupt


@pytest.fixture(autouse=True)
def _no_pending_interrupt():
    interrupt.reset()
    yield
    interrupt.reset()


@pytest.fixture
def copy(project, tmp_path):
    """A copy of this module's ``project`` (a folder made once per module) to change."""
    dst = tmp_path / "proj"
    shutil.copytree(project, dst)
    return dst
