"""The Python API: grasps for a point cloud, for use on a robot or in an evaluation.

    from vsigd.grasping import GraspGenerator

    generator = GraspGenerator.from_checkpoint("runs/grasp_ebm/checkpoints/last.ckpt",
                                               gripper_sdf="runs/gripper_sdf/checkpoints/last.ckpt",
                                               overrides={"gropt.enabled": True})
    grasps, energies = generator.generate(points, num=100)
    # grasps: (100, 4, 4) T_obj_grasp in the cloud's frame (metres), best first: grasps the
    # cloud does not rule out (vsigd.sampling.selection) first, each group by energy

How they are drawn is ``generator.settings`` (vsigd.sampling.settings.GraspSettings: the
sampler's, the selection's and GrOpt's settings, the checkpoint's unless overridden), the same
object the commands build from their config and ``key=value`` overrides; one call can draw
differently with ``generate(..., settings=generator.settings.override({...}))``.

Frames: a model trained with ``rotate: z`` (configs/grasp_ebm.yaml, the default) has seen its
objects turned about the vertical only, so give it clouds in a gravity-aligned frame with z up
(a robot's world or base frame; a camera cloud moved by the camera's pose); a model trained with
``rotate: true`` takes clouds in any frame.

From a depth camera: ``generate_from_depth`` turns a depth image into the object's points
(vsigd.data.camera, vsigd.data.segmentation when no mask is given) and samples grasps for them:

    result = generator.generate_from_depth(depth, (fx, fy, cx, cy), mask=mask,
                                           depth_scale=0.001, camera_pose=T_world_camera)
    result.grasps_camera  # (num, 4, 4) T_camera_grasp, OpenCV camera frame (z forward)
    result.grasps_world   # (num, 4, 4) T_world_grasp = T_world_camera @ T_camera_grasp
    result.energies       # (num,) scores, as generate's
    result.points_camera  # (P, 3) the object's points the grasps were sampled for

With a camera pose the grasps are sampled in the world frame (the cloud moved by the pose), as a
``rotate: z`` model needs; without one they are sampled in the camera frame, ``grasps_world``
is None, and a ``rotate: z`` model gets a FrameWarning.

The model is conditioned on the object's points only, not the table, so some of its candidates
come from under it. Where the table is known, ``result.table_plane`` (normal, offset) in the
camera frame -- fitted by the segmentation, else with a camera pose the world's level plane under
the object's lowest points -- is the sampler's support plane: the selection keeps the hand above
it and GrOpt's table cost lifts candidates off it (``generate(..., support_plane=...)`` does the
same for a cloud); grasps whose hand still reaches below it are dropped and more are sampled in
their place (``table_clearance=False`` keeps them; ``result.table_dropped`` counts them).

``generate`` also takes a list of clouds and then samples all objects in one batch, returning
(B, num, 4, 4) grasps and (B, num) energies.

With a grasp critic (vsigd.tasks.grasp_critic), the candidates are ranked by its predicted
success instead (within the better half by energy: ``{"selection.critic_gate": 1.0}`` lets it
order them all), its -log P(success) x ``critic_guidance`` joins the noise-free steps' cost
(``{"critic_guidance": 0}`` ranks only), and the scores are minus its log-probability:

    generator = GraspGenerator.from_checkpoint("runs/grasp_ebm/checkpoints/last.ckpt",
                                               critic="runs/grasp_critic/checkpoints/last.ckpt")
    grasps, scores = generator.generate(points, num=100)  # P(success) = exp(-scores)
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings

import numpy as np

from vsigd.data.pointcloud_files import validate_point_cloud
from vsigd.geometry import gripper
from vsigd.geometry.transforms import invert, plane_in_frame, transform_points
from vsigd.sampling.grasp_sampler import sample_grasps
from vsigd.sampling.selection import TABLE_MARGIN_M
from vsigd.sampling.settings import CRITIC_GUIDANCE, GraspRequest, GraspSettings

__all__ = ["CRITIC_GUIDANCE", "DepthGrasps", "GraspGenerator", "SceneGrasps", "clears_table"]

# An encoder needs enough points to see a shape (vsigd.commands.reconstruct uses the same floor).
MIN_POINTS = 32
# Rounds that refill dropped grasps sample 2x, then 4x the grasps asked for: where fewer than a
# quarter clear the table, the plane, the pose or the model is at fault, not the sample size.
MAX_TABLE_OVERSAMPLE = 4
# GrOpt's table cost for an object none of whose grasps clears the table (a knife lying flat):
# drawn once more with it, as the last resort (it costs SR where grasps clear anyway: GrOpt's
# gamma_table, off by default); the collision cost's weight
TABLE_RESCUE_GAMMA = 200.0


class FrameWarning(UserWarning):
    """Grasps sampled in a frame the model was not trained for (a camera frame for a model
    that has seen z-up objects only)."""


class TableWarning(UserWarning):
    """Fewer grasps than asked for keep the hand clear of the table."""


@dataclasses.dataclass
class DepthGrasps:
    """Grasps for a depth image (``GraspGenerator.generate_from_depth``), best first."""

    grasps_camera: np.ndarray  # (num, 4, 4) T_camera_grasp, metres, OpenCV camera frame
    grasps_world: np.ndarray | None  # (num, 4, 4) T_world_grasp; None without a camera pose
    energies: np.ndarray  # (num,) the scores they are ranked by, as generate's
    points_camera: np.ndarray  # (P, 3) the object's points they were sampled for, camera frame
    # the table as (normal, offset), camera frame: points @ normal + offset is the height above it
    table_plane: tuple[np.ndarray, float] | None = None
    table_dropped: int = 0  # grasps ranked above the last one returned, dropped under the table


@dataclasses.dataclass
class SceneGrasps:
    """Grasps for the objects of a scene (``GraspGenerator.generate_for_scene``), best first
    across the objects."""

    grasps_camera: np.ndarray  # (N, 4, 4) T_camera_grasp, metres, OpenCV camera frame
    grasps_world: np.ndarray | None  # (N, 4, 4) T_world_grasp; None without a camera pose
    object_ids: np.ndarray  # (N,) the id of the object each grasp is for (objects.ids)
    energies: np.ndarray  # (N,) the scores they are ranked by, as generate's
    objects: object  # vsigd.data.scene_segmentation.SceneObjects: clouds (camera frame), ids,
    # the table plane, the objects left out and why
    scene_rejected: dict  # object id -> its sampled grasps the scene check dropped


def clears_table(grasps_camera: np.ndarray, plane, margin: float = TABLE_MARGIN_M) -> np.ndarray:
    """(N,) bool: the grasps (N, 4, 4) T_camera_grasp whose open Panda hand (palm, fingers and
    the closing region) lies nowhere more than ``margin`` below the table ``plane``."""
    normal, offset = plane
    return gripper.lowest_heights(grasps_camera, normal, offset) >= -margin


class GraspGenerator:
    """The networks of grasp inference (a GraspEBM's energy, optionally a GripperSDF for GrOpt
    and a grasp critic) and the settings they are sampled with."""

    def __init__(self, task, gripper_sdf=None, critic=None, settings: GraspSettings | None = None,
                 training_rotation: str | None = None):
        """``task``: a trained vsigd.tasks.grasp_ebm.GraspEBMTask; ``gripper_sdf``: a
        GripperSDFNet (needed for GrOpt); ``critic``: a trained
        vsigd.tasks.grasp_critic.GraspCriticTask that ranks the candidates (unless
        ``settings.use_critic`` is False); ``settings``: how grasps are drawn (default: the
        task's, ``task.settings``); ``training_rotation``: the ``rotate`` of the task's training
        data (one of vsigd.data.items.ROTATIONS, None when unknown), which says the frames it
        can take."""
        self.training_rotation = training_rotation
        self.task = task  # in eval mode while it samples (evaluation_mode)
        self.gripper_sdf = gripper_sdf.eval() if gripper_sdf is not None else None
        self.critic = critic.eval() if critic is not None else None
        self.settings = settings or task.settings

    @classmethod
    def from_checkpoint(cls, ckpt, gripper_sdf=None, critic=None, device: str = "cpu",
                        overrides: dict | None = None) -> GraspGenerator:
        """Load a GraspEBM checkpoint (and a GripperSDF checkpoint for GrOpt, a GraspCritic
        checkpoint to rank the candidates); ``overrides`` change the checkpoint's settings by
        dotted name, e.g. {"gropt.enabled": True, "sampler.num_levels": 30}
        (GraspSettings.override)."""
        from vsigd.tasks.checkpoints import load_task, training_rotation

        task = load_task(ckpt, "grasp_ebm", map_location=device).to(device)
        sdf = None
        if gripper_sdf is not None:
            sdf = load_task(gripper_sdf, "gripper_sdf", map_location=device).to(device).net
        if critic is not None:
            critic = load_task(critic, "grasp_critic", map_location=device).to(device)
        return cls(task, sdf, critic, task.settings.override(overrides), training_rotation(ckpt))

    def generate(self, points, num: int = 100, settings: GraspSettings | None = None,
                 seed: int = 0, viewpoint=None, collision_points=None, energy_model=None,
                 progress: bool = False, support_plane=None, obstacle_points=None):
        """Sample ``num`` grasps for a cloud (P, 3) in metres, or for a list of clouds.

        Returns (grasps, scores): (num, 4, 4) T_obj_grasp in the cloud's frame and (num,)
        scores, best first (feasible grasps first under selection); (B, num, 4, 4) and
        (B, num) for a list of B clouds. Scores are the final energies (+ GrOpt's cost when it
        refines), or with the generator's critic (and ``settings.use_critic``) minus the
        critic's log-probability of success, by which the candidates are then ranked.
        ``settings``: how they are drawn (default: ``self.settings``).
        ``energy_model`` replaces the network's conditioned energy (e.g. the oracle of
        vsigd.sampling.oracle) under the same sampler, selection and GrOpt.
        ``collision_points`` (a cloud, or one per cloud, in the same frame): what the
        selection checks the open hand against instead of the object's points, e.g. a scene
        cloud from more cameras that also sees the side facing away from this view; the model
        is still conditioned on ``points`` alone.
        ``viewpoint`` (the camera centre (3,) in the cloud's frame, or one per cloud, None for
        a cloud that is not a single view): the cloud is one camera's view, and the selection
        also rejects grasps that would start in its mirrored far side, which GrOpt's costs see
        too (vsigd.sampling.selection; ``collision_points``, which see that side, replace the
        guess).
        ``support_plane`` ((normal (3,), offset) in the cloud's frame, the object on the side of
        ``x @ normal + offset > 0``, or one per cloud, None for a cloud on no known table): the
        table the object stands on, which the selection keeps the hand above (up to
        ``selection.table_margin``) and GrOpt's table cost lifts candidates off.
        ``obstacle_points`` (a cloud, or one per cloud, in the same frame; None for none): other
        objects beside it, whose points the selection keeps out of the open hand and from
        between the fingers (``generate_for_scene`` gives each object its neighbours).
        """
        single = not isinstance(points, list | tuple)
        clouds = [points] if single else list(points)
        if not clouds:
            raise ValueError("generate: no point clouds given")
        if isinstance(num, bool) or not isinstance(num, int | np.integer) or num < 1:
            raise ValueError(f"num: the number of grasps must be a positive integer, got {num!r}")
        clouds = [validate_point_cloud(c, "point cloud" if single else f"point cloud {i}",
                                       min_points=MIN_POINTS) for i, c in enumerate(clouds)]
        collision_clouds = None
        if collision_points is not None:
            given = [collision_points] if single else list(collision_points)
            # one per cloud (the sampler checks the count); no size limit: a scene may be wider
            # than one object
            collision_clouds = [validate_point_cloud(c, "collision points" if single else
                                                     f"collision points {i}",
                                                     max_extent=float("inf"))
                                for i, c in enumerate(given)]
        viewpoints = None
        if viewpoint is not None:
            given = [viewpoint] if single else list(viewpoint)
            if len(given) != len(clouds):
                raise ValueError(f"viewpoint: expected one per cloud ({len(clouds)}), got "
                                 f"{len(given)}")
            viewpoints = [None if v is None else viewpoint_array(v) for v in given]
        planes = None
        if support_plane is not None:
            planes = [support_plane] if single else list(support_plane)
        obstacles = None
        if obstacle_points is not None:
            given = [obstacle_points] if single else list(obstacle_points)
            obstacles = [None if c is None or not len(c) else
                         validate_point_cloud(c, f"obstacle points {i}", max_extent=float("inf"))
                         for i, c in enumerate(given)]
        request = GraspRequest(clouds, int(num), settings or self.settings, seed, viewpoints,
                               collision_clouds, support_planes=planes,
                               obstacle_clouds=obstacles, progress=progress)
        with evaluation_mode(self.task):
            grasps, energies = sample_grasps(
                energy_model or self.task.conditioned_energy(averaged=True), request,
                self.task.translation_scale, self.gripper_sdf, self.critic, self.task.device)
        return (grasps[0], energies[0]) if single else (grasps, energies)

    def generate_from_depth(self, depth, intrinsics, mask=None, depth_scale: float = 1.0,
                            camera_pose=None, crop=None, num: int = 100,
                            table_clearance: bool = True, pixel_convention: str = "opencv",
                            **generate_kwargs) -> DepthGrasps:
        """Sample ``num`` grasps for the object a depth camera sees.

        ``depth``: (H, W), times ``depth_scale`` in metres (0.001 for the millimetres of a
        uint16 PNG), zero or non-finite for no reading; ``intrinsics``: (fx, fy, cx, cy) or a
        3 x 3 K, in OpenCV's pixel convention (the top-left pixel's centre at (0, 0), as ROS
        CameraInfo; ``pixel_convention="corner"`` for (0.5, 0.5), vsigd.data.camera);
        ``mask``: (H, W), nonzero on the object's pixels; ``camera_pose``: the 4 x 4
        T_world_camera of a z-up, gravity-aligned world; ``crop``: (xmin, ymin, zmin, xmax,
        ymax, zmax) metres, a box around the object (world frame with a pose, else camera
        frame). Without ``mask`` and ``crop`` the object is the largest thing standing on the
        dominant plane (vsigd.data.segmentation). ``table_clearance``: drop the grasps whose
        hand reaches below the table (where one is known: the fitted plane, else with a pose the
        level plane under the object) and sample more in their place, with a TableWarning when
        fewer than ``num`` remain. ``generate_kwargs`` go to ``generate`` (``seed`` also seeds
        the plane fit); its ``viewpoint`` defaults to the camera's centre, so the selection
        checks the view's mirrored far side.
        """
        from vsigd.data.camera import camera_pose_matrix, depth_to_points
        from vsigd.data.segmentation import level_plane_under, object_points

        pose = None if camera_pose is None else camera_pose_matrix(camera_pose)
        points = depth_to_points(depth, intrinsics, mask=mask, depth_scale=depth_scale,
                                 convention=pixel_convention)
        plane = None
        if mask is None or crop is not None:
            points, plane = object_points(points, pose, crop, seed=generate_kwargs.get("seed", 0))
        if len(points) < MIN_POINTS:
            raise ValueError(f"depth: {len(points)} points on the object, fewer than the "
                             f"{MIN_POINTS} the model needs (the object is small or far in the "
                             "image: a tighter mask or crop, or a closer, finer camera)")
        if plane is None and pose is not None:  # a mask or a crop: no table was fitted
            plane = level_plane_under(points, pose)
        if pose is None and self.training_rotation == "z":
            warnings.warn("the model was trained on objects turned about a vertical z "
                          "only (rotate: z), but without a camera pose its cloud comes in "
                          "the camera's frame (z forward): give the camera pose "
                          "T_world_camera of a z-up world (--camera-pose) for grasps it "
                          "was trained for", FrameWarning, stacklevel=2)
        # with a pose, sampled in the world's frame; else in the camera's
        T_cloud_camera = np.eye(4) if pose is None else pose
        # one camera's view: the selection mirrors its far side from the camera's centre
        generate_kwargs.setdefault("viewpoint", T_cloud_camera[:3, 3])
        if table_clearance and plane is not None:  # the sampler steers the hand off it
            generate_kwargs.setdefault("support_plane", plane_in_frame(plane, T_cloud_camera))
        grasps, energies, dropped = self._generate_clear(
            transform_points(T_cloud_camera, points), num, invert(T_cloud_camera),
            plane if table_clearance else None, generate_kwargs)
        return DepthGrasps(invert(T_cloud_camera) @ grasps, None if pose is None else grasps,
                           energies, points, plane, dropped)

    def generate_for_scene(self, depth, intrinsics, instances=None, depth_scale: float = 1.0,
                           camera_pose=None, num: int = 20, scene_check: bool = True,
                           pixel_convention: str = "opencv", **generate_kwargs) -> SceneGrasps:
        """Sample up to ``num`` grasps for each object a depth camera sees on a table.

        The objects are ``instances``' ids (an (H, W) integer mask, 0 for no object) or the
        clusters standing on the table (vsigd.data.scene_segmentation; ``depth``,
        ``intrinsics``, ``depth_scale``, ``camera_pose`` and ``pixel_convention`` as
        ``generate_from_depth``). All objects are sampled in one batch, each with the table as
        its support plane and the other objects' points as obstacles, so the selection ranks
        the grasps that hit neither first; with ``scene_check`` the grasps that still do (the
        table by more than ``selection.table_margin``, a neighbour's points in the open hand
        or between the fingers) are dropped. The rest are ranked across the objects by their
        scores. ``generate_kwargs`` go to ``generate`` (``seed`` also seeds the plane fit).
        """
        from vsigd.data.camera import camera_pose_matrix
        from vsigd.data.scene_segmentation import scene_objects

        pose = None if camera_pose is None else camera_pose_matrix(camera_pose)
        objects = scene_objects(depth, intrinsics, instances, pose, depth_scale,
                                pixel_convention, seed=generate_kwargs.get("seed", 0))
        T_cloud_camera = np.eye(4) if pose is None else pose
        # one camera's views: the selection mirrors each object's far side from its centre
        generate_kwargs.setdefault("viewpoint", [T_cloud_camera[:3, 3]] * len(objects.clouds))
        return self._grasps_for_objects(objects, T_cloud_camera, pose is not None, num,
                                        scene_check, generate_kwargs)

    def generate_for_scene_cloud(self, points, num: int = 20, scene_check: bool = True,
                                 **generate_kwargs) -> SceneGrasps:
        """``generate_for_scene`` for a scene cloud (P, 3) in a z-up world frame, metres: the
        objects are the clusters standing on its table. ``grasps_camera`` and
        ``grasps_world`` are both in the cloud's frame; give ``viewpoint`` (the camera centre,
        or one per object) for the mirror check of a single view."""
        from vsigd.data.scene_segmentation import cloud_scene_objects

        points = validate_point_cloud(points, "scene cloud", min_points=MIN_POINTS,
                                      max_extent=float("inf"))
        objects = cloud_scene_objects(points, np.eye(4), seed=generate_kwargs.get("seed", 0))
        viewpoint = generate_kwargs.get("viewpoint")
        if viewpoint is not None and np.ndim(viewpoint) == 1:
            generate_kwargs["viewpoint"] = [viewpoint] * len(objects.clouds)
        return self._grasps_for_objects(objects, np.eye(4), True, num, scene_check,
                                        generate_kwargs)

    def _grasps_for_objects(self, objects, T_cloud_camera, world: bool, num: int,
                            scene_check: bool, generate_kwargs) -> SceneGrasps:
        """generate_for_scene's sampling, check and ranking for the SceneObjects ``objects``
        (camera frame), sampled in the frame of ``T_cloud_camera``."""
        from vsigd.sampling.selection import clear_of_scene

        clouds = [transform_points(T_cloud_camera, c) for c in objects.clouds]
        plane = (None if objects.table_plane is None
                 else plane_in_frame(objects.table_plane, T_cloud_camera))
        neighbours = [np.concatenate([c for j, c in enumerate(clouds) if j != i] or
                                     [np.zeros((0, 3))]) for i in range(len(clouds))]
        grasps, scores = self.generate(clouds, num, support_plane=[plane] * len(clouds),
                                       obstacle_points=neighbours if scene_check else None,
                                       **generate_kwargs)
        margin = (generate_kwargs.get("settings") or self.settings).selection.table_margin
        ok = np.stack([clear_of_scene(g, plane, n, margin) if scene_check else
                       np.ones(len(g), dtype=bool)
                       for g, n in zip(grasps, neighbours, strict=True)])
        owner = np.broadcast_to(np.arange(len(clouds))[:, None], ok.shape)[ok]
        order = np.argsort(scores[ok], kind="stable")
        kept = grasps[ok][order]
        return SceneGrasps(invert(T_cloud_camera) @ kept, kept if world else None,
                           np.asarray(objects.ids)[owner[order]], scores[ok][order], objects,
                           {i: int((~o).sum()) for i, o in zip(objects.ids, ok, strict=True)})

    def _generate_clear(self, cloud, num: int, T_camera_cloud, plane, generate_kwargs):
        """``generate``'s best ``num`` grasps for ``cloud`` that clear the table ``plane``
        (camera frame; None: all grasps), from up to MAX_TABLE_OVERSAMPLE x as many candidates,
        and where none clears it and GrOpt refines without a table cost, once more with
        TABLE_RESCUE_GAMMA: (grasps, scores, how many ranked above the last one kept were
        dropped)."""
        if plane is None:
            return (*self.generate(cloud, num, **generate_kwargs), 0)
        settings = generate_kwargs.get("settings") or self.settings

        def draw(count, **changes):  # (grasps, scores, indices of those clear of the table)
            grasps, energies = self.generate(cloud, count, **{**generate_kwargs, **changes})
            return grasps, energies, np.flatnonzero(clears_table(
                T_camera_cloud @ grasps, plane, settings.selection.table_margin))

        factor = 1
        grasps, energies, clear = draw(num)
        while len(clear) < num and factor < MAX_TABLE_OVERSAMPLE:
            factor *= 2
            grasps, energies, clear = draw(num * factor)
        if not len(clear) and settings.gropt.enabled and settings.gropt.gamma_table == 0:
            grasps, energies, clear = draw(num * factor, settings=settings.override(
                {"gropt.gamma_table": TABLE_RESCUE_GAMMA}))
        kept = clear[:num]
        dropped = (kept[-1] + 1 if len(kept) == num else len(grasps)) - len(kept)
        message = (f"{dropped} of the {len(grasps)} grasps sampled put the hand more than "
                   f"{settings.selection.table_margin * 1000:g} mm below the table plane (a "
                   "wrong camera pose, a wrong table, or a model that does not know this view); "
                   "table_clearance=False (--no-table-filter) keeps them")
        if not len(kept):
            raise ValueError(f"table: no grasp clears the table: {message}")
        if len(kept) < num:
            warnings.warn(f"table: only {len(kept)} of the {num} grasps asked for clear the "
                          f"table: {message}", TableWarning, stacklevel=3)
        return grasps[kept], energies[kept], int(dropped)


@contextlib.contextmanager
def evaluation_mode(module):
    """``module`` in eval mode for the block, then back in the mode it was in (a validation
    callback samples from a model that is training)."""
    was_training = module.training
    module.eval()
    try:
        yield module
    finally:
        module.train(was_training)


def viewpoint_array(value) -> np.ndarray:
    """A camera centre (3,) in metres from 3 numbers or ``"x,y,z"``, or a ValueError that says
    what was wrong."""
    try:
        v = np.array(value.split(",") if isinstance(value, str) else value, dtype=np.float64)
    except ValueError:
        v = np.zeros(0)
    if v.shape != (3,) or not np.isfinite(v).all():
        raise ValueError(f"viewpoint: expected the camera centre as 3 finite numbers (metres, "
                         f"the cloud's frame), got {value!r}")
    return v
