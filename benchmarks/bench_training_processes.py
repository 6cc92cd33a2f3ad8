"""GraspEBM training throughput of real `vsigd fit` runs: one process on all the cores against
DDP with one process per core (the same global batch), in float32 and bf16-mixed, and with
cloud variants (``data.init_args.cloud_variants``: each object's clouds encoded once an epoch).

    .venv/bin/python benchmarks/bench_training_processes.py --data data/acronym_subset \\
        --shape-ckpt runs/acronym/shape_vae/checkpoints/last.ckpt [--steps 160 --skip 40]
    .venv/bin/python benchmarks/bench_training_processes.py ... --no-ddp --cloud-variants 0 1 2

Each setting is a `python -m vsigd fit --config configs/grasp_ebm.yaml` for ``--steps``
optimiser steps (no validation, no checkpoint), timed by a callback from step ``--skip`` (the
start, data-loader workers and the first batches left out) to the last; the figure is steps per
second over that window and the mean training DSM loss over it (under DDP rank 0's, over its
half of each batch). A DDP setting runs
``--processes`` gloo processes of one thread each on the CPU, each a ``batch / processes``
batch: the same global batch and number of steps as one process of ``--threads`` threads.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import lightning as L
import yaml

REPO = Path(__file__).resolve().parents[1]


class StepTimer(L.Callback):
    """Writes {steps, seconds, losses} of the steps after ``skip`` to ``out`` (rank 0)."""

    def __init__(self, out: str, skip: int = 40):
        self.out, self.skip = Path(out), skip
        self.start, self.losses = None, []

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx):
        if trainer.global_step == self.skip:
            self.start = time.perf_counter()
        elif trainer.global_step > self.skip:
            self.losses.append(float(outputs["loss"]))

    def on_train_end(self, trainer, pl_module):
        if trainer.is_global_zero and self.start is not None:
            self.out.write_text(json.dumps({
                "steps": trainer.global_step - self.skip,
                "seconds": time.perf_counter() - self.start, "losses": self.losses}))


def run(name: str, args, processes: int, threads: int, precision: str, folder: Path,
        variants: int = 0) -> dict:
    out = folder / f"{name}.json"
    batch = 8 // processes
    callbacks = folder / f"{name}_callbacks.yaml"
    callbacks.write_text(yaml.safe_dump({"trainer": {"callbacks": [{
        "class_path": "bench_training_processes.StepTimer",
        "init_args": {"out": str(out), "skip": args.skip}}]}}))
    command = [sys.executable, "-m", "vsigd", "fit", "--config", "configs/grasp_ebm.yaml",
               "--config", str(callbacks), f"run_dir={folder / name}", "wandb=false",
               f"data.init_args.root={args.data}", f"data.init_args.batch_size={batch}",
               f"model.init_args.shape_ckpt={args.shape_ckpt}",
               f"trainer.max_steps={args.steps}", "trainer.limit_val_batches=0",
               "trainer.num_sanity_val_steps=0", "trainer.enable_progress_bar=false",
               "trainer.enable_model_summary=false", f"trainer.precision={precision}",
               "trainer.accelerator=cpu", f"trainer.devices={processes}",
               f"trainer.strategy={'ddp' if processes > 1 else 'auto'}",
               f"data.init_args.cloud_variants={variants}"]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads),
           "PYTHONPATH": os.pathsep.join([str(REPO / "benchmarks"), str(REPO)])}
    done = subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{name} failed:\n{done.stderr[-3000:]}")
    result = json.loads(out.read_text())
    losses = result["losses"]
    return {"name": name, "steps_per_s": result["steps"] / result["seconds"],
            "loss": sum(losses) / len(losses), "processes": processes, "threads": threads,
            "precision": precision, "cloud_variants": variants}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data/acronym_subset")
    p.add_argument("--shape-ckpt", required=True, help="a ShapeVAE checkpoint")
    p.add_argument("--steps", type=int, default=160)
    p.add_argument("--skip", type=int, default=40)
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--threads", type=int, default=2, help="torch threads of the one process")
    p.add_argument("--precisions", nargs="+", default=["32-true", "bf16-mixed"])
    p.add_argument("--cloud-variants", nargs="+", type=int, default=[0],
                   help="clouds per object and epoch (0: a fresh one per item, the default)")
    p.add_argument("--ddp", action=argparse.BooleanOptionalAction, default=True,
                   help="also the DDP runs (--no-ddp: one process only)")
    args = p.parse_args(argv)
    if 8 % args.processes:
        p.error(f"--processes must divide the global batch of 8 objects, got {args.processes}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rows = []
        for precision in args.precisions:
            for i, variants in enumerate(args.cloud_variants):
                # a name of its own per run: a run_dir that holds a checkpoint would resume
                tag = f"{precision}_variants{variants}_{i}"
                new = [run(f"one_{tag}", args, 1, args.threads, precision, folder, variants)]
                if args.ddp:
                    new.append(run(f"ddp_{tag}", args, args.processes, 1, precision, folder,
                                   variants))
                for r in new:
                    print(f"{r['processes']} process(es) x {r['threads']} thread(s), "
                          f"{r['precision']}, cloud_variants {variants}: "
                          f"{r['steps_per_s']:.2f} steps/s, mean DSM loss {r['loss']:.4f} over "
                          f"steps {args.skip}-{args.steps}", flush=True)
                rows += new
        base = rows[0]["steps_per_s"]
        print("\n" + "\n".join(f"{r['name']}: {r['steps_per_s'] / base:.2f}x" for r in rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
