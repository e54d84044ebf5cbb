//! The one pipeline every robot runs: problem → estimator → PRBS identification through the
//! estimator → design of L and Q → eq. 8 on *independent* data → the engine's iterations with a
//! checkpoint after each → `report.json`, `design.json`, CSV.

use crate::robot::{AXES, Robot};
use crate::{
    Controlled, DesignPlan, EstimatorChoice, ExperimentError, ExperimentSpec, IdentPlan, LawChoice, RunOptions,
};
use ilc_core::folder::RunFolder;
use ilc_core::report::{Report, ReportError, RunLabels, SignalCsvWriter, Stability, write_iterations_csv, write_json};
use ilc_core::*;
use ilc_dsp::{Complex, TransferOperator, frequency_grid};
use ilc_estimate::{
    AxisChannels, ComplementaryFilter, EkfChannels, KalmanAxis, KinematicEkf, ToolKalman, ToolKalmanParams, tune_cutoff,
};
use ilc_ident::{Experiment, FrequencyResponse, Structure, output_error, record, select_model, welch_response};
use ilc_learn::{ConstrainedNormOptimal, Criterion, QLearning, RiccatiNormOptimal, WeightProfile};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The identified models of one experiment, per learning channel.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Identified {
    /// Learning channel names.
    pub channels: Vec<String>,
    /// Design model per channel (fitted on the first PRBS trial pair).
    pub models: Vec<TransferOperator>,
    /// Validation model per channel (independent trial pair, other PRBS seed).
    pub validation: Vec<TransferOperator>,
    /// Cross-validated simulation fit of each design model, %.
    pub fit_percent: Vec<f64>,
    /// Non-parametric response (Welch H1) of the validation trials, on the design grid.
    pub measured: Vec<FrequencyResponse>,
    /// Per channel, which validation model stands in `validation` and why (the chosen
    /// structure refitted, another order, or the design model when no refit was stable and
    /// fitted the design trial): see [`check_validation`]. Empty in older `design.json`.
    #[serde(default)]
    pub validation_note: Vec<String>,
}

/// The design that ran: the law's name, its eq. 8 curve per channel, the check summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Design {
    /// The law as reported.
    pub learning: String,
    /// The estimator as reported.
    pub estimator: String,
    /// eq. 8 on the validation data, per channel.
    pub criteria: Vec<(String, Criterion)>,
    /// The worst channel's summary.
    pub stability: Stability,
    /// The Q cutoff used, Hz (None: no Q).
    pub q_cutoff_hz: Option<f64>,
    /// The identification behind the design.
    pub identified: Identified,
    /// Where the run came from, for its page (empty in a `design.json` of an older run).
    #[serde(default)]
    pub provenance: crate::page::Provenance,
    /// The finite-trial check over the whole trial ([`lifted_check`]).
    #[serde(default)]
    pub lifted: LiftedSummary,
}

/// The largest `design.json` read: 256 MiB. Its bulk is the frequency grid (≤
/// `MAX_GRID_POINTS` = 100 000 points, ≈ 150 bytes per point and channel in JSON): 16
/// channels on the largest grid; a larger one is refused unread.
pub const MAX_DESIGN_BYTES: u64 = 256 << 20;

impl Design {
    /// Reads a run's `design.json` (which may come from someone else's folder: refused unread
    /// past [`MAX_DESIGN_BYTES`] or when no regular file); errors name the file.
    pub fn load(path: &Path) -> Result<Self, ilc_core::report::ReportError> {
        ilc_core::report::read_json(path, MAX_DESIGN_BYTES)
    }
}

/// A law designed on identified models.
pub struct DesignedLaw {
    /// The law, ready for the engine.
    pub law: Box<dyn LearningFilter>,
    /// eq. 8 per learning channel.
    pub criteria: Vec<(String, Criterion)>,
    /// The Q cutoff it uses, Hz.
    pub q_cutoff_hz: Option<f64>,
}

impl DesignedLaw {
    /// The worst channel's eq. 8 summary.
    pub fn stability(&self, threshold: f64) -> Stability {
        worst(&self.criteria, threshold)
    }
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The experiment that ran.
    pub spec: ExperimentSpec,
    /// The design.
    pub design: Design,
    /// The problem (reference, target).
    pub problem: Problem,
    /// Engine records.
    pub result: RunResult,
    /// The report (also written to `report.json`).
    pub report: Report,
}

/// The channels ILC learns on: the motor channels (case 1) or the learned task axes.
pub fn learning_channels(robot: &dyn Robot, controlled: Controlled) -> Vec<String> {
    let s = robot.sensors();
    match controlled {
        Controlled::MotorAngles => s.motors.iter().map(|m| m.channel.clone()).collect(),
        _ => s.learned_axes.iter().map(|a| a.to_string()).collect(),
    }
}

/// The learning problem on `path`: injection point, target (motor references for case 1, the
/// learned tool axes otherwise) and the references eqs. 17/18 are measured on.
pub fn problem(robot: &dyn Robot, controlled: Controlled, path: &Signals) -> Result<Problem, ExperimentError> {
    let rm = robot.motor_reference(path)?;
    let axes = robot.sensors().learned_axes;
    let tool = path.select(&axes)?;
    Ok(Problem {
        reference: path.clone(),
        injection: controlled.injection(),
        target: match controlled {
            Controlled::MotorAngles => rm.clone(),
            _ => tool.clone(),
        },
        tool_reference: Some(tool),
        motor_reference: Some(rm),
    })
}

/// Checks that the robot has what `controlled` needs; errors name the key and the robot.
pub fn check_capability(robot: &dyn Robot, controlled: Controlled) -> Result<(), ExperimentError> {
    let s = robot.sensors();
    let lacks = |key: &'static str, what: String| {
        Err(ExperimentError::Unsupported {
            key,
            reason: format!("{}: {what}", robot.name()),
        })
    };
    if s.learned_axes.is_empty() {
        return lacks("case", "the robot names no task axis to learn on".into());
    }
    for axis in &s.learned_axes {
        let a = s.axis(axis).cloned().unwrap_or_default();
        let need = |key: &'static str, what: &str, present: bool| -> Result<(), ExperimentError> {
            if present {
                Ok(())
            } else {
                lacks(key, format!("has no {what} along {}", axis.to_uppercase()))
            }
        };
        match controlled {
            Controlled::MotorAngles => {}
            Controlled::ToolMeasurement => need("case", "tool sensor", a.measured.is_some())?,
            Controlled::Estimate {
                estimator: EstimatorChoice::Complementary { .. } | EstimatorChoice::Rts,
            } => {
                need("estimator", "rigid-body estimate", a.rigid.is_some())?;
                need("estimator", "accelerometer", a.accel.is_some())?;
            }
            Controlled::Estimate {
                estimator: EstimatorChoice::Eks,
            } => need("estimator", "accelerometer", a.accel.is_some())?,
        }
    }
    if s.motors.is_empty() {
        return lacks("case", "the robot names no motor channel".into());
    }
    if let Controlled::Estimate {
        estimator: EstimatorChoice::Complementary { cutoff_hz: Some(c) },
    } = controlled
    {
        let nyquist = 0.5 / robot.sample_time_s();
        if !(c.is_finite() && c > 0.0 && c < nyquist) {
            return lacks(
                "complementary_cutoff_hz",
                format!("{c} Hz must lie in (0, {nyquist}) Hz, the robot's Nyquist band"),
            );
        }
    }
    Ok(())
}

/// The rigid-estimate / accelerometer channels of the learned axes that have both.
pub(crate) fn axis_channels(robot: &dyn Robot) -> Vec<AxisChannels> {
    let s = robot.sensors();
    s.learned_axes
        .iter()
        .filter_map(|a| {
            let x = s.axis(a)?;
            Some(AxisChannels::new(a, x.rigid.as_deref()?, x.accel.as_deref()?))
        })
        .collect()
}

/// The Kalman filter (`smooth = false`) or RTS smoother on the learned axes, each with its mode.
pub fn tool_kalman(robot: &dyn Robot, smooth: bool) -> Result<ToolKalman, ExperimentError> {
    let s = robot.sensors();
    let axes = axis_channels(robot)
        .into_iter()
        .map(|c| KalmanAxis {
            mode: s.axis(&c.output).and_then(|a| a.mode),
            channels: c,
        })
        .collect();
    Ok(ToolKalman::new(
        axes,
        ToolKalmanParams {
            smooth,
            ..Default::default()
        },
    )?)
}

/// The extended Kalman filter (`smooth = false`) or smoother over the robot's nominal
/// kinematics: motor angles as joints, the accelerometer and structural modes of each axis.
pub fn ekf(robot: &dyn Robot, smooth: bool) -> Result<KinematicEkf<Box<dyn Kinematics>>, ExperimentError> {
    let s = robot.sensors();
    let channels = EkfChannels {
        joints: s.motors.iter().map(|m| (m.channel.clone(), m.to_joint)).collect(),
        accel: s.tool.clone().map(|a| a.accel),
        outputs: AXES.map(String::from),
    };
    let modes = s.tool.clone().map(|a| a.mode);
    Ok(KinematicEkf::new(robot.kinematics(), channels, modes, s.ekf, smooth)?)
}

/// Candidate crossovers for the complementary filter: 0.5 Hz steps up to 30 Hz, below Nyquist.
pub fn complementary_candidates(sample_time_s: f64) -> Vec<f64> {
    let nyquist = 0.5 / sample_time_s;
    (1..=60).map(|i| 0.5 * i as f64).filter(|f| *f < nyquist).collect()
}

/// Tunes the complementary filter's crossover for the smallest max error on one trial of a
/// separate simulated robot (seed + 1000), as the paper did: the run itself never sees truth.
pub fn tune_complementary(robot: &dyn Robot, seed: u64, path: &Signals) -> Result<f64, ExperimentError> {
    let mut tuner = robot.plant(seed.wrapping_add(1000))?;
    let cmd = TrialCommand {
        iteration: 0,
        input: path.select(&robot.sensors().learned_axes)?.zeros_like(),
        reference: path.clone(),
        injection: InjectionPoint::ToolReference,
    };
    let data = tuner.run_trial(&cmd)?;
    let truth = data.truth.as_ref().ok_or_else(|| ExperimentError::Unsupported {
        key: "complementary_cutoff_hz",
        reason: format!(
            "{}: its plant has no truth to tune the cutoff on: give complementary_cutoff_hz",
            robot.name()
        ),
    })?;
    let candidates = complementary_candidates(robot.sample_time_s());
    let (cutoff, _) = tune_cutoff(&axis_channels(robot), 2, &candidates, &cmd, &data.measured, truth)?;
    Ok(cutoff)
}

/// Builds the estimator of `controlled` (see [`EstimatorChoice`]).
pub fn build_estimator(
    robot: &dyn Robot,
    controlled: Controlled,
    seed: u64,
    path: &Signals,
) -> Result<Box<dyn Estimator>, ExperimentError> {
    check_capability(robot, controlled)?;
    let s = robot.sensors();
    let fs = 1.0 / robot.sample_time_s();
    Ok(match controlled {
        Controlled::MotorAngles => Box::new(MeasuredChannels::same_names(s.motors.iter().map(|m| m.channel.clone()))),
        Controlled::ToolMeasurement => Box::new(MeasuredChannels::new(s.learned_axes.iter().map(|a| {
            let measured = s.axis(a).and_then(|x| x.measured.clone()).unwrap_or_default();
            (a.to_string(), measured)
        }))),
        Controlled::Estimate { estimator } => match estimator {
            EstimatorChoice::Rts => Box::new(tool_kalman(robot, true)?),
            EstimatorChoice::Eks => Box::new(ekf(robot, true)?),
            EstimatorChoice::Complementary { cutoff_hz } => {
                let cutoff = match cutoff_hz {
                    Some(c) => c,
                    None => tune_complementary(robot, seed, path)?,
                };
                Box::new(ComplementaryFilter::new(axis_channels(robot), 2, cutoff, fs)?)
            }
        },
    })
}

/// The identification plan of `spec` on `robot` (the spec's, else the robot's defaults).
pub fn ident_plan(robot: &dyn Robot, spec: &ExperimentSpec) -> IdentPlan {
    spec.identification
        .clone()
        .unwrap_or_else(|| robot.identification(spec.controlled.injection()))
}

/// The frequency grid of the design (Hz): `plan.grid_points` from 0 to Nyquist.
pub fn design_grid(plan: &DesignPlan, fs_hz: f64) -> Vec<f64> {
    frequency_grid(plan.grid_points, fs_hz)
}

/// Identifies the map from each learning channel's input to its controlled variable (through
/// the estimator: the paper's `T = Fu + Fy Tuy`) with PRBS trials at the home point on `plant`:
/// one pair for the design model (order chosen by the fit on the independent pair), one
/// independent pair (other PRBS seed, other noise) for the validation model of the same
/// structure and the Welch response.
///
/// `rest`: the reference held during the trials (its length is theirs); `None`: the robot's
/// home point for the plan's length.
pub fn identify(
    plant: &mut dyn Plant,
    robot: &dyn Robot,
    spec: &ExperimentSpec,
    estimator: &mut dyn Estimator,
    rest: Option<&Signals>,
) -> Result<Identified, ExperimentError> {
    let plan = ident_plan(robot, spec);
    let reference = match rest {
        Some(r) => r.clone(),
        None => robot.rest_reference(plan.samples)?,
    };
    let n = reference.len();
    let fs = 1.0 / robot.sample_time_s();
    let injection = spec.controlled.injection();
    let layout = match spec.controlled {
        Controlled::MotorAngles => robot.motor_reference(&reference)?,
        _ => reference.select(&robot.sensors().learned_axes)?.zeros_like(),
    };
    let excitation = |seed: u64| -> Result<Vec<f64>, ExperimentError> {
        let mut e = vec![0.0; plan.lead_in];
        e.extend(ilc_ident::prbs(plan.prbs_bits, plan.prbs_hold, plan.amplitude, seed)?);
        e.resize(n, 0.0);
        Ok(e)
    };
    let (fit_exc, val_exc) = (excitation(plan.seeds[0])?, excitation(plan.seeds[1])?);
    let channels = learning_channels(robot, spec.controlled);
    let grid = design_grid(&spec.design, fs);
    let mut out = Identified {
        channels: channels.clone(),
        models: Vec::new(),
        validation: Vec::new(),
        validation_note: Vec::new(),
        fit_percent: Vec::new(),
        measured: Vec::new(),
    };
    let mut recorded = Vec::with_capacity(channels.len());
    for (c, name) in channels.iter().enumerate() {
        let fit_exp = Experiment {
            reference: &reference,
            input_layout: &layout,
            injection,
            input: name,
            output: name,
            excitation: &fit_exc,
            // Identification trials use iteration numbers far from the run's 0..=iterations.
            iteration: 10_000 + 4 * c,
        };
        let val_exp = Experiment {
            excitation: &val_exc,
            iteration: 10_002 + 4 * c,
            ..fit_exp.clone()
        };
        let fit = record(plant, &fit_exp, Some(&mut *estimator))?;
        let val = record(plant, &val_exp, Some(&mut *estimator))?;
        recorded.push((fit, val));
    }
    // Every trial first, then the fits: on a controller the trials follow each other with its
    // pause between them, which the model fits (many output-error fits per channel) must not
    // eat into — a late PC meets a session already streaming.
    // The fits read the excitation as the plant applied it (a controller holding a late reply
    // for a cycle applied a little less than the PRBS).
    for (fit, val) in recorded {
        let (fit_exc, y_fit) = (fit.excitation, fit.response);
        let (val_exc, y_val) = (val.excitation, val.response);
        let (model, score) = select_model((&fit_exc, &y_fit), (&val_exc, &y_val), &plan.orders, plan.max_delay)?;
        // The validation model: the chosen structure fitted on the independent data alone.
        let structure = Structure {
            na: model.a.len() - 1,
            nb: model.b.len(),
            nk: model.nk,
        };
        let design_model = model.operator()?;
        let (validation, note) = check_validation(
            (&fit_exc, &y_fit),
            (&val_exc, &y_val),
            structure,
            &plan.orders,
            score,
            &design_model,
        )?;
        out.models.push(design_model);
        out.validation.push(validation);
        out.validation_note.push(note);
        out.fit_percent.push(score);
        out.measured.push(welch_response(&val_exc, &y_val, 512, &grid, fs)?);
    }
    Ok(out)
}

/// The least a validation model must fit the design trial, % (simulation fit): 50 %, or 20
/// points below the design model's own cross-validated fit when that is lower (a noisy loop
/// whose design model fits 60 % cannot ask 50 % of a model fitted on one trial).
fn validation_fit_floor(design_fit: f64) -> f64 {
    (design_fit - 20.0).min(50.0)
}

/// The validation model of one channel, checked like the design model: fitted on the
/// independent trial alone, it must be stable and fit the design trial (its own independent
/// data) to 50 % (20 points below the design model's own fit when that is lower). Tries the design's structure, then the plan's other
/// orders; if none passes, the design model stands in (eq. 8 then reads the measured response
/// wherever its coherence is high enough, the model only elsewhere). Returns the model and a
/// note saying which it is and why.
///
/// An unchecked refit decided designs before: on a plugin robot it had a pole at |z| = 1.0011
/// and a DC gain of −0.18, and eq. 8 failed "at 0.00 Hz" on it.
pub fn check_validation(
    fit_data: (&[f64], &[f64]),
    val_data: (&[f64], &[f64]),
    chosen: Structure,
    orders: &[(usize, usize)],
    design_fit: f64,
    design_model: &TransferOperator,
) -> Result<(TransferOperator, String), ExperimentError> {
    let floor = validation_fit_floor(design_fit);
    let mut candidates = vec![chosen];
    for &(na, nb) in orders {
        let s = Structure { na, nb, nk: chosen.nk };
        if (s.na, s.nb) != (chosen.na, chosen.nb) {
            candidates.push(s);
        }
    }
    let mut refused = Vec::new();
    for (i, s) in candidates.iter().enumerate() {
        let what = format!("order ({}, {}) delay {}", s.na, s.nb, s.nk);
        let fit = match output_error(val_data.0, val_data.1, *s, 15) {
            Ok(f) => f,
            Err(ilc_ident::IdentError::Data(e)) => {
                refused.push(format!("{what}: {e}"));
                continue;
            }
            Err(e) => return Err(e.into()),
        };
        let pole = ilc_dsp::polynomial_roots(&fit.a)
            .iter()
            .map(|r| r.norm())
            .fold(0.0, f64::max);
        if pole >= 1.0 || !pole.is_finite() {
            refused.push(format!("{what}: unstable (pole at |z| = {pole:.4})"));
            continue;
        }
        let op = fit.operator()?;
        let score = ilc_ident::nrmse_fit(fit_data.1, &op.apply(fit_data.0));
        // A NaN fit is no fit.
        if score.is_nan() || score < floor {
            refused.push(format!(
                "{what}: fits the design trial {score:.1} % (< {floor:.1} %; DC gain {:.3}, the design model's {:.3})",
                op.dc_gain(),
                design_model.dc_gain()
            ));
            continue;
        }
        let note = if i == 0 {
            format!("{what} refitted on the independent trial: stable, fits the design trial {score:.1} %")
        } else {
            format!(
                "{what} refitted on the independent trial (fits the design trial {score:.1} %), in place of {}",
                refused.join("; ")
            )
        };
        return Ok((op, note));
    }
    Ok((
        design_model.clone(),
        format!(
            "the design model stands in: no refit on the independent trial passed ({}); eq. 8 reads the measured response where its coherence suffices, this model elsewhere",
            refused.join("; ")
        ),
    ))
}

/// The worst channel's eq. 8 summary.
pub fn worst(criteria: &[(String, Criterion)], threshold: f64) -> Stability {
    criteria
        .iter()
        .map(|(_, c)| c.stability(threshold))
        .fold(None, |acc: Option<Stability>, s| match acc {
            Some(a) if a.max_magnitude >= s.max_magnitude => Some(a),
            _ => Some(s),
        })
        .unwrap_or(Stability {
            max_magnitude: f64::NAN,
            satisfied: false,
            threshold,
            argmax_hz: f64::NAN,
        })
}

/// Given models as their own identification: validation = design model, "measured" response =
/// the model's, coherence 1 (eq. 8 on them is a nominal check only).
fn nominal(channels: Vec<String>, models: Vec<TransferOperator>, plan: &DesignPlan, fs_hz: f64) -> Identified {
    let grid = design_grid(plan, fs_hz);
    Identified {
        channels,
        validation: models.clone(),
        validation_note: vec!["the given model (no identification trial)".into(); models.len()],
        fit_percent: vec![f64::NAN; models.len()],
        measured: models
            .iter()
            .map(|m| FrequencyResponse {
                freq_hz: grid.clone(),
                response: grid.iter().map(|&f| m.response_at(f, fs_hz)).collect(),
                coherence: vec![1.0; grid.len()],
            })
            .collect(),
        models,
    }
}

/// Designs the law on given models (no identification trials: the file workflow, where every
/// trial is a lab's), with eq. 8 evaluated on the same models — a nominal check only.
pub fn design_on_models(
    law: LawChoice,
    channels: Vec<String>,
    models: Vec<TransferOperator>,
    samples: usize,
    plan: &DesignPlan,
    fs_hz: f64,
) -> Result<DesignedLaw, ExperimentError> {
    if models.len() != channels.len() {
        return Err(ExperimentError::Unsupported {
            key: "law.model",
            reason: format!("{} models for {} learning channels", models.len(), channels.len()),
        });
    }
    let identified = nominal(channels, models, plan, fs_hz);
    design_law(law, &identified, samples, plan, fs_hz, false)
}

fn q_learning(
    law: LawChoice,
    models: &[TransferOperator],
    cutoff: Option<f64>,
    fs: f64,
) -> Result<QLearning, ExperimentError> {
    let q = cutoff.map(|c| (2, c));
    Ok(match law {
        LawChoice::PType { gamma, delta, .. } => QLearning::p_type(gamma, delta.unwrap_or(-models[0].shift()), q, fs)?,
        LawChoice::ModelInverse { gamma, .. } => QLearning::model_inverse_per_channel(models, gamma, q, fs)?,
        LawChoice::Gradient { gamma, .. } => QLearning::gradient(models, gamma, q, fs)?,
        LawChoice::NormOptimal { .. } | LawChoice::ConstrainedNormOptimal { .. } => {
            return Err(ExperimentError::Unsupported {
                key: "law.kind",
                reason: "norm-optimal ILC has no Q/L form".into(),
            });
        }
    })
}

/// Designs the learning law on the identified models and evaluates eq. 8 on the validation
/// data: the measured response where its coherence reaches `plan.min_coherence`, the validation
/// model elsewhere. With no cutoff in the law, the first of `plan.q_cutoffs_hz` (below Nyquist)
/// that passes is used; if none passes, the one with the lowest maximum when `allow_failing`
/// (`--allow-failing-design`: the run then records the failing check), else
/// [`ExperimentError::NoStableQ`].
pub fn design_law(
    law: LawChoice,
    identified: &Identified,
    samples: usize,
    plan: &DesignPlan,
    fs: f64,
    allow_failing: bool,
) -> Result<DesignedLaw, ExperimentError> {
    let grid = design_grid(plan, fs);
    let names = &identified.channels;
    if identified.models.is_empty() {
        return Err(ExperimentError::Unsupported {
            key: "law",
            reason: "no identified channel to design on".into(),
        });
    }
    // The system the law will meet.
    let truth: Vec<Vec<Complex<f64>>> = (0..names.len())
        .map(|i| {
            let m = &identified.measured[i];
            grid.iter()
                .enumerate()
                .map(|(j, &f)| {
                    if m.coherence[j] >= plan.min_coherence {
                        m.response[j]
                    } else {
                        identified.validation[i].response_at(f, fs)
                    }
                })
                .collect()
        })
        .collect();
    let evaluate = |law: &QLearning| -> Vec<(String, Criterion)> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let q: Vec<Complex<f64>> = grid
                    .iter()
                    .map(|&f| law.q().map_or(Complex::new(1.0, 0.0), |q| q.response_at(f, fs)))
                    .collect();
                let l: Vec<Complex<f64>> = grid.iter().map(|&f| law.l_for(i).response_at(f, fs)).collect();
                (n.clone(), Criterion::from_responses(&grid, &q, &l, &truth[i]))
            })
            .collect()
    };
    let threshold = plan.threshold;
    match law {
        LawChoice::NormOptimal { weights } | LawChoice::ConstrainedNormOptimal { weights, .. } => {
            let criteria = names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let d: Vec<Complex<f64>> = grid.iter().map(|&f| identified.models[i].response_at(f, fs)).collect();
                    (n.clone(), Criterion::norm_optimal(&grid, weights, &d, &truth[i]))
                })
                .collect();
            // Riccati: the lifted optimum in O(N), so any trial length designs in linear time.
            let profile = WeightProfile::uniform(weights, identified.models.len(), samples)?;
            let law: Box<dyn LearningFilter> = match law.input_limits() {
                // The same cost, with the limits inside the optimisation.
                Some(limits) => Box::new(ConstrainedNormOptimal::per_channel(
                    &identified.models,
                    &profile,
                    &limits,
                )?),
                None => Box::new(RiccatiNormOptimal::per_channel(&identified.models, &profile)?),
            };
            Ok(DesignedLaw {
                law,
                criteria,
                q_cutoff_hz: None,
            })
        }
        LawChoice::PType { q_cutoff_hz, .. }
        | LawChoice::ModelInverse { q_cutoff_hz, .. }
        | LawChoice::Gradient { q_cutoff_hz, .. } => {
            if let Some(c) = q_cutoff_hz {
                let l = q_learning(law, &identified.models, Some(c), fs)?;
                let criteria = evaluate(&l);
                return Ok(DesignedLaw {
                    law: Box::new(l),
                    criteria,
                    q_cutoff_hz: Some(c),
                });
            }
            let candidates: Vec<f64> = plan.q_cutoffs_hz.iter().copied().filter(|c| *c < 0.5 * fs).collect();
            if candidates.is_empty() {
                return Err(ExperimentError::Unsupported {
                    key: "design.q_cutoffs_hz",
                    reason: format!(
                        "no candidate below the Nyquist frequency {} Hz to choose Q from (or set law.q_cutoff_hz)",
                        0.5 * fs
                    ),
                });
            }
            let mut best: Option<(f64, DesignedLaw)> = None;
            for &c in &candidates {
                let l = q_learning(law, &identified.models, Some(c), fs)?;
                let criteria = evaluate(&l);
                let s = worst(&criteria, threshold);
                let designed = DesignedLaw {
                    law: Box::new(l),
                    criteria,
                    q_cutoff_hz: Some(c),
                };
                if s.satisfied {
                    return Ok(designed);
                }
                // A NaN maximum never replaces a number.
                if best.as_ref().is_none_or(|(b, _)| b.is_nan() || s.max_magnitude < *b) {
                    best = Some((s.max_magnitude, designed));
                }
            }
            match best {
                Some((_, designed)) if allow_failing => Ok(designed),
                _ => Err(ExperimentError::NoStableQ {
                    candidates,
                    threshold,
                    best: best.map_or(f64::NAN, |(b, _)| b),
                }),
            }
        }
    }
}

/// `path`'s first sample held for its whole length.
fn hold_first(path: &Signals) -> Result<Signals, SignalError> {
    let channels = path
        .channels()
        .iter()
        .map(|c| ilc_core::Channel::new(c.name.clone(), c.unit.clone(), vec![c.values[0]; c.values.len()]))
        .collect();
    Signals::new(path.sample_time_s(), channels)
}

/// Identifies and designs without running the learning loop (the path is checked first).
/// Returns the design (whether or not it passes eq. 8) and the path check's summary.
pub fn check(spec: &ExperimentSpec, robot: &dyn Robot, path: &Signals) -> Result<(Design, String), ExperimentError> {
    let summary = robot.check_path(path, spec.controlled == Controlled::ToolMeasurement)?;
    let mut estimator = build_estimator(robot, spec.controlled, spec.seed, path)?;
    let mut plant = robot.plant(spec.seed)?;
    // The best design even if it fails eq. 8: the check reports it, and fails, rather than
    // stopping at the choice of Q.
    let (design, _) = design(spec, robot, plant.as_mut(), estimator.as_mut(), path.len(), None, true)?;
    Ok((design, summary))
}

/// Identification on `plant` and the design of the law, or the law on the spec's given model.
fn design(
    spec: &ExperimentSpec,
    robot: &dyn Robot,
    plant: &mut dyn Plant,
    estimator: &mut dyn Estimator,
    samples: usize,
    rest: Option<&Signals>,
    allow_failing: bool,
) -> Result<(Design, Box<dyn LearningFilter>), ExperimentError> {
    let fs = 1.0 / robot.sample_time_s();
    let (identified, designed) = match &spec.model {
        Some(model) => {
            let channels = learning_channels(robot, spec.controlled);
            let models = vec![model.clone(); channels.len()];
            let d = design_on_models(spec.law, channels.clone(), models.clone(), samples, &spec.design, fs)?;
            (nominal(channels, models, &spec.design, fs), d)
        }
        None => {
            let identified = identify(plant, robot, spec, estimator, rest)?;
            let d = design_law(spec.law, &identified, samples, &spec.design, fs, allow_failing)?;
            (identified, d)
        }
    };
    let stability = designed.stability(spec.design.threshold);
    Ok((
        Design {
            learning: designed.law.name(),
            estimator: estimator.name(),
            criteria: designed.criteria,
            stability,
            q_cutoff_hz: designed.q_cutoff_hz,
            identified,
            provenance: Default::default(),
            lifted: LiftedSummary::NotRecorded,
        },
        designed.law,
    ))
}

/// What defines a run, key by key, for the checkpoint (see [`Engine::with_identity`]): the
/// experiment (without its label and iteration count: a finished run may be extended), the
/// robot and its parameters, the estimator and the designed law's coefficients.
pub fn identity(spec: &ExperimentSpec, robot: &dyn Robot, design: &Design) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    m.insert("seed".into(), spec.seed.to_string());
    m.insert("robot".into(), robot.name().to_string());
    m.insert(
        "robot_config".into(),
        format!("parameters {:016x}", fnv1a(robot.parameters().as_bytes())),
    );
    m.insert("controlled".into(), json(&spec.controlled));
    m.insert("law".into(), json(&spec.law));
    m.insert("identification".into(), json(&ident_plan(robot, spec)));
    m.insert("design".into(), json(&spec.design));
    m.insert("divergence_factor".into(), spec.engine.divergence_factor.to_string());
    m.insert("tolerance_rms".into(), json(&spec.engine.tolerance_rms));
    m.insert("estimator".into(), design.estimator.clone());
    m.insert(
        "designed_law".into(),
        format!(
            "{} (models {:016x})",
            design.learning,
            fnv1a(json(&design.identified.models).as_bytes())
        ),
    );
    m
}

/// A value as compact JSON, for identity entries.
fn json<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_else(|e| format!("<{e}>"))
}

/// Runs an experiment on `robot`'s simulated plant (seed `spec.seed`) into `out`.
pub fn run(
    spec: &ExperimentSpec,
    robot: &dyn Robot,
    path: &Signals,
    out: &Path,
    options: RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, ExperimentError> {
    let mut plant = robot.plant(spec.seed)?;
    let plants = Plants {
        trials: plant.as_mut(),
        identification: None,
    };
    run_on(spec, robot, path, plants, out, options, observer)
}

/// The plants a run uses: one that is this robot for the iterations (the simulated robot behind
/// a network link, the real one) and, optionally, another for the identification trials (a
/// model in-process, say; `None`: the same plant).
pub struct Plants<'a> {
    /// Runs the learning trials.
    pub trials: &'a mut dyn Plant,
    /// Runs the identification trials (`None`: [`Plants::trials`]).
    pub identification: Option<&'a mut dyn Plant>,
}

/// Every file [`run_on`] and [`crate::plots::write_plots`] write into a run folder of a run of
/// at most `iterations` iterations, and the PNG and PDF beside each figure (paths relative to
/// the folder): what the run owns.
pub fn run_files(iterations: usize) -> Vec<String> {
    let mut files: Vec<String> = [
        "checkpoint.json",
        "report.json",
        "design.json",
        "iterations.csv",
        crate::page::PAGE_FILE,
    ]
    .iter()
    .chain(&crate::plots::PLOT_FILES)
    .map(|f| f.to_string())
    .collect();
    for ext in [".png", ".pdf"] {
        files.extend(crate::plots::PLOT_FILES.iter().map(|f| f.replace(".svg", ext)));
    }
    files.extend((0..=iterations).map(|k| format!("signals/{}", ilc_core::report::signal_file(k))));
    files
}

/// Opens `dir` for a run of at most `iterations` iterations by `command` (a program of one's
/// own, an example) and claims the run's files ([`run_files`]): a file of someone else's where
/// the run would write is refused, a second writer is refused, and `ilc report DIR` may later
/// re-render the folder. Keep the folder for as long as the run writes.
pub fn claim_run_folder(dir: &Path, command: &str, iterations: usize) -> Result<RunFolder, ExperimentError> {
    let mut folder = RunFolder::open(dir, command).map_err(ReportError::from)?;
    folder.claim(run_files(iterations)).map_err(ReportError::from)?;
    Ok(folder)
}

/// [`run`] on given [`Plants`]. Writes `report.json`, `iterations.csv`, `signals/iter_K.csv`,
/// `design.json` and a checkpoint into `out`; nothing is written before the design has passed
/// its checks.
pub fn run_on(
    spec: &ExperimentSpec,
    robot: &dyn Robot,
    path: &Signals,
    plants: Plants<'_>,
    out: &Path,
    options: RunOptions,
    observer: &mut dyn Observer,
) -> Result<RunOutcome, ExperimentError> {
    let plant = plants.trials;
    robot.check_path(path, spec.controlled == Controlled::ToolMeasurement)?;
    let problem = problem(robot, spec.controlled, path)?;
    let mut estimator = build_estimator(robot, spec.controlled, spec.seed, path)?;
    let rest = options.identify_on_path.then(|| hold_first(path)).transpose()?;
    let (mut design, mut law) = match plants.identification {
        Some(p) => design(
            spec,
            robot,
            p,
            estimator.as_mut(),
            path.len(),
            rest.as_ref(),
            options.allow_failing_design,
        )?,
        None => design(
            spec,
            robot,
            plant,
            estimator.as_mut(),
            path.len(),
            rest.as_ref(),
            options.allow_failing_design,
        )?,
    };
    let identity = identity(spec, robot, &design);
    design.provenance = crate::page::Provenance {
        command: options.command.clone(),
        files: options.files.clone(),
        identity: identity.clone(),
        published_table3: robot.published_table3(spec.controlled),
        channel_labels: robot.channel_descriptions(),
    };
    // A report, not a gate (eq. 8 is the gate): a check that cannot be computed is said so.
    design.lifted = lifted_check(spec.law, &design, path.len(), 1.0 / robot.sample_time_s())
        .unwrap_or_else(|e| LiftedSummary::Failed(e.to_string()));
    let config = EngineConfig {
        iterations: spec.engine.iterations,
        divergence_factor: Some(spec.engine.divergence_factor),
        tolerance_rms: spec.engine.tolerance_rms,
        // A constrained law promises its limits: the engine checks them and refuses a breach.
        limits: spec.law.input_limits().unwrap_or_default(),
    };
    // Refuse before anything is written.
    let engine = Engine::new(problem.clone(), config)?
        .with_design_check(design.stability, options.allow_failing_design)?
        .with_identity(identity)
        .with_checkpoint(out.join("checkpoint.json"))
        .resuming(options.resume);
    std::fs::create_dir_all(out).map_err(|e| ReportError::at(out, e))?;
    let labels = RunLabels {
        robot: robot.name().into(),
        case: spec.label.clone(),
        estimator: design.estimator.clone(),
        learning: design.learning.clone(),
        seed: spec.seed,
    };
    // The signals of an iteration are on disk before its page is drawn from them.
    let mut page = crate::page::PageWriter::new(out, &design, labels.clone(), &problem);
    let result = engine.run(
        plant,
        estimator.as_mut(),
        law.as_mut(),
        &mut (SignalCsvWriter::new(out), (&mut page, observer)),
    )?;
    let report = Report::new(labels, &problem, &result, Some(design.stability));
    report.write(out)?;
    write_iterations_csv(out, &result.records)?;
    write_json(&out.join("design.json"), &design)?;
    page.finish(&report)?;
    Ok(RunOutcome {
        spec: spec.clone(),
        design,
        problem,
        result,
        report,
    })
}

/// The finite-trial checks of a Q/L design on one channel's validation model (dimensionless).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialCheck {
    /// The learning channel.
    pub channel: String,
    /// `‖Q(I − L T)‖₂`, the Lanczos estimate (never above the norm).
    #[serde(with = "ilc_core::nonfinite::scalar")]
    pub norm: f64,
    /// An upper bound of `‖Q(I − L T)‖₂`: below 1, monotone convergence in the 2-norm from
    /// every start.
    #[serde(with = "ilc_core::nonfinite::scalar")]
    pub norm_upper: f64,
    /// `ρ(Q(I − L T))` (restarted Arnoldi): below 1, convergence from every start, possibly
    /// after a transient; above 1, some input grows by this factor per iteration in the end.
    #[serde(with = "ilc_core::nonfinite::scalar")]
    pub radius: f64,
    /// Whether the Arnoldi estimate of `radius` met its stopping rule.
    pub radius_converged: bool,
}

impl TrialCheck {
    /// Monotone convergence in the 2-norm, decided on the side of caution (the bound, not the
    /// estimate, below 1).
    pub fn monotone(&self) -> bool {
        self.norm_upper < 1.0
    }

    /// What the norm says, in words.
    pub fn norm_verdict(&self) -> &'static str {
        if self.monotone() {
            "monotone"
        } else if self.norm < 1.0 {
            "not shown monotone: the bound reaches 1"
        } else {
            "not monotone from every start: a padded zero-phase Q is no contraction"
        }
    }

    /// What the spectral radius says, in words: where some input direction ends up.
    pub fn radius_verdict(&self) -> String {
        let verdict = if self.radius < 1.0 {
            "converges from every start".to_owned()
        } else {
            format!(
                "one input direction grows {:.2} % per iteration in the end, doubling in ≈ {:.0} iterations",
                100.0 * (self.radius - 1.0),
                std::f64::consts::LN_2 / self.radius.ln().max(f64::MIN_POSITIVE)
            )
        };
        if self.radius_converged {
            verdict
        } else {
            format!("{verdict}; Arnoldi not converged")
        }
    }
}

/// The finite-trial check as a run records it in `design.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LiftedSummary {
    /// Not recorded: a `design.json` written before runs recorded the check.
    #[default]
    NotRecorded,
    /// Norm-optimal ILC: monotone on its model by construction.
    ByConstruction,
    /// Per learning channel over the first `samples` samples.
    Checked {
        /// Trial length the check ran over, samples.
        samples: usize,
        /// One check per learning channel.
        channels: Vec<TrialCheck>,
    },
    /// The check could not be computed (the reason); the run went on without it.
    Failed(String),
}

/// The finite-trial check of a Q/L design on the validation models over the first `samples`
/// samples: `‖Q(I − L T)‖₂` and `ρ(Q(I − L T))` per channel (see [`ilc_learn::lifted`]; a
/// padded zero-phase Q is never a contraction, so this reports, it does not refuse).
/// [`LiftedSummary::ByConstruction`] for norm-optimal ILC.
pub fn lifted_check(
    law: LawChoice,
    design: &Design,
    samples: usize,
    fs: f64,
) -> Result<LiftedSummary, ExperimentError> {
    if let LawChoice::NormOptimal { .. } | LawChoice::ConstrainedNormOptimal { .. } = law {
        return Ok(LiftedSummary::ByConstruction);
    }
    let id = &design.identified;
    let ql = q_learning(law, &id.models, design.q_cutoff_hz, fs)?;
    let mut channels = Vec::new();
    for (i, name) in id.channels.iter().enumerate() {
        // Matrix-free: O(N) per product, so the check costs no N×N matrix at any trial length.
        // A design without validation data (a model given in the file) is checked on its model.
        let t = id.validation.get(i).or(id.models.get(i)).ok_or_else(|| {
            ExperimentError::Learn(ilc_core::LearnError::Failed(format!(
                "no model for learning channel {name}"
            )))
        })?;
        let norm = ilc_learn::lifted::q_learning_norm_matrix_free(&ql, i, t, samples, 1e-9, 20_000)?;
        let (radius, radius_converged) = ilc_learn::lifted::q_learning_radius_matrix_free(&ql, i, t, samples, 1e-6)?;
        channels.push(TrialCheck {
            channel: name.clone(),
            norm: norm.spectral_norm,
            norm_upper: norm.upper_bound,
            radius,
            radius_converged,
        });
    }
    Ok(LiftedSummary::Checked { samples, channels })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// PRBS through `g`, with a little deterministic noise.
    fn trial(g: &TransferOperator, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut u = vec![0.0; 50];
        u.extend(ilc_ident::prbs(10, 2, 0.01, seed).unwrap());
        u.resize(2000, 0.0);
        let mut y = g.apply(&u);
        for (i, v) in y.iter_mut().enumerate() {
            *v += 1e-6 * ((i as f64 * 0.7 + seed as f64).sin());
        }
        (u, y)
    }

    fn gm(gain: f64, pole: f64) -> TransferOperator {
        TransferOperator::new(&[gain * (1.0 - pole)], &[1.0, -pole], -5).unwrap()
    }

    const CHOSEN: Structure = Structure { na: 1, nb: 1, nk: 5 };
    const ORDERS: [(usize, usize); 2] = [(1, 1), (2, 2)];

    /// Issue 28.5: the validation model decided designs unchecked. A refit of the same loop
    /// is kept; a refit with a pole outside the unit circle or the wrong sign is refused and
    /// the design model stands in, with the reason in the note.
    #[test]
    fn a_validation_refit_is_checked_like_the_design_model() {
        let g = gm(1.0, 0.97);
        let fit = trial(&g, 3);
        let val = trial(&g, 77);
        let (v, note) = check_validation((&fit.0, &fit.1), (&val.0, &val.1), CHOSEN, &ORDERS, 99.0, &g).unwrap();
        assert!((v.dc_gain() - 1.0).abs() < 1e-3, "{}", v.dc_gain());
        assert!(note.starts_with("order (1, 1) delay 5 refitted"), "{note}");

        // The independent trial of another loop: DC gain −0.18.
        let wrong = trial(&gm(-0.18, 0.97), 77);
        let (v, note) = check_validation((&fit.0, &fit.1), (&wrong.0, &wrong.1), CHOSEN, &ORDERS, 99.0, &g).unwrap();
        assert_eq!(v, g, "the design model stands in");
        assert!(
            note.contains("the design model stands in") && note.contains("DC gain -0.180"),
            "{note}"
        );

        // An unstable loop on the independent trial (pole at 1.0011).
        let unstable = TransferOperator::new(&[0.001], &[1.0, -1.0011], -5).unwrap();
        let bad = trial(&unstable, 77);
        let (v, note) = check_validation((&fit.0, &fit.1), (&bad.0, &bad.1), CHOSEN, &ORDERS, 99.0, &g).unwrap();
        assert_eq!(v, g);
        assert!(note.contains("unstable (pole at |z| = 1.00"), "{note}");
    }
}
