#!/usr/bin/env bash
# Bytes each process sends per iteration, measured on the wire: the processes
# talk over TCP on the loopback device only (--mca btl tcp,self), and the
# device's transmit counter is read around two runs that differ only in their
# iteration count, so start-up and output traffic cancel out. Printed beside the
# formula of docs/scaling.md (2 (P - 1) / P x 8 bytes x the words reduced); with
# PLOT=OUT.png also drawn (bench/plot_table from the same build).
#
#   [PLOT=OUT.png] bench/mpi_bytes.sh BUILD_DIR [PROCESSES...]      (default 2 4 8)
set -euo pipefail
build="${1:?usage: bench/mpi_bytes.sh BUILD_DIR [PROCESSES...]}"
shift
processes=("$@")
[ ${#processes[@]} -eq 0 ] && processes=(2 4 8)
aptk="$build/cli/aptk"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
n=600  # the SVBRDF below: 96 x 96 texels x (40 lights x 5 views x 3 channels)
"$aptk" dataset svbrdf --width 96 --height 96 -q -o "$work/sv.h5" >/dev/null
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
# name | aptk arguments | the flag that counts iterations | words reduced per iteration
cases=(
  "NMF_HALS_k=16|--method nmf --rank 16 --tol 0|--iters|$((16 * (n + 16) + 2))"
  "randomized_SVD_k=16|--method svd --rank 16 --svd-method randomized|--power-iters|$((n * 26 + 2 * 26 * 26))"
  "ACLS_k=4|--method acls --rank 4 --init random --constraints sum=1 --tol 0|--iters|$((4 * (4 + n) + 4))"
  "k-means_k=16|--method kmeans --clusters 16 --tol 0|--iters|$((16 * (n + 1) + 2))"
)
echo "# method processes measured_bytes formula_bytes (per process per iteration)"
for np in "${processes[@]}"; do
  for c in "${cases[@]}"; do
    IFS='|' read -r name args knob words <<<"$c"
    # shellcheck disable=SC2086
    a=$(run "$np" $args "$knob" 4)
    # shellcheck disable=SC2086
    b=$(run "$np" $args "$knob" 12)
    echo "$name $np $(( (b - a) / 8 / np )) $(( 2 * (np - 1) * 8 * words / np ))"
  done
done | tee "$work/table"
if [ -n "${PLOT:-}" ]; then
  awk '!/^#/ { print $1, $2, $3 / 1000; print $1 "_(formula)", $2, $4 / 1000 }' "$work/table" |
    "$build/bench/plot_table" "$PLOT" "Bytes each process sends per iteration, 9216 x 600 (dashed: the formula)" \
      "processes" "kB per process per iteration" --log-x
  echo "wrote $PLOT"
fi
