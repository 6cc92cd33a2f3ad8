"""Training speed of the stage-2 models: optimiser steps per second of GraspEBM (the DSM loss
with its double backward, the frozen ShapeVAE encoding included) and of GripperSDF, at the
batch shapes and network sizes of configs/grasp_ebm.yaml and configs/gripper_sdf.yaml.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_training.py
    .venv/bin/python benchmarks/bench_training.py --stage grasp_ebm --data data/demo
    .venv/bin/python benchmarks/bench_training.py --stage grasp_ebm --precision bf16-mixed

Without --data, GraspEBM batches are synthetic (random clouds and poses of the configured
sizes): the time per step does not depend on what the data holds. The networks are untrained;
each figure is the median step time over --steps steps after --warmup steps. ``--precision
bf16-mixed`` runs the forward passes under bfloat16 autocast, as Lightning's
``trainer.precision=bf16-mixed`` does on a CPU.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch
import yaml

REPO = Path(__file__).resolve().parents[1]


def _config(name):
    return yaml.safe_load((REPO / "configs" / name).read_text())


def _time_steps(step, steps: int, warmup: int) -> float:
    for _ in range(warmup):
        step()
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def grasp_ebm_step(data_root: str | None, autocast: bool = False, workers: int = 0):
    from vsigd.geometry import se3
    from vsigd.nets.grasp_energy import GraspEnergyNet
    from vsigd.tasks.grasp_ebm import GraspEBMTask

    cfg = _config("grasp_ebm.yaml")
    ebm, data = cfg["model"]["init_args"], cfg["data"]["init_args"]
    shape = _config("shape_vae.yaml")["model"]["init_args"]["net"]
    kwargs = {k: ebm[k] for k in ("sigma_min", "sigma_max", "num_levels", "translation_scale",
                                  "weighting")}
    task = GraspEBMTask(GraspEnergyNet(**ebm["net"]["init_args"]), shape_config=shape,
                        lr=ebm["lr"], **kwargs)
    task.train()
    optimizer = torch.optim.AdamW([p for p in task.parameters() if p.requires_grad], ebm["lr"])
    B, G = data["batch_size"], data["num_grasps"]
    points = max(data["num_points"]) if isinstance(data["num_points"], list) else data["num_points"]
    if data_root:
        from vsigd.data.grasp_data import GraspDataModule

        dm = GraspDataModule(data_root, batch_size=B, num_grasps=G,
                             num_points=data["num_points"], repeats=1000, num_workers=workers)
        dm.setup("fit")
        batches = iter(dm.train_dataloader())
        make = lambda: next(batches)  # noqa: E731
    else:
        def make():
            R = se3.random_rotations(B * G).view(B, G, 3, 3)
            t = torch.randn(B, G, 3) * 0.1
            return {"points": torch.rand(B, points, 3) * 1.6 - 0.8,
                    "T_ctr_grasp": se3.from_rotation_translation(R, t),
                    "scale": torch.full((B,), 0.1)}

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            out = task._loss(make())
        optimizer.zero_grad()
        out["loss"].backward()
        optimizer.step()

    return step, f"GraspEBM: {B} objects x {G} grasps, {points}-point clouds"


def gripper_sdf_step(autocast: bool = False):
    from vsigd.nets.gripper_sdf import GripperSDFNet
    from vsigd.tasks.gripper_sdf import GripperSDFTask

    cfg = _config("gripper_sdf.yaml")
    model, data = cfg["model"]["init_args"], cfg["data"]["init_args"]
    task = GripperSDFTask(GripperSDFNet(**model["net"]["init_args"]))
    optimizer = torch.optim.AdamW(task.parameters(), model["lr"])
    n = data["batch_size"]
    points, sdf = torch.rand(n, 3) * 0.3 - 0.15, torch.rand(n) * 0.05

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=autocast):
            out = task._losses((points, sdf), eikonal=True)
        optimizer.zero_grad()
        out["loss"].backward()
        optimizer.step()

    return step, f"GripperSDF: {n} points"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--stage", choices=["grasp_ebm", "gripper_sdf", "all"], default="all")
    p.add_argument("--data", help="a dataset folder for GraspEBM batches (default: synthetic)")
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--precision", choices=["32", "bf16-mixed"], default="32",
                   help="bf16-mixed: the forward passes under bfloat16 autocast")
    args = p.parse_args(argv)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, precision "
          f"{args.precision}")
    autocast = args.precision == "bf16-mixed"
    stages = ["grasp_ebm", "gripper_sdf"] if args.stage == "all" else [args.stage]
    for stage in stages:
        step, what = (grasp_ebm_step(args.data, autocast) if stage == "grasp_ebm"
                      else gripper_sdf_step(autocast))
        t = _time_steps(step, args.steps, args.warmup)
        print(f"{what}: {1 / t:.2f} steps/s ({1000 * t:.0f} ms per step)")


if __name__ == "__main__":
    main()
