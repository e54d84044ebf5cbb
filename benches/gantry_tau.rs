//! One simulated Gantry-Tau trial on the default path (1500 samples = 6 s at 250 Hz): IK,
//! servo loops, true FK, three structural modes, all sensors and the kinematic estimate.
//! Run: `cargo bench --bench gantry_tau`.

use criterion::{Criterion, criterion_group, criterion_main};
use gantry_tau::{GantryTauSim, path};
use ilc::core::{InjectionPoint, Plant, Signals, TrialCommand};

fn bench_trial(c: &mut Criterion) {
    let r = path::default_path();
    let cmd = TrialCommand {
        iteration: 0,
        input: Signals::zeros(0.004, &[("x", "m"), ("y", "m")], r.len()).unwrap(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    };
    let mut sim = GantryTauSim::default_robot(1);
    c.bench_function("gantry_tau_trial_1500", |b| b.iter(|| sim.run_trial(&cmd).unwrap()));
}

criterion_group!(benches, bench_trial);
criterion_main!(benches);
