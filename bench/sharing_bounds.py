"""How far a reflectance model can go in predicting held-out photographs (issue 18's glazed target).

    aptk ps ../shared/data/photometric-stereo/horse/images.txt -o horse.h5
    /usr/bin/python3 bench/sharing_bounds.py horse.h5 --use 2,4,7,8,10 [--map error.png]

Reads an `aptk ps` result (its /images, divided by each light's field, and its normals) and
scores predictions of the images not in --use, as `aptk share` does (RMS over the mask's pixels
and channels, every held-out image weighted alike):
- per-pixel Lambertian, its albedo by least squares on the used images (`aptk share`'s baseline);
- the same albedo fitted to all the images, and to the held-out images themselves: no
  Lambertian prediction of them can do better than the last (an oracle, not a method);
- per-pixel albedo times one shading curve shared by every pixel, g(theta_i) in 40 bins,
  fitted by alternating least squares: a stand-in for every isotropic BRDF of one material
  under these lights, whose half and difference angles stay within 20 degrees of each other;
- where the baseline's squared error lies: observations below 0.6 of its prediction (cast
  shadows) and above it by more than 0.03 (highlights, interreflected light).
"""
import argparse

import h5py
import numpy as np


def albedo(shading, X, idx):
    """Least-squares albedo per pixel and channel from the images idx."""
    s = shading[:, idx]
    return np.einsum("pi,ipc->pc", s, X[idx]) / np.maximum((s * s).sum(1), 1e-30)[:, None]


def rms(shading, a, X, idx):
    return float(np.sqrt(np.mean([np.mean((X[j] - shading[:, j, None] * a) ** 2) for j in idx])))


def shared_curve(cos_i, X, idx, bins=40, sweeps=30):
    """Per-pixel albedo a and a shared curve g over theta_i bins with X ~ a g(theta_i) on idx."""
    b = np.clip((np.degrees(np.arccos(np.clip(cos_i, -1, 1))) / 90 * bins).astype(int), 0, bins - 1)
    lit = cos_i > 0
    g = np.cos(np.radians((np.arange(bins) + 0.5) * 90 / bins))
    for _ in range(sweeps):
        shading = np.where(lit, g[b], 0.0)
        a = albedo(shading, X, idx)
        num, den = np.zeros(bins), np.zeros(bins)
        for j in idx:
            m = lit[:, j]
            np.add.at(num, b[m, j], (a[m] * X[j][m]).sum(1))
            np.add.at(den, b[m, j], (a[m] ** 2).sum(1))
        g = np.where(den > 0, num / np.maximum(den, 1e-30), g)
    return np.where(lit, g[b], 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("ps_result", help="an aptk ps output (HDF5)")
    ap.add_argument("--use", required=True, help="the images shared, e.g. 2,4,7,8,10; the others are held out")
    ap.add_argument("--map", help="write the baseline's held-out RMS per pixel as a PNG here")
    args = ap.parse_args()
    with h5py.File(args.ps_result, "r") as f:
        X = f["images"][:].astype(np.float64)
        lights = f["lights"][:]
        mask = f["geometry/mask"][:] > 0
        normals = f["geometry/normals"][:][mask]
    X = X[:, mask, :]  # images x pixels x RGB
    n = X.shape[0]
    use = [int(v) for v in args.use.split(",")]
    held = [j for j in range(n) if j not in use]
    cos_i = normals @ lights.T
    lambert = np.clip(cos_i, 0, None)

    base = rms(lambert, albedo(lambert, X, use), X, held)
    rows = [("per-pixel Lambertian, albedo from the used images", base),
            ("per-pixel Lambertian, albedo from all images", rms(lambert, albedo(lambert, X, list(range(n))), X, held)),
            ("per-pixel Lambertian, albedo from the held-out images (oracle)", rms(lambert, albedo(lambert, X, held), X, held))]
    for name, idx in (("used", use), ("all", list(range(n)))):
        shading = shared_curve(cos_i, X, idx)
        rows.append((f"albedo x shared g(theta_i), both fitted to the {name} images", rms(shading, albedo(shading, X, idx), X, held)))
    print(f"held out: {held}; target (0.8 x the first row): {0.8 * base:.5f}")
    for name, value in rows:
        print(f"{value:.5f}  {value / base:.3f}  {name}")

    a = albedo(lambert, X, use)
    residual = np.stack([X[j] - lambert[:, j, None] * a for j in held])
    predicted = np.stack([(lambert[:, j, None] * a).mean(1) for j in held])
    observed = np.stack([X[j].mean(1) for j in held])
    e = (residual ** 2).sum(2)
    shadow = (observed < 0.6 * predicted) & (predicted > 0.02)
    bright = observed > predicted + 0.03
    print(f"the first row's squared error: {e[shadow].sum() / e.sum():.3f} in cast shadows ({shadow.mean():.4f} of the "
          f"observations), {e[bright].sum() / e.sum():.3f} above the prediction ({bright.mean():.4f}); without the "
          f"shadowed observations its RMS would be {np.sqrt(e[~shadow].sum() / e.size / 3):.5f}")
    if args.map:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        image = np.zeros(mask.shape)
        image[mask] = np.sqrt(e.mean(0) / 3)
        plt.figure(figsize=(8, 5.6))
        plt.imshow(image, vmin=0, vmax=0.05, cmap="magma")
        plt.colorbar(label="held-out RMS of per-pixel Lambertian")
        plt.title(f"images {args.use} used, {len(held)} held out")
        plt.axis("off")
        plt.savefig(args.map, dpi=80, bbox_inches="tight")


if __name__ == "__main__":
    main()
