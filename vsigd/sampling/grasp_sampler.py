"""The whole inference path from point clouds to ranked grasps, for any conditioned energy.

    normalise each cloud -> condition the energy on the objects -> prior q_L -> annealed
    Langevin (+ GrOpt in the noise-free steps) -> selection by the observed cloud (+ critic)
    -> grasps T_obj_grasp in each cloud's own frame, best first

One function, ``sample_grasps``, serves the training task's hook, the Python API, the
validation callback and ``evaluate`` (the network and the oracle alike), so a test of the
sampler tests the thing that runs. An energy model is anything with
``condition(clouds, norms, rng, device) -> energy_fn(T_ctr_grasp, sigma)``
(vsigd.nets.conditioned_energy.ConditionedEnergy, vsigd.sampling.oracle.OracleEnergy).
"""

from __future__ import annotations

import numpy as np
import torch

from vsigd.geometry.normalization import RADIUS_MARGIN, Normalization
from vsigd.sampling.gropt import GrOpt, GrOptConfig
from vsigd.sampling.langevin import LangevinConfig, langevin_sample, sample_prior
from vsigd.sampling.selection import SelectionConfig, select


@torch.no_grad()
def sample_grasps(energy_model, clouds: list[np.ndarray], num: int, sampler: LangevinConfig,
                  translation_scale: float, gripper_sdf=None, gropt: GrOptConfig | None = None,
                  selection: SelectionConfig | None = None, critic=None, seed: int = 0,
                  device="cpu", progress: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``num`` grasps for each of B clouds ((P_b, 3) metres, any frame).

    ``gripper_sdf`` (a GripperSDFNet) switches GrOpt on in the noise-free steps;
    ``selection`` samples ``oversample`` x more and keeps what the cloud does not rule out;
    ``critic`` (vsigd.tasks.grasp_critic) ranks the candidates by its predicted success.
    Returns (T_obj_grasp (B, num, 4, 4), scores (B, num)): scores are the final energies (plus
    GrOpt's cost with GrOpt), or minus the critic's log-probability with a critic; each
    object's grasps best first (feasible first with selection).
    """
    selection = selection or SelectionConfig()
    rng = np.random.default_rng(seed)
    generator = torch.Generator().manual_seed(seed)
    clouds = [np.asarray(c, dtype=np.float64) for c in clouds]
    norms = [Normalization.fit(c) for c in clouds]
    energy_fn = energy_model.condition(clouds, norms, rng, device)
    count = num * selection.oversample
    radius = torch.tensor([n.scale for n in norms], dtype=torch.float32) / RADIUS_MARGIN
    T0 = sample_prior(len(clouds), count, radius, generator).to(device)
    final_cost = None
    if gripper_sdf is not None:
        gropt = gropt or GrOptConfig()
        points_ctr = np.stack([c[rng.choice(len(c), gropt.num_points, replace=len(c) <
                                            gropt.num_points)] - n.center
                               for c, n in zip(clouds, norms, strict=True)])
        points_ctr = torch.as_tensor(points_ctr, dtype=torch.float32, device=device)
        costs = GrOpt(gripper_sdf, gropt, translation_scale).to(device)

        def final_cost(T):
            return costs(T, points_ctr)

    T, score = langevin_sample(energy_fn, T0, sampler, translation_scale, final_cost,
                               generator, progress)
    T = T.double().cpu().numpy()
    score = score.double().cpu().numpy()
    for b, n in enumerate(norms):
        T[b, :, :3, 3] += n.center
    if critic is not None:
        score = -critic.log_prob(clouds, T)
    if selection.oversample == 1:
        order = np.argsort(score, axis=1, kind="stable")
        return (np.take_along_axis(T, order[..., None, None], axis=1),
                np.take_along_axis(score, order, axis=1))
    picked = [select(c, t, e, num, selection)[:2]
              for c, t, e in zip(clouds, T, score, strict=True)]
    return np.stack([p[0] for p in picked]), np.stack([p[1] for p in picked])
