"""Training samplers for DDP ranks. ``ObjectSampler``: each rank draws its items from objects no
other rank sees in that epoch; ``DrawsWithReplacement``: a fixed number of random draws per
rank (the gripper's SDF samples).

Lightning's default DistributedSampler splits item indices; with ``repeats`` items per object an
object would then show up on several ranks in one epoch, and with a rank-distinct seed each
rank would also draw its own cloud subsets of it. Splitting by object keeps the ranks' batches
independent, as one process's batches are. Each epoch the objects are shuffled (seeded by the
sampler's seed and the epoch, so every rank computes the same assignment), cut to a multiple
of the number of ranks (the few left over are skipped that epoch, different ones every epoch:
a rank that took one more object would take more steps, and DDP needs the same number on
every rank), and dealt out; a rank's items are those of its objects, in an order of its own.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import ConcatDataset, Dataset, DistributedSampler


def ddp_ranks(module) -> tuple[int, int] | None:
    """(world size, this rank) of a data module's trainer under DDP; None with one process or
    with no trainer (a data module used on its own)."""
    trainer = getattr(module, "trainer", None)
    if trainer is None or trainer.world_size == 1:
        return None
    return trainer.world_size, trainer.global_rank


def object_groups(dataset: Dataset) -> list[np.ndarray]:
    """The item indices of each object of a dataset of vsigd.data.items.ObjectItems (item i
    shows object i % len(objects)), or of a ConcatDataset of them."""
    parts = dataset.datasets if isinstance(dataset, ConcatDataset) else [dataset]
    groups, offset = [], 0
    for part in parts:
        n = len(part.objects)
        groups += [offset + j + n * np.arange(part.repeats) for j in range(n)]
        offset += len(part)
    return groups


class ObjectSampler(DistributedSampler):
    """A DistributedSampler (so Lightning keeps it, and calls ``set_epoch``) that deals objects,
    not items, to the ranks. ``tag_epochs``: it yields (epoch, index) pairs, for datasets whose
    items depend on the epoch (vsigd.data.grasp_data's cloud variants)."""

    def __init__(self, dataset: Dataset, num_replicas: int, rank: int, seed: int = 0,
                 tag_epochs: bool = False):
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=True, seed=seed)
        self.tag_epochs = tag_epochs
        self.groups = object_groups(dataset)
        if len(self.groups) < num_replicas:
            raise ValueError(f"{len(self.groups)} training objects cannot be split across "
                             f"{num_replicas} processes: use fewer devices (trainer.devices) "
                             "or a larger dataset")

    def assignment(self, epoch: int) -> list[np.ndarray]:
        """The objects (indices into ``groups``) each rank takes in ``epoch``."""
        order = np.random.default_rng([self.seed, epoch]).permutation(len(self.groups))
        order = order[: len(order) - len(order) % self.num_replicas]
        return [order[r:: self.num_replicas] for r in range(self.num_replicas)]

    def _indices(self, epoch: int) -> np.ndarray:
        ranks = self.assignment(epoch)
        items = np.concatenate([self.groups[k] for k in ranks[self.rank]])
        # the order from torch's stream (the rank's own, vsigd.lightning_cli.DistinctRankSeeds),
        # as a RandomSampler's: an epoch resumed mid-way draws its remaining steps afresh from
        # the same objects instead of replaying the epoch's first ones
        return items[torch.randperm(len(items)).numpy()][: self._length(ranks)]

    def _length(self, ranks: list[np.ndarray]) -> int:
        """Items per rank: ranks whose objects carry more items (datasets of other
        ``repeats`` joined) stop where the one with the fewest does."""
        return min(sum(len(self.groups[k]) for k in objects) for objects in ranks)

    def __iter__(self):
        indices = self._indices(self.epoch).tolist()
        return iter([(self.epoch, i) for i in indices] if self.tag_epochs else indices)

    def __len__(self) -> int:
        return self._length(self.assignment(self.epoch))


class DrawsWithReplacement(DistributedSampler):
    """``num_samples`` indices drawn with replacement on each rank, from torch's stream (the
    rank's own): a fixed number of steps per epoch under DDP. Lightning would otherwise swap a
    RandomSampler for a DistributedSampler over the whole dataset, and the epoch would last as
    long as the dataset is, whatever the config's steps per epoch."""

    def __init__(self, dataset, num_samples: int, num_replicas: int, rank: int):
        super().__init__(dataset, num_replicas=num_replicas, rank=rank, shuffle=True)
        self.draws = num_samples

    def __iter__(self):
        return iter(torch.randint(len(self.dataset), (self.draws,)).tolist())

    def __len__(self) -> int:
        return self.draws
