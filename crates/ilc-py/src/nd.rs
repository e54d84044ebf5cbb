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
    // A contiguous array (C or F) as one slice: iterating an N-D view element by element costs
    // ~10× more per element than the filter itself.
    let all_finite = match x.as_slice_memory_order() {
        Some(s) => s.iter().fold(true, |ok, v| ok & v.is_finite()),
        None => x
            .lanes(Axis(x.ndim() - 1))
            .into_iter()
            .all(|l| l.iter().fold(true, |ok, v| ok & v.is_finite())),
    };
    if all_finite {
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
/// lanes laid out row-major `(samples, width)` (what [`ilc_dsp::ZeroPhase::filter_interleaved`]
/// filters at once), into a new C-ordered array of the same shape. In C order the lanes next to
/// each other along the dimensions after `axis` are already that layout, so they are filtered
/// where they are (a `(samples, channels)` array along axis 0 is one block); lanes along the
/// last axis are gathered eight at a time.
pub fn map_lane_blocks(
    x: &ArrayViewD<'_, f64>,
    axis: usize,
    max: usize,
    mut f: impl FnMut(&[f64], usize, &mut [f64]) -> Result<(), String>,
) -> Result<ArrayD<f64>, String> {
    let shape = x.shape().to_vec();
    let n = shape[axis];
    let inner: usize = shape[axis + 1..].iter().product();
    let outer: usize = shape[..axis].iter().product();
    let xc = x.as_standard_layout();
    let xs = xc.as_slice().expect("standard layout is contiguous");
    let mut y = vec![0.0; xs.len()];
    let mut block = Vec::new();
    let mut out = Vec::new();
    if n > 0 && inner > 0 && outer > 0 {
        if inner == 1 {
            // Contiguous lanes: one alone as it is, several gathered side by side.
            for o0 in (0..outer).step_by(max) {
                let w = max.min(outer - o0);
                if w == 1 {
                    f(&xs[o0 * n..(o0 + 1) * n], 1, &mut y[o0 * n..(o0 + 1) * n])?;
                    continue;
                }
                block.clear();
                block.resize(n * w, 0.0);
                out.resize(n * w, 0.0);
                for c in 0..w {
                    for (t, v) in xs[(o0 + c) * n..(o0 + c + 1) * n].iter().enumerate() {
                        block[t * w + c] = *v;
                    }
                }
                f(&block, w, &mut out[..n * w])?;
                for c in 0..w {
                    for (t, v) in y[(o0 + c) * n..(o0 + c + 1) * n].iter_mut().enumerate() {
                        *v = out[t * w + c];
                    }
                }
            }
        } else {
            for o in 0..outer {
                let base = o * n * inner;
                if inner <= max {
                    let slab = base..base + n * inner;
                    f(&xs[slab.clone()], inner, &mut y[slab])?;
                    continue;
                }
                for j0 in (0..inner).step_by(max) {
                    let w = max.min(inner - j0);
                    block.clear();
                    out.resize(n * w, 0.0);
                    for t in 0..n {
                        block.extend_from_slice(&xs[base + t * inner + j0..base + t * inner + j0 + w]);
                    }
                    f(&block, w, &mut out[..n * w])?;
                    for t in 0..n {
                        y[base + t * inner + j0..base + t * inner + j0 + w].copy_from_slice(&out[t * w..(t + 1) * w]);
                    }
                }
            }
        }
    }
    ArrayD::from_shape_vec(IxDyn(&shape), y).map_err(|e| e.to_string())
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
