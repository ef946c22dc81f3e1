#!/usr/bin/python3
"""Dual photography on a transport path-traced by Blender Cycles (an independent renderer),
next to aptk's analytic scene, at the CLI's defaults and at a fixed exposure of 1 s, and the
same Cycles scene seen by an RGB camera (--colour: one transport per channel), and a picture
of the Cycles dual image with and without the least-squares refit (OUTDIR/dual-refit.png).

The Cycles transport (scripts/blender/transport.py: one render per projector pixel, a
textured floor and wall, a glossy sphere and a box, shadows and interreflection) is rendered
once into OUTDIR and reused. For each scene and exposure setting it runs
`aptk acquire dual --device sim:SCENE.h5` and prints a Markdown table: the patterns as a
share of brute force, how much of the sensor the floodlit scene used, and the primal, dual
and relighting errors against the rendered truth.

    bench/rendered_transport.py build/cli/aptk [OUTDIR] [--projector 24 --camera 48 --samples 256]
"""
import json, os, subprocess, sys

from cycles_renders import command_line, render

aptk, outdir, size = command_line("bench-results/rendered-transport",
                                  {"--projector": "24", "--camera": "48", "--samples": "256"})
cycles = os.path.join(outdir, f"cycles-p{size['--projector']}-c{size['--camera']}-s{size['--samples']}.h5")
render(cycles, size)
cycles_rgb = cycles.replace("cycles-", "cycles-rgb-")
render(cycles_rgb, size, "--colour")
analytic = os.path.join(outdir, "analytic.h5")
if not os.path.exists(analytic):
    p, c = size["--projector"], size["--camera"]
    subprocess.run([aptk, "dataset", "scene", "--projector", f"{p}x{p}", "--camera", f"{c}x{c}", "-q", "-o", analytic],
                   check=True)

print("| scene | exposure | patterns (% of brute force) | flood's fill of the sensor | primal error | dual error | relighting error |")
print("|---|---|---|---|---|---|---|")
for name, scene in (("Cycles (path-traced)", cycles), ("Cycles, RGB camera", cycles_rgb),
                    ("aptk dataset scene", analytic)):
    for label, flags in (("metered (default)", []), ("fixed 1 s (--exposure-time 1)", ["--exposure-time", "1"])):
        out = os.path.join(outdir, "T.h5")
        r = subprocess.run([aptk, "acquire", "dual", "--device", "sim:" + scene, *flags, "--json", "-q", "--no-pictures",
                            "-o", out], check=True, capture_output=True, text=True)
        j = json.loads(r.stdout)
        print(f"| {name} | {label} | {j['patterns']} ({100 * j['fraction_of_brute_force']:.1f}%) | "
              f"{100 * j['signal_fill']:.1f}% | {100 * j['primal_error_vs_truth']:.2f}% | "
              f"{100 * j['dual_error_vs_truth']:.2f}% | {100 * j['relight_error_vs_truth']:.2f}% |")

# The dual image of the gray Cycles transport: rendered, the paper's even split, the refit,
# and each one's error, on one display scale (OUTDIR/dual-refit.png).
import h5py, numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def dual_image(path):
    g = h5py.File(path)["transport"]
    w, h = (int(v) for v in g.attrs["projector_size"])
    if "T" in g:
        return g["T"][()].sum(0).reshape(h, w)
    d = np.zeros(w * h)
    np.add.at(d, g["indices"][()], g["data"][()])
    return d.reshape(h, w)


truth = dual_image(cycles)
images = {}
for label, flags in (("even split (--no-refit)", ["--no-refit"]), ("refit (default)", [])):
    out = os.path.join(outdir, "T.h5")
    subprocess.run([aptk, "acquire", "dual", "--device", "sim:" + cycles, *flags, "-q", "--no-pictures", "-o", out],
                   check=True)
    images[label] = dual_image(out)
fig, ax = plt.subplots(2, 3, figsize=(9, 6.4))
top = np.percentile(truth, 99)  # the sphere's highlight clips; the rest stays visible
ax[0, 0].imshow(truth, cmap="gray", vmin=0, vmax=top)
ax[0, 0].set_title("rendered (Cycles)")
worst = max(np.abs(m - truth).max() for m in images.values())
for i, (label, m) in enumerate(images.items()):
    ax[0, i + 1].imshow(m, cmap="gray", vmin=0, vmax=top)
    ax[0, i + 1].set_title(label)
    e = np.linalg.norm(m - truth) / np.linalg.norm(truth)
    ax[1, i + 1].imshow(m - truth, cmap="RdBu_r", vmin=-worst, vmax=worst)
    ax[1, i + 1].set_title(f"error, {100 * e:.2f}% of the image")
ax[1, 0].axis("off")
ax[1, 0].text(0.0, 0.5, "dual images (seen from the\nprojector, lit from the camera),\n"
              "24 x 24 projector pixels;\nerrors on one scale (red: too bright)", fontsize=10)
for a in ax.flat:
    a.set_xticks([])
    a.set_yticks([])
fig.tight_layout()
fig.savefig(os.path.join(outdir, "dual-refit.png"), dpi=80)
print(f"\nwrote {os.path.join(outdir, 'dual-refit.png')}")
