"""Reconstruction quality of one object: CD and UHD (vsigd.metrics.surface), or a failure."""

from __future__ import annotations

import numpy as np
import trimesh

from vsigd.metrics.surface import chamfer_distance, unidirectional_hausdorff
from vsigd.shape.reconstruct import SurfaceExtractionError, reconstruct

# Surface samples per mesh for CD/UHD, a common choice: the metric's own sampling noise shrinks as
# 1 / sqrt(samples), and a rerun with another seed shows it against the differences between models.
SURFACE_SAMPLES = 10_000


def sample_surface(mesh: trimesh.Trimesh, count: int, seed: int = 0) -> np.ndarray:
    points, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points)


def evaluate_reconstruction(net, cloud_obj: np.ndarray, true_mesh: trimesh.Trimesh,
                            resolution: int = 64, samples: int = SURFACE_SAMPLES,
                            device="cpu") -> dict:
    """{"cd", "uhd" (metres), "failed", "mesh"} for one object's cloud and its true mesh."""
    try:
        recon = reconstruct(net, cloud_obj, resolution, device)
    except SurfaceExtractionError as e:
        return {"cd": float("nan"), "uhd": float("nan"), "failed": True, "reason": str(e),
                "mesh": None}
    true_pts = sample_surface(true_mesh, samples, seed=0)
    recon_pts = sample_surface(recon, samples, seed=1)
    return {"cd": chamfer_distance(recon_pts, true_pts),
            "uhd": unidirectional_hausdorff(true_pts, recon_pts), "failed": False,
            "mesh": recon}
