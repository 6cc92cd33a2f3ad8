"""Speed of the grasp simulator: decomposition of a synthetic mesh, grasps/s for 1 and N workers.

    .venv/bin/python benchmarks/bench_simulator.py            # ACRONYM examples from ../shared
    .venv/bin/python benchmarks/bench_simulator.py --grasps 200 --workers 2
    .venv/bin/python benchmarks/bench_simulator.py sim.motion_substeps=2   # a setting's cost

Prints, per ACRONYM example object, the simulated grasps per second with one worker and with
``--workers`` (default: all cores), counting the whole ``evaluate`` call (prechecks, physics,
process start-up), and the time to build the convex pieces of a ~2000-face synthetic cup (a
fresh cache, so it really decomposes).
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from vsigd.command_line import dotlist
from vsigd.sim import GraspSimulator, SimConfig
from vsigd.sim.collision_shapes import collision_pieces
from vsigd.sim.inputs import load_mesh, read_grasps

ACRONYM = Path(__file__).resolve().parents[2] / "shared" / "data" / "acronym"


def synthetic_cup(faces: int = 2000) -> trimesh.Trimesh:
    """A 9 cm cup with 3 mm walls: a cylinder minus a smaller one, about ``faces`` triangles."""
    sections = max(16, faces // 8)
    outer = trimesh.creation.cylinder(radius=0.04, height=0.09, sections=sections)
    inner = trimesh.creation.cylinder(radius=0.037, height=0.09, sections=sections)
    inner.apply_translation([0, 0, 0.003])
    return outer.difference(inner, engine="manifold")


def bench_decomposition(config: SimConfig) -> None:
    cup = synthetic_cup()
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["VSIGD_CACHE_DIR"] = tmp
        start = time.perf_counter()
        first = collision_pieces(cup, config)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        second = collision_pieces(cup, config)
        warm = time.perf_counter() - start
    assert not first.from_cache and second.from_cache
    print(f"decomposition ({config.collision_shape}) of a {len(cup.faces)}-face synthetic cup: "
          f"{cold:.3f} s -> {len(first.pieces)} pieces; from the cache: {warm:.3f} s")


def bench_object(path: Path, n: int, workers: int, config: SimConfig) -> None:
    grasps = read_grasps(path)
    mesh = load_mesh(ACRONYM / grasps.mesh_file, grasps.scale)
    index = np.sort(np.random.default_rng(0).choice(len(grasps.transforms), n, replace=False))
    sim = GraspSimulator(config)
    sim.evaluate(mesh, grasps.transforms[index[:1]], mass=grasps.mass)  # fill the cache
    for w in sorted({1, workers}):
        res = sim.evaluate(mesh, grasps.transforms[index], mass=grasps.mass,
                           friction=grasps.friction, workers=w)
        t = res.timings
        simulated = t["simulated_grasps"]
        print(f"{path.name.split('_')[0]:6s} {n} grasps ({simulated} through the physics), "
              f"{w} worker(s): {t['total_s']:6.1f} s -> {n / t['total_s']:5.1f} grasps/s, "
              f"{n / t['total_s'] / w:5.1f} per core")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--grasps", type=int, default=400, help="grasps per object (default 400)")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("overrides", nargs="*", metavar="sim.KEY=VALUE",
                   help="SimConfig settings over the defaults, e.g. sim.motion_substeps=2")
    args = p.parse_args()
    changes = dotlist(args.overrides)
    bad = [k for k in changes if not k.startswith("sim.")]
    if bad:
        p.error(f"{bad}: the simulator's settings are sim.NAME=VALUE")
    config = SimConfig.from_any({k[len("sim."):]: v for k, v in changes.items()})
    if changes:
        print("settings over the defaults:", " ".join(args.overrides))
    print(f"{time.strftime('%Y-%m-%d')}  {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}")
    bench_decomposition(config)
    if not (ACRONYM / "grasps").is_dir():
        print(f"ACRONYM examples not found at {ACRONYM}: skipping the grasp throughput")
        return
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["VSIGD_CACHE_DIR"] = tmp
        for path in sorted((ACRONYM / "grasps").glob("*.h5")):
            bench_object(path, args.grasps, args.workers, config)


if __name__ == "__main__":
    main()
