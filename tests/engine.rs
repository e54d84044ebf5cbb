//! The iteration engine: learning drives the error down on a mismatched plant, the divergence
//! guard stops an unstable law and keeps the best input, input limits hold, and a run resumed
//! from its checkpoint ends exactly where an uninterrupted run ends.

use ilc::core::*;
use ilc::dsp::TransferOperator;
use ilc::learn::QLearning;

const TS: f64 = 0.004;
const N: usize = 1500;

/// Three smooth motor references (rad): go-and-return moves of different sizes.
fn references() -> Signals {
    let ch = |name: &str, amp: f64, phase: f64| {
        let v = (0..N)
            .map(|i| {
                let s = (std::f64::consts::PI * i as f64 / (N - 1) as f64).sin();
                amp * s * s * (1.0 + 0.3 * (phase + 6.0 * i as f64 * TS).sin())
            })
            .collect();
        Channel::new(name, "rad", v)
    };
    Signals::new(TS, vec![ch("m1", 3.2, 0.0), ch("m2", 3.0, 1.0), ch("m3", 7.6, 2.0)]).unwrap()
}

/// The "true" cart loops differ from the design model Gm (poles 0.965, 0.970, 0.975).
fn true_plant(noise: f64, seed: u64) -> LtiPlant {
    let ops = [0.965, 0.970, 0.975]
        .iter()
        .map(|p| TransferOperator::new(&[1.0 - p], &[1.0, -p], -5).unwrap())
        .collect();
    let layout = ["m1", "m2", "m3"].iter().map(|n| ChannelSpec::new(*n, "rad")).collect();
    LtiPlant::new(ops, layout, TS, noise, seed)
}

fn problem() -> Problem {
    let r = references();
    let mut p = Problem::tracking(r.clone(), InjectionPoint::MotorReference);
    p.motor_reference = Some(r);
    p
}

fn estimator() -> MeasuredChannels {
    MeasuredChannels::same_names(["m1", "m2", "m3"])
}

fn paper_law() -> QLearning {
    QLearning::p_type(0.9, 5, Some((2, 10.0)), 1.0 / TS).unwrap()
}

#[test]
fn p_type_ilc_with_q_drives_eq17_error_below_5_percent() {
    let engine = Engine::new(problem(), EngineConfig::default()).unwrap();
    let r = engine
        .run(&mut true_plant(1e-5, 7), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    assert_eq!(r.stop, StopReason::Completed);
    assert_eq!(r.records.len(), 11);
    let last = &r.records[10];
    assert_eq!(last.motor_error_percent.len(), 3);
    for (i, pct) in last.motor_error_percent.iter().enumerate() {
        assert!(*pct < 5.0, "motor {} error {pct}% after 10 iterations", i + 1);
    }
    // eq. 17 at iteration 0 is 100 % by definition.
    assert!(
        r.records[0]
            .motor_error_percent
            .iter()
            .all(|p| (*p - 100.0).abs() < 1e-12)
    );
    // The truth exists for this plant, so the estimate error (measurement noise) is reported.
    assert!(r.records[3].estimate_error_rms["m1"] > 0.0);
}

#[test]
fn divergence_guard_stops_an_unstable_law_and_keeps_the_best_input() {
    let unstable = &mut QLearning::p_type(2.5, 5, None, 1.0 / TS).unwrap();
    let cfg = EngineConfig {
        iterations: 30,
        ..EngineConfig::default()
    };
    let engine = Engine::new(problem(), cfg).unwrap();
    let r = engine
        .run(&mut true_plant(0.0, 1), &mut estimator(), unstable, &mut ())
        .unwrap();
    assert_eq!(r.stop, StopReason::Diverged);
    assert!(r.records.len() < 31, "stopped early at {}", r.records.len());
    let totals: Vec<f64> = r.records.iter().map(|x| x.total_control_error()).collect();
    let best = totals.iter().cloned().fold(f64::INFINITY, f64::min);
    assert_eq!(totals[r.best_k], best);
    assert!(*totals.last().unwrap() > 2.0 * best);
    // The best input is the one that ran at best_k: u_0 = 0 if nothing ever improved.
    if r.best_k == 0 {
        assert!(
            r.best_input
                .channels()
                .iter()
                .all(|c| c.values.iter().all(|v| *v == 0.0))
        );
    }
}

#[test]
fn input_limits_clamp_amplitude_and_rate() {
    let cfg = EngineConfig {
        iterations: 4,
        limits: InputLimits {
            max_abs: Some(0.05),
            max_step: Some(0.001),
            action: LimitAction::Clamp,
        },
        ..EngineConfig::default()
    };
    let engine = Engine::new(problem(), cfg).unwrap();
    let r = engine
        .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    let u = &r.last_input;
    for c in u.channels() {
        let mut prev = 0.0;
        for v in &c.values {
            assert!(v.abs() <= 0.05 + 1e-15);
            assert!((v - prev).abs() <= 0.001 + 1e-15);
            prev = *v;
        }
    }
    assert!(r.records[1].limited_samples > 0, "the limits had to act");
}

#[test]
fn input_limit_refusal_names_channel_and_sample() {
    let cfg = EngineConfig {
        iterations: 4,
        limits: InputLimits {
            max_abs: Some(0.01),
            max_step: None,
            action: LimitAction::Refuse,
        },
        ..EngineConfig::default()
    };
    let engine = Engine::new(problem(), cfg).unwrap();
    let err = engine
        .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap_err();
    match &err {
        EngineError::InputLimit {
            k, channel, limit_name, ..
        } => {
            assert_eq!((*k, *limit_name), (0, "max_abs"));
            assert!(channel.starts_with('m'));
        }
        other => panic!("expected an input-limit error, got {other}"),
    }
    assert!(err.to_string().contains("max_abs"));
}

/// Stops the run by failing at a chosen iteration, as a crash would.
struct CrashAt(usize);
impl Observer for CrashAt {
    fn on_iteration(&mut self, v: &IterationView<'_>) -> Result<(), ObserverError> {
        if v.record.k == self.0 {
            Err("simulated crash".into())
        } else {
            Ok(())
        }
    }
}

#[test]
fn resume_from_checkpoint_equals_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let whole = Engine::new(problem(), EngineConfig::default()).unwrap();
    let reference = whole
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();

    let ckpt = dir.path().join("checkpoint.json");
    let first = Engine::new(problem(), EngineConfig::default())
        .unwrap()
        .with_checkpoint(&ckpt);
    let err = first
        .run(
            &mut true_plant(2e-4, 42),
            &mut estimator(),
            &mut paper_law(),
            &mut CrashAt(6),
        )
        .unwrap_err();
    assert!(matches!(err, EngineError::Observer(_)));
    let saved = Checkpoint::load(&ckpt).unwrap();
    assert_eq!(saved.next_k, 6, "iterations 0..=5 survived the crash");

    // Fresh plant, estimator and law objects: nothing carried over in memory.
    let resumed = Engine::new(problem(), EngineConfig::default())
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    assert_eq!(resumed, reference, "bit-for-bit the same records and inputs");

    // Resuming a finished run returns its result without running trials.
    let again = Engine::new(problem(), EngineConfig::default())
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    assert_eq!(again, reference);
}

/// Issue 28.3: `--resume` with a larger `iterations` used to return the completed run as it
/// was ("completed", nothing run). It goes on, to the records of a run asked for more from the
/// start, bit for bit; a checkpoint that cannot go on is refused naming `iterations`.
#[test]
fn a_resume_with_more_iterations_continues_the_completed_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = |iterations| EngineConfig {
        iterations,
        ..EngineConfig::default()
    };
    let reference = Engine::new(problem(), cfg(6))
        .unwrap()
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    let ckpt = dir.path().join("checkpoint.json");
    let short = Engine::new(problem(), cfg(3))
        .unwrap()
        .with_checkpoint(&ckpt)
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    assert_eq!((short.records.len(), short.stop), (4, StopReason::Completed));
    let grown = Engine::new(problem(), cfg(6))
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    assert_eq!(grown.records.len(), 7);
    assert_eq!(grown, reference, "bit for bit the run of 6 iterations");
    // Asking for fewer than were run re-reports the run as it is.
    let again = Engine::new(problem(), cfg(2))
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    assert_eq!(again, reference);

    // A checkpoint without the next input (an earlier version's) is refused, not re-reported.
    let mut c = Checkpoint::load(&ckpt).unwrap();
    c.continuation = None;
    c.save(&ckpt).unwrap();
    let err = Engine::new(problem(), cfg(9))
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(2e-4, 42), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("iterations") && text.contains("k = 6") && text.contains("no next input"),
        "{text}"
    );
    // A next input the limits refused is said when more iterations are asked.
    let refused = EngineConfig {
        limits: InputLimits {
            max_abs: Some(1e-9),
            action: LimitAction::Refuse,
            ..InputLimits::default()
        },
        ..cfg(0)
    };
    let ck2 = dir.path().join("c2.json");
    Engine::new(problem(), refused.clone())
        .unwrap()
        .with_checkpoint(&ck2)
        .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    let err = Engine::new(
        problem(),
        EngineConfig {
            iterations: 1,
            ..refused
        },
    )
    .unwrap()
    .with_checkpoint(&ck2)
    .resuming(true)
    .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
    .unwrap_err();
    assert!(err.to_string().contains("next input was refused"), "{err}");
}

/// The true plant with its truth: the measured motor angles, one sample NaN at iteration 0.
struct NanTruthAtZero(LtiPlant);
impl Plant for NanTruthAtZero {
    fn describe(&self) -> PlantInfo {
        let mut info = self.0.describe();
        info.truth = info.measured.clone();
        info
    }
    fn run_trial(&mut self, cmd: &TrialCommand) -> Result<TrialData, PlantError> {
        let mut t = self.0.run_trial(cmd)?;
        let mut truth = t.measured.clone();
        if cmd.iteration == 0 {
            truth.values_mut(0)[3] = f64::NAN;
        }
        t.truth = Some(truth);
        Ok(t)
    }
}

/// Issue 28.7: one NaN in the truth at k = 0 made every later tool error read 100 %. A
/// percentage of a baseline that is not a number is NaN (shown as missing), and so is Table 3.
#[test]
fn a_nan_baseline_gives_missing_percentages_not_100() {
    let mut p = problem();
    p.tool_reference = Some(references());
    let cfg = EngineConfig {
        iterations: 6,
        ..EngineConfig::default()
    };
    let r = Engine::new(p, cfg)
        .unwrap()
        .run(
            &mut NanTruthAtZero(true_plant(0.0, 1)),
            &mut estimator(),
            &mut paper_law(),
            &mut (),
        )
        .unwrap();
    assert!(r.records[0].tool_error_norm["m1"].is_nan());
    for rec in &r.records {
        assert!(
            rec.tool_error_percent["m1"].is_nan(),
            "k = {}: {}",
            rec.k,
            rec.tool_error_percent["m1"]
        );
        // The channels with a finite baseline keep their numbers.
        let m2 = rec.tool_error_percent["m2"];
        assert!(m2.is_finite() && m2 <= 100.0 + 1e-9, "{m2}");
    }
    assert!(r.records[6].tool_error_percent["m2"] < 50.0);
    let t3 = ilc::core::report::table3(&r.records);
    assert!(t3["m1"].is_nan() && t3["m2"].is_finite(), "{t3:?}");
}

#[test]
fn a_checkpoint_of_another_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("c.json");
    let cfg = EngineConfig {
        iterations: 2,
        ..EngineConfig::default()
    };
    Engine::new(problem(), cfg.clone())
        .unwrap()
        .with_checkpoint(&ckpt)
        .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap();
    let other_law = &mut QLearning::p_type(0.5, 5, Some((2, 10.0)), 1.0 / TS).unwrap();
    let err = Engine::new(problem(), cfg.clone())
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(0.0, 1), &mut estimator(), other_law, &mut ())
        .unwrap_err();
    assert!(err.to_string().contains("different run"), "{err}");
    // A missing or corrupt checkpoint is an error naming the file, not a panic.
    std::fs::write(&ckpt, "{ not json").unwrap();
    let err = Engine::new(problem(), cfg)
        .unwrap()
        .with_checkpoint(&ckpt)
        .resuming(true)
        .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap_err();
    assert!(
        err.to_string().contains("c.json") && err.to_string().contains("corrupt"),
        "{err}"
    );
}

#[test]
fn same_seed_same_run_different_seed_different_noise() {
    let run = |seed| {
        Engine::new(
            problem(),
            EngineConfig {
                iterations: 3,
                ..EngineConfig::default()
            },
        )
        .unwrap()
        .run(&mut true_plant(1e-4, seed), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap()
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5).records, run(6).records);
}

#[test]
fn engine_refuses_malformed_problems_and_settings() {
    let mut p = problem();
    p.target.values_mut(1)[17] = f64::NAN;
    let err = Engine::new(p, EngineConfig::default()).unwrap_err();
    assert!(
        err.to_string().contains("m2") && err.to_string().contains("17"),
        "{err}"
    );

    let mut p = problem();
    p.motor_reference = Some(Signals::zeros(TS, &[("m1", "rad")], N - 1).unwrap());
    assert!(Engine::new(p, EngineConfig::default()).is_err());

    let cfg = EngineConfig {
        divergence_factor: Some(0.5),
        ..EngineConfig::default()
    };
    let err = Engine::new(problem(), cfg).unwrap_err();
    assert!(err.to_string().contains("divergence_factor"), "{err}");

    // The plant samples at 4 ms; a 1 ms reference is refused before any trial.
    let fast = Signals::zeros(0.001, &[("m1", "rad"), ("m2", "rad"), ("m3", "rad")], N).unwrap();
    let engine = Engine::new(
        Problem::tracking(fast, InjectionPoint::MotorReference),
        EngineConfig::default(),
    )
    .unwrap();
    let err = engine
        .run(&mut true_plant(0.0, 1), &mut estimator(), &mut paper_law(), &mut ())
        .unwrap_err();
    assert!(err.to_string().contains("0.001"), "{err}");
}

#[test]
fn an_estimate_without_the_target_channels_is_an_error() {
    let engine = Engine::new(problem(), EngineConfig::default()).unwrap();
    let mut wrong = MeasuredChannels::new([("m1", "m1"), ("m2", "m2"), ("x", "m3")]);
    let err = engine
        .run(&mut true_plant(0.0, 1), &mut wrong, &mut paper_law(), &mut ())
        .unwrap_err();
    assert!(err.to_string().contains("m3"), "{err}");
}
