"""Every array argument of the package, in every memory layout NumPy can hand over, gives the
result of the same values C-ordered, bit for bit (issue 28, item 1).

Data converted from MATLAB is Fortran-ordered more often than not, and a transposed view, a
slice with a step, a reversed view or a read-only array are what NumPy code passes without
thinking. The values are the same; only the memory differs, so the answer must not."""

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import ilc


def c_order(a):
    return np.ascontiguousarray(a)


def fortran(a):
    return np.asfortranarray(a)


def transposed_view(a):
    # The transpose of a C-ordered transpose: the values of `a`, memory in column order.
    return np.ascontiguousarray(a.T).T


def strided(a):
    # Every other element of a larger buffer, along every axis.
    big = np.full(tuple(2 * s + 1 for s in a.shape), np.nan)
    view = big[tuple(slice(1, None, 2) for _ in a.shape)]
    view[...] = a
    return view


def reversed_view(a):
    # Negative strides on every axis.
    r = np.ascontiguousarray(a[tuple(slice(None, None, -1) for _ in a.shape)])
    return r[tuple(slice(None, None, -1) for _ in a.shape)]


def read_only(a):
    r = np.array(a, order="F" if a.ndim > 1 else "C")
    r.setflags(write=False)
    return r


LAYOUTS = [c_order, fortran, transposed_view, strided, reversed_view, read_only]
layout = st.sampled_from(LAYOUTS)
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def test_the_layouts_are_what_they_claim():
    a = np.arange(12.0).reshape(4, 3)
    assert fortran(a).flags.f_contiguous and not fortran(a).flags.c_contiguous
    assert transposed_view(a).flags.f_contiguous and not transposed_view(a).flags.c_contiguous
    assert not strided(a).flags.c_contiguous and not strided(a).flags.f_contiguous
    assert all(s < 0 for s in reversed_view(a).strides)
    assert not read_only(a).flags.writeable
    for f in LAYOUTS:
        assert np.array_equal(f(a), a)


def same(a, b):
    """Bit for bit, NaN included, for arrays, tuples, dicts and scalars."""
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            same(a[k], b[k])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            same(x, y)
    elif isinstance(a, np.ndarray):
        assert a.shape == b.shape and a.dtype == b.dtype
        assert a.tobytes() == b.tobytes()
    elif isinstance(a, ilc.KalmanResult):
        same(dataclasses.asdict(a), dataclasses.asdict(b))
    elif isinstance(a, ilc.TransferOperator):
        same((a.b, a.a, a.shift), (b.b, b.a, b.shift))
    else:
        assert a == b or (a != a and b != b)


def outcome(f):
    try:
        return ("ok", f())
    except (ValueError, TypeError) as e:
        return ("error", f"{type(e).__name__}: {e}")


def agree(f, args, layouts):
    """f(*args) with each array argument in its layout equals f(*C-ordered args)."""
    ref = outcome(lambda: f(*[c_order(a) if isinstance(a, np.ndarray) else a for a in args]))
    got = outcome(lambda: f(*[lay(a) if isinstance(a, np.ndarray) else a for a, lay in zip(args, layouts)]))
    assert ref[0] == got[0], (ref, got)
    if ref[0] == "ok":
        same(ref[1], got[1])
    else:
        assert ref[1] == got[1]
    return ref


samples = st.integers(min_value=0, max_value=60)
seeds = st.integers(min_value=0, max_value=2**32 - 1)


def signal(rng, n, *shape):
    return rng.standard_normal((n, *shape))


FILTER_B = np.array([0.02, 0.04, 0.02])
FILTER_A = np.array([1.0, -1.56, 0.64])


@SETTINGS
@given(seeds, samples, st.lists(layout, min_size=4, max_size=4))
def test_dsp_any_layout(seed, n, lays):
    rng = np.random.default_rng(seed)
    x = signal(rng, n)
    b = FILTER_B + 0.001 * rng.standard_normal(3)
    a = FILTER_A.copy()
    zi = rng.standard_normal(2)
    agree(ilc.lfilter, [b, a, x], lays[:3])
    agree(lambda b, a, x, zi: ilc.lfilter(b, a, x, zi=zi), [b, a, x, zi], lays)
    agree(ilc.lfilter_zi, [b, a], lays[:2])
    agree(ilc.filtfilt, [b, a, x], lays[:3])
    agree(lambda b, a, x: ilc.filtfilt(b, a, x, padlen=3), [b, a, x], lays[:3])
    agree(lambda b, a: ilc.TransferOperator(b, a).b, [b, a], lays[:2])
    g = ilc.TransferOperator(b, a, 1)
    agree(g.apply, [x], lays[:1])
    agree(g.stable_inverse().apply, [x], lays[1:2])
    f = np.abs(rng.standard_normal(max(n, 1))) * 50
    agree(lambda f: g.frequency_response(f, 250.0), [f], lays[2:3])


def kalman_model(rng, n, m):
    F = 0.9 * np.eye(n) + 0.05 * rng.standard_normal((n, n))
    H = rng.standard_normal((m, n))
    A = rng.standard_normal((n, n))
    Q = 1e-3 * (A @ A.T + np.eye(n))
    R = np.abs(rng.standard_normal(m)) + 0.01
    x0 = rng.standard_normal(n)
    B = rng.standard_normal((n, n))
    P0 = B @ B.T + np.eye(n)
    return F, H, Q, R, x0, P0


@SETTINGS
@given(
    seeds,
    samples,
    st.integers(min_value=1, max_value=4),
    st.integers(min_value=1, max_value=3),
    st.lists(layout, min_size=7, max_size=7),
    st.booleans(),
)
def test_kalman_any_layout(seed, t, n, m, lays, r_matrix):
    rng = np.random.default_rng(seed)
    F, H, Q, R, x0, P0 = kalman_model(rng, n, m)
    if r_matrix:
        R = np.diag(R)
    y = signal(rng, t, m)
    y[rng.random(y.shape) < 0.1] = np.nan
    args = [F, H, Q, R, x0, P0, y]
    agree(ilc.kalman_filter, args, lays)
    agree(ilc.rts_smoother, args, lays)
    if m == 1:  # one measurement: y may also be a vector
        H1 = H[:1]
        agree(ilc.rts_smoother, [F, H1, Q, R if not r_matrix else R[:1, :1], x0, P0, y[:, 0]], lays)


def test_kalman_issue_example_fortran():
    # The issue's reproduction: F-ordered y and F gave 1.19 and 0.36 off the C result.
    F = np.array([[0.9, 0.2], [-0.1, 0.8]])
    H = np.eye(2)
    Q = 1e-3 * np.eye(2)
    R = np.array([1e-2, 1e-2])
    y = np.random.default_rng(0).standard_normal((100, 2))
    ref = ilc.kalman_filter(F, H, Q, R, np.zeros(2), np.eye(2), y)["mean"]
    for got in (
        ilc.kalman_filter(F, H, Q, R, np.zeros(2), np.eye(2), np.asfortranarray(y))["mean"],
        ilc.kalman_filter(np.asfortranarray(F), H, Q, R, np.zeros(2), np.eye(2), y)["mean"],
        ilc.kalman_filter(F.T.copy().T, H, Q, R, np.zeros(2), np.eye(2), y.T.copy().T)["mean"],
    ):
        assert np.array_equal(got, ref)


@SETTINGS
@given(seeds, st.integers(min_value=8, max_value=80), st.lists(layout, min_size=4, max_size=4))
def test_estimation_helpers_any_layout(seed, n, lays):
    rng = np.random.default_rng(seed)
    yc, acc, truth = signal(rng, n), signal(rng, n), signal(rng, n)
    agree(lambda yc, acc: ilc.complementary_blend(yc, acc, 5.0, 250.0), [yc, acc], lays[:2])
    agree(lambda acc: ilc.double_integral(acc, 0.004), [acc], lays[2:3])
    cand = np.array([2.0, 4.0, 8.0, 16.0])
    agree(lambda yc, acc, truth, c: ilc.tune_complementary(yc, acc, truth, c, 250.0), [yc, acc, truth, cand], lays)
    est = ilc.Estimator.tool_kalman([("x", "xc", "ax")])
    agree(lambda p, a: est.estimate({"xc": p, "ax": a}, 0.004), [yc, acc], lays[:2])
    comp = ilc.Estimator.complementary([("x", "xc", "ax")], 5.0, 250.0)
    agree(lambda p, a: comp.estimate({"xc": p, "ax": a}, 0.004), [yc, acc], lays[2:])


@SETTINGS
@given(seeds, st.integers(min_value=20, max_value=120), st.lists(layout, min_size=3, max_size=3))
def test_learning_and_identification_any_layout(seed, n, lays):
    rng = np.random.default_rng(seed)
    u, e = signal(rng, n), signal(rng, n)
    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    for law in (
        ilc.Law.p_type(0.7, 250.0, delta=3, q_cutoff_hz=30.0),
        ilc.Law.model_inverse([g], 0.9, 250.0, q_cutoff_hz=30.0),
        ilc.Law.riccati([g], n),
    ):
        agree(lambda u, e: law.update({"x": u}, {"x": e}, 0.004), [u, e], lays[:2])
    f = np.linspace(0.5, 100.0, 17)
    agree(lambda f: ilc.Law.p_type(0.7, 250.0, delta=3).criterion(g, f, 250.0), [f], lays[2:])
    y = g.apply(u) + 0.01 * e
    agree(lambda u, y: ilc.arx(u, y, 2, 2, 1), [u, y], lays[:2])
    agree(lambda u, y: ilc.output_error(u, y, 2, 2, 1), [u, y], lays[1:])
    agree(lambda u, y, f: ilc.welch_response(u, y, 16, f, 250.0), [u, y, f], lays)


class Arm:
    """A Cartesian robot (joints = tool position) whose methods return arrays in a chosen layout."""

    def __init__(self, lay):
        self.lay = lay

    def inverse(self, p):
        return self.lay(np.asarray(p).reshape(3, 1))

    def forward(self, q):
        return self.lay(np.asarray(q).reshape(1, 3))

    def jacobian(self, q):
        return self.lay(np.diag([1.0, 2.0, 3.0]) + np.triu(np.ones((3, 3)), 1))


@pytest.mark.parametrize("lay", LAYOUTS)
def test_kinematics_results_any_layout(lay):
    rng = np.random.default_rng(3)
    n, fs = 200, 250.0
    t = np.arange(n) / fs
    measured = {
        "q1": 0.01 * np.sin(t),
        "q2": 0.02 * np.cos(t),
        "q3": 0.01 * t,
        "ax": 0.01 * rng.standard_normal(n),
    }
    joints = [("q1", 1.0), ("q2", 1.0), ("q3", 1.0)]
    ref = ilc.Estimator.ekf(Arm(c_order), joints, ["ax", None, None]).estimate(measured, 1 / fs)
    got = ilc.Estimator.ekf(Arm(lay), joints, ["ax", None, None]).estimate(measured, 1 / fs)
    same(ref, got)


@SETTINGS
@given(seeds, st.lists(layout, min_size=1, max_size=1))
def test_engine_reference_any_layout(seed, lays):
    rng = np.random.default_rng(seed)
    g = ilc.TransferOperator([0.0, 0.06, 0.04], [1.0, -1.3, 0.4])
    r = np.cumsum(rng.standard_normal(80)) * 1e-3

    def run(r):
        plant = ilc.LtiPlant([g], ["x"], 0.004)
        law = ilc.Law.model_inverse([g], 0.9, 250.0, q_cutoff_hz=30.0)
        out = ilc.run_engine(plant, {"x": r}, law, iterations=3)
        return [rec["control_error_norm"]["x"] for rec in out["records"]]

    agree(run, [r], lays)
