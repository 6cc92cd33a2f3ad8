"""The object's points in a depth camera's cloud, when no mask says which pixels they are.

Two ways, both on camera-frame points (OpenCV: x right, y down, z forward, metres):

- a crop box ``(xmin, ymin, zmin, xmax, ymax, zmax)`` keeps the points inside it, in the world
  frame when a camera pose is given (``T_world_camera``), else in the camera frame;
- otherwise the scene is taken to be objects standing on a table: the dominant plane is fitted
  by RANSAC, the points above it (on the camera's side, by more than the table's own depth
  noise: ``above_margins``) and over it (inside the outline of its points) are kept, and of
  those the largest Euclidean cluster is the object.

With a camera pose the table must also be level in the world frame (z up), which keeps a wall
or a box's big face from being taken for the table.

Planes are ``(normal, offset)`` in the camera frame: ``points @ normal + offset`` is the height
above the table, positive on the camera's side. ``object_points`` returns the fitted table with
the object's points; where none was fitted (a mask or a crop), ``level_plane_under`` gives the
world's level plane under the object for a camera with a pose.
"""

from __future__ import annotations

import numpy as np

from vsigd.geometry.transforms import transform_points

# Largest distance from the plane of a table point while the plane is found, metres. Consumer
# depth cameras read a flat table at 0.5-1 m with 1-3 mm of noise (more at slanted views and
# at range), so 1 cm takes in the whole noisy band.
PLANE_THRESHOLD_M = 0.01
# A point belongs to an object when it stands above the table by more than NOISE_SIGMAS x the
# depth noise at its range: the robust spread (1.4826 x the median absolute deviation, which an
# object lying among the table's points hardly moves) of the table points' heights, in
# NOISE_BINS ranges of depth of equal counts (a depth camera's noise grows with range, and its
# pixel jitter on a slanted table adds some at every range: vsigd.data.depth_noise),
# interpolated over depth. So a knife 2 cm thick or scissors 6 mm thick are found on a clean
# image, and the band of a noisy one is left out; the table points the noise's tails lift
# above it are specks, which the neighbour count below removes.
NOISE_SIGMAS = 4.0
NOISE_BINS = 8
# ... and at least this far: a 16-bit depth image in millimetres reads a flat table in 1 mm
# steps, and two steps are more than its rounding.
MIN_ABOVE_MARGIN_M = 0.002
# RANSAC hypotheses. With a table of at least 30% of the points, one draw of 3 points is all
# table with probability 0.3^3 = 2.7%, and 500 draws miss it with probability 1e-6.
RANSAC_ITERATIONS = 500
# Hypotheses are scored on this many random points: the count of inliers of 2000 points ranks
# planes as well as that of all of them, at a fraction of the cost on a 640 x 480 image.
RANSAC_SCORE_POINTS = 2000
# A table fills much of a grasping camera's view; a plane of fewer points than this share of
# them is more likely the face of an object, and no table is reported instead.
MIN_PLANE_FRACTION = 0.1
# With a camera pose: the table's normal lies within this many degrees of the world's z. A
# level table with a calibrated pose is within a few degrees; 20 leaves room for a rough pose.
MAX_TABLE_TILT_DEG = 20.0
# Euclidean clusters join points closer than max(floor, factor x the cloud's typical spacing).
# The spacing grows with depth and with the slant of a surface (1 / cos of its angle to the
# view: x4 is a surface at 75 degrees); the floor of 1 cm keeps dense clouds from splitting
# at a missing pixel, and objects closer than that are one thing to a 2 cm wide finger.
CLUSTER_RADIUS_FLOOR_M = 0.01
CLUSTER_SPACING_FACTOR = 4.0
# An object's point has at least this many others within the cluster radius; a point of the
# table that the noise lifts above the margin stands alone (its neighbours are the table's).
MIN_NEIGHBOURS = 3
# Points whose nearest neighbours set the typical spacing: a median of 2000 is a steady one.
SPACING_SAMPLE = 2000
# The level plane under an object without a fitted table passes through this quantile of its
# points' world heights rather than their minimum, so that a few stray points below the table (a
# mask spilling over its edge, depth noise) do not sink it; a hidden underside can only put the
# plane above the true table, never below it.
LOWEST_POINTS_QUANTILE = 0.01


def parse_crop(text) -> np.ndarray:
    """(2, 3) [min corner, max corner] from ``"xmin,ymin,zmin,xmax,ymax,zmax"`` or 6 numbers."""
    if isinstance(text, str):
        try:
            values = [float(v) for v in text.split(",")]
        except ValueError:
            raise ValueError(f"crop: expected xmin,ymin,zmin,xmax,ymax,zmax in metres, got "
                             f"{text!r}") from None
    else:
        values = np.asarray(text, dtype=np.float64).ravel().tolist()
    if len(values) != 6 or not np.isfinite(values).all():
        raise ValueError(f"crop: expected 6 finite numbers xmin,ymin,zmin,xmax,ymax,zmax, got "
                         f"{text!r}")
    box = np.array(values).reshape(2, 3)
    if (box[0] >= box[1]).any():
        raise ValueError(f"crop: each min must be below its max, got min {box[0].tolist()} and "
                         f"max {box[1].tolist()}")
    return box


def crop_points(points_cam: np.ndarray, crop, camera_pose=None) -> np.ndarray:
    """The points inside the crop box (in the world frame with ``camera_pose``), camera frame."""
    box = parse_crop(crop)
    frame = points_cam if camera_pose is None else transform_points(camera_pose, points_cam)
    inside = ((frame >= box[0]) & (frame <= box[1])).all(axis=1)
    if not inside.any():
        where = "world frame (the camera pose's)" if camera_pose is not None else "camera frame"
        raise ValueError(f"crop: no point of the depth image lies inside the box {box[0].tolist()}"
                         f" to {box[1].tolist()} (metres, {where}); widen --crop, or give --mask")
    return points_cam[inside]


def fit_plane(points: np.ndarray, threshold: float = PLANE_THRESHOLD_M,
              iterations: int = RANSAC_ITERATIONS, seed: int = 0, up=None,
              max_tilt_deg: float = MAX_TABLE_TILT_DEG):
    """The dominant plane of ``points`` by RANSAC, refined by least squares on its inliers.

    Returns (normal, offset, inliers): the plane is ``points @ normal + offset == 0``, the
    normal turned along ``up`` when given, else towards the origin (the camera), ``inliers`` a
    bool mask of the points within ``threshold``. ``up``: planes whose normal is more than
    ``max_tilt_deg`` from it are not considered. Returns None when no plane holds
    MIN_PLANE_FRACTION of the points.
    """
    rng = np.random.default_rng(seed)
    if len(points) < 3:
        return None
    score = points[rng.choice(len(points), min(len(points), RANSAC_SCORE_POINTS), replace=False)]
    a, b, c = (points[i] for i in rng.integers(0, len(points), (3, iterations)))
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    good = length > 1e-12  # three points on a line span no plane
    min_cos = np.cos(np.deg2rad(max_tilt_deg))
    if up is not None:
        up = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
        good &= np.abs(normals @ up) / np.maximum(length, 1e-12) >= min_cos
    if not good.any():
        return None
    normals = normals[good] / length[good, None]
    offsets = -np.einsum("ij,ij->i", normals, a[good])
    counts = (np.abs(score @ normals.T + offsets) < threshold).sum(axis=0)
    best = int(np.argmax(counts))
    normal, offset = normals[best], float(offsets[best])
    inliers = np.abs(points @ normal + offset) < threshold
    centre = points[inliers].mean(axis=0)
    refined = np.linalg.svd(points[inliers] - centre, full_matrices=False)[2][-1]
    # the refit must pass the same test: the inliers of a steep plane through a table form a
    # strip of table, whose least-squares plane is the table itself
    if up is None or abs(refined @ up) >= min_cos:
        normal, offset = refined, -float(centre @ refined)
        inliers = np.abs(points @ normal + offset) < threshold
        # once more on the points within the table's own noise band: an object lower than the
        # threshold (a knife lying flat) no longer lifts the plane
        heights = points @ normal + offset
        band = np.abs(heights) < above_margins(heights, inliers, points[:, 2])
        if band.sum() >= 3:
            centre = points[band].mean(axis=0)
            normal = np.linalg.svd(points[band] - centre, full_matrices=False)[2][-1]
            normal = normal if normal @ refined > 0 else -normal
            offset = -float(centre @ normal)
            inliers = np.abs(points @ normal + offset) < threshold
    # the positive side: up where it is known (a world cloud's origin may lie under the table),
    # else the camera's (the origin's)
    if (normal @ up < 0) if up is not None else (offset < 0):
        normal, offset = -normal, -offset
    if inliers.mean() < MIN_PLANE_FRACTION:
        return None
    return normal, offset, inliers


def over_plane(points: np.ndarray, normal: np.ndarray, table: np.ndarray) -> np.ndarray:
    """Bool mask of ``points`` whose projection onto the plane falls inside the outline (convex
    hull) of the ``table`` points: a wall or a floor beyond the table's edge is not over it."""
    from scipy.spatial import ConvexHull, Delaunay, QhullError

    e1 = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 0.1:
        e1 = np.cross(normal, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    basis = np.stack([e1, e2], axis=1)
    try:
        outline = table @ basis
        hull = Delaunay(outline[ConvexHull(outline).vertices])
    except QhullError:  # table points on a line: no outline to test against
        return np.ones(len(points), dtype=bool)
    return hull.find_simplex(points @ basis) >= 0


def cluster_radius(points: np.ndarray, seed: int = 0) -> float:
    """The radius that joins a cloud's neighbouring points into clusters (see the constants)."""
    from scipy.spatial import cKDTree

    if len(points) < 2:
        return CLUSTER_RADIUS_FLOOR_M
    rng = np.random.default_rng(seed)
    sample = points[rng.choice(len(points), min(len(points), SPACING_SAMPLE), replace=False)]
    spacing = float(np.median(cKDTree(points).query(sample, k=2)[0][:, 1]))
    return max(CLUSTER_RADIUS_FLOOR_M, CLUSTER_SPACING_FACTOR * spacing)


def cluster_labels(points: np.ndarray, radius: float) -> np.ndarray:
    """(P,) int labels of the sets of points joined by steps shorter than ``radius``, 0 the
    largest set, 1 the next, ...

    Points are first pooled into voxels of radius / 2 (their centroids stand for them), which
    keeps the neighbour pairs few on dense clouds; voxel centroids closer than ``radius`` join.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    keys = np.floor(points / (radius / 2)).astype(np.int64)
    _, voxel, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    voxel = voxel.ravel()
    centres = np.zeros((len(counts), 3))
    np.add.at(centres, voxel, points)
    centres /= counts[:, None]
    pairs = cKDTree(centres).query_pairs(radius, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(len(centres), len(centres)))
    _, labels = connected_components(graph, directed=False)
    point_labels = labels[voxel]
    by_size = np.argsort(-np.bincount(point_labels), kind="stable")
    rank = np.empty_like(by_size)
    rank[by_size] = np.arange(len(by_size))
    return rank[point_labels]


def largest_cluster(points: np.ndarray, radius: float) -> np.ndarray:
    """Bool mask of the largest set of points joined by steps shorter than ``radius``."""
    return cluster_labels(points, radius) == 0


def above_margins(heights: np.ndarray, table: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """(P,) the height above the table from which each point is an object's (see NOISE_SIGMAS),
    from the points' ``heights`` above it, which of them are the ``table``'s and their camera
    ``depths`` (z); between MIN_ABOVE_MARGIN_M and PLANE_THRESHOLD_M."""
    band, z = heights[table], depths[table]
    if len(z) < NOISE_BINS:
        return np.full(len(heights), PLANE_THRESHOLD_M)
    bins = np.array_split(np.argsort(z), NOISE_BINS)
    centres = np.array([np.median(z[b]) for b in bins])
    spread = np.array([1.4826 * np.median(np.abs(band[b] - np.median(band[b]))) for b in bins])
    return np.clip(NOISE_SIGMAS * np.interp(depths, centres, spread), MIN_ABOVE_MARGIN_M,
                   PLANE_THRESHOLD_M)


def with_neighbours(points: np.ndarray, radius: float, count: int = MIN_NEIGHBOURS) -> np.ndarray:
    """Bool mask of the points with at least ``count`` others within ``radius``: an object's
    surface, not the isolated specks of noise."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    return np.array([len(n) > count for n in tree.query_ball_point(points, radius)], dtype=bool)


def objects_on_table(points_cam: np.ndarray, camera_pose=None,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, float]]:
    """The points standing on the dominant (with a pose: level) plane, camera frame, their
    Euclidean cluster labels (0 the largest cluster, 1 the next, ...) and that plane (normal,
    offset)."""
    up = None if camera_pose is None else np.asarray(camera_pose)[2, :3]  # world z, camera frame
    plane = fit_plane(points_cam, seed=seed, up=up)
    fix = "give --mask (the object's pixels) or --crop (a box around it)"
    if plane is None:
        level = (f" level (normal within {MAX_TABLE_TILT_DEG:g} deg of the world's z)"
                 if up is not None else "")
        raise ValueError(f"segmentation: no{level} table plane holds {MIN_PLANE_FRACTION:.0%} of "
                         f"the depth image's points; {fix}")
    normal, offset, table = plane
    heights = points_cam @ normal + offset
    margins = above_margins(heights, table, points_cam[:, 2])
    above = heights > margins
    if not above.any():
        raise ValueError(f"segmentation: no point stands above the table plane by more than its "
                         f"depth noise ({margins.min() * 1000:.1f}-{margins.max() * 1000:.1f} mm "
                         "over the image): the object is not in view, flatter than the "
                         "noise, or the plane is not a table's (with the table out of view, "
                         f"the top of an object is taken for it); {fix}")
    candidates = points_cam[above]
    candidates = candidates[over_plane(candidates, normal, points_cam[table])]
    # the image's own spacing: the candidates' would grow with the specks among them
    radius = cluster_radius(points_cam, seed)
    candidates = candidates[with_neighbours(candidates, radius)]
    if not len(candidates):
        raise ValueError("segmentation: points stand above the table plane, but none over the "
                         f"table's visible area in a group of more than {MIN_NEIGHBOURS}; {fix}")
    return candidates, cluster_labels(candidates, radius), (normal, offset)


def table_top_object(points_cam: np.ndarray, camera_pose=None,
                     seed: int = 0) -> tuple[np.ndarray, tuple[np.ndarray, float]]:
    """The largest cluster standing on the dominant (with a pose: level) plane, camera frame,
    and that plane (normal, offset)."""
    points, labels, plane = objects_on_table(points_cam, camera_pose, seed)
    return points[labels == 0], plane


def object_points(points_cam: np.ndarray, camera_pose=None, crop=None,
                  seed: int = 0) -> tuple[np.ndarray, tuple[np.ndarray, float] | None]:
    """The object's points of a depth camera's cloud and the table plane they were found on:
    inside ``crop`` when given (no plane), else the table-top object (``table_top_object``)."""
    if crop is not None:
        return crop_points(points_cam, crop, camera_pose), None
    return table_top_object(points_cam, camera_pose, seed)


def level_plane_under(points_cam: np.ndarray, camera_pose) -> tuple[np.ndarray, float]:
    """The world's level plane (z up) at the height of the lowest of the object's points, as
    (normal, offset) in the camera frame: the table an object seen through a mask or a crop
    stands on, where no plane was fitted (see LOWEST_POINTS_QUANTILE)."""
    pose = np.asarray(camera_pose, dtype=np.float64)
    base = float(np.quantile(transform_points(pose, points_cam)[:, 2], LOWEST_POINTS_QUANTILE))
    # world height of a camera point p: pose[2, :3] @ p + pose[2, 3]
    return pose[2, :3].copy(), float(pose[2, 3]) - base
