"""Grasp sampling speed: seconds to sample 100 and 500 grasps for one object at the default
schedule (configs/grasp_ebm.yaml), with and without GrOpt, and the energy gradients spent.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_sampler.py
    .venv/bin/python benchmarks/bench_sampler.py --ckpt runs/grasp_ebm/checkpoints/last.ckpt \\
        --gripper-sdf runs/gripper_sdf/checkpoints/last.ckpt --repeats 5 \\
        [--critic runs/grasp_critic/checkpoints/last.ckpt [critic_guidance=0]] \\
        [sampler.prune_sigma=0.16 selection.oversample=3 selection.view_oversample=null]
    .venv/bin/python benchmarks/bench_sampler.py --ckpt ... --profile  # where the time goes

Settings over the checkpoint's (or the config's) are ``key=value`` by dotted name, as on
``evaluate`` and ``grasp`` (vsigd.sampling.settings.GraspSettings.override).

Timing depends on the networks' sizes and the schedule, not on their weights: without --ckpt the
networks of configs/grasp_ebm.yaml, configs/shape_vae.yaml and configs/gripper_sdf.yaml are built
untrained. The object is a 1024-point cloud of a 10 cm mug-like cylinder; with --view, the half
of it a camera 0.5 m away sees, sampled with that camera's centre as the viewpoint (the
selection's mirror check of the far side, and the refills it calls for). Each figure is the
median of --repeats runs after one warm-up run; the process uses torch's thread count (printed).
``--profile`` instead profiles one call (cProfile, after a warm-up) of the first of --nums with
GrOpt where a gripper SDF is given, and prints the share of its time in each part of a step.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from vsigd.command_line import dotlist
from vsigd.grasping import GraspGenerator

REPO = Path(__file__).resolve().parents[1]


def default_generator():
    from vsigd.nets.grasp_energy import GraspEnergyNet
    from vsigd.nets.gripper_sdf import GripperSDFNet
    from vsigd.sampling.gropt import GrOptConfig
    from vsigd.sampling.langevin import LangevinConfig
    from vsigd.sampling.selection import SelectionConfig
    from vsigd.tasks.grasp_ebm import GraspEBMTask

    ebm = yaml.safe_load((REPO / "configs/grasp_ebm.yaml").read_text())["model"]["init_args"]
    shape = yaml.safe_load((REPO / "configs/shape_vae.yaml").read_text())["model"]["init_args"]
    sdf = yaml.safe_load((REPO / "configs/gripper_sdf.yaml").read_text())["model"]["init_args"]
    task = GraspEBMTask(GraspEnergyNet(**ebm["net"]["init_args"]),
                        shape_config={"class_path": shape["net"]["class_path"],
                                      "init_args": shape["net"]["init_args"]},
                        sampler=LangevinConfig(**ebm.get("sampler", {})),
                        gropt=GrOptConfig(**ebm.get("gropt", {})),
                        selection=SelectionConfig(**ebm.get("selection", {})))
    return GraspGenerator(task, GripperSDFNet(**sdf["net"]["init_args"]))


def cylinder_cloud(n: int = 1024, radius: float = 0.04, height: float = 0.1, seed: int = 0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, height, n)
    return np.stack([radius * np.cos(theta), radius * np.sin(theta), z], 1)


def seen_half(cloud: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """The points of the upright cylinder ``cloud`` whose side faces ``camera``."""
    return cloud[np.einsum("ij,ij->i", cloud[:, :2], camera[:2] - cloud[:, :2]) > 0]


def time_generate(generator, cloud, num: int, gropt: bool, repeats: int,
                  viewpoint=None) -> float:
    settings = generator.settings.override({"gropt.enabled": gropt})
    generator.generate(cloud, num=num, settings=settings, viewpoint=viewpoint)  # warm-up
    times = []
    for r in range(repeats):
        start = time.perf_counter()
        generator.generate(cloud, num=num, settings=settings, seed=r, viewpoint=viewpoint)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


# the parts of a sampler call a profile reports, as cProfile names them: (label, file, function)
PROFILED = [
    ("the whole call", "grasping.py", "generate"),
    ("the energy network's forward", "grasp_energy.py", "energy_of_point_codes"),
    ("the shape features at the queries", "shape_vae.py", "mapped_features"),
    ("the nearest cloud points (k-d tree)", "conditioned_energy.py", "nearest_indices"),
    ("the backward passes (autograd)", "graph.py", "_engine_run_backward"),
    ("GrOpt's costs", "gropt.py", "costs"),
    ("the selection's checks", "selection.py", "feasible"),
]


def profile_generate(generator, cloud, num: int, gropt: bool, viewpoint=None) -> None:
    """Print the cumulative time of each PROFILED part of one generate call."""
    import cProfile
    import pstats

    settings = generator.settings.override({"gropt.enabled": gropt})
    generator.generate(cloud, num=num, settings=settings, viewpoint=viewpoint)  # warm-up
    profiler = cProfile.Profile()
    profiler.runcall(generator.generate, cloud, num=num, settings=settings, seed=1,
                     viewpoint=viewpoint)
    stats = pstats.Stats(profiler).stats  # (file, line, function) -> (..., cumulative, ...)
    total = None
    for label, file, function in PROFILED:
        seconds = sum(v[3] for (f, _, name), v in stats.items()
                      if f.endswith(file) and name == function)
        total = total or seconds
        print(f"{label:>40}: {seconds:6.2f} s {100 * seconds / total:5.1f}%")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", help="a GraspEBM checkpoint (default: untrained default networks)")
    p.add_argument("--gripper-sdf", help="a GripperSDF checkpoint, with --ckpt")
    p.add_argument("--nums", type=int, nargs="+", default=[100, 500])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--critic", help="a GraspCritic checkpoint ranking the candidates, with --ckpt")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="settings over the checkpoint's by dotted name, e.g. "
                        "sampler.prune_sigma=0.16 selection.oversample=3 (selection.oversample=8 "
                        "selection.view_oversample=null times the refill's worst case, an "
                        "object whose candidates are all short of feasible)")
    p.add_argument("--view", action="store_true",
                   help="a single view of the cylinder, timed with its camera as the "
                        "viewpoint (the mirror check) and without")
    p.add_argument("--profile", action="store_true",
                   help="profile one call instead of timing (see the module's docstring)")
    args = p.parse_args(argv)

    overrides = dotlist(args.overrides)
    if args.ckpt:
        generator = GraspGenerator.from_checkpoint(args.ckpt, args.gripper_sdf,
                                                   critic=args.critic, overrides=overrides)
    else:
        generator = default_generator()
        generator.settings = generator.settings.override(overrides)
    s, selection = generator.settings.sampler, generator.settings.selection
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads; schedule: "
          f"{s.num_levels} levels x {s.steps_per_level} steps + {s.final_steps} noise-free = "
          f"{s.evaluations} energy gradients per candidate (precision {s.precision}), "
          f"{selection.oversample} candidates per grasp "
          f"(refilled up to {selection.refill_limit} where short"
          + (f"; a view {selection.for_views().oversample}" if args.view else "") + ")"
          + (f", the best {s.prune_keep:g} kept from sigma {s.prune_sigma:g}"
             if s.prune_sigma is not None else "")
          + (f", ranked by the critic, guiding with weight {generator.settings.critic_guidance}"
             if getattr(generator, "critic", None) else ""))
    cloud, viewpoint = cylinder_cloud(), None
    if args.view:
        viewpoint = np.array([0.5, 0.0, 0.05])
        cloud = seen_half(cloud, viewpoint)
        print(f"a single view: {len(cloud)} points, viewpoint {viewpoint.tolist()}")
    if args.profile:
        profile_generate(generator, cloud, args.nums[0], generator.gripper_sdf is not None,
                         viewpoint)
        return
    print(f"{'grasps':>7} {'GrOpt':>6} {'mirror':>7} {'seconds':>8} {'ms/gradient':>12}")
    for num in args.nums:
        for gropt in (False, True):
            if gropt and generator.gripper_sdf is None:
                continue
            for point in ([viewpoint, None] if args.view else [None]):
                t = time_generate(generator, cloud, num, gropt, args.repeats, point)
                print(f"{num:>7} {'on' if gropt else 'off':>6} "
                      f"{'on' if point is not None else 'off':>7} {t:>8.2f} "
                      f"{1000 * t / s.evaluations:>12.1f}")


if __name__ == "__main__":
    main()
