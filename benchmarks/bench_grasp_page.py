"""Size and write time of the 3D grasp page (vsigd.plots.grasp_page) for one scene: 100 grasps,
3000 cloud points and an annulus mesh, with plotly.js inline and with a shared script.

    .venv/bin/python benchmarks/bench_grasp_page.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from vsigd.plots.grasp_page import write_grasp_page
from vsigd.plots.grasp_scene import GraspScene


def scene() -> GraspScene:
    rng = np.random.default_rng(0)
    mesh = trimesh.creation.annulus(0.03, 0.04, 0.1, sections=64)
    grasps = np.tile(np.eye(4), (100, 1, 1))
    grasps[:, :3, 3] = rng.normal(0, 0.05, (100, 3))
    return GraspScene(mesh.sample(3000), grasps, scores=np.linspace(0, 1, 100), mesh=mesh)


def main():
    with tempfile.TemporaryDirectory() as tmp:
        for shared in (False, True):
            start = time.perf_counter()
            path = write_grasp_page(Path(tmp) / f"page_{shared}.html", scene(),
                                    shared_script=shared)
            seconds = time.perf_counter() - start
            line = (f"{'shared script' if shared else 'plotly.js inline'}: "
                    f"{path.stat().st_size / 1024:.0f} kB in {seconds:.2f} s")
            if shared:
                script = (Path(tmp) / "plotly.min.js").stat().st_size / 1024
                line += f" (+ plotly.min.js {script:.0f} kB once per folder)"
            print(line)


if __name__ == "__main__":
    main()
