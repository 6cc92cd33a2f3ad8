"""Dataset and DataModule for stage 1: point clouds in, SDF samples as targets.

Per item: one object's cloud (a random subset of its full cloud, or one of its rendered
partial views) and a random subset of its SDF samples. The normalised frame is fitted to the
cloud itself (vsigd.geometry.normalization), as it is at inference where only the cloud is
known; the stored SDF samples are moved into that frame and rescaled. Training items get a
random rotation about the object's centre.
"""

from __future__ import annotations

import numpy as np
import torch

# the shared pieces live in vsigd.data.items; their names stay importable from here
from vsigd.data.items import (  # noqa: F401
    CLOUDS,
    CloudSpec,
    ObjectItems,
    PointCountCollate,
    SplitDataModule,
    random_rotation,
    rotation_kind,
)
from vsigd.data.shards import ShardReader, load_manifest, read_normalization, split_objects
from vsigd.geometry.normalization import Normalization


def draw_cloud(group, spec: CloudSpec, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) metric points from an object group: a full-cloud subset or a partial view."""
    partial = spec.kind == "partial" or (spec.kind == "mixed" and rng.random() < spec.partial_prob)
    if partial:
        views = group["pointcloud/partial/points"]
        cloud = views[int(rng.integers(len(views)))]
    else:
        cloud = group["pointcloud/full/points"][()]
    replace = len(cloud) < count
    return cloud[rng.choice(len(cloud), count, replace=replace)].astype(np.float64)


class ShapeSDFDataset(ObjectItems):
    def __init__(self, root, split: str, num_points: int = 1024, num_queries: int = 4096,
                 cloud: CloudSpec | None = None, rotate: bool | str = True, repeats: int = 1,
                 seed: int = 0):
        self.root = root
        self.objects = split_objects(load_manifest(root), split)
        if not self.objects:
            raise ValueError(f"{root}: split {split!r} has no usable objects")
        self.reader = ShardReader(root)
        self.num_points, self.num_queries = num_points, num_queries
        self.cloud = cloud or CloudSpec()
        self.rotate = rotation_kind(rotate)
        self.repeats, self.seed = repeats, seed
        self.training = split == "train"

    def __getitem__(self, index: int) -> dict:
        object_id, shard = self.objects[index % len(self.objects)]
        group = self.reader.group(shard, object_id)
        rng = self._rng(index)
        points = draw_cloud(group, self.cloud, self.num_points, rng)
        stored = read_normalization(group)
        sdf_points = group["sdf/points"]
        take = np.sort(rng.choice(len(sdf_points), self.num_queries, replace=False))
        queries = stored.to_metric(sdf_points[take].astype(np.float64))
        sdf = group["sdf/values"][take].astype(np.float64) * stored.scale  # metres
        if self.rotate != "none" and self.training:
            R = random_rotation(rng, self.rotate)
            points = (points - stored.center) @ R.T + stored.center
            queries = (queries - stored.center) @ R.T + stored.center
        norm = Normalization.fit(points)
        return {
            "object_id": object_id,
            "points": torch.as_tensor(norm.to_normalized(points), dtype=torch.float32),
            "queries": torch.as_tensor(norm.to_normalized(queries), dtype=torch.float32),
            "sdf": torch.as_tensor(sdf / norm.scale, dtype=torch.float32),
        }


class ShapeDataModule(SplitDataModule):
    def __init__(self, root: str, batch_size: int = 8, num_workers: int = 0,
                 num_points: int | list[int] = 1024, num_queries: int = 4096,
                 cloud: str = "full", partial_prob: float = 0.5, rotate: bool | str = True,
                 repeats: int = 1, seed: int = 0, extra_train_roots: list[str] | None = None):
        """
        Args:
            root: a folder written by ``python -m data_prep build``.
            extra_train_roots: more such folders whose training splits join ``root``'s;
                validation is ``root``'s alone.
            num_points: encoder input size, or [min, max] to draw a size per batch (trains
                one model for sparse and dense clouds).
            num_queries: SDF samples per object per item.
            cloud: "full", "partial" (rendered single views) or "mixed".
            rotate: the training items' random rotation about the object's centre: true or
                "so3" (any), "z" (about the vertical: clouds come z-up at inference, as the
                grasp model's do) or false / "none".
            repeats: items per object per epoch (small datasets get useful epoch lengths).
        """
        super().__init__()
        self.save_hyperparameters()
        self._set_clouds(num_points, cloud, partial_prob)

    def _dataset(self, split: str, repeats: int = 1, root=None):
        h = self.hparams
        return ShapeSDFDataset(root or h.root, split, self.max_points, h.num_queries, self.cloud,
                               h.rotate, repeats, h.seed)

