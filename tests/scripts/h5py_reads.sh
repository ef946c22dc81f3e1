#!/bin/sh
# Writes a dataset and a factorization with aptk, reads them back with h5py.
set -e
PY=/usr/bin/python3
$PY -c 'import h5py, numpy' 2>/dev/null || { echo "h5py not available: skipped"; exit 77; }
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$APTK" dataset svbrdf --width 16 --height 12 --lights 6 --views 2 -o "$dir/s.h5" -q >/dev/null
"$APTK" factor --method nmf --rank 3 --iters 20 "$dir/s.h5" -o "$dir/f.h5" -q >/dev/null
$PY - "$dir/s.h5" "$dir/f.h5" <<'PYEOF'
import sys, h5py, numpy as np
with h5py.File(sys.argv[1], "r") as s, h5py.File(sys.argv[2], "r") as f:
    x = s["svbrdf"][...]
    assert x.shape == (12, 16, 6, 2, 3) and x.dtype == np.float32, (x.shape, x.dtype)
    assert s["svbrdf"].attrs["axes"] == "y,x,light,view,channel"
    w = s["truth/weights"][...]
    assert np.allclose(w.sum(axis=2), 1.0, atol=1e-6)
    X = x.reshape(12 * 16, -1).astype(np.float64)
    W, H = f["W"][...], f["H"][...]
    err = np.linalg.norm(X - W @ H) / np.linalg.norm(X)
    assert abs(err - f.attrs["relative_error"]) < 1e-6 * max(1.0, err), (err, f.attrs["relative_error"])
    assert f.attrs["method"] == "nmf-hals"
    names = [n.decode() if isinstance(n, bytes) else n for n in s["truth/material_names"][...]]
    assert "tape overlay" in names, names
print("h5py read aptk files: ok")
PYEOF
