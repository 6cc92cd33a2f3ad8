"""``python -m vsigd grasp``: grasps for a point cloud or a depth image with a trained GraspEBM.

    python -m vsigd grasp --ckpt runs/grasp_ebm/checkpoints/last.ckpt --pointcloud scan.ply \\
        --num-grasps 100 [--gropt --gripper-sdf runs/gripper_sdf/checkpoints/last.ckpt] \\
        [--critic runs/grasp_critic/checkpoints/last.ckpt] [--mesh object.obj] --out grasps.npz

Writes ``grasps`` (N, 4, 4) T_obj_grasp in the cloud's frame (metres), ``energies`` (N,) (the
scores they are ranked by: the final energies, + GrOpt's cost with ``--gropt``; under selection
the grasps the cloud does not rule out first, each group lowest score first), with ``--critic``
the candidates ranked by the grasp critic instead (within the better half by energy,
``selection.critic_gate``; ``energies`` then hold minus the critic's log-probability of
success, and ``success_prob`` (N,) that probability), with ``--mesh`` also ``success`` (N,) from
the grasp simulator (and ``reason`` (N,), its verdict: success, slipped, ...), and ``config``
(the settings used, as JSON; the resolved command line is also written beside it as
``<out>.config.yaml``, which ``--config`` takes). ``--collision-cloud scene.ply`` (same frame
as the object's points: with a depth image and --camera-pose the world's, else the camera's):
the points the selection checks the open hand against instead of the object's, e.g. a scene
cloud from more cameras that
also sees the side this view misses; the model is conditioned on the object's points alone.
``--viewpoint X,Y,Z`` (the camera centre of a single-view cloud, in its frame; a depth image
gives its own): the selection also drops grasps that would start in the view's mirrored far
side, and GrOpt's collision cost sees it (vsigd.sampling.selection; ``--no-mirror`` guesses no
far side). The sampler's, the selection's and GrOpt's settings are the checkpoint's unless
overridden by ``key=value`` (``sampler.prune_sigma=0.16 selection.oversample=3``: faster, at
some SR; docs/journal, "A setting within 2.4 s") or a ``--config`` file.
``--view grasps.html`` and ``--render grasps.png`` also draw them (``python -m vsigd view``
does the same for a written file).

From a depth camera, instead of --pointcloud:

    python -m vsigd grasp --ckpt runs/grasp_ebm/checkpoints/last.ckpt --depth depth.png \\
        --intrinsics 615.2,615.4,321.7,238.9 --camera-pose T_world_camera.npy \\
        [--mask mask.png | --crop xmin,ymin,zmin,xmax,ymax,zmax] [--depth-scale 0.001] \\
        --out grasps.npz

The depth image (16-bit PNG or .npy; zero = no reading) becomes points in the OpenCV camera
frame (x right, y down, z forward). The object's points are the --mask's pixels, or those
inside --crop (metres; in the world frame with --camera-pose, else the camera frame), or else
the largest thing standing on the dominant plane (the table). --intrinsics takes fx,fy,cx,cy,
a ROS CameraInfo (.yaml/.json: K, width, height) or a K.json, in OpenCV's pixel convention
(the top-left pixel's centre at (0, 0); --pixel-convention corner for (0.5, 0.5)). With
--camera-pose (a rigid 4 x 4 T_world_camera of a z-up world, .npy/.txt/.json)
grasps are sampled in the world frame, as a model trained with rotate: z needs; without it in
the camera frame (with a warning for such a model). Then ``grasps`` are T_camera_grasp,
``grasps_world`` (with a pose) T_world_grasp, and ``points`` the object's points used (camera
frame); --mesh is taken in the frame the grasps were sampled in (the world's with a pose).
Grasps whose hand reaches below the table (the fitted plane, or with --camera-pose and a mask or
crop the level plane under the object) are dropped and resampled, unless --no-table-filter;
the config holds the plane (``table_plane``, camera frame) and how many were dropped.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from vsigd import command_line as cl


def build_parser() -> cl.CommandParser:
    p = cl.CommandParser("python -m vsigd grasp", __doc__)
    cl.add_generator_options(p, "refine with GrOpt (collision and pinch costs); needs "
                                "--gripper-sdf")
    cl.add_pointcloud(p, required=False, what="the object's points (or give --depth)")
    p.add_argument("--num-grasps", type=int, default=100, help="grasps to sample")
    p.add_argument("--out", required=True, help=".npz file to write")
    p.add_argument("--viewpoint", default=None, metavar="X,Y,Z",
                   help="with --pointcloud: the cloud is one camera's view from this centre "
                        "(metres, the cloud's frame); the selection also rejects grasps that "
                        "would start in its mirrored far side (a depth image gets it from the "
                        "camera)")
    p.add_argument("--mesh", default=None,
                   help="the object's mesh (metres, the cloud's frame; with --depth the camera's, "
                        "or the world's with --camera-pose): simulate every grasp")
    p.add_argument("--view", default=None, metavar="PAGE.html",
                   help="also write a 3D page of the grasps (one file, no network: open it from "
                        "disk); coloured by simulated outcome with --mesh, else by energy")
    p.add_argument("--render", default=None, metavar="PICTURE.png",
                   help="also write a PNG of the grasps from three sides, coloured as --view")
    cl.add_run_options(p, workers=False)
    depth = p.add_argument_group("depth camera input (instead of --pointcloud)")
    depth.add_argument("--depth", default=None,
                       help="a depth image: 16-bit PNG or .npy (H, W), zero = no reading")
    depth.add_argument("--intrinsics", default=None,
                       help="the depth camera's fx,fy,cx,cy (pixels), or a ROS CameraInfo "
                            "(.yaml / .json: K, width, height) or a .json with K; required "
                            "with --depth")
    depth.add_argument("--pixel-convention", default="opencv", choices=("opencv", "corner"),
                       help="where the intrinsics put the top-left pixel's centre: opencv "
                            "(0, 0), as OpenCV and ROS CameraInfo; corner (0.5, 0.5), as "
                            "OpenGL renderers")
    depth.add_argument("--mask", default=None,
                       help="PNG or .npy of the depth image's size, nonzero on the object "
                            "(default: --crop, else the largest thing on the table plane)")
    depth.add_argument("--depth-scale", type=float | None, default=None,
                       help="metres per depth unit (default: by the image's type, 0.001 for "
                            "integer depth (millimetres, as 16-bit PNGs of RealSense, Kinect "
                            "and ZED hold) and 1 for float depth (metres); TUM RGB-D PNGs: "
                            "0.0002)")
    depth.add_argument("--camera-pose", default=None,
                       help="4 x 4 T_world_camera (.npy, .txt or .json) of a z-up world: grasps "
                            "are sampled in the world frame and written in both")
    depth.add_argument("--crop", default=None, metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
                       help="keep the points inside this box, metres (world frame with "
                            "--camera-pose, else camera frame)")
    depth.add_argument("--instances", default=None,
                       help="with --scene: an instance mask (single-channel PNG or .npy of the "
                            "depth image's size, one integer id per object, 0 elsewhere) "
                            "instead of clustering the points on the table")
    cl.flag(depth, "table-filter", True,
            "drop grasps whose hand reaches below the table plane and sample more in their "
            "place (--no-table-filter keeps them)")
    scene = p.add_argument_group("scenes of several objects")
    cl.flag(scene, "scene", False,
            "grasps for every object on the table, not the largest only (--num-grasps each), "
            "checked against the table and the other objects and ranked across them; of a "
            "--depth image, or of a --pointcloud of a scene in a z-up world frame")
    cl.flag(scene, "scene-check", True,
            "with --scene: drop grasps that reach below the table or hold another object's "
            "points in the open hand or between the fingers")
    expert = p.add_argument_group("more inputs")
    expert.add_argument("--collision-cloud", default=None, metavar="CLOUD",
                        help="points the selection checks the open hand against instead of the "
                             "object's (e.g. a scene cloud from more cameras; the frame the "
                             "grasps are sampled in)")
    cl.flag(expert, "mirror", True,
            "guess the far side of a view by mirroring (--no-mirror: the selection and GrOpt "
            "see the points alone, as without --viewpoint; for --depth too)")
    cl.add_object_physics(expert, "the simulator's: mass from the volume at its density")
    expert.add_argument("--threads", type=int | None, default=None,
                        help="torch CPU threads (default: torch's choice, one per core)")
    cl.add_sampling_settings(p)
    return p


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
    return np.asarray(result.success, dtype=bool), np.asarray(result.reason, dtype=str)


DEPTH_OPTIONS = ("intrinsics", "mask", "depth_scale", "camera_pose", "crop", "instances")


def input_error(args) -> str | None:
    """What is wrong with the choice of input (--pointcloud or --depth and its options)."""
    if args.pointcloud and args.depth:
        return "give one of --pointcloud and --depth, not both"
    if not args.pointcloud and not args.depth:
        return ("give the object as --pointcloud <cloud file>, or as --depth <depth image> "
                "--intrinsics fx,fy,cx,cy")
    if args.depth and not args.intrinsics:
        return ("--depth needs --intrinsics: the depth camera's fx,fy,cx,cy in pixels, or a "
                "K.json (from the camera's calibration or SDK)")
    given = [f"--{o.replace('_', '-')}" for o in DEPTH_OPTIONS if getattr(args, o) is not None]
    given += [] if args.table_filter else ["--no-table-filter"]
    given += [] if args.pixel_convention == "opencv" else ["--pixel-convention"]
    if args.pointcloud and given:
        return f"{', '.join(given)} apply to --depth only; a --pointcloud is used as it is"
    if args.instances and not (args.scene and args.depth):
        return "--instances goes with --scene and --depth (the mask's pixels are the image's)"
    if args.scene and (args.mask or args.crop or args.collision_cloud):
        return ("--scene finds every object itself (or takes --instances): --mask, --crop and "
                "--collision-cloud are for one object")
    if args.depth and args.viewpoint is not None:
        return ("--viewpoint applies to --pointcloud only: a depth image's viewpoint is its "
                "camera's centre, taken from --camera-pose")
    return None


def depth_inputs(args) -> dict:
    """The keyword arguments of GraspGenerator.generate_from_depth from the command's files."""
    from vsigd.data import camera
    from vsigd.data.segmentation import parse_crop

    depth = camera.load_depth_image(args.depth)
    scale = args.depth_scale if args.depth_scale is not None else camera.auto_depth_scale(depth)
    pose = camera.load_camera_pose(args.camera_pose) if args.camera_pose else None
    # read in the given convention, handed on in OpenCV's (the default of what takes them)
    k = camera.load_intrinsics(args.intrinsics, args.pixel_convention, depth.shape)
    return {"depth": depth, "intrinsics": k,
            "mask": camera.load_mask(args.mask) if args.mask else None, "depth_scale": scale,
            "camera_pose": pose, "crop": parse_crop(args.crop) if args.crop else None}


def generate_from_depth(generator, inputs: dict, args, extra: dict | None = None):
    """generator.generate_from_depth (``extra``: more of generate's keyword arguments), its
    frame and table warnings printed as the command's own."""
    import warnings

    from vsigd.grasping import FrameWarning, TableWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FrameWarning)
        warnings.simplefilter("always", TableWarning)
        result = generator.generate_from_depth(**inputs, num=args.num_grasps, seed=args.seed,
                                               progress=args.progress,
                                               table_clearance=args.table_filter,
                                               **(extra or {}))
    for w in caught:
        if issubclass(w.category, FrameWarning | TableWarning):
            print(f"warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return result


def depth_config(args, inputs: dict, table_plane, table_dropped: int) -> dict:
    """The depth options as used, and the table the grasps were kept clear of (camera frame)
    and how many were dropped under it, for the output's config."""
    segmentation = ("instances" if args.instances else "mask" if args.mask else
                    "crop" if args.crop else "table plane")
    plane = None if table_plane is None else {
        "normal": np.asarray(table_plane[0]).tolist(), "offset": float(table_plane[1])}
    return {"depth": args.depth, "intrinsics": inputs["intrinsics"].tolist(),
            "pixel_convention": args.pixel_convention,  # the given one's; intrinsics: OpenCV
            "table_filter": args.table_filter, "table_plane": plane,
            "table_dropped": table_dropped,
            "mask": args.mask, "depth_scale": inputs["depth_scale"],
            "depth_scale_auto": args.depth_scale is None, "camera_pose": args.camera_pose,
            "T_world_camera": None if inputs["camera_pose"] is None
            else inputs["camera_pose"].tolist(),
            "crop": None if inputs["crop"] is None else inputs["crop"].ravel().tolist(),
            "instances": args.instances,
            "segmentation": segmentation + (" + crop" if args.mask and args.crop else ""),
            "frame": "world" if args.camera_pose else "camera"}


def generate_for_scene(generator, inputs: dict | None, points, args, extra: dict):
    """generator.generate_for_scene of the depth image (``inputs``), else
    generate_for_scene_cloud of the cloud ``points``."""
    common = {"num": args.num_grasps, "seed": args.seed, "progress": args.progress,
              "scene_check": args.scene_check, **extra}
    if inputs is None:
        return generator.generate_for_scene_cloud(points, **common)
    from vsigd.data.camera import load_instances

    return generator.generate_for_scene(
        inputs["depth"], inputs["intrinsics"], depth_scale=inputs["depth_scale"],
        camera_pose=inputs["camera_pose"],
        instances=load_instances(args.instances) if args.instances else None, **common)


def scene_outputs(result) -> dict:
    """The arrays of a scene's grasp file: the grasps (camera frame, or the cloud's), by object
    (``object_ids``), and the objects' points (``points``, the same frame; ``point_ids``)."""
    out = {"grasps": result.grasps_camera, "energies": result.energies,
           "object_ids": result.object_ids,
           "points": np.concatenate(result.objects.clouds),
           "point_ids": np.concatenate([np.full(len(c), i) for i, c in
                                        zip(result.objects.ids, result.objects.clouds,
                                            strict=True)])}
    if result.grasps_world is not None:
        out["grasps_world"] = result.grasps_world
    return out


def scene_config(result, checked: bool) -> dict:
    """What the output's config says of a scene: the objects served (their points and grasps),
    those left out and why, and what the scene check dropped."""
    ids = result.object_ids.tolist()
    return {"objects": {str(i): {"points": len(c), "grasps": ids.count(i),
                                 "dropped_by_scene_check": result.scene_rejected[i]}
                        for i, c in zip(result.objects.ids, result.objects.clouds, strict=True)},
            "skipped": {str(i): why for i, why in result.objects.skipped.items()},
            "scene_check": checked}


def main(argv=None) -> int:
    from vsigd.data.pointcloud_files import load_point_cloud
    from vsigd.grasping import GraspGenerator, viewpoint_array
    from vsigd.utils.files import atomic_path

    parser = build_parser()
    try:
        args = parser.parse(argv)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if args.num_grasps < 1:
        print(f"error: --num-grasps must be at least 1, got {args.num_grasps}", file=sys.stderr)
        return 1
    problem = input_error(args)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 1
    if cl.gropt_enabled(args) and not args.gripper_sdf:
        print("error: --gropt needs --gripper-sdf <GripperSDF checkpoint> (train one with "
              "python -m vsigd fit --config configs/gripper_sdf.yaml)", file=sys.stderr)
        return 1
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    try:
        inputs = depth_inputs(args) if args.depth else None
        points = load_point_cloud(args.pointcloud) if inputs is None else None
        extra = ({"collision_points": load_point_cloud(args.collision_cloud)}
                 if args.collision_cloud else {})
        viewpoint = viewpoint_array(args.viewpoint) if args.viewpoint is not None else None
        if not args.mirror:  # no camera centre: nothing is mirrored
            extra["viewpoint"] = None
        elif viewpoint is not None:
            extra["viewpoint"] = viewpoint
        refine = cl.gropt_enabled(args)
        generator = GraspGenerator.from_checkpoint(
            args.ckpt, args.gripper_sdf if refine else None, critic=args.critic,
            device=args.device, overrides={**cl.sampling_overrides(args), "gropt.enabled": refine})
        if args.scene:
            result = generate_for_scene(generator, inputs, points, args, extra)
            out = scene_outputs(result)
            grasps, energies = out["grasps"], out["energies"]
        elif inputs is None:
            grasps, energies = generator.generate(points, args.num_grasps, seed=args.seed,
                                                  progress=args.progress, **extra)
            out = {"grasps": grasps, "energies": energies}
        else:
            result = generate_from_depth(generator, inputs, args, extra)
            grasps, energies = result.grasps_camera, result.energies
            out = {"grasps": grasps, "energies": energies, "points": result.points_camera}
            if result.grasps_world is not None:
                out["grasps_world"] = result.grasps_world
        if args.critic:
            out["success_prob"] = np.exp(-energies)
        if args.mesh:  # in the frame the grasps were sampled in
            out["success"], out["reason"] = _simulate(
                args.mesh, out.get("grasps_world", grasps), args.mass, args.friction)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    config = {"ckpt": args.ckpt, "pointcloud": args.pointcloud, "num_grasps": args.num_grasps,
              "gropt": refine, "gripper_sdf": args.gripper_sdf, "critic": args.critic,
              "seed": args.seed, "mesh": args.mesh, "collision_cloud": args.collision_cloud,
              "viewpoint": None if viewpoint is None else viewpoint.tolist(),
              "mirror": args.mirror, "settings": generator.settings.to_dict()}
    if args.scene:
        config["scene"] = scene_config(result, args.scene_check)
    if inputs is not None:
        plane = result.objects.table_plane if args.scene else result.table_plane
        config.update(depth_config(args, inputs, plane,
                                   0 if args.scene else result.table_dropped))
    out["config"] = np.array(json.dumps(config))
    with atomic_path(args.out, suffix=".npz") as tmp:
        np.savez(tmp, **out)
    cl.save_config(parser, args, Path(args.out).with_suffix(".config.yaml"))
    if not len(grasps):
        line = f"wrote {args.out}: no grasp"
    elif args.critic:
        line = (f"wrote {args.out}: {len(grasps)} grasps, critic success probability "
                f"{out['success_prob'].max():.2f} to {out['success_prob'].min():.2f}")
    else:
        line = (f"wrote {args.out}: {len(grasps)} grasps, energies {energies[0]:.3g} to "
                f"{energies[-1]:.3g}")
    if "success" in out:
        line += f", simulated success rate {out['success'].mean():.2f}"
    if args.scene:
        scene = config["scene"]
        line += (f"; {len(scene['objects'])} objects ("
                 + ", ".join(f"{i}: {o['grasps']}" for i, o in scene["objects"].items()) + ")")
        for i, why in scene["skipped"].items():
            print(f"warning: object {i} left out: {why}", file=sys.stderr)
    print(line)
    if args.view or args.render:
        from vsigd.plots.grasp_files import write_views

        try:  # the cloud the generator used: the loaded one, else the file's depth points
            for path in write_views(args.out, points, args.mesh, args.view, args.render):
                print(f"wrote {path}")
        except (OSError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
    return 0
