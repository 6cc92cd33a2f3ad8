"""A mesh coarsened for drawing: vertex clustering, so that a large mesh keeps its whole surface.

Drawing every k-th face of a large mesh (what the figures did before) leaves a scatter of
isolated triangles that reads as a fragmented surface; merging the vertices that share a cell
of a grid instead keeps the surface closed at a coarser resolution.
"""

from __future__ import annotations

import numpy as np


def coarsened_faces(vertices: np.ndarray, faces: np.ndarray,
                    max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) with at most about ``max_faces`` faces (unchanged when already so)."""
    vertices, faces = np.asarray(vertices, dtype=np.float64), np.asarray(faces)
    if len(faces) <= max_faces:
        return vertices, faces
    extent = float(np.ptp(vertices, axis=0).max()) or 1.0
    # a closed surface on a grid of n cells per side has on the order of n^2 faces
    cells = max(4, int(np.sqrt(max_faces / 2)))
    while True:
        keys = np.floor((vertices - vertices.min(0)) / (extent / cells)).astype(np.int64)
        _, cluster = np.unique(keys, axis=0, return_inverse=True)
        cluster = cluster.reshape(-1)
        merged = cluster[faces]
        keep = (merged[:, 0] != merged[:, 1]) & (merged[:, 1] != merged[:, 2]) \
            & (merged[:, 0] != merged[:, 2])
        merged = np.unique(np.sort(merged[keep], axis=1), axis=0)
        if len(merged) <= max_faces or cells <= 4:
            break
        cells = max(4, int(cells * 0.8))
    centres = np.zeros((cluster.max() + 1, 3))
    np.add.at(centres, cluster, vertices)
    centres /= np.bincount(cluster, minlength=len(centres))[:, None]
    return centres, merged
