//! One 6 s trial (1500 samples, 6000 rapier steps at 1 kHz) of the 10-segment flexible link on
//! its default swing. Run: `cargo bench --bench flexible_link`.

use criterion::{Criterion, criterion_group, criterion_main};
use flexible_link::{FlexibleLinkSim, path};
use ilc::core::{InjectionPoint, Plant, TrialCommand};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut sim = FlexibleLinkSim::default_robot(1);
    let r = path::default_path(sim.chain().length(), sim.chain().settings.sample_time_s);
    let cmd = TrialCommand {
        iteration: 0,
        input: r.select(&["y"]).unwrap().zeros_like(),
        reference: r,
        injection: InjectionPoint::ToolReference,
    };
    let mut g = c.benchmark_group("flexible_link");
    g.sample_size(10);
    g.bench_function("trial_6s_10_segments", |b| {
        b.iter(|| black_box(sim.run_trial(&cmd).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
