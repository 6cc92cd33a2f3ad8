"""Reading ACRONYM (NVlabs) and mesh files: one reader for the data pipeline
(data_prep.sources) and the simulator's inputs (vsigd.sim.inputs), so the simulator tests the
very mesh the training data was built from.

An ACRONYM grasp file ``grasps/<Category>_<id>_<scale>.h5`` holds the grasps, their FleX labels
and the object's mesh file (``meshes/<Category>/<id>.obj`` under the ACRONYM root, in file
units), scale and physics. Errors are FileNotFoundError or ValueError whose message starts with
the file's path.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

FLEX_LABELS = "grasps/qualities/flex/object_in_gripper"


@dataclass
class AcronymGrasps:
    """One grasp file's contents; a field the file lacks is None."""

    transforms: np.ndarray  # (N, 4, 4) T_obj_grasp, metres, as stored (not validated)
    labels: np.ndarray | None  # (N,) bool FleX verdicts
    mesh_file: str | None  # object/file, relative to the ACRONYM root
    scale: float | None  # object/scale: file units -> metres
    mass: float | None  # kg
    friction: float | None
    com: np.ndarray | None  # (3,) centre of mass, metres


def require_file(path) -> Path:
    """``path`` as a Path, or FileNotFoundError / ValueError when it is no readable file."""
    path = Path(path).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    if not path.is_file():
        raise ValueError(f"{path}: not a file")
    return path


def read_grasp_file(path) -> AcronymGrasps:
    """The grasps, labels, mesh file, scale and physics of an ACRONYM .h5 file."""
    import h5py

    path = require_file(path)
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise ValueError(f"{path}: not a readable HDF5 file ({e})") from e
    with f:
        if "grasps/transforms" not in f:
            raise ValueError(f"{path}: no 'grasps/transforms' dataset (an ACRONYM grasp file "
                             f"has one)")

        def read(key, convert):
            if key not in f:
                return None
            try:
                return convert(f[key][()])
            except Exception as e:  # h5py raises OSError, KeyError, ... on damaged data
                raise ValueError(f"{path}: cannot read {key!r} ({e})") from e

        return AcronymGrasps(
            transforms=read("grasps/transforms", lambda v: np.asarray(v, dtype=np.float64)),
            labels=read(FLEX_LABELS, lambda v: np.asarray(v).reshape(-1).astype(bool)),
            mesh_file=read("object/file", lambda v: v.decode() if isinstance(v, bytes)
                           else str(v)),
            scale=read("object/scale", float), mass=read("object/mass", float),
            friction=read("object/friction", float),
            com=read("object/com", lambda v: np.asarray(v, dtype=np.float64)))


def load_mesh(path, scale: float = 1.0) -> trimesh.Trimesh:
    """A mesh file as one trimesh.Trimesh, times ``scale`` (file units -> metres).

    Read unprocessed (``process=False``): the vertices and faces as stored. The data pipeline
    checks and repairs meshes itself (data_prep.mesh) and builds the training data from them;
    trimesh's processing (merging vertices, dropping degenerate faces) would let the simulator
    see another mesh than the one the data was built from.
    """
    path = require_file(path)
    if not np.isfinite(scale) or scale <= 0:
        raise ValueError(f"{path}: the scale must be a positive number, got {scale}")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types on a corrupt file
        raise ValueError(f"{path}: cannot be read as a mesh ({type(e).__name__}: {e})") from e
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{path}: holds no triangles")
    if scale != 1.0:
        mesh.apply_scale(scale)
    return mesh
