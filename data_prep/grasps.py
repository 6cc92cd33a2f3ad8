"""Antipodal grasp candidates, the gripper-collision pre-filter, and per-view grasp masks.

A candidate: a surface point p with outward normal n; the opposing contact q is where a ray from
p along -n leaves the object. The closing axis (gripper x) runs from p to q; the approach axis
(gripper z) is perpendicular to it at a random roll about the closing axis; the hand is placed
so that its pinch centre, moved along the approach axis by a random depth, sits at the
contacts' midpoint. Grasp frame (ACRONYM): z approach, x closing, origin at the hand base.
"""

from __future__ import annotations

import numpy as np
import trimesh

from data_prep.pointclouds import sample_surface
from vsigd.geometry import gripper
from vsigd.geometry.hand_occupancy import points_inside_hand

BATCH = 2048  # most contacts drawn per round of sampling (fewer when few poses are missing)
PROBE_POINTS = 64  # gripper surface points tested for lying inside the object
COARSE_POINTS = 512  # object points of the first, cheap collision pass


def collides(points_obj: np.ndarray, object_contains, T_obj_grasp: np.ndarray) -> np.ndarray:
    """(N,) bool: does the open hand at each pose hit the object?

    Two tests: an object surface point inside the hand (looked up in its occupancy grid), or
    one of the hand's probe points inside the object (a finger buried whole in a thick object
    holds no surface point). ``points_obj`` must be in random order (as sampled): its first
    COARSE_POINTS points rule out most poses cheaply before all points test the rest.
    ``object_contains(points (K, 3)) -> (K,) bool`` is the object's containment test.
    """
    hit = np.zeros(len(T_obj_grasp), dtype=bool)
    for n in (COARSE_POINTS, len(points_obj)):
        alive = np.flatnonzero(~hit)
        hit[alive] = points_inside_hand(points_obj[:n], T_obj_grasp[alive]) > 0
    alive = np.flatnonzero(~hit)
    R, t = T_obj_grasp[alive, :3, :3], T_obj_grasp[alive, :3, 3]
    probes_obj = np.einsum("nij,pj->npi", R, gripper.surface_points(PROBE_POINTS, seed=0))
    inside = object_contains((probes_obj + t[:, None]).reshape(-1, 3))
    hit[alive] = inside.reshape(len(alive), PROBE_POINTS).any(axis=1)
    return hit


def grasp_poses(p: np.ndarray, q: np.ndarray, roll: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """T_obj_grasp (N, 4, 4) closing from contact p towards contact q (N, 3).

    ``roll`` (N,) radians turns the approach axis about the closing axis; ``depth`` (N,) metres
    moves the contacts' midpoint along the approach axis from the pinch centre.
    """
    x = q - p
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    helper = np.where(np.abs(x[:, [0]]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(x, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(x, u)
    z = np.cos(roll)[:, None] * u + np.sin(roll)[:, None] * w
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=2)  # columns: gripper axes in the object frame
    pinch = gripper.PINCH_CENTRE[None] + depth[:, None] * np.array([0.0, 0.0, 1.0])
    T = np.tile(np.eye(4), (len(p), 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = (p + q) / 2 - np.einsum("nij,nj->ni", R, pinch)
    return T


def _first_exit(mesh: trimesh.Trimesh, origins: np.ndarray, directions: np.ndarray,
                min_distance: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per ray, its nearest hit farther than ``min_distance``: (points, ray ids, triangle ids).

    All hits are asked for and the nearest real one kept, because intersectors differ on a ray
    that starts next to a face: Embree skips that face, trimesh's own (used when embreex is
    missing) reports it at distance ~0, which would turn every contact into a self-hit.
    """
    hits, ray, tri = mesh.ray.intersects_location(origins, directions, multiple_hits=True)
    distance = np.einsum("ij,ij->i", hits - origins[ray], directions[ray])
    keep = distance > min_distance
    hits, ray, tri, distance = hits[keep], ray[keep], tri[keep], distance[keep]
    order = np.lexsort((distance, ray))  # by ray, nearest first
    first = order[np.r_[True, ray[order][1:] != ray[order][:-1]]] if len(order) else order
    return hits[first], ray[first], tri[first]


def sample_candidates(mesh: trimesh.Trimesh, surface_points: np.ndarray, cfg,
                      rng: np.random.Generator) -> tuple[np.ndarray, dict]:
    """Up to ``cfg.num_candidates`` collision-free antipodal poses T_obj_grasp (N, 4, 4).

    ``surface_points`` (P, 3) is the dense object cloud the collision test uses. Returns the
    poses and counters of what was drawn and rejected.
    """
    scale = float(np.linalg.norm(mesh.extents))
    cos_max = np.cos(np.deg2rad(cfg.max_contact_angle_deg))
    kept, stats = [], {"contacts": 0, "antipodal": 0, "collision_free": 0}
    budget = cfg.max_attempts * cfg.num_candidates + BATCH  # a full batch even for few poses
    while stats["collision_free"] < cfg.num_candidates and stats["contacts"] < budget:
        batch = int(np.clip(4 * (cfg.num_candidates - stats["collision_free"]), 256, BATCH))
        p, n = sample_surface(mesh, batch, seed=rng)
        stats["contacts"] += batch
        q, ray, tri = _first_exit(mesh, p - n * 1e-5 * scale, -n, 2e-5 * scale)
        p, n = p[ray], n[ray]
        width = np.linalg.norm(q - p, axis=1)
        facing = np.einsum("ij,ij->i", mesh.face_normals[tri], -n)  # exit normal vs closing axis
        ok = (width >= cfg.min_width) & (width <= cfg.max_width) & (facing >= cos_max)
        p, q = p[ok], q[ok]
        stats["antipodal"] += len(p)
        if len(p) == 0:
            continue
        roll = rng.uniform(0, 2 * np.pi, len(p))
        depth = rng.uniform(*cfg.depth_range, len(p))
        T = grasp_poses(p, q, roll, depth)
        T = T[~collides(surface_points, mesh.contains, T)]
        stats["collision_free"] += len(T)
        kept.append(T)
    T = np.concatenate(kept) if kept else np.zeros((0, 4, 4))
    return T[: cfg.num_candidates], stats


def view_masks(view_points: np.ndarray, T_obj_grasp: np.ndarray) -> np.ndarray:
    """(V, G) bool: grasp g is valid for view v when its closing region holds at least one of
    that view's points (the rule for training on partial clouds)."""
    masks = np.zeros((len(view_points), len(T_obj_grasp)), dtype=bool)
    for v, points in enumerate(view_points):
        masks[v] = gripper.closing_region_counts(points, T_obj_grasp) > 0
    return masks
