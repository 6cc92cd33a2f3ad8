"""``python -m data_prep inspect OUT``: validate every shard and report each split."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import h5py
import numpy as np

from vsigd.data import manifest as mf
from vsigd.data.schema import SPARSE_SIZES, sha256, validate_object


def _object_stats(group) -> dict:
    vertices = group["mesh/vertices"][()]
    partial = group["pointcloud/partial/points"].shape
    return {"grasps": group["grasps/success"].shape[0],
            "successes": int(group["grasps/success"][()].sum()),
            "full": group["pointcloud/full/points"].shape[0], "views": partial[0],
            "view_points": partial[1], "sdf": group["sdf/values"].shape[0],
            "extent": float(np.ptp(vertices, axis=0).max())}


def inspect_dataset(dataset_dir) -> tuple[list[str], dict[str, list[dict]]]:
    """(problems, {split: [per-object stats]}); no problems means every shard is valid."""
    dataset_dir = Path(dataset_dir)
    manifest = mf.load_manifest(dataset_dir)
    sizes = manifest["config"].get("pointcloud", {}).get("sparse_sizes", SPARSE_SIZES)
    problems, stats = [], defaultdict(list)
    listed = {}
    for name, entry in manifest["shards"].items():
        path = dataset_dir / mf.SHARD_DIR / name
        if not path.is_file():
            problems.append(f"{name}: file missing")
            continue
        if sha256(path) != entry["sha256"]:
            problems.append(f"{name}: sha256 does not match the manifest (damaged or replaced)")
            continue
        try:
            with h5py.File(path, "r") as f:
                for oid in entry["objects"]:
                    listed[oid] = name
                    if oid not in f.get("objects", {}):
                        problems.append(f"{name}/{oid}: group missing")
                        continue
                    bad = validate_object(f["objects"][oid], sizes)
                    problems += [f"{name}/{oid}: {p}" for p in bad]
                    if not bad:
                        rec = manifest["objects"][oid]
                        stats[rec["split"]].append({"category": rec["category"],
                                                    **_object_stats(f["objects"][oid])})
        except OSError as e:
            problems.append(f"{name}: cannot be read ({e})")
    for oid, rec in manifest["objects"].items():
        if rec["status"] == "ok" and listed.get(oid) != rec["shard"]:
            problems.append(f"{oid}: manifest says shard {rec['shard']}, which does not list it")
        if rec["status"] != "ok":
            stats.setdefault(rec["split"], [])
    return problems, dict(stats)


def _span(values) -> str:
    lo, hi = min(values), max(values)
    return f"{lo}" if lo == hi else f"{lo}-{hi}"


def report(dataset_dir) -> tuple[str, bool]:
    """The printed report, and whether the dataset is valid."""
    manifest = mf.load_manifest(dataset_dir)
    problems, stats = inspect_dataset(dataset_dir)
    failed = defaultdict(int)
    for rec in manifest["objects"].values():
        if rec["status"] != "ok":
            failed[rec["split"]] += 1
    total_bytes = sum(e["bytes"] for e in manifest["shards"].values())
    lines = [f"{dataset_dir}: schema {manifest['schema_version']}, {len(manifest['objects'])} "
             f"objects, {len(manifest['shards'])} shards, {total_bytes / 1e6:.1f} MB"]
    for split in ("train", "val", "test"):
        objs = stats.get(split)
        if objs is None:
            continue
        line = f"  {split:5s}: {len(objs)} objects ok, {failed[split]} failed"
        if objs:
            cats = sorted({o["category"] for o in objs})
            grasps = sum(o["grasps"] for o in objs)
            succ = sum(o["successes"] for o in objs)
            ext = [o["extent"] * 100 for o in objs]
            line += (f"; {len(cats)} categories ({', '.join(cats[:8])}"
                     f"{', ...' if len(cats) > 8 else ''}); {grasps} grasps, success rate "
                     f"{succ / max(grasps, 1):.1%}; points: full {_span([o['full'] for o in objs])}"
                     f", partial {_span([o['views'] for o in objs])} x "
                     f"{_span([o['view_points'] for o in objs])}, sdf "
                     f"{_span([o['sdf'] for o in objs])}; size {min(ext):.1f}-{max(ext):.1f} cm "
                     f"(median {np.median(ext):.1f})")
        lines.append(line)
    if problems:
        lines.append(f"INVALID: {len(problems)} problem(s)")
        lines += [f"  {p}" for p in problems[:50]]
        if len(problems) > 50:
            lines.append(f"  ... and {len(problems) - 50} more")
    else:
        lines.append("valid: every shard matches its checksum and the schema")
    return "\n".join(lines), not problems
