"""Folders of mesh files (scans, pybullet_data's random objects), scaled to a graspable size."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_prep.errors import ObjectError
from data_prep.sources.base import ObjectSpec, RawObject
from vsigd.data.acronym import load_mesh


def list_objects(cfg) -> list[ObjectSpec]:
    specs = []
    for i, entry in enumerate(cfg.source.mesh_dirs):
        folder = Path(entry.path)
        if not folder.is_dir():
            raise FileNotFoundError(f"source.mesh_dirs[{i}].path: folder {folder} not found")
        files = sorted(folder.glob(entry.pattern))
        if not files:
            raise FileNotFoundError(f"source.mesh_dirs[{i}]: no file in {folder} matches "
                                    f"pattern {entry.pattern!r}")
        for path in files[entry.skip:][: entry.limit]:
            category = entry.category or path.stem
            object_id = f"{entry.category}_{path.stem}" if entry.category else path.stem
            specs.append(ObjectSpec(object_id=object_id, category=category, source="mesh_dir",
                                    source_path=str(path), split=entry.split,
                                    params={"scale": entry.scale, "size": entry.size}))
    return specs


def load(spec: ObjectSpec, cfg) -> RawObject:
    try:
        mesh = load_mesh(spec.source_path)
    except (OSError, ValueError) as e:  # the message names the file
        raise ObjectError(str(e)) from None
    scale = spec.params["scale"]
    if scale is None:  # rescale so that the largest extent is `size` metres
        extent = float(np.max(mesh.extents)) if np.isfinite(mesh.vertices).all() else 0.0
        if not extent > 0:
            raise ObjectError(f"mesh file {spec.source_path} has no finite extent to scale")
        scale = spec.params["size"] / extent
    mesh.apply_scale(scale)
    return RawObject(mesh=mesh, friction=cfg.source.friction)
