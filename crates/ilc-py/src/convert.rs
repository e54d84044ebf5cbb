//! NumPy and Python values to the framework's types and back, and Rust errors as Python ones.

use ilc_core::{Channel, Signals};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::BoundObject;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::borrow::Cow;
use std::sync::{Mutex, MutexGuard, TryLockError};

// Module `ilc`: an error pickled on a worker process (Dask) comes back as `ilc.IlcError`.
pyo3::create_exception!(
    ilc,
    IlcError,
    PyValueError,
    "An error of the framework (bad value, failed check, refused run): a ValueError with the Rust error's message."
);

/// A 1-D float64 NumPy array handed to Python.
pub type Array1<'py, T = f64> = Bound<'py, PyArray1<T>>;

/// A Rust error as [`IlcError`] (a `ValueError`) with its message.
pub fn err(e: impl std::fmt::Display) -> PyErr {
    IlcError::new_err(e.to_string())
}

/// Locks an object's Rust state without waiting, or raises `RuntimeError`: its calls run with
/// the GIL released, so a second thread blocking here with the GIL held would wait for a call
/// that cannot finish before it gets the GIL back (a deadlock). One object runs one call at a
/// time, as PyO3's own `&mut self` borrows do. `what` names the object in the error.
pub fn lock<'a, T: ?Sized>(m: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    match m.try_lock() {
        Ok(g) => Ok(g),
        // A panic was already reported as an exception; the state is whole between calls.
        Err(TryLockError::Poisoned(p)) => Ok(p.into_inner()),
        Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(format!(
            "this {what} is in use by another call (another thread, or the run it is part of); one object runs one call at a time: give each thread its own"
        ))),
    }
}

/// `ValueError` naming the argument.
pub fn value_error(name: &str, reason: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{name}: {reason}"))
}

/// A 1-D float64 argument: a NumPy float64 array (read in place when contiguous, so a large
/// input is not copied) or a sequence of numbers. Another dtype is a `TypeError`, not a silent
/// conversion.
pub enum Vector<'py> {
    /// A float64 NumPy array, borrowed.
    Array(PyReadonlyArray1<'py, f64>),
    /// A Python sequence, read into Rust.
    Owned(Vec<f64>),
}

impl Vector<'_> {
    /// The values (borrowed from the array unless it is strided).
    pub fn as_slice(&self) -> Cow<'_, [f64]> {
        match self {
            Vector::Array(a) => row_major(a),
            Vector::Owned(v) => Cow::Borrowed(v),
        }
    }
}

/// An array's values in row-major (C) order of its indices, whatever its memory layout:
/// borrowed when its memory is C-ordered, read element by element otherwise. NumPy's
/// "contiguous" (what `as_slice` accepts) includes Fortran order, whose memory is the
/// transpose's: only the C flag says that memory order is index order.
pub fn row_major<'a, D: numpy::ndarray::Dimension>(a: &'a numpy::PyReadonlyArray<'_, f64, D>) -> Cow<'a, [f64]> {
    if a.is_c_contiguous()
        && let Ok(s) = a.as_slice()
    {
        return Cow::Borrowed(s);
    }
    Cow::Owned(a.as_array().iter().copied().collect())
}

/// Reads `obj` as a 1-D float64 vector (see [`Vector`]).
pub fn vector<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Vector<'py>> {
    if let Ok(a) = obj.cast::<numpy::PyUntypedArray>() {
        if a.ndim() != 1 {
            return Err(value_error(
                name,
                format!("expected a 1-D array, got {} dimensions", a.ndim()),
            ));
        }
        let dtype = a.dtype();
        let Ok(typed) = obj.extract::<PyReadonlyArray1<'py, f64>>() else {
            return Err(PyTypeError::new_err(format!(
                "{name}: expected a float64 array, got dtype {dtype} (convert with .astype(float))"
            )));
        };
        return Ok(Vector::Array(typed));
    }
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(PyTypeError::new_err(format!("{name}: expected numbers, got a string")));
    }
    match obj.extract::<Vec<f64>>() {
        Ok(v) => Ok(Vector::Owned(v)),
        Err(_) => Err(PyTypeError::new_err(format!(
            "{name}: expected a 1-D float64 array or a sequence of numbers, got {}",
            obj.get_type().name()?
        ))),
    }
}

/// `vector`, owned.
pub fn vec_of(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<f64>> {
    Ok(vector(obj, name)?.as_slice().into_owned())
}

/// Refuses a NaN or infinity in `x`.
pub fn finite(x: &[f64], name: &str) -> PyResult<()> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(value_error(name, format!("sample {i} is {} (not finite)", x[i]))),
        None => Ok(()),
    }
}

/// A 2-D float64 NumPy array argument (any memory order), borrowed.
pub struct Matrix<'py> {
    array: numpy::PyReadonlyArray2<'py, f64>,
}

impl Matrix<'_> {
    /// Rows × columns.
    pub fn dim(&self) -> (usize, usize) {
        self.array.as_array().dim()
    }

    /// The values row-major: borrowed from a C-ordered array (no copy of a large input), read
    /// element by element from any other layout (Fortran order, views, negative strides).
    pub fn values(&self) -> Cow<'_, [f64]> {
        row_major(&self.array)
    }
}

/// Reads `obj` as a 2-D float64 array (see [`Matrix`]).
pub fn matrix_view<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Matrix<'py>> {
    let a = obj.cast::<numpy::PyUntypedArray>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected a 2-D float64 NumPy array, got {}",
            obj.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    if a.ndim() != 2 {
        return Err(value_error(
            name,
            format!("expected a 2-D array, got {} dimensions", a.ndim()),
        ));
    }
    let array = obj
        .extract::<numpy::PyReadonlyArray2<'py, f64>>()
        .map_err(|_| PyTypeError::new_err(format!("{name}: expected a float64 array, got dtype {}", a.dtype())))?;
    Ok(Matrix { array })
}

/// A 2-D float64 argument (any memory order) as rows × columns, row-major, owned.
pub fn matrix(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(usize, usize, Vec<f64>)> {
    let m = matrix_view(obj, name)?;
    let (r, c) = m.dim();
    Ok((r, c, m.values().into_owned()))
}

/// A vector as a new NumPy array.
pub fn array<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_vec(py, v)
}

/// Rows of equal length as a new 2-D NumPy array.
pub fn array2<'py>(py: Python<'py>, rows: usize, cols: usize, data: Vec<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

/// `Signals` as `{name: array}` (units are in the plant's `describe()`).
pub fn signals_to_dict<'py>(py: Python<'py>, s: &Signals) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for c in s.channels() {
        d.set_item(&c.name, array(py, c.values.clone()))?;
    }
    Ok(d)
}

/// `{name: array}` as `Signals` sampled every `ts` s, units from `units` (name → unit) where
/// given. `what` names the value in errors.
pub fn dict_to_signals(obj: &Bound<'_, PyAny>, ts: f64, units: &[(String, String)], what: &str) -> PyResult<Signals> {
    let d = obj.cast::<PyDict>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{what}: expected a dict of channel name -> 1-D float64 array, got {}",
            obj.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    let mut channels = Vec::with_capacity(d.len());
    for (k, v) in d.iter() {
        let name: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{what}: channel names must be strings")))?;
        let values = vec_of(&v, &format!("{what}[{name:?}]"))?;
        let unit = units
            .iter()
            .find(|(n, _)| *n == name)
            .map_or_else(String::new, |(_, u)| u.clone());
        channels.push(Channel::new(name, unit, values));
    }
    Signals::new(ts, channels).map_err(|e| value_error(what, e))
}

/// Channel specs from `["x", "y"]`, `[("x", "m"), ...]` or `[{"name": "x", "unit": "m"}, ...]`
/// (what `describe()` of a Rust plant returns).
pub fn channel_specs(obj: Option<Bound<'_, PyAny>>, what: &str) -> PyResult<Vec<ilc_core::ChannelSpec>> {
    let Some(obj) = obj else { return Ok(Vec::new()) };
    if obj.is_none() {
        return Ok(Vec::new());
    }
    let list = obj
        .cast::<PyList>()
        .map(|l| l.iter().collect::<Vec<_>>())
        .or_else(|_| obj.cast::<PyTuple>().map(|t| t.iter().collect::<Vec<_>>()))
        .map_err(|_| {
            PyTypeError::new_err(format!(
                "{what}: expected a list of channel names or (name, unit) pairs"
            ))
        })?;
    list.iter()
        .map(|item| {
            if let Ok(name) = item.extract::<String>() {
                Ok(ilc_core::ChannelSpec::new(name, ""))
            } else if let Ok((name, unit)) = item.extract::<(String, String)>() {
                Ok(ilc_core::ChannelSpec::new(name, unit))
            } else if let Ok(d) = item.cast::<PyDict>()
                && let Some(name) = d.get_item("name")?
            {
                let unit = match d.get_item("unit")? {
                    Some(u) => u.extract::<String>()?,
                    None => String::new(),
                };
                Ok(ilc_core::ChannelSpec::new(name.extract::<String>()?, unit))
            } else {
                Err(PyTypeError::new_err(format!(
                    "{what}: expected a channel name, a (name, unit) pair or {{\"name\": ..., \"unit\": ...}}, got {item}"
                )))
            }
        })
        .collect()
}

/// A `serde` value as the Python value `json.loads` would give.
pub fn to_python<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(err)?;
    py.import("json")?.call_method1("loads", (text,))
}

/// How one of our objects is made again when unpickled: `ilc._rebuild.call(maker, method,
/// args)`, i.e. `maker(*args)` or `maker.method(*args)`, with the arguments it was made from
/// (the Rust state behind it is rebuilt from them; every constructor is deterministic).
pub struct Recipe {
    maker: Option<Py<PyAny>>,
    method: Option<&'static str>,
    args: Py<PyTuple>,
}

impl Recipe {
    /// `Class.method(*args)` (`method` None: `Class(*args)`), the class being the object's own.
    pub fn new<'py, A>(py: Python<'py>, method: Option<&'static str>, args: A) -> PyResult<Self>
    where
        A: pyo3::IntoPyObject<'py, Target = PyTuple>,
        PyErr: From<A::Error>,
    {
        Ok(Self {
            maker: None,
            method,
            args: args.into_pyobject(py)?.into_bound().unbind(),
        })
    }

    /// `maker.method(*args)` for an object made by another one's method.
    pub fn from_method<'py, A>(py: Python<'py>, maker: Py<PyAny>, method: &'static str, args: A) -> PyResult<Self>
    where
        A: pyo3::IntoPyObject<'py, Target = PyTuple>,
        PyErr: From<A::Error>,
    {
        Ok(Self {
            maker: Some(maker),
            ..Self::new(py, Some(method), args)?
        })
    }

    /// The `__reduce__` value of `obj`.
    pub fn reduce<'py>(&self, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let py = obj.py();
        let call = py.import("ilc._rebuild")?.getattr("call")?;
        let maker = match &self.maker {
            Some(m) => m.bind(py).clone(),
            None => obj.get_type().into_any(),
        };
        (call, (maker, self.method, self.args.bind(py).clone())).into_pyobject(py)
    }
}
