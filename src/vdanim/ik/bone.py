"""One bone turned to its goal in closed form: what :meth:`vdanim.ik.ChainSet.solve` does for a
chain of one bone without limits (docs/ik.md, "One bone, in closed form"), and Algorithm 1's
pass over a fully marked figure (:mod:`vdanim.posing.algorithm1`)."""

from __future__ import annotations

import numpy as np

from vdanim.rotations import cross3
from vdanim.tolerances import tol as _tol

__all__ = ["point_bone"]


def point_bone(o: np.ndarray, G: np.ndarray, Rv: np.ndarray, off: np.ndarray,
               goal: np.ndarray, d: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """One bone turned to its goal, in closed form (:meth:`ChainSet.solve` for a chain of
    one bone without limits; the docs' "one bone, in closed form"): the joint at ``o`` (3,),
    its parent frame's rotation times its rest rotation ``G`` (3, 3), its own rotation
    ``Rv`` (3, 3), the effector's offset ``off`` (3,) in its frame; the goal: the point
    ``goal`` (3,), or with a unit ``d`` (3,) the line goal + s·d (``d`` None or zeros: a
    point). Returns (the joint's new rotation (3, 3), the effector's new position (3,)).

    A point goal: the bone points at it. A line goal: at its point at the bone's length ℓ
    from o (|goal + s d − o|² = ℓ²) nearer the effector now — of the two depth branches
    (paper §4.3.1) the one on the effector's side of the line's foot, where the iterations
    descend to — or, when the line passes beyond ℓ, at its point nearest o. The rotation is
    the least one in the world (about the axis perpendicular to the old and the new bone: no
    twist about the bone)."""
    length = float(np.sqrt(off @ off))
    b = G @ (Rv @ off)                      # the bone now, world
    if d is not None and float(d @ d) > 0.5:
        w = goal - o
        s0 = -float(d @ w)
        disc = s0 * s0 - (float(w @ w) - length * length)
        if disc >= 0.0:
            q = np.sqrt(disc)
            p1, p2 = goal + (s0 + q) * d, goal + (s0 - q) * d
            now = o + b
            goal = p1 if np.sum((p1 - now) ** 2) <= np.sum((p2 - now) ** 2) else p2
        else:
            goal = goal + s0 * d
    u = goal - o
    nu = float(np.sqrt(u @ u))
    if nu > _tol.zero and length > _tol.zero:
        Rv = G.T @ _turn(b / length, u / nu) @ G @ Rv
    return Rv, o + G @ (Rv @ off)


def _turn(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The least rotation (3, 3) taking unit vector ``a`` to unit vector ``b``: about a × b by
    the angle between them (Rodrigues); half a turn about a perpendicular when opposite."""
    k = cross3(a, b)
    s2, c = float(k @ k), float(a @ b)
    if s2 <= 1e-24:
        if c > 0.0:
            return np.eye(3)
        p = cross3(a, np.eye(3)[int(np.argmin(np.abs(a)))])
        p /= np.linalg.norm(p)
        return 2.0 * np.outer(p, p) - np.eye(3)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + K + (K @ K) * ((1.0 - c) / s2)
