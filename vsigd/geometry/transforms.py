"""Validation and small helpers for 4x4 homogeneous rigid transforms (numpy).

Naming: ``T_a_b`` maps coordinates in frame ``b`` into frame ``a`` (``x_a = T_a_b @ x_b``).
"""

from __future__ import annotations

import numpy as np

# Tolerances for "is this a rigid transform": float32 poses stored in shards and files carry
# about 1e-6 of rounding; 1e-4 accepts them and still rejects any scaled or sheared matrix.
ORTHONORMAL_ATOL = 1e-4


def validate_transforms(transforms, name: str = "transforms", atol: float = ORTHONORMAL_ATOL):
    """Return ``transforms`` as a float64 (N, 4, 4) array, or raise ValueError naming ``name``.

    Accepts a single (4, 4) matrix as N = 1. Checks: shape, finite entries, last row
    (0, 0, 0, 1), rotation block orthonormal with determinant +1.
    """
    T = np.asarray(transforms, dtype=np.float64)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ValueError(f"{name}: expected an (N, 4, 4) array of poses, got shape {T.shape}")
    bad = ~np.isfinite(T).all(axis=(1, 2))
    if bad.any():
        raise ValueError(f"{name}: {int(bad.sum())} transform(s) hold NaN or inf, first at index "
                         f"{int(np.flatnonzero(bad)[0])}")
    bottom = np.abs(T[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1) > atol
    R = T[:, :3, :3]
    ortho_err = np.abs(R @ np.swapaxes(R, 1, 2) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = bottom | (ortho_err > atol) | (np.abs(det - 1.0) > atol)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: {int(bad.sum())} of {len(T)} transform(s) are not rigid (first at index {i}: "
            f"last row {T[i, 3].round(6).tolist()}, |R R^T - I| = {ortho_err[i]:.2e}, "
            f"det R = {det[i]:.6f}); expected rotations with det +1 and last row (0, 0, 0, 1)"
        )
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms (..., 4, 4) without a general matrix inverse."""
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply one (4, 4) transform to (..., 3) points."""
    return points @ T[:3, :3].T + T[:3, 3]


def plane_in_frame(plane, T_frame_source: np.ndarray) -> tuple[np.ndarray, float]:
    """A plane (normal, offset), ``x @ normal + offset = 0`` for points x of the source frame,
    in the frame of ``T_frame_source`` (4, 4)."""
    normal = T_frame_source[:3, :3] @ np.asarray(plane[0], dtype=np.float64)
    return normal, float(plane[1]) - float(normal @ T_frame_source[:3, 3])


def make_transform(R: np.ndarray | None = None, t=None) -> np.ndarray:
    """A (4, 4) transform from a rotation matrix and a translation."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T
