"""``python -m vsigd demo`` (``make demo``): the whole pipeline on the embedded data, on a CPU.

    python -m vsigd demo [--workers 2] [--data data/demo] [--runs runs/demo] [--out reports/demo]
    python -m vsigd demo --print_config       # the resolved options (a --config file of them)
    python -m vsigd demo --preset acronym      # (``make acronym``) the real ACRONYM benchmark

1. build the dataset: the demo's (configs/data/demo.yaml: procedural objects, pybullet_data's
   random objects and four real scans held out for testing, labelled by the simulator), or with
   ``--preset acronym`` the 97 real ACRONYM objects of ../shared/data/acronym_subset with their
   FleX labels (configs/data/acronym_subset.yaml, split by object);
2. train GripperSDF, ShapeVAE and GraspEBM (configs/gripper_sdf.yaml, shape_vae.yaml,
   grasp_ebm.yaml, with the preset's budget);
3. evaluate on the held-out objects: simulated SR and EMD with and without GrOpt, at 1024 and
   128 points and on single views, and the oracle (what the sampler and the simulator allow),
   into a report with figures.

A rerun reuses what is finished: the data build skips built objects, a stage whose run folder
says COMPLETED is skipped, and an interrupted one resumes from its last checkpoint.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from vsigd import command_line as cl
from vsigd.lightning_cli import is_completed
from vsigd.utils.files import write_json_atomic, write_text_atomic

# Stages after the data: (name, config).
TRAINING = (
    ("gripper_sdf", "configs/gripper_sdf.yaml"),
    ("shape_vae", "configs/shape_vae.yaml"),
    ("grasp_ebm", "configs/grasp_ebm.yaml"),
)


@dataclass(frozen=True)
class Preset:
    data_config: str
    eval_config: str  # the named evaluation of configs/eval/ run on the test split
    data: str
    runs: str
    out: str
    minutes: dict  # stage -> the minutes it took on 2 cores, for the progress lines
    epochs: dict = field(default_factory=dict)  # stage -> max_epochs override


PRESETS = {
    # minutes: a fresh checkout on Dec 18; the evaluation with the oracle on Dec 20
    # (docs/benchmarks.md, "Where it stands")
    "demo": Preset("configs/data/demo.yaml", "configs/eval/demo_test.yaml", "data/demo",
                   "runs/demo", "reports/demo",
                   {"data": 12, "gripper_sdf": 3, "shape_vae": 22, "grasp_ebm": 34,
                    "evaluate": 7}),
    # 106 training files: 30 ShapeVAE epochs (53 steps each; the last 1000 after its KL warm-up)
    # and 70 GraspEBM epochs (106 steps each): SR still rising from 40 to 70 epochs
    # (docs/journal, "The levers one by one")
    # minutes: a fresh checkout on Dec 23 (docs/benchmarks.md, "Where it stands")
    "acronym": Preset("configs/data/acronym_subset.yaml", "configs/eval/acronym_test.yaml",
                      "data/acronym_subset", "runs/acronym", "reports/acronym",
                      {"data": 4, "gripper_sdf": 3, "shape_vae": 19, "grasp_ebm": 45,
                       "evaluate": 31},
                      {"shape_vae": 30, "grasp_ebm": 70}),
}


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd demo", __doc__)
    p.add_argument("--preset", default="demo", choices=sorted(PRESETS),
                   help="demo: the embedded data (default); acronym: the ACRONYM subset")
    p.add_argument("--data", default=None, help="dataset folder to build or reuse "
                   "(default: the preset's, data/demo or data/acronym_subset)")
    p.add_argument("--runs", default=None, help="folder of the three training runs "
                   "(default: runs/<preset>)")
    p.add_argument("--out", default=None, help="evaluation report folder "
                   "(default: reports/<preset>)")
    p.add_argument("--num-grasps", type=int | None, default=None,
                   help="grasps per object and setting (default: the preset's named "
                        "evaluation's, configs/eval/)")
    cl.add_run_options(p, seed=False, progress=False)
    # all cores: the data build and the simulator are the stages that use them
    p.set_defaults(workers=os.cpu_count() or 1)
    cl.flag(p, "wandb", False, "log the training runs to wandb too")
    return p


def _run(step: str, argv: list[str]) -> float:
    print(f"\n=== {step}\n$ {' '.join(argv)}", flush=True)
    start = time.perf_counter()
    code = subprocess.call(argv)
    if code:
        raise SystemExit(f"demo: {step} failed (exit {code}); fix the error above and rerun "
                         "`make demo` -- finished stages are kept")
    return time.perf_counter() - start


def evaluate_command(args, preset: Preset, runs: Path) -> list[str]:
    """The preset's named evaluation (configs/eval/) of the trained stages: the test split with
    and without GrOpt, at 1024 and 128 points and on single views, and the oracle beside the
    model (the network's gap to what the sampler and the simulator allow)."""
    return ["vsigd", "evaluate", "--config", preset.eval_config,
            "--ckpt", str(runs / "grasp_ebm/checkpoints/last.ckpt"),
            "--gripper-sdf", str(runs / "gripper_sdf/checkpoints/last.ckpt"),
            "--data", args.data, "--out", args.out, "--workers", str(args.workers),
            *(["--num-grasps", str(args.num_grasps)] if args.num_grasps is not None else [])]


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse(argv)
    except ValueError as e:
        raise SystemExit(f"demo: {e}") from None
    preset = PRESETS[args.preset]
    args.data, args.out = args.data or preset.data, args.out or preset.out
    py = [sys.executable, "-m"]
    runs = Path(args.runs or preset.runs)
    timings = {}
    start = time.perf_counter()
    timings["data"] = _run(f"1/5 building the {args.preset} dataset (~{preset.minutes['data']} "
                           "min on 2 cores)", py + [
        "data_prep", "build", "--config", preset.data_config, "--out", args.data,
        "--workers", str(args.workers)])
    for i, (name, config) in enumerate(TRAINING, start=2):
        run_dir = runs / name
        if is_completed(run_dir):
            print(f"\n=== {i}/5 {name}: already trained in {run_dir}, skipped")
            timings[name] = 0.0
            continue
        overrides = [f"run_dir={run_dir}", f"wandb={str(args.wandb).lower()}"]
        if name in preset.epochs:
            overrides.append(f"trainer.max_epochs={preset.epochs[name]}")
        if name != "gripper_sdf":
            overrides.append(f"data.init_args.root={args.data}")
        if name == "grasp_ebm":
            shape_ckpt = runs / "shape_vae" / "checkpoints" / "last.ckpt"
            overrides.append(f"model.init_args.shape_ckpt={shape_ckpt}")
        timings[name] = _run(f"{i}/5 training {name} (~{preset.minutes[name]} min)",
                             py + ["vsigd", "fit", "--config", config, *overrides])
    timings["evaluate"] = _run(f"5/5 evaluating on the held-out objects "
                               f"(~{preset.minutes['evaluate']} min)",
                               py + evaluate_command(args, preset, runs))
    total = time.perf_counter() - start
    cl.save_config(parser, args, Path(args.out) / "demo_config.yaml")
    for name, *_ in TRAINING:  # the configs each stage trained with, beside the report
        saved = runs / name / "config.yaml"
        if saved.is_file():
            write_text_atomic(Path(args.out) / f"config_{name}.yaml", saved.read_text())
    write_json_atomic(Path(args.out) / "demo_timings.json",
                      {"preset": args.preset, "seconds": timings, "total_seconds": total,
                       "workers": args.workers})
    print(f"\n{args.preset} finished in {total / 60:.1f} min: "
          + ", ".join(f"{k} {v / 60:.1f} min" for k, v in timings.items())
          + f"\nreport: {args.out}/summary.json and the figures beside it")
    return 0
