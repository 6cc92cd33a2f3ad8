"""What the stages' datasets share: which cloud an item shows, per-item randomness, random
cloud sizes per batch, and the split loaders (vsigd.data.shape_data, vsigd.data.grasp_data,
vsigd.data.critic_data build on these)."""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import lightning as L
import numpy as np
import torch
from scipy.spatial.transform import Rotation
from torch.utils.data import ConcatDataset, DataLoader, Dataset

from vsigd.data.distributed import ObjectSampler, ddp_ranks
from vsigd.nets.conditioned_energy import padded

CLOUDS = ("full", "partial", "mixed")


@dataclass
class CloudSpec:
    """Which cloud an item shows the encoder."""

    kind: str = "full"  # full | partial | mixed
    partial_prob: float = 0.5  # with "mixed": chance of a partial view

    def __post_init__(self):
        if self.kind not in CLOUDS:
            raise ValueError(f"cloud must be one of {CLOUDS}, got {self.kind!r}")


# Training rotations about the object's centre: "so3" any rotation (clouds in any frame at
# inference); "z" about the vertical only (clouds in a gravity-aligned frame, z up, as ACRONYM's
# objects and a table-top robot's world frame are); "none" the objects as they are stored.
ROTATIONS = ("so3", "z", "none")


def rotation_kind(rotate) -> str:
    """``rotate`` as given in a config (true / false, or one of ROTATIONS) -> one of ROTATIONS."""
    if isinstance(rotate, bool):
        return "so3" if rotate else "none"
    if rotate not in ROTATIONS:
        raise ValueError(f"rotate must be true, false or one of {ROTATIONS}, got {rotate!r}")
    return rotate


def random_rotation(rng: np.random.Generator, kind: str = "so3") -> np.ndarray:
    if kind == "z":
        return Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)).as_matrix()
    return Rotation.random(random_state=rng).as_matrix()


class ObjectItems(Dataset):
    """Items drawn from a split's objects, ``repeats`` per object per epoch; subclasses set
    ``objects``, ``repeats``, ``seed``, ``training`` and ``reader`` (a ShardReader), and make
    item ``index`` in ``_item``."""

    def __len__(self):
        return len(self.objects) * self.repeats

    def __getitem__(self, index: int) -> dict:
        try:
            return self._item(index)
        except (OSError, KeyError) as e:  # a shard damaged inside: the quick check passed it
            i = index[1] if isinstance(index, tuple) else index  # (epoch, index): see ObjectSampler
            object_id, shard = self.objects[i % len(self.objects)]
            root = self.reader.root
            raise OSError(f"object {object_id} of shard {root / 'shards' / shard} could not be "
                          f"read ({e}); check the dataset with `python -m data_prep inspect "
                          f"{root}`") from e

    def _rng(self, index: int) -> np.random.Generator:
        if self.training:  # fresh randomness every epoch, reproducible under seed_everything
            return np.random.default_rng(torch.randint(0, 2**62, ()).item())
        return np.random.default_rng([self.seed, index])  # the same items every validation


class PointCountCollate:
    """Stacks items; with a (min, max) range, cuts every cloud of a batch to one random size.

    Items carry random subsets, so keeping the first n points is itself a random subset.
    """

    def __init__(self, num_points):
        self.range = (num_points, num_points) if isinstance(num_points, int) else tuple(
            num_points)

    def __call__(self, items):
        batch = torch.utils.data.default_collate(items)
        lo, hi = self.range
        if hi > lo:
            n = int(torch.randint(lo, hi + 1, ()).item())
            batch["points"] = batch["points"][:, :n]
        return batch


class JoinedItems(ConcatDataset):
    """Datasets joined, indexed as ConcatDataset is or by (epoch, index) pairs (ObjectSampler's
    ``tag_epochs``), which reach the dataset that holds the index as (epoch, its own index)."""

    def __getitem__(self, index):
        if not isinstance(index, tuple):
            return super().__getitem__(index)
        epoch, index = index
        part = bisect.bisect_right(self.cumulative_sizes, index)
        start = self.cumulative_sizes[part - 1] if part else 0
        return self.datasets[part][(epoch, index - start)]


class PadCollate:
    """Stacks items whose clouds differ in size (each its own ``num_points``), the shorter ones
    padded with their own first points as the sampler pads (vsigd.nets.conditioned_energy.padded):
    repeats change no nearest-point distance, and the shape model encodes each cloud's own
    points (``num_points``), not the padding."""

    def __call__(self, items):
        batch = torch.utils.data.default_collate(
            [{k: v for k, v in item.items() if k != "points"} for item in items])
        batch["points"] = padded([item["points"][None] for item in items])
        return batch


class SplitDataModule(L.LightningDataModule):
    """The splits of a dataset folder as loaders; subclasses say what an item is through
    ``_dataset(split, repeats)`` and set ``self.collate``. Training batches go through the
    collate (random cloud sizes); evaluation batches keep full clouds, fixed. With
    ``tag_epochs`` the training items are indexed (epoch, index) (ObjectSampler's), for items
    that depend on the epoch (vsigd.data.grasp_data's cloud variants)."""

    tag_epochs = False

    def _set_clouds(self, num_points, cloud: str, partial_prob: float):
        """Which clouds items carry (CloudSpec) and the batch sizes they are cut to."""
        self.cloud = CloudSpec(cloud, partial_prob)
        self.collate = PointCountCollate(num_points)
        self.point_range = self.collate.range
        self.max_points = self.point_range[1]

    def _dataset(self, split: str, repeats: int = 1, root=None):
        """The ``split`` of the dataset folder ``root`` (default: ``hparams.root``)."""
        raise NotImplementedError

    def _train_set(self):
        """The training split of ``root``, joined by those of ``extra_train_roots`` (e.g. the
        synthetic objects beside a real benchmark; validation and test stay ``root``'s)."""
        h = self.hparams
        extra = list(h.get("extra_train_roots") or [])
        sets = [self._dataset("train", h.repeats, root) for root in [h.root, *extra]]
        return sets[0] if len(sets) == 1 else JoinedItems(sets)

    def setup(self, stage: str | None = None):
        if stage in ("fit", None):
            self.train_set = self._train_set()
        if stage in ("fit", "validate", None):
            self.val_set = self._dataset("val")
        if stage in ("test", "predict", None):
            self.test_set = self._dataset("test")

    def _loader(self, dataset, shuffle: bool, sampler=None):
        h = self.hparams
        training = shuffle or sampler is not None
        return DataLoader(dataset, batch_size=h.batch_size, shuffle=shuffle, sampler=sampler,
                          num_workers=h.num_workers, collate_fn=self.collate if training else None,
                          persistent_workers=h.num_workers > 0)

    def train_dataloader(self):
        ranks = ddp_ranks(self)
        if ranks is None and not self.tag_epochs:
            return self._loader(self.train_set, shuffle=True)
        # DDP: each rank its own objects (vsigd.data.distributed); Lightning keeps this sampler
        # and calls its set_epoch (one process: a single rank that tags the epochs)
        sampler = ObjectSampler(self.train_set, *(ranks or (1, 0)), seed=self.hparams.seed,
                                tag_epochs=self.tag_epochs)
        return self._loader(self.train_set, shuffle=False, sampler=sampler)

    def val_dataloader(self):
        return self._loader(self.val_set, shuffle=False)

    def test_dataloader(self):
        return self._loader(self.test_set, shuffle=False)

    predict_dataloader = test_dataloader
