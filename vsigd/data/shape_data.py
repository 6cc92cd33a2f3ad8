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
from vsigd.data.shards import ShardReader, load_manifest, read_normalization, sound_objects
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


def stretched(points, queries, sdf, center, factors):
    """The object stretched by ``factors`` (3,) along the axes about ``center``.

    A stretched object's exact SDF is not the old one rescaled: a distance d becomes one between
    min(factors) d and max(factors) d, with the same sign. The geometric mean of the factors
    stays inside that bound: the error is a fraction of d, small where the loss weighs most,
    near the surface (factors within 15% of 1: under 18% of d, the sign always right).
    """
    factors = np.asarray(factors, dtype=np.float64)
    return ((points - center) * factors + center, (queries - center) * factors + center,
            sdf * float(np.prod(factors)) ** (1 / 3))


class ShapeSDFDataset(ObjectItems):
    def __init__(self, root, split: str, num_points: int = 1024, num_queries: int = 4096,
                 cloud: CloudSpec | None = None, rotate: bool | str = True, repeats: int = 1,
                 seed: int = 0, stretch: float = 0.0):
        self.root = root
        self.objects = sound_objects(root, load_manifest(root), split)
        if not self.objects:
            raise ValueError(f"{root}: split {split!r} has no usable objects")
        self.reader = ShardReader(root)
        self.num_points, self.num_queries = num_points, num_queries
        self.cloud = cloud or CloudSpec()
        self.rotate = rotation_kind(rotate)
        if not 0 <= stretch < 1:
            raise ValueError(f"stretch={stretch}: the largest change of an axis' length, a "
                             f"fraction in [0, 1) (e.g. 0.15)")
        self.repeats, self.seed, self.stretch = repeats, seed, stretch
        self.training = split == "train"

    def _item(self, index: int) -> dict:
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
        if self.stretch and self.training:
            points, queries, sdf = stretched(points, queries, sdf, stored.center,
                                             rng.uniform(1 - self.stretch, 1 + self.stretch, 3))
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
                 repeats: int = 1, seed: int = 0, extra_train_roots: list[str] | None = None,
                 stretch: float = 0.0):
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
            stretch: training items stretched along each axis by a factor drawn from
                [1 - stretch, 1 + stretch] (anisotropic: a uniform scale changes nothing, as
                every cloud is normalised to its own size); 0 keeps the shapes as they are.
        """
        super().__init__()
        self.save_hyperparameters()
        self._set_clouds(num_points, cloud, partial_prob)

    def _dataset(self, split: str, repeats: int = 1, root=None):
        h = self.hparams
        return ShapeSDFDataset(root or h.root, split, self.max_points, h.num_queries, self.cloud,
                               h.rotate, repeats, h.seed, h.stretch)

