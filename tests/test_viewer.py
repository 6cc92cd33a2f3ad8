"""Seeing grasps: the self-contained 3D page, the PNG render, ``python -m vsigd view`` and the
wandb 3D payload, on small synthetic scenes (no model needed)."""

import json
import re

import numpy as np
import pytest
import trimesh
from PIL import Image

from vsigd.callbacks.common import SEGMENT_SAMPLES, object3d_payload
from vsigd.cli import main
from vsigd.plots.figures import DPI
from vsigd.plots.grasp_page import scene_figure, write_grasp_page
from vsigd.plots.grasp_scene import RENDER_VIEWS, VIEW_SIZE, GraspScene, render_scene


def hand_traces(figure):
    """The figure's hands: its line traces, in the grasps' order."""
    return [tr for tr in figure.data if tr.type == "scatter3d" and tr.mode == "lines"]


def random_grasps(n, seed=0):
    rng = np.random.default_rng(seed)
    grasps = np.stack([trimesh.transformations.random_rotation_matrix(rng.random(3))
                       for _ in range(n)])
    grasps[:, :3, 3] = rng.normal(0, 0.05, (n, 3))
    return grasps


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box((0.06, 0.04, 0.1))
    points, _ = trimesh.sample.sample_surface(mesh, 5000, seed=0)
    return mesh, np.asarray(points)


def test_page_holds_the_grasps_asked_for_without_any_network(box, tmp_path):
    mesh, points = box
    scene = GraspScene(points, random_grasps(9), scores=np.linspace(-2, 3, 9), mesh=mesh,
                       title="box")
    for k in (9, 4):
        figure = scene_figure(scene.top(k))
        hands = hand_traces(figure)
        assert len(hands) == k and [h.meta for h in hands] == list(range(k))
        path = write_grasp_page(tmp_path / f"top{k}.html", scene.top(k))
        text = path.read_text(encoding="utf-8")
        assert not re.search(r'<script[^>]+src="https?:', text)  # plotly.js is in the page
        assert "Plotly.newPlot" in text and f"box: {k} grasps" in text
    assert not list(tmp_path.glob(".*"))  # written atomically: no temporary left
    # coloured by energy, the best (first) hand the scale's best end; clouds subsampled
    assert scene.colour_by == "score"
    legend = scene.legend()
    assert hands[0].line.color == legend["stops"][0]
    assert len({h.line.color for h in hands}) == 4
    cloud = next(tr for tr in figure.data if tr.type == "scatter3d" and tr.mode == "markers")
    assert 0 < len(cloud.x) <= 3000
    (shaded,) = [tr for tr in figure.data if tr.type == "mesh3d"]
    assert len(shaded.i) == len(mesh.faces) and figure.layout.scene.aspectmode == "data"


def test_pages_of_a_report_share_one_script(box, tmp_path):
    mesh, points = box
    scene = GraspScene(points, random_grasps(5), mesh=mesh)
    first = write_grasp_page(tmp_path / "a.html", scene, shared_script=True)
    second = write_grasp_page(tmp_path / "b.html", scene.top(2), shared_script=True)
    script = tmp_path / "plotly.min.js"
    assert script.stat().st_size > 1_000_000  # plotly.js itself, once
    for page in (first, second):
        text = page.read_text(encoding="utf-8")
        assert 'src="plotly.min.js"' in text and page.stat().st_size < 400_000


def test_page_colours_by_outcome_and_names_the_failure(box, tmp_path):
    mesh, points = box
    success = np.array([True, False, True, False, False])
    reason = np.array(["success", "slipped", "success", "empty", "lost_shaking"])
    scene = GraspScene(points, random_grasps(5), scores=np.arange(5.0), success=success,
                       reason=reason)
    hands = hand_traces(scene_figure(scene))
    assert scene.colour_by == "outcome"
    colours = [h.line.color for h in hands]
    assert colours[0] == colours[2] != colours[1] == colours[3]
    green, red = (e["colour"] for e in scene.legend()["entries"])
    assert colours[0] == green and colours[1] == red
    assert "held" in hands[0].hovertext and "lost (slipped)" in hands[1].hovertext
    assert "energy 1" in hands[1].hovertext
    # one legend entry per outcome, named with its count
    assert [h.name for h in hands if h.showlegend] == ["held (2)", "lost (3)"]
    assert {h.legendgroup for h in hands} == {"held", "lost"}


def test_a_scene_is_coloured_by_object(box, tmp_path):
    _, points = box
    # two objects: the box and the box moved 10 cm; grasps of one, then the other
    cloud = np.concatenate([points, points + [0.1, 0, 0]])
    point_ids = np.repeat([1, 2], len(points))
    scene = GraspScene(cloud, random_grasps(4), scores=np.arange(4.0),
                       object_ids=np.array([2, 1, 1, 2]), point_ids=point_ids)
    assert scene.colour_by == "object"
    figure = scene_figure(scene, max_points=len(cloud))
    hands = [h.line.color for h in hand_traces(figure)]
    assert hands[0] == hands[3] != hands[1] == hands[2]
    cloud_trace = next(tr for tr in figure.data if tr.mode == "markers")
    dots = list(cloud_trace.marker.color)
    # each object's points in the colour of its grasps
    assert set(dots[:len(points)]) == {hands[1]} and set(dots[len(points):]) == {hands[0]}
    assert [e["label"] for e in scene.legend()["entries"]] == ["object 1 (2)", "object 2 (2)"]
    assert scene.top(2).object_ids.tolist() == [2, 1]
    with pytest.raises(ValueError, match="point_ids has 3 entries for 10000 points"):
        GraspScene(cloud, random_grasps(4), point_ids=[1, 2, 3])
    assert render_scene(scene, tmp_path / "scene.png").is_file()


def test_mismatched_arrays_are_named():
    with pytest.raises(ValueError, match="success has 2 entries for 3 grasps"):
        GraspScene(np.zeros((10, 3)), random_grasps(3), success=[True, False])
    with pytest.raises(ValueError, match=r"grasps must be \(N, 4, 4\)"):
        GraspScene(np.zeros((10, 3)), np.zeros((3, 3, 3)))
    with pytest.raises(ValueError, match="positive number"):
        GraspScene(np.zeros((10, 3)), random_grasps(3)).top(0)


def test_png_render_is_readable_sized_and_not_blank(box, tmp_path):
    mesh, points = box
    scene = GraspScene(points, random_grasps(6), success=np.arange(6) % 2 == 0, mesh=mesh)
    path = render_scene(scene, tmp_path / "grasps.png")
    with Image.open(path) as image:
        assert image.size == (round(VIEW_SIZE[0] * len(RENDER_VIEWS) * DPI),
                              round(VIEW_SIZE[1] * DPI))
        pixels = np.asarray(image.convert("RGB"), dtype=np.float64)
    assert pixels.std() > 5  # not a blank canvas
    # green and red hands both drawn: pixels far more green than red, and the reverse
    r, g = pixels[..., 0], pixels[..., 1]
    assert ((g - r) > 60).sum() > 20 and ((r - g) > 60).sum() > 20


def test_view_command_writes_page_and_render(box, tmp_path, capsys):
    _, points = box
    npz = tmp_path / "grasps.npz"
    np.savez(npz, grasps=random_grasps(8), energies=np.linspace(0, 1, 8),
             success=np.arange(8) < 3, reason=np.array(["success"] * 3 + ["slipped"] * 5),
             points=points, config=np.array("{}"))
    assert main(["view", str(npz)]) == 0
    page = tmp_path / "grasps.html"
    assert capsys.readouterr().out.strip() == str(page)
    text = page.read_text(encoding="utf-8")
    assert "grasps.npz: 8 grasps" in text and "held (3)" in text and "lost (5)" in text

    cloud = tmp_path / "scan.npy"
    np.save(cloud, points[:500])
    mesh_file = tmp_path / "box.obj"
    box[0].export(mesh_file)
    out, png = tmp_path / "top.html", tmp_path / "top.png"
    assert main(["view", str(npz), "--pointcloud", str(cloud), "--mesh", str(mesh_file),
                 "--top", "3", "--out", str(out), "--render", str(png)]) == 0
    text = out.read_text(encoding="utf-8")
    assert "grasps.npz: 3 grasps" in text and "cloud (500 points)" in text
    assert '"type":"mesh3d"' in text
    with Image.open(png) as image:
        assert image.size[0] > image.size[1] > 100


def test_view_command_errors_name_the_problem(tmp_path, capsys):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, points=np.zeros((10, 3)))
    assert main(["view", str(foreign)]) == 1
    err = capsys.readouterr().err
    assert "holds no 'grasps'" in err and "python -m vsigd grasp" in err

    short = tmp_path / "short.npz"
    np.savez(short, grasps=random_grasps(4), energies=np.zeros(3))
    assert main(["view", str(short)]) == 1
    assert "'energies' has shape (3,) for 4 grasps" in capsys.readouterr().err

    no_points = tmp_path / "no_points.npz"
    np.savez(no_points, grasps=random_grasps(2))
    assert main(["view", str(no_points)]) == 1
    assert "--pointcloud" in capsys.readouterr().err
    assert main(["view", str(no_points), "--pointcloud", str(tmp_path / "none.npy")]) == 1
    assert "none.npy does not exist" in capsys.readouterr().err
    assert main(["view", str(tmp_path / "missing.npz")]) == 1
    assert "missing.npz does not exist" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.html"))


def test_wandb_object3d_payload_has_the_cloud_hands_and_boxes():
    cloud = np.random.default_rng(0).normal(0, 0.05, (3000, 3))
    grasps = random_grasps(5)
    success = np.array([True, False, True, True, False])
    payload = object3d_payload(cloud, grasps, success, max_points=1000)
    assert payload["type"] == "lidar/beta"
    points = payload["points"]
    assert points.shape == (1000 + 5 * 4 * SEGMENT_SAMPLES, 6)
    assert (points[:, 3:] >= 0).all() and (points[:, 3:] <= 255).all()
    hands = points[1000:, 3:].reshape(5, -1, 3)
    assert (hands[0] == hands[2]).all() and not (hands[0] == hands[1]).all()
    boxes = payload["boxes"]
    assert boxes.shape == (5,)
    assert [b["label"] for b in boxes] == ["held", "lost", "held", "held", "lost"]
    for box, T in zip(boxes, grasps, strict=True):
        corners = np.asarray(box["corners"])
        assert corners.shape == (8, 3) and len(box["color"]) == 3
        # the closing region sits between the fingers, about 0.1 m along the approach axis
        centre_in_gripper = T[:3, :3].T @ (corners.mean(0) - T[:3, 3])
        np.testing.assert_allclose(centre_in_gripper[:2], 0, atol=1e-9)
        assert 0.06 < centre_in_gripper[2] < 0.12
    json.dumps({"points": points.tolist(), "boxes": boxes.tolist()})  # what wandb writes
    assert object3d_payload(cloud[:10], grasps[:0])["points"].shape == (10, 6)


def test_loggers_that_are_not_wandb_get_no_3d_scenes(tmp_path):
    from types import SimpleNamespace

    from lightning.pytorch.loggers import CSVLogger

    from vsigd.callbacks.common import log_objects3d

    logger = CSVLogger(tmp_path)
    trainer = SimpleNamespace(loggers=[logger], global_step=0)
    # nothing is built for a CSV logger: a scene that could not be built raises nothing
    log_objects3d(trainer, "val/grasps_3d", [("not a cloud", None, None)])
    assert not (tmp_path / "lightning_logs").exists()
