//! The paper's three cases on the flexible link (one code path for the `flexible_link` example
//! and its tests): identification by PRBS, L = 0.9 Ĝ⁻¹ with the highest Q whose eq. 8 holds on an
//! independent identification, then the iterations through the engine.

use crate::{FlexibleLinkSim, path};
use ilc_core::report::{Report, RunLabels, SignalCsvWriter, write_iterations_csv};
use ilc_core::*;
use ilc_dsp::{TransferOperator, frequency_grid};
use ilc_estimate::{AxisChannels, ComplementaryFilter, tune_cutoff};
use ilc_ident::{Experiment, prbs, record, select_model};
use ilc_learn::{Criterion, QLearning};
use std::path::Path;

/// Any failure of a case, said in words.
pub type Failure = Box<dyn std::error::Error>;

/// Identifies `input → output` (through `est`) from two independent PRBS trials at rest: the
/// design model, the validation model and the design model's cross-validated fit (%).
pub fn identify(
    robot: &mut FlexibleLinkSim,
    injection: InjectionPoint,
    input: &str,
    est: &mut dyn Estimator,
    amplitude: f64,
) -> Result<(TransferOperator, TransferOperator, f64), Failure> {
    let (ts, l, n) = (robot.chain().settings.sample_time_s, robot.chain().length(), 2000);
    let rest = Signals::new(
        ts,
        vec![Channel::new("x", "m", vec![l; n]), Channel::new("y", "m", vec![0.0; n])],
    )?;
    let layout = Signals::new(
        ts,
        vec![Channel::new(
            input,
            if input == "y" { "m" } else { "rad" },
            vec![0.0; n],
        )],
    )?;
    let excitation = |seed: u64| -> Result<Vec<f64>, Failure> {
        let mut e = vec![0.0; 50];
        e.extend(prbs(10, 3, amplitude, seed)?);
        e.truncate(n);
        Ok(e)
    };
    let (fit_exc, val_exc) = (excitation(3)?, excitation(77)?);
    let mut exp = |exc: &[f64], iteration| -> Result<Vec<f64>, Failure> {
        let e = Experiment {
            reference: &rest,
            input_layout: &layout,
            injection,
            input,
            output: input,
            excitation: exc,
            iteration,
        };
        Ok(record(robot, &e, Some(&mut *est))?)
    };
    let (y_fit, y_val) = (exp(&fit_exc, 10_000)?, exp(&val_exc, 10_002)?);
    let orders: Vec<(usize, usize)> = (1..=6).map(|k| (k, k)).collect();
    let (model, score) = select_model((&fit_exc, &y_fit), (&val_exc, &y_val), &orders, 10)?;
    let (validation, _) = select_model((&val_exc, &y_val), (&fit_exc, &y_fit), &orders, 10)?;
    Ok((model.operator()?, validation.operator()?, score))
}

/// L = 0.9 Ĝ⁻¹ with the highest Q cutoff that keeps eq. 8 below 0.95 on the validation model.
pub fn design(
    model: &TransferOperator,
    validation: &TransferOperator,
    fs: f64,
) -> Result<(QLearning, f64, f64), Failure> {
    let grid = frequency_grid(2000, fs);
    for fc in [30.0, 20.0, 15.0, 12.0, 10.0, 8.0, 6.0, 4.0, 2.0] {
        let law = QLearning::model_inverse(model, 0.9, Some((2, fc)), fs)?;
        let s = Criterion::siso(law.q(), law.l(), validation, &grid, fs).stability(0.95);
        if s.satisfied {
            return Ok((law, fc, s.max_magnitude));
        }
    }
    Err("no Q cutoff keeps eq. 8 below 0.95".into())
}

/// One case: its injection point, learning channel and estimator.
struct Case<'a> {
    name: &'a str,
    injection: InjectionPoint,
    channel: &'a str,
    estimator: Box<dyn Estimator>,
    amplitude: f64,
}

/// One case's outcome.
#[derive(Debug, Clone)]
pub struct CaseOutcome {
    /// `case1`, `case2`, `case3`.
    pub name: String,
    /// Identified design model.
    pub model: TransferOperator,
    /// Its cross-validated fit, %.
    pub fit_percent: f64,
    /// Q cutoff chosen, Hz.
    pub q_cutoff_hz: f64,
    /// eq. 8 maximum on the validation model.
    pub eq8: f64,
    /// The run.
    pub result: RunResult,
}

/// Runs the three cases with `seed`, each into `out/<case>` (report.json, CSV, checkpoint);
/// returns the complementary filter's tuned cutoff (Hz) and the outcomes.
pub fn run_cases(out: &Path, seed: u64) -> Result<(f64, Vec<CaseOutcome>), Failure> {
    let mut outcomes = Vec::new();
    let mut cutoff = f64::NAN;
    for name in CASES {
        let (c, o) = run_case(name, seed, &out.join(name), false, &mut ())?;
        cutoff = c.unwrap_or(cutoff);
        outcomes.push(o);
    }
    Ok((cutoff, outcomes))
}

/// The cases this robot runs.
pub const CASES: [&str; 3] = ["case1", "case2", "case3"];

/// Runs one case (`case1`: motor angle, `case2`: complementary-filter tip estimate, `case3`:
/// camera) with `seed` into `dir`, resuming from its checkpoint when `resume`, reporting progress
/// to `observer`. Returns the complementary filter's tuned cutoff (case 2) and the outcome.
pub fn run_case(
    name: &str,
    seed: u64,
    dir: &Path,
    resume: bool,
    observer: &mut dyn Observer,
) -> Result<(Option<f64>, CaseOutcome), Failure> {
    let base = FlexibleLinkSim::default_robot(seed);
    let (ts, l) = (base.chain().settings.sample_time_s, base.chain().length());
    let fs = 1.0 / ts;
    let r = path::default_path(l, ts);
    let theta_ref: Vec<f64> = r.get("x")?.iter().zip(r.get("y")?).map(|(x, y)| y.atan2(*x)).collect();
    let rm = Signals::new(ts, vec![Channel::new("theta_m", "rad", theta_ref)])?;
    let tip = r.select(&["y"])?;
    let mut cutoff = None;
    let mut case = match name {
        "case1" => Case {
            name: "case1",
            injection: InjectionPoint::MotorReference,
            channel: "theta_m",
            estimator: Box::new(MeasuredChannels::same_names(["theta_m"])),
            amplitude: 0.02,
        },
        "case2" => {
            // The complementary filter's cutoff, tuned on a trial of a separate robot (seed + 1000).
            let axis = vec![AxisChannels::new("y", "yc_y", "acc_y")];
            let tcmd = TrialCommand {
                iteration: 0,
                input: tip.zeros_like(),
                reference: r.clone(),
                injection: InjectionPoint::ToolReference,
            };
            let tdata = FlexibleLinkSim::default_robot(seed + 1000).run_trial(&tcmd)?;
            let candidates: Vec<f64> = (1..=40).map(|i| 0.5 * i as f64).collect();
            let truth = tdata.truth.as_ref().ok_or("truth")?;
            let (fc, _) = tune_cutoff(&axis, 2, &candidates, &tcmd, &tdata.measured, truth)?;
            cutoff = Some(fc);
            Case {
                name: "case2",
                injection: InjectionPoint::ToolReference,
                channel: "y",
                estimator: Box::new(ComplementaryFilter::new(axis, 2, fc, fs)?),
                amplitude: 0.02,
            }
        }
        "case3" => Case {
            name: "case3",
            injection: InjectionPoint::ToolReference,
            channel: "y",
            estimator: Box::new(MeasuredChannels::new([("y", "cam_y")])),
            amplitude: 0.02,
        },
        other => return Err(format!("unknown case `{other}` (the flexible link runs {CASES:?})").into()),
    };
    let mut robot = FlexibleLinkSim::default_robot(seed);
    let (model, validation, fit) = identify(
        &mut robot,
        case.injection,
        case.channel,
        case.estimator.as_mut(),
        case.amplitude,
    )?;
    let (mut law, fc, eq8) = design(&model, &validation, fs)?;
    let problem = Problem {
        reference: r.clone(),
        injection: case.injection,
        target: if case.injection == InjectionPoint::MotorReference {
            rm.clone()
        } else {
            tip.clone()
        },
        tool_reference: Some(tip.clone()),
        motor_reference: Some(rm.clone()),
    };
    let stability = Criterion::siso(law.q(), law.l(), &validation, &frequency_grid(2000, fs), fs).stability(0.95);
    // At convergence the error sits at the estimate's noise floor and fluctuates by up to 2×
    // between trials: the guard must look for growth beyond that.
    let config = EngineConfig {
        divergence_factor: Some(4.0),
        ..EngineConfig::default()
    };
    let engine = Engine::new(problem.clone(), config)?
        .with_design_check(stability, false)?
        .with_checkpoint(dir.join("checkpoint.json"))
        .resuming(resume);
    std::fs::create_dir_all(dir)?;
    let result = engine.run(
        &mut robot,
        case.estimator.as_mut(),
        &mut law,
        &mut (SignalCsvWriter::new(dir), observer),
    )?;
    let labels = RunLabels {
        robot: "flexible-link".into(),
        case: case.name.into(),
        estimator: case.estimator.name(),
        learning: law.name(),
        seed,
    };
    Report::new(labels, &problem, &result, Some(stability)).write(dir)?;
    write_iterations_csv(dir, &result.records)?;
    Ok((
        cutoff,
        CaseOutcome {
            name: case.name.into(),
            model,
            fit_percent: fit,
            q_cutoff_hz: fc,
            eq8,
            result,
        },
    ))
}
