//! Shared helpers for the workspace tests: the SciPy / pykalman reference vectors.
#![allow(dead_code)]

use serde_json::Value;
use std::path::PathBuf;

/// Directory of the reference vectors: `$ILC_TESTDATA`, else the repository's own `testdata/`
/// (see its README for how each file was computed).
pub fn testdata_dir() -> PathBuf {
    if let Ok(dir) = std::env::var("ILC_TESTDATA") {
        return PathBuf::from(dir);
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("testdata")
}

/// Parses one reference file; panics with the path if it is missing (a test must not skip).
pub fn load(name: &str) -> Value {
    let path = testdata_dir().join(name);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reference vectors {} not readable: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A JSON array of numbers as `Vec<f64>`.
pub fn vec_f64(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// A JSON array of arrays of numbers.
pub fn mat_f64(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("array").iter().map(vec_f64).collect()
}

/// Largest |a − b| relative to the largest |b| (1 if b is all zeros).
pub fn max_rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "length mismatch");
    let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
    a.iter().zip(b).fold(0.0f64, |m, (x, y)| m.max((x - y).abs())) / if scale > 0.0 { scale } else { 1.0 }
}

/// The paper's design model Gm (eq. 20): `q⁻⁵ · 0.03/(1 − 0.97 q⁻¹)`.
pub fn gm() -> ilc::dsp::TransferOperator {
    ilc::dsp::TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap()
}

/// A second-order resonant model with a delay and no direct feedthrough.
pub fn resonant(delay: i64) -> ilc::dsp::TransferOperator {
    ilc::dsp::TransferOperator::new(&[0.0, 0.02, 0.015], &[1.0, -1.6, 0.7], -delay).unwrap()
}

/// Channels `c0, c1, …` in rad at 250 Hz.
pub fn signals(channels: Vec<Vec<f64>>) -> ilc::core::Signals {
    let chans = channels
        .into_iter()
        .enumerate()
        .map(|(i, v)| ilc::core::Channel::new(format!("c{i}"), "rad", v))
        .collect();
    ilc::core::Signals::new(1.0 / 250.0, chans).unwrap()
}

/// Largest |x|.
pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// Every channel of `got` within `rel` × the channel's largest |value| of `want`.
pub fn assert_close(got: &ilc::core::Signals, want: &ilc::core::Signals, rel: f64) {
    for (g, w) in got.channels().iter().zip(want.channels()) {
        let scale = max_abs(&w.values);
        let worst = g
            .values
            .iter()
            .zip(&w.values)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= rel * scale,
            "{}: worst {worst:e} against scale {scale:e}",
            g.name
        );
    }
}
