//! Non-parametric frequency-response estimates from excitation data.

use crate::IdentError;
use ilc_dsp::Complex;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A measured frequency response with its coherence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrequencyResponse {
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// `Ĝ(e^{iω})` at each frequency.
    pub response: Vec<Complex<f64>>,
    /// Magnitude-squared coherence `|S_yu|² / (S_uu S_yy)` in [0, 1]: how much of the output is
    /// explained linearly by the input at that frequency (1: noise-free).
    pub coherence: Vec<f64>,
}

/// What is removed from each segment before its window (SciPy's `detrend` of `welch`/`csd`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detrend {
    /// Nothing: an offset of the data leaks into the lowest bins.
    #[default]
    None,
    /// The segment's mean (SciPy's default).
    Constant,
    /// The segment's least-squares straight line.
    Linear,
}

/// `x` less its mean or its least-squares line.
fn detrended(x: &[f64], how: Detrend, out: &mut Vec<f64>) {
    out.clear();
    out.extend_from_slice(x);
    let n = x.len() as f64;
    match how {
        Detrend::None => {}
        Detrend::Constant => {
            let mean = x.iter().sum::<f64>() / n;
            out.iter_mut().for_each(|v| *v -= mean);
        }
        Detrend::Linear => {
            // t centred on the segment's middle makes the two normal equations independent.
            let mid = (n - 1.0) / 2.0;
            let mean = x.iter().sum::<f64>() / n;
            let (mut sxt, mut stt) = (0.0, 0.0);
            for (t, v) in x.iter().enumerate() {
                let tc = t as f64 - mid;
                sxt += tc * v;
                stt += tc * tc;
            }
            let slope = if stt > 0.0 { sxt / stt } else { 0.0 };
            for (t, v) in out.iter_mut().enumerate() {
                *v -= mean + slope * (t as f64 - mid);
            }
        }
    }
}

/// [`welch_response_with`] without detrending (what the identification pipeline uses: its
/// excitations are zero-mean by construction).
pub fn welch_response(
    u: &[f64],
    y: &[f64],
    segment: usize,
    freq_hz: &[f64],
    fs_hz: f64,
) -> Result<FrequencyResponse, IdentError> {
    welch_response_with(u, y, segment, freq_hz, fs_hz, Detrend::None)
}

/// Welch-averaged H1 estimate `Ĝ = S_yu / S_uu` of the map from `u` to `y`: Hann-windowed
/// segments of `segment` samples with 50 % overlap, evaluated at `freq_hz` (any grid, Hz) for
/// sample rate `fs_hz`. Unbiased under output noise; averaging over segments trades frequency
/// resolution (≈ `fs / segment`) for variance. Each segment is detrended first as `detrend`
/// says (SciPy's `csd`/`welch` remove the mean by default).
pub fn welch_response_with(
    u: &[f64],
    y: &[f64],
    segment: usize,
    freq_hz: &[f64],
    fs_hz: f64,
    detrend: Detrend,
) -> Result<FrequencyResponse, IdentError> {
    if u.len() != y.len() {
        return Err(IdentError::Data(format!(
            "input has {} samples, output {}",
            u.len(),
            y.len()
        )));
    }
    if segment < 8 || segment > u.len() {
        return Err(IdentError::Parameter(format!(
            "segment of {segment} samples must be between 8 and the data length {}",
            u.len()
        )));
    }
    if let Some(i) = u.iter().chain(y).position(|v| !v.is_finite()) {
        return Err(IdentError::Data(format!("sample {} is not finite", i % u.len())));
    }
    let window: Vec<f64> = (0..segment)
        .map(|t| 0.5 - 0.5 * (2.0 * PI * t as f64 / segment as f64).cos())
        .collect();
    let hop = segment / 2;
    let starts: Vec<usize> = (0..=(u.len() - segment) / hop).map(|s| s * hop).collect();
    let zero = Complex::new(0.0, 0.0);
    let mut out = FrequencyResponse {
        freq_hz: freq_hz.to_vec(),
        response: Vec::with_capacity(freq_hz.len()),
        coherence: Vec::with_capacity(freq_hz.len()),
    };
    // The windowed, detrended segments, once for every frequency.
    let (mut du, mut dy) = (Vec::with_capacity(segment), Vec::with_capacity(segment));
    let windowed = |x: &[f64], d: &mut Vec<f64>| -> Vec<f64> {
        detrended(x, detrend, d);
        d.iter().zip(&window).map(|(v, w)| v * w).collect()
    };
    let segs: Vec<(Vec<f64>, Vec<f64>)> = starts
        .iter()
        .map(|&s| {
            let wu = windowed(&u[s..s + segment], &mut du);
            let wy = windowed(&y[s..s + segment], &mut dy);
            (wu, wy)
        })
        .collect();
    for &f in freq_hz {
        let step = Complex::from_polar(1.0, -2.0 * PI * f / fs_hz);
        let (mut syu, mut suu, mut syy) = (zero, 0.0, 0.0);
        for (wu, wy) in &segs {
            let (mut uf, mut yf, mut phasor) = (zero, zero, Complex::new(1.0, 0.0));
            for t in 0..segment {
                uf += phasor * wu[t];
                yf += phasor * wy[t];
                phasor *= step;
            }
            syu += yf * uf.conj();
            suu += uf.norm_sqr();
            syy += yf.norm_sqr();
        }
        let (g, c) = if suu > 0.0 && syy > 0.0 {
            (syu / suu, syu.norm_sqr() / (suu * syy))
        } else {
            (zero, 0.0)
        };
        out.response.push(g);
        out.coherence.push(c.clamp(0.0, 1.0));
    }
    Ok(out)
}
