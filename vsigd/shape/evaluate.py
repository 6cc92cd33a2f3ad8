"""Reconstruction quality of one object: the metrics of vsigd.metrics.surface, the decoded
surface's connected components, or a failure."""

from __future__ import annotations

import numpy as np
import trimesh

from vsigd.geometry.normalization import Normalization
from vsigd.metrics.surface import compare_surfaces
from vsigd.shape.reconstruct import SurfaceExtractionError, reconstruct

# Surface samples per mesh for the metrics, a common choice: the metric's own sampling noise
# shrinks as 1 / sqrt(samples), and a rerun with another seed shows it against the differences
# between models.
SURFACE_SAMPLES = 10_000
# F-score thresholds (m): 2 mm is about a thin wall, 5 mm about a finger pad's tolerance
FSCORE_THRESHOLDS = (0.002, 0.005)
# Components smaller than this share of the decoded surface's area are not counted: marching
# cubes leaves specks of a few cells where the SDF grazes zero, which no grasp touches.
MIN_COMPONENT_AREA = 0.01


def sample_surface(mesh: trimesh.Trimesh, count: int, seed: int = 0) -> np.ndarray:
    return sample_surface_with_normals(mesh, count, seed)[0]


def sample_surface_with_normals(mesh: trimesh.Trimesh, count: int,
                                seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    points, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(points), np.asarray(mesh.face_normals[faces])


def surface_components(mesh: trimesh.Trimesh) -> tuple[int, bool]:
    """(connected components holding at least MIN_COMPONENT_AREA of the area, whether every one
    of them is closed)."""
    parts = mesh.split(only_watertight=False, repair=False)  # repair would fill the holes
    total = sum(p.area for p in parts) or 1.0
    kept = [p for p in parts if p.area >= MIN_COMPONENT_AREA * total]
    return len(kept), all(p.is_watertight for p in kept)


def failed_reconstruction(reason: str) -> dict:
    nan = float("nan")
    return {"cd": nan, "cd_l2": nan, "cd_norm": nan, "cd_l2_norm": nan, "uhd": nan,
            "normal_consistency": nan, "components": 0, "closed": False,
            **{f"fscore_{round(t * 1000)}mm": 0.0 for t in FSCORE_THRESHOLDS},
            "failed": True, "reason": reason, "mesh": None}


def evaluate_reconstruction(net, cloud_obj: np.ndarray, true_mesh: trimesh.Trimesh,
                            resolution: int = 64, samples: int = SURFACE_SAMPLES,
                            device="cpu") -> dict:
    """One object's cloud against its true mesh: {"cd", "cd_l2", "uhd" (metres, m^2),
    "cd_norm", "cd_l2_norm" (the true object's normalised units, vsigd.geometry.normalization),
    "normal_consistency", "fscore_2mm", "fscore_5mm", "components", "closed", "failed",
    "mesh"}. A failed extraction scores F 0 and NaN distances."""
    try:
        recon = reconstruct(net, cloud_obj, resolution, device)
    except SurfaceExtractionError as e:
        return failed_reconstruction(str(e))
    if len(recon.faces) == 0:
        return failed_reconstruction("the decoded surface has no faces")
    true_pts, true_normals = sample_surface_with_normals(true_mesh, samples, seed=0)
    recon_pts, recon_normals = sample_surface_with_normals(recon, samples, seed=1)
    m = compare_surfaces(recon_pts, recon_normals, true_pts, true_normals, FSCORE_THRESHOLDS)
    scale = Normalization.fit(true_mesh.vertices).scale
    components, closed = surface_components(recon)
    return {"cd": m.cd, "cd_l2": m.cd_l2, "cd_norm": m.cd / scale,
            "cd_l2_norm": m.cd_l2 / scale ** 2, "uhd": m.uhd,
            "normal_consistency": m.normal_consistency,
            **{f"fscore_{round(t * 1000)}mm": f for t, f in m.fscore.items()},
            "components": components, "closed": closed, "failed": False, "mesh": recon}
