//! The linear-Gaussian state-space model at any size: the Kalman filter, the
//! Rauch–Tung–Striebel smoother and the log-likelihood with time-varying matrices, a full
//! measurement covariance, a control input and missing measurements. [`crate::kalman`]'s
//! fixed-size path is the fast one for the engine's small models; this one takes what a
//! researcher's own model needs.
//!
//! Conventions (pykalman's): `x0`, `P0` are the prior of sample 0, which is updated with `y₀`
//! before any prediction; `F_t`, `Q_t` and the control `B_t u_t` carry sample t to t + 1;
//! `H_t`, `R_t` observe sample t.

use crate::kalman::{KalmanError, LN_2PI};
use nalgebra::{DMatrix, DVector};

/// A matrix that is the same at every sample or given per sample.
#[derive(Debug, Clone, PartialEq)]
pub enum PerSample {
    /// The same at every sample.
    Constant(DMatrix<f64>),
    /// One per sample (at least as many as the samples that read it).
    Varying(Vec<DMatrix<f64>>),
}

impl PerSample {
    /// The matrix at sample `t`.
    pub fn at(&self, t: usize) -> &DMatrix<f64> {
        match self {
            PerSample::Constant(m) => m,
            PerSample::Varying(v) => &v[t],
        }
    }

    fn count(&self) -> Option<usize> {
        match self {
            PerSample::Constant(_) => None,
            PerSample::Varying(v) => Some(v.len()),
        }
    }

    fn check(&self, name: &'static str, rows: usize, cols: usize, needed: usize) -> Result<(), KalmanError> {
        if let Some(k) = self.count()
            && k < needed
        {
            return Err(KalmanError::Model(format!(
                "{name} is given for {k} samples, {needed} are needed"
            )));
        }
        let all: Vec<&DMatrix<f64>> = match self {
            PerSample::Constant(m) => vec![m],
            PerSample::Varying(v) => v.iter().collect(),
        };
        for (t, m) in all.iter().enumerate() {
            if m.shape() != (rows, cols) {
                return Err(KalmanError::Model(format!(
                    "{name} at sample {t} is {}×{}, expected {rows}×{cols}",
                    m.nrows(),
                    m.ncols()
                )));
            }
            if m.iter().any(|v| !v.is_finite()) {
                return Err(KalmanError::Model(format!(
                    "{name} at sample {t} has a value that is not finite"
                )));
            }
            if matches!(name, "Q" | "R") {
                symmetric(name, t, m)?;
            }
        }
        Ok(())
    }
}

/// `x_{t+1} = F_t x_t + B_t u_t + w_t`, `y_t = H_t x_t + v_t`, `w ~ N(0, Q_t)`, `v ~ N(0, R_t)`,
/// `x₀ ~ N(x0, P0)`.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianModel {
    /// `F` (n × n).
    pub f: PerSample,
    /// `H` (m × n).
    pub h: PerSample,
    /// `Q` (n × n, symmetric positive semi-definite).
    pub q: PerSample,
    /// `R` (m × m, symmetric positive definite on the measurements taken).
    pub r: PerSample,
    /// The control's effect `B_t u_t` per transition (n each), or none.
    pub control: Option<Vec<DVector<f64>>>,
    /// Prior mean of sample 0 (n).
    pub x0: DVector<f64>,
    /// Prior covariance of sample 0 (n × n).
    pub p0: DMatrix<f64>,
}

/// A filter pass and, when asked for, the smoother's: row-major arrays, `T × n` means and
/// `T × n × n` covariances.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianRun {
    /// State dimension n.
    pub n: usize,
    /// `x_{t|t}`.
    pub filtered_mean: Vec<f64>,
    /// `P_{t|t}`.
    pub filtered_cov: Vec<f64>,
    /// `x_{t|t−1}` (the prior for t = 0).
    pub predicted_mean: Vec<f64>,
    /// `P_{t|t−1}`.
    pub predicted_cov: Vec<f64>,
    /// `x_{t|T}` (empty without smoothing).
    pub smoothed_mean: Vec<f64>,
    /// `P_{t|T}` (empty without smoothing).
    pub smoothed_cov: Vec<f64>,
    /// `ln p(y₀ … y_{T−1})`: the innovations' Gaussian log-densities over the measurements taken.
    pub loglik: f64,
}

impl GaussianModel {
    /// The state and measurement dimensions, after checking every matrix against them.
    pub fn dims(&self, samples: usize) -> Result<(usize, usize), KalmanError> {
        let n = self.x0.len();
        let m = self.h.at(0).nrows();
        if n == 0 {
            return Err(KalmanError::Model("the state has no dimension".into()));
        }
        let transitions = samples.saturating_sub(1);
        self.f.check("F", n, n, transitions)?;
        self.q.check("Q", n, n, transitions)?;
        self.h.check("H", m, n, samples)?;
        self.r.check("R", m, m, samples)?;
        if self.p0.shape() != (n, n) || self.p0.iter().any(|v| !v.is_finite()) {
            return Err(KalmanError::Model(format!("P0 must be a finite {n}×{n} matrix")));
        }
        symmetric("P0", 0, &self.p0)?;
        if self.x0.iter().any(|v| !v.is_finite()) {
            return Err(KalmanError::Model("x0 has a value that is not finite".into()));
        }
        if let Some(c) = &self.control {
            if c.len() < transitions {
                return Err(KalmanError::Model(format!(
                    "the control is given for {} transitions, {transitions} are needed",
                    c.len()
                )));
            }
            if let Some((t, _)) = c
                .iter()
                .enumerate()
                .find(|(_, v)| v.len() != n || v.iter().any(|x| !x.is_finite()))
            {
                return Err(KalmanError::Model(format!(
                    "the control's effect B u at sample {t} is not a finite {n}-vector"
                )));
            }
        }
        Ok((n, m))
    }

    /// Filters `y` (`T` rows of m, row-major; NaN = not measured) and, if `smooth`, smooths.
    pub fn run(&self, y: &[f64], smooth: bool) -> Result<GaussianRun, KalmanError> {
        let m = self.h.at(0).nrows();
        if m == 0 || y.is_empty() || !y.len().is_multiple_of(m) {
            return Err(KalmanError::Model(format!(
                "y has {} values, not a whole number of rows of {m} measurements",
                y.len()
            )));
        }
        let samples = y.len() / m;
        let (n, _) = self.dims(samples)?;
        let mut out = GaussianRun {
            n,
            filtered_mean: Vec::with_capacity(samples * n),
            filtered_cov: Vec::with_capacity(samples * n * n),
            predicted_mean: Vec::with_capacity(samples * n),
            predicted_cov: Vec::with_capacity(samples * n * n),
            smoothed_mean: Vec::new(),
            smoothed_cov: Vec::new(),
            loglik: 0.0,
        };
        let mut x = self.x0.clone();
        let mut p = self.p0.clone();
        for t in 0..samples {
            if t > 0 {
                let f = self.f.at(t - 1);
                x = f * &x;
                if let Some(c) = &self.control {
                    x += &c[t - 1];
                }
                p = f * &p * f.transpose() + self.q.at(t - 1);
            }
            push(&mut out.predicted_mean, &mut out.predicted_cov, &x, &p);
            let row = &y[t * m..(t + 1) * m];
            let taken: Vec<usize> = (0..m).filter(|&i| !row[i].is_nan()).collect();
            if let Some(i) = (0..m).find(|&i| row[i].is_infinite()) {
                return Err(KalmanError::Model(format!("measurement {i} at sample {t} is infinite")));
            }
            if !taken.is_empty() {
                let (h, r) = (self.h.at(t), self.r.at(t));
                let k = taken.len();
                let ho = DMatrix::from_fn(k, n, |a, j| h[(taken[a], j)]);
                let ro = DMatrix::from_fn(k, k, |a, b| r[(taken[a], taken[b])]);
                let v = DVector::from_iterator(k, taken.iter().map(|&i| row[i])) - &ho * &x;
                let ph = &p * ho.transpose();
                let s = &ho * &ph + &ro;
                let chol = s.clone().cholesky().ok_or_else(|| {
                    KalmanError::Model(format!(
                        "the innovation covariance H P Hᵀ + R at sample {t} is not positive definite (is R?)"
                    ))
                })?;
                let sv = chol.solve(&v);
                let log_det: f64 = 2.0 * chol.l().diagonal().iter().map(|d| d.ln()).sum::<f64>();
                out.loglik -= 0.5 * (k as f64 * LN_2PI + log_det + v.dot(&sv));
                // K = P Hᵀ S⁻¹, through the factor: K = (S⁻¹ (P Hᵀ)ᵀ)ᵀ.
                let gain = chol.solve(&ph.transpose()).transpose();
                x += &gain * v;
                // Joseph form: stays symmetric positive semi-definite.
                let ikh = DMatrix::identity(n, n) - &gain * &ho;
                p = &ikh * &p * ikh.transpose() + &gain * &ro * gain.transpose();
            }
            push(&mut out.filtered_mean, &mut out.filtered_cov, &x, &p);
        }
        if smooth {
            self.smooth(&mut out, samples)?;
        }
        Ok(out)
    }

    /// The RTS pass over `out`'s filter pass: `C_t = P_{t|t} F_tᵀ P_{t+1|t}⁻¹`,
    /// `x_{t|T} = x_{t|t} + C_t (x_{t+1|T} − x_{t+1|t})`, `P_{t|T} = P_{t|t} + C_t (P_{t+1|T} − P_{t+1|t}) C_tᵀ`.
    fn smooth(&self, out: &mut GaussianRun, samples: usize) -> Result<(), KalmanError> {
        let n = out.n;
        out.smoothed_mean = out.filtered_mean.clone();
        out.smoothed_cov = out.filtered_cov.clone();
        let vec_at = |v: &[f64], t: usize| DVector::from_row_slice(&v[t * n..(t + 1) * n]);
        let mat_at = |v: &[f64], t: usize| DMatrix::from_row_slice(n, n, &v[t * n * n..(t + 1) * n * n]);
        for t in (0..samples.saturating_sub(1)).rev() {
            let f = self.f.at(t);
            let pp = mat_at(&out.predicted_cov, t + 1);
            let pf = mat_at(&out.filtered_cov, t);
            let rhs = (&pf * f.transpose()).transpose();
            let c = match pp.clone().cholesky() {
                Some(ch) => ch.solve(&rhs).transpose(),
                None => pp
                    .clone()
                    .lu()
                    .solve(&rhs)
                    .ok_or(KalmanError::SingularPrediction { sample: t + 1 })?
                    .transpose(),
            };
            let xs = vec_at(&out.filtered_mean, t)
                + &c * (vec_at(&out.smoothed_mean, t + 1) - vec_at(&out.predicted_mean, t + 1));
            let ps = &pf + &c * (mat_at(&out.smoothed_cov, t + 1) - &pp) * c.transpose();
            out.smoothed_mean[t * n..(t + 1) * n].copy_from_slice(xs.as_slice());
            for i in 0..n {
                for j in 0..n {
                    out.smoothed_cov[t * n * n + i * n + j] = ps[(i, j)];
                }
            }
        }
        Ok(())
    }
}

/// A covariance must be symmetric (to rounding of its largest entry).
fn symmetric(name: &str, t: usize, m: &DMatrix<f64>) -> Result<(), KalmanError> {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let asym = (m - m.transpose()).amax();
    if asym > 1e-10 * scale {
        return Err(KalmanError::Model(format!(
            "{name} at sample {t} is not symmetric (|{name} − {name}ᵀ| = {asym:e})"
        )));
    }
    Ok(())
}

/// Appends `x` and `p` (row-major) to the flat arrays.
fn push(means: &mut Vec<f64>, covs: &mut Vec<f64>, x: &DVector<f64>, p: &DMatrix<f64>) {
    means.extend(x.iter());
    for i in 0..p.nrows() {
        for j in 0..p.ncols() {
            covs.push(p[(i, j)]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scalar random walk: the filter is the textbook recursion, the log-likelihood the sum
    /// of the innovations' densities.
    #[test]
    fn a_scalar_random_walk_follows_the_textbook_recursion() {
        let (q, r) = (0.1, 0.5);
        let model = GaussianModel {
            f: PerSample::Constant(DMatrix::from_element(1, 1, 1.0)),
            h: PerSample::Constant(DMatrix::from_element(1, 1, 1.0)),
            q: PerSample::Constant(DMatrix::from_element(1, 1, q)),
            r: PerSample::Constant(DMatrix::from_element(1, 1, r)),
            control: None,
            x0: DVector::from_element(1, 0.0),
            p0: DMatrix::from_element(1, 1, 1.0),
        };
        let y = [0.3, f64::NAN, -0.2, 0.4];
        let out = model.run(&y, true).unwrap();
        let (mut x, mut p, mut ll) = (0.0, 1.0, 0.0);
        for (t, &yt) in y.iter().enumerate() {
            if t > 0 {
                p += q;
            }
            if !yt.is_nan() {
                let s = p + r;
                ll -= 0.5 * ((2.0 * std::f64::consts::PI).ln() + s.ln() + (yt - x) * (yt - x) / s);
                let k = p / s;
                x += k * (yt - x);
                p *= 1.0 - k;
            }
            assert!((out.filtered_mean[t] - x).abs() < 1e-15 && (out.filtered_cov[t] - p).abs() < 1e-15);
        }
        assert!((out.loglik - ll).abs() < 1e-14, "{} vs {ll}", out.loglik);
        assert_eq!(out.smoothed_mean[3], out.filtered_mean[3]);
        assert!(out.smoothed_cov[0] < out.filtered_cov[0]);
    }

    #[test]
    fn bad_models_are_refused_naming_the_matrix() {
        let ok = GaussianModel {
            f: PerSample::Varying(vec![DMatrix::identity(2, 2); 2]),
            h: PerSample::Constant(DMatrix::identity(1, 2)),
            q: PerSample::Constant(DMatrix::identity(2, 2)),
            r: PerSample::Constant(DMatrix::identity(1, 1)),
            control: None,
            x0: DVector::zeros(2),
            p0: DMatrix::identity(2, 2),
        };
        let y = [0.0; 4];
        let e = ok.run(&y, false).unwrap_err().to_string();
        assert!(e.contains("F is given for 2 samples, 3 are needed"), "{e}");
        let mut bad_r = ok.clone();
        bad_r.f = PerSample::Constant(DMatrix::identity(2, 2));
        bad_r.r = PerSample::Constant(DMatrix::from_element(1, 1, -1.0));
        let e = bad_r.run(&y, false).unwrap_err().to_string();
        assert!(e.contains("positive definite"), "{e}");
    }
}
