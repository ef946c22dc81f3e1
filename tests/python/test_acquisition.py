"""A capture script's own rig, written in Python, drives dual and symmetric photography
through aptk.acquire, with a journal that survives an interruption."""
import numpy as np
import pytest

import aptk

EXPOSURE, SENSITIVITY, BLACK, BITS = 1.0, 20000.0, 64.0, 16


class TransportRig(aptk.Device):
    """A stand-in for a lab's projector-camera rig: frames from a transport with shot noise."""

    def __init__(self, transport, fail_after=None, exposure=EXPOSURE):
        self.t, self.seed, self.captured, self.fail_after, self.exposure = transport, 0, 0, fail_after, exposure

    def resume_after(self, frames):
        self.captured = frames  # the frame numbers, and so the noise, go on after the journal's

    def capture(self, patterns):
        frames = []
        for p in patterns:
            if self.fail_after is not None and self.captured >= self.fail_after:
                raise KeyboardInterrupt  # the operator presses Ctrl-C
            light = self.t.relight(p).ravel() * SENSITIVITY * self.exposure
            rng = np.random.default_rng(self.seed + self.captured)
            self.captured += 1
            frames.append(np.clip(BLACK + rng.poisson(np.maximum(light, 0)), 0, 2 ** BITS - 1))
        return frames


def options():
    return dict(projector_size=(16, 16), camera_size=(16, 16), camera_sensitivity=SENSITIVITY,
                camera_bit_depth=BITS, camera_black_level=BLACK, camera_exposure=EXPOSURE)


def test_a_python_device_drives_dual_photography(data):
    truth = aptk.Transport.load(str(data / "scene.h5"))
    a = aptk.acquire(TransportRig(truth), planner="adaptive", **options())
    T, A = truth.to_dense(), a.transport.to_dense()
    p = np.random.default_rng(3).random(256)
    assert np.linalg.norm(A @ p - T @ p) / np.linalg.norm(T @ p) < 0.02
    assert a.stats["patterns"] < 256 // 2 and a.summary["usable"]
    # The refit placed every camera pixel's light; without it, the paper's even split.
    assert a.stats["refitted_values"] > 0 and a.stats["unrefitted_values"] == 0
    even = aptk.acquire(TransportRig(truth), planner="adaptive", refit=False, **options())
    assert even.stats["refitted_values"] == 0 and even.stats["patterns"] == a.stats["patterns"]
    E = even.transport.to_dense()
    # Light moved within the blocks only (the refit may clamp an entry to zero).
    assert not np.any((A != 0) & (E == 0)) and not np.allclose(A, E)


def test_a_colour_python_rig_gives_an_rgb_transport(data):
    """Frames as numpy holds colour images (h x w x 3) give one transport per channel."""
    truth = aptk.Transport.load(str(data / "scene-rgb.h5"))
    assert truth.channels == 3 and truth.shape == (3 * 256, 256)
    p = np.random.default_rng(4).random((16, 16))
    assert truth.relight(p).shape == (16, 16, 3)
    a = aptk.acquire(TransportRig(truth), camera_channels=3, **options())
    assert a.transport.channels == 3
    relit, expected = a.transport.relight(p), truth.relight(p)
    for k in range(3):  # every channel on its own
        assert np.linalg.norm(relit[..., k] - expected[..., k]) / np.linalg.norm(expected[..., k]) < 0.02
    assert np.linalg.norm(expected[..., 0] - expected[..., 2]) > 0.1 * np.linalg.norm(expected[..., 0])
    dual, dual_truth = a.transport.dual(), truth.dual()
    assert dual.shape == (16, 16, 3)
    assert np.linalg.norm(dual - dual_truth) / np.linalg.norm(dual_truth) < 0.03
    # A gray camera light lights every channel alike; a colour one each channel by its own.
    red = np.zeros((16, 16, 3))
    red[..., 0] = 1
    d = truth.dual(red)
    np.testing.assert_allclose(d[..., 0], dual_truth[..., 0], rtol=1e-12)
    assert np.abs(d[..., 1:]).max() == 0
    with pytest.raises(aptk.DeviceError, match="values, the camera 768"):
        aptk.acquire(TransportRig(aptk.Transport.load(str(data / "scene.h5"))), camera_channels=3, **options())


def test_an_interrupted_python_run_resumes_from_its_journal(data, tmp_path):
    truth = aptk.Transport.load(str(data / "scene.h5"))
    journal = str(tmp_path / "journal")
    with pytest.raises(KeyboardInterrupt):
        aptk.acquire(TransportRig(truth, fail_after=20), journal=journal, **options())
    resumed = aptk.acquire(TransportRig(truth), journal=journal, resume=True, **options())
    assert resumed.stats["replayed"] >= 4  # the four calibration frames at least came from the journal
    whole = aptk.acquire(TransportRig(truth), **options())
    np.testing.assert_allclose(resumed.transport.to_dense(), whole.transport.to_dense())


def test_symmetric_photography_needs_a_coaxial_python_rig(data, tmp_path):
    truth = aptk.Transport.load(str(data / "scene.h5"))
    with pytest.raises(aptk.InputError, match="not coaxial"):
        aptk.acquire(TransportRig(truth), planner="symmetric", **options())


def test_a_coaxial_python_rig_drives_symmetric_photography(data, tmp_path):
    from conftest import run
    run("dataset", "symmetric", "--kind", "corner", "--size", "16x16", "-q", "-o", tmp_path / "corner.h5")
    scene = aptk.Transport.load(str(tmp_path / "corner.h5"))  # the procedural scene: its own operator
    assert scene.coaxial and scene.format == "scene"
    peak = scene.relight(np.ones((16, 16))).max()
    o = options()
    o["camera_exposure"] = 0.8 * (2 ** BITS - 1 - BLACK) / (SENSITIVITY * peak)  # the flood below saturation
    a = aptk.acquire(TransportRig(scene, exposure=o["camera_exposure"]), planner="symmetric", coaxial=True, **o)
    assert a.transport.format == "hmatrix" and a.transport.coaxial
    T, A = scene.to_dense(), a.transport.to_dense()
    p = np.random.default_rng(5).random(256)
    assert np.linalg.norm(A @ p - T @ p) / np.linalg.norm(T @ p) < 0.05
    assert a.stats["patterns"] < 256 // 2


class MatrixRig(TransportRig):
    """A coaxial rig over a numpy transport (channel planes as rows): h x w (x 3) frames."""

    def __init__(self, T, side, exposure):
        super().__init__(None, exposure=exposure)
        self.T, self.side = T, side

    def capture(self, patterns):
        frames = []
        for p in patterns:
            light = self.T @ np.asarray(p, dtype=float).ravel() * SENSITIVITY * self.exposure
            rng = np.random.default_rng(self.seed + self.captured)
            self.captured += 1
            dn = np.clip(BLACK + rng.poisson(np.maximum(light, 0)), 0, 2 ** BITS - 1)
            planes = dn.reshape(-1, self.side, self.side)
            frames.append(np.moveaxis(planes, 0, 2) if len(planes) == 3 else planes[0])
        return frames


def test_a_colour_coaxial_python_rig_gives_one_symmetric_transport_per_channel(data, tmp_path):
    from conftest import run
    run("dataset", "symmetric", "--kind", "corner", "--size", "16x16", "-q", "-o", tmp_path / "corner.h5")
    S = aptk.Transport.load(str(tmp_path / "corner.h5")).to_dense()
    x = np.tile(np.linspace(0, 1, 16), 16)  # tints: none, a ramp across, a ramp down
    tints = [np.ones(256), 0.5 + 0.5 * x, 1.0 - 0.5 * np.repeat(np.linspace(0, 1, 16), 16)]
    T = np.vstack([d[:, None] * S * d[None, :] for d in tints])
    o = options()
    o["camera_exposure"] = 0.8 * (2 ** BITS - 1 - BLACK) / (SENSITIVITY * (T @ np.ones(256)).max())
    a = aptk.acquire(MatrixRig(T, 16, o["camera_exposure"]), planner="symmetric", coaxial=True, camera_channels=3, **o)
    assert a.transport.format == "hmatrix" and a.transport.coaxial and a.transport.channels == 3
    A = a.transport.to_dense()
    assert A.shape == (3 * 256, 256)
    p = np.random.default_rng(5).random(256)
    for k in range(3):
        rows = slice(k * 256, (k + 1) * 256)
        assert np.linalg.norm(A[rows] @ p - T[rows] @ p) / np.linalg.norm(T[rows] @ p) < 0.05, k
        assert np.linalg.norm(A[rows].T @ p - T[rows].T @ p) / np.linalg.norm(T[rows].T @ p) < 0.05, k
    # The grey corner alone, through the same rig: colour costs a few more patterns (the tints
    # change the blocks' shapes), not three times as many (124 against 120 measured).
    grey = aptk.acquire(MatrixRig(S, 16, o["camera_exposure"]), planner="symmetric", coaxial=True, **o)
    assert a.stats["patterns"] <= 1.25 * grey.stats["patterns"]


class ExposingRig(TransportRig):
    """A rig whose capture software takes exposure requests."""

    def set_exposure(self, seconds):
        self.exposure = seconds


def test_auto_exposure_meters_through_a_python_rig(data):
    truth = aptk.Transport.load(str(data / "scene.h5"))
    o = options()
    o["camera_exposure"] = 0.002  # a tenth of a percent of the range
    a = aptk.acquire(ExposingRig(truth, exposure=0.002), **o)
    m = a.stats["auto_exposure"]
    assert m["settled"] and 0.55 <= m["fill"] <= 0.9 and m["frames"] >= 2
    assert a.stats["signal_fill"] > 0.5 and not a.stats["warnings"]
    # A rig without set_exposure keeps its exposure, and the dim run says so.
    b = aptk.acquire(TransportRig(truth, exposure=0.002), **o)
    assert "fixed" in b.stats["auto_exposure"]["note"] and b.stats["signal_fill"] < 0.1
    assert any("fills only" in w for w in b.stats["warnings"])
    # Another target: the accepted band follows it.
    c = aptk.acquire(ExposingRig(truth, exposure=0.002), target_fill=0.4, **o)
    assert c.stats["auto_exposure"]["settled"] and 0.3 < c.stats["auto_exposure"]["fill"] < 0.55


def test_per_level_hdr_lengthens_dim_frames_of_a_python_rig(tmp_path):
    from conftest import run
    run("dataset", "symmetric", "--kind", "corner", "--size", "16x16", "--views", "2", "-q", "-o", tmp_path / "c2.h5")
    scene = aptk.Transport.load(str(tmp_path / "c2.h5"))
    o = options()
    o.update(views=2, hdr=True)
    rig = ExposingRig(scene)
    a = aptk.acquire(rig, planner="symmetric", coaxial=True, **o)
    s = a.stats
    # Metered first, then fine frames taken longer without saturating, and the rig left at the base.
    assert s["frames_lengthened"] > 0 and s["frames_recaptured"] == 0
    assert max(s["longest_exposure_per_level"]) >= 2 and rig.exposure == pytest.approx(s["exposure"])
    T, A = scene.to_dense(), a.transport.to_dense()
    p = np.random.default_rng(5).random(T.shape[1])
    assert np.linalg.norm(A @ p - T @ p) / np.linalg.norm(T @ p) < 0.05
    with pytest.raises(aptk.InputError, match="max_scale"):
        aptk.acquire(ExposingRig(scene), planner="symmetric", coaxial=True, hdr_max=0.5, **o)


def test_per_level_hdr_lengthens_dim_frames_of_dual_photography(data):
    truth = aptk.Transport.load(str(data / "scene.h5"))
    o = options()
    o.update(hdr=True, hdr_fill=0.8, auto_exposure=False)  # a base exposure the flood fills a fifth of
    rig = ExposingRig(truth)
    a = aptk.acquire(rig, planner="adaptive", **o)
    s = a.stats
    # The planner bounds each frame from its parents' readings: dim ones go longer, none saturates.
    assert s["frames_lengthened"] > 0 and s["frames_recaptured"] == 0
    assert rig.exposure == pytest.approx(s["exposure"])
    T, A = truth.to_dense(), a.transport.to_dense()
    p = np.random.default_rng(5).random(T.shape[1])
    assert np.linalg.norm(A @ p - T @ p) / np.linalg.norm(T @ p) < 0.02
