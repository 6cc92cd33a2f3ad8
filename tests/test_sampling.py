"""Denoising score matching + annealed Langevin recover a known distribution; GrOpt lowers its
costs; the sampler's prior and settings."""

import math

import numpy as np
import pytest
import torch
from sampling_helpers import sample_with
from torch import nn

from vsigd.diffusion.dsm import dsm_loss
from vsigd.diffusion.lie import apply_twist
from vsigd.diffusion.schedule import NoiseSchedule
from vsigd.geometry import gripper, se3
from vsigd.nets.grasp_energy import GraspEnergyNet
from vsigd.sampling.gropt import GrOpt, GrOptConfig
from vsigd.sampling.langevin import LangevinConfig, langevin_sample, sample_prior

S = 8.0  # translation scale


pytestmark = pytest.mark.usefixtures("one_torch_thread")


class FourierShape(nn.Module):
    """A fixed stand-in for the shape model: the query point and random Fourier features of it."""

    feature_dim = 35

    def __init__(self):
        super().__init__()
        g = torch.Generator().manual_seed(1)
        self.register_buffer("W", torch.randn(3, 32, generator=g) * 2.0)
        self.register_buffer("b", torch.rand(32, generator=g) * 2 * math.pi)

    def features(self, code, queries):
        return torch.cat([queries, torch.sin(queries @ self.W + self.b)], -1)


def _errors(T, poses):
    """Per sample: (mm, deg) to the nearest of ``poses`` (K, 4, 4), and that pose's index."""
    dt = (T[:, None, :3, 3] - poses[None, :, :3, 3]).norm(dim=-1) * 1000
    R_rel = poses[None, :, :3, :3].transpose(-1, -2) @ T[:, None, :3, :3]
    cos = (R_rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    deg = torch.rad2deg(torch.arccos(cos.clamp(-1, 1)))
    nearest = (dt + deg).argmin(1)
    pick = nearest[:, None]
    return dt.gather(1, pick).squeeze(1), deg.gather(1, pick).squeeze(1), nearest


def test_dsm_and_langevin_recover_two_fixed_poses():
    """The production energy (vsigd.nets.conditioned_energy: queries moved by the pose and
    scaled, their coordinates beside the features, E = E_theta / sigma), trained by DSM, and
    the production sampler from the production prior (uniform rotations, pinch centres about
    the object): the samples land on the two poses of the data."""
    from vsigd.nets.conditioned_energy import ConditionedEnergy

    torch.manual_seed(0)
    shape = FourierShape()
    net = GraspEnergyNet(query_points="pads", num_points=8, point_dim=8, hidden=128, layers=4,
                         dropout=0.0, noise_dim=32, head_hidden=128, activation="silu")
    schedule = NoiseSchedule()
    energy_model = ConditionedEnergy(shape, net, schedule)
    scale = torch.tensor([0.1])  # m per normalised unit of the stand-in shape
    net(torch.zeros(1, net.num_points, energy_model.input_width), torch.zeros(1))

    R = se3.random_rotations(2, generator=torch.Generator().manual_seed(3))
    pinch = torch.tensor([[0.02, 0.0, 0.01], [-0.03, 0.02, 0.0]])
    poses = se3.from_rotation_translation(R, pinch - R @ torch.tensor(gripper.PINCH_CENTRE,
                                                                     dtype=torch.float32))
    steps = 1000
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    lr = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps, eta_min=1e-5)
    losses = []
    for _ in range(steps):
        data = poses[torch.randint(2, (1, 256))]
        loss = dsm_loss(lambda T, s: energy_model(None, T, scale, s), data, schedule, S)["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
        lr.step()
        losses.append(loss.item())
    assert np.mean(losses[-100:]) < 0.6 * np.mean(losses[:100])

    net.eval()

    class StandIn:  # the shape model's code is unused by the stand-in's features
        def condition(self, clouds, norms, rng, device):
            assert norms[0].center == pytest.approx(np.zeros(3)) and norms[0].scale == 0.1
            return lambda T, sigma: energy_model(None, T, scale, sigma)

    # a cloud whose normalisation is the stand-in's frame: centre 0, scale 0.1 m
    cloud = np.array([[0.1, 0, 0], [-0.1, 0, 0]]) / 1.1
    # the energy in float32, and in bfloat16 in the steps (the sampler's fast precision)
    for precision in ("float32", "bfloat16"):
        grasps, scores = sample_with(StandIn(), [cloud], 128,
                                     LangevinConfig(precision=precision), S, seed=0)
        mm, deg, nearest = _errors(torch.as_tensor(grasps[0], dtype=torch.float32), poses)
        hit = (mm < 3) & (deg < 3)
        assert mm.median() < 2 and deg.median() < 2, (precision, mm.median(), deg.median())
        assert hit.float().mean() > 0.6, (precision, hit.float().mean())
        counts = torch.bincount(nearest[hit], minlength=2)
        assert counts.min() > 0.25 * hit.sum(), (precision, counts)  # both modes, not one
        assert hit[:32].float().mean() > 0.9, precision  # the energy tells hits from strays
        assert scores.dtype == np.float64 and np.all(np.diff(scores[0]) >= 0)


def _box_points(half, n=2000, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-1, 1, (n, 3))
    axis = rng.integers(3, size=n)
    p[np.arange(n), axis] = np.sign(p[np.arange(n), axis])  # onto a face
    return torch.tensor(p * half, dtype=torch.float32)


def _box_sdf(p, lo, hi):
    c, h = (lo + hi) / 2, (hi - lo) / 2
    q = (p - c).abs() - h
    return q.clamp(min=0).norm(dim=-1) + q.max(dim=-1).values.clamp(max=0)


def analytic_gripper_sdf(points):
    """Union of the hand's parts' bounding boxes: an exact SDF of a hand-like solid."""
    boxes = [torch.tensor(part.bounds, dtype=torch.float32) for part in gripper.gripper_meshes()]
    return torch.stack([_box_sdf(points, lo, hi) for lo, hi in boxes]).min(0).values


def _top_down_grasps(heights, x_offsets):
    """Grasps approaching the origin from above (gripper z = -world z), hand base at height h."""
    R = torch.diag(torch.tensor([1.0, -1.0, -1.0]))
    T = torch.eye(4).repeat(len(heights), 1, 1)
    T[:, :3, :3] = R
    T[:, 0, 3] = torch.as_tensor(x_offsets, dtype=torch.float32)
    T[:, 2, 3] = torch.as_tensor(heights, dtype=torch.float32)
    return T[None]


def _refine(T, points, config):
    costs = GrOpt(analytic_gripper_sdf, config, S)
    before = costs.costs(T, points)
    T_after, _ = langevin_sample(lambda H, s: torch.zeros(H.shape[:2]), T,
                                 LangevinConfig(steps_per_level=0, final_steps=30),
                                 S, final_cost=lambda H: costs(H, points))
    return before, costs.costs(T_after, points), T_after


def test_gropt_pushes_grasps_out_of_collision_with_a_box():
    points = _box_points(0.03)[None]  # a 6 cm box
    # palm top at h - 0.066, the box's top at 0.03: these palms sit 4-12 mm inside the box
    T = _top_down_grasps([0.084, 0.088, 0.092], [0.0, 0.005, -0.005])
    before, after, T_after = _refine(T, points, GrOptConfig(gamma_pinch=0.0))
    assert (before["collision"] > 0).all()
    assert (after["collision"] < 0.1 * before["collision"]).all(), (before, after)
    assert (T_after[0, :, 2, 3] > T[0, :, 2, 3]).all()  # moved up, out of the box


def test_gropt_centres_off_centre_grasps_on_the_pinch_point():
    points = _box_points(0.02)[None]  # 4 cm: fits between the open fingers
    # pads' pinch centre level with the box, object 1-1.5 cm off-centre along the closing axis
    T = _top_down_grasps([0.1034] * 3, [0.01, -0.012, 0.015])
    before, after, _ = _refine(T, points, GrOptConfig(gamma_collision=0.0))
    assert (before["pinch"] > 0).all()
    assert (after["pinch"] < 0.5 * before["pinch"]).all(), (before, after)


def test_gropt_collision_cost_is_zero_for_a_clear_grasp():
    points = _box_points(0.02)[None]
    T = _top_down_grasps([0.1034], [0.0])
    costs = GrOpt(analytic_gripper_sdf, GrOptConfig(), S).costs(T, points)
    assert costs["collision"].item() == 0.0
    assert costs["pinch"].item() < 1e-3


def test_gropt_lifts_fingertips_that_reach_into_the_table():
    # a flat box 1 cm tall lying on a table (its top at z = -0.005); grasps from above whose
    # fingertips sink 4-10 mm into the table, refined by the table cost alone
    points = _box_points(0.005)[None]
    table = torch.tensor([[0.0, 0.0, 1.0, 0.005]])  # z + 0.005 = height above the table
    tip = float(gripper.FINGERTIP_Z)
    T = _top_down_grasps([tip - 0.005 - d for d in (0.004, 0.007, 0.010)], [0.0] * 3)
    config = GrOptConfig(gamma_collision=0.0, gamma_pinch=0.0, gamma_table=200.0)
    costs = GrOpt(analytic_gripper_sdf, config, S)
    before = costs.costs(T, points, table)["table"]
    # the cost is the collision cost's form of the hand's lowest point (exact at its vertices)
    lowest = gripper.lowest_heights(T[0].double().numpy(), [0.0, 0.0, 1.0], 0.005)
    np.testing.assert_allclose(before[0].numpy(), np.exp(-config.beta * S * lowest) - 1,
                               rtol=1e-4)
    assert (lowest < -0.003).all()
    T_after, _ = langevin_sample(lambda H, s: torch.zeros(H.shape[:2]), T,
                                 LangevinConfig(steps_per_level=0, final_steps=30), S,
                                 final_cost=lambda H: costs(H, points, table))
    after = gripper.lowest_heights(T_after[0].double().numpy(), [0.0, 0.0, 1.0], 0.005)
    assert (after > -0.001).all(), after  # within a millimetre of the table top, or above it
    # a clear grasp costs nothing, and without a table there is no table cost
    clear = _top_down_grasps([tip + 0.001], [0.0])
    assert costs.costs(clear, points, table)["table"].item() == 0.0
    assert "table" not in costs.costs(clear, points)


def _dense_gropt_costs(T, points, config):
    """GrOpt's two costs by their formulas over every point of the cloud: the collision cost
    mean_x max(exp(-beta d(x)) - 1, 0) and the pinch box of the points in and near the closing
    region."""
    local = gripper.points_in_gripper_frame(points, T)  # (B, N, P, 3)
    d = analytic_gripper_sdf(local) * S
    collision = torch.relu(torch.exp(-config.beta * d) - 1).mean(-1)
    lo, hi = (torch.tensor(b, dtype=torch.float32) for b in gripper.closing_region_bounds())
    inside = gripper.in_box(local, lo - config.near_margin, hi + config.near_margin)[..., None]
    low = torch.where(inside, local, torch.inf).amin(dim=-2)
    high = torch.where(inside, local, -torch.inf).amax(dim=-2)
    pinch_centre = torch.tensor(gripper.PINCH_CENTRE, dtype=torch.float32)
    centre = torch.where(inside.any(dim=-2), (low + high) / 2, pinch_centre)
    return collision, (((centre - pinch_centre) * S) ** 2).sum(-1)


def _assert_gropt_matches_dense(T, points, config):
    xi = torch.zeros(*T.shape[:2], 6, requires_grad=True)  # a left perturbation, as sampled
    xi_dense = torch.zeros(*T.shape[:2], 6, requires_grad=True)
    costs = GrOpt(analytic_gripper_sdf, config, S).costs(apply_twist(xi, T, S), points)
    collision, pinch = _dense_gropt_costs(apply_twist(xi_dense, T, S), points, config)
    torch.testing.assert_close(costs["collision"], collision)
    torch.testing.assert_close(costs["pinch"], pinch)
    (costs["collision"] + costs["pinch"]).sum().backward()
    (collision + pinch).sum().backward()
    assert xi.grad.abs().sum() > 0
    torch.testing.assert_close(xi.grad, xi_dense.grad, rtol=1e-4, atol=1e-5)
    return costs


def test_gropt_costs_and_gradients_match_their_formulas_over_the_whole_cloud():
    """Costs read through the few points they depend on equal the formulas over every point,
    value and gradient: with duplicated points (a cloud drawn with replacement), grasps that
    hold no point between the pads, and a cloud that fills the closing region while a few of
    its points sit in a finger (the box around the whole hand holds 300 of them, which the
    nearest-to-that-box rule of Dec 17 cut to an arbitrary 64)."""
    points = _box_points(0.03, n=200)
    points = torch.cat([points, points[:50]])[None]  # 50 points twice
    heights = [0.084, 0.092, 0.1034, 0.1034, 0.1034, 0.5]  # in collision ... nothing between
    T = _top_down_grasps(heights, [0.0, 0.005, 0.0, 0.012, -0.015, 0.0])
    tilt = torch.tensor([[0.0, 0.0, 0.0, 0.1, -0.2, 0.3]]).repeat(6, 1)[None]  # off the axes
    every = GrOptConfig(nearest=len(points[0]))  # palms deep in the box: no point left out
    costs = _assert_gropt_matches_dense(apply_twist(tilt, T, S), points, every)
    assert (costs["collision"][0, :2] > 0).all() and (costs["pinch"][0, 3:5] > 0).all()

    rng = np.random.default_rng(1)
    lo, hi = gripper.closing_region_bounds()
    between = rng.uniform(lo + [0.01, 0.0, 0.0], hi - [0.01, 0.0, 0.0], (300, 3))
    finger = np.array(gripper.gripper_meshes()[2].bounds)  # the +x finger's box
    in_finger = rng.uniform(finger[0] + 0.002, finger[1] - 0.002, (10, 3))
    points = torch.tensor(np.concatenate([between, in_finger]), dtype=torch.float32)[None]
    costs = _assert_gropt_matches_dense(torch.eye(4)[None, None], points, GrOptConfig())
    assert costs["collision"].item() > 0


class _Flat:
    """A zero energy: the sampler's moves come from GrOpt's costs alone."""

    def condition(self, clouds, norms, rng, device):
        return lambda T, sigma: torch.zeros(T.shape[:2])


def test_gropt_keeps_a_grasp_of_a_view_off_its_mirrored_far_side():
    """A 6 cm cylinder lying along y, seen from +x: the view is its near half. From a centred
    grasp across it, GrOpt on the seen points alone centres the pads on that half and drags the
    -x finger into the half the camera missed; with the camera's centre its costs also see the
    mirrored far side, and the grasp stays clear of the whole cylinder."""
    import trimesh

    from vsigd.geometry.hand_occupancy import points_inside_hand
    from vsigd.sampling.selection import SelectionConfig

    cylinder = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64)
    cylinder.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    points, faces = trimesh.sample.sample_surface(cylinder, 4000, seed=0)
    camera = np.array([0.6, 0.0, 0.0])
    seen = points[np.einsum("ij,ij->i", cylinder.face_normals[faces], camera - points) > 0]
    T0 = np.eye(4)
    T0[:3, 3] = -gripper.PINCH_CENTRE  # pads around the axis, approaching along +z
    refine = dict(sampler=LangevinConfig(steps_per_level=0, final_steps=30), translation_scale=S,
                  gripper_sdf=analytic_gripper_sdf, gropt=GrOptConfig(),
                  selection=SelectionConfig(oversample=1), initial=T0[None, None])
    blind, _ = sample_with(_Flat(), [seen], 1, **refine)
    seeing, _ = sample_with(_Flat(), [seen], 1, viewpoints=[camera], **refine)
    assert points_inside_hand(points, T0[None])[0] == 0
    assert points_inside_hand(points, blind[0])[0] > 20  # the whole cylinder's points
    assert points_inside_hand(points, seeing[0])[0] == 0


def test_prior_places_the_pinch_centre_around_the_object():
    T = sample_prior(2, 4000, torch.tensor([0.05, 0.1]), torch.Generator().manual_seed(0))
    R = T[..., :3, :3]
    torch.testing.assert_close(R @ R.transpose(-1, -2), torch.eye(3).expand_as(R), atol=1e-5,
                               rtol=0)
    pinch = (R @ torch.tensor(gripper.PINCH_CENTRE, dtype=torch.float32)) + T[..., :3, 3]
    std = pinch.std(dim=(1,))
    torch.testing.assert_close(std.mean(1), torch.tensor([0.05, 0.1]), atol=0.005, rtol=0)
    approach = R[..., :, 2]  # uniform rotations: approach directions average out
    assert approach.mean(1).norm(dim=-1).max() < 0.05


def test_step_precision_follows_the_setting_and_the_device():
    from vsigd.sampling.langevin import step_dtype

    assert step_dtype("float32", "cpu") is None
    assert step_dtype("bfloat16", "cpu") is torch.bfloat16
    native = torch.cpu._is_avx512_bf16_supported()  # "auto": bf16 only where it is native
    assert step_dtype("auto", "cpu") is (torch.bfloat16 if native else None)
    with pytest.raises(ValueError, match="precision must be one of"):
        LangevinConfig(precision="fp16")


def test_sampler_settings_are_checked_and_counted():
    config = LangevinConfig(num_levels=5, steps_per_level=3, final_steps=4)
    assert config.evaluations == 19
    assert config.sigmas[0] == pytest.approx(config.sigma_max)
    assert config.sigmas[-1] == pytest.approx(config.sigma_min)
    with pytest.raises(ValueError, match="sigma_min"):
        LangevinConfig(sigma_min=1.0, sigma_max=0.5)
    with pytest.raises(ValueError, match="steps_per_level"):
        LangevinConfig(steps_per_level=-1)
    with pytest.raises(ValueError, match="nearest"):
        GrOptConfig(nearest=0)
    with pytest.raises(ValueError, match="prune_sigma"):
        LangevinConfig(prune_sigma=0.0)
    with pytest.raises(ValueError, match="prune_keep"):
        LangevinConfig(prune_sigma=0.1, prune_keep=1.5)
    pruned = LangevinConfig(prune_sigma=0.1, prune_keep=0.375)
    assert [pruned.kept(400, 100), pruned.kept(200, 100), pruned.kept(50, 100)] == [150, 100, 50]
    assert LangevinConfig().kept(400, 100) == 400  # no pruning by default


def test_pruning_keeps_each_objects_lowest_energy_candidates():
    """At the prune level each object keeps its candidates of lowest energy, in their order,
    and those move as they would have without pruning (noise off: the same poses)."""
    g = torch.Generator().manual_seed(0)
    directions = torch.nn.functional.normalize(torch.randn(2, 8, 3, generator=g), dim=-1)
    radii = torch.rand(2, 8, generator=g) * 0.04 + 0.01
    T = torch.eye(4).repeat(2, 8, 1, 1)
    T[..., :3, 3] = directions * radii[..., None]

    def energy(H, sigma):  # a bowl about the origin: every pose drifts straight to it
        return (H[..., :3, 3] ** 2).sum(-1) * 100

    config = LangevinConfig(num_levels=4, noise_scale=0.0, final_steps=3)
    full, _ = langevin_sample(energy, T, config, S)
    pruned, final = langevin_sample(energy, T, LangevinConfig(
        num_levels=4, noise_scale=0.0, final_steps=3, prune_sigma=config.sigmas[1]), S, keep=3)
    assert pruned.shape == (2, 3, 4, 4) and final.shape == (2, 3)
    lowest = radii.argsort(dim=1)[:, :3].sort(dim=1).values  # pruned after level 0's steps,
    # which keep the order of the radii (a uniform contraction)
    for b in range(2):
        torch.testing.assert_close(pruned[b], full[b, lowest[b]])


def test_oracle_energy_drives_prior_samples_to_its_modes():
    """The oracle of a toy set (three grasps of a 4 cm box), through the production sampler
    (uniform-rotation prior, annealed Langevin, noise-free steps), lands on those grasps."""
    from vsigd.sampling.oracle import OracleEnergy

    cloud = _box_points(0.02).double().numpy() + [0.3, -0.1, 0.05]  # anywhere in its frame
    R = se3.random_rotations(3, generator=torch.Generator().manual_seed(7)).double()
    pinch = torch.tensor([[0.01, 0.0, 0.0], [0.0, -0.01, 0.005], [0.0, 0.0, 0.0]],
                         dtype=torch.float64) + torch.tensor([0.3, -0.1, 0.05],
                                                              dtype=torch.float64)
    modes = se3.from_rotation_translation(
        R, pinch - R @ torch.tensor(gripper.PINCH_CENTRE, dtype=torch.float64))
    grasps, scores = sample_with(OracleEnergy([modes.numpy()], S), [cloud], 96,
                                   LangevinConfig(), S, seed=0)
    mm, deg, nearest = _errors(torch.as_tensor(grasps[0]), modes)
    hit = (mm < 3) & (deg < 3)
    assert hit.float().mean() > 0.8, hit.float().mean()
    assert torch.bincount(nearest[hit], minlength=3).min() > 10  # every mode, not one
    assert np.all(np.diff(scores[0]) >= 0)  # best first
    assert hit[:48].all()  # the lower half of the scores are all hits


def test_gropt_follows_a_move_to_another_dtype():
    """GrOpt's boxes are buffers: moved with .to() (a stand-in for a device move) it works."""
    points = _box_points(0.02)[None].double()
    T = _top_down_grasps([0.1034], [0.01]).double()
    costs = GrOpt(analytic_gripper_sdf, GrOptConfig(), S).to(torch.float64)
    assert costs.pinch.dtype == torch.float64
    value = costs(T, points)
    assert value.dtype == torch.float64 and value.item() > 0
