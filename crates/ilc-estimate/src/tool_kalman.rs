//! A ready tool-position estimator: per axis, a Kalman filter or RTS smoother fusing the
//! kinematic estimate `yc` with the accelerometer.

use crate::axes::AxisChannels;
use crate::kalman::{FilterOutput, LinearModel, SmootherOutput, filter_into, smooth_into};
use ilc_core::{Channel, EstimateError, Estimator, Signals, TrialCommand};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// A lightly damped structural mode seen on one axis: the deflection `η` obeys
/// `η̈ + 2ζω η̇ + ω² η = −c · a` (base excitation by the rigid acceleration `a`), and the tool is
/// at `p + η`. From a hammer test or identification (Gantry-Tau Y: 11.6 Hz, ζ 0.045, c ≈ 1.5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisMode {
    /// Natural frequency, Hz.
    pub frequency_hz: f64,
    /// Damping ratio ζ.
    pub damping: f64,
    /// Coupling `c` from the rigid acceleration to the modal acceleration.
    pub coupling: f64,
}

/// Noise levels of the per-axis model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ToolKalmanParams {
    /// Power spectral density of the white jerk driving the tool, m²/s⁵. Default 50.
    pub jerk_psd: f64,
    /// Random walk of the accelerometer bias, (m/s²)²/s. Default 1e-6.
    pub bias_walk: f64,
    /// Standard deviation of `yc` as a position measurement, m (it errs by the structural
    /// deflection, not white noise: a tuning knob). Default 1e-4.
    pub position_std_m: f64,
    /// Accelerometer noise, m/s². Default 0.07 (paper).
    pub accel_std: f64,
    /// Run the RTS smoother after the filter (ILC is offline, so this is the default).
    pub smooth: bool,
}

/// One axis of the estimator: its channels and, optionally, its dominant structural mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KalmanAxis {
    /// Channels fused.
    pub channels: AxisChannels,
    /// The mode, or `None` for a rigid axis.
    pub mode: Option<AxisMode>,
}

impl Default for ToolKalmanParams {
    fn default() -> Self {
        Self {
            jerk_psd: 50.0,
            bias_walk: 1e-6,
            position_std_m: 1e-4,
            accel_std: 0.07,
            smooth: true,
        }
    }
}

/// Per axis, states `[p, v, a, η, η̇, b]`: the rigid motion `p, v, a` driven by white jerk, an
/// optional structural mode `η` excited by `a` ([`AxisMode`]), and the accelerometer bias `b`
/// (random walk). Measurements: `yc = p + e` (the kinematic estimate sees the rigid motion) and
/// `a_meas = a + η̈ + b + n`. Output: the tool position `p + η`. The continuous model is
/// discretised exactly (matrix exponential; Van Loan for the process noise). Without a mode, `η`
/// starts and stays at zero. NaN measurements are skipped (dropouts, invalid samples).
#[derive(Debug, Clone)]
pub struct ToolKalman {
    axes: Vec<KalmanAxis>,
    params: ToolKalmanParams,
    /// Per axis, the discretised and validated model for the last sample time seen: the matrix
    /// exponentials depend on `Ts` only, so they are computed once, not every trial.
    models: Vec<Option<(f64, LinearModel<6, 2>)>>,
    /// Per axis, the filter's and the smoother's buffers, reused trial after trial (a long
    /// trial does not pay for fresh memory every pass).
    passes: Vec<(FilterOutput<6>, SmootherOutput<6>)>,
}

impl ToolKalman {
    /// An estimator for `axes` with `params`; errors if a noise level is not positive.
    pub fn new(axes: Vec<KalmanAxis>, params: ToolKalmanParams) -> Result<Self, EstimateError> {
        for (name, v) in [
            ("jerk_psd", params.jerk_psd),
            ("bias_walk", params.bias_walk),
            ("position_std_m", params.position_std_m),
            ("accel_std", params.accel_std),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimateError::Failed(format!(
                    "kalman parameter `{name}` = {v} must be positive"
                )));
            }
        }
        let models = vec![None; axes.len()];
        let passes = vec![Default::default(); axes.len()];
        Ok(Self {
            axes,
            params,
            models,
            passes,
        })
    }

    /// The rigid axes with the Gantry-Tau's channels and no modes.
    pub fn rigid(axes: Vec<AxisChannels>, params: ToolKalmanParams) -> Result<Self, EstimateError> {
        Self::new(
            axes.into_iter()
                .map(|channels| KalmanAxis { channels, mode: None })
                .collect(),
            params,
        )
    }

    /// The model of one axis at sample time `ts` s, started at position `p0` m.
    pub fn axis_model(&self, ts: f64, p0: f64, mode: Option<AxisMode>) -> LinearModel<6, 2> {
        let (w, z, c) = mode.map_or((1.0, 1.0, 0.0), |m| {
            (2.0 * std::f64::consts::PI * m.frequency_hz, m.damping, m.coupling)
        });
        // Continuous time: x' = A x + G w, w = (jerk, bias walk).
        let mut a = SMatrix::<f64, 6, 6>::zeros();
        a[(0, 1)] = 1.0;
        a[(1, 2)] = 1.0;
        let mut gqg = SMatrix::<f64, 6, 6>::zeros();
        gqg[(2, 2)] = self.params.jerk_psd;
        gqg[(5, 5)] = self.params.bias_walk;
        if mode.is_some() {
            a[(3, 4)] = 1.0;
            a[(4, 2)] = -c;
            a[(4, 3)] = -w * w;
            a[(4, 4)] = -2.0 * z * w;
        } else {
            // A rigid axis: η is decoupled from everything (zero mean forever) but keeps a unit
            // variance so every covariance stays invertible for the smoother.
            gqg[(3, 3)] = 1.0;
            gqg[(4, 4)] = 1.0;
        }
        // Van Loan: exp([[−A, GQGᵀ], [0, Aᵀ]] ts) = [[·, F⁻¹Q], [0, Fᵀ]].
        let mut vl = SMatrix::<f64, 12, 12>::zeros();
        vl.fixed_view_mut::<6, 6>(0, 0).copy_from(&(-a * ts));
        vl.fixed_view_mut::<6, 6>(0, 6).copy_from(&(gqg * ts));
        vl.fixed_view_mut::<6, 6>(6, 6).copy_from(&(a.transpose() * ts));
        let e = vl.exp();
        let f: SMatrix<f64, 6, 6> = e.fixed_view::<6, 6>(6, 6).transpose();
        let q = f * e.fixed_view::<6, 6>(0, 6);
        let q = (q + q.transpose()) * 0.5;
        // a_meas = a + η̈ + b = (1 − c) a − ω² η − 2ζω η̇ + b.
        let mut h = SMatrix::<f64, 2, 6>::zeros();
        h[(0, 0)] = 1.0;
        h[(1, 2)] = 1.0;
        h[(1, 5)] = 1.0;
        if mode.is_some() {
            h[(1, 2)] = 1.0 - c;
            h[(1, 3)] = -w * w;
            h[(1, 4)] = -2.0 * z * w;
        }
        let mode_var = if mode.is_some() { 1e-8 } else { 1.0 };
        LinearModel {
            f,
            h,
            q,
            r: SVector::from([self.params.position_std_m.powi(2), self.params.accel_std.powi(2)]),
            x0: SVector::from([p0, 0.0, 0.0, 0.0, 0.0, 0.0]),
            // The trial starts at rest near yc; the bias is unknown to ~0.1 m/s².
            p0: SMatrix::from_diagonal(&SVector::from([1e-6, 1e-4, 1e-2, mode_var, mode_var, 1e-2])),
        }
    }
}

impl Estimator for ToolKalman {
    fn name(&self) -> String {
        if self.params.smooth {
            "rts".into()
        } else {
            "kalman".into()
        }
    }

    fn estimate(&mut self, _cmd: &TrialCommand, measured: &Signals) -> Result<Signals, EstimateError> {
        let ts = measured.sample_time_s();
        let mut channels = Vec::with_capacity(self.axes.len());
        for (i, axis) in self.axes.iter().enumerate() {
            let ax = &axis.channels;
            let yc = measured.get(&ax.position)?;
            let a = measured.get(&ax.acceleration)?;
            // The prior starts at the first valid position; the filter itself skips NaN samples.
            let p0 = *yc.iter().find(|v| v.is_finite()).ok_or_else(|| {
                EstimateError::Signal(ilc_core::SignalError::NonFinite {
                    channel: ax.position.clone(),
                    sample: 0,
                    value: yc[0],
                })
            })?;
            let mut model = match &self.models[i] {
                Some((cached_ts, m)) if *cached_ts == ts => m.clone(),
                _ => {
                    let m = self.axis_model(ts, 0.0, axis.mode);
                    m.validate().map_err(|e| EstimateError::Failed(e.to_string()))?;
                    self.models[i] = Some((ts, m.clone()));
                    m
                }
            };
            model.x0[0] = p0;
            let ys: Vec<SVector<f64, 2>> = yc.iter().zip(a).map(|(p, a)| SVector::from([*p, *a])).collect();
            let out = |x: &SVector<f64, 6>| x[0] + x[3];
            let (f, s) = &mut self.passes[i];
            let failed = |e| EstimateError::Failed(format!("axis {}: {e}", ax.output));
            filter_into(&model, &ys, f).map_err(failed)?;
            let means = if self.params.smooth {
                smooth_into(&model, f, s).map_err(failed)?;
                &s.mean
            } else {
                &f.mean
            };
            let unit = measured.channel(&ax.position)?.unit.clone();
            channels.push(Channel::new(ax.output.clone(), unit, means.iter().map(out).collect()));
        }
        let z = Signals::new(ts, channels)?;
        z.check_finite()?;
        Ok(z)
    }
}
