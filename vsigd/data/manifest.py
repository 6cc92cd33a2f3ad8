"""manifest.json: the dataset's index, and the small reader API the training code uses.

Reading::

    from vsigd.data.manifest import load_manifest, object_ids, open_object
    manifest = load_manifest("data/synthetic")
    for oid in object_ids(manifest, split="train"):
        with open_object("data/synthetic", oid, manifest) as obj:
            points = obj["pointcloud/full/points"][()]

A sliced build (``--shard-index i --num-shards n``) writes one partial manifest per slice under
``slices/``; ``merge_slices`` (``python -m data_prep index``) joins them into manifest.json.
"""

from __future__ import annotations

import contextlib
import json
from datetime import datetime, timezone
from pathlib import Path

import h5py

from vsigd.data.schema import SCHEMA_VERSION, sha256
from vsigd.utils.files import write_json_atomic, write_text_atomic

MANIFEST = "manifest.json"
FAILURES = "failures.json"
CONFIG = "config.yaml"
SHARD_DIR = "shards"
SLICE_DIR = "slices"


class ManifestError(ValueError):
    """A dataset folder whose manifest is missing, of another schema, or inconsistent."""


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def slice_path(out: Path, index: int, count: int) -> Path:
    return Path(out) / SLICE_DIR / f"slice_{index:05d}_of_{count:05d}.json"


def read_json(path: Path, what: str) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ManifestError(f"{what} {path} not found") from None
    except (OSError, json.JSONDecodeError) as e:
        raise ManifestError(f"{what} {path} cannot be read ({e}); rebuild it with "
                            f"`python -m data_prep index {Path(path).parent}`") from None


def check_schema(doc: dict, path) -> dict:
    version = doc.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ManifestError(f"{path} has schema_version {version!r}, but this code reads schema "
                            f"version {SCHEMA_VERSION}; rebuild the dataset with this version of "
                            f"data_prep")
    return doc


def load_manifest(dataset_dir) -> dict:
    """The manifest of a built dataset folder, after checking its schema version."""
    path = Path(dataset_dir) / MANIFEST
    if not path.is_file():
        hint = (" (a sliced build: run `python -m data_prep index` on it)"
                if (Path(dataset_dir) / SLICE_DIR).is_dir() else
                " (build it with `python -m data_prep build --out ...`)")
        raise ManifestError(f"no {MANIFEST} in {dataset_dir}{hint}")
    return check_schema(read_json(path, "manifest"), path)


def object_ids(manifest: dict, split: str | None = None, status: str = "ok") -> list[str]:
    """Objects (sorted ids) of one split, or of all splits, with the given status."""
    return sorted(oid for oid, rec in manifest["objects"].items()
                  if rec["status"] == status and (split is None or rec["split"] == split))


def shard_path(dataset_dir, manifest: dict, object_id: str) -> Path:
    rec = manifest["objects"].get(object_id)
    if rec is None:
        raise KeyError(f"object {object_id!r} is not in the manifest of {dataset_dir}")
    if rec["status"] != "ok":
        raise KeyError(f"object {object_id!r} failed to build: {rec['reason']}")
    return Path(dataset_dir) / SHARD_DIR / rec["shard"]


@contextlib.contextmanager
def open_object(dataset_dir, object_id: str, manifest: dict | None = None):
    """Yield the h5py group ``/objects/<object_id>`` (open read-only; closed on exit)."""
    manifest = manifest if manifest is not None else load_manifest(dataset_dir)
    with h5py.File(shard_path(dataset_dir, manifest, object_id), "r") as f:
        yield f["objects"][object_id]


def write_dataset_files(out: Path, manifest: dict) -> None:
    """manifest.json and failures.json, each written atomically."""
    failures = {oid: rec["reason"] for oid, rec in sorted(manifest["objects"].items())
                if rec["status"] != "ok"}
    write_json_atomic(Path(out) / FAILURES, failures)
    write_json_atomic(Path(out) / MANIFEST, manifest)


def write_config(out: Path, config_yaml: str) -> None:
    write_text_atomic(Path(out) / CONFIG, config_yaml)


def merge_slices(out, verify: bool = True) -> dict:
    """Join the slice manifests under ``out/slices`` into ``out/manifest.json``.

    All slices must come from one config and one ``--num-shards``, and all must be present;
    with ``verify`` every shard's sha256 is recomputed and compared.
    """
    out = Path(out)
    paths = sorted((out / SLICE_DIR).glob("slice_*.json"))
    if not paths:
        raise ManifestError(f"no slice manifests in {out / SLICE_DIR}: build first")
    slices = [check_schema(read_json(p, "slice manifest"), p) for p in paths]
    first = slices[0]
    for p, s in zip(paths, slices, strict=True):
        if (s["fingerprint"], s["num_slices"]) != (first["fingerprint"], first["num_slices"]):
            raise ManifestError(f"{p} comes from another build (config fingerprint "
                                f"{s['fingerprint']} / {s['num_slices']} slices vs "
                                f"{first['fingerprint']} / {first['num_slices']} in {paths[0]})")
    found = {s["slice_index"] for s in slices if s.get("complete")}
    missing = sorted(set(range(first["num_slices"])) - found)
    if missing:
        raise ManifestError(f"slices {missing} of {first['num_slices']} have not finished: run "
                            f"`python -m data_prep build ... --shard-index i --num-shards "
                            f"{first['num_slices']}` for them, then index again")
    objects, shards = {}, {}
    for s in slices:
        objects.update(s["objects"])
        shards.update(s["shards"])
    if verify:
        for name, entry in shards.items():
            path = out / SHARD_DIR / name
            if not path.is_file() or sha256(path) != entry["sha256"]:
                raise ManifestError(f"shard {path} is missing or its sha256 does not match its "
                                    f"slice manifest: rerun the build of its slice to rebuild it")
    manifest = {"schema_version": SCHEMA_VERSION, "created": now(), "config": first["config"],
                "fingerprint": first["fingerprint"],
                "objects": dict(sorted(objects.items())), "shards": dict(sorted(shards.items()))}
    write_dataset_files(out, manifest)
    return manifest
