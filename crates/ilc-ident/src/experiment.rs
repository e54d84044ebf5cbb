//! Identification experiments on any [`Plant`]: excite one input channel, fit one output.

use crate::{Fit, IdentError, Structure, estimate_delay, nrmse_fit, output_error};
use ilc_core::{Estimator, InjectionPoint, Plant, Signals, TrialCommand};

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
    /// Channel to fit: a measured channel, or an estimator output when one is given.
    pub output: &'a str,
    /// Excitation samples (as long as the reference), starting at 0: a plant starts each trial
    /// at rest at its first commanded sample, so a non-zero start would be a hidden step.
    pub excitation: &'a [f64],
    /// Iteration numbers for the two trials (the plant's noise derives from them).
    pub iteration: usize,
}

/// Runs a baseline trial (no input) and an excited trial, and fits an output-error model of the
/// difference of the outputs against the excitation (a linear plant's reference response and
/// static offsets cancel). With an `estimator` the fitted output is its estimate (for the
/// paper's `T = Fu + Fy Tuy`, the map from the ILC input to the estimate, eq. 8). `na`/`nb` are
/// the model orders; the delay is chosen in `0..=max_delay` by the smallest ARX residual.
pub fn identify(
    plant: &mut dyn Plant,
    exp: &Experiment<'_>,
    estimator: Option<&mut dyn Estimator>,
    na: usize,
    nb: usize,
    max_delay: usize,
) -> Result<Fit, IdentError> {
    let y = record(plant, exp, estimator)?;
    let nk = estimate_delay(exp.excitation, &y, na, nb, max_delay)?;
    output_error(exp.excitation, &y, Structure { na, nb, nk }, OE_PASSES)
}

/// The response of one experiment: excited-trial output minus baseline output (see [`identify`]).
pub fn record(
    plant: &mut dyn Plant,
    exp: &Experiment<'_>,
    mut estimator: Option<&mut dyn Estimator>,
) -> Result<Vec<f64>, IdentError> {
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
        let out = match estimator.as_mut() {
            Some(est) => est
                .estimate(&cmd, &trial.measured)
                .map_err(|e| IdentError::Data(format!("identification trial {k}: estimator: {e}")))?,
            None => trial.measured,
        };
        out.get(exp.output)
            .map(<[f64]>::to_vec)
            .map_err(|e| IdentError::Parameter(e.to_string()))
    };
    let base = run(exp.input_layout.zeros_like(), exp.iteration)?;
    let excited = run(input, exp.iteration + 1)?;
    Ok(excited.iter().zip(&base).map(|(a, b)| a - b).collect())
}

/// Steiglitz–McBride passes of the experiment fits: enough for the low-noise loops of a robot,
/// where the coefficients settle in a handful of passes.
const OE_PASSES: usize = 15;

/// Model-order selection by cross-validation: for each `(na, nb)` in `orders`, the delay and an
/// output-error fit on `(u_fit, y_fit)`, scored by the simulation fit (%) on the independent
/// data `(u_val, y_val)`; unstable fits are skipped. Returns the best fit and its validation
/// score.
pub fn select_model(
    fit_data: (&[f64], &[f64]),
    validation: (&[f64], &[f64]),
    orders: &[(usize, usize)],
    max_delay: usize,
) -> Result<(Fit, f64), IdentError> {
    let mut best: Option<(Fit, f64)> = None;
    for &(na, nb) in orders {
        let nk = estimate_delay(fit_data.0, fit_data.1, na, nb, max_delay)?;
        let fit = match output_error(fit_data.0, fit_data.1, Structure { na, nb, nk }, OE_PASSES) {
            Ok(f) => f,
            Err(IdentError::Data(_)) => continue,
            Err(e) => return Err(e),
        };
        if ilc_dsp::polynomial_roots(&fit.a).iter().any(|r| r.norm() >= 1.0) {
            continue;
        }
        let score = nrmse_fit(validation.1, &fit.operator()?.apply(validation.0));
        if score.is_finite() && best.as_ref().is_none_or(|(_, s)| score > *s) {
            best = Some((fit, score));
        }
    }
    best.ok_or_else(|| IdentError::Data("no candidate order gave a stable model".into()))
}
