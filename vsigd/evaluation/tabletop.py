"""Objects on a table, seen by one depth camera: the inputs and the table check of the tabletop
evaluation (``python -m vsigd evaluate --table``).

Each object rests on a table (its top at world z = 0) in one of its stable poses
(trimesh.poses.compute_stable_poses, drawn by their probability), turned about the vertical by a
random angle; a camera of a robot's kind (640 x 480, 58 deg vertical field of view) 0.55-0.7 m
away and 35-55 deg above the table looks at it. The depth image is ray cast
(vsigd.data.depth_render), with depth noise at a chosen level (vsigd.data.depth_noise), and the
methods get it as a robot's grasp pipeline would: the depth image, the intrinsics and the camera
pose, no mask (``GraspGenerator.generate_from_depth``: segmentation, the table as support
plane). Every draw is seeded by (seed, object, view), so reruns see the same scenes.

The grasps are judged in the object's frame by the simulator, as single objects are, and a grasp
whose hand (palm or fingers) reaches into the table fails as ``table_collision`` whatever the
simulator says: the object rests on the table, so the hand must not pass through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsigd.data.camera import pinhole_intrinsics
from vsigd.data.depth_noise import DepthNoise, apply_depth_noise
from vsigd.data.depth_render import look_at, render_depth
from vsigd.data.seeding import rng_for
from vsigd.geometry import gripper

# The camera: a RealSense D435's depth stream at 640 x 480 has a 58 deg vertical field of view;
# a robot looks at a table from 0.55-0.7 m, 35-55 deg above it (a wrist or a head camera).
IMAGE_SIZE = (640, 480)
FOV_DEG = 58.0
DISTANCE_M = (0.55, 0.7)
ELEVATION_DEG = (35.0, 55.0)
# The table: 1 m square, 2 cm thick, its top at z = 0 (wider than the camera's view of it).
TABLE_SIZE_M = (1.0, 1.0, 0.02)
# A hand point may touch the table this deep before it counts as a collision: the fingertips of
# a grasp of a flat object rest on it, and a millimetre is below the simulator's resolution.
TABLE_CONTACT_M = 0.001


@dataclass
class TableView:
    """One object on the table as the camera sees it."""

    depth: np.ndarray  # (H, W) metres, 0 for no reading
    K: np.ndarray  # 3 x 3 intrinsics, OpenCV's pixel convention
    T_world_camera: np.ndarray  # 4 x 4, OpenCV camera frame
    T_world_obj: np.ndarray  # 4 x 4, the object's pose on the table
    object_pixels: int  # pixels that see the object


def stable_pose(mesh, rng: np.random.Generator) -> np.ndarray:
    """T_world_obj of ``mesh`` resting on the plane z = 0 in one of its stable poses (drawn by
    probability, vsigd.data.resting_poses), turned about z by a random angle, its centre of mass
    over the origin."""
    import trimesh

    from vsigd.data.resting_poses import resting_poses

    rest = resting_poses(mesh, np.zeros((0, 4, 4)))
    pose = rest.poses[rng.choice(len(rest.poses), p=rest.probabilities)]
    turn = trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * np.pi), [0, 0, 1])
    pose = turn @ pose
    centre = mesh.center_mass if mesh.is_watertight else mesh.centroid
    pose[:2, 3] -= (pose[:3, :3] @ centre + pose[:3, 3])[:2]
    return pose


def camera_above(target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """T_world_camera of a camera DISTANCE_M from ``target``, ELEVATION_DEG above the table,
    at a random azimuth, looking at it."""
    distance = rng.uniform(*DISTANCE_M)
    elevation = np.deg2rad(rng.uniform(*ELEVATION_DEG))
    azimuth = rng.uniform(0, 2 * np.pi)
    eye = target + distance * np.array([np.cos(elevation) * np.cos(azimuth),
                                        np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
    return look_at(eye, target)


def table_view(mesh, seed: int, object_id: str, view: int = 0,
               noise: float = 0.0) -> TableView:
    """The object ``mesh`` on the table and its depth image (see the module's docstring)."""
    import trimesh

    rng = rng_for(seed, object_id, "table", view)
    T_world_obj = stable_pose(mesh, rng)
    resting = mesh.copy()
    resting.apply_transform(T_world_obj)
    table = trimesh.creation.box(TABLE_SIZE_M)
    table.apply_translation([0.0, 0.0, -TABLE_SIZE_M[2] / 2])
    target = resting.bounds.mean(axis=0)
    T_world_camera = camera_above(target, rng)
    width, height = IMAGE_SIZE
    depth, owner = render_depth([resting, table], T_world_camera, width, height, FOV_DEG)
    if noise > 0:
        depth = apply_depth_noise(depth, DepthNoise(), rng_for(seed, object_id, "table_noise",
                                                                view), noise)
    return TableView(depth, pinhole_intrinsics(width, height, FOV_DEG), T_world_camera,
                     T_world_obj, int((owner == 0).sum()))


def table_collisions(grasps_world: np.ndarray, contact: float = TABLE_CONTACT_M) -> np.ndarray:
    """(N,) bool: the grasps (N, 4, 4) T_world_grasp whose open hand (palm or fingers, not the
    empty space between them) reaches more than ``contact`` into the table (z < 0)."""
    T = np.asarray(grasps_world, dtype=np.float64).reshape(-1, 4, 4)
    return gripper.lowest_heights(T, [0.0, 0.0, 1.0], 0.0, closing_region=False) < -contact


def judged_on_table(grasps_world: np.ndarray, view: TableView, seconds: float):
    """A Generated of grasps T_world_grasp of the object on the table: in the object's frame
    for the simulator, those into the table prejudged ``table_collision``."""
    from vsigd.evaluation.methods import Generated

    grasps_world = np.asarray(grasps_world, dtype=np.float64).reshape(-1, 4, 4)
    into = table_collisions(grasps_world)
    return Generated(np.linalg.inv(view.T_world_obj) @ grasps_world, seconds,
                     prejudged=np.where(into, "table_collision", ""))
