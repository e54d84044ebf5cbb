//! Norm-optimal ILC, lifted over N = 1500 and 3000 samples: the one-time cost (lifted model,
//! `TᵀT`, Cholesky) and the Cholesky alone (compare with LAPACK's `cho_factor` timed by
//! `benches/peers.py`) and one O(N²) update; by Riccati over N = 1.5·10³ … 1.5·10⁶ on three
//! distinct case-1 motor models (eq. 20 with poles 0.965, 0.97, 0.975): the design sweep and
//! one update; and the whole paper case 2 on the simulated Gantry-Tau (PRBS identification,
//! design, 11 trials with estimation and learning); constrained norm-optimal (the sparse QP with
//! `|u|` and `|Δu|` limits active) at N = 1.5·10³ and 1.5·10⁴.
//! Run: `cargo bench --bench learning` (peak memory: `cargo run --release --example optimal_ilc_scaling`).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::{Mat, Side};
use gantry_tau::cases::{CASE2, run_case, shipped};
use ilc::core::{Channel, LearningFilter, Signals};
use ilc::dsp::{TransferOperator, lifted_matrix};
use ilc::learn::{ConstrainedNormOptimal, NormOptimal, NormOptimalWeights, RiccatiNormOptimal, WeightProfile};
use std::hint::black_box;

const W: NormOptimalWeights = NormOptimalWeights {
    error: 1.0,
    input: 1e-4,
    change: 1e-3,
};

fn gm() -> TransferOperator {
    TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap()
}

fn bench_norm_optimal(c: &mut Criterion) {
    let mut g = c.benchmark_group("norm_optimal");
    g.sample_size(10);
    for n in [1500usize, 3000] {
        let t = lifted_matrix(&gm(), n);
        let mut m = t.transpose() * &t;
        for i in 0..n {
            m[(i, i)] += W.input + W.change;
        }
        g.bench_with_input(BenchmarkId::new("cholesky_only", n), &m, |b, m: &Mat<f64>| {
            b.iter(|| black_box(m.llt(Side::Lower).unwrap()))
        });
        g.bench_with_input(BenchmarkId::new("build_and_factor", n), &n, |b, &n| {
            b.iter(|| black_box(NormOptimal::per_channel(&[gm()], n, W).unwrap()))
        });
        let mut law = NormOptimal::per_channel(&[gm()], n, W).unwrap();
        let sig = |f: fn(f64) -> f64| {
            Signals::new(
                0.004,
                vec![Channel::new("x", "m", (0..n).map(|i| f(i as f64 * 0.004)).collect())],
            )
            .unwrap()
        };
        let (u, e) = (sig(|t| (2.0 * t).sin()), sig(|t| (5.0 * t).cos()));
        g.bench_with_input(BenchmarkId::new("update", n), &n, |b, _| {
            b.iter(|| black_box(law.update(&u, &e).unwrap()))
        });
    }
    g.finish();
}

/// The paper's three case-1 motor loops, each a little different so no gains are shared.
fn case1_models() -> Vec<TransferOperator> {
    [0.965, 0.97, 0.975]
        .iter()
        .map(|p| TransferOperator::new(&[1.0 - p], &[1.0, -p], -5).unwrap())
        .collect()
}

fn three_channels(n: usize) -> (Signals, Signals) {
    let sig = |f: &dyn Fn(f64) -> f64| {
        let chans = (0..3)
            .map(|c| {
                Channel::new(
                    format!("m{c}"),
                    "rad",
                    (0..n).map(|i| f(i as f64 * 0.004 + c as f64)).collect(),
                )
            })
            .collect();
        Signals::new(0.004, chans).unwrap()
    };
    (sig(&|t| (2.0 * t).sin()), sig(&|t| (5.0 * t).cos()))
}

fn bench_riccati(c: &mut Criterion) {
    let mut g = c.benchmark_group("norm_optimal_riccati_3ch");
    g.sample_size(10);
    for n in [1_500usize, 15_000, 150_000, 1_500_000] {
        let profile = WeightProfile::uniform(W, 3, n).unwrap();
        g.bench_with_input(BenchmarkId::new("design", n), &n, |b, _| {
            b.iter(|| black_box(RiccatiNormOptimal::per_channel(&case1_models(), &profile).unwrap()))
        });
        let mut law = RiccatiNormOptimal::per_channel(&case1_models(), &profile).unwrap();
        let (u, e) = three_channels(n);
        g.bench_with_input(BenchmarkId::new("update", n), &n, |b, _| {
            b.iter(|| black_box(law.update(&u, &e).unwrap()))
        });
    }
    g.finish();
}

/// The constrained QP per update (the path taken when the free optimum leaves a limit): the
/// three case-1 loops from rest, `|u| ≤ 0.5` and `|Δu| ≤ 0.01` per sample, both active.
fn bench_constrained(c: &mut Criterion) {
    let mut g = c.benchmark_group("norm_optimal_constrained_3ch");
    g.sample_size(10);
    let limits = ilc::core::InputLimits {
        max_abs: Some(0.5),
        max_step: Some(0.01),
        ..Default::default()
    };
    // 1.5·10⁵ takes ~15 min at criterion's 10 samples: `examples/optimal_ilc_scaling` times it once.
    for n in [1_500usize, 15_000] {
        let profile = WeightProfile::uniform(W, 3, n).unwrap();
        g.bench_with_input(BenchmarkId::new("design", n), &n, |b, _| {
            b.iter(|| black_box(ConstrainedNormOptimal::per_channel(&case1_models(), &profile, &limits).unwrap()))
        });
        let mut law = ConstrainedNormOptimal::per_channel(&case1_models(), &profile, &limits).unwrap();
        let (_, e) = three_channels(n);
        let u = e.zeros_like();
        g.bench_with_input(BenchmarkId::new("update", n), &n, |b, _| {
            b.iter(|| black_box(law.solve_qp(&u, &e).unwrap()))
        });
    }
    g.finish();
}

fn bench_case2(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let spec = shipped(CASE2, 1);
    let mut g = c.benchmark_group("gantry_tau_case2");
    g.sample_size(10);
    g.bench_function("full_run", |b| {
        b.iter(|| black_box(run_case(&spec, dir.path(), Default::default()).unwrap()))
    });
    g.finish();
}

criterion_group!(
    benches,
    bench_norm_optimal,
    bench_riccati,
    bench_constrained,
    bench_case2
);
criterion_main!(benches);
