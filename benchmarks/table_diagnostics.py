"""Where grasps of objects on a table go wrong: the tabletop evaluation's objects and views
(vsigd.evaluation.tabletop), one row per object.

    .venv/bin/python benchmarks/table_diagnostics.py \\
        --ckpt runs/acronym/grasp_ebm/checkpoints/last.ckpt --data data/acronym_subset \\
        --split val [--limit 12] [--simulate] [--sides] [selection.table_margin=0.005 ...]

For each object: how well the segmentation found it (its points' largest distance to the mesh
on the table, the share of the pixels that see it); the grasps' feasibility by the selection's
own checks (the seen cloud, its mirrored far side, the table) and their lowest hand point
against the table; with ``--simulate`` their verdicts, and at the end the SR by the hand's
depth into the table; with ``--sides`` the resting-side search's pilot score of each side
(vsigd.sampling.resting_side) and how upright each side puts the object.
"""

from __future__ import annotations

import argparse

import numpy as np


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ckpt", required=True)
    p.add_argument("--data", required=True)
    p.add_argument("--split", default="val")
    p.add_argument("--limit", type=int, default=None)
    p.add_argument("--num-grasps", type=int, default=50)
    p.add_argument("--simulate", action="store_true")
    p.add_argument("--sides", action="store_true")
    p.add_argument("overrides", nargs="*", metavar="KEY=VALUE",
                   help="sampling settings over the checkpoint's, e.g. "
                        "selection.table_margin=0.005")
    args = p.parse_args(argv)

    import trimesh

    from vsigd.command_line import dotlist
    from vsigd.data.objects import read_object
    from vsigd.data.shards import ShardReader, load_manifest, split_objects
    from vsigd.evaluation.tabletop import table_collisions, table_view
    from vsigd.geometry import gripper
    from vsigd.geometry.transforms import plane_in_frame, transform_points
    from vsigd.grasping import GraspGenerator
    from vsigd.sampling.resting_side import side_rotations, side_score
    from vsigd.sampling.selection import far_side, feasible
    from vsigd.sim import GraspSimulator

    generator = GraspGenerator.from_checkpoint(args.ckpt, overrides=dotlist(args.overrides))
    simulator = GraspSimulator() if args.simulate else None
    reader = ShardReader(args.data)
    lows, held = [], []
    for object_id, shard in split_objects(load_manifest(args.data), args.split)[:args.limit]:
        obj = read_object(reader.group(shard, object_id), object_id)
        view = table_view(obj.mesh, 0, object_id, 0)
        try:
            result = generator.generate_from_depth(view.depth, view.K, num=args.num_grasps,
                                                   camera_pose=view.T_world_camera)
        except ValueError as e:
            print(f"{object_id[:32]:32s} no grasp: {str(e)[:80]}")
            continue
        pose = view.T_world_camera
        cloud = transform_points(pose, result.points_camera)
        resting = obj.mesh.copy()
        resting.apply_transform(view.T_world_obj)
        _, distance, _ = trimesh.proximity.closest_point(resting, cloud)
        plane = plane_in_frame(result.table_plane, pose)
        selection = generator.settings.selection.for_views()
        grasps = result.grasps_world
        ok = feasible(cloud, grasps, selection, far_side(cloud, pose[:3, 3], selection), plane)
        low = gripper.lowest_heights(grasps, [0.0, 0.0, 1.0], 0.0, closing_region=False)
        line = (f"{object_id[:32]:32s} segmented {len(cloud)} of {view.object_pixels} pixels, "
                f"{1000 * distance.max():.1f} mm off at most; {len(grasps)} grasps, "
                f"{ok.sum()} feasible, {(low < -0.001).sum()} more than 1 mm into the table")
        if simulator is not None:
            verdict = simulator.evaluate(obj.mesh, np.linalg.inv(view.T_world_obj) @ grasps,
                                         mass=obj.mass, friction=obj.friction)
            success = np.asarray(verdict.success) & ~table_collisions(grasps)
            lows.append(low)
            held.append(success)
            line += f"; SR {success.mean():.2f}"
        print(line)
        if args.sides:
            up = view.T_world_obj[:3, :3] @ [0.0, 0.0, 1.0]  # the object's own up, world frame
            pilot = generator.settings.override({
                "gropt.enabled": False, "use_critic": False, "selection.oversample": 1,
                "selection.max_oversample": None, "selection.view_oversample": None})
            for k, A in enumerate(side_rotations(cloud, plane[0])):
                _, scores = generator.generate(
                    transform_points(A, cloud), 32, pilot,
                    viewpoint=transform_points(A, pose[:3, 3][None])[0],
                    support_plane=plane_in_frame(plane, A))
                print(f"    side {k}: upright {(A[:3, :3] @ up)[2]:+.2f}, pilot score "
                      f"{side_score(scores):.2f}")
    if held:
        low, success = np.concatenate(lows), np.concatenate(held)
        print(f"{len(success)} grasps, SR {success.mean():.3f}; by the hand's lowest point:")
        bins = [-np.inf, -0.005, -0.001, 0.002, 0.01, np.inf]
        for lo, hi in zip(bins[:-1], bins[1:], strict=True):
            k = (low >= lo) & (low < hi)
            print(f"    {1000 * lo:+6.0f} to {1000 * hi:+6.0f} mm: {k.sum():4d} grasps, SR "
                  f"{success[k].mean() if k.any() else float('nan'):.2f}")


if __name__ == "__main__":
    main()
