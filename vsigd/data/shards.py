"""Reading a data_prep dataset for training: object groups in HDF5 shards, opened lazily.

docs/data_format.md is the contract. HDF5 handles are opened on first use in each process
(DataLoader workers included) and never shared across a fork.
"""

from __future__ import annotations

import os
from pathlib import Path

import h5py
import numpy as np

# the dataset contract (vsigd.data.manifest, vsigd.data.schema), shared with data_prep
from vsigd.data.manifest import load_manifest, object_ids

__all__ = ["ShardReader", "load_manifest", "read_normalization", "split_objects"]
SPLITS = ("train", "val", "test")


def split_objects(manifest: dict, split: str) -> list[tuple[str, str]]:
    """[(object_id, shard file name)] of the usable objects of a split, sorted by id."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; splits are {SPLITS}")
    return [(oid, manifest["objects"][oid]["shard"]) for oid in object_ids(manifest, split)]


class ShardReader:
    """Per-process cache of open HDF5 shards of one dataset folder."""

    def __init__(self, root):
        self.root = Path(root)
        self._files: dict[str, h5py.File] = {}
        self._pid = os.getpid()

    def group(self, shard: str, object_id: str) -> h5py.Group:
        if os.getpid() != self._pid:  # forked into a worker: the parent's handles are not ours
            self._files, self._pid = {}, os.getpid()
        f = self._files.get(shard)
        if f is None:
            path = self.root / "shards" / shard
            try:
                f = h5py.File(path, "r")
            except OSError as e:
                raise OSError(f"shard {path} could not be opened ({e}); check it with "
                              f"`python -m data_prep inspect {self.root}`") from e
            self._files[shard] = f
        return f["objects"][object_id]

    def close(self):
        for f in self._files.values():
            f.close()
        self._files = {}

    def __getstate__(self):  # DataLoader workers get a fresh, empty cache
        return {"root": self.root}

    def __setstate__(self, state):
        self.__init__(state["root"])


def read_normalization(group: h5py.Group):
    from vsigd.geometry.normalization import Normalization

    return Normalization(center=np.asarray(group["normalization/center"][()], dtype=np.float64),
                         scale=float(group["normalization/scale"][()]))
