import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vsigd.metrics import emd, emd_episodes, pairwise_grasp_cost, success_rates_by_object


def _random_grasps(n, seed):
    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=rng).as_matrix()
    T[:, :3, 3] = rng.normal(scale=0.05, size=(n, 3))
    return T


def test_identical_sets_have_zero_emd():
    G = _random_grasps(50, 0)
    assert emd(G, G) == pytest.approx(0.0, abs=1e-9)
    assert emd_episodes(G, G, episodes=3)["emd"] == pytest.approx(0.0, abs=1e-9)


def test_translation_shift_gives_its_length():
    G = _random_grasps(40, 1)
    shifted = G.copy()
    shifted[:, :3, 3] += np.array([0.03, 0.0, 0.04])  # 5 cm
    # a shift far smaller than the spacing between grasps keeps the identity matching optimal
    assert emd(G, shifted) == pytest.approx(0.05, abs=1e-9)


def test_rotation_term_is_one_minus_cosine_in_matching_order():
    a = np.eye(4)[None]
    b = np.eye(4)[None].copy()
    b[0, :3, :3] = Rotation.from_rotvec([0, 0, 0.5]).as_matrix()
    assert pairwise_grasp_cost(a, b)[0, 0] == pytest.approx(1 - np.cos(0.5))
    # the cost matrix is indexed [generated, reference] in both terms
    A = _random_grasps(3, 2)
    B = _random_grasps(5, 3)
    C = pairwise_grasp_cost(A, B)
    assert C.shape == (3, 5)
    i, j = 2, 4
    rel = A[i, :3, :3].T @ B[j, :3, :3]
    angle = np.linalg.norm(Rotation.from_matrix(rel).as_rotvec())
    expected = np.linalg.norm(A[i, :3, 3] - B[j, :3, 3]) + 1 - np.cos(angle)
    assert C[i, j] == pytest.approx(expected)


def test_emd_self_is_a_floor_for_a_different_set():
    ref = _random_grasps(200, 4)
    far = ref.copy()
    far[:, :3, 3] += 0.5
    out = emd_episodes(far, ref, episodes=5, size=50)
    assert out["emd_self"] < out["emd"]
    assert out["size"] == 50


def test_success_rate_mean_over_objects():
    out = success_rates_by_object({"a": np.array([1, 1, 0, 0]), "b": np.array([1])})
    assert out["per_object"] == {"a": 0.5, "b": 1.0}
    assert out["mean"] == pytest.approx(0.75)
    assert out["grasps"] == 5


def test_symmetric_emd_of_a_set_against_its_pi_turned_twins_is_zero():
    from vsigd.metrics.grasp_distance import twins

    G = _random_grasps(30, seed=4)
    assert emd(G, twins(G)) > 0.5  # plain: every pair a half turn apart
    assert emd(G, twins(G), symmetric=True) == pytest.approx(0.0, abs=1e-9)
    out = emd_episodes(G, twins(G), episodes=2, symmetric=True)
    assert out["emd"] == pytest.approx(0.0, abs=1e-9)


def test_nearest_errors_measure_mm_and_degrees_to_the_closest_reference():
    from scipy.spatial.transform import Rotation

    from vsigd.metrics.grasp_distance import nearest_errors, twins

    ref = _random_grasps(5, seed=5)
    moved = ref.copy()
    moved[:, :3, 3] += [0.003, 0.0, 0.004]  # 5 mm, same rotation
    mm, deg = nearest_errors(moved, ref)
    assert mm == pytest.approx(np.full(5, 5.0), abs=1e-6) and deg == pytest.approx(np.zeros(5),
                                                                                     abs=1e-4)
    turned = ref.copy()
    turned[:, :3, :3] = ref[:, :3, :3] @ Rotation.from_euler("z", 10, degrees=True).as_matrix()
    mm, deg = nearest_errors(twins(turned), ref)  # a twin, 10 degrees about its own axis
    assert mm == pytest.approx(np.zeros(5), abs=1e-6) and deg == pytest.approx(np.full(5, 10.0),
                                                                                 abs=1e-4)
