"""A headless pybullet world with the Panda hand and one object, and the grasp test in it.

Frames: the world is the gripper frame at the start of a test (the hand starts at the identity),
so the object starts at ``T_world_obj = inv(T_obj_grasp)``; the object body sits in its
principal frame (``ObjectModel.T_obj_com``). The hand is kinematic: every step sets its base to
the scripted pose and velocity, and its base is heavy (``hand_mass``) so that contacts cannot
push it within a step. Its fingers are prismatic joints, coupled like the Panda's, driven at
``finger_speed`` under a force limit, from ``preclose_clearance`` beyond the object. Its
contacts are Bullet's rigid ones, or springs that let the pads sink ``contact_depth`` into the
object under the closing force. The object is a free body without gravity, as in ACRONYM's
FleX test.

The test (``config.protocol``): close (until the fingers stop or meet), then

- "shake" (ACRONYM's FleX test): shake along the approach axis, then swing about a gripper axis
  through the pinch centre. The object is held when it touches both fingers after closing and
  again at the end.
- "lift" (SE(3)-DiffusionFields' Isaac Gym test): switch gravity on along the object frame's -z
  (the object stands as modelled), ramp the grip force up with the hand still, lift the hand
  along the object frame's +z, hold. The object is held when it touches both fingers after
  closing and its centre of mass ends within ``lift_drop_distance`` of where the hand held it
  (measured in the hand's frame); else it is "dropped".
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from vsigd.geometry import gripper
from vsigd.geometry.transforms import invert
from vsigd.sim.config import SimConfig
from vsigd.sim.objects import ObjectModel
from vsigd.sim.shapes import rounded_hull, slabs, write_pieces_obj

_LIBC = ctypes.CDLL(None)


@contextlib.contextmanager
def _quiet(*fds: int):
    """Silence C-level writes to these file descriptors: pybullet prints its build time to
    stderr on import and ``argv[0]=`` to stdout on every connection."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    try:
        with open(os.devnull, "w") as null:
            for fd in fds:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        _LIBC.fflush(None)  # C's buffered output goes to /dev/null, not to the restored files
        for fd, copy in zip(fds, saved, strict=True):
            os.dup2(copy, fd)
            os.close(copy)


with _quiet(1, 2):  # errors still surface: an ImportError is raised after the block
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

PALM_SLABS = 4  # smaller convex pieces make cheaper palm contacts
# m, how far apart Bullet still keeps contact points (its default 0.02): 0.002 keeps fewer
# contact points per closed grasp and a shorter step
CONTACT_BREAKING = 0.002
LINK_MARGIN = 0.001  # m, pybullet's convex margin on multibody links (changeDynamics ignores it)
GEAR_FORCE = 1000.0  # N, the finger coupling is far stiffer than any finger force
CONTACT_DISTANCE = 0.001  # m, a contact point this close counts as touching
SETTLED_SPEED = 1e-3  # m/s, fingers slower than this have closed
SETTLED_TIME = 0.05  # s the fingers must stay still before the shaking starts
LOST_AFTER = 0.1  # s without any contact with the hand: the object is gone, stop early
REST = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])  # pose, twist
PARKED = np.eye(4)
PARKED[0, 3] = 10.0  # m: the object between grasps, far from the hand and its contacts
AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]),
        "z": np.array([0.0, 0.0, 1.0])}


@dataclass
class Outcome:
    reason: str  # success, slipped, lost_shaking (shake), dropped (lift), blew_up
    steps: int
    object_motion_closing: float  # rad the object turned in the hand while closing
    object_motion_shaking: float  # rad it turned while shaking and swinging, or while the grip
    # ramped and the hand lifted and held (lift) (NaN: not held)


def _quat(R: np.ndarray) -> list[float]:
    return Rotation.from_matrix(R).as_quat().tolist()  # x, y, z, w as pybullet wants


def _rotation_angle(T_a: np.ndarray, T_b: np.ndarray) -> float:
    R = T_a[:3, :3].T @ T_b[:3, :3]
    return float(np.arccos(np.clip((np.trace(R) - 1) / 2, -1.0, 1.0)))


def finger_force(config: SimConfig, mass: float) -> float:
    """N per finger while closing, for an object of ``mass`` kg (SimConfig's force rule)."""
    relative = (mass / config.force_reference_mass) ** (config.finger_force_exponent - 1.0)
    return config.finger_force_per_kg * mass * relative


class GraspWorld:
    """One pybullet client holding the hand and one object; ``run`` tests one grasp."""

    def __init__(self, model: ObjectModel, pieces: list[np.ndarray], config: SimConfig):
        config = config.for_mass(model.mass)
        self.config = config
        self.model = model
        self.finger_force = finger_force(config, model.mass)
        with _quiet(1):
            self.bullet = BulletClient(connection_mode=pybullet.DIRECT)
        self._fingers = []  # (hull vertices about the origin, origin) of each finger
        palm, left, right = gripper.gripper_meshes(gripper.MAX_OPENING)
        for finger in (left, right):
            origin = finger.vertices.mean(axis=0)
            self._fingers.append((rounded_hull(finger.vertices - origin, config.finger_edge_radius,
                                               LINK_MARGIN).tolist(), origin.tolist()))
        self.motion = self._hand_motion() if config.protocol == "shake" else []
        self.lift_profile = self._lift_profile() if config.protocol == "lift" else []
        with tempfile.TemporaryDirectory() as name:  # the shapes' files, loaded once
            tmp = Path(name)
            T_com_obj = invert(model.T_obj_com)
            write_pieces_obj([v @ T_com_obj[:3, :3].T + T_com_obj[:3, 3] for v in pieces],
                             tmp / "object.obj")
            write_pieces_obj(slabs(palm, PALM_SLABS), tmp / "palm.obj")
            self._build_engine(tmp)

    def _build_engine(self, tmp: Path):
        """The engine with the hand, its coupling and motors, and the object parked away from
        it, saved as the state every grasp starts from (``_restore``)."""
        b, c = self.bullet, self.config
        b.setGravity(0, 0, 0)
        b.setPhysicsEngineParameter(fixedTimeStep=c.time_step,
                                    numSolverIterations=c.solver_iterations,
                                    contactBreakingThreshold=CONTACT_BREAKING,
                                    deterministicOverlappingPairs=1)
        self._build_hand(tmp)
        self._spawn_object(tmp, PARKED)
        # the Panda's fingers are coupled (its URDF's mimic joint); free fingers let the pinched
        # object drift with both of them along the closing axis
        self.gear = b.createConstraint(self.hand, 0, self.hand, 1, pybullet.JOINT_GEAR,
                                       [1, 0, 0], [0, 0, 0], [0, 0, 0])
        b.changeConstraint(self.gear, gearRatio=-1, erp=0.2, maxForce=GEAR_FORCE)
        self._reset_hand()
        self._saved = b.saveState()

    def _restore(self):
        """Back to the saved state, so that a verdict depends on the grasp alone. Bullet keeps
        state across bodies that fresh bodies and a fresh coupling do not clear: a reused world
        changed some borderline verdicts with the grasps run before them; loading the hand and
        the object's ~400 convex pieces into a reset engine for every grasp cost a quarter of
        the time (docs/simulator.md, "Determinism and parallelism"). The collision pass with
        the object parked drops the last grasp's contacts before the state is restored."""
        b = self.bullet
        self._place_object(PARKED)
        self._set_hand(*REST)
        for j in (0, 1):  # finite joints even after a grasp that blew up
            b.resetJointState(self.hand, j, 0.0, 0.0)
        b.performCollisionDetection()
        b.restoreState(self._saved)

    def close(self):
        self.bullet.disconnect()

    # --- bodies ---------------------------------------------------------------------------
    def _build_hand(self, tmp: Path):
        b, c = self.bullet, self.config
        palm_shape = b.createCollisionShape(pybullet.GEOM_MESH, fileName=str(tmp / "palm.obj"))
        finger_shapes = [b.createCollisionShape(pybullet.GEOM_MESH, vertices=vertices)
                         for vertices, _ in self._fingers]
        finger_positions = [origin for _, origin in self._fingers]
        self.hand = b.createMultiBody(
            baseMass=c.hand_mass, baseCollisionShapeIndex=palm_shape,
            linkMasses=[c.finger_mass] * 2,
            linkCollisionShapeIndices=finger_shapes,
            linkVisualShapeIndices=[-1, -1],
            linkPositions=finger_positions,
            linkOrientations=[[0, 0, 0, 1]] * 2,
            linkInertialFramePositions=[[0, 0, 0]] * 2,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
            linkParentIndices=[0, 0],
            linkJointTypes=[pybullet.JOINT_PRISMATIC] * 2,
            linkJointAxis=[[1, 0, 0], [-1, 0, 0]],  # joint value > 0 closes both fingers
        )
        compliance = {}  # rigid contacts unless contact_depth > 0 (SimConfig)
        if c.contact_depth > 0:
            stiffness = self.finger_force / c.contact_depth
            compliance = {"contactStiffness": stiffness, "contactDamping":
                          c.contact_damping_ratio * 2.0 * np.sqrt(stiffness * self.model.mass)}
        for link in (-1, 0, 1):
            b.changeDynamics(self.hand, link, lateralFriction=c.finger_friction,
                             spinningFriction=c.torsional_friction, **compliance)
        # a call of its own: pybullet drops the other settings of a call that sets the margin
        b.changeDynamics(self.hand, -1, collisionMargin=c.collision_margin)

    def _reset_hand(self, stroke: float = 0.0):
        """Open the hand at the identity, each finger ``stroke`` m closed from fully open, its
        motors closing."""
        b, c = self.bullet, self.config
        self._set_hand(*REST)
        b.setPhysicsEngineParameter(numSubSteps=0)  # the closing: one Bullet step a time step
        for j in (0, 1):
            b.resetJointState(self.hand, j, stroke, 0.0)
            b.setJointMotorControl2(self.hand, j, pybullet.VELOCITY_CONTROL,
                                    targetVelocity=c.finger_speed, force=self.finger_force)

    def _spawn_object(self, tmp: Path, T_world_obj: np.ndarray):
        b, m = self.bullet, self.model
        shape = b.createCollisionShape(pybullet.GEOM_MESH, fileName=str(tmp / "object.obj"))
        position, orientation = self._body_pose(T_world_obj)
        self.object = b.createMultiBody(baseMass=m.mass, baseCollisionShapeIndex=shape,
                                        basePosition=position, baseOrientation=orientation)
        b.changeDynamics(self.object, -1, lateralFriction=m.friction,
                         localInertiaDiagonal=m.inertia_diagonal.tolist(),
                         linearDamping=0.0, angularDamping=0.0)
        b.changeDynamics(self.object, -1, collisionMargin=self.config.collision_margin)

    def _place_object(self, T_world_obj: np.ndarray):
        self.bullet.resetBasePositionAndOrientation(self.object, *self._body_pose(T_world_obj))
        self.bullet.resetBaseVelocity(self.object, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def _body_pose(self, T_world_obj: np.ndarray) -> tuple[list, list]:
        """The object body's (position, quaternion) for the object frame at ``T_world_obj``:
        the body sits in the object's principal frame."""
        T = T_world_obj @ self.model.T_obj_com
        return T[:3, 3].tolist(), _quat(T[:3, :3])

    # --- state ----------------------------------------------------------------------------
    def _object_pose(self) -> np.ndarray:
        pos, quat = self.bullet.getBasePositionAndOrientation(self.object)
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(quat).as_matrix()
        T[:3, 3] = pos
        return T

    def _touching(self, link: int) -> bool:
        points = self.bullet.getContactPoints(self.object, self.hand, -1, link)
        return any(p[8] < CONTACT_DISTANCE for p in points)

    def held(self) -> bool:
        """The object touches both fingers."""
        return self._touching(0) and self._touching(1)

    def _set_hand(self, position: list, quaternion: list, v: list, w: list):
        self.bullet.resetBasePositionAndOrientation(self.hand, position, quaternion)
        self.bullet.resetBaseVelocity(self.hand, v, w)

    def _blown_up(self) -> bool:
        v, w = self.bullet.getBaseVelocity(self.object)
        speed = math.hypot(*v)  # plain floats: numpy's per-call cost is felt at every step
        return not (math.isfinite(speed) and all(map(math.isfinite, w))) or \
            speed > self.config.blow_up_speed

    def _untouched(self) -> bool:
        return not self.bullet.getContactPoints(self.object, self.hand)

    # --- the test -------------------------------------------------------------------------
    def _hand_motion(self) -> list[tuple[list, list, list, list]]:
        """Per step after closing: the hand's position, quaternion, linear, angular velocity."""
        c = self.config
        dt = c.time_step
        steps = []
        omega = 2 * np.pi * c.shake_frequency
        for k in range(1, int(round(c.shake_cycles / c.shake_frequency / dt)) + 1):
            z = c.shake_amplitude * np.sin(omega * k * dt)
            vz = c.shake_amplitude * omega * np.cos(omega * k * dt)
            steps.append(([0.0, 0.0, z], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, vz], [0.0, 0.0, 0.0]))
        axis = AXES[c.rotation_axis]
        pivot = gripper.PINCH_CENTRE
        omega = 2 * np.pi / c.rotation_time
        n_swing = int(round(c.rotation_time / dt)) if c.rotation_angle > 0 else 0
        for k in range(1, n_swing + 1):
            angle = c.rotation_angle * np.sin(omega * k * dt)
            w = c.rotation_angle * omega * np.cos(omega * k * dt) * axis
            rot = Rotation.from_rotvec(angle * axis)
            origin = pivot - rot.apply(pivot)  # turn about the pinch centre
            v = np.cross(w, origin - pivot)
            steps.append((origin.tolist(), rot.as_quat().tolist(), v.tolist(), w.tolist()))
        return steps

    def _lift_profile(self) -> list[tuple[float, float]]:
        """Per lift step: how far up the hand is at the step's start and how fast it moves
        during it (a half sine, summing to ``lift_distance``).

        Each position is where the last step's velocity took the hand, so the resets never
        jump it: a jump along the closing axis parts a pad from the object for a step, and a
        finger pushing with a fixed effort into nothing is thrown shut.
        """
        c = self.config
        n = int(round(c.lift_distance / c.lift_speed / c.time_step))
        if n == 0:
            return []
        v = np.sin(np.pi * (np.arange(n) + 0.5) / n)
        v *= c.lift_distance / (v.sum() * c.time_step)
        s = np.concatenate([[0.0], np.cumsum(v * c.time_step)[:-1]])
        return list(zip(s.tolist(), v.tolist(), strict=True))

    def _push_fingers(self, force: float):
        """Both fingers closing with a fixed effort for the next step (pybullet clears it)."""
        for j in (0, 1):
            self.bullet.setJointMotorControl2(self.hand, j, pybullet.TORQUE_CONTROL, force=force)

    def safe_run(self, T_obj_grasp: np.ndarray, reach: float = float("nan")) -> Outcome:
        """``run``, with an engine error or a non-finite state recorded as "blew_up"."""
        try:
            return self.run(T_obj_grasp, reach)
        except (pybullet.error, FloatingPointError, ValueError):
            return Outcome("blew_up", 0, float("nan"), float("nan"))

    def run(self, T_obj_grasp: np.ndarray, reach: float = float("nan")) -> Outcome:
        """One grasp; ``reach``: how far from the hand's centre plane the object lies between
        the pads (Precheck), so that each finger starts ``preclose_clearance`` beyond it
        (NaN: fully open)."""
        b, c = self.bullet, self.config
        nan = float("nan")
        stroke = 0.0  # per finger, from fully open
        if np.isfinite(reach):
            stroke = max(0.0, gripper.MAX_OPENING / 2 - reach - c.preclose_clearance)
        self._restore()
        self._reset_hand(stroke)
        T_world_obj = invert(T_obj_grasp)
        self._place_object(T_world_obj)
        start = self._object_pose()
        steps, still = 0, 0
        for _ in range(int(round(c.close_time / c.time_step))):
            self._set_hand(*REST)
            b.stepSimulation()
            steps += 1
            if self._blown_up():
                return Outcome("blew_up", steps, nan, nan)
            joints = b.getJointStates(self.hand, [0, 1])
            if joints[0][0] + joints[1][0] >= gripper.MAX_OPENING:
                break  # the pads met: nothing is between them
            still = still + 1 if max(abs(j[1]) for j in joints) < SETTLED_SPEED else 0
            if still * c.time_step >= SETTLED_TIME:
                break
        closed = self._object_pose()
        motion_closing = _rotation_angle(start, closed)
        if not self.held():
            return Outcome("slipped", steps, motion_closing, nan)
        b.setPhysicsEngineParameter(numSubSteps=c.motion_substeps)
        if c.protocol == "lift":
            return self._lift(T_world_obj[:3, 2], closed, steps, motion_closing)
        free_steps = 0
        for pose in self.motion:
            self._set_hand(*pose)
            b.stepSimulation()
            steps += 1
            if self._blown_up():
                return Outcome("blew_up", steps, motion_closing, nan)
            free_steps = free_steps + 1 if self._untouched() else 0
            if free_steps * c.time_step >= LOST_AFTER:
                return Outcome("lost_shaking", steps, motion_closing, nan)
        if not self.held():
            return Outcome("lost_shaking", steps, motion_closing, nan)
        return Outcome("success", steps, motion_closing,
                       _rotation_angle(closed, self._object_pose()))

    def _lift(self, up: np.ndarray, closed: np.ndarray, steps: int,
              motion_closing: float) -> Outcome:
        """Gravity on along -``up``, the grip ramped up with the hand still, the hand lifted
        along ``up`` and held; the verdict on how far the object's centre of mass ends from
        where the hand held it after closing."""
        b, c = self.bullet, self.config
        nan = float("nan")
        # gravity is the object's weight as an external force: a world gravity would also pull
        # the hand, a dynamic body between the resets that make it kinematic, and the contacts
        # would see the two fall together
        weight = (-c.lift_gravity * self.model.mass * up).tolist()
        held_at = closed[:3, 3]  # the centre of mass in the hand's frame (the hand is at rest)
        start_force = self.finger_force
        end_force = max(self.finger_force, c.lift_finger_force_per_kg * self.model.mass)
        n_ramp = int(round(c.lift_ramp_time / c.time_step))
        n_hold = int(round(c.lift_hold_time / c.time_step))
        top = c.lift_distance if self.lift_profile else 0.0
        plan = [(0.0, 0.0, start_force + (end_force - start_force) * (k + 1) / n_ramp)
                for k in range(n_ramp)]
        plan += [(s, v, end_force) for s, v in self.lift_profile]
        plan += [(top, 0.0, end_force)] * n_hold
        # from here the fingers push with a fixed effort, as SE(3)-DiF's do (DOF_MODE_EFFORT):
        # the closing's velocity motor at ~100 N sinks the fingers into a 13 g cube
        # until it squirts out; _reset_hand turns the motor back on for the next grasp
        for j in (0, 1):
            b.setJointMotorControl2(self.hand, j, pybullet.VELOCITY_CONTROL, force=0.0)
        pos = held_at.tolist()
        for s, v, f in plan:
            self._push_fingers(f)
            b.applyExternalForce(self.object, -1, weight, pos, pybullet.WORLD_FRAME)
            self._set_hand((s * up).tolist(), [0.0, 0.0, 0.0, 1.0], (v * up).tolist(),
                           [0.0, 0.0, 0.0])
            b.stepSimulation()
            steps += 1
            if self._blown_up():
                return Outcome("blew_up", steps, motion_closing, nan)
            joints = b.getJointStates(self.hand, [0, 1])
            if joints[0][0] + joints[1][0] >= gripper.MAX_OPENING:
                # the pads met: nothing is between them, and pushing with a fixed effort the
                # fingers would fly on through each other; park them where they meet
                for j in (0, 1):
                    b.resetJointState(self.hand, j, gripper.MAX_OPENING / 2, 0.0)
            pos, _ = b.getBasePositionAndOrientation(self.object)
            hand = (s + v * c.time_step) * up  # where the step's velocity took the hand
            if np.linalg.norm(np.asarray(pos) - hand - held_at) > c.lift_drop_distance:
                return Outcome("dropped", steps, motion_closing, nan)
        return Outcome("success", steps, motion_closing,
                       _rotation_angle(closed, self._object_pose()))
