#!/usr/bin/python3
"""Peak memory and pass time of `aptk factor` on a float32 dataset, in memory and out of core,
and peak memory of `aptk tensor` on a float32 tensor in memory.

Writes a 200000 x 500 float32 dataset (six non-negative factors plus 5% uniform noise, 381 MiB,
as docs/performance.md's issue-17 rows), then runs SVD, PCA and NMF on it in memory and under a
--memory budget of a quarter of the data, k-means too, each in its own process, and reports the process's
peak resident set (GNU time's) against the input's size, the seconds per pass over the data,
and the time to read the file once (h5py in row blocks, from the page cache). With --disk, the
streamed runs are repeated out of core for real: in a memory cgroup (cgroup v1, as root) whose
limit, twice the budget, leaves the page cache no room for the file, so every pass reads it
from the disk, against one read of the file from the disk in the same cgroup. Then writes an
N x N x N float32 Tucker tensor (ranks 10 + 10% noise; N = 400: 244 MiB) and its float64 copy
with `aptk dataset tensor`, and runs `aptk tensor` (ST-HOSVD, HOSVD, HOOI; exact and block-Krylov
mode SVDs) on each. Needs GNU time (Debian's `time` package).

    /usr/bin/python3 bench/float32_memory.py build/cli/aptk [--rows 200000] [--cols 500] [--iters 30]
        [--tensor 400] [--only factor|tensor] [--methods svd,pca,nmf,kmeans,kmeans-gemm] [--disk]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import h5py
import numpy as np

MiB = 1 << 20


def write_dataset(path, rows, cols, rank=6, seed=0):
    rng = np.random.default_rng(seed)
    H = rng.random((rank, cols), dtype=np.float32)
    with h5py.File(path, "w") as f:
        d = f.create_dataset("X", (rows, cols), dtype="f4")
        step = 20000
        for r0 in range(0, rows, step):
            n = min(step, rows - r0)
            W = rng.random((n, rank), dtype=np.float32)
            d[r0:r0 + n] = W @ H + 0.05 * rng.random((n, cols), dtype=np.float32)


def read_once(path, block_rows=16384):
    """Seconds to read the dataset once in row blocks (the page cache warm)."""
    with h5py.File(path, "r") as f:
        d = f["X"]
        buf = np.empty((block_rows, d.shape[1]), dtype=np.float32)
        t = time.perf_counter()
        for r0 in range(0, d.shape[0], block_rows):
            n = min(block_rows, d.shape[0] - r0)
            d.read_direct(buf, np.s_[r0:r0 + n], np.s_[0:n])
        return time.perf_counter() - t


CGROUP = "/sys/fs/cgroup/memory/aptk-float32-memory"


def limited_memory(limit_bytes):
    """A preexec function that puts the child into a memory cgroup of this limit (page cache
    included), or exits saying why one cannot be made here."""
    try:
        os.makedirs(CGROUP, exist_ok=True)
        with open(os.path.join(CGROUP, "memory.limit_in_bytes"), "w") as f:
            f.write(str(limit_bytes))
    except OSError as e:
        sys.exit(f"--disk needs root and cgroup v1's memory controller at {os.path.dirname(CGROUP)}: {e}")

    def enter():
        with open(os.path.join(CGROUP, "tasks"), "w") as f:
            f.write(str(os.getpid()))
    return enter


def drop_page_cache():
    subprocess.run(["sync"], check=True)
    with open("/proc/sys/vm/drop_caches", "w") as f:
        f.write("1")


def read_from_disk(path, enter):
    """Seconds to read the file once from the disk (the page cache dropped), in the cgroup."""
    drop_page_cache()
    t = time.perf_counter()
    subprocess.run(["dd", f"if={path}", "of=/dev/null", "bs=4M"], check=True, capture_output=True, preexec_fn=enter)
    return time.perf_counter() - t


def peak_rss(cmd, preexec=None):
    """(json report, peak resident set in bytes, wall seconds) of one aptk process. GNU time
    measures it: a child forked from this (large) Python process would keep Python's
    high-water mark across exec."""
    with tempfile.NamedTemporaryFile("r") as rss:
        t = time.perf_counter()
        p = subprocess.run(["/usr/bin/time", "-f", "%M", "-o", rss.name, *cmd], capture_output=True, text=True,
                           preexec_fn=preexec)
        wall = time.perf_counter() - t
        if p.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed: {p.stderr}")
        return json.loads(p.stdout), int(rss.read().split()[-1]) * 1024, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("aptk")
    ap.add_argument("--rows", type=int, default=200000)
    ap.add_argument("--cols", type=int, default=500)
    ap.add_argument("--iters", type=int, default=30, help="NMF iterations")
    ap.add_argument("--keep", help="write the dataset here and keep it")
    ap.add_argument("--tensor", type=int, default=400, help="side of the float32 tensor")
    ap.add_argument("--only", choices=["factor", "tensor"], help="run one part")
    ap.add_argument("--methods", default="svd,pca,nmf,kmeans,kmeans-gemm",
                    help="factorizations to run (also svd-double-sketches)")
    ap.add_argument("--disk", action="store_true", help="also stream from the disk, in a memory cgroup (root)")
    args = ap.parse_args()
    if args.only != "tensor":
        try:
            factor_rows(args)
        finally:
            if args.disk and os.path.isdir(CGROUP):
                os.rmdir(CGROUP)  # empty once its processes have exited
    if args.only != "factor":
        tensor_rows(args)


def tensor_rows(args):
    n = args.tensor
    with tempfile.TemporaryDirectory() as tmp:
        print(f"\ntensor {n} x {n} x {n}, ranks 10,10,10, noise 0.1: float32 {n ** 3 * 4 / MiB:.0f} MiB")
        print("| stored as | method | mode SVD | peak RSS | peak / float32 input | seconds | rel. error |")
        print("|---|---|---|---|---|---|---|")
        for dtype in ("float32", "float64"):
            data = os.path.join(tmp, f"T-{dtype}.h5")
            subprocess.run([args.aptk, "dataset", "tensor", "--shape", f"{n},{n},{n}", "--ranks", "10,10,10",
                            "--noise", "0.1", "-q", "-o", data] + (["--float64"] if dtype == "float64" else []),
                           check=True)
            for method, mode_svd in [("sthosvd", "exact"), ("sthosvd", "krylov"), ("hosvd", "exact"),
                                     ("hosvd", "krylov"), ("hooi", "exact")]:
                cmd = [args.aptk, "tensor", "--ranks", "10,10,10", "--method", method, "--mode-svd", mode_svd,
                       "--sweeps", "5", "--json", "-q", "--no-pictures", data, "-o", os.path.join(tmp, "m.h5")]
                j, rss, wall = peak_rss(cmd)
                print(f"| {dtype} | {method} | {mode_svd} | {rss / MiB:.0f} MiB | {rss / (n ** 3 * 4):.2f} | "
                      f"{j['seconds']:.3f} | {j['relative_error']:.9f} |", flush=True)
            os.remove(data)


def factor_rows(args):

    with tempfile.TemporaryDirectory() as tmp:
        data = args.keep or os.path.join(tmp, "X.h5")
        if not os.path.exists(data):
            write_dataset(data, args.rows, args.cols)
        input_bytes = args.rows * args.cols * 4
        budget = input_bytes // 4
        read_s = min(read_once(data) for _ in range(3))
        enter = limited_memory(2 * budget) if args.disk else None
        disk_s = min(read_from_disk(data, enter) for _ in range(2)) if args.disk else None
        print(f"input {args.rows} x {args.cols} float32 = {input_bytes / MiB:.0f} MiB; "
              f"one read from the page cache {read_s:.3f} s ({input_bytes / read_s / 1e9:.2f} GB/s); "
              f"budget {budget / MiB:.0f} MiB" + (f"; one read from the disk {disk_s:.3f} s "
                                                  f"({input_bytes / disk_s / 1e9:.2f} GB/s), in a cgroup of "
                                                  f"{2 * budget / MiB:.0f} MiB" if disk_s else ""))
        print("| method | where | peak RSS | peak / input | factor s | passes | s per pass | pass / read | rel. error |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name, method, extra, passes_of in [
            # reads of X: G = X^T X applied to the sketch and once per power iteration (one read
            # each, both products per block), the Rayleigh-Ritz projection, U = X V, ||X||^2
            # (PCA: and the mean)
            ("svd", "svd", ["--rank", "16", "--svd-method", "randomized"], lambda j: (1 + 4) + 1 + 1 + 1),
            # the same with the range finder's products summed in double (the default sums float32
            # data's sketches in float chunks)
            ("svd-double-sketches", "svd", ["--rank", "16", "--svd-method", "randomized", "--double-sketches"],
             lambda j: (1 + 4) + 1 + 1 + 1),
            ("pca", "pca", ["--rank", "16", "--svd-method", "randomized"], lambda j: (1 + 4) + 1 + 1 + 2),
            ("nmf", "nmf", ["--rank", "6", "--iters", str(args.iters), "--tol", "0"], lambda j: 2 * j["iterations"]),
            # one pass per iteration (Hamerly's reads only the points its bounds leave in doubt), plus
            # the column moments and the final assignment (k-means++ seeding is in init_seconds)
            ("kmeans", "kmeans", ["--clusters", "8", "--iters", str(args.iters), "--tol", "0"],
             lambda j: j["iterations"] + 2),
            ("kmeans-gemm", "kmeans", ["--clusters", "8", "--assign", "gemm", "--iters", str(args.iters), "--tol", "0"],
             lambda j: j["iterations"] + 2),
        ]:
            if name not in args.methods.split(","):
                continue
            runs = [("in memory", [], None, read_s), ("streamed", ["--memory", str(budget)], None, read_s)]
            if args.disk:
                runs.append(("streamed from the disk", ["--memory", str(budget)], enter, disk_s))
            for where, memory, preexec, one_read in runs:
                out = os.path.join(tmp, f"{method}.h5")
                cmd = [args.aptk, "factor", "--method", method, *extra, *memory, "--json", "-q", "--no-pictures",
                       data, "-o", out]
                if preexec:
                    drop_page_cache()
                j, rss, wall = peak_rss(cmd, preexec)
                passes = passes_of(j)
                seconds = j["seconds"] - j.get("init_seconds", 0) if method in ("nmf", "kmeans") else j["seconds"]
                per_pass = seconds / passes
                print(f"| {name} | {where} | {rss / MiB:.0f} MiB | {rss / input_bytes:.2f} | {seconds:.2f} | "
                      f"{passes} | {per_pass:.3f} | {per_pass / one_read:.2f} | {j['relative_error']:.6f} |", flush=True)


if __name__ == "__main__":
    main()
