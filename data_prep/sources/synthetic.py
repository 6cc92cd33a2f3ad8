"""The embedded synthetic source: procedural object families a Panda hand can grasp.

Each family draws its sizes from the object's own seeded RNG and returns a watertight metric
mesh, z up, standing on z = 0. Sizes keep every object 4-20 cm overall with a part narrower than
7 cm (the hand opens 8 cm): a side of a box, a cylinder's diameter, a bottle's neck, a mug's or a
bowl's wall, a torus's tube, a hammer's handle. Booleans go through manifold3d.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import trimesh

from data_prep.sources.base import ObjectSpec, RawObject
from vsigd.data.seeding import rng_for

SECTIONS = 48  # facets around an axis: ~0.2% radius error, meshes of a few thousand faces


def _revolve(profile) -> trimesh.Trimesh:
    """A solid of revolution about z from an (r, z) outline that starts and ends on the axis."""
    return trimesh.creation.revolve(np.asarray(profile, dtype=float), sections=SECTIONS)


def _union(meshes) -> trimesh.Trimesh:
    return trimesh.boolean.union(meshes, engine="manifold")


def box(rng) -> trimesh.Trimesh:
    thin = rng.uniform(0.02, 0.065)  # the side the hand closes across
    extents = rng.permutation([thin, rng.uniform(0.04, 0.16), rng.uniform(0.04, 0.20)])
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation([0, 0, extents[2] / 2])
    return mesh


def cylinder(rng) -> trimesh.Trimesh:
    r, h = rng.uniform(0.015, 0.034), rng.uniform(0.04, 0.20)
    return _revolve([[0, 0], [r, 0], [r, h], [0, h]])


def capsule(rng) -> trimesh.Trimesh:
    r, h = rng.uniform(0.012, 0.032), rng.uniform(0.02, 0.14)  # h: between the two centres
    mesh = trimesh.creation.capsule(height=h, radius=r, count=[SECTIONS, SECTIONS // 2])
    mesh.apply_translation([0, 0, -mesh.bounds[0, 2]])
    return mesh


def sphere(rng) -> trimesh.Trimesh:
    r = rng.uniform(0.02, 0.034)
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=r)
    mesh.apply_translation([0, 0, r])
    return mesh


def bottle(rng) -> trimesh.Trimesh:
    body_r, body_h = rng.uniform(0.025, 0.045), rng.uniform(0.08, 0.16)
    neck_r, neck_h = rng.uniform(0.009, 0.018), rng.uniform(0.02, 0.05)
    shoulder = rng.uniform(0.015, 0.04)
    top = body_h + shoulder + neck_h
    return _revolve([[0, 0], [body_r, 0], [body_r, body_h], [neck_r, body_h + shoulder],
                     [neck_r, top], [0, top]])


def mug(rng) -> trimesh.Trimesh:
    r, h = rng.uniform(0.03, 0.045), rng.uniform(0.07, 0.12)
    wall, base = rng.uniform(0.004, 0.008), rng.uniform(0.006, 0.012)
    cup = _revolve([[0, 0], [r, 0], [r, h], [r - wall, h], [r - wall, base], [0, base]])
    ring_r, tube_r = rng.uniform(0.022, 0.035), rng.uniform(0.005, 0.009)
    ring_r = min(ring_r, 0.45 * h)  # the handle stays between the base and the rim
    ring = trimesh.creation.torus(ring_r, tube_r, major_sections=SECTIONS, minor_sections=16)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    ring.apply_translation([r, 0, h / 2])
    # keep the half ring outside the cup (x >= r - wall / 2), so nothing pokes into the cavity
    outside = trimesh.creation.box(extents=[2 * ring_r + 2 * tube_r, 4 * tube_r, 4 * ring_r])
    outside.apply_translation([r - wall / 2 + ring_r + tube_r, 0, h / 2])
    handle = trimesh.boolean.intersection([ring, outside], engine="manifold")
    return _union([cup, handle])


def bowl(rng) -> trimesh.Trimesh:
    R, wall = rng.uniform(0.05, 0.09), rng.uniform(0.004, 0.008)  # R: outer sphere radius
    rim, foot = np.deg2rad(rng.uniform(60, 85)), np.deg2rad(rng.uniform(15, 30))
    angles = np.linspace(foot, rim, 16)
    outer = np.stack([R * np.sin(angles), R * (1 - np.cos(angles))], 1)
    Ri = R - wall
    inner = np.stack([Ri * np.sin(angles), R - Ri * np.cos(angles)], 1)[::-1]
    z0 = outer[0, 1]  # the flat foot at the bottom of the outer arc
    profile = np.concatenate([[[0, z0]], outer, inner, [[0, R - Ri * np.cos(foot)]]])
    mesh = _revolve(profile)
    mesh.apply_translation([0, 0, -z0])
    return mesh


def torus(rng) -> trimesh.Trimesh:
    major, minor = rng.uniform(0.03, 0.07), rng.uniform(0.008, 0.02)
    mesh = trimesh.creation.torus(major, minor, major_sections=SECTIONS, minor_sections=24)
    mesh.apply_translation([0, 0, minor])
    return mesh


def hammer(rng) -> trimesh.Trimesh:
    handle_r, length = rng.uniform(0.01, 0.016), rng.uniform(0.12, 0.20)
    head = rng.uniform([0.08, 0.02, 0.02], [0.12, 0.035, 0.035])  # x long, y and z thin
    handle = _revolve([[0, 0], [handle_r, 0], [handle_r, length], [0, length]])
    block = trimesh.creation.box(extents=head)
    block.apply_translation([0, 0, length - head[2] / 2 + 0.005])  # overlaps the handle top
    return _union([handle, block])


FAMILIES: dict[str, Callable[[np.random.Generator], trimesh.Trimesh]] = {
    "box": box, "cylinder": cylinder, "capsule": capsule, "sphere": sphere, "bottle": bottle,
    "mug": mug, "bowl": bowl, "torus": torus, "hammer": hammer,
}


def list_objects(cfg) -> list[ObjectSpec]:
    specs = []
    for family in cfg.source.families:
        for i in range(cfg.source.objects_per_family):
            specs.append(ObjectSpec(object_id=f"{family}_{i:03d}", category=family,
                                    source="synthetic", source_path=f"synthetic:{family}/{i}",
                                    params={"family": family, "index": i}))
    return specs


def make_shape(family: str, index: int, seed: int) -> trimesh.Trimesh:
    """The shape of synthetic object ``index`` of ``family`` under the build ``seed``."""
    return FAMILIES[family](rng_for(seed, "synthetic", family, index))


def load(spec: ObjectSpec, cfg) -> RawObject:
    mesh = make_shape(spec.params["family"], spec.params["index"], cfg.seed)
    return RawObject(mesh=mesh, friction=cfg.source.friction)
