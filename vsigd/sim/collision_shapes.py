"""Convex pieces that stand for the object in the dynamics, cached on disk per mesh.

pybullet collides dynamic bodies only through convex shapes, so a concave object becomes a
compound of convex pieces:

- ``shell`` (default): every triangle extruded inward along its normal into a prism as deep as
  ``shell_depth`` but no deeper than ``shell_thickness_fraction`` x the wall thickness under it
  (a ray cast from the face inward). The outer surface is the exact mesh, thin walls stay thin
  and nothing has to be searched for, so it takes well under a second. A convex mesh is its own
  hull and becomes one piece.
- ``coacd``: CoACD's approximate convex decomposition (seconds to a minute per object; bloats thin
  walls, see docs/simulator.md).
- ``hull``: the convex hull (a quick bound, fine for convex objects only).

The pieces are cached as ``<sha256>.npz`` under ``$VSIGD_CACHE_DIR`` (default
``~/.cache/vsigd``)/``collision``, keyed by the mesh's vertices and faces and the settings that
shape the pieces, and written atomically.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from vsigd.sim.config import SimConfig
from vsigd.utils.files import atomic_path

# A mesh whose volume is this close to its hull's is treated as convex: boxes and cylinders
# from trimesh.creation come within 1e-6, the mug and table are far below, e.g.
#   python -c "import trimesh; m = trimesh.creation.cylinder(0.02, 0.1);
#              print(m.volume / m.convex_hull.volume)"
CONVEX_VOLUME_RATIO = 0.999
MIN_PRISM_DEPTH = 1e-4  # m, keeps prisms of faces on near-touching walls non-degenerate
MIN_FACE_AREA = 1e-12  # m^2, slivers below this carry no contact and are skipped


@dataclass(frozen=True)
class CollisionPieces:
    pieces: list[np.ndarray]  # convex pieces, each (K, 3) vertices in the object frame, metres
    from_cache: bool
    seconds: float  # time spent decomposing (0 when read from the cache)
    path: Path | None  # cache file


def cache_dir() -> Path:
    root = os.environ.get("VSIGD_CACHE_DIR")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "vsigd"
    return base / "collision"


def _settings(config: SimConfig) -> dict:
    if config.collision_shape == "shell":
        return {"method": "shell", "depth": config.shell_depth,
                "thickness_fraction": config.shell_thickness_fraction,
                "flatness": config.shell_flatness, "max_faces": config.shell_max_faces,
                "version": 1}
    if config.collision_shape == "coacd":
        return {"method": "coacd", "threshold": config.coacd_threshold, "version": 1}
    return {"method": "hull", "version": 1}


def cache_key(mesh: trimesh.Trimesh, config: SimConfig) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps(_settings(config), sort_keys=True).encode())
    return h.hexdigest()


def wall_depths(mesh: trimesh.Trimesh, depth: float, thickness_fraction: float) -> np.ndarray:
    """(F,) inward extrusion per face: ``depth`` capped at a fraction of the wall under it."""
    normals = mesh.face_normals
    origins = mesh.triangles_center - normals * 1e-7  # start just inside the surface
    locations, rays, _ = mesh.ray.intersects_location(origins, -normals, multiple_hits=False)
    thickness = np.full(len(origins), np.inf)
    thickness[rays] = np.linalg.norm(locations - origins[rays], axis=1)
    return np.clip(thickness_fraction * thickness, MIN_PRISM_DEPTH, depth)


def _face_neighbours(mesh: trimesh.Trimesh) -> list[list[int]]:
    neighbours = [[] for _ in range(len(mesh.faces))]
    for a, b in mesh.face_adjacency:
        neighbours[a].append(int(b))
        neighbours[b].append(int(a))
    return neighbours


def _patch_fits(vertices: np.ndarray, normals: np.ndarray, offsets: np.ndarray, depth: float,
                flatness: float) -> bool:
    """Every vertex lies at most ``flatness`` above and ``depth`` below every face plane."""
    signed = vertices @ normals.T - offsets
    return bool(signed.max() <= flatness and signed.min() >= -depth)


def shell_pieces(mesh: trimesh.Trimesh, depth: float, thickness_fraction: float,
                 flatness: float, max_faces: int) -> list:
    """Convex pieces covering a thin inward shell of the surface.

    Faces are grown into patches (seeded from the largest face, over shared edges) while the
    patch stays within ``flatness`` of convex and curves away by less than its extrusion depth;
    each patch, extruded inward along its vertex normals, is one convex piece. The piece's outer
    side is then the mesh surface to within ``flatness``.
    """
    d_face = wall_depths(mesh, depth, thickness_fraction)
    normals = mesh.face_normals
    offsets = np.einsum("ij,ij->i", normals, mesh.triangles[:, 0])
    neighbours = _face_neighbours(mesh)
    area = mesh.area_faces
    assigned = np.zeros(len(mesh.faces), dtype=bool)
    assigned[area <= MIN_FACE_AREA] = True  # slivers carry no contact
    pieces = []
    for seed in np.argsort(-area, kind="stable"):
        if assigned[seed]:
            continue
        patch, d_patch = [int(seed)], float(d_face[seed])
        assigned[seed] = True
        frontier = list(neighbours[seed])
        while frontier and len(patch) < max_faces:
            g = frontier.pop(0)
            if assigned[g]:
                continue
            trial = patch + [g]
            d_trial = min(d_patch, float(d_face[g]))
            verts = mesh.vertices[np.unique(mesh.faces[trial])]
            if _patch_fits(verts, normals[trial], offsets[trial], d_trial, flatness):
                patch, d_patch = trial, d_trial
                assigned[g] = True
                frontier.extend(n for n in neighbours[g] if not assigned[n])
        pieces.append(_extrude(mesh, patch, d_patch))
    return pieces


def _extrude(mesh: trimesh.Trimesh, patch: list[int], depth: float) -> np.ndarray:
    """The patch's vertices and their copies ``depth`` inward along the patch's vertex normals."""
    faces = mesh.faces[patch]
    ids, inverse = np.unique(faces, return_inverse=True)
    weighted = mesh.face_normals[patch] * mesh.area_faces[patch, None]
    vertex_normals = np.zeros((len(ids), 3))
    np.add.at(vertex_normals, inverse.reshape(faces.shape), weighted[:, None, :])
    vertex_normals /= np.linalg.norm(vertex_normals, axis=1, keepdims=True)
    outer = mesh.vertices[ids]
    return np.concatenate([outer, outer - depth * vertex_normals])


def coacd_pieces(mesh: trimesh.Trimesh, threshold: float) -> list:
    try:
        import coacd
    except ImportError as e:
        raise RuntimeError("collision_shape='coacd' needs the coacd package: pip install coacd") \
            from e
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=threshold, seed=0)
    return [np.asarray(v, dtype=np.float64) for v, _ in parts]


def is_convex(mesh: trimesh.Trimesh) -> bool:
    return float(mesh.volume) >= CONVEX_VOLUME_RATIO * float(mesh.convex_hull.volume)


def decompose(mesh: trimesh.Trimesh, config: SimConfig) -> list:
    if config.collision_shape == "hull" or is_convex(mesh):
        return [np.asarray(mesh.convex_hull.vertices, dtype=np.float64)]
    if config.collision_shape == "shell":
        return shell_pieces(mesh, config.shell_depth, config.shell_thickness_fraction,
                            config.shell_flatness, config.shell_max_faces)
    return coacd_pieces(mesh, config.coacd_threshold)


def collision_pieces(mesh: trimesh.Trimesh, config: SimConfig,
                     use_cache: bool = True) -> CollisionPieces:
    """The object's convex pieces, from the cache when it holds them."""
    path = cache_dir() / f"{cache_key(mesh, config)}.npz" if use_cache else None
    if path is not None and path.exists():
        try:
            with np.load(path) as f:
                pieces = np.split(f["vertices"], np.cumsum(f["counts"])[:-1])
            return CollisionPieces(pieces=pieces, from_cache=True, seconds=0.0, path=path)
        except (OSError, ValueError, KeyError):
            pass  # unreadable cache entry: decompose again and overwrite it
    start = time.perf_counter()
    pieces = decompose(mesh, config)
    seconds = time.perf_counter() - start
    if path is not None:
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez(tmp, vertices=np.concatenate(pieces),
                     counts=np.array([len(p) for p in pieces], dtype=np.int64))
    return CollisionPieces(pieces=pieces, from_cache=False, seconds=seconds, path=path)
