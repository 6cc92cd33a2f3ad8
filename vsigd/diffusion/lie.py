"""The Lie-algebra conventions of the grasp model: scaled twists, left perturbations, scores.

- Poses are ``T_ctr_grasp``: gripper coordinates into the *centred* object frame, i.e. the
  object frame translated so that the cloud's normalisation centre is the origin (metres). The
  origin matters: a left perturbation rotates a pose about it, so rotation noise makes the hand
  orbit the object instead of swinging about a point 10 cm away.
- A twist eps = (rho, phi) is in *scaled* units: phi in radians, rho in metres x
  ``translation_scale`` (8 by default, SE(3)-DiffusionFields' data scale, so 1 unit = 12.5 cm
  and the noise levels compare rotation and translation on a hand-sized scale).
- Perturbations act on the left (vsigd.geometry.se3): ``T' = Exp(eps) @ T``.
- The score of an energy E at T is ``s(T) = -d/d eps E(Exp(eps) @ T)`` at eps = 0, a (6,) vector
  in scaled units, computed by autograd.
"""

from __future__ import annotations

import torch

from vsigd.geometry import se3

TRANSLATION_SCALE = 8.0  # scaled units per metre (SE(3)-DiF scales meshes and grasps by 8)


def unscale_twist(eps: torch.Tensor, translation_scale: float) -> torch.Tensor:
    """Scaled twists (..., 6) -> metric twists (rho / scale, phi)."""
    return torch.cat([eps[..., :3] / translation_scale, eps[..., 3:]], dim=-1)


def exp_scaled(eps: torch.Tensor, translation_scale: float) -> torch.Tensor:
    """Exp of scaled twists as metric transforms: scaling translations is a group automorphism,
    so Exp(rho / s, phi) is exactly the metric counterpart of the scaled-unit Exp(rho, phi)."""
    return se3.exp(unscale_twist(eps, translation_scale))


def apply_twist(eps: torch.Tensor, T: torch.Tensor, translation_scale: float) -> torch.Tensor:
    """``Exp(eps) @ T`` for scaled twists (..., 6) and poses (..., 4, 4), in float32 or better
    even under autocast (bf16-mixed / 16-mixed training): at the finest noise level (0.01, a
    1.25 mm and 0.6 deg step) half precision's 2-3 significant digits would round the
    perturbation itself, and the DSM target, computed from eps, would no longer match the pose
    the network is shown."""
    full = torch.promote_types(torch.promote_types(eps.dtype, T.dtype), torch.float32)
    with torch.autocast(T.device.type, enabled=False):
        return exp_scaled(eps.to(full), translation_scale) @ T.to(full)


def perturb(T: torch.Tensor, sigma, translation_scale: float = TRANSLATION_SCALE,
            generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """``Exp(eps) @ T`` with eps ~ N(0, sigma^2 I) in scaled units (``translation_scale`` 1:
    metric twists); ``sigma`` a number or a tensor broadcastable to T's batch shape.
    Returns (T_noisy, eps)."""
    device = generator.device if generator is not None else T.device
    eps = torch.randn(*T.shape[:-2], 6, dtype=T.dtype, device=device, generator=generator)
    sigma = torch.as_tensor(sigma, dtype=T.dtype, device=T.device)
    eps = eps.to(T.device) * sigma[..., None]
    return apply_twist(eps, T, translation_scale), eps


def lie_score(energy_fn, T: torch.Tensor, translation_scale: float,
              create_graph: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
    """(-dE/d eps at eps = 0, E) for ``energy_fn(T) -> (...)`` energies of (..., 4, 4) poses.

    One autograd call. With ``create_graph`` the score stays differentiable in the network's
    parameters (the denoising loss trains through it). Under autocast only ``energy_fn`` runs
    in half precision; the pose composition and the backward pass keep the poses' precision.
    """
    eps = torch.zeros(*T.shape[:-2], 6, dtype=T.dtype, device=T.device, requires_grad=True)
    with torch.enable_grad():
        energy = energy_fn(apply_twist(eps, T, translation_scale))
        # outside autocast, as torch runs backward passes: under it the backward of the
        # float32 Lie maps would be recast to half precision
        with torch.autocast(T.device.type, enabled=False):
            (grad,) = torch.autograd.grad(energy.sum(), eps, create_graph=create_graph)
    return -grad, energy


def gaussian_score(eps: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """Score of the Lie-group Gaussian q(T' | T) ~ exp(-|Log(T' T^-1)|^2 / (2 sigma^2)) at
    T' = Exp(eps) T, in the same left-perturbation convention as ``lie_score``:
    d/d delta log q(Exp(delta) Exp(eps) T | T) at delta = 0 (scaled units).

    For a pure rotation this is -eps / sigma^2; on SE(3) the rotation-translation coupling of
    the Jacobian adds terms, so it is computed exactly by autograd through Log (float64).
    Scaling translations is an automorphism, so the computation can run in scaled units.
    """
    e = eps.detach().double()
    delta = torch.zeros_like(e, requires_grad=True)
    with torch.enable_grad():
        log = se3.log(se3.exp(delta) @ se3.exp(e))
        log_q = -(log * log).sum(-1) / (2 * sigma.double() ** 2)
        (grad,) = torch.autograd.grad(log_q.sum(), delta)
    return grad.to(eps.dtype)
