//! ILC over EGM on real UDP (127.0.0.1): the adapter against the simulated controller around the
//! simulated Gantry-Tau, compared with the same controller model in-process; with packet loss;
//! and with a disconnect mid-trial followed by a resumed run.
//!
//! The tests share the machine's cores with real-time threads, so they run one at a time.

use gantry_tau::cases::{CASE2, Setup, shipped};
use gantry_tau::egm;
use ilc::core::*;
use ilc::egm::*;
use ilc::experiment::{
    ExperimentError as CaseError, ExperimentSpec, Plants, RunOptions, RunOutcome as CaseRun, run_on,
};
use std::path::Path;
use std::sync::Mutex;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

const ITERATIONS: usize = 4;

fn spec() -> ExperimentSpec {
    let mut spec = shipped(CASE2, 1);
    spec.engine.iterations = ITERATIONS;
    // The link's hiccups on a loaded 2-core debug build (held cycles, replies past the
    // deadline: `egm_held_cycles`, `input_disturbed_samples`) disturb a trial now and then; with
    // the default factor 2 one such trial stopped a resumed run at k = 3 in CI. These tests are
    // about the link, the resume and the learning's end point, not the divergence guard (its
    // own tests are the engine's), so the guard is set as the spec's rustdoc advises for a link
    // with hiccups.
    spec.engine.divergence_factor = 5.0;
    spec
}

fn resuming(resume: bool) -> RunOptions {
    RunOptions {
        resume,
        ..RunOptions::default()
    }
}

fn controller(setup: &Setup, plant: &EgmPlant, faults: Faults) -> ServerHandle {
    controller_of(setup, plant, faults, RobotWare::Rw7)
}

/// [`controller`] speaking `robotware`'s message set.
fn controller_of(setup: &Setup, plant: &EgmPlant, faults: Faults, robotware: RobotWare) -> ServerHandle {
    // Everything the adapter's side does between two trials (estimate, update, checkpoint, the
    // run's page) must fit in the controller's pause, or the next session's first messages are
    // lost. A debug build draws several times slower than release (`ilc report` on case 2:
    // 0.8 s against 0.28 s; the page in a run is 5 ms in release).
    egm::simulated_controller(setup, 1, plant, InjectionPoint::ToolReference, faults)
        .unwrap()
        .with_between_sessions(0.5)
        .with_robotware(robotware)
        .spawn()
        .unwrap()
}

/// The design identifies on the same controller model in-process (identification in real time
/// would take a minute).
fn over_egm(setup: &Setup, plant: &mut EgmPlant, out: &Path, resume: bool) -> Result<CaseRun, CaseError> {
    let mut design = egm::controller(setup, 11, LoopLaw::default()).unwrap();
    let robot = setup.robot().unwrap();
    run_on(
        &spec(),
        &robot,
        &setup.path,
        Plants {
            trials: plant,
            identification: Some(&mut design),
        },
        out,
        resuming(resume),
        &mut (),
    )
}

/// The true tool error of each iteration of `run`, mean of X and Y, % of k = 0.
fn true_error_per_iteration(run: &CaseRun) -> Vec<f64> {
    run.result
        .records
        .iter()
        .map(|r| mean_xy(&r.tool_error_percent))
        .collect()
}

fn mean_xy(m: &PerChannel) -> f64 {
    (m["x"] + m["y"]) / 2.0
}

#[test]
fn ilc_over_egm_robotware_7_reaches_the_in_process_error_reduction() {
    learns_over_egm(RobotWare::Rw7);
}

#[test]
fn ilc_over_egm_robotware_6_reaches_the_in_process_error_reduction() {
    learns_over_egm(RobotWare::Rw6);
}

/// Case 2 over EGM with a controller speaking `robotware`'s message set (detected by the
/// adapter) against the same controller model in-process.
fn learns_over_egm(robotware: RobotWare) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let setup = Setup::default();
    let dir = tempfile::tempdir().unwrap();
    let mut design = egm::controller(&setup, 11, LoopLaw::default()).unwrap();
    let mut local = egm::controller(&setup, 1, LoopLaw::default()).unwrap();
    let reference = run_on(
        &spec(),
        &setup.robot().unwrap(),
        &setup.path,
        Plants {
            trials: &mut local,
            identification: Some(&mut design),
        },
        &dir.path().join("local"),
        RunOptions::default(),
        &mut (),
    )
    .unwrap();

    let mut plant = egm::adapter(&setup, "127.0.0.1:0", Some("127.0.0.1:0")).unwrap();
    let srv = controller_of(&setup, &plant, Faults::default(), robotware);
    let mut over = over_egm(&setup, &mut plant, &dir.path().join("egm"), false).unwrap();
    assert_eq!(plant.robotware(), Some(robotware), "detected from the messages");
    let truth = srv.stop().unwrap();
    let filled = egm::fill_tool_error(
        &mut over.result.records,
        &reference.problem.reference,
        plant.sessions(),
        &truth,
        0.004,
    );
    assert_eq!(filled, ITERATIONS + 1, "every trial matched to its controller session");
    let local_true = true_error_per_iteration(&reference);
    let net_true = true_error_per_iteration(&over);
    println!("true tool error %: in-process {local_true:.2?}, over EGM ({robotware}) {net_true:.2?}");
    for r in &over.result.records {
        println!("k {}: {:?}", r.k, r.plant);
    }
    let (a, b) = (local_true[ITERATIONS], net_true[ITERATIONS]);
    assert!(b < 15.0, "ILC over EGM cuts the true tool error: {net_true:.2?}");
    assert!((a - b).abs() < 5.0, "in-process {a:.2} % vs over EGM {b:.2} %");
    for r in &over.result.records {
        assert_eq!(r.plant["egm_robotware"], f64::from(robotware.major()));
        assert_eq!(r.plant["egm_lost"], 0.0);
        assert!((r.plant["egm_period_p50_ms"] - 4.0).abs() < 0.1, "{:?}", r.plant);
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("egm/report.json")).unwrap()).unwrap();
    for key in [
        "egm_period_p50_ms",
        "egm_period_p99_ms",
        "egm_jitter_p99_ms",
        "egm_lost",
    ] {
        assert!(
            report["iterations"][0]["plant"][key].is_number(),
            "{key} in report.json"
        );
    }
}

#[test]
fn with_two_percent_loss_the_run_completes_and_reports_the_losses() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let setup = Setup::default();
    let dir = tempfile::tempdir().unwrap();
    let mut plant = egm::adapter(&setup, "127.0.0.1:0", Some("127.0.0.1:0")).unwrap();
    let srv = controller(
        &setup,
        &plant,
        Faults {
            loss: 0.02,
            ..Faults::default()
        },
    );
    let run = over_egm(&setup, &mut plant, dir.path(), false).unwrap();
    let truth = srv.stop().unwrap();
    assert_eq!(run.result.records.len(), ITERATIONS + 1);
    let lost: Vec<f64> = run.result.records.iter().map(|r| r.plant["egm_lost"]).collect();
    println!(
        "lost per trial {lost:?}; controller missed replies {:?}",
        truth.iter().map(|t| t.missed_replies).collect::<Vec<_>>()
    );
    // 2 % of 1500 ≈ 30 per trial; every trial lost some and said so.
    assert!(lost.iter().all(|&l| (5.0..=60.0).contains(&l)), "{lost:?}");
    let last = run.result.records.last().unwrap();
    assert!(
        mean_xy(&last.control_error_percent) < 20.0,
        "still learns: {:?}",
        last.control_error_percent
    );
}

#[test]
fn a_disconnect_mid_trial_aborts_it_and_the_run_resumes_from_the_last_finished_iteration() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let setup = Setup::default();
    let dir = tempfile::tempdir().unwrap();
    let mut plant = egm::adapter(&setup, "127.0.0.1:0", Some("127.0.0.1:0")).unwrap();
    let cut = Disconnect {
        session: 2,
        cycle: 500,
        seconds: 0.5,
    };
    let srv = controller(
        &setup,
        &plant,
        Faults {
            disconnect: Some(cut),
            ..Faults::default()
        },
    );
    match over_egm(&setup, &mut plant, dir.path(), false) {
        Err(CaseError::Engine(EngineError::Plant { k: 2, source, .. })) => {
            assert!(
                matches!(&source, PlantError::Aborted { sample: 500, reason } if reason.contains("link lost")),
                "{source}"
            )
        }
        other => panic!(
            "expected trial 2 to abort at sample 500, got {:?}",
            other.map(|r| r.result.records.len())
        ),
    }
    let saved = Checkpoint::load(&dir.path().join("checkpoint.json")).unwrap();
    assert_eq!(saved.records.len(), 2, "iterations 0 and 1 survived the abort");
    let run = over_egm(&setup, &mut plant, dir.path(), true).unwrap();
    drop(srv);
    for r in &run.result.records {
        println!(
            "k {}: control error {:.3?} %, {:?}",
            r.k, r.control_error_percent, r.plant
        );
    }
    let ks: Vec<usize> = run.result.records.iter().map(|r| r.k).collect();
    assert_eq!(ks, (0..=ITERATIONS).collect::<Vec<_>>(), "stop: {:?}", run.result.stop);
    assert_eq!(
        run.result.records[..2],
        saved.records[..],
        "the finished iterations were kept, not re-run"
    );
}

#[test]
fn joint_mode_streams_motor_references_like_the_in_process_controller() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let setup = Setup::default();
    let mut plant = egm::adapter(&setup, "127.0.0.1:0", Some("127.0.0.1:0")).unwrap();
    let srv = egm::simulated_controller(&setup, 1, &plant, InjectionPoint::MotorReference, Faults::default())
        .unwrap()
        .with_between_sessions(0.05)
        .spawn()
        .unwrap();
    let rm = setup.sim(1).unwrap().motor_reference(&setup.path).unwrap();
    let n = rm.len();
    // A learned-looking input: 0.05 rad (0.25 mm of cart) bumps on every motor.
    let mut input = rm.zeros_like();
    for c in 0..3 {
        for (i, u) in input.values_mut(c).iter_mut().enumerate() {
            *u = 0.05 * (i as f64 * 0.01 + c as f64).sin();
        }
    }
    let cmd = TrialCommand {
        iteration: 0,
        reference: setup.path.clone(),
        input,
        injection: InjectionPoint::MotorReference,
    };
    let data = plant.run_trial(&cmd).unwrap();
    let truth = srv.stop().unwrap();
    let session = truth.iter().find(|t| t.completed).unwrap();
    let mut local = egm::controller(&setup, 1, LoopLaw::default()).unwrap();
    let expected = local
        .run_trial(&TrialCommand {
            iteration: session.session,
            ..cmd
        })
        .unwrap();
    assert_eq!(data.measured.len(), n);
    for m in gantry_tau::MOTOR_CHANNELS {
        let (a, b) = (data.measured.get(m).unwrap(), expected.measured.get(m).unwrap());
        let d = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        // Held cycles (a descheduled thread) move the motors a little; otherwise the same.
        assert!(
            d < 0.02,
            "{m}: {d} rad apart ({} cycles without a reply)",
            session.missed_replies
        );
    }
}
