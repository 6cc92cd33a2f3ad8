"""GrOpt's cost and its gradient for a batch of candidate grasps: one noise-free step's share.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_gropt.py \\
        --gripper-sdf runs/acronym/gripper_sdf/checkpoints/last.ckpt [--candidates 400]

The object is bench_sampler.py's cylinder (4 cm radius, 10 cm tall), 512 of its points as
GrOpt keeps them; the candidates approach its axis from the side, at random heights and turns
about the approach axis, their pinch centres 0-2 cm from the axis (some clear, some in the
cylinder's wall: the poses the noise-free steps refine). Each figure is the median of --repeats
evaluations after a warm-up. Run it with another checkout on PYTHONPATH to time that code's
GrOpt on the same poses.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from bench_sampler import cylinder_cloud
from scipy.spatial.transform import Rotation

from vsigd.geometry import gripper


def side_grasps(n: int, seed: int = 0) -> np.ndarray:
    """(n, 4, 4) grasps approaching the cylinder's axis from the side."""
    rng = np.random.default_rng(seed)
    T = np.repeat(np.eye(4)[None], n, axis=0)
    for i in range(n):
        heading = rng.uniform(0, 2 * np.pi)
        approach = -np.array([np.cos(heading), np.sin(heading), 0.0])  # toward the axis
        closing = np.cross(approach, [0.0, 0.0, 1.0])
        R = np.stack([closing, np.cross(approach, closing), approach], axis=1)
        R = R @ Rotation.from_rotvec([0, 0, rng.uniform(-0.5, 0.5)]).as_matrix()
        pinch = np.array([0.0, 0.0, rng.uniform(0.02, 0.08)]) - approach * rng.uniform(0, 0.02)
        T[i, :3, :3] = R
        T[i, :3, 3] = pinch - R @ gripper.PINCH_CENTRE
    return T


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--gripper-sdf", required=True, help="a GripperSDF checkpoint")
    p.add_argument("--candidates", type=int, default=400, help="(100 grasps x 4 candidates)")
    p.add_argument("--repeats", type=int, default=20)
    args = p.parse_args(argv)
    from vsigd.sampling.gropt import GrOpt, GrOptConfig
    from vsigd.tasks.checkpoints import load_task

    sdf = load_task(args.gripper_sdf, "gripper_sdf").net.eval()
    for parameter in sdf.parameters():
        parameter.requires_grad_(False)
    config = GrOptConfig()
    cloud = cylinder_cloud()
    cloud = cloud[np.random.default_rng(0).choice(len(cloud), config.num_points, replace=False)]
    points = torch.as_tensor(cloud, dtype=torch.float32)[None]
    grasps = torch.as_tensor(side_grasps(args.candidates), dtype=torch.float32)[None]
    costs = GrOpt(sdf, config)

    def step():
        T = grasps.clone().requires_grad_(True)
        total = costs(T, points).sum()
        total.backward()
        return total.item(), T.grad

    step()  # warm-up
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        total, grad = step()
        times.append(time.perf_counter() - start)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; {args.candidates} "
          f"candidates, {config.num_points} points")
    print(f"GrOpt cost and gradient: {statistics.median(times) * 1e3:.1f} ms (median of "
          f"{args.repeats}); summed cost {total:.3f}, |gradient| {grad.abs().sum():.3f}")


if __name__ == "__main__":
    main()
