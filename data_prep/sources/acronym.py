"""ACRONYM (NVlabs): grasp files ``grasps/<Category>_<id>_<scale>.h5`` with FleX labels and the
watertight ShapeNetSem meshes under ``meshes/<Category>/<id>.obj`` (in file units: the grasp
file's ``object/scale`` turns them into metres), read by vsigd.data.acronym as the simulator
reads them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from data_prep.errors import ObjectError
from data_prep.sources.base import ObjectSpec, RawObject
from vsigd.data.acronym import FLEX_LABELS, load_mesh, read_grasp_file
from vsigd.geometry.transforms import validate_transforms


def list_objects(cfg) -> list[ObjectSpec]:
    root = Path(cfg.source.root)
    grasp_dir = root / "grasps"
    if not grasp_dir.is_dir():
        raise FileNotFoundError(f"source.root: {grasp_dir} not found; the ACRONYM root holds "
                                f"grasps/*.h5 and meshes/<Category>/<id>.obj")
    wanted = set(cfg.source.categories)
    specs = []
    for path in sorted(grasp_dir.glob("*.h5")):
        category, shape_id = _category_and_shape(path.stem)
        if wanted and category not in wanted:
            continue
        specs.append(ObjectSpec(object_id=path.stem, category=category, source="acronym",
                                source_path=str(path), params={"root": str(root)},
                                group=f"{category}_{shape_id}"))
    if not specs:
        raise FileNotFoundError(f"source: no grasp file in {grasp_dir}"
                                + (f" of categories {sorted(wanted)}" if wanted else ""))
    return specs[: cfg.source.limit]


def _category_and_shape(stem: str) -> tuple[str, str]:
    """``<Category>_<ShapeNetSemId>_<scale>`` -> (category, id): the files of one id are one
    object at several scales, and share a split."""
    parts = stem.split("_")
    return parts[0], parts[1] if len(parts) >= 3 else stem


def load(spec: ObjectSpec, cfg) -> RawObject:
    path = spec.source_path
    try:
        grasps = read_grasp_file(path)
    except (OSError, ValueError) as e:  # the message starts with the path
        raise ObjectError(f"cannot read grasp file {e}") from None
    for key, value in ((FLEX_LABELS, grasps.labels), ("object/file", grasps.mesh_file),
                       ("object/scale", grasps.scale), ("object/mass", grasps.mass),
                       ("object/friction", grasps.friction), ("object/com", grasps.com)):
        if value is None:
            raise ObjectError(f"grasp file {path} lacks {key!r}")
    try:
        T = validate_transforms(grasps.transforms, name=f"{path}: grasps/transforms")
    except ValueError as e:
        raise ObjectError(str(e)) from None
    if len(grasps.labels) != len(T):
        raise ObjectError(f"grasp file {path}: {len(T)} transforms but {len(grasps.labels)} "
                          f"labels")
    physics = [grasps.scale, grasps.mass, grasps.friction]
    if not (np.isfinite(physics).all() and np.isfinite(grasps.com).all() and grasps.scale > 0):
        raise ObjectError(f"grasp file {path}: non-finite or non-positive object/scale, mass, "
                          f"friction or com")
    mesh_path = Path(spec.params["root"]) / grasps.mesh_file
    try:
        mesh = load_mesh(mesh_path, grasps.scale)
    except FileNotFoundError:
        raise ObjectError(f"mesh {mesh_path} (object/file of {path}) is missing; download the "
                          f"watertight meshes into {Path(spec.params['root']) / 'meshes'}"
                          ) from None
    except ValueError as e:
        raise ObjectError(str(e)) from None
    return RawObject(mesh=mesh, friction=grasps.friction, mass=grasps.mass, com=grasps.com,
                     T_obj_grasp=T, success=grasps.labels, label_source="flex")
