//! The paper's three cases through the one engine: case 1 reaches the paper's motor error,
//! Table 3 has the paper's shape (the estimate helps in Y, the measurement in X), the variants
//! beyond the paper are at least as good, and a design failing eq. 8 is refused unless allowed.

use gantry_tau::cases::*;
use ilc_core::{EngineError, StopReason};
use ilc_experiment::plots::write_plots;
use ilc_experiment::{
    Controlled, EstimatorChoice, ExperimentError, ExperimentSpec, LawChoice, RunOptions, RunOutcome as CaseRun,
};
use ilc_learn::NormOptimalWeights;

fn run(spec: &ExperimentSpec) -> CaseRun {
    let dir = tempfile::tempdir().unwrap();
    let r = run_case(spec, dir.path(), RunOptions::default()).unwrap();
    assert!(dir.path().join("report.json").exists() && dir.path().join("design.json").exists());
    let names: Vec<String> = write_plots(&r, dir.path())
        .unwrap()
        .into_iter()
        .map(|(p, _)| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for f in ["error_reduction", "criterion", "bode", "error_time", "input", "xy_path"] {
        assert!(names.contains(&format!("{f}.svg")), "{names:?}");
    }
    // The estimation figure exactly where the run estimates what it has the truth of.
    let estimates_tool = r.report.iterations[0]
        .estimate_error_rms
        .values()
        .any(|v| v.is_finite());
    assert_eq!(
        names.contains(&"estimation.svg".to_owned()),
        estimates_tool,
        "{names:?}"
    );
    r
}

fn t3(r: &CaseRun, axis: &str) -> f64 {
    r.report.table3[axis]
}

/// Fig. 9: case 1 brings every cart's motor error (eq. 17) to a few per cent of its nominal
/// error within five iterations (the paper's axes span 2–12 %). The floor here is the
/// non-repeatable disturbance calibrated on eq. 9 (≈ 14 µm of cart against a nominal RMS of
/// 0.1–0.2 mm), so 20 % is the bound.
#[test]
fn case1_motor_error_is_below_20_percent_by_iteration_5_for_every_cart() {
    let r = run(&shipped(CASE1, 1));
    assert_eq!(r.result.stop, StopReason::Completed);
    for (c, m) in r.result.records[5].motor_error_percent.iter().enumerate() {
        assert!(*m <= 20.0, "cart {}: {m} %", c + 1);
    }
    // The identified cart loops are the paper's Gm: delay 5 samples, pole ≈ 0.97.
    for m in &r.design.identified.models {
        assert_eq!(m.shift(), -5);
        assert!((-m.a()[1] - 0.97).abs() < 0.01, "{:?}", m.a());
    }
}

#[test]
fn the_papers_p_type_law_converges_slowly_as_its_criterion_predicts() {
    let r = run(&paper_p_type(CASE1, 1));
    assert!(r.design.stability.satisfied && r.design.stability.max_magnitude > 0.9);
    let m = &r.result.records;
    // Monotone and slow: every cart falls every iteration, by less than |Q(1 − L T)| ≈ 0.94,
    // until the non-repeatable floor (iteration 5 on).
    for k in 1..5 {
        for c in 0..3 {
            let ratio = m[k].motor_error_percent[c] / m[k - 1].motor_error_percent[c];
            assert!(ratio < 0.95 && ratio > 0.5, "k {k} cart {c}: {ratio}");
        }
    }
}

#[test]
fn table3_has_the_papers_shape() {
    let c1 = run(&shipped(CASE1, 1));
    let c2 = run(&shipped(CASE2, 1));
    let c3 = run(&shipped(CASE3, 1));
    for (name, r) in [("case1", &c1), ("case2", &c2), ("case3", &c3)] {
        assert_eq!(r.result.stop, StopReason::Completed, "{name}");
        for a in ["x", "y"] {
            assert!(t3(r, a) < 100.0, "{name} {a}: {}", t3(r, a));
        }
    }
    // The accelerometer helps where the robot is flexible (Y), clearly.
    assert!(
        t3(&c2, "y") < 0.7 * t3(&c1, "y"),
        "case2 Y {} vs case1 Y {}",
        t3(&c2, "y"),
        t3(&c1, "y")
    );
    // Measuring the tool beats the motors in X.
    assert!(t3(&c3, "x") <= t3(&c1, "x"));
    // Case 2 learns at least as high as case 1's motor-level Q (the paper chose 30 Hz, above
    // the resonances; the automatic choice on eq. 8 here lands at 10-30 Hz by seed: README).
    assert!(c2.design.q_cutoff_hz.unwrap() >= 10.0);
}

/// Beyond the paper: the RTS smoother's structural-mode model estimates Y better than the
/// complementary filter, and norm-optimal ILC learns case 2 at least as well as the paper's
/// law. (What the RTS estimate buys in Table 3 depends on the Q the design can afford, which
/// the identification decides by seed: README.)
#[test]
fn rts_estimates_better_and_norm_optimal_learns_at_least_as_well_as_plain_case2() {
    let plain = run(&shipped(CASE2, 1));
    let rts = run(&ExperimentSpec {
        controlled: Controlled::Estimate {
            estimator: EstimatorChoice::Rts,
        },
        label: "case2-rts".into(),
        ..shipped(CASE2, 1)
    });
    let no = run(&ExperimentSpec {
        law: LawChoice::NormOptimal {
            weights: NormOptimalWeights {
                error: 1.0,
                input: 1e-4,
                change: 1e-3,
            },
        },
        label: "case2-norm-optimal".into(),
        ..shipped(CASE2, 1)
    });
    let est = |r: &CaseRun, a: &str| r.report.iterations[0].estimate_error_rms[a];
    assert!(
        est(&rts, "y") < 0.8 * est(&plain, "y"),
        "the structural mode model pays off in Y: {} vs {} m",
        est(&rts, "y"),
        est(&plain, "y")
    );
    assert!(est(&rts, "x") <= 1.05 * est(&plain, "x"));
    let total = |r: &CaseRun| t3(r, "x") + t3(r, "y");
    assert!(total(&no) <= total(&plain), "{} vs {}", total(&no), total(&plain));
    for a in ["x", "y"] {
        assert!(
            t3(&no, a) <= 1.05 * t3(&plain, a),
            "{a}: {} vs {}",
            t3(&no, a),
            t3(&plain, a)
        );
    }
}

#[test]
fn a_design_that_fails_eq8_is_refused_unless_forced() {
    // P-type with Q at 30 Hz meets the resonances with no model behind it: eq. 8 fails.
    let mut bad = ExperimentSpec {
        law: LawChoice::PType {
            gamma: 0.9,
            delta: None,
            q_cutoff_hz: Some(30.0),
        },
        label: "case2-unstable".into(),
        ..shipped(CASE2, 1)
    };
    bad.engine.iterations = 2;
    let dir = tempfile::tempdir().unwrap();
    match run_case(&bad, dir.path(), RunOptions::default()) {
        Err(ExperimentError::Engine(EngineError::UnstableDesign { max_magnitude, .. })) => {
            assert!(max_magnitude >= 0.95)
        }
        other => panic!("expected a refusal, got {:?}", other.map(|r| r.design.stability)),
    }
    assert!(!dir.path().join("report.json").exists(), "nothing ran");
    let forced = RunOptions {
        allow_failing_design: true,
        ..RunOptions::default()
    };
    let forced = run_case(&bad, dir.path(), forced).unwrap();
    assert!(!forced.design.stability.satisfied);
}

#[test]
fn gradient_ilc_learns_case2_and_a_step_beyond_eq8_is_refused() {
    let grad = |gamma: f64, q: Option<f64>| {
        let mut s = ExperimentSpec {
            law: LawChoice::Gradient { gamma, q_cutoff_hz: q },
            label: "case2-gradient".into(),
            ..shipped(CASE2, 1)
        };
        s.engine.iterations = 6;
        s
    };
    let r = run(&grad(1.0, None));
    assert_eq!(r.result.stop, StopReason::Completed);
    let e = |k: usize| r.result.records[k].total_control_error();
    assert!(e(6) < 0.5 * e(0), "gradient ILC did not learn: {} → {}", e(0), e(6));
    // A step far beyond 2/‖T̂‖² fails eq. 8 at low frequency whatever Q does.
    let dir = tempfile::tempdir().unwrap();
    match run_case(&grad(50.0, Some(10.0)), dir.path(), RunOptions::default()) {
        Err(ExperimentError::Engine(EngineError::UnstableDesign { max_magnitude, .. })) => {
            assert!(max_magnitude > 1.0, "{max_magnitude}")
        }
        other => panic!("expected a refusal, got {:?}", other.map(|r| r.design.stability)),
    }
}

#[test]
fn constrained_norm_optimal_learns_case2_inside_limits_the_free_law_leaves() {
    let weights = NormOptimalWeights {
        error: 1.0,
        input: 1e-4,
        change: 1e-3,
    };
    // 1.2 mm and 0.4 mm per sample: below what the free law asks in Y (1.8 mm, 0.7 mm).
    let (max_abs, max_step) = (0.0012, 0.0004);
    let spec = |law: LawChoice| {
        let mut s = ExperimentSpec {
            law,
            label: "case2-constrained".into(),
            ..shipped(CASE2, 1)
        };
        s.engine.iterations = 3;
        s
    };
    let peaks = |r: &CaseRun| -> Vec<(f64, f64)> {
        r.result
            .last_input
            .channels()
            .iter()
            .map(|c| {
                let mut prev = 0.0;
                c.values.iter().fold((0.0f64, 0.0f64), |(a, s), &v| {
                    let step = (v - prev).abs();
                    prev = v;
                    (a.max(v.abs()), s.max(step))
                })
            })
            .collect()
    };
    let free = run(&spec(LawChoice::NormOptimal { weights }));
    assert!(
        peaks(&free).iter().any(|&(a, s)| a > max_abs && s > max_step),
        "the limits must bind for this test: {:?}",
        peaks(&free)
    );
    // The engine refuses (never clamps) a breach of a constrained law's limits, so completing
    // is itself the check that every iteration stayed inside.
    let r = run(&spec(LawChoice::ConstrainedNormOptimal {
        weights,
        max_abs: Some(max_abs),
        max_step: Some(max_step),
    }));
    assert_eq!(r.result.stop, StopReason::Completed);
    assert!(r.result.records.iter().all(|rec| rec.limited_samples == 0));
    for (a, s) in peaks(&r) {
        assert!(a <= max_abs && s <= max_step, "|u| {a}, |Δu| {s}");
    }
    let e = |k: usize| r.result.records[k].total_control_error();
    assert!(e(3) < 0.5 * e(0), "constrained ILC did not learn: {} → {}", e(0), e(3));
    assert!(
        e(3) > free.result.records[3].total_control_error(),
        "limits that bind cost accuracy"
    );
}
