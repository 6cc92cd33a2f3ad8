"""Reading the simulator's inputs: meshes and grasp files (ACRONYM .h5, .npy, .npz).

Every reader raises FileNotFoundError or ValueError with a message that names the file and
what is wrong with it, so the CLI can print it without a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# one reader of ACRONYM and mesh files for the simulator and the data pipeline: the simulator
# tests the very mesh the training data was built from
from vsigd.data.acronym import (  # noqa: F401  (load_mesh, FLEX_LABELS: this module's API)
    FLEX_LABELS,
    load_mesh,
    read_grasp_file,
    require_file,
)


@dataclass
class GraspFile:
    transforms: np.ndarray  # (N, 4, 4) T_obj_grasp, metres
    labels: np.ndarray | None  # (N,) bool reference verdicts (ACRONYM's FleX), if the file has them
    mesh_file: str | None = None  # ACRONYM: object/file, relative to the mesh root
    scale: float | None = None  # ACRONYM: object/scale, file units -> metres
    mass: float | None = None  # kg
    friction: float | None = None


def _read_h5(path) -> GraspFile:
    g = read_grasp_file(path)
    return GraspFile(g.transforms, g.labels, g.mesh_file, g.scale, g.mass, g.friction)


def read_grasps(path) -> GraspFile:
    """Grasps from an ACRONYM .h5, a .npy (N, 4, 4) array or a .npz holding ``grasps``."""
    path = require_file(path)
    suffix = path.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        return _read_h5(path)
    if suffix in (".npy", ".npz"):
        try:
            data = np.load(path, allow_pickle=False)
        except Exception as e:
            raise ValueError(f"{path}: not a readable numpy file ({e})") from e
        if suffix == ".npz":
            with data:
                if "grasps" not in data.files:
                    raise ValueError(f"{path}: no 'grasps' array (it holds {data.files})")
                arr = data["grasps"]
                labels = data["labels"].astype(bool) if "labels" in data.files else None
        else:
            arr, labels = data, None
        return GraspFile(np.asarray(arr, dtype=np.float64), labels)
    raise ValueError(f"{path}: unknown grasp file type {suffix!r}; use an ACRONYM .h5, a .npy "
                     f"(N, 4, 4) or a .npz with a 'grasps' array")
