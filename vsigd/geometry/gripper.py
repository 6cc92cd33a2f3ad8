"""The Franka Panda hand in ACRONYM's grasp frame.

Gripper frame (ACRONYM): origin at the hand base, z is the approach direction, x the closing
direction. Geometry comes from pybullet_data's Panda collision meshes
(``franka_panda/meshes/collision/hand.obj`` and ``finger.obj``), placed as the Panda URDF places
them and rotated +90 deg about z from the URDF's ``panda_hand`` link into the ACRONYM frame; the
result matches ACRONYM's ``franka_gripper_collision_mesh.stl`` vertex for vertex (see tests).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import trimesh

MAX_OPENING = 0.08  # m, Panda stroke (two fingers x 0.04 m)
FINGER_JOINT_Z = 0.0584  # m, finger base above the hand base (panda.urdf finger joints)
FINGER_LENGTH = 0.0538  # m, finger.obj z extent
FINGERTIP_Z = FINGER_JOINT_Z + FINGER_LENGTH  # 0.1122 m, ACRONYM's fingertip height
PINCH_CENTRE = np.array([0.0, 0.0, 0.1034])  # m, ACRONYM's grasp point between the pads
FINGER_HALF_WIDTH = 0.0105  # m, finger.obj half extent across the closing axis (gripper y)
PALM_TOP_Z = 0.0659622  # m, hand.obj's top face: the closing region starts above the palm

# URDF panda_hand link -> ACRONYM gripper frame: +90 deg about z (URDF fingers slide along y,
# ACRONYM's close along x; the URDF's left finger ends up on -x).
T_GRIPPER_HAND = np.array(
    [[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def panda_mesh_dir() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath()) / "franka_panda" / "meshes" / "collision"


@functools.cache
def _load_link_mesh(name: str) -> trimesh.Trimesh:
    path = panda_mesh_dir() / f"{name}.obj"
    if not path.exists():
        raise FileNotFoundError(f"Panda collision mesh {path} is missing: reinstall pybullet")
    mesh = trimesh.load(path, force="mesh", process=True)
    mesh.merge_vertices()  # the OBJ stores each face's corners apart; merged it is watertight
    return mesh


def hand_mesh() -> trimesh.Trimesh:
    """The palm (no fingers) in the gripper frame."""
    mesh = _load_link_mesh("hand").copy()
    mesh.apply_transform(T_GRIPPER_HAND)
    return mesh


def finger_transforms(opening: float = MAX_OPENING) -> tuple[np.ndarray, np.ndarray]:
    """Poses (gripper frame) of the two finger links for a given opening (m between pads).

    Returns (T_gripper_left, T_gripper_right); the left finger sits on -x, the right on +x.
    """
    half = float(np.clip(opening, 0.0, MAX_OPENING)) / 2
    left = np.eye(4)
    left[:3, 3] = [0.0, half, FINGER_JOINT_Z]
    right = np.eye(4)
    right[:3, :3] = np.diag([-1.0, -1.0, 1.0])  # the URDF turns the right finger 180 deg about z
    right[:3, 3] = [0.0, -half, FINGER_JOINT_Z]
    return T_GRIPPER_HAND @ left, T_GRIPPER_HAND @ right


def finger_mesh() -> trimesh.Trimesh:
    """One finger in its own link frame (pad face at link y = 0, base at link z = 0)."""
    return _load_link_mesh("finger").copy()


def gripper_meshes(opening: float = MAX_OPENING) -> list[trimesh.Trimesh]:
    """[hand, left finger, right finger] in the gripper frame, each convex and watertight."""
    parts = [hand_mesh()]
    for T in finger_transforms(opening):
        finger = finger_mesh()
        finger.apply_transform(T)
        parts.append(finger)
    return parts


@functools.lru_cache(maxsize=4)
def _gripper_mesh_cached(opening: float) -> trimesh.Trimesh:
    return trimesh.util.concatenate(gripper_meshes(opening))


def gripper_mesh(opening: float = MAX_OPENING) -> trimesh.Trimesh:
    """The whole hand (palm and both fingers) in the gripper frame, as one mesh."""
    return _gripper_mesh_cached(float(opening)).copy()


def closing_region_bounds(opening: float = MAX_OPENING) -> np.ndarray:
    """(2, 3) axis-aligned box swept by the finger pads when they close, gripper frame."""
    half = float(np.clip(opening, 0.0, MAX_OPENING)) / 2
    return np.array(
        [[-half, -FINGER_HALF_WIDTH, PALM_TOP_Z], [half, FINGER_HALF_WIDTH, FINGERTIP_Z]]
    )


def in_box(points, lo, hi):
    """Mask (...) of points (..., 3) inside the box [lo, hi], bounds included; numpy or torch."""
    return ((points >= lo) & (points <= hi)).all(-1)


def in_closing_region(points_gripper: np.ndarray, opening: float = MAX_OPENING) -> np.ndarray:
    """Boolean mask of (..., 3) points (gripper frame) inside the region between the fingers."""
    return in_box(np.asarray(points_gripper), *closing_region_bounds(opening))


def points_in_gripper_frame(points, T_obj_grasp):
    """Object-frame points (..., P, 3) seen from each of N grasps (..., N, 4, 4) -> (..., N, P, 3),
    x_g = R^T (x_o - t); numpy arrays or torch tensors, leading dimensions broadcast (e.g. B
    objects' clouds (B, P, 3) and their grasps (B, N, 4, 4))."""
    R, t = T_obj_grasp[..., :3, :3], T_obj_grasp[..., :3, 3]
    return (points[..., None, :, :] - t[..., :, None, :]) @ R  # rows x^T R = (R^T x)^T


def points_in_boxes(points: np.ndarray, T_obj_grasp: np.ndarray, lo, hi,
                    chunk: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (grasp index, point index) of object points (P, 3) that fall inside the box
    [lo, hi] of the gripper frame at each pose (N, 4, 4), bounds included (``in_box``).

    Computed axis by axis -- the thin y axis of the hand first -- so that only the points still
    inside are carried on: a few times faster than moving every point into every gripper frame.
    """
    R = T_obj_grasp[:, :3, :3]
    offset = np.einsum("gi,gik->gk", T_obj_grasp[:, :3, 3], R)  # the pose's origin, per axis
    grasp_ids, point_ids = [np.zeros(0, dtype=np.int64)], [np.zeros(0, dtype=np.int64)]  # N = 0
    for start in range(0, len(T_obj_grasp), chunk):
        sl = slice(start, start + chunk)
        c = points @ R[sl, :, 1].T - offset[sl, 1]  # (P, n): gripper y of every point
        p, g = np.nonzero((c >= lo[1]) & (c <= hi[1]))
        g = g + start
        for k in (2, 0):
            c = np.einsum("pi,pi->p", points[p], R[g, :, k]) - offset[g, k]
            keep = (c >= lo[k]) & (c <= hi[k])
            p, g = p[keep], g[keep]
        grasp_ids.append(g)
        point_ids.append(p)
    return np.concatenate(grasp_ids), np.concatenate(point_ids)


def closing_region_counts(points_obj: np.ndarray, T_obj_grasp: np.ndarray,
                          opening: float = MAX_OPENING) -> np.ndarray:
    """Number of object points (P, 3) inside each grasp's (N, 4, 4) closing region, (N,) int."""
    grasp_ids, _ = points_in_boxes(np.asarray(points_obj, dtype=np.float64), T_obj_grasp,
                                   *closing_region_bounds(opening))
    return np.bincount(grasp_ids, minlength=len(T_obj_grasp))


def surface_points(n: int, seed: int = 0, opening: float = MAX_OPENING) -> np.ndarray:
    """(n, 3) points sampled uniformly on the gripper's surface (gripper frame), seeded."""
    mesh = gripper_mesh(opening)
    rng = np.random.default_rng(seed)
    # trimesh.sample draws with numpy's global state; sample by area ourselves for a seed.
    areas = mesh.area_faces
    faces = rng.choice(len(areas), size=n, p=areas / areas.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    tri = mesh.triangles[faces]
    return tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])


def hand_extreme_points(opening: float = MAX_OPENING, closing_region: bool = True) -> np.ndarray:
    """(V, 3) gripper-frame points among which the extremes of any linear function over the open
    hand (palm, fingers and, with ``closing_region``, the region between them) lie: the meshes'
    vertices and the closing box's corners. The minimum of a height over a mesh is reached at
    one of its vertices, so they give it exactly, where sampled surface points would miss
    edges."""
    vertices = _gripper_mesh_cached(float(opening)).vertices
    if not closing_region:
        return vertices
    corners = np.array(np.meshgrid(*closing_region_bounds(opening).T)).reshape(3, -1).T
    return np.concatenate([vertices, corners])


def lowest_heights(T_frame_grasp: np.ndarray, normal, offset: float,
                   opening: float = MAX_OPENING, closing_region: bool = True) -> np.ndarray:
    """(N,) signed height above the plane ``x @ normal + offset = 0`` (unit normal, frame
    coordinates) of the lowest point of the hand at each pose (N, 4, 4): palm, fingers and,
    with ``closing_region``, the region between them (hand_extreme_points)."""
    hand = hand_extreme_points(opening, closing_region)
    T = np.asarray(T_frame_grasp, dtype=np.float64).reshape(-1, 4, 4)
    normal = np.asarray(normal, dtype=np.float64)
    # height of R p + t: p . (R^T n) + t . n + offset
    heights = hand @ (normal @ T[:, :3, :3]).T + T[:, :3, 3] @ normal + offset  # (V, N)
    return heights.min(axis=0)
