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
    let r = record(plant, exp, estimator)?;
    let nk = estimate_delay(&r.excitation, &r.response, na, nb, max_delay)?;
    output_error(&r.excitation, &r.response, Structure { na, nb, nk }, OE_PASSES)
}

/// What one experiment recorded: the excitation as the plant applied it and the response.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The excitation the plant actually applied (excited trial minus baseline): the
    /// experiment's own, except where the plant reports holding a reference (a controller
    /// that met a late reply, [`ilc_core::TrialData::applied_input`]).
    pub excitation: Vec<f64>,
    /// Excited-trial output minus baseline output.
    pub response: Vec<f64>,
}

/// Runs one experiment (see [`identify`]): the response, and the excitation as applied — fitting
/// against the commanded one instead would read every held cycle as plant dynamics.
pub fn record(
    plant: &mut dyn Plant,
    exp: &Experiment<'_>,
    mut estimator: Option<&mut dyn Estimator>,
) -> Result<Recorded, IdentError> {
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
    let mut run = |input: Signals, k: usize| -> Result<(Vec<f64>, Vec<f64>), IdentError> {
        let cmd = TrialCommand {
            iteration: k,
            reference: exp.reference.clone(),
            input,
            injection: exp.injection,
        };
        // A trial whose plant applied the excitation otherwise than commanded is repeated: an
        // EGM controller that held a late reply at a step kept its speed feedforward for a
        // cycle, a kick no fit against the applied positions undoes. The least disturbed of
        // the attempts is kept.
        let mut kept: Option<(usize, ilc_core::TrialData)> = None;
        for _ in 0..=REPEATS {
            let trial = plant
                .run_trial(&cmd)
                .map_err(|e| IdentError::Data(format!("identification trial {k}: {e}")))?;
            let off = disturbed_samples(&cmd, &trial, exp.input);
            if kept.as_ref().is_none_or(|(best, _)| off < *best) {
                kept = Some((off, trial));
            }
            if off == 0 {
                break;
            }
        }
        let Some((_, trial)) = kept else {
            unreachable!("at least one attempt ran")
        };
        let applied = match &trial.applied_input {
            Some(a) => a
                .get(exp.input)
                .map(<[f64]>::to_vec)
                .map_err(|e| IdentError::Data(format!("identification trial {k}: the plant's applied input: {e}")))?,
            None => cmd
                .input
                .get(exp.input)
                .map(<[f64]>::to_vec)
                .map_err(|e| IdentError::Parameter(e.to_string()))?,
        };
        if applied.len() != n {
            return Err(IdentError::Data(format!(
                "identification trial {k}: the plant applied {} input samples of {n}",
                applied.len()
            )));
        }
        let out = match estimator.as_mut() {
            Some(est) => est
                .estimate(&cmd, &trial.measured)
                .map_err(|e| IdentError::Data(format!("identification trial {k}: estimator: {e}")))?,
            None => trial.measured,
        };
        let y = out
            .get(exp.output)
            .map(<[f64]>::to_vec)
            .map_err(|e| IdentError::Parameter(e.to_string()))?;
        Ok((applied, y))
    };
    let (u_base, y_base) = run(exp.input_layout.zeros_like(), exp.iteration)?;
    let (u, y) = run(input, exp.iteration + 1)?;
    let diff = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(a, b)| a - b).collect();
    Ok(Recorded {
        excitation: diff(&u, &u_base),
        response: diff(&y, &y_base),
    })
}

/// Repeats of an identification trial that the plant reports having applied otherwise than
/// commanded ([`ilc_core::TrialData::applied_input`]).
pub const REPEATS: usize = 3;

/// Samples of channel `input` that `trial` applied otherwise than `cmd` commanded, or that the
/// plant reports disturbed ([`ilc_core::DISTURBED_SAMPLES`]), whichever is more.
fn disturbed_samples(cmd: &TrialCommand, trial: &ilc_core::TrialData, input: &str) -> usize {
    let positions = match (&trial.applied_input, cmd.input.get(input)) {
        (Some(applied), Ok(commanded)) => applied
            .get(input)
            .map_or(0, |a| a.iter().zip(commanded).filter(|(a, c)| a != c).count()),
        _ => 0,
    };
    let reported = trial
        .diagnostics
        .get(ilc_core::DISTURBED_SAMPLES)
        .map_or(0, |v| if v.is_finite() && *v > 0.0 { *v as usize } else { 0 });
    positions.max(reported)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prbs;
    use ilc_core::{ChannelSpec, LtiPlant, PlantError, PlantInfo, TrialData};
    use ilc_dsp::TransferOperator;

    /// An LTI loop behind a link that holds its last input on every sample `≡ 0 mod 7` (a late
    /// reply) in its first `.1` excited trials, and says what it applied.
    struct Holding(LtiPlant, usize);

    impl Plant for Holding {
        fn describe(&self) -> PlantInfo {
            self.0.describe()
        }

        fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
            let mut applied = cmd.input.clone();
            let u = applied.get_mut("y")?;
            if self.1 > 0 && u.iter().any(|v| *v != 0.0) {
                self.1 -= 1;
                for i in 1..u.len() {
                    if i % 7 == 0 {
                        u[i] = u[i - 1];
                    }
                }
            }
            let held = TrialCommand {
                input: applied.clone(),
                ..cmd.clone()
            };
            let mut data = self.0.run_trial(&held)?;
            data.applied_input = Some(applied);
            Ok(data)
        }
    }

    /// Identification reads the excitation as applied: the model of a noise-free loop comes out
    /// exact through held samples, which the commanded excitation would misread as dynamics.
    #[test]
    fn a_plant_that_held_its_input_is_fitted_against_what_it_applied() {
        let g = TransferOperator::new(&[0.4], &[1.0, -0.6], -1).unwrap();
        let lti = LtiPlant::new(vec![g], vec![ChannelSpec::new("y", "m")], 0.004, 0.0, 1);
        let mut plant = Holding(lti.clone(), usize::MAX);
        let n = 600;
        let reference = Signals::new(0.004, vec![ilc_core::Channel::new("y", "m", vec![0.0; n])]).unwrap();
        let mut excitation = vec![0.0; 10];
        excitation.extend(prbs(7, 3, 1e-3, 5).unwrap());
        excitation.resize(n, 0.0);
        let exp = Experiment {
            reference: &reference,
            input_layout: &reference,
            injection: InjectionPoint::ToolReference,
            input: "y",
            output: "y",
            excitation: &excitation,
            iteration: 0,
        };
        let r = record(&mut plant, &exp, None).unwrap();
        assert_ne!(r.excitation, excitation, "the plant held some samples");
        let exact = output_error(&r.excitation, &r.response, Structure { na: 1, nb: 1, nk: 1 }, OE_PASSES).unwrap();
        assert!(
            (exact.a[1] + 0.6).abs() < 1e-9 && (exact.b[0] - 0.4).abs() < 1e-9,
            "{exact:?}"
        );
        let fit = identify(&mut plant, &exp, None, 1, 1, 3).unwrap();
        assert!(
            (fit.a[1] + 0.6).abs() < 1e-9 && (fit.b[0] - 0.4).abs() < 1e-9 && fit.nk == 1,
            "{fit:?}"
        );
        // The commanded excitation against the same response: visibly another model.
        let naive = output_error(&excitation, &r.response, Structure { na: 1, nb: 1, nk: 1 }, OE_PASSES).unwrap();
        assert!(
            (naive.b[0] - 0.4).abs() > 1e-3 || (naive.a[1] + 0.6).abs() > 1e-3,
            "{naive:?}"
        );

        // A link that disturbed the first two attempts only: the third, clean, is kept.
        let mut plant = Holding(lti, 2);
        let r = record(&mut plant, &exp, None).unwrap();
        assert_eq!(r.excitation, excitation);
        assert_eq!(plant.1, 0, "both disturbed attempts were run");
    }
}
