"""Distances between surfaces, for the shape-inference table (the paper's CD and UHD and the
completion metrics beside them).

All are computed on point samples of the surfaces (with their normals where named), in metres
in the object frame:

- Chamfer distance, L1 (CD): the mean of the two directed mean nearest-neighbour distances,
  ``CD(A, B) = 1/2 (mean_a min_b |a - b| + mean_b min_a |a - b|)`` (not squared).
- Chamfer distance, L2: the same with squared distances (m^2).
- Unidirectional Hausdorff distance (UHD) from the true surface T to the reconstruction S:
  ``UHD(T -> S) = max_t min_s |t - s|``, the worst-covered part of the true object.
- F-score at a threshold t (Tatarchenko et al. 2019): the harmonic mean of precision (the share
  of reconstructed points within t of the true surface) and recall (the share of true points
  within t of the reconstruction); a scatter of fragments inside an object scores low on
  recall, however small its CD.
- Normal consistency: the mean absolute cosine between each point's normal and its nearest
  neighbour's on the other surface, both ways (1: the surfaces face the same way everywhere).

docs/results.md reports them in millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class SurfaceComparison:
    """Every metric of one reconstruction against the true surface (metres, m^2 for cd_l2)."""

    cd: float
    cd_l2: float
    uhd: float
    normal_consistency: float
    fscore: dict  # threshold (m) -> F-score


def compare_surfaces(recon_points: np.ndarray, recon_normals: np.ndarray,
                     true_points: np.ndarray, true_normals: np.ndarray,
                     thresholds=(0.002, 0.005)) -> SurfaceComparison:
    """All metrics from one pair of nearest-neighbour queries each way."""
    d_rt, i_rt = cKDTree(true_points).query(recon_points, workers=-1)  # recon -> true
    d_tr, i_tr = cKDTree(recon_points).query(true_points, workers=-1)  # true -> recon
    cos_r = np.abs(np.sum(recon_normals * true_normals[i_rt], axis=1))
    cos_t = np.abs(np.sum(true_normals * recon_normals[i_tr], axis=1))
    fscore = {}
    for t in thresholds:
        precision, recall = float((d_rt < t).mean()), float((d_tr < t).mean())
        fscore[t] = 0.0 if precision + recall == 0 else \
            2 * precision * recall / (precision + recall)
    return SurfaceComparison(
        cd=float(0.5 * (d_rt.mean() + d_tr.mean())),
        cd_l2=float(0.5 * ((d_rt ** 2).mean() + (d_tr ** 2).mean())),
        uhd=float(d_tr.max()),
        normal_consistency=float(0.5 * (cos_r.mean() + cos_t.mean())),
        fscore=fscore)
