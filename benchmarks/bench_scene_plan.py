"""Planning a table of five objects: segmentation, sampling (all objects in one batch) and the
scene check, from one 640 x 480 depth image, timed.

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/bench_scene_plan.py \\
        --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt --data data/acronym_subset \\
        [--gripper-sdf runs/acronym/gripper_sdf/checkpoints/last.ckpt --gropt] [--repeats 3] \\
        [sampler.precision=bfloat16 ...]

The scene is the first of ``evaluate-scenes``' kind with five objects of the test split
(seeded: the same scene every run), seen by its camera without noise. Prints the median wall
time of ``GraspGenerator.generate_for_scene`` after a warm-up, split into its segmentation and
the rest.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--gripper-sdf", default=None)
    p.add_argument("--gropt", action="store_true")
    p.add_argument("--objects", type=int, default=5)
    p.add_argument("--num-grasps", type=int, default=20, help="grasps per object")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="sampling settings over the checkpoint's by dotted name, e.g. "
                        "sampler.precision=bfloat16")
    args = p.parse_args()

    from vsigd.command_line import dotlist
    from vsigd.commands.evaluate_scenes import load_objects
    from vsigd.data.camera import pinhole_intrinsics
    from vsigd.data.scene_segmentation import scene_objects
    from vsigd.evaluation.scenes import drop_scene, render_scene, scene_camera
    from vsigd.evaluation.tabletop import FOV_DEG, IMAGE_SIZE
    from vsigd.grasping import GraspGenerator

    meshes, names, masses, frictions = load_objects(args.data, args.split, None)
    pick = np.random.default_rng(0).choice(len(meshes), args.objects, replace=False)
    scene = drop_scene([meshes[i] for i in pick], [names[i] for i in pick],
                       [masses[i] for i in pick], [frictions[i] for i in pick], seed=0)
    camera = scene_camera(scene, 0)
    depth, _ = render_scene(scene, camera)
    K = pinhole_intrinsics(*IMAGE_SIZE, FOV_DEG)
    generator = GraspGenerator.from_checkpoint(
        args.ckpt, args.gripper_sdf if args.gropt else None,
        overrides={**dotlist(args.overrides), "gropt.enabled": bool(args.gropt)})
    plan, segment = [], []
    for r in range(args.repeats + 1):  # the first run warms up
        start = time.perf_counter()
        found = scene_objects(depth, K, camera_pose=camera)
        middle = time.perf_counter()
        result = generator.generate_for_scene(depth, K, camera_pose=camera, num=args.num_grasps)
        end = time.perf_counter()
        if r:
            segment.append(middle - start)
            plan.append(end - middle)
    print(f"{len(scene.meshes)} objects on the table, {len(found.clouds)} found, "
          f"{len(result.object_ids)} grasps kept of {args.num_grasps} per object; torch threads "
          f"{torch.get_num_threads()}, GrOpt {bool(args.gropt)}, precision "
          f"{generator.settings.sampler.precision}")
    print(f"generate_for_scene: {statistics.median(plan):.2f} s (median of {args.repeats}); "
          f"its segmentation alone {statistics.median(segment):.2f} s")


if __name__ == "__main__":
    main()
