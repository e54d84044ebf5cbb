//! Stable inversion of a transfer operator, for model-inverse ILC.
//!
//! A model `H = q^s B(q⁻¹)/A(q⁻¹)` whose numerator has zeros outside the unit circle has no
//! stable causal inverse, but it has a stable *two-sided* one: the zeros inside the unit circle
//! become causal poles, those outside become poles of a filter run backwards in time. Between
//! ILC trials the whole error signal is known, so the non-causal part costs nothing.

use crate::{DspError, LinearOperator, Recursion, TransferOperator};
use nalgebra::{Complex, DMatrix};

/// Zeros closer to the unit circle than this cannot be inverted stably.
const UNIT_CIRCLE_MARGIN: f64 = 1e-6;

/// The stable (two-sided) inverse `H⁻¹` of a transfer operator, applied over a finite trial.
///
/// `H⁻¹ = q^{−s+m} · A(q⁻¹) / (c · B_in(q⁻¹)) · 1/P(q)`: `B_in` holds the zeros inside the unit
/// circle (a causal recursion), `P(q) = ∏(1 − q/z_i)` the `m` zeros `z_i` outside it (a recursion
/// run from the last sample to the first), `c` the remaining constant. Its frequency response is
/// exactly `1 / H(e^{iω})`.
///
/// Over a finite trial each recursion starts at its own end of the trial in the steady state of
/// that end's value (the signal held constant beyond the trial, as `lfilter_zi` starts a
/// filter); the samples the shift brings in from beyond the trial are zero (no input reaches
/// them: the update leaves them alone). The trial's first error is the robot's initial offset,
/// which no input can undo within the model's delay. Started from rest instead,
/// the recursion would see that offset as a step, and a model whose numerator starts small
/// (a slow plant: `b₀ ≪ B(1)`) answers a step with `e(0)/b₀` — a learned input of millimetres
/// in its first sample for an error of micrometres, which a controller refuses as a jump.
/// A signal at rest at the start (every `T u`: the model's delay) meets the causal pass exactly
/// as from rest; a non-minimum-phase model's anticausal pass differs from a start at rest only
/// within its time constant of the trial's end, where the future is unknown either way.
#[derive(Debug, Clone, PartialEq)]
pub struct StableInverse {
    model: TransferOperator,
    causal: Recursion,
    /// The causal recursion's steady state per unit input (`lfilter_zi`).
    causal_zi: Vec<f64>,
    anticausal: Option<(Recursion, Vec<f64>)>,
    shift: i64,
}

impl StableInverse {
    /// The stable inverse of `model`; refuses a zero numerator or zeros on the unit circle.
    pub fn new(model: &TransferOperator) -> Result<Self, DspError> {
        let b = model.b();
        let lead = b.iter().position(|v| *v != 0.0).ok_or(DspError::NotInvertible {
            reason: "the numerator is zero".into(),
        })?;
        let last = b
            .iter()
            .rposition(|v| *v != 0.0)
            .expect("a non-zero coefficient exists");
        // Leading zero coefficients are pure delay: q^-lead.
        let core = &b[lead..=last];
        let roots = polynomial_roots(core);
        let mut inside = vec![Complex::new(1.0, 0.0)];
        let mut outside_rev = vec![Complex::new(1.0, 0.0)];
        let mut m = 0i64;
        for z in &roots {
            let r = z.norm();
            if (r - 1.0).abs() < UNIT_CIRCLE_MARGIN {
                return Err(DspError::NotInvertible {
                    reason: format!("the model has a zero on the unit circle at {:.6}{:+.6}i", z.re, z.im),
                });
            }
            if r < 1.0 {
                inside = poly_mul(&inside, &[Complex::new(1.0, 0.0), -z]);
            } else {
                // 1 − z q⁻¹ = −z q⁻¹ (1 − q/z).
                outside_rev = poly_mul(&outside_rev, &[Complex::new(1.0, 0.0), -1.0 / z]);
                m += 1;
            }
        }
        // ∏(−z) over the outside zeros is real: they come in conjugate pairs.
        let outside_product: Complex<f64> = roots
            .iter()
            .filter(|z| z.norm() > 1.0)
            .fold(Complex::new(1.0, 0.0), |acc, z| acc * -z);
        let constant = core[0] * outside_product.re;
        let denominator: Vec<f64> = inside.iter().map(|c| c.re * constant).collect();
        let causal = Recursion::new(model.a(), &denominator)?;
        // A steady state exists: no zero of either recursion's denominator lies at z = 1.
        let causal_zi = causal.steady_state()?;
        let anticausal = if m > 0 {
            let p: Vec<f64> = outside_rev.iter().map(|c| c.re).collect();
            let r = Recursion::new(&[1.0], &p)?;
            let zi = r.steady_state()?;
            Some((r, zi))
        } else {
            None
        };
        Ok(Self {
            model: model.clone(),
            causal,
            causal_zi,
            anticausal,
            shift: -model.shift() + lead as i64 + m,
        })
    }

    /// The model this inverts.
    pub fn model(&self) -> &TransferOperator {
        &self.model
    }

    /// Number of model zeros outside the unit circle (inverted backwards in time).
    pub fn non_minimum_phase_zeros(&self) -> usize {
        self.anticausal.as_ref().map_or(0, |(r, _)| r.a().len() - 1)
    }
}

impl LinearOperator for StableInverse {
    /// `y = S U C x`: `C` the causal pass from the steady state of `x[0]`, `U` the anticausal
    /// pass from the steady state of its input's last sample, `S` the shift.
    fn apply_into(&self, x: &[f64], y: &mut [f64], scratch: &mut Vec<f64>) {
        assert_eq!(x.len(), y.len(), "apply_into: input and output lengths differ");
        let n = x.len();
        if n == 0 {
            return;
        }
        scratch.clear();
        scratch.extend_from_slice(x);
        let mut c = self.causal.clone();
        c.set_state_scaled(&self.causal_zi, x[0]);
        c.run_forward(scratch);
        if let Some((a, zi)) = &self.anticausal {
            let mut a = a.clone();
            a.set_state_scaled(zi, scratch[n - 1]);
            a.run_backward(scratch);
        }
        crate::operator::shift_into(&scratch[..n], y, self.shift);
    }

    /// The exact transpose of [`StableInverse::apply_into`]'s finite-trial map:
    /// `Cᵀ Uᵀ Sᵀ`. The passes from rest are Toeplitz, so their transposes are the same
    /// recursions run the other way (`Tᵀ = J T J`); each steady-state start is a rank-one term
    /// `g x[0]` (`g` the recursion's free response from its unit steady state), whose
    /// transpose adds `gᵀ·` to the edge sample it reads.
    fn apply_transpose_into(&self, x: &[f64], y: &mut [f64], scratch: &mut Vec<f64>) {
        assert_eq!(
            x.len(),
            y.len(),
            "apply_transpose_into: input and output lengths differ"
        );
        let n = x.len();
        if n == 0 {
            return;
        }
        crate::operator::shift_into(x, y, -self.shift);
        if let Some((a, zi)) = &self.anticausal {
            // Uᵀ: the backward pass's transpose runs forward; its start read s[n − 1].
            let free = free_response(a, zi, y, scratch, true);
            let mut a = a.clone();
            a.reset();
            a.run_forward(y);
            y[n - 1] += free;
        }
        // Cᵀ: the forward pass's transpose runs backward; its start read x[0].
        let free = free_response(&self.causal, &self.causal_zi, y, scratch, false);
        let mut c = self.causal.clone();
        c.reset();
        c.run_backward(y);
        y[0] += free;
    }

    fn response_at(&self, freq_hz: f64, fs_hz: f64) -> Complex<f64> {
        1.0 / self.model.response_at(freq_hz, fs_hz)
    }
}

/// `⟨g, w⟩` for `g` the free response of `rec` (no input) from the state `zi`, run forward or
/// backward over `w.len()` samples; `buf` is work space.
fn free_response(rec: &Recursion, zi: &[f64], w: &[f64], buf: &mut Vec<f64>, backward: bool) -> f64 {
    buf.clear();
    buf.resize(w.len(), 0.0);
    let mut r = rec.clone();
    r.set_state_scaled(zi, 1.0);
    if backward {
        r.run_backward(buf);
    } else {
        r.run_forward(buf);
    }
    buf.iter().zip(w).map(|(g, v)| g * v).sum()
}

/// Roots in z of `c₀ + c₁ z⁻¹ + … + c_n z⁻ⁿ` (the zeros or poles of a transfer operator),
/// i.e. of `c₀ zⁿ + … + c_n`, from the eigenvalues of the companion matrix. `c₀ ≠ 0`.
pub fn polynomial_roots(c: &[f64]) -> Vec<Complex<f64>> {
    let n = c.len().saturating_sub(1);
    if n == 0 {
        return Vec::new();
    }
    let mut comp = DMatrix::zeros(n, n);
    for j in 0..n {
        comp[(0, j)] = -c[j + 1] / c[0];
    }
    for i in 1..n {
        comp[(i, i - 1)] = 1.0;
    }
    comp.complex_eigenvalues().iter().copied().collect()
}

/// The coefficients `[1, c₁, …]` in z⁻¹ of `∏ (1 − r_i z⁻¹)` for roots closed under conjugation.
pub fn polynomial_from_roots(roots: &[Complex<f64>]) -> Vec<f64> {
    roots
        .iter()
        .fold(vec![Complex::new(1.0, 0.0)], |p, r| {
            poly_mul(&p, &[Complex::new(1.0, 0.0), -r])
        })
        .iter()
        .map(|c| c.re)
        .collect()
}

fn poly_mul(p: &[Complex<f64>], q: &[Complex<f64>]) -> Vec<Complex<f64>> {
    let mut out = vec![Complex::new(0.0, 0.0); p.len() + q.len() - 1];
    for (i, a) in p.iter().enumerate() {
        for (j, b) in q.iter().enumerate() {
            out[i + j] += a * b;
        }
    }
    out
}
