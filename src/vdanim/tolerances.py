"""Numerical tolerances, kept in one place (cf. trimesh's ``constants.tol``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Tolerances:
    zero: float = 1e-12        #: below this a length or determinant counts as zero
    rank: float = 1e-9         #: relative singular-value threshold for rank decisions
    merge: float = 1e-8        #: points closer than this (relative to scene size) are duplicates
    inside: float = 1e-9       #: barycentric slack when testing point-in-tetrahedron
    small_angle: float = 1e-6  #: below this angle (rad) rotations use Taylor series


tol = Tolerances()
