//! Learning laws beyond the paper's P-type: stable model inversion, norm-optimal ILC (against a
//! direct dense solve; monotone on its model), the lifted convergence check (against faer's SVD),
//! MIMO eq. 8, and the engine's refusal of a design that fails eq. 8.

use faer::Mat;
use ilc::core::report::Stability;
use ilc::core::*;
use ilc::dsp::{
    Complex, LinearOperator, StableInverse, TransferOperator, frequency_grid, lifted_matrix, lifted_operator,
    spectral_norm,
};
use ilc::learn::lifted::{q_learning_matrix, q_learning_norm, q_learning_radius};
use ilc::learn::{Criterion, NormOptimal, NormOptimalWeights, QLearning};
use nalgebra::DMatrix;
use proptest::prelude::*;

const FS: f64 = 250.0;

fn gm() -> TransferOperator {
    TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap()
}

fn signal(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 / FS;
            (2.0 * t).sin() + 0.3 * (11.0 * t).cos() * (-(t - 1.0).powi(2)).exp()
        })
        .collect()
}

/// [`signal`] under a Gaussian window `exp(−(i − centre)² / spread)`: at rest at both ends.
fn windowed(n: usize, centre: f64, spread: f64) -> Vec<f64> {
    signal(n)
        .iter()
        .enumerate()
        .map(|(i, v)| v * (-(i as f64 - centre).powi(2) / spread).exp())
        .collect()
}

fn apply(op: &dyn LinearOperator, x: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; x.len()];
    op.apply_into(x, &mut y, &mut Vec::new());
    y
}

#[test]
fn inverse_of_a_minimum_phase_model_undoes_it_exactly() {
    let x = signal(600);
    let inv = StableInverse::new(&gm()).unwrap();
    assert_eq!(inv.non_minimum_phase_zeros(), 0);
    let back = apply(&inv, &gm().apply(&x));
    // Exact up to the last 5 samples, whose response the delay pushed out of the trial.
    for i in 0..595 {
        assert!((back[i] - x[i]).abs() < 1e-12 * (1.0 + x[i].abs()), "sample {i}");
    }
}

#[test]
fn inverse_of_a_non_minimum_phase_model_is_stable_and_exact_inside_the_trial() {
    // Zeros at 2.5 (outside) and 0.4 (inside), poles at 0.9 and 0.5, one sample of delay.
    let b = [1.0, -2.9, 1.0]; // (1 − 2.5 q⁻¹)(1 − 0.4 q⁻¹)
    let model = TransferOperator::new(&b, &[1.0, -1.4, 0.45], -1).unwrap();
    let inv = StableInverse::new(&model).unwrap();
    assert_eq!(inv.non_minimum_phase_zeros(), 1);
    // x ends at rest, so the anticausal part is exact away from the start.
    let x = windowed(800, 300.0, 8000.0);
    let back = apply(&inv, &model.apply(&x));
    let worst = (50..780).map(|i| (back[i] - x[i]).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-10, "interior error {worst}");
    assert!(back.iter().all(|v| v.is_finite() && v.abs() < 10.0));
    for f in [0.0, 3.0, 40.0, 120.0] {
        let prod = inv.response_at(f, FS) * model.response_at(f, FS);
        assert!((prod - Complex::new(1.0, 0.0)).norm() < 1e-12);
    }
}

/// The x-channel model identified over EGM on the Gantry-Tau's case 2 (estimate as output):
/// fifth order, a near-cancelled pole-zero pair at 1.15 Hz, and a first Markov parameter 200×
/// below its DC gain (a slow loop).
fn identified_over_egm() -> TransferOperator {
    TransferOperator::new(
        &[
            0.004902724962749072,
            -0.011060472855467194,
            0.00392403963333633,
            0.005729756635067788,
            -0.0034959366420263963,
        ],
        &[
            1.0,
            -4.7017420747024525,
            8.816040492478818,
            -8.237266797105438,
            3.8333869941746435,
            -0.7104184972796475,
        ],
        -4,
    )
    .unwrap()
}

#[test]
fn a_constant_error_inverts_to_the_constant_input_at_every_sample_edges_included() {
    // Closed form: H⁻¹ c = c / H(1) in steady state; both passes start in it. The last
    // `advance` samples (the delay plus one per outside zero) come from beyond the trial: zero.
    let nmp = TransferOperator::new(&[1.0, -2.9, 1.0], &[1.0, -1.4, 0.45], -1).unwrap();
    for (model, advance, tol) in [(gm(), 5, 1e-13), (nmp, 2, 1e-13), (identified_over_egm(), 4, 1e-7)] {
        let inv = StableInverse::new(&model).unwrap();
        let dc = model.response_at(0.0, FS).re;
        let u = apply(&inv, &vec![2.5e-5; 400]);
        let want = 2.5e-5 / dc;
        let worst = u[..400 - advance].iter().map(|v| (v - want).abs()).fold(0.0, f64::max);
        // Rounding grows with how close the zeros sit to z = 1 (0.9993 in the identified one).
        assert!(worst < tol * want.abs(), "{model:?}: worst {worst:e} of {want:e}");
        assert!(
            u[400 - advance..].iter().all(|v| *v == 0.0),
            "{model:?}: {:?}",
            &u[390..]
        );
    }
}

#[test]
fn an_initial_offset_does_not_make_the_learned_input_jump_at_the_start() {
    // What a trial on the robot gives: an offset of 40 µm at the start (no input can change it
    // within the delay), then a smooth error. From rest the inverse saw the offset as a step
    // and answered e(0)/b₀: a first input sample of −4.5 mm (this test on the old code), which
    // the controller refused.
    let model = identified_over_egm();
    let inv = StableInverse::new(&model).unwrap();
    let e: Vec<f64> = (0..1500)
        .map(|i| -4.0e-5 + 2.0e-5 * (i as f64 / FS * 2.0).sin())
        .collect();
    let u = apply(&inv, &e);
    assert!(u[0].abs() < 2.0 * 4.0e-5, "first sample {:e}", u[0]);
    // The input stays of the error's size over the whole trial (the DC gain is ≈ 1).
    let largest = |s: &[f64]| s.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (umax, emax) = (largest(&u), largest(&e));
    assert!(umax < 1.5 * emax, "largest input {umax:e}");
    // A signal at rest at the start (every T u) is inverted as from rest (this model has no
    // outside zero, so no end effect): exactly, to the rounding zeros at |z| = 0.9993 amplify.
    let x = windowed(1500, 700.0, 20000.0);
    let back = apply(&inv, &model.apply(&x));
    let worst = (0..1400).map(|i| (back[i] - x[i]).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-7, "{worst:e}");
}

#[test]
fn a_zero_on_the_unit_circle_is_refused() {
    let model = TransferOperator::new(&[1.0, 1.0], &[1.0, -0.5], 0).unwrap();
    let e = StableInverse::new(&model).unwrap_err();
    assert!(e.to_string().contains("unit circle"), "{e}");
    assert!(StableInverse::new(&TransferOperator::new(&[0.0], &[1.0], 0).unwrap()).is_err());
}

#[test]
fn model_inverse_law_has_the_flat_criterion_it_promises() {
    let law = QLearning::model_inverse(&gm(), 0.8, None, FS).unwrap();
    let c = Criterion::siso(law.q(), law.l(), &gm(), &frequency_grid(500, FS), FS);
    assert!(c.magnitude.iter().all(|m| (m - 0.2).abs() < 1e-12));
    let with_q = QLearning::model_inverse(&gm(), 0.8, Some((2, 10.0)), FS).unwrap();
    let (max, _) = Criterion::siso(with_q.q(), with_q.l(), &gm(), &frequency_grid(500, FS), FS).max();
    assert!(max < 1.0, "{max}");
    assert!(QLearning::model_inverse(&gm(), 2.5, None, FS).is_err());
}

/// Norm-optimal update by brute force: least squares on the stacked cost
/// `[√w T; √s I; √r I] u = [√w (T u_k + e_k); 0; √r u_k]`.
fn dense_norm_optimal(t: &Mat<f64>, w: NormOptimalWeights, uk: &[f64], ek: &[f64]) -> Vec<f64> {
    use faer::linalg::solvers::SolveLstsq;
    let n = uk.len();
    let tu: Vec<f64> = (0..n).map(|i| (0..n).map(|j| t[(i, j)] * uk[j]).sum()).collect();
    let a = Mat::<f64>::from_fn(3 * n, n, |i, j| match i / n {
        0 => w.error.sqrt() * t[(i, j)],
        1 => w.input.sqrt() * f64::from(u8::from(i - n == j)),
        _ => w.change.sqrt() * f64::from(u8::from(i - 2 * n == j)),
    });
    let b = Mat::<f64>::from_fn(3 * n, 1, |i, _| match i / n {
        0 => w.error.sqrt() * (tu[i] + ek[i]),
        1 => 0.0,
        _ => w.change.sqrt() * uk[i - 2 * n],
    });
    let x = a.qr().solve_lstsq(&b);
    (0..n).map(|i| x[(i, 0)]).collect()
}

fn one_channel(values: Vec<f64>) -> Signals {
    Signals::new(1.0 / FS, vec![Channel::new("m", "rad", values)]).unwrap()
}

#[test]
fn norm_optimal_update_matches_a_direct_dense_solve() {
    let n = 300;
    let w = NormOptimalWeights {
        error: 1.0,
        input: 1e-4,
        change: 1e-2,
    };
    let mut law = NormOptimal::per_channel(&[gm()], n, w).unwrap();
    let uk = signal(n).iter().map(|v| 0.1 * v).collect::<Vec<_>>();
    let ek = signal(n).iter().rev().copied().collect::<Vec<_>>();
    let got = law.update(&one_channel(uk.clone()), &one_channel(ek.clone())).unwrap();
    let want = dense_norm_optimal(&lifted_matrix(&gm(), n), w, &uk, &ek);
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (g, w) in got.channels()[0].values.iter().zip(&want) {
        assert!((g - w).abs() < 1e-9 * scale, "{g} vs {w}");
    }
}

#[test]
fn toeplitz_gram_equals_the_matrix_product() {
    let t = lifted_matrix(&gm(), 97);
    let direct = t.transpose() * &t;
    let fast = ilc::learn::toeplitz_gram(&t);
    assert!((&direct - &fast).norm_max() < 1e-13 * direct.norm_max());
}

#[test]
fn norm_optimal_mimo_with_a_block_diagonal_model_equals_per_channel() {
    let n = 120;
    let ops = [gm(), TransferOperator::new(&[0.05], &[1.0, -0.95], -3).unwrap()];
    let w = NormOptimalWeights {
        error: 1.0,
        input: 0.0,
        change: 1e-3,
    };
    let mut t = Mat::<f64>::zeros(2 * n, 2 * n);
    for (c, op) in ops.iter().enumerate() {
        let b = lifted_matrix(op, n);
        for i in 0..n {
            for j in 0..n {
                t[(c * n + i, c * n + j)] = b[(i, j)];
            }
        }
    }
    let two = |a: Vec<f64>, b: Vec<f64>| {
        Signals::new(1.0 / FS, vec![Channel::new("a", "m", a), Channel::new("b", "m", b)]).unwrap()
    };
    let (u, e) = (two(signal(n), vec![0.0; n]), two(signal(n), signal(n)));
    let a = NormOptimal::mimo(t, 2, w).unwrap().update(&u, &e).unwrap();
    let b = NormOptimal::per_channel(&ops, n, w).unwrap().update(&u, &e).unwrap();
    for (x, y) in a.channels().iter().zip(b.channels()) {
        for (p, q) in x.values.iter().zip(&y.values) {
            assert!((p - q).abs() < 1e-10, "{p} vs {q}");
        }
    }
}

#[test]
fn norm_optimal_refuses_bad_weights_and_shapes() {
    let w = |error, input, change| NormOptimalWeights { error, input, change };
    assert!(NormOptimal::per_channel(&[gm()], 50, w(0.0, 1.0, 1.0)).is_err());
    assert!(NormOptimal::per_channel(&[gm()], 50, w(1.0, -1.0, 1.0)).is_err());
    assert!(NormOptimal::per_channel(&[gm()], 50, w(1.0, f64::NAN, 1.0)).is_err());
    // A 5-sample delay leaves TᵀT singular: without input or change weight there is no factor.
    assert!(NormOptimal::per_channel(&[gm()], 50, w(1.0, 0.0, 0.0)).is_err());
    assert!(NormOptimal::mimo(Mat::zeros(10, 9), 2, w(1.0, 0.0, 1.0)).is_err());
    let mut law = NormOptimal::per_channel(&[gm()], 50, w(1.0, 0.0, 1e-3)).unwrap();
    let e = law
        .update(&one_channel(vec![0.0; 49]), &one_channel(vec![0.0; 49]))
        .unwrap_err();
    assert!(e.to_string().contains("50 samples"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// On its own model (plant = T) with S = 0 the error never grows, whatever the model, the
    /// weights and the target.
    #[test]
    fn norm_optimal_converges_monotonically_on_its_model(
        pole in 0.5f64..0.99, delay in 0i64..6, gain in 0.2f64..3.0,
        change in 1e-4f64..1.0, amp in 0.1f64..10.0, phase in 0.0f64..6.0,
    ) {
        let n = 80;
        let model = TransferOperator::new(&[gain * (1.0 - pole)], &[1.0, -pole], -delay).unwrap();
        let w = NormOptimalWeights { error: 1.0, input: 0.0, change };
        let mut law = NormOptimal::per_channel(std::slice::from_ref(&model), n, w).unwrap();
        let target: Vec<f64> = (0..n).map(|i| amp * (phase + i as f64 * 0.2).sin()).collect();
        let mut u = one_channel(vec![0.0; n]);
        let mut last = f64::INFINITY;
        for _ in 0..8 {
            let y = model.apply(&u.channels()[0].values);
            let e: Vec<f64> = target.iter().zip(&y).map(|(r, y)| r - y).collect();
            let norm = e.iter().map(|v| v * v).sum::<f64>().sqrt();
            prop_assert!(norm <= last * (1.0 + 1e-12) + 1e-12, "{norm} > {last}");
            last = norm;
            u = law.update(&u, &one_channel(e)).unwrap();
        }
    }
}

#[test]
fn power_iteration_spectral_norm_matches_the_svd() {
    let n = 150;
    let law = QLearning::p_type(0.9, 5, Some((2, 10.0)), FS).unwrap();
    let m = q_learning_matrix(&law, &gm(), n).unwrap();
    let svd = m.singular_values().unwrap()[0];
    let (est, converged) = spectral_norm(m.as_ref(), 1e-12, 100_000);
    assert!(converged);
    assert!((est - svd).abs() < 1e-6 * svd, "{est} vs {svd}");
    let lifted = lifted_operator(&gm(), n);
    let direct = lifted_matrix(&gm(), n);
    assert!((&lifted - &direct).norm_max() < 1e-15);
}

#[test]
fn lifted_check_separates_a_converging_from_a_diverging_design() {
    // The paper's design (eq. 22 max 0.92) and γ = 2.5 without Q (eq. 8 max > 1).
    let good = QLearning::p_type(0.9, 5, Some((2, 10.0)), FS).unwrap();
    let bad = QLearning::p_type(2.5, 5, None, FS).unwrap();
    let n = 150;
    let rho_good = q_learning_radius(&good, &gm(), n).unwrap();
    let rho_bad = q_learning_radius(&bad, &gm(), n).unwrap();
    assert!((rho_good - 0.96197).abs() < 1e-4, "{rho_good}");
    // Without Q, I − L T is lower triangular (diagonal 1 − 2.5·0.03, and 1 on the last δ
    // samples that no input can reach): ρ = 1 although the error grows by orders of magnitude
    // first (‖I − L T‖ ≈ 1.5 = eq. 8 at DC) — the textbook reason to judge a design by eq. 8 and the norm, not by ρ.
    assert!((rho_bad - 1.0).abs() < 1e-9, "{rho_bad}");
    let b = q_learning_norm(&bad, &gm(), 400).unwrap();
    let eq8_bad = Criterion::siso(None, bad.l(), &gm(), &frequency_grid(4000, FS), FS)
        .max()
        .0;
    assert!(
        b.converged && b.spectral_norm > 1.4 && b.spectral_norm <= eq8_bad + 1e-6,
        "{b:?} vs {eq8_bad}"
    );
    // Without Q, the last δ = 5 input samples cannot reach the error inside the trial and are
    // kept as they are: ‖I − L T‖ = 1 exactly (non-expansive, not strictly monotone).
    let no_q = QLearning::p_type(0.9, 5, None, FS).unwrap();
    let c = q_learning_norm(&no_q, &gm(), 400).unwrap();
    assert!(c.converged && (c.spectral_norm - 1.0).abs() < 1e-6, "{c:?}");
    // The padded zero-phase Q is not a contraction over a finite trial (documented in lifted).
    let with_q = q_learning_norm(&good, &gm(), 400).unwrap();
    assert!(!with_q.monotone() && with_q.spectral_norm > 1.5, "{with_q:?}");
}

#[test]
fn mimo_criterion_of_a_diagonal_system_is_the_worst_channel() {
    let f = frequency_grid(300, FS);
    let law = QLearning::p_type(0.9, 5, Some((2, 10.0)), FS).unwrap();
    let models = [gm(), TransferOperator::new(&[0.05], &[1.0, -0.95], -5).unwrap()];
    let siso: Vec<Criterion> = models
        .iter()
        .map(|m| Criterion::siso(law.q(), law.l(), m, &f, FS))
        .collect();
    let q: Vec<Complex<f64>> = f.iter().map(|&x| law.q().unwrap().response_at(x, FS)).collect();
    let diag = |g: &dyn Fn(&TransferOperator, f64) -> Complex<f64>, fr: f64| {
        DMatrix::from_fn(2, 2, |i, j| {
            if i == j {
                g(&models[i], fr)
            } else {
                Complex::new(0.0, 0.0)
            }
        })
    };
    let l: Vec<_> = f
        .iter()
        .map(|&fr| diag(&|_, x| law.l().response_at(x, FS), fr))
        .collect();
    let t: Vec<_> = f.iter().map(|&fr| diag(&|m, x| m.response_at(x, FS), fr)).collect();
    let mimo = Criterion::mimo(&f, &q, &l, &t);
    for i in 0..f.len() {
        let worst = siso[0].magnitude[i].max(siso[1].magnitude[i]);
        assert!((mimo.magnitude[i] - worst).abs() < 1e-12);
    }
}

#[test]
fn engine_refuses_a_design_that_fails_eq8_unless_forced() {
    let r = Signals::new(0.004, vec![Channel::new("m", "rad", signal(200))]).unwrap();
    let problem = Problem::tracking(r, InjectionPoint::MotorReference);
    let bad = Stability {
        max_magnitude: 1.7,
        satisfied: false,
        threshold: 1.0,
        argmax_hz: 60.0,
    };
    let e = Engine::new(problem.clone(), EngineConfig::default())
        .unwrap()
        .with_design_check(bad, false)
        .unwrap_err();
    assert!(matches!(e, EngineError::UnstableDesign { .. }));
    assert!(
        e.to_string().contains("1.7000") && e.to_string().contains("violates"),
        "{e}"
    );
    let forced = Engine::new(problem, EngineConfig::default())
        .unwrap()
        .with_design_check(bad, true)
        .unwrap();
    assert_eq!(forced.stability(), Some(bad));
}

/// Issue 28.10: a lifted design too large for the machine aborted the process (from Python a
/// `PanicException`). It is refused before allocating, with its size and the O(N) Riccati form.
#[test]
fn a_lifted_design_too_large_for_the_machine_is_refused() {
    let w = NormOptimalWeights {
        error: 1.0,
        input: 0.0,
        change: 1e-3,
    };
    let e = NormOptimal::per_channel(&[gm()], 1_000_000, w).unwrap_err().to_string();
    assert!(
        e.contains("N = 1000000") && e.contains("GiB") && e.contains("Riccati"),
        "{e}"
    );
    // Small designs are untouched.
    assert!(NormOptimal::per_channel(&[gm()], 50, w).is_ok());
}
