#!/usr/bin/env bash
# H-matrices against H2Lib on one core, same points, vectors and exact products (issue 24):
# setup, storage, products and peak memory at eps 1e-4 and at H2Lib's measured error, for
# H-matrices and for H²-matrices (nested bases); then
# H-LU, H-Cholesky and GMRES + H-LU on exp(-r/0.1) + 0.01 I, and the truncated product H H.
# Prints the JSON lines to $OUT
# and the tables (bench/peers/hmatrix_table.py).
#   H2LIB_PEER=.../h2lib_peer        ../shared/bench-peers/h2lib_peer.c, built as its header says
#   H2LIB_LU_PEER=.../h2lib_lu_peer  optional: the same harness with lrdecomp/choldecomp_hmatrix
#                                    and addmul_hmatrix (usage: n eps_build kernel shift eps_lu
#                                    lu|cholesky|product)
#   DATA=dir                         exact products are cached there (made on the first run)
#   SIZES="16384 65536"
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
runner="${APTK_PEER_RUNNER:-$here/../../build/bench/aptk_peer_runner}"
: "${H2LIB_PEER:?set H2LIB_PEER to the built h2lib_peer}"
data="${DATA:-hmatrix-peer-data}"
out="${OUT:-hmatrix-peers.jsonl}"
sizes="${SIZES:-16384 65536}"
mkdir -p "$data"
: > "$out"
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
field() { /usr/bin/python3 -c "import json,sys; print(json.loads(sys.argv[1])[sys.argv[2]])" "$1" "$2"; }
for n in $sizes; do
  for k in cauchy exp; do
    prefix="$data/${k}_$n"
    [ -f "$prefix.X.bin" ] || "$H2LIB_PEER" "$n" 1e-4 "$k" aca "dump=$prefix" "cache=$data" > /dev/null
    "$H2LIB_PEER" "$n" 1e-4 "$k" aca "cache=$data" >> "$out"
    coarse=$("$H2LIB_PEER" "$n" 1e-4 "$k" aca coarsen=1 "cache=$data")
    echo "$coarse" >> "$out"
    h2lib_h2=$("$H2LIB_PEER" "$n" 1e-4 "$k" h2 "cache=$data")
    echo "$h2lib_h2" >> "$out"
    "$runner" hmatrix "$prefix" --kernel "$k" --eps 1e-4 --coarsen 0 --threads 1 >> "$out"
    ours=$("$runner" hmatrix "$prefix" --kernel "$k" --eps 1e-4 --coarsen 1 --threads 1)
    echo "$ours" >> "$out"
    # At H2Lib's coarsened error: scale eps by the ratio of the measured errors.
    eps=$(/usr/bin/python3 -c "print('%.3g' % (1e-4 * $(field "$coarse" err_max) / $(field "$ours" err_max)))")
    "$runner" hmatrix "$prefix" --kernel "$k" --eps "$eps" --coarsen 1 --threads 1 | sed 's/"lib":"aptk"/"lib":"aptk","matched":true/' >> "$out"
    # H² bases from an H-matrix built 4x finer (its own error then adds little): at 1e-4, then
    # at H2Lib's H² error (two rescalings of the tolerance by the ratio of the measured errors).
    h2=$("$runner" hmatrix "$prefix" --kernel "$k" --eps 2.5e-5 --coarsen 0 --h2 1e-4 --threads 1)
    echo "$h2" >> "$out"
    e2=1e-4
    for step in 1 2; do
      e2=$(/usr/bin/python3 -c "print('%.3g' % ($e2 * $(field "$h2lib_h2" err_max) / $(field "$h2" err_max)))")
      h2=$("$runner" hmatrix "$prefix" --kernel "$k" --eps "$(/usr/bin/python3 -c "print('%.3g' % ($e2 / 4))")" --coarsen 0 \
             --h2 "$e2" --threads 1)
    done
    echo "$h2" | sed 's/"lib":"aptk"/"lib":"aptk","matched":true/' >> "$out"
  done
  prefix="$data/exp_$n"
  for e in 1e-4 1e-6; do
    for kind in lu cholesky; do
      if [ -n "${H2LIB_LU_PEER:-}" ]; then "$H2LIB_LU_PEER" "$n" 1e-6 exp 0.01 "$e" "$kind" >> "$out" || true; fi
      "$runner" hmatrix-lu "$prefix" --kernel exp --eps 1e-6 --shift 0.01 --lu-eps "$e" --solver "$kind" --threads 1 --repeats 5 >> "$out"
    done
  done
  "$runner" hmatrix-lu "$prefix" --kernel exp --eps 1e-6 --shift 0.01 --lu-eps 1e-4 --solver gmres --threads 1 >> "$out"
  # The truncated product H H on H's blocks (H-arithmetic), at 1e-4.
  if [ -n "${H2LIB_LU_PEER:-}" ]; then "$H2LIB_LU_PEER" "$n" 1e-6 exp 0 1e-4 product >> "$out" || true; fi
  "$runner" hmatrix-lu "$prefix" --kernel exp --eps 1e-6 --shift 0 --lu-eps 1e-4 --solver product --threads 1 >> "$out"
done
/usr/bin/python3 "$here/hmatrix_table.py" "$out"
