"""The build config: a structured schema, so a typo in a YAML key or an override is an error.

``load_config(path, overrides)`` merges ``configs/data/<name>.yaml`` and ``key=value`` overrides
onto the dataclass defaults below and checks the values. Every default carries its reason.
``${pybullet_data:}`` in a path resolves to the folder of the pybullet_data package.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError, OmegaConfBaseException

SYNTHETIC_FAMILIES = (
    "box", "cylinder", "capsule", "sphere", "bottle", "mug", "bowl", "torus", "hammer",
)
SOURCE_KINDS = ("synthetic", "acronym")
SPLITS = ("train", "val", "test")


class ConfigError(ValueError):
    """A config file or override that cannot be used; the message names the key and the fix."""


def _pybullet_data_path() -> str:
    import pybullet_data

    return pybullet_data.getDataPath()


if not OmegaConf.has_resolver("pybullet_data"):
    try:  # omegaconf >= 2.4
        OmegaConf.register_resolver("pybullet_data", _pybullet_data_path, replace=True)
    except TypeError:  # omegaconf 2.3
        OmegaConf.register_new_resolver("pybullet_data", _pybullet_data_path)


@dataclass
class MeshDirConfig:
    """A folder of meshes (scans, random objects) added to the synthetic source."""

    path: str = MISSING
    pattern: str = "*.obj"  # glob below `path`
    category: str | None = None  # None: each file's stem is its category (e.g. bunny)
    limit: int | None = None  # first N files in sorted order (after `skip`)
    skip: int = 0  # leave out the first N files: those another dataset builds from
    scale: float | None = None  # multiply file units into metres ...
    size: float | None = None  # ... or rescale so the largest extent is this many metres
    split: str | None = None  # force a split (e.g. test for held-out scans)


@dataclass
class SourceConfig:
    kind: str = "synthetic"  # synthetic | acronym
    root: str | None = None  # acronym: folder with grasps/*.h5 and meshes/<Category>/<id>.obj
    categories: list[str] = field(default_factory=list)  # acronym: keep these (empty: all)
    limit: int | None = None  # keep the first N objects (sorted by id)
    families: list[str] = field(default_factory=lambda: list(SYNTHETIC_FAMILIES))
    objects_per_family: int = 8
    mesh_dirs: list[MeshDirConfig] = field(default_factory=list)
    density: float = 150.0  # kg/m^3: ACRONYM gives every object this density
    friction: float = 1.0  # ACRONYM's friction for every object


@dataclass
class MeshConfig:
    min_volume: float = 1e-6  # m^3 (1 cm^3): smaller "solids" are degenerate for a Panda grasp
    fill_holes: bool = True  # closing a few missing triangles is safe; more is refused


@dataclass
class SdfConfig:
    # DeepSDF's recipe (Park et al. 2019): most samples near the surface at two noise levels,
    # plus some uniform ones; its noise variances 0.0025 and 0.00025 give these std-devs
    # (normalised units). Uniform samples get a larger share (20% vs 9%) because the triplane
    # decoder is queried all over the cube.
    near_coarse: int = 40_000
    near_fine: int = 40_000
    uniform: int = 20_000
    coarse_sigma: float = 0.05
    fine_sigma: float = 0.0158
    # mesh-to-sdf: distance to the nearest of this many surface samples; the denser they are, the
    # closer the nearest sample is to the exact nearest point (tests/test_data_prep_geometry.py
    # bounds the error on a sphere at 100k); the time per object: docs/benchmarks.md.
    surface_samples: int = 250_000
    normal_votes: int = 11  # mesh-to-sdf's default: sign by majority of the 11 nearest normals
    sign_tolerance: float = 0.001  # m: samples this close to the surface are not sign-checked
    max_sign_disagreement: float = 0.01  # fail the object above this (the 99% check)


@dataclass
class PointCloudConfig:
    full_points: int = 8192  # >= 4096 (contract); 4x the largest subset, ~2 mm apart on a mug
    sparse_sizes: list[int] = field(default_factory=lambda: [128, 256, 512, 1024, 2048])


@dataclass
class ViewConfig:
    count: int = 8  # the contract's minimum number of rendered views
    points: int = 1024  # each view resampled to this many points
    # pixels: chosen so that a view of a hand-sized object usually holds more hits than the
    # ``points`` kept, and is rarely padded with repeats (``visible_counts`` in the shards)
    width: int = 200
    height: int = 150
    fov_deg: float = 45.0  # vertical field of view, a typical depth camera
    # camera distance in bounding radii; 1 / sin(fov / 2) = 2.6 keeps the object in the frame
    distance: list[float] = field(default_factory=lambda: [2.8, 4.0])
    look_at_jitter: float = 0.1  # aim point moved by up to this many radii from the centre
    # depth-sensor noise of the stored views (vsigd.data.depth_noise: 1 = a RealSense D435, 2
    # twice as noisy); 0 keeps the clean ray-cast views, which training can make noisy on the
    # fly instead (GraspDataModule's view_noise), a fresh draw each epoch
    noise: float = 0.0


@dataclass
class GraspConfig:
    num_candidates: int = 1000  # collision-free candidates simulated per object (task minimum)
    # 0: a shapes-only build, no grasps sampled or simulated (extra data for the shape model,
    # vsigd's ShapeDataModule extra_train_roots; the grasp stages refuse it by name)
    max_attempts: int = 50  # stop after this many x num_candidates contacts (mugs need ~30)
    max_width: float = 0.076  # m: the Panda opens 0.08 m; 2 mm a side for the pads to close
    min_width: float = 0.002  # m: thinner "contacts" are ray self-hits
    # friction-cone half-angle for mu = 1 (ACRONYM's friction): a second contact whose normal is
    # farther off the closing axis cannot be held by friction alone
    max_contact_angle_deg: float = 45.0
    # m, along the approach axis: the contacts' midpoint sits this far from the pinch centre
    # (negative: deeper into the hand); the pads span 5.4 cm, this keeps contacts on them
    depth_range: list[float] = field(default_factory=lambda: [-0.025, 0.005])
    min_successes: int = 1  # an object with fewer successful grasps fails


@dataclass
class SplitConfig:
    val: float = 0.1  # fractions of objects, drawn with the seed
    test: float = 0.1
    holdout_categories: list[str] = field(default_factory=list)  # whole categories into test


@dataclass
class ShardConfig:
    objects_per_shard: int = 16  # ~50 MB shards at the defaults; a killed build redoes < 1 shard


@dataclass
class BuildConfig:
    seed: int = 0
    source: SourceConfig = field(default_factory=SourceConfig)
    mesh: MeshConfig = field(default_factory=MeshConfig)
    sdf: SdfConfig = field(default_factory=SdfConfig)
    pointcloud: PointCloudConfig = field(default_factory=PointCloudConfig)
    views: ViewConfig = field(default_factory=ViewConfig)
    grasps: GraspConfig = field(default_factory=GraspConfig)
    splits: SplitConfig = field(default_factory=SplitConfig)
    shards: ShardConfig = field(default_factory=ShardConfig)


def load_config(path: str | Path | None = None, overrides: list[str] | None = None) -> DictConfig:
    """Defaults <- YAML file <- ``key=value`` overrides, checked; returns a read-only config."""
    cfg = OmegaConf.structured(BuildConfig)
    where = "default"
    try:
        if path is not None:
            path, where = Path(path), str(path)
            if not path.is_file():
                raise ConfigError(f"config file {path} not found (see configs/data/)")
            cfg = OmegaConf.merge(cfg, OmegaConf.load(path))
        if overrides:
            where = "the command-line overrides"
            bad = [o for o in overrides if "=" not in o]
            if bad:
                raise ConfigError(f"override {bad[0]!r} is not key=value (e.g. source.limit=10)")
            cfg = OmegaConf.merge(cfg, OmegaConf.from_dotlist(list(overrides)))
        where = "resolving interpolations"
        OmegaConf.resolve(cfg)
    except OmegaConfBaseException as e:
        key = getattr(e, "full_key", None) or getattr(e, "key", None)
        hint = (" (not a known key: check its spelling against data_prep/config.py)"
                if isinstance(e, ConfigKeyError) else "")
        raise ConfigError(f"config key {key!r} in {where}: {str(e).splitlines()[0]}"
                          f"{hint}") from None
    check_config(cfg)
    OmegaConf.set_readonly(cfg, True)
    return cfg


def check_config(cfg) -> None:
    """Value checks the schema's types cannot express; each error names the key."""

    def need(ok: bool, key: str, msg: str):
        if not ok:
            raise ConfigError(f"config key {key!r}: {msg}")

    s = cfg.source
    need(s.kind in SOURCE_KINDS, "source.kind", f"{s.kind!r} is not one of {SOURCE_KINDS}")
    if s.kind == "acronym":
        need(s.root is not None, "source.root", "the acronym source needs its root folder "
             "(source.root=/path/to/acronym with grasps/ and meshes/)")
    unknown = sorted(set(s.families) - set(SYNTHETIC_FAMILIES))
    need(not unknown, "source.families", f"unknown families {unknown}; known: "
         f"{list(SYNTHETIC_FAMILIES)}")
    need(s.objects_per_family >= 0, "source.objects_per_family", "must be >= 0")
    need(s.limit is None or s.limit > 0, "source.limit", "must be a positive count or null")
    for i, d in enumerate(s.mesh_dirs):
        key = f"source.mesh_dirs[{i}]"
        need((d.scale is None) != (d.size is None), key, "give exactly one of scale (file "
             "units to metres) or size (largest extent in metres)")
        need(d.split is None or d.split in SPLITS, f"{key}.split", f"must be one of {SPLITS}")
        need(d.skip >= 0, f"{key}.skip", "must be >= 0")
    need(cfg.pointcloud.full_points >= 4096, "pointcloud.full_points", "must be >= 4096")
    need(all(0 < n <= cfg.pointcloud.full_points for n in cfg.pointcloud.sparse_sizes),
         "pointcloud.sparse_sizes", "each size must be in (0, pointcloud.full_points]")
    need(cfg.views.count >= 8, "views.count", "must be >= 8 (the data format's minimum)")
    need(cfg.views.points >= 1, "views.points", "must be >= 1")
    need(math.isfinite(cfg.views.noise) and cfg.views.noise >= 0, "views.noise",
         f"must be a noise level >= 0 (0: clean views, 1: a depth sensor, 2: twice as noisy), "
         f"got {cfg.views.noise}")
    need(len(cfg.views.distance) == 2 and 0 < cfg.views.distance[0] <= cfg.views.distance[1],
         "views.distance", "must be [near, far] in bounding radii with 0 < near <= far")
    g = cfg.grasps
    need(0 < g.min_width < g.max_width <= 0.08, "grasps.max_width",
         "need 0 < min_width < max_width <= 0.08 m (the Panda's opening)")
    need(len(g.depth_range) == 2 and g.depth_range[0] <= g.depth_range[1], "grasps.depth_range",
         "must be [low, high] in metres")
    need(g.num_candidates >= 0, "grasps.num_candidates", "must be >= 0 (0: a shapes-only build)")
    sp = cfg.splits
    need(0 <= sp.val and 0 <= sp.test and sp.val + sp.test < 1, "splits",
         "val and test are fractions with val + test < 1")
    need(cfg.shards.objects_per_shard >= 1, "shards.objects_per_shard", "must be >= 1")
    for key in ("near_coarse", "near_fine", "uniform", "surface_samples"):
        need(cfg.sdf[key] >= 0, f"sdf.{key}", "must be >= 0")


def to_container(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=True)


def fingerprint(cfg) -> str:
    """A short hash of the resolved config: shards built under another config are not reused."""
    doc = to_container(cfg)
    if not doc.get("views", {}).get("noise"):  # clean views hash as builds without the key do
        doc.get("views", {}).pop("noise", None)
    text = json.dumps(doc, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
