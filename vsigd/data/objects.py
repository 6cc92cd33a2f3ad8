"""Whole objects out of a shard group, for evaluation (meshes, clouds, grasps, physics)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh


@dataclass
class ObjectRecord:
    object_id: str
    category: str
    mesh: trimesh.Trimesh  # metric, object frame
    full_points: np.ndarray  # (P, 3) metres
    sparse: dict  # n -> (n,) indices into full_points
    partial_points: np.ndarray  # (V, M, 3) metres
    grasps: np.ndarray  # (G, 4, 4) T_obj_grasp
    success: np.ndarray  # (G,) bool
    view_mask: np.ndarray  # (V, G) bool
    mass: float
    friction: float
    camera_poses: np.ndarray | None = None  # (V, 4, 4) T_obj_cam of the partial views

    def cloud(self, num_points: int | None = None, view: int | None = None) -> np.ndarray:
        """The full cloud, its fixed sparse subset of ``num_points``, or partial view ``view``."""
        if view is not None:
            return self.partial_points[view]
        if num_points is None:
            return self.full_points
        if num_points in self.sparse:
            return self.full_points[self.sparse[num_points]]
        raise ValueError(f"{self.object_id}: no fixed sparse subset of {num_points} points "
                         f"(stored: {sorted(self.sparse)})")

    @property
    def successful_grasps(self) -> np.ndarray:
        return self.grasps[self.success]


def mesh_of(group) -> trimesh.Trimesh:
    """The object's mesh (metric, object frame) of a shard group."""
    return trimesh.Trimesh(group["mesh/vertices"][()], group["mesh/faces"][()], process=False)


def read_object(group, object_id: str) -> ObjectRecord:
    pc = group["pointcloud"]
    return ObjectRecord(
        object_id=object_id,
        category=str(group.attrs.get("category", "")),
        mesh=mesh_of(group),
        full_points=pc["full/points"][()].astype(np.float64),
        sparse={int(k): v[()] for k, v in pc["sparse"].items()},
        partial_points=pc["partial/points"][()].astype(np.float64),
        grasps=group["grasps/transforms"][()].astype(np.float64),
        success=group["grasps/success"][()].astype(bool),
        view_mask=group["grasps/view_mask"][()].astype(bool),
        mass=float(group["physics/mass"][()]),
        friction=float(group["physics/friction"][()]),
        camera_poses=pc["partial/camera_poses"][()].astype(np.float64),
    )


def read_or_skip(reader, shard: str, object_id: str, skipped: list[dict]) -> ObjectRecord | None:
    """The object from a ShardReader, or None with its skip record appended to ``skipped``
    where its shard is damaged inside (a group or array HDF5 cannot read, which the quick check
    of vsigd.data.shards.shard_problems does not see)."""
    from vsigd.data.shards import skip_record

    try:
        return read_object(reader.group(shard, object_id), object_id)
    except (OSError, KeyError) as e:
        skipped.append(skip_record(object_id, shard, f"shard {shard}: {e}"))
        return None
