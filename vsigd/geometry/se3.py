"""Batched SE(3) and SO(3) Lie maps in torch, stable near theta = 0 and theta = pi.

Conventions:
- A twist is xi = (rho, phi) in R^6: translation part first, rotation vector second.
- ``exp(xi)`` returns (..., 4, 4) homogeneous transforms; ``log(T)`` inverts it with the
  rotation angle in [0, pi].
- Perturbations act on the left, in the frame the pose is expressed in:
  ``H_noisy = exp(eps) @ H`` (the convention of the denoising loss and the sampler; the noise
  itself is drawn by vsigd.diffusion.lie.perturb).

Float32 and float64 both work; small-angle branches use Taylor series so values and
gradients stay finite at theta = 0, and the rotation log goes through a quaternion so it
stays accurate at theta = pi.
"""

from __future__ import annotations

import torch

# Below this angle (radians) the trigonometric coefficients switch to their Taylor series;
# the series' first omitted term is ~theta^6 / 5040 < 1e-12 here, below float64 rounding.
_SMALL_ANGLE = 1e-2


def hat(phi: torch.Tensor) -> torch.Tensor:
    """(..., 3) rotation vectors -> (..., 3, 3) skew-symmetric matrices."""
    x, y, z = phi.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(*phi.shape[:-1], 3, 3)


def _so3_coefficients(theta2: torch.Tensor):
    """A = sin t / t, B = (1 - cos t) / t^2, C = (t - sin t) / t^3 with t^2 = theta2."""
    small = theta2 < _SMALL_ANGLE**2
    t2 = torch.where(small, torch.ones_like(theta2), theta2)  # keeps the exact branch NaN-free
    t = t2.sqrt()
    A = torch.where(small, 1 - theta2 / 6 + theta2**2 / 120, torch.sin(t) / t)
    B = torch.where(small, 0.5 - theta2 / 24 + theta2**2 / 720, (1 - torch.cos(t)) / t2)
    C = torch.where(small, 1 / 6 - theta2 / 120 + theta2**2 / 5040, (t - torch.sin(t)) / (t2 * t))
    return A, B, C


def so3_exp(phi: torch.Tensor) -> torch.Tensor:
    """(..., 3) rotation vectors -> (..., 3, 3) rotation matrices (Rodrigues)."""
    theta2 = (phi * phi).sum(-1)
    A, B, _ = _so3_coefficients(theta2)
    K = hat(phi)
    eye = torch.eye(3, dtype=phi.dtype, device=phi.device).expand(K.shape)
    return eye + A[..., None, None] * K + B[..., None, None] * (K @ K)


def matrix_to_quaternion(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 4) unit quaternions (w, x, y, z) with w >= 0.

    Shepperd's method: of the four candidate formulas, use the one whose leading term
    (4 w^2, 4 x^2, 4 y^2 or 4 z^2) is largest, so no branch divides by a value near zero.
    """
    r = [[R[..., i, j] for j in range(3)] for i in range(3)]
    tr = r[0][0] + r[1][1] + r[2][2]
    sx, sy, sz = r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]  # 4 w (x, y, z)
    pxy, pxz, pyz = r[0][1] + r[1][0], r[0][2] + r[2][0], r[1][2] + r[2][1]  # 4 (xy, xz, yz)
    lw, lx = 1 + tr, 1 + r[0][0] - r[1][1] - r[2][2]
    ly, lz = 1 - r[0][0] + r[1][1] - r[2][2], 1 - r[0][0] - r[1][1] + r[2][2]
    cands = torch.stack(
        [
            torch.stack([lw, sx, sy, sz], -1),
            torch.stack([sx, lx, pxy, pxz], -1),
            torch.stack([sy, pxy, ly, pyz], -1),
            torch.stack([sz, pxz, pyz, lz], -1),
        ],
        dim=-2,
    )
    best = torch.stack([lw, lx, ly, lz], -1).argmax(-1)
    q = torch.gather(cands, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def so3_log(R: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) rotations -> (..., 3) rotation vectors with angle in [0, pi]."""
    q = matrix_to_quaternion(R)
    w, v = q[..., 0], q[..., 1:]
    n = v.norm(dim=-1)
    small = n < 1e-6
    n_safe = torch.where(small, torch.ones_like(n), n)
    # theta = 2 atan2(n, w); phi = theta * v / n, with the n -> 0 limit 2 / w.
    scale = torch.where(small, 2 / w, 2 * torch.atan2(n_safe, w) / n_safe)
    return scale[..., None] * v


def _left_jacobian_inverse(phi: torch.Tensor) -> torch.Tensor:
    """V^{-1}(phi) = I - K/2 + D K^2, D = 1/t^2 - (1 + cos t) / (2 t sin t)."""
    theta2 = (phi * phi).sum(-1)
    small = theta2 < _SMALL_ANGLE**2
    t2 = torch.where(small, torch.ones_like(theta2), theta2)
    t = t2.sqrt()
    # (1 + cos t) / sin t = cot(t / 2), finite up to and including t = pi.
    D = torch.where(small, 1 / 12 + theta2 / 720, 1 / t2 - 1 / (2 * t * torch.tan(t / 2)))
    K = hat(phi)
    eye = torch.eye(3, dtype=phi.dtype, device=phi.device).expand(K.shape)
    return eye - 0.5 * K + D[..., None, None] * (K @ K)


def exp(xi: torch.Tensor) -> torch.Tensor:
    """(..., 6) twists (rho, phi) -> (..., 4, 4) rigid transforms."""
    rho, phi = xi[..., :3], xi[..., 3:]
    theta2 = (phi * phi).sum(-1)
    A, B, C = _so3_coefficients(theta2)
    K = hat(phi)
    KK = K @ K
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device).expand(K.shape)
    R = eye + A[..., None, None] * K + B[..., None, None] * KK
    V = eye + B[..., None, None] * K + C[..., None, None] * KK
    t = (V @ rho[..., None]).squeeze(-1)
    return from_rotation_translation(R, t)


def log(T: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) rigid transforms -> (..., 6) twists (rho, phi)."""
    phi = so3_log(T[..., :3, :3])
    rho = (_left_jacobian_inverse(phi) @ T[..., :3, 3:4]).squeeze(-1)
    return torch.cat([rho, phi], dim=-1)


def from_rotation_translation(R: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) and (..., 3) -> (..., 4, 4)."""
    top = torch.cat([R, t[..., None]], dim=-1)
    bottom = torch.zeros(*R.shape[:-2], 1, 4, dtype=R.dtype, device=R.device)
    bottom[..., 0, 3] = 1
    return torch.cat([top, bottom], dim=-2)


def inverse(T: torch.Tensor) -> torch.Tensor:
    """Inverse of (..., 4, 4) rigid transforms."""
    Rt = T[..., :3, :3].transpose(-1, -2)
    return from_rotation_translation(Rt, -(Rt @ T[..., :3, 3:4]).squeeze(-1))


def transform_points(T: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Apply (..., 4, 4) transforms to (..., P, 3) points."""
    return points @ T[..., :3, :3].transpose(-1, -2) + T[..., None, :3, 3]


def random_rotations(n: int, dtype=torch.float32, device=None, generator=None) -> torch.Tensor:
    """(n, 3, 3) rotations drawn uniformly from SO(3) (normalised Gaussian quaternions)."""
    q = torch.randn(n, 4, dtype=dtype, device=device, generator=generator)
    q = q / q.norm(dim=-1, keepdim=True)
    return quaternion_to_matrix(q)


def quaternion_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotations."""
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
         2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
         2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)
