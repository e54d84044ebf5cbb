"""The Kalman filter and RTS smoother feature by feature against pykalman and filterpy: a full
R, time-varying F/H/Q/R, a control input, the log-likelihood, missing samples, any state size;
one result type for both."""

import numpy as np
import pytest

import ilc

pykalman = pytest.importorskip("pykalman")
filterpy_kalman = pytest.importorskip("filterpy.kalman")

RNG = np.random.default_rng(20261221)


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(b))), 1e-300)


def spd(n, scale=1.0):
    a = RNG.standard_normal((n, n))
    return scale * (a @ a.T / n + 0.1 * np.eye(n))


def model(n=3, m=2, T=200):
    """A stable random model with correlated measurement noise, and data simulated from it."""
    F = np.linalg.qr(RNG.standard_normal((n, n)))[0] * 0.95
    H = RNG.standard_normal((m, n))
    Q = spd(n, 1e-2)
    R = spd(m, 1e-1)  # full: off-diagonal terms
    x0, P0 = RNG.standard_normal(n), spd(n)
    x, ys = RNG.multivariate_normal(x0, P0), []
    for _ in range(T):
        ys.append(H @ x + RNG.multivariate_normal(np.zeros(m), R))
        x = F @ x + RNG.multivariate_normal(np.zeros(n), Q)
    return F, H, Q, R, x0, P0, np.array(ys)


def pk(F, H, Q, R, x0, P0, offsets=None):
    kw = {} if offsets is None else {"transition_offsets": offsets}
    return pykalman.KalmanFilter(
        transition_matrices=F,
        observation_matrices=H,
        transition_covariance=Q,
        observation_covariance=R,
        initial_state_mean=x0,
        initial_state_covariance=P0,
        **kw,
    )


def against_pykalman(ours, ref, y, tol=1e-9, loglik=True):
    fm, fc = ref.filter(y)
    sm, sc = ref.smooth(y)
    assert rel(ours.filtered_mean, fm) < tol and rel(ours.filtered_cov, fc) < tol
    assert rel(ours.smoothed_mean, sm) < tol and rel(ours.smoothed_cov, sc) < tol
    if loglik:
        assert abs(ours.loglik - ref.loglikelihood(y)) < tol * abs(ref.loglikelihood(y))


def test_full_r_and_the_log_likelihood_equal_pykalman():
    F, H, Q, R, x0, P0, y = model()
    assert abs(R[0, 1]) > 1e-3, "a correlated R"
    res = ilc.rts_smoother(F, H, Q, R, x0, P0, y)
    against_pykalman(res, pk(F, H, Q, R, x0, P0), y)
    filt = ilc.kalman_filter(F, H, Q, R, x0, P0, y)
    assert filt.smoothed_mean is None and np.array_equal(filt.mean, res.filtered_mean)
    assert filt.loglik == res.loglik


def test_time_varying_matrices_equal_pykalman():
    F, H, Q, R, x0, P0, y = model(T=150)
    T = len(y)
    k = np.arange(T)[:, None, None]
    Fs = F[None] * (1 + 0.02 * np.sin(0.1 * k))
    Hs = H[None] * (1 + 0.1 * np.cos(0.05 * k))
    Qs = Q[None] * (1 + 0.5 * (k % 3))
    Rs = R[None] * (1 + 0.3 * (k % 2))
    res = ilc.rts_smoother(Fs, Hs, Qs, Rs, x0, P0, y)
    # pykalman's loglikelihood() fails on stacked matrices (a broadcasting error in its own
    # code): the log-likelihood is checked against filterpy stepping through the same stacks.
    against_pykalman(res, pk(Fs, Hs, Qs, Rs, x0, P0), y, loglik=False)
    f = filterpy_kalman.KalmanFilter(dim_x=3, dim_z=2)
    f.x, f.P = x0.copy(), P0.copy()
    ll = 0.0
    for t in range(T):
        if t > 0:
            f.predict(F=Fs[t - 1], Q=Qs[t - 1])
        f.update(y[t], R=Rs[t], H=Hs[t])
        ll += f.log_likelihood
    assert abs(res.loglik - ll) < 1e-9 * abs(ll)


def test_a_control_input_equals_pykalmans_transition_offsets_and_filterpys_predict():
    F, H, Q, R, x0, P0, y = model(T=120)
    B = RNG.standard_normal((3, 2))
    u = RNG.standard_normal((len(y), 2))
    res = ilc.rts_smoother(F, H, Q, R, x0, P0, y, B=B, u=u)
    # Sample t's B u[t] carries it to t + 1: pykalman's transition_offsets[t].
    against_pykalman(res, pk(F, H, Q, R, x0, P0, offsets=u @ B.T), y)
    # filterpy predicts before it updates: sample 0 is an update only, then predict(u[t − 1]).
    f = filterpy_kalman.KalmanFilter(dim_x=3, dim_z=2, dim_u=2)
    f.F, f.H, f.Q, f.R, f.B = F, H, Q, R, B
    f.x, f.P = x0.copy(), P0.copy()
    means, covs, ll = [], [], 0.0
    for t in range(len(y)):
        if t > 0:
            f.predict(u=u[t - 1])
        f.update(y[t])
        means.append(f.x.copy())
        covs.append(f.P.copy())
        ll += f.log_likelihood
    assert rel(res.filtered_mean, np.array(means)) < 1e-9 and rel(res.filtered_cov, np.array(covs)) < 1e-9
    assert abs(res.loglik - ll) < 1e-9 * abs(ll)
    # filterpy's RTS predicts without the control: compared on the model without one.
    Fs = np.array([F] * len(y))
    plain = ilc.rts_smoother(F, H, Q, R, x0, P0, y)
    fm, fc = [], []
    g = filterpy_kalman.KalmanFilter(dim_x=3, dim_z=2)
    g.F, g.H, g.Q, g.R, g.x, g.P = F, H, Q, R, x0.copy(), P0.copy()
    for t in range(len(y)):
        if t > 0:
            g.predict()
        g.update(y[t])
        fm.append(g.x.copy())
        fc.append(g.P.copy())
    sm, sc, _, _ = g.rts_smoother(np.array(fm), np.array(fc), Fs, np.array([Q] * len(y)))
    assert rel(plain.smoothed_mean, sm) < 1e-9 and rel(plain.smoothed_cov, sc) < 1e-9


def test_missing_samples_and_any_state_size():
    F, H, Q, R, x0, P0, y = model(n=12, m=5, T=100)
    y = y.copy()
    y[[3, 40, 41, 77]] = np.nan
    res = ilc.rts_smoother(F, H, Q, R, x0, P0, y)
    against_pykalman(res, pk(F, H, Q, R, x0, P0), np.ma.masked_invalid(y))
    # A partly missing sample updates with what it has: the same as a model without those rows.
    y1 = y[:10].copy()
    y1[5, 1] = np.nan
    part = ilc.kalman_filter(F, H, Q, R, x0, P0, y1)
    keep = [0, 2, 3, 4]
    alone = ilc.kalman_filter(F, H[keep], Q, R[np.ix_(keep, keep)], part.predicted_mean[5], part.predicted_cov[5], y1[5:6, keep])
    assert rel(part.filtered_mean[5], alone.filtered_mean[0]) < 1e-12


def test_the_fixed_size_path_and_the_general_one_agree():
    # Diagonal R, 3 states: the engine's fixed-size filter; the same as a stack of one matrix
    # repeated (which takes the general path).
    F, H, Q, _, x0, P0, y = model(T=300)
    R = np.array([0.2, 0.05])
    fast = ilc.rts_smoother(F, H, Q, R, x0, P0, y)
    T = len(y)
    general = ilc.rts_smoother(np.repeat(F[None], T, 0), H, Q, np.diag(R), x0, P0, y)
    for name in ("filtered_mean", "filtered_cov", "predicted_mean", "smoothed_mean", "smoothed_cov"):
        assert rel(getattr(fast, name), getattr(general, name)) < 1e-10, name
    assert abs(fast.loglik - general.loglik) < 1e-10 * abs(general.loglik)
    # The earlier call styles still read: a dict's keys and the smoother's (mean, cov).
    mean, cov = fast
    assert np.array_equal(mean, fast["smoothed_mean"]) and np.array_equal(cov, fast.cov)


def test_bad_models_name_what_is_wrong():
    F, H, Q, R, x0, P0, y = model(T=20)
    with pytest.raises(ValueError, match="F is given for 5 samples, 19 are needed"):
        ilc.kalman_filter(np.repeat(F[None], 5, 0), H, Q, R, x0, P0, y)
    with pytest.raises(ValueError, match="not symmetric"):
        ilc.kalman_filter(F, H, Q, R + np.triu(np.ones_like(R), 1), x0, P0, y)
    with pytest.raises(ValueError, match="positive definite"):
        ilc.kalman_filter(np.repeat(F[None], 20, 0), H, Q, -R, x0, P0, y)
    with pytest.raises(ValueError, match="B: is given for 3 samples, 19 are needed"):
        ilc.kalman_filter(F, H, Q, R, x0, P0, y, B=np.ones((3, 3, 1)), u=np.ones((20, 1)))
    with pytest.raises(ValueError, match="B and u"):
        ilc.kalman_filter(F, H, Q, R, x0, P0, y, B=np.ones((3, 1)))
