//! N-D arrays the SciPy way: any real numeric array (or nested sequence) converted to float64
//! as SciPy converts it, any memory layout, filtered lane by lane along `axis`, results as new
//! C-ordered arrays.

use crate::convert::value_error;
use numpy::ndarray::Dimension;
use numpy::ndarray::{ArrayD, ArrayViewD, Axis, IxDyn};
use numpy::{PyArrayDyn, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

/// `obj` as a float64 array: a float64 ndarray as it is (no copy), another real numeric
/// ndarray, a scalar or a sequence converted as `numpy.asarray(obj, dtype=float)` (SciPy's own
/// conversion). Complex, object and string data are a `TypeError`.
pub fn float_array<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<PyReadonlyArrayDyn<'py, f64>> {
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'py, f64>>() {
        return Ok(a);
    }
    let py = obj.py();
    let np = py.import("numpy")?;
    if let Ok(a) = obj.cast::<numpy::PyUntypedArray>() {
        let kind: String = a.dtype().getattr("kind")?.extract()?;
        if !matches!(kind.as_str(), "b" | "i" | "u" | "f") {
            return Err(PyTypeError::new_err(format!(
                "{name}: expected real numbers, got dtype {} (ilc filters real float64 data)",
                a.dtype()
            )));
        }
    }
    let converted = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| PyTypeError::new_err(format!("{name}: expected an array of real numbers ({e})")))?;
    converted
        .extract::<PyReadonlyArrayDyn<'py, f64>>()
        .map_err(|e| PyTypeError::new_err(format!("{name}: {e}")))
}

/// `axis` (negative counts from the end) checked against `ndim`, as NumPy's `AxisError` says it.
pub fn axis_of(py: Python<'_>, axis: isize, ndim: usize, name: &str) -> PyResult<usize> {
    let n = ndim as isize;
    if ndim == 0 {
        return Err(value_error(
            name,
            "expected an array with at least one dimension, got a scalar",
        ));
    }
    if axis < -n || axis >= n {
        // NumPy's AxisError (a ValueError and an IndexError), as SciPy raises it.
        let error = py.import("numpy.exceptions")?.getattr("AxisError")?.call1((format!(
            "{name}: axis {axis} is out of bounds for array of dimension {ndim}"
        ),))?;
        return Err(PyErr::from_value(error));
    }
    Ok(if axis < 0 { (axis + n) as usize } else { axis as usize })
}

/// The first non-finite value of `x` as an error naming the argument (NaN and infinities are
/// refused, never propagated through a filter's state into every later sample). Cheap enough to
/// run with the GIL released, as the filters after it do.
pub fn check_finite(x: &ArrayViewD<'_, f64>, name: &str) -> Result<(), String> {
    if x.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    match x.indexed_iter().find(|(_, v)| !v.is_finite()) {
        Some((i, v)) => Err(format!(
            "{name}: the value at index {:?} is {v} (not finite)",
            i.as_array_view().to_vec()
        )),
        None => Ok(()),
    }
}

/// Runs `f(lane, out)` over every lane of `x` along `axis` into a new C-ordered array of the
/// same shape; a lane is handed over contiguous (copied when strided).
pub fn map_lanes(
    x: &ArrayViewD<'_, f64>,
    axis: usize,
    mut f: impl FnMut(&[f64], &mut [f64]) -> Result<(), String>,
) -> Result<ArrayD<f64>, String> {
    let mut y = ArrayD::<f64>::zeros(IxDyn(x.shape()));
    let n = x.shape()[axis];
    let mut lane_in = vec![0.0; n];
    let mut lane_out = vec![0.0; n];
    for (src, mut dst) in x.lanes(Axis(axis)).into_iter().zip(y.lanes_mut(Axis(axis))) {
        let input: &[f64] = match src.as_slice() {
            Some(s) => s,
            None => {
                for (d, s) in lane_in.iter_mut().zip(src.iter()) {
                    *d = *s;
                }
                &lane_in
            }
        };
        match dst.as_slice_mut() {
            Some(out) => f(input, out)?,
            None => {
                f(input, &mut lane_out)?;
                for (d, s) in dst.iter_mut().zip(&lane_out) {
                    *d = *s;
                }
            }
        }
    }
    Ok(y)
}

/// Runs `f(block, width, out)` over the lanes of `x` along `axis` in blocks of up to `max`
/// lanes gathered row-major `(samples, width)` (what [`ilc_dsp::ZeroPhase::filter_interleaved`]
/// filters at once), into a new C-ordered array of the same shape.
pub fn map_lane_blocks(
    x: &ArrayViewD<'_, f64>,
    axis: usize,
    max: usize,
    mut f: impl FnMut(&[f64], usize, &mut [f64]) -> Result<(), String>,
) -> Result<ArrayD<f64>, String> {
    let mut y = ArrayD::<f64>::zeros(IxDyn(x.shape()));
    let n = x.shape()[axis];
    let inputs: Vec<_> = x.lanes(Axis(axis)).into_iter().collect();
    let mut outputs: Vec<_> = y.lanes_mut(Axis(axis)).into_iter().collect();
    let mut block = Vec::with_capacity(n * max);
    let mut out = vec![0.0; n * max];
    for (ins, outs) in inputs.chunks(max).zip(outputs.chunks_mut(max)) {
        let w = ins.len();
        block.clear();
        block.resize(n * w, 0.0);
        for (c, lane) in ins.iter().enumerate() {
            for (t, v) in lane.iter().enumerate() {
                block[t * w + c] = *v;
            }
        }
        f(&block, w, &mut out[..n * w])?;
        for (c, lane) in outs.iter_mut().enumerate() {
            for (t, v) in lane.iter_mut().enumerate() {
                *v = out[t * w + c];
            }
        }
    }
    drop(outputs);
    Ok(y)
}

/// The shape of `x` with `axis` replaced by `len` (a state array's shape, SciPy's `zi`).
pub fn with_axis(shape: &[usize], axis: usize, len: usize) -> Vec<usize> {
    let mut s = shape.to_vec();
    s[axis] = len;
    s
}

/// `zi` broadcast to `expected` (dimensions of size 1 stretch, as SciPy's `lfilter` allows), or
/// a `ValueError` naming both shapes.
pub fn broadcast_state<'a>(
    zi: &'a ArrayViewD<'a, f64>,
    expected: &[usize],
    name: &str,
) -> PyResult<ArrayViewD<'a, f64>> {
    let fits = zi.ndim() == expected.len() && zi.shape().iter().zip(expected).all(|(g, e)| g == e || *g == 1);
    match zi.broadcast(IxDyn(expected)) {
        Some(v) if fits => Ok(v),
        _ => Err(value_error(
            name,
            format!(
                "expected shape {expected:?} (or one that broadcasts to it), got {:?}",
                zi.shape()
            ),
        )),
    }
}

/// An owned result as a NumPy array (no copy).
pub fn to_numpy<'py>(py: Python<'py>, a: ArrayD<f64>) -> Bound<'py, PyArrayDyn<f64>> {
    PyArrayDyn::from_owned_array(py, a)
}

/// The first dimension's length check SciPy makes before padding: `len > padlen`.
pub fn check_padlen(n: usize, padlen: usize) -> PyResult<()> {
    if n <= padlen {
        return Err(value_error(
            "x",
            format!("the length of the input vector x along axis ({n}) must be greater than padlen, which is {padlen}"),
        ));
    }
    Ok(())
}
