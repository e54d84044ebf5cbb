//! One engine iteration on the paper's case-1 loops: a 1500-sample trial of three simulated
//! motor loops, the estimate, the error, the records and a Q(u + Lε) update.
//! Run: `cargo bench --bench engine`.

use criterion::{Criterion, criterion_group, criterion_main};
use ilc::core::*;
use ilc::dsp::TransferOperator;
use ilc::learn::QLearning;

fn bench_engine(c: &mut Criterion) {
    let ts = 0.004;
    let n = 1500;
    let layout = ["m1", "m2", "m3"];
    let channels = layout
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let v = (0..n)
                .map(|i| (1.0 + k as f64) * (std::f64::consts::PI * i as f64 / (n - 1) as f64).sin().powi(2))
                .collect();
            Channel::new(*name, "rad", v)
        })
        .collect();
    let r = Signals::new(ts, channels).unwrap();
    let mut problem = Problem::tracking(r.clone(), InjectionPoint::MotorReference);
    problem.motor_reference = Some(r);
    let ops = [0.965, 0.97, 0.975]
        .iter()
        .map(|p| TransferOperator::new(&[1.0 - p], &[1.0, -p], -5).unwrap())
        .collect();
    let specs = layout.iter().map(|n| ChannelSpec::new(*n, "rad")).collect();
    let mut plant = LtiPlant::new(ops, specs, ts, 1e-5, 1);
    let mut est = MeasuredChannels::same_names(layout);
    let mut law = QLearning::p_type(0.9, 5, Some((2, 10.0)), 250.0).unwrap();
    let engine = Engine::new(
        problem,
        EngineConfig {
            iterations: 0,
            ..EngineConfig::default()
        },
    )
    .unwrap();
    c.bench_function("engine_one_iteration_3ch_1500", |b| {
        b.iter(|| engine.run(&mut plant, &mut est, &mut law, &mut ()).unwrap())
    });
    let engine10 = Engine::new(engine.problem().clone(), EngineConfig::default()).unwrap();
    c.bench_function("engine_11_trials_3ch_1500", |b| {
        b.iter(|| engine10.run(&mut plant, &mut est, &mut law, &mut ()).unwrap())
    });
}

criterion_group!(benches, bench_engine);
criterion_main!(benches);
