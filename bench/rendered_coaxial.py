#!/usr/bin/python3
"""Inverse light transport and symmetric photography on a coaxial transport path-traced by
Blender Cycles (an independent renderer), against ground truth that the renderer gives:
the same scene rendered with direct light only.

scripts/blender/transport.py --coaxial renders the scene of bench/rendered_transport.py with
the projector at the camera's centre of projection (one projector pixel per camera pixel), once
with 6 bounces (T) and once with none (T_direct: the truth of interreflection cancellation).
Into OUTDIR, reused when present. Then, printing Markdown tables:

1. `aptk separate interreflections T.h5`: the direct and interreflected parts of the floodlit
   image against T_direct 1 and (T - T_direct) 1, and diag(A1) against diag(T_direct);
2. `aptk acquire symmetric --device sim:T.h5` at the CLI's defaults, over the simulated
   camera's noise seeds 0 to 4: patterns against brute force, and the errors against the
   rendered T, next to how far T is from symmetric (the renderer's noise: no symmetric
   estimate can come closer to T than (T + T^T) / 2 does);
3. `aptk compensate T.h5 --target flat.pfm`: the pattern that makes the textured, interreflecting
   scene look uniform, its predicted image's error against the target, next to the floodlit
   image's (the best-scaled uniform pattern);
4. the scene rendered in colour (--colour: a red sphere, a blue box), one symmetric transport
   per channel, measured by `aptk acquire symmetric` at its defaults as in 2;
5. `aptk separate interreflections` of the colour transport, channel by channel, against the
   colour scene rendered with direct light only: of the rendered T and of the one symmetric
   photography acquired in 4 (seed 0).

    bench/rendered_coaxial.py build/cli/aptk [OUTDIR] [--camera 32 --samples 1024]

At 1024 samples the four renders take about an hour and a half on 2 cores (they are kept in OUTDIR).
"""
import json, os, subprocess, sys

import h5py
import numpy as np

from cycles_renders import command_line, render

aptk, outdir, size = command_line("bench-results/rendered-coaxial", {"--camera": "32", "--samples": "1024"})
stem = os.path.join(outdir, f"coaxial-c{size['--camera']}-s{size['--samples']}")
full, direct = stem + ".h5", stem + "-direct.h5"
colour = os.path.join(outdir, f"coaxial-rgb-c{size['--camera']}-s{size['--samples']}.h5")
colour_direct = colour[:-3] + "-direct.h5"
render(full, size, "--coaxial", "--bounces", "6")
render(direct, size, "--coaxial", "--bounces", "0")
render(colour, size, "--coaxial", "--colour", "--bounces", "6")
render(colour_direct, size, "--coaxial", "--colour", "--bounces", "0")


def run(*cmd):
    out = subprocess.run([aptk, *cmd, "--json", "-q"], check=True, capture_output=True, text=True).stdout
    return json.loads(out) if out.strip() else {}


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


T = h5py.File(full)["/transport/T"][...].astype(float)
D = h5py.File(direct)["/transport/T"][...].astype(float)
n = T.shape[0]
L, Ld = T.sum(axis=1), D.sum(axis=1)

print(f"Coaxial Cycles transport, {n} pixels; the direct render's diagonal holds "
      f"{np.trace(D) / D.sum():.1%} of its light, the full render's {np.trace(T) / T.sum():.1%}.\n")
sep = os.path.join(outdir, "sep.h5")
run("separate", "interreflections", full, "-o", sep)
with h5py.File(sep) as f:
    d1, ind, a1 = f["direct"][...].ravel(), f["indirect"][...].ravel(), f["direct_transport"][...].ravel()
print("| quantity | aptk (inverse transport of T) | rendered truth | relative error |")
print("|---|---|---|---|")
print(f"| interreflected share of the floodlit image | {ind.sum() / L.sum():.4f} | {1 - Ld.sum() / L.sum():.4f} | |")
# For the flood image, C1 T 1 = 1 / diag(T^-1) = diag(A1), and T_direct is diagonal: one check.
print(f"| direct image of the flood, C1 T 1 against T_direct 1 (also diag(A1) against diag(T_direct): "
      f"{rel(a1, np.diag(D)):.4f}) | | | {rel(d1, Ld):.4f} |")
print(f"| interreflected image, (I - C1) T 1 against (T - T_direct) 1 | | | {rel(ind, L - Ld):.4f} |")


def asymmetry(T):
    """||T - T^T|| / (2 ||T||) per channel, and the flood's error of (T + T^T) / 2 against T."""
    n = T.shape[1]
    out = []
    for k in range(T.shape[0] // n):
        t = T[k * n:(k + 1) * n]
        sym = 0.5 * (t + t.T)
        out.append((float(np.linalg.norm(t - t.T) / (2 * np.linalg.norm(t))), rel(sym.sum(axis=1), t.sum(axis=1))))
    return out


def symmetric_rows(label, transport, seeds=range(5)):
    rows = []
    for seed in seeds:
        acq = os.path.join(outdir, f"symmetric-{label}-seed{seed}.h5")
        s = run("acquire", "symmetric", "--device", f"sim:{transport}", "--seed", str(seed), "-o", acq)
        rows.append(f"| {label}, seed {seed} | {s['patterns']} ({s['fraction_of_brute_force']:.1%}) | {s['signal_fill']:.1%} | "
                    f"{s['relight_error_vs_truth']:.2%} | {s['primal_error_vs_truth']:.2%} | {s['dual_error_vs_truth']:.2%} | "
                    f"{s['frobenius_error_vs_truth']:.2%} |")
    return rows


(a, floor), = asymmetry(T)
print(f"\nThe render's own asymmetry: ||T - T^T|| / (2 ||T||) = {a:.2%}; (T + T^T) / 2 relights the flood "
      f"{floor:.2%} away from T.\n")
print("| aptk acquire symmetric (defaults) | patterns (% of brute force) | flood's fill | relighting | primal | dual | Frobenius |")
print("|---|---|---|---|---|---|---|")
print("\n".join(symmetric_rows("grey", full)))

# Radiometric compensation: a uniform image at half the floodlit image's median, on a
# checkered floor and wall with a sphere, a box and their interreflections.
side = int(round(np.sqrt(n)))
target = np.full((side, side), 0.5 * np.median(L), dtype=np.float32)
flat = os.path.join(outdir, "flat.pfm")
with open(flat, "wb") as f:  # PFM: bottom row first, little-endian (negative scale)
    f.write(f"Pf\n{side} {side}\n-1.0\n".encode())
    f.write(target[::-1].astype("<f4").tobytes())
pattern = os.path.join(outdir, "compensated.pfm")
c = run("compensate", full, "--target", flat, "-o", pattern)
with open(pattern, "rb") as f:
    header = [f.readline() for _ in range(3)]
    w, h = map(int, header[1].split())
    channels = 3 if header[0].strip() == b"PF" else 1
    p = np.frombuffer(f.read(), dtype="<f4" if float(header[2]) < 0 else ">f4").reshape(h, w, channels)
    p = p[::-1].mean(axis=2).ravel()  # grey: every channel the same pattern
t = target.ravel().astype(float)
best_flat = float(L @ t / (L @ L))  # the uniform pattern that fits the target best
print("\n| compensation (target: uniform, half the flood's median) | relative error against the target | pattern range |")
print("|---|---|---|")
print(f"| uniform pattern {best_flat:.3f} (no compensation) | {rel(best_flat * L, t):.4f} | {best_flat:.3f} |")
print(f"| aptk compensate (bounds 0..1) | {rel(T @ p, t):.4f} | {p.min():.3f} .. {p.max():.3f} |")
print(f"\n(aptk compensate's own report: {json.dumps({k: c[k] for k in c if k not in ('pictures', 'output')})})")

C = h5py.File(colour)["/transport/T"][...].astype(float)
print(f"\nIn colour ({C.shape[0]} x {C.shape[1]}): the render's asymmetry per channel " +
      ", ".join(f"{a:.2%} (flood {f:.2%})" for a, f in asymmetry(C)) + ".\n")
print("| aptk acquire symmetric (defaults) | patterns (% of brute force) | flood's fill | relighting | primal | dual | Frobenius |")
print("|---|---|---|---|---|---|---|")
print("\n".join(symmetric_rows("colour", colour)))

# Inverse light transport per channel: the direct part of each channel's flood image against
# the direct-only render, for the rendered T and for the H-matrix acquired from it (seed 0).
CD = h5py.File(colour_direct)["/transport/T"][...].astype(float)
LC, LCd = C.sum(axis=1), CD.sum(axis=1)
nc = C.shape[1]
print("\n| aptk separate interreflections, colour | channel | interreflected share (truth) | direct image error | "
      "interreflected image error |")
print("|---|---|---|---|---|")
for label, transport in (("rendered T", colour), ("acquired (seed 0)", os.path.join(outdir, "symmetric-colour-seed0.h5"))):
    sep = os.path.join(outdir, "sep-rgb.h5")
    run("separate", "interreflections", transport, "-o", sep)
    with h5py.File(sep) as f:
        d1, ind = f["direct"][...].reshape(3, nc), f["indirect"][...].reshape(3, nc)
    for k, name in enumerate(("red", "green", "blue")):
        l, ld = LC[k * nc:(k + 1) * nc], LCd[k * nc:(k + 1) * nc]
        print(f"| {label} | {name} | {ind[k].sum() / l.sum():.4f} ({1 - ld.sum() / l.sum():.4f}) | {rel(d1[k], ld):.4f} | "
              f"{rel(ind[k], l - ld):.4f} |")
