"""The SciPy-named functions against scipy.signal itself, generated over orders, band types,
outputs, axes, array layouts and lengths (hypothesis): the same values to 1e-12 relative where
the filter is well conditioned, the same refusals where SciPy refuses."""

import numpy as np
import scipy.signal as ss
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import ilc
from test_layouts import LAYOUTS

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
layouts = st.sampled_from(LAYOUTS)
seeds = st.integers(min_value=0, max_value=2**32 - 1)
BTYPES = {"lowpass": 1, "low": 1, "lp": 1, "highpass": 1, "hp": 1, "bandpass": 2, "band": 2, "bandstop": 2, "bs": 2}


def rel(got, want):
    got, want = np.asarray(got), np.asarray(want)
    assert got.shape == want.shape, (got.shape, want.shape)
    scale = max(float(np.max(np.abs(want), initial=0.0)), 1e-300)
    return float(np.max(np.abs(got - want), initial=0.0)) / scale


@st.composite
def designs(draw, max_order=10, low=0.01):
    """(N, Wn, btype, fs): edges apart and away from 0 and Nyquist, normalised or in Hz."""
    order = draw(st.integers(min_value=1, max_value=max_order))
    btype = draw(st.sampled_from(sorted(BTYPES)))
    edges = sorted(draw(st.lists(st.floats(low, 0.95), min_size=BTYPES[btype], max_size=BTYPES[btype])))
    assume(len(edges) == 1 or edges[1] - edges[0] > 0.05)
    fs = draw(st.sampled_from([None, 250.0, 1000.0, 8000.0]))
    wn = edges[0] if len(edges) == 1 else edges
    if fs is not None:
        wn = np.asarray(wn) * fs / 2
    return order, wn, btype, fs


def same_roots(got, want, tol):
    got, want = list(np.asarray(got)), list(np.asarray(want))
    assert len(got) == len(want)
    for g in got:
        i = int(np.argmin([abs(g - w) for w in want]))
        assert abs(g - want[i]) <= tol * max(abs(g), 1.0), (g, want[i])
        want.pop(i)


@SETTINGS
@given(designs())
def test_butter_in_every_band_and_output(d):
    order, wn, btype, fs = d
    z, p, k = ilc.butter(order, wn, btype, output="zpk", fs=fs)
    z2, p2, k2 = ss.butter(order, wn, btype, output="zpk", fs=fs)
    same_roots(z, z2, 1e-12)
    same_roots(p, p2, 1e-12)
    assert abs(k - k2) <= 1e-12 * abs(k2)
    sos = ilc.butter(order, wn, btype, output="sos", fs=fs)
    assert rel(sos, ss.butter(order, wn, btype, output="sos", fs=fs)) < 1e-12
    if order <= 4:  # (b, a) is well conditioned at these orders and edges
        b, a = ilc.butter(order, wn, btype, fs=fs)
        b2, a2 = ss.butter(order, wn, btype, fs=fs)
        assert rel(b, b2) < 1e-10 and rel(a, a2) < 1e-12


@SETTINGS
@given(st.integers(1, 6), st.sampled_from(["low", "high", "bandpass", "bandstop"]), st.floats(0.5, 20.0))
def test_analog_butter(order, btype, w):
    wn = w if btype in ("low", "high") else [w, 1.7 * w]
    b, a = ilc.butter(order, wn, btype, analog=True)
    b2, a2 = ss.butter(order, wn, btype, analog=True)
    assert rel(b, b2) < 1e-12 and rel(a, a2) < 1e-12


@st.composite
def signals(draw, min_len=1):
    """An N-D float array (1 to 3 dimensions), the filtering axis, and a layout."""
    ndim = draw(st.integers(1, 3))
    axis = draw(st.integers(-ndim, ndim - 1))
    shape = [draw(st.integers(1, 4)) for _ in range(ndim)]
    shape[axis] = draw(st.integers(min_len, 400))
    rng = np.random.default_rng(draw(seeds))
    x = rng.standard_normal(shape).cumsum(axis=axis) * 0.1
    return draw(layouts)(x), axis


@SETTINGS
@given(designs(), signals(), st.sampled_from(["odd", "even", "constant", None]), st.one_of(st.none(), st.integers(0, 30)))
def test_sosfilt_and_sosfiltfilt_along_any_axis(d, xs, padtype, padlen):
    order, wn, btype, fs = d
    x, axis = xs
    sos = ss.butter(order, wn, btype, output="sos", fs=fs)
    assert rel(ilc.sosfilt(sos, x, axis=axis), ss.sosfilt(sos, x, axis=axis)) < 1e-12
    zi_shape = list(x.shape)
    zi_shape[axis] = 2
    zi = np.random.default_rng(1).standard_normal([len(sos), *zi_shape])
    y, zf = ilc.sosfilt(sos, x, axis=axis, zi=zi)
    y2, zf2 = ss.sosfilt(sos, x, axis=axis, zi=zi)
    assert rel(y, y2) < 1e-12 and rel(zf, zf2) < 1e-12
    expect = outcome(lambda: ss.sosfiltfilt(sos, x, axis=axis, padtype=padtype, padlen=padlen))
    got = outcome(lambda: ilc.sosfiltfilt(sos, x, axis=axis, padtype=padtype, padlen=padlen))
    assert got[0] == expect[0], (got, expect)
    if got[0] == "ok":
        ntaps = 2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())
        n = 0 if padtype is None else (3 * ntaps if padlen is None else padlen)

        def run(e, z):
            # z: (..., n_sections, 2) → sosfilt's (n_sections, ..., 2)
            return ss.sosfilt(sos, e, axis=-1, zi=np.moveaxis(z, -2, 0))[0]

        zi = ss.sosfilt_zi(sos)
        cond = zero_phase_sensitivity(run, zi, np.moveaxis(x, axis, -1), n, padtype, -1)
        assert rel(got[1], expect[1]) < max(1e-12, 100 * cond), cond


def extend(x, n, padtype, axis):
    """SciPy's edge extension (odd, even, constant) along axis."""
    x = np.moveaxis(x, axis, -1)
    if padtype is None or n == 0:
        ext = x
    else:
        left, right = x[..., n:0:-1], x[..., -2 : -(n + 2) : -1]
        if padtype == "odd":
            left, right = 2 * x[..., :1] - left, 2 * x[..., -1:] - right
        elif padtype == "constant":
            left = np.repeat(x[..., :1], n, axis=-1)
            right = np.repeat(x[..., -1:], n, axis=-1)
        ext = np.concatenate([left, x, right], axis=-1)
    return ext


def zero_phase_sensitivity(run, zi, x, n, padtype, axis):
    """How far SciPy's own zero-phase result moves when its steady state zi changes by one
    rounding (a relative 2⁻⁵² on each entry): the problem's conditioning, against which a
    different but equally exact solve of zi is judged. run(ext, zi_scaled_start) -> y."""
    ext = extend(np.asarray(x, dtype=float), n, padtype, axis)

    def passes(z):
        y = run(ext, z * ext[..., :1, None] if z.ndim > 1 else z * ext[..., :1])
        y = run(y[..., ::-1], z * y[..., -1:, None] if z.ndim > 1 else z * y[..., -1:])[..., ::-1]
        return y[..., n : ext.shape[-1] - n] if n else y

    base = passes(zi)
    nudged = passes(zi * (1 + 2.0**-52))
    scale = max(float(np.max(np.abs(base), initial=0.0)), 1e-300)
    return float(np.max(np.abs(base - nudged), initial=0.0)) / scale


def outcome(f):
    try:
        return ("ok", f())
    except ValueError as e:
        return ("ValueError", str(e))


@SETTINGS
@given(designs(max_order=4, low=0.05), signals(), st.sampled_from(["odd", "even", "constant", None]), st.one_of(st.none(), st.integers(0, 30)))
def test_lfilter_and_filtfilt_along_any_axis(d, xs, padtype, padlen):
    order, wn, btype, fs = d
    x, axis = xs
    b, a = ss.butter(order, wn, btype, fs=fs)
    assert rel(ilc.lfilter(b, a, x, axis=axis), ss.lfilter(b, a, x, axis=axis)) < 1e-12
    zi_shape = list(x.shape)
    zi_shape[axis] = max(len(a), len(b)) - 1
    zi = np.random.default_rng(2).standard_normal(zi_shape)
    y, zf = ilc.lfilter(b, a, x, axis=axis, zi=zi)
    y2, zf2 = ss.lfilter(b, a, x, axis=axis, zi=zi)
    assert rel(y, y2) < 1e-12 and rel(zf, zf2) < 1e-12
    expect = outcome(lambda: ss.filtfilt(b, a, x, axis=axis, padtype=padtype, padlen=padlen))
    got = outcome(lambda: ilc.filtfilt(b, a, x, axis=axis, padtype=padtype, padlen=padlen))
    assert got[0] == expect[0], (got, expect)
    if got[0] == "ok":
        n = 0 if padtype is None else (3 * max(len(a), len(b)) if padlen is None else padlen)
        cond = zero_phase_sensitivity(
            lambda e, z: ss.lfilter(b, a, e, axis=-1, zi=z)[0], ss.lfilter_zi(b, a), np.moveaxis(x, axis, -1), n, padtype, -1
        )
        assert rel(got[1], expect[1]) < max(1e-12, 100 * cond), cond


@SETTINGS
@given(designs(max_order=3, low=0.05), signals(min_len=2), st.one_of(st.none(), st.integers(1, 200)))
def test_gustafssons_method_along_any_axis(d, xs, irlen):
    order, wn, btype, fs = d
    x, axis = xs
    b, a = ss.butter(order, wn, btype, fs=fs)
    y = ilc.filtfilt(b, a, x, axis=axis, method="gust", irlen=irlen)
    y2 = ss.filtfilt(b, a, x, axis=axis, method="gust", irlen=irlen)
    # Two exact least-squares solves (an SVD here, LAPACK's gelsd in SciPy) of a problem whose
    # condition grows with the filter's memory: they agree to its conditioning, not to 1e-12.
    assert rel(y, y2) < 1e-9


def test_integers_lists_and_float32_convert_as_scipy_converts():
    b, a = ss.butter(2, 0.1)
    for x in (np.arange(100), list(np.arange(100.0)), np.arange(100, dtype=np.float32), np.arange(100) > 50):
        assert rel(ilc.filtfilt(b, a, x), ss.filtfilt(b, a, x)) < 1e-12
    sos = ss.butter(4, [0.1, 0.3], "band", output="sos")
    assert rel(ilc.sosfilt_zi(sos), ss.sosfilt_zi(sos)) < 1e-12
    assert rel(ilc.sosfilt_zi(sos.tolist()), ss.sosfilt_zi(sos)) < 1e-12


def test_the_zi_of_lfilter_broadcasts_over_size_one_dimensions():
    b, a = ss.butter(2, 0.2)
    x = np.random.default_rng(3).standard_normal((5, 300))
    zi = np.ones((1, 2))
    y, zf = ilc.lfilter(b, a, x, axis=-1, zi=zi)
    y2, zf2 = ss.lfilter(b, a, x, axis=-1, zi=zi)
    assert rel(y, y2) < 1e-12 and rel(zf, zf2) < 1e-12
