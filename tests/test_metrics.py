"""Metrics, output scaling and the eq. 1 multi-resolution vectors, against direct computation."""
from __future__ import annotations

import numpy as np
import pytest

import designgallery as dg
from designgallery.metrics import (Metric, MultiResolution, OutputScaling, default_level_weights, luminance,
                                   multiresolution, pyramid)


def test_metric_matches_explicit_formulas():
    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(5, 4)), rng.normal(size=(3, 4))
    w = np.array([1.0, 0.5, 2.0, 0.0])
    D1 = Metric("manhattan", w).pairwise(A, B)
    D2 = Metric("euclidean", w).pairwise(A, B)
    for i in range(5):
        for j in range(3):
            assert D1[i, j] == pytest.approx(sum(w[t] * abs(A[i, t] - B[j, t]) for t in range(4)))
            assert D2[i, j] == pytest.approx(np.sqrt(sum((w[t] * (A[i, t] - B[j, t])) ** 2 for t in range(4))))
    assert np.allclose(Metric("l1", w).to_point(A, B[1]), D1[:, 1])
    assert np.allclose(Metric("euclidean").to_point(A, B[2]), np.linalg.norm(A - B[2], axis=1))
    assert Metric.from_dict(Metric("manhattan", w).to_dict()) == Metric("manhattan", w)
    assert dg.Metric is Metric


def test_metric_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown metric"):
        Metric("cosine")
    with pytest.raises(ValueError, match="non-negative"):
        Metric("euclidean", [1.0, -1.0])
    with pytest.raises(ValueError, match="2 weights"):
        Metric("euclidean", [1.0, 1.0]).pairwise(np.zeros((2, 3)))


def test_luminance_rec709():
    assert luminance([1.0, 1.0, 1.0]) == pytest.approx(1.0)
    assert np.allclose(luminance(np.eye(3)), [0.2126, 0.7152, 0.0722])


def _direct_eq1(q, r, levels, f):
    """Eq. 1 written out: explicit pyramid by block loops, then Σ_ρ Σ_xy f(ρ)|Yq - Yr|."""
    def down(img):
        h, w = img.shape
        H, W = -(-h // 4), -(-w // 4)
        out = np.empty((H, W))
        for y in range(H):
            for x in range(W):
                out[y, x] = img[4 * y:4 * y + 4, 4 * x:4 * x + 4].mean()
        return out
    total, a, b = 0.0, q, r
    for lv in range(levels):
        total += f[lv] * np.abs(a - b).sum()
        a, b = down(a), down(b)
    return total


@pytest.mark.parametrize("shape", [(25, 32), (16, 16), (9, 5)])
def test_multiresolution_l1_equals_direct_eq1(shape):
    rng = np.random.default_rng(1)
    imgs = rng.random((4, *shape))
    f = default_level_weights(3)
    V = multiresolution(imgs, levels=3)
    for i in range(4):
        for j in range(4):
            assert np.abs(V[i] - V[j]).sum() == pytest.approx(_direct_eq1(imgs[i], imgs[j], 3, f), rel=1e-12)
    assert V.shape[1] == MultiResolution(levels=3).size(*shape)


def test_pyramid_agrees_with_skimage_on_divisible_sizes():
    skimage = pytest.importorskip("skimage.transform")
    imgs = np.random.default_rng(2).random((2, 64, 48))
    levels = pyramid(imgs, 3)
    for b in range(2):
        ref = imgs[b]
        for lv in range(1, 3):
            ref = skimage.downscale_local_mean(ref, (4, 4))
            assert np.allclose(levels[lv][b], ref)


def test_multiresolution_weights_and_rgb():
    rng = np.random.default_rng(3)
    rgb = rng.random((2, 8, 8, 3))
    V = multiresolution(rgb, levels=2, weights=[2.0, 0.0])
    assert np.allclose(V[:, :64], 2.0 * luminance(rgb).reshape(2, 64))
    assert np.allclose(V[:, 64:], 0.0)
    f = default_level_weights(3)
    assert f[0] > 0 and np.all(np.diff(f * 16.0 ** -np.arange(3)) < 0)  # totals favour high resolution
    with pytest.raises(ValueError, match="one weight"):
        MultiResolution(levels=3, weights=[1.0])


def test_output_scaling_equalizes_and_logs():
    rng = np.random.default_rng(4)
    Y = np.column_stack([rng.uniform(0, 1, 2000), rng.uniform(0, 1000, 2000), np.exp(rng.uniform(0, 10, 2000))])
    Y[:10, 1] = 1e9  # outliers must not set the scale
    s = OutputScaling(log=[2]).fit(Y)
    Z = s.transform(Y)
    iqr = np.quantile(Z, 0.9, axis=0) - np.quantile(Z, 0.1, axis=0)
    assert np.allclose(iqr, 1.0)
    assert np.allclose(np.median(Z, axis=0), 0.0, atol=1e-12)
    assert np.allclose(Z[:, 2] * s.spread[2] + s.center[2], np.log(Y[:, 2]))
    # serialisable: a rebuilt scaling transforms identically
    s2 = OutputScaling.from_dict(s.to_dict())
    assert np.array_equal(s2.transform(Y), Z)
    # NaN rows ignored by fit, kept NaN by transform
    Yn = Y.copy()
    Yn[5] = np.nan
    assert np.isnan(OutputScaling().fit(Yn).transform(Yn)[5]).all()
    # constant dimension: no division by zero
    assert np.all(np.isfinite(OutputScaling().fit_transform(np.ones((5, 2)))))


def test_output_scaling_errors():
    with pytest.raises(RuntimeError, match="before fit"):
        OutputScaling().transform(np.ones((2, 2)))
    with pytest.raises(ValueError, match="out of range"):
        OutputScaling(log=[3]).fit(np.ones((4, 2)))
    with pytest.raises(ValueError, match="unknown key"):
        OutputScaling.coerce({"logs": [1]})
    with pytest.raises(ValueError, match="quantiles"):
        OutputScaling(quantiles=(0.9, 0.1))
