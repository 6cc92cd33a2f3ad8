"""What a GPU run depends on, checked on the CPU: the DSM loss under mixed precision, and the
whole pipeline's smoke run (benchmarks/gpu_smoke.py) at --device cpu."""

import pytest
import torch

from vsigd.diffusion.dsm import dsm_loss
from vsigd.diffusion.schedule import NoiseSchedule
from vsigd.geometry import gripper, se3
from vsigd.nets.conditioned_energy import ConditionedEnergy
from vsigd.nets.grasp_energy import GraspEnergyNet
from vsigd.nets.shape_vae import TriplaneShapeVAE

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_dsm_loss_and_its_gradient_are_finite_under_bf16_autocast():
    """bf16 autocast (the CPU's stand-in for bf16-mixed on a GPU) over the production energy
    (a small untrained ShapeVAE's plane features read by the energy network), the Lie maps and
    the double backward of the score: at drawn levels and at both ends of the schedule, the
    loss and every parameter gradient are finite."""
    torch.manual_seed(0)
    shape = TriplaneShapeVAE(channels=4, resolution=8, pointnet_hidden=8, pointnet_blocks=1,
                             vae_hidden=8, latent_channels=2, decoder_hidden=8, decoder_layers=2)
    net = GraspEnergyNet(num_points=8, point_dim=4, hidden=32, layers=4, noise_dim=8,
                         head_hidden=32, activation="silu")
    schedule = NoiseSchedule()
    energy_model = ConditionedEnergy(shape, net, schedule)
    net(torch.zeros(1, net.num_points, energy_model.input_width), torch.zeros(1))  # LazyLinear
    code = energy_model.encode(torch.rand(2, 256, 3) * 1.6 - 0.8)
    scale = torch.full((2,), 0.1)  # m per normalised unit

    def energy(T, sigma):
        return energy_model(code, T, scale, sigma)

    R = se3.random_rotations(16, generator=torch.Generator().manual_seed(3)).view(2, 8, 3, 3)
    pinch = torch.randn(2, 8, 3, generator=torch.Generator().manual_seed(4)) * 0.02
    T = se3.from_rotation_translation(R, pinch - R @ torch.tensor(gripper.PINCH_CENTRE,
                                                                 dtype=torch.float32))
    for sigma in (None, schedule.sigma_min, schedule.sigma_max):  # drawn levels, both ends
        net.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out = dsm_loss(energy, T, schedule, 8.0, generator=torch.Generator().manual_seed(0),
                           sigma=sigma)
        out["loss"].backward()
        assert torch.isfinite(out["loss"]), (sigma, out["loss"])
        # the head's last bias shifts the energy, not its gradient: it alone gets no gradient
        grads = {n: p.grad for n, p in net.named_parameters() if n != "head.2.bias"}
        assert all(g is not None and torch.isfinite(g).all() for g in grads.values()), sigma
        assert all(g.abs().sum() > 0 for g in grads.values()), sigma


def test_the_lie_maps_keep_float32_under_autocast():
    """Under bf16 autocast the perturbation and the score's pose composition still run in
    float32 (vsigd.diffusion.lie.apply_twist): a 1.25 mm step is not rounded away."""
    from vsigd.diffusion.lie import lie_score, perturb

    T = se3.exp(torch.randn(64, 6, generator=torch.Generator().manual_seed(2)) * 0.3)
    sigma = torch.full((64,), 0.01)

    def energy(H):  # no matrix products of its own: any rounding would be the Lie maps'
        return (H[..., :3, 3] ** 2).sum(-1) + H[..., 0, 1]

    reference = perturb(T, sigma, 8.0, generator=torch.Generator().manual_seed(0))
    score_ref, _ = lie_score(energy, reference[0], 8.0)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        T_noisy, eps = perturb(T, sigma, 8.0, generator=torch.Generator().manual_seed(0))
        score, _ = lie_score(energy, T_noisy, 8.0)
    assert T_noisy.dtype == torch.float32 and score.dtype == torch.float32
    torch.testing.assert_close(T_noisy, reference[0])
    torch.testing.assert_close(score, score_ref)


def test_gpu_smoke_runs_the_whole_path_on_the_cpu(tiny_dataset, tmp_path):
    """benchmarks/gpu_smoke.py --device cpu: three fits of a few steps, 100 grasps with GrOpt
    through GraspGenerator.from_checkpoint, the simulator; ~20 s on 2 cores (docs/benchmarks.md)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "gpu_smoke.py"
    spec = importlib.util.spec_from_file_location("gpu_smoke", path)
    smoke = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(smoke)
    results = smoke.main(["--device", "cpu", "--steps", "3", "--data", str(tiny_dataset),
                          "--workdir", str(tmp_path)])
    for step in ("fit GripperSDF", "fit ShapeVAE", "fit GraspEBM", "sample 100 grasps + GrOpt",
                 "simulate 100 grasps"):
        assert results[step]["seconds"] > 0 and results[step]["peak_mb"] > 0, step
    assert 0 <= results["success_rate"] <= 1
    assert (tmp_path / "grasp_ebm" / "checkpoints" / "last.ckpt").is_file()
