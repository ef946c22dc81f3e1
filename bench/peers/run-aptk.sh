#!/usr/bin/env bash
# TOOLKIT_RUN wrapper for ../shared/bench-peers/run_all.sh: gets
#   <workload> <file.h5> <the peer's arguments...>
# and runs aptk's side on the same file, printing one JSON line per variant.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
runner="${APTK_PEER_RUNNER:-$here/../../build/bench/aptk_peer_runner}"
workload="$1"; file="$2"; shift 2
arg() {  # arg NAME DEFAULT: value of --NAME in the peer's arguments
  local name="$1" def="$2"
  set -- "${PEER_ARGS[@]}"
  while [ $# -gt 0 ]; do
    if [ "$1" = "--$name" ]; then echo "$2"; return; fi
    shift
  done
  echo "$def"
}
PEER_ARGS=("$@")
threads=$(arg threads 0)
case "$workload" in
  nmf)
    # Targets: the peer's final errors are not known yet; report the whole trace.
    "$runner" nmf "$file" --rank "$(arg rank 8)" --iters "$(arg iters 200)" --threads "$threads" --repeats 2 --solver hals
    "$runner" nmf "$file" --rank "$(arg rank 8)" --iters "$(arg iters 200)" --threads "$threads" --repeats 2 --solver mu
    ;;
  svd)
    for p in 10 16; do
      "$runner" svd "$file" --k "$(arg k 16)" --n-iter "$(arg n-iter 4)" --oversampling $p --threads "$threads" --repeats 3
    done
    # Block Krylov, blocks of k: q = 4 (its default; 10 products of k columns) and q = 3 (8).
    for q in 4 3; do
      "$runner" svd "$file" --k "$(arg k 16)" --method krylov --krylov-iters $q --threads "$threads" --repeats 3
    done
    "$runner" svd "$file" --k "$(arg k 16)" --method lanczos --threads "$threads" --repeats 1
    ;;
  tucker)
    "$runner" tucker "$file" --ranks "$(arg ranks 10,10,10)" --iters "$(arg iters 10)" --threads "$threads" --repeats 3
    ;;
  kmeans)
    k="${PEER_ARGS[2]}"
    for assign in hamerly gemm; do
      "$runner" kmeans "$file" --k "$k" --init file --assign $assign --threads "$threads" --repeats 3
    done
    ;;
  rbf)
    "$runner" rbf "$file" --neighbors "$(arg neighbors 0)" --epsilon "$(arg epsilon 1)" \
      --kernels "$(arg kernels thin_plate_spline,gaussian)" --threads "$threads" --repeats "$(arg repeats 3)"
    ;;
  *) echo "run-aptk.sh: no aptk side for workload '$workload'" >&2; exit 0 ;;
esac
