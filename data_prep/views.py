"""Partial point clouds: single views rendered by ray casting from random cameras.

No display or GPU: one ray per pixel of a pinhole camera, cast with trimesh (Embree through
``embreex`` when installed); the first hit of each ray is a visible point. Cameras sit on a
random direction around the object at a random distance (in bounding radii), aimed at the
object's centre moved by a small jitter. Camera frame: OpenCV (z forward, x right, y down);
``T_obj_cam`` maps camera coordinates into the object frame. With ``views.noise`` > 0 the stored
views are those of a noisy depth sensor at that level (vsigd.data.depth_noise).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from data_prep.errors import ObjectError
from vsigd.data.camera import pinhole_intrinsics
from vsigd.data.depth_noise import DepthNoise, noisy_view
from vsigd.data.depth_render import look_at, pixel_rays  # noqa: F401 (the views' cameras)

MAX_TRIES = 10  # redraws of a camera whose view holds no point (aimed past a thin object)


@dataclass
class Views:
    points: np.ndarray  # (V, M, 3) float32, object frame
    T_obj_cam: np.ndarray  # (V, 4, 4) float64
    visible_counts: np.ndarray  # (V,) int32, distinct points hit before resampling


def cast(mesh: trimesh.Trimesh, T_obj_cam: np.ndarray, rays_cam: np.ndarray) -> np.ndarray:
    """First hits (K, 3) of the camera's rays on ``mesh``, object frame."""
    origins = np.broadcast_to(T_obj_cam[:3, 3], rays_cam.shape)
    directions = rays_cam @ T_obj_cam[:3, :3].T
    hits, _, _ = mesh.ray.intersects_location(origins, directions, multiple_hits=False)
    return hits


def render_views(mesh: trimesh.Trimesh, center: np.ndarray, radius: float, cfg,
                 rng: np.random.Generator, noise_rng: np.random.Generator | None = None) -> Views:
    """``cfg.count`` views of ``mesh``, each resampled to ``cfg.points`` points.

    ``center`` and ``radius`` bound the object (the normalisation's centre and radius). A view
    with fewer hits than ``cfg.points`` repeats random hits to fill up (``visible_counts`` says
    how many were distinct). With ``cfg.noise`` > 0 each view is the hits as a noisy depth
    sensor at that level sees them (drawn from ``noise_rng``, so the cameras and the clean
    draws stay those of a noise-free build).
    """
    level = float(getattr(cfg, "noise", 0.0))
    if level > 0 and noise_rng is None:
        raise ValueError("render_views: views.noise > 0 needs a noise_rng")
    K = pinhole_intrinsics(cfg.width, cfg.height, cfg.fov_deg)
    rays = pixel_rays(cfg.width, cfg.height, cfg.fov_deg)
    points, poses, counts = [], [], []
    for v in range(cfg.count):
        for _ in range(MAX_TRIES):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            eye = center + direction * radius * rng.uniform(*cfg.distance)
            target = center + rng.uniform(-1, 1, 3) * cfg.look_at_jitter * radius
            T_obj_cam = look_at(eye, target)
            hits = cast(mesh, T_obj_cam, rays)
            if len(hits):
                break
        else:
            raise ObjectError(f"view {v}: no camera of {MAX_TRIES} saw the object")
        pick = rng.choice(len(hits), cfg.points, replace=len(hits) < cfg.points)
        if len(hits) < cfg.points:  # every hit at least once, then random repeats
            pick[: len(hits)] = rng.permutation(len(hits))
        view = hits[pick]
        if level > 0:
            try:
                view = noisy_view(hits, T_obj_cam, K, (cfg.height, cfg.width), DepthNoise(),
                                  noise_rng, level, num_points=cfg.points)
            except ValueError as e:
                raise ObjectError(f"view {v}: {e}") from None
        points.append(view)
        poses.append(T_obj_cam)
        counts.append(len(hits))
    return Views(points=np.asarray(points, dtype=np.float32), T_obj_cam=np.asarray(poses),
                 visible_counts=np.asarray(counts, dtype=np.int32))
