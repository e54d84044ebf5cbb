//! Identification experiments on any [`Plant`]: excite one input channel, fit one output.

use crate::{Fit, IdentError, Structure, estimate_delay, output_error};
use ilc_core::{InjectionPoint, Plant, Signals, TrialCommand};

/// One identification experiment: a PRBS (or any excitation) added to input channel `input` at
/// `injection`, the response read from measured channel `output`.
#[derive(Debug, Clone)]
pub struct Experiment<'a> {
    /// The reference the plant follows meanwhile (typically rest at a home point).
    pub reference: &'a Signals,
    /// Layout of the ILC input (the learning target's channels), e.g. the motor references.
    pub input_layout: &'a Signals,
    /// Where the excitation enters.
    pub injection: InjectionPoint,
    /// Channel of `input_layout` to excite.
    pub input: &'a str,
    /// Measured channel to fit.
    pub output: &'a str,
    /// Excitation samples (as long as the reference), starting at 0: a plant starts each trial
    /// at rest at its first commanded sample, so a non-zero start would be a hidden step.
    pub excitation: &'a [f64],
    /// Iteration numbers for the two trials (the plant's noise derives from them).
    pub iteration: usize,
}

/// Runs a baseline trial (no input) and an excited trial, and fits an output-error model of the
/// difference of the outputs against the excitation (a linear plant's reference response and
/// static offsets cancel). `na`/`nb` are the model orders; the delay is chosen in
/// `0..=max_delay` by the smallest ARX residual.
pub fn identify(
    plant: &mut dyn Plant,
    exp: &Experiment<'_>,
    na: usize,
    nb: usize,
    max_delay: usize,
) -> Result<Fit, IdentError> {
    let n = exp.reference.len();
    if exp.excitation.len() != n {
        return Err(IdentError::Data(format!(
            "excitation has {} samples, the reference {n}",
            exp.excitation.len()
        )));
    }
    if exp.excitation.first().is_some_and(|v| *v != 0.0) {
        return Err(IdentError::Parameter(
            "the excitation must start at 0 (plants start at rest at their first commanded sample)".into(),
        ));
    }
    let mut input = exp.input_layout.zeros_like();
    input
        .get_mut(exp.input)
        .map_err(|e| IdentError::Parameter(e.to_string()))?
        .copy_from_slice(exp.excitation);
    let mut run = |input: Signals, k: usize| -> Result<Vec<f64>, IdentError> {
        let cmd = TrialCommand {
            iteration: k,
            reference: exp.reference.clone(),
            input,
            injection: exp.injection,
        };
        let trial = plant
            .run_trial(&cmd)
            .map_err(|e| IdentError::Data(format!("identification trial {k}: {e}")))?;
        trial
            .measured
            .get(exp.output)
            .map(<[f64]>::to_vec)
            .map_err(|e| IdentError::Parameter(e.to_string()))
    };
    let base = run(exp.input_layout.zeros_like(), exp.iteration)?;
    let excited = run(input, exp.iteration + 1)?;
    let y: Vec<f64> = excited.iter().zip(&base).map(|(a, b)| a - b).collect();
    let nk = estimate_delay(exp.excitation, &y, na, nb, max_delay)?;
    output_error(exp.excitation, &y, Structure { na, nb, nk }, 50)
}
