//! ILC over EGM on real UDP (127.0.0.1) against the simulated controller around the simulated
//! Gantry-Tau, compared with the same controller model in-process.
//!
//! The tests share the machine's cores with real-time threads, so they run one at a time.

use gantry_tau::cases::{Case, CaseRun, CaseSpec, Setup, run_case_on};
use gantry_tau::egm;
use ilc::core::*;
use ilc::egm::*;
use std::path::Path;
use std::sync::Mutex;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

const ITERATIONS: usize = 4;

fn spec(seed: u64) -> CaseSpec {
    CaseSpec {
        iterations: ITERATIONS,
        ..CaseSpec::shipped(Case::Case2, seed)
    }
}

fn server(setup: &Setup, plant: &EgmPlant, seed: u64, faults: Faults) -> ServerHandle {
    let model = egm::controller(setup, seed, LoopLaw::default()).unwrap();
    let mut cfg = ServerConfig::new(
        plant.local_addr().unwrap(),
        InjectionPoint::ToolReference,
        egm::start(setup, InjectionPoint::ToolReference).unwrap(),
        setup.path.len(),
    );
    cfg.sensor_stream = plant.sensor_addr();
    cfg.faults = faults;
    cfg.seed = seed;
    cfg.between_sessions_s = 0.2;
    SimController::new(model, cfg).unwrap().spawn().unwrap()
}

fn over_egm(
    setup: &Setup,
    plant: &mut EgmPlant,
    out: &Path,
    resume: bool,
) -> Result<CaseRun, gantry_tau::cases::CaseError> {
    // The design identifies on the same controller model in-process (the network adds nothing
    // the model lacks, and identification in real time would take a minute).
    let mut design = egm::controller(setup, 11, LoopLaw::default()).unwrap();
    run_case_on(&spec(1), setup, plant, Some(&mut design), "egm", out, resume, &mut ())
}

fn control_error(run: &RunResult) -> Vec<f64> {
    run.records
        .iter()
        .map(|r| (r.control_error_percent["x"] + r.control_error_percent["y"]) / 2.0)
        .collect()
}

fn true_error(run: &CaseRun, plant: &EgmPlant, truth: &[TrialTruth]) -> Vec<f64> {
    let r = &run.problem.reference;
    let norms: Vec<[f64; 2]> = run
        .result
        .records
        .iter()
        .map(|rec| {
            let start = plant.sessions().iter().rev().find(|(k, _)| *k == rec.k).unwrap().1;
            let t = truth
                .iter()
                .find(|t| (t.start_time_s - start).abs() < 0.02)
                .expect("a session for every trial");
            let z = t.data.truth.as_ref().unwrap();
            std::array::from_fn(|a| {
                let name = ["x", "y"][a];
                let e: Vec<f64> = r
                    .get(name)
                    .unwrap()
                    .iter()
                    .zip(z.get(name).unwrap())
                    .map(|(p, q)| p - q)
                    .collect();
                norm2(&e)
            })
        })
        .collect();
    norms
        .iter()
        .map(|n| 50.0 * (n[0] / norms[0][0] + n[1] / norms[0][1]))
        .collect()
}

#[test]
fn ilc_over_egm_reaches_the_in_process_error_reduction() {
    let _serial = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let setup = Setup::default();
    let dir = tempfile::tempdir().unwrap();
    let mut design = egm::controller(&setup, 11, LoopLaw::default()).unwrap();
    let mut local = egm::controller(&setup, 1, LoopLaw::default()).unwrap();
    let reference = run_case_on(
        &spec(1),
        &setup,
        &mut local,
        Some(&mut design),
        "model",
        &dir.path().join("local"),
        false,
        &mut (),
    )
    .unwrap();

    let mut plant = egm::adapter(&setup, "127.0.0.1:0", Some("127.0.0.1:0")).unwrap();
    let srv = server(&setup, &plant, 1, Faults::default());
    let over = over_egm(&setup, &mut plant, &dir.path().join("egm"), false).unwrap();
    let truth = srv.stop().unwrap();
    let (a, b) = (control_error(&reference.result), control_error(&over.result));
    let (ta, tb) = (
        reference
            .report
            .iterations
            .iter()
            .map(|r| (r.tool_error_percent["x"] + r.tool_error_percent["y"]) / 2.0)
            .collect::<Vec<_>>(),
        true_error(&over, &plant, &truth),
    );
    println!("estimate error %: in-process {a:.2?}, over EGM {b:.2?}");
    println!("true tool error %: in-process {ta:.2?}, over EGM {tb:.2?}");
    for r in &over.result.records {
        println!("k {}: {:?}", r.k, r.plant);
    }
    println!(
        "controller: missed replies per session {:?}",
        truth.iter().map(|t| t.missed_replies).collect::<Vec<_>>()
    );
    let last = ITERATIONS;
    assert!(tb[last] < 40.0, "ILC over EGM must cut the true error: {tb:.2?}");
    assert!(
        (ta[last] - tb[last]).abs() < 5.0,
        "in-process {:.2} % vs over EGM {:.2} %",
        ta[last],
        tb[last]
    );
    assert!((a[last] - b[last]).abs() < 5.0);
    for r in &over.result.records {
        assert_eq!(r.plant["egm_lost"], 0.0);
        assert!(
            r.plant["egm_period_p50_ms"] > 3.9 && r.plant["egm_period_p50_ms"] < 4.1,
            "{:?}",
            r.plant
        );
        assert!(r.plant.contains_key("egm_jitter_p99_ms"));
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("egm/report.json")).unwrap()).unwrap();
    assert!(
        report["iterations"][0]["plant"]["egm_period_p99_ms"].is_number(),
        "jitter in report.json"
    );
}
