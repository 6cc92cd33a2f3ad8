"""The completion metrics against surfaces whose answers are known by hand."""

import pytest
import trimesh

from vsigd.metrics.surface import compare_surfaces
from vsigd.shape.evaluate import sample_surface_with_normals, surface_components


def _sphere(radius, count=20000, seed=0):
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    return sample_surface_with_normals(mesh, count, seed)


def test_identical_surfaces_score_perfectly():
    p, n = _sphere(0.05)
    q, m = _sphere(0.05, seed=1)
    c = compare_surfaces(q, m, p, n)
    # two samplings of one surface: CD is their spacing, about 0.6 mm at 20,000 points
    assert c.cd < 0.001 and c.fscore[0.002] > 0.99 and c.normal_consistency > 0.98


def test_a_sphere_3_mm_too_large():
    """Every point of a sphere 3 mm larger lies 3 mm from the true one: CD 3 mm, CD-L2 9 mm^2,
    F-score 1 at 5 mm and 0 at 2 mm, the normals still parallel."""
    p, n = _sphere(0.05)
    q, m = _sphere(0.053, seed=1)
    c = compare_surfaces(q, m, p, n, thresholds=(0.002, 0.005))
    assert c.cd == pytest.approx(0.003, abs=0.0004)
    assert c.cd_l2 == pytest.approx(0.003 ** 2, rel=0.25)
    assert c.uhd == pytest.approx(0.003, abs=0.001)
    assert c.fscore[0.005] > 0.99 and c.fscore[0.002] < 0.01
    assert c.normal_consistency > 0.98


def test_fragments_inside_an_object_score_low_recall():
    """A small blob at the centre: its points are all close to nothing, and the true surface
    is far from it, whatever its CD."""
    p, n = _sphere(0.05)
    q, m = _sphere(0.01, seed=1)
    c = compare_surfaces(q, m, p, n)
    assert c.fscore[0.005] == 0.0


def test_components_and_closedness():
    one = trimesh.creation.box(extents=(0.05, 0.04, 0.03))
    two = trimesh.util.concatenate([one, one.copy().apply_translation([0.2, 0, 0])])
    assert surface_components(one) == (1, True)
    assert surface_components(two) == (2, True)
    opened = trimesh.Trimesh(one.vertices, one.faces[:-2], process=False)
    assert surface_components(opened) == (1, False)
