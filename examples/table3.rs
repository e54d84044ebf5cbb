//! Regenerates the README's Table 3: the paper's three cases and the variants on the simulated
//! Gantry-Tau, mean of eq. 18 over iterations 5–10 (%), mean of seeds 1–5 and their range,
//! beside the paper's measurements. Every run goes through the one pipeline
//! (`ilc::experiment::run`) into a folder of its own under `--out`.
//!
//! `cargo run --release --example table3 -- --out out/table3`

use gantry_tau::cases::{CASE1, CASE2, CASE3, paper_p_type, run_case, shipped};
use ilc::experiment::{Controlled, EstimatorChoice, ExperimentSpec, LawChoice, RunOptions};
use ilc::learn::NormOptimalWeights;

mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (out, _) = common::parse_args("out/table3")?;
    let estimate = |estimator| Controlled::Estimate { estimator };
    let norm_optimal = LawChoice::NormOptimal {
        weights: NormOptimalWeights {
            error: 1.0,
            input: 1e-4,
            change: 1e-3,
        },
    };
    // At tool level the paper's law meets the resonances: eq. 8 comes out at 0.95–0.97 on the
    // measured response, above eq. 22's 0.95 margin, so these rows check eq. 8's own 1.
    fn at_eq8(mut spec: ExperimentSpec) -> ExperimentSpec {
        spec.design.threshold = 1.0;
        spec
    }
    type Spec = Box<dyn Fn(u64) -> ExperimentSpec>;
    let rows: Vec<(&str, Spec, &str)> = vec![
        (
            "case 1, L = 0.9 Ĝ⁻¹, Q 10 Hz",
            Box::new(|s| shipped(CASE1, s)),
            "13.3 | 36.1",
        ),
        (
            "case 2, complementary, L = 0.9 T̂⁻¹",
            Box::new(|s| shipped(CASE2, s)),
            "12.6 | 23.9",
        ),
        (
            "case 3, gauges, L = 0.9 T̂⁻¹",
            Box::new(|s| shipped(CASE3, s)),
            "10.3 | 24.9",
        ),
        (
            "case 2 with the RTS smoother",
            Box::new(move |s| ExperimentSpec {
                controlled: estimate(EstimatorChoice::Rts),
                ..shipped(CASE2, s)
            }),
            " | ",
        ),
        (
            "case 2 with the EKS (motor angles through the kinematics)",
            Box::new(move |s| ExperimentSpec {
                controlled: estimate(EstimatorChoice::Eks),
                ..shipped(CASE2, s)
            }),
            " | ",
        ),
        (
            "case 2 with norm-optimal ILC (W 1, S 1e-4, R 1e-3)",
            Box::new(move |s| ExperimentSpec {
                law: norm_optimal,
                ..shipped(CASE2, s)
            }),
            " | ",
        ),
        (
            "the paper's L = 0.9 q⁵, Q 10 Hz: case 1",
            Box::new(|s| paper_p_type(CASE1, s)),
            "13.3 | 36.1",
        ),
        (
            "the paper's L = 0.9 q⁵, Q 10 Hz: case 2",
            Box::new(|s| at_eq8(paper_p_type(CASE2, s))),
            "12.6 | 23.9",
        ),
        (
            "the paper's L = 0.9 q⁵, Q 10 Hz: case 3",
            Box::new(|s| at_eq8(paper_p_type(CASE3, s))),
            "10.3 | 24.9",
        ),
    ];
    println!("| | X ours | Y ours | X paper | Y paper |\n|---|---|---|---|---|");
    for (i, (name, spec, paper)) in rows.iter().enumerate() {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for seed in 1..=5 {
            let run = run_case(
                &spec(seed),
                &out.join(format!("row{i}/seed{seed}")),
                RunOptions::default(),
            )?;
            xs.push(run.report.table3["x"]);
            ys.push(run.report.table3["y"]);
        }
        let cell = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
            format!("{:.2} [{lo:.2}–{hi:.2}]", v.iter().sum::<f64>() / v.len() as f64)
        };
        println!("| {name} | {} | {} | {paper} |", cell(&xs), cell(&ys));
    }
    Ok(())
}
