#!/usr/bin/env bash
# Strong scaling of bench_distributed on one machine: 1 process with 1 thread,
# 2 processes with 1 thread each, and 1 process with 2 threads, in interleaved
# rounds (a shared machine's load drifts), keeping each configuration's fastest
# round. Prints a markdown table (docs/scaling.md).
#
#   bench/mpi_strong.sh BUILD_DIR [ROUNDS]      (default 3)
set -euo pipefail
build="${1:?usage: bench/mpi_strong.sh BUILD_DIR [ROUNDS]}"
rounds="${2:-3}"
bench="$build/bench/bench_distributed"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
run() {  # name processes threads binding
  env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE OMP_NUM_THREADS="$3" OMP_WAIT_POLICY=PASSIVE \
    mpirun --oversubscribe --allow-run-as-root --bind-to "$4" -np "$2" "$bench" --benchmark_filter=Strong \
    --benchmark_format=json --benchmark_out="$work/$1-$r.json" >/dev/null
}
for r in $(seq "$rounds"); do
  run p1t1 1 1 core
  run p2t1 2 1 core
  run p1t2 1 2 none
done
/usr/bin/python3 - "$work" "$rounds" <<'PY'
import json, sys
work, rounds = sys.argv[1], int(sys.argv[2])
best = {}
for config in ("p1t1", "p2t1", "p1t2"):
    for r in range(1, rounds + 1):
        for b in json.load(open(f"{work}/{config}-{r}.json"))["benchmarks"]:
            key = (b["name"].split("/iterations")[0].rsplit("/", 1)[0], config)
            best[key] = min(best.get(key, float("inf")), b["real_time"])
names = sorted({k[0] for k in best}, key=lambda n: [k[0] for k in best].index(n))
print(f"fastest of {rounds} interleaved rounds, ms")
print("| benchmark | 1 process | 2 processes | speed-up | 1 process, 2 threads | speed-up |")
print("|---|---|---|---|---|---|")
for n in names:
    a, b, c = best[(n, "p1t1")], best[(n, "p2t1")], best[(n, "p1t2")]
    print(f"| {n} | {a:.1f} | {b:.1f} | {a / b:.2f} | {c:.1f} | {a / c:.2f} |")
PY
