"""Tests of vdanim.posing, one file per module (a package, so that the basenames cannot
clash with other test directories' and ``from .helpers import ...`` works)."""
