"""The shape model's pieces against hand-computed values, and one object overfitted."""

import numpy as np
import pytest
import torch

from vsigd.geometry.se3 import random_rotations
from vsigd.nets.plane_vae import gaussian_kl
from vsigd.nets.shape_vae import TriplaneShapeVAE
from vsigd.nets.triplane import gather_from_cells, sample_planes, scatter_to_planes
from vsigd.nets.vnn import VNNShapeVAE
from vsigd.tasks.shape_vae import ShapeVAETask


def test_plane_sampling_is_bilinear():
    R = 5
    planes = torch.randn(1, 3, 2, R, R, dtype=torch.float64)
    p = torch.tensor([[[0.3, -0.55, 0.8]]], dtype=torch.float64)
    out = sample_planes(planes, p)[0, 0]  # (3 planes, C)
    for k, (a, b) in enumerate([(0, 1), (0, 2), (1, 2)]):
        # align_corners: coordinate c maps to continuous cell index (c + 1) / 2 * (R - 1)
        u = (p[0, 0, a].item() + 1) / 2 * (R - 1)
        v = (p[0, 0, b].item() + 1) / 2 * (R - 1)
        u0, v0 = int(np.floor(u)), int(np.floor(v))
        du, dv = u - u0, v - v0
        img = planes[0, k]  # (C, H=v, W=u)
        expected = ((1 - du) * (1 - dv) * img[:, v0, u0] + du * (1 - dv) * img[:, v0, u0 + 1]
                    + (1 - du) * dv * img[:, v0 + 1, u0] + du * dv * img[:, v0 + 1, u0 + 1])
        torch.testing.assert_close(out[k], expected)


def _score_loss_gradient(sample, planes, points, weight, target):
    """The denoising loss's path in miniature: features of the points, an energy, its gradient
    in the points (the score, kept differentiable), an L1 loss on it, and that loss's gradient
    in the energy's weights: (features, score, weight gradient)."""
    points = points.clone().requires_grad_(True)
    features = sample(planes, points)  # (B, P, 3, C)
    energy = torch.tanh(features.flatten(2) @ weight).sum()
    (score,) = torch.autograd.grad(energy, points, create_graph=True)
    (gradient,) = torch.autograd.grad((score - target).abs().sum(), weight)
    return features.detach(), score.detach(), gradient


def _grid_sample_reference(planes, points):
    """sample_planes through torch's grid_sample and its own double backward."""
    B, _, C, R, _ = planes.shape
    grid = torch.stack([points[..., [0, 1]], points[..., [0, 2]], points[..., [1, 2]]], dim=1)
    out = torch.nn.functional.grid_sample(planes.reshape(B * 3, C, R, R),
                                          grid.reshape(B * 3, 1, -1, 2), mode="bilinear",
                                          padding_mode="zeros", align_corners=True)
    return out.view(B, 3, C, -1).permute(0, 3, 1, 2)


def test_frozen_planes_give_grid_samples_values_scores_and_weight_gradients():
    torch.manual_seed(0)
    R, C = 6, 4
    planes = torch.randn(2, 3, C, R, R, dtype=torch.float64)  # frozen: no gradient
    points = torch.rand(2, 300, 3, dtype=torch.float64) * 2.4 - 1.2  # some outside the cube
    points[:, :20] = torch.randint(0, R, (2, 20, 3)).double() * 2 / (R - 1) - 1  # on cell corners
    weight = torch.randn(3 * C, 1, dtype=torch.float64, requires_grad=True)
    target = torch.randn(2, 300, 3, dtype=torch.float64)
    ours = _score_loss_gradient(sample_planes, planes, points, weight, target)
    reference = _score_loss_gradient(_grid_sample_reference, planes, points, weight, target)
    for a, b in zip(ours, reference, strict=True):
        torch.testing.assert_close(a, b)
    assert reference[2].abs().max() > 1e-3  # the weights do receive a gradient
    # planes that train take torch's own path, their gradient included
    trained = planes.clone().requires_grad_(True)
    sample_planes(trained, points).sum().backward()
    assert trained.grad is not None and trained.grad.abs().sum() > 0


def test_frozen_planes_under_autocast_sample_in_float32_as_grid_sample_does():
    # the sampler's bfloat16 steps: autocast hands grid_sample a bfloat16 grid, runs it in
    # float32 and returns float32 features; the frozen path must give the same
    torch.manual_seed(1)
    planes = torch.randn(2, 3, 4, 6, 6)
    points = torch.rand(2, 80, 3) * 2 - 1
    results = []
    for sample in (sample_planes, _grid_sample_reference):
        q = points.clone().requires_grad_(True)
        with torch.autocast("cpu", dtype=torch.bfloat16):
            features = sample(planes, q.to(torch.bfloat16))
        (gradient,) = torch.autograd.grad((features * features.detach()).sum(), q)
        results.append((features, gradient))
    (ours, ours_grad), (reference, reference_grad) = results
    assert ours.dtype == reference.dtype == torch.float32
    torch.testing.assert_close(ours, reference)
    torch.testing.assert_close(ours_grad, reference_grad)


def test_scatter_then_sample_reads_back_cell_values():
    R = 8
    axis = torch.linspace(-1, 1, R)
    # one point exactly at each cell centre of the xy plane (z = 0 for all)
    grid = torch.stack(torch.meshgrid(axis, axis, indexing="xy"), -1).reshape(-1, 2)
    pts = torch.cat([grid, torch.zeros(len(grid), 1)], 1)[None]
    feats = torch.randn(1, len(grid), 4)
    planes = scatter_to_planes(feats, pts, R)
    torch.testing.assert_close(sample_planes(planes, pts)[0, :, 0], feats[0])
    torch.testing.assert_close(gather_from_cells(planes, pts)[0, 0], feats[0])
    # mean pooling: two points in one cell average
    two = torch.tensor([[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]]])
    pooled = scatter_to_planes(torch.tensor([[[1.0], [3.0]]]), two, R)
    assert gather_from_cells(pooled, two)[0, 0, 0, 0].item() == pytest.approx(2.0)


def test_kl_matches_closed_form():
    mu = torch.randn(4, 3, 2, 5, 5, dtype=torch.float64)
    logvar = torch.randn(4, 3, 2, 5, 5, dtype=torch.float64)
    q = torch.distributions.Normal(mu, (0.5 * logvar).exp())
    p = torch.distributions.Normal(torch.zeros_like(mu), torch.ones_like(mu))
    expected = torch.distributions.kl_divergence(q, p).flatten(1).sum(1).mean()
    torch.testing.assert_close(gaussian_kl(mu, logvar), expected)


def test_vnn_encoder_is_equivariant_and_sdf_invariant():
    torch.manual_seed(0)
    net = VNNShapeVAE(channels=16, blocks=2, hidden=32).double()
    pts = torch.rand(2, 128, 3, dtype=torch.float64) - 0.5
    q = torch.rand(2, 50, 3, dtype=torch.float64) - 0.5
    R = random_rotations(1, dtype=torch.float64)[0]
    z = net.encode(pts).mu
    z_rot = net.encode(pts @ R.T).mu
    torch.testing.assert_close(z_rot, z @ R.T)
    torch.testing.assert_close(net.sdf(z_rot, q @ R.T), net.sdf(z, q))


def _box_sdf(q, half):
    d = q.abs() - half
    return d.clamp(min=0).norm(dim=-1) + d.max(dim=-1).values.clamp(max=0)


def _box_surface(n, half, gen):
    p = (torch.rand(n, 3, generator=gen) * 2 - 1) * half
    axis = torch.randint(0, 3, (n,), generator=gen)
    side = torch.randint(0, 2, (n,), generator=gen) * 2 - 1
    p[torch.arange(n), axis] = side * half[axis]
    return p


def test_triplane_vae_overfits_one_box():
    """Trained on one box's cloud and exact SDF, the error falls well below its start and the
    sign is right on held-out queries."""
    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    half = torch.tensor([0.6, 0.35, 0.2])
    net = TriplaneShapeVAE(channels=16, resolution=16, pointnet_hidden=32, vae_hidden=32,
                           decoder_hidden=64, decoder_layers=3)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    cloud = _box_surface(512, half, gen)[None]

    def held_out_error():
        q = torch.cat([_box_surface(2000, half, gen) + 0.05 * torch.randn(2000, 3, generator=gen),
                       torch.rand(2000, 3, generator=gen) * 2 - 1])[None]
        with torch.no_grad():
            pred, _ = net(cloud, q, sample=False)
        gt = _box_sdf(q, half)
        far = gt.abs() > 0.01
        return (pred - gt).abs().mean().item(), ((pred < 0) == (gt < 0))[far].float().mean().item()

    start, _ = held_out_error()
    for _ in range(200):
        q = torch.cat([_box_surface(512, half, gen) + 0.03 * torch.randn(512, 3, generator=gen),
                       torch.rand(512, 3, generator=gen) * 2 - 1])[None]
        pred, kl = net(cloud, q)
        loss = (pred - _box_sdf(q, half)).abs().mean() + 1e-5 * kl
        opt.zero_grad()
        loss.backward()
        opt.step()
    end, sign_acc = held_out_error()
    assert end < 0.15 * start, (start, end)
    assert sign_acc > 0.95


def test_kl_weight_is_zero_while_an_autoencoder_then_ramps():
    net = TriplaneShapeVAE(channels=8, resolution=8, pointnet_hidden=16, vae_hidden=16,
                           latent_channels=4, decoder_hidden=32, decoder_layers=2)
    task = ShapeVAETask(net, beta_kl=1e-5, kl_warmup_steps=100)
    weights = [task.kl_weight(s) for s in (0, 99, 100, 150, 200, 10_000)]
    assert weights == pytest.approx([0, 0, 0, 0.5e-5, 1e-5, 1e-5])
    assert ShapeVAETask(net, beta_kl=1e-5, kl_warmup_steps=0).kl_weight(0) == 1e-5
    with pytest.raises(ValueError, match="kl_warmup_steps"):
        ShapeVAETask(net, kl_warmup_steps=-1)


def _two_boxes(gen, n_cloud=256, n_queries=512):
    """A batch of two boxes of different proportions: clouds, queries and exact SDFs."""
    halves = [torch.tensor([0.6, 0.35, 0.2]), torch.tensor([0.2, 0.25, 0.6])]
    clouds = torch.stack([_box_surface(n_cloud, h, gen) for h in halves])
    queries = torch.stack([torch.cat([_box_surface(n_queries // 2, h, gen)
                                      + 0.05 * torch.randn(n_queries // 2, 3, generator=gen),
                                      torch.rand(n_queries // 2, 3, generator=gen) * 2 - 1])
                           for h in halves])
    sdf = torch.stack([_box_sdf(q, h) for q, h in zip(queries, halves, strict=True)])
    return {"points": clouds, "queries": queries, "sdf": sdf}


def test_trained_latent_tells_two_boxes_apart():
    """Trained by ShapeVAETask's schedule (an autoencoder first, then the VAE), each box's
    latent decodes its own box: another box's latent at its queries errs several times more."""
    import lightning as L

    torch.manual_seed(0)
    gen = torch.Generator().manual_seed(0)
    batches = [_two_boxes(gen, 128, 256) for _ in range(150)]
    net = TriplaneShapeVAE(channels=16, resolution=16, pointnet_hidden=32, vae_hidden=32,
                           latent_channels=4, decoder_hidden=64, decoder_layers=3)
    task = ShapeVAETask(net, beta_kl=1e-5, lr=1e-3, kl_warmup_steps=50)
    trainer = L.Trainer(max_steps=len(batches), accelerator="cpu", devices=1, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False)
    trainer.fit(task, torch.utils.data.DataLoader(batches, batch_size=None))
    test = _two_boxes(gen)
    with torch.no_grad():
        code = net.decode(net.encode(test["points"]).mu)
        own = (net.sdf(code, test["queries"]) - test["sdf"]).abs().mean()
        swapped = (net.sdf(code.flip(0), test["queries"]) - test["sdf"]).abs().mean()
    assert own < 0.05, own
    assert swapped > 3 * own, (own, swapped)
