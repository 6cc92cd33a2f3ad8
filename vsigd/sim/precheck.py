"""Verdicts that need no physics, decided on the exact meshes.

- Initial collision: the open hand (palm and two fingers, each convex) overlaps the object. An
  object surface point deeper than a tolerance inside a part is a half-space test against the
  part's hull; a part swallowed whole by the object (no surface point in it) is caught by the
  part's centroid lying inside the object.
- Nothing between the fingers: no object surface point in the closing region (and the region
  not inside the object), so closing cannot hold anything.
- How far the object reaches toward the open fingers, so that the physics can start them
  close to it (``SimConfig.preclose_clearance``) instead of simulating their empty approach.

Deciding these on the exact mesh, not on the convex pieces used for the dynamics, keeps the
pieces' approximations from failing grasps that clear the real surface. The surface points are
cut to the hand's slab across y and boxed per part before the half-space tests.
"""

from __future__ import annotations

import functools

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, cKDTree

from vsigd.geometry import gripper


@functools.cache
def _gripper_parts() -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]:
    """Per part (gripper frame, open hand): hull equations (F, 4), box (2, 3), centroid (3,)."""
    parts = []
    for mesh in gripper.gripper_meshes(gripper.MAX_OPENING):
        hull = ConvexHull(mesh.vertices)
        parts.append((hull.equations, np.stack([mesh.bounds[0], mesh.bounds[1]]),
                      mesh.centroid))
    return tuple(parts)


def surface_samples(mesh: trimesh.Trimesh, spacing: float, seed: int = 0):
    """(points, face normals): area-uniform surface samples ~``spacing`` apart, seeded."""
    n = int(np.ceil(mesh.area / spacing**2))
    samples, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return samples, mesh.face_normals[faces]


def _in_box(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(K,) mask of the columns of (3, K) coordinates ``p`` inside the box [lo, hi]."""
    x, y, z = p
    return (y > lo[1]) & (y < hi[1]) & (z > lo[2]) & (z < hi[2]) & (x > lo[0]) & (x < hi[0])


class Precheck:
    """Exact-geometry tests of many grasps on one object (build once per object)."""

    def __init__(self, mesh: trimesh.Trimesh, spacing: float, tolerance: float):
        self.mesh = mesh
        self.tolerance = tolerance
        self.spacing = spacing
        # the vertices join the samples for the surface tests (they carry the sharp corners);
        # the inside test uses the samples alone, whose face normals are exact
        self.samples, self.normals = surface_samples(mesh, spacing)
        self.tree = cKDTree(self.samples)
        self.points = np.concatenate([mesh.vertices, self.samples])

    def inside(self, points: np.ndarray) -> np.ndarray:
        """(M,) bool: points inside the object.

        The nearest surface sample's normal proposes, trimesh's ray test confirms: the normal
        alone is fooled by meshes with coincident faces of opposite orientation (the ACRONYM
        mug has some), and the ray test alone is slow. Points within two sample spacings of
        the surface count as outside; the surface tests settle them (a part's centre that close
        to the surface has the surface running through the part).
        """
        distance, nearest = self.tree.query(points)
        side = np.einsum("ij,ij->i", points - self.samples[nearest], self.normals[nearest])
        candidates = np.flatnonzero((side < 0) & (distance > 2 * self.spacing))
        inside = np.zeros(len(points), dtype=bool)
        if len(candidates):
            inside[candidates] = self.mesh.contains(points[candidates])
        return inside

    def run(self, T_obj_grasp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N,) bool initial collision, (N,) int object points between the open fingers and
        (N,) float how far from the hand's centre plane (m, along the closing axis) the
        farthest of them lies: NaN where none does."""
        T = np.asarray(T_obj_grasp, dtype=np.float64)
        parts = _gripper_parts()
        region = gripper.closing_region_bounds(gripper.MAX_OPENING)
        collides = np.zeros(len(T), dtype=bool)
        between = np.zeros(len(T), dtype=np.int64)
        reach = np.full(len(T), np.nan)
        lo = np.min([box[0] for _, box, _ in parts], axis=0)
        hi = np.max([box[1] for _, box, _ in parts], axis=0)
        for i, (R, t) in enumerate(zip(T[:, :3, :3], T[:, :3, 3], strict=True)):
            # x_grasp = R^T (x_obj - t); the hand is thin across y, so filter on y first
            y = self.points @ R[:, 1] - t @ R[:, 1]
            in_slab = (y > lo[1]) & (y < hi[1])
            xz = (self.points[in_slab] @ R[:, [0, 2]] - t @ R[:, [0, 2]]).T  # (2, K)
            keep = (xz[0] > lo[0]) & (xz[0] < hi[0]) & (xz[1] > lo[2]) & (xz[1] < hi[2])
            p = np.stack([xz[0, keep], y[in_slab][keep], xz[1, keep]])  # (3, K), grasp frame
            for equations, box, _ in parts:
                near = p[:, _in_box(p, box[0], box[1])]
                if near.shape[1]:
                    signed = equations[:, :3] @ near + equations[:, 3:]  # < 0: inside
                    if (signed.max(axis=0) < -self.tolerance).any():
                        collides[i] = True
                        break
            in_region = _in_box(p, region[0], region[1])
            between[i] = int(in_region.sum())
            if between[i]:
                reach[i] = float(np.abs(p[0, in_region]).max())
        # parts or a closing region swallowed whole: their centres lie inside the object
        centres = [c for _, _, c in parts] + [region.mean(axis=0)]
        world = np.einsum("nij,kj->nki", T[:, :3, :3], np.array(centres)) + T[:, None, :3, 3]
        inside = self.inside(world.reshape(-1, 3)).reshape(len(T), len(centres))
        collides |= inside[:, :3].any(axis=1)
        between[inside[:, 3]] = np.maximum(between[inside[:, 3]], 1)
        return collides, between, reach
