"""Factorizations from numpy: planted truth, every memory layout, equality with the CLI,
progress, cancellation and Ctrl-C."""
import signal

import h5py
import numpy as np
import pytest

import aptk
from conftest import run


def planted(m=400, n=60, k=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.random((m, k)) @ rng.random((k, n))


def test_nmf_recovers_a_planted_nonnegative_factorization():
    X = planted()
    f = aptk.nmf(X, rank=4, max_iterations=500, tolerance=1e-9)
    assert f.W.shape == (400, 4) and f.H.shape == (4, 60)
    assert f.summary["usable"] and f.summary["method"] == "nmf-hals"
    assert f.relative_error(X) < 1e-3
    assert f.history.shape[1] == 4 and f.history.shape[0] == f.summary["iterations"]


@pytest.mark.parametrize("order", ["C", "F"])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_every_layout_gives_the_same_svd(order, dtype):
    X = planted(seed=1)
    ref = aptk.svd(X, rank=3)
    f = aptk.svd(np.array(X, dtype=dtype, order=order), rank=3)
    tol = 1e-12 if dtype == np.float64 else 1e-6
    np.testing.assert_allclose(f.singular_values, ref.singular_values, rtol=tol)
    assert f.summary["options"]["rank"] == "3"


@pytest.mark.parametrize("order", ["C", "F"])
def test_float32_arrays_stay_float32_and_give_the_double_result(order):
    # float32 entries are exact in double and aptk sums in double: NMF and k-means of a float32
    # array (used where it lies) agree with the same values as float64.
    rng = np.random.default_rng(5)
    X32 = np.array(planted(seed=6) + 0.01 * rng.random((400, 60)), dtype=np.float32, order=order)
    X64 = X32.astype(np.float64)
    a, b = aptk.nmf(X32, rank=4, max_iterations=30), aptk.nmf(X64, rank=4, max_iterations=30)
    np.testing.assert_allclose(a.W, b.W, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.H, b.H, rtol=1e-9, atol=1e-12)
    k32, k64 = aptk.kmeans(X32, clusters=5, seed=1), aptk.kmeans(X64, clusters=5, seed=1)
    np.testing.assert_array_equal(k32.labels, k64.labels)
    np.testing.assert_allclose(k32.inertia, k64.inertia, rtol=1e-12)
    with pytest.raises(ValueError, match="negative"):
        aptk.nmf(-X32, rank=2)
    bad = X32.copy()
    bad[3, 4] = np.inf
    with pytest.raises(ValueError, match=r"entry \(3, 4\) is inf, expected finite values"):
        aptk.nmf(bad, rank=2)


@pytest.mark.parametrize("method", ["randomized", "krylov"])
def test_float32_svd_sketches_in_float_and_can_sum_in_double(method):
    # float_sketches (the default) sums a float32 array's range-finder products in float chunks:
    # singular values within the data's own precision of the float64 copy's; False sums in
    # double and gives the float64 copy's result exactly.
    rng = np.random.default_rng(11)
    X32 = np.array(planted(m=2000, n=80, k=6, seed=12) + 1e-3 * rng.standard_normal((2000, 80)), dtype=np.float32)
    X64 = X32.astype(np.float64)
    ref = aptk.svd(X64, rank=6, svd_method=method)
    exact = aptk.svd(X32, rank=6, svd_method=method, float_sketches=False)
    np.testing.assert_array_equal(exact.singular_values, ref.singular_values)
    sketched = aptk.svd(X32, rank=6, svd_method=method)
    assert sketched.summary["options"]["float_sketches"] == "true"
    assert np.abs(sketched.singular_values - ref.singular_values).max() < 6e-8 * ref.singular_values[0]


def test_pca_and_svd_agree_with_numpy():
    X = planted(seed=2) + 0.01 * np.random.default_rng(3).standard_normal((400, 60))
    s = np.linalg.svd(X - X.mean(axis=0), compute_uv=False)
    p = aptk.pca(X, rank=5, svd_method="lanczos")
    np.testing.assert_allclose(p.singular_values, s[:5], rtol=1e-10)
    np.testing.assert_allclose(p.mean, X.mean(axis=0), rtol=1e-12)
    assert p.summary["options"]["svd_method"] == "lanczos"
    auto = aptk.svd(X, rank=5)
    assert auto.summary["options_used"]["svd_method"] == "exact"  # auto resolved


def test_kmeans_and_acls():
    rng = np.random.default_rng(4)
    centres = rng.random((3, 8)) * 10
    labels = rng.integers(0, 3, 300)
    X = centres[labels] + 0.01 * rng.standard_normal((300, 8))
    k = aptk.kmeans(X, clusters=3, restarts=3)
    assert len(set(zip(k.labels, labels))) == 3  # the same partition
    W = rng.dirichlet(np.ones(3), 200)
    H = rng.random((3, 30))
    a = aptk.acls(W @ H, rank=3, constraints="sum=1", max_iterations=300, tolerance=1e-10)
    np.testing.assert_allclose(a.W.sum(axis=1), 1, atol=1e-9)
    assert a.relative_error(W @ H) < 1e-4


def test_nmf_equals_the_cli_on_the_same_file(data, tmp_path):
    run("factor", "--method", "nmf", "--rank", 4, "-q", "--no-pictures", data / "svbrdf.h5", "-o", tmp_path / "cli.h5")
    X = h5py.File(data / "svbrdf.h5")["svbrdf"][...]
    f = aptk.nmf(X.reshape(X.shape[0] * X.shape[1], -1), rank=4)
    W = h5py.File(tmp_path / "cli.h5")["W"][...]
    np.testing.assert_array_equal(f.W, W)
    assert aptk.load(str(tmp_path / "cli.h5")).summary["method"] == f.summary["method"]


def noisy_float32(m, n, seed):
    rng = np.random.default_rng(seed)
    return (planted(m, n, 4, seed) + 0.01 * rng.random((m, n))).astype(np.float32)


@pytest.mark.parametrize("chunked", [False, True])
@pytest.mark.parametrize("wide", [False, True])
@pytest.mark.parametrize("method", ["randomized", "krylov"])
def test_a_dataset_named_by_its_path_gives_the_arrays_result_in_memory_and_streamed(tmp_path, method, wide, chunked):
    X = noisy_float32(3000, 40, 11)
    if wide:
        X = np.ascontiguousarray(X.T)  # a lights x pixels dataset: sketched through its transpose
    # Extendible chunks reaching past the short side's extent, 50 along the long side: slabs and
    # row blocks of whole chunks.
    chunks = ((64, 50) if wide else (50, 64)) if chunked else None
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f.create_dataset("X", data=X, chunks=chunks, maxshape=(None, None) if chunked else None)
    ref = aptk.svd(X, rank=4, svd_method=method)
    # str, "file:/dataset" and pathlib, in memory and streamed in blocks of 16 KiB (100 rows or
    # columns of 3000 float32 values); float32 sums in other chunks: to 1e-6 of sigma_1.
    for spec, memory in [(str(tmp_path / "x.h5"), None), (f"{tmp_path / 'x.h5'}:/X", "64KiB"),
                         (tmp_path / "x.h5", 64 * 1024)]:
        f = aptk.svd(spec, rank=4, svd_method=method, memory=memory)
        np.testing.assert_allclose(f.singular_values, ref.singular_values, rtol=0, atol=1e-6 * ref.singular_values[0])
        assert abs(f.relative_error(X) - ref.relative_error(X)) < 1e-6
    p = aptk.pca(tmp_path / "x.h5", rank=4, svd_method=method, memory="64KiB")
    np.testing.assert_allclose(p.singular_values, aptk.pca(X, rank=4, svd_method=method).singular_values, rtol=1e-6)


def test_nmf_and_kmeans_stream_a_dataset_named_by_its_path_to_the_in_memory_result(tmp_path):
    X = noisy_float32(2000, 30, 12)
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f.create_dataset("X", data=X)
    n = aptk.nmf(X, rank=4, max_iterations=50)
    s = aptk.nmf(tmp_path / "x.h5", rank=4, max_iterations=50, memory="32KiB")
    np.testing.assert_allclose(s.W @ s.H, n.W @ n.H, rtol=0, atol=1e-8 * np.abs(X).max())
    k = aptk.kmeans(X, clusters=5, seed=3)
    ks = aptk.kmeans(tmp_path / "x.h5", clusters=5, seed=3, memory="32KiB")
    np.testing.assert_array_equal(ks.labels, k.labels)
    assert abs(ks.inertia - k.inertia) <= 1e-9 * k.inertia


def test_a_bad_path_or_memory_is_named(tmp_path):
    X = noisy_float32(100, 10, 13)
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f.create_dataset("X", data=X)
    with pytest.raises(aptk.InputError, match="does not exist"):
        aptk.svd(tmp_path / "missing.h5", rank=2)
    with pytest.raises(aptk.InputError, match="has no dataset '/Y'"):
        aptk.svd(f"{tmp_path / 'x.h5'}:/Y", rank=2)
    with pytest.raises(aptk.InputError, match="memory and row_axes apply to a dataset named by its path"):
        aptk.nmf(X, rank=2, memory="1MiB")
    with pytest.raises(aptk.InputError, match="memory = 0, expected a positive number"):
        aptk.svd(tmp_path / "x.h5", rank=2, memory=0)
    with pytest.raises(aptk.InputError, match="memory is a float"):
        aptk.kmeans(tmp_path / "x.h5", clusters=2, memory=2.5)
    with pytest.raises(aptk.InputError, match="memory size 'lots'"):
        aptk.pca(tmp_path / "x.h5", rank=2, memory="lots")


def test_tucker_recovers_planted_ranks():
    rng = np.random.default_rng(5)
    G = rng.standard_normal((2, 3, 2))
    U = [np.linalg.qr(rng.standard_normal((n, r)))[0] for n, r in [(10, 2), (9, 3), (8, 2)]]
    T = np.einsum("abc,ia,jb,kc->ijk", G, *U)
    r = aptk.tucker(T, ranks=[2, 3, 2])
    assert r.relative_error < 1e-12
    np.testing.assert_allclose(r.model.reconstruct(), T, atol=1e-12)


def test_randomized_hosvd_matches_the_exact_one():
    rng = np.random.default_rng(8)
    G = rng.standard_normal((2, 2, 3))
    U = [np.linalg.qr(rng.standard_normal((n, r)))[0] for n, r in [(120, 2), (20, 2), (15, 3)]]
    T = np.einsum("abc,ia,jb,kc->ijk", G, *U) + 1e-3 * rng.standard_normal((120, 20, 15))
    exact = aptk.tucker(T, method="hosvd", ranks=[2, 2, 3])
    # mode 0 by block Krylov (3 blocks of 2 columns); modes 1 and 2 by their cheaper Gram matrices
    fast = aptk.tucker(T, method="hosvd", ranks=[2, 2, 3], mode_svd="krylov", mode_svd_krylov_iterations=2)
    assert "exact Gram matrices for modes 1, 2" in fast.summary["message"]
    assert abs(fast.relative_error - exact.relative_error) < 1e-9 * exact.relative_error
    assert fast.summary["options"]["mode_svd"] == "krylov"
    assert fast.summary["options"]["mode_svd_krylov_iterations"] == "2"
    wider = aptk.tucker(T, method="hosvd", ranks=[2, 2, 3], mode_svd="krylov", mode_svd_krylov_oversampling=1)
    assert wider.summary["options"]["mode_svd_krylov_oversampling"] == "1"
    assert abs(wider.relative_error - exact.relative_error) < 1e-9 * exact.relative_error
    for a, b in zip(fast.singular_values, exact.singular_values):
        np.testing.assert_allclose(a, b[: len(a)], rtol=1e-9)
    with pytest.raises(ValueError, match="give the ranks"):
        aptk.tucker(T, tolerance=0.1, mode_svd="randomized")


def test_tucker_of_float32_equals_tucker_of_the_same_values_in_double():
    rng = np.random.default_rng(9)
    T = rng.standard_normal((12, 10, 8)).astype(np.float32)
    single = aptk.tucker(T, method="hooi", ranks=[3, 3, 2], sweeps=4)
    double = aptk.tucker(T.astype(np.float64), method="hooi", ranks=[3, 3, 2], sweeps=4)
    assert abs(single.relative_error - double.relative_error) < 1e-10 * double.relative_error
    for a, b in zip(single.model.factors, double.model.factors):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_progress_is_called_and_can_cancel():
    X = planted(seed=6)
    seen = []
    f = aptk.nmf(X, rank=4, max_iterations=50, tolerance=0, progress=lambda *e: seen.append(e))
    assert len(seen) == 50 and seen[0][0] == "nmf-hals"
    stop = aptk.nmf(X, rank=4, max_iterations=50, tolerance=0, progress=lambda stage, done, total, detail: done < 5)
    assert stop.summary["status"] == "cancelled" and stop.summary["iterations"] == 5
    assert f.summary["status"] == "no-convergence"


def test_ctrl_c_raises_keyboard_interrupt_and_an_error_in_progress_propagates():
    X = planted(seed=7)

    raised = []

    def interrupt(stage, done, total, detail):
        # Once, at the first report: planted data may let the fit stop within a few iterations.
        if not raised:
            raised.append(done)
            signal.raise_signal(signal.SIGINT)  # as Ctrl-C would, while the call runs
        return True

    with pytest.raises(KeyboardInterrupt):
        aptk.nmf(X, rank=4, max_iterations=100, tolerance=0, progress=interrupt)

    def broken(*event):
        raise RuntimeError("progress failed")

    with pytest.raises(RuntimeError, match="progress failed"):
        aptk.kmeans(X, clusters=3, progress=broken)


def test_bad_options_are_named():
    X = planted()
    with pytest.raises(TypeError, match="unexpected keyword argument 'rnk'"):
        aptk.nmf(X, rnk=3)
    with pytest.raises(aptk.InputError, match="NmfOptions::rank = 0"):
        aptk.nmf(X, rank=0)
    with pytest.raises(ValueError):  # aptk.InputError is a ValueError
        aptk.svd(X, rank=3, svd_method="qr")
    assert issubclass(aptk.InputError, aptk.Error)


def test_data_that_are_not_finite_numbers_are_named():
    # Arrays of strings or objects have no float value: an InputError, not a crash.
    with pytest.raises(aptk.InputError, match="an array of <U1, expected numbers"):
        aptk.svd(np.array([["a", "b"]]), rank=1)
    with pytest.raises(aptk.InputError, match="tucker: T: an array of <U1"):
        aptk.tucker(np.array([[["a"]]]), ranks=[1, 1, 1])
    # NaN or infinity: the entry is named, by every SVD method (LAPACK and the sketches).
    X = planted()
    X[3, 5] = np.nan
    for method in ("exact", "krylov", "randomized"):
        with pytest.raises(aptk.InputError, match=r"SVD: entry \(3, 5\) is nan"):
            aptk.svd(X, rank=2, svd_method=method)
    X[3, 5] = np.inf
    with pytest.raises(aptk.InputError, match=r"entry \(3, 5\) is inf"):
        aptk.svd(X, rank=2, svd_method="krylov")


def test_a_progress_that_is_not_callable_and_empty_data_are_named():
    with pytest.raises(TypeError, match="progress must be callable"):
        aptk.svd(planted(), rank=2, progress=5)
    with pytest.raises(aptk.InputError, match="the data are empty"):
        aptk.svd(np.zeros((0, 4)), rank=1)


def test_a_thread_count_out_of_range_is_named():
    for threads in (-1, 100000):
        with pytest.raises(aptk.InputError, match=f"threads = {threads}: expected 0"):
            aptk.svd(planted(), rank=2, threads=threads)
