"""The grasp critic: it separates good from bad grasps, trains through the real CLI, ranks the
`grasp` command's candidates, and its side file of simulator labels is written and read."""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from torch import nn

from vsigd.cli import main
from vsigd.data.critic_data import GraspCriticDataset, near_misses, read_extra_labels
from vsigd.data.items import CloudSpec
from vsigd.geometry import gripper
from vsigd.geometry.normalization import Normalization
from vsigd.nets.grasp_critic import GraspCriticNet, critic_query_points
from vsigd.tasks.checkpoints import load_task
from vsigd.tasks.grasp_critic import GraspCriticTask

REPO = Path(__file__).resolve().parents[1]
TINY = str(REPO / "tests" / "configs" / "grasp_critic_tiny.yaml")

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# --- (a) the critic separates a centred grasp of a box from the same grasp moved 2 cm off -------

class BoxFeatures(nn.Module):
    """A stand-in shape model for an axis-aligned box: the code is the half-extents of the
    (normalised) cloud, the features at a query its per-axis distances beyond the box's faces
    and its signed distance."""

    feature_dim = 4

    def encode(self, points):
        return SimpleNamespace(mu=points.abs().amax(dim=1))

    def decode(self, z):
        return z

    def features(self, code, queries):
        d = queries.abs() - code[:, None]
        sdf = d.clamp(min=0).norm(dim=-1) + d.amax(dim=-1).clamp(max=0)
        return torch.cat([d, sdf[..., None]], dim=-1)


HALF = np.array([0.02, 0.025, 0.05])  # m: a 4 x 5 x 10 cm box, narrower than the hand's 8 cm
CENTRE = np.array([0.3, -0.1, 0.05])  # the box's centre in its cloud's frame


def _box_cloud(rng, n=1024):
    points = rng.uniform(-1, 1, (n, 3))
    face = rng.integers(3, size=n)
    points[np.arange(n), face] = np.sign(points[np.arange(n), face])
    return CENTRE + points * HALF


def _top_grasps(rng, n, offset=0.0):
    """Grasps from above, closing across the box at random yaws, pinch centre 2 cm below the
    top face (+ ``offset`` m in a random horizontal direction)."""
    yaw = rng.uniform(0, np.pi, n)
    x = np.stack([np.cos(yaw), np.sin(yaw), np.zeros(n)], -1)  # closing axis
    z = np.tile([0.0, 0.0, -1.0], (n, 1))  # approach: down
    R = np.stack([x, np.cross(z, x), z], axis=-1)
    away = rng.uniform(0, 2 * np.pi, n)
    pinch = (CENTRE + [0.0, 0.0, HALF[2] - 0.02] + rng.uniform(-0.002, 0.002, (n, 3))
             + offset * np.stack([np.cos(away), np.sin(away), np.zeros(n)], -1))
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = R
    T[:, :3, 3] = pinch - R @ gripper.PINCH_CENTRE
    return T


@pytest.mark.parametrize("cloud_features", [False, True], ids=["planes", "cloud-offsets"])
def test_a_briefly_fitted_critic_tells_centred_grasps_from_ones_2cm_off(cloud_features):
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    net = GraspCriticNet(num_points=32, hidden=64, layers=2, dropout=0.0,
                         cloud_distance=cloud_features, cloud_offset=cloud_features)
    task = GraspCriticTask(net, shape_config={"class_path": f"{__name__}.BoxFeatures"})
    optimizer = torch.optim.Adam(task.net.parameters(), lr=3e-3)
    cloud = _box_cloud(rng)
    norm = Normalization.fit(cloud)
    points = torch.as_tensor(norm.to_normalized(cloud), dtype=torch.float32)[None]
    for _ in range(200):
        T = np.concatenate([_top_grasps(rng, 32), _top_grasps(rng, 32, offset=0.02)])
        T[:, :3, 3] -= norm.center
        batch = {"points": points, "T_ctr_grasp": torch.as_tensor(T, dtype=torch.float32)[None],
                 "scale": torch.tensor([norm.scale], dtype=torch.float32),
                 "success": torch.cat([torch.ones(32), torch.zeros(32)])[None]}
        loss, _ = task.loss(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    # held-out poses, through the inference path (a cloud of its own, in its own frame)
    test = np.random.default_rng(1)
    centred, off = _top_grasps(test, 100), _top_grasps(test, 100, offset=0.02)
    log_p = task.log_prob([_box_cloud(test, 3000)], np.concatenate([centred, off])[None])[0]
    p_centred, p_off = np.exp(log_p[:100]), np.exp(log_p[100:])
    accuracy = ((p_centred > 0.5).mean() + (p_off < 0.5).mean()) / 2
    assert accuracy > 0.9, (loss.item(), p_centred.mean(), p_off.mean())
    assert (p_centred > p_off).mean() > 0.95  # pairwise, centred ranks above off
    assert task.training and not task.shape_net.training  # log_prob restored the mode

    # as guidance in the noise-free steps (no energy: the critic's cost alone), grasps 2 cm
    # off move toward the centred ones
    from vsigd.sampling.grasp_sampler import sample_grasps
    from vsigd.sampling.langevin import LangevinConfig
    from vsigd.sampling.settings import GraspRequest, GraspSettings

    class Flat:  # a zero energy: only the critic's cost moves the poses
        def condition(self, clouds, norms, rng, device):
            return lambda T, sigma: torch.zeros(T.shape[:2])

    start = _top_grasps(test, 16, offset=0.02)
    settings = GraspSettings(sampler=LangevinConfig(steps_per_level=0, final_steps=40),
                             critic_guidance=1.0)
    moved, _ = sample_grasps(Flat(), GraspRequest([_box_cloud(test, 3000)], 16, settings,
                                                  initial=start[None]), 8.0, critic=task)
    pinch = np.append(gripper.PINCH_CENTRE, 1.0)
    gap = lambda T: np.linalg.norm((T @ pinch)[:, :2] - CENTRE[:2], axis=1)  # noqa: E731
    assert np.median(gap(moved[0])) < 0.5 * np.median(gap(start)), (gap(start), gap(moved[0]))


def test_query_points_are_denser_between_the_fingers():
    points = critic_query_points(64, closing_fraction=0.75)
    assert points.shape == (64, 3)
    assert gripper.in_closing_region(points).sum() >= 48
    net = GraspCriticNet(num_points=64)
    assert net(torch.zeros(2, 5, 64, 99)).shape == (2, 5)
    with pytest.raises(ValueError, match="closing_fraction"):
        critic_query_points(64, closing_fraction=0.2)


# --- (b) fit through the real CLI; the checkpoint carries the shape model --------------------

def test_fit_fast_dev_run_through_the_cli(tiny_dataset, tiny_shape_vae_ckpt, tmp_path):
    assert main(["fit", "--config", TINY, f"data.init_args.root={tiny_dataset}",
                 f"model.init_args.shape_ckpt={tiny_shape_vae_ckpt}",
                 f"--run_dir={tmp_path / 'run'}", "trainer.fast_dev_run=2"]) == 0


def test_the_fitted_checkpoint_logs_its_metrics_and_carries_the_shape_model(
        tiny_grasp_critic_ckpt, tmp_path):
    run = tiny_grasp_critic_ckpt.parents[1]
    header = next(iter(sorted(run.glob("logs/version_*/metrics.csv")))).read_text().split("\n")[0]
    for name in ("train/bce", "val/bce", "val/accuracy", "val/balanced_accuracy", "val/auroc"):
        assert name in header.split(","), header
    ckpt = torch.load(tiny_grasp_critic_ckpt, weights_only=False)
    assert ckpt["vsigd"]["stage"] == "grasp_critic"
    ckpt["hyper_parameters"]["shape_ckpt"] = str(tmp_path / "gone.ckpt")
    moved = tmp_path / "critic.ckpt"
    torch.save(ckpt, moved)
    task = load_task(moved, "grasp_critic")  # no shape checkpoint needed any more
    assert not task.training and not task.shape_net.training
    assert all(not p.requires_grad for p in task.shape_net.parameters())


# --- (c) the grasp command ranks its candidates by the critic ---------------------------------

@pytest.fixture(scope="module")
def cloud_file(tiny_dataset, tmp_path_factory):
    from vsigd.data.shards import ShardReader, load_manifest, split_objects

    object_id, shard = split_objects(load_manifest(tiny_dataset), "train")[0]
    cloud = ShardReader(tiny_dataset).group(shard, object_id)["pointcloud/full/points"][()]
    path = tmp_path_factory.mktemp("critic_cloud") / "cloud.npy"
    np.save(path, cloud[:512].astype(np.float64))
    return path


def test_grasp_command_ranks_by_the_critic(tiny_grasp_ebm_ckpt, tiny_grasp_critic_ckpt,
                                           cloud_file, tmp_path):
    out = tmp_path / "grasps.npz"
    assert main(["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--pointcloud", str(cloud_file),
                 "--critic", str(tiny_grasp_critic_ckpt), "--num-grasps", "10",
                 "selection.oversample=1", "selection.critic_gate=1",
                 "--out", str(out)]) == 0  # the critic orders all
    with np.load(out) as data:
        grasps, scores, prob = data["grasps"], data["energies"], data["success_prob"]
        config = json.loads(str(data["config"]))
    assert grasps.shape == (10, 4, 4) and config["critic"] == str(tiny_grasp_critic_ckpt)
    assert (np.diff(scores) >= 0).all()  # best first
    critic = load_task(tiny_grasp_critic_ckpt, "grasp_critic")
    log_p = critic.log_prob([np.load(cloud_file)], grasps[None])[0]
    np.testing.assert_allclose(scores, -log_p, rtol=1e-4, atol=1e-5)  # the critic's scores
    np.testing.assert_allclose(prob, np.exp(log_p), rtol=1e-4, atol=1e-6)
    assert (np.diff(prob) <= 1e-7).all()


# --- (d) bad input gets an error that names it --------------------------------------------------

def test_a_wrong_or_missing_critic_is_named(tiny_grasp_ebm_ckpt, tiny_dataset, cloud_file,
                                            tmp_path, capsys):
    out = tmp_path / "g.npz"
    grasp = ["grasp", "--ckpt", str(tiny_grasp_ebm_ckpt), "--pointcloud", str(cloud_file),
             "--num-grasps", "4", "--out", str(out)]
    assert main([*grasp, "--critic", str(tiny_grasp_ebm_ckpt)]) == 1
    assert "'grasp_critic' checkpoint is needed" in capsys.readouterr().err
    assert main([*grasp, "--critic", str(tmp_path / "missing.ckpt")]) == 1
    assert "missing.ckpt does not exist" in capsys.readouterr().err
    assert not out.exists()
    assert main(["evaluate", "--ckpt", str(tiny_grasp_ebm_ckpt), "--data", str(tiny_dataset),
                 "--critic", str(tmp_path / "missing.ckpt"), "--out", str(tmp_path / "r")]) == 1
    assert "--critic" in capsys.readouterr().err


# --- the side file: label-grasps writes, resumes, and the data mix it in -----------------------

def test_near_misses_move_the_pinch_centre_a_few_mm():
    rng = np.random.default_rng(0)
    T = _top_grasps(rng, 1)  # one source: each near miss is measured from it
    moved = near_misses(T, 200, rng)
    pinch = moved[:, :3, :3] @ gripper.PINCH_CENTRE + moved[:, :3, 3]
    nearest = np.linalg.norm(pinch[:, None] - (T[:, :3, :3] @ gripper.PINCH_CENTRE
                                               + T[:, :3, 3])[None], axis=-1).min(axis=1)
    assert 0.005 - 1e-9 <= nearest.min() and nearest.max() <= 0.025 + 1e-9


def test_label_grasps_labels_the_generators_raw_candidates_on_each_cloud(
        tiny_dataset, tiny_grasp_ebm_ckpt, tmp_path):
    from vsigd.data.critic_data import EXTRA_KINDS

    out = tmp_path / "extra.h5"
    assert main(["label-grasps", "--data", str(tiny_dataset), "--split", "train",
                 "--per-object", "8", "--generator", str(tiny_grasp_ebm_ckpt),
                 "--generator-fraction", "0.75", "--limit", "1", "--out", str(out),
                 "--no-progress"]) == 0
    labels, settings = read_extra_labels(out)
    entry = next(iter(labels.values()))
    kinds = [EXTRA_KINDS[k] for k in entry["kind"]]
    assert kinds.count("generator") == 6 and kinds.count("near_miss") == 2
    assert settings["generator_candidates"] == "raw, clouds 1024/128/view"
    assert np.isfinite(entry["transforms"]).all()


def test_label_grasps_resumes_and_the_data_mix_the_labels_in(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "extra.h5"
    args = ["label-grasps", "--data", str(tiny_dataset), "--split", "train", "--per-object", "3",
            "--out", str(out), "--no-progress"]
    assert main([*args, "--limit", "1"]) == 0
    labels, _ = read_extra_labels(out)
    assert len(labels) == 1
    first = next(iter(labels.values()))
    assert first["transforms"].shape == (3, 4, 4) and first["success"].dtype == bool
    capsys.readouterr()
    assert main([*args, "--limit", "2"]) == 0  # resumes: only the second object is simulated
    assert "1 of 2 objects already labelled" in capsys.readouterr().out
    labels, settings = read_extra_labels(out)
    assert len(labels) == 2 and settings["per_object"] == 3
    np.testing.assert_array_equal(next(iter(labels.values()))["transforms"],
                                  first["transforms"].astype(np.float32))
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind
    assert main([*args[:-3], "--per-object", "5", "--out", str(out)]) == 1
    assert "other settings" in capsys.readouterr().err

    # with extra_fraction 1 each class comes from the extra labels where the object has some
    ds = GraspCriticDataset(tiny_dataset, "train", num_points=256, num_grasps=8,
                            cloud=CloudSpec("full"), rotate=False, extra=labels,
                            extra_fraction=1.0)
    object_id = next(iter(labels))
    index = [o for o, _ in ds.objects].index(object_id)
    item = ds[index]
    assert item["T_ctr_grasp"].shape == (8, 4, 4) and item["success"].shape == (8,)
    T = item["T_ctr_grasp"].double().numpy()
    T[:, :3, 3] += item["center"].double().numpy()
    group = ds.reader.group(ds.objects[index][1], object_id)
    stored = {True: group["grasps/transforms"][()][group["grasps/success"][()].astype(bool)],
              False: group["grasps/transforms"][()][~group["grasps/success"][()].astype(bool)]}
    extra = labels[object_id]
    for grasp, label in zip(T, item["success"].numpy().astype(bool), strict=True):
        pool = extra["transforms"][extra["success"] == label]
        pool = pool if len(pool) else stored[label]
        assert np.abs(pool - grasp).max(axis=(1, 2)).min() < 1e-5
