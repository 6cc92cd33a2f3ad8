"""Grasp files of ``python -m vsigd grasp`` (``.npz``): reading and checking them, their 3D
page and picture (``python -m vsigd view`` and ``grasp --view/--render`` write both)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

# arrays of a grasp file with one entry per grasp
PER_GRASP = ("energies", "success", "reason", "object_ids")


def load_grasp_file(path) -> dict:
    """The arrays of a grasp file, checked: ``grasps`` (N, 4, 4) and each of ``PER_GRASP``
    present with N entries; ``points`` when it holds them."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"grasp file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as e:
        raise ValueError(f"grasp file {path} could not be read as .npz: {e}") from e
    if "grasps" not in arrays:
        raise ValueError(f"{path} holds no 'grasps' array (it has: {', '.join(arrays) or 'none'});"
                         " view files written by python -m vsigd grasp")
    grasps = arrays["grasps"]
    if grasps.ndim != 3 or grasps.shape[1:] != (4, 4):
        raise ValueError(f"{path}: 'grasps' must be (N, 4, 4) poses, got shape {grasps.shape}")
    for key in PER_GRASP:
        if key in arrays and arrays[key].shape != (len(grasps),):
            raise ValueError(f"{path}: '{key}' has shape {arrays[key].shape} for "
                             f"{len(grasps)} grasps; the file is damaged or was edited")
    if "grasps_world" in arrays and arrays["grasps_world"].shape != grasps.shape:
        raise ValueError(f"{path}: 'grasps_world' has shape {arrays['grasps_world'].shape}, "
                         f"'grasps' {grasps.shape}; the file is damaged or was edited")
    return arrays


def load_mesh(path):
    import trimesh

    if not Path(path).is_file():
        raise FileNotFoundError(f"mesh {path} does not exist")
    try:
        return trimesh.load(path, force="mesh")
    except Exception as e:  # trimesh raises many types for unreadable files
        raise ValueError(f"mesh {path} could not be read: {e}") from e


def grasp_scene(grasp_file, points=None, mesh=None, top: int | None = None):
    """A GraspScene of a grasp file: ``points`` an (P, 3) array or a cloud file (else the
    file's ``points``), ``mesh`` a trimesh or a mesh file (optional; in the frame the grasps were
    simulated in, the world's for a depth image with a camera pose)."""
    from vsigd.data.pointcloud_files import load_point_cloud
    from vsigd.plots.grasp_scene import GraspScene

    arrays = load_grasp_file(grasp_file)
    grasps = arrays["grasps"]
    from_file = points is None
    if from_file:
        if "points" not in arrays:
            raise ValueError(f"{grasp_file} holds no 'points': pass --pointcloud (the cloud the "
                             "grasps were made for)")
        points = arrays["points"]
    elif isinstance(points, (str, Path)):
        points = load_point_cloud(points)
    if isinstance(mesh, (str, Path)):
        mesh = load_mesh(mesh)
    if mesh is not None and "grasps_world" in arrays and len(grasps):
        # a depth image with a camera pose: grasps and points are in the camera frame, the mesh
        # (as the simulator took it) in the world's; draw everything in the world frame
        T_world_camera = arrays["grasps_world"][0] @ np.linalg.inv(grasps[0])
        grasps = arrays["grasps_world"]
        if from_file:
            points = points @ T_world_camera[:3, :3].T + T_world_camera[:3, 3]
    scene = GraspScene(points, grasps, scores=arrays.get("energies"),
                       success=arrays.get("success"), reason=arrays.get("reason"), mesh=mesh,
                       title=Path(grasp_file).name, object_ids=arrays.get("object_ids"),
                       point_ids=arrays.get("point_ids") if from_file else None)
    return scene.top(top)


def write_views(grasp_file, points=None, mesh=None, html=None, png=None,
                top: int | None = None) -> list[Path]:
    """Write the page (``html``) and the render (``png``) of a grasp file; returns the paths."""
    from vsigd.plots.grasp_page import write_grasp_page
    from vsigd.plots.grasp_scene import render_scene

    scene = grasp_scene(grasp_file, points, mesh, top)
    written = []
    if html:
        written.append(Path(write_grasp_page(html, scene)))
    if png:
        written.append(Path(render_scene(scene, png)))
    return written
