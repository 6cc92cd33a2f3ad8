"""One object, start to end: source -> checked mesh -> clouds -> grasps and labels -> SDF ->
views -> view masks. Returns the arrays of its shard group (docs/data_format.md) and timings.

Every stage draws from its own RNG seeded by (build seed, object id, stage), so an object comes
out the same whichever worker, slice or order builds it.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from data_prep import grasps, labels, pointclouds, sdf, views
from data_prep.errors import ObjectError
from data_prep.mesh import prepare_mesh
from data_prep.sources import ObjectSpec, load_object
from vsigd.data.seeding import rng_for, seed_for
from vsigd.geometry.normalization import RADIUS_MARGIN, Normalization

# the label source of a shapes-only build (grasps.num_candidates = 0): its objects hold no grasps
SHAPES_ONLY = "none (shapes only)"
STAGES = ("mesh", "clouds", "grasps", "simulation", "sdf", "views", "masks")


@dataclass
class ObjectData:
    spec: ObjectSpec
    arrays: dict[str, np.ndarray]  # dataset path inside /objects/<id>/ -> array
    label_source: str
    counts: dict[str, int]
    seconds: dict[str, float] = field(default_factory=dict)
    notes: dict = field(default_factory=dict)  # candidate and simulation statistics


class StageTimer:
    def __init__(self):
        self.seconds = {}

    @contextmanager
    def stage(self, name: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start


def build_object(spec: ObjectSpec, cfg, timer: StageTimer | None = None) -> ObjectData:
    """All datasets of one object, or ObjectError with the reason it cannot be used."""
    timer = timer or StageTimer()
    oid, seed = spec.object_id, cfg.seed
    with timer.stage("mesh"):
        raw = load_object(spec, cfg)
        mesh = prepare_mesh(raw.mesh, cfg.mesh.min_volume, cfg.mesh.fill_holes,
                            name=f"mesh of {oid} ({spec.source_path})")
        norm = Normalization.fit(mesh.vertices)
        mass = raw.mass if raw.mass is not None else float(mesh.volume) * cfg.source.density
        com = raw.com if raw.com is not None else np.asarray(mesh.center_mass)
    with timer.stage("clouds"):
        full, normals = pointclouds.sample_surface(mesh, cfg.pointcloud.full_points,
                                                   seed=rng_for(seed, oid, "full"))
        sparse = pointclouds.sparse_subsets(len(full), cfg.pointcloud.sparse_sizes,
                                            seed=rng_for(seed, oid, "sparse"))
    notes = {}
    shapes_only = cfg.grasps.num_candidates == 0
    if shapes_only:  # extra data for the shape model: no grasps, none required
        T, success, label_source = np.zeros((0, 4, 4)), np.zeros(0, bool), SHAPES_ONLY
    elif raw.T_obj_grasp is not None:
        T, success, label_source = raw.T_obj_grasp, raw.success, raw.label_source
    else:
        with timer.stage("grasps"):
            T, notes["candidates"] = grasps.sample_candidates(mesh, full, cfg.grasps,
                                                              rng_for(seed, oid, "grasps"))
        if len(T) == 0:
            raise ObjectError(f"no collision-free antipodal grasp among "
                              f"{notes['candidates']['contacts']} sampled contacts (no part "
                              f"narrower than grasps.max_width = {cfg.grasps.max_width} m?)")
        with timer.stage("simulation"):
            success, notes["failure_reasons"] = labels.simulate(mesh, T, mass=mass,
                                                                friction=raw.friction)
        label_source = labels.LABEL_SOURCE
    if not shapes_only and int(success.sum()) < cfg.grasps.min_successes:
        raise ObjectError(f"{int(success.sum())} successful grasps of {len(T)} (fewer than "
                          f"grasps.min_successes = {cfg.grasps.min_successes})")
    with timer.stage("sdf"):
        mesh_norm = mesh.copy()
        mesh_norm.apply_transform(norm.T_norm_obj)
        samples = sdf.sample_sdf(mesh_norm, cfg.sdf, seed=seed_for(seed, oid, "sdf"),
                                 scale=norm.scale)
    notes["sdf_sign_disagreement"] = samples.sign_disagreement
    with timer.stage("views"):
        rendered = views.render_views(mesh, norm.center, norm.scale / RADIUS_MARGIN, cfg.views,
                                      rng_for(seed, oid, "views"),
                                      noise_rng=rng_for(seed, oid, "view_noise"))
    with timer.stage("masks"):
        masks = grasps.view_masks(rendered.points, T)

    arrays = {
        "mesh/vertices": mesh.vertices.astype(np.float32),
        "mesh/faces": mesh.faces.astype(np.int32),
        "physics/mass": np.float64(mass),
        "physics/friction": np.float64(raw.friction),
        "physics/com": np.asarray(com, dtype=np.float64),
        "normalization/center": np.asarray(norm.center, dtype=np.float64),
        "normalization/scale": np.float64(norm.scale),
        "sdf/points": samples.points,
        "sdf/values": samples.values,
        "sdf/kind": samples.kind,
        "pointcloud/full/points": full.astype(np.float32),
        "pointcloud/full/normals": normals.astype(np.float32),
        **{f"pointcloud/sparse/{n}": idx for n, idx in sparse.items()},
        "pointcloud/partial/points": rendered.points,
        "pointcloud/partial/camera_poses": rendered.T_obj_cam.astype(np.float64),
        "pointcloud/partial/visible_counts": rendered.visible_counts,
        "grasps/transforms": T.astype(np.float32),
        "grasps/success": success.astype(np.uint8),
        "grasps/view_mask": masks,
    }
    counts = {"grasps": len(T), "successes": int(success.sum()), "views": len(rendered.points),
              "sdf_samples": len(samples.points), "surface_points": len(full)}
    return ObjectData(spec=spec, arrays=arrays, label_source=label_source, counts=counts,
                      seconds=timer.seconds, notes=notes)
