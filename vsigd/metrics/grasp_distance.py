"""How far grasps are from each other, knowing the Panda hand's symmetry.

The hand is symmetric about its approach axis (gripper z): a grasp and its twin turned by pi
about that axis close the same fingers on the same points, so they are one grasp. The twin of
T is T @ Rz(pi); the gripper origin lies on that axis, so only the rotation changes.
"""

from __future__ import annotations

import numpy as np

from vsigd.geometry import gripper

RZ_PI = np.diag([-1.0, -1.0, 1.0, 1.0])


def twins(T: np.ndarray) -> np.ndarray:
    """(..., 4, 4) grasps -> the same grasps turned by pi about their approach axis."""
    return np.asarray(T, dtype=np.float64) @ RZ_PI


def rotation_cos(a: np.ndarray, b: np.ndarray, symmetric: bool = False) -> np.ndarray:
    """(Na, Nb) cosine of the relative rotation angle R_a^T R_b; with ``symmetric`` the larger
    of it and its twin's (the smaller angle)."""
    trace = np.einsum("ikl,jkl->ij", a[:, :3, :3], b[:, :3, :3])
    if symmetric:  # Rz(pi) flips the signs of the x and y columns of R_b
        flipped = np.einsum("ikl,jkl->ij", a[:, :3, :2], -b[:, :3, :2]) + np.einsum(
            "ik,jk->ij", a[:, :3, 2], b[:, :3, 2])
        trace = np.maximum(trace, flipped)
    return np.clip((trace - 1.0) / 2.0, -1.0, 1.0)


def nearest_errors(grasps: np.ndarray, references: np.ndarray,
                   symmetric: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp (N, 4, 4), the distance to its nearest reference (G, 4, 4): (mm between the
    pinch centres, degrees of relative rotation), nearest by mm + degrees. NaN without
    references."""
    grasps = np.asarray(grasps, dtype=np.float64)
    references = np.asarray(references, dtype=np.float64)
    if len(references) == 0 or len(grasps) == 0:
        nan = np.full(len(grasps), np.nan)
        return nan, nan.copy()
    pinch = np.append(gripper.PINCH_CENTRE, 1.0)
    pa, pb = (grasps @ pinch)[:, :3], (references @ pinch)[:, :3]
    mm = np.linalg.norm(pa[:, None] - pb[None], axis=-1) * 1000
    deg = np.degrees(np.arccos(rotation_cos(grasps, references, symmetric)))
    best = (mm + deg).argmin(axis=1)
    rows = np.arange(len(grasps))
    return mm[rows, best], deg[rows, best]
