//! Zero-phase filtering cost: the paper's Q (2nd-order Butterworth, 10 Hz, 250 Hz sampling)
//! over one 1500-sample trial, for 1 and 6 channels (one after another, and interleaved), and
//! over 100 000 samples. Compare with SciPy's `filtfilt`
//! (`benches/peers.py`). Run: `cargo bench --bench dsp`.

use criterion::{Criterion, criterion_group, criterion_main};
use ilc::dsp::{BandType, Padding, TransferOperator, ZeroPhase};
use std::hint::black_box;

fn trial(n: usize, phase: f64) -> Vec<f64> {
    (0..n)
        .map(|i| (i as f64 * 0.01 + phase).sin() + 0.1 * (i as f64 * 0.7).cos())
        .collect()
}

fn bench_filtfilt(c: &mut Criterion) {
    let n = 1500;
    let mut q = ZeroPhase::butterworth(2, 10.0, BandType::Low, 250.0, Padding::Matlab).unwrap();
    let x = trial(n, 0.0);
    let mut y = vec![0.0; n];
    c.bench_function("filtfilt_order2_1500x1", |b| {
        b.iter(|| q.filter_into(black_box(&x), &mut y).unwrap())
    });
    let xs: Vec<Vec<f64>> = (0..6).map(|k| trial(n, k as f64)).collect();
    let mut ys = vec![vec![0.0; n]; 6];
    c.bench_function("filtfilt_order2_1500x6", |b| {
        b.iter(|| {
            for (x, y) in xs.iter().zip(ys.iter_mut()) {
                q.filter_into(black_box(x), y).unwrap();
            }
        })
    });
    // The same six channels as one C-ordered (samples, channels) block, filtered interleaved.
    let block: Vec<f64> = (0..n).flat_map(|t| xs.iter().map(move |x| x[t])).collect();
    let mut out6 = vec![0.0; 6 * n];
    c.bench_function("filtfilt_order2_1500x6_interleaved", |b| {
        b.iter(|| q.filter_interleaved(black_box(&block), 6, &mut out6).unwrap())
    });
    let long = trial(100_000, 0.0);
    let mut long_out = vec![0.0; long.len()];
    c.bench_function("filtfilt_order2_100000x1", |b| {
        b.iter(|| q.filter_into(black_box(&long), &mut long_out).unwrap())
    });
    let gm = TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap();
    let mut out = vec![0.0; n];
    let mut scratch = Vec::with_capacity(n);
    c.bench_function("lfilter_motor_model_1500", |b| {
        b.iter(|| gm.apply_into(black_box(&x), &mut out, &mut scratch))
    });
}

criterion_group!(benches, bench_filtfilt);
criterion_main!(benches);
