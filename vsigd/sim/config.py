"""Settings of the simulated grasp test, each with the reason for its default.

The defaults are the ones validated against ACRONYM's FleX labels (the lift protocol's are
not; no labels of its kind are at hand); docs/simulator.md holds the experiments behind each
reason below, with their figures and commands; one setting is re-measured with
``python -m vsigd simulate --grasps ... sim.NAME=VALUE``.
``SimConfig.from_any`` accepts ``None`` (the defaults), a SimConfig or a dict of overrides, and
names any key it does not know.
"""

from __future__ import annotations

import dataclasses
import difflib
from dataclasses import dataclass

COLLISION_SHAPES = ("shell", "coacd", "hull")
ROTATION_AXES = ("x", "y", "z")
PROTOCOLS = ("shake", "lift")


@dataclass(frozen=True)
class SimConfig:
    # --- object -----------------------------------------------------------------------------
    density: float = 150.0  # kg/m^3, ACRONYM's, for the mass when the caller gives none
    friction: float = 1.0  # ACRONYM's object friction, when the caller gives none

    # --- the object's convex pieces for the dynamics (cached on disk) --------------------------
    # "shell": surface patches extruded inward (the exact outer surface: keeps thin walls and
    # legs, and fast to build); "coacd": CoACD (fills thin walls, and far slower to build);
    # "hull": one convex hull (convex objects only). Compared in docs/simulator.md, "Object
    # collision: a shell of convex prisms"
    collision_shape: str = "shell"
    shell_depth: float = 0.004  # m, deepest extrusion; fingers stop within 0.1 mm of the surface
    shell_thickness_fraction: float = 0.45  # extrusion <= this x the wall under a face, so the
    # two faces of a wall never reach through each other
    shell_flatness: float = 0.001  # m a piece may bulge past a concave surface; coarser saves
    # no step time and agrees worse with FleX (docs/simulator.md, "What was tried")
    shell_max_faces: int = 64  # faces per piece, keeps each hull small for the contact tests
    coacd_threshold: float = 0.05  # CoACD's concavity; coarser loses the table's legs
    collision_margin: float = 0.0005  # m, Bullet's margin around each convex piece (its 1 mm
    # default makes the hand touch the object 2 mm early)

    # --- initial collision, decided on the exact meshes ----------------------------------------
    surface_sample_spacing: float = 0.0015  # m between the object surface points tested:
    # finds nearly every collision 1 mm sampling finds, in a fraction of the time
    # (docs/simulator.md, "What was tried")
    penetration_tolerance: float = 0.0005  # m, deeper than this is a collision

    # --- physics ----------------------------------------------------------------------------
    # s; 1/240 s agrees better with FleX, mostly on heavy objects, in twice the steps, which
    # for every object would take the simulator below its 20 grasps/s per core: so it is the
    # heavier objects' step only (heavy_time_step, below; docs/simulator.md, "Tuning on the
    # training files")
    time_step: float = 1.0 / 120.0
    # objects of heavy_mass (kg) or more simulate at heavy_time_step instead, with the solver's
    # iterations scaled alike (SimConfig.for_mass; sim.heavy_mass=.inf, YAML's infinity:
    # none do). Chosen on the training files (docs/simulator.md, "A finer step for heavier
    # objects"): 1/240 s gains agreement on the objects of 10 g and more and keeps more FleX
    # failures below; from 20 g the training files agree as well as with every object at
    # 1/240 s, and the held-out files better than at 1/120 s
    heavy_mass: float = 0.02
    heavy_time_step: float = 1.0 / 240.0
    # Bullet steps within each time step once the hand has closed (pybullet's numSubSteps):
    # the held object's contacts are resolved at time_step / motion_substeps while the hand's
    # script and the checks still run once per time step. 2 agrees better on the training
    # files but not on the held-out ones, at 1.35-1.65 times the time (docs/simulator.md,
    # "The hand's mass and pre-closed fingers")
    motion_substeps: int = 1
    solver_iterations: int = 200  # at pybullet's 50 most of the mug's closings end more than
    # 1 mm inside a finger (docs/simulator.md, "What was tried")
    finger_speed: float = 0.05  # m/s per finger while closing; faster agrees no better
    finger_force_per_kg: float = 300.0  # N per finger per kg of object (3.9 N on the 13 g mug,
    # 30 N on the 0.1 kg table): FleX's verdicts behave as if the grip scaled with the mass,
    # a fixed force suits one of the two objects only (docs/simulator.md, "What was tried")
    # the grip's growth with mass: force = finger_force_per_kg * m * (m / force_reference_mass)
    # ** (finger_force_exponent - 1), so 1 is the linear rule above and the reference mass's
    # force is the same at any exponent; 0.03 kg is the middle (log scale) of the 10-100 g
    # decade most ACRONYM objects fall in
    finger_force_exponent: float = 1.0
    force_reference_mass: float = 0.03  # kg
    finger_friction: float = 0.25  # the pads' friction; Bullet multiplies it with the object's.
    # At 1.0 wide grasps of the mug hold that FleX drops (docs/simulator.md, "What was tried")
    torsional_friction: float = 0.002  # m, torque per newton about each contact normal
    finger_edge_radius: float = 0.003  # m, the fingers' edges rounded by this: FleX drops
    # cylinders touching the last ~2 mm of a pad, a sharp-edged pad holds them
    finger_mass: float = 0.1  # kg, panda.urdf's finger links
    # m, how deep the closing force would press one contact point into the object: the hand's
    # contacts are springs of stiffness finger_force / contact_depth (in proportion to the grip,
    # so every object is pressed alike, whatever its mass) with damping contact_damping_ratio x
    # critical for the object's mass, a compliant contact in place of Bullet's rigid one (0).
    # 4 mm at damping 0.3 agreed better with FleX on the training files, not beyond the noise
    # held out, and simulates slower (docs/simulator.md, "Compliant contacts"), so rigid stays
    # the default
    contact_depth: float = 0.0
    contact_damping_ratio: float = 0.3
    # kg, the hand's base. The hand is kinematic only at the resets of each step: within a step
    # it is a dynamic body the contacts push, so a hand as light as the Panda's (0.81 kg) is
    # pushed back by a swung 0.4 kg bottle and lets go of it, and while lifting an object of
    # mass m creeps at about m / (m + M) x g x time_step per step. A heavy hand keeps more of
    # the heavy objects' FleX successes, on the training and the held-out files
    # (docs/simulator.md, "The hand's mass and pre-closed fingers")
    hand_mass: float = 1000.0
    close_time: float = 1.0  # s allowed for closing; 0.8 s covers the full 4 cm stroke
    # m, each finger starts this far from the object's farthest point between the pads (found
    # on the exact mesh) rather than fully open: the empty part of the approach is not
    # simulated. 5 mm is 0.1 s at finger_speed, far more than the step or two the fingers
    # take to reach that speed; 0.04 starts them fully open
    preclose_clearance: float = 0.005

    # --- what follows the closing --------------------------------------------------------------
    # "shake": ACRONYM's FleX test below (validated against its labels, the default); "lift":
    # SE(3)-DiffusionFields' Isaac Gym test (isaac_evaluation/grasp_quality_evaluation/
    # grasps_sucess.py): the grip force ramped up, the hand lifted, the object's distance judged
    protocol: str = "shake"

    # --- shaking along the approach axis, then rotating about a gripper axis ------------------
    # no gravity, a kinematic hand, a free object: the test of ACRONYM's FleX simulation
    shake_amplitude: float = 0.01  # m
    shake_frequency: float = 12.0  # Hz (peak acceleration 57 m/s^2); 2 Hz is too gentle to
    # shake loose what FleX loses (docs/simulator.md, "What was tried")
    shake_cycles: int = 2
    rotation_axis: str = "x"  # the closing axis, through the pinch centre
    rotation_angle: float = 0.4  # rad each way; 0.2 to 0.6 agree alike (docs/simulator.md)
    rotation_time: float = 0.5  # s for the there-and-back swing

    # --- lifting against gravity (protocol "lift"; the closing above is unchanged) -------------
    # SE(3)-DiF's test, from its source: 250 Hz; squeeze 300 steps (1.2 s) at 0.6 N per finger;
    # ramp the effort by 1 N a step for 100 steps (0.4 s) to ~100 N; lift the hand toward
    # z = 2 m (~1.1 m up) for 300 steps, 5% of the remaining way a step (by its attractor's
    # stiffness and damping, we estimate ~5 m/s at first);
    # success when the hand's origin is within 0.3 m of the object's origin at the end. Its
    # object is spawned upright (identity rotation), its world's gravity is along -z.
    lift_gravity: float = 9.81  # m/s^2 along the object frame's -z (the object stands as its
    # mesh is modelled, as ACRONYM's and SE(3)-DiF's objects do), switched on once closed.
    # Note: SE(3)-DiF's SimpleObject defaults to disable_gravity=True and its grasp test does
    # not override it, so its object is weightless; 0 here reproduces that literally
    lift_finger_force_per_kg: float = 600.0  # N per finger per kg of object at the end of the
    # ramp: twice the closing force. SE(3)-DiF ramps a fixed 0.6 N up to ~100 N, at which the
    # pads push through the 13 g mug's 3 mm wall and drop grasps that hold at the closing force;
    # at 2x none drop (docs/simulator.md, "The lift protocol")
    lift_ramp_time: float = 0.15  # s, the hand held still while the force ramps linearly;
    # this project's choice (SE(3)-DiF: 0.4 s): shorter keeps the lift no longer in simulated
    # time than the shake; contacts in Bullet are rigid, a 0.15 s ramp (18 steps) is gradual
    lift_distance: float = 0.4  # m up; this project's choice: more than lift_drop_distance, so
    # an object the hand leaves behind fails even without gravity (SE(3)-DiF lifts ~1.1 m)
    lift_speed: float = 1.0  # m/s mean; the velocity is a half sine (starts and stops without
    # a jolt, peak 1.6 m/s and 12 m/s^2 at the defaults); this project's choice: SE(3)-DiF's
    # attractor starts at several m/s within a few ms, an impulse a 0.4 s lift does not need
    lift_hold_time: float = 0.1  # s held at the top before the verdict; this project's choice
    # (SE(3)-DiF's hand creeps toward its goal for its last ~0.6 s)
    lift_drop_distance: float = 0.3  # m, SE(3)-DiF's threshold: success when the object's
    # centre of mass ends within this of where the hand held it after closing (in the hand's
    # frame); an object farther away at any step is "dropped" at once: nothing is below it

    # --- verdicts ---------------------------------------------------------------------------
    blow_up_speed: float = 20.0  # m/s; a 4 cm stroke cannot throw an object this fast

    def __post_init__(self):
        if self.collision_shape not in COLLISION_SHAPES:
            raise ValueError(f"SimConfig.collision_shape: {self.collision_shape!r} is not one of "
                             f"{COLLISION_SHAPES}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"SimConfig.protocol: {self.protocol!r} is not one of {PROTOCOLS}")
        if self.rotation_axis not in ROTATION_AXES:
            raise ValueError(f"SimConfig.rotation_axis: {self.rotation_axis!r} is not one of "
                             f"{ROTATION_AXES}")
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.type == "str":  # checked above against their lists of names
                continue
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise ValueError(f"SimConfig.{f.name}: expected a number, got {value!r}")
            if not value >= 0:  # also rejects NaN
                raise ValueError(f"SimConfig.{f.name}: must be a non-negative number, got {value}")
        for name in ("density", "time_step", "heavy_time_step", "motion_substeps",
                     "solver_iterations", "finger_speed", "finger_force_per_kg",
                     "force_reference_mass", "finger_mass", "hand_mass",
                     "close_time", "shake_frequency", "rotation_time",
                     "surface_sample_spacing", "blow_up_speed", "shell_depth", "shell_max_faces",
                     "lift_speed", "lift_drop_distance"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SimConfig.{name}: must be positive, got {getattr(self, name)}")

    @classmethod
    def from_any(cls, config=None) -> SimConfig:
        if config is None:
            return cls()
        if isinstance(config, cls):
            return config
        if not isinstance(config, dict):
            raise TypeError(f"config: expected None, a SimConfig or a dict, got "
                            f"{type(config).__name__}")
        known = [f.name for f in dataclasses.fields(cls)]
        for key in config:
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ValueError(f"SimConfig: unknown setting {key!r}{hint}; known: "
                                 f"{', '.join(known)}")
        defaults = cls()
        values = {}
        for key, value in config.items():
            default = getattr(defaults, key)
            if isinstance(default, float) and isinstance(value, int) and \
                    not isinstance(value, bool):
                value = float(value)
            elif isinstance(default, int) and isinstance(value, float) and value.is_integer():
                value = int(value)
            values[key] = value
        return dataclasses.replace(defaults, **values)

    def for_mass(self, mass: float) -> SimConfig:
        """The settings an object of ``mass`` (kg) is simulated with: ``heavy_time_step`` from
        ``heavy_mass`` on, with the solver's iterations scaled by the same ratio (the same
        solver work per simulated second: 100 at 1/240 s). Heavier objects are gripped harder
        (finger_force_per_kg), and Bullet resolves those contacts too coarsely at 1/120 s
        (docs/simulator.md)."""
        if mass < self.heavy_mass:
            return self
        ratio = self.heavy_time_step / self.time_step
        return dataclasses.replace(self, time_step=self.heavy_time_step,
                                   solver_iterations=max(1, round(self.solver_iterations * ratio)))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
