"""Isolation of the project tests: a command run in-process and interrupted by a real signal
(test_messages.py) leaves vdanim.interrupt's flag set — a CLI process exits then, so that is
right for it — and a later in-process render would stop at its first frame; each test starts
with the flag clear."""

import pytest

from vdanim import interrupt


@pytest.fixture(autouse=True)
def _no_pending_interrupt():
    interrupt.reset()
    yield
    interrupt.reset()
