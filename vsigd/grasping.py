"""The Python API: grasps for a point cloud, for use on a robot or in an evaluation.

    from vsigd.grasping import GraspGenerator

    generator = GraspGenerator.from_checkpoint("runs/grasp_ebm/checkpoints/last.ckpt",
                                               gripper_sdf="runs/gripper_sdf/checkpoints/last.ckpt")
    grasps, energies = generator.generate(points, num=100, gropt=True)
    # grasps: (100, 4, 4) T_obj_grasp in the cloud's frame (metres), best first: grasps the
    # cloud does not rule out (vsigd.sampling.selection) first, each group by energy

Frames: a model trained with ``rotate: z`` (configs/grasp_ebm.yaml, the default) has seen its
objects turned about the vertical only, so give it clouds in a gravity-aligned frame with z up
(a robot's world or base frame; a camera cloud moved by the camera's pose); a model trained with
``rotate: true`` takes clouds in any frame.

``generate`` also takes a list of clouds and then samples all objects in one batch, returning
(B, num, 4, 4) grasps and (B, num) energies.

With a grasp critic (vsigd.tasks.grasp_critic), the candidates are ranked by its predicted
success instead, and the scores are minus its log-probability:

    generator = GraspGenerator.from_checkpoint("runs/grasp_ebm/checkpoints/last.ckpt",
                                               critic="runs/grasp_critic/checkpoints/last.ckpt")
    grasps, scores = generator.generate(points, num=100)  # P(success) = exp(-scores)
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vsigd.data.pointcloud_files import validate_point_cloud
from vsigd.sampling.gropt import GrOptConfig
from vsigd.sampling.langevin import LangevinConfig
from vsigd.sampling.selection import SelectionConfig

# An encoder needs enough points to see a shape (vsigd.commands.reconstruct uses the same floor).
MIN_POINTS = 32


class GraspGenerator:
    def __init__(self, task, gripper_sdf=None, sampler: LangevinConfig | None = None,
                 gropt: GrOptConfig | None = None, selection: SelectionConfig | None = None,
                 critic=None):
        """``task``: a trained vsigd.tasks.grasp_ebm.GraspEBMTask; ``gripper_sdf``: a
        GripperSDFNet (needed for GrOpt); ``sampler``, ``gropt``, ``selection``: override the
        checkpoint's; ``critic``: a trained vsigd.tasks.grasp_critic.GraspCriticTask that ranks
        the candidates (used by ``generate`` unless ``use_critic=False``)."""
        self.task = task.eval()
        self.gripper_sdf = gripper_sdf.eval() if gripper_sdf is not None else None
        self.critic = critic.eval() if critic is not None else None
        self.sampler = sampler or task.sampler
        self.gropt = gropt or task.gropt
        self.selection = selection or task.selection

    @classmethod
    def from_checkpoint(cls, ckpt, gripper_sdf=None, device: str = "cpu",
                        sampler: dict | None = None, gropt: dict | None = None,
                        selection: dict | None = None, critic=None) -> GraspGenerator:
        """Load a GraspEBM checkpoint (and a GripperSDF checkpoint for GrOpt, a GraspCritic
        checkpoint to rank the candidates).

        ``sampler`` / ``gropt`` / ``selection``: overrides of single settings, e.g.
        {"num_levels": 30} or {"oversample": 1}.
        """
        from vsigd.tasks.checkpoints import load_task

        task = load_task(ckpt, "grasp_ebm", map_location=device).to(device)
        sdf = None
        if gripper_sdf is not None:
            sdf = load_task(gripper_sdf, "gripper_sdf", map_location=device).to(device).net
        if critic is not None:
            critic = load_task(critic, "grasp_critic", map_location=device).to(device)
        return cls(task, sdf, _override(task.sampler, sampler, "sampler"),
                   _override(task.gropt, gropt, "gropt"),
                   _override(task.selection, selection, "selection"), critic)

    def generate(self, points, num: int = 100, gropt: bool = False, seed: int = 0,
                 progress: bool = False, energy_model=None, use_critic: bool = True,
                 critic_guidance: float = 0.0):
        """Sample ``num`` grasps for a cloud (P, 3) in metres, or for a list of clouds.

        Returns (grasps, scores): (num, 4, 4) T_obj_grasp in the cloud's frame and (num,)
        scores, best first (feasible grasps first under selection); (B, num, 4, 4) and
        (B, num) for a list of B clouds. Scores are the final energies (+ GrOpt's cost with
        ``gropt``), or with the generator's critic (and ``use_critic``) minus the critic's
        log-probability of success, by which the candidates are then ranked.
        ``energy_model`` replaces the network's conditioned energy (e.g. the oracle of
        vsigd.sampling.oracle) under the same sampler, selection and GrOpt.
        ``critic_guidance`` > 0 also adds the critic's -log P(success), times that weight, to
        the cost of the noise-free steps.
        """
        single = not isinstance(points, list | tuple)
        clouds = [points] if single else list(points)
        if not clouds:
            raise ValueError("generate: no point clouds given")
        if isinstance(num, bool) or not isinstance(num, int | np.integer) or num < 1:
            raise ValueError(f"num: the number of grasps must be a positive integer, got {num!r}")
        clouds = [validate_point_cloud(c, "point cloud" if single else f"point cloud {i}",
                                       min_points=MIN_POINTS) for i, c in enumerate(clouds)]
        if gropt and self.gripper_sdf is None:
            raise ValueError("gropt needs the gripper SDF: pass gripper_sdf=<GripperSDF "
                             "checkpoint> (python -m vsigd fit --config configs/gripper_sdf.yaml)")
        grasps, energies = self.task.sample_grasps(
            clouds, int(num), gripper_sdf=self.gripper_sdf if gropt else None,
            sampler=self.sampler, gropt=self.gropt, selection=self.selection,
            critic=self.critic if use_critic else None, seed=seed, progress=progress,
            energy_model=energy_model, critic_guidance=critic_guidance if use_critic else 0.0)
        return (grasps[0], energies[0]) if single else (grasps, energies)


def _override(config, changes: dict | None, name: str):
    if not changes:
        return config
    known = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(changes) - known)
    if unknown:
        raise ValueError(f"{name}: unknown setting(s) {unknown}; settings are {sorted(known)}")
    return dataclasses.replace(config, **changes)
