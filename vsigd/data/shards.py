"""Reading a data_prep dataset for training: object groups in HDF5 shards, opened lazily.

docs/data_format.md is the contract. HDF5 handles are opened on first use in each process
(DataLoader workers included) and never shared across a fork.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import h5py
import numpy as np

# the dataset contract (vsigd.data.manifest, vsigd.data.schema), shared with data_prep
from vsigd.data.manifest import load_manifest, object_ids

__all__ = ["ShardReader", "load_manifest", "read_normalization", "readable_objects",
           "sound_objects", "split_objects"]
SPLITS = ("train", "val", "test")


def split_objects(manifest: dict, split: str) -> list[tuple[str, str]]:
    """[(object_id, shard file name)] of the usable objects of a split, sorted by id."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; splits are {SPLITS}")
    return [(oid, manifest["objects"][oid]["shard"]) for oid in object_ids(manifest, split)]


def shard_problems(root, manifest: dict, names) -> dict[str, str]:
    """{shard: what is wrong with it} for those of ``names`` that are missing, of another size
    than the manifest records (a copy cut short, a disk that filled up) or that HDF5 cannot
    open. A quick check (no checksum: ``python -m data_prep inspect`` does the full one)."""
    problems = {}
    for name in sorted(set(names)):
        path = Path(root) / "shards" / name
        expected = (manifest.get("shards", {}).get(name) or {}).get("bytes")
        if not path.is_file():
            problems[name] = "missing"
        elif expected is not None and path.stat().st_size != expected:
            problems[name] = (f"{path.stat().st_size} bytes, the manifest records {expected} "
                              "(cut short or replaced)")
        else:
            try:
                h5py.File(path, "r").close()
            except OSError as e:
                problems[name] = f"HDF5 cannot open it ({e})"
    return problems


def readable_objects(root, manifest: dict, split: str,
                     limit: int | None = None) -> tuple[list[tuple[str, str]], list[dict]]:
    """The first ``limit`` objects of a split as (object_id, shard), less those in damaged
    shards (``shard_problems``), and those left out: [{object_id, shard, problem}]."""
    objects = split_objects(manifest, split)[:limit]
    problems = shard_problems(root, manifest, {shard for _, shard in objects})
    skipped = [skip_record(oid, shard, f"shard {shard}: {problems[shard]}")
               for oid, shard in objects if shard in problems]
    return [o for o in objects if o[1] not in problems], skipped


def sound_objects(root, manifest: dict, split: str,
                  limit: int | None = None) -> list[tuple[str, str]]:
    """``readable_objects``, the objects left out named in a warning (the job's log)."""
    objects, skipped = readable_objects(root, manifest, split, limit)
    if skipped:
        warnings.warn(f"{root} ({split}): {describe_skipped(root, skipped)}", stacklevel=2)
    return objects


def skip_record(object_id: str, shard: str, problem: str) -> dict:
    return {"object_id": object_id, "shard": shard, "problem": problem}


def describe_skipped(root, skipped: list[dict]) -> str:
    """One message for objects left out: which, of which shards, and how to repair them."""
    shards = sorted({s["shard"] for s in skipped})
    shown = ", ".join(s["object_id"] for s in skipped[:8]) + (" ..." if len(skipped) > 8 else "")
    distinct = sorted({s["problem"] for s in skipped})
    problems = "; ".join(distinct[:4]) + ("; ..." if len(distinct) > 4 else "")
    return (f"{len(skipped)} object(s) of {len(shards)} damaged shard(s) left out ({shown}): "
            f"{problems}. Check the dataset with `python -m data_prep inspect {root}`; the "
            "same `python -m data_prep build` command rebuilds a shard whose checksum does not "
            "match")


class ShardReader:
    """Per-process cache of open HDF5 shards of one dataset folder."""

    def __init__(self, root):
        self.root = Path(root)
        self._files: dict[str, h5py.File] = {}
        self._pid = os.getpid()
        self.opens = 0  # files opened by this process: one per shard, never one per item

    def group(self, shard: str, object_id: str) -> h5py.Group:
        if os.getpid() != self._pid:  # forked into a worker: the parent's handles are not ours
            self._files, self._pid, self.opens = {}, os.getpid(), 0
        f = self._files.get(shard)
        if f is None:
            path = self.root / "shards" / shard
            try:
                f = h5py.File(path, "r")
            except OSError as e:
                raise OSError(f"shard {path} could not be opened ({e}); check it with "
                              f"`python -m data_prep inspect {self.root}`") from e
            self._files[shard] = f
            self.opens += 1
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
