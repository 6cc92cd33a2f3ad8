"""The DSM loss of a trained GraspEBM per noise level, against a zero score's, on a split.

    .venv/bin/python benchmarks/dsm_by_level.py \\
        --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt \\
        --data data/acronym_subset --splits train,val --batches 4

A zero score costs ~0.80 at every level under the sigma weighting (vsigd.diffusion.dsm); the
ratio loss / zero-score loss at a level is the share of the score the model has not learned
there. Training against validation objects tells under-fitting from poor generalisation. The
batches are the data module's evaluation batches (fixed clouds and grasps, no rotation), the
noise seeded: a rerun prints the same figures.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--splits", default="train,val")
    p.add_argument("--batches", type=int, default=4, help="batches of 8 objects per split")
    p.add_argument("--levels", type=int, default=8, help="levels shown, spread over the range")
    args = p.parse_args(argv)

    from vsigd.data.grasp_data import GraspDataset
    from vsigd.data.items import CloudSpec
    from vsigd.tasks.checkpoints import load_task

    torch.manual_seed(0)
    task = load_task(args.ckpt, "grasp_ebm")
    sigmas = task.schedule.sigmas.numpy()
    sigmas = sigmas[np.linspace(0, len(sigmas) - 1, args.levels).round().astype(int)]
    print(f"{'split':<6} " + " ".join(f"{s:>7.3f}" for s in sigmas) + "   (sigma)")
    for split in args.splits.split(","):
        data = GraspDataset(args.data, split, num_points=1024, num_grasps=32,
                            cloud=CloudSpec("full"), rotate=False)
        data.training = False  # fixed items, also for the training split
        loader = torch.utils.data.DataLoader(data, batch_size=8, shuffle=False)
        totals, count = np.zeros((len(sigmas), 2)), 0
        for i, batch in enumerate(loader):
            if i >= args.batches:
                break
            rows = task.dsm_by_level(batch, sigmas, seed=i)
            totals += [[r["loss"], r["zero_score_loss"]] for r in rows]
            count += 1
        ratio = totals[:, 0] / totals[:, 1]
        print(f"{split:<6} " + " ".join(f"{r:7.3f}" for r in ratio) + "   (loss / zero score)")
        print(f"{'':<6} " + " ".join(f"{z:7.3f}" for z in totals[:, 1] / max(1, count)) +
              "   (zero-score loss)")


if __name__ == "__main__":
    main()
