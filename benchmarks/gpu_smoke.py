"""A smoke run of the whole pipeline on one device: the three trainings, GrOpt sampling and the
simulator, each timed with its peak memory. Small enough for any machine; run it first on a
GPU machine, before any long job.

    .venv/bin/python benchmarks/gpu_smoke.py --device cpu
    python benchmarks/gpu_smoke.py --device cuda [--steps 20] [--data data/tiny]

1. the tiny test dataset (configs/data/tiny.yaml), built by data_prep into a temporary folder
   (or ``--data``, an already built one);
2. GripperSDF, ShapeVAE and GraspEBM fitted for ``--steps`` steps each by the real CLI
   (``python -m vsigd fit``) on the tiny configs of tests/configs, on ``--device``: on cuda in
   the precision jobs/train.sbatch gives each stage, on the CPU in 32-true (Lightning's CPU
   has no 16-mixed);
3. ``--grasps`` grasps with GrOpt for one test object (1024 points), through
   ``GraspGenerator.from_checkpoint(..., device=...)`` at the default sampler schedule, and the
   same grasps in the simulator (``vsigd.sim.GraspSimulator``, one worker).

Peak memory is torch.cuda.max_memory_allocated per step on cuda, and the process's peak
resident memory so far (resource.getrusage's maxrss) on the CPU.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "tests" / "configs"
# jobs/train.sbatch's precision per stage (its header gives the reasons)
GPU_PRECISION = {"gripper_sdf": "32-true", "shape_vae": "16-mixed", "grasp_ebm": "32-true"}


def peak_memory_mb(device: str) -> float:
    if device == "cuda":
        return torch.cuda.max_memory_allocated() / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


class Timer:
    """Times one step and records its peak memory (reset first on cuda)."""

    def __init__(self, device: str, results: dict):
        self.device, self.results = device, results

    def __call__(self, name: str):
        self.name = name
        return self

    def __enter__(self):
        if self.device == "cuda":
            torch.cuda.synchronize()
            torch.cuda.reset_peak_memory_stats()
        self.start = time.perf_counter()

    def __exit__(self, *exc):
        if self.device == "cuda":
            torch.cuda.synchronize()
        self.results[self.name] = {"seconds": time.perf_counter() - self.start,
                                   "peak_mb": peak_memory_mb(self.device)}
        print(f"{self.name}: {self.results[self.name]['seconds']:.1f} s, peak "
              f"{self.results[self.name]['peak_mb']:.0f} MB", flush=True)


def fit(stage: str, run_dir: Path, device: str, steps: int, *overrides: str) -> Path:
    from vsigd.cli import main as vsigd_main

    precision = GPU_PRECISION[stage] if device == "cuda" else "32-true"
    rc = vsigd_main(["fit", "--config", str(CONFIGS / f"{stage}_tiny.yaml"), f"run_dir={run_dir}",
                     f"trainer.accelerator={'gpu' if device == 'cuda' else 'cpu'}",
                     "trainer.devices=1", f"trainer.precision={precision}",
                     f"trainer.max_steps={steps}", "trainer.max_epochs=-1", *overrides])
    if rc:
        raise SystemExit(f"gpu_smoke: fitting {stage} failed (exit {rc})")
    return run_dir / "checkpoints" / "last.ckpt"


def test_object(data: Path):
    """(id, mesh, full cloud, labelled grasps) of the dataset's first test object."""
    import trimesh

    from vsigd.data.shards import ShardReader, load_manifest, split_objects

    object_id, shard = split_objects(load_manifest(data), "test")[0]
    group = ShardReader(data).group(shard, object_id)
    mesh = trimesh.Trimesh(group["mesh/vertices"][()], group["mesh/faces"][()], process=False)
    return (object_id, mesh, group["pointcloud/full/points"][()].astype(np.float64),
            group["grasps/transforms"][()].astype(np.float64))


def run(device: str, steps: int, grasps: int, data: Path | None, work: Path) -> dict:
    from data_prep.cli import main as data_prep_main
    from vsigd.grasping import GraspGenerator
    from vsigd.sampling.langevin import LangevinConfig
    from vsigd.sim import GraspSimulator

    results: dict = {}
    timed = Timer(device, results)
    if data is None:
        data = work / "tiny"
        with timed("data (configs/data/tiny.yaml)"):
            rc = data_prep_main(["build", "--config", str(REPO / "configs/data/tiny.yaml"),
                                 "--out", str(data), "--no-progress"])
        if rc:
            raise SystemExit(f"gpu_smoke: building the tiny dataset failed (exit {rc})")
    root = f"data.init_args.root={data}"
    with timed("fit GripperSDF"):
        sdf_ckpt = fit("gripper_sdf", work / "gripper_sdf", device, steps)
    with timed("fit ShapeVAE"):
        shape_ckpt = fit("shape_vae", work / "shape_vae", device, steps, root,
                         "trainer.callbacks=null")
    with timed("fit GraspEBM"):
        ebm_ckpt = fit("grasp_ebm", work / "grasp_ebm", device, steps, root,
                       f"model.init_args.shape_ckpt={shape_ckpt}")
    object_id, mesh, cloud, labelled = test_object(data)
    # the default schedule (50 energy gradients per grasp), not the tiny config's short one
    generator = GraspGenerator.from_checkpoint(
        ebm_ckpt, gripper_sdf=sdf_ckpt, device=device,
        overrides={"sampler": dataclasses.asdict(LangevinConfig()), "gropt.enabled": True})
    with timed(f"sample {grasps} grasps + GrOpt"):
        T, scores = generator.generate(cloud[:1024], num=grasps)
    if not (np.isfinite(T).all() and np.isfinite(scores).all()):
        raise SystemExit("gpu_smoke: the sampler returned non-finite grasps or scores")
    with timed(f"simulate {grasps} grasps"):
        result = GraspSimulator().evaluate(mesh, T)
    # models of a few steps rarely place a grasp the physics gets to test: the object's own
    # labelled grasps make sure the physics runs too
    with timed(f"simulate {len(labelled)} labelled grasps"):
        reference = GraspSimulator().evaluate(mesh, labelled)
    results.update(object=object_id, success_rate=result.success_rate,
                   reference_success_rate=reference.success_rate)
    print(f"{object_id}: success rate {result.success_rate:.2f} sampled (models of {steps} "
          f"steps: a check that it runs), {reference.success_rate:.2f} labelled; "
          f"{result.counts()}")
    return results


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", choices=["cpu", "cuda"], default="cpu")
    p.add_argument("--steps", type=int, default=5, help="optimiser steps per stage")
    p.add_argument("--grasps", type=int, default=100)
    p.add_argument("--data", type=Path, help="a built dataset (default: build the tiny one)")
    p.add_argument("--workdir", type=Path, help="keep the runs here (default: a temp folder)")
    args = p.parse_args(argv)
    if args.device == "cuda" and not torch.cuda.is_available():
        raise SystemExit("gpu_smoke: --device cuda, but torch sees no CUDA device")
    device_name = torch.cuda.get_device_name() if args.device == "cuda" else "cpu"
    print(f"torch {torch.__version__}, {device_name}, {torch.get_num_threads()} threads, "
          f"python {sys.version.split()[0]}", flush=True)
    start = time.perf_counter()
    if args.workdir is not None:
        args.workdir.mkdir(parents=True, exist_ok=True)
        results = run(args.device, args.steps, args.grasps, args.data, args.workdir)
    else:
        with tempfile.TemporaryDirectory(prefix="gpu_smoke_") as work:
            results = run(args.device, args.steps, args.grasps, args.data, Path(work))
    results["total_s"] = time.perf_counter() - start
    print(f"total: {results['total_s']:.1f} s")
    return results


if __name__ == "__main__":
    main()
