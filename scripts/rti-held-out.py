#!/usr/bin/python3
"""Held-out prediction of PTM and HSH fits: each image of a photometric-stereo result (aptk ps
PS.h5) predicted by a fit to the others, RMS over the masked pixels in display (sRGB) values.

    PYTHONPATH=build/python scripts/rti-held-out.py horse.h5 rock.h5
"""
import sys
import time

import h5py
import numpy as np

import aptk


def srgb(x):
    x = np.clip(x, 0, None)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


for path in sys.argv[1:]:
    with h5py.File(path) as f:
        images = srgb(f["/images"][...])  # divided by each light's estimated irradiance
        lights = f["/lights"][...]
        mask = f["/geometry/mask"][...].astype(bool)
    n = images.shape[0]
    for name, kw in [("ptm-lrgb", dict(basis="ptm")), ("ptm-rgb", dict(basis="ptm", colour="rgb")),
                     ("hsh2", dict(basis="hsh", order=2)), ("hsh3", dict(basis="hsh", order=3))]:
        errors, start = [], time.time()
        for j in range(n):
            keep = [i for i in range(n) if i != j]
            rti = aptk.fit_rti(images[keep], lights[keep], mask, **kw)["rti"]
            errors.append(np.sqrt(np.mean((rti.render(lights[j])[mask] - images[j][mask]) ** 2)))
        full = aptk.fit_rti(images, lights, mask, **kw)
        print(f"{path} {name}: fit RMS {full['rms_error']:.4f}, held-out RMS {np.sqrt(np.mean(np.square(errors))):.4f}, "
              f"worst {max(errors):.4f}, {(time.time() - start) / n:.2f} s per fit")
