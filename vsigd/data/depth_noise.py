"""Depth-sensor noise for rendered single views: what a real depth camera adds to a clean view.

The model is an active-stereo camera, the Intel RealSense D435, at its default 848 x 480 depth
mode. Its terms, each scaled by a ``level`` (0: noise-free, 1: the sensor, 2: twice as noisy):

- axial noise, Gaussian, ``sigma_z(z) = a + b * z**2``: stereo's depth error grows with the
  square of the distance (a fixed disparity error, ``dz = z**2 / (f * baseline) * d_disparity``);
- lateral jitter: a reading lands on a neighbouring pixel, which ragged edges and mixed depths
  at occlusions show (on a smooth surface it changes little);
- edge dropout: pixels next to a depth discontinuity or the silhouette lose their reading
  with a probability (one camera of a stereo pair does not see them, the match fails);
- random dropout of a small fraction of the readings (specular or textureless patches);
- a registration offset: the cloud as a whole moved a few mm and turned a fraction of a degree
  about the camera, the error of the camera pose a robot's calibration leaves.

``apply_depth_noise`` turns a depth image (H, W) into a noisy one; ``noisy_view`` does the same
to a view stored as object-frame points and its ``T_obj_cam`` (docs/data_format.md), through the
depth image of the view (vsigd.data.camera: the exact inverse for ray-cast points). A stored
view keeps a random subset of the pixels its camera saw; its depth image has holes between the
samples, which are closed (not taken for background) and spanned when edges are looked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.spatial.transform import Rotation

from vsigd.data.camera import depth_to_points, pinhole_intrinsics, points_to_depth

# Views stored as a random subset of the pixels their camera saw leave holes between samples;
# the density of samples is measured in windows of this many pixels, and the holes are closed
# up to the disc that is empty of samples by chance with this probability: ~1e-6 x the 30k
# pixels of a 200 x 150 view, so a chance hole is taken for background in ~1 view of 30.
DENSITY_WINDOW = 7
EMPTY_DISC_PROB = 1e-6


@dataclass(frozen=True)
class DepthNoise:
    """One depth camera's noise at level 1 (metres, pixels, probabilities)."""

    # Axial std a + b z^2. b from Intel's D400 tuning guide (Grunnet-Jepsen et al., "Tuning
    # depth cameras for best performance"): RMS error = z^2 * subpixel / (f * baseline), with
    # subpixel 0.08, baseline 50 mm and f = 447 px (848 px across the D435's 87 deg field):
    # 0.08 / (447 * 0.050) = 3.6e-3 / m, i.e. 0.9 mm at 0.5 m, 3.6 mm at 1 m, 14 mm (0.7%) at
    # 2 m, inside the datasheet's "< 2% at 2 m". a: the D435 stores depth in 1 mm units, and
    # rounding to 1 mm has a std of 1 / sqrt(12) = 0.3 mm, the floor at close range.
    sigma_z_const: float = 3.0e-4
    sigma_z_quad: float = 3.6e-3
    # Pixels (std of a Gaussian offset, rounded): a reading moves to a neighbouring pixel
    # about 1 time in 10 per axis, the ragged silhouettes of stereo's matching window.
    lateral_px: float = 0.3
    # A neighbour more than this much nearer or farther makes a pixel an edge pixel (on the
    # clean image): 1 cm between pixels ~2 mm apart is a surface at > 75 deg to the view, where
    # stereo fails anyway, or a step (a mug's handle before its body). No reading at all next
    # to a pixel (the background) is an edge too.
    edge_jump: float = 0.01
    # Chance an edge pixel is lost: stereo loses much of a silhouette band (the occluded side
    # is seen by one camera only); 0.4 leaves ragged edges rather than none.
    edge_dropout: float = 0.4
    # Chance any reading is lost: a matte object fills ~99% of its pixels on a D435.
    dropout: float = 0.01
    # Registration: translation up to this many metres, rotation up to this many degrees (a
    # good hand-eye calibration leaves a few mm and a few tenths of a degree).
    shift_max: float = 0.003
    turn_max_deg: float = 0.3

    def __post_init__(self):
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"DepthNoise.{name} must be finite and >= 0, got {value}")
        for name in ("edge_dropout", "dropout"):
            if getattr(self, name) > 1:
                raise ValueError(f"DepthNoise.{name} is a probability: it must be in [0, 1], "
                                 f"got {getattr(self, name)}")

    def sigma_z(self, z, level: float = 1.0):
        """Axial std (metres) at depth ``z`` (metres)."""
        return level * (self.sigma_z_const + self.sigma_z_quad * np.square(z))


def check_level(level, what: str = "noise level") -> float:
    """``level`` as a float; raises unless it is finite and >= 0."""
    try:
        value = float(level)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a number >= 0 (0: no noise, 1: a depth sensor), "
                         f"got {level!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{what} must be >= 0 (0: no noise, 1: a depth sensor, 2: twice as "
                         f"noisy), got {level!r}")
    return value


def _sampling(valid: np.ndarray) -> tuple[int, int]:
    """(radius that closes the holes between samples, width of an edge band), pixels: (0, 1)
    for a full depth image; larger for a view that keeps a random fraction of its pixels."""
    local = ndimage.uniform_filter(valid.astype(np.float64), size=DENSITY_WINDOW,
                                   mode="constant")[valid]
    # the upper quartile: the density inside the view, not the lower one along its rim
    density = float(np.quantile(local, 0.75)) if len(local) else 1.0
    if density >= 0.95:
        return 0, 1
    # the smallest disc that holds no sample with probability EMPTY_DISC_PROB, and the
    # spacing of the samples
    area = math.log(EMPTY_DISC_PROB) / math.log1p(-density)
    return math.ceil(math.sqrt(area / math.pi)), max(1, round(1 / math.sqrt(density)))


def _object_region(valid: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """(the pixels the view covers, its holes between samples closed; for each pixel the index
    of its nearest sample, (2, H, W))."""
    distance, nearest = ndimage.distance_transform_edt(~valid, return_indices=True)
    grown = distance <= radius
    if radius == 0 or grown.all():
        return grown, nearest
    return valid | (ndimage.distance_transform_edt(grown) > radius), nearest


def _edges(depth: np.ndarray, valid: np.ndarray, region: np.ndarray, band: int,
           jump: float) -> np.ndarray:
    """Readings with a step of more than ``jump`` or the background within ``band`` pixels."""
    size = 2 * band + 1
    near = ndimage.minimum_filter(np.where(valid, depth, np.inf), size=size, mode="nearest")
    far = ndimage.maximum_filter(np.where(valid, depth, -np.inf), size=size, mode="nearest")
    background = ndimage.maximum_filter(~region, size=size, mode="constant", cval=False)
    return valid & ((far - near > jump) | background)


def edge_pixels(depth, jump: float) -> np.ndarray:
    """(H, W) bool: readings next to a depth step of more than ``jump`` metres or next to the
    background (no reading); the image border is no edge. For a view that keeps a subset of
    its pixels the neighbourhood spans the holes between samples."""
    depth = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(depth) & (depth > 0)
    if not valid.any():
        return valid
    radius, band = _sampling(valid)
    region, _ = _object_region(valid, radius)
    return _edges(np.where(valid, depth, 0.0), valid, region, band, jump)


def apply_depth_noise(depth, noise: DepthNoise | None = None,
                      rng: np.random.Generator | None = None, level: float = 1.0) -> np.ndarray:
    """A noisy copy of ``depth`` (H, W), metres, 0 for no reading: lateral jitter, then axial
    noise, then edge and random dropout, each scaled by ``level``. Level 0 returns a copy."""
    level = check_level(level)
    noise = noise or DepthNoise()
    rng = rng if rng is not None else np.random.default_rng()
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth: expected an (H, W) image, got shape {depth.shape}")
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0)
    valid = depth > 0
    if level == 0 or not valid.any():
        return depth
    height, width = depth.shape
    radius, band = _sampling(valid)
    region, nearest = _object_region(valid, radius)
    surface = np.where(region, depth[nearest[0], nearest[1]], 0.0)  # holes: nearest sample's
    edges = _edges(depth, valid, region, band, noise.edge_jump)

    offsets = np.rint(rng.normal(0.0, noise.lateral_px * level, (2, height, width)))
    rows = np.clip(np.arange(height)[:, None] + offsets[0], 0, height - 1).astype(np.int64)
    cols = np.clip(np.arange(width)[None, :] + offsets[1], 0, width - 1).astype(np.int64)
    out = np.where(valid, surface[rows, cols], 0.0)

    seen = out > 0
    out[seen] += rng.normal(size=int(seen.sum())) * noise.sigma_z(out[seen], level)
    # a band ``band`` pixels wide holds ``band`` times the share of samples a one-pixel band
    # of the full image does: each of its samples is lost that much less often
    edge_loss = min(1.0, noise.edge_dropout * level) / band
    lost = (edges & (rng.random((height, width)) < edge_loss)) | (
        rng.random((height, width)) < min(1.0, noise.dropout * level))
    out[lost | (out <= 0)] = 0.0
    return out


def registration_offset(noise: DepthNoise | None = None, rng: np.random.Generator | None = None,
                        level: float = 1.0) -> np.ndarray:
    """A (4, 4) rigid offset in the camera frame: a rotation about a random axis through the
    camera by up to ``turn_max_deg * level`` degrees and a translation of up to ``shift_max *
    level`` metres (uniform in the ball). The believed camera pose is ``T_obj_cam @ offset``."""
    level = check_level(level)
    noise = noise or DepthNoise()
    rng = rng if rng is not None else np.random.default_rng()
    axis, direction = rng.normal(size=(2, 3))
    angle = np.deg2rad(noise.turn_max_deg * level) * rng.uniform()
    offset = np.eye(4)
    offset[:3, :3] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
    radius = noise.shift_max * level * rng.uniform() ** (1 / 3)
    offset[:3, 3] = direction / np.linalg.norm(direction) * radius
    return offset


def noisy_view(points_obj, T_obj_cam, K, shape: tuple[int, int],
               noise: DepthNoise | None = None, rng: np.random.Generator | None = None,
               level: float = 1.0, num_points: int | None = None) -> np.ndarray:
    """A single view (M, 3), object frame, as a noisy depth camera at ``T_obj_cam`` (OpenCV
    frame) with intrinsics ``K`` and image ``shape`` (H, W) would give it.

    The points go into the camera's depth image (they lie on its pixel rays), get
    apply_depth_noise, come back out as points, are moved by a registration_offset and
    resampled to ``num_points`` (default: as many as given; with replacement where fewer
    readings are left). Level 0 returns the points as given.
    """
    level = check_level(level)
    points = np.asarray(points_obj, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        raise ValueError(f"noisy_view: expected (M, 3) points, got shape {points.shape}")
    count = len(points) if num_points is None else int(num_points)
    if level == 0 and count == len(points):
        return points.copy()
    rng = rng if rng is not None else np.random.default_rng()
    T = np.asarray(T_obj_cam, dtype=np.float64)
    R, t = T[:3, :3], T[:3, 3]
    depth = points_to_depth((points - t) @ R, K, shape)
    if not (depth > 0).any():
        raise ValueError("noisy_view: no point of the view lies in front of its camera inside "
                         f"the {shape[1]} x {shape[0]} image: T_obj_cam or the intrinsics are "
                         "not the view's")
    noisy = apply_depth_noise(depth, noise, rng, level)
    if not (noisy > 0).any():
        raise ValueError(f"noisy_view: the noise at level {level:g} left no reading of the "
                         f"view's {int((depth > 0).sum())} pixels; lower the level")
    cam = depth_to_points(noisy, K)
    T = T @ registration_offset(noise, rng, level)
    out = cam @ T[:3, :3].T + T[:3, 3]
    pick = rng.choice(len(out), count, replace=len(out) < count)
    if len(out) < count:  # every reading at least once, then random repeats
        pick[: len(out)] = rng.permutation(len(out))
    return out[pick]


def dataset_view_camera(root, manifest: dict | None = None) -> tuple[np.ndarray, tuple[int, int]]:
    """(K, (H, W)) of the cameras that rendered a dataset's views, from the build config in
    its manifest (or config.yaml): ``views.width``, ``views.height``, ``views.fov_deg``."""
    from vsigd.data.manifest import CONFIG, load_manifest

    manifest = manifest if manifest is not None else load_manifest(root)
    config = manifest.get("config")
    if not config and (Path(root) / CONFIG).is_file():
        from omegaconf import OmegaConf

        config = OmegaConf.to_container(OmegaConf.load(Path(root) / CONFIG))
    views = (config or {}).get("views") or {}
    missing = [k for k in ("width", "height", "fov_deg") if k not in views]
    if missing:
        raise ValueError(f"{root}: the build config (manifest.json, config.yaml) has no "
                         f"views.{', views.'.join(missing)}, so the cameras of its views are "
                         "unknown and they cannot be made noisy; rebuild it with `python -m "
                         "data_prep build` or turn the view noise off")
    width, height = int(views["width"]), int(views["height"])
    return pinhole_intrinsics(width, height, float(views["fov_deg"])), (height, width)
