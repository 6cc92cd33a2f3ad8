"""The grasp sources an evaluation compares, each turning an object's cloud into grasps
(``grasps_for``).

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

On a table (vsigd.evaluation.tabletop) each takes the object's depth image instead of a cloud
(``grasps_on_table``): the model and the oracle through the depth pipeline a robot runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np


@dataclass
class Generated:
    grasps: np.ndarray  # (N, 4, 4) T_obj_grasp
    seconds: float  # wall time to produce them
    # (N,) a verdict reached before the simulator ("table_collision"), "" where it judges
    prejudged: np.ndarray | None = None
    problem: str | None = None  # why no grasp came back (a segmentation that found nothing)

    @classmethod
    def none(cls, problem: str, seconds: float) -> Generated:
        return cls(np.zeros((0, 4, 4)), seconds, np.zeros(0, dtype=str), problem)


class ModelMethod:
    uses_cloud = True

    def __init__(self, name: str, generator, settings=None, seed: int = 0,
                 full_check: bool = False):
        """``generator``: a vsigd.grasping.GraspGenerator (with a gripper SDF for GrOpt, a
        critic for ranking); ``settings``: how this method draws (GraspSettings; default the
        generator's); ``full_check``: the selection checks the object's full cloud."""
        self.name, self.generator, self.seed, self.full_check = name, generator, seed, full_check
        self.settings = settings or generator.settings

    def grasps_for(self, obj, cloud: np.ndarray, num: int, viewpoint=None) -> Generated:
        """``viewpoint``: the camera centre when ``cloud`` is a single view (its far side is
        then mirrored for the selection)."""
        start = time.perf_counter()
        grasps, _ = self.generator.generate(
            cloud, num, self.settings, seed=self.seed,
            collision_points=obj.cloud() if self.full_check else None, viewpoint=viewpoint)
        return Generated(grasps, time.perf_counter() - start)

    def grasps_on_table(self, obj, view, num: int) -> Generated:
        """Grasps for the object on a table (vsigd.evaluation.tabletop.TableView) from its
        depth image, as a robot's pipeline gets them (segmentation, the table as support
        plane); none where that fails (the reason in ``problem``)."""
        return depth_grasps(self.generator, view, num, self.settings, self.seed)


def depth_grasps(generator, view, num: int, settings, seed: int, **generate_kwargs):
    """generator.generate_from_depth of a TableView, judged on the table (tabletop)."""
    from vsigd.evaluation.tabletop import judged_on_table

    start = time.perf_counter()
    try:
        result = generator.generate_from_depth(view.depth, view.K, camera_pose=view.T_world_camera,
                                               num=num, settings=settings, seed=seed,
                                               **generate_kwargs)
    except ValueError as e:  # nothing segmented, no grasp clears the table
        return Generated.none(str(e), time.perf_counter() - start)
    return judged_on_table(result.grasps_world, view, time.perf_counter() - start)


class OracleMethod:
    uses_cloud = True

    def __init__(self, generator, settings=None, seed: int = 0, name: str = "oracle"):
        """``generator``: the GraspGenerator whose settings (and gripper SDF) the oracle
        borrows; its network is not used, nor its critic."""
        self.name, self.generator, self.seed = name, generator, seed
        # its energy is of the object's grasps in the cloud's frame as given: no side to search
        self.settings = (settings or generator.settings).override(
            {"use_critic": False, "resting_side_search": False})

    def grasps_for(self, obj, cloud: np.ndarray, num: int, viewpoint=None) -> Generated:
        from vsigd.sampling.oracle import OracleEnergy

        start = time.perf_counter()
        oracle = OracleEnergy([obj.successful_grasps], self.generator.task.translation_scale)
        grasps, _ = self.generator.generate(cloud, num, self.settings, seed=self.seed,
                                            energy_model=oracle, viewpoint=viewpoint)
        return Generated(grasps, time.perf_counter() - start)

    def grasps_on_table(self, obj, view, num: int) -> Generated:
        """ModelMethod.grasps_on_table with the oracle's energy (of the object's successes as
        it rests on the table)."""
        from vsigd.sampling.oracle import OracleEnergy

        references = view.T_world_obj @ obj.successful_grasps
        oracle = OracleEnergy([references], self.generator.task.translation_scale)
        return depth_grasps(self.generator, view, num, self.settings, self.seed,
                            energy_model=oracle)


class ReferenceMethod:
    # the object's labelled successes replayed: with FleX labels (ACRONYM) the ceiling of this
    # evaluator; with labels from this simulator (the demo) only a consistency check
    name = "label-replay"
    uses_cloud = False

    def __init__(self, seed: int = 0):
        self.seed = seed

    def grasps_for(self, obj, cloud, num: int, viewpoint=None) -> Generated:
        start = time.perf_counter()
        ref = obj.successful_grasps
        rng = np.random.default_rng(self.seed)
        pick = rng.choice(len(ref), min(num, len(ref)), replace=False) if len(ref) else []
        return Generated(ref[pick], time.perf_counter() - start)

    def grasps_on_table(self, obj, view, num: int) -> Generated:
        """The replay on the table: the labelled successes that reach into it fail."""
        from vsigd.evaluation.tabletop import judged_on_table

        replay = self.grasps_for(obj, None, num)
        return judged_on_table(view.T_world_obj @ replay.grasps, view, replay.seconds)


@dataclass
class MethodSet:
    """The methods of one report, and the ones left out with the reason (shown in the report)."""

    methods: list = field(default_factory=list)
    missing: dict = field(default_factory=dict)  # name -> why it is not in this report
    sampling: dict = field(default_factory=dict)  # the network's GraspSettings, as a dict
