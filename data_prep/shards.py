"""Writing HDF5 shards: object groups in the schema of vsigd.data.schema (docs/data_format.md)."""

from __future__ import annotations

import h5py

from vsigd.data.schema import CREATED_BY, SCHEMA_VERSION


def init_file(f: h5py.File) -> h5py.Group:
    f.attrs["schema_version"] = SCHEMA_VERSION
    f.attrs["created_by"] = CREATED_BY
    return f.require_group("objects")


def write_object(objects: h5py.Group, data) -> None:
    """Write one object's group ``/objects/<id>`` from a pipeline.ObjectData."""
    group = objects.create_group(data.spec.object_id)
    group.attrs["category"] = data.spec.category
    group.attrs["source"] = data.spec.source
    group.attrs["source_path"] = data.spec.source_path
    for name, array in data.arrays.items():
        group.create_dataset(name, data=array, track_times=False)
    group["grasps"].attrs["label_source"] = data.label_source
