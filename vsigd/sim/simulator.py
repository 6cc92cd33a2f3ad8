"""``GraspSimulator``: the simulated grasp test of many grasps on one object.

    sim = GraspSimulator()                       # validated defaults (SimConfig)
    res = sim.evaluate(mesh, T_obj_grasp, mass=0.013, friction=1.0, workers=2, progress=True)
    res.success, res.reason, res.success_rate, res.to_dict()

Per object: the mesh is checked and its convex pieces come from the disk cache (or are built
once). The grasps are cut into fixed blocks; a worker takes a block, settles on the exact mesh
what needs no physics (initial collision, nothing between the fingers) and simulates the rest
in the worker's pybullet world, built once per object, where every grasp starts from the same
saved state (vsigd.sim.world). Fixed blocks and that state make the verdicts independent of the
number of workers and of the order of the grasps.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import time
from dataclasses import dataclass, field

import numpy as np

from vsigd.geometry.transforms import validate_transforms
from vsigd.sim.collision_shapes import collision_pieces
from vsigd.sim.config import SimConfig
from vsigd.sim.objects import ObjectModel, object_model
from vsigd.sim.precheck import Precheck
from vsigd.sim.world import GraspWorld

# empty: no object surface between the open pads on the exact mesh, so no physics was run;
# slipped: the object was between them and got away while closing; lost_shaking (protocol
# "shake"): shaken out; dropped (protocol "lift"): farther than lift_drop_distance from where
# the hand held it.
REASONS = ("success", "initial_collision", "empty", "slipped", "lost_shaking", "dropped",
           "blew_up")
# the reasons each protocol can give, the keys of SimResult.counts()
PROTOCOL_REASONS = {"shake": tuple(r for r in REASONS if r != "dropped"),
                    "lift": tuple(r for r in REASONS if r != "lost_shaking")}
BLOCK = 32  # grasps a worker takes at a time: small enough to share an object's grasps out


@dataclass
class SimResult:
    success: np.ndarray  # (N,) bool
    reason: np.ndarray  # (N,) str, one of REASONS
    object_motion_closing: np.ndarray  # (N,) rad the object turned in the hand while closing
    object_motion_shaking: np.ndarray  # (N,) rad it turned while shaking (lift: while the grip
    # ramped and the hand lifted and held) (NaN: not held)
    timings: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)

    @property
    def success_rate(self) -> float:
        return float(self.success.mean()) if self.success.size else float("nan")

    def counts(self) -> dict:
        """Grasps per reason, for every reason the config's protocol can give."""
        reasons = PROTOCOL_REASONS.get(self.config.get("protocol", "shake"), REASONS)
        return {r: int((self.reason == r).sum()) for r in reasons}

    def to_dict(self) -> dict:
        return {"grasps": int(self.success.size), "success_rate": self.success_rate,
                "counts": self.counts(), "timings": dict(self.timings),
                "config": dict(self.config)}


# one object per worker process, set up once by _start_worker
_worker: dict = {}


def _start_worker(model: ObjectModel, pieces: list, config: SimConfig) -> None:
    _close_world()
    _worker.clear()
    _worker.update(model=model, pieces=pieces, config=config,
                   precheck=Precheck(model.mesh, config.surface_sample_spacing,
                                     config.penetration_tolerance))


def _world() -> GraspWorld:
    """The worker's world, built on its first simulated grasp (an object whose grasps all
    settle without physics builds none): one per block of 32, each writing and loading the
    object's convex pieces again, slowed the example mug by about a tenth (docs/benchmarks.md,
    "Grasp simulator")."""
    if "world" not in _worker:
        _worker["world"] = GraspWorld(_worker["model"], _worker["pieces"], _worker["config"])
    return _worker["world"]


def _close_world() -> None:
    world = _worker.pop("world", None)
    if world is not None:
        world.close()


def _run_block(grasps: np.ndarray) -> tuple[list, float]:
    """Verdicts (reason, simulated, motion closing, motion shaking) of one block, and the
    block's precheck time."""
    start = time.perf_counter()
    collides, between, reach = _worker["precheck"].run(grasps)
    precheck_s = time.perf_counter() - start
    nan = float("nan")
    verdicts = []
    for T, collide, count, near in zip(grasps, collides, between, reach, strict=True):
        if collide:
            verdicts.append(("initial_collision", False, nan, nan))
        elif count == 0:
            verdicts.append(("empty", False, nan, nan))  # closing on nothing
        else:
            o = _world().safe_run(T, near)
            verdicts.append((o.reason, True, o.object_motion_closing, o.object_motion_shaking))
    return verdicts, precheck_s


class GraspSimulator:
    def __init__(self, config=None):
        self.config = SimConfig.from_any(config)

    def evaluate(self, mesh, grasps, mass: float | None = None, friction: float | None = None,
                 workers: int = 1, progress: bool = False) -> SimResult:
        """Simulate ``grasps`` ((N, 4, 4) T_obj_grasp, metres) on ``mesh`` (object frame).

        ``mass`` (kg) and ``friction`` default to volume x ``config.density`` and
        ``config.friction``. ``workers`` > 1 runs blocks of grasps in that many processes.
        """
        c = self.config
        start = time.perf_counter()
        T = validate_transforms(grasps, "grasps")
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers: expected a positive number of processes, got {workers!r}")
        model = object_model(mesh, mass, friction, c.density, c.friction)
        pieces = collision_pieces(model.mesh, c)
        blocks = [np.arange(i, min(i + BLOCK, len(T))) for i in range(0, len(T), BLOCK)]
        verdicts, precheck_s = [], 0.0
        for block_verdicts, block_precheck_s in self._run_blocks(model, pieces.pieces, T, blocks,
                                                                 workers, progress):
            verdicts.extend(block_verdicts)
            precheck_s += block_precheck_s
        reason = np.array([v[0] for v in verdicts], dtype=str).reshape(len(T))
        total_s = time.perf_counter() - start
        simulated = sum(1 for v in verdicts if v[1])
        timings = {
            "total_s": total_s,
            "precheck_s": precheck_s,  # summed over the workers
            "decomposition_s": pieces.seconds,
            "decomposition_cached": pieces.from_cache,
            "collision_pieces": len(pieces.pieces),
            "simulated_grasps": simulated,
            "grasps_per_s": len(T) / total_s if total_s > 0 else float("nan"),
            "workers": workers,
        }
        return SimResult(success=reason == "success", reason=reason,
                         object_motion_closing=np.array([v[2] for v in verdicts], dtype=float),
                         object_motion_shaking=np.array([v[3] for v in verdicts], dtype=float),
                         timings=timings, config=c.to_dict())

    def _run_blocks(self, model, pieces, T, blocks, workers, progress):
        """Yield each block's (verdicts, precheck seconds), in block order."""
        from tqdm.auto import tqdm

        bar = tqdm(total=len(T), unit="grasp", desc="simulating", disable=not progress)
        try:
            if workers == 1 or len(blocks) <= 1:
                _start_worker(model, pieces, self.config)
                try:
                    for idx in blocks:
                        out = _run_block(T[idx])
                        bar.update(len(idx))
                        yield out
                finally:
                    _close_world()  # the pool's workers close theirs as they exit
                return
            # fork where there is one: workers start in milliseconds and calling scripts need
            # no ``if __name__ == "__main__"`` guard
            methods = multiprocessing.get_all_start_methods()
            context = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
            with concurrent.futures.ProcessPoolExecutor(
                    min(workers, len(blocks)), mp_context=context, initializer=_start_worker,
                    initargs=(model, pieces, self.config)) as pool:
                futures = [pool.submit(_run_block, T[idx]) for idx in blocks]
                for idx, future in zip(blocks, futures, strict=True):
                    out = future.result()
                    bar.update(len(idx))
                    yield out
        finally:
            bar.close()
