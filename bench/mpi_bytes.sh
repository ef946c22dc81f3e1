#!/usr/bin/env bash
# Bytes each process sends per iteration, measured on the wire: the processes
# talk over TCP on the loopback device only (--mca btl tcp,self), and the
# device's transmit counter is read around two runs that differ only in their
# iteration count, so start-up and output traffic cancel out. Compare with the
# bytes_per_iter counter of bench_distributed (docs/scaling.md).
#
#   bench/mpi_bytes.sh BUILD_DIR [PROCESSES...]      (default 2 4 8)
set -euo pipefail
build="${1:?usage: bench/mpi_bytes.sh BUILD_DIR [PROCESSES...]}"
shift
processes=("${@:-2 4 8}")
[ $# -eq 0 ] && processes=(2 4 8)
aptk="$build/cli/aptk"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$aptk" dataset svbrdf --width 96 --height 96 -q -o "$work/sv.h5" >/dev/null   # 9216 x 600
lo_tx() { awk '/^ *lo:/ { print $10 }' /proc/net/dev; }
run() {  # processes, extra arguments: prints the bytes sent
  local before after
  before=$(lo_tx)
  OMP_NUM_THREADS=1 mpirun --oversubscribe --allow-run-as-root --bind-to none --mca btl tcp,self \
    --mca btl_tcp_if_include lo -np "$1" "$aptk" factor "$work/sv.h5" -o "$work/out.h5" -q --no-pictures \
    "${@:2}" >/dev/null
  after=$(lo_tx)
  echo $((after - before))
}
echo "method processes bytes_per_process_per_iteration"
for np in "${processes[@]}"; do
  for case in "nmf --rank 16 --tol 0|iters" "acls --rank 4 --init random --constraints sum=1 --tol 0|iters" \
              "svd --rank 16 --svd-method randomized|power-iters" "kmeans --clusters 16 --tol 0|iters"; do
    args="${case%|*}"; knob="${case#*|}"
    # shellcheck disable=SC2086
    a=$(run "$np" --method $args --"$knob" 4)
    # shellcheck disable=SC2086
    b=$(run "$np" --method $args --"$knob" 12)
    echo "${args%% *} $np $(( (b - a) / 8 / np ))"
  done
done
