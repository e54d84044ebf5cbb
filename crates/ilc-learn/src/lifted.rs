//! Finite-trial (lifted) convergence analysis: the counterpart of eq. 8 for one N-sample trial.
//!
//! For `u_{k+1} = Q(u_k + L ε_k)` and `ε_k = ε* − T u_k`, the input error obeys
//! `u_{k+1} − u_∞ = Q(I − L T)(u_k − u_∞)`: if the spectral norm `‖Q(I − L T)‖₂ < 1` the input
//! converges monotonically in the 2-norm from any start. Eq. 8 is the long-trial limit of this
//! test; near the trial edges (padding, the zero-filled advance of L) the two can differ, which
//! is why both are worth checking.
//!
//! A zero-phase Q with edge padding (MATLAB's or SciPy's odd reflection) is not a contraction
//! over a finite trial: for the paper's 2nd-order 10 Hz Q on 400 samples `‖Q‖₂ ≈ 1.65`, so the
//! paper's case-1 law has `‖Q(I − L T)‖₂ ≈ 1.6` although eq. 8 gives 0.92. It still converges —
//! the spectral radius is ≈ 0.96 — but not monotonically in the 2-norm from every start: an
//! input concentrated at the trial edges can grow for some iterations. [`q_learning_radius`]
//! gives that asymptotic test.

use crate::QLearning;
use faer::Mat;
use ilc_core::LearnError;
use ilc_dsp::{
    LinearOperator, TransferOperator, lifted_from_map, spectral_norm_bounds, spectral_norm_dense_bounds,
    spectral_radius_matrix_free,
};

/// The lifted matrix `Q(I − L T)` of a Q/L law on the model `t` over `n` samples.
pub fn q_learning_matrix(law: &QLearning, t: &dyn LinearOperator, n: usize) -> Result<Mat<f64>, LearnError> {
    q_learning_matrix_for(law, 0, t, n)
}

/// [`q_learning_matrix`] with the operator of channel `channel` (laws with one L per channel).
pub fn q_learning_matrix_for(
    law: &QLearning,
    channel: usize,
    t: &dyn LinearOperator,
    n: usize,
) -> Result<Mat<f64>, LearnError> {
    lifted_from_map(n, iteration_map(law, channel, t, n))
}

/// The product `y = Q(I − L T) x` over `n` samples with its own work buffers.
fn iteration_map<'a>(
    law: &'a QLearning,
    channel: usize,
    t: &'a dyn LinearOperator,
    n: usize,
) -> impl FnMut(&[f64], &mut [f64]) -> Result<(), LearnError> + 'a {
    let l = law.l_for(channel);
    let mut q = law.q().cloned();
    let (mut a, mut b, mut scratch) = (vec![0.0; n], vec![0.0; n], Vec::new());
    move |x, y| {
        t.apply_into(x, &mut a, &mut scratch);
        l.apply_into(&a, &mut b, &mut scratch);
        for ((yi, xi), bi) in y.iter_mut().zip(x).zip(&b) {
            *yi = xi - bi;
        }
        if let Some(q) = &mut q {
            q.filter_in_place(y)?;
        }
        Ok(())
    }
}

/// Result of the lifted monotone-convergence check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftedCheck {
    /// Estimate of `‖Q(I − L T)‖₂` (Lanczos: never above the norm).
    pub spectral_norm: f64,
    /// An upper bound of the norm: the estimate plus what its residual leaves open
    /// ([`ilc_dsp::spectral_norm_bounds`]).
    pub upper_bound: f64,
    /// Whether the estimate reached the requested tolerance.
    pub converged: bool,
}

impl LiftedCheck {
    /// Monotone convergence in the 2-norm, decided on the side of caution: the upper bound of
    /// the norm is below 1 (an estimate just below 1 whose bound reaches 1 is not monotone).
    pub fn monotone(&self) -> bool {
        self.upper_bound < 1.0
    }

    fn of(b: ilc_dsp::NormBound) -> Self {
        Self {
            spectral_norm: b.estimate,
            upper_bound: b.upper,
            converged: b.converged,
        }
    }
}

/// Spectral radius `ρ(Q(I − L T))` over `n` samples (all eigenvalues, O(n³): slow above a few
/// hundred samples): below 1, the iteration converges from any start, possibly not monotonically.
pub fn q_learning_radius(law: &QLearning, t: &dyn LinearOperator, n: usize) -> Result<f64, LearnError> {
    let m = q_learning_matrix(law, t, n)?;
    let eig = m
        .eigenvalues()
        .map_err(|e| LearnError::Failed(format!("eigenvalues of the lifted iteration matrix: {e:?}")))?;
    Ok(eig.iter().map(|c| c.norm()).fold(0.0, f64::max))
}

/// [`q_learning_radius`] without forming any matrix, for channel `channel`: Arnoldi on
/// `Q(I − L T)` applied as operators ([`spectral_radius_matrix_free`]), O(N·krylov) memory, so
/// the asymptotic test runs at N = 10⁵. Returns `(ρ estimate, converged)`.
pub fn q_learning_radius_matrix_free(
    law: &QLearning,
    channel: usize,
    t: &dyn LinearOperator,
    n: usize,
    rel_tol: f64,
) -> Result<(f64, bool), LearnError> {
    spectral_radius_matrix_free(n, iteration_map(law, channel, t, n), 40, rel_tol, 200)
}

/// `‖Q(I − L T)‖₂` over `n` samples.
pub fn q_learning_norm(law: &QLearning, t: &dyn LinearOperator, n: usize) -> Result<LiftedCheck, LearnError> {
    q_learning_norm_for(law, 0, t, n)
}

/// [`q_learning_norm`] for channel `channel` of a law with one L per channel.
pub fn q_learning_norm_for(
    law: &QLearning,
    channel: usize,
    t: &dyn LinearOperator,
    n: usize,
) -> Result<LiftedCheck, LearnError> {
    let m = q_learning_matrix_for(law, channel, t, n)?;
    Ok(LiftedCheck::of(spectral_norm_dense_bounds(m.as_ref(), 1e-9, 20_000)))
}

/// [`q_learning_norm_for`] without forming any matrix: power iteration on `MᵀM` with
/// `M = Q(I − L T)` and `Mᵀ = (I − TᵀLᵀ)Qᵀ` applied as operators, O(N) memory and per step, so
/// the finite-trial check runs at any trial length. Equal to the lifted one to the tolerance.
pub fn q_learning_norm_matrix_free(
    law: &QLearning,
    channel: usize,
    t: &dyn LinearOperator,
    n: usize,
    rel_tol: f64,
    max_iter: usize,
) -> Result<LiftedCheck, LearnError> {
    let l = law.l_for(channel);
    let mut qt = law.q().cloned();
    let (mut a2, mut b2, mut scratch2) = (vec![0.0; n], vec![0.0; n], Vec::new());
    let bound = spectral_norm_bounds(
        n,
        n,
        iteration_map(law, channel, t, n),
        |x, y| {
            match &mut qt {
                Some(q) => q.filter_transpose_into(x, &mut a2)?,
                None => a2.copy_from_slice(x),
            }
            l.apply_transpose_into(&a2, &mut b2, &mut scratch2);
            t.apply_transpose_into(&b2, y, &mut scratch2);
            for (yi, ai) in y.iter_mut().zip(&a2) {
                *yi = ai - *yi;
            }
            Ok(())
        },
        rel_tol,
        max_iter,
    )?;
    Ok(LiftedCheck::of(bound))
}

/// The largest gradient step of monotone convergence on the model over `n` samples:
/// gradient ILC with Q = 1 contracts the error in the 2-norm iff `0 < γ < 2/‖T‖₂²`
/// (`I − γTᵀT` has eigenvalues in (−1, 1)). `‖T‖₂` matrix-free, by its upper bound
/// ([`ilc_dsp::spectral_norm_bounds`]) so that the limit errs on the safe side; it never
/// exceeds `max_ω |G|`, whose limit `2/max|G|²` holds for every trial length.
///
/// Returns `(2/‖T‖₂², converged)`.
pub fn gradient_step_limit(model: &TransferOperator, n: usize) -> Result<(f64, bool), LearnError> {
    let mut scratch = Vec::new();
    let mut scratch_t = Vec::new();
    let bound = spectral_norm_bounds(
        n,
        n,
        |x, y| {
            model.apply_into(x, y, &mut scratch);
            Ok::<(), LearnError>(())
        },
        |x, y| {
            model.apply_transpose_into(x, y, &mut scratch_t);
            Ok(())
        },
        1e-10,
        100_000,
    )?;
    let (norm, converged) = (bound.upper, bound.converged);
    if norm == 0.0 {
        return Err(LearnError::Failed(
            "the model has no gain over the trial: gradient ILC cannot learn".into(),
        ));
    }
    Ok((2.0 / (norm * norm), converged))
}
