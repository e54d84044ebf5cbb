//! Estimators: the linear Kalman filter and RTS smoother on arrays, the complementary filter,
//! the tool Kalman model, and the Rust estimators as objects the engine takes.

use crate::convert::{
    Matrix, Recipe, Vector, array, array2, dict_to_signals, err, finite, lock, matrix, matrix_view, signals_to_dict,
    value_error, vec_of, vector,
};
use crate::engine::{TrialCommandPy, command_from};
use ilc_core::Estimator as _;
use ilc_estimate::gaussian::{GaussianModel, PerSample};
use ilc_estimate::kalman::{self, LinearModel};
use ilc_estimate::{AxisChannels, AxisMode, KalmanAxis, ToolKalmanParams};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::borrow::Cow;
use std::sync::Mutex;

/// The model's arrays, checked for shape, row-major.
struct Dense {
    n: usize,
    m: usize,
    f: Vec<f64>,
    h: Vec<f64>,
    q: Vec<f64>,
    r: Vec<f64>,
    x0: Vec<f64>,
    p0: Vec<f64>,
}

/// The most states and measurements per sample the array interface takes (the filter itself is
/// fixed-size: each size is its own compiled filter).
const MAX_STATES: usize = 8;
const MAX_MEASUREMENTS: usize = 4;

fn dense(
    f: &Bound<'_, PyAny>,
    h: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: &Bound<'_, PyAny>,
    x0: &Bound<'_, PyAny>,
    p0: &Bound<'_, PyAny>,
) -> PyResult<Dense> {
    let (n, n2, f) = matrix(f, "F")?;
    if n != n2 {
        return Err(value_error("F", format!("must be square, is {n}×{n2}")));
    }
    if n == 0 || n > MAX_STATES {
        return Err(value_error("F", format!("{n} states; 1 to {MAX_STATES} are supported")));
    }
    let (m, hn, h) = matrix(h, "H")?;
    if hn != n {
        return Err(value_error(
            "H",
            format!("is {m}×{hn}, must have {n} columns (the states of F)"),
        ));
    }
    if m == 0 || m > MAX_MEASUREMENTS {
        return Err(value_error(
            "H",
            format!("{m} measurements; 1 to {MAX_MEASUREMENTS} are supported"),
        ));
    }
    let (qr, qc, q) = matrix(q, "Q")?;
    if (qr, qc) != (n, n) {
        return Err(value_error("Q", format!("is {qr}×{qc}, must be {n}×{n}")));
    }
    let (p0r, p0c, p0) = matrix(p0, "P0")?;
    if (p0r, p0c) != (n, n) {
        return Err(value_error("P0", format!("is {p0r}×{p0c}, must be {n}×{n}")));
    }
    // R: variances of the (independent) measurements, or a diagonal matrix of them.
    let r = match matrix(r, "R") {
        Ok((rr, rc, rv)) => {
            if (rr, rc) != (m, m) {
                return Err(value_error("R", format!("is {rr}×{rc}, must be {m}×{m}")));
            }
            for i in 0..m {
                for j in 0..m {
                    if i != j && rv[i * m + j] != 0.0 {
                        return Err(value_error(
                            "R",
                            "off-diagonal entries: the filter updates one measurement at a time and needs independent measurement noise (diagonal R)",
                        ));
                    }
                }
            }
            (0..m).map(|i| rv[i * m + i]).collect()
        }
        Err(_) => {
            let v = vec_of(r, "R")?;
            if v.len() != m {
                return Err(value_error("R", format!("{} variances for {m} measurements", v.len())));
            }
            v
        }
    };
    let x0 = vec_of(x0, "x0")?;
    if x0.len() != n {
        return Err(value_error("x0", format!("{} entries for {n} states", x0.len())));
    }
    Ok(Dense {
        n,
        m,
        f,
        h,
        q,
        r,
        x0,
        p0,
    })
}

/// The measurements `y`: samples × m (a vector when m = 1), borrowed from the array.
enum Measurements<'py> {
    Matrix(Matrix<'py>),
    Vector(Vector<'py>),
}

impl<'py> Measurements<'py> {
    fn read(y: &Bound<'py, PyAny>, m: usize) -> PyResult<Self> {
        let e = match matrix_view(y, "y") {
            Ok(mv) => {
                let (_, ym) = mv.dim();
                if ym != m {
                    return Err(value_error("y", format!("has {ym} columns, H has {m} measurements")));
                }
                return Ok(Self::Matrix(mv));
            }
            Err(e) => e,
        };
        // One measurement: `y` may also be a vector. A 2-D array keeps the 2-D reading's error.
        let two_d = y.cast::<numpy::PyUntypedArray>().is_ok_and(|a| a.ndim() == 2);
        if m != 1 || two_d {
            return Err(e);
        }
        Ok(Self::Vector(vector(y, "y")?))
    }

    /// Samples × m row-major; NaN = missing, an infinity refused.
    fn values(&self, m: usize) -> PyResult<Cow<'_, [f64]>> {
        let y = match self {
            Self::Matrix(mv) => mv.values(),
            Self::Vector(v) => v.as_slice(),
        };
        // The whole scan first (it vectorises); the position only for the message.
        if y.iter().fold(false, |bad, v| bad | v.is_infinite()) {
            let i = y.iter().position(|v| v.is_infinite()).unwrap_or(0);
            return Err(value_error(
                "y",
                format!("sample {} is infinite (NaN marks a missing one)", i / m),
            ));
        }
        Ok(y)
    }
}

/// Means (samples × N) and covariances (samples × N × N, each matrix column-major) of one
/// pass: the filter's own buffers, reinterpreted as `f64`, not copied.
type Pass = (Vec<f64>, Vec<f64>);

/// A pass of the fixed-size path: filtered and predicted, smoothed when asked, the
/// log-likelihood.
struct Passes {
    filtered: Pass,
    predicted: Pass,
    smoothed: Option<Pass>,
    loglik: f64,
}

fn pass<const N: usize>(mean: Vec<SVector<f64, N>>, cov: Vec<SMatrix<f64, N, N>>) -> Pass {
    // Same alignment, sizes multiples of 8 bytes: the casts cannot fail.
    (bytemuck::cast_vec(mean), bytemuck::cast_vec(cov))
}

fn run_sized<const N: usize, const M: usize>(
    d: &Dense,
    y: &[f64],
    smooth: bool,
) -> Result<Passes, kalman::KalmanError> {
    let model = LinearModel::<N, M> {
        f: SMatrix::from_row_slice(&d.f),
        h: SMatrix::from_row_slice(&d.h),
        q: SMatrix::from_row_slice(&d.q),
        r: SVector::from_row_slice(&d.r),
        x0: SVector::from_row_slice(&d.x0),
        p0: SMatrix::from_row_slice(&d.p0),
    };
    model.validate()?;
    // Samples × M row-major is exactly M-vectors in a row (Measurements::read checked M).
    let y: &[SVector<f64, M>] = bytemuck::cast_slice(y);
    // What `filter` does, called directly: the bench's code path (filter_into out of line);
    // through `filter` LLVM inlined it here and the pass measured 3–4 % slower.
    let mut out = kalman::FilterOutput::default();
    kalman::filter_into(&model, y, &mut out)?;
    let smoothed = if smooth {
        let mut s = kalman::SmootherOutput::default();
        kalman::smooth_into(&model, &out, &mut s)?;
        Some(pass(s.mean, s.cov))
    } else {
        None
    };
    Ok(Passes {
        loglik: out.loglik,
        filtered: pass(out.mean, out.cov),
        predicted: pass(out.predicted_mean, out.predicted_cov),
        smoothed,
    })
}

macro_rules! dispatch {
    ($d:expr, $y:expr, $smooth:expr; $($n:literal),*; $ms:tt) => {
        match $d.n {
            $( $n => dispatch!(@m $d, $y, $smooth, $n; $ms), )*
            _ => unreachable!("sizes checked in dense()"),
        }
    };
    (@m $d:expr, $y:expr, $smooth:expr, $n:literal; [$($m:literal),*]) => {
        match $d.m {
            $( $m => run_sized::<$n, $m>($d, $y, $smooth), )*
            _ => unreachable!("sizes checked in dense()"),
        }
    };
}

fn run(d: &Dense, y: &[f64], smooth: bool) -> PyResult<Passes> {
    dispatch!(d, y, smooth; 1, 2, 3, 4, 5, 6, 7, 8; [1, 2, 3, 4]).map_err(err)
}

fn pass_arrays<'py>(py: Python<'py>, d: &Dense, p: Pass) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
    let samples = p.0.len() / d.n;
    let mean = array2(py, samples, d.n, p.0)?.into_any();
    // nalgebra stores each matrix column-major: as (samples, N, N) row-major that is Pᵀ, so
    // the array handed out is the strided view with the last two axes swapped (P itself).
    let cov = array(py, p.1)
        .reshape([samples, d.n, d.n])?
        .call_method1(pyo3::intern!(py, "swapaxes"), (1, 2))?;
    Ok((mean, cov))
}

/// A matrix argument of the any-size path: one `rows × cols` matrix, or a stack of them
/// `(samples, rows, cols)`, float64.
fn per_sample(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<PerSample> {
    if let Ok(a) = obj.cast::<numpy::PyUntypedArray>()
        && a.ndim() == 3
    {
        let Ok(a) = obj.extract::<numpy::PyReadonlyArray3<'_, f64>>() else {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "{name}: expected a float64 array, got dtype {}",
                a.dtype()
            )));
        };
        let v = a.as_array();
        let (_, r, c) = v.dim();
        return Ok(PerSample::Varying(
            v.outer_iter()
                .map(|m| DMatrix::from_fn(r, c, |i, j| m[(i, j)]))
                .collect(),
        ));
    }
    let (r, c, v) = matrix(obj, name)?;
    Ok(PerSample::Constant(DMatrix::from_row_slice(r, c, &v)))
}

/// `R` for the any-size path: a vector of variances, a matrix, or a stack of matrices.
fn noise_r(obj: &Bound<'_, PyAny>) -> PyResult<PerSample> {
    let is_vector = obj
        .cast::<numpy::PyUntypedArray>()
        .map_or_else(|_| obj.extract::<Vec<f64>>().is_ok(), |a| a.ndim() == 1);
    if is_vector {
        let v = vec_of(obj, "R")?;
        return Ok(PerSample::Constant(DMatrix::from_diagonal(&DVector::from_vec(v))));
    }
    per_sample(obj, "R")
}

/// The fixed-size path takes the model when it is constant, `R` diagonal, without control and
/// small enough (each size its own compiled filter).
fn fixed_size(f: &Bound<'_, PyAny>, h: &Bound<'_, PyAny>, q: &Bound<'_, PyAny>, r: &Bound<'_, PyAny>) -> bool {
    let two_d = |o: &Bound<'_, PyAny>| o.cast::<numpy::PyUntypedArray>().map_or(true, |a| a.ndim() <= 2);
    if !(two_d(f) && two_d(h) && two_d(q) && two_d(r)) {
        return false;
    }
    let Ok((n, _, _)) = matrix(f, "F") else { return false };
    let Ok((m, _, _)) = matrix(h, "H") else { return false };
    if n == 0 || n > MAX_STATES || m == 0 || m > MAX_MEASUREMENTS {
        return false;
    }
    match matrix(r, "R") {
        Ok((rr, rc, rv)) => rr == rc && (0..rr).all(|i| (0..rc).all(|j| i == j || rv[i * rc + j] == 0.0)),
        Err(_) => true,
    }
}

/// The linear-Gaussian model `x_{t+1} = F_t x_t + B_t u_t + w_t`, `y_t = H_t x_t + v_t`
/// (`w ~ N(0, Q_t)`, `v ~ N(0, R_t)`, `x₀ ~ N(x0, P0)`: the prior of sample 0, pykalman's
/// convention) filtered on `y` (samples × m; NaN = not measured) and smoothed (RTS) when
/// `smooth`. `F`, `H`, `Q`, `R`, `B` are matrices or `(samples, rows, cols)` stacks (sample t's
/// `F`, `Q`, `B u` carry it to t + 1); `R` a full covariance or a vector of variances; `u`
/// (samples × p) the control. Any state size. A dict: `filtered_mean`, `filtered_cov`,
/// `predicted_mean`, `predicted_cov`, `smoothed_mean`, `smoothed_cov` (None unless smoothed),
/// `loglik` (ln p(y)).
#[pyfunction]
#[pyo3(name = "kalman", signature = (F, H, Q, R, x0, P0, y, B = None, u = None, smooth = false))]
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn kalman_py<'py>(
    py: Python<'py>,
    F: &Bound<'py, PyAny>,
    H: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: &Bound<'py, PyAny>,
    x0: &Bound<'py, PyAny>,
    P0: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    B: Option<&Bound<'py, PyAny>>,
    u: Option<&Bound<'py, PyAny>>,
    smooth: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    if B.is_some() != u.is_some() {
        return Err(value_error("B", "the control needs both B and u"));
    }
    if B.is_none() && fixed_size(F, H, Q, R) {
        let d = dense(F, H, Q, R, x0, P0)?;
        let y = Measurements::read(y, d.m)?;
        let y = y.values(d.m)?;
        let out = py.detach(|| run(&d, &y, smooth))?;
        let (m, c) = pass_arrays(py, &d, out.filtered)?;
        dict.set_item("filtered_mean", m)?;
        dict.set_item("filtered_cov", c)?;
        let (m, c) = pass_arrays(py, &d, out.predicted)?;
        dict.set_item("predicted_mean", m)?;
        dict.set_item("predicted_cov", c)?;
        match out.smoothed {
            Some(p) => {
                let (m, c) = pass_arrays(py, &d, p)?;
                dict.set_item("smoothed_mean", m)?;
                dict.set_item("smoothed_cov", c)?;
            }
            None => {
                dict.set_item("smoothed_mean", py.None())?;
                dict.set_item("smoothed_cov", py.None())?;
            }
        }
        dict.set_item("loglik", out.loglik)?;
        return Ok(dict);
    }
    let model_f = per_sample(F, "F")?;
    let model_h = per_sample(H, "H")?;
    let n = vec_of(x0, "x0")?.len();
    let m = model_h.at(0).nrows();
    let ys = Measurements::read(y, m)?;
    let yv = ys.values(m)?;
    let samples = yv.len().checked_div(m).unwrap_or(0);
    let control = match (B, u) {
        (Some(b), Some(u)) => {
            let b = per_sample(b, "B")?;
            let (ur, uc, uv) = match matrix(u, "u") {
                Ok(t) => t,
                Err(_) => {
                    let v = vec_of(u, "u")?;
                    (v.len(), 1, v)
                }
            };
            if ur + 1 < samples {
                return Err(value_error(
                    "u",
                    format!("{ur} samples of control for {samples} measurements"),
                ));
            }
            let transitions = samples.saturating_sub(1);
            // A stack of B must cover every transition, as F's and Q's must (never the last
            // one reused for the rest).
            if let PerSample::Varying(v) = &b
                && v.len() < transitions
            {
                return Err(value_error(
                    "B",
                    format!("is given for {} samples, {transitions} are needed", v.len()),
                ));
            }
            let mut effects = Vec::with_capacity(transitions);
            for t in 0..transitions {
                let bt = b.at(t);
                if bt.shape() != (n, uc) {
                    return Err(value_error(
                        "B",
                        format!(
                            "is {}×{}, must be {n}×{uc} (states × controls of u)",
                            bt.nrows(),
                            bt.ncols()
                        ),
                    ));
                }
                effects.push(bt * DVector::from_row_slice(&uv[t * uc..(t + 1) * uc]));
            }
            Some(effects)
        }
        _ => None,
    };
    let (p0r, p0c, p0) = matrix(P0, "P0")?;
    let model = GaussianModel {
        f: model_f,
        h: model_h,
        q: per_sample(Q, "Q")?,
        r: noise_r(R)?,
        control,
        x0: DVector::from_vec(vec_of(x0, "x0")?),
        p0: DMatrix::from_row_slice(p0r, p0c, &p0),
    };
    let out = py.detach(|| model.run(&yv, smooth)).map_err(err)?;
    let t = out.filtered_mean.len() / out.n.max(1);
    let means = |v: Vec<f64>| array2(py, t, n, v);
    let covs = |v: Vec<f64>| -> PyResult<Bound<'py, PyAny>> { Ok(array(py, v).reshape([t, n, n])?.into_any()) };
    dict.set_item("filtered_mean", means(out.filtered_mean)?)?;
    dict.set_item("filtered_cov", covs(out.filtered_cov)?)?;
    dict.set_item("predicted_mean", means(out.predicted_mean)?)?;
    dict.set_item("predicted_cov", covs(out.predicted_cov)?)?;
    if smooth {
        dict.set_item("smoothed_mean", means(out.smoothed_mean)?)?;
        dict.set_item("smoothed_cov", covs(out.smoothed_cov)?)?;
    } else {
        dict.set_item("smoothed_mean", py.None())?;
        dict.set_item("smoothed_cov", py.None())?;
    }
    dict.set_item("loglik", out.loglik)?;
    Ok(dict)
}

/// The complementary filter of eq. 10 on one axis: `ẑ = G yc + (1 − G) ya`, `ya` the
/// trapezoidal double integral of `acc` (m/s², from rest) with its least-squares quadratic
/// removed from `ya − yc` (the drift G passes anyway), `G` a zero-phase Butterworth low-pass of
/// `order` at `cutoff_hz` (Hz, MATLAB padding) at sample rate `fs_hz`; `yc` the kinematic
/// position (m). Exactly the engine's `Estimator.complementary` on one axis.
#[pyfunction]
#[pyo3(signature = (yc, acc, cutoff_hz, fs_hz, order = 2))]
pub fn complementary_blend<'py>(
    py: Python<'py>,
    yc: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    cutoff_hz: f64,
    fs_hz: f64,
    order: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let measured = axis_signals(yc, acc, fs_hz)?;
    let mut cf = ilc_estimate::ComplementaryFilter::new(vec![one_axis()], order, cutoff_hz, fs_hz).map_err(err)?;
    let cmd = command_from(&measured);
    let z = py
        .detach(|| cf.estimate(&cmd, &measured).map_err(|e| e.to_string()))
        .map_err(err)?;
    Ok(array(py, z.get("z").map_err(err)?.to_vec()))
}

/// Tunes the cutoff of the complementary filter's `G` as the paper did (section 6.2): the
/// candidate (Hz) with the smallest maximum error |ẑ − truth| (m) on one trial of one axis.
/// Returns `(cutoff_hz, max_error_m)`.
#[pyfunction]
#[pyo3(signature = (yc, acc, truth, candidates_hz, fs_hz, order = 2))]
pub fn tune_complementary<'py>(
    py: Python<'py>,
    yc: &Bound<'py, PyAny>,
    acc: &Bound<'py, PyAny>,
    truth: &Bound<'py, PyAny>,
    candidates_hz: &Bound<'py, PyAny>,
    fs_hz: f64,
    order: usize,
) -> PyResult<(f64, f64)> {
    let measured = axis_signals(yc, acc, fs_hz)?;
    let t = vector(truth, "truth")?.as_slice().into_owned();
    finite(&t, "truth")?;
    let truth = ilc_core::Signals::new(1.0 / fs_hz, vec![ilc_core::Channel::new("z", "m", t)]).map_err(err)?;
    let candidates = vec_of(candidates_hz, "candidates_hz")?;
    let cmd = command_from(&measured);
    py.detach(|| {
        ilc_estimate::tune_cutoff(&[one_axis()], order, &candidates, &cmd, &measured, &truth).map_err(|e| e.to_string())
    })
    .map_err(err)
}

fn one_axis() -> AxisChannels {
    AxisChannels::new("z", "yc", "acc")
}

/// One axis's `yc` (m) and `acc` (m/s²) as measured signals at `fs_hz`.
fn axis_signals(yc: &Bound<'_, PyAny>, acc: &Bound<'_, PyAny>, fs_hz: f64) -> PyResult<ilc_core::Signals> {
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(value_error("fs_hz", format!("{fs_hz} Hz must be positive")));
    }
    let yc = vector(yc, "yc")?.as_slice().into_owned();
    let acc = vector(acc, "acc")?.as_slice().into_owned();
    finite(&yc, "yc")?;
    finite(&acc, "acc")?;
    if yc.len() != acc.len() {
        return Err(value_error(
            "acc",
            format!("{} samples, yc has {}", acc.len(), yc.len()),
        ));
    }
    ilc_core::Signals::new(
        1.0 / fs_hz,
        vec![
            ilc_core::Channel::new("yc", "m", yc),
            ilc_core::Channel::new("acc", "m/s^2", acc),
        ],
    )
    .map_err(err)
}

/// The double integral of an acceleration (m/s²) sampled every `ts` s, from rest (m).
#[pyfunction]
pub fn double_integral<'py>(py: Python<'py>, acc: &Bound<'py, PyAny>, ts: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(value_error("ts", format!("{ts} s must be positive")));
    }
    let a = vec_of(acc, "acc")?;
    finite(&a, "acc")?;
    Ok(array(py, ilc_estimate::double_integral(&a, ts)))
}

/// An estimator of the framework (complementary filter, tool Kalman model, measured channels):
/// `estimate(command, measured)` from Python, or the engine's estimator in `run_engine`.
#[pyclass(module = "ilc", name = "Estimator")]
pub struct RustEstimator {
    pub(crate) inner: Mutex<Box<dyn ilc_core::Estimator + Send>>,
    /// Where Python callbacks inside the estimator (EKF kinematics) keep their exception.
    pub(crate) raised: Option<crate::engine::Raised>,
    recipe: Recipe,
}

impl RustEstimator {
    fn of(e: impl ilc_core::Estimator + Send + 'static, recipe: Recipe) -> Self {
        Self {
            inner: Mutex::new(Box::new(e)),
            raised: None,
            recipe,
        }
    }
}

fn axes_of(axes: Vec<(String, String, String)>) -> Vec<AxisChannels> {
    axes.iter().map(|(o, p, a)| AxisChannels::new(o, p, a)).collect()
}

#[pymethods]
impl RustEstimator {
    /// The complementary filter (eq. 10) per axis `(output, position, acceleration)` channel
    /// names, `G` a zero-phase Butterworth of `order` at `cutoff_hz` (Hz), sample rate `fs_hz`.
    #[staticmethod]
    #[pyo3(signature = (axes, cutoff_hz, fs_hz, order = 2))]
    fn complementary(
        py: Python<'_>,
        axes: Vec<(String, String, String)>,
        cutoff_hz: f64,
        fs_hz: f64,
        order: usize,
    ) -> PyResult<Self> {
        let recipe = Recipe::new(py, Some("complementary"), (axes.clone(), cutoff_hz, fs_hz, order))?;
        let cf = ilc_estimate::ComplementaryFilter::new(axes_of(axes), order, cutoff_hz, fs_hz).map_err(err)?;
        Ok(Self::of(cf, recipe))
    }

    /// The tool Kalman model per axis `(output, position, acceleration)`: rigid motion driven
    /// by white jerk, an accelerometer bias and, per axis, an optional structural mode
    /// `(frequency_hz, damping, coupling)`; filtered, then RTS-smoothed when `smooth`.
    #[staticmethod]
    #[pyo3(signature = (axes, modes = None, jerk_psd = 50.0, bias_walk = 1e-6, position_std_m = 1e-4, accel_std = 0.07, smooth = true))]
    #[allow(clippy::too_many_arguments)]
    fn tool_kalman(
        py: Python<'_>,
        axes: Vec<(String, String, String)>,
        modes: Option<Vec<Option<(f64, f64, f64)>>>,
        jerk_psd: f64,
        bias_walk: f64,
        position_std_m: f64,
        accel_std: f64,
        smooth: bool,
    ) -> PyResult<Self> {
        let recipe = Recipe::new(
            py,
            Some("tool_kalman"),
            (
                axes.clone(),
                modes.clone(),
                jerk_psd,
                bias_walk,
                position_std_m,
                accel_std,
                smooth,
            ),
        )?;
        let channels = axes_of(axes);
        let modes = modes.unwrap_or_else(|| vec![None; channels.len()]);
        if modes.len() != channels.len() {
            return Err(value_error(
                "modes",
                format!("{} entries for {} axes", modes.len(), channels.len()),
            ));
        }
        let axes = channels
            .into_iter()
            .zip(modes)
            .map(|(channels, m)| KalmanAxis {
                channels,
                mode: m.map(|(frequency_hz, damping, coupling)| AxisMode {
                    frequency_hz,
                    damping,
                    coupling,
                }),
            })
            .collect();
        let params = ToolKalmanParams {
            jerk_psd,
            bias_walk,
            position_std_m,
            accel_std,
            smooth,
        };
        Ok(Self::of(
            ilc_estimate::ToolKalman::new(axes, params).map_err(err)?,
            recipe,
        ))
    }

    /// The measured channels as the estimate: `{output: measured channel}` (the paper's case 1
    /// learns on the motor angles).
    #[staticmethod]
    fn measured(py: Python<'_>, channels: Vec<(String, String)>) -> PyResult<Self> {
        let recipe = Recipe::new(py, Some("measured"), (channels.clone(),))?;
        Ok(Self::of(ilc_core::MeasuredChannels::new(channels), recipe))
    }

    /// The extended Kalman filter/smoother of the tool position through any robot's
    /// kinematics (a Python object with `inverse(p)`, `forward(q)`, optionally `jacobian(q)` and
    /// `joint_count`): joint channels `joints` as `(name, scale to joint units)`, accelerometer
    /// channels `accel` along task X, Y, Z (None for an axis without one), output names
    /// `outputs`; `modes` per task axis `(frequency_hz, damping, coupling)` or None; `home` (m) a
    /// reachable tool point to count the joints by when the object has no `joint_count`.
    #[staticmethod]
    #[pyo3(
        signature = (kinematics, joints, accel, outputs = ("x".to_string(), "y".to_string(), "z".to_string()), modes = None, jerk_psd = 50.0, bias_walk = 1e-6, accel_std = 0.07, joint_std = 1e-4, constraint_std_m = 1e-4, smooth = true, home = [0.0, 0.0, 0.0]),
        text_signature = "(kinematics, joints, accel, outputs=('x', 'y', 'z'), modes=None, jerk_psd=50.0, bias_walk=1e-06, accel_std=0.07, joint_std=0.0001, constraint_std_m=0.0001, smooth=True, home=(0.0, 0.0, 0.0))"
    )]
    #[allow(clippy::too_many_arguments)]
    fn ekf(
        kinematics: &Bound<'_, PyAny>,
        joints: Vec<(String, f64)>,
        accel: [Option<String>; 3],
        outputs: (String, String, String),
        modes: Option<[Option<(f64, f64, f64)>; 3]>,
        jerk_psd: f64,
        bias_walk: f64,
        accel_std: f64,
        joint_std: f64,
        constraint_std_m: f64,
        smooth: bool,
        home: [f64; 3],
    ) -> PyResult<Self> {
        let recipe = Recipe::new(
            kinematics.py(),
            Some("ekf"),
            (
                kinematics.clone(),
                joints.clone(),
                accel.clone(),
                outputs.clone(),
                modes,
                jerk_psd,
                bias_walk,
                accel_std,
                joint_std,
                constraint_std_m,
                smooth,
                home,
            ),
        )?;
        let kin = crate::kinematics::PyKinematics::new(kinematics, home)?;
        let raised = kin.raised.clone();
        let modes = modes.unwrap_or([None; 3]).map(|m| {
            m.map(|(frequency_hz, damping, coupling)| AxisMode {
                frequency_hz,
                damping,
                coupling,
            })
        });
        let params = ilc_estimate::EkfParams {
            axis: ToolKalmanParams {
                jerk_psd,
                bias_walk,
                accel_std,
                smooth,
                ..ToolKalmanParams::default()
            },
            joint_std,
            constraint_std_m,
        };
        let channels = ilc_estimate::EkfChannels {
            joints,
            accel,
            outputs: [outputs.0, outputs.1, outputs.2],
        };
        let ekf = ilc_estimate::KinematicEkf::new(kin, channels, modes, params, smooth).map_err(err)?;
        Ok(Self {
            inner: Mutex::new(Box::new(ekf)),
            raised: Some(raised),
            recipe,
        })
    }

    /// Pickles as the constructor call it was made by (a fresh estimator of the same
    /// parameters; an EKF's kinematics object is pickled with it).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        slf.borrow().recipe.reduce(slf.as_any())
    }

    /// The estimator's name in reports.
    #[getter]
    fn name(&self) -> PyResult<String> {
        Ok(lock(&self.inner, "Estimator")?.name())
    }

    /// The estimate from `measured` (`{channel: array}` sampled every `sample_time_s` s) for
    /// trial `command` (None: a command of the measured channels, for estimators that do not
    /// read the command).
    #[pyo3(signature = (measured, sample_time_s, command = None))]
    fn estimate<'py>(
        &self,
        py: Python<'py>,
        measured: &Bound<'py, PyAny>,
        sample_time_s: f64,
        command: Option<PyRef<'py, TrialCommandPy>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        if !(sample_time_s.is_finite() && sample_time_s > 0.0) {
            return Err(value_error(
                "sample_time_s",
                format!("{sample_time_s} s must be positive"),
            ));
        }
        let m = dict_to_signals(measured, sample_time_s, &[], "measured")?;
        let cmd = match command {
            Some(c) => c.inner.clone(),
            None => command_from(&m),
        };
        let mut guard = lock(&self.inner, "Estimator")?;
        let est: &mut (dyn ilc_core::Estimator + Send) = &mut **guard;
        let z = py.detach(|| est.estimate(&cmd, &m).map_err(|e| e.to_string()));
        let z = z.map_err(|e| self.raised.as_ref().and_then(|r| r.take()).unwrap_or_else(|| err(e)))?;
        signals_to_dict(py, &z)
    }
}
