//! Identification: PRBS excitation, ARX and output-error fits, the Welch frequency response
//! with its coherence.

use crate::convert::{Array1, array, err, value_error, vector};
use crate::dsp::TransferOperator;
use ilc_ident::Detrend;
use ilc_ident::Structure;
use numpy::{Complex64, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A pseudo-random binary sequence of ±`amplitude` from a `bits`-bit maximum-length shift
/// register, each bit held `hold` samples, seeded (the identification trials' input).
#[pyfunction]
#[pyo3(signature = (bits, hold, amplitude, seed = 1))]
pub fn prbs<'py>(
    py: Python<'py>,
    bits: u32,
    hold: usize,
    amplitude: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(array(py, ilc_ident::prbs(bits, hold, amplitude, seed).map_err(err)?))
}

fn fit_dict<'py>(py: Python<'py>, fit: ilc_ident::Fit) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let op = fit.operator().map_err(err)?;
    d.set_item("a", array(py, fit.a.clone()))?;
    d.set_item("b", array(py, fit.b.clone()))?;
    d.set_item("nk", fit.nk)?;
    d.set_item("loss", fit.loss)?;
    d.set_item("fit_percent", fit.fit_percent)?;
    d.set_item("model", TransferOperator { inner: op })?;
    Ok(d)
}

fn data(u: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, Vec<f64>)> {
    let (u, y) = (
        vector(u, "u")?.as_slice().into_owned(),
        vector(y, "y")?.as_slice().into_owned(),
    );
    if u.len() != y.len() {
        return Err(value_error("y", format!("{} samples, u has {}", y.len(), u.len())));
    }
    Ok((u, y))
}

/// Least-squares ARX fit `A(q⁻¹) y = q^-nk B(q⁻¹) u + e`: a dict with `a` = [1, a₁, …],
/// `b`, `nk`, `loss` (mean square one-step residual), `fit_percent` (simulation fit) and
/// `model` (a TransferOperator).
#[pyfunction]
#[pyo3(signature = (u, y, na, nb, nk = 0))]
pub fn arx<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    na: usize,
    nb: usize,
    nk: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let (u, y) = data(u, y)?;
    let fit = py
        .detach(|| ilc_ident::arx(&u, &y, Structure { na, nb, nk }))
        .map_err(err)?;
    fit_dict(py, fit)
}

/// Output-error fit `y = q^-nk B/A u + e`, same dict as `arx`. `method` "pem" (the default)
/// minimises the simulation error `Σ (y − ŷ)²` (Levenberg–Marquardt on the exact Jacobian from
/// the Steiglitz–McBride estimate, MATLAB's `oe`); "steiglitz-mcbride" stops at that
/// estimate's fixed point (iterated ARX on prefiltered data: close to the minimum, not at it on
/// noisy data). `max_iter` bounds each stage's iterations.
#[pyfunction]
#[pyo3(
    signature = (u, y, na, nb, nk = 0, max_iter = 50, method = "pem"),
    text_signature = "(u, y, na, nb, nk=0, max_iter=50, method='pem')"
)]
#[allow(clippy::too_many_arguments)]
pub fn output_error<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    na: usize,
    nb: usize,
    nk: usize,
    max_iter: usize,
    method: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let (u, y) = data(u, y)?;
    let s = Structure { na, nb, nk };
    let fit = match method {
        "pem" => py.detach(|| ilc_ident::output_error_pem(&u, &y, s, max_iter)),
        "steiglitz-mcbride" => py.detach(|| ilc_ident::output_error(&u, &y, s, max_iter)),
        other => {
            return Err(value_error(
                "method",
                format!("{other:?} is not \"pem\" or \"steiglitz-mcbride\""),
            ));
        }
    }
    .map_err(err)?;
    fit_dict(py, fit)
}

/// SciPy's `detrend` argument: a name or `False`.
#[derive(Debug, FromPyObject)]
pub enum DetrendArg {
    /// `False` (no detrending); `True` is refused.
    Flag(bool),
    /// "constant" or "linear".
    Name(String),
}

/// Welch-averaged H1 estimate of the map from `u` to `y` (periodic Hann segments of
/// `segment` samples, 50 % overlap) at `freqs_hz` (Hz), sample rate `fs_hz`: `(response,
/// coherence)`, complex and real arrays. Each segment is detrended first as `detrend` says:
/// "constant" (its mean, SciPy's default for `csd`/`welch`), "linear" (its least-squares line)
/// or False / None (nothing).
#[pyfunction]
#[pyo3(
    signature = (u, y, segment, freqs_hz, fs_hz, detrend = Some(DetrendArg::Name("constant".into()))),
    text_signature = "(u, y, segment, freqs_hz, fs_hz, detrend='constant')"
)]
pub fn welch_response<'py>(
    py: Python<'py>,
    u: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
    segment: usize,
    freqs_hz: &Bound<'py, PyAny>,
    fs_hz: f64,
    detrend: Option<DetrendArg>,
) -> PyResult<(Array1<'py, Complex64>, Array1<'py>)> {
    let detrend = match detrend {
        None | Some(DetrendArg::Flag(false)) => Detrend::None,
        Some(DetrendArg::Name(n)) if n == "constant" => Detrend::Constant,
        Some(DetrendArg::Name(n)) if n == "linear" => Detrend::Linear,
        Some(other) => {
            return Err(value_error(
                "detrend",
                format!("{other:?} is not \"constant\", \"linear\", False or None"),
            ));
        }
    };
    let (u, y) = data(u, y)?;
    let f = vector(freqs_hz, "freqs_hz")?.as_slice().into_owned();
    let r = py
        .detach(|| ilc_ident::welch_response_with(&u, &y, segment, &f, fs_hz, detrend))
        .map_err(err)?;
    let resp: Vec<Complex64> = r.response.iter().map(|c| Complex64::new(c.re, c.im)).collect();
    Ok((PyArray1::from_vec(py, resp), array(py, r.coherence)))
}
