//! Learning laws for ILC and the analysis that says whether they converge.
//!
//! - [`QLearning`]: the paper's `u_{k+1} = Q(u_k + L ε_k)` (eq. 3) with any linear operator L
//!   (`γ q^δ`, a non-causal transfer operator, or a stable model inverse) and a zero-phase Q.
//! - [`RiccatiNormOptimal`]: norm-optimal ILC on a state-space model, O(N) per design and per
//!   update, with time-varying weights ([`WeightProfile`]).
//! - [`ConstrainedNormOptimal`]: the same cost with the input's amplitude and rate limits inside
//!   the optimisation (a sparse QP on the state-space model, Clarabel).
//! - [`NormOptimal`]: the same optimum by lifted matrices (O(N²) memory), factorised once with
//!   faer: the reference for small N and for models given as matrices.
//! - [`Criterion`]: `max_ω |Q(1 − L T)|` (eq. 8) on a frequency grid, SISO or MIMO.
//! - [`lifted`]: the finite-trial monotone-convergence check `‖Q(I − L T)‖₂ < 1`.
//!
//! ```
//! use ilc_learn::{Criterion, QLearning};
//! use ilc_dsp::{frequency_grid, TransferOperator};
//! // The paper's case 1 (eqs. 20–22): Gm, L = 0.9 q^5, Q = 2nd-order Butterworth 10 Hz.
//! let law = QLearning::p_type(0.9, 5, Some((2, 10.0)), 250.0)?;
//! let gm = TransferOperator::new(&[0.03], &[1.0, -0.97], -5)?;
//! let c = Criterion::siso(law.q(), law.l(), &gm, &frequency_grid(2000, 250.0), 250.0);
//! assert!(c.stability(0.95).satisfied); // max ≈ 0.921 at ≈ 3.9 Hz
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod constrained;
mod criterion;
pub mod lifted;
mod norm_optimal;
mod q_l;
mod riccati;

pub use constrained::ConstrainedNormOptimal;
pub use criterion::Criterion;
pub use norm_optimal::{NormOptimal, NormOptimalWeights, toeplitz_gram};
pub use q_l::QLearning;
pub use riccati::{RiccatiNormOptimal, WeightProfile};
