"""Depth images to points (vsigd.data.camera), the object's points without a mask
(vsigd.data.segmentation), the camera files, the errors bad input gets, and grasps from depth
kept clear of the table (vsigd.grasping)."""

import json

import numpy as np
import pytest
from depth_helpers import (
    HEIGHT,
    T_WORLD_CAMERA,
    WIDTH,
    box_distance,
    box_mesh,
    intrinsics,
    render,
    table_mesh,
)
from scipy.spatial import cKDTree

from vsigd.data.camera import (
    auto_depth_scale,
    depth_to_points,
    load_camera_pose,
    load_depth_image,
    load_intrinsics,
    load_mask,
    points_to_depth,
)
from vsigd.data.segmentation import (
    MIN_ABOVE_MARGIN_M,
    level_plane_under,
    object_points,
    parse_crop,
    table_top_object,
)
from vsigd.geometry import gripper
from vsigd.geometry.transforms import invert, make_transform, transform_points
from vsigd.grasping import (
    TABLE_MARGIN_M,
    GraspGenerator,
    TableWarning,
    clears_table,
    plane_in_frame,
)


@pytest.fixture(scope="module")
def box_alone():
    return render([box_mesh()])


@pytest.fixture(scope="module")
def box_on_table():
    return render([box_mesh(), table_mesh()])


def _same_points(a, b):
    """Every point of ``a`` is one of ``b`` and the other way round."""
    return (len(a) == len(b) and cKDTree(b).query(a)[0].max() < 1e-9
            and cKDTree(a).query(b)[0].max() < 1e-9)


def test_depth_of_a_box_becomes_points_on_its_surface(box_alone):
    depth, owner = box_alone
    assert (owner == 0).sum() > 100  # the box fills a good part of the small image
    points = depth_to_points(depth, intrinsics())
    assert len(points) == (depth > 0).sum()
    assert box_distance(transform_points(T_WORLD_CAMERA, points)).max() < 1e-3
    # camera frame: z forward, every point in front of the camera
    assert (points[:, 2] > 0).all()
    np.testing.assert_allclose(points_to_depth(points, intrinsics(), depth.shape), depth,
                               atol=1e-9)
    # a mask keeps its pixels; (fx, fy, cx, cy) is the same camera as the 3 x 3 K
    mask = np.zeros_like(depth, dtype=bool)
    mask[:, : WIDTH // 2] = True
    k = intrinsics()
    half = depth_to_points(depth, (k[0, 0], k[1, 1], k[0, 2], k[1, 2]), mask=mask)
    assert len(half) == (mask & (depth > 0)).sum() and (half[:, 0] < 0.01).all()


def test_pixel_centres_follow_opencv_and_the_corner_convention_is_an_option(box_alone):
    depth, _ = box_alone
    k = intrinsics()
    # OpenCV's convention: the image centre of a W-pixel-wide camera is (W - 1) / 2, and the
    # pixel there looks along the optical axis
    assert k[0, 2] == (WIDTH - 1) / 2 and k[1, 2] == (HEIGHT - 1) / 2
    axis = np.zeros((3, 3))
    axis[1, 1] = 0.5
    np.testing.assert_allclose(depth_to_points(axis, (100.0, 100.0, 1.0, 1.0)), [[0, 0, 0.5]])
    # the same camera in the corner convention (the top-left pixel's centre at (0.5, 0.5))
    corner = k.copy()
    corner[:2, 2] += 0.5
    np.testing.assert_allclose(depth_to_points(depth, corner, convention="corner"),
                               depth_to_points(depth, k), atol=1e-12)
    # read in the wrong convention, every point is half a pixel off: millimetres at this
    # coarse camera (f = 72 px, 0.35 m away), off the box's surface
    wrong = depth_to_points(depth, corner)
    assert np.median(box_distance(transform_points(T_WORLD_CAMERA, wrong))) > 1e-3
    with pytest.raises(ValueError, match="pixel convention: expected one of opencv, corner"):
        depth_to_points(depth, k, convention="centre")


def test_camera_info_files_are_read_as_robots_hand_them_over(tmp_path):
    k = intrinsics()
    ros1 = {"height": HEIGHT, "width": WIDTH, "distortion_model": "plumb_bob",
            "D": [0.0] * 5, "K": k.ravel().tolist(), "P": [0.0] * 12}
    (tmp_path / "camera_info.yaml").write_text(
        "\n".join(f"{key}: {value}" for key, value in ros1.items()) + "\n")
    (tmp_path / "ros2.json").write_text(json.dumps({"height": HEIGHT, "width": WIDTH,
                                                    "k": k.ravel().tolist()}))
    (tmp_path / "ost.yaml").write_text(
        f"image_width: {WIDTH}\nimage_height: {HEIGHT}\ncamera_name: depth\n"
        f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: {k.ravel().tolist()}\n")
    for name in ("camera_info.yaml", "ros2.json", "ost.yaml"):
        path = str(tmp_path / name)
        np.testing.assert_allclose(load_intrinsics(path, image_shape=(HEIGHT, WIDTH)), k)
        with pytest.raises(ValueError, match=rf"is for {WIDTH} x {HEIGHT} images, the depth "
                                             rf"image is 640 x 480"):
            load_intrinsics(path, image_shape=(480, 640))
    # the corner convention moves the principal point by half a pixel, into OpenCV's
    np.testing.assert_allclose(load_intrinsics(str(tmp_path / "ros2.json"), "corner")[:2, 2],
                               k[:2, 2] - 0.5)
    np.testing.assert_allclose(load_intrinsics("100,100,39.5,29.5", "corner")[:2, 2],
                               [39.0, 29.0])
    (tmp_path / "bad.yaml").write_text("fx: 1\nwidth: 3\n")
    with pytest.raises(ValueError, match=r"expected a CameraInfo's K .* found \['fx', 'width'\]"):
        load_intrinsics(str(tmp_path / "bad.yaml"))


def test_millimetres_scaled_to_metres_give_the_same_points(box_alone):
    depth, _ = box_alone
    millimetres = np.round(depth * 1000).astype(np.uint16)
    assert auto_depth_scale(millimetres) == 0.001 and auto_depth_scale(depth) == 1.0
    points = depth_to_points(millimetres, intrinsics(), depth_scale=0.001)
    # 1 mm of rounding in z moves a point under 1.5 mm along its ray at this field of view
    assert box_distance(transform_points(T_WORLD_CAMERA, points)).max() < 1.5e-3


def test_box_on_a_table_is_segmented_without_a_mask(box_on_table):
    depth, owner = box_on_table
    points = depth_to_points(depth, intrinsics())
    on_box = points[owner[depth > 0] == 0]
    height = transform_points(T_WORLD_CAMERA, on_box)[:, 2]
    expected = on_box[height > MIN_ABOVE_MARGIN_M + 1e-3]  # the table's band is left out
    for pose in (None, T_WORLD_CAMERA):  # with a pose the table must also be level
        found, (normal, offset) = table_top_object(points, pose)
        assert box_distance(transform_points(T_WORLD_CAMERA, found)).max() < 1e-3
        assert len(found) >= len(expected)
        assert cKDTree(found).query(expected)[0].max() < 1e-9
        # the table top, world z = 0: a camera point's height is its world z (the box's foot
        # among the table's inliers tilts the fit by a few hundredths of a millimetre)
        np.testing.assert_allclose(points @ normal + offset,
                                   transform_points(T_WORLD_CAMERA, points)[:, 2], atol=1e-4)
    # a world whose z is the image's x axis (a pose of the wrong convention): nothing level,
    # and the error says what to give instead
    tilted = make_transform(np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0.0]]))
    with pytest.raises(ValueError, match=r"no level .*give --mask .* or --crop"):
        table_top_object(points, tilted)


@pytest.mark.parametrize("thickness, level", [(0.005, 0.0), (0.02, 0.0), (0.02, 1.0),
                                               (0.006, 1.0)])
def test_objects_a_few_millimetres_thick_are_found_above_the_noise(thickness, level):
    # a flat box (scissors, a knife lying down) on the table, clean or as a D435 sees it
    import trimesh

    from vsigd.data.depth_noise import apply_depth_noise

    flat = trimesh.creation.box((0.08, 0.05, thickness))
    flat.apply_translation([0.0, 0.0, thickness / 2])
    depth, owner = render([flat, table_mesh()])
    depth = apply_depth_noise(depth, rng=np.random.default_rng(3), level=level)
    found, (normal, offset) = table_top_object(depth_to_points(depth, intrinsics()),
                                               T_WORLD_CAMERA)
    world = transform_points(T_WORLD_CAMERA, found)
    seen = ((owner == 0) & (depth > 0)).sum()
    # most of its top is found, and nothing of the table away from its outline: the noise's
    # pixel jitter moves a few of its edge readings by a pixel or two (5 mm each at this coarse
    # camera), no further than the cluster radius
    assert len(found) >= 0.7 * seen
    outside = np.maximum(np.abs(world[:, 0]) - 0.04, np.abs(world[:, 1]) - 0.025)
    assert (outside < 0.006).mean() >= 0.95 and outside.max() < 0.02
    assert world[:, 2].min() > 0.0 and world[:, 2].max() < thickness + 0.006


def test_crop_keeps_the_box_in_the_world_or_the_camera_frame(box_on_table):
    depth, owner = box_on_table
    points = depth_to_points(depth, intrinsics())
    on_box = points[owner[depth > 0] == 0]
    world = transform_points(T_WORLD_CAMERA, on_box)
    lo, hi = world.min(axis=0) - 0.005, world.max(axis=0) + 0.005
    lo[2] = 0.005  # above the table
    crop = f"{lo[0]},{lo[1]},{lo[2]},{hi[0]},{hi[1]},{hi[2]}"
    found, plane = object_points(points, T_WORLD_CAMERA, crop)
    assert _same_points(found, on_box[world[:, 2] >= 0.005]) and plane is None
    # without a pose the crop is in the camera frame (the box's bounds there hold some table)
    box = np.concatenate([on_box.min(axis=0), on_box.max(axis=0)])
    inside = (points >= box[:3]).all(1) & (points <= box[3:]).all(1)
    assert _same_points(object_points(points, None, box)[0], points[inside])
    assert cKDTree(points[inside]).query(on_box)[0].max() < 1e-9
    with pytest.raises(ValueError, match=r"no point .* inside the box .*world frame.*--mask"):
        object_points(points, T_WORLD_CAMERA, "5,5,5,6,6,6")


def test_bad_depth_input_gets_an_error_that_names_it(box_on_table):
    depth, _ = box_on_table
    k = intrinsics()
    with pytest.raises(ValueError, match="no valid pixel inside the mask"):
        mask = np.zeros_like(depth, dtype=bool)
        mask[0, 0] = True
        depth_to_points(np.where(mask, 0.0, depth), k, mask=mask)
    with pytest.raises(ValueError, match="intrinsics do not fit the 80 x 60 depth image"):
        depth_to_points(depth, (k[0, 0], k[1, 1], 320.0, 240.0))
    with pytest.raises(ValueError, match="mask: 40 x 30 pixels, the depth image 80 x 60"):
        depth_to_points(depth, k, mask=np.ones((30, 40), bool))
    with pytest.raises(ValueError, match="plainly in millimetres .*--depth-scale 0.001"):
        depth_to_points((depth * 1000).astype(np.uint16), k, depth_scale=1.0)
    flat, _ = render([table_mesh()])
    with pytest.raises(ValueError, match=r"no point stands above the table plane by more than "
                                         r"its depth noise \(2.0-2.0 mm"):
        table_top_object(depth_to_points(flat, k))
    with pytest.raises(ValueError, match="each min must be below its max"):
        parse_crop("0,0,0,-1,1,1")
    with pytest.raises(ValueError, match="expected 6 finite numbers"):
        parse_crop("0,0,0,1,1")


def test_camera_files_are_read_and_checked(box_alone, tmp_path):
    from PIL import Image

    depth, owner = box_alone
    millimetres = np.round(depth * 1000).astype(np.uint16)
    Image.fromarray(millimetres).save(tmp_path / "depth.png")
    read = load_depth_image(tmp_path / "depth.png")
    assert read.dtype == np.uint16 and (read == millimetres).all()
    Image.fromarray((depth > 0).astype(np.uint8) * 255).save(tmp_path / "eight_bit.png")
    with pytest.raises(ValueError, match="8-bit L image, which holds no depth"):
        load_depth_image(tmp_path / "eight_bit.png")
    rgba = np.zeros((HEIGHT, WIDTH, 4), np.uint8)
    rgba[..., 3] = 255  # opaque everywhere: alpha says nothing about the object
    rgba[owner == 0, 1] = 200
    Image.fromarray(rgba).save(tmp_path / "mask.png")
    assert (load_mask(tmp_path / "mask.png") == (owner == 0)).all()
    (tmp_path / "K.json").write_text(json.dumps({"K": intrinsics().tolist()}))
    np.testing.assert_allclose(load_intrinsics(str(tmp_path / "K.json")), intrinsics())
    np.savetxt(tmp_path / "pose.txt", T_WORLD_CAMERA)
    np.testing.assert_allclose(load_camera_pose(tmp_path / "pose.txt"), T_WORLD_CAMERA)
    (tmp_path / "pose.json").write_text(json.dumps({"T_world_camera": T_WORLD_CAMERA.tolist()}))
    np.testing.assert_allclose(load_camera_pose(tmp_path / "pose.json"), T_WORLD_CAMERA)
    scaled = T_WORLD_CAMERA.copy()
    scaled[:3, :3] *= 1.1
    np.save(tmp_path / "scaled.npy", scaled)
    with pytest.raises(ValueError, match=r"camera pose .*scaled.npy.* not rigid"):
        load_camera_pose(tmp_path / "scaled.npy")
    np.save(tmp_path / "three.npy", np.eye(3))
    with pytest.raises(ValueError, match="expected a 4 x 4 T_world_camera"):
        load_camera_pose(tmp_path / "three.npy")


# --- grasps clear of the table ----------------------------------------------------------------


def _box_grasp(from_below: bool, pinch_height: float) -> np.ndarray:
    """T_world_grasp with the pinch centre over the box's centre at ``pinch_height``: the hand
    coming down from above, or up from under the table."""
    R = np.eye(3) if from_below else np.diag([1.0, -1.0, -1.0])  # gripper z: the approach
    centre = np.array([0.01, -0.02, pinch_height])
    return make_transform(R, centre - R @ gripper.PINCH_CENTRE)


def _lowest_surface_height(T_world_grasp: np.ndarray) -> np.ndarray:
    """(N,) world z of each hand's lowest surface point (the test table's top is z = 0)."""
    surface = gripper.surface_points(4000, seed=3)
    return (surface @ T_world_grasp[:, :3, :3].transpose(0, 2, 1)
            + T_world_grasp[:, None, :3, 3])[..., 2].min(axis=1)


def test_table_filter_drops_hands_that_reach_below_the_table(box_on_table):
    depth, owner = box_on_table
    points = depth_to_points(depth, intrinsics())
    _, fitted = table_top_object(points, T_WORLD_CAMERA)
    # the level plane under a masked object's lowest points: the table, a pixel's step higher
    normal, offset = level_plane_under(points[owner[depth > 0] == 0], T_WORLD_CAMERA)
    np.testing.assert_allclose(normal, fitted[0], atol=1e-4)
    assert 0 <= fitted[1] - offset < 3e-3
    # from above at half the box's height, from under the table, and from above low enough that
    # the fingertips sink half the margin (inside it) and 3 mm beyond it into the table
    tip = gripper.FINGERTIP_Z - gripper.PINCH_CENTRE[2]
    world = np.stack([_box_grasp(False, 0.05), _box_grasp(True, 0.05),
                      _box_grasp(False, tip - TABLE_MARGIN_M / 2),
                      _box_grasp(False, tip - TABLE_MARGIN_M - 0.003)])
    camera = invert(T_WORLD_CAMERA) @ world
    assert clears_table(camera, fitted).tolist() == [True, False, True, False]
    # the hand's vertices give its lowest point exactly: no surface point lies lower
    rng = np.random.default_rng(0)
    turned = make_transform(np.linalg.qr(rng.normal(size=(3, 3)))[0], [0.0, 0.0, 0.05]) @ world
    exact = gripper.lowest_heights(turned, [0.0, 0.0, 1.0], 0.0)
    sampled = _lowest_surface_height(turned)
    assert (exact <= sampled + 1e-12).all() and (sampled - exact < 3e-3).all()


def test_an_object_whose_grasps_all_reach_into_the_table_is_drawn_again_with_its_cost(
        tiny_grasp_ebm_ckpt, box_on_table, monkeypatch):
    """GrOpt without a table cost (its default) draws once more with TABLE_RESCUE_GAMMA where
    none of the grasps clears the table; without GrOpt that object gets no grasp."""
    from vsigd.grasping import TABLE_RESCUE_GAMMA

    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt)
    weights = []

    def stand_in(cloud, num, settings=None, **kwargs):  # hands 20 cm under or over the table
        weights.append(settings.gropt.gamma_table)
        T = np.tile(np.eye(4), (num, 1, 1))
        T[:, :3, 3] = cloud.mean(axis=0) + [0.0, 0.0, 0.2 if weights[-1] > 0 else -0.2]
        return T, np.zeros(num)

    monkeypatch.setattr(generator, "generate", stand_in)
    depth, _ = box_on_table
    seen = {"depth": depth, "intrinsics": intrinsics(), "camera_pose": T_WORLD_CAMERA, "num": 4}
    gropt = generator.settings.override({"gropt.enabled": True})
    assert gropt.gropt.gamma_table == 0
    kept = generator.generate_from_depth(**seen, settings=gropt)
    assert weights == [0.0, 0.0, 0.0, TABLE_RESCUE_GAMMA]  # 1x, 2x, 4x the grasps, the rescue
    assert len(kept.grasps_world) == 4 and (kept.grasps_world[:, 2, 3] > 0.1).all()
    weights.clear()
    with pytest.raises(ValueError, match="no grasp clears the table"):
        generator.generate_from_depth(**seen, settings=gropt.override({"gropt.enabled": False}))
    assert weights == [0.0, 0.0, 0.0]


@pytest.mark.usefixtures("one_torch_thread")
def test_grasps_from_depth_keep_the_hand_above_the_table(tiny_grasp_ebm_ckpt, box_on_table,
                                                         monkeypatch):
    generator = GraspGenerator.from_checkpoint(tiny_grasp_ebm_ckpt)
    depth, _ = box_on_table
    num = 8
    seen = {"depth": depth, "intrinsics": intrinsics(), "camera_pose": T_WORLD_CAMERA}
    kept = generator.generate_from_depth(**seen, num=num, seed=0)
    assert kept.grasps_camera.shape == (num, 4, 4)
    assert (_lowest_surface_height(kept.grasps_world) >= -TABLE_MARGIN_M).all()
    np.testing.assert_allclose(kept.table_plane[0], T_WORLD_CAMERA[2, :3], atol=1e-3)
    # the table reaches the sampler as the cloud's support plane (the world's z = 0 here): the
    # grasps are generate's with it, which the selection ranked clear of the table first
    plane = plane_in_frame(kept.table_plane, T_WORLD_CAMERA)
    np.testing.assert_allclose([*plane[0], plane[1]], [0, 0, 1, 0], atol=1e-3)
    cloud = transform_points(T_WORLD_CAMERA, kept.points_camera)
    for factor in (1, 2, 4):  # the tiny model draws no more candidates than asked (oversample 1)
        direct, _ = generator.generate(cloud, num * factor, seed=0,
                                       viewpoint=T_WORLD_CAMERA[:3, 3], support_plane=plane)
        if clears_table(direct[:num], ([0, 0, 1.0], 0.0)).all():
            break
    assert kept.table_dropped == 0
    np.testing.assert_allclose(kept.grasps_world, direct[:num], atol=1e-9)
    # unfiltered, the tiny model puts hands under the table
    raw = generator.generate_from_depth(**seen, num=num, seed=0, table_clearance=False)
    assert (_lowest_surface_height(raw.grasps_world) < -TABLE_MARGIN_M).any()
    # the filter alone (the sampler told of no table): the filtered grasps are the first that
    # clear it of the smallest such sample that holds num of them, in its order
    blind = generator.generate_from_depth(**seen, num=num, seed=0, support_plane=None)
    assert blind.table_dropped > 0
    for factor in (1, 2, 4):
        raw = generator.generate_from_depth(**seen, num=num * factor, seed=0,
                                            table_clearance=False)
        clear = np.flatnonzero(clears_table(raw.grasps_camera, raw.table_plane))
        if len(clear) >= num:
            break
    np.testing.assert_allclose(blind.grasps_camera, raw.grasps_camera[clear[:num]], atol=1e-9)
    np.testing.assert_allclose(blind.energies, raw.energies[clear[:num]])
    assert blind.table_dropped == clear[num - 1] + 1 - num
    # no refill rounds: fewer than asked come back, with a warning that says why
    monkeypatch.setattr("vsigd.grasping.MAX_TABLE_OVERSAMPLE", 1)
    with pytest.warns(TableWarning, match=r"only \d of the 8 grasps asked for clear the table: "
                      r"\d+ of the 8 grasps sampled .*--no-table-filter"):
        short = generator.generate_from_depth(**seen, num=num, seed=0, support_plane=None)
    assert 0 < len(short.grasps_camera) < num
