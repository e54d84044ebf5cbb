"""Estimators against independent references: pykalman's vectors (testdata/), a NumPy Kalman
filter written here in the textbook form, the complementary filter's eq. 10 with SciPy."""

import numpy as np
import pytest
import scipy.signal as ss

import ilc

RNG = np.random.default_rng(7)


def rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300)


def model(d):
    return [np.asarray(d[k], dtype=float) for k in ("F", "H", "Q", "R", "x0", "P0", "measurements")]


def test_kalman_filter_and_rts_smoother_equal_pykalman(testdata):
    d = testdata("kalman_rts.json")
    F, H, Q, R, x0, P0, y = model(d)
    f = ilc.kalman_filter(F, H, Q, R, x0, P0, y)
    assert f["mean"].shape == (500, 3) and f["cov"].shape == (500, 3, 3)
    assert rel(f["mean"], d["filtered_mean"]) < 1e-9
    assert rel(f["cov"][-1], d["filtered_cov_last"]) < 1e-9
    mean, cov = ilc.rts_smoother(F, H, Q, R, x0, P0, y)
    assert rel(mean, d["smoothed_mean"]) < 1e-9
    assert rel(cov[0], d["smoothed_cov_first"]) < 1e-9
    # R as the vector of its diagonal is the same model.
    m2, _ = ilc.rts_smoother(F, H, Q, np.diag(R), x0, P0, y)
    assert np.array_equal(m2, mean)


def numpy_kalman(F, H, Q, R, x0, P0, y):
    """The covariance form, all observed rows of a sample at once (pykalman's convention:
    x0/P0 the prior of sample 0)."""
    x, P = x0.copy(), P0.copy()
    means = []
    for k, yk in enumerate(y):
        if k > 0:
            x, P = F @ x, F @ P @ F.T + Q
        seen = ~np.isnan(yk)
        if seen.any():
            Hs, Rs = H[seen], R[np.ix_(seen, seen)]
            S = Hs @ P @ Hs.T + Rs
            K = np.linalg.solve(S, Hs @ P).T
            x = x + K @ (yk[seen] - Hs @ x)
            P = (np.eye(len(x)) - K @ Hs) @ P
        means.append(x)
    return np.array(means)


def test_nan_measurements_are_missing(testdata):
    F, H, Q, R, x0, P0, y = model(testdata("kalman_rts.json"))
    y = y.copy()
    y[RNG.random(y.shape) < 0.3] = np.nan  # 30 % of the readings lost, some samples fully
    y[100:140] = np.nan
    f = ilc.kalman_filter(F, H, Q, R, x0, P0, y)
    assert rel(f["mean"], numpy_kalman(F, H, Q, R, x0, P0, y)) < 1e-9


def test_complementary_blend_is_eq_10_with_scipy():
    fs, n = 250.0, 1500
    t = np.arange(n) / fs
    truth = 0.01 * np.sin(2 * np.pi * 1.5 * t) ** 2 + 2e-4 * np.sin(2 * np.pi * 18.0 * t)
    acc = np.gradient(np.gradient(truth, 1 / fs), 1 / fs) + 0.05 * RNG.standard_normal(n)
    yc = truth + 1e-4 * np.sin(2 * np.pi * 0.3 * t) + 2e-5 * RNG.standard_normal(n)
    z = ilc.complementary_blend(yc, acc, 8.0, fs)
    # Reference: trapezoid double integral, ya − yc detrended by its LS quadratic, then
    # yc + (1 − G)(ya − yc) with G = filtfilt(butter(2, 8 Hz)) at MATLAB padding.
    v = np.concatenate([[0.0], np.cumsum(0.5 / fs * (acc[1:] + acc[:-1]))])
    ya = np.concatenate([[0.0], np.cumsum(0.5 / fs * (v[1:] + v[:-1]))])
    d = ya - yc
    tt = np.linspace(-1.0, 1.0, n)
    d = d - np.polyval(np.polyfit(tt, d, 2), tt)
    b, a = ss.butter(2, 8.0, fs=fs)
    ref = yc + d - ss.filtfilt(b, a, d, padlen=3 * (max(len(a), len(b)) - 1))
    assert rel(z, ref) < 1e-9
    assert rel(ilc.double_integral(acc, 1 / fs), ya) < 1e-12
    # The estimate beats the kinematic position, and tuning picks a cutoff from the list.
    assert np.max(np.abs(z - truth)) < np.max(np.abs(yc - truth))
    fc, worst = ilc.tune_complementary(yc, acc, truth, [2.0, 4.0, 8.0, 16.0], fs)
    assert fc in (2.0, 4.0, 8.0, 16.0) and worst <= np.max(np.abs(z - truth)) + 1e-15


class CartesianArm:
    """A 3-joint Cartesian robot offset by (0.1, 0.2, 0.3) m: p = q + o (J = I)."""

    offset = np.array([0.1, 0.2, 0.3])
    joint_count = 3

    def inverse(self, p):
        return p - self.offset

    def forward(self, q):
        return q + self.offset

    def jacobian(self, q):
        return np.eye(3)


def test_ekf_with_python_kinematics_equals_it_without_the_analytic_jacobian():
    fs, n = 250.0, 500
    t = np.arange(n) / fs
    w = 2 * np.pi * np.array([1.0, 1.5, 2.0])
    p = 0.05 * (1 - np.cos(w * t[:, None]))  # from rest, as the trials are
    acc = 0.05 * w**2 * np.cos(w * t[:, None])
    arm = CartesianArm()
    q = p - arm.offset + 1e-5 * RNG.standard_normal(p.shape)
    measured = {"q1": q[:, 0], "q2": q[:, 1], "q3": q[:, 2], "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2]}
    joints = [("q1", 1.0), ("q2", 1.0), ("q3", 1.0)]
    est = ilc.Estimator.ekf(arm, joints, ["ax", "ay", "az"])
    z = est.estimate(measured, 1 / fs)
    err = max(np.max(np.abs(z[c] - p[:, i])) for i, c in enumerate("xyz"))
    assert err < 5e-5, err

    class NoJacobian:  # the same robot; ∂p/∂q by central differences of forward()
        inverse, forward = CartesianArm.inverse, CartesianArm.forward
        offset = CartesianArm.offset

    z2 = ilc.Estimator.ekf(NoJacobian(), joints, ["ax", "ay", "az"], home=[0.1, 0.2, 0.3]).estimate(measured, 1 / fs)
    for c in "xyz":
        assert rel(z2[c], z[c]) < 1e-6


def test_an_exception_in_python_kinematics_is_raised_as_itself():
    class Broken(CartesianArm):
        def inverse(self, p):
            raise ZeroDivisionError("the arm's own error")

    est = ilc.Estimator.ekf(Broken(), [("q1", 1.0), ("q2", 1.0), ("q3", 1.0)], ["ax", None, None])
    m = {k: np.zeros(50) for k in ("q1", "q2", "q3", "ax")}
    with pytest.raises(ZeroDivisionError, match="the arm's own error"):
        est.estimate(m, 0.004)


def test_tool_kalman_estimator_tracks_a_rigid_motion():
    fs, n = 250.0, 750
    t = np.arange(n) / fs
    truth = 0.02 * np.sin(2 * np.pi * 1.0 * t) ** 2
    acc = np.gradient(np.gradient(truth, 1 / fs), 1 / fs) + 0.07 * RNG.standard_normal(n)
    pos = truth + 1e-4 * RNG.standard_normal(n)
    est = ilc.Estimator.tool_kalman([("x", "xc", "ax")])
    z = est.estimate({"xc": pos, "ax": acc}, 1 / fs)
    assert "kalman" in est.name.lower() or "rts" in est.name.lower()
    assert np.sqrt(np.mean((z["x"] - truth) ** 2)) < np.sqrt(np.mean((pos - truth) ** 2))
