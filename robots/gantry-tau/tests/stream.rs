//! Played sample by sample (each sample checked on its own), the simulated Gantry-Tau gives the
//! batch trial's samples (the whole path checked first), for both injection points.

use gantry_tau::{GantryTauSim, MOTOR_CHANNELS, path};
use ilc_core::*;

fn command(injection: InjectionPoint) -> TrialCommand {
    let r = path::default_path();
    let n = r.len();
    let bump = |amp: f64| -> Vec<f64> { (0..n).map(|i| amp * (i as f64 * 0.02).sin()).collect() };
    let input = match injection {
        InjectionPoint::ToolReference => Signals::new(
            r.sample_time_s(),
            vec![Channel::new("x", "m", bump(2e-4)), Channel::new("y", "m", bump(-1e-4))],
        ),
        InjectionPoint::MotorReference => Signals::new(
            r.sample_time_s(),
            MOTOR_CHANNELS
                .iter()
                .map(|c| Channel::new(*c, "rad", bump(0.02)))
                .collect(),
        ),
    }
    .unwrap();
    TrialCommand {
        iteration: 3,
        reference: r,
        input,
        injection,
    }
}

fn streamed(sim: &mut GantryTauSim, cmd: &TrialCommand) -> TrialData {
    let rm = sim.motor_reference(&cmd.reference).unwrap();
    let play = cmd.play(Some(&rm)).unwrap();
    let start = match cmd.injection {
        InjectionPoint::ToolReference => cmd.reference.slice(0..1).unwrap(),
        InjectionPoint::MotorReference => rm.slice(0..1).unwrap(),
    };
    let start: Vec<f64> = start.channels().iter().map(|c| c.values[0]).collect();
    let names: Vec<String> = sim
        .play_channels(cmd.injection)
        .unwrap()
        .into_iter()
        .map(|c| c.name)
        .collect();
    sim.begin(cmd.iteration, cmd.injection, &start, play.len()).unwrap();
    let columns: Vec<&[f64]> = names.iter().map(|n| play.get(n).unwrap()).collect();
    for i in 0..play.len() {
        let sample: Vec<f64> = columns.iter().map(|c| c[i]).collect();
        let row = sim.step(&sample).unwrap();
        assert_eq!(row.len(), sim.describe().measured.len());
    }
    sim.finish().unwrap()
}

fn assert_same_bits(a: &Signals, b: &Signals) {
    assert_eq!(a.names().collect::<Vec<_>>(), b.names().collect::<Vec<_>>());
    for (ca, cb) in a.channels().iter().zip(b.channels()) {
        for (i, (x, y)) in ca.values.iter().zip(&cb.values).enumerate() {
            assert!(
                x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()),
                "{} sample {i}: batch {x} streamed {y}",
                ca.name
            );
        }
    }
}

/// The shipped robot without its controller's feedforward: what a streamed trial plays (the
/// whole reference comes in through the external interface, there is no planned path).
fn without_feedforward(seed: u64) -> GantryTauSim {
    let mut cfg = gantry_tau::GantryTauConfig::default_config();
    assert!(
        cfg.servo.feedforward_pole.is_some(),
        "the shipped robot feeds its plan forward"
    );
    cfg.servo.feedforward_pole = None;
    GantryTauSim::new(cfg, seed).unwrap()
}

#[test]
fn streaming_equals_the_batch_trial_bit_for_bit() {
    for injection in [InjectionPoint::ToolReference, InjectionPoint::MotorReference] {
        let cmd = command(injection);
        let batch = without_feedforward(7).run_trial(&cmd).unwrap();
        // Streamed into the shipped robot: no plan reaches its feedforward.
        let stream = streamed(&mut GantryTauSim::default_robot(7), &cmd);
        assert_same_bits(&batch.measured, &stream.measured);
        assert_same_bits(batch.truth.as_ref().unwrap(), stream.truth.as_ref().unwrap());
    }
}

#[test]
fn a_streamed_sample_outside_the_stroke_aborts_that_sample() {
    let mut sim = GantryTauSim::default_robot(1);
    let r = path::default_path();
    let start: Vec<f64> = r.channels().iter().map(|c| c.values[0]).collect();
    sim.begin(0, InjectionPoint::ToolReference, &start, 10).unwrap();
    sim.step(&start).unwrap();
    let far = [start[0] + 5.0, start[1], start[2]];
    match sim.step(&far) {
        Err(PlantError::Aborted { sample: 1, reason }) => {
            assert!(reason.contains("unreachable") || reason.contains("stroke"), "{reason}")
        }
        other => panic!("expected an abort at sample 1, got {other:?}"),
    }
    // The aborted trial is over: stepping again is an error, not a panic, and what was played
    // before the abort is still there.
    assert!(sim.step(&start).is_err());
    assert_eq!(sim.finish().unwrap().measured.len(), 1);
    let nan = [f64::NAN, start[1], start[2]];
    sim.begin(0, InjectionPoint::ToolReference, &start, 10).unwrap();
    assert!(matches!(sim.step(&nan), Err(PlantError::Aborted { sample: 0, .. })));
}
