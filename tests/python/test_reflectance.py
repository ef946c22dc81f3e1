"""Fits, materials, the shade tree, RBF interpolation and reflectance sharing from numpy."""
import shutil

import h5py
import pytest
import numpy as np

import aptk
from conftest import run


def svbrdf(data):
    with h5py.File(data / "svbrdf.h5") as f:
        return f["svbrdf"][...], f["lights"][...], f["views"][...]


def test_fit_brdf_recovers_planted_parameters():
    rng = np.random.default_rng(0)
    th = rng.uniform(0, 1.2, (200, 2))
    ph = rng.uniform(0, 2 * np.pi, (200, 2))
    d = np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], -1)
    wi, wo = d[:, 0], d[:, 1]
    values = np.tile([[0.3, 0.2, 0.1]], (200, 1)) / np.pi
    f = aptk.fit_brdf(wi, wo, values, model="lambertian", starts=1)
    np.testing.assert_allclose(f.params, [0.3, 0.2, 0.1], rtol=1e-6)
    assert f.summary["usable"]


def test_fit_svbrdf_solvers_reach_the_same_minima(data):
    S, L, V = svbrdf(data)  # noise-free: the Ward texels are fitted exactly by either solver
    S = S[:2]
    batched = aptk.fit_svbrdf(S, L, V, model="lambertian+ward", grid=64)
    ceres = aptk.fit_svbrdf(S, L, V, model="lambertian+ward", solver="ceres", starts=2)
    assert batched.params.shape == (2 * 16, 7) and batched.cost.shape == (2 * 16,)
    assert np.all(batched.cost <= ceres.cost * (1 + 1e-6) + 1e-12)
    assert dict(batched.summary["options"])["solver"] == "batched"
    with pytest.raises(aptk.InputError, match="fit solver 'lm' is unknown"):
        aptk.fit_svbrdf(S, L, V, solver="lm")


def test_shade_tree_and_materials_on_an_svbrdf(data):
    S, L, V = svbrdf(data)
    t = aptk.build_shade_tree(S, L, V, materials=4, iterations=30)
    assert t.weights.shape == (16 * 12, 4) and t.summary["method"] == "shade-tree"
    assert t.render([0, 0, 1], [0, 0, 1]).shape == (12, 16, 3)
    m = aptk.lensch_materials(S, L, V, clusters=2, refinement_iterations=1, fit_starts=1)
    assert len(m.labels) == 16 * 12 and m.summary["usable"]


def test_rbf_interpolates_and_reflectance_sharing_predicts(data):
    Y = np.random.default_rng(2).random((80, 2))
    f = np.sin(3 * Y[:, 0]) + Y[:, 1]
    r = aptk.Rbf(Y, f, kernel="thin_plate_spline")
    np.testing.assert_allclose(r(Y).ravel(), f, atol=1e-9)
    with h5py.File(data / "sphere.h5") as h:
        images, lights, views = h["images"][...], h["lights"][...], h["views"][...]
        g = h["geometry"]
        positions, normals, mask = g["positions"][...], g["normals"][...], g["mask"][...]
        colour = h["images"].attrs["light_colour"]
    s = aptk.share_reflectance(images, lights, views, positions, normals, mask, light_colour=list(colour), alpha=1.0)
    assert s.summary["usable"] and s.render(lights[0], views[0]).shape == (24, 24, 3)


def test_reflectance_sharing_from_python_equals_the_cli(data, tmp_path):
    # Every option of aptk share, and how the values were coded (8-bit sRGB here), from Python too.
    src = tmp_path / "sphere8.h5"
    shutil.copy(data / "sphere.h5", src)
    with h5py.File(src, "r+") as h:
        a = h["images"].attrs
        a["code_bits"], a["encoding"], a["read_noise"], a["shot_noise"] = 8, "srgb", 0.003, 2e-4
        images, lights, views = h["images"][...], h["lights"][...], h["views"][...]
        g = h["geometry"]
        positions, normals, mask = g["positions"][...], g["normals"][...], g["mask"][...]
        colour = list(h["images"].attrs["light_colour"])
    run("share", src, "--alpha", 0.5, "--separation", "plain", "--albedo-radius", 3, "--albedo-prior", 0.1,
        "--specular-gain", 0.5, "--range-margin", 0.2, "--model-tolerance", 0.1, "-q", "--no-pictures",
        "-o", tmp_path / "m.h5")
    cli = aptk.load(tmp_path / "m.h5")  # a pathlib.Path, as open() takes
    s = aptk.share_reflectance(images, lights, views, positions, normals, mask, light_colour=colour, alpha=0.5,
                               separation="plain", albedo_radius=3, albedo_prior=0.1, specular_gain=0.5,
                               range_margin=0.2, model_tolerance=0.1, code_bits=8, srgb=True, read_noise=0.003,
                               shot_noise=2e-4)
    np.testing.assert_allclose(s.albedo, cli.albedo, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(s.render(lights[1], views[1]), cli.render(lights[1], views[1]), rtol=1e-9, atol=1e-12)
    # The coding matters: as floating point the robust fits keep other observations.
    f = aptk.share_reflectance(images, lights, views, positions, normals, mask, light_colour=colour, alpha=0.5,
                               separation="plain", albedo_radius=3, albedo_prior=0.1, specular_gain=0.5,
                               range_margin=0.2, model_tolerance=0.1)
    assert not np.allclose(f.albedo, cli.albedo, rtol=1e-6)
    with pytest.raises(aptk.InputError, match="code_bits"):
        aptk.share_reflectance(images, lights, views, positions, normals, mask, code_bits=-1)


def lambertian_sphere(n=32, lights=None):
    """A Lambertian sphere (albedo 0.2, 0.4, 0.6) under 8 lights, viewed along -z."""
    if lights is None:
        phi = np.arange(8) * np.pi / 4
        theta = np.radians(np.where(np.arange(8) % 2, 40, 20))
        lights = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)
    c = (n - 1) / 2
    y, x = np.mgrid[0:n, 0:n]
    nx, ny = (x - c) / (0.45 * n), -(y - c) / (0.45 * n)
    rr = nx**2 + ny**2
    mask = rr < 0.85
    normals = np.stack([nx, ny, np.sqrt(np.clip(1 - rr, 0, 1))], -1) * mask[..., None]
    albedo = np.array([0.2, 0.4, 0.6])
    shading = np.clip(np.einsum("hwk,lk->lhw", normals, lights), 0, None) * mask
    return shading[..., None] * albedo, lights, mask, normals


def test_photometric_stereo_recovers_a_planted_sphere():
    images, lights, mask, normals = lambertian_sphere()
    r = aptk.photometric_stereo(images, lights, mask, estimate_intensities=False)
    assert r["summary"]["usable"]
    solved = r["mask"] > 0
    assert solved.sum() > 0.95 * mask.sum()
    cos = np.sum(r["normals"][solved] * normals[solved], -1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.5
    np.testing.assert_allclose(np.median(r["albedo"][solved], 0), [0.2, 0.4, 0.6], rtol=1e-3)
    assert r["depth"].shape == mask.shape
    # The non-Lambertian refinement keeps a Lambertian object explained.
    b = aptk.photometric_stereo(images, lights, mask, estimate_intensities=False, basis=1, basis_iterations=2)
    assert b["basis"]["weights"].shape == mask.shape + (6,)
    assert b["basis"]["residual"][solved].mean() <= b["basis"]["lambertian_residual"][solved].mean() * (1 + 1e-9) + 1e-12
    # Goldman et al.'s limit, here one of three materials per pixel.
    b = aptk.photometric_stereo(images, lights, mask, estimate_intensities=False, basis=3, basis_per_pixel=1,
                                basis_iterations=1)
    weights = b["basis"]["weights"].reshape(mask.shape + (4, 3))[solved]
    assert ((weights[:, :3, :].max(-1) > 0).sum(-1) <= 1).all()
    assert b["basis"]["summary"]["options"]["materials_per_pixel"] == "1"
    with pytest.raises(aptk.InputError, match="images must be N x H x W x 3"):
        aptk.photometric_stereo(images[..., 0], lights)
    with pytest.raises(TypeError, match="unexpected keyword"):
        aptk.photometric_stereo(images, lights, basis_colour=2)
    with pytest.raises(aptk.InputError, match="mask: shape 3 x 3, expected"):
        aptk.photometric_stereo(images, lights, np.ones((3, 3)))
    with pytest.raises(aptk.InputError, match="at pixel .* holds nan"):
        aptk.photometric_stereo(np.full_like(images, np.nan), lights)


def test_photometric_stereo_estimates_each_lights_irradiance_gradient():
    # Lights that fall off across the object: intensity * exp(g . (u, v)), the gradients without
    # their components along (1, l_x, l_y, l_z) over the lights (not identifiable: photometric_stereo.h).
    images, lights, mask, normals = lambertian_sphere(48)
    n = images.shape[1]
    y, x = np.mgrid[0:n, 0:n]
    u, v = (x + 0.5 - n / 2) / n, (n / 2 - y - 0.5) / n
    g = np.array([[0.5, -0.3], [-0.2, 0.6], [0.1, 0.1], [-0.7, -0.2], [0.3, 0.4], [0.0, -0.5], [0.4, 0.2], [-0.3, 0.3]])
    held = np.c_[np.ones(len(lights)), lights]
    g -= held @ np.linalg.lstsq(held, g, rcond=None)[0]
    assert np.abs(g).max() > 0.3
    e = np.array([1.0, 0.8, 1.2, 0.9, 1.1, 0.7, 1.3, 1.0])
    e /= np.exp(np.log(e).mean())
    field = e[:, None, None] * np.exp(g[:, 0, None, None] * u + g[:, 1, None, None] * v)
    r = aptk.photometric_stereo(images * field[..., None], lights, mask)
    assert r["summary"]["usable"]
    # Noiseless Lambertian images: the joint fit is exact.
    np.testing.assert_allclose(r["light_gradients"], g, atol=1e-6)
    np.testing.assert_allclose(r["light_intensities"], e, atol=1e-6)
    solved = r["mask"] > 0
    cos = np.sum(r["normals"][solved] * normals[solved], -1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 1e-3
    # The equalized images are the uniform lights' (what share_reflectance takes).
    np.testing.assert_allclose(r["equalized"][:, solved], images[:, solved], rtol=1e-6, atol=1e-12)
    uniform = aptk.photometric_stereo(images * field[..., None], lights, mask, estimate_gradients=False)
    assert not uniform["light_gradients"].any()
    # Its result is a known shape with its images: share four, predict the others within 1% of the peak.
    views = np.tile([0.0, 0.0, 1.0], (len(lights), 1))
    np.testing.assert_allclose(r["positions"][..., 2], r["depth"])
    s = aptk.share_reflectance(r["equalized"][:4], lights[:4], views[:4], r["positions"], r["normals"], r["mask"],
                               alpha=1.0)
    for j in range(4, len(lights)):
        err = np.abs(s.render(lights[j], views[j])[solved] - images[j][solved]).max()
        assert err < 0.01 * images[j].max(), (j, err)


def test_cluster_brdfs_separates_matte_from_mirror_like(tmp_path):
    specs = ["lambertian=0.1,0.5,0.2", "lambertian=0.6,0.2,0.2", "lambertian=0.3,0.3,0.7",
             "lambertian+lafortune=0.01,0.01,0.01,800,700,600,-1,2000",
             "lambertian+lafortune=0.02,0.01,0.01,1200,900,900,-1,2500"]
    (tmp_path / "brdfs.txt").write_text("\n".join(specs) + "\n")
    s = aptk.sample_brdfs(str(tmp_path / "brdfs.txt"))
    assert s["names"] == specs and s["values"].shape == (5, s["wi"].shape[0], 3)
    assert np.all(s["wi"][:, 2] >= np.cos(np.radians(80)) - 1e-9)
    r = aptk.cluster_brdfs(str(tmp_path / "brdfs.txt"), clusters=2)
    assert len(set(r.labels[:3])) == 1 and len(set(r.labels[3:])) == 1 and r.labels[0] != r.labels[3]
    assert r.summary["options"]["space"] == "log"
