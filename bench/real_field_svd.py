#!/usr/bin/python3
"""The SVD of real reflectance fields through every aptk backend, against numpy.

The photometric-stereo captures (12 lights, 8-bit sRGB) of ../shared/data/photometric-stereo
(or $PS_DATA) are linearized and unfolded by numpy into pixels-inside-the-mask x (12 lights x
RGB), written as float32 by h5py, and factorized at rank 3 by numpy.linalg.svd and by
`aptk factor --method svd` with each backend: exact, Lanczos, randomized and block Krylov in memory, and
randomized and block Krylov streamed from the file (--memory 1MiB), and both in memory with
--double-sketches (the range finders' products summed in double rather than float chunks), and
the field's transpose (lights x pixels, a wide contiguous dataset) by both range finders in
memory and streamed, which sketch it through its transposed view. Prints a Markdown table: the largest
singular-value difference to numpy (relative to sigma_1), the relative error recomputed by
numpy from aptk's W and H, and seconds (aptk's own timing of the factorization; numpy's
median of 5 runs of svd on the loaded matrix).

    bench/real_field_svd.py build/cli/aptk [OUTDIR]
"""
import json, os, statistics, subprocess, sys, time

import h5py
import numpy as np

from real_fields import masked_field

aptk = sys.argv[1] if len(sys.argv) > 1 else "build/cli/aptk"
out = sys.argv[2] if len(sys.argv) > 2 else "bench-results/real-field-svd"
os.makedirs(out, exist_ok=True)


print("| object | pixels x columns | backend | max abs(sigma - numpy) / sigma_1 | rank-3 relative error (numpy recomputed) | seconds | seconds / numpy |")
print("|---|---|---|---|---|---|---|")
for obj in ["horse", "rock"]:
    X32 = masked_field(obj)
    path = f"{out}/{obj}.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("X", data=X32)
    with h5py.File(f"{out}/{obj}-wide.h5", "w") as f:
        f.create_dataset("X", data=np.ascontiguousarray(X32.T))  # contiguous: h5py's default
    X = X32.astype(np.float64)
    times = []
    for _ in range(5):
        t = time.perf_counter()
        s = np.linalg.svd(X, full_matrices=False)[1]  # with U and V, as aptk returns them
        times.append(time.perf_counter() - t)
    t_numpy = statistics.median(times)
    k = 3
    print(f"| {obj} | {X.shape[0]} x {X.shape[1]} | numpy.linalg.svd | 0 | {np.sqrt((s[k:]**2).sum() / (s**2).sum()):.12f} | {t_numpy:.4f} | 1 |")
    for label, flags in [("exact", ["--svd-method", "exact"]), ("lanczos", ["--svd-method", "lanczos"]),
                         ("randomized", ["--svd-method", "randomized"]),
                         ("randomized, streamed", ["--svd-method", "randomized", "--memory", "1MiB"]),
                         ("block Krylov", ["--svd-method", "krylov"]),
                         ("block Krylov, streamed", ["--svd-method", "krylov", "--memory", "1MiB"]),
                         ("randomized, double sketches", ["--svd-method", "randomized", "--double-sketches"]),
                         ("block Krylov, double sketches", ["--svd-method", "krylov", "--double-sketches"]),
                         ("wide, randomized", ["--svd-method", "randomized"]),
                         ("wide, randomized, streamed", ["--svd-method", "randomized", "--memory", "1MiB"]),
                         ("wide, block Krylov", ["--svd-method", "krylov"]),
                         ("wide, block Krylov, streamed", ["--svd-method", "krylov", "--memory", "1MiB"])]:
        wide = label.startswith("wide")
        result = f"{out}/{obj}-{label.replace(', ', '-')}.h5"
        j = json.loads(subprocess.run([aptk, "factor", "--method", "svd", "--rank", "3", *flags, "--json", "-q",
                                       "--no-pictures", f"{out}/{obj}-wide.h5" if wide else path, "-o", result],
                                      check=True, capture_output=True, text=True).stdout)
        with h5py.File(result) as f:
            sv, W, H = f["singular_values"][...], f["W"][...], f["H"][...]
        rel = np.linalg.norm((X.T if wide else X) - W @ H) / np.linalg.norm(X)
        print(f"| {obj} | | aptk {label} | {np.abs(sv - s[:k]).max() / s[0]:.1e} | {rel:.12f} | {j['seconds']:.4f} | {j['seconds'] / t_numpy:.2f} |")
