"""Shapes and poses the simulator tests share: a cube and grasps with their pinch centre on a
point."""

import numpy as np
import trimesh

from vsigd.geometry import gripper


def cube(size=0.04):
    return trimesh.creation.box(extents=[size] * 3)


def grasp_at(point, rotation=None):
    """T_obj_grasp that puts the pinch centre on ``point`` (object frame)."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    T[:3, 3] = np.asarray(point) - T[:3, :3] @ gripper.PINCH_CENTRE
    return T
