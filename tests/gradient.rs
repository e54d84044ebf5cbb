//! Transposes of every finite-trial operator against the dense transpose, the matrix-free
//! `‖Q(I − L T)‖₂` against the lifted one, and gradient ILC: converges below its step limit,
//! diverges above it, and eq. 8 refuses what the limit refuses.

use faer::Mat;
use ilc::core::{Channel, LearningFilter, Signals};
use ilc::dsp::{
    Adjoint, BandType, Complex, LinearOperator, Padding, StableInverse, TransferOperator, ZeroPhase, frequency_grid,
    lifted_operator, spectral_norm_bounds, spectral_radius_matrix_free,
};
use ilc::learn::Criterion;
use ilc::learn::QLearning;
use ilc::learn::lifted::{
    gradient_step_limit, q_learning_matrix, q_learning_norm_for, q_learning_norm_matrix_free, q_learning_radius,
    q_learning_radius_matrix_free,
};

const FS: f64 = 250.0;

fn gm() -> TransferOperator {
    TransferOperator::new(&[0.03], &[1.0, -0.97], -5).unwrap()
}

fn signal(n: usize, seed: u64) -> Vec<f64> {
    let s = seed as f64;
    (0..n)
        .map(|i| ((i as f64) * (0.05 + 0.01 * s)).sin() + 0.2 * ((i as f64) * 0.31 + s).cos())
        .collect()
}

fn dense_transpose_times(m: &Mat<f64>, x: &[f64]) -> Vec<f64> {
    (0..m.ncols())
        .map(|j| (0..m.nrows()).map(|i| m[(i, j)] * x[i]).sum())
        .collect()
}

fn assert_close(got: &[f64], want: &[f64], rel: f64, what: &str) {
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let worst = got.iter().zip(want).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(worst <= rel * scale, "{what}: worst {worst:e}, scale {scale:e}");
}

#[test]
fn every_operator_transpose_equals_the_dense_transpose() {
    let n = 90;
    // A non-minimum-phase zero at z = 1.6 gives the stable inverse an anti-causal part.
    let nmp = TransferOperator::new(&[0.0, 0.05, -0.08], &[1.0, -0.9], -2).unwrap();
    let ops: Vec<(&str, Box<dyn LinearOperator>)> = vec![
        ("delayed model", Box::new(gm())),
        (
            "advance with dynamics",
            Box::new(TransferOperator::new(&[0.2, 0.1], &[1.0, -0.5], 3).unwrap()),
        ),
        ("pure advance", Box::new(TransferOperator::gain_shift(0.9, 5).unwrap())),
        ("stable inverse", Box::new(StableInverse::new(&nmp).unwrap())),
        (
            "stable inverse, minimum phase",
            Box::new(StableInverse::new(&gm()).unwrap()),
        ),
        ("adjoint", Box::new(Adjoint(gm()))),
        // Identified over EGM: sixth order, a zero at −1.034 (anticausal), slow poles.
        (
            "stable inverse of an identified loop",
            Box::new(
                StableInverse::new(
                    &TransferOperator::new(
                        &[
                            0.0024188506815383095,
                            -0.006766547760690255,
                            0.003985433738685202,
                            0.005026238355598636,
                            -0.007026096684473624,
                            0.0023621537223210485,
                        ],
                        &[
                            1.0,
                            -5.652657338033764,
                            13.377272204368879,
                            -16.962118596278245,
                            12.14985967568977,
                            -4.659154796271576,
                            0.746798879774758,
                        ],
                        -3,
                    )
                    .unwrap(),
                )
                .unwrap(),
            ),
        ),
    ];
    let x = signal(n, 1);
    for (what, op) in &ops {
        let dense = lifted_operator(op.as_ref(), n);
        let mut y = vec![0.0; n];
        op.apply_transpose_into(&x, &mut y, &mut Vec::new());
        // The identified loop's zeros at |z| = 0.9993 make its steady states large: rounding
        // of 1e-11 relative, where a wrong term would be of order one.
        let rel = if what.contains("identified") { 1e-10 } else { 1e-12 };
        assert_close(&y, &dense_transpose_times(&dense, &x), rel, what);
    }
    let grad = QLearning::gradient(&[gm()], 0.7, None, FS).unwrap();
    let dense = lifted_operator(grad.l(), n);
    let mut y = vec![0.0; n];
    grad.l().apply_transpose_into(&x, &mut y, &mut Vec::new());
    assert_close(&y, &dense_transpose_times(&dense, &x), 1e-12, "scaled adjoint");
}

#[test]
fn zero_phase_transpose_equals_the_dense_transpose_with_either_padding() {
    let n = 70;
    for (order, cutoff, padding) in [
        (2, 10.0, Padding::Matlab),
        (2, 10.0, Padding::Scipy),
        (4, 30.0, Padding::Matlab),
        (1, 5.0, Padding::Samples(0)),
    ] {
        let mut q = ZeroPhase::butterworth(order, cutoff, BandType::Low, FS, padding).unwrap();
        let mut dense = Mat::<f64>::zeros(n, n);
        let mut col = vec![0.0; n];
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            q.filter_into(&e, &mut col).unwrap();
            for i in 0..n {
                dense[(i, j)] = col[i];
            }
        }
        let x = signal(n, 2);
        let mut y = vec![0.0; n];
        q.filter_transpose_into(&x, &mut y).unwrap();
        assert_close(
            &y,
            &dense_transpose_times(&dense, &x),
            1e-12,
            &format!("{order}/{cutoff}/{padding:?}"),
        );
    }
    let mut q = ZeroPhase::butterworth(2, 10.0, BandType::Low, FS, Padding::Matlab).unwrap();
    assert!(q.filter_transpose_into(&[1.0; 4], &mut [0.0; 4]).is_err());
    assert!(q.filter_transpose_into(&[1.0; 40], &mut [0.0; 39]).is_err());
}

#[test]
fn matrix_free_lifted_check_equals_the_lifted_one() {
    let n = 400;
    // The paper's case 1 (‖Q(I − LT)‖ ≈ 1.6 with the padded Q) and a model-inverse law.
    let laws = [
        QLearning::p_type(0.9, 5, Some((2, 10.0)), FS).unwrap(),
        QLearning::model_inverse(&gm(), 0.8, Some((2, 20.0)), FS).unwrap(),
        QLearning::gradient(&[gm()], 1.0, None, FS).unwrap(),
    ];
    for law in &laws {
        let dense = q_learning_norm_for(law, 0, &gm(), n).unwrap();
        let free = q_learning_norm_matrix_free(law, 0, &gm(), n, 1e-9, 20_000).unwrap();
        assert!(dense.converged && free.converged, "{dense:?} {free:?}");
        let rel = (dense.spectral_norm - free.spectral_norm).abs() / dense.spectral_norm;
        assert!(rel < 1e-7, "{}: {dense:?} vs {free:?}", law.name());
    }
}

/// Issue 28.4: the matrix-free check under-reported the norm (power iteration stopped when two
/// estimates agreed: 1.059898 against the SVD's 1.059910 at N = 400) and called a norm just
/// above 1 monotone when the estimate fell below it. Now the estimate equals the SVD to 1e-9,
/// the bound brackets it, and the verdict is taken on the bound.
#[test]
fn the_lifted_norm_equals_the_svd_and_its_bound_decides_near_1() {
    let law = QLearning::p_type(0.5, 3, Some((2, 60.0)), FS).unwrap();
    for n in [200, 400] {
        let m = q_learning_matrix(&law, &gm(), n).unwrap();
        let svd = m.singular_values().unwrap()[0];
        let free = q_learning_norm_matrix_free(&law, 0, &gm(), n, 1e-12, 20_000).unwrap();
        assert!(free.converged, "{free:?}");
        let rel = (free.spectral_norm - svd).abs() / svd;
        assert!(rel < 1e-9, "N = {n}: {} vs SVD {svd} ({rel:e})", free.spectral_norm);
        assert!(free.spectral_norm <= svd * (1.0 + 1e-13) && svd <= free.upper_bound * (1.0 + 1e-13));
        let dense = q_learning_norm_for(&law, 0, &gm(), n).unwrap();
        assert!((dense.spectral_norm - svd).abs() < 1e-9 * svd, "{dense:?} vs {svd}");
        assert!(!free.monotone() && !dense.monotone());

        // The same map scaled to a norm just above and just below 1 (dense products: N = 200).
        if n != 200 {
            continue;
        }
        for (target, monotone) in [(1.0 + 1e-7, false), (1.0 + 1e-12, false), (1.0 - 1e-6, true)] {
            let c = target / svd;
            let apply = |x: &[f64], y: &mut [f64]| {
                for (i, yi) in y.iter_mut().enumerate() {
                    *yi = c * (0..n).map(|j| m[(i, j)] * x[j]).sum::<f64>();
                }
                Ok::<(), ()>(())
            };
            let apply_t = |x: &[f64], y: &mut [f64]| {
                for (j, yj) in y.iter_mut().enumerate() {
                    *yj = c * (0..n).map(|i| m[(i, j)] * x[i]).sum::<f64>();
                }
                Ok::<(), ()>(())
            };
            let b = spectral_norm_bounds(n, n, apply, apply_t, 1e-12, 20_000).unwrap();
            assert_eq!(b.upper < 1.0, monotone, "norm {target}: {b:?}");
            assert!(
                b.estimate <= target * (1.0 + 1e-13) && target <= b.upper * (1.0 + 1e-13),
                "{b:?}"
            );
        }
    }
}

fn one(values: Vec<f64>) -> Signals {
    Signals::new(1.0 / FS, vec![Channel::new("m", "rad", values)]).unwrap()
}

/// Runs gradient ILC with step γ on the model itself; returns the error norm per iteration.
fn run_gradient(gamma: f64, iterations: usize) -> Vec<f64> {
    let n = 500;
    let model = gm();
    let reference: Vec<f64> = (0..n)
        .map(|i| (std::f64::consts::PI * i as f64 / n as f64).sin().powi(2))
        .collect();
    let mut law = QLearning::gradient(std::slice::from_ref(&model), gamma, None, FS).unwrap();
    let mut u = one(vec![0.0; n]);
    let mut norms = Vec::new();
    for _ in 0..iterations {
        let y = model.apply(&u.channels()[0].values);
        let e: Vec<f64> = reference.iter().zip(&y).map(|(r, y)| r - y).collect();
        norms.push(e.iter().map(|v| v * v).sum::<f64>().sqrt());
        u = law.update(&u, &one(e)).unwrap();
    }
    norms
}

#[test]
fn gradient_ilc_converges_below_its_step_limit_and_diverges_above() {
    let (limit, converged) = gradient_step_limit(&gm(), 500).unwrap();
    assert!(converged);
    // ‖T‖ ≤ max|G| = |G(1)| = 1 for eq. 20, and close to it over 500 samples.
    assert!((2.0..2.1).contains(&limit), "{limit}");
    let good = run_gradient(0.9 * limit, 40);
    assert!(good.windows(2).all(|w| w[1] <= w[0] * (1.0 + 1e-12)), "{good:?}");
    assert!(good[39] < 0.5 * good[0], "{good:?}");
    let bad = run_gradient(1.2 * limit, 200);
    assert!(bad[199] > 10.0 * bad[0], "did not diverge: {:?}", &bad[190..]);
}

#[test]
fn eq8_refuses_the_gradient_steps_the_limit_refuses() {
    let grid = frequency_grid(2000, FS);
    let criterion = |gamma: f64| {
        let law = QLearning::gradient(&[gm()], gamma, None, FS).unwrap();
        Criterion::siso(law.q(), law.l(), &gm(), &grid, FS)
    };
    // |1 − γ|G|²| < 1 ⇔ 0 < γ < 2/max|G|² = 2 for eq. 20.
    assert!(criterion(1.9).stability(1.0).satisfied);
    assert!(!criterion(2.1).stability(1.0).satisfied);
    // The adjoint's response is the conjugate: L·G = γ|G|², real.
    let law = QLearning::gradient(&[gm()], 1.0, None, FS).unwrap();
    let lg: Complex<f64> = law.l().response_at(7.0, FS) * gm().response_at(7.0, FS);
    assert!(lg.im.abs() < 1e-15 && (lg.re - gm().response_at(7.0, FS).norm_sqr()).abs() < 1e-15);
    let e = QLearning::gradient(&[gm()], -1.0, None, FS).unwrap_err().to_string();
    assert!(e.starts_with("gamma: "), "{e}");
}

#[test]
fn matrix_free_spectral_radius_matches_closed_forms_and_the_dense_eigenvalues() {
    // A symmetric tridiagonal Toeplitz map (a non-symmetric one is exponentially non-normal
    // in n: its Ritz values fill the pseudospectrum): ρ = a + 2√(bc) cos(π/(n+1)).
    let (a, b, c, n) = (0.5, 0.2, 0.2, 300);
    let tri = |x: &[f64], y: &mut [f64]| {
        for i in 0..n {
            y[i] = a * x[i] + if i + 1 < n { b * x[i + 1] } else { 0.0 } + if i > 0 { c * x[i - 1] } else { 0.0 };
        }
        Ok::<(), ()>(())
    };
    let want = a + 2.0 * (b * c).sqrt() * (std::f64::consts::PI / (n as f64 + 1.0)).cos();
    let (rho, converged) = spectral_radius_matrix_free(n, tri, 40, 1e-10, 500).unwrap();
    assert!(converged && (rho - want).abs() <= 1e-6 * want, "{rho} vs {want}");
    // Upper triangular, distinct diagonal, non-normal: ρ = the largest |diagonal|.
    let n = 500;
    let d = |i: usize| -0.95 + 1.8 * i as f64 / n as f64;
    let upper = |x: &[f64], y: &mut [f64]| {
        for i in 0..n {
            y[i] = d(i) * x[i] + if i + 1 < n { 0.05 * x[i + 1] } else { 0.0 };
        }
        Ok::<(), ()>(())
    };
    let (rho, converged) = spectral_radius_matrix_free(n, upper, 40, 1e-10, 500).unwrap();
    assert!(converged && (rho - 0.95).abs() <= 1e-6, "{rho}");
    // The paper's case-1 law over a finite trial, against all eigenvalues of its lifted matrix.
    let law = QLearning::p_type(0.9, 5, Some((2, 10.0)), FS).unwrap();
    for n in [150, 400] {
        let dense = q_learning_radius(&law, &gm(), n).unwrap();
        let (free, converged) = q_learning_radius_matrix_free(&law, 0, &gm(), n, 1e-10).unwrap();
        assert!(
            converged && (free - dense).abs() <= 1e-6 * dense,
            "N = {n}: {free} vs {dense}"
        );
    }
    // Errors of the products reach the caller.
    let failing = |_: &[f64], _: &mut [f64]| Err::<(), _>("product failed");
    assert_eq!(
        spectral_radius_matrix_free(10, failing, 5, 1e-9, 3).unwrap_err(),
        "product failed"
    );
}
