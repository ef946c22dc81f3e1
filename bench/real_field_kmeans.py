#!/usr/bin/python3
"""k-means of real reflectance fields against scikit-learn, from the same k-means++ centers.

The photometric-stereo captures (bench/real_fields.py) as pixels-inside-the-mask x (12 lights
x RGB), float64, clustered with k = 8 and 32: scikit-learn's KMeans(algorithm="lloyd") from
kmeans_plusplus centers, and aptk's GEMM and Hamerly assignment from the same centers (through
build/bench/aptk_peer_runner, which reads /X and /init_centers_kmeanspp). Prints iterations,
inertia and seconds per iteration (scikit-learn's fit time less nothing: the centers are given).

    bench/real_field_kmeans.py build/bench/aptk_peer_runner [OUTDIR]
"""
import json, os, statistics, subprocess, sys, time

import h5py
import numpy as np
from sklearn.cluster import KMeans, kmeans_plusplus

from real_fields import masked_field

runner = sys.argv[1] if len(sys.argv) > 1 else "build/bench/aptk_peer_runner"
out = sys.argv[2] if len(sys.argv) > 2 else "bench-results/real-field-kmeans"
os.makedirs(out, exist_ok=True)

print("| object | points x dims | k | method | iterations | inertia | s per iteration | / scikit-learn |")
print("|---|---|---|---|---|---|---|---|")
for obj in ["horse", "rock"]:
    X = masked_field(obj).astype(np.float64)
    for k in [8, 32]:
        centers, _ = kmeans_plusplus(X, k, random_state=0)
        path = f"{out}/{obj}-k{k}.h5"
        with h5py.File(path, "w") as f:
            f["X"] = X
            f["init_centers_kmeanspp"] = centers
        times = []
        for _ in range(3):
            t = time.perf_counter()
            km = KMeans(k, init=centers, n_init=1, algorithm="lloyd", max_iter=300, tol=1e-4).fit(X)
            times.append(time.perf_counter() - t)
        peer = statistics.median(times) / km.n_iter_
        print(f"| {obj} | {X.shape[0]} x {X.shape[1]} | {k} | scikit-learn lloyd | {km.n_iter_} | {km.inertia_:.9g} | {peer:.5f} | 1 |")
        for assign in ["gemm", "hamerly"]:
            j = json.loads(subprocess.run([runner, "kmeans", path, "--k", str(k), "--init", "file", "--assign", assign,
                                           "--threads", "0", "--repeats", "3"], check=True, capture_output=True,
                                          text=True).stdout)
            print(f"| {obj} | | {k} | aptk {assign} | {j['n_iter']} | {j['inertia']:.9g} | {j['per_iter_s']:.5f} | "
                  f"{j['per_iter_s'] / peer:.2f} |")
