"""The side a single view misses, guessed by mirroring what it sees.

A depth camera sees an object's near side only; a grasp whose finger lands in the far side
starts in collision with something the cloud never showed. Many objects are close to symmetric
about a plane through their middle facing the camera (bottles, bowls, mugs, hats: the symmetry
prior of Bohg et al., "Mind the gap", ICRA 2011), so the far side is estimated by reflecting the
seen points through the plane perpendicular to the view direction at their far depth: a point at
depth d comes back at 2 d_mirror - d. The seen points farthest from the camera lie near the
silhouette, where the object is widest across the view, which is where the plane of a symmetric
object passes; a quantile rather than the farthest point keeps a few stray points (a handle's
edge, sensor noise) from pushing the plane back.
"""

from __future__ import annotations

import numpy as np


def mirror_far_side(points: np.ndarray, viewpoint: np.ndarray,
                    depth_quantile: float = 0.95) -> np.ndarray:
    """(P, 3): the seen ``points`` (P, 3) reflected through the plane perpendicular to the view
    direction (from ``viewpoint``, the camera centre (3,) in the points' frame, to their
    centroid) at the ``depth_quantile`` of their depths along it."""
    points = np.asarray(points, dtype=np.float64)
    viewpoint = np.asarray(viewpoint, dtype=np.float64).reshape(3)
    axis = points.mean(axis=0) - viewpoint
    distance = np.linalg.norm(axis)
    if not np.isfinite(distance) or distance == 0:
        raise ValueError(f"viewpoint {viewpoint.tolist()} is at the cloud's centroid: it must "
                         "be the camera centre, in the cloud's frame (metres)")
    axis /= distance
    depth = (points - viewpoint) @ axis
    plane = np.quantile(depth, depth_quantile)
    return points + (2.0 * (plane - depth))[:, None] * axis
