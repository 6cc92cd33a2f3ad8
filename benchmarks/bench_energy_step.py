"""One sampler step's cost: the energy and its score for a batch of candidate grasps, through the
sampler's path (``ConditionedEnergy.condition``: the network's per-point map applied to the
shape planes once per object) and through the training path (the map applied to every query's
features), with the largest difference between their scores; and the nearest-cloud-point search
alone (``nearest_indices``, a k-d tree) for the step's queries on one thread and on torch's.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_energy_step.py \\
        --ckpt runs/acronym/grasp_ebm_film128/checkpoints/last.ckpt [--candidates 400]

The object is bench_sampler.py's 1024-point cylinder; the candidates are prior draws (400: 100
grasps at 4 candidates each). Each figure is the median of --repeats steps after a warm-up.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from bench_sampler import cylinder_cloud
from bench_training import _time_steps


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", required=True, help="a GraspEBM checkpoint")
    p.add_argument("--candidates", type=int, default=400)
    p.add_argument("--sigma", type=float, default=0.1, help="noise level of the step (scaled)")
    p.add_argument("--repeats", type=int, default=20)
    args = p.parse_args(argv)
    from vsigd.diffusion.lie import lie_score
    from vsigd.geometry import se3
    from vsigd.geometry.normalization import Normalization
    from vsigd.nets.conditioned_energy import conditioning_inputs, nearest_indices
    from vsigd.sampling.langevin import sample_prior
    from vsigd.tasks.checkpoints import load_task

    task = load_task(args.ckpt, "grasp_ebm").eval()
    energy = task.conditioned_energy(averaged=True)
    cloud = cylinder_cloud()
    norms = [Normalization.fit(cloud)]
    sampler_path = energy.condition([cloud], norms, np.random.default_rng(0), "cpu")
    code, scale, points = conditioning_inputs(energy.encode, [cloud], norms,
                                              np.random.default_rng(0), "cpu")

    def training_path(T, sigma):
        return energy(code, T, scale, sigma, points)

    T = sample_prior(1, args.candidates, scale, torch.Generator().manual_seed(0))
    s = task.translation_scale
    scores = {}
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; {args.candidates} "
          f"candidates, sigma {args.sigma}")
    for name, fn in (("sampler path (planes mapped once)", sampler_path),
                     ("training path (features mapped)", training_path)):
        def step(fn=fn):
            return lie_score(lambda H: fn(H, args.sigma), T, s)[0]

        ms = 1000 * _time_steps(step, args.repeats, warmup=1)
        scores[name] = step()
        print(f"{name:>36}: {ms:7.1f} ms per step")
    a, b = scores.values()
    print(f"largest score difference {float((a - b).abs().max()):.2e} "
          f"(largest score {float(b.abs().max()):.1f})")
    queries = se3.transform_points(T, energy.net.points_gripper) / scale.view(1, 1, 1, 1)
    queries = queries.reshape(1, -1, 3)
    threads = torch.get_num_threads()
    for n in sorted({1, threads}):
        torch.set_num_threads(n)  # nearest_indices queries on torch's thread count
        ms = 1000 * _time_steps(lambda: nearest_indices(queries, points), args.repeats, warmup=1)
        print(f"{'nearest cloud points, ' + str(n) + ' thread(s)':>36}: {ms:7.1f} ms per step "
              f"({queries.shape[1]} queries, {points.shape[1]} points)")
    torch.set_num_threads(threads)


if __name__ == "__main__":
    main()
