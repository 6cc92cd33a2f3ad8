"""Depth images the camera tests share: a box, alone or on a table, seen by a ray-cast camera
(vsigd.data.depth_render: the depth of each pixel from its ray's first hit)."""

import numpy as np
import trimesh

from vsigd.data.camera import pinhole_intrinsics
from vsigd.data.depth_render import look_at, render_depth
from vsigd.geometry.transforms import invert, make_transform, transform_points

WIDTH, HEIGHT, FOV_DEG = 80, 60, 45.0
BOX_EXTENTS = np.array([0.06, 0.04, 0.10])  # metres: a Panda-sized box, 10 cm tall
# The box stands on the table (top at z = 0), turned about z; the camera looks down at it.
T_WORLD_BOX = make_transform(trimesh.transformations.rotation_matrix(0.4, [0, 0, 1])[:3, :3],
                             [0.01, -0.02, BOX_EXTENTS[2] / 2])
T_WORLD_CAMERA = look_at(np.array([0.25, 0.12, 0.25]), np.array([0.0, 0.0, 0.04]))


def intrinsics() -> np.ndarray:
    return pinhole_intrinsics(WIDTH, HEIGHT, FOV_DEG)


def box_mesh() -> trimesh.Trimesh:
    box = trimesh.creation.box(BOX_EXTENTS)
    box.apply_transform(T_WORLD_BOX)
    return box


def table_mesh() -> trimesh.Trimesh:
    table = trimesh.creation.box((0.8, 0.8, 0.02))
    table.apply_translation([0.0, 0.0, -0.01])
    return table


def render(meshes, T_world_camera=T_WORLD_CAMERA):
    """(depth (H, W) metres, 0 where no ray hits; owner (H, W): the index in ``meshes`` of the
    mesh each pixel sees, -1 for none)."""
    return render_depth(meshes, T_world_camera, WIDTH, HEIGHT, FOV_DEG)


def box_distance(points_world: np.ndarray) -> np.ndarray:
    """Unsigned distance of world points to the box's surface (analytic)."""
    q = np.abs(transform_points(invert(T_WORLD_BOX), points_world)) - BOX_EXTENTS / 2
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    return np.abs(outside + np.minimum(q.max(axis=1), 0))
