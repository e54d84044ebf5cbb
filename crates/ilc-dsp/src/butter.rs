//! Digital Butterworth design by the bilinear transform with pre-warping (as SciPy's `butter`).

use crate::DspError;
use nalgebra::Complex;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Which band a Butterworth filter passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BandType {
    /// Passes frequencies below the cutoff.
    Low,
    /// Passes frequencies above the cutoff.
    High,
}

/// Transfer-function coefficients `B(q⁻¹)/A(q⁻¹)` of a digital Butterworth filter.
///
/// `order` ≥ 1; `cutoff_hz` is the −3 dB frequency in Hz and must lie in (0, fs/2);
/// `fs_hz` is the sample rate in Hz. The result equals `scipy.signal.butter(order, cutoff_hz,
/// btype, fs=fs_hz)`: analog prototype poles `−exp(iπm/2N)`, frequency pre-warping
/// `ω = 4 tan(π Wn / 2)`, bilinear transform, zeros at `z = −1` (low) or `z = 1` (high).
pub fn butter(order: usize, cutoff_hz: f64, band: BandType, fs_hz: f64) -> Result<(Vec<f64>, Vec<f64>), DspError> {
    if order == 0 {
        return Err(DspError::ZeroOrder);
    }
    if !(fs_hz.is_finite() && fs_hz > 0.0) {
        return Err(DspError::BadSampleRate { fs_hz });
    }
    let nyquist_hz = fs_hz / 2.0;
    if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < nyquist_hz) {
        return Err(DspError::CutoffOutOfRange { cutoff_hz, nyquist_hz });
    }
    let n = order as f64;
    // Analog prototype: N poles on the left half unit circle, no zeros, gain 1.
    let proto: Vec<Complex<f64>> = (0..order)
        .map(|i| {
            let m = -(n - 1.0) + 2.0 * i as f64;
            -Complex::new(0.0, PI * m / (2.0 * n)).exp()
        })
        .collect();
    // SciPy normalises to fs = 2, so Wn = cutoff / Nyquist and the pre-warped edge is 4 tan(π Wn / 2).
    let wn = cutoff_hz / nyquist_hz;
    let warped = 4.0 * (PI * wn / 2.0).tan();
    let (zeros, poles, gain) = match band {
        BandType::Low => {
            let poles: Vec<_> = proto.iter().map(|p| p * warped).collect();
            (Vec::new(), poles, warped.powi(order as i32))
        }
        BandType::High => {
            let poles: Vec<_> = proto.iter().map(|p| warped / p).collect();
            let prod_neg_p = proto.iter().fold(Complex::new(1.0, 0.0), |acc, p| acc * (-p));
            (vec![Complex::new(0.0, 0.0); order], poles, 1.0 / prod_neg_p.re)
        }
    };
    let fs2 = Complex::new(4.0, 0.0);
    let mut zd: Vec<_> = zeros.iter().map(|z| (fs2 + z) / (fs2 - z)).collect();
    let pd: Vec<_> = poles.iter().map(|p| (fs2 + p) / (fs2 - p)).collect();
    // Zeros at infinity map to Nyquist.
    zd.resize(pd.len(), Complex::new(-1.0, 0.0));
    let num = zeros.iter().fold(Complex::new(1.0, 0.0), |acc, z| acc * (fs2 - z));
    let den = poles.iter().fold(Complex::new(1.0, 0.0), |acc, p| acc * (fs2 - p));
    let kd = gain * (num / den).re;
    let b: Vec<f64> = poly(&zd).into_iter().map(|c| kd * c).collect();
    let a = poly(&pd);
    Ok((b, a))
}

/// Real coefficients of `Π (1 − rᵢ q⁻¹)` (roots come in conjugate pairs, so the imaginary
/// parts cancel to rounding).
pub(crate) fn poly(roots: &[Complex<f64>]) -> Vec<f64> {
    let mut c = vec![Complex::new(1.0, 0.0)];
    for r in roots {
        c.push(Complex::new(0.0, 0.0));
        for k in (1..c.len()).rev() {
            let prev = c[k - 1];
            c[k] -= r * prev;
        }
    }
    c.into_iter().map(|v| v.re).collect()
}
