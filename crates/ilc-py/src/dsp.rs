//! Signal processing shaped like `scipy.signal`: Butterworth design in every band and output
//! form, `lfilter`, `filtfilt`, `sosfilt`, `sosfiltfilt` on N-D arrays along any axis; transfer
//! operators with their frequency responses and stable inverses.

use crate::convert::{Recipe, array, array2, err, finite, value_error, vec_of, vector};
use crate::nd;
use ilc_dsp::{LinearOperator, PadType, Padding, StableInverse, ZeroPhase};
use numpy::ndarray::{ArrayD, Axis, IxDyn};
use numpy::{Complex64, PyArray1, PyArray2, PyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// SciPy's `btype` names (`scipy.signal` accepts the same aliases).
fn band_of(btype: &str, edges: &[f64]) -> PyResult<ilc_dsp::Band> {
    use ilc_dsp::Band;
    let kind = match btype {
        "low" | "lowpass" | "lp" | "l" => "low",
        "high" | "highpass" | "hp" | "h" => "high",
        "band" | "bandpass" | "bp" | "pass" => "pass",
        "bandstop" | "bs" | "bands" | "stop" => "stop",
        other => {
            return Err(value_error(
                "btype",
                format!("{other:?} is not one of \"lowpass\", \"highpass\", \"bandpass\", \"bandstop\""),
            ));
        }
    };
    match (kind, edges) {
        ("low", [w]) => Ok(Band::Low(*w)),
        ("high", [w]) => Ok(Band::High(*w)),
        ("pass", [lo, hi]) => Ok(Band::Pass(*lo, *hi)),
        ("stop", [lo, hi]) => Ok(Band::Stop(*lo, *hi)),
        ("low" | "high", _) => Err(value_error(
            "Wn",
            format!(
                "a {btype} filter takes a single critical frequency, got {}",
                edges.len()
            ),
        )),
        _ => Err(value_error(
            "Wn",
            format!(
                "a {btype} filter takes start and stop frequencies [low, high], got {}",
                edges.len()
            ),
        )),
    }
}

fn coefficients(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    let a = nd::float_array(obj, name)?;
    if a.ndim() > 1 {
        return Err(value_error(
            name,
            format!("expected a 1-D array, got shape {:?}", a.shape()),
        ));
    }
    Ok(a.as_array().iter().copied().collect())
}

fn complex_array<'py>(py: Python<'py>, v: &[ilc_dsp::Complex<f64>]) -> Bound<'py, PyArray1<Complex64>> {
    PyArray1::from_vec(py, v.iter().map(|c| Complex64::new(c.re, c.im)).collect())
}

/// Butterworth digital or analog filter design, as `scipy.signal.butter`: order `N`, critical
/// frequency `Wn` (a scalar for "lowpass"/"highpass", `[low, high]` for "bandpass"/"bandstop";
/// normalised to Nyquist in (0, 1) without `fs`, in Hz with `fs` (Hz), in rad/s when
/// `analog=True`). `output` "ba" gives `(b, a)`, "zpk" `(z, p, k)`, "sos" the `(n, 6)`
/// second-order sections (SciPy's pairing; use them for high orders and low cutoffs, where
/// `(b, a)` is ill-conditioned). Analog filters come as "ba" or "zpk" only.
#[pyfunction]
#[pyo3(
    signature = (N, Wn, btype = "low", analog = false, output = "ba", fs = None),
    text_signature = "(N, Wn, btype='low', analog=False, output='ba', fs=None)"
)]
#[allow(non_snake_case)]
pub fn butter<'py>(
    py: Python<'py>,
    N: usize,
    Wn: &Bound<'py, PyAny>,
    btype: &str,
    analog: bool,
    output: &str,
    fs: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let edges = coefficients(Wn, "Wn")?;
    let band = band_of(btype, &edges)?;
    let zpk = match (analog, fs) {
        (true, Some(_)) => return Err(value_error("fs", "fs cannot be given for an analog filter")),
        (true, None) => ilc_dsp::butter_analog_zpk(N, band),
        (false, Some(fs)) => ilc_dsp::butter_zpk(N, band, fs),
        // Without fs, Wn is a fraction of Nyquist: the design at fs = 2 (SciPy's normalisation).
        (false, None) => ilc_dsp::butter_zpk(N, band, 2.0),
    }
    .map_err(err)?;
    match output {
        "ba" => {
            let (b, a) = zpk.to_tf();
            Ok((array(py, b), array(py, a)).into_pyobject(py)?.into_any())
        }
        "zpk" => Ok((complex_array(py, &zpk.zeros), complex_array(py, &zpk.poles), zpk.gain)
            .into_pyobject(py)?
            .into_any()),
        "sos" if analog => Err(value_error(
            "output",
            "analog second-order sections are not supported by ilc",
        )),
        "sos" => {
            let sos = ilc_dsp::Sos::from_zpk(&zpk).map_err(err)?;
            Ok(sos_array(py, &sos)?.into_any())
        }
        other => Err(value_error(
            "output",
            format!("{other:?} is not \"ba\", \"zpk\" or \"sos\""),
        )),
    }
}

fn sos_array<'py>(py: Python<'py>, sos: &ilc_dsp::Sos) -> PyResult<Bound<'py, PyArray2<f64>>> {
    array2(py, sos.len(), 6, sos.rows().iter().flatten().copied().collect())
}

/// Second-order sections from an `(n, 6)` array, SciPy's layout `[b0, b1, b2, 1, a1, a2]`.
fn sos_of(obj: &Bound<'_, PyAny>) -> PyResult<ilc_dsp::Sos> {
    let a = nd::float_array(obj, "sos")?;
    let v = a.as_array();
    if v.ndim() != 2 || v.shape()[1] != 6 {
        return Err(value_error(
            "sos",
            format!("expected an array of shape (n_sections, 6), got {:?}", v.shape()),
        ));
    }
    let rows = v.outer_iter().map(|r| std::array::from_fn(|j| r[j])).collect();
    ilc_dsp::Sos::new(rows).map_err(|e| value_error("sos", e))
}

/// `y = B(q⁻¹)/A(q⁻¹) x` along `axis` of an N-D `x`, from rest or from the states `zi` (shape
/// of `x` with `axis` replaced by `max(len a, len b) − 1`, size-1 dimensions broadcast); then
/// returns `(y, zf)`. As `scipy.signal.lfilter(b, a, x, axis=-1, zi=None)`; NaN or infinite
/// samples are refused.
#[pyfunction]
#[pyo3(signature = (b, a, x, axis = -1, zi = None), text_signature = "(b, a, x, axis=-1, zi=None)")]
pub fn lfilter<'py>(
    py: Python<'py>,
    b: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    axis: isize,
    zi: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (b, a) = (coefficients(b, "b")?, coefficients(a, "a")?);
    let recursion = ilc_dsp::Recursion::new(&b, &a).map_err(err)?;
    let xa = nd::float_array(x, "x")?;
    let xv = xa.as_array();
    let ax = nd::axis_of(py, axis, xv.ndim(), "x")?;
    let k = recursion.order();
    match zi {
        None => {
            let y = py.detach(|| {
                nd::check_finite(&xv, "x")?;
                let mut r = recursion;
                nd::map_lanes(&xv, ax, |x, y| {
                    y.copy_from_slice(x);
                    r.reset();
                    r.run_forward(y);
                    Ok(())
                })
            });
            Ok(nd::to_numpy(py, y.map_err(err)?).into_any())
        }
        Some(zi) => {
            let za = nd::float_array(zi, "zi")?;
            let zv = za.as_array();
            nd::check_finite(&zv, "zi").map_err(err)?;
            let expected = nd::with_axis(xv.shape(), ax, k);
            let zb = nd::broadcast_state(&zv, &expected, "zi")?;
            let mut zf = ArrayD::<f64>::zeros(IxDyn(&expected));
            let y = py.detach(|| {
                nd::check_finite(&xv, "x")?;
                let mut r = recursion;
                let mut states = zb.lanes(Axis(ax)).into_iter().zip(zf.lanes_mut(Axis(ax)));
                let mut state = vec![0.0; k];
                nd::map_lanes(&xv, ax, |x, y| {
                    let (z0, mut z1) = states.next().expect("one state per lane");
                    for (d, s) in state.iter_mut().zip(z0.iter()) {
                        *d = *s;
                    }
                    r.set_state(Some(&state)).map_err(|e| e.to_string())?;
                    y.copy_from_slice(x);
                    r.run_forward(y);
                    for (d, s) in z1.iter_mut().zip(r.state()) {
                        *d = *s;
                    }
                    Ok(())
                })
            });
            let y = y.map_err(err)?;
            Ok((nd::to_numpy(py, y), nd::to_numpy(py, zf))
                .into_pyobject(py)?
                .into_any())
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
        ilc_dsp::lfilter_zi(&coefficients(b, "b")?, &coefficients(a, "a")?).map_err(err)?,
    ))
}

fn pad_type(padtype: Option<&str>) -> PyResult<PadType> {
    match padtype {
        Some("odd") => Ok(PadType::Odd),
        Some("even") => Ok(PadType::Even),
        Some("constant") => Ok(PadType::Constant),
        None => Ok(PadType::None),
        Some(other) => Err(value_error(
            "padtype",
            format!("unknown value {other:?}: padtype must be \"even\", \"odd\", \"constant\", or None"),
        )),
    }
}

/// Zero-phase filtering along `axis` of an N-D `x`, as `scipy.signal.filtfilt(b, a, x,
/// axis=-1, padtype='odd', padlen=None, method='pad', irlen=None)`: forward then backward,
/// the ends extended by `padlen` samples (default `3·max(len a, len b)`; MATLAB's
/// `filtfilt` is `padlen=3*(max(len(a), len(b)) - 1)`), each pass from its steady state; or
/// `method="gust"`, Gustafsson's initial states (`irlen` bounds their reach). The paper's Q
/// filter (eq. 5) is `filtfilt` of a Butterworth. NaN or infinite samples are refused.
#[pyfunction]
#[pyo3(
    signature = (b, a, x, axis = -1, padtype = Some("odd"), padlen = None, method = "pad", irlen = None),
    text_signature = "(b, a, x, axis=-1, padtype='odd', padlen=None, method='pad', irlen=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn filtfilt<'py>(
    py: Python<'py>,
    b: &Bound<'py, PyAny>,
    a: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    axis: isize,
    padtype: Option<&str>,
    padlen: Option<usize>,
    method: &str,
    irlen: Option<usize>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let (b, a) = (coefficients(b, "b")?, coefficients(a, "a")?);
    let xa = nd::float_array(x, "x")?;
    let xv = xa.as_array();
    let ax = nd::axis_of(py, axis, xv.ndim(), "x")?;
    let n = xv.shape()[ax];
    let y = match method {
        "pad" => {
            let pad = pad_type(padtype)?;
            let edge = if pad == PadType::None {
                0
            } else {
                padlen.unwrap_or(3 * b.len().max(a.len()))
            };
            nd::check_padlen(n, edge)?;
            let mut q = ZeroPhase::with_pad(&b, &a, pad, Padding::Samples(edge)).map_err(err)?;
            if xv.ndim() == 1 {
                return padded_1d(py, &xv, &mut q);
            }
            py.detach(|| {
                nd::check_finite(&xv, "x")?;
                nd::map_lane_blocks(&xv, ax, 8, |x, w, y| {
                    q.filter_interleaved(x, w, y).map_err(|e| e.to_string())
                })
            })
        }
        "gust" => {
            let mut g = ilc_dsp::Gustafsson::new(&b, &a, n, irlen).map_err(err)?;
            py.detach(|| {
                nd::check_finite(&xv, "x")?;
                nd::map_lanes(&xv, ax, |x, y| {
                    y.copy_from_slice(&g.filter(x).map_err(|e| e.to_string())?.y);
                    Ok(())
                })
            })
        }
        other => {
            return Err(value_error(
                "method",
                format!("{other:?}: method must be \"pad\" or \"gust\""),
            ));
        }
    };
    Ok(nd::to_numpy(py, y.map_err(err)?))
}

/// One channel filtered inside its extended buffer, handed to NumPy as it is and returned as the
/// view of the result (as SciPy's own `filtfilt` returns a slice of its extended array): one
/// allocation instead of three, which for long signals is most of the cost (each fresh large
/// block is faulted in page by page).
fn padded_1d<'py>(
    py: Python<'py>,
    x: &numpy::ndarray::ArrayViewD<'_, f64>,
    q: &mut ZeroPhase,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let out = py.detach(|| {
        nd::check_finite(x, "x")?;
        let mut ext = Vec::new();
        let range = match x.as_slice() {
            Some(s) => q.filter_padded(s, &mut ext),
            None => q.filter_padded(&x.iter().copied().collect::<Vec<_>>(), &mut ext),
        }
        .map_err(|e| e.to_string())?;
        Ok::<_, String>((ext, range))
    });
    let (ext, range) = out.map_err(err)?;
    let full = PyArray1::from_vec(py, ext);
    let view = full.get_item(pyo3::types::PySlice::new(
        py,
        range.start as isize,
        range.end as isize,
        1,
    ))?;
    Ok(view.cast_into::<PyArrayDyn<f64>>()?)
}

/// Filters along `axis` of an N-D `x` through second-order sections `sos` (`(n, 6)`), from rest
/// or from the states `zi` (shape `(n_sections, ..., 2, ...)`: `x`'s with `axis` replaced by 2),
/// then returning `(y, zf)`; as `scipy.signal.sosfilt(sos, x, axis=-1, zi=None)`.
#[pyfunction]
#[pyo3(signature = (sos, x, axis = -1, zi = None), text_signature = "(sos, x, axis=-1, zi=None)")]
pub fn sosfilt<'py>(
    py: Python<'py>,
    sos: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    axis: isize,
    zi: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut sos = sos_of(sos)?;
    let xa = nd::float_array(x, "x")?;
    let xv = xa.as_array();
    let ax = nd::axis_of(py, axis, xv.ndim(), "x")?;
    let ns = sos.len();
    let Some(zi) = zi else {
        let y = py.detach(|| {
            nd::check_finite(&xv, "x")?;
            nd::map_lanes(&xv, ax, |x, y| {
                y.copy_from_slice(&sos.filter(x));
                Ok(())
            })
        });
        return Ok(nd::to_numpy(py, y.map_err(err)?).into_any());
    };
    let za = nd::float_array(zi, "zi")?;
    let zv = za.as_array();
    nd::check_finite(&zv, "zi").map_err(err)?;
    let mut expected = vec![ns];
    expected.extend(nd::with_axis(xv.shape(), ax, 2));
    let zb = nd::broadcast_state(&zv, &expected, "zi")?;
    // Per lane, per section: the [z0, z1] pair, in the order of x's lanes.
    let lanes = xv.len() / xv.shape()[ax].max(1);
    let mut start = vec![[0.0; 2]; lanes * ns];
    for s in 0..ns {
        for (l, lane) in zb.index_axis(Axis(0), s).lanes(Axis(ax)).into_iter().enumerate() {
            start[l * ns + s] = [lane[0], lane[1]];
        }
    }
    let mut finals = vec![[0.0; 2]; lanes * ns];
    let y = py.detach(|| {
        nd::check_finite(&xv, "x")?;
        let mut l = 0;
        nd::map_lanes(&xv, ax, |x, y| {
            let (out, zf) = sos
                .filter_with_state(x, &start[l * ns..(l + 1) * ns])
                .map_err(|e| e.to_string())?;
            y.copy_from_slice(&out);
            finals[l * ns..(l + 1) * ns].copy_from_slice(&zf);
            l += 1;
            Ok(())
        })
    });
    let y = y.map_err(err)?;
    let mut zf = ArrayD::<f64>::zeros(IxDyn(&expected));
    for s in 0..ns {
        for (l, mut lane) in zf
            .index_axis_mut(Axis(0), s)
            .lanes_mut(Axis(ax))
            .into_iter()
            .enumerate()
        {
            lane[0] = finals[l * ns + s][0];
            lane[1] = finals[l * ns + s][1];
        }
    }
    Ok((nd::to_numpy(py, y), nd::to_numpy(py, zf))
        .into_pyobject(py)?
        .into_any())
}

/// The section states for which a unit step is in steady state, `(n_sections, 2)`, as
/// `scipy.signal.sosfilt_zi(sos)`.
#[pyfunction]
pub fn sosfilt_zi<'py>(py: Python<'py>, sos: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let sos = sos_of(sos)?;
    let zi = sos.steady_state().map_err(err)?;
    array2(py, zi.len(), 2, zi.iter().flatten().copied().collect())
}

/// Zero-phase filtering through second-order sections along `axis` of an N-D `x`, as
/// `scipy.signal.sosfiltfilt(sos, x, axis=-1, padtype='odd', padlen=None)` (default padding
/// `3·ntaps`, ntaps = `2·n_sections + 1` less the sections' shared trailing zeros).
#[pyfunction]
#[pyo3(
    signature = (sos, x, axis = -1, padtype = Some("odd"), padlen = None),
    text_signature = "(sos, x, axis=-1, padtype='odd', padlen=None)"
)]
pub fn sosfiltfilt<'py>(
    py: Python<'py>,
    sos: &Bound<'py, PyAny>,
    x: &Bound<'py, PyAny>,
    axis: isize,
    padtype: Option<&str>,
    padlen: Option<usize>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let sos = sos_of(sos)?;
    let xa = nd::float_array(x, "x")?;
    let xv = xa.as_array();
    let ax = nd::axis_of(py, axis, xv.ndim(), "x")?;
    let pad = pad_type(padtype)?;
    let edge = if pad == PadType::None {
        0
    } else {
        padlen.unwrap_or(3 * sos.ntaps())
    };
    nd::check_padlen(xv.shape()[ax], edge)?;
    let mut q = ZeroPhase::from_sos(&sos, pad, Some(edge)).map_err(err)?;
    if xv.ndim() == 1 {
        return padded_1d(py, &xv, &mut q);
    }
    let y = py.detach(|| {
        nd::check_finite(&xv, "x")?;
        nd::map_lane_blocks(&xv, ax, 8, |x, w, y| {
            q.filter_interleaved(x, w, y).map_err(|e| e.to_string())
        })
    });
    Ok(nd::to_numpy(py, y.map_err(err)?))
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
/// forward, the non-minimum-phase part backward (the model-inverse law's L, eq. 7). Each pass
/// starts in the steady state of its edge sample (the signal held beyond the trial), so a
/// constant `c` maps to `c / G(1)` at every sample the shift does not bring in from beyond the
/// trial (those are zero: no input reaches them).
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
