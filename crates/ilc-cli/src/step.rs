//! `ilc step`: the file workflow, one trial at a time, all state in one folder.

use crate::experiment;
use gantry_tau::cases;
use ilc_core::file_plant::FilePlant;
use ilc_core::report::{Report, RunLabels, SignalCsvWriter, write_iterations_csv};
use ilc_core::{Checkpoint, Engine, EngineConfig, EngineError, Plant, PlantError};
use std::path::Path;
use std::process::ExitCode;

type Failure = Box<dyn std::error::Error>;

/// FNV-1a of a file's bytes: recognises a log handed in twice.
fn fingerprint(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Runs one step (module docs); errors name the file and what is wrong.
pub fn step(file: &Path, state: &Path, trial: Option<&Path>, init: bool, force: bool) -> Result<ExitCode, Failure> {
    let loaded = experiment::load(file)?;
    let spec = cases::CaseSpec {
        force,
        ..loaded.spec.clone()
    };
    let model = loaded.model.clone().ok_or_else(|| {
        format!(
            "{}: law.model: required by `ilc step` (it runs no identification trials)",
            file.display()
        )
    })?;
    if spec.estimator == cases::EstimatorChoice::Complementary && spec.complementary_cutoff_hz.is_none() {
        return Err(format!(
            "{}: complementary_cutoff_hz: required by `ilc step` (no truth to tune it on)",
            file.display()
        )
        .into());
    }
    let robot = loaded.setup.robot(spec.seed)?;
    let problem = cases::problem(spec.case, &loaded.setup.path, &robot)?;
    let channels = problem.target.channels().len();
    let ((mut law, _, _), stability) = cases::design_on_models(
        spec.law,
        spec.case,
        vec![model; channels],
        problem.reference.len(),
        spec.threshold,
    )?;
    let mut estimator = cases::build_estimator(&spec, &loaded.setup)?;

    let checkpoint = state.join("checkpoint.json");
    let started = checkpoint.exists() || state.join("command_0.csv").exists();
    if init {
        if started && !force {
            return Err(format!("{} already holds a run: --force starts over", state.display()).into());
        }
        if state.exists() && force {
            std::fs::remove_dir_all(state).map_err(|e| format!("{}: {e}", state.display()))?;
        }
    } else if !started {
        return Err(format!(
            "{}: no run here: `ilc step --init` writes the first command",
            state.display()
        )
        .into());
    }
    let next_k = if checkpoint.exists() {
        Checkpoint::load(&checkpoint)?.next_k
    } else {
        0
    };

    let check_robot = robot.clone();
    let info = robot.describe();
    let mut plant = FilePlant::new(state, info.clone())
        .with_check(Box::new(move |cmd| check_robot.check_command(cmd).map(|_| ())))
        .with_missing_allowed("gauge_x")
        .with_missing_allowed("gauge_y");
    if let Some(rm) = &problem.motor_reference {
        plant = plant.with_motor_reference(rm.clone());
    }
    let logs = state.join("logs");
    let mut bytes = Vec::new();
    if let Some(log) = trial {
        bytes = std::fs::read(log).map_err(|e| format!("{}: {e}", log.display()))?;
        let fp = fingerprint(&bytes);
        if let Ok(entries) = std::fs::read_dir(&logs) {
            for e in entries.flatten() {
                if std::fs::read(e.path()).is_ok_and(|b| fingerprint(&b) == fp) {
                    return Err(format!(
                        "{}: this log was already used ({}): a repeated log",
                        log.display(),
                        e.path().display()
                    )
                    .into());
                }
            }
        }
        plant.provide_log(next_k, log);
    }

    let config = EngineConfig {
        iterations: spec.iterations,
        ..EngineConfig::default()
    };
    let engine = Engine::new(problem.clone(), config)?
        .with_design_check(stability, spec.force)
        .map_err(|e| format!("{}: law: {e}", file.display()))?
        .with_checkpoint(&checkpoint)
        .resuming(checkpoint.exists());
    let outcome = engine.run(
        &mut plant,
        estimator.as_mut(),
        law.as_mut(),
        &mut SignalCsvWriter::new(state),
    );
    let next_command = match outcome {
        Err(EngineError::Plant {
            source: PlantError::AwaitingLog { command, .. },
            ..
        }) => Some(command),
        Ok(_) => None,
        Err(e) => return Err(e.into()),
    };
    if trial.is_some() {
        let kept = logs.join(format!("log_{next_k}.csv"));
        std::fs::create_dir_all(&logs).map_err(|e| format!("{}: {e}", logs.display()))?;
        std::fs::write(&kept, &bytes).map_err(|e| format!("{}: {e}", kept.display()))?;
    }
    if checkpoint.exists() {
        let result = Checkpoint::load(&checkpoint)?.result();
        let labels = RunLabels {
            robot: info.name.clone(),
            case: spec.label.clone(),
            estimator: estimator.name(),
            learning: law.name(),
            seed: spec.seed,
        };
        Report::new(labels, &problem, &result, Some(stability)).write(state)?;
        write_iterations_csv(state, &result.records)?;
        if let Some(r) = result.records.last() {
            let g = |a: &str| r.tool_error_percent.get(a).copied().unwrap_or(f64::NAN);
            println!(
                "iteration {} recorded: tool X {:.2} %, Y {:.2} % of iteration 0",
                r.k,
                g("x"),
                g("y")
            );
        }
    }
    match next_command {
        Some(c) => println!("next: play {} and log it", c.display()),
        None => println!("the run is complete: {}", state.join("report.json").display()),
    }
    Ok(ExitCode::SUCCESS)
}
