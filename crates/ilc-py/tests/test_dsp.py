"""DSP against scipy.signal on random inputs, to 1e-12, and the shared reference vectors."""

import numpy as np
import pytest
import scipy.signal as ss

import ilc

RNG = np.random.default_rng(20261219)


def rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("btype", ["low", "high"])
def test_butter_equals_scipy(order, btype):
    for _ in range(5):
        fs = RNG.uniform(50.0, 2000.0)
        fc = RNG.uniform(0.01, 0.45) * fs
        b, a = ilc.butter(order, fc, btype, fs=fs)
        b2, a2 = ss.butter(order, fc, btype, fs=fs)
        assert rel(b, b2) < 1e-12 and rel(a, a2) < 1e-12, (fc, fs)


def random_filter():
    order = int(RNG.integers(1, 5))
    fs = 250.0
    return ss.butter(order, RNG.uniform(2.0, 100.0), fs=fs)


def test_lfilter_equals_scipy_from_rest_and_from_a_state():
    for _ in range(20):
        b, a = random_filter()
        x = RNG.standard_normal(int(RNG.integers(10, 3000)))
        assert rel(ilc.lfilter(b, a, x), ss.lfilter(b, a, x)) < 1e-12
        zi = ss.lfilter_zi(b, a) * x[0]
        y, zf = ilc.lfilter(b, a, x, zi=zi)
        y2, zf2 = ss.lfilter(b, a, x, zi=zi)
        assert rel(y, y2) < 1e-12 and rel(zf, zf2) < 1e-12
        assert rel(ilc.lfilter_zi(b, a), ss.lfilter_zi(b, a)) < 1e-12


def test_filtfilt_equals_scipy_with_scipys_and_matlabs_padding():
    for _ in range(20):
        b, a = random_filter()
        x = RNG.standard_normal(int(RNG.integers(40, 3000)))
        assert rel(ilc.filtfilt(b, a, x), ss.filtfilt(b, a, x)) < 1e-12
        matlab = 3 * (max(len(a), len(b)) - 1)
        assert rel(ilc.filtfilt(b, a, x, padlen=matlab), ss.filtfilt(b, a, x, padlen=matlab)) < 1e-12
        assert rel(ilc.filtfilt(b, a, x, padlen=7), ss.filtfilt(b, a, x, padlen=7)) < 1e-12


def test_filtfilt_reads_any_memory_order_and_stride():
    b, a = ss.butter(2, 10.0, fs=250.0)
    m = np.asfortranarray(RNG.standard_normal((500, 3)))
    for j in range(3):  # a column of an F-ordered array is contiguous; a row view is strided
        assert rel(ilc.filtfilt(b, a, m[:, j]), ss.filtfilt(b, a, m[:, j])) < 1e-12
    strided = RNG.standard_normal(1000)[::2]
    assert rel(ilc.filtfilt(b, a, strided), ss.filtfilt(b, a, strided)) < 1e-12
    assert rel(ilc.filtfilt(b, a, list(strided)), ss.filtfilt(b, a, strided)) < 1e-12


def test_the_shared_reference_vectors(testdata):
    for d in testdata("filtfilt.json"):
        b, a = ilc.butter(d["order"], d["cutoff_hz"], d["btype"], fs=d["fs_hz"])
        assert rel(b, np.asarray(d["b"])) < 1e-12 and rel(a, np.asarray(d["a"])) < 1e-12
        x = np.asarray(d["x"])
        assert rel(ilc.lfilter(b, a, x), np.asarray(d["lfilter"])) < 1e-12
        assert rel(ilc.filtfilt(b, a, x), np.asarray(d["filtfilt_scipy_default"])) < 1e-12
        matlab = 3 * (max(len(a), len(b)) - 1)
        assert rel(ilc.filtfilt(b, a, x, padlen=matlab), np.asarray(d["filtfilt_matlab_padding"])) < 1e-12


def test_transfer_operator_frequency_and_impulse_response():
    b, a = ss.butter(3, 20.0, fs=250.0)
    op = ilc.TransferOperator(b, a)
    f = np.linspace(0.0, 125.0, 300)
    _, h = ss.freqz(b, a, worN=f, fs=250.0)
    assert rel(op.frequency_response(f, 250.0), h) < 1e-12
    imp = np.zeros(200)
    imp[0] = 1.0
    assert rel(op.impulse_response(200), ss.lfilter(b, a, imp)) < 1e-12
    assert op.dc_gain == pytest.approx(np.sum(b) / np.sum(a), rel=1e-12)
    # A pure lead of 5 samples (the paper's L = 0.9 q^5): the response is the shifted input.
    lead = ilc.TransferOperator([0.9], [1.0], shift=5)
    x = RNG.standard_normal(100)
    assert np.array_equal(lead.apply(x)[:95], 0.9 * x[5:])
    assert np.all(lead.apply(x)[95:] == 0.0)


def test_stable_inverse_starts_as_scipy_lfilter_from_its_steady_state():
    # Minimum phase, 3 samples of delay: G⁻¹ x is SciPy's lfilter(a, b) started in the steady
    # state of x[0] (lfilter_zi), advanced by the delay; the last 3 samples no input reaches.
    b, a, d = np.array([0.02, 0.01]), np.array([1.0, -0.97]), 3
    inv = ilc.TransferOperator(b, a, shift=-d).stable_inverse()
    x = 4e-5 + 1e-5 * np.sin(np.arange(500) / 40.0)
    want, _ = ss.lfilter(a, b, x, zi=ss.lfilter_zi(a, b) * x[0])
    got = inv.apply(x)
    assert rel(got[:-d], want[d:]) < 1e-12
    assert np.all(got[-d:] == 0.0)


def test_stable_inverse_inverts_a_non_minimum_phase_model():
    # Zeros at 0.5 and -1.6 (outside the unit circle): a causal inverse would blow up.
    b = np.polymul([1.0, -0.5], [1.0, 1.6]) * 0.1
    a = np.array([1.0, -1.2, 0.4])
    g = ilc.TransferOperator(b, a)
    inv = g.stable_inverse()
    assert inv.non_minimum_phase_zeros == 1
    n = 600
    t = np.arange(n)
    x = np.sin(2 * np.pi * t / 150.0) * np.exp(-(((t - 300) / 80.0) ** 2))
    # G⁻¹ G x = x away from the ends (the anti-causal part starts at the trial's end).
    recovered = inv.apply(g.apply(x))
    assert np.max(np.abs(recovered[50:-50] - x[50:-50])) < 1e-9
    # Closed form at the edges too: a constant c inverts to c / G(1) at every sample but the
    # last, which the outside zero's advance brings in from beyond the trial (zero).
    u = inv.apply(np.full(n, 3e-5))
    np.testing.assert_allclose(u[:-1], 3e-5 / (np.sum(b) / np.sum(a)), rtol=1e-12)
    assert u[-1] == 0.0
