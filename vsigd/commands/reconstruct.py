"""``python -m vsigd reconstruct``: a mesh from a point cloud with a trained ShapeVAE.

    python -m vsigd reconstruct --ckpt runs/shape_vae/checkpoints/last.ckpt \\
        --pointcloud scan.ply --out mesh.obj [--resolution 128] [--num-points 2048]
"""

from __future__ import annotations

import sys

import numpy as np

from vsigd import command_line as cl

# An encoder needs enough points to see a shape: below this the cloud says little about it.
MIN_POINTS = 32


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd reconstruct", __doc__)
    p.add_argument("--ckpt", required=True, help="a ShapeVAE checkpoint (stage shape_vae)")
    cl.add_pointcloud(p, required=True, what="the object to reconstruct")
    p.add_argument("--out", required=True, help="mesh file to write (.obj, .ply, .stl)")
    p.add_argument("--resolution", type=int, default=128,
                   help="marching-cubes grid per axis (128: ~1/64 of the object's size)")
    p.add_argument("--num-points", type=int, default=None,
                   help="subsample the cloud to this many points (default: use all)")
    cl.add_run_options(p, workers=False, progress=False)
    cl.add_device(p)
    return p


def main(argv=None) -> int:
    try:
        args = build_parser().parse(argv)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    from vsigd.data.pointcloud_files import load_point_cloud, validate_point_cloud
    from vsigd.shape.reconstruct import SurfaceExtractionError, reconstruct
    from vsigd.tasks.checkpoints import load_task
    from vsigd.utils.files import atomic_path

    try:
        points = validate_point_cloud(load_point_cloud(args.pointcloud), args.pointcloud,
                                      min_points=MIN_POINTS)
        if args.num_points and args.num_points < len(points):
            rng = np.random.default_rng(args.seed)
            points = points[rng.choice(len(points), args.num_points, replace=False)]
        task = load_task(args.ckpt, "shape_vae", map_location=args.device)
        mesh = reconstruct(task.net, points, args.resolution, args.device)
    except (OSError, ValueError, SurfaceExtractionError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    suffix = "." + args.out.rsplit(".", 1)[-1] if "." in args.out else ".obj"
    with atomic_path(args.out, suffix=suffix) as tmp:
        mesh.export(tmp)
    extent = mesh.extents.max()
    print(f"wrote {args.out}: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces, "
          f"{extent * 100:.1f} cm across, watertight={mesh.is_watertight}")
    return 0
