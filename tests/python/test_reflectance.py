"""Fits, materials, the shade tree, RBF interpolation and reflectance sharing from numpy."""
import h5py
import numpy as np

import aptk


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
