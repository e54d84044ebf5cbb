//! Zero-phase (forward–backward) filtering, as SciPy's and MATLAB's `filtfilt`.

use crate::{BandType, DspError, Recursion, TransferOperator, butter};
use nalgebra::Complex;
use serde::{Deserialize, Serialize};

/// How many samples of odd extension pad each end before forward–backward filtering.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Padding {
    /// SciPy's default: `3 · max(len a, len b)`.
    Scipy,
    /// MATLAB's `filtfilt`: `3 · (max(len a, len b) − 1)`, the paper's tool.
    #[default]
    Matlab,
    /// An explicit pad length (0 = no extension).
    Samples(usize),
}

/// A zero-phase filter `Q = H(q) H(q⁻¹)`: filter forward, then backward, with odd extension at
/// both ends and each pass started in steady state (`lfilter_zi` scaled by the first sample).
///
/// Its frequency response is real and non-negative, `|H(e^{iω})|²` — the magnitude squared of the
/// one-pass filter, so a 2nd-order Butterworth at 10 Hz applied zero-phase is −6 dB at 10 Hz.
/// Build once; [`ZeroPhase::filter_into`] then reuses its scratch buffer and does not allocate.
#[derive(Debug, Clone)]
pub struct ZeroPhase {
    recursion: Recursion,
    zi: Vec<f64>,
    padlen: usize,
    scratch: Vec<f64>,
}

impl ZeroPhase {
    /// Wraps `B(q⁻¹)/A(q⁻¹)` with the given edge padding.
    pub fn new(b: &[f64], a: &[f64], padding: Padding) -> Result<Self, DspError> {
        let recursion = Recursion::new(b, a)?;
        let zi = recursion.steady_state()?;
        let nfilt = b.len().max(a.len());
        let padlen = match padding {
            Padding::Scipy => 3 * nfilt,
            Padding::Matlab => 3 * (nfilt - 1),
            Padding::Samples(n) => n,
        };
        Ok(Self {
            recursion,
            zi,
            padlen,
            scratch: Vec::new(),
        })
    }

    /// A Butterworth low/high-pass applied zero-phase (the paper's Q, eq. 21, and G, eq. 10).
    pub fn butterworth(
        order: usize,
        cutoff_hz: f64,
        band: BandType,
        fs_hz: f64,
        padding: Padding,
    ) -> Result<Self, DspError> {
        let (b, a) = butter(order, cutoff_hz, band, fs_hz)?;
        Self::new(&b, &a, padding)
    }

    /// Samples of odd extension at each end.
    pub fn padlen(&self) -> usize {
        self.padlen
    }

    /// The one-pass operator `H` (so `Q = H(q)H(q⁻¹)`).
    pub fn one_pass(&self) -> TransferOperator {
        TransferOperator::new(self.recursion.b(), self.recursion.a(), 0)
            .expect("coefficients were validated on construction")
    }

    /// Zero-phase response `|H(e^{iωTs})|²` at `freq_hz` for sample rate `fs_hz`.
    pub fn response_at(&self, freq_hz: f64, fs_hz: f64) -> Complex<f64> {
        let h = self.one_pass().response_at(freq_hz, fs_hz);
        Complex::new(h.norm_sqr(), 0.0)
    }

    /// Filters `x` into `y` (same length). Errors if `x` is not longer than the padding.
    pub fn filter_into(&mut self, x: &[f64], y: &mut [f64]) -> Result<(), DspError> {
        if y.len() != x.len() {
            return Err(DspError::LengthMismatch {
                input: x.len(),
                output: y.len(),
            });
        }
        y.copy_from_slice(self.run(x)?);
        Ok(())
    }

    /// Filters `x`, returning a new vector.
    pub fn filter(&mut self, x: &[f64]) -> Result<Vec<f64>, DspError> {
        Ok(self.run(x)?.to_vec())
    }

    /// Filters `buf` in place.
    pub fn filter_in_place(&mut self, buf: &mut [f64]) -> Result<(), DspError> {
        let out = self.run(buf)?;
        buf.copy_from_slice(out);
        Ok(())
    }

    /// `y = Qᵀ x`, the transpose of [`ZeroPhase::filter_into`] as a linear map over one trial,
    /// O(N): what matrix-free convergence analysis needs (with edge padding Q is not symmetric).
    ///
    /// With `Q = Trim · Bk · Fw · Ext` — odd extension, the forward pass `F₀ + f·e₀ᵀ` (F₀ from
    /// rest, f its response to the start state `zi`), the backward pass `J(F₀ + f·e₀ᵀ)J` and
    /// the trim — and `F₀ᵀ = J F₀ J` (Toeplitz), `Qᵀ = Extᵀ · Fwᵀ · Bkᵀ · Trimᵀ` with
    /// `Bkᵀ = F₀ + e_{M−1}(Jf)ᵀ` and `Fwᵀ = J F₀ J + e₀ fᵀ`.
    pub fn filter_transpose_into(&mut self, x: &[f64], y: &mut [f64]) -> Result<(), DspError> {
        let n = x.len();
        let pad = self.padlen;
        if y.len() != n {
            return Err(DspError::LengthMismatch {
                input: n,
                output: y.len(),
            });
        }
        if n <= pad || n == 0 {
            return Err(DspError::SignalTooShort { len: n, padlen: pad });
        }
        let m = n + 2 * pad;
        // f: the zero-input response to the start state zi over the extended length.
        let mut f = vec![0.0; m];
        self.recursion.set_state_scaled(&self.zi, 1.0);
        self.recursion.run_forward(&mut f);
        let z = &mut self.scratch;
        // Trimᵀ: embed.
        z.clear();
        z.resize(m, 0.0);
        z[pad..pad + n].copy_from_slice(x);
        // Bkᵀ z = F₀ z + e_{M−1} · (Jf)ᵀ z.
        let jf_z: f64 = f.iter().rev().zip(z.iter()).map(|(a, b)| a * b).sum();
        self.recursion.reset();
        self.recursion.run_forward(z);
        z[m - 1] += jf_z;
        // Fwᵀ z = J F₀ J z + e₀ · fᵀ z.
        let f_z: f64 = f.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
        self.recursion.reset();
        self.recursion.run_backward(z);
        z[0] += f_z;
        // Extᵀ: ext[p − i] = 2x₀ − x[i], ext[p + j] = x[j], ext[p + n − 1 + i] = 2x_{n−1} − x[n−1−i].
        y.copy_from_slice(&z[pad..pad + n]);
        for i in 1..=pad {
            let (lo, hi) = (z[pad - i], z[pad + n - 1 + i]);
            y[0] += 2.0 * lo;
            y[i] -= lo;
            y[n - 1] += 2.0 * hi;
            y[n - 1 - i] -= hi;
        }
        Ok(())
    }

    /// Extends, filters forward and backward inside the scratch buffer; returns the trimmed result.
    fn run<'s>(&'s mut self, x: &[f64]) -> Result<&'s [f64], DspError> {
        let n = x.len();
        let pad = self.padlen;
        if n <= pad || n == 0 {
            return Err(DspError::SignalTooShort { len: n, padlen: pad });
        }
        let ext = &mut self.scratch;
        ext.clear();
        ext.reserve(n + 2 * pad);
        // Odd extension: reflect about the end points so the signal and its slope stay continuous.
        let (x0, xn) = (x[0], x[n - 1]);
        ext.extend((1..=pad).rev().map(|i| 2.0 * x0 - x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|i| 2.0 * xn - x[n - 1 - i]));

        let first = ext[0];
        self.recursion.set_state_scaled(&self.zi, first);
        self.recursion.run_forward(ext);
        let last = ext[ext.len() - 1];
        self.recursion.set_state_scaled(&self.zi, last);
        self.recursion.run_backward(ext);
        Ok(&ext[pad..pad + n])
    }
}

/// One-shot zero-phase filtering of `x` by `B/A` (SciPy / MATLAB `filtfilt`).
pub fn filtfilt(b: &[f64], a: &[f64], x: &[f64], padding: Padding) -> Result<Vec<f64>, DspError> {
    ZeroPhase::new(b, a, padding)?.filter(x)
}
