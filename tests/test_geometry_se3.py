import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from vsigd.geometry import se3


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_so3_exp_matches_scipy(dtype):
    rng = np.random.default_rng(0)
    phi = rng.normal(size=(64, 3)) * rng.uniform(0, 3, size=(64, 1))
    R = se3.so3_exp(torch.tensor(phi, dtype=dtype)).double().numpy()
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    np.testing.assert_allclose(R, Rotation.from_rotvec(phi).as_matrix(), atol=tol)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_so3_log_inverts_exp_including_near_zero_and_pi(dtype):
    rng = np.random.default_rng(1)
    axes = rng.normal(size=(6, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.array([0.0, 1e-8, 1e-4, 1.0, np.pi - 1e-4, np.pi - 1e-7])
    phi = axes * angles[:, None]
    R = Rotation.from_rotvec(phi).as_matrix()
    out = se3.so3_log(torch.tensor(R, dtype=dtype)).double().numpy()
    tol = 2e-3 if dtype == torch.float32 else 1e-7  # near pi float32 rounding in R dominates
    # near pi, phi and -phi are the same rotation: compare rotations, then angles
    np.testing.assert_allclose(Rotation.from_rotvec(out).as_matrix(), R, atol=tol)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), angles, atol=tol)
    np.testing.assert_allclose(out[:4], phi[:4], atol=1e-6 if dtype == torch.float32 else 1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_se3_log_exp_roundtrip(dtype):
    g = torch.Generator().manual_seed(0)
    xi = torch.randn(200, 6, generator=g, dtype=torch.float64)
    xi[:, 3:] *= torch.rand(200, 1, generator=g, dtype=torch.float64) * 3.0 / xi[:, 3:].norm(
        dim=1, keepdim=True)
    xi[:5, 3:] *= 1e-7  # near the identity
    T = se3.exp(xi.to(dtype))
    back = se3.log(T)
    tol = 1e-4 if dtype == torch.float32 else 1e-10
    torch.testing.assert_close(back.double(), xi, atol=tol, rtol=0)
    Rt = T[:, :3, :3].double()
    torch.testing.assert_close(Rt @ Rt.transpose(1, 2), torch.eye(3, dtype=torch.float64).expand(
        200, 3, 3), atol=tol, rtol=0)


def test_se3_exp_translation_matches_closed_form():
    # pure translation, and a screw motion about z: rotate by a while moving h along z
    xi = torch.tensor([[0.1, -0.2, 0.3, 0, 0, 0], [0.0, 0.0, 0.5, 0, 0, 1.2]], dtype=torch.float64)
    T = se3.exp(xi)
    torch.testing.assert_close(T[0, :3, 3], xi[0, :3])
    torch.testing.assert_close(T[1, :3, 3], torch.tensor([0.0, 0.0, 0.5], dtype=torch.float64))
    torch.testing.assert_close(
        T[1, :3, :3], torch.tensor(Rotation.from_rotvec([0, 0, 1.2]).as_matrix()))


def test_exp_gradient_matches_numerical_jacobian():
    xi = torch.tensor([[0.05, -0.02, 0.1, 0.3, -0.7, 0.2], [0.0, 0.0, 0.0, 1e-9, 0, 0]],
                      dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(se3.exp, (xi,))
    T = se3.exp(torch.tensor([[0.1, 0.2, 0.3, 0.5, 0.1, -0.4]], dtype=torch.float64))
    assert torch.autograd.gradcheck(se3.log, (T.requires_grad_(),))


def test_perturb_and_inverse():
    from vsigd.diffusion.lie import perturb

    H = se3.exp(torch.randn(10, 6, dtype=torch.float64))
    Hn, eps = perturb(H, 0.1, translation_scale=1.0)  # metric twists
    torch.testing.assert_close(se3.log(Hn @ se3.inverse(H)), eps, atol=1e-10, rtol=0)
    torch.testing.assert_close(se3.inverse(H) @ H, torch.eye(4, dtype=torch.float64).expand(
        10, 4, 4), atol=1e-12, rtol=0)


def test_random_rotations_are_rotations():
    R = se3.random_rotations(100, dtype=torch.float64)
    det = torch.linalg.det(R)
    torch.testing.assert_close(det, torch.ones(100, dtype=torch.float64))
