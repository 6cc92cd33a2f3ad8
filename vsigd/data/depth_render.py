"""Depth images of meshes by ray casting, with no display or GPU: one ray per pixel of a pinhole
camera (vsigd.data.camera's conventions: OpenCV frame, pixel centres at integer coordinates),
the first hit of each ray the surface that pixel sees. trimesh casts them (through Embree where
``embreex`` is installed: a 640 x 480 image in a fraction of a second).

The dataset's partial views (data_prep.views) and the tabletop evaluation
(vsigd.evaluation.tabletop) render with these cameras.
"""

from __future__ import annotations

import numpy as np

from vsigd.data.camera import pinhole_intrinsics
from vsigd.geometry.transforms import make_transform, transform_points


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """T_frame_cam of an OpenCV camera at ``eye`` looking at ``target`` (the frame's z is up)."""
    z = target - eye
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # points down in the image
    return make_transform(np.stack([x, y, z], axis=1), eye)


def pixel_rays(width: int, height: int, fov_deg: float) -> np.ndarray:
    """(H * W, 3) unit ray directions through pixel centres, camera frame."""
    K = pinhole_intrinsics(width, height, fov_deg)
    u, v = np.meshgrid(np.arange(width), np.arange(height))  # centres: OpenCV's convention
    d = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)],
                 -1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def render_depth(meshes, T_frame_camera: np.ndarray, width: int, height: int,
                 fov_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(depth (H, W) metres, 0 where no ray hits; owner (H, W): the index in ``meshes`` of the
    mesh each pixel sees, -1 for none) of trimesh meshes in one frame, seen by a camera at
    ``T_frame_camera`` with a vertical field of view ``fov_deg`` (K: pinhole_intrinsics)."""
    import trimesh

    scene = trimesh.util.concatenate(list(meshes))
    first_face = np.cumsum([0] + [len(m.faces) for m in meshes])
    rays = pixel_rays(width, height, fov_deg)
    origins = np.broadcast_to(T_frame_camera[:3, 3], rays.shape)
    hits, ray, tri = scene.ray.intersects_location(origins, rays @ T_frame_camera[:3, :3].T,
                                                   multiple_hits=False)
    depth = np.zeros(height * width)
    depth[ray] = transform_points(np.linalg.inv(T_frame_camera), hits)[:, 2]
    owner = np.full(height * width, -1)
    owner[ray] = np.searchsorted(first_face, tri, side="right") - 1
    return depth.reshape(height, width), owner.reshape(height, width)
