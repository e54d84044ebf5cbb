//! Any Python object with `inverse(p)`, `forward(q)` and optionally `jacobian(q)` as the
//! framework's [`Kinematics`], for the EKF/EKS.

use crate::engine::Raised;
use ilc_core::{Kinematics, KinematicsError};
use nalgebra::{DMatrix, DVector, Vector3};
use numpy::PyArray1;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

/// A Python kinematics object: `inverse(p: (3,) m) -> (joints,)`, `forward(q) -> (3,) m`,
/// optionally `jacobian(q) -> (3, joints)` (∂p/∂q; else central differences of `forward`),
/// and `joint_count` (attribute or method; else the length of `inverse` at `home`).
pub struct PyKinematics {
    obj: Py<PyAny>,
    joints: usize,
    has_jacobian: bool,
    pub(crate) raised: Raised,
}

impl PyKinematics {
    /// Wraps `obj`; `home` (m) is a reachable tool point used to count the joints when the
    /// object does not say.
    pub fn new(obj: &Bound<'_, PyAny>, home: [f64; 3]) -> PyResult<Self> {
        for m in ["inverse", "forward"] {
            if !obj.hasattr(m)? {
                return Err(PyTypeError::new_err(format!(
                    "kinematics need inverse(p) and forward(q); {} has no {m}()",
                    obj.get_type().name()?
                )));
            }
        }
        let joints = match obj.getattr("joint_count") {
            Ok(v) if v.is_callable() => v.call0()?.extract()?,
            Ok(v) => v.extract()?,
            Err(_) => {
                let q = obj.call_method1("inverse", (PyArray1::from_slice(obj.py(), &home),))?;
                read(&q, None, "inverse()")?.len()
            }
        };
        Ok(Self {
            obj: obj.clone().unbind(),
            joints,
            has_jacobian: obj.hasattr("jacobian")?,
            raised: Raised::default(),
        })
    }

    /// Calls `method(arg)` and reads `len` numbers (row-major) from its result.
    fn call(&self, method: &str, arg: &[f64], len: usize) -> Result<Vec<f64>, KinematicsError> {
        Python::attach(|py| {
            let run = || -> PyResult<Vec<f64>> {
                let out = self
                    .obj
                    .bind(py)
                    .call_method1(method, (PyArray1::from_slice(py, arg),))?;
                read(&out, Some(len), &format!("{method}()"))
            };
            run().map_err(|e| KinematicsError::NoAssembly {
                reason: format!("Python {method}(): {}", self.raised.keep(e)),
            })
        })
    }
}

/// The numbers of a float64 array or a sequence (any shape, row-major), `len` of them if given.
fn read(obj: &Bound<'_, PyAny>, len: Option<usize>, what: &str) -> PyResult<Vec<f64>> {
    let v: Vec<f64> = if let Ok(a) = obj.extract::<numpy::PyReadonlyArrayDyn<'_, f64>>() {
        crate::convert::row_major(&a).into_owned()
    } else if obj.cast::<numpy::PyUntypedArray>().is_ok() {
        return Err(PyTypeError::new_err(format!("{what} must return float64 values")));
    } else {
        let rows: Result<Vec<Vec<f64>>, _> = obj.extract();
        match rows {
            Ok(r) => r.concat(),
            Err(_) => obj.extract()?,
        }
    };
    if let Some(n) = len
        && v.len() != n
    {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what} returned {} values, expected {n}",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "{what} returned a non-finite value at {i}"
        )));
    }
    Ok(v)
}

impl Kinematics for PyKinematics {
    fn joint_count(&self) -> usize {
        self.joints
    }

    fn inverse(&self, tool: &Vector3<f64>) -> Result<DVector<f64>, KinematicsError> {
        Ok(DVector::from_vec(self.call("inverse", tool.as_slice(), self.joints)?))
    }

    fn forward(&self, joints: &DVector<f64>) -> Result<Vector3<f64>, KinematicsError> {
        Ok(Vector3::from_column_slice(&self.call(
            "forward",
            joints.as_slice(),
            3,
        )?))
    }

    fn jacobian(&self, joints: &DVector<f64>) -> Result<DMatrix<f64>, KinematicsError> {
        if !self.has_jacobian {
            return ilc_core::finite_difference_jacobian(self, joints);
        }
        let v = self.call("jacobian", joints.as_slice(), 3 * self.joints)?;
        Ok(DMatrix::from_row_slice(3, self.joints, &v))
    }
}
