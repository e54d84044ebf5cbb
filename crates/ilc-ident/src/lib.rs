//! System identification for ILC design: excite a loop with a PRBS, fit a low-order model by
//! least squares, and hand the result to the learning-law design as a [`TransferOperator`](ilc_dsp::TransferOperator).
//!
//! - [`prbs`]: maximum-length pseudo-random binary sequences (LFSR), held for a number of samples.
//! - [`arx`]: `A(q⁻¹) y = q^-nk B(q⁻¹) u + e` by linear least squares (faer QR).
//! - [`output_error`]: `y = q^-nk B/F u + e` by Steiglitz–McBride iterations from the ARX fit;
//!   [`output_error_pem`] on from there to the least-squares minimum of the simulation error.
//! - [`estimate_delay`]: the input delay that minimises the ARX residual.
//! - [`identify`]: run a baseline and a PRBS trial on any `Plant` and fit the loop between them.
//! - [`welch_response`]: the non-parametric frequency response (Welch H1) with coherence, to
//!   check a design against data rather than against a model.
//! - [`nrmse_fit`]: MATLAB's fit measure `100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖)` %.
//!
//! ```
//! use ilc_ident::{arx, prbs, Structure};
//! use ilc_dsp::TransferOperator;
//! let u = prbs(10, 3, 1.0, 7)?.into_iter().take(1500).collect::<Vec<_>>();
//! let g = TransferOperator::new(&[0.03], &[1.0, -0.97], -5)?;
//! let y = g.apply(&u);
//! let fit = arx(&u, &y, Structure { na: 1, nb: 1, nk: 5 })?;
//! assert!((fit.a[1] + 0.97).abs() < 1e-9 && (fit.b[0] - 0.03).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod experiment;
mod fit;
mod prbs;
mod spectral;

pub use experiment::{Experiment, Recorded, identify, record, select_model};
pub use fit::{Fit, IdentError, Structure, arx, estimate_delay, nrmse_fit, output_error, output_error_pem};
pub use prbs::prbs;
pub use spectral::{Detrend, FrequencyResponse, welch_response, welch_response_with};
