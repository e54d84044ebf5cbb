"""Bad input gets a Python error with the Rust message — TypeError for a wrong type,
ValueError (ilc.IlcError where the framework refused) for wrong values — never a crash."""

import numpy as np
import pytest

import ilc

B, A = ilc.butter(2, 10.0, fs=250.0)
X = np.linspace(0.0, 1.0, 200)
F = np.eye(2)
H = np.array([[1.0, 0.0]])
Q = np.eye(2) * 1e-4
R = np.array([1e-2])
X0 = np.zeros(2)
P0 = np.eye(2)
Y = np.zeros((50, 1))


@pytest.mark.parametrize(
    "call, error, message",
    [
        # SciPy's names convert real numbers to float64 as SciPy does; complex is refused.
        (lambda: ilc.filtfilt(B, A, X.astype(np.complex128)), TypeError, "complex|real"),
        (lambda: ilc.filtfilt(B, A, np.array(["a"] * 200)), TypeError, "real"),
        (lambda: ilc.filtfilt(B, A, X, axis=1), ValueError, "axis 1 is out of bounds"),
        (lambda: ilc.filtfilt(B, A, np.where(X > 0.5, np.nan, X)), ValueError, "nan|not finite"),
        (lambda: ilc.filtfilt(B, A, X[:5]), ValueError, "greater than padlen, which is 9"),
        (lambda: ilc.filtfilt(B, A, X, padtype="odd "), ValueError, "padtype"),
        (lambda: ilc.filtfilt(B, A, X, method="gustafsson"), ValueError, "method"),
        (lambda: ilc.filtfilt(B, A, X, padding="matlab"), TypeError, "padding"),
        (lambda: ilc.filtfilt(B, [0.0, 1.0], X), ValueError, "a"),
        (lambda: ilc.lfilter(B, A, X, zi=np.zeros(5)), ValueError, r"zi: expected shape \[2\]"),
        (lambda: ilc.sosfilt(np.ones((2, 5)), X), ValueError, r"sos: expected an array of shape \(n_sections, 6\)"),
        (lambda: ilc.sosfilt([[1.0, 0, 0, 2.0, 0, 0]], X), ValueError, "a₀"),
        (lambda: ilc.sosfilt(ilc.butter(3, 0.2, output="sos"), X, zi=np.zeros((2, 3))), ValueError, "zi"),
        (lambda: ilc.butter(2, 10.0, fs=0.0), ValueError, "fs|sample"),
        (lambda: ilc.butter(2, 200.0, fs=250.0), ValueError, "Nyquist|cutoff|125"),
        (lambda: ilc.butter(2, 1.5), ValueError, "Nyquist|cutoff"),
        (lambda: ilc.butter(2, 10.0, "notch", fs=250.0), ValueError, "notch"),
        (lambda: ilc.butter(2, 10.0, "bandstop", fs=250.0), ValueError, "start and stop"),
        (lambda: ilc.butter(2, [0.4, 0.2], "bandpass"), ValueError, "increasing"),
        (lambda: ilc.butter(2, 0.2, output="tf"), ValueError, "output"),
        (lambda: ilc.butter(2, 3.0, analog=True, output="sos"), ValueError, "analog"),
        (lambda: ilc.double_integral(X, 0.0), ValueError, "positive"),
        (lambda: ilc.complementary_blend(X, X[:-1], 5.0, 250.0), ValueError, "199"),
        (lambda: ilc.kalman_filter(np.eye(3)[:2], H, Q, R, X0, P0, Y), ValueError, "F"),
        (lambda: ilc.kalman_filter(F, H, Q, R, X0, P0, np.zeros((50, 2))), ValueError, "y|measurement"),
        (lambda: ilc.kalman_filter(F, H, Q, -R, X0, P0, Y), ValueError, "R|positive"),
        (lambda: ilc.kalman_filter(F, H, Q * np.nan, R, X0, P0, Y), ValueError, "Q|NaN|finite"),
        (lambda: ilc.kalman_filter(F, H, Q, R, X0, P0, Y.astype(int)), TypeError, "float64"),
        (lambda: ilc.Law.p_type(0.5, 250.0).update({"x": X}, {"x": X}, 0.0), ValueError, "positive"),
        (lambda: ilc.Law.p_type(0.5, 250.0).update({"x": X}, {"x": X[:-1]}, 0.004), ValueError, "200|199|length|samples"),
        (lambda: ilc.Law.p_type(0.5, 250.0).update({"x": X}, {"y": X}, 0.004), ValueError, "x|y|channel"),
        (lambda: ilc.Law.p_type(0.5, 250.0).update([1.0], {"y": X}, 0.004), TypeError, "dict|channel"),
        (lambda: ilc.Estimator.measured([("x", "xm")]).estimate({"q": X}, 0.004), ValueError, "xm"),
        (lambda: ilc.Estimator.complementary([("x", "xc", "ax")], 5.0, 250.0).estimate({"xc": X, "ax": X}, 0.002), ValueError, "sample time|0.002|0.004"),
        (lambda: ilc.TransferOperator([1.0], [0.0, 1.0]), ValueError, "a"),
        (lambda: ilc.LtiPlant([ilc.TransferOperator(B, A)], ["x", "y"], 0.004), ValueError, "2 channels"),
        (lambda: ilc.LtiPlant([ilc.TransferOperator(B, A)], ["x"], -1.0), ValueError, "positive"),
        (lambda: ilc.arx(X, X[:-1], 2, 2), ValueError, "199"),
        (lambda: ilc.prbs(1, 2, 1.0), ValueError, "register length 1"),
        (lambda: ilc.run_experiment("/nonexistent/exp.toml"), ValueError, "exp.toml"),
    ],
)
def test_bad_input_is_a_python_error(call, error, message):
    with pytest.raises(error, match=message):
        call()


def test_the_framework_error_is_a_value_error():
    assert issubclass(ilc.IlcError, ValueError)
