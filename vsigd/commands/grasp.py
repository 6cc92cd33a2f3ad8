"""``python -m vsigd grasp``: grasps for a point cloud with a trained GraspEBM.

    python -m vsigd grasp --ckpt runs/grasp_ebm/checkpoints/last.ckpt --pointcloud scan.ply \\
        --num 100 [--gropt --gripper-sdf runs/gripper_sdf/checkpoints/last.ckpt] \\
        [--critic runs/grasp_critic/checkpoints/last.ckpt] [--mesh object.obj] --out grasps.npz

Writes ``grasps`` (N, 4, 4) T_obj_grasp in the cloud's frame (metres), ``energies`` (N,) (the
scores they are ranked by: the final energies, + GrOpt's cost with ``--gropt``; under selection
the grasps the cloud does not rule out first, each group lowest score first), with ``--critic``
the candidates ranked by the grasp critic instead (``energies`` then hold minus its
log-probability of success, and
``success_prob`` (N,) that probability), with ``--mesh`` also ``success`` (N,) from the grasp
simulator, and ``config`` (the settings used, as JSON).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m vsigd grasp", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ckpt", required=True, help="a GraspEBM checkpoint (stage grasp_ebm)")
    p.add_argument("--pointcloud", required=True,
                   help="the object's points in metres: .npy, .npz, .ply, .xyz or .pcd")
    p.add_argument("--num", type=int, default=100, help="grasps to sample (default 100)")
    p.add_argument("--gropt", action="store_true",
                   help="refine with GrOpt (collision and pinch costs); needs --gripper-sdf")
    p.add_argument("--gripper-sdf", default=None, help="a GripperSDF checkpoint, for --gropt")
    p.add_argument("--critic", default=None,
                   help="a GraspCritic checkpoint (stage grasp_critic): rank the candidates by "
                        "its predicted success")
    p.add_argument("--mesh", default=None,
                   help="the object's mesh (metres, the cloud's frame): simulate every grasp")
    p.add_argument("--mass", type=float, default=None, help="kg, for --mesh (default: from "
                   "the simulator's density)")
    p.add_argument("--friction", type=float, default=None, help="for --mesh (default: the "
                   "simulator's)")
    p.add_argument("--out", required=True, help=".npz file to write")
    p.add_argument("--oversample", type=int, default=None,
                   help="sample this many candidates per grasp and keep the ones the cloud does "
                        "not rule out (vsigd.sampling.selection; default: the checkpoint's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=None,
                   help="torch CPU threads (default: torch's choice, one per core)")
    p.add_argument("--progress", action="store_true", help="show the sampler's progress bar")
    return p


def selection_override(oversample):
    if oversample is None:
        return None
    if oversample < 1:
        raise ValueError(f"--oversample must be a positive integer, got {oversample}")
    return {"oversample": oversample}


def _simulate(mesh_path, grasps, mass, friction):
    import trimesh

    try:
        from vsigd.sim import GraspSimulator
    except ImportError as e:
        raise ValueError(f"--mesh needs the grasp simulator vsigd.sim.GraspSimulator ({e})") from e
    try:
        mesh = trimesh.load(mesh_path, force="mesh")
    except Exception as e:  # trimesh raises many types for unreadable files
        raise ValueError(f"mesh {mesh_path} could not be read: {e}") from e
    result = GraspSimulator().evaluate(mesh, grasps, mass=mass, friction=friction)
    return np.asarray(result.success, dtype=bool)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    from vsigd.data.pointcloud_files import load_point_cloud
    from vsigd.grasping import GraspGenerator
    from vsigd.utils.files import atomic_path

    if args.num < 1:
        print(f"error: --num must be at least 1, got {args.num}", file=sys.stderr)
        return 1
    if args.gropt and not args.gripper_sdf:
        print("error: --gropt needs --gripper-sdf <GripperSDF checkpoint> (train one with "
              "python -m vsigd fit --config configs/gripper_sdf.yaml)", file=sys.stderr)
        return 1
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    try:
        points = load_point_cloud(args.pointcloud)
        generator = GraspGenerator.from_checkpoint(
            args.ckpt, args.gripper_sdf if args.gropt else None, device=args.device,
            selection=selection_override(args.oversample), critic=args.critic)
        grasps, energies = generator.generate(points, args.num, gropt=args.gropt,
                                              seed=args.seed, progress=args.progress)
        out = {"grasps": grasps, "energies": energies}
        if args.critic:
            out["success_prob"] = np.exp(-energies)
        if args.mesh:
            out["success"] = _simulate(args.mesh, grasps, args.mass, args.friction)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    config = {"ckpt": args.ckpt, "pointcloud": args.pointcloud, "num": args.num,
              "gropt": args.gropt, "gripper_sdf": args.gripper_sdf, "critic": args.critic,
              "seed": args.seed, "mesh": args.mesh,
              "sampler": dataclasses.asdict(generator.sampler),
              "gropt_config": dataclasses.asdict(generator.gropt),
              "selection": dataclasses.asdict(generator.selection)}
    out["config"] = np.array(json.dumps(config))
    with atomic_path(args.out, suffix=".npz") as tmp:
        np.savez(tmp, **out)
    if args.critic:
        line = (f"wrote {args.out}: {len(grasps)} grasps, critic success probability "
                f"{out['success_prob'].max():.2f} to {out['success_prob'].min():.2f}")
    else:
        line = (f"wrote {args.out}: {len(grasps)} grasps, energies {energies[0]:.3g} to "
                f"{energies[-1]:.3g}")
    if "success" in out:
        line += f", simulated success rate {out['success'].mean():.2f}"
    print(line)
    return 0
