"""Earth mover's distance between grasp sets, as in SE(3)-DiffusionFields' evaluation.

Cost between grasps i and j: ||t_i - t_j||_2 (metres) + (1 - cos theta_ij), theta_ij the angle
of the relative rotation R_i^T R_j. Both terms are indexed [i, j] (the public SE(3)-DiF code
builds its rotation term transposed against its translation term). The EMD of two equal-sized
sets is the mean cost of the optimal one-to-one matching (Hungarian algorithm).

``symmetric=True`` knows the hand's symmetry about its approach axis
(vsigd.metrics.grasp_distance): a grasp and its twin turned by pi cost 0 against each other, so
each pair costs the cheaper of the two. The plain cost (the default) is SE(3)-DiF's, for
comparison with the paper.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from vsigd.metrics.grasp_distance import rotation_cos


def pairwise_grasp_cost(grasps_a: np.ndarray, grasps_b: np.ndarray,
                        symmetric: bool = False) -> np.ndarray:
    """(Na, 4, 4), (Nb, 4, 4) -> (Na, Nb) costs."""
    a = np.asarray(grasps_a, dtype=np.float64)
    b = np.asarray(grasps_b, dtype=np.float64)
    translation = np.linalg.norm(a[:, None, :3, 3] - b[None, :, :3, 3], axis=-1)
    return translation + (1.0 - rotation_cos(a, b, symmetric))


def emd(grasps_a: np.ndarray, grasps_b: np.ndarray, symmetric: bool = False) -> float:
    """Mean matched cost of the optimal assignment between two grasp sets."""
    if len(grasps_a) == 0 or len(grasps_b) == 0:
        return float("nan")
    cost = pairwise_grasp_cost(grasps_a, grasps_b, symmetric)
    rows, cols = linear_sum_assignment(cost)
    return float(cost[rows, cols].mean())


def emd_episodes(generated: np.ndarray, reference: np.ndarray, episodes: int = 10,
                 size: int | None = None, seed: int = 0, symmetric: bool = False) -> dict:
    """EMD averaged over resampled episodes, with the reference-against-itself floor.

    Each episode draws ``size`` grasps (default: as many as the smaller set, capped at 100
    as in SE(3)-DiF's protocol) from each set without replacement. "EMD self" draws two
    disjoint halves of the reference, so it needs at least 2 x its size of reference grasps
    (smaller sizes are used when the reference is short).

    Returns {"emd", "emd_std", "emd_self", "size", "episodes"}.
    """
    rng = np.random.default_rng(seed)
    generated = np.asarray(generated)
    reference = np.asarray(reference)
    if len(generated) == 0 or len(reference) == 0:
        return {"emd": float("nan"), "emd_std": float("nan"), "emd_self": float("nan"),
                "size": 0, "episodes": 0}
    n = size or min(len(generated), len(reference), 100)
    n = min(n, len(generated), len(reference))
    values = []
    for _ in range(episodes):
        g = generated[rng.choice(len(generated), n, replace=False)]
        r = reference[rng.choice(len(reference), n, replace=False)]
        values.append(emd(g, r, symmetric))
    n_self = min(n, len(reference) // 2)
    self_values = []
    if n_self > 0:
        for _ in range(episodes):
            perm = rng.permutation(len(reference))
            self_values.append(emd(reference[perm[:n_self]], reference[perm[n_self:2 * n_self]],
                                   symmetric))
    return {
        "emd": float(np.mean(values)),
        "emd_std": float(np.std(values)),
        "emd_self": float(np.mean(self_values)) if self_values else float("nan"),
        "size": int(n),
        "episodes": int(episodes),
    }
