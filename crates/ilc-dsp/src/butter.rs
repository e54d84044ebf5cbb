//! Digital Butterworth design by the bilinear transform with pre-warping (as SciPy's `butter`),
//! as transfer-function coefficients or second-order sections.

use crate::{Band, DspError, Sos, butter_zpk};
use serde::{Deserialize, Serialize};

/// Which band a low/high-pass Butterworth filter passes (the engine's Q and G filters; band
/// filters are [`Band`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BandType {
    /// Passes frequencies below the cutoff.
    Low,
    /// Passes frequencies above the cutoff.
    High,
}

impl BandType {
    /// This band type at `cutoff_hz`.
    pub fn at(self, cutoff_hz: f64) -> Band {
        match self {
            BandType::Low => Band::Low(cutoff_hz),
            BandType::High => Band::High(cutoff_hz),
        }
    }
}

/// Transfer-function coefficients `B(q⁻¹)/A(q⁻¹)` of a digital Butterworth filter.
///
/// `order` ≥ 1; `cutoff_hz` is the −3 dB frequency in Hz and must lie in (0, fs/2);
/// `fs_hz` is the sample rate in Hz. The result equals `scipy.signal.butter(order, cutoff_hz,
/// btype, fs=fs_hz)`: analog prototype poles `−exp(iπm/2N)`, frequency pre-warping
/// `ω = 4 tan(π Wn / 2)`, bilinear transform, zeros at `z = −1` (low) or `z = 1` (high).
/// High orders at low cutoffs are ill-conditioned in this form (in SciPy too): use
/// [`butter_sos`] there.
pub fn butter(order: usize, cutoff_hz: f64, band: BandType, fs_hz: f64) -> Result<(Vec<f64>, Vec<f64>), DspError> {
    Ok(butter_zpk(order, band.at(cutoff_hz), fs_hz)?.to_tf())
}

/// A digital Butterworth filter for any [`Band`] as second-order sections, equal to
/// `scipy.signal.butter(order, edges, btype, output='sos', fs=fs_hz)` (SciPy's `zpk2sos`
/// pairing "nearest"; sections ordered with the poles nearest the unit circle last).
pub fn butter_sos(order: usize, band: Band, fs_hz: f64) -> Result<Sos, DspError> {
    Sos::from_zpk(&butter_zpk(order, band, fs_hz)?)
}
