//! Linear Kalman filter and Rauch–Tung–Striebel smoother over a fixed-size state.

use nalgebra::{SMatrix, SVector};
use thiserror::Error;

/// Why a filter could not run.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum KalmanError {
    /// A covariance matrix is not symmetric positive (semi-)definite.
    #[error("{which} is not a valid covariance: {reason}")]
    NotCovariance {
        /// `Q`, `R` or `P0`.
        which: &'static str,
        /// What fails (asymmetry, a negative eigenvalue, …).
        reason: String,
    },
    /// A model matrix holds NaN or infinity.
    #[error("{which} holds a non-finite entry")]
    NonFinite {
        /// Which matrix.
        which: &'static str,
    },
    /// The innovation covariance of a scalar update was not positive (numerically singular).
    #[error("innovation variance {value:e} at sample {sample}, measurement {index} is not positive")]
    Innovation {
        /// Sample.
        sample: usize,
        /// Measurement index.
        index: usize,
        /// `h P hᵀ + r`.
        value: f64,
    },
    /// A predicted covariance could not be inverted in the smoother.
    #[error("predicted covariance at sample {sample} is singular")]
    SingularPrediction {
        /// Sample.
        sample: usize,
    },
    /// No measurements were given.
    #[error("no measurements")]
    Empty,
    /// A model of the any-size path ([`crate::gaussian`]) that does not fit together.
    #[error("Kalman model: {0}")]
    Model(String),
}

/// `x_{k+1} = F_k x_k + w_k`, `y_k = H_k x_k + v_k`, `w ~ N(0, Q_k)`, `v ~ N(0, R_k)`, with prior
/// `x_0 ~ N(x0, P0)` **for the first sample** (pykalman's convention: the first step is an
/// update with measurement 0, without a prediction).
///
/// # Implementation
/// Time-varying models override the matrix methods; [`LinearModel`] is the constant case.
pub trait StateSpaceModel<const N: usize, const M: usize> {
    /// `F_k`: state transition from sample k to k + 1.
    fn transition(&self, k: usize) -> SMatrix<f64, N, N>;
    /// `H_k`.
    fn observation(&self, k: usize) -> SMatrix<f64, M, N>;
    /// `Q_k`.
    fn process_noise(&self, k: usize) -> SMatrix<f64, N, N>;
    /// `R_k`, diagonal: measurements are processed one at a time (see [`filter`]).
    fn measurement_noise(&self, k: usize) -> SVector<f64, M>;
    /// Prior mean of the first sample.
    fn initial_mean(&self) -> SVector<f64, N>;
    /// Prior covariance of the first sample.
    fn initial_covariance(&self) -> SMatrix<f64, N, N>;
}

/// A constant linear-Gaussian model with diagonal measurement noise.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel<const N: usize, const M: usize> {
    /// State transition `F`.
    pub f: SMatrix<f64, N, N>,
    /// Observation `H`.
    pub h: SMatrix<f64, M, N>,
    /// Process noise covariance `Q` (PSD).
    pub q: SMatrix<f64, N, N>,
    /// Measurement noise variances, the diagonal of `R` (positive).
    pub r: SVector<f64, M>,
    /// Prior mean of the first sample.
    pub x0: SVector<f64, N>,
    /// Prior covariance of the first sample (PSD).
    pub p0: SMatrix<f64, N, N>,
}

impl<const N: usize, const M: usize> LinearModel<N, M> {
    /// Checks finiteness, `Q` and `P0` symmetric PSD, `R` positive.
    pub fn validate(&self) -> Result<(), KalmanError> {
        let finite = |which, ok: bool| {
            if ok {
                Ok(())
            } else {
                Err(KalmanError::NonFinite { which })
            }
        };
        finite("F", self.f.iter().all(|v| v.is_finite()))?;
        finite("H", self.h.iter().all(|v| v.is_finite()))?;
        finite("x0", self.x0.iter().all(|v| v.is_finite()))?;
        check_psd("Q", &self.q)?;
        check_psd("P0", &self.p0)?;
        if let Some((i, v)) = self.r.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
            return Err(KalmanError::NotCovariance {
                which: "R",
                reason: format!("variance {i} is {v}, must be positive"),
            });
        }
        Ok(())
    }
}

impl<const N: usize, const M: usize> StateSpaceModel<N, M> for LinearModel<N, M> {
    fn transition(&self, _k: usize) -> SMatrix<f64, N, N> {
        self.f
    }
    fn observation(&self, _k: usize) -> SMatrix<f64, M, N> {
        self.h
    }
    fn process_noise(&self, _k: usize) -> SMatrix<f64, N, N> {
        self.q
    }
    fn measurement_noise(&self, _k: usize) -> SVector<f64, M> {
        self.r
    }
    fn initial_mean(&self) -> SVector<f64, N> {
        self.x0
    }
    fn initial_covariance(&self) -> SMatrix<f64, N, N> {
        self.p0
    }
}

/// Errors unless `p` is finite, symmetric (to 1e-9 relative) and has no eigenvalue below
/// −1e-12 · its largest.
pub fn check_psd<const N: usize>(which: &'static str, p: &SMatrix<f64, N, N>) -> Result<(), KalmanError> {
    if p.iter().any(|v| !v.is_finite()) {
        return Err(KalmanError::NonFinite { which });
    }
    let scale = p.amax().max(f64::MIN_POSITIVE);
    if (p - p.transpose()).amax() > 1e-9 * scale {
        return Err(KalmanError::NotCovariance {
            which,
            reason: "not symmetric".into(),
        });
    }
    // Runs once per model: the dynamic matrix has the eigen-decomposition for any N.
    let eig = nalgebra::DMatrix::from_column_slice(N, N, p.as_slice()).symmetric_eigenvalues();
    let min = eig.min();
    if min < -1e-12 * eig.amax().max(f64::MIN_POSITIVE) {
        return Err(KalmanError::NotCovariance {
            which,
            reason: format!("eigenvalue {min:e} is negative"),
        });
    }
    Ok(())
}

/// Means and covariances of a filter pass, one per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterOutput<const N: usize> {
    /// `x_{k|k}`.
    pub mean: Vec<SVector<f64, N>>,
    /// `P_{k|k}`.
    pub cov: Vec<SMatrix<f64, N, N>>,
    /// `x_{k|k−1}` (the prior for k = 0).
    pub predicted_mean: Vec<SVector<f64, N>>,
    /// `P_{k|k−1}`.
    pub predicted_cov: Vec<SMatrix<f64, N, N>>,
    /// `ln p(y₀ … y_{n−1})`, the sum over the measurements taken of the innovations' Gaussian
    /// log-densities (with diagonal `R` the scalar updates factor the joint density exactly).
    pub loglik: f64,
}

/// Causal Kalman filter. Measurements are processed one scalar at a time with the Joseph form
/// `P ← (I − k h) P (I − k h)ᵀ + k r kᵀ`, which keeps `P` symmetric positive semi-definite and
/// equals the joint update for diagonal `R`. A NaN entry is a missing measurement: it is
/// skipped (a whole NaN sample is a pure prediction).
pub fn filter<const N: usize, const M: usize>(
    model: &impl StateSpaceModel<N, M>,
    measurements: &[SVector<f64, M>],
) -> Result<FilterOutput<N>, KalmanError> {
    let mut out = FilterOutput::default();
    filter_into(model, measurements, &mut out)?;
    Ok(out)
}

impl<const N: usize> Default for FilterOutput<N> {
    fn default() -> Self {
        Self {
            mean: Vec::new(),
            cov: Vec::new(),
            predicted_mean: Vec::new(),
            predicted_cov: Vec::new(),
            loglik: 0.0,
        }
    }
}

impl<const N: usize> Default for SmootherOutput<N> {
    fn default() -> Self {
        Self {
            mean: Vec::new(),
            cov: Vec::new(),
        }
    }
}

/// [`filter`] into `out`, whose memory is reused: an estimator that keeps `out` between trials
/// of one length allocates nothing (long trials otherwise pay for fresh memory every pass: the
/// allocator returns large freed blocks to the system, and touching them again faults each
/// page in).
pub fn filter_into<const N: usize, const M: usize>(
    model: &impl StateSpaceModel<N, M>,
    measurements: &[SVector<f64, M>],
    out: &mut FilterOutput<N>,
) -> Result<(), KalmanError> {
    if measurements.is_empty() {
        return Err(KalmanError::Empty);
    }
    let n = measurements.len();
    for v in [&mut out.mean, &mut out.predicted_mean] {
        v.clear();
        v.reserve(n);
    }
    for v in [&mut out.cov, &mut out.predicted_cov] {
        v.clear();
        v.reserve(n);
    }
    let mut x = model.initial_mean();
    let mut p = model.initial_covariance();
    // ln p(y) = −½ Σ (ln 2π + ln s + v²/s): the ln s terms as one running product, its
    // logarithm taken only when it nears the range's ends (a logarithm per scalar update cost
    // the smoother a fifth of its time).
    let (mut quad, mut taken, mut prod, mut log_prod) = (0.0, 0usize, 1.0f64, 0.0);
    for (k, y) in measurements.iter().enumerate() {
        if k > 0 {
            let f = model.transition(k - 1);
            x = f * x;
            p = f * p * f.transpose() + model.process_noise(k - 1);
        }
        out.predicted_mean.push(x);
        out.predicted_cov.push(p);
        let h = model.observation(k);
        let r = model.measurement_noise(k);
        for i in 0..M {
            if y[i].is_nan() {
                continue;
            }
            let hi = h.row(i);
            let ph = p * hi.transpose();
            let s = (hi * ph)[0] + r[i];
            if !(s > 0.0 && s.is_finite()) {
                return Err(KalmanError::Innovation {
                    sample: k,
                    index: i,
                    value: s,
                });
            }
            let gain = ph / s;
            let innovation = y[i] - (hi * x)[0];
            quad += innovation * innovation / s;
            taken += 1;
            prod *= s;
            if !(1e-200..=1e200).contains(&prod) {
                log_prod += prod.ln();
                prod = 1.0;
            }
            x += gain * innovation;
            // Joseph form (I − k h) P (I − k h)ᵀ + k r kᵀ as two rank-1 corrections, O(N²):
            // M = P − k (P hᵀ)ᵀ, then M − (M hᵀ) kᵀ + r k kᵀ, with M hᵀ = P hᵀ − k (h P hᵀ).
            let hph = s - r[i];
            let m = p - gain * ph.transpose();
            let mh = ph - gain * hph;
            p = m - mh * gain.transpose() + gain * gain.transpose() * r[i];
        }
        out.mean.push(x);
        out.cov.push(p);
    }
    out.loglik = -0.5 * (taken as f64 * LN_2PI + log_prod + prod.ln() + quad);
    Ok(())
}

/// `ln 2π`.
pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_3;

/// Means and covariances of the RTS smoother, one per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct SmootherOutput<const N: usize> {
    /// `x_{k|n}`.
    pub mean: Vec<SVector<f64, N>>,
    /// `P_{k|n}`.
    pub cov: Vec<SMatrix<f64, N, N>>,
}

/// Rauch–Tung–Striebel smoother over a filter pass:
/// `C_k = P_{k|k} Fᵀ P_{k+1|k}⁻¹`, `x_{k|n} = x_{k|k} + C_k (x_{k+1|n} − x_{k+1|k})`,
/// `P_{k|n} = P_{k|k} + C_k (P_{k+1|n} − P_{k+1|k}) C_kᵀ`.
pub fn smooth<const N: usize, const M: usize>(
    model: &impl StateSpaceModel<N, M>,
    filtered: &FilterOutput<N>,
) -> Result<SmootherOutput<N>, KalmanError> {
    let mut out = SmootherOutput::default();
    smooth_into(model, filtered, &mut out)?;
    Ok(out)
}

/// [`smooth`] into `out`, whose memory is reused (see [`filter_into`]).
pub fn smooth_into<const N: usize, const M: usize>(
    model: &impl StateSpaceModel<N, M>,
    filtered: &FilterOutput<N>,
    out: &mut SmootherOutput<N>,
) -> Result<(), KalmanError> {
    out.mean.clone_from(&filtered.mean);
    out.cov.clone_from(&filtered.cov);
    backward(
        model,
        &filtered.predicted_mean,
        &filtered.predicted_cov,
        &mut out.mean,
        &mut out.cov,
    )
}

/// [`smooth`] over a filter pass it consumes: the smoothed means and covariances are written
/// over the filtered ones, so a one-shot smoothing copies nothing and allocates nothing beyond
/// the filter's own buffers. The same arithmetic as [`smooth`], bit for bit.
pub fn smooth_owned<const N: usize, const M: usize>(
    model: &impl StateSpaceModel<N, M>,
    filtered: FilterOutput<N>,
) -> Result<SmootherOutput<N>, KalmanError> {
    let FilterOutput {
        mut mean,
        mut cov,
        predicted_mean,
        predicted_cov,
        ..
    } = filtered;
    backward(model, &predicted_mean, &predicted_cov, &mut mean, &mut cov)?;
    Ok(SmootherOutput { mean, cov })
}

/// The RTS backward pass over `mean` and `cov`, which hold the filtered values on entry and the
/// smoothed ones on return: step k reads the filtered `x_{k|k}`, `P_{k|k}` before it overwrites
/// them, and the smoothed `k + 1` written the step before.
fn backward<const N: usize, const M: usize>(
    model: &impl StateSpaceModel<N, M>,
    predicted_mean: &[SVector<f64, N>],
    predicted_cov: &[SMatrix<f64, N, N>],
    mean: &mut [SVector<f64, N>],
    cov: &mut [SMatrix<f64, N, N>],
) -> Result<(), KalmanError> {
    let n = mean.len();
    if n == 0 {
        return Err(KalmanError::Empty);
    }
    for k in (0..n - 1).rev() {
        let f = model.transition(k);
        let pp = predicted_cov[k + 1];
        let (xf, pf) = (mean[k], cov[k]);
        // C = P F^T Pp^-1, solved through Pp's Cholesky factor (Pp is SPD after a prediction
        // with Q ≥ 0 from a PSD P, except in degenerate models).
        let rhs = (pf * f.transpose()).transpose();
        let c = match pp.cholesky() {
            Some(ch) => ch.solve(&rhs).transpose(),
            None => {
                let inv = pp
                    .try_inverse()
                    .ok_or(KalmanError::SingularPrediction { sample: k + 1 })?;
                pf * f.transpose() * inv
            }
        };
        mean[k] = xf + c * (mean[k + 1] - predicted_mean[k + 1]);
        cov[k] = pf + c * (cov[k + 1] - pp) * c.transpose();
    }
    Ok(())
}
