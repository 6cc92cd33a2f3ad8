"""Stage 2's pieces: the energy network, the grasp data, the task through the real CLI (fit,
checkpoints, the VNN baseline) and its sampling hook."""

from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from vsigd.cli import main
from vsigd.data.grasp_data import GraspDataset
from vsigd.data.items import CloudSpec
from vsigd.data.shards import ShardReader, load_manifest, split_objects
from vsigd.geometry import gripper
from vsigd.geometry.transforms import validate_transforms
from vsigd.grasping import GraspGenerator
from vsigd.nets.grasp_energy import GraspEnergyNet, gripper_query_points
from vsigd.tasks.checkpoints import load_task

REPO = Path(__file__).resolve().parents[1]
TINY = str(REPO / "tests" / "configs" / "grasp_ebm_tiny.yaml")


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_query_points_sit_on_the_hand_and_between_the_fingers():
    points = gripper_query_points("gripper", 32, seed=0)
    assert points.shape == (32, 3)
    _, gap, _ = trimesh.proximity.closest_point(gripper.gripper_mesh(), points[:16])
    np.testing.assert_allclose(gap, 0, atol=1e-6)  # on the hand's surface
    assert gripper.in_closing_region(points[16:]).all()
    box = gripper_query_points("box", 30)
    assert box.shape == (30, 3) and (np.abs(box[:, :2]) <= 0.0875 + 1e-9).all()
    with pytest.raises(ValueError, match="query points kind"):
        gripper_query_points("sphere")


def test_energy_net_film_dropout_and_shapes():
    torch.manual_seed(0)
    net = GraspEnergyNet(num_points=8, point_dim=4, hidden=32, layers=10, dropout=0.5)
    features = torch.randn(2, 5, 8, 12)
    noise = torch.rand(2, 5)
    assert net(features, noise).shape == (2, 5)
    assert net.point_map.in_features == 12  # the per-point map took the shape model's width
    assert net.film_layers == [1, 3, 5, 7, 9]  # the 2nd, 4th, ... 10th layers
    assert len(net.layers) == 10
    assert not torch.equal(net(features, noise), net(features, noise))  # dropout while training
    net.eval()
    torch.testing.assert_close(net(features, noise), net(features, noise))
    # the noise level is an input: other levels, other energies
    assert not torch.allclose(net(features, noise), net(features, 1 - noise))


def test_low_rank_film_starts_as_the_identity_and_learns():
    torch.manual_seed(0)
    features, noise = torch.randn(2, 5, 8, 12), torch.rand(2, 5)
    full = GraspEnergyNet(num_points=8, point_dim=4, hidden=32, layers=4, dropout=0.0)
    low = GraspEnergyNet(num_points=8, point_dim=4, hidden=32, layers=4, dropout=0.0,
                         film_rank=3)
    full(features, noise), low(features, noise)  # the lazy per-point maps take their width
    assert "film.weight" in full.state_dict()  # checkpoints before the option still load
    cond_dim, out = 8 * 4 + 64, 2 * 32 * 2
    assert sum(p.numel() for p in low.film.parameters()) == cond_dim * 3 + 3 + 3 * out + out
    # gamma = beta = 0 at the start: the modulation is the identity, whatever the rank
    low_gb = low.film(torch.randn(7, cond_dim))
    torch.testing.assert_close(low_gb, torch.zeros_like(low_gb))
    # the zero-initialised second map gets gradients first, then the first map through it
    bottleneck = low.film[0].weight.detach().clone()
    opt = torch.optim.SGD(low.parameters(), lr=0.1)
    for _ in range(3):
        opt.zero_grad()
        (low(features, noise) - 1.0).pow(2).mean().backward()
        opt.step()
    assert low.film[1].weight.abs().sum() > 0
    assert not torch.equal(low.film[0].weight, bottleneck)
    for bad in (0, -2, True):
        with pytest.raises(ValueError, match="film_rank"):
            GraspEnergyNet(num_points=8, film_rank=bad)


def _dataset(root, split, **kwargs):
    return GraspDataset(root, split, **kwargs)


def _metric(item):
    """(cloud (P, 3), T_obj_grasp (G, 4, 4)) in metres back from an item's frames."""
    scale, center = item["scale"].double().numpy(), item["center"].double().numpy()
    cloud = item["points"].double().numpy() * scale + center
    T = item["T_ctr_grasp"].double().numpy().copy()
    T[:, :3, 3] += center
    return cloud, T


@pytest.mark.parametrize("kind", ["full", "partial"])
def test_items_hold_grasps_whose_closing_region_sees_the_cloud(tiny_dataset, kind):
    # train items are rotated: the cloud and the grasps must turn together; partial items may
    # only use grasps valid for their view, i.e. whose closing region holds a point of it
    ds = _dataset(tiny_dataset, "train", num_points=4096, num_grasps=16, cloud=CloudSpec(kind),
                  repeats=2)
    fractions = []
    for i in range(len(ds)):
        item = ds[i]
        cloud, T = _metric(item)
        validate_transforms(T, "T_obj_grasp")
        assert np.abs(item["points"].numpy()).max() < 1.0
        counts = gripper.closing_region_counts(cloud, T)
        fractions.append((counts > 0).mean())
    assert np.mean(fractions) > 0.97, fractions


@pytest.mark.parametrize("kind", ["full", "partial"])
def test_items_on_a_table_rest_on_it_and_keep_grasps_above_it(tiny_dataset, kind):
    from vsigd.sampling.selection import TABLE_MARGIN_M

    ds = _dataset(tiny_dataset, "train", num_points=4096, num_grasps=16, cloud=CloudSpec(kind),
                  table_prob=1.0)
    on = 0
    for i, (object_id, shard) in enumerate(ds.objects):
        cloud, T, on_table = ds._cloud_and_grasps(ds.reader.group(shard, object_id),
                                                  np.random.default_rng(i), object_id)
        if not on_table:  # no resting pose keeps one of its grasps: a free-space item
            continue
        on += 1
        # the object rests on the table (z = 0): none of its points under it, and the whole
        # cloud's lowest on it (a view from above may not see the foot)
        assert cloud[:, 2].min() > -1e-6 and (kind == "partial" or cloud[:, 2].min() < 0.01)
        # every grasp keeps the hand above the table, and still closes on the object
        assert (gripper.lowest_heights(T, [0, 0, 1.0], 0.0) >= -TABLE_MARGIN_M - 1e-9).all()
        assert (gripper.closing_region_counts(cloud, T) > 0).mean() > 0.9
        # the item turns it about the vertical alone: still on the table
        item_cloud, _ = _metric(ds[i])
        assert item_cloud[:, 2].min() > -1e-5
    assert on >= 0.5 * len(ds.objects)
    with pytest.raises(ValueError, match="table_prob must be in"):
        _dataset(tiny_dataset, "train", table_prob=2.0)


def test_resting_poses_of_a_box_and_the_grasps_that_clear_the_table():
    import trimesh

    from vsigd.data.resting_poses import resting_poses

    box = trimesh.creation.box((0.04, 0.06, 0.1))
    # grasps from above (gripper z down) and from below (gripper z up), the pinch centre at the
    # box's centre
    down, up = np.eye(4), np.eye(4)
    down[:3, :3] = np.diag([1.0, -1.0, -1.0])
    for T in (down, up):
        T[:3, 3] = -T[:3, :3] @ gripper.PINCH_CENTRE
    rest = resting_poses(box, np.stack([down, up]))
    np.testing.assert_allclose(rest.probabilities.sum(), 1.0)
    for pose, clear in zip(rest.poses, rest.clear, strict=True):
        resting = box.copy()
        resting.apply_transform(pose)
        assert abs(resting.bounds[0, 2]) < 1e-9  # on the table
        if abs(pose[2, 2]) > 0.99:  # standing on an end: the 10 cm side upright
            # the grasp that comes from under the table does not clear it
            assert clear.tolist() == ([True, False] if pose[2, 2] > 0 else [False, True])
    assert rest.draw(np.array([False, False]), np.random.default_rng(0)) is None


def test_validation_items_are_fixed_and_unrotated(tiny_dataset):
    ds = _dataset(tiny_dataset, "val", num_points=256, num_grasps=8, cloud=CloudSpec("full"))
    a, b = ds[0], ds[0]
    torch.testing.assert_close(a["T_ctr_grasp"], b["T_ctr_grasp"])
    manifest = load_manifest(tiny_dataset)
    object_id, shard = split_objects(manifest, "val")[0]
    group = ShardReader(tiny_dataset).group(shard, object_id)
    stored = group["grasps/transforms"][()][group["grasps/success"][()].astype(bool)]
    _, T = _metric(a)
    # every returned grasp is one of the object's stored successful grasps, in its frame
    d = np.abs(T[:, None] - stored[None]).max(axis=(2, 3)).min(axis=1)
    assert d.max() < 1e-5


def test_fit_fast_dev_run_through_the_cli(tiny_dataset, tiny_shape_vae_ckpt, tmp_path):
    assert main(["fit", "--config", TINY, f"--data.init_args.root={tiny_dataset}",
                 f"--model.init_args.shape_ckpt={tiny_shape_vae_ckpt}",
                 f"--run_dir={tmp_path / 'run'}", "--trainer.fast_dev_run=true"]) == 0


def test_vnn_baseline_config_trains_with_the_same_code(tiny_dataset, tmp_path):
    # configs/grasp_ebm_vnn.yaml on an untrained small VNN (its class and sizes given inline)
    vnn = ("{class_path: vsigd.nets.vnn.VNNShapeVAE, init_args: {channels: 8, blocks: 1, "
           "knn: 4, hidden: 16, decoder_layers: 2}}")
    assert main(["fit", "--config", TINY, "--config", str(REPO / "configs" / "grasp_ebm_vnn.yaml"),
                 f"--data.init_args.root={tiny_dataset}", "--model.init_args.shape_ckpt=null",
                 f"--model.init_args.shape_config={vnn}",
                 "--model.init_args.net.init_args.hidden=32",
                 "--model.init_args.net.init_args.layers=4", f"--run_dir={tmp_path / 'run'}",
                 "--trainer.max_epochs=1", "--data.init_args.batch_size=2",
                 "--data.init_args.num_grasps=4", "--data.init_args.num_points=[64,128]",
                 "--data.init_args.num_workers=0", "--trainer.enable_progress_bar=false",
                 "--wandb=false"]) == 0
    task = load_task(tmp_path / "run" / "checkpoints" / "last.ckpt", "grasp_ebm")
    assert type(task.shape_net).__name__ == "VNNShapeVAE"
    assert task.net.num_points == 30  # SE(3)-DiF's fixed query points
    assert task.shape_net.encoder.fc_in.weight.requires_grad is False  # frozen by default


def test_checkpoint_carries_the_shape_model(tiny_grasp_ebm_ckpt, tiny_shape_vae_ckpt, tmp_path):
    ckpt = torch.load(tiny_grasp_ebm_ckpt, weights_only=False)
    assert ckpt["vsigd"]["stage"] == "grasp_ebm"
    ckpt["hyper_parameters"]["shape_ckpt"] = str(tmp_path / "gone.ckpt")
    moved = tmp_path / "ebm.ckpt"
    torch.save(ckpt, moved)
    task = load_task(moved, "grasp_ebm")  # no shape checkpoint needed any more
    shape = load_task(tiny_shape_vae_ckpt, "shape_vae")
    for (name, a), (_, b) in zip(task.shape_net.state_dict().items(),
                                 shape.net.state_dict().items(), strict=True):
        torch.testing.assert_close(a, b, msg=name)


def test_the_generator_batches_objects_and_keeps_the_training_mode(tiny_grasp_ebm_ckpt,
                                                                  tiny_dataset):
    task = load_task(tiny_grasp_ebm_ckpt, "grasp_ebm")
    manifest = load_manifest(tiny_dataset)
    reader = ShardReader(tiny_dataset)
    objects = [(o, r["shard"]) for o, r in sorted(manifest["objects"].items())
               if r["status"] == "ok"][:2]
    clouds = [reader.group(s, o)["pointcloud/full/points"][()][:300].astype(np.float64)
              for o, s in objects]
    task.train()
    generator = GraspGenerator(task)
    grasps, energies = generator.generate(clouds, 6, seed=1)
    assert task.training  # the mode it was in is restored
    assert grasps.shape == (2, 6, 4, 4) and energies.shape == (2, 6)
    validate_transforms(grasps.reshape(-1, 4, 4), "sampled grasps")
    assert (np.diff(energies, axis=1) >= 0).all()  # best first
    again, _ = generator.generate(clouds, 6, seed=1)
    np.testing.assert_allclose(again, grasps)  # seeded


def test_bad_settings_are_named(tiny_dataset, tiny_shape_vae_ckpt, tiny_grasp_ebm_ckpt,
                                tmp_path):
    args = ["fit", "--config", TINY, f"--data.init_args.root={tiny_dataset}",
            f"--run_dir={tmp_path}"]
    with pytest.raises(ValueError, match="sigmaa"):
        main([*args, f"--model.init_args.shape_ckpt={tiny_shape_vae_ckpt}",
              "--model.init_args.weighting=sigmaa"])
    with pytest.raises(ValueError, match="'shape_vae' checkpoint is needed"):
        main([*args, f"--model.init_args.shape_ckpt={tiny_grasp_ebm_ckpt}"])
    with pytest.raises(ValueError, match="shape_ckpt"):
        main([*args, "--model.init_args.shape_ckpt=null"])


def test_batches_cut_to_fewer_points_are_normalised_as_inference_would():
    """RefitCollate: a cloud cut to n points gets the normalisation Normalization.fit gives
    those n points (what the sampler fits at inference), and its grasps stay where they were."""
    from vsigd.data.grasp_data import RefitCollate
    from vsigd.geometry.normalization import Normalization

    rng = np.random.default_rng(0)
    items = []
    for _ in range(3):
        cloud = rng.normal(size=(2048, 3)) * [0.05, 0.03, 0.02] + rng.normal(size=3)
        norm = Normalization.fit(cloud)
        T = np.tile(np.eye(4), (4, 1, 1))
        T[:, :3, 3] = rng.normal(size=(4, 3)) * 0.05 + norm.center
        T_ctr = T.copy()
        T_ctr[:, :3, 3] -= norm.center
        items.append({"points": torch.as_tensor(norm.to_normalized(cloud), dtype=torch.float32),
                      "T_ctr_grasp": torch.as_tensor(T_ctr, dtype=torch.float32),
                      "scale": torch.tensor(norm.scale, dtype=torch.float32),
                      "center": torch.as_tensor(norm.center, dtype=torch.float32),
                      "T_obj": T})
    torch.manual_seed(0)
    batch = RefitCollate((128, 256))([{k: v for k, v in i.items() if k != "T_obj"}
                                      for i in items])
    n = batch["points"].shape[1]
    assert 128 <= n <= 256
    for b, item in enumerate(items):
        metric = items[b]["points"][:n].double() * item["scale"].double() + item["center"].double()
        refit = Normalization.fit(metric.numpy())
        np.testing.assert_allclose(batch["center"][b].numpy(), refit.center, atol=1e-5)
        assert batch["scale"][b].item() == pytest.approx(refit.scale, rel=1e-5)
        assert batch["points"][b].abs().max() <= 1 / 1.1 + 1e-5  # fits the unit sphere again
        T_back = batch["T_ctr_grasp"][b].double().numpy()
        T_back[:, :3, 3] += batch["center"][b].double().numpy()
        np.testing.assert_allclose(T_back, item["T_obj"], atol=1e-5)


def test_training_rotations_of_each_kind():
    """"so3" turns items any way; "z" only about the vertical (a z-up frame stays z-up);
    anything else is named as an error."""
    from vsigd.data.items import random_rotation, rotation_kind

    rng = np.random.default_rng(0)
    yaw = np.stack([random_rotation(rng, "z") for _ in range(50)])
    np.testing.assert_allclose(yaw[:, :, 2], np.tile([0.0, 0.0, 1.0], (50, 1)), atol=1e-12)
    assert np.ptp(np.arctan2(yaw[:, 1, 0], yaw[:, 0, 0])) > 5  # yaws spread over the circle
    tilt = np.stack([random_rotation(rng, "so3") for _ in range(50)])[:, 2, 2]
    assert tilt.min() < 0 < tilt.max()  # the vertical itself turns
    assert [rotation_kind(r) for r in (True, False, "z")] == ["so3", "none", "z"]
    with pytest.raises(ValueError, match="rotate must be"):
        rotation_kind("yaw")


def test_sdf_values_join_the_inputs_as_the_shape_models_own_sdf(tiny_shape_vae_ckpt):
    from vsigd.nets.conditioned_energy import hand_features, input_width

    shape = load_task(tiny_shape_vae_ckpt, "shape_vae").net.eval()
    code = shape.decode(shape.encode(torch.rand(1, 256, 3) - 0.5).mu)
    points = torch.as_tensor(gripper_query_points("pads", 4), dtype=torch.float32)
    T = torch.eye(4).repeat(1, 3, 1, 1)
    T[0, :, :3, 3] = torch.tensor([[0.0, 0.0, -0.1], [0.02, 0.0, -0.08], [0.0, 0.03, -0.12]])
    scale = torch.tensor([0.2])
    with torch.no_grad():
        plain = hand_features(shape, code, T, scale, points, positions=True)
        with_sdf = hand_features(shape, code, T, scale, points, positions=True, sdf_values=True)
        queries = (T[0, :, None, :3, :3] @ points[..., None]).squeeze(-1) + T[0, :, None, :3, 3]
        expected = shape.sdf(code, (queries / scale).reshape(1, -1, 3)).view(1, 3, -1)
    assert with_sdf.shape[-1] == input_width(shape, True, sdf_values=True) == plain.shape[-1] + 1
    torch.testing.assert_close(with_sdf[..., 3], expected)  # after the 3 coordinates
    torch.testing.assert_close(with_sdf[..., :3], plain[..., :3])
    torch.testing.assert_close(with_sdf[..., 4:], plain[..., 3:])
    net = GraspEnergyNet("pads", 4, sdf_values=True, hidden=32, layers=2)
    assert net(with_sdf, torch.zeros(1, 3)).shape == (1, 3)


def test_cloud_offsets_say_which_side_of_the_hand_the_surface_is(tiny_shape_vae_ckpt):
    from vsigd.nets.conditioned_energy import hand_features, input_width

    shape = load_task(tiny_shape_vae_ckpt, "shape_vae").net.eval()
    code = shape.decode(shape.encode(torch.rand(1, 256, 3) - 0.5).mu)
    points = torch.tensor([[0.0, 0.0, 0.0]])  # one query at the gripper frame's origin
    turn = torch.tensor([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg about z
    T = torch.eye(4).repeat(1, 2, 1, 1)
    T[0, 1, :3, :3] = turn
    cloud = torch.tensor([[[0.0, 0.1, 0.0]]])  # normalised units; scale 1 keeps metres = units
    with torch.no_grad():
        features = hand_features(shape, code, T, torch.ones(1), points, positions=False,
                                 cloud=cloud, cloud_offset=True)
    assert features.shape[-1] == input_width(shape, False, cloud_distance=True,
                                             cloud_offset=True)
    torch.testing.assert_close(features[0, :, 0, 0], torch.tensor([0.1, 0.1]))  # the distance
    # the same point seen from the two hands: +y of the first, -x of the turned one (R^T v)
    torch.testing.assert_close(features[0, 0, 0, 1:4], torch.tensor([0.0, 0.1, 0.0]))
    torch.testing.assert_close(features[0, 1, 0, 1:4], torch.tensor([0.1, 0.0, 0.0]))
    with pytest.raises(ValueError, match="cloud_offset extends cloud_distance"):
        GraspEnergyNet("pads", 4, cloud_offset=True)


@pytest.mark.parametrize("inputs", [{}, {"sdf_values": True},
                                    {"cloud_distance": True, "cloud_offset": True}])
def test_the_samplers_energy_maps_the_planes_once_and_equals_the_trained_one(
        tiny_shape_vae_ckpt, inputs):
    from vsigd.diffusion.lie import lie_score
    from vsigd.diffusion.schedule import NoiseSchedule
    from vsigd.geometry.normalization import Normalization
    from vsigd.nets.conditioned_energy import ConditionedEnergy, conditioning_inputs
    from vsigd.sampling.langevin import sample_prior

    torch.manual_seed(0)
    shape = load_task(tiny_shape_vae_ckpt, "shape_vae").net.eval()
    net = GraspEnergyNet("pads", 4, hidden=32, layers=4, dropout=0.0, film_rank=8,
                         **inputs).eval()
    energy = ConditionedEnergy(shape, net, NoiseSchedule(0.01, 0.74, 10))
    width = energy.input_width
    net(torch.zeros(1, net.num_points, width), torch.zeros(1))
    torch.nn.init.normal_(net.film[1].weight, std=0.1)  # a FiLM that modulates
    rng = np.random.default_rng(0)
    clouds = [rng.uniform(-0.04, 0.04, (300, 3)), rng.uniform(-0.06, 0.06, (200, 3))]
    norms = [Normalization.fit(c) for c in clouds]
    sampler_energy = energy.condition(clouds, norms, np.random.default_rng(1), "cpu")
    code, scale, cloud = conditioning_inputs(energy.encode, clouds, norms,
                                             np.random.default_rng(1), "cpu")
    T = sample_prior(2, 16, scale, torch.Generator().manual_seed(0))
    for sigma in (0.5, 0.02):
        with torch.no_grad():
            expected = energy(code, T, scale, sigma, cloud)
            got = sampler_energy(T, sigma)
        assert expected.std() > 0
        torch.testing.assert_close(got, expected, rtol=1e-4, atol=1e-4)
        score, _ = lie_score(lambda H, s=sigma: sampler_energy(H, s), T, 8.0)
        expected_score, _ = lie_score(lambda H, s=sigma: energy(code, H, scale, s, cloud), T,
                                      8.0)
        torch.testing.assert_close(score, expected_score, rtol=1e-4, atol=1e-3)


def test_cloud_distances_join_the_inputs_and_train_and_sample(tiny_dataset, tiny_shape_vae_ckpt,
                                                              tmp_path):
    from vsigd.nets.conditioned_energy import offset_to_cloud, padded

    def distance_to_cloud(queries, cloud):
        return offset_to_cloud(queries, cloud).norm(dim=-1)

    cloud = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    queries = torch.tensor([[[0.2, 0.0, 0.0], [1.0, 0.3, 0.4], [0.5, 0.0, 0.0]]])
    torch.testing.assert_close(distance_to_cloud(queries, cloud), torch.tensor([[0.2, 0.5, 0.5]]))
    short, long = torch.rand(1, 3, 3), torch.rand(1, 5, 3)
    both = padded([short, long])
    assert both.shape == (2, 5, 3)
    torch.testing.assert_close(distance_to_cloud(queries, both[:1]),
                               distance_to_cloud(queries, short))  # padding moves nothing

    run = tmp_path / "run"
    assert main(["fit", "--config", TINY, f"--data.init_args.root={tiny_dataset}",
                 f"--model.init_args.shape_ckpt={tiny_shape_vae_ckpt}", f"--run_dir={run}",
                 "--model.init_args.net.init_args.cloud_distance=true",
                 "--model.init_args.net.init_args.cloud_offset=true", "--trainer.max_epochs=1",
                 "--trainer.enable_progress_bar=false", "--wandb=false"]) == 0
    task = load_task(run / "checkpoints" / "last.ckpt", "grasp_ebm")
    assert task.net.cloud_distance and task.net.cloud_offset
    rng = np.random.default_rng(0)
    clouds = [rng.uniform(-0.04, 0.04, (n, 3)) for n in (200, 500)]  # two sizes in one batch
    grasps, energies = GraspGenerator(task).generate(clouds, 4, seed=0)
    assert grasps.shape == (2, 4, 4, 4) and np.isfinite(energies).all()


def test_resuming_over_another_shape_model_names_both(tiny_dataset, tiny_grasp_ebm_ckpt,
                                                      tmp_path):
    """A GraspEBM run resumed with a ShapeVAE of another resolution and channel count: an error
    that names both shape models, not a tensor-shape traceback from the state dict."""
    import shutil

    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    shutil.copy(tiny_grasp_ebm_ckpt, run / "checkpoints" / "last.ckpt")
    other = ("{class_path: vsigd.nets.shape_vae.TriplaneShapeVAE, init_args: {channels: 12, "
             "resolution: 16, pointnet_hidden: 16, pointnet_blocks: 2, vae_hidden: 16, "
             "latent_channels: 4, decoder_hidden: 32, decoder_layers: 2}}")
    with pytest.raises(ValueError) as error:
        main(["fit", "--config", TINY, f"--data.init_args.root={tiny_dataset}",
              "--model.init_args.shape_ckpt=null", f"--model.init_args.shape_config={other}",
              f"--run_dir={run}", "--trainer.max_epochs=2", "--wandb=false",
              "--trainer.enable_progress_bar=false"])
    message = str(error.value)
    assert "channels=8" in message and "resolution=8" in message  # the checkpoint's
    assert "channels=12" in message and "resolution=16" in message  # this run's
