"""PTM and HSH fits, reflection separation and dipole fits from numpy, against planted truth."""
import numpy as np
import pytest

import aptk


def spiral_lights(n):
    j = np.arange(n)
    z = 0.18 + 0.8 * (j + 0.5) / n
    r = np.sqrt(1 - z * z)
    phi = 2.39996323 * j
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def test_fit_rti_reproduces_a_planted_ptm_and_round_trips_a_ptm_file(tmp_path):
    rng = np.random.default_rng(1)
    lights = spiral_lights(16)
    a = rng.uniform(-0.2, 0.2, (6, 5, 6)) + np.array([0, 0, 0, 0, 0, 0.5])
    u, v = lights[:, 0], lights[:, 1]
    basis = np.stack([u * u, v * v, u * v, u, v, np.ones_like(u)], -1)  # 16 x 6
    lum = np.einsum("lt,yxt->lyx", basis, a)
    images = lum[..., None] * np.array([0.9, 0.6, 0.3])
    f = aptk.fit_rti(images, lights, basis="ptm")
    assert f["rms_error"] < 1e-8
    rti = f["rti"]
    assert rti.coefficients.shape == (6, 5, 1, 6)
    np.testing.assert_allclose(rti.render(lights[3]), images[3], atol=1e-8)
    rti.save(str(tmp_path / "a.ptm"))
    back = aptk.load_rti(str(tmp_path / "a.ptm"))
    assert np.abs(back.render(lights[3]) - images[3]).max() < 0.02  # 8-bit coefficients
    with pytest.raises(aptk.InputError, match="need at least 16 lights"):
        aptk.fit_rti(images[:12], lights[:12], basis="hsh", order=4)


def test_separations_recover_planted_components():
    rng = np.random.default_rng(2)
    d = rng.uniform(0.1, 0.5, (8, 9, 3))
    s = rng.uniform(0, 0.2, (8, 9, 3))
    p = aptk.separate_polarization(d / 2 + s, d / 2)
    np.testing.assert_allclose(p["diffuse"], d, atol=1e-15)
    np.testing.assert_allclose(p["specular"], s, atol=1e-15)
    # A chromatic diffuse pixel under a white highlight in one of four views.
    colour = np.array([0.7, 0.3, 0.2])
    shade = np.array([0.5, 0.8, 0.6, 0.9])
    stack = np.tile(colour, (4, 6, 6, 1)) * shade[:, None, None, None]
    stack[2] += 0.3
    r = aptk.separate_dichromatic(stack, source_colour=[1, 1, 1], view_quantile=1.0)
    np.testing.assert_allclose(r["diffuse"][2], np.tile(colour * shade[2], (6, 6, 1)), atol=1e-9)


def test_fit_dipole_recovers_planted_coefficients():
    # R_d of the dipole, written independently of the library (Jensen et al. 2001).
    def rd(r, sa, ss, eta=1.3):
        st = sa + ss
        al, tr = ss / st, np.sqrt(3 * sa * st)
        fdr = -1.44 / eta**2 + 0.71 / eta + 0.668 + 0.0636 * eta
        a = (1 + fdr) / (1 - fdr)
        zr = 1 / st
        zv = zr * (1 + 4 * a / 3)
        dr, dv = np.sqrt(r * r + zr * zr), np.sqrt(r * r + zv * zv)
        return al / (4 * np.pi) * (zr * (tr * dr + 1) * np.exp(-tr * dr) / dr**3 + zv * (tr * dv + 1) * np.exp(-tr * dv) / dv**3)

    r = np.geomspace(0.1, 10, 40)
    f = aptk.fit_dipole(r, 7.0 * rd(r, 0.032, 0.74)[:, None])
    c = f["channels"][0]
    assert abs(c["sigma_a"] / 0.032 - 1) < 1e-5
    assert abs(c["sigma_s_prime"] / 0.74 - 1) < 1e-5
    assert abs(c["scale"] / 7.0 - 1) < 1e-5
