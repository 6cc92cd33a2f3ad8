"""The objects of a table-top scene in a depth camera's cloud: one cloud per object.

Two ways, both on camera-frame points (vsigd.data.camera):

- an instance mask (H, W), the depth image's size, one integer id per object and 0 for the
  rest (what an instance segmentation network or a simulator's renderer gives): each id's
  pixels are that object; the table is the dominant (with a pose: level) plane of the whole
  image, else with a pose the level plane under the objects;
- otherwise the points standing on the table (vsigd.data.segmentation.objects_on_table) are
  split into Euclidean clusters, each one object, ids 1, 2, ... from the largest.

An object that cannot be served is left out with the reason, and the others are served: too
few points for the model, or a cluster wider than any object the models learn (objects that
touch merge into one cluster: an instance mask separates them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vsigd.data.camera import depth_to_points, valid_pixels
from vsigd.data.segmentation import (
    MAX_TABLE_TILT_DEG,
    MIN_PLANE_FRACTION,
    fit_plane,
    level_plane_under,
    objects_on_table,
)

# Points an object needs: the shape encoder's floor (vsigd.grasping.MIN_POINTS).
MIN_OBJECT_POINTS = 32
# A cluster wider than this is taken for several objects (or clutter) rather than one: the
# largest object of the ACRONYM subset is 0.35 m across (its 153 grasp files, full clouds),
# and a hand 8 cm wide grasps nothing the size of a table's half.
MAX_OBJECT_EXTENT_M = 0.45


@dataclass
class SceneObjects:
    """The objects found in a scene, camera frame."""

    clouds: list  # per object, (P_i, 3) points
    ids: list  # per object, its id: the mask's, or 1, 2, ... for clusters from the largest
    table_plane: tuple[np.ndarray, float] | None  # (normal, offset), or None where none is known
    skipped: dict = field(default_factory=dict)  # id -> why the object was left out


def scene_objects(depth, intrinsics, instances=None, camera_pose=None, depth_scale: float = 1.0,
                  pixel_convention: str = "opencv", seed: int = 0) -> SceneObjects:
    """The objects a depth camera sees on a table (see the module's docstring). Raises when no
    object can be served (no table, an empty scene, a mask of another size or without ids)."""
    points = depth_to_points(depth, intrinsics, depth_scale=depth_scale,
                             convention=pixel_convention)
    if instances is None:
        return cloud_scene_objects(points, camera_pose, seed)
    objects, plane = _masked_objects(depth, depth_scale, instances, points, camera_pose, seed)
    return _served(objects, plane)


def cloud_scene_objects(points: np.ndarray, camera_pose=None, seed: int = 0) -> SceneObjects:
    """The objects standing on the table of a scene cloud (Euclidean clusters): a camera's
    points (camera frame, ``camera_pose`` its T_world_camera), or a z-up world's points with
    ``camera_pose`` the identity."""
    found, labels, plane = objects_on_table(points, camera_pose, seed)
    return _served({int(i) + 1: found[labels == i] for i in np.unique(labels)}, plane)


def _served(objects: dict, plane) -> SceneObjects:
    """SceneObjects of the objects {id: cloud} that can be served, the others skipped."""
    clouds, kept, skipped = [], [], {}
    for object_id, cloud in objects.items():
        why = unservable(cloud)
        if why:
            skipped[object_id] = why
        else:
            clouds.append(cloud)
            kept.append(object_id)
    if not clouds:
        reasons = "; ".join(f"object {i}: {why}" for i, why in skipped.items())
        raise ValueError(f"scene: no object to grasp ({reasons or 'none found'})")
    return SceneObjects(clouds, kept, plane, skipped)


def unservable(cloud: np.ndarray) -> str | None:
    """Why an object's cloud cannot be given to the model, or None."""
    if len(cloud) < MIN_OBJECT_POINTS:
        return (f"{len(cloud)} points, fewer than the {MIN_OBJECT_POINTS} the model needs (small "
                "or far in the image)")
    extent = float((cloud.max(axis=0) - cloud.min(axis=0)).max())
    if extent > MAX_OBJECT_EXTENT_M:
        return (f"{extent:.2f} m across, wider than any object the model learned "
                f"({MAX_OBJECT_EXTENT_M} m): objects touching one another merge into one "
                "cluster; an instance mask (--instances) separates them")
    return None


def _masked_objects(depth, depth_scale, instances, points, camera_pose, seed):
    """({id: points}, table plane) from an instance mask; ``points``: depth_to_points of the
    whole image (one per valid pixel, in the image's row order)."""
    mask = np.asarray(instances)
    if mask.ndim == 3:  # an image with channels: the ids are in the first
        mask = mask[..., 0]
    depth = np.asarray(depth)
    if mask.shape != depth.shape:
        raise ValueError(f"instances: {mask.shape[1]} x {mask.shape[0]} pixels, the depth image "
                         f"{depth.shape[1]} x {depth.shape[0]}: they must match")
    if not np.issubdtype(mask.dtype, np.integer) and not np.issubdtype(mask.dtype, np.bool_):
        raise ValueError(f"instances: expected integer ids (0: no object), got dtype {mask.dtype}")
    ids = [int(i) for i in np.unique(mask) if i != 0]
    if not ids:
        raise ValueError("instances: the mask holds no object id (every pixel is 0)")
    pixel_ids = mask[valid_pixels(depth.astype(np.float64) * depth_scale)]  # points' order
    objects = {object_id: points[pixel_ids == object_id] for object_id in ids}
    up = None if camera_pose is None else np.asarray(camera_pose)[2, :3]
    fitted = fit_plane(points[pixel_ids == 0], seed=seed, up=up)
    if fitted is not None:
        return objects, fitted[:2]
    if camera_pose is not None:  # no table in view: the level plane under the objects
        return objects, level_plane_under(np.concatenate(list(objects.values())), camera_pose)
    raise ValueError(f"scene: no table plane holds {MIN_PLANE_FRACTION:.0%} of the pixels outside "
                     f"the instances (with a camera pose: none within {MAX_TABLE_TILT_DEG:g} deg "
                     "of level), and without a pose there is no level plane to take instead; "
                     "give --camera-pose")
