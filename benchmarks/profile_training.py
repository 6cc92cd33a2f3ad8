"""Where a GraspEBM training step goes: the frozen shape model's encoding, the DSM loss's
forward (the score by a first backward), the loss's backward (the second), the optimiser and
EMA, then torch.profiler's most expensive operators, on real batches of a dataset.

    .venv/bin/python benchmarks/profile_training.py \\
        --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt --data data/acronym_subset \\
        [--cloud-variants 1] [--steps 30]

The batches are the training loader's (configs/grasp_ebm.yaml's shapes: 8 objects x 32 grasps,
128-2048 points); with ``--cloud-variants 1`` the codes come from the task's cache as in
training (the first sight of each cloud encodes it). Figures are medians over ``--steps`` steps
after 5 warm-up steps, on as many threads as torch has (OMP_NUM_THREADS).
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from torch.profiler import ProfilerActivity, profile


def batches(data: str, variants: int, n: int) -> list[dict]:
    from vsigd.data.grasp_data import GraspDataModule

    torch.manual_seed(0)
    dm = GraspDataModule(data, batch_size=8, num_grasps=32, num_points=[128, 2048],
                         cloud="mixed", partial_prob=0.5, rotate="z", repeats=8,
                         cloud_variants=variants)
    dm.setup("fit")
    loader = iter(dm.train_dataloader())
    return [next(loader) for _ in range(n)]


def main(argv=None) -> int:
    from vsigd.tasks.checkpoints import load_task

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", required=True, help="a GraspEBM checkpoint (its shape model)")
    p.add_argument("--data", default="data/acronym_subset")
    p.add_argument("--cloud-variants", type=int, default=0)
    p.add_argument("--steps", type=int, default=30)
    p.add_argument("--top", type=int, default=15, help="operators in the profile's table")
    args = p.parse_args(argv)
    task = load_task(args.ckpt, "grasp_ebm")
    task.train()
    optimizer = torch.optim.AdamW([q for q in task.parameters() if q.requires_grad], 1e-3)
    data = batches(args.data, args.cloud_variants, args.steps + 5)
    phases = {"encode": [], "loss forward": [], "loss backward": [], "optimiser + EMA": []}

    def step(batch, record: bool):
        marks = [time.perf_counter()]
        code = task.shape_codes(task.conditioned_energy(), batch)
        marks.append(time.perf_counter())
        out = task._loss(batch, code=code)
        marks.append(time.perf_counter())
        optimizer.zero_grad()
        out["loss"].backward()
        marks.append(time.perf_counter())
        optimizer.step()
        if task.ema is not None:
            task.ema.update_parameters(task.net)
        marks.append(time.perf_counter())
        if record:
            for name, a, b in zip(phases, marks, marks[1:], strict=False):
                phases[name].append(b - a)

    for batch in data[:5]:
        step(batch, record=False)
    for batch in data[5:]:
        step(batch, record=True)
    total = sum(statistics.median(v) for v in phases.values())
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, cloud_variants "
          f"{args.cloud_variants}, {args.steps} steps: {1000 * total:.0f} ms a step "
          f"(sum of medians; data loading not included)")
    for name, times in phases.items():
        t = statistics.median(times)
        print(f"  {name:16s} {1000 * t:6.1f} ms  {100 * t / total:4.0f}%")
    if args.cloud_variants:
        task._codes.clear()  # the profile sees the same first sights as the timing
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for batch in data[5:]:
            step(batch, record=False)
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.top))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
