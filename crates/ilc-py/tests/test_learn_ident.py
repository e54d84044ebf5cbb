"""Learning laws and identification against independent references: the paper's eq. 8 curve
(testdata, NumPy/SciPy), lifted matrices built here with NumPy, SciPy's Welch estimates."""

import numpy as np
import pytest
import scipy.signal as ss

import ilc

RNG = np.random.default_rng(3)


def rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300)


def motor(testdata):
    d = testdata("motor_model.json")
    return ilc.TransferOperator(d["b"], d["a"]), d


def test_motor_model_step_response(testdata):
    gm, d = motor(testdata)
    assert rel(gm.apply(np.ones(300)), d["step_response"]) < 1e-12


def test_eq_8_of_case_1_equals_the_reference_curve(testdata):
    gm, _ = motor(testdata)
    s = testdata("stability_case1.json")
    law = ilc.Law.p_type(s["gamma"], s["fs_hz"], delta=s["delta"], q_cutoff_hz=s["q_cutoff_hz"])
    c = law.criterion(gm, s["freq_hz"], s["fs_hz"])
    assert rel(c["magnitude"], s["magnitude"]) < 1e-9
    assert c["max"] == pytest.approx(s["max_magnitude"], rel=1e-9)
    assert c["max_freq_hz"] == pytest.approx(s["argmax_hz"], rel=1e-12)
    assert np.all(c["magnitude"] <= c["q_magnitude"] * c["magnitude_without_q"] * (1 + 1e-12))


def test_p_type_update_is_u_plus_gamma_shifted_error():
    n = 300
    u, e = {"x": RNG.standard_normal(n)}, {"x": RNG.standard_normal(n)}
    nxt = ilc.Law.p_type(0.7, 250.0, delta=3).update(u, e, 0.004)
    ref = u["x"] + 0.7 * np.concatenate([e["x"][3:], np.zeros(3)])
    assert rel(nxt["x"], ref) < 1e-15


def lifted(op, n):
    """The lifted (Toeplitz) matrix of an operator: column j is the response to a unit pulse
    at sample j."""
    m = np.zeros((n, n))
    for j in range(n):
        x = np.zeros(n)
        x[j] = 1.0
        m[:, j] = op.apply(x)
    return m


def test_lifted_checks_equal_numpy_svd_and_eigenvalues(testdata):
    gm, _ = motor(testdata)
    n = 200
    law = ilc.Law.p_type(0.9, 250.0, delta=5)
    T = lifted(gm, n)
    L = lifted(ilc.TransferOperator([0.9], [1.0], shift=5), n)
    M = np.eye(n) - L @ T
    check = law.lifted_check(gm, n)
    assert check["norm_converged"]
    assert check["norm"] == pytest.approx(np.linalg.norm(M, 2), rel=1e-7)
    assert check["radius"] == pytest.approx(np.max(np.abs(np.linalg.eigvals(M))), rel=1e-6)


def test_riccati_norm_optimal_equals_the_lifted_solve():
    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    n = 400
    e = {"x": np.sin(np.linspace(0, 6, n)) * 1e-3}
    u = {"x": RNG.standard_normal(n) * 1e-4}
    a = ilc.Law.norm_optimal([g], n, error=1.0, input=1e-6, change=1e-3).update(u, e, 0.004)
    b = ilc.Law.riccati([g], n, error=1.0, input=1e-6, change=1e-3).update(u, e, 0.004)
    assert rel(b["x"], a["x"]) < 1e-9
    # And both solve the normal equations of ‖e+‖² + s‖u+‖² + r‖u+ − u‖², e+ = e − T(u+ − u).
    T = lifted(g, n)
    s, r = 1e-6, 1e-3
    ref = np.linalg.solve(T.T @ T + (s + r) * np.eye(n), T.T @ (e["x"] + T @ u["x"]) + r * u["x"])
    assert rel(a["x"], ref) < 1e-9


def test_prbs_is_a_held_maximum_length_sequence():
    x = ilc.prbs(7, 3, 0.5, seed=4)
    assert set(np.unique(x)) == {-0.5, 0.5}
    assert len(x) == 3 * (2**7 - 1)
    bits = x[::3]
    assert np.all(x.reshape(-1, 3) == bits[:, None])
    # One period of an m-sequence holds 2^(n−1) ones and 2^(n−1) − 1 zeros.
    assert sorted(np.unique(bits, return_counts=True)[1].tolist()) == [63, 64]
    assert np.array_equal(ilc.prbs(7, 3, 0.5, seed=4), x)


def test_arx_and_output_error_recover_a_known_model():
    b, a = [0.0, 0.05, 0.03], [1.0, -1.5, 0.6]
    u = ilc.prbs(9, 2, 1.0)
    y = ss.lfilter(b, a, u)
    fit = ilc.arx(u, y, 2, 2, nk=1)
    assert rel(fit["a"], a) < 1e-9 and rel(fit["b"], [0.05, 0.03]) < 1e-9
    noisy = y + 0.002 * RNG.standard_normal(len(y))
    oe = ilc.output_error(u, noisy, 2, 2, nk=1)
    assert rel(oe["a"], a) < 0.02 and oe["fit_percent"] > 95.0
    assert rel(oe["model"].apply(u), y) < 0.02


def test_output_error_reaches_the_least_squares_minimum_of_scipys_optimizer():
    """method="pem" ends where scipy.optimize.least_squares on the simulation error ends (from
    the same start); Steiglitz–McBride stops short of it."""
    from scipy.optimize import least_squares

    b, a, nk = [0.05, 0.04], [1.0, -1.8, 0.9], 2
    u = ilc.prbs(8, 3, 1.0, seed=5)
    y = ss.lfilter(np.r_[np.zeros(nk), b], a, u) + 0.15 * RNG.standard_normal(len(u))

    def residual(theta):
        return y - ss.lfilter(np.r_[np.zeros(nk), theta[2:]], np.r_[1.0, theta[:2]], u)

    sm = ilc.output_error(u, y, 2, 2, nk=nk, method="steiglitz-mcbride")
    pem = ilc.output_error(u, y, 2, 2, nk=nk)
    start = np.r_[sm["a"][1:], sm["b"]]
    ref = least_squares(residual, start, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    cost = lambda f: float(np.sum(residual(np.r_[f["a"][1:], f["b"]]) ** 2))
    assert cost(pem) <= 2 * ref.cost * (1 + 1e-9), (cost(pem), 2 * ref.cost)
    assert cost(sm) > cost(pem)
    assert rel(np.r_[pem["a"][1:], pem["b"]], ref.x) < 1e-6
    with pytest.raises(ValueError, match="method"):
        ilc.output_error(u, y, 2, 2, method="gauss-newton")


@pytest.mark.parametrize("detrend", ["constant", "linear", False])
def test_welch_response_equals_scipy_at_the_bins(detrend):
    fs, seg = 250.0, 256
    # An offset and a drift: what SciPy's default detrending is for.
    u = RNG.standard_normal(8192) + 0.3
    b, a = ss.butter(2, 20.0, fs=fs)
    y = ss.lfilter(b, a, u) + 0.05 * RNG.standard_normal(len(u)) + 1e-4 * np.arange(len(u))
    f = np.arange(0, 60) * fs / seg
    h, coh = ilc.welch_response(u, y, seg, f, fs, detrend=detrend)
    win = ss.get_window("hann", seg)
    kw = dict(window=win, nperseg=seg, noverlap=seg // 2, detrend=detrend)
    _, puu = ss.welch(u, fs, **kw)
    _, pyy = ss.welch(y, fs, **kw)
    _, puy = ss.csd(u, y, fs, **kw)
    k = np.arange(0, 60)
    assert rel(h, puy[k] / puu[k]) < 1e-9
    assert rel(coh, np.abs(puy[k]) ** 2 / (puu[k] * pyy[k])) < 1e-9
    if detrend == "constant":
        assert np.array_equal(h, ilc.welch_response(u, y, seg, f, fs)[0]), "SciPy's default"
    if detrend:
        assert np.all((coh > 0.9)[(f > 0) & (f < 15.0)])
