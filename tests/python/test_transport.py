"""Transports and H-matrices from Python: relighting and dual images against the dense
product, the SVD of a transport, compensation, an H-matrix of a smooth kernel and its solves, its
H²-matrix."""
import numpy as np
import pytest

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


def test_h2matrix_of_the_kernel_stays_within_eps():
    xy = np.stack(np.meshgrid(np.arange(40.0), np.arange(40.0)), -1).reshape(-1, 2)
    A = 1 / (1 + ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1) / 9)
    H = aptk.HMatrix.from_dense(A, xy, xy, eps=1e-9, coarsen=False)
    H2 = aptk.H2Matrix.from_hmatrix(H, eps=1e-5)
    D = H2.to_dense()
    assert np.linalg.norm(D - A) <= 1e-5 * np.linalg.norm(A)
    x = np.random.default_rng(1).random((1600, 2))
    np.testing.assert_allclose(H2.apply(x), D @ x, rtol=1e-12)
    np.testing.assert_allclose(H2.apply_transpose(x), D.T @ x, rtol=1e-12)
    assert H2.storage() < H.storage()
    assert 0 < H2.relative_difference(H) < 1e-5
    assert H2.stats()["coupling_blocks"] > 0
    with pytest.raises(TypeError, match="tolerance"):
        aptk.H2Matrix.from_hmatrix(H, tolerance=1e-3)


def test_h2matrix_goes_through_its_file(tmp_path):
    xy = np.stack(np.meshgrid(np.arange(24.0), np.arange(24.0)), -1).reshape(-1, 2)
    A = 1 / (1 + ((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1) / 9)
    H2 = aptk.H2Matrix.from_hmatrix(aptk.HMatrix.from_dense(A, xy, xy, eps=1e-8, coarsen=False), eps=1e-5)
    aptk.save(str(tmp_path / "h2.h5"), H2)
    back = aptk.load(str(tmp_path / "h2.h5"))
    assert isinstance(back, aptk.H2Matrix)
    assert back.storage() == H2.storage()
    x = np.random.default_rng(3).random((576, 2))
    np.testing.assert_array_equal(back.apply(x), H2.apply(x))


def test_compensation_shows_a_reachable_target(data):
    t = aptk.Transport.load(str(data / "scene.h5"))
    planted = 0.2 + 0.6 * np.random.default_rng(2).random((16, 16))
    target = t.relight(planted)
    r = t.compensate(target)
    assert r["pattern"].shape == (16, 16)
    assert r["pattern"].min() >= 0 and r["pattern"].max() <= 1
    np.testing.assert_allclose(t.relight(r["pattern"]), r["predicted"], rtol=1e-10, atol=1e-14)
    assert r["relative_error"] < 1e-2
    assert r["uniform_relative_error"] > 10 * r["relative_error"]
    assert r["unreachable_pixels"] == 0
    with pytest.raises(aptk.InputError, match="black < white"):
        t.compensate(target, black=1, white=0.5)


def test_interreflections_of_a_radiosity_transport():
    # Seitz et al.'s setting: pixel i sees point i, T = (diag(1/rho) - F)^-1 with F's diagonal 0.
    xy = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), -1).reshape(-1, 2) / 12
    F = np.exp(-np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)) / 0.2)
    np.fill_diagonal(F, 0)
    F *= 0.8 / F.sum(1).max()
    rho = 0.3 + 0.5 * np.random.default_rng(4).random(144)
    T = np.linalg.inv(np.diag(1 / rho) - F)
    H = aptk.HMatrix.from_dense(T, xy, xy, eps=1e-10, leaf_size=16)
    light = np.random.default_rng(5).random(144)
    image = T @ light
    r = aptk.Transport.from_hmatrix(H, (12, 12), (12, 12)).separate_interreflections(image.reshape(12, 12))
    np.testing.assert_allclose(r["direct"].ravel(), rho * light, rtol=1e-6)
    np.testing.assert_allclose(r["direct_transport"].ravel(), rho, rtol=1e-6)


def test_interreflections_of_a_colour_transport(tmp_path):
    # Three channels, each its own albedos: the split is each channel's first bounce.
    h5py = pytest.importorskip("h5py")
    xy = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), -1).reshape(-1, 2) / 12
    F = np.exp(-np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)) / 0.2)
    np.fill_diagonal(F, 0)
    F *= 0.8 / F.sum(1).max()
    rho = 0.3 + 0.5 * np.random.default_rng(6).random((3, 144))
    T = np.vstack([np.linalg.inv(np.diag(1 / r) - F) for r in rho])
    with h5py.File(tmp_path / "rgb.h5", "w") as f:
        f["/transport/T"] = T
        g = f["/transport"]
        g.attrs["format"], g.attrs["shape"], g.attrs["channels"] = "dense", np.array([432, 144]), 3
        g.attrs["projector_size"] = g.attrs["camera_size"] = np.array([12, 12])
    t = aptk.Transport.load(str(tmp_path / "rgb.h5"))
    light = np.random.default_rng(5).random(144)
    image = (T @ light).reshape(3, 12, 12).transpose(1, 2, 0)  # h x w x 3
    r = t.separate_interreflections(image)
    assert r["direct"].shape == (12, 12, 3)
    # A dense transport is held as float32: its inverse is good to a few 1e-6.
    np.testing.assert_allclose(r["direct"], (rho * light).reshape(3, 12, 12).transpose(1, 2, 0), rtol=2e-5)
    np.testing.assert_allclose(r["direct"] + r["indirect"], image, rtol=1e-12)
    np.testing.assert_allclose(r["direct_transport"], rho.reshape(3, 12, 12).transpose(1, 2, 0), rtol=2e-5)


def test_hmatrix_solves_against_numpy():
    xy = np.stack(np.meshgrid(np.arange(24.0), np.arange(24.0)), -1).reshape(-1, 2) / 24
    A = np.exp(-np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)) / 0.1)
    H = aptk.HMatrix.from_dense(A, xy, xy, eps=1e-10, leaf_size=16)
    b = np.random.default_rng(3).standard_normal(576)
    S = A + 0.01 * np.eye(576)
    x_ref = np.linalg.solve(S, b)
    for method in ("gmres", "lu", "cholesky"):
        r = H.solve(b, shift=0.01, method=method)
        np.testing.assert_allclose(r["x"].ravel(), x_ref, rtol=0, atol=1e-6 * np.abs(x_ref).max())
        assert r["relative_residual"] < 1e-7
    assert abs(r["log_abs_determinant"] - np.linalg.slogdet(S)[1]) < 1e-6 * abs(np.linalg.slogdet(S)[1])
    with pytest.raises(aptk.InputError, match="unknown"):
        H.solve(b, method="qr")


def test_hmatrix_sums_and_products_against_numpy():
    xy = np.stack(np.meshgrid(np.arange(24.0), np.arange(24.0)), -1).reshape(-1, 2) / 24
    A = np.exp(-np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1)) / 0.1)
    H = aptk.HMatrix.from_dense(A, xy, xy, eps=1e-10, leaf_size=16)
    D = H.to_dense()
    P = H.multiply(H, eps=1e-8)
    assert np.linalg.norm(P.to_dense() - D @ D) < 1e-6 * np.linalg.norm(D @ D)
    S = H.add(P, alpha=2.0, beta=-0.5, eps=1e-8)
    assert np.linalg.norm(S.to_dense() - (2 * D - 0.5 * D @ D)) < 1e-6 * np.linalg.norm(D)
    with pytest.raises(aptk.InputError, match="eps"):
        H.multiply(H, eps=0)

def test_view_serves_the_transport_with_its_token(data):
    import json
    import urllib.error
    import urllib.request

    with aptk.view(str(data / "scene.h5")) as server:
        assert server.kind == "transport" and server.url.startswith("http://127.0.0.1:")
        token = server.url.split("token=")[1]
        base = f"http://127.0.0.1:{server.port}/api/"
        req = urllib.request.Request(base + "info", headers={"X-Aptk-Token": token})
        info = json.load(urllib.request.urlopen(req, timeout=10))
        assert info["info"]["projector"] == {"width": 16, "height": 16, "views": 1}
        # relight with a pattern: the PFM the page saves is T p
        p = np.random.default_rng(1).random(256).astype(np.float32)
        levels = (np.round(p.astype(np.float64) * 65535) / 65535).astype(np.float32)  # 16-bit projector levels
        req = urllib.request.Request(base + "transport/relight?format=pfm", data=p.tobytes(), method="POST",
                                     headers={"X-Aptk-Token": token})
        body = urllib.request.urlopen(req, timeout=10).read()
        values = np.frombuffer(body[body.index(b"-1.0\n") + 5:], dtype="<f4").reshape(16, 16, 3)[::-1, :, 0]
        T = aptk.Transport.load(str(data / "scene.h5")).to_dense()
        np.testing.assert_allclose(values.ravel(), T @ levels.astype(np.float64), rtol=1e-6, atol=1e-7)
        try:
            urllib.request.urlopen(base + "info", timeout=10)
            assert False, "a request without the token must be refused"
        except urllib.error.HTTPError as e:
            assert e.code == 403
