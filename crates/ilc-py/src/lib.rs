//! `ilc._native`: the Python extension module behind the package `ilc` (see
//! `python/ilc/__init__.py` for the public names and `_native.pyi` for the signatures).
//!
//! Thin wrappers over the framework's crates: every number comes from the Rust code the CLI
//! and the benches run. Arrays in are float64 NumPy arrays read in place where contiguous (or
//! sequences of numbers); arrays out are new NumPy arrays. Rust errors are `ilc.IlcError`, a
//! `ValueError` with the Rust message; a wrong type is a `TypeError`.

mod convert;
mod dsp;
mod engine;
mod estimate;
mod ident;
mod kinematics;
mod learn;
mod nd;
mod workbench;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("IlcError", m.py().get_type::<convert::IlcError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(dsp::butter, m)?)?;
    m.add_function(wrap_pyfunction!(dsp::lfilter, m)?)?;
    m.add_function(wrap_pyfunction!(dsp::lfilter_zi, m)?)?;
    m.add_function(wrap_pyfunction!(dsp::filtfilt, m)?)?;
    m.add_function(wrap_pyfunction!(dsp::sosfilt, m)?)?;
    m.add_function(wrap_pyfunction!(dsp::sosfilt_zi, m)?)?;
    m.add_function(wrap_pyfunction!(dsp::sosfiltfilt, m)?)?;
    m.add_class::<dsp::TransferOperator>()?;
    m.add_class::<dsp::StableInverseOp>()?;
    m.add_function(wrap_pyfunction!(estimate::kalman_py, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::complementary_blend, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::double_integral, m)?)?;
    m.add_function(wrap_pyfunction!(estimate::tune_complementary, m)?)?;
    m.add_class::<estimate::RustEstimator>()?;
    m.add_class::<learn::RustLaw>()?;
    m.add_function(wrap_pyfunction!(ident::prbs, m)?)?;
    m.add_function(wrap_pyfunction!(ident::arx, m)?)?;
    m.add_function(wrap_pyfunction!(ident::output_error, m)?)?;
    m.add_function(wrap_pyfunction!(ident::welch_response, m)?)?;
    m.add_class::<engine::TrialCommandPy>()?;
    m.add_class::<engine::LtiPlantPy>()?;
    m.add_function(wrap_pyfunction!(engine::run_engine, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::robots, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::run_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::load_report, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::load_signals, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::sweep_prepare, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::sweep_run, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::sweep_summarize, m)?)?;
    m.add_function(wrap_pyfunction!(workbench::sweep_output, m)?)?;
    Ok(())
}
