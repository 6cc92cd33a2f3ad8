"""A dataset of ACRONYM's size on one machine: index and open times, data-loader memory per
worker and throughput, and whether GraspEBM's training steps wait for the data.

    .venv/bin/python benchmarks/bench_large_dataset.py --source data/acronym_subset \\
        --out /tmp/vsigd_9000 --objects 9000

The dataset is made of real shards: the source's objects copied, under new ids, into shards of
``--per-shard`` objects (configs/data/acronym.yaml's 32), until there are ``--objects``
(9,000: about ACRONYM's 8,872 files), each keeping its source's split, record and counts.
A manifest of one slice is then indexed by data_prep's own ``merge_slices`` (the command of
jobs/index_data.sbatch), with and without its sha256 check. The dataset takes about 2.1 MB per
object (19 GB at 9,000) and is deleted at the end unless ``--keep``.

Printed: the time to make the copies (setup, not a figure of the project), to index, to load
the manifest, to list a split and check its shards, to build the training Dataset; then for
0, 1, 2 and 4 loader workers the batches per second of the GraspEBM training loader (the batch
of configs/grasp_ebm.yaml) and each worker's memory (USS: what the worker alone holds) and its
open shard files after the run; the training step alone on synthetic batches and fed by the
loader at 4 workers (benchmarks/bench_training.py's step). On a 2-core machine the loader's
workers and the step share the cores: the last comparison is the one that says whether the
step waits for data.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import sys
import time
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_training import _time_steps, grasp_ebm_step  # noqa: E402

from vsigd.data import manifest as mf  # noqa: E402
from vsigd.data.schema import SCHEMA_VERSION, sha256  # noqa: E402


def make_dataset(source: Path, out: Path, objects: int, per_shard: int) -> float:
    """Copies of the source's objects in ``out``, with a one-slice manifest; seconds taken."""
    start = time.perf_counter()
    manifest = mf.load_manifest(source)
    ids = mf.object_ids(manifest)
    (out / mf.SHARD_DIR).mkdir(parents=True)
    records, shards, handles = {}, {}, {}
    for first in range(0, objects, per_shard):
        name = f"shard_{first // per_shard:05d}.h5"
        with h5py.File(out / mf.SHARD_DIR / name, "w") as dst:
            group = dst.create_group("objects")
            for k in range(first, min(objects, first + per_shard)):
                oid = ids[k % len(ids)]
                rec = manifest["objects"][oid]
                if rec["shard"] not in handles:
                    handles[rec["shard"]] = h5py.File(source / mf.SHARD_DIR / rec["shard"], "r")
                src = handles[rec["shard"]]
                new_id = f"{oid}__{k:05d}"
                src.copy(src["objects"][oid], group, name=new_id)
                records[new_id] = {**rec, "shard": name}
                shards.setdefault(name, []).append(new_id)
    for f in handles.values():
        f.close()
    entries = {name: {"sha256": sha256(out / mf.SHARD_DIR / name),
                      "bytes": (out / mf.SHARD_DIR / name).stat().st_size, "objects": members}
               for name, members in shards.items()}
    slice_doc = {"schema_version": SCHEMA_VERSION, "fingerprint": manifest["fingerprint"],
                 "config": manifest["config"], "slice_index": 0, "num_slices": 1,
                 "complete": True, "objects": records, "shards": entries}
    mf.slice_path(out, 0, 1).parent.mkdir(parents=True)
    mf.slice_path(out, 0, 1).write_text(json.dumps(slice_doc))
    return time.perf_counter() - start


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


def memory_kib(pid: int) -> dict:
    """USS (private memory) and PSS of a process, KiB, from /proc/<pid>/smaps_rollup."""
    fields = {}
    for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()[1:]:
        key, value = line.split(":")
        fields[key] = int(value.split()[0])
    return {"uss": fields["Private_Clean"] + fields["Private_Dirty"], "pss": fields["Pss"]}


def open_shards(pid: int) -> int:
    fds = Path(f"/proc/{pid}/fd")
    count = 0
    for fd in fds.iterdir():
        try:
            count += os.readlink(fd).endswith(".h5")
        except OSError:
            continue
    return count


def loader_run(root: Path, workers: int, batches: int, batch_size: int, num_grasps: int,
               num_points) -> dict:
    """Batches per second of the training loader after a warm-up, and its workers' memory."""
    from vsigd.data.grasp_data import GraspDataModule

    dm = GraspDataModule(str(root), batch_size=batch_size, num_grasps=num_grasps,
                         num_points=num_points, num_workers=workers)
    dm.setup("fit")
    loader = dm.train_dataloader()
    it = iter(loader)
    for _ in range(max(4, 2 * workers)):  # warm-up: workers started, first shards opened
        next(it)
    start = time.perf_counter()
    for _ in range(batches):
        next(it)
    rate = batches / (time.perf_counter() - start)
    pids = [w.pid for w in getattr(it, "_workers", [])] or [os.getpid()]
    memory = [memory_kib(pid) for pid in pids]
    files = [open_shards(pid) for pid in pids]
    opens = dm.train_set.reader.opens if workers == 0 else None
    del it, loader
    return {"workers": workers, "batches_per_s": rate,
            "uss_mib": [m["uss"] / 1024 for m in memory],
            "pss_mib": [m["pss"] / 1024 for m in memory], "open_shards": files,
            "opens_in_process": opens, "items": batches * batch_size}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--source", default="data/acronym_subset", help="a built dataset folder")
    p.add_argument("--out", default="/tmp/vsigd_large_dataset",
                   help="where the large dataset is made (deleted unless --keep)")
    p.add_argument("--objects", type=int, default=9000)
    p.add_argument("--per-shard", type=int, default=32,
                   help="objects per shard (configs/data/acronym.yaml's)")
    p.add_argument("--batches", type=int, default=60, help="batches timed per loader setting")
    p.add_argument("--steps", type=int, default=10, help="training steps timed")
    p.add_argument("--keep", action="store_true")
    args = p.parse_args(argv)
    out, source = Path(args.out), Path(args.source)
    if out.exists():
        raise SystemExit(f"{out} exists: give another --out or remove it")
    import torch
    import yaml

    cfg = yaml.safe_load((Path(__file__).resolve().parents[1] / "configs" / "grasp_ebm.yaml")
                         .read_text())["data"]["init_args"]
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, {os.cpu_count()} CPUs")
    try:
        seconds = make_dataset(source, out, args.objects, args.per_shard)
        size = sum(f.stat().st_size for f in (out / mf.SHARD_DIR).iterdir())
        shards = len(list((out / mf.SHARD_DIR).iterdir()))
        print(f"made {args.objects} objects in {shards} shards, {size / 1e9:.1f} GB, from "
              f"{source} in {seconds:.0f} s (setup)")
        _, t = timed(lambda: mf.merge_slices(out, verify=True))
        print(f"index (data_prep index: merge_slices with every shard's sha256): {t:.1f} s")
        _, t = timed(lambda: mf.merge_slices(out, verify=False))
        print(f"index without the checksums: {t:.2f} s")
        from vsigd.data.grasp_data import GraspDataset
        from vsigd.data.shards import readable_objects

        manifest, t = timed(lambda: mf.load_manifest(out))
        print(f"load manifest.json ({(out / mf.MANIFEST).stat().st_size / 1e6:.1f} MB): "
              f"{t:.2f} s")
        (objects, skipped), t = timed(lambda: readable_objects(out, manifest, "train"))
        print(f"training split: {len(objects)} objects, shards checked (size, HDF5 open) in "
              f"{t:.2f} s, {len(skipped)} left out")
        _, t = timed(lambda: GraspDataset(str(out), "train"))
        print(f"GraspDataset(train) built in {t:.2f} s")

        batch, grasps, points = cfg["batch_size"], cfg["num_grasps"], cfg["num_points"]
        print(f"\ntraining loader: batches of {batch} objects x {grasps} grasps, clouds "
              f"{points}")
        runs = [loader_run(out, w, args.batches, batch, grasps, points) for w in (0, 1, 2, 4)]
        for r in runs:
            extra = (f", {r['opens_in_process']} shard opens for {r['items']} items"
                     if r["opens_in_process"] is not None else "")
            print(f"  {r['workers']} workers: {r['batches_per_s']:.1f} batches/s; per process "
                  f"USS {statistics.median(r['uss_mib']):.0f} MiB, PSS "
                  f"{statistics.median(r['pss_mib']):.0f} MiB, open shard files "
                  f"{max(r['open_shards'])}{extra}")
        step, what = grasp_ebm_step(None)
        synthetic = 1 / _time_steps(step, args.steps, 2)
        step, _ = grasp_ebm_step(str(out), workers=4)
        fed = 1 / _time_steps(step, args.steps, 4)
        print(f"\n{what}: {synthetic:.2f} steps/s on synthetic batches, {fed:.2f} steps/s fed "
              f"by the loader at 4 workers ({fed / synthetic:.0%})")
    finally:
        if not args.keep:
            shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    np.seterr(all="ignore")
    raise SystemExit(main())
