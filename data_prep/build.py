"""``python -m data_prep build``: objects into shards, resumable, in parallel, sliceable.

Objects are taken in the source's fixed order and cut into shards of
``shards.objects_per_shard``; shard j belongs to slice ``j % num_shards``. Each finished object
is first written (atomically) to ``staging/<object_id>.h5`` -- or ``.failed.json`` with its
reason -- so a killed build loses at most the objects in flight. When all objects of a shard are
staged, the shard is written to a temporary file and renamed, its sha256 goes into the slice's
manifest (``slices/``), and its staging files are removed. A rerun keeps every shard whose file
matches its recorded sha256, reuses staged objects, and rebuilds the rest. The whole dataset
folder is tied to one config (its fingerprint): a different config needs another ``--out``.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import h5py
from omegaconf import OmegaConf
from tqdm import tqdm

from data_prep.config import ConfigError, fingerprint, to_container
from data_prep.errors import ObjectError
from data_prep.pipeline import StageTimer, build_object
from data_prep.shards import init_file, write_object
from data_prep.sources import ObjectSpec, list_objects
from data_prep.splits import assign_splits
from vsigd.data import manifest as mf
from vsigd.data.schema import sha256
from vsigd.utils.files import atomic_path, write_json_atomic

STAGING_DIR = "staging"
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


class BuildError(RuntimeError):
    """The build cannot go on (a failed object under --strict, an output of another config)."""


@dataclass
class BuildOptions:
    workers: int = 1  # processes on this machine
    shard_index: int = 0  # this slice ...
    num_shards: int = 1  # ... of that many (a SLURM array task each)
    strict: bool = False  # a failed object fails the run
    progress: bool = True


def shard_name(j: int) -> str:
    return f"shard_{j:05d}.h5"


def _staged_h5(out: Path, oid: str) -> Path:
    return out / STAGING_DIR / f"{oid}.h5"


def _staged_failure(out: Path, oid: str) -> Path:
    return out / STAGING_DIR / f"{oid}.failed.json"


# --- one object (runs in a worker process) -----------------------------------------------------

_WORKER_CFG = None


def _init_worker(cfg_container: dict):
    global _WORKER_CFG
    _WORKER_CFG = OmegaConf.create(cfg_container)


def _run_object(task: tuple[ObjectSpec, str, str]) -> dict:
    """Build one object and stage it; returns its (partial) manifest record."""
    spec, out, fp = task
    out, timer = Path(out), StageTimer()
    start = time.perf_counter()
    base = {"category": spec.category, "source": spec.source, "source_path": spec.source_path}
    try:
        data = build_object(spec, _WORKER_CFG, timer)
    except Exception as e:  # noqa: BLE001 -- every object failure is recorded, none stops the rest
        if isinstance(e, ObjectError):
            reason = str(e)
        else:
            reason = f"unexpected {type(e).__name__}: {e}"
            traceback.print_exc(file=sys.stderr)
        record = {**base, "status": "failed", "reason": reason, "counts": None,
                  "seconds": timer.seconds, "total_seconds": time.perf_counter() - start}
        write_json_atomic(_staged_failure(out, spec.object_id), {"fingerprint": fp, **record})
        return record
    record = {**base, "status": "ok", "reason": None, "counts": data.counts,
              "seconds": timer.seconds, "notes": data.notes}
    record["total_seconds"] = time.perf_counter() - start
    with atomic_path(_staged_h5(out, spec.object_id)) as tmp:
        with h5py.File(tmp, "w") as f:
            write_object(init_file(f), data)
            f.attrs["fingerprint"] = fp
            f.attrs["record"] = json.dumps(record)
    return record


def _read_staged(out: Path, oid: str, fp: str) -> dict | None:
    """The record of an object staged by an earlier run of this config, if any."""
    failed = _staged_failure(out, oid)
    if failed.is_file():
        with contextlib.suppress(OSError, json.JSONDecodeError):
            doc = json.loads(failed.read_text())
            if doc.pop("fingerprint", None) == fp:
                return doc
    path = _staged_h5(out, oid)
    if path.is_file():
        with contextlib.suppress(OSError, KeyError, json.JSONDecodeError):
            with h5py.File(path, "r") as f:
                if f.attrs["fingerprint"] == fp and oid in f["objects"]:
                    return json.loads(f.attrs["record"])
    return None


# --- shards -------------------------------------------------------------------------------------

def _assemble_shard(out: Path, j: int, specs: list[ObjectSpec], records: dict) -> dict:
    """Write shard j from its staged objects; returns its manifest entry."""
    path = out / mf.SHARD_DIR / shard_name(j)
    ok = [s.object_id for s in specs if records[s.object_id]["status"] == "ok"]
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            objects = init_file(f)
            for oid in ok:
                with h5py.File(_staged_h5(out, oid), "r") as src:
                    src.copy(src["objects"][oid], objects, name=oid)
    return {"sha256": sha256(path), "bytes": path.stat().st_size, "objects": ok}


def _remove_temporaries(out: Path, shard_ids, specs) -> None:
    """Leftovers of a killed run (hidden ``.name.*.tmp`` files) for this slice's files only."""
    names = [shard_name(j) for j in shard_ids]
    for name in names:
        for tmp in (out / mf.SHARD_DIR).glob(f".{name}.*.tmp"):
            tmp.unlink(missing_ok=True)
    for s in specs:
        for tmp in (out / STAGING_DIR).glob(f".{s.object_id}.*.tmp"):
            tmp.unlink(missing_ok=True)


def _check_output(out: Path, fp: str, num_slices: int) -> None:
    docs = list((out / mf.SLICE_DIR).glob("slice_*.json"))
    if (out / mf.MANIFEST).is_file():
        docs.append(out / mf.MANIFEST)
    for path in docs:
        with contextlib.suppress(OSError, json.JSONDecodeError):
            doc = json.loads(path.read_text())
            if doc.get("fingerprint") != fp:
                raise BuildError(f"{out} holds a build of another config ({path} has "
                                 f"fingerprint {doc.get('fingerprint')}, this config "
                                 f"{fp}): build into a new --out, or delete {out}")
            if "num_slices" in doc and doc["num_slices"] != num_slices:
                raise BuildError(f"{out} was built in {doc['num_slices']} slices ({path}); "
                                 f"use the same --num-shards, or a new --out")


@contextlib.contextmanager
def _single_threaded_children(workers: int):
    """Worker processes inherit one BLAS / OpenMP thread each: N workers use N cores."""
    saved = {k: os.environ.get(k) for k in THREAD_VARS}
    if workers > 1:
        os.environ.update({k: "1" for k in THREAD_VARS})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _results(tasks, cfg_container: dict, workers: int):
    if workers <= 1:
        _init_worker(cfg_container)
        for task in tasks:
            yield task[0], _run_object(task)
        return
    ctx = multiprocessing.get_context("spawn")  # no fork of h5py / pybullet state
    with _single_threaded_children(workers), ctx.Pool(workers, _init_worker,
                                                      (cfg_container,)) as pool:
        by_id = {t[0].object_id: t[0] for t in tasks}
        for oid, record in pool.imap_unordered(_run_pair, tasks):
            yield by_id[oid], record
        pool.close()  # let the workers exit on their own (terminate leaks their semaphores)
        pool.join()


def _run_pair(task):
    return task[0].object_id, _run_object(task)


def _needs_simulator(cfg) -> bool:
    return cfg.source.kind != "acronym" and cfg.grasps.num_candidates > 0


# --- the build ----------------------------------------------------------------------------------

def _slice_doc(slice_file: Path, cfg, fp: str, opts: BuildOptions) -> dict:
    """This slice's manifest: the earlier run's (same config) or a new one."""
    doc = {"schema_version": mf.SCHEMA_VERSION, "fingerprint": fp, "config": to_container(cfg),
           "slice_index": opts.shard_index, "num_slices": opts.num_shards, "complete": False,
           "objects": {}, "shards": {}}
    with contextlib.suppress(mf.ManifestError):
        old = mf.read_json(slice_file, "slice manifest") if slice_file.is_file() else None
        if old and old.get("fingerprint") == fp:
            doc["objects"], doc["shards"] = old["objects"], old["shards"]
    return doc


def _plan(out: Path, doc: dict, groups, mine, fp: str):
    """Which of this slice's shards need work: drops the records of shards whose file is
    missing or fails its checksum, and picks up objects staged by an earlier run. Returns
    ({object_id: staged record}, {shard index: object ids still to build})."""
    records: dict[str, dict] = {}
    pending: dict[int, set[str]] = {}
    for j in mine:
        name, entry = shard_name(j), doc["shards"].get(shard_name(j))
        path = out / mf.SHARD_DIR / name
        if entry and path.is_file() and sha256(path) == entry["sha256"]:
            continue  # a finished shard: its records are in the slice manifest already
        doc["shards"].pop(name, None)
        pending[j] = set()
        for s in groups[j]:
            doc["objects"].pop(s.object_id, None)
            staged = _read_staged(out, s.object_id, fp)
            if staged is None:
                pending[j].add(s.object_id)
            else:
                records[s.object_id] = staged
    return records, pending


def build(cfg, out, options: BuildOptions | None = None) -> dict:
    """Build this slice's shards into ``out``; returns the slice manifest. A build of one slice
    also writes manifest.json (otherwise ``merge_slices`` does, once every slice is done)."""
    opts = options or BuildOptions()
    if not 0 <= opts.shard_index < opts.num_shards:
        raise BuildError(f"--shard-index {opts.shard_index} must be in [0, --num-shards "
                         f"{opts.num_shards})")
    out = Path(out)
    fp = fingerprint(cfg)
    _check_output(out, fp, opts.num_shards)
    if _needs_simulator(cfg):
        try:
            from vsigd.sim import GraspSimulator  # noqa: F401
        except ImportError as e:
            raise BuildError(f"the {cfg.source.kind} source labels its grasps with "
                             f"vsigd.sim.GraspSimulator, which cannot be imported: {e}") from e
    specs = list_objects(cfg)
    splits = assign_splits(specs, cfg)
    K = cfg.shards.objects_per_shard
    groups = [specs[i:i + K] for i in range(0, len(specs), K)]
    mine = [j for j in range(len(groups)) if j % opts.num_shards == opts.shard_index]
    my_specs = [s for j in mine for s in groups[j]]
    for d in (mf.SHARD_DIR, STAGING_DIR, mf.SLICE_DIR):
        (out / d).mkdir(parents=True, exist_ok=True)
    mf.write_config(out, OmegaConf.to_yaml(cfg))
    _remove_temporaries(out, mine, my_specs)

    slice_file = mf.slice_path(out, opts.shard_index, opts.num_shards)
    doc = _slice_doc(slice_file, cfg, fp, opts)
    records, pending = _plan(out, doc, groups, mine, fp)
    shard_of = {s.object_id: j for j in pending for s in groups[j]}

    def finish_shard(j: int):
        entry = _assemble_shard(out, j, groups[j], records)
        doc["shards"][shard_name(j)] = entry
        for s in groups[j]:
            rec = records[s.object_id]
            doc["objects"][s.object_id] = {
                "shard": shard_name(j) if rec["status"] == "ok" else None,
                "split": splits[s.object_id], **rec}
        write_json_atomic(slice_file, doc)
        for s in groups[j]:
            _staged_h5(out, s.object_id).unlink(missing_ok=True)
            _staged_failure(out, s.object_id).unlink(missing_ok=True)

    for j in [j for j, ids in pending.items() if not ids]:  # staged in full by an earlier run
        finish_shard(j)
    tasks = [(s, str(out), fp) for j in sorted(pending) for s in groups[j]
             if s.object_id in pending[j]]
    start = time.perf_counter()
    bar = tqdm(total=len(my_specs), initial=len(my_specs) - len(tasks), unit="obj",
               desc=f"build {out.name}", disable=not opts.progress, dynamic_ncols=True)
    with bar:
        for spec, record in _results(tasks, to_container(cfg), opts.workers):
            records[spec.object_id] = record
            bar.update(1)
            if record["status"] != "ok":
                bar.write(f"failed {spec.object_id}: {record['reason']}")
                if opts.strict:
                    raise BuildError(f"object {spec.object_id} failed under --strict: "
                                     f"{record['reason']}")
            j = shard_of[spec.object_id]
            pending[j].discard(spec.object_id)
            if not pending[j]:
                finish_shard(j)
    doc["complete"] = True
    write_json_atomic(slice_file, doc)
    if opts.num_shards == 1:
        mf.merge_slices(out, verify=False)  # checksums were just computed
    doc["_built_now"] = len(tasks)
    doc["_wall_seconds"] = time.perf_counter() - start
    return doc


def summary(doc: dict) -> str:
    """The end-of-build report: counts, grasps, timings and every failure."""
    recs = doc["objects"]
    ok = [r for r in recs.values() if r["status"] == "ok"]
    failed = {oid: r["reason"] for oid, r in sorted(recs.items()) if r["status"] != "ok"}
    grasps = sum(r["counts"]["grasps"] for r in ok)
    successes = sum(r["counts"]["successes"] for r in ok)
    lines = [f"slice {doc['slice_index']} of {doc['num_slices']}: {len(ok)} objects ok, "
             f"{len(failed)} failed, {len(doc['shards'])} shards; {grasps} grasps, "
             f"success rate {successes / max(grasps, 1):.1%}"]
    if doc.get("_built_now"):
        lines.append(f"built {doc['_built_now']} objects in {doc['_wall_seconds']:.1f} s")
    stages: dict[str, float] = {}
    for r in ok:
        for k, v in r["seconds"].items():
            stages[k] = stages.get(k, 0.0) + v
    if ok:
        lines.append("mean seconds per object: " + ", ".join(
            f"{k} {v / len(ok):.2f}" for k, v in stages.items()))
    for oid, reason in failed.items():
        lines.append(f"  FAILED {oid}: {reason}")
    return "\n".join(lines)


__all__ = ["BuildError", "BuildOptions", "ConfigError", "build", "summary"]
