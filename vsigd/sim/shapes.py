"""Convex-hull helpers for the bodies in the pybullet world."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError


def hull_faces(vertices: np.ndarray) -> np.ndarray:
    try:
        return ConvexHull(vertices).simplices
    except QhullError:  # a flat piece: joggle it (qhull's QJ)
        return ConvexHull(vertices, qhull_options="QJ").simplices


def write_pieces_obj(pieces: list[np.ndarray], path: Path) -> None:
    """Convex pieces as one OBJ with one object each; pybullet loads it as a compound."""
    lines, offset = [], 1
    for k, v in enumerate(pieces):
        lines.append(f"o piece_{k}")
        lines.extend(f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v)
        lines.extend(f"f {a + offset} {b + offset} {c + offset}" for a, b, c in hull_faces(v))
        offset += len(v)
    Path(path).write_text("\n".join(lines) + "\n")


def slabs(mesh: trimesh.Trimesh, n: int) -> list[np.ndarray]:
    """A convex mesh cut across x into ``n`` slabs (their vertices)."""
    hull = ConvexHull(mesh.vertices)
    cuts = np.linspace(*mesh.bounds[:, 0], n + 1)
    out = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        planes = np.vstack([hull.equations, [[-1.0, 0.0, 0.0, a], [1.0, 0.0, 0.0, -b]]])
        inside = mesh.centroid.copy()
        inside[0] = (a + b) / 2
        out.append(HalfspaceIntersection(planes, inside).intersections)
    return out


def shrink_hull(vertices: np.ndarray, distance: float) -> np.ndarray:
    """Vertices of the convex hull with every face moved ``distance`` inward."""
    planes = ConvexHull(vertices).equations.copy()
    planes[:, 3] += distance
    return HalfspaceIntersection(planes, vertices.mean(axis=0)).intersections


def rounded_hull(vertices: np.ndarray, radius: float, margin: float) -> np.ndarray:
    """The hull with its edges rounded by ``radius``, sized for a pybullet ``margin``.

    pybullet grows every convex shape by its margin. The hull is shrunk by radius + margin and
    grown back by ``radius`` along the 26 directions of a 3 x 3 x 3 grid: faces near an axis
    (all of the finger's pad and sides) stay flat and in place, edges and corners are rounded,
    and the hull keeps about a hundred vertices (more directions cost the mug's steps more
    time).
    """
    core = shrink_hull(vertices, radius + margin)
    if radius <= 0:
        return core
    grid = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                     if (i, j, k) != (0, 0, 0)], dtype=float)
    directions = grid / np.linalg.norm(grid, axis=1, keepdims=True)
    grown = (core[:, None, :] + radius * directions[None]).reshape(-1, 3)
    return grown[ConvexHull(grown).vertices]
