"""Dataset and DataModule for the grasp critic: an object's cloud in, labelled grasps out.

Per item: one object's cloud (a random subset of its full cloud, or one of its rendered partial
views) and ``num_grasps`` labelled grasps, half successes and half failures (all of one kind
when the object has no grasp of the other):

- the dataset's own labels (``grasps/success``; FleX's for ACRONYM, ~25-35% failures); with a
  partial view the successes are those valid for it (``grasps/view_mask``), the failures all;
- with ``extra_labels``, simulator-labelled extra grasps from ``python -m vsigd label-grasps``
  (near misses of the successes, and the grasp model's own samples): ``extra_fraction`` of each
  class is drawn from them where the object has some. Near misses are what separates a critic
  from a density of good grasps, but they have no label without simulation, so they come only
  from that file.

As in vsigd.data.grasp_data: the normalisation is fitted to the cloud the item shows (and fitted
again after a batch's clouds are cut, RefitCollate), grasps are returned as ``T_ctr_grasp`` (the
object frame moved to that centre, metres), and training items get a random rotation about the
object's centre, applied to the cloud and the grasps alike; ``view_noise`` makes the partial
views noisy on the fly (vsigd.data.grasp_data.ViewNoise).
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import h5py
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from vsigd.data.grasp_data import RefitCollate, ViewNoise, grasp_item
from vsigd.data.items import CloudSpec, ObjectItems, SplitDataModule, rotation_kind
from vsigd.data.shards import ShardReader, load_manifest, sound_objects
from vsigd.geometry import gripper
from vsigd.utils.files import atomic_path

EXTRA_FORMAT = "vsigd extra grasp labels"
EXTRA_KINDS = ("near_miss", "generator")  # index = the stored ``kind`` code


# --- near misses ----------------------------------------------------------------------------------

def near_misses(T_success: np.ndarray, num: int, rng: np.random.Generator,
                shift: tuple[float, float] = (0.005, 0.025),
                max_angle_deg: float = 10.0) -> np.ndarray:
    """(num, 4, 4) successful grasps (G, 4, 4) moved a little: each a random one of them,
    turned about its pinch centre by up to ``max_angle_deg`` about a random axis and shifted
    by ``shift`` metres (uniform in [lo, hi]) in a random direction.

    5-25 mm and 10 deg: about the size of the sampler's last noise levels and of a robot's
    calibration error, where a grasp's fate changes (a pad slips off an edge, a finger lands
    on the object) and where the dataset's own failures, drawn far more coarsely, say little.
    """
    T = np.asarray(T_success, dtype=np.float64)[rng.integers(len(T_success), size=num)]
    axes = _unit(rng.normal(size=(num, 3)))
    angles = np.deg2rad(rng.uniform(0.0, max_angle_deg, num))
    R = Rotation.from_rotvec(axes * angles[:, None]).as_matrix()
    turn = np.tile(np.eye(4), (num, 1, 1))  # gripper frame, about the pinch centre
    turn[:, :3, :3] = R
    turn[:, :3, 3] = gripper.PINCH_CENTRE - R @ gripper.PINCH_CENTRE
    T = T @ turn
    T[:, :3, 3] += _unit(rng.normal(size=(num, 3))) * rng.uniform(*shift, num)[:, None]
    return T


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# --- the side file of simulator-labelled extra grasps ---------------------------------------------

def read_extra_labels(path) -> tuple[dict, dict]:
    """({object_id: {"transforms" (N, 4, 4), "success" (N,) bool, "kind" (N,) uint8}},
    settings) from a file written by ``python -m vsigd label-grasps``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"extra labels {path} do not exist: write them with "
                                "`python -m vsigd label-grasps --data DIR --out FILE`")
    try:
        with h5py.File(path, "r") as f:
            if f.attrs.get("format") != EXTRA_FORMAT:
                raise ValueError(f"{path} is not an extra-labels file of `python -m vsigd "
                                 "label-grasps`")
            settings = json.loads(f.attrs["settings"])
            labels = {oid: {"transforms": g["transforms"][()].astype(np.float64),
                            "success": g["success"][()].astype(bool), "kind": g["kind"][()]}
                      for oid, g in f["objects"].items()}
    except OSError as e:
        raise ValueError(f"extra labels {path} could not be read ({e})") from e
    return labels, settings


def write_extra_labels(path, labels: dict, settings: dict) -> None:
    """Write all ``labels`` (read_extra_labels' form) atomically: a killed write leaves the
    previous file as it was."""
    with atomic_path(path, suffix=".h5.tmp") as tmp, h5py.File(tmp, "w") as f:
        f.attrs["format"] = EXTRA_FORMAT
        f.attrs["kinds"] = json.dumps(EXTRA_KINDS)
        f.attrs["settings"] = json.dumps(settings)
        objects = f.create_group("objects")
        for oid, entry in labels.items():
            g = objects.create_group(oid)
            g["transforms"] = np.asarray(entry["transforms"], dtype=np.float32).reshape(-1, 4, 4)
            g["success"] = np.asarray(entry["success"], dtype=np.uint8)
            g["kind"] = np.asarray(entry["kind"], dtype=np.uint8)


# --- items ----------------------------------------------------------------------------------------

def _draw(stored: np.ndarray, extra: np.ndarray, num: int, extra_fraction: float,
          rng: np.random.Generator) -> np.ndarray:
    """``num`` grasps (num, 4, 4) from two pools, ``extra_fraction`` of them from ``extra``
    when both have some; with replacement only where a pool is smaller than its share."""
    from_extra = round(num * extra_fraction) if len(stored) else num
    from_extra = from_extra if len(extra) else 0
    parts = []
    for pool, n in ((stored, num - from_extra), (extra, from_extra)):
        if n:
            parts.append(pool[rng.choice(len(pool), n, replace=len(pool) < n)])
    return np.concatenate(parts) if parts else np.zeros((0, 4, 4))


class GraspCriticDataset(ObjectItems):
    def __init__(self, root, split: str, num_points: int = 1024, num_grasps: int = 64,
                 cloud: CloudSpec | None = None, rotate: bool | str = True, repeats: int = 1,
                 seed: int = 0, extra: dict | None = None, extra_fraction: float = 0.5,
                 view_noise: float = 0.0):
        if num_grasps < 2:
            raise ValueError(f"num_grasps must be at least 2 (a success and a failure), got "
                             f"{num_grasps}")
        if not 0 <= extra_fraction <= 1:
            raise ValueError(f"extra_fraction must be in [0, 1], got {extra_fraction}")
        manifest = load_manifest(root)
        self.view_noise = ViewNoise(root, manifest, view_noise)
        objects = sound_objects(root, manifest, split)
        self.extra = extra or {}
        counts = [manifest["objects"][oid].get("counts", {}).get("grasps", 1)
                  + len(self.extra.get(oid, {}).get("success", ())) for oid, _ in objects]
        self.skipped = [oid for (oid, _), n in zip(objects, counts, strict=True) if n == 0]
        self.objects = [o for o, n in zip(objects, counts, strict=True) if n > 0]
        if not self.objects:
            raise ValueError(f"{root}: split {split!r} has no objects with labelled grasps")
        self.reader = ShardReader(root)
        self.num_points, self.num_grasps = num_points, num_grasps
        self.cloud = cloud or CloudSpec()
        self.rotate, self.repeats, self.seed = rotation_kind(rotate), repeats, seed
        self.extra_fraction = extra_fraction
        self.training = split == "train"

    def _cloud_and_grasps(self, object_id, group, rng):
        """(cloud (P, 3) metres, grasps (K, 4, 4), success (K,) bool) of one object."""
        T = group["grasps/transforms"][()].astype(np.float64)
        success = group["grasps/success"][()].astype(bool)
        extra = self.extra.get(object_id)
        T_extra = extra["transforms"] if extra else np.zeros((0, 4, 4))
        ok_extra = extra["success"] if extra else np.zeros(0, bool)
        positives, extra_positives = T[success], T_extra[ok_extra]
        spec = self.cloud
        cloud = None
        if spec.kind == "partial" or (spec.kind == "mixed" and rng.random() < spec.partial_prob):
            valid = group["grasps/view_mask"][()].astype(bool) & success  # (V, G)
            views = np.flatnonzero(valid.any(axis=1))
            if len(views):  # a view that sees none of the successes teaches nothing
                v = int(rng.choice(views))
                cloud = self.view_noise(group["pointcloud/partial/points"][v].astype(np.float64),
                                        group, v, rng)
                positives = T[valid[v]]
                if len(extra_positives):  # those valid for the view, by view_mask's rule:
                    # the closing region holds a point of it
                    extra_positives = extra_positives[
                        gripper.closing_region_counts(cloud, extra_positives) > 0]
        if cloud is None:
            cloud = group["pointcloud/full/points"][()].astype(np.float64)
        cloud = cloud[rng.choice(len(cloud), self.num_points,
                                 replace=len(cloud) < self.num_points)]
        pools = {True: (positives, extra_positives), False: (T[~success], T_extra[~ok_extra])}
        half = {True: self.num_grasps // 2, False: self.num_grasps - self.num_grasps // 2}
        for label in (True, False):  # a class the object lacks: the other takes its share
            if not any(len(p) for p in pools[label]):
                half[not label], half[label] = self.num_grasps, 0
        grasps = [_draw(*pools[label], half[label], self.extra_fraction, rng)
                  for label in (True, False)]
        labels = np.concatenate([np.ones(len(grasps[0]), bool), np.zeros(len(grasps[1]), bool)])
        return cloud, np.concatenate(grasps), labels

    def _item(self, index: int) -> dict:
        object_id, shard = self.objects[index % len(self.objects)]
        group = self.reader.group(shard, object_id)
        rng = self._rng(index)
        points, grasps, success = self._cloud_and_grasps(object_id, group, rng)
        item = grasp_item(object_id, group, points, grasps, rng,
                          self.rotate if self.training else "none")
        return {**item, "success": torch.as_tensor(success, dtype=torch.float32)}


class GraspCriticDataModule(SplitDataModule):
    def __init__(self, root: str, batch_size: int = 8, num_workers: int = 0,
                 num_points: int | list[int] = 1024, num_grasps: int = 64, cloud: str = "mixed",
                 partial_prob: float = 0.5, rotate: bool | str = True, repeats: int = 1,
                 seed: int = 0,
                 extra_labels: str | None = None, extra_fraction: float = 0.5,
                 view_noise: float = 0.0):
        """
        Args:
            root: a folder written by ``python -m data_prep build``.
            batch_size: objects per batch; each brings ``num_grasps`` labelled grasps.
            num_points: cloud size, or [min, max] to draw a size per batch.
            num_grasps: grasps per item, half successes and half failures.
            cloud: "full", "partial" (rendered single views) or "mixed".
            repeats: items per object per epoch (small datasets get useful epoch lengths).
            extra_labels: a file of ``python -m vsigd label-grasps`` (near misses and generator
                samples, simulator-labelled), or None for the dataset's labels alone.
            extra_fraction: share of each class drawn from the extra labels where an object
                has some.
            view_noise: partial views as a depth sensor at this level would see them
                (vsigd.data.grasp_data.GraspDataModule's view_noise; 0 = off).
        """
        super().__init__()
        self.save_hyperparameters()
        self._set_clouds(num_points, cloud, partial_prob)
        self.collate = RefitCollate(num_points)
        self.extra = None
        if extra_labels:
            self.extra, settings = read_extra_labels(extra_labels)
            fingerprint = load_manifest(root).get("fingerprint")
            if settings.get("data_fingerprint") != fingerprint:
                raise ValueError(f"extra labels {extra_labels} were made for another dataset "
                                 f"than {root} (fingerprint {settings.get('data_fingerprint')} "
                                 f"!= {fingerprint}): label this one with `python -m vsigd "
                                 f"label-grasps --data {root}`")

    def _dataset(self, split: str, repeats: int = 1, root=None):
        h = self.hparams
        root = root or h.root
        dataset = GraspCriticDataset(root, split, self.max_points, h.num_grasps, self.cloud,
                                     h.rotate, repeats, h.seed, self.extra, h.extra_fraction,
                                     h.view_noise)
        if dataset.skipped:
            warnings.warn(f"{root} ({split}): {len(dataset.skipped)} object(s) without a "
                          f"labelled grasp left out: {', '.join(dataset.skipped[:10])}",
                          stacklevel=2)
        return dataset
