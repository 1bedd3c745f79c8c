"""The map arrangement (paper §3.3): classical scaling against independent computations.

Independent truth: a known planar configuration (its distances must be reproduced
exactly), principal-component analysis of centred Euclidean points by SVD (equal to
classical scaling, Gower 1966), a separately written eigen-decomposition of the
double-centred matrix for non-Euclidean distances, and stress summed pair by pair.
"""
from __future__ import annotations

import numpy as np
import pytest

import designgallery as dg


def pairwise(X):
    return np.sqrt(((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))


def test_recovers_known_planar_configuration_exactly():
    rng = np.random.default_rng(0)
    Y = rng.uniform(-3, 5, size=(40, 2)) * [1.0, 0.4]      # distinct spreads: unique axes
    m = dg.arrange(distances=pairwise(Y), kind="map")
    assert np.allclose(pairwise(m.coords), pairwise(Y), atol=1e-9)
    assert m.stress < 1e-10
    # Procrustes: the layout is the centred configuration up to an orthogonal map
    Yc = Y - Y.mean(0)
    U, _, Vt = np.linalg.svd(m.coords.T @ Yc)
    R = U @ Vt
    assert np.allclose(m.coords @ R, Yc, atol=1e-9)
    assert np.allclose(np.abs(np.linalg.det(R)), 1.0)


def test_planar_points_in_high_dimension_are_recovered():
    rng = np.random.default_rng(1)
    Y = rng.normal(size=(30, 2)) * [3.0, 1.0]
    Q, _ = np.linalg.qr(rng.normal(size=(12, 12)))
    P = Y @ Q[:2] + 7.0                                      # the same plane, rotated into 12-d, shifted
    m = dg.arrange(P, kind="map")
    assert np.allclose(pairwise(m.coords), pairwise(Y), atol=1e-9)


def test_equals_pca_of_centred_points():
    rng = np.random.default_rng(2)
    P = rng.normal(size=(60, 10)) * np.linspace(4, 0.5, 10)
    m = dg.arrange(P, kind="map")
    Pc = P - P.mean(0)
    U, S, _ = np.linalg.svd(Pc, full_matrices=False)
    scores = U[:, :2] * S[:2]
    for k in range(2):                                       # equal up to the sign of each axis
        s = np.sign(scores[:, k] @ m.coords[:, k])
        assert np.allclose(m.coords[:, k], s * scores[:, k], atol=1e-9)
    assert np.allclose(m.eigenvalues, S[:2] ** 2, rtol=1e-9)


def test_large_sets_use_lanczos_and_still_equal_pca():
    rng = np.random.default_rng(8)
    P = rng.normal(size=(700, 6)) * [5, 3, 1, 1, 0.5, 0.2]   # above the dense-solver limit
    m = dg.arrange(P, kind="map")
    Pc = P - P.mean(0)
    U, S, _ = np.linalg.svd(Pc, full_matrices=False)
    scores = U[:, :2] * S[:2]
    for k in range(2):
        s = np.sign(scores[:, k] @ m.coords[:, k])
        assert np.allclose(m.coords[:, k], s * scores[:, k], atol=1e-8)
    assert np.array_equal(dg.arrange(P, kind="map").coords, m.coords)   # deterministic


def test_equals_sklearn_pca():
    PCA = pytest.importorskip("sklearn.decomposition").PCA
    rng = np.random.default_rng(3)
    P = rng.normal(size=(50, 6)) * [5, 3, 1, 1, 0.5, 0.2]
    m = dg.arrange(P, kind="map")
    ref = PCA(n_components=2, svd_solver="full").fit_transform(P)
    assert np.allclose(np.abs(m.coords), np.abs(ref), atol=1e-8)
    assert np.allclose(pairwise(m.coords), pairwise(ref), atol=1e-8)


def test_non_euclidean_distances_match_direct_eigendecomposition():
    rng = np.random.default_rng(4)
    P = rng.normal(size=(25, 5))
    D = np.abs(P[:, None] - P[None]).sum(-1)                 # Manhattan: not Euclidean-embeddable
    m = dg.arrange(P, kind="map", metric="manhattan")
    n = len(D)
    J = np.eye(n) - np.ones((n, n)) / n
    B = -0.5 * J @ (D ** 2) @ J
    w, V = np.linalg.eigh(B)
    top = np.argsort(w)[::-1][:2]
    ref = V[:, top] * np.sqrt(np.maximum(w[top], 0))
    assert np.allclose(pairwise(m.coords), pairwise(ref), atol=1e-9)
    m2 = dg.arrange(distances=D, kind="map")
    assert np.array_equal(m.coords, m2.coords)


def test_stress_is_kruskal_stress_1():
    rng = np.random.default_rng(5)
    P = rng.normal(size=(20, 3)) * [3, 2, 1]
    m = dg.arrange(P, kind="map")
    num = den = 0.0
    for i in range(20):
        for j in range(i + 1, 20):
            d = np.linalg.norm(P[i] - P[j])
            e = np.linalg.norm(m.coords[i] - m.coords[j])
            num += (d - e) ** 2
            den += d * d
    assert m.stress == pytest.approx(np.sqrt(num / den), rel=1e-10)
    assert 0.0 < m.stress < 1.0


def test_signs_are_deterministic():
    rng = np.random.default_rng(6)
    P = rng.normal(size=(30, 4)) * [3, 2, 1, 1]
    m = dg.arrange(P, kind="map")
    for k in range(2):
        i = np.argmax(np.abs(m.coords[:, k]))
        assert m.coords[i, k] > 0
    # reflected and permuted input: the layout follows the permutation, signs fixed by the rule
    perm = rng.permutation(30)
    m2 = dg.arrange(-P[perm], kind="map")
    assert np.allclose(m2.coords, m.coords[perm], atol=1e-9)


def test_to_json_and_small_cases():
    m = dg.arrange(distances=[[0, 3], [3, 0]], kind="map")
    assert np.allclose(pairwise(m.coords), [[0, 3], [3, 0]])
    assert np.allclose(m.coords[:, 1], 0)
    one = dg.arrange(np.zeros((1, 4)), kind="map")
    assert one.coords.shape == (1, 2) and one.stress == 0.0
    rng = np.random.default_rng(7)
    P = rng.normal(size=(15, 3)) * 40
    m = dg.arrange(P, kind="map")
    js = m.to_json([f"e{i}" for i in range(15)], on="media")
    assert js["kind"] == "map" and js["on"] == "media" and js["stress"] == pytest.approx(m.stress)
    C = np.array([js["coords"][f"e{i}"] for i in range(15)])
    assert np.max(np.abs(C)) == pytest.approx(1.0, abs=1e-6)
    # one factor on both axes: shape kept
    assert np.allclose(pairwise(C) * np.max(np.abs(m.coords)), pairwise(m.coords), atol=1e-4)


def test_bad_input():
    with pytest.raises(ValueError, match="square"):
        dg.arrange(distances=np.zeros((2, 3)), kind="map")
    with pytest.raises(ValueError, match="diagonal"):
        dg.arrange(distances=[[1, 1], [1, 0]], kind="map")
    with pytest.raises(ValueError, match="exactly one"):
        dg.arrange(kind="map")
    with pytest.raises(ValueError, match="kind"):
        dg.arrange(np.zeros((2, 2)), kind="tree")
