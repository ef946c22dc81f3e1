#!/usr/bin/python3
"""Tucker decompositions of real reflectance fields through every aptk variant, against numpy.

The photometric-stereo captures (12 lights, 8-bit sRGB) of ../shared/data/photometric-stereo
(or $PS_DATA) are linearized into a y x x x light x channel tensor (340 x 512 x 12 x 3), written
as float32 by h5py, and decomposed at ranks (40, 40, 6, 3) (or --ranks) by numpy's HOSVD (eigenvectors of each
unfolding's Gram matrix, in float64 from the same float32 values) and by `aptk tensor`: HOSVD,
ST-HOSVD and HOOI with exact (Gram) mode SVDs, and HOSVD and ST-HOSVD with block Krylov mode
SVDs (the randomized HOSVD). Prints a Markdown table: the relative error (numpy recomputed from
aptk's core and factors), its difference to numpy's HOSVD, and seconds (aptk's own timing;
numpy's median of 3 runs).

    bench/real_field_tucker.py build/cli/aptk [OUTDIR] [--ranks 40,40,6,3]
"""
import json, os, statistics, subprocess, sys, time

import h5py
import numpy as np

from real_fields import images

args = sys.argv[1:]
ranks = (40, 40, 6, 3)
if "--ranks" in args:
    i = args.index("--ranks")
    ranks = tuple(int(v) for v in args[i + 1].split(","))
    del args[i:i + 2]
aptk = args[0] if len(args) > 0 else "build/cli/aptk"
out = args[1] if len(args) > 1 else "bench-results/real-field-tucker"
os.makedirs(out, exist_ok=True)


def unfold(T, n):
    return np.moveaxis(T, n, 0).reshape(T.shape[n], -1)


def project(T, Us, transpose=True):
    for n, U in enumerate(Us):
        T = np.moveaxis(np.tensordot(U.T if transpose else U, T, axes=(1, n)), 0, n)
    return T


def numpy_hosvd(T):
    Us = []
    for n, r in enumerate(ranks):
        A = unfold(T, n)
        w, V = np.linalg.eigh(A @ A.T)
        Us.append(V[:, ::-1][:, :r])
    return project(T, Us), Us


def rel_err(T, core, Us):
    return float(np.linalg.norm(T - project(core, Us, transpose=False)) / np.linalg.norm(T))


print(f"ranks {ranks}")
print("| object | tensor | method | mode SVD | relative error | minus numpy HOSVD's | seconds | seconds / numpy |")
print("|---|---|---|---|---|---|---|---|")
for obj in ["horse", "rock"]:
    T32 = images(obj).astype(np.float32)  # y, x, light, channel
    path = os.path.join(out, f"{obj}.h5")
    with h5py.File(path, "w") as f:
        d = f.create_dataset("field", data=T32)
        d.attrs["axes"] = "y,x,light,channel"
    T = T32.astype(np.float64)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        core, Us = numpy_hosvd(T)
        times.append(time.perf_counter() - t)
    ref_s = statistics.median(times)
    ref = rel_err(T, core, Us)
    shape = "x".join(map(str, T.shape))
    print(f"| {obj} | {shape} float32 | numpy HOSVD | Gram + eigh | {ref:.9f} | 0 | {ref_s:.3f} | 1 |", flush=True)
    for method, mode_svd in [("hosvd", "exact"), ("hosvd", "krylov"), ("sthosvd", "exact"), ("sthosvd", "krylov"),
                             ("hooi", "exact")]:
        model = os.path.join(out, f"{obj}-{method}-{mode_svd}.h5")
        p = subprocess.run([aptk, "tensor", path, "--ranks", ",".join(map(str, ranks)), "--method", method,
                            "--mode-svd", mode_svd, "--json", "-q", "--no-pictures", "-o", model],
                           capture_output=True, text=True)
        if p.returncode != 0:
            sys.exit(p.stderr)
        j = json.loads(p.stdout)
        with h5py.File(model) as f:
            err = rel_err(T, f["core"][...], [f[f"factors/{n}"][...] for n in range(4)])
        print(f"| {obj} | {shape} float32 | {method} | {mode_svd} | {err:.9f} | {err - ref:+.1e} | "
              f"{j['seconds']:.3f} | {j['seconds'] / ref_s:.2f} |", flush=True)
