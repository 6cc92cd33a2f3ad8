"""The path past one machine, run for real on this CPU: DDP with two gloo processes, SLURM's
SIGUSR1 requeue, and the array build of jobs/.

DDP runs are subprocesses of ``python -m vsigd fit`` (Lightning's DDP launcher starts the second
rank by running the same command again, which inside pytest would be pytest itself); the probes
they load come from tests/training_probes.py.
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from vsigd.data.distributed import ObjectSampler, object_groups
from vsigd.utils.runs import metrics_files, read_metrics

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "tests" / "configs"
DDP = ["trainer.strategy=ddp", "trainer.devices=2"]


def fit(run_dir: Path, config: str, *overrides: str, env: dict | None = None,
        callbacks: list[dict] | None = None, background: bool = False):
    """``python -m vsigd fit`` on a tests/configs stage in a subprocess, one torch thread per
    process; ``callbacks`` (probes among them) replace the config's."""
    args = [sys.executable, "-m", "vsigd", "fit", "--config", str(CONFIGS / config)]
    if callbacks is not None:
        extra = run_dir.parent / f"{run_dir.name}_callbacks.yaml"
        extra.write_text(yaml.safe_dump({"trainer": {"callbacks": callbacks}}))
        args += ["--config", str(extra)]
    args += [f"run_dir={run_dir}", *overrides]
    environment = {**os.environ, "OMP_NUM_THREADS": "1",
                   "PYTHONPATH": os.pathsep.join([str(REPO / "tests"), str(REPO)]), **(env or {})}
    if background:
        return subprocess.Popen(args, cwd=REPO, env=environment, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    out = subprocess.run(args, cwd=REPO, env=environment, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out.stdout + out.stderr


def global_step(path: Path) -> int:
    return int(torch.load(path, map_location="cpu", weights_only=False)["global_step"])


# --- the sampler that deals objects to ranks ---------------------------------------------------

class _Items(torch.utils.data.Dataset):
    """An ObjectItems stand-in: item i shows object i % len(objects)."""

    def __init__(self, names, repeats):
        self.objects, self.repeats = [(n, "shard") for n in names], repeats

    def __len__(self):
        return len(self.objects) * self.repeats

    def __getitem__(self, i):
        return self.objects[i % len(self.objects)][0]


def test_ranks_take_disjoint_objects_every_epoch():
    data = _Items([f"o{k}" for k in range(9)], repeats=3)
    seen = []
    for epoch in range(3):
        per_rank = []
        for rank in range(2):
            sampler = ObjectSampler(data, num_replicas=2, rank=rank, seed=0)
            sampler.set_epoch(epoch)
            items = list(sampler)
            assert len(items) == len(sampler) == 4 * 3  # 9 objects: one left out this epoch
            per_rank.append({data[i] for i in items})
            assert all(sum(data[i] == o for i in items) == 3 for o in per_rank[-1])  # repeats
        assert not per_rank[0] & per_rank[1] and len(per_rank[0] | per_rank[1]) == 8
        seen.append(per_rank[0])
    assert seen[0] != seen[1] or seen[1] != seen[2]  # reshuffled by epoch


def test_object_groups_of_joined_datasets():
    joined = torch.utils.data.ConcatDataset([_Items(["a", "b"], 2), _Items(["c"], 3)])
    groups = object_groups(joined)
    assert [sorted(joined[i] for i in g) for g in groups] == [["a", "a"], ["b", "b"],
                                                              ["c", "c", "c"]]


def test_more_ranks_than_objects_is_a_clear_error():
    with pytest.raises(ValueError, match="3 training objects cannot be split across 4"):
        ObjectSampler(_Items(["a", "b", "c"], 1), num_replicas=4, rank=0)


# --- each stage on two processes -----------------------------------------------------------------

def test_shape_vae_on_two_processes_matches_one(tiny_dataset, tmp_path):
    """Same seed, same global batch (4 = 2 ranks x 2): each epoch's validation loss within 2% of
    one process's (measured 0.3%; two seeds on one process differ by 3-17%), the ranks on
    disjoint objects every epoch, one checkpoint written, and it resumes on one process and on
    two."""
    common = [f"data.init_args.root={tiny_dataset}", "data.init_args.repeats=8",
              "trainer.max_epochs=3"]
    one, two = tmp_path / "one", tmp_path / "two"
    fit(one, "shape_vae_tiny.yaml", *common, "data.init_args.batch_size=4", callbacks=[])
    probe = {"class_path": "training_probes.RecordObjects", "init_args": {"out": str(tmp_path)}}
    fit(two, "shape_vae_tiny.yaml", *common, "data.init_args.batch_size=2", *DDP,
        callbacks=[probe])

    def val_losses(run):
        return np.array([r["val/loss"] for r in read_metrics(run) if "val/loss" in r])

    assert len(val_losses(two)) == 3
    np.testing.assert_allclose(val_losses(two), val_losses(one), rtol=0.02)

    ranks = [json.loads((tmp_path / f"objects_rank{r}.json").read_text()) for r in (0, 1)]
    for epoch in ("0", "1", "2"):
        a, b = set(ranks[0][epoch]), set(ranks[1][epoch])
        assert a and b and not a & b, (epoch, a, b)
        assert len(ranks[0][epoch]) == len(ranks[1][epoch]) == 32  # 4 objects x 8 repeats

    checkpoints = sorted(p.name for p in (two / "checkpoints").iterdir())
    assert checkpoints[-1] == "last.ckpt" and len(checkpoints) == 2  # last + best, once
    step = global_step(two / "checkpoints" / "last.ckpt")
    assert step == 3 * 16  # 64 items per epoch / (2 ranks x 2)

    log = fit(two, "shape_vae_tiny.yaml", *common, "data.init_args.batch_size=4",
              "trainer.max_epochs=4", callbacks=[])  # on one process
    assert "resuming from" in log
    step_one = global_step(two / "checkpoints" / "last.ckpt")
    assert step_one == step + 16
    log = fit(two, "shape_vae_tiny.yaml", *common, "data.init_args.batch_size=2", *DDP,
              "trainer.max_epochs=5", callbacks=[])  # and on two again
    assert "resuming from" in log and global_step(two / "checkpoints" / "last.ckpt") == (
        step_one + 16)
    assert (two / "COMPLETED").is_file()


def test_grasp_ebm_on_two_processes_validates_in_simulation_once(tiny_dataset,
                                                                tiny_shape_vae_ckpt, tmp_path):
    run = tmp_path / "run"
    validation = {"class_path": "vsigd.callbacks.grasp_validation.GraspValidationCallback",
                  "init_args": {"every_n_epochs": 1, "num_objects": 1, "num_grasps": 4,
                                "num_points": 128, "workers": 1, "render": 1}}
    log = fit(run, "grasp_ebm_tiny.yaml", f"data.init_args.root={tiny_dataset}",
              f"model.init_args.shape_ckpt={tiny_shape_vae_ckpt}", "trainer.max_epochs=2", *DDP,
              callbacks=[validation])
    # rank zero alone simulates, once per validation (the sanity check skipped)
    assert log.count("simulated grasps:") == 2 and "[rank 1]" not in log
    assert log.count("[rank 0] epoch 0 simulated grasps") == 1
    rows = read_metrics(run)
    assert sum("val/sr" in r for r in rows) == 2 and sum("val/dsm_loss" in r for r in rows) == 2
    assert (run / "checkpoints" / "last.ckpt").is_file() and (run / "COMPLETED").is_file()


def test_gripper_sdf_on_two_processes(tmp_path):
    run = tmp_path / "run"
    fit(run, "gripper_sdf_tiny.yaml", "data.init_args.steps_per_epoch=40", *DDP)
    # steps_per_epoch holds on every rank (each draws a batch per step): not the dataset's
    # length, which Lightning's own DistributedSampler would have made an epoch of
    assert global_step(run / "checkpoints" / "last.ckpt") == 40
    assert any("val/mae_5cm_mm" in r for r in read_metrics(run))


# --- SLURM's requeue ------------------------------------------------------------------------------

FAKE_SCONTROL = """#!/bin/bash
# stands in for SLURM's scontrol: records the requeue, then ends the job as SLURM does
echo "$@" >> "$SCONTROL_LOG"
kill -TERM "$PPID"
"""


def test_sigusr1_saves_requeues_and_the_rerun_carries_on(tmp_path):
    """What jobs/train.sbatch arranges (--signal=SIGUSR1@120 --requeue): the signal mid-epoch
    writes a checkpoint and asks SLURM to requeue the job (here a stand-in `scontrol` that ends
    the process, as SLURM would); the requeued job, the same command, resumes from that step."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "scontrol").write_text(FAKE_SCONTROL)
    (bin_dir / "scontrol").chmod(0o755)
    log = tmp_path / "scontrol.log"
    slurm = {"PATH": f"{bin_dir}{os.pathsep}{os.environ['PATH']}", "SCONTROL_LOG": str(log),
             "SLURM_JOB_ID": "4242", "SLURM_NTASKS": "1", "SLURM_JOB_NAME": "vsigd-train",
             "SLURM_NODELIST": "localhost", "SLURM_PROCID": "0", "SLURM_LOCALID": "0",
             "SLURM_NODEID": "0"}
    run, marker = tmp_path / "run", tmp_path / "started"
    probe = {"class_path": "training_probes.MarkStep",
             "init_args": {"path": str(marker), "step": 30}}
    args = ("gripper_sdf_tiny.yaml", "trainer.max_epochs=2", "data.init_args.steps_per_epoch=100")
    process = fit(run, *args, env=slurm, callbacks=[probe], background=True)
    deadline = time.monotonic() + 120
    while not marker.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert marker.exists(), process.communicate()[0][-3000:]
    process.send_signal(signal.SIGUSR1)
    output = process.communicate(timeout=120)[0]
    assert log.read_text().split() == ["requeue", "4242"], output[-3000:]
    saved = list(run.glob("hpc_ckpt_*.ckpt"))
    assert len(saved) == 1 and not (run / "COMPLETED").exists()
    step = global_step(saved[0])
    assert 30 <= step < 100  # mid-epoch: an epoch is 100 steps

    output = fit(run, *args, env=slurm, callbacks=[probe])
    assert f"resuming from {saved[0]}" in output
    first, second = ([float(r["step"]) for r in csv.DictReader(open(path))]
                     for path in metrics_files(run))
    assert max(first) < step < min(second) <= step + 10  # logged every 10 steps, from the step
    assert global_step(run / "checkpoints" / "last.ckpt") == 200  # 2 epochs, none repeated
    assert (run / "COMPLETED").is_file()


def test_a_run_dir_of_another_stage_or_network_is_named_not_resumed(tiny_shape_vae_ckpt,
                                                                  tmp_path):
    from vsigd.cli import main

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(tiny_shape_vae_ckpt, run / "checkpoints" / "last.ckpt")
    (run / "COMPLETED").write_text("{}")
    config = ["fit", "--config", str(CONFIGS / "gripper_sdf_tiny.yaml"), f"run_dir={run}",
              "data.init_args.steps_per_epoch=5"]
    with pytest.raises(ValueError, match=r"is a 'shape_vae' checkpoint, but this config trains "
                                         r"'gripper_sdf': give this run its own run_dir"):
        main(config)
    assert (run / "COMPLETED").is_file()  # the refused rerun left the finished run as it was
    shutil.rmtree(run)
    assert main(config) == 0
    with pytest.raises(ValueError, match=r"holds the network GripperSDFNet\(hidden=64, "
                                         r"layers=3, margin=0.05\), but this config builds "
                                         r"GripperSDFNet\(hidden=32, layers=3, margin=0.05\)"):
        main([*config, "model.init_args.net.init_args.hidden=32"])


def test_the_rerun_resumes_from_the_checkpoint_further_on(tmp_path):
    from vsigd.lightning_cli import resume_checkpoint

    (tmp_path / "checkpoints").mkdir()
    torch.save({"global_step": 120}, tmp_path / "hpc_ckpt_1.ckpt")
    torch.save({"global_step": 100}, tmp_path / "checkpoints" / "last.ckpt")  # newer, earlier
    assert resume_checkpoint(tmp_path) == tmp_path / "hpc_ckpt_1.ckpt"
    torch.save({"global_step": 200}, tmp_path / "checkpoints" / "last.ckpt")
    os.utime(tmp_path / "checkpoints" / "last.ckpt", (0, 0))  # older by its time, further on
    assert resume_checkpoint(tmp_path) == tmp_path / "checkpoints" / "last.ckpt"
    empty = tmp_path / "new_run"
    empty.mkdir()
    assert resume_checkpoint(empty) is None


# --- the array build -----------------------------------------------------------------------------

def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_array_build_equals_one_process_byte_for_byte(tiny_dataset, tmp_path):
    """jobs/build_data.sbatch's slices as separate processes (SLURM_ARRAY_TASK_ID set, as the
    array would), then jobs/index_data.sbatch's command: the same shards, byte for byte, and
    the same manifest as the one-process build (timings aside)."""
    out = tmp_path / "sliced"
    env = {**os.environ, "OUT": str(out), "CONFIG": "configs/data/tiny.yaml",
           "PYTHON": sys.executable, "SLURM_SUBMIT_DIR": str(REPO),
           "SLURM_ARRAY_TASK_COUNT": "2", "SLURM_CPUS_PER_TASK": "1"}
    tasks = [subprocess.Popen(["bash", "jobs/build_data.sbatch"], cwd=REPO,
                              env={**env, "SLURM_ARRAY_TASK_ID": str(i)},
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for i in range(2)]
    for task in tasks:
        output = task.communicate(timeout=300)[0]
        assert task.returncode == 0, output[-3000:]
    index = subprocess.run(["bash", "jobs/index_data.sbatch"], cwd=REPO, env=env,
                           capture_output=True, text=True, timeout=300)
    assert index.returncode == 0, index.stdout + index.stderr
    single = sorted((tiny_dataset / "shards").glob("*.h5"))
    sliced = sorted((out / "shards").glob("*.h5"))
    assert [p.name for p in sliced] == [p.name for p in single] and len(single) > 1
    assert [_sha(p) for p in sliced] == [_sha(p) for p in single]

    def comparable(path):
        manifest = json.loads(path.read_text())
        for record in manifest["objects"].values():
            record.pop("seconds", None)
            record.pop("total_seconds", None)
        manifest.pop("created")
        return manifest

    assert comparable(out / "manifest.json") == comparable(tiny_dataset / "manifest.json")


# --- a large dataset: files opened once -----------------------------------------------------------

def test_a_dataset_opens_each_shard_once_however_many_items(tiny_dataset):
    """No per-item re-opens (benchmarks/bench_large_dataset.py measures it at 9,000 objects)."""
    from vsigd.data.shape_data import ShapeSDFDataset

    dataset = ShapeSDFDataset(tiny_dataset, "train", num_points=64, num_queries=32, repeats=20)
    for index in range(len(dataset)):
        dataset[index]
    shards = {shard for _, shard in dataset.objects}
    assert len(dataset) == 160 and dataset.reader.opens == len(shards) == 3
