"""Depth images to points, and points to depth images, for a pinhole camera.

Camera frame: OpenCV's (x right, y down, z forward), in metres. A depth image holds the z of
the surface seen through each pixel; zero or a non-finite value means no reading.

Pixel coordinates: OpenCV's, as ROS ``CameraInfo`` and every calibration tool built on them
hand them over: the centre of pixel (u, v) is at (u, v), so the top-left pixel's centre is
(0, 0) and an image of width W is centred at cx = (W - 1) / 2. Intrinsics of the other common
convention (the top-left pixel's corner at (0, 0), its centre at (0.5, 0.5): OpenGL and most
renderers) are taken with ``convention="corner"`` (``--pixel-convention corner``); read as
OpenCV's they put every point half a pixel off (about 0.4 mm at f = 600 px and 0.5 m).

Files: depth images and masks are PNGs (16-bit for depth, the format depth cameras save) or
.npy arrays; a camera pose is a 4 x 4 ``T_world_camera`` (.npy, whitespace-separated .txt, or
.json holding the rows alone or under "T_world_camera").
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vsigd.geometry.transforms import validate_transforms

# Where each convention puts the top-left pixel's centre, (c, c) in pixels (see the docstring).
PIXEL_CONVENTIONS = {"opencv": 0.0, "corner": 0.5}

# Nearest reading a depth camera gives, metres: structured-light and stereo sensors start at
# 0.1-0.3 m. Depth beyond this many metres, read with depth_scale=1, is almost certainly an
# image in millimetres (a uint16 PNG of a D435 holds ~300-2000 at table range).
MAX_DEPTH_M = 20.0

# Depth in integer units is millimetres in the formats of RealSense, Azure Kinect, ZED and
# Orbbec SDKs (uint16 PNG); floating-point depth (.npy, EXR) is metres. TUM RGB-D PNGs are the
# one common exception (1/5000 m): pass their scale explicitly.
INTEGER_DEPTH_SCALE = 0.001
FLOAT_DEPTH_SCALE = 1.0


def intrinsics_matrix(intrinsics, convention: str = "opencv") -> np.ndarray:
    """A 3 x 3 K in OpenCV's pixel convention from ``(fx, fy, cx, cy)`` or a 3 x 3 matrix given
    in ``convention`` (one of PIXEL_CONVENTIONS); raises on anything else."""
    if convention not in PIXEL_CONVENTIONS:
        raise ValueError(f"pixel convention: expected one of {', '.join(PIXEL_CONVENTIONS)}, "
                         f"got {convention!r}")
    k = np.array(intrinsics, dtype=np.float64)
    if k.shape == (4,):
        fx, fy, cx, cy = k
        k = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    if k.shape == (9,):  # a CameraInfo's K: the rows one after the other
        k = k.reshape(3, 3)
    if k.shape != (3, 3):
        raise ValueError(f"intrinsics: expected (fx, fy, cx, cy) or a 3 x 3 K, got shape "
                         f"{np.shape(intrinsics)}")
    if not np.isfinite(k).all() or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"intrinsics: fx and fy must be positive and finite, got "
                         f"fx={k[0, 0]}, fy={k[1, 1]}")
    k[:2, 2] -= PIXEL_CONVENTIONS[convention]
    return k


def pinhole_intrinsics(width: int, height: int, fov_deg: float) -> np.ndarray:
    """K of a camera with square pixels, a vertical field of view and the principal point at
    the image centre (the cameras of data_prep.views)."""
    f = (height / 2) / np.tan(np.deg2rad(fov_deg) / 2)
    return intrinsics_matrix((f, f, (width - 1) / 2, (height - 1) / 2))


def load_intrinsics(text: str, convention: str = "opencv", image_shape=None) -> np.ndarray:
    """K (OpenCV's pixel convention) from ``"fx,fy,cx,cy"`` or a .json / .yaml file: a ROS
    ``CameraInfo`` (``K`` or ROS 2's ``k``: 9 numbers, with ``width`` and ``height``), a
    camera_calibration file (``camera_matrix: {data: [...]}``, ``image_width``,
    ``image_height``), a 3 x 3 ``K`` alone, or the keys fx, fy, cx, cy. ``convention``: the
    given numbers' pixel convention (PIXEL_CONVENTIONS). ``image_shape`` (H, W): the depth
    image's, checked against the size the file states."""
    path = Path(text)
    if path.suffix.lower() in (".json", ".yaml", ".yml"):
        k, size = _intrinsics_file(path)
        if size is not None and image_shape is not None and tuple(image_shape) != size[::-1]:
            raise ValueError(f"intrinsics file {path} is for {size[0]} x {size[1]} images, the "
                             f"depth image is {image_shape[1]} x {image_shape[0]}: give the "
                             "calibration of the depth stream (or of the image it is aligned to)")
        try:
            return intrinsics_matrix(k, convention)
        except ValueError as e:
            raise ValueError(f"intrinsics file {path}: {e}") from e
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"intrinsics: expected fx,fy,cx,cy or a .json / .yaml file, got "
                         f"{text!r}") from None
    if len(values) != 4:
        raise ValueError(f"intrinsics: expected 4 numbers fx,fy,cx,cy, got {len(values)}")
    return intrinsics_matrix(values, convention)


def _intrinsics_file(path: Path):
    """(K as given, (width, height) or None) of an intrinsics file (load_intrinsics)."""
    import yaml

    if not path.is_file():
        raise FileNotFoundError(f"intrinsics file {path} does not exist")
    try:  # JSON is YAML
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"intrinsics file {path} could not be read: {e}") from e
    if not isinstance(data, dict):
        return data, None
    size = None
    for w, h in (("width", "height"), ("image_width", "image_height")):
        if w in data and h in data:
            size = (int(data[w]), int(data[h]))
    for key in ("K", "k"):
        if key in data:
            return data[key], size
    if isinstance(data.get("camera_matrix"), dict) and "data" in data["camera_matrix"]:
        return data["camera_matrix"]["data"], size
    if {"fx", "fy", "cx", "cy"} <= set(data):
        return [data["fx"], data["fy"], data["cx"], data["cy"]], size
    raise ValueError(f"intrinsics file {path}: expected a CameraInfo's K (or k, or "
                     f"camera_matrix.data) or the keys fx, fy, cx, cy, found {sorted(data)}")


def check_intrinsics_fit(k: np.ndarray, shape: tuple[int, int]) -> None:
    """Raise when the principal point lies outside an image of ``shape`` (H, W): intrinsics
    of another resolution (e.g. 1280 x 720 calibration for a 640 x 480 image)."""
    height, width = shape
    cx, cy = k[0, 2], k[1, 2]
    if not (-0.5 <= cx <= width - 0.5 and -0.5 <= cy <= height - 0.5):
        raise ValueError(f"intrinsics do not fit the {width} x {height} depth image: the "
                         f"principal point ({cx:g}, {cy:g}) lies outside it (intrinsics of "
                         "another resolution? scale fx, fy, cx, cy with the image)")


def valid_pixels(depth) -> np.ndarray:
    """(H, W) bool: the pixels with a reading (finite and above zero), those depth_to_points
    turns into points, row by row."""
    depth = np.asarray(depth)
    return np.isfinite(depth) & (depth > 0)


def depth_to_points(depth, intrinsics, mask=None, depth_scale: float = 1.0,
                    convention: str = "opencv") -> np.ndarray:
    """(P, 3) camera-frame points, metres, one per valid pixel of ``depth`` inside ``mask``.

    ``depth``: (H, W), times ``depth_scale`` in metres, zero or non-finite for no reading;
    ``intrinsics``: (fx, fy, cx, cy) or a 3 x 3 K in ``convention`` (PIXEL_CONVENTIONS);
    ``mask``: (H, W), nonzero where the object is.
    Raises when the mask is of another size, the intrinsics do not fit the image, no pixel is
    valid, or the depth is plainly not in metres after scaling.
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth: expected an (H, W) image, got shape {depth.shape}")
    if not depth_scale > 0:
        raise ValueError(f"depth_scale must be positive, got {depth_scale}")
    k = intrinsics_matrix(intrinsics, convention)
    check_intrinsics_fit(k, depth.shape)
    z = depth.astype(np.float64) * depth_scale
    valid = valid_pixels(z)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape[:2] != depth.shape:
            raise ValueError(f"mask: {mask.shape[1]} x {mask.shape[0]} pixels, the depth image "
                             f"{depth.shape[1]} x {depth.shape[0]}: they must match")
        if mask.ndim == 3:  # an RGB(A) mask image: any channel set
            mask = mask.any(axis=2)
        valid &= mask.astype(bool)
    if not valid.any():
        where = " inside the mask" if mask is not None else ""
        raise ValueError(f"depth: no valid pixel{where} (all zero or non-finite)")
    median = float(np.median(z[valid]))
    if median > MAX_DEPTH_M:
        raise ValueError(f"depth: the median reading is {median:g} m after depth_scale "
                         f"{depth_scale:g}; the image is plainly in millimetres (pass "
                         "depth_scale=0.001, --depth-scale 0.001)")
    v, u = np.nonzero(valid)
    zv = z[v, u]
    x = (u - k[0, 2]) * zv / k[0, 0]  # pixel centres at integer coordinates (OpenCV)
    y = (v - k[1, 2]) * zv / k[1, 1]
    return np.stack([x, y, zv], axis=1)


def points_to_depth(points_cam, intrinsics, shape: tuple[int, int]) -> np.ndarray:
    """The depth image (H, W) of camera-frame points: each pixel the nearest point projected
    into it (a z-buffer), 0 where none. The inverse of depth_to_points for points that lie on
    pixel rays (as ray-cast views do)."""
    points = np.asarray(points_cam, dtype=np.float64)
    k = intrinsics_matrix(intrinsics)
    height, width = shape
    depth = np.full((height, width), np.inf)
    front = points[:, 2] > 0
    p = points[front]
    # pixel (u, v) spans [u - 0.5, u + 0.5) (OpenCV's centres at integer coordinates)
    u = np.floor(p[:, 0] / p[:, 2] * k[0, 0] + k[0, 2] + 0.5).astype(np.int64)
    v = np.floor(p[:, 1] / p[:, 2] * k[1, 1] + k[1, 2] + 0.5).astype(np.int64)
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    np.minimum.at(depth, (v[inside], u[inside]), p[inside, 2])
    depth[~np.isfinite(depth)] = 0.0
    return depth


def auto_depth_scale(depth) -> float:
    """Metres per unit of ``depth`` judged by its dtype: integer depth is millimetres, floating
    point depth metres."""
    kind = np.asarray(depth).dtype.kind
    if kind in "iu":
        return INTEGER_DEPTH_SCALE
    if kind == "f":
        return FLOAT_DEPTH_SCALE
    raise ValueError(f"depth: expected integer or floating-point readings, got dtype "
                     f"{np.asarray(depth).dtype}")


def _read_image(path: Path, what: str) -> np.ndarray:
    """The array of a .png (Pillow) or .npy file; raises naming ``what`` and the file."""
    if not path.is_file():
        raise FileNotFoundError(f"{what} {path} does not exist")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            return np.load(path)
        if suffix == ".png":
            from PIL import Image

            with Image.open(path) as image:
                if what == "depth image" and image.mode in ("L", "P", "RGB", "RGBA", "LA"):
                    raise ValueError(f"it is an 8-bit {image.mode} image, which holds no depth "
                                     "(a visualisation?); save the depth as a 16-bit PNG or .npy")
                return np.array(image)
    except (OSError, ValueError) as e:
        raise ValueError(f"{what} {path} could not be read: {e}") from e
    raise ValueError(f"{what} {path}: unsupported format {suffix!r} (use .png or .npy)")


def load_depth_image(path) -> np.ndarray:
    """(H, W) depth readings as stored (integer or float), from a 16-bit PNG or an .npy."""
    path = Path(path)
    depth = _read_image(path, "depth image")
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise ValueError(f"depth image {path}: expected one channel (H, W), got shape "
                         f"{depth.shape}")
    return depth


def load_mask(path) -> np.ndarray:
    """(H, W) bool, true where the object is: the nonzero pixels of a PNG (of any mode; an
    alpha channel is ignored, colour channels count when any is nonzero) or an .npy."""
    path = Path(path)
    mask = _read_image(path, "mask")
    if path.suffix.lower() == ".png" and mask.ndim == 3 and mask.shape[2] in (2, 4):
        mask = mask[:, :, :-1]  # LA / RGBA: the alpha channel says nothing about the object
    if mask.ndim == 3:
        mask = mask.any(axis=2)
    if mask.ndim != 2:
        raise ValueError(f"mask {path}: expected an (H, W) image, got shape {mask.shape}")
    return mask.astype(bool)


def load_instances(path) -> np.ndarray:
    """(H, W) integer object ids, 0 for no object, of an instance mask: a single-channel PNG
    (8 or 16 bit) or an integer .npy."""
    path = Path(path)
    ids = _read_image(path, "instance mask")
    if ids.ndim != 2 or not np.issubdtype(ids.dtype, np.integer):
        raise ValueError(f"instance mask {path}: expected an (H, W) image of integer ids (a "
                         f"single-channel 8- or 16-bit PNG or an integer .npy), got shape "
                         f"{ids.shape} of {ids.dtype}")
    return ids


def load_camera_pose(path) -> np.ndarray:
    """The 4 x 4 rigid ``T_world_camera`` in a .npy, .txt or .json file; raises when the file
    holds anything else (a scaled, sheared or projective matrix)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"camera pose {path} does not exist")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            pose = np.load(path)
        elif suffix == ".txt":
            pose = np.loadtxt(path, ndmin=2)
        elif suffix == ".json":
            pose = json.loads(path.read_text())
            if isinstance(pose, dict):
                if "T_world_camera" not in pose:
                    raise ValueError(f"expected the key 'T_world_camera', found {sorted(pose)}")
                pose = pose["T_world_camera"]
        else:
            raise ValueError(f"unsupported format {suffix!r} (use .npy, .txt or .json)")
        pose = np.asarray(pose, dtype=np.float64)
    except (OSError, ValueError, TypeError) as e:
        raise ValueError(f"camera pose {path} could not be read: {e}") from e
    return camera_pose_matrix(pose, f"camera pose {path}")


def camera_pose_matrix(pose, name: str = "camera pose") -> np.ndarray:
    """``pose`` as a (4, 4) float64 T_world_camera, or a ValueError saying it is not rigid."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4 x 4 T_world_camera, got shape {pose.shape}")
    try:
        return validate_transforms(pose, name)[0]
    except ValueError as e:
        raise ValueError(f"{e} (a T_world_camera holds the camera's rotation and its position "
                         "in metres; give the pose itself, not a projection or a scaled "
                         "matrix)") from None
