//! Signal processing: Butterworth design, `lfilter`, zero-phase `filtfilt`, transfer operators
//! with their frequency responses and stable inverses.

use crate::convert::{Array1, Recipe, array, err, finite, value_error, vec_of, vector};
use ilc_dsp::{BandType, LinearOperator, Padding, StableInverse};
use numpy::{Complex64, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

fn band(btype: &str) -> PyResult<BandType> {
    match btype {
        "low" | "lowpass" => Ok(BandType::Low),
        "high" | "highpass" => Ok(BandType::High),
        other => Err(value_error("btype", format!("{other:?} is not \"low\" or \"high\""))),
    }
}

fn padding(p: &Bound<'_, PyAny>) -> PyResult<Padding> {
    if let Ok(n) = p.extract::<usize>() {
        return Ok(Padding::Samples(n));
    }
    match p.extract::<String>()?.as_str() {
        "scipy" => Ok(Padding::Scipy),
        "matlab" => Ok(Padding::Matlab),
        other => Err(value_error(
            "padding",
            format!("{other:?} is not \"scipy\", \"matlab\" or a pad length"),
        )),
    }
}

/// Digital Butterworth filter `(b, a)`: `order` ≥ 1, −3 dB at `cutoff_hz` (Hz) in (0, fs/2),
/// sample rate `fs_hz` (Hz), `btype` "low" or "high". Equals `scipy.signal.butter(order,
/// cutoff_hz, btype, fs=fs_hz)`.
#[pyfunction]
#[pyo3(signature = (order, cutoff_hz, fs_hz, btype = "low"))]
pub fn butter<'py>(
    py: Python<'py>,
    order: usize,
    cutoff_hz: f64,
    fs_hz: f64,
    btype: &str,
) -> PyResult<(Array1<'py>, Array1<'py>)> {
    let (b, a) = ilc_dsp::butter(order, cutoff_hz, band(btype)?, fs_hz).map_err(err)?;
    Ok((array(py, b), array(py, a)))
}

/// `y = B(q⁻¹)/A(q⁻¹) x` from rest, or from state `zi` (then returns `(y, zf)`), as
/// `scipy.signal.lfilter(b, a, x, zi=zi)`.
#[pyfunction]
#[pyo3(signature = (b, a, x, zi = None))]
pub fn lfilter<'py>(
    py: Python<'py>,
    b: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    zi: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (b, a) = (vec_of(b, "b")?, vec_of(a, "a")?);
    let xv = vector(x, "x")?;
    let x = xv.as_slice();
    finite(&x, "x")?;
    match zi {
        None => {
            let y = py.detach(|| ilc_dsp::lfilter(&b, &a, &x).map_err(|e| e.to_string()));
            Ok(array(py, y.map_err(err)?).into_any())
        }
        Some(zi) => {
            let zi = vec_of(zi, "zi")?;
            let out = py.detach(|| ilc_dsp::lfilter_with_state(&b, &a, &x, &zi).map_err(|e| e.to_string()));
            let (y, zf) = out.map_err(err)?;
            Ok((array(py, y), array(py, zf)).into_pyobject(py)?.into_any())
        }
    }
}

/// The steady-state initial condition of `lfilter` for a unit step, as
/// `scipy.signal.lfilter_zi(b, a)`.
#[pyfunction]
pub fn lfilter_zi<'py>(
    py: Python<'py>,
    b: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(array(
        py,
        ilc_dsp::lfilter_zi(&vec_of(b, "b")?, &vec_of(a, "a")?).map_err(err)?,
    ))
}

/// Zero-phase filtering `Q = H(q) H(q⁻¹)` (the paper's Q filter, eq. 7): forward, then
/// backward, odd extension at both ends, each pass started in steady state. `padding`:
/// "scipy" (`scipy.signal.filtfilt`'s default, 3·max(len a, len b)), "matlab" (MATLAB's
/// `filtfilt`, 3·(max − 1)) or a pad length in samples.
#[pyfunction]
#[pyo3(signature = (b, a, x, padding = None))]
pub fn filtfilt<'py>(
    py: Python<'py>,
    b: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    padding: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let pad = padding.map(self::padding).transpose()?.unwrap_or(Padding::Scipy);
    let (b, a) = (vec_of(b, "b")?, vec_of(a, "a")?);
    let xv = vector(x, "x")?;
    let x = xv.as_slice();
    finite(&x, "x")?;
    // Reads the caller's array in place with the GIL released, as NumPy's own loops do.
    let y = py.detach(|| ilc_dsp::filtfilt(&b, &a, &x, pad).map_err(|e| e.to_string()));
    Ok(array(py, y.map_err(err)?))
}

/// A discrete transfer operator `q^shift B(q⁻¹)/A(q⁻¹)` on one trial (zero initial state; a
/// positive shift is a lead, non-causal over the trial).
#[pyclass(module = "ilc", frozen)]
#[derive(Clone)]
pub struct TransferOperator {
    pub(crate) inner: ilc_dsp::TransferOperator,
}

#[pymethods]
impl TransferOperator {
    #[new]
    #[pyo3(signature = (b, a, shift = 0))]
    fn new(b: &Bound<'_, PyAny>, a: &Bound<'_, PyAny>, shift: i64) -> PyResult<Self> {
        Ok(Self {
            inner: ilc_dsp::TransferOperator::new(&vec_of(b, "b")?, &vec_of(a, "a")?, shift).map_err(err)?,
        })
    }

    /// Numerator coefficients `[b₀, b₁, …]`.
    #[getter]
    fn b<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.inner.b().to_vec())
    }

    /// Denominator coefficients `[1, a₁, …]`.
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array(py, self.inner.a().to_vec())
    }

    /// The shift in samples (positive: lead).
    #[getter]
    fn shift(&self) -> i64 {
        self.inner.shift()
    }

    /// The DC gain `B(1)/A(1)`.
    #[getter]
    fn dc_gain(&self) -> f64 {
        self.inner.dc_gain()
    }

    /// `y = H x` over one trial.
    fn apply<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let xv = vector(x, "x")?;
        let x = xv.as_slice();
        finite(&x, "x")?;
        Ok(array(py, self.inner.apply(&x)))
    }

    /// The first `n` samples of the impulse response.
    fn impulse_response<'py>(&self, py: Python<'py>, n: usize) -> Bound<'py, PyArray1<f64>> {
        array(py, self.inner.impulse_response(n))
    }

    /// `H(e^{iωTs})` at `freqs_hz` (Hz) for sample rate `fs_hz` (Hz), complex.
    fn frequency_response<'py>(
        &self,
        py: Python<'py>,
        freqs_hz: &Bound<'py, PyAny>,
        fs_hz: f64,
    ) -> PyResult<Bound<'py, PyArray1<Complex64>>> {
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(value_error("fs_hz", format!("{fs_hz} must be positive")));
        }
        let f = vec_of(freqs_hz, "freqs_hz")?;
        let r: Vec<Complex64> = self
            .inner
            .frequency_response(&f, fs_hz)
            .into_iter()
            .map(|c| Complex64::new(c.re, c.im))
            .collect();
        Ok(PyArray1::from_vec(py, r))
    }

    /// The stable inverse of this operator (non-minimum-phase zeros inverted anti-causally).
    fn stable_inverse(slf: &Bound<'_, Self>) -> PyResult<StableInverseOp> {
        Ok(StableInverseOp {
            inner: StableInverse::new(&slf.get().inner).map_err(err)?,
            recipe: Recipe::from_method(slf.py(), slf.clone().into_any().unbind(), "stable_inverse", ())?,
        })
    }

    /// Pickles as `TransferOperator(b, a, shift)`.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let op = &slf.get().inner;
        let recipe = Recipe::new(py, None, (op.b().to_vec(), op.a().to_vec(), op.shift()))?;
        recipe.reduce(slf.as_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "TransferOperator(b={:?}, a={:?}, shift={})",
            self.inner.b(),
            self.inner.a(),
            self.inner.shift()
        )
    }
}

/// The stable inverse `G⁻¹` of a transfer operator over one trial: the minimum-phase part run
/// forward, the non-minimum-phase part backward (the model-inverse law's L, eq. 7).
#[pyclass(module = "ilc", frozen, name = "StableInverse")]
pub struct StableInverseOp {
    inner: StableInverse,
    recipe: Recipe,
}

#[pymethods]
impl StableInverseOp {
    /// Pickles as the operator's `stable_inverse()`.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        slf.get().recipe.reduce(slf.as_any())
    }

    /// `y = G⁻¹ x` over one trial.
    fn apply<'py>(&self, py: Python<'py>, x: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let xv = vector(x, "x")?;
        let x = xv.as_slice();
        finite(&x, "x")?;
        let mut y = vec![0.0; x.len()];
        self.inner.apply_into(&x, &mut y, &mut Vec::new());
        Ok(array(py, y))
    }

    /// How many zeros of G lie outside the unit circle (inverted backward in time).
    #[getter]
    fn non_minimum_phase_zeros(&self) -> usize {
        self.inner.non_minimum_phase_zeros()
    }
}
