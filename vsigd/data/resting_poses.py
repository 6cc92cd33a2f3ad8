"""Objects resting on a table, for training: their stable poses and, in each, the grasps whose
hand stays above the table.

A model meant for table tops is given part of its training objects as they rest on a table (a
stable pose of trimesh.poses.compute_stable_poses, drawn by its probability, then turned about
the vertical by the usual rotation), with only the successful grasps that clear the table by the
rule the sampler's selection applies (vsigd.sampling.selection.TABLE_MARGIN_M): it learns the
grasps a robot can make of an object on a table, from above and the sides, instead of learning
every side alike and having the ones from under the table dropped at inference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsigd.geometry import gripper
from vsigd.sampling.selection import TABLE_MARGIN_M


@dataclass(frozen=True)
class RestingPoses:
    poses: np.ndarray  # (K, 4, 4) T_table_obj: the object resting on the plane z = 0
    probabilities: np.ndarray  # (K,) of each pose, summing to 1
    clear: np.ndarray  # (K, G) bool: grasp g's hand stays above the table in pose k

    def draw(self, usable: np.ndarray, rng: np.random.Generator) -> int | None:
        """A pose drawn by probability among those where some ``usable`` (G,) grasp clears the
        table, or None where there is none."""
        weights = self.probabilities * (self.clear & usable).any(axis=1)
        if not weights.sum() > 0:
            return None
        return int(rng.choice(len(weights), p=weights / weights.sum()))


def resting_poses(mesh, grasps: np.ndarray, margin: float = TABLE_MARGIN_M) -> RestingPoses:
    """The stable poses of ``mesh`` on a table (z = 0) and which of its grasps (G, 4, 4)
    T_obj_grasp clear the table in each; a mesh without a stable pose (a degenerate hull) rests
    as it is modelled, lowered onto the table."""
    import trimesh

    centre = mesh.center_mass if mesh.is_watertight else mesh.centroid
    poses, probabilities = trimesh.poses.compute_stable_poses(mesh, center_mass=centre)
    if not len(poses):
        poses, probabilities = np.eye(4)[None], np.ones(1)
    poses = np.array(poses, dtype=np.float64)
    vertices = np.asarray(mesh.vertices)
    for pose in poses:  # on the table: the lowest vertex at z = 0
        pose[2, 3] -= (vertices @ pose[2, :3] + pose[2, 3]).min()
    grasps = np.asarray(grasps, dtype=np.float64)
    clear = np.stack([gripper.lowest_heights(pose @ grasps, [0.0, 0.0, 1.0], 0.0) >= -margin
                      for pose in poses]) if len(grasps) else np.zeros((len(poses), 0), bool)
    return RestingPoses(poses, np.asarray(probabilities) / np.sum(probabilities), clear)
