"""Tests of vdanim.lattice, one file per module (a package, so that their names cannot clash
with test files elsewhere)."""
