//! Least-squares model fits: ARX, output error (Steiglitz–McBride, and the prediction-error
//! minimum by Levenberg–Marquardt from it), delay scan, fit measure.

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;
use ilc_dsp::{DspError, TransferOperator, polynomial_from_roots, polynomial_roots};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a fit cannot be made.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum IdentError {
    /// A parameter is out of range.
    #[error("identification parameter: {0}")]
    Parameter(String),
    /// The data cannot support the fit.
    #[error("identification data: {0}")]
    Data(String),
    /// The fitted model is not a valid operator (e.g. non-finite coefficients).
    #[error(transparent)]
    Dsp(#[from] DspError),
}

/// Model orders: `na` poles, `nb` numerator coefficients, `nk` samples of input delay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Structure {
    /// Denominator order (number of `a` coefficients after `a₀ = 1`).
    pub na: usize,
    /// Numerator length (≥ 1).
    pub nb: usize,
    /// Input delay, samples.
    pub nk: usize,
}

/// A fitted model `y = q^-nk B(q⁻¹)/A(q⁻¹) u` and how well it explains the data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fit {
    /// `[1, a₁, …, a_na]`.
    pub a: Vec<f64>,
    /// `[b₀, …, b_{nb−1}]` (the coefficient of `q^-nk` first).
    pub b: Vec<f64>,
    /// Input delay, samples.
    pub nk: usize,
    /// Mean square of the one-step (equation-error) residual.
    pub loss: f64,
    /// Simulation fit `100 (1 − ‖y − ŷ‖/‖y − ȳ‖)` % with ŷ the model's response to `u` from rest.
    pub fit_percent: f64,
}

impl Fit {
    /// The model as a transfer operator `q^-nk B/A`.
    pub fn operator(&self) -> Result<TransferOperator, IdentError> {
        Ok(TransferOperator::new(&self.b, &self.a, -(self.nk as i64))?)
    }

    /// Poles of a first-order fit (`−a₁`); `None` for other orders.
    pub fn first_order_pole(&self) -> Option<f64> {
        (self.a.len() == 2).then(|| -self.a[1])
    }
}

fn check(u: &[f64], y: &[f64], s: Structure) -> Result<usize, IdentError> {
    if u.len() != y.len() {
        return Err(IdentError::Data(format!(
            "input has {} samples, output {}",
            u.len(),
            y.len()
        )));
    }
    if let Some(i) = u.iter().chain(y).position(|v| !v.is_finite()) {
        let (which, at) = if i < u.len() {
            ("input", i)
        } else {
            ("output", i - u.len())
        };
        return Err(IdentError::Data(format!("{which} sample {at} is not finite")));
    }
    if s.nb == 0 {
        return Err(IdentError::Parameter("nb must be at least 1".into()));
    }
    let start = s.na.max(s.nk + s.nb - 1);
    let params = s.na + s.nb;
    if u.len() < start + 2 * params {
        return Err(IdentError::Data(format!(
            "{} samples are too few for {params} parameters with delay {}",
            u.len(),
            s.nk
        )));
    }
    Ok(start)
}

/// ARX fit `A(q⁻¹) y = q^-nk B(q⁻¹) u + e` by linear least squares (QR).
pub fn arx(u: &[f64], y: &[f64], s: Structure) -> Result<Fit, IdentError> {
    let start = check(u, y, s)?;
    let rows = u.len() - start;
    let phi = Mat::<f64>::from_fn(rows, s.na + s.nb, |r, c| {
        let t = start + r;
        if c < s.na {
            -y[t - 1 - c]
        } else {
            u[t - s.nk - (c - s.na)]
        }
    });
    let rhs = Mat::<f64>::from_fn(rows, 1, |r, _| y[start + r]);
    let theta = phi.qr().solve_lstsq(&rhs);
    if (0..theta.nrows()).any(|i| !theta[(i, 0)].is_finite()) {
        return Err(IdentError::Data(
            "the regression is singular: the input does not excite the model".into(),
        ));
    }
    let residual = &phi * &theta - &rhs;
    let loss = residual.squared_norm_l2() / rows as f64;
    let mut a = vec![1.0];
    a.extend((0..s.na).map(|i| theta[(i, 0)]));
    let b: Vec<f64> = (0..s.nb).map(|i| theta[(s.na + i, 0)]).collect();
    finish(a, b, s.nk, loss, u, y)
}

fn finish(a: Vec<f64>, b: Vec<f64>, nk: usize, loss: f64, u: &[f64], y: &[f64]) -> Result<Fit, IdentError> {
    let mut fit = Fit {
        a,
        b,
        nk,
        loss,
        fit_percent: 0.0,
    };
    let yhat = fit.operator()?.apply(u);
    fit.fit_percent = nrmse_fit(y, &yhat);
    Ok(fit)
}

/// Output-error fit `y = q^-nk B/F u + e` by Steiglitz–McBride: repeated ARX fits on data
/// prefiltered by the previous `1/F`, from the ARX estimate, until no coefficient changes by more
/// than 1e-9 of the largest (at most `max_iter` passes). Unlike ARX it is unbiased for white
/// output noise, but its fixed point is not the least-squares minimum of the simulation error
/// (it stops short of it by a little on noisy data): [`output_error_pem`] goes on to the minimum.
pub fn output_error(u: &[f64], y: &[f64], s: Structure, max_iter: usize) -> Result<Fit, IdentError> {
    let mut fit = arx(u, y, s)?;
    for _ in 0..max_iter {
        // The prefilter 1/F must be stable: reflect poles outside the unit circle inside (same
        // magnitude response up to a gain; the next pass re-fits the numerator).
        let pre = TransferOperator::new(&[1.0], &stabilised(&fit.a), 0)?;
        let (uf, yf) = (pre.apply(u), pre.apply(y));
        let next = arx(&uf, &yf, s)?;
        let change = next
            .a
            .iter()
            .chain(&next.b)
            .zip(fit.a.iter().chain(&fit.b))
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        if next.a.iter().chain(&next.b).any(|v| !v.is_finite()) {
            break;
        }
        let scale = next.a.iter().chain(&next.b).fold(0.0f64, |m, v| m.max(v.abs()));
        fit = finish(next.a, next.b, s.nk, next.loss, u, y)?;
        if change <= 1e-9 * scale {
            break;
        }
    }
    Ok(fit)
}

/// Output-error fit `y = q^-nk B/F u + e` that minimises the simulation error `Σ (y − ŷ)²`,
/// ŷ = `q^-nk B/F u` from rest (the prediction-error estimate of an OE model, MATLAB's `oe`):
/// [`output_error`] (Steiglitz–McBride) to start, then Levenberg–Marquardt steps on the exact
/// Jacobian (`∂ŷ/∂bⱼ = q^-(nk+j) u/F`, `∂ŷ/∂fⱼ = −q^-j ŷ/F`), keeping `F` stable, until a step
/// lowers the cost by less than 1e-12 of it (at most `max_iter` steps). The fit's `loss` is the
/// mean square simulation error (an OE model's one-step prediction error).
pub fn output_error_pem(u: &[f64], y: &[f64], s: Structure, max_iter: usize) -> Result<Fit, IdentError> {
    let start = output_error(u, y, s, max_iter)?;
    let n = u.len();
    let (na, nb, nk) = (s.na, s.nb, s.nk);
    let p = na + nb;
    // θ = [f₁ … f_na, b₀ … b_{nb−1}]
    let mut theta: Vec<f64> = start.a[1..].iter().chain(&start.b).copied().collect();
    let unpack = |t: &[f64]| {
        let mut a = vec![1.0];
        a.extend_from_slice(&t[..na]);
        (a, t[na..].to_vec())
    };
    let simulate = |t: &[f64]| -> Result<(Vec<f64>, f64), IdentError> {
        let (a, b) = unpack(t);
        let yhat = TransferOperator::new(&b, &a, -(nk as i64))?.apply(u);
        let cost = y.iter().zip(&yhat).map(|(y, h)| (y - h).powi(2)).sum::<f64>();
        Ok((yhat, cost))
    };
    let stable = |t: &[f64]| polynomial_roots(&unpack(t).0).iter().all(|r| r.norm() < 1.0);
    if !stable(&theta) {
        // Steiglitz–McBride ended unstable: start from its stabilised poles.
        let a = stabilised(&unpack(&theta).0);
        theta[..na].copy_from_slice(&a[1..]);
    }
    let (mut yhat, mut cost) = simulate(&theta)?;
    let mut lambda = 1e-3;
    for _ in 0..max_iter {
        let (a, _) = unpack(&theta);
        let inv_f = TransferOperator::new(&[1.0], &a, 0)?;
        let (uf, yf) = (inv_f.apply(u), inv_f.apply(&yhat));
        // The Jacobian's columns, by shifting the two filtered signals.
        let column = |j: usize, t: usize| -> f64 {
            if j < na {
                if t > j { -yf[t - 1 - j] } else { 0.0 }
            } else {
                let d = nk + (j - na);
                if t >= d { uf[t - d] } else { 0.0 }
            }
        };
        let mut jtj = vec![0.0; p * p];
        let mut jte = vec![0.0; p];
        let mut row = vec![0.0; p];
        for t in 0..n {
            for (j, r) in row.iter_mut().enumerate() {
                *r = column(j, t);
            }
            let e = y[t] - yhat[t];
            for i in 0..p {
                jte[i] += row[i] * e;
                for k in 0..p {
                    jtj[i * p + k] += row[i] * row[k];
                }
            }
        }
        let mut improved = false;
        while lambda < 1e12 {
            let damped = Mat::<f64>::from_fn(p, p, |i, k| {
                jtj[i * p + k]
                    + if i == k {
                        lambda * jtj[i * p + i].max(1e-300)
                    } else {
                        0.0
                    }
            });
            let rhs = Mat::<f64>::from_fn(p, 1, |i, _| jte[i]);
            let step = damped.qr().solve_lstsq(&rhs);
            let trial: Vec<f64> = (0..p).map(|i| theta[i] + step[(i, 0)]).collect();
            if trial.iter().all(|v| v.is_finite()) && stable(&trial) {
                let (yh, c) = simulate(&trial)?;
                if c < cost {
                    let gain = cost - c;
                    theta = trial;
                    yhat = yh;
                    let done = gain <= 1e-12 * cost;
                    cost = c;
                    lambda = (lambda / 10.0).max(1e-12);
                    improved = !done;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let (a, b) = unpack(&theta);
    finish(a, b, nk, cost / n as f64, u, y)
}

/// `a` with every root outside the unit circle replaced by its reciprocal conjugate.
fn stabilised(a: &[f64]) -> Vec<f64> {
    let roots = polynomial_roots(a);
    if roots.iter().all(|r| r.norm() < 1.0) {
        return a.to_vec();
    }
    let inside: Vec<_> = roots
        .iter()
        .map(|r| if r.norm() < 1.0 { *r } else { 1.0 / r.conj() })
        .collect();
    polynomial_from_roots(&inside)
}

/// The delay in `0..=max_delay` whose ARX fit with orders `na`, `nb` has the smallest loss.
pub fn estimate_delay(u: &[f64], y: &[f64], na: usize, nb: usize, max_delay: usize) -> Result<usize, IdentError> {
    let mut best = (f64::INFINITY, 0);
    for nk in 0..=max_delay {
        let f = arx(u, y, Structure { na, nb, nk })?;
        if f.loss < best.0 {
            best = (f.loss, nk);
        }
    }
    Ok(best.1)
}

/// MATLAB's normalised fit `100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖)` %: 100 is perfect, 0 no better than
/// the mean, negative worse.
pub fn nrmse_fit(y: &[f64], yhat: &[f64]) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len().max(1) as f64;
    let err: f64 = y.iter().zip(yhat).map(|(a, b)| (a - b).powi(2)).sum();
    let var: f64 = y.iter().map(|a| (a - mean).powi(2)).sum();
    100.0 * (1.0 - (err / var).sqrt())
}
