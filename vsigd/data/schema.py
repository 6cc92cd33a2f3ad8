"""The shard schema of docs/data_format.md and its validation: the contract between the writer
(``data_prep``) and the readers (``vsigd.data``)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import h5py
import numpy as np

from vsigd.geometry.transforms import validate_transforms

SCHEMA_VERSION = 1
CREATED_BY = "data_prep"

# dataset -> (dtype, shape); a name in the shape is a size that must agree across datasets
SCHEMA: dict[str, tuple[str, tuple]] = {
    "mesh/vertices": ("float32", ("n_vertices", 3)),
    "mesh/faces": ("int32", ("n_faces", 3)),
    "physics/mass": ("float64", ()),
    "physics/friction": ("float64", ()),
    "physics/com": ("float64", (3,)),
    "normalization/center": ("float64", (3,)),
    "normalization/scale": ("float64", ()),
    "sdf/points": ("float32", ("S", 3)),
    "sdf/values": ("float32", ("S",)),
    "sdf/kind": ("uint8", ("S",)),
    "pointcloud/full/points": ("float32", ("P", 3)),
    "pointcloud/full/normals": ("float32", ("P", 3)),
    "pointcloud/partial/points": ("float32", ("V", "M", 3)),
    "pointcloud/partial/camera_poses": ("float64", ("V", 4, 4)),
    "pointcloud/partial/visible_counts": ("int32", ("V",)),
    "grasps/transforms": ("float32", ("G", 4, 4)),
    "grasps/success": ("uint8", ("G",)),
    "grasps/view_mask": ("bool", ("V", "G")),
}
SPARSE_SIZES = (128, 256, 512, 1024, 2048)
MIN_SURFACE_POINTS = 4096
MIN_VIEWS = 8
OBJECT_ATTRS = ("category", "source", "source_path")


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def validate_object(group: h5py.Group, sparse_sizes=SPARSE_SIZES) -> list[str]:
    """Problems with one object group (empty when it meets the contract)."""
    problems, sizes = [], {}
    for key in OBJECT_ATTRS:
        if key not in group.attrs:
            problems.append(f"attribute {key!r} missing")
    for name, (dtype, shape) in SCHEMA.items():
        if name not in group:
            problems.append(f"{name} missing")
            continue
        ds = group[name]
        if ds.dtype != np.dtype(dtype):
            problems.append(f"{name}: dtype {ds.dtype}, expected {dtype}")
        if len(ds.shape) != len(shape):
            problems.append(f"{name}: shape {ds.shape}, expected {shape}")
            continue
        for axis, (got, want) in enumerate(zip(ds.shape, shape, strict=True)):
            if isinstance(want, str):
                want = sizes.setdefault(want, got)
            if got != want:
                problems.append(f"{name}: axis {axis} has size {got}, expected {want} "
                                f"({shape[axis]})")
        if ds.dtype.kind == "f" and not np.isfinite(ds[()]).all():
            problems.append(f"{name}: holds NaN or inf")
    if problems:
        return problems
    if "label_source" not in group["grasps"].attrs:
        problems.append("grasps: attribute 'label_source' missing")
    if sizes["P"] < MIN_SURFACE_POINTS:
        problems.append(f"pointcloud/full: {sizes['P']} points, fewer than {MIN_SURFACE_POINTS}")
    if sizes["V"] < MIN_VIEWS:
        problems.append(f"pointcloud/partial: {sizes['V']} views, fewer than {MIN_VIEWS}")
    for n in sparse_sizes:
        name = f"pointcloud/sparse/{n}"
        if name not in group:
            problems.append(f"{name} missing")
            continue
        idx = group[name][()]
        if idx.shape != (n,) or idx.dtype != np.int32:
            problems.append(f"{name}: {idx.dtype} {idx.shape}, expected int32 ({n},)")
        elif idx.min() < 0 or idx.max() >= sizes["P"] or len(np.unique(idx)) != n:
            problems.append(f"{name}: indices must be distinct and in [0, {sizes['P']})")
    faces = group["mesh/faces"][()]
    if len(faces) and (faces.min() < 0 or faces.max() >= sizes["n_vertices"]):
        problems.append("mesh/faces: vertex index out of range")
    if not group["normalization/scale"][()] > 0 or not group["physics/mass"][()] > 0:
        problems.append("normalization/scale and physics/mass must be positive")
    if not np.isin(group["sdf/kind"][()], (0, 1, 2)).all():
        problems.append("sdf/kind: values must be 0, 1 or 2")
    if not np.isin(group["grasps/success"][()], (0, 1)).all():
        problems.append("grasps/success: values must be 0 or 1")
    for name in ("grasps/transforms", "pointcloud/partial/camera_poses"):
        if len(group[name]):
            try:
                validate_transforms(group[name][()], name=name)
            except ValueError as e:
                problems.append(str(e))
    return problems


def validate_shard(path: Path, object_ids=None, sparse_sizes=SPARSE_SIZES) -> dict[str, list[str]]:
    """{object id or '<file>': problems} for every object (or the named ones) in a shard."""
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        return {"<file>": [f"cannot open {path}: {e}"]}
    with f:
        out = {}
        if f.attrs.get("schema_version") != SCHEMA_VERSION:
            out["<file>"] = [f"schema_version {f.attrs.get('schema_version')!r}, expected "
                             f"{SCHEMA_VERSION}"]
            return out
        objects = f.get("objects")
        names = list(objects) if objects is not None else []
        for oid in object_ids if object_ids is not None else names:
            out[oid] = (validate_object(objects[oid], sparse_sizes) if oid in names
                        else ["group missing"])
        return out
