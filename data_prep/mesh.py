"""Mesh checks and the repairs that are safe: the watertight solid every later stage relies on.

Safe repairs: merging duplicate vertices, dropping degenerate and duplicate faces, closing
single-triangle and quad holes, making the winding consistent and the normals point out, and
uniting overlapping watertight bodies (convex decompositions such as pybullet_data's objects)
with manifold3d. Anything else fails the object with the reason.
"""

from __future__ import annotations

import numpy as np
import trimesh

from data_prep.errors import ObjectError

# Bodies of a convex decomposition often touch face to face, and a union keeps touching bodies
# apart (their shared faces stay inside the solid). Growing each body by 0.05% about its centroid
# first makes them overlap (the surface moves by 0.05% of the body's size, < 0.05 mm on a 10 cm
# object). pybullet_data's duck_vhacd, 5 bodies, becomes one (two with BODY_GROWTH = 1):
#   python -c "import pybullet_data, trimesh; from data_prep.mesh import prepare_mesh;
#   m = trimesh.load(pybullet_data.getDataPath() + '/duck_vhacd.obj', force='mesh');
#   print(len(prepare_mesh(m, 0.0).split(only_watertight=False)))"   # prints 1
BODY_GROWTH = 1.0005


def _open_edges(mesh: trimesh.Trimesh) -> int:
    edges = mesh.edges_sorted
    if len(edges) == 0:
        return 0
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int((counts != 2).sum())


def prepare_mesh(mesh: trimesh.Trimesh, min_volume: float, fill_holes: bool = True,
                 name: str = "mesh") -> trimesh.Trimesh:
    """A checked, watertight, outward-facing copy of ``mesh`` (metres), or ObjectError."""
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces)
    if len(faces) == 0 or len(vertices) == 0:
        raise ObjectError(f"{name} has no triangles")
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise ObjectError(f"{name} has {int(bad.sum())} of {len(vertices)} vertices with NaN or "
                          f"inf coordinates; fix or re-export the file")
    out = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)  # merges vertices
    out.update_faces(out.nondegenerate_faces())
    out.update_faces(out.unique_faces())
    out.remove_unreferenced_vertices()
    if len(out.faces) == 0:
        raise ObjectError(f"{name} has only degenerate triangles")
    if not out.is_watertight and fill_holes:
        trimesh.repair.fill_holes(out)
    if not out.is_watertight:
        raise ObjectError(f"{name} is not watertight ({_open_edges(out)} open or non-manifold "
                          f"edges) and cannot be closed safely; use a watertight version (e.g. "
                          f"made with ManifoldPlus, as ACRONYM's meshes are)")
    bodies = out.split(only_watertight=False)
    for body in bodies:
        trimesh.repair.fix_normals(body)
    if len(bodies) > 1:
        for body in bodies:
            centroid = body.centroid
            body.apply_translation(-centroid)
            body.apply_scale(BODY_GROWTH)
            body.apply_translation(centroid)
        try:
            out = trimesh.boolean.union(bodies, engine="manifold")
        except Exception as e:  # manifold3d rejects meshes that are not 2-manifold
            raise ObjectError(f"{name}: uniting its {len(bodies)} bodies failed: {e}") from None
    else:
        out = bodies[0]
    if not out.is_watertight or not out.is_winding_consistent:
        raise ObjectError(f"{name} is not a closed, consistently wound surface after repair")
    volume = float(out.volume)
    if not volume > min_volume:
        raise ObjectError(f"{name} encloses {volume:.3g} m^3, below mesh.min_volume = "
                          f"{min_volume:g} m^3 (degenerate, or in the wrong units: check the "
                          f"scale)")
    return out
