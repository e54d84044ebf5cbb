//! The frequency-domain convergence criterion of eq. 8.

use ilc_core::report::Stability;
use ilc_dsp::{Complex, LinearOperator, ZeroPhase};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// `|Q(e^{iω}) (1 − L(e^{iω}) T(e^{iω}))|` over a frequency grid, with `T = Fu + Fy Tuy` the map
/// from the ILC input to the estimate (eq. 8; for case 1, `T = Tuy = Gm`, eq. 22).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Criterion {
    /// Grid, Hz.
    pub freq_hz: Vec<f64>,
    /// The magnitude at each grid frequency.
    pub magnitude: Vec<f64>,
    /// `|1 − L T|` without Q (for the paper's Fig. 12 comparison with `|Q⁻¹|`).
    pub magnitude_without_q: Vec<f64>,
    /// `|Q|` at each grid frequency.
    pub q_magnitude: Vec<f64>,
}

impl Criterion {
    /// From complex responses of Q, L and T on a common grid.
    ///
    /// # Panics
    /// If the slices differ in length (a caller bug).
    #[track_caller]
    pub fn from_responses(freq_hz: &[f64], q: &[Complex<f64>], l: &[Complex<f64>], t: &[Complex<f64>]) -> Self {
        let n = freq_hz.len();
        assert!(
            q.len() == n && l.len() == n && t.len() == n,
            "responses must share the grid"
        );
        let one = Complex::new(1.0, 0.0);
        let without_q: Vec<f64> = l.iter().zip(t).map(|(l, t)| (one - l * t).norm()).collect();
        Self::assemble(freq_hz, q, without_q)
    }

    fn assemble(freq_hz: &[f64], q: &[Complex<f64>], without_q: Vec<f64>) -> Self {
        let q_mag: Vec<f64> = q.iter().map(|q| q.norm()).collect();
        Self {
            freq_hz: freq_hz.to_vec(),
            magnitude: without_q.iter().zip(&q_mag).map(|(a, b)| a * b).collect(),
            magnitude_without_q: without_q,
            q_magnitude: q_mag,
        }
    }

    /// For a SISO design: zero-phase Q (or none), operator L, model T, sample rate `fs_hz`.
    pub fn siso(
        q: Option<&ZeroPhase>,
        l: &dyn LinearOperator,
        t: &dyn LinearOperator,
        freq_hz: &[f64],
        fs_hz: f64,
    ) -> Self {
        let qr: Vec<Complex<f64>> = freq_hz
            .iter()
            .map(|&f| q.map_or(Complex::new(1.0, 0.0), |q| q.response_at(f, fs_hz)))
            .collect();
        Self::from_responses(
            freq_hz,
            &qr,
            &freq_hz.iter().map(|&f| l.response_at(f, fs_hz)).collect::<Vec<_>>(),
            &freq_hz.iter().map(|&f| t.response_at(f, fs_hz)).collect::<Vec<_>>(),
        )
    }

    /// MIMO eq. 8: at each frequency the largest singular value of `Q (I − L T)` for `c × c`
    /// complex responses `l[i]`, `t[i]` (T from the c inputs to the c estimated outputs) and a
    /// scalar Q applied to every channel. For diagonal L and T this is the worst channel.
    ///
    /// # Panics
    /// If the slices differ in length or the matrices are not square of one size (a caller bug).
    #[track_caller]
    pub fn mimo(freq_hz: &[f64], q: &[Complex<f64>], l: &[DMatrix<Complex<f64>>], t: &[DMatrix<Complex<f64>>]) -> Self {
        let n = freq_hz.len();
        assert!(
            q.len() == n && l.len() == n && t.len() == n,
            "responses must share the grid"
        );
        let without_q: Vec<f64> = l
            .iter()
            .zip(t)
            .map(|(l, t)| {
                assert!(
                    l.is_square() && l.shape() == t.shape(),
                    "L and T must be square, of one size"
                );
                let m = DMatrix::identity(l.nrows(), l.ncols()) - l * t;
                m.singular_values().max()
            })
            .collect();
        Self::assemble(freq_hz, q, without_q)
    }

    /// Eq. 8 for norm-optimal ILC in its long-trial (frequency-domain) form: with `Tᵀ ↔ T̂*`
    /// the update is `Q(u + L ε)` with `Q = (w|T̂|² + r)/(w|T̂|² + s + r)` and
    /// `L = w T̂*/(w|T̂|² + r)`, evaluated against the responses `t` of the system it runs on
    /// (`t = design` for the nominal check, an independent identification for robustness).
    ///
    /// # Panics
    /// If the slices differ in length (a caller bug).
    #[track_caller]
    pub fn norm_optimal(
        freq_hz: &[f64],
        weights: crate::NormOptimalWeights,
        design: &[Complex<f64>],
        t: &[Complex<f64>],
    ) -> Self {
        let (w, s, r) = (weights.error, weights.input, weights.change);
        let q: Vec<Complex<f64>> = design
            .iter()
            .map(|d| Complex::new((w * d.norm_sqr() + r) / (w * d.norm_sqr() + s + r), 0.0))
            .collect();
        // Where the model has no gain and r = 0 the law does not learn: L = 0, not 0/0.
        let l: Vec<Complex<f64>> = design
            .iter()
            .map(|d| {
                let den = w * d.norm_sqr() + r;
                if den > 0.0 {
                    d.conj() * (w / den)
                } else {
                    Complex::new(0.0, 0.0)
                }
            })
            .collect();
        Self::from_responses(freq_hz, &q, &l, t)
    }

    /// Largest magnitude and the frequency (Hz) where it occurs.
    pub fn max(&self) -> (f64, f64) {
        self.magnitude.iter().zip(&self.freq_hz).fold(
            (f64::NEG_INFINITY, 0.0),
            |best, (&m, &f)| if m > best.0 { (m, f) } else { best },
        )
    }

    /// The criterion as reported: satisfied when the maximum is below `threshold`
    /// (1 for eq. 8; the paper designs case 1 for 0.95, eq. 22).
    pub fn stability(&self, threshold: f64) -> Stability {
        let (max_magnitude, argmax_hz) = self.max();
        Stability {
            max_magnitude,
            satisfied: max_magnitude < threshold,
            threshold,
            argmax_hz,
        }
    }
}
