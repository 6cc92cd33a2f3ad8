"""Scenes of several objects on a table, for ``python -m vsigd evaluate-scenes``.

- ``drop_scene``: objects dropped onto a table in pybullet from seeded poses above it and left to
  rest (their convex hulls collide: resting poses are the hull's), then seen by a camera of the
  tabletop evaluation's kind (vsigd.evaluation.tabletop), with the true instance mask.
- ``SceneJudge``: one grasp of one object in the scene. The hand must not reach into the table
  (``table_collision``) nor overlap another object or hold one between its fingers
  (``collision``, naming the neighbour: the exact-mesh test of the simulator's precheck, on the
  neighbour where it rests); a grasp that clears both is simulated on its object alone, as the
  single-object benchmark does. The neighbours are obstacles where they rest: what the fingers
  would push while closing is not simulated.
- ``clear_table``: rounds of pick, remove, replan: each round the planner sees the remaining
  objects, the best grasp is executed, a held object leaves the table; up to ``max_attempts``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vsigd.evaluation.tabletop import (
    FOV_DEG,
    IMAGE_SIZE,
    TABLE_SIZE_M,
    camera_above,
    table_collisions,
)

# Where objects are dropped: over a square this wide at the table's centre, their lowest point
# this high above the table, then left to settle for this long (simulated seconds).
DROP_AREA_M = 0.24
DROP_HEIGHT_M = (0.02, 0.12)
SETTLE_SECONDS = 2.0
SETTLE_STEP = 1.0 / 240.0  # pybullet's default step
# An object that came to rest beyond the table's edge is left out of the scene.
TABLE_HALF_M = TABLE_SIZE_M[0] / 2
# The table the objects are dropped on, in the physics only: the rendered one's top (z = 0) and
# width, half a metre deep. A knife a few millimetres thin can pass through a 2 cm slab within
# one step: one of the test split's scenes lost a knife 66 m below the table that way, and the
# camera aimed at the scene's middle then saw nothing.
DROP_TABLE_DEPTH_M = 0.5
# An object rests on the table when its lowest point lies above this (metres); one below fell
# through it or off its edge, and the scene leaves it out.
RESTING_FLOOR_M = -0.01


@dataclass
class Scene:
    meshes: list  # trimesh meshes, each in its own object frame
    poses: np.ndarray  # (K, 4, 4) T_world_obj where each rests
    names: list  # object ids
    masses: list
    frictions: list

    def world_meshes(self, keep=None) -> list:
        keep = range(len(self.meshes)) if keep is None else keep
        out = []
        for i in keep:
            mesh = self.meshes[i].copy()
            mesh.apply_transform(self.poses[i])
            out.append(mesh)
        return out


def drop_scene(meshes, names, masses, frictions, seed: int) -> Scene:
    """The objects dropped one after another onto the table from seeded poses, at rest."""
    import pybullet
    from pybullet_utils.bullet_client import BulletClient
    from scipy.spatial.transform import Rotation

    from vsigd.geometry.transforms import transform_points

    rng = np.random.default_rng(seed)
    bullet = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        bullet.setGravity(0, 0, -9.81)
        table = bullet.createCollisionShape(
            pybullet.GEOM_BOX, halfExtents=[*(s / 2 for s in TABLE_SIZE_M[:2]),
                                            DROP_TABLE_DEPTH_M / 2])
        bullet.createMultiBody(0, table, basePosition=[0, 0, -DROP_TABLE_DEPTH_M / 2])
        bodies, floor = [], 0.0
        for mesh, mass, friction in zip(meshes, masses, frictions, strict=True):
            hull = mesh.convex_hull
            centre = hull.center_mass
            shape = bullet.createCollisionShape(pybullet.GEOM_MESH,
                                                vertices=(hull.vertices - centre).tolist())
            R = Rotation.random(random_state=rng)
            lowest = float((R.apply(hull.vertices - centre))[:, 2].min())
            xy = rng.uniform(-DROP_AREA_M / 2, DROP_AREA_M / 2, 2)
            z = floor - lowest + rng.uniform(*DROP_HEIGHT_M)
            body = bullet.createMultiBody(float(mass), shape, basePosition=[*xy, z],
                                          baseOrientation=R.as_quat().tolist())
            bullet.changeDynamics(body, -1, lateralFriction=float(friction))
            bodies.append((body, centre))
            for _ in range(int(SETTLE_SECONDS / SETTLE_STEP)):
                bullet.stepSimulation()
        poses = []
        for body, centre in bodies:
            position, quaternion = bullet.getBasePositionAndOrientation(body)
            T = np.eye(4)
            T[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
            T[:3, 3] = np.asarray(position) - T[:3, :3] @ centre  # body origin: the hull's COM
            poses.append(T)
    finally:
        bullet.disconnect()
    poses = np.array(poses)
    lowest = np.array([transform_points(T, mesh.vertices)[:, 2].min()
                       for mesh, T in zip(meshes, poses, strict=True)])
    on_table = (np.abs(poses[:, :2, 3]).max(axis=1) < TABLE_HALF_M) & (lowest > RESTING_FLOOR_M)
    keep = np.flatnonzero(on_table)
    return Scene([meshes[i] for i in keep], poses[keep], [names[i] for i in keep],
                 [masses[i] for i in keep], [frictions[i] for i in keep])


def scene_camera(scene: Scene, seed: int, view: int = 0) -> np.ndarray:
    """T_world_camera of a camera above the table, aimed at the scene's middle."""
    from vsigd.data.seeding import rng_for

    bounds = np.array([m.bounds for m in scene.world_meshes()])
    target = (bounds[:, 0].min(axis=0) + bounds[:, 1].max(axis=0)) / 2
    return camera_above(target, rng_for(seed, "scene camera", view))


def render_scene(scene: Scene, T_world_camera: np.ndarray, keep=None):
    """(depth (H, W) metres, instances (H, W): 1 + the index of the object each pixel sees in
    ``keep``'s order (default all), 0 for the table and nothing)."""
    import trimesh

    from vsigd.data.depth_render import render_depth

    table = trimesh.creation.box(TABLE_SIZE_M)
    table.apply_translation([0.0, 0.0, -TABLE_SIZE_M[2] / 2])
    objects = scene.world_meshes(keep)
    width, height = IMAGE_SIZE
    depth, owner = render_depth([*objects, table], T_world_camera, width, height, FOV_DEG)
    instances = np.where((owner >= 0) & (owner < len(objects)), owner + 1, 0)
    return depth, instances


@dataclass
class Verdict:
    success: np.ndarray  # (N,) bool
    reason: np.ndarray  # (N,) str: the simulator's, or table_collision, collision
    neighbour: np.ndarray  # (N,) int: the scene index of the object hit, -1 for none


class SceneJudge:
    """Grasps of the objects of a scene, judged with the others there (module docstring)."""

    def __init__(self, scene: Scene, simulator, spacing: float = 0.002,
                 tolerance: float = 0.0005):
        from vsigd.sim.precheck import Precheck

        self.scene, self.simulator = scene, simulator
        self.prechecks = [Precheck(m, spacing, tolerance) for m in scene.meshes]

    def judge(self, target: int, grasps_world: np.ndarray, present=None,
              workers: int = 1) -> Verdict:
        """Grasps (N, 4, 4) T_world_grasp of object ``target``, with the objects ``present``
        (scene indices; default all) on the table."""
        grasps_world = np.asarray(grasps_world, dtype=np.float64).reshape(-1, 4, 4)
        n = len(grasps_world)
        present = range(len(self.scene.meshes)) if present is None else present
        reason = np.full(n, "", dtype=object)
        neighbour = np.full(n, -1)
        reason[table_collisions(grasps_world)] = "table_collision"
        for other in present:
            if other == target:
                continue
            local = np.linalg.inv(self.scene.poses[other]) @ grasps_world
            hits, between, _ = self.prechecks[other].run(local)
            hit = (hits | (between > 0)) & (reason == "")
            reason[hit], neighbour[hit] = "collision", other
        success = np.zeros(n, dtype=bool)
        free = np.flatnonzero(reason == "")
        if len(free):
            local = np.linalg.inv(self.scene.poses[target]) @ grasps_world[free]
            result = self.simulator.evaluate(self.scene.meshes[target], local,
                                             mass=self.scene.masses[target],
                                             friction=self.scene.frictions[target],
                                             workers=workers)
            success[free] = np.asarray(result.success, dtype=bool)
            reason[free] = np.asarray(result.reason)
        return Verdict(success, reason.astype(str), neighbour)


def target_of(grasps_world: np.ndarray, scene: Scene, present) -> np.ndarray:
    """(N,) the scene index of the object each grasp closes on: the present object whose surface
    lies nearest its pinch centre."""
    from vsigd.geometry import gripper

    centres = grasps_world[:, :3, :3] @ gripper.PINCH_CENTRE + grasps_world[:, :3, 3]
    present = list(present)
    distances = np.stack([np.abs(scene.world_meshes([i])[0].nearest.signed_distance(centres))
                          for i in present])
    return np.asarray(present)[np.argmin(distances, axis=0)]


@dataclass
class Clearance:
    attempts: list = field(default_factory=list)  # per attempt: {round, object, success, ...}
    removed: int = 0
    objects: int = 0

    @property
    def rate(self) -> float:
        return self.removed / self.objects if self.objects else float("nan")

    @property
    def attempts_per_object(self) -> float:
        return len(self.attempts) / self.removed if self.removed else float("inf")


def clear_table(scene: Scene, judge: SceneJudge, plan, seed: int,
                max_attempts: int | None = None, workers: int = 1) -> Clearance:
    """Rounds of pick, remove, replan. ``plan(depth, instances, T_world_camera, round)``
    returns grasps T_world_grasp best first (an empty array: nothing to try); each round the
    first is executed on the object it closes on (``target_of``); a held object leaves the
    table. Stops when the table is clear, the planner has nothing, or after ``max_attempts``
    (default twice the objects)."""
    present = list(range(len(scene.meshes)))
    out = Clearance(objects=len(present))
    limit = 2 * len(present) if max_attempts is None else max_attempts
    camera = scene_camera(scene, seed)
    for round_number in range(limit):
        if not present:
            break
        depth, instances = render_scene(scene, camera, present)
        grasps = np.asarray(plan(depth, instances, camera, round_number)).reshape(-1, 4, 4)
        if not len(grasps):
            break
        best = grasps[:1]
        target = int(target_of(best, scene, present)[0])
        verdict = judge.judge(target, best, present, workers)
        held = bool(verdict.success[0])
        out.attempts.append({"round": round_number, "object": scene.names[target],
                             "success": held, "reason": str(verdict.reason[0]),
                             "neighbour": (scene.names[verdict.neighbour[0]]
                                           if verdict.neighbour[0] >= 0 else "")})
        if held:
            present.remove(target)
            out.removed += 1
    return out
