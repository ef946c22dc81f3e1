"""Transports and H-matrices from Python: relighting and dual images against the dense
product, the SVD of a transport, an H-matrix of a smooth kernel."""
import numpy as np

import aptk


def test_relight_and_dual_are_the_products(data):
    t = aptk.Transport.load(str(data / "scene.h5"))
    T = t.to_dense()
    p = np.random.default_rng(0).random((16, 16))
    np.testing.assert_allclose(t.relight(p).ravel(), T @ p.ravel(), rtol=1e-12)
    np.testing.assert_allclose(t.dual().ravel(), T.T @ np.ones(256), rtol=1e-12)
    s = t.svd(rank=4)
    np.testing.assert_allclose(s.singular_values, np.linalg.svd(T, compute_uv=False)[:4], rtol=1e-8)


def test_hmatrix_of_a_smooth_kernel():
    xy = np.stack(np.meshgrid(np.arange(32.0), np.arange(32.0)), -1).reshape(-1, 2)
    A = 1 / (1 + ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1) / 9)
    H = aptk.HMatrix.from_dense(A, xy, xy, eps=1e-8, leaf_size=16)
    x = np.random.default_rng(1).random(1024)
    np.testing.assert_allclose(H.apply(x).ravel(), A @ x, rtol=1e-6)
    assert H.stats()["compression"] > 1
    assert H.summary["status"] == "success"
