"""Dataset and DataModule for stage 2: an object's cloud in, its successful grasps as data.

Per item: one object's cloud (a random subset of its full cloud, or one of its rendered partial
views) and ``num_grasps`` of its successful grasps; with a partial view only the grasps valid
for that view (``grasps/view_mask``) are used, as in the paper. The normalised frame is fitted
to the cloud (as at inference), and the grasps are returned as ``T_ctr_grasp``: in metres, in the
object frame translated to that normalisation's centre (vsigd.diffusion.lie). Training items get
a random rotation about the object's centre, applied to the cloud and the grasps alike. With
``view_noise`` > 0 the partial views are made noisy on the fly, as a depth sensor at that level
would see them (vsigd.data.depth_noise): a fresh draw for each training item, the same draws
in every validation. With ``table_prob`` > 0 that share of the items shows the object resting on
a table in one of its stable poses, with only the grasps that clear the table
(vsigd.data.resting_poses), turned about the vertical alone.

With ``cloud_variants`` = K > 0 an object shows only K clouds in an epoch (its "variants": the
view, the points, their number, the rotation and any table pose drawn once per object, variant
and epoch), each item one of them with grasps of its own draw. The shape model then encodes
each variant once an epoch instead of once an item (vsigd.tasks.grasp_ebm caches the codes): a
frozen encoder's work falls by ``repeats / K``. The items carry ``variant`` (a key unique to the
object, epoch and variant) and ``num_points`` (batches are padded, vsigd.data.items.PadCollate).
"""

from __future__ import annotations

import warnings

import numpy as np
import torch

from vsigd.data.depth_noise import DepthNoise, check_level, dataset_view_camera, noisy_view
from vsigd.data.items import (
    CloudSpec,
    ObjectItems,
    PadCollate,
    PointCountCollate,
    SplitDataModule,
    random_rotation,
    rotation_kind,
)
from vsigd.data.shards import ShardReader, load_manifest, read_normalization, sound_objects
from vsigd.geometry.normalization import Normalization


def _successes(root, manifest: dict, objects: list[tuple[str, str]]) -> list[int]:
    """Successful grasps per object, from the manifest's counts (or the shard when missing)."""
    reader, counts = None, []
    for object_id, shard in objects:
        n = manifest["objects"][object_id].get("counts", {}).get("successes")
        if n is None:
            reader = reader or ShardReader(root)
            n = int(np.asarray(reader.group(shard, object_id)["grasps/success"][()]).sum())
        counts.append(int(n))
    return counts


def grasp_item(object_id: str, group, points: np.ndarray, grasps: np.ndarray, rng,
               rotate: str = "none") -> dict:
    """An item of a cloud (P, 3) and grasps T_obj_grasp (G, 4, 4), metres: both turned by one
    random rotation of kind ``rotate`` (vsigd.data.items.ROTATIONS) about the object's centre,
    then the cloud normalised (fitted to it, as at inference) and the grasps given as
    T_ctr_grasp."""
    if rotate != "none":
        c = read_normalization(group).center
        R = random_rotation(rng, rotate)
        points = (points - c) @ R.T + c
        grasps[:, :3, :3] = R @ grasps[:, :3, :3]
        grasps[:, :3, 3] = (grasps[:, :3, 3] - c) @ R.T + c
    norm = Normalization.fit(points)
    grasps[:, :3, 3] -= norm.center  # T_ctr_grasp
    return {
        "object_id": object_id,
        "points": torch.as_tensor(norm.to_normalized(points), dtype=torch.float32),
        "T_ctr_grasp": torch.as_tensor(grasps, dtype=torch.float32),
        "scale": torch.tensor(norm.scale, dtype=torch.float32),
        "center": torch.as_tensor(norm.center, dtype=torch.float32),
    }


class ViewNoise:
    """Partial views made noisy on the fly: ``level`` (0: off) of a DepthNoise, with the cameras
    of the dataset's build config."""

    def __init__(self, root, manifest: dict, level: float = 0.0):
        self.level = check_level(level, "view_noise")
        self.noise = DepthNoise()
        self.camera = dataset_view_camera(root, manifest) if self.level > 0 else None
        built = float(((manifest.get("config") or {}).get("views") or {}).get("noise") or 0.0)
        if self.level > 0 and built > 0:
            warnings.warn(f"{root}: its views are noisy already (views.noise = {built:g}); "
                          f"view_noise = {self.level:g} adds more", stacklevel=3)

    def __call__(self, points: np.ndarray, group, view: int, rng) -> np.ndarray:
        if self.level == 0:
            return points
        K, shape = self.camera
        T_obj_cam = group["pointcloud/partial/camera_poses"][view]
        return noisy_view(points, T_obj_cam, K, shape, self.noise, rng, self.level)


class GraspDataset(ObjectItems):
    def __init__(self, root, split: str, num_points: int = 1024, num_grasps: int = 32,
                 cloud: CloudSpec | None = None, rotate: bool | str = True, repeats: int = 1,
                 seed: int = 0, view_noise: float = 0.0, table_prob: float = 0.0,
                 cloud_variants: int = 0, variant_sizes: tuple[int, int] | None = None):
        manifest = load_manifest(root)
        self.view_noise = ViewNoise(root, manifest, view_noise)
        objects = sound_objects(root, manifest, split)
        counts = _successes(root, manifest, objects)
        self.skipped = [oid for (oid, _), n in zip(objects, counts, strict=True) if n == 0]
        self.objects = [o for o, n in zip(objects, counts, strict=True) if n > 0]
        if not self.objects:
            raise ValueError(f"{root}: split {split!r} has no objects with successful grasps "
                             f"({len(objects)} usable objects, {len(self.skipped)} without a "
                             "successful grasp)")
        self.root, self.reader = root, ShardReader(root)
        self.num_points, self.num_grasps = num_points, num_grasps
        self.cloud = cloud or CloudSpec()
        self.rotate, self.repeats, self.seed = rotation_kind(rotate), repeats, seed
        self.training = split == "train"
        if not 0 <= table_prob <= 1:
            raise ValueError(f"table_prob must be in [0, 1] (the share of items on a table), got "
                             f"{table_prob}")
        self.table_prob = table_prob
        self.variants = check_variants(cloud_variants) if self.training else 0
        self.variant_sizes = variant_sizes or (num_points, num_points)
        # drawn from torch's stream at set-up, so seed_everything fixes the variants of a run
        self.variant_seed = int(torch.randint(0, 2**62, ()).item()) if self.variants else 0
        self._resting = {}  # object id -> RestingPoses, computed on first use

    def _table_pose(self, object_id: str, group, usable: np.ndarray, rng):
        """(T_table_obj, the grasps that clear the table) of a resting pose drawn for the
        object, or None where none keeps a usable grasp."""
        from vsigd.data.objects import mesh_of
        from vsigd.data.resting_poses import resting_poses

        if object_id not in self._resting:
            mesh = mesh_of(group)
            self._resting[object_id] = resting_poses(mesh, group["grasps/transforms"][()])
        rest = self._resting[object_id]
        k = rest.draw(usable, rng)
        return None if k is None else (rest.poses[k], rest.clear[k])

    def _cloud_and_grasps(self, group, rng, object_id: str = "", grasp_rng=None,
                          num_points: int | None = None):
        """(cloud (P, 3) metres, successful grasps valid for it (G, 4, 4), whether the object
        rests on a table: then both are in the table's frame, z up from its top). The cloud
        (``num_points``, default the dataset's) from ``rng``, the grasps from ``grasp_rng``
        (default ``rng``)."""
        success = group["grasps/success"][()].astype(bool)
        table = None
        if self.table_prob and rng.random() < self.table_prob:
            table = self._table_pose(object_id, group, success, rng)
        if table is not None:
            success = success & table[1]
        spec = self.cloud
        partial = spec.kind == "partial" or (spec.kind == "mixed"
                                             and rng.random() < spec.partial_prob)
        if partial:
            valid = group["grasps/view_mask"][()].astype(bool) & success  # (V, G)
            if table is not None:  # the views a camera above the table could take
                cameras = group["pointcloud/partial/camera_poses"][:, :3, 3]
                valid &= (cameras @ table[0][2, :3] + table[0][2, 3] > 0)[:, None]
            views = np.flatnonzero(valid.any(axis=1))
            if len(views):  # a view that sees none of the successful grasps teaches nothing
                v = int(rng.choice(views))
                keep = valid[v]
                cloud = self.view_noise(group["pointcloud/partial/points"][v], group, v, rng)
            else:
                partial = False
        if not partial:
            keep = success
            cloud = group["pointcloud/full/points"][()]
        n = num_points or self.num_points
        cloud = cloud[rng.choice(len(cloud), n, replace=len(cloud) < n)]
        pool = np.flatnonzero(keep)
        take = (grasp_rng or rng).choice(pool, self.num_grasps,
                                         replace=len(pool) < self.num_grasps)
        grasps = group["grasps/transforms"][()][take].astype(np.float64)  # h5py refuses repeats
        cloud = cloud.astype(np.float64)
        if table is not None:
            T = table[0]
            cloud, grasps = cloud @ T[:3, :3].T + T[:3, 3], T @ grasps
        return cloud, grasps, table is not None

    def _item(self, index) -> dict:
        epoch, index = index if isinstance(index, tuple) else (None, index)
        j = index % len(self.objects)
        object_id, shard = self.objects[j]
        group = self.reader.group(shard, object_id)
        rng = self._rng(index)
        cloud_rng, n, variant = rng, None, None
        if self.variants:
            if epoch is None:
                raise RuntimeError("cloud_variants: items are indexed (epoch, index) by "
                                   "GraspDataModule's training loader (vsigd.data.distributed."
                                   "ObjectSampler with tag_epochs)")
            k = int(rng.integers(self.variants))
            cloud_rng = np.random.default_rng([self.variant_seed, epoch, j, k])
            n = int(cloud_rng.integers(self.variant_sizes[0], self.variant_sizes[1] + 1))
            variant = f"{object_id}@{epoch}.{k}"
        points, grasps, on_table = self._cloud_and_grasps(group, cloud_rng, object_id, rng, n)
        rotate = self.rotate if self.training else "none"
        if on_table and rotate != "none":  # an object on a table turns about the vertical only
            rotate = "z"
        item = grasp_item(object_id, group, points, grasps, cloud_rng, rotate)
        if variant is not None:
            item.update(variant=variant, num_points=n)
        return item


def check_variants(cloud_variants) -> int:
    """``cloud_variants`` as a count of clouds per object and epoch (0: a fresh one per item)."""
    if isinstance(cloud_variants, bool) or not isinstance(cloud_variants, int) \
            or cloud_variants < 0:
        raise ValueError(f"cloud_variants must be a whole number >= 0 (clouds per object and "
                         f"epoch; 0: a fresh cloud for every item), got {cloud_variants!r}")
    return cloud_variants


class RefitCollate(PointCountCollate):
    """Cuts a batch's clouds to one random size, then fits each item's normalisation again to
    the points it kept: inference fits the normalisation to the cloud it is given (128 points or
    2048), so training must see the frame a cloud of that size gives, not the frame of the
    2048 points it was cut from. The grasps follow the new centre."""

    def __call__(self, items):
        batch = super().__call__(items)
        if batch["points"].shape[1] == items[0]["points"].shape[0]:
            return batch
        points = batch["points"] * batch["scale"][:, None, None] + batch["center"][:, None]
        for b, cloud in enumerate(points.double().numpy()):
            norm = Normalization.fit(cloud)
            center = torch.as_tensor(norm.center, dtype=torch.float32)
            batch["points"][b] = torch.as_tensor(norm.to_normalized(cloud), dtype=torch.float32)
            batch["T_ctr_grasp"][b, :, :3, 3] += batch["center"][b] - center
            batch["center"][b], batch["scale"][b] = center, norm.scale
        return batch


class GraspDataModule(SplitDataModule):
    def __init__(self, root: str, batch_size: int = 8, num_workers: int = 0,
                 num_points: int | list[int] = 1024, num_grasps: int = 32, cloud: str = "mixed",
                 partial_prob: float = 0.5, rotate: bool | str = True, repeats: int = 1,
                 seed: int = 0, view_noise: float = 0.0,
                 extra_train_roots: list[str] | None = None, table_prob: float = 0.0,
                 cloud_variants: int = 0):
        """
        Args:
            root: a folder written by ``python -m data_prep build``.
            extra_train_roots: more such folders whose training splits join ``root``'s (e.g.
                the synthetic demo objects beside the ACRONYM subset); validation and test
                are ``root``'s alone.
            batch_size: objects per batch; each brings ``num_grasps`` grasps.
            num_points: cloud size, or [min, max] to draw a size per batch (one model for sparse
                and dense clouds).
            cloud: "full", "partial" (rendered single views, their valid grasps only) or
                "mixed".
            repeats: items per object per epoch (small datasets get useful epoch lengths).
            rotate: training items turned about the object's centre: true / "so3" (any
                rotation), "z" (about the vertical: clouds in a z-up frame at inference),
                false / "none" (vsigd.data.items.ROTATIONS).
            view_noise: partial views as a depth sensor at this level would see them, drawn
                afresh for every item (vsigd.data.depth_noise: 1 = a RealSense D435, 2 twice
                as noisy; 0 = the stored views as they are). Needs the views' cameras in the
                dataset's build config.
            table_prob: the share of items that show the object resting on a table in a
                stable pose, with only the grasps that clear the table (for a model used on
                table tops; vsigd.data.resting_poses).
            cloud_variants: clouds per object and epoch (0: a fresh one for every item; K: K
                variants, each encoded once an epoch by the frozen shape model, so training
                steps are faster; the module's docstring). Each variant draws its own size
                from ``num_points``.
        """
        super().__init__()
        self.save_hyperparameters()
        self._set_clouds(num_points, cloud, partial_prob)
        self.tag_epochs = check_variants(cloud_variants) > 0
        self.collate = PadCollate() if self.tag_epochs else RefitCollate(num_points)

    def _dataset(self, split: str, repeats: int = 1, root=None):
        h = self.hparams
        root = root or h.root
        dataset = GraspDataset(root, split, self.max_points, h.num_grasps, self.cloud,
                               h.rotate, repeats, h.seed, h.view_noise, h.table_prob,
                               h.get("cloud_variants", 0), self.point_range)
        if dataset.skipped:
            warnings.warn(f"{root} ({split}): {len(dataset.skipped)} object(s) without a "
                          f"successful grasp left out: {', '.join(dataset.skipped[:10])}",
                          stacklevel=2)
        return dataset

