"""aptk.load and aptk.save agree with h5py, and every result type goes through a file."""
import h5py
import numpy as np
import pytest

import aptk
from conftest import run


def test_arrays_agree_with_h5py(tmp_path):
    rng = np.random.default_rng(0)
    A = rng.random((5, 4, 3)).astype(np.float32)
    aptk.save(str(tmp_path / "a.h5"), A, dataset="/data", axes="y,x,channel")
    with h5py.File(tmp_path / "a.h5") as f:
        np.testing.assert_array_equal(f["data"][...], A)
        assert f["data"].dtype == np.float32
        assert f["data"].attrs["axes"] == "y,x,channel"
    B = rng.random((6, 2))
    with h5py.File(tmp_path / "b.h5", "w") as f:
        f["g/m"] = B
    np.testing.assert_array_equal(aptk.load(str(tmp_path / "b.h5") + ":g/m"), B)
    np.testing.assert_array_equal(aptk.load(str(tmp_path / "b.h5")), B)  # its only dataset
    assert aptk.axes(str(tmp_path / "a.h5") + ":/data") == ["y", "x", "channel"]
    aptk.save(str(tmp_path / "d.h5"), {"/x": A, "/y/z": B})
    np.testing.assert_array_equal(aptk.load(str(tmp_path / "d.h5") + ":/y/z"), B)
    # File names as pathlib.Path too (any os.PathLike).
    aptk.save(tmp_path / "p.h5", B)
    np.testing.assert_array_equal(aptk.load(tmp_path / "p.h5"), B)
    assert aptk.axes(tmp_path / "a.h5") == ["y", "x", "channel"]


def test_results_round_trip(tmp_path):
    X = np.random.default_rng(1).random((50, 8))
    f = aptk.nmf(X, rank=2)
    aptk.save(str(tmp_path / "f.h5"), f)
    g = aptk.load(str(tmp_path / "f.h5"))
    np.testing.assert_array_equal(g.W, f.W)
    assert g.summary["status"] == f.summary["status"]
    rbf = aptk.Rbf(X[:, :2], X[:, 2])
    aptk.save(str(tmp_path / "r.h5"), rbf)
    np.testing.assert_allclose(aptk.load(str(tmp_path / "r.h5"))(X[:5, :2]), rbf(X[:5, :2]), rtol=1e-12)


def test_cli_outputs_load_as_results(data, tmp_path):
    run("acquire", "dual", "--device", f"sim:{data / 'scene.h5'}", "-q", "--no-pictures", "-o", tmp_path / "T.h5")
    t = aptk.load(str(tmp_path / "T.h5"))
    assert isinstance(t, aptk.Transport) and t.shape == (256, 256) and t.format == "csr"


def test_a_missing_file_is_an_input_error():
    with pytest.raises(aptk.InputError, match="nowhere.h5"):
        aptk.load("nowhere.h5")


def test_only_arrays_of_numbers_are_saved(tmp_path):
    for what in (object(), None, np.array(["a"])):
        with pytest.raises(aptk.InputError, match="save: an array of"):
            aptk.save(tmp_path / "x.h5", what)
        assert not (tmp_path / "x.h5").exists()
