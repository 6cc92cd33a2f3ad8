"""``python -m vsigd simulate``: run the simulated grasp test on one object's grasps.

    python -m vsigd simulate --grasps ../shared/data/acronym/grasps/Mug_...h5 \\
        --mesh-root ../shared/data/acronym --workers 2 --out runs/sim/mug.json
    python -m vsigd simulate --mesh obj.obj --scale 0.01 --grasps grasps.npy --out sim.json
    python -m vsigd simulate ... sim.protocol=lift   # SE(3)-DiF's lift test, not the shake
    python -m vsigd simulate ... sim.finger_force_per_kg=200 --print_config

``--grasps`` takes an ACRONYM .h5 (``grasps/transforms``; the mesh, scale, mass and friction
default to the file's own ``object/*`` entries, the mesh resolved against ``--mesh-root``), a
.npy (N, 4, 4) array or a .npz holding ``grasps`` (and optionally ``labels``). Where the file
carries FleX labels the agreement with them is printed and saved too. The JSON (written
atomically) holds the summary, the per-grasp verdicts and the simulator's settings used; the
resolved command line goes beside it (``<out>.config.yaml``, which ``--config`` takes).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from vsigd import command_line as cl
from vsigd.sim import GraspSimulator
from vsigd.sim.agreement import agreement, format_agreement
from vsigd.sim.inputs import load_mesh, read_grasps
from vsigd.utils.files import write_json_atomic


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd simulate", __doc__)
    p.add_argument("--grasps", required=True, help="ACRONYM .h5, .npy (N, 4, 4) or .npz")
    p.add_argument("--mesh", default=None, help="object mesh (default for an .h5: its object/file)")
    p.add_argument("--mesh-root", default=".", help="folder that ACRONYM's object/file is "
                   "relative to (default: the current folder)")
    p.add_argument("--out", required=True, help="JSON file for the results")
    p.add_argument("--limit", type=int | None, default=None, help="simulate only N grasps")
    cl.add_run_options(p, seed=False)
    more = p.add_argument_group("the object and the draw")
    more.add_argument("--scale", type=float | None, default=None,
                      help="mesh units -> metres (default for an .h5: its object/scale, else 1)")
    cl.add_object_physics(more, "the grasp file's, else the simulator's")
    more.add_argument("--sample-seed", type=int | None, default=None,
                      help="with --limit: a seeded random subset instead of the first N")
    cl.add_sim_settings(p)
    return p


def select(n: int, limit: int | None, seed: int | None) -> np.ndarray:
    if limit is None or limit >= n:
        return np.arange(n)
    if limit < 1:
        raise ValueError(f"--limit: expected a positive number, got {limit}")
    if seed is None:
        return np.arange(limit)
    return np.sort(np.random.default_rng(seed).choice(n, size=limit, replace=False))


def _finite_or_none(values: np.ndarray) -> list:
    """JSON has no NaN: grasps that were not simulated get null."""
    return [float(v) if np.isfinite(v) else None for v in values]


def run(args) -> int:
    config = cl.sim_config(args)
    grasp_file = read_grasps(args.grasps)
    if args.mesh:
        mesh_path = Path(args.mesh)
    elif grasp_file.mesh_file:
        mesh_path = Path(args.mesh_root) / grasp_file.mesh_file
    else:
        raise ValueError(f"--mesh: required, {args.grasps} does not name its mesh")
    scale = args.scale if args.scale is not None else (grasp_file.scale or 1.0)
    mesh = load_mesh(mesh_path, scale)
    mass = args.mass if args.mass is not None else grasp_file.mass
    friction = args.friction if args.friction is not None else grasp_file.friction
    index = select(len(grasp_file.transforms), args.limit, args.sample_seed)

    result = GraspSimulator(config).evaluate(mesh, grasp_file.transforms[index], mass=mass,
                                             friction=friction, workers=args.workers,
                                             progress=args.progress)
    summary = result.to_dict()
    print(f"{mesh_path.name} ({config.protocol}): {len(index)} grasps, success rate "
          f"{result.success_rate:.3f} "
          f"({', '.join(f'{k} {v}' for k, v in summary['counts'].items() if v)}) in "
          f"{summary['timings']['total_s']:.1f} s")
    out = {
        "mesh": str(mesh_path), "scale": scale, "mass": mass, "friction": friction,
        "grasps_file": str(args.grasps), "indices": index, "summary": summary,
        "success": result.success, "reason": result.reason.tolist(),
        "object_motion_closing": _finite_or_none(result.object_motion_closing),
        "object_motion_shaking": _finite_or_none(result.object_motion_shaking),
        "config": config.to_dict(),
    }
    if grasp_file.labels is not None:
        agree = agreement(result.success, grasp_file.labels[index])
        print("agreement with the file's FleX labels:")
        print(format_agreement(agree))
        out["agreement"] = agree
    write_json_atomic(args.out, out)
    print(f"wrote {args.out}")
    return 0


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse(argv)
        code = run(args)
        cl.save_config(parser, args, Path(args.out).with_suffix(".config.yaml"))
        return code
    except (ValueError, FileNotFoundError, TypeError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
