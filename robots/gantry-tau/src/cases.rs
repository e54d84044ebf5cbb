//! The paper's three experiments (section 5) on the simulated Gantry-Tau, and the variants that
//! go beyond it, as one code path shared by the examples and the command line.
//!
//! Each case: build the problem (path, injection point, target), the estimator, identify the
//! design model on the plant with PRBS trials, design the learning law and check eq. 8 on an
//! *independent* identification (cross-validated, so a law cannot pass on its own model only),
//! then run the iterations through the one engine.

use crate::{GantryTauSim, MOTOR_CHANNELS, path};
use ilc_core::report::{Report, RunLabels, Stability};
use ilc_core::*;
use ilc_dsp::{Complex, TransferOperator, frequency_grid};
use ilc_estimate::{
    AxisChannels, AxisMode, ComplementaryFilter, EkfChannels, EkfParams, KalmanAxis, KinematicEkf, ToolKalman,
    ToolKalmanParams, tune_cutoff,
};
use ilc_ident::{
    Experiment, FrequencyResponse, IdentError, Structure, output_error, record, select_model, welch_response,
};
use ilc_learn::{Criterion, NormOptimal, NormOptimalWeights, QLearning};
use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

/// Which of the paper's experiments (Table 3 columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Case {
    /// ILC on the motor angle references, `ε = rm − θm` (three SISO loops).
    Case1,
    /// ILC on the tool reference, `ε = r − ẑ` with ẑ estimated (accelerometer + motors).
    Case2,
    /// ILC on the tool reference, `ε = r − z` with z measured (length gauges).
    Case3,
}

/// The estimator that produces the controlled variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorChoice {
    /// The measured motor angles themselves (case 1).
    MotorAngles,
    /// The paper's complementary filter (eq. 10), cutoff tuned on a separate trial.
    Complementary,
    /// Kalman filter + RTS smoother with each axis's dominant structural mode.
    Rts,
    /// Extended Kalman smoother: motor angles through the nominal kinematics, accelerometer,
    /// structural modes as [`EstimatorChoice::Rts`].
    Eks,
    /// The length gauges (case 3).
    Gauges,
}

/// The learning law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", deny_unknown_fields)]
pub enum LawChoice {
    /// The paper's `Q(u + γ q^δ ε)` (eq. 21); δ = the identified delay when `delta` is `None`.
    PType {
        /// γ.
        gamma: f64,
        /// δ, samples.
        delta: Option<i64>,
        /// Q cutoff, Hz; `None`: the highest candidate that passes eq. 8.
        q_cutoff_hz: Option<f64>,
    },
    /// `Q(u + γ Ĝ⁻¹ ε)` with the stable inverse of the identified model per channel.
    ModelInverse {
        /// γ.
        gamma: f64,
        /// Q cutoff, Hz; `None`: the highest candidate that passes eq. 8.
        q_cutoff_hz: Option<f64>,
    },
    /// Lifted norm-optimal ILC on the identified model per channel.
    NormOptimal {
        /// Cost weights (error weight 1 means metres² or rad²).
        weights: NormOptimalWeights,
    },
}

/// Everything that defines one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// Which experiment.
    pub case: Case,
    /// Estimator of the controlled variable.
    pub estimator: EstimatorChoice,
    /// Learning law.
    pub law: LawChoice,
    /// Seed of the robot's noise (trial k uses `trial_seed(seed, k)`).
    pub seed: u64,
    /// Iterations after trial 0 (the paper: 10).
    pub iterations: usize,
    /// eq. 8 must stay below this on the validation model (paper eq. 22: 0.95).
    pub threshold: f64,
    /// Run even when the design fails eq. 8.
    pub force: bool,
    /// A name for reports (`case1`, `case2-rts`, …).
    pub label: String,
    /// A fixed cutoff (Hz) for the complementary filter instead of tuning it on a simulated trial
    /// (needed where no truth exists: the file workflow, hardware).
    #[serde(default)]
    pub complementary_cutoff_hz: Option<f64>,
    /// The engine's divergence guard: stop when the error exceeds this factor times the best so
    /// far (2; more on a link with non-repeatable hiccups, such as EGM on a shared machine).
    #[serde(default = "two")]
    pub divergence_factor: f64,
}

fn two() -> f64 {
    2.0
}

/// Q cutoff candidates (Hz) scanned from high to low: the paper learns up to ≈ 30 Hz.
pub const Q_CUTOFFS_HZ: [f64; 10] = [30.0, 25.0, 20.0, 15.0, 12.0, 10.0, 8.0, 6.0, 4.0, 2.0];

impl CaseSpec {
    /// The shipped design of a case: case 1 with the model-inverse law on the identified cart
    /// loops (Q 10 Hz as the paper), cases 2 and 3 with the model-inverse law on the identified
    /// map from the tool reference to the estimate / the gauges, Q the highest that passes.
    pub fn shipped(case: Case, seed: u64) -> Self {
        let (estimator, law) = match case {
            Case::Case1 => (
                EstimatorChoice::MotorAngles,
                LawChoice::ModelInverse {
                    gamma: 0.9,
                    q_cutoff_hz: Some(10.0),
                },
            ),
            Case::Case2 => (
                EstimatorChoice::Complementary,
                LawChoice::ModelInverse {
                    gamma: 0.9,
                    q_cutoff_hz: None,
                },
            ),
            Case::Case3 => (
                EstimatorChoice::Gauges,
                LawChoice::ModelInverse {
                    gamma: 0.9,
                    q_cutoff_hz: None,
                },
            ),
        };
        Self {
            case,
            estimator,
            law,
            seed,
            iterations: 10,
            threshold: 0.95,
            force: false,
            label: format!("{case:?}").to_lowercase(),
            complementary_cutoff_hz: None,
            divergence_factor: two(),
        }
    }

    /// The paper's exact law (eq. 21: γ = 0.9, δ = 5, Q = 2nd-order Butterworth 10 Hz).
    pub fn paper_p_type(case: Case, seed: u64) -> Self {
        Self {
            law: LawChoice::PType {
                gamma: 0.9,
                delta: Some(5),
                q_cutoff_hz: Some(10.0),
            },
            label: format!("{}-paper-p-type", format!("{case:?}").to_lowercase()),
            ..Self::shipped(case, seed)
        }
    }
}

/// Why a case cannot run.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CaseError {
    /// A plant refused a trial or the path.
    #[error("{0}")]
    Plant(#[from] PlantError),
    /// The engine stopped with an error (including an unstable design).
    #[error("{0}")]
    Engine(#[from] EngineError),
    /// Identification failed.
    #[error("identification: {0}")]
    Ident(#[from] IdentError),
    /// The law could not be built.
    #[error("learning law: {0}")]
    Learn(#[from] LearnError),
    /// The estimator could not be built or tuned.
    #[error("estimator: {0}")]
    Estimate(#[from] EstimateError),
    /// Signals did not fit together.
    #[error("{0}")]
    Signal(#[from] SignalError),
    /// The combination is not meaningful.
    #[error("{0}")]
    Spec(String),
    /// No Q cutoff candidate passes eq. 8.
    #[error("no Q cutoff in {candidates:?} Hz keeps eq. 8 below {threshold} (best {best:.3}); lower γ or force")]
    NoStableQ {
        /// The candidates tried.
        candidates: Vec<f64>,
        /// The threshold.
        threshold: f64,
        /// Smallest maximum found.
        best: f64,
    },
    /// Writing outputs failed.
    #[error("{0}")]
    Report(#[from] ilc_core::report::ReportError),
}

/// The identified models of one case, per learning channel.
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
    /// Non-parametric response (Welch H1) of the validation trials, on [`design_grid`].
    pub measured: Vec<FrequencyResponse>,
}

/// Coherence above which the measured response replaces the model in the eq. 8 check.
pub const MIN_COHERENCE: f64 = 0.5;

/// The frequency grid of the designs (Hz): 1000 points from 0 to Nyquist.
pub fn design_grid() -> Vec<f64> {
    frequency_grid(1000, FS)
}

/// The design that ran: the law's name, its eq. 8 curve per channel, the check summary.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Design {
    /// The law as reported.
    pub learning: String,
    /// The estimator as reported.
    pub estimator: String,
    /// eq. 8 on the validation model, per channel.
    pub criteria: Vec<(String, Criterion)>,
    /// The worst channel's summary.
    pub stability: Stability,
    /// The Q cutoff used, Hz (None: no Q).
    pub q_cutoff_hz: Option<f64>,
    /// The identification behind the design.
    pub identified: Identified,
}

/// A finished case.
#[derive(Debug, Clone)]
pub struct CaseRun {
    /// The spec that ran.
    pub spec: CaseSpec,
    /// The design.
    pub design: Design,
    /// The problem (reference, target).
    pub problem: Problem,
    /// Engine records.
    pub result: RunResult,
    /// The report (also written to `out/report.json`).
    pub report: Report,
}

const FS: f64 = 250.0;

fn learning_channels(case: Case) -> Vec<String> {
    match case {
        Case::Case1 => MOTOR_CHANNELS.iter().map(|s| s.to_string()).collect(),
        Case::Case2 | Case::Case3 => vec!["x".into(), "y".into()],
    }
}

/// The dominant mode per axis from the hammer tests (paper Table 2): X 10.5 Hz, Y 11.6 Hz, with
/// the mode's participation along the axis as coupling.
pub fn rts_axes() -> Vec<KalmanAxis> {
    let modes = [(10.5, 0.04, 0.12), (11.6, 0.045, 1.47)];
    AxisChannels::xy()
        .into_iter()
        .zip(modes)
        .map(|(c, (f, z, k))| KalmanAxis {
            channels: c,
            mode: Some(AxisMode {
                frequency_hz: f,
                damping: z,
                coupling: k,
            }),
        })
        .collect()
}

/// The extended Kalman filter (`smooth = false`) or smoother over the controller's nominal
/// kinematics: motor angles × gear ratio are the cart positions, X/Y accelerometer channels,
/// the dominant modes of [`rts_axes`] on X and Y.
pub fn ekf(robot: &GantryTauSim, smooth: bool) -> Result<KinematicEkf<crate::GantryTauKinematics>, CaseError> {
    let eta = robot.config().gear_ratio_m_per_rad;
    let channels = EkfChannels {
        joints: MOTOR_CHANNELS.iter().map(|c| (c.to_string(), eta)).collect(),
        accel: [Some("acc_x".into()), Some("acc_y".into()), None],
        outputs: ["x".into(), "y".into(), "z".into()],
    };
    let modes = rts_axes();
    Ok(KinematicEkf::new(
        robot.nominal_kinematics().clone(),
        channels,
        [modes[0].mode, modes[1].mode, None],
        EkfParams::default(),
        smooth,
    )?)
}

/// The robot and the path a case runs on.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The simulated robot's parameters.
    pub config: crate::GantryTauConfig,
    /// The tool reference path (`x, y, z`, m).
    pub path: Signals,
}

impl Default for Setup {
    /// The shipped `gantry_tau.toml` and the paper's default path.
    fn default() -> Self {
        Self {
            config: crate::GantryTauConfig::default_config(),
            path: path::default_path(),
        }
    }
}

impl Setup {
    /// The simulated robot of this setup with `seed`.
    pub fn robot(&self, seed: u64) -> Result<GantryTauSim, CaseError> {
        GantryTauSim::new(self.config.clone(), seed).map_err(|e| CaseError::Spec(e.to_string()))
    }
}

/// The learning problem of a case on path `r`: injection point, target (motor references for
/// case 1, the tool X/Y reference for cases 2–3) and the references eqs. 17/18 are measured on.
pub fn problem(case: Case, r: &Signals, robot: &GantryTauSim) -> Result<Problem, CaseError> {
    let rm = robot.motor_reference(r)?;
    let xy = r.select(&["x", "y"])?;
    Ok(match case {
        Case::Case1 => Problem {
            reference: r.clone(),
            injection: InjectionPoint::MotorReference,
            target: rm.clone(),
            tool_reference: Some(xy),
            motor_reference: Some(rm),
        },
        Case::Case2 | Case::Case3 => Problem {
            reference: r.clone(),
            injection: InjectionPoint::ToolReference,
            target: xy.clone(),
            tool_reference: Some(xy),
            motor_reference: Some(rm),
        },
    })
}

/// Builds the estimator of `spec`. The complementary filter uses `spec.complementary_cutoff_hz`
/// when set; otherwise its cutoff is tuned (as the paper did) on a trial of a separate tuning
/// robot (seed + 1000) so the run itself never sees the truth.
pub fn build_estimator(spec: &CaseSpec, setup: &Setup) -> Result<Box<dyn Estimator>, CaseError> {
    let (choice, seed) = (spec.estimator, spec.seed);
    let reference = &setup.path;
    Ok(match choice {
        EstimatorChoice::MotorAngles => Box::new(MeasuredChannels::same_names(MOTOR_CHANNELS)),
        EstimatorChoice::Gauges => Box::new(MeasuredChannels::new([("x", "gauge_x"), ("y", "gauge_y")])),
        EstimatorChoice::Rts => Box::new(ToolKalman::new(rts_axes(), ToolKalmanParams::default())?),
        EstimatorChoice::Eks => Box::new(ekf(&setup.robot(seed)?, true)?),
        EstimatorChoice::Complementary if let Some(fc) = spec.complementary_cutoff_hz => Box::new(
            ComplementaryFilter::new(AxisChannels::xy(), 2, fc, 1.0 / setup.config.sample_time_s)?,
        ),
        EstimatorChoice::Complementary => {
            let mut tuner = setup.robot(seed.wrapping_add(1000))?;
            let cmd = TrialCommand {
                iteration: 0,
                input: reference.select(&["x", "y"])?.zeros_like(),
                reference: reference.clone(),
                injection: InjectionPoint::ToolReference,
            };
            let data = tuner.run_trial(&cmd)?;
            let truth = data
                .truth
                .as_ref()
                .ok_or_else(|| CaseError::Spec("tuning needs a simulated truth".into()))?;
            let candidates: Vec<f64> = (1..=60).map(|i| 0.5 * i as f64).collect();
            let axes = AxisChannels::xy();
            let (cutoff, _) = tune_cutoff(&axes, 2, &candidates, &cmd, &data.measured, truth)?;
            Box::new(ComplementaryFilter::new(axes, 2, cutoff, FS)?)
        }
    })
}

/// Identifies the map from each learning channel's input to its controlled variable (through
/// the estimator) with PRBS trials at the home point: one pair for the design model, one
/// independent pair (other PRBS seed, other noise) for validation.
pub fn identify_case(
    robot: &mut GantryTauSim,
    case: Case,
    estimator: &mut dyn Estimator,
) -> Result<Identified, CaseError> {
    let model = robot.clone();
    identify_on(robot, &model, case, estimator)
}

/// [`identify_case`] with the trials on any `plant` (a robot behind EGM, say) and the home
/// point, sample time and nominal kinematics taken from `robot`.
pub fn identify_on(
    plant: &mut dyn Plant,
    robot: &GantryTauSim,
    case: Case,
    estimator: &mut dyn Estimator,
) -> Result<Identified, CaseError> {
    let home = robot.config().limits.home;
    let n = 2000;
    let rest = |v: f64| vec![v; n];
    let reference = Signals::new(
        robot.config().sample_time_s,
        vec![
            Channel::new("x", "m", rest(home[0])),
            Channel::new("y", "m", rest(home[1])),
            Channel::new("z", "m", rest(home[2])),
        ],
    )?;
    let (injection, layout, amplitude, orders): (_, _, _, &[(usize, usize)]) = match case {
        // ±0.4 rad of motor = ±2 mm of cart; the cart loops are first order.
        Case::Case1 => (
            InjectionPoint::MotorReference,
            robot.motor_reference(&reference)?,
            0.4,
            &[(1, 1), (2, 2)],
        ),
        // ±2 mm of tool reference; the structure adds resonances, so higher orders compete.
        Case::Case2 | Case::Case3 => (
            InjectionPoint::ToolReference,
            reference.select(&["x", "y"])?.zeros_like(),
            0.002,
            &[(1, 1), (2, 2), (3, 3), (4, 4), (5, 5), (6, 6)],
        ),
    };
    let channels = learning_channels(case);
    let excitation = |seed: u64| -> Result<Vec<f64>, CaseError> {
        let mut e = vec![0.0; 50];
        e.extend(ilc_ident::prbs(10, 2, amplitude, seed)?);
        e.truncate(n);
        Ok(e)
    };
    let (fit_exc, val_exc) = (excitation(3)?, excitation(77)?);
    let mut out = Identified {
        channels: channels.clone(),
        models: Vec::new(),
        validation: Vec::new(),
        fit_percent: Vec::new(),
        measured: Vec::new(),
    };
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
        let y_fit = record(plant, &fit_exp, Some(&mut *estimator))?;
        let y_val = record(plant, &val_exp, Some(&mut *estimator))?;
        let (model, score) = select_model((&fit_exc, &y_fit), (&val_exc, &y_val), orders, 12)?;
        // The validation model: the chosen structure fitted on the independent data alone.
        let structure = Structure {
            na: model.a.len() - 1,
            nb: model.b.len(),
            nk: model.nk,
        };
        let validation = output_error(&val_exc, &y_val, structure, 15)?;
        out.models.push(model.operator()?);
        out.validation.push(validation.operator()?);
        out.fit_percent.push(score);
        out.measured
            .push(welch_response(&val_exc, &y_val, 512, &design_grid(), FS)?);
    }
    Ok(out)
}

fn worst(criteria: &[(String, Criterion)], threshold: f64) -> Stability {
    criteria
        .iter()
        .map(|(_, c)| c.stability(threshold))
        .fold(None, |acc: Option<Stability>, s| match acc {
            Some(a) if a.max_magnitude >= s.max_magnitude => Some(a),
            _ => Some(s),
        })
        .expect("at least one channel")
}

/// Designs the law on given models (no identification trials: the file workflow, where every
/// trial is a lab's), with eq. 8 evaluated on the same models — a nominal check only.
/// `models` has one model per learning channel of `case`.
pub fn design_on_models(
    law: LawChoice,
    case: Case,
    models: Vec<TransferOperator>,
    samples: usize,
    threshold: f64,
) -> Result<(DesignedLaw, Stability), CaseError> {
    let channels = learning_channels(case);
    if models.len() != channels.len() {
        return Err(CaseError::Spec(format!(
            "{} models for the {} learning channels of {case:?}",
            models.len(),
            channels.len()
        )));
    }
    let grid = design_grid();
    let identified = Identified {
        channels,
        validation: models.clone(),
        fit_percent: vec![f64::NAN; models.len()],
        measured: models
            .iter()
            .map(|m| FrequencyResponse {
                freq_hz: grid.clone(),
                response: grid.iter().map(|&f| m.response_at(f, FS)).collect(),
                coherence: vec![1.0; grid.len()],
            })
            .collect(),
        models,
    };
    let designed = design_law(law, &identified, samples, threshold)?;
    let stability = worst(&designed.1, threshold);
    Ok((designed, stability))
}

/// A designed law, its eq. 8 curve per channel, and the Q cutoff it uses (Hz).
pub type DesignedLaw = (Box<dyn LearningFilter>, Vec<(String, Criterion)>, Option<f64>);

/// Designs the learning law on the identified models and evaluates eq. 8 on the validation
/// models. With `q_cutoff_hz = None` the highest cutoff in [`Q_CUTOFFS_HZ`] that passes is used.
pub fn design_law(
    law: LawChoice,
    identified: &Identified,
    samples: usize,
    threshold: f64,
) -> Result<DesignedLaw, CaseError> {
    let grid = design_grid();
    let names = &identified.channels;
    // The system the law will meet: the measured response where the data are coherent, the
    // independently identified model elsewhere.
    let truth: Vec<Vec<Complex<f64>>> = (0..names.len())
        .map(|i| {
            let m = &identified.measured[i];
            grid.iter()
                .enumerate()
                .map(|(j, &f)| {
                    if m.coherence[j] >= MIN_COHERENCE {
                        m.response[j]
                    } else {
                        identified.validation[i].response_at(f, FS)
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
                    .map(|&f| law.q().map_or(Complex::new(1.0, 0.0), |q| q.response_at(f, FS)))
                    .collect();
                let l: Vec<Complex<f64>> = grid.iter().map(|&f| law.l_for(i).response_at(f, FS)).collect();
                (n.clone(), Criterion::from_responses(&grid, &q, &l, &truth[i]))
            })
            .collect()
    };
    let build = |cutoff: Option<f64>| -> Result<QLearning, CaseError> {
        Ok(match law {
            LawChoice::PType { gamma, delta, .. } => {
                let d = delta.unwrap_or(-identified.models[0].shift());
                QLearning::p_type(gamma, d, cutoff.map(|c| (2, c)), FS)?
            }
            LawChoice::ModelInverse { gamma, .. } => {
                QLearning::model_inverse_per_channel(&identified.models, gamma, cutoff.map(|c| (2, c)), FS)?
            }
            LawChoice::NormOptimal { .. } => unreachable!("handled below"),
        })
    };
    match law {
        LawChoice::NormOptimal { weights } => {
            let criteria = names
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    let d: Vec<Complex<f64>> = grid.iter().map(|&f| identified.models[i].response_at(f, FS)).collect();
                    (n.clone(), Criterion::norm_optimal(&grid, weights, &d, &truth[i]))
                })
                .collect();
            let law = NormOptimal::per_channel(&identified.models, samples, weights)?;
            Ok((Box::new(law), criteria, None))
        }
        LawChoice::PType { q_cutoff_hz, .. } | LawChoice::ModelInverse { q_cutoff_hz, .. } => {
            if let Some(c) = q_cutoff_hz {
                let l = build(Some(c))?;
                let criteria = evaluate(&l);
                return Ok((Box::new(l), criteria, Some(c)));
            }
            let mut best = f64::INFINITY;
            for c in Q_CUTOFFS_HZ {
                let l = build(Some(c))?;
                let criteria = evaluate(&l);
                let s = worst(&criteria, threshold);
                if s.satisfied {
                    return Ok((Box::new(l), criteria, Some(c)));
                }
                best = best.min(s.max_magnitude);
            }
            Err(CaseError::NoStableQ {
                candidates: Q_CUTOFFS_HZ.to_vec(),
                threshold,
                best,
            })
        }
    }
}

/// Runs one case on the default Gantry-Tau and path, writing `report.json`, `iterations.csv`,
/// `signals/iter_K.csv`, `design.json` and a checkpoint into `out` (resumed when `resume`).
pub fn run_case(spec: &CaseSpec, out: &Path, resume: bool) -> Result<CaseRun, CaseError> {
    run_case_with(spec, &Setup::default(), out, resume, &mut ())
}

/// Checks a case without running a trial of the learning loop: the spec, the path (reachable,
/// collision-free, in the gauges' range for case 3), the identification and the design, eq. 8
/// on independent data. Returns the design (whether or not it passes).
pub fn check_case(spec: &CaseSpec, setup: &Setup) -> Result<Design, CaseError> {
    check_spec(spec)?;
    let mut robot = setup.robot(spec.seed)?;
    robot.validate_path(&setup.path, spec.case == Case::Case3)?;
    let mut estimator = build_estimator(spec, setup)?;
    let identified = identify_case(&mut robot, spec.case, estimator.as_mut())?;
    let (law, criteria, q_cutoff_hz) = design_law(spec.law, &identified, setup.path.len(), spec.threshold)?;
    Ok(Design {
        learning: law.name(),
        estimator: estimator.name(),
        stability: worst(&criteria, spec.threshold),
        criteria,
        q_cutoff_hz,
        identified,
    })
}

fn check_spec(spec: &CaseSpec) -> Result<(), CaseError> {
    let valid = matches!(
        (spec.case, spec.estimator),
        (Case::Case1, EstimatorChoice::MotorAngles)
            | (
                Case::Case2,
                EstimatorChoice::Complementary | EstimatorChoice::Rts | EstimatorChoice::Eks
            )
            | (Case::Case3, EstimatorChoice::Gauges)
    );
    if !valid {
        return Err(CaseError::Spec(format!(
            "{:?} does not use the {:?} estimator",
            spec.case, spec.estimator
        )));
    }
    Ok(())
}

/// [`run_case`] on any robot configuration and path, with an extra observer (progress).
pub fn run_case_with(
    spec: &CaseSpec,
    setup: &Setup,
    out: &Path,
    resume: bool,
    observer: &mut dyn Observer,
) -> Result<CaseRun, CaseError> {
    let mut robot = setup.robot(spec.seed)?;
    run_case_on(spec, setup, &mut robot, None, "gantry-tau", out, resume, observer)
}

/// [`run_case_with`] on any plant that is this robot (the simulated Gantry-Tau behind EGM, the
/// real one): identification trials on `design_plant` (`None`: on `plant` itself), the
/// iterations on `plant`; `robot` names the robot in the report.
#[allow(clippy::too_many_arguments)]
pub fn run_case_on(
    spec: &CaseSpec,
    setup: &Setup,
    plant: &mut dyn Plant,
    design_plant: Option<&mut dyn Plant>,
    robot: &str,
    out: &Path,
    resume: bool,
    observer: &mut dyn Observer,
) -> Result<CaseRun, CaseError> {
    check_spec(spec)?;
    let model = setup.robot(spec.seed)?;
    let r = setup.path.clone();
    model.validate_path(&r, spec.case == Case::Case3)?;
    let problem = problem(spec.case, &r, &model)?;
    let mut estimator = build_estimator(spec, setup)?;
    let identified = match design_plant {
        Some(p) => identify_on(p, &model, spec.case, estimator.as_mut())?,
        None => identify_on(plant, &model, spec.case, estimator.as_mut())?,
    };
    let (mut law, criteria, q_cutoff_hz) = design_law(spec.law, &identified, r.len(), spec.threshold)?;
    let stability = worst(&criteria, spec.threshold);
    let design = Design {
        learning: law.name(),
        estimator: estimator.name(),
        criteria,
        stability,
        q_cutoff_hz,
        identified,
    };

    let config = EngineConfig {
        iterations: spec.iterations,
        divergence_factor: Some(spec.divergence_factor),
        ..EngineConfig::default()
    };
    // Refuse before anything is written.
    let engine = Engine::new(problem.clone(), config)?
        .with_design_check(stability, spec.force)?
        .with_checkpoint(out.join("checkpoint.json"))
        .resuming(resume);
    std::fs::create_dir_all(out).map_err(|e| ilc_core::report::ReportError::at(out, e))?;
    let result = engine.run(
        plant,
        estimator.as_mut(),
        law.as_mut(),
        &mut (ilc_core::report::SignalCsvWriter::new(out), observer),
    )?;
    let labels = RunLabels {
        robot: robot.into(),
        case: spec.label.clone(),
        estimator: design.estimator.clone(),
        learning: design.learning.clone(),
        seed: spec.seed,
    };
    let report = Report::new(labels, &problem, &result, Some(stability));
    report.write(out)?;
    ilc_core::report::write_iterations_csv(out, &result.records)?;
    ilc_core::report::write_json(&out.join("design.json"), &design)?;
    Ok(CaseRun {
        spec: spec.clone(),
        design,
        problem,
        result,
        report,
    })
}

/// Writes the paper's figures for a finished run into `out` (SVG): `error_reduction.svg`
/// (eqs. 17/18 vs iteration, Figs. 9/14), `xy_path.svg` (reference and measured tool path at
/// iteration 0 and the last, Figs. 6/10/13, read back from `signals/`), `criterion.svg`
/// (`|1 − L T|` against `|Q⁻¹|` per channel, Fig. 12). Returns the files written.
pub fn write_plots(run: &CaseRun, out: &Path) -> Result<Vec<std::path::PathBuf>, CaseError> {
    plots_from(&run.spec.label, &run.result.records, &run.design, out)
}

/// [`write_plots`] from the pieces a finished run leaves in its folder (`report.json`'s
/// iterations, `design.json`, `signals/`): what `ilc report DIR` re-renders.
pub fn plots_from(
    label: &str,
    recs: &[IterationRecord],
    design: &Design,
    out: &Path,
) -> Result<Vec<std::path::PathBuf>, CaseError> {
    use ilc_core::report::{ReportError, read_csv_columns};
    use ilc_core::svg::{Series, line_plot};
    let save = |name: &str, svg: String| -> Result<std::path::PathBuf, CaseError> {
        let p = out.join(name);
        std::fs::write(&p, svg).map_err(|e| ReportError::at(&p, e))?;
        Ok(p)
    };
    let mut files = Vec::new();
    let k: Vec<f64> = recs.iter().map(|r| r.k as f64).collect();
    let mut curves: Vec<(String, Vec<f64>)> = ["x", "y"]
        .iter()
        .map(|a| {
            (
                format!("tool {} (eq. 18)", a.to_uppercase()),
                recs.iter()
                    .map(|r| r.tool_error_percent.get(*a).copied().unwrap_or(f64::NAN))
                    .collect(),
            )
        })
        .collect();
    for c in 0..recs.first().map_or(0, |r| r.motor_error_percent.len()) {
        curves.push((
            format!("cart {} (eq. 17)", c + 1),
            recs.iter().map(|r| r.motor_error_percent[c]).collect(),
        ));
    }
    let series: Vec<Series<'_>> = curves.iter().map(|(l, y)| Series { label: l, x: &k, y }).collect();
    files.push(save(
        "error_reduction.svg",
        line_plot(
            &format!("{label}: error in % of iteration 0"),
            "iteration k",
            "error 2-norm (% of k = 0)",
            &series,
        ),
    )?);

    let last = recs.last().map_or(0, |r| r.k);
    // Hardware (EGM, the file workflow) has no truth: plot the estimate instead.
    let truth = ["r.x [m]", "r.y [m]", "truth.x [m]", "truth.y [m]"];
    let estimate = ["r.x [m]", "r.y [m]", "zhat.x [m]", "zhat.y [m]"];
    let (cols, what) = match read_csv_columns(&out.join("signals/iter_0.csv"), &truth) {
        Ok(_) => (truth, "truth"),
        Err(_) => (estimate, "estimate"),
    };
    let first = read_csv_columns(&out.join("signals/iter_0.csv"), &cols)?;
    let end = read_csv_columns(&out.join(format!("signals/iter_{last}.csv")), &cols)?;
    let mm = |v: &[f64]| v.iter().map(|x| x * 1e3).collect::<Vec<f64>>();
    let (rx, ry, x0, y0, xn, yn) = (
        mm(&first[0]),
        mm(&first[1]),
        mm(&first[2]),
        mm(&first[3]),
        mm(&end[2]),
        mm(&end[3]),
    );
    let last_label = format!("tool, iteration {last}");
    files.push(save(
        "xy_path.svg",
        line_plot(
            &format!("{label}: tool path ({what})"),
            "X (mm)",
            "Y (mm)",
            &[
                Series {
                    label: "reference r",
                    x: &rx,
                    y: &ry,
                },
                Series {
                    label: "tool, iteration 0",
                    x: &x0,
                    y: &y0,
                },
                Series {
                    label: &last_label,
                    x: &xn,
                    y: &yn,
                },
            ],
        ),
    )?);

    let mut lines: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    for (name, c) in &design.criteria {
        lines.push((
            format!("|1 - L T| {name}"),
            c.freq_hz.clone(),
            c.magnitude_without_q.clone(),
        ));
    }
    if let Some((_, c)) = design.criteria.first() {
        // |Q⁻¹| grows without bound; clip so the crossing stays readable.
        let inv: Vec<f64> = c.q_magnitude.iter().map(|q| (1.0 / q).min(5.0)).collect();
        lines.push(("|1/Q| (clipped at 5)".into(), c.freq_hz.clone(), inv));
    }
    let series: Vec<Series<'_>> = lines.iter().map(|(l, x, y)| Series { label: l, x, y }).collect();
    files.push(save(
        "criterion.svg",
        line_plot(
            &format!(
                "{label}: eq. 8 holds where |1 - L T| < |1/Q| (max |Q(1 - L T)| = {:.3})",
                design.stability.max_magnitude
            ),
            "frequency (Hz)",
            "magnitude (-)",
            &series,
        ),
    )?);
    Ok(files)
}

/// The per-iteration table the examples print (eqs. 17 and 18, like the paper's figures).
pub fn table(run: &CaseRun) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let motors = run.result.records.first().map_or(0, |r| r.motor_error_percent.len());
    let _ = write!(s, "  k");
    for c in 0..motors {
        let _ = write!(s, "   cart {} %", c + 1);
    }
    let _ = writeln!(s, "   tool X %   tool Y %   est. err X, Y (µm rms)");
    for r in &run.result.records {
        let _ = write!(s, "{:>3}", r.k);
        for m in &r.motor_error_percent {
            let _ = write!(s, " {m:>10.2}");
        }
        let g = |m: &PerChannel, a: &str| m.get(a).copied().unwrap_or(f64::NAN);
        // Case 1 estimates motor angles: no tool estimate to compare with the truth.
        let um = |v: f64| {
            if v.is_finite() {
                format!("{:>6.1}", v * 1e6)
            } else {
                format!("{:>6}", "-")
            }
        };
        let _ = writeln!(
            s,
            " {:>10.2} {:>10.2}   {}, {}",
            g(&r.tool_error_percent, "x"),
            g(&r.tool_error_percent, "y"),
            um(g(&r.estimate_error_rms, "x")),
            um(g(&r.estimate_error_rms, "y"))
        );
    }
    let t3 = &run.report.table3;
    let _ = writeln!(
        s,
        "Table 3 (mean of eq. 18 over iterations 5-10): X {:.1} %, Y {:.1} %; stop: {:?}",
        t3.get("x").copied().unwrap_or(f64::NAN),
        t3.get("y").copied().unwrap_or(f64::NAN),
        run.result.stop
    );
    s
}

/// The finite-trial check of a Q/L design on the validation models over the first `samples`
/// samples: `‖Q(I − L T)‖₂` per channel (see [`ilc_learn::lifted`]; a padded zero-phase Q is
/// never a contraction, so this reports, it does not refuse). `None` for norm-optimal ILC,
/// which is monotone on its model by construction.
pub fn lifted_check(
    law: LawChoice,
    design: &Design,
    samples: usize,
) -> Result<Option<Vec<(String, ilc_learn::lifted::LiftedCheck)>>, CaseError> {
    let q = design.q_cutoff_hz.map(|c| (2, c));
    let id = &design.identified;
    let ql = match law {
        LawChoice::NormOptimal { .. } => return Ok(None),
        LawChoice::PType { gamma, delta, .. } => {
            QLearning::p_type(gamma, delta.unwrap_or(-id.models[0].shift()), q, FS)?
        }
        LawChoice::ModelInverse { gamma, .. } => QLearning::model_inverse_per_channel(&id.models, gamma, q, FS)?,
    };
    let mut out = Vec::new();
    for (i, name) in id.channels.iter().enumerate() {
        out.push((
            name.clone(),
            ilc_learn::lifted::q_learning_norm_for(&ql, i, &id.validation[i], samples)?,
        ));
    }
    Ok(Some(out))
}
