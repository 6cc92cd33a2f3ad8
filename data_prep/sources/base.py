"""What every source yields: a list of object specs, and for each spec a raw object."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


@dataclass(frozen=True)
class ObjectSpec:
    """One object to build; cheap to list and to send to a worker process."""

    object_id: str
    category: str
    source: str  # synthetic | mesh_dir | acronym
    source_path: str  # the file it comes from, or the generator's name for synthetic shapes
    params: dict = field(default_factory=dict, hash=False)  # what the loader needs
    split: str | None = None  # a split forced by the config (held-out scans)
    group: str | None = None  # objects of one group share a split (one shape at two scales);
    # None: the object is a group of its own


@dataclass
class RawObject:
    """A source's object before any check: a mesh in the metric object frame, physics, and
    (for sources that have them) labelled grasps."""

    mesh: trimesh.Trimesh
    friction: float
    mass: float | None = None  # kg; None: volume x density of the checked mesh
    com: np.ndarray | None = None  # (3,) m, object frame; None: the checked mesh's centroid
    T_obj_grasp: np.ndarray | None = None  # (G, 4, 4) grasps with labels from the source
    success: np.ndarray | None = None  # (G,) bool
    label_source: str | None = None  # e.g. flex
