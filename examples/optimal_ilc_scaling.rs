//! Norm-optimal ILC at growing trial lengths: design time, update time and peak memory of the
//! Riccati solver (constant weights, and weights that change every sample so that no gain is
//! stationary) against the lifted one, on the paper's three case-1 motor loops (eq. 20 with
//! poles 0.965, 0.97, 0.975, so no two channels share gains), W = 1, S = 1e-4, R = 1e-3.
//!
//! Then the constrained law (a sparse QP per update, `|u| ≤ 1.05`, `|Δu| ≤ 0.01`, both active).
//!
//! Run: `cargo run --release --example optimal_ilc_scaling [-- [--lifted-max N] [--constrained-max N] N ...]`
//! (default N = 1500, 15000, 150000, 1500000; the lifted solver up to N = 3000 unless told:
//! at 15000 it takes minutes and 12 GB; the constrained one up to 150000). Each measurement runs in its own process. Memory is the peak resident set (`VmHWM`, reset before each measurement) above
//! the resident set before it, read from `/proc/self/status`: measured, not estimated (Linux).
//! The times are one-shot wall-clock times; `cargo bench --bench learning` has the
//! statistically sound ones.

use ilc::core::{Channel, InputLimits, LearningFilter, LimitAction, Signals};
use ilc::dsp::TransferOperator;
use ilc::learn::{ConstrainedNormOptimal, NormOptimal, NormOptimalWeights, RiccatiNormOptimal, WeightProfile};
use std::time::Instant;

mod common;
use common::status_mb;

const W: NormOptimalWeights = NormOptimalWeights {
    error: 1.0,
    input: 1e-4,
    change: 1e-3,
};

const LIMITS: InputLimits = InputLimits {
    max_abs: Some(1.05),
    max_step: Some(0.01),
    action: LimitAction::Clamp,
};

fn models() -> Vec<TransferOperator> {
    [0.965, 0.97, 0.975]
        .iter()
        .map(|p| TransferOperator::new(&[1.0 - p], &[1.0, -p], -5).expect("valid model"))
        .collect()
}

fn inputs(n: usize) -> (Signals, Signals) {
    let sig = |f: &dyn Fn(f64) -> f64| {
        let chans = (0..3)
            .map(|c| {
                Channel::new(
                    format!("m{c}"),
                    "rad",
                    (0..n).map(|i| f(i as f64 * 1e-3 + c as f64)).collect(),
                )
            })
            .collect();
        Signals::new(1e-3, chans).expect("valid signals")
    };
    (sig(&|t| (2.0 * t).sin()), sig(&|t| (5.0 * t).cos()))
}

/// Runs `design` then one `update`, returning (design s, update s, peak resident MB above
/// what the process held before, the law after its update).
fn measure<L: LearningFilter>(n: usize, design: impl FnOnce() -> L) -> (f64, f64, f64, L) {
    let (u, e) = inputs(n);
    // Writing 5 to clear_refs resets the peak (VmHWM) to the resident size now (Linux ≥ 4.0).
    let _ = std::fs::write("/proc/self/clear_refs", "5");
    let base = status_mb("VmRSS");
    let t0 = Instant::now();
    let mut law = design();
    let t_design = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let next = law.update(&u, &e).expect("update");
    let t_update = t1.elapsed().as_secs_f64();
    std::hint::black_box(next);
    let peak = status_mb("VmHWM") - base;
    (t_design, t_update, peak, law)
}

/// The three figures of a measurement, and 0 iterations for a law that has none.
fn figures<L>((d, u, m, _): (f64, f64, f64, L)) -> (f64, f64, f64, u32) {
    (d, u, m, 0)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let [flag, solver, n] = args.as_slice()
        && flag == "--one"
    {
        let n: usize = n.parse().expect("N");
        let (d, u, m, it) = match solver.as_str() {
            "riccati" => figures(measure(n, || {
                let profile = WeightProfile::uniform(W, 3, n).expect("weights");
                RiccatiNormOptimal::per_channel(&models(), &profile).expect("design")
            })),
            // Weights that change every sample: no stationary gains, the full sweep is kept.
            "riccati-varying" => figures(measure(n, || {
                let profile = WeightProfile::from_fn(3, n, |_, t| NormOptimalWeights {
                    error: 1.0 + 0.5 * (t % 2) as f64,
                    ..W
                })
                .expect("weights");
                RiccatiNormOptimal::per_channel(&models(), &profile).expect("design")
            })),
            // |u| ≤ 1.05 and |Δu| ≤ 0.01 per sample: the start is feasible, the free optimum is not.
            "constrained" => {
                let (d, u, m, law) = measure(n, || {
                    let profile = WeightProfile::uniform(W, 3, n).expect("weights");
                    ConstrainedNormOptimal::per_channel(&models(), &profile, &LIMITS).expect("design")
                });
                (d, u, m, law.last_iterations())
            }
            _ => figures(measure(n, || {
                NormOptimal::per_channel(&models(), n, W).expect("design")
            })),
        };
        println!("{d} {u} {m} {it}");
        return;
    }
    let mut lifted_max = 3_000;
    let mut constrained_max = 150_000;
    let mut sizes = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--lifted-max" => lifted_max = it.next().and_then(|v| v.parse().ok()).expect("--lifted-max N"),
            "--constrained-max" => {
                constrained_max = it.next().and_then(|v| v.parse().ok()).expect("--constrained-max N")
            }
            v => sizes.push(v.parse::<usize>().unwrap_or_else(|_| panic!("not a trial length: {v}"))),
        }
    }
    if sizes.is_empty() {
        sizes = vec![1_500, 15_000, 150_000, 1_500_000];
    }
    println!(
        "| N | Riccati design | update | peak memory | time-varying W: design | update | peak memory | lifted design | update | peak memory |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &n in &sizes {
        let (rd, ru, rm, _) = one(&["riccati", &n.to_string()]);
        let (vd, vu, vm, _) = one(&["riccati-varying", &n.to_string()]);
        let lifted = if n <= lifted_max {
            let (ld, lu, lm, _) = one(&["lifted", &n.to_string()]);
            format!("{} | {} | {lm:.0} MB", secs(ld), secs(lu))
        } else {
            // T and its Cholesky factor kept per channel, N² doubles each.
            format!("— | — | would need {:.0} GB", 6.0 * 8.0 * (n as f64).powi(2) / 1e9)
        };
        println!(
            "| {n} | {} | {} | {rm:.1} MB | {} | {} | {vm:.0} MB | {lifted} |",
            secs(rd),
            secs(ru),
            secs(vd),
            secs(vu)
        );
    }
    println!();
    println!("| N | constrained (QP) design | update, limits active | interior-point iterations | peak memory |");
    println!("|---:|---:|---:|---:|---:|");
    for &n in sizes.iter().filter(|&&n| n <= constrained_max) {
        let (cd, cu, cm, ci) = one(&["constrained", &n.to_string()]);
        println!("| {n} | {} | {} | {ci:.0} | {cm:.0} MB |", secs(cd), secs(cu));
    }
}

/// One measurement in a fresh process, so memory freed by an earlier one cannot hide a peak.
fn one(args: &[&str]) -> (f64, f64, f64, f64) {
    let exe = std::env::current_exe().expect("own path");
    let out = std::process::Command::new(exe)
        .arg("--one")
        .args(args)
        .output()
        .expect("run a measurement");
    let text = String::from_utf8_lossy(&out.stdout);
    let v: Vec<f64> = text.split_whitespace().filter_map(|x| x.parse().ok()).collect();
    match v.as_slice() {
        [d, u, m, it] => (*d, *u, *m, *it),
        _ => panic!("measurement {args:?} failed: {}", String::from_utf8_lossy(&out.stderr)),
    }
}

fn secs(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.2} s")
    } else {
        format!("{:.1} ms", s * 1e3)
    }
}
