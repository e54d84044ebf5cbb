//! The paper's complementary filter (eq. 10).

use crate::axes::{AxisChannels, filled};
use ilc_core::{Channel, EstimateError, Estimator, Signals, TrialCommand};
use ilc_dsp::{BandType, Padding, ZeroPhase};
use nalgebra::{Matrix3, Vector3};

/// `ẑ = G yc + (1 − G) ya` per axis (paper eq. 10, framework form eqs. 23–25): `yc` the
/// kinematic estimate, `ya` the double integral of the measured acceleration, `G` a Butterworth
/// low-pass applied zero-phase (the paper used MATLAB's `filtfilt`). `G + (1 − G) = 1` exactly:
/// it is computed as `ẑ = yc + (1 − G) d` with `d = ya − yc`.
///
/// Bias and drift: an accelerometer bias (and the gravity a misaligned sensor sees) integrates
/// to a quadratic drift of `ya`, and the unknown initial velocity to a linear one. Both are
/// removed by subtracting the least-squares quadratic of `d` before filtering; `(1 − G)` would
/// suppress them too, but only away from the trial's ends. NaN samples (dropouts) are filled by
/// linear interpolation first; the output is never NaN.
#[derive(Debug, Clone)]
pub struct ComplementaryFilter {
    axes: Vec<AxisChannels>,
    g: ZeroPhase,
    order: usize,
    cutoff_hz: f64,
    fs_hz: f64,
    /// Work buffers kept between trials (`ya − yc`, then its low-pass): a long trial does not
    /// pay for fresh memory every pass.
    d: Vec<f64>,
    low: Vec<f64>,
}

impl ComplementaryFilter {
    /// `G` = `order`th-order Butterworth low-pass at `cutoff_hz` for sample rate `fs_hz`,
    /// applied forward–backward with MATLAB's padding.
    pub fn new(axes: Vec<AxisChannels>, order: usize, cutoff_hz: f64, fs_hz: f64) -> Result<Self, EstimateError> {
        let g = ZeroPhase::butterworth(order, cutoff_hz, BandType::Low, fs_hz, Padding::Matlab)
            .map_err(|e| EstimateError::Failed(format!("complementary filter G: {e}")))?;
        Ok(Self {
            axes,
            g,
            order,
            cutoff_hz,
            fs_hz,
            d: Vec::new(),
            low: Vec::new(),
        })
    }

    /// The cutoff of `G`, Hz.
    pub fn cutoff_hz(&self) -> f64 {
        self.cutoff_hz
    }

    /// Eq. 10 on one axis: `G yc + (1 − G) ya`, computed as `yc + (1 − G)(ya − yc)` so that
    /// `G + (1 − G) = 1` holds exactly (`blend(x, x) == x`, bit for bit).
    pub fn blend(&mut self, yc: &[f64], ya: &[f64]) -> Result<Vec<f64>, EstimateError> {
        if yc.len() != ya.len() {
            return Err(EstimateError::Failed(format!(
                "yc has {} samples, ya {}",
                yc.len(),
                ya.len()
            )));
        }
        let d: Vec<f64> = ya.iter().zip(yc).map(|(a, c)| a - c).collect();
        let low = self.g.filter(&d).map_err(|e| EstimateError::Failed(e.to_string()))?;
        Ok(yc
            .iter()
            .zip(d.iter().zip(&low))
            .map(|(c, (d, l))| c + (d - l))
            .collect())
    }
}

/// `ya`: trapezoidal double integration of `a` (m/s²) from rest at zero, sample time `ts` s.
pub fn double_integral(a: &[f64], ts: f64) -> Vec<f64> {
    let mut out = Vec::new();
    double_integral_into(a, ts, &mut out);
    out
}

/// [`double_integral`] into `out` (its memory reused).
pub fn double_integral_into(a: &[f64], ts: f64, out: &mut Vec<f64>) {
    let mut v = 0.0;
    let mut p = 0.0;
    out.clear();
    out.reserve(a.len());
    out.push(0.0);
    for w in a.windows(2) {
        let v_next = v + 0.5 * ts * (w[0] + w[1]);
        p += 0.5 * ts * (v + v_next);
        v = v_next;
        out.push(p);
    }
    out.truncate(a.len());
}

/// Removes the least-squares quadratic `c0 + c1 t + c2 t²` from `x` in place (t normalised to
/// [−1, 1], where the 3×3 normal equations are well conditioned). O(N), no allocation.
pub fn detrend_quadratic(x: &mut [f64]) {
    let n = x.len();
    if n < 3 {
        return;
    }
    let t = |i: usize| 2.0 * i as f64 / (n - 1) as f64 - 1.0;
    let (mut m, mut b) = ([0.0f64; 5], Vector3::zeros());
    for (i, v) in x.iter().enumerate() {
        let ti = t(i);
        let mut p = 1.0;
        for (k, mk) in m.iter_mut().enumerate() {
            *mk += p;
            if k < 3 {
                b[k] += p * v;
            }
            p *= ti;
        }
    }
    let a = Matrix3::new(m[0], m[1], m[2], m[1], m[2], m[3], m[2], m[3], m[4]);
    if let Some(c) = a.cholesky().map(|ch| ch.solve(&b)) {
        for (i, v) in x.iter_mut().enumerate() {
            let ti = t(i);
            *v -= c[0] + ti * (c[1] + ti * c[2]);
        }
    }
}

impl Estimator for ComplementaryFilter {
    fn name(&self) -> String {
        format!(
            "complementary (G = butter({}, {} Hz) zero-phase)",
            self.order, self.cutoff_hz
        )
    }

    fn estimate(&mut self, _cmd: &TrialCommand, measured: &Signals) -> Result<Signals, EstimateError> {
        let ts = measured.sample_time_s();
        if (ts * self.fs_hz - 1.0).abs() > 1e-9 {
            return Err(EstimateError::Signal(ilc_core::SignalError::SampleTimeMismatch {
                expected: 1.0 / self.fs_hz,
                got: ts,
            }));
        }
        let mut channels = Vec::with_capacity(self.axes.len());
        for ax in &self.axes {
            // z = yc + (d − G d) with d = ya − yc, built in yc's own buffer.
            let mut z = filled(measured, &ax.position)?;
            let a = filled(measured, &ax.acceleration)?;
            double_integral_into(&a, ts, &mut self.d);
            for (d, c) in self.d.iter_mut().zip(&z) {
                *d -= c;
            }
            detrend_quadratic(&mut self.d);
            self.low.resize(self.d.len(), 0.0);
            self.g
                .filter_into(&self.d, &mut self.low)
                .map_err(|e| EstimateError::Failed(format!("axis {}: {e}", ax.output)))?;
            for (c, (d, l)) in z.iter_mut().zip(self.d.iter().zip(&self.low)) {
                *c += d - l;
            }
            let unit = measured.channel(&ax.position)?.unit.clone();
            channels.push(Channel::new(ax.output.clone(), unit, z));
        }
        Ok(Signals::new(ts, channels)?)
    }
}

/// Tunes the cutoff of `G` as the paper did: the candidate (Hz) with the smallest maximum
/// estimation error over all axes against the ground truth of one trial. Returns
/// `(cutoff_hz, max_error)`.
pub fn tune_cutoff(
    axes: &[AxisChannels],
    order: usize,
    candidates_hz: &[f64],
    cmd: &TrialCommand,
    measured: &Signals,
    truth: &Signals,
) -> Result<(f64, f64), EstimateError> {
    let fs = 1.0 / measured.sample_time_s();
    let mut best: Option<(f64, f64)> = None;
    for &fc in candidates_hz {
        let mut cf = ComplementaryFilter::new(axes.to_vec(), order, fc, fs)?;
        let z = cf.estimate(cmd, measured)?;
        let mut worst = 0.0f64;
        for ax in axes {
            let (e, t) = (z.get(&ax.output)?, truth.get(&ax.output)?);
            worst = worst.max(e.iter().zip(t).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
        }
        if best.is_none_or(|(_, w)| worst < w) {
            best = Some((fc, worst));
        }
    }
    best.ok_or_else(|| EstimateError::Failed("no cutoff candidates".into()))
}
