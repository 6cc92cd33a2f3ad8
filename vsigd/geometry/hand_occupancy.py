"""Which points lie inside the open Panda hand: a voxel occupancy grid of its convex parts.

Used by the data pipeline's collision pre-filter (object surface points inside the hand) and by
the sampler's selection of grasps (observed cloud points inside the hand).
"""

from __future__ import annotations

import functools

import numpy as np

from vsigd.geometry import gripper
from vsigd.geometry.gripper import points_in_boxes

VOXEL = 0.001  # m: the hand's occupancy grid; a point's test is off by at most 0.9 mm


@functools.cache
def hand_occupancy() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo, hi, grid): the voxels of the open hand's bounding box (gripper frame) whose centre
    lies inside the palm or a finger.

    Built column by column: a vertical ray through each column enters and leaves a part once
    (the parts are convex), and the voxels between the two hits are inside.
    """
    parts = gripper.gripper_meshes(gripper.MAX_OPENING)
    lo = np.min([p.bounds[0] for p in parts], axis=0)
    hi = np.max([p.bounds[1] for p in parts], axis=0)
    shape = np.ceil((hi - lo) / VOXEL).astype(int)
    x, y, z = (lo[k] + (np.arange(shape[k]) + 0.5) * VOXEL for k in range(3))
    cx, cy = (a.ravel() for a in np.meshgrid(x, y, indexing="ij"))
    grid = np.zeros((len(cx), shape[2]), dtype=bool)
    origins = np.stack([cx, cy, np.full_like(cx, lo[2] - 0.01)], axis=1)
    up = np.tile([0.0, 0.0, 1.0], (len(cx), 1))
    for part in parts:
        hits, ray, _ = part.ray.intersects_location(origins, up, multiple_hits=True)
        enter = np.full(len(cx), np.inf)
        leave = np.full(len(cx), -np.inf)
        np.minimum.at(enter, ray, hits[:, 2])
        np.maximum.at(leave, ray, hits[:, 2])
        grid |= (z[None] >= enter[:, None]) & (z[None] <= leave[:, None])
    return lo, hi, grid.reshape(shape)


def points_inside_hand(points_obj: np.ndarray, T_obj_grasp: np.ndarray,
                       chunk: int = 256) -> np.ndarray:
    """(N,) int: how many of the object points (P, 3) lie inside the open hand at each pose
    (N, 4, 4). In chunks of poses: the point-pose pairs inside the hand's box would otherwise
    take hundreds of MB."""
    lo, hi, grid = hand_occupancy()
    counts = np.zeros(len(T_obj_grasp), dtype=np.int64)
    for start in range(0, len(T_obj_grasp), chunk):
        T = T_obj_grasp[start:start + chunk]
        g, p = points_in_boxes(points_obj, T, lo, hi)
        local = np.einsum("pi,pik->pk", points_obj[p] - T[g, :3, 3], T[g, :3, :3])
        cell = np.minimum(((local - lo) / VOXEL).astype(np.int32), np.array(grid.shape) - 1)
        inside = grid[cell[:, 0], cell[:, 1], cell[:, 2]]
        counts[start:start + len(T)] = np.bincount(g[inside], minlength=len(T))
    return counts
