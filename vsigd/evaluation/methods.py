"""The grasp sources an evaluation compares, each turning an object's cloud into grasps.

- ``ModelMethod``: a trained GraspEBM (ours, or the VNN / SE(3)-DiF-style baseline), optionally
  with GrOpt (a trained GripperSDF).
  With ``full_check``, its selection checks the open hand against the object's full cloud
  instead of the cloud the model sees: on a single view, what the side the camera did not see
  costs (a diagnostic; a robot gets the same with a scene cloud from more cameras,
  ``collision_points`` of vsigd.grasping).
- ``OracleMethod``: the exact sigma-smoothed energy of the object's successful reference grasps
  (vsigd.sampling.oracle) through the same sampler, selection and GrOpt as the model: what the
  sampler and the simulator allow, so the gap from it to ``ours`` is the network's.
- ``ReferenceMethod``: the object's own successful reference grasps replayed: a consistency
  check of the simulator against the labels (a ceiling only where the labels are FleX's).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Generated:
    grasps: np.ndarray  # (N, 4, 4) T_obj_grasp
    seconds: float  # wall time to produce them


class ModelMethod:
    uses_cloud = True

    def __init__(self, name: str, generator, gropt: bool = False, seed: int = 0,
                 critic_guidance: float = 0.0, full_check: bool = False):
        """``generator``: a vsigd.grasping.GraspGenerator (with a gripper SDF for GrOpt; with
        a critic, ``critic_guidance`` weighs its cost in the noise-free steps);
        ``full_check``: the selection checks the object's full cloud."""
        self.name, self.generator, self.gropt, self.seed = name, generator, gropt, seed
        self.critic_guidance, self.full_check = critic_guidance, full_check

    def generate(self, obj, cloud: np.ndarray, num: int, viewpoint=None) -> Generated:
        """``viewpoint``: the camera centre when ``cloud`` is a single view (its far side is
        then mirrored for the selection)."""
        start = time.perf_counter()
        grasps, _ = self.generator.generate(
            cloud, num, gropt=self.gropt, seed=self.seed, critic_guidance=self.critic_guidance,
            collision_points=obj.cloud() if self.full_check else None, viewpoint=viewpoint)
        return Generated(grasps, time.perf_counter() - start)


class OracleMethod:
    uses_cloud = True

    def __init__(self, generator, gropt: bool = False, seed: int = 0, name: str = "oracle"):
        """``generator``: the GraspGenerator whose sampler, selection and GrOpt settings (and
        gripper SDF) the oracle borrows; its network is not used."""
        self.name, self.generator, self.gropt, self.seed = name, generator, gropt, seed

    def generate(self, obj, cloud: np.ndarray, num: int, viewpoint=None) -> Generated:
        from vsigd.sampling.oracle import OracleEnergy

        start = time.perf_counter()
        oracle = OracleEnergy([obj.successful_grasps], self.generator.task.translation_scale)
        grasps, _ = self.generator.generate(cloud, num, gropt=self.gropt, seed=self.seed,
                                            energy_model=oracle, viewpoint=viewpoint)
        return Generated(grasps, time.perf_counter() - start)


class ReferenceMethod:
    # the object's labelled successes replayed: with FleX labels (ACRONYM) the ceiling of this
    # evaluator; with labels from this simulator (the demo) only a consistency check
    name = "label-replay"
    uses_cloud = False

    def __init__(self, seed: int = 0):
        self.seed = seed

    def generate(self, obj, cloud, num: int, viewpoint=None) -> Generated:
        start = time.perf_counter()
        ref = obj.successful_grasps
        rng = np.random.default_rng(self.seed)
        pick = rng.choice(len(ref), min(num, len(ref)), replace=False) if len(ref) else []
        return Generated(ref[pick], time.perf_counter() - start)


@dataclass
class MethodSet:
    """The methods of one report, and the ones left out with the reason (shown in the report)."""

    methods: list = field(default_factory=list)
    missing: dict = field(default_factory=dict)  # name -> why it is not in this report
    sampling: dict = field(default_factory=dict)  # the network's sampler, selection and GrOpt
