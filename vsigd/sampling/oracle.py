"""The oracle energy: the exact energy of the sigma-smoothed set of an object's good grasps.

    E(T, sigma) = -logsumexp_i( -|Log(T T_i^-1)|^2 / (2 sigma^2) )

in the sampler's scaled Lie algebra (vsigd.diffusion.lie), T_i the object's successful reference
grasps. It is what a perfectly trained energy model would be at every level of the schedule.
Run through the same prior, Langevin sampler, selection, GrOpt and simulator as the network
(``evaluate``'s method ``oracle``), its success rate is what the sampler and the simulator
allow; the gap from it to the network's is the network's.

It sees the object's reference grasps, so it is a diagnostic, not a method: it needs no cloud
beyond the one that defines the centred frame (and feeds selection and GrOpt).
"""

from __future__ import annotations

import numpy as np
import torch

from vsigd.geometry import se3

# References kept per object: the cost is (samples x references) SE(3) logs a step; 512 keeps
# 200 samples at ~0.1 s a step on 2 cores while covering an object's grasp modes densely.
MAX_REFERENCES = 512


class OracleEnergy:
    def __init__(self, references: list[np.ndarray], translation_scale: float = 8.0,
                 max_references: int = MAX_REFERENCES):
        """``references``: per object, its successful grasps T_obj_grasp (G_b, 4, 4)."""
        if any(len(r) == 0 for r in references):
            raise ValueError("oracle: an object has no successful reference grasp")
        self.references = [np.asarray(r, dtype=np.float64) for r in references]
        self.translation_scale = translation_scale
        self.max_references = max_references

    def condition(self, clouds, norms, rng, device):
        """``energy_fn(T_ctr_grasp (B, N, 4, 4), sigma) -> (B, N)`` for the sampler."""
        if len(norms) != len(self.references):
            raise ValueError(f"oracle: {len(self.references)} reference sets for "
                             f"{len(norms)} objects")
        refs = []
        for r, norm in zip(self.references, norms, strict=True):
            if len(r) > self.max_references:
                r = r[rng.choice(len(r), self.max_references, replace=False)]
            r = r.copy()
            r[:, :3, 3] -= norm.center  # T_ctr_grasp
            refs.append(torch.as_tensor(r, dtype=torch.float32, device=device))
        inverses = [se3.inverse(r) for r in refs]
        scale = self.translation_scale

        def energy_fn(T, sigma):
            # exact, as its name says: SE(3) logs near the modes need float32 whatever the
            # sampler's precision (LangevinConfig.precision autocasts networks)
            with torch.autocast(T.device.type, enabled=False):
                return _energy(T.float(), sigma)

        def _energy(T, sigma):
            out = []
            for b, inv in enumerate(inverses):
                rel = T[b][:, None] @ inv[None]  # (N, G, 4, 4): T T_i^-1
                log = se3.log(rel)
                log = torch.cat([log[..., :3] * scale, log[..., 3:]], dim=-1)
                d2 = (log * log).sum(-1)
                out.append(-torch.logsumexp(-d2 / (2 * sigma**2), dim=-1))
            return torch.stack(out)

        return energy_fn
